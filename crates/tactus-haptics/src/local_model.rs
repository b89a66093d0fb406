//! Multi-rate haptics (paper section 4.1; issue 11): between two simulation samples the haptic loop
//! renders a local model of the proxy instead of holding the last sample.
//!
//! Each sample of the simulation carries the proxy's pose and twist, the interaction force f_s on it
//! (eq. 8-9 without the device terms), a contact stiffness K estimated from the last steps
//! ([`ContactEstimate`]) and the device force F_d the simulation applies to the proxy over its next
//! step (the saturated coupling plus the weight compensation, held over the step). Until the next
//! sample the haptic loop advances a local proxy from the sample, tick by tick, under the forces of the
//! simulation linearised about the sample:
//!
//! m dv/dt = F_d + f_s − K (x − x_s) + m g,  dx/dt = v,  q advanced at the sample's ω,
//!
//! one step of constant acceleration per tick of period h (x += v h + ½ a h², v += a h: exact, like the
//! simulation's leapfrog, for a constant force). In free space this is the simulation's own proxy
//! motion, so the next sample lands where the local proxy already is. Each tick's coupling wrench
//! F = k_t (x_d − x) + b_t (v_d − v) (and the passivity observer, and the safety filter) then use the
//! device now and the local proxy: the felt force follows the device at the haptic rate.
//!
//! The haptic loop uses the local model unless a whole number of simulation steps fills a haptic period
//! (then every tick has a fresh sample and nothing changes; `haptic_loop::session::local_model_helps`).
//! K is bounded by `MAX_OMEGA_DT`² m / h², the bound the coupling spring has at the simulation step.

use glam::{DQuat, DVec3};

use crate::coupling::MAX_OMEGA_DT;
use crate::device::{Pose, Twist};
use crate::haptic_loop::ProxySample;

/// The haptic side's local proxy.
#[derive(Clone, Debug)]
pub struct LocalProxy {
    mass: f64,
    gravity: DVec3,
    /// Longest local step, s (the simulation step).
    max_step: f64,
    /// The sample the local state started from (its sequence number; 0: none yet).
    seq: u64,
    clock: f64,
    pose: Pose,
    twist: Twist,
    /// Ticks that rendered a local state (not a sample itself).
    pub predicted_ticks: u64,
}

impl LocalProxy {
    pub fn new(mass: f64, gravity: DVec3, max_step: f64) -> Self {
        Self { mass, gravity, max_step, seq: 0, clock: 0.0, pose: Pose::default(), twist: Twist::default(), predicted_ticks: 0 }
    }

    /// The proxy to render at haptic clock `now`, given the newest sample (`seq`, `sample`). Returns
    /// `sample` with the local pose and twist (the sample itself at its own clock).
    pub fn at(&mut self, seq: u64, sample: &ProxySample, now: f64) -> ProxySample {
        if seq != self.seq {
            self.seq = seq;
            self.clock = sample.clock;
            self.pose = sample.pose;
            self.twist = sample.twist;
        }
        // The model predicts across one simulation step from its sample, no further: a sample older than
        // that (a stalled or slower-than-real-time simulation) is rendered as it is, as without the model,
        // instead of a local proxy drifting on from it tick after tick.
        if now > sample.clock + self.max_step * (1.0 + 1e-6) {
            return *sample;
        }
        let h = (now - self.clock).min(self.max_step);
        if h > 0.0 && self.mass > 0.0 {
            let k = sample.contact_stiffness.clamp(0.0, MAX_OMEGA_DT * MAX_OMEGA_DT * self.mass / (h * h));
            let f = sample.applied + sample.force - k * (self.pose.position - sample.pose.position);
            let a = f / self.mass + self.gravity;
            let x = self.pose.position + self.twist.linear * h + a * (0.5 * h * h);
            let v = self.twist.linear + a * h;
            let q = (DQuat::from_scaled_axis(self.twist.angular * h) * self.pose.orientation).normalize();
            if v.is_finite() && x.is_finite() && q.is_finite() {
                self.pose = Pose { position: x, orientation: q };
                self.twist.linear = v;
                self.predicted_ticks += 1;
            }
            self.clock = now;
        }
        ProxySample { pose: self.pose, twist: self.twist, ..*sample }
    }
}

/// The contact stiffness of the proxy's surroundings, estimated on the simulation side from its
/// successive samples: a recursive least-squares fit of K in Δf = −K Δx (interaction force against
/// displacement), with forgetting factor `FORGET` per step, K ≥ 0.
#[derive(Clone, Debug, Default)]
pub struct ContactEstimate {
    last: Option<(DVec3, DVec3)>,
    fx: f64,
    xx: f64,
    pub stiffness: f64,
}

