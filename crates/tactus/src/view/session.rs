//! The simulation thread of `tactus view`: steps the world in real time through the driver
//! ([`crate::driver::Driver::advance`], which drives the haptic session), obeys the window's commands
//! (pause, single step, reset, material changes) and publishes snapshots for the window to draw.
//!
//! The two sides share only a [`Snapshot`] behind a mutex, and the simulation thread only ever
//! `try_lock`s it: when the window holds it (copying positions for a frame), the publication is
//! skipped and the step loop goes on. A slow frame therefore never slows the simulation, and the
//! haptic loop runs on its own thread (tactus-haptics) and waits on neither.

use std::sync::mpsc::{channel, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use glam::Vec3;
use tactus_core::MatterState;
use tactus_haptics::{DeviceSpec, PointerTarget, Pose, Wrench};

use crate::driver::{make_backend_drawn, BackendChoice, Driver, DriverOptions, Observer, Status, Tick};

/// What the window asks of the simulation.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Pause (true) or run (false).
    Pause(bool),
    /// One step (while paused).
    Step,
    /// Rebuild the world from the scene file's description (materials back to the file's values).
    Reset,
    SetViscosity { body: usize, viscosity: f32 },
    SetYoungModulus { body: usize, young_modulus: f32 },
    Quit,
}

/// Who drives the proxy.
#[derive(Clone, Debug)]
pub enum ProxyDriver {
    /// No proxy: the scene is only watched.
    None,
    /// The mouse, through a [`PointerTarget`] the window moves.
    Pointer(PointerTarget),
    /// A device from `--device`.
    Device(DeviceSpec),
}

/// One body's material as the panel shows it, with the stable ranges at the world's dt.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyMaterial {
    pub name: String,
    pub state: MatterState,
    pub particles: usize,
    pub viscosity: f32,
    pub max_viscosity: f32,
    pub young_modulus: f32,
    pub poisson_ratio: f32,
    pub max_young_modulus: f32,
}

/// The proxy as the panel shows it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ProxyView {
    pub body: usize,
    pub pose: Pose,
    /// Where the device (or the mouse's handle) holds it, world frame.
    pub device_pose: Pose,
    /// The wrench the user feels (sent to the device), N and N·m.
    pub felt: Wrench,
}

/// One sample of the felt wrench for the panel's plots.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WrenchSample {
    pub time: f64,
    pub force: Vec3,
    pub torque: Vec3,
}

/// Samples of the felt wrench kept for the plots (about 4 s at one per 1 ms step).
pub const HISTORY: usize = 4096;

/// A fixed-capacity ring of the newest samples (no allocation once full).
#[derive(Clone, Debug, Default)]
pub struct History {
    samples: Vec<WrenchSample>,
    next: usize,
}

impl History {
    pub fn push(&mut self, s: WrenchSample) {
        if self.samples.len() < HISTORY {
            self.samples.push(s);
        } else {
            self.samples[self.next] = s;
        }
        self.next = (self.next + 1) % HISTORY;
    }

    pub fn clear(&mut self) {
        self.samples.clear();
        self.next = 0;
    }

    /// Samples oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &WrenchSample> {
        let (a, b) = if self.samples.len() < HISTORY { (&self.samples[..], &self.samples[..0]) } else { (&self.samples[self.next..], &self.samples[..self.next]) };
        a.iter().chain(b.iter())
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Copies `other` into `self`, reusing the storage.
    pub fn copy_from(&mut self, other: &History) {
        self.samples.clear();
        self.samples.extend_from_slice(&other.samples);
        self.next = other.next;
    }
}

