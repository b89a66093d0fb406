//! Divergence-free SPH (DFSPH; Bender and Koschier 2015, 2017), the second fluid pressure solver
//! (`world.solver.pressure = "dfsph"`).
//!
//! The weakly compressible solver takes the pressure from a stiff equation of state, so its step is
//! bounded by the speed of sound. DFSPH solves for the pressures instead, each step, so that the
//! predicted density stays within `max_density_error` of the rest density and the velocity field is
//! divergence-free; its step is bounded by the flow speed (CFL), not by a speed of sound.
//!
//! # In the kick-drift-kick step
//! Over the two half kicks around step n + 1, a particle's velocity goes from v_{n+1/2} to
//! v_{n+3/2} = v_{n+1/2} + dt a_{n+1}, and x_{n+2} = x_{n+1} + dt v_{n+3/2}: the leapfrog is symplectic Euler
//! on the half-step velocities. So at the new positions x_{n+1}, after the non-pressure forces (viscosity,
//! elasticity, contact between solids, friction; `interaction::compute_forces` with the fluid pressure
//! zero), the fluid pressure is solved for on the velocity v = v_{n+1/2} (`State::velocity` then):
//!
//! 1. divergence-free solve (Bender and Koschier 2017, alg. 2): pressures P^v with
//!    Dδ_i/Dt = Σ_j (v*_i − v*_j)·∇W_ij = 0 for v* = v + dt a_p(P^v);
//! 2. constant-density solve (alg. 3): pressures P^ρ with the predicted number density
//!    δ*_i = δ_i + dt Σ_j (v*_i − v*_j)·∇W_ij = δ0, for v* = v + dt a_p(P^v) + dt (a_np + g) + dt a_p(P^ρ).
//!
//! The pressure that acts is P = P^v + P^ρ (the pair force is linear in P), through the pair term of
//! the weakly compressible solver, −(P_i V_i² + P_j V_j²) ∇W_ij (eq. 2, V = 1/δ), for every pair of a
//! fluid particle with any particle. It is exactly antisymmetric and the other particle gets its
//! negation, so Newton's third law holds pair by pair, and rigid and deformable bodies get the fluid's
//! push through their particles (eq. 8-9 sums) as with the weakly compressible solver.
//!
//! # Solids: pressure boundaries
//! Solids take part as boundary particles: they count in δ_i with their kernel weight, as every particle
//! does (the lattice sampling gives each the volume of a fluid particle), and move with their velocity
//! during the solve. A solid particle with fluid neighbours has a pressure unknown of its own (the
//! "pressure boundaries" of Band et al. 2018) with the constraint δ^b ≤ δ0, δ^b its own body's rest
//! number density plus the fluid's: the wall pushes fluid back where the fluid would compress it, with the
//! same symmetric pair term. (Mirroring the fluid's pressure onto the wall, as Akinci et al. 2012, left
//! fluid squeezed into the tank's bottom edges until it shot out.) Their contact pressure with other
//! solids keeps the equation of state, from the number density of the other solid bodies only
//! (`prepare`).
//!
//! # The iteration
//! Both solves are a projected, relaxed Jacobi iteration in κ_i = P_i V_i² (as IISPH/DFSPH): with only
//! κ_i changing, δ*_i changes by −dt² κ_i D_i, D_i = |Σ_j ∇W_ij|²/m_i + Σ_{j fluid} |∇W_ij|²/m_j for a
//! fluid particle (the DFSPH factor α_i = 1/D_i in number-density form), D_b = Σ_{j fluid} |∇W_bj|²/m_j for
//! a boundary particle (it does not move), so
//!
//! κ_i ← max(0, κ_i + ω (δ*_i − δ0)/(dt² D_i))   (density),   κ_i ← max(0, κ_i + ω (Dδ_i/Dt)/(dt D_i))   (divergence),
//!
//! ω = [`RELAXATION`] ([`BOUNDARY_RELAXATION`]), each step warm-started from [`WARM_START`] of the last
//! step's pressures where the constraint is violated. The iterates are accelerated by the Chebyshev
//! semi-iterative method (Golub and Varga 1961; on a projected Jacobi iteration as Wang 2015 does for
//! position-based dynamics): with κ̂^{k+1} the update above from κ^k,
//!
//! κ^{k+1} = max(0, ω_{k+1} (κ̂^{k+1} − κ^{k−1}) + κ^{k−1}),   ω_k = 1 for k < S, ω_S = 2/(2 − ρ²), ω_{k+1} = 4/(4 − ρ² ω_k),
//!
//! ρ = [`CHEBYSHEV_RHO`], S = [`CHEBYSHEV_START`] ([`chebyshev_weights`]): the first two updates are the
//! plain Jacobi ones (a solve of the fewest iterations is what it was without the acceleration), and the
//! later ones build the pressure's smooth part (the hydrostatic column), which a Jacobi iteration builds
//! slowly, in about half the iterations. The clamp keeps pressures non-negative (a
//! free-surface particle lacks neighbours: its deficit is no expansion to pull against). The divergence
//! solve acts only on fluid particles with at least [`MIN_DIVERGENCE_NEIGHBORS`] neighbours (Bender) and
//! boundary particles at rest density; a particle with D_i below [`MIN_FACTOR_FRACTION`] of a full
//! neighbourhood's takes no part.
//!
//! Errors, averaged over all fluid particles (summed in index order within fixed ranges of particles, the ranges in order: deterministic): density
//! ⟨max(δ*_i − δ0, 0)⟩/δ0; divergence dt ⟨max(Dδ_i/Dt, 0)⟩/δ0 (the density change it would cause in one
//! step). At least [`MIN_ITERATIONS`] and at most [`MAX_ITERATIONS`] iterations each; a solve stopped by the
//! cap leaves its error above the bound and counts in [`Report::capped_solves`].
//!
//! # How many density iterations: a ratchet
//! The constant-density solve does at least [`Report::density_floor`] iterations: the largest upper median
//! (the 5th smallest) of the counts of [`RECENT`] consecutive full-step density solves seen in the run
//! (the first evaluation, from no warm start, does not count; `world.settle` starts the run's count
//! afresh). So the count rises to what the flow has needed, a start-up spike left out (the bench cuboid's
//! first solves under its whole column take 100 and 76 iterations, then 2), and then stays. Why: after k
//! Jacobi iterations the pressure's smooth (hydrostatic) part is not converged, and how far it is depends on k, so a count that changes
//! from step to step changes the pressure with it. With the bare stop test the count follows the state the
//! last pressure left and the two feed each other: in the settled resting tank it alternated 16 / 10
//! iterations and the mean pressure 1065 / 895 Pa, a period-2 mode a probe would feel at half the step
//! rate. Any count that follows the state, even one that only decays slowly or in fractions of an
//! iteration, kept an oscillation of 0.6-4.4% there (a single drop by one iteration excites about 2%);
//! a count that does not change does not (docs/performance.md, "DFSPH's period-2 pressure mode, fixed").
//!
//! # Time step
//! The pressure no longer limits dt through a speed of sound: dt ≤ cfl · spacing / v, v the fastest speed
//! the scene is expected to reach (free fall over the height of the moving bodies, or the fastest initial
//! speed; `flow_limit`). The elastic and viscous limits stay (those forces are explicit), and so does
//! cfl · spacing / c where a rigid or deformable body can touch another solid (their contact keeps the
//! equation of state).

