//! The haptic loop (admittance mode, multi-rate, as in the paper's section 4.1) and the
//! [`HapticSession`] the simulation thread uses.
//!
//! Each haptic tick ([`HapticCore::tick`]): read the device, map it to the world, publish it for the
//! simulation; compute the coupling wrench on the proxy from the newest proxy state; passivity
//! controller; the user feels its opposite, which goes through the safety filter to the device; the
//! passivity observer integrates the power at the coupling port with the wrench sent.
//!
//! Each simulation step ([`HapticSession::step`]): the same coupling from the newest device state and the
//! current proxy state (saturated to the device's limits) is applied to the proxy as an external
//! wrench (eq. 8-9), with the proxy's weight compensated unless configured otherwise; after the step the
//! proxy state is published.
//!
//! The two sides exchange only the newest samples through [`crate::slots`] (wait-free triple buffers):
//! no lock is held across a step and the haptic thread never waits on the simulation.
//!
//! Two modes: [`Mode::RealTime`] runs the core in its own thread on the wall clock at `rate_hz`;
//! [`Mode::Lockstep`] ticks it from the simulation thread on simulated time (deterministic: tests and
//! headless runs of the simulated user).

use glam::DVec3;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tactus_core::{ExternalWrench, Inputs, MatterState, Model, State, StepError};

use crate::coupling::{coupling_wrench, principal_moments, CouplingGains, GainOverrides, Workspace};
use crate::device::{Device, DeviceError, DeviceLimits, LimitOverrides, Pose, Twist, Wrench};
use crate::log_writer::{LogSender, LogWriter};
use crate::local_model::{ContactEstimate, LocalProxy};
use crate::passivity::PassivityObserver;
use crate::priority::Scheduling;
use crate::report::{HapticStats, LogRow, PeriodHistogram};
use crate::safety::{SafetyConfig, SafetyFilter};
use crate::slots::{slot, SlotReader, SlotWriter};

/// How the haptic loop is clocked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    RealTime,
    Lockstep,
}

/// Haptic settings of a run. Build with [`HapticConfig::new`] and adjust.
#[derive(Clone, Debug, PartialEq)]
pub struct HapticConfig {
    /// Name of the proxy body (a rigid body of the scene).
    pub proxy: String,
    /// Haptic loop rate, Hz. Default 1000.
    pub rate_hz: f64,
    pub safety: SafetyConfig,
    /// Device space -> world scale (default 1).
    pub workspace_scale: f64,
    /// Device space -> world offset, m. None: chosen at the first device reading so that the device's
    /// first position maps onto the proxy's initial centre of mass.
    pub workspace_offset: Option<DVec3>,
    /// Overrides of the device's limits.
    pub limits: LimitOverrides,
    /// Overrides of the default coupling gains.
    pub gains: GainOverrides,
    /// Enable the passivity controller (the observer always runs). Default true: saturation is not passive
    /// without it (`passivity.rs`).
    pub passivity_controller: bool,
    /// Apply −m g to the proxy so the user does not carry its weight. Default true.
    pub gravity_compensation: bool,
    /// Between simulation samples, render the local proxy model (`local_model.rs`) instead of holding
    /// the last sample. Default true.
    pub local_model: bool,
    /// What becomes of the [`LogRow`] of each tick. Default [`HapticLog::Memory`].
    pub log: HapticLog,
    /// Pin the haptic thread to this CPU (real-time mode). Default none.
    pub cpu: Option<usize>,
}

/// Where the per-tick log goes.
#[derive(Clone, Debug, PartialEq)]
pub enum HapticLog {
    /// Not kept.
    Off,
    /// Kept in memory and handed back in [`HapticReport::log`] (tests, short runs: ~12 MB a minute).
    Memory,
    /// Streamed to this CSV file (haptics.csv) by a writer thread, in bounded memory
    /// ([`crate::log_writer`]).
    Csv(PathBuf),
}

