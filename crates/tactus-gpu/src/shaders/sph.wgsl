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

@group(0) @binding(11) var<storage, read> hdr: array<u32, 16>;

fn paired(gi: u32, gj: u32) -> bool {
    return gi == NO_GROUP || gi != gj;
}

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
    let me = sorted_gb[s];
    let i = me.w;
    let xi = sorted_xp[s].xyz;
    let nb = runs_around(xi);
    var sum = 0.0;
    for (var k = 0u; k < nb.n; k++) {
        for (var t = nb.lo[k]; t < nb.hi[k]; t++) {
            let d = xi - sorted_xp[t].xyz;
            let r2 = dot(d, d);
            if t != s && r2 < P.h2 && paired(me.x, sorted_gb[t].x) {
                sum += kernel_w(sqrt(r2));
            }
        }
    }
    let m = mat[i];
    var base = m.w;
    if (me.z & 0xffu) == FLUID {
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

// Stage 3: f_i = Σ_j −(P_i V_i² + P_j V_j²) ∇W_ij + μ_ij V_i V_j (v_j − v_i) ∇²W_ij (eq. 2-3, and eq. 7
// between bodies with μ_ij the mean of the two bodies' μ). Static particles only when their body's
// force is asked for. The elastic force of deformable particles is added by elastic.wgsl afterwards.
@compute @workgroup_size(256)
fn forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let me = sorted_gb[s];
    let i = me.w;
    if (me.z & 0xffu) == STATIC && (me.z >> 8u) == 0u {
        force[i] = vec4<f32>(0.0);
        return;
    }
    let xi = sorted_xp[s].xyz;
    let pvi = sorted_pv[s];
    let vvi = sorted_vv[s];
    let nb = runs_around(xi);
    var f = vec3<f32>(0.0);
    for (var k = 0u; k < nb.n; k++) {
        for (var t = nb.lo[k]; t < nb.hi[k]; t++) {
            let d = xi - sorted_xp[t].xyz;
            let r2 = dot(d, d);
            let other = sorted_gb[t];
            if t != s && r2 < P.h2 && paired(me.x, other.x) {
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
                f += d * grad_scale(r) * p + (vvj.xyz - vvi.xyz) * visc;
            }
        }
    }
    force[i] = vec4<f32>(f, 0.0);
}
