//! `tactus render --backend gpu` draws from the GPU backend's particle buffers (issue 14 §2): the frame
//! drawn from the device (the jelly's surface skinned there too) equals the frame of the synced host state
//! of the same step, and drawing reads back nothing, also for a jelly that can tear. On lavapipe in CI;
//! skipped only where wgpu finds no adapter at all.

mod common;
use common::{tactus, temp_dir};

use tactus::driver::{make_backend_drawn, BackendChoice, Driver, DriverOptions, Observer, Tick};
use tactus::render_cmd::{FrameRecorder, RenderStyle};

/// A small tank (walls above everything in it, so the key light's shadow box is the tank's on both paths)
/// with moving water, a jelly on it and a rigid box above.
const SCENE: &str = include_str!("fixtures/gpu_tank.toml");

const SIZE: (u32, u32) = (128, 96);

fn scene(dir: &std::path::Path) -> tactus_scene::Scene {
    load(dir, SCENE)
}

fn load(dir: &std::path::Path, text: &str) -> tactus_scene::Scene {
    let path = dir.join("tank.toml");
    std::fs::write(&path, text).unwrap();
    tactus_scene::load(&path).unwrap()
}

/// [`SCENE`] with a jelly that can tear (`tear_strain`; its solver reads back its tear flags each step).
fn tearing_scene(dir: &std::path::Path) -> tactus_scene::Scene {
    let jelly = "young_modulus = 2.0e4, poisson_ratio = 0.3";
    assert!(SCENE.contains(jelly));
    load(dir, &SCENE.replace(jelly, &format!("{jelly}, tear_strain = 0.5")))
}

fn has_adapter() -> bool {
    if tactus_gpu::adapters().is_empty() {
        println!("SKIPPED: no GPU adapter at all (install mesa-vulkan-drivers for lavapipe)");
        return false;
    }
    true
}

/// Largest per-channel difference of two RGBA8 images, and how many pixels differ at all.
fn difference(a: &[u8], b: &[u8]) -> (u8, usize) {
    assert_eq!(a.len(), b.len());
    let max = a.iter().zip(b).map(|(x, y)| x.abs_diff(*y)).max().unwrap_or(0);
    let pixels = a.chunks(4).zip(b.chunks(4)).filter(|(x, y)| x != y).count();
    (max, pixels)
}

#[test]
fn a_frame_drawn_from_the_gpu_buffers_equals_the_frame_of_the_synced_state() {
    if !has_adapter() {
        return;
    }
    let dir = temp_dir("render-gpu-equal");
    let scene = scene(&dir);
    let (model, state) = scene.build().unwrap();
    let mut recorder =
        FrameRecorder::new(&scene.desc, &model, &state, &dir.join("out"), 30.0, SIZE, None, &RenderStyle::default()).unwrap();
    let (backend, source) = make_backend_drawn(model, state, BackendChoice::Gpu, None).unwrap();
    recorder.draw_from(source.expect("a GPU backend gives a draw source")).unwrap();
    let mut driver = Driver::new(backend, DriverOptions::until(40));
    driver.start(&mut []).unwrap();

    let mut frames = Vec::new();
    for steps in [0, 40] {
        while driver.state().step < steps {
            driver.advance(&mut []).unwrap();
        }
        let b = driver.backend_mut();
        let device = recorder.draw_device(b.model(), b.state()).unwrap();
        b.sync();
        let host = recorder.draw_host(b.model(), b.state()).unwrap();
        let (max, pixels) = difference(&device, &host);
        println!("step {steps}: device and synced host frames differ by at most {max}/255 in {pixels} pixels");
        // The same positions in the same order, the same rigid poses: the same image but for round-off.
        assert!(max <= 2, "step {steps}: device frame differs from the host frame by {max}/255 ({pixels} pixels)");
        frames.push(device);
    }
    // The water has moved (0.6 m/s for 40 steps): the device frames follow the buffers, they are not stale.
    let (_, moved) = difference(&frames[0], &frames[1]);
    assert!(moved > 50, "the frames after 40 steps should differ from the first, {moved} pixels do");
    // The water is drawn: blue pixels where it is.
    let blue = frames[1].chunks(4).filter(|p| p[2] as i32 > p[0] as i32 + 40).count();
    assert!(blue > 100, "only {blue} water-blue pixels");
}

