//! What does not change while stepping: bodies, materials, per-particle constants, rest shapes and the
//! elastic reference bonds (Model/State split as in MuJoCo's mjModel/mjData).

use glam::{DMat3, Vec3};
use std::ops::Range;

use crate::desc::{lame, MaterialDesc, MatterState};
use crate::solver::kernel::Kernel;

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
}

impl Body {
    /// Lamé parameters (λ, μ) in Pa of a deformable body's material ([`lame`]); (0, 0) for other states.
    pub fn lame(&self) -> (f32, f32) {
        if self.state == MatterState::Deformable {
            lame(self.material.young_modulus, self.material.poisson_ratio)
        } else {
            (0.0, 0.0)
        }
    }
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
    pub g_ij: Vec3,
    pub g_ji: Vec3,
}

/// Largest stable time steps for this model, with what limits them.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeStepLimits {
    /// [`sound_limit`]: the speed of sound of the equation of state (all contacts use it; with DFSPH
    /// only contacts between solids, and infinite without a moving solid body).
    pub sound: f32,
    /// The body whose medium is lighter than the equation of state's reference density and so carries
    /// the fastest waves ([`fastest_sound`]), if their stability bound sets the sound limit (below
    /// cfl · spacing / c).
    pub sound_body: Option<String>,
    /// DFSPH only: cfl · spacing / v, v the fastest speed the scene is expected to reach (the CFL
    /// condition on the flow), with what sets v (`solver/dfsph.rs` `flow_limit`).
    pub flow: Option<(f32, String)>,
    /// [`elastic_limit`] for the stiffest deformable body, with its name, times the elastic sub-steps
    /// (`SolverParams::elastic_substeps`: each sub-step of dt/k keeps within the limit).
    pub elastic: Option<(f32, String)>,
    /// [`viscous_limit`] for the most viscous body, with its name.
    pub viscous: Option<(f32, String)>,
}

/// The largest Courant number `world.solver.cfl` may be. Above [`ANALYSED_CFL`] it applies to the acoustic
/// limit only ([`sound_limit`]), whose stability bound is derived (`Kernel::acoustic_cfl_limit`: 1.83 for
/// the default support of 2 spacings, measured 1.8 to 1.9 on the Figure 2 cuboid); a scene may also set
/// no more than [`ACOUSTIC_CFL_MARGIN`] times that bound (a support near 1.8 spacings has the lowest, 1.73).
pub const MAX_CFL: f32 = 1.5;

/// The fraction of the acoustic stability bound (`Kernel::acoustic_cfl_limit`) a scene's cfl may reach:
/// the bound is that of small waves on the rest lattice; a compressed or disordered neighbourhood has a
/// few more neighbours and a somewhat higher top frequency.
pub const ACOUSTIC_CFL_MARGIN: f32 = 0.85;

/// The largest Courant number the elastic and flow limits take ([`elastic_limit`], DFSPH's flow limit):
/// their stability is not analysed beyond it, so a cfl above it only lengthens the acoustic limit.
pub const ANALYSED_CFL: f32 = 1.0;

/// The acoustic CFL limit cfl · spacing / c. The build also holds it within [`ACOUSTIC_CFL_MARGIN`] of the
/// kernel's stability bound for the fastest speed of sound of the moving media ([`fastest_sound`]).
pub fn sound_limit(cfl: f32, spacing: f32, c: f32) -> f32 {
    cfl * spacing / c
}

/// The fastest speed of sound among the moving fluid and deformable bodies, with the body that has it
/// when that is not the equation of state's own c. All media share the stiffness B = ρ_ref c²
/// (`SolverParams::stiffness`), so a medium of density ρ < ρ_ref carries its waves at c sqrt(ρ_ref / ρ): a
/// particle of it is lighter under the same pressure. Rigid bodies are left out (their particles move as
/// one body, far heavier than one particle) and so are static ones.
pub fn fastest_sound(c: f32, rho_ref: f32, bodies: &[Body]) -> (f32, Option<String>) {
    let lightest = bodies
        .iter()
        .filter(|b| matches!(b.state, MatterState::Fluid | MatterState::Deformable) && b.material.density < rho_ref)
        .min_by(|a, b| a.material.density.total_cmp(&b.material.density));
    match lightest {
        Some(b) => (c * (rho_ref / b.material.density).sqrt(), Some(b.name.clone())),
        None => (c, None),
    }
}

