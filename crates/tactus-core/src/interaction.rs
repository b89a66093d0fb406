//! Which forces act between two particles, and the per-particle force gather of stage 3.
//!
//! Same body: fluid → pressure + viscosity (eq. 2-3); deformable → elasticity and viscous damping over the
//! reference bonds (`elastic.rs`); rigid or static → nothing. Only fluid same-body pairs are in the
//! neighbour lists.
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

const STATIC: u8 = MatterState::Static as u8;
const DEFORMABLE: u8 = MatterState::Deformable as u8;

/// What the force pass reads of a neighbour j, packed so that one pair costs one 32-byte load (plus its
/// body id): position, P V², velocity, volume V = 1/δ. Filled after the density pass.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub struct PairTerm {
    pub x: Vec3,
    pub pv2: f32,
    pub v: Vec3,
    pub vol: f32,
}

/// Pack the per-particle terms of the force pass.
pub fn pack_pair_terms(state: &mut State) {
    let (pos, vel, delta, pres) = (&state.position, &state.velocity, &state.number_density, &state.pressure);
    state.pair_terms.par_iter_mut().enumerate().with_min_len(2048).for_each(|(i, t)| {
        let vol = 1.0 / delta[i];
        *t = PairTerm { x: pos[i], pv2: pres[i] * (vol * vol), v: vel[i], vol };
    });
}

/// Stage 3: internal and interaction forces on every particle (N). Static particles get the force too
/// (a probe on the ground reads it); they just never move.
pub fn compute_forces(model: &Model, state: &mut State) {
    pack_pair_terms(state);
    let k = &model.kernel;
    let grid = &state.grid;
    let terms = &state.pair_terms;
    let (body, kind, visc) = (&model.particle_body, &model.particle_state, &model.viscosity);
    let mut force = std::mem::take(&mut state.force);
    let st = &*state;
    force.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, out)| {
        let (bi, si) = (body[i], kind[i]);
        if si == STATIC && !model.static_force[bi as usize] {
            *out = Vec3::ZERO;
            return;
        }
        let ti = terms[i];
        let mui = visc[i];
        let mut f = Vec3::ZERO;
        // Only fluid particles have neighbours of their own body in the lists (pair groups): the pair is
        // then internal pressure + viscosity; every other listed pair is an interaction (eq. 7).
        for &j in grid.neighbors(i) {
            let j = j as usize;
            let same = body[j] == bi;
            let tj = terms[j];
            let d = ti.x - tj.x;
            // Listed pairs beyond h (the Verlet skin) get zero from the kernels.
            let r = d.length();
            let mu = if same { mui } else { 0.5 * (mui + visc[j]) };
            f += pressure_pair(ti.pv2, tj.pv2, d * k.grad_scale(r));
            if mu > 0.0 {
                f += viscosity_pair(mu, ti.vol, tj.vol, tj.v - ti.v, k.laplacian(r));
            }
        }
        if si == DEFORMABLE {
            f += elastic_force(model, st, i);
        }
        *out = f;
    });
    state.force = force;
}
