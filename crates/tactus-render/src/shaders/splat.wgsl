// Sphere splats: one camera-facing quad per particle, ray-cast against the particle's sphere per fragment,
// so depth, normal and thickness are those of a true sphere of the particle radius.

struct Instance {
    @location(0) center: vec3<f32>,
    @location(1) color: vec4<f32>,
};

struct SplatOut {
    @builtin(position) clip: vec4<f32>,
    // view-space point on the quad (the ray from the eye passes through it)
    @location(0) quad_view: vec3<f32>,
    @location(1) @interpolate(flat) center_view: vec3<f32>,
    @location(2) @interpolate(flat) color: vec3<f32>,
};

@vertex
fn vs_splat(@builtin(vertex_index) vi: u32, inst: Instance) -> SplatOut {
    let corner = vec2<f32>(f32(vi & 1u) * 2.0 - 1.0, f32((vi >> 1u) & 1u) * 2.0 - 1.0);
    let r = g.splat.x;
    let c = (g.view * vec4<f32>(inst.center, 1.0)).xyz;
    let d = length(c);
    var out: SplatOut;
    out.center_view = c;
    out.color = inst.color.rgb;
    if (d <= r * 1.001 || -c.z < g.proj_params.z || inst.color.a < 0.5) {
        // Eye inside the sphere, the sphere behind the near plane, or a particle the device gather marked
        // as not finite (alpha 0): drop it.
        out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0);
        out.quad_view = c;
        return out;
    }
    // The quad lies in the plane through the centre perpendicular to the eye ray; the cone tangent to the
    // sphere cuts that plane in a circle of radius r d / sqrt(d^2 - r^2), which the quad encloses.
    let w = c / d;
    var up = vec3<f32>(0.0, 1.0, 0.0);
    if (abs(w.y) > 0.99) {
        up = vec3<f32>(1.0, 0.0, 0.0);
    }
    let u = normalize(cross(up, w));
    let v = cross(w, u);
    let big = r * d / sqrt(d * d - r * r);
    let p = c + (corner.x * u + corner.y * v) * big;
    out.quad_view = p;
    out.clip = g.proj * vec4<f32>(p, 1.0);
    return out;
}

struct Hit {
    pos: vec3<f32>,
    normal: vec3<f32>,
    // length of the ray inside the sphere
    chord: f32,
    depth: f32,
};

// Ray from the eye through `quad_view` against the sphere; discards on a miss.
fn hit_sphere(in: SplatOut) -> Hit {
    let r = g.splat.x;
    let dir = normalize(in.quad_view);
    let c = in.center_view;
    let b = dot(dir, c);
    let disc = b * b - (dot(c, c) - r * r);
    if (disc <= 0.0) {
        discard;
    }
    let s = sqrt(disc);
    let t = b - s;
    var h: Hit;
    h.pos = dir * t;
    h.normal = (h.pos - c) / r;
    h.chord = 2.0 * s;
    let clip = g.proj * vec4<f32>(h.pos, 1.0);
    h.depth = clip.z / clip.w;
    return h;
}

struct OpaqueOut {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
};

// Rigid and static bodies: shaded spheres straight into the scene colour and depth.
@fragment
fn fs_opaque(in: SplatOut) -> OpaqueOut {
    let h = hit_sphere(in);
    var out: OpaqueOut;
    if (output_mode() == OUTPUT_NORMALS) {
        out.color = vec4<f32>(srgb_to_linear(encode_normal(h.normal)), 1.0);
    } else {
        out.color = vec4<f32>(shade_opaque(in.color, h.normal, h.pos), 1.0);
    }
    out.depth = h.depth;
    return out;
}

struct SurfaceOut {
    @location(0) linear_depth: f32,
    @location(1) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
};

// Front surface of fluid or deformable particles: linear depth (to be smoothed) and the body colour of the
// front-most particle, depth-tested against what is already in the depth buffer.
@fragment
fn fs_surface(in: SplatOut) -> SurfaceOut {
    let h = hit_sphere(in);
    var out: SurfaceOut;
    out.linear_depth = -h.pos.z;
    out.color = vec4<f32>(in.color, 1.0);
    out.depth = h.depth;
    return out;
}

// Fluid thickness at half resolution, added over all fluid particles: alpha holds the total length of the
// view ray inside fluid in front of the opaque scene (chords through the overlapping drawn spheres, cut at
// the opaque surface, scaled by particle volume / sphere volume), rgb the optical depth sum of
// (absorption coefficient x chord) (Beer-Lambert), the coefficient chosen so that `absorption depth` of
// fluid transmits its colour. Occlusion: the farthest opaque depth of the 2 x 2 full-resolution pixels.
@group(1) @binding(0) var opaque_depth: texture_depth_2d;

@fragment
fn fs_thickness(in: SplatOut) -> @location(0) vec4<f32> {
    let h = hit_sphere(in);
    let full = vec2<i32>(in.clip.xy) * 2;
    let size = vec2<i32>(textureDimensions(opaque_depth)) - vec2<i32>(1);
    var d = 0.0;
    for (var j = 0; j < 2; j = j + 1) {
        for (var i = 0; i < 2; i = i + 1) {
            d = max(d, textureLoad(opaque_depth, min(full + vec2<i32>(i, j), size), 0));
        }
    }
    if (h.depth >= d) {
        discard;
    }
    // Ray parameter of the opaque surface: its linear depth L = B / (ndc + A) over the ray's depth rate.
    let dir = normalize(in.quad_view);
    let a = g.proj[2][2];
    let b = g.proj[3][2];
    let t_opaque = (b / (d + a)) / max(-dir.z, 1e-6);
    let t_front = length(h.pos);
    let t_back = t_front + h.chord;
    let chord = clamp(min(t_back, t_opaque) - t_front, 0.0, h.chord) * g.splat_extra.x;
    let k = -log(clamp(in.color, vec3<f32>(0.02), vec3<f32>(0.999))) / g.fluid.x;
    return vec4<f32>(k * chord, chord);
}
