//! Loading a vendor library at run time and looking its symbols up, with errors that say what was
//! searched, what the dynamic loader said (dlerror) and LD_LIBRARY_PATH.
//!
//! Every library is opened with `RTLD_NOW`: a symbol the library needs and nothing provides (the
//! `xdr_*` functions libVirtuoseAPI takes from libtirpc without declaring it, for one) makes the open
//! fail with a message that names the symbol, instead of killing the process with "symbol lookup
//! error" at the first call, as a lazy open would. A dependency that other libraries need to see
//! (libtirpc) is opened first with `RTLD_NOW | RTLD_GLOBAL` ([`preload_global`]).

use std::path::{Path, PathBuf};

use crate::device::DeviceError;

/// An open shared library.
pub struct VendorLibrary {
    // Declared before `deps`: dropped (closed) first, while what it resolved against is still open.
    lib: libloading::Library,
    /// What it is (`Force Dimension libdhd`), for messages.
    pub what: String,
    /// The path or name it was opened from.
    pub path: String,
    /// What was tried before it loaded, each with the loader's message.
    pub searched: Vec<String>,
    /// Libraries opened globally for it ([`preload_global`]); kept open as long as it is.
    deps: Vec<VendorLibrary>,
}

/// One candidate tried and why it did not load.
#[derive(Clone, Debug, PartialEq)]
pub struct Attempt {
    /// The path or name given to the loader.
    pub candidate: String,
    /// dlerror()'s text (or the Windows loader's).
    pub error: String,
}

impl Attempt {
    /// What the loader's message says went wrong, beyond "no such file".
    pub fn cause(&self) -> Cause {
        cause_of(&self.candidate, &self.error)
    }

    /// `CANDIDATE: MESSAGE`, or just the message when it starts with the candidate.
    pub fn line(&self) -> String {
        if self.error.starts_with(&self.candidate) {
            self.error.clone()
        } else {
            format!("{}: {}", self.candidate, self.error)
        }
    }
}

/// Why a library that may exist did not load, read from the loader's message.
#[derive(Clone, Debug, PartialEq)]
pub enum Cause {
    /// Not there (under that name or path).
    NotFound,
    /// Found, but a library it depends on is not: the dependency's name.
    MissingDependency(String),
    /// Found, but it uses a symbol that nothing loaded provides: the symbol.
    UnresolvedSymbol(String),
    /// Found, but the user may not read it (or a dependency of it): the file.
    NoPermission(String),
    /// Anything else (wrong architecture): the message says.
    Other,
}

/// Reads glibc's dlopen messages: `NAME: cannot open shared object file: ...` (NAME the candidate
/// itself, or a dependency when it differs from the candidate's file name) and `PATH: undefined symbol:
/// SYMBOL`.
pub fn cause_of(candidate: &str, error: &str) -> Cause {
    if let Some(i) = error.find("undefined symbol: ") {
        let sym = error[i + "undefined symbol: ".len()..].split(|c: char| c.is_whitespace() || c == ',' || c == '(').next().unwrap_or("");
        return Cause::UnresolvedSymbol(sym.to_string());
    }
    if let Some(name) = error.split(": cannot open shared object file: Permission denied").next().filter(|_| error.contains(": cannot open shared object file: Permission denied")) {
        return Cause::NoPermission(name.to_string());
    }
    if let Some(name) = error.split(": cannot open shared object file").next().filter(|_| error.contains(": cannot open shared object file")) {
        let file = |s: &str| Path::new(s).file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
        if name == candidate || file(name) == file(candidate) {
            return Cause::NotFound;
        }
        return Cause::MissingDependency(name.to_string());
    }
    if error.contains("No such file or directory") || error.contains("The specified module could not be found") {
        return Cause::NotFound;
    }
    Cause::Other
}

/// Why no candidate loaded: everything needed for a message and for `tactus devices`.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadFailure {
    pub what: String,
    pub attempts: Vec<Attempt>,
    /// The environment variable that names the library, and its value when set.
    pub env_var: String,
    pub env_value: Option<String>,
    /// LD_LIBRARY_PATH when set.
    pub ld_library_path: Option<String>,
}

