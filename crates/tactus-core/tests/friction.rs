//! Coulomb friction between solid bodies (issue 17): a box on a ramp sticks or slides with
//! a = g (sin θ − μ cos θ), a pushed block stops after v²/(2 μ g), a sphere rolls (ω r = v), and friction
//! conserves momentum.

mod common;

use common::*;
use glam::{DVec3, Quat, Vec3};
use tactus_core::*;

const G: f64 = 9.81;

/// A static ramp tilted by `theta` about z (its top face through the origin, falling towards +x) and a
/// rigid box resting on it, one spacing above its top particles; both with friction `mu`. Returns the
/// scene and the ramp's rotation.
fn ramp_scene(theta: f64, mu: f32, static_mu: Option<f32>, block: Shape, block_height: f32) -> (SceneDesc, Quat) {
    let s = 0.01;
    let q = Quat::from_rotation_z(-theta as f32);
    let mut w = world(s);
    w.solver.speed_of_sound = Some(10.0);
    let t = 2.0 * s;
    let mut ramp = body("ramp", MatterState::Static, cuboid(Vec3::new(0.8, t, 0.2)), q * Vec3::new(0.2, -0.5 * t, 0.0));
    ramp.rotation = q;
    ramp.material.friction = mu;
    ramp.material.static_friction = static_mu;
    let mut b = body("box", MatterState::Rigid, block, q * Vec3::new(-0.1, 0.5 * block_height, 0.0));
    b.rotation = q;
    b.material.density = 1000.0;
    b.material.friction = mu;
    b.material.static_friction = static_mu;
    (SceneDesc { world: w, bodies: vec![ramp, b] }, q)
}

/// The box's centre of mass in the ramp's frame (x down the slope, y along its normal), over `seconds`,
/// sampled every step: (t, x, y).
fn slope_track(scene: &SceneDesc, q: Quat, seconds: f64) -> (Model, State, Vec<(f64, f64, f64)>) {
    let (model, mut state) = build(scene).unwrap();
    let inv = q.inverse().as_dquat();
    let mut track = Vec::new();
    let steps = (seconds / model.solver().dt as f64).round() as u64;
    for _ in 0..steps {
        step(&model, &mut state, &Inputs::default()).unwrap_or_else(|e| panic!("{e}"));
        let p = inv * state.rigids[0].position;
        track.push((state.time, p.x, p.y));
    }
    (model, state, track)
}

/// Least-squares fit of x(t) = a0 + a1 t + ½ a t² over the samples: a.
fn fitted_acceleration(samples: &[(f64, f64)]) -> f64 {
    // Normal equations for the basis (1, t, t²), with t centred for conditioning.
    let tm = samples.iter().map(|s| s.0).sum::<f64>() / samples.len() as f64;
    let mut m = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for &(t, x) in samples {
        let b = [1.0, t - tm, (t - tm) * (t - tm)];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += b[i] * b[j];
            }
            r[i] += b[i] * x;
        }
    }
    let m = glam::DMat3::from_cols_array_2d(&m).transpose();
    let c = m.inverse() * DVec3::from_array(r);
    2.0 * c.z
}

#[test]
fn box_on_a_ramp_sticks_below_the_friction_angle() {
    // tan 10° = 0.18 < μ_s = 0.5. Sticking is a stiff tangential viscosity, so a held body creeps at about
    // g sin θ · dt / x, x ≈ 0.5 the fraction of its slip one step removes (docs/physics.md): 1.3 mm/s
    // (2.6 mm in 2 s) at this scene's largest stable step (0.4 ms), 0.8 mm/s at the 0.2 ms used here.
    let (mut scene, q) = ramp_scene(10f64.to_radians(), 0.4, Some(0.5), cuboid(Vec3::new(0.06, 0.03, 0.06)), 0.03);
    scene.world.dt = Some(2e-4);
    let (_, _, track) = slope_track(&scene, q, 2.5);
    // From rest after the contact has settled (0.5 s) to 2 s later.
    let start = track.iter().find(|s| s.0 >= 0.5).unwrap();
    let end = track.last().unwrap();
    let moved = end.1 - start.1;
    println!("box on a 10° ramp, μ_k 0.4, μ_s 0.5: moved {:.3} mm down the slope in 2 s", moved * 1e3);
    assert!(moved.abs() < 2e-3, "the box must stay put: moved {moved} m in 2 s");
}

