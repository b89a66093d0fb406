//! Which forces act between two particles, and the per-particle force gather of stage 3.
//!
//! Same body: fluid → pressure + viscosity (eq. 2-3); deformable → viscosity only (internal damping; the
//! elastic force comes from the reference bonds); rigid or static → nothing.
//! Different bodies → the interaction force of eq. 7: pressure (already clamped at zero, so bodies never
//! stick) + viscosity with the mean of the two bodies' viscosities. Pairs of two static particles are
//! skipped. Every pair term is exactly antisymmetric, so Newton's third law holds pair by pair.

use glam::Vec3;
use rayon::prelude::*;

use crate::desc::MatterState;
use crate::elastic::elastic_force;
use crate::fluid::{pressure_pair, viscosity_pair};
use crate::model::Model;
use crate::state::State;

const FLUID: u8 = MatterState::Fluid as u8;
const DEFORMABLE: u8 = MatterState::Deformable as u8;
const STATIC: u8 = MatterState::Static as u8;

/// Stage 3: internal and interaction forces on every particle (N). Static particles get the force too
/// (a probe on the ground reads it); they just never move.
pub fn compute_forces(model: &Model, state: &mut State) {
    let k = &model.kernel;
    let grid = &state.grid;
    let (pos, vel) = (&state.position, &state.velocity);
    let (delta, pres) = (&state.number_density, &state.pressure);
    let stress = &state.stress;
    let (body, kind, visc) = (&model.particle_body, &model.particle_state, &model.viscosity);
    state.force.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, out)| {
        let (bi, si) = (body[i], kind[i]);
        let internal_pressure = si == FLUID;
        let internal_viscosity = si == FLUID || si == DEFORMABLE;
        let (xi, vi, pi, voli, mui) = (pos[i], vel[i], pres[i], 1.0 / delta[i], visc[i]);
        let mut f = Vec3::ZERO;
        for &j in grid.neighbors(i) {
            let j = j as usize;
            let same = body[j] == bi;
            if same && !internal_viscosity {
                continue;
            }
            if !same && si == STATIC && kind[j] == STATIC {
                continue;
            }
            let d = xi - pos[j];
            let r = d.length();
            let volj = 1.0 / delta[j];
            let mu = if same { mui } else { 0.5 * (mui + visc[j]) };
            if !same || internal_pressure {
                f += pressure_pair(voli, volj, pi, pres[j], d * k.grad_scale(r));
            }
            if mu > 0.0 {
                f += viscosity_pair(mu, voli, volj, vel[j] - vi, k.laplacian(r));
            }
        }
        if si == DEFORMABLE {
            f += elastic_force(model, stress, i);
        }
        *out = f;
    });
}
