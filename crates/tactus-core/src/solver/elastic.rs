//! Corotated SPH elasticity (eq. 4-6; Becker, Ihmsen and Teschner 2009), and tearing (bond fracture).
//!
//! Stage 1 and 2 for each deformable particle i:
//! - moment matrix F_i = Σ_j x_ji ⊗ g_ij over the live reference bonds (g_ij: corrected kernel gradient
//!   weights of the rest shape), its rotation R_i by polar decomposition (warm-started);
//! - displacement gradient of the locally rotated displacement, ∇ū_i = R_iᵀ F_i − I (eq. 4);
//! - Green-Saint-Venant strain ε = ½(∇ū + ∇ūᵀ + ∇ūᵀ∇ū), linear stress σ = λ tr(ε) I + 2μ ε;
//! - the stress term V_i R_i (I + ∇ū_i) σ_i of eq. 5, stored for the force pass.
//!
//! Force pass (eq. 5-6, symmetrized): f_i = Σ_j (S_i g_ij − S_j g_ji) with S = V R (I + ∇ū) σ, which is
//! −∂U/∂x_i of the strain energy U = Σ_i V_i ε_i : σ_i / 2 and so conserves linear momentum exactly.
//!
//! Tearing ([`tear`]): a body whose material sets `tear_strain` loses, for good, every reference bond whose
//! strain ε_ij = |x0_ij + ū_ij| / |x0_ij| − 1 exceeds it, with ū_ij = R_iᵀ x_ij − x0_ij the corotated
//! displacement of the bond (since R_i is a rotation this is |x_ij| / |x0_ij| − 1: the same seen from
//! either end, and blind to rigid motion). With `tear_stress` a bond also breaks when the normal stress of
//! its particle along it, n0ᵀ σ_i n0 (n0 = x0_ij / |x0_ij|), exceeds that. Both ends of a broken bond then
//! rebuild their kernel gradient correction L = M⁻ᵀ from the bonds they keep, so that the strain of what
//! remains is still exact for linear displacement fields and a torn body has no spurious rest stress. A
//! particle whose remaining bonds no longer give an invertible moment matrix M (|det M| ≤
//! [`MIN_MOMENT_DET`], the same test as at build: one or two bonds, or bonds in one plane), or only a
//! correction worse conditioned than a box corner's ([`MAX_TORN_CORRECTION`]), loses them all
//! and becomes a free particle of its body: no elastic force, pressure and viscosity with every particle
//! near it (its own body's included), its body's rest density and viscosity.

use glam::{Mat3, Mat3A, Quat, Vec3, Vec3A};
use rayon::prelude::*;

use crate::desc::MatterState;
use crate::math::{extract_rotation, outer};
use crate::model::{Body, Bond, Model};
use crate::solver::neighbors::NO_GROUP;
use crate::state::State;

/// Polar decomposition iterations per step (warm-started, so few are needed).
const POLAR_ITERATIONS: usize = 20;

/// A moment matrix M_i = Σ_j x⁰_ji ⊗ V ∇W(x⁰_i − x⁰_j) with |det M_i| at or below this is degenerate: at
/// build the particle keeps uncorrected gradients (L = I), after a tear it is freed.
pub const MIN_MOMENT_DET: f32 = 1e-3;

/// After a tear, a particle whose correction would exceed this Frobenius norm, ‖M_i⁻¹‖ (against ≈ 1.7 inside
/// a body and 5.2 at the corner of a box sampled at h = 2 × spacing), is freed: its few remaining bonds
/// would amplify every displacement (stiff, unstable at the step the body was built for).
pub const MAX_TORN_CORRECTION: f32 = 8.0;

/// The kernel gradient correction L_i = M_i⁻ᵀ of a moment matrix, `None` where M_i is degenerate.
pub fn kernel_correction(m: Mat3) -> Option<Mat3> {
    (m.determinant().abs() > MIN_MOMENT_DET).then(|| m.inverse().transpose())
}

