//! Descriptions -> (Model, State): sample every body, derive solver constants, check the time step.

use glam::{DMat3, DQuat, DVec3, Mat3, Quat, Vec3};

use crate::desc::{BodyDesc, MatterState, SceneDesc, WorldDesc};
use crate::solver::kernel::Kernel;
use crate::math::outer;
use crate::model::{material_limits, sound_limit, Body, Bond, Model, ParticleCache, RigidBody, SolverParams, TimeStepLimits, PAIR_BLOCK};
use crate::solver::neighbors::NeighborGrid;
use crate::geometry;
use crate::state::{RigidState, State};
use crate::checks::{self, Limits};
use crate::BuildError;

fn world_err(field: &str, message: String) -> BuildError {
    BuildError { body: None, field: field.to_string(), message }
}

fn body_err(b: usize, field: &str, message: String) -> BuildError {
    BuildError { body: Some(b), field: field.to_string(), message }
}

fn positive(v: f32) -> bool {
    v.is_finite() && v > 0.0
}

fn check_world(w: &WorldDesc) -> Result<(), BuildError> {
    if !w.gravity.is_finite() {
        return Err(world_err("world.gravity", format!("must be three finite numbers (m/s²), got {}", w.gravity)));
    }
    if !positive(w.spacing) {
        return Err(world_err("world.spacing", format!("must be a positive length in m, got {}", w.spacing)));
    }
    if let Some(dt) = w.dt {
        if !positive(dt) {
            return Err(world_err("world.dt", format!("must be a positive time in s, got {dt}")));
        }
    }
    if !(w.duration.is_finite() && w.duration >= 0.0) {
        return Err(world_err("world.duration", format!("must be a non-negative time in s, got {}", w.duration)));
    }
    if !(w.domain_min.is_finite() && w.domain_max.is_finite() && w.domain_min.cmplt(w.domain_max).all()) {
        return Err(world_err(
            "world.domain",
            format!("min must be below max on every axis, got min {} max {}", w.domain_min, w.domain_max),
        ));
    }
    let s = &w.solver;
    if let Some(h) = s.support_radius {
        if !(h.is_finite() && h >= w.spacing && h <= 4.0 * w.spacing) {
            return Err(world_err(
                "world.solver.support_radius",
                format!("must be between 1 and 4 times the spacing ({} m), got {h}", w.spacing),
            ));
        }
    }
    if let Some(c) = s.speed_of_sound {
        if !positive(c) {
            return Err(world_err("world.solver.speed_of_sound", format!("must be a positive speed in m/s, got {c}")));
        }
    }
    if !(s.cfl.is_finite() && s.cfl > 0.0 && s.cfl <= crate::model::MAX_CFL) {
        return Err(world_err("world.solver.cfl", format!("must be in (0, {}], got {}", crate::model::MAX_CFL, s.cfl)));
    }
    if !(1..=crate::desc::MAX_ELASTIC_SUBSTEPS).contains(&s.elastic_substeps) {
        return Err(world_err(
            "world.solver.elastic_substeps",
            format!("must be a whole number from 1 to {}, got {}", crate::desc::MAX_ELASTIC_SUBSTEPS, s.elastic_substeps),
        ));
    }
    if let Some(v) = s.max_speed {
        if !positive(v) {
            return Err(world_err("world.solver.max_speed", format!("must be a positive speed in m/s, got {v}")));
        }
    }
    if !(s.density_diffusion.is_finite() && (0.0..=1.0).contains(&s.density_diffusion)) {
        return Err(world_err("world.solver.density_diffusion", format!("must be a number in [0, 1] (0: off), got {}", s.density_diffusion)));
    }
    crate::solver::dfsph::check_settings(s).map_err(|(field, message)| world_err(field, message))?;
    Ok(())
}

