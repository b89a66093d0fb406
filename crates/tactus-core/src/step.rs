//! One time step: the four stages of section 3.2 inside a kick-drift-kick leapfrog.
//!
//! 1. half kick: v += ½dt a for fluid and deformable particles, momenta += ½dt wrench for rigid bodies;
//! 2. drift: x += dt v; rigid poses move with their half-step velocities and place their particles;
//! 3. at the new positions: neighbour search, corotation R_i (stage 1), density and elastic stress
//!    (stage 2), internal and interaction forces (stage 3), the rigid force and torque sums (eq. 8-9);
//! 4. half kick with the new forces (stage 4 completes).
//!
//! With `world.solver.elastic_substeps` = k > 1 the deformable bodies' elastic force (eq. 6; their bond
//! damping stays with the other forces) is kept apart from the other forces and the drift of those bodies
//! is k sub-steps of dt/k with it alone ([`drift_substepped`]); every other force, the neighbour lists and
//! the fluid keep the step dt.
//!
//! Kick-drift-kick is the synchronised form of leapfrog: symplectic, second order, one force evaluation per
//! step, and exact for constant acceleration (free fall), with velocities and positions at the same time.

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::desc::MatterState;
use crate::model::Model;
use crate::state::State;
use crate::solver::{density, dfsph, elastic, interaction, rigid};

/// An external wrench on a rigid body (the device side of the haptic coupling, eq. 8-9), about its centre
/// of mass, world frame, N and N·m. Held constant over the step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExternalWrench {
    pub body: usize,
    pub force: DVec3,
    pub torque: DVec3,
}

/// What the outside world feeds into a step.
#[derive(Clone, Debug, Default)]
pub struct Inputs {
    pub wrenches: Vec<ExternalWrench>,
}

/// Why stepping stopped.
#[derive(Clone, Debug, PartialEq)]
pub enum StepError {
    /// The simulation diverged: a non-finite value, a runaway speed or a particle out of the domain.
    /// `particle` is the particle's `particle_id`, as written in the VTU frames (not its index, which
    /// changes when fluids are re-sorted); `remedy` says what to change, from the cause.
    Diverged { body: String, step: u64, time: f64, particle: Option<u32>, reason: String, remedy: String },
    /// An input named a body that cannot take it.
    BadInput(String),
    /// The backend itself failed inside the step (a GPU device lost, a failed submission or read-back):
    /// neither the physics nor the input is at fault, and the step's results are lost. `backend` is
    /// [`Backend::name`](crate::Backend::name), `step` the step that failed, `message` what failed.
    Backend { backend: String, step: u64, message: String },
}

impl std::fmt::Display for StepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StepError::Diverged { body, step, time, particle, reason, remedy } => {
                write!(f, "simulation diverged at step {step} (t = {time:.6} s) in body \"{body}\"")?;
                if let Some(p) = particle {
                    write!(f, ", particle_id {p}")?;
                }
                write!(f, ": {reason}. {remedy}")
            }
            StepError::BadInput(m) => write!(f, "bad step input: {m}"),
            StepError::Backend { backend, step, message } => {
                write!(f, "the backend ({backend}) failed at step {step}: {message}")
            }
        }
    }
}

impl std::error::Error for StepError {}

/// The parts of a step, in order, as reported to a [`step_observed`] observer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Stage {
    /// First half kick (stage 4, first half).
    Kick,
    /// Positions and rigid poses advance by dt (with elastic sub-steps, the deformable bodies' sub-steps and
    /// their elastic forces too).
    Drift,
    /// Neighbour search.
    Neighbors,
    /// Corotation R_i and elastic stress (stages 1-2, deformable).
    Elastic,
    /// Density and pressure (stage 2).
    Density,
    /// Internal and interaction forces (stage 3).
    Forces,
    /// Force and torque sums per body (eq. 8-9).
    Sums,
    /// Second half kick and the divergence check (stage 4).
    Integrate,
}

impl Stage {
    pub const ALL: [Stage; 8] =
        [Stage::Kick, Stage::Drift, Stage::Neighbors, Stage::Elastic, Stage::Density, Stage::Forces, Stage::Sums, Stage::Integrate];

