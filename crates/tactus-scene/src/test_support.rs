//! What the unit tests share: the file name errors carry, and parse-and-expect helpers.

use std::path::{Path, PathBuf};

use crate::{parse, Scene, SceneError};

/// The path every test scene is parsed as (errors name it; relative meshes resolve against `scenes/`).
pub(crate) fn path() -> &'static Path {
    Path::new("scenes/test.toml")
}

#[track_caller]
pub(crate) fn ok(src: &str) -> Scene {
    parse(src, path()).unwrap_or_else(|e| panic!("expected Ok, got {e}\n--- input ---\n{src}"))
}

#[track_caller]
pub(crate) fn bad(src: &str) -> SceneError {
    match parse(src, path()) {
        Ok(_) => panic!("expected an error\n--- input ---\n{src}"),
        Err(e) => e,
    }
}

/// Asserts an error's line, field and a piece of its message (and that it names the file and column).
#[track_caller]
pub(crate) fn check(src: &str, line: usize, field: &str, message_part: &str) -> SceneError {
    let e = bad(src);
    assert_eq!(e.line, Some(line), "line of: {e}");
    assert_eq!(e.field, field, "field of: {e}");
    assert!(e.message.contains(message_part), "message of {e:?} should contain {message_part:?}");
    assert!(e.column.is_some());
    assert_eq!(e.file, PathBuf::from("scenes/test.toml"));
    e
}
