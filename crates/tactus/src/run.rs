//! `tactus run`: a headless simulation of a scene file with its data outputs.
//!
//! Writes into the output folder:
//! - `forces.csv`: one row per probe per step: time, interaction force and torque (world frame) and the
//!   probe's position (centre of mass for rigid bodies, centroid otherwise);
//! - `frames/frame_NNNNN.vtu` every `output.frame_interval` simulated seconds and `frames/series.pvd`;
//! - `summary.json`: particles per state, dt, steps, wall time, steps per second, the backend that ran
//!   (`cpu`, or `gpu` and the adapter), and how the run ended;
//! - with haptics (the scene has `[haptics]` or `--device` is given): `haptics.csv`, one row per haptic
//!   tick, and the loop statistics under `haptics` in summary.json (docs/haptics.md).
//!
//! A diverging simulation stops with the body and step named; nothing non-finite is written.
//!
//! How a run ends (docs/reliability.md): SIGINT, SIGTERM and SIGHUP are caught
//! ([`tactus_haptics::signals`]); after one the step loop ends, the haptic device gets zero wrench and is
//! closed, and the outputs are finished (`summary.json` with `"status": "interrupted"` and the signal,
//! `series.pvd`, whole CSV rows, no `*.tmp` file). A panic in any thread ends the run the same way, with
//! `"status": "error"` (the panic hook has the haptic thread send zero wrench first). The process then
//! exits with [`failure_exit_code`].

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde_json::json;
use tactus_core::{MatterState, Model, State};
use tactus_haptics::signals::{self, StopReason};
use tactus_haptics::{DeviceSpec, HapticLog, HapticStats};

use crate::driver::frames::VtuFrames;
use crate::driver::probes::ProbeCsv;
use crate::driver::progress::Progress;
use crate::driver::schedule::step_count;
use crate::driver::{make_backend, BackendChoice, Driver, DriverOptions, Pipeline, ReadbackAge, Status};
use crate::output::vtk::write_atomically;

/// Options of a run besides the scene.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub duration: Option<f64>,
    pub out: PathBuf,
    pub progress: bool,
    /// `--device`: the haptic device (docs/haptics.md). None: the simulated user when the scene has a
    /// `[haptics]` table, no haptics otherwise.
    pub device: Option<String>,
    /// `--render`: also render frames into `OUT/render` (see `render_cmd::FrameRecorder`).
    pub render: Option<RenderOptions>,
    /// `--backend`: what steps the world (the CLI passes the process's [`BackendChoice::chosen`], the
    /// Python API its `tactus.run(backend=)`).
    pub backend: BackendChoice,
}

/// Rendered frames of a `tactus run --render`.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    pub fps: f64,
    pub size: (u32, u32),
    pub camera: Option<String>,
}

/// What a finished run reports.
#[derive(Clone, Debug)]
pub struct RunReport {
    pub steps: u64,
    pub wall_seconds: f64,
    pub frames: usize,
    /// The haptic loop's statistics, when the run had haptics.
    pub haptics: Option<HapticStats>,
    /// The age of the proxy state the haptic loop was given, when the run went through the pipelined
    /// path ([`pipeline_for`]).
    pub readback_age: Option<ReadbackAge>,
    /// The backend's read-back latency (wall time from a submission to its result), same condition.
    pub readback_latency: Option<tactus_core::ReadbackLatency>,
}

/// The pipelined path of a run (docs/gpu.md, "Haptics with a GPU simulation"): on the GPU backend with
/// a real-time haptic device attached (`sim:realtime`, a UDP peer, a vendor device), adaptive, as many
/// steps per submission as the backend takes. A lockstep or simulated-time run, and every CPU run,
/// steps synchronously as before (None), so its outputs do not change.
pub fn pipeline_for(choice: BackendChoice, device: Option<&DeviceSpec>) -> Option<Pipeline> {
    let realtime = device.is_some_and(|d| !matches!(d, DeviceSpec::Sim { realtime: false }));
    (choice == BackendChoice::Gpu && realtime).then_some(Pipeline { max_steps: u32::MAX, adaptive: true })
}

pub const FORCES_HEADER: [&str; 11] = [
    "probe", "time_s", "force_x_n", "force_y_n", "force_z_n", "torque_x_nm", "torque_y_nm", "torque_z_nm", "pos_x_m",
    "pos_y_m", "pos_z_m",
];

