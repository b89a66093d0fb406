//! DFSPH on the GPU (`world.solver.pressure = "dfsph"`, src/dfsph.rs) against the CPU's solver: in a
//! sloshing tank every GPU step's density error is within its bound (no solve stopped at the cap), the
//! iteration counts are the CPU's to within a few, and the particles stay where the CPU puts them; in an
//! isolated collision of fluid, jelly and a rigid ball the total momentum is conserved as on the CPU.

mod common;
use common::*;
use glam::Vec3;
use tactus_core::*;
use tactus_gpu::GpuBackend;

fn no_stages(_: Stage) {}

/// Water thrown sideways at 0.5 m/s in an open tank (about 1600 particles), 24 steps on both backends.
#[test]
fn dfsph_sloshing_tank_keeps_its_bound_and_agrees_with_the_cpu() {
    if !has_adapter() {
        return;
    }
    let s = 0.02;
    let mut water = BodyDesc::new(
        "water",
        MatterState::Fluid,
        cuboid(Vec3::new(0.12, 0.1, 0.12)),
        Vec3::new(-0.04, 0.05, 0.0),
        MaterialDesc { viscosity: 0.1, ..MaterialDesc::default() },
    );
    water.velocity = Vec3::new(0.5, 0.0, 0.0);
    let tank = BodyDesc::open_tank(s, Vec3::new(0.2, 0.16, 0.12), 2);
    let mut w = world(s);
    w.solver.pressure = PressureSolver::Dfsph;
    let bound = w.solver.max_density_error as f64;
    let (model, state) = build(&SceneDesc { world: w, bodies: vec![water, tank] }).unwrap();
    let fluid = model.bodies()[0].particles.clone();
    let mut cpu = CpuBackend::new(model.clone(), state.clone());
    let mut gpu = backend(model.clone(), state.clone());
    let inputs = Inputs::default();
    let steps = 24;
    let (mut worst, mut it_diff, mut floor) = (0.0f64, 0i64, 0u32);
    for k in 0..steps {
        cpu.step(&inputs, &mut no_stages).unwrap_or_else(|e| panic!("cpu step {k}: {e}"));
        gpu.step(&inputs, &mut no_stages).unwrap_or_else(|e| panic!("gpu step {k}: {e}"));
        let (rc, rg) = (cpu.state().dfsph.report, gpu.state().dfsph.report);
        assert_eq!(rg.solves, rc.solves, "step {k}: solves");
        assert!(rg.density_error <= bound, "step {k}: GPU density error {} above {bound}", rg.density_error);
        assert_eq!(rg.capped_solves, 0, "step {k}: a GPU solve stopped at the cap");
        assert!(rg.density_iterations >= 2 && rg.divergence_iterations >= 2, "step {k}: {rg:?}");
        // The density count is a ratchet on the device too: at least the floor the last step left, which
        // only rises.
        assert!(rg.density_iterations >= floor && rg.density_floor >= floor, "step {k}: floor {floor} before, {rg:?}");
        floor = rg.density_floor;
        worst = worst.max(rg.density_error);
        it_diff = it_diff.max((rg.density_iterations as i64 - rc.density_iterations as i64).abs());
        it_diff = it_diff.max((rg.divergence_iterations as i64 - rc.divergence_iterations as i64).abs());
    }
    gpu.sync();
    let (c, g) = (cpu.state(), gpu.state());
    let (rc, rg) = (c.dfsph.report, g.dfsph.report);
    let per = |t: u64, r: &DfsphReport| t as f64 / r.solves as f64;
    println!("cpu {rc}\ngpu {rg}");
    println!("density floor: cpu {}, gpu {}", rc.density_floor, rg.density_floor);
    assert!(rc.density_floor > 2, "the sloshing raised the CPU's floor: {rc:?}");
    assert!((rg.density_floor as i64 - rc.density_floor as i64).abs() <= it_diff, "floors: cpu {} gpu {}", rc.density_floor, rg.density_floor);
    println!(
        "iterations per step: divergence cpu {:.2} gpu {:.2}, density cpu {:.2} gpu {:.2}; largest difference in one step {it_diff}; worst GPU density error {:.4}%",
        per(rc.total_divergence_iterations, &rc),
        per(rg.total_divergence_iterations, &rg),
        per(rc.total_density_iterations, &rc),
        per(rg.total_density_iterations, &rg),
        worst * 100.0
    );
    // Both run the same solve: the iterations per step agree within 20% over the run.
    let close = |a: f64, b: f64| (a - b).abs() <= 0.2 * a.max(b);
    assert!(close(per(rc.total_density_iterations, &rc), per(rg.total_density_iterations, &rg)));
    assert!(close(per(rc.total_divergence_iterations, &rc), per(rg.total_divergence_iterations, &rg)));
    // Positions, particle by particle (the CPU re-sorts fluid particles: matched by `particle_id`): the
    // GPU's sums run in another order (f32 round-off), so compare against how far the water moved.
    let mut at = vec![0usize; model.particle_count()];
    for (i, &id) in c.particle_id.iter().enumerate() {
        at[id as usize] = i;
    }
    let cpu_of = |gi: usize| at[g.particle_id[gi] as usize];
    let moved = fluid.clone().map(|i| (g.position[i] - state.position[g.particle_id[i] as usize]).length()).fold(0.0f32, f32::max);
    let apart = fluid.clone().map(|i| (c.position[cpu_of(i)] - g.position[i]).length()).fold(0.0f32, f32::max);
    let mean = fluid.clone().map(|i| (c.position[cpu_of(i)] - g.position[i]).length() as f64).sum::<f64>() / fluid.len() as f64;
    println!("water moved up to {moved:.4} m; GPU from CPU: largest {apart:.2e} m, mean {mean:.2e} m");
    assert!(moved > 0.02, "the water hardly moved ({moved} m)");
    // With the same count in every solve: measured 1.7e-6 m against 0.088 m (lavapipe; 6.5e-7 m before
    // the Chebyshev acceleration). The round-off of the GPU's sums (another order) grows over the steps,
    // and a solve whose error lands next to its bound may stop one iteration apart: with the acceleration
    // tried from the second update (ρ 0.8), step 19's divergence solve stopped after 3 iterations on
    // lavapipe (0.098%, within 0.1%) and 4 on the CPU, and the positions then differed by 3.5e-4 m against
    // 0.090 m. So 1e-3 of the motion with equal counts, 1e-2 otherwise.
    let tolerance = if it_diff == 0 { 1e-3 } else { 1e-2 };
    assert!(apart <= tolerance * moved, "GPU positions {apart} m from the CPU's (moved {moved} m; counts up to {it_diff} apart)");
    // The warm-start pressures came back with the state and are the CPU's.
    let (pc, pg) = (&c.dfsph.density_pressure, &g.dfsph.density_pressure);
    let scale = fluid.clone().map(|i| pc[i]).fold(0.0f32, f32::max);
    let mean_p = fluid.clone().map(|i| (pc[cpu_of(i)] - pg[i]).abs() as f64).sum::<f64>() / fluid.len() as f64;
    println!("density-solve pressures: largest cpu {scale:.1} Pa, mean difference {mean_p:.2} Pa");
    assert!(scale > 100.0 && mean_p <= 0.05 * scale as f64);
}

