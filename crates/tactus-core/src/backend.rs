//! The seam between whatever drives a world (the `tactus` driver loop, the Python API) and whatever
//! advances it: the CPU step of this crate, or another backend (a GPU one, `crates/tactus-gpu`).
//!
//! A backend owns the model and the state. Its host [`State`] is always current in the cheap parts the
//! haptic loop and the probes read every step (`time`, `step`, `rigids`, `body_force`, `body_torque`);
//! the particle arrays (positions, velocities, densities, ...) are current after [`Backend::sync`], which
//! an observer calls only when it needs them (a frame to write or draw). On the CPU they always are.

use crate::model::Model;
use crate::state::State;
use crate::step::{compute_forces, step_observed, Inputs, Stage, StepError};

/// Something that advances a world by one step of `model().dt`.
pub trait Backend: Send {
    /// What runs the step, for reports: `cpu`, or the GPU adapter's name.
    fn name(&self) -> String;
    /// The model being simulated (never changes during a run).
    fn model(&self) -> &Model;
    /// The model for editing between steps (the viewer's material sliders); a device backend uploads
    /// what changed before its next step.
    fn model_mut(&mut self) -> &mut Model;
    /// Stages 1-3 at the current positions without advancing time: the densities, forces and body
    /// wrenches of the initial state, for the outputs at t = 0 (a step computes them itself otherwise).
    fn compute_forces(&mut self);
    /// One step with `inputs` (the external wrenches of the haptic coupling); `done(stage)` is called as
    /// each stage of the step finishes (profiling).
    fn step(&mut self, inputs: &Inputs, done: &mut dyn FnMut(Stage)) -> Result<(), StepError>;
    /// The host state: time, step, rigid bodies and body wrenches current; particle arrays as of the last
    /// [`Backend::sync`].
    fn state(&self) -> &State;
    /// Bring the host copy of the particle arrays up to date (a read-back on a GPU; nothing on the CPU).
    fn sync(&mut self);
    /// The host state for editing between steps (the viewer's reset); a device backend uploads it again
    /// before its next step. Call [`Backend::sync`] first to edit current particle data.
    fn state_mut(&mut self) -> &mut State;

    /// The pipelined path of a real-time loop (the driver's `DriverOptions::pipeline`): `steps` steps
    /// with `inputs` (held over them), returning once they are submitted, without waiting for their
    /// results. Afterwards [`Backend::state`] may lag behind the
    /// submitted steps by [`Backend::in_flight`] steps: it is then the whole state of an earlier step
    /// (time, step, rigids and body wrenches consistent with each other), never a mix.
    /// [`Backend::settle`] (and `step`, `sync`, `state_mut`, `compute_forces`) waits for the steps in
    /// flight, after which the contract of `step` holds again. The default steps synchronously.
    fn submit(&mut self, inputs: &Inputs, steps: u32) -> Result<(), StepError> {
        for _ in 0..steps {
            self.step(inputs, &mut |_| {})?;
        }
        Ok(())
    }
    /// Steps submitted whose results are not in [`Backend::state`] yet (0 on the CPU).
    fn in_flight(&self) -> u64 {
        0
    }
    /// Waits for the steps in flight; returns the error of one that failed (divergence).
    fn settle(&mut self) -> Result<(), StepError> {
        Ok(())
    }
    /// The most steps one [`Backend::submit`] usefully takes (1: nothing is gained by batching).
    fn max_steps_per_submission(&self) -> u32 {
        1
    }
    /// Wall time from a submission to the host having its result, over the run so far (None where
    /// the step is synchronous).
    fn readback_latency(&self) -> Option<ReadbackLatency> {
        None
    }
}

/// What [`Backend::readback_latency`] measured: submissions taken back, steps per submission, and the
/// wall time from each submission to the host having its result.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReadbackLatency {
    pub submissions: u64,
    pub steps: u64,
    pub mean_ms: f64,
    pub max_ms: f64,
}

/// The CPU step of this crate ([`step_observed`]), parallel with rayon.
pub struct CpuBackend {
    model: Model,
    state: State,
}

impl CpuBackend {
    pub fn new(model: Model, state: State) -> Self {
        CpuBackend { model, state }
    }

    /// Give back the model and the state.
    pub fn into_parts(self) -> (Model, State) {
        (self.model, self.state)
    }
}

impl Backend for CpuBackend {
    fn name(&self) -> String {
        "cpu".into()
    }

    fn model(&self) -> &Model {
        &self.model
    }

    fn model_mut(&mut self) -> &mut Model {
        &mut self.model
    }

    fn compute_forces(&mut self) {
        compute_forces(&self.model, &mut self.state);
    }

    fn step(&mut self, inputs: &Inputs, done: &mut dyn FnMut(Stage)) -> Result<(), StepError> {
        step_observed(&self.model, &mut self.state, inputs, done)
    }

    fn state(&self) -> &State {
        &self.state
    }

    fn sync(&mut self) {}

    fn state_mut(&mut self) -> &mut State {
        &mut self.state
    }
}

/// What another backend runs on the host exactly as the CPU step does, so both backends share one
/// definition: the rigid bodies' integration (eq. 8-9 on momenta, in f64) and the placing of their
/// particles, the friction stick rate, the divergence check that names body, step and particle, and tearing
/// (the CPU's bond-break rule and correction rebuild, on positions and rotations a device stress pass made).
pub mod host {
    pub use crate::solver::elastic::{tear_after_stress, tears};
    pub use crate::solver::friction::STICK_RATE;
    pub use crate::solver::rigid::{drift, kick, place_particles, set_particle_velocities, update_velocities};
    pub use crate::step::check_divergence;
}
