//! The viewer's exit summary: totals over the whole session ([`SimTotals`]), and the simulation thread's
//! own CPU time.

/// Totals over the whole session, for the viewer's last line.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SimTotals {
    pub steps: u64,
    pub haptic_ticks: u64,
    pub resets: u64,
    /// Simulated seconds advanced (over every reset).
    pub simulated_s: f64,
    /// Wall seconds the simulation was running (not paused, not stopped by an error).
    pub running_s: f64,
    /// Wall seconds of those spent in the steps themselves (the rest: pacing sleeps, publishing).
    pub stepping_s: f64,
    /// CPU seconds the simulation's threads used (its pool, `tactus-sim-N`; Linux, from
    /// /proc/self/task/*/stat; `None` elsewhere): all of the steps' work, so `simulated_s / sim_cpu_s` is
    /// the speed one free core would give, whatever else loads the machine.
    pub sim_cpu_s: Option<f64>,
    /// Threads in the simulation's pool (all cores with the mouse or no proxy, one fewer with a device).
    pub sim_threads: usize,
}

impl SimTotals {
    /// Simulated over running wall time: 1 when the viewer keeps real time (it never runs ahead).
    pub fn real_time_factor(&self) -> f64 {
        if self.running_s > 0.0 { self.simulated_s / self.running_s } else { 0.0 }
    }

    /// Simulated time over the wall time of the steps alone: how fast the simulation could run unpaced.
    pub fn capacity(&self) -> f64 {
        if self.stepping_s > 0.0 { self.simulated_s / self.stepping_s } else { 0.0 }
    }
}

/// CPU time (user + system) of this process's threads whose name starts with `prefix`, s: fields 14
/// and 15 of /proc/self/task/TID/stat, in USER_HZ (100 per second on Linux, whatever the kernel's tick).
/// A thread that ended is no longer counted: call it while the threads live.
pub(super) fn threads_cpu_seconds(prefix: &str) -> Option<f64> {
    let mut total = 0.0;
    for task in std::fs::read_dir("/proc/self/task").ok()?.flatten() {
        let Ok(stat) = std::fs::read_to_string(task.path().join("stat")) else { continue };
        // The command name (field 2) is in parentheses and may hold spaces: count from the last ')'.
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else { continue };
        if !stat[open + 1..close].starts_with(prefix) {
            continue;
        }
        let f: Vec<&str> = stat[close + 1..].split_whitespace().collect();
        let (Some(Ok(utime)), Some(Ok(stime))) = (f.get(11).map(|v| v.parse::<f64>()), f.get(12).map(|v| v.parse::<f64>())) else {
            continue;
        };
        total += (utime + stime) / 100.0;
    }
    Some(total)
}
