//! A private `XDG_RUNTIME_DIR` where the session has none, so that the Vulkan driver's probe for a
//! Wayland display does not print `error: XDG_RUNTIME_DIR is invalid or not set in the environment.`
//! (docs/reliability.md, "Clean output").
//!
//! Mesa's device-select layer (installed with `mesa-vulkan-drivers`) asks the Wayland display which GPU
//! is the default whenever an instance enumerates its adapters: `tactus demo`, `render`, `devices`,
//! `--backend gpu`. libwayland looks for the display socket in `$XDG_RUNTIME_DIR` and prints that line
//! when the variable is unset or not an absolute path, which is the case on a headless machine, in a
//! container or over `ssh` without a login session. There is no display to find then: the line is noise.
//!
//! [`ensure`] (first thing in `main`, before any thread) sets `XDG_RUNTIME_DIR` to
//! `$TMPDIR/tactus-runtime-UID` (created mode 0700, as the XDG base directory spec asks of a runtime dir;
//! an existing one is used only if it is a real directory of this user with mode 0700) when the variable
//! is unset or relative **and** `WAYLAND_DISPLAY` is unset. With `WAYLAND_DISPLAY` set the user asked for
//! a Wayland display, and the message is then a real error: it is left alone, as is every other message.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// The name of the private runtime dir under the temporary folder, for user `uid`.
fn dir_name(uid: u32) -> String {
    format!("tactus-runtime-{uid}")
}

/// Whether libwayland accepts `XDG_RUNTIME_DIR = value` (it refuses unset and relative paths).
fn usable(value: Option<&OsStr>) -> bool {
    value.is_some_and(|v| Path::new(v).is_absolute())
}

/// The runtime dir to set, or None to leave the environment as it is: `xdg`, `wayland` the values of
/// `XDG_RUNTIME_DIR` and `WAYLAND_DISPLAY`, `tmp` the temporary folder. Creates the dir when missing.
pub fn private_dir(xdg: Option<&OsStr>, wayland: Option<&OsStr>, tmp: &Path) -> Option<PathBuf> {
    // A relative TMPDIR would give a dir libwayland refuses as well.
    if usable(xdg) || wayland.is_some() || !tmp.is_absolute() {
        return None;
    }
    private_dir_in(tmp)
}

#[cfg(unix)]
fn private_dir_in(tmp: &Path) -> Option<PathBuf> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    // This process's user: the owner of the directories it creates (no libc call needed).
    let uid = std::fs::metadata("/proc/self").ok()?.uid();
    let dir = tmp.join(dir_name(uid));
    match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(_) => return None,
    }
    // Never one another user made or could write to (a socket planted there would be connected to).
    let meta = std::fs::symlink_metadata(&dir).ok()?;
    let private = meta.is_dir() && meta.uid() == uid && meta.permissions().mode() & 0o777 == 0o700;
    private.then_some(dir)
}

#[cfg(not(unix))]
fn private_dir_in(_tmp: &Path) -> Option<PathBuf> {
    None
}

/// Sets a private `XDG_RUNTIME_DIR` where [`private_dir`] gives one. Call before any thread is started
/// (it changes the process environment, which the child processes inherit as well).
pub fn ensure() {
    let xdg = std::env::var_os("XDG_RUNTIME_DIR");
    let wayland = std::env::var_os("WAYLAND_DISPLAY");
    if let Some(dir) = private_dir(xdg.as_deref(), wayland.as_deref(), &std::env::temp_dir()) {
        std::env::set_var("XDG_RUNTIME_DIR", dir);
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("tactus-runtime-test-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn unset_or_relative_without_wayland_gets_a_private_dir() {
        let t = tmp("unset");
        for xdg in [None, Some(OsStr::new("")), Some(OsStr::new("run/user"))] {
            let dir = private_dir(xdg, None, &t).expect("a private dir");
            assert!(dir.starts_with(&t) && dir.is_absolute(), "{dir:?}");
            let meta = std::fs::metadata(&dir).unwrap();
            assert!(meta.is_dir() && meta.permissions().mode() & 0o777 == 0o700, "{:o}", meta.permissions().mode());
            // The same dir again (it exists now).
            assert_eq!(private_dir(xdg, None, &t), Some(dir));
        }
        let _ = std::fs::remove_dir_all(&t);
    }

    #[test]
    fn a_set_runtime_dir_or_a_wayland_display_is_left_alone() {
        let t = tmp("set");
        assert_eq!(private_dir(Some(OsStr::new("/run/user/1000")), None, &t), None);
        // WAYLAND_DISPLAY set: the user wants Wayland, and a missing runtime dir is a real error to see.
        assert_eq!(private_dir(None, Some(OsStr::new("wayland-0")), &t), None);
        assert_eq!(private_dir(None, None, Path::new("relative/tmp")), None);
        assert_eq!(std::fs::read_dir(&t).unwrap().count(), 0, "nothing created");
        let _ = std::fs::remove_dir_all(&t);
    }

    #[test]
    fn a_dir_others_can_write_to_is_refused() {
        let t = tmp("open");
        let uid = std::os::unix::fs::MetadataExt::uid(&std::fs::metadata("/proc/self").unwrap());
        let open = t.join(dir_name(uid));
        std::fs::create_dir(&open).unwrap();
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
        assert_eq!(private_dir(None, None, &t), None);
        // A symbolic link in its place is refused too (it could point anywhere).
        std::fs::remove_dir(&open).unwrap();
        let target = t.join("elsewhere");
        std::fs::create_dir(&target).unwrap();
        std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o700)).unwrap();
        std::os::unix::fs::symlink(&target, &open).unwrap();
        assert_eq!(private_dir(None, None, &t), None);
        let _ = std::fs::remove_dir_all(&t);
    }
}