/// The elastic CFL limit cfl · spacing / c_p of a deformable body with Lamé parameters (λ, μ) and density
/// ρ, c_p = sqrt((λ + 2μ)/ρ) the P-wave speed (≥ sqrt(E/ρ)); cfl at most [`ANALYSED_CFL`].
pub fn elastic_limit(cfl: f32, spacing: f32, (lambda, mu): (f32, f32), rho: f32) -> f32 {
    cfl.min(ANALYSED_CFL) * spacing / ((lambda + 2.0 * mu) / rho).sqrt()
}

/// The explicit diffusion limit h² ρ / (30 μ) of eq. 3 for a body of density ρ and viscosity μ. The same
/// expression with a time step in place of μ is the largest viscosity stable at that step.
pub fn viscous_limit(h: f32, rho: f32, mu: f32) -> f32 {
    h * h * rho / (30.0 * mu)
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
        match &self.sound_body {
            Some(b) => format!("the speed of sound in body \"{b}\" (lighter than the densest fluid, whose stiffness it shares)"),
            None => "the speed of sound".to_string(),
        }
    }
}

/// A time step limit, s, with the name of the body that sets it.
type BodyLimit = Option<(f32, String)>;
/// A time step limit, s, with the index of the body that sets it.
type BodyIndexLimit = Option<(f32, usize)>;

/// Writes the tightest elastic and viscous time step limits over `bodies` ([`elastic_limit`],
/// [`viscous_limit`]), with the body that sets each, into `limits` (at build, and after a material
/// change). The name goes into the `String` already there (`clone_from`): a change of materials that
/// keeps the limits' bodies, or names no longer than theirs, allocates nothing.
pub(crate) fn material_limits(limits: &mut TimeStepLimits, bodies: &[Body], h: f32, spacing: f32, cfl: f32, substeps: u32) {
    let (mut elastic, mut viscous): (BodyIndexLimit, BodyIndexLimit) = (None, None);
    for (i, b) in bodies.iter().enumerate() {
        let rho = b.material.density;
        if b.state == MatterState::Deformable {
            let dt = elastic_limit(cfl, spacing, b.lame(), rho) * substeps as f32;
            if elastic.is_none_or(|(e, _)| dt < e) {
                elastic = Some((dt, i));
            }
        }
        if b.material.viscosity > 0.0 && b.state != MatterState::Static {
            let dt = viscous_limit(h, rho, b.material.viscosity);
            if viscous.is_none_or(|(v, _)| dt < v) {
                viscous = Some((dt, i));
            }
        }
    }
    name_limit(&mut limits.elastic, elastic, bodies);
    name_limit(&mut limits.viscous, viscous, bodies);
}

/// `slot` = `limit` with its body's name, reusing the name's buffer already in `slot`.
fn name_limit(slot: &mut BodyLimit, limit: BodyIndexLimit, bodies: &[Body]) {
    match (slot.as_mut(), limit) {
        (_, None) => *slot = None,
        (Some((dt, name)), Some((d, b))) => {
            *dt = d;
            name.clone_from(&bodies[b].name);
        }
        (None, Some((d, b))) => *slot = Some((d, bodies[b].name.clone())),
    }
}

