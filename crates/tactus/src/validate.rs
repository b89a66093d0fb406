//! `tactus validate sphere-drop`: the paper's Figure 3 (section 5.2).
//!
//! A rigid sphere (radius 0.20 m) falls onto a 0.50 × 0.50 × 0.20 m block that is rigid, then deformable,
//! then fluid (held in a 0.50 × 0.50 m tank); the interaction force on the sphere is recorded. The checks
//! are physical statements about the three curves, not tuned numbers.

use std::path::Path;

use glam::Vec3;
use tactus_core::{build, BodyDesc, MaterialDesc, MatterState, Model, SceneDesc, Shape, SolverDesc, State, WorldDesc};

use crate::driver::schedule::step_count;
use crate::driver::{from_fn, make_backend, BackendChoice, Driver, DriverOptions, EachStep};
use crate::output::csv::CsvWriter;
use crate::output::plot::{line_plot, Series};

/// Parameters of the experiment (SI units).
#[derive(Clone, Debug)]
pub struct SphereDrop {
    pub spacing: f32,
    pub sphere_radius: f32,
    pub sphere_density: f32,
    /// Gap between the sphere's lowest point and the medium's top at release, m.
    pub drop_height: f32,
    pub block_size: Vec3,
    pub rigid_density: f32,
    pub jelly_young_modulus: f32,
    pub jelly_poisson_ratio: f32,
    pub jelly_viscosity: f32,
    pub fluid_density: f32,
    pub fluid_viscosity: f32,
    pub speed_of_sound: f32,
    /// Simulated seconds per medium: rigid, deformable, fluid.
    pub durations: [f64; 3],
    /// Length of the final window over which "settled" quantities are averaged, s.
    pub settle_window: f64,
}

impl Default for SphereDrop {
    fn default() -> Self {
        Self {
            spacing: 0.02,
            sphere_radius: 0.20,
            sphere_density: 400.0,
            drop_height: 0.10,
            block_size: Vec3::new(0.5, 0.2, 0.5),
            rigid_density: 2500.0,
            jelly_young_modulus: 3.0e4,
            jelly_poisson_ratio: 0.3,
            jelly_viscosity: 4.0,
            fluid_density: 1000.0,
            fluid_viscosity: 1.0,
            speed_of_sound: 20.0,
            durations: [1.0, 1.5, 3.0],
            settle_window: 0.75,
        }
    }
}

pub const MEDIA: [MatterState; 3] = [MatterState::Rigid, MatterState::Deformable, MatterState::Fluid];

/// One recorded sample: time, interaction force on the sphere, sphere centre height.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    pub time: f64,
    pub force: glam::DVec3,
    pub sphere_y: f64,
}

/// The record of one medium.
#[derive(Clone, Debug)]
pub struct Trace {
    pub medium: MatterState,
    pub samples: Vec<Sample>,
    pub sphere_mass: f64,
    /// Rest height of the medium's top surface, m.
    pub top: f64,
    /// Fluid only: submerged volume fraction of the sphere's particles and the fluid level, averaged over
    /// the settle window.
    pub submerged_fraction: Option<f64>,
    pub surface: Option<f64>,
}

impl SphereDrop {
    /// The scene for one medium. The medium sits on y = 0; walls and ground are three particles thick.
    pub fn scene(&self, medium: MatterState) -> SceneDesc {
        let s = self.spacing;
        let size = self.block_size;
        let mut bodies = Vec::new();
        let mat = |density: f32, viscosity: f32| MaterialDesc { density, viscosity, ..MaterialDesc::default() };
        let block_at = Vec3::new(0.0, size.y * 0.5, 0.0);
        let half = |v: Vec3| Shape::Box { half_extents: v * 0.5 };
        match medium {
            MatterState::Fluid => {
                bodies.push(BodyDesc::open_tank(s, Vec3::new(size.x, 4.0 * size.y, size.z), 3));
                bodies.push(BodyDesc::new("medium", MatterState::Fluid, half(size), block_at, mat(self.fluid_density, self.fluid_viscosity)));
            }
            _ => {
                bodies.push(BodyDesc::ground(s, size.x + 0.4, 3));
                let m = if medium == MatterState::Rigid {
                    mat(self.rigid_density, 0.0)
                } else {
                    MaterialDesc {
                        density: 1000.0,
                        viscosity: self.jelly_viscosity,
                        young_modulus: self.jelly_young_modulus,
                        poisson_ratio: self.jelly_poisson_ratio,
                        ..MaterialDesc::default()
                    }
                };
                bodies.push(BodyDesc::new("medium", medium, half(size), block_at, m));
            }
        }
        let centre = Vec3::new(0.0, size.y + self.drop_height + self.sphere_radius, 0.0);
        bodies.push(BodyDesc::new("sphere", MatterState::Rigid, Shape::Sphere { radius: self.sphere_radius }, centre, mat(self.sphere_density, 0.0)));
        SceneDesc {
            world: WorldDesc {
                spacing: s,
                duration: self.durations[MEDIA.iter().position(|&m| m == medium).unwrap()] as f32,
                domain_min: Vec3::new(-1.0, -1.0, -1.0),
                domain_max: Vec3::new(1.0, 2.0, 1.0),
                solver: SolverDesc { speed_of_sound: Some(self.speed_of_sound), ..SolverDesc::default() },
                ..WorldDesc::default()
            },
            bodies,
        }
    }