/// What the simulation publishes for the window.
#[derive(Clone, Debug, Default)]
pub struct Snapshot {
    /// Incremented at every reset (the window re-reads the materials then).
    pub generation: u64,
    /// Incremented at every publication.
    pub serial: u64,
    /// Empty when the window draws from the GPU backend's buffers ([`Snapshot::draw`]).
    pub positions: Vec<Vec3>,
    /// With `tactus view --backend gpu`: the backend's device buffers, on the window's device, which the
    /// window draws the particles from (the particle arrays are then not copied, nor read back).
    pub draw: Option<tactus_gpu::DrawSource>,
    /// Per particle: the corotation R_i (identity but for deformable particles), for skinned surfaces.
    pub rotations: Vec<glam::Quat>,
    /// Per rigid body: centre of mass and orientation, for the surfaces of rigid bodies.
    pub rigid_poses: Vec<(Vec3, glam::Quat)>,
    pub time: f64,
    pub step: u64,
    pub dt: f64,
    pub paused: bool,
    /// Measured over the last half second of running.
    pub steps_per_second: f64,
    pub real_time_factor: f64,
    /// Haptic ticks per second over the last half second; 0 without haptics.
    pub haptic_rate_hz: f64,
    pub haptic_ticks: u64,
    pub device: Option<String>,
    /// The haptic thread's scheduling and its deadline misses so far (`fifo 70, cpu 3; 0 missed`).
    pub haptic_scheduling: Option<String>,
    pub proxy: Option<ProxyView>,
    pub materials: Vec<BodyMaterial>,
    /// Particles per state: fluid, deformable, rigid, static.
    pub counts: [usize; 4],
    /// Why the simulation stopped (divergence, device error); it stays paused until a reset.
    pub error: Option<String>,
    /// The answer to the last material change that was refused.
    pub refused: Option<String>,
    pub history: History,
}

/// The window's end of the simulation thread.
pub struct SimHandle {
    commands: Sender<Command>,
    pub snapshot: Arc<Mutex<Snapshot>>,
    thread: Option<JoinHandle<SimTotals>>,
}

/// Totals over the whole session, for the viewer's last line.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SimTotals {
    pub steps: u64,
    pub haptic_ticks: u64,
    pub resets: u64,
    /// Simulated seconds advanced (over every reset).
    pub simulated_s: f64,
    /// Wall seconds the simulation was running (not paused, not stopped by an error).
    pub running_s: f64,
    /// Wall seconds of those spent in the steps themselves (the rest: pacing sleeps, publishing).
    pub stepping_s: f64,
    /// CPU seconds the simulation thread used (Linux, from /proc/thread-self/stat; `None` elsewhere). With
    /// a pool of one thread (a device or the mouse on 2 cores) that is all of the steps' work, so
    /// `simulated_s / sim_cpu_s` is the speed one free core would give, whatever else loads the machine.
    pub sim_cpu_s: Option<f64>,
}

/// CPU time (user + system) of the calling thread, s: fields 14 and 15 of /proc/thread-self/stat, in
/// USER_HZ (100 per second on Linux, whatever the kernel's tick).
fn thread_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // The command name (field 2) is in parentheses and may hold spaces: count from the last ')'.
    let rest = &stat[stat.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let (utime, stime): (f64, f64) = (f.get(11)?.parse().ok()?, f.get(12)?.parse().ok()?);
    Some((utime + stime) / 100.0)
}

impl SimTotals {
    /// Simulated over running wall time: 1 when the viewer keeps real time (it never runs ahead).
    pub fn real_time_factor(&self) -> f64 {
        if self.running_s > 0.0 { self.simulated_s / self.running_s } else { 0.0 }
    }

    /// Simulated time over the wall time of the steps alone: how fast the simulation could run unpaced.
    pub fn capacity(&self) -> f64 {
        if self.stepping_s > 0.0 { self.simulated_s / self.stepping_s } else { 0.0 }
    }
}

impl SimHandle {
    pub fn send(&self, c: Command) {
        // The thread only goes away after Quit or when it failed to start a session; either way there is
        // nobody left to obey.
        let _ = self.commands.send(c);
    }

    /// Stops the thread (the haptic session sends zero wrench and closes the device) and returns the
    /// totals.
    pub fn stop(mut self) -> SimTotals {
        self.stop_inner()
    }

