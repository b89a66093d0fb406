//! The simulation thread's real-time clock (pacing: sleep while ahead of the wall clock, re-anchor when
//! far behind) and the rates it measures for the panel and the window's frame pacing (steps/s,
//! real-time factor, the share of the time spent stepping, haptic ticks/s).

use std::time::{Duration, Instant};

use super::Sim;

/// Rates are measured over windows this long.
const RATE_WINDOW: Duration = Duration::from_millis(500);
/// Behind real time by more than this, the clock is re-anchored instead of catching up.
const MAX_LAG: f64 = 0.05;

/// The real-time anchor and the current rate window, with the rates of the last window.
pub(super) struct Clock {
    /// Real-time anchor: the wall instant that corresponds to simulated time `anchor_sim`.
    anchor_wall: Instant,
    anchor_sim: f64,
    /// Start of the current rate window: wall instant, step, sim time, haptic ticks, wall seconds stepped.
    window: (Instant, u64, f64, u64, f64),
    pub steps_per_second: f64,
    pub real_time_factor: f64,
    /// Share of the last window's wall time spent in the steps (the rest: sleeping until the wall clock
    /// catches up, commands, publishing).
    pub busy: f64,
    pub haptic_rate_hz: f64,
    /// Rate windows completed (the window's pacing reads each once).
    pub windows: u64,
}

impl Clock {
    pub fn new(now: Instant) -> Self {
        Clock {
            anchor_wall: now,
            anchor_sim: 0.0,
            window: (now, 0, 0.0, 0, 0.0),
            steps_per_second: 0.0,
            real_time_factor: 0.0,
            busy: 0.0,
            haptic_rate_hz: 0.0,
            windows: 0,
        }
    }
}

impl Sim {
    /// Sleeps while the simulation is ahead of the wall clock; re-anchors when far behind (a slow
    /// machine runs below real time rather than in bursts).
    pub(super) fn pace(&mut self) {
        let c = &mut self.clock;
        let ahead = (self.driver.state().time - c.anchor_sim) - c.anchor_wall.elapsed().as_secs_f64();
        if ahead > 1e-3 {
            std::thread::sleep(Duration::from_secs_f64(ahead));
        } else if ahead < -MAX_LAG {
            // Only the clock: the rate window goes on (restarting it here, at every step of a simulation
            // slower than real time, kept the panel's steps/s and real-time factor at 0).
            c.anchor_wall = Instant::now();
            c.anchor_sim = self.driver.state().time;
        }
    }

    /// Restarts the real-time clock and the rate window (after a pause or a reset).
    pub(super) fn reanchor(&mut self) {
        let c = &mut self.clock;
        c.anchor_wall = Instant::now();
        c.anchor_sim = self.driver.state().time;
        c.window = (c.anchor_wall, self.driver.state().step, self.driver.state().time, self.record.haptic_ticks, self.totals.stepping_s);
    }

    /// At the end of a rate window: the rates over it, and a new window.
    pub(super) fn measure(&mut self) {
        let (t0, s0, sim0, h0, stepped0) = self.clock.window;
        let wall = t0.elapsed();
        if wall >= RATE_WINDOW {
            let w = wall.as_secs_f64();
            let (step, time) = (self.driver.state().step, self.driver.state().time);
            self.clock.steps_per_second = (step - s0) as f64 / w;
            self.clock.real_time_factor = (time - sim0) / w;
            self.clock.busy = (self.totals.stepping_s - stepped0) / w;
            if let Some(h) = self.driver.haptics_mut() {
                self.record.haptic_ticks = h.device_ticks().0;
            }
            self.clock.haptic_rate_hz = if self.driver.haptics().is_some() { self.record.haptic_ticks.saturating_sub(h0) as f64 / w } else { 0.0 };
            self.clock.window = (Instant::now(), step, time, self.record.haptic_ticks, self.totals.stepping_s);
            self.clock.windows += 1;
        }
    }
}