use glam::{Vec3, Vec3A};
use rayon::prelude::*;

use crate::desc::{MatterState, PressureSolver, SolverDesc};
use crate::model::{Body, Model, TimeStepLimits};
use crate::state::State;

mod pairs;
use pairs::{add_pressure_forces, apply_increment, divergence, divergence_of, factors, PairList};

const FLUID: MatterState = MatterState::Fluid;
const STATIC: MatterState = MatterState::Static;

/// Full-step density solves whose counts' upper median can raise [`Report::density_floor`].
pub const RECENT: usize = 8;

/// Particles of one range of a solve iteration's pass (`iterate`), whose error is summed in index order.
const ERROR_CHUNK: usize = crate::math::TREE_SUM_LEAF;

/// Fewest iterations of each solve (Bender and Koschier 2017).
pub const MIN_ITERATIONS: u32 = 2;
/// Most iterations of each solve: a solve that reaches it stops with its error above the bound and is
/// counted in [`Report::capped_solves`].
pub const MAX_ITERATIONS: u32 = 100;
/// The divergence-free solve acts on particles with at least this many neighbours within h: fewer is a
/// free-surface particle (a full neighbourhood at h = 2 spacings has about 33).
pub const MIN_DIVERGENCE_NEIGHBORS: u32 = 20;

