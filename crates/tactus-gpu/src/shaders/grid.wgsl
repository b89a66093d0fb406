// The uniform grid, rebuilt every step: cell keys, counting sort of the particle indices by bucket
// (count, reduce-then-scan prefix sum, scatter, index order inside each bucket), and the copy of the
// neighbour-read data in that order. No decoupled look-back: every pass depends only on the previous one.

@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> keys: array<u32>;
@group(0) @binding(3) var<storage, read_write> counts: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> cell_start: array<u32>;
@group(0) @binding(5) var<storage, read_write> block_sums: array<u32>;
@group(0) @binding(6) var<storage, read_write> cursor: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read_write> sorted_index: array<u32>;
@group(0) @binding(8) var<storage, read> info: array<vec4<u32>>;
@group(0) @binding(9) var<storage, read_write> sorted_xp: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read_write> sorted_gb: array<vec4<u32>>;
@group(0) @binding(11) var<storage, read> scan_in: array<u32>;
@group(0) @binding(12) var<storage, read_write> hdr_atomic: array<atomic<u32>, 16>;
@group(0) @binding(13) var<storage, read> hdr: array<u32, 16>;
@group(0) @binding(14) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(15) var<storage, read_write> sorted_vv: array<vec4<f32>>;
@group(0) @binding(16) var<storage, read_write> scattered: array<u32>;
@group(0) @binding(17) var<storage, read_write> large: array<atomic<u32>>;

// Elements per workgroup in the prefix sum: 256 threads × 4.
const BLOCK: u32 = 1024u;
const PER_THREAD: u32 = 4u;

var<workgroup> sh: array<u32, 256>;

var<workgroup> wb: array<atomic<u32>, 6>;

// The particles' bounds (clamped to the domain; a non-finite position counts as the domain's corner):
// per workgroup by workgroup atomics, then one global atomic per bound. The header starts zeroed: the
// lower bounds are kept inverted, so that all six are maxima.
@compute @workgroup_size(256)
fn bounds(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) t: u32) {
    let i = flat(gid, nwg);
    if i < P.n {
        var x = pos[i].xyz;
        if vec_not_finite(x) {
            x = P.domain_min.xyz;
        }
        x = clamp(x, P.domain_min.xyz, P.domain_max.xyz);
        for (var a = 0u; a < 3u; a++) {
            atomicMax(&wb[a], ~sortable(x[a]));
            atomicMax(&wb[3u + a], sortable(x[a]));
        }
    }
    workgroupBarrier();
    if t < 6u {
        atomicMax(&hdr_atomic[t], atomicLoad(&wb[t]));
    }
}

// One thread: the dense grid over the bounds with one cell of margin on each side, if it has at most
// as many cells as the table has buckets; otherwise the hashed grid.
@compute @workgroup_size(1)
fn grid_setup() {
    var lo: vec3<f32>;
    var hi: vec3<f32>;
    for (var a = 0u; a < 3u; a++) {
        lo[a] = unsortable(~atomicLoad(&hdr_atomic[a]));
        hi[a] = unsortable(atomicLoad(&hdr_atomic[3u + a]));
    }
    let cell = 1.0 / P.inv_cell;
    let origin = lo - vec3<f32>(cell);
    let span = max((hi - origin) * P.inv_cell, vec3<f32>(0.0));
    let cells = (floor(span.x) + 2.0) * (floor(span.y) + 2.0) * (floor(span.z) + 2.0);
    var dense = 0u;
    var dims = vec3<u32>(1u);
    if P.allow_dense == 1u && P.n > 0u && cells <= f32(P.table) {
        dense = 1u;
        dims = vec3<u32>(floor(span)) + vec3<u32>(2u);
    }
    for (var a = 0u; a < 3u; a++) {
        atomicStore(&hdr_atomic[HDR_ORIGIN + a], bitcast<u32>(origin[a]));
        atomicStore(&hdr_atomic[HDR_DIMS + a], dims[a]);
    }
    atomicStore(&hdr_atomic[HDR_DENSE], dense);
}

