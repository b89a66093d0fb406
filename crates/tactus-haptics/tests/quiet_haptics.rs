//! Issue 11: what the hand feels from resting water (felt-force noise) and the passivity of the coupling
//! with a proxy heavier than the device can hold. Lockstep, deterministic. The numbers behind
//! `docs/performance.md` ("Quiet pressure"):
//! `cargo test --release --locked -p tactus-haptics --test quiet_haptics -- --nocapture`

mod common;

use common::*;
use glam::{DQuat, DVec3, Vec3};
use tactus_core::*;
use tactus_haptics::{HapticReport, HapticSession, Mode};

/// A rigid box probe 0.06 m on a side lowered by the simulated user until half-submerged in resting water
/// (spacing 0.02 m, c = 8 m/s) and held still there; the felt force over [1.5, 2.5] s: (mean |F|, rms of
/// F_y above 20 Hz), with the fluid pressure solver `pressure`.
fn held_probe(density_diffusion: f32, pressure: PressureSolver) -> (f64, f64) {
    let s = 0.02;
    let depth = 0.16;
    let mut water = body("water", MatterState::Fluid, cuboid(Vec3::new(0.3, depth, 0.3)), Vec3::new(0.0, 0.5 * depth, 0.0));
    water.material.viscosity = 0.5;
    let mut probe = body("probe", MatterState::Rigid, cuboid(Vec3::splat(0.06)), Vec3::new(0.0, depth + 0.05, 0.0));
    probe.material.density = 500.0;
    let mut w = world(s);
    w.solver.speed_of_sound = Some(8.0);
    w.solver.density_diffusion = density_diffusion;
    w.solver.pressure = pressure;
    let desc = SceneDesc { world: w, bodies: vec![tank(s, Vec3::new(0.3, 0.3, 0.3), 3), water, probe] };
    let (model, mut state) = build(&desc).unwrap();
    let start = state.rigids[0].position;
    let held = DVec3::new(start.x, depth as f64, start.z);
    let dev = sim_device(vec![key(0.0, start, DQuat::IDENTITY), key(0.5, held, DQuat::IDENTITY), key(2.5, held, DQuat::IDENTITY)]);
    let mut session = HapticSession::new(&model, &state, &config("probe"), dev, Mode::Lockstep).unwrap();
    run(&model, &mut state, &mut session, 2.5, |_, _, _| {});
    let report = session.finish();
    check_limits_and_passivity(&report, 1e-9);
    let rows: Vec<_> = report.log.iter().filter(|r| r.time >= 1.5 && r.time < 2.5).collect();
    let mean_force = rows.iter().map(|r| r.wrench.force.length()).sum::<f64>() / rows.len() as f64;
    let fy: Vec<f64> = rows.iter().map(|r| r.wrench.force.y).collect();
    (mean_force, rms_above(&fy, 1e-3, 20.0))
}

/// Density diffusion quiets what the hand feels: the felt force of a probe held still in resting water
/// has less high-frequency (> 20 Hz) noise than with plain weakly compressible SPH.
#[test]
fn probe_held_in_resting_water_feels_less_noise_with_density_diffusion() {
    let (mean_plain, noise_plain) = held_probe(0.0, PressureSolver::Wcsph);
    let (mean, noise) = held_probe(DENSITY_DIFFUSION, PressureSolver::Wcsph);
    println!(
        "probe held half-submerged: felt force {mean_plain:.3} N with {noise_plain:.4} N rms above 20 Hz (plain WCSPH); \
         {mean:.3} N with {noise:.4} N rms (δ-SPH, δ = {DENSITY_DIFFUSION})"
    );
    assert!(mean > 0.1, "the water must hold the probe up: mean felt force {mean} N");
    assert!(noise < 0.8 * noise_plain, "density diffusion should quiet the felt force: {noise} N vs {noise_plain} N rms");
}