/// Relaxation ω of the Jacobi update of fluid particles (κ_i += ω · violation / (dt² D_i)): a plain
/// Jacobi step (ω = 1) overshoots on the pressure's checkerboard modes and diverges slowly.
pub const RELAXATION: f32 = 0.5;
/// The same for boundary particles: several of them push on each fluid particle near a wall (1.0
/// diverges in the resting tank).
pub const BOUNDARY_RELAXATION: f32 = 0.5;
/// ρ of the Chebyshev acceleration (module doc, "The iteration"): the spectral radius it is tuned for.
/// Measured at 0.1% with S = 3 (docs/performance.md, "fewer density iterations"): 0.85 halves the density
/// iterations (bench cuboid 20.1 → 10.1 a step, settled resting tank 14 → 8, sloshing tank 8.5 → 4.8)
/// with the resting tank's mean pressure as steady as without it (0.007% step to step over 64 steps);
/// 0.8 let it alternate there (14.5%). The choice is touchy: with S = 2, 0.8 was steady and 0.85 / 0.9
/// wandered by 0.09% / 0.6%, and 0.95 let the cuboid's count leave its floor.
pub const CHEBYSHEV_RHO: f32 = 0.85;
/// The first update with a Chebyshev weight ω ≠ 1 (S in the module doc). With S = 2 (ρ 0.8) the solves of
/// the fewest iterations changed too, and `dfsph_box_floats_at_archimedes_depth`'s water line rose from
/// 0.670 to 0.733 of the box (its bound is 0.7).
pub const CHEBYSHEV_START: usize = 3;
// Update 1 has no κ^{k−1} yet (`kappa_before` holds the last solve's).
const _: () = assert!(CHEBYSHEV_START >= 2);
/// Fraction of the last step's pressure a solve starts from (where its constraint is violated), as in
/// Bender's implementation: the whole of it re-applies the impulse of a rebound; measured in the resting
/// tank, 1.0 gives 46 mm/s and 55% layer scatter at 2 s, 0.5 gives 8.5 mm/s and 11%.
pub const WARM_START: f32 = 0.5;

/// A particle takes part in a solve when its D_i m_i is at least this fraction of Σ |∇W|² over a full
/// lattice neighbourhood (`factors`).
pub const MIN_FACTOR_FRACTION: f32 = 0.05;

/// DFSPH's parameters (`Model::dfsph`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Largest average density error ρ/ρ0 − 1 of the constant-density solve.
    pub max_density_error: f32,
    /// Largest average density change per step dt (Dρ/Dt)/ρ0 left by the divergence-free solve.
    pub max_divergence_error: f32,
}

impl Settings {
    /// The settings of `world.solver` when it chooses DFSPH; `None` for the weakly compressible solver.
    pub fn from_desc(s: &SolverDesc) -> Option<Self> {
        (s.pressure == PressureSolver::Dfsph)
            .then_some(Settings { max_density_error: s.max_density_error, max_divergence_error: s.max_divergence_error })
    }
}

/// What the last solves did, and totals over the run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Report {
    /// Iterations of the last step's divergence-free and constant-density solves.
    pub divergence_iterations: u32,
    pub density_iterations: u32,
    /// Their errors when they stopped (see the module doc).
    pub divergence_error: f64,
    pub density_error: f64,
    /// Largest density error any solve stopped with.
    pub worst_density_error: f64,
    /// Solves that stopped at [`MAX_ITERATIONS`] with their error above the bound (either kind).
    pub capped_solves: u64,
    /// The fewest iterations the next density solve does (module doc, "a ratchet"): the largest upper
    /// median of [`RECENT`] consecutive full-step density counts since the run began (or its settling ended).
    pub density_floor: u32,
    /// The last [`RECENT`] full-step density counts, newest first.
    pub recent_density_iterations: [u32; RECENT],
    /// Steps solved (force evaluations), and the iterations of all of them.
    pub solves: u64,
    pub total_divergence_iterations: u64,
    pub total_density_iterations: u64,
}

