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
    },
    /// The main job on defaults: the sphere-drop experiment of Figure 3 into ./out/.
    Demo,
}

#[derive(Clone, Copy, ValueEnum)]
enum Experiment {
    /// Figure 3: a sphere dropped on rigid, deformable and fluid media.
    SphereDrop,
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
        let trace = p.simulate(medium, |step, total| {
            bar.get_or_insert_with(|| RunProgress::new(total, 0.0, true)).set(step);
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

fn bench(
    particles: Vec<usize>,
    media: Vec<String>,
    spacing: f32,
    blocks: usize,
    block_seconds: f64,
    json: Option<PathBuf>,
    plot: Option<PathBuf>,
) -> Result<bool, String> {
    let media: Vec<MatterState> = if media.is_empty() {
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
    if particles.iter().any(|&n| !(100..=2_000_000).contains(&n)) {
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
    tactus::bench::print_table(&results);
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&results).expect("results serialize");
        std::fs::write(&path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    if let Some(path) = plot {
        let colors = [(30, 90, 200), (200, 50, 40), (40, 40, 40)];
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run { scene, duration, out, quiet } => tactus_scene::load(&scene).map_err(|e| e.to_string()).and_then(|scene| {
            let report = run_scene(&scene, &RunOptions { duration, out: out.clone(), progress: !quiet })?;
            println!(
                "{} steps in {:.2} s ({:.0} steps/s), {} frames; outputs in {}",
                report.steps,
                report.wall_seconds,
                report.steps as f64 / report.wall_seconds.max(1e-9),
                report.frames,
                out.display()
            );
            Ok(true)
        }),
        Command::Validate { experiment: Experiment::SphereDrop, out, spacing } => sphere_drop(out, spacing),
        Command::Bench { particles, medium, spacing, blocks, block_seconds, json, plot } => {
            bench(particles, medium, spacing, blocks, block_seconds, json, plot)
        }
        Command::Demo => {
            let out = PathBuf::from("out");
            let r = sphere_drop(out.clone(), 0.02);
            if r.is_ok() {
                println!("demo done: the force curves are in {}", out.join("sphere_drop.png").display());
            }
            r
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
            ExitCode::FAILURE
        }
    }
}
