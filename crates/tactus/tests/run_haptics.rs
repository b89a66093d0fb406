//! `tactus run` with haptics: the simulated user by default when the scene has `[haptics]`, other
//! devices with `--device`; haptics.csv and summary.json's `haptics` say what the loop did.

mod common;
use common::{summary, tactus, temp_dir};
use std::path::{Path, PathBuf};

const SCENE: &str = r#"
[world]
spacing = 0.025
duration = 0.5
domain = { min = [-1, -0.5, -1], max = [1, 1.5, 1] }

[output]
frame_interval = 0
probes = ["probe"]

[[body]]
name = "ground"
state = "static"
shape = { type = "box", size = [0.4, 0.075, 0.4] }
position = [0, -0.0375, 0]
material = { density = 1000 }

[[body]]
name = "probe"
state = "rigid"
shape = { type = "sphere", radius = 0.05 }
position = [0, 0.1, 0]
material = { density = 1000 }

[haptics]
proxy = "probe"

[[haptics.keyframe]]
time = 0.0
position = [0, 0.1, 0]

[[haptics.keyframe]]
time = 0.3
position = [0, 0.03, 0]
"#;

fn scene(dir: &Path, text: &str) -> PathBuf {
    common::write(dir, "probe.toml", text)
}

#[test]
fn scene_with_haptics_runs_the_simulated_user() {
    let dir = temp_dir("sim");
    let out = dir.join("out");
    let r = tactus().args(["run", scene(&dir, SCENE).to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]).output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(stdout.contains("haptics: device sim"), "{stdout}");
    let s = summary(&out);
    let h = &s["haptics"];
    assert_eq!(h["device"], "sim");
    assert_eq!(h["mode"], "lockstep");
    assert_eq!(h["proxy"], "probe");
    let ticks = h["ticks"].as_u64().unwrap();
    assert!((490..=510).contains(&ticks), "{ticks} ticks for 0.5 s at 1 kHz");
    assert_eq!(h["watchdog_trips"], 0);
    let max_force = h["max_force_sent_n"].as_f64().unwrap();
    assert!(max_force > 0.5 && max_force <= h["limits"]["max_force"].as_f64().unwrap());
    let csv = std::fs::read_to_string(out.join("haptics.csv")).unwrap();
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().starts_with("time,device_x"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len() as u64, ticks);
    assert!(rows.iter().all(|r| r.len() == 23 && r.iter().all(|x| x.is_finite())));
    // Pressed into the ground: the user feels it push up at the end.
    assert!(rows.last().unwrap()[16] > 0.5, "force_y at the end: {}", rows.last().unwrap()[16]);
}

#[test]
fn a_missing_vendor_library_is_a_clear_error() {
    let dir = temp_dir("dhd");
    let out = dir.join("out");
    let r = tactus()
        .env("TACTUS_DHD_LIBRARY", "/nonexistent/libdhd.so")
        .args(["run", scene(&dir, SCENE).to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--device", "dhd"])
        .output()
        .unwrap();
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("libdhd") && err.contains("/nonexistent/libdhd.so"), "{err}");
}

#[test]
fn an_unknown_device_is_rejected() {
    let dir = temp_dir("bad");
    let r = tactus().args(["run", scene(&dir, SCENE).to_str().unwrap(), "--out", dir.join("out").to_str().unwrap(), "--quiet", "--device", "phantom"]).output().unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("unknown device"));
}
