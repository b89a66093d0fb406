//! `tactus.SceneError` and `tactus.SimulationError`: the CLI's messages, with the places as attributes.

use pyo3::exceptions::{PyException, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use tactus_core::StepError;

pyo3::create_exception!(
    tactus,
    SceneError,
    PyException,
    "A scene that cannot be read or built. `str(e)` is the CLI's message; attributes `file`, `line`, \
     `column` (1-based, None when the problem has no place in the file), `field` (dotted, as in the file) \
     and `message`."
);
pyo3::create_exception!(
    tactus,
    SimulationError,
    PyException,
    "A diverged step. `str(e)` is the CLI's message; attributes `body`, `particle_id` (stable id, None \
     when no single particle is to blame), `step`, `time` and `reason`."
);

pub fn scene_error(py: Python<'_>, e: &tactus_scene::SceneError) -> PyErr {
    let err = SceneError::new_err(e.to_string());
    let v = err.value(py);
    let set = || -> PyResult<()> {
        v.setattr("file", e.file.display().to_string())?;
        v.setattr("line", e.line)?;
        v.setattr("column", e.column)?;
        v.setattr("field", e.field.clone())?;
        v.setattr("message", e.message.clone())?;
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(other) => other,
    }
}

/// A failed step. `particle` of [`StepError::Diverged`] is already the particle's stable
/// `particle_id` (as written in the VTU frames), and `remedy` says what to change.
pub fn step_error(py: Python<'_>, e: &StepError) -> PyErr {
    match e {
        StepError::Diverged { body, step, time, particle, reason, remedy } => {
            let err = SimulationError::new_err(e.to_string());
            let v = err.value(py);
            let id = *particle;
            let set = || -> PyResult<()> {
                v.setattr("body", body.clone())?;
                v.setattr("particle_id", id)?;
                v.setattr("step", *step)?;
                v.setattr("time", *time)?;
                v.setattr("reason", reason.clone())?;
                v.setattr("remedy", remedy.clone())?;
                Ok(())
            };
            match set() {
                Ok(()) => err,
                Err(other) => other,
            }
        }
        StepError::BadInput(_) => PyValueError::new_err(e.to_string()),
        StepError::Backend { .. } => PyRuntimeError::new_err(e.to_string()),
    }
}
