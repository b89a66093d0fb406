//! Corotated SPH elasticity (eq. 4-6; Becker, Ihmsen and Teschner 2009).
//!
//! Stage 1 and 2 for each deformable particle i:
//! - moment matrix F_i = Σ_j x_ji ⊗ g_ij over the reference neighbours (g_ij: corrected kernel gradient
//!   weights fixed at rest), its rotation R_i by polar decomposition (warm-started);
//! - displacement gradient of the locally rotated displacement, ∇ū_i = R_iᵀ F_i − I (eq. 4);
//! - Green-Saint-Venant strain ε = ½(∇ū + ∇ūᵀ + ∇ūᵀ∇ū), linear stress σ = λ tr(ε) I + 2μ ε;
//! - the stress term V_i R_i (I + ∇ū_i) σ_i of eq. 5, stored for the force pass.
//!
//! Force pass (eq. 5-6, symmetrized): f_i = Σ_j (S_i g_ij − S_j g_ji) with S = V R (I + ∇ū) σ, which is
//! −∂U/∂x_i of the strain energy U = Σ_i V_i ε_i : σ_i / 2 and so conserves linear momentum exactly.

use glam::{Mat3, Vec3};
use rayon::prelude::*;

use crate::desc::MatterState;
use crate::math::{extract_rotation, outer};
use crate::model::Model;
use crate::state::State;

/// Polar decomposition iterations per step (warm-started, so few are needed).
const POLAR_ITERATIONS: usize = 20;

/// Stages 1-2 for deformable particles: corotation R_i and the stress term of eq. 5.
pub fn compute_stress(model: &Model, state: &mut State) {
    let pos = &state.position;
    for body in model.bodies.iter().filter(|b| b.state == MatterState::Deformable) {
        let (lambda, mu) = body.lame;
        let v0 = model.rest_volume;
        let r = body.particles.clone();
        state.rotation[r.clone()]
            .par_iter_mut()
            .zip(state.stress[r.clone()].par_iter_mut())
            .enumerate()
            .with_min_len(256)
            .for_each(|(k, (q, s))| {
                let i = r.start + k;
                let xi = pos[i];
                let mut f = Mat3::ZERO;
                for b in model.bonds_of(i) {
                    f += outer(pos[b.j as usize] - xi, b.g_ij);
                }
                *q = extract_rotation(&f, *q, POLAR_ITERATIONS);
                let rot = Mat3::from_quat(*q);
                let grad_u = rot.transpose() * f - Mat3::IDENTITY;
                let strain = (grad_u + grad_u.transpose() + grad_u.transpose() * grad_u) * 0.5;
                let trace = strain.x_axis.x + strain.y_axis.y + strain.z_axis.z;
                let stress = Mat3::from_diagonal(Vec3::splat(lambda * trace)) + strain * (2.0 * mu);
                *s = rot * (Mat3::IDENTITY + grad_u) * stress * v0;
            });
    }
}

/// Elastic force (eq. 6) and internal viscous damping on deformable particle i.
///
/// Elastic: f_i = Σ_j (S_i g_ij − S_j g_ji) = S_i G_i − Σ_j S_j g_ji with G_i = Σ_j g_ij precomputed, one
/// matrix-vector product per bond instead of two. Damping: the viscosity force of eq. 3 over the reference
/// neighbours, μ V⁰² (v_j − v_i) ∇²W(|x_i − x_j|) (same-body pairs are not in the neighbour lists).
#[inline(always)]
pub fn elastic_force(model: &Model, state: &State, i: usize) -> Vec3 {
    let (stress, pos, vel) = (&state.stress, &state.position, &state.velocity);
    let mu = model.viscosity[i] * model.rest_volume * model.rest_volume;
    let (xi, vi) = (pos[i], vel[i]);
    let k = &model.kernel;
    let mut f = stress[i] * model.bond_gradient_sum[i];
    let mut damping = Vec3::ZERO;
    for b in model.bonds_of(i) {
        let j = b.j as usize;
        f -= stress[j] * b.g_ji;
        if mu > 0.0 {
            damping += (vel[j] - vi) * k.laplacian((pos[j] - xi).length());
        }
    }
    f + damping * mu
}
