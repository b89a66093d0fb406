// Separable bilateral filter of a linear depth image (section 4.2: the front surface smoothed in screen
// space). The spatial kernel is a Gaussian whose radius is a fixed world-space length projected to pixels
// (clamped); the range kernel is a Gaussian in depth difference, so silhouettes and depth jumps between
// separate surfaces stay sharp. Pixels without a surface (depth 0) stay empty and are ignored.

struct FilterParams {
    // step in pixels: (1, 0) horizontal, (0, 1) vertical
    direction: vec2<i32>,
    _pad: vec2<i32>,
};

@group(0) @binding(1) var<uniform> fp: FilterParams;
@group(0) @binding(2) var src: texture_2d<f32>;

@fragment
fn fs_bilateral(in: FullscreenOut) -> @location(0) f32 {
    let px = vec2<i32>(in.clip.xy);
    let z = textureLoad(src, px, 0).r;
    if (z <= 0.0) {
        return 0.0;
    }
    let size = vec2<i32>(textureDimensions(src));
    // world radius -> pixels at this depth: r_px = r_world * proj11 * (height / 2) / z
    let r_px = min(g.splat.y * g.proj_params.y * 0.5 * g.viewport.y / z, g.splat.w);
    let n = i32(ceil(r_px));
    if (n < 1) {
        return z;
    }
    let sigma = max(r_px * 0.5, 0.5);
    let inv_2s2 = 1.0 / (2.0 * sigma * sigma);
    let inv_falloff = 1.0 / g.splat.z;
    // The range weight measures depth against the surface's local slope along this direction (central
    // difference over half the radius), so surfaces seen at a grazing angle are smoothed too; a slope
    // steeper than a face at ~80 degrees to the view is a depth jump.
    let k = max(n / 2, 1);
    let z_plus = textureLoad(src, clamp(px + fp.direction * k, vec2<i32>(0), size - vec2<i32>(1)), 0).r;
    let z_minus = textureLoad(src, clamp(px - fp.direction * k, vec2<i32>(0), size - vec2<i32>(1)), 0).r;
    var slope = 0.0;
    if (z_plus > 0.0 && z_minus > 0.0) {
        slope = (z_plus - z_minus) / f32(2 * k);
        let world_per_px = 2.0 * z / (g.proj_params.y * g.viewport.y);
        // Only surfaces turned more than ~45-60 degrees from the view need it (blended in between, so
        // there is no seam); elsewhere the plain difference keeps silhouettes free of rims.
        let steepness = abs(slope) / world_per_px;
        if (steepness > 5.7) {
            slope = 0.0;
        } else {
            slope = slope * smoothstep(1.0, 1.8, steepness);
        }
    }
    var sum = 0.0;
    var wsum = 0.0;
    for (var i = -n; i <= n; i = i + 1) {
        let q = clamp(px + fp.direction * i, vec2<i32>(0), size - vec2<i32>(1));
        let zq = textureLoad(src, q, 0).r;
        if (zq <= 0.0) {
            continue;
        }
        let fi = f32(i);
        let dz = (zq - z - slope * fi) * inv_falloff;
        let w = exp(-fi * fi * inv_2s2 - dz * dz);
        sum = sum + (zq - slope * fi) * w;
        wsum = wsum + w;
    }
    // Neighbours' depths are taken back along the slope to this pixel, so a one-sided window (at a
    // silhouette) does not bias a sloped surface.
    return sum / wsum;
}
