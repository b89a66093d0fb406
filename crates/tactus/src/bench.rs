//! `tactus bench`: the paper's Figure 2 (section 5.1). For each medium a cuboid with a 0.50 m square base
//! at the default spacing, its height set by the particle count, resting on a static ground (the fluid in
//! a tank of the same base). Physics only: nothing but the driver's step (no observer) runs inside the
//! timed part. The mixed haptic case ([`mixed_scene`]) is a haptic session: a settled pool, a jelly and a
//! capsule probe that a lockstep simulated user (1 kHz, on simulated time) sweeps through the pool, so
//! its step includes the coupling wrench and the haptic ticks ([`mixed_haptics`]).

use std::time::Instant;

use glam::{DQuat, DVec3, Vec3};
use serde::Serialize;
use tactus_core::{build, BodyDesc, MaterialDesc, MatterState, PressureSolver, SceneDesc, SettleDesc, Shape, SolverDesc, Stage, WorldDesc};
use tactus_haptics::sim::Keyframe;
use tactus_haptics::{DeviceSpec, HapticConfig, HapticLog};

use crate::alloc;
use crate::driver::{make_backend, BackendChoice, Driver, DriverOptions, Pipeline};

pub const DEFAULT_COUNTS: [usize; 5] = [2_000, 5_000, 10_000, 20_000, 30_000];
pub const BASE: f32 = 0.5;

/// One benchmark case's results.
#[derive(Clone, Debug, Serialize)]
pub struct CaseResult {
    pub medium: String,
    /// Non-static particles (the medium itself; for the mixed case fluid + jelly + probe).
    pub particles: usize,
    /// Static particles of the ground or tank (simulated, not counted in `particles`).
    pub static_particles: usize,
    pub steps_per_second: f64,
    pub ms_per_step: f64,
    pub dt_s: f64,
    pub real_time_factor: f64,
    /// Median ms per step of each stage.
    pub ms_per_stage: std::collections::BTreeMap<String, f64>,
    pub pairs_per_step: usize,
    pub pairs_per_second: f64,
    /// Peak heap while building and stepping the case, divided by all particles.
    pub peak_bytes_per_particle: f64,
    pub threads: usize,
    pub timed_steps: u64,
    /// Neighbour list rebuilds per timed step (Verlet skin).
    pub rebuilds_per_step: f64,
    /// The mixed case with `--backend gpu`: the same steps through the driver's pipelined path, as a
    /// real-time haptic session takes them (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pipelined: Option<PipelinedResult>,
    /// The mixed case: what the probe swept through the settled pool felt, and how the pool moved.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub haptic: Option<HapticResult>,
}

/// The mixed case's haptic session over its timed steps (see [`mixed_haptics`]).
#[derive(Clone, Debug, Serialize)]
pub struct HapticResult {
    /// `pressure` of the fluid (`wcsph`, `dfsph`) and elastic sub-steps of the jelly.
    pub solver: String,
    pub elastic_substeps: u32,
    /// Haptic ticks (1 kHz) per simulation step.
    pub ticks_per_step: f64,
    /// Felt force |F| over [`FELT_WINDOW`] after the warm-up: mean, and the rms of all three components
    /// above 100 Hz (the DFT of the 1 kHz log, `tactus_haptics::report::rms_above`).
    pub felt_mean_n: f64,
    pub felt_rms_above_100hz_n: f64,
    /// Largest speed of a non-static particle and their kinetic energy, sampled at the end of the
    /// warm-up and of every timed block (the largest of the samples).
    pub max_speed_m_s: f64,
    pub kinetic_energy_j: f64,
    /// Simulated seconds of the timed steps.
    pub timed_seconds: f64,
    /// The passivity observer's lowest energy, J (≥ 0: the coupling stayed passive).
    pub passivity_energy_min_j: f64,
    /// Largest force sent to the device, N (within its limits: saturated, rate-limited).
    pub max_force_sent_n: f64,
}

