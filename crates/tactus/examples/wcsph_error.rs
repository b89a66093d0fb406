//! The density error of `tactus bench --peer splishsplash`'s weakly compressible case, measured: the Figure 2
//! fluid cuboid (`bench::scene`) stepped for a simulated time at a given speed of sound, printing the
//! fluid's average density error ⟨max(ρ_i/ρ0 − 1, 0)⟩ (the measure DFSPH's `max_density_error` bounds, and
//! SPlisHSPlasH's `maxError`), its largest ρ_i/ρ0 − 1 and the fastest fluid speed every 0.05 s, then the
//! worst of each over the run. `ρ_i` is the state's density ρ0 s_i (with the δ-SPH diffused part; the
//! summation's δ_i/δ0 − 1 alone is the second average). Arguments: particles, speed of sound (m/s),
//! simulated seconds, optionally cfl, a settling time (`world.settle`, s) and the δ-SPH coefficient
//! (`world.solver.density_diffusion`): `wcsph_error 20000 15 1.0 0.4 0.3 0.1`.

use tactus_core::{build, step, Inputs, MatterState};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let num = |k: usize, d: f64| a.get(k).map_or(d, |w| w.parse().expect("numeric arguments"));
    let (particles, c, seconds) = (num(0, 20000.0) as usize, num(1, 15.0) as f32, num(2, 1.0));
    let mut desc = tactus::bench::scene(MatterState::Fluid, particles, 0.02);
    desc.world.solver.speed_of_sound = Some(c);
    if let Some(cfl) = a.get(3) {
        desc.world.solver.cfl = cfl.parse().expect("a numeric cfl");
    }
    if let Some(t) = a.get(4) {
        desc.world.settle = Some(tactus_core::SettleDesc { duration: t.parse().expect("a numeric settling time") });
    }
    if let Some(delta) = a.get(5) {
        desc.world.solver.density_diffusion = delta.parse().expect("a numeric δ");
    }
    let (model, mut state) = build(&desc).expect("the cuboid builds");
    let (p, s) = (model.particles(), model.solver());
    let fluid: Vec<usize> = (0..model.particle_count()).filter(|&i| p.state[i] == MatterState::Fluid).collect();
    println!("fluid {} c {} m/s dt {:.4} ms ({})", fluid.len(), s.speed_of_sound, s.dt * 1e3, s.limits.limited_by());
    let inv_d0 = 1.0 / s.rest_number_density;
    let (mut worst_avg, mut worst_sum_avg, mut worst_max, mut fastest) = (0.0f64, 0.0f64, 0.0f32, 0.0f32);
    let every = (0.05 / s.dt as f64).round().max(1.0) as u64;
    let steps = (seconds / s.dt as f64).round() as u64;
    tactus::run::in_pool(|| {
        for k in 1..=steps {
            step(&model, &mut state, &Inputs::default()).expect("the cuboid steps");
            if k % every != 0 && k != steps {
                continue;
            }
            let (mut avg, mut sum_avg, mut max, mut v) = (0.0f64, 0.0f64, f32::MIN, 0.0f32);
            for &i in &fluid {
                let e = state.density[i] / p.rest_density[i] - 1.0;
                avg += e.max(0.0) as f64;
                sum_avg += (state.number_density[i] * inv_d0 - 1.0).max(0.0) as f64;
                max = max.max(e);
                v = v.max(state.velocity[i].length());
            }
            let (avg, sum_avg) = (avg / fluid.len() as f64, sum_avg / fluid.len() as f64);
            println!("t {:.3} s  average error {:.4}%  (summation {:.4}%)  largest {:.4}%  fastest {:.4} m/s", state.time, avg * 100.0, sum_avg * 100.0, max * 100.0, v);
            (worst_avg, worst_sum_avg, worst_max, fastest) = (worst_avg.max(avg), worst_sum_avg.max(sum_avg), worst_max.max(max), fastest.max(v));
        }
    });
    // The listed pairs of fluid particles (Verlet skin h (1 + SKIN)) that lie beyond h and add zero.
    let (grid, h2) = (state.neighbors(), s.kernel.h * s.kernel.h);
    let (mut listed, mut beyond) = (0usize, 0usize);
    for &i in &fluid {
        for &j in grid.neighbors(i) {
            listed += 1;
            beyond += ((state.position[i] - state.position[j as usize]).length_squared() >= h2) as usize;
        }
    }
    println!("listed pairs of fluid particles {listed}, beyond h {beyond} ({:.1}%)", 100.0 * beyond as f64 / listed.max(1) as f64);
    println!(
        "worst over {steps} steps: average error {:.4}% (summation {:.4}%), largest {:.4}%, fastest {:.4} m/s",
        worst_avg * 100.0,
        worst_sum_avg * 100.0,
        worst_max * 100.0,
        fastest
    );
}