#[test]
fn box_slides_down_a_ramp_with_coulomb_acceleration() {
    let mu = 0.3f32;
    for deg in [25.0f64, 35.0, 45.0] {
        let theta = deg.to_radians();
        let (scene, q) = ramp_scene(theta, mu, None, cuboid(Vec3::new(0.06, 0.03, 0.06)), 0.03);
        let (_, _, track) = slope_track(&scene, q, 0.5);
        let samples: Vec<(f64, f64)> = track.iter().filter(|s| s.0 >= 0.1).map(|s| (s.0, s.1)).collect();
        let a = fitted_acceleration(&samples);
        let want = G * (theta.sin() - mu as f64 * theta.cos());
        let frictionless = G * theta.sin();
        println!("{deg}°: a = {a:.3} m/s², g (sin θ − μ cos θ) = {want:.3} m/s² (frictionless {frictionless:.3})");
        assert!((a - want).abs() <= 0.1 * want, "at {deg}°: a = {a} vs {want}");
    }
}

#[test]
fn pushed_block_stops_after_the_coulomb_distance() {
    let s = 0.01;
    let mu = 0.4f32;
    let mut w = world(s);
    w.solver.speed_of_sound = Some(10.0);
    let mut floor = ground(s, 0.6, 2);
    floor.material.friction = mu;
    let mut b = body("block", MatterState::Rigid, cuboid(Vec3::new(0.06, 0.03, 0.06)), Vec3::new(-0.15, 0.015, 0.0));
    b.material.friction = mu;
    let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![floor, b] }).unwrap();
    // Settle on the floor, then push: v0 along +x.
    run(&model, &mut state, 0.2);
    let v0 = 1.0f64;
    let rs = &mut state.rigids[0];
    rs.linear_momentum = DVec3::new(v0 * model.rigids()[0].mass, rs.linear_momentum.y, rs.linear_momentum.z);
    let x0 = rs.position.x;
    let mut stopped = None;
    let steps = (0.6 / model.solver().dt as f64).round() as u64;
    for _ in 0..steps {
        step(&model, &mut state, &Inputs::default()).unwrap();
        if stopped.is_none() && state.rigids[0].velocity.x <= 0.0 {
            stopped = Some(state.time);
        }
    }
    let distance = state.rigids[0].position.x - x0;
    let want = v0 * v0 / (2.0 * mu as f64 * G);
    println!("pushed at {v0} m/s, μ = {mu}: stopped after {distance:.4} m (v²/(2 μ g) = {want:.4} m), at t = {stopped:?}");
    assert!(stopped.is_some(), "the block must stop");
    assert!((distance - want).abs() <= 0.1 * want, "distance {distance} vs {want}");
    // And it stays stopped (no creep back or on; the contact may still ring along its normal).
    let v = state.rigids[0].velocity;
    assert!(v.x.hypot(v.z) < 0.01, "still sliding at {v}");
}

#[test]
fn sphere_rolls_down_a_ramp_with_friction() {
    let theta = 20f64.to_radians();
    let radius = 0.04;
    let (scene, q) = ramp_scene(theta, 0.6, None, Shape::Sphere { radius }, 2.0 * radius);
    let (model, state, track) = slope_track(&scene, q, 0.4);
    let inv = q.inverse().as_dquat();
    let rs = &state.rigids[0];
    let v = (inv * rs.velocity).x;
    let omega = -(inv * rs.angular_velocity).z;
    // Rolling radius: the centre's height above the interface between the two particle surfaces (the
    // ramp's top face, y = 0 in its frame).
    let r = track.last().unwrap().2;
    // Rolling without slip: a = g sin θ / (1 + I / (M r²)) (5/7 g sin θ for a solid sphere, I = 2/5 M r²),
    // with the sampled body's own inertia about z.
    let samples: Vec<(f64, f64)> = track.iter().filter(|s| s.0 >= 0.1).map(|s| (s.0, s.1)).collect();
    let a = fitted_acceleration(&samples);
    let rb = &model.rigids()[0];
    let ratio = rb.inertia.z_axis.z / (rb.mass * r * r);
    let rolling = G * theta.sin() / (1.0 + ratio);
    println!(
        "sphere on 20°: v = {v:.4} m/s, ω r = {:.4} m/s (r = {r:.4} m), a = {a:.3} (rolling {rolling:.3} with I/(M r²) = {ratio:.3}, sliding {:.3})",
        omega * r,
        G * theta.sin()
    );
    assert!(v > 0.2, "the sphere must move down the slope, v = {v}");
    assert!((omega * r - v).abs() <= 0.05 * v, "rolling: ω r = {} vs v = {v}", omega * r);
    // The penalty contact's rolling resistance (its pressure is higher ahead of the contact than behind)
    // takes some 10% off.
    assert!(a <= 1.05 * rolling && a >= 0.85 * rolling, "a = {a} vs rolling {rolling}");
}

