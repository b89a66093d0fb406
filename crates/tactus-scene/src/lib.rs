//! TOML scene files -> tactus-core descriptions, with errors that point at the line.
//!
//! The format is described in `docs/scenes.md`. In short:
//!
//! ```toml
//! [world]
//! spacing = 0.02
//!
//! [[body]]
//! name = "water"
//! state = "fluid"
//! shape = { type = "box", size = [0.5, 0.2, 0.5] }
//! material = { density = 1000.0, viscosity = 0.05 }
//! ```
//!
//! [`load`] / [`parse`] check every key and value (unknown keys, types, ranges, cross references) and
//! give a [`Scene`]; [`Scene::build`] makes the world with [`tactus_core::build`] and points its
//! errors back at the scene file too.

pub mod limits;
pub mod mesh;

mod error;
mod reader;

#[cfg(test)]
mod fuzz_tests;
#[cfg(test)]
mod haptics_tests;
#[cfg(test)]
mod load_check_tests;
#[cfg(test)]
mod test_support;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

pub use error::SceneError;
pub use reader::{default_color, euler_xyz_degrees, parse_trajectory_csv};

/// What a run writes besides the simulation itself (the `[output]` table).
#[derive(Clone, Debug, PartialEq)]
pub struct OutputDesc {
    /// Simulated seconds between particle frames (VTK); 0 = no frames. Default 0.05.
    pub frame_interval: f64,
    /// Names of the bodies whose force and torque are logged, in the order given.
    pub probes: Vec<String>,
}

impl Default for OutputDesc {
    fn default() -> Self {
        Self { frame_interval: 0.05, probes: Vec::new() }
    }
}

/// A checked scene file.
#[derive(Clone, Debug)]
pub struct Scene {
    pub desc: tactus_core::SceneDesc,
    pub output: OutputDesc,
    /// The `[haptics]` table, if the scene has one, as tactus-haptics' configuration (its defaults
    /// where a key is not given; docs/haptics.md).
    pub haptics: Option<tactus_haptics::HapticConfig>,
    /// The file it came from (as given to [`load`] / [`parse`]).
    pub path: PathBuf,
    /// The budget [`Scene::build`] checks the scene against ([`limits::default_limits`] when loaded).
    pub limits: tactus_core::Limits,
    /// Per body: `allow_overlap = true` (the overlap check skips it).
    pub allow_overlap: Vec<bool>,
    /// What the file does that is allowed but probably not meant (an open or inside-out mesh), in the
    /// form of errors: file, line, field and message. The commands print them as `warning: …`.
    pub warnings: Vec<SceneError>,
    spans: reader::Spans,
}

/// Reads and checks a scene file.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let bytes = std::fs::read(path).map_err(|e| SceneError {
        file: path.to_path_buf(),
        line: None,
        column: None,
        field: String::new(),
        message: format!("cannot read the scene file: {e}"),
    })?;
    match String::from_utf8(bytes) {
        Ok(text) => parse(&text, path),
        Err(e) => {
            let valid = e.utf8_error().valid_up_to();
            let text = std::str::from_utf8(&e.as_bytes()[..valid]).unwrap_or("");
            let (line, column) = reader::Lines::new(text).pos(valid);
            Err(SceneError {
                file: path.to_path_buf(),
                line: Some(line),
                column: Some(column),
                field: String::new(),
                message: "the file is not valid UTF-8 text".into(),
            })
        }
    }
}

/// Checks scene text. `path` is used in error messages and to resolve relative mesh paths
/// (relative to `path`'s directory); the file itself is not read.
pub fn parse(source: &str, path: &Path) -> Result<Scene, SceneError> {
    let parsed = reader::parse(source, path)?;
    Ok(Scene {
        desc: parsed.desc,
        output: parsed.output,
        haptics: parsed.haptics,
        path: path.to_path_buf(),
        limits: limits::default_limits(),
        allow_overlap: parsed.allow_overlap,
        warnings: parsed.warnings,
        spans: parsed.spans,
    })
}