impl LoadFailure {
    /// The attempt that says most: the first that found a file (a missing dependency, an unresolved
    /// symbol, a wrong architecture), else the last.
    pub fn main_attempt(&self) -> Option<&Attempt> {
        self.attempts.iter().find(|a| a.cause() != Cause::NotFound).or(self.attempts.last())
    }

    /// The searched-list of a [`DeviceError::Library`]: each candidate with the loader's message, the
    /// environment variable and LD_LIBRARY_PATH.
    pub fn searched(&self) -> Vec<String> {
        let mut s: Vec<String> = self.attempts.iter().map(Attempt::line).collect();
        match &self.env_value {
            Some(v) => s.push(format!("${}={v}", self.env_var)),
            None => s.push(format!("${} not set", self.env_var)),
        }
        match &self.ld_library_path {
            Some(v) => s.push(format!("LD_LIBRARY_PATH={v}")),
            None => s.push("LD_LIBRARY_PATH not set".into()),
        }
        s
    }

    /// One sentence: what went wrong with the most telling attempt.
    pub fn summary(&self) -> String {
        match self.main_attempt() {
            None => "nothing to try".into(),
            Some(a) => match a.cause() {
                Cause::NotFound => format!("not found (set ${} to the library's path, or add its folder to LD_LIBRARY_PATH)", self.env_var),
                Cause::MissingDependency(d) => format!("{} was found but needs {d}, which the loader cannot find ({})", a.candidate, a.error),
                Cause::UnresolvedSymbol(s) => {
                    let hint = if s.starts_with("xdr_") { " (an xdr_ symbol: install libtirpc, libtirpc.so.3)" } else { "" };
                    format!("{} was found but uses the symbol {s}, which no loaded library provides{hint} ({})", a.candidate, a.error)
                }
                Cause::NoPermission(f) => format!("{f} is there but may not be read by this user (give it read access, or run as a user who has it; {})", a.error),
                Cause::Other => a.error.clone(),
            },
        }
    }

    pub fn to_error(&self) -> DeviceError {
        DeviceError::Library { library: self.what.clone(), symbol: None, searched: self.searched(), message: self.summary() }
    }
}

/// The candidates in the order they are tried: `explicit` alone if given, else the environment variable's
/// value if set, then `candidates`, a `*` in a file name expanded by [`expand`].
pub fn candidate_list(explicit: Option<&PathBuf>, env_var: &str, candidates: &[&str]) -> Vec<String> {
    let mut tries: Vec<String> = Vec::new();
    if let Some(p) = explicit {
        tries.push(p.display().to_string());
    } else {
        if let Some(p) = std::env::var_os(env_var) {
            tries.push(PathBuf::from(p).display().to_string());
        }
        for c in candidates {
            for t in expand(c) {
                if !tries.contains(&t) {
                    tries.push(t);
                }
            }
        }
    }
    tries
}

/// The folders searched for a bare file-name pattern: LD_LIBRARY_PATH's, then the system's.
pub fn library_dirs() -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::env::var_os("LD_LIBRARY_PATH").map(|v| std::env::split_paths(&v).filter(|p| !p.as_os_str().is_empty()).collect()).unwrap_or_default();
    for d in ["/usr/local/lib", "/usr/lib", "/usr/lib64", "/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu"] {
        dirs.push(PathBuf::from(d));
    }
    dirs
}

/// A candidate with one `*` in its file name (`libdhd.so.3.*`: the SDK's versioned file, for which
/// the loader has no pattern) becomes the matching files, newest version first, in its folder or, for a
/// bare name, in [`library_dirs`]; a candidate without `*` is itself. Nothing matching: the pattern, so
/// that the loader's message says it was tried.
pub fn expand(candidate: &str) -> Vec<String> {
    let path = Path::new(candidate);
    let Some(file) = path.file_name().map(|f| f.to_string_lossy().into_owned()).filter(|f| f.contains('*')) else {
        return vec![candidate.to_string()];
    };
    let (prefix, suffix) = file.split_once('*').unwrap_or((file.as_str(), ""));
    let dirs = match path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(d) => vec![d.to_path_buf()],
        None => library_dirs(),
    };
    let mut found = Vec::new();
    for d in dirs {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        let mut here: Vec<String> = entries
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.len() > prefix.len() + suffix.len() && n.starts_with(prefix) && n.ends_with(suffix))
            .collect();
        // Newest first: compare the version numbers, not the text.
        here.sort_by_key(|n| std::cmp::Reverse(n[prefix.len()..].split('.').map(|x| x.parse::<u64>().unwrap_or(0)).collect::<Vec<_>>()));
        found.extend(here.into_iter().map(|n| d.join(n).display().to_string()));
    }
    if found.is_empty() {
        vec![candidate.to_string()]
    } else {
        found
    }
}

