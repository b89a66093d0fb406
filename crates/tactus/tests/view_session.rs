//! The simulation thread of `tactus view`, without a window: commands act on the world, the mouse's
//! pseudo-device moves the proxy through the virtual coupling, and a window that holds the snapshot
//! (a slow frame) does not stop the simulation.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use glam::DVec3;
use tactus::view::session::{spawn, Command, ProxyDriver, SimHandle, Snapshot};
use tactus_haptics::{PointerTarget, Pose};

fn scene(name: &str) -> tactus_scene::Scene {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes").join(name);
    tactus_scene::load(&p).unwrap()
}

fn snapshot(h: &SimHandle) -> Snapshot {
    h.snapshot.lock().unwrap().clone()
}

/// Waits (up to a minute of wall time) for a snapshot that satisfies `ok`.
fn wait_for(h: &SimHandle, what: &str, ok: impl Fn(&Snapshot) -> bool) -> Snapshot {
    let start = Instant::now();
    loop {
        let s = snapshot(h);
        if ok(&s) {
            return s;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "timed out waiting for {what}; last: t = {} s, step {}, error {:?}", s.time, s.step, s.error);
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn pause_step_reset_and_materials_obey_the_window() {
    let h = spawn(scene("haptic-probe.toml"), ProxyDriver::None, None, true).unwrap();
    let s0 = snapshot(&h);
    assert!(s0.paused && s0.step == 0 && s0.generation == 0);
    assert_eq!(s0.positions.len(), s0.counts.iter().sum::<usize>());
    assert!(s0.proxy.is_none() && s0.device.is_none(), "no driver, no haptics");
    // Paused: nothing moves until a single step is asked for.
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(snapshot(&h).step, 0);
    h.send(Command::Step);
    let s1 = wait_for(&h, "one step", |s| s.step == 1);
    assert!((s1.time - s1.dt).abs() < 1e-12);
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(snapshot(&h).step, 1, "one step per Step command");
    // Run, then reset: a new world at t = 0.
    h.send(Command::Pause(false));
    wait_for(&h, "running", |s| s.step > 20 && !s.paused);
    h.send(Command::Pause(true));
    h.send(Command::Reset);
    let r = wait_for(&h, "the reset", |s| s.generation == 1);
    assert_eq!((r.step, r.time), (0, 0.0));
    // Materials: a stable change is applied, an unstable one refused with the limit named.
    let jelly = r.materials.iter().position(|m| m.name == "jelly").unwrap();
    let m = r.materials[jelly].clone();
    assert!(m.young_modulus * 1.5 < m.max_young_modulus, "{m:?}");
    h.send(Command::SetYoungModulus { body: jelly, young_modulus: m.young_modulus * 1.5 });
    h.send(Command::SetViscosity { body: jelly, viscosity: 1.5 });
    h.send(Command::Step);
    let s = wait_for(&h, "the new materials", |s| s.materials[jelly].viscosity == 1.5);
    assert_eq!(s.materials[jelly].young_modulus, m.young_modulus * 1.5);
    assert!(s.refused.is_none());
    h.send(Command::SetYoungModulus { body: jelly, young_modulus: m.max_young_modulus * 2.0 });
    h.send(Command::Step);
    let s = wait_for(&h, "the refusal", |s| s.refused.is_some());
    assert!(s.refused.as_deref().unwrap().contains("needs dt"), "{:?}", s.refused);
    assert_eq!(s.materials[jelly].young_modulus, m.young_modulus * 1.5, "a refused value changes nothing");
    // Reset restores the scene file's materials.
    h.send(Command::Reset);
    let s = wait_for(&h, "the second reset", |s| s.generation == 2);
    assert_eq!(s.materials[jelly].young_modulus, m.young_modulus);
    let t = h.stop();
    assert_eq!(t.resets, 2);
}

#[test]
fn the_mouse_pseudo_device_drives_the_proxy_through_the_coupling() {
    let target = PointerTarget::new(Pose::IDENTITY);
    let h = spawn(scene("haptic-probe.toml"), ProxyDriver::Pointer(target.clone()), None, false).unwrap();
    // The session starts with the target on the proxy: no force at rest.
    let start = target.get();
    let s = snapshot(&h);
    let p0 = s.proxy.expect("the scene's [haptics] proxy").pose.position;
    assert!((start.position - p0).length() < 1e-9, "target starts on the proxy");
    assert_eq!(s.device.as_deref(), Some("mouse"));
    // Hold still for a while: gravity is compensated, the proxy stays.
    let s = wait_for(&h, "0.3 s simulated", |s| s.time > 0.3);
    let p = s.proxy.unwrap();
    assert!((p.pose.position - p0).length() < 2e-3, "the held proxy drifted to {}", p.pose.position);
    // Drag 4 cm sideways: the proxy follows the handle and ends near the target.
    let goal = Pose { position: p0 + DVec3::new(0.04, 0.0, 0.0), orientation: start.orientation };
    target.set(goal);
    let t0 = s.time;
    let s = wait_for(&h, "1 s after the drag", |s| s.time > t0 + 1.0);
    let p = s.proxy.unwrap();
    assert!((p.device_pose.position - goal.position).length() < 1e-3, "handle at {}", p.device_pose.position);
    assert!((p.pose.position - goal.position).length() < 5e-3, "proxy at {}, target {}", p.pose.position, goal.position);
    // The user felt the drag: the plotted force has an x component against the motion.
    let fx_min = s.history.iter().map(|w| w.force.x).fold(f32::MAX, f32::min);
    assert!(fx_min < -0.01, "the felt force pulls back against the drag (min fx {fx_min})");
    assert!(s.history.iter().all(|w| w.force.is_finite() && w.force.length() <= 12.0 + 1e-3), "within the device's 12 N");
    assert!(s.haptic_ticks > 0);
    let dt = s.dt;
    let t = h.stop();
    assert!(t.steps > 0 && t.haptic_ticks > 0, "{t:?}");
    // The totals of the exit line: the simulated time is the steps' (no reset here), the steps took part
    // of the running wall time, and the paced viewer never runs ahead of the wall clock.
    assert!((t.simulated_s - t.steps as f64 * dt).abs() < 1e-6 * t.simulated_s, "{t:?}");
    assert!(t.simulated_s > 1.3 && t.running_s > 0.0 && t.stepping_s > 0.0 && t.stepping_s <= t.running_s, "{t:?}");
    assert!(t.real_time_factor() <= 1.0 + 0.01, "paced: {t:?}");
    assert!(t.capacity() >= t.real_time_factor(), "{t:?}");
    if cfg!(target_os = "linux") {
        // The simulation pool's CPU time, counted in 10 ms ticks: at most its threads' wall time. The
        // mouse leaves the simulation every core (a device would take one for its haptic thread).
        assert_eq!(t.sim_threads, rayon::current_num_threads(), "{t:?}");
        let cpu = t.sim_cpu_s.expect("/proc/self/task/*/stat");
        assert!(cpu > 0.0 && cpu <= t.sim_threads as f64 * (t.running_s + 0.02), "{t:?}");
    }
}

#[test]
fn a_window_holding_the_snapshot_does_not_stop_the_simulation() {
    let h = spawn(scene("haptic-probe.toml"), ProxyDriver::None, None, false).unwrap();
    wait_for(&h, "running", |s| s.step > 10);
    let before;
    {
        // A slow frame: the window keeps the snapshot locked for half a second.
        let guard = h.snapshot.lock().unwrap();
        before = guard.step;
        std::thread::sleep(Duration::from_millis(500));
        drop(guard);
    }
    let after = wait_for(&h, "a publication after the lock", |s| s.step != before);
    // The steps were taken while the snapshot was locked (the thread only try-locks to publish), not
    // after it: the first publication after the lock already holds many of them.
    assert!(after.step > before + 50, "{before} -> {}", after.step);
    drop(h);
}

#[test]
fn a_device_drives_the_proxy_instead_of_the_mouse() {
    // `--device sim:realtime`: the simulated user follows the scene's keyframes on the wall clock,
    // lowering the probe from y = 0.2 towards 0.12 m by t = 0.5 s. The keyframes that lift it again
    // (from 1.1 s on) are dropped: on a loaded machine the simulation may reach 0.6 s of simulated
    // time after the wall clock has passed them.
    let mut sc = scene("haptic-probe.toml");
    let keyframes = &mut sc.haptics.as_mut().unwrap().keyframes;
    keyframes.retain(|k| k.time <= 0.8);
    assert!(keyframes.len() >= 2, "the lowering keyframes are kept");
    let spec = tactus_haptics::DeviceSpec::parse("sim:realtime").unwrap();
    let h = spawn(sc, ProxyDriver::Device(spec), None, false).unwrap();
    let s = wait_for(&h, "0.6 s simulated", |s| s.time > 0.6);
    assert_eq!(s.device.as_deref(), Some("sim"));
    let p = s.proxy.unwrap();
    assert!(p.pose.position.y < 0.16, "the device lowered the probe: y = {}", p.pose.position.y);
    assert!((p.pose.position.x).abs() < 0.01 && p.pose.position.z.abs() < 0.01);
    // A device's haptic thread keeps a core of its own: the simulation's pool has one thread fewer.
    let t = h.stop();
    assert_eq!(t.sim_threads, rayon::current_num_threads().saturating_sub(1).max(1), "{t:?}");
}

#[test]
fn the_published_particles_are_the_world_after_the_steps_taken() {
    // After the first publication the snapshot copies only the moving bodies' particles (static ones
    // never move): after 30 single steps it must still hold, bit for bit, the particles a driver of its
    // own reaches in 30 steps, static and moving alike.
    use tactus::driver::{make_backend, BackendChoice, Driver, DriverOptions};
    let h = spawn(scene("haptic-probe.toml"), ProxyDriver::None, None, true).unwrap();
    for n in 1..=30 {
        h.send(Command::Step);
        wait_for(&h, "a step", |s| s.step == n);
    }
    let s = snapshot(&h);
    let (model, state) = scene("haptic-probe.toml").build().unwrap();
    let mut d = Driver::new(make_backend(model, state, BackendChoice::Cpu).unwrap(), DriverOptions { no_pacing: true, ..Default::default() });
    d.start(&mut []).unwrap();
    for _ in 0..30 {
        d.advance(&mut []).unwrap();
    }
    let [fluid, deformable, rigid, fixed] = s.counts;
    assert!(fixed > 0 && fluid + deformable + rigid > 0, "{:?}", s.counts);
    assert_eq!(s.step, d.state().step);
    let moved = s.positions.iter().zip(&scene("haptic-probe.toml").build().unwrap().1.position).filter(|(a, b)| a != b).count();
    assert!(moved > 0, "the world moved in 30 steps");
    assert!(s.positions == d.state().position, "the snapshot's positions are the world's");
    assert!(s.rotations == d.state().rotation, "the snapshot's rotations are the world's");
}
