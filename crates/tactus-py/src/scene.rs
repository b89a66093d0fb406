//! `tactus.Scene`: a scene file, TOML text, or a builder that writes the same TOML. Every form goes
//! through tactus-scene's reader, so the descriptions (and the errors) are the ones `tactus run` gets.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{toml_table, toml_value};
use crate::errors::scene_error;
use crate::world::World;

/// The file name builder scenes are reported under (errors, `summary.json`).
pub const BUILDER_PATH: &str = "<builder>";

enum Source {
    /// Read from a file or text.
    Parsed { scene: tactus_scene::Scene, text: String },
    /// Tables set by `.world()`, `.add_body()`, `.output()` and `.haptics()`.
    Builder { world: toml::Table, bodies: Vec<toml::Table>, output: Option<toml::Table>, haptics: Option<toml::Table> },
}

/// A scene: `Scene.from_file(path)`, `Scene.from_toml(text)`, or `Scene()` with `.world(...)` and
/// `.add_body(...)` (the keys of docs/scenes.md, as keyword arguments).
#[pyclass(module = "tactus", frozen)]
pub struct Scene {
    source: Mutex<Source>,
}

impl Scene {
    /// The checked scene (builders are written as TOML and read).
    pub fn resolve(&self, py: Python<'_>) -> PyResult<tactus_scene::Scene> {
        let s = self.source.lock().unwrap_or_else(|e| e.into_inner());
        match &*s {
            Source::Parsed { scene, .. } => Ok(scene.clone()),
            Source::Builder { .. } => {
                let text = builder_toml(&s);
                drop(s);
                tactus_scene::parse(&text, Path::new(BUILDER_PATH)).map_err(|e| scene_error(py, &e))
            }
        }
    }

    fn with_builder<R>(&self, f: impl FnOnce(&mut toml::Table, &mut Vec<toml::Table>, &mut Option<toml::Table>, &mut Option<toml::Table>) -> R) -> PyResult<R> {
        let mut s = self.source.lock().unwrap_or_else(|e| e.into_inner());
        match &mut *s {
            Source::Builder { world, bodies, output, haptics } => Ok(f(world, bodies, output, haptics)),
            Source::Parsed { .. } => Err(PyTypeError::new_err("a scene read from a file or text cannot be changed; build one with tactus.Scene()")),
        }
    }
}

fn builder_toml(s: &Source) -> String {
    match s {
        Source::Parsed { text, .. } => text.clone(),
        Source::Builder { world, bodies, output, haptics } => {
            let mut doc = toml::Table::new();
            doc.insert("world".into(), toml::Value::Table(world.clone()));
            if let Some(o) = output {
                doc.insert("output".into(), toml::Value::Table(o.clone()));
            }
            if !bodies.is_empty() {
                doc.insert("body".into(), toml::Value::Array(bodies.iter().cloned().map(toml::Value::Table).collect()));
            }
            if let Some(h) = haptics {
                doc.insert("haptics".into(), toml::Value::Table(h.clone()));
            }
            toml::to_string(&doc).expect("a TOML table serializes")
        }
    }
}

fn kwargs_table(kwargs: Option<&Bound<'_, PyDict>>, prefix: &str) -> PyResult<toml::Table> {
    match kwargs {
        Some(d) => toml_table(d, prefix),
        None => Ok(toml::Table::new()),
    }
}

#[pymethods]
impl Scene {
    /// An empty builder: call `.world(spacing=...)` and `.add_body(...)`.
    #[new]
    fn new() -> Self {
        Scene { source: Mutex::new(Source::Builder { world: toml::Table::new(), bodies: Vec::new(), output: None, haptics: None }) }
    }

