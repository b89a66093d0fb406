//! The progress bar of a headless run as an observer.

use super::observer::{Observer, Tick};
use crate::output::progress::RunProgress;

/// Moves a [`RunProgress`] bar after each step; [`Progress::finish`] draws it at the total.
pub struct Progress(pub RunProgress);

impl Progress {
    /// A bar for `total_steps` of `dt`; hidden unless `enabled` and stderr is a terminal.
    pub fn new(total_steps: u64, dt: f64, enabled: bool) -> Self {
        Progress(RunProgress::new(total_steps, dt, enabled))
    }

    pub fn finish(&mut self) {
        self.0.finish();
    }
}

impl Observer for Progress {
    fn observe(&mut self, tick: &mut Tick<'_>) -> Result<(), String> {
        if tick.stepped() {
            self.0.set(tick.state().step);
        }
        Ok(())
    }
}
