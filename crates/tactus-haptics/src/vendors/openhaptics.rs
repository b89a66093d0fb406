//! 3D Systems Touch / Phantom through OpenHaptics HD (`libHD`), loaded at run time.
//!
//! The HD servo loop runs in OpenHaptics' own scheduler thread: `hdInitDevice(HD_DEFAULT_DEVICE)`,
//! `hdEnable(HD_FORCE_OUTPUT)`, `hdScheduleAsynchronous(callback)`, `hdStartScheduler()`. Each servo tick
//! the callback brackets its calls in hdBeginFrame/hdEndFrame, reads `hdGetDoublev(HD_CURRENT_TRANSFORM
//! = 0x2052)` (16 doubles, column-major 4×4, translation in mm), HD_CURRENT_VELOCITY (0x2051, mm/s),
//! HD_CURRENT_ANGULAR_VELOCITY (0x2053, rad/s), `hdGetIntegerv(HD_CURRENT_BUTTONS = 0x2000)`, and
//! writes `hdSetDoublev(HD_CURRENT_FORCE = 0x2700)` (N) and HD_CURRENT_TORQUE (0x2701, mN·m). The HD
//! frame is x right, y up, z towards the user: the tactus device frame, so only units change. The
//! callback and the driver exchange state and command through wait-free slots.

use glam::{DMat3, DQuat, DVec3};
use std::os::raw::{c_char, c_int, c_uint, c_ulong, c_ushort, c_void};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use super::dlopen::{c_str, open_library, VendorLibrary};
use crate::device::{Device, DeviceError, DeviceLimits, DeviceState, Pose, Twist, Wrench};
use crate::slots::{slot, SlotReader, SlotWriter};

pub const HD_CURRENT_BUTTONS: c_uint = 0x2000;
pub const HD_CURRENT_VELOCITY: c_uint = 0x2051;
pub const HD_CURRENT_TRANSFORM: c_uint = 0x2052;
pub const HD_CURRENT_ANGULAR_VELOCITY: c_uint = 0x2053;
pub const HD_CURRENT_FORCE: c_uint = 0x2700;
pub const HD_CURRENT_TORQUE: c_uint = 0x2701;
pub const HD_FORCE_OUTPUT: c_uint = 0x4000;
pub const HD_INVALID_HANDLE: c_uint = 0xFFFF_FFFF;
pub const HD_CALLBACK_DONE: c_uint = 0;
pub const HD_CALLBACK_CONTINUE: c_uint = 1;
pub const HD_MAX_SCHEDULER_PRIORITY: c_ushort = 0xFFFF;

pub const LIBRARY_ENV: &str = "TACTUS_OPENHAPTICS_LIBRARY";
pub const CANDIDATES: &[&str] = &["libHD.so", "libHD.so.3.4", "/usr/lib/libHD.so", "/usr/lib64/libHD.so", "hd.dll"];

#[repr(C)]
#[derive(Clone, Copy)]
struct HdErrorInfo {
    error_code: c_uint,
    internal_error_code: c_int,
    hhd: c_uint,
}

type Callback = unsafe extern "C" fn(*mut c_void) -> c_uint;
type InitDevice = unsafe extern "C" fn(*const c_char) -> c_uint;
type Schedule = unsafe extern "C" fn(Callback, *mut c_void, c_ushort) -> c_ulong;
type Void = unsafe extern "C" fn();
type WithHandle = unsafe extern "C" fn(c_uint);
type Unschedule = unsafe extern "C" fn(c_ulong);
type GetDoublev = unsafe extern "C" fn(c_uint, *mut f64);
type SetDoublev = unsafe extern "C" fn(c_uint, *const f64);
type GetIntegerv = unsafe extern "C" fn(c_uint, *mut c_int);
type Enable = unsafe extern "C" fn(c_uint);
type GetError = unsafe extern "C" fn() -> HdErrorInfo;
type ErrorString = unsafe extern "C" fn(c_uint) -> *const c_char;

#[derive(Clone, Debug, PartialEq)]
pub struct OpenHapticsConfig {
    pub library: Option<PathBuf>,
    /// Default limits: 3.3 N, 0.2 N·m, 1000 N/m (a Touch X / Phantom Premium 6-DoF class device).
    pub limits: DeviceLimits,
}

