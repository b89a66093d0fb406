//! The settings of a haptic session: the crate's one configuration type, [`HapticConfig`].

use glam::DVec3;
use std::path::PathBuf;

use crate::coupling::GainOverrides;
use crate::device::{DeviceError, LimitOverrides};
use crate::safety::SafetyConfig;
use crate::sim::Keyframe;

/// How the haptic loop is clocked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    RealTime,
    Lockstep,
}

/// Haptic settings of a run: the crate's one configuration (a scene's `[haptics]` table becomes one,
/// tactus-scene). Build with [`HapticConfig::new`] and adjust.
#[derive(Clone, Debug, PartialEq)]
pub struct HapticConfig {
    /// Name of the proxy body (a rigid body of the scene).
    pub proxy: String,
    /// Haptic loop rate, Hz. Default 1000.
    pub rate_hz: f64,
    pub safety: SafetyConfig,
    /// Device space -> world scale (default 1).
    pub workspace_scale: f64,
    /// Device space -> world offset, m. None: chosen at the first device reading so that the device's
    /// first position maps onto the proxy's initial centre of mass.
    pub workspace_offset: Option<DVec3>,
    /// Overrides of the device's limits.
    pub limits: LimitOverrides,
    /// Overrides of the default coupling gains.
    pub gains: GainOverrides,
    /// Enable the passivity controller (the observer always runs). Default true: saturation is not passive
    /// without it (`passivity.rs`).
    pub passivity_controller: bool,
    /// Apply −m g to the proxy so the user does not carry its weight. Default true.
    pub gravity_compensation: bool,
    /// Between simulation samples, render the local proxy model (`local_model.rs`) instead of holding
    /// the last sample. Default true.
    pub local_model: bool,
    /// What becomes of the [`LogRow`] of each tick. Default [`HapticLog::Memory`].
    pub log: HapticLog,
    /// Pin the haptic thread to this CPU (real-time mode). Default none.
    pub cpu: Option<usize>,
    /// The simulated user's target trajectory (world frame, [`crate::sim`]); empty: it holds the
    /// proxy's initial pose. Other devices ignore it.
    pub keyframes: Vec<Keyframe>,
}

/// Where the per-tick log goes.
#[derive(Clone, Debug, PartialEq)]
pub enum HapticLog {
    /// Not kept.
    Off,
    /// Kept in memory and handed back in [`HapticReport::log`] (tests, short runs: ~12 MB a minute).
    Memory,
    /// Streamed to this CSV file (haptics.csv) by a writer thread, in bounded memory
    /// ([`crate::log_writer`]).
    Csv(PathBuf),
}

impl HapticConfig {
    pub fn new(proxy: &str) -> Self {
        Self {
            proxy: proxy.to_string(),
            rate_hz: 1000.0,
            safety: SafetyConfig::default(),
            workspace_scale: 1.0,
            workspace_offset: None,
            limits: LimitOverrides::default(),
            gains: GainOverrides::default(),
            passivity_controller: true,
            gravity_compensation: true,
            local_model: true,
            log: HapticLog::Memory,
            cpu: None,
            keyframes: Vec::new(),
        }
    }
}

/// Why a session could not start.
#[derive(Clone, Debug, PartialEq)]
pub enum HapticError {
    Config(String),
    Device(DeviceError),
}

impl std::fmt::Display for HapticError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            HapticError::Config(m) => write!(f, "haptics: {m}"),
            HapticError::Device(e) => write!(f, "haptics: {e}"),
        }
    }
}

impl std::error::Error for HapticError {}

impl From<DeviceError> for HapticError {
    fn from(e: DeviceError) -> Self {
        HapticError::Device(e)
    }
}

