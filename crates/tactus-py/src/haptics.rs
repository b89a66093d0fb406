//! `tactus.Haptics`: the 1 kHz haptic loop of `tactus run --device` attached to a world, on its own
//! thread, while Python steps the world. `device="target"` is the pointer pseudo-device of `tactus
//! view` (tactus_haptics::PointerDevice) driven by `set_target`: a scripted hand.

use std::sync::{Arc, Mutex, Weak};

use glam::DQuat;
use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use tactus_haptics::{setup, DeviceSpec, HapticSession, PointerTarget, Pose};

use crate::convert::{array3, array4, quat, vec3};
use crate::world::{lock, Engine, World};

/// Worlds that have had a haptic session, for the exit hook.
static OPEN: Mutex<Vec<Weak<Mutex<Engine>>>> = Mutex::new(Vec::new());

/// The exit hook (registered with `atexit`): every open session sends zero wrench and closes.
#[pyfunction]
#[pyo3(name = "_close_all_haptics")]
pub fn close_all_haptics(py: Python<'_>) {
    let worlds: Vec<_> = OPEN.lock().unwrap_or_else(|e| e.into_inner()).drain(..).collect();
    py.detach(|| {
        for w in worlds.iter().filter_map(Weak::upgrade) {
            // Waits (up to 2 s) for a step in progress on another thread to end. A daemon thread
            // stopped by the exit mid-step keeps the world locked: its session is then left to the
            // haptic thread's watchdog, which fades the wrench to zero once the steps stop.
            for _ in 0..2000 {
                match w.try_lock() {
                    Ok(mut e) => {
                        e.close_haptics();
                        break;
                    }
                    Err(std::sync::TryLockError::Poisoned(p)) => {
                        p.into_inner().close_haptics();
                        break;
                    }
                    Err(std::sync::TryLockError::WouldBlock) => std::thread::sleep(std::time::Duration::from_millis(1)),
                }
            }
        }
    });
}

#[pyclass(module = "tactus", frozen)]
pub struct Haptics {
    engine: Arc<Mutex<Engine>>,
    target: Option<PointerTarget>,
    device: String,
}

impl Haptics {
    fn with<R>(&self, f: impl FnOnce(&mut HapticSession) -> R) -> PyResult<R> {
        let mut e = lock(&self.engine)?;
        match e.driver.haptics_mut() {
            Some(s) => Ok(f(s)),
            None => Err(PyRuntimeError::new_err("the haptic session is closed")),
        }
    }
}

#[pymethods]
impl Haptics {
    /// Starts the haptic loop for `world`'s proxy: the scene's `[haptics]` table (or its only rigid
    /// body with the defaults; `proxy=` overrides the name). `device`: `"target"` (default: the pose
    /// set by `set_target`, in world coordinates), or a `tactus run --device` spec: `sim`,
    /// `sim:realtime`, `udp:HOST:PORT`, `dhd`, `openhaptics`, `virtuose[:ADDRESS]`. `pace`: with a
    /// real-time device, `world.step` runs no faster than the wall clock (as `tactus run`).
    #[new]
    #[pyo3(signature = (world, device = "target", proxy = None, pace = true))]
    fn new(world: &Bound<'_, World>, device: &str, proxy: Option<String>, pace: bool) -> PyResult<Self> {
        let engine = world.get().engine.clone();
        let mut e = lock(&engine)?;
        if e.driver.haptics().is_some() {
            return Err(PyRuntimeError::new_err("this world already has a haptic session; close it first"));
        }
        let mut desc = e.haptics_desc.clone();
        if let Some(p) = proxy {
            desc.get_or_insert_with(|| tactus_haptics::HapticConfig::new(&p)).proxy = p.clone();
        }
        let (session, target, realtime) = if device == "target" {
            let target = PointerTarget::new(Pose::IDENTITY);
            let s = setup::open_pointer(e.model(), e.state(), desc.as_ref(), &target).map_err(|err| PyRuntimeError::new_err(err.to_string()))?;
            (s, Some(target), true)
        } else {
            let spec = DeviceSpec::parse(device).map_err(|err| PyValueError::new_err(err.to_string()))?;
            let realtime = !matches!(spec, DeviceSpec::Sim { realtime: false });
            let s = setup::open(e.model(), e.state(), desc.as_ref(), &spec).map_err(|err| PyRuntimeError::new_err(err.to_string()))?;
            (s, None, realtime)
        };
        // The driver applies the session's wrench before every step and publishes the proxy after it;
        // it paces a real-time session to the wall clock unless told not to.
        e.driver.attach_haptics(session);
        e.driver.options_mut().no_pacing = !(pace && realtime);
        drop(e);
        let mut open = OPEN.lock().unwrap_or_else(|e| e.into_inner());
        open.retain(|w| w.strong_count() > 0);
        open.push(Arc::downgrade(&engine));
        Ok(Haptics { engine, target, device: device.to_string() })
    }