/// The tearing thresholds of a body: (strain, normal stress in Pa; infinite when not set).
fn tear_thresholds(body: &Body) -> Option<(f32, f32)> {
    let m = &body.material;
    match (body.state, m.tear_strain) {
        (MatterState::Deformable, Some(e)) => Some((e, m.tear_stress.unwrap_or(f32::INFINITY))),
        _ => None,
    }
}

/// What tearing changes of the reference bonds, per particle. Built from the model's rest bonds; only a
/// body with `tear_strain` ever changes it. No allocation after build: a broken bond is moved past the
/// end of its particle's live bonds, in the slots the model gave it.
#[derive(Clone, Debug)]
pub struct LiveBonds {
    /// `Model::bonds`, with the weights rebuilt after tears: particle i's live bonds are
    /// `bonds[model.bond_start[i]..end[i]]`, its broken ones follow up to `bond_start[i + 1]`.
    pub(crate) bonds: Vec<Bond>,
    pub(crate) end: Vec<u32>,
    /// |x⁰_j − x⁰_i|² of each slot of `bonds` (moved with it), for the stretch test of the stress pass.
    rest_length2: Vec<f32>,
    /// G_i = Σ_j g_ij over the live bonds (eq. 6 regrouped).
    pub(crate) gradient_sum: Vec<Vec3>,
    /// A solid particle's own-body number density at rest (self included) over its live bonds
    /// (`fluid::compute_density`): W(0) for a freed particle, which sums its own body live instead.
    pub(crate) own_number_density: Vec<f32>,
    /// Neighbour-search pair group (`Model::pair_group`; [`NO_GROUP`] once freed, so that a freed
    /// particle meets its own body's particles).
    pub(crate) pair_group: Vec<u32>,
    /// Scratch: some bond of the particle is over a threshold (stress pass) / its bonds changed (tear).
    over: Vec<bool>,
    dirty: Vec<bool>,
    /// Bonds broken so far (a pair counts once), and particles freed.
    pub broken: u64,
    pub freed: u64,
}

impl LiveBonds {
    pub fn new(model: &Model) -> Self {
        let n = model.particle_count();
        let rest_length2 = (0..n)
            .flat_map(|i| model.bonds_of(i).iter().map(move |b| rest_vector(model, i, b).length_squared()))
            .collect();
        Self {
            bonds: model.bonds.clone(),
            end: model.bond_start[1..].to_vec(),
            rest_length2,
            gradient_sum: model.bond_gradient_sum.clone(),
            own_number_density: model.own_number_density.clone(),
            pair_group: model.pair_group.clone(),
            over: vec![false; n],
            dirty: vec![false; n],
            broken: 0,
            freed: 0,
        }
    }

    /// The live bonds of particle i.
    #[inline(always)]
    pub fn of<'a>(&'a self, model: &Model, i: usize) -> &'a [Bond] {
        &self.bonds[model.bond_start[i] as usize..self.end[i] as usize]
    }

    /// Whether deformable particle i has been freed by tearing.
    pub fn is_free(&self, model: &Model, i: usize) -> bool {
        model.particle_state[i] == MatterState::Deformable && self.pair_group[i] == NO_GROUP
    }

    /// Particle i's bond slots `bonds()[model.bonds().start[i]..end()[i]]` are its live bonds (in the order
    /// the CPU sums them), those up to the next particle's start its broken ones (for a device copy).
    pub fn bonds(&self) -> &[Bond] {
        &self.bonds
    }

    /// The end of each particle's live bonds in [`LiveBonds::bonds`].
    pub fn end(&self) -> &[u32] {
        &self.end
    }

    /// G_i = Σ_j g_ij over the live bonds.
    pub fn gradient_sum(&self) -> &[Vec3] {
        &self.gradient_sum
    }

    /// A solid particle's own-body rest number density over its live bonds (W(0) once freed).
    pub fn own_number_density(&self) -> &[f32] {
        &self.own_number_density
    }

    /// The neighbour-search pair group of each particle ([`NO_GROUP`] once freed).
    pub fn pair_group(&self) -> &[u32] {
        &self.pair_group
    }

    /// Broken bonds of the particles of `range` (each pair once when `range` holds both ends).
    pub fn broken_in(&self, model: &Model, range: std::ops::Range<usize>) -> u64 {
        let half: u64 = range.map(|i| (model.bond_start[i + 1] - self.end[i]) as u64).sum();
        half / 2
    }
}

