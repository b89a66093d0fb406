//! `tactus run --backend gpu --device sim:realtime` goes through the driver's pipelined path (issue 14
//! §3, docs/gpu.md "Haptics with a GPU simulation"), on lavapipe in CI: the run ends at its end step,
//! every wrench sent is finite and within the device's limits, forces.csv has one row per state the
//! host received, and summary.json records the age of the proxy state the haptic loop was given. A CPU
//! run of the same scene and device steps synchronously and has no such record.

mod common;
use common::{summary, tactus, temp_dir};

/// A rigid probe pressed onto a static slab, 0.1 s (about 100 steps at the scene's largest stable dt; a few hundred particles).
const SCENE: &str = r#"
[world]
spacing = 0.025
duration = 0.1
domain = { min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }

[output]
frame_interval = 0
probes = ["probe"]

[[body]]
name = "ground"
state = "static"
shape = { type = "box", size = [0.2, 0.05, 0.2] }
position = [0, -0.025, 0]
material = { density = 1000 }

[[body]]
name = "probe"
state = "rigid"
shape = { type = "sphere", radius = 0.04 }
position = [0, 0.06, 0]
material = { density = 1000 }

[haptics]
proxy = "probe"

[[haptics.keyframe]]
time = 0.0
position = [0, 0.06, 0]

[[haptics.keyframe]]
time = 0.08
position = [0, 0.02, 0]
"#;

/// `tactus run` of SCENE with `backend` and the real-time simulated user: the output folder.
fn run(backend: &str) -> std::path::PathBuf {
    let dir = temp_dir(&format!("gpu-realtime-{backend}"));
    let scene = common::write(&dir, "probe.toml", SCENE);
    let out = dir.join("out");
    let r = tactus()
        .args(["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--device", "sim:realtime", "--backend", backend])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&r.stdout);
    println!("{backend}: {stdout}");
    assert!(r.status.success(), "{backend}: {}\n{stdout}", String::from_utf8_lossy(&r.stderr));
    if backend == "gpu" {
        assert!(stdout.contains("pipelined GPU steps:"), "{stdout}");
    } else {
        assert!(!stdout.contains("pipelined"), "{stdout}");
    }
    out
}

/// The steps of 0.1 s at the run's dt (`schedule::step_count`).
fn steps(s: &serde_json::Value) -> u64 {
    (0.1 / s["dt_s"].as_f64().unwrap()).round() as u64
}

/// forces.csv: (time, force_y) of each row.
fn forces(out: &std::path::Path) -> Vec<(f64, f64)> {
    let csv = std::fs::read_to_string(out.join("forces.csv")).unwrap();
    csv.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!((f.len(), f[0]), (11, "probe"), "{l}");
            let x: Vec<f64> = f[1..].iter().map(|v| v.parse().unwrap()).collect();
            assert!(x.iter().all(|v| v.is_finite()), "{l}");
            (x[0], x[2])
        })
        .collect()
}