/// The mixed case's solver line (`tactus bench --mixed-solver`, `--mixed-dt`): the fluid's pressure
/// solver and the step. The jelly gets `ceil(dt / 1 ms)` elastic sub-steps, so that each stays within
/// the 1 ms its material respects (its elastic limit is 1.26 ms at cfl 0.4), whatever [`Self::cfl`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MixedSolver {
    pub pressure: PressureSolver,
    pub dt: f32,
}

impl Default for MixedSolver {
    fn default() -> Self {
        Self { pressure: PressureSolver::Wcsph, dt: 1.0e-3 }
    }
}

impl MixedSolver {
    pub fn elastic_substeps(&self) -> u32 {
        ((self.dt / 1.0e-3) * (1.0 - 1e-6)).ceil().max(1.0) as u32
    }

    /// The Courant number: 0.4, or for DFSPH at a step above 1 ms 0.4 dt / 1 ms (at most 0.8). With DFSPH
    /// the speed of sound (8 m/s) binds only the contacts between solids (probe, jelly, tank): at 2 ms
    /// they run at 0.8, as `scenes/surgery.toml`'s contacts do.
    pub fn cfl(&self) -> f32 {
        match self.pressure {
            PressureSolver::Dfsph => (0.4 * self.dt / 1.0e-3).clamp(0.4, 0.8),
            PressureSolver::Wcsph => 0.4,
        }
    }
}

/// The pipelined path of the driver (`DriverOptions::pipeline`, docs/gpu.md "Haptics with a GPU
/// simulation"), unpaced, 4 steps per submission: steps/s, steps per submission,
/// the age of the proxy state a haptic session would be given (steps in flight at each publication, and
/// that in ms of simulated time), and the read-back latency (wall time from a submission to its result
/// on the host).
#[derive(Clone, Debug, Serialize)]
pub struct PipelinedResult {
    pub steps_per_second: f64,
    pub steps_per_submission: f64,
    pub age_steps_mean: f64,
    pub age_steps_max: u64,
    pub age_ms_mean: f64,
    pub readback_latency_ms_mean: f64,
    pub readback_latency_ms_max: f64,
    pub timed_steps: u64,
}

/// A box-shaped body of full size `size`.
fn cuboid(name: &str, state: MatterState, size: Vec3, position: Vec3, material: MaterialDesc) -> BodyDesc {
    BodyDesc::new(name, state, Shape::Box { half_extents: size * 0.5 }, position, material)
}

/// The Figure 2 scene for `medium` with about `particles` particles at `spacing`.
pub fn scene(medium: MatterState, particles: usize, spacing: f32) -> SceneDesc {
    let per_layer = (BASE / spacing).round() as usize;
    let layers = ((particles as f64 / (per_layer * per_layer) as f64).round() as usize).max(1);
    let height = layers as f32 * spacing;
    let size = Vec3::new(BASE, height, BASE);
    let at = Vec3::new(0.0, height * 0.5, 0.0);
    let mut bodies = Vec::new();
    let material = match medium {
        MatterState::Fluid => MaterialDesc { density: 1000.0, viscosity: 0.5, ..MaterialDesc::default() },
        MatterState::Deformable => MaterialDesc { density: 1000.0, viscosity: 2.0, young_modulus: 5.0e4, poisson_ratio: 0.3, ..Default::default() },
        _ => MaterialDesc { density: 1000.0, viscosity: 0.0, ..MaterialDesc::default() },
    };
    if medium == MatterState::Fluid {
        bodies.push(BodyDesc::open_tank(spacing, Vec3::new(BASE, height + 4.0 * spacing, BASE), 3));
    } else {
        bodies.push(BodyDesc::ground(spacing, BASE + 6.0 * spacing, 3));
    }
    bodies.push(cuboid("medium", medium, size, at, material));
    SceneDesc {
        world: WorldDesc {
            spacing,
            domain_min: Vec3::new(-2.0, -1.0, -2.0),
            domain_max: Vec3::new(2.0, 3.0, 2.0),
            // The same speed of sound for every case, so dt does not depend on the cuboid's height.
            solver: SolverDesc { speed_of_sound: Some(15.0), ..SolverDesc::default() },
            ..WorldDesc::default()
        },
        bodies,
    }
}

