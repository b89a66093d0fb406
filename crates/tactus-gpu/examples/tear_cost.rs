//! The cost of tearing on the GPU backend (docs/gpu.md, "Tearing"): the host flag test
//! (`host::tear_after_stress` on a bar that does not tear) per call, then GPU ms per step of the same bar
//! without and with `tear_strain`, interleaved three times. `tear_cost [LENGTH]`: a LENGTH × 8 × 8 bar.
use glam::Vec3;
use tactus_core::*;
use tactus_gpu::GpuBackend;
fn bar(tear: Option<f32>, n: usize) -> (Model, State) {
    let s = 0.01;
    let w = WorldDesc { spacing: s, domain_min: Vec3::splat(-1.0), domain_max: Vec3::splat(1.0), gravity: Vec3::ZERO, ..Default::default() };
    let mut w = w; w.solver.speed_of_sound = Some(20.0);
    let material = MaterialDesc { density: 1000.0, viscosity: 1.0, young_modulus: 2.0e4, poisson_ratio: 0.3, tear_strain: tear, ..Default::default() };
    let bar = BodyDesc::new("bar", MatterState::Deformable, Shape::Box { half_extents: Vec3::new(n as f32 * s, 8.0 * s, 8.0 * s) * 0.5 }, Vec3::ZERO, material);
    let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![bar] }).unwrap();
    for i in model.bodies()[0].particles.clone() { state.velocity[i] = Vec3::X * 0.2 * model.particles().rest_position[i].x.signum(); }
    (model, state)
}
fn main() {
    let n: usize = std::env::args().nth(1).map_or(32, |a| a.parse().unwrap());
    {
        let (m, mut s) = bar(Some(0.25), n);
        step::compute_forces(&m, &mut s);
        for round in 0..3 {
            let t = std::time::Instant::now();
            for _ in 0..1000 { assert!(!tactus_core::backend::host::tear_after_stress(&m, &mut s)); }
            println!("host flag test round {round}, {} particles: {:.1} us/call", m.particle_count(), t.elapsed().as_secs_f64() * 1e3);
        }
    }
    for round in 0..3 {
        for tear in [None, Some(0.25)] {
            let (m, s) = bar(tear, n);
            let np = m.particle_count();
            let mut g = GpuBackend::new(m, s).unwrap();
            g.compute_forces();
            for _ in 0..10 { g.step(&Inputs::default(), &mut |_| {}).unwrap(); }
            let t = std::time::Instant::now();
            for _ in 0..100 { g.step(&Inputs::default(), &mut |_| {}).unwrap(); }
            println!("round {round} particles {np} tear {:?}: {:.3} ms/step, broken {}", tear, t.elapsed().as_secs_f64() * 10.0, g.state().bonds.broken);
        }
    }
}
