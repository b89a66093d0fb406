//! Progress bar for headless runs.
//!
//! Shows steps done / total, simulated time, steps per second and ETA on
//! stderr. Prints nothing when disabled or when stderr is not a terminal
//! (logs and CI output stay clean).

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

/// Minimum wall time between two updates of the bar.
const UPDATE_INTERVAL: Duration = Duration::from_millis(100);

/// Progress display for a fixed number of simulation steps.
pub struct RunProgress {
    bar: ProgressBar,
    /// `false` when nothing is drawn: `set` then returns at once.
    visible: bool,
    last_update: Instant,
    updates: u64,
}

impl RunProgress {
    /// `total_steps` steps of `dt` simulated seconds each. With `enabled`
    /// false, or stderr not a terminal, the bar is hidden and prints nothing.
    pub fn new(total_steps: u64, dt: f64, enabled: bool) -> Self {
        let visible = enabled && std::io::stderr().is_terminal();
        let target = if visible {
            ProgressDrawTarget::stderr_with_hz(10)
        } else {
            ProgressDrawTarget::hidden()
        };
        let bar = ProgressBar::with_draw_target(Some(total_steps), target);
        let dt = if dt.is_finite() { dt } else { 0.0 };
        let style = ProgressStyle::with_template(
            "{bar:32.cyan/blue} {pos}/{len} steps  t = {sim_time} s  {steps_per_sec}  ETA {eta}",
        )
        .expect("valid progress template")
        .progress_chars("=> ")
        .with_key(
            "sim_time",
            move |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.4}", s.pos() as f64 * dt);
            },
        )
        .with_key(
            "steps_per_sec",
            |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.1} steps/s", s.per_sec());
            },
        );
        bar.set_style(style);
        Self {
            bar,
            visible,
            // Make the first `set` draw immediately.
            last_update: Instant::now()
                .checked_sub(UPDATE_INTERVAL)
                .unwrap_or_else(Instant::now),
            updates: 0,
        }
    }

    /// Report that `step` steps are done. Cheap enough to call every step:
    /// the bar itself is touched at most about ten times per second.
    #[inline]
    pub fn set(&mut self, step: u64) {
        if !self.visible {
            return;
        }
        let now = Instant::now();
        if now.duration_since(self.last_update) < UPDATE_INTERVAL {
            return;
        }
        self.last_update = now;
        self.updates += 1;
        self.bar.set_position(step);
    }

    /// Whether anything is drawn.
    pub fn is_visible(&self) -> bool {
        self.visible
    }

    /// Draw the final state (at the total) and stop the bar.
    pub fn finish(&mut self) {
        if self.visible {
            if let Some(len) = self.bar.length() {
                self.bar.set_position(len);
            }
            self.bar.finish();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disabled_progress_is_hidden_and_cheap() {
        let mut p = RunProgress::new(1_000_000, 1e-4, false);
        assert!(!p.is_visible());
        assert!(p.bar.is_hidden());
        let start = Instant::now();
        for step in 0..1_000_000 {
            p.set(step);
        }
        p.finish();
        assert_eq!(p.updates, 0);
        assert!(start.elapsed() < Duration::from_secs(1));
    }

    #[test]
    fn enabled_progress_follows_the_terminal_and_throttles() {
        let mut p = RunProgress::new(10_000, 0.01, true);
        assert_eq!(p.is_visible(), std::io::stderr().is_terminal());
        for step in 0..10_000 {
            p.set(step);
        }
        // A tight loop over 10 000 steps takes far less than a second.
        assert!(p.updates <= 11, "{} updates", p.updates);
        p.finish();
        // Force the visible path regardless of the test harness's stderr,
        // drawing to a hidden target so nothing is printed.
        let mut p = RunProgress::new(100, 0.5, false);
        p.visible = true;
        p.set(1);
        assert_eq!(p.updates, 1);
        assert_eq!(p.bar.position(), 1);
        p.set(2);
        assert_eq!(p.updates, 1, "second update within 100 ms is skipped");
        p.finish();
        assert_eq!(p.bar.position(), 100);
        assert!(p.bar.is_finished());
    }
}
