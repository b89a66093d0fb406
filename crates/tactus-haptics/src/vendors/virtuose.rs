//! Haption Virtuose through `libvirtuose` (VirtuoseAPI), loaded at run time.
//!
//! Symbols: virtOpen, virtSetCommandType (COMMAND_TYPE_IMPEDANCE = 3: forces in, pose and speed out),
//! virtSetTimeStep (s, the haptic period), virtGetPosition (x, y, z, qx, qy, qz, qw as floats, m),
//! virtGetSpeed (vx, vy, vz, wx, wy, wz, m/s and rad/s), virtSetForce (fx, fy, fz, tx, ty, tz, N and
//! N·m), virtClose; optional virtSetPowerOn, virtGetButton, virtGetErrorCode, virtGetErrorMessage.
//! Return codes: 0 success, anything else an error. Frame: the environment frame is taken as x towards
//! the user, y right, z up (as Force Dimension's), converted by [`super::xfwd_zup_to_tactus`]; check it
//! against your installation's base frame (docs/haptics.md).

use glam::{DQuat, DVec3};
use std::ffi::CString;
use std::os::raw::{c_char, c_int, c_void};
use std::path::PathBuf;

use super::dlopen::{c_str, open_library, VendorLibrary};
use super::{tactus_to_xfwd_zup, xfwd_zup_to_tactus};
use crate::device::{Device, DeviceError, DeviceLimits, DeviceState, Pose, Twist, Wrench};

pub const COMMAND_TYPE_IMPEDANCE: c_int = 3;
pub const LIBRARY_ENV: &str = "TACTUS_VIRTUOSE_LIBRARY";
pub const CANDIDATES: &[&str] = &["libvirtuose.so", "libVirtuoseAPI.so", "/usr/local/lib/libvirtuose.so", "virtuoseDLL.dll"];

type Ctx = *mut c_void;
type Open = unsafe extern "C" fn(*const c_char) -> Ctx;
type SetInt = unsafe extern "C" fn(Ctx, c_int) -> c_int;
type SetFloat = unsafe extern "C" fn(Ctx, f32) -> c_int;
type GetFloats = unsafe extern "C" fn(Ctx, *mut f32) -> c_int;
type GetButton = unsafe extern "C" fn(Ctx, c_int, *mut c_int) -> c_int;
type ErrorCode = unsafe extern "C" fn(Ctx) -> c_int;
type ErrorMessage = unsafe extern "C" fn(c_int) -> *const c_char;
type Close = unsafe extern "C" fn(Ctx) -> c_int;

#[derive(Clone, Debug, PartialEq)]
pub struct VirtuoseConfig {
    pub library: Option<PathBuf>,
    /// Controller address, `HOST#PORT`. Default `127.0.0.1#53210`.
    pub address: String,
    /// The haptic period given to virtSetTimeStep, s. Default 0.001.
    pub time_step: f64,
    /// Default limits: 10 N, 1 N·m, 2000 N/m (a Virtuose 6D desktop class device).
    pub limits: DeviceLimits,
}

impl Default for VirtuoseConfig {
    fn default() -> Self {
        Self { library: None, address: "127.0.0.1#53210".into(), time_step: 0.001, limits: DeviceLimits::new(10.0, 1.0, 2000.0) }
    }
}

pub struct VirtuoseDevice {
    _lib: VendorLibrary,
    ctx: Ctx,
    get_position: GetFloats,
    get_speed: Option<GetFloats>,
    set_force: GetFloats,
    get_button: Option<GetButton>,
    error_code: Option<ErrorCode>,
    error_message: Option<ErrorMessage>,
    close: Close,
    set_power: Option<SetInt>,
    limits: DeviceLimits,
    closed: bool,
}

// Safety: the context is used by one thread at a time (the haptic thread owns the device).
unsafe impl Send for VirtuoseDevice {}

