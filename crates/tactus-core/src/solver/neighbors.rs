//! Neighbour search on a uniform grid with cells of half the search radius.
//!
//! Each update: bounding box of the particles, a cell key per particle, a counting sort of particle
//! indices by cell (x-fastest keys, so the five cells of a row are one contiguous run), a copy of the
//! positions in that cell order (coherent reads), then the neighbour lists in fixed-capacity slots per
//! particle (the capacity grows, and the lists are redone, only if a particle has more neighbours than ever
//! before). Each pair of particles is tested once, from the one earlier in cell order, which scans only the
//! forward half of its query block, and written to both lists (a parallel scan, a serial pass in cell order
//! that hands each pair to its later particle, a parallel pass that closes each list up): the lists come
//! out entry for entry as a scan of every particle's whole block gives them. When the particles spread so far that a dense grid would be too
//! large (a diverging run, a body far away), keys are hashed instead and candidates are filtered by their
//! true cell, so the result is the same. Linear in N; buffers are reused between updates.
//!
//! Fixed particles (static bodies) can be declared: they are sorted into a cell table of their own once,
//! and later updates sort only the moving particles; fixed particles then look for neighbours among the
//! moving ones only (the caller groups fixed particles together, so fixed-fixed pairs are never wanted).
//!
//! Pair groups: particles with the same group id (not [`NO_GROUP`]) are never neighbours of each other.
//! The stepper puts each rigid body's and all static particles in a group, since no pass uses those pairs;
//! cells holding a single group are then skipped whole, so the inside of a rigid body or a wall costs
//! almost nothing.
//!
//! Pair blocks (`update_blocked`): disjoint index ranges; each list is then ordered as the neighbours in
//! the particle's block above it, those outside its block, and those in its block below it, so that the
//! density and force passes evaluate a pair inside a block once, from its lower particle, and apply it to
//! both (the stepper's blocks are aligned index ranges of a fluid body, `Model::pair_block`).

use glam::Vec3;
use rayon::prelude::*;

/// Group id of particles that pair with everything.
pub const NO_GROUP: u32 = u32::MAX;
/// Marker of a cell whose particles are not all of one group.
const MIXED: u32 = u32::MAX - 1;

/// A per-particle array checked once to cover every particle of a neighbour grid's lists, so that a pair
/// loop reads it at the listed indices without a bounds check and its branch per pair (at 4 pairs a lane
/// group, 8 of the ~100 instructions of a group in the density pass: docs/performance.md, "cheaper pair loops").
#[derive(Clone, Copy)]
pub(crate) struct Listed<'a, T>(&'a [T]);

impl<'a, T> Listed<'a, T> {
    /// `x`, which must have an entry for each of the grid's particles.
    #[inline(always)]
    pub(crate) fn new(x: &'a [T], grid: &NeighborGrid) -> Self {
        assert!(x.len() >= grid.particle_count(), "a per-particle array shorter than the neighbour lists' particles");
        Listed(x)
    }

    /// x[i], checked.
    #[inline(always)]
    pub(crate) fn get(&self, i: usize) -> &'a T {
        &self.0[i]
    }

    /// x[j] of four lanes.
    ///
    /// # Safety
    /// Each j is an entry of the lists of the grid this was made with, or one of its particles (below
    /// its particle count): the grid lists only indices of its particles, and `new` checked that `x` has
    /// an entry for each.
    #[inline(always)]
    pub(crate) unsafe fn lanes(&self, j: [usize; 4]) -> [&'a T; 4] {
        debug_assert!(j.iter().all(|&j| j < self.0.len()));
        // SAFETY: the caller's contract above.
        j.map(|j| unsafe { self.0.get_unchecked(j) })
    }
}
/// Neighbour lists of every particle within the search radius (self excluded).
#[derive(Clone, Debug, Default)]
pub struct NeighborGrid {
    moving: CellTable,
    fixed: CellTable,
    /// Indices of the moving / fixed particles (all particles are moving when none is declared fixed).
    moving_idx: Vec<u32>,
    fixed_idx: Vec<u32>,
    /// The index ranges of the moving particles (a static body is a range of fixed ones): the passes over
    /// the lists run over these only (a tank of 11,000 static particles costs nothing there).
    moving_runs: Vec<(usize, usize)>,
    /// Radius and particle count the fixed table was built for.
    fixed_for: Option<(f32, usize)>,
    counts: Vec<u32>,
    /// Per particle: how many of its neighbours come first in its list as its upper neighbours, and how
    /// many of those are in its block (see [`NeighborGrid::upper_neighbors`]).
    upper: Vec<u32>,
    shared: Vec<u32>,
    /// Per particle, while the lists are built (see `update_blocked`): its forward neighbours in the
    /// moving table, all it found itself (those and its fixed neighbours), and its earlier neighbours
    /// written to it by others.
    forward: Vec<u32>,
    found: Vec<u32>,
    below: Vec<u32>,
    capacity: usize,
    list: Vec<u32>,
    pairs: usize,
}