/// Position reported for a probe body: centre of mass (rigid) or centroid of its particles.
pub fn body_position(model: &Model, state: &State, b: usize) -> glam::DVec3 {
    match model.bodies()[b].rigid {
        Some(k) => state.rigids[k].position,
        None => tactus_core::math::centroid(&state.position, model.bodies()[b].particles.clone()),
    }
}

pub use crate::driver::frames::write_frame;

fn io_err(path: &Path, e: std::io::Error) -> String {
    format!("cannot write {}: {e}", path.display())
}

/// Run `f` on a worker thread of rayon's pool and wait for it. A step loop should run there: parallel
/// loops started from outside the pool each go through rayon's global injector queue, which costs
/// latency on every loop and allocates a queue block every ~60 loops.
pub fn in_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    let mut out = None;
    rayon::scope(|_| out = Some(f()));
    out.expect("the scope ran the closure")
}

/// Run a loaded scene to the end (or to divergence) and write the outputs. Returns the report, or an
/// error message (the summary is written in both cases when the folder is writable).
pub fn run_scene(scene: &tactus_scene::Scene, opts: &RunOptions) -> Result<RunReport, String> {
    signals::install()?;
    signals::install_panic_hook();
    let _run = signals::RunGuard::new();
    let device = haptic_device(scene, opts)?;
    match &device {
        // A real-time haptic thread gets a core of its own: the step loop runs on one thread fewer. With
        // four or more CPUs the step pool is pinned to all but the last, and the haptic thread to it.
        Some(spec) if !matches!(spec, DeviceSpec::Sim { realtime: false }) => {
            let plan = tactus_haptics::priority::cpu_plan();
            let threads = rayon::current_num_threads().saturating_sub(1).max(1);
            let others = plan.as_ref().map(|p| p.1.clone());
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .start_handler(move |_| {
                    if let Some(cpus) = &others {
                        tactus_haptics::priority::pin_current_thread(cpus);
                    }
                })
                .build()
                .map_err(|e| format!("cannot start the simulation threads: {e}"))?;
            pool.install(|| run_scene_here(scene, opts, device.as_ref(), plan.map(|p| p.0)))
        }
        _ => in_pool(|| run_scene_here(scene, opts, device.as_ref(), None)),
    }
}

/// The exit status of a `tactus run` that failed: 128 + the signal's number when a signal stopped it
/// (130 SIGINT, 143 SIGTERM, 129 SIGHUP), 101 when a panic did, 1 for any other error.
pub fn failure_exit_code() -> u8 {
    signals::stop_reason().map_or(1, |r| r.exit_code())
}

/// The haptic device of a run: `--device`, else the simulated user when the scene has `[haptics]`.
fn haptic_device(scene: &tactus_scene::Scene, opts: &RunOptions) -> Result<Option<DeviceSpec>, String> {
    match (&opts.device, &scene.haptics) {
        (Some(d), _) => DeviceSpec::parse(d).map(Some).map_err(|e| e.to_string()),
        (None, Some(_)) => Ok(Some(DeviceSpec::Sim { realtime: false })),
        (None, None) => Ok(None),
    }
}

