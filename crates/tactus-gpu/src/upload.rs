//! Every read and write of `tactus_core::Model` and `State` fields by this crate, in one place (the
//! model's solver internals may move behind accessors; only this module then changes): what is refused,
//! the device layout of the constants, the particle arrays up and down, the host's rigid integration and
//! body sums.

use glam::{DVec3, Vec3};
use tactus_core::desc::MatterState;
use tactus_core::step::{ExternalWrench, Inputs, StepError};
use tactus_core::backend::host;
use tactus_core::{Model, State};

use crate::gpu::Params;
use crate::GpuError;

/// Particles per body-sum chunk (one workgroup).
pub(crate) const CHUNK: usize = 256;

/// One body as the host step sees it.
#[derive(Clone, Debug)]
pub(crate) struct BodyInfo {
    pub range: std::ops::Range<usize>,
    pub rigid: Option<usize>,
    /// Its force is computed and summed (every body but a static one without `static_force`).
    pub summed: bool,
    /// Rigid bodies: the largest distance of a particle from the centre of mass, m.
    pub radius: f64,
}

/// The model's constants in the device layout.
pub(crate) struct Constants {
    pub n: usize,
    pub params: Params,
    /// (body, state code, pair group, rigid index for rigid particles / static-force flag for static).
    pub info: Vec<[u32; 4]>,
    /// (mass, rest density, viscosity, own-body rest number density).
    pub mat: Vec<[f32; 4]>,
    pub rigid_offset: Vec<[f32; 4]>,
    /// (G_i, first bond as bits), n + 1 entries.
    pub einfo: Vec<[f32; 4]>,
    /// Two per bond: (g_ij, j as bits), (g_ji, 0).
    pub bonds: Vec<[f32; 4]>,
    /// Per body: (λ, μ, 0, 0).
    pub lame: Vec<[f32; 4]>,
    /// (body, first, end, 0) of each body-sum chunk.
    pub chunks: Vec<[u32; 4]>,
    pub bodies: Vec<BodyInfo>,
    pub rigid_count: usize,
    pub friction: Vec<[f32; 4]>,
    pub friction_active: bool,
    /// Density diffusion on (δ > 0 and some fluid), and dt δ ℓ c.
    pub diffusion: bool,
    pub diffusion_scale: f32,
}

/// Refuse what this backend does not implement, naming it (never silently ignored).
pub(crate) fn check_supported(model: &Model, state: &State) -> Result<(), GpuError> {
    if state.particle_count() != model.particle_count() {
        return Err(GpuError::Device(format!(
            "state has {} particles, model {}",
            state.particle_count(),
            model.particle_count()
        )));
    }
    let k = model.solver().elastic_substeps;
    if k > 1 {
        return Err(GpuError::Unsupported {
            feature: "elastic sub-steps".into(),
            detail: format!("world.solver.elastic_substeps = {k}; the GPU step advances the elastic force once a step (remove the key, or set it to 1, and lower world.dt to the elastic limit)"),
        });
    }
    Ok(())
}

/// Buckets of the grid: a power of two ≥ twice the particle count. The dense grid over the particles'
/// bounds is used while it has at most this many cells (a compact body has about one cell per eight
/// particles at h = 2 spacing, a block in a tank two to four times more); beyond (a splash spreading the
/// bounds), cells are hashed into the buckets, most of which then hold one cell.
pub(crate) fn table_size(n: usize) -> u32 {
    ((2 * n).max(4096) as u32).next_power_of_two()
}

