// DFSPH on the device (dfsph.rs; the CPU's formulation, tactus-core solver/dfsph.rs): the divergence-free
// and constant-density solves, projected relaxed Jacobi in κ_i = P_i V_i² with the Chebyshev
// acceleration, with the same factors, warm start, weights, bounds and iteration limits. Gathers over the grid in cell order (runs.wgsl), one thread per
// particle slot s; the per-slot arrays are in cell order, the warm-start pressures in particle order.
// The iteration loop is bounded on the device: every iteration's particle passes are dispatched
// indirectly from `args`, which the error pass (one workgroup, always dispatched) sets to zero workgroups
// once the solve has converged; from then on it does nothing itself.

struct Dfsph {
    // dt of the kick the pressure acts over (dt in a step, ½ dt at the first evaluation).
    kick_dt: f32,
    divergence_bound: f32,
    density_bound: f32,
    // A particle takes part when D_i m_i exceeds this (MIN_FACTOR_FRACTION of a full lattice's Σ|∇W|²).
    floor: f32,
    fluid_count: f32,
    relaxation: f32,
    boundary_relaxation: f32,
    warm_start: f32,
    groups_x: u32,
    groups_y: u32,
    min_iterations: u32,
    max_iterations: u32,
    min_neighbors: u32,
    partial_count: u32,
    // δ0, the rest number density.
    rest: f32,
    // 1 when the density solve's count raises the floor (a full step), 0 at the first evaluation.
    ratchet: u32,
}

@group(0) @binding(1) var<storage, read> sorted_xp: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> sorted_gb: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> mat: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> fluid: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> sorted_pv: array<vec2<f32>>;
@group(0) @binding(8) var<storage, read> sorted_vv: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read_write> force: array<vec4<f32>>;
@group(0) @binding(11) var<storage, read> hdr: array<u32, 16>;
@group(0) @binding(20) var<uniform> D: Dfsph;
// Predicted velocity v* per slot.
@group(0) @binding(21) var<storage, read_write> vstar: array<vec4<f32>>;
@group(0) @binding(22) var<storage, read_write> kappa: array<f32>;
@group(0) @binding(23) var<storage, read_write> inc: array<f32>;
@group(0) @binding(24) var<storage, read_write> residual: array<f32>;
// Per slot: κ of the iteration before the last one (the Chebyshev acceleration's κ^{k−1}).
@group(0) @binding(26) var<storage, read_write> kappa_before: array<f32>;
// Per slot: (1/D_i or 0, the divergence solve's factor, the constrained density, 1 for fluid).
@group(0) @binding(25) var<storage, read_write> factor: array<vec4<f32>>;
// Per particle: the last step's pressures (P^v, P^ρ), Pa.
@group(0) @binding(27) var<storage, read_write> warm: array<vec2<f32>>;
// Per workgroup of the residual pass: Σ max(violation, 0).
@group(0) @binding(28) var<storage, read_write> partial: array<f32>;
// Word 6 the iteration, 7 whether the solve has stopped, 8-23 the report (20: the density floor; 24-31 its last counts; 17-19: the submission's own
// record, cleared at its start).
@group(0) @binding(29) var<storage, read_write> control: array<u32>;
// The particle passes' indirect dispatch (x, y, 1), or (0, 0, 0) once the solve has stopped.
@group(0) @binding(30) var<storage, read_write> args: array<u32>;
// The Chebyshev weight ω_k of update k (the CPU's `chebyshev_weights`, uploaded; index 0 unused).
@group(0) @binding(31) var<storage, read> weights: array<f32>;