fn check_body(b: usize, d: &BodyDesc, seen: &[String]) -> Result<(), BuildError> {
    if d.name.trim().is_empty() {
        return Err(body_err(b, "name", "must be a non-empty string".into()));
    }
    if seen.contains(&d.name) {
        return Err(body_err(b, "name", format!("\"{}\" is used by another body; names must be unique", d.name)));
    }
    let m = &d.material;
    if !positive(m.density) {
        return Err(body_err(b, "material.density", format!("must be a positive density in kg/m³, got {}", m.density)));
    }
    if !(m.viscosity.is_finite() && m.viscosity >= 0.0) {
        return Err(body_err(b, "material.viscosity", format!("must be a non-negative viscosity in Pa·s, got {}", m.viscosity)));
    }
    check_friction(b, d)?;
    if d.state == MatterState::Deformable {
        if !positive(m.young_modulus) {
            return Err(body_err(b, "material.young_modulus", format!("must be a positive modulus in Pa, got {}", m.young_modulus)));
        }
        if !(m.poisson_ratio.is_finite() && (0.0..0.5).contains(&m.poisson_ratio)) {
            return Err(body_err(b, "material.poisson_ratio", format!("must be in [0, 0.5), got {}", m.poisson_ratio)));
        }
    }
    check_tearing(b, d)?;
    for (v, f) in [(d.position, "position"), (d.velocity, "velocity"), (d.angular_velocity, "angular_velocity")] {
        if !v.is_finite() {
            return Err(body_err(b, f, format!("must be three finite numbers, got {v}")));
        }
    }
    if !d.rotation.is_finite() || (d.rotation.length() - 1.0).abs() > 1e-3 {
        return Err(body_err(b, "rotation", format!("must be a finite rotation, got {:?}", d.rotation)));
    }
    if d.color.iter().any(|c| !(c.is_finite() && (0.0..=1.0).contains(c))) {
        return Err(body_err(b, "color", format!("components must be in [0, 1], got {:?}", d.color)));
    }
    Ok(())
}

/// `material.tear_strain` / `tear_stress`: positive, on a deformable body, and the stress only with a strain.
fn check_tearing(b: usize, d: &BodyDesc) -> Result<(), BuildError> {
    let m = &d.material;
    for (v, f, unit) in [(m.tear_strain, "material.tear_strain", "a strain (dimensionless)"), (m.tear_stress, "material.tear_stress", "a stress in Pa")] {
        let Some(v) = v else { continue };
        if d.state != MatterState::Deformable {
            return Err(body_err(b, f, format!("only deformable bodies tear, and this body is {}; remove it", d.state.name())));
        }
        if !positive(v) {
            return Err(body_err(b, f, format!("must be {unit} > 0, got {v}")));
        }
    }
    if m.tear_stress.is_some() && m.tear_strain.is_none() {
        return Err(body_err(b, "material.tear_stress", "needs material.tear_strain too (the stress is an extra criterion)".into()));
    }
    Ok(())
}

/// Friction coefficients: finite, ≥ 0, static ≥ kinetic, and none on a fluid (fluid–solid contact keeps the
/// viscosity coupling of eq. 7).
fn check_friction(b: usize, d: &BodyDesc) -> Result<(), BuildError> {
    let m = &d.material;
    for (v, f) in [(Some(m.friction), "material.friction"), (m.static_friction, "material.static_friction")] {
        let Some(v) = v else { continue };
        if !(v.is_finite() && v >= 0.0) {
            return Err(body_err(b, f, format!("must be a non-negative friction coefficient, got {v}")));
        }
        if d.state == MatterState::Fluid && v > 0.0 {
            return Err(body_err(b, f, "does not apply to a fluid (fluid–solid contact is the viscosity coupling); remove it".into()));
        }
    }
    if let Some(s) = m.static_friction {
        if s < m.friction {
            return Err(body_err(
                b,
                "material.static_friction",
                format!("must be at least material.friction ({}), got {s}", m.friction),
            ));
        }
    }
    Ok(())
}

/// [`build_with`] under the default [`Limits`]: no particle or memory budget, at most
/// [`checks::DEFAULT_MAX_STEPS`] steps, no overlap allowed.
pub fn build(desc: &SceneDesc) -> Result<(Model, State), BuildError> {
    build_with(desc, &Limits::default())
}