/// Fluid blob, jelly and a rigid ball colliding with no gravity and no static body, with DFSPH
/// (tactus-core tests/dfsph.rs `dfsph_keeps_newtons_third_law`): the pressure forces are antisymmetric
/// pair by pair on the device too, so the total momentum keeps its start value to round-off. The GPU
/// runs the pipelined path: submissions of `MAX_STEPS_PER_SUBMISSION` steps (the rigid body integrated
/// on the device within one, the solves' stopping rule and report on the device, no read-back between).
#[test]
fn dfsph_on_the_gpu_conserves_momentum_with_a_rigid_body() {
    if !has_adapter() {
        return;
    }
    let s = 0.02;
    let mut w = world(s);
    w.gravity = Vec3::ZERO;
    w.solver.speed_of_sound = Some(20.0);
    w.solver.pressure = PressureSolver::Dfsph;
    let mut blob = BodyDesc::new("blob", MatterState::Fluid, cuboid(Vec3::splat(0.12)), Vec3::new(-0.1, 0.0, 0.0), MaterialDesc { viscosity: 0.5, ..MaterialDesc::default() });
    blob.velocity = Vec3::new(1.0, 0.0, 0.0);
    let mut jelly = BodyDesc::new(
        "jelly",
        MatterState::Deformable,
        cuboid(Vec3::splat(0.1)),
        Vec3::new(0.1, 0.02, 0.0),
        MaterialDesc { young_modulus: 3.0e4, viscosity: 1.0, ..MaterialDesc::default() },
    );
    jelly.velocity = Vec3::new(-0.5, 0.1, 0.0);
    let mut ball = BodyDesc::new("ball", MatterState::Rigid, Shape::Sphere { radius: 0.05 }, Vec3::new(0.0, 0.14, 0.02), MaterialDesc { density: 700.0, ..MaterialDesc::default() });
    ball.velocity = Vec3::new(0.0, -1.0, 0.0);
    ball.angular_velocity = Vec3::new(0.0, 0.0, 4.0);
    let (model, state) = build(&SceneDesc { world: w, bodies: vec![blob, jelly, ball] }).unwrap();
    let p0 = momentum(&model, &state);
    let scale: f64 = (0..model.particle_count()).map(|i| (state.velocity[i].length() * model.particles().mass[i]) as f64).sum();
    let mut cpu = CpuBackend::new(model.clone(), state.clone());
    let mut gpu = backend(model.clone(), state.clone());
    let inputs = Inputs::default();
    let per = tactus_gpu::MAX_STEPS_PER_SUBMISSION as usize;
    let steps = (0.05 / model.solver().dt as f64) as usize / per * per;
    let mut peak = 0.0f64;
    for k in 0..steps / per {
        for _ in 0..per {
            cpu.step(&inputs, &mut no_stages).unwrap_or_else(|e| panic!("cpu step {k}: {e}"));
        }
        gpu.submit(&inputs, per as u32).unwrap_or_else(|e| panic!("gpu submission {k}: {e}"));
        gpu.settle().unwrap_or_else(|e| panic!("gpu submission {k}: {e}"));
        assert_eq!(gpu.state().step, cpu.state().step);
        peak = gpu.state().body_force.iter().map(|f| f.length()).fold(peak, f64::max);
    }
    gpu.sync();
    let (pc, pg) = (momentum(&model, cpu.state()), momentum(&model, gpu.state()));
    println!(
        "{steps} steps: momentum {p0:.5?} -> cpu {pc:.5?} gpu {pg:.5?} (scale {scale:.3} kg m/s); change cpu {:.2e} gpu {:.2e} of the scale; peak body force {peak:.1} N; {}",
        (pc - p0).length() / scale,
        (pg - p0).length() / scale,
        gpu.state().dfsph.report
    );
    let (rc, rg) = (cpu.state().dfsph.report, gpu.state().dfsph.report);
    assert_eq!(rg.solves as usize, steps + 1);
    assert_eq!(rg.capped_solves, 0);
    // The iterations of all solves, counted on the device, are the CPU's to within 10%.
    assert!(rg.total_density_iterations.abs_diff(rc.total_density_iterations) as f64 <= 0.1 * rc.total_density_iterations as f64);
    assert!(peak > 10.0, "the bodies never really collided (peak force {peak} N)");
    // f32 sums on both (the rigid body in f64 on the CPU, f32 on the device within a submission): the
    // CPU's bound of tactus-core tests/dfsph.rs, 1e-5 of the scale. Measured: cpu 1.3e-9, gpu 4.1e-9.
    assert!((pg - p0).length() < 1e-5 * scale, "GPU momentum {p0} -> {pg} (scale {scale})");
}

