//! Frame pacing of `tactus view`: the simulation and the haptic loop come first, the frames get what
//! is left. The window draws at most `max_fps` frames a second (it waits between frames instead of
//! redrawing at once), and when the simulation falls behind real time it draws fewer frames, down to
//! `min_fps`, then smaller images, down to `min_scale`; when the simulation has time to spare again it
//! takes them back, the image size first (the last given up is the first taken back).
//!
//! [`Pacer::update`] is a pure function of what it is given, one rate window of the simulation at a time
//! ([`SimLoad`]: its real-time factor and the share of the window's wall time it spent stepping, both
//! measured by the simulation thread over 0.5 s) and the window's measured frame period, so it is tested
//! with made-up measurements (no clock).

use std::time::Duration;

/// Behind real time by more than this share (a real-time factor below 0.97), the frames give way.
const BEHIND: f64 = 0.97;
/// The simulation has time to spare when it keeps real time (at least this real-time factor) ...
const KEEPS_UP: f64 = 0.99;
/// ... and spends less than this share of the wall time stepping (the rest: waiting for the wall clock).
const SPARE_BUSY: f64 = 0.85;
/// Render scales are multiples of 1 / this (0.05: no resize of the image for a smaller change).
const SCALE_STEPS: f32 = 20.0;
/// A frame rate is raised by this factor when the simulation has time to spare.
const FPS_UP: f64 = 1.25;
/// Windows with time to spare before a raise, at first and at most (doubled at each raise that
/// the simulation did not keep up with: a level that failed is tried again less and less often).
const PATIENCE: (u32, u32) = (2, 32);

/// The limits of the pacing: `--max-fps`, `--min-fps`, `--render-scale` (the largest scale) and
/// `--min-render-scale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PacingLimits {
    pub max_fps: f64,
    pub min_fps: f64,
    pub max_scale: f32,
    pub min_scale: f32,
}

impl Default for PacingLimits {
    fn default() -> Self {
        PacingLimits { max_fps: 60.0, min_fps: 5.0, max_scale: 1.0, min_scale: 0.25 }
    }
}

impl PacingLimits {
    /// Checks the limits: each positive and finite, the scales at most 1, the minimum at most the maximum.
    pub fn check(&self) -> Result<(), String> {
        let fps_ok = |f: f64| f.is_finite() && f > 0.0;
        let scale_ok = |s: f32| s.is_finite() && s > 0.0 && s <= 1.0;
        if !fps_ok(self.max_fps) || !fps_ok(self.min_fps) {
            return Err(format!("--max-fps and --min-fps must be positive frame rates, got {} and {}", self.max_fps, self.min_fps));
        }
        if self.min_fps > self.max_fps {
            return Err(format!("--min-fps {} is above --max-fps {}", self.min_fps, self.max_fps));
        }
        if !scale_ok(self.max_scale) || !scale_ok(self.min_scale) {
            return Err(format!("--render-scale and --min-render-scale must be in (0, 1], got {} and {}", self.max_scale, self.min_scale));
        }
        if self.min_scale > self.max_scale {
            return Err(format!("--min-render-scale {} is above --render-scale {}", self.min_scale, self.max_scale));
        }
        Ok(())
    }
}

/// One rate window of the simulation thread, as its snapshot reports it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimLoad {
    /// Simulated over wall time in the window (at most about 1: the simulation is paced).
    pub real_time_factor: f64,
    /// Share of the window's wall time spent in the steps (the rest waiting for the wall clock).
    pub busy: f64,
    /// Running (not paused, not stopped by an error). Otherwise the pacing holds: there is no step to
    /// protect, and a paused world that is run again needs the frame rate it had.
    pub running: bool,
}

/// What [`Pacer::update`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Change {
    Held,
    /// Fewer frames (or smaller images: `scale` true) for a simulation behind real time.
    Lowered { scale: bool },
    /// More frames (or larger images) for a simulation with time to spare.
    Raised { scale: bool },
}

