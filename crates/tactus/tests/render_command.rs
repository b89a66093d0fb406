//! `tactus render` end to end: a small scene simulated and rendered headless (needs a Vulkan driver; on a
//! machine without a GPU, Mesa's lavapipe from `mesa-vulkan-drivers`).

mod common;
use common::{tactus, temp_dir};

use tactus::render_cmd::{render_scene, RenderStyle};

const SCENE: &str = r#"
[world]
spacing = 0.02
duration = 1.0
domain = { min = [-1.0, -0.5, -1.0], max = [1.0, 1.5, 1.0] }

[[body]]
name = "ground"
state = "static"
shape = { type = "box", size = [0.4, 0.04, 0.4] }
position = [0.0, -0.02, 0.0]
color = [0.6, 0.6, 0.6]
material = { density = 1000.0 }

[[body]]
name = "water"
state = "fluid"
shape = { type = "box", size = [0.12, 0.12, 0.12] }
position = [0.0, 0.08, 0.0]
color = [0.2, 0.4, 0.9]
material = { density = 1000.0, viscosity = 0.05 }
"#;

#[test]
fn render_writes_numbered_frames_and_a_preview() {
    let dir = temp_dir("frames");
    let scene = dir.join("drop.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let out = dir.join("out");
    let report = match render_scene(&scene, &out, Some(0.1), 30.0, (96, 64), None, &RenderStyle::default()) {
        Ok(r) => r,
        Err(e) => panic!("render failed: {e}\n(without a GPU: apt-get install -y mesa-vulkan-drivers)"),
    };
    // t = 0, 1/30, 2/30, 3/30.
    assert_eq!(report.frames, 4, "{report:?}");
    for k in 0..4 {
        let path = out.join(format!("frame_{k:05}.png"));
        let img = image::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgba8();
        assert_eq!(img.dimensions(), (96, 64));
        // The default camera frames the scene: its centre pixel shows the water, blue.
        let c = img.get_pixel(48, 32).0;
        assert!(c[2] as i32 > c[0] as i32 + 30, "frame {k}: centre pixel {c:?} should be water-blue");
        // and a corner is background.
        assert_eq!(img.get_pixel(0, 0).0, img.get_pixel(95, 0).0, "frame {k}: top corners should both be background");
    }
    assert!(!out.join("frame_00004.png").exists());
    let preview = report.preview.expect("a preview");
    assert!(preview.starts_with(&out));
    let bytes = std::fs::read(&preview).unwrap();
    match preview.extension().and_then(|e| e.to_str()) {
        Some("gif") => {
            use image::AnimationDecoder;
            let decoder = image::codecs::gif::GifDecoder::new(std::io::Cursor::new(&bytes)).unwrap();
            let frames = decoder.into_frames().collect_frames().unwrap();
            assert_eq!(frames.len(), 4, "one preview frame per rendered frame");
            assert_eq!(frames[0].buffer().dimensions(), (96, 64));
            let c = frames[0].buffer().get_pixel(48, 32).0;
            assert!(c[2] as i32 > c[0] as i32 + 30, "preview centre {c:?} should be water-blue");
        }
        Some("mp4") => assert_eq!(&bytes[4..8], b"ftyp"),
        other => panic!("unexpected preview {other:?}"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn render_rejects_a_bad_camera_and_fps() {
    let dir = temp_dir("errors");
    let scene = dir.join("drop.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let e = render_scene(&scene, &dir.join("a"), Some(0.0), 30.0, (32, 32), Some("1,2,3"), &RenderStyle::default()).unwrap_err();
    assert!(e.contains("6 or 7"), "{e}");
    let e = render_scene(&scene, &dir.join("b"), Some(0.0), 0.0, (32, 32), None, &RenderStyle::default()).unwrap_err();
    assert!(e.contains("--fps"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_render_subcommand_writes_frames() {
    let dir = temp_dir("cli");
    let scene = dir.join("drop.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let out = dir.join("out");
    let result = tactus()
        .arg("render")
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .args(["--duration", "0.04", "--fps", "50", "--size", "48x32"])
        .output()
        .unwrap();
    assert!(result.status.success(), "tactus render failed: {}", String::from_utf8_lossy(&result.stderr));
    for k in 0..3 {
        let img = image::open(out.join(format!("frame_{k:05}.png"))).unwrap();
        assert_eq!((img.width(), img.height()), (48, 32));
    }
    assert!(String::from_utf8_lossy(&result.stderr).contains("rendered 3 frames"));
    let bad = tactus()
        .args(["render", "x.toml", "--out", "o", "--size", "12"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("WIDTHxHEIGHT"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Pixels that are not the background colour (the top-left corner's).
fn silhouette(img: &image::RgbaImage) -> Vec<bool> {
    let bg = img.get_pixel(0, 0).0;
    img.pixels().map(|p| (0..3).any(|c| (p.0[c] as i32 - bg[c] as i32).abs() > 2)).collect()
}

fn iou(a: &[bool], b: &[bool]) -> f64 {
    let inter = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let union = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    inter as f64 / union.max(1) as f64
}

/// Width and height of the bounding box of a silhouette.
fn extent(mask: &[bool], width: u32) -> (u32, u32) {
    let (mut x0, mut x1, mut y0, mut y1) = (u32::MAX, 0, u32::MAX, 0);
    for (i, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        let (x, y) = (i as u32 % width, i as u32 / width);
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    (x1.saturating_sub(x0) + 1, y1.saturating_sub(y0) + 1)
}

#[test]
fn a_rigid_body_is_drawn_from_its_shape_and_follows_a_quarter_turn() {
    // A bar spinning about z at pi rad/s, no gravity: a quarter turn in 0.5 s.
    let scene_text = r#"
[world]
gravity = [0.0, 0.0, 0.0]
spacing = 0.02
duration = 0.5
domain = { min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }

[[body]]
name = "bar"
state = "rigid"
shape = { type = "box", size = [0.4, 0.08, 0.08] }
position = [0.0, 0.0, 0.0]
angular_velocity = [0.0, 0.0, 3.14159265]
color = [0.85, 0.7, 0.2]
material = { density = 1000.0 }
"#;
    let dir = temp_dir("rigid-turn");
    let scene = dir.join("bar.toml");
    std::fs::write(&scene, scene_text).unwrap();
    let camera = Some("0,0,1.6,0,0,0,40");
    let size = (128, 128);
    let mut frames = Vec::new();
    for particles in [false, true] {
        let out = dir.join(if particles { "particles" } else { "surface" });
        let style = RenderStyle { particles, ..RenderStyle::default() };
        let report = render_scene(&scene, &out, Some(0.5), 2.0, size, camera, &style).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(report.frames, 2);
        let load = |k: usize| image::open(out.join(format!("frame_{k:05}.png"))).unwrap().to_rgba8();
        frames.push([silhouette(&load(0)), silhouette(&load(1))]);
    }
    let [surface, particles] = [&frames[0], &frames[1]];
    let (w0, h0) = extent(&surface[0], size.0);
    let (w1, h1) = extent(&surface[1], size.0);
    eprintln!("bar before the turn {w0} x {h0} px, after {w1} x {h1} px");
    assert!(w0 > 3 * h0, "at rest the bar lies along x: {w0} x {h0}");
    assert!(h1 > 3 * w1, "after a quarter turn about z it stands along y: {w1} x {h1}");
    for k in 0..2 {
        let score = iou(&surface[k], &particles[k]);
        eprintln!("frame {k}: IoU of the drawn shape and the particles {score:.3}");
        assert!(score > 0.85, "frame {k}: the shape should cover what the particles cover (IoU {score:.3})");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_default_view_of_a_closed_tank_shows_the_fluid_inside() {
    use tactus_render::WallMode;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/dam-break.toml");
    let scene = tactus_scene::load(&path).unwrap();
    let (model, state) = scene.build().unwrap();
    let dir = temp_dir("closed-tank");
    let size = (192, 108);
    let mut covered = Vec::new();
    for walls in [WallMode::Solid, WallMode::Translucent] {
        let out = dir.join(walls.name());
        let style = RenderStyle { walls, ..RenderStyle::default() };
        render_scene(&path, &out, Some(0.0), 30.0, size, None, &style).unwrap_or_else(|e| panic!("{e}"));
        let img = image::open(out.join("frame_00000.png")).unwrap().to_rgba8();
        // The water's projected region: the pixels its particle centres fall in, with the camera the
        // command chose (the same default framing).
        let cut = walls != WallMode::Solid;
        let see_through = |b: usize| cut && tactus::render_cmd::is_wall(&scene.desc, &model, b);
        let cam = tactus::render_cmd::scene_camera(&model, &state, size.0 as f32 / size.1 as f32, None, &see_through).unwrap();
        let view_proj = cam.projection(size.0 as f32 / size.1 as f32) * cam.view();
        let mut region = vec![false; (size.0 * size.1) as usize];
        for (p, &b) in state.position.iter().zip(model.particles().body) {
            if model.bodies()[b as usize].state != tactus_core::MatterState::Fluid {
                continue;
            }
            let c = view_proj * p.extend(1.0);
            let (x, y) = ((c.x / c.w + 1.0) * 0.5 * size.0 as f32, (1.0 - c.y / c.w) * 0.5 * size.1 as f32);
            if x >= 0.0 && y >= 0.0 && (x as u32) < size.0 && (y as u32) < size.1 {
                region[(y as u32 * size.0 + x as u32) as usize] = true;
            }
        }
        let total = region.iter().filter(|r| **r).count();
        let water = region
            .iter()
            .zip(img.pixels())
            .filter(|(r, p)| **r && p.0[2] as i32 > p.0[0] as i32 + 25 && p.0[2] > p.0[1])
            .count();
        let fraction = water as f64 / total.max(1) as f64;
        eprintln!("closed tank, walls {}: water shows in {water} of the {total} pixels of its region ({fraction:.3})", walls.name());
        assert!(total > 800, "the water should take a good part of the view ({total} px)");
        covered.push(fraction);
    }
    assert!(covered[0] < 0.5, "with solid walls the lid and the front wall hide the water ({:.3})", covered[0]);
    // Measured on lavapipe: 0.972 (the rest are highlights, white rather than blue); 0 with solid walls.
    assert!(covered[1] >= 0.95, "through the cut-away walls the water covers its region ({:.3})", covered[1]);
    let _ = std::fs::remove_dir_all(&dir);
}