impl std::fmt::Display for Report {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let per = |t: u64| t as f64 / self.solves.max(1) as f64;
        write!(
            f,
            "DFSPH: {} solves, {:.1} divergence and {:.1} density iterations per step, last density error {:.4}%, worst {:.4}%, {} solves stopped at the cap of {MAX_ITERATIONS} iterations",
            self.solves,
            per(self.total_divergence_iterations),
            per(self.total_density_iterations),
            self.density_error * 100.0,
            self.worst_density_error * 100.0,
            self.capped_solves
        )
    }
}

/// DFSPH's per-particle state (`State::dfsph`): the warm-start pressures, which move with their particles
/// when fluids are re-sorted, and the solve's scratch, sized at build (no allocation while stepping).
#[derive(Clone, Debug, Default)]
pub struct Solver {
    pub report: Report,
    /// Last step's pressures of the divergence-free and constant-density solves, Pa (fluid particles).
    pub divergence_pressure: Vec<f32>,
    pub density_pressure: Vec<f32>,
    /// Predicted velocities v* of every particle (solids: their velocity), 16-byte aligned (the pair
    /// loops' SIMD loads; each lane's arithmetic is the same IEEE operation as with `Vec3`).
    predicted: Vec<Vec3A>,
    /// 1/D_i (see the module doc), 0 for particles that take no part; the same or 0 for the
    /// divergence-free solve.
    factor: Vec<f32>,
    divergence_factor: Vec<f32>,
    /// κ_i = P_i V_i² of the solve in progress, and its change in the last iteration.
    kappa: Vec<f32>,
    increment: Vec<f32>,
    /// Σ_j (v*_i − v*_j)·∇W_ij.
    residual: Vec<f32>,
    /// Solid particles: the number density of their own body and the fluid (`prepare`).
    boundary_density: Vec<f32>,
    /// The step's pairs of the solves (`factors`).
    pairs: PairList,
    /// κ of the iteration before the last one (the Chebyshev acceleration's κ^{k−1}).
    kappa_before: Vec<f32>,
    /// Scratch of `permute`.
    scratch: Vec<f32>,
    /// Each [`ERROR_CHUNK`] particles' part of a solve's error (`iterate`).
    error_partials: Vec<f64>,
}

impl Solver {
    /// A solver for `n` particles (0 without DFSPH: nothing is allocated).
    pub fn new(n: usize) -> Self {
        Solver {
            report: Report::default(),
            divergence_pressure: vec![0.0; n],
            density_pressure: vec![0.0; n],
            predicted: vec![Vec3A::ZERO; n],
            factor: vec![0.0; n],
            divergence_factor: vec![0.0; n],
            kappa: vec![0.0; n],
            increment: vec![0.0; n],
            residual: vec![0.0; n],
            boundary_density: vec![0.0; n],
            pairs: PairList { gradient: Vec::new(), other: Vec::new(), start: vec![0; if n > 0 { n + 1 } else { 0 }], count: vec![0; n], particles: 0 },
            kappa_before: vec![0.0; n],
            scratch: vec![0.0; n],
            error_partials: vec![0.0; n.div_ceil(ERROR_CHUNK)],
        }
    }
}

/// `world.solver.max_density_error` and `max_divergence_error`: fractions in (0, 0.1]. Errors as (field,
/// message). Density diffusion (a weakly compressible remedy, on by default) is not used with DFSPH
/// (`build` sets its coefficient to 0); the scene reader rejects a scene that sets both.
pub fn check_settings(s: &SolverDesc) -> Result<(), (&'static str, String)> {
    for (v, field) in [(s.max_density_error, "world.solver.max_density_error"), (s.max_divergence_error, "world.solver.max_divergence_error")] {
        if !(v.is_finite() && v > 0.0 && v <= 0.1) {
            return Err((field, format!("must be a fraction in (0, 0.1] (0.001 is 0.1%), got {v}")));
        }
    }
    Ok(())
}

/// DFSPH's time step rule (see the module doc): the flow CFL limit cfl · spacing / v with `speed` = (v,
/// what sets it), and no speed-of-sound limit unless a rigid or deformable body can touch another solid.
pub(crate) fn flow_limit(limits: &mut TimeStepLimits, bodies: &[Body], speed: (f32, String), spacing: f32, cfl: f32) {
    let (v, why) = speed;
    limits.flow = Some((cfl.min(crate::model::ANALYSED_CFL) * spacing / v.max(1e-6), format!("{v:.3} m/s, {why}")));
    if !bodies.iter().any(|b| matches!(b.state, MatterState::Rigid | MatterState::Deformable)) {
        limits.sound = f32::INFINITY;
        limits.sound_body = None;
    }
}

