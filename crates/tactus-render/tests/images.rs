//! Picture tests: render synthetic particle sets headless and check the images themselves.
//! Frames are also written to `<target>/tmp/render-tests/*.png` for a person to look at.

mod common;

use common::*;
use glam::Vec3;
use tactus_render::{wgpu, BodyKind, RenderOutput};

/// A fluid block 0.4 x 0.3 x 0.2 m centred on x = 0, z = 0, standing on y = 0.
fn fluid_block(scene: &mut Scene, body: u32) {
    block(Vec3::new(-0.2, 0.0, -0.1), Vec3::new(0.2, 0.3, 0.1), body, 0.15, 7, scene);
}

#[test]
fn fluid_block_covers_its_screen_region_and_background_stays_background() {
    let mut r = renderer();
    let mut scene = Scene::default();
    fluid_block(&mut scene, 0);
    let bodies = table(&[(WATER, BodyKind::Fluid)]);
    let cam = front_camera();
    let pixels = r.render(&scene.particles(), &bodies, &cam).unwrap();
    save("fluid_block", &pixels);
    let img = Image { pixels: &pixels };
    assert_eq!(pixels.len(), (WIDTH * HEIGHT * 4) as usize);

    let bg = background_bytes(r.settings.background);
    // Outermost particle centres lie half a spacing inside the box; the drawn spheres reach beyond them.
    let radius = SPACING * 0.5 * r.settings.splat_scale - SPACING * 0.5;
    // Front face (z = 0.1 + radius) as it projects; the back face projects inside it.
    let (x0, y0) = project(&cam, Vec3::new(-0.2 - radius, 0.3 + radius, 0.1 + radius));
    let (x1, y1) = project(&cam, Vec3::new(0.2 + radius, 0.0 - radius, 0.1 + radius));
    let (mut inside, mut covered, mut stray) = (0, 0, 0);
    for y in 0..HEIGHT {
        for x in 0..WIDTH {
            let (fx, fy) = (x as f32 + 0.5, y as f32 + 0.5);
            let px = img.at(x, y);
            let fluid = !is_background(px, bg);
            if fx > x0 + 2.0 && fx < x1 - 2.0 && fy > y0 + 2.0 && fy < y1 - 2.0 {
                inside += 1;
                covered += fluid as u32;
            } else if fx < x0 - 2.0 || fx > x1 + 2.0 || fy < y0 - 2.0 || fy > y1 + 2.0 {
                stray += fluid as u32;
            }
        }
    }
    assert!(inside > 5000, "the block should span a good part of the image ({inside} px)");
    assert_eq!(covered, inside, "every pixel inside the block's outline shows fluid");
    assert_eq!(stray, 0, "{stray} pixels outside the block's outline are not background");
    // The fluid is blue-tinted water, not the background grey.
    let c = img.at(WIDTH / 2, ((y0 + y1) * 0.5) as u32);
    assert!(c[2] as i32 > c[0] as i32 + 40, "block centre {c:?} should be blue");
}

/// Mean squared deviation of the decoded normals from their mean over the block's inner front face.
fn normal_variance(pixels: &[u8], cam: &tactus_render::Camera) -> f64 {
    let img = Image { pixels };
    let (x0, y0) = project(cam, Vec3::new(-0.15, 0.25, 0.1));
    let (x1, y1) = project(cam, Vec3::new(0.15, 0.05, 0.1));
    let mut normals = Vec::new();
    for y in y0 as u32..y1 as u32 {
        for x in x0 as u32..x1 as u32 {
            let p = img.at(x, y);
            let n = Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) / 255.0 * 2.0 - Vec3::ONE;
            normals.push(n.as_dvec3());
        }
    }
    assert!(normals.len() > 2000, "sample region too small: {}", normals.len());
    let mean = normals.iter().copied().sum::<glam::DVec3>() / normals.len() as f64;
    normals.iter().map(|n| (*n - mean).length_squared()).sum::<f64>() / normals.len() as f64
}

