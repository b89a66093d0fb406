//! Helpers shared by the command-line tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// A rigid ball dropped on a static ground slab (tests/fixtures/ball.toml).
pub const BALL: &str = include_str!("../fixtures/ball.toml");

/// Water at rest in an open static tank, with the implicit pressure solver (tests/fixtures/dfsph_tank.toml).
pub const DFSPH_TANK: &str = include_str!("../fixtures/dfsph_tank.toml");

/// The `tactus` binary of this build.
pub fn tactus() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tactus"))
}

/// A fresh, empty folder for one test (the process id keeps test binaries apart).
pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tactus-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Write `text` to `dir/name` and return the path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// `out/summary.json`, parsed.
pub fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}
