//! The pressure (eq. 2) and viscosity (eq. 3) pair forces of the force pass, four neighbours at a time:
//! within a fluid body, and between bodies as the interaction force of eq. 7 (the same terms, with the
//! mean of the two bodies' viscosities).
//!
//! Pressure on i from j, in its variationally consistent number-density form −(P_i V_i² + P_j V_j²)
//! ∇W(x_i − x_j) with V = 1/δ: exactly antisymmetric in (i, j), and conservative for an equation of state
//! P(δ) with δ by summation. The paper's −V_i V_j (P_i + P_j)/2 ∇W has the same pair structure but, since
//! Σ_j V_j ∇W ≈ 0 inside a fluid, it approximates only −½ V_i ∇P (half the pressure gradient) and does
//! not derive from an energy; with it, a tank at rest compresses twice as much and a soft body in contact
//! keeps ringing. Viscosity on i from j: μ V_i V_j (v_j − v_i) ∇²W(r), exactly antisymmetric too.

use glam::{Mat4, Vec3, Vec4};
use rayon::prelude::*;

use crate::desc::MatterState;
use crate::math::sqrt4;
use crate::model::{Model, PAIR_BLOCK};
use crate::solver::density_diffusion;
use crate::solver::kernel::Kernel;
use crate::solver::neighbors::Listed;
use crate::state::State;

/// What the force pass reads of a neighbour j, packed so that one pair costs three 16-byte loads and four
/// neighbours transpose into lanes: position and P V², velocity and volume V = 1/δ, and what the pair's
/// viscosity and density diffusion need of j (its viscosity μ, its diffusion ratio s and body key).
/// Filled after the density pass.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(16))]
pub struct PairTerm {
    /// (x, P V²).
    pub xp: Vec4,
    /// (v, V).
    pub vv: Vec4,
    /// (s, key, μ, 0): the density diffusion's ratio s and key (`density_diffusion::pack_terms`; s = 0,
    /// key = −1 when the step does not diffuse), and the viscosity μ.
    pub sm: Vec4,
}

/// Pack the per-particle terms of the force pass, with the density diffusion's when `diffusion`. A static
/// particle without neighbours (`State::quiet_static`, as the density pass just found it) is left as it
/// is: no pair reads its terms (a static j is listed by a moving i exactly when i is listed by j, and
/// static pairs are never listed).
#[inline(never)]
pub fn pack_pair_terms(model: &Model, state: &mut State, diffusion: bool) {
    let (pos, vel, delta, pres, diffused) = (&state.position, &state.velocity, &state.number_density, &state.pressure, &state.density_diffusion);
    let inv_d0 = 1.0 / model.solver.rest_number_density;
    let quiet = &state.quiet_static;
    state.pair_terms.par_chunks_mut(PAIR_BLOCK).enumerate().for_each(|(c, terms)| {
        let r = c * PAIR_BLOCK..c * PAIR_BLOCK + terms.len();
        if quiet[r.clone()].iter().all(|&q| q) {
            return;
        }
        let inputs = pos[r.clone()].iter().zip(&vel[r.clone()]).zip(&delta[r.clone()]).zip(&pres[r.clone()]).zip(&model.viscosity[r.clone()]);
        let inputs = inputs.zip(model.particle_state[r.clone()].iter().zip(&model.particle_body[r.clone()]).zip(&diffused[r.clone()]));
        for ((t, (((((x, v), d), p), mu), ((&kind, &body), dd))), &q) in terms.iter_mut().zip(inputs).zip(&quiet[r]) {
            if q {
                continue;
            }
            let vol = 1.0 / *d;
            // The diffusion's (s, key) of a fluid particle; a solid's key is −1 (its s is never read).
            let (s, key) = if diffusion && kind == MatterState::Fluid { density_diffusion::pack_terms(kind, body, *d * inv_d0, *dd) } else { (0.0, -1.0) };
            *t = PairTerm { xp: x.extend(*p * (vol * vol)), vv: v.extend(vol), sm: Vec4::new(s, key, *mu, 0.0) };
        }
    });
}

/// Neighbours evaluated together in the pair loops, one per lane of a 4-wide vector.
pub(crate) const LANES: usize = 4;

