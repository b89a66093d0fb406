//! What a run reports: `haptics.csv` (one row per haptic tick) and the loop statistics that go into
//! summary.json under `haptics`.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use crate::coupling::{CouplingGains, Workspace};
use crate::device::{DeviceLimits, Pose, Wrench};

/// One haptic tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LogRow {
    /// Haptic clock, s.
    pub time: f64,
    /// Device pose mapped to the world.
    pub device: Pose,
    /// Proxy pose (the newest the haptic thread had).
    pub proxy: Pose,
    /// Wrench sent to the device (what the user feels), device frame, N and N·m.
    pub wrench: Wrench,
    /// Passivity observer energy, J.
    pub energy: f64,
    /// Time since the previous tick, s.
    pub period: f64,
}

pub const CSV_HEADER: &str = "time,device_x,device_y,device_z,device_qx,device_qy,device_qz,device_qw,\
proxy_x,proxy_y,proxy_z,proxy_qx,proxy_qy,proxy_qz,proxy_qw,force_x,force_y,force_z,torque_x,torque_y,torque_z,\
energy,period";

/// Writes `rows` as CSV (header [`CSV_HEADER`]; units s, m, N, N·m, J).
pub fn write_csv(path: &Path, rows: &[LogRow]) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{CSV_HEADER}")?;
    let mut line = String::with_capacity(512);
    for r in rows {
        line.clear();
        push_csv_row(&mut line, r);
        w.write_all(line.as_bytes())?;
    }
    w.flush()
}

/// Appends one row of haptics.csv (with its line end) to `out`.
pub fn push_csv_row(out: &mut String, r: &LogRow) {
    use std::fmt::Write as _;
    // + 0.0 turns −0 into 0 in the text.
    let (d, p) = (r.device, r.proxy);
    let (dp, dq, pp, pq) = (d.position + 0.0, d.orientation, p.position + 0.0, p.orientation);
    let (dq, pq) = (glam::DVec4::from(dq) + 0.0, glam::DVec4::from(pq) + 0.0);
    let (f, t) = (r.wrench.force + 0.0, r.wrench.torque + 0.0);
    let _ = writeln!(
        out,
        "{:.6},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.7}",
        r.time, dp.x, dp.y, dp.z, dq.x, dq.y, dq.z, dq.w, pp.x, pp.y, pp.z, pq.x, pq.y, pq.z, pq.w, f.x, f.y, f.z,
        t.x, t.y, t.z, r.energy, r.period
    );
}

/// The haptic loop's tick periods in constant memory: a histogram of 1 µs bins up to
/// [`PeriodHistogram::RANGE_S`] (periods are rounded to the nearest µs), the exact maximum, and the
/// deadline misses counted as they come. Allocated once, before the loop starts.
pub struct PeriodHistogram {
    bins: Box<[u32]>,
    /// Periods beyond the range.
    over: u64,
    count: u64,
    max: f64,
    miss_threshold: f64,
    misses: u64,
}

impl PeriodHistogram {
    /// Periods up to this are binned (longer ones count in the quantiles at the maximum).
    pub const RANGE_S: f64 = 0.05;
    /// Bins per second (1 µs bins).
    const PER_S: f64 = 1e6;

    /// For a loop at `rate_hz`: a deadline miss is a period longer than 1.5 nominal periods.
    pub fn new(rate_hz: f64) -> Self {
        let n = (Self::RANGE_S * Self::PER_S).round() as usize + 1;
        // Written through, so that the pages are mapped before the loop (no page fault on a tick).
        let mut bins = vec![1u32; n].into_boxed_slice();
        bins.fill(0);
        Self { bins, over: 0, count: 0, max: 0.0, miss_threshold: 1.5 / rate_hz, misses: 0 }
    }