/// Sample every body, derive solver constants, check the time step, and make the world; with
/// `world.settle`, the fluid is settled before t = 0 ([`crate::settle`]).
///
/// Before anything is sampled, the particle count and memory are estimated and checked against `budget`;
/// after sampling, overlapping bodies, a speed of sound below the scene's speeds and a step count above
/// `budget.max_steps` are refused ([`crate::checks`]).
///
/// Defaults: support radius h = 2 × spacing; speed of sound c = max(10 sqrt(2|g|H), 10 v₀, 1 m/s) with H the
/// height of the bounding box of all non-static particles and v₀ the fastest initial speed, so that the
/// density error (v/c)² stays near 1%; dt = the largest stable step; max speed = c.
pub fn build_with(desc: &SceneDesc, budget: &Limits) -> Result<(Model, State), BuildError> {
    let w = &desc.world;
    check_world(w)?;
    if desc.bodies.is_empty() {
        return Err(world_err("body", "a scene needs at least one [[body]]".into()));
    }
    crate::settle::check(desc)?;
    checks::check_budget(desc, budget)?;
    let s = w.spacing;
    let kernel = Kernel::new(w.solver.support_radius.unwrap_or(2.0 * s));
    let rest_volume = s * s * s;

    let Sampled { mut bodies, position, mut velocity } = sample_bodies(desc)?;
    let cache = ParticleCache::derive(&bodies, rest_volume);
    checks::check_overlap(desc, &bodies, &cache.particle_body, &position, budget)?;
    let rigid = rigid_bodies(desc, &mut bodies, &cache.mass, &position, &mut velocity);
    let solver = solver_params(desc, &bodies, &cache.particle_body, &position, &velocity, kernel, budget)?;
    let model = make_model(desc, bodies, rigid.rigids, solver, cache, position.clone(), rigid.offset);
    let mut state = initial_state(&model, position, velocity, rigid.states);
    crate::settle::settle(desc, &model, &mut state)?;
    Ok((model, state))
}

/// The bodies sampled into one particle set, bodies contiguous, with their initial velocities.
struct Sampled {
    bodies: Vec<Body>,
    position: Vec<Vec3>,
    velocity: Vec<Vec3>,
}

/// Check and sample every body, in the world frame; initial velocities v + ω × (x − centroid) (rigid
/// bodies get theirs about the centre of mass in [`rigid_bodies`]).
fn sample_bodies(desc: &SceneDesc) -> Result<Sampled, BuildError> {
    let (w, s) = (&desc.world, desc.world.spacing);
    let mut names: Vec<String> = Vec::new();
    let mut bodies = Vec::with_capacity(desc.bodies.len());
    let mut position: Vec<Vec3> = Vec::new();
    let mut velocity: Vec<Vec3> = Vec::new();
    for (b, d) in desc.bodies.iter().enumerate() {
        check_body(b, d, &names)?;
        names.push(d.name.clone());
        let local = geometry::sample(&d.shape, &d.fill, s).map_err(|e| {
            // Errors about the shell point at `shell`, the others at the shape.
            let field = if e.0.starts_with("shell") { "fill.shell_thickness" } else { "shape" };
            body_err(b, field, e.0)
        })?;
        let start = position.len();
        let world_pts: Vec<Vec3> = local.iter().map(|&p| d.position + d.rotation * p).collect();
        let centroid = world_pts.iter().fold(Vec3::ZERO, |a, &p| a + p) / world_pts.len().max(1) as f32;
        for p in world_pts {
            if !(p.cmpge(w.domain_min).all() && p.cmple(w.domain_max).all()) {
                return Err(body_err(
                    b,
                    "position",
                    format!("body \"{}\" has particles outside the world domain (at {p}); move it or enlarge world.domain", d.name),
                ));
            }
            position.push(p);
            let v = if d.state == MatterState::Static { Vec3::ZERO } else { d.velocity + d.angular_velocity.cross(p - centroid) };
            velocity.push(v);
        }
        bodies.push(Body {
            name: d.name.clone(),
            state: d.state,
            material: d.material,
            color: d.color,
            particles: start..position.len(),
            rigid: None,
        });
    }
    Ok(Sampled { bodies, position, velocity })
}

/// The rigid bodies' mass properties, initial states and particle offsets.
struct Rigids {
    rigids: Vec<RigidBody>,
    states: Vec<RigidState>,
    offset: Vec<Vec3>,
}