const C_ITER: u32 = 6u;
const C_DONE: u32 = 7u;
const R_DIV_IT: u32 = 8u;
const R_DEN_IT: u32 = 9u;
const R_DIV_ERR: u32 = 10u;
const R_DEN_ERR: u32 = 11u;
const R_WORST: u32 = 12u;
const R_CAPPED: u32 = 13u;
const R_SOLVES: u32 = 14u;
const R_TOTAL_DIV: u32 = 15u;
const R_TOTAL_DEN: u32 = 16u;
// The most iterations of a divergence / density solve in this submission, and its solves that had not
// stopped when their encoded rounds ran out (dfsph.rs `Rounds`).
const S_MAX_DIV: u32 = 17u;
const S_MAX_DEN: u32 = 18u;
const S_INCOMPLETE: u32 = 19u;
// The fewest iterations of a density solve: the largest upper median of 8 consecutive full-step density
// counts (the CPU's `Report::density_floor`, a ratchet; tactus-core solver/dfsph.rs module doc), and
// those last 8 counts, newest first (words 24-31).
const R_FLOOR: u32 = 20u;
const H_RECENT: u32 = 24u;
const RECENT: u32 = 8u;

var<workgroup> tree: array<f32, 256>;

// After the density pass (the CPU's `prepare`): fluid pressure zero for the non-pressure forces; a solid
// particle's contact pressure from its number density without the fluid's part; the constrained density
// (fluid: δ_i; solid: own body + fluid, δ^b) into factor.z.
@compute @workgroup_size(256)
fn prepare(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let me = sorted_gb[s];
    let i = me.w;
    let fl = fluid[i];
    if is_fluid(me) {
        fluid[i] = vec4<f32>(fl.x, fl.y, 0.0, fl.w);
        sorted_pv[s] = vec2<f32>(0.0, sorted_pv[s].y);
        factor[s] = vec4<f32>(0.0, 0.0, fl.x, 1.0);
        return;
    }
    let xi = sorted_xp[s].xyz;
    let nb = runs_around(xi);
    var sum = 0.0;
    for (var k = 0u; k < nb.n; k++) {
        for (var t = nb.lo[k]; t < nb.hi[k]; t++) {
            let d = xi - sorted_xp[t].xyz;
            let r2 = dot(d, d);
            let other = sorted_gb[t];
            if t != s && r2 < P.h2 && paired(me.x, other.x) && is_fluid(other) {
                sum += kernel_w(sqrt(r2));
            }
        }
    }
    let p = max(P.stiffness * ((fl.x - sum) * P.inv_d0 - 1.0), 0.0);
    fluid[i] = vec4<f32>(fl.x, fl.y, p, fl.w);
    sorted_pv[s] = vec2<f32>(p * (fl.w * fl.w), sorted_pv[s].y);
    factor[s] = vec4<f32>(0.0, 0.0, mat[i].w + sum, 0.0);
}

// 1/D_i (the CPU's `factors`): fluid D_i = |Σ_j ∇W_ij|²/m_i + Σ_{j fluid} |∇W_ij|²/m_j, solid
// D_b = Σ_{j fluid} |∇W_bj|²/m_j; 0 below the floor. The divergence factor: the same for fluid with at
// least min_neighbors neighbours and for solids at or above the rest density. Also v* = v.
@compute @workgroup_size(256)
fn factors(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let me = sorted_gb[s];
    let fl = is_fluid(me);
    let xi = sorted_xp[s].xyz;
    let nb = runs_around(xi);
    var sum = vec3<f32>(0.0);
    var squares = 0.0;
    var count = 0u;
    for (var k = 0u; k < nb.n; k++) {
        for (var t = nb.lo[k]; t < nb.hi[k]; t++) {
            let d = xi - sorted_xp[t].xyz;
            let r2 = dot(d, d);
            let other = sorted_gb[t];
            if t != s && r2 < P.h2 && paired(me.x, other.x) {
                let gw = d * grad_scale(sqrt(r2));
                sum += gw;
                count += 1u;
                if is_fluid(other) {
                    squares += dot(gw, gw) / mat[other.w].x;
                }
            }
        }
    }
    let mi = mat[me.w].x;
    var den = squares;
    if fl {
        den = dot(sum, sum) / mi + squares;
    }
    var f = 0.0;
    if den * mi > D.floor {
        f = 1.0 / den;
    }
    let cur = factor[s];
    var takes_part = cur.z >= D.rest;
    if fl {
        takes_part = count >= D.min_neighbors;
    }
    factor[s] = vec4<f32>(f, select(0.0, f, takes_part), cur.z, cur.w);
    vstar[s] = vec4<f32>(sorted_vv[s].xyz, 0.0);
}