impl VirtuoseDevice {
    pub fn open(config: &VirtuoseConfig) -> Result<Self, DeviceError> {
        let lib = open_library("Haption VirtuoseAPI", config.library.as_ref(), LIBRARY_ENV, CANDIDATES)?;
        // Safety: documented C signatures of VirtuoseAPI.
        let (open, set_command_type, set_time_step, get_position, set_force, close) = unsafe {
            (
                lib.required::<Open>("virtOpen")?,
                lib.required::<SetInt>("virtSetCommandType")?,
                lib.required::<SetFloat>("virtSetTimeStep")?,
                lib.required::<GetFloats>("virtGetPosition")?,
                lib.required::<GetFloats>("virtSetForce")?,
                lib.required::<Close>("virtClose")?,
            )
        };
        let (get_speed, get_button, error_code, error_message, set_power) = unsafe {
            (
                lib.optional::<GetFloats>("virtGetSpeed"),
                lib.optional::<GetButton>("virtGetButton"),
                lib.optional::<ErrorCode>("virtGetErrorCode"),
                lib.optional::<ErrorMessage>("virtGetErrorMessage"),
                lib.optional::<SetInt>("virtSetPowerOn"),
            )
        };
        let address = CString::new(config.address.as_str()).map_err(|_| DeviceError::Config("virtuose address contains a NUL byte".into()))?;
        let ctx = unsafe { open(address.as_ptr()) };
        let mut dev = Self { _lib: lib, ctx, get_position, get_speed, set_force, get_button, error_code, error_message, close, set_power, limits: config.limits, closed: true };
        if ctx.is_null() {
            return Err(dev.error(&format!("virtOpen({:?})", config.address)));
        }
        dev.closed = false;
        if unsafe { set_command_type(ctx, COMMAND_TYPE_IMPEDANCE) } != 0 {
            return Err(dev.error("virtSetCommandType(COMMAND_TYPE_IMPEDANCE)"));
        }
        if unsafe { set_time_step(ctx, config.time_step as f32) } != 0 {
            return Err(dev.error("virtSetTimeStep"));
        }
        if let Some(power) = dev.set_power {
            if unsafe { power(ctx, 1) } != 0 {
                return Err(dev.error("virtSetPowerOn"));
            }
        }
        Ok(dev)
    }

    fn error(&self, call: &str) -> DeviceError {
        // virtGetErrorCode(NULL) gives the error of a failed virtOpen.
        let code = self.error_code.map(|f| unsafe { f(self.ctx) });
        let msg = match (code, self.error_message) {
            (Some(c), Some(m)) => unsafe { c_str(m(c)) }.map(|s| format!("{s} (code {c})")),
            (Some(c), None) => Some(format!("error code {c}")),
            _ => None,
        };
        DeviceError::Device { device: "virtuose".into(), message: format!("{call} failed: {}", msg.unwrap_or_else(|| "no error message available".into())) }
    }
}

impl Device for VirtuoseDevice {
    fn name(&self) -> &str {
        "virtuose"
    }

    fn limits(&self) -> DeviceLimits {
        self.limits
    }

    fn read(&mut self, _now: f64) -> Result<DeviceState, DeviceError> {
        let mut p = [0f32; 7];
        if unsafe { (self.get_position)(self.ctx, p.as_mut_ptr()) } != 0 {
            return Err(self.error("virtGetPosition"));
        }
        let p = p.map(|x| x as f64);
        // The quaternion's vector part is a vector of the vendor frame: change its frame like one.
        let qv = xfwd_zup_to_tactus(DVec3::new(p[3], p[4], p[5]));
        let q = DQuat::from_xyzw(qv.x, qv.y, qv.z, p[6]);
        let orientation = if q.length_squared() > 0.0 { q.normalize() } else { DQuat::IDENTITY };
        let mut twist = Twist::default();
        if let Some(f) = self.get_speed {
            let mut s = [0f32; 6];
            if unsafe { f(self.ctx, s.as_mut_ptr()) } != 0 {
                return Err(self.error("virtGetSpeed"));
            }
            let s = s.map(|x| x as f64);
            twist = Twist { linear: xfwd_zup_to_tactus(DVec3::new(s[0], s[1], s[2])), angular: xfwd_zup_to_tactus(DVec3::new(s[3], s[4], s[5])) };
        }
        let mut buttons = 0u32;
        if let Some(f) = self.get_button {
            for b in 0..3 {
                let mut state: c_int = 0;
                if unsafe { f(self.ctx, b, &mut state) } == 0 && state != 0 {
                    buttons |= 1 << b;
                }
            }
        }
        Ok(DeviceState { pose: Pose { position: xfwd_zup_to_tactus(DVec3::new(p[0], p[1], p[2])), orientation }, twist, buttons })
    }

    fn write(&mut self, w: &Wrench) -> Result<(), DeviceError> {
        if self.closed {
            return Ok(());
        }
        let w = if w.is_finite() { *w } else { Wrench::ZERO };
        let (f, t) = (tactus_to_xfwd_zup(w.force), tactus_to_xfwd_zup(w.torque));
        let mut v = [f.x as f32, f.y as f32, f.z as f32, t.x as f32, t.y as f32, t.z as f32];
        if unsafe { (self.set_force)(self.ctx, v.as_mut_ptr()) } != 0 {
            return Err(self.error("virtSetForce"));
        }
        Ok(())
    }

    fn close(&mut self) -> Result<(), DeviceError> {
        if self.closed {
            return Ok(());
        }
        let r = self.write(&Wrench::ZERO);
        if let Some(power) = self.set_power {
            unsafe { power(self.ctx, 0) };
        }
        self.closed = true;
        if unsafe { (self.close)(self.ctx) } != 0 {
            return Err(self.error("virtClose"));
        }
        r
    }
}

impl Drop for VirtuoseDevice {
    fn drop(&mut self) {
        let _ = Device::close(self);
    }
}
