// Coulomb friction between solid bodies (friction.rs `prepare_friction`): each step the world-frame
// surface normal of every solid particle (rigid: turned with its body, deformable: with its corotation
// R_i, static: as at rest), and each rigid body's count of particles in contact (number density above
// their own body's); then, in cell order, what the force pass reads of it.

@group(0) @binding(1) var<storage, read> info: array<vec4<u32>>;
@group(0) @binding(2) var<storage, read> fluid: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> mat: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> touching: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read> sorted_gb: array<vec4<u32>>;
@group(0) @binding(6) var<storage, read> rot: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read> friction: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read> poses: array<RigidPose>;
@group(0) @binding(9) var<storage, read_write> sorted_fr: array<vec4<f32>>;

@compute @workgroup_size(256)
fn count_touching(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat(gid, nwg);
    if i >= P.n || info[i].y != RIGID {
        return;
    }
    if fluid[i].x > mat[i].w {
        atomicAdd(&touching[info[i].x], 1u);
    }
}

// In cell order, two per particle: (world normal, δ' = δ − own rest density), (μ_k, μ_s, stick inverse
// mass times the body's stick scale, 0).
@compute @workgroup_size(256)
fn friction_pack(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat(gid, nwg);
    if s >= P.n {
        return;
    }
    let me = sorted_gb[s];
    let i = me.w;
    let st = me.z & 0xffu;
    let n0 = friction[2u * i].xyz;
    let c = friction[2u * i + 1u];
    var n = vec3<f32>(0.0);
    var scale = 1.0;
    if st == DEFORMABLE {
        n = quat_rotate(rot[i], n0);
    } else if st == RIGID {
        n = quat_rotate(poses[bitcast<u32>(c.w)].orientation, n0);
        scale = f32(max(atomicLoad(&touching[me.y]), 1u));
    } else if st == STATIC {
        n = n0;
    }
    sorted_fr[2u * s] = vec4<f32>(n, fluid[i].x - mat[i].w);
    sorted_fr[2u * s + 1u] = vec4<f32>(c.x, c.y, c.z * scale, 0.0);
}