    pub fn name(self) -> &'static str {
        match self {
            Stage::Kick => "kick",
            Stage::Drift => "drift",
            Stage::Neighbors => "neighbors",
            Stage::Elastic => "elastic",
            Stage::Density => "density",
            Stage::Forces => "forces",
            Stage::Sums => "sums",
            Stage::Integrate => "integrate",
        }
    }
}

/// Verlet skin of the neighbour lists as a fraction of the support radius: lists hold the pairs within
/// h (1 + SKIN) and are rebuilt only once some particle has moved more than half the skin since the last
/// build, so every pair closer than h is always listed. Passes skip listed pairs beyond h.
/// A larger skin means fewer rebuilds and longer lists: in the haptic case (a sloshing fluid, issue 11)
/// 0.1, 0.15, 0.2, 0.25, 0.3, 0.4 gave 127, 100, 75, 62, 54, 42 rebuilds in 200 steps, and 0.2 9% fewer
/// instructions a step than 0.1; it is not taken yet, since it changes every output hash and moved a
/// DFSPH test past its bound (docs/performance.md, *Neighbour maintenance*). In the bench's haptic case
/// since it is a settled pool swept by the probe (a rebuild every ~10 steps), 0.2 costs 9.2% more
/// instructions than 0.1 (docs/performance.md, *The haptic case as a haptic session*).
pub const SKIN: f32 = 0.1;

/// Fluid particles are re-sorted into cell order before every this many neighbour list rebuilds.
pub const REORDER_EVERY: u64 = 16;

/// Rebuild the neighbour lists if the skin no longer covers the motion since the last build.
/// Pairs that no pass uses are left out: two particles of one rigid or deformable body, two static
/// particles (see `Model::pair_group`, as tearing left it: `State::bonds`); the lists are ordered by pair block (`Model::pair_block`).
fn update_neighbors(model: &Model, state: &mut State) {
    let skin = SKIN * model.solver.kernel.h;
    let limit2 = 0.25 * skin * skin;
    // Static particles never move: only the other bodies are tested.
    let moved = !state.grid_valid
        || moving_bodies(model).any(|r| {
            state.position[r.clone()].par_iter().zip(state.neighbor_anchor[r].par_iter()).with_min_len(4096).any(|(x, a)| {
                // A non-finite position counts as moved (the divergence check reports it).
                let d2 = (*x - *a).length_squared();
                d2 > limit2 || d2.is_nan()
            })
        });
    if moved {
        if state.neighbor_rebuilds % REORDER_EVERY == REORDER_EVERY - 1 {
            crate::solver::reorder::reorder_fluids(model, state, model.solver.kernel.h);
        }
        let (groups, fixed, blocks) = (Some(&state.bonds.pair_group[..]), Some(&model.fixed[..]), Some(&model.pair_block[..]));
        state.grid.update_blocked(&state.position, model.solver.kernel.h + skin, groups, fixed, blocks);
        state.neighbor_anchor.copy_from_slice(&state.position);
        state.grid_valid = true;
        state.neighbor_rebuilds += 1;
    }
}

/// Stage 1-3 at the current positions: neighbours, corotation, density, stress, forces, body sums.
pub fn compute_forces(model: &Model, state: &mut State) {
    compute_forces_observed(model, state, &mut |_| {}, 0.0);
}

/// Stages 1-3; `diffusion_dt` is the time over which the δ-SPH density diffusion advances (the step's
/// dt; 0 when forces are only evaluated, at the start).
fn compute_forces_observed(model: &Model, state: &mut State, done: &mut dyn FnMut(Stage), diffusion_dt: f32) {
    update_neighbors(model, state);
    done(Stage::Neighbors);
    elastic::compute_stress(model, state);
    if elastic::tear(model, state) {
        // A particle freed by tearing meets its own body: its pair group changed.
        state.grid_valid = false;
        update_neighbors(model, state);
    }
    done(Stage::Elastic);
    density::compute_density(model, state);
    dfsph::prepare(model, state);
    done(Stage::Density);
    // The density diffusion's pair sum is in the force pass; d advances by diffusion_dt after it.
    interaction::compute_forces(model, state, diffusion_dt);
    // DFSPH: the fluid pressure solved against the forces so far, its pair forces added (nothing for WCSPH).
    dfsph::solve(model, state, if diffusion_dt > 0.0 { 1.0 } else { 0.5 });
    done(Stage::Forces);
    rigid::body_wrenches(model, state);
    done(Stage::Sums);
    state.forces_ready = true;
}

