//! Load-time checks made by [`crate::build::build_with`], so that no scene can exhaust the machine or
//! blow apart at its first step (docs/reliability.md):
//!
//! - the particle count and memory, estimated from the shapes' volumes *before* any particle is
//!   allocated, against a budget ([`Limits`]);
//! - the number of steps the run would take (duration / dt), against a bound, naming what limits dt;
//! - a speed of sound below the speeds the scene reaches;
//! - bodies that overlap.

use glam::Vec3;
use rayon::prelude::*;

use crate::desc::{MatterState, SceneDesc};
use crate::model::{Body, TimeStepLimits};
use crate::solver::neighbors::NeighborGrid;
use crate::geometry::{self, Material};
use crate::BuildError;

/// Default bound on the number of steps of a run (duration / dt).
pub const DEFAULT_MAX_STEPS: u64 = 100_000_000;

/// Peak memory per particle while building and running, bytes, by state (fluid, deformable, rigid,
/// static). Measured as the growth of the peak resident memory of `tactus run` (frames on) from a cube of
/// 64,000 to one of 512,000 particles of each state at spacing 0.01: 473, 2607, 477 and 477 bytes
/// (docs/reliability.md gives the runs), plus about 25% margin. A deformable particle carries its ~33
/// elastic bonds (40 bytes each when measured, 28 since `Bond.rest` went; the figure is kept as margin) and
/// their build-time copy; every particle its neighbour list.
pub const BYTES_PER_PARTICLE: [u64; 4] = [600, 3200, 600, 600];

/// Fixed memory of a run besides the particles (threads, buffers), bytes.
pub const BYTES_BASE: u64 = 64 << 20;

/// What a scene may use. `None`: no bound of that kind.
#[derive(Clone, Debug, PartialEq)]
pub struct Limits {
    /// At most this many particles in all.
    pub max_particles: Option<u64>,
    /// At most this much estimated memory, bytes, and where that figure comes from (for messages:
    /// "half of the 16.0 GiB of physical memory").
    pub max_memory: Option<(u64, String)>,
    /// At most this many steps (duration / dt).
    pub max_steps: u64,
    /// Per body (index into `SceneDesc::bodies`; missing entries are false): it may overlap others.
    pub allow_overlap: Vec<bool>,
}

impl Default for Limits {
    fn default() -> Self {
        Self { max_particles: None, max_memory: None, max_steps: DEFAULT_MAX_STEPS, allow_overlap: Vec::new() }
    }
}

/// Particle and memory estimate of a scene, made without sampling.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    pub per_body: Vec<u64>,
    pub particles: u64,
    /// Estimated peak memory, bytes ([`BYTES_PER_PARTICLE`] by state, plus [`BYTES_BASE`]).
    pub bytes: u64,
}

/// Estimates particles and memory from the shapes' volumes ([`geometry::estimate_count`]).
pub fn estimate(desc: &SceneDesc) -> Estimate {
    let s = desc.world.spacing;
    let per_body: Vec<u64> = desc.bodies.iter().map(|b| geometry::estimate_count(&b.shape, &b.fill, s)).collect();
    let particles = per_body.iter().sum();
    let bytes = desc
        .bodies
        .iter()
        .zip(&per_body)
        .map(|(b, &n)| n.saturating_mul(BYTES_PER_PARTICLE[b.state.code() as usize]))
        .fold(BYTES_BASE, u64::saturating_add);
    Estimate { per_body, particles, bytes }
}

/// `1234567` -> `1,234,567`.
pub fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// Bytes in words: `1.5 GiB`, `320 MiB`.
pub fn bytes_words(b: u64) -> String {
    let b = b as f64;
    if b >= (1u64 << 30) as f64 {
        format!("{:.1} GiB", b / (1u64 << 30) as f64)
    } else {
        format!("{:.0} MiB", b / (1u64 << 20) as f64)
    }
}

