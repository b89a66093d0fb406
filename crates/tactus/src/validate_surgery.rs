//! `tactus validate surgery`: the paper's Figure 4 scripted. A keyframed simulated user (the `sim` device
//! in lockstep, through the virtual coupling and the safety chain, as `tactus run` drives
//! scenes/haptic-probe.toml) presses the muscle, moves to the intestine, presses until its wall tears, and
//! holds while the blood runs out. Writes `surgery.csv` (one row per step) and `surgery.png`, and checks
//! what a surgeon would feel and see (docs/validation.md, "Surgery").

use std::path::{Path, PathBuf};

use glam::Vec3;
use tactus_core::{Model, State};
use tactus_haptics::{DeviceSpec, HapticReport};

use crate::driver::schedule::step_count;
use crate::driver::{from_fn, make_backend, BackendChoice, Driver, DriverOptions, EachStep};
use crate::output::csv::CsvWriter;
use crate::output::plot::{stacked_plot, Panel, Series, Shade};
use crate::validate::Check;

/// The header of `surgery.csv`.
pub const CSV_HEADER: [&str; 7] =
    ["time_s", "probe_x_m", "probe_y_m", "probe_z_m", "felt_force_n", "broken_bonds", "blood_outside_fraction"];

/// Which scripted case.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Case {
    /// Figure 4: press the muscle, tear the intestine, the blood runs out (`scenes/surgery.toml`).
    Organ,
    /// Beyond the paper: a thin needle punctures a muscle (`scenes/surgery-needle.toml`).
    Needle,
}

