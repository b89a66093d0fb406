//! Density (eq. 1) and the equation of state (stage 2). The pair forces of eq. 2-3 are in `fluid.rs`.
//!
//! Density is a summation over the neighbours of all bodies with the number density δ_i = Σ_j W_ij
//! (self included): ρ_i = ρ0_i δ_i / δ0, δ0 the value on the rest lattice, so that every medium is at
//! rest density when sampled and media of different densities meet without a density jump
//! (Solenthaler and Pajarola 2008). The particle volume is V_i = 1/δ_i.
//!
//! Solid particles (deformable, rigid, static) take their own body's contribution at rest, fixed at
//! creation, plus the live contribution of other bodies: δ_i = δ_i^own⁰ + Σ_{j ∉ body(i)} W_ij. Their
//! pressure then responds only to contact, and the pressure forces stay the gradient of one energy: with
//! the live own-body sum, a jelly's internal vibration would modulate its contact pressure without a
//! reaction and pump energy into the contact. Static particles ignore other static bodies. Tearing
//! (`elastic::tear`) removes a broken bond's rest contribution from both ends; a particle freed by it sums
//! its own body live, as another body.
use glam::{Vec3, Vec4};
use rayon::prelude::*;

use crate::desc::MatterState;
use crate::solver::fluid::{first_lanes, lane_groups};
use crate::solver::kernel::Kernel;
use crate::math::sqrt4;
use crate::model::{Model, PAIR_BLOCK};
use crate::solver::neighbors::NO_GROUP;
use crate::state::State;

const FLUID: MatterState = MatterState::Fluid;
const STATIC: MatterState = MatterState::Static;

/// Stage 2 (density): δ, ρ and the clamped linear equation of state P = max(0, B (δ/δ0 − 1)).
///
/// One task per pair block range (`Model::pair_block`): a pair of two fluid particles of one block is
/// evaluated once, from its lower particle, and W_ij added to both sums (W is symmetric); every other
/// listed pair is evaluated from both sides. The sums only depend on the lists, not on the threads.
pub fn compute_density(model: &Model, state: &mut State) {
    let k = &model.solver.kernel;
    let w0 = k.w(0.0);
    let inv_d0 = 1.0 / model.solver.rest_number_density;
    let b = model.solver.stiffness;
    let grid = &state.grid;
    let pos = &state.position;
    let (rest_density, own, body, kind) = (&model.rest_density, &state.bonds.own_number_density, &model.particle_body, &model.particle_state);
    let group = &state.bonds.pair_group;
    state
        .number_density
        .par_chunks_mut(PAIR_BLOCK)
        .zip(state.density.par_chunks_mut(PAIR_BLOCK))
        .zip(state.pressure.par_chunks_mut(PAIR_BLOCK))
        .enumerate()
        .for_each(|(c, ((delta, rho), p))| {
            let start = c * PAIR_BLOCK;
            for (m, d) in delta.iter_mut().enumerate() {
                let i = start + m;
                *d = if kind[i] == FLUID { w0 } else { own[i] };
            }
            for m in 0..delta.len() {
                let i = start + m;
                let (xi, (nb, shared)) = (pos[i], grid.upper_neighbors(i));
                let mut sum = 0.0;
                if kind[i] == FLUID {
                    // Pairs shared with the block (W_ij = W_ji), then the others.
                    sum += kernel_sum(k, xi, pos, i, &nb[..shared], Some((start, &mut *delta)));
                    sum += kernel_sum(k, xi, pos, i, &nb[shared..], None);
                } else {
                    // A block of its own: nothing shared. Its own body counts live only for a pair with a
                    // particle freed by tearing (`elastic::tear`; the other pairs of a body are not listed).
                    let (bi, fixed, free) = (body[i], kind[i] == STATIC, group[i] == NO_GROUP);
                    for &j in nb {
                        let j = j as usize;
                        if (body[j] != bi || free || group[j] == NO_GROUP) && !(fixed && kind[j] == STATIC) {
                            sum += k.w_r2((xi - pos[j]).length_squared());
                        }
                    }
                }
                delta[m] += sum;
            }
            for (m, ((d, rho), p)) in delta.iter().zip(rho.iter_mut()).zip(p.iter_mut()).enumerate() {
                let ratio = d * inv_d0;
                *rho = rest_density[start + m] * ratio;
                *p = (b * (ratio - 1.0)).max(0.0);
            }
        });
}

/// Σ_j W(|x_i − x_j|) over the neighbours `nb` of i, four at a time (lanes; the operations of
/// `Kernel::w_r2`, so the same terms in another summation order). With `shared = (start, delta)`, each
/// W_ij is also added to j's sum `delta[j − start]`.
#[inline(always)]
fn kernel_sum(k: &Kernel, xi: Vec3, pos: &[Vec3], i: usize, nb: &[u32], mut shared: Option<(usize, &mut [f32])>) -> f32 {
    let mut acc = Vec4::ZERO;
    for (j, n) in lane_groups(nb, i) {
        let x = j.map(|j| pos[j]);
        let d = [0, 1, 2].map(|c| Vec4::splat(xi[c]) - Vec4::new(x[0][c], x[1][c], x[2][c], x[3][c]));
        let w = k.w4(sqrt4(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]));
        let w = Vec4::select(first_lanes(n), w, Vec4::ZERO);
        acc += w;
        if let Some((start, delta)) = shared.as_mut() {
            for (l, &j) in j.iter().enumerate().take(n) {
                delta[j - *start] += w[l];
            }
        }
    }
    acc.element_sum()
}
