//! Benchmark entry points (for `tools/gpu-bench.sh` and `examples/gpu_bench.rs`; never timed tests): a
//! fluid block (with the weakly compressible solver or DFSPH), a deformable block and the haptic mixed
//! case of about `n` moving particles, stepped on
//! the GPU (and, for comparison, on the CPU), with steps/s, million particle-steps per second and the
//! GPU milliseconds of each pass where the adapter has timestamp queries.

use std::time::Instant;

use glam::{DVec3, Vec3};
use tactus_core::*;

use crate::{GpuBackend, GpuOptions};

/// Particle spacing of the benchmark scenes, m.
pub const SPACING: f32 = 0.02;

/// What one benchmark measured.
#[derive(Clone, Debug)]
pub struct BenchReport {
    pub scene: String,
    /// `cpu`, or the adapter.
    pub backend: String,
    pub particles: usize,
    /// Fluid, deformable and rigid particles.
    pub moving: usize,
    pub steps: usize,
    pub dt: f32,
    pub steps_per_s: f64,
    /// Moving particles × steps per second / 10⁶.
    pub mpps: f64,
    /// Simulated seconds per wall-clock second (≥ 1: real time).
    pub real_time_factor: f64,
    /// GPU ms per pass and step (mean over the steps), empty without timestamp queries.
    pub stage_ms: Vec<(String, f64)>,
    /// The pipelined path ([`run_gpu_pipelined`]): steps per submission, and the age of the host state
    /// after each submission (steps in flight: what a haptic loop would be given), mean and largest,
    /// and the read-back latency (submission to result on the host), mean and largest ms.
    pub pipelined: Option<Pipelined>,
    /// With DFSPH: the pressure solves' mean density and divergence iterations per solve and the solves
    /// capped above their bound, over the run (the work a step did: compare backends at equal counts).
    pub dfsph: Option<DfsphIterations>,
}

/// What a DFSPH run adds to a [`BenchReport`] (from the state's `dfsph.report`).
#[derive(Clone, Copy, Debug)]
pub struct DfsphIterations {
    pub mean_density: f64,
    pub mean_divergence: f64,
    pub capped_solves: u64,
}

/// What [`run_gpu_pipelined`] adds to a [`BenchReport`].
#[derive(Clone, Copy, Debug)]
pub struct Pipelined {
    pub steps_per_submission: u32,
    pub age_steps_mean: f64,
    pub age_steps_max: u64,
    pub latency_ms_mean: f64,
    pub latency_ms_max: f64,
}

impl BenchReport {
    /// One JSON object.
    pub fn to_json(&self) -> String {
        let stages: Vec<String> = self.stage_ms.iter().map(|(k, v)| format!("\"{k}\": {v:.4}")).collect();
        let pipelined = match &self.pipelined {
            Some(p) => format!(
                ", \"steps_per_submission\": {}, \"age_steps_mean\": {:.3}, \"age_steps_max\": {}, \"readback_latency_ms_mean\": {:.3}, \"readback_latency_ms_max\": {:.3}",
                p.steps_per_submission, p.age_steps_mean, p.age_steps_max, p.latency_ms_mean, p.latency_ms_max
            ),
            None => String::new(),
        };
        let dfsph = match &self.dfsph {
            Some(d) => format!(
                ", \"dfsph_mean_density_iterations\": {:.3}, \"dfsph_mean_divergence_iterations\": {:.3}, \"dfsph_capped_solves\": {}",
                d.mean_density, d.mean_divergence, d.capped_solves
            ),
            None => String::new(),
        };
        format!(
            "{{\"scene\": \"{}\", \"backend\": \"{}\", \"particles\": {}, \"moving\": {}, \"steps\": {}, \"dt\": {:e}, \
             \"steps_per_s\": {:.2}, \"mpps\": {:.3}, \"real_time_factor\": {:.3}, \"stage_ms\": {{{}}}{}{}}}",
            self.scene,
            self.backend.replace('"', "'"),
            self.particles,
            self.moving,
            self.steps,
            self.dt,
            self.steps_per_s,
            self.mpps,
            self.real_time_factor,
            stages.join(", "),
            pipelined,
            dfsph
        )
    }
}

