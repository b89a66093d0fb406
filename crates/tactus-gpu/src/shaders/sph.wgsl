// Density (eq. 1), equation of state, pressure and viscosity (eq. 2-3) and interaction (eq. 7) forces:
// gathers over the grid, one thread per particle in cell order, traversing the neighbour cells (no
// stored neighbour lists). A pair is used unless both particles are in one pair group (Model::pair_group:
// one rigid or deformable body, or the static particles), as the CPU's neighbour lists.

@group(0) @binding(1) var<storage, read> sorted_xp: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> sorted_gb: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> mat: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> fluid: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> sorted_pv: array<vec2<f32>>;
@group(0) @binding(8) var<storage, read_write> sorted_vv: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read_write> force: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read_write> neighbor_count: array<u32>;
@group(0) @binding(12) var<storage, read> sorted_fr: array<vec4<f32>>;
// Neighbour lists (GpuOptions::neighbor_lists): word 0 the largest count, then per slot its count and up
// to LIST_CAPACITY neighbour slots.
@group(0) @binding(13) var<storage, read_write> lists: array<atomic<u32>>;
@group(0) @binding(14) var<storage, read> lists_read: array<u32>;
const LIST_CAPACITY: u32 = 96u;
const LIST_HEADER: u32 = 4u;

@group(0) @binding(11) var<storage, read> hdr: array<u32, 16>;

// Neighbours j ≠ i within h (r² < h²) that some pass uses, for the tests against the CPU's lists.
@compute @workgroup_size(256)
fn count_neighbors(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let me = sorted_gb[s];
    let xi = sorted_xp[s].xyz;
    let nb = runs_around(xi);
    var count = 0u;
    for (var k = 0u; k < nb.n; k++) {
        for (var t = nb.lo[k]; t < nb.hi[k]; t++) {
            let d = xi - sorted_xp[t].xyz;
            if t != s && paired(me.x, sorted_gb[t].x) && dot(d, d) < P.h2 {
                count += 1u;
            }
        }
    }
    neighbor_count[me.w] = count;
}

// Stage 2: δ_i = (W(0) for fluid, the own body at rest for solids) + Σ_j W_ij over the other paired
// particles; ρ = ρ0 δ/δ0, P = max(0, B (δ/δ0 − 1)), V = 1/δ. Also packs, in cell order, what the force
// pass reads of each particle: (P V², μ) and (v, V).
@compute @workgroup_size(256)
fn density(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let gi = sorted_gb[s].x;
    let xi = sorted_xp[s].xyz;
    let nb = runs_around(xi);
    var sum = 0.0;
    for (var k = 0u; k < nb.n; k++) {
        for (var t = nb.lo[k]; t < nb.hi[k]; t++) {
            let d = xi - sorted_xp[t].xyz;
            let r2 = dot(d, d);
            if t != s && r2 < P.h2 && paired(gi, sorted_gb[t].x) {
                sum += kernel_w(sqrt(r2));
            }
        }
    }
    density_finish(s, sum);
}

// The density pass over the stored neighbour lists (GpuOptions::neighbor_lists, for measurements).
@compute @workgroup_size(256)
fn density_lists(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let xi = sorted_xp[s].xyz;
    let at = LIST_HEADER + s * (LIST_CAPACITY + 1u);
    let count = min(lists_read[at], LIST_CAPACITY);
    var sum = 0.0;
    for (var k = 0u; k < count; k++) {
        sum += kernel_w(length(xi - sorted_xp[lists_read[at + 1u + k]].xyz));
    }
    density_finish(s, sum);
}

fn density_finish(s: u32, sum: f32) {
    let me = sorted_gb[s];
    let i = me.w;
    let m = mat[i];
    var base = m.w;
    if is_fluid(me) {
        base = P.w0;
    }
    let delta = base + sum;
    let ratio = delta * P.inv_d0;
    let p = max(P.stiffness * (ratio - 1.0), 0.0);
    let vol = 1.0 / delta;
    fluid[i] = vec4<f32>(delta, m.y * ratio, p, vol);
    sorted_pv[s] = vec2<f32>(p * (vol * vol), m.z);
    sorted_vv[s] = vec4<f32>(sorted_vv[s].xyz, vol);
}

// Neighbour lists in cell order (slots j ≠ i within h that some pass uses), at most LIST_CAPACITY per
// particle; the largest count goes into the header, so that the host refuses an overflow.
@compute @workgroup_size(256)
fn build_lists(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let gi = sorted_gb[s].x;
    let xi = sorted_xp[s].xyz;
    let nb = runs_around(xi);
    let at = LIST_HEADER + s * (LIST_CAPACITY + 1u);
    var count = 0u;
    for (var k = 0u; k < nb.n; k++) {
        for (var t = nb.lo[k]; t < nb.hi[k]; t++) {
            let d = xi - sorted_xp[t].xyz;
            if t != s && dot(d, d) < P.h2 && paired(gi, sorted_gb[t].x) {
                if count < LIST_CAPACITY {
                    atomicStore(&lists[at + 1u + count], t);
                }
                count += 1u;
            }
        }
    }
    atomicStore(&lists[at], count);
    atomicMax(&lists[0], count);
}

