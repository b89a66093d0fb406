//! The haptic loop with the vendor drivers on their fake libraries (tests/fakes/*.c): a device that
//! cannot render torque is sent none, and an OpenHaptics error raised inside the servo callback makes
//! the loop zero the wrench and report the error.

mod common;
mod fakes;

use common::*;
use fakes::{build_fake, Hooks};
use glam::{DMat3, DVec3};
use std::os::raw::{c_int, c_uint};
use std::time::{Duration, Instant};
use tactus_core::*;
use tactus_haptics::vendors::dhd::{DhdConfig, DhdDevice};
use tactus_haptics::vendors::openhaptics::{OpenHapticsConfig, OpenHapticsDevice};
use tactus_haptics::{GainOverrides, HapticConfig, HapticSession, Mode};

/// The device's origin maps 2 cm beside the proxy (x) and the handle is turned 0.5 rad: the coupling
/// pulls and twists.
fn offset_config() -> HapticConfig {
    HapticConfig { workspace_offset: Some(DVec3::new(0.02, 0.06, 0.0)), ..HapticConfig::new("probe") }
}

#[test]
fn a_device_without_torque_output_is_sent_force_only() {
    let Some(lib) = build_fake("fake_dhd", "loop-3dof", &[]) else { return };
    let hooks = Hooks::new(&lib);
    let model_hook: unsafe extern "C" fn(c_int, c_int, c_int, c_int) = hooks.get("fake_set_model");
    unsafe { model_hook(0, 33, 0, 0) }; // omega.3
    // The handle turned 0.5 rad about DHD z (tactus y).
    let r = DMat3::from_rotation_z(0.5);
    let rows: Vec<f64> = (0..3).flat_map(|i| (0..3).map(move |j| r.col(j)[i])).collect();
    let set: unsafe extern "C" fn(c_int, *const f64, *const f64, *const f64, *const f64, c_int) = hooks.get("fake_set_state");
    let z = [0.0; 3];
    unsafe { set(0, z.as_ptr(), rows.as_ptr(), z.as_ptr(), z.as_ptr(), 0) };
    let dev = DhdDevice::open(&DhdConfig { library: Some(lib.clone()), ..Default::default() }).unwrap();
    let (model, mut state) = build(&probe_over_ground()).unwrap();
    // A rotational stiffness given explicitly: the coupling computes a torque, which the safety chain
    // must keep from the device.
    let config = HapticConfig { gains: GainOverrides { k_r: Some(2.0), ..Default::default() }, ..offset_config() };
    let mut session = HapticSession::new(&model, &state, &config, Box::new(dev), Mode::Lockstep).unwrap();
    assert_eq!(session.limits().max_torque, 0.0);
    let last: unsafe extern "C" fn(c_int, *mut f64) = hooks.get("fake_last_wrench");
    let (mut max_force, mut max_torque) = (0.0f64, 0.0f64);
    run(&model, &mut state, &mut session, 0.4, |_, _, _| {
        let mut w = [0f64; 7];
        unsafe { last(0, w.as_mut_ptr()) };
        max_force = max_force.max(DVec3::new(w[0], w[1], w[2]).length());
        max_torque = max_torque.max(DVec3::new(w[3], w[4], w[5]).length());
    });
    let report = session.finish();
    assert!(max_force > 0.5, "the coupling pulls: {max_force} N");
    assert_eq!(max_torque, 0.0, "no torque reaches a device that cannot render it");
    assert_eq!(report.stats.max_torque_sent_nm, 0.0);
    assert!(report.stats.saturated_ticks > 0, "the torque was computed and saturated to 0");
    check_limits(&report);
    let mut w = [1f64; 7];
    unsafe { last(0, w.as_mut_ptr()) };
    assert_eq!(w, [0.0; 7], "zero at the end");
}

#[test]
fn an_openhaptics_servo_error_zeroes_the_wrench_and_is_reported() {
    let Some(lib) = build_fake("fake_hd", "loop-error", &[]) else { return };
    let hooks = Hooks::new(&lib);
    let dev = OpenHapticsDevice::open(&OpenHapticsConfig { library: Some(lib.clone()), ..Default::default() }).unwrap();
    let (model, state) = build(&probe_over_ground()).unwrap();
    let mut session = HapticSession::new(&model, &state, &offset_config(), Box::new(dev), Mode::RealTime).unwrap();
    let last: unsafe extern "C" fn(*mut f64) = hooks.get("fake_last_wrench");
    let force = || {
        let mut w = [0f64; 6];
        unsafe { last(w.as_mut_ptr()) };
        DVec3::new(w[0], w[1], w[2]).length()
    };
    // The simulation publishes (the watchdog stays quiet) while the soft start ramps the force up to
    // the device's continuous limit (the handle is 2 cm from the proxy).
    let publish_until = |session: &mut HapticSession, what: &str, done: &mut dyn FnMut() -> bool| {
        let t0 = Instant::now();
        while !done() {
            assert!(t0.elapsed() < Duration::from_secs(10), "timed out waiting for {what}");
            session.publish(&state);
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    let limit = session.limits().max_force;
    publish_until(&mut session, "the force to build up", &mut || force() > 0.5 * limit);
    // HD_EXCEEDED_MAX_FORCE in the next servo frame.
    let raise: unsafe extern "C" fn(c_uint, c_int) = hooks.get("fake_raise_error");
    unsafe { raise(0x0201, 17) };
    publish_until(&mut session, "the callback to hold zero force", &mut || hooks.count("zero_frames_after_error") > 0);
    // The loop saw the error: it restarts from zero with the soft start, and the force comes back.
    publish_until(&mut session, "the force to come back", &mut || force() > 0.5 * limit);
    let report = session.finish();
    assert!(report.stats.device_errors >= 1);
    let first = report.stats.first_device_error.clone().unwrap_or_default();
    assert!(first.contains("HD_EXCEEDED_MAX_FORCE") && first.contains("0x0201") && first.contains("Max force exceeded"), "{first}");
    // In the log: a tick at full force, then one at exactly zero (the loop's zero, past the rate
    // limit), then the ramp back.
    let forces: Vec<f64> = report.log.iter().map(|r| r.wrench.force.length()).collect();
    let peak = forces.iter().position(|&f| f > 0.5 * limit).unwrap();
    let dropped = forces[peak..].iter().position(|&f| f == 0.0).map(|i| i + peak).expect("a zero wrench after the error");
    assert!(forces[dropped - 1] > 0.2 * limit, "from force straight to zero: {:?}", &forces[dropped.saturating_sub(3)..dropped + 1]);
    check_limits(&report);
    assert_eq!(force(), 0.0, "zero at the end");
}