/// F_i = Σ_j x_ji ⊗ g_ij over `bonds` (eq. 4), in 4-wide vectors (the operations of `math::outer` and
/// `Mat3` addition, so the same values). With `TEAR`, also whether some bond is stretched past its
/// `limit`: |x_ji|² > `stretch2` |x⁰_ji|² (`rest_length2` of the same slots), the strain test of
/// [`over_threshold`] with the same operations.
#[inline(always)]
fn moment<const TEAR: bool>(pos: &[Vec3], i: usize, bonds: &[Bond], rest_length2: &[f32], stretch2: f32) -> (Mat3A, bool) {
    let xi = Vec3A::from(pos[i]);
    let mut f = Mat3A::ZERO;
    let mut stretched = false;
    for (k, b) in bonds.iter().enumerate() {
        let d = Vec3A::from(pos[b.j as usize]) - xi;
        let g = b.g_ij;
        f += Mat3A::from_cols(d * g.x, d * g.y, d * g.z);
        if TEAR {
            stretched |= d.length_squared() > stretch2 * rest_length2[k];
        }
    }
    (f, stretched)
}

/// From F_i and R_i: (R_i, ∇ū_i, σ_i) of eq. 4-5.
///
/// With the Green-Saint-Venant strain R_i cancels: I + ∇ū = Rᵀ F, so 2ε = (RᵀF)ᵀ(RᵀF) − I = FᵀF − I and
/// the stress term R (I + ∇ū) σ = F σ, for any rotation R (RᵀR = I), the polar one or not. The elastic
/// sub-steps therefore keep the step's R_i (`stress_pass`): the same force, up to rounding.
#[inline(always)]
fn corotated_stress(f: &Mat3A, q: Quat, lambda: f32, mu: f32) -> (Mat3A, Mat3A, Mat3A) {
    let rot = Mat3A::from_quat(q);
    let grad_u = rot.transpose() * *f - Mat3A::IDENTITY;
    let strain = (grad_u + grad_u.transpose() + grad_u.transpose() * grad_u) * 0.5;
    let trace = strain.x_axis.x + strain.y_axis.y + strain.z_axis.z;
    let stress = Mat3A::from_diagonal(Vec3::splat(lambda * trace)) + strain * (2.0 * mu);
    (rot, grad_u, stress)
}

/// x⁰_j − x⁰_i of the bond from i to `b.j` (deformable particles keep their index: `reorder.rs` sorts fluids only).
#[inline(always)]
fn rest_vector(model: &Model, i: usize, b: &Bond) -> Vec3 {
    model.rest_position[b.j as usize] - model.rest_position[i]
}

/// Whether a bond of particle i (at `xi`, normal stress tensor `sigma`) to j (at `xj`), `rest` = x⁰_j − x⁰_i,
/// is over the thresholds.
#[inline(always)]
fn over_threshold(rest: Vec3, xi: Vec3, xj: Vec3, sigma: &Mat3A, (max_strain, max_stress): (f32, f32)) -> bool {
    // The bond's engineering strain |x_ij| / |x⁰_ij| − 1 over ε_max, without its two square roots and division (this runs on every bond of a
    // tearing body every step): |x_ij|² > (1 + ε_max)² |x⁰_ij|², the same test for ε_max > −1.
    let stretch = 1.0 + max_strain;
    if (xj - xi).length_squared() > stretch * stretch * rest.length_squared() {
        return true;
    }
    max_stress.is_finite() && stress_over(rest, sigma, max_stress)
}

/// The stress test of [`over_threshold`]: n0ᵀ σ n0 > `max_stress`, n0 = x⁰_ji / |x⁰_ji|.
#[inline(always)]
fn stress_over(rest: Vec3, sigma: &Mat3A, max_stress: f32) -> bool {
    let n = Vec3A::from(rest.normalize());
    n.dot(*sigma * n) > max_stress
}

