//! `tactus.World`: a built world, stepped from Python, with the engine's particle arrays as read-only
//! numpy views (no copies).

use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard, TryLockError};

use numpy::ndarray::{ArrayView1, ArrayView2};
use numpy::{Element, PyArray1, PyArray2};
use pyo3::exceptions::{PyKeyError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tactus_core::{step, ExternalWrench, Inputs, Model, State, StepError};
use tactus_haptics::{HapticConfig, HapticSession};

use crate::body::Body;
use crate::errors::step_error;

/// Steps between two checks for Ctrl-C (each takes the GIL for a moment).
const SIGNAL_EVERY: u64 = 64;

/// A haptic session attached to a world: every step applies its coupling wrench and publishes the
/// proxy; `pace`: the step loop runs no faster than the wall clock (as `tactus run` with a device).
pub struct Attached {
    pub session: HapticSession,
    pub pace: bool,
}

/// What the Python objects of one world share.
pub struct Engine {
    pub model: Model,
    pub state: State,
    /// Per body: the wrench set by `Body.apply_wrench`, applied at every step until changed.
    pub applied: Vec<Option<ExternalWrench>>,
    pub haptics: Option<Attached>,
    /// The scene's `[haptics]` table, for `tactus.Haptics`.
    pub haptics_desc: Option<HapticConfig>,
    inputs: Inputs,
}

impl Engine {
    pub fn new(model: Model, state: State, haptics_desc: Option<HapticConfig>) -> Self {
        let applied = vec![None; model.bodies().len()];
        // Room for every applied wrench and the haptic one: the step loop never allocates.
        let inputs = Inputs { wrenches: Vec::with_capacity(model.bodies().len() + 1) };
        Engine { model, state, applied, haptics: None, haptics_desc, inputs }
    }

    /// `n` steps, as `tactus run`'s loop: applied and haptic wrenches, step, publish, pace.
    fn step_n(&mut self, n: u64) -> Result<(), StepError> {
        for _ in 0..n {
            self.inputs.wrenches.clear();
            self.inputs.wrenches.extend(self.applied.iter().flatten().copied());
            if let Some(h) = &mut self.haptics {
                self.inputs.wrenches.push(h.session.wrench(&self.state));
            }
            step(&self.model, &mut self.state, &self.inputs)?;
            if let Some(h) = &mut self.haptics {
                h.session.publish(&self.state);
                if h.pace {
                    h.session.pace(self.state.time);
                }
            }
        }
        Ok(())
    }

    /// Ends the haptic session, if any: zero wrench to the device, device closed.
    pub fn close_haptics(&mut self) -> Option<tactus_haptics::HapticReport> {
        self.haptics.take().map(|h| h.session.finish())
    }

    pub fn body_index(&self, name: &str) -> PyResult<usize> {
        self.model.body_index(name).ok_or_else(|| {
            let names: Vec<&str> = self.model.bodies().iter().map(|b| b.name.as_str()).collect();
            PyKeyError::new_err(format!("no body is named {name:?}; bodies: {}", names.join(", ")))
        })
    }
}

/// Locks a world's engine without waiting: a world that another Python thread is stepping is busy.
pub fn lock(engine: &Mutex<Engine>) -> PyResult<MutexGuard<'_, Engine>> {
    match engine.try_lock() {
        Ok(g) => Ok(g),
        Err(TryLockError::Poisoned(e)) => Ok(e.into_inner()),
        Err(TryLockError::WouldBlock) => Err(PyRuntimeError::new_err("the world is being stepped by another thread")),
    }
}

/// A simulated world. Particle arrays are live read-only views of the engine's buffers (see
/// docs/python.md for when their rows change meaning).
#[pyclass(module = "tactus", frozen)]
pub struct World {
    pub engine: Arc<Mutex<Engine>>,
}

impl World {
    pub fn from_scene(py: Python<'_>, scene: &tactus_scene::Scene) -> PyResult<World> {
        // As `tactus run`: the probes' forces are computed even on static bodies (the scene's probes are
        // `BodyDesc::probe`), and the forces (and densities, pressures) are those of the initial positions
        // before the first step.
        let (model, mut state) = scene.build().map_err(|e| crate::errors::scene_error(py, &e))?;
        tactus_core::step::compute_forces(&model, &mut state);
        Ok(World { engine: Arc::new(Mutex::new(Engine::new(model, state, scene.haptics.clone()))) })
    }

