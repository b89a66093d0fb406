//! `tactus render` end to end: a small scene simulated and rendered headless (needs a Vulkan driver; on a
//! machine without a GPU, Mesa's lavapipe from `mesa-vulkan-drivers`).

mod common;
use common::{tactus, temp_dir};

use tactus::render_cmd::render_scene;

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
    let report = match render_scene(&scene, &out, Some(0.1), 30.0, (96, 64), None) {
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
    let e = render_scene(&scene, &dir.join("a"), Some(0.0), 30.0, (32, 32), Some("1,2,3")).unwrap_err();
    assert!(e.contains("6 or 7"), "{e}");
    let e = render_scene(&scene, &dir.join("b"), Some(0.0), 0.0, (32, 32), None).unwrap_err();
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