    /// The hand's target pose for `device="target"`: position (m) and orientation (x, y, z, w) of the
    /// proxy's centre of mass, world frame. The device handle follows it like a hand (a critically
    /// damped spring, ~50 ms), and the coupling pulls the proxy to the handle.
    #[pyo3(signature = (position, quaternion = None))]
    fn set_target(&self, position: &Bound<'_, PyAny>, quaternion: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let target = self.target.as_ref().ok_or_else(|| {
            PyRuntimeError::new_err(format!("set_target needs device=\"target\"; this session's device is {:?}", self.device))
        })?;
        let position = vec3(position, "position")?;
        let orientation = match quaternion {
            Some(q) => quat(q, "quaternion")?,
            None => target.get().orientation,
        };
        self.with(|_| ())?;
        target.set(Pose { position, orientation });
        Ok(())
    }

    /// The current target: (position, quaternion (x, y, z, w)).
    #[getter]
    fn target<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        let p = self.target.as_ref().map_or(Pose { position: glam::DVec3::NAN, orientation: DQuat::IDENTITY }, |t| t.get());
        Ok((array3(py, p.position), array4(py, p.orientation)))
    }

    /// The device's newest sample: pose (world frame), and the wrench last sent to the device (what
    /// the user feels; after the safety filter), as a dict of numpy arrays and numbers.
    fn sample<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let (ticks, s) = self.with(|a| a.device_ticks())?;
        let d = pyo3::types::PyDict::new(py);
        d.set_item("ticks", ticks)?;
        d.set_item("valid", s.valid)?;
        d.set_item("clock", s.clock)?;
        d.set_item("position", array3(py, s.pose.position))?;
        d.set_item("orientation", array4(py, s.pose.orientation))?;
        d.set_item("force", array3(py, s.sent.force))?;
        d.set_item("torque", array3(py, s.sent.torque))?;
        d.set_item("energy", s.energy)?;
        Ok(d)
    }

    /// The force last sent to the device, N (device frame; world frame for `device="target"`).
    #[getter]
    fn felt_force<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let s = self.with(|a| a.device_sample())?;
        Ok(array3(py, s.sent.force))
    }

    #[getter]
    fn device(&self) -> String {
        self.device.clone()
    }

    #[getter]
    fn closed(&self) -> PyResult<bool> {
        Ok(lock(&self.engine)?.driver.haptics().is_none())
    }

    /// Ends the session: zero wrench, device closed. Returns the loop's statistics (as `haptics` in
    /// `summary.json`); `csv`: also write the per-tick log there (`haptics.csv`, when the device keeps
    /// one). Closing twice returns None.
    #[pyo3(signature = (csv = None))]
    fn close(&self, py: Python<'_>, csv: Option<std::path::PathBuf>) -> PyResult<Option<Py<PyAny>>> {
        let report = {
            let mut guard = lock(&self.engine)?;
            let e: &mut Engine = &mut guard;
            py.detach(|| e.close_haptics())
        };
        let Some(report) = report else { return Ok(None) };
        if let Some(path) = csv {
            tactus_haptics::write_csv(&path, &report.log).map_err(|err| PyRuntimeError::new_err(format!("cannot write {}: {err}", path.display())))?;
        }
        let json = serde_json::to_string(&report.stats).expect("haptic statistics serialize");
        Ok(Some(py.import("json")?.call_method1("loads", (json,))?.unbind()))
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    #[pyo3(signature = (*_args))]
    fn __exit__(&self, py: Python<'_>, _args: &Bound<'_, pyo3::types::PyTuple>) -> PyResult<bool> {
        self.close(py, None)?;
        Ok(false)
    }
}
