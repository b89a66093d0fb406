//! Force Dimension (omega, sigma, delta, lambda) through `libdhd`, loaded at run time.
//!
//! Symbols: dhdOpen, dhdGetPositionAndOrientationFrame, dhdGetLinearVelocity, dhdGetAngularVelocityRad,
//! dhdSetForceAndTorque, dhdGetButtonMask, dhdErrorGetLastStr, dhdClose (and dhdEnableForce if
//! present). Every call passes device ID −1 (the default device). Units are SI (m, m/s, rad/s, N,
//! N·m); the DHD frame is x towards the user, y right, z up, converted to the tactus device frame by
//! [`super::xfwd_zup_to_tactus`]. Return codes < 0 are errors, described by dhdErrorGetLastStr.

use glam::{DMat3, DQuat, DVec3};
use std::os::raw::{c_char, c_int, c_uchar};
use std::path::PathBuf;

use super::dlopen::{c_str, open_library, VendorLibrary};
use super::{tactus_to_xfwd_zup, xfwd_zup_rotation_to_tactus, xfwd_zup_to_tactus};
use crate::device::{Device, DeviceError, DeviceLimits, DeviceState, Pose, Twist, Wrench};

/// The default device, as every DHD call takes it.
pub const DEFAULT_ID: c_char = -1;

pub const LIBRARY_ENV: &str = "TACTUS_DHD_LIBRARY";
pub const CANDIDATES: &[&str] = &["libdhd.so", "libdhd.so.3", "/usr/local/lib/libdhd.so", "/opt/forcedimension/lib/libdhd.so", "libdhd.dylib", "dhd64.dll"];

type Open = unsafe extern "C" fn() -> c_int;
type GetPosOrient = unsafe extern "C" fn(*mut f64, *mut f64, *mut f64, *mut [[f64; 3]; 3], c_char) -> c_int;
type GetVec = unsafe extern "C" fn(*mut f64, *mut f64, *mut f64, c_char) -> c_int;
type SetForceTorque = unsafe extern "C" fn(f64, f64, f64, f64, f64, f64, c_char) -> c_int;
type ButtonMask = unsafe extern "C" fn(c_char) -> c_int;
type LastError = unsafe extern "C" fn() -> *const c_char;
type Close = unsafe extern "C" fn(c_char) -> c_int;
type EnableForce = unsafe extern "C" fn(c_uchar, c_char) -> c_int;

/// Settings of the DHD driver.
#[derive(Clone, Debug, PartialEq)]
pub struct DhdConfig {
    /// Library path; None: $TACTUS_DHD_LIBRARY, then [`CANDIDATES`].
    pub library: Option<PathBuf>,
    /// Default limits: 12 N, 0.4 N·m, 2000 N/m (an omega.7 / sigma.7 class device; override them in the
    /// scene for yours).
    pub limits: DeviceLimits,
}

impl Default for DhdConfig {
    fn default() -> Self {
        Self { library: None, limits: DeviceLimits::new(12.0, 0.4, 2000.0) }
    }
}

pub struct DhdDevice {
    _lib: VendorLibrary,
    get_pos_orient: GetPosOrient,
    get_linear_velocity: Option<GetVec>,
    get_angular_velocity: Option<GetVec>,
    set_force_torque: SetForceTorque,
    buttons: Option<ButtonMask>,
    last_error: Option<LastError>,
    close: Option<Close>,
    limits: DeviceLimits,
    closed: bool,
}

// Safety: the function pointers are plain C functions of the vendor library, which is thread-safe for
// one device used from one thread at a time (the haptic thread owns the device).
unsafe impl Send for DhdDevice {}