/// The solver's constants: resolution, time step and its limits, the equation of state, bounds.
#[derive(Clone, Debug)]
pub struct SolverParams {
    /// The smoothing kernel (support radius `kernel.h`, m).
    pub kernel: Kernel,
    /// Particle spacing (lattice step), m.
    pub spacing: f32,
    /// Rest volume V⁰ = spacing³ of every particle, m³ (eq. 4-5).
    pub rest_volume: f32,
    /// The fixed time step, s.
    pub dt: f32,
    /// Courant number the limits were computed with.
    pub cfl: f32,
    /// Largest stable time steps for the current materials.
    pub limits: TimeStepLimits,
    pub gravity: Vec3,
    /// Domain bounds: a particle leaving them stops the run.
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
    /// δ-SPH density diffusion coefficient δ (0: off; `solver/density_diffusion.rs`).
    pub density_diffusion: f32,
    /// DFSPH's settings when it gives the fluid its pressure (`world.solver.pressure = "dfsph"`); `None`:
    /// the weakly compressible equation of state.
    pub dfsph: Option<crate::solver::dfsph::Settings>,
    /// Sub-steps k of the deformable bodies' elastic force per step (`world.solver.elastic_substeps`):
    /// 1, the elastic force is one of the step's forces; k > 1, it advances in k sub-steps of dt/k
    /// (`step.rs`), and the elastic limit is k times the single step's.
    pub elastic_substeps: u32,
}

/// What a backend reads of the model per particle (index = particle), read-only: [`Model::particles`].
#[derive(Clone, Copy, Debug)]
pub struct Particles<'a> {
    /// Body of each particle (index into [`Model::bodies`]).
    pub body: &'a [u32],
    /// State of matter of each particle (its body's).
    pub state: &'a [MatterState],
    /// Mass m = ρ0 · spacing³, kg.
    pub mass: &'a [f32],
    /// Rest density ρ0 of the particle's body, kg/m³.
    pub rest_density: &'a [f32],
    /// Viscosity μ of the particle's body, Pa·s.
    pub viscosity: &'a [f32],
    /// Solid particles: their own body's number density at rest (self included), 1/m³; 0 for fluid. (As
    /// tearing leaves it: `State::bonds`.)
    pub own_number_density: &'a [f32],
    /// Neighbour-search pair group: `NO_GROUP` (u32::MAX) for fluid particles, the body id for deformable
    /// and rigid ones, one shared id for all static particles; pairs within a group are never listed.
    pub pair_group: &'a [u32],
    /// Static particles (they never move).
    pub fixed: &'a [bool],
    /// Index range of each particle's pair block ([`PAIR_BLOCK`]).
    pub pair_block: &'a [(u32, u32)],
    /// Rest positions x⁰ (deformable reference shape; initial positions for all), m.
    pub rest_position: &'a [Vec3],
    /// Rigid particles: offset from the centre of mass in the body frame, m.
    pub rigid_offset: &'a [Vec3],
    /// Kinetic and static friction coefficients of the particle's body; empty without friction
    /// ([`Model::friction_active`]).
    pub friction: &'a [f32],
    pub static_friction: &'a [f32],
    /// Outward unit surface normal in the body's rest frame (zero inside a body and for fluid); empty
    /// without friction.
    pub rest_normal: &'a [Vec3],
    /// The inverse mass the sticking term of friction is scaled by (1/m deformable, 1/M rigid, 0 static);
    /// empty without friction.
    pub stick_inverse_mass: &'a [f32],
}

/// The elastic reference bonds at rest, in CSR form, read-only: [`Model::bonds`].
#[derive(Clone, Copy, Debug)]
pub struct Bonds<'a> {
    /// Particle i owns `bonds[start[i]..start[i + 1]]`.
    pub start: &'a [u32],
    pub bonds: &'a [Bond],
    /// G_i = Σ_j g_ij over the bonds of i (eq. 6 regrouped).
    pub gradient_sum: &'a [Vec3],
}