impl Scene {
    /// Makes the world ([`tactus_core::build_with`] under [`Scene::limits`] and the bodies'
    /// `allow_overlap`). A [`tactus_core::BuildError`] becomes a [`SceneError`] at the line of the field
    /// it names (or of its body's `[[body]]` header, or of `[world]`).
    pub fn build(&self) -> Result<(tactus_core::Model, tactus_core::State), SceneError> {
        let limits = tactus_core::Limits { allow_overlap: self.allow_overlap.clone(), ..self.limits.clone() };
        tactus_core::build_with(&self.desc, &limits).map_err(|e| self.build_error(&e))
    }

    /// Where a [`tactus_core::BuildError`] points in this scene's file.
    pub fn build_error(&self, e: &tactus_core::BuildError) -> SceneError {
        let body = e.body.filter(|&b| b < self.desc.bodies.len());
        let (field, pos) = match body {
            Some(b) => {
                let rel = body_relative(&e.field);
                let label = format!("body {:?}", self.desc.bodies[b].name);
                let pos = self.locate(Some(b), &rel).or_else(|| self.spans.bodies.get(b).copied());
                (if rel.is_empty() { label } else { format!("{label}.{rel}") }, pos)
            }
            None => {
                let field = self.world_field(&e.field);
                let pos = self.locate(None, &field).or(self.spans.world);
                (field, pos)
            }
        };
        SceneError {
            file: self.path.clone(),
            line: Some(pos.map_or(1, |p| p.0)),
            column: Some(pos.map_or(1, |p| p.1)),
            field,
            message: e.message.clone(),
        }
    }

    /// A world-level build error field as written in the file: `dt` -> `world.dt`, `world.domain_min` ->
    /// `world.domain.min`; `body`, `output.*` and `world.*` stay.
    fn world_field(&self, field: &str) -> String {
        let as_is = alias(field);
        let prefixed = alias(&format!("world.{field}"));
        let written = |f: &String| self.spans.fields.contains_key(&(None, f.clone()));
        if written(&as_is) || field.is_empty() || ["world", "output", "body"].iter().any(|p| field.starts_with(p)) {
            as_is
        } else {
            prefixed
        }
    }

    /// Position of `field` (or of the closest enclosing field that was written).
    fn locate(&self, body: Option<usize>, field: &str) -> Option<reader::Pos> {
        let mut f = field.to_string();
        loop {
            if let Some(p) = self.spans.fields.get(&(body, f.clone())) {
                return Some(*p);
            }
            let cut = f.rfind(['.', '['])?;
            f.truncate(cut);
        }
    }
}

/// Description field names -> scene file names.
const ALIASES: &[(&str, &str)] = &[
    ("fill.shell_thickness", "shell"),
    ("fill.open_top", "open_top"),
    ("fill", "shell"),
    ("shell_thickness", "shell"),
    ("shape.half_extents", "shape.size"),
    ("shape.half_height", "shape.height"),
    ("world.domain_min", "world.domain.min"),
    ("world.domain_max", "world.domain.max"),
];

fn alias(field: &str) -> String {
    for (from, to) in ALIASES {
        if field == *from {
            return to.to_string();
        }
        if let Some(rest) = field.strip_prefix(from).filter(|r| r.starts_with(['.', '['])) {
            return format!("{to}{rest}");
        }
    }
    field.to_string()
}

/// `body.material.density`, `body[3].material.density`, `material.density` -> `material.density`.
fn body_relative(field: &str) -> String {
    let mut f = field;
    if let Some(rest) = f.strip_prefix("body") {
        if let Some(rest) = rest.strip_prefix('.') {
            f = rest;
        } else if let Some(close) = rest.strip_prefix('[').and_then(|r| r.find(']')) {
            f = rest[close + 2..].strip_prefix('.').unwrap_or(&rest[close + 2..]);
        } else if rest.is_empty() {
            f = "";
        }
    }
    alias(f)
}
