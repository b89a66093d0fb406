//! The vendor drivers against small fake shared libraries built here with the C compiler
//! (tests/fakes/*.c): units, frames, signs, device IDs, error paths. Skipped, with a message, only when
//! no C compiler exists.

use glam::{DMat3, DQuat, DVec3};
use std::ffi::CString;
use std::os::raw::{c_char, c_int};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use tactus_haptics::vendors::dhd::{DhdConfig, DhdDevice};
use tactus_haptics::vendors::openhaptics::{OpenHapticsConfig, OpenHapticsDevice};
use tactus_haptics::vendors::virtuose::{VirtuoseConfig, VirtuoseDevice, COMMAND_TYPE_IMPEDANCE};
use tactus_haptics::{Device, DeviceError, Wrench};

fn compiler() -> Option<String> {
    for cc in [std::env::var("CC").unwrap_or_default().as_str(), "cc", "gcc", "clang"] {
        if !cc.is_empty() && Command::new(cc).arg("--version").output().is_ok_and(|o| o.status.success()) {
            return Some(cc.to_string());
        }
    }
    None
}

/// Builds tests/fakes/`name`.c into a shared library in a fresh temp dir; None (after saying so) when
/// there is no C compiler.
fn build_fake(name: &str, tag: &str, defines: &[&str]) -> Option<PathBuf> {
    let Some(cc) = compiler() else {
        eprintln!("SKIPPED: no C compiler (cc, gcc, clang) found to build the fake {name} library");
        return None;
    };
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fakes").join(format!("{name}.c"));
    let dir = std::env::temp_dir().join(format!("tactus-fake-{name}-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join(format!("lib{name}.so"));
    let mut cmd = Command::new(&cc);
    cmd.args(["-shared", "-fPIC", "-O1", "-Wall", "-o"]).arg(&out).arg(&src).arg("-pthread");
    for d in defines {
        cmd.arg(format!("-D{d}"));
    }
    let o = cmd.output().expect("run the C compiler");
    assert!(o.status.success(), "{cc} failed on {}:\n{}", src.display(), String::from_utf8_lossy(&o.stderr));
    Some(out)
}

/// The fake's test hooks, through the same (already loaded) library.
struct Hooks(libloading::Library);

impl Hooks {
    fn new(path: &Path) -> Self {
        Hooks(unsafe { libloading::Library::new(path) }.unwrap())
    }
    fn get<T: Copy>(&self, name: &str) -> T {
        unsafe { *self.0.get::<T>(name.as_bytes()).unwrap_or_else(|e| panic!("hook {name}: {e}")) }
    }
    fn count(&self, what: &str) -> c_int {
        let f: unsafe extern "C" fn(*const c_char) -> c_int = self.get("fake_count");
        let w = CString::new(what).unwrap();
        unsafe { f(w.as_ptr()) }
    }
}

fn close(a: DVec3, b: DVec3) -> bool {
    (a - b).length() < 1e-6
}

#[test]
fn dhd_units_frames_signs_and_ids() {
    let Some(lib) = build_fake("fake_dhd", "ok", &[]) else { return };
    let mut dev = DhdDevice::open(&DhdConfig { library: Some(lib.clone()), ..Default::default() }).unwrap();
    let hooks = Hooks::new(&lib);
    assert_eq!(hooks.count("open"), 1);
    assert_eq!(hooks.count("enabled"), 1, "forces enabled at open");
    // DHD frame: x towards the user, y right, z up. A 90° turn about DHD z (up).
    let r = DMat3::from_rotation_z(std::f64::consts::FRAC_PI_2);
    let rows: Vec<f64> = (0..3).flat_map(|i| (0..3).map(move |j| r.col(j)[i])).collect();
    let set: unsafe extern "C" fn(*const f64, *const f64, *const f64, *const f64, c_int) = hooks.get("fake_set_state");
    let (p, v, w) = ([0.01, 0.02, 0.03], [0.1, 0.2, 0.3], [1.0, 2.0, 3.0]);
    unsafe { set(p.as_ptr(), rows.as_ptr(), v.as_ptr(), w.as_ptr(), 0b10) };
    let s = dev.read(0.0).unwrap();
    // tactus: x right (= DHD y), y up (= DHD z), z towards the user (= DHD x).
    assert!(close(s.pose.position, DVec3::new(0.02, 0.03, 0.01)), "{}", s.pose.position);
    assert!(close(s.twist.linear, DVec3::new(0.2, 0.3, 0.1)));
    assert!(close(s.twist.angular, DVec3::new(2.0, 3.0, 1.0)));
    assert!(s.pose.orientation.dot(DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2)).abs() > 1.0 - 1e-9, "up-axis turn becomes a turn about y");
    assert_eq!(s.buttons, 0b10);
    // A force up and to the right, a torque about tactus z: N and N·m, axes back to DHD.
    dev.write(&Wrench { force: DVec3::new(1.0, 2.0, 3.0), torque: DVec3::new(0.0, 0.0, 0.25) }).unwrap();
    let mut got = [0f64; 6];
    let last: unsafe extern "C" fn(*mut f64) = hooks.get("fake_last_wrench");
    unsafe { last(got.as_mut_ptr()) };
    assert_eq!(got, [3.0, 1.0, 2.0, 0.25, 0.0, 0.0]);
    // Errors carry the vendor's message.
    let fail: unsafe extern "C" fn(c_int) = hooks.get("fake_fail_reads");
    unsafe { fail(1) };
    let e = dev.read(0.0).unwrap_err().to_string();
    assert!(e.contains("dhdGetPositionAndOrientationFrame") && e.contains("device unplugged"), "{e}");
    dev.close().unwrap();
    unsafe { last(got.as_mut_ptr()) };
    assert_eq!(got, [0.0; 6], "closing leaves zero wrench");
    assert_eq!(hooks.count("close"), 1);
    assert_eq!(hooks.count("ids_ok"), 1, "every call passes device ID -1");
}

#[test]
fn dhd_missing_library_and_symbol_are_named() {
    let e = DhdDevice::open(&DhdConfig { library: Some("/nonexistent/libdhd.so".into()), ..Default::default() }).err().unwrap();
    let msg = e.to_string();
    assert!(matches!(e, DeviceError::Library { symbol: None, .. }));
    assert!(msg.contains("libdhd") && msg.contains("/nonexistent/libdhd.so"), "{msg}");
    let Some(lib) = build_fake("fake_dhd", "nosym", &["OMIT_SET_FORCE"]) else { return };
    let e = DhdDevice::open(&DhdConfig { library: Some(lib.clone()), ..Default::default() }).err().unwrap();
    let msg = e.to_string();
    assert!(msg.contains("dhdSetForceAndTorque") && msg.contains(&lib.display().to_string()), "{msg}");
}

#[test]
fn openhaptics_units_frames_and_frames_bracketing() {
    let Some(lib) = build_fake("fake_hd", "ok", &[]) else { return };
    let mut dev = OpenHapticsDevice::open(&OpenHapticsConfig { library: Some(lib.clone()), ..Default::default() }).unwrap();
    let hooks = Hooks::new(&lib);
    assert_eq!(hooks.count("null_name"), 1, "HD_DEFAULT_DEVICE");
    assert_eq!(hooks.count("enabled"), 1, "HD_FORCE_OUTPUT");
    // Column-major 4×4: a 30° turn about y, translation (10, 20, 30) mm.
    let r = DMat3::from_rotation_y(30f64.to_radians());
    let mut m = [0f64; 16];
    for c in 0..3 {
        for i in 0..3 {
            m[4 * c + i] = r.col(c)[i];
        }
    }
    m[12..16].copy_from_slice(&[10.0, 20.0, 30.0, 1.0]);
    let set: unsafe extern "C" fn(*const f64, *const f64, *const f64, c_int) = hooks.get("fake_set_state");
    let (v, w) = ([100.0, 0.0, -50.0], [0.0, 1.5, 0.0]);
    unsafe { set(m.as_ptr(), v.as_ptr(), w.as_ptr(), 1) };
    let t0 = Instant::now();
    let s = loop {
        if let Ok(s) = dev.read(0.0) {
            if s.pose.position.x > 0.0 {
                break s;
            }
        }
        assert!(t0.elapsed() < Duration::from_secs(5), "the fake servo loop never ran");
        std::thread::sleep(Duration::from_millis(1));
    };
    assert!(close(s.pose.position, DVec3::new(0.01, 0.02, 0.03)), "mm -> m: {}", s.pose.position);
    assert!(close(s.twist.linear, DVec3::new(0.1, 0.0, -0.05)), "mm/s -> m/s");
    assert!(close(s.twist.angular, DVec3::new(0.0, 1.5, 0.0)));
    assert!(s.pose.orientation.dot(DQuat::from_rotation_y(30f64.to_radians())).abs() > 1.0 - 1e-9);
    assert_eq!(s.buttons, 1);
    dev.write(&Wrench { force: DVec3::new(1.0, -2.0, 0.5), torque: DVec3::new(0.01, 0.0, -0.02) }).unwrap();
    let last: unsafe extern "C" fn(*mut f64) = hooks.get("fake_last_wrench");
    let mut got = [0f64; 6];
    let t0 = Instant::now();
    while got[0] != 1.0 {
        assert!(t0.elapsed() < Duration::from_secs(5));
        std::thread::sleep(Duration::from_millis(1));
        unsafe { last(got.as_mut_ptr()) };
    }
    assert_eq!(&got[..3], &[1.0, -2.0, 0.5], "N, same axes");
    assert!((got[3] - 10.0).abs() < 1e-9 && got[4] == 0.0 && (got[5] + 20.0).abs() < 1e-9, "N·m -> mN·m: {got:?}");
    dev.close().unwrap();
    unsafe { last(got.as_mut_ptr()) };
    assert_eq!(got, [0.0; 6], "closing leaves zero wrench");
    assert_eq!(hooks.count("stopped"), 1);
    assert_eq!(hooks.count("done"), 1, "the callback ended with HD_CALLBACK_DONE");
    assert!(hooks.count("frames") > 0);
    assert_eq!(hooks.count("outside_frame"), 0, "every get/set inside hdBeginFrame/hdEndFrame");
}

#[test]
fn virtuose_units_frames_and_setup() {
    let Some(lib) = build_fake("fake_virtuose", "ok", &[]) else { return };
    let cfg = VirtuoseConfig { library: Some(lib.clone()), address: "10.0.0.9#5000".into(), time_step: 0.002, ..Default::default() };
    let mut dev = VirtuoseDevice::open(&cfg).unwrap();
    let hooks = Hooks::new(&lib);
    assert_eq!(hooks.count("command_type"), COMMAND_TYPE_IMPEDANCE);
    assert_eq!(hooks.count("power"), 1);
    let ts: unsafe extern "C" fn() -> f32 = hooks.get("fake_time_step");
    assert_eq!(unsafe { ts() }, 0.002);
    let addr: unsafe extern "C" fn() -> *const c_char = hooks.get("fake_address");
    assert_eq!(unsafe { std::ffi::CStr::from_ptr(addr()) }.to_str().unwrap(), "10.0.0.9#5000");
    // Vendor frame x towards the user, y right, z up; quaternion x, y, z, w: 90° about vendor z.
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let p = [0.1f32, 0.2, 0.3, 0.0, 0.0, h, h];
    let sp = [1.0f32, 0.0, 0.0, 0.0, 0.0, 2.0];
    let set: unsafe extern "C" fn(*const f32, *const f32, c_int) = hooks.get("fake_set_state");
    unsafe { set(p.as_ptr(), sp.as_ptr(), 0b1) };
    let s = dev.read(0.0).unwrap();
    assert!(close(s.pose.position, DVec3::new(0.2, 0.3, 0.1)), "{}", s.pose.position);
    assert!(s.pose.orientation.dot(DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2)).abs() > 1.0 - 1e-6);
    assert!(close(s.twist.linear, DVec3::new(0.0, 0.0, 1.0)));
    assert!(close(s.twist.angular, DVec3::new(0.0, 2.0, 0.0)));
    assert_eq!(s.buttons, 1);
    dev.write(&Wrench { force: DVec3::new(1.0, 2.0, 3.0), torque: DVec3::new(0.5, 0.0, 0.0) }).unwrap();
    let last: unsafe extern "C" fn(*mut f32) = hooks.get("fake_last_wrench");
    let mut got = [0f32; 6];
    unsafe { last(got.as_mut_ptr()) };
    assert_eq!(got, [3.0, 1.0, 2.0, 0.0, 0.5, 0.0]);
    dev.close().unwrap();
    unsafe { last(got.as_mut_ptr()) };
    assert_eq!(got, [0.0; 6]);
    assert_eq!(hooks.count("close"), 1);
    assert_eq!(hooks.count("power"), 0, "powered off at close");
    // A controller that is not there: the vendor's message.
    let Some(lib2) = build_fake("fake_virtuose", "noctl", &[]) else { return };
    let hooks2 = Hooks::new(&lib2);
    let ok: unsafe extern "C" fn(c_int) = hooks2.get("fake_set_open_ok");
    unsafe { ok(0) };
    let e = VirtuoseDevice::open(&VirtuoseConfig { library: Some(lib2), ..Default::default() }).err().unwrap().to_string();
    assert!(e.contains("virtOpen") && e.contains("controller not found"), "{e}");
}