/// Wall seconds per stage over the steps it observes (`Stage::ALL`'s order): [`StageClock::start`] before a
/// step, [`StageClock::done`] as the step's observer; each stage gets the time since the one before it ended.
pub struct StageClock {
    last: Instant,
    pub seconds: [f64; Stage::ALL.len()],
}

impl StageClock {
    pub fn new() -> Self {
        Self { last: Instant::now(), seconds: [0.0; Stage::ALL.len()] }
    }

    /// A step starts now.
    pub fn start(&mut self) {
        self.last = Instant::now();
    }

    /// Stage `s` of the step has just ended.
    pub fn done(&mut self, s: Stage) {
        let now = Instant::now();
        self.seconds[s as usize] += (now - self.last).as_secs_f64();
        self.last = now;
    }
}

impl Default for StageClock {
    fn default() -> Self {
        Self::new()
    }
}

/// Settling time of the mixed case (`world.settle`): the pool starts level on the lattice, and settles
/// into a resting pool before t = 0 (until 2026-12-22 it started as a cuboid on half the tank's floor,
/// and the timed steps measured its collapse: a dam break at 1.5-2.6 m/s, a rebuild every second step).
pub const MIXED_SETTLE: f32 = 1.0;
/// Simulated seconds after the warm-up over which the mixed case's felt force is analysed (whatever
/// the timed blocks took: the same ticks on every machine, lockstep being deterministic).
pub const FELT_WINDOW: f64 = 1.0;
/// The probe's speed along its path through the pool, m/s (a surgeon's hand moving through tissue).
pub const MIXED_PROBE_SPEED: f64 = 0.2;
/// Half the straight part and the radius of the capsule probe, m.
const PROBE_HALF: f32 = 0.05;
const PROBE_RADIUS: f32 = 0.02;
/// The jelly: a square block against the tank's back wall, its face at z = JELLY_FACE, m.
const JELLY_SIDE: f32 = 0.2;
const JELLY_FACE: f32 = 0.05;
/// Where the probe's path runs, m: along x at z = PATH_Z between ±PATH_X, then in to the jelly's face
/// and 1 cm into it at x = 0, and back.
const PATH_X: f64 = 0.15;
const PATH_Z: f64 = -0.12;
const PRESS_Z: f64 = JELLY_FACE as f64 - PROBE_RADIUS as f64 + 0.01;