fn cube(side: f32) -> Shape {
    Shape::Box { half_extents: Vec3::splat(0.5 * side) }
}

/// Particles per side of a cube of about `n` particles.
fn side_count(n: usize) -> f32 {
    (n as f32).cbrt().round().max(2.0)
}

fn bench_world(extent: f32) -> WorldDesc {
    let mut w = WorldDesc {
        spacing: SPACING,
        domain_min: Vec3::splat(-extent),
        domain_max: Vec3::splat(extent),
        ..Default::default()
    };
    // dt = 1 ms (the haptic rate) is stable at c ≤ cfl · s / dt = 8 m/s.
    w.solver.speed_of_sound = Some(8.0);
    w.dt = Some(1e-3);
    w
}

/// A cube of about `n` fluid particles falling 2 spacings into an open tank twice as wide.
pub fn fluid_block(n: usize) -> SceneDesc {
    let side = side_count(n) * SPACING;
    let mut water = BodyDesc::new("water", MatterState::Fluid, cube(side), Vec3::new(0.0, 0.5 * side + 2.0 * SPACING, 0.0), MaterialDesc {
        viscosity: 0.1,
        ..MaterialDesc::default()
    });
    water.position.x = -0.25 * side;
    let tank = BodyDesc::open_tank(SPACING, Vec3::new(2.0 * side, 1.5 * side, side + 2.0 * SPACING), 2);
    SceneDesc { world: bench_world(4.0 * side + 1.0), bodies: vec![tank, water] }
}

/// A jelly cube of about `n` particles dropped onto the ground.
pub fn deformable_block(n: usize) -> SceneDesc {
    let side = side_count(n) * SPACING;
    let jelly = BodyDesc::new("jelly", MatterState::Deformable, cube(side), Vec3::new(0.0, 0.5 * side + 2.0 * SPACING, 0.0), MaterialDesc {
        density: 1000.0,
        young_modulus: 2.0e4,
        poisson_ratio: 0.3,
        viscosity: 0.5,
        ..MaterialDesc::default()
    });
    let ground = BodyDesc::ground(SPACING, 2.0 * side, 2);
    SceneDesc { world: bench_world(4.0 * side + 1.0), bodies: vec![ground, jelly] }
}

/// The haptic mixed case: about `n` moving particles, 80% water in a tank and 20% a jelly in it, and a
/// rigid tool (a sphere) pressed into the water by a device wrench each step.
pub fn haptic_mixed(n: usize) -> SceneDesc {
    let mut desc = fluid_block((0.8 * n as f64) as usize);
    let side = side_count((0.8 * n as f64) as usize) * SPACING;
    let jside = side_count((0.2 * n as f64) as usize) * SPACING;
    // A wider tank: the water from −0.75 to 0.25 side, the jelly beside it.
    desc.bodies[0] = BodyDesc::open_tank(SPACING, Vec3::new(2.5 * side, 1.5 * side, side + 2.0 * SPACING), 2);
    let jelly = BodyDesc::new("jelly", MatterState::Deformable, cube(jside), Vec3::new(0.25 * side + 0.5 * jside + 2.0 * SPACING, 0.5 * jside + SPACING, 0.0), MaterialDesc {
        density: 1100.0,
        young_modulus: 2.0e4,
        poisson_ratio: 0.3,
        viscosity: 0.5,
        ..MaterialDesc::default()
    });
    let tool = BodyDesc::new("tool", MatterState::Rigid, Shape::Sphere { radius: 3.0 * SPACING }, Vec3::new(-0.25 * side, side + 6.0 * SPACING, 0.0), MaterialDesc {
        density: 2000.0,
        ..MaterialDesc::default()
    });
    desc.bodies.push(jelly);
    desc.bodies.push(tool);
    desc
}

