//! `tactus bench --peer splishsplash`: the Figure 2 fluid cuboid run by tactus (weakly compressible and
//! DFSPH, `world.solver.pressure = "dfsph"`) and by SPlisHSPlasH's DFSPH (`splash`, from
//! `pip install pysplishsplash`), side by side: steps/s and real-time factor.
//!
//! What is matched: the fluid block (the cuboid of `bench::scene`: 0.5 m square base, height from the
//! particle count, on a lattice of the same spacing: SPlisHSPlasH's particle radius is spacing/2), the
//! tank (a wall box one spacing larger than the block on the sides and below, as SPlisHSPlasH samples
//! blocks with a one-spacing gap to their walls: it then has one particle fewer per axis), the
//! gravity, the rest density, the viscosity (its `Standard` method with tactus's kinematic viscosity
//! μ/ρ0) and the maximum density error (`maxError`, in percent; divergence `maxErrorV` the same) of
//! tactus's DFSPH; tactus's weakly compressible case takes its speed of sound from that error and reports
//! the average error it reached ([`wcsph_scene`], [`average_density_error`]). SPlisHSPlasH keeps its own CFL-adaptive time step (CFL 0.5, at most 5 ms); its real-time
//! factor is simulated time over the wall time of its steps (its own timing summary), and tactus's is
//! its fixed dt times steps/s.
//!
//! `splash` runs headless (`--no-gui --stopAt T`) with absolute scene paths; it needs the system GL
//! libraries preloaded (`libGLdispatch.so.0`, `libOpenGL.so.0`, `libGLX.so.0`), which this module puts in
//! `LD_PRELOAD` when it finds them.

use std::path::{Path, PathBuf};
use std::process::Command;

use tactus_core::{MatterState, PressureSolver};

use crate::bench::{self, CaseResult};

/// How to get `splash` when it is missing.
pub const HOW_TO_GET: &str = "SPlisHSPlasH's `splash` was not found: install it with `python3 -m venv .venv && .venv/bin/pip install \
     pysplishsplash` (it provides `.venv/bin/splash`), then pass `--splash PATH` or put it on PATH; it needs the system GL \
     libraries (libGLdispatch.so.0, libOpenGL.so.0, libGLX.so.0: `apt-get install libopengl0 libglx0 libgldispatch0`), which \
     tactus preloads";

/// Simulated seconds of each SPlisHSPlasH run.
pub const SPLASH_SECONDS: f64 = 1.0;

/// One SPlisHSPlasH run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SplashResult {
    pub particles: usize,
    pub simulated_s: f64,
    pub wall_s: f64,
    pub steps: u64,
    pub steps_per_second: f64,
    pub mean_dt_s: f64,
    pub real_time_factor: f64,
}

/// The `splash` executable: `explicit`, else `.venv/bin/splash`, else `splash` on PATH.
pub fn find_splash(explicit: Option<&Path>) -> Option<PathBuf> {
    if let Some(p) = explicit {
        return p.is_file().then(|| p.to_path_buf());
    }
    let venv = PathBuf::from(".venv/bin/splash");
    if venv.is_file() {
        return Some(venv);
    }
    std::env::var_os("PATH").and_then(|paths| std::env::split_paths(&paths).map(|d| d.join("splash")).find(|p| p.is_file()))
}

/// The weakly compressible case's speed of sound over the hydrostatic estimate sqrt(|g| H / (2E)) (below):
/// the settled column keeps a swing of about ±0.1 of its compression; measured on the 20k cuboid over
/// SPlisHSPlasH's simulated second, 1.1 holds the average error at 0.925% for E = 1% (19.5 m/s) and 0.0858% for
/// E = 0.1% (61.6 m/s) (docs/physics.md, "The weakly compressible bench case at a density error").
pub const WCSPH_SOUND_MARGIN: f32 = 1.1;