impl DhdDevice {
    pub fn open(config: &DhdConfig) -> Result<Self, DeviceError> {
        let lib = open_library("Force Dimension libdhd", config.library.as_ref(), LIBRARY_ENV, CANDIDATES)?;
        // Safety: the types are the documented C signatures of the DHD SDK.
        let (open, get_pos_orient, set_force_torque) = unsafe {
            (lib.required::<Open>("dhdOpen")?, lib.required::<GetPosOrient>("dhdGetPositionAndOrientationFrame")?, lib.required::<SetForceTorque>("dhdSetForceAndTorque")?)
        };
        let (get_linear_velocity, get_angular_velocity, buttons, last_error, close, enable) = unsafe {
            (
                lib.optional::<GetVec>("dhdGetLinearVelocity"),
                lib.optional::<GetVec>("dhdGetAngularVelocityRad"),
                lib.optional::<ButtonMask>("dhdGetButtonMask"),
                lib.optional::<LastError>("dhdErrorGetLastStr"),
                lib.optional::<Close>("dhdClose"),
                lib.optional::<EnableForce>("dhdEnableForce"),
            )
        };
        let mut dev = Self { _lib: lib, get_pos_orient, get_linear_velocity, get_angular_velocity, set_force_torque, buttons, last_error, close, limits: config.limits, closed: true };
        // Safety: plain C calls.
        let id = unsafe { open() };
        if id < 0 {
            return Err(dev.error("dhdOpen"));
        }
        if let Some(enable) = enable {
            unsafe { enable(1, DEFAULT_ID) };
        }
        dev.closed = false;
        Ok(dev)
    }

    fn error(&self, call: &str) -> DeviceError {
        let msg = self.last_error.and_then(|f| unsafe { c_str(f()) }).unwrap_or_else(|| "error (dhdErrorGetLastStr not available)".into());
        DeviceError::Device { device: "dhd".into(), message: format!("{call} failed: {msg}") }
    }
}

impl Device for DhdDevice {
    fn name(&self) -> &str {
        "dhd"
    }

    fn limits(&self) -> DeviceLimits {
        self.limits
    }

    fn read(&mut self, _now: f64) -> Result<DeviceState, DeviceError> {
        let (mut x, mut y, mut z) = (0.0, 0.0, 0.0);
        let mut m = [[0.0f64; 3]; 3];
        // Safety: pointers to locals of the right sizes.
        if unsafe { (self.get_pos_orient)(&mut x, &mut y, &mut z, &mut m, DEFAULT_ID) } < 0 {
            return Err(self.error("dhdGetPositionAndOrientationFrame"));
        }
        // matrix[i][j]: row i, column j; the columns are the end effector's axes in the base frame.
        let r = DMat3::from_cols(DVec3::new(m[0][0], m[1][0], m[2][0]), DVec3::new(m[0][1], m[1][1], m[2][1]), DVec3::new(m[0][2], m[1][2], m[2][2]));
        let orientation = DQuat::from_mat3(&xfwd_zup_rotation_to_tactus(&r)).normalize();
        let vec = |f: Option<GetVec>, call: &str| -> Result<DVec3, DeviceError> {
            let Some(f) = f else { return Ok(DVec3::ZERO) };
            let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
            if unsafe { f(&mut a, &mut b, &mut c, DEFAULT_ID) } < 0 {
                return Err(self.error(call));
            }
            Ok(xfwd_zup_to_tactus(DVec3::new(a, b, c)))
        };
        let linear = vec(self.get_linear_velocity, "dhdGetLinearVelocity")?;
        let angular = vec(self.get_angular_velocity, "dhdGetAngularVelocityRad")?;
        let buttons = self.buttons.map_or(0, |f| unsafe { f(DEFAULT_ID) }.max(0) as u32);
        Ok(DeviceState {
            pose: Pose { position: xfwd_zup_to_tactus(DVec3::new(x, y, z)), orientation },
            twist: Twist { linear, angular },
            buttons,
        })
    }

    fn write(&mut self, w: &Wrench) -> Result<(), DeviceError> {
        if self.closed {
            return Ok(());
        }
        let w = if w.is_finite() { *w } else { Wrench::ZERO };
        let (f, t) = (tactus_to_xfwd_zup(w.force), tactus_to_xfwd_zup(w.torque));
        if unsafe { (self.set_force_torque)(f.x, f.y, f.z, t.x, t.y, t.z, DEFAULT_ID) } < 0 {
            return Err(self.error("dhdSetForceAndTorque"));
        }
        Ok(())
    }

    fn close(&mut self) -> Result<(), DeviceError> {
        if self.closed {
            return Ok(());
        }
        let r = self.write(&Wrench::ZERO);
        self.closed = true;
        if let Some(close) = self.close {
            if unsafe { close(DEFAULT_ID) } < 0 {
                return Err(self.error("dhdClose"));
            }
        }
        r
    }
}

impl Drop for DhdDevice {
    fn drop(&mut self) {
        let _ = Device::close(self);
    }
}
