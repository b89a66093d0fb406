//! The `[haptics]` table: every key, the defaults, and errors at the right line and field.

use std::path::PathBuf;

use glam::{DQuat, DVec3};

use tactus_haptics::HapticConfig;

use crate::parse;
use crate::test_support::{check, ok};

const BODIES: &str = r#"[world]
spacing = 0.02

[[body]]
name = "water"
state = "fluid"
shape = { type = "box", size = [0.4, 0.2, 0.4] }
material = { density = 1000.0 }

[[body]]
name = "probe"
state = "rigid"
shape = { type = "sphere", radius = 0.05 }
position = [0.0, 0.5, 0.0]
material = { density = 500 }
"#;

fn with(haptics: &str) -> String {
    format!("{BODIES}\n{haptics}")
}

/// Line of the haptics text's `n`-th line (1-based) in the whole file.
fn line(n: usize) -> usize {
    BODIES.lines().count() + 1 + n
}

#[test]
fn no_haptics_table_means_none() {
    assert_eq!(ok(BODIES).haptics, None);
}

#[test]
fn defaults() {
    let h = ok(&with("[haptics]\nproxy = \"probe\"\n")).haptics.unwrap();
    assert_eq!(h, HapticConfig::new("probe"));
    assert_eq!(h.rate_hz, 1000.0);
    assert_eq!(h.safety.watchdog_s, 0.05);
    assert!(h.gravity_compensation && h.passivity_controller);
    assert!(h.keyframes.is_empty());
}

#[test]
fn all_keys() {
    let src = with(
        r#"[haptics]
proxy = "probe"
rate_hz = 2000
watchdog_ms = 30
soft_start_ms = 100
passivity_controller = false
gravity_compensation = false
workspace = { scale = 2.5, offset = [0.0, 0.4, 0.0] }
limits = { max_force = 8, max_torque = 0.3, max_stiffness = 1500, max_force_rate = 1000, max_torque_rate = 50 }
coupling = { stiffness = 900, damping = 12, angular_stiffness = 1.5, angular_damping = 0.02 }

[[haptics.keyframe]]
time = 0.0
position = [0.0, 0.5, 0.0]

[[haptics.keyframe]]
time = 1.5
position = [0.1, 0.4, 0.0]
rotation = [0, 90, 0]
"#,
    );
    let h = ok(&src).haptics.unwrap();
    assert_eq!(h.rate_hz, 2000.0);
    assert_eq!(h.safety.watchdog_s, 30.0 * 1e-3);
    assert_eq!(h.safety.ramp_s, 100.0 * 1e-3);
    assert!(!h.passivity_controller && !h.gravity_compensation);
    assert_eq!(h.workspace_scale, 2.5);
    assert_eq!(h.workspace_offset, Some(DVec3::new(0.0, 0.4, 0.0)));
    let l = h.limits;
    assert_eq!((l.max_force, l.max_torque, l.max_stiffness), (Some(8.0), Some(0.3), Some(1500.0)));
    assert_eq!((l.max_force_rate, l.max_torque_rate), (Some(1000.0), Some(50.0)));
    let g = h.gains;
    assert_eq!((g.k_t, g.b_t, g.k_r, g.b_r), (Some(900.0), Some(12.0), Some(1.5), Some(0.02)));
    assert_eq!(h.keyframes.len(), 2);
    assert_eq!(h.keyframes[1].time, 1.5);
    assert_eq!(h.keyframes[1].position, DVec3::new(0.1, 0.4, 0.0));
    assert!(h.keyframes[1].orientation.dot(DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2)).abs() > 1.0 - 1e-12);
    assert_eq!(h.keyframes[0].orientation, DQuat::IDENTITY);
}

