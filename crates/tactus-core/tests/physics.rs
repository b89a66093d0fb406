//! Physics checks of the unified SPH world: analytic solutions, conservation laws, invariances.

mod common;
use common::*;
use glam::{Quat, Vec3};
use tactus_core::*;

/// A tank of water at rest: the density error stays below 1% and the pressure grows linearly with depth
/// with the hydrostatic slope ρ g.
#[test]
fn tank_at_rest_is_hydrostatic() {
    let s = 0.02;
    let depth = 0.3;
    let inner = Vec3::new(0.2, 0.4, 0.2);
    let mut water = body("water", MatterState::Fluid, cuboid(Vec3::new(0.2, depth, 0.2)), Vec3::new(0.0, depth * 0.5, 0.0));
    water.material.viscosity = 2.0;
    let desc = SceneDesc { world: world(s), bodies: vec![water, tank(s, inner, 3)] };
    let (model, mut state) = build(&desc).unwrap();
    // 2 s: the slope is still relaxing towards ρ g at 1.5 s (10.9, 10.4, 10.1 kPa/m at 1.5, 2, 2.5 s with
    // δ-SPH on by default; the pressure of a step sees the d carried into it).
    run(&model, &mut state, 2.0);
    let fluid = model.bodies()[0].particles.clone();
    let rho0 = 1000.0f32;
    let max_compression = fluid.clone().map(|i| state.density[i] / rho0 - 1.0).fold(f32::MIN, f32::max);
    assert!(max_compression < 0.01, "max density error {:.3}%", max_compression * 100.0);
    // Settled: the RMS speed (kinetic energy) is small; single particles in the bottom corners keep
    // jittering at a few cm/s, so the maximum is not a measure of rest.
    let rms = (fluid.clone().map(|i| state.velocity[i].length_squared()).sum::<f32>() / fluid.len() as f32).sqrt();
    assert!(rms < 0.02, "not at rest: RMS speed {rms} m/s");

    // Linear regression of pressure against height over particles away from the free surface.
    let top = fluid.clone().map(|i| state.position[i].y).fold(f32::MIN, f32::max);
    let pts: Vec<(f64, f64)> = fluid
        .clone()
        .filter(|&i| state.position[i].y < top - 2.0 * s)
        .map(|i| (state.position[i].y as f64, state.pressure[i] as f64))
        .collect();
    let n = pts.len() as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let slope = -sxy / sxx;
    eprintln!("hydrostatic slope {slope:.1} Pa/m, max density error {:.3}%, RMS speed {rms:.4} m/s", max_compression * 100.0);
    let expected = rho0 as f64 * 9.81;
    assert!((slope - expected).abs() < 0.1 * expected, "dP/d(depth) = {slope:.1} Pa/m, expected {expected:.1}");
    // Layer by layer, the mean pressure lies on that line within 10% of the bottom pressure.
    let line = |y: f64| my - slope * (y - mx);
    let bottom = line(0.0);
    for layer in 0..12 {
        let (lo, hi) = (layer as f64 * 0.02, (layer + 1) as f64 * 0.02);
        let sel: Vec<&(f64, f64)> = pts.iter().filter(|p| p.0 >= lo && p.0 < hi).collect();
        if sel.len() < 20 {
            continue;
        }
        let mean_p = sel.iter().map(|p| p.1).sum::<f64>() / sel.len() as f64;
        let mean_y = sel.iter().map(|p| p.0).sum::<f64>() / sel.len() as f64;
        assert!((mean_p - line(mean_y)).abs() < 0.1 * bottom, "layer at y = {mean_y:.3}: P = {mean_p:.1} Pa, line {:.1}", line(mean_y));
    }
    // The pressure vanishes at the free surface: the line crosses zero within two spacings of the top.
    let zero = mx + my / slope;
    assert!((zero - top as f64).abs() < 2.0 * s as f64, "P = 0 at y = {zero:.3}, surface at {top:.3}");
}

