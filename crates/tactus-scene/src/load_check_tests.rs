//! Tests of the load-time checks (issue 9, docs/reliability.md): the particle and memory budget, the step
//! bound, a speed of sound too small, overlapping bodies, shells thicker than their shape, meshes that are
//! open, inside out or enclose nothing, and names and tables written wrong.

use std::path::{Path, PathBuf};

use tactus_core::checks::{self, BYTES_PER_PARTICLE};
use tactus_core::Limits;

use crate::limits::{limits_for, Overrides};
use crate::test_support::{bad, ok};
use crate::{parse, Scene, SceneError};

/// The 1-based line of the first line of `src` containing `needle`.
fn line_of(src: &str, needle: &str) -> usize {
    src.lines().position(|l| l.contains(needle)).unwrap_or_else(|| panic!("{needle:?} not in the scene")) + 1
}

#[track_caller]
fn build_error(scene: &Scene) -> SceneError {
    match scene.build() {
        Ok(_) => panic!("expected a build error"),
        Err(e) => e,
    }
}

/// A ground, a jelly on it and a rigid probe at `probe_y` (its centre; the jelly's top is at y = 0.1).
fn press(probe_y: f32, extra_probe_keys: &str) -> String {
    format!(
        r#"[world]
spacing = 0.02
duration = 0.1
domain = {{ min = [-0.5, -0.2, -0.5], max = [0.5, 0.8, 0.5] }}

[[body]]
name = "ground"
state = "static"
shape = {{ type = "box", size = [0.32, 0.04, 0.32] }}
position = [0.0, -0.02, 0.0]
material = {{ density = 1000 }}

[[body]]
name = "jelly"
state = "deformable"
shape = {{ type = "box", size = [0.2, 0.1, 0.2] }}
position = [0.0, 0.05, 0.0]
material = {{ density = 1000, viscosity = 0.5, young_modulus = 3.0e4, poisson_ratio = 0.3 }}

[[body]]
name = "probe"
state = "rigid"
shape = {{ type = "box", size = [0.06, 0.06, 0.06] }}
position = [0.01, {probe_y}, 0.01]
{extra_probe_keys}
material = {{ density = 1000 }}
"#
    )
}

// -------------------------------------------------------------------------------------------------
// Budget

/// Two fluid boxes of 262³ = 17,984,728 particles each (spacing 0.01, 2.62 m on a side).
fn two_big_boxes() -> String {
    let body = |name: &str, x: f32| {
        format!(
            "[[body]]\nname = \"{name}\"\nstate = \"fluid\"\nshape = {{ type = \"box\", size = [2.62, 2.62, 2.62] }}\n\
             position = [{x}, 0, 0]\nmaterial = {{ density = 1000 }}\n\n"
        )
    };
    format!(
        "[world]\nspacing = 0.01\ndomain = {{ min = [-5, -5, -5], max = [5, 5, 5] }}\n\n{}{}",
        body("a", -1.5),
        body("b", 1.5)
    )
}

#[test]
fn the_estimate_is_the_lattice_count_of_a_box() {
    let s = ok(&two_big_boxes());
    let e = checks::estimate(&s.desc);
    assert_eq!(e.per_body, vec![262 * 262 * 262; 2]);
    assert_eq!(e.bytes, checks::BYTES_BASE + 2 * 262 * 262 * 262 * BYTES_PER_PARTICLE[0]);
}

#[test]
fn a_scene_over_the_memory_budget_is_refused_before_sampling() {
    let mut s = ok(&two_big_boxes());
    // A 16 GiB machine: the budget is 8 GiB, the scene needs ~20 GiB.
    s.limits = limits_for(Some(16 << 30), Overrides::default());
    let e = build_error(&s);
    assert_eq!(e.field, "world.spacing", "{e}");
    assert_eq!(e.line, Some(2), "{e}");
    for part in ["35,969,456 particles", "\"a\" 17,984,728", "\"b\" 17,984,728", "8.0 GiB", "50% of the 16.0 GiB of physical memory", "--max-particles"] {
        assert!(e.message.contains(part), "{part:?} not in: {e}");
    }
    // A particle budget instead (--max-particles): refused below the count, accepted above it (checked
    // without building: that would sample the 36 million particles).
    s.limits = limits_for(Some(16 << 30), Overrides { max_particles: Some(30_000_000), max_steps: None });
    let e = build_error(&s);
    assert!(e.message.contains("more than the budget of 30,000,000 particles"), "{e}");
    let raised = limits_for(Some(16 << 30), Overrides { max_particles: Some(36_000_000), max_steps: None });
    assert!(checks::check_budget(&s.desc, &raised).is_ok());
    // A machine with enough memory takes it too.
    assert!(checks::check_budget(&s.desc, &limits_for(Some(64 << 30), Overrides::default())).is_ok());
}

