//! TOML text -> `SceneDesc` + `OutputDesc`, checking every key and value against the format
//! (docs/scenes.md) and remembering where every value was written.

use std::collections::HashMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use glam::{Quat, Vec3};
use tactus_core::{BodyDesc, FillDesc, MaterialDesc, MatterState, SceneDesc, Shape, WorldDesc};
use toml::de::{DeTable, DeValue};
use toml::Spanned;

use crate::{HapticsDesc, OutputDesc, SceneError};

#[path = "haptics.rs"]
mod haptics;
pub use haptics::parse_trajectory_csv;

type Val<'i> = Spanned<DeValue<'i>>;

/// 1-based (line, column) in characters.
pub(crate) type Pos = (usize, usize);

pub(crate) const TOP_KEYS: &[&str] = &["world", "output", "body", "haptics"];
pub(crate) const WORLD_KEYS: &[&str] = &["gravity", "spacing", "dt", "duration", "domain", "solver"];
pub(crate) const SOLVER_KEYS: &[&str] =
    &["support_radius", "speed_of_sound", "cfl", "max_speed", "density_diffusion", "pressure", "max_density_error", "max_divergence_error"];
pub(crate) const DOMAIN_KEYS: &[&str] = &["min", "max"];
pub(crate) const OUTPUT_KEYS: &[&str] = &["frame_interval", "probes"];
pub(crate) const BODY_KEYS: &[&str] = &[
    "name",
    "state",
    "shape",
    "shell",
    "open_top",
    "position",
    "rotation",
    "velocity",
    "angular_velocity",
    "color",
    "material",
    "allow_overlap",
];
pub(crate) const MATERIAL_KEYS: &[&str] =
    &["density", "viscosity", "young_modulus", "poisson_ratio", "friction", "static_friction", "tear_strain", "tear_stress"];
pub(crate) const SHAPE_TYPES: &[&str] = &["box", "sphere", "cylinder", "capsule", "mesh"];
pub(crate) const STATES: &[&str] = &["fluid", "deformable", "rigid", "static"];

/// Default display colour of a body in each state (linear RGB).
pub fn default_color(state: MatterState) -> [f32; 3] {
    state.default_color()
}

/// XYZ Euler angles in degrees -> quaternion: rotate about x first, then y, then z (q = qz·qy·qx).
pub fn euler_xyz_degrees(angles: Vec3) -> Quat {
    let [x, y, z] = angles.to_array().map(|a| (a as f64).to_radians() as f32);
    Quat::from_rotation_z(z) * Quat::from_rotation_y(y) * Quat::from_rotation_x(x)
}

/// Where each value of a scene was written, for pointing build errors at their line.
#[derive(Clone, Debug, Default)]
pub(crate) struct Spans {
    /// (body index or None for world/output, dotted field relative to the body, or absolute) -> position.
    pub fields: HashMap<(Option<usize>, String), Pos>,
    /// The `[world]` header (or the first place `world` was named).
    pub world: Option<Pos>,
    /// Each body's `[[body]]` header.
    pub bodies: Vec<Pos>,
}

/// Error priorities: lower is reported first; within a priority, the earliest in the file wins.
const SYNTAX: u8 = 0;
const VALUE: u8 = 1;
const MISSING: u8 = 2;

/// Line starts of a text, for byte offset -> (line, column).
pub(crate) struct Lines<'s> {
    text: &'s str,
    starts: Vec<usize>,
}

impl<'s> Lines<'s> {
    pub fn new(text: &'s str) -> Self {
        let mut starts = vec![0];
        starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Self { text, starts }
    }

    pub fn pos(&self, byte: usize) -> Pos {
        let mut b = byte.min(self.text.len());
        while !self.text.is_char_boundary(b) {
            b -= 1;
        }
        let line = match self.starts.binary_search(&b) {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        };
        let start = self.starts[line].min(b);
        (line + 1, self.text[start..b].chars().count() + 1)
    }
}

/// A table being read: its entries, where it is, how to name it in messages and fields.
struct Table<'a, 'i> {
    map: &'a DeTable<'i>,
    span: Range<usize>,
    /// How messages name it: `[world]`, `[body.material]`, `the top level`.
    desc: String,
    /// Dotted prefix of fields inside it in error messages: `world`, `body "water".material`, `` (top).
    field: String,
    /// Body index for the span table.
    body: Option<usize>,
    /// Dotted prefix for the span table: `world.solver`, `material`, `` (body root or top).
    rel: String,
}

impl Table<'_, '_> {
    fn field(&self, key: &str) -> String {
        join(&self.field, key)
    }
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

struct Cx<'s> {
    lines: Lines<'s>,
    text: &'s str,
    file: PathBuf,
    dir: PathBuf,
    errors: Vec<(u8, usize, SceneError)>,
    spans: Spans,
    /// Per body: `allow_overlap` (not part of `BodyDesc`: it only switches a load-time check off).
    allow_overlap: Vec<bool>,
    warnings: Vec<SceneError>,
}