/// The haptic case: a fluid pool, a jelly block and a rigid capsule probe together in one static tank, at
/// dt = 1 ms (1,000 steps/s is real time for a 1 kHz haptic loop), or at `solver`'s. About `particles`
/// non-static particles: two thirds fluid, one third jelly; the materials respect the 1 ms stability limits
/// at 2 cm spacing (speed of sound 8 m/s, E = 3·10⁴ Pa). The pool fills the tank's floor around the jelly
/// (three fluid cuboids of one depth: in front of it, and left and right of it) and is settled
/// ([`MIXED_SETTLE`]); the probe hangs above it where [`mixed_haptics`]'s path starts. The lattices are
/// laid out for the 2 cm spacing (other spacings leave gaps or overlaps of a fraction of one).
pub fn mixed_scene(particles: usize, spacing: f32, solver: MixedSolver) -> SceneDesc {
    let s = spacing;
    let half = 0.5 * BASE;
    let inner = Vec3::new(BASE, 0.5, BASE);
    let jelly_layer = ((JELLY_SIDE / s).round() * (JELLY_SIDE / s).round()) as usize;
    // The front piece reaches to one spacing before the jelly's face, the side pieces to 1.5 spacings
    // beside it (the lattices are centred in their boxes).
    let side_w = half - 0.5 * JELLY_SIDE - 0.5 * s;
    let (front, side) = (Vec3::new(BASE, 0.0, half + JELLY_FACE), Vec3::new(side_w, 0.0, half - JELLY_FACE));
    let columns = (front.x / s).round() * (front.z / s).round() + 2.0 * (side.x / s).round() * (side.z / s).round();
    let fluid_layers = ((2.0 * particles as f64 / 3.0 / columns as f64).round() as usize).max(1);
    let jelly_layers = ((particles as f64 / 3.0 / jelly_layer as f64).round() as usize).max(1);
    let (hf, hd) = (fluid_layers as f32 * s, jelly_layers as f32 * s);
    let tank = BodyDesc::open_tank(s, inner, 3);
    let water = MaterialDesc { density: 1000.0, viscosity: 1.0, ..MaterialDesc::default() };
    let jelly = MaterialDesc { density: 1000.0, viscosity: 3.0, young_modulus: 3.0e4, poisson_ratio: 0.3, ..Default::default() };
    let pool = |name: &str, size: Vec3, x: f32, z: f32| cuboid(name, MatterState::Fluid, Vec3::new(size.x, hf, size.z), Vec3::new(x, 0.5 * hf, z), water.clone());
    let fluid_front = pool("blood", front, 0.0, -half + 0.5 * front.z);
    let fluid_left = pool("blood-left", side, -half + 0.5 * side.x, half - 0.5 * side.z);
    let fluid_right = pool("blood-right", side, half - 0.5 * side.x, half - 0.5 * side.z);
    let organ = cuboid("organ", MatterState::Deformable, Vec3::new(JELLY_SIDE, hd, JELLY_SIDE), Vec3::new(0.0, 0.5 * hd, JELLY_FACE + 0.5 * JELLY_SIDE), jelly);
    // Above the pool, at the start of the path.
    let above = hf + 1.5 * s + PROBE_HALF + PROBE_RADIUS;
    let mut probe = cuboid("probe", MatterState::Rigid, Vec3::ONE, Vec3::new(-PATH_X as f32, above, PATH_Z as f32), MaterialDesc { density: 2000.0, ..MaterialDesc::default() });
    probe.shape = Shape::Capsule { radius: PROBE_RADIUS, half_height: PROBE_HALF };
    SceneDesc {
        world: WorldDesc {
            spacing,
            dt: Some(solver.dt),
            domain_min: Vec3::new(-2.0, -1.0, -2.0),
            domain_max: Vec3::new(2.0, 3.0, 2.0),
            solver: SolverDesc { speed_of_sound: Some(8.0), pressure: solver.pressure, elastic_substeps: solver.elastic_substeps(), cfl: solver.cfl(), ..SolverDesc::default() },
            settle: Some(SettleDesc { duration: MIXED_SETTLE }),
            ..WorldDesc::default()
        },
        bodies: vec![tank, fluid_front, fluid_left, fluid_right, organ, probe],
    }
}