#[test]
fn bilateral_filter_makes_the_fluid_surface_smooth() {
    let mut r = renderer();
    let mut scene = Scene::default();
    fluid_block(&mut scene, 0);
    let bodies = table(&[(WATER, BodyKind::Fluid)]);
    let cam = front_camera();
    r.settings.output = RenderOutput::Normals;
    r.settings.filter_iterations = 0;
    let raw = r.render(&scene.particles(), &bodies, &cam).unwrap();
    save("fluid_normals_raw", &raw);
    r.settings.filter_iterations = 2;
    let smooth = r.render(&scene.particles(), &bodies, &cam).unwrap();
    save("fluid_normals_smooth", &smooth);
    let (v_raw, v_smooth) = (normal_variance(&raw, &cam), normal_variance(&smooth, &cam));
    eprintln!("normal variance: raw {v_raw:.4}, smoothed {v_smooth:.4}");
    assert!(v_raw > 0.05, "raw sphere splats should be bumpy (variance {v_raw})");
    assert!(v_smooth < 0.25 * v_raw, "smoothed variance {v_smooth} should be well below raw {v_raw}");
    // The flat front face faces the camera: mean normal close to +z (encoded blue).
    let img = Image { pixels: &smooth };
    let (cx, cy) = project(&cam, Vec3::new(0.0, 0.15, 0.1));
    let p = img.at(cx as u32, cy as u32);
    assert!(p[2] > 220, "smoothed normal at the face centre {p:?} should point at the camera");
}

#[test]
fn rigid_sphere_in_front_of_fluid_occludes_it_and_one_behind_is_hidden() {
    let mut r = renderer();
    let bodies = table(&[(WATER, BodyKind::Fluid), (RED, BodyKind::Opaque)]);
    let cam = front_camera();
    let mut fluid_only = Scene::default();
    fluid_block(&mut fluid_only, 0);
    let reference = r.render(&fluid_only.particles(), &bodies, &cam).unwrap();

    let sphere_r = 0.06;
    let check = |name: &str, z: f32| {
        let mut scene = fluid_only.clone();
        let center = Vec3::new(0.0, 0.15, z);
        ball(center, sphere_r, 1, &mut scene);
        (name.to_string(), center, scene)
    };
    let (name, center, scene) = check("sphere_in_front", 0.25);
    let front = r.render(&scene.particles(), &bodies, &cam).unwrap();
    save(&name, &front);
    let (cx, cy) = project(&cam, center);
    let (ex, _) = project(&cam, center + Vec3::new(sphere_r * 0.7, 0.0, 0.0));
    let disc = (ex - cx) as i32;
    let img = Image { pixels: &front };
    for (dx, dy) in [(0, 0), (disc, 0), (-disc, 0), (0, disc), (0, -disc)] {
        let p = img.at((cx as i32 + dx) as u32, (cy as i32 + dy) as u32);
        assert!(
            p[0] as i32 > p[2] as i32 + 40 && p[0] as i32 > p[1] as i32 + 40,
            "sphere in front: pixel ({dx},{dy}) from its centre is {p:?}, not red"
        );
    }

    let (name, center, scene) = check("sphere_behind", -0.25);
    let behind = r.render(&scene.particles(), &bodies, &cam).unwrap();
    save(&name, &behind);
    let (cx, cy) = project(&cam, center);
    let (ex, _) = project(&cam, center + Vec3::new(sphere_r, 0.0, 0.0));
    let disc = (ex - cx).ceil() as i32 + 2;
    let (a, b) = (Image { pixels: &behind }, Image { pixels: &reference });
    let (mut sum, mut max, mut n) = (0i64, 0i32, 0i64);
    for dy in -disc..=disc {
        for dx in -disc..=disc {
            let (x, y) = ((cx as i32 + dx) as u32, (cy as i32 + dy) as u32);
            let (p, q) = (a.at(x, y), b.at(x, y));
            assert!(p[0] < p[2], "sphere behind the fluid shows through red at ({x},{y}): {p:?}");
            for c in 0..3 {
                let d = (p[c] as i32 - q[c] as i32).abs();
                sum += d as i64;
                max = max.max(d);
                n += 1;
            }
        }
    }
    let mean = sum as f64 / n as f64;
    eprintln!("sphere behind: mean difference {mean:.2}, max {max}");
    assert!(mean < 2.0, "sphere behind the fluid changes the picture by {mean:.2} per channel on average");
}

