//! The haptic tick ([`HapticCore::tick`]): read the device, map
//! it to the world, publish it for the simulation; compute the coupling wrench on the proxy from the
//! newest proxy state; passivity controller; the user feels its opposite, which goes through the
//! safety filter to the device; the passivity observer integrates the power at the coupling port with
//! the wrench sent.

use glam::DVec3;
use std::sync::atomic::AtomicU64;

use crate::coupling::{coupling_wrench, CouplingGains, Workspace};
use crate::device::{Device, DeviceError, Pose, Twist, Wrench};
use crate::local_model::LocalProxy;
use crate::log_writer::LogSender;
use crate::passivity::PassivityObserver;
use crate::report::{LogRow, PeriodHistogram};
use crate::safety::SafetyFilter;
use crate::signals::interrupted;
use crate::slots::{SlotReader, SlotWriter};

/// The proxy as published by the simulation.
#[derive(Clone, Copy, Debug, Default)]
pub struct ProxySample {
    /// Haptic clock at publication, s.
    pub clock: f64,
    pub sim_time: f64,
    pub pose: Pose,
    pub twist: Twist,
    /// Interaction force on the proxy from the other bodies, world frame, N (the local model's f_s).
    pub force: DVec3,
    /// Contact stiffness estimated from the last steps, N/m (`local_model::ContactEstimate`).
    pub contact_stiffness: f64,
    /// The device force the simulation applies to the proxy over its next step (coupling saturated,
    /// weight compensation), world frame, N.
    pub applied: DVec3,
}

/// The device as published by the haptic loop, mapped to the world.
#[derive(Clone, Copy, Debug, Default)]
pub struct DeviceSample {
    pub clock: f64,
    /// False when the device gave no reading this tick (silent, not yet speaking, or an error): `pose` is
    /// then the held target (the last reading's pose; before any, the proxy's initial pose) and `twist`
    /// zero, and the simulation holds the proxy there.
    pub valid: bool,
    pub pose: Pose,
    pub twist: Twist,
    pub buttons: u32,
    /// Wrench sent this tick (device frame) and the observer's energy.
    pub sent: Wrench,
    pub energy: f64,
}

/// An append-only log in fixed chunks: pushing never moves what is stored (no large copy in the
/// haptic thread as the log grows).
pub(super) struct Chunked<T> {
    chunks: Vec<Vec<T>>,
}

const CHUNK: usize = 8192;

impl<T> Default for Chunked<T> {
    fn default() -> Self {
        Self { chunks: Vec::with_capacity(64) }
    }
}

impl<T: Copy> Chunked<T> {
    pub(super) fn push(&mut self, x: T) {
        match self.chunks.last_mut() {
            Some(c) if c.len() < CHUNK => c.push(x),
            _ => {
                let mut c = Vec::with_capacity(CHUNK);
                c.push(x);
                self.chunks.push(c);
            }
        }
    }

    pub(super) fn to_vec(&self) -> Vec<T> {
        self.chunks.iter().flatten().copied().collect()
    }
}

/// The haptic core's end of the per-tick log.
pub(super) enum LogSink {
    Off,
    Memory(Chunked<LogRow>),
    Stream(LogSender),
}

impl LogSink {
    #[inline]
    pub(super) fn push(&mut self, row: LogRow) {
        match self {
            LogSink::Off => {}
            LogSink::Memory(c) => c.push(row),
            LogSink::Stream(s) => s.push(row),
        }
    }
}

/// What the haptic thread shares with the simulation thread while it runs (the viewer's panel).
#[derive(Default)]
pub(super) struct LoopHealth {
    pub(super) deadline_misses: AtomicU64,
}

/// One haptic loop: device, coupling, safety, passivity, log.
pub struct HapticCore {
    pub(super) device: Box<dyn Device>,
    pub(super) gains: CouplingGains,
    pub(super) workspace: Workspace,
    pub(super) auto_offset: Option<DVec3>,
    pub(super) safety: SafetyFilter,
    pub(super) passivity: PassivityObserver,
    /// The local proxy model between simulation samples (None: hold the last sample).
    pub(super) local: Option<LocalProxy>,
    pub(super) proxy_in: SlotReader<ProxySample>,
    pub(super) device_out: SlotWriter<DeviceSample>,
    pub(super) nominal: f64,
    pub(super) first_tick: Option<f64>,
    pub(super) last_tick: Option<f64>,
    /// Tick periods, in constant memory.
    pub(super) periods: PeriodHistogram,
    pub(super) log: LogSink,
    pub(super) ticks: u64,
    pub(super) device_errors: u64,
    pub(super) first_error: Option<String>,
    pub(super) max_force: f64,
    pub(super) max_torque: f64,
    pub(super) last_pose: Pose,
    pub(super) closed: bool,
    /// Scheduling of the haptic thread (`fifo`, `rr`, `nice`, `normal`; `lockstep` when ticked by the
    /// simulation).
    pub(super) priority: &'static str,
}

