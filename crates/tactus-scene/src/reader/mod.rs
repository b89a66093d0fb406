//! TOML text -> `SceneDesc` + `OutputDesc` + haptic configuration, checking every key and value
//! against the format (docs/scenes.md) and remembering where every value was written.
//!
//! Here: the parse, the error plumbing, the top level, `[world]` and `[output]`. The typed value
//! getters are in [`values`], `[[body]]` in [`body`], `[haptics]` in [`haptics`].

use std::collections::HashMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use glam::{Quat, Vec3};
use tactus_core::{MatterState, SceneDesc, WorldDesc};
use toml::de::{DeTable, DeValue};
use toml::Spanned;

use crate::{OutputDesc, SceneError};

mod body;
mod haptics;
mod values;

pub use haptics::parse_trajectory_csv;

type Val<'i> = Spanned<DeValue<'i>>;

/// 1-based (line, column) in characters.
pub(crate) type Pos = (usize, usize);

pub(crate) const TOP_KEYS: &[&str] = &["world", "output", "body", "haptics"];
pub(crate) const WORLD_KEYS: &[&str] = &["gravity", "spacing", "dt", "duration", "domain", "solver", "settle"];
pub(crate) const SETTLE_KEYS: &[&str] = &["duration"];
pub(crate) const SOLVER_KEYS: &[&str] =
    &["support_radius", "speed_of_sound", "cfl", "max_speed", "density_diffusion", "pressure", "max_density_error", "max_divergence_error", "elastic_substeps"];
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
/// Bodies' `rotation` (f32, rounded from [`euler_xyz_degrees_f64`]).
pub fn euler_xyz_degrees(angles: Vec3) -> Quat {
    euler_xyz_degrees_f64(angles.as_dvec3()).as_quat()
}

/// [`euler_xyz_degrees`] in f64: the one definition (the haptics' workspace rotation uses it directly).
pub fn euler_xyz_degrees_f64(a: glam::DVec3) -> glam::DQuat {
    let [x, y, z] = a.to_array().map(f64::to_radians);
    glam::DQuat::from_rotation_z(z) * glam::DQuat::from_rotation_y(y) * glam::DQuat::from_rotation_x(x)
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
    pub haptics: Option<tactus_haptics::HapticConfig>,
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
        Some(mut bodies) if cx.errors.is_empty() => Ok(Parsed {
            desc: {
                // `[output] probes` declare their bodies probes (the forces on a static one are computed).
                for b in bodies.iter_mut() {
                    b.probe = output.probes.contains(&b.name);
                }
                SceneDesc { world, bodies }
            },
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
}

impl Cx<'_> {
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
        if let Some(v) = self.get(&t, "settle") {
            self.settle(v, &mut w);
        }
        w
    }

    /// `world.settle = { duration = T }`: the settled start (tactus_core::settle).
    fn settle(&mut self, v: &Val<'_>, w: &mut WorldDesc) {
        let Some(t) = self.table(v, "[world.settle]".into(), "world.settle".into(), None, "world.settle".into()) else {
            return;
        };
        self.check_keys(&t, SETTLE_KEYS);
        if let Some(v) = self.required(&t, "duration", "the settling time before t = 0 in s, a positive number") {
            if let Some(d) = self.positive(v, "world.settle.duration", "s") {
                w.settle = Some(tactus_core::SettleDesc { duration: d });
            }
        }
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
            // (0, MAX_CFL]; the build also holds it to the margin below the kernel's acoustic bound.
            let want = format!("a number in (0, {}]", tactus_core::MAX_CFL);
            if let Some(c) = self.real(v, "world.solver.cfl", &want, |x| x > 0.0 && x <= tactus_core::MAX_CFL as f64) {
                s.cfl = c;
            }
        }
        if let Some(v) = self.get(&t, "max_speed") {
            s.max_speed = self.positive(v, "world.solver.max_speed", "m/s");
        }
        let diffusion = self.get(&t, "density_diffusion");
        if let Some(v) = diffusion {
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
        // Density diffusion is on by default for the weakly compressible solver; DFSPH solves for the
        // density and does not use it (build), so setting both is a mistake to name.
        if let Some(v) = diffusion.filter(|_| s.pressure == tactus_core::PressureSolver::Dfsph && s.density_diffusion > 0.0) {
            self.err(
                VALUE,
                v.span(),
                "world.solver.density_diffusion",
                format!("density diffusion is for the weakly compressible solver; with pressure = \"dfsph\" the density is solved for, remove it (got {})", s.density_diffusion),
            );
        }
        if let Some(v) = self.get(&t, "elastic_substeps") {
            let max = tactus_core::MAX_ELASTIC_SUBSTEPS as f64;
            let want = format!("a whole number from 1 to {max} (sub-steps of the elastic force per step; 1: none)");
            if let Some(k) = self.real(v, "world.solver.elastic_substeps", &want, |x| x.fract() == 0.0 && (1.0..=max).contains(&x)) {
                s.elastic_substeps = k as u32;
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