#[test]
fn deformable_body_is_opaque_and_smoothed() {
    let mut r = renderer();
    let bodies = table(&[(GREEN, BodyKind::Deformable), (RED, BodyKind::Opaque)]);
    let cam = front_camera();
    let mut slab = Scene::default();
    block(Vec3::new(-0.2, 0.0, -0.04), Vec3::new(0.2, 0.3, 0.04), 0, 0.15, 3, &mut slab);
    let alone = r.render(&slab.particles(), &bodies, &cam).unwrap();
    save("deformable_slab", &alone);
    let mut with_sphere = slab.clone();
    let center = Vec3::new(0.0, 0.15, -0.2);
    ball(center, 0.06, 1, &mut with_sphere);
    let hidden = r.render(&with_sphere.particles(), &bodies, &cam).unwrap();
    save("deformable_slab_sphere_behind", &hidden);

    // Behind an opaque deformable body, a sphere changes no pixel of the body.
    let (x0, y0) = project(&cam, Vec3::new(-0.19, 0.29, 0.05));
    let (x1, y1) = project(&cam, Vec3::new(0.19, 0.01, 0.05));
    let (a, b) = (Image { pixels: &alone }, Image { pixels: &hidden });
    let bg = background_bytes(r.settings.background);
    for y in y0 as u32 + 1..y1 as u32 {
        for x in x0 as u32 + 1..x1 as u32 {
            let p = a.at(x, y);
            assert_eq!(p, b.at(x, y), "pixel ({x},{y}) changes with a sphere behind the deformable slab");
            assert!(!is_background(p, bg), "pixel ({x},{y}) of the slab shows background");
            assert!(p[1] as i32 > p[0] as i32 + 30, "slab pixel ({x},{y}) {p:?} should be green");
        }
    }
    // The same slab in front of the sphere hides it; the sphere in front hides the slab.
    let mut sphere_front = slab.clone();
    ball(Vec3::new(0.0, 0.15, 0.2), 0.06, 1, &mut sphere_front);
    let front = r.render(&sphere_front.particles(), &bodies, &cam).unwrap();
    save("deformable_slab_sphere_front", &front);
    let (cx, cy) = project(&cam, Vec3::new(0.0, 0.15, 0.2));
    let p = Image { pixels: &front }.at(cx as u32, cy as u32);
    assert!(p[0] as i32 > p[1] as i32 + 40, "sphere in front of the slab: {p:?} should be red");

    // Smoothing: the deformable surface normals vary far less than the raw splats'.
    r.settings.output = RenderOutput::Normals;
    r.settings.filter_iterations = 0;
    let raw = r.render(&slab.particles(), &bodies, &cam).unwrap();
    r.settings.filter_iterations = 2;
    let smooth = r.render(&slab.particles(), &bodies, &cam).unwrap();
    let (v_raw, v_smooth) = (normal_variance_in(&raw, x0, y0, x1, y1), normal_variance_in(&smooth, x0, y0, x1, y1));
    eprintln!("deformable normal variance: raw {v_raw:.4}, smoothed {v_smooth:.4}");
    assert!(v_smooth < 0.25 * v_raw, "deformable: smoothed {v_smooth} vs raw {v_raw}");
}

