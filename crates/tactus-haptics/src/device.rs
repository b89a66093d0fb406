//! The device side: one trait for every haptic device, its limits, what it measures and what it is sent.
//!
//! Every driver converts to SI units in the *device frame* of tactus: right-handed, x right, y up, z
//! towards the user (the same axes as the world; the workspace map of [`crate::coupling::Workspace`]
//! places the device frame in the world). Vendor frames and units are converted inside each driver
//! (see docs/haptics.md).

use glam::{DQuat, DVec3};
use std::fmt;

/// A pose: position (m) and orientation (unit quaternion, local to parent frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub position: DVec3,
    pub orientation: DQuat,
}

impl Pose {
    pub const IDENTITY: Pose = Pose { position: DVec3::ZERO, orientation: DQuat::IDENTITY };

    pub fn is_finite(&self) -> bool {
        self.position.is_finite() && self.orientation.is_finite()
    }
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// A rigid body's pose in the world (`RigidState::pose`): a proxy's.
impl From<&tactus_core::RigidState> for Pose {
    fn from(rs: &tactus_core::RigidState) -> Self {
        let (position, orientation) = rs.pose();
        Pose { position, orientation }
    }
}

/// A twist: linear velocity (m/s) and angular velocity (rad/s), both in the parent frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    pub linear: DVec3,
    pub angular: DVec3,
}

/// A rigid body's twist in the world (`RigidState::twist`).
impl From<&tactus_core::RigidState> for Twist {
    fn from(rs: &tactus_core::RigidState) -> Self {
        let (linear, angular) = rs.twist();
        Twist { linear, angular }
    }
}

impl Twist {
    pub fn is_finite(&self) -> bool {
        self.linear.is_finite() && self.angular.is_finite()
    }
}

/// A wrench: force (N) and torque (N·m).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    pub force: DVec3,
    pub torque: DVec3,
}

impl Wrench {
    pub const ZERO: Wrench = Wrench { force: DVec3::ZERO, torque: DVec3::ZERO };

    pub fn is_finite(&self) -> bool {
        self.force.is_finite() && self.torque.is_finite()
    }
}

impl std::ops::Neg for Wrench {
    type Output = Wrench;
    fn neg(self) -> Wrench {
        Wrench { force: -self.force, torque: -self.torque }
    }
}

/// What a device measures at one instant (CRTK: measured_cp, measured_cv), device frame, SI units.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DeviceState {
    pub pose: Pose,
    pub twist: Twist,
    /// Button bits, bit i = button i pressed.
    pub buttons: u32,
}

impl DeviceState {
    pub fn is_finite(&self) -> bool {
        self.pose.is_finite() && self.twist.is_finite()
    }
}

/// What a device can render safely. Every wrench sent is saturated to these.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct DeviceLimits {
    /// Largest force magnitude, N.
    pub max_force: f64,
    /// Largest torque magnitude, N·m.
    pub max_torque: f64,
    /// Largest stable translational stiffness the device can render, N/m.
    pub max_stiffness: f64,
    /// Largest rate of change of the force magnitude per vector component, N/s (the force-rate limit).
    pub max_force_rate: f64,
    /// Largest rate of change of the torque, N·m/s.
    pub max_torque_rate: f64,
}

impl DeviceLimits {
    /// Limits with the rate limits derived from the force limits: full scale in 5 ms.
    pub fn new(max_force: f64, max_torque: f64, max_stiffness: f64) -> Self {
        Self {
            max_force,
            max_torque,
            max_stiffness,
            max_force_rate: max_force / FULL_SCALE_RISE_S,
            max_torque_rate: max_torque / FULL_SCALE_RISE_S,
        }
    }

    /// True when every limit is a finite number, the force, stiffness and force-rate limits positive,
    /// the torque limits positive or zero (0: a device that cannot render torque, such as a Touch or an
    /// omega.7 without an active wrist).
    pub fn is_valid(&self) -> bool {
        let pos = |x: f64| x.is_finite() && x > 0.0;
        let non_neg = |x: f64| x.is_finite() && x >= 0.0;
        pos(self.max_force) && pos(self.max_stiffness) && pos(self.max_force_rate) && non_neg(self.max_torque) && non_neg(self.max_torque_rate)
    }
}