#[test]
fn trajectory_from_csv() {
    let dir = std::env::temp_dir().join(format!("tactus-scene-traj-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("path.csv"), "time,x,y,z,rx,ry,rz\n0,0,0.5,0,0,0,0\n1,0.1,0.5,0,0,0,30\n").unwrap();
    std::fs::write(dir.join("bad.csv"), "0,0,0.5,0,0,0,0\n0,0,0.5,0,0,0,0\n").unwrap();
    let scene_path: PathBuf = dir.join("scene.toml");
    let src = with("[haptics]\nproxy = \"probe\"\ntrajectory = \"path.csv\"\n");
    let h = parse(&src, &scene_path).unwrap().haptics.unwrap();
    assert_eq!(h.keyframes.len(), 2);
    assert_eq!((h.keyframes[1].time, h.keyframes[1].position), (1.0, DVec3::new(0.1, 0.5, 0.0)));
    assert!(h.keyframes[1].orientation.dot(DQuat::from_rotation_z(30f64.to_radians())).abs() > 1.0 - 1e-12);
    let e = parse(&with("[haptics]\nproxy = \"probe\"\ntrajectory = \"bad.csv\"\n"), &scene_path).unwrap_err();
    assert_eq!(e.field, "haptics.trajectory");
    assert!(e.message.contains("line 2") && e.message.contains("increase"), "{e}");
    let e = parse(&with("[haptics]\nproxy = \"probe\"\ntrajectory = \"missing.csv\"\n"), &scene_path).unwrap_err();
    assert!(e.message.contains("cannot read"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn errors_point_at_the_value() {
    check(&with("[haptics]\n"), line(1), "haptics.proxy", "missing key `proxy`");
    check(&with("[haptics]\nproxy = \"prob\"\n"), line(2), "haptics.proxy", "did you mean \"probe\"");
    check(&with("[haptics]\nproxy = \"water\"\n"), line(2), "haptics.proxy", "must be a rigid body, but body \"water\" is fluid");
    check(&with("[haptics]\nproxy = \"probe\"\nrate_hs = 1000\n"), line(3), "haptics.rate_hs", "did you mean `rate_hz`");
    check(&with("[haptics]\nproxy = \"probe\"\nrate_hz = 5\n"), line(3), "haptics.rate_hz", "[10, 100000]");
    check(&with("[haptics]\nproxy = \"probe\"\nwatchdog_ms = 0\n"), line(3), "haptics.watchdog_ms", "positive");
    check(&with("[haptics]\nproxy = \"probe\"\npassivity_controller = 1\n"), line(3), "haptics.passivity_controller", "true or false");
    check(&with("[haptics]\nproxy = \"probe\"\nlimits = { max_force = -1 }\n"), line(3), "haptics.limits.max_force", "positive");
    check(&with("[haptics]\nproxy = \"probe\"\nlimits = { force = 1 }\n"), line(3), "haptics.limits.force", "unknown key");
    check(&with("[haptics]\nproxy = \"probe\"\ncoupling = { stiffness = nan }\n"), line(3), "haptics.coupling.stiffness", "finite");
    check(&with("[haptics]\nproxy = \"probe\"\nworkspace = { scale = 0 }\n"), line(3), "haptics.workspace.scale", "positive");
    check(&with("[haptics]\nproxy = \"probe\"\nworkspace = { offset = [0, 1] }\n"), line(3), "haptics.workspace.offset", "exactly 3");
    let keys = "[haptics]\nproxy = \"probe\"\n\n[[haptics.keyframe]]\ntime = 1.0\nposition = [0, 0, 0]\n\n[[haptics.keyframe]]\ntime = 0.5\nposition = [0, 0, 0]\n";
    check(&with(keys), line(9), "haptics.keyframe[1].time", "must increase");
    check(&with("[haptics]\nproxy = \"probe\"\n\n[[haptics.keyframe]]\ntime = 0\n"), line(4), "haptics.keyframe[0].position", "missing key `position`");
    check(&with("[haptics]\nproxy = \"probe\"\n\n[[haptics.keyframe]]\ntime = 0\nposition = [0, 0, 0]\nangle = 3\n"), line(7), "haptics.keyframe[0].angle", "unknown key");
    let both = "[haptics]\nproxy = \"probe\"\ntrajectory = \"x.csv\"\n\n[[haptics.keyframe]]\ntime = 0\nposition = [0, 0, 0]\n";
    check(&with(both), line(3), "haptics.trajectory", "not both");
    check(&format!("haptics = 3\n{BODIES}"), 1, "haptics", "expected a table");
}
