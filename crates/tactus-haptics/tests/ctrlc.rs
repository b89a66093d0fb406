//! Ctrl-C gives zero wrench (its own test binary: the interrupt flag is process-wide).

mod common;

use common::*;
use glam::{DQuat, DVec3};
use std::time::{Duration, Instant};
use tactus_core::*;
use tactus_haptics::{install_ctrlc_handler, interrupted, HapticSession, Mode, Wrench};

#[test]
fn ctrl_c_zeroes_the_wrench() {
    let (model, mut state) = build(&probe_over_ground()).unwrap();
    let start = state.rigids[0].position;
    let dev = sim_device(vec![key(0.0, start, DQuat::IDENTITY), key(0.3, start - DVec3::new(0.0, 0.035, 0.0), DQuat::IDENTITY)]);
    let mut session = HapticSession::new(&model, &state, &config("probe"), dev, Mode::Lockstep).unwrap();
    run(&model, &mut state, &mut session, 0.5, |_, _, _| {});
    assert!(session.device_sample().sent.force.length() > 1.0);
    install_ctrlc_handler().unwrap();
    assert!(!interrupted());
    let pid = std::process::id().to_string();
    let status = std::process::Command::new("kill").args(["-INT", &pid]).status();
    if !status.is_ok_and(|s| s.success()) {
        eprintln!("SKIPPED: cannot send SIGINT with `kill`");
        return;
    }
    let t0 = Instant::now();
    while !interrupted() {
        assert!(t0.elapsed() < Duration::from_secs(5), "the handler never ran");
        std::thread::sleep(Duration::from_millis(1));
    }
    // The very next tick sends zero, and the simulation side stops coupling.
    session.step(&model, &mut state).unwrap();
    session.step(&model, &mut state).unwrap();
    assert_eq!(session.device_sample().sent, Wrench::ZERO);
    let w = session.wrench(&state);
    let weight = -model.solver().gravity.as_dvec3() * model.rigids()[0].mass;
    assert!((w.force - weight).length() < 1e-9, "only the weight compensation remains: {}", w.force);
    assert_eq!(w.torque, DVec3::ZERO);
    let report = session.finish();
    assert!(report.log.iter().rev().take(2).all(|r| r.wrench == Wrench::ZERO));
}