fn run_scene_here(scene: &tactus_scene::Scene, opts: &RunOptions, device: Option<&DeviceSpec>, haptic_cpu: Option<usize>) -> Result<RunReport, String> {
    let (model, state) = scene.build().map_err(|e| e.to_string())?;
    let probes: Vec<usize> = scene
        .output
        .probes
        .iter()
        .map(|name| model.body_index(name).ok_or_else(|| format!("probe body \"{name}\" does not exist")))
        .collect::<Result<_, _>>()?;
    let duration = opts.duration.unwrap_or(scene.desc.world.duration as f64);
    let steps = step_count(duration, model.solver().dt)?;
    let dt = model.solver().dt as f64;
    let haptic_rate = if device.is_some() { scene.haptics.as_ref().map_or(1000.0, |h| h.rate_hz) } else { 0.0 };
    let size = crate::output::size::estimate(model.particle_count(), dt, duration, scene.output.frame_interval, probes.len(), haptic_rate);
    for w in crate::output::size::warnings(&size, dt, scene.output.frame_interval) {
        eprintln!("warning: {w}");
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| io_err(&opts.out, e))?;
    let mut frames = VtuFrames::create(&opts.out.join("frames"), scene.output.frame_interval)?;
    let mut forces = ProbeCsv::create(&opts.out.join("forces.csv"), &model, probes)?;
    let mut progress = Progress::new(steps, dt, opts.progress);
    // Test hook (docs/reliability.md): a panic in the step loop.
    let panic_before_step = match tactus_haptics::fault::from_env() {
        Some(tactus_haptics::fault::Fault::SimulationPanic { at_step }) => Some(at_step),
        _ => None,
    };
    let choice = opts.backend;
    let pipeline = pipeline_for(choice, device);
    let options = DriverOptions { end_step: Some(steps), watch_signals: true, panic_before_step, pipeline, ..Default::default() };
    let mut driver = Driver::new(make_backend(model, state, choice)?, options);

    // Forces at t = 0 (the first step computes them anyway; this makes the t = 0 row meaningful).
    let mut outcome: Result<(), String> = driver.start(&mut [&mut forces, &mut frames]);
    let mut recorder = match &opts.render {
        Some(r) => Some(crate::render_cmd::FrameRecorder::new(&scene.desc, driver.model(), driver.state(), &opts.out.join("render"), r.fps, r.size, r.camera.as_deref(), &Default::default())?),
        None => None,
    };
    if let Err(e) = driver.observe(&mut [&mut recorder]) {
        outcome = Err(e);
    }
    // The haptic session starts last, right before the loop (its watchdog counts from now); its log
    // streams to haptics.csv. A signal then sends zero wrench and ends the run.
    let haptics_path = opts.out.join("haptics.csv");
    if let Some(spec) = device {
        let adjust = |c: &mut tactus_haptics::HapticConfig| {
            c.log = HapticLog::Csv(haptics_path.clone());
            c.cpu = haptic_cpu;
        };
        let h = tactus_haptics::setup::open_with(driver.model(), driver.state(), scene.haptics.as_ref(), spec, adjust).map_err(|e| e.to_string())?;
        if let Some(remedy) = h.scheduling().and_then(|s| s.remedy.as_ref()) {
            eprintln!("{remedy}");
        }
        driver.attach_haptics(h);
    }
    let mut stopped: Option<StopReason> = None;
    let start = Instant::now();
    if outcome.is_ok() {
        let looped = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| driver.run(&mut [&mut forces, &mut frames, &mut recorder, &mut progress])));
        match looped {
            Ok(Ok(Status::Interrupted(reason))) => stopped = reason,
            Ok(Ok(_)) => {}
            Ok(Err(e)) => outcome = Err(e.to_string()),
            // The panic hook stopped the run and had the haptic thread send zero; the panic was printed.
            Err(_) => stopped = signals::stop_reason().or(Some(StopReason::Panic("the simulation thread panicked".into()))),
        }
    }
    let zeroed = if driver.haptics().is_some() { "; the haptic device was sent zero wrench" } else { "" };
    match &stopped {
        Some(StopReason::Signal(sig)) => outcome = Err(format!("interrupted by {}{zeroed}", signals::signal_name(*sig))),
        Some(StopReason::Panic(m)) => outcome = Err(format!("{m}{zeroed}")),
        // A failed step (divergence, a backend failure such as a lost GPU) or output: the session's
        // `finish` below sends zero wrench as well.
        None => {
            if let Err(m) = &mut outcome {
                m.push_str(zeroed);
            }
        }
    }
    progress.finish();
    let wall = start.elapsed().as_secs_f64();
    let haptic_report = driver.take_haptics().map(|h| h.finish());
    // The rendered frames so far get their preview even when the run failed.
    let preview = recorder.map(|r| r.finish()).transpose();
    let flush = forces.flush();
    let haptics_csv = match haptic_report.as_ref().and_then(|r| r.stats.log_error.clone()) {
        Some(e) => Err(e),
        None => Ok(()),
    };
    frames.finish()?;
    let mut summary = summary_json(scene, driver.model(), driver.state(), wall, &outcome);
    summary["backend"] = backend_json(&driver.backend().name());
    if let Some(StopReason::Signal(sig)) = &stopped {
        summary["status"] = json!("interrupted");
        summary["signal"] = json!(signals::signal_name(*sig));
    }
    if let Some(r) = &haptic_report {
        summary["haptics"] = serde_json::to_value(&r.stats).expect("haptic statistics serialize");
    }
    let (readback_age, readback_latency) = match pipeline {
        Some(_) => (Some(driver.readback_age()), driver.backend().readback_latency()),
        None => (None, None),
    };
    if let Some(a) = &readback_age {
        summary["readback_age_steps"] = json!({
            "mean": a.mean_steps, "max": a.max_steps, "publications": a.publications,
            "mean_steps_per_submission": a.mean_steps_per_submission,
            "mean_ms": a.mean_steps * dt * 1e3,
        });
        if let Some(l) = &readback_latency {
            summary["readback_latency_ms"] = json!({ "mean": l.mean_ms, "max": l.max_ms, "submissions": l.submissions });
        }
    }
    let summary_path = opts.out.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).expect("summary serializes");
    write_atomically(&summary_path, |w| std::io::Write::write_all(w, text.as_bytes())).map_err(|e| io_err(&summary_path, e))?;
    outcome?;
    flush?;
    haptics_csv?;
    preview?;
    Ok(RunReport { steps: driver.state().step, wall_seconds: wall, frames: frames.frames().len(), haptics: haptic_report.map(|r| r.stats), readback_age, readback_latency })
}

