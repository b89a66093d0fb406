//! A fixed number of steps of `tactus bench --mixed`'s haptic scene, for deterministic A/B profiles:
//! `RAYON_NUM_THREADS=1 valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*timed_steps*'
//! target/release/examples/mixed_steps 3000 100 200`. Arguments: moving particles, warm-up steps,
//! measured steps, and optionally `fluid` for `tactus bench`'s fluid cuboid in its tank instead (the
//! Figure 2 case, e.g. `mixed_steps 20000 20 40 fluid`), or `fluid E` for `tactus bench --peer splishsplash`'s
//! weakly compressible case at the density error E (`peer_splash::wcsph_scene`: its speed of sound, cfl and
//! settled start, e.g. `mixed_steps 20000 20 100 fluid 0.001`). Prints the rebuild count and an FNV-1a hash of the final positions and velocities, so
//! two builds can be checked to step bit for bit alike.

use tactus_core::{build, step, Inputs, MatterState, Model, State};

#[inline(never)]
fn timed_steps(model: &Model, state: &mut State, n: u64) {
    let inputs = Inputs::default();
    for _ in 0..n {
        step(model, state, &inputs).expect("the mixed scene steps");
    }
}

fn main() {
    let words: Vec<String> = std::env::args().skip(1).collect();
    let fluid = words.get(3).is_some_and(|w| w == "fluid");
    let args: Vec<u64> = words.iter().take(3).map(|a| a.parse().expect("integer arguments")).collect();
    let (particles, warmup, steps) = (args.first().copied().unwrap_or(3000), args.get(1).copied().unwrap_or(100), args.get(2).copied().unwrap_or(200));
    let at_error = words.get(4).map(|e| e.parse::<f32>().expect("a density error E"));
    let desc = if let (true, Some(e)) = (fluid, at_error) {
        tactus::peer_splash::wcsph_scene(particles as usize, 0.02, e)
    } else if fluid {
        tactus::bench::scene(MatterState::Fluid, particles as usize, 0.02)
    } else {
        tactus::bench::mixed_scene(particles as usize, 0.02)
    };
    let (model, mut state) = build(&desc).expect("the scene builds");
    tactus::run::in_pool(|| {
        warm_up(&model, &mut state, warmup);
        let before = state.neighbor_rebuilds;
        timed_steps(&model, &mut state, steps);
        let mut h = 0xcbf29ce484222325u64;
        for v in state.position.iter().chain(&state.velocity) {
            for c in v.to_array() {
                h = (h ^ c.to_bits() as u64).wrapping_mul(0x100000001b3);
            }
        }
        println!("particles {} steps {} dt {:.4} ms rebuilds {} hash {h:016x}", state.particle_count(), steps, model.solver().dt * 1e3, state.neighbor_rebuilds - before);
    });
}

/// A function of its own, not `timed_steps` (identical code would be folded into one, and collected).
#[inline(never)]
fn warm_up(model: &Model, state: &mut State, n: u64) {
    let inputs = Inputs::default();
    for _ in 0..n {
        step(model, state, &inputs).expect("the mixed scene warms up");
    }
    std::hint::black_box(&state.time);
}
