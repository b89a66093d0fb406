//! [`SceneError`]: one problem in a scene file, with file, line, column and field.

use std::fmt;
use std::path::PathBuf;

/// One problem with a scene file.
///
/// `line` and `column` are 1-based (columns count characters, not bytes); they are `None` only when the
/// problem has no place in the file (it could not be read at all). `field` is the dotted name of what is
/// wrong: `world.spacing`, `world.solver.cfl`, `output.probes[1]`, `body "water".material.density`, or
/// `body[2].shape.radius` when the body has no usable name (body indices count from 0). It is empty for
/// TOML syntax errors and unreadable files.
///
/// Display: `scenes/x.toml:12:5: body "water" field `material.density`: must be a positive number
/// (kg/m³), got -3`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SceneError {
    pub file: PathBuf,
    pub line: Option<usize>,
    pub column: Option<usize>,
    pub field: String,
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
            if let Some(column) = self.column {
                write!(f, ":{column}")?;
            }
        }
        write!(f, ": ")?;
        match split_body_label(&self.field) {
            Some((label, "")) => write!(f, "{label}: ")?,
            Some((label, rest)) => write!(f, "{label} field `{rest}`: ")?,
            None if self.field.is_empty() => {}
            None => write!(f, "field `{}`: ", self.field)?,
        }
        write!(f, "{}", self.message)
    }
}

impl std::error::Error for SceneError {}

/// Splits `body "water".material.density` into (`body "water"`, `material.density`) and
/// `body[2].shape` into (`body[2]`, `shape`). `None` for fields that are not inside a body.
pub(crate) fn split_body_label(field: &str) -> Option<(&str, &str)> {
    let rest = field.strip_prefix("body")?;
    let label_end = if rest.starts_with('[') {
        4 + rest.find(']')? + 1
    } else if let Some(quoted) = rest.strip_prefix(" \"") {
        // Find the closing quote of a Rust-debug-escaped string.
        let mut escaped = false;
        let mut close = None;
        for (i, c) in quoted.char_indices() {
            if escaped {
                escaped = false;
            } else if c == '\\' {
                escaped = true;
            } else if c == '"' {
                close = Some(i);
                break;
            }
        }
        4 + 2 + close? + 1
    } else {
        return None;
    };
    let (label, tail) = field.split_at(label_end);
    if tail.is_empty() {
        Some((label, ""))
    } else {
        Some((label, tail.strip_prefix('.')?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(line: Option<usize>, column: Option<usize>, field: &str, message: &str) -> SceneError {
        SceneError { file: "scenes/x.toml".into(), line, column, field: field.into(), message: message.into() }
    }

    #[test]
    fn display_forms() {
        assert_eq!(
            e(Some(12), Some(5), "body \"water\".material.density", "must be a positive number (kg/m³), got -3")
                .to_string(),
            "scenes/x.toml:12:5: body \"water\" field `material.density`: must be a positive number (kg/m³), got -3"
        );
        assert_eq!(
            e(Some(3), Some(1), "body[2].shape.radius", "m").to_string(),
            "scenes/x.toml:3:1: body[2] field `shape.radius`: m"
        );
        assert_eq!(e(Some(3), Some(1), "body[2]", "m").to_string(), "scenes/x.toml:3:1: body[2]: m");
        assert_eq!(e(Some(1), Some(2), "world.spacing", "m").to_string(), "scenes/x.toml:1:2: field `world.spacing`: m");
        assert_eq!(e(None, None, "", "cannot read").to_string(), "scenes/x.toml: cannot read");
        assert_eq!(
            e(Some(4), None, "body \"a\\\"b.c\".state", "m").to_string(),
            "scenes/x.toml:4: body \"a\\\"b.c\" field `state`: m"
        );
        // Not a body label.
        assert_eq!(e(Some(1), Some(1), "bodyx", "m").to_string(), "scenes/x.toml:1:1: field `bodyx`: m");
        assert_eq!(e(Some(1), Some(1), "body \"unterminated", "m").to_string(), "scenes/x.toml:1:1: field `body \"unterminated`: m");
    }
}