pub(crate) fn constants(model: &Model) -> Constants {
    let n = model.particle_count();
    let h = model.solver().kernel.h;
    let table = table_size(n);
    let mut info = vec![[0u32; 4]; n];
    let mut mat = vec![[0f32; 4]; n];
    let mut rigid_offset = vec![[0f32; 4]; n];
    let mut bodies = Vec::with_capacity(model.bodies().len());
    let mut chunks = Vec::new();
    let mut lame = Vec::with_capacity(model.bodies().len());
    for (b, body) in model.bodies().iter().enumerate() {
        let summed = body.state != MatterState::Static || model.static_force(b);
        let mut radius = 0.0f64;
        for i in body.particles.clone() {
            let extra = match body.state {
                MatterState::Rigid => body.rigid.unwrap() as u32,
                MatterState::Static => model.static_force(b) as u32,
                _ => 0,
            };
            info[i] = [b as u32, model.particles().state[i] as u32, model.particles().pair_group[i], extra];
            mat[i] = [model.particles().mass[i], model.particles().rest_density[i], model.particles().viscosity[i], model.particles().own_number_density[i]];
            let o = model.particles().rigid_offset[i];
            rigid_offset[i] = [o.x, o.y, o.z, 0.0];
            radius = radius.max(o.as_dvec3().length());
        }
        if summed {
            let mut s = body.particles.start;
            while s < body.particles.end {
                let e = (s + CHUNK).min(body.particles.end);
                chunks.push([b as u32, s as u32, e as u32, 0]);
                s = e;
            }
        }
        let (lambda, mu) = body.lame();
        lame.push([lambda, mu, 0.0, 0.0]);
        bodies.push(BodyInfo { range: body.particles.clone(), rigid: body.rigid, summed, radius });
    }
    let mut einfo = vec![[0f32; 4]; n + 1];
    for (i, e) in einfo.iter_mut().enumerate() {
        let g = if i < n { model.bonds().gradient_sum[i] } else { Vec3::ZERO };
        *e = [g.x, g.y, g.z, f32::from_bits(model.bonds().start[i])];
    }
    let mut bonds = Vec::with_capacity(2 * model.bonds().bonds.len());
    for b in model.bonds().bonds {
        bonds.push([b.g_ij.x, b.g_ij.y, b.g_ij.z, f32::from_bits(b.j)]);
        bonds.push([b.g_ji.x, b.g_ji.y, b.g_ji.z, 0.0]);
    }
    let v4 = |v: Vec3| [v.x, v.y, v.z, 0.0];
    let params = Params {
        n: n as u32,
        table,
        scan_len: table,
        scan_blocks: table.div_ceil(crate::sort::SCAN_BLOCK),
        h,
        inv_h: 1.0 / h,
        // As Kernel::new.
        sigma: 8.0 / (std::f32::consts::PI * h * h * h),
        lap: 45.0 / (std::f32::consts::PI * h.powi(6)),
        h2: h * h,
        w0: model.solver().kernel.w(0.0),
        inv_d0: 1.0 / model.solver().rest_number_density,
        stiffness: model.solver().stiffness,
        dt: model.solver().dt,
        half_dt: 0.5 * model.solver().dt,
        max_speed2: model.solver().max_speed * model.solver().max_speed,
        rest_volume: model.solver().rest_volume,
        inv_cell: 1.0 / (h * 1.0001),
        chunks: chunks.len() as u32,
        allow_dense: 1,
        diffusion_scale: 0.0,
        origin: v4(model.solver().domain_min),
        domain_min: v4(model.solver().domain_min),
        domain_max: v4(model.solver().domain_max),
        gravity: v4(model.solver().gravity),
        friction: [host::STICK_RATE / model.solver().dt, model.friction_active() as u32 as f32, 0.0, 0.0],
    };
    // Friction constants, two per particle: (rest normal, 0), (μ_k, μ_s, stick inverse mass, rigid index).
    let mut friction = vec![[0f32; 4]; 2 * if model.friction_active() { n } else { 1 }];
    if model.friction_active() {
        for i in 0..n {
            let n0 = model.particles().rest_normal[i];
            friction[2 * i] = [n0.x, n0.y, n0.z, 0.0];
            friction[2 * i + 1] = [model.particles().friction[i], model.particles().static_friction[i], model.particles().stick_inverse_mass[i], f32::from_bits(info[i][3])];
        }
    }
    let diffusion = model.solver().density_diffusion > 0.0 && model.bodies().iter().any(|b| b.state == MatterState::Fluid);
    // As density_diffusion.rs `diffuse`: dt δ (h/2) c.
    let diffusion_scale = model.solver().dt * model.solver().density_diffusion * 0.5 * h * model.solver().speed_of_sound;
    Constants { n, params, info, mat, rigid_offset, einfo, bonds, lame, chunks, bodies, rigid_count: model.rigids().len(), friction, friction_active: model.friction_active(), diffusion, diffusion_scale }
}

