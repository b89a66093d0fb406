//! Scheduling priority of the haptic thread.
//!
//! A 1 kHz loop that shares two cores with the simulation and a software renderer misses its
//! deadlines under the default time-sharing scheduler (measured: about 400 Hz in `tactus view` with
//! Mesa's lavapipe drawing). The haptic thread therefore asks for the real-time FIFO policy first, then
//! for a higher time-sharing priority (nice −10), and keeps what it got. Both need privileges on most
//! systems (CAP_SYS_NICE, an rtprio limit in /etc/security/limits.conf, or rtkit); without them the
//! loop runs at normal priority and the statistics say so.

/// What the calling thread got: `"fifo"`, `"nice"` or `"normal"`.
pub fn raise_current_thread() -> &'static str {
    imp::raise()
}

#[cfg(target_os = "linux")]
mod imp {
    /// SCHED_FIFO priority asked for (1..=99): above ordinary real-time helpers, below the kernel's
    /// own threads at 99.
    const FIFO_PRIORITY: libc::c_int = 70;
    const NICE: libc::c_int = -10;

    pub fn raise() -> &'static str {
        // Safety: plain system calls on the calling thread with valid arguments.
        unsafe {
            let param = libc::sched_param { sched_priority: FIFO_PRIORITY };
            if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0 {
                return "fifo";
            }
            // On Linux, PRIO_PROCESS with a thread id sets that thread's nice value.
            let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
            if libc::setpriority(libc::PRIO_PROCESS, tid, NICE) == 0 {
                return "nice";
            }
        }
        "normal"
    }
}

#[cfg(not(target_os = "linux"))]
mod imp {
    pub fn raise() -> &'static str {
        "normal"
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_thread_gets_one_of_the_documented_priorities() {
        let got = std::thread::spawn(super::raise_current_thread).join().unwrap();
        assert!(["fifo", "nice", "normal"].contains(&got), "{got}");
    }
}