/// Without gravity or static bodies, a spinning rigid ball hits a deformable block obliquely with friction:
/// total momentum is conserved to round-off, while friction visibly took spin out of the ball.
#[test]
fn friction_conserves_momentum_in_an_isolated_collision() {
    let spin_after = |mu: f32| {
        let s = 0.02;
        let mut w = world(s);
        w.gravity = Vec3::ZERO;
        w.solver.speed_of_sound = Some(20.0);
        let mut jel = body("jelly", MatterState::Deformable, cuboid(Vec3::new(0.2, 0.1, 0.2)), Vec3::ZERO);
        jel.material = MaterialDesc { density: 1000.0, viscosity: 1.0, young_modulus: 3.0e4, poisson_ratio: 0.3, friction: mu, ..Default::default() };
        jel.velocity = Vec3::new(-0.2, 0.1, 0.0);
        let mut ball = body("ball", MatterState::Rigid, Shape::Sphere { radius: 0.05 }, Vec3::new(0.0, 0.13, 0.01));
        ball.velocity = Vec3::new(0.3, -1.0, 0.0);
        ball.angular_velocity = Vec3::new(0.0, 0.0, 15.0);
        ball.material.density = 700.0;
        ball.material.friction = mu;
        let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![jel, ball] }).unwrap();
        let p0 = total_momentum(&model, &state);
        let scale: f64 = (0..model.particle_count()).map(|i| (state.velocity[i].length() * model.particles().mass[i]) as f64).sum();
        let mut peak = 0.0f64;
        for _ in 0..12 {
            run(&model, &mut state, 0.01);
            peak = state.body_force.iter().map(|f| f.length()).fold(peak, f64::max);
        }
        assert!(peak > 5.0, "bodies never really collided (peak interaction force {peak} N)");
        let p = total_momentum(&model, &state);
        println!("μ = {mu}: momentum {p0} -> {p} (scale {scale:.3}), spin {:.3} rad/s", state.rigids[0].angular_velocity.z);
        assert!((p - p0).length() < 1e-5 * scale, "momentum {p0} -> {p} (scale {scale})");
        state.rigids[0].angular_velocity.z
    };
    let free = spin_after(0.0);
    let rough = spin_after(0.8);
    assert!(rough < free - 1.0, "friction must slow the spin: {rough} rad/s with, {free} rad/s without");
}

#[test]
fn friction_is_checked_at_build() {
    let s = 0.02;
    let err = |edit: &dyn Fn(&mut BodyDesc)| {
        let mut b = body("b", MatterState::Rigid, Shape::Sphere { radius: 0.05 }, Vec3::ZERO);
        edit(&mut b);
        build(&SceneDesc { world: world(s), bodies: vec![b] }).unwrap_err()
    };
    let e = err(&|b| b.material.friction = -0.1);
    assert_eq!(e.field, "material.friction");
    let e = err(&|b| b.material.static_friction = Some(f32::NAN));
    assert_eq!(e.field, "material.static_friction");
    let e = err(&|b| {
        b.material.friction = 0.5;
        b.material.static_friction = Some(0.3)
    });
    assert_eq!(e.field, "material.static_friction");
    assert!(e.message.contains("at least"), "{}", e.message);
    let e = err(&|b| {
        b.state = MatterState::Fluid;
        b.material.friction = 0.5
    });
    assert_eq!(e.field, "material.friction");
    assert!(e.message.contains("fluid"), "{}", e.message);
}

/// The sticking term stays stable for a body whose rotational modes have a small effective mass at the
/// contact (a tall rod on its end): it stands still, without chatter.
#[test]
fn rod_standing_on_its_end_stays_calm() {
    let s = 0.01;
    let mut w = world(s);
    w.solver.speed_of_sound = Some(10.0);
    let mut floor = ground(s, 0.3, 2);
    floor.material.friction = 0.8;
    let mut rod = body("rod", MatterState::Rigid, cuboid(Vec3::new(0.02, 0.2, 0.02)), Vec3::new(0.0, 0.1, 0.0));
    rod.material.friction = 0.8;
    let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![floor, rod] }).unwrap();
    run(&model, &mut state, 0.2);
    let mut peak = 0.0f64;
    let steps = (1.0 / model.solver().dt as f64).round() as u64;
    for _ in 0..steps {
        step(&model, &mut state, &Inputs::default()).unwrap();
        let rs = &state.rigids[0];
        let v = rs.velocity + rs.angular_velocity.cross(DVec3::new(0.0, -0.1, 0.0));
        peak = peak.max(DVec3::new(v.x, 0.0, v.z).length());
    }
    let tilt = (state.rigids[0].orientation * DVec3::Y).angle_between(DVec3::Y);
    println!("rod on its end: peak tangential speed at its foot {:.3} mm/s, tilt {:.4}°", peak * 1e3, tilt.to_degrees());
    assert!(peak < 5e-3, "the foot chatters at up to {peak} m/s");
    assert!(tilt < 1f64.to_radians(), "tilted by {}°", tilt.to_degrees());
}
