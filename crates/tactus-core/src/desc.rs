//! Plain descriptions of a world and its bodies: what a scene file (or a program) says.
//!
//! `build::build(&SceneDesc)` turns these into a [`crate::Model`] (what does not change while stepping)
//! and a [`crate::State`] (what does). Descriptions hold SI units, are `Clone` and carry no particles.

use glam::{Quat, Vec3};

use crate::geometry::Shape;

/// The state of matter a body is simulated in. The paper's "state", hidden inside the model. One byte, its
/// code (`MatterState::code`), per particle in `Model::particles().state`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum MatterState {
    /// Weakly compressible SPH fluid: pressure (eq. 2) and viscosity (eq. 3).
    Fluid = 0,
    /// Corotated SPH elasticity (eq. 4-6) plus internal viscous damping.
    Deformable = 1,
    /// Particle-sampled rigid body, integrated with rigid body dynamics (eq. 8-9).
    Rigid = 2,
    /// Immovable rigid particle set: ground, tank walls.
    Static = 3,
}

impl MatterState {
    pub const ALL: [MatterState; 4] = [Self::Fluid, Self::Deformable, Self::Rigid, Self::Static];

    pub fn name(self) -> &'static str {
        match self {
            Self::Fluid => "fluid",
            Self::Deformable => "deformable",
            Self::Rigid => "rigid",
            Self::Static => "static",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }

    /// Display colour used when a scene gives none (linear RGB).
    pub fn default_color(self) -> [f32; 3] {
        match self {
            Self::Fluid => [0.2, 0.4, 0.9],
            Self::Deformable => [0.9, 0.45, 0.55],
            Self::Rigid => [0.85, 0.7, 0.2],
            Self::Static => [0.6, 0.6, 0.6],
        }
    }

    /// Index used in outputs (`state` field of particle frames): fluid 0, deformable 1, rigid 2, static 3.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The codes of a slice of states, without a copy (what a particle frame or a device buffer takes).
    pub fn codes(states: &[MatterState]) -> &[u8] {
        // SAFETY: MatterState is `repr(u8)`: each element is one initialised byte, with the alignment and
        // size of u8, so the slice has the same layout as `[u8]` of the same length; reading an enum as
        // its integer representation is always valid (the reverse direction is not done here).
        unsafe { std::slice::from_raw_parts(states.as_ptr().cast::<u8>(), states.len()) }
    }
}

/// Material constants of one body, SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaterialDesc {
    /// Rest density ρ0 in kg/m³.
    pub density: f32,
    /// Dynamic viscosity μ in Pa·s (eq. 3). For deformable bodies it damps internal motion; for rigid and
    /// static bodies it enters the interaction viscosity with other bodies (a friction-like drag).
    pub viscosity: f32,
    /// Young's modulus E in Pa (deformable only).
    pub young_modulus: f32,
    /// Poisson ratio ν, in [0, 0.5) (deformable only).
    pub poisson_ratio: f32,
    /// Coulomb (kinetic) friction coefficient μ_k against other solid bodies, ≥ 0 (deformable, rigid and
    /// static only; 0: frictionless). A pair of bodies takes the larger of its two values
    /// (`friction::friction_force`).
    pub friction: f32,
    /// Static friction coefficient μ_s ≥ μ_k: the tangential load a sticking contact holds. `None`: μ_k.
    pub static_friction: Option<f32>,
    /// Tearing (deformable only): a reference bond breaks for good once its corotated strain exceeds this
    /// (dimensionless, > 0). `None`: the body never tears. See `elastic::tear`.
    pub tear_strain: Option<f32>,
    /// Tearing (deformable only, with `tear_strain`): a bond also breaks once the normal stress of its
    /// particle along it exceeds this, Pa (> 0).
    pub tear_stress: Option<f32>,
}

impl Default for MaterialDesc {
    fn default() -> Self {
        Self { density: 1000.0, viscosity: 0.0, young_modulus: 1.0e5, poisson_ratio: 0.3, friction: 0.0, static_friction: None, tear_strain: None, tear_stress: None }
    }
}

/// Lamé parameters (λ, μ) from Young's modulus and Poisson ratio.
pub fn lame(young: f32, poisson: f32) -> (f32, f32) {
    let lambda = young * poisson / ((1.0 + poisson) * (1.0 - 2.0 * poisson));
    let mu = young / (2.0 * (1.0 + poisson));
    (lambda, mu)
}

/// How a shape is filled with particles.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct FillDesc {
    /// `None`: solid. `Some(t)`: a hollow shell, keeping only lattice points within distance `t` of the
    /// surface (inside the shape). Containers, organs.
    pub shell_thickness: Option<f32>,
    /// With a shell: leave the top open (no particles above the shape's interior in +y of its local frame).
    pub open_top: bool,
}