@compute @workgroup_size(256)
fn hash(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat(gid, nwg);
    if i >= P.n {
        return;
    }
    let x = pos[i].xyz;
    var k: u32;
    if hdr[HDR_DENSE] == 1u {
        let dims = vec3<u32>(hdr[HDR_DIMS], hdr[HDR_DIMS + 1u], hdr[HDR_DIMS + 2u]);
        let origin = bitcast<vec3<f32>>(vec3<u32>(hdr[HDR_ORIGIN], hdr[HDR_ORIGIN + 1u], hdr[HDR_ORIGIN + 2u]));
        k = dense_key(dense_cell(x, origin, dims), dims);
    } else {
        k = bucket_of(cell_of(x));
    }
    keys[i] = k;
    atomicAdd(&counts[k], 1u);
}

// Counts of given keys (the counting sort alone, for its tests).
@compute @workgroup_size(256)
fn count_keys(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat(gid, nwg);
    if i >= P.n {
        return;
    }
    atomicAdd(&counts[keys[i]], 1u);
}

fn block_id(wg: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return wg.y * nwg.x + wg.x;
}

// Inclusive Hillis-Steele scan of sh[0..256] (every thread of the workgroup calls it).
fn workgroup_scan(t: u32) {
    for (var offset = 1u; offset < WG; offset = offset << 1u) {
        var add = 0u;
        if t >= offset {
            add = sh[t - offset];
        }
        workgroupBarrier();
        sh[t] = sh[t] + add;
        workgroupBarrier();
    }
}

// Prefix sum, pass 1 (reduce): the sum of each block of BLOCK elements.
@compute @workgroup_size(256)
fn scan_reduce(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) t: u32) {
    let b = block_id(wg, nwg);
    let base = b * BLOCK + t * PER_THREAD;
    var s = 0u;
    for (var k = 0u; k < PER_THREAD; k++) {
        if base + k < P.scan_len {
            s += scan_in[base + k];
        }
    }
    sh[t] = s;
    workgroupBarrier();
    for (var stride = WG / 2u; stride > 0u; stride = stride >> 1u) {
        if t < stride {
            sh[t] = sh[t] + sh[t + stride];
        }
        workgroupBarrier();
    }
    if t == 0u {
        block_sums[b] = sh[0];
    }
}

// Pass 2 (scan of the block sums), one workgroup walking them 256 at a time: exclusive offsets in
// place, and the grand total after the last element of the output.
@compute @workgroup_size(256)
fn scan_blocks(@builtin(local_invocation_index) t: u32) {
    var carry = 0u;
    for (var base = 0u; base < P.scan_blocks; base += WG) {
        let idx = base + t;
        var v = 0u;
        if idx < P.scan_blocks {
            v = block_sums[idx];
        }
        sh[t] = v;
        workgroupBarrier();
        workgroup_scan(t);
        if idx < P.scan_blocks {
            block_sums[idx] = carry + sh[t] - v;
        }
        carry += sh[WG - 1u];
        workgroupBarrier();
    }
    if t == 0u {
        cell_start[P.scan_len] = carry;
    }
}

// Pass 3 (scan): each block's exclusive prefix sum plus its offset.
@compute @workgroup_size(256)
fn scan_down(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) t: u32) {
    let b = block_id(wg, nwg);
    let base = b * BLOCK + t * PER_THREAD;
    var v: array<u32, 4>;
    var total = 0u;
    for (var k = 0u; k < PER_THREAD; k++) {
        var x = 0u;
        if base + k < P.scan_len {
            x = scan_in[base + k];
        }
        v[k] = x;
        total += x;
    }
    sh[t] = total;
    workgroupBarrier();
    workgroup_scan(t);
    var run = block_sums[b] + sh[t] - total;
    for (var k = 0u; k < PER_THREAD; k++) {
        if base + k < P.scan_len {
            cell_start[base + k] = run;
        }
        run += v[k];
    }
}

@compute @workgroup_size(256)
fn scatter(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat(gid, nwg);
    if i == 0u {
        // This sort's list of large buckets starts empty (`cell_rank`, the next dispatch, fills it).
        atomicStore(&large[0], 0u);
    }
    if i >= P.n {
        return;
    }
    let k = keys[i];
    scattered[cell_start[k] + atomicAdd(&cursor[k], 1u)] = i;
}

