//! `tactus render`: simulate a scene headless and write rendered frames (PNG) and an animated preview
//! (MP4 when `ffmpeg` is on PATH, else GIF). [`FrameRecorder`] is the part a run loop can reuse
//! (`tactus run --render`).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use glam::Vec3;
use tactus_core::{MatterState, Model, SceneDesc, State};
use tactus_render::{
    BodyKind, BodyStyle, BodyTable, Camera, DeviceFrame, DeviceParticles, Frame, RenderParticles, Renderer, WallMode,
};

use crate::driver::progress::Progress;
use crate::driver::schedule::{step_count, Schedule, Spacing};
use crate::driver::{make_backend_drawn, BackendChoice, Driver, DriverError, DriverOptions, Observer, Tick};
use crate::surfaces::{rigid_poses, BodySurfaces, DeviceDraw};

/// How bodies are drawn (`--particles`, `--walls`, `--scale`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderStyle {
    /// Every body as its particles instead of surfaces.
    pub particles: bool,
    /// The camera-facing parts of container walls (static shells).
    pub walls: WallMode,
    /// Render at this fraction of the output size and scale the frame up (software drivers), in (0, 1].
    pub scale: f32,
}

impl Default for RenderStyle {
    fn default() -> Self {
        Self { particles: false, walls: WallMode::Translucent, scale: 1.0 }
    }
}

/// Parses `--walls`: solid, translucent or hidden.
pub fn parse_walls(s: &str) -> Result<WallMode, String> {
    WallMode::from_name(s).ok_or_else(|| format!("--walls '{s}': expected solid, translucent or hidden"))
}

/// Parses a render scale in (0, 1].
pub fn parse_scale(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v > 0.0 && v <= 1.0 => Ok(v),
        _ => Err(format!("render scale '{s}': expected a number in (0, 1], e.g. 0.5")),
    }
}

/// Whether a body is a container wall (a static shell): cut away where it faces the camera.
pub fn is_wall(desc: &SceneDesc, model: &Model, b: usize) -> bool {
    model.bodies()[b].state == MatterState::Static && desc.bodies.get(b).is_some_and(|d| d.fill.shell_thickness.is_some())
}

/// Preview frames are scaled down to at most this width (GIF and MP4 alike).
const PREVIEW_MAX_WIDTH: u32 = 480;