    fn stop_inner(&mut self) -> SimTotals {
        let _ = self.commands.send(Command::Quit);
        self.thread.take().and_then(|t| t.join().ok()).unwrap_or_default()
    }
}

impl Drop for SimHandle {
    fn drop(&mut self) {
        if self.thread.is_some() {
            self.stop_inner();
        }
    }
}

/// Publish at most this often while running (the window draws no faster anyway).
const PUBLISH_EVERY: Duration = Duration::from_millis(15);
/// Rates are measured over windows this long.
const RATE_WINDOW: Duration = Duration::from_millis(500);
/// Behind real time by more than this, the clock is re-anchored instead of catching up.
const MAX_LAG: f64 = 0.05;

/// Starts the simulation thread for `scene`, paused or running. The world is built (and the haptic
/// session opened) before this returns, so a bad scene or device is reported here.
pub fn spawn(scene: tactus_scene::Scene, driver: ProxyDriver, proxy: Option<String>, start_paused: bool) -> Result<SimHandle, String> {
    spawn_on(scene, driver, proxy, start_paused, None)
}

/// The GPU device the window draws with, for a GPU backend to run on (the window then draws the particles
/// from the backend's buffers: [`Snapshot::draw`]).
pub type SharedDevice = (tactus_render::wgpu::Device, tactus_render::wgpu::Queue);

/// [`spawn`]; with `--backend gpu` and `device`, the backend runs on that device (the window's).
pub fn spawn_on(
    scene: tactus_scene::Scene,
    driver: ProxyDriver,
    proxy: Option<String>,
    start_paused: bool,
    device: Option<SharedDevice>,
) -> Result<SimHandle, String> {
    let (tx, rx) = channel();
    let snapshot = Arc::new(Mutex::new(Snapshot::default()));
    let shared = snapshot.clone();
    let (ready_tx, ready_rx) = channel::<Result<(), String>>();
    // A real-time haptic thread gets a core of its own, as in `tactus run --device`.
    let threads = match driver {
        ProxyDriver::None => rayon::current_num_threads(),
        _ => rayon::current_num_threads().saturating_sub(1).max(1),
    };
    let thread = std::thread::Builder::new()
        .name("tactus-sim".into())
        .spawn(move || {
            let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
                Ok(p) => p,
                Err(e) => {
                    let _ = ready_tx.send(Err(format!("cannot start the simulation threads: {e}")));
                    return SimTotals::default();
                }
            };
            pool.install(|| {
                let mut sim = match Sim::new(scene, driver, proxy, start_paused, shared, device) {
                    Ok(s) => s,
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return SimTotals::default();
                    }
                };
                let _ = ready_tx.send(Ok(()));
                sim.run(rx)
            })
        })
        .map_err(|e| format!("cannot start the simulation thread: {e}"))?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(SimHandle { commands: tx, snapshot, thread: Some(thread) }),
        Ok(Err(e)) => {
            let _ = thread.join();
            Err(e)
        }
        Err(_) => {
            let _ = thread.join();
            Err("the simulation thread stopped while starting".into())
        }
    }
}

/// What the viewer takes from each step: the proxy, the felt wrench and the haptic loop's ticks (the
/// rest of the snapshot is copied when it is published, at most every [`PUBLISH_EVERY`]).
#[derive(Default)]
struct StepRecord {
    history: History,
    proxy_view: Option<ProxyView>,
    haptic_ticks: u64,
}

impl Observer for StepRecord {
    fn observe(&mut self, tick: &mut Tick<'_>) -> Result<(), String> {
        let Some(h) = tick.haptics.as_deref_mut() else { return Ok(()) };
        let (ticks, d) = h.device_ticks();
        let b = h.proxy_body();
        self.haptic_ticks = ticks;
        let k = tick.model().bodies()[b].rigid.expect("the proxy is rigid");
        let rs = &tick.state().rigids[k];
        self.proxy_view = Some(ProxyView {
            body: b,
            pose: Pose::from(rs),
            device_pose: d.pose,
            felt: d.sent,
        });
        self.history.push(WrenchSample { time: tick.state().time, force: d.sent.force.as_vec3(), torque: d.sent.torque.as_vec3() });
        Ok(())
    }
}

