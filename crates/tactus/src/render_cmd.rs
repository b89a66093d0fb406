//! `tactus render`: simulate a scene headless and write rendered frames (PNG) and an animated preview
//! (MP4 when `ffmpeg` is on PATH, else GIF). [`FrameRecorder`] is the part a run loop can reuse
//! (`tactus run --render`).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use glam::Vec3;
use tactus_core::{step, Inputs, MatterState, Model, State};
use tactus_render::{BodyKind, BodyStyle, BodyTable, Camera, RenderParticles, Renderer};

/// Preview frames are scaled down to at most this width (GIF and MP4 alike).
const PREVIEW_MAX_WIDTH: u32 = 480;

/// The render style of each body of a model: colour from the scene, kind from its state of matter.
pub fn body_table(model: &Model) -> BodyTable {
    BodyTable {
        bodies: model
            .bodies
            .iter()
            .map(|b| BodyStyle {
                color: b.color,
                kind: match b.state {
                    MatterState::Fluid => BodyKind::Fluid,
                    MatterState::Deformable => BodyKind::Deformable,
                    MatterState::Rigid | MatterState::Static => BodyKind::Opaque,
                },
            })
            .collect(),
        particle_radius: model.spacing * 0.5,
    }
}

/// Bounding box of the finite particle positions (a unit box at the origin when there are none).
pub fn particle_bounds(positions: &[Vec3]) -> (Vec3, Vec3) {
    let (lo, hi) = positions
        .iter()
        .filter(|p| p.is_finite())
        .fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    if lo.x > hi.x {
        (Vec3::splat(-0.5), Vec3::splat(0.5))
    } else {
        (lo, hi)
    }
}

/// Parses `WIDTHxHEIGHT`, e.g. `1280x720`.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let err = || format!("size '{s}': expected WIDTHxHEIGHT, e.g. 1280x720");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(err)?;
    let (w, h): (u32, u32) = (w.trim().parse().map_err(|_| err())?, h.trim().parse().map_err(|_| err())?);
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        return Err(format!("size '{s}': width and height must be in 1..=8192"));
    }
    Ok((w, h))
}

/// Renders frames of a running simulation at a fixed frame rate of simulated time into `DIR/frame_NNNNN.png`,
/// then an animated preview of them.
pub struct FrameRecorder {
    renderer: Renderer,
    bodies: BodyTable,
    camera: Camera,
    dir: PathBuf,
    fps: f64,
    size: (u32, u32),
    frames: Vec<PathBuf>,
    /// Downscaled copies of the frames for the GIF preview.
    preview: Vec<image::RgbaImage>,
}

impl FrameRecorder {
    /// `camera`: `None` frames all particles of `state` (seen from the front, right and above, raised as far
    /// as needed to look over static bodies such as tank walls at the moving ones); else
    /// `"ex,ey,ez,tx,ty,tz[,fov_deg]"`.
    pub fn new(
        model: &Model,
        state: &State,
        dir: &Path,
        fps: f64,
        size: (u32, u32),
        camera: Option<&str>,
    ) -> Result<Self, String> {
        if !(fps.is_finite() && fps > 0.0 && fps <= 1000.0) {
            return Err(format!("--fps must be in (0, 1000], got {fps}"));
        }
        let (lo, hi) = particle_bounds(&state.position);
        let camera = match camera {
            Some(spec) => Camera::parse(spec, (hi - lo).length() * 0.5)?,
            None => {
                // Frame everything; look over static walls into what moves.
                let (mut focus, mut occluders) = (Vec::new(), Vec::new());
                for (p, &b) in state.position.iter().zip(&model.particle_body) {
                    if model.bodies[b as usize].state == MatterState::Static {
                        occluders.push(*p);
                    } else {
                        focus.push(*p);
                    }
                }
                let aspect = size.0 as f32 / size.1 as f32;
                Camera::framing_unoccluded(lo, hi, aspect, &focus, &occluders, model.spacing * 0.5)
            }
        };
        let renderer = Renderer::new_headless(size.0, size.1).map_err(|e| e.to_string())?;
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        Ok(Self {
            renderer,
            bodies: body_table(model),
            camera,
            dir: dir.to_path_buf(),
            fps,
            size,
            frames: Vec::new(),
            preview: Vec::new(),
        })
    }

    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    /// Simulated time of the next frame.
    pub fn next_frame_time(&self) -> f64 {
        self.frames.len() as f64 / self.fps
    }

