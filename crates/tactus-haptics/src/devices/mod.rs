//! The device registry, as CHAI3D's device handler: every kind of device tactus can drive, in one
//! table ([`KINDS`]). [`open`] opens the kind a `--device` spec names; [`list`] says, for
//! `tactus devices`, which kinds can be opened here and why the others cannot ([`probe`]). A new kind
//! of device is one more entry.

pub mod probe;

use glam::DVec3;

pub use probe::{ProbePaths, Readiness, DHD_REQUIRED, HD_REQUIRED, VIRTUOSE_REQUIRED};

use crate::coupling::Workspace;
use crate::device::{Device, DeviceSpec, Pose};
use crate::haptic_loop::{HapticConfig, HapticError, Mode};
use crate::sim::{sim_limits, HandModel, SimDevice, Trajectory};
use crate::udp::{UdpConfig, UdpDevice};
use crate::vendors::dhd::{DhdConfig, DhdDevice};
use crate::vendors::openhaptics::{OpenHapticsConfig, OpenHapticsDevice};
use crate::vendors::virtuose::{VirtuoseConfig, VirtuoseDevice};

/// One kind of device.
pub struct Kind {
    /// The `--device` spec (`dhd[:ID|:serial=N][,calibrate]`), as `tactus devices` shows it.
    pub spec: &'static str,
    /// What it is.
    pub what: &'static str,
    /// Whether it can be opened here, and what was found.
    probe: fn(&ProbePaths) -> Readiness,
    /// Opens it for a spec of this kind; None: not opened from a spec (the mouse: `tactus view`
    /// opens it with [`crate::setup::open_pointer`]).
    open: Option<fn(&DeviceSpec, &mut OpenArgs<'_>) -> Result<Opened, HapticError>>,
    /// Whether a spec names this kind.
    names: fn(&DeviceSpec) -> bool,
}

/// What opening a device needs besides its spec.
pub struct OpenArgs<'a> {
    /// The session's settings (the simulated user sets the workspace offset to 0 when unset).
    pub config: &'a mut HapticConfig,
    /// The proxy's initial pose (world frame): the simulated user holds it when it has no keyframes.
    pub proxy: Pose,
}

/// An open device and how the haptic loop is to be clocked with it.
pub struct Opened {
    pub device: Box<dyn Device>,
    pub mode: Mode,
}

/// Every kind, in the order `tactus devices` lists them.
pub const KINDS: &[Kind] = &[
    Kind {
        spec: "sim, sim:realtime",
        what: "the simulated user (scripted hand)",
        probe: |_| probe::built_in("built in"),
        open: Some(open_sim),
        names: |s| matches!(s, DeviceSpec::Sim { .. }),
    },
    Kind {
        spec: "udp:[HOST:]PORT[,peer=HOST:PORT]",
        what: "a device over UDP (docs/protocol.md)",
        probe: |_| probe::built_in("built in; binds the port when a run starts"),
        open: Some(open_udp),
        names: |s| matches!(s, DeviceSpec::Udp { .. }),
    },
    Kind {
        spec: "(tactus view without --device)",
        what: "the mouse",
        probe: |_| probe::built_in("built in (needs the viewer feature and a window)"),
        open: None,
        names: |_| false,
    },
    Kind {
        spec: "dhd[:ID|:serial=N][,calibrate]",
        what: "Force Dimension (libdrd / libdhd)",
        probe: probe::dhd,
        open: Some(open_dhd),
        names: |s| matches!(s, DeviceSpec::Dhd { .. }),
    },
    Kind {
        spec: "openhaptics",
        what: "3D Systems Touch / Phantom (OpenHaptics libHD)",
        probe: probe::openhaptics,
        open: Some(open_openhaptics),
        names: |s| matches!(s, DeviceSpec::OpenHaptics),
    },
    Kind {
        spec: "virtuose[:HOST#PORT]",
        what: "Haption Virtuose (VirtuoseAPI)",
        probe: probe::virtuose,
        open: Some(open_virtuose),
        names: |s| matches!(s, DeviceSpec::Virtuose { .. }),
    },
];

/// Opens the device `spec` names.
pub fn open(spec: &DeviceSpec, args: &mut OpenArgs<'_>) -> Result<Opened, HapticError> {
    let open = KINDS.iter().find(|k| (k.names)(spec)).and_then(|k| k.open);
    match open {
        Some(open) => open(spec, args),
        None => Err(HapticError::Config(format!("no kind of device opens {spec:?}"))),
    }
}

/// One line of `tactus devices`: a kind and whether it can be opened here.
#[derive(Clone, Debug, PartialEq)]
pub struct Probe {
    /// The `--device` spec (`dhd[:ID|:serial=N][,calibrate]`).
    pub spec: &'static str,
    pub what: &'static str,
    /// Whether `--device` with it can work here (for a vendor: the library and its symbols are there).
    pub ready: bool,
    /// What was found, or why not, line by line.
    pub details: Vec<String>,
}

/// Every kind with the usual library search.
pub fn list() -> Vec<Probe> {
    list_with(&ProbePaths::default())
}

