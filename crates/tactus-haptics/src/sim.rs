//! The simulated user (`--device sim`): a scripted 6-DoF target trajectory pulls a hand model, a
//! mass-spring-damper on the device handle, while the handle also feels the wrench the device renders.
//! Closed-loop behaviour can be tested without hardware.
//!
//! Handle dynamics (device frame): m a = k_h (x_target − x) + b_h (v_target − v) + F_device,
//! I α = k_hr θ(q_target ⊗ q⁻¹) + b_hr (ω_target − ω) + τ_device, integrated with semi-implicit Euler in
//! sub-steps of at most 0.25 ms up to the time `read` is given.

use glam::{DQuat, DVec3};
use std::path::Path;

use crate::coupling::rotation_error;
use crate::device::{Device, DeviceError, DeviceLimits, DeviceState, Pose, Twist, Wrench};

/// One keyframe of a trajectory: time (s), position (m), orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keyframe {
    pub time: f64,
    pub position: DVec3,
    pub orientation: DQuat,
}

/// Piecewise-linear positions and slerped orientations between keyframes; held before the first and
/// after the last.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    keys: Vec<Keyframe>,
}

impl Trajectory {
    /// Keyframes sorted by strictly increasing time, at least one.
    pub fn new(keys: Vec<Keyframe>) -> Result<Self, DeviceError> {
        if keys.is_empty() {
            return Err(DeviceError::Config("a trajectory needs at least one keyframe".into()));
        }
        for (i, k) in keys.iter().enumerate() {
            if !(k.time.is_finite() && k.position.is_finite() && k.orientation.is_finite()) {
                return Err(DeviceError::Config(format!("keyframe {i} has a non-finite value")));
            }
            if i > 0 && k.time <= keys[i - 1].time {
                return Err(DeviceError::Config(format!(
                    "keyframe times must increase: keyframe {i} at {} s follows {} s",
                    k.time,
                    keys[i - 1].time
                )));
            }
        }
        let keys = keys.into_iter().map(|k| Keyframe { orientation: k.orientation.normalize(), ..k }).collect();
        Ok(Self { keys })
    }

    /// A trajectory that stays at one pose.
    pub fn hold(pose: Pose) -> Self {
        Self { keys: vec![Keyframe { time: 0.0, position: pose.position, orientation: pose.orientation.normalize() }] }
    }

    /// Reads a CSV file of `time, x, y, z, rx, ry, rz` (s, m, XYZ Euler degrees as in scene files: about
    /// x first, then y, then z). A first line that does not parse as numbers is a header; `#` starts a
    /// comment line.
    pub fn from_csv(path: &Path) -> Result<Self, DeviceError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| DeviceError::Config(format!("cannot read trajectory {}: {e}", path.display())))?;
        Self::parse_csv(&text).map_err(|m| DeviceError::Config(format!("{}: {m}", path.display())))
    }

    pub fn parse_csv(text: &str) -> Result<Self, String> {
        let mut keys = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let nums: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
            let nums = match nums {
                Ok(v) => v,
                Err(_) if keys.is_empty() && n == 0 => continue,
                Err(_) => return Err(format!("line {}: expected numbers time,x,y,z,rx,ry,rz", n + 1)),
            };
            if nums.len() != 7 {
                return Err(format!("line {}: expected 7 columns time,x,y,z,rx,ry,rz, got {}", n + 1, nums.len()));
            }
            let r = |d: f64| d.to_radians();
            let q = DQuat::from_rotation_z(r(nums[6])) * DQuat::from_rotation_y(r(nums[5])) * DQuat::from_rotation_x(r(nums[4]));
            keys.push(Keyframe { time: nums[0], position: DVec3::new(nums[1], nums[2], nums[3]), orientation: q });
        }
        Self::new(keys).map_err(|e| e.to_string())
    }

    pub fn keys(&self) -> &[Keyframe] {
        &self.keys
    }

    /// Target pose and twist at time t.
    pub fn sample(&self, t: f64) -> (Pose, Twist) {
        let k = &self.keys;
        let first = k[0];
        let last = k[k.len() - 1];
        if k.len() == 1 || t <= first.time {
            return (Pose { position: first.position, orientation: first.orientation }, Twist::default());
        }
        if t >= last.time {
            return (Pose { position: last.position, orientation: last.orientation }, Twist::default());
        }
        let i = k.partition_point(|key| key.time <= t) - 1;
        let (a, b) = (k[i], k[i + 1]);
        let span = b.time - a.time;
        let s = (t - a.time) / span;
        let mut qb = b.orientation;
        if a.orientation.dot(qb) < 0.0 {
            qb = -qb;
        }
        let pose = Pose { position: a.position.lerp(b.position, s), orientation: a.orientation.slerp(qb, s) };
        let twist = Twist {
            linear: (b.position - a.position) / span,
            angular: rotation_error(qb, a.orientation) / span,
        };
        (pose, twist)
    }

    /// Maps every keyframe with `f` (world -> device space).
    pub fn map(&self, f: impl Fn(Pose) -> Pose) -> Trajectory {
        let keys = self
            .keys
            .iter()
            .map(|k| {
                let p = f(Pose { position: k.position, orientation: k.orientation });
                Keyframe { time: k.time, position: p.position, orientation: p.orientation }
            })
            .collect();
        Trajectory { keys }
    }
}

