//! Renderer for tactus (paper section 4.2, Figure 4).
//!
//! It takes plain data, not the simulation's types: particle positions with a body index each
//! ([`RenderParticles`]), surfaces that stand for some bodies' particles ([`SurfaceInstance`]: a
//! [`SurfaceMesh`] and its pose; [`Skin`] moves a deformable body's surface with its particles), a per-body
//! style table ([`BodyTable`]: colour, kind, particle radius) and a [`Camera`]. Surfaces are shaded opaque
//! with one shadow-mapped key light; container walls facing the camera are cut away ([`WallMode`]).
//! Particles of bodies without a surface are drawn as opaque spheres (rigid, static) or through the
//! screen-space surface path (deformable, fluid): sphere splats into a front depth image, a narrow-range
//! filter of that depth, normals from the smoothed depth. The fluid is composed over the scene with Fresnel
//! reflection, Beer-Lambert absorption by thickness and refraction. Occlusion between media is a depth test
//! against one shared depth buffer.
//!
//! Particles can also come from a buffer on the renderer's device ([`DeviceFrame`], [`Renderer::on_device`]):
//! a GPU simulation's positions are then drawn where they are, with no read-back.
//!
//! [`Renderer::new_headless`] renders into an offscreen texture and reads it back as tightly packed RGBA8
//! rows (top row first), ready for the `image` crate.

pub mod bench;
mod camera;
pub mod mesh;
mod orbit;
mod readback;
mod renderer;
pub mod skin;

pub use camera::Camera;
pub use mesh::{Shell, SurfaceMesh, Tessellation};
pub use orbit::Orbit;
pub use skin::Skin;
pub use readback::Readback;
/// The wgpu this crate draws with (for [`Renderer::from_device`] and [`Renderer::render_into`]).
pub use wgpu;
pub use renderer::{Renderer, RendererInfo};

use glam::{Affine3A, Vec3};

/// Particles to draw: one position and one body index (into [`BodyTable::bodies`]) per particle.
#[derive(Clone, Copy, Debug)]
pub struct RenderParticles<'a> {
    pub positions: &'a [Vec3],
    pub body: &'a [u32],
}

/// One body's surface placed in the world: `mesh` (in the body's frame) moved by `transform` (a rigid
/// body's pose; identity for a surface already in world space, such as a skinned deformable's).
#[derive(Clone, Copy, Debug)]
pub struct SurfaceInstance<'a> {
    /// Body index into [`BodyTable::bodies`]: the surface takes its colour, and the body's particles are
    /// not drawn (unless [`RenderSettings::show_particles`]).
    pub body: u32,
    pub mesh: &'a SurfaceMesh,
    pub transform: Affine3A,
    /// A container wall: what of it faces the camera (by [`SurfaceMesh::outward`]) is drawn as
    /// [`RenderSettings::walls`] says.
    pub wall: bool,
}

/// What to draw in one frame: particles, and the surfaces that stand for some bodies' particles.
#[derive(Clone, Copy, Debug)]
pub struct Frame<'a> {
    pub particles: RenderParticles<'a>,
    pub surfaces: &'a [SurfaceInstance<'a>],
    /// Particles drawn although their body has a surface: the torn edges of skinned bodies
    /// ([`Skin::torn_particles`]), drawn with the screen-space surface of their body's kind.
    pub edges: RenderParticles<'a>,
}

impl<'a> Frame<'a> {
    /// Particles and surfaces, no torn edges.
    pub fn new(particles: RenderParticles<'a>, surfaces: &'a [SurfaceInstance<'a>]) -> Self {
        Self { particles, surfaces, edges: RenderParticles { positions: &[], body: &[] } }
    }
}

/// Particles whose positions live in a buffer on the renderer's device (for example a GPU simulation's,
/// on the device the renderer was made on with [`Renderer::on_device`]): drawn with no copy through the
/// host. `positions`: a `STORAGE` buffer of at least `body.len()` `vec4<f32>` (xyz; w ignored), particle
/// `i` at element `i`, current when the frame is submitted (submissions on the queue run in order).
/// `body`: the body index of each particle (host, usually constant: the renderer rebuilds what it derives
/// from it only when it changes).
#[derive(Clone, Copy, Debug)]
pub struct DeviceParticles<'a> {
    pub positions: &'a wgpu::Buffer,
    pub body: &'a [u32],
}