/// The state of the simulation thread.
struct Sim {
    scene: tactus_scene::Scene,
    proxy_driver: ProxyDriver,
    proxy_name: Option<String>,
    /// The world, its backend and the haptic session.
    driver: Driver,
    /// The window's device, which a GPU backend runs on (None: its own, or the CPU).
    device: Option<SharedDevice>,
    /// The GPU backend's buffers, which the window draws from (published instead of the particle arrays).
    draw: Option<tactus_gpu::DrawSource>,
    shared: Arc<Mutex<Snapshot>>,
    paused: bool,
    error: Option<String>,
    refused: Option<String>,
    generation: u64,
    serial: u64,
    record: StepRecord,
    /// Real-time anchor: the wall instant that corresponds to simulated time `anchor_sim`.
    anchor_wall: Instant,
    anchor_sim: f64,
    last_publish: Instant,
    /// Start of the current rate window: wall instant, step, sim time, haptic ticks.
    window: (Instant, u64, f64, u64),
    steps_per_second: f64,
    real_time_factor: f64,
    haptic_rate_hz: f64,
    totals: SimTotals,
}

/// The viewer's driver: no end, its own real-time clock ([`Sim::pace`]), stopped by a signal only
/// while a haptic device is in the loop.
/// On the GPU backend with the window's `device`, also what the window draws the particles from.
fn make_driver(
    scene: &tactus_scene::Scene,
    proxy_driver: &ProxyDriver,
    device: &Option<SharedDevice>,
) -> Result<(Driver, Option<tactus_gpu::DrawSource>), String> {
    let (model, state) = scene.build().map_err(|e| e.to_string())?;
    let watch_signals = !matches!(proxy_driver, ProxyDriver::None);
    let choice = BackendChoice::chosen();
    let (backend, draw) = make_backend_drawn(model, state, choice, device.clone())?;
    // Drawn from the device only when the window shares it (else the backend's device is another one).
    let draw = draw.filter(|_| device.is_some());
    // On the GPU with a real-time device: the pipelined path, as `tactus run` (docs/gpu.md). The viewer
    // keeps its own clock (`no_pacing`), so the driver does not adapt k: one step per submission, the
    // host drawing and pacing while the device runs it.
    let spec = match proxy_driver {
        ProxyDriver::Device(spec) => Some(spec),
        _ => None,
    };
    let pipeline = crate::run::pipeline_for(choice, spec);
    Ok((Driver::new(backend, DriverOptions { watch_signals, no_pacing: true, pipeline, ..Default::default() }), draw))
}

impl Sim {
    fn new(
        scene: tactus_scene::Scene,
        proxy_driver: ProxyDriver,
        proxy_name: Option<String>,
        paused: bool,
        shared: Arc<Mutex<Snapshot>>,
        device: Option<SharedDevice>,
    ) -> Result<Self, String> {
        let (driver, draw) = make_driver(&scene, &proxy_driver, &device)?;
        let now = Instant::now();
        let mut sim = Sim {
            scene,
            proxy_driver,
            proxy_name,
            driver,
            device,
            draw,
            shared,
            paused,
            error: None,
            refused: None,
            generation: 0,
            serial: 0,
            record: StepRecord::default(),
            anchor_wall: now,
            anchor_sim: 0.0,
            last_publish: now,
            window: (now, 0, 0.0, 0),
            steps_per_second: 0.0,
            real_time_factor: 0.0,
            haptic_rate_hz: 0.0,
            totals: SimTotals::default(),
        };
        sim.open_haptics()?;
        sim.driver.start(&mut [])?;
        sim.publish(true);
        Ok(sim)
    }