/// The scene of a case: `scenes/<name>` from the working directory, else from the source tree.
pub fn scene_path(case: Case) -> PathBuf {
    let name = match case {
        Case::Organ => "surgery.toml",
        Case::Needle => "surgery-needle.toml",
    };
    let here = Path::new("scenes").join(name);
    if here.exists() {
        return here;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes").join(name)
}

/// One step of the scripted run.
#[derive(Clone, Copy, Debug, Default)]
pub struct Row {
    pub time: f64,
    pub probe: glam::DVec3,
    pub felt_force: f64,
    pub broken_bonds: u64,
    pub blood_outside: f64,
}

/// A phase of the script: a name and its time span (from the scene's keyframes).
#[derive(Clone, Debug)]
pub struct Phase {
    pub name: &'static str,
    pub start: f64,
    pub end: f64,
}

/// What a scripted run gives.
pub struct SurgeryRun {
    pub case: Case,
    pub rows: Vec<Row>,
    pub phases: Vec<Phase>,
    pub haptics: HapticReport,
    /// Why the run stopped early (divergence), if it did.
    pub error: Option<String>,
    /// The muscle's top surface at rest, m.
    pub muscle_top: f64,
    /// How far the probe reaches below its centre of mass, m.
    pub probe_reach: f64,
    pub wall_seconds: f64,
    pub steps: u64,
}

/// Which blood particles are outside the intestine's cavity.
///
/// Each blood particle is carried back into the intestine's rest shape through its nearest wall particle j:
/// x⁰ ≈ x⁰_j + R_jᵀ (x − x_j), with R_j that particle's corotation. It is outside when x⁰ lies farther from
/// every rest position of the blood than the middle of the wall does: the median, over the wall's particles
/// at rest, of their distance to the nearest blood particle at rest.
pub struct Cavity {
    wall: std::ops::Range<usize>,
    blood: std::ops::Range<usize>,
    lumen: Vec<Vec3>,
    limit2: f32,
    /// The last value of [`Cavity::sampled`] and the simulated time it is due again.
    last: f64,
    next: f64,
}

/// [`Cavity::sampled`] evaluates the cavity every this many seconds of simulated time (5 ms: blood moves
/// under a millimetre in that time; the test is O(blood × wall) and dominated the run when evaluated at
/// every step of a cavity of several hundred particles).
pub const CAVITY_INTERVAL_S: f64 = 0.005;

impl Cavity {
    pub fn new(model: &Model, wall: usize, blood: usize) -> Self {
        let blood = model.bodies()[blood].particles.clone();
        let lumen = model.particles().rest_position[blood.clone()].to_vec();
        let wall = model.bodies()[wall].particles.clone();
        let mut depth: Vec<f32> = model.particles().rest_position[wall.clone()]
            .iter()
            .map(|&x| lumen.iter().map(|&p| (p - x).length_squared()).fold(f32::MAX, f32::min))
            .collect();
        depth.sort_by(f32::total_cmp);
        let limit2 = depth.get(depth.len() / 2).copied().unwrap_or(0.0);
        Self { wall, blood, lumen, limit2, last: 0.0, next: f64::NEG_INFINITY }
    }

    /// [`Cavity::outside_fraction`], evaluated at most every [`CAVITY_INTERVAL_S`] of simulated time
    /// (the value is held in between).
    pub fn sampled(&mut self, model: &Model, state: &State) -> f64 {
        if state.time >= self.next {
            self.last = self.outside_fraction(model, state);
            self.next = state.time + CAVITY_INTERVAL_S;
        }
        self.last
    }

    /// Fraction of the blood particles outside the cavity.
    pub fn outside_fraction(&self, model: &Model, state: &State) -> f64 {
        let outside = self
            .blood
            .clone()
            .filter(|&i| {
                let x = state.position[i];
                let j = self
                    .wall
                    .clone()
                    .min_by(|&a, &b| (state.position[a] - x).length_squared().total_cmp(&(state.position[b] - x).length_squared()))
                    .expect("the intestine has particles");
                let x0 = model.particles().rest_position[j] + state.rotation[j].inverse() * (x - state.position[j]);
                self.lumen.iter().all(|&p| (p - x0).length_squared() > self.limit2)
            })
            .count();
        outside as f64 / self.blood.len().max(1) as f64
    }
}

fn body(model: &Model, name: &str) -> Result<usize, String> {
    model.body_index(name).ok_or_else(|| format!("the surgery scene has no body \"{name}\""))
}

/// Run the scripted case of `scene` (its keyframes drive the simulated user).
///
/// `clip`: also render the run into `(DIR, options)` as `tactus run --render` does (frames and a preview,
/// `render_cmd::FrameRecorder`); `tactus demo` uses it.
pub fn simulate(
    case: Case,
    scene: &tactus_scene::Scene,
    clip: Option<(&Path, &crate::run::RenderOptions)>,
    on_step: &mut (dyn FnMut(u64, u64) + Send),
) -> Result<SurgeryRun, String> {
    let desc = scene.haptics.as_ref().ok_or("the surgery scene has no [haptics] table")?;
    let keys: Vec<f64> = desc_keyframe_times(desc);
    let phases = match case {
        Case::Organ if keys.len() == 7 => vec![
            Phase { name: "press the muscle", start: keys[1], end: keys[2] },
            Phase { name: "move to the intestine", start: keys[2], end: keys[4] },
            Phase { name: "press the intestine", start: keys[4], end: keys[5] },
            Phase { name: "hold: blood runs out", start: keys[5], end: keys[6] },
        ],
        Case::Needle if keys.len() == 4 => vec![
            Phase { name: "approach", start: keys[0], end: keys[1] },
            Phase { name: "insert the needle", start: keys[1], end: keys[2] },
            Phase { name: "hold", start: keys[2], end: keys[3] },
        ],
        Case::Organ => return Err(format!("the surgery scene needs 7 keyframes (start, muscle, pressed, lifted, over the intestine, pressed, held), it has {}", keys.len())),
        Case::Needle => return Err(format!("the needle scene needs 4 keyframes (start, at the surface, inserted, held), it has {}", keys.len())),
    };
    crate::run::in_pool(|| {
        let (model, state) = scene.build().map_err(|e| e.to_string())?;
        let (muscle, probe) = (body(&model, "muscle")?, body(&model, &desc.proxy)?);
        let probe_rigid = model.bodies()[probe].rigid.ok_or("the probe must be rigid")?;
        let muscle_top = model.particles().rest_position[model.bodies()[muscle].particles.clone()].iter().map(|p| p.y).fold(f32::MIN, f32::max) as f64
            + 0.5 * model.solver().spacing as f64;
        let mut cavity = match case {
            Case::Organ => Some(Cavity::new(&model, body(&model, "intestine")?, body(&model, "blood")?)),
            Case::Needle => None,
        };
        let com_y = state.rigids[probe_rigid].position.y;
        let probe_reach = com_y - model.particles().rest_position[model.bodies()[probe].particles.clone()].iter().map(|p| p.y).fold(f32::MAX, f32::min) as f64
            + 0.5 * model.solver().spacing as f64;
        let steps = step_count(scene.desc.world.duration as f64, model.solver().dt)?;
        let mut recorder = match clip {
            Some((dir, r)) => Some(crate::render_cmd::FrameRecorder::new(&scene.desc, &model, &state, dir, r.fps, r.size, r.camera.as_deref(), &Default::default())?),
            None => None,
        };
        let mut driver = Driver::new(make_backend(model, state, BackendChoice::chosen())?, DriverOptions::until(steps));
        driver.start(&mut [&mut recorder])?;
        let session = tactus_haptics::setup::open(driver.model(), driver.state(), Some(desc), &DeviceSpec::Sim { realtime: false }).map_err(|e| e.to_string())?;
        driver.attach_haptics(session);
        let mut rows = Vec::with_capacity(steps as usize + 1);
        // After each step: the probe, the torn bonds and the blood outside (the particle arrays).
        let mut record = from_fn(|tick| {
            if !tick.stepped() {
                return Ok(());
            }
            tick.sync();
            let (model, state) = (tick.model(), tick.state());
            rows.push(Row {
                time: state.time,
                probe: state.rigids[probe_rigid].position,
                felt_force: 0.0,
                broken_bonds: state.bonds.broken,
                blood_outside: cavity.as_mut().map_or(0.0, |c| c.sampled(model, state)),
            });
            Ok(())
        });
        let start = std::time::Instant::now();
        let error = driver.run(&mut [&mut record, &mut recorder, &mut EachStep(|step| on_step(step, steps))]).err().map(|e| e.to_string());
        let wall_seconds = start.elapsed().as_secs_f64();
        let haptics = driver.take_haptics().expect("the session is attached").finish();
        if let Some(rec) = recorder {
            // The frames so far get their preview even when the run stopped early.
            rec.finish()?;
        }
        // Felt force: the wrench the device was last sent at or before each step's time.
        let mut k = 0;
        for r in &mut rows {
            while k + 1 < haptics.log.len() && haptics.log[k + 1].time <= r.time + 1e-9 {
                k += 1;
            }
            r.felt_force = haptics.log.get(k).filter(|l| l.time <= r.time + 1e-9).map_or(0.0, |l| l.wrench.force.length());
        }
        Ok(SurgeryRun { case, rows, phases, haptics, error, muscle_top, probe_reach, wall_seconds, steps: driver.state().step })
    })
}

fn desc_keyframe_times(desc: &tactus_haptics::HapticConfig) -> Vec<f64> {
    desc.keyframes.iter().map(|k| k.time).collect()
}

fn in_phase<'a>(run: &'a SurgeryRun, p: usize) -> impl Iterator<Item = &'a Row> + 'a {
    let ph = run.phases[p].clone();
    run.rows.iter().filter(move |r| r.time >= ph.start && r.time <= ph.end)
}

