//! The one loop that steps a world, shared by `run`, `render`, `validate`, `view` and `bench`
//! (docs/architecture.md, "The driver loop").
//!
//! A [`Driver`] owns the backend (which owns the model and the state; [`make_backend`] chooses it), the
//! step inputs and the optional haptic session. [`Driver::advance`] takes one step:
//!
//! 1. the device wrench: the haptic session's coupling wrench on the proxy (eq. 8-9's device term);
//! 2. the step, through the backend;
//! 3. the publication of the proxy to the haptic thread (and pacing to the wall clock in real time);
//! 4. the observers ([`Observer`]: frames, probe CSV, rendered frames, the viewer's snapshot, progress);
//! 5. the stop conditions: the end of the duration, a signal or a panic elsewhere (`watch_signals`),
//!    divergence (the step's [`StepError`], returned as [`DriverError::Step`]).
//!
//! A command is a set of observers and options, never a new loop; a backend is a new member of
//! [`BackendChoice`], never a change here.

pub mod backend;
pub mod frames;
pub mod observer;
pub mod probes;
pub mod progress;
pub mod schedule;

pub use backend::{make_backend, make_backend_drawn, BackendChoice};
pub use observer::{from_fn, EachStep, Observer, Tick};

use tactus_core::{Backend, ExternalWrench, Inputs, Model, Stage, State, StepError};
use tactus_haptics::signals::{self, StopReason};
use tactus_haptics::HapticSession;

/// When the loop stops besides divergence, and how it paces itself.
#[derive(Clone, Debug, Default)]
pub struct DriverOptions {
    /// Stop once the state has taken this many steps ([`schedule::step_count`] of the duration); None:
    /// no end (the viewer, a benchmark).
    pub end_step: Option<u64>,
    /// Stop after a signal (SIGINT, SIGTERM, SIGHUP) or a panic in another thread during a run
    /// ([`tactus_haptics::signals`]).
    pub watch_signals: bool,
    /// Don't sleep until the wall clock reaches the simulated time after each step of a real-time
    /// haptic session (the viewer keeps its own clock).
    pub no_pacing: bool,
    /// Test hook (docs/reliability.md, `TACTUS_INJECT_FAULT=simulation-panic@N`): panic before step N.
    pub panic_before_step: Option<u64>,
    /// Step through the backend's pipelined path ([`Backend::submit`]): the step returns once it is
    /// submitted, the haptic session gets the proxy of the newest step back (`in_flight` steps old), and
    /// observers see that state. None (the default): every step waits for its results.
    pub pipeline: Option<Pipeline>,
}

/// How the pipelined path submits (docs/gpu.md, "Haptics with a GPU simulation").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pipeline {
    /// The most steps per submission (also capped by the backend's `max_steps_per_submission`).
    pub max_steps: u32,
    /// The pacing decides the steps per submission ([`schedule::steps_per_submission`]) in a real-time
    /// haptic session; otherwise (and with `false`) every submission takes `max_steps`.
    pub adaptive: bool,
}

/// The age of the proxy state the haptic loop was given, over the pipelined steps so far: how many
/// steps were in flight (submitted, not back) at each publication.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReadbackAge {
    pub publications: u64,
    pub mean_steps: f64,
    pub max_steps: u64,
    /// Steps per submission, mean over the submissions.
    pub mean_steps_per_submission: f64,
}

impl DriverOptions {
    /// Run for `steps` steps and stop.
    pub fn until(steps: u64) -> Self {
        DriverOptions { end_step: Some(steps), ..Default::default() }
    }
}

/// Where the loop stands after a step.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Status {
    /// No stop condition holds: the next step may be taken.
    Running,
    /// The end step is reached.
    Finished,
    /// A signal or a panic elsewhere stopped the run (with `watch_signals`): the reason, as
    /// [`signals::stop_reason`] gives it.
    Interrupted(Option<StopReason>),
}