/// Run `body` with `j`, `n` for the neighbours `nb` of i in groups of `LANES`, `n` of each group real: the
/// full groups with `n` = `LANES` (a constant, so their lane masks fold away), then the last one, padded
/// with i itself. A macro, so that the body is inlined in both loops (a closure called twice is not).
macro_rules! for_lane_groups {
    ($nb:expr, $i:expr, |$j:ident, $n:ident| $body:block) => {{
        const L: usize = $crate::solver::fluid::LANES;
        let (full, rest) = $nb.as_chunks::<L>();
        for c in full {
            let $j: [usize; L] = c.map(|n| n as usize);
            let $n = L;
            $body
        }
        if !rest.is_empty() {
            let mut $j = [$i; L];
            for (l, &n) in rest.iter().enumerate() {
                $j[l] = n as usize;
            }
            let $n = rest.len();
            $body
        }
    }};
}
pub(crate) use for_lane_groups;

/// Lanes `0..n` of a 4-wide vector.
#[inline(always)]
pub(crate) fn first_lanes(n: usize) -> glam::BVec4A {
    Vec4::new(0.0, 1.0, 2.0, 3.0).cmplt(Vec4::splat(n as f32))
}

/// Pressure (eq. 2) and viscosity (eq. 3; eq. 7 between bodies, with the viscosity `mu` of each pair)
/// forces on i from four neighbours j, as (x, y, z) lanes; lanes at or past `n` give zero: exactly
/// antisymmetric (the force on j from i is the negation). Listed pairs beyond h (the Verlet skin) get zero
/// from the kernels.
#[cfg(test)]
pub(crate) fn pair_forces4(k: &Kernel, ti: &PairTerm, tj: [&PairTerm; LANES], mu: Vec4, n: usize) -> [Vec4; 3] {
    pair_lanes4(k, ti, &Lanes::of(tj), mu, n).0
}

/// Four neighbours' packed terms in lanes: `a` the x, y, z, P V² lanes, `b` the velocities and V, `c`
/// s, key and μ (the columns of the terms, transposed).
pub(crate) struct Lanes {
    a: Mat4,
    b: Mat4,
    c: Mat4,
}

impl Lanes {
    #[inline(always)]
    fn of(tj: [&PairTerm; LANES]) -> Self {
        Lanes {
            a: Mat4::from_cols(tj[0].xp, tj[1].xp, tj[2].xp, tj[3].xp).transpose(),
            b: Mat4::from_cols(tj[0].vv, tj[1].vv, tj[2].vv, tj[3].vv).transpose(),
            c: Mat4::from_cols(tj[0].sm, tj[1].sm, tj[2].sm, tj[3].sm).transpose(),
        }
    }
}