impl HapticConfig {
    pub fn new(proxy: &str) -> Self {
        Self {
            proxy: proxy.to_string(),
            rate_hz: 1000.0,
            safety: SafetyConfig::default(),
            workspace_scale: 1.0,
            workspace_offset: None,
            limits: LimitOverrides::default(),
            gains: GainOverrides::default(),
            passivity_controller: true,
            gravity_compensation: true,
            local_model: true,
            log: HapticLog::Memory,
            cpu: None,
        }
    }
}

/// Why a session could not start.
#[derive(Clone, Debug, PartialEq)]
pub enum HapticError {
    Config(String),
    Device(DeviceError),
}

impl std::fmt::Display for HapticError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            HapticError::Config(m) => write!(f, "haptics: {m}"),
            HapticError::Device(e) => write!(f, "haptics: {e}"),
        }
    }
}

impl std::error::Error for HapticError {}

impl From<DeviceError> for HapticError {
    fn from(e: DeviceError) -> Self {
        HapticError::Device(e)
    }
}

/// Catches SIGINT, SIGTERM and SIGHUP (once per process; [`crate::signals::install`]): after one of
/// them every haptic loop sends zero wrench and [`interrupted`] is true; the simulation loop should then
/// end its session.
pub fn install_ctrlc_handler() -> Result<(), String> {
    crate::signals::install()
}

/// Whether the run was told to stop: a signal (after [`install_ctrlc_handler`]) or a panic during a
/// run ([`crate::signals`]). Every haptic loop sends zero wrench from then on.
pub fn interrupted() -> bool {
    crate::signals::interrupted()
}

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
struct Chunked<T> {
    chunks: Vec<Vec<T>>,
}

const CHUNK: usize = 8192;

impl<T> Default for Chunked<T> {
    fn default() -> Self {
        Self { chunks: Vec::with_capacity(64) }
    }
}

impl<T: Copy> Chunked<T> {
    fn push(&mut self, x: T) {
        match self.chunks.last_mut() {
            Some(c) if c.len() < CHUNK => c.push(x),
            _ => {
                let mut c = Vec::with_capacity(CHUNK);
                c.push(x);
                self.chunks.push(c);
            }
        }
    }

    fn to_vec(&self) -> Vec<T> {
        self.chunks.iter().flatten().copied().collect()
    }
}

/// The haptic core's end of the per-tick log.
enum LogSink {
    Off,
    Memory(Chunked<LogRow>),
    Stream(LogSender),
}

impl LogSink {
    #[inline]
    fn push(&mut self, row: LogRow) {
        match self {
            LogSink::Off => {}
            LogSink::Memory(c) => c.push(row),
            LogSink::Stream(s) => s.push(row),
        }
    }
}

/// What the haptic thread shares with the simulation thread while it runs (the viewer's panel).
#[derive(Default)]
struct LoopHealth {
    deadline_misses: AtomicU64,
}