impl Default for OpenHapticsConfig {
    fn default() -> Self {
        Self { library: None, limits: DeviceLimits::new(3.3, 0.2, 1000.0) }
    }
}

/// What the servo callback owns.
struct Servo {
    hhd: c_uint,
    begin: WithHandle,
    end: WithHandle,
    get_doublev: GetDoublev,
    set_doublev: SetDoublev,
    get_integerv: Option<GetIntegerv>,
    state_out: SlotWriter<DeviceState>,
    command_in: SlotReader<Wrench>,
    stop: AtomicBool,
}

/// The servo tick, in OpenHaptics' scheduler thread.
unsafe extern "C" fn servo_callback(data: *mut c_void) -> c_uint {
    // Safety: `data` is the Box<Servo> the device keeps alive until the scheduler is stopped and the
    // callback unscheduled; only this thread touches its writer/reader halves.
    let s = unsafe { &mut *(data as *mut Servo) };
    let stop = s.stop.load(Ordering::Acquire);
    unsafe {
        (s.begin)(s.hhd);
        let mut m = [0f64; 16];
        (s.get_doublev)(HD_CURRENT_TRANSFORM, m.as_mut_ptr());
        let mut v = [0f64; 3];
        (s.get_doublev)(HD_CURRENT_VELOCITY, v.as_mut_ptr());
        let mut w = [0f64; 3];
        (s.get_doublev)(HD_CURRENT_ANGULAR_VELOCITY, w.as_mut_ptr());
        let mut buttons: c_int = 0;
        if let Some(get) = s.get_integerv {
            get(HD_CURRENT_BUTTONS, &mut buttons);
        }
        let cmd = if stop { Wrench::ZERO } else { s.command_in.read().1 };
        let cmd = if cmd.is_finite() { cmd } else { Wrench::ZERO };
        let f = [cmd.force.x, cmd.force.y, cmd.force.z];
        // N·m -> mN·m.
        let t = [cmd.torque.x * 1e3, cmd.torque.y * 1e3, cmd.torque.z * 1e3];
        (s.set_doublev)(HD_CURRENT_FORCE, f.as_ptr());
        (s.set_doublev)(HD_CURRENT_TORQUE, t.as_ptr());
        (s.end)(s.hhd);
        // Column-major: columns 0-2 the rotation, column 3 the translation (mm).
        let r = DMat3::from_cols(DVec3::new(m[0], m[1], m[2]), DVec3::new(m[4], m[5], m[6]), DVec3::new(m[8], m[9], m[10]));
        let state = DeviceState {
            pose: Pose { position: DVec3::new(m[12], m[13], m[14]) * 1e-3, orientation: DQuat::from_mat3(&r).normalize() },
            twist: Twist { linear: DVec3::from_array(v) * 1e-3, angular: DVec3::from_array(w) },
            buttons: buttons.max(0) as u32,
        };
        s.state_out.publish(state);
    }
    if stop {
        HD_CALLBACK_DONE
    } else {
        HD_CALLBACK_CONTINUE
    }
}

pub struct OpenHapticsDevice {
    _lib: VendorLibrary,
    servo: Option<Box<Servo>>,
    hhd: c_uint,
    handle: c_ulong,
    state_in: SlotReader<DeviceState>,
    command_out: SlotWriter<Wrench>,
    stop_scheduler: Void,
    unschedule: Option<Unschedule>,
    disable: Option<WithHandle>,
    limits: DeviceLimits,
    closed: bool,
}

// Safety: the driver side only touches its own slot halves and calls scheduler functions that
// OpenHaptics allows from the application thread.
unsafe impl Send for OpenHapticsDevice {}

fn hd_error(get_error: Option<GetError>, error_string: Option<ErrorString>, call: &str) -> Option<DeviceError> {
    let info = unsafe { get_error?() };
    if info.error_code == 0 {
        return None;
    }
    let text = error_string.and_then(|f| unsafe { c_str(f(info.error_code)) }).unwrap_or_else(|| "no error string".into());
    Some(DeviceError::Device {
        device: "openhaptics".into(),
        message: format!("{call} failed: {text} (HD error 0x{:04x}, internal {})", info.error_code, info.internal_error_code),
    })
}