/// Rigid bodies: mass properties from the particles; body frame = world frame at t = 0. Sets `Body::rigid`
/// and the rigid velocity field v + ω × (x − com) of their particles.
fn rigid_bodies(desc: &SceneDesc, bodies: &mut [Body], mass: &[f32], position: &[Vec3], velocity: &mut [Vec3]) -> Rigids {
    let s = desc.world.spacing;
    let mut rigids = Vec::new();
    let mut states = Vec::new();
    let mut offset = vec![Vec3::ZERO; position.len()];
    for (b, body) in bodies.iter_mut().enumerate() {
        if body.state != MatterState::Rigid {
            continue;
        }
        let range = body.particles.clone();
        let m_total: f64 = range.clone().map(|i| mass[i] as f64).sum();
        let com = range.clone().map(|i| position[i].as_dvec3() * mass[i] as f64).fold(DVec3::ZERO, |a, v| a + v) / m_total;
        // Each particle is a small cube of side s: its own inertia m s²/6 about its centre.
        let mut inertia = DMat3::ZERO;
        for i in range.clone() {
            let r = position[i].as_dvec3() - com;
            let m = mass[i] as f64;
            inertia += (DMat3::from_diagonal(DVec3::splat(r.length_squared() + (s as f64).powi(2) / 6.0))
                - DMat3::from_cols(r * r.x, r * r.y, r * r.z))
                * m;
            offset[i] = (position[i].as_dvec3() - com).as_vec3();
        }
        let d = &desc.bodies[b];
        let omega = d.angular_velocity.as_dvec3();
        body.rigid = Some(rigids.len());
        rigids.push(RigidBody { body: b, mass: m_total, inertia, inv_inertia: inertia.inverse() });
        let v = d.velocity.as_dvec3();
        states.push(RigidState {
            position: com,
            orientation: DQuat::IDENTITY,
            linear_momentum: v * m_total,
            angular_momentum: inertia * omega,
            velocity: v,
            angular_velocity: omega,
        });
        for i in range {
            velocity[i] = (v + omega.cross(position[i].as_dvec3() - com)).as_vec3();
        }
    }
    Rigids { rigids, states, offset }
}

