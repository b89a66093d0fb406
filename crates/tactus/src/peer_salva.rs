//! `tactus bench --peer salva` (feature `salva`): the same Figure 2 cuboids run with the salva3d 0.11 SPH
//! engine, so `tactus bench` can print tactus's steps/s and real-time factor over salva's.
//!
//! What is matched, per case:
//! - the particles: the medium's particles are the positions tactus samples for its "medium" body
//!   (`bench::scene`, built with `tactus_core::build`), and the static tank or ground particles become one
//!   salva boundary object, so both engines step exactly the same particle count;
//! - particle radius spacing/2 and kernel support radius 2 × spacing (salva: `smoothing_factor` = 2, its
//!   kernel radius being `particle_radius × smoothing_factor × 2`), both cubic splines of compact support;
//! - gravity and the time step: tactus's `model.solver().dt` and `model.solver().gravity`. salva 0.11's `LiquidWorld::step(dt)`
//!   runs substeps until `dt` is consumed, but its `TimestepManager::compute_substep` returns the whole
//!   `dt` (the CFL-adaptive substepping is commented out in its source), so each `step(dt)` is a single
//!   substep of exactly `dt`; nothing had to be forced. The run checks it: `substeps_per_step` counts
//!   salva's own substep counter, and a case fails if it is not 1.
//!
//! What cannot be matched (different methods, by design of the comparison): salva's pressure is DFSPH
//! (iterative, incompressible: its default solver, tolerances at their defaults), tactus's is weakly
//! compressible and explicit; salva's deformable case is the same DFSPH fluid plus Becker et al. 2009
//! corotated elasticity (linear strain, E and ν of the tactus material); viscosity is salva's explicit
//! Monaghan artificial viscosity with its speed of sound set to tactus's (15 m/s) and its coefficient
//! from ν ≈ α c h / 10 (an approximation of tactus's physical viscosity μ, not an exact match); salva's
//! particle mass is ρ₀ · 0.8 (2r)³, tactus's ρ₀ · spacing³.

use std::time::Instant;

use salva3d::math::Vector;
use salva3d::object::interaction_groups::InteractionGroups;
use salva3d::object::{Boundary, Fluid, FluidHandle};
use salva3d::solver::{ArtificialViscosity, Becker2009Elasticity, DFSPHSolver};
use salva3d::LiquidWorld;
use serde::Serialize;
use tactus_core::{build, MatterState};

use crate::bench::{self, CaseResult};

/// The engine and version in the records.
pub const ENGINE: &str = "salva3d 0.11 (DFSPH, parallel)";

/// One case run with salva.
#[derive(Clone, Debug, Serialize)]
pub struct PeerResult {
    pub engine: String,
    pub medium: String,
    /// Particles of the medium (salva fluid particles), the same positions as tactus's medium body.
    pub particles: usize,
    /// Static tank or ground particles (one salva boundary object).
    pub boundary_particles: usize,
    pub steps_per_second: f64,
    pub ms_per_step: f64,
    /// The dt passed to `LiquidWorld::step`, s (tactus's `model.solver().dt`).
    pub dt_s: f64,
    /// salva substeps per `step` call over the timed steps (1: a single substep of dt).
    pub substeps_per_step: f64,
    pub real_time_factor: f64,
    pub particle_radius_m: f64,
    pub kernel_radius_m: f64,
    /// Non-pressure forces on the medium, in words.
    pub forces: Vec<String>,
    pub threads: usize,
    pub timed_steps: u64,
}

/// Whether salva has a counterpart for `medium` (it has no rigid bodies without its rapier coupling).
pub fn supports(medium: MatterState) -> bool {
    matches!(medium, MatterState::Fluid | MatterState::Deformable)
}

fn vector(p: glam::Vec3) -> Vector<f32> {
    Vector::new(p.x, p.y, p.z)
}

