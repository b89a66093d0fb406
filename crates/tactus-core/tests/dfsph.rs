//! DFSPH (`world.solver.pressure = "dfsph"`, `dfsph.rs`): its density error stays under the bound it is
//! given, it conserves momentum between bodies as the weakly compressible solver does, and a floating
//! body finds Archimedes' depth. The resting tank is in `resting_tank.rs`.

mod common;
use common::*;
use glam::Vec3;
use tactus_core::*;

fn dfsph(w: &mut WorldDesc) {
    w.solver.pressure = PressureSolver::Dfsph;
}

/// A sloshing tank (the water thrown sideways at 0.6 m/s, reaching 2 m/s): after every step, the
/// solver's own (predicted) error is within `max_density_error` and no solve hit the iteration cap, for
/// the bounds 0.1% and 0.02%; and the average compression the particles really reach (by summation, as
/// the solver averages it) stays below 0.5%. Measured: 0.30% and 0.22%, the prediction being linear in
/// dt over a 4.8 ms step (the weakly compressible solver's default c allows about 1%).
#[test]
fn dfsph_density_error_stays_under_its_maximum_in_a_sloshing_tank() {
    for bound in [1.0e-3f32, 2.0e-4] {
        let s = 0.02;
        let mut water = body("water", MatterState::Fluid, cuboid(Vec3::new(0.2, 0.14, 0.16)), Vec3::new(-0.04, 0.07, 0.0));
        water.velocity = Vec3::new(0.6, 0.0, 0.0);
        water.material.viscosity = 0.1;
        let mut w = world(s);
        dfsph(&mut w);
        w.solver.max_density_error = bound;
        let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![water, tank(s, Vec3::new(0.32, 0.3, 0.16), 2)] }).unwrap();
        let fluid = model.bodies()[0].particles.clone();
        let d0 = model.solver().rest_number_density as f64;
        let (mut worst_solver, mut worst_real, mut peak_speed) = (0.0f64, 0.0f64, 0.0f32);
        let steps = (0.8 / model.solver().dt as f64) as usize;
        for _ in 0..steps {
            step(&model, &mut state, &Inputs::default()).unwrap();
            let r = state.dfsph.report;
            worst_solver = worst_solver.max(r.density_error);
            let real = fluid.clone().map(|i| (state.number_density[i] as f64 / d0 - 1.0).max(0.0)).sum::<f64>() / fluid.len() as f64;
            worst_real = worst_real.max(real);
            peak_speed = fluid.clone().map(|i| state.velocity[i].length()).fold(peak_speed, f32::max);
        }
        let r = state.dfsph.report;
        println!(
            "sloshing, bound {:.3}%: dt {:.2} ms, worst solver error {:.4}%, worst real average compression {:.4}%, peak speed {peak_speed:.2} m/s; {r}",
            bound * 100.0,
            model.solver().dt * 1e3,
            worst_solver * 100.0,
            worst_real * 100.0
        );
        assert!(peak_speed > 0.3, "the water did not slosh");
        assert_eq!(r.capped_solves, 0, "a solve stopped at the iteration cap");
        assert!(worst_solver <= bound as f64, "solver error {worst_solver} above {bound}");
        assert!(worst_real <= 0.005, "real average compression {:.3}%", worst_real * 100.0);
    }
}

