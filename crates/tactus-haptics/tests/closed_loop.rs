//! Closed-loop tests with the simulated user (issue 3, section 5), in lockstep (deterministic).

mod common;

use common::*;
use glam::{DQuat, DVec3, Vec3};
use tactus_core::*;
use tactus_haptics::{HapticSession, Mode, Wrench};

/// Pressing the proxy into a rigid block: the steady force the user feels equals k_t times the
/// coupling stretch, and it balances the interaction force on the proxy, within 5%.
#[test]
fn press_into_rigid_block_reaches_k_times_stretch() {
    let (model, mut state) = build(&probe_over_ground()).unwrap();
    let p = model.body_index("probe").unwrap();
    let start = state.rigids[0].position;
    // Down 3.5 cm in 0.3 s, below the contact (the sphere's bottom is 2 cm above the ground), then hold.
    let target = start - DVec3::new(0.0, 0.035, 0.0);
    let dev = sim_device(vec![key(0.0, start, DQuat::IDENTITY), key(0.3, target, DQuat::IDENTITY)]);
    let mut session = HapticSession::new(&model, &state, &config("probe"), dev, Mode::Lockstep).unwrap();
    let k_t = session.gains().k_t;
    let mut interaction = Vec::new();
    run(&model, &mut state, &mut session, 1.2, |_, st, _| {
        if st.time > 0.9 {
            interaction.push(st.body_force[p]);
        }
    });
    let report = session.finish();
    let rows: Vec<_> = report.log.iter().filter(|r| r.time > 0.9).collect();
    let felt = rows.iter().map(|r| r.wrench.force).sum::<DVec3>() / rows.len() as f64;
    let stretch = rows.iter().map(|r| r.device.position - r.proxy.position).sum::<DVec3>() / rows.len() as f64;
    let f_int = interaction.iter().sum::<DVec3>() / interaction.len() as f64;
    println!("k_t {k_t:.1} N/m, felt {felt:.4} N, k_t·stretch {:.4} N, interaction {f_int:.4} N", k_t * stretch);
    assert!(felt.y > 1.0, "the user must feel the block push up, felt {felt}");
    assert!((felt + k_t * stretch).length() <= 0.05 * felt.length(), "felt {felt} vs −k_t·stretch {}", -k_t * stretch);
    assert!((felt - f_int).length() <= 0.05 * felt.length(), "felt {felt} vs interaction {f_int}");
    check_limits_and_passivity(&report, 1e-9);
    assert_eq!(report.stats.watchdog_trips, 0);
    assert_eq!(report.stats.nonfinite_wrenches, 0);
}

fn drag_scene(viscosity: f32) -> SceneDesc {
    let s = 0.025;
    let inner = Vec3::new(0.4, 0.2, 0.15);
    let mut water = body("water", MatterState::Fluid, cuboid(Vec3::new(0.4, 0.1, 0.15)), Vec3::new(0.0, 0.05, 0.0));
    water.material.viscosity = viscosity;
    // The probe starts above the water and is lowered into it.
    let mut probe = body("probe", MatterState::Rigid, Shape::Sphere { radius: 0.0375 }, Vec3::new(-0.1, 0.16, 0.0));
    probe.material.density = 1000.0;
    // A speed of sound of 10 m/s keeps the density error near 1% (g H / c² and (v / c)² at 0.4 m/s) at
    // twice the default step.
    let mut w = world(s);
    w.solver.speed_of_sound = Some(10.0);
    SceneDesc { world: w, bodies: vec![tank(s, inner, 2), water, probe] }
}