/// One haptic loop: device, coupling, safety, passivity, log.
pub struct HapticCore {
    device: Box<dyn Device>,
    gains: CouplingGains,
    workspace: Workspace,
    auto_offset: Option<DVec3>,
    safety: SafetyFilter,
    passivity: PassivityObserver,
    /// The local proxy model between simulation samples (None: hold the last sample).
    local: Option<LocalProxy>,
    proxy_in: SlotReader<ProxySample>,
    device_out: SlotWriter<DeviceSample>,
    nominal: f64,
    first_tick: Option<f64>,
    last_tick: Option<f64>,
    /// Tick periods, in constant memory.
    periods: PeriodHistogram,
    log: LogSink,
    ticks: u64,
    device_errors: u64,
    first_error: Option<String>,
    max_force: f64,
    max_torque: f64,
    last_pose: Pose,
    closed: bool,
    /// Scheduling of the haptic thread (`fifo`, `rr`, `nice`, `normal`; `lockstep` when ticked by the
    /// simulation).
    priority: &'static str,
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

/// What a finished session hands back.
pub struct HapticReport {
    pub stats: HapticStats,
    /// The per-tick log with [`HapticLog::Memory`] (empty otherwise).
    pub log: Vec<LogRow>,
}

enum Runner {
    Lockstep { core: Box<HapticCore>, next_tick: f64, pause: f64 },
    /// The thread hands back its core, and whether its loop panicked.
    Thread { handle: Option<JoinHandle<(Box<HapticCore>, bool)>>, stop: Arc<AtomicBool>, epoch: Instant },
    Finished,
}

/// The simulation thread's end of the haptic exchange.
pub struct HapticSession {
    proxy_body: usize,
    proxy_rigid: usize,
    proxy_name: String,
    mass: f64,
    gravity: DVec3,
    gravity_compensation: bool,
    gains: CouplingGains,
    limits: DeviceLimits,
    rate_hz: f64,
    device_name: String,
    passivity_controller: bool,
    proxy_out: SlotWriter<ProxySample>,
    device_in: SlotReader<DeviceSample>,
    runner: Runner,
    steps: u64,
    workspace_scale: f64,
    /// The writer thread of [`HapticLog::Csv`].
    log_writer: Option<LogWriter>,
    scheduling: Option<Scheduling>,
    health: Arc<LoopHealth>,
    contact: ContactEstimate,
}

impl HapticSession {
    /// Starts the haptic exchange for `model`'s proxy with `device` (already open).
    pub fn new(model: &Model, state: &State, config: &HapticConfig, device: Box<dyn Device>, mode: Mode) -> Result<Self, HapticError> {
        let bad = |m: String| HapticError::Config(m);
        let b = model.body_index(&config.proxy).ok_or_else(|| {
            let names: Vec<&str> = model.bodies().iter().map(|b| b.name.as_str()).collect();
            bad(format!("no body is named {:?} to be the proxy; bodies: {}", config.proxy, names.join(", ")))
        })?;
        let body = &model.bodies()[b];
        let k = match (body.state, body.rigid) {
            (MatterState::Rigid, Some(k)) => k,
            _ => return Err(bad(format!("the proxy {:?} must be a rigid body, but it is {}", config.proxy, body.state.name()))),
        };
        if !(config.rate_hz.is_finite() && config.rate_hz >= 10.0 && config.rate_hz <= 100_000.0) {
            return Err(bad(format!("rate_hz must be in [10, 100000] Hz, got {}", config.rate_hz)));
        }
        if !(config.workspace_scale.is_finite() && config.workspace_scale > 0.0) {
            return Err(bad(format!("workspace scale must be a positive number, got {}", config.workspace_scale)));
        }
        let s = &config.safety;
        if !(s.watchdog_s.is_finite() && s.watchdog_s > 0.0 && s.ramp_s.is_finite() && s.ramp_s >= 0.0) {
            return Err(bad(format!("watchdog must be > 0 s and ramp ≥ 0 s, got {} s and {} s", s.watchdog_s, s.ramp_s)));
        }
        let limits = config.limits.apply(device.limits());
        if !limits.is_valid() {
            return Err(bad(format!("device limits must be positive numbers, got {limits:?}")));
        }
        let rb = &model.rigids()[k];
        let inertia_min = principal_moments(&rb.inertia)[0].max(1e-12);
        let haptic_dt = 1.0 / config.rate_hz;
        let gains = CouplingGains::with_overrides(&limits, rb.mass, inertia_min, model.solver().dt as f64, haptic_dt, config.workspace_scale, &config.gains);
        if !gains.is_valid() {
            return Err(bad(format!("coupling gains must be numbers ≥ 0, got {gains:?}")));
        }
        let rs = &state.rigids[k];
        let initial = ProxySample { clock: 0.0, sim_time: state.time, pose: Pose { position: rs.position, orientation: rs.orientation }, twist: Twist { linear: rs.velocity, angular: rs.angular_velocity }, ..Default::default() };
        let (mut proxy_out, proxy_in) = slot(initial);
        let (device_out, device_in) = slot(DeviceSample::default());
        let workspace = Workspace { scale: config.workspace_scale, offset: config.workspace_offset.unwrap_or(DVec3::NAN) };
        let device_name = device.name().to_string();
        let (log, log_writer) = match &config.log {
            HapticLog::Off => (LogSink::Off, None),
            HapticLog::Memory => (LogSink::Memory(Chunked::default()), None),
            HapticLog::Csv(path) => {
                let (mut tx, writer) = LogWriter::create(path).map_err(|e| bad(format!("cannot write {}: {e}", path.display())))?;
                tx.set_lossless(mode == Mode::Lockstep);
                (LogSink::Stream(tx), Some(writer))
            }
        };
        let core = Box::new(HapticCore {
            device,
            gains,
            workspace,
            auto_offset: Some(rs.position),
            safety: SafetyFilter::new(limits, config.safety),
            // The controller's damping is bounded by ten times the larger of the damping in use and the
            // critical damping of the proxy on the coupling spring.
            // f32 dt: 1 ms is 1.0000000475e-3 s.
            local: (config.local_model && model.solver().dt as f64 > haptic_dt * (1.0 + 1e-6))
                .then(|| LocalProxy::new(rb.mass, model.solver().gravity.as_dvec3(), model.solver().dt as f64)),
            passivity: PassivityObserver {
                force_rate: limits.max_force_rate,
                torque_rate: limits.max_torque_rate,
                ..PassivityObserver::new(
                    config.passivity_controller,
                    10.0 * gains.b_t.max(2.0 * (gains.k_t * rb.mass).sqrt()),
                    10.0 * gains.b_r.max(2.0 * (gains.k_r * inertia_min).sqrt()),
                )
            },
            proxy_in,
            device_out,
            nominal: haptic_dt,
            first_tick: None,
            last_tick: None,
            periods: PeriodHistogram::new(config.rate_hz),
            log,
            ticks: 0,
            device_errors: 0,
            first_error: None,
            max_force: 0.0,
            max_torque: 0.0,
            last_pose: initial.pose,
            closed: false,
            priority: "lockstep",
        });
        let health = Arc::new(LoopHealth::default());
        let mut scheduling = None;
        let runner = match mode {
            Mode::Lockstep => {
                proxy_out.publish(initial);
                Runner::Lockstep { core, next_tick: state.time, pause: 0.0 }
            }
            Mode::RealTime => {
                let stop = Arc::new(AtomicBool::new(false));
                let epoch = Instant::now();
                proxy_out.publish(initial);
                let (tx, rx) = std::sync::mpsc::channel();
                let handle = spawn_haptic_thread(core, stop.clone(), epoch, haptic_dt, config.cpu, tx, health.clone())
                    .map_err(|e| bad(format!("cannot start the haptic thread: {e}")))?;
                // The thread says what scheduling it got before its first tick (rtkit may take a moment).
                scheduling = rx.recv_timeout(Duration::from_secs(5)).ok();
                Runner::Thread { handle: Some(handle), stop, epoch }
            }
        };
        Ok(Self {
            proxy_body: b,
            proxy_rigid: k,
            proxy_name: config.proxy.clone(),
            mass: rb.mass,
            gravity: model.solver().gravity.as_dvec3(),
            gravity_compensation: config.gravity_compensation,
            gains,
            limits,
            rate_hz: config.rate_hz,
            device_name,
            passivity_controller: config.passivity_controller,
            proxy_out,
            device_in,
            runner,
            steps: 0,
            workspace_scale: config.workspace_scale,
            log_writer,
            scheduling,
            health,
            contact: ContactEstimate::default(),
        })
    }