#[test]
fn the_default_budget_is_half_the_physical_memory() {
    let l = limits_for(Some(10 << 30), Overrides::default());
    assert_eq!(l.max_memory.as_ref().map(|m| m.0), Some(5 << 30));
    assert_eq!(l.max_particles, None);
    assert_eq!(l.max_steps, 100_000_000);
    let unknown = limits_for(None, Overrides::default());
    assert!(unknown.max_memory.unwrap().1.contains("assumed"));
    // This machine's memory is read.
    if cfg!(target_os = "linux") {
        assert!(crate::limits::physical_memory().is_some_and(|m| m > 1 << 28));
    }
}

// -------------------------------------------------------------------------------------------------
// Steps and the speed of sound

#[test]
fn a_run_that_would_not_end_is_refused_naming_the_material() {
    let src = press(0.15, "").replace("viscosity = 0.5,", "viscosity = 1e30,");
    let s = ok(&src);
    let e = build_error(&s);
    assert_eq!(e.field, "body \"jelly\".material.viscosity", "{e}");
    assert_eq!(e.line, Some(line_of(&src, "viscosity = 1e30")), "{e}");
    assert!(e.message.contains("more than the bound of 1e8"), "{e}");
    assert!(e.message.contains("viscosity of body \"jelly\""), "{e}");
    assert!(e.message.contains("--max-steps"), "{e}");

    // A dt set too small: the error points at dt; a raised bound lets it through.
    let src = press(0.15, "").replace("spacing = 0.02", "spacing = 0.02\ndt = 1e-9");
    let mut s = ok(&src);
    let e = build_error(&s);
    assert_eq!((e.field.as_str(), e.line), ("world.dt", Some(3)), "{e}");
    assert!(e.message.contains("1.00e8 steps"), "{e}");
    s.limits = Limits { max_steps: 200_000_000, ..s.limits.clone() };
    assert!(s.build().is_ok());
}

#[test]
fn a_speed_of_sound_too_small_for_the_scene_is_refused_at_load() {
    // Moving particles from y = 0.01 (the jelly) to 0.17 (the probe), plus a spacing: free fall over
    // 0.18 m reaches sqrt(2 · 9.81 · 0.18) = 1.88 m/s.
    let src = press(0.15, "").replace("duration = 0.1", "duration = 0.1\nsolver = { speed_of_sound = 1.5 }");
    let e = build_error(&ok(&src));
    assert_eq!((e.field.as_str(), e.line), ("world.solver.speed_of_sound", Some(line_of(&src, "speed_of_sound"))), "{e}");
    assert!(e.message.contains("below the speed this scene reaches, 1.88 m/s (free fall over the 0.180 m"), "{e}");
    // A fast initial velocity sets it instead.
    let src = press(0.15, "velocity = [0, -5, 0]").replace("duration = 0.1", "duration = 0.1\nsolver = { speed_of_sound = 4 }");
    let e = build_error(&ok(&src));
    assert!(e.message.contains("5.00 m/s (the initial speed of body \"probe\")"), "{e}");
    // Above it: builds.
    let src = press(0.15, "").replace("duration = 0.1", "duration = 0.1\nsolver = { speed_of_sound = 2.5 }");
    assert!(ok(&src).build().is_ok());
}

// -------------------------------------------------------------------------------------------------
// Overlaps