/// The solver constants: speed of sound (given, checked against the scene's speeds, or derived), stiffness,
/// time step limits and dt (refused above the largest stable one), checked against `budget.max_steps`.
fn solver_params(
    desc: &SceneDesc,
    bodies: &[Body],
    particle_body: &[u32],
    position: &[Vec3],
    velocity: &[Vec3],
    kernel: Kernel,
    budget: &Limits,
) -> Result<SolverParams, BuildError> {
    let (w, s, h) = (&desc.world, desc.world.spacing, kernel.h);
    let g = w.gravity.length();
    let (mut lo, mut hi) = (f32::MAX, f32::MIN);
    let (mut v0, mut fastest) = (0.0f32, None);
    for i in 0..position.len() {
        let b = particle_body[i] as usize;
        if bodies[b].state != MatterState::Static {
            lo = lo.min(position[i].y);
            hi = hi.max(position[i].y);
            if velocity[i].length() > v0 {
                (v0, fastest) = (velocity[i].length(), Some(b));
            }
        }
    }
    let height = if lo <= hi { hi - lo + s } else { 0.0 };
    let c = w.solver.speed_of_sound.unwrap_or_else(|| (10.0 * (2.0 * g * height).sqrt()).max(10.0 * v0).max(1.0));
    if let Some(c) = w.solver.speed_of_sound {
        let (speed, why) = checks::scene_speed(g, height, (v0, fastest.map(|b| bodies[b].name.as_str())));
        checks::check_speed_of_sound(c, speed, &why)?;
    }
    let rho_ref = bodies
        .iter()
        .filter(|b| b.state == MatterState::Fluid)
        .map(|b| b.material.density)
        .fold(None, |a: Option<f32>, d| Some(a.map_or(d, |a| a.max(d))))
        .unwrap_or(1000.0);
    let cfl = w.solver.cfl;
    // The largest Courant number the kernel's acoustic stability bound allows, where something can come
    // near it: a cfl above 1 (the bound is at least 1.73) or a medium lighter than the densest fluid.
    let (fastest_c, light) = crate::model::fastest_sound(c, rho_ref, bodies);
    let most = (cfl > crate::model::ANALYSED_CFL || light.is_some()).then(|| {
        let bound = kernel.acoustic_cfl_limit(s);
        (bound, crate::model::ACOUSTIC_CFL_MARGIN * bound)
    });
    if let Some((bound, most)) = most.filter(|&(_, most)| cfl > most) {
        return Err(world_err(
            "world.solver.cfl",
            format!(
                "{cfl} is above {most:.3}, {} of the acoustic stability bound {bound:.3} of the support radius {h} m at spacing {s} m (docs/physics.md, Time step); use cfl ≤ {most:.3}",
                crate::model::ACOUSTIC_CFL_MARGIN
            ),
        ));
    }
    // cfl · s / c, and never past that margin for the fastest medium's sound.
    let (mut sound, mut sound_body) = (sound_limit(cfl, s, c), None);
    if let Some((_, most)) = most {
        let stable = sound_limit(most, s, fastest_c);
        if stable < sound {
            (sound, sound_body) = (stable, light);
        }
    }
    let mut limits = TimeStepLimits { sound, sound_body, flow: None, elastic: None, viscous: None };
    material_limits(&mut limits, bodies, h, s, cfl, w.solver.elastic_substeps);
    if w.solver.pressure == crate::desc::PressureSolver::Dfsph {
        crate::solver::dfsph::flow_limit(&mut limits, bodies, checks::scene_speed(g, height, (v0, fastest.map(|b| bodies[b].name.as_str()))), s, cfl);
    }
    let stable = limits.largest_stable();
    let dt = match w.dt {
        Some(dt) if dt > stable * (1.0 + 1e-6) => {
            return Err(world_err(
                "world.dt",
                format!(
                    "{dt} s exceeds the largest stable time step {stable:.6e} s, set by {} (spacing {s} m, speed of sound {c} m/s, cfl {cfl}); use dt ≤ {stable:.6e}",
                    limits.limited_by()
                ),
            ))
        }
        Some(dt) => dt,
        None => stable,
    };
    checks::check_steps(desc, bodies, &limits, dt, c, budget.max_steps)?;
    Ok(SolverParams {
        kernel,
        spacing: s,
        rest_volume: s * s * s,
        dt,
        cfl,
        limits,
        gravity: w.gravity,
        domain_min: w.domain_min,
        domain_max: w.domain_max,
        speed_of_sound: c,
        stiffness: rho_ref * c * c,
        rest_number_density: kernel.lattice_sum(s),
        max_speed: w.solver.max_speed.unwrap_or(c),
        // DFSPH solves for the density: no density diffusion (its coefficient is the weakly compressible one).
        density_diffusion: if w.solver.pressure == crate::desc::PressureSolver::Dfsph { 0.0 } else { w.solver.density_diffusion },
        dfsph: crate::solver::dfsph::Settings::from_desc(&w.solver),
        elastic_substeps: w.solver.elastic_substeps,
    })
}

/// The model: the bodies and solver constants, the per-particle caches, and what derives from the rest
/// shapes (elastic bonds, own-body number densities, pair groups and blocks, friction normals).
fn make_model(
    desc: &SceneDesc,
    bodies: Vec<Body>,
    rigids: Vec<RigidBody>,
    solver: SolverParams,
    cache: ParticleCache,
    rest_position: Vec<Vec3>,
    rigid_offset: Vec<Vec3>,
) -> Model {
    let (kernel, rest_volume, n) = (solver.kernel, solver.rest_volume, rest_position.len());
    let (bond_start, bonds) = elastic_bonds(&bodies, &rest_position, &kernel, rest_volume);
    let own_number_density = own_number_density(&bodies, &rest_position, &kernel);
    let fixed: Vec<bool> = cache.particle_state.iter().map(|&k| k == MatterState::Static).collect();
    let static_group = bodies.len() as u32;
    let pair_group: Vec<u32> = cache
        .particle_body
        .iter()
        .map(|&b| match bodies[b as usize].state {
            MatterState::Fluid => crate::solver::neighbors::NO_GROUP,
            MatterState::Deformable | MatterState::Rigid => b,
            MatterState::Static => static_group,
        })
        .collect();
    let (rest_normal, stick_inverse_mass) = if cache.friction_active {
        (rest_normals(&bodies, &rest_position, &kernel, rest_volume), stick_inverse_masses(&bodies, &rigids, &cache.mass))
    } else {
        (Vec::new(), Vec::new())
    };
    Model {
        rigids,
        solver,
        particle_body: cache.particle_body,
        particle_state: cache.particle_state,
        mass: cache.mass,
        rest_density: cache.rest_density,
        viscosity: cache.viscosity,
        friction: cache.friction,
        static_friction: cache.static_friction,
        friction_active: cache.friction_active,
        own_number_density,
        fixed,
        pair_block: pair_blocks(&bodies, n),
        pair_group,
        rest_normal,
        stick_inverse_mass,
        bond_gradient_sum: (0..n).map(|i| bonds[bond_start[i] as usize..bond_start[i + 1] as usize].iter().map(|b| b.g_ij).sum()).collect(),
        static_force: desc.bodies.iter().map(|d| d.probe).collect(),
        rest_position,
        rigid_offset,
        bond_start,
        bonds,
        bodies,
    }
}

