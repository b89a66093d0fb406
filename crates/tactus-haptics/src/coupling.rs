//! 6-DoF virtual coupling (Colgate, Stanley and Brown 1995) between the device and the proxy, and the
//! workspace map from device space to world space.
//!
//! F = k_t (x_d − x_p) + b_t (v_d − v_p)
//! q_e = q_d ⊗ q_p⁻¹ on the shortest arc (w ≥ 0), θ_e = its rotation vector (world frame)
//! τ = k_r θ_e + b_r (ω_d − ω_p)
//!
//! (F, τ) acts on the proxy; the user feels (−F, −τ). All in the world frame, SI units.

use glam::{DMat3, DQuat, DVec3};

use crate::device::{DeviceLimits, Pose, Twist, Wrench};

/// Device space -> world space: x_w = offset + scale · x_d, orientations unchanged, v_w = scale · v_d,
/// ω_w = ω_d. Forces and torques are not scaled: the user feels the world's wrench.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Workspace {
    pub scale: f64,
    #[serde(serialize_with = "vec3_array")]
    pub offset: DVec3,
}

fn vec3_array<S: serde::Serializer>(v: &DVec3, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&v.to_array(), s)
}

impl Default for Workspace {
    fn default() -> Self {
        Self { scale: 1.0, offset: DVec3::ZERO }
    }
}

impl Workspace {
    pub fn pose_to_world(&self, p: &Pose) -> Pose {
        Pose { position: self.offset + p.position * self.scale, orientation: p.orientation }
    }

    pub fn pose_to_device(&self, p: &Pose) -> Pose {
        Pose { position: (p.position - self.offset) / self.scale, orientation: p.orientation }
    }

    pub fn twist_to_world(&self, t: &Twist) -> Twist {
        Twist { linear: t.linear * self.scale, angular: t.angular }
    }
}

/// Gains of the coupling: N/m, N·s/m, N·m/rad, N·m·s/rad.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct CouplingGains {
    pub k_t: f64,
    pub b_t: f64,
    pub k_r: f64,
    pub b_r: f64,
}

/// Damping ratio of the default gains ("near-critical").
pub const DAMPING_RATIO: f64 = 0.9;
/// Bound on ω·dt of the coupling spring with the proxy's mass at the simulation step (stability of the
/// explicit step with a margin of 4 against the leapfrog limit ω·dt < 2).
pub const MAX_OMEGA_DT: f64 = 0.5;

/// The default damping of a coupling spring of stiffness `k` on a proxy of mass (or moment of inertia) `m`:
/// max(2 ζ sqrt(k m), k · haptic_dt), near-critical and at least twice Colgate's passivity bound b > k T / 2.
fn default_damping(k: f64, m: f64, haptic_dt: f64) -> f64 {
    (2.0 * DAMPING_RATIO * (k * m).sqrt()).max(k * haptic_dt)
}

impl CouplingGains {
    /// The default gains for a proxy of mass `mass` (kg) and smallest principal moment of inertia
    /// `inertia_min` (kg·m²), simulated at `sim_dt`, coupled at `haptic_dt` through a workspace of scale
    /// `scale` to a device with `limits`:
    ///
    /// - k_t = min(max_stiffness / scale, MAX_OMEGA_DT² · m / dt²): no stiffer than the device can render
    ///   (the hand feels k_t · scale per metre of device travel) nor than the step can integrate;
    /// - k_r = min(k_t · L², MAX_OMEGA_DT² · I / dt²), L = max_torque / max_force the device's lever length;
    /// - b_t = max(2 ζ sqrt(k_t m), k_t · haptic_dt), b_r = max(2 ζ sqrt(k_r I), k_r · haptic_dt), ζ = 0.9:
    ///   near-critical damping, and at least twice Colgate's passivity bound b > k T / 2.
    pub fn defaults(limits: &DeviceLimits, mass: f64, inertia_min: f64, sim_dt: f64, haptic_dt: f64, scale: f64) -> Self {
        let w2 = MAX_OMEGA_DT * MAX_OMEGA_DT / (sim_dt * sim_dt);
        let k_t = (limits.max_stiffness / scale).min(w2 * mass);
        let lever = limits.max_torque / limits.max_force;
        let k_r = (k_t * lever * lever).min(w2 * inertia_min);
        let b_t = default_damping(k_t, mass, haptic_dt);
        let b_r = default_damping(k_r, inertia_min, haptic_dt);
        Self { k_t, b_t, k_r, b_r }
    }

