//! `tactus`: multistate haptic rendering engine, command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use tactus::output::progress::RunProgress;
use tactus::run::{run_scene, RunOptions};
use tactus::validate::{self, SphereDrop, Trace, MEDIA};
use tactus_core::MatterState;

#[global_allocator]
static ALLOC: tactus::alloc::CountingAlloc = tactus::alloc::CountingAlloc;

#[derive(Parser)]
#[command(name = "tactus", version, about = "Real-time multistate haptic rendering with one SPH model for fluids, deformable and rigid bodies")]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Refuse scenes of more particles than this, instead of the default memory budget (half the physical
    /// memory; docs/reliability.md).
    #[arg(long, global = true)]
    max_particles: Option<u64>,
    /// Refuse scenes whose run takes more steps than this (duration / dt; default 100000000).
    #[arg(long, global = true)]
    max_steps: Option<u64>,
    /// What runs the step: `cpu` (default) or `gpu` (crates/tactus-gpu, docs/gpu.md).
    #[arg(long, global = true, value_enum, default_value = "cpu")]
    backend: BackendKind,
}

/// `--backend`: the CPU step or the GPU one (issue 14).
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum BackendKind {
    Cpu,
    Gpu,
}

/// The `tactus devices` section of the GPU adapters (`--backend gpu` takes the first one wgpu prefers).
fn gpu_adapters(adapters: &[tactus_gpu::AdapterSummary]) -> String {
    let mut out = String::from("\nGPU adapters for --backend gpu (docs/gpu.md):\n");
    if adapters.is_empty() {
        out.push_str("  none: no Vulkan driver found (install the GPU's Vulkan driver, or mesa-vulkan-drivers for the lavapipe software GPU)\n");
    }
    for a in adapters {
        out.push_str(&format!("  {} ({}, {}, driver {})\n", a.name, a.backend, a.device_type, a.driver));
    }
    out
}

