//! What does not change while stepping: bodies, materials, per-particle constants, rest shapes and the
//! elastic reference bonds (Model/State split as in MuJoCo's mjModel/mjData).

use glam::{DMat3, Vec3};
use std::ops::Range;

use crate::desc::{MaterialDesc, MatterState};
use crate::kernel::Kernel;

/// Particles per pair block (see `Model::pair_block`): the density and force passes hand out one block
/// range `k·PAIR_BLOCK..(k+1)·PAIR_BLOCK` of particles per task, and evaluate each pair inside a block
/// once. Larger blocks leave fewer pairs across blocks (evaluated from both sides), smaller ones more tasks.
pub const PAIR_BLOCK: usize = 1024;

/// One body: a contiguous range of particles in one state of matter.
#[derive(Clone, Debug)]
pub struct Body {
    pub name: String,
    pub state: MatterState,
    pub material: MaterialDesc,
    pub color: [f32; 3],
    /// Its particles: `particles.start..particles.end` in every per-particle array.
    pub particles: Range<usize>,
    /// Index into `Model::rigids` / `State::rigids` for rigid bodies.
    pub rigid: Option<usize>,
    /// Lamé parameters (λ, μ) in Pa, deformable bodies only.
    pub lame: (f32, f32),
}

/// Mass properties of one rigid (non-static) body, in its body frame (which is the world frame at t = 0).
#[derive(Clone, Debug)]
pub struct RigidBody {
    pub body: usize,
    /// Total mass, kg.
    pub mass: f64,
    /// Inertia tensor about the centre of mass in the body frame, kg·m², and its inverse.
    pub inertia: DMat3,
    pub inv_inertia: DMat3,
}

/// A reference neighbour j of a deformable particle i, fixed at creation (eq. 4-6).
///
/// `g_ij` is the corrected kernel gradient weight V_j L_i ∇W(x⁰_i − x⁰_j), with L_i the kernel gradient
/// correction that makes Σ_j x⁰_ji ⊗ g_ij = I (exact displacement gradients for linear fields, also at the
/// body's surface); `g_ji` is the same weight seen from j, kept here so the symmetrized force of eq. 6 is
/// a gather over i's bonds.
#[derive(Clone, Copy, Debug)]
pub struct Bond {
    pub j: u32,
    /// x⁰_j − x⁰_i.
    pub rest: Vec3,
    pub g_ij: Vec3,
    pub g_ji: Vec3,
}

/// Largest stable time steps for this model, with what limits them.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeStepLimits {
    /// cfl · spacing / c: the speed of sound of the equation of state (all contacts use it; with DFSPH
    /// only contacts between solids, and infinite without a moving solid body).
    pub sound: f32,
    /// DFSPH only: cfl · spacing / v, v the fastest speed the scene is expected to reach (the CFL
    /// condition on the flow), with what sets v (`dfsph::flow_limit`).
    pub flow: Option<(f32, String)>,
    /// cfl · spacing / c_p for the stiffest deformable body, c_p = sqrt((λ + 2μ)/ρ) the P-wave speed
    /// (≥ sqrt(E/ρ)).
    pub elastic: Option<(f32, String)>,
    /// h² ρ / (30 μ) for the most viscous body (explicit diffusion limit of eq. 3).
    pub viscous: Option<(f32, String)>,
}

impl TimeStepLimits {
    pub fn largest_stable(&self) -> f32 {
        let mut dt = self.sound;
        if let Some((f, _)) = &self.flow {
            dt = dt.min(*f);
        }
        if let Some((e, _)) = &self.elastic {
            dt = dt.min(*e);
        }
        if let Some((v, _)) = &self.viscous {
            dt = dt.min(*v);
        }
        dt
    }

    /// What sets the largest stable step, in words.
    pub fn limited_by(&self) -> String {
        let dt = self.largest_stable();
        if let Some((e, b)) = &self.elastic {
            if *e == dt {
                return format!("the elastic wave speed of body \"{b}\"");
            }
        }
        if let Some((v, b)) = &self.viscous {
            if *v == dt {
                return format!("the viscosity of body \"{b}\"");
            }
        }
        if let Some((f, why)) = &self.flow {
            if *f == dt {
                return format!("the flow speed (CFL condition of DFSPH on {why})");
            }
        }
        "the speed of sound".to_string()
    }
}

/// The tightest elastic (P-wave CFL) and viscous time step limits over `bodies`, with the body that sets
/// each: cfl · spacing / sqrt((λ + 2μ)/ρ) and h² ρ / (30 μ).
pub(crate) fn material_limits(bodies: &[Body], h: f32, spacing: f32, cfl: f32) -> (Option<(f32, String)>, Option<(f32, String)>) {
    let (mut elastic, mut viscous): (Option<(f32, String)>, Option<(f32, String)>) = (None, None);
    for b in bodies {
        let rho = b.material.density;
        if b.state == MatterState::Deformable {
            let dt = cfl * spacing / ((b.lame.0 + 2.0 * b.lame.1) / rho).sqrt();
            if elastic.as_ref().is_none_or(|(e, _)| dt < *e) {
                elastic = Some((dt, b.name.clone()));
            }
        }
        if b.material.viscosity > 0.0 && b.state != MatterState::Static {
            let dt = h * h * rho / (30.0 * b.material.viscosity);
            if viscous.as_ref().is_none_or(|(v, _)| dt < *v) {
                viscous = Some((dt, b.name.clone()));
            }
        }
    }
    (elastic, viscous)
}

