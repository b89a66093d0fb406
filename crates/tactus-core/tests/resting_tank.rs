//! Quiet pressure (issue 11): a tank of water left at rest must settle and be hydrostatic, layer by layer.
//!
//! The numbers behind `docs/performance.md` ("Quiet pressure"):
//! `cargo test --release --locked -p tactus-core --test resting_tank -- --nocapture`

mod common;
use common::*;
use glam::Vec3;
use tactus_core::*;

/// What a resting tank looks like after `seconds`.
#[derive(Debug)]
struct Rest {
    /// RMS particle speed, m/s.
    rms_speed: f64,
    /// Largest standard deviation of the pressure within one layer of one spacing, over the layers at
    /// least two spacings below the free surface, as a fraction of the bottom pressure.
    layer_scatter: f64,
    /// The same with the fitted hydrostatic pressure subtracted first: once the particles leave the lattice
    /// planes, a layer one spacing thick spans ρ g s of hydrostatic pressure, whose standard deviation
    /// alone is s / (depth √12) = 2.9% of the bottom pressure here.
    detrended_scatter: f64,
    /// −dP/dy by linear regression over the same particles, Pa/m.
    slope: f64,
    /// Largest density error ρ/ρ0 − 1.
    max_compression: f64,
    /// DFSPH's report (iterations per step), empty for the weakly compressible solver.
    report: String,
}

/// The tank: spacing 0.02 m, c = 8 m/s, 0.2 m of water in a 0.3 m × 0.3 m tank, viscosity 0.5 Pa·s.
fn resting_tank(seconds: f64, edit: impl FnOnce(&mut SceneDesc)) -> Rest {
    resting_tank_relaxed((0.0, 0.0, 0.0), seconds, edit)
}

/// As [`resting_tank`], measured `seconds` after a test-side relaxation `relax = (free, damped, factor)`:
/// `free` seconds of plain steps, then `damped` seconds with the fluid velocities scaled by `factor` after
/// every step (docs/performance.md, "2026-12-22: a relaxed start").
fn resting_tank_relaxed(relax: (f64, f64, f32), seconds: f64, edit: impl FnOnce(&mut SceneDesc)) -> Rest {
    let s = 0.02;
    let depth = 0.2;
    let mut water = body("water", MatterState::Fluid, cuboid(Vec3::new(0.3, depth, 0.3)), Vec3::new(0.0, depth * 0.5, 0.0));
    water.material.viscosity = 0.5;
    let mut w = world(s);
    w.solver.speed_of_sound = Some(8.0);
    let mut desc = SceneDesc { world: w, bodies: vec![water, tank(s, Vec3::new(0.3, 0.3, 0.3), 3)] };
    edit(&mut desc);
    let (model, mut state) = build(&desc).unwrap();
    let fluid = model.bodies()[0].particles.clone();
    run(&model, &mut state, relax.0);
    let pre = (relax.1 / model.solver().dt as f64).round() as u64;
    for _ in 0..pre {
        step(&model, &mut state, &Inputs::default()).unwrap();
        for i in fluid.clone() {
            state.velocity[i] *= relax.2;
        }
    }
    run(&model, &mut state, seconds);
    let n = fluid.len() as f64;
    let rms_speed = (fluid.clone().map(|i| state.velocity[i].length_squared() as f64).sum::<f64>() / n).sqrt();
    let max_compression = fluid.clone().map(|i| (state.density[i] / 1000.0 - 1.0) as f64).fold(f64::MIN, f64::max);
    let top = fluid.clone().map(|i| state.position[i].y).fold(f32::MIN, f32::max) as f64;
    let pts: Vec<(f64, f64)> = fluid
        .clone()
        .map(|i| (state.position[i].y as f64, state.pressure[i] as f64))
        .filter(|p| p.0 < top - 2.0 * s as f64)
        .collect();
    let m = pts.len() as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / m, pts.iter().map(|p| p.1).sum::<f64>() / m);
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let slope = -sxy / sxx;
    let bottom = my + slope * mx;
    let (mut layer_scatter, mut detrended_scatter) = (0.0f64, 0.0f64);
    let layers = (top / s as f64).ceil() as usize;
    for layer in 0..layers {
        let (lo, hi) = (layer as f64 * s as f64, (layer + 1) as f64 * s as f64);
        let sd = |f: &dyn Fn(&(f64, f64)) -> f64| {
            let sel: Vec<f64> = pts.iter().filter(|p| p.0 >= lo && p.0 < hi).map(f).collect();
            let mean = sel.iter().sum::<f64>() / sel.len().max(1) as f64;
            (sel.len() >= 20).then(|| (sel.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / sel.len() as f64).sqrt())
        };
        if let (Some(raw), Some(res)) = (sd(&|p| p.1), sd(&|p| p.1 - (bottom - slope * p.0))) {
            layer_scatter = layer_scatter.max(raw / bottom);
            detrended_scatter = detrended_scatter.max(res / bottom);
        }
    }
    let report = if model.solver().dfsph.is_some() { state.dfsph.report.to_string() } else { String::new() };
    Rest { rms_speed, layer_scatter, detrended_scatter, slope, max_compression, report }
}

