//! Which forces act between two particles, and the per-particle force gather of stage 3.
//!
//! Same body: fluid → pressure + viscosity (eq. 2-3); deformable → elasticity and viscous damping over the
//! reference bonds (`elastic.rs`; with elastic sub-steps kept apart in `State::elastic_force`); rigid or static → nothing. Only fluid same-body pairs are in the
//! neighbour lists.
//! Different bodies → the interaction force of eq. 7: pressure (already clamped at zero, so bodies never
//! stick) + viscosity with the mean of the two bodies' viscosities. Pairs of two static particles are
//! skipped. Every pair term is exactly antisymmetric, so Newton's third law holds pair by pair.
//!
//! Between two solid bodies (deformable, rigid, static) with friction, a Coulomb friction term is added
//! (beyond the paper; `friction.rs`). Fluid pairs never have it.

use glam::{Vec3, Vec4};
use rayon::prelude::*;

use crate::desc::MatterState;
use crate::solver::density_diffusion;
use crate::solver::elastic::elastic_force;
use crate::solver::fluid::{pack_pair_terms, pair_force_sum};
use crate::solver::neighbors::Listed;
use crate::model::{Model, PAIR_BLOCK};
use crate::state::State;

const STATIC: MatterState = MatterState::Static;
const DEFORMABLE: MatterState = MatterState::Deformable;
const FLUID: MatterState = MatterState::Fluid;

/// The force on particle i (stage 3) from its upper neighbours; the shared ones (in i's block) also get
/// the opposite pair force, subtracted from `acc[j − start]`'s x, y, z. With `diffusion` (the step advances
/// the density diffusion), also i's diffusion sum Σ_j u_ij V_j over the same fluid pairs
/// (`density_diffusion.rs`), the shared j getting −u_ij V_i in `acc[j − start].w`; 0 where i takes no part.
#[inline(always)]
fn force_on(model: &Model, state: &State, i: usize, start: usize, acc: &mut [Vec4], diffusion: bool) -> (Vec3, f32) {
    let (body, kind) = (&model.particle_body, &model.particle_state);
    let (k, terms) = (&model.solver.kernel, &state.pair_terms);
    let (bi, si) = (body[i], kind[i]);
    if si == STATIC && !model.static_force[bi as usize] {
        // Static particles share no pair with their block.
        return (Vec3::ZERO, 0.0);
    }
    // Only fluid particles have neighbours of their own body in the lists (pair groups): the pair is then
    // internal pressure + viscosity; every other listed pair is an interaction (eq. 7).
    let (nb, shared) = state.grid.upper_neighbors(i);
    // Pairs shared with the block (same body, i's viscosity), then the others (the mean of the two
    // viscosities; for a pair of one body, a particle freed by tearing, that is μ_i itself, exactly: a
    // body's particles share its viscosity, and ½ (μ + μ) = μ in floating point).
    let listed = Listed::new(terms, &state.grid);
    // SAFETY (each `pair_force_sum`): `nb` is of `state.grid`'s lists, `listed` checked against it, and i
    // one of its particles.
    let (mut f, d) = match diffusion.then(|| density_diffusion::of_particle(model, &terms[i], i)).flatten() {
        Some(gh) => {
            let (f, d0) = unsafe { pair_force_sum::<true, true>(k, listed, i, &nb[..shared], start, acc, gh) };
            let (f1, d1) = unsafe { pair_force_sum::<true, false>(k, listed, i, &nb[shared..], start, &mut [], gh) };
            (f + f1, d0 + d1)
        }
        None => {
            let (f, _) = unsafe { pair_force_sum::<false, true>(k, listed, i, &nb[..shared], start, acc, Vec3::ZERO) };
            (f + unsafe { pair_force_sum::<false, false>(k, listed, i, &nb[shared..], start, &mut [], Vec3::ZERO) }.0, 0.0)
        }
    };
    // With elastic sub-steps the elastic force goes to its own array, its bond damping into `force`, after
    // this pass (`elastic::elastic_forces`).
    if si == DEFORMABLE && model.solver.elastic_substeps == 1 {
        f += elastic_force(model, state, i);
    }
    if model.friction_active && si != FLUID {
        f += crate::solver::friction::friction_force(model, state, i);
    }
    (f, d)
}