// Before the constant-density solve: v* += kick_dt (a_np + g) for fluid particles.
@compute @workgroup_size(256)
fn predict_forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let me = sorted_gb[s];
    if is_fluid(me) {
        let i = me.w;
        let v = vstar[s].xyz + (force[i].xyz / mat[i].x + P.gravity.xyz) * D.kick_dt;
        vstar[s] = vec4<f32>(v, 0.0);
    }
}

// A solve's start: its passes dispatched, iteration 0.
fn begin() {
    args[0] = D.groups_x;
    args[1] = D.groups_y;
    args[2] = 1u;
    control[C_ITER] = 0u;
    control[C_DONE] = 0u;
}

@compute @workgroup_size(1)
fn begin_solve() {
    begin();
}

fn violation(res: f32, f: vec4<f32>, density: bool) -> f32 {
    if density {
        return f.z + P.dt * res - D.rest;
    }
    return P.dt * res;
}

// Σ_j (v*_i − v*_j)·∇W_ij (fluid over all neighbours, solid over its fluid ones), and this workgroup's
// Σ max(violation, 0) over fluid particles that take part (a tree in workgroup memory: deterministic).
fn residual_impl(gid: vec3<u32>, nwg: vec3<u32>, lid: u32, wid: vec3<u32>, density: bool) {
    let s = flat(gid, nwg);
    var mine = 0.0;
    if s < P.n {
        let me = sorted_gb[s];
        let fl = is_fluid(me);
        let xi = sorted_xp[s].xyz;
        let vi = vstar[s].xyz;
        let nb = runs_around(xi);
        var sum = 0.0;
        for (var k = 0u; k < nb.n; k++) {
            for (var t = nb.lo[k]; t < nb.hi[k]; t++) {
                let d = xi - sorted_xp[t].xyz;
                let r2 = dot(d, d);
                let other = sorted_gb[t];
                if t != s && r2 < P.h2 && paired(me.x, other.x) && (fl || is_fluid(other)) {
                    sum += dot(vi - vstar[t].xyz, d * grad_scale(sqrt(r2)));
                }
            }
        }
        residual[s] = sum;
        let f = factor[s];
        let fk = select(f.y, f.x, density);
        if fl && fk != 0.0 {
            mine = max(violation(sum, f, density), 0.0);
        }
    }
    tree[lid] = mine;
    workgroupBarrier();
    for (var w = 128u; w > 0u; w >>= 1u) {
        if lid < w {
            tree[lid] += tree[lid + w];
        }
        workgroupBarrier();
    }
    if lid == 0u {
        partial[wid.y * nwg.x + wid.x] = tree[0];
    }
}

@compute @workgroup_size(256)
fn residual_divergence(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    residual_impl(gid, nwg, lid, wid, false);
}

@compute @workgroup_size(256)
fn residual_density(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    residual_impl(gid, nwg, lid, wid, true);
}