/// The weakly compressible case's Courant number on the speed of sound (`world.solver.cfl`; the default is
/// 0.4): the largest a scene may set (`tactus_core::MAX_CFL`), 82% of the leapfrog's acoustic stability bound
/// 1.83 (`Kernel::acoustic_cfl_limit`; the cuboid steps 1,000 steps at 1.8 and diverges at 1.9). Measured
/// with the error unchanged over SPlisHSPlasH's simulated second: 0.919% at 1% (0.922% with cfl 1.0),
/// 0.0858% at 0.1% (0.0859%), and the dam break runs its 2 s (docs/physics.md, *Time step*).
pub const WCSPH_CFL: f32 = tactus_core::MAX_CFL;

/// The weakly compressible case's settled start (`world.settle`, s): without it the column, sampled at
/// rest density, falls into its compression and swings to twice it (2.69% against 1.4% at 15 m/s).
pub const WCSPH_SETTLE: f32 = 0.3;

/// The Figure 2 cuboid for the weakly compressible solver at the density error E = `max_density_error`
/// DFSPH is held to: a fluid of height H at rest under gravity g compresses by g·depth/c² with the linear
/// equation of state (B = ρ0 c²), g H / (2 c²) on average, so c = [`WCSPH_SOUND_MARGIN`] · sqrt(|g| H / (2E)),
/// with [`WCSPH_CFL`], a settled start [`WCSPH_SETTLE`] and no δ-SPH: its diffused part d moves density out
/// of the bulk towards the free surface, and the summation's density (the particles' volumes) then
/// compresses by −d more than the equation of state says (at 70 m/s: 0.41% against 0.064% for ρ0 s, growing).
/// The error reached is measured by the bench ([`average_density_error`]), not assumed.
pub fn wcsph_scene(particles: usize, spacing: f32, max_density_error: f32) -> tactus_core::SceneDesc {
    let mut d = bench::scene(MatterState::Fluid, particles, spacing);
    let height = match d.bodies.iter().find(|b| b.state == MatterState::Fluid).map(|b| &b.shape) {
        Some(tactus_core::Shape::Box { half_extents }) => 2.0 * half_extents.y,
        _ => unreachable!("the bench's fluid is a box"),
    };
    let g = d.world.gravity.length();
    d.world.solver.speed_of_sound = Some(WCSPH_SOUND_MARGIN * (g * height / (2.0 * max_density_error)).sqrt());
    d.world.solver.cfl = WCSPH_CFL;
    d.world.solver.density_diffusion = 0.0;
    d.world.settle = Some(tactus_core::SettleDesc { duration: WCSPH_SETTLE });
    d
}

/// The fluid's average density error ⟨max(δ_i/δ0 − 1, 0)⟩ (the summation's number density δ_i, as DFSPH's
/// bound and SPlisHSPlasH's `maxError` average it) and its largest δ_i/δ0 − 1. The summation's, not the
/// δ-SPH ratio s_i: the particle's volume is 1/δ_i (the two are the same without δ-SPH).
pub fn average_density_error(model: &tactus_core::Model, state: &tactus_core::State) -> (f64, f32) {
    let (p, inv_d0) = (model.particles(), 1.0 / model.solver().rest_number_density);
    let (mut sum, mut n, mut largest) = (0.0f64, 0usize, f32::MIN);
    for (&d, _) in state.number_density.iter().zip(p.state).filter(|(_, &k)| k == MatterState::Fluid) {
        let e = d * inv_d0 - 1.0;
        sum += e.max(0.0) as f64;
        largest = largest.max(e);
        n += 1;
    }
    (sum / n.max(1) as f64, largest)
}