/// The simulated user of the mixed case (lockstep, 1 kHz): from where the probe hangs it goes down
/// into the pool at [`MIXED_PROBE_SPEED`], the capsule's tip at 40% of the pool's depth (at least 1 cm
/// above the floor), then round a triangle at that speed for a minute: along x through the pool, in
/// to press the jelly's face 1 cm, back out. Returns the settings and the time at which the probe
/// reaches the pool's depth (the case's warm-up ends there).
pub fn mixed_haptics(model: &tactus_core::Model, state: &tactus_core::State) -> Result<(HapticConfig, f64), String> {
    let probe = model.body_index("probe").ok_or("the mixed scene has no probe")?;
    let k = model.bodies()[probe].rigid.ok_or("the probe is rigid")?;
    let start = state.rigids[k].position;
    // The settled pool's depth: its fluid volume over the tank's floor less the jelly's footprint.
    let fluid: usize = model.bodies().iter().filter(|b| b.state == MatterState::Fluid).map(|b| b.particles.len()).sum();
    let s = model.solver().spacing as f64;
    let depth = fluid as f64 * s.powi(3) / (BASE as f64 * BASE as f64 - (JELLY_SIDE * JELLY_SIDE) as f64);
    let low = (0.4 * depth).max(0.01) + (PROBE_HALF + PROBE_RADIUS) as f64;
    let q = DQuat::IDENTITY;
    let mut keys = vec![Keyframe { time: 0.0, position: start, orientation: q }];
    let go = |keys: &mut Vec<Keyframe>, to: DVec3| {
        let last = *keys.last().expect("a first keyframe");
        keys.push(Keyframe { time: last.time + (to - last.position).length() / MIXED_PROBE_SPEED, position: to, orientation: q });
    };
    go(&mut keys, DVec3::new(-PATH_X, low, PATH_Z));
    let reached = keys.last().expect("keyframes").time;
    while keys.last().expect("keyframes").time < reached + 60.0 {
        go(&mut keys, DVec3::new(PATH_X, low, PATH_Z));
        go(&mut keys, DVec3::new(0.0, low, PRESS_Z));
        go(&mut keys, DVec3::new(-PATH_X, low, PATH_Z));
    }
    let mut config = HapticConfig::new("probe");
    config.keyframes = keys;
    config.log = HapticLog::Memory;
    Ok((config, reached))
}

/// Median of `v` (sorts it); 0 for an empty slice.
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    if v.is_empty() {
        0.0
    } else {
        v[v.len() / 2]
    }
}

/// Run one case: `warmup` steps, then `blocks` timed blocks of at least `block_seconds` wall time each.
/// Runs on a rayon worker thread (see `run::in_pool`).
pub fn run_case(medium: MatterState, particles: usize, spacing: f32, warmup: u64, blocks: usize, block_seconds: f64) -> Result<CaseResult, String> {
    crate::run::in_pool(|| run_scene_case(medium.name(), || scene(medium, particles, spacing), warmup, blocks, block_seconds))
}

/// The mixed case's driver on `backend`, with its simulated user attached ([`mixed_haptics`]), and the
/// steps of its warm-up (until the probe is down in the pool, and 20 more).
pub fn mixed_driver(particles: usize, spacing: f32, solver: MixedSolver, backend: BackendChoice) -> Result<(Driver, u64), String> {
    let (model, state) = build(&mixed_scene(particles, spacing, solver)).map_err(|e| e.to_string())?;
    let (config, reached) = mixed_haptics(&model, &state)?;
    let session = tactus_haptics::setup::open(&model, &state, Some(&config), &DeviceSpec::Sim { realtime: false }).map_err(|e| e.to_string())?;
    let warmup = (reached / solver.dt as f64).ceil() as u64 + 20;
    let mut driver = Driver::new(make_backend(model, state, backend)?, DriverOptions::default());
    driver.attach_haptics(session);
    Ok((driver, warmup))
}

/// The mixed haptic case of about `particles` non-static particles (see [`mixed_scene`]), the probe
/// swept through the settled pool by the simulated user ([`mixed_haptics`]) from the end of the warm-up.
/// With `--backend gpu` it is also measured through the pipelined path ([`CaseResult::pipelined`]).
pub fn run_mixed_case(particles: usize, spacing: f32, solver: MixedSolver, blocks: usize, block_seconds: f64) -> Result<CaseResult, String> {
    crate::run::in_pool(|| {
        alloc::reset_peak();
        let base_bytes = alloc::live_bytes();
        let (driver, warmup) = mixed_driver(particles, spacing, solver, BackendChoice::chosen())?;
        let mut r = run_driver_case("mixed", driver, base_bytes, warmup, blocks, block_seconds, &mut |_, _| {})?;
        if BackendChoice::chosen() == BackendChoice::Gpu {
            r.pipelined = Some(run_pipelined(mixed_scene(particles, spacing, solver), warmup, blocks as f64 * block_seconds)?);
        }
        Ok(r)
    })
}