/// The static part of a world.
#[derive(Clone, Debug)]
pub struct Model {
    pub bodies: Vec<Body>,
    pub rigids: Vec<RigidBody>,
    pub kernel: Kernel,
    pub spacing: f32,
    pub dt: f32,
    pub gravity: Vec3,
    pub domain_min: Vec3,
    pub domain_max: Vec3,
    /// Numerical speed of sound c, m/s.
    pub speed_of_sound: f32,
    /// Equation of state stiffness B = ρ_ref c², Pa, shared by all media so contact pressure depends only
    /// on compression (ρ_ref: the densest fluid, or 1000 kg/m³ without fluid).
    pub stiffness: f32,
    /// Rest number density δ0 = Σ_j W on the sampling lattice, 1/m³.
    pub rest_number_density: f32,
    /// Divergence bound on speed, m/s.
    pub max_speed: f32,
    /// δ-SPH density diffusion coefficient δ (0: off; `density_diffusion.rs`).
    pub density_diffusion: f32,
    /// DFSPH's settings when it gives the fluid its pressure (`world.solver.pressure = "dfsph"`); `None`:
    /// the weakly compressible equation of state.
    pub dfsph: Option<crate::dfsph::Settings>,
    pub limits: TimeStepLimits,
    /// Courant number the limits were computed with.
    pub cfl: f32,

    // Per particle (index = particle).
    pub particle_body: Vec<u32>,
    /// Mass m = ρ0 · spacing³, kg.
    pub mass: Vec<f32>,
    /// Rest density ρ0 of the particle's body, kg/m³.
    pub rest_density: Vec<f32>,
    /// Rest volume V⁰ = spacing³, m³ (eq. 4-5).
    pub rest_volume: f32,
    /// Viscosity μ of the particle's body, Pa·s.
    pub viscosity: Vec<f32>,
    /// Solid particles: their own body's number density at rest (self included), 1/m³; 0 for fluid.
    pub own_number_density: Vec<f32>,
    /// State code per particle (`MatterState::code`).
    pub particle_state: Vec<u8>,
    /// Neighbour-search pair group (`neighbors::NO_GROUP` for fluid particles; the body id for deformable
    /// and rigid ones; one shared id for all static particles): pairs within a group are never listed.
    pub pair_group: Vec<u32>,
    /// Static particles (they never move: the neighbour search sorts them once).
    pub fixed: Vec<bool>,
    /// Index range of the pair block of each particle: a fluid body's particles are cut into blocks of
    /// the aligned index ranges of [`PAIR_BLOCK`] particles, and a pair inside a block is evaluated once,
    /// for both particles (`NeighborGrid::update_blocked`). Other particles are blocks of their own.
    pub pair_block: Vec<(u32, u32)>,
    /// Rest positions x⁰ (deformable reference shape; initial positions for all).
    pub rest_position: Vec<Vec3>,
    /// Rigid particles: offset from the centre of mass in the body frame, m.
    pub rigid_offset: Vec<Vec3>,

    /// Elastic reference bonds in CSR form: particle i owns `bonds[bond_start[i]..bond_start[i+1]]`.
    pub bond_start: Vec<u32>,
    pub bonds: Vec<Bond>,
    /// G_i = Σ_j g_ij over the bonds of i (eq. 6 regrouped).
    pub bond_gradient_sum: Vec<Vec3>,
    /// Per body: compute the forces on a static body's particles (for a probe). Off by default: static
    /// particles never move, so only a reading needs them. Other states always have their forces.
    pub static_force: Vec<bool>,

    // Friction (`friction::friction_force`); `friction_active` false: none of it is used.
    /// Any solid body with friction: without, the force pass skips the friction term entirely.
    pub friction_active: bool,
    /// Per particle: the body's kinetic and static friction coefficients μ_k ≤ μ_s (0 for fluid). Empty
    /// without friction.
    pub friction: Vec<f32>,
    pub static_friction: Vec<f32>,
    /// Per particle: the outward unit surface normal in the body's rest frame, from the colour gradient
    /// −Σ_j V⁰ ∇W(x⁰_i − x⁰_j) over its own body; zero inside a body (where the gradient vanishes) and for
    /// fluid. Empty without friction.
    pub rest_normal: Vec<Vec3>,
    /// Per particle: the inverse mass the sticking term is scaled by: 1/m for deformable particles, 1/M for
    /// rigid ones (times the body's count of particles in contact, each step), 0 for static ones. Empty
    /// without friction.
    pub stick_inverse_mass: Vec<f32>,
}

