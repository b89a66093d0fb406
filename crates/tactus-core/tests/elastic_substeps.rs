//! Sub-stepped elasticity (`world.solver.elastic_substeps`, `step.rs` `drift_substepped`): the same
//! physics as the single step at a k times longer step, momentum kept, the time step rule k times the
//! elastic limit.

mod common;
use common::*;
use glam::Vec3;
use tactus_core::*;

/// A column of ν = 0 standing on the ground (E 2·10⁵ Pa, ρ 1000 kg/m³, 20 cm tall, 10 × 10 cm), its weight
/// carried by its own stiffness; the speed of sound 5 m/s, so that the contact's limit (1.6 ms) is far
/// above the column's elastic one (0.57 ms).
fn column_scene(substeps: u32, dt: f32) -> SceneDesc {
    let s = 0.02;
    let mut w = world(s);
    w.solver.speed_of_sound = Some(5.0);
    w.solver.elastic_substeps = substeps;
    w.dt = Some(dt);
    let mut column = body("column", MatterState::Deformable, cuboid(Vec3::new(0.1, 0.2, 0.1)), Vec3::new(0.0, 0.1 + 0.5 * s, 0.0));
    column.material = MaterialDesc { density: 1000.0, viscosity: 20.0, young_modulus: 2.0e5, poisson_ratio: 0.0, ..Default::default() };
    SceneDesc { world: w, bodies: vec![column, ground(s, 0.3, 3)] }
}

/// The column's shortening between its bottom and top layers of particles, averaged over `from..to` s.
fn mean_shortening(desc: &SceneDesc, from: f64, to: f64) -> f64 {
    let (model, mut state) = build(desc).unwrap();
    let r = model.bodies()[0].particles.clone();
    let rest = |i: usize| model.particles().rest_position[i].y;
    let (lo, hi) = r.clone().fold((f32::MAX, f32::MIN), |(lo, hi), i| (lo.min(rest(i)), hi.max(rest(i))));
    let layer = |state: &State, y: f32| {
        let l: Vec<usize> = r.clone().filter(|&i| (rest(i) - y).abs() < 1e-4).collect();
        l.iter().map(|&i| state.position[i].y as f64).sum::<f64>() / l.len() as f64
    };
    run(&model, &mut state, from);
    let (mut sum, mut n) = (0.0, 0);
    let dt = model.solver().dt as f64;
    while state.time < to - 0.5 * dt {
        step(&model, &mut state, &Inputs::default()).unwrap();
        sum += (hi - lo) as f64 - (layer(&state, hi) - layer(&state, lo));
        n += 1;
    }
    sum / n as f64
}

/// The column's static shortening under its own weight with 4 elastic sub-steps at 3 times the step
/// is the single step's within 3%, and both are the 1D elastic one, ρ g (H² − H s) / (2E) between the
/// centres of the top and bottom layers (H the column's height, s the spacing; ν = 0, so no lateral
/// strain), within 15%: time averages over 0.4-1.2 s of the oscillation about it.
#[test]
fn substepped_column_sags_as_the_single_step_and_the_elastic_solution() {
    let single = mean_shortening(&column_scene(1, 5.0e-4), 0.4, 1.2);
    let sub = mean_shortening(&column_scene(4, 1.5e-3), 0.4, 1.2);
    let (h, s) = (0.2f64, 0.02f64);
    let analytic = 1000.0 * 9.81 * (h * h - h * s) / (2.0 * 2.0e5);
    assert!(((sub - single) / single).abs() < 0.03, "sub-stepped {sub:.4e} m vs single step {single:.4e} m");
    for (name, x) in [("single", single), ("sub-stepped", sub)] {
        assert!(((x - analytic) / analytic).abs() < 0.15, "{name}: shortening {x:.4e} m, elastic solution {analytic:.4e} m");
    }
}