/// The per-particle caches of the bodies' states and materials: the one place they are derived (at build,
/// and by [`Model`] when a material changes); materials themselves live once, in [`Body::material`].
pub(crate) struct ParticleCache {
    pub particle_body: Vec<u32>,
    pub particle_state: Vec<MatterState>,
    /// m = ρ0 · V⁰.
    pub mass: Vec<f32>,
    pub rest_density: Vec<f32>,
    pub viscosity: Vec<f32>,
    /// μ_k and μ_s (μ_k when not given); both empty, and `friction_active` false, when no body has friction.
    pub friction: Vec<f32>,
    pub static_friction: Vec<f32>,
    pub friction_active: bool,
}

impl ParticleCache {
    pub fn derive(bodies: &[Body], rest_volume: f32) -> Self {
        let n = bodies.last().map_or(0, |b| b.particles.end);
        let mut c = ParticleCache {
            particle_body: vec![0; n],
            particle_state: vec![MatterState::Fluid; n],
            mass: vec![0.0; n],
            rest_density: vec![0.0; n],
            viscosity: vec![0.0; n],
            friction: vec![0.0; n],
            static_friction: vec![0.0; n],
            friction_active: false,
        };
        for (b, body) in bodies.iter().enumerate() {
            for i in body.particles.clone() {
                c.particle_body[i] = b as u32;
                c.particle_state[i] = body.state;
            }
            let mut m = MaterialArrays {
                mass: &mut c.mass,
                rest_density: &mut c.rest_density,
                viscosity: &mut c.viscosity,
                friction: &mut c.friction,
                static_friction: &mut c.static_friction,
            };
            m.write(body, rest_volume);
        }
        c.friction_active = c.static_friction.iter().any(|&f| f > 0.0);
        if !c.friction_active {
            // Nothing reads them: no memory for them either.
            (c.friction, c.static_friction) = (Vec::new(), Vec::new());
        }
        c
    }
}

/// The per-particle arrays that follow a body's material, borrowed for writing.
struct MaterialArrays<'a> {
    mass: &'a mut [f32],
    rest_density: &'a mut [f32],
    viscosity: &'a mut [f32],
    /// Empty when no body has friction (then nothing is written to them).
    friction: &'a mut [f32],
    static_friction: &'a mut [f32],
}

impl MaterialArrays<'_> {
    /// `body`'s material into its particles' entries, in place: the one formula for each array.
    fn write(&mut self, body: &Body, rest_volume: f32) {
        let (m, r) = (&body.material, body.particles.clone());
        self.mass[r.clone()].fill(m.density * rest_volume);
        self.rest_density[r.clone()].fill(m.density);
        self.viscosity[r.clone()].fill(m.viscosity);
        if !self.friction.is_empty() {
            self.friction[r.clone()].fill(m.friction);
            self.static_friction[r].fill(m.static_friction.unwrap_or(m.friction));
        }
    }
}

/// The static part of a world. Read through its accessors; only [`Model::set_viscosity`] and
/// [`Model::set_elasticity`] change it, keeping the per-particle arrays derived from the bodies' materials
/// (in place: no per-particle array is ever reallocated or moved after build).
#[derive(Clone, Debug)]
pub struct Model {
    pub(crate) bodies: Vec<Body>,
    pub(crate) rigids: Vec<RigidBody>,
    pub(crate) solver: SolverParams,

    // Per particle (index = particle). Derived from the bodies by `ParticleCache::derive` at build; a
    // material change writes the changed body's entries in place (`Model::material_changed`).
    pub(crate) particle_body: Vec<u32>,
    pub(crate) particle_state: Vec<MatterState>,
    pub(crate) mass: Vec<f32>,
    pub(crate) rest_density: Vec<f32>,
    pub(crate) viscosity: Vec<f32>,
    /// Friction coefficients μ_k ≤ μ_s per particle (0 for fluid); empty without friction.
    pub(crate) friction: Vec<f32>,
    pub(crate) static_friction: Vec<f32>,
    /// Any solid body with friction: without, the force pass skips the friction term entirely.
    pub(crate) friction_active: bool,