/// A resting tank settles (RMS speed after 4 s) and is hydrostatic layer by layer: the pressure scatter
/// within a layer is a small fraction of the bottom pressure and the slope is ρ g. With density
/// diffusion off (plain weakly compressible SPH) the same tank gives 12.6 mm/s and 9.8%: the bounds below
/// (10 mm/s, 5%, 5%) hold only with it.
#[test]
fn resting_tank_settles_and_is_hydrostatic_layer_by_layer() {
    let r = resting_tank(4.0, |d| d.world.solver.density_diffusion = DENSITY_DIFFUSION);
    let rho_g = 1000.0 * 9.81;
    println!(
        "resting tank at 4 s: rms speed {:.2} mm/s, layer scatter {:.2}% of the bottom pressure ({:.2}% less the hydrostatic fit), slope {:.1} Pa/m ({:+.2}% of ρg), max density error {:.3}%",
        r.rms_speed * 1e3,
        r.layer_scatter * 100.0,
        r.detrended_scatter * 100.0,
        r.slope,
        (r.slope / rho_g - 1.0) * 100.0,
        r.max_compression * 100.0
    );
    assert!(r.rms_speed < 0.01, "not settled: rms speed {:.2} mm/s", r.rms_speed * 1e3);
    assert!(r.layer_scatter < 0.05, "pressure within a layer scatters by {:.2}% of the bottom pressure", r.layer_scatter * 100.0);
    assert!((r.slope / rho_g - 1.0).abs() < 0.05, "slope {:.1} Pa/m, ρg = {rho_g:.1}", r.slope);
}


/// Density diffusion only moves density between particles: over each step of a sloshing tank, the
/// change of Σ_i V_i d_i is round-off against the density moved, Σ_i V_i |Δd_i|; and with the
/// coefficient 0 nothing is diffused.
#[test]
fn density_diffusion_conserves_the_diffused_density() {
    let s = 0.02;
    let mut water = body("water", MatterState::Fluid, cuboid(Vec3::new(0.2, 0.12, 0.2)), Vec3::new(0.0, 0.06, 0.0));
    water.velocity = Vec3::new(0.4, 0.0, 0.0);
    let desc = |delta: f32| {
        let mut w = world(s);
        w.solver.density_diffusion = delta;
        SceneDesc { world: w, bodies: vec![water.clone(), tank(s, Vec3::new(0.3, 0.3, 0.2), 2)] }
    };
    let (model, mut state) = build(&desc(0.1)).unwrap();
    let (mut moved, mut worst) = (0.0f64, 0.0f64);
    for _ in 0..200 {
        let (before, ids) = (state.density_diffusion.clone(), state.particle_id.clone());
        step(&model, &mut state, &Inputs::default()).unwrap();
        // A step that re-sorted the fluid (every few neighbour rebuilds) permuted the particles: skip it.
        if ids != state.particle_id {
            continue;
        }
        let (mut net, mut gross) = (0.0f64, 0.0f64);
        for i in model.bodies()[0].particles.clone() {
            let dv = ((state.density_diffusion[i] - before[i]) / state.number_density[i]) as f64;
            net += dv;
            gross += dv.abs();
        }
        moved += gross;
        worst = worst.max(net.abs() / gross.max(1e-300));
    }
    println!("density diffusion: Σ V |Δd| = {moved:.3e} m³ over 200 steps, worst |Σ V Δd| / Σ V |Δd| = {worst:.2e}");
    assert!(moved > 0.0, "nothing was diffused in a sloshing tank");
    assert!(worst < 1e-3, "density diffusion created or destroyed density: {worst:.2e}");
    let (model, mut state) = build(&desc(0.0)).unwrap();
    run(&model, &mut state, 0.1);
    assert!(state.density_diffusion.iter().all(|&d| d == 0.0));
}