fn normal_variance_in(pixels: &[u8], x0: f32, y0: f32, x1: f32, y1: f32) -> f64 {
    let img = Image { pixels };
    let mut normals = Vec::new();
    for y in y0 as u32 + 4..y1 as u32 - 4 {
        for x in x0 as u32 + 4..x1 as u32 - 4 {
            let p = img.at(x, y);
            normals.push((glam::DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) / 255.0) * 2.0 - glam::DVec3::ONE);
        }
    }
    let mean = normals.iter().copied().sum::<glam::DVec3>() / normals.len() as f64;
    normals.iter().map(|n| (*n - mean).length_squared()).sum::<f64>() / normals.len() as f64
}

#[test]
fn bad_input_is_an_error_not_a_frame() {
    use tactus_render::{RenderError, RenderParticles, Renderer};
    let mut r = renderer();
    let bodies = table(&[(WATER, BodyKind::Fluid)]);
    let cam = front_camera();
    let positions = [Vec3::ZERO, Vec3::X * 0.1];
    let err = r.render(&RenderParticles { positions: &positions, body: &[0] }, &bodies, &cam).unwrap_err();
    assert!(matches!(&err, RenderError::InvalidInput(m) if m.contains("2 positions but 1")), "{err}");
    let err = r.render(&RenderParticles { positions: &positions, body: &[0, 3] }, &bodies, &cam).unwrap_err();
    assert!(matches!(&err, RenderError::InvalidInput(m) if m.contains("body 3")), "{err}");
    let bad_cam = tactus_render::Camera { target: cam.eye, ..cam };
    let err = r.render(&RenderParticles { positions: &positions, body: &[0, 0] }, &bodies, &bad_cam).unwrap_err();
    assert!(matches!(err, RenderError::InvalidInput(_)), "{err}");
    assert!(matches!(Renderer::new_headless(0, 10), Err(RenderError::InvalidInput(_))));
    // After errors the renderer still draws; after a frame with fluid, an empty particle set is plain
    // background (nothing of the last frame stays).
    let mut scene = Scene::default();
    fluid_block(&mut scene, 0);
    r.render(&scene.particles(), &bodies, &cam).unwrap();
    let empty = r.render(&RenderParticles { positions: &[], body: &[] }, &bodies, &cam).unwrap();
    let bg = background_bytes(r.settings.background);
    assert!(empty.chunks(4).all(|p| is_background([p[0], p[1], p[2], p[3]], bg)));
    // Resizing gives frames of the new size.
    r.resize(64, 48).unwrap();
    assert_eq!(r.render(&RenderParticles { positions: &[], body: &[] }, &bodies, &cam).unwrap().len(), 64 * 48 * 4);
}