fn external_for(inputs: &Inputs, body: usize) -> (DVec3, DVec3) {
    inputs
        .wrenches
        .iter()
        .filter(|w| w.body == body)
        .fold((DVec3::ZERO, DVec3::ZERO), |(f, t), w| (f + w.force, t + w.torque))
}

/// The particle ranges of the bodies that are not static.
fn moving_bodies(model: &Model) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
    model.bodies.iter().filter(|b| b.state != MatterState::Static).map(|b| b.particles.clone())
}

/// The particle ranges of the bodies whose particles move by their own velocities: fluid and deformable
/// (the kicks and the drift touch only these; rigid particles follow their body, static ones stay).
fn free_bodies(model: &Model) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
    model.bodies.iter().filter(|b| matches!(b.state, MatterState::Fluid | MatterState::Deformable)).map(|b| b.particles.clone())
}

/// The deformable bodies' particle ranges.
fn deformable_bodies(model: &Model) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
    model.bodies.iter().filter(|b| b.state == MatterState::Deformable).map(|b| b.particles.clone())
}

/// With elastic sub-steps: v += h (f_el / m) for the deformable particles, f_el the elastic force alone.
fn elastic_kick(model: &Model, state: &mut State, h: f32) {
    for r in deformable_bodies(model) {
        let (mass, force) = (&model.mass[r.clone()], &state.elastic_force[r.clone()]);
        state.velocity[r].par_iter_mut().zip(mass.par_iter()).zip(force.par_iter()).with_min_len(1024).for_each(|((v, m), f)| {
            *v += *f / *m * h;
        });
    }
}

/// The deformable bodies' drift over dt with k elastic sub-steps of h = dt/k (multiple time stepping,
/// r-RESPA: Tuckerman, Berne and Martyna 1992): the step's half kicks with the other forces stay around
/// the whole step; inside it each sub-step is a kick-drift-kick of h with the elastic force alone, the
/// force evaluated at each sub-step's end (`elastic::substep_forces`: eq. 6 with the step's rotations
/// R_i, which cancel from it; the bond damping is a slow force, in the step's half kicks). The last
/// sub-step's closing half kick waits for the step's own force pass, which evaluates the elastic force at
/// the step's end.
/// Symplectic and second order as the single step; the elastic force sums to zero over a body, so
/// momentum is kept.
fn drift_substepped(model: &Model, state: &mut State, dt: f32, k: u32) {
    let h = dt / k as f32;
    for s in 0..k {
        elastic_kick(model, state, 0.5 * h);
        for r in deformable_bodies(model) {
            state.position[r.clone()].par_iter_mut().zip(state.velocity[r].par_iter()).with_min_len(1024).for_each(|(x, v)| *x += *v * h);
        }
        if s + 1 < k {
            crate::solver::elastic::substep_forces(model, state);
            elastic_kick(model, state, 0.5 * h);
        }
    }
}

/// Half kick of everything with the current forces. The rigid particles' velocities are left for the
/// caller: the drift after the first kick sets them anyway.
fn kick(model: &Model, state: &mut State, inputs: &Inputs, half_dt: f32) {
    let g = model.solver.gravity;
    for r in free_bodies(model) {
        let (mass, force) = (&model.mass[r.clone()], &state.force[r.clone()]);
        state.velocity[r].par_iter_mut().zip(mass.par_iter()).zip(force.par_iter()).with_min_len(1024).for_each(|((v, m), f)| {
            *v += (*f / *m + g) * half_dt;
        });
    }
    let gravity = g.as_dvec3();
    for (k, rb) in model.rigids.iter().enumerate() {
        let (fe, te) = external_for(inputs, rb.body);
        let f = state.body_force[rb.body] + gravity * rb.mass + fe;
        let t = state.body_torque[rb.body] + te;
        rigid::kick(&mut state.rigids[k], f, t, half_dt as f64);
        rigid::update_velocities(rb, &mut state.rigids[k]);
    }
}

/// Advance the world by one fixed time step `model.solver.dt`.
pub fn step(model: &Model, state: &mut State, inputs: &Inputs) -> Result<(), StepError> {
    step_observed(model, state, inputs, &mut |_| {})
}

