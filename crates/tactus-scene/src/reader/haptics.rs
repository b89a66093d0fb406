//! The `[haptics]` table: the proxy, the device's limits, the coupling, the haptic loop and the
//! simulated user's trajectory (docs/scenes.md, docs/haptics.md), read into tactus-haptics'
//! [`HapticConfig`] (its defaults where a key is not given). A child of the reader: it uses its
//! checked value readers and error priorities.

use glam::DVec3;
use toml::de::DeValue;

use super::{did_you_mean, join, Cx, Table, Val, MISSING, VALUE};
use tactus_haptics::sim::Keyframe;
use tactus_haptics::HapticConfig;

pub(crate) const HAPTICS_KEYS: &[&str] = &[
    "proxy",
    "rate_hz",
    "watchdog_ms",
    "soft_start_ms",
    "passivity_controller",
    "gravity_compensation",
    "workspace",
    "limits",
    "coupling",
    "keyframe",
    "trajectory",
];
pub(crate) const WORKSPACE_KEYS: &[&str] = &["scale", "offset"];
pub(crate) const LIMIT_KEYS: &[&str] = &["max_force", "max_torque", "max_stiffness", "max_force_rate", "max_torque_rate"];
pub(crate) const COUPLING_KEYS: &[&str] = &["stiffness", "damping", "angular_stiffness", "angular_damping"];
pub(crate) const KEYFRAME_KEYS: &[&str] = &["time", "position", "rotation"];

use super::euler_xyz_degrees_f64;