    /// Writes every frame due by `state.time` (frame k is at k / fps; half a time step of slack).
    pub fn capture_due(&mut self, model: &Model, state: &State) -> Result<(), String> {
        while self.next_frame_time() <= state.time + 0.5 * model.dt as f64 {
            self.capture(model, state)?;
        }
        Ok(())
    }

    /// Renders `state` as the next frame.
    pub fn capture(&mut self, model: &Model, state: &State) -> Result<(), String> {
        let particles = RenderParticles { positions: &state.position, body: &model.particle_body };
        let pixels = self.renderer.render(&particles, &self.bodies, &self.camera).map_err(|e| e.to_string())?;
        let path = self.dir.join(format!("frame_{:05}.png", self.frames.len()));
        let img = image::RgbaImage::from_raw(self.size.0, self.size.1, pixels).expect("renderer returns w*h*4 bytes");
        img.save(&path).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        self.preview.push(preview_frame(&img));
        self.frames.push(path);
        Ok(())
    }

    pub fn frames(&self) -> &[PathBuf] {
        &self.frames
    }

    /// Writes the preview: `DIR/preview.mp4` with ffmpeg when it is on PATH (and succeeds), else
    /// `DIR/preview.gif`. Returns its path; `None` without frames.
    pub fn finish(self) -> Result<Option<PathBuf>, String> {
        if self.frames.is_empty() {
            return Ok(None);
        }
        if let Some(mp4) = self.try_ffmpeg() {
            return Ok(Some(mp4));
        }
        let path = self.dir.join("preview.gif");
        write_gif(&path, &self.preview, self.fps)?;
        Ok(Some(path))
    }