pub(crate) struct Parsed {
    pub desc: SceneDesc,
    pub output: OutputDesc,
    pub haptics: Option<HapticsDesc>,
    pub spans: Spans,
    pub allow_overlap: Vec<bool>,
    pub warnings: Vec<SceneError>,
}

/// Parses and checks a whole scene file. On failure, the first error: syntax errors first, then
/// wrong or unknown values in file order, then missing keys in file order.
pub(crate) fn parse(text: &str, path: &Path) -> Result<Parsed, SceneError> {
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut cx = Cx {
        lines: Lines::new(text),
        text,
        file: path.to_path_buf(),
        dir,
        errors: Vec::new(),
        spans: Spans::default(),
        allow_overlap: Vec::new(),
        warnings: Vec::new(),
    };
    let root = match DeTable::parse(text) {
        Ok(root) => root,
        Err(e) => {
            let span = e.span().unwrap_or(0..0);
            let mut msg = e.message().trim().to_string();
            if let Some(m) = msg.strip_suffix(", expected nothing") {
                msg = m.to_string();
            }
            if msg == "duplicate key" {
                let key = cx.snippet(&span);
                let key = key.trim_matches(|c: char| c == '[' || c == ']' || c.is_whitespace());
                msg = format!("duplicate key `{key}`: a key or table can be defined only once");
                if key == "body" {
                    msg.push_str("; write `[[body]]`, with double brackets, for every body");
                }
            }
            cx.err(SYNTAX, span, "", format!("invalid TOML: {msg}"));
            return Err(cx.first_error());
        }
    };
    let top = Table {
        map: root.get_ref(),
        span: 0..0,
        desc: "at the top level".into(),
        field: String::new(),
        body: None,
        rel: String::new(),
    };
    cx.check_keys(&top, TOP_KEYS);
    let world = cx.world(&top);
    let bodies = cx.bodies(&top);
    let output = cx.output(&top);
    let haptics = cx.haptics(&top);
    match bodies.into_iter().collect::<Option<Vec<_>>>() {
        Some(bodies) if cx.errors.is_empty() => Ok(Parsed {
            desc: SceneDesc { world, bodies },
            output,
            haptics,
            spans: cx.spans,
            allow_overlap: cx.allow_overlap,
            warnings: cx.warnings,
        }),
        _ => {
            if cx.errors.is_empty() {
                // Every path that drops a body reports why; this is a guard, not an expected case.
                cx.err(VALUE, 0..0, "body", "a body could not be read");
            }
            Err(cx.first_error())
        }
    }
}

impl<'s> Cx<'s> {
    fn first_error(&mut self) -> SceneError {
        self.errors.sort_by_key(|(prio, byte, _)| (*prio, *byte));
        self.errors.swap_remove(0).2
    }

    fn err(&mut self, prio: u8, span: Range<usize>, field: impl Into<String>, message: impl Into<String>) {
        let (line, column) = self.lines.pos(span.start);
        self.errors.push((
            prio,
            span.start,
            SceneError {
                file: self.file.clone(),
                line: Some(line),
                column: Some(column),
                field: field.into(),
                message: message.into(),
            },
        ));
    }

    /// Source text of a value, shortened for messages.
    fn snippet(&self, span: &Range<usize>) -> String {
        let text = self.text.get(span.clone()).unwrap_or("").trim();
        let mut out: String = text.chars().take(40).collect();
        if out.len() < text.len() {
            out.push('…');
        }
        out.replace('\n', " ")
    }

    /// "a string \"x\"", "-3", "an array [1, 2]", ... for `got ...`.
    fn describe(&self, v: &Val<'_>) -> String {
        let s = self.snippet(&v.span());
        match v.get_ref() {
            DeValue::String(_) => format!("a string {s}"),
            DeValue::Integer(_) | DeValue::Float(_) | DeValue::Boolean(_) => s,
            DeValue::Datetime(_) => format!("a date-time {s}"),
            DeValue::Array(_) => format!("an array {s}"),
            DeValue::Table(_) => "a table".to_string(),
        }
    }

    fn record(&mut self, body: Option<usize>, rel: &str, span: &Range<usize>) {
        let pos = self.lines.pos(span.start);
        self.spans.fields.entry((body, rel.to_string())).or_insert(pos);
    }

    /// Value of `key` in `t`, remembering where it is.
    fn get<'a, 'i>(&mut self, t: &Table<'a, 'i>, key: &str) -> Option<&'a Val<'i>> {
        let v = t.map.get(key)?;
        let rel = join(&t.rel, key);
        self.record(t.body, &rel, &v.span());
        Some(v)
    }

    /// Like `get`, but a missing key is an error at the table, explaining what the key holds.
    fn required<'a, 'i>(&mut self, t: &Table<'a, 'i>, key: &str, hint: &str) -> Option<&'a Val<'i>> {
        let v = self.get(t, key);
        if v.is_none() {
            self.err(MISSING, t.span.clone(), t.field(key), format!("missing key `{key}` in {} ({hint})", t.desc));
        }
        v
    }