/// [`step`], calling `done(stage)` as each stage finishes (profiling: the core keeps no clock, the
/// observer may).
pub fn step_observed(model: &Model, state: &mut State, inputs: &Inputs, done: &mut dyn FnMut(Stage)) -> Result<(), StepError> {
    for w in &inputs.wrenches {
        let ok = model.bodies.get(w.body).is_some_and(|b| b.state == MatterState::Rigid);
        if !ok {
            return Err(StepError::BadInput(format!("external wrench on body #{} which is not a rigid body", w.body)));
        }
        if !(w.force.is_finite() && w.torque.is_finite()) {
            return Err(StepError::BadInput(format!("non-finite external wrench on body #{}", w.body)));
        }
    }
    if !state.forces_ready {
        compute_forces(model, state);
    }
    let dt = model.solver.dt;
    kick(model, state, inputs, 0.5 * dt);
    done(Stage::Kick);
    // Drift; with elastic sub-steps the deformable bodies drift in k sub-steps.
    let k = model.solver.elastic_substeps;
    let substepped = |b: &crate::model::Body| k > 1 && b.state == MatterState::Deformable;
    for b in model.bodies.iter().filter(|b| matches!(b.state, MatterState::Fluid | MatterState::Deformable) && !substepped(b)) {
        let r = b.particles.clone();
        state.position[r.clone()].par_iter_mut().zip(state.velocity[r].par_iter()).with_min_len(1024).for_each(|(x, v)| *x += *v * dt);
    }
    if k > 1 {
        drift_substepped(model, state, dt, k);
    }
    for (k, rb) in model.rigids.iter().enumerate() {
        rigid::drift(rb, &mut state.rigids[k], dt as f64);
        rigid::place_particles(model, rb, &state.rigids[k], &mut state.position, &mut state.velocity);
    }
    done(Stage::Drift);
    compute_forces_observed(model, state, done, dt);
    if k > 1 {
        elastic_kick(model, state, 0.5 * dt / k as f32);
    }
    kick(model, state, inputs, 0.5 * dt);
    for (k, rb) in model.rigids.iter().enumerate() {
        rigid::set_particle_velocities(model, rb, &state.rigids[k], &state.position, &mut state.velocity);
    }
    state.step += 1;
    state.time += dt as f64;
    let result = check_divergence(model, state);
    done(Stage::Integrate);
    result
}

/// What to change when the time step is the cause.
const TIME_STEP_REMEDY: &str = "Reduce world.dt, raise world.solver.speed_of_sound, or soften the materials";

/// A particle that leaves the domain in free flight: no contact force on it (on its body, for a rigid
/// body), at most this fraction of its weight.
const FREE_FLIGHT: f32 = 0.05;