/// The puncture of the needle case: (peak felt force N, the lowest force after it while inserting N, the
/// needle tip's depth below the muscle's rest top at the peak m).
pub fn puncture(run: &SurgeryRun) -> (f64, f64, f64) {
    let insert: Vec<&Row> = in_phase(run, 1).collect();
    let Some(k) = (0..insert.len()).max_by(|&a, &b| insert[a].felt_force.total_cmp(&insert[b].felt_force)) else {
        return (0.0, 0.0, 0.0);
    };
    let after = insert[k..].iter().map(|r| r.felt_force).fold(f64::INFINITY, f64::min);
    (insert[k].felt_force, after, run.muscle_top - (insert[k].probe.y - run.probe_reach))
}

/// The checks of the scripted run (docs/validation.md, "Surgery").
pub fn checks(run: &SurgeryRun) -> Vec<Check> {
    let mut out = Vec::new();
    if run.case == Case::Needle {
        let (peak, low, depth) = puncture(run);
        let drop = if peak > 0.0 { (peak - low) / peak } else { 0.0 };
        out.push(Check {
            medium: "muscle",
            statement: "needle: a felt force peak, then a fall ≥ 30% (the puncture)".into(),
            measured: format!("peak {peak:.3} N at {:.1} cm deep, then {low:.3} N: drop {:.0}%", 100.0 * depth, 100.0 * drop),
            pass: peak > 0.05 && drop >= 0.3,
        });
        let bonds = run.rows.last().map_or(0, |r| r.broken_bonds);
        out.push(Check { medium: "muscle", statement: "the muscle tears under the tip".into(), measured: format!("{bonds} bonds broken"), pass: bonds > 0 });
        common_checks(run, &mut out);
        return out;
    }
    let mut add = |medium, statement: &str, measured: String, pass| out.push(Check { medium, statement: statement.into(), measured, pass });
    // Muscle: felt force against depth below the rest top, in four depth bins.
    let press: Vec<(f64, f64)> =
        in_phase(run, 0).map(|r| (run.muscle_top - (r.probe.y - run.probe_reach), r.felt_force)).filter(|(d, _)| *d > 0.0).collect();
    let bins = depth_bins(&press, 4);
    let rises = bins.len() == 4 && bins.windows(2).all(|w| w[1] > w[0]) && bins[3] > 2.0 * bins[0].max(0.01);
    add(
        "muscle",
        "pressing: felt force rises with depth",
        format!("{} (N, by depth quarter)", bins.iter().map(|b| format!("{b:.2}")).collect::<Vec<_>>().join(" < ")),
        rises,
    );
    let first_tear = run.rows.iter().position(|r| r.broken_bonds > 0);
    let before: Vec<&Row> = run.rows[..first_tear.unwrap_or(run.rows.len())].iter().collect();
    let ph = &run.phases[2];
    let peak = before.iter().filter(|r| r.time >= ph.start).map(|r| r.felt_force).fold(0.0, f64::max);
    add("intestine", "pressing before the tear: felt force ≥ 0.5 N", format!("peak {peak:.2} N"), peak >= 0.5);
    let tear_time = first_tear.map(|k| run.rows[k].time);
    add(
        "intestine",
        "the wall tears while pressed",
        match tear_time {
            Some(t) => format!("first bond broken at t = {t:.3} s ({} at the end)", run.rows.last().map_or(0, |r| r.broken_bonds)),
            None => "no bond broke".into(),
        },
        tear_time.is_some_and(|t| t >= ph.start),
    );
    let leak = before.iter().map(|r| r.blood_outside).fold(0.0, f64::max);
    add("blood", "no blood outside before the first broken bond (≤ 0.5%)", format!("at most {:.2}%", 100.0 * leak), leak <= 0.005);
    let after = first_tear.map_or(0.0, |k| run.rows[k..].iter().map(|r| r.blood_outside).fold(0.0, f64::max));
    add("blood", "after the tear the blood outside grows to ≥ 10%", format!("{:.1}%", 100.0 * after), after >= 0.10);
    common_checks(run, &mut out);
    out
}