/// A salva world holding one `bench::scene` case.
pub struct SalvaCase {
    pub world: LiquidWorld,
    pub fluid: FluidHandle,
    pub dt: f32,
    pub gravity: Vector<f32>,
    pub boundary_particles: usize,
    pub forces: Vec<String>,
    /// salva substeps taken by all `step` calls so far.
    pub substeps: u64,
    pub steps: u64,
}

impl SalvaCase {
    /// The `bench::scene(medium, particles, spacing)` case in salva, with tactus's particles, dt and gravity.
    pub fn new(medium: MatterState, particles: usize, spacing: f32) -> Result<Self, String> {
        if !supports(medium) {
            return Err(format!("salva has no counterpart for the {} medium", medium.name()));
        }
        let desc = bench::scene(medium, particles, spacing);
        let (model, state) = build(&desc).map_err(|e| e.to_string())?;
        let b = model.body_index("medium").ok_or("bench scene without a medium body")?;
        let body = &model.bodies()[b];
        let medium_pts: Vec<Vector<f32>> = state.position[body.particles.clone()].iter().map(|&p| vector(p)).collect();
        let static_pts: Vec<Vector<f32>> = model
            .bodies()
            .iter()
            .filter(|o| o.state == MatterState::Static)
            .flat_map(|o| state.position[o.particles.clone()].iter().map(|&p| vector(p)))
            .collect();

        let radius = spacing * 0.5;
        // Kernel radius = radius × smoothing_factor × 2 = 2 × spacing = tactus's support radius.
        let smoothing_factor = model.solver().kernel.h / (2.0 * radius);
        let mut world = LiquidWorld::new(DFSPHSolver::<salva3d::kernel::CubicSplineKernel>::new(), radius, smoothing_factor, 1.0);
        debug_assert!((world.h() - model.solver().kernel.h).abs() < 1e-6);
        let material = body.material;
        let mut fluid = Fluid::new(medium_pts, radius, material.density, InteractionGroups::default());
        let mut forces = Vec::new();
        if material.viscosity > 0.0 {
            // Monaghan: kinematic viscosity ν ≈ α c h / 10 in 3-D; salva's μ_ij uses its kernel radius.
            let c = model.solver().speed_of_sound;
            let alpha = 10.0 * material.viscosity / material.density / (c * world.h());
            let mut visc = ArtificialViscosity::new(alpha, alpha);
            visc.speed_of_sound = c;
            forces.push(format!("ArtificialViscosity(alpha={alpha:.4}, c={c} m/s, ≈ mu={} Pa·s)", material.viscosity));
            fluid.nonpressure_forces.push(Box::new(visc));
        }
        if medium == MatterState::Deformable {
            let (e, nu) = (material.young_modulus, material.poisson_ratio);
            fluid.nonpressure_forces.push(Box::new(Becker2009Elasticity::<salva3d::kernel::CubicSplineKernel, salva3d::kernel::CubicSplineKernel>::new(e, nu, false)));
            forces.push(format!("Becker2009Elasticity(E={e} Pa, nu={nu}, linear strain)"));
        }
        let fluid = world.add_fluid(fluid);
        let boundary_particles = static_pts.len();
        let _ = world.add_boundary(Boundary::new(static_pts, InteractionGroups::default()));
        Ok(Self { world, fluid, dt: model.solver().dt, gravity: vector(model.solver().gravity), boundary_particles, forces, substeps: 0, steps: 0 })
    }

    /// One `LiquidWorld::step(dt)`.
    pub fn step(&mut self) {
        self.world.step(self.dt, &self.gravity);
        self.substeps += self.world.counters.nsubsteps as u64;
        self.steps += 1;
    }

    /// The medium's particle positions.
    pub fn positions(&self) -> &[Vector<f32>] {
        &self.world.fluids().get(self.fluid).expect("the medium fluid").positions
    }

    pub fn particle_count(&self) -> usize {
        self.positions().len()
    }
}

/// Run one case as `bench::run_case` does: `warmup` steps, then `blocks` timed blocks of at least
/// `block_seconds` wall time each; steps/s is the median over blocks. Runs on a rayon worker thread.
pub fn run_case(medium: MatterState, particles: usize, spacing: f32, warmup: u64, blocks: usize, block_seconds: f64) -> Result<PeerResult, String> {
    crate::run::in_pool(|| run_case_here(medium, particles, spacing, warmup, blocks, block_seconds))
}