/// Refuses a scene whose estimate exceeds the budget; called before anything is sampled.
pub fn check_budget(desc: &SceneDesc, limits: &Limits) -> Result<(), BuildError> {
    let e = estimate(desc);
    let over_particles = limits.max_particles.filter(|&m| e.particles > m);
    let over_memory = limits.max_memory.as_ref().filter(|(m, _)| e.bytes > *m);
    if over_particles.is_none() && over_memory.is_none() {
        return Ok(());
    }
    let mut largest: Vec<(usize, u64)> = e.per_body.iter().copied().enumerate().collect();
    largest.sort_by_key(|&(_, n)| std::cmp::Reverse(n));
    let bodies: Vec<String> =
        largest.iter().take(3).map(|&(b, n)| format!("\"{}\" {}", desc.bodies[b].name, thousands(n))).collect();
    let more = if largest.len() > 3 { ", …" } else { "" };
    let budget = match (over_particles, over_memory) {
        (Some(m), _) => format!("the budget of {} particles", thousands(m)),
        (None, Some((m, source))) => format!("the memory budget of {} ({source})", bytes_words(*m)),
        (None, None) => unreachable!("one of the limits is exceeded"),
    };
    Err(BuildError {
        body: None,
        field: "world.spacing".into(),
        message: format!(
            "the scene needs about {} particles ({}{more}) and about {} of memory, more than {budget}; \
             increase the spacing (twice the spacing is 8 times fewer particles), make the bodies smaller, \
             or raise the budget (`tactus run --max-particles {}`)",
            thousands(e.particles),
            bodies.join(", "),
            bytes_words(e.bytes),
            e.particles
        ),
    })
}

/// Refuses a run of more than `max_steps` steps, naming what sets dt and the field to change.
pub(crate) fn check_steps(
    desc: &SceneDesc,
    bodies: &[Body],
    limits: &TimeStepLimits,
    dt: f32,
    speed_of_sound: f32,
    max_steps: u64,
) -> Result<(), BuildError> {
    let w = &desc.world;
    let settle = w.settle.map_or(0.0, |s| s.duration as f64);
    let steps = ((w.duration as f64 + settle) / dt as f64).ceil();
    if steps <= max_steps as f64 {
        return Ok(());
    }
    let index = |name: &str| bodies.iter().position(|b| b.name == name);
    let settling = if settle > 0.0 { format!(" (and {settle} s of world.settle)") } else { String::new() };
    let head = format!(
        "{} s of simulated time{settling} at dt = {dt:.3e} s is {steps:.2e} steps, more than the bound of {max_steps:.0e} \
         (a run that would not end)",
        w.duration
    );
    let tail = if settle > 0.0 {
        "or shorten world.duration or world.settle.duration; the bound is raised with `tactus run --max-steps N`"
    } else {
        "or shorten world.duration; the bound is raised with `tactus run --max-steps N`"
    };
    let stable = limits.largest_stable();
    let (body, field, why) = if w.dt.is_some_and(|d| d < stable) {
        (None, "world.dt".to_string(), format!("world.dt is set to {dt:.3e} s; raise it (up to {stable:.3e} s)"))
    } else {
        match (&limits.elastic, &limits.viscous) {
            (Some((e, b)), _) if *e == stable => (
                index(b),
                "material.young_modulus".to_string(),
                format!("dt is limited by the elastic wave speed of body \"{b}\"; lower its young_modulus or raise world.solver.elastic_substeps"),
            ),
            (_, Some((v, b))) if *v == stable => {
                let mu = index(b).map_or(0.0, |i| bodies[i].material.viscosity);
                (
                    index(b),
                    "material.viscosity".to_string(),
                    format!(
                        "dt is limited by the viscosity of body \"{b}\" ({mu:e} Pa·s: dt ≤ h² ρ / (30 μ)); lower its viscosity"
                    ),
                )
            }
            _ if limits.flow.as_ref().is_some_and(|(f, _)| *f == stable) => (
                None,
                "world.spacing".to_string(),
                "dt is limited by the flow speed (DFSPH: dt ≤ cfl · spacing / v); increase the spacing".to_string(),
            ),
            _ => (
                None,
                "world.solver.speed_of_sound".to_string(),
                format!(
                    "dt is limited by the speed of sound {speed_of_sound} m/s (dt ≤ cfl · spacing / c); lower \
                     world.solver.speed_of_sound or increase the spacing"
                ),
            ),
        }
    };
    Err(BuildError { body, field, message: format!("{head}: {why}, {tail}") })
}

/// The fastest speed a scene is expected to reach: its fastest initial speed, or free fall over the
/// height `height` of its moving particles, whichever is larger (the speed of sound's default is 10 times
/// this). Returns (speed, what sets it).
pub(crate) fn scene_speed(gravity: f32, height: f32, v0: (f32, Option<&str>)) -> (f32, String) {
    let fall = (2.0 * gravity * height).sqrt();
    match v0 {
        (v, Some(name)) if v > fall => (v, format!("the initial speed of body \"{name}\"")),
        _ => (fall, format!("free fall over the {height:.3} m height of the moving bodies")),
    }
}

