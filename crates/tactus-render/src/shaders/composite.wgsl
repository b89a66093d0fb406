// Composition (section 4.2, third step): normals from the smoothed front depth, then deformable bodies
// shaded opaque into the scene colour, and the fluid composed over the scene with Fresnel reflection,
// Beer-Lambert absorption by thickness and refraction of what lies behind.

@group(0) @binding(1) var tex_a: texture_2d<f32>;
@group(0) @binding(2) var tex_b: texture_2d<f32>;
@group(0) @binding(3) var tex_c: texture_2d<f32>;
// Translucent walls in front of everything (fluid pass only): premultiplied colour, coverage in alpha.
@group(0) @binding(4) var tex_d: texture_2d<f32>;

fn with_walls(c: vec3<f32>, px: vec2<i32>) -> vec3<f32> {
    let w = textureLoad(tex_d, px, 0);
    return c * (1.0 - w.a) + w.rgb;
}

fn load_depth(t: texture_2d<f32>, q: vec2<i32>) -> f32 {
    let size = vec2<i32>(textureDimensions(t));
    if (q.x < 0 || q.y < 0 || q.x >= size.x || q.y >= size.y) {
        return 0.0;
    }
    return textureLoad(t, q, 0).r;
}

// View-space normal of the depth image at `px`: per axis the one-sided difference with the smaller depth
// step (so a silhouette does not tilt the normal), pointing towards the eye.
fn normal_from_depth(t: texture_2d<f32>, px: vec2<i32>, z: f32) -> vec3<f32> {
    let p = view_position(vec2<f32>(px), z);
    let zr = load_depth(t, px + vec2<i32>(1, 0));
    let zl = load_depth(t, px - vec2<i32>(1, 0));
    let zu = load_depth(t, px - vec2<i32>(0, 1));
    let zd = load_depth(t, px + vec2<i32>(0, 1));
    var dx = vec3<f32>(0.0);
    let has_r = zr > 0.0;
    let has_l = zl > 0.0;
    if (has_r && (!has_l || abs(zr - z) <= abs(z - zl))) {
        dx = view_position(vec2<f32>(px + vec2<i32>(1, 0)), zr) - p;
    } else if (has_l) {
        dx = p - view_position(vec2<f32>(px - vec2<i32>(1, 0)), zl);
    }
    var dy = vec3<f32>(0.0);
    let has_u = zu > 0.0;
    let has_d = zd > 0.0;
    if (has_u && (!has_d || abs(zu - z) <= abs(z - zd))) {
        dy = view_position(vec2<f32>(px - vec2<i32>(0, 1)), zu) - p;
    } else if (has_d) {
        dy = p - view_position(vec2<f32>(px + vec2<i32>(0, 1)), zd);
    }
    let v = normalize(-p);
    if (dot(dx, dx) == 0.0 || dot(dy, dy) == 0.0) {
        return v;
    }
    var n = normalize(cross(dx, dy));
    if (dot(n, v) < 0.0) {
        n = -n;
    }
    return n;
}

// Deformable bodies: tex_a = smoothed front depth, tex_b = body colour. Opaque, written into the scene.
@fragment
fn fs_deformable(in: FullscreenOut) -> @location(0) vec4<f32> {
    let px = vec2<i32>(in.clip.xy);
    let z = textureLoad(tex_a, px, 0).r;
    if (z <= 0.0) {
        discard;
    }
    let n = normal_from_depth(tex_a, px, z);
    let mode = output_mode();
    if (mode == OUTPUT_NORMALS) {
        return vec4<f32>(srgb_to_linear(encode_normal(n)), 1.0);
    }
    let albedo = textureLoad(tex_b, px, 0).rgb;
    let p = view_position(vec2<f32>(px), z);
    return vec4<f32>(shade_opaque(albedo, n, p), 1.0);
}