/// Forgetting factor of [`ContactEstimate`] per simulation step.
pub const FORGET: f64 = 0.8;

impl ContactEstimate {
    /// Adds the sample (position, interaction force) of one step; returns the estimate, N/m.
    pub fn update(&mut self, position: DVec3, force: DVec3) -> f64 {
        if let Some((x0, f0)) = self.last {
            let (dx, df) = (position - x0, force - f0);
            if dx.is_finite() && df.is_finite() {
                self.fx = FORGET * self.fx - df.dot(dx);
                self.xx = FORGET * self.xx + dx.length_squared();
                // Below a micrometre of travel the ratio is noise: keep the last estimate.
                if self.xx > 1e-12 {
                    self.stiffness = (self.fx / self.xx).max(0.0);
                }
            }
        }
        self.last = Some((position, force));
        self.stiffness
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A proxy pressed against a linear spring wall: the estimate finds the wall's stiffness; free
    /// motion gives zero.
    #[test]
    fn contact_estimate_finds_a_linear_wall() {
        let mut e = ContactEstimate::default();
        for n in 0..50 {
            let x = DVec3::new(0.0, -1e-4 * n as f64, 0.0);
            e.update(x, DVec3::new(0.0, 800.0 * 1e-4 * n as f64, 0.0));
        }
        assert!((e.stiffness - 800.0).abs() < 1e-6, "{}", e.stiffness);
        let mut free = ContactEstimate::default();
        for n in 0..50 {
            free.update(DVec3::new(1e-3 * n as f64, 0.0, 0.0), DVec3::ZERO);
        }
        assert_eq!(free.stiffness, 0.0);
    }

    /// Between samples, the local proxy moves as the simulation would under the held device force, the
    /// environment force and gravity (exact for constant force); a tick at the sample's clock gives the
    /// sample; a contact stiffness pushes back against the motion from the sample.
    #[test]
    fn local_proxy_moves_as_the_simulation_between_samples() {
        let g = DVec3::new(0.0, -9.81, 0.0);
        let mut local = LocalProxy::new(2.0, g, 0.01);
        let mut sample = ProxySample { clock: 0.0, pose: Pose { position: DVec3::ZERO, orientation: DQuat::IDENTITY }, ..Default::default() };
        sample.twist.linear = DVec3::new(0.1, 0.0, 0.0);
        sample.applied = DVec3::new(1.0, 2.0 * 9.81, 0.0);
        sample.force = DVec3::new(0.0, 0.0, -0.5);
        assert_eq!(local.at(1, &sample, 0.0).pose, sample.pose);
        for n in 1..=4 {
            let t = n as f64 * 1e-3;
            let p = local.at(1, &sample, t);
            let a = DVec3::new(0.5, 0.0, -0.25);
            let want = sample.twist.linear * t + a * (0.5 * t * t);
            assert!((p.pose.position - want).length() < 1e-15, "{} vs {want}", p.pose.position);
        }
        assert_eq!(local.predicted_ticks, 4);
        let mut stiff = LocalProxy::new(1.0, DVec3::ZERO, 0.01);
        let mut s2 = ProxySample { clock: 0.0, contact_stiffness: 1000.0, ..Default::default() };
        s2.twist.linear = DVec3::new(0.0, -0.1, 0.0);
        let mut last = 0.0;
        for n in 1..=4 {
            let p = stiff.at(1, &s2, n as f64 * 1e-3);
            last = p.twist.linear.y;
        }
        assert!(last > -0.1, "the contact must slow the proxy, v = {last}");
    }

    /// Past one simulation step from its sample (a stalled or slow simulation) the sample is rendered as
    /// it is: the local proxy does not drift on towards the device.
    #[test]
    fn a_sample_older_than_one_step_is_held_as_it_is() {
        let mut local = LocalProxy::new(1.0, DVec3::ZERO, 0.5e-3);
        let mut sample = ProxySample { clock: 0.0, applied: DVec3::new(5.0, 0.0, 0.0), ..Default::default() };
        sample.twist.linear = DVec3::new(0.1, 0.0, 0.0);
        let inside = local.at(1, &sample, 0.4e-3);
        assert!(inside.pose.position.x > 0.0 && inside.twist.linear.x > 0.1, "predicted within the step");
        for n in 1..=20 {
            let late = local.at(1, &sample, 0.5e-3 + n as f64 * 1e-3);
            assert_eq!((late.pose, late.twist), (sample.pose, sample.twist), "tick {n} after the step");
        }
    }
}
