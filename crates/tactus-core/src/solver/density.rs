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
use crate::solver::fluid::{first_lanes, for_lane_groups};
use crate::solver::neighbors::{Listed, NeighborGrid};
use crate::solver::kernel::Kernel;
use crate::math::sqrt4;
use crate::model::{Model, PAIR_BLOCK};
use crate::state::State;

const FLUID: MatterState = MatterState::Fluid;

/// Stage 2 (density): δ, ρ and the clamped linear equation of state P = max(0, B (s − 1)), s = δ/δ0
/// (+ the diffused part d of a fluid particle with a full neighbourhood, `density_diffusion::ratio`).
///
/// One task per pair block range (`Model::pair_block`): a pair of two fluid particles of one block is
/// evaluated once, from its lower particle, and W_ij added to both sums (W is symmetric); every other
/// listed pair is evaluated from both sides. In a range with fluid, the particles that are blocks of their
/// own go in parallel, those of a fluid block on one thread in index order. The sums only depend on the
/// lists, not on the threads.
#[inline(never)]
pub fn compute_density(model: &Model, state: &mut State) {
    let k = &model.solver.kernel;
    let w0 = k.w(0.0);
    let inv_d0 = 1.0 / model.solver.rest_number_density;
    let b = model.solver.stiffness;
    let grid = &state.grid;
    let pos = &state.position;
    let (rest_density, own, kind) = (&model.rest_density, &state.bonds.own_number_density, &model.particle_state);
    // A fluid particle's ratio includes its diffused part d (`density_diffusion::ratio`; d is 0 without
    // density diffusion and for solids), the d carried into the step: the force pass advances it after.
    let diffused = &state.density_diffusion;
    let eos = |i: usize, d: f32, rho: &mut f32, p: &mut f32| {
        let ratio = crate::solver::density_diffusion::ratio(d * inv_d0, diffused[i]);
        *rho = rest_density[i] * ratio;
        *p = (b * (ratio - 1.0)).max(0.0);
    };
    state
        .number_density
        .par_chunks_mut(PAIR_BLOCK)
        .zip(state.density.par_chunks_mut(PAIR_BLOCK))
        .zip(state.pressure.par_chunks_mut(PAIR_BLOCK))
        .zip(state.quiet_static.par_chunks_mut(PAIR_BLOCK))
        .enumerate()
        .for_each(|(c, (((delta, rho), p), quiet))| {
            let start = c * PAIR_BLOCK;
            let first = |m: usize| if kind[start + m] == FLUID { w0 } else { own[start + m] };
            if !kind[start..start + delta.len()].contains(&FLUID) {
                // Solid particles only, each a block of its own (nothing shared): δ_i, ρ_i, P_i in turn. A
                // static particle without neighbours has its own body's rest sum, which it already holds if
                // the last pass found it so (`State::quiet_static`).
                for (m, (((d, rho), p), q)) in delta.iter_mut().zip(rho.iter_mut()).zip(p.iter_mut()).zip(quiet.iter_mut()).enumerate() {
                    let i = start + m;
                    if kind[i] == MatterState::Static && grid.neighbors(i).is_empty() {
                        if !*q {
                            *d = own[i];
                            eos(i, *d, rho, p);
                            *q = true;
                        }
                        continue;
                    }
                    *q = false;
                    *d = first(m) + particle_sum(model, grid, pos, i, start, &mut []);
                    eos(i, *d, rho, p);
                }
                return;
            }
            // (A range with fluid has no quiet particle: its flags stay false.)
            // With fluid: the particles that are blocks of their own in parallel, then the fluid blocks' on
            // one thread in index order (each pair inside a block adds W_ij to both sums).
            let blocks = &model.pair_block[start..start + delta.len()];
            let alone = |m: usize| blocks[m] == ((start + m) as u32, (start + m + 1) as u32);
            delta.par_iter_mut().zip(rho.par_iter_mut()).zip(p.par_iter_mut()).enumerate().with_min_len(256).for_each(
                |(m, ((d, rho), p))| {
                    if alone(m) {
                        *d = first(m) + particle_sum(model, grid, pos, start + m, start, &mut []);
                        eos(start + m, *d, rho, p);
                    }
                },
            );
            for m in (0..delta.len()).filter(|&m| !alone(m)) {
                delta[m] = w0;
            }
            for m in (0..delta.len()).filter(|&m| !alone(m)) {
                let sum = particle_sum(model, grid, pos, start + m, start, delta);
                delta[m] += sum;
            }
            for m in (0..delta.len()).filter(|&m| !alone(m)) {
                eos(start + m, delta[m], &mut rho[m], &mut p[m]);
            }
        });
}

/// Σ_j W_ij over particle i's upper neighbours (`NeighborGrid::upper_neighbors`); for a fluid particle, the
/// W_ij of the pairs shared with its block are also added to `delta[j − start]`.
#[inline(always)]
fn particle_sum(model: &Model, grid: &NeighborGrid, pos: &[Vec3], i: usize, start: usize, delta: &mut [f32]) -> f32 {
    let k = &model.solver.kernel;
    let (xi, (nb, shared)) = (pos[i], grid.upper_neighbors(i));
    let mut sum = 0.0;
    if model.particle_state[i] == FLUID {
        let listed = Listed::new(pos, grid);
        // Pairs shared with the block (W_ij = W_ji), then the others.
        // SAFETY: `nb` is of `grid`'s lists, `listed` checked against `grid`, and i is one of its particles.
        sum += unsafe { kernel_sum(k, xi, listed, i, &nb[..shared], Some((start, delta))) };
        sum += unsafe { kernel_sum(k, xi, listed, i, &nb[shared..], None) };
    } else {
        // A block of its own: nothing shared. Every listed pair counts: the lists leave out the pairs of
        // one pair group (two particles of one solid body, unless one was freed by tearing, which then
        // counts its own body live: `elastic::tear`) and those of two static particles
        // (`step::update_neighbors`); test `blocked_passes_match_full_list_sums` checks the sum against
        // the full lists with these rules.
        for &j in nb {
            sum += k.w_r2((xi - pos[j as usize]).length_squared());
        }
    }
    sum
}