    #[inline]
    pub fn push(&mut self, period: f64) {
        if !period.is_finite() {
            return;
        }
        let p = period.max(0.0);
        self.count += 1;
        self.max = self.max.max(p);
        if p > self.miss_threshold {
            self.misses += 1;
        }
        // `as` saturates: a huge period lands past the end, in `over`.
        match self.bins.get_mut((p * Self::PER_S).round() as usize) {
            Some(b) => *b = b.saturating_add(1),
            None => self.over += 1,
        }
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    pub fn misses(&self) -> u64 {
        self.misses
    }

    pub fn max(&self) -> f64 {
        self.max
    }

    /// p-quantile (0..1) by nearest rank, to the µs; 0 for none.
    pub fn quantile(&self, p: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((p * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0u64;
        for (i, &c) in self.bins.iter().enumerate() {
            seen += c as u64;
            if seen >= rank {
                return i as f64 / Self::PER_S;
            }
        }
        self.max
    }
}

/// Loop statistics of one run (summary.json `haptics`).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct HapticStats {
    pub device: String,
    /// `realtime` (haptic thread on the wall clock) or `lockstep` (ticked on simulated time).
    pub mode: String,
    /// Scheduling of the haptic thread: `fifo` (real-time), `nice` (raised time-sharing priority),
    /// `normal`, or `lockstep`.
    pub thread_priority: String,
    pub proxy: String,
    pub rate_hz: f64,
    pub achieved_rate_hz: f64,
    pub ticks: u64,
    pub duration_s: f64,
    pub period_p50_ms: f64,
    pub period_p99_ms: f64,
    pub period_max_ms: f64,
    /// Ticks that came more than 1.5 nominal periods after the previous one.
    pub deadline_misses: u64,
    /// How the haptic thread runs (real-time mode; see [`crate::priority::Scheduling`]).
    pub scheduling: Option<crate::priority::Scheduling>,
    /// Rows of haptics.csv written, and dropped because its writer fell behind (never blocking the tick).
    pub log_rows_written: u64,
    pub log_rows_dropped: u64,
    pub log_error: Option<String>,
    pub watchdog_trips: u64,
    /// Ticks without a device reading (silent or not yet speaking), and the fades those silences began
    /// (docs/haptics.md, Safety): a dropout is counted here, not as a device error.
    pub device_silent_ticks: u64,
    pub device_fades: u64,
    pub nonfinite_wrenches: u64,
    pub saturated_ticks: u64,
    pub rate_limited_ticks: u64,
    pub device_errors: u64,
    pub first_device_error: Option<String>,
    pub passivity_energy_final_j: f64,
    pub passivity_energy_min_j: f64,
    pub passivity_controller: bool,
    pub passivity_controller_active_ticks: u64,
    pub max_force_sent_n: f64,
    pub max_torque_sent_nm: f64,
    pub simulation_steps: u64,
    pub gains: Option<CouplingGains>,
    pub limits: Option<DeviceLimits>,
    pub workspace: Option<Workspace>,
    pub device_counters: BTreeMap<String, u64>,
}

/// p-quantile (0..1) of `xs` by nearest rank; 0 for none.
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[i]
}

impl HapticStats {
    /// Fills the period statistics from the tick periods (s) and the nominal rate.
    pub fn set_periods(&mut self, periods: &[f64], first_tick: f64, last_tick: f64) {
        let mut h = PeriodHistogram::new(self.rate_hz);
        for &p in periods {
            h.push(p);
        }
        self.set_period_histogram(&h, first_tick, last_tick);
    }

    /// Fills the period statistics from the loop's histogram.
    pub fn set_period_histogram(&mut self, h: &PeriodHistogram, first_tick: f64, last_tick: f64) {
        self.period_p50_ms = h.quantile(0.5) * 1e3;
        self.period_p99_ms = h.quantile(0.99) * 1e3;
        self.period_max_ms = h.max() * 1e3;
        self.deadline_misses = h.misses();
        self.duration_s = (last_tick - first_tick).max(0.0);
        self.achieved_rate_hz = if self.duration_s > 0.0 { (self.ticks.saturating_sub(1)) as f64 / self.duration_s } else { 0.0 };
    }