#[test]
fn refraction_shows_only_what_lies_behind_the_fluid() {
    // A white sphere beside a ball of fluid (1 cm from it at its equator, not behind it): the fluid's
    // pixels must look the same with and without it. The fluid's normals tilt towards its silhouette,
    // so a refraction lookup that left the silhouette would pull the sphere's white into the fluid.
    let mut r = renderer();
    // A strong refraction (80 pixels at 720 rows) makes a stray lookup easy to see.
    r.settings.refraction_pixels = 80.0;
    let white = [1.0, 1.0, 1.0];
    let bodies = table(&[(WATER, BodyKind::Fluid), (white, BodyKind::Opaque)]);
    let cam = front_camera();
    let mut alone = Scene::default();
    let fluid_center = Vec3::new(0.0, 0.15, 0.0);
    ball(fluid_center, 0.12, 0, &mut alone);
    let reference = r.render(&alone.particles(), &bodies, &cam).unwrap();
    let mut scene = alone.clone();
    let center = fluid_center + Vec3::new(0.12 + 0.06 + 0.04, 0.0, 0.0);
    ball(center, 0.06, 1, &mut scene);
    let with = r.render(&scene.particles(), &bodies, &cam).unwrap();
    save("fluid_beside_white_sphere", &with);
    save("fluid_ball", &reference);
    let bg = background_bytes(r.settings.background);
    let (a, b) = (Image { pixels: &with }, Image { pixels: &reference });
    // The sphere's outline on screen, with a margin of two pixels for its antialiased edge.
    let (cx, cy) = project(&cam, center);
    let (ex, _) = project(&cam, center + Vec3::new(0.06 + SPACING * 0.75, 0.0, 0.0));
    let disc = ex - cx + 2.0;
    let (mut compared, mut worst) = (0, 0i32);
    for y in 0..HEIGHT {
        for x in 0..WIDTH {
            let (fx, fy) = (x as f32 + 0.5, y as f32 + 0.5);
            if ((fx - cx).powi(2) + (fy - cy).powi(2)).sqrt() < disc || is_background(b.at(x, y), bg) {
                continue;
            }
            let (p, q) = (a.at(x, y), b.at(x, y));
            compared += 1;
            worst = worst.max((0..3).map(|c| (p[c] as i32 - q[c] as i32).abs()).max().unwrap());
        }
    }
    assert!(compared > 2000, "{compared} fluid pixels compared");
    assert!(worst <= 8, "the sphere beside the fluid changes a fluid pixel by {worst}");
}

#[test]
fn a_region_twice_the_image_shows_each_image_pixel_as_a_2x2_block() {
    // The viewer's render scale: the image (WIDTH x HEIGHT) drawn into the top-left region of a target
    // twice its size each way, nearest pixel (composited at the image's resolution, then copied up).
    let mut r = renderer();
    let mut scene = Scene::default();
    fluid_block(&mut scene, 0);
    ball(Vec3::new(0.25, 0.1, 0.15), 0.08, 1, &mut scene);
    let bodies = table(&[(WATER, BodyKind::Fluid), ([0.8, 0.3, 0.3], BodyKind::Opaque)]);
    let cam = front_camera();
    let image = r.render(&scene.particles(), &bodies, &cam).unwrap();
    let (w2, h2) = (2 * WIDTH + 6, 2 * HEIGHT + 4);
    let target = r.device().create_texture(&wgpu::TextureDescriptor {
        label: Some("target"),
        size: wgpu::Extent3d { width: w2, height: h2, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: r.output_format(),
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    let view = target.create_view(&wgpu::TextureViewDescriptor::default());
    let frame = tactus_render::Frame::new(scene.particles(), &[]);
    r.render_frame_into(&view, (2 * WIDTH, 2 * HEIGHT), &frame, &bodies, &cam).unwrap();
    let rb = tactus_render::Readback::new(r.device(), w2, h2);
    let mut encoder = r.device().create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
    rb.encode_copy(&mut encoder, &target);
    r.queue().submit([encoder.finish()]);
    let up = rb.read(r.device(), r.output_format()).unwrap();
    let img = Image { pixels: &image };
    let at = |x: u32, y: u32| -> [u8; 4] {
        let i = ((y * w2 + x) * 4) as usize;
        [up[i], up[i + 1], up[i + 2], up[i + 3]]
    };
    let (mut differ, mut fluid) = (0, 0);
    for y in 0..2 * HEIGHT {
        for x in 0..2 * WIDTH {
            differ += (at(x, y) != img.at(x / 2, y / 2)) as u32;
        }
    }
    for y in 0..HEIGHT {
        for x in 0..WIDTH {
            fluid += (img.at(x, y)[2] as i32 > img.at(x, y)[0] as i32 + 40) as u32;
        }
    }
    assert!(fluid > 2000, "the image shows the water: {fluid} pixels");
    assert_eq!(differ, 0, "{differ} pixels of the region are not their image pixel");
    // Outside the region the target was cleared and is not drawn on.
    assert_eq!(at(w2 - 1, h2 - 1)[..3], [0, 0, 0]);
}