/// `desc` through the driver's pipelined path for at least `seconds` after `warmup` steps.
fn run_pipelined(desc: SceneDesc, warmup: u64, seconds: f64) -> Result<PipelinedResult, String> {
    let (model, state) = build(&desc).map_err(|e| e.to_string())?;
    let dt = model.solver().dt as f64;
    let pipeline = Pipeline { max_steps: 4, adaptive: false };
    let mut driver = Driver::new(make_backend(model, state, BackendChoice::chosen())?, DriverOptions { pipeline: Some(pipeline), ..Default::default() });
    for _ in 0..warmup {
        driver.advance(&mut []).map_err(|e| e.to_string())?;
    }
    driver.settle().map_err(|e| e.to_string())?;
    let before = (driver.readback_age(), driver.backend().readback_latency().unwrap_or_default(), driver.state().step);
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < seconds || driver.state().step == before.2 {
        driver.advance(&mut []).map_err(|e| e.to_string())?;
    }
    driver.settle().map_err(|e| e.to_string())?;
    let wall = start.elapsed().as_secs_f64();
    let (age, l, steps) = (driver.readback_age(), driver.backend().readback_latency().unwrap_or_default(), driver.state().step - before.2);
    // Means over the timed part only.
    let since = |mean: f64, n: u64, mean0: f64, n0: u64| (mean * n as f64 - mean0 * n0 as f64) / (n - n0).max(1) as f64;
    let age_mean = since(age.mean_steps, age.publications, before.0.mean_steps, before.0.publications);
    Ok(PipelinedResult {
        steps_per_second: steps as f64 / wall,
        steps_per_submission: since(age.mean_steps_per_submission, age.publications, before.0.mean_steps_per_submission, before.0.publications),
        age_steps_mean: age_mean,
        age_steps_max: age.max_steps,
        age_ms_mean: age_mean * dt * 1e3,
        readback_latency_ms_mean: since(l.mean_ms, l.submissions, before.1.mean_ms, before.1.submissions),
        readback_latency_ms_max: l.max_ms,
        timed_steps: steps,
    })
}

fn run_scene_case(label: &str, make: impl FnOnce() -> SceneDesc, warmup: u64, blocks: usize, block_seconds: f64) -> Result<CaseResult, String> {
    run_scene_case_with(label, make, warmup, blocks, block_seconds, &mut |_, _| {})
}

/// [`run_scene_case`] of any scene, handing the model and final state to `last` (`peer_splash` reads DFSPH's
/// report and the weakly compressible case's density error).
pub fn run_scene_case_with(
    label: &str,
    make: impl FnOnce() -> SceneDesc,
    warmup: u64,
    blocks: usize,
    block_seconds: f64,
    last: &mut dyn FnMut(&tactus_core::Model, &tactus_core::State),
) -> Result<CaseResult, String> {
    alloc::reset_peak();
    let base_bytes = alloc::live_bytes();
    let desc = make();
    let (model, state) = build(&desc).map_err(|e| e.to_string())?;
    // No end step: the blocks below decide how many steps are taken.
    let driver = Driver::new(make_backend(model, state, BackendChoice::chosen())?, DriverOptions::default());
    run_driver_case(label, driver, base_bytes, warmup, blocks, block_seconds, last)
}

/// Largest speed and kinetic energy of the non-static particles (host state: after `sync`).
fn motion(driver: &Driver) -> (f64, f64) {
    let (model, state) = (driver.model(), driver.state());
    let (mut vmax, mut ke) = (0.0f64, 0.0f64);
    for b in model.bodies().iter().filter(|b| b.state != MatterState::Static) {
        let m = (b.material.density * model.solver().rest_volume) as f64;
        for v in &state.velocity[b.particles.clone()] {
            let v2 = v.length_squared() as f64;
            vmax = vmax.max(v2.sqrt());
            ke += 0.5 * m * v2;
        }
    }
    (vmax, ke)
}