    pub fn from_desc(desc: &tactus_core::SceneDesc) -> PyResult<World> {
        let (model, mut state) = tactus_core::build(desc).map_err(|e| PyValueError::new_err(e.to_string()))?;
        tactus_core::step::compute_forces(&model, &mut state);
        Ok(World { engine: Arc::new(Mutex::new(Engine::new(model, state, None))) })
    }

    fn engine(&self) -> PyResult<MutexGuard<'_, Engine>> {
        lock(&self.engine)
    }
}

/// A read-only numpy view of `len × cols` elements at `ptr` (cols 0: one dimension), owned by `owner`.
///
/// Safety: `ptr` points into a buffer of the engine that `owner` keeps alive; the engine never resizes
/// its per-particle arrays (the particle count is fixed), so the buffer stays where it is.
unsafe fn view<'py, T: Element>(owner: &Bound<'py, World>, ptr: *const T, len: usize, cols: usize) -> PyResult<Bound<'py, PyAny>> {
    let py = owner.py();
    let arr = if cols == 0 {
        let v = unsafe { ArrayView1::from_shape_ptr(len, ptr) };
        unsafe { PyArray1::borrow_from_array(&v, owner.clone().into_any()) }.into_any()
    } else {
        let v = unsafe { ArrayView2::from_shape_ptr((len, cols), ptr) };
        unsafe { PyArray2::borrow_from_array(&v, owner.clone().into_any()) }.into_any()
    };
    let kw = PyDict::new(py);
    kw.set_item("write", false)?;
    arr.call_method("setflags", (), Some(&kw))?;
    Ok(arr)
}

#[pymethods]
impl World {
    /// Advances `n` fixed steps of `dt`. The GIL is released while stepping (other Python threads
    /// run; they cannot use this world until the steps are done). Raises `SimulationError` when the
    /// world diverges (the world stays at the failing step).
    #[pyo3(signature = (n = 1))]
    fn step(&self, py: Python<'_>, n: u64) -> PyResult<()> {
        let mut guard = self.engine()?;
        let engine: &mut Engine = &mut guard;
        let mut done = 0;
        while done < n {
            let chunk = (n - done).min(SIGNAL_EVERY);
            let result = py.detach(|| tactus::run::in_pool(|| engine.step_n(chunk)));
            if let Err(e) = result {
                return Err(step_error(py, &e));
            }
            done += chunk;
            if let Err(e) = py.check_signals() {
                // Ctrl-C ends a haptic session the CLI's way: zero wrench, device closed.
                engine.close_haptics();
                return Err(e);
            }
        }
        Ok(())
    }

    /// Simulated time, s.
    #[getter]
    fn time(&self) -> PyResult<f64> {
        Ok(self.engine()?.state.time)
    }

    /// Steps taken.
    #[getter]
    fn steps(&self) -> PyResult<u64> {
        Ok(self.engine()?.state.step)
    }

    /// The fixed time step, s.
    #[getter]
    fn dt(&self) -> PyResult<f64> {
        Ok(self.engine()?.model.solver().dt as f64)
    }

    /// Particle spacing, m.
    #[getter]
    fn spacing(&self) -> PyResult<f64> {
        Ok(self.engine()?.model.solver().spacing as f64)
    }