    /// How the haptic thread runs (None in lockstep). When it is not real-time,
    /// [`Scheduling::remedy`] is the line to show the user.
    pub fn scheduling(&self) -> Option<&Scheduling> {
        self.scheduling.as_ref()
    }

    /// Deadline misses of the real-time haptic thread so far (ticks more than 1.5 periods apart).
    pub fn deadline_misses(&self) -> u64 {
        self.health.deadline_misses.load(Ordering::Relaxed)
    }

    pub fn gains(&self) -> CouplingGains {
        self.gains
    }

    pub fn limits(&self) -> DeviceLimits {
        self.limits
    }

    pub fn proxy_body(&self) -> usize {
        self.proxy_body
    }

    /// The haptic clock now, s (simulated time plus pauses in lockstep, wall clock since start otherwise).
    pub fn clock(&self, state: &State) -> f64 {
        match &self.runner {
            Runner::Lockstep { pause, .. } => state.time + pause,
            Runner::Thread { epoch, .. } => epoch.elapsed().as_secs_f64(),
            Runner::Finished => state.time,
        }
    }

    /// The newest device sample (world frame) with what was sent to the device.
    pub fn device_sample(&mut self) -> DeviceSample {
        self.device_in.read().1
    }

    /// The newest device sample and the number of haptic ticks that published one so far (the loop's
    /// rate is its growth over time).
    pub fn device_ticks(&mut self) -> (u64, DeviceSample) {
        self.device_in.read()
    }