    /// Simulate one medium and record the sphere. `on_step(step, total)` reports progress.
    pub fn simulate(&self, medium: MatterState, on_step: impl FnMut(u64, u64) + Send) -> Result<Trace, String> {
        crate::run::in_pool(|| self.simulate_here(medium, on_step))
    }

    fn simulate_here(&self, medium: MatterState, mut on_step: impl FnMut(u64, u64)) -> Result<Trace, String> {
        let desc = self.scene(medium);
        let (model, state) = build(&desc).map_err(|e| format!("sphere-drop ({}): {e}", medium.name()))?;
        let sphere = model.body_index("sphere").expect("scene has a sphere");
        let k = model.bodies()[sphere].rigid.expect("sphere is rigid");
        let sphere_mass = model.rigids()[k].mass;
        let steps = step_count(desc.world.duration as f64, model.solver().dt)?;
        let mut samples = Vec::with_capacity(steps as usize + 1);
        let settle_from = desc.world.duration as f64 - self.settle_window;
        let (mut fraction_sum, mut surface_sum, mut n_settled) = (0.0, 0.0, 0usize);
        let mut record = from_fn(|tick| {
            let state = tick.state();
            samples.push(Sample { time: state.time, force: state.body_force[sphere], sphere_y: state.rigids[k].position.y });
            if medium == MatterState::Fluid && state.time >= settle_from && state.step % 25 == 0 {
                tick.sync();
                let (model, state) = (tick.model(), tick.state());
                let surface = self.free_surface(model, state);
                // Submerged fraction of the sphere's particles (each stands for s³ of its volume).
                let range = model.bodies()[sphere].particles.clone();
                let below = state.position[range.clone()].iter().filter(|p| (p.y as f64) < surface).count();
                fraction_sum += below as f64 / range.len() as f64;
                surface_sum += surface;
                n_settled += 1;
            }
            Ok(())
        });
        let mut driver = Driver::new(make_backend(model, state, BackendChoice::chosen())?, DriverOptions::until(steps));
        driver.start(&mut [&mut record])?;
        driver
            .run(&mut [&mut record, &mut EachStep(|step| on_step(step, steps))])
            .map_err(|e| format!("sphere-drop ({}): {e}", medium.name()))?;
        let settled = |sum: f64| (n_settled > 0).then(|| sum / n_settled as f64);
        Ok(Trace {
            medium,
            samples,
            sphere_mass,
            top: self.block_size.y as f64,
            submerged_fraction: settled(fraction_sum),
            surface: settled(surface_sum),
        })
    }

    /// Height of the settled fluid's free surface, from volume conservation: the level h at which the
    /// tank's cross-section A holds the fluid's rest volume plus the sphere's volume below h,
    /// A h = N_fluid s³ + N_sphere(y < h) s³ (each particle stands for s³). A flat settled surface is
    /// assumed; reading the top particles instead is biased low by about half a spacing near the walls.
    fn free_surface(&self, model: &Model, state: &State) -> f64 {
        let s3 = (self.spacing as f64).powi(3);
        let area = (self.block_size.x * self.block_size.z) as f64;
        let fluid = model.bodies()[model.body_index("medium").expect("medium")].particles.len() as f64 * s3;
        let sphere = model.bodies()[model.body_index("sphere").expect("sphere")].particles.clone();
        let below = |h: f64| state.position[sphere.clone()].iter().filter(|p| (p.y as f64) < h).count() as f64 * s3;
        let (mut lo, mut hi) = (0.0f64, 2.0f64);
        for _ in 0..40 {
            let h = 0.5 * (lo + hi);
            if area * h < fluid + below(h) {
                lo = h;
            } else {
                hi = h;
            }
        }
        0.5 * (lo + hi)
    }
}