/// Renders a frame every step from the device, counting nothing else.
struct EveryStep<'a>(&'a mut FrameRecorder, usize);

impl Observer for EveryStep<'_> {
    fn observe(&mut self, tick: &mut Tick<'_>) -> Result<(), String> {
        if self.0.draws_from_device() {
            self.0.draw_device(tick.model(), tick.state())?;
        } else {
            tick.sync();
            self.0.draw_host(tick.model(), tick.state())?;
        }
        self.1 += 1;
        Ok(())
    }
}

/// Bytes read back from the device by `steps` steps and a frame at each of them (none: no frames).
fn read_back(scene: &tactus_scene::Scene, steps: u64, frames: Option<bool>) -> (u64, usize, usize) {
    let (model, state) = scene.build().unwrap();
    let jelly = model.bodies().iter().find(|b| b.name == "jelly").unwrap().particles.len();
    let mut recorder = FrameRecorder::new(
        &scene.desc,
        &model,
        &state,
        &std::env::temp_dir().join(format!("tactus-render-gpu-{}", std::process::id())),
        30.0,
        SIZE,
        None,
        &RenderStyle::default(),
    )
    .unwrap();
    let (backend, source) = make_backend_drawn(model, state, BackendChoice::Gpu, None).unwrap();
    let source = source.unwrap();
    let counter = source.clone();
    if frames == Some(true) {
        recorder.draw_from(source).unwrap();
    }
    let mut driver = Driver::new(backend, DriverOptions::until(steps));
    let mut observer = EveryStep(&mut recorder, 0);
    let before = counter.read_bytes();
    let mut observers: Vec<&mut dyn Observer> = if frames.is_some() { vec![&mut observer] } else { vec![] };
    driver.start(&mut observers).unwrap();
    driver.run(&mut observers).unwrap();
    drop(observers);
    assert_eq!(driver.state().step, steps);
    (counter.read_bytes() - before, observer.1, 32 * jelly)
}

#[test]
fn frames_drawn_from_the_gpu_read_back_no_particle_arrays() {
    if !has_adapter() {
        return;
    }
    let dir = temp_dir("render-gpu-readback");
    let scene = scene(&dir);
    let (model, _) = scene.build().unwrap();
    let n = model.particles().body.len() as u64;
    let steps = 10;
    let (stepping, _, _) = read_back(&scene, steps, None);
    let (device, frames, jelly_bytes) = read_back(&scene, steps, Some(true));
    let (synced, synced_frames, _) = read_back(&scene, steps, Some(false));
    // A jelly that can tear: its tears are found on the device too.
    let tearing = tearing_scene(&dir);
    let (tearing_stepping, _, _) = read_back(&tearing, steps, None);
    let (tearing_device, tearing_frames, _) = read_back(&tearing, steps, Some(true));
    println!(
        "{n} particles, {steps} steps: read back {stepping} B stepping alone, {device} B with {frames} frames from \
         the device, {synced} B with {synced_frames} frames through sync(); a jelly that can tear: \
         {tearing_stepping} B stepping alone, {tearing_device} B with {tearing_frames} frames from the device"
    );
    assert_eq!(frames as u64, steps + 1);
    // Drawing from the device reads back nothing: the jelly's surface is skinned on the device. (Before,
    // each frame read back the jelly's positions and rotations: 32 B per particle.)
    assert_eq!(device - stepping, 0, "bytes read back for {frames} frames");
    assert_eq!(tearing_device - tearing_stepping, 0, "bytes read back for {tearing_frames} frames of the tearing jelly");
    assert!((jelly_bytes as u64) < 16 * n / 10, "the jelly is a small part of the scene");
    // Through sync() every frame reads every particle array back (positions alone are 16 n bytes).
    // (The frame at t = 0 needs none: the host state is the initial one.)
    assert!(synced - stepping >= (synced_frames as u64 - 1) * 16 * n, "sync path read back {} B", synced - stepping);
}