    /// Gravity, m/s².
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(crate::convert::array3(py, self.engine()?.model.solver().gravity.as_dvec3()))
    }

    #[getter]
    fn particle_count(&self) -> PyResult<usize> {
        Ok(self.engine()?.model.particle_count())
    }

    /// Names of the bodies, in `body_ids` order.
    #[getter]
    fn body_names(&self) -> PyResult<Vec<String>> {
        Ok(self.engine()?.model.bodies().iter().map(|b| b.name.clone()).collect())
    }

    /// Particle positions, (N, 3) float32, m.
    #[getter]
    fn positions<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let (ptr, n) = {
            let e = slf.get().engine()?;
            (e.state.position.as_ptr() as *const f32, e.state.position.len())
        };
        unsafe { view(slf, ptr, n, 3) }
    }

    /// Particle velocities, (N, 3) float32, m/s.
    #[getter]
    fn velocities<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let (ptr, n) = {
            let e = slf.get().engine()?;
            (e.state.velocity.as_ptr() as *const f32, e.state.velocity.len())
        };
        unsafe { view(slf, ptr, n, 3) }
    }

    /// Particle densities ρ, (N,) float32, kg/m³.
    #[getter]
    fn densities<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let (ptr, n) = {
            let e = slf.get().engine()?;
            (e.state.density.as_ptr(), e.state.density.len())
        };
        unsafe { view(slf, ptr, n, 0) }
    }

    /// Particle pressures, (N,) float32, Pa (clamped at zero).
    #[getter]
    fn pressures<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let (ptr, n) = {
            let e = slf.get().engine()?;
            (e.state.pressure.as_ptr(), e.state.pressure.len())
        };
        unsafe { view(slf, ptr, n, 0) }
    }

    /// Body index of each particle (into `body_names`), (N,) uint32. Never changes.
    #[getter]
    fn body_ids<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let (ptr, n) = {
            let e = slf.get().engine()?;
            (e.model.particles().body.as_ptr(), e.model.particles().body.len())
        };
        unsafe { view(slf, ptr, n, 0) }
    }

    /// State of matter of each particle: 0 fluid, 1 deformable, 2 rigid, 3 static; (N,) uint8.
    #[getter]
    fn states<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let (ptr, n) = {
            let e = slf.get().engine()?;
            (e.model.particles().state.as_ptr().cast::<u8>(), e.model.particles().state.len())
        };
        unsafe { view(slf, ptr, n, 0) }
    }

    /// Stable id of each particle (its index at creation), (N,) uint32: fluid particles are re-sorted
    /// every few steps, and this follows them.
    #[getter]
    fn particle_ids<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let (ptr, n) = {
            let e = slf.get().engine()?;
            (e.state.particle_id.as_ptr(), e.state.particle_id.len())
        };
        unsafe { view(slf, ptr, n, 0) }
    }

    /// Address of the engine's buffer behind a view (`positions`, `velocities`, `densities`,
    /// `pressures`, `body_ids`, `states`, `particle_ids`): to check that the views are not copies.
    fn buffer_address(&self, name: &str) -> PyResult<usize> {
        let e = self.engine()?;
        Ok(match name {
            "positions" => e.state.position.as_ptr() as usize,
            "velocities" => e.state.velocity.as_ptr() as usize,
            "densities" => e.state.density.as_ptr() as usize,
            "pressures" => e.state.pressure.as_ptr() as usize,
            "body_ids" => e.model.particles().body.as_ptr() as usize,
            "states" => e.model.particles().state.as_ptr() as usize,
            "particle_ids" => e.state.particle_id.as_ptr() as usize,
            _ => return Err(PyValueError::new_err(format!("no particle array is named {name:?}"))),
        })
    }

    /// A body by name (raises KeyError).
    fn body(slf: &Bound<'_, Self>, name: &str) -> PyResult<Body> {
        let index = {
            let mut e = slf.get().engine()?;
            let b = e.body_index(name)?;
            // A probe of a static body needs the forces on its particles (otherwise skipped): they
            // are computed from the next step on (the scene's `output.probes` have them from t = 0).
            e.model.set_probe(b);
            b
        };
        Ok(Body { world: slf.clone().unbind(), index })
    }

    /// Writes one particle frame as `tactus run` does (VTK XML `.vtu`, docs/outputs.md).
    fn write_vtu(&self, path: PathBuf) -> PyResult<()> {
        let e = self.engine()?;
        tactus::run::write_frame(&e.model, &e.state, &path)
            .map_err(|err| PyRuntimeError::new_err(format!("cannot write {}: {err}", path.display())))
    }

    fn __repr__(&self) -> PyResult<String> {
        let e = self.engine()?;
        Ok(format!(
            "tactus.World({} particles, {} bodies, t = {:.6} s, dt = {:.3e} s)",
            e.model.particle_count(),
            e.model.bodies().len(),
            e.state.time,
            e.model.solver().dt
        ))
    }
}
