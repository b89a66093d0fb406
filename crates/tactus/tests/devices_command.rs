//! `tactus devices`: each device kind, and for each vendor SDK the library it found (a fake libdhd built
//! from crates/tactus-haptics/tests/fakes, named by $TACTUS_DHD_LIBRARY) or every path it tried with
//! the loader's message, and LD_LIBRARY_PATH.

mod common;
use common::{summary, tactus, temp_dir, write, BALL};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The fake libdhd of crates/tactus-haptics/tests/fakes, built into `dir`; None without a C compiler.
fn fake_dhd(dir: &Path) -> Option<PathBuf> {
    let Some(cc) = ["cc", "gcc", "clang"].into_iter().find(|c| Command::new(c).arg("--version").output().is_ok_and(|o| o.status.success())) else {
        eprintln!("SKIPPED: no C compiler to build the fake libdhd");
        return None;
    };
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tactus-haptics/tests/fakes/fake_dhd.c");
    let lib = dir.join("libfake_dhd.so");
    let o = Command::new(cc).args(["-shared", "-fPIC", "-o"]).arg(&lib).arg(&src).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    Some(lib)
}

#[test]
fn devices_lists_what_loads_and_why_the_rest_does_not() {
    let dir = temp_dir("devices");
    let Some(lib) = fake_dhd(&dir) else { return };
    let st = tactus()
        .arg("devices")
        .env("TACTUS_DHD_LIBRARY", &lib)
        .env("TACTUS_OPENHAPTICS_LIBRARY", "/nonexistent/libHD.so.3.4.0")
        .env("TACTUS_VIRTUOSE_LIBRARY", "/nonexistent/libVirtuoseAPI.so")
        .env("LD_LIBRARY_PATH", "/tmp/tactus-devices-test-path")
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let out = String::from_utf8_lossy(&st.stdout);
    let line = |spec: &str| out.lines().find(|l| l.starts_with(spec)).unwrap_or_else(|| panic!("no {spec} row:\n{out}")).to_string();
    assert!(line("sim").contains("ready") && line("udp:").contains("ready"), "{out}");
    // The GPU section follows, with an adapter or the reason there is none.
    let gpu = out.split_once("GPU adapters for --backend gpu").unwrap_or_else(|| panic!("no GPU section:\n{out}")).1;
    assert!(gpu.lines().nth(1).is_some_and(|l| l.starts_with("  ") && l.len() > 4), "{out}");
    assert!(line("dhd").contains("ready"), "{out}");
    assert!(out.contains(&format!("library: {}", lib.display())) && out.contains("devices connected: 2"), "{out}");
    assert!(line("openhaptics").contains("missing") && line("virtuose").contains("missing"), "{out}");
    // Every path tried, with dlerror's text, and the environment.
    assert!(out.contains("tried /nonexistent/libHD.so.3.4.0: cannot open shared object file"), "{out}");
    assert!(out.contains("tried libHD.so.3.0:"), "the usual names too: {out}");
    assert!(out.contains("$TACTUS_OPENHAPTICS_LIBRARY=/nonexistent/libHD.so.3.4.0"), "{out}");
    assert!(out.contains("LD_LIBRARY_PATH=/tmp/tactus-devices-test-path"), "{out}");
    assert!(out.contains("dependency libtirpc.so.3:"), "{out}");
}

/// `tactus run --device dhd:1` on the fake: the second device is opened by index, what the driver found
/// is said at start, and its limits (no active wrist: torque 0) are those the run used.
#[test]
fn run_with_a_chosen_dhd_device_says_what_it_opened() {
    let dir = temp_dir("devices-run");
    let Some(lib) = fake_dhd(&dir) else { return };
    let scene = write(&dir, "ball.toml", BALL);
    let out = dir.join("out");
    let st = tactus()
        .args(["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--duration", "0.2", "--device", "dhd:1"])
        .env("TACTUS_DHD_LIBRARY", &lib)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success(), "{err}");
    assert!(err.contains("omega.7 (system type 35, ID 1) opened with dhdOpenID(1)"), "{err}");
    assert!(err.contains("torque cannot be rendered, torque limit 0 N·m") && err.contains("calibrated (the RESET flag of dhdGetStatus)"), "{err}");
    let h = &summary(&out)["haptics"];
    assert_eq!(h["device"], "dhd", "{h}");
    assert_eq!((h["limits"]["max_force"].as_f64(), h["limits"]["max_torque"].as_f64()), (Some(12.0), Some(0.0)), "{h}");
    assert_eq!(h["max_torque_sent_nm"].as_f64(), Some(0.0), "{h}");
    // A bad spec: the error names it and what is allowed.
    let st = tactus().args(["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--device", "dhd:serial=abc"]).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains("dhd:serial=abc") && err.contains("dhd:serial=N"), "{err}");
}