/// A skinned surface deformed on the renderer's device from the particles of a [`DeviceFrame`]: `skin`'s
/// binding (uploaded once) and the formula of [`Skin::deform`], its particle `j` at element `first + j` of
/// the frame's position buffer and of `rotations` (a `STORAGE` buffer of `vec4<f32>` quaternions x, y, z,
/// w). Triangles torn as [`Skin::deform`] decides are not drawn, and the particles along the tear
/// ([`Skin::torn_particles`]) are drawn as its edge, as [`Frame::edges`] on the host.
#[derive(Clone, Copy, Debug)]
pub struct DeviceSkin<'a> {
    pub body: u32,
    pub skin: &'a Skin,
    pub first: u32,
    pub rotations: &'a wgpu::Buffer,
}

/// [`Frame`] with the particles on the device. The surfaces and the torn edges are host data, as in
/// [`Frame`]; `skins` are deformed on the device (with their torn edges). The key light's shadow box spans
/// the surfaces (the skins at rest) and the edges only (the host path also spans the particles and the
/// deformed skins, which it has on the host): particles outside the surfaces' box get no shadow.
#[derive(Clone, Copy, Debug)]
pub struct DeviceFrame<'a> {
    pub particles: DeviceParticles<'a>,
    pub surfaces: &'a [SurfaceInstance<'a>],
    pub edges: RenderParticles<'a>,
    pub skins: &'a [DeviceSkin<'a>],
}

/// How the camera-facing parts of container walls are drawn (the cut-away view into a tank).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WallMode {
    /// Drawn like any surface.
    Solid,
    /// Blended over what lies behind with [`RenderSettings::wall_opacity`].
    #[default]
    Translucent,
    /// Not drawn: only the far walls remain.
    Hidden,
}

impl WallMode {
    pub const ALL: [WallMode; 3] = [WallMode::Solid, WallMode::Translucent, WallMode::Hidden];

    pub fn name(self) -> &'static str {
        match self {
            WallMode::Solid => "solid",
            WallMode::Translucent => "translucent",
            WallMode::Hidden => "hidden",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }

    /// The next mode of the cycle solid -> translucent -> hidden -> solid.
    pub fn next(self) -> Self {
        match self {
            WallMode::Solid => WallMode::Translucent,
            WallMode::Translucent => WallMode::Hidden,
            WallMode::Hidden => WallMode::Solid,
        }
    }
}

/// How a body is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyKind {
    /// Transparent smoothed surface: thickness, absorption, refraction, Fresnel reflection.
    Fluid,
    /// Smoothed surface like a fluid, but opaque (no transparency pass).
    Deformable,
    /// Shaded spheres, opaque (rigid and static bodies).
    Opaque,
}

/// Style of one body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyStyle {
    /// sRGB colour in [0, 1]. For a fluid, the colour seen through [`RenderSettings::absorption_depth`]
    /// of it.
    pub color: [f32; 3],
    pub kind: BodyKind,
}

/// Per-body styles, indexed by the body index of [`RenderParticles::body`], and the particle radius
/// (half the particle spacing) shared by all particles of a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyTable {
    pub bodies: Vec<BodyStyle>,
    pub particle_radius: f32,
}

/// What the final image shows: the shaded frame, or one of the intermediate images (for tests and
/// debugging).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RenderOutput {
    Shaded,
    /// View-space normals encoded as `n * 0.5 + 0.5` in linear RGB bytes (not sRGB): the fluid surface
    /// where there is fluid, else the deformable surface or opaque sphere normals; background stays.
    Normals,
    /// Smoothed fluid front depth, grey from near (black) to far (white); black without fluid.
    FluidDepth,
    /// Fluid thickness, grey (white at 4 absorption depths); black without fluid.
    FluidThickness,
}