    fn check_keys(&mut self, t: &Table<'_, '_>, known: &[&str]) {
        let mut unknown: Vec<(Range<usize>, String)> = t
            .map
            .iter()
            .filter(|(k, _)| !known.contains(&k.get_ref().as_ref()))
            .map(|(k, _)| (k.span(), k.get_ref().to_string()))
            .collect();
        unknown.sort_by_key(|(span, _)| span.start);
        for (span, key) in unknown {
            let place = if t.field.is_empty() { t.desc.clone() } else { format!("in {}", t.desc) };
            let mut msg = format!("unknown key `{key}` {place}; known keys: {}", known.join(", "));
            let top = t.field.is_empty();
            if let Some(best) = did_you_mean(&key, known).or_else(|| singular(&key, known)) {
                match best {
                    "body" if top => msg.push_str("; did you mean [[body]]? (one `[[body]]` table per body)"),
                    _ if top => msg.push_str(&format!("; did you mean [{best}]?")),
                    _ => msg.push_str(&format!("; did you mean `{best}`?")),
                }
            }
            self.err(VALUE, span, t.field(&key), msg);
        }
    }

    fn table<'a, 'i>(
        &mut self,
        v: &'a Val<'i>,
        desc: String,
        field: String,
        body: Option<usize>,
        rel: String,
    ) -> Option<Table<'a, 'i>> {
        match v.get_ref() {
            DeValue::Table(map) => Some(Table { map, span: v.span(), desc, field, body, rel }),
            _ => {
                let got = self.describe(v);
                self.err(VALUE, v.span(), field, format!("expected a table {desc}, got {got}"));
                None
            }
        }
    }

    /// Any finite number (integers accepted); `want` says what is allowed, e.g. "a positive number (m)".
    fn number(&mut self, v: &Val<'_>, field: &str, want: &str) -> Option<f64> {
        let x = match v.get_ref() {
            DeValue::Integer(i) => match i64::from_str_radix(i.as_str(), i.radix()) {
                Ok(n) => Some(n as f64),
                Err(_) if i.radix() == 10 => i.as_str().parse::<f64>().ok(),
                Err(_) => None,
            },
            DeValue::Float(x) => x.as_str().parse::<f64>().ok(),
            _ => {
                let got = self.describe(v);
                self.err(VALUE, v.span(), field, format!("expected {want}, got {got}"));
                return None;
            }
        };
        match x {
            Some(x) if x.is_finite() => Some(x),
            _ => {
                let got = self.snippet(&v.span());
                self.err(VALUE, v.span(), field, format!("must be {want} (finite), got {got}"));
                None
            }
        }
    }

    /// A number that fits an f32 and passes `ok` both before and after rounding to f32.
    fn real(&mut self, v: &Val<'_>, field: &str, want: &str, ok: impl Fn(f64) -> bool) -> Option<f32> {
        let x = self.number(v, field, want)?;
        let y = x as f32;
        let got = self.snippet(&v.span());
        if !y.is_finite() {
            self.err(VALUE, v.span(), field, format!("must be {want}, got {got}, which is too large (at most 3.4e38)"));
            return None;
        }
        if !ok(x) {
            self.err(VALUE, v.span(), field, format!("must be {want}, got {got}"));
            return None;
        }
        if !ok(y as f64) {
            self.err(VALUE, v.span(), field, format!("must be {want}, got {got}, which rounds to {y} in single precision"));
            return None;
        }
        Some(y)
    }

    fn positive(&mut self, v: &Val<'_>, field: &str, unit: &str) -> Option<f32> {
        self.real(v, field, &format!("a positive number ({unit})"), |x| x > 0.0)
    }

    fn non_negative(&mut self, v: &Val<'_>, field: &str, unit: &str) -> Option<f32> {
        self.real(v, field, &format!("a number ≥ 0 ({unit})"), |x| x >= 0.0)
    }

    /// Exactly three numbers, each passing `ok`; `want` describes one element.
    fn vec3(&mut self, v: &Val<'_>, field: &str, want: &str, ok: impl Fn(f64) -> bool) -> Option<Vec3> {
        let DeValue::Array(items) = v.get_ref() else {
            let got = self.describe(v);
            self.err(VALUE, v.span(), field, format!("expected an array of 3 numbers [x, y, z], each {want}, got {got}"));
            return None;
        };
        if items.len() != 3 {
            let got = self.snippet(&v.span());
            self.err(
                VALUE,
                v.span(),
                field,
                format!("expected exactly 3 numbers [x, y, z], each {want}, got {} ({got})", items.len()),
            );
            return None;
        }
        let mut out = [0.0f32; 3];
        let mut good = true;
        for (i, item) in items.iter().enumerate() {
            match self.real(item, &format!("{field}[{i}]"), want, &ok) {
                Some(x) => out[i] = x,
                None => good = false,
            }
        }
        good.then(|| Vec3::from_array(out))
    }