/// [`pair_forces4`], with what the density diffusion reuses: x_i − x_j, W'(r)/r and the real lanes.
#[inline(always)]
fn pair_lanes4(k: &Kernel, ti: &PairTerm, t: &Lanes, mu: Vec4, n: usize) -> ([Vec4; 3], [Vec4; 3], Vec4, glam::BVec4A) {
    let (a, b) = (&t.a, &t.b);
    let d = [Vec4::splat(ti.xp.x) - a.x_axis, Vec4::splat(ti.xp.y) - a.y_axis, Vec4::splat(ti.xp.z) - a.z_axis];
    let r = sqrt4(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    // −(P_i V_i² + P_j V_j²) ∇W and μ V_i V_j (v_j − v_i) ∇²W (where μ > 0).
    let gs = k.grad_scale4(r);
    let p = -(Vec4::splat(ti.xp.w) + a.w_axis);
    let s = mu * (Vec4::splat(ti.vv.w) * b.w_axis) * k.laplacian4(r);
    let s = Vec4::select(mu.cmpgt(Vec4::ZERO), s, Vec4::ZERO);
    let dv = [b.x_axis - ti.vv.x, b.y_axis - ti.vv.y, b.z_axis - ti.vv.z];
    let real = first_lanes(n);
    ([0, 1, 2].map(|c| Vec4::select(real, d[c] * gs * p + dv[c] * s, Vec4::ZERO)), d, gs, real)
}

/// Σ_j of the pair forces on i over the neighbours `nb` (four at a time). `SHARED`: the pairs shared with
/// i's block (one body: the viscosity is i's own), each j also getting the opposite force, subtracted from
/// `acc[j − start]`'s x, y, z; else the viscosity of each pair is the mean of the two bodies'. The lane sums
/// are another summation order of the same terms.
///
/// With `DIFF` (the step diffuses density), `gh` = ρ0 g/B of i's fluid: the same pairs' density diffusion
/// sum Σ_j u_ij V_j is returned too (`density_diffusion.rs`), and with `SHARED` each j gets −u_ij V_i in
/// `acc[j − start].w` (the pass without it is unchanged).
///
/// # Safety
/// `nb` is (a part of) a list of the grid `terms` was checked against, and i one of its particles
/// ([`Listed::lanes`]).
#[inline(always)]
pub(crate) unsafe fn pair_force_sum<const DIFF: bool, const SHARED: bool>(
    k: &Kernel,
    terms: Listed<PairTerm>,
    i: usize,
    nb: &[u32],
    start: usize,
    acc: &mut [Vec4],
    gh: Vec3,
) -> (Vec3, f32) {
    let ti = terms.get(i);
    let mui = Vec4::splat(ti.sm.z);
    let mut sum = [Vec4::ZERO; 3];
    let mut dsum = Vec4::ZERO;
    for_lane_groups!(nb, i, |j, n| {
        // SAFETY: the contract above.
        let t = Lanes::of(unsafe { terms.lanes(j) });
        // The mean of the two viscosities; for a pair of one body that is μ_i itself.
        let mu = if SHARED { mui } else { Vec4::splat(0.5) * (mui + t.c.z_axis) };
        let (f, x, gs, real) = pair_lanes4(k, ti, &t, mu, n);
        for c in 0..3 {
            sum[c] += f[c];
        }
        let uvi = if DIFF {
            let (uv, u) = density_diffusion::pair_terms4((ti.sm, gh), t.c.x_axis, t.c.y_axis, &x, gs, t.b.w_axis, real);
            dsum += uv;
            u * Vec4::splat(ti.vv.w)
        } else {
            Vec4::ZERO
        };
        if SHARED {
            // Lanes back to vectors: column l is (f_x, f_y, f_z, u V_i) of lane l.
            let per_lane = Mat4::from_cols(f[0], f[1], f[2], uvi).transpose();
            for (l, &j) in j.iter().enumerate().take(n) {
                acc[j - start] -= per_lane.col(l);
            }
        }
    });
    (Vec3::new(sum[0].element_sum(), sum[1].element_sum(), sum[2].element_sum()), dsum.element_sum())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The pressure and viscosity force on i from j of the module doc, one pair in scalar arithmetic
    /// (the oracle of the lane code): −(P_i V_i² + P_j V_j²) ∇W + μ V_i V_j (v_j − v_i) ∇²W (μ > 0).
    pub(crate) fn scalar_pair_force(k: &Kernel, ti: &PairTerm, tj: &PairTerm, mu: f32) -> Vec3 {
        let d = ti.xp.truncate() - tj.xp.truncate();
        let r = d.length();
        let mut f = (d * k.grad_scale(r)) * -(ti.xp.w + tj.xp.w);
        if mu > 0.0 {
            f += (tj.vv.truncate() - ti.vv.truncate()) * (mu * (ti.vv.w * tj.vv.w) * k.laplacian(r));
        }
        f
    }

    #[test]
    fn lane_forces_equal_the_scalar_pair_terms() {
        let k = Kernel::new(0.04);
        let mut seed = 7u32;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed as f32 / u32::MAX as f32
        };
        let term = |rnd: &mut dyn FnMut() -> f32| PairTerm {
            xp: Vec4::new(rnd() * 0.05, rnd() * 0.05, rnd() * 0.05, rnd() * 1e5),
            vv: Vec4::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5, 8000.0 + rnd() * 4000.0),
            sm: Vec4::ZERO,
        };
        for _ in 0..200 {
            let ti = term(&mut rnd);
            let tj = [term(&mut rnd), term(&mut rnd), term(&mut rnd), term(&mut rnd)];
            let mu = Vec4::new(0.5, 0.0, rnd(), 2.0);
            let n = 1 + (rnd() * 3.99) as usize;
            let f = pair_forces4(&k, &ti, [&tj[0], &tj[1], &tj[2], &tj[3]], mu, n);
            for l in 0..LANES {
                let want = scalar_pair_force(&k, &ti, &tj[l], mu[l]);
                let want = if l < n { want } else { Vec3::ZERO };
                let got = Vec3::new(f[0][l], f[1][l], f[2][l]);
                // Equal values (a zero viscosity term may turn −0 into +0).
                assert_eq!(got, want, "lane {l}");
            }
        }
    }
}