/// A rigid body in free fall follows y0 − ½ g t².
#[test]
fn rigid_free_fall_matches_analytic() {
    let s = 0.02;
    let ball = body("ball", MatterState::Rigid, Shape::Sphere { radius: 0.06 }, Vec3::new(0.0, 2.0, 0.0));
    let mut w = world(s);
    w.domain_min = Vec3::new(-1.0, -2.0, -1.0);
    w.domain_max = Vec3::new(1.0, 2.5, 1.0);
    w.dt = Some(8.0e-4);
    w.solver.speed_of_sound = Some(10.0);
    w.solver.max_speed = Some(100.0);
    let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![ball] }).unwrap();
    let y0 = state.rigids[0].position.y;
    let steps = 800;
    for _ in 0..steps {
        step(&model, &mut state, &Inputs::default()).unwrap();
    }
    let t = steps as f64 * model.solver().dt as f64;
    let fall = y0 - state.rigids[0].position.y;
    let expected = 0.5 * 9.81f32 as f64 * t * t;
    assert!(((fall - expected) / expected).abs() < 1e-4, "fell {fall} m, expected {expected} m");
    let v = state.rigids[0].velocity.y;
    assert!(((v + 9.81f32 as f64 * t) / (9.81 * t)).abs() < 1e-4, "velocity {v}");
}

/// A free rigid body spinning about a non-principal axis keeps its angular momentum (and its energy).
#[test]
fn spinning_rigid_body_keeps_angular_momentum() {
    let s = 0.02;
    let mut brick = body("brick", MatterState::Rigid, cuboid(Vec3::new(0.3, 0.1, 0.18)), Vec3::ZERO);
    brick.angular_velocity = Vec3::new(3.0, 5.0, -2.0);
    let mut w = world(s);
    w.gravity = Vec3::ZERO;
    w.dt = Some(5.0e-4);
    w.solver.speed_of_sound = Some(15.0);
    let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![brick] }).unwrap();
    let l0 = state.rigids[0].angular_momentum;
    let energy = |st: &State| 0.5 * st.rigids[0].angular_velocity.dot(st.rigids[0].angular_momentum);
    let e0 = energy(&state);
    run(&model, &mut state, 2.0);
    let l = state.rigids[0].angular_momentum;
    assert!((l - l0).length() <= 1e-12 * l0.length(), "L changed from {l0} to {l}");
    let e = energy(&state);
    assert!(((e - e0) / e0).abs() < 1e-3, "rotational energy drifted {e0} -> {e}");
    // The body really rotated, and its particles follow the pose.
    assert!(state.rigids[0].orientation.angle_between(glam::DQuat::IDENTITY) > 0.5);
    let i = model.bodies()[0].particles.start;
    let expect = state.rigids[0].position + state.rigids[0].orientation * model.particles().rigid_offset[i].as_dvec3();
    assert!((expect - state.position[i].as_dvec3()).length() < 1e-5);
}

fn jelly(young: f32) -> BodyDesc {
    let mut b = body("jelly", MatterState::Deformable, cuboid(Vec3::new(0.2, 0.12, 0.16)), Vec3::new(0.0, 0.5, 0.0));
    b.material = MaterialDesc { density: 1000.0, viscosity: 0.0, young_modulus: young, poisson_ratio: 0.3, ..Default::default() };
    b
}

fn max_force(state: &State, range: std::ops::Range<usize>) -> f32 {
    range.map(|i| state.force[i].length()).fold(0.0, f32::max)
}

/// A deformable block rotated rigidly by 90° (and translated) feels no elastic force; the same block
/// stretched by 1% does.
#[test]
fn rotated_rest_shape_feels_no_elastic_force() {
    let mut w = world(0.02);
    w.gravity = Vec3::ZERO;
    let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![jelly(5.0e4)] }).unwrap();
    let range = model.bodies()[0].particles.clone();
    let c = Vec3::new(0.0, 0.5, 0.0);
    let stretch = |state: &mut State, f: &dyn Fn(Vec3) -> Vec3| {
        for i in range.clone() {
            state.position[i] = f(model.particles().rest_position[i] - c) + c;
        }
        step::compute_forces(&model, state);
    };
    stretch(&mut state, &|r| r * Vec3::new(1.01, 1.0, 1.0));
    let stretched = max_force(&state, range.clone());
    assert!(stretched > 1e-3, "a stretched block must feel elastic forces ({stretched})");
    for q in [Quat::from_rotation_z(std::f32::consts::FRAC_PI_2), Quat::from_euler(glam::EulerRot::XYZ, 0.4, -2.0, 1.1)] {
        stretch(&mut state, &|r| q * r + Vec3::new(0.1, -0.2, 0.3));
        let rotated = max_force(&state, range.clone());
        assert!(rotated < 1e-3 * stretched, "rotated rest shape: force {rotated} vs stretched {stretched}");
    }
}

