//! When a run ends and when its outputs are due: the number of steps of a duration, and the one
//! scheduler of periodic outputs (VTU frames every `output.frame_interval`, rendered frames at `--fps`).

/// The number of fixed steps of `dt` that make `duration` simulated seconds: `round(duration / dt)`.
/// A duration that is not a non-negative number is refused, naming `--duration`.
pub fn step_count(duration: f64, dt: f32) -> Result<u64, String> {
    if !(duration.is_finite() && duration >= 0.0) {
        return Err(format!("--duration must be a non-negative number of seconds, got {duration}"));
    }
    Ok((duration / dt as f64).round() as u64)
}

/// Steps per submission of the pipelined driver (docs/gpu.md, "Haptics with a GPU simulation"), from
/// the last submission's `k` steps and how far the loop was `ahead` of real time once they were
/// submitted (the submitted steps' simulated time minus the wall clock, s): while the device stays ahead
/// by more than half the submission, batch twice as many steps (fewer submissions and read-backs, each
/// proxy state k steps older); when the loop falls behind real time, halve them. Between 1 and `max`.
pub fn steps_per_submission(k: u32, ahead: f64, dt: f64, max: u32) -> u32 {
    let k = k.clamp(1, max.max(1));
    if ahead > 0.5 * k as f64 * dt {
        (2 * k).min(max.max(1))
    } else if ahead < 0.0 {
        (k / 2).max(1)
    } else {
        k
    }
}

/// How far apart the outputs of a [`Schedule`] are, as the user gave it (so that output k's time is the
/// correctly rounded value of what was asked).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Spacing {
    /// Every this many simulated seconds: output k at k · interval.
    Interval(f64),
    /// This many per simulated second: output k at k / rate.
    Rate(f64),
}

/// Outputs at simulated times t_k = 0, Δ, 2Δ, …: output k is due at the first observed time t with
/// t ≥ t_k − dt/2 (half a step of slack, so that an output lands on the step nearest its time).
#[derive(Clone, Debug)]
pub struct Schedule {
    spacing: Spacing,
    next: u64,
}

impl Schedule {
    pub fn new(spacing: Spacing) -> Self {
        Schedule { spacing, next: 0 }
    }

    /// Simulated time of output `k`.
    pub fn time_of(&self, k: u64) -> f64 {
        match self.spacing {
            Spacing::Interval(i) => k as f64 * i,
            Spacing::Rate(r) => k as f64 / r,
        }
    }

    /// Simulated time of the next output.
    pub fn next_time(&self) -> f64 {
        self.time_of(self.next)
    }

    /// How many outputs have been taken so far.
    pub fn taken(&self) -> u64 {
        self.next
    }

    /// Takes the next output if it is due at `time` (steps of `dt`). Call it until it returns false to
    /// take every output due (a video repeats a frame when its rate exceeds the steps'), or once per
    /// step with [`Schedule::take_all`] to write at most one (a particle file once is enough).
    pub fn take(&mut self, time: f64, dt: f64) -> bool {
        let due = time >= self.next_time() - 0.5 * dt;
        if due {
            self.next += 1;
        }
        due
    }

    /// Takes every output due at `time`; returns how many were.
    pub fn take_all(&mut self, time: f64, dt: f64) -> u64 {
        let mut n = 0;
        while self.take(time, dt) {
            n += 1;
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ahead of real time by more than half a submission: twice the steps (up to the cap); behind:
    /// half (down to 1); in between: unchanged.
    #[test]
    fn steps_per_submission_follow_the_lead_over_real_time() {
        let dt = 1e-3;
        assert_eq!(steps_per_submission(1, 0.8e-3, dt, 4), 2);
        assert_eq!(steps_per_submission(2, 1.5e-3, dt, 4), 4);
        assert_eq!(steps_per_submission(4, 3.9e-3, dt, 4), 4, "capped");
        assert_eq!(steps_per_submission(4, 1.0e-3, dt, 4), 4, "ahead by a quarter: kept");
        assert_eq!(steps_per_submission(4, -0.1e-3, dt, 4), 2);
        assert_eq!(steps_per_submission(1, -5e-3, dt, 4), 1);
        assert_eq!(steps_per_submission(8, 1.0, dt, 1), 1, "a backend without batching");
    }

    #[test]
    fn steps_round_to_the_nearest_and_bad_durations_are_refused() {
        assert_eq!(step_count(0.1, 1e-3), Ok(100));
        assert_eq!(step_count(0.00149, 1e-3), Ok(1));
        assert_eq!(step_count(0.0, 1e-3), Ok(0));
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            assert!(step_count(bad, 1e-3).unwrap_err().contains("--duration"), "{bad}");
        }
    }

    /// Every output time k·Δ is met by exactly one step, the nearest (steps at m·dt), whatever the ratio
    /// of Δ to dt; a rate above the step rate takes several outputs at one step.
    #[test]
    fn each_output_lands_on_the_step_nearest_its_time() {
        let dt = 1e-3;
        for spacing in [Spacing::Interval(0.0104), Spacing::Rate(30.0), Spacing::Interval(0.003)] {
            let mut s = Schedule::new(spacing);
            let mut at = Vec::new();
            for m in 0..=1000u64 {
                let t = m as f64 * dt;
                for _ in 0..s.take_all(t, dt) {
                    at.push(m);
                }
            }
            for (k, &m) in at.iter().enumerate() {
                let tk = s.time_of(k as u64);
                assert!((m as f64 * dt - tk).abs() <= 0.5 * dt + 1e-12, "{spacing:?}: output {k} at {tk} s taken at step {m}");
            }
            assert_eq!(at.len() as u64, s.taken());
            assert!(s.next_time() > 1.0 - 0.5 * dt, "{spacing:?}: outputs left behind");
        }
        let mut fast = Schedule::new(Spacing::Rate(2500.0));
        assert_eq!(fast.take_all(0.0, dt), 2, "t = 0 and 0.4 ms are both nearest step 0");
        assert_eq!(fast.take_all(dt, dt), 2, "0.8 and 1.2 ms are nearest step 1, 1.6 ms is not");
    }
}
