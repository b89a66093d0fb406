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
    /// Mean density ρ/ρ0 of the fitted particles (the column's compression).
    mean_density: f64,
    /// Mean over the interior particles (one support radius from the walls, floor and surface) of the
    /// yy entry of the pressure force's moment A_i = Σ_j V_j (x_j − x_i) ⊗ ∇W(x_i − x_j), V = 1/δ: the
    /// factor by which the discrete pressure force falls short of −V ∇P for a linear pressure field. At
    /// rest −V A ∇P balances m g, so the fitted slope is ρ g / A_yy.
    a_yy: f64,
    /// The mean pressure of the fitted particles over the equation of state's stiffness B = ρ0 c²: the
    /// compression the weakly compressible equation of state asks for (δ/δ0 − 1 = P/B).
    eos_compression: f64,
    /// The fitted pressure at the floor (y = 0) over the fluid's weight per floor area M g / A.
    bottom_vs_weight: f64,
}

/// The tank: spacing 0.02 m, c = 8 m/s, 0.2 m of water in a 0.3 m × 0.3 m tank, viscosity 0.5 Pa·s,
/// measured `seconds` after t = 0; `edit` may set `world.settle` (then t = 0 is after the settling).
fn resting_tank(seconds: f64, edit: impl FnOnce(&mut SceneDesc)) -> Rest {
    let (model, mut state) = tank_world(edit);
    run(&model, &mut state, seconds);
    measure(&model, &state)
}

/// The tank, built (and settled, if `edit` asks for it).
fn tank_world(edit: impl FnOnce(&mut SceneDesc)) -> (Model, State) {
    let s = 0.02;
    let depth = 0.2;
    let mut water = body("water", MatterState::Fluid, cuboid(Vec3::new(0.3, depth, 0.3)), Vec3::new(0.0, depth * 0.5, 0.0));
    water.material.viscosity = 0.5;
    let mut w = world(s);
    w.solver.speed_of_sound = Some(8.0);
    let mut desc = SceneDesc { world: w, bodies: vec![water, tank(s, Vec3::new(0.3, 0.3, 0.3), 3)] };
    edit(&mut desc);
    let (model, state) = build(&desc).unwrap();
    assert_eq!((state.time, state.step), (0.0, 0), "the run starts at t = 0, after any settling");
    (model, state)
}

/// [`resting_tank`] at `seconds` and one step later.
fn resting_tank_two_steps(seconds: f64, edit: impl FnOnce(&mut SceneDesc)) -> (Rest, Rest) {
    let (model, mut state) = tank_world(edit);
    run(&model, &mut state, seconds);
    let first = measure(&model, &state);
    step(&model, &mut state, &Inputs::default()).unwrap();
    (first, measure(&model, &state))
}

/// [`Rest`] of the tank now.
fn measure(model: &Model, state: &State) -> Rest {
    let s = model.solver().spacing;
    let fluid = model.bodies()[0].particles.clone();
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
    let mean_density = fluid.clone().filter(|&i| (state.position[i].y as f64) < top - 2.0 * s as f64).map(|i| state.density[i] as f64 / 1000.0).sum::<f64>() / m;
    let kernel = model.solver().kernel;
    let h = kernel.h as f64;
    let interior: Vec<usize> = fluid
        .clone()
        .filter(|&i| {
            let x = state.position[i].as_dvec3();
            x.x.abs().max(x.z.abs()) < 0.15 - h && x.y > h && x.y < top - h
        })
        .collect();
    let a_yy = interior
        .iter()
        .map(|&i| {
            fluid.clone().map(|j| {
                let d = state.position[i] - state.position[j];
                (-d.y * kernel.gradient(d).y / state.number_density[j]) as f64
            }).sum::<f64>()
        })
        .sum::<f64>()
        / interior.len() as f64;
    let eos_compression = pts.iter().map(|p| p.1).sum::<f64>() / m / model.solver().stiffness as f64;
    let weight = fluid.clone().map(|i| model.particles().mass[i] as f64).sum::<f64>() * 9.81;
    let bottom_vs_weight = bottom / (weight / (0.3 * 0.3));
    Rest { rms_speed, layer_scatter, detrended_scatter, slope, max_compression, report, mean_density, a_yy, eos_compression, bottom_vs_weight }
}