// The average error (Σ partials / (δ0 · fluid count)); stop (dispatch nothing more) when the iteration
// limit is reached or, after the fewest iterations, the error is within the bound: then the report.
fn error_impl(lid: u32, density: bool) {
    if control[C_DONE] != 0u {
        return;
    }
    var mine = 0.0;
    for (var k = lid; k < D.partial_count; k += 256u) {
        mine += partial[k];
    }
    tree[lid] = mine;
    workgroupBarrier();
    for (var w = 128u; w > 0u; w >>= 1u) {
        if lid < w {
            tree[lid] += tree[lid + w];
        }
        workgroupBarrier();
    }
    if lid != 0u {
        return;
    }
    let error = tree[0] / (D.rest * D.fluid_count);
    let it = control[C_ITER];
    let bound = select(D.divergence_bound, D.density_bound, density);
    let least = select(D.min_iterations, max(D.min_iterations, control[R_FLOOR]), density);
    if !(it >= D.max_iterations || (it >= least && error <= bound)) {
        control[C_ITER] = it + 1u;
        return;
    }
    for (var k = 0u; k < 3u; k++) {
        args[k] = 0u;
    }
    control[C_DONE] = 1u;
    if density {
        control[R_DEN_IT] = it;
        control[R_DEN_ERR] = bitcast<u32>(error);
        control[R_WORST] = bitcast<u32>(max(bitcast<f32>(control[R_WORST]), error));
        control[R_TOTAL_DEN] += it;
        control[R_SOLVES] += 1u;
        control[S_MAX_DEN] = max(control[S_MAX_DEN], it);
        if D.ratchet != 0u {
            var sorted: array<u32, 8>;
            for (var k = RECENT - 1u; k > 0u; k--) {
                control[H_RECENT + k] = control[H_RECENT + k - 1u];
            }
            control[H_RECENT] = it;
            for (var k = 0u; k < RECENT; k++) {
                // Insertion sort, ascending.
                var j = k;
                let v = control[H_RECENT + k];
                while j > 0u && sorted[j - 1u] > v {
                    sorted[j] = sorted[j - 1u];
                    j--;
                }
                sorted[j] = v;
            }
            control[R_FLOOR] = max(control[R_FLOOR], sorted[RECENT / 2u]);
        }
    } else {
        control[R_DIV_IT] = it;
        control[R_DIV_ERR] = bitcast<u32>(error);
        control[R_TOTAL_DIV] += it;
        control[S_MAX_DIV] = max(control[S_MAX_DIV], it);
    }
    if it >= D.max_iterations && error > bound {
        control[R_CAPPED] += 1u;
    }
}

// After a solve's encoded rounds, when fewer than all: a solve that has not stopped marks the submission
// incomplete (the host does it again with all rounds) and dispatches nothing more.
@compute @workgroup_size(1)
fn end_solve() {
    if control[C_DONE] == 0u {
        control[S_INCOMPLETE] += 1u;
        control[C_DONE] = 1u;
        for (var k = 0u; k < 3u; k++) {
            args[k] = 0u;
        }
    }
}

@compute @workgroup_size(256)
fn error_divergence(@builtin(local_invocation_index) lid: u32) {
    error_impl(lid, false);
}

@compute @workgroup_size(256)
fn error_density(@builtin(local_invocation_index) lid: u32) {
    error_impl(lid, true);
}

// The warm start: WARM_START of the last step's κ where the constraint is violated now; Δκ = κ.
fn warm_impl(gid: vec3<u32>, nwg: vec3<u32>, density: bool) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let f = factor[s];
    let fk = select(f.y, f.x, density);
    let v = sorted_vv[s].w;
    let w = warm[sorted_gb[s].w];
    let last = select(w.x, w.y, density);
    var k = 0.0;
    if fk > 0.0 && violation(residual[s], f, density) > 0.0 {
        k = D.warm_start * last * (v * v);
    }
    kappa[s] = k;
    inc[s] = k;
}

@compute @workgroup_size(256)
fn warm_divergence(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    warm_impl(gid, nwg, false);
}

@compute @workgroup_size(256)
fn warm_density(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    warm_impl(gid, nwg, true);
}

