//! δ-SPH density diffusion for the weakly compressible fluid (Molteni and Colagrossi 2009; the
//! hydrostatic correction of Antuono et al. 2010/2012).
//!
//! The density of the summation (eq. 1) integrates the continuity equation dρ_i/dt = Σ_j m_j v_ij·∇W_ij
//! exactly; δ-SPH adds a diffusive term to it,
//!
//! dρ_i/dt = Σ_j m_j v_ij·∇W_ij + D_i,
//! D_i = δ ℓ c Σ_j ψ_ij · ∇_i W_ij V_j,  ψ_ij = 2 (ρ_j − ρ_i − ρ^H_ji) (x_j − x_i) / |x_j − x_i|²,
//!
//! with δ the coefficient (`world.solver.density_diffusion`, 0.1 by default), ℓ = h/2 the smoothing
//! length of the kernel of support h, c the speed of sound and V_j = 1/δ_j the particle volume. The
//! hydrostatic part ρ^H_ji = ρ0 ρ0 g·(x_j − x_i) / B (the density difference of a fluid at rest under
//! gravity g with the linear equation of state P = B (ρ/ρ0 − 1)) is taken out, so that diffusion acts
//! on the noise only and a tank at rest stays hydrostatic.
//!
//! Since the first term is what the summation already integrates, the diffusive part is kept as its own
//! per-particle state: the density ratio is s_i = δ_i/δ0 + d_i, where d_i (dimensionless, ρ0 d_i
//! kg/m³) accumulates D_i/ρ0 step by step (explicit Euler, stable for δ ≤ 1 at the CFL step). The
//! pressure P_i = max(0, B (s_i − 1)) and the density ρ_i = ρ0 s_i follow from s_i; the volume V_i
//! stays 1/δ_i. With (x_j − x_i)·∇_i W_ij = −r W'(r):
//!
//! d_i += dt δ ℓ c Σ_j 2 (s_j − s_i − s^H_ji) (−W'(r)/r) V_j,  s^H_ji = ρ0 g·(x_j − x_i) / B.
//!
//! Pairs: two fluid particles of one body, both below the free surface. The pair sum is folded into the
//! force pass (`interaction.rs`, `fluid::pair_force_sum`), which already has r and W'(r) of each fluid
//! pair: each pair inside a pair block is evaluated once for both particles, and d_i is advanced after
//! that pass ([`advance`]). The update is explicit Euler with a lag of one step: the density pass of
//! step n+1 sets ρ_i and P_i from s_i = δ_i/δ0 + d_n (the d carried into the step), the force pass then
//! sums D_i from those s, and d_{n+1} = d_n + dt D_i enters the pressure of the next step (the usual
//! explicit update of a continuity-type term). A particle at the free surface lacks
//! neighbours, and its summation deficit is the kernel's truncation, not an expansion: diffusing it would
//! pull density up to the surface and down out of the bulk. Below the free surface means a full
//! neighbourhood, δ_i/δ0 ≥ [`FULL_NEIGHBOURHOOD`] (the summation alone, not s_i: d_i could otherwise keep
//! a particle that left the bulk in). The gate was s_i ≥ 1 before: every interior particle of the sampled
//! lattice has δ_i/δ0 = 1 to round-off, so round-off decided that gate at the start and d remembered it
//! (the GPU left the CPU within 300 steps); a lattice has no particle near 0.9 (1 inside, 0.850 on a
//! face, 0.720 on an edge, 0.607 at a corner). Each pair term is antisymmetric, so Σ_i V_i d_i only
//! changes by round-off (the diffused density is conserved). Pressure forces stay the pair terms of eq. 2:
//! momentum is still conserved pair by pair.
//!
//! The free surface: d_i is carried by the particle. One thrown out of the bulk (a splash) keeps its d_i
//! but not its pressure: where the neighbourhood is deficient (δ_i/δ0 < [`FULL_NEIGHBOURHOOD`]) the ratio
//! is the summation's alone, s_i = δ_i/δ0 < 1, so P_i = 0 there whatever d_i carries (the free-surface
//! condition P = 0 of the summation is kept); d_i counts again, and diffuses, once the particle is back in
//! a full neighbourhood. d_i is never changed outside the pair terms, so the conservation above holds.

use glam::{Vec3, Vec4};
use rayon::prelude::*;

use crate::desc::MatterState;
use crate::model::Model;
use crate::solver::fluid::PairTerm;
use crate::state::State;