    // Per particle, from the rest shapes (see `Particles`).
    pub(crate) own_number_density: Vec<f32>,
    pub(crate) pair_group: Vec<u32>,
    pub(crate) fixed: Vec<bool>,
    /// Index range of the pair block of each particle: a fluid body's particles are cut into blocks of
    /// the aligned index ranges of [`PAIR_BLOCK`] particles, and a pair inside a block is evaluated once,
    /// for both particles (`NeighborGrid::update_blocked`). Other particles are blocks of their own.
    pub(crate) pair_block: Vec<(u32, u32)>,
    pub(crate) rest_position: Vec<Vec3>,
    pub(crate) rigid_offset: Vec<Vec3>,
    pub(crate) rest_normal: Vec<Vec3>,
    pub(crate) stick_inverse_mass: Vec<f32>,

    /// Elastic reference bonds in CSR form: particle i owns `bonds[bond_start[i]..bond_start[i+1]]`.
    pub(crate) bond_start: Vec<u32>,
    pub(crate) bonds: Vec<Bond>,
    pub(crate) bond_gradient_sum: Vec<Vec3>,
    /// Per body: compute the forces on a static body's particles (a probe, `BodyDesc::probe`). Off by
    /// default: static particles never move, so only a reading needs them.
    pub(crate) static_force: Vec<bool>,
}

impl Model {
    /// The bodies, in the order of `SceneDesc::bodies`.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// Mass properties of the rigid bodies (`Body::rigid` indexes them).
    pub fn rigids(&self) -> &[RigidBody] {
        &self.rigids
    }

    /// The solver's constants (dt, kernel, speed of sound, stiffness, limits, ...).
    pub fn solver(&self) -> &SolverParams {
        &self.solver
    }

