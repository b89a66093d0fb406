// Skinned surfaces deformed on the device (renderer/skins.rs): the formula of `Skin::deform` (skin.rs),
// with the binding computed on the host once and uploaded.
//
// skin_vertices: per vertex, x_v = Σ_j w_j (x_j + R_j (X_v − X_j)), n_v ∝ Σ_j w_j R_j N_v (N_v where that
// sum vanishes), written in the MeshVertex layout (position, normal, outward = normal, colour; 10 words)
// at `base_vertex + v` of the surface vertex buffer.
// skin_triangles (after it, in a pass of its own): per triangle, the rest indices at `base_index + 3 t` of
// the surface index buffer, or three times its first vertex (a degenerate triangle, which draws nothing)
// when one of its edges has grown longer than its rest length plus the tear length, or a vertex is not
// finite. A torn triangle also marks, for each of its vertices, the particle it follows most (`marks`,
// cleared before the pass), which the gather pass then draws as the torn edge.

struct Params {
    base_vertex: u32,
    base_index: u32,
    vertices: u32,
    triangles: u32,
    // invocations per row of the 2-D dispatches
    row_vertices: u32,
    row_triangles: u32,
    _pad0: u32,
    _pad1: u32,
};

struct SkinVertex {
    rest: vec4<f32>,
    normal: vec4<f32>,
    // x..y: the vertex's bound entries; z: packed linear RGBA8 colour; w: the particle of largest weight
    // (0xffffffff: none)
    range: vec4<u32>,
};

struct SkinTriangle {
    // vertices (skin-local indices, all skins of the frame in one list)
    v: vec4<u32>,
    // per edge (v0 v1, v1 v2, v2 v0): rest length plus the tear length
    limit: vec4<f32>,
};

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> positions: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> rotations: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> skin_vertices_in: array<SkinVertex>;
// per entry: X_v − X_j (xyz), weight (w)
@group(0) @binding(4) var<storage, read> bound: array<vec4<f32>>;
// per entry: the particle (index into positions and rotations)
@group(0) @binding(5) var<storage, read> bound_particle: array<u32>;
@group(0) @binding(6) var<storage, read_write> out_vertices: array<u32>;

@group(0) @binding(7) var<storage, read> triangles: array<SkinTriangle>;
@group(0) @binding(8) var<storage, read> skinned: array<u32>;
@group(0) @binding(9) var<storage, read_write> out_indices: array<u32>;
@group(0) @binding(10) var<storage, read_write> marks: array<atomic<u32>>;

fn mark(v: u32) {
    let j = skin_vertices_in[v].range.w;
    if (j != 0xffffffffu) {
        atomicStore(&marks[j], 1u);
    }
}

fn finite(v: f32) -> bool {
    return (bitcast<u32>(v) & 0x7f800000u) != 0x7f800000u;
}

fn finite3(v: vec3<f32>) -> bool {
    return finite(v.x) && finite(v.y) && finite(v.z);
}

// q v q*, as glam's `Quat * Vec3` computes it.
fn rotate(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    let b = q.xyz;
    let b2 = dot(b, b);
    return v * (q.w * q.w - b2) + b * (dot(v, b) * 2.0) + cross(b, v) * (q.w * 2.0);
}

@compute @workgroup_size(64)
fn skin_vertices(@builtin(global_invocation_id) id: vec3<u32>) {
    let v = id.x + id.y * params.row_vertices;
    if (v >= params.vertices) {
        return;
    }
    let sv = skin_vertices_in[v];
    let nr = sv.normal.xyz;
    var x = vec3<f32>(0.0);
    var n = vec3<f32>(0.0);
    for (var k = sv.range.x; k < sv.range.y; k = k + 1u) {
        let b = bound[k];
        let j = bound_particle[k];
        let q = rotations[j];
        x = x + b.w * (positions[j].xyz + rotate(q, b.xyz));
        n = n + b.w * rotate(q, nr);
    }
    // normalize_or(N_v): the sum normalised where its length is finite and positive
    let len2 = dot(n, n);
    var normal = nr;
    if (finite(len2) && len2 > 0.0) {
        normal = n * (1.0 / sqrt(len2));
    }
    let o = (params.base_vertex + v) * 10u;
    out_vertices[o] = bitcast<u32>(x.x);
    out_vertices[o + 1u] = bitcast<u32>(x.y);
    out_vertices[o + 2u] = bitcast<u32>(x.z);
    out_vertices[o + 3u] = bitcast<u32>(normal.x);
    out_vertices[o + 4u] = bitcast<u32>(normal.y);
    out_vertices[o + 5u] = bitcast<u32>(normal.z);
    out_vertices[o + 6u] = bitcast<u32>(normal.x);
    out_vertices[o + 7u] = bitcast<u32>(normal.y);
    out_vertices[o + 8u] = bitcast<u32>(normal.z);
    out_vertices[o + 9u] = sv.range.z;
}

fn skinned_position(v: u32) -> vec3<f32> {
    let o = (params.base_vertex + v) * 10u;
    return vec3<f32>(bitcast<f32>(skinned[o]), bitcast<f32>(skinned[o + 1u]), bitcast<f32>(skinned[o + 2u]));
}

@compute @workgroup_size(64)
fn skin_triangles(@builtin(global_invocation_id) id: vec3<u32>) {
    let t = id.x + id.y * params.row_triangles;
    if (t >= params.triangles) {
        return;
    }
    let tri = triangles[t];
    let a = skinned_position(tri.v.x);
    let b = skinned_position(tri.v.y);
    let c = skinned_position(tri.v.z);
    let torn = length(a - b) > tri.limit.x || length(b - c) > tri.limit.y || length(c - a) > tri.limit.z;
    let drawn = !torn && finite3(a) && finite3(b) && finite3(c);
    let o = params.base_index + 3u * t;
    let base = params.base_vertex;
    if (drawn) {
        out_indices[o] = base + tri.v.x;
        out_indices[o + 1u] = base + tri.v.y;
        out_indices[o + 2u] = base + tri.v.z;
    } else {
        out_indices[o] = base + tri.v.x;
        out_indices[o + 1u] = base + tri.v.x;
        out_indices[o + 2u] = base + tri.v.x;
    }
    if (torn) {
        mark(tri.v.x);
        mark(tri.v.y);
        mark(tri.v.z);
    }
}