/// A uniaxially stretched bar pulls back with the force E·A·strain on its end faces (linear regime).
#[test]
fn uniaxial_stretch_gives_youngs_modulus() {
    let mut w = world(0.02);
    w.gravity = Vec3::ZERO;
    let young = 1.0e5;
    let mut bar = body("bar", MatterState::Deformable, cuboid(Vec3::new(0.4, 0.1, 0.1)), Vec3::ZERO);
    bar.material = MaterialDesc { density: 1000.0, viscosity: 0.0, young_modulus: young, poisson_ratio: 0.0, ..Default::default() };
    let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![bar] }).unwrap();
    let strain = 0.002f32;
    let range = model.bodies()[0].particles.clone();
    for i in range.clone() {
        state.position[i] = model.particles().rest_position[i] * Vec3::new(1.0 + strain, 1.0, 1.0);
    }
    step::compute_forces(&model, &mut state);
    // Net force on the right half = −(E A ε): the left half pulls it back.
    let fx: f64 = range.filter(|&i| model.particles().rest_position[i].x > 0.0).map(|i| state.force[i].x as f64).sum();
    let expected = -(young * 0.1 * 0.1 * strain) as f64;
    assert!(((fx - expected) / expected).abs() < 0.05, "force {fx} N, expected {expected} N");
}

/// A jelly block dropped on the ground neither explodes nor drifts, and comes back near its rest shape.
#[test]
fn dropped_deformable_block_returns_to_rest_shape() {
    let s = 0.02;
    let mut b = jelly(5.0e4);
    b.position = Vec3::new(0.0, 0.06 + 0.05, 0.0);
    b.material.viscosity = 3.0;
    let desc = SceneDesc { world: world(s), bodies: vec![b, ground(s, 0.6, 3)] };
    let (model, mut state) = build(&desc).unwrap();
    run(&model, &mut state, 2.0);
    let r = model.bodies()[0].particles.clone();
    let n = r.len() as f32;
    let com = r.clone().map(|i| state.position[i]).sum::<Vec3>() / n;
    let com0 = r.clone().map(|i| model.particles().rest_position[i]).sum::<Vec3>() / n;
    assert!((com.x - com0.x).abs() < 0.005 && (com.z - com0.z).abs() < 0.005, "drifted: {com0} -> {com}");
    assert!(com.y > 0.04 && com.y < 0.08, "should rest on the ground: centre at y = {}", com.y);
    let vmax = r.clone().map(|i| state.velocity[i].length()).fold(0.0, f32::max);
    assert!(vmax < 0.05, "still moving at {vmax} m/s");
    // Shape error after removing the best rigid motion (rotation from the moment matrix).
    let mut a = glam::Mat3::ZERO;
    for i in r.clone() {
        a += tactus_core::math::outer(state.position[i] - com, model.particles().rest_position[i] - com0);
    }
    let q = tactus_core::math::extract_rotation(&a.into(), Quat::IDENTITY, 50);
    let rms = (r.clone().map(|i| (state.position[i] - com - q * (model.particles().rest_position[i] - com0)).length_squared()).sum::<f32>() / n).sqrt();
    assert!(rms < 0.25 * s, "shape error {rms} m RMS after 2 s");
}

/// Without gravity or static bodies, fluid, deformable and rigid bodies colliding conserve total momentum.
#[test]
fn isolated_scene_conserves_momentum() {
    let s = 0.02;
    let mut w = world(s);
    w.gravity = Vec3::ZERO;
    w.solver.speed_of_sound = Some(20.0);
    let (model, mut state) = build(&colliding_bodies(w, 3.0e4)).unwrap();
    assert_collision_keeps_momentum(&model, &mut state);
}

