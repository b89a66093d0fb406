//! What changes while stepping: particle positions, velocities, densities, pressures (structure of arrays,
//! f32), rigid poses and momenta (f64), and the step's scratch buffers (kept to avoid allocation per step).

use glam::{DQuat, DVec3, Mat3A, Quat, Vec3};

use crate::solver::neighbors::NeighborGrid;

/// Pose and momenta of one rigid body (f64: sums over a body and the haptic loop need it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidState {
    /// Centre of mass in the world, m.
    pub position: DVec3,
    /// Body frame to world frame.
    pub orientation: DQuat,
    /// Linear momentum p = M v, kg·m/s.
    pub linear_momentum: DVec3,
    /// Angular momentum about the centre of mass in the world frame, kg·m²/s.
    pub angular_momentum: DVec3,
    /// Linear and angular velocity (derived from the momenta), m/s and rad/s.
    pub velocity: DVec3,
    pub angular_velocity: DVec3,
}

impl RigidState {
    /// Its pose: centre of mass in the world (m) and orientation (body to world).
    pub fn pose(&self) -> (DVec3, DQuat) {
        (self.position, self.orientation)
    }

    /// Its twist: linear (m/s) and angular (rad/s) velocity.
    pub fn twist(&self) -> (DVec3, DVec3) {
        (self.velocity, self.angular_velocity)
    }
}

/// The dynamic part of a world.
#[derive(Clone, Debug)]
pub struct State {
    pub time: f64,
    pub step: u64,
    /// Stable id of each particle (its index at creation): fluid particles are re-sorted for memory
    /// coherence, so their index changes over a run; this follows them.
    pub particle_id: Vec<u32>,
    pub position: Vec<Vec3>,
    pub velocity: Vec<Vec3>,
    /// Sum of SPH forces on each particle at the current positions (no gravity, no external wrench), N.
    /// With elastic sub-steps, a deformable particle's elastic force is not in it (`elastic_force`); its
    /// bond damping is.
    pub force: Vec<Vec3>,
    /// Number density δ = Σ_j W, 1/m³.
    pub number_density: Vec<f32>,
    /// Density ρ = ρ0 δ / δ0 (eq. 1 with the lattice-normalised kernel), kg/m³.
    pub density: Vec<f32>,
    /// Pressure from the equation of state, clamped at zero, Pa.
    pub pressure: Vec<f32>,
    /// Diffused part d of the density ratio of fluid particles (δ-SPH, `density_diffusion.rs`):
    /// ρ = ρ0 (δ/δ0 + d). Zero elsewhere and at the start.
    pub density_diffusion: Vec<f32>,
    /// Scratch of the density diffusion and of its reordering (kept to avoid allocation per step).
    pub(crate) diffusion_scratch: Vec<f32>,
    /// Whether a static particle without neighbours holds what the density pass gives it (its own body's
    /// rest density), so that the pass and the pair-term packing leave it alone while its list stays
    /// empty (`density::compute_density`; false elsewhere).
    pub(crate) quiet_static: Vec<bool>,
    /// DFSPH's warm-start pressures, scratch and last report (empty without DFSPH).
    pub dfsph: crate::solver::dfsph::Solver,
    /// Corotation R_i of deformable particles (identity elsewhere), warm start for the next step.
    pub rotation: Vec<Quat>,
    /// V_i R_i (I + ∇ū_i) σ_i for deformable particles (eq. 5), scratch of the force pass.
    pub(crate) stress: Vec<Mat3A>,
    /// With elastic sub-steps (`SolverParams::elastic_substeps` > 1): the elastic force (eq. 6; its bond
    /// damping is in `force`) on each deformable particle, N, kept apart from `force` for the sub-steps'
    /// kicks (`step.rs`); empty otherwise.
    pub(crate) elastic_force: Vec<Vec3>,
    /// Packed neighbour terms of the force pass (scratch).
    pub(crate) pair_terms: Vec<crate::solver::fluid::PairTerm>,
    /// The elastic reference bonds as tearing left them (`elastic::tear`).
    pub bonds: crate::solver::elastic::LiveBonds,
    /// Friction scratch (empty without friction): each solid particle's outward surface normal in the world
    /// frame, and per body the factor of `Model::stick_inverse_mass` (rigid: its particles in contact).
    pub(crate) contact_normal: Vec<Vec3>,
    pub(crate) stick_scale: Vec<f32>,
    pub rigids: Vec<RigidState>,
    /// Interaction force and torque on each body from all other bodies (the probe signal; eq. 8-9 without
    /// device terms). Torque about the body's centre of mass (rigid) or centroid of its particles.
    pub body_force: Vec<DVec3>,
    pub body_torque: Vec<DVec3>,
    pub(crate) grid: NeighborGrid,
    /// Positions at the last neighbour list build (Verlet skin test).
    pub(crate) neighbor_anchor: Vec<Vec3>,
    pub(crate) grid_valid: bool,
    /// Scratch of the fluid reordering (kept to avoid allocation per step).
    pub(crate) reorder_keys: Vec<(u64, u32)>,
    pub(crate) reorder_scratch: Vec<Vec3>,
    pub(crate) reorder_ids: Vec<u32>,
    /// How many times the neighbour lists were rebuilt.
    pub neighbor_rebuilds: u64,
    pub(crate) forces_ready: bool,
}

impl State {
    pub fn particle_count(&self) -> usize {
        self.position.len()
    }

    /// Neighbour lists as of the last rebuild: every pair closer than h, and some up to h (1 + SKIN).
    pub fn neighbors(&self) -> &NeighborGrid {
        &self.grid
    }
}