/// Move the warm-start pressures with their particles: `keys[k].1` is the old index (within `range`) of
/// the particle now at `range.start + k` (`reorder::reorder_fluids`).
pub(crate) fn permute(solver: &mut Solver, keys: &[(u64, u32)], range: std::ops::Range<usize>) {
    if solver.scratch.is_empty() {
        return;
    }
    for data in [&mut solver.divergence_pressure, &mut solver.density_pressure] {
        let src = &data[range.clone()];
        let tmp = &mut solver.scratch[..range.len()];
        tmp.par_iter_mut().zip(keys.par_iter()).for_each(|(t, &(_, k))| *t = src[k as usize]);
        data[range.clone()].copy_from_slice(tmp);
    }
}

/// After the density pass, with DFSPH: fluid pressure zero for the non-pressure force pass; each solid
/// particle's contact pressure from the equation of state of its number density without the fluid's
/// part (the fluid pushes through the solved pressure), and its boundary density δ^b = own body + fluid
/// (what the solve keeps at δ0; other solid bodies are left to the contact pressure). δ_i itself (its
/// volume) is kept.
pub fn prepare(model: &Model, state: &mut State) {
    if model.solver.dfsph.is_none() {
        return;
    }
    let (k, inv_d0, b) = (&model.solver.kernel, 1.0 / model.solver.rest_number_density, model.solver.stiffness);
    let (kind, pos, delta, grid, own) = (&model.particle_state, &state.position, &state.number_density, &state.grid, &state.bonds.own_number_density);
    state.pressure.par_iter_mut().zip(state.dfsph.boundary_density.par_iter_mut()).enumerate().with_min_len(1024).for_each(|(i, (p, db))| {
        if kind[i] == FLUID {
            (*p, *db) = (0.0, 0.0);
            return;
        }
        let xi = pos[i];
        let fluid: f32 = grid.neighbors(i).iter().filter(|&&j| kind[j as usize] == FLUID).map(|&j| k.w((xi - pos[j as usize]).length())).sum();
        *p = (b * ((delta[i] - fluid) * inv_d0 - 1.0)).max(0.0);
        *db = own[i] + fluid;
    });
}

/// Which constraint a solve enforces.
#[derive(Clone, Copy, PartialEq)]
enum Constraint {
    Divergence,
    Density,
}

/// After the non-pressure force pass, with DFSPH: solve the pressure (divergence-free, then constant
/// density), write the fluid's to `State::pressure`, and add its pair forces to `State::force` (fluid
/// particles and their solid neighbours). `kick` is the fraction of dt the next kick gives these forces
/// before the drift: 1 in a step, ½ at the first evaluation (the first half kick alone moves the
/// particles). Nothing for the weakly compressible solver.
pub fn solve(model: &Model, state: &mut State, kick: f32) {
    let Some(settings) = model.solver.dfsph else { return };
    let fluid_count = model.particles_per_state()[MatterState::Fluid.code() as usize];
    if fluid_count == 0 {
        return;
    }
    let mut sv = std::mem::take(&mut state.dfsph);
    let dt = model.solver.dt;
    let kick_dt = kick * dt;
    factors(model, state, &mut sv);
    // 1. Divergence-free: v* = v + dt a_p(P^v).
    sv.predicted.par_iter_mut().zip(state.velocity.par_iter()).with_min_len(1024).for_each(|(p, v)| *p = Vec3A::from(*v));
    let (div_it, div_err) = iterate(model, state, &mut sv, Constraint::Divergence, settings.max_divergence_error, fluid_count, kick_dt, MIN_ITERATIONS);
    // 2. Constant density: v* += dt (a_np + g), then + dt a_p(P^ρ).
    let (kind, mass, force, g) = (&model.particle_state, &model.mass, &state.force, model.solver.gravity);
    sv.predicted.par_iter_mut().enumerate().with_min_len(1024).for_each(|(i, v)| {
        if kind[i] == FLUID {
            *v += Vec3A::from((force[i] / mass[i] + g) * kick_dt);
        }
    });
    let least = sv.report.density_floor.max(MIN_ITERATIONS);
    let (den_it, den_err) = iterate(model, state, &mut sv, Constraint::Density, settings.max_density_error, fluid_count, kick_dt, least);
    // The κ = P V² that acts, P = P^v + P^ρ (fluid and boundary), and its pair forces.
    let (pv, pr, delta) = (&sv.divergence_pressure, &sv.density_pressure, &state.number_density);
    state.pressure.par_iter_mut().zip(sv.kappa.par_iter_mut()).enumerate().with_min_len(1024).for_each(|(i, (p, kp))| {
        let v = 1.0 / delta[i];
        *kp = (pv[i] + pr[i]) * (v * v);
        if kind[i] == FLUID {
            *p = pv[i] + pr[i];
        }
    });
    add_pressure_forces(model, state, &sv.pairs, &sv.kappa);
    let r = &mut sv.report;
    r.divergence_iterations = div_it;
    r.density_iterations = den_it;
    r.divergence_error = div_err;
    r.density_error = den_err;
    r.worst_density_error = r.worst_density_error.max(den_err);
    r.capped_solves += (div_it >= MAX_ITERATIONS && div_err > settings.max_divergence_error as f64) as u64
        + (den_it >= MAX_ITERATIONS && den_err > settings.max_density_error as f64) as u64;
    if kick == 1.0 {
        r.recent_density_iterations.copy_within(0..RECENT - 1, 1);
        r.recent_density_iterations[0] = den_it;
        r.density_floor = r.density_floor.max(upper_median(r.recent_density_iterations));
    }
    r.solves += 1;
    r.total_divergence_iterations += div_it as u64;
    r.total_density_iterations += den_it as u64;
    state.dfsph = sv;
}