/// Divergence, device limits and passivity: the checks of every case.
fn common_checks(run: &SurgeryRun, out: &mut Vec<Check>) {
    let mut add = |medium, statement: &str, measured: String, pass| out.push(Check { medium, statement: statement.into(), measured, pass });
    add(
        "all",
        "no particle diverges or leaves the domain",
        run.error.clone().unwrap_or_else(|| format!("{} steps, all finite and inside", run.steps)),
        run.error.is_none(),
    );
    let s = &run.haptics.stats;
    let limits = s.limits.clone();
    let (fmax, tmax) = limits.as_ref().map_or((f64::NAN, f64::NAN), |l| (l.max_force, l.max_torque));
    let finite = s.nonfinite_wrenches == 0;
    add(
        "haptics",
        "wrench within the device limits, all finite",
        format!("max {:.2} N of {fmax:.1} N, {:.3} N·m of {tmax:.2} N·m", s.max_force_sent_n, s.max_torque_sent_nm),
        finite && s.max_force_sent_n <= fmax * (1.0 + 1e-9) && s.max_torque_sent_nm <= tmax * (1.0 + 1e-9),
    );
    add(
        "haptics",
        "passivity observer stays ≥ 0",
        format!("min {:.3e} J (controller {})", s.passivity_energy_min_j, if s.passivity_controller { "on" } else { "off" }),
        s.passivity_energy_min_j >= 0.0,
    );
}