/// `summary.json`'s `backend`: what stepped the world, from [`tactus_core::Backend::name`] (`cpu`, or
/// `gpu: ADAPTER`): `{"kind": "cpu", "adapter": null}` or `{"kind": "gpu", "adapter": "NAME (API)"}`.
pub fn backend_json(name: &str) -> serde_json::Value {
    match name.strip_prefix("gpu: ") {
        Some(adapter) => json!({ "kind": "gpu", "adapter": adapter }),
        None => json!({ "kind": name, "adapter": serde_json::Value::Null }),
    }
}

/// The `summary.json` document.
pub fn summary_json(
    scene: &tactus_scene::Scene,
    model: &Model,
    state: &State,
    wall: f64,
    outcome: &Result<(), String>,
) -> serde_json::Value {
    let per_state = model.particles_per_state();
    let mut particles = serde_json::Map::new();
    for s in MatterState::ALL {
        particles.insert(s.name().into(), json!(per_state[s.code() as usize]));
    }
    particles.insert("total".into(), json!(model.particle_count()));
    let limits = &model.solver().limits;
    let mut summary = json!({
        "scene": scene.path.display().to_string(),
        "status": match outcome { Ok(()) => "ok".to_string(), Err(_) => "error".to_string() },
        "error": outcome.as_ref().err(),
        "signal": serde_json::Value::Null,
        "particles": particles,
        "bodies": model.bodies().iter().map(|b| json!({
            "name": b.name, "state": b.state.name(), "particles": b.particles.len(),
        })).collect::<Vec<_>>(),
        "dt_s": model.solver().dt,
        "largest_stable_dt_s": limits.largest_stable(),
        "dt_limited_by": limits.limited_by(),
        "speed_of_sound_m_s": model.solver().speed_of_sound,
        "support_radius_m": model.solver().kernel.h,
        "spacing_m": model.solver().spacing,
        "steps": state.step,
        "simulated_time_s": state.time,
        "wall_time_s": wall,
        "steps_per_second": if wall > 0.0 { state.step as f64 / wall } else { 0.0 },
        "real_time_factor": if wall > 0.0 { state.time / wall } else { 0.0 },
        "threads": rayon::current_num_threads(),
    });
    // The implicit pressure solver's record (only with `world.solver.pressure = "dfsph"`).
    if let Some(settings) = &model.solver().dfsph {
        let r = &state.dfsph.report;
        let mean = |total: u64| if r.solves > 0 { total as f64 / r.solves as f64 } else { 0.0 };
        summary["dfsph"] = json!({
            "max_density_error": settings.max_density_error,
            "max_divergence_error": settings.max_divergence_error,
            "solves": r.solves,
            "mean_density_iterations": mean(r.total_density_iterations),
            "mean_divergence_iterations": mean(r.total_divergence_iterations),
            "last_density_error": r.density_error,
            "last_divergence_error": r.divergence_error,
            "worst_density_error": r.worst_density_error,
            "capped_solves": r.capped_solves,
        });
    }
    summary
}
