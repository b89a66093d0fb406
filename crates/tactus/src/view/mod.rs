//! `tactus view SCENE`: the interactive viewer (paper section 4.2 on screen, section 4.1 in the hand).
//!
//! Three threads: the window ([`window`], main thread: events, rendering, the egui panel), the
//! simulation ([`session`]: steps in real time, obeys pause, step, reset and material changes) and the
//! haptic loop (tactus-haptics, 1 kHz). Without `--device` the mouse is a 6-DoF pseudo-device
//! ([`tactus_haptics::PointerDevice`]) whose target follows the gestures of [`gesture`], coupled to the
//! proxy by the same virtual coupling as a real device.
//!
//! The window paces its frames ([`pacing`]): the simulation and the haptic loop come first.
//!
//! [`session`], [`gesture`] and [`pacing`] need no window and are always built; the window needs the
//! `viewer` feature (on by default).

pub mod gesture;
#[cfg(feature = "viewer")]
mod gfx;
pub mod pacing;
#[cfg(feature = "viewer")]
pub mod panel;
pub mod session;
#[cfg(feature = "viewer")]
mod shared_gpu;
#[cfg(feature = "viewer")]
pub mod window;

use std::path::PathBuf;

use session::SimTotals;

/// Mesa's software Vulkan driver (lavapipe, llvmpipe underneath) rasterizes on `LP_NUM_THREADS` threads,
/// by default one a core. In the viewer the simulation's pool has all cores but one (with a proxy) and
/// the haptic loop its own thread, so the software renderer is given one rasterizer thread: while it
/// draws, it then competes with the simulation for one core, not two (docs/rendering.md, *Frame
/// pacing*). A value already set is left alone; other drivers ignore the variable.
///
/// Call before any thread that might read the environment is started (it changes the process
/// environment): `tactus view` calls it before the window, the simulation and the haptic thread.
pub fn limit_software_renderer() {
    if std::env::var_os("LP_NUM_THREADS").is_none() {
        std::env::set_var("LP_NUM_THREADS", "1");
    }
}

/// Options of `tactus view`.
#[derive(Clone, Debug)]
pub struct ViewOptions {
    /// `--device`: a real or network device drives the proxy; None: the mouse does (when there is a proxy).
    pub device: Option<String>,
    /// `--proxy`: the rigid body the mouse or device drives (default: the scene's `[haptics]` proxy).
    pub proxy: Option<String>,
    /// Inner size of the window, pixels.
    pub size: (u32, u32),
    pub camera: Option<String>,
    /// Start paused.
    pub paused: bool,
    /// Close after this many wall seconds (with `screenshot`: the last frame is saved first).
    pub exit_after: Option<f64>,
    /// Save the window's last frame (scene and panel, as presented) as PNG.
    pub screenshot: Option<PathBuf>,
    /// `--max-fps`, `--min-fps`, `--render-scale` (the largest fraction of the window's resolution the
    /// scene is drawn at) and `--min-render-scale`: the frame pacing's limits.
    pub pacing: pacing::PacingLimits,
    /// `--walls`: how the camera-facing container walls start out (key W cycles).
    pub walls: tactus_render::WallMode,
}

/// What a closed viewer reports.
#[derive(Clone, Debug)]
pub struct ViewReport {
    pub frames: u64,
    pub mean_frame_ms: f64,
    /// Wall seconds from the first frame to the close.
    pub window_s: f64,
    /// The frame rate aimed at and the render scale at the close (the pacing's last choice).
    pub paced_fps: f64,
    pub render_scale: f32,
    pub totals: SimTotals,
    pub adapter: String,
    pub screenshot: Option<PathBuf>,
    /// The proxy's name and its centre of mass in the first and the last frame drawn.
    pub proxy: Option<(String, glam::DVec3, glam::DVec3)>,
}