/// Figures extracted from a trace for the checks.
#[derive(Clone, Debug)]
pub struct Features {
    /// Highest vertical force after smoothing over `FORCE_SMOOTHING`, N.
    pub peak_force: f64,
    /// Full width at half maximum of the highest force peak, s: how short the impact is.
    pub peak_width: f64,
    pub lowest_bottom: f64,
    /// Rise of the sphere after its lowest point, m.
    pub rebound: f64,
    pub settled_force: f64,
    pub weight: f64,
}

/// Width of the centred moving average applied to the force before peaks are measured, s. Particle
/// contacts make the raw force spiky at the time-step scale; the checks are about the macroscopic impact.
pub const FORCE_SMOOTHING: f64 = 0.02;

/// Centred moving average of the vertical force over `window` seconds.
pub fn smoothed_force(samples: &[Sample], window: f64) -> Vec<f64> {
    let n = samples.len();
    if n < 2 {
        return samples.iter().map(|x| x.force.y).collect();
    }
    let dt = (samples[n - 1].time - samples[0].time) / (n - 1) as f64;
    let k = (0.5 * window / dt).round() as usize;
    let mut prefix = vec![0.0; n + 1];
    for (i, x) in samples.iter().enumerate() {
        prefix[i + 1] = prefix[i] + x.force.y;
    }
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(k), (i + k + 1).min(n));
            (prefix[b] - prefix[a]) / (b - a) as f64
        })
        .collect()
}

pub fn features(trace: &Trace, radius: f64, settle_window: f64) -> Features {
    let s = &trace.samples;
    let fy = smoothed_force(s, FORCE_SMOOTHING);
    let (ipeak, peak) = fy.iter().enumerate().fold((0, f64::MIN), |a, (i, &f)| if f > a.1 { (i, f) } else { a });
    let half = 0.5 * peak;
    let start = fy[..ipeak].iter().rposition(|&f| f < half).unwrap_or(0);
    let end = fy[ipeak..].iter().position(|&f| f < half).map_or(s.len() - 1, |k| ipeak + k);
    let peak_width = s[end].time - s[start].time;
    // Lowest point of the first plunge, and how far the sphere rises afterwards.
    let (ilow, low) = s.iter().enumerate().fold((0, f64::MAX), |a, (i, x)| if x.sphere_y < a.1 { (i, x.sphere_y) } else { a });
    let rebound = s[ilow..].iter().map(|x| x.sphere_y).fold(f64::MIN, f64::max) - low;
    let t_end = s.last().map_or(0.0, |x| x.time);
    let window: Vec<f64> = s.iter().filter(|x| x.time >= t_end - settle_window).map(|x| x.force.y).collect();
    Features {
        peak_force: peak,
        peak_width,
        lowest_bottom: low - radius,
        rebound,
        settled_force: window.iter().sum::<f64>() / window.len().max(1) as f64,
        weight: trace.sphere_mass * 9.81f32 as f64,
    }
}

/// One line of the check table.
#[derive(Clone, Debug)]
pub struct Check {
    pub medium: &'static str,
    pub statement: String,
    pub measured: String,
    pub pass: bool,
}