/// DFSPH (`world.solver.pressure = "dfsph"`) in the same tank, at its own (flow CFL) time step, 8 times
/// the weakly compressible one here: the solved pressure is hydrostatic (slope ρ g) and the tank settles
/// within 2 s. Measured: 8.9 mm/s, 10.5% layer scatter, slope −1.8%, at dt = 4.04 ms, 12.9 density
/// iterations per step (printed). Broken variants of the solver (full warm start, unrelaxed boundary) gave
/// 46 mm/s and 55% or diverged; two conjugate-gradient steps before the Jacobi iteration (8.0 iterations)
/// let the slope swing by −26% to +14% between 2 and 4 s (docs/performance.md, "DFSPH").
#[test]
fn dfsph_resting_tank_settles_and_is_hydrostatic() {
    let mut dt = 0.0;
    let r = resting_tank(2.0, |d| {
        d.world.solver.pressure = PressureSolver::Dfsph;
        dt = build(d).unwrap().0.solver().dt;
    });
    let rho_g = 1000.0 * 9.81;
    println!(
        "DFSPH resting tank at 2 s (dt {:.2} ms): rms speed {:.2} mm/s, layer scatter {:.2}% of the bottom pressure ({:.2}% less the hydrostatic fit), slope {:.1} Pa/m ({:+.2}% of ρg), max density error {:.3}%",
        dt * 1e3,
        r.rms_speed * 1e3,
        r.layer_scatter * 100.0,
        r.detrended_scatter * 100.0,
        r.slope,
        (r.slope / rho_g - 1.0) * 100.0,
        r.max_compression * 100.0
    );
    println!("{}", r.report);
    assert!(dt > 3.0e-3, "DFSPH's step {dt} s is not the flow CFL limit");
    assert!(r.rms_speed < 0.02, "not settled: rms speed {:.2} mm/s", r.rms_speed * 1e3);
    assert!(r.layer_scatter < 0.2, "pressure within a layer scatters by {:.2}% of the bottom pressure", r.layer_scatter * 100.0);
    assert!((r.slope / rho_g - 1.0).abs() < 0.1, "slope {:.1} Pa/m, ρg = {rho_g:.1}", r.slope);
    assert!(r.max_compression < 0.01, "density error {:.3}%", r.max_compression * 100.0);
}

/// The motion of a resting tank comes from its start on the cubic lattice (issue 11, docs/performance.md
/// "2026-12-22: a relaxed start"): after a test-side relaxation of the same tank (2 s free, then 1 s with
/// the fluid velocities scaled by 0.9 after every step), both solvers are quiet 2 s later: measured
/// δ-SPH 3.32 mm/s, DFSPH 1.94 mm/s, against 18.7 and 8.85 mm/s from the lattice. With density diffusion
/// the pressure is then hydrostatic to 0.31% of the bottom pressure within each layer once the fitted
/// hydrostatic pressure is subtracted (1.37% from the lattice); without that subtraction it is 3.19%, of
/// which 2.9% is the hydrostatic pressure across a layer one spacing thick. DFSPH's scatter stays at
/// 11%, so it is not caused by the motion; and both slopes end 2.6-3.0% steep (not asserted here).
#[test]
fn relaxed_start_settles_the_resting_tank() {
    let relax = (2.0, 1.0, 0.9);
    let delta = resting_tank_relaxed(relax, 2.0, |d| d.world.solver.density_diffusion = DENSITY_DIFFUSION);
    let dfsph = resting_tank_relaxed(relax, 2.0, |d| d.world.solver.pressure = PressureSolver::Dfsph);
    let rho_g = 1000.0 * 9.81;
    for (name, r) in [("delta-SPH", &delta), ("DFSPH", &dfsph)] {
        println!(
            "{name} resting tank 2 s after a relaxed start: rms speed {:.2} mm/s, layer scatter {:.2}% ({:.2}% less the hydrostatic fit), slope {:+.2}% of ρg, max density error {:.3}%",
            r.rms_speed * 1e3,
            r.layer_scatter * 100.0,
            r.detrended_scatter * 100.0,
            (r.slope / rho_g - 1.0) * 100.0,
            r.max_compression * 100.0
        );
        assert!(r.rms_speed < 0.005, "{name}: not settled after a relaxed start: rms speed {:.2} mm/s", r.rms_speed * 1e3);
        assert!((r.slope / rho_g - 1.0).abs() < 0.05, "{name}: slope {:.1} Pa/m, ρg = {rho_g:.1}", r.slope);
    }
    assert!(delta.detrended_scatter < 0.01, "delta-SPH: pressure within a layer scatters by {:.2}% about the hydrostatic fit", delta.detrended_scatter * 100.0);
}
