//! Rigid body dynamics for particle-sampled bodies (eq. 8-9): the particle forces summed to a force and a
//! torque about the centre of mass (in f64), plus gravity and any external wrench (the haptic coupling),
//! integrated on linear and angular momentum with a unit quaternion and the world-frame inertia.

use glam::{DMat3, DQuat, DVec3, Vec3};
use rayon::prelude::*;
use std::ops::Range;

use crate::model::{Model, RigidBody};
use crate::state::{RigidState, State};

/// Sum of `force` over `range` and its torque about `centre`, in f64 (in a fixed order: `math::tree_sum`).
pub fn force_and_torque(pos: &[Vec3], force: &[Vec3], range: Range<usize>, centre: DVec3) -> (DVec3, DVec3) {
    let term = |i: usize| {
        let fi = force[i].as_dvec3();
        Pair(fi, (pos[i].as_dvec3() - centre).cross(fi))
    };
    let Pair(f, t) = crate::math::tree_sum(range, Pair(DVec3::ZERO, DVec3::ZERO), &term);
    (f, t)
}

/// A force and a torque, added together (for `tree_sum`).
#[derive(Clone, Copy)]
struct Pair(DVec3, DVec3);

impl std::ops::Add for Pair {
    type Output = Pair;
    fn add(self, o: Pair) -> Pair {
        Pair(self.0 + o.0, self.1 + o.1)
    }
}

/// World-frame inverse inertia I_w⁻¹ = R I_b⁻¹ Rᵀ.
pub fn inverse_inertia_world(rb: &RigidBody, q: DQuat) -> DMat3 {
    let r = DMat3::from_quat(q);
    r * rb.inv_inertia * r.transpose()
}

/// Derive linear and angular velocity from the momenta.
pub fn update_velocities(rb: &RigidBody, rs: &mut RigidState) {
    rs.velocity = rs.linear_momentum / rb.mass;
    rs.angular_velocity = inverse_inertia_world(rb, rs.orientation) * rs.angular_momentum;
}

/// Half kick: momenta += ½ dt (wrench).
pub fn kick(rs: &mut RigidState, force: DVec3, torque: DVec3, half_dt: f64) {
    rs.linear_momentum += force * half_dt;
    rs.angular_momentum += torque * half_dt;
}

/// Drift the pose by dt with the half-step momenta. The rotation uses the angular velocity at the
/// mid-step orientation (ω = I_w(q_{n+½})⁻¹ L, one predictor pass), which makes it second order: a free
/// asymmetric top keeps its energy to ~1e-6 over thousands of steps, and L is untouched.
pub fn drift(rb: &RigidBody, rs: &mut RigidState, dt: f64) {
    update_velocities(rb, rs);
    rs.position += rs.velocity * dt;
    let q0 = rs.orientation;
    let q_half = rotate(q0, rs.angular_velocity, 0.5 * dt);
    let w = inverse_inertia_world(rb, q_half) * rs.angular_momentum;
    rs.orientation = rotate(q0, w, dt);
    rs.angular_velocity = inverse_inertia_world(rb, rs.orientation) * rs.angular_momentum;
}

/// exp(ω dt) ⊗ q, the rotation by angle |ω| dt about ω.
fn rotate(q: DQuat, w: DVec3, dt: f64) -> DQuat {
    let angle = w.length() * dt;
    if angle > 0.0 {
        (DQuat::from_axis_angle(w / w.length(), angle) * q).normalize()
    } else {
        q
    }
}

/// Place the body's particles at the pose and give them the rigid velocity field v + ω × r.
pub fn place_particles(model: &Model, rb: &RigidBody, rs: &RigidState, pos: &mut [Vec3], vel: &mut [Vec3]) {
    let range = model.bodies[rb.body].particles.clone();
    let offsets = &model.rigid_offset[range.clone()];
    let (c, q, v, w) = (rs.position, rs.orientation, rs.velocity, rs.angular_velocity);
    pos[range.clone()]
        .par_iter_mut()
        .zip(vel[range].par_iter_mut())
        .zip(offsets.par_iter())
        .with_min_len(1024)
        .for_each(|((x, u), &o)| {
            let r = q * o.as_dvec3();
            *x = (c + r).as_vec3();
            *u = (v + w.cross(r)).as_vec3();
        });
}

/// Give the body's particles the rigid velocity field v + ω × r at their current positions (after a
/// kick, which changes the momenta but not the pose).
pub fn set_particle_velocities(model: &Model, rb: &RigidBody, rs: &RigidState, pos: &[Vec3], vel: &mut [Vec3]) {
    let range = model.bodies[rb.body].particles.clone();
    let (c, v, w) = (rs.position, rs.velocity, rs.angular_velocity);
    vel[range.clone()].par_iter_mut().zip(pos[range].par_iter()).with_min_len(1024).for_each(|(u, &x)| {
        *u = (v + w.cross(x.as_dvec3() - c)).as_vec3();
    });
}

/// Interaction force and torque on every body (probe signal), and the rigid sums of eq. 8-9.
pub fn body_wrenches(model: &Model, state: &mut State) {
    for (b, body) in model.bodies.iter().enumerate() {
        if body.state == crate::desc::MatterState::Static && !model.static_force[b] {
            // Its particles get no force (see `interaction::compute_forces`): nothing to sum.
            state.body_force[b] = DVec3::ZERO;
            state.body_torque[b] = DVec3::ZERO;
            continue;
        }
        let centre = match body.rigid {
            Some(k) => state.rigids[k].position,
            None => crate::math::centroid(&state.position, body.particles.clone()),
        };
        let (f, t) = force_and_torque(&state.position, &state.force, body.particles.clone(), centre);
        state.body_force[b] = f;
        state.body_torque[b] = t;
    }
}