/// The hand holding the handle: its mass, inertia and the grip's spring-damper towards the target.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct HandModel {
    /// Handle + hand mass, kg (default 0.2).
    pub mass: f64,
    /// Rotational inertia about each axis, kg·m² (default 2e-4).
    pub inertia: f64,
    /// Grip stiffness and damping, N/m and N·s/m (default 400, 2·sqrt(k m) ≈ 17.9, critical).
    pub stiffness: f64,
    pub damping: f64,
    /// Rotational grip, N·m/rad and N·m·s/rad (default 2, critical 2·sqrt(k I) ≈ 0.04).
    pub angular_stiffness: f64,
    pub angular_damping: f64,
}

impl Default for HandModel {
    fn default() -> Self {
        let (m, i, k, kr) = (0.2, 2e-4, 400.0, 2.0);
        Self {
            mass: m,
            inertia: i,
            stiffness: k,
            damping: 2.0 * (k * m as f64).sqrt(),
            angular_stiffness: kr,
            angular_damping: 2.0 * (kr * i as f64).sqrt(),
        }
    }
}

/// Limits of the simulated device (a desktop 6-DoF device): 12 N, 0.6 N·m, 3000 N/m.
pub fn sim_limits() -> DeviceLimits {
    DeviceLimits::new(12.0, 0.6, 3000.0)
}

/// The simulated device.
pub struct SimDevice {
    trajectory: Trajectory,
    hand: HandModel,
    limits: DeviceLimits,
    pose: Pose,
    twist: Twist,
    time: f64,
    wrench: Wrench,
    closed: bool,
    /// Wrenches received, for tests and logs.
    pub writes: u64,
}

/// Largest integration sub-step of the hand model, s.
const SUBSTEP: f64 = 0.25e-3;

impl SimDevice {
    /// The handle starts at the trajectory's first pose, at rest, at time 0. `trajectory` is in device
    /// space.
    pub fn new(trajectory: Trajectory, hand: HandModel, limits: DeviceLimits) -> Self {
        let (pose, _) = trajectory.sample(f64::NEG_INFINITY);
        Self { trajectory, hand, limits, pose, twist: Twist::default(), time: 0.0, wrench: Wrench::ZERO, closed: false, writes: 0 }
    }

    /// The wrench currently rendered (device frame).
    pub fn rendered(&self) -> Wrench {
        self.wrench
    }

    fn advance(&mut self, dt: f64) {
        let h = &self.hand;
        let (target, target_v) = self.trajectory.sample(self.time + dt);
        let f = h.stiffness * (target.position - self.pose.position) + h.damping * (target_v.linear - self.twist.linear) + self.wrench.force;
        let t = h.angular_stiffness * rotation_error(target.orientation, self.pose.orientation)
            + h.angular_damping * (target_v.angular - self.twist.angular)
            + self.wrench.torque;
        self.twist.linear += f / h.mass * dt;
        self.twist.angular += t / h.inertia * dt;
        self.pose.position += self.twist.linear * dt;
        let w = self.twist.angular;
        let angle = w.length() * dt;
        if angle > 0.0 {
            self.pose.orientation = (DQuat::from_axis_angle(w / w.length(), angle) * self.pose.orientation).normalize();
        }
        self.time += dt;
    }
}