/// Refuses a `speed_of_sound` below the speed the scene reaches: the weakly compressible model needs the
/// flow well below c, and the divergence bound `max_speed` defaults to c, so such a run would stop.
pub(crate) fn check_speed_of_sound(c: f32, speed: f32, why: &str) -> Result<(), BuildError> {
    if c >= speed {
        return Ok(());
    }
    Err(BuildError {
        body: None,
        field: "world.solver.speed_of_sound".into(),
        message: format!(
            "{c} m/s is below the speed this scene reaches, {speed:.2} m/s ({why}): the fluid model needs the \
             speed of sound well above every flow speed (density error ≈ (v/c)²), and the run stops when a \
             particle outruns max_speed (default: the speed of sound); use at least {speed:.2} m/s, or leave it \
             out for the default, {:.2} m/s",
            (10.0 * speed).max(1.0)
        ),
    })
}

/// How deep a particle may start inside another body's material, in spacings ([`check_overlap`]).
pub const OVERLAP_TOLERANCE: f32 = 0.1;

/// Refuses bodies that overlap. Two bodies overlap when a particle of one lies more than
/// [`OVERLAP_TOLERANCE`] spacings inside the other's material (its shape, or for a shell its wall;
/// [`Material`]) and within one spacing of one of its particles. Every particle lies inside its own
/// shape, so bodies whose shapes only touch never overlap, whatever their lattices; nor do the contents
/// of a tank's cavity. Sampled particles sit about half a spacing inside their shape's surface, so two
/// aligned boxes overlap once their shapes interpenetrate by more than 0.6 spacings. Two static bodies are
/// never checked (neither moves); a body with `allow_overlap` is not checked against any. The overlap
/// depth reported is the depth of the deepest such particle.
pub(crate) fn check_overlap(
    desc: &SceneDesc,
    bodies: &[Body],
    particle_body: &[u32],
    position: &[Vec3],
    limits: &Limits,
) -> Result<(), BuildError> {
    let s = desc.world.spacing;
    let allowed = |b: usize| limits.allow_overlap.get(b).copied().unwrap_or(false);
    if bodies.len() < 2 || (0..bodies.len()).filter(|&b| !allowed(b)).count() == 0 {
        return Ok(());
    }
    let nb = bodies.len() as u32;
    let groups: Vec<u32> = particle_body
        .iter()
        .map(|&b| if bodies[b as usize].state == MatterState::Static { nb } else { b })
        .collect();
    let mut grid = NeighborGrid::new();
    grid.update_grouped(position, s * 1.001, Some(&groups), None);
    let materials: Vec<Material> = desc.bodies.iter().map(|d| Material::new(&d.shape, &d.fill)).collect();
    let deepest = (0..position.len())
        .into_par_iter()
        .with_min_len(1024)
        .filter_map(|i| {
            let a = particle_body[i] as usize;
            let mut best: Option<(f32, usize, usize)> = None;
            for &j in grid.neighbors(i) {
                let b = particle_body[j as usize] as usize;
                if b == a || allowed(a) || allowed(b) {
                    continue;
                }
                let d = &desc.bodies[b];
                let local = d.rotation.inverse() * (position[i] - d.position);
                let depth = -materials[b].signed_distance(local);
                if depth > OVERLAP_TOLERANCE * s && best.is_none_or(|(x, _, _)| depth > x) {
                    best = Some((depth, i, b));
                }
            }
            best
        })
        .reduce_with(|x, y| if y.0 > x.0 || (y.0 == x.0 && y.1 < x.1) { y } else { x });
    let Some((depth, i, b)) = deepest else { return Ok(()) };
    let a = particle_body[i] as usize;
    let (na, nb) = (&bodies[a].name, &bodies[b].name);
    Err(BuildError {
        body: Some(a),
        field: "position".into(),
        message: format!(
            "body \"{na}\" overlaps body \"{nb}\" by {depth:.4} m (its particle at {} is that deep inside \"{nb}\"); \
             bodies may touch, but no particle may start more than a tenth of a spacing ({} m) inside another body: the \
             overlap starts compressed and blows the bodies apart; move them apart, or set `allow_overlap = true` \
             on \"{na}\" or \"{nb}\" if the overlap is meant",
            position[i],
            OVERLAP_TOLERANCE * s
        ),
    })
}