impl Model {
    /// Change a body's viscosity μ (Pa·s) between steps (interactive tuning). Refused, leaving the model
    /// as it was, when μ is negative or not finite, or when the fixed dt would exceed the viscous limit
    /// h² ρ / (30 μ).
    pub fn set_viscosity(&mut self, body: usize, mu: f32) -> Result<(), String> {
        let b = self.bodies.get(body).ok_or_else(|| format!("no body #{body}"))?;
        if !(mu.is_finite() && mu >= 0.0) {
            return Err(format!("viscosity must be a non-negative number of Pa·s, got {mu}"));
        }
        if mu > 0.0 && b.state != MatterState::Static {
            let limit = self.kernel.h * self.kernel.h * b.material.density / (30.0 * mu);
            if self.dt > limit {
                return Err(format!(
                    "viscosity {mu} Pa·s of body \"{}\" needs dt ≤ {limit:.3e} s, the world steps at {:.3e} s",
                    b.name, self.dt
                ));
            }
        }
        let range = b.particles.clone();
        self.bodies[body].material.viscosity = mu;
        self.viscosity[range].fill(mu);
        self.update_limits();
        Ok(())
    }

    /// Change a deformable body's Young's modulus (Pa) and Poisson ratio between steps. Refused, leaving
    /// the model as it was, for a body that is not deformable, values out of range (E > 0, 0 ≤ ν < 0.5),
    /// or when the fixed dt would exceed the elastic limit cfl · spacing / sqrt((λ + 2μ)/ρ).
    pub fn set_elasticity(&mut self, body: usize, young_modulus: f32, poisson_ratio: f32) -> Result<(), String> {
        let b = self.bodies.get(body).ok_or_else(|| format!("no body #{body}"))?;
        if b.state != MatterState::Deformable {
            return Err(format!("body \"{}\" is {}, not deformable", b.name, b.state.name()));
        }
        if !(young_modulus.is_finite() && young_modulus > 0.0) {
            return Err(format!("Young's modulus must be a positive number of Pa, got {young_modulus}"));
        }
        if !(poisson_ratio.is_finite() && (0.0..0.5).contains(&poisson_ratio)) {
            return Err(format!("Poisson ratio must be in [0, 0.5), got {poisson_ratio}"));
        }
        let (lambda, mu) = crate::build::lame(young_modulus, poisson_ratio);
        let limit = self.cfl * self.spacing / ((lambda + 2.0 * mu) / b.material.density).sqrt();
        if self.dt > limit {
            return Err(format!(
                "E = {young_modulus} Pa, ν = {poisson_ratio} for body \"{}\" needs dt ≤ {limit:.3e} s, the world steps at {:.3e} s",
                b.name, self.dt
            ));
        }
        let b = &mut self.bodies[body];
        b.material.young_modulus = young_modulus;
        b.material.poisson_ratio = poisson_ratio;
        b.lame = (lambda, mu);
        self.update_limits();
        Ok(())
    }

    /// The largest viscosity (Pa·s) body `body` may take at the fixed dt: μ ≤ h² ρ / (30 dt), the
    /// explicit limit of eq. 3 (infinite for static bodies, whose viscosity only enters their contacts).
    pub fn max_stable_viscosity(&self, body: usize) -> f32 {
        match self.bodies.get(body) {
            Some(b) if b.state != MatterState::Static => self.kernel.h * self.kernel.h * b.material.density / (30.0 * self.dt),
            Some(_) => f32::INFINITY,
            None => 0.0,
        }
    }

    /// The largest Young's modulus (Pa) deformable body `body` may take with Poisson ratio `nu` at the
    /// fixed dt: the P-wave CFL limit dt ≤ cfl · spacing / sqrt((λ + 2μ)/ρ) solved for E, with
    /// λ + 2μ = E (1 − ν) / ((1 + ν)(1 − 2ν)). Zero for bodies that are not deformable.
    pub fn max_stable_young_modulus(&self, body: usize, nu: f32) -> f32 {
        match self.bodies.get(body) {
            Some(b) if b.state == MatterState::Deformable && (0.0..0.5).contains(&nu) => {
                let c = self.cfl * self.spacing / self.dt;
                b.material.density * c * c * (1.0 + nu) * (1.0 - 2.0 * nu) / (1.0 - nu)
            }
            _ => 0.0,
        }
    }

    /// Recompute the elastic and viscous time step limits from the bodies' current materials.
    fn update_limits(&mut self) {
        let (elastic, viscous) = material_limits(&self.bodies, self.kernel.h, self.spacing, self.cfl);
        self.limits.elastic = elastic;
        self.limits.viscous = viscous;
    }

    pub fn particle_count(&self) -> usize {
        self.particle_body.len()
    }

    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// Particles per state of matter, in `MatterState::ALL` order.
    pub fn particles_per_state(&self) -> [usize; 4] {
        let mut n = [0; 4];
        for b in &self.bodies {
            n[b.state.code() as usize] += b.particles.len();
        }
        n
    }

    #[inline(always)]
    pub fn bonds_of(&self, i: usize) -> &[Bond] {
        &self.bonds[self.bond_start[i] as usize..self.bond_start[i + 1] as usize]
    }

    /// Total mass of a body, kg.
    pub fn body_mass(&self, b: usize) -> f64 {
        self.bodies[b].particles.clone().map(|i| self.mass[i] as f64).sum()
    }
}
