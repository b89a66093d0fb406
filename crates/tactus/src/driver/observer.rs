//! What watches a run: every output of a command (VTU frames, probe CSV, rendered frames, the viewer's
//! snapshot, a progress bar, a validation's record) is an [`Observer`] the driver calls after each step.

use tactus_core::{Backend, Model, State};
use tactus_haptics::HapticSession;

/// One observation of the world: after a step, or once at the start (t = 0, [`Tick::stepped`] false).
///
/// [`Tick::state`] is always current in time, step, rigid bodies and body wrenches; the particle arrays
/// (positions, velocities, densities, rotations, ...) are current only after [`Tick::sync`], which an
/// observer calls when it reads them (a frame to write or draw). The read-back happens once per tick
/// however many observers ask.
pub struct Tick<'a> {
    backend: &'a mut dyn Backend,
    synced: bool,
    stepped: bool,
    /// The haptic session, when the run has one (the viewer reads the device's sample from it).
    pub haptics: Option<&'a mut HapticSession>,
}

impl<'a> Tick<'a> {
    pub(crate) fn new(backend: &'a mut dyn Backend, haptics: Option<&'a mut HapticSession>, stepped: bool) -> Self {
        Tick { backend, synced: false, stepped, haptics }
    }

    pub fn model(&self) -> &Model {
        self.backend.model()
    }

    /// The host state; particle arrays as of the last [`Tick::sync`].
    pub fn state(&self) -> &State {
        self.backend.state()
    }

    /// Brings the particle arrays of [`Tick::state`] up to date (nothing on the CPU).
    pub fn sync(&mut self) {
        if !self.synced {
            self.backend.sync();
            self.synced = true;
        }
    }

    /// Whether a step was just taken (false at the start, before the first step).
    pub fn stepped(&self) -> bool {
        self.stepped
    }

    /// The simulated time step, s.
    pub fn dt(&self) -> f64 {
        self.backend.model().solver().dt as f64
    }
}

/// Something that watches a run. An error ends the run (the driver reports the first one).
pub trait Observer {
    fn observe(&mut self, tick: &mut Tick<'_>) -> Result<(), String>;
}

/// An optional observer (`--render` given or not) observes when present.
impl<T: Observer> Observer for Option<T> {
    fn observe(&mut self, tick: &mut Tick<'_>) -> Result<(), String> {
        match self {
            Some(o) => o.observe(tick),
            None => Ok(()),
        }
    }
}

/// A closure as an observer of the steps (not of the start): `f(step)` after each, e.g. a caller's
/// progress callback.
pub struct EachStep<F: FnMut(u64)>(pub F);

impl<F: FnMut(u64)> Observer for EachStep<F> {
    fn observe(&mut self, tick: &mut Tick<'_>) -> Result<(), String> {
        if tick.stepped() {
            (self.0)(tick.state().step);
        }
        Ok(())
    }
}

/// A closure as an observer: `f(tick)` at every observation.
pub struct FnObserver<F: FnMut(&mut Tick<'_>) -> Result<(), String>>(F);

impl<F: FnMut(&mut Tick<'_>) -> Result<(), String>> Observer for FnObserver<F> {
    fn observe(&mut self, tick: &mut Tick<'_>) -> Result<(), String> {
        (self.0)(tick)
    }
}

/// An observer that calls `f(tick)` at every observation.
pub fn from_fn<F: FnMut(&mut Tick<'_>) -> Result<(), String>>(f: F) -> FnObserver<F> {
    FnObserver(f)
}
