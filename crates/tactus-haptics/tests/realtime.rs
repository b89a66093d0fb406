//! The haptic thread on the wall clock (tolerant: the machine is shared, nothing here asserts timing).

mod common;

use common::*;
use glam::{DQuat, Vec3};
use std::time::{Duration, Instant};
use tactus_core::*;
use tactus_haptics::{HapticSession, Mode, Wrench};

/// A real-time session: the haptic thread runs on its own, the simulation publishes the proxy; when the
/// simulation stops publishing, the wrench fades to zero and a watchdog trip is counted; at the end
/// the statistics describe the loop and the device was left with zero wrench.
#[test]
fn haptic_thread_serves_and_watchdog_trips_when_simulation_stalls() {
    let s = 0.02;
    let probe = body("probe", MatterState::Rigid, Shape::Sphere { radius: 0.04 }, Vec3::new(0.0, 0.3, 0.0));
    let (model, mut state) = build(&SceneDesc { world: world(s), bodies: vec![probe] }).unwrap();
    let start = state.rigids[0].position;
    // The hand holds the handle 2 cm to the side: a steady coupling force while the proxy is held back
    // by nothing but its inertia, so the simulation must keep stepping to keep up.
    let dev = sim_device(vec![key(0.0, start, DQuat::IDENTITY), key(0.1, start + glam::DVec3::new(0.02, 0.0, 0.0), DQuat::IDENTITY)]);
    let mut cfg = config("probe");
    cfg.safety.ramp_s = 0.02;
    let mut session = HapticSession::new(&model, &state, &cfg, dev, Mode::RealTime).unwrap();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(300) {
        session.step(&model, &mut state).unwrap();
        session.pace(state.time);
    }
    let sample = session.device_sample();
    assert!(sample.valid && sample.clock > 0.0, "the haptic thread publishes device samples");
    // Stall: publish nothing for 4 watchdog times.
    std::thread::sleep(Duration::from_secs_f64(4.0 * cfg.safety.watchdog_s));
    let stalled = session.device_sample();
    assert_eq!(stalled.sent, Wrench::ZERO, "after a stall the wrench must be zero");
    let report = session.finish();
    let st = &report.stats;
    println!(
        "real time: {} ticks, {:.1} Hz, p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms, {} misses, {} trips",
        st.ticks, st.achieved_rate_hz, st.period_p50_ms, st.period_p99_ms, st.period_max_ms, st.deadline_misses, st.watchdog_trips
    );
    assert_eq!(st.mode, "realtime");
    assert!(st.ticks > 20, "{} ticks", st.ticks);
    assert!(st.achieved_rate_hz > 0.0 && st.period_p50_ms > 0.0);
    assert!(st.watchdog_trips >= 1);
    assert_eq!(report.log.len() as u64, st.ticks);
    check_limits(&report);
}
