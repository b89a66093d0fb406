//! A fixed number of DFSPH steps of `tactus bench --peer splishsplash`'s fluid cuboid, for deterministic
//! A/B profiles: `RAYON_NUM_THREADS=1 valgrind --tool=callgrind --collect-atstart=no
//! --toggle-collect='*timed_steps*' target/release/examples/dfsph_steps 20000 0.001 30 5`. Arguments:
//! particles, maximum density error, warm-up steps, measured steps. Prints the iterations of the measured
//! steps and an FNV-1a hash of the final positions and velocities, so two builds can be checked to step bit
//! for bit alike.

use tactus_core::desc::PressureSolver;
use tactus_core::desc::MatterState;
use tactus_core::{build, step, Inputs, Model, State};

#[inline(never)]
fn timed_steps(model: &Model, state: &mut State, n: u64) {
    let inputs = Inputs::default();
    for _ in 0..n {
        step(model, state, &inputs).expect("the cuboid steps");
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |k: usize, d: &str| args.get(k).cloned().unwrap_or_else(|| d.to_string());
    let particles: usize = arg(0, "20000").parse().expect("particles: an integer");
    let error: f32 = arg(1, "0.001").parse().expect("maximum density error: a fraction");
    let warmup: u64 = arg(2, "30").parse().expect("warm-up steps: an integer");
    let steps: u64 = arg(3, "5").parse().expect("measured steps: an integer");
    let mut d = tactus::bench::scene(MatterState::Fluid, particles, 0.02);
    d.world.solver.pressure = PressureSolver::Dfsph;
    d.world.solver.max_density_error = error;
    let (model, mut state) = build(&d).expect("the cuboid builds");
    tactus::run::in_pool(|| {
        warm_up(&model, &mut state, warmup);
        let before = state.dfsph.report;
        let t = std::time::Instant::now();
        timed_steps(&model, &mut state, steps);
        let wall = t.elapsed().as_secs_f64();
        let r = state.dfsph.report;
        let mut h = 0xcbf29ce484222325u64;
        for v in state.position.iter().chain(&state.velocity) {
            for c in v.to_array() {
                h = (h ^ c.to_bits() as u64).wrapping_mul(0x100000001b3);
            }
        }
        println!(
            "particles {} steps {} divergence iterations {} density iterations {} last density error {:.5}% wall {:.3} s hash {h:016x}",
            state.particle_count(),
            steps,
            r.total_divergence_iterations - before.total_divergence_iterations,
            r.total_density_iterations - before.total_density_iterations,
            r.density_error * 100.0,
            wall
        );
    });
}

/// A function of its own, not `timed_steps` (identical code would be folded into one, and collected).
#[inline(never)]
fn warm_up(model: &Model, state: &mut State, n: u64) {
    let inputs = Inputs::default();
    for _ in 0..n {
        step(model, state, &inputs).expect("the cuboid warms up");
    }
    std::hint::black_box(&state.time);
}