/// The frame rate and render scale the window draws at, and what it learnt of them.
#[derive(Clone, Debug, PartialEq)]
pub struct Pacer {
    limits: PacingLimits,
    fps: f64,
    scale: f32,
    /// Consecutive windows with time to spare, and how many a raise needs.
    spare: u32,
    patience: u32,
    /// The last change was a raise (a fall behind right after it makes the next one wait longer).
    raised: bool,
}

impl Pacer {
    /// Starts at the largest frame rate and scale.
    pub fn new(limits: PacingLimits) -> Self {
        Pacer { limits, fps: limits.max_fps, scale: limits.max_scale, spare: 0, patience: PATIENCE.0, raised: false }
    }

    /// Goes to the lowest frame rate and scale, from which the simulation's spare time raises them (for a
    /// software renderer, whose frames take CPU from the simulation). True when the scale changed.
    pub fn start_at_floor(&mut self) -> bool {
        let scale = self.scale;
        self.fps = self.limits.min_fps;
        self.scale = self.limits.min_scale;
        self.spare = 0;
        self.scale != scale
    }

    /// The frame rate aimed at, frames per second.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// The wall time from the start of one frame to the start of the next.
    pub fn interval(&self) -> Duration {
        Duration::from_secs_f64(1.0 / self.fps)
    }

    /// The render scale to draw the scene at.
    pub fn scale(&self) -> f32 {
        self.scale
    }

    pub fn limits(&self) -> PacingLimits {
        self.limits
    }

    /// One rate window of the simulation, with the window's measured frame period (s, start to start;
    /// larger than [`Pacer::interval`] when the frames themselves take longer).
    ///
    /// Behind real time: the frame rate drops to below what the window really drew (by the shortfall,
    /// at least 15% and at most half), to `min_fps` at the lowest; at `min_fps` (or when the frames are
    /// that slow anyway) the scale drops one step instead, to `min_scale` at the lowest. Keeping real time
    /// with time to spare for `patience` windows: the scale rises a step, and at the largest scale the
    /// frame rate rises by 25%, to `max_fps`.
    pub fn update(&mut self, load: SimLoad, frame_period_s: f64) -> Change {
        if !load.running {
            self.spare = 0;
            return Change::Held;
        }
        let l = self.limits;
        if load.real_time_factor < BEHIND {
            self.spare = 0;
            if self.raised {
                self.patience = (self.patience * 2).min(PATIENCE.1);
            }
            self.raised = false;
            // What the window really drew: the frames may be slower than the rate aimed at.
            let drawn = if frame_period_s > 0.0 && frame_period_s.is_finite() { (1.0 / frame_period_s).min(self.fps) } else { self.fps };
            if drawn > l.min_fps * (1.0 + 1e-9) {
                let factor = load.real_time_factor.clamp(0.5, 0.85);
                self.fps = (drawn * factor).max(l.min_fps);
                return Change::Lowered { scale: false };
            }
            self.fps = self.fps.min(l.min_fps.max(drawn));
            let lower = quantize((self.scale - 1.0 / SCALE_STEPS).max(l.min_scale), l);
            if lower < self.scale {
                self.scale = lower;
                return Change::Lowered { scale: true };
            }
            return Change::Held;
        }
        if load.real_time_factor >= KEEPS_UP && load.busy < SPARE_BUSY {
            self.spare += 1;
            if self.spare < self.patience {
                return Change::Held;
            }
            self.spare = 0;
            let higher = quantize((self.scale + 1.0 / SCALE_STEPS).min(l.max_scale), l);
            if higher > self.scale {
                self.scale = higher;
                self.raised = true;
                return Change::Raised { scale: true };
            }
            if self.fps < l.max_fps {
                self.fps = (self.fps * FPS_UP).min(l.max_fps);
                self.raised = true;
                return Change::Raised { scale: false };
            }
            return Change::Held;
        }
        // Keeping up without time to spare: the level is right; a raise that held is no longer suspect.
        self.spare = 0;
        if self.raised {
            self.raised = false;
            self.patience = PATIENCE.0.max(self.patience / 2);
        }
        Change::Held
    }
}