// Fluid: tex_a = scene colour (opaque + deformable), tex_b = smoothed fluid front depth,
// tex_c = thickness at half resolution (rgb optical depth, a length).
@fragment
fn fs_fluid(in: FullscreenOut) -> @location(0) vec4<f32> {
    // Into the window's region (output_map: image pixels per output pixel), or into the image-sized
    // output (output_map.z = 1) that `fs_upscale` then copies into the region.
    let map = select(g.output_map.xy, vec2<f32>(1.0), g.output_map.z > 0.5);
    let px = min(vec2<i32>(in.clip.xy * map), vec2<i32>(textureDimensions(tex_a)) - vec2<i32>(1));
    let scene = textureLoad(tex_a, px, 0).rgb;
    let z = textureLoad(tex_b, px, 0).r;
    let mode = output_mode();
    if (z <= 0.0) {
        if (mode == OUTPUT_DEPTH || mode == OUTPUT_THICKNESS) {
            return final_color(vec3<f32>(0.0));
        }
        if (mode == OUTPUT_NORMALS) {
            return final_color(scene);
        }
        return final_color(with_walls(scene, px));
    }
    let n = normal_from_depth(tex_b, px, z);
    if (mode == OUTPUT_NORMALS) {
        return final_color(srgb_to_linear(encode_normal(n)));
    }
    let thick = textureLoad(tex_c, px / 2, 0);
    if (mode == OUTPUT_DEPTH) {
        let d = clamp((z - g.proj_params.z) / (g.proj_params.w - g.proj_params.z), 0.0, 1.0);
        return final_color(vec3<f32>(d));
    }
    if (mode == OUTPUT_THICKNESS) {
        return final_color(vec3<f32>(clamp(thick.a / (4.0 * g.fluid.x), 0.0, 1.0)));
    }
    let p = view_position(vec2<f32>(px), z);
    let v = normalize(-p);
    let length_in_fluid = max(thick.a, 0.0);
    let optical = max(thick.rgb, vec3<f32>(0.0));
    // Beer-Lambert: what passes through the fluid.
    let transmit = exp(-optical);
    // The fluid's own colour, recovered from the optical depth (exact for a single fluid), scatters some
    // light back, so thick fluid shows its colour instead of turning black.
    var albedo = vec3<f32>(0.5);
    if (length_in_fluid > 1e-6) {
        albedo = exp(-optical * (g.fluid.x / length_in_fluid));
    }
    let l = normalize(g.light_view.xyz);
    let lit = 0.35 + 0.65 * max(dot(n, l), 0.0);
    let scatter = albedo * (vec3<f32>(1.0) - transmit) * lit * 0.6;
    // Refraction: look up the scene behind through an offset along the surface normal, growing with the
    // length of fluid the ray passes through.
    let size = vec2<i32>(textureDimensions(tex_a));
    let bend = g.fluid.y * clamp(length_in_fluid / g.fluid.x, 0.0, 1.0);
    var q = clamp(px + vec2<i32>(vec2<f32>(n.x, -n.y) * bend), vec2<i32>(0), size - vec2<i32>(1));
    // Only what lies behind the fluid can be seen through it: an offset that leaves the fluid's
    // silhouette would fetch an object beside or in front of it (a tank wall's rim), which shows up as
    // bright streaks along the edges. There the unbent pixel is used.
    if (textureLoad(tex_b, q, 0).r <= 0.0) {
        q = px;
    }
    let behind = textureLoad(tex_a, q, 0).rgb;
    let refracted = behind * transmit + scatter;
    // Fresnel (Schlick) mix with the reflected sky, plus a specular highlight.
    let f0 = g.fluid.z;
    let cos_v = clamp(dot(n, v), 0.0, 1.0);
    let fresnel = f0 + (1.0 - f0) * pow(1.0 - cos_v, 5.0);
    let r = reflect(-v, n);
    let reflected = sky(world_dir(r));
    let h = normalize(l + v);
    let spec = pow(max(dot(n, h), 0.0), 200.0) * 0.9;
    let color = mix(refracted, reflected, fresnel) + vec3<f32>(spec);
    return final_color(with_walls(color, px));
}

// The composited image (tex_a, image-sized) into a larger region of the window, nearest pixel: the same
// image pixel for each output pixel as `fs_fluid` drawing the region itself, at one texel fetch a pixel
// instead of the composite's work at the region's resolution.
@fragment
fn fs_upscale(in: FullscreenOut) -> @location(0) vec4<f32> {
    let px = min(vec2<i32>(in.clip.xy * g.output_map.xy), vec2<i32>(textureDimensions(tex_a)) - vec2<i32>(1));
    return textureLoad(tex_a, px, 0);
}