/// Mean drag felt along −x while the proxy is dragged through the fluid along +x at `speed`.
fn drag(viscosity: f32, speed: f64) -> f64 {
    let (model, mut state) = build(&drag_scene(viscosity)).unwrap();
    let above = state.rigids[0].position;
    let start = DVec3::new(above.x, 0.05, above.z);
    let (lowered, settle) = (0.2, 0.3);
    let travel = 0.14;
    let end = start + DVec3::new(travel, 0.0, 0.0);
    let t_end = settle + travel / speed;
    let dev = sim_device(vec![
        key(0.0, above, DQuat::IDENTITY),
        key(lowered, start, DQuat::IDENTITY),
        key(settle, start, DQuat::IDENTITY),
        key(t_end, end, DQuat::IDENTITY),
    ]);
    let mut session = HapticSession::new(&model, &state, &config("probe"), dev, Mode::Lockstep).unwrap();
    run(&model, &mut state, &mut session, t_end, |_, _, _| {});
    let report = session.finish();
    check_limits_and_passivity(&report, 1e-9);
    // The steady part: after a quarter of the travel until the end.
    let t0 = settle + 0.25 * travel / speed;
    let felt: Vec<f64> = report.log.iter().filter(|r| r.time > t0 && r.time <= t_end).map(|r| -r.wrench.force.x).collect();
    mean(&felt)
}

/// Dragging the proxy through fluid: more drag at the higher speed, and more in a more viscous fluid.
#[test]
fn fluid_drag_grows_with_speed_and_viscosity() {
    let slow = drag(1.0, 0.2);
    let fast = drag(1.0, 0.4);
    let viscous = drag(8.0, 0.2);
    println!("drag at μ = 1 Pa·s: {slow:.4} N at 0.2 m/s, {fast:.4} N at 0.4 m/s; at μ = 8 Pa·s: {viscous:.4} N at 0.2 m/s");
    assert!(slow > 0.0, "drag must oppose the motion, got {slow}");
    assert!(fast > 1.2 * slow, "fast {fast} vs slow {slow}");
    assert!(viscous > 1.2 * slow, "viscous {viscous} vs slow {slow}");
}

fn twist_scene(with_block: bool) -> SceneDesc {
    let s = 0.02;
    let mut bodies = Vec::new();
    if with_block {
        // A static box shell holds a deformable box shell whose cavity holds the proxy, one spacing apart.
        let mut cage = body("cage", MatterState::Static, cuboid(Vec3::splat(0.28)), Vec3::ZERO);
        cage.fill.shell_thickness = Some(0.04 * 0.999);
        let mut jelly = body("jelly", MatterState::Deformable, cuboid(Vec3::splat(0.20)), Vec3::ZERO);
        jelly.fill.shell_thickness = Some(0.05);
        jelly.material = MaterialDesc { density: 1000.0, viscosity: 0.5, young_modulus: 5.0e4, poisson_ratio: 0.3, ..Default::default() };
        bodies.push(cage);
        bodies.push(jelly);
    }
    bodies.push(body("probe", MatterState::Rigid, cuboid(Vec3::splat(0.08)), Vec3::ZERO));
    let mut w = world(s);
    w.solver.speed_of_sound = Some(10.0);
    SceneDesc { world: w, bodies }
}

/// Mean torque felt about y after twisting the device +20° about y.
fn twist(with_block: bool) -> (f64, tactus_haptics::HapticReport) {
    let (model, mut state) = build(&twist_scene(with_block)).unwrap();
    let k = model.bodies()[model.body_index("probe").unwrap()].rigid.unwrap();
    let start = state.rigids[k].position;
    let q = DQuat::from_rotation_y(20f64.to_radians());
    let dev = sim_device(vec![key(0.0, start, DQuat::IDENTITY), key(0.2, start, q)]);
    let mut session = HapticSession::new(&model, &state, &config("probe"), dev, Mode::Lockstep).unwrap();
    run(&model, &mut state, &mut session, 0.5, |_, _, _| {});
    let report = session.finish();
    let felt: Vec<f64> = report.log.iter().filter(|r| r.time > 0.35).map(|r| r.wrench.torque.y).collect();
    (mean(&felt), report)
}