/// The isolated scene of `physics.rs` (fluid blob, jelly and ball colliding, no gravity, no static body)
/// with DFSPH: the total momentum stays what it was to round-off, as with the weakly compressible solver;
/// with gravity, its change is the external impulse M g t.
#[test]
fn dfsph_keeps_newtons_third_law() {
    for gravity in [Vec3::ZERO, Vec3::new(0.0, -9.81, 0.0)] {
        let s = 0.02;
        let mut w = world(s);
        w.gravity = gravity;
        w.solver.speed_of_sound = Some(20.0);
        dfsph(&mut w);
        let mut fluid = body("blob", MatterState::Fluid, cuboid(Vec3::splat(0.12)), Vec3::new(-0.1, 0.0, 0.0));
        fluid.velocity = Vec3::new(1.0, 0.0, 0.0);
        fluid.material.viscosity = 0.5;
        let mut jel = body("jelly", MatterState::Deformable, cuboid(Vec3::splat(0.1)), Vec3::new(0.1, 0.02, 0.0));
        jel.material = MaterialDesc { young_modulus: 3.0e4, viscosity: 1.0, ..MaterialDesc::default() };
        jel.velocity = Vec3::new(-0.5, 0.1, 0.0);
        let mut ball = body("ball", MatterState::Rigid, Shape::Sphere { radius: 0.05 }, Vec3::new(0.0, 0.14, 0.02));
        ball.velocity = Vec3::new(0.0, -1.0, 0.0);
        ball.angular_velocity = Vec3::new(0.0, 0.0, 4.0);
        ball.material.density = 700.0;
        let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![fluid, jel, ball] }).unwrap();
        let mass: f64 = (0..model.particle_count()).map(|i| model.particles().mass[i] as f64).sum();
        let p0 = total_momentum(&model, &state);
        let scale: f64 = (0..model.particle_count()).map(|i| (state.velocity[i].length() * model.particles().mass[i]) as f64).sum();
        let (mut peak, t0) = (0.0f64, state.time);
        for _ in 0..15 {
            run(&model, &mut state, 0.01);
            peak = state.body_force.iter().map(|f| f.length()).fold(peak, f64::max);
        }
        assert!(state.dfsph.report.solves > 0);
        assert!(peak > 10.0, "bodies never really collided (peak interaction force {peak} N)");
        let expected = p0 + gravity.as_dvec3() * mass * (state.time - t0);
        let p = total_momentum(&model, &state);
        println!("DFSPH, gravity {gravity}: momentum {p0} -> {p}, expected {expected} (scale {scale:.3}), peak force {peak:.1} N");
        assert!((p - expected).length() < 1e-5 * scale, "momentum {p0} -> {p}, expected {expected} (scale {scale})");
    }
}

/// A box of density 500 kg/m³ dropped on water in a tank floats at Archimedes' depth with DFSPH: the
/// fluid force on it equals its weight, and half of it is below the water line, within 0.2 of its height.
/// The margin covers SPH's free surface: the pressure vanishes over the top layer of particles, so the
/// hydrostatic water line sits about a spacing (0.17 of the box) below the geometric one; measured 0.67
/// with DFSPH, 0.69 with the weakly compressible solver in the same scene.
#[test]
fn dfsph_box_floats_at_archimedes_depth() {
    let s = 0.02;
    let depth = 0.16;
    let inner = Vec3::new(0.36, 0.34, 0.36);
    let mut water = body("water", MatterState::Fluid, cuboid(Vec3::new(inner.x, depth, inner.z)), Vec3::new(0.0, depth * 0.5, 0.0));
    water.material.viscosity = 0.5;
    let side = 0.12;
    let mut wood = body("wood", MatterState::Rigid, cuboid(Vec3::splat(side)), Vec3::new(0.0, depth + side * 0.5 + s, 0.0));
    wood.material.density = 500.0;
    let mut w = world(s);
    dfsph(&mut w);
    w.solver.speed_of_sound = Some(6.0);
    let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![water, wood, tank(s, inner, 2)] }).unwrap();
    let (fluid, k) = (model.bodies()[0].particles.clone(), model.bodies()[1].rigid.unwrap());
    let weight = model.rigids()[k].mass * 9.81;
    run(&model, &mut state, 1.5);
    // Average the last 0.5 s: the water line away from the box (the mean height of the top layer of
    // fluid particles more than 3 spacings from the box, plus half a spacing) and the share of the box's
    // volume below it, each particle a cube of one spacing: the displaced volume of Archimedes, whatever
    // the tilt (a cube of half the water's density need not float face up; upright this is the depth of
    // its bottom face below the line over its side).
    let far = 0.5 * side + 3.0 * s;
    let (mut submerged, mut force, mut n) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..25 {
        run(&model, &mut state, 0.02);
        let centre = state.rigids[k].position.as_vec3();
        let away: Vec<f32> = fluid
            .clone()
            .filter(|&i| (state.position[i].x - centre.x).abs() > far || (state.position[i].z - centre.z).abs() > far)
            .map(|i| state.position[i].y)
            .collect();
        let top = away.iter().cloned().fold(f32::MIN, f32::max);
        let layer: Vec<f32> = away.into_iter().filter(|&y| y > top - s).collect();
        let line = layer.iter().sum::<f32>() / layer.len() as f32 + 0.5 * s;
        let wood_particles = model.bodies()[1].particles.clone();
        let below: f32 = wood_particles.clone().map(|i| ((line - state.position[i].y) / s + 0.5).clamp(0.0, 1.0)).sum();
        submerged += (below / wood_particles.len() as f32) as f64;
        force += state.body_force[1].y;
        n += 1.0;
    }
    let (submerged, force) = (submerged / n, force / n);
    println!("DFSPH floating box: submerged fraction {submerged:.3} (Archimedes: 0.5), fluid force {force:.2} N vs weight {weight:.2} N, dt {:.2} ms; {}", model.solver().dt * 1e3, state.dfsph.report);
    assert!((submerged - 0.5).abs() < 0.2, "submerged fraction {submerged:.3}, Archimedes says 0.5");
    assert!((force / weight - 1.0).abs() < 0.05, "fluid force {force:.2} N, weight {weight:.2} N");
}

