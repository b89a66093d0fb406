//! Scene helpers for the closed-loop tests (after tactus-core's test helpers).
#![allow(dead_code)]

use glam::{DQuat, DVec3, Vec3};
use tactus_core::*;
use tactus_haptics::sim::{sim_limits, HandModel, Keyframe, SimDevice, Trajectory};
use tactus_haptics::{HapticConfig, HapticReport, HapticSession};

pub fn world(spacing: f32) -> WorldDesc {
    WorldDesc { spacing, domain_min: Vec3::splat(-1.0), domain_max: Vec3::splat(1.0), ..Default::default() }
}

pub fn body(name: &str, state: MatterState, shape: Shape, position: Vec3) -> BodyDesc {
    BodyDesc::new(name, state, shape, position, MaterialDesc::default())
}

pub fn cuboid(size: Vec3) -> Shape {
    Shape::Box { half_extents: size * 0.5 }
}

/// A static ground slab whose top face is at y = 0.
pub fn ground(spacing: f32, width: f32, layers: u32) -> BodyDesc {
    BodyDesc::ground(spacing, width, layers)
}

/// An open-top static tank with inner size `inner`, walls `layers` thick, inner floor at y = 0.
pub fn tank(spacing: f32, inner: Vec3, layers: u32) -> BodyDesc {
    BodyDesc::open_tank(spacing, inner, layers)
}

/// The scene most haptic tests press into: a rigid probe sphere (radius 4 cm, density 1000) 2 cm above
/// a static ground slab, spacing 2 cm.
pub fn probe_over_ground() -> SceneDesc {
    let probe = body("probe", MatterState::Rigid, Shape::Sphere { radius: 0.04 }, Vec3::new(0.0, 0.06, 0.0));
    SceneDesc { world: world(0.02), bodies: vec![ground(0.02, 0.3, 3), probe] }
}

pub fn key(time: f64, position: DVec3, orientation: DQuat) -> Keyframe {
    Keyframe { time, position, orientation }
}

/// The simulated user following `keys` (world frame, workspace scale 1, offset 0).
pub fn sim_device(keys: Vec<Keyframe>) -> Box<SimDevice> {
    Box::new(SimDevice::new(Trajectory::new(keys).unwrap(), HandModel::default(), sim_limits()))
}

pub fn config(proxy: &str) -> HapticConfig {
    HapticConfig { workspace_offset: Some(DVec3::ZERO), ..HapticConfig::new(proxy) }
}

/// Runs `seconds` of lockstep closed loop; calls `each` after every step.
pub fn run(
    model: &Model,
    state: &mut State,
    session: &mut HapticSession,
    seconds: f64,
    mut each: impl FnMut(&Model, &State, &mut HapticSession),
) {
    let steps = (seconds / model.solver().dt as f64).round() as u64;
    for _ in 0..steps {
        session.step(model, state).unwrap_or_else(|e| panic!("{e}"));
        each(model, state, session);
    }
}

/// Every wrench sent within the device limits.
pub fn check_limits(report: &HapticReport) {
    let l = report.stats.limits.unwrap();
    for r in &report.log {
        assert!(r.wrench.force.length() <= l.max_force * (1.0 + 1e-12), "force {} at t = {}", r.wrench.force, r.time);
        assert!(r.wrench.torque.length() <= l.max_torque * (1.0 + 1e-12), "torque {} at t = {}", r.wrench.torque, r.time);
    }
    assert!(report.stats.max_force_sent_n <= l.max_force * (1.0 + 1e-12));
    assert!(report.stats.max_torque_sent_nm <= l.max_torque * (1.0 + 1e-12));
    println!(
        "passivity energy: min {:.3e} J, final {:.3e} J; max force {:.3} N, max torque {:.4} N·m",
        report.stats.passivity_energy_min_j, report.stats.passivity_energy_final_j, report.stats.max_force_sent_n, report.stats.max_torque_sent_nm
    );
}

/// Every wrench within the limits, and the passivity energy never below −tol.
pub fn check_limits_and_passivity(report: &HapticReport, tol: f64) {
    check_limits(report);
    assert!(report.stats.passivity_energy_min_j >= -tol, "passivity energy went to {} J", report.stats.passivity_energy_min_j);
}

pub fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len().max(1) as f64
}

/// The felt-force spectra of issue 11 (`quiet_haptics.rs`, `multirate.rs`): the library's, which
/// `tactus bench --mixed` uses too.
#[allow(unused_imports)] // used by two of the test binaries that include this module
pub use tactus_haptics::report::rms_above;