/// [`fluid_block`] with DFSPH (`world.solver.pressure = "dfsph"`, the default bounds of 0.1%) instead of
/// the weakly compressible solver, at the same dt of 1 ms.
pub fn fluid_block_dfsph(n: usize) -> SceneDesc {
    let mut desc = fluid_block(n);
    desc.world.solver.pressure = PressureSolver::Dfsph;
    desc
}

/// A scene by name: `fluid`, `fluid-dfsph`, `deformable` or `haptic`.
pub fn scene(name: &str, n: usize) -> Option<SceneDesc> {
    match name {
        "fluid" => Some(fluid_block(n)),
        "fluid-dfsph" => Some(fluid_block_dfsph(n)),
        "deformable" => Some(deformable_block(n)),
        "haptic" => Some(haptic_mixed(n)),
        _ => None,
    }
}

/// The device wrench of the haptic case: 1 N down on the last body when it is rigid.
fn inputs(model: &Model) -> Inputs {
    let last = model.bodies().len() - 1;
    if model.bodies()[last].state == MatterState::Rigid {
        Inputs { wrenches: vec![ExternalWrench { body: last, force: DVec3::new(0.0, -1.0, 0.0), torque: DVec3::ZERO }] }
    } else {
        Inputs::default()
    }
}

fn report(name: &str, backend: String, model: &Model, state: &State, steps: usize, seconds: f64, stage_ms: Vec<(String, f64)>) -> BenchReport {
    let [f, d, r, _] = model.particles_per_state();
    let moving = f + d + r;
    let steps_per_s = steps as f64 / seconds;
    BenchReport {
        scene: name.to_string(),
        backend,
        particles: model.particle_count(),
        moving,
        steps,
        dt: model.solver().dt,
        steps_per_s,
        mpps: moving as f64 * steps_per_s / 1e6,
        real_time_factor: steps_per_s * model.solver().dt as f64,
        stage_ms,
        pipelined: None,
        dfsph: model.solver().dfsph.as_ref().map(|_| {
            let r = &state.dfsph.report;
            let mean = |total: u64| total as f64 / r.solves.max(1) as f64;
            DfsphIterations { mean_density: mean(r.total_density_iterations), mean_divergence: mean(r.total_divergence_iterations), capped_solves: r.capped_solves }
        }),
    }
}

/// Run `steps` steps of scene `name` with about `n` moving particles on the GPU (after 3 warm-up
/// steps). Errors: an unknown scene, the GPU's refusal, a divergence.
pub fn run_gpu(name: &str, n: usize, steps: usize) -> Result<BenchReport, String> {
    run_gpu_with(name, n, steps, &GpuOptions { timestamps: true, ..Default::default() })
}

/// [`run_gpu`] with the device options (e.g. `hashed_grid`, to compare the two grids).
pub fn run_gpu_with(name: &str, n: usize, steps: usize, options: &GpuOptions) -> Result<BenchReport, String> {
    let desc = scene(name, n).ok_or_else(|| format!("unknown scene {name} (fluid, fluid-dfsph, deformable, haptic)"))?;
    let (model, state) = build(&desc).map_err(|e| e.to_string())?;
    let inputs = inputs(&model);
    let mut gpu = GpuBackend::with_options(model.clone(), state, options).map_err(|e| e.to_string())?;
    for _ in 0..3 {
        gpu.step(&inputs, &mut |_| {}).map_err(|e| e.to_string())?;
    }
    let mut sums = vec![0.0f64; crate::backend::PASSES.len()];
    let t0 = Instant::now();
    for _ in 0..steps {
        gpu.step(&inputs, &mut |_| {}).map_err(|e| e.to_string())?;
        if let Some(ms) = gpu.stage_ms() {
            for (s, (_, v)) in sums.iter_mut().zip(ms) {
                *s += v;
            }
        }
    }
    let seconds = t0.elapsed().as_secs_f64();
    let stage_ms = if gpu.stage_ms().is_some() {
        crate::backend::PASSES.iter().zip(sums).map(|(k, s)| (k.to_string(), s / steps.max(1) as f64)).collect()
    } else {
        Vec::new()
    };
    let grid = match (options.hashed_grid, options.neighbor_lists) {
        (true, true) => " (hashed grid, neighbour lists)",
        (true, false) => " (hashed grid)",
        (false, true) => " (neighbour lists)",
        _ => "",
    };
    Ok(report(name, format!("{}{grid}", gpu.name()), &model, gpu.state(), steps, seconds, stage_ms))
}