impl Cx<'_> {
    /// `[haptics]`. `top` is the whole file; the proxy is checked against the bodies as written.
    pub(super) fn haptics(&mut self, top: &Table<'_, '_>) -> Option<HapticConfig> {
        let v = self.get(top, "haptics")?;
        let t = self.table(v, "[haptics]".into(), "haptics".into(), None, "haptics".into())?;
        self.check_keys(&t, HAPTICS_KEYS);
        let mut h = HapticConfig::new("");
        if let Some(pv) = self.required(&t, "proxy", "the name of the rigid body the device holds") {
            if let Some(name) = self.string(pv, "haptics.proxy", "a body name (string)") {
                self.check_proxy(top, pv, name);
                h.proxy = name.to_string();
            }
        }
        if let Some(v) = self.get(&t, "rate_hz") {
            if let Some(x) = self.real64(v, "haptics.rate_hz", "a number in [10, 100000] (Hz)", |x| (10.0..=100_000.0).contains(&x)) {
                h.rate_hz = x;
            }
        }
        if let Some(v) = self.get(&t, "watchdog_ms") {
            if let Some(x) = self.real64(v, "haptics.watchdog_ms", "a positive number (ms)", |x| x > 0.0) {
                h.safety.watchdog_s = x * 1e-3;
            }
        }
        if let Some(v) = self.get(&t, "soft_start_ms") {
            if let Some(x) = self.real64(v, "haptics.soft_start_ms", "a number ≥ 0 (ms)", |x| x >= 0.0) {
                h.safety.ramp_s = x * 1e-3;
            }
        }
        if let Some(v) = self.get(&t, "passivity_controller") {
            if let Some(b) = self.boolean(v, "haptics.passivity_controller") {
                h.passivity_controller = b;
            }
        }
        if let Some(v) = self.get(&t, "gravity_compensation") {
            if let Some(b) = self.boolean(v, "haptics.gravity_compensation") {
                h.gravity_compensation = b;
            }
        }
        if let Some(v) = self.get(&t, "workspace") {
            if let Some(w) = self.table(v, "[haptics.workspace]".into(), "haptics.workspace".into(), None, "haptics.workspace".into()) {
                self.check_keys(&w, WORKSPACE_KEYS);
                if let Some(v) = self.get(&w, "scale") {
                    if let Some(x) = self.real64(v, "haptics.workspace.scale", "a positive number (world m per device m)", |x| x > 0.0) {
                        h.workspace_scale = x;
                    }
                }
                if let Some(v) = self.get(&w, "offset") {
                    h.workspace_offset = self.vec3_64(v, "haptics.workspace.offset", "a number (m)");
                }
            }
        }
        if let Some(v) = self.get(&t, "limits") {
            if let Some(l) = self.table(v, "[haptics.limits]".into(), "haptics.limits".into(), None, "haptics.limits".into()) {
                self.check_keys(&l, LIMIT_KEYS);
                let units = ["N", "N·m", "N/m", "N/s", "N·m/s"];
                let mut out = [None; 5];
                for (i, key) in LIMIT_KEYS.iter().enumerate() {
                    if let Some(v) = self.get(&l, key) {
                        let field = format!("haptics.limits.{key}");
                        out[i] = self.real64(v, &field, &format!("a positive number ({})", units[i]), |x| x > 0.0);
                    }
                }
                let l = &mut h.limits;
                [l.max_force, l.max_torque, l.max_stiffness, l.max_force_rate, l.max_torque_rate] = out;
            }
        }
        if let Some(v) = self.get(&t, "coupling") {
            if let Some(c) = self.table(v, "[haptics.coupling]".into(), "haptics.coupling".into(), None, "haptics.coupling".into()) {
                self.check_keys(&c, COUPLING_KEYS);
                let units = ["N/m", "N·s/m", "N·m/rad", "N·m·s/rad"];
                let mut out = [None; 4];
                for (i, key) in COUPLING_KEYS.iter().enumerate() {
                    if let Some(v) = self.get(&c, key) {
                        let field = format!("haptics.coupling.{key}");
                        out[i] = self.real64(v, &field, &format!("a number ≥ 0 ({})", units[i]), |x| x >= 0.0);
                    }
                }
                let g = &mut h.gains;
                [g.k_t, g.b_t, g.k_r, g.b_r] = out;
            }
        }
        let keyframes = self.get(&t, "keyframe");
        let trajectory = self.get(&t, "trajectory");
        if let (Some(_), Some(tv)) = (keyframes, trajectory) {
            self.err(VALUE, tv.span(), "haptics.trajectory", "give either `trajectory` (a CSV file) or `[[haptics.keyframe]]` tables, not both");
        } else if let Some(kv) = keyframes {
            h.keyframes = self.keyframes(kv);
        } else if let Some(tv) = trajectory {
            if let Some(file) = self.string(tv, "haptics.trajectory", "a CSV file path (string)") {
                let path = self.dir.join(file);
                match std::fs::read_to_string(&path) {
                    Ok(text) => match parse_trajectory_csv(&text) {
                        Ok(keys) => h.keyframes = keys,
                        Err(m) => self.err(VALUE, tv.span(), "haptics.trajectory", format!("{}: {m}", path.display())),
                    },
                    Err(e) => self.err(VALUE, tv.span(), "haptics.trajectory", format!("cannot read {}: {e}", path.display())),
                }
            }
        }
        Some(h)
    }

    fn check_proxy(&mut self, top: &Table<'_, '_>, pv: &Val<'_>, name: &str) {
        let bodies: Vec<(String, Option<String>)> = match top.map.get("body").map(|b| b.get_ref()) {
            Some(DeValue::Array(bs)) => bs
                .iter()
                .filter_map(|b| {
                    let t = b.get_ref();
                    let n = t.get("name").and_then(|n| n.get_ref().as_str())?.to_string();
                    Some((n, t.get("state").and_then(|s| s.get_ref().as_str()).map(str::to_string)))
                })
                .collect(),
            _ => Vec::new(),
        };
        match bodies.iter().find(|(n, _)| n == name) {
            None => {
                let names: Vec<&str> = bodies.iter().map(|(n, _)| n.as_str()).collect();
                let list = if names.is_empty() { "(none)".to_string() } else { names.join(", ") };
                let mut msg = format!("no body is named {name:?}; bodies: {list}");
                if let Some(best) = did_you_mean(name, &names) {
                    msg.push_str(&format!("; did you mean {best:?}?"));
                }
                self.err(VALUE, pv.span(), "haptics.proxy", msg);
            }
            Some((_, Some(state))) if state != "rigid" && crate::reader::STATES.contains(&state.as_str()) => {
                self.err(
                    VALUE,
                    pv.span(),
                    "haptics.proxy",
                    format!("the proxy must be a rigid body, but body {name:?} is {state}; set its `state = \"rigid\"`"),
                );
            }
            _ => {}
        }
    }

    fn keyframes(&mut self, v: &Val<'_>) -> Vec<Keyframe> {
        let DeValue::Array(items) = v.get_ref() else {
            let got = self.describe(v);
            self.err(VALUE, v.span(), "haptics.keyframe", format!("expected `[[haptics.keyframe]]` tables (double brackets), got {got}"));
            return Vec::new();
        };
        let mut out: Vec<Keyframe> = Vec::new();
        for (i, item) in items.iter().enumerate() {
            let field = format!("haptics.keyframe[{i}]");
            let Some(k) = self.table(item, "[[haptics.keyframe]]".into(), field.clone(), None, field.clone()) else { continue };
            self.check_keys(&k, KEYFRAME_KEYS);
            let time = self
                .required(&k, "time", "the time of the keyframe in s, ≥ 0")
                .and_then(|tv| self.real64(tv, &join(&field, "time"), "a number ≥ 0 (s)", |x| x >= 0.0).map(|x| (x, tv)));
            let position = self.required(&k, "position", "the target position [x, y, z] of the proxy in m").and_then(|pv| self.vec3_64(pv, &join(&field, "position"), "a number (m)"));
            let rotation = match self.get(&k, "rotation") {
                Some(rv) => self.vec3_64(rv, &join(&field, "rotation"), "a number (degrees)"),
                None => Some(DVec3::ZERO),
            };
            let (Some((time, tv)), Some(position), Some(rotation)) = (time, position, rotation) else { continue };
            if let Some(prev) = out.last() {
                if time <= prev.time {
                    self.err(
                        VALUE,
                        tv.span(),
                        join(&field, "time"),
                        format!("keyframe times must increase, but {time} s follows {} s", prev.time),
                    );
                    continue;
                }
            }
            out.push(Keyframe { time, position, orientation: euler_xyz_degrees_f64(rotation) });
        }
        if items.is_empty() {
            self.err(MISSING, v.span(), "haptics.keyframe", "needs at least one `[[haptics.keyframe]]`");
        }
        out
    }
}

