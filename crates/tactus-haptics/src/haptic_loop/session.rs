//! The simulation thread's end of the haptic exchange, [`HapticSession`].
//!
//! Each simulation step ([`HapticSession::wrench`], then [`HapticSession::publish`]): the coupling
//! from the newest device state and the current proxy state (saturated to the device's limits) is
//! applied to the proxy as an external wrench (eq. 8-9), with the proxy's weight compensated unless
//! configured otherwise; after the step the proxy state is published.

use glam::DVec3;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tactus_core::{ExternalWrench, Inputs, MatterState, Model, State, StepError};

use super::config::{HapticConfig, HapticError, HapticLog, Mode};
use super::tick::{Chunked, DeviceSample, HapticCore, LogSink, LoopHealth, ProxySample};
use crate::coupling::{coupling_wrench, principal_moments, CouplingGains, Workspace};
use crate::device::{Device, DeviceLimits, Pose, Twist, Wrench};
use crate::local_model::{ContactEstimate, LocalProxy};
use crate::log_writer::LogWriter;
use crate::passivity::PassivityObserver;
use crate::priority::Scheduling;
use crate::report::{HapticStats, LogRow, PeriodHistogram};
use crate::safety::SafetyFilter;
use crate::signals::interrupted;
use crate::slots::{slot, SlotReader, SlotWriter};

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
        let initial = ProxySample { clock: 0.0, sim_time: state.time, pose: Pose::from(rs), twist: Twist::from(rs), ..Default::default() };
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
            local: (config.local_model && local_model_helps(model.solver().dt as f64, haptic_dt))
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
            let proxy = (Pose::from(rs), Twist::from(rs));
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
            pose: Pose::from(rs),
            twist: Twist::from(rs),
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


/// Whether the haptic loop renders the local proxy model between samples (`local_model.rs`): when a
/// simulation step is longer than the haptic period, and also when it is shorter but does not divide it
/// (0.45 ms against 1 ms): then the newest sample is 0 to dt old at a tick, by a pattern that beats with
/// the tick, and holding it makes the felt force ripple at the beat. With a whole number of steps per
/// tick every tick has a fresh sample and the model changes nothing. (f32 dt: 1 ms is 1.0000000475e-3 s.)
pub(crate) fn local_model_helps(dt: f64, haptic_dt: f64) -> bool {
    let steps_per_tick = haptic_dt / dt;
    dt > haptic_dt * (1.0 + 1e-6) || (steps_per_tick - steps_per_tick.round()).abs() > 1e-3 * steps_per_tick
}

#[cfg(test)]
mod tests {
    use super::local_model_helps;

    #[test]
    fn the_local_model_runs_unless_whole_steps_fill_a_tick() {
        let tick = 1e-3;
        // A step longer than the tick, or one that does not divide it: the newest sample ages between ticks.
        assert!(local_model_helps(2e-3, tick) && local_model_helps(0.454e-3, tick) && local_model_helps(0.3e-3, tick));
        // 1, 2 or 4 steps per tick (1 ms in f32 is 1.0000000475e-3 s): a fresh sample at every tick.
        assert!(!local_model_helps(1e-3f32 as f64, tick) && !local_model_helps(0.5e-3f32 as f64, tick) && !local_model_helps(0.25e-3, tick));
    }
}