    /// The per-particle constants, read-only (what a second backend uploads).
    pub fn particles(&self) -> Particles<'_> {
        Particles {
            body: &self.particle_body,
            state: &self.particle_state,
            mass: &self.mass,
            rest_density: &self.rest_density,
            viscosity: &self.viscosity,
            own_number_density: &self.own_number_density,
            pair_group: &self.pair_group,
            fixed: &self.fixed,
            pair_block: &self.pair_block,
            rest_position: &self.rest_position,
            rigid_offset: &self.rigid_offset,
            friction: &self.friction,
            static_friction: &self.static_friction,
            rest_normal: &self.rest_normal,
            stick_inverse_mass: &self.stick_inverse_mass,
        }
    }

    /// The elastic reference bonds at rest (CSR), read-only. Tearing changes a copy: `State::bonds`.
    pub fn bonds(&self) -> Bonds<'_> {
        Bonds { start: &self.bond_start, bonds: &self.bonds, gradient_sum: &self.bond_gradient_sum }
    }

    /// Whether the friction term is evaluated at all (some solid body has friction).
    pub fn friction_active(&self) -> bool {
        self.friction_active
    }

    /// Whether the forces on static body `b`'s particles are computed (it is a probe: `BodyDesc::probe`).
    pub fn static_force(&self, b: usize) -> bool {
        self.static_force.get(b).copied().unwrap_or(false)
    }

    /// Make body `b` a probe between steps, as `BodyDesc::probe` does at build (an interactive reading, the
    /// Python API's `World.body`): a static body's particles then get their forces from the next step on.
    pub fn set_probe(&mut self, b: usize) {
        if let Some(f) = self.static_force.get_mut(b) {
            *f = true;
        }
    }

    /// Change a body's viscosity μ (Pa·s) between steps (interactive tuning). Refused, leaving the model
    /// as it was, when μ is negative or not finite, or when the fixed dt would exceed the viscous limit
    /// ([`viscous_limit`]).
    pub fn set_viscosity(&mut self, body: usize, mu: f32) -> Result<(), String> {
        let b = self.bodies.get(body).ok_or_else(|| format!("no body #{body}"))?;
        if !(mu.is_finite() && mu >= 0.0) {
            return Err(format!("viscosity must be a non-negative number of Pa·s, got {mu}"));
        }
        if mu > 0.0 && b.state != MatterState::Static {
            let limit = viscous_limit(self.solver.kernel.h, b.material.density, mu);
            if self.solver.dt > limit {
                return Err(format!(
                    "viscosity {mu} Pa·s of body \"{}\" needs dt ≤ {limit:.3e} s, the world steps at {:.3e} s",
                    b.name, self.solver.dt
                ));
            }
        }
        self.bodies[body].material.viscosity = mu;
        self.material_changed(body);
        Ok(())
    }

    /// Change a deformable body's Young's modulus (Pa) and Poisson ratio between steps. Refused, leaving
    /// the model as it was, for a body that is not deformable, values out of range (E > 0, 0 ≤ ν < 0.5),
    /// or when the fixed dt would exceed the elastic limit ([`elastic_limit`]).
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
        let p = &self.solver;
        let limit = elastic_limit(p.cfl, p.spacing, lame(young_modulus, poisson_ratio), b.material.density) * p.elastic_substeps as f32;
        if p.dt > limit {
            return Err(format!(
                "E = {young_modulus} Pa, ν = {poisson_ratio} for body \"{}\" needs dt ≤ {limit:.3e} s, the world steps at {:.3e} s",
                b.name, p.dt
            ));
        }
        let m = &mut self.bodies[body].material;
        m.young_modulus = young_modulus;
        m.poisson_ratio = poisson_ratio;
        self.material_changed(body);
        Ok(())
    }

    /// The largest viscosity (Pa·s) body `body` may take at the fixed dt: μ ≤ h² ρ / (30 dt), the
    /// explicit limit of eq. 3 ([`viscous_limit`] solved for μ; infinite for static bodies, whose viscosity
    /// only enters their contacts).
    pub fn max_stable_viscosity(&self, body: usize) -> f32 {
        match self.bodies.get(body) {
            Some(b) if b.state != MatterState::Static => viscous_limit(self.solver.kernel.h, b.material.density, self.solver.dt),
            Some(_) => f32::INFINITY,
            None => 0.0,
        }
    }

    /// The largest Young's modulus (Pa) deformable body `body` may take with Poisson ratio `nu` at the
    /// fixed dt (its sub-step dt/k with elastic sub-steps): [`elastic_limit`] solved for E, with λ + 2μ = E (1 − ν) / ((1 + ν)(1 − 2ν)). Zero for
    /// bodies that are not deformable.
    pub fn max_stable_young_modulus(&self, body: usize, nu: f32) -> f32 {
        match self.bodies.get(body) {
            Some(b) if b.state == MatterState::Deformable && (0.0..0.5).contains(&nu) => {
                let c = self.solver.cfl.min(ANALYSED_CFL) * self.solver.spacing * self.solver.elastic_substeps as f32 / self.solver.dt;
                b.material.density * c * c * (1.0 + nu) * (1.0 - 2.0 * nu) / (1.0 - nu)
            }
            _ => 0.0,
        }
    }

    /// After body `body`'s material changed: its particles' entries of the per-particle arrays, written in
    /// place (the arrays never move, so a view of them held outside, as the Python API's, stays valid),
    /// and the elastic and viscous limits. Neither friction nor the state of matter changes here, so
    /// `friction_active` and the other arrays stay as built.
    fn material_changed(&mut self, body: usize) {
        let mut m = MaterialArrays {
            mass: &mut self.mass,
            rest_density: &mut self.rest_density,
            viscosity: &mut self.viscosity,
            friction: &mut self.friction,
            static_friction: &mut self.static_friction,
        };
        m.write(&self.bodies[body], self.solver.rest_volume);
        let p = &mut self.solver;
        material_limits(&mut p.limits, &self.bodies, p.kernel.h, p.spacing, p.cfl, p.elastic_substeps);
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
}