/// Limits given explicitly (scene `[haptics.limits]`); None: the device's own.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LimitOverrides {
    pub max_force: Option<f64>,
    pub max_torque: Option<f64>,
    pub max_stiffness: Option<f64>,
    pub max_force_rate: Option<f64>,
    pub max_torque_rate: Option<f64>,
}

impl LimitOverrides {
    /// `base` with the overrides applied. A rate limit not given follows an overridden force or torque
    /// limit (full scale in [`FULL_SCALE_RISE_S`]).
    pub fn apply(&self, base: DeviceLimits) -> DeviceLimits {
        let max_force = self.max_force.unwrap_or(base.max_force);
        let max_torque = self.max_torque.unwrap_or(base.max_torque);
        DeviceLimits {
            max_force,
            max_torque,
            max_stiffness: self.max_stiffness.unwrap_or(base.max_stiffness),
            max_force_rate: self.max_force_rate.unwrap_or(if self.max_force.is_some() { max_force / FULL_SCALE_RISE_S } else { base.max_force_rate }),
            max_torque_rate: self.max_torque_rate.unwrap_or(if self.max_torque.is_some() { max_torque / FULL_SCALE_RISE_S } else { base.max_torque_rate }),
        }
    }
}

/// Default force-rate limit: the full force range is crossed in no less than this time, s.
pub const FULL_SCALE_RISE_S: f64 = 0.005;

/// Why a device operation failed.
#[derive(Clone, Debug, PartialEq)]
pub enum DeviceError {
    /// A shared library or one of its symbols could not be found.
    Library { library: String, symbol: Option<String>, searched: Vec<String>, message: String },
    /// The device reported an error (the vendor's message when it has one).
    Device { device: String, message: String },
    /// No valid measurement yet, or none for too long (a network device that went quiet).
    NoData { device: String, message: String },
    /// Bad configuration (a device spec, a trajectory, a port).
    Config(String),
    Io(String),
}

impl fmt::Display for DeviceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DeviceError::Library { library, symbol, searched, message } => {
                match symbol {
                    Some(s) => write!(f, "{library}: symbol `{s}` not found: {message}")?,
                    None => write!(f, "cannot load {library}: {message}")?,
                }
                write!(f, " (searched: {})", if searched.is_empty() { "-".to_string() } else { searched.join(", ") })
            }
            DeviceError::Device { device, message } => write!(f, "{device}: {message}"),
            DeviceError::NoData { device, message } => write!(f, "{device}: no data: {message}"),
            DeviceError::Config(m) => write!(f, "device configuration: {m}"),
            DeviceError::Io(m) => write!(f, "device i/o: {m}"),
        }
    }
}

impl std::error::Error for DeviceError {}

/// One haptic device. Opening is each driver's constructor; `close` leaves it with zero wrench.
///
/// `read` is given the haptic loop's clock (s since the loop started); hardware ignores it, the
/// simulated user integrates its hand model up to it.
pub trait Device: Send {
    /// Short name for logs: `sim`, `udp`, `dhd`, `openhaptics`, `virtuose`.
    fn name(&self) -> &str;
    fn limits(&self) -> DeviceLimits;
    /// Measured pose, twist and buttons (device frame, SI units).
    fn read(&mut self, now: f64) -> Result<DeviceState, DeviceError>;
    /// Command the wrench the user is to feel (device frame, N and N·m).
    fn write(&mut self, wrench: &Wrench) -> Result<(), DeviceError>;
    /// Zero wrench and release the device. Called once; later calls do nothing.
    fn close(&mut self) -> Result<(), DeviceError>;
    /// What the driver found at open that the user should know (the model, limits read from the device,
    /// torque that cannot be rendered, calibration), printed when a session starts. None by default.
    fn notes(&self) -> Vec<String> {
        Vec::new()
    }
    /// Driver counters for the run summary (datagrams dropped, ...). None by default.
    fn counters(&self) -> Vec<(&'static str, u64)> {
        Vec::new()
    }
}