/// A trajectory CSV: `time, x, y, z, rx, ry, rz` per line (s, m, XYZ Euler degrees); a first line that
/// is not numbers is a header; `#` lines are comments; times increase.
pub fn parse_trajectory_csv(text: &str) -> Result<Vec<Keyframe>, String> {
    let mut keys: Vec<Keyframe> = Vec::new();
    let mut first = true;
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let nums: Result<Vec<f64>, _> = line.split(',').map(|f| f.trim().parse::<f64>()).collect();
        let header = std::mem::replace(&mut first, false);
        let nums = match nums {
            Ok(v) => v,
            Err(_) if header => continue,
            Err(_) => return Err(format!("line {}: expected numbers time, x, y, z, rx, ry, rz", n + 1)),
        };
        if nums.len() != 7 {
            return Err(format!("line {}: expected 7 columns time, x, y, z, rx, ry, rz, got {}", n + 1, nums.len()));
        }
        if nums.iter().any(|x| !x.is_finite()) {
            return Err(format!("line {}: values must be finite", n + 1));
        }
        if let Some(prev) = keys.last() {
            if nums[0] <= prev.time {
                return Err(format!("line {}: times must increase, but {} s follows {} s", n + 1, nums[0], prev.time));
            }
        }
        keys.push(Keyframe {
            time: nums[0],
            position: DVec3::new(nums[1], nums[2], nums[3]),
            orientation: euler_xyz_degrees_f64(DVec3::new(nums[4], nums[5], nums[6])),
        });
    }
    if keys.is_empty() {
        return Err("no keyframes in the file".into());
    }
    Ok(keys)
}