/// The render style of each body of a model: colour from the scene, kind from its state of matter.
pub fn body_table(model: &Model) -> BodyTable {
    BodyTable {
        bodies: model
            .bodies()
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
        particle_radius: model.solver().spacing * 0.5,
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

/// The camera of `--camera SPEC` (`"ex,ey,ez,tx,ty,tz[,fov_deg]"`), or by default one that frames all
/// particles of `state`, seen from the front, right and above, raised as far as needed to look over
/// static bodies at the moving ones. Bodies for which `see_through` is true (container walls that are cut
/// away) hide nothing.
pub fn scene_camera(
    model: &Model,
    state: &State,
    aspect: f32,
    spec: Option<&str>,
    see_through: &dyn Fn(usize) -> bool,
) -> Result<Camera, String> {
    let (lo, hi) = particle_bounds(&state.position);
    match spec {
        Some(spec) => Camera::parse(spec, (hi - lo).length() * 0.5),
        None => {
            let (mut focus, mut occluders) = (Vec::new(), Vec::new());
            for (p, &b) in state.position.iter().zip(model.particles().body) {
                if model.bodies()[b as usize].state == MatterState::Static {
                    if !see_through(b as usize) {
                        occluders.push(*p);
                    }
                } else {
                    focus.push(*p);
                }
            }
            Ok(Camera::framing_unoccluded(lo, hi, aspect, &focus, &occluders, model.solver().spacing * 0.5))
        }
    }
}

/// Renders frames of a running simulation at a fixed frame rate of simulated time into `DIR/frame_NNNNN.png`,
/// then an animated preview of them. As an [`Observer`] of the driver it renders every frame due.
pub struct FrameRecorder {
    renderer: Renderer,
    bodies: BodyTable,
    surfaces: BodySurfaces,
    camera: Camera,
    dir: PathBuf,
    fps: f64,
    /// Frame k at k / fps.
    schedule: Schedule,
    size: (u32, u32),
    frames: Vec<PathBuf>,
    /// Wall time spent rendering and writing frames as an observer, s.
    render_seconds: f64,
    /// The preview is made by ffmpeg from the PNG files at the end.
    ffmpeg: bool,
    /// Without ffmpeg: the GIF preview, written frame by frame (nothing is held in memory).
    gif: Option<GifWriter>,
    /// Frames drawn from a GPU backend's buffers ([`FrameRecorder::draw_from`]); None: from the synced host
    /// state.
    device: Option<DeviceDraw>,
}


impl FrameRecorder {
    /// `camera`: `None` frames all particles of `state` (seen from the front, right and above, raised as far
    /// as needed to look over static bodies at the moving ones; walls that are cut away hide nothing);
    /// else `"ex,ey,ez,tx,ty,tz[,fov_deg]"`. `desc`: the scene the model was built from (the bodies'
    /// shapes).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        desc: &SceneDesc,
        model: &Model,
        state: &State,
        dir: &Path,
        fps: f64,
        size: (u32, u32),
        camera: Option<&str>,
        style: &RenderStyle,
    ) -> Result<Self, String> {
        if !(fps.is_finite() && fps > 0.0 && fps <= 1000.0) {
            return Err(format!("--fps must be in (0, 1000], got {fps}"));
        }
        if !(style.scale > 0.0 && style.scale <= 1.0) {
            return Err(format!("render scale must be in (0, 1], got {}", style.scale));
        }
        let cut_away = !style.particles && style.walls != WallMode::Solid;
        let see_through = |b: usize| cut_away && is_wall(desc, model, b);
        let camera = scene_camera(model, state, size.0 as f32 / size.1 as f32, camera, &see_through)?;
        let scaled = |v: u32| ((v as f32 * style.scale).round() as u32).max(1);
        let mut renderer = Renderer::new_headless(scaled(size.0), scaled(size.1)).map_err(|e| e.to_string())?;
        renderer.settings.show_particles = style.particles;
        renderer.settings.walls = style.walls;
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let ffmpeg = ffmpeg_available();
        let gif = if ffmpeg { None } else { Some(GifWriter::create(&dir.join("preview.gif"), fps)?) };
        Ok(Self {
            renderer,
            bodies: body_table(model),
            surfaces: BodySurfaces::new(desc, model, state),
            camera,
            dir: dir.to_path_buf(),
            fps,
            schedule: Schedule::new(Spacing::Rate(fps)),
            size,
            frames: Vec::new(),
            render_seconds: 0.0,
            ffmpeg,
            gif,
            device: None,
        })
    }

    /// Draws the frames from now on from the particle buffers of the GPU backend that `source` comes from,
    /// on its device, with no read-back of the particle arrays: the renderer is made again on that device
    /// (same size and settings). The skinned deformable surfaces are deformed on the device too (with
    /// their tears): nothing is read back per frame.
    pub fn draw_from(&mut self, source: tactus_gpu::DrawSource) -> Result<(), String> {
        let (w, h) = self.renderer.size();
        let settings = self.renderer.settings;
        let format = self.renderer.output_format();
        let mut renderer = Renderer::on_device(source.device.clone(), source.queue.clone(), w, h, format)
            .map_err(|e| e.to_string())?;
        renderer.settings = settings;
        self.renderer = renderer;
        self.device = Some(DeviceDraw::new(source));
        Ok(())
    }

    /// Whether frames are drawn from a GPU backend's buffers ([`FrameRecorder::draw_from`]).
    pub fn draws_from_device(&self) -> bool {
        self.device.is_some()
    }

    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    /// Wall time spent in [`Observer::observe`] (rendering, read-back, PNG), s.
    pub fn render_seconds(&self) -> f64 {
        self.render_seconds
    }

    /// Renders `state` as the next frame.
    pub fn capture(&mut self, model: &Model, state: &State) -> Result<(), String> {
        let pixels = self.draw_host(model, state)?;
        self.save(pixels)
    }

    /// The frame of `state` (its particle arrays current, e.g. after `sync()`) as RGBA8 rows.
    pub fn draw_host(&mut self, model: &Model, state: &State) -> Result<Vec<u8>, String> {
        let particles = RenderParticles { positions: &state.position, body: model.particles().body };
        if self.renderer.settings.show_particles {
            self.renderer.render(&particles, &self.bodies, &self.camera)
        } else {
            self.surfaces.update(model.particles().rest_position, &state.position, &state.rotation);
            let poses = rigid_poses(state);
            let surfaces = self.surfaces.instances(&poses);
            let frame = Frame { particles, surfaces: &surfaces, edges: self.surfaces.edges() };
            self.renderer.render_frame(&frame, &self.bodies, &self.camera)
        }
        .map_err(|e| e.to_string())
    }

    /// The frame drawn from the GPU backend's buffers ([`FrameRecorder::draw_from`]; else as
    /// [`FrameRecorder::draw_host`]). `state`: the host state, whose rigid poses are current after every
    /// step; its particle arrays are not read.
    pub fn draw_device(&mut self, model: &Model, state: &State) -> Result<Vec<u8>, String> {
        let Some(d) = &self.device else { return self.draw_host(model, state) };
        let no_edges = RenderParticles { positions: &[], body: &[] };
        if self.renderer.settings.show_particles {
            let particles = DeviceParticles { positions: &d.source.position, body: model.particles().body };
            let frame = DeviceFrame { particles, surfaces: &[], edges: no_edges, skins: &[] };
            return self.renderer.render_device(&frame, &self.bodies, &self.camera).map_err(|e| e.to_string());
        }
        let particles = DeviceParticles { positions: &d.source.position, body: model.particles().body };
        let poses = rigid_poses(state);
        let (surfaces, skins) = d.surfaces(&self.surfaces, &poses);
        // (The torn edges are the device skins' own: none from the host.)
        let frame = DeviceFrame { particles, surfaces: &surfaces, edges: no_edges, skins: &skins };
        self.renderer.render_device(&frame, &self.bodies, &self.camera).map_err(|e| e.to_string())
    }

    /// Writes `pixels` (the renderer's size) as the next frame's PNG and the preview.
    fn save(&mut self, pixels: Vec<u8>) -> Result<(), String> {
        let path = self.dir.join(format!("frame_{:05}.png", self.frames.len()));
        let (w, h) = self.renderer.size();
        let mut img = image::RgbaImage::from_raw(w, h, pixels).expect("renderer returns w*h*4 bytes");
        if (w, h) != self.size {
            img = image::imageops::resize(&img, self.size.0, self.size.1, image::imageops::FilterType::Triangle);
        }
        img.save(&path).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        if let Some(gif) = &mut self.gif {
            gif.push(&preview_frame(&img))?;
        }
        self.frames.push(path);
        Ok(())
    }

    pub fn frames(&self) -> &[PathBuf] {
        &self.frames
    }

    /// Finishes the preview: `DIR/preview.mp4` made by ffmpeg when it is on PATH (from the PNG frames; a
    /// GIF from them if ffmpeg fails), else `DIR/preview.gif`. Returns its path; `None` without frames.
    pub fn finish(self) -> Result<Option<PathBuf>, String> {
        if self.frames.is_empty() {
            if let Some(gif) = self.gif {
                let path = gif.path.clone();
                drop(gif);
                let _ = std::fs::remove_file(path);
            }
            return Ok(None);
        }
        if let Some(gif) = self.gif {
            return gif.finish().map(Some);
        }
        debug_assert!(self.ffmpeg);
        if let Some(mp4) = ffmpeg_preview(&self.dir, self.fps) {
            return Ok(Some(mp4));
        }
        gif_from_pngs(&self.dir.join("preview.gif"), &self.frames, self.fps).map(Some)
    }
}

impl Observer for FrameRecorder {
    fn observe(&mut self, tick: &mut Tick<'_>) -> Result<(), String> {
        let t = std::time::Instant::now();
        let mut result = Ok(());
        while result.is_ok() && self.schedule.take(tick.state().time, tick.dt()) {
            result = if self.device.is_some() {
                self.draw_device(tick.model(), tick.state()).and_then(|pixels| self.save(pixels))
            } else {
                tick.sync();
                self.capture(tick.model(), tick.state())
            };
        }
        self.render_seconds += t.elapsed().as_secs_f64();
        result
    }
}

fn ffmpeg_available() -> bool {
    Command::new("ffmpeg")
        .arg("-version")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// `DIR/preview.mp4` from `DIR/frame_%05d.png` (H.264, at most [`PREVIEW_MAX_WIDTH`] wide), or `None` if
/// ffmpeg fails.
fn ffmpeg_preview(dir: &Path, fps: f64) -> Option<PathBuf> {
    let path = dir.join("preview.mp4");
    let scale = format!("scale='min({PREVIEW_MAX_WIDTH},iw)':-2,pad=ceil(iw/2)*2:ceil(ih/2)*2");
    let ok = Command::new("ffmpeg")
        .args(["-y", "-loglevel", "error", "-framerate"])
        .arg(format!("{fps}"))
        .arg("-i")
        .arg(dir.join("frame_%05d.png"))
        .args(["-vf", &scale, "-c:v", "libx264", "-pix_fmt", "yuv420p"])
        .arg(&path)
        .stdin(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    ok.then_some(path)
}

fn preview_frame(img: &image::RgbaImage) -> image::RgbaImage {
    if img.width() <= PREVIEW_MAX_WIDTH {
        return img.clone();
    }
    let h = ((img.height() as u64 * PREVIEW_MAX_WIDTH as u64) / img.width() as u64).max(1) as u32;
    image::imageops::resize(img, PREVIEW_MAX_WIDTH, h, image::imageops::FilterType::Triangle)
}

/// An animated GIF written one frame at a time, looping.
struct GifWriter {
    encoder: image::codecs::gif::GifEncoder<std::io::BufWriter<std::fs::File>>,
    path: PathBuf,
    delay: image::Delay,
}

impl GifWriter {
    fn create(path: &Path, fps: f64) -> Result<Self, String> {
        let err = |e: &dyn std::fmt::Display| format!("cannot write {}: {e}", path.display());
        let file = std::fs::File::create(path).map_err(|e| err(&e))?;
        let mut encoder = image::codecs::gif::GifEncoder::new_with_speed(std::io::BufWriter::new(file), 20);
        encoder.set_repeat(image::codecs::gif::Repeat::Infinite).map_err(|e| err(&e))?;
        // GIF delays are whole hundredths of a second.
        let delay = image::Delay::from_numer_denom_ms(((100.0 / fps).round().max(1.0) * 10.0) as u32, 1);
        Ok(Self { encoder, path: path.to_path_buf(), delay })
    }

    fn push(&mut self, frame: &image::RgbaImage) -> Result<(), String> {
        self.encoder
            .encode_frame(image::Frame::from_parts(frame.clone(), 0, 0, self.delay))
            .map_err(|e| format!("cannot write {}: {e}", self.path.display()))
    }

    /// Writes the trailer and flushes (image 0.24's encoder does both when dropped; their errors are not
    /// reported, so the file is checked for its trailer byte).
    fn finish(self) -> Result<PathBuf, String> {
        let path = self.path.clone();
        drop(self.encoder);
        let last = (|| -> std::io::Result<u8> {
            use std::io::{Read, Seek, SeekFrom};
            let mut f = std::fs::File::open(&path)?;
            f.seek(SeekFrom::End(-1))?;
            let mut b = [0u8];
            f.read_exact(&mut b)?;
            Ok(b[0])
        })()
        .map_err(|e| format!("cannot read back {}: {e}", path.display()))?;
        if last != 0x3B {
            return Err(format!("{} was not written completely", path.display()));
        }
        Ok(path)
    }
}

/// A GIF preview from PNG frames on disk.
fn gif_from_pngs(path: &Path, frames: &[PathBuf], fps: f64) -> Result<PathBuf, String> {
    let mut gif = GifWriter::create(path, fps)?;
    for f in frames {
        let img = image::open(f).map_err(|e| format!("cannot read {}: {e}", f.display()))?.to_rgba8();
        gif.push(&preview_frame(&img))?;
    }
    gif.finish()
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
    style: &RenderStyle,
) -> Result<(), String> {
    let report = render_scene(scene_path, out, duration, fps, size, camera.as_deref(), style)?;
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

/// [`render_command`] without the message: returns the report. The step loop runs on a rayon worker
/// (`run::in_pool`).
pub fn render_scene(
    scene_path: &Path,
    out: &Path,
    duration: Option<f64>,
    fps: f64,
    size: (u32, u32),
    camera: Option<&str>,
    style: &RenderStyle,
) -> Result<RenderReport, String> {
    crate::run::in_pool(|| render_scene_here(scene_path, out, duration, fps, size, camera, style))
}

fn render_scene_here(
    scene_path: &Path,
    out: &Path,
    duration: Option<f64>,
    fps: f64,
    size: (u32, u32),
    camera: Option<&str>,
    style: &RenderStyle,
) -> Result<RenderReport, String> {
    let scene = tactus_scene::load(scene_path).map_err(|e| e.to_string())?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let (model, state) = scene.build().map_err(|e| e.to_string())?;
    let steps = step_count(duration.unwrap_or(scene.desc.world.duration as f64), model.solver().dt)?;
    let mut recorder = FrameRecorder::new(&scene.desc, &model, &state, out, fps, size, camera, style)?;
    let mut progress = Progress::new(steps, model.solver().dt as f64, true);
    let (backend, source) = make_backend_drawn(model, state, BackendChoice::chosen(), None)?;
    // On the GPU the frames are drawn from the backend's buffers, unless TACTUS_RENDER_SYNC=1 asks for the
    // read-back path (for comparison: docs/gpu.md).
    if let Some(source) = source.filter(|_| std::env::var_os("TACTUS_RENDER_SYNC").is_none_or(|v| v != "1")) {
        recorder.draw_from(source)?;
    }
    let adapter = recorder.renderer().info().adapter_name.clone();
    let mut driver = Driver::new(backend, DriverOptions::until(steps));
    let mut outcome = driver.start(&mut [&mut recorder]).map_err(DriverError::Output);
    if outcome.is_ok() {
        outcome = driver.run(&mut [&mut recorder, &mut progress]).map(|_| ());
    }
    progress.finish();
    let frames = recorder.frames().len();
    let recorder_seconds = recorder.render_seconds();
    // The frames so far get their preview even when the simulation diverged.
    let preview = recorder.finish()?;
    outcome.map_err(|e| format!("{e} (the {frames} frames before it are in {})", out.display()))?;
    Ok(RenderReport {
        frames,
        steps: driver.state().step,
        preview,
        seconds_per_frame: recorder_seconds / frames.max(1) as f64,
        adapter,
    })
}

/// `tactus bench --render`: frame time of the renderer for `particles` particles (a synthetic scene with
/// all media) at `size`, mean over `frames` frames after a warm-up, read-back included. Returns the report
/// line.
pub fn bench_render_command(particles: usize, size: (u32, u32), frames: u32) -> Result<String, String> {
    let r = tactus_render::bench::bench(particles, size.0, size.1, frames).map_err(|e| e.to_string())?;
    Ok(format!(
        "render: {} particles at {}x{}: {:.1} ms/frame ({:.1} fps), fastest {:.1} ms, {} frames on {}{}",
        r.particles,
        r.width,
        r.height,
        r.mean_ms,
        r.fps(),
        r.min_ms,
        r.frames,
        r.adapter,
        if r.software { " (software rasterizer)" } else { "" }
    ))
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
    fn bench_reports_a_frame_time() {
        let line = bench_render_command(2_000, (64, 48), 2).unwrap_or_else(|e| {
            panic!("{e}\n(the renderer needs a Vulkan driver: apt-get install -y mesa-vulkan-drivers)")
        });
        assert!(line.starts_with("render: ") && line.contains("at 64x48") && line.contains("ms/frame"), "{line}");
    }

    #[test]
    fn gif_from_pngs_has_every_frame_downscaled() {
        use image::AnimationDecoder;
        let dir = std::env::temp_dir().join(format!("tactus-gif-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let frames: Vec<PathBuf> = (0..3u8)
            .map(|k| {
                let path = dir.join(format!("frame_{k:05}.png"));
                image::RgbaImage::from_pixel(960, 540, image::Rgba([80 * k, 0, 200, 255])).save(&path).unwrap();
                path
            })
            .collect();
        let gif = gif_from_pngs(&dir.join("preview.gif"), &frames, 25.0).unwrap();
        let file = std::io::BufReader::new(std::fs::File::open(&gif).unwrap());
        let decoded = image::codecs::gif::GifDecoder::new(file).unwrap().into_frames().collect_frames().unwrap();
        assert_eq!(decoded.len(), 3);
        assert_eq!(decoded[0].buffer().dimensions(), (PREVIEW_MAX_WIDTH, 270));
        assert_eq!(decoded[0].delay().numer_denom_ms(), (40, 1));
        let c = decoded[2].buffer().get_pixel(10, 10).0;
        assert!((c[0] as i32 - 160).abs() < 12 && c[2] > 180, "{c:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bounds_skip_non_finite_positions() {
        let (lo, hi) = particle_bounds(&[Vec3::new(1.0, 2.0, 3.0), Vec3::NAN, Vec3::new(-1.0, 0.0, 5.0)]);
        assert_eq!((lo, hi), (Vec3::new(-1.0, 0.0, 3.0), Vec3::new(1.0, 2.0, 5.0)));
        assert_eq!(particle_bounds(&[]), (Vec3::splat(-0.5), Vec3::splat(0.5)));
    }
}