/// Stages 1-2 for deformable particles: corotation R_i and the stress term of eq. 5; for tearing bodies,
/// also flags the particles with a bond over its thresholds (broken by [`tear`]).
pub fn compute_stress(model: &Model, state: &mut State) {
    stress_pass(model, state, false);
}

/// [`compute_stress`]'s pass. With `substep` (the elastic sub-steps) the rotation R_i is the one the
/// step's own pass left (no polar decomposition: it cancels from the stress term, see
/// [`corotated_stress`]), and the bonds' strain and stress tests are skipped and the flags left as they
/// are (no tear test reads a sub-step's stress).
fn stress_pass(model: &Model, state: &mut State, substep: bool) {
    let State { position: pos, rotation, stress, bonds: live, .. } = state;
    let LiveBonds { bonds, end, over, rest_length2, .. } = live;
    let (bonds, end, pos, rest_length2) = (&*bonds, &*end, &*pos, &*rest_length2);
    for body in model.bodies.iter().filter(|b| b.state == MatterState::Deformable) {
        let (lambda, mu) = body.lame();
        let tear = if substep { None } else { tear_thresholds(body) };
        let stretch2 = tear.map_or(0.0, |(e, _)| (1.0 + e) * (1.0 + e));
        let v0 = model.solver.rest_volume;
        let r = body.particles.clone();
        rotation[r.clone()]
            .par_iter_mut()
            .zip(stress[r.clone()].par_iter_mut())
            .zip(over[r.clone()].par_iter_mut())
            .enumerate()
            .with_min_len(256)
            .for_each(|(k, ((q, s), over))| {
                let i = r.start + k;
                let slots = model.bond_start[i] as usize..end[i] as usize;
                let (mine, lengths) = (&bonds[slots.clone()], &rest_length2[slots]);
                // The strain test of every bond (`over_threshold`) in the moment's loop.
                let (f, stretched) =
                    if tear.is_some() { moment::<true>(pos, i, mine, lengths, stretch2) } else { moment::<false>(pos, i, mine, lengths, 0.0) };
                if !substep {
                    *q = extract_rotation(&f, *q, POLAR_ITERATIONS);
                }
                let (rot, grad_u, sigma) = corotated_stress(&f, *q, lambda, mu);
                *s = rot * (Mat3A::IDENTITY + grad_u) * sigma * v0;
                if let Some((_, max_stress)) = tear {
                    *over = stretched
                        || max_stress.is_finite() && mine.iter().any(|b| stress_over(rest_vector(model, i, b), &sigma, max_stress));
                }
            });
    }
}

/// Break bond `k` (an index into `live.bonds`) of particle i on both ends.
fn break_bond(model: &Model, live: &mut LiveBonds, i: usize, k: usize) {
    let b = live.bonds[k];
    let j = b.j as usize;
    let remove = |live: &mut LiveBonds, p: usize, k: usize| {
        let last = live.end[p] as usize - 1;
        live.bonds.swap(k, last);
        live.rest_length2.swap(k, last);
        live.end[p] -= 1;
        live.dirty[p] = true;
    };
    remove(live, i, k);
    let kj = (model.bond_start[j] as usize..live.end[j] as usize)
        .find(|&m| live.bonds[m].j as usize == i)
        .expect("reference bonds are symmetric");
    remove(live, j, kj);
    let w = model.solver.kernel.w(rest_vector(model, i, &b).length());
    live.own_number_density[i] -= w;
    live.own_number_density[j] -= w;
    live.broken += 1;
}

