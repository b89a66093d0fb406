//! Neighbour search on a uniform grid with cells of the support radius.
//!
//! Each update: bounding box of the particles, a cell key per particle, a counting sort of particle
//! indices by cell (x-fastest keys, so the three cells of a row are one contiguous run), a copy of the
//! positions in that cell order (coherent reads), then a per-particle neighbour list in CSR form built in
//! parallel (count, prefix sum, fill). When the particles spread so far that a dense grid would be too
//! large (a diverging run, a body far away), keys are hashed instead and candidates are filtered by their
//! true cell, so the result is the same. Linear in N; buffers are reused between updates.

use glam::Vec3;
use rayon::prelude::*;

/// Neighbour lists of every particle within the support radius (self excluded).
#[derive(Clone, Debug, Default)]
pub struct NeighborGrid {
    frame: GridFrame,
    keys: Vec<u32>,
    cell_start: Vec<u32>,
    sorted: Vec<u32>,
    sorted_pos: Vec<Vec3>,
    counts: Vec<u32>,
    offsets: Vec<u32>,
    list: Vec<u32>,
}

/// Where the grid lies and how a cell maps to a key of the cell table.
#[derive(Clone, Copy, Debug, Default)]
struct GridFrame {
    radius: f32,
    origin: Vec3,
    dims: [i64; 3],
    hashed: bool,
    table: usize,
}

impl GridFrame {
    #[inline(always)]
    fn coords(&self, p: Vec3) -> [i64; 3] {
        let c = (p - self.origin) / self.radius;
        [c.x.floor() as i64, c.y.floor() as i64, c.z.floor() as i64]
    }

    #[inline(always)]
    fn key(&self, c: [i64; 3]) -> usize {
        if self.hashed {
            let h = (c[0].wrapping_mul(73_856_093)) ^ (c[1].wrapping_mul(19_349_663)) ^ (c[2].wrapping_mul(83_492_791));
            (h as u64 % self.table as u64) as usize
        } else {
            (c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])) as usize
        }
    }

    /// Key of a position; non-finite positions get the sentinel `table` (an extra, never queried bucket).
    #[inline(always)]
    fn key_of(&self, p: Vec3) -> u32 {
        if p.is_finite() {
            self.key(self.coords(p)) as u32
        } else {
            self.table as u32
        }
    }
}

/// A raw pointer that may be shared between rayon tasks writing disjoint ranges.
#[derive(Clone, Copy)]
struct SharedMut<T>(*mut T);
unsafe impl<T> Send for SharedMut<T> {}
unsafe impl<T> Sync for SharedMut<T> {}

impl<T> SharedMut<T> {
    /// The pointer (a method, so closures capture the Sync wrapper and not the raw field).
    #[inline(always)]
    fn ptr(&self) -> *mut T {
        self.0
    }
}

const HASH_TABLE_FACTOR: usize = 2;
const MAX_DENSE_CELLS: i64 = 1 << 24;

impl NeighborGrid {
    pub fn new() -> Self {
        Self::default()
    }