/// Stop with the body, step and particle when a value is non-finite, a speed exceeds `max_speed`, or a
/// particle leaves the domain. A particle that leaves the domain in free flight (contact forces below
/// [`FREE_FLIGHT`] of its weight) was thrown or fell out: that is the domain's or the walls' fault, not
/// the time step's, and the remedy says so.
pub fn check_divergence(model: &Model, state: &State) -> Result<(), StepError> {
    let (lo, hi, vmax2) = (model.solver.domain_min, model.solver.domain_max, model.solver.max_speed * model.solver.max_speed);
    let bad = |x: Vec3, v: Vec3| -> Option<String> {
        if !x.is_finite() || !v.is_finite() {
            return Some("non-finite position or velocity".into());
        }
        if v.length_squared() > vmax2 {
            return Some(format!("speed {:.3} m/s exceeds the bound {:.3} m/s", v.length(), model.solver.max_speed));
        }
        if !(x.cmpge(lo).all() && x.cmple(hi).all()) {
            return Some(format!("particle left the domain at {x}"));
        }
        None
    };
    // `bad(x, v).is_none()` without its branches, for the scan of every particle.
    let fine = |x: Vec3, v: Vec3| {
        let finite = |a: Vec3| a.x.is_finite() & a.y.is_finite() & a.z.is_finite();
        finite(x) & finite(v) & (v.length_squared() <= vmax2) & x.cmpge(lo).all() & x.cmple(hi).all()
    };
    // Static particles never move: only the other bodies are checked, in chunks (the first bad particle
    // is that of the first chunk with one).
    const CHUNK: usize = 256;
    let first = model.bodies.iter().filter(|b| b.state != MatterState::Static).find_map(|b| {
        let r = b.particles.clone();
        let (pos, vel) = (&state.position[r.clone()], &state.velocity[r.clone()]);
        let ok = |(xs, vs): (&[Vec3], &[Vec3])| xs.iter().zip(vs).fold(true, |ok, (&x, &v)| ok & fine(x, v));
        let c = pos.par_chunks(CHUNK).zip(vel.par_chunks(CHUNK)).position_first(|chunk| !ok(chunk))?;
        let k = (c * CHUNK..r.len()).find(|&k| bad(pos[k], vel[k]).is_some()).expect("a chunk with a bad particle has one");
        Some(r.start + k)
    });
    let diverged = |b: usize, particle: Option<u32>, reason: String, remedy: String| StepError::Diverged {
        body: model.bodies[b].name.clone(),
        step: state.step,
        time: state.time,
        particle,
        reason,
        remedy,
    };
    if let Some(i) = first {
        let (x, v) = (state.position[i], state.velocity[i]);
        let reason = bad(x, v).unwrap_or_default();
        let b = model.particle_body[i] as usize;
        let left = x.is_finite() && v.is_finite() && v.length_squared() <= vmax2;
        let remedy = if left && free_flight(model, state, i) {
            format!(
                "It left in free flight (no contact force, moving at {:.3} m/s): it was thrown or fell out, \
                 which is not a time step problem; enlarge the domain (world.domain) or raise the walls",
                v.length()
            )
        } else if left {
            "It was pushed out by contact forces: enlarge the domain (world.domain) or add walls; if the \
             bodies blew apart, reduce world.dt, raise world.solver.speed_of_sound, or soften the materials"
                .to_string()
        } else {
            TIME_STEP_REMEDY.to_string()
        };
        return Err(diverged(b, Some(state.particle_id[i]), reason, remedy));
    }
    for (k, rb) in model.rigids.iter().enumerate() {
        let rs = &state.rigids[k];
        let finite = rs.position.is_finite()
            && rs.orientation.is_finite()
            && rs.linear_momentum.is_finite()
            && rs.angular_momentum.is_finite();
        if !finite {
            return Err(diverged(rb.body, None, "non-finite rigid body state".into(), TIME_STEP_REMEDY.into()));
        }
    }
    Ok(())
}

