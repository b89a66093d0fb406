//! From a scene's `[haptics]` table and a `--device` spec to an open device and a
//! [`HapticConfig`]: what `tactus run` calls.

use glam::DVec3;

use tactus_core::{MatterState, Model, State};
use tactus_scene::HapticsDesc;

use crate::coupling::{GainOverrides, Workspace};
use crate::device::{Device, DeviceSpec, LimitOverrides, Pose};
use crate::haptic_loop::{HapticConfig, HapticError, HapticLog, HapticSession, Mode};
use crate::safety::SafetyConfig;
use crate::pointer::{PointerDevice, PointerTarget};
use crate::sim::{sim_limits, HandModel, Keyframe, SimDevice, Trajectory};
use crate::udp::{UdpConfig, UdpDevice};
use crate::vendors::dhd::{DhdConfig, DhdDevice};
use crate::vendors::openhaptics::{OpenHapticsConfig, OpenHapticsDevice};
use crate::vendors::virtuose::{VirtuoseConfig, VirtuoseDevice};

/// The haptic settings of a scene table (the simulated user's trajectory is handled by [`open`]).
pub fn config_from_desc(d: &HapticsDesc) -> HapticConfig {
    HapticConfig {
        proxy: d.proxy.clone(),
        rate_hz: d.rate_hz,
        safety: SafetyConfig { watchdog_s: d.watchdog_ms * 1e-3, ramp_s: d.soft_start_ms * 1e-3, ..SafetyConfig::default() },
        workspace_scale: d.workspace_scale,
        workspace_offset: d.workspace_offset,
        limits: LimitOverrides {
            max_force: d.max_force,
            max_torque: d.max_torque,
            max_stiffness: d.max_stiffness,
            max_force_rate: d.max_force_rate,
            max_torque_rate: d.max_torque_rate,
        },
        gains: GainOverrides { k_t: d.stiffness, b_t: d.damping, k_r: d.angular_stiffness, b_r: d.angular_damping },
        passivity_controller: d.passivity_controller,
        gravity_compensation: d.gravity_compensation,
        local_model: true,
        log: HapticLog::Memory,
        cpu: None,
    }
}

/// The proxy when the scene has no `[haptics]` table: its only rigid body.
fn only_rigid_body(model: &Model) -> Result<String, HapticError> {
    let rigid: Vec<&str> = model.bodies().iter().filter(|b| b.state == MatterState::Rigid).map(|b| b.name.as_str()).collect();
    match rigid.as_slice() {
        [one] => Ok(one.to_string()),
        [] => Err(HapticError::Config("the scene has no rigid body to be the haptic proxy".into())),
        many => Err(HapticError::Config(format!(
            "the scene has no [haptics] table and several rigid bodies ({}); add `[haptics]` with `proxy = \"NAME\"`",
            many.join(", ")
        ))),
    }
}

/// The haptic settings of a scene: its `[haptics]` table, or the defaults for its only rigid body.
pub fn scene_config(model: &Model, desc: Option<&HapticsDesc>) -> Result<HapticConfig, HapticError> {
    match desc {
        Some(d) => Ok(config_from_desc(d)),
        None => Ok(HapticConfig::new(&only_rigid_body(model)?)),
    }
}

/// A real-time session in which the mouse drives the proxy ([`PointerDevice`], world coordinates:
/// workspace scale 1, offset 0, whatever the scene's table says). `target` is set to the proxy's
/// current pose first, so the session starts with zero coupling force. No per-tick log is kept (a
/// viewer runs for as long as the user likes).
pub fn open_pointer(model: &Model, state: &State, desc: Option<&HapticsDesc>, target: &PointerTarget) -> Result<HapticSession, HapticError> {
    let mut config = scene_config(model, desc)?;
    config.workspace_scale = 1.0;
    config.workspace_offset = Some(DVec3::ZERO);
    config.log = HapticLog::Off;
    let b = model.body_index(&config.proxy).ok_or_else(|| HapticError::Config(format!("no body is named {:?}", config.proxy)))?;
    let k = model.bodies()[b].rigid.ok_or_else(|| HapticError::Config(format!("the proxy {:?} must be a rigid body", config.proxy)))?;
    let rs = &state.rigids[k];
    target.set(Pose { position: rs.position, orientation: rs.orientation });
    HapticSession::new(model, state, &config, Box::new(PointerDevice::new(target.clone())), Mode::RealTime)
}

