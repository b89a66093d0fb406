//! `tactus.Body`: one body of a world: pose, velocity, the interaction force and torque (the probe
//! signal of `forces.csv`), an applied wrench, and material changes within the stability limits.

use glam::{DQuat, DVec3};
use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use tactus_core::{ExternalWrench, MatterState};

use crate::convert::{array3, array4, vec3};
use crate::world::{lock, Engine, World};

#[pyclass(module = "tactus", frozen)]
pub struct Body {
    pub world: Py<World>,
    pub index: usize,
}

impl Body {
    fn with<R>(&self, py: Python<'_>, f: impl FnOnce(&mut Engine, usize) -> PyResult<R>) -> PyResult<R> {
        let world = self.world.bind(py).get();
        let mut e = lock(&world.engine)?;
        f(&mut e, self.index)
    }
}

#[pymethods]
impl Body {
    #[getter]
    fn name(&self, py: Python<'_>) -> PyResult<String> {
        self.with(py, |e, b| Ok(e.model().bodies()[b].name.clone()))
    }

    /// `fluid`, `deformable`, `rigid` or `static`.
    #[getter]
    fn state(&self, py: Python<'_>) -> PyResult<&'static str> {
        self.with(py, |e, b| Ok(e.model().bodies()[b].state.name()))
    }

    /// Index of the body (its particles' `body_ids` value).
    #[getter]
    fn index(&self) -> usize {
        self.index
    }

    /// Mass, kg.
    #[getter]
    fn mass(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |e, b| Ok(e.model().bodies()[b].particles.clone().map(|i| e.model().particles().mass[i] as f64).sum()))
    }

    /// Centre of mass (rigid) or centroid of the particles, m, world frame: as `forces.csv`'s `pos_*`.
    #[getter]
    fn position<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let p = self.with(py, |e, b| {
            e.state_of(b);
            Ok(tactus::run::body_position(e.model(), e.state(), b))
        })?;
        Ok(array3(py, p))
    }

    /// Orientation (x, y, z, w): a rigid body's body frame to the world; identity for other bodies.
    #[getter]
    fn orientation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.with(py, |e, b| Ok(e.model().bodies()[b].rigid.map_or(DQuat::IDENTITY, |k| e.state().rigids[k].orientation)))?;
        Ok(array4(py, q))
    }

    /// Linear velocity of the centre of mass (rigid) or mean particle velocity, m/s.
    #[getter]
    fn velocity<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = self.with(py, |e, b| {
            Ok(match e.model().bodies()[b].rigid {
                Some(k) => e.state().rigids[k].velocity,
                None => {
                    let r = e.model().bodies()[b].particles.clone();
                    let n = r.len().max(1) as f64;
                    e.state_of(b).velocity[r].iter().fold(DVec3::ZERO, |a, v| a + v.as_dvec3()) / n
                }
            })
        })?;
        Ok(array3(py, v))
    }

    /// Angular velocity of a rigid body, rad/s (zero for other bodies).
    #[getter]
    fn angular_velocity<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let w = self.with(py, |e, b| Ok(e.model().bodies()[b].rigid.map_or(DVec3::ZERO, |k| e.state().rigids[k].angular_velocity)))?;
        Ok(array3(py, w))
    }

    /// Interaction force on the body from all other bodies, N (no gravity, no applied or haptic
    /// wrench; eq. 8-9). For a static body, computed from the first step after `world.body()` unless
    /// it is in the scene's `output.probes`.
    #[getter]
    fn force<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let f = self.with(py, |e, b| Ok(e.state().body_force[b]))?;
        Ok(array3(py, f))
    }

    /// Interaction torque about the centre of mass (rigid) or centroid, N·m.
    #[getter]
    fn torque<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let t = self.with(py, |e, b| Ok(e.state().body_torque[b]))?;
        Ok(array3(py, t))
    }

    /// Applies `force` (N) and `torque` (N·m, about the centre of mass), world frame, to a rigid body
    /// at every following step until changed; `apply_wrench((0, 0, 0))` removes it.
    #[pyo3(signature = (force, torque = None))]
    fn apply_wrench(&self, py: Python<'_>, force: &Bound<'_, PyAny>, torque: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let force = vec3(force, "force")?;
        let torque = match torque {
            Some(t) => vec3(t, "torque")?,
            None => DVec3::ZERO,
        };
        self.with(py, |e, b| {
            let body = &e.model().bodies()[b];
            if body.state != MatterState::Rigid {
                return Err(PyTypeError::new_err(format!("body {:?} is {}: a wrench can only be applied to a rigid body", body.name, body.state.name())));
            }
            // Held by the driver, which adds it to every step's inputs before the device wrench.
            let wrench = (force != DVec3::ZERO || torque != DVec3::ZERO).then_some(ExternalWrench { body: b, force, torque });
            e.driver.set_applied_wrench(b, wrench);
            Ok(())
        })
    }

    /// Sets the viscosity μ, Pa·s (refused above the limit of the world's dt: `max_viscosity`).
    fn set_viscosity(&self, py: Python<'_>, mu: f32) -> PyResult<()> {
        self.with(py, |e, b| e.model_mut().set_viscosity(b, mu).map_err(PyValueError::new_err))
    }

    /// Sets a deformable body's Young's modulus E (Pa) and Poisson ratio ν (refused above the elastic
    /// stability limit of the world's dt: `max_young_modulus(nu)`).
    fn set_elasticity(&self, py: Python<'_>, young_modulus: f32, poisson_ratio: f32) -> PyResult<()> {
        self.with(py, |e, b| e.model_mut().set_elasticity(b, young_modulus, poisson_ratio).map_err(PyValueError::new_err))
    }

    /// The largest viscosity the world's dt allows for this body, Pa·s (the viewer's slider range).
    #[getter]
    fn max_viscosity(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |e, b| Ok(e.model().max_stable_viscosity(b) as f64))
    }

    /// The largest Young's modulus the world's dt allows with Poisson ratio `nu`, Pa (0 when not
    /// deformable).
    fn max_young_modulus(&self, py: Python<'_>, nu: f32) -> PyResult<f64> {
        self.with(py, |e, b| Ok(e.model().max_stable_young_modulus(b, nu) as f64))
    }

    /// The current material: density, viscosity, young_modulus, poisson_ratio.
    #[getter]
    fn material(&self, py: Python<'_>) -> PyResult<std::collections::BTreeMap<&'static str, f64>> {
        self.with(py, |e, b| {
            let m = e.model().bodies()[b].material;
            Ok([("density", m.density), ("viscosity", m.viscosity), ("young_modulus", m.young_modulus), ("poisson_ratio", m.poisson_ratio)]
                .into_iter()
                .map(|(k, v)| (k, v as f64))
                .collect())
        })
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        self.with(py, |e, b| Ok(format!("tactus.Body({:?}, {})", e.model().bodies()[b].name, e.model().bodies()[b].state.name())))
    }
}
