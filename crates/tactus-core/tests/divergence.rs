//! Divergence diagnostics: the body, the step, the particle by its `particle_id` (as the VTU frames write
//! it), and a remedy that fits the cause.

mod common;

use common::*;
use glam::Vec3;
use tactus_core::*;

/// Steps until the run stops; the error and the state it stopped in.
fn run_to_divergence(model: &Model, state: &mut State, max_steps: u64) -> StepError {
    let inputs = Inputs::default();
    for _ in 0..max_steps {
        if let Err(e) = step(model, state, &inputs) {
            return e;
        }
    }
    panic!("no divergence in {max_steps} steps");
}

/// A water blob thrown onto a small ground: it splashes (so re-sorting shuffles its indices, and ids and
/// indices differ), runs off the edge and falls out of the domain in free flight. The ground's
/// particles come first.
#[test]
fn a_particle_thrown_out_of_the_domain_is_told_to_enlarge_the_domain() {
    let s = 0.02;
    let mut w = world(s);
    w.domain_min = Vec3::new(-0.3, -0.1, -0.3);
    w.domain_max = Vec3::new(0.3, 0.6, 0.3);
    let mut blob = body("blob", MatterState::Fluid, cuboid(Vec3::splat(0.1)), Vec3::new(0.0, 0.1, 0.0));
    blob.velocity = Vec3::new(0.8, -0.5, 0.3);
    let desc = SceneDesc { world: w, bodies: vec![ground(s, 0.4, 2), blob] };
    let (model, mut state) = build(&desc).unwrap();
    let blob_ids = model.bodies()[1].particles.clone();
    let e = run_to_divergence(&model, &mut state, 100_000);
    let StepError::Diverged { body, step, particle, reason, remedy, .. } = &e else { panic!("{e}") };
    assert_eq!(body, "blob", "{e}");
    assert_eq!(*step, state.step);
    assert!(reason.contains("left the domain"), "{e}");
    assert!(remedy.contains("free flight") && remedy.contains("enlarge the domain (world.domain) or raise the walls"), "{e}");
    assert!(!remedy.contains("Reduce world.dt"), "{e}");
    // The id names the particle that is outside, wherever re-sorting has moved it.
    let id = particle.expect("a particle is named");
    let i = state.particle_id.iter().position(|&p| p == id).unwrap();
    let x = state.position[i];
    assert!(!(x.cmpge(model.solver().domain_min).all() && x.cmple(model.solver().domain_max).all()), "particle_id {id} at {x} is inside");
    assert!(blob_ids.contains(&(id as usize)), "{id} is not one of the blob's ids {blob_ids:?}");
    assert!(state.particle_id.iter().enumerate().any(|(k, &p)| p as usize != k), "the fluid was never re-sorted: {} rebuilds, {e}", state.neighbor_rebuilds);
    assert!(e.to_string().contains(&format!("in body \"blob\", particle_id {id}:")), "{e}");
}

/// A rigid body thrown out: its contact force is zero, so it is free flight too.
#[test]
fn a_rigid_body_thrown_out_is_free_flight() {
    let s = 0.02;
    let mut w = world(s);
    w.domain_min = Vec3::new(-0.3, -0.1, -0.3);
    w.domain_max = Vec3::new(0.3, 0.6, 0.3);
    let mut ball = body("ball", MatterState::Rigid, Shape::Sphere { radius: 0.04 }, Vec3::new(0.0, 0.1, 0.0));
    ball.velocity = Vec3::new(0.0, 3.0, 0.0);
    let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![ground(s, 0.4, 2), ball] }).unwrap();
    let e = run_to_divergence(&model, &mut state, 100_000);
    assert!(e.to_string().contains("\"ball\"") && e.to_string().contains("raise the walls"), "{e}");
}

/// A speed above the divergence bound is a time step (or stiffness) problem: the remedy says so.
#[test]
fn a_runaway_speed_is_told_to_reduce_the_time_step() {
    let s = 0.02;
    let mut w = world(s);
    w.solver.speed_of_sound = Some(40.0);
    w.solver.max_speed = Some(25.0);
    let mut ball = body("ball", MatterState::Fluid, cuboid(Vec3::splat(0.06)), Vec3::new(0.0, 1.0, 0.0));
    ball.velocity = Vec3::new(0.0, -30.0, 0.0);
    let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![ball] }).unwrap();
    let e = run_to_divergence(&model, &mut state, 10);
    let StepError::Diverged { particle, reason, remedy, step, .. } = &e else { panic!("{e}") };
    assert_eq!(*step, 1);
    assert!(reason.contains("exceeds the bound 25.000 m/s"), "{e}");
    assert!(remedy.starts_with("Reduce world.dt"), "{e}");
    assert!(particle.is_some_and(|p| p < 27), "{e}");
}
