//! DFSPH's pair kernels (`solver/dfsph.rs`): the step's packed pair list, the factor pass that fills it
//! (1/D_i), and the passes each iteration runs over it (the divergence Σ_j (v_i − v_j)·∇W_ij, the velocity
//! change of a pressure increment) and the pressure forces.

use glam::{BVec4A, Mat4, Vec3, Vec3A, Vec4};
use rayon::prelude::*;

use super::{factor_floor, Solver, FLUID, MIN_DIVERGENCE_NEIGHBORS, STATIC};
use crate::desc::MatterState;
use crate::math::sqrt4;
use crate::solver::fluid::{first_lanes, for_lane_groups};
use crate::solver::neighbors::Listed;
use crate::model::Model;
use crate::state::State;

/// The pairs of a step's solves: positions do not move during the solves, so every iteration reads
/// ∇W_ij and j here instead of evaluating the kernel and reading the neighbour list again. Particle i's
/// pairs are entries `start[i]..start[i] + count[i]`, in the order of its neighbour list, only those
/// closer than h (the others have ∇W = 0, and add exactly nothing) and, for a solid particle, only those
/// with a fluid particle (the only ones any pass of a solid reads). `start` is the prefix sum of the
/// list lengths, so each particle has room for its whole list; the entries are grown to the particle
/// count times the longest list (rarely: the lists themselves grow only when a particle gets more
/// neighbours than ever before).
#[derive(Clone, Debug, Default)]
pub(super) struct PairList {
    /// ∇W_ij (x_i − x_j within h), 16-byte aligned for the SIMD loads of the pair loops.
    pub(super) gradient: Vec<Vec3A>,
    /// j.
    pub(super) other: Vec<u32>,
    pub(super) start: Vec<u32>,
    pub(super) count: Vec<u32>,
    /// The particle count of the lists `factors` filled this from: every j is below it.
    pub(super) particles: usize,
}

impl PairList {
    /// Σ_j f(∇W_ij, x[j]) over particle i's pairs, for the solve's per-particle arrays `x` (one entry per
    /// particle). Every j of the list is below the particle count the list was built for (`particles`,
    /// from the neighbour lists of those particles), so once `x` is checked to be that long, x[j] needs no
    /// bounds check per pair: the check and its branch were 2 of the 11 instructions a pair of the
    /// divergence pass (docs/performance.md, "cheaper pair loops").
    #[inline(always)]
    pub(super) fn sum<T: Copy, A: Copy + std::ops::Add<Output = A>>(&self, i: usize, x: &[T], zero: A, f: impl Fn(Vec3A, T) -> A) -> A {
        assert!(x.len() >= self.particles, "a solve array shorter than the pair list's particles");
        let (at, n) = (self.start[i] as usize, self.count[i] as usize);
        let mut acc = zero;
        for (g, &j) in self.gradient[at..at + n].iter().zip(&self.other[at..at + n]) {
            // SAFETY: j < self.particles <= x.len() (`factors` lists only neighbours of `particles` particles).
            acc = acc + f(*g, unsafe { *x.get_unchecked(j as usize) });
        }
        acc
    }
}

/// 1/D_i of every particle with a constraint (module doc), 0 elsewhere. Fluid:
/// D_i = |Σ_j ∇W_ij|²/m_i + Σ_{j fluid} |∇W_ij|²/m_j; a boundary (solid) particle with fluid neighbours,
/// which does not move in the solve: D_b = Σ_{j fluid} |∇W_bj|²/m_j. The divergence factor is the same
/// for fluid particles with at least [`MIN_DIVERGENCE_NEIGHBORS`] neighbours and boundary particles at
/// or above the rest density, else 0.
#[inline(never)]
pub(super) fn factors(model: &Model, state: &State, sv: &mut Solver) {
    let (pos, grid) = (&state.position, &state.grid);
    let n = pos.len();
    // Particle i's pairs start where its list would in the lists packed end to end.
    let (mut total, mut longest) = (0usize, 0usize);
    for (i, start) in sv.pairs.start[..n].iter_mut().enumerate() {
        *start = total as u32;
        let len = grid.neighbors(i).len();
        total += len;
        longest = longest.max(len);
    }
    sv.pairs.start[n] = total as u32;
    let room = (longest.max(1) * n).max(total);
    assert!(grid.particle_count() == n, "the neighbour lists are of another particle count");
    sv.pairs.particles = n;
    if sv.pairs.gradient.len() < room {
        sv.pairs.gradient.resize(room, Vec3A::ZERO);
        sv.pairs.other.resize(room, 0);
    }
    let ctx = FactorPass {
        k: &model.solver.kernel,
        kind: &model.particle_state,
        mass: &model.mass,
        d0: model.solver.rest_number_density,
        pos,
        grid,
        bd: &sv.boundary_density,
        start: &sv.pairs.start,
        floor: factor_floor(&model.solver.kernel, model.solver.spacing),
    };
    let out = FactorOut {
        gradient: &mut sv.pairs.gradient[..total],
        other: &mut sv.pairs.other[..total],
        factor: &mut sv.factor,
        divergence_factor: &mut sv.divergence_factor,
        count: &mut sv.pairs.count,
    };
    ctx.run(0..n, out);
}