/// Rebuild the kernel gradient correction of particle i from its live bonds (g_ij on its bonds, g_ij as
/// seen from each j, G_i), or free it when they no longer span space. Returns whether it was freed.
fn rebuild_correction(model: &Model, live: &mut LiveBonds, i: usize) -> bool {
    if live.pair_group[i] == NO_GROUP {
        return false; // already free
    }
    let (k, v) = (&model.solver.kernel, model.solver.rest_volume);
    let range = model.bond_start[i] as usize..live.end[i] as usize;
    let mut m = Mat3::ZERO;
    for b in &live.bonds[range.clone()] {
        let rest = rest_vector(model, i, b);
        m += outer(rest, k.gradient(-rest) * v);
    }
    let l = kernel_correction(m).filter(|l| {
        let norm2 = l.x_axis.length_squared() + l.y_axis.length_squared() + l.z_axis.length_squared();
        norm2 <= MAX_TORN_CORRECTION * MAX_TORN_CORRECTION
    });
    let Some(l) = l else {
        while live.end[i] as usize > model.bond_start[i] as usize {
            break_bond(model, live, i, live.end[i] as usize - 1);
        }
        live.gradient_sum[i] = Vec3::ZERO;
        live.own_number_density[i] = k.w(0.0);
        live.pair_group[i] = NO_GROUP;
        live.freed += 1;
        return true;
    };
    let mut sum = Vec3::ZERO;
    for m in range {
        let b = live.bonds[m];
        let g = l * (k.gradient(-rest_vector(model, i, &b)) * v);
        live.bonds[m].g_ij = g;
        sum += g;
        let j = b.j as usize;
        let kj = (model.bond_start[j] as usize..live.end[j] as usize)
            .find(|&n| live.bonds[n].j as usize == i)
            .expect("reference bonds are symmetric");
        live.bonds[kj].g_ji = g;
    }
    live.gradient_sum[i] = sum;
    false
}

/// Break the bonds flagged by [`compute_stress`] that are over their thresholds, rebuild the corrections
/// of every particle that lost one, free those left degenerate, and recompute the stress terms of the
/// bodies that tore. Sequential and in index order (tears are rare events), so deterministic. Returns
/// whether a particle was freed (its pair group changed: the neighbour lists must be rebuilt).
pub fn tear(model: &Model, state: &mut State) -> bool {
    let mut torn = false;
    let mut freed = false;
    for body in model.bodies.iter() {
        let Some(t) = tear_thresholds(body) else { continue };
        let (lambda, mu) = body.lame();
        let r = body.particles.clone();
        if !state.bonds.over[r.clone()].iter().any(|&o| o) {
            continue;
        }
        let (pos, live) = (&state.position, &mut state.bonds);
        for i in r.clone() {
            if !std::mem::take(&mut live.over[i]) {
                continue;
            }
            let sigma = if t.1.is_finite() {
                let f = moment::<false>(pos, i, live.of(model, i), &[], 0.0).0;
                corotated_stress(&f, state.rotation[i], lambda, mu).2
            } else {
                Mat3A::ZERO
            };
            let mut k = model.bond_start[i] as usize;
            while k < live.end[i] as usize {
                let b = live.bonds[k];
                if over_threshold(rest_vector(model, i, &b), pos[i], pos[b.j as usize], &sigma, t) {
                    // The last live bond moves into slot k: look at it next.
                    break_bond(model, live, i, k);
                } else {
                    k += 1;
                }
            }
        }
        // Corrections, until no particle is left degenerate (freeing one dirties its partners).
        loop {
            let mut again = false;
            for i in r.clone() {
                if std::mem::take(&mut live.dirty[i]) && rebuild_correction(model, live, i) {
                    again = true;
                    freed = true;
                }
            }
            if !again {
                break;
            }
        }
        torn = true;
    }
    if torn {
        // Stress terms with the rebuilt weights (rotations stay warm-started, so this is cheap).
        compute_stress(model, state);
        state.bonds.over.fill(false);
    }
    freed
}

/// Whether some body tears (`tear_strain` set on a deformable body).
pub fn tears(model: &Model) -> bool {
    model.bodies.iter().any(|b| tear_thresholds(b).is_some())
}