/// The rounds each solve encodes follow the recent iterations (src/dfsph.rs, "Rounds"), and a
/// submission whose solve outran its rounds is done again from its start with all rounds: the results
/// are those of encoding all rounds always, bit for bit. Water sloshing in a tank towards a small rigid
/// box with a small jelly on it, stepped synchronously, then hit by a sudden downward push (its
/// velocities edited on both backends: the solves need far more iterations than just before, so they
/// outrun their rounds) and stepped on the pipelined path, 4 steps per submission (a repetition of
/// several steps, the rigid box integrated on the device within them).
#[test]
fn adaptive_rounds_give_the_results_of_all_rounds_bit_for_bit() {
    if !has_adapter() {
        return;
    }
    let s = 0.02;
    let mut water = BodyDesc::new("water", MatterState::Fluid, cuboid(Vec3::new(0.1, 0.08, 0.08)), Vec3::new(-0.02, 0.04, 0.0), MaterialDesc::default());
    water.velocity = Vec3::new(0.4, 0.0, 0.0);
    let tank = BodyDesc::open_tank(s, Vec3::new(0.16, 0.12, 0.08), 2);
    let small = cuboid(Vec3::splat(0.04));
    let cube = BodyDesc::new("cube", MatterState::Rigid, small.clone(), Vec3::new(0.055, 0.03, 0.0), MaterialDesc { density: 600.0, ..MaterialDesc::default() });
    let jelly = MaterialDesc { young_modulus: 2.0e4, viscosity: 0.5, ..MaterialDesc::default() };
    let jelly = BodyDesc::new("jelly", MatterState::Deformable, small, Vec3::new(0.055, 0.08, 0.0), jelly);
    let mut w = world(s);
    w.solver.pressure = PressureSolver::Dfsph;
    let (model, state) = build(&SceneDesc { world: w, bodies: vec![water, tank, cube, jelly] }).unwrap();
    let fluid = model.bodies()[0].particles.clone();
    let all = tactus_gpu::GpuOptions { dfsph_all_rounds: true, ..Default::default() };
    let mut full = backend_with(model.clone(), state.clone(), &all);
    let mut adaptive = backend(model.clone(), state);
    let inputs = Inputs::default();
    let same = |a: &mut GpuBackend, b: &mut GpuBackend, what: &str| {
        a.sync();
        b.sync();
        let (x, y) = (a.state(), b.state());
        assert_eq!((x.step, x.time), (y.step, y.time), "{what}: clock");
        assert_eq!(x.position, y.position, "{what}: positions");
        assert_eq!(x.velocity, y.velocity, "{what}: velocities");
        assert_eq!(x.pressure, y.pressure, "{what}: pressures");
        assert_eq!(x.dfsph.report, y.dfsph.report, "{what}: DFSPH report");
        assert_eq!((&x.dfsph.divergence_pressure, &x.dfsph.density_pressure), (&y.dfsph.divergence_pressure, &y.dfsph.density_pressure), "{what}: warm start");
        assert_eq!(x.body_force, y.body_force, "{what}: body forces");
        assert_eq!(x.rotation, y.rotation, "{what}: corotations");
        let r = |b: &State| (b.rigids[0].position, b.rigids[0].orientation, b.rigids[0].linear_momentum, b.rigids[0].angular_momentum);
        assert_eq!(r(x), r(y), "{what}: the rigid box");
    };
    for _ in 0..4 {
        full.step(&inputs, &mut no_stages).unwrap();
        adaptive.step(&inputs, &mut no_stages).unwrap();
    }
    same(&mut full, &mut adaptive, "4 steps");
    let calm = adaptive.dfsph_rounds().unwrap();
    assert_eq!(full.dfsph_rounds().unwrap().next, [101, 101]);
    assert!(calm.next.iter().all(|&r| r < 30), "the rounds follow the iterations: {calm:?}");
    let before = adaptive.state().dfsph.report;
    // The water thrown onto the floor at 7 m/s: since the Chebyshev acceleration the solves need fewer
    // iterations, and a push of 2.5 m/s (3 divergence iterations) or 5 m/s (8) stays within the 8
    // iterations encoded; 6-8 m/s outrun them.
    for b in [&mut full, &mut adaptive] {
        let st = b.state_mut();
        for i in fluid.clone() {
            st.velocity[i] += Vec3::new(0.0, -7.0, 0.0);
        }
    }
    for _ in 0..2 {
        full.submit(&inputs, 4).unwrap();
        adaptive.submit(&inputs, 4).unwrap();
    }
    full.settle().unwrap();
    adaptive.settle().unwrap();
    same(&mut full, &mut adaptive, "after the push, 4 steps per submission");
    let pushed = adaptive.dfsph_rounds().unwrap();
    let after = adaptive.state().dfsph.report;
    println!(
        "rounds before the push {:?} ({before}), after {:?} ({after}); repeated {} of {} submissions",
        calm.next,
        pushed.next,
        pushed.repeated,
        pushed.repeated + pushed.completed
    );
    assert!(pushed.repeated > calm.repeated, "the push made a solve outrun its rounds: {calm:?} {pushed:?}");
    assert_eq!(after.capped_solves, 0);
}