fn run_case_here(medium: MatterState, particles: usize, spacing: f32, warmup: u64, blocks: usize, block_seconds: f64) -> Result<PeerResult, String> {
    let mut case = SalvaCase::new(medium, particles, spacing)?;
    for _ in 0..warmup {
        case.step();
    }
    let (substeps0, steps0) = (case.substeps, case.steps);
    let mut block_rates = Vec::new();
    for _ in 0..blocks {
        let start = Instant::now();
        let mut n = 0u64;
        while n == 0 || start.elapsed().as_secs_f64() < block_seconds {
            case.step();
            n += 1;
        }
        block_rates.push(n as f64 / start.elapsed().as_secs_f64());
    }
    let timed_steps = case.steps - steps0;
    let substeps_per_step = (case.substeps - substeps0) as f64 / timed_steps as f64;
    if substeps_per_step != 1.0 {
        return Err(format!("salva took {substeps_per_step} substeps per step of dt = {} s, not 1: dt is not matched", case.dt));
    }
    if case.positions().iter().any(|p| !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite())) {
        return Err(format!("salva {} {particles}: non-finite particle positions", medium.name()));
    }
    let sps = crate::bench::median(&mut block_rates);
    Ok(PeerResult {
        engine: ENGINE.into(),
        medium: medium.name().into(),
        particles: case.particle_count(),
        boundary_particles: case.boundary_particles,
        steps_per_second: sps,
        ms_per_step: 1e3 / sps,
        dt_s: case.dt as f64,
        substeps_per_step,
        real_time_factor: sps * case.dt as f64,
        particle_radius_m: case.world.particle_radius() as f64,
        kernel_radius_m: case.world.h() as f64,
        forces: case.forces.clone(),
        threads: rayon::current_num_threads(),
        timed_steps,
    })
}

/// Print tactus against salva, one line per case salva ran (`peers[i]` belongs to `results[i]`).
pub fn print_comparison(results: &[CaseResult], peers: &[Option<PeerResult>]) {
    println!();
    println!("tactus vs {ENGINE}: same particles, dt and gravity; salva's step(dt) is one substep of dt (checked)");
    println!(
        "{:<11} {:>9} {:>8} {:>13} {:>12} {:>9} {:>9} {:>10} {:>10}",
        "medium", "particles", "static", "tactus st/s", "salva st/s", "st/s t:s", "RTF t:s", "tactus dt", "salva dt"
    );
    for (r, p) in results.iter().zip(peers) {
        let Some(p) = p else {
            println!("{:<11} {:>9} {:>8} {:>13.1} {:>12} (salva has no rigid bodies)", r.medium, r.particles, r.static_particles, r.steps_per_second, "-");
            continue;
        };
        println!(
            "{:<11} {:>9} {:>8} {:>13.1} {:>12.1} {:>9.2} {:>9.2} {:>8.4}ms {:>8.4}ms",
            r.medium,
            r.particles,
            r.static_particles,
            r.steps_per_second,
            p.steps_per_second,
            r.steps_per_second / p.steps_per_second,
            r.real_time_factor / p.real_time_factor,
            r.dt_s * 1e3,
            p.dt_s * 1e3
        );
    }
    if let Some(p) = peers.iter().flatten().next() {
        println!(
            "ratios are tactus over salva; salva: DFSPH pressure (default tolerances), particle radius {:.4} m, kernel radius {:.4} m, {} threads",
            p.particle_radius_m, p.kernel_radius_m, p.threads
        );
    }
    let mut shown: Vec<&str> = Vec::new();
    for p in peers.iter().flatten() {
        if !shown.contains(&p.medium.as_str()) {
            shown.push(&p.medium);
            println!("salva {} forces: {}", p.medium, p.forces.join(", "));
        }
    }
}
