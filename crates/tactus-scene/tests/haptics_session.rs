//! A scene file's `[haptics]` table, read into tactus-haptics' configuration, drives a session with
//! the simulated user: keyframes in the world take the proxy there, and the report carries the
//! statistics. (Here rather than in tactus-haptics: the scene crate depends on the haptics crate, not
//! the other way round.)

use tactus_haptics::{setup, DeviceSpec};

#[test]
fn scene_table_drives_the_proxy() {
    let src = r#"[world]
spacing = 0.02
domain = { min = [-1, -1, -1], max = [1, 1, 1] }

[[body]]
name = "probe"
state = "rigid"
shape = { type = "sphere", radius = 0.04 }
position = [0.0, 0.3, 0.0]
material = { density = 1000 }

[haptics]
proxy = "probe"
coupling = { stiffness = 1500 }

[[haptics.keyframe]]
time = 0.0
position = [0.0, 0.3, 0.0]

[[haptics.keyframe]]
time = 0.3
position = [0.05, 0.3, 0.0]
"#;
    let scene = tactus_scene::parse(src, std::path::Path::new("test.toml")).unwrap();
    let (model, mut state) = scene.build().unwrap();
    let spec = DeviceSpec::parse("sim").unwrap();
    let mut session = setup::open(&model, &state, scene.haptics.as_ref(), &spec).unwrap();
    assert_eq!(session.gains().k_t, 1500.0);
    let steps = (0.8 / model.solver().dt as f64).round() as u64;
    for _ in 0..steps {
        session.step(&model, &mut state).unwrap_or_else(|e| panic!("{e}"));
    }
    let x = state.rigids[0].position.x;
    assert!((x - 0.05).abs() < 0.005, "the proxy follows the keyframes to x = 0.05, at {x}");
    let report = session.finish();
    assert_eq!(report.stats.mode, "lockstep");
    assert_eq!(report.stats.proxy, "probe");
    assert!((report.stats.achieved_rate_hz - 1000.0).abs() < 1.0);
    assert_eq!(report.stats.deadline_misses, 0);
    assert_eq!(report.log.len() as u64, report.stats.ticks);
    // Every wrench sent within the device limits; the coupling stays passive.
    let l = report.stats.limits.unwrap();
    for r in &report.log {
        assert!(r.wrench.force.length() <= l.max_force * (1.0 + 1e-12), "force {} at t = {}", r.wrench.force, r.time);
        assert!(r.wrench.torque.length() <= l.max_torque * (1.0 + 1e-12), "torque {} at t = {}", r.wrench.torque, r.time);
    }
    assert!(report.stats.passivity_energy_min_j >= -1e-9, "passivity energy went to {} J", report.stats.passivity_energy_min_j);
}