/// The state at t = 0: the sampled positions and initial velocities, rest densities, no forces yet, and
/// the scratch buffers of the step (allocated here, never in the step loop).
fn initial_state(model: &Model, position: Vec<Vec3>, velocity: Vec<Vec3>, rigids: Vec<RigidState>) -> State {
    let (n, nb) = (position.len(), model.bodies.len());
    let friction = model.friction_active;
    State {
        time: 0.0,
        step: 0,
        particle_id: (0..n as u32).collect(),
        force: vec![Vec3::ZERO; n],
        number_density: vec![model.solver.rest_number_density; n],
        density: model.rest_density.clone(),
        pressure: vec![0.0; n],
        density_diffusion: vec![0.0; n],
        diffusion_scratch: vec![0.0; n],
        quiet_static: vec![false; n],
        dfsph: crate::solver::dfsph::Solver::new(if model.solver.dfsph.is_some() { n } else { 0 }),
        rotation: vec![Quat::IDENTITY; n],
        stress: vec![glam::Mat3A::ZERO; n],
        elastic_force: vec![Vec3::ZERO; if model.solver.elastic_substeps > 1 { n } else { 0 }],
        pair_terms: vec![Default::default(); n],
        bonds: crate::solver::elastic::LiveBonds::new(model),
        contact_normal: vec![Vec3::ZERO; if friction { n } else { 0 }],
        stick_scale: vec![1.0; if friction { nb } else { 0 }],
        rigids,
        body_force: vec![DVec3::ZERO; nb],
        body_torque: vec![DVec3::ZERO; nb],
        grid: NeighborGrid::new(),
        neighbor_anchor: position.clone(),
        grid_valid: false,
        neighbor_rebuilds: 0,
        reorder_keys: vec![(0, 0); n],
        reorder_scratch: vec![Vec3::ZERO; n],
        reorder_ids: vec![0; n],
        forces_ready: false,
        position,
        velocity,
    }
}

/// `Model::pair_block`: the aligned ranges of `PAIR_BLOCK` indices cut to each fluid body's particles;
/// every other particle alone.
fn pair_blocks(bodies: &[Body], n: usize) -> Vec<(u32, u32)> {
    let mut blocks: Vec<(u32, u32)> = (0..n as u32).map(|i| (i, i + 1)).collect();
    for b in bodies.iter().filter(|b| b.state == MatterState::Fluid) {
        let r = b.particles.clone();
        for (i, block) in blocks.iter_mut().enumerate().take(r.end).skip(r.start) {
            let start = i / PAIR_BLOCK * PAIR_BLOCK;
            *block = (start.max(r.start) as u32, (start + PAIR_BLOCK).min(r.end) as u32);
        }
    }
    blocks
}