/// `warmup` steps of `driver`, then the timed blocks; with a haptic session attached, what it felt
/// over the timed steps ([`CaseResult::haptic`]).
fn run_driver_case(
    label: &str,
    mut driver: Driver,
    base_bytes: usize,
    warmup: u64,
    blocks: usize,
    block_seconds: f64,
    last: &mut dyn FnMut(&tactus_core::Model, &tactus_core::State),
) -> Result<CaseResult, String> {
    for _ in 0..warmup {
        driver.advance(&mut []).map_err(|e| e.to_string())?;
    }
    let haptic = driver.haptics().is_some();
    let mut samples = Vec::new();
    if haptic {
        driver.sync();
        samples.push(motion(&driver));
    }
    let t0 = driver.state().time;
    let mut block_rates = Vec::new();
    let mut stage_ms: Vec<Vec<f64>> = vec![Vec::new(); Stage::ALL.len()];
    let mut timed_steps = 0;
    let rebuilds_before = driver.state().neighbor_rebuilds;
    for _ in 0..blocks {
        let start = Instant::now();
        let mut n = 0u64;
        let mut clock = StageClock::new();
        while n == 0 || start.elapsed().as_secs_f64() < block_seconds {
            clock.start();
            driver.advance_observed(&mut [], &mut |s| clock.done(s)).map_err(|e| e.to_string())?;
            n += 1;
        }
        let wall = start.elapsed().as_secs_f64();
        block_rates.push(n as f64 / wall);
        for (k, a) in clock.seconds.iter().enumerate() {
            stage_ms[k].push(a * 1e3 / n as f64);
        }
        timed_steps += n;
        if haptic {
            driver.sync();
            samples.push(motion(&driver));
        }
    }
    let rebuilds = driver.state().neighbor_rebuilds - rebuilds_before;
    // The felt force is judged over the same simulated span whatever the machine's speed: after the
    // timed blocks the case steps on, untimed, until FELT_WINDOW after the warm-up.
    let t1 = t0 + FELT_WINDOW;
    while haptic && driver.state().time < t1 - 1e-9 {
        driver.advance(&mut []).map_err(|e| e.to_string())?;
    }
    driver.sync();
    last(driver.model(), driver.state());
    let haptic = match driver.take_haptics() {
        Some(session) => {
            let report = session.finish();
            let solver = driver.model().solver();
            // The felt force over the window (1,000 ticks at 1 kHz; the DFT is quadratic).
            let rows: Vec<_> = report.log.iter().filter(|r| r.time > t0 + 1e-9 && r.time <= t1 + 1e-9).collect();
            let period = 1.0 / report.stats.rate_hz.max(1.0);
            let component = |c: usize| rows.iter().map(|r| r.wrench.force[c]).collect::<Vec<f64>>();
            let high: f64 = (0..3).map(|c| tactus_haptics::report::rms_above(&component(c), period, 100.0).powi(2)).sum::<f64>().sqrt();
            Some(HapticResult {
                solver: if solver.dfsph.is_some() { "dfsph" } else { "wcsph" }.into(),
                elastic_substeps: solver.elastic_substeps,
                ticks_per_step: rows.len() as f64 * solver.dt as f64 / FELT_WINDOW,
                felt_mean_n: rows.iter().map(|r| r.wrench.force.length()).sum::<f64>() / rows.len().max(1) as f64,
                felt_rms_above_100hz_n: high,
                max_speed_m_s: samples.iter().map(|s| s.0).fold(0.0, f64::max),
                kinetic_energy_j: samples.iter().map(|s| s.1).fold(0.0, f64::max),
                timed_seconds: timed_steps as f64 * solver.dt as f64,
                passivity_energy_min_j: report.stats.passivity_energy_min_j,
                max_force_sent_n: report.stats.max_force_sent_n,
            })
        }
        None => None,
    };
    let sps = median(&mut block_rates);
    let (model, state) = (driver.model(), driver.state());
    let n_medium = model.particle_count() - model.particles_per_state()[MatterState::Static.code() as usize];
    let pairs = state.neighbors().pair_count();
    let mut ms_per_stage = std::collections::BTreeMap::new();
    for (k, st) in Stage::ALL.iter().enumerate() {
        ms_per_stage.insert(st.name().to_string(), median(&mut stage_ms[k]));
    }
    Ok(CaseResult {
        medium: label.into(),
        particles: n_medium,
        static_particles: model.particle_count() - n_medium,
        steps_per_second: sps,
        ms_per_step: 1e3 / sps,
        dt_s: model.solver().dt as f64,
        real_time_factor: sps * model.solver().dt as f64,
        ms_per_stage,
        pairs_per_step: pairs,
        pairs_per_second: pairs as f64 * sps,
        peak_bytes_per_particle: (alloc::peak_bytes().saturating_sub(base_bytes)) as f64 / model.particle_count() as f64,
        threads: rayon::current_num_threads(),
        timed_steps,
        rebuilds_per_step: rebuilds as f64 / timed_steps.max(1) as f64,
        pipelined: None,
        haptic,
    })
}