    fn string<'a>(&mut self, v: &'a Val<'_>, field: &str, want: &str) -> Option<&'a str> {
        match v.get_ref() {
            DeValue::String(s) => Some(s.as_ref()),
            _ => {
                let got = self.describe(v);
                self.err(VALUE, v.span(), field, format!("expected {want}, got {got}"));
                None
            }
        }
    }

    fn boolean(&mut self, v: &Val<'_>, field: &str) -> Option<bool> {
        match v.get_ref() {
            DeValue::Boolean(b) => Some(*b),
            _ => {
                let got = self.describe(v);
                self.err(VALUE, v.span(), field, format!("expected true or false, got {got}"));
                None
            }
        }
    }

    // ---------------------------------------------------------------------------------------------
    // [world]

    fn world(&mut self, top: &Table<'_, '_>) -> WorldDesc {
        let mut w = WorldDesc::default();
        let Some(v) = self.get(top, "world") else {
            self.err(
                MISSING,
                0..0,
                "world",
                "missing table [world]; it needs at least `spacing`, the particle spacing in m (e.g. `[world]` then `spacing = 0.02`)",
            );
            return w;
        };
        self.spans.world = Some(self.lines.pos(v.span().start));
        let Some(t) = self.table(v, "[world]".into(), "world".into(), None, "world".into()) else {
            return w;
        };
        self.check_keys(&t, WORLD_KEYS);
        if let Some(v) = self.get(&t, "gravity") {
            if let Some(g) = self.vec3(v, "world.gravity", "a number (m/s²)", |_| true) {
                w.gravity = g;
            }
        }
        if let Some(v) = self.required(&t, "spacing", "the particle spacing in m, a positive number") {
            if let Some(s) = self.positive(v, "world.spacing", "m") {
                w.spacing = s;
            }
        }
        if let Some(v) = self.get(&t, "dt") {
            w.dt = self.positive(v, "world.dt", "s");
        }
        if let Some(v) = self.get(&t, "duration") {
            if let Some(d) = self.positive(v, "world.duration", "s") {
                w.duration = d;
            }
        }
        if let Some(v) = self.get(&t, "domain") {
            self.domain(v, &mut w);
        }
        if let Some(v) = self.get(&t, "solver") {
            self.solver(v, &mut w);
        }
        w
    }

    fn domain(&mut self, v: &Val<'_>, w: &mut WorldDesc) {
        let Some(t) = self.table(v, "[world.domain]".into(), "world.domain".into(), None, "world.domain".into())
        else {
            return;
        };
        self.check_keys(&t, DOMAIN_KEYS);
        let min_v = self.required(&t, "min", "the lower corner [x, y, z] in m");
        let max_v = self.required(&t, "max", "the upper corner [x, y, z] in m");
        let min = min_v.and_then(|v| self.vec3(v, "world.domain.min", "a number (m)", |_| true));
        let max = max_v.and_then(|v| self.vec3(v, "world.domain.max", "a number (m)", |_| true));
        if let (Some(min), Some(max), Some(max_v)) = (min, max, max_v) {
            if let Some(axis) = (0..3).find(|&i| min[i] >= max[i]) {
                let name = ["x", "y", "z"][axis];
                self.err(
                    VALUE,
                    max_v.span(),
                    "world.domain.max",
                    format!(
                        "must be above `min` on every axis, but on {name} max = {} ≤ min = {}",
                        max[axis], min[axis]
                    ),
                );
            } else {
                w.domain_min = min;
                w.domain_max = max;
            }
        }
    }

    fn solver(&mut self, v: &Val<'_>, w: &mut WorldDesc) {
        let Some(t) = self.table(v, "[world.solver]".into(), "world.solver".into(), None, "world.solver".into())
        else {
            return;
        };
        self.check_keys(&t, SOLVER_KEYS);
        let s = &mut w.solver;
        if let Some(v) = self.get(&t, "support_radius") {
            s.support_radius = self.positive(v, "world.solver.support_radius", "m");
        }
        if let Some(v) = self.get(&t, "speed_of_sound") {
            s.speed_of_sound = self.positive(v, "world.solver.speed_of_sound", "m/s");
        }
        if let Some(v) = self.get(&t, "cfl") {
            if let Some(c) = self.real(v, "world.solver.cfl", "a number in (0, 1]", |x| x > 0.0 && x <= 1.0) {
                s.cfl = c;
            }
        }
        if let Some(v) = self.get(&t, "max_speed") {
            s.max_speed = self.positive(v, "world.solver.max_speed", "m/s");
        }
        if let Some(v) = self.get(&t, "density_diffusion") {
            if let Some(d) = self.real(v, "world.solver.density_diffusion", "a number in [0, 1] (0: off)", |x| (0.0..=1.0).contains(&x)) {
                s.density_diffusion = d;
            }
        }
        // DFSPH (issue 11): the pressure solver and its error bounds.
        if let Some(v) = self.get(&t, "pressure") {
            if let Some(name) = self.string(v, "world.solver.pressure", "one of \"wcsph\", \"dfsph\"") {
                match tactus_core::PressureSolver::from_name(name) {
                    Some(p) => s.pressure = p,
                    None => self.err(VALUE, v.span(), "world.solver.pressure", format!("unknown pressure solver {name:?}; allowed: wcsph, dfsph")),
                }
            }
        }
        for (key, slot) in [("max_density_error", &mut s.max_density_error), ("max_divergence_error", &mut s.max_divergence_error)] {
            if let Some(v) = self.get(&t, key) {
                if let Some(e) = self.real(v, &format!("world.solver.{key}"), "a fraction in (0, 0.1] (0.001 is 0.1%)", |x| x > 0.0 && x <= 0.1) {
                    *slot = e;
                }
            }
        }
    }

