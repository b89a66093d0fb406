//! `forces.csv`: one row per probe per observation (docs/outputs.md).

use std::path::{Path, PathBuf};

use super::observer::{Observer, Tick};
use crate::output::csv::CsvWriter;
use crate::run::{body_position, FORCES_HEADER};

/// Writes the interaction force and torque on each probe body and its position (centre of mass of a
/// rigid body; the centroid of its particles otherwise, which reads the particle arrays).
pub struct ProbeCsv {
    probes: Vec<usize>,
    /// Whether a probe is not rigid: its position is a centroid of particles.
    needs_particles: bool,
    csv: CsvWriter,
    path: PathBuf,
}

fn io_err(path: &Path, e: std::io::Error) -> String {
    format!("cannot write {}: {e}", path.display())
}

impl ProbeCsv {
    /// Creates `path` with the header; `probes`: body indices of `model`.
    pub fn create(path: &Path, model: &tactus_core::Model, probes: Vec<usize>) -> Result<Self, String> {
        let csv = CsvWriter::create(path, &FORCES_HEADER).map_err(|e| io_err(path, e))?;
        let needs_particles = probes.iter().any(|&b| model.bodies()[b].rigid.is_none());
        Ok(ProbeCsv { probes, needs_particles, csv, path: path.to_path_buf() })
    }

    /// Flushes the rows written so far.
    pub fn flush(&mut self) -> Result<(), String> {
        self.csv.flush().map_err(|e| io_err(&self.path, e))
    }
}

impl Observer for ProbeCsv {
    fn observe(&mut self, tick: &mut Tick<'_>) -> Result<(), String> {
        if self.needs_particles {
            tick.sync();
        }
        let (model, state) = (tick.model(), tick.state());
        for &b in &self.probes {
            let (f, t, p) = (state.body_force[b], state.body_torque[b], body_position(model, state, b));
            self.csv
                .row_with_label(&model.bodies()[b].name, &[state.time, f.x, f.y, f.z, t.x, t.y, t.z, p.x, p.y, p.z])
                .map_err(|e| io_err(&self.path, e))?;
        }
        Ok(())
    }
}
