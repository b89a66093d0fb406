//! `frames/frame_NNNNN.vtu` every `output.frame_interval` simulated seconds and `frames/series.pvd`
//! (docs/outputs.md).

use std::path::{Path, PathBuf};

use tactus_core::{MatterState, Model, State};

use super::observer::{Observer, Tick};
use super::schedule::{Schedule, Spacing};
use crate::output::vtk::{write_pvd, write_vtu, ParticleFrame};

/// One particle frame of the whole world.
pub fn write_frame(model: &Model, state: &State, path: &Path) -> std::io::Result<()> {
    let frame = ParticleFrame {
        time: state.time,
        positions: &state.position,
        velocity: &state.velocity,
        density: &state.density,
        pressure: &state.pressure,
        body: model.particles().body,
        state: MatterState::codes(model.particles().state),
        id: &state.particle_id,
    };
    write_vtu(path, &frame)
}

fn io_err(path: &Path, e: std::io::Error) -> String {
    format!("cannot write {}: {e}", path.display())
}

/// Writes a VTU frame when one is due (at most one per step, at t = 0, Δ, 2Δ, …) and keeps the series
/// file current with every frame, so it lists the frames that exist however the run ends.
pub struct VtuFrames {
    /// None: frames are off (`frame_interval` ≤ 0).
    schedule: Option<Schedule>,
    dir: PathBuf,
    /// Simulated time and file name of each frame written.
    frames: Vec<(f64, String)>,
}

impl VtuFrames {
    /// Frames every `interval` simulated seconds into `dir` (created); none when `interval` ≤ 0.
    pub fn create(dir: &Path, interval: f64) -> Result<Self, String> {
        let schedule = (interval > 0.0).then(|| Schedule::new(Spacing::Interval(interval)));
        if schedule.is_some() {
            std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
        }
        Ok(VtuFrames { schedule, dir: dir.to_path_buf(), frames: Vec::new() })
    }

    /// The frames written so far: simulated time and file name.
    pub fn frames(&self) -> &[(f64, String)] {
        &self.frames
    }

    /// Writes the series file (again) with every frame written; nothing when frames are off.
    pub fn finish(&self) -> Result<(), String> {
        if self.schedule.is_some() {
            let pvd = self.dir.join("series.pvd");
            write_pvd(&pvd, &self.frames).map_err(|e| io_err(&pvd, e))?;
        }
        Ok(())
    }
}

impl Observer for VtuFrames {
    fn observe(&mut self, tick: &mut Tick<'_>) -> Result<(), String> {
        let Some(schedule) = &mut self.schedule else { return Ok(()) };
        if schedule.take_all(tick.state().time, tick.dt()) == 0 {
            return Ok(());
        }
        tick.sync();
        let name = format!("frame_{:05}.vtu", self.frames.len());
        let path = self.dir.join(&name);
        write_frame(tick.model(), tick.state(), &path).map_err(|e| io_err(&path, e))?;
        self.frames.push((tick.state().time, name));
        self.finish()
    }
}
