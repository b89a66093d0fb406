//! The simulation thread of `tactus view`: steps the world in real time through the driver
//! ([`crate::driver::Driver::advance`], which drives the haptic session), obeys the window's commands
//! (pause, single step, reset, material changes) and publishes snapshots for the window to draw.
//!
//! The two sides share only a [`Snapshot`] behind a mutex, and the simulation thread only ever
//! `try_lock`s it: when the window holds it (copying positions for a frame), the publication is
//! skipped and the step loop goes on. A slow frame therefore never slows the simulation, and the
//! haptic loop runs on its own thread (tactus-haptics) and waits on neither.
//!
//! Its parts: [`snapshot`] (what is published), [`proxy`] (who drives the proxy, the haptic session),
//! [`clock`] (real-time pacing and the measured rates), [`totals`] (the exit summary).

mod clock;
mod proxy;
mod snapshot;
mod totals;

use std::sync::mpsc::{channel, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub use proxy::{pointer_proxy, ProxyDriver};
pub use snapshot::{BodyMaterial, History, ProxyView, Snapshot, WrenchSample, HISTORY};
pub use totals::SimTotals;

use crate::driver::{make_backend_drawn, BackendChoice, Driver, DriverOptions, Status};
use clock::Clock;
use proxy::StepRecord;
use totals::threads_cpu_seconds;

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

/// The window's end of the simulation thread.
pub struct SimHandle {
    commands: Sender<Command>,
    pub snapshot: Arc<Mutex<Snapshot>>,
    thread: Option<JoinHandle<SimTotals>>,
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
/// The simulation thread's name; its pool's threads are `tactus-sim-0`, `tactus-sim-1`, ...
const SIM_THREAD: &str = "tactus-sim";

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
    // A device's real-time haptic thread gets a core of its own, as in `tactus run --device`. The mouse
    // is no device in a hand: its loop only feeds the coupling, and the simulation takes every core. On 2
    // cores a single simulation thread beside the window, lavapipe and the pointer's loop (together under
    // half a core) kept surgery at 0.79 x real time, two at 0.96-0.97 x (docs/performance.md, *the merged
    // main on a quiet machine*).
    let cores = rayon::current_num_threads();
    let threads = match driver {
        ProxyDriver::None | ProxyDriver::Pointer(_) => cores,
        ProxyDriver::Device(_) => cores.saturating_sub(1).max(1),
    };
    let thread = std::thread::Builder::new()
        .name(SIM_THREAD.into())
        .spawn(move || {
            let pool = match rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .thread_name(|i| format!("{SIM_THREAD}-{i}"))
                .build()
            {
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
    /// Real-time pacing and the measured rates.
    clock: Clock,
    last_publish: Instant,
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
            clock: Clock::new(now),
            last_publish: now,
            totals: SimTotals::default(),
        };
        sim.open_haptics()?;
        sim.driver.start(&mut [])?;
        sim.publish(true);
        Ok(sim)
    }

    fn run(&mut self, rx: Receiver<Command>) -> SimTotals {
        let cpu0 = threads_cpu_seconds(SIM_THREAD);
        self.totals.sim_threads = rayon::current_num_threads();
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
                        self.totals.sim_cpu_s = cpu0.zip(threads_cpu_seconds(SIM_THREAD)).map(|(a, b)| b - a);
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
}