    /// The name of the device (`mouse`, `udp`, `dhd`, ...).
    pub fn device_name(&self) -> &str {
        &self.device_name
    }

    /// The coupling wrench on the proxy from the newest device state and the proxy's current state,
    /// saturated to the device limits, plus the weight compensation (eq. 8-9's device term).
    ///
    /// A tick without a device reading publishes the held target: the coupling then pulls the proxy
    /// towards the last pose with zero target velocity, so the proxy holds where it was. The weight is
    /// compensated only together with the coupling (a weightless proxy pressed into a body with nothing
    /// holding it would be thrown off), and before the haptic loop's first tick, when the proxy rests in
    /// its initial pose.
    pub fn wrench(&mut self, state: &State) -> ExternalWrench {
        let (seq, d) = self.device_in.read();
        let rs = &state.rigids[self.proxy_rigid];
        let mut w = Wrench::ZERO;
        // Before the first tick no device sample exists: the proxy rests in its initial pose.
        let mut compensate = seq == 0;
        if seq > 0 {
            let proxy = (Pose { position: rs.position, orientation: rs.orientation }, Twist { linear: rs.velocity, angular: rs.angular_velocity });
            let target = if d.valid { d.twist } else { Twist::default() };
            w = coupling_wrench(&self.gains, (&d.pose, &target), (&proxy.0, &proxy.1));
            // A non-finite coupling holds nothing, so nothing is compensated. (After Ctrl-C the run
            // ends with this step: the coupling is dropped, the weight still compensated.)
            compensate = w.is_finite();
            if !w.is_finite() || interrupted() {
                w = Wrench::ZERO;
            }
            w.force = w.force.clamp_length_max(self.limits.max_force);
            w.torque = w.torque.clamp_length_max(self.limits.max_torque);
        }
        if self.gravity_compensation && compensate {
            w.force -= self.gravity * self.mass;
        }
        ExternalWrench { body: self.proxy_body, force: w.force, torque: w.torque }
    }

    /// Publishes the proxy after a step (in lockstep, first runs the haptic ticks due before it).
    pub fn publish(&mut self, state: &State) {
        let rs = &state.rigids[self.proxy_rigid];
        let clock = self.clock(state);
        if let Runner::Lockstep { core, next_tick, pause } = &mut self.runner {
            let period = 1.0 / self.rate_hz;
            while *next_tick < state.time + *pause - 1e-12 {
                core.tick(*next_tick);
                *next_tick += period;
            }
        }
        let force = state.body_force[self.proxy_body];
        let contact_stiffness = self.contact.update(rs.position, force);
        // What the next step will apply (the device sample does not change before it in lockstep).
        let applied = self.wrench(state).force;
        let rs = &state.rigids[self.proxy_rigid];
        self.proxy_out.publish(ProxySample {
            clock,
            sim_time: state.time,
            pose: Pose { position: rs.position, orientation: rs.orientation },
            twist: Twist { linear: rs.velocity, angular: rs.angular_velocity },
            force,
            contact_stiffness,
            applied,
        });
    }