#[test]
fn overlapping_bodies_are_refused_with_both_names_and_the_depth() {
    // The probe (0.06 m cube) sunk into the jelly, centre at y = 0.06: its particles down to y = 0.04 lie
    // up to 0.04 m (two spacings) inside the jelly.
    let src = press(0.06, "");
    let e = build_error(&ok(&src));
    assert_eq!(e.field, "body \"probe\".position", "{e}");
    assert_eq!(e.line, Some(line_of(&src, "position = [0.01, 0.06")), "{e}");
    assert!(e.message.contains("body \"probe\" overlaps body \"jelly\" by 0.0400 m"), "{e}");
    assert!(e.message.contains("allow_overlap = true"), "{e}");

    // Sunk by 0.7 spacings (the shapes overlap by 0.014 m): its lowest particles are 0.004 m inside.
    let e = build_error(&ok(&press(0.116, "")));
    assert!(e.message.contains("by 0.0040 m"), "{e}");
    // Resting on it (shapes touching), and just above: no overlap.
    assert!(ok(&press(0.13, "")).build().is_ok());
    assert!(ok(&press(0.135, "")).build().is_ok());
    // Sunk by less than 0.6 spacings: the particles are not inside the jelly.
    assert!(ok(&press(0.12, "")).build().is_ok());

    // allow_overlap on either body lets it through.
    assert!(ok(&press(0.06, "allow_overlap = true")).build().is_ok());
    let src = press(0.06, "").replacen("name = \"jelly\"", "name = \"jelly\"\nallow_overlap = true", 1);
    assert!(ok(&src).build().is_ok());
    assert_eq!(ok(&src).allow_overlap, vec![false, true, false]);
    // It is a boolean.
    let src = press(0.06, "allow_overlap = \"yes\"");
    let e = bad(&src);
    assert_eq!(e.field, "body \"probe\".allow_overlap", "{e}");
    assert!(e.message.contains("expected true or false"), "{e}");
}

#[test]
fn contents_of_a_tank_and_touching_curved_bodies_do_not_overlap() {
    // A closed tank full of water, a ball resting in it touching the floor, rotated: no overlap.
    let src = r#"[world]
spacing = 0.02
[[body]]
name = "tank"
state = "static"
shape = { type = "box", size = [0.52, 0.52, 0.52] }
shell = 0.06
[[body]]
name = "water"
state = "fluid"
shape = { type = "box", size = [0.4, 0.2, 0.4] }
position = [0, -0.1, 0]
material = { density = 1000 }
[[body]]
name = "ball"
state = "rigid"
shape = { type = "sphere", radius = 0.073 }
position = [0.05, 0.073, 0.03]
rotation = [10, 20, 30]
material = { density = 500 }
[[body]]
name = "rod"
state = "rigid"
shape = { type = "capsule", radius = 0.03, height = 0.1 }
position = [-0.1, 0.13, -0.1]
rotation = [0, 0, 90]
material = { density = 500 }
"#
    .replace("shell = 0.06\n", "shell = 0.06\nmaterial = { density = 1000 }\n");
    let s = ok(&src);
    s.build().unwrap_or_else(|e| panic!("{e}"));
}

// -------------------------------------------------------------------------------------------------
// Shells

#[test]
fn a_shell_thicker_than_its_shape_is_an_error() {
    let src = press(0.15, "").replacen(
        "shape = { type = \"box\", size = [0.32, 0.04, 0.32] }",
        "shape = { type = \"box\", size = [0.32, 0.04, 0.32] }\nshell = 0.03",
        1,
    );
    let e = build_error(&ok(&src));
    assert_eq!((e.field.as_str(), e.line), ("body \"ground\".shell", Some(line_of(&src, "shell = 0.03"))), "{e}");
    assert!(e.message.contains("as thick as the shape itself (the box is 0.04 m thick on y, half of it 0.02 m)"), "{e}");
    assert!(e.message.contains("thinner than 0.02 m"), "{e}");
    // Spheres: the radius.
    let src = src.replace("shell = 0.03", "shell = 0.2").replacen(
        "shape = { type = \"box\", size = [0.32, 0.04, 0.32] }",
        "shape = { type = \"sphere\", radius = 0.15 }",
        1,
    );
    let e = build_error(&ok(&src));
    assert!(e.message.contains("the sphere's radius is 0.15 m"), "{e}");
}

// -------------------------------------------------------------------------------------------------
// Meshes

struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("tactus-scene-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        TempDir(d)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A cube of side 2 as OBJ quads; `faces` of its six (outward), each reversed when `flip`.
fn cube_obj(faces: usize, flip: bool) -> String {
    let mut s = String::new();
    for i in 0..8 {
        let c = |b: u32| if i & b != 0 { 1 } else { -1 };
        s.push_str(&format!("v {} {} {}\n", c(1), c(2), c(4)));
    }
    let quads = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
    for q in quads.iter().take(faces) {
        let mut q = q.map(|v| v + 1);
        if flip {
            q.reverse();
        }
        s.push_str(&format!("f {} {} {} {}\n", q[0], q[1], q[2], q[3]));
    }
    s
}

fn mesh_scene(dir: &Path, obj: &str) -> (String, PathBuf) {
    std::fs::write(dir.join("m.obj"), obj).unwrap();
    let src = "[world]\nspacing = 0.02\n\n[[body]]\nname = \"thing\"\nstate = \"static\"\n\
               shape = { type = \"mesh\", file = \"m.obj\", scale = 0.1 }\nmaterial = { density = 1000 }\n"
        .to_string();
    (src, dir.join("scene.toml"))
}

#[test]
fn meshes_open_inside_out_or_enclosing_nothing() {
    let dir = TempDir::new("meshcheck");
    // Closed and outward: no warning.
    let (src, p) = mesh_scene(&dir.0, &cube_obj(6, false));
    let s = parse(&src, &p).unwrap();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);

    // One face missing: sampled (|w| > 0.5 inside), with a warning giving the statistics.
    let (src, p) = mesh_scene(&dir.0, &cube_obj(5, false));
    let s = parse(&src, &p).unwrap();
    assert_eq!(s.warnings.len(), 1);
    let w = &s.warnings[0];
    assert_eq!((w.line, w.field.as_str()), (Some(7), "body \"thing\".shape.file"), "{w}");
    assert!(w.message.contains("it is open (4 edges belong to a single triangle)"), "{w}");
    assert!(w.message.contains("winding number at 4096 points of its bounding box: 4096 inside"), "{w}");
    assert!(s.build().is_ok());

    // Inside out: tolerated, with a warning.
    let (src, p) = mesh_scene(&dir.0, &cube_obj(6, true));
    let s = parse(&src, &p).unwrap();
    assert_eq!(s.warnings.len(), 1);
    assert!(s.warnings[0].message.contains("it is inside out"), "{}", s.warnings[0]);
    assert!(s.warnings[0].message.contains("range [-1.00, -1.00]"), "{}", s.warnings[0]);

    // Every face twice, once each way (a doubled export): the winding number is 0 everywhere: refused.
    let faces: String = cube_obj(6, true).lines().filter(|l| l.starts_with('f')).map(|l| format!("{l}\n")).collect();
    let (src, p) = mesh_scene(&dir.0, &(cube_obj(6, false) + &faces));
    let e = parse(&src, &p).unwrap_err();
    assert_eq!((e.line, e.field.as_str()), (Some(7), "body \"thing\".shape.file"), "{e}");
    assert!(e.message.contains("encloses nothing"), "{e}");
    assert!(e.message.contains("0 inside (|w| > 0.5)"), "{e}");

    // A flat square: nothing inside.
    let (src, p) = mesh_scene(&dir.0, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n");
    let e = parse(&src, &p).unwrap_err();
    assert!(e.message.contains("encloses nothing") && e.message.contains("bounding box is flat"), "{e}");
}

// -------------------------------------------------------------------------------------------------
// Names and tables

#[test]
fn empty_names_and_bodies_tables_are_explained() {
    let src = press(0.15, "").replacen("name = \"jelly\"", "name = \"\"", 1);
    let e = bad(&src);
    assert_eq!((e.field.as_str(), e.line), ("body[1].name", Some(line_of(&src, "name = \"\""))), "{e}");
    assert!(e.message.contains("got an empty string"), "{e}");
    let src = press(0.15, "").replacen("name = \"jelly\"", "name = \" \t \"", 1);
    let e = bad(&src);
    assert!(e.message.contains("got only whitespace \" \\t \""), "{e}");

    let src = press(0.15, "").replace("[[body]]", "[[bodies]]");
    let e = bad(&src);
    assert_eq!((e.field.as_str(), e.line), ("bodies", Some(6)), "{e}");
    assert!(e.message.contains("did you mean [[body]]?"), "{e}");
    let e = bad(&press(0.15, "").replace("[world]", "[worlds]"));
    assert!(e.message.contains("did you mean [world]?"), "{e}");
}