/// Opens the device of `spec` and starts a session for the scene's haptics (or, without a table, for
/// its only rigid body with the defaults). The simulated user follows the table's keyframes (world
/// frame, mapped into device space by the workspace; offset 0 unless given), or holds the proxy's
/// initial pose when there are none.
pub fn open(model: &Model, state: &State, desc: Option<&HapticsDesc>, spec: &DeviceSpec) -> Result<HapticSession, HapticError> {
    open_with(model, state, desc, spec, |_| {})
}

/// [`open`], with `adjust` given the settings before the session starts (`tactus run` streams the log
/// to haptics.csv and pins the haptic thread). The fault-injection hook [`crate::fault`] applies here.
pub fn open_with(
    model: &Model,
    state: &State,
    desc: Option<&HapticsDesc>,
    spec: &DeviceSpec,
    adjust: impl FnOnce(&mut HapticConfig),
) -> Result<HapticSession, HapticError> {
    let mut config = scene_config(model, desc)?;
    adjust(&mut config);
    let b = model.body_index(&config.proxy).ok_or_else(|| HapticError::Config(format!("no body is named {:?}", config.proxy)))?;
    let k = model.bodies()[b].rigid.ok_or_else(|| HapticError::Config(format!("the proxy {:?} must be a rigid body", config.proxy)))?;
    let rs = &state.rigids[k];
    let (device, mode): (Box<dyn Device>, Mode) = match spec {
        DeviceSpec::Sim { realtime } => {
            let offset = *config.workspace_offset.get_or_insert(DVec3::ZERO);
            let ws = Workspace { scale: config.workspace_scale, offset };
            let keys: Vec<Keyframe> = desc
                .map(|d| d.keyframes.iter().map(|k| Keyframe { time: k.time, position: k.position, orientation: k.orientation }).collect())
                .unwrap_or_default();
            let world = if keys.is_empty() {
                Trajectory::hold(Pose { position: rs.position, orientation: rs.orientation })
            } else {
                Trajectory::new(keys)?
            };
            let traj = world.map(|p| ws.pose_to_device(&p));
            (Box::new(SimDevice::new(traj, HandModel::default(), sim_limits())), if *realtime { Mode::RealTime } else { Mode::Lockstep })
        }
        DeviceSpec::Udp { bind, peer } => (Box::new(UdpDevice::open(UdpConfig::new(*bind, *peer))?), Mode::RealTime),
        DeviceSpec::Dhd { select, calibrate } => {
            (Box::new(DhdDevice::open(&DhdConfig { select: *select, calibrate: *calibrate, ..Default::default() })?), Mode::RealTime)
        }
        DeviceSpec::OpenHaptics => (Box::new(OpenHapticsDevice::open(&OpenHapticsConfig::default())?), Mode::RealTime),
        DeviceSpec::Virtuose { address } => {
            let cfg = VirtuoseConfig { address: address.clone(), time_step: 1.0 / config.rate_hz, ..Default::default() };
            (Box::new(VirtuoseDevice::open(&cfg)?), Mode::RealTime)
        }
    };
    // What the driver found (model, limits from the device, torque it cannot render): said at start.
    for note in device.notes() {
        eprintln!("{}: {note}", device.name());
    }
    let device: Box<dyn Device> = match crate::fault::from_env() {
        Some(crate::fault::Fault::HapticPanic { at_read }) => Box::new(crate::fault::PanickingDevice::new(device, at_read)),
        _ => device,
    };
    HapticSession::new(model, state, &config, device, mode)
}