/// A set of particles sorted by cell.
#[derive(Clone, Debug, Default)]
struct CellTable {
    frame: GridFrame,
    keys: Vec<u32>,
    cell_start: Vec<u32>,
    /// Per cell: the one group all its particles share, or `MIXED` / `NO_GROUP`.
    cell_group: Vec<u32>,
    /// Particle indices in cell order, and their positions in that order.
    sorted: Vec<u32>,
    sorted_pos: Vec<Vec3>,
    /// Per particle index (of all particles, not only this table's): its place in `sorted` (set for the
    /// members only).
    rank: Vec<u32>,
    scatter: Vec<u32>,
    /// Per cell of a dense table built with `reach` (empty otherwise): bit `5 (dz + 2) + (dy + 2)` is set
    /// when the row of the query block at (dy, dz) holds a particle of this table. A query skips the other
    /// rows before any setup, and a query from a cell with none finds nothing here (a fluid particle far
    /// from the walls); near a wall most rows are empty (issue 11: 21% of a rebuild was the fixed scan).
    rows: Vec<u32>,
    /// Whether the room of a dense table was reserved (`GROWTH_ROOM`).
    reserved: bool,
}

/// Where the grid lies and how a cell maps to a key of the cell table.
#[derive(Clone, Copy, Debug, Default)]
struct GridFrame {
    radius: f32,
    cell: f32,
    origin: Vec3,
    dims: [i64; 3],
    hashed: bool,
    table: usize,
    /// Cells by which the dense scan loosens its row bounds (see `CellTable::scan`): far more than the f32
    /// rounding of cell coordinates (which grows with the grid's size) and of distances.
    slack: f32,
}

/// Cells per search radius: a query scans (2 SUB + 1)³ cells of side radius/SUB, a volume of
/// (2 + 1/SUB)³ radius³ (15.6 r³ for SUB = 2 against 27 r³ with cells of the radius: 42% fewer candidates).
const SUB: i64 = 2;

/// Cells of a query block along one axis.
const ROW: usize = (2 * SUB + 1) as usize;