impl OpenHapticsDevice {
    pub fn open(config: &OpenHapticsConfig) -> Result<Self, DeviceError> {
        let lib = open_library("OpenHaptics libHD", config.library.as_ref(), LIBRARY_ENV, CANDIDATES)?;
        // Safety: documented C signatures of the HD API.
        let (init, schedule, start, stop, begin, end, get_doublev, set_doublev) = unsafe {
            (
                lib.required::<InitDevice>("hdInitDevice")?,
                lib.required::<Schedule>("hdScheduleAsynchronous")?,
                lib.required::<Void>("hdStartScheduler")?,
                lib.required::<Void>("hdStopScheduler")?,
                lib.required::<WithHandle>("hdBeginFrame")?,
                lib.required::<WithHandle>("hdEndFrame")?,
                lib.required::<GetDoublev>("hdGetDoublev")?,
                lib.required::<SetDoublev>("hdSetDoublev")?,
            )
        };
        let (get_integerv, enable, unschedule, disable, get_error, error_string) = unsafe {
            (
                lib.optional::<GetIntegerv>("hdGetIntegerv"),
                lib.optional::<Enable>("hdEnable"),
                lib.optional::<Unschedule>("hdUnschedule"),
                lib.optional::<WithHandle>("hdDisableDevice"),
                lib.optional::<GetError>("hdGetError"),
                lib.optional::<ErrorString>("hdGetErrorString"),
            )
        };
        // HD_DEFAULT_DEVICE is a null name.
        let hhd = unsafe { init(std::ptr::null()) };
        if hhd == HD_INVALID_HANDLE {
            return Err(hd_error(get_error, error_string, "hdInitDevice(HD_DEFAULT_DEVICE)")
                .unwrap_or_else(|| DeviceError::Device { device: "openhaptics".into(), message: "hdInitDevice returned HD_INVALID_HANDLE".into() }));
        }
        if let Some(enable) = enable {
            unsafe { enable(HD_FORCE_OUTPUT) };
        }
        let (state_out, state_in) = slot(DeviceState::default());
        let (command_out, command_in) = slot(Wrench::ZERO);
        let mut servo = Box::new(Servo { hhd, begin, end, get_doublev, set_doublev, get_integerv, state_out, command_in, stop: AtomicBool::new(false) });
        let data = servo.as_mut() as *mut Servo as *mut c_void;
        let handle = unsafe { schedule(servo_callback, data, HD_MAX_SCHEDULER_PRIORITY) };
        unsafe { start() };
        if let Some(e) = hd_error(get_error, error_string, "hdStartScheduler") {
            unsafe { stop() };
            if let Some(u) = unschedule {
                unsafe { u(handle) };
            }
            if let Some(d) = disable {
                unsafe { d(hhd) };
            }
            return Err(e);
        }
        Ok(Self { _lib: lib, servo: Some(servo), hhd, handle, state_in, command_out, stop_scheduler: stop, unschedule, disable, limits: config.limits, closed: false })
    }
}

impl Device for OpenHapticsDevice {
    fn name(&self) -> &str {
        "openhaptics"
    }

    fn limits(&self) -> DeviceLimits {
        self.limits
    }

    fn read(&mut self, _now: f64) -> Result<DeviceState, DeviceError> {
        let (seq, s) = self.state_in.read();
        if seq == 0 {
            return Err(DeviceError::NoData { device: "openhaptics".into(), message: "the servo loop has not run yet".into() });
        }
        Ok(s)
    }

    fn write(&mut self, w: &Wrench) -> Result<(), DeviceError> {
        if !self.closed {
            self.command_out.publish(if w.is_finite() { *w } else { Wrench::ZERO });
        }
        Ok(())
    }

    fn close(&mut self) -> Result<(), DeviceError> {
        if self.closed {
            return Ok(());
        }
        self.command_out.publish(Wrench::ZERO);
        if let Some(s) = &self.servo {
            // The callback sends zero on its next tick and reports DONE.
            s.stop.store(true, Ordering::Release);
        }
        std::thread::sleep(std::time::Duration::from_millis(3));
        unsafe { (self.stop_scheduler)() };
        if let Some(u) = self.unschedule {
            unsafe { u(self.handle) };
        }
        if let Some(d) = self.disable {
            unsafe { d(self.hhd) };
        }
        // The scheduler is stopped: nothing calls back into the servo data any more.
        self.servo = None;
        self.closed = true;
        Ok(())
    }
}

impl Drop for OpenHapticsDevice {
    fn drop(&mut self) {
        let _ = Device::close(self);
    }
}