/// [`tear`] for a backend whose stress pass ran elsewhere (the GPU): flags, as [`compute_stress`] does, the
/// particles of the tearing bodies with a bond over its thresholds, at the state's positions and with its
/// rotations as that pass left them (σ_i from F_i and R_i, no new polar decomposition), then
/// breaks bonds and rebuilds corrections exactly as the CPU step does. Only the tearing bodies' positions
/// and rotations are read. Returns whether a bond broke (the live bonds then changed).
pub fn tear_after_stress(model: &Model, state: &mut State) -> bool {
    let before = state.bonds.broken;
    let mut any = false;
    for body in model.bodies.iter() {
        let Some(t) = tear_thresholds(body) else { continue };
        let (lambda, mu) = body.lame();
        let State { position: pos, rotation, bonds: live, .. } = &mut *state;
        let LiveBonds { bonds, end, over, .. } = live;
        for i in body.particles.clone() {
            let mine = &bonds[model.bond_start[i] as usize..end[i] as usize];
            let sigma = if t.1.is_finite() {
                corotated_stress(&moment::<false>(pos, i, mine, &[], 0.0).0, rotation[i], lambda, mu).2
            } else {
                Mat3A::ZERO
            };
            over[i] = mine.iter().any(|b| over_threshold(rest_vector(model, i, b), pos[i], pos[b.j as usize], &sigma, t));
            any |= over[i];
        }
    }
    if any {
        tear(model, state);
    }
    state.bonds.broken != before
}

/// Elastic force (eq. 6) and internal viscous damping on deformable particle i.
///
/// Elastic: f_i = Σ_j (S_i g_ij − S_j g_ji) = S_i G_i − Σ_j S_j g_ji with G_i = Σ_j g_ij precomputed, one
/// matrix-vector product per bond instead of two. Damping: the viscosity force of eq. 3 over the live
/// reference bonds, μ V⁰² (v_j − v_i) ∇²W(|x_i − x_j|) (bonded pairs are not in the neighbour lists).
#[inline(always)]
pub fn elastic_force(model: &Model, state: &State, i: usize) -> Vec3 {
    let (f, damping) = bond_forces::<true>(model, state, i);
    (f + damping).into()
}

/// [`elastic_force`]'s two parts: (elastic, damping; the damping zero without `DAMPING`, which then reads
/// neither positions nor velocities, only the stress terms).
///
/// In 4-wide vectors (`Mat3A`, `Vec3A`: the same operations as in `Mat3`, `Vec3`, so the same values), the
/// positions and velocities read from the force pass's packed `pair_terms` (exact copies of both).
#[inline(always)]
fn bond_forces<const DAMPING: bool>(model: &Model, state: &State, i: usize) -> (Vec3A, Vec3A) {
    let (stress, terms) = (&state.stress, &state.pair_terms);
    let mu = model.viscosity[i] * model.solver.rest_volume * model.solver.rest_volume;
    let mut f = mat_vec(&stress[i], state.bonds.gradient_sum[i]);
    let bonds = state.bonds.of(model, i);
    if DAMPING && mu > 0.0 {
        // The w lanes (P V², V) are ignored: only the x, y, z lanes are summed and measured.
        let (xi, vi) = (Vec3A::from_vec4(terms[i].xp), Vec3A::from_vec4(terms[i].vv));
        let k = &model.solver.kernel;
        let mut damping = Vec3A::ZERO;
        for b in bonds {
            let (j, t) = (b.j as usize, &terms[b.j as usize]);
            f -= mat_vec(&stress[j], b.g_ji);
            damping += (Vec3A::from_vec4(t.vv) - vi) * k.laplacian((Vec3A::from_vec4(t.xp) - xi).length());
        }
        (f, damping * mu)
    } else {
        for b in bonds {
            f -= mat_vec(&stress[b.j as usize], b.g_ji);
        }
        (f, Vec3A::ZERO)
    }
}

/// With elastic sub-steps (`SolverParams::elastic_substeps` > 1), at the step's end (after the force
/// pass): the elastic force of every deformable particle into `State::elastic_force`, its bond damping
/// added to `State::force` (the damping is a slow force, held over the step as the other viscous forces),
/// from the stress terms and the packed positions and velocities of the pair terms.
pub(crate) fn elastic_forces(model: &Model, state: &mut State) {
    let (mut out, mut force) = (std::mem::take(&mut state.elastic_force), std::mem::take(&mut state.force));
    let st = &*state;
    for body in model.bodies.iter().filter(|b| b.state == MatterState::Deformable) {
        let r = body.particles.clone();
        out[r.clone()].par_iter_mut().zip(force[r.clone()].par_iter_mut()).enumerate().with_min_len(128).for_each(|(k, (f, slow))| {
            let (elastic, damping) = bond_forces::<true>(model, st, r.start + k);
            *f = elastic.into();
            *slow += Vec3::from(damping);
        });
    }
    (state.elastic_force, state.force) = (out, force);
}