/// The particle arrays to upload: position, velocity, rotation (x, y, z, w), force, diffused density.
#[allow(clippy::type_complexity)]
pub(crate) fn particles(state: &State) -> (Vec<[f32; 4]>, Vec<[f32; 4]>, Vec<[f32; 4]>, Vec<[f32; 4]>, Vec<f32>) {
    let v4 = |v: &Vec3| [v.x, v.y, v.z, 0.0];
    (
        state.position.iter().map(v4).collect(),
        state.velocity.iter().map(v4).collect(),
        state.rotation.iter().map(|q| [q.x, q.y, q.z, q.w]).collect(),
        state.force.iter().map(v4).collect(),
        state.density_diffusion.clone(),
    )
}

/// Read-back particle arrays into the host state; rigid particles are then placed from their f64 pose
/// exactly as the CPU step does (rigid.rs `place_particles`, `set_particle_velocities`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn write_back(
    model: &Model,
    state: &mut State,
    pos: &[[f32; 4]],
    vel: &[[f32; 4]],
    force: &[[f32; 4]],
    fluid: &[[f32; 4]],
    rot: &[[f32; 4]],
    diffused: Option<&[f32]>,
) {
    if let Some(d) = diffused {
        state.density_diffusion.copy_from_slice(d);
    }
    let v3 = |a: &[f32; 4]| Vec3::new(a[0], a[1], a[2]);
    for i in 0..state.particle_count() {
        state.position[i] = v3(&pos[i]);
        state.velocity[i] = v3(&vel[i]);
        state.force[i] = v3(&force[i]);
        state.number_density[i] = fluid[i][0];
        state.density[i] = fluid[i][1];
        state.pressure[i] = fluid[i][2];
        if model.particles().state[i] == MatterState::Deformable {
            state.rotation[i] = glam::Quat::from_xyzw(rot[i][0], rot[i][1], rot[i][2], rot[i][3]);
        }
    }
    for (k, rb) in model.rigids().iter().enumerate() {
        let rs = state.rigids[k];
        host::place_particles(model, rb, &rs, &mut state.position, &mut state.velocity);
        host::set_particle_velocities(model, rb, &rs, &state.position, &mut state.velocity);
    }
}

/// Whether the state carries the forces of its positions (a state the CPU has stepped, or the GPU has
/// synced): then they are used as they are, as the CPU step does, since in kick-drift-kick they were
/// evaluated with the half-step velocities, which the state no longer holds. A fresh build has none
/// (all zero): they are computed at its positions first.
pub(crate) fn forces_present(state: &State) -> bool {
    state.force.iter().any(|f| *f != Vec3::ZERO)
}

/// The step's inputs checked as the CPU step checks them.
pub(crate) fn check_inputs(model: &Model, inputs: &Inputs) -> Result<(), StepError> {
    for w in &inputs.wrenches {
        let ok = model.bodies().get(w.body).is_some_and(|b| b.state == MatterState::Rigid);
        if !ok {
            return Err(StepError::BadInput(format!("external wrench on body #{} which is not a rigid body", w.body)));
        }
        if !(w.force.is_finite() && w.torque.is_finite()) {
            return Err(StepError::BadInput(format!("non-finite external wrench on body #{}", w.body)));
        }
    }
    Ok(())
}

fn external_for(wrenches: &[ExternalWrench], body: usize) -> (DVec3, DVec3) {
    wrenches.iter().filter(|w| w.body == body).fold((DVec3::ZERO, DVec3::ZERO), |(f, t), w| (f + w.force, t + w.torque))
}

/// Half kick of the rigid bodies with the current body wrenches, gravity and the external wrenches
/// (step.rs `kick`, rigid part).
pub(crate) fn rigid_kick(model: &Model, state: &mut State, inputs: &Inputs, half_dt: f32) {
    let gravity = model.solver().gravity.as_dvec3();
    for (k, rb) in model.rigids().iter().enumerate() {
        let (fe, te) = external_for(&inputs.wrenches, rb.body);
        let f = state.body_force[rb.body] + gravity * rb.mass + fe;
        let t = state.body_torque[rb.body] + te;
        host::kick(&mut state.rigids[k], f, t, half_dt as f64);
        host::update_velocities(rb, &mut state.rigids[k]);
    }
}

