//! A user's terminal stays clean on a machine without a desktop session (docs/reliability.md, "Clean
//! output"): the Vulkan driver's Wayland probe (Mesa's device-select layer, run whenever the adapters
//! are enumerated) prints nothing when `XDG_RUNTIME_DIR` is unset, because `tactus` gives itself a
//! private one (`src/runtime_dir.rs`), and the adapters found are the same. With `WAYLAND_DISPLAY` set
//! the user asked for Wayland, and the driver's message is a real error: it is not hidden.
#![cfg(unix)]

mod common;
use common::{tactus, temp_dir};
use std::os::unix::fs::{MetadataExt, PermissionsExt};

/// `tactus devices` (which lists the GPU adapters) with `XDG_RUNTIME_DIR` and `WAYLAND_DISPLAY` as
/// given (None: unset), temporary files in `tmp`: (stdout, stderr).
fn devices(xdg: Option<&std::path::Path>, wayland: Option<&str>, tmp: &std::path::Path) -> (String, String) {
    let mut cmd = tactus();
    cmd.arg("devices").env_remove("XDG_RUNTIME_DIR").env_remove("WAYLAND_DISPLAY").env("TMPDIR", tmp);
    if let Some(x) = xdg {
        cmd.env("XDG_RUNTIME_DIR", x);
    }
    if let Some(w) = wayland {
        cmd.env("WAYLAND_DISPLAY", w);
    }
    let r = cmd.output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    (String::from_utf8_lossy(&r.stdout).into_owned(), String::from_utf8_lossy(&r.stderr).into_owned())
}

/// The GPU adapter section of `tactus devices`.
fn adapters(stdout: &str) -> &str {
    let at = stdout.find("GPU adapters").expect("the adapter section");
    &stdout[at..]
}

#[test]
fn no_runtime_dir_no_wayland_probe_noise_and_the_same_adapters() {
    let tmp = temp_dir("clean-output");
    let (out, err) = devices(None, None, &tmp);
    assert!(!err.contains("XDG_RUNTIME_DIR"), "the Wayland probe's message reached the user:\n{err}");
    // The private runtime dir it used: this user's, mode 0700, under TMPDIR.
    let uid = std::fs::metadata("/proc/self").unwrap().uid();
    let dir = tmp.join(format!("tactus-runtime-{uid}"));
    let meta = std::fs::metadata(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    assert!(meta.is_dir() && meta.uid() == uid && meta.permissions().mode() & 0o777 == 0o700);
    // A runtime dir of the user's own: the same adapters either way.
    let own = tmp.join("own");
    std::fs::create_dir(&own).unwrap();
    let (out_own, err_own) = devices(Some(&own), None, &tmp);
    assert!(!err_own.contains("XDG_RUNTIME_DIR"), "{err_own}");
    assert_eq!(adapters(&out), adapters(&out_own));
    println!("{}", adapters(&out));
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn with_a_wayland_display_asked_for_the_error_is_not_hidden() {
    let tmp = temp_dir("clean-output-wayland");
    let (_, err) = devices(None, Some("wayland-tactus-test"), &tmp);
    let uid = std::fs::metadata("/proc/self").unwrap().uid();
    assert!(!tmp.join(format!("tactus-runtime-{uid}")).exists(), "no private dir when Wayland is asked for");
    // Only Mesa's device-select layer (mesa-vulkan-drivers) probes the display at all.
    let layer = std::path::Path::new("/usr/share/vulkan/implicit_layer.d/VkLayer_MESA_device_select.json");
    if layer.exists() && !tactus_gpu::adapters().is_empty() {
        assert!(err.contains("XDG_RUNTIME_DIR is invalid or not set"), "libwayland's error should reach the user:\n{err}");
    } else {
        println!("no Mesa device-select layer here: nothing probes the display, nothing to see");
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