/// The 5th smallest of 8 counts (the ratchet's statistic; the GPU's `upper_median` in dfsph.wgsl).
pub fn upper_median(mut counts: [u32; RECENT]) -> u32 {
    counts.sort_unstable();
    counts[RECENT / 2]
}

/// The least D_i m_i of a particle that takes part in a solve: [`MIN_FACTOR_FRACTION`] of Σ |∇W|² over a
/// full neighbourhood on the sampling lattice. A particle whose D_i is far below it (neighbours only near
/// the edge of the support, where ∇W vanishes) takes no part, or its 1/D_i would turn round-off into huge
/// pressures.
pub fn factor_floor(k: &crate::solver::kernel::Kernel, spacing: f32) -> f32 {
    let n = (k.h / spacing).ceil() as i32;
    let mut lattice = 0.0f32;
    for (x, y, z) in (-n..=n).flat_map(|x| (-n..=n).flat_map(move |y| (-n..=n).map(move |z| (x, y, z)))) {
        lattice += k.gradient(Vec3::new(x as f32, y as f32, z as f32) * spacing).length_squared();
    }
    MIN_FACTOR_FRACTION * lattice
}

/// One projected Jacobi solve of `constraint` on `sv.predicted`, warm-started from the last step's
/// pressures (which it then replaces), of at least `least` iterations. Returns (iterations, error at the end).
#[allow(clippy::too_many_arguments)]
fn iterate(model: &Model, state: &State, sv: &mut Solver, constraint: Constraint, bound: f32, fluid_count: usize, kick_dt: f32, least: u32) -> (u32, f64) {
    let dt = model.solver.dt;
    let (kind, delta) = (&model.particle_state, &state.number_density);
    let d0 = model.solver.rest_number_density;
    let bd = &sv.boundary_density;
    // The constrained density: a fluid particle's own, a boundary particle's own body + fluid.
    let density = |i: usize| if kind[i] == FLUID { delta[i] } else { bd[i] };
    let warm = match constraint {
        Constraint::Divergence => &mut sv.divergence_pressure,
        Constraint::Density => &mut sv.density_pressure,
    };
    let factor = match constraint {
        Constraint::Divergence => &sv.divergence_factor,
        Constraint::Density => &sv.factor,
    };
    // Each particle's violation: predicted compression, or the density change of one step.
    let violation = |i: usize, res: f32| -> f32 {
        match constraint {
            Constraint::Density => density(i) + dt * res - d0,
            Constraint::Divergence => dt * res,
        }
    };
    // Warm start (as Bender's implementation): part of the last step's κ = P V², where the constraint
    // is violated now (a fluid at rest under gravity needs the same pressure every step; a rebound does not).
    divergence(&sv.pairs, &sv.predicted, &mut sv.residual);
    let res = &sv.residual;
    sv.kappa.par_iter_mut().zip(sv.increment.par_iter_mut()).enumerate().with_min_len(1024).for_each(|(i, (kp, inc))| {
        let v = 1.0 / delta[i];
        *kp = if factor[i] > 0.0 && violation(i, res[i]) > 0.0 { WARM_START * warm[i] * (v * v) } else { 0.0 };
        *inc = *kp;
    });
    apply_increment(model, &sv.pairs, &sv.increment, &mut sv.predicted, kick_dt);
    let weights = chebyshev_weights();
    // One error share per range (sized at build; a state whose particle count changed gets it here once).
    let ranges = state.particle_count().div_ceil(ERROR_CHUNK);
    if sv.error_partials.len() != ranges {
        sv.error_partials.resize(ranges, 0.0);
    }
    let mut iterations = 0;
    let error = loop {
        // One pass per particle range: the residual Σ_j (v*_i − v*_j)·∇W_ij, its share of the error, and
        // update k + 1 (1-based; the first ones, of weight 1, take no κ^{k−1}) written over κ^{k−1} in
        // `kappa_before`, with its increment: if the error then stops the solve, κ^k in `kappa` is what it
        // leaves, else the two swap. (Three passes before: the residual, the error's sum, the update.)
        let om = weights[(iterations as usize + 1).min(MAX_ITERATIONS as usize)];
        let (kappa, pairs, predicted) = (&sv.kappa, &sv.pairs, &sv.predicted);
        let chunks = sv.kappa_before.par_chunks_mut(ERROR_CHUNK).zip(sv.increment.par_chunks_mut(ERROR_CHUNK));
        chunks.zip(sv.error_partials.par_iter_mut()).enumerate().for_each(|(c, ((next, inc), part))| {
            let base = c * ERROR_CHUNK;
            let mut sum = 0.0f64;
            for (m, (next, inc)) in next.iter_mut().zip(inc.iter_mut()).enumerate() {
                let i = base + m;
                let res = divergence_of(pairs, predicted, i);
                let (f, kp, before) = (factor[i], kappa[i], *next);
                if f == 0.0 {
                    (*inc, *next) = (-kp, 0.0);
                    continue;
                }
                let v = violation(i, res);
                let fluid = kind[i] == FLUID;
                if fluid {
                    sum += v.max(0.0) as f64;
                }
                let w = if fluid { RELAXATION } else { BOUNDARY_RELAXATION };
                let mut k1 = (kp + w * v * f / (dt * kick_dt)).max(0.0);
                if om != 1.0 {
                    k1 = (om * (k1 - before) + before).max(0.0);
                }
                (*inc, *next) = (k1 - kp, k1);
            }
            *part = sum;
        });
        // The ranges' sums in order: the same error whatever the threads.
        let error = sv.error_partials.iter().sum::<f64>() / (d0 as f64 * fluid_count as f64);
        if iterations >= MAX_ITERATIONS || (iterations >= least && error <= bound as f64) {
            break error;
        }
        std::mem::swap(&mut sv.kappa, &mut sv.kappa_before);
        apply_increment(model, &sv.pairs, &sv.increment, &mut sv.predicted, kick_dt);
        iterations += 1;
    };
    let kappa = &sv.kappa;
    warm.par_iter_mut().enumerate().with_min_len(1024).for_each(|(i, p)| *p = kappa[i] * delta[i] * delta[i]);
    (iterations, error)
}

/// The Chebyshev weights ω_k of update k = 1..=[`MAX_ITERATIONS`] (module doc; index 0 unused, 1): 1 below
/// S = [`CHEBYSHEV_START`], ω_S = 2/(2 − ρ²), ω_{k+1} = 4/(4 − ρ² ω_k), ρ = [`CHEBYSHEV_RHO`]. The GPU's
/// update pass reads this table (tactus-gpu dfsph.rs), so both weigh alike bit for bit.
pub fn chebyshev_weights() -> [f32; MAX_ITERATIONS as usize + 1] {
    let r2 = CHEBYSHEV_RHO * CHEBYSHEV_RHO;
    let mut w = [1.0f32; MAX_ITERATIONS as usize + 1];
    w[CHEBYSHEV_START] = 2.0 / (2.0 - r2);
    for k in CHEBYSHEV_START + 1..w.len() {
        w[k] = 4.0 / (4.0 - r2 * w[k - 1]);
    }
    w
}