/// Scene `name` through the pipelined path (`Backend::submit`), `k` steps per submission, as a real-time
/// haptic loop drives it but without pacing (as fast as it goes): after each submission the age of the
/// host state (steps in flight) is recorded. No timestamps (they would keep one submission in flight).
pub fn run_gpu_pipelined(name: &str, n: usize, steps: usize, k: u32) -> Result<BenchReport, String> {
    let desc = scene(name, n).ok_or_else(|| format!("unknown scene {name} (fluid, fluid-dfsph, deformable, haptic)"))?;
    let (model, state) = build(&desc).map_err(|e| e.to_string())?;
    let inputs = inputs(&model);
    let mut gpu = GpuBackend::new(model.clone(), state).map_err(|e| e.to_string())?;
    for _ in 0..3 {
        gpu.step(&inputs, &mut |_| {}).map_err(|e| e.to_string())?;
    }
    let k = k.clamp(1, crate::MAX_STEPS_PER_SUBMISSION);
    let submissions = steps.div_ceil(k as usize).max(1);
    let before = gpu.readback_latency().unwrap_or_default();
    let (mut age_sum, mut age_max) = (0u64, 0u64);
    let t0 = Instant::now();
    for _ in 0..submissions {
        gpu.submit(&inputs, k).map_err(|e| e.to_string())?;
        age_sum += gpu.in_flight();
        age_max = age_max.max(gpu.in_flight());
    }
    gpu.settle().map_err(|e| e.to_string())?;
    let seconds = t0.elapsed().as_secs_f64();
    let l = gpu.readback_latency().unwrap_or_default();
    let taken = (l.submissions - before.submissions).max(1) as f64;
    // The mean over this run's submissions only (the warm-up ones were synchronous).
    let latency_ms_mean = (l.mean_ms * l.submissions as f64 - before.mean_ms * before.submissions as f64) / taken;
    let mut r = report(name, format!("{} (pipelined)", gpu.name()), &model, gpu.state(), submissions * k as usize, seconds, Vec::new());
    r.pipelined = Some(Pipelined {
        steps_per_submission: k,
        age_steps_mean: age_sum as f64 / submissions as f64,
        age_steps_max: age_max,
        latency_ms_mean,
        latency_ms_max: l.max_ms,
    });
    Ok(r)
}

/// The same on the CPU backend (for the ratio).
pub fn run_cpu(name: &str, n: usize, steps: usize) -> Result<BenchReport, String> {
    let desc = scene(name, n).ok_or_else(|| format!("unknown scene {name} (fluid, fluid-dfsph, deformable, haptic)"))?;
    let (model, state) = build(&desc).map_err(|e| e.to_string())?;
    let inputs = inputs(&model);
    let mut cpu = CpuBackend::new(model.clone(), state);
    for _ in 0..3 {
        cpu.step(&inputs, &mut |_| {}).map_err(|e| e.to_string())?;
    }
    let t0 = Instant::now();
    for _ in 0..steps {
        cpu.step(&inputs, &mut |_| {}).map_err(|e| e.to_string())?;
    }
    let seconds = t0.elapsed().as_secs_f64();
    Ok(report(name, "cpu".into(), &model, cpu.state(), steps, seconds, Vec::new()))
}