/// DFSPH's settings are checked when the world is built, naming the field: error bounds in (0, 0.1], no
/// density diffusion (a weakly compressible remedy) with it; and its time step is the flow limit, not the
/// speed of sound, in a scene of fluid and static bodies only.
#[test]
fn dfsph_settings_are_checked_and_set_the_time_step() {
    let s = 0.02;
    let water = body("water", MatterState::Fluid, cuboid(Vec3::new(0.2, 0.2, 0.2)), Vec3::new(0.0, 0.1, 0.0));
    let scene = |edit: &dyn Fn(&mut SolverDesc)| {
        let mut w = world(s);
        dfsph(&mut w);
        w.solver.speed_of_sound = Some(20.0);
        edit(&mut w.solver);
        SceneDesc { world: w, bodies: vec![water.clone(), tank(s, Vec3::new(0.24, 0.3, 0.24), 2)] }
    };
    let err = build(&scene(&|s| s.max_density_error = 0.0)).unwrap_err();
    assert_eq!(err.field, "world.solver.max_density_error");
    let err = build(&scene(&|s| s.max_divergence_error = 0.5)).unwrap_err();
    assert_eq!(err.field, "world.solver.max_divergence_error");
    let (model, _) = build(&scene(&|_| {})).unwrap();
    // Density diffusion, on by default for the weakly compressible solver, is not used: DFSPH solves for
    // the density (the scene reader rejects a scene that sets both).
    assert_eq!(scene(&|_| {}).world.solver.density_diffusion, DEFAULT_DENSITY_DIFFUSION);
    assert_eq!(model.solver().density_diffusion, 0.0);
    // Free fall over the 0.2 m of water: v = sqrt(2 g 0.2), dt = cfl s / v, far above cfl s / c.
    let v = (2.0f32 * 9.81 * 0.2).sqrt();
    assert!((model.solver().dt - 0.4 * s / v).abs() < 1e-6 * model.solver().dt, "dt {} vs the flow limit {}", model.solver().dt, 0.4 * s / v);
    assert!(model.solver().dt > 5.0 * 0.4 * s / 20.0);
    assert!(model.solver().limits.limited_by().contains("flow speed"), "{}", model.solver().limits.limited_by());
}