/// The SPlisHSPlasH scene (JSON) of the Figure 2 fluid cuboid of about `particles` particles.
pub fn scene_json(particles: usize, spacing: f32, max_density_error: f32, stop_at: f64, box_obj: &Path) -> String {
    let desc = bench::scene(MatterState::Fluid, particles, spacing);
    let tank = &desc.bodies[0];
    let fluid = &desc.bodies[1];
    let tactus_core::Shape::Box { half_extents: h } = fluid.shape else { unreachable!("the bench fluid is a box") };
    let (lo, hi) = (fluid.position - h, fluid.position + h);
    let tactus_core::Shape::Box { half_extents: outer } = tank.shape else { unreachable!("the bench tank is a box") };
    // The wall box: SPlisHSPlasH samples a fluid block with a one-spacing gap to its walls (a block
    // touching them, as tactus's lattice does its tank, starts with particles inside the boundary and
    // dt collapses to 0.15 ms), so its box is the block grown by one spacing on the sides and below, up
    // to the top of tactus's tank (open_tank: 3 wall layers, floor at y = 0).
    let top = 2.0 * outer.y - 3.0 * spacing;
    let (blo, bhi) = (lo - glam::Vec3::splat(spacing), glam::Vec3::new(hi.x + spacing, top, hi.z + spacing));
    let inner = bhi - blo;
    let centre = 0.5 * (blo + bhi);
    let nu = fluid.material.viscosity / fluid.material.density;
    let g = desc.world.gravity;
    let percent = max_density_error * 100.0;
    format!(
        r#"{{
  "Configuration": {{
    "particleRadius": {r},
    "simulationMethod": 4,
    "gravitation": [{gx}, {gy}, {gz}],
    "timeStepSize": 0.001,
    "cflMethod": 1,
    "cflFactor": 0.5,
    "cflMaxTimeStepSize": 0.005,
    "boundaryHandlingMethod": 2,
    "stopAt": {stop_at},
    "enablePartioExport": false,
    "enableVTKExport": false,
    "DFSPH": {{
      "minIterations": 2,
      "maxIterations": 100,
      "maxError": {percent},
      "maxIterationsV": 100,
      "maxErrorV": {percent},
      "enableDivergenceSolver": true
    }}
  }},
  "Materials": [{{ "id": "Fluid", "density0": {rho}, "viscosityMethod": 1, "Standard viscosity": {{ "viscosity": {nu} }} }}],
  "RigidBodies": [{{
    "geometryFile": "{obj}",
    "translation": [{cx}, {cy}, {cz}],
    "rotationAxis": [1, 0, 0],
    "rotationAngle": 0,
    "scale": [{sx}, {sy}, {sz}],
    "isDynamic": false,
    "isWall": true,
    "mapInvert": true,
    "mapThickness": 0.0,
    "mapResolution": [30, 30, 30]
  }}],
  "FluidBlocks": [{{
    "denseMode": 0,
    "start": [{lx}, {ly}, {lz}],
    "end": [{ux}, {uy}, {uz}],
    "translation": [0, 0, 0],
    "scale": [1, 1, 1]
  }}]
}}
"#,
        r = 0.5 * spacing,
        rho = fluid.material.density,
        gx = g.x,
        gy = g.y,
        gz = g.z,
        obj = box_obj.display(),
        cx = centre.x,
        cy = centre.y,
        cz = centre.z,
        sx = inner.x,
        sy = inner.y,
        sz = inner.z,
        lx = lo.x,
        ly = lo.y,
        lz = lo.z,
        ux = hi.x,
        uy = hi.y,
        uz = hi.z,
    )
}

/// A unit box (−0.5..0.5) as OBJ, SPlisHSPlasH's wall geometry scaled to the tank.
const UNIT_BOX_OBJ: &str = "v -0.5 -0.5 -0.5\nv 0.5 -0.5 -0.5\nv 0.5 0.5 -0.5\nv -0.5 0.5 -0.5\nv -0.5 -0.5 0.5\nv 0.5 -0.5 0.5\nv 0.5 0.5 0.5\nv -0.5 0.5 0.5\n\
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 4 7 3\nf 4 8 7\nf 1 5 8\nf 1 8 4\nf 2 3 7\nf 2 7 6\n";

/// The system GL libraries `splash` needs preloaded, those found.
fn gl_preload() -> String {
    let dirs = ["/usr/lib/x86_64-linux-gnu", "/usr/lib64", "/usr/lib", "/usr/lib/aarch64-linux-gnu"];
    let libs = ["libGLdispatch.so.0", "libOpenGL.so.0", "libGLX.so.0"];
    libs.iter().filter_map(|l| dirs.iter().map(|d| Path::new(d).join(l)).find(|p| p.is_file())).map(|p| p.display().to_string()).collect::<Vec<_>>().join(":")
}