/// One body of the world.
#[derive(Clone, Debug)]
pub struct BodyDesc {
    pub name: String,
    pub state: MatterState,
    pub shape: Shape,
    pub fill: FillDesc,
    /// World position of the shape's local origin, in m.
    pub position: Vec3,
    /// World orientation of the shape's local frame.
    pub rotation: Quat,
    /// Initial linear velocity, m/s.
    pub velocity: Vec3,
    /// Initial angular velocity (rigid bodies; for others it sets v = ω × r about the body's centroid), rad/s.
    pub angular_velocity: Vec3,
    pub material: MaterialDesc,
    /// Display colour, linear RGB in [0, 1].
    pub color: [f32; 3],
    /// A probe: its interaction force and torque are read every step (`State::body_force`). For a static
    /// body this turns on the forces on its particles, which are skipped otherwise (they never move).
    pub probe: bool,
}

impl BodyDesc {
    /// A solid-filled body at rest at `position`, unrotated, with its state's default colour.
    pub fn new(name: &str, state: MatterState, shape: Shape, position: Vec3, material: MaterialDesc) -> Self {
        Self {
            name: name.into(),
            state,
            shape,
            fill: FillDesc::default(),
            position,
            rotation: Quat::IDENTITY,
            velocity: Vec3::ZERO,
            angular_velocity: Vec3::ZERO,
            material,
            color: state.default_color(),
            probe: false,
        }
    }

    /// A static ground slab, `width` × `width` and `layers` particles thick, whose top face is at y = 0.
    pub fn ground(spacing: f32, width: f32, layers: u32) -> Self {
        let t = spacing * layers as f32;
        let shape = Shape::Box { half_extents: Vec3::new(width, t, width) * 0.5 };
        Self::new("ground", MatterState::Static, shape, Vec3::new(0.0, -0.5 * t, 0.0), MaterialDesc::default())
    }

    /// A static open-top tank (a box shell) with inner size `inner`, walls and floor `layers` particles
    /// thick, its inner floor at y = 0, centred on the y axis. Bodies sampled inside it at the same spacing
    /// sit exactly one spacing from its walls.
    pub fn open_tank(spacing: f32, inner: Vec3, layers: u32) -> Self {
        let t = spacing * layers as f32;
        let outer = inner + Vec3::new(2.0 * t, t, 2.0 * t);
        let shape = Shape::Box { half_extents: outer * 0.5 };
        let mut tank = Self::new("tank", MatterState::Static, shape, Vec3::new(0.0, 0.5 * (inner.y - t), 0.0), MaterialDesc::default());
        tank.fill = FillDesc { shell_thickness: Some(t * 0.999), open_top: true };
        tank
    }
}

/// Solver constants of a world. `None` fields are derived at build time (see `build`).
#[derive(Clone, Debug, PartialEq)]
pub struct SolverDesc {
    /// Support radius h of the kernel, m. Default 2 × spacing.
    pub support_radius: Option<f32>,
    /// Numerical speed of sound c, m/s; sets the equation of state stiffness B = ρ c².
    /// Default 10 × sqrt(2 |g| H), H the height of the bounding box of all non-static particles,
    /// so that the density error stays near (v/c)² ≈ 1%.
    pub speed_of_sound: Option<f32>,
    /// Courant number for the time step limits dt ≤ cfl · spacing / c. Default 0.4.
    pub cfl: f32,
    /// Divergence bound on particle speed, m/s. Default: the speed of sound.
    pub max_speed: Option<f32>,
    /// δ-SPH density diffusion coefficient δ (`density_diffusion.rs`) of the weakly compressible solver,
    /// in [0, 1]; 0 turns it off. Default [`DEFAULT_DENSITY_DIFFUSION`] (0.1). Not used with DFSPH
    /// (`pressure = Dfsph`), which solves for the density: the model's coefficient is then 0.
    pub density_diffusion: f32,
    /// The fluid pressure solver (`world.solver.pressure`): the weakly compressible equation of state
    /// (default) or DFSPH (`dfsph.rs`).
    pub pressure: PressureSolver,
    /// DFSPH: the largest average density error ρ/ρ0 − 1 of the constant-density solve (default 0.001).
    pub max_density_error: f32,
    /// DFSPH: the largest average density change per step the remaining velocity divergence may cause,
    /// dt · (Dρ/Dt)/ρ0, after the divergence-free solve (default 0.001).
    pub max_divergence_error: f32,
    /// Sub-steps of the elastic force per step (`world.solver.elastic_substeps`, 1 to
    /// [`MAX_ELASTIC_SUBSTEPS`]; default 1): the deformable bodies' corotated elastic force advances in
    /// k leapfrog sub-steps of dt/k inside each step, every other force (their bond damping too) held over
    /// the step (`step.rs`), so that dt is bounded by k times the elastic limit instead of once.
    pub elastic_substeps: u32,
}