/// libloading's error with its source: "dlopen failed" alone hides dlerror()'s text.
fn loader_text(e: libloading::Error) -> String {
    match std::error::Error::source(&e) {
        Some(src) => src.to_string(),
        None => e.to_string(),
    }
}

/// Opens `path` with RTLD_NOW (and RTLD_GLOBAL if `global`).
fn load(path: &str, global: bool) -> Result<libloading::Library, String> {
    #[cfg(unix)]
    {
        use libloading::os::unix::{Library, RTLD_GLOBAL, RTLD_LOCAL, RTLD_NOW};
        let flags = RTLD_NOW | if global { RTLD_GLOBAL } else { RTLD_LOCAL };
        // Safety: loading a vendor library runs its initialisers; that is what the user asked for.
        unsafe { Library::open(Some(path), flags) }.map(Into::into).map_err(loader_text)
    }
    #[cfg(not(unix))]
    {
        let _ = global;
        // Safety: as above. Windows resolves imports at load time.
        unsafe { libloading::Library::new(path) }.map_err(loader_text)
    }
}

fn open_first(what: &str, tries: Vec<String>, env_var: &str, global: bool) -> Result<VendorLibrary, LoadFailure> {
    let mut attempts = Vec::new();
    for t in &tries {
        match load(t, global) {
            Ok(lib) => {
                let searched = attempts.iter().map(Attempt::line).collect();
                return Ok(VendorLibrary { lib, what: what.to_string(), path: t.clone(), searched, deps: Vec::new() });
            }
            Err(error) => attempts.push(Attempt { candidate: t.clone(), error }),
        }
    }
    Err(LoadFailure {
        what: what.to_string(),
        attempts,
        env_var: env_var.to_string(),
        env_value: std::env::var_os(env_var).map(|v| v.to_string_lossy().into_owned()),
        ld_library_path: std::env::var("LD_LIBRARY_PATH").ok(),
    })
}

/// Opens the first library that loads among: `explicit` (a path, if given), the environment variable
/// `env_var` (a path, if set), then `candidates` (names searched by the dynamic loader on
/// LD_LIBRARY_PATH / the system paths, or absolute paths).
pub fn try_open(what: &str, explicit: Option<&PathBuf>, env_var: &str, candidates: &[&str]) -> Result<VendorLibrary, LoadFailure> {
    open_first(what, candidate_list(explicit, env_var, candidates), env_var, false)
}

/// [`try_open`] with the failure as a [`DeviceError`].
pub fn open_library(what: &str, explicit: Option<&PathBuf>, env_var: &str, candidates: &[&str]) -> Result<VendorLibrary, DeviceError> {
    try_open(what, explicit, env_var, candidates).map_err(|f| f.to_error())
}

/// Opens a dependency with RTLD_NOW | RTLD_GLOBAL, so that libraries opened after it resolve their
/// undeclared symbols against it; the same search as [`try_open`].
pub fn preload_global(what: &str, explicit: Option<&PathBuf>, env_var: &str, candidates: &[&str]) -> Result<VendorLibrary, LoadFailure> {
    open_first(what, candidate_list(explicit, env_var, candidates), env_var, true)
}

impl VendorLibrary {
    /// Keeps `dep` open as long as this library.
    pub fn keep(&mut self, dep: VendorLibrary) {
        self.deps.push(dep);
    }

    /// The symbol `name` as a value of type `T` (a `extern "C"` function pointer type), or None.
    ///
    /// # Safety
    /// `T` must be the symbol's true C type.
    pub unsafe fn optional<T: Copy>(&self, name: &str) -> Option<T> {
        let mut bytes = name.as_bytes().to_vec();
        bytes.push(0);
        unsafe { self.lib.get::<T>(bytes.as_slice()).ok().map(|s| *s) }
    }