/// Stage 3: internal and interaction forces on every particle (N). Static particles get the force too
/// (a probe on the ground reads it); they just never move. With `diffusion_dt` > 0 and density diffusion
/// on (`density_diffusion::active`), the same pass sums the diffusion over the fluid pairs, and d is
/// advanced by `diffusion_dt` after it (`density_diffusion::advance`).
///
/// One task per pair block range, as the density pass: a pair inside a block is evaluated once and
/// applied to both particles with opposite signs.
pub fn compute_forces(model: &Model, state: &mut State, diffusion_dt: f32) {
    let diffusion = density_diffusion::active(model, diffusion_dt);
    pack_pair_terms(model, state, diffusion);
    if model.friction_active {
        crate::solver::friction::prepare_friction(model, state);
    }
    let mut force = std::mem::take(&mut state.force);
    let mut sums = std::mem::take(&mut state.diffusion_scratch);
    let st = &*state;
    force.par_chunks_mut(PAIR_BLOCK).zip(sums.par_chunks_mut(PAIR_BLOCK)).enumerate().for_each(|(c, (out, dout))| {
        let start = c * PAIR_BLOCK;
        let (kind, body) = (&model.particle_state[start..start + out.len()], &model.particle_body[start..start + out.len()]);
        if kind.iter().zip(body).all(|(&s, &b)| s == STATIC && !model.static_force[b as usize]) {
            // Static particles that no probe reads: no force (`force_on`), and no task per particle.
            out.fill(Vec3::ZERO);
            if diffusion {
                dout.fill(0.0);
            }
        } else if model.pair_block[start..start + out.len()].iter().enumerate().all(|(m, b)| b.0 as usize == start + m) {
            // Particles that are blocks of their own (no fluid) share nothing: these go in parallel too
            // (a deformable particle's elastic force is costly).
            out.par_iter_mut().zip(dout.par_iter_mut()).enumerate().with_min_len(128).for_each(|(m, (o, d))| {
                (*o, *d) = force_on(model, st, start + m, start, &mut [], diffusion);
            });
        } else {
            // A chunk with a fluid block: its other particles (blocks of their own) in parallel, then the
            // block's particles on one thread, in index order (a pair inside the block subtracts its force
            // and diffusion from the other end's accumulator, (f, u V) in 4 lanes, before that end's own
            // sum is added). Each particle's force is the same sum, from zero, as on one thread over the
            // whole chunk.
            let blocks = &model.pair_block[start..start + out.len()];
            let own = |m: usize| blocks[m] == ((start + m) as u32, (start + m + 1) as u32);
            out.par_iter_mut().zip(dout.par_iter_mut()).enumerate().with_min_len(128).for_each(|(m, (o, d))| {
                if own(m) {
                    let (f, s) = force_on(model, st, start + m, start, &mut [], diffusion);
                    (*o, *d) = (Vec3::ZERO + f, 0.0 + s);
                }
            });
            let mut acc = [Vec4::ZERO; PAIR_BLOCK];
            for m in (0..out.len()).filter(|&m| !own(m)) {
                let (f, s) = force_on(model, st, start + m, start, &mut acc, diffusion);
                out[m] = acc[m].truncate() + f;
                if diffusion {
                    dout[m] = acc[m].w + s;
                }
            }
        }
    });
    state.force = force;
    state.diffusion_scratch = sums;
    if model.solver.elastic_substeps > 1 {
        crate::solver::elastic::elastic_forces(model, state);
    }
    if diffusion {
        density_diffusion::advance(model, state, diffusion_dt);
    }
}

#[cfg(test)]
mod block_tests {
    use crate::solver::density_diffusion::ratio;
    use crate::solver::fluid::tests::scalar_pair_force;
    use crate::*;

