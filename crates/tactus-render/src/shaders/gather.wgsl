// Particles drawn from a buffer on the device: each entry (particle index, packed linear RGBA8 colour)
// becomes one splat instance, the particle's position copied from the position buffer (vec4 per particle,
// xyz used). A particle with a non-finite coordinate gets alpha 0, which the splat vertex shader drops
// (the host path leaves such particles out). An entry with colour alpha 0 is a particle of a body skinned on
// the device (renderer/skins.rs): drawn only where the skinning pass marked it as on a tear (`marks`), the
// torn edge the host path draws from `Frame::edges`.

struct Params {
    count: u32,
    // invocations per row of the 2-D dispatch
    row: u32,
    _pad0: u32,
    _pad1: u32,
};

struct Instance {
    center: vec3<f32>,
    color: u32,
};

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> positions: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> entries: array<vec2<u32>>;
@group(0) @binding(3) var<storage, read_write> instances: array<Instance>;
@group(0) @binding(4) var<storage, read> marks: array<u32>;

fn finite(v: f32) -> bool {
    return (bitcast<u32>(v) & 0x7f800000u) != 0x7f800000u;
}

@compute @workgroup_size(256)
fn gather(@builtin(global_invocation_id) id: vec3<u32>) {
    let k = id.x + id.y * params.row;
    if (k >= params.count) {
        return;
    }
    let e = entries[k];
    let p = positions[e.x].xyz;
    var inst: Instance;
    var color = e.y;
    if ((color >> 24u) == 0u && marks[e.x] != 0u) {
        color = color | 0xff000000u;
    }
    if (finite(p.x) && finite(p.y) && finite(p.z)) {
        inst.center = p;
        inst.color = color;
    } else {
        inst.center = vec3<f32>(0.0);
        inst.color = e.y & 0x00ffffffu;
    }
    instances[k] = inst;
}