/// Print the table of results.
pub fn print_table(results: &[CaseResult]) {
    println!(
        "{:<11} {:>9} {:>7} {:>10} {:>9} {:>9} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>11} {:>8}",
        "medium", "particles", "static", "steps/s", "ms/step", "dt ms", "RTF", "nbr ms", "rebuild", "dens ms", "force ms", "integ ms", "pairs/s", "B/part"
    );
    for r in results {
        let st = |k: &str| r.ms_per_stage.get(k).copied().unwrap_or(0.0);
        println!(
            "{:<11} {:>9} {:>7} {:>10.1} {:>9.3} {:>9.3} {:>7.3} {:>7.3} {:>7.2} {:>7.3} {:>7.3} {:>7.3} {:>11.3e} {:>8.0}",
            r.medium,
            r.particles,
            r.static_particles,
            r.steps_per_second,
            r.ms_per_step,
            r.dt_s * 1e3,
            r.real_time_factor,
            st("neighbors"),
            r.rebuilds_per_step,
            st("density") + st("elastic"),
            st("forces") + st("sums"),
            st("kick") + st("drift") + st("integrate"),
            r.pairs_per_second,
            r.peak_bytes_per_particle
        );
    }
    for r in results {
        if let Some(h) = &r.haptic {
            println!(
                "{} {} ({}, dt {:.1} ms, {} elastic sub-step(s), {:.2} haptic ticks a step): probe swept at {} m/s through the pool settled for {} s; felt over {FELT_WINDOW} s {:.3} N mean, {:.4} N rms above 100 Hz (at most {:.2} N, passivity energy ≥ {:.1e} J); timed {:.2} s: particles at most {:.3} m/s, kinetic energy at most {:.2e} J",
                r.medium, r.particles, h.solver, r.dt_s * 1e3, h.elastic_substeps, h.ticks_per_step, MIXED_PROBE_SPEED, MIXED_SETTLE, h.felt_mean_n, h.felt_rms_above_100hz_n, h.max_force_sent_n, h.passivity_energy_min_j, h.timed_seconds, h.max_speed_m_s, h.kinetic_energy_j
            );
        }
    }
    for r in results {
        if let Some(p) = &r.pipelined {
            println!(
                "{} {} pipelined: {:.1} steps/s, {:.2} steps per submission, proxy state {:.2} steps ({:.2} ms) old on average, at most {}; read-back latency {:.2} ms mean, {:.2} ms max",
                r.medium, r.particles, p.steps_per_second, p.steps_per_submission, p.age_steps_mean, p.age_ms_mean, p.age_steps_max, p.readback_latency_ms_mean, p.readback_latency_ms_max
            );
        }
    }
    println!("threads: {}", results.first().map_or(0, |r| r.threads));
}