// The scatter's order inside a bucket depends on the scheduling; every neighbour sum must have the same
// order on every run, so each bucket is put in particle index order, out of place (`scattered` →
// `sorted_index`), in two ways by its size:
// - at most SMALL_BUCKET keys (every cell of a normal step): one thread per key counts the bucket's
//   smaller indices, its rank, and writes it there (k reads per key, all keys in parallel);
// - more (a collapse, a crowd of hash collisions, every particle in one cell): the bucket's first key
//   lists it in `large`, and `bucket_sort` sorts it with a whole workgroup (a bitonic network in
//   storage memory: O(k log² k) compare-exchanges over 256 threads, instead of O(k²) on one thread).
// (The insertion sort this replaces, one thread per bucket, came back partly sorted on lavapipe when a
// bucket held thousands of keys: llvmpipe ends every loop of a shader invocation silently once the
// invocation has taken 65,535 loop iterations in all, `LP_MAX_TGSI_LOOP_ITERATIONS`, one counter shared
// by every loop. Here a thread takes at most SMALL_BUCKET iterations in `cell_rank` and about
// log²(k)/2 · k/512 in `bucket_sort`: within that count up to k = 131,072 keys in one bucket.)
const SMALL_BUCKET: u32 = 64u;
// Workgroups of `bucket_sort`, each taking every LARGE_GROUPS-th listed bucket.
const LARGE_GROUPS: u32 = 64u;

@compute @workgroup_size(256)
fn cell_rank(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let x = scattered[s];
    let k = keys[x];
    let lo = cell_start[k];
    let hi = cell_start[k + 1u];
    if hi - lo > SMALL_BUCKET {
        if s == lo {
            let e = atomicAdd(&large[0], 1u);
            atomicStore(&large[1u + e], k);
        }
        return;
    }
    var rank = 0u;
    for (var t = lo; t < hi; t++) {
        rank += select(0u, 1u, scattered[t] < x);
    }
    sorted_index[lo + rank] = x;
}

var<workgroup> wg_count: u32;
var<workgroup> wg_lo: u32;
var<workgroup> wg_hi: u32;

// The buckets `cell_rank` listed as large, each sorted by one workgroup: copied to `sorted_index`, then
// the bitonic network whose comparators all put the smaller index first (the first step of each merge
// compares mirrored pairs), so that the virtual padding to a power of two (+∞) never moves and the
// comparators that touch it are skipped. Storage barriers between the steps (one workgroup per bucket:
// no dependence between workgroups).
@compute @workgroup_size(256)
fn bucket_sort(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) t: u32) {
    if t == 0u {
        wg_count = atomicLoad(&large[0]);
    }
    let count = workgroupUniformLoad(&wg_count);
    for (var e = wg.x; e < count; e += LARGE_GROUPS) {
        if t == 0u {
            let k = atomicLoad(&large[1u + e]);
            wg_lo = cell_start[k];
            wg_hi = cell_start[k + 1u];
        }
        let lo = workgroupUniformLoad(&wg_lo);
        let m = workgroupUniformLoad(&wg_hi) - lo;
        for (var i = t; i < m; i += WG) {
            sorted_index[lo + i] = scattered[lo + i];
        }
        var padded = 1u;
        while padded < m {
            padded = padded << 1u;
        }
        storageBarrier();
        for (var size = 2u; size <= padded; size = size << 1u) {
            for (var stride = size >> 1u; stride > 0u; stride = stride >> 1u) {
                for (var p = t; p < padded / 2u; p += WG) {
                    let offset = p % stride;
                    let a = (p / stride) * 2u * stride + offset;
                    var b = a + stride;
                    if stride == size >> 1u {
                        b = a - offset + size - 1u - offset;
                    }
                    if b < m {
                        let va = sorted_index[lo + a];
                        let vb = sorted_index[lo + b];
                        if va > vb {
                            sorted_index[lo + a] = vb;
                            sorted_index[lo + b] = va;
                        }
                    }
                }
                storageBarrier();
            }
        }
    }
}

// Copy of what neighbour loops read, in cell order: position, (group, body, state | static force
// flag << 8, particle index), and the velocity (the density pass adds the volume).
@compute @workgroup_size(256)
fn gather(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let i = sorted_index[s];
    let inf = info[i];
    sorted_xp[s] = vec4<f32>(pos[i].xyz, 0.0);
    var flags = inf.y;
    if inf.y == STATIC {
        flags = flags | (inf.w << 8u);
    }
    sorted_gb[s] = vec4<u32>(inf.z, inf.x, flags, i);
    sorted_vv[s] = vec4<f32>(vel[i].xyz, 0.0);
}
