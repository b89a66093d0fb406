// Kick-drift-kick leapfrog (step.rs) for fluid and deformable particles; rigid particles placed at their
// body's pose (integrated on the host in f64); the per-body force and torque partial sums (eq. 8-9),
// finished in f64 on the host; the divergence flag.

@group(0) @binding(1) var<storage, read> info: array<vec4<u32>>;
@group(0) @binding(2) var<storage, read> mat: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> vel: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> force: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> rigid_offset: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read> poses: array<RigidPose>;
@group(0) @binding(8) var<storage, read_write> flag: array<atomic<u32>>;
@group(0) @binding(9) var<storage, read> chunks: array<vec4<u32>>;
@group(0) @binding(10) var<storage, read> centres: array<vec4<f32>>;
@group(0) @binding(11) var<storage, read_write> partials: array<vec4<f32>>;

fn moves(s: u32) -> bool {
    return s == FLUID || s == DEFORMABLE;
}

// Stage 4 first half and the drift: v += ½dt (f/m + g), x += dt v; rigid particles at c + R r⁰ with
// v + ω × r.
@compute @workgroup_size(256)
fn kick_drift(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat(gid, nwg);
    if i >= P.n {
        return;
    }
    let inf = info[i];
    if moves(inf.y) {
        let v = vel[i].xyz + (force[i].xyz / mat[i].x + P.gravity.xyz) * P.half_dt;
        vel[i] = vec4<f32>(v, 0.0);
        pos[i] = vec4<f32>(pos[i].xyz + v * P.dt, 0.0);
    } else if inf.y == RIGID {
        let pose = poses[inf.w];
        let r = quat_rotate(pose.orientation, rigid_offset[i].xyz);
        pos[i] = vec4<f32>(pose.centre.xyz + r, 0.0);
        vel[i] = vec4<f32>(pose.velocity.xyz + cross(pose.angular_velocity.xyz, r), 0.0);
    }
}

// Stage 4 second half, then the divergence check of step.rs (non-finite, speed over the bound, out of
// the domain): the lowest bad index goes into the flag (the host then runs the CPU's check on the
// read-back state, for the same error).
@compute @workgroup_size(256)
fn kick_check(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat(gid, nwg);
    if i >= P.n || !moves(info[i].y) {
        return;
    }
    let v = vel[i].xyz + (force[i].xyz / mat[i].x + P.gravity.xyz) * P.half_dt;
    vel[i] = vec4<f32>(v, 0.0);
    let x = pos[i].xyz;
    let outside = any(x < P.domain_min.xyz) || any(x > P.domain_max.xyz);
    if vec_not_finite(x) || vec_not_finite(v) || dot(v, v) > P.max_speed2 || outside {
        atomicMin(&flag[0], i);
    }
}

var<workgroup> sf: array<vec4<f32>, 256>;
var<workgroup> st: array<vec4<f32>, 256>;
var<workgroup> sx: array<vec4<f32>, 256>;

// Per chunk (≤ 256 particles of one body): Σ f, Σ (x − c) × f and Σ (x − c), c the body's reference
// centre, by a fixed-order tree in workgroup memory.
@compute @workgroup_size(256)
fn body_sums(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_index) t: u32) {
    let c = wg.y * nwg.x + wg.x;
    let ch = chunks[c];
    let i = ch.y + t;
    var f = vec3<f32>(0.0);
    var r = vec3<f32>(0.0);
    if i < ch.z {
        f = force[i].xyz;
        r = pos[i].xyz - centres[ch.x].xyz;
    }
    sf[t] = vec4<f32>(f, 0.0);
    st[t] = vec4<f32>(cross(r, f), 0.0);
    sx[t] = vec4<f32>(r, 0.0);
    workgroupBarrier();
    for (var stride = WG / 2u; stride > 0u; stride = stride >> 1u) {
        if t < stride {
            sf[t] += sf[t + stride];
            st[t] += st[t + stride];
            sx[t] += sx[t + stride];
        }
        workgroupBarrier();
    }
    if t == 0u {
        partials[3u * c] = sf[0];
        partials[3u * c + 1u] = st[0];
        partials[3u * c + 2u] = sx[0];
    }
}