// Whose normal a friction pair uses (friction.rs `normal_rank`): static, then deformable, then rigid;
// between two of one state the lower body index. True when i's outranks j's.
fn outranks(si: u32, bi: u32, sj: u32, bj: u32) -> bool {
    let ri = select(select(1u, 2u, si == DEFORMABLE), 3u, si == STATIC);
    let rj = select(select(1u, 2u, sj == DEFORMABLE), 3u, sj == STATIC);
    return ri > rj || (ri == rj && bi < bj);
}

// Coulomb friction on solid i from solid j (friction.rs `friction_force`, one pair), 0 where it does not
// apply.
fn friction_pair(s: u32, t: u32, d: vec3<f32>, r: f32, fp: vec3<f32>, dv: vec3<f32>, me: vec4<u32>, other: vec4<u32>) -> vec3<f32> {
    let fi = sorted_fr[2u * s];
    let ci = sorted_fr[2u * s + 1u];
    let fj = sorted_fr[2u * t];
    let cj = sorted_fr[2u * t + 1u];
    let stat = max(ci.y, cj.y);
    if is_fluid(other) || stat == 0.0 {
        return vec3<f32>(0.0);
    }
    var first = fj.xyz;
    var second = -fi.xyz;
    if outranks(me.z & 0xffu, me.y, other.z & 0xffu, other.y) {
        first = -fi.xyz;
        second = fj.xyz;
    }
    var n = d / r;
    if any(first != vec3<f32>(0.0)) {
        n = first;
    } else if any(second != vec3<f32>(0.0)) {
        n = second;
    }
    let load = dot(fp, n);
    if load <= 0.0 {
        return vec3<f32>(0.0);
    }
    let vt = dv - n * dot(dv, n);
    let speed = length(vt);
    if speed == 0.0 {
        return vec3<f32>(0.0);
    }
    let weight = kernel_w(r) / max(max(fi.w, fj.w), 1.17549435e-38);
    let c = P.friction.x * weight / (ci.z + cj.z);
    var k = c;
    if !(c * speed <= stat * load) {
        k = max(ci.x, cj.x) * load / speed;
    }
    return vt * k;
}

// Stage 3 for one pair: −(P_i V_i² + P_j V_j²) ∇W_ij + μ_ij V_i V_j (v_j − v_i) ∇²W_ij (eq. 2-3, and
// eq. 7 between bodies with μ_ij the mean of the two bodies' μ), plus friction between solids; zero for
// pairs beyond h or not paired.
fn force_pair(s: u32, t: u32, xi: vec3<f32>, pvi: vec2<f32>, vvi: vec4<f32>, me: vec4<u32>, with_friction: bool) -> vec3<f32> {
    let d = xi - sorted_xp[t].xyz;
    let r2 = dot(d, d);
    let other = sorted_gb[t];
    if !(t != s && r2 < P.h2 && paired(me.x, other.x)) {
        return vec3<f32>(0.0);
    }
    let r = sqrt(r2);
    let pvj = sorted_pv[t];
    let vvj = sorted_vv[t];
    var mu = 0.5 * (pvi.y + pvj.y);
    if other.y == me.y {
        mu = pvi.y;
    }
    var visc = mu * (vvi.w * vvj.w) * laplacian(r);
    if !(mu > 0.0) {
        visc = 0.0;
    }
    let p = -(pvi.x + pvj.x);
    let gs = grad_scale(r);
    var f = d * gs * p + (vvj.xyz - vvi.xyz) * visc;
    if with_friction {
        f += friction_pair(s, t, d, r, d * (gs * p), vvj.xyz - vvi.xyz, me, other);
    }
    return f;
}

// Stage 3: f_i = Σ_j of the pair forces. Static particles only when their body's force is asked for.
// The elastic force of deformable particles is added by elastic.wgsl afterwards.
@compute @workgroup_size(256)
fn forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let me = sorted_gb[s];
    if (me.z & 0xffu) == STATIC && (me.z >> 8u) == 0u {
        force[me.w] = vec4<f32>(0.0);
        return;
    }
    let xi = sorted_xp[s].xyz;
    let pvi = sorted_pv[s];
    let vvi = sorted_vv[s];
    let with_friction = P.friction.y > 0.0 && (me.z & 0xffu) != FLUID;
    let nb = runs_around(xi);
    var f = vec3<f32>(0.0);
    for (var k = 0u; k < nb.n; k++) {
        for (var t = nb.lo[k]; t < nb.hi[k]; t++) {
            f += force_pair(s, t, xi, pvi, vvi, me, with_friction);
        }
    }
    force[me.w] = vec4<f32>(f, 0.0);
}

// The force pass over the stored neighbour lists (GpuOptions::neighbor_lists, for measurements).
@compute @workgroup_size(256)
fn forces_lists(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let me = sorted_gb[s];
    if (me.z & 0xffu) == STATIC && (me.z >> 8u) == 0u {
        force[me.w] = vec4<f32>(0.0);
        return;
    }
    let xi = sorted_xp[s].xyz;
    let pvi = sorted_pv[s];
    let vvi = sorted_vv[s];
    let with_friction = P.friction.y > 0.0 && (me.z & 0xffu) != FLUID;
    let at = LIST_HEADER + s * (LIST_CAPACITY + 1u);
    let count = min(lists_read[at], LIST_CAPACITY);
    var f = vec3<f32>(0.0);
    for (var k = 0u; k < count; k++) {
        f += force_pair(s, lists_read[at + 1u + k], xi, pvi, vvi, me, with_friction);
    }
    force[me.w] = vec4<f32>(f, 0.0);
}