/// Whether particle `i` feels (nearly) no contact force: the force on it, or for a rigid body the sum on
/// the body, is below [`FREE_FLIGHT`] of its weight (of a unit acceleration without gravity).
fn free_flight(model: &Model, state: &State, i: usize) -> bool {
    let g = model.solver.gravity.length().max(1.0);
    let b = model.particle_body[i] as usize;
    match model.bodies[b].rigid {
        Some(k) => state.body_force[b].length() <= (FREE_FLIGHT * g) as f64 * model.rigids[k].mass,
        None => state.force[i].length() <= FREE_FLIGHT * g * model.mass[i],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::neighbors::NO_GROUP;
    use crate::solver::kernel::Kernel;
    use crate::{build, BodyDesc, MaterialDesc, SceneDesc, Shape, WorldDesc};
    use glam::Vec3;

    #[test]
    fn lists_hold_every_pair_within_h_while_two_fluid_blocks_collide_in_a_tank() {
        // Two fluid blocks in a static tank thrown at each other at 2 m/s each (4 mm apart a step, a tenth of
        // h): after every step, every pair closer than h that a pass uses is listed, however far its
        // particles have moved since the last rebuild, and some steps reuse the lists. (With the rebuild
        // test at the whole skin instead of half of it, pairs of the two blocks go unlisted.)
        let s = 0.02;
        let world = WorldDesc { spacing: s, domain_min: Vec3::splat(-3.0), domain_max: Vec3::splat(3.0), ..Default::default() };
        let tank = BodyDesc::open_tank(s, Vec3::new(0.4, 0.3, 0.16), 2);
        let block = |name: &str, x: f32| {
            BodyDesc::new(name, MatterState::Fluid, Shape::Box { half_extents: Vec3::new(0.05, 0.06, 0.06) }, Vec3::new(x, 0.08, 0.0), MaterialDesc::default())
        };
        let (model, mut state) = build(&SceneDesc { world, bodies: vec![tank, block("left", -0.1), block("right", 0.1)] }).unwrap();
        for (b, vx) in [(1, 2.0), (2, -2.0)] {
            for i in model.bodies[b].particles.clone() {
                state.velocity[i] = Vec3::new(vx, 0.0, 0.0);
            }
        }
        let (h, n) = (model.solver.kernel.h, state.position.len());
        let inputs = Inputs::default();
        let steps = 80;
        for k in 0..steps {
            step(&model, &mut state, &inputs).unwrap();
            let g = &state.bonds.pair_group;
            for i in 0..n {
                let listed = state.grid.neighbors(i);
                for j in 0..n {
                    let used = j != i && !(model.fixed[i] && model.fixed[j]) && (g[i] == NO_GROUP || g[i] != g[j]);
                    if used && (state.position[i] - state.position[j]).length_squared() < h * h {
                        assert!(listed.contains(&(j as u32)), "step {k}: {i} and {j} are closer than h but not listed");
                    }
                }
            }
        }
        assert!(state.neighbor_rebuilds < steps, "{} rebuilds in {steps} steps", state.neighbor_rebuilds);
    }

    /// The leapfrog step keeps the weakly compressible fluid's acoustic waves bounded below the stability
    /// bound `Kernel::acoustic_cfl_limit` derives (1.83 for the default support) and not above it: a water
    /// column on the rest lattice in a tank, at c = 20 m/s, sinks into its compression at about 0.2 m/s at
    /// cfl 1.5 (the most a scene may set) and 1.75; above the bound the waves grow (measured over 0.4 s:
    /// 0.30 m/s at 1.85, 0.76 at 1.95, 3.6 at 2.1, diverged at 2.3 in 18 steps; the viscosity slows the
    /// growth near the bound). The step is set past the build's bound directly (a scene cannot ask for it).
    #[test]
    fn leapfrog_keeps_acoustic_waves_bounded_below_the_derived_bound_only() {
        let s = 0.02;
        // The fastest water speed over 0.4 s at this cfl, or how the step failed.
        let fastest = |cfl: f32| -> Result<f32, StepError> {
            let mut world = WorldDesc { spacing: s, domain_min: Vec3::splat(-1.0), domain_max: Vec3::splat(1.0), ..Default::default() };
            world.solver.speed_of_sound = Some(20.0);
            world.solver.cfl = cfl.min(crate::model::MAX_CFL);
            world.solver.density_diffusion = 0.0;
            let tank = BodyDesc::open_tank(s, Vec3::new(0.24, 0.28, 0.24), 2);
            let material = MaterialDesc { viscosity: 0.5, ..MaterialDesc::default() };
            let water = BodyDesc::new("water", MatterState::Fluid, Shape::Box { half_extents: Vec3::new(0.12, 0.1, 0.12) }, Vec3::new(0.0, 0.1, 0.0), material);
            let (mut model, mut state) = build(&SceneDesc { world, bodies: vec![tank, water] }).unwrap();
            model.solver.dt = cfl * s / model.solver.speed_of_sound;
            let water = model.bodies[1].particles.clone();
            let mut fastest = 0.0f32;
            for _ in 0..(0.4 / model.solver.dt).round() as usize {
                step(&model, &mut state, &Inputs::default())?;
                fastest = fastest.max(state.velocity[water.clone()].iter().map(|v| v.length()).fold(0.0, f32::max));
            }
            Ok(fastest)
        };
        let bound = Kernel::new(2.0 * s).acoustic_cfl_limit(s);
        assert!(1.75 < bound && bound < 2.1, "the bound {bound} lies between the cases");
        for cfl in [1.5f32, 1.75] {
            let v = fastest(cfl).unwrap_or_else(|e| panic!("cfl {cfl}: {e}"));
            assert!(v < 0.3, "cfl {cfl} below the bound {bound}: a particle reached {v} m/s");
        }
        match fastest(2.1) {
            Ok(v) => assert!(v > 1.5, "cfl 2.1 above the bound {bound}: the waves should grow, fastest {v} m/s"),
            Err(e) => assert!(matches!(e, StepError::Diverged { .. }), "{e}"),
        }
    }
}
