//! The mouse as a 6-DoF pseudo-device (`tactus view` without `--device`).
//!
//! The window thread sets a *target* pose from mouse gestures ([`PointerTarget::set`]); the device's
//! handle follows it like a hand would: a critically damped spring in translation (natural frequency
//! [`PointerDevice::OMEGA`]) and an exponential approach in rotation. Following a smooth handle rather
//! than the raw cursor gives the coupling's damping term a continuous velocity, so the proxy is not
//! kicked at every mouse event. The handle is in world coordinates: open the session with workspace
//! scale 1 and offset 0.
//!
//! The haptic thread only `try_lock`s the target: if the window thread holds it at that instant, the
//! tick keeps the previous target and never waits.

use std::sync::{Arc, Mutex};

use glam::{DQuat, DVec3};

use crate::device::{Device, DeviceError, DeviceLimits, DeviceState, Pose, Twist, Wrench};
use crate::sim::sim_limits;

/// The target pose of the pointer, shared between the window thread (writes) and the device (reads).
#[derive(Clone, Debug)]
pub struct PointerTarget(Arc<Mutex<Pose>>);

impl PointerTarget {
    pub fn new(pose: Pose) -> Self {
        Self(Arc::new(Mutex::new(pose)))
    }

    /// Sets the target (ignored when not finite).
    pub fn set(&self, pose: Pose) {
        if pose.is_finite() {
            let mut p = self.0.lock().unwrap_or_else(|e| e.into_inner());
            *p = Pose { position: pose.position, orientation: pose.orientation.normalize() };
        }
    }

    pub fn get(&self) -> Pose {
        *self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn try_get(&self) -> Option<Pose> {
        self.0.try_lock().ok().map(|p| *p)
    }
}

/// The pseudo-device: a handle that follows a [`PointerTarget`].
pub struct PointerDevice {
    target: PointerTarget,
    last_target: Pose,
    pose: Pose,
    twist: Twist,
    time: Option<f64>,
    limits: DeviceLimits,
    /// The wrench the user would feel (shown in the viewer; a mouse cannot render it).
    felt: Wrench,
    closed: bool,
}

impl PointerDevice {
    /// Natural frequency of the handle's translation, rad/s (settles in about 4/OMEGA = 50 ms).
    pub const OMEGA: f64 = 80.0;
    /// Time constant of the handle's rotation, s.
    pub const ROTATION_TAU: f64 = 0.02;
    /// Largest integration sub-step, s.
    const SUBSTEP: f64 = 0.25e-3;

    /// The handle starts at rest at the target's current pose; limits of a desktop device
    /// ([`sim_limits`]).
    pub fn new(target: PointerTarget) -> Self {
        let pose = target.get();
        Self { target, last_target: pose, pose, twist: Twist::default(), time: None, limits: sim_limits(), felt: Wrench::ZERO, closed: false }
    }

    /// The wrench last written (what a real device would render).
    pub fn felt(&self) -> Wrench {
        self.felt
    }

    /// Advances the handle by `dt` towards `target`.
    fn advance(&mut self, target: Pose, dt: f64) {
        let n = (dt / Self::SUBSTEP).ceil().max(1.0) as usize;
        let h = dt / n as f64;
        let w = Self::OMEGA;
        for _ in 0..n {
            // x'' = ω² (x_t − x) − 2 ω x', semi-implicit Euler.
            let a = w * w * (target.position - self.pose.position) - 2.0 * w * self.twist.linear;
            self.twist.linear += a * h;
            self.pose.position += self.twist.linear * h;
        }
        let q0 = self.pose.orientation;
        let target_q = if q0.dot(target.orientation) < 0.0 { -target.orientation } else { target.orientation };
        let q1 = q0.slerp(target_q, 1.0 - (-dt / Self::ROTATION_TAU).exp()).normalize();
        // ω from the rotation of this tick: q1 = Δ q0, Δ = exp(ω dt / 2).
        let delta = q1 * q0.conjugate();
        let (axis, angle) = delta.to_axis_angle();
        let angle = if angle > std::f64::consts::PI { angle - 2.0 * std::f64::consts::PI } else { angle };
        self.twist.angular = if dt > 0.0 && angle.abs() > 1e-15 { axis * (angle / dt) } else { DVec3::ZERO };
        self.pose.orientation = q1;
    }
}

impl Device for PointerDevice {
    fn name(&self) -> &str {
        "mouse"
    }

    fn limits(&self) -> DeviceLimits {
        self.limits
    }

