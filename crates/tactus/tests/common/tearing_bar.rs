//! The scene and the measurement shared by `no_allocation_tearing.rs` and `no_allocation_substeps.rs`: a
//! deformable bar with two drops of blood beside it, warmed up, then torn apart by a fast stretch, with the
//! allocations of the torn steps counted. Each test binary keeps one test (the counting allocator sees every
//! thread of the process).

use glam::Vec3;
use tactus::alloc::allocation_count;
use tactus_core::*;

/// Build the bar scene with `substeps` elastic sub-steps, tear it, and assert that no step allocated.
pub fn tear_the_bar_without_allocating(substeps: u32) {
    let s = 0.01;
    let tissue = MaterialDesc { density: 1000.0, viscosity: 0.5, young_modulus: 2.0e4, poisson_ratio: 0.3, tear_strain: Some(0.1), ..Default::default() };
    let bar = BodyDesc::new("bar", MatterState::Deformable, Shape::Box { half_extents: Vec3::new(0.08, 0.02, 0.02) }, Vec3::ZERO, tissue);
    // Two drops of blood on either side, far enough that the torn bar never reaches them: they keep the
    // bounding box of the moving particles (and so the size of the neighbour grid) what it was in warm-up.
    let blood = MaterialDesc { density: 1060.0, viscosity: 0.05, ..Default::default() };
    let drop = |name: &str, x: f32| BodyDesc::new(name, MatterState::Fluid, Shape::Box { half_extents: Vec3::new(0.02, 0.04, 0.04) }, Vec3::new(x, 0.0, 0.0), blood);
    let mut world = WorldDesc { spacing: s, domain_min: Vec3::splat(-2.0), domain_max: Vec3::splat(2.0), ..Default::default() };
    world.gravity = Vec3::ZERO;
    world.solver.speed_of_sound = Some(10.0);
    world.solver.elastic_substeps = substeps;
    let (model, mut state) = build(&SceneDesc { world, bodies: vec![bar, drop("left", -0.35), drop("right", 0.35)] }).unwrap();
    assert_eq!(model.solver().elastic_substeps, substeps);
    tactus::run::in_pool(|| measure(&model, &mut state));
}

fn measure(model: &Model, state: &mut State) {
    let inputs = Inputs::default();
    // Warm-up (thread pool start, buffer growth) with neighbour rebuilds: the bar drifts to and fro.
    let bar = model.bodies()[0].particles.clone();
    for (k, v) in state.velocity[bar.clone()].iter_mut().enumerate() {
        *v = Vec3::new(if k % 2 == 0 { 0.2 } else { -0.2 }, 0.0, 0.0) * 0.1;
    }
    for _ in 0..200 {
        step(model, state, &inputs).unwrap();
    }
    assert_eq!(state.bonds.broken, 0);
    // Tear the bar apart: a fast stretch along x.
    let centre = bar.clone().map(|i| state.position[i]).sum::<Vec3>() / bar.len() as f32;
    for i in bar.clone() {
        state.velocity[i] = Vec3::new(20.0 * (state.position[i].x - centre.x), 4.0 * (state.position[i].y - centre.y), 0.0);
    }
    let (before, rebuilds) = (allocation_count(), state.neighbor_rebuilds);
    for _ in 0..200 {
        step(model, state, &inputs).unwrap();
    }
    let allocations = allocation_count() - before;
    assert!(state.bonds.broken > 0 && state.bonds.freed > 0, "the measured steps must tear ({} broken, {} freed)", state.bonds.broken, state.bonds.freed);
    assert!(state.neighbor_rebuilds > rebuilds, "the measured steps must include neighbour list rebuilds");
    assert_eq!(allocations, 0, "{allocations} allocations in 200 steps of tearing with {} elastic sub-steps", model.solver().elastic_substeps);
}