/// `s` on the grid of 1 / [`SCALE_STEPS`], kept within the limits (which need not be on it).
fn quantize(s: f32, l: PacingLimits) -> f32 {
    ((s * SCALE_STEPS).round() / SCALE_STEPS).clamp(l.min_scale, l.max_scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: PacingLimits = PacingLimits { max_fps: 60.0, min_fps: 10.0, max_scale: 1.0, min_scale: 0.25 };

    fn behind(rtf: f64) -> SimLoad {
        SimLoad { real_time_factor: rtf, busy: 1.0, running: true }
    }

    fn spare() -> SimLoad {
        SimLoad { real_time_factor: 1.0, busy: 0.5, running: true }
    }

    /// `n` windows of `load` with the frames drawn at `period` (s) or at the pacer's own rate.
    fn run(p: &mut Pacer, load: SimLoad, period: Option<f64>, n: usize) -> Vec<Change> {
        (0..n).map(|_| p.update(load, period.unwrap_or(1.0 / p.fps()))).collect()
    }

    #[test]
    fn behind_real_time_the_frame_rate_falls_to_the_floor_then_the_scale_to_its_floor() {
        let mut p = Pacer::new(LIMITS);
        assert_eq!((p.fps(), p.scale()), (60.0, 1.0));
        // Half real time: the rate halves each window until the floor, with the scale untouched.
        let changes = run(&mut p, behind(0.5), None, 3);
        assert_eq!(changes, vec![Change::Lowered { scale: false }; 3]);
        assert_eq!((p.fps(), p.scale()), (10.0, 1.0), "60 → 30 → 15 → 10 (the floor)");
        // At the floor the scale goes down step by step, never below its own floor; the rate stays.
        let mut scales = Vec::new();
        for _ in 0..30 {
            assert_ne!(p.update(behind(0.5), 0.1), Change::Raised { scale: true });
            scales.push(p.scale());
            assert_eq!(p.fps(), 10.0);
        }
        assert!(scales.windows(2).all(|w| w[1] <= w[0]), "{scales:?}");
        assert_eq!(p.scale(), 0.25);
        assert_eq!(p.update(behind(0.5), 0.1), Change::Held, "both floors reached: nothing more to give");
    }

    #[test]
    fn a_slight_shortfall_lowers_the_rate_by_at_least_15_percent_and_frames_slower_than_the_aim_count() {
        let mut p = Pacer::new(LIMITS);
        assert_eq!(p.update(behind(0.95), 1.0 / 60.0), Change::Lowered { scale: false });
        assert!((p.fps() - 51.0).abs() < 1e-9, "{}", p.fps());
        // The window drew only 20 frames a second (slow frames): the next rate is below 20, not 51 · 0.85.
        p.update(behind(0.9), 1.0 / 20.0);
        assert!((p.fps() - 17.0).abs() < 1e-9, "{}", p.fps());
        // Frames slower than the floor: the rate cannot help, the scale goes down at once.
        assert_eq!(p.update(behind(0.9), 0.5), Change::Lowered { scale: true });
        assert_eq!(p.fps(), 10.0);
        assert!((p.scale() - 0.95).abs() < 1e-6);
    }

    #[test]
    fn with_time_to_spare_it_recovers_the_scale_first_then_the_rate_up_to_the_cap() {
        let mut p = Pacer::new(LIMITS);
        run(&mut p, behind(0.5), Some(0.2), 12);
        assert_eq!(p.fps(), 10.0);
        assert!(p.scale() < 0.6);
        let (fps0, scale0) = (p.fps(), p.scale());
        let mut raised_rate_before_full_scale = false;
        for _ in 0..200 {
            p.update(spare(), 1.0 / p.fps());
            if p.fps() > fps0 && p.scale() < 1.0 {
                raised_rate_before_full_scale = true;
            }
        }
        assert!(!raised_rate_before_full_scale, "the scale comes back before the frame rate");
        assert_eq!((p.fps(), p.scale()), (60.0, 1.0), "back to the cap from {fps0} fps at {scale0}");
        assert_eq!(p.update(spare(), 1.0 / 60.0), Change::Held);
        assert_eq!(run(&mut p, spare(), None, 20), vec![Change::Held; 20], "never above the cap");
    }

    #[test]
    fn a_software_renderer_starts_at_the_floors_and_earns_the_frames_back() {
        let mut p = Pacer::new(LIMITS);
        assert!(p.start_at_floor(), "the scale changed");
        assert_eq!((p.fps(), p.scale()), (10.0, 0.25));
        assert!(!p.clone().start_at_floor(), "already at the floor");
        // Behind real time at the floors: nothing more to give.
        assert_eq!(p.update(behind(0.8), 0.1), Change::Held);
        // Busy without time to spare: it holds there.
        let busy = SimLoad { real_time_factor: 1.0, busy: 0.9, running: true };
        assert_eq!(run(&mut p, busy, None, 10), vec![Change::Held; 10]);
        // Time to spare: the scale first, then the rate, back to the cap.
        assert_eq!(run(&mut p, spare(), None, 2), vec![Change::Held, Change::Raised { scale: true }]);
        assert!((p.scale() - 0.3).abs() < 1e-6 && p.fps() == 10.0, "{p:?}");
        run(&mut p, spare(), None, 200);
        assert_eq!((p.fps(), p.scale()), (60.0, 1.0));
    }

    #[test]
    fn keeping_up_without_time_to_spare_or_paused_it_holds() {
        let mut p = Pacer::new(LIMITS);
        run(&mut p, behind(0.6), None, 2);
        let before = p.clone();
        // Real time, but busy stepping 95% of the time: no room for more frames.
        let busy = SimLoad { real_time_factor: 1.0, busy: 0.95, running: true };
        assert_eq!(run(&mut p, busy, None, 10), vec![Change::Held; 10]);
        // Paused (rates 0): nothing to protect, and nothing learnt.
        let paused = SimLoad { real_time_factor: 0.0, busy: 0.0, running: false };
        assert_eq!(run(&mut p, paused, None, 10), vec![Change::Held; 10]);
        assert_eq!((p.fps(), p.scale()), (before.fps(), before.scale()));
    }

    #[test]
    fn a_raise_the_simulation_cannot_keep_up_with_is_tried_again_later_and_later() {
        let mut p = Pacer::new(PacingLimits { min_scale: 1.0, ..LIMITS });
        run(&mut p, behind(0.5), None, 3);
        assert_eq!(p.fps(), 10.0);
        // Each raise is followed by a window behind real time: the windows of spare time needed grow.
        let mut waits = Vec::new();
        for _ in 0..6 {
            let mut n = 0;
            while p.update(spare(), 1.0 / p.fps()) == Change::Held {
                n += 1;
            }
            waits.push(n + 1);
            p.update(behind(0.5), 1.0 / p.fps());
            assert_eq!(p.fps(), 10.0, "back to the floor");
        }
        assert_eq!(waits, vec![2, 4, 8, 16, 32, 32], "the patience doubles, up to 32 windows");
    }

    #[test]
    fn limits_are_checked_with_the_options_named() {
        assert!(LIMITS.check().is_ok());
        let e = PacingLimits { min_fps: 90.0, ..LIMITS }.check().unwrap_err();
        assert!(e.contains("--min-fps") && e.contains("--max-fps"), "{e}");
        let e = PacingLimits { max_fps: f64::NAN, ..LIMITS }.check().unwrap_err();
        assert!(e.contains("positive"), "{e}");
        let e = PacingLimits { min_scale: 0.5, max_scale: 0.4, ..LIMITS }.check().unwrap_err();
        assert!(e.contains("--min-render-scale"), "{e}");
        assert!(PacingLimits { min_scale: 0.0, ..LIMITS }.check().is_err());
    }
}