    /// One simulation step with the coupling applied, then publish.
    pub fn step(&mut self, model: &Model, state: &mut State) -> Result<(), StepError> {
        let inputs = Inputs { wrenches: vec![self.wrench(state)] };
        tactus_core::step(model, state, &inputs)?;
        self.steps += 1;
        self.publish(state);
        Ok(())
    }

    /// The simulation pauses for `seconds` (publishes nothing): in lockstep the haptic loop ticks on
    /// alone for that long; in real time this just sleeps.
    pub fn pause(&mut self, state: &State, seconds: f64) {
        match &mut self.runner {
            Runner::Lockstep { core, next_tick, pause } => {
                *pause += seconds;
                let period = 1.0 / self.rate_hz;
                while *next_tick < state.time + *pause - 1e-12 {
                    core.tick(*next_tick);
                    *next_tick += period;
                }
            }
            _ => std::thread::sleep(Duration::from_secs_f64(seconds.max(0.0))),
        }
    }

    /// In real time, sleeps until the wall clock reaches the simulated time `sim_time` (the simulation
    /// runs no faster than real time). Does nothing in lockstep.
    pub fn pace(&self, sim_time: f64) {
        if let Runner::Thread { epoch, .. } = &self.runner {
            let ahead = sim_time - epoch.elapsed().as_secs_f64();
            if ahead > 0.0 {
                std::thread::sleep(Duration::from_secs_f64(ahead));
            }
        }
    }

    /// Stops the haptic loop (zero wrench, device closed) and returns the statistics and the log.
    pub fn finish(mut self) -> HapticReport {
        self.finish_inner()
    }