    /// The scene's haptic settings with the proxy chosen by `--proxy`, if any.
    fn haptics_desc(&self) -> Option<tactus_haptics::HapticConfig> {
        match (&self.proxy_name, &self.scene.haptics) {
            (Some(name), Some(d)) => Some(tactus_haptics::HapticConfig { proxy: name.clone(), ..d.clone() }),
            (Some(name), None) => Some(tactus_haptics::HapticConfig::new(name)),
            (None, d) => d.clone(),
        }
    }

    fn open_haptics(&mut self) -> Result<(), String> {
        let desc = self.haptics_desc();
        let (model, state) = (self.driver.model(), self.driver.state());
        let session = match &self.proxy_driver {
            ProxyDriver::None => None,
            ProxyDriver::Pointer(target) => {
                Some(tactus_haptics::setup::open_pointer(model, state, desc.as_ref(), target).map_err(|e| e.to_string())?)
            }
            ProxyDriver::Device(spec) => {
                let _ = tactus_haptics::install_ctrlc_handler();
                tactus_haptics::signals::install_panic_hook();
                let h = tactus_haptics::setup::open(model, state, desc.as_ref(), spec).map_err(|e| e.to_string())?;
                if let Some(remedy) = h.scheduling().and_then(|s| s.remedy.as_ref()) {
                    eprintln!("{remedy}");
                }
                Some(h)
            }
        };
        if let Some(h) = session {
            self.driver.attach_haptics(h);
        }
        Ok(())
    }

    /// Ends the haptic session (zero wrench, device closed), keeping its tick count.
    fn close_haptics(&mut self) {
        if let Some(mut h) = self.driver.take_haptics() {
            self.totals.haptic_ticks += h.device_ticks().0;
            self.record.haptic_ticks = 0;
            drop(h.finish());
        }
    }

    fn run(&mut self, rx: Receiver<Command>) -> SimTotals {
        let cpu0 = thread_cpu_seconds();
        loop {
            let turn = Instant::now();
            // Commands: block briefly while paused (nothing else to do), poll while running.
            let mut step_once = false;
            let first = if self.paused || self.error.is_some() {
                match rx.recv_timeout(PUBLISH_EVERY) {
                    Ok(c) => Some(c),
                    Err(RecvTimeoutError::Timeout) => None,
                    Err(RecvTimeoutError::Disconnected) => Some(Command::Quit),
                }
            } else {
                rx.try_recv().ok()
            };
            let mut next = first;
            while let Some(c) = next.take() {
                match c {
                    Command::Quit => {
                        self.close_haptics();
                        self.totals.steps += self.driver.state().step;
                        self.totals.simulated_s += self.driver.state().time;
                        self.totals.sim_cpu_s = cpu0.zip(thread_cpu_seconds()).map(|(a, b)| b - a);
                        return self.totals;
                    }
                    Command::Pause(p) => {
                        // Paused, the world shown is the last step submitted (pipelined path).
                        if p {
                            if let Err(e) = self.driver.settle() {
                                self.error = Some(format!("{e}; press Reset to start again"));
                                self.close_haptics();
                            }
                        }
                        self.paused = p;
                        self.reanchor();
                    }
                    Command::Step => step_once = true,
                    Command::Reset => self.reset(),
                    Command::SetViscosity { body, viscosity } => {
                        self.refused = self.driver.backend_mut().model_mut().set_viscosity(body, viscosity).err();
                    }
                    Command::SetYoungModulus { body, young_modulus } => {
                        let nu = self.driver.model().bodies().get(body).map_or(0.3, |b| b.material.poisson_ratio);
                        self.refused = self.driver.backend_mut().model_mut().set_elasticity(body, young_modulus, nu).err();
                    }
                }
                next = rx.try_recv().ok();
            }
            let running = !self.paused && self.error.is_none();
            if running || (step_once && self.error.is_none()) {
                let t = Instant::now();
                self.advance();
                self.totals.stepping_s += t.elapsed().as_secs_f64();
                if running {
                    self.pace();
                }
            }
            self.measure();
            let due = step_once || self.last_publish.elapsed() >= PUBLISH_EVERY;
            if due {
                self.publish(false);
            }
            if running {
                self.totals.running_s += turn.elapsed().as_secs_f64();
            }
        }
    }