impl GridFrame {
    #[inline(always)]
    fn coords(&self, p: Vec3) -> [i64; 3] {
        let c = (p - self.origin) / self.cell;
        [floor(c.x), floor(c.y), floor(c.z)]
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

/// `x.floor() as i64` without the library call `floor` is on x86-64 without SSE4.1 (1% of the haptic
/// case's instructions, three a query): the truncation, one less where it rounded a negative x up. Exact:
/// a non-integer x has |x| < 2²³, so its truncation converts back to f32 exactly, and an integer x is its
/// own truncation; NaN gives 0 and ±∞ the saturated bounds, as the cast of `floor` does.
#[inline(always)]
fn floor(x: f32) -> i64 {
    let t = x as i64;
    t.saturating_sub((t as f32 > x) as i64)
}

/// Move the elements with `first` to the front of `v` (branch-free, not stable); returns their count.
#[inline(always)]
fn partition(v: &mut [u32], first: impl Fn(u32) -> bool) -> usize {
    let mut n = 0;
    for k in 0..v.len() {
        let x = v[k];
        v.swap(k, n);
        n += first(x) as usize;
    }
    n
}

const HASH_TABLE_FACTOR: usize = 2;
/// A dense cell table reserves this many times the cells of its first dense build.
const GROWTH_ROOM: usize = 4;
const MAX_DENSE_CELLS: i64 = 1 << 24;
/// Neighbour slots per particle to start with: the lattice has 33 neighbours within h = 2 spacings and
/// about 45 within h (1 + SKIN); 56 leaves room for a few percent of compression (with 48, a splash of
/// the δ-SPH fluid reached 49 and grew the lists mid-run).
const INITIAL_CAPACITY: usize = 56;

impl CellTable {
    /// Sort the particles `idx` (indices into `positions`) by cell.
    /// With `reach`, also the per-cell row masks of `CellTable::rows` (worth it for a table built once).
    fn build(&mut self, positions: &[Vec3], idx: &[u32], radius: f32, groups: Option<&[u32]>, reach: bool) {
        let n = idx.len();
        let (lo, hi) = idx
            .par_iter()
            .map(|&i| positions[i as usize])
            .filter(|p| p.is_finite())
            .fold(|| (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), p| (lo.min(p), hi.max(p)))
            .reduce(|| (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |a, b| (a.0.min(b.0), a.1.max(b.1)));
        let (lo, hi) = if lo.x > hi.x { (Vec3::ZERO, Vec3::ZERO) } else { (lo, hi) };
        let cell = radius / SUB as f32;
        let origin = lo - Vec3::splat(SUB as f32 * cell);
        let ext = ((hi - origin) / cell).floor();
        // SUB empty cells of margin on each side, so the query block of any member stays inside.
        let m = 2 * SUB + 1;
        let dims = [ext.x as i64 + m, ext.y as i64 + m, ext.z as i64 + m];
        let cells = dims[0].checked_mul(dims[1]).and_then(|v| v.checked_mul(dims[2]));
        let limit = MAX_DENSE_CELLS.max(8 * n as i64).min(1 << 27);
        let dense_ok = ext.is_finite() && cells.is_some_and(|c| c <= limit);
        let hash_table = (HASH_TABLE_FACTOR * n).max(1024);
        if dense_ok && !self.reserved {
            // Room to grow, reserved at the first dense build: see below.
            let reserve = (GROWTH_ROOM * cells.unwrap() as usize).max(hash_table) + 2;
            for v in [&mut self.cell_start, &mut self.cell_group, &mut self.scatter] {
                v.reserve(reserve.saturating_sub(v.len()));
            }
            self.reserved = true;
        }
        // A dense table that outgrows the cells reserved at its first dense build (a fluid spreading through an
        // open scene) is hashed instead, at the same corner: the same cells, so the lists come out the
        // same and in the same order (the hashed scan visits a row's cells in x order, and each cell's
        // particles in index order, as the dense one), and nothing is reallocated while stepping.
        let dense = dense_ok && cells.is_some_and(|c| c as usize + 2 <= self.cell_start.capacity());
        let table = if dense { cells.unwrap() as usize } else { hash_table };
        // Hashed cells of a far-flung cloud are anchored at the world origin: anchoring them at a far-away
        // bounding box corner would cost f32 precision in the cell coordinates of ordinary particles.
        let origin = if dense_ok { origin } else { Vec3::ZERO };
        let slack = 1e-3 + 1e-6 * dims.iter().copied().max().unwrap_or(0) as f32;
        self.frame = GridFrame { radius, cell, origin, dims, hashed: !dense, table, slack };
        let frame = self.frame;
        self.keys.resize(n, 0);
        self.keys.par_iter_mut().zip(idx.par_iter()).for_each(|(k, &i)| *k = frame.key_of(positions[i as usize]));

        // Counting sort by key, and the group of each cell.
        self.cell_start.clear();
        self.cell_start.resize(table + 2, 0);
        self.cell_group.clear();
        self.cell_group.resize(table + 1, if groups.is_some() { NO_GROUP } else { MIXED });
        for (&k, &i) in self.keys.iter().zip(idx) {
            self.cell_start[k as usize + 1] += 1;
            if let Some(g) = groups {
                let cg = &mut self.cell_group[k as usize];
                let gi = g[i as usize];
                *cg = if self.cell_start[k as usize + 1] == 1 || *cg == gi { gi } else { MIXED };
            }
        }
        for c in 1..self.cell_start.len() {
            self.cell_start[c] += self.cell_start[c - 1];
        }
        self.sorted.resize(n, 0);
        self.rank.resize(positions.len(), u32::MAX);
        self.scatter.clear();
        self.scatter.extend_from_slice(&self.cell_start[..table + 1]);
        for (&k, &i) in self.keys.iter().zip(idx) {
            let slot = &mut self.scatter[k as usize];
            self.sorted[*slot as usize] = i;
            self.rank[i as usize] = *slot;
            *slot += 1;
        }
        self.sorted_pos.resize(n, Vec3::ZERO);
        let sorted = &self.sorted;
        self.sorted_pos.par_iter_mut().zip(sorted.par_iter()).for_each(|(sp, &i)| *sp = positions[i as usize]);
        self.rows.clear();
        if reach && dense {
            // Occupied cells dilated by SUB cells along x (clipped to the table), then one bit per row offset.
            let (dx, dxy) = (dims[0] as usize, (dims[0] * dims[1]) as usize);
            let occupied = |k: usize| self.cell_start[k + 1] > self.cell_start[k];
            let mut line = Vec::with_capacity(table);
            line.extend((0..table).map(|k| {
                let x = (k % dx) as i64;
                ((x - SUB).max(0)..=(x + SUB).min(dims[0] - 1)).any(|xx| occupied(k - x as usize + xx as usize))
            }));
            self.rows.extend((0..table).map(|k| {
                let (y, z) = (((k / dx) % dims[1] as usize) as i64, (k / dxy) as i64);
                let mut mask = 0u32;
                for dz in -SUB..=SUB {
                    for dy in -SUB..=SUB {
                        let (yy, zz) = (y + dy, z + dz);
                        if yy >= 0 && yy < dims[1] && zz >= 0 && zz < dims[2] {
                            let kk = (k as i64 + dy * dx as i64 + dz * dxy as i64) as usize;
                            mask |= (line[kk] as u32) << ((dz + SUB) * ROW as i64 + dy + SUB);
                        }
                    }
                }
                mask
            }));
        }
    }

    /// Calls `f(j, keep)` for candidates j of this table near `p` (the position of i), with `keep` true
    /// exactly for the j ≠ i within the radius that are not in i's group `gi` (every such j is passed
    /// once). Rejected candidates may be passed too, so that the caller can write without a branch.
    /// With `after = Some(a)` (a dense table holding i at `sorted[a]`), only the candidates after i in
    /// `sorted` (the forward half of the query block: the rows after i's row, and i's row from i on),
    /// so that each pair of the table is tested once, from its earlier particle. Either way the kept j
    /// come in the order of `sorted` (the rows are visited in key order, which is the order of `sorted`).
    // Not inlined into the list pass: with it inlined, the rebuild of the haptic case took 7% more
    // instructions (callgrind).
    #[inline(never)]
    fn scan(&self, p: Vec3, i: usize, gi: u32, groups: Option<&[u32]>, after: Option<usize>, f: &mut impl FnMut(u32, bool)) {
        if self.sorted.is_empty() {
            return;
        }
        let fr = &self.frame;
        let r2 = fr.radius * fr.radius;
        let c = fr.coords(p);
        let grouped = gi != NO_GROUP;
        let other = |j: u32| !grouped || groups.is_none_or(|g| g[j as usize] != gi);
        if fr.hashed {
            debug_assert!(after.is_none(), "the forward half needs the dense table's key order");
            for dz in -SUB..=SUB {
                for dy in -SUB..=SUB {
                    for dx in -SUB..=SUB {
                        let cc = [c[0] + dx, c[1] + dy, c[2] + dz];
                        let k = fr.key(cc);
                        if grouped && self.cell_group[k] == gi {
                            continue;
                        }
                        let (s, e) = (self.cell_start[k] as usize, self.cell_start[k + 1] as usize);
                        for idx in s..e {
                            let q = self.sorted_pos[idx];
                            if fr.coords(q) != cc {
                                continue;
                            }
                            let j = self.sorted[idx];
                            if j as usize != i && (q - p).length_squared() < r2 && other(j) {
                                f(j, true);
                            }
                        }
                    }
                }
            }
        } else {
            // Rows of the query block that exist in this table (a particle far from it scans nothing).
            let outside = |a: usize| c[a] + SUB < 0 || c[a] - SUB >= fr.dims[a];
            if (c[0] + SUB).min(fr.dims[0] - 1) < (c[0] - SUB).max(0) || outside(1) || outside(2) {
                return;
            }
            let inside = (0..3).all(|a| c[a] >= 0 && c[a] < fr.dims[a]);
            let rows = if inside && !self.rows.is_empty() { self.rows[fr.key(c)] } else { u32::MAX };
            if rows == 0 {
                // No particle of this table in the query block (a fluid particle far from the walls).
                return;
            }
            // Only the part of each row that the search sphere can reach: a row whose cells are all
            // farther than the radius in y and z is skipped, the others are cut to the x-range of cells
            // the sphere's chord reaches. The bounds are loosened by `GridFrame::slack` cells, so no candidate the
            // distance test would keep is left out (cell coordinates and distances carry f32 rounding);
            // what remains is a contiguous part of the same run, so the lists come out in the same
            // order as from the whole block.
            let l = (p - fr.origin) / fr.cell;
            let rc2 = (fr.radius / fr.cell) * (fr.radius / fr.cell);
            let gap = |a: usize, d: i64| -> f32 {
                let cc = c[a] + d;
                if cc < 0 || cc >= fr.dims[a] {
                    return f32::INFINITY;
                }
                let g = if d < 0 { l[a] - (cc + 1) as f32 } else if d > 0 { cc as f32 - l[a] } else { 0.0 };
                let g = (g - fr.slack).max(0.0);
                g * g
            };
            let gx: [f32; ROW] = std::array::from_fn(|k| gap(0, k as i64 - SUB));
            let gy: [f32; ROW] = std::array::from_fn(|k| gap(1, k as i64 - SUB));
            let gz: [f32; ROW] = std::array::from_fn(|k| gap(2, k as i64 - SUB));
            let (xlo, xhi) = ((c[0] - SUB).max(0), (c[0] + SUB).min(fr.dims[0] - 1));
            // With p's own x cell in the table, a row's reachable cells are those whose gap fits what y and z
            // leave: an interval around that cell (gx grows away from it, and is infinite past the table), so
            // four comparisons give it, without the square root and the two saturating float-to-integer casts
            // a row (their line was the costliest of the scan). Otherwise (a moving particle beside the fixed
            // table) the chord gives it. Either way the same candidates are kept, in the same order.
            let centred = c[0] >= 0 && c[0] < fr.dims[0];
            // Pair groups matter only for a grouped particle (fluid particles pair with everything).
            let groups = if grouped { groups } else { None };
            // The forward half starts at i's own row (dy = dz = 0), and there at i's successor in `sorted`.
            let half = after.is_some() as usize * SUB as usize;
            for (dz, &ez) in (half as i64 - SUB..=SUB).zip(&gz[half..]) {
                let from_y = if dz == 0 { half } else { 0 };
                for (dy, &ey) in (from_y as i64 - SUB..=SUB).zip(&gy[from_y..]) {
                    let left = rc2 - (ey + ez);
                    if !(left > 0.0) || rows & 1 << ((dz + SUB) * ROW as i64 + dy + SUB) == 0 {
                        continue;
                    }
                    let (x0, x1) = if centred {
                        let below = (gx[1] < left) as i64 + (gx[0] < left) as i64;
                        (c[0] - below, c[0] + (gx[3] < left) as i64 + (gx[4] < left) as i64)
                    } else {
                        let w = left.sqrt() + fr.slack;
                        // Truncation instead of the floor (a library call on x86-64): it differs only below
                        // zero, where it rounds up, so the cut row can only grow (and stays within xlo..=xhi).
                        (((l.x - w) as i64).max(xlo), ((l.x + w) as i64).min(xhi))
                    };
                    if x0 > x1 {
                        continue;
                    }
                    // The row of cells x0..=x1 is one contiguous run of the sorted array.
                    let k0 = fr.key([x0, c[1] + dy, c[2] + dz]);
                    let k1 = k0 + (x1 - x0) as usize;
                    let (mut s, e) = (self.cell_start[k0] as usize, self.cell_start[k1 + 1] as usize);
                    if let (Some(a), 0, 0) = (after, dy, dz) {
                        s = a + 1;
                    }
                    if s == e || grouped && (k0..=k1).all(|k| self.cell_group[k] == gi || self.cell_start[k] == self.cell_start[k + 1]) {
                        continue;
                    }
                    let run = self.sorted[s..e].iter().zip(&self.sorted_pos[s..e]);
                    match groups {
                        Some(g) => {
                            for (&j, &q) in run {
                                f(j, ((q - p).length_squared() < r2) & (j as usize != i) & (g[j as usize] != gi));
                            }
                        }
                        None => {
                            for (&j, &q) in run {
                                f(j, ((q - p).length_squared() < r2) & (j as usize != i));
                            }
                        }
                    }
                }
            }
        }
    }
}

impl NeighborGrid {
    pub fn new() -> Self {
        Self::default()
    }

    /// Neighbours j ≠ i of particle i with |x_i − x_j| < radius, as of the last update.
    #[inline(always)]
    pub fn neighbors(&self, i: usize) -> &[u32] {
        let at = i * (self.capacity + 1);
        &self.list[at..at + self.counts[i] as usize]
    }

    /// The first part of `neighbors(i)`, its upper neighbours: those in i's block above i (the first
    /// `shared` of them), then those outside i's block (see [`NeighborGrid::update_blocked`]; without
    /// blocks, all neighbours, none shared). Each pair inside a block is an upper pair of exactly one of its
    /// two particles; the rest of `neighbors(i)` are the neighbours below i in its block.
    #[inline(always)]
    pub fn upper_neighbors(&self, i: usize) -> (&[u32], usize) {
        let at = i * (self.capacity + 1);
        (&self.list[at..at + self.upper[i] as usize], self.shared[i] as usize)
    }

    /// The particles the lists are of: every index in them is below this.
    pub fn particle_count(&self) -> usize {
        self.counts.len()
    }

    /// Total number of (ordered) neighbour pairs.
    pub fn pair_count(&self) -> usize {
        self.pairs
    }

    /// The lists of the fixed particles, from those of the moving ones: a fixed j is a neighbour of a moving
    /// i exactly when i is one of j's (the same distance test; fixed-fixed pairs are never listed), so j's
    /// list is the moving particles that list j, in index order. Scanning the cells around every fixed
    /// particle instead costs most of a rebuild in a scene whose walls dwarf what moves (a tank of 11,000
    /// static particles around 1,000 moving ones), almost all of it on empty cells. Reads each moving
    /// particle's fixed neighbours where the scan left them (the end of its slots, see `update_blocked`),
    /// so a fluid particle away from the walls costs nothing here. Returns the longest list (the caller
    /// grows the capacity and rebuilds when it exceeds it).
    fn transpose_to_fixed(&mut self) -> usize {
        let stride = self.capacity + 1;
        let cap = self.capacity;
        for &j in &self.fixed_idx {
            self.counts[j as usize] = 0;
        }
        for &i in &self.moving_idx {
            let i = i as usize;
            let at = i * stride + cap - self.found[i] as usize + self.forward[i] as usize;
            for k in at..(i + 1) * stride - 1 {
                let j = self.list[k] as usize;
                let c = self.counts[j] as usize;
                self.list[j * stride + c.min(cap)] = i as u32;
                self.counts[j] = c as u32 + 1;
            }
        }
        let mut longest = 0usize;
        for &j in &self.fixed_idx {
            let j = j as usize;
            let c = self.counts[j] as usize;
            longest = longest.max(c);
            self.counts[j] = c.min(cap) as u32;
            self.upper[j] = c.min(cap) as u32;
            self.shared[j] = 0;
        }
        longest
    }

    /// Rebuild all neighbour lists for `positions` and search `radius`. Non-finite positions are treated
    /// as having no neighbours (the stepper reports them as divergence).
    pub fn update(&mut self, positions: &[Vec3], radius: f32) {
        self.update_grouped(positions, radius, None, None);
    }

    /// As `update`, leaving out the pairs of two particles with the same group id, and with the particles
    /// flagged in `fixed` kept in a cell table built once (they must not move between calls with the same
    /// particle count and radius, and must share one group; see the module doc).
    pub fn update_grouped(&mut self, positions: &[Vec3], radius: f32, groups: Option<&[u32]>, fixed: Option<&[bool]>) {
        self.update_blocked(positions, radius, groups, fixed, None);
    }

    /// As `update_grouped`, with each list ordered by `blocks`: `blocks[i]` is the index range of the
    /// block of particle i (which contains i; blocks are disjoint). Each list then holds the neighbours in
    /// i's block above i, those outside the block, and those in the block below i, in this order
    /// ([`NeighborGrid::upper_neighbors`]), so that a pass can evaluate each pair of a block once, from its
    /// lower particle.
    pub fn update_blocked(
        &mut self,
        positions: &[Vec3],
        radius: f32,
        groups: Option<&[u32]>,
        fixed: Option<&[bool]>,
        blocks: Option<&[(u32, u32)]>,
    ) {
        let n = positions.len();
        let key = (radius, n);
        if self.fixed_for != Some(key) || fixed.is_none() && !self.fixed_idx.is_empty() {
            self.moving_idx.clear();
            self.fixed_idx.clear();
            self.moving_runs.clear();
            for i in 0..n {
                if fixed.is_some_and(|f| f[i]) {
                    self.fixed_idx.push(i as u32);
                } else {
                    self.moving_idx.push(i as u32);
                    match self.moving_runs.last_mut() {
                        Some(run) if run.1 == i => run.1 = i + 1,
                        _ => self.moving_runs.push((i, i + 1)),
                    }
                }
            }
            self.fixed.build(positions, &self.fixed_idx, radius, groups, true);
            self.fixed_for = Some(key);
        }
        self.moving.build(positions, &self.moving_idx, radius, groups, false);

        // Neighbour lists in fixed-capacity slots; grow and redo on overflow. Each pair of moving particles
        // is tested once (issue 11: the scan of the moving table was most of a rebuild), from the one of
        // the two that comes first in the moving table's cell order, and written to both lists:
        // 1. (parallel) each moving particle i scans the forward half of its query block in the moving table
        //    (`CellTable::scan` with `after`) and the fixed table; its slots hold these neighbours, moved to
        //    the end of its slots;
        // 2. (serial, in cell order) each i is written into the front of the slots of its forward
        //    neighbours, which so receive their earlier neighbours in cell order; then (serial, in index
        //    order) each i into the lists of its fixed neighbours (`transpose_to_fixed`);
        // 3. (parallel) each moving list is closed up and ordered by block.
        // A list is then its moving neighbours in cell order, then its fixed ones, as a scan of the whole
        // block gives them: the lists (and so every pass's summation order) are those of the full scan,
        // entry for entry. A hashed moving table (a run spread too far for a dense grid) keeps the full
        // scan (its keys are not in cell order).
        self.counts.resize(n, 0);
        self.upper.resize(n, 0);
        self.shared.resize(n, 0);
        for v in [&mut self.forward, &mut self.found, &mut self.below] {
            v.resize(n, 0);
        }
        if self.capacity == 0 {
            self.capacity = INITIAL_CAPACITY;
        }
        let half = !self.moving.frame.hashed;
        loop {
            // Each particle owns cap + 1 slots, so that the branch-free writes of rejected candidates (and
            // of accepted ones past the capacity) stay in them.
            let cap = self.capacity;
            let stride = cap + 1;
            if self.list.len() < n * stride {
                self.list.resize(n * stride, 0);
            }
            // Safe split borrows: each task gets particle i's own slots of the lists and its own entries of
            // the counts (the chunks of `list` are disjoint, one per particle), and reads the cell tables.
            // Fixed particles are listed from the moving particles' lists (`transpose_to_fixed`).
            let (moving, fixed_table) = (&self.moving, &self.fixed);
            let mut needed = 0;
            for &(lo, hi) in &self.moving_runs {
                let run = self.list[lo * stride..hi * stride]
                    .par_chunks_mut(stride)
                    .zip(self.forward[lo..hi].par_iter_mut())
                    .zip(self.found[lo..hi].par_iter_mut())
                    .zip(self.below[lo..hi].par_iter_mut())
                    .enumerate()
                    .with_min_len(256)
                    .map(|(k, (((slots, forward), found), below))| {
                        let i = lo + k;
                        (*forward, *found, *below) = (0, 0, 0);
                        let p = positions[i];
                        if !p.is_finite() {
                            return 0;
                        }
                        let gi = groups.map_or(NO_GROUP, |g| g[i]);
                        // Exactly cap + 1 slots (the chunks are of that length): the writes need no bounds check.
                        let slots = &mut slots[..=cap];
                        let mut total = 0usize;
                        moving.scan(p, i, gi, groups, half.then(|| moving.rank[i] as usize), &mut |j: u32, keep: bool| {
                            slots[total.min(cap)] = j;
                            total += keep as usize;
                        });
                        let ahead = total;
                        fixed_table.scan(p, i, gi, groups, None, &mut |j: u32, keep: bool| {
                            slots[total.min(cap)] = j;
                            total += keep as usize;
                        });
                        if total <= cap {
                            slots.copy_within(..total, cap - total);
                            (*forward, *found) = (ahead as u32, total as u32);
                        }
                        total
                    })
                    .max();
                needed = needed.max(run.unwrap_or(0));
            }
            if needed <= cap && half {
                // Each i into the lists of its forward neighbours, in cell order: a list's earlier
                // neighbours arrive in the order of `sorted`, in front of its own forward ones.
                for &i in &self.moving.sorted {
                    let i = i as usize;
                    let from = i * stride + cap - self.found[i] as usize;
                    for k in from..from + self.forward[i] as usize {
                        let j = self.list[k] as usize;
                        let c = self.below[j] as usize;
                        if c + (self.found[j] as usize) < cap {
                            self.list[j * stride + c] = i as u32;
                        }
                        self.below[j] = c as u32 + 1;
                    }
                }
            }
            if needed <= cap && fixed.is_some() {
                needed = needed.max(self.transpose_to_fixed());
            }
            if needed <= cap {
                for &(lo, hi) in &self.moving_runs {
                    let run = self.list[lo * stride..hi * stride]
                        .par_chunks_mut(stride)
                        .zip(self.counts[lo..hi].par_iter_mut())
                        .zip(self.upper[lo..hi].par_iter_mut())
                        .zip(self.shared[lo..hi].par_iter_mut())
                        .zip(self.found[lo..hi].par_iter().zip(self.below[lo..hi].par_iter()))
                        .enumerate()
                        .with_min_len(256)
                        .map(|(k, ((((slots, count), upper), shared), (&found, &below)))| {
                            let i = lo + k;
                            let (found, total) = (found as usize, (below + found) as usize);
                            (*count, *upper, *shared) = (0, 0, 0);
                            if total > cap {
                                return total;
                            }
                            slots.copy_within(cap - found..cap, below as usize);
                            let (lo, hi) = blocks.map_or((i as u32, i as u32 + 1), |b| b[i]);
                            // j is in i's block above i exactly when j − (i + 1) < hi − (i + 1) (unsigned),
                            // and below i when j − lo < i − lo.
                            let (above, under) = (hi - i as u32 - 1, i as u32 - lo);
                            let in_block_above = |j: u32| j.wrapping_sub(i as u32 + 1) < above;
                            let outside = |j: u32| !in_block_above(j) & (j.wrapping_sub(lo) >= under);
                            // Order by block: in i's block above i, outside it, below i in it.
                            let (mut shared_n, mut upper_n) = (0, total);
                            if above > 0 || under > 0 {
                                shared_n = partition(&mut slots[..total], in_block_above);
                                upper_n = shared_n + partition(&mut slots[shared_n..total], outside);
                            }
                            (*count, *upper, *shared) = (total as u32, upper_n as u32, shared_n as u32);
                            total
                        })
                        .max();
                    needed = needed.max(run.unwrap_or(0));
                }
            }
            if needed <= cap {
                break;
            }
            self.capacity = needed + needed / 4 + 4;
        }
        self.pairs = self.counts.par_iter().map(|&c| c as usize).sum();
    }
}

#[cfg(test)]
#[path = "neighbors_tests.rs"]
mod tests;
