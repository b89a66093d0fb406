// Corotated elasticity (eq. 4-6) over the reference bonds (CSR: particle i owns bonds
// start(i)..start(i+1), start in einfo[i].w), with the polar decomposition of math.rs
// `extract_rotation` (Müller et al. 2016, warm-started, at most 20 iterations, the same stop and
// small-angle turn), as elastic.rs.

@group(0) @binding(1) var<storage, read> info: array<vec4<u32>>;
@group(0) @binding(2) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> rot: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> stress: array<mat3x3<f32>>;
@group(0) @binding(5) var<storage, read> bonds: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> einfo: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read> lame: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read> mat: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read_write> force: array<vec4<f32>>;

const POLAR_ITERATIONS: u32 = 20u;

fn outer(a: vec3<f32>, b: vec3<f32>) -> mat3x3<f32> {
    return mat3x3<f32>(a * b.x, a * b.y, a * b.z);
}

// glam Mat3::from_quat.
fn mat_from_quat(q: vec4<f32>) -> mat3x3<f32> {
    let x2 = q.x + q.x;
    let y2 = q.y + q.y;
    let z2 = q.z + q.z;
    let xx = q.x * x2;
    let xy = q.x * y2;
    let xz = q.x * z2;
    let yy = q.y * y2;
    let yz = q.y * z2;
    let zz = q.z * z2;
    let wx = q.w * x2;
    let wy = q.w * y2;
    let wz = q.w * z2;
    return mat3x3<f32>(
        vec3<f32>(1.0 - (yy + zz), xy + wz, xz - wy),
        vec3<f32>(xy - wz, 1.0 - (xx + zz), yz + wx),
        vec3<f32>(xz + wy, yz - wx, 1.0 - (xx + yy)),
    );
}

// math.rs extract_rotation: the rotation part of a, warm-started from q.
fn extract_rotation(a: mat3x3<f32>, q0: vec4<f32>) -> vec4<f32> {
    var q = q0;
    for (var it = 0u; it < POLAR_ITERATIONS; it++) {
        let r = mat_from_quat(q);
        let num = cross(r[0], a[0]) + cross(r[1], a[1]) + cross(r[2], a[2]);
        let den = abs(dot(r[0], a[0]) + dot(r[1], a[1]) + dot(r[2], a[2])) + 1.0e-9;
        let omega = num / den;
        let w = length(omega);
        if not_finite(w) || w < 1.0e-9 {
            break;
        }
        // math.rs SMALL_ANGLE: the first-order quaternion (ω/2, 1) below 1e-2 rad (no sine or cosine).
        var turn = vec4<f32>(0.5 * omega, 1.0);
        if w >= 1.0e-2 {
            let half = 0.5 * w;
            turn = vec4<f32>(omega / w * sin(half), cos(half));
        }
        q = normalize(quat_mul(turn, q));
        // math.rs POLAR_TOLERANCE.
        if w < 1.0e-4 {
            break;
        }
    }
    return q;
}

fn bond_start(i: u32) -> u32 {
    return bitcast<u32>(einfo[i].w);
}

// Stages 1-2: F_i = Σ_j x_ji ⊗ g_ij, R_i, ∇ū = Rᵀ F − I (eq. 4), Green-Saint-Venant strain, linear
// stress σ (eq. 5), and the stress term S_i = V⁰ R (I + ∇ū) σ of the force pass.
@compute @workgroup_size(256)
fn stress_pass(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat(gid, nwg);
    if i >= P.n || info[i].y != DEFORMABLE {
        return;
    }
    let xi = pos[i].xyz;
    var f = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    for (var k = bond_start(i); k < bond_start(i + 1u); k++) {
        let b = bonds[2u * k];
        f += outer(pos[bitcast<u32>(b.w)].xyz - xi, b.xyz);
    }
    let q = extract_rotation(f, rot[i]);
    let l = lame[info[i].x];
    let r = mat_from_quat(q);
    let id = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    let grad_u = transpose(r) * f - id;
    let strain = (grad_u + transpose(grad_u) + transpose(grad_u) * grad_u) * 0.5;
    let tr = strain[0].x + strain[1].y + strain[2].z;
    let sigma = id * (l.x * tr) + strain * (2.0 * l.y);
    rot[i] = q;
    stress[i] = r * (id + grad_u) * sigma * P.rest_volume;
}

// Eq. 6 symmetrized, f_i = S_i G_i − Σ_j S_j g_ji, plus the internal damping μ V⁰² Σ_j (v_j − v_i) ∇²W
// over the bonds; added to the pair forces.
@compute @workgroup_size(256)
fn elastic_force(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat(gid, nwg);
    if i >= P.n || info[i].y != DEFORMABLE {
        return;
    }
    let mu = mat[i].z * P.rest_volume * P.rest_volume;
    let xi = pos[i].xyz;
    let vi = vel[i].xyz;
    var f = stress[i] * einfo[i].xyz;
    var damping = vec3<f32>(0.0);
    for (var k = bond_start(i); k < bond_start(i + 1u); k++) {
        let j = bitcast<u32>(bonds[2u * k].w);
        f -= stress[j] * bonds[2u * k + 1u].xyz;
        if mu > 0.0 {
            damping += (vel[j].xyz - vi) * laplacian(length(pos[j].xyz - xi));
        }
    }
    force[i] = vec4<f32>(force[i].xyz + f + damping * mu, 0.0);
}
