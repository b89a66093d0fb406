//! A fixed number of steps of `tactus bench --mixed`'s haptic case, for deterministic A/B profiles:
//! `RAYON_NUM_THREADS=1 valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*timed_steps*'
//! target/release/examples/mixed_steps 3000 0 200`. Arguments: moving particles, warm-up steps after
//! the case's own (0: the probe has just reached its depth in the settled pool; see
//! `bench::mixed_driver`), measured steps, and optionally `fluid` for `tactus bench`'s fluid cuboid in
//! its tank instead (the Figure 2 case, no haptics, no own warm-up, e.g. `mixed_steps 20000 20 40
//! fluid`), `fluid E` for `tactus bench --peer splishsplash`'s weakly compressible case at the density
//! error E (`peer_splash::wcsph_scene`: its speed of sound, cfl and settled start, e.g. `mixed_steps 20000
//! 20 100 fluid 0.001`), or `dfsph` / `dfsph2` for the mixed case with DFSPH at dt 1 / 2 ms (`--mixed-solver`,
//! `--mixed-dt`). Prints the rebuild count and an FNV-1a hash of the final positions and velocities,
//! so two builds can be checked to step bit for bit alike. The settling (1,000 steps) and the warm-up
//! run before anything is collected; to skip their instrumentation too (minutes under callgrind), run
//! with `--instr-atstart=no` and `MIXED_STEPS_PAUSE=2`: after the warm-up the example prints `warm`
//! and sleeps 2 s, in which `callgrind_control -i on` switches instrumentation on (tools/callgrind_mixed.sh).

use tactus::bench::MixedSolver;
use tactus::driver::{make_backend, BackendChoice, Driver, DriverOptions};
use tactus_core::{build, MatterState, PressureSolver, Stage};

/// `n` steps; the wall seconds of each stage summed over them (`Stage::ALL`'s order; what the
/// `Instant::now` calls cost is a few hundred instructions a step).
#[inline(never)]
fn timed_steps(driver: &mut Driver, n: u64) -> [f64; Stage::ALL.len()] {
    let mut clock = tactus::bench::StageClock::new();
    for _ in 0..n {
        clock.start();
        driver.advance_observed(&mut [], &mut |s| clock.done(s)).expect("the mixed scene steps");
    }
    clock.seconds
}

fn main() {
    let words: Vec<String> = std::env::args().skip(1).collect();
    let variant = words.get(3).map_or("", String::as_str);
    let args: Vec<u64> = words.iter().take(3).map(|a| a.parse().expect("integer arguments")).collect();
    let (particles, warmup, steps) = (args.first().copied().unwrap_or(3000), args.get(1).copied().unwrap_or(0), args.get(2).copied().unwrap_or(200));
    let (mut driver, own) = match variant {
        "fluid" => {
            let desc = match words.get(4).map(|e| e.parse::<f32>().expect("a density error E")) {
                Some(e) => tactus::peer_splash::wcsph_scene(particles as usize, 0.02, e),
                None => tactus::bench::scene(MatterState::Fluid, particles as usize, 0.02),
            };
            let (model, state) = build(&desc).expect("the scene builds");
            (Driver::new(make_backend(model, state, BackendChoice::Cpu).expect("a CPU backend"), DriverOptions::default()), 0)
        }
        _ => {
            let solver = match variant {
                "" | "wcsph" => MixedSolver::default(),
                "dfsph" => MixedSolver { pressure: PressureSolver::Dfsph, dt: 1.0e-3 },
                "dfsph2" => MixedSolver { pressure: PressureSolver::Dfsph, dt: 2.0e-3 },
                other => panic!("unknown variant {other}: allowed fluid, wcsph, dfsph, dfsph2"),
            };
            tactus::bench::mixed_driver(particles as usize, 0.02, solver, BackendChoice::Cpu).expect("the mixed case builds")
        }
    };
    tactus::run::in_pool(|| {
        warm_up(&mut driver, own + warmup);
        if let Some(pause) = std::env::var("MIXED_STEPS_PAUSE").ok().and_then(|p| p.parse::<f64>().ok()) {
            println!("warm");
            std::thread::sleep(std::time::Duration::from_secs_f64(pause));
        }
        let before = driver.state().neighbor_rebuilds;
        let t = std::time::Instant::now();
        let stages = timed_steps(&mut driver, steps);
        let wall = t.elapsed().as_secs_f64();
        let state = driver.state();
        let mut h = 0xcbf29ce484222325u64;
        for v in state.position.iter().chain(&state.velocity) {
            for c in v.to_array() {
                h = (h ^ c.to_bits() as u64).wrapping_mul(0x100000001b3);
            }
        }
        println!("particles {} steps {} dt {:.4} ms rebuilds {} wall {wall:.3} s hash {h:016x}", state.particle_count(), steps, driver.model().solver().dt * 1e3, state.neighbor_rebuilds - before);
        let (avg, big) = tactus::peer_splash::average_density_error(driver.model(), driver.state());
        println!("density error avg {:.4}% largest {:.4}%", avg * 100.0, big * 100.0);
        let per_step: Vec<String> = Stage::ALL.iter().zip(stages).map(|(s, t)| format!("{} {:.3}", s.name(), t * 1e3 / steps.max(1) as f64)).collect();
        println!("ms a step: {}", per_step.join(", "));
    });
}

/// A function of its own, not `timed_steps` (identical code would be folded into one, and collected).
#[inline(never)]
fn warm_up(driver: &mut Driver, n: u64) {
    for _ in 0..n {
        driver.advance(&mut []).expect("the mixed scene warms up");
    }
    std::hint::black_box(&driver.state().time);
}
