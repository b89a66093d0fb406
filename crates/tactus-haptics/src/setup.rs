//! From a scene's haptic settings (its `[haptics]` table as a [`HapticConfig`], read by tactus-scene)
//! and a `--device` spec to a running [`HapticSession`]: what `tactus run` calls.

use glam::DVec3;

use tactus_core::{MatterState, Model, State};

use crate::device::{Device, DeviceSpec, Pose};
use crate::devices::{self, OpenArgs, Opened};
use crate::haptic_loop::{HapticConfig, HapticError, HapticLog, HapticSession, Mode};
use crate::pointer::{PointerDevice, PointerTarget};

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
pub fn scene_config(model: &Model, scene: Option<&HapticConfig>) -> Result<HapticConfig, HapticError> {
    match scene {
        Some(c) => Ok(c.clone()),
        None => Ok(HapticConfig::new(&only_rigid_body(model)?)),
    }
}

/// A real-time session in which the mouse drives the proxy ([`PointerDevice`], world coordinates:
/// workspace scale 1, offset 0, whatever the scene's table says). `target` is set to the proxy's
/// current pose first, so the session starts with zero coupling force. No per-tick log is kept (a
/// viewer runs for as long as the user likes).
pub fn open_pointer(model: &Model, state: &State, scene: Option<&HapticConfig>, target: &PointerTarget) -> Result<HapticSession, HapticError> {
    let mut config = scene_config(model, scene)?;
    config.workspace_scale = 1.0;
    config.workspace_offset = Some(DVec3::ZERO);
    config.log = HapticLog::Off;
    let b = model.body_index(&config.proxy).ok_or_else(|| HapticError::Config(format!("no body is named {:?}", config.proxy)))?;
    let k = model.bodies()[b].rigid.ok_or_else(|| HapticError::Config(format!("the proxy {:?} must be a rigid body", config.proxy)))?;
    let rs = &state.rigids[k];
    target.set(Pose::from(rs));
    HapticSession::new(model, state, &config, Box::new(PointerDevice::new(target.clone())), Mode::RealTime)
}

/// Opens the device of `spec` (through the registry, [`devices::open`]) and starts a session for the
/// scene's haptics (or, without a table, for its only rigid body with the defaults). The simulated
/// user follows the table's keyframes (world frame, mapped into device space by the workspace; offset
/// 0 unless given), or holds the proxy's initial pose when there are none.
pub fn open(model: &Model, state: &State, scene: Option<&HapticConfig>, spec: &DeviceSpec) -> Result<HapticSession, HapticError> {
    open_with(model, state, scene, spec, |_| {})
}

/// [`open`], with `adjust` given the settings before the session starts (`tactus run` streams the log
/// to haptics.csv and pins the haptic thread). The fault-injection hook [`crate::fault`] applies here.
pub fn open_with(
    model: &Model,
    state: &State,
    scene: Option<&HapticConfig>,
    spec: &DeviceSpec,
    adjust: impl FnOnce(&mut HapticConfig),
) -> Result<HapticSession, HapticError> {
    let mut config = scene_config(model, scene)?;
    adjust(&mut config);
    let b = model.body_index(&config.proxy).ok_or_else(|| HapticError::Config(format!("no body is named {:?}", config.proxy)))?;
    let k = model.bodies()[b].rigid.ok_or_else(|| HapticError::Config(format!("the proxy {:?} must be a rigid body", config.proxy)))?;
    let rs = &state.rigids[k];
    let proxy = Pose::from(rs);
    let Opened { device, mode } = devices::open(spec, &mut OpenArgs { config: &mut config, proxy })?;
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