/// The physical statements of Figure 3 about the three traces (rigid, deformable, fluid order).
pub fn checks(p: &SphereDrop, traces: &[Trace; 3]) -> Vec<Check> {
    let r = p.sphere_radius as f64;
    let f: Vec<Features> = traces.iter().map(|t| features(t, r, p.settle_window)).collect();
    let (rigid, jelly, fluid) = (&f[0], &f[1], &f[2]);
    let top = traces[0].top;
    let mut out = Vec::new();
    let mut add = |medium, statement: &str, measured: String, pass| out.push(Check { medium, statement: statement.into(), measured, pass });
    add(
        "rigid",
        "sharpest force peak (highest of the three)",
        format!("peaks {:.0} / {:.0} / {:.0} N", rigid.peak_force, jelly.peak_force, fluid.peak_force),
        rigid.peak_force > jelly.peak_force && rigid.peak_force > fluid.peak_force,
    );
    add(
        "rigid",
        "shortest force peak (width at half maximum)",
        format!("{:.4} / {:.4} / {:.4} s", rigid.peak_width, jelly.peak_width, fluid.peak_width),
        rigid.peak_width < jelly.peak_width && rigid.peak_width < fluid.peak_width,
    );
    add("rigid", "the sphere bounces (rises after first contact)", format!("rise {:.4} m", rigid.rebound), rigid.rebound > 0.1 * p.spacing as f64);
    add(
        "deformable",
        "the sphere sinks below the block's rest top (deeper than on rigid)",
        format!("lowest point {:.4} m, rest top {:.3} m, on rigid {:.4} m", jelly.lowest_bottom, top, rigid.lowest_bottom),
        jelly.lowest_bottom < top && jelly.lowest_bottom < rigid.lowest_bottom - 0.5 * p.spacing as f64,
    );
    add("deformable", "and is pushed back up", format!("rise {:.4} m", jelly.rebound), jelly.rebound > 0.1 * p.spacing as f64);
    add(
        "deformable",
        "less deep than into fluid",
        format!("lowest point {:.4} m vs {:.4} m in fluid", jelly.lowest_bottom, fluid.lowest_bottom),
        jelly.lowest_bottom > fluid.lowest_bottom,
    );
    add(
        "fluid",
        "the sphere sinks below the surface",
        format!("lowest point {:.4} m, rest surface {:.3} m", fluid.lowest_bottom, top),
        fluid.lowest_bottom < top,
    );
    add(
        "fluid",
        "then floats: settled mean vertical force = weight ± 10%",
        format!("{:.1} N vs weight {:.1} N", fluid.settled_force, fluid.weight),
        (fluid.settled_force - fluid.weight).abs() <= 0.1 * fluid.weight,
    );
    let expected = (p.sphere_density / p.fluid_density) as f64;
    let frac = traces[2].submerged_fraction.unwrap_or(f64::NAN);
    add(
        "fluid",
        "submerged volume fraction = ρ_sphere/ρ_fluid ± 0.1",
        format!("{frac:.3} vs {expected:.3} (level {:.3} m)", traces[2].surface.unwrap_or(f64::NAN)),
        (frac - expected).abs() <= 0.1,
    );
    out
}

/// Write `sphere_drop.csv` and `sphere_drop.png` for the traces.
pub fn write_outputs(out: &Path, traces: &[Trace; 3]) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let csv_path = out.join("sphere_drop.csv");
    let err = |e: std::io::Error| format!("cannot write {}: {e}", csv_path.display());
    let mut csv = CsvWriter::create(&csv_path, &["medium", "time_s", "force_x_n", "force_y_n", "force_z_n", "sphere_y_m"]).map_err(err)?;
    for t in traces {
        for s in &t.samples {
            csv.row_with_label(t.medium.name(), &[s.time, s.force.x, s.force.y, s.force.z, s.sphere_y]).map_err(err)?;
        }
    }
    csv.flush().map_err(err)?;
    let styles = [((40, 40, 40), true), ((200, 50, 40), false), ((30, 90, 200), false)];
    let series: Vec<Series> = traces
        .iter()
        .zip(styles)
        .map(|(t, (color, dashed))| Series {
            label: t.medium.name().to_string(),
            points: t.samples.iter().map(|s| (s.time, s.force.y)).collect(),
            color,
            dashed,
        })
        .collect();
    let png = out.join("sphere_drop.png");
    line_plot(&png, "Sphere dropped on rigid, deformable and fluid media", "time (s)", "vertical force on the sphere (N)", &series, (1200, 700))
}

/// Print the check table; returns whether all passed.
pub fn print_checks(checks: &[Check]) -> bool {
    println!("{:<11} {:<58} {:<6} measured", "medium", "check", "result");
    for c in checks {
        println!("{:<11} {:<58} {:<6} {}", c.medium, c.statement, if c.pass { "pass" } else { "FAIL" }, c.measured);
    }
    checks.iter().all(|c| c.pass)
}