// κ̂_i = max(0, κ_i + ω violation / (dt kick_dt D_i)), then the Chebyshev step of update k (the error
// pass has set C_ITER to k): κ_i ← max(0, ω_k (κ̂_i − κ_i^{k−1}) + κ_i^{k−1}) where ω_k ≠ 1; Δκ the change;
// a particle without a factor drops its κ.
fn update_impl(gid: vec3<u32>, nwg: vec3<u32>, density: bool) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let f = factor[s];
    let fk = select(f.y, f.x, density);
    let kp = kappa[s];
    if fk == 0.0 {
        inc[s] = -kp;
        kappa[s] = 0.0;
        kappa_before[s] = 0.0;
        return;
    }
    let w = select(D.boundary_relaxation, D.relaxation, f.w == 1.0);
    var next = max(kp + w * violation(residual[s], f, density) * fk / (P.dt * D.kick_dt), 0.0);
    let om = weights[control[C_ITER]];
    if om != 1.0 {
        let before = kappa_before[s];
        next = max(om * (next - before) + before, 0.0);
    }
    kappa_before[s] = kp;
    inc[s] = next - kp;
    kappa[s] = next;
}

@compute @workgroup_size(256)
fn update_divergence(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    update_impl(gid, nwg, false);
}

@compute @workgroup_size(256)
fn update_density(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    update_impl(gid, nwg, true);
}

// v*_i −= kick_dt/m_i Σ_j (Δκ_i + Δκ_j) ∇W_ij for fluid particles; solids keep their velocity.
@compute @workgroup_size(256)
fn apply(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let me = sorted_gb[s];
    if !is_fluid(me) {
        return;
    }
    let xi = sorted_xp[s].xyz;
    let ki = inc[s];
    let nb = runs_around(xi);
    var acc = vec3<f32>(0.0);
    for (var k = 0u; k < nb.n; k++) {
        for (var t = nb.lo[k]; t < nb.hi[k]; t++) {
            let d = xi - sorted_xp[t].xyz;
            let r2 = dot(d, d);
            if t != s && r2 < P.h2 && paired(me.x, sorted_gb[t].x) {
                acc += d * grad_scale(sqrt(r2)) * (ki + inc[t]);
            }
        }
    }
    let v = vstar[s].xyz - acc * (D.kick_dt / mat[me.w].x);
    vstar[s] = vec4<f32>(v, 0.0);
}

// A solve's end: its pressures P = κ δ² for the next step's warm start.
fn store_impl(gid: vec3<u32>, nwg: vec3<u32>, density: bool) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let i = sorted_gb[s].w;
    let delta = fluid[i].x;
    let p = kappa[s] * delta * delta;
    if density {
        warm[i].y = p;
    } else {
        warm[i].x = p;
    }
}

@compute @workgroup_size(256)
fn store_divergence(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    store_impl(gid, nwg, false);
}

@compute @workgroup_size(256)
fn store_density(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    store_impl(gid, nwg, true);
}

// The κ = (P^v + P^ρ) V² that acts, and the fluid's pressure.
@compute @workgroup_size(256)
fn total(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let me = sorted_gb[s];
    let i = me.w;
    let w = warm[i];
    let v = sorted_vv[s].w;
    kappa[s] = (w.x + w.y) * (v * v);
    if is_fluid(me) {
        fluid[i].z = w.x + w.y;
    }
}

// f_i += Σ_j −(κ_i + κ_j) ∇W_ij over the pairs with a fluid particle (static ones only for a probe).
@compute @workgroup_size(256)
fn pressure_forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let me = sorted_gb[s];
    if (me.z & 0xffu) == STATIC && (me.z >> 8u) == 0u {
        return;
    }
    let fl = is_fluid(me);
    let xi = sorted_xp[s].xyz;
    let ki = kappa[s];
    let nb = runs_around(xi);
    var acc = vec3<f32>(0.0);
    for (var k = 0u; k < nb.n; k++) {
        for (var t = nb.lo[k]; t < nb.hi[k]; t++) {
            let d = xi - sorted_xp[t].xyz;
            let r2 = dot(d, d);
            let other = sorted_gb[t];
            if t != s && r2 < P.h2 && paired(me.x, other.x) && (fl || is_fluid(other)) {
                acc -= d * grad_scale(sqrt(r2)) * (ki + kappa[t]);
            }
        }
    }
    let i = me.w;
    force[i] = vec4<f32>(force[i].xyz + acc, force[i].w);
}