    fn try_ffmpeg(&self) -> Option<PathBuf> {
        let available = Command::new("ffmpeg")
            .arg("-version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !available {
            return None;
        }
        let path = self.dir.join("preview.mp4");
        let scale = format!("scale='min({PREVIEW_MAX_WIDTH},iw)':-2,pad=ceil(iw/2)*2:ceil(ih/2)*2");
        let ok = Command::new("ffmpeg")
            .args(["-y", "-loglevel", "error", "-framerate"])
            .arg(format!("{}", self.fps))
            .arg("-i")
            .arg(self.dir.join("frame_%05d.png"))
            .args(["-vf", &scale, "-c:v", "libx264", "-pix_fmt", "yuv420p"])
            .arg(&path)
            .stdin(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        ok.then_some(path)
    }
}

fn preview_frame(img: &image::RgbaImage) -> image::RgbaImage {
    if img.width() <= PREVIEW_MAX_WIDTH {
        return img.clone();
    }
    let h = ((img.height() as u64 * PREVIEW_MAX_WIDTH as u64) / img.width() as u64).max(1) as u32;
    image::imageops::resize(img, PREVIEW_MAX_WIDTH, h, image::imageops::FilterType::Triangle)
}

fn write_gif(path: &Path, frames: &[image::RgbaImage], fps: f64) -> Result<(), String> {
    let file = std::fs::File::create(path).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    let mut encoder = image::codecs::gif::GifEncoder::new_with_speed(std::io::BufWriter::new(file), 20);
    encoder
        .set_repeat(image::codecs::gif::Repeat::Infinite)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    // GIF delays are in hundredths of a second.
    let delay = image::Delay::from_numer_denom_ms((1000.0 / fps).round().max(10.0) as u32, 1);
    for f in frames {
        encoder
            .encode_frame(image::Frame::from_parts(f.clone(), 0, 0, delay))
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    Ok(())
}

/// What [`render_command`] did.
#[derive(Clone, Debug)]
pub struct RenderReport {
    pub frames: usize,
    pub steps: u64,
    pub preview: Option<PathBuf>,
    /// Mean wall time of one rendered frame (render + read-back + PNG), s.
    pub seconds_per_frame: f64,
    pub adapter: String,
}

/// `tactus render SCENE --out DIR [--duration S] [--fps F] [--size WxH] [--camera ...]`: simulates the scene
/// (default duration: the scene's `world.duration`) and writes `DIR/frame_00000.png`, ... at `fps` frames
/// per simulated second, from t = 0 to the end, plus the preview.
pub fn render_command(
    scene_path: &Path,
    out: &Path,
    duration: Option<f64>,
    fps: f64,
    size: (u32, u32),
    camera: Option<String>,
) -> Result<(), String> {
    let report = render_scene(scene_path, out, duration, fps, size, camera.as_deref())?;
    eprintln!(
        "rendered {} frames ({} steps) to {} on {}, {:.0} ms per frame{}",
        report.frames,
        report.steps,
        out.display(),
        report.adapter,
        report.seconds_per_frame * 1e3,
        report.preview.map(|p| format!("; preview {}", p.display())).unwrap_or_default()
    );
    Ok(())
}

/// [`render_command`] without the message: returns the report.
pub fn render_scene(
    scene_path: &Path,
    out: &Path,
    duration: Option<f64>,
    fps: f64,
    size: (u32, u32),
    camera: Option<&str>,
) -> Result<RenderReport, String> {
    let scene = tactus_scene::load(scene_path).map_err(|e| e.to_string())?;
    let (model, mut state) = scene.build().map_err(|e| e.to_string())?;
    let duration = duration.unwrap_or(scene.desc.world.duration as f64);
    if !(duration.is_finite() && duration >= 0.0) {
        return Err(format!("--duration must be a non-negative number of seconds, got {duration}"));
    }
    let mut recorder = FrameRecorder::new(&model, &state, out, fps, size, camera)?;
    let adapter = recorder.renderer().info().adapter_name.clone();
    let steps = (duration / model.dt as f64).round() as u64;
    let inputs = Inputs::default();
    let mut render_time = 0.0;
    let mut timed = |recorder: &mut FrameRecorder, state: &State| -> Result<(), String> {
        let t = std::time::Instant::now();
        recorder.capture_due(&model, state)?;
        render_time += t.elapsed().as_secs_f64();
        Ok(())
    };
    timed(&mut recorder, &state)?;
    while state.step < steps {
        step(&model, &mut state, &inputs).map_err(|e| e.to_string())?;
        timed(&mut recorder, &state)?;
    }
    let frames = recorder.frames().len();
    let preview = recorder.finish()?;
    Ok(RenderReport {
        frames,
        steps: state.step,
        preview,
        seconds_per_frame: render_time / frames.max(1) as f64,
        adapter,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn size_parses_and_rejects_nonsense() {
        assert_eq!(parse_size("1280x720"), Ok((1280, 720)));
        assert_eq!(parse_size("256X192"), Ok((256, 192)));
        assert!(parse_size("1280").is_err());
        assert!(parse_size("0x10").is_err());
        assert!(parse_size("axb").is_err());
    }

    #[test]
    fn bounds_skip_non_finite_positions() {
        let (lo, hi) = particle_bounds(&[Vec3::new(1.0, 2.0, 3.0), Vec3::NAN, Vec3::new(-1.0, 0.0, 5.0)]);
        assert_eq!((lo, hi), (Vec3::new(-1.0, 0.0, 3.0), Vec3::new(1.0, 2.0, 5.0)));
        assert_eq!(particle_bounds(&[]), (Vec3::splat(-0.5), Vec3::splat(0.5)));
    }
}
