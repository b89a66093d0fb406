//! The `tactus` command line as a library: commands and output writers, so tests can call them.

pub mod alloc;
pub mod bench;
pub mod driver;
pub mod output;
#[cfg(feature = "salva")]
pub mod peer_salva;
pub mod peer_splash;
pub mod render_cmd;
pub mod run;
pub mod runtime_dir;
pub mod surfaces;
pub mod validate;
pub mod validate_surgery;
pub mod view;