/// Every kind, vendor libraries from `paths` where given.
pub fn list_with(paths: &ProbePaths) -> Vec<Probe> {
    KINDS
        .iter()
        .map(|k| {
            let r = (k.probe)(paths);
            Probe { spec: k.spec, what: k.what, ready: r.ready, details: r.details }
        })
        .collect()
}

/// The table `tactus devices` prints.
pub fn format(probes: &[Probe]) -> String {
    let mut s = String::new();
    for p in probes {
        s.push_str(&format!("{:<34} {:<8} {}\n", p.spec, if p.ready { "ready" } else { "missing" }, p.what));
        for d in &p.details {
            s.push_str(&format!("{:>36}{d}\n", ""));
        }
    }
    s
}

/// The simulated user: the configuration's keyframes (world frame, mapped into device space by the
/// workspace; offset 0 unless given), or the proxy's initial pose held when there are none.
fn open_sim(spec: &DeviceSpec, args: &mut OpenArgs<'_>) -> Result<Opened, HapticError> {
    let DeviceSpec::Sim { realtime } = spec else { unreachable!("the registry gives sim specs only") };
    let config = &mut *args.config;
    let offset = *config.workspace_offset.get_or_insert(DVec3::ZERO);
    let ws = Workspace { scale: config.workspace_scale, offset };
    let world = if config.keyframes.is_empty() { Trajectory::hold(args.proxy) } else { Trajectory::new(config.keyframes.clone())? };
    let traj = world.map(|p| ws.pose_to_device(&p));
    let device = Box::new(SimDevice::new(traj, HandModel::default(), sim_limits()));
    Ok(Opened { device, mode: if *realtime { Mode::RealTime } else { Mode::Lockstep } })
}

fn open_udp(spec: &DeviceSpec, _: &mut OpenArgs<'_>) -> Result<Opened, HapticError> {
    let DeviceSpec::Udp { bind, peer } = spec else { unreachable!("the registry gives udp specs only") };
    Ok(Opened { device: Box::new(UdpDevice::open(UdpConfig::new(*bind, *peer))?), mode: Mode::RealTime })
}

fn open_dhd(spec: &DeviceSpec, _: &mut OpenArgs<'_>) -> Result<Opened, HapticError> {
    let DeviceSpec::Dhd { select, calibrate } = spec else { unreachable!("the registry gives dhd specs only") };
    let device = DhdDevice::open(&DhdConfig { select: *select, calibrate: *calibrate, ..Default::default() })?;
    Ok(Opened { device: Box::new(device), mode: Mode::RealTime })
}

fn open_openhaptics(_: &DeviceSpec, _: &mut OpenArgs<'_>) -> Result<Opened, HapticError> {
    Ok(Opened { device: Box::new(OpenHapticsDevice::open(&OpenHapticsConfig::default())?), mode: Mode::RealTime })
}

/// The Virtuose's controller runs at the haptic loop's rate.
fn open_virtuose(spec: &DeviceSpec, args: &mut OpenArgs<'_>) -> Result<Opened, HapticError> {
    let DeviceSpec::Virtuose { address } = spec else { unreachable!("the registry gives virtuose specs only") };
    let cfg = VirtuoseConfig { address: address.clone(), time_step: 1.0 / args.config.rate_hz, ..Default::default() };
    Ok(Opened { device: Box::new(VirtuoseDevice::open(&cfg)?), mode: Mode::RealTime })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every spec `--device` accepts is opened by exactly one kind of the registry.
    #[test]
    fn every_spec_has_one_kind_that_opens_it() {
        for text in ["sim", "sim:realtime", "udp:5000", "udp:6000,peer=127.0.0.1:7000", "dhd", "dhd:serial=7,calibrate", "openhaptics", "virtuose", "virtuose:10.0.0.2#53210"] {
            let spec = DeviceSpec::parse(text).unwrap();
            let kinds: Vec<&Kind> = KINDS.iter().filter(|k| (k.names)(&spec)).collect();
            assert_eq!(kinds.len(), 1, "{text}: {:?}", kinds.iter().map(|k| k.spec).collect::<Vec<_>>());
            assert!(kinds[0].open.is_some(), "{text}");
        }
    }

    /// The simulated user from the registry holds the proxy's pose without keyframes, and takes the
    /// workspace offset 0 when none is given.
    #[test]
    fn sim_holds_the_proxy_pose() {
        let mut config = HapticConfig::new("probe");
        let proxy = Pose { position: DVec3::new(0.1, 0.2, 0.3), ..Pose::IDENTITY };
        let mut opened = open(&DeviceSpec::parse("sim").unwrap(), &mut OpenArgs { config: &mut config, proxy }).unwrap();
        assert_eq!(opened.mode, Mode::Lockstep);
        assert_eq!(config.workspace_offset, Some(DVec3::ZERO));
        let s = opened.device.read(0.5).unwrap();
        assert!((s.pose.position - proxy.position).length() < 1e-12, "{:?}", s.pose);
    }
}
