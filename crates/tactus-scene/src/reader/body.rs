//! `[[body]]` tables: name, state, shape (and mesh files), pose, velocity, colour and material.

use std::collections::HashMap;
use std::path::Path;

use glam::Vec3;
use tactus_core::{BodyDesc, FillDesc, MaterialDesc, MatterState, Shape};
use toml::de::DeValue;

use crate::SceneError;

use super::{default_color, did_you_mean, euler_xyz_degrees, join, Cx, Table, Val, BODY_KEYS, MATERIAL_KEYS, MISSING, SHAPE_TYPES, STATES, VALUE};

impl Cx<'_> {
    /// One entry per `[[body]]`; `None` where the body had errors.
    pub(super) fn bodies(&mut self, top: &Table<'_, '_>) -> Vec<Option<BodyDesc>> {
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
            // Set from `[output] probes` once the bodies are read.
            probe: false,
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
        let r = tactus_core::geometry::mesh_report(mesh);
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
        // Tearing (deformable only; the stress only with a strain): see the tearing of tactus-core (solver/elastic.rs).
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
}