/// Which device to open, as written on the command line (`--device`).
#[derive(Clone, Debug, PartialEq)]
pub enum DeviceSpec {
    /// The simulated user; `realtime`: on the wall clock in its own thread (`sim:realtime`), else in
    /// lockstep with the simulation (deterministic, as fast as the simulation runs).
    Sim { realtime: bool },
    /// Bind address (default host 127.0.0.1) and optionally the only peer accepted.
    Udp { bind: std::net::SocketAddr, peer: Option<std::net::SocketAddr> },
    /// A Force Dimension device: which one, and whether to calibrate it if it is not.
    Dhd { select: crate::vendors::dhd::DhdSelect, calibrate: bool },
    OpenHaptics,
    Virtuose { address: String },
}

impl DeviceSpec {
    /// Parses `sim`, `sim:realtime`, `udp:PORT`, `udp:HOST:PORT`, `udp:HOST:PORT,peer=HOST:PORT`, `dhd`,
    /// `dhd:OPTIONS` (comma separated: `ID` an index 0-255, `serial=N`, `calibrate`), `openhaptics`,
    /// `virtuose` or `virtuose:ADDRESS` (default `127.0.0.1#53210`).
    pub fn parse(s: &str) -> Result<DeviceSpec, DeviceError> {
        let bad = |m: String| DeviceError::Config(m);
        match s {
            "sim" | "sim:lockstep" => return Ok(DeviceSpec::Sim { realtime: false }),
            "sim:realtime" => return Ok(DeviceSpec::Sim { realtime: true }),
            "dhd" => return Ok(DeviceSpec::Dhd { select: Default::default(), calibrate: false }),
            "openhaptics" => return Ok(DeviceSpec::OpenHaptics),
            "virtuose" => return Ok(DeviceSpec::Virtuose { address: "127.0.0.1#53210".into() }),
            _ => {}
        }
        if let Some(opts) = s.strip_prefix("dhd:") {
            return parse_dhd(opts);
        }
        if let Some(a) = s.strip_prefix("virtuose:") {
            return Ok(DeviceSpec::Virtuose { address: a.to_string() });
        }
        if let Some(rest) = s.strip_prefix("udp:") {
            let (bind, peer) = match rest.split_once(",peer=") {
                Some((b, p)) => (b, Some(p)),
                None => (rest, None),
            };
            let bind = if bind.parse::<u16>().is_ok() { format!("127.0.0.1:{bind}") } else { bind.to_string() };
            let bind: std::net::SocketAddr =
                bind.parse().map_err(|e| bad(format!("udp bind address {bind:?}: {e} (expected HOST:PORT)")))?;
            let peer = match peer {
                Some(p) => Some(p.parse().map_err(|e| bad(format!("udp peer address {p:?}: {e} (expected HOST:PORT)")))?),
                None => None,
            };
            return Ok(DeviceSpec::Udp { bind, peer });
        }
        Err(bad(format!(
            "unknown device {s:?}; expected sim, sim:realtime, udp:127.0.0.1:PORT[,peer=HOST:PORT], dhd[:ID|:serial=N][,calibrate], openhaptics or virtuose[:ADDRESS]"
        )))
    }
}