    fn finish_inner(&mut self) -> HapticReport {
        let (mode, core, panicked) = match std::mem::replace(&mut self.runner, Runner::Finished) {
            Runner::Lockstep { core, .. } => ("lockstep", Some(core), false),
            Runner::Thread { mut handle, stop, .. } => {
                stop.store(true, Ordering::SeqCst);
                match handle.take().and_then(|h| h.join().ok()) {
                    Some((core, panicked)) => ("realtime", Some(core), panicked),
                    None => ("realtime", None, true),
                }
            }
            Runner::Finished => ("finished", None, false),
        };
        let mut stats = HapticStats {
            device: self.device_name.clone(),
            mode: mode.into(),
            proxy: self.proxy_name.clone(),
            rate_hz: self.rate_hz,
            passivity_controller: self.passivity_controller,
            simulation_steps: self.steps,
            gains: Some(self.gains),
            limits: Some(self.limits),
            ..Default::default()
        };
        stats.scheduling = self.scheduling.clone();
        let Some(mut core) = core else {
            // The core went with the thread's unwinding (its Drop sent zero wrench and closed the
            // device, and dropped its log sender): the writer writes what it got.
            stats.first_device_error = Some("the haptic thread panicked".into());
            stats.device_errors = 1;
            stats.thread_priority = self.scheduling.as_ref().map_or("unknown".into(), |s| s.policy.clone());
            if let Some(w) = self.log_writer.take() {
                let out = w.finish();
                stats.log_rows_written = out.rows_written;
                stats.log_error = out.error;
            }
            return HapticReport { stats, log: Vec::new() };
        };
        core.shutdown();
        stats.ticks = core.ticks;
        stats.thread_priority = core.priority.to_string();
        stats.set_period_histogram(&core.periods, core.first_tick.unwrap_or(0.0), core.last_tick.unwrap_or(0.0));
        let c = core.safety.counters;
        stats.watchdog_trips = c.watchdog_trips;
        stats.device_silent_ticks = c.silent_ticks;
        stats.device_fades = c.device_fades;
        stats.nonfinite_wrenches = c.nonfinite;
        stats.saturated_ticks = c.saturated;
        stats.rate_limited_ticks = c.rate_limited;
        stats.device_errors = core.device_errors;
        stats.first_device_error = core.first_error.clone();
        if panicked {
            stats.device_errors += 1;
            stats.first_device_error.get_or_insert_with(|| "the haptic thread panicked".into());
        }
        stats.passivity_energy_final_j = core.passivity.energy();
        stats.passivity_energy_min_j = core.passivity.min_energy;
        stats.passivity_controller_active_ticks = core.passivity.active_ticks;
        stats.max_force_sent_n = core.max_force;
        stats.max_torque_sent_nm = core.max_torque;
        // The automatic offset is unset (NaN) when the device never gave a reading.
        stats.workspace = core.workspace.offset.is_finite().then_some(Workspace { scale: self.workspace_scale, offset: core.workspace.offset });
        stats.device_counters = core.device.counters().into_iter().map(|(k, v)| (k.to_string(), v)).collect();
        let log = match std::mem::replace(&mut core.log, LogSink::Off) {
            LogSink::Off => Vec::new(),
            LogSink::Memory(c) => c.to_vec(),
            LogSink::Stream(tx) => {
                stats.log_rows_dropped = tx.dropped();
                drop(tx);
                if let Some(w) = self.log_writer.take() {
                    let out = w.finish();
                    stats.log_rows_written = out.rows_written;
                    stats.log_error = out.error;
                }
                Vec::new()
            }
        };
        HapticReport { stats, log }
    }
}

impl Drop for HapticSession {
    fn drop(&mut self) {
        if !matches!(self.runner, Runner::Finished) {
            let _ = self.finish_inner();
        }
    }
}

/// The haptic thread: ticks on an absolute schedule (start + n·period); sleeps between ticks; when
/// late by more than a period it skips ahead rather than bursting. First it pins itself, raises its
/// scheduling and locks its memory ([`crate::priority::prepare_current_thread`]) and reports what it got.
fn spawn_haptic_thread(
    mut core: Box<HapticCore>,
    stop: Arc<AtomicBool>,
    epoch: Instant,
    period: f64,
    cpu: Option<usize>,
    report: std::sync::mpsc::Sender<Scheduling>,
    health: Arc<LoopHealth>,
) -> std::io::Result<JoinHandle<(Box<HapticCore>, bool)>> {
    std::thread::Builder::new().name("tactus-haptic".into()).spawn(move || {
        let scheduling = crate::priority::prepare_current_thread(cpu, 1.0 / period);
        core.priority = match scheduling.policy.as_str() {
            "fifo" => "fifo",
            "rr" => "rr",
            "nice" => "nice",
            _ => "normal",
        };
        let _ = report.send(scheduling);
        // A panic hook waits for this thread's zero wrench (crate::signals).
        let live = crate::signals::LiveLoop::register();
        // A panic in a tick is caught here, after the panic hook ran: the core then sends zero wrench,
        // closes the device and goes back to the session with its statistics (were the catch to fail,
        // the core's Drop would do the same during the unwinding).
        let looped = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let mut next = 0.0f64;
            while !stop.load(Ordering::Relaxed) {
                let now = epoch.elapsed().as_secs_f64();
                if now < next {
                    let wait = next - now;
                    if wait > 150e-6 {
                        std::thread::sleep(Duration::from_secs_f64(wait - 100e-6));
                    } else {
                        std::hint::spin_loop();
                        std::thread::yield_now();
                    }
                    continue;
                }
                core.tick(now);
                live.after_tick();
                health.deadline_misses.store(core.periods.misses(), Ordering::Relaxed);
                next += period;
                if now - next > period {
                    next = now + period;
                }
            }
        }));
        core.shutdown();
        drop(live);
        (core, looped.is_err())
    })
}
