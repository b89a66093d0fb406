//! `tactus`: multistate haptic rendering engine, command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use tactus::output::progress::RunProgress;
use tactus::run::{run_scene, RunOptions};
use tactus::validate::{self, SphereDrop, Trace, MEDIA};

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