/// Run `splash` on the cuboid of about `particles` particles for `seconds` of simulated time, and read
/// its own timing summary: the particle count, the wall time of its steps ("Time sum: SimStep", which
/// leaves out loading and start-up), their mean ("Average time: SimStep": the step count is their ratio)
/// and the simulated time ("Total number: Time step size").
pub fn run_splash(splash: &Path, particles: usize, spacing: f32, max_density_error: f32, seconds: f64, dir: &Path) -> Result<SplashResult, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let dir = std::fs::canonicalize(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    // SPlisHSPlasH's own unit box where the package has it (next to `splash`), else one written here.
    let bundled = std::fs::canonicalize(splash).ok().and_then(|p| p.parent().map(|d| d.join("data/models/UnitBox.obj"))).filter(|p| p.is_file());
    let obj = match bundled {
        Some(p) => p,
        None => {
            let obj = dir.join("UnitBox.obj");
            std::fs::write(&obj, UNIT_BOX_OBJ).map_err(|e| format!("{}: {e}", obj.display()))?;
            obj
        }
    };
    let scene = dir.join(format!("cuboid_{particles}.json"));
    std::fs::write(&scene, scene_json(particles, spacing, max_density_error, seconds, &obj)).map_err(|e| format!("{}: {e}", scene.display()))?;
    let out = Command::new(splash)
        .args(["--no-gui", "--stopAt", &seconds.to_string(), "--output-dir"])
        .arg(dir.join("out"))
        .arg(&scene)
        .env("LD_PRELOAD", gl_preload())
        .output()
        .map_err(|e| format!("could not run {}: {e}. {HOW_TO_GET}", splash.display()))?;
    let log = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    if !out.status.success() {
        return Err(format!("{} failed ({}):\n{}", splash.display(), out.status, last_lines(&log, 15)));
    }
    let read = |key: &str| parse_number_after(&log, key).ok_or_else(|| format!("could not read `{key}` from splash's log:\n{}", last_lines(&log, 30)));
    let count = read("Number of fluid particles:")? as usize;
    let (sum_ms, mean_ms, simulated) = (read("Time sum: SimStep:")?, read("Average time: SimStep:")?, read("Total number: Time step size:")?);
    let steps = (sum_ms / mean_ms).round() as u64;
    let wall = sum_ms * 1e-3;
    Ok(SplashResult {
        particles: count,
        simulated_s: simulated,
        wall_s: wall,
        steps,
        steps_per_second: steps as f64 / wall,
        mean_dt_s: simulated / steps.max(1) as f64,
        real_time_factor: simulated / wall,
    })
}

fn last_lines(s: &str, n: usize) -> String {
    let v: Vec<&str> = s.lines().collect();
    v[v.len().saturating_sub(n)..].join("\n")
}

/// The first number after `key` in `log`.
fn parse_number_after(log: &str, key: &str) -> Option<f64> {
    let at = log.find(key)? + key.len();
    log[at..].split_whitespace().next()?.trim_matches(|c: char| !c.is_ascii_digit() && c != '.').parse().ok()
}