/// What the factor pass reads.
struct FactorPass<'a> {
    k: &'a crate::solver::kernel::Kernel,
    kind: &'a [MatterState],
    mass: &'a [f32],
    d0: f32,
    pos: &'a [Vec3],
    grid: &'a crate::solver::neighbors::NeighborGrid,
    bd: &'a [f32],
    start: &'a [u32],
    floor: f32,
}

/// What the factor pass writes for a range of particles: their pairs (from the first one's start), 1/D_i,
/// the divergence factor and the pair counts.
struct FactorOut<'a> {
    gradient: &'a mut [Vec3A],
    other: &'a mut [u32],
    factor: &'a mut [f32],
    divergence_factor: &'a mut [f32],
    count: &'a mut [u32],
}

impl FactorPass<'_> {
    /// The particles of `range`, split in halves run in parallel down to 512 (safe split borrows: each
    /// half gets its own particles' outputs and pairs, which lie between their starts).
    fn run(&self, range: std::ops::Range<usize>, out: FactorOut<'_>) {
        if range.len() > 512 {
            let mid = range.start + range.len() / 2;
            let at = (self.start[mid] - self.start[range.start]) as usize;
            let (ga, gb) = out.gradient.split_at_mut(at);
            let (oa, ob) = out.other.split_at_mut(at);
            let (fa, fb) = out.factor.split_at_mut(mid - range.start);
            let (da, db) = out.divergence_factor.split_at_mut(mid - range.start);
            let (ca, cb) = out.count.split_at_mut(mid - range.start);
            rayon::join(
                || self.run(range.start..mid, FactorOut { gradient: ga, other: oa, factor: fa, divergence_factor: da, count: ca }),
                || self.run(mid..range.end, FactorOut { gradient: gb, other: ob, factor: fb, divergence_factor: db, count: cb }),
            );
            return;
        }
        let (k, kind, mass, pos) = (self.k, Listed::new(self.kind, self.grid), Listed::new(self.mass, self.grid), Listed::new(self.pos, self.grid));
        let base = self.start[range.start] as usize;
        for (o, i) in range.enumerate() {
            let fluid = *kind.get(i) == FLUID;
            let xi = *pos.get(i);
            let at = self.start[i] as usize - base;
            let (run_gradient, run_other) = (&mut out.gradient[at..], &mut out.other[at..]);
            let (mut sum, mut squares, mut count, mut len) = ([Vec4::ZERO; 3], Vec4::ZERO, 0u32, 0usize);
            // Four neighbours at a time (lanes), with the operations of `Kernel::gradient`: each ∇W_ij is
            // the scalar one bit for bit; the sums over the lanes are another summation order.
            for_lane_groups!(self.grid.neighbors(i), i, |j, n| {
                // SAFETY: j is of `self.grid`'s lists (or i), `pos` checked against it.
                let x = unsafe { pos.lanes(j) }.map(|x| *x);
                let d = [0, 1, 2].map(|c| Vec4::splat(xi[c]) - Vec4::new(x[0][c], x[1][c], x[2][c], x[3][c]));
                let r = sqrt4(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                let within = r.cmplt(Vec4::splat(k.h)) & first_lanes(n);
                let gs = k.grad_scale4(r);
                let g = d.map(|c| Vec4::select(within, c * gs, Vec4::ZERO));
                for c in 0..3 {
                    sum[c] += g[c];
                }
                let inside = within.bitmask();
                count += inside.count_ones();
                // SAFETY: as for `x`.
                let jf = unsafe { kind.lanes(j) }.map(|s| *s == FLUID);
                let other_fluid = BVec4A::new(jf[0], jf[1], jf[2], jf[3]);
                let m = unsafe { mass.lanes(j) };
                let m = Vec4::new(*m[0], *m[1], *m[2], *m[3]);
                squares += Vec4::select(other_fluid & within, (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]) / m, Vec4::ZERO);
                // The pairs kept: within h, and for a solid particle only those with a fluid one. Each lane
                // is written at the next free entry, which advances by its kept bit (no branch per lane).
                let keep = if fluid { inside } else { inside & other_fluid.bitmask() };
                if keep != 0 {
                    let lanes = Mat4::from_cols(g[0], g[1], g[2], Vec4::ZERO).transpose();
                    for (l, &jl) in j.iter().enumerate().take(n) {
                        (run_gradient[len], run_other[len]) = (Vec3A::from_vec4(lanes.col(l)), jl as u32);
                        len += ((keep >> l) & 1) as usize;
                    }
                }
            });
            out.count[o] = len as u32;
            let sum = Vec3::new(sum[0].element_sum(), sum[1].element_sum(), sum[2].element_sum());
            let squares = squares.element_sum();
            let mi = *mass.get(i);
            let den = if fluid { sum.length_squared() / mi + squares } else { squares };
            let f = if den * mi > self.floor { 1.0 / den } else { 0.0 };
            out.factor[o] = f;
            let active = if fluid { count >= MIN_DIVERGENCE_NEIGHBORS } else { self.bd[i] >= self.d0 };
            out.divergence_factor[o] = if active { f } else { 0.0 };
        }
    }
}

