//! Loading a vendor library at run time and looking its symbols up, with errors that say what was
//! searched.

use std::path::PathBuf;

use crate::device::DeviceError;

/// An open shared library.
pub struct VendorLibrary {
    lib: libloading::Library,
    /// What it is (`Force Dimension libdhd`), for messages.
    pub what: String,
    /// The path or name it was opened from.
    pub path: String,
    pub searched: Vec<String>,
}

/// Opens the first library that loads among: `explicit` (a path, if given), the environment variable
/// `env_var` (a path, if set), then `candidates` (names searched by the dynamic loader on
/// LD_LIBRARY_PATH / the system paths, or absolute paths).
pub fn open_library(what: &str, explicit: Option<&PathBuf>, env_var: &str, candidates: &[&str]) -> Result<VendorLibrary, DeviceError> {
    let mut tries: Vec<String> = Vec::new();
    if let Some(p) = explicit {
        tries.push(p.display().to_string());
    } else {
        if let Some(p) = std::env::var_os(env_var) {
            tries.push(PathBuf::from(p).display().to_string());
        }
        tries.extend(candidates.iter().map(|c| c.to_string()));
    }
    let mut errors = Vec::new();
    for t in &tries {
        // Safety: loading a vendor library runs its initialisers; that is what the user asked for.
        match unsafe { libloading::Library::new(t) } {
            Ok(lib) => {
                return Ok(VendorLibrary { lib, what: what.to_string(), path: t.clone(), searched: tries.clone() });
            }
            Err(e) => errors.push(e.to_string()),
        }
    }
    let mut searched = tries.clone();
    if explicit.is_none() && std::env::var_os(env_var).is_none() {
        searched.push(format!("(${env_var} not set)"));
    }
    if let Ok(ld) = std::env::var("LD_LIBRARY_PATH") {
        searched.push(format!("LD_LIBRARY_PATH={ld}"));
    }
    Err(DeviceError::Library {
        library: what.to_string(),
        symbol: None,
        searched,
        message: errors.last().cloned().unwrap_or_else(|| "nothing to try".into()),
    })
}

impl VendorLibrary {
    /// The symbol `name` as a value of type `T` (a `extern "C"` function pointer type), or None.
    ///
    /// # Safety
    /// `T` must be the symbol's true C type.
    pub unsafe fn optional<T: Copy>(&self, name: &str) -> Option<T> {
        let mut bytes = name.as_bytes().to_vec();
        bytes.push(0);
        unsafe { self.lib.get::<T>(bytes.as_slice()).ok().map(|s| *s) }
    }

    /// Like [`Self::optional`], but a missing symbol is an error naming it, the library and the path.
    ///
    /// # Safety
    /// `T` must be the symbol's true C type.
    pub unsafe fn required<T: Copy>(&self, name: &str) -> Result<T, DeviceError> {
        unsafe { self.optional(name) }.ok_or_else(|| DeviceError::Library {
            library: format!("{} ({})", self.what, self.path),
            symbol: Some(name.to_string()),
            searched: self.searched.clone(),
            message: "the library does not export it (wrong or too old SDK version?)".into(),
        })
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