impl Device for SimDevice {
    fn name(&self) -> &str {
        "sim"
    }

    fn limits(&self) -> DeviceLimits {
        self.limits
    }

    fn read(&mut self, now: f64) -> Result<DeviceState, DeviceError> {
        if now.is_finite() && now > self.time {
            let span = now - self.time;
            let n = (span / SUBSTEP).ceil().min(1e6) as usize;
            let dt = span / n as f64;
            for _ in 0..n {
                self.advance(dt);
            }
        }
        Ok(DeviceState { pose: self.pose, twist: self.twist, buttons: 0 })
    }

    fn write(&mut self, wrench: &Wrench) -> Result<(), DeviceError> {
        if !self.closed {
            self.wrench = if wrench.is_finite() { *wrench } else { Wrench::ZERO };
            self.writes += 1;
        }
        Ok(())
    }

    fn close(&mut self) -> Result<(), DeviceError> {
        self.wrench = Wrench::ZERO;
        self.closed = true;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectory_interpolates_and_holds() {
        let t = Trajectory::new(vec![
            Keyframe { time: 0.0, position: DVec3::ZERO, orientation: DQuat::IDENTITY },
            Keyframe { time: 1.0, position: DVec3::new(1.0, 0.0, 0.0), orientation: DQuat::from_rotation_y(0.5) },
        ])
        .unwrap();
        let (p, v) = t.sample(0.25);
        assert!((p.position.x - 0.25).abs() < 1e-12);
        assert!((v.linear.x - 1.0).abs() < 1e-12);
        assert!((v.angular.y - 0.5).abs() < 1e-9);
        assert!((rotation_error(p.orientation, DQuat::IDENTITY).y - 0.125).abs() < 1e-9);
        assert_eq!(t.sample(5.0).0.position.x, 1.0);
        assert_eq!(t.sample(5.0).1, Twist::default());
        assert_eq!(t.sample(-1.0).0.position.x, 0.0);
        assert!(Trajectory::new(vec![]).is_err());
        let dup = Keyframe { time: 0.0, position: DVec3::ZERO, orientation: DQuat::IDENTITY };
        assert!(Trajectory::new(vec![dup, dup]).unwrap_err().to_string().contains("must increase"));
    }

    #[test]
    fn csv_trajectories() {
        let t = Trajectory::parse_csv("time,x,y,z,rx,ry,rz\n0,0,0,0,0,0,0\n# c\n2, 0.2, 0, 0, 0, 90, 0\n").unwrap();
        assert_eq!(t.keys().len(), 2);
        assert!((rotation_error(t.keys()[1].orientation, DQuat::IDENTITY).y - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert!(Trajectory::parse_csv("0,1,2\n").unwrap_err().contains("7 columns"));
        assert!(Trajectory::parse_csv("0,0,0,0,0,0,0\n1,x,0,0,0,0,0\n").unwrap_err().contains("line 2"));
    }

    #[test]
    fn hand_follows_the_target_and_yields_to_the_device() {
        let target = DVec3::new(0.05, 0.0, 0.0);
        let traj = Trajectory::hold(Pose { position: target, orientation: DQuat::IDENTITY });
        let mut d = SimDevice::new(traj, HandModel::default(), sim_limits());
        let s = d.read(1.0).unwrap();
        assert!((s.pose.position - target).length() < 1e-4);
        // A constant device force of 2 N along −x displaces the handle by F / k_h.
        d.write(&Wrench { force: DVec3::new(-2.0, 0.0, 0.0), torque: DVec3::ZERO }).unwrap();
        let s = d.read(3.0).unwrap();
        assert!((s.pose.position.x - (0.05 - 2.0 / 400.0)).abs() < 1e-5, "{:?}", s.pose.position);
        d.close().unwrap();
        assert_eq!(d.rendered(), Wrench::ZERO);
    }
}
