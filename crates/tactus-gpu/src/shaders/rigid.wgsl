// The rigid bodies on the device between the steps of one submission of several (backend.rs
// `submit_steps`): finish the previous step's body sums (its chunks in order), the second half kick of
// that step and the first of this one (the same wrench: gravity and the external wrench held over the
// submission), then the drift (rigid.rs `kick`, `drift`: ω at the mid-step orientation, one predictor
// pass). Writes the pose the particles are placed with and the centre the next sums are taken about.
// The first step of a submission is integrated on the host in f64, the last half kick too.

struct RigidConst {
    // (body, first chunk, chunk count, 0)
    body_chunks: vec4<u32>,
    // (mass, 0, 0, 0)
    mass: vec4<f32>,
    // The body-frame inverse inertia, columns.
    inv_inertia: mat3x3<f32>,
    // Gravity m + the external force, and the external torque.
    force: vec4<f32>,
    torque: vec4<f32>,
}

struct RigidBodyState {
    position: vec4<f32>,
    orientation: vec4<f32>,
    momentum: vec4<f32>,
    angular_momentum: vec4<f32>,
}

@group(0) @binding(1) var<storage, read> rc: array<RigidConst>;
@group(0) @binding(2) var<storage, read_write> rs: array<RigidBodyState>;
@group(0) @binding(3) var<storage, read> partials: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> poses: array<RigidPose>;
@group(0) @binding(5) var<storage, read_write> centres: array<vec4<f32>>;

// R I⁻¹ Rᵀ w: the world inverse inertia at orientation q applied to w.
fn inv_inertia_world(c: RigidConst, q: vec4<f32>, w: vec3<f32>) -> vec3<f32> {
    let qc = vec4<f32>(-q.xyz, q.w);
    return quat_rotate(q, c.inv_inertia * quat_rotate(qc, w));
}

// exp(ω dt) ⊗ q, the rotation by angle |ω| dt about ω.
fn rotate(q: vec4<f32>, w: vec3<f32>, dt: f32) -> vec4<f32> {
    let len = length(w);
    let angle = len * dt;
    if angle > 0.0 {
        let axis = w / len;
        let dq = vec4<f32>(axis * sin(0.5 * angle), cos(0.5 * angle));
        return normalize(quat_mul(dq, q));
    }
    return q;
}

@compute @workgroup_size(64)
fn rigid_step(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if k >= arrayLength(&rc) {
        return;
    }
    let c = rc[k];
    var f = vec3<f32>(0.0);
    var t = vec3<f32>(0.0);
    for (var i = 0u; i < c.body_chunks.z; i++) {
        let j = c.body_chunks.y + i;
        f += partials[3u * j].xyz;
        t += partials[3u * j + 1u].xyz;
    }
    // The sums were taken about this body's centre (written below the step before, or by the host).
    let s = rs[k];
    let dt = P.dt;
    let p = s.momentum.xyz + (f + c.force.xyz) * dt;
    let l = s.angular_momentum.xyz + (t + c.torque.xyz) * dt;
    let v = p / c.mass.x;
    let x = s.position.xyz + v * dt;
    let q0 = s.orientation;
    let qh = rotate(q0, inv_inertia_world(c, q0, l), 0.5 * dt);
    let q = rotate(q0, inv_inertia_world(c, qh, l), dt);
    let w = inv_inertia_world(c, q, l);
    rs[k] = RigidBodyState(vec4<f32>(x, 0.0), q, vec4<f32>(p, 0.0), vec4<f32>(l, 0.0));
    poses[k] = RigidPose(vec4<f32>(x, 0.0), q, vec4<f32>(v, 0.0), vec4<f32>(w, 0.0));
    centres[c.body_chunks.x] = vec4<f32>(x, 0.0);
}