/// Drift of the rigid bodies by dt, and their poses for the device: (centre, orientation, velocity,
/// angular velocity) in f32.
pub(crate) fn rigid_drift(model: &Model, state: &mut State, poses: &mut [[[f32; 4]; 4]]) {
    for (k, rb) in model.rigids().iter().enumerate() {
        host::drift(rb, &mut state.rigids[k], model.solver().dt as f64);
    }
    rigid_poses(state, poses);
}

/// The rigid bodies' current poses for the device.
pub(crate) fn rigid_poses(state: &State, poses: &mut [[[f32; 4]; 4]]) {
    for (k, rs) in state.rigids.iter().enumerate() {
        let (c, q, v, w) = (rs.position.as_vec3(), rs.orientation.as_quat(), rs.velocity.as_vec3(), rs.angular_velocity.as_vec3());
        poses[k] = [[c.x, c.y, c.z, 0.0], [q.x, q.y, q.z, q.w], [v.x, v.y, v.z, 0.0], [w.x, w.y, w.z, 0.0]];
    }
}

/// The centre each body's torque is taken about: a rigid body's centre of mass, or the centroid of
/// another body's particles (from the host's last known value, refined by the device sums).
pub(crate) fn rigid_centre(state: &State, k: usize) -> DVec3 {
    state.rigids[k].position
}

/// Finish the body sums in f64 from the chunk partials (Σ f, Σ (x − c_ref) × f, Σ (x − c_ref)):
/// body_force, body_torque about the body's centre (rigid.rs `body_wrenches`), and each body's centroid.
pub(crate) fn finish_body_sums(
    c: &Constants,
    state: &mut State,
    partials: &[[f32; 4]],
    refs: &[DVec3],
    centroids: &mut [DVec3],
    sums: &mut [(DVec3, DVec3, DVec3)],
) {
    let d = |a: &[f32; 4]| DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64);
    sums.fill((DVec3::ZERO, DVec3::ZERO, DVec3::ZERO));
    for (k, ch) in c.chunks.iter().enumerate() {
        let s = &mut sums[ch[0] as usize];
        s.0 += d(&partials[3 * k]);
        s.1 += d(&partials[3 * k + 1]);
        s.2 += d(&partials[3 * k + 2]);
    }
    for (b, body) in c.bodies.iter().enumerate() {
        if !body.summed {
            state.body_force[b] = DVec3::ZERO;
            state.body_torque[b] = DVec3::ZERO;
            continue;
        }
        let (f, t_ref, x_ref) = sums[b];
        let centroid = refs[b] + x_ref / body.range.len().max(1) as f64;
        centroids[b] = centroid;
        let centre = match body.rigid {
            Some(k) => rigid_centre(state, k),
            None => centroid,
        };
        state.body_force[b] = f;
        state.body_torque[b] = t_ref - (centre - refs[b]).cross(f);
    }
}

/// The centroid of each body's particles from the host positions (the first reference centres).
pub(crate) fn centroids(c: &Constants, state: &State) -> Vec<DVec3> {
    c.bodies
        .iter()
        .map(|b| {
            let s: DVec3 = b.range.clone().map(|i| state.position[i].as_dvec3()).sum();
            s / b.range.len().max(1) as f64
        })
        .collect()
}

/// Whether some rigid body may have diverged (a non-finite state, a particle possibly faster than the
/// bound or out of the domain): then the CPU's full check runs on the read-back state.
pub(crate) fn rigid_suspect(model: &Model, c: &Constants, state: &State) -> bool {
    let (lo, hi) = (model.solver().domain_min.as_dvec3(), model.solver().domain_max.as_dvec3());
    model.rigids().iter().enumerate().any(|(k, rb)| {
        let rs = &state.rigids[k];
        let r = c.bodies[rb.body].radius;
        let finite = rs.position.is_finite() && rs.orientation.is_finite() && rs.linear_momentum.is_finite() && rs.angular_momentum.is_finite();
        let speed = rs.velocity.length() + rs.angular_velocity.length() * r;
        !finite || speed * speed > (model.solver().max_speed as f64).powi(2) || (rs.position - r).cmplt(lo).any() || (rs.position + r).cmpgt(hi).any()
    })
}

/// Advance the host clock by one step.
pub(crate) fn advance_clock(model: &Model, state: &mut State) {
    state.step += 1;
    state.time += model.solver().dt as f64;
}