/// Twisting the proxy against a deformable block gives a restoring torque opposite to the twist; in
/// free space the same twist gives almost none.
#[test]
fn twist_against_deformable_block_restores() {
    let (in_block, report) = twist(true);
    let (free, free_report) = twist(false);
    println!("torque felt about y after a +20° twist: {in_block:.4} N·m in the block, {free:.5} N·m in free space");
    assert!(in_block < -0.02, "restoring torque must oppose the twist (−y), got {in_block}");
    assert!(in_block.abs() > 5.0 * free.abs(), "block {in_block} vs free {free}");
    check_limits_and_passivity(&report, 1e-9);
    check_limits_and_passivity(&free_report, 1e-9);
}

/// Pausing the simulation fades the force to zero within the watchdog time; it comes back (ramped)
/// when the simulation resumes.
#[test]
fn pausing_the_simulation_fades_the_force() {
    let (model, mut state) = build(&probe_over_ground()).unwrap();
    let start = state.rigids[0].position;
    let target = start - DVec3::new(0.0, 0.035, 0.0);
    let dev = sim_device(vec![key(0.0, start, DQuat::IDENTITY), key(0.3, target, DQuat::IDENTITY)]);
    let cfg = config("probe");
    let watchdog = cfg.safety.watchdog_s;
    let mut session = HapticSession::new(&model, &state, &cfg, dev, Mode::Lockstep).unwrap();
    run(&model, &mut state, &mut session, 0.6, |_, _, _| {});
    let before = session.device_sample().sent.force.length();
    assert!(before > 1.0, "pressing: {before} N");
    let paused_at = session.clock(&state);
    session.pause(&state, 0.2);
    run(&model, &mut state, &mut session, 0.4, |_, _, _| {});
    let after = session.device_sample().sent.force.length();
    let report = session.finish();
    let last_publish = paused_at;
    let mut zero_from = None;
    for r in report.log.iter().filter(|r| r.time > paused_at && r.time < paused_at + 0.2) {
        if r.time >= last_publish + watchdog + 1e-9 {
            assert_eq!(r.wrench, Wrench::ZERO, "at {} s, {} s after the last step", r.time, r.time - last_publish);
            zero_from.get_or_insert(r.time);
        }
    }
    assert!(zero_from.is_some());
    assert_eq!(report.stats.watchdog_trips, 1);
    assert!(after > 0.5 * before, "the force must come back after the pause: {after} vs {before}");
    // Limits hold. (Passivity does not: while the force is faded the user sinks into the coupling spring
    // for free and is pushed back out when it returns; the observer reports that energy as generated.)
    check_limits(&report);
}

/// An undamped coupling (b_t = b_r = 0) is not passive in sampled time: the observer sees energy
/// generated. The passivity controller dissipates it: the energy stays non-negative.
#[test]
fn passivity_controller_keeps_an_undamped_coupling_passive() {
    let energy = |controller: bool| {
        let (model, mut state) = build(&probe_over_ground()).unwrap();
        let start = state.rigids[0].position;
        let target = start - DVec3::new(0.0, 0.035, 0.0);
        let dev = sim_device(vec![key(0.0, start, DQuat::IDENTITY), key(0.3, target, DQuat::IDENTITY)]);
        let mut cfg = config("probe");
        cfg.gains = tactus_haptics::GainOverrides { b_t: Some(0.0), b_r: Some(0.0), ..Default::default() };
        cfg.passivity_controller = controller;
        let mut session = HapticSession::new(&model, &state, &cfg, dev, Mode::Lockstep).unwrap();
        run(&model, &mut state, &mut session, 0.8, |_, _, _| {});
        let report = session.finish();
        check_limits(&report);
        (report.stats.passivity_energy_min_j, report.stats.passivity_controller_active_ticks)
    };
    let (without, _) = energy(false);
    let (with, active) = energy(true);
    println!("undamped coupling: min energy {without:.3e} J without the controller, {with:.3e} J with it ({active} active ticks)");
    assert!(without < -1e-4, "an undamped sampled coupling should generate energy, min {without}");
    assert!(active > 0);
    assert!(with >= -1e-9, "with the controller the energy stays ≥ 0, min {with}");
}