/// A time step above the stability limits is refused, and the message gives the largest stable one.
#[test]
fn too_large_dt_is_refused_with_the_stable_limit() {
    let mut w = world(0.02);
    w.dt = Some(1.0e-3);
    let mut stiff = jelly(1.0e6);
    stiff.material.density = 1000.0;
    let err = build(&SceneDesc { world: w.clone(), bodies: vec![stiff.clone()] }).unwrap_err();
    assert_eq!(err.field, "world.dt");
    assert!(err.message.contains("elastic wave speed") && err.message.contains("\"jelly\""), "{}", err.message);
    // The limit it prints is accepted, and it is the P-wave CFL limit cfl · s / sqrt((λ + 2μ)/ρ).
    let (l, m) = tactus_core::lame(1.0e6, 0.3);
    let expect = 0.4 * 0.02 / ((l + 2.0 * m) / 1000.0f32).sqrt();
    assert!(err.message.contains(&format!("{expect:.6e}")), "{} (expected {expect:.6e})", err.message);
    w.dt = Some(expect);
    assert!(build(&SceneDesc { world: w, bodies: vec![stiff] }).is_ok());
}

/// The Courant number's rules (docs/physics.md, *Time step*): above 1 it lengthens only the acoustic limit
/// (the elastic one keeps cfl 1), up to 0.85 of the kernel's acoustic stability bound (a support of 1.8
/// spacings has the lowest, 1.73: cfl 1.5 is refused there, with the largest it takes); a medium lighter
/// than the densest fluid carries its waves at c sqrt(ρ_ref/ρ), and the bound for that speed caps the
/// sound limit.
#[test]
fn cfl_above_one_lengthens_the_acoustic_limit_only() {
    let s = 0.02;
    let c = 20.0f32;
    let mut w = world(s);
    w.solver.speed_of_sound = Some(c);
    w.solver.cfl = 1.5;
    let water = body("water", MatterState::Fluid, cuboid(Vec3::new(0.2, 0.1, 0.2)), Vec3::new(0.0, 0.1, 0.0));
    let mut soft = jelly(2.0e4);
    soft.position = Vec3::new(0.0, 0.4, 0.0);
    let (model, _) = build(&SceneDesc { world: w.clone(), bodies: vec![water.clone(), soft.clone()] }).unwrap();
    let limits = &model.solver().limits;
    assert!((limits.sound - 1.5 * s / c).abs() < 1e-9, "sound limit {}", limits.sound);
    let (l, m) = tactus_core::lame(2.0e4, 0.3);
    assert_eq!(limits.elastic.as_ref().unwrap().0, 1.0 * s / ((l + 2.0 * m) / 1000.0f32).sqrt(), "the elastic limit keeps cfl 1");

    // A support of 1.8 spacings: its bound is 1.73, so 1.5 > 0.85 · 1.73 is refused.
    let mut short = w.clone();
    short.solver.support_radius = Some(1.8 * s);
    let err = build(&SceneDesc { world: short.clone(), bodies: vec![water.clone()] }).unwrap_err();
    assert_eq!(err.field, "world.solver.cfl");
    let most = tactus_core::ACOUSTIC_CFL_MARGIN * tactus_core::Kernel::new(1.8 * s).acoustic_cfl_limit(s);
    assert!(err.message.contains(&format!("cfl ≤ {most:.3}")), "{}", err.message);
    short.solver.cfl = most * 0.999;
    assert!(build(&SceneDesc { world: short, bodies: vec![water.clone()] }).is_ok());
    let mut over = w.clone();
    over.solver.cfl = 1.6;
    assert_eq!(build(&SceneDesc { world: over, bodies: vec![water.clone()] }).unwrap_err().field, "world.solver.cfl");

    // A jelly of 640 kg/m³ beside water: its waves run at c / 0.8, so at cfl 1.5 it would step at 1.5 / 0.8
    // = 1.88 of its own sound speed, past the bound 1.83: its bound sets the limit instead.
    soft.material.density = 640.0;
    let bound = tactus_core::ACOUSTIC_CFL_MARGIN * tactus_core::Kernel::new(2.0 * s).acoustic_cfl_limit(s);
    let (model, _) = build(&SceneDesc { world: w.clone(), bodies: vec![water.clone(), soft.clone()] }).unwrap();
    let limits = &model.solver().limits;
    assert!((limits.sound - bound * s * 0.8 / c).abs() < 1e-9, "sound limit {}", limits.sound);
    assert!(limits.limited_by().contains("speed of sound in body \"jelly\""), "{}", limits.limited_by());
    // At the default cfl 0.4 it is far inside the bound (0.5 of its sound speed): cfl · s / c as before.
    w.solver.cfl = 0.4;
    let (model, _) = build(&SceneDesc { world: w, bodies: vec![water, soft] }).unwrap();
    assert_eq!(model.solver().limits.sound, 0.4 * s / c);
    assert_eq!(model.solver().limits.limited_by(), "the speed of sound");
}