/// Σ_j W(|x_i − x_j|) over the neighbours `nb` of i, four at a time (lanes; the operations of
/// `Kernel::w_r2`, so the same terms in another summation order). With `shared = (start, delta)`, each
/// W_ij is also added to j's sum `delta[j − start]`.
///
/// # Safety
/// `nb` is (a part of) a list of the grid `pos` was checked against, and i one of its particles
/// ([`Listed::lanes`]).
#[inline(always)]
unsafe fn kernel_sum(k: &Kernel, xi: Vec3, pos: Listed<Vec3>, i: usize, nb: &[u32], mut shared: Option<(usize, &mut [f32])>) -> f32 {
    let mut acc = Vec4::ZERO;
    for_lane_groups!(nb, i, |j, n| {
        // SAFETY: the contract above.
        let x = unsafe { pos.lanes(j) }.map(|x| *x);
        let d = [0, 1, 2].map(|c| Vec4::splat(xi[c]) - Vec4::new(x[0][c], x[1][c], x[2][c], x[3][c]));
        let w = k.w4(sqrt4(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]));
        let w = Vec4::select(first_lanes(n), w, Vec4::ZERO);
        acc += w;
        if let Some((start, delta)) = shared.as_mut() {
            for (l, &j) in j.iter().enumerate().take(n) {
                delta[j - *start] += w[l];
            }
        }
    });
    acc.element_sum()
}

#[cfg(test)]
mod tests {
    use crate::*;

    /// A static plate of several pair block ranges, a fluid blob leaving it: while they touch, the plate's
    /// particles under the blob sum the fluid (their density and pressure rise); once the blob is gone,
    /// they are left alone by the density pass (`State::quiet_static`), and every plate particle must hold
    /// exactly what the full computation gives a static particle without neighbours (its own body's rest
    /// sum and that sum's pressure), not what it held in contact.
    #[test]
    fn static_ranges_that_lose_their_neighbours_return_to_their_rest_values() {
        let s = 0.02;
        let plate = BodyDesc::new(
            "plate",
            MatterState::Static,
            Shape::Box { half_extents: glam::Vec3::new(0.4, 0.02, 0.4) },
            glam::Vec3::ZERO,
            MaterialDesc::default(),
        );
        let blob = BodyDesc::new(
            "blob",
            MatterState::Fluid,
            Shape::Box { half_extents: glam::Vec3::splat(0.06) },
            glam::Vec3::new(0.0, 0.08, 0.0),
            MaterialDesc::default(),
        );
        let world = WorldDesc { spacing: s, gravity: glam::Vec3::ZERO, domain_min: glam::Vec3::splat(-2.0), domain_max: glam::Vec3::splat(2.0), ..Default::default() };
        let (model, mut state) = build(&SceneDesc { world, bodies: vec![plate, blob] }).unwrap();
        let plate = model.bodies[0].particles.clone();
        assert!(plate.len() > 2 * crate::model::PAIR_BLOCK, "the plate spans several ranges");
        // The blob pressed onto the plate, then sent off upwards.
        for v in &mut state.velocity[model.bodies[1].particles.clone()] {
            *v = glam::Vec3::new(0.0, -0.3, 0.0);
        }
        for _ in 0..10 {
            step(&model, &mut state, &Inputs::default()).unwrap();
        }
        let rest = |state: &State, i: usize| {
            let d = state.bonds.own_number_density[i];
            let ratio = crate::solver::density_diffusion::ratio(d * (1.0 / model.solver.rest_number_density), 0.0);
            (d, model.rest_density[i] * ratio, (model.solver.stiffness * (ratio - 1.0)).max(0.0))
        };
        let touched: Vec<usize> = plate.clone().filter(|&i| !state.neighbors().neighbors(i).is_empty()).collect();
        assert!(!touched.is_empty(), "the blob touches the plate");
        assert!(touched.iter().any(|&i| state.pressure[i] > rest(&state, i).2 && state.number_density[i] > rest(&state, i).0), "contact raises the plate's density and pressure");
        for v in &mut state.velocity[model.bodies[1].particles.clone()] {
            *v = glam::Vec3::new(0.0, 0.6, 0.0);
        }
        let mut quiet_seen = false;
        for _ in 0..400 {
            step(&model, &mut state, &Inputs::default()).unwrap();
            quiet_seen |= state.quiet_static.iter().any(|&q| q);
            if state.position[model.bodies[1].particles.clone()].iter().all(|x| x.y > 0.2) {
                break;
            }
        }
        assert!(plate.clone().all(|i| state.neighbors().neighbors(i).is_empty()), "the blob has left the plate");
        // The ranges of plate alone (the last one shares its range with the blob: computed in full).
        let alone = 0..plate.end / crate::model::PAIR_BLOCK * crate::model::PAIR_BLOCK;
        assert!(quiet_seen && alone.clone().all(|i| state.quiet_static[i]), "the plate's particles are left alone");
        assert!(touched.iter().any(|i| alone.contains(i)), "some of them were touched");
        for i in plate {
            assert_eq!((state.number_density[i], state.density[i], state.pressure[i]), rest(&state, i), "plate particle {i}");
        }
    }
}