/// `tactus bench --peer splishsplash`: for each count, `rounds` times in turn, tactus's fluid cuboid with
/// the weakly compressible solver and with DFSPH (at its largest stable step), then SPlisHSPlasH's; a
/// table, and with several rounds the median ratios.
pub fn compare(counts: &[usize], spacing: f32, blocks: usize, block_seconds: f64, max_density_error: f32, splash: Option<&Path>, rounds: usize) -> Result<(), String> {
    let splash = find_splash(splash);
    let mut rows: Vec<(CaseResult, CaseResult, Option<SplashResult>, tactus_core::DfsphReport, String)> = Vec::new();
    for n in counts.iter().flat_map(|&n| std::iter::repeat_n(n, rounds.max(1))) {
        let wc_desc = wcsph_scene(n, spacing, max_density_error);
        let c = wc_desc.world.solver.speed_of_sound.unwrap_or_default();
        eprintln!("bench: fluid {n} (wcsph, speed of sound {c:.1} m/s for {:.3}%, cfl {WCSPH_CFL}, no δ-SPH, settled {WCSPH_SETTLE} s)", max_density_error * 100.0);
        let mut wc_error = (0.0, 0.0);
        let wc = crate::run::in_pool(|| {
            bench::run_scene_case_with("fluid-wcsph", || wc_desc, 20, blocks, block_seconds, &mut |m, s| wc_error = average_density_error(m, s))
        })?;
        let wc_note = format!(
            "c {c:.1} m/s, cfl {WCSPH_CFL}, no δ-SPH, settled {WCSPH_SETTLE} s: at the end an average density error of {:.3}% (bound {:.3}%), largest {:.3}%",
            wc_error.0 * 100.0,
            max_density_error * 100.0,
            wc_error.1 * 100.0
        );
        eprintln!("bench: fluid {n} (dfsph, max density error {:.3}%)", max_density_error * 100.0);
        let mut report = tactus_core::DfsphReport::default();
        let df = crate::run::in_pool(|| {
            bench::run_scene_case_with(
                "fluid-dfsph",
                || {
                    let mut d = bench::scene(MatterState::Fluid, n, spacing);
                    d.world.solver.pressure = PressureSolver::Dfsph;
                    d.world.solver.max_density_error = max_density_error;
                    d
                },
                20,
                blocks,
                block_seconds,
                &mut |_, s| report = s.dfsph.report,
            )
        })?;
        let sp = match &splash {
            Some(p) => {
                eprintln!("bench: SPlisHSPlasH {n} ({})", p.display());
                Some(run_splash(p, n, spacing, max_density_error, SPLASH_SECONDS, &std::env::temp_dir().join("tactus-splash"))?)
            }
            None => None,
        };
        rows.push((wc, df, sp, report, wc_note));
    }
    println!("{:<14} {:>9} {:>9} {:>9} {:>7}  {}", "engine", "particles", "steps/s", "dt ms", "RTF", "notes");
    for (wc, df, sp, report, wc_note) in &rows {
        for (name, r) in [("tactus wcsph", wc), ("tactus dfsph", df)] {
            let note = if name == "tactus dfsph" { report.to_string() } else { wc_note.clone() };
            println!("{:<14} {:>9} {:>9.1} {:>9.3} {:>7.3}  {note}", name, r.particles, r.steps_per_second, r.dt_s * 1e3, r.real_time_factor);
        }
        match sp {
            Some(s) => println!(
                "{:<14} {:>9} {:>9.1} {:>9.3} {:>7.3}  adaptive dt (mean), {:.2} s simulated in {:.2} s wall",
                "SPlisHSPlasH", s.particles, s.steps_per_second, s.mean_dt_s * 1e3, s.real_time_factor, s.simulated_s, s.wall_s
            ),
            None => println!("{:<14} {HOW_TO_GET}", "SPlisHSPlasH"),
        }
        if let Some(s) = sp {
            println!("  real-time factor, tactus dfsph over SPlisHSPlasH: {:.2}, tactus wcsph over SPlisHSPlasH: {:.2}", df.real_time_factor / s.real_time_factor, wc.real_time_factor / s.real_time_factor);
        }
    }
    if rounds > 1 {
        for chunk in rows.chunks(rounds) {
            let ratios = |f: fn(&CaseResult, &CaseResult) -> f64| -> Vec<f64> {
                chunk.iter().filter_map(|(wc, df, sp, ..)| sp.as_ref().map(|s| f(wc, df) / s.real_time_factor)).collect()
            };
            let (df, wc) = (ratios(|_, df| df.real_time_factor), ratios(|wc, _| wc.real_time_factor));
            if let (Some(d), Some(w)) = (median_and_range(&df), median_and_range(&wc)) {
                println!(
                    "  {} particles, {} rounds: median real-time factor over SPlisHSPlasH, tactus dfsph {:.2} ({:.2}-{:.2}), tactus wcsph {:.2} ({:.2}-{:.2})",
                    chunk[0].0.particles, chunk.len(), d.0, d.1, d.2, w.0, w.1, w.2
                );
            }
        }
    }
    Ok(())
}