    /// Lines for the end of `tactus run`.
    pub fn summary_lines(&self) -> Vec<String> {
        let mut v = vec![
            format!(
                "haptics: device {} ({}, {} priority), proxy \"{}\": {} ticks at {:.1} Hz (nominal {:.0} Hz)",
                self.device, self.mode, self.thread_priority, self.proxy, self.ticks, self.achieved_rate_hz, self.rate_hz
            ),
            format!(
                "  period p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms; {} deadline misses; {} watchdog trips",
                self.period_p50_ms, self.period_p99_ms, self.period_max_ms, self.deadline_misses, self.watchdog_trips
            ),
            format!(
                "  max force {:.3} N, max torque {:.4} N·m; passivity energy {:.4e} J (min {:.3e} J){}",
                self.max_force_sent_n,
                self.max_torque_sent_nm,
                self.passivity_energy_final_j,
                self.passivity_energy_min_j,
                if self.passivity_controller { format!(", controller active {} ticks", self.passivity_controller_active_ticks) } else { String::new() }
            ),
        ];
        if self.log_rows_dropped > 0 || self.log_error.is_some() {
            v.push(format!(
                "  haptics.csv: {} rows written, {} dropped (the writer fell behind){}",
                self.log_rows_written,
                self.log_rows_dropped,
                self.log_error.as_deref().map(|e| format!("; {e}")).unwrap_or_default()
            ));
        }
        if self.device_errors > 0 {
            v.push(format!(
                "  {} device errors (first: {})",
                self.device_errors,
                self.first_device_error.as_deref().unwrap_or("-")
            ));
        }
        v
    }
}

/// RMS of the part of `x` (sampled every `dt` s) above `f_min` Hz: the DFT power of the bins above it
/// (the mean removed; Parseval). The felt-force spectra of issue 11
/// (tests `quiet_haptics.rs`, `multirate.rs`; `tactus bench --mixed`). A plain DFT: O(n²), for a few
/// thousand samples.
pub fn rms_above(x: &[f64], dt: f64, f_min: f64) -> f64 {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let mut power = 0.0;
    for k in 1..=n / 2 {
        let f = k as f64 / (n as f64 * dt);
        if f < f_min {
            continue;
        }
        let (mut re, mut im) = (0.0, 0.0);
        for (t, v) in x.iter().enumerate() {
            let a = -2.0 * std::f64::consts::PI * (k * t) as f64 / n as f64;
            re += (v - mean) * a.cos();
            im += (v - mean) * a.sin();
        }
        // One-sided: both ±k bins, except Nyquist.
        let both = if 2 * k == n { 1.0 } else { 2.0 };
        power += both * (re * re + im * im) / (n * n) as f64;
    }
    power.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn period_statistics() {
        let mut s = HapticStats { rate_hz: 1000.0, ticks: 101, ..Default::default() };
        let mut periods = vec![1e-3; 98];
        periods.push(2e-3);
        periods.push(5e-3);
        s.set_periods(&periods, 0.0, 0.105);
        assert_eq!(s.period_p50_ms, 1.0);
        assert_eq!(s.period_p99_ms, 2.0);
        assert_eq!(s.period_max_ms, 5.0);
        assert_eq!(s.deadline_misses, 2);
        assert!((s.achieved_rate_hz - 100.0 / 0.105).abs() < 1e-9);
        let json = serde_json::to_value(&s).unwrap();
        assert_eq!(json["deadline_misses"], 2);
        assert!(s.summary_lines()[1].contains("p99 2.000 ms"));
    }

    #[test]
    fn csv_has_one_row_per_tick() {
        let dir = std::env::temp_dir().join(format!("tactus-haptics-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("haptics.csv");
        let row = LogRow { time: 0.001, device: Pose::IDENTITY, proxy: Pose::IDENTITY, wrench: Wrench::ZERO, energy: 0.5, period: 0.001 };
        write_csv(&path, &[row, row]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[0].split(',').count(), 23);
        assert_eq!(lines[1].split(',').count(), 23);
        std::fs::remove_dir_all(&dir).ok();
    }
}