/// A resting tank settles (RMS speed after 4 s) and is hydrostatic layer by layer: the pressure scatter
/// within a layer is a small fraction of the bottom pressure and the slope is ρ g. With density
/// diffusion off (plain weakly compressible SPH) the same tank gives 12.6 mm/s and 9.8%: the bounds below
/// (10 mm/s, 5%, 5%) hold only with it.
#[test]
fn resting_tank_settles_and_is_hydrostatic_layer_by_layer() {
    let r = resting_tank(4.0, |d| {
        d.world.solver.pressure = PressureSolver::Wcsph;
        d.world.solver.density_diffusion = DENSITY_DIFFUSION;
    });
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
/// iterations per step (printed); with the Chebyshev acceleration (`solver/dfsph.rs`) 8.65 mm/s, 10.56%,
/// +0.58%, 8.0 iterations. Broken variants of the solver (full warm start, unrelaxed boundary) gave
/// 46 mm/s and 55% or diverged; two conjugate-gradient steps before the Jacobi iteration (8.0 iterations)
/// let the slope swing by −26% to +14% between 2 and 4 s (docs/performance.md, "DFSPH").
#[test]
fn dfsph_resting_tank_settles_and_is_hydrostatic() {
    let mut dt = 0.0;
    let r = resting_tank(2.0, |d| {
        d.world.solver.pressure = PressureSolver::Dfsph;
        d.world.solver.density_diffusion = 0.0;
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
/// "2026-12-22: a relaxed start"): with `world.settle` (the fluid stepped for 3 s before t = 0, the last
/// second damped, `tactus_core::settle`) both solvers are quiet 2 s after t = 0.
/// The motion of a resting tank comes from its start on the cubic lattice (issue 11, docs/performance.md
/// "2026-12-22: a settled start"): with `world.settle = { duration = 3 }` (the fluid stepped for 3 s before
/// t = 0, the last second damped, `tactus_core::settle`) both solvers are quiet 2 s after t = 0, where from
/// the lattice they move at 18.7 mm/s (δ-SPH) and 8.85 mm/s (DFSPH). Measured: δ-SPH 3.14 mm/s, DFSPH
/// 2.08 mm/s.
///
/// Hydrostatics, dP/dy = −ρ g with ρ the fluid's own density: the weakly compressible column at c = 8 m/s
/// is compressed by P/B (3% at the floor, ρ̄ = 1.019 ρ0 over the fitted particles), which is the whole of
/// its slope's +2.9% against ρ0 g: against ρ̄ g it is +0.97%; the rest is the discrete gradient's moment
/// A_yy = 0.998 and the fit. DFSPH's slope is read as the mean of two consecutive steps: its pressure
/// alternated between them with the bare stop test (slope −7.0% and +7.5%, floor pressure 0.92 and 1.08 of
/// the weight per area, mean +0.3%); with the density count's ratchet both steps read +1.67% of ρ̄ g and
/// 1.007 of the weight per area. Within a layer, δ-SPH's pressure is hydrostatic to
/// 0.33% of the floor pressure about the fit (3.21% without subtracting it, of which 2.9% is the hydrostatic
/// pressure across a layer one spacing thick).
#[test]
fn settled_start_settles_the_resting_tank() {
    let settle = |d: &mut SceneDesc| d.world.settle = Some(SettleDesc { duration: 3.0 });
    let delta = resting_tank(2.0, |d| {
        settle(d);
        d.world.solver.pressure = PressureSolver::Wcsph;
        d.world.solver.density_diffusion = DENSITY_DIFFUSION;
    });
    let (dfsph, dfsph_next) = resting_tank_two_steps(2.0, |d| {
        settle(d);
        d.world.solver.pressure = PressureSolver::Dfsph;
        d.world.solver.density_diffusion = 0.0;
    });
    let rho_g = 1000.0 * 9.81;
    for (name, r) in [("delta-SPH", &delta), ("DFSPH", &dfsph), ("DFSPH one step later", &dfsph_next)] {
        println!(
            "{name} resting tank 2 s after a settled start: rms speed {:.2} mm/s, layer scatter {:.2}% ({:.2}% less the hydrostatic fit), slope {:+.2}% of ρ0 g, {:+.2}% of ρ̄ g (ρ̄/ρ0 = {:.4}, P̄/B = {:.4}), A_yy {:.4}, floor pressure {:.4} of the weight per area, max density error {:.3}%",
            r.rms_speed * 1e3,
            r.layer_scatter * 100.0,
            r.detrended_scatter * 100.0,
            (r.slope / rho_g - 1.0) * 100.0,
            (r.slope / (rho_g * r.mean_density) - 1.0) * 100.0,
            r.mean_density,
            r.eos_compression,
            r.a_yy,
            r.bottom_vs_weight,
            r.max_compression * 100.0
        );
    }
    for (name, r) in [("delta-SPH", &delta), ("DFSPH", &dfsph)] {
        assert!(r.rms_speed < 0.005, "{name}: not settled after a settled start: rms speed {:.2} mm/s", r.rms_speed * 1e3);
    }
    let delta_slope = delta.slope / (rho_g * delta.mean_density) - 1.0;
    assert!(delta_slope.abs() < 0.02, "delta-SPH: slope {:+.2}% of ρ̄ g", delta_slope * 100.0);
    assert!(delta.detrended_scatter < 0.01, "delta-SPH: pressure within a layer scatters by {:.2}% about the hydrostatic fit", delta.detrended_scatter * 100.0);
    let dfsph_slope = 0.5 * (dfsph.slope / dfsph.mean_density + dfsph_next.slope / dfsph_next.mean_density) / rho_g - 1.0;
    assert!(dfsph_slope.abs() < 0.02, "DFSPH: slope (two steps' mean) {:+.2}% of ρ̄ g", dfsph_slope * 100.0);
}

/// A settled start holds the solids where the scene puts them and restarts the clock: a rigid box half
/// in the water and a deformable block on the floor are, after 0.3 s of settling, exactly as built
/// without it (pose, momentum, particles), while the fluid's particles have moved and carry the fluid's
/// described velocity again (here 0.1 m/s along x); the step count, time and DFSPH's solve totals are 0.
#[test]
fn settling_holds_the_solids_and_restarts_the_clock() {
    let s = 0.02;
    let mut water = body("water", MatterState::Fluid, cuboid(Vec3::new(0.2, 0.1, 0.2)), Vec3::new(0.0, 0.05, 0.0));
    water.velocity = Vec3::new(0.1, 0.0, 0.0);
    let mut boat = body("boat", MatterState::Rigid, cuboid(Vec3::new(0.06, 0.06, 0.06)), Vec3::new(0.0, 0.12, 0.0));
    boat.material.density = 500.0;
    let mut jelly = body("jelly", MatterState::Deformable, cuboid(Vec3::new(0.04, 0.04, 0.04)), Vec3::new(0.14, 0.02, 0.0));
    jelly.material.young_modulus = 2.0e4;
    let mut w = world(s);
    w.solver.speed_of_sound = Some(8.0);
    w.solver.pressure = PressureSolver::Dfsph;
    w.solver.density_diffusion = 0.0;
    let desc = SceneDesc { world: w, bodies: vec![water, boat, jelly, tank(s, Vec3::new(0.32, 0.3, 0.24), 2)] };
    let (model, lattice) = build(&desc).unwrap();
    let mut settled_desc = desc.clone();
    settled_desc.world.settle = Some(SettleDesc { duration: 0.3 });
    let (_, settled) = build(&settled_desc).unwrap();
    assert_eq!((settled.time, settled.step), (0.0, 0));
    let (r0, r1) = (&lattice.rigids[0], &settled.rigids[0]);
    assert_eq!((r0.position, r0.orientation, r0.linear_momentum, r0.angular_momentum), (r1.position, r1.orientation, r1.linear_momentum, r1.angular_momentum));
    for b in [1, 2] {
        for i in model.bodies()[b].particles.clone() {
            assert_eq!((lattice.position[i], lattice.velocity[i]), (settled.position[i], settled.velocity[i]), "body {b} particle {i}");
        }
    }
    let fluid = model.bodies()[0].particles.clone();
    let moved = fluid.clone().map(|i| (settled.position[i] - lattice.position[i]).length()).fold(0.0f32, f32::max);
    assert!(moved > 0.1 * s, "the fluid did not settle: it moved at most {moved} m");
    assert!(fluid.clone().all(|i| settled.velocity[i] == Vec3::new(0.1, 0.0, 0.0)), "the fluid's described velocity");
    assert_eq!(settled.dfsph.report.solves, 0, "the settling's solver totals are not the run's");
}

/// `world.settle` is checked when the world is built: a duration that is not a positive time, a scene
/// without a fluid, and a settling that takes the run past the step bound are refused, naming the field.
#[test]
fn settling_refuses_bad_values_and_counts_in_the_step_bound() {
    let s = 0.02;
    let water = body("water", MatterState::Fluid, cuboid(Vec3::new(0.1, 0.06, 0.1)), Vec3::new(0.0, 0.03, 0.0));
    let mut w = world(s);
    w.solver.speed_of_sound = Some(8.0);
    w.dt = Some(1e-3);
    w.duration = 0.5;
    let scene = |settle: f32, bodies: Vec<BodyDesc>| SceneDesc { world: WorldDesc { settle: Some(SettleDesc { duration: settle }), ..w.clone() }, bodies };
    let with_water = || vec![water.clone(), tank(s, Vec3::new(0.12, 0.1, 0.12), 2)];
    for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        let e = build(&scene(bad, with_water())).map(|_| ()).unwrap_err();
        assert_eq!(e.field, "world.settle.duration", "{bad}: {e}");
    }
    let e = build(&scene(1.0, vec![tank(s, Vec3::new(0.12, 0.1, 0.12), 2)])).map(|_| ()).unwrap_err();
    assert_eq!(e.field, "world.settle", "{e}");
    assert!(e.message.contains("no fluid body"), "{e}");
    // 0.5 s of run and 1 s of settling at 1 ms: 1,500 steps.
    let bound = |max_steps| build_with(&scene(1.0, with_water()), &Limits { max_steps, ..Limits::default() }).map(|_| ());
    let e = bound(1000).unwrap_err();
    assert!(e.message.contains("of world.settle") && e.message.contains("world.settle.duration"), "{e}");
    assert!(bound(1500).is_ok());
}

/// Issue 11, quiet pressure: in a settled resting tank DFSPH's mean fluid pressure must not change much
/// from one step to the next (a probe would feel the change at 1/(2 dt), about 124 Hz here). With the bare
/// stop test it alternated 1065.3 / 894.7 Pa (17% of the mean) in an exact 2-cycle, the density solve
/// stopping after 16 and 10 iterations alternately; the density solve's count is now a ratchet (`solver/
/// dfsph.rs`, "a ratchet"; docs/physics.md, "DFSPH"), so over 32 steps it does not change and the mean
/// pressure changes by less than 1% of itself from step to step (measured 0.002%, at 14 iterations; with the
/// Chebyshev acceleration 0.005%, at 8).
#[test]
fn dfsph_pressure_does_not_alternate_between_steps() {
    let (model, mut state) = tank_world(|d| {
        d.world.settle = Some(SettleDesc { duration: 3.0 });
        d.world.solver.pressure = PressureSolver::Dfsph;
        d.world.solver.density_diffusion = 0.0;
    });
    run(&model, &mut state, 0.5);
    let fluid = model.bodies()[0].particles.clone();
    let (mut means, mut counts) = (Vec::new(), Vec::new());
    for _ in 0..32 {
        step(&model, &mut state, &Inputs::default()).unwrap();
        means.push(fluid.clone().map(|i| state.pressure[i] as f64).sum::<f64>() / fluid.len() as f64);
        counts.push(state.dfsph.report.density_iterations);
    }
    let mean = means.iter().sum::<f64>() / means.len() as f64;
    let change = means.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max);
    println!(
        "DFSPH mean fluid pressure on 32 consecutive steps: {:.1?} ... Pa; largest change {:.3}% of the mean; density iterations {counts:?}",
        &means[..4],
        change / mean * 100.0
    );
    assert!(counts.iter().all(|&c| c == counts[0]), "the density solve's count changes between steps: {counts:?}");
    assert!(change < 0.01 * mean, "mean pressure changes by {:.2}% of its mean {mean:.1} Pa between steps", change / mean * 100.0);
}