#[test]
fn a_gpu_run_with_a_real_time_device_goes_through_the_pipeline() {
    if tactus_gpu::adapters().is_empty() {
        println!("SKIPPED: no GPU adapter at all (install mesa-vulkan-drivers for lavapipe)");
        return;
    }
    let out = run("gpu");
    let s = summary(&out);
    let n = steps(&s);
    assert_eq!((s["status"].as_str(), s["steps"].as_u64()), (Some("ok"), Some(n)), "{s}");
    // summary.json names the backend and the adapter that ran: one of those wgpu lists here, as
    // `NAME (API)` (the name `tactus devices` prints).
    assert_eq!(s["backend"]["kind"], "gpu", "{s}");
    let adapter = s["backend"]["adapter"].as_str().unwrap_or_else(|| panic!("no adapter named: {s}"));
    assert!(tactus_gpu::adapters().iter().any(|a| adapter == format!("{} ({})", a.name, a.backend)), "{adapter} is not an adapter here");
    // The wrenches sent: finite, within the force and torque limits.
    let h = &s["haptics"];
    assert_eq!(h["mode"], "realtime", "{h}");
    assert_eq!(h["nonfinite_wrenches"], 0, "{h}");
    let (max_force, max_torque) = (h["limits"]["max_force"].as_f64().unwrap(), h["limits"]["max_torque"].as_f64().unwrap());
    assert!(h["max_force_sent_n"].as_f64().unwrap() <= max_force * (1.0 + 1e-9), "{h}");
    let csv = std::fs::read_to_string(out.join("haptics.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv.lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert!(!rows.is_empty());
    for r in &rows {
        assert!(r.len() == 23 && r.iter().all(|x| x.is_finite()), "{r:?}");
        let norm = |i: usize| (r[i] * r[i] + r[i + 1] * r[i + 1] + r[i + 2] * r[i + 2]).sqrt();
        assert!(norm(15) <= max_force * (1.0 + 1e-9) && norm(18) <= max_torque * (1.0 + 1e-9), "{r:?}");
    }
    // The age record: the proxy is a rigid body, so at most one submission of at most 8 steps is in
    // flight, and every publication had one (the state back is at least a step behind).
    let age = &s["readback_age_steps"];
    let (mean, max, publications, k) =
        (age["mean"].as_f64().unwrap(), age["max"].as_u64().unwrap(), age["publications"].as_u64().unwrap(), age["mean_steps_per_submission"].as_f64().unwrap());
    assert!((1.0..=8.0).contains(&mean) && (1..=8).contains(&max) && mean <= max as f64, "{age}");
    assert!((1.0..=8.0).contains(&k) && publications >= n / 8 && publications <= n, "{age}");
    assert!(((publications as f64) * k - n as f64).abs() < 1e-6, "the submissions took the {n} steps: {age}");
    assert!(s["readback_latency_ms"]["mean"].as_f64().unwrap() > 0.0, "{s}");
    // forces.csv: one row per state the host received, from t = 0 to the end step's (settled) state,
    // in order; fewer than one per step when the pacing put several steps in a submission.
    let f = forces(&out);
    assert!(f.len() >= 2 && f.len() as u64 <= n + 1, "{} rows", f.len());
    assert!(f.windows(2).all(|w| w[1].0 > w[0].0), "times increase");
    assert_eq!(f[0].0, 0.0);
    assert!((f.last().unwrap().0 - s["simulated_time_s"].as_f64().unwrap()).abs() < 1e-9, "the last row is the end step's: {:?}", f.last());
    assert!(f.len() as u64 <= publications + 1, "{} rows, {publications} publications", f.len());
}

#[test]
fn a_cpu_run_with_a_real_time_device_has_no_age_record() {
    let out = run("cpu");
    let s = summary(&out);
    let n = steps(&s);
    assert_eq!((s["status"].as_str(), s["steps"].as_u64()), (Some("ok"), Some(n)), "{s}");
    assert_eq!((s["backend"]["kind"].as_str(), s["backend"]["adapter"].is_null()), (Some("cpu"), true), "{s}");
    assert!(s.get("readback_age_steps").is_none() && s.get("readback_latency_ms").is_none(), "{s}");
    // Synchronous: one forces.csv row per step, from t = 0.
    assert_eq!(forces(&out).len() as u64, n + 1);
}

/// The viewer's simulation thread on the GPU with the real-time simulated user (the pipelined path, one
/// step per submission): it steps, its haptic loop ticks, the proxy stays finite; paused, the world
/// stays at one step (the steps in flight settled), and a Step command moves it by exactly one.
#[test]
fn the_gpu_viewer_with_a_real_time_device_steps_pauses_and_steps_once() {
    use std::time::{Duration, Instant};
    use tactus::view::session::{spawn, Command, ProxyDriver};
    if tactus_gpu::adapters().is_empty() {
        println!("SKIPPED: no GPU adapter at all (install mesa-vulkan-drivers for lavapipe)");
        return;
    }
    // The backend of this process (the other tests here run `tactus` in child processes).
    tactus::driver::BackendChoice::Gpu.choose();
    let dir = temp_dir("gpu-realtime-view");
    let scene = tactus_scene::load(&common::write(&dir, "probe.toml", SCENE)).unwrap();
    let h = spawn(scene, ProxyDriver::Device(tactus_haptics::DeviceSpec::Sim { realtime: true }), None, false).unwrap();
    let wait = |what: &str, ok: &dyn Fn(&tactus::view::session::Snapshot) -> bool| {
        let start = Instant::now();
        loop {
            let s = h.snapshot.lock().unwrap().clone();
            assert!(s.error.is_none(), "{:?}", s.error);
            if ok(&s) {
                return s;
            }
            assert!(start.elapsed() < Duration::from_secs(30), "timed out waiting for {what}: step {}", s.step);
            std::thread::sleep(Duration::from_millis(5));
        }
    };
    let s = wait("30 steps", &|s| s.step >= 30 && s.haptic_ticks > 0);
    let p = s.proxy.expect("the device drives the proxy");
    assert!(p.pose.position.is_finite() && p.felt.force.is_finite() && p.felt.torque.is_finite(), "{p:?}");
    h.send(Command::Pause(true));
    let paused = wait("the pause", &|s| s.paused);
    std::thread::sleep(Duration::from_millis(200));
    let held = wait("a published snapshot", &|s| s.serial > paused.serial);
    assert_eq!(held.step, h.snapshot.lock().unwrap().step, "paused, nothing moves");
    h.send(Command::Step);
    let one = wait("one step", &|s| s.step > held.step);
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!((one.step, h.snapshot.lock().unwrap().step), (held.step + 1, held.step + 1), "one step per Step command");
    let totals = h.stop();
    assert!(totals.steps > held.step && totals.haptic_ticks > 0, "{totals:?}");
}