/// (median, least, largest) of the finite values of `v`, the median as the bench's blocks take it
/// ([`bench::median`]: the upper middle for an even count); `None` when there is none.
pub fn median_and_range(v: &[f64]) -> Option<(f64, f64, f64)> {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return None;
    }
    let median = bench::median(&mut s);
    Some((median, s[0], s[s.len() - 1]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_json_matches_the_bench_cuboid() {
        let j = scene_json(20_000, 0.02, 0.001, 1.0, Path::new("/tmp/UnitBox.obj"));
        let v: serde_json::Value = serde_json::from_str(&j).expect("valid JSON");
        let c = &v["Configuration"];
        assert_eq!(c["particleRadius"].as_f64().unwrap() as f32, 0.01);
        assert_eq!(c["simulationMethod"], 4, "DFSPH");
        assert!((c["DFSPH"]["maxError"].as_f64().unwrap() - 0.1).abs() < 1e-6, "0.1% in percent");
        let (s, e) = (&v["FluidBlocks"][0]["start"], &v["FluidBlocks"][0]["end"]);
        let size: Vec<f64> = (0..3).map(|k| e[k].as_f64().unwrap() - s[k].as_f64().unwrap()).collect();
        // 0.5 m square base, 32 layers of 2 cm for 20,000 particles (625 per layer).
        assert!((size[0] - 0.5).abs() < 1e-5 && (size[2] - 0.5).abs() < 1e-5 && (size[1] - 0.64).abs() < 1e-5, "{size:?}");
        assert_eq!(v["RigidBodies"][0]["isWall"], true);
    }

    /// The bench's weakly compressible cuboid at E = 0.1% (5,000 particles: 8 layers, 0.16 m) holds its
    /// average density error under E over 0.2 s after its settled start, measured from the state; the old
    /// case (15 m/s whatever E, δ-SPH, no settling) reaches 0.55% here (0.19% for the δ-SPH ratio ρ0 s).
    #[test]
    fn weakly_compressible_case_holds_the_density_error_it_is_compared_at() {
        let e = 0.001;
        let (model, mut state) = tactus_core::build(&wcsph_scene(5_000, 0.02, e)).expect("the cuboid builds");
        let steps = (0.2 / model.solver().dt as f64).round() as u64;
        let mut worst = 0.0f64;
        for _ in 0..steps {
            tactus_core::step(&model, &mut state, &tactus_core::Inputs::default()).expect("the cuboid steps");
            worst = worst.max(average_density_error(&model, &state).0);
        }
        assert!(worst <= e as f64, "average density error {:.4}% over the bound {:.4}%", worst * 100.0, e * 100.0);
        // Not far below it either: the speed of sound is what E needs, not more (the estimate's
        // 1/1.1² = 0.83 of E, less the top layer's truncated kernel).
        assert!(worst >= 0.5 * e as f64, "average density error {:.4}%: the speed of sound is higher than E needs", worst * 100.0);
    }

    #[test]
    fn median_of_the_rounds_ratios() {
        assert_eq!(median_and_range(&[2.4, 3.46, 2.0]), Some((2.4, 2.0, 3.46)));
        assert_eq!(median_and_range(&[2.0, 3.0, 2.5, 2.25]), Some((2.5, 2.0, 3.0)), "the upper middle, as bench::median");
        assert_eq!(median_and_range(&[f64::NAN, 1.5]), Some((1.5, 1.5, 1.5)), "a ratio that is not finite is left out");
        assert_eq!(median_and_range(&[]), None);
    }

    #[test]
    fn splash_timing_lines_are_read() {
        let log = "Number of fluid particles: 17856\nAverage time: SimStep: 130.967 ms\nTime sum: SimStep: 47017.3 ms\nTotal number: Time step size: 0.0494175\n";
        assert_eq!(parse_number_after(log, "Number of fluid particles:"), Some(17856.0));
        assert_eq!(parse_number_after(log, "Average time: SimStep:"), Some(130.967));
        assert_eq!(parse_number_after(log, "Total number: Time step size:"), Some(0.0494175));
    }
}