/// Σ_j (v_i − v_j)·∇W_ij of every particle (see [`divergence_of`]).
#[inline(never)]
pub(super) fn divergence(pairs: &PairList, v: &[Vec3A], out: &mut [f32]) {
    out.par_iter_mut().enumerate().with_min_len(512).for_each(|(i, o)| *o = divergence_of(pairs, v, i));
}

/// Σ_j (v_i − v_j)·∇W_ij: Dδ_i/Dt of a fluid particle over all its neighbours, or of a solid particle
/// over its fluid neighbours (the part of its boundary density that moves): its pairs.
#[inline(always)]
pub(super) fn divergence_of(pairs: &PairList, v: &[Vec3A], i: usize) -> f32 {
    let vi = v[i];
    // Per-component sums, added up once: a dot product per pair costs its horizontal adds each time.
    pairs.sum(i, v, Vec3A::ZERO, |g, vj| (vi - vj) * g).element_sum()
}

/// v*_i −= kick_dt/m_i Σ_j (Δκ_i + Δκ_j) ∇W_ij for every fluid particle over all its neighbours (solid
/// ones with their boundary Δκ_j): the pressure acceleration of the change Δκ = `inc`. Solids keep their
/// velocity.
#[inline(never)]
pub(super) fn apply_increment(model: &Model, pairs: &PairList, inc: &[f32], v: &mut [Vec3A], kick_dt: f32) {
    let (kind, mass) = (&model.particle_state, &model.mass);
    v.par_iter_mut().enumerate().with_min_len(512).for_each(|(i, vi)| {
        if kind[i] != FLUID {
            return;
        }
        let ki = inc[i];
        let acc = pairs.sum(i, inc, Vec3A::ZERO, |g, kj| g * (ki + kj));
        *vi -= acc * (kick_dt / mass[i]);
    });
}

/// Add the pressure forces of κ = P V² to `State::force`: each pair of a fluid particle with any
/// particle, −(κ_i + κ_j) ∇W_ij (eq. 2), with its negation on the other particle (for static ones only
/// for a probe, as the force pass). Exactly antisymmetric.
#[inline(never)]
pub(super) fn add_pressure_forces(model: &Model, state: &mut State, pairs: &PairList, kappa: &[f32]) {
    let (kind, body) = (&model.particle_state, &model.particle_body);
    state.force.par_iter_mut().enumerate().with_min_len(512).for_each(|(i, f)| {
        if kind[i] == STATIC && !model.static_force[body[i] as usize] {
            return;
        }
        let ki = kappa[i];
        // ∇W_ji = −∇W_ij exactly (the same operations on the negated difference).
        let acc = pairs.sum(i, kappa, Vec3A::ZERO, |g, kj| g * (ki + kj));
        *f += Vec3::from(-acc);
    });
}