impl HapticCore {
    /// One tick at haptic clock `now` (s).
    pub fn tick(&mut self, now: f64) {
        let dt = match self.last_tick {
            Some(t) => {
                let p = now - t;
                self.periods.push(p);
                p
            }
            None => {
                self.first_tick = Some(now);
                self.nominal
            }
        };
        self.last_tick = Some(now);
        self.ticks += 1;
        if self.closed {
            return;
        }
        let (seq, proxy) = self.proxy_in.read();
        let sim_age = (seq > 0).then(|| now - proxy.clock);
        let state = match self.device.read(now) {
            Ok(s) if s.is_finite() => Ok(s),
            Ok(_) => Err(DeviceError::Device { device: self.device.name().into(), message: "non-finite pose or twist".into() }),
            Err(e) => Err(e),
        };
        let state = match state {
            Ok(s) => s,
            Err(DeviceError::NoData { .. }) => {
                // No reading (the device is silent, or has not spoken yet): not a device error. The
                // wrench of the last reading fades (safety.rs); the simulation holds the proxy at the
                // last target with zero velocity; the passivity observer adds nothing (the hand's
                // motion is unknown).
                let sent = if interrupted() { self.safety.zero() } else { self.safety.fade(dt, sim_age) };
                if let Err(e) = self.device.write(&sent) {
                    self.error(e);
                    self.safety.zero();
                }
                self.max_force = self.max_force.max(sent.force.length());
                self.max_torque = self.max_torque.max(sent.torque.length());
                self.device_out.publish(DeviceSample { clock: now, valid: false, pose: self.last_pose, sent, energy: self.passivity.energy(), ..Default::default() });
                self.log_row(now, self.last_pose, proxy.pose, sent, dt);
                return;
            }
            Err(e) => {
                self.error(e);
                let sent = self.safety.zero();
                if let Err(e) = self.device.write(&sent) {
                    self.error(e);
                }
                self.device_out.publish(DeviceSample { clock: now, valid: false, pose: self.last_pose, energy: self.passivity.energy(), ..Default::default() });
                // The log keeps the last good device pose (nothing non-finite is written).
                self.log_row(now, self.last_pose, proxy.pose, sent, dt);
                return;
            }
        };
        if self.workspace.offset.is_nan() {
            // Auto offset: the first device position lands on the proxy's initial centre of mass.
            let target = self.auto_offset.unwrap_or(DVec3::ZERO);
            self.workspace.offset = target - state.pose.position * self.workspace.scale;
        }
        let pose = self.workspace.pose_to_world(&state.pose);
        let twist = self.workspace.twist_to_world(&state.twist);
        self.last_pose = pose;
        let proxy = match &mut self.local {
            Some(local) if seq > 0 => local.at(seq, &proxy, now),
            _ => proxy,
        };
        let rel = Twist { linear: twist.linear - proxy.twist.linear, angular: twist.angular - proxy.twist.angular };
        let mut on_proxy = if seq > 0 { coupling_wrench(&self.gains, (&pose, &twist), (&proxy.pose, &proxy.twist)) } else { Wrench::ZERO };
        self.passivity.control(&mut on_proxy, &rel, dt);
        let sent = if interrupted() { self.safety.zero() } else { self.safety.filter(-on_proxy, dt, sim_age) };
        self.passivity.observe(&-sent, &rel, dt);
        if let Err(e) = self.device.write(&sent) {
            self.error(e);
            self.safety.zero();
        }
        self.max_force = self.max_force.max(sent.force.length());
        self.max_torque = self.max_torque.max(sent.torque.length());
        self.device_out.publish(DeviceSample {
            clock: now,
            valid: true,
            pose,
            twist,
            buttons: state.buttons,
            sent,
            energy: self.passivity.energy(),
        });
        self.log_row(now, pose, proxy.pose, sent, dt);
    }

    fn log_row(&mut self, time: f64, device: Pose, proxy: Pose, wrench: Wrench, period: f64) {
        let energy = self.passivity.energy();
        self.log.push(LogRow { time, device, proxy, wrench, energy, period });
    }

    fn error(&mut self, e: DeviceError) {
        self.device_errors += 1;
        if self.first_error.is_none() {
            self.first_error = Some(e.to_string());
        }
    }

    /// Zero wrench and close the device (idempotent).
    pub fn shutdown(&mut self) {
        if self.closed {
            return;
        }
        self.safety.zero();
        if let Err(e) = self.device.write(&Wrench::ZERO) {
            self.error(e);
        }
        if let Err(e) = self.device.close() {
            self.error(e);
        }
        self.closed = true;
    }

    pub fn safety(&self) -> &SafetyFilter {
        &self.safety
    }

    pub fn passivity(&self) -> &PassivityObserver {
        &self.passivity
    }

    pub fn device(&self) -> &dyn Device {
        self.device.as_ref()
    }
}

impl Drop for HapticCore {
    /// A core that goes away (a panic, an early return) leaves the device with zero wrench.
    fn drop(&mut self) {
        self.shutdown();
    }
}