    fn read(&mut self, now: f64) -> Result<DeviceState, DeviceError> {
        if let Some(t) = self.target.try_get() {
            self.last_target = t;
        }
        let dt = match self.time {
            Some(t0) => (now - t0).clamp(0.0, 0.1),
            None => 0.0,
        };
        self.time = Some(now);
        if dt > 0.0 {
            self.advance(self.last_target, dt);
        }
        Ok(DeviceState { pose: self.pose, twist: self.twist, buttons: 0 })
    }

    fn write(&mut self, wrench: &Wrench) -> Result<(), DeviceError> {
        if !self.closed {
            self.felt = *wrench;
        }
        Ok(())
    }

    fn close(&mut self) -> Result<(), DeviceError> {
        self.felt = Wrench::ZERO;
        self.closed = true;
        Ok(())
    }
}

/// A rotation that turns `q` by `angle` radians about the world axis `axis` (for right-drag rotation).
pub fn rotate_about(q: DQuat, axis: DVec3, angle: f64) -> DQuat {
    match axis.try_normalize() {
        Some(a) if angle.is_finite() => (DQuat::from_axis_angle(a, angle) * q).normalize(),
        _ => q,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(dev: &mut PointerDevice, from: f64, to: f64) -> DeviceState {
        let mut t = from;
        let mut s = dev.read(t).unwrap();
        while t < to {
            t += 1e-3;
            s = dev.read(t).unwrap();
        }
        s
    }

    #[test]
    fn handle_follows_the_target_smoothly_and_settles() {
        let target = PointerTarget::new(Pose::IDENTITY);
        let mut dev = PointerDevice::new(target.clone());
        dev.read(0.0).unwrap();
        target.set(Pose { position: DVec3::new(0.1, 0.0, 0.0), orientation: DQuat::IDENTITY });
        // Critically damped: never overshoots, and the speed stays bounded by ω·step/e.
        let mut t = 0.0;
        let mut max_speed: f64 = 0.0;
        while t < 0.2 {
            t += 1e-3;
            let s = dev.read(t).unwrap();
            assert!(s.pose.position.x <= 0.1 + 1e-12, "overshoot at {t}: {}", s.pose.position.x);
            max_speed = max_speed.max(s.twist.linear.length());
        }
        let bound = PointerDevice::OMEGA * 0.1 / std::f64::consts::E;
        assert!(max_speed <= bound * 1.02, "peak speed {max_speed} above {bound}");
        let s = dev.read(t).unwrap();
        assert!((s.pose.position.x - 0.1).abs() < 1e-4, "settled at {}", s.pose.position.x);
        assert!(s.twist.linear.length() < 1e-2);
    }

    #[test]
    fn rotation_follows_with_consistent_angular_velocity() {
        let target = PointerTarget::new(Pose::IDENTITY);
        let mut dev = PointerDevice::new(target.clone());
        dev.read(0.0).unwrap();
        let goal = rotate_about(DQuat::IDENTITY, DVec3::Y, 0.5);
        target.set(Pose { position: DVec3::ZERO, orientation: goal });
        // Integrating the reported angular velocity reproduces the handle's orientation.
        let mut integrated = DQuat::IDENTITY;
        let mut t = 0.0;
        let mut s = dev.read(t).unwrap();
        while t < 0.3 {
            t += 1e-3;
            s = dev.read(t).unwrap();
            let w = s.twist.angular;
            integrated = (DQuat::from_scaled_axis(w * 1e-3) * integrated).normalize();
        }
        assert!(s.pose.orientation.angle_between(goal) < 1e-4);
        assert!(integrated.angle_between(s.pose.orientation) < 1e-6, "ω integrates to the pose");
        assert!(s.twist.angular.y.abs() < 1e-3, "at rest at the end");
    }

    #[test]
    fn non_finite_targets_are_ignored_and_close_zeroes_the_felt_wrench() {
        let target = PointerTarget::new(Pose::IDENTITY);
        let mut dev = PointerDevice::new(target.clone());
        target.set(Pose { position: DVec3::NAN, orientation: DQuat::IDENTITY });
        let s = run(&mut dev, 0.0, 0.05);
        assert!(s.is_finite() && s.pose.position.length() < 1e-12);
        dev.write(&Wrench { force: DVec3::X, torque: DVec3::ZERO }).unwrap();
        assert_eq!(dev.felt().force, DVec3::X);
        dev.close().unwrap();
        dev.write(&Wrench { force: DVec3::X, torque: DVec3::ZERO }).unwrap();
        assert_eq!(dev.felt(), Wrench::ZERO);
    }
}