const FLUID: MatterState = MatterState::Fluid;

/// The summed number density, as a fraction of the rest one, from which a fluid particle's neighbourhood
/// counts as full (below the free surface): below it d_i gives no pressure and takes no part in the pairs.
/// A particle in the top layer of a resting tank sums 0.94-1.0 of the rest density, one in free flight
/// 0.32 (its own kernel only), one at a splash's edge about 0.5-0.8. The GPU's diffusion.wgsl has the
/// same constant.
pub const FULL_NEIGHBOURHOOD: f32 = 0.9;

/// The density ratio s_i of fluid particle i from its summed ratio `own` = δ_i/δ0 and diffused part d_i:
/// own + d_i in a full neighbourhood, own alone where it is deficient (the free surface, a splash).
#[inline(always)]
pub fn ratio(own: f32, d: f32) -> f32 {
    if own >= FULL_NEIGHBOURHOOD {
        own + d
    } else {
        own
    }
}

/// Whether the step advances d: a coefficient above zero, some fluid, and a time step (`dt` is 0 when
/// forces are only evaluated, at the start).
pub(crate) fn active(model: &Model, dt: f32) -> bool {
    dt > 0.0 && model.solver.density_diffusion > 0.0 && model.bodies.iter().any(|b| b.state == FLUID)
}

/// What the force pass reads of particle i for the diffusion, packed with its pair terms
/// (`fluid::PairTerm::sm`) when [`active`]: (s_i, key_i) from its matter state, body, summed ratio `own` = δ_i/δ0 and
/// diffused part `d`, key_i the body index where i takes part (fluid with a full neighbourhood), −1
/// otherwise, so that a pair takes part where the two keys are equal and i's is not −1.
#[inline(always)]
pub(crate) fn pack_terms(kind: MatterState, body: u32, own: f32, d: f32) -> (f32, f32) {
    let key = if kind == FLUID && own >= FULL_NEIGHBOURHOOD { body as f32 } else { -1.0 };
    (ratio(own, d), key)
}

/// The diffusion of fluid particle i in the force pass, from its packed terms `ti`: ρ0 g / B (the
/// hydrostatic ratio gradient of its fluid). None where i takes no part.
#[inline(always)]
pub(crate) fn of_particle(model: &Model, ti: &PairTerm, i: usize) -> Option<Vec3> {
    (ti.sm.y >= 0.0).then(|| model.solver.gravity * (model.rest_density[i] / model.solver.stiffness))
}

/// The diffusion terms u_ij V_j of four pairs of i (lanes), u_ij = 2 (s_j − s_i − s^H_ji) (−W'(r)/r) with
/// s^H_ji = ρ0 g·(x_j − x_i)/B: `ti` = (i's packed (s, key, ..), ρ0 g/B), `sj`, `kj` the neighbours' s and
/// keys, `x_ij` = x_i − x_j, `gs` = W'(r)/r, `vj` the volumes; zero where j is of another body, takes no
/// part, or the lane is not `real`. Returns (u V_j, u): j gets −u V_i.
#[inline(always)]
pub(crate) fn pair_terms4(ti: (Vec4, Vec3), sj: Vec4, kj: Vec4, x_ij: &[Vec4; 3], gs: Vec4, vj: Vec4, real: glam::BVec4A) -> (Vec4, Vec4) {
    let (si, gh) = ti;
    // −s^H_ji = ρ0 g·(x_i − x_j)/B.
    let hydro = x_ij[0] * gh.x + x_ij[1] * gh.y + x_ij[2] * gh.z;
    let u = Vec4::splat(2.0) * (sj - Vec4::splat(si.x) + hydro) * -gs;
    let u = Vec4::select(real & kj.cmpeq(Vec4::splat(si.y)), u, Vec4::ZERO);
    (u * vj, u)
}

/// After the force pass of a step: d_i += dt δ ℓ c Σ_j u_ij V_j, the sums the pass left in
/// `diffusion_scratch` (zero where i takes no part).
pub(crate) fn advance(model: &Model, state: &mut State, dt: f32) {
    let scale = dt * model.solver.density_diffusion * 0.5 * model.solver.kernel.h * model.solver.speed_of_sound;
    let sums = &state.diffusion_scratch;
    state.density_diffusion.par_iter_mut().zip(sums.par_iter()).with_min_len(2048).for_each(|(d, o)| *d += scale * o);
}