    /// Neighbours j ≠ i of particle i with |x_i − x_j| < radius, as of the last update.
    #[inline(always)]
    pub fn neighbors(&self, i: usize) -> &[u32] {
        &self.list[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Total number of (ordered) neighbour pairs.
    pub fn pair_count(&self) -> usize {
        self.list.len()
    }

    /// Particle indices in cell order (for cache-coherent traversals and reordering).
    pub fn cell_order(&self) -> &[u32] {
        &self.sorted
    }

    /// Rebuild all neighbour lists for `positions` and support `radius`. Non-finite positions are treated
    /// as having no neighbours (the stepper reports them as divergence).
    pub fn update(&mut self, positions: &[Vec3], radius: f32) {
        self.update_filtered(positions, radius, |_, _| true);
    }

    /// As `update`, keeping only the pairs (i, j) for which `keep(i, j)` holds (it is asked for i's list).
    pub fn update_filtered(&mut self, positions: &[Vec3], radius: f32, keep: impl Fn(usize, usize) -> bool + Sync) {
        let n = positions.len();
        let (lo, hi) = positions
            .par_iter()
            .filter(|p| p.is_finite())
            .fold(|| (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), &p| (lo.min(p), hi.max(p)))
            .reduce(|| (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |a, b| (a.0.min(b.0), a.1.max(b.1)));
        let (lo, hi) = if lo.x > hi.x { (Vec3::ZERO, Vec3::ZERO) } else { (lo, hi) };
        let origin = lo - Vec3::splat(radius);
        let ext = ((hi - origin) / radius).floor();
        // One empty cell of margin on each side, so the 3×3×3 block of any particle stays inside.
        let dims = [ext.x as i64 + 3, ext.y as i64 + 3, ext.z as i64 + 3];
        let cells = dims[0].checked_mul(dims[1]).and_then(|v| v.checked_mul(dims[2]));
        let limit = MAX_DENSE_CELLS.max(8 * n as i64).min(1 << 27);
        let dense_ok = ext.is_finite() && cells.is_some_and(|c| c <= limit);
        let table = if dense_ok { cells.unwrap() as usize } else { (HASH_TABLE_FACTOR * n).max(1024) };
        // Hashed cells are anchored at the world origin: anchoring them at a far-away bounding box corner
        // would cost f32 precision in the cell coordinates of ordinary particles.
        let origin = if dense_ok { origin } else { Vec3::ZERO };
        self.frame = GridFrame { radius, origin, dims, hashed: !dense_ok, table };
        let frame = self.frame;
        self.keys.resize(n, 0);
        self.keys.par_iter_mut().zip(positions.par_iter()).for_each(|(k, &p)| *k = frame.key_of(p));

        // Counting sort of particle indices by key.
        self.cell_start.clear();
        self.cell_start.resize(table + 2, 0);
        for &k in &self.keys {
            self.cell_start[k as usize + 1] += 1;
        }
        for c in 1..self.cell_start.len() {
            self.cell_start[c] += self.cell_start[c - 1];
        }
        self.sorted.resize(n, 0);
        self.counts.clear();
        self.counts.extend_from_slice(&self.cell_start[..table + 1]);
        for (i, &k) in self.keys.iter().enumerate() {
            let slot = &mut self.counts[k as usize];
            self.sorted[*slot as usize] = i as u32;
            *slot += 1;
        }
        self.sorted_pos.resize(n, Vec3::ZERO);
        let sorted = &self.sorted;
        self.sorted_pos.par_iter_mut().zip(sorted.par_iter()).for_each(|(sp, &i)| *sp = positions[i as usize]);

        // Neighbour lists: count, prefix sum, fill.
        self.counts.clear();
        self.counts.resize(n, 0);
        {
            let this = &*self;
            let counts = SharedMut(this.counts.as_ptr() as *mut u32);
            (0..n).into_par_iter().with_min_len(256).for_each(|i| {
                let mut c = 0u32;
                this.for_each_candidate(positions[i], i, |j| c += keep(i, j as usize) as u32);
                // SAFETY: each i is written by exactly one task.
                unsafe { *counts.ptr().add(i) = c };
            });
        }
        self.offsets.resize(n + 1, 0);
        self.offsets[0] = 0;
        for i in 0..n {
            self.offsets[i + 1] = self.offsets[i] + self.counts[i];
        }
        let total = self.offsets[n] as usize;
        self.list.resize(total, 0);
        {
            let this = &*self;
            let list = SharedMut(this.list.as_ptr() as *mut u32);
            (0..n).into_par_iter().with_min_len(256).for_each(|i| {
                let mut at = this.offsets[i] as usize;
                this.for_each_candidate(positions[i], i, |j| {
                    if keep(i, j as usize) {
                        // SAFETY: particle i owns list[offsets[i]..offsets[i+1]], disjoint across tasks.
                        unsafe { *list.ptr().add(at) = j };
                        at += 1;
                    }
                });
            });
        }
    }

    /// Calls `f(j)` for every particle j ≠ i within the radius of `p` (the position of i).
    #[inline(always)]
    fn for_each_candidate(&self, p: Vec3, i: usize, mut f: impl FnMut(u32)) {
        if !p.is_finite() {
            return;
        }
        let fr = &self.frame;
        let r2 = fr.radius * fr.radius;
        let c = fr.coords(p);
        if fr.hashed {
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let cc = [c[0] + dx, c[1] + dy, c[2] + dz];
                        let k = fr.key(cc);
                        let (s, e) = (self.cell_start[k] as usize, self.cell_start[k + 1] as usize);
                        for idx in s..e {
                            let q = self.sorted_pos[idx];
                            if fr.coords(q) != cc {
                                continue;
                            }
                            let j = self.sorted[idx];
                            if j as usize != i && (q - p).length_squared() < r2 {
                                f(j);
                            }
                        }
                    }
                }
            }
        } else {
            for dz in -1..=1 {
                for dy in -1..=1 {
                    if c[1] + dy < 0 || c[1] + dy >= fr.dims[1] || c[2] + dz < 0 || c[2] + dz >= fr.dims[2] {
                        continue;
                    }
                    // The row of three cells x-1..x+1 is one contiguous run of the sorted array.
                    let k0 = fr.key([(c[0] - 1).max(0), c[1] + dy, c[2] + dz]);
                    let k1 = fr.key([(c[0] + 1).min(fr.dims[0] - 1), c[1] + dy, c[2] + dz]);
                    let (s, e) = (self.cell_start[k0] as usize, self.cell_start[k1 + 1] as usize);
                    for idx in s..e {
                        let q = self.sorted_pos[idx];
                        if (q - p).length_squared() < r2 {
                            let j = self.sorted[idx];
                            if j as usize != i {
                                f(j);
                            }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(points: &[Vec3], r: f32) -> Vec<Vec<u32>> {
        points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let mut v: Vec<u32> = (0..points.len() as u32)
                    .filter(|&j| j as usize != i && (points[j as usize] - *p).length_squared() < r * r)
                    .collect();
                v.sort();
                v
            })
            .collect()
    }

    fn check(points: &[Vec3], r: f32) {
        let mut g = NeighborGrid::new();
        g.update(points, r);
        let expect = brute(points, r);
        for (i, e) in expect.iter().enumerate() {
            let mut got = g.neighbors(i).to_vec();
            got.sort();
            assert_eq!(&got, e, "particle {i} at {}", points[i]);
        }
    }

    struct Rng(u64);
    impl Rng {
        fn f(&mut self) -> f32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    #[test]
    fn matches_brute_force_on_random_clouds() {
        let mut rng = Rng(0x9E3779B97F4A7C15);
        for n in [1usize, 2, 50, 700, 3000] {
            let pts: Vec<Vec3> = (0..n).map(|_| Vec3::new(rng.f(), rng.f(), rng.f()) * 0.6 - 0.3).collect();
            check(&pts, 0.04);
        }
    }

    #[test]
    fn points_on_cell_borders() {
        // A lattice whose points sit exactly on cell boundaries and at exactly the radius.
        let r = 0.04f32;
        let mut pts = Vec::new();
        for i in 0..12 {
            for j in 0..12 {
                for k in 0..6 {
                    pts.push(Vec3::new(i as f32, j as f32, k as f32) * (r * 0.5));
                }
            }
        }
        check(&pts, r);
    }

    #[test]
    fn far_outside_the_initial_bounds_uses_hashing_and_stays_exact() {
        let mut rng = Rng(77);
        let mut pts: Vec<Vec3> = (0..2000).map(|_| Vec3::new(rng.f(), rng.f(), rng.f()) * 0.3).collect();
        // Particles far away (as after a blow-up) and a cluster there.
        for k in 0..50 {
            pts.push(Vec3::new(1.0e4, -3.0e4, 2.0e4) + Vec3::new(rng.f(), rng.f(), rng.f()) * 0.05 + Vec3::X * k as f32 * 1e-3);
        }
        pts.push(Vec3::new(-5.0e5, 0.0, 0.0));
        let mut g = NeighborGrid::new();
        g.update(&pts, 0.04);
        assert!(g.frame.hashed, "a huge bounding box should switch to hashing");
        check(&pts, 0.04);
        // Re-using the same grid for a compact cloud goes back to dense and is still exact.
        let compact: Vec<Vec3> = pts[..2000].to_vec();
        g.update(&compact, 0.04);
        assert!(!g.frame.hashed);
        check(&compact, 0.04);
    }

    #[test]
    fn filtered_lists_keep_exactly_the_accepted_pairs() {
        let mut rng = Rng(5);
        let pts: Vec<Vec3> = (0..1500).map(|_| Vec3::new(rng.f(), rng.f(), rng.f()) * 0.3).collect();
        let keep = |i: usize, j: usize| (i + j) % 3 != 0;
        let mut g = NeighborGrid::new();
        g.update_filtered(&pts, 0.04, keep);
        for (i, e) in brute(&pts, 0.04).iter().enumerate() {
            let mut got = g.neighbors(i).to_vec();
            got.sort();
            let want: Vec<u32> = e.iter().copied().filter(|&j| keep(i, j as usize)).collect();
            assert_eq!(got, want);
        }
    }

    #[test]
    fn non_finite_points_have_no_neighbours() {
        let pts = vec![Vec3::ZERO, Vec3::splat(f32::NAN), Vec3::new(0.01, 0.0, 0.0)];
        let mut g = NeighborGrid::new();
        g.update(&pts, 0.04);
        assert_eq!(g.neighbors(0), &[2]);
        assert!(g.neighbors(1).is_empty());
    }
}