    // ---------------------------------------------------------------------------------------------
    // [[body]]

    /// One entry per `[[body]]`; `None` where the body had errors.
    fn bodies(&mut self, top: &Table<'_, '_>) -> Vec<Option<BodyDesc>> {
        let Some(v) = self.get(top, "body") else {
            self.err(
                MISSING,
                0..0,
                "body",
                "a scene needs at least one body: add a `[[body]]` table with name, state, shape and material",
            );
            return Vec::new();
        };
        let items = match v.get_ref() {
            DeValue::Array(items) => items,
            _ => {
                let got = self.describe(v);
                self.err(
                    VALUE,
                    v.span(),
                    "body",
                    format!("expected an array of tables (write `[[body]]`, with double brackets, for each body), got {got}"),
                );
                return Vec::new();
            }
        };
        if items.is_empty() {
            self.err(VALUE, v.span(), "body", "a scene needs at least one body, got an empty array");
        }
        let mut names: HashMap<String, (usize, usize)> = HashMap::new();
        let mut out = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let pos = self.lines.pos(item.span().start);
            self.spans.bodies.push(pos);
            self.allow_overlap.push(false);
            out.push(self.body(i, item, &mut names));
        }
        out
    }

    fn body(&mut self, i: usize, v: &Val<'_>, names: &mut HashMap<String, (usize, usize)>) -> Option<BodyDesc> {
        let index_label = format!("body[{i}]");
        let t = self.table(v, "[[body]]".into(), index_label.clone(), Some(i), String::new())?;
        let errors_before = self.errors.len();

        // The name first: it labels every other error of this body.
        let mut name = None;
        if let Some(nv) = self.required(&t, "name", "a unique, non-empty string naming the body") {
            let field = format!("{index_label}.name");
            if let Some(n) = self.string(nv, &field, "a unique, non-empty string") {
                if n.is_empty() {
                    self.err(VALUE, nv.span(), field, "must be a non-empty string naming the body (errors and outputs use it), got an empty string \"\"");
                } else if n.trim().is_empty() {
                    self.err(
                        VALUE,
                        nv.span(),
                        field,
                        format!("must be a name with at least one visible character (errors and outputs use it), got only whitespace {n:?}"),
                    );
                } else if n.chars().any(char::is_control) {
                    self.err(VALUE, nv.span(), field, "must not contain control characters (tabs, newlines, ...)");
                } else if let Some(&(other, line)) = names.get(n) {
                    self.err(
                        VALUE,
                        nv.span(),
                        field,
                        format!("duplicate body name {n:?}: body[{other}] (line {line}) already has it; names must be unique"),
                    );
                } else {
                    names.insert(n.to_string(), (i, self.lines.pos(v.span().start).0));
                    name = Some(n.to_string());
                }
            }
        }
        let label = match &name {
            Some(n) => format!("body {n:?}"),
            None => index_label,
        };
        let t = Table { field: label.clone(), ..t };
        self.check_keys(&t, BODY_KEYS);
        let f = |key: &str| join(&label, key);

        let mut state = None;
        if let Some(sv) = self.required(&t, "state", "one of fluid, deformable, rigid, static") {
            if let Some(s) = self.string(sv, &f("state"), "one of \"fluid\", \"deformable\", \"rigid\", \"static\"") {
                state = MatterState::from_name(s);
                if state.is_none() {
                    let mut msg = format!("unknown state {s:?}; allowed: fluid, deformable, rigid, static");
                    if let Some(best) = did_you_mean(s, STATES) {
                        msg.push_str(&format!("; did you mean {best:?}?"));
                    }
                    self.err(VALUE, sv.span(), f("state"), msg);
                }
            }
        }

        let shape = match self.required(&t, "shape", "a table with `type` = box, sphere, cylinder, capsule or mesh") {
            Some(sv) => self.shape(sv, i, &label),
            None => None,
        };

        let mut fill = FillDesc::default();
        if let Some(v) = self.get(&t, "shell") {
            fill.shell_thickness = self.positive(v, &f("shell"), "m");
        }
        if let Some(v) = self.get(&t, "open_top") {
            if let Some(b) = self.boolean(v, &f("open_top")) {
                if b && t.map.get("shell").is_none() {
                    self.err(
                        VALUE,
                        v.span(),
                        f("open_top"),
                        "open_top = true needs `shell` (the wall thickness in m): only a hollow shell can be open",
                    );
                }
                fill.open_top = b;
            }
        }
        if let Some(v) = self.get(&t, "allow_overlap") {
            if let Some(b) = self.boolean(v, &f("allow_overlap")) {
                self.allow_overlap[i] = b;
            }
        }

        let vector = |cx: &mut Self, key: &str, want: &str| -> Vec3 {
            match cx.get(&t, key) {
                Some(v) => cx.vec3(v, &f(key), want, |_| true).unwrap_or(Vec3::ZERO),
                None => Vec3::ZERO,
            }
        };
        let position = vector(self, "position", "a number (m)");
        let rotation = euler_xyz_degrees(vector(self, "rotation", "a number (degrees)"));
        let velocity = vector(self, "velocity", "a number (m/s)");
        let angular_velocity = vector(self, "angular_velocity", "a number (rad/s)");
        if state == Some(MatterState::Static) {
            for key in ["velocity", "angular_velocity"] {
                if let Some(v) = t.map.get(key) {
                    let value = if key == "velocity" { velocity } else { angular_velocity };
                    if value != Vec3::ZERO {
                        self.err(
                            VALUE,
                            v.span(),
                            f(key),
                            format!("a static body cannot move; remove `{key}` or make the body rigid"),
                        );
                    }
                }
            }
        }

        let mut color = None;
        if let Some(v) = self.get(&t, "color") {
            color = self.vec3(v, &f("color"), "a number in [0, 1] (linear RGB)", |x| (0.0..=1.0).contains(&x));
        }

        let material = match self.required(&t, "material", "a table with at least `density` in kg/m³") {
            Some(mv) => self.material(mv, i, &label, state),
            None => None,
        };

        if self.errors.len() > errors_before {
            return None;
        }
        let (name, state, shape, material) = (name?, state?, shape?, material?);
        Some(BodyDesc {
            name,
            state,
            shape,
            fill,
            position,
            rotation,
            velocity,
            angular_velocity,
            material,
            color: color.map(|c: Vec3| c.to_array()).unwrap_or_else(|| default_color(state)),
        })
    }

    fn shape(&mut self, v: &Val<'_>, body: usize, label: &str) -> Option<Shape> {
        let field = join(label, "shape");
        let t = self.table(v, "[body.shape]".into(), field.clone(), Some(body), "shape".into())?;
        let tv = self.required(&t, "type", "one of box, sphere, cylinder, capsule, mesh")?;
        let ty = self.string(tv, &t.field("type"), "one of \"box\", \"sphere\", \"cylinder\", \"capsule\", \"mesh\"")?;
        let known: &[&str] = match ty {
            "box" => &["type", "size"],
            "sphere" => &["type", "radius"],
            "cylinder" | "capsule" => &["type", "radius", "height"],
            "mesh" => &["type", "file", "scale"],
            _ => {
                let mut msg = format!("unknown shape type {ty:?}; allowed: box, sphere, cylinder, capsule, mesh");
                if let Some(best) = did_you_mean(ty, SHAPE_TYPES) {
                    msg.push_str(&format!("; did you mean {best:?}?"));
                }
                self.err(VALUE, tv.span(), t.field("type"), msg);
                return None;
            }
        };
        let t = Table { desc: format!("[body.shape] of type {ty:?}"), ..t };
        self.check_keys(&t, known);
        let radius = |cx: &mut Self| {
            let v = cx.required(&t, "radius", "a positive number in m")?;
            cx.positive(v, &t.field("radius"), "m")
        };
        // Capsules may have no straight part (a sphere); cylinders need a height.
        let half_height = |cx: &mut Self, hint: &str| {
            let v = cx.required(&t, "height", hint)?;
            let h = if ty == "capsule" {
                cx.non_negative(v, &t.field("height"), "m")
            } else {
                cx.positive(v, &t.field("height"), "m")
            };
            h.map(|h| h * 0.5)
        };
        match ty {
            "box" => {
                let v = self.required(&t, "size", "the full extents [x, y, z] in m")?;
                let size = self.vec3(v, &t.field("size"), "a positive number (m)", |x| x > 0.0)?;
                Some(Shape::Box { half_extents: size * 0.5 })
            }
            "sphere" => Some(Shape::Sphere { radius: radius(self)? }),
            "cylinder" => {
                let r = radius(self);
                let h = half_height(self, "the full height along local y in m");
                Some(Shape::Cylinder { radius: r?, half_height: h? })
            }
            "capsule" => {
                let r = radius(self);
                let h = half_height(self, "the length of the straight part along local y in m");
                Some(Shape::Capsule { radius: r?, half_height: h? })
            }
            _ => {
                let fv = self.required(&t, "file", "the path of an OBJ or STL file, relative to the scene file")?;
                let mut scale = Some(1.0);
                if let Some(v) = self.get(&t, "scale") {
                    scale = self.positive(v, &t.field("scale"), "a factor from file units to m");
                }
                let file = self.string(fv, &t.field("file"), "a file path (string)")?;
                if file.is_empty() {
                    self.err(VALUE, fv.span(), t.field("file"), "must be a file path, got an empty string");
                    return None;
                }
                let scale = scale?;
                let resolved = self.dir.join(file);
                match crate::mesh::load_mesh(&resolved, scale) {
                    Ok(mesh) => {
                        self.check_mesh(&mesh, &resolved, fv, &t.field("file"))?;
                        Some(Shape::Mesh(mesh))
                    }
                    Err(e) => {
                        self.err(
                            VALUE,
                            fv.span(),
                            t.field("file"),
                            format!("cannot load mesh {}: {e}", resolved.display()),
                        );
                        None
                    }
                }
            }
        }
    }

    /// Refuses a mesh whose winding number says it encloses nothing; warns about an open, inside-out
    /// or inconsistently oriented one, with the winding number statistics.
    fn check_mesh(&mut self, mesh: &tactus_core::TriMesh, path: &Path, fv: &Val<'_>, field: &str) -> Option<()> {
        let r = tactus_core::sampling::mesh_report(mesh);
        let mut defects = Vec::new();
        if r.boundary_edges > 0 {
            defects.push(format!("it is open ({} edges belong to a single triangle)", r.boundary_edges));
        }
        if r.non_manifold_edges > 0 {
            defects.push(format!("{} edges are shared by more than two triangles", r.non_manifold_edges));
        }
        if r.misoriented_edges > 0 {
            defects.push(format!("{} edges join triangles of opposite orientation", r.misoriented_edges));
        }
        if r.negative > 0 {
            defects.push(format!(
                "it is inside out (w ≈ −1 inside, signed volume {:.3e} m³: its triangles turn clockwise seen from outside)",
                r.signed_volume
            ));
        }
        if r.ambiguous * 20 > r.samples {
            defects.push(format!("its winding number is fractional at {} of {} points", r.ambiguous, r.samples));
        }
        let defects = if defects.is_empty() { String::new() } else { format!(": {}", defects.join("; ")) };
        if r.inside == 0 {
            self.err(
                VALUE,
                fv.span(),
                field,
                format!(
                    "mesh {} encloses nothing{defects}; {}, and only points with |w| > 0.5 become particles; a closed \
                     mesh has |w| ≈ 1 inside: close its holes",
                    path.display(),
                    r.winding_words()
                ),
            );
            return None;
        }
        if !r.is_clean() {
            let (line, column) = self.lines.pos(fv.span().start);
            self.warnings.push(SceneError {
                file: self.file.clone(),
                line: Some(line),
                column: Some(column),
                field: field.to_string(),
                message: format!(
                    "mesh {}{defects}; {}; points with |w| > 0.5 become particles, so check that they fill the shape meant",
                    path.display(),
                    r.winding_words()
                ),
            });
        }
        Some(())
    }

    fn material(&mut self, v: &Val<'_>, body: usize, label: &str, state: Option<MatterState>) -> Option<MaterialDesc> {
        let t = self.table(v, "[body.material]".into(), join(label, "material"), Some(body), "material".into())?;
        self.check_keys(&t, MATERIAL_KEYS);
        let mut m = MaterialDesc::default();
        let mut good = true;
        match self.required(&t, "density", "the rest density in kg/m³, a positive number") {
            Some(v) => match self.positive(v, &t.field("density"), "kg/m³") {
                Some(d) => m.density = d,
                None => good = false,
            },
            None => good = false,
        }
        if let Some(v) = self.get(&t, "viscosity") {
            match self.non_negative(v, &t.field("viscosity"), "Pa·s") {
                Some(x) => m.viscosity = x,
                None => good = false,
            }
        }
        for key in ["young_modulus", "poisson_ratio"] {
            let Some(v) = self.get(&t, key) else { continue };
            if let Some(s) = state.filter(|s| *s != MatterState::Deformable) {
                self.err(
                    VALUE,
                    v.span(),
                    t.field(key),
                    format!("`{key}` only applies to deformable bodies, and this body is {}; remove it", s.name()),
                );
                good = false;
                continue;
            }
            let x = if key == "young_modulus" {
                self.positive(v, &t.field(key), "Pa")
            } else {
                self.real(v, &t.field(key), "a number in [0, 0.5)", |x| (0.0..0.5).contains(&x))
            };
            match x {
                Some(x) if key == "young_modulus" => m.young_modulus = x,
                Some(x) => m.poisson_ratio = x,
                None => good = false,
            }
        }
        // Tearing (deformable only; the stress only with a strain): see tactus_core::elastic::tear.
        for key in ["tear_strain", "tear_stress"] {
            let Some(v) = self.get(&t, key) else { continue };
            if let Some(s) = state.filter(|s| *s != MatterState::Deformable) {
                self.err(VALUE, v.span(), t.field(key), format!("`{key}` only applies to deformable bodies (only they tear), and this body is {}; remove it", s.name()));
                good = false;
                continue;
            }
            if key == "tear_stress" && self.get(&t, "tear_strain").is_none() {
                self.err(VALUE, v.span(), t.field(key), "`tear_stress` needs `tear_strain` too (it is an extra criterion)");
                good = false;
                continue;
            }
            let unit = if key == "tear_strain" { "(a strain, dimensionless)" } else { "Pa" };
            match self.positive(v, &t.field(key), unit) {
                Some(x) if key == "tear_strain" => m.tear_strain = Some(x),
                Some(x) => m.tear_stress = Some(x),
                None => good = false,
            }
        }
        if !self.friction(&t, state, &mut m) {
            good = false;
        }
        good.then_some(m)
    }

    /// `material.friction` and `material.static_friction`: numbers ≥ 0, static ≥ kinetic, not on a fluid.
    fn friction(&mut self, t: &Table<'_, '_>, state: Option<MatterState>, m: &mut MaterialDesc) -> bool {
        let mut good = true;
        for key in ["friction", "static_friction"] {
            let Some(v) = self.get(t, key) else { continue };
            if state == Some(MatterState::Fluid) {
                let why = "fluid–solid contact is the viscosity coupling, with no Coulomb friction";
                self.err(VALUE, v.span(), t.field(key), format!("`{key}` does not apply to a fluid ({why}); remove it"));
                good = false;
                continue;
            }
            match self.non_negative(v, &t.field(key), "a friction coefficient") {
                Some(x) if key == "friction" => m.friction = x,
                Some(x) => m.static_friction = Some(x),
                None => good = false,
            }
        }
        if let (true, Some(s)) = (good, m.static_friction) {
            if s < m.friction {
                let v = self.get(t, "static_friction").expect("static_friction was read");
                let got = self.snippet(&v.span());
                let want = format!("a number ≥ material.friction ({})", m.friction);
                self.err(VALUE, v.span(), t.field("static_friction"), format!("must be {want}, got {got}"));
                good = false;
            }
        }
        good
    }

    // ---------------------------------------------------------------------------------------------
    // [output]

    fn output(&mut self, top: &Table<'_, '_>) -> OutputDesc {
        let mut out = OutputDesc::default();
        let Some(v) = self.get(top, "output") else { return out };
        let Some(t) = self.table(v, "[output]".into(), "output".into(), None, "output".into()) else {
            return out;
        };
        self.check_keys(&t, OUTPUT_KEYS);
        if let Some(v) = self.get(&t, "frame_interval") {
            let want = "a number ≥ 0 (s of simulated time; 0 = no frames)";
            if let Some(x) = self.number(v, "output.frame_interval", want) {
                if x >= 0.0 {
                    out.frame_interval = x;
                } else {
                    let got = self.snippet(&v.span());
                    self.err(VALUE, v.span(), "output.frame_interval", format!("must be {want}, got {got}"));
                }
            }
        }
        if let Some(v) = self.get(&t, "probes") {
            let want = "an array of body names, e.g. [\"probe\"]";
            let DeValue::Array(items) = v.get_ref() else {
                let got = self.describe(v);
                self.err(VALUE, v.span(), "output.probes", format!("expected {want}, got {got}"));
                return out;
            };
            // Names of bodies as written, even those with other errors, so that a probe naming one is
            // not reported as unknown.
            let known: Vec<String> = match top.map.get("body").map(|b| b.get_ref()) {
                Some(DeValue::Array(bs)) => bs
                    .iter()
                    .filter_map(|b| b.get_ref().get("name").and_then(|n| n.get_ref().as_str()).map(str::to_string))
                    .collect(),
                _ => Vec::new(),
            };
            for (i, item) in items.iter().enumerate() {
                let field = format!("output.probes[{i}]");
                let Some(name) = self.string(item, &field, "a body name (string)") else { continue };
                if !known.iter().any(|k| k == name) {
                    let list = if known.is_empty() { "(none)".to_string() } else { known.join(", ") };
                    self.err(VALUE, item.span(), field, format!("no body is named {name:?}; bodies: {list}"));
                } else if out.probes.iter().any(|p| p == name) {
                    self.err(VALUE, item.span(), field, format!("{name:?} is listed twice"));
                } else {
                    out.probes.push(name.to_string());
                }
            }
        }
        out
    }
}

/// `bodies` -> `body`, `worlds` -> `world`: the singular of a plural key, if it is known.
fn singular<'k>(word: &str, known: &[&'k str]) -> Option<&'k str> {
    let w = word.to_lowercase();
    let candidates = [w.strip_suffix("ies").map(|s| format!("{s}y")), w.strip_suffix('s').map(str::to_string)];
    candidates.into_iter().flatten().find_map(|c| known.iter().find(|k| **k == c).copied())
}

/// The known word closest to `word`, if it is a plausible typo of it.
fn did_you_mean<'k>(word: &str, known: &[&'k str]) -> Option<&'k str> {
    if word.chars().count() > 64 {
        return None;
    }
    let w = word.to_lowercase();
    known
        .iter()
        .map(|k| (edit_distance(&w, k), *k))
        .filter(|(d, k)| *d <= 2.max(k.len() / 4) && *d < k.len())
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != *cb)).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}