    /// One step with the haptic coupling applied (the driver's step, with [`StepRecord`] observing).
    fn advance(&mut self) {
        match self.driver.advance(&mut [&mut self.record]) {
            Ok(Status::Interrupted(reason)) => {
                let why = match reason {
                    Some(tactus_haptics::signals::StopReason::Signal(sig)) => tactus_haptics::signals::signal_name(sig),
                    Some(tactus_haptics::signals::StopReason::Panic(m)) => m,
                    None => "stopped".into(),
                };
                self.error = Some(format!("interrupted ({why}): the device was sent zero wrench"));
                self.close_haptics();
            }
            Ok(_) => {}
            Err(e) => {
                // The world is left as it was before the failing step's outputs; haptics go to zero.
                self.error = Some(format!("{e}; press Reset to start again"));
                self.close_haptics();
                self.record.proxy_view = None;
            }
        }
    }

    /// Sleeps while the simulation is ahead of the wall clock; re-anchors when far behind (a slow
    /// machine runs below real time rather than in bursts).
    fn pace(&mut self) {
        let ahead = (self.driver.state().time - self.anchor_sim) - self.anchor_wall.elapsed().as_secs_f64();
        if ahead > 1e-3 {
            std::thread::sleep(Duration::from_secs_f64(ahead));
        } else if ahead < -MAX_LAG {
            // Only the clock: the rate window goes on (restarting it here, at every step of a simulation
            // slower than real time, kept the panel's steps/s and real-time factor at 0).
            self.anchor_wall = Instant::now();
            self.anchor_sim = self.driver.state().time;
        }
    }

    /// Restarts the real-time clock and the rate window (after a pause or a reset).
    fn reanchor(&mut self) {
        self.anchor_wall = Instant::now();
        self.anchor_sim = self.driver.state().time;
        self.window = (self.anchor_wall, self.driver.state().step, self.driver.state().time, self.record.haptic_ticks);
    }

    fn measure(&mut self) {
        let (t0, s0, sim0, h0) = self.window;
        let wall = t0.elapsed();
        if wall >= RATE_WINDOW {
            let w = wall.as_secs_f64();
            let (step, time) = (self.driver.state().step, self.driver.state().time);
            self.steps_per_second = (step - s0) as f64 / w;
            self.real_time_factor = (time - sim0) / w;
            if let Some(h) = self.driver.haptics_mut() {
                self.record.haptic_ticks = h.device_ticks().0;
            }
            self.haptic_rate_hz = if self.driver.haptics().is_some() { self.record.haptic_ticks.saturating_sub(h0) as f64 / w } else { 0.0 };
            self.window = (Instant::now(), step, time, self.record.haptic_ticks);
        }
    }

    fn reset(&mut self) {
        self.close_haptics();
        self.totals.steps += self.driver.state().step;
        self.totals.simulated_s += self.driver.state().time;
        self.totals.resets += 1;
        match make_driver(&self.scene, &self.proxy_driver, &self.device) {
            Ok((d, draw)) => {
                self.driver = d;
                self.draw = draw;
            }
            Err(e) => {
                self.error = Some(e);
                return;
            }
        }
        self.error = None;
        self.refused = None;
        self.record.history.clear();
        self.record.proxy_view = None;
        self.record.haptic_ticks = 0;
        if let Err(e) = self.open_haptics() {
            self.error = Some(e);
        }
        // The initial forces; no observer runs at the start.
        let _ = self.driver.start(&mut []);
        self.generation += 1;
        self.reanchor();
        self.publish(true);
    }