/// The time step rule: with k sub-steps the elastic limit is k times the single step's, and the build
/// refuses a dt above it naming world.dt; k outside 1..=32 is refused naming the key.
#[test]
fn elastic_limit_is_k_times_the_single_step_and_bad_counts_are_refused() {
    let one = build(&column_scene(1, 1.0e-4)).unwrap().0.solver().limits.elastic.clone().unwrap().0;
    let four = build(&column_scene(4, 1.0e-4)).unwrap().0.solver().limits.elastic.clone().unwrap().0;
    assert_eq!(four, 4.0 * one);
    assert_eq!(build(&column_scene(1, 1.1 * one)).unwrap_err().field, "world.dt");
    assert!(build(&column_scene(2, 1.9 * one)).is_ok());
    for k in [0, 33] {
        let e = build(&column_scene(k, 1.0e-4)).unwrap_err();
        assert_eq!(e.field, "world.solver.elastic_substeps", "{}", e.message);
        assert!(e.message.contains("from 1 to 32"), "{}", e.message);
    }
}

/// Without gravity or static bodies, fluid, a sub-stepped deformable block and a rigid ball colliding keep
/// the total momentum (the elastic force sums to zero over a body in each sub-step).
#[test]
fn substepped_collision_conserves_momentum() {
    let s = 0.02;
    let mut w = world(s);
    w.gravity = Vec3::ZERO;
    w.solver.speed_of_sound = Some(20.0);
    w.solver.elastic_substeps = 3;
    let (model, mut state) = build(&colliding_bodies(w, 1.0e6)).unwrap();
    // The block (E 10⁶ Pa) is so stiff that a single step could not carry it at this dt.
    let (limits, dt) = (&model.solver().limits, model.solver().dt);
    assert!(dt > 1.5 * limits.elastic.as_ref().unwrap().0 / 3.0, "dt {dt} s, {limits:?}");
    assert_collision_keeps_momentum(&model, &mut state);
}

/// A stiff jelly block (E 10⁶ Pa, ρ 1500 kg/m³) let go on the surface of a tank of water with 4 elastic
/// sub-steps, at a dt (the speed of sound's, 1 ms at 8 m/s) 3.5 times its single-step elastic limit: it stays finite and within the speed bound for 1 s, and lies
/// on the tank floor, its shape close to its rest shape.
#[test]
fn substepped_block_in_fluid_stays_finite() {
    let s = 0.02;
    let mut w = world(s);
    w.solver.speed_of_sound = Some(8.0);
    w.solver.elastic_substeps = 4;
    let water = body("water", MatterState::Fluid, cuboid(Vec3::new(0.36, 0.1, 0.2)), Vec3::new(0.0, 0.05 + 0.5 * s, 0.0));
    let mut jel = body("jelly", MatterState::Deformable, cuboid(Vec3::new(0.1, 0.06, 0.1)), Vec3::new(0.0, 0.15, 0.0));
    jel.material = MaterialDesc { density: 1500.0, viscosity: 2.0, young_modulus: 1.0e6, poisson_ratio: 0.3, ..Default::default() };
    let desc = |dt| SceneDesc { world: WorldDesc { dt, ..w.clone() }, bodies: vec![tank(s, Vec3::new(0.4, 0.3, 0.24), 2), water.clone(), jel.clone()] };
    let (model, _) = build(&desc(None)).unwrap();
    let single = model.solver().limits.elastic.as_ref().unwrap().0 / 4.0;
    let dt = model.solver().dt;
    assert!(dt > 3.5 * single, "dt {dt} s against the single step's elastic limit {single} s");
    let (model, mut state) = build(&desc(Some(dt))).unwrap();
    run(&model, &mut state, 1.0);
    let r = model.bodies()[2].particles.clone();
    let n = r.len() as f32;
    assert!(r.clone().all(|i| state.position[i].is_finite() && state.velocity[i].is_finite()));
    let com = r.clone().map(|i| state.position[i]).sum::<Vec3>() / n;
    assert!(com.y < 0.06, "a block denser than water sinks to the floor: centre at y = {}", com.y);
    let extent = |a: fn(Vec3) -> f32| r.clone().map(|i| a(state.position[i])).fold(f32::MIN, f32::max) - r.clone().map(|i| a(state.position[i])).fold(f32::MAX, f32::min);
    let (ex, ey) = (extent(|p| p.x), extent(|p| p.y));
    assert!((ex - 0.08).abs() < 0.01 && (ey - 0.04).abs() < 0.01, "shape {ex} × {ey} m against 0.08 × 0.04 m between the outer particles");
}
