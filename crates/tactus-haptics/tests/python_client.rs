//! The Python reference client (tools/udp_device.py) against the UDP device: the datagrams agree on
//! both sides. Skipped, with a message, when python3 is not installed.

use glam::DVec3;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use tactus_haptics::udp::{UdpConfig, UdpDevice};
use tactus_haptics::{Device, Wrench};

#[test]
fn reference_client_plays_a_device() {
    if !Command::new("python3").arg("--version").output().is_ok_and(|o| o.status.success()) {
        eprintln!("SKIPPED: python3 not found; the reference client test needs it");
        return;
    }
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tools/udp_device.py");
    let mut dev = UdpDevice::open(UdpConfig::new("127.0.0.1:0".parse().unwrap(), None)).unwrap();
    let addr = dev.local_addr();
    let child = Command::new("python3")
        .args([script, "--engine", &addr.to_string(), "--duration", "1.0", "--rate", "500", "--origin", "0.01,0.02,0.03"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let wrench = Wrench { force: DVec3::new(0.5, -1.0, 0.25), torque: DVec3::new(0.0, 0.01, 0.0) };
    let t0 = Instant::now();
    let mut states = 0;
    let mut first = None;
    while t0.elapsed() < Duration::from_millis(1500) {
        if let Ok(s) = dev.read(0.0) {
            states += 1;
            first.get_or_insert(s);
            dev.write(&wrench).unwrap();
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "client failed: {}", String::from_utf8_lossy(&out.stderr));
    let stats: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    println!("client: {stats}; device: {:?}", dev.udp_counters());
    let first = first.expect("the client's measured datagrams arrive");
    assert!((first.pose.position - DVec3::new(0.01, 0.02, 0.03)).length() < 0.01, "{}", first.pose.position);
    assert!(states > 10);
    let c = dev.udp_counters();
    assert!(c.accepted > 10 && c.malformed == 0 && c.foreign == 0);
    assert!(stats["replies"].as_u64().unwrap() > 10, "{stats}");
    assert_eq!(stats["dropped"].as_u64().unwrap(), 0);
    let f: Vec<f64> = stats["last_force"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(f, vec![0.5, -1.0, 0.25], "the client decodes servo_cf");
    let t: Vec<f64> = stats["last_torque"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(t, vec![0.0, 0.01, 0.0]);
}

/// End to end through the network: the reference client is the device of a real-time session; its
/// scripted push moves the proxy, and the session's statistics carry the UDP counters.
#[test]
fn reference_client_drives_a_realtime_session() {
    if !Command::new("python3").arg("--version").output().is_ok_and(|o| o.status.success()) {
        eprintln!("SKIPPED: python3 not found; the reference client test needs it");
        return;
    }
    use tactus_core::*;
    let probe = BodyDesc {
        name: "probe".into(),
        state: MatterState::Rigid,
        shape: Shape::Sphere { radius: 0.04 },
        fill: FillDesc::default(),
        position: glam::Vec3::new(0.0, 0.3, 0.0),
        rotation: glam::Quat::IDENTITY,
        velocity: glam::Vec3::ZERO,
        angular_velocity: glam::Vec3::ZERO,
        material: MaterialDesc::default(),
        color: [0.5; 3],
        probe: false,
    };
    let world = WorldDesc { spacing: 0.02, domain_min: glam::Vec3::splat(-1.0), domain_max: glam::Vec3::splat(1.0), ..Default::default() };
    let (model, mut state) = build(&SceneDesc { world, bodies: vec![probe] }).unwrap();
    let y0 = state.rigids[0].position.y;
    let dev = UdpDevice::open(UdpConfig::new("127.0.0.1:0".parse().unwrap(), None)).unwrap();
    let addr = dev.local_addr();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tools/udp_device.py");
    let child = Command::new("python3")
        .args([script, "--engine", &addr.to_string(), "--duration", "1.2", "--motion", "push"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut cfg = tactus_haptics::HapticConfig::new("probe");
    cfg.safety.ramp_s = 0.05;
    let mut session = tactus_haptics::HapticSession::new(&model, &state, &cfg, Box::new(dev), tactus_haptics::Mode::RealTime).unwrap();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(1000) {
        session.step(&model, &mut state).unwrap();
        session.pace(state.time);
    }
    let report = session.finish();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "client failed: {}", String::from_utf8_lossy(&out.stderr));
    let y = state.rigids[0].position.y;
    let c = &report.stats.device_counters;
    println!("proxy moved {:.4} m; {:?}; {}", y - y0, c, String::from_utf8_lossy(&out.stdout).trim());
    assert!(y < y0 - 0.01, "the client's push moves the proxy down: {y0} -> {y}");
    assert!(c["udp_accepted"] > 100, "{c:?}");
    assert_eq!(c["udp_malformed"], 0);
}