/// The screen-space smoothing of fluid (and particle-drawn deformable) front depth.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SurfaceFilter {
    /// Narrow-range filter (Truong & Yuksel 2018), separable (their 1D variant, horizontal then vertical,
    /// every pixel in the radius sampled): smooths about as much as the bilateral filter, without its
    /// streaks on thin layers.
    #[default]
    NarrowRange,
    /// The former separable bilateral filter (horizontal then vertical), kept for comparison.
    Bilateral,
}

/// Tunable parameters of the passes. Lengths are in world units (m) or multiples of the particle radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    /// sRGB background colour.
    pub background: [f32; 3],
    /// Drawn sphere radius over the particle radius. Spheres of half the spacing leave holes between
    /// lattice neighbours; 1.5 covers them.
    pub splat_scale: f32,
    /// Which smoothing filter.
    pub filter: SurfaceFilter,
    /// Iterations of the filter (one horizontal and one vertical pass each); 0 keeps the raw splat surface.
    pub filter_iterations: u32,
    /// Spatial radius of the filter, in particle radii (projected to pixels per pixel depth).
    pub filter_radius: f32,
    /// Cap on the filter radius in pixels (bounds the cost of close-ups).
    pub max_filter_pixels: f32,
    /// Narrow-range filter: half the initial depth range about the centre, in particle radii (samples
    /// behind the range count as lying a quarter of it behind the centre). Bilateral filter: the depth
    /// difference at which the range weight falls to 1/e.
    pub depth_falloff: f32,
    /// Fluid thickness (world) that transmits exactly the body colour; more is darker and more saturated.
    /// `None`: 8 particle radii.
    pub absorption_depth: Option<f32>,
    /// Largest refraction offset of the background lookup, in pixels at 720 rows (scaled with height).
    pub refraction_pixels: f32,
    /// Fresnel reflectance at normal incidence (water: 0.02).
    pub fresnel_f0: f32,
    /// Direction towards the key light, world space.
    pub light_dir: Vec3,
    /// How much of the key light the shadow map takes away where surfaces shadow each other, in [0, 1]
    /// (0: no shadows). Surfaces cast shadows; everything opaque receives them.
    pub shadow_strength: f32,
    pub output: RenderOutput,
    /// Draw every body as its particles, ignoring the surfaces of the frame (for debugging).
    pub show_particles: bool,
    /// The camera-facing parts of container walls.
    pub walls: WallMode,
    /// Opacity of translucent walls, in [0, 1].
    pub wall_opacity: f32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            background: [0.16, 0.17, 0.20],
            splat_scale: 1.5,
            filter: SurfaceFilter::NarrowRange,
            filter_iterations: 2,
            filter_radius: 3.0,
            max_filter_pixels: 24.0,
            depth_falloff: 4.0,
            absorption_depth: None,
            refraction_pixels: 24.0,
            fresnel_f0: 0.02,
            light_dir: Vec3::new(0.35, 1.0, 0.45),
            shadow_strength: 0.8,
            output: RenderOutput::Shaded,
            show_particles: false,
            walls: WallMode::Translucent,
            wall_opacity: 0.22,
        }
    }
}

/// Why a frame could not be drawn.
#[derive(Debug, Clone, PartialEq)]
pub enum RenderError {
    /// No GPU adapter at all (headless Linux: install a Vulkan driver, e.g. Mesa's lavapipe).
    NoAdapter(String),
    /// The adapter refused to create a device.
    Device(String),
    /// The inputs do not fit together.
    InvalidInput(String),
    /// The GPU reported an error while drawing or reading back.
    Gpu(String),
}

impl std::fmt::Display for RenderError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RenderError::NoAdapter(why) => write!(
                f,
                "no GPU adapter found ({why}); on Linux without a GPU install Mesa's software Vulkan \
                 driver: apt-get install -y mesa-vulkan-drivers"
            ),
            RenderError::Device(why) => write!(f, "could not open the GPU device: {why}"),
            RenderError::InvalidInput(why) => write!(f, "invalid render input: {why}"),
            RenderError::Gpu(why) => write!(f, "GPU error while rendering: {why}"),
        }
    }
}

impl std::error::Error for RenderError {}