    fn materials(&self) -> Vec<BodyMaterial> {
        let model = self.driver.model();
        model
            .bodies()
            .iter()
            .enumerate()
            .map(|(i, b)| BodyMaterial {
                name: b.name.clone(),
                state: b.state,
                particles: b.particles.len(),
                viscosity: b.material.viscosity,
                max_viscosity: model.max_stable_viscosity(i),
                young_modulus: b.material.young_modulus,
                poisson_ratio: b.material.poisson_ratio,
                max_young_modulus: model.max_stable_young_modulus(i, b.material.poisson_ratio),
            })
            .collect()
    }

    /// Copies the world into the shared snapshot. `force`: wait for the lock (at start and reset);
    /// otherwise skip when the window holds it.
    fn publish(&mut self, force: bool) {
        let mut guard = if force {
            self.shared.lock().unwrap_or_else(|e| e.into_inner())
        } else {
            match self.shared.try_lock() {
                Ok(g) => g,
                Err(_) => return,
            }
        };
        self.serial += 1;
        // The particle arrays are drawn: bring them up to date, unless the window draws them from the GPU
        // backend's buffers (then they are not copied at all).
        if self.draw.is_none() {
            self.driver.sync();
        }
        let (model, state) = (self.driver.model(), self.driver.state());
        let s = &mut *guard;
        s.generation = self.generation;
        s.serial = self.serial;
        s.positions.clear();
        s.rotations.clear();
        match &self.draw {
            Some(d) => {
                if !s.draw.as_ref().is_some_and(|old| old.same_buffers(d)) {
                    s.draw = Some(d.clone());
                }
            }
            None => {
                s.draw = None;
                s.positions.extend_from_slice(&state.position);
                s.rotations.extend_from_slice(&state.rotation);
            }
        }
        s.rigid_poses.clear();
        s.rigid_poses.extend(state.rigids.iter().map(|r| (r.position.as_vec3(), r.orientation.as_quat().normalize())));
        s.time = state.time;
        s.step = state.step;
        s.dt = model.solver().dt as f64;
        s.paused = self.paused;
        s.steps_per_second = self.steps_per_second;
        s.real_time_factor = self.real_time_factor;
        s.haptic_rate_hz = self.haptic_rate_hz;
        s.haptic_ticks = self.totals.haptic_ticks + self.record.haptic_ticks;
        s.device = self.driver.haptics().map(|h| h.device_name().to_string());
        s.haptic_scheduling = self.driver.haptics().and_then(|h| Some(format!("{}; {} missed", h.scheduling()?.short(), h.deadline_misses())));
        s.proxy = self.record.proxy_view.or_else(|| self.initial_proxy_view());
        if force || s.materials.len() != model.bodies().len() || s.materials.iter().zip(model.bodies()).any(|(m, b)| m.viscosity != b.material.viscosity || m.young_modulus != b.material.young_modulus) {
            s.materials = self.materials();
        }
        s.counts = model.particles_per_state();
        s.error = self.error.clone();
        s.refused = self.refused.clone();
        s.history.copy_from(&self.record.history);
        self.last_publish = Instant::now();
    }

    /// The proxy before the first step (at rest where the scene puts it).
    fn initial_proxy_view(&self) -> Option<ProxyView> {
        let h = self.driver.haptics()?;
        let b = h.proxy_body();
        let rs = &self.driver.state().rigids[self.driver.model().bodies()[b].rigid?];
        let pose = Pose::from(rs);
        Some(ProxyView { body: b, pose, device_pose: pose, felt: Wrench::default() })
    }
}

/// The default proxy of a scene for the mouse: its `[haptics]` proxy, or `--proxy`; none otherwise (a
/// scene's single rigid body is not taken over unasked: it may be meant to fall).
pub fn pointer_proxy(scene: &tactus_scene::Scene, proxy: Option<&str>) -> Option<String> {
    proxy.map(str::to_string).or_else(|| scene.haptics.as_ref().map(|h| h.proxy.clone()))
}