    /// The blocked passes (each pair inside a block once, applied to both) against the plain per-particle
    /// sums over the full lists, on a sloshing fluid of several blocks in a tank.
    #[test]
    fn blocked_passes_match_full_list_sums() {
        let s = 0.02;
        let water = BodyDesc::new(
            "water",
            MatterState::Fluid,
            Shape::Box { half_extents: glam::Vec3::new(0.2, 0.1, 0.15) },
            glam::Vec3::new(0.0, 0.1, 0.0),
            MaterialDesc { viscosity: 0.5, ..MaterialDesc::default() },
        );
        let tank = BodyDesc::open_tank(s, glam::Vec3::new(0.4, 0.3, 0.3), 2);
        let world = WorldDesc { spacing: s, domain_min: glam::Vec3::splat(-2.0), domain_max: glam::Vec3::splat(2.0), ..Default::default() };
        let (model, mut state) = build(&SceneDesc { world, bodies: vec![tank, water] }).unwrap();
        assert!(model.bodies[1].particles.len() > 2 * crate::model::PAIR_BLOCK);
        // Give the fluid some motion, then step.
        for v in &mut state.velocity[model.bodies[1].particles.clone()] {
            *v = glam::Vec3::new(0.3, 0.0, -0.1);
        }
        assert!(model.solver.density_diffusion > 0.0, "the default world diffuses density");
        for _ in 0..29 {
            step(&model, &mut state, &Inputs::default()).unwrap();
        }
        let d_before = state.density_diffusion.clone();
        step(&model, &mut state, &Inputs::default()).unwrap();
        let (k, grid, pos) = (&model.solver.kernel, state.neighbors(), &state.position);
        let (body, kind) = (&model.particle_body, &model.particle_state);
        let mut largest_diffusion = 0.0f32;
        for i in 0..state.particle_count() {
            // Density over the full list.
            let mut delta = if kind[i] == MatterState::Fluid { k.w(0.0) } else { model.own_number_density[i] };
            for &j in grid.neighbors(i) {
                let j = j as usize;
                let fixed = kind[i] == MatterState::Static;
                if kind[i] == MatterState::Fluid || body[j] != body[i] && !(fixed && kind[j] == MatterState::Static) {
                    delta += k.w((pos[i] - pos[j]).length());
                }
            }
            let got = state.number_density[i];
            assert!((got - delta).abs() <= 1e-5 * delta, "density of {i}: {got} vs {delta}");
            // The density diffusion folded into the force pass against the module formula over the full
            // list: Δd_i = dt δ ℓ c Σ_j 2 (s_j − s_i − ρ0 g·(x_j − x_i)/B) (−W'(r)/r) V_j, over the fluid
            // pairs of one body with full neighbourhoods, s from the d carried into the step.
            let (inv_d0, b) = (1.0 / model.solver.rest_number_density, model.solver.stiffness);
            let takes_part = |j: usize| kind[j] == MatterState::Fluid && state.number_density[j] * inv_d0 >= FULL_NEIGHBOURHOOD;
            let s_of = |j: usize| ratio(state.number_density[j] * inv_d0, d_before[j]);
            let (mut want, mut scale) = (0.0f32, 0.0f32);
            if takes_part(i) {
                let gh = model.solver.gravity * (model.rest_density[i] / b);
                for &j in grid.neighbors(i) {
                    let j = j as usize;
                    if body[j] == body[i] && takes_part(j) {
                        let x = pos[j] - pos[i];
                        let r = x.length();
                        let u = 2.0 * (s_of(j) - s_of(i) - x.dot(gh)) * -k.grad_scale(r) / state.number_density[j];
                        want += u;
                        scale += u.abs();
                    }
                }
            }
            let c = model.solver.dt * model.solver.density_diffusion * 0.5 * k.h * model.solver.speed_of_sound;
            let got = state.density_diffusion[i] - d_before[i];
            largest_diffusion = largest_diffusion.max(got.abs());
            assert!((got - c * want).abs() <= 1e-4 * c * scale + 1e-9, "diffusion of {i}: {got} vs {}", c * want);
            // Forces over the full list.
            if kind[i] == MatterState::Static {
                assert_eq!(state.force[i], glam::Vec3::ZERO);
                continue;
            }
            let (ti, mut f, mut scale) = (state.pair_terms[i], glam::Vec3::ZERO, 0.0f32);
            for &j in grid.neighbors(i) {
                let (j, tj) = (j as usize, state.pair_terms[j as usize]);
                let mu = if body[j] == body[i] { model.viscosity[i] } else { 0.5 * (model.viscosity[i] + model.viscosity[j]) };
                let fij = scalar_pair_force(k, &ti, &tj, mu);
                f += fij;
                scale += fij.length();
            }
            let got = state.force[i];
            assert!((got - f).length() <= 1e-5 * scale.max(1e-12), "force on {i}: {got} vs {f}");
        }
        assert!(largest_diffusion > 1e-6, "no density diffused in the step: {largest_diffusion}");
    }
}