/// Why a step could not be completed.
#[derive(Clone, Debug)]
pub enum DriverError {
    /// The step failed: divergence (body and step named) or a bad input.
    Step(StepError),
    /// An observer failed (an output could not be written).
    Output(String),
}

impl std::fmt::Display for DriverError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DriverError::Step(e) => e.fmt(f),
            DriverError::Output(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for DriverError {}

/// Steps a world: see the module's documentation.
pub struct Driver {
    backend: Box<dyn Backend>,
    /// The external wrenches of a step; its capacity is kept, so stepping never allocates.
    inputs: Inputs,
    haptics: Option<HapticSession>,
    /// Wrenches held at every step until changed (the Python API's `Body.apply_wrench`), at most one
    /// per body, in body order; they go into the inputs before the device wrench.
    applied: Vec<ExternalWrench>,
    options: DriverOptions,
    /// Steps per submission in the pipelined path (the pacing adapts it).
    steps_per_submission: u32,
    age: ReadbackAge,
    /// The step of the state the observers saw last (the pipelined path calls them once per state).
    last_observed: u64,
}

impl Driver {
    pub fn new(backend: Box<dyn Backend>, options: DriverOptions) -> Self {
        let mut inputs = Inputs::default();
        inputs.wrenches.reserve(1);
        let steps_per_submission = options.pipeline.map_or(1, |p| if p.adaptive { 1 } else { p.max_steps.max(1) });
        Driver { backend, inputs, haptics: None, applied: Vec::new(), options, steps_per_submission, age: ReadbackAge::default(), last_observed: u64::MAX }
    }

    pub fn model(&self) -> &Model {
        self.backend.model()
    }

    /// The host state: time, step, rigid bodies and body wrenches current; particle arrays as of the
    /// last [`Driver::sync`].
    pub fn state(&self) -> &State {
        self.backend.state()
    }

    /// Brings the particle arrays of [`Driver::state`] up to date.
    pub fn sync(&mut self) {
        self.backend.sync();
    }

    pub fn backend(&self) -> &dyn Backend {
        &*self.backend
    }

    /// The backend, for edits between steps (the viewer's materials).
    pub fn backend_mut(&mut self) -> &mut dyn Backend {
        &mut *self.backend
    }

    pub fn options(&self) -> &DriverOptions {
        &self.options
    }

    /// The options, to change between steps (the Python API's pacing of a haptic session).
    pub fn options_mut(&mut self) -> &mut DriverOptions {
        &mut self.options
    }

    /// Holds `wrench` on `body` at every following step until changed (None: removes it); applied
    /// before the device wrench (eq. 8-9's external term). Allocates here, never in a step.
    pub fn set_applied_wrench(&mut self, body: usize, wrench: Option<ExternalWrench>) {
        self.applied.retain(|w| w.body != body);
        if let Some(w) = wrench {
            let at = self.applied.partition_point(|a| a.body < body);
            self.applied.insert(at, ExternalWrench { body, ..w });
        }
        let room = self.applied.len() + 1;
        self.inputs.wrenches.reserve(room.saturating_sub(self.inputs.wrenches.len()));
    }

    /// The wrenches held by [`Driver::set_applied_wrench`], in body order.
    pub fn applied_wrenches(&self) -> &[ExternalWrench] {
        &self.applied
    }

    /// The age of the proxy states published so far in the pipelined path (all zero otherwise).
    pub fn readback_age(&self) -> ReadbackAge {
        self.age
    }

    /// Waits for the steps in flight (pipelined path): afterwards the state is that of every step
    /// submitted. [`Driver::run`] does this when it stops.
    pub fn settle(&mut self) -> Result<(), DriverError> {
        self.backend.settle().map_err(DriverError::Step)
    }

    /// From now on every step applies `session`'s coupling wrench and publishes the proxy to it.
    pub fn attach_haptics(&mut self, session: HapticSession) {
        self.inputs.wrenches.reserve(1);
        self.haptics = Some(session);
    }

    pub fn haptics(&self) -> Option<&HapticSession> {
        self.haptics.as_ref()
    }

    pub fn haptics_mut(&mut self) -> Option<&mut HapticSession> {
        self.haptics.as_mut()
    }

    /// Detaches the haptic session (to finish it: zero wrench, device closed).
    pub fn take_haptics(&mut self) -> Option<HapticSession> {
        self.haptics.take()
    }

    /// The start of a run: the forces of the initial state (so the outputs at t = 0 mean something),
    /// then `observers` at t = 0.
    pub fn start(&mut self, observers: &mut [&mut dyn Observer]) -> Result<(), String> {
        self.backend.compute_forces();
        self.observe(observers)
    }

    /// Calls `observers` at the current state, as at the start (not after a step); the first error is
    /// returned after all have run.
    pub fn observe(&mut self, observers: &mut [&mut dyn Observer]) -> Result<(), String> {
        self.notify(observers, false)
    }

    fn notify(&mut self, observers: &mut [&mut dyn Observer], stepped: bool) -> Result<(), String> {
        self.last_observed = self.backend.state().step;
        let mut tick = Tick::new(&mut *self.backend, self.haptics.as_mut(), stepped);
        let mut result = Ok(());
        for o in observers.iter_mut() {
            if let Err(e) = o.observe(&mut tick) {
                if result.is_ok() {
                    result = Err(e);
                }
            }
        }
        result
    }

    /// The stop condition at the current state: the end step first, then (with `watch_signals`) a
    /// signal or a panic elsewhere.
    pub fn status(&self) -> Status {
        if self.options.end_step.is_some_and(|end| self.state().step >= end) {
            return Status::Finished;
        }
        if self.options.watch_signals && signals::interrupted() {
            return Status::Interrupted(signals::stop_reason());
        }
        Status::Running
    }

    /// One step: device wrench, step, publish, observers; then the stop condition ([`Driver::status`]).
    /// A step that fails leaves the state as the step left it and calls no observer.
    pub fn advance(&mut self, observers: &mut [&mut dyn Observer]) -> Result<Status, DriverError> {
        self.advance_observed(observers, &mut |_| {})
    }

    /// [`Driver::advance`], calling `done(stage)` as each stage of the step finishes (`tactus bench`
    /// times the stages so).
    pub fn advance_observed(&mut self, observers: &mut [&mut dyn Observer], done: &mut dyn FnMut(Stage)) -> Result<Status, DriverError> {
        let next = self.state().step + 1;
        if self.options.panic_before_step == Some(next) {
            panic!("injected fault: the simulation panics before step {next}");
        }
        self.inputs.wrenches.clear();
        self.inputs.wrenches.extend_from_slice(&self.applied);
        if let Some(h) = &mut self.haptics {
            self.inputs.wrenches.push(h.wrench(self.backend.state()));
        }
        if self.options.pipeline.is_some() {
            return self.advance_pipelined(observers, done);
        }
        self.backend.step(&self.inputs, done).map_err(DriverError::Step)?;
        if let Some(h) = &mut self.haptics {
            h.publish(self.backend.state());
            if !self.options.no_pacing && !signals::interrupted() {
                h.pace(self.backend.state().time);
            }
        }
        self.notify(observers, true).map_err(DriverError::Output)?;
        Ok(self.status())
    }

    /// The pipelined step: submit k steps (the inputs held over them) without waiting, publish the
    /// newest state back to the haptic session, pace to the submitted steps' time (the device works
    /// meanwhile), observers (once per state: not again when no step came back since). At the end step,
    /// or when interrupted, the steps in flight are then settled, published and observed, so observers
    /// see every step once with one step per submission, and the last state observed is the end step's.
    fn advance_pipelined(&mut self, observers: &mut [&mut dyn Observer], done: &mut dyn FnMut(Stage)) -> Result<Status, DriverError> {
        let cap = self.options.pipeline.map_or(1, |p| p.max_steps).min(self.backend.max_steps_per_submission()).max(1);
        let submitted = self.state().step + self.backend.in_flight();
        let left = self.options.end_step.map_or(u64::MAX, |end| end.saturating_sub(submitted)).max(1);
        let k = self.steps_per_submission.clamp(1, cap).min(left.min(u32::MAX as u64) as u32);
        self.backend.submit(&self.inputs, k).map_err(DriverError::Step)?;
        for s in Stage::ALL {
            done(s);
        }
        let in_flight = self.backend.in_flight();
        let a = &mut self.age;
        a.mean_steps = (a.mean_steps * a.publications as f64 + in_flight as f64) / (a.publications + 1) as f64;
        a.mean_steps_per_submission = (a.mean_steps_per_submission * a.publications as f64 + k as f64) / (a.publications + 1) as f64;
        a.max_steps = a.max_steps.max(in_flight);
        a.publications += 1;
        if let Some(h) = &mut self.haptics {
            let state = self.backend.state();
            h.publish(state);
            let dt = self.backend.model().solver().dt as f64;
            // The simulated time of the steps submitted: the device works while the loop waits for it.
            let submitted_time = state.time + in_flight as f64 * dt;
            let realtime = h.scheduling().is_some();
            if realtime && !self.options.no_pacing && !signals::interrupted() {
                let ahead = submitted_time - h.clock(state);
                if self.options.pipeline.is_some_and(|p| p.adaptive) {
                    self.steps_per_submission = schedule::steps_per_submission(k, ahead, dt, cap);
                }
                h.pace(submitted_time);
            }
        }
        if self.state().step != self.last_observed {
            self.notify(observers, true).map_err(DriverError::Output)?;
        }
        let submitted = submitted + k as u64;
        let ending = self.options.end_step.is_some_and(|end| submitted >= end) || (self.options.watch_signals && signals::interrupted());
        if ending && self.backend.in_flight() > 0 {
            self.backend.settle().map_err(DriverError::Step)?;
            if let Some(h) = &mut self.haptics {
                h.publish(self.backend.state());
            }
            self.notify(observers, true).map_err(DriverError::Output)?;
        }
        Ok(self.status())
    }

    /// Steps until a stop condition holds (none may hold at the start: then no step is taken) and
    /// returns it; a failed step or observer ends the loop with its error. Steps in flight (pipelined
    /// path) are settled before it returns.
    pub fn run(&mut self, observers: &mut [&mut dyn Observer]) -> Result<Status, DriverError> {
        let mut status = self.status();
        while status == Status::Running {
            status = self.advance(observers)?;
        }
        self.settle()?;
        Ok(status)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use tactus_core::{BodyDesc, CpuBackend, Inputs, MaterialDesc, MatterState, SceneDesc, Shape, WorldDesc};

    /// A falling drop of water: a few particles, far from the domain's walls.
    fn drop_of_water() -> (Model, State) {
        let water = MaterialDesc { density: 1000.0, viscosity: 0.5, ..Default::default() };
        let body = BodyDesc::new("water", MatterState::Fluid, Shape::Box { half_extents: Vec3::splat(0.05) }, Vec3::ZERO, water);
        let world = WorldDesc { spacing: 0.025, domain_min: Vec3::splat(-2.0), domain_max: Vec3::splat(2.0), ..Default::default() };
        tactus_core::build(&SceneDesc { world, bodies: vec![body] }).unwrap()
    }

    /// The CPU backend, counting the read-backs asked of it; with `fail_at`, that step fails as a lost
    /// GPU's does (`StepError::Backend`), before anything of it runs.
    struct Counting {
        cpu: CpuBackend,
        syncs: std::sync::Arc<std::sync::atomic::AtomicUsize>,
        fail_at: Option<u64>,
    }

    impl Backend for Counting {
        fn name(&self) -> String {
            self.cpu.name()
        }
        fn model(&self) -> &Model {
            self.cpu.model()
        }
        fn model_mut(&mut self) -> &mut Model {
            self.cpu.model_mut()
        }
        fn compute_forces(&mut self) {
            self.cpu.compute_forces()
        }
        fn step(&mut self, inputs: &Inputs, done: &mut dyn FnMut(Stage)) -> Result<(), StepError> {
            let step = self.cpu.state().step + 1;
            if self.fail_at == Some(step) {
                return Err(StepError::Backend { backend: self.name(), step, message: "GPU device error: device lost".into() });
            }
            self.cpu.step(inputs, done)
        }
        fn state(&self) -> &State {
            self.cpu.state()
        }
        fn sync(&mut self) {
            self.syncs.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            self.cpu.sync()
        }
        fn state_mut(&mut self) -> &mut State {
            self.cpu.state_mut()
        }
    }

    /// The same steps through the driver as through `tactus_core::step`: bit for bit the same state.
    #[test]
    fn the_driver_steps_as_the_core_does() {
        let (model, mut state) = drop_of_water();
        let mut driver = Driver::new(make_backend(model.clone(), state.clone(), BackendChoice::Cpu).unwrap(), DriverOptions::until(20));
        assert_eq!(driver.run(&mut []).unwrap(), Status::Finished);
        for _ in 0..20 {
            tactus_core::step(&model, &mut state, &Inputs::default()).unwrap();
        }
        assert_eq!((driver.state().step, driver.state().time), (state.step, state.time));
        assert_eq!(driver.state().position, state.position);
        assert_eq!(driver.state().velocity, state.velocity);
        // The drop falls: 20 steps moved it.
        assert!(driver.state().position[0].y < model.particles().rest_position[0].y);
    }

    /// A held wrench goes into every step's inputs until removed: the same state, bit for bit, as the
    /// core stepping with that wrench; setting it again replaces it (one per body).
    #[test]
    fn an_applied_wrench_is_held_until_removed() {
        let mut world = WorldDesc { spacing: 0.025, gravity: Vec3::ZERO, domain_min: Vec3::splat(-2.0), domain_max: Vec3::splat(2.0), ..Default::default() };
        world.dt = Some(1.0e-3);
        let block = BodyDesc::new("block", MatterState::Rigid, Shape::Box { half_extents: Vec3::splat(0.05) }, Vec3::ZERO, MaterialDesc { density: 1000.0, ..Default::default() });
        let (model, mut state) = tactus_core::build(&SceneDesc { world, bodies: vec![block] }).unwrap();
        let mut driver = Driver::new(make_backend(model.clone(), state.clone(), BackendChoice::Cpu).unwrap(), DriverOptions::until(10));
        let push = ExternalWrench { body: 0, force: glam::DVec3::new(0.5, -0.2, 0.1), torque: glam::DVec3::new(0.0, 0.0, 0.01) };
        driver.set_applied_wrench(0, Some(ExternalWrench { force: glam::DVec3::X, ..push }));
        driver.set_applied_wrench(0, Some(push));
        assert_eq!(driver.applied_wrenches(), &[push]);
        assert_eq!(driver.run(&mut []).unwrap(), Status::Finished);
        let inputs = Inputs { wrenches: vec![push] };
        for _ in 0..10 {
            tactus_core::step(&model, &mut state, &inputs).unwrap();
        }
        assert_eq!(driver.state().rigids[0].velocity, state.rigids[0].velocity);
        assert_eq!(driver.state().rigids[0].angular_velocity, state.rigids[0].angular_velocity);
        assert!(state.rigids[0].velocity.x > 0.0, "the wrench pushed the block");
        // Removed: the block coasts (no gravity, nothing to touch).
        driver.set_applied_wrench(0, None);
        assert!(driver.applied_wrenches().is_empty());
        let v = driver.state().rigids[0].velocity;
        driver.options_mut().end_step = Some(20);
        driver.run(&mut []).unwrap();
        assert_eq!(driver.state().rigids[0].velocity, v);
    }

    /// Observers see t = 0 once (not stepped), then every step; the end step stops the loop, and a
    /// duration of zero steps takes none.
    #[test]
    fn observers_see_the_start_and_every_step_until_the_end() {
        let (model, state) = drop_of_water();
        let dt = model.solver().dt as f64;
        let mut driver = Driver::new(make_backend(model.clone(), state.clone(), BackendChoice::Cpu).unwrap(), DriverOptions::until(5));
        let mut seen = Vec::new();
        let mut record = from_fn(|tick| {
            seen.push((tick.state().step, tick.stepped()));
            Ok(())
        });
        driver.start(&mut [&mut record]).unwrap();
        assert_eq!(driver.run(&mut [&mut record]).unwrap(), Status::Finished);
        assert_eq!(seen, vec![(0, false), (1, true), (2, true), (3, true), (4, true), (5, true)]);
        assert!((driver.state().time - 5.0 * dt).abs() < 1e-12);
        let mut none = Driver::new(make_backend(model, state, BackendChoice::Cpu).unwrap(), DriverOptions::until(0));
        assert_eq!(none.run(&mut []).unwrap(), Status::Finished);
        assert_eq!(none.state().step, 0);
    }

    /// A failing observer ends the run at the step it failed, with its message; every observer of that
    /// step still ran.
    #[test]
    fn a_failing_observer_ends_the_run_with_its_message() {
        let (model, state) = drop_of_water();
        let mut driver = Driver::new(make_backend(model, state, BackendChoice::Cpu).unwrap(), DriverOptions::until(100));
        let mut fails = from_fn(|tick| if tick.state().step == 3 { Err("cannot write frame 3".to_string()) } else { Ok(()) });
        let mut after = 0;
        let mut counts = from_fn(|_| {
            after += 1;
            Ok(())
        });
        let e = driver.run(&mut [&mut fails, &mut counts]).unwrap_err();
        assert!(matches!(&e, DriverError::Output(m) if m == "cannot write frame 3"), "{e}");
        assert_eq!((driver.state().step, after), (3, 3));
    }

    /// Particle arrays are read back once per tick however many observers ask, and not at all when none
    /// does.
    #[test]
    fn sync_happens_once_per_tick_and_only_when_asked() {
        let (model, state) = drop_of_water();
        let syncs = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let backend = Counting { cpu: CpuBackend::new(model, state), syncs: syncs.clone(), fail_at: None };
        let mut driver = Driver::new(Box::new(backend), DriverOptions::until(4));
        let mut quiet = from_fn(|tick| {
            let _ = tick.state().time;
            Ok(())
        });
        driver.run(&mut [&mut quiet]).unwrap();
        assert_eq!(syncs.load(std::sync::atomic::Ordering::Relaxed), 0);
        let mut a = from_fn(|tick| {
            tick.sync();
            Ok(())
        });
        let mut b = from_fn(|tick| {
            tick.sync();
            Ok(())
        });
        driver.options.end_step = Some(8);
        driver.run(&mut [&mut a, &mut b]).unwrap();
        assert_eq!(syncs.load(std::sync::atomic::Ordering::Relaxed), 4);
    }

    /// A backend that fails inside a step (a lost GPU) ends the run with `StepError::Backend` at that
    /// step: the state stays at the last good step, no observer sees the failed one, and the message
    /// names the backend, the step and the cause.
    #[test]
    fn a_backend_failure_ends_the_run_naming_the_backend_and_the_step() {
        let (model, state) = drop_of_water();
        let syncs = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let backend = Counting { cpu: CpuBackend::new(model, state), syncs, fail_at: Some(4) };
        let mut driver = Driver::new(Box::new(backend), DriverOptions::until(10));
        let mut seen = Vec::new();
        let mut record = from_fn(|tick| {
            seen.push(tick.state().step);
            Ok(())
        });
        let e = driver.run(&mut [&mut record]).unwrap_err();
        assert!(matches!(&e, DriverError::Step(StepError::Backend { step: 4, .. })), "{e}");
        assert_eq!(e.to_string(), format!("the backend ({}) failed at step 4: GPU device error: device lost", driver.backend().name()));
        assert_eq!((driver.state().step, seen), (3, vec![1, 2, 3]));
    }
}