/// The largest `world.solver.elastic_substeps`.
pub const MAX_ELASTIC_SUBSTEPS: u32 = 32;

/// Which solver gives the fluid its pressure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PressureSolver {
    /// Weakly compressible SPH: pressure from a stiff equation of state, dt bounded by the speed of sound.
    #[default]
    Wcsph,
    /// Divergence-free SPH (Bender and Koschier 2015, 2017): pressures solved each step so that the
    /// density stays within `max_density_error` and the velocity field is divergence-free; dt bounded by
    /// the flow speed, not the speed of sound (`dfsph.rs`).
    Dfsph,
}

impl PressureSolver {
    pub const ALL: [PressureSolver; 2] = [Self::Wcsph, Self::Dfsph];

    /// The name in a scene file.
    pub fn name(self) -> &'static str {
        match self {
            Self::Wcsph => "wcsph",
            Self::Dfsph => "dfsph",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == s)
    }
}

/// Default `max_density_error` and `max_divergence_error` of DFSPH: 0.1%.
pub const DEFAULT_MAX_DENSITY_ERROR: f32 = 0.001;

/// The δ-SPH coefficient the measurements and tests use (Molteni and Colagrossi 2009; Antuono et al.
/// 2010): `world.solver.density_diffusion = 0.1`.
pub const DENSITY_DIFFUSION: f32 = 0.1;

/// Default δ-SPH density diffusion coefficient of the weakly compressible solver: on, δ = 0.1. The
/// diffused density d_i is carried by the particle; one thrown out of the bulk in a splash keeps no
/// pressure from it (`density_diffusion.rs`, `FULL_NEIGHBOURHOOD`), and a block of water dropped 2 cm
/// into a tank throws its jets lower with it than without (docs/physics.md, "Density diffusion").
pub const DEFAULT_DENSITY_DIFFUSION: f32 = DENSITY_DIFFUSION;

impl Default for SolverDesc {
    fn default() -> Self {
        Self {
            support_radius: None,
            speed_of_sound: None,
            cfl: 0.4,
            max_speed: None,
            density_diffusion: DEFAULT_DENSITY_DIFFUSION,
            pressure: PressureSolver::Wcsph,
            max_density_error: DEFAULT_MAX_DENSITY_ERROR,
            max_divergence_error: DEFAULT_MAX_DENSITY_ERROR,
            elastic_substeps: 1,
        }
    }
}

/// The world: gravity, resolution, time stepping and bounds.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldDesc {
    /// Gravity, m/s². Default (0, -9.81, 0).
    pub gravity: Vec3,
    /// Particle spacing (lattice step of the sampling), m.
    pub spacing: f32,
    /// Fixed time step, s. `None`: the largest stable one (the CFL number already leaves the margin).
    pub dt: Option<f32>,
    /// Simulated duration of a run, s.
    pub duration: f32,
    /// Domain bounds; a particle leaving them stops the run with an error naming its body.
    pub domain_min: Vec3,
    pub domain_max: Vec3,
    pub solver: SolverDesc,
    /// `world.settle`: a settled start. `None` (default): the run starts from the sampled lattice.
    pub settle: Option<SettleDesc>,
}

/// A settled start (`world.settle`, `settle.rs`): before t = 0 the fluid is stepped through the ordinary
/// step for `duration` seconds, the solids held where they are placed, the fluid velocities damped over
/// the last third; then the clock and step count go back to 0 and every body gets its described
/// initial velocity. Outputs and haptics start after it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SettleDesc {
    /// Simulated settling time before t = 0, s (> 0).
    pub duration: f32,
}

impl Default for WorldDesc {
    fn default() -> Self {
        Self {
            gravity: Vec3::new(0.0, -9.81, 0.0),
            spacing: 0.02,
            dt: None,
            duration: 1.0,
            domain_min: Vec3::splat(-10.0),
            domain_max: Vec3::splat(10.0),
            solver: SolverDesc::default(),
            settle: None,
        }
    }
}

/// A whole world description.
#[derive(Clone, Debug, Default)]
pub struct SceneDesc {
    pub world: WorldDesc,
    pub bodies: Vec<BodyDesc>,
}