/// Prints a scene's warnings (an open mesh, ...).
fn warn_about(scene: &tactus_scene::Scene) {
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scene file headless and write forces.csv, summary.json and VTK particle frames.
    Run {
        /// Scene file (TOML, see docs/scenes.md).
        scene: PathBuf,
        /// Simulated seconds (default: the scene's world.duration).
        #[arg(long)]
        duration: Option<f64>,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Hide the progress bar.
        #[arg(long)]
        quiet: bool,
        /// Haptic device (docs/haptics.md): sim (the simulated user in lockstep, the default when the scene
        /// has [haptics]), sim:realtime, udp:[HOST:]PORT[,peer=HOST:PORT], dhd, openhaptics, virtuose[:HOST#PORT].
        #[arg(long)]
        device: Option<String>,
        /// Also render frames and a preview into OUT/render (as `tactus render` does).
        #[arg(long)]
        render: bool,
        /// With --render: frames per simulated second.
        #[arg(long, default_value_t = 30.0)]
        fps: f64,
        /// With --render: image size, WIDTHxHEIGHT.
        #[arg(long, default_value = "1280x720")]
        size: String,
        /// With --render: camera as ex,ey,ez,tx,ty,tz[,fov_deg]; default frames the whole scene.
        #[arg(long)]
        camera: Option<String>,
    },
    /// Reproduce an experiment of the paper and check it.
    Validate {
        #[arg(value_enum)]
        experiment: Experiment,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Particle spacing in m (coarser is faster; the paper's scale is 0.02).
        #[arg(long, default_value_t = 0.02)]
        spacing: f32,
        /// surgery: which scripted case (organ: Figure 4, press the muscle and tear the intestine; needle: a
        /// needle punctures the muscle).
        #[arg(long, value_enum, default_value = "organ")]
        case: SurgeryCase,
        /// surgery: the scene to script instead of the case's own (scenes/surgery.toml or
        /// scenes/surgery-needle.toml), e.g. scenes/surgery-large.toml or a variant of either.
        #[arg(long)]
        scene: Option<PathBuf>,
    },
    /// Figure 2: steps per second of the physics for fluid, deformable and rigid cuboids.
    Bench {
        /// Particle counts of the medium, comma separated.
        #[arg(long, value_delimiter = ',', default_values_t = tactus::bench::DEFAULT_COUNTS)]
        particles: Vec<usize>,
        /// Only these media (comma separated: fluid, deformable, rigid).
        #[arg(long, value_delimiter = ',')]
        medium: Vec<String>,
        /// Particle spacing, m.
        #[arg(long, default_value_t = 0.02)]
        spacing: f32,
        /// Timed blocks per case (the median is reported).
        #[arg(long, default_value_t = 5)]
        blocks: usize,
        /// Minimum wall seconds per timed block.
        #[arg(long, default_value_t = 0.5)]
        block_seconds: f64,
        /// Write one JSON record per case.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Plot ms per step against particle count, one curve per medium (PNG).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Run the mixed haptic case (fluid, jelly and a rigid probe in one tank at dt = 1 ms) with these
        /// non-static particle counts, comma separated; alone unless --medium is given too.
        #[arg(long, value_delimiter = ',')]
        mixed: Vec<usize>,
        /// The mixed case's fluid pressure solver: wcsph (default) or dfsph.
        #[arg(long, default_value = "wcsph")]
        mixed_solver: String,
        /// The mixed case's step, s (default 0.001; the jelly gets one elastic sub-step per started ms).
        #[arg(long, default_value_t = 0.001)]
        mixed_dt: f32,
        /// Also run the fluid and deformable cases with a peer engine and print the ratios, tactus over
        /// peer (`salva`; needs a build with the `salva` feature), or `splishsplash`: the fluid cuboid with
        /// tactus's WCSPH and DFSPH beside SPlisHSPlasH's DFSPH (`pip install pysplishsplash`).
        #[arg(long)]
        peer: Option<String>,
        /// With `--peer splishsplash`: the maximum density error of both engines' DFSPH, a fraction
        /// (0.001 is 0.1%, the default; 0.01 is 1%), in (0, 0.1].
        #[arg(long)]
        max_density_error: Option<f32>,
        /// With `--peer splishsplash`: the `splash` executable (default `.venv/bin/splash`, else on PATH).
        #[arg(long)]
        splash: Option<PathBuf>,
        /// With `--peer splishsplash`: rounds of the three runs (tactus WCSPH, tactus DFSPH,
        /// SPlisHSPlasH) one after another; with more than one, the median ratios over the rounds are
        /// printed too (the machine's speed drifts between runs).
        #[arg(long, default_value_t = 1)]
        rounds: usize,
        /// Time the renderer instead: 30,000 particles of all media at 1280x720 (software driver where
        /// there is no GPU).
        #[arg(long)]
        render: bool,
    },
    /// Simulate a scene headless and write rendered frames (PNG) and an animated preview (MP4 with
    /// ffmpeg, else GIF); see docs/rendering.md.
    Render {
        /// Scene file (TOML, see docs/scenes.md).
        scene: PathBuf,
        /// Output folder for frame_00000.png, ... and the preview.
        #[arg(long)]
        out: PathBuf,
        /// Simulated seconds (default: the scene's world.duration).
        #[arg(long)]
        duration: Option<f64>,
        /// Frames per simulated second.
        #[arg(long, default_value_t = 30.0)]
        fps: f64,
        /// Image size, WIDTHxHEIGHT.
        #[arg(long, default_value = "1280x720", value_parser = tactus::render_cmd::parse_size)]
        size: (u32, u32),
        /// Camera as ex,ey,ez,tx,ty,tz[,fov_deg] (m, degrees); default: frames the whole scene.
        #[arg(long)]
        camera: Option<String>,
        /// Draw every body as its particles instead of surfaces (debugging).
        #[arg(long)]
        particles: bool,
        /// Container walls facing the camera: solid, translucent (cut-away view) or hidden.
        #[arg(long, default_value = "translucent", value_parser = tactus::render_cmd::parse_walls)]
        walls: tactus_render::WallMode,
        /// Render at this fraction of --size and scale up (for software drivers), in (0, 1].
        #[arg(long, default_value = "1", value_parser = tactus::render_cmd::parse_scale)]
        scale: f32,
    },
    /// Open a window on a scene: orbit, pan and zoom; pause, step and reset; live rates, force and
    /// torque plots and material sliders; the mouse (or --device) drives the haptic proxy.
    View {
        /// Scene file (TOML, see docs/scenes.md).
        scene: PathBuf,
        /// Haptic device driving the proxy instead of the mouse (as for `tactus run --device`).
        #[arg(long)]
        device: Option<String>,
        /// The rigid body the mouse or device drives (default: the scene's [haptics] proxy).
        #[arg(long)]
        proxy: Option<String>,
        /// Window size, WIDTHxHEIGHT.
        #[arg(long, default_value = "1280x720", value_parser = tactus::render_cmd::parse_size)]
        size: (u32, u32),
        /// Camera as ex,ey,ez,tx,ty,tz[,fov_deg] (m, degrees); default: frames the whole scene.
        #[arg(long)]
        camera: Option<String>,
        /// Start paused.
        #[arg(long)]
        paused: bool,
        /// Close after this many seconds (for scripts and tests).
        #[arg(long)]
        exit_after: Option<f64>,
        /// When closing, save the window's last frame as PNG.
        #[arg(long)]
        screenshot: Option<PathBuf>,
        /// Draw the scene at this fraction of the window's resolution (for software drivers), in (0, 1]:
        /// the largest; the frame pacing may go down to --min-render-scale.
        #[arg(long, default_value = "1", value_parser = tactus::render_cmd::parse_scale)]
        render_scale: f32,
        /// The frame pacing's smallest render scale, in (0, 1] (default 0.25, or --render-scale if
        /// smaller; equal to --render-scale: a fixed scale).
        #[arg(long, value_parser = tactus::render_cmd::parse_scale)]
        min_render_scale: Option<f32>,
        /// At most this many frames a second (the window waits between frames).
        #[arg(long, default_value = "60")]
        max_fps: f64,
        /// When the simulation falls behind real time, the frame rate drops down to this, then the
        /// render scale (default 5, or --max-fps if lower; equal to --max-fps: a fixed rate).
        #[arg(long)]
        min_fps: Option<f64>,
        /// Container walls facing the camera: solid, translucent (cut-away view) or hidden (key W cycles).
        #[arg(long, default_value = "translucent", value_parser = tactus::render_cmd::parse_walls)]
        walls: tactus_render::WallMode,
    },
    /// The main job on defaults: the sphere-drop experiment of Figure 3 into ./out/, then the surgery case
    /// of Figure 4 with a short clip (out/surgery_render/); exits non-zero when a check of either fails.
    Demo,
    /// List each kind of haptic device and whether it can be opened here: for a vendor SDK the library
    /// found, or each path tried with the loader's message, a missing dependency or symbol
    /// (docs/haptics.md); then the GPU adapters `--backend gpu` can use (docs/gpu.md).
    Devices,
}

#[derive(Clone, Copy, ValueEnum)]
enum Experiment {
    /// Figure 3: a sphere dropped on rigid, deformable and fluid media.
    SphereDrop,
    /// Figure 4: a scripted surgeon presses the muscle and tears the intestine (scenes/surgery.toml).
    Surgery,
}

#[derive(Clone, Copy, ValueEnum)]
enum SurgeryCase {
    /// Press the muscle, move to the intestine, press until it tears, hold while the blood runs out.
    Organ,
    /// A thin needle punctures the muscle: the felt force peaks, then falls.
    Needle,
}

/// `clip`: also render the run into `DIR` (`tactus demo`).
/// `scene`: the scene file to script (default: the case's own, `validate_surgery::scene_path`).
fn surgery(out: PathBuf, case: SurgeryCase, scene: Option<PathBuf>, clip: Option<(PathBuf, tactus::run::RenderOptions)>) -> Result<bool, String> {
    use tactus::validate_surgery as vs;
    let case = match case {
        SurgeryCase::Organ => vs::Case::Organ,
        SurgeryCase::Needle => vs::Case::Needle,
    };
    let path = scene.unwrap_or_else(|| vs::scene_path(case));
    let scene = tactus_scene::load(&path).map_err(|e| e.to_string())?;
    eprintln!("surgery: {}, {:.1} s simulated", path.display(), scene.desc.world.duration);
    let mut bar: Option<RunProgress> = None;
    let dt = scene.desc.world.duration as f64;
    let clip = clip.as_ref().map(|(dir, r)| (dir.as_path(), r));
    let run = vs::simulate(case, &scene, clip, &mut |step, total| {
        bar.get_or_insert_with(|| RunProgress::new(total, dt / total.max(1) as f64, true)).set(step);
    })?;
    if let Some(mut b) = bar {
        b.finish();
    }
    vs::write_outputs(&out, &run)?;
    let ok = validate::print_checks(&vs::checks(&run));
    println!(
        "{} steps in {:.1} s ({:.2} × real time); wrote {} and {}",
        run.steps,
        run.wall_seconds,
        run.rows.last().map_or(0.0, |r| r.time) / run.wall_seconds.max(1e-9),
        out.join("surgery.csv").display(),
        out.join("surgery.png").display()
    );
    Ok(ok)
}

fn sphere_drop(out: PathBuf, spacing: f32) -> Result<bool, String> {
    if !(spacing.is_finite() && (0.005..=0.05).contains(&spacing)) {
        return Err(format!("--spacing must be between 0.005 and 0.05 m, got {spacing}"));
    }
    let p = SphereDrop { spacing, ..SphereDrop::default() };
    let mut traces: Vec<Trace> = Vec::new();
    for medium in MEDIA {
        eprintln!("sphere-drop: {} medium, {:.1} s simulated", medium.name(), p.durations[traces.len()]);
        let mut bar: Option<RunProgress> = None;
        let duration = p.durations[traces.len()];
        let trace = p.simulate(medium, |step, total| {
            bar.get_or_insert_with(|| RunProgress::new(total, duration / total.max(1) as f64, true)).set(step);
        })?;
        if let Some(mut b) = bar {
            b.finish();
        }
        traces.push(trace);
    }
    let traces: [Trace; 3] = traces.try_into().expect("three media");
    validate::write_outputs(&out, &traces)?;
    let checks = validate::checks(&p, &traces);
    let ok = validate::print_checks(&checks);
    println!("wrote {} and {}", out.join("sphere_drop.csv").display(), out.join("sphere_drop.png").display());
    Ok(ok)
}

#[allow(clippy::too_many_arguments)]
fn bench(
    particles: Vec<usize>,
    media: Vec<String>,
    spacing: f32,
    blocks: usize,
    block_seconds: f64,
    json: Option<PathBuf>,
    plot: Option<PathBuf>,
    (mixed, mixed_solver, mixed_dt): (Vec<usize>, String, f32),
    peer: Option<String>,
    (max_density_error, splash, rounds): (Option<f32>, Option<PathBuf>, usize),
) -> Result<bool, String> {
    let pressure = tactus_core::PressureSolver::from_name(mixed_solver.trim())
        .ok_or_else(|| format!("--mixed-solver: unknown solver `{mixed_solver}`; allowed: wcsph, dfsph"))?;
    if !(mixed_dt.is_finite() && mixed_dt > 0.0 && mixed_dt <= 0.01) {
        return Err(format!("--mixed-dt: must be a step in (0, 0.01] s, got {mixed_dt}"));
    }
    let mixed_solver = tactus::bench::MixedSolver { pressure, dt: mixed_dt };
    if peer.as_deref().map(str::trim) == Some("splishsplash") {
        // The fluid cuboid, tactus (WCSPH, DFSPH) beside SPlisHSPlasH's DFSPH (issue 11, peer_splash.rs).
        let error = max_density_error.unwrap_or(tactus_core::DEFAULT_MAX_DENSITY_ERROR);
        if !(error.is_finite() && error > 0.0 && error <= 0.1) {
            return Err(format!("--max-density-error: must be a fraction in (0, 0.1] (0.001 is 0.1%), got {error}"));
        }
        if rounds == 0 {
            return Err("--rounds: must be at least 1".into());
        }
        tactus::peer_splash::compare(&particles, spacing, blocks, block_seconds, error, splash.as_deref(), rounds)?;
        return Ok(true);
    }
    if max_density_error.is_some() || splash.is_some() || rounds != 1 {
        return Err("--max-density-error, --splash and --rounds are options of `--peer splishsplash`".into());
    }
    let peer = match peer.as_deref().map(str::trim) {
        None => false,
        Some("salva") if cfg!(feature = "salva") => true,
        Some("salva") => {
            return Err("tactus was built without the `salva` feature; rebuild with `cargo run --release -p tactus --features salva -- bench --peer salva`".into())
        }
        Some(other) => return Err(format!("--peer: unknown peer `{other}`; allowed: salva, splishsplash")),
    };
    let media: Vec<MatterState> = if media.is_empty() && !mixed.is_empty() {
        Vec::new()
    } else if media.is_empty() {
        MEDIA.to_vec()
    } else {
        media
            .iter()
            .map(|m| match MatterState::from_name(m.trim()) {
                Some(s) if s != MatterState::Static => Ok(s),
                _ => Err(format!("--medium: unknown medium `{m}`; allowed: fluid, deformable, rigid")),
            })
            .collect::<Result<_, _>>()?
    };
    if particles.iter().chain(&mixed).any(|&n| !(100..=2_000_000).contains(&n)) {
        return Err("--particles: each count must be between 100 and 2000000".into());
    }
    if blocks == 0 || !(block_seconds > 0.0 && block_seconds.is_finite()) {
        return Err("--blocks must be ≥ 1 and --block-seconds positive".into());
    }
    let mut results = Vec::new();
    for &m in &media {
        for &n in &particles {
            eprintln!("bench: {} {n}", m.name());
            results.push(tactus::bench::run_case(m, n, spacing, 20, blocks, block_seconds)?);
        }
    }
    for &n in &mixed {
        eprintln!("bench: mixed {n}");
        results.push(tactus::bench::run_mixed_case(n, spacing, mixed_solver, blocks, block_seconds)?);
    }
    tactus::bench::print_table(&results);
    #[cfg_attr(not(feature = "salva"), allow(unused_mut))]
    let mut records = serde_json::to_value(&results).expect("results serialize");
    if peer {
        #[cfg(feature = "salva")]
        {
            let peers = peer_salva(&results, spacing, blocks, block_seconds)?;
            tactus::peer_salva::print_comparison(&results, &peers);
            for (record, p) in records.as_array_mut().expect("an array").iter_mut().zip(&peers) {
                if let Some(p) = p {
                    record["peer"] = serde_json::to_value(p).expect("peer result serializes");
                }
            }
        }
    }
    if let Some(path) = json {
        let text = if peer { serde_json::to_string_pretty(&records) } else { serde_json::to_string_pretty(&results) }.expect("results serialize");
        std::fs::write(&path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    if let Some(path) = plot {
        let colors = [(40, 40, 40), (200, 50, 40), (30, 90, 200)]; // rigid, deformable, fluid (as in sphere_drop.png)
        let series: Vec<tactus::output::plot::Series> = media
            .iter()
            .map(|m| tactus::output::plot::Series {
                label: m.name().into(),
                points: results.iter().filter(|r| r.medium == m.name()).map(|r| (r.particles as f64, r.ms_per_step)).collect(),
                color: colors[MEDIA.iter().position(|x| x == m).unwrap_or(0)],
                dashed: *m == MatterState::Rigid,
            })
            .collect();
        tactus::output::plot::line_plot(&path, "Computation time per step (physics only)", "particles", "ms per step", &series, (1000, 650))?;
    }
    Ok(true)
}

/// The salva runs of `tactus bench --peer salva`, one per tactus case (`None` for rigid, which salva lacks).
#[cfg(feature = "salva")]
fn peer_salva(results: &[tactus::bench::CaseResult], spacing: f32, blocks: usize, block_seconds: f64) -> Result<Vec<Option<tactus::peer_salva::PeerResult>>, String> {
    let mut peers = Vec::new();
    for r in results {
        let m = MatterState::from_name(&r.medium).expect("a medium name");
        if !tactus::peer_salva::supports(m) {
            peers.push(None);
            continue;
        }
        eprintln!("bench: salva {} {}", r.medium, r.particles);
        let p = tactus::peer_salva::run_case(m, r.particles, spacing, 20, blocks, block_seconds)?;
        if p.particles != r.particles || p.boundary_particles != r.static_particles {
            return Err(format!(
                "salva {} case has {} + {} particles, tactus {} + {}",
                r.medium, p.particles, p.boundary_particles, r.particles, r.static_particles
            ));
        }
        peers.push(Some(p));
    }
    Ok(peers)
}

fn view(scene: PathBuf, opts: tactus::view::ViewOptions) -> Result<bool, String> {
    if let Some(s) = opts.exit_after {
        if !(s.is_finite() && s >= 0.0) {
            return Err(format!("--exit-after must be a non-negative number of seconds, got {s}"));
        }
    }
    opts.pacing.check()?;
    let scene = tactus_scene::load(&scene).map_err(|e| e.to_string())?;
    warn_about(&scene);
    open_viewer(scene, &opts)
}

#[cfg(not(feature = "viewer"))]
fn open_viewer(_scene: tactus_scene::Scene, _opts: &tactus::view::ViewOptions) -> Result<bool, String> {
    Err("tactus was built without the `viewer` feature; rebuild with the default features".into())
}

#[cfg(feature = "viewer")]
fn open_viewer(scene: tactus_scene::Scene, opts: &tactus::view::ViewOptions) -> Result<bool, String> {
    tactus::view::limit_software_renderer();
    let r = tactus::view::window::view(scene, opts)?;
    let t = r.totals;
    println!(
        "view: {} frames ({:.1} ms mean) on {}; {} simulation steps, {} haptic ticks, {} resets",
        r.frames, r.mean_frame_ms, r.adapter, t.steps, t.haptic_ticks, t.resets
    );
    if r.window_s > 0.0 {
        println!(
            "view: {:.1} frames/s over {:.1} s; paced to {:.1} fps at render scale {:.2} at the close",
            r.frames as f64 / r.window_s,
            r.window_s,
            r.paced_fps,
            r.render_scale
        );
    }
    if t.running_s > 0.0 {
        println!(
            "view: simulated {:.3} s in {:.3} s of running wall time: real-time factor {:.3}, {:.0} steps/s; the steps took {:.3} s ({:.0}% of it: unpaced {:.2} × real time)",
            t.simulated_s,
            t.running_s,
            t.real_time_factor(),
            t.steps as f64 / t.running_s,
            t.stepping_s,
            100.0 * t.stepping_s / t.running_s,
            t.capacity()
        );
        if let Some(cpu) = t.sim_cpu_s.filter(|&c| c > 0.0) {
            let threads = match t.sim_threads {
                1 => "thread".to_string(),
                n => format!("{n} threads"),
            };
            println!(
                "view: the simulation's {threads} used {cpu:.3} s of CPU: {:.2} × real time a core ({:.3} ms of CPU a step)",
                t.simulated_s / cpu,
                1e3 * cpu / t.steps.max(1) as f64
            );
        }
    }
    if let Some((name, a, b)) = &r.proxy {
        println!(
            "view: proxy \"{name}\" moved {:.4} m, from ({:.4}, {:.4}, {:.4}) to ({:.4}, {:.4}, {:.4}) m",
            (*b - *a).length(),
            a.x,
            a.y,
            a.z,
            b.x,
            b.y,
            b.z
        );
    }
    if let Some(p) = r.screenshot {
        println!("screenshot: {}", p.display());
    }
    Ok(true)
}

fn main() -> ExitCode {
    // Before any thread: no Wayland-probe noise from the Vulkan driver on a machine without a session.
    tactus::runtime_dir::ensure();
    let cli = Cli::parse();
    tactus_scene::limits::set_overrides(tactus_scene::limits::Overrides { max_particles: cli.max_particles, max_steps: cli.max_steps });
    match cli.backend {
        BackendKind::Cpu => tactus::driver::BackendChoice::Cpu.choose(),
        BackendKind::Gpu => tactus::driver::BackendChoice::Gpu.choose(),
    }
    let result = match cli.command {
        Command::Run { scene, duration, out, quiet, device, render, fps, size, camera } => tactus_scene::load(&scene).map_err(|e| e.to_string()).and_then(|mut scene| {
            warn_about(&scene);
            // The step bound is checked at load for the duration that will run.
            if let Some(d) = duration.filter(|d| d.is_finite() && *d >= 0.0) {
                scene.desc.world.duration = d as f32;
            }
            let render = if render {
                Some(tactus::run::RenderOptions { fps, size: tactus::render_cmd::parse_size(&size)?, camera })
            } else {
                None
            };
            let backend = tactus::driver::BackendChoice::chosen();
            let report = run_scene(&scene, &RunOptions { duration, out: out.clone(), progress: !quiet, device, render, backend })?;
            println!(
                "{} steps in {:.2} s ({:.0} steps/s), {} frames; outputs in {}",
                report.steps,
                report.wall_seconds,
                report.steps as f64 / report.wall_seconds.max(1e-9),
                report.frames,
                out.display()
            );
            for line in report.haptics.iter().flat_map(|h| h.summary_lines()) {
                println!("{line}");
            }
            if let Some(a) = &report.readback_age {
                let latency = report.readback_latency.map_or(String::new(), |l| format!("; read-back latency {:.2} ms mean, {:.2} ms max", l.mean_ms, l.max_ms));
                println!(
                    "pipelined GPU steps: {:.2} steps per submission; the haptic loop's proxy state was {:.2} steps old on average, at most {}{latency}",
                    a.mean_steps_per_submission, a.mean_steps, a.max_steps
                );
            }
            Ok(true)
        }),
        Command::Validate { experiment: Experiment::SphereDrop, out, spacing, .. } => sphere_drop(out, spacing),
        Command::Validate { experiment: Experiment::Surgery, out, case, scene, .. } => surgery(out, case, scene, None),
        Command::Bench { render: true, .. } => {
            tactus::render_cmd::bench_render_command(30_000, (1280, 720), 10).map(|line| {
                println!("{line}");
                true
            })
        }
        Command::Render { scene, out, duration, fps, size, camera, particles, walls, scale } => {
            let style = tactus::render_cmd::RenderStyle { particles, walls, scale };
            tactus::render_cmd::render_command(&scene, &out, duration, fps, size, camera, &style).map(|()| true)
        }
        Command::Bench { particles, medium, spacing, blocks, block_seconds, json, plot, mixed, mixed_solver, mixed_dt, peer, max_density_error, splash, rounds, render: false } => {
            bench(particles, medium, spacing, blocks, block_seconds, json, plot, (mixed, mixed_solver, mixed_dt), peer, (max_density_error, splash, rounds))
        }
        Command::View { scene, device, proxy, size, camera, paused, exit_after, screenshot, render_scale, min_render_scale, max_fps, min_fps, walls } => {
            let d = tactus::view::pacing::PacingLimits::default();
            let pacing = tactus::view::pacing::PacingLimits {
                max_fps,
                min_fps: min_fps.unwrap_or(d.min_fps.min(max_fps)),
                max_scale: render_scale,
                min_scale: min_render_scale.unwrap_or(d.min_scale.min(render_scale)),
            };
            view(scene, tactus::view::ViewOptions { device, proxy, size, camera, paused, exit_after, screenshot, pacing, walls })
        }
        Command::Devices => {
            print!("{}", tactus_haptics::devices::format(&tactus_haptics::devices::list()));
            print!("{}", gpu_adapters(&tactus_gpu::adapters()));
            Ok(true)
        }
        Command::Demo => {
            let out = PathBuf::from("out");
            let r = sphere_drop(out.clone(), 0.02);
            if r.is_ok() {
                println!("demo: the force curves are in {}", out.join("sphere_drop.png").display());
            }
            // Figure 4 after it, with a short clip; the exit status is non-zero when a check of either fails.
            // From the front, low above the tray floor, looking at the intestine by the tray's near wall and
            // at the mouth of the gap between the ledges, where the blood runs out.
            let camera = Some("0.04,0.13,0.20,0.0,0.015,-0.08,45".to_string());
            let clip = (out.join("surgery_render"), tactus::run::RenderOptions { fps: 10.0, size: (640, 360), camera });
            let surgery = surgery(out.clone(), SurgeryCase::Organ, None, Some(clip)).or_else(|e| {
                eprintln!("surgery: no clip ({e}); running it without one");
                surgery(out.clone(), SurgeryCase::Organ, None, None)
            });
            let surgery_ok = match surgery {
                Ok(true) => {
                    println!("demo: the surgery case passes; clip in {}", out.join("surgery_render").display());
                    true
                }
                Ok(false) => {
                    println!("demo: the surgery case fails some checks (docs/validation.md); clip in {}", out.join("surgery_render").display());
                    false
                }
                Err(e) => {
                    eprintln!("demo: the surgery case did not run: {e}");
                    false
                }
            };
            r.map(|ok| ok && surgery_ok)
        }
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => {
            eprintln!("some checks failed");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("error: {e}");
            // 128 + the signal's number after SIGINT/SIGTERM/SIGHUP, 101 after a panic, else 1.
            ExitCode::from(tactus::run::failure_exit_code())
        }
    }
}