/// DFSPH (issue 11): the same probe held half-submerged feels the water hold it up, with at most the
/// issue's 0.02 N rms above 20 Hz, and no more noise than with plain weakly compressible SPH.
#[test]
fn probe_held_in_resting_water_with_dfsph_is_quiet() {
    let (mean_plain, noise_plain) = held_probe(0.0, PressureSolver::Wcsph);
    let (mean, noise) = held_probe(0.0, PressureSolver::Dfsph);
    println!(
        "probe held half-submerged: felt force {mean_plain:.3} N with {noise_plain:.4} N rms above 20 Hz (plain WCSPH); \
         {mean:.3} N with {noise:.4} N rms (DFSPH)"
    );
    assert!(mean > 0.1, "the water must hold the probe up: mean felt force {mean} N");
    assert!(noise <= 0.02, "felt noise {noise} N rms above 20 Hz, target 0.02 N");
    assert!(noise <= noise_plain, "DFSPH should not be noisier than plain WCSPH: {noise} N vs {noise_plain} N rms");
}

/// The heavy proxy: a steel box 0.12 × 0.08 × 0.12 m, density 8000 (9.2 kg as sampled, 90 N,
/// seven times the 12 N the device renders), keyframed down from 0.40 m to 0.16 m in 0.8 s towards a
/// water tank.
fn heavy_box(passivity_controller: Option<bool>) -> HapticReport {
    heavy_box_with(passivity_controller, |_| {})
}

fn heavy_box_with(passivity_controller: Option<bool>, edit: impl FnOnce(&mut tactus_haptics::HapticConfig)) -> HapticReport {
    let s = 0.02;
    let depth = 0.1;
    let mut water = body("water", MatterState::Fluid, cuboid(Vec3::new(0.3, depth, 0.3)), Vec3::new(0.0, 0.5 * depth, 0.0));
    water.material.viscosity = 0.5;
    let mut cup = body("cup", MatterState::Rigid, cuboid(Vec3::new(0.12, 0.08, 0.12)), Vec3::new(0.0, 0.40, 0.0));
    // The box had an open top and a 0.04 m shell: half its 0.08 m height, so no cavity was left
    // and it was sampled solid (9.2 kg at 2 cm). The load checks now refuse such a shell; this is the
    // same solid box.
    cup.material.density = 8000.0;
    let mut w = world(s);
    w.solver.speed_of_sound = Some(8.0);
    let desc = SceneDesc { world: w, bodies: vec![tank(s, Vec3::new(0.3, 0.3, 0.3), 3), water, cup] };
    let (model, mut state) = build(&desc).unwrap();
    let start = state.rigids[0].position;
    let low = start - DVec3::new(0.0, 0.24, 0.0);
    let dev = sim_device(vec![key(0.0, start, DQuat::IDENTITY), key(0.8, low, DQuat::IDENTITY), key(1.0, low, DQuat::IDENTITY)]);
    let mut cfg = config("cup");
    if let Some(c) = passivity_controller {
        cfg.passivity_controller = c;
    }
    edit(&mut cfg);
    let mut session = HapticSession::new(&model, &state, &cfg, dev, Mode::Lockstep).unwrap();
    println!("heavy box: {:.2} kg, gains {:?}", model.rigids()[model.bodies()[2].rigid.unwrap()].mass, session.gains());
    run(&model, &mut state, &mut session, 1.0, |_, _, _| {});
    session.finish()
}

/// A proxy heavier than the device can hold, moved through free space with the default chain. The cause
/// of the issue's −0.08 J is saturation (with a 1000 N force limit the same run stays at E ≥ 0, without the
/// controller). The controller, now on by default, no longer capped below the damping that removes the
/// active component and keeping in reserve the energy a rate-limited release of the force draws, keeps
/// E ≥ 0 (to round-off) with the default rate limit and without it; every wrench within the limits.
#[test]
fn heavy_proxy_keeps_the_default_chain_passive() {
    let without = heavy_box(Some(false));
    let fast = heavy_box_with(None, |c| {
        c.limits.max_force_rate = Some(1e9);
        c.limits.max_torque_rate = Some(1e9);
    });
    let default = heavy_box(None);
    println!(
        "heavy proxy: observer min {:.3e} J without the controller, {:.3e} J with it and no rate limit, {:.3e} J with the default chain",
        without.stats.passivity_energy_min_j, fast.stats.passivity_energy_min_j, default.stats.passivity_energy_min_j
    );
    assert!(without.stats.passivity_energy_min_j < -0.01, "the saturated coupling should show the defect: {}", without.stats.passivity_energy_min_j);
    check_limits_and_passivity(&fast, 1e-9);
    check_limits_and_passivity(&default, 1e-9);
}


