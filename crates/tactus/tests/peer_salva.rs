//! `tactus bench --peer salva` (feature `salva`): the salva cases hold tactus's particles, take a single
//! substep of tactus's dt per step, and move under gravity. No timing assertions.
#![cfg(feature = "salva")]

use tactus::peer_salva::{run_case, SalvaCase};
use tactus_core::{build, MatterState};

const SPACING: f32 = 0.02;
const PARTICLES: usize = 2_000;

fn check_moves(medium: MatterState) {
    let (model, _) = build(&tactus::bench::scene(medium, PARTICLES, SPACING)).unwrap();
    let n_tactus = model.bodies()[model.body_index("medium").unwrap()].particles.len();
    let mut case = SalvaCase::new(medium, PARTICLES, SPACING).unwrap();
    assert_eq!(case.particle_count(), n_tactus, "{}: salva particles != tactus particles", medium.name());
    assert_eq!(case.boundary_particles, model.particle_count() - n_tactus);
    assert_eq!(case.dt, model.solver().dt);
    assert!((case.world.h() - 2.0 * SPACING).abs() < 1e-6, "kernel radius {}", case.world.h());
    let y0: f64 = case.positions().iter().map(|p| p.y as f64).sum::<f64>() / n_tactus as f64;
    for _ in 0..30 {
        case.step();
    }
    assert_eq!(case.substeps, case.steps, "salva substepped dt");
    let pts = case.positions();
    assert!(pts.iter().all(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite()), "non-finite positions");
    let y1: f64 = pts.iter().map(|p| p.y as f64).sum::<f64>() / n_tactus as f64;
    // 30 steps of ~0.5 ms: free fall would be 1.1 mm; the medium settles onto its support, so it must move
    // down, by less than free fall plus a little.
    let t = 30.0 * case.dt as f64;
    let free_fall = 0.5 * 9.81 * t * t;
    assert!(y1 < y0 - 1e-6, "{}: mean height {y0} -> {y1}, did not move down", medium.name());
    assert!(y0 - y1 < 2.0 * free_fall, "{}: mean height {y0} -> {y1}, fell faster than gravity", medium.name());
}

#[test]
fn fluid_moves_under_gravity() {
    check_moves(MatterState::Fluid);
}

#[test]
fn deformable_moves_under_gravity() {
    check_moves(MatterState::Deformable);
}

#[test]
fn timed_run_reports() {
    for medium in [MatterState::Fluid, MatterState::Deformable] {
        let r = run_case(medium, PARTICLES, SPACING, 2, 1, 0.01).unwrap();
        assert_eq!(r.substeps_per_step, 1.0);
        assert!(r.steps_per_second.is_finite() && r.steps_per_second > 0.0);
        assert!(r.real_time_factor > 0.0 && r.timed_steps >= 1);
        assert!(r.particles >= 1_000 && r.boundary_particles > 0);
    }
}

#[test]
fn rigid_is_refused() {
    assert!(!tactus::peer_salva::supports(MatterState::Rigid));
    assert!(SalvaCase::new(MatterState::Rigid, PARTICLES, SPACING).is_err());
}