    /// The defaults of [`Self::defaults`] with any of the four gains given in `o` taken as given; a
    /// damping not given is derived from the stiffness in use (given or default).
    pub fn with_overrides(limits: &DeviceLimits, mass: f64, inertia_min: f64, sim_dt: f64, haptic_dt: f64, scale: f64, o: &GainOverrides) -> Self {
        let d = Self::defaults(limits, mass, inertia_min, sim_dt, haptic_dt, scale);
        let k_t = o.k_t.unwrap_or(d.k_t);
        let k_r = o.k_r.unwrap_or(d.k_r);
        let b_t = o.b_t.unwrap_or_else(|| default_damping(k_t, mass, haptic_dt));
        let b_r = o.b_r.unwrap_or_else(|| default_damping(k_r, inertia_min, haptic_dt));
        Self { k_t, b_t, k_r, b_r }
    }

    pub fn is_valid(&self) -> bool {
        [self.k_t, self.b_t, self.k_r, self.b_r].iter().all(|x| x.is_finite() && *x >= 0.0)
    }
}

/// Gains given explicitly (scene `[haptics.coupling]`); None: the default.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GainOverrides {
    pub k_t: Option<f64>,
    pub b_t: Option<f64>,
    pub k_r: Option<f64>,
    pub b_r: Option<f64>,
}

/// Rotation vector (axis · angle, rad) of q_d ⊗ q_p⁻¹ on the shortest arc: the world-frame rotation that
/// takes the proxy's orientation to the device's, with angle in [0, π].
pub fn rotation_error(q_d: DQuat, q_p: DQuat) -> DVec3 {
    let mut q = q_d.normalize() * q_p.normalize().inverse();
    if q.w < 0.0 {
        q = -q;
    }
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 {
        // Small angle: θ ≈ 2 v.
        return 2.0 * v;
    }
    let angle = 2.0 * s.atan2(q.w);
    v * (angle / s)
}

/// The coupling wrench on the proxy (world frame). Non-finite inputs give a non-finite output, which the
/// safety filter turns into zero.
pub fn coupling_wrench(g: &CouplingGains, device: (&Pose, &Twist), proxy: (&Pose, &Twist)) -> Wrench {
    let (pd, vd) = device;
    let (pp, vp) = proxy;
    let force = g.k_t * (pd.position - pp.position) + g.b_t * (vd.linear - vp.linear);
    let torque = g.k_r * rotation_error(pd.orientation, pp.orientation) + g.b_r * (vd.angular - vp.angular);
    Wrench { force, torque }
}