/// Reference neighbours of every deformable particle at rest, with corrected kernel gradients (eq. 4).
fn elastic_bonds(bodies: &[Body], rest: &[Vec3], kernel: &Kernel, volume: f32) -> (Vec<u32>, Vec<Bond>) {
    let n = rest.len();
    let mut per: Vec<Vec<Bond>> = vec![Vec::new(); n];
    let mut grid = NeighborGrid::new();
    for body in bodies.iter().filter(|b| b.state == MatterState::Deformable) {
        let r = body.particles.clone();
        let pts = &rest[r.clone()];
        grid.update(pts, kernel.h);
        for (li, i) in r.clone().enumerate() {
            let mut m = Mat3::ZERO;
            let nb = grid.neighbors(li);
            for &lj in nb {
                let j = r.start + lj as usize;
                let x0_ji = rest[j] - rest[i];
                m += outer(x0_ji, kernel.gradient(rest[i] - rest[j]) * volume);
            }
            // Kernel gradient correction L_i = M_i^{-T}; identity where M_i is degenerate (too few neighbours).
            let l = crate::solver::elastic::kernel_correction(m).unwrap_or(Mat3::IDENTITY);
            per[i] = nb
                .iter()
                .map(|&lj| {
                    let j = r.start + lj as usize;
                    Bond { j: j as u32, g_ij: l * (kernel.gradient(rest[i] - rest[j]) * volume), g_ji: Vec3::ZERO }
                })
                .collect();
        }
    }
    for i in 0..n {
        for k in 0..per[i].len() {
            let j = per[i][k].j as usize;
            let g = per[j].iter().find(|b| b.j as usize == i).map(|b| b.g_ij).expect("rest neighbourhoods are symmetric");
            per[i][k].g_ji = g;
        }
    }
    let mut start = Vec::with_capacity(n + 1);
    start.push(0u32);
    let mut bonds = Vec::new();
    for p in per {
        bonds.extend_from_slice(&p);
        start.push(bonds.len() as u32);
    }
    (start, bonds)
}

/// Number density of each solid particle from its own body at rest (see `fluid::compute_density`).
fn own_number_density(bodies: &[Body], rest: &[Vec3], kernel: &Kernel) -> Vec<f32> {
    let mut own = vec![0.0f32; rest.len()];
    let mut grid = NeighborGrid::new();
    for body in bodies.iter().filter(|b| b.state != MatterState::Fluid) {
        let r = body.particles.clone();
        let pts = &rest[r.clone()];
        grid.update(pts, kernel.h);
        for (li, i) in r.enumerate() {
            own[i] = kernel.w(0.0) + grid.neighbors(li).iter().map(|&lj| kernel.w((pts[li] - pts[lj as usize]).length())).sum::<f32>();
        }
    }
    own
}

/// `Model::rest_normal`: the outward unit normal −g/|g| of each solid particle, g = Σ_j V⁰ ∇W(x⁰_i − x⁰_j)
/// over its own body at rest (the gradient of the body's colour field, which points inward at its surface);
/// zero where |g| h < 10⁻³ (inside the body, where the sum cancels) and for fluid particles.
fn rest_normals(bodies: &[Body], rest: &[Vec3], kernel: &Kernel, volume: f32) -> Vec<Vec3> {
    let mut normal = vec![Vec3::ZERO; rest.len()];
    let mut grid = NeighborGrid::new();
    for body in bodies.iter().filter(|b| b.state != MatterState::Fluid) {
        let r = body.particles.clone();
        let pts = &rest[r.clone()];
        grid.update(pts, kernel.h);
        for (li, i) in r.enumerate() {
            let g: Vec3 = grid.neighbors(li).iter().map(|&lj| kernel.gradient(pts[li] - pts[lj as usize]) * volume).sum();
            if g.length() * kernel.h > 1e-3 {
                normal[i] = -g.normalize();
            }
        }
    }
    normal
}

/// `Model::stick_inverse_mass`: 1/m for deformable particles, 1/M of the body for rigid ones, 0 for static
/// and fluid ones.
fn stick_inverse_masses(bodies: &[Body], rigids: &[RigidBody], mass: &[f32]) -> Vec<f32> {
    let mut inv = vec![0f32; mass.len()];
    for body in bodies {
        let r = body.particles.clone();
        match (body.state, body.rigid) {
            (MatterState::Deformable, _) => r.for_each(|i| inv[i] = 1.0 / mass[i]),
            (MatterState::Rigid, Some(k)) => inv[r].fill((1.0 / rigids[k].mass) as f32),
            _ => {}
        }
    }
    inv
}