/// Mean of y in `n` equal bins of x (over x's range).
fn depth_bins(points: &[(f64, f64)], n: usize) -> Vec<f64> {
    let hi = points.iter().map(|p| p.0).fold(0.0, f64::max);
    if hi <= 0.0 {
        return Vec::new();
    }
    (0..n)
        .filter_map(|b| {
            let (lo, up) = (hi * b as f64 / n as f64, hi * (b + 1) as f64 / n as f64);
            let ys: Vec<f64> = points.iter().filter(|p| p.0 > lo && p.0 <= up).map(|p| p.1).collect();
            (!ys.is_empty()).then(|| ys.iter().sum::<f64>() / ys.len() as f64)
        })
        .collect()
}

/// Write `surgery.csv` and `surgery.png`.
pub fn write_outputs(out: &Path, run: &SurgeryRun) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let csv_path = out.join("surgery.csv");
    let err = |e: std::io::Error| format!("cannot write {}: {e}", csv_path.display());
    let mut csv = CsvWriter::create(&csv_path, &CSV_HEADER).map_err(err)?;
    for r in &run.rows {
        csv.row(&[r.time, r.probe.x, r.probe.y, r.probe.z, r.felt_force, r.broken_bonds as f64, r.blood_outside]).map_err(err)?;
    }
    csv.flush().map_err(err)?;
    let line = |label: &str, color, f: &dyn Fn(&Row) -> f64| Series {
        label: label.into(),
        points: run.rows.iter().map(|r| (r.time, f(r))).collect(),
        color,
        dashed: false,
    };
    let shades: Vec<Shade> = run
        .phases
        .iter()
        .zip([(235, 225, 200), (225, 235, 225), (245, 215, 210), (220, 225, 245)])
        .map(|(p, color)| Shade { label: p.name.into(), x: p.start..p.end, color })
        .collect();
    let panels = [
        Panel { y_label: "felt force (N)".into(), series: vec![line("felt force", (200, 50, 40), &|r| r.felt_force)] },
        Panel { y_label: "broken bonds".into(), series: vec![line("broken bonds", (40, 40, 40), &|r| r.broken_bonds as f64)] },
        Panel { y_label: "blood outside (%)".into(), series: vec![line("blood outside", (140, 10, 20), &|r| 100.0 * r.blood_outside)] },
    ];
    let (title, panels) = match run.case {
        Case::Organ => ("Surgery (Figure 4): press the muscle, tear the intestine", &panels[..]),
        Case::Needle => ("Surgery: a needle punctures the muscle", &panels[..2]),
    };
    stacked_plot(&out.join("surgery.png"), title, "time (s)", panels, &shades, (1200, 900))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blood of the surgery scene starts inside the cavity, and a blood particle carried out through
    /// the wall (10 cm below the tube) or taken out and put back counts as it should.
    #[test]
    fn blood_starts_inside_the_cavity_and_a_particle_moved_out_counts_outside() {
        let scene = tactus_scene::load(&scene_path(Case::Organ)).unwrap();
        let (model, mut state) = scene.build().unwrap();
        let (wall, blood) = (model.body_index("intestine").unwrap(), model.body_index("blood").unwrap());
        let cavity = Cavity::new(&model, wall, blood);
        assert_eq!(cavity.outside_fraction(&model, &state), 0.0);
        let r = model.bodies()[blood].particles.clone();
        // No blood particle closer than 0.8 spacing to a wall particle (no overlap at build).
        let s = model.solver().spacing;
        for i in r.clone() {
            for j in model.bodies()[wall].particles.clone() {
                assert!((state.position[i] - state.position[j]).length() > 0.8 * s, "blood {i} overlaps wall {j}");
            }
        }
        let n = r.len() as f64;
        let (a, b) = (r.start, r.start + 1);
        let keep = state.position[a];
        state.position[a] += Vec3::new(0.0, 0.0, 0.1);
        state.position[b] += Vec3::new(0.0, -0.1, 0.0);
        assert_eq!(cavity.outside_fraction(&model, &state), 2.0 / n);
        state.position[a] = keep;
        assert_eq!(cavity.outside_fraction(&model, &state), 1.0 / n);
    }

    #[test]
    fn depth_bins_average_by_quarter() {
        let pts: Vec<(f64, f64)> = (1..=8).map(|k| (k as f64, 10.0 * k as f64)).collect();
        assert_eq!(depth_bins(&pts, 4), vec![15.0, 35.0, 55.0, 75.0]);
    }
}