/// Materials can be changed between steps (viewer sliders): the elastic force scales with E, and values
/// the fixed time step cannot carry are refused without touching the model.
#[test]
fn materials_change_between_steps_within_the_stability_limits() {
    let mut w = world(0.02);
    w.gravity = Vec3::ZERO;
    w.dt = Some(5.0e-4);
    let (mut model, mut state) = build(&SceneDesc { world: w, bodies: vec![jelly(2.0e4)] }).unwrap();
    let range = model.bodies()[0].particles.clone();
    let stretch = |model: &Model, state: &mut State| {
        for i in range.clone() {
            state.position[i] = model.particles().rest_position[i] * Vec3::new(1.01, 1.0, 1.0);
        }
        step::compute_forces(model, state);
        max_force(state, range.clone())
    };
    let f1 = stretch(&model, &mut state);
    model.set_elasticity(0, 4.0e4, 0.3).unwrap();
    let f2 = stretch(&model, &mut state);
    assert!((f2 / f1 - 2.0).abs() < 1e-3, "twice the modulus, twice the force: {f1} -> {f2}");
    // Too stiff for the world's dt, or out of range: refused, nothing changes.
    let err = model.set_elasticity(0, 1.0e9, 0.3).unwrap_err();
    assert!(err.contains("needs dt"), "{err}");
    assert!(model.set_elasticity(0, 4.0e4, 0.5).is_err());
    assert_eq!(model.bodies()[0].material.young_modulus, 4.0e4);
    // Viscosity: set on every particle of the body; an unstable value is refused.
    model.set_viscosity(0, 3.0).unwrap();
    assert!(model.particles().viscosity[range.clone()].iter().all(|&m| m == 3.0));
    assert!(model.set_viscosity(0, 1.0e6).unwrap_err().contains("needs dt"));
    assert!(model.set_viscosity(0, -1.0).is_err());
    assert!(model.particles().viscosity[range].iter().all(|&m| m == 3.0));
    // The reported limits follow the materials.
    let (l, m) = tactus_core::lame(4.0e4, 0.3);
    let expect = 0.4 * 0.02 / ((l + 2.0 * m) / 1000.0f32).sqrt();
    assert!((model.solver().limits.elastic.as_ref().unwrap().0 - expect).abs() < 1e-9);
    assert!((model.solver().limits.viscous.as_ref().unwrap().0 - 0.04f32 * 0.04 * 1000.0 / 90.0).abs() < 1e-6);
    // The largest stable values (what the viewer's sliders offer) sit exactly on the edge of what the
    // setters accept.
    let e_max = model.max_stable_young_modulus(0, 0.3);
    model.set_elasticity(0, e_max * 0.999, 0.3).unwrap();
    assert!(model.set_elasticity(0, e_max * 1.001, 0.3).is_err());
    let mu_max = model.max_stable_viscosity(0);
    model.set_viscosity(0, mu_max * 0.999).unwrap();
    assert!(model.set_viscosity(0, mu_max * 1.001).is_err());
}