/// The options of `dhd:OPTIONS`.
fn parse_dhd(opts: &str) -> Result<DeviceSpec, DeviceError> {
    use crate::vendors::dhd::DhdSelect;
    let bad = |m: String| DeviceError::Config(format!("device \"dhd:{opts}\": {m}; expected dhd:ID (0-255), dhd:serial=N, dhd:calibrate, or an ID or serial and calibrate, comma separated"));
    let (mut select, mut calibrate) = (None, false);
    for o in opts.split(',').map(str::trim) {
        let this = if o == "calibrate" {
            calibrate = true;
            continue;
        } else if let Some(n) = o.strip_prefix("serial=") {
            DhdSelect::Serial(n.parse().map_err(|_| bad(format!("serial {n:?} is not a whole number")))?)
        } else if let Ok(i) = o.parse::<u8>() {
            DhdSelect::Index(i)
        } else {
            return Err(bad(format!("unknown option {o:?}")));
        };
        if select.replace(this).is_some() {
            return Err(bad("give either an ID or a serial number, once".into()));
        }
    }
    Ok(DeviceSpec::Dhd { select: select.unwrap_or_default(), calibrate })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn device_specs_parse() {
        assert_eq!(DeviceSpec::parse("sim").unwrap(), DeviceSpec::Sim { realtime: false });
        assert_eq!(DeviceSpec::parse("sim:realtime").unwrap(), DeviceSpec::Sim { realtime: true });
        assert_eq!(
            DeviceSpec::parse("udp:127.0.0.1:5000").unwrap(),
            DeviceSpec::Udp { bind: "127.0.0.1:5000".parse().unwrap(), peer: None }
        );
        assert_eq!(
            DeviceSpec::parse("udp:6000,peer=127.0.0.1:7000").unwrap(),
            DeviceSpec::Udp { bind: "127.0.0.1:6000".parse().unwrap(), peer: Some("127.0.0.1:7000".parse().unwrap()) }
        );
        assert_eq!(DeviceSpec::parse("virtuose:10.0.0.2#53210").unwrap(), DeviceSpec::Virtuose { address: "10.0.0.2#53210".into() });
        assert!(DeviceSpec::parse("udp:nope").is_err());
        use crate::vendors::dhd::DhdSelect;
        assert_eq!(DeviceSpec::parse("dhd").unwrap(), DeviceSpec::Dhd { select: DhdSelect::First, calibrate: false });
        assert_eq!(DeviceSpec::parse("dhd:1").unwrap(), DeviceSpec::Dhd { select: DhdSelect::Index(1), calibrate: false });
        assert_eq!(DeviceSpec::parse("dhd:serial=11042").unwrap(), DeviceSpec::Dhd { select: DhdSelect::Serial(11042), calibrate: false });
        assert_eq!(DeviceSpec::parse("dhd:calibrate").unwrap(), DeviceSpec::Dhd { select: DhdSelect::First, calibrate: true });
        assert_eq!(DeviceSpec::parse("dhd:serial=7,calibrate").unwrap(), DeviceSpec::Dhd { select: DhdSelect::Serial(7), calibrate: true });
        for bad in ["dhd:256", "dhd:serial=x", "dhd:1,2", "dhd:1,serial=3", "dhd:fast"] {
            let e = DeviceSpec::parse(bad).unwrap_err().to_string();
            assert!(e.contains(bad) && e.contains("dhd:serial=N"), "{e}");
        }
        assert!(DeviceSpec::parse("phantom").unwrap_err().to_string().contains("unknown device"));
    }

    #[test]
    fn limit_overrides() {
        let base = DeviceLimits::new(10.0, 0.5, 2000.0);
        assert_eq!(LimitOverrides::default().apply(base), base);
        let l = LimitOverrides { max_force: Some(4.0), max_torque_rate: Some(7.0), ..Default::default() }.apply(base);
        assert_eq!((l.max_force, l.max_force_rate, l.max_torque, l.max_torque_rate), (4.0, 800.0, 0.5, 7.0));
    }

    #[test]
    fn default_limits_are_valid() {
        let l = DeviceLimits::new(10.0, 0.5, 2000.0);
        assert!(l.is_valid());
        assert_eq!(l.max_force_rate, 2000.0);
        assert!(!DeviceLimits { max_force: f64::NAN, ..l }.is_valid());
        // A device without torque output: torque limits 0 are valid, negative ones are not.
        assert!(DeviceLimits::new(3.3, 0.0, 1000.0).is_valid());
        assert!(!DeviceLimits { max_torque: -0.1, ..l }.is_valid());
        assert!(!DeviceLimits { max_force: 0.0, ..l }.is_valid());
    }
}