    /// Reads and checks a scene file (raises `SceneError`).
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let scene = tactus_scene::load(&path).map_err(|e| scene_error(py, &e))?;
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        Ok(Scene { source: Mutex::new(Source::Parsed { scene, text }) })
    }

    /// Checks scene text. `path` names it in errors and resolves relative mesh and trajectory paths
    /// (default `<string>`, relative to the working directory).
    #[staticmethod]
    #[pyo3(signature = (text, path = None))]
    fn from_toml(py: Python<'_>, text: &str, path: Option<PathBuf>) -> PyResult<Self> {
        let path = path.unwrap_or_else(|| PathBuf::from("<string>"));
        let scene = tactus_scene::parse(text, &path).map_err(|e| scene_error(py, &e))?;
        Ok(Scene { source: Mutex::new(Source::Parsed { scene, text: text.to_string() }) })
    }

    /// Sets keys of the `[world]` table (`spacing`, `gravity`, `dt`, `duration`, `domain`, `solver`).
    /// Returns the scene, for chaining.
    #[pyo3(signature = (**kwargs))]
    fn world<'py>(slf: Bound<'py, Self>, kwargs: Option<&Bound<'py, PyDict>>) -> PyResult<Bound<'py, Self>> {
        let t = kwargs_table(kwargs, "world")?;
        slf.get().with_builder(|w, _, _, _| w.extend(t))?;
        Ok(slf)
    }

    /// Appends a `[[body]]`: `name`, `state` (fluid, deformable, rigid, static), `shape` (a dict with
    /// `type`), `position`, `material` (a dict), and any other body key (`rotation`, `velocity`,
    /// `angular_velocity`, `shell`, `open_top`, `color`). Returns the scene.
    #[pyo3(signature = (name, state, shape, position = None, material = None, **kwargs))]
    fn add_body<'py>(
        slf: Bound<'py, Self>,
        name: &str,
        state: &str,
        shape: &Bound<'py, PyAny>,
        position: Option<&Bound<'py, PyAny>>,
        material: Option<&Bound<'py, PyAny>>,
        kwargs: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, Self>> {
        let mut t = toml::Table::new();
        t.insert("name".into(), toml::Value::String(name.into()));
        t.insert("state".into(), toml::Value::String(state.into()));
        t.insert("shape".into(), toml_value(shape, "shape")?);
        if let Some(p) = position {
            t.insert("position".into(), toml_value(p, "position")?);
        }
        if let Some(m) = material {
            t.insert("material".into(), toml_value(m, "material")?);
        }
        for (k, v) in kwargs_table(kwargs, "")? {
            if t.contains_key(&k) {
                return Err(PyValueError::new_err(format!("body key `{k}` given twice")));
            }
            t.insert(k, v);
        }
        slf.get().with_builder(|_, b, _, _| b.push(t))?;
        Ok(slf)
    }

    /// Sets keys of the `[output]` table (`frame_interval`, `probes`). Returns the scene.
    #[pyo3(signature = (**kwargs))]
    fn output<'py>(slf: Bound<'py, Self>, kwargs: Option<&Bound<'py, PyDict>>) -> PyResult<Bound<'py, Self>> {
        let t = kwargs_table(kwargs, "output")?;
        slf.get().with_builder(|_, _, o, _| o.get_or_insert_with(toml::Table::new).extend(t))?;
        Ok(slf)
    }

    /// Sets keys of the `[haptics]` table (`proxy`, `rate_hz`, `stiffness`, ...). Returns the scene.
    #[pyo3(signature = (**kwargs))]
    fn haptics<'py>(slf: Bound<'py, Self>, kwargs: Option<&Bound<'py, PyDict>>) -> PyResult<Bound<'py, Self>> {
        let t = kwargs_table(kwargs, "haptics")?;
        slf.get().with_builder(|_, _, _, h| h.get_or_insert_with(toml::Table::new).extend(t))?;
        Ok(slf)
    }

    /// The scene as TOML text (for a builder, what it writes and the reader checks; error lines
    /// count in this text).
    #[getter]
    fn toml(&self) -> String {
        builder_toml(&self.source.lock().unwrap_or_else(|e| e.into_inner()))
    }

    /// Simulated duration of a run, s (`world.duration`).
    #[getter]
    fn duration(&self, py: Python<'_>) -> PyResult<f64> {
        Ok(self.resolve(py)?.desc.world.duration as f64)
    }

    /// Names of the bodies, in order (their index is the `body_ids` value of their particles).
    #[getter]
    fn bodies(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        Ok(self.resolve(py)?.desc.bodies.iter().map(|b| b.name.clone()).collect())
    }

    /// Samples the bodies and makes the world (raises `SceneError` pointing at the field), stepped by
    /// `backend`: `"cpu"` or `"gpu"` (as `tactus run --backend`; RuntimeError when there is no GPU
    /// adapter or the GPU backend does not implement something the scene uses).
    #[pyo3(signature = (backend = "cpu"))]
    fn build(&self, py: Python<'_>, backend: &str) -> PyResult<World> {
        let choice = crate::world::backend_choice(backend)?;
        let scene = self.resolve(py)?;
        World::from_scene(py, &scene, choice)
    }

    fn __repr__(&self) -> String {
        match &*self.source.lock().unwrap_or_else(|e| e.into_inner()) {
            Source::Parsed { scene, .. } => format!("tactus.Scene({:?}, {} bodies)", scene.path.display().to_string(), scene.desc.bodies.len()),
            Source::Builder { bodies, .. } => format!("tactus.Scene(<builder>, {} bodies)", bodies.len()),
        }
    }
}