/// The elastic force of one sub-step (`step.rs`) at the deformable particles' current positions, into
/// `State::elastic_force`: the stress with the step's rotations ([`stress_pass`] for a sub-step: no polar
/// decomposition, no tear test), then eq. 6 alone (the bond damping stays in `State::force`, from the
/// step's end: [`elastic_forces`]), which reads only the stress terms.
pub(crate) fn substep_forces(model: &Model, state: &mut State) {
    stress_pass(model, state, true);
    let mut out = std::mem::take(&mut state.elastic_force);
    let st = &*state;
    for body in model.bodies.iter().filter(|b| b.state == MatterState::Deformable) {
        let r = body.particles.clone();
        out[r.clone()].par_iter_mut().enumerate().with_min_len(128).for_each(|(k, f)| *f = bond_forces::<false>(model, st, r.start + k).0.into());
    }
    state.elastic_force = out;
}

/// `m * v` with the operations of `Mat3A::mul_vec3a` (x_axis v.x + y_axis v.y, then + z_axis v.z), each
/// component of `v` splat from memory (no `Vec3A` built from a `Vec3` first).
#[inline(always)]
fn mat_vec(m: &Mat3A, v: Vec3) -> Vec3A {
    m.x_axis * v.x + m.y_axis * v.y + m.z_axis * v.z
}

#[cfg(test)]
mod tests {
    use crate::*;
    use glam::{Quat, Vec3};

    /// The elastic sub-steps keep the step's rotations R_i (no polar decomposition): with the
    /// Green-Saint-Venant strain the stress term does not depend on R. A block sheared, stretched and turned
    /// 1 rad gets the same sub-step elastic force from rotations 0.4 rad off the polar ones as the step's
    /// own pass gives from the polar ones (to rounding: 1e-5 of the largest force, against a difference of
    /// the force's own size that a rotation-dependent strain, e.g. the linear one, would make).
    #[test]
    fn substep_force_does_not_depend_on_the_rotation_it_keeps() {
        let mut w = WorldDesc { spacing: 0.02, domain_min: Vec3::splat(-3.0), domain_max: Vec3::splat(3.0), ..Default::default() };
        w.gravity = Vec3::ZERO;
        w.solver.elastic_substeps = 2;
        let mut b = BodyDesc::new("jelly", MatterState::Deformable, Shape::Box { half_extents: Vec3::new(0.1, 0.06, 0.08) }, Vec3::ZERO, MaterialDesc::default());
        b.material = MaterialDesc { density: 1000.0, viscosity: 0.0, young_modulus: 5.0e4, poisson_ratio: 0.3, ..Default::default() };
        let (model, mut state) = build(&SceneDesc { world: w, bodies: vec![b] }).unwrap();
        let (turn, r) = (Quat::from_euler(glam::EulerRot::XYZ, 0.6, -0.5, 0.6), model.bodies()[0].particles.clone());
        for i in r.clone() {
            let x = model.particles().rest_position[i];
            state.position[i] = turn * Vec3::new(1.03 * x.x + 0.05 * x.y, 0.98 * x.y, x.z + 0.02 * x.x);
        }
        step::compute_forces(&model, &mut state);
        let polar = state.elastic_force.clone();
        let largest = r.clone().map(|i| polar[i].length()).fold(0.0, f32::max);
        assert!(largest > 1e-3, "the deformed block feels elastic forces: {largest} N");
        let off = Quat::from_axis_angle(Vec3::new(1.0, 2.0, -1.0).normalize(), 0.4);
        for q in &mut state.rotation[r.clone()] {
            *q = off * *q;
        }
        super::substep_forces(&model, &mut state);
        let worst = r.clone().map(|i| (state.elastic_force[i] - polar[i]).length()).fold(0.0, f32::max);
        assert!(worst < 1e-5 * largest, "sub-step force off by {worst} N of {largest} N");
    }
}
