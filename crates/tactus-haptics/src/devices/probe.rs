//! Whether each kind of device can be opened here, for `tactus devices` ([`super::list`]). For a
//! vendor SDK: the library found (or every path tried with the loader's message), a missing
//! dependency, a missing symbol, a library that cannot be read (no permission). Nothing is opened
//! that moves or powers a device: libraries are loaded and their symbols checked; only
//! dhdGetDeviceCount (a USB enumeration) is called.

use std::os::raw::c_int;
use std::path::PathBuf;

use crate::vendors::dlopen::{try_open, Cause, LoadFailure, VendorLibrary};
use crate::vendors::{dhd, openhaptics, virtuose};

/// Libraries to probe instead of the usual search (None: the environment variable, then the
/// candidates, as when a device is opened).
#[derive(Clone, Debug, Default)]
pub struct ProbePaths {
    pub dhd: Option<PathBuf>,
    pub openhaptics: Option<PathBuf>,
    pub virtuose: Option<PathBuf>,
    pub tirpc: Option<PathBuf>,
}

/// Whether a kind of device can be opened here.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Readiness {
    /// Whether `--device` with it can work here (for a vendor: the library and its symbols are there).
    pub ready: bool,
    /// What was found, or why not, line by line.
    pub details: Vec<String>,
}

/// A kind that needs nothing outside tactus.
pub(super) fn built_in(note: &str) -> Readiness {
    Readiness { ready: true, details: vec![note.to_string()] }
}

/// The symbols each driver cannot do without.
pub const DHD_REQUIRED: &[&str] = &["dhdGetPositionAndOrientationFrame", "dhdSetForceAndTorque", "dhdOpen"];
pub const HD_REQUIRED: &[&str] = &["hdInitDevice", "hdScheduleAsynchronous", "hdStartScheduler", "hdStopScheduler", "hdBeginFrame", "hdEndFrame", "hdGetDoublev", "hdSetDoublev"];
pub const VIRTUOSE_REQUIRED: &[&str] = &["virtOpen", "virtSetCommandType", "virtSetTimeStep", "virtGetPosition", "virtSetForce", "virtClose"];

/// Lines for a library that did not load: each path tried with dlerror's text, the dependency or
/// symbol it lacks, the environment variable and LD_LIBRARY_PATH.
fn failure_lines(f: &LoadFailure) -> Vec<String> {
    let mut d = vec![format!("not loaded: {}", f.summary())];
    for a in &f.attempts {
        let why = match a.cause() {
            Cause::NotFound => String::new(),
            Cause::MissingDependency(dep) => format!("  [missing dependency: {dep}]"),
            Cause::UnresolvedSymbol(s) => format!("  [unresolved symbol: {s}]"),
            Cause::NoPermission(file) => format!("  [no permission to read {file}]"),
            Cause::Other => "  [found, but does not load]".into(),
        };
        d.push(format!("tried {}{why}", a.line()));
    }
    d.push(match &f.env_value {
        Some(v) => format!("${}={v}", f.env_var),
        None => format!("${} not set", f.env_var),
    });
    d.push(match &f.ld_library_path {
        Some(v) => format!("LD_LIBRARY_PATH={v}"),
        None => "LD_LIBRARY_PATH not set".into(),
    });
    d
}

/// Lines for a library that loaded: where from, and the required symbols it lacks.
fn loaded_lines(lib: &VendorLibrary, required: &[&str]) -> (bool, Vec<String>) {
    let mut d = vec![format!("library: {}", lib.path)];
    let missing = lib.missing(required);
    if !missing.is_empty() {
        d.push(format!("missing symbols: {} (wrong or too old SDK version?)", missing.join(", ")));
    }
    (missing.is_empty(), d)
}

pub(super) fn dhd(paths: &ProbePaths) -> Readiness {
    let path = paths.dhd.as_ref();
    let mut p = Readiness::default();
    match try_open("Force Dimension libdrd / libdhd", path, dhd::LIBRARY_ENV, dhd::CANDIDATES) {
        Err(f) => p.details = failure_lines(&f),
        Ok(lib) => {
            let (ok, mut d) = loaded_lines(&lib, DHD_REQUIRED);
            d.push(if lib.has("drdIsInitialized") { "calibration check: drdIsInitialized (libdrd); dhd:calibrate available".into() } else { "calibration check: dhdGetStatus only (libdhd); dhd:calibrate needs libdrd".into() });
            // Safety: `int dhdGetDeviceCount()` of dhdc.h; it enumerates, it does not open.
            if let Some(count) = unsafe { lib.optional::<unsafe extern "C" fn() -> c_int>("dhdGetDeviceCount") } {
                let n = unsafe { count() };
                d.push(if n >= 0 { format!("devices connected: {n}") } else { "dhdGetDeviceCount failed".into() });
            }
            p.ready = ok;
            p.details = d;
        }
    }
    p
}

pub(super) fn openhaptics(paths: &ProbePaths) -> Readiness {
    let path = paths.openhaptics.as_ref();
    let mut p = Readiness::default();
    match try_open("OpenHaptics libHD", path, openhaptics::LIBRARY_ENV, openhaptics::CANDIDATES) {
        Err(f) => p.details = failure_lines(&f),
        Ok(lib) => {
            let (ok, mut d) = loaded_lines(&lib, HD_REQUIRED);
            d.push("the device itself is opened (hdInitDevice) only by a run".into());
            p.ready = ok;
            p.details = d;
        }
    }
    p
}

pub(super) fn virtuose(paths: &ProbePaths) -> Readiness {
    let (path, tirpc) = (paths.virtuose.as_ref(), paths.tirpc.as_ref());
    let mut p = Readiness::default();
    let (lib, tirpc_status) = virtuose::open_api(path, tirpc);
    let tirpc_line = format!("dependency libtirpc.so.3: {}", tirpc_status.as_ref().map_or_else(|e| e.clone(), |p| format!("loaded from {p}")));
    match lib {
        Ok(lib) => {
            let (ok, mut d) = loaded_lines(&lib, VIRTUOSE_REQUIRED);
            d.push(tirpc_line);
            d.push("the controller is contacted (virtOpen) only by a run".into());
            p.ready = ok;
            p.details = d;
        }
        Err(_) => {
            // The same search again, for the per-path details (libtirpc is loaded by now if it can be).
            let f = try_open("Haption VirtuoseAPI", path, virtuose::LIBRARY_ENV, virtuose::CANDIDATES).err();
            p.details = match f {
                Some(f) => failure_lines(&f),
                None => vec!["loads on the second try".into()],
            };
            p.details.push(tirpc_line);
        }
    }
    p
}