/// Principal moments of a symmetric 3×3 inertia tensor, ascending (closed form, Smith 1961).
pub fn principal_moments(i: &DMat3) -> [f64; 3] {
    let a = i.to_cols_array_2d();
    let p1 = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
    let mut e = if p1 < 1e-30 * (a[0][0].abs() + a[1][1].abs() + a[2][2].abs()).powi(2) {
        [a[0][0], a[1][1], a[2][2]]
    } else {
        let q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
        let p2 = (a[0][0] - q).powi(2) + (a[1][1] - q).powi(2) + (a[2][2] - q).powi(2) + 2.0 * p1;
        let p = (p2 / 6.0).sqrt();
        let b = (*i - DMat3::from_diagonal(DVec3::splat(q))) * (1.0 / p);
        let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
        let phi = r.acos() / 3.0;
        let e1 = q + 2.0 * p * phi.cos();
        let e3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
        [e1, 3.0 * q - e1 - e3, e3]
    };
    e.sort_by(|x, y| x.total_cmp(y));
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    fn still(p: DVec3, q: DQuat) -> (Pose, Twist) {
        (Pose { position: p, orientation: q }, Twist::default())
    }

    #[test]
    fn spring_pulls_proxy_towards_device() {
        let g = CouplingGains { k_t: 100.0, b_t: 2.0, k_r: 3.0, b_r: 0.1 };
        let (pd, vd) = still(DVec3::new(0.1, 0.0, 0.0), DQuat::IDENTITY);
        let (pp, mut vp) = still(DVec3::ZERO, DQuat::IDENTITY);
        vp.linear = DVec3::new(0.5, 0.0, 0.0);
        let w = coupling_wrench(&g, (&pd, &vd), (&pp, &vp));
        assert!((w.force - DVec3::new(100.0 * 0.1 - 2.0 * 0.5, 0.0, 0.0)).length() < 1e-12);
        assert_eq!(w.torque, DVec3::ZERO);
    }

    #[test]
    fn rotation_error_takes_the_shortest_arc() {
        let qp = DQuat::IDENTITY;
        // +30° about y.
        let e = rotation_error(DQuat::from_rotation_y(30f64.to_radians()), qp);
        assert!((e - DVec3::new(0.0, 30f64.to_radians(), 0.0)).length() < 1e-12);
        // 350° about y is −10°: the short way round.
        let e = rotation_error(DQuat::from_rotation_y(350f64.to_radians()), qp);
        assert!((e - DVec3::new(0.0, -10f64.to_radians(), 0.0)).length() < 1e-9, "{e}");
        // q and −q are the same rotation.
        let q = DQuat::from_rotation_x(0.3);
        assert!((rotation_error(-q, qp) - rotation_error(q, qp)).length() < 1e-12);
        // Error in the world frame: proxy already turned 90° about z; device a further 20° about world x.
        let qp = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
        let qd = DQuat::from_rotation_x(0.2) * qp;
        assert!((rotation_error(qd, qp) - DVec3::new(0.2, 0.0, 0.0)).length() < 1e-12);
        // Tiny angles are exact to first order.
        let e = rotation_error(DQuat::from_rotation_z(1e-9), DQuat::IDENTITY);
        assert!((e.z - 1e-9).abs() < 1e-18);
    }

    #[test]
    fn default_gains_respect_device_and_step() {
        let limits = DeviceLimits::new(10.0, 0.5, 2000.0);
        // Light proxy: the step bounds the stiffness.
        let g = CouplingGains::defaults(&limits, 0.004, 1e-5, 1e-3, 1e-3, 1.0);
        assert!((g.k_t - 0.25 * 0.004 / 1e-6).abs() < 1e-9);
        assert!((g.k_t / 0.004).sqrt() * 1e-3 <= MAX_OMEGA_DT + 1e-12);
        // Heavy proxy: the device bounds it, scaled by the workspace.
        let g = CouplingGains::defaults(&limits, 10.0, 1.0, 1e-3, 1e-3, 2.0);
        assert!((g.k_t - 1000.0).abs() < 1e-9);
        assert!((g.k_r - 1000.0 * 0.05 * 0.05).abs() < 1e-9);
        assert!((g.b_t - 2.0 * DAMPING_RATIO * (1000.0f64 * 10.0).sqrt()).abs() < 1e-9);
        assert!(g.b_t > g.k_t * 1e-3 / 2.0);
        assert!(g.is_valid());
    }

    #[test]
    fn workspace_maps_both_ways() {
        let ws = Workspace { scale: 2.0, offset: DVec3::new(0.0, 1.0, 0.0) };
        let p = Pose { position: DVec3::new(0.1, 0.2, 0.3), orientation: DQuat::from_rotation_y(0.4) };
        let w = ws.pose_to_world(&p);
        assert!((w.position - DVec3::new(0.2, 1.4, 0.6)).length() < 1e-12);
        assert!((ws.pose_to_device(&w).position - p.position).length() < 1e-12);
        assert_eq!(ws.twist_to_world(&Twist { linear: DVec3::X, angular: DVec3::Y }).linear, DVec3::X * 2.0);
    }

    #[test]
    fn principal_moments_of_rotated_tensor() {
        let d = DMat3::from_diagonal(DVec3::new(1.0, 2.0, 3.0));
        let r = DMat3::from_quat(DQuat::from_euler(glam::EulerRot::XYZ, 0.3, 0.5, 0.7));
        let e = principal_moments(&(r * d * r.transpose()));
        for (x, y) in e.iter().zip([1.0, 2.0, 3.0]) {
            assert!((x - y).abs() < 1e-9, "{e:?}");
        }
        assert_eq!(principal_moments(&d), [1.0, 2.0, 3.0]);
    }
}