    /// Whether the library exports `name`.
    pub fn has(&self, name: &str) -> bool {
        // Safety: only the address is read, never called.
        unsafe { self.optional::<*const std::os::raw::c_void>(name) }.is_some()
    }

    /// Like [`Self::optional`], but a missing symbol is an error naming it, the library and the path.
    ///
    /// # Safety
    /// `T` must be the symbol's true C type.
    pub unsafe fn required<T: Copy>(&self, name: &str) -> Result<T, DeviceError> {
        unsafe { self.optional(name) }.ok_or_else(|| DeviceError::Library {
            library: format!("{} ({})", self.what, self.path),
            symbol: Some(name.to_string()),
            searched: self.searched.iter().cloned().chain(std::iter::once(format!("{} loaded", self.path))).collect(),
            message: "the library does not export it (wrong or too old SDK version?)".into(),
        })
    }

    /// The required symbols of `names` that the library lacks.
    pub fn missing(&self, names: &[&str]) -> Vec<String> {
        names.iter().filter(|n| !self.has(n)).map(|n| n.to_string()).collect()
    }
}

/// A C string from a vendor (may be null) as a Rust string.
///
/// # Safety
/// `p` must be null or point to a NUL-terminated string that stays valid during the call.
pub unsafe fn c_str(p: *const std::os::raw::c_char) -> Option<String> {
    if p.is_null() {
        None
    } else {
        Some(unsafe { std::ffi::CStr::from_ptr(p) }.to_string_lossy().into_owned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loader_messages_are_read() {
        let c = "libdhd.so";
        assert_eq!(cause_of(c, "libdhd.so: cannot open shared object file: No such file or directory"), Cause::NotFound);
        assert_eq!(cause_of("/opt/x/libHD.so", "/opt/x/libHD.so: cannot open shared object file: No such file or directory"), Cause::NotFound);
        assert_eq!(
            cause_of("/opt/x/libHD.so", "libPhantomIOLib42.so: cannot open shared object file: No such file or directory"),
            Cause::MissingDependency("libPhantomIOLib42.so".into())
        );
        assert_eq!(cause_of("libVirtuoseAPI.so", "/usr/lib/libVirtuoseAPI.so: undefined symbol: xdr_float"), Cause::UnresolvedSymbol("xdr_float".into()));
        assert_eq!(cause_of("x.so", "x.so: wrong ELF class: ELFCLASS32"), Cause::Other);
        assert_eq!(
            cause_of("/opt/x/libdhd.so", "/opt/x/libdhd.so: cannot open shared object file: Permission denied"),
            Cause::NoPermission("/opt/x/libdhd.so".into())
        );
    }

    #[test]
    fn versioned_names_are_expanded_newest_first() {
        let dir = std::env::temp_dir().join(format!("tactus-expand-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for f in ["libdhd.so.3.7.2", "libdhd.so.3.17.0", "libdhd.so.3.9.1", "libdhdx.txt"] {
            std::fs::write(dir.join(f), "").unwrap();
        }
        let pattern = format!("{}/libdhd.so.3.*", dir.display());
        let names: Vec<String> = expand(&pattern).iter().map(|p| Path::new(p).file_name().unwrap().to_string_lossy().into_owned()).collect();
        assert_eq!(names, ["libdhd.so.3.17.0", "libdhd.so.3.9.1", "libdhd.so.3.7.2"]);
        assert_eq!(expand(&format!("{}/libnone.so.*", dir.display())), [format!("{}/libnone.so.*", dir.display())]);
        assert_eq!(expand("libdhd.so"), ["libdhd.so"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failure_names_every_candidate_the_loader_and_ld_library_path() {
        let f = try_open("Test lib", None, "TACTUS_TEST_NEVER_SET_LIBRARY", &["libtactus-no-such-lib.so", "/nonexistent/libtactus.so"]).err().unwrap();
        assert_eq!(f.attempts.len(), 2);
        let msg = f.to_error().to_string();
        assert!(msg.contains("libtactus-no-such-lib.so") && msg.contains("/nonexistent/libtactus.so"), "{msg}");
        assert!(msg.contains("cannot open shared object file"), "dlerror's text: {msg}");
        assert!(msg.contains("$TACTUS_TEST_NEVER_SET_LIBRARY not set"), "{msg}");
        assert!(msg.contains("LD_LIBRARY_PATH"), "{msg}");
    }
}