/// The viewer's simulation thread on the window's device (`tactus view --backend gpu`): it publishes the
/// backend's buffers instead of the particle arrays and reads back none of them while running; a reset
/// publishes the new backend's buffers.
#[cfg(feature = "viewer")]
#[test]
fn the_viewer_session_on_the_gpu_publishes_buffers_not_particle_arrays() {
    use tactus::view::session::{spawn_on, Command, ProxyDriver};
    use tactus_render::wgpu;
    if !has_adapter() {
        return;
    }
    // (This test binary runs only GPU tests: the process-wide choice is the GPU for all of them.)
    BackendChoice::Gpu.choose();
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = pollster::block_on(instance.request_adapter(&Default::default())).unwrap();
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        required_limits: adapter.limits(),
        ..Default::default()
    }))
    .unwrap();
    let dir = temp_dir("render-gpu-session");
    let h = spawn_on(scene(&dir), ProxyDriver::None, None, true, Some((device.clone(), queue))).unwrap();
    let snapshot = || h.snapshot.lock().unwrap().clone();
    let wait_for = |what: &str, f: &dyn Fn(&tactus::view::session::Snapshot) -> bool| {
        let start = std::time::Instant::now();
        loop {
            let s = snapshot();
            if f(&s) {
                return s;
            }
            assert!(start.elapsed().as_secs() < 30, "waited 30 s for {what}");
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    };
    let s0 = snapshot();
    let draw = s0.draw.clone().expect("the GPU session publishes its buffers");
    assert!(s0.positions.is_empty() && s0.rotations.is_empty(), "no particle arrays are copied");
    assert_eq!(draw.count, s0.counts.iter().sum::<usize>());
    let (read0, n) = (draw.read_bytes(), draw.count as u64);
    h.send(Command::Pause(false));
    let s1 = wait_for("20 steps", &|s| s.step >= 20);
    h.send(Command::Pause(true));
    let read = draw.read_bytes() - read0;
    // Each step reads back its body sums and flags (under 200 B here); never a particle array (16 n B).
    println!("{} steps read back {read} B ({n} particles)", s1.step);
    assert!(read < 16 * n, "{read} B read back in {} steps: a particle array came back", s1.step);
    h.send(Command::Reset);
    let r = wait_for("the reset", &|s| s.generation == 1);
    let after = r.draw.expect("buffers after the reset");
    assert!(!after.same_buffers(&draw), "a reset publishes the new backend's buffers");
    drop(h);
}

/// `tactus render --backend gpu` end to end: the frames come from the device path (and equal those of the
/// read-back path, `TACTUS_RENDER_SYNC=1`, at the same steps).
#[test]
fn tactus_render_backend_gpu_writes_the_frames_of_the_read_back_path() {
    if !has_adapter() {
        return;
    }
    let dir = temp_dir("render-gpu-command");
    let path = dir.join("tank.toml");
    std::fs::write(&path, SCENE).unwrap();
    let mut frames = Vec::new();
    for (name, sync) in [("device", "0"), ("sync", "1")] {
        let out = dir.join(name);
        let run = tactus()
            .args(["render", path.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .args(["--duration", "0.02", "--fps", "100", "--size", "96x64", "--backend", "gpu"])
            .env("TACTUS_RENDER_SYNC", sync)
            .output()
            .unwrap();
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
        let read = |k: usize| image::open(out.join(format!("frame_{k:05}.png"))).unwrap().to_rgba8().into_raw();
        frames.push([read(0), read(2)]);
    }
    for k in 0..2 {
        let (max, pixels) = difference(&frames[0][k], &frames[1][k]);
        assert!(max <= 2, "frame {k}: the device path differs from the read-back path by {max}/255 in {pixels} pixels");
    }
    let blue = frames[0][1].chunks(4).filter(|p| p[2] as i32 > p[0] as i32 + 40).count();
    assert!(blue > 50, "the water is drawn: {blue} water-blue pixels");
}
