//! Unit tests: example scenes, exact error places, Euler angles, mesh paths, build error mapping.

use std::path::{Path, PathBuf};

use glam::Vec3;
use tactus_core::{BuildError, MatterState, Shape};

use crate::test_support::{bad, check, ok};
use crate::{load, parse};

pub(crate) const BASE: &str = r#"[world]
spacing = 0.02

[[body]]
name = "water"
state = "fluid"
shape = { type = "box", size = [0.4, 0.2, 0.4] }

[body.material]
density = 1000.0
viscosity = 0.05

[[body]]
name = "ball"
state = "rigid"
shape = { type = "sphere", radius = 0.05 }
position = [0.0, 0.5, 0.0]
material = { density = 500 }
"#;

fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes")
}

pub(crate) fn example_scenes() -> Vec<(PathBuf, String)> {
    let mut out: Vec<(PathBuf, String)> = std::fs::read_dir(scenes_dir())
        .expect("scenes/ exists")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            (p, text)
        })
        .collect();
    out.sort();
    out
}

// -------------------------------------------------------------------------------------------------
// Valid scenes

#[test]
fn every_example_scene_parses() {
    let scenes = example_scenes();
    assert!(scenes.len() >= 3, "expected the example scenes, found {}", scenes.len());
    for (p, _) in &scenes {
        let scene = load(p).unwrap_or_else(|e| panic!("{e}"));
        assert!(!scene.desc.bodies.is_empty());
        for probe in &scene.output.probes {
            assert!(scene.desc.bodies.iter().any(|b| &b.name == probe));
        }
    }
    for name in ["dam-break.toml", "sphere-on-jelly.toml", "multistate.toml"] {
        assert!(scenes.iter().any(|(p, _)| p.ends_with(name)), "missing scenes/{name}");
    }
}

/// The ```toml blocks of docs/scenes.md.
pub(crate) fn doc_toml_blocks() -> Vec<String> {
    let doc = include_str!("../../../docs/scenes.md");
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in doc.lines() {
        match &mut current {
            None if line.trim() == "```toml" => current = Some(String::new()),
            Some(_) if line.trim() == "```" => blocks.push(current.take().unwrap()),
            Some(block) => {
                block.push_str(line);
                block.push('\n');
            }
            None => {}
        }
    }
    blocks
}

#[test]
fn complete_examples_in_the_docs_parse() {
    let blocks = doc_toml_blocks();
    let complete: Vec<&String> = blocks.iter().filter(|b| b.contains("[world]")).collect();
    assert!(complete.len() >= 2);
    for block in complete {
        ok(block);
    }
}

/// Number of lattice points of a box at `spacing` (the sampler's rule: round(size / spacing) per axis).
fn box_count(shape: &Shape, spacing: f32) -> usize {
    let Shape::Box { half_extents } = shape else { panic!("not a box") };
    (*half_extents * 2.0 / spacing).round().to_array().iter().map(|&n| n as usize).product()
}

#[test]
fn example_scenes_match_their_descriptions() {
    let dam = load(&scenes_dir().join("dam-break.toml")).unwrap();
    let water = dam.desc.bodies.iter().find(|b| b.state == MatterState::Fluid).unwrap();
    assert_eq!(box_count(&water.shape, dam.desc.world.spacing), 8000);
    assert_eq!(dam.desc.world.spacing, 0.02);
    let tank = dam.desc.bodies.iter().find(|b| b.name == "tank").unwrap();
    // A closed tank (the lid keeps splashes in the domain) with walls at least three spacings thick.
    assert!(!tank.fill.open_top && tank.fill.shell_thickness.unwrap() >= 3.0 * 0.02 - 1e-6);

    let jelly = load(&scenes_dir().join("sphere-on-jelly.toml")).unwrap();
    let states: Vec<MatterState> = jelly.desc.bodies.iter().map(|b| b.state).collect();
    assert_eq!(states, [MatterState::Static, MatterState::Deformable, MatterState::Rigid]);
    let block = &jelly.desc.bodies[1];
    assert_eq!((block.material.young_modulus, block.material.poisson_ratio), (5.0e4, 0.3));
    let Shape::Box { half_extents } = jelly.desc.bodies[0].shape else { panic!() };
    assert!(half_extents.y * 2.0 >= 3.0 * 0.02 - 1e-6, "ground at least 3 spacings thick");

    let multi = load(&scenes_dir().join("multistate.toml")).unwrap();
    for s in [MatterState::Fluid, MatterState::Deformable, MatterState::Rigid] {
        assert!(multi.desc.bodies.iter().any(|b| b.state == s));
    }
    assert_eq!(multi.output.probes, ["probe"]);
    assert_eq!(multi.desc.bodies.iter().find(|b| b.name == "probe").unwrap().state, MatterState::Rigid);
}

#[test]
fn defaults() {
    let s = ok(BASE);
    let w = &s.desc.world;
    assert_eq!(w.gravity, Vec3::new(0.0, -9.81, 0.0));
    assert_eq!(w.dt, None);
    assert_eq!(w.duration, 1.0);
    assert_eq!((w.domain_min, w.domain_max), (Vec3::splat(-10.0), Vec3::splat(10.0)));
    assert_eq!(w.solver, tactus_core::SolverDesc::default());
    assert_eq!(s.output, crate::OutputDesc { frame_interval: 0.05, probes: vec![] });
    let water = &s.desc.bodies[0];
    assert_eq!(water.shape, Shape::Box { half_extents: Vec3::new(0.2, 0.1, 0.2) });
    assert_eq!(water.color, crate::default_color(MatterState::Fluid));
    assert_eq!(water.material.viscosity, 0.05);
    assert_eq!(water.fill, tactus_core::FillDesc::default());
    let ball = &s.desc.bodies[1];
    assert_eq!(ball.material.density, 500.0, "integers are accepted as floats");
    assert_eq!(ball.material.viscosity, tactus_core::MaterialDesc::default().viscosity);
    assert_eq!(ball.position, Vec3::new(0.0, 0.5, 0.0));
    assert_eq!(ball.rotation, glam::Quat::IDENTITY);
    assert_eq!(s.path, PathBuf::from("scenes/test.toml"));
}

#[test]
fn all_keys() {
    let src = r#"
[world]
gravity = [0, -10, 0]
spacing = 1e-2
dt = 1e-4
duration = 3
domain = { min = [-1, -0.5, -1], max = [1, 2, 1] }

[world.solver]
support_radius = 0.025
speed_of_sound = 25
cfl = 1
max_speed = 30.0
density_diffusion = 0.2

[output]
frame_interval = 0
probes = ["cup", "bar"]

[[body]]
name = "cup"
state = "static"
shape = { type = "cylinder", radius = 0.2, height = 0.3 }
shell = 0.03
open_top = true
color = [1, 0, 0.5]
material = { density = 2000, viscosity = 0 }

[[body]]
name = "jelly"
state = "deformable"
shape.type = "capsule"
shape.radius = 0.1
shape.height = 0.4
rotation = [0, 0, 90]
velocity = [1, 2, 3]
angular_velocity = [0, 1, 0]

[body.material]
density = 1_000
viscosity = 2.5
young_modulus = 5.0e4
poisson_ratio = 0.0

[[body]]
name = "bar"
state = "rigid"

[body.shape]
type = "box"
size = [0.1, 0.2, 0.3]

[body.material]
density = 0x10
"#;
    let s = ok(src);
    let w = &s.desc.world;
    assert_eq!(w.gravity, Vec3::new(0.0, -10.0, 0.0));
    assert_eq!((w.spacing, w.dt, w.duration), (0.01, Some(1e-4), 3.0));
    assert_eq!((w.domain_min, w.domain_max), (Vec3::new(-1.0, -0.5, -1.0), Vec3::new(1.0, 2.0, 1.0)));
    assert_eq!(w.solver.support_radius, Some(0.025));
    assert_eq!(w.solver.speed_of_sound, Some(25.0));
    assert_eq!(w.solver.cfl, 1.0);
    assert_eq!(w.solver.max_speed, Some(30.0));
    assert_eq!(w.solver.density_diffusion, 0.2);
    assert_eq!(s.output.frame_interval, 0.0);
    assert_eq!(s.output.probes, ["cup", "bar"]);
    let [cup, jelly, bar] = &s.desc.bodies[..] else { panic!() };
    assert_eq!(cup.shape, Shape::Cylinder { radius: 0.2, half_height: 0.15 });
    assert_eq!(cup.fill.shell_thickness, Some(0.03));
    assert!(cup.fill.open_top);
    assert_eq!(cup.color, [1.0, 0.0, 0.5]);
    assert_eq!(jelly.shape, Shape::Capsule { radius: 0.1, half_height: 0.2 });
    assert_eq!(jelly.velocity, Vec3::new(1.0, 2.0, 3.0));
    assert_eq!(jelly.angular_velocity, Vec3::Y);
    assert_eq!(jelly.material.density, 1000.0);
    assert_eq!(jelly.material.young_modulus, 5.0e4);
    assert_eq!(jelly.material.poisson_ratio, 0.0);
    assert_eq!(jelly.color, crate::default_color(MatterState::Deformable));
    assert!((jelly.rotation * Vec3::X - Vec3::Y).length() < 1e-6);
    assert_eq!(bar.shape, Shape::Box { half_extents: Vec3::new(0.05, 0.1, 0.15) });
    assert_eq!(bar.material.density, 16.0);
}

// -------------------------------------------------------------------------------------------------
// Euler angles

#[test]
fn euler_convention_is_x_then_y_then_z() {
    let q = |x: f32, y: f32, z: f32| crate::euler_xyz_degrees(Vec3::new(x, y, z));
    let close = |a: Vec3, b: Vec3| (a - b).length() < 1e-6;
    // Single axes, right-handed.
    assert!(close(q(90.0, 0.0, 0.0) * Vec3::Y, Vec3::Z));
    assert!(close(q(0.0, 90.0, 0.0) * Vec3::Z, Vec3::X));
    assert!(close(q(0.0, 0.0, 90.0) * Vec3::X, Vec3::Y));
    // X first, then Y: y -> z (about x) -> x (about y).
    assert!(close(q(90.0, 90.0, 0.0) * Vec3::Y, Vec3::X));
    // Y first then Z: z -> x (about y) -> y (about z).
    assert!(close(q(0.0, 90.0, 90.0) * Vec3::Z, Vec3::Y));
    // All three, against the explicit product.
    let (x, y, z) = (10f32.to_radians(), 20f32.to_radians(), 30f32.to_radians());
    let expected = glam::Quat::from_rotation_z(z) * glam::Quat::from_rotation_y(y) * glam::Quat::from_rotation_x(x);
    assert!(q(10.0, 20.0, 30.0).abs_diff_eq(expected, 1e-6));
    // ... and glam's intrinsic ZYX, which is the same thing.
    assert!(q(10.0, 20.0, 30.0).abs_diff_eq(glam::Quat::from_euler(glam::EulerRot::ZYX, z, y, x), 1e-6));

    // Through the file.
    let s = ok(&BASE.replace("position = [0.0, 0.5, 0.0]", "rotation = [90, 90, 0]"));
    assert!(close(s.desc.bodies[1].rotation * Vec3::Y, Vec3::X));
}

// -------------------------------------------------------------------------------------------------
// Errors: exact line, field and message

#[test]
fn display_of_a_body_error() {
    let e = bad(&BASE.replace("density = 1000.0", "density = -3"));
    assert_eq!(e.to_string(), "scenes/test.toml:10:11: body \"water\" field `material.density`: must be a positive number (kg/m³), got -3");
}

#[test]
fn unknown_keys() {
    let e = check(&BASE.replace("density = 1000.0", "densty = 1000.0"), 10, "body \"water\".material.densty", "");
    assert!(e.message.starts_with(
        "unknown key `densty` in [body.material]; known keys: density, viscosity, young_modulus, poisson_ratio, friction, static_friction, tear_strain, tear_stress"
    ));
    assert!(e.message.contains("did you mean `density`?"));
    assert_eq!(e.column, Some(1));

    check(&format!("colour = 1\n{BASE}"), 1, "colour", "unknown key `colour` at the top level; known keys: world, output, body");
    check(&BASE.replace("spacing = 0.02", "spacing = 0.02\nspcing = 1"), 3, "world.spcing", "known keys: gravity, spacing, dt, duration, domain, solver");
    check(&BASE.replace("state = \"rigid\"", "state = \"rigid\"\ncolor_ = [1, 1, 1]"), 16, "body \"ball\".color_", "did you mean `color`?");
    check(
        &BASE.replace("radius = 0.05 }", "radius = 0.05, height = 1 }"),
        16,
        "body \"ball\".shape.height",
        "unknown key `height` in [body.shape] of type \"sphere\"; known keys: type, radius",
    );
    check(&format!("{BASE}\n[world.solver]\ncfll = 0.5\n"), 21, "world.solver.cfll", "known keys: support_radius, speed_of_sound, cfl, max_speed, density_diffusion, pressure, max_density_error, max_divergence_error, elastic_substeps");
    check(&format!("{BASE}\n[output]\nframes = 0.5\n"), 21, "output.frames", "known keys: frame_interval, probes");
    check(
        &BASE.replace("spacing = 0.02", "spacing = 0.02\ndomain = { min = [0, 0, 0], max = [1, 1, 1], mid = 2 }"),
        3,
        "world.domain.mid",
        "known keys: min, max",
    );
}

#[test]
fn wrong_values() {
    // line 2 is `spacing`, value at column 11.
    let e = check(&BASE.replace("spacing = 0.02", "spacing = -1"), 2, "world.spacing", "must be a positive number (m), got -1");
    assert_eq!(e.column, Some(11));
    check(&BASE.replace("spacing = 0.02", "spacing = 0"), 2, "world.spacing", "positive");
    check(&BASE.replace("spacing = 0.02", "spacing = \"fine\""), 2, "world.spacing", "expected a positive number (m), got a string \"fine\"");
    check(&BASE.replace("spacing = 0.02", "spacing = nan"), 2, "world.spacing", "finite");
    check(&BASE.replace("spacing = 0.02", "spacing = inf"), 2, "world.spacing", "finite");
    check(&BASE.replace("spacing = 0.02", "spacing = 1e39"), 2, "world.spacing", "too large");
    check(&BASE.replace("spacing = 0.02", "spacing = 1e-50"), 2, "world.spacing", "rounds to 0");
    check(&BASE.replace("spacing = 0.02", "spacing = 0.02\ndt = -1e-4"), 3, "world.dt", "positive number (s)");
    check(&BASE.replace("spacing = 0.02", "spacing = 0.02\nduration = 0"), 3, "world.duration", "positive number (s)");
    check(&BASE.replace("spacing = 0.02", "spacing = 0.02\ngravity = [0, -9.81]"), 3, "world.gravity", "exactly 3 numbers");
    check(&BASE.replace("spacing = 0.02", "spacing = 0.02\ngravity = [0, nan, 0]"), 3, "world.gravity[1]", "finite");
    check(&BASE.replace("spacing = 0.02", "spacing = 0.02\ngravity = -9.81"), 3, "world.gravity", "expected an array of 3 numbers");
    check(
        &BASE.replace("spacing = 0.02", "spacing = 0.02\ndomain = { min = [0, 0, 0], max = [1, 0, 1] }"),
        3,
        "world.domain.max",
        "on y max = 0 ≤ min = 0",
    );
    check(&BASE.replace("spacing = 0.02", "spacing = 0.02\ndomain = { min = [0, 0, 0] }"), 3, "world.domain.max", "missing key `max`");
    check(&format!("{BASE}\n[world.solver]\ncfl = 0\n"), 21, "world.solver.cfl", "a number in (0, 1.5]");
    check(&format!("{BASE}\n[world.solver]\ncfl = 1.6\n"), 21, "world.solver.cfl", "a number in (0, 1.5]");
    check(&format!("{BASE}\n[world.solver]\ndensity_diffusion = 1.5\n"), 21, "world.solver.density_diffusion", "a number in [0, 1]");
    check(&format!("{BASE}\n[world.solver]\npressure = \"iisph\"\n"), 21, "world.solver.pressure", "unknown pressure solver \"iisph\"; allowed: wcsph, dfsph");
    check(&format!("{BASE}\n[world.solver]\npressure = 1\n"), 21, "world.solver.pressure", "one of \"wcsph\", \"dfsph\"");
    check(
        &format!("{BASE}\n[world.solver]\npressure = \"dfsph\"\ndensity_diffusion = 0.1\n"),
        22,
        "world.solver.density_diffusion",
        "density diffusion is for the weakly compressible solver; with pressure = \"dfsph\" the density is solved for, remove it (got 0.1)",
    );
    check(&format!("{BASE}\n[world.solver]\nmax_density_error = 0\n"), 21, "world.solver.max_density_error", "a fraction in (0, 0.1]");
    for bad in ["0", "2.5", "33", "-1", "\"auto\""] {
        check(&format!("{BASE}\n[world.solver]\nelastic_substeps = {bad}\n"), 21, "world.solver.elastic_substeps", "a whole number from 1 to 32");
    }
    check(&format!("{BASE}\n[world.solver]\nmax_divergence_error = 0.5\n"), 21, "world.solver.max_divergence_error", "a fraction in (0, 0.1]");
    check(&format!("{BASE}\n[world.solver]\nspeed_of_sound = -1\n"), 21, "world.solver.speed_of_sound", "(m/s)");
    check(&format!("{BASE}\n[world.solver]\nsupport_radius = 0\n"), 21, "world.solver.support_radius", "(m)");
    check(&format!("{BASE}\n[output]\nframe_interval = -0.1\n"), 21, "output.frame_interval", "≥ 0");
    check(&format!("{BASE}\n[output]\nprobes = \"ball\"\n"), 21, "output.probes", "an array of body names");
    check(&format!("{BASE}\n[output]\nprobes = [\"ball\", \"bal\"]\n"), 21, "output.probes[1]", "no body is named \"bal\"; bodies: water, ball");
    check(&format!("{BASE}\n[output]\nprobes = [\"ball\", \"ball\"]\n"), 21, "output.probes[1]", "listed twice");
    check(&format!("{BASE}\n[output]\nprobes = [1]\n"), 21, "output.probes[0]", "a body name (string)");

    // Bodies.
    check(&BASE.replace("state = \"fluid\"", "state = \"liquid\""), 6, "body \"water\".state", "unknown state \"liquid\"; allowed: fluid, deformable, rigid, static");
    check(&BASE.replace("state = \"fluid\"", "state = \"fluidd\""), 6, "body \"water\".state", "did you mean \"fluid\"?");
    check(&BASE.replace("state = \"fluid\"", "state = 3"), 6, "body \"water\".state", "expected one of");
    check(&BASE.replace("name = \"ball\"", "name = \"water\""), 14, "body[1].name", "duplicate body name \"water\": body[0] (line 4)");
    check(&BASE.replace("name = \"ball\"", "name = \"\""), 14, "body[1].name", "non-empty");
    check(&BASE.replace("name = \"ball\"", "name = 7"), 14, "body[1].name", "string");
    check(&BASE.replace("\"box\", size = [0.4, 0.2, 0.4]", "\"box\", size = [0.4, 0, 0.4]"), 7, "body \"water\".shape.size[1]", "a positive number (m)");
    check(&BASE.replace("\"box\", size = [0.4, 0.2, 0.4]", "\"box\", size = 0.4"), 7, "body \"water\".shape.size", "array of 3 numbers");
    check(&BASE.replace("\"box\", size = [0.4, 0.2, 0.4]", "\"box\""), 7, "body \"water\".shape.size", "missing key `size`");
    check(&BASE.replace("\"box\", size = [0.4, 0.2, 0.4]", "\"cube\", size = [0.4, 0.2, 0.4]"), 7, "body \"water\".shape.type", "unknown shape type \"cube\"; allowed: box, sphere, cylinder, capsule, mesh");
    check(&BASE.replace("{ type = \"box\", size = [0.4, 0.2, 0.4] }", "\"box\""), 7, "body \"water\".shape", "expected a table");
    check(&BASE.replace("radius = 0.05", "radius = \"big\""), 16, "body \"ball\".shape.radius", "expected a positive number (m), got a string \"big\"");
    check(&BASE.replace("radius = 0.05", "radius = -0.05"), 16, "body \"ball\".shape.radius", "positive");
    check(&BASE.replace("type = \"sphere\", radius = 0.05", "type = \"cylinder\", radius = 0.05"), 16, "body \"ball\".shape.height", "missing key `height`");
    check(&BASE.replace("type = \"sphere\", radius = 0.05", "type = \"capsule\", radius = 0.05, height = -1"), 16, "body \"ball\".shape.height", "≥ 0");
    check(&BASE.replace("position = [0.0, 0.5, 0.0]", "position = [0.0, 0.5, 0.0, 1.0]"), 17, "body \"ball\".position", "exactly 3 numbers");
    check(&BASE.replace("position = [0.0, 0.5, 0.0]", "rotation = [0, \"x\", 0]"), 17, "body \"ball\".rotation[1]", "a number (degrees)");
    check(&BASE.replace("position = [0.0, 0.5, 0.0]", "color = [0.5, 1.5, 0]"), 17, "body \"ball\".color[1]", "a number in [0, 1]");
    check(&BASE.replace("position = [0.0, 0.5, 0.0]", "shell = 0"), 17, "body \"ball\".shell", "positive");
    check(&BASE.replace("position = [0.0, 0.5, 0.0]", "open_top = true"), 17, "body \"ball\".open_top", "needs `shell`");
    check(&BASE.replace("position = [0.0, 0.5, 0.0]", "shell = 0.01\nopen_top = 1"), 18, "body \"ball\".open_top", "expected true or false");
    check(&BASE.replace("material = { density = 500 }", "material = { density = 500, young_modulus = 1e5 }"), 18, "body \"ball\".material.young_modulus", "only applies to deformable bodies, and this body is rigid");
    check(&BASE.replace("material = { density = 500 }", "material = { density = 500, poisson_ratio = 0.3 }"), 18, "body \"ball\".material.poisson_ratio", "only applies to deformable bodies");
    check(&BASE.replace("material = { density = 500 }", "material = { viscosity = 1 }"), 18, "body \"ball\".material.density", "missing key `density` in [body.material]");
    check(&BASE.replace("material = { density = 500 }", "material = { density = 500, viscosity = -1 }"), 18, "body \"ball\".material.viscosity", "≥ 0 (Pa·s)");
    let deformable = BASE.replace("state = \"rigid\"", "state = \"deformable\"");
    check(&deformable.replace("{ density = 500 }", "{ density = 500, poisson_ratio = 0.5 }"), 18, "body \"ball\".material.poisson_ratio", "a number in [0, 0.5)");
    check(&deformable.replace("{ density = 500 }", "{ density = 500, poisson_ratio = -0.1 }"), 18, "body \"ball\".material.poisson_ratio", "[0, 0.5)");
    check(&deformable.replace("{ density = 500 }", "{ density = 500, young_modulus = 0 }"), 18, "body \"ball\".material.young_modulus", "(Pa)");
    ok(&deformable.replace("{ density = 500 }", "{ density = 500, young_modulus = 5e4, poisson_ratio = 0.49 }"));
    let fixed = BASE.replace("state = \"rigid\"", "state = \"static\"");
    check(&fixed.replace("position = [0.0, 0.5, 0.0]", "velocity = [0, 1, 0]"), 17, "body \"ball\".velocity", "a static body cannot move");
    ok(&fixed.replace("position = [0.0, 0.5, 0.0]", "velocity = [0, 0, 0]"));
}

#[test]
fn missing_things() {
    // Missing keys point at the table that lacks them.
    check(&BASE.replace("spacing = 0.02", ""), 1, "world.spacing", "missing key `spacing` in [world]");
    check(&BASE.replace("[world]\nspacing = 0.02\n", ""), 1, "world", "missing table [world]");
    check(&BASE.replace("state = \"fluid\"\n", ""), 4, "body \"water\".state", "missing key `state` in [[body]] (one of fluid, deformable, rigid, static)");
    check(&BASE.replace("name = \"water\"\n", ""), 4, "body[0].name", "missing key `name`");
    check(&BASE.replace("shape = { type = \"box\", size = [0.4, 0.2, 0.4] }\n", ""), 4, "body \"water\".shape", "missing key `shape`");
    check(&BASE.replace(" type = \"box\",", ""), 7, "body \"water\".shape.type", "missing key `type`");
    check(&BASE.replace("material = { density = 500 }\n", ""), 13, "body \"ball\".material", "missing key `material`");
    check("[world]\nspacing = 0.02\n", 1, "body", "at least one body");
    // An unknown key is reported before the missing key it explains.
    check(&BASE.replace("state = \"fluid\"", "stat = \"fluid\""), 6, "body \"water\".stat", "did you mean `state`?");
    // Wrong or unknown values are reported in file order.
    check(&BASE.replace("spacing = 0.02", "spacing = -1").replace("radius = 0.05", "radius = -1"), 2, "world.spacing", "");
}

#[test]
fn structure_and_syntax() {
    let e = check(&BASE.replace("[[body]]\nname = \"water\"", "[body]\nname = \"water\""), 13, "", "invalid TOML: duplicate key `body`");
    assert!(e.message.contains("write `[[body]]`, with double brackets"));
    assert_eq!(e.column, Some(3));
    assert!(e.to_string().starts_with("scenes/test.toml:"));
    check(&BASE.replace("[[body]]\nname = \"water\"", "[[body]]\nname = \"water"), 5, "", "invalid TOML");
    check(&BASE.replace("spacing = 0.02", "spacing = 0.02\nspacing = 0.03"), 3, "", "duplicate key `spacing`");
    check(&BASE.replace("spacing = 0.02", "spacing = 0,02"), 2, "", "invalid TOML");
    let single = "[world]\nspacing = 0.02\n\n[body]\nname = \"a\"\n";
    check(single, 4, "body", "expected an array of tables (write `[[body]]`");
    check("world = 3\n[[body]]\n", 1, "world", "expected a table [world], got 3");
    check("body = []\n[world]\nspacing = 0.02\n", 1, "body", "at least one body");
    check("body = [1]\n[world]\nspacing = 0.02\n", 1, "body[0]", "expected a table [[body]], got 1");
    check("[world]\nspacing = 1979-05-27\n[[body]]\n", 2, "world.spacing", "got a date-time 1979-05-27");
    check(&format!("{BASE}\n[output]\nframe_interval = [0.1]\n"), 21, "output.frame_interval", "got an array [0.1]");
    // Columns count characters, not bytes.
    let e = check(&BASE.replace("name = \"ball\"", "name = \"ballé\" # é\nx = 1"), 15, "body \"ballé\".x", "unknown key `x` in [[body]]");
    assert_eq!(e.column, Some(1));
    let e = check(&BASE.replace("name = \"ball\"", "name = \"é\"\ncolor = [\"é\", 0, 0]"), 15, "body \"é\".color[0]", "");
    assert_eq!(e.column, Some(10));
    // CRLF line ends.
    check(&BASE.replace('\n', "\r\n").replace("radius = 0.05", "radius = 0"), 16, "body \"ball\".shape.radius", "positive");
}

#[test]
fn load_errors() {
    let e = load(Path::new("/nonexistent/dir/x.toml")).unwrap_err();
    assert_eq!((e.line, e.column), (None, None));
    assert!(e.to_string().starts_with("/nonexistent/dir/x.toml: cannot read the scene file"), "{e}");

    let dir = TempDir::new("utf8");
    let p = dir.0.join("bad.toml");
    std::fs::write(&p, b"[world]\nspacing = 0.02 # \xff\xfe\n").unwrap();
    let e = load(&p).unwrap_err();
    assert_eq!((e.line, e.column), (Some(2), Some(18)));
    assert!(e.message.contains("UTF-8"));
}

// -------------------------------------------------------------------------------------------------
// Meshes

struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("tactus-scene-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

pub(crate) const CUBE_OBJ: &str = "\
v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 4 8 7\nf 4 7 3\nf 1 5 8\nf 1 8 4\nf 2 3 7\nf 2 7 6
";

pub(crate) fn mesh_scene(file: &str, scale: &str) -> String {
    format!(
        "[world]\nspacing = 0.02\n\n[[body]]\nname = \"bunny\"\nstate = \"rigid\"\nshape = {{ type = \"mesh\", file = \"{file}\"{scale} }}\nmaterial = {{ density = 800 }}\n"
    )
}

#[test]
fn mesh_paths_are_relative_to_the_scene_file() {
    let dir = TempDir::new("mesh");
    std::fs::create_dir_all(dir.0.join("scenes/meshes")).unwrap();
    std::fs::write(dir.0.join("scenes/meshes/cube.obj"), CUBE_OBJ).unwrap();
    let scene_path = dir.0.join("scenes/cube.toml");
    std::fs::write(&scene_path, mesh_scene("meshes/cube.obj", ", scale = 0.1")).unwrap();

    // Through load (path of the file) and parse (the same path, the file not read).
    for scene in [load(&scene_path).unwrap(), parse(&mesh_scene("meshes/cube.obj", ", scale = 0.1"), &scene_path).unwrap()] {
        let Shape::Mesh(mesh) = &scene.desc.bodies[0].shape else { panic!("not a mesh") };
        assert_eq!(mesh.vertices.len(), 8);
        assert_eq!(mesh.triangles.len(), 12);
        let max = mesh.vertices.iter().fold(Vec3::splat(f32::MIN), |m, v| m.max(*v));
        assert!((max - Vec3::splat(0.1)).abs().max_element() < 1e-6, "scale applied: {max}");
    }
    // Default scale 1.
    let scene = parse(&mesh_scene("meshes/cube.obj", ""), &scene_path).unwrap();
    let Shape::Mesh(mesh) = &scene.desc.bodies[0].shape else { panic!() };
    assert!(mesh.vertices.contains(&Vec3::ONE));

    // Not relative to the working directory: the same text at another path fails, naming the resolved path.
    let elsewhere = dir.0.join("other/cube.toml");
    let e = parse(&mesh_scene("meshes/cube.obj", ""), &elsewhere).unwrap_err();
    assert_eq!((e.line, e.field.as_str()), (Some(7), "body \"bunny\".shape.file"));
    let resolved = dir.0.join("other").join("meshes/cube.obj");
    assert!(e.message.contains(&resolved.display().to_string()), "{e}");

    // Absolute paths stay absolute.
    let abs = dir.0.join("scenes/meshes/cube.obj");
    parse(&mesh_scene(&abs.display().to_string().replace('\\', "/"), ""), &elsewhere).unwrap();

    // Bad mesh keys.
    let e = parse(&mesh_scene("meshes/cube.obj", ", scale = 0"), &scene_path).unwrap_err();
    assert_eq!(e.field, "body \"bunny\".shape.scale");
    let e = parse(&mesh_scene("", ""), &scene_path).unwrap_err();
    assert!(e.message.contains("empty"), "{e}");
    let e = parse(&mesh_scene("meshes/cube.obj", ", radius = 1"), &scene_path).unwrap_err();
    assert!(e.message.contains("known keys: type, file, scale"), "{e}");
}

// -------------------------------------------------------------------------------------------------
// Build errors

#[test]
fn build_errors_point_at_their_field() {
    let src = format!("{BASE}\n[world.solver]\ncfl = 0.9\n");
    let s = ok(&src.replace("spacing = 0.02", "spacing = 0.02\ndt = 0.01"));
    let at = |body: Option<usize>, field: &str| {
        let e = s.build_error(&BuildError { body, field: field.into(), message: "too big".into() });
        assert_eq!(e.message, "too big");
        (e.line.unwrap(), e.column.unwrap(), e.field)
    };
    assert_eq!(at(None, "world.dt"), (3, 6, "world.dt".into()));
    assert_eq!(at(None, "dt"), (3, 6, "world.dt".into()));
    assert_eq!(at(None, "world.solver.cfl"), (22, 7, "world.solver.cfl".into()));
    assert_eq!(at(None, "solver.cfl"), (22, 7, "world.solver.cfl".into()));
    // Not written: the enclosing table, then [world].
    assert_eq!(at(None, "world.solver.speed_of_sound").0, 21);
    assert_eq!(at(None, "world.gravity"), (1, 1, "world.gravity".into()));
    assert_eq!(at(None, "world.domain_min").2, "world.domain.min");
    // Bodies.
    assert_eq!(at(Some(0), "material.density"), (11, 11, "body \"water\".material.density".into()));
    assert_eq!(at(Some(0), "body.material.viscosity"), (12, 13, "body \"water\".material.viscosity".into()));
    assert_eq!(at(Some(0), "body[0].material.viscosity").0, 12);
    assert_eq!(at(Some(0), "material.young_modulus").0, 10, "not written: the [body.material] header");
    assert_eq!(at(Some(0), "shape.half_extents"), (8, 32, "body \"water\".shape.size".into()));
    assert_eq!(at(Some(0), "shape"), (8, 9, "body \"water\".shape".into()));
    assert_eq!(at(Some(0), "fill.shell_thickness"), (5, 1, "body \"water\".shell".into()), "the [[body]] header");
    assert_eq!(at(Some(1), "position").0, 18);
    assert_eq!(at(Some(1), "material.density").0, 19);
    assert_eq!(at(Some(1), "").0, 14);
    assert_eq!(at(Some(1), "").2, "body \"ball\"");
    // A body index the scene does not have: treated as a world-level field.
    assert_eq!(at(Some(7), "spacing").0, 2);

    let e = s.build_error(&BuildError { body: Some(0), field: "material.density".into(), message: "m".into() });
    assert_eq!(e.to_string(), "scenes/test.toml:11:11: body \"water\" field `material.density`: m");
}

#[test]
fn build_when_core_is_ready() {
    // tactus_core::build may still be a stub that panics; only check the mapping when it runs.
    let s = load(&scenes_dir().join("sphere-on-jelly.toml")).unwrap();
    let result = std::panic::catch_unwind(|| s.build().map(|(model, _state)| std::mem::size_of_val(&model)));
    match result {
        Ok(Ok(_)) => {}
        Ok(Err(e)) => panic!("example scene does not build: {e}"),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            assert!(msg.contains("not implemented") || msg.contains("being written"), "build panicked: {msg}");
            eprintln!("tactus_core::build is not implemented yet; skipped");
            return;
        }
    }
    // Every example builds, with the particle counts its comments give and no two particles of different
    // bodies closer than one spacing (no overlaps between neighbouring shapes).
    for (p, _) in example_scenes() {
        let scene = load(&p).unwrap();
        let (model, state) = scene.build().unwrap_or_else(|e| panic!("{e}"));
        let spacing = model.solver().spacing;
        let counts: Vec<String> =
            model.bodies().iter().map(|b| format!("{} {}", b.name, b.particles.len())).collect();
        eprintln!("{}: {} particles ({}), dt {:.3e} s", p.display(), state.particle_count(), counts.join(", "), model.solver().dt);
        let closest = closest_foreign_pair(&state.position, model.particles().body, spacing);
        assert!(closest >= 0.99 * spacing, "{}: particles of different bodies {closest} m apart", p.display());
        if p.ends_with("dam-break.toml") {
            let water = model.bodies().iter().find(|b| b.name == "water").unwrap();
            assert_eq!(water.particles.len(), 8000);
        }
    }

    // A time step above the stable limit: the error points at `dt`.
    let src = std::fs::read_to_string(scenes_dir().join("sphere-on-jelly.toml")).unwrap();
    let src = src.replace("spacing = 0.02", "spacing = 0.02\ndt = 0.5");
    let line = src.lines().position(|l| l.starts_with("dt = ")).unwrap() + 1;
    let s = parse(&src, Path::new("scenes/sphere-on-jelly.toml")).unwrap();
    match s.build() {
        Ok(_) => panic!("dt = 0.5 s should be rejected"),
        Err(e) => {
            eprintln!("{e}");
            assert_eq!(e.field, "world.dt", "{e}");
            assert_eq!(e.line, Some(line), "{e}");
        }
    }
}

/// Prints the errors of some typical mistakes in scenes/dam-break.toml (used for docs/scenes.md):
/// `cargo test -p tactus-scene -- --ignored --nocapture show_typical_errors`.
#[test]
#[ignore]
fn show_typical_errors() {
    let p = scenes_dir().join("dam-break.toml");
    let src = std::fs::read_to_string(&p).unwrap();
    let edits: &[(&str, &str)] = &[
        ("density = 1000.0\nviscosity", "density = -3\nviscosity"),
        ("density = 1000.0\nviscosity", "densty = 1000.0\nviscosity"),
        ("spacing = 0.02", "spacing = \"fine\""),
        ("state = \"static\"", "state = \"stati\""),
        ("size = [1.32, 0.9, 0.44]", "size = [1.32, 0, 0.44]"),
        ("name = \"water\"", "name = \"tank\""),
        ("frame_interval = 0.02", "frame_interval = 0.02\nprobes = [\"sphere\"]"),
        ("material = { density = 1000.0 }\n", ""),
        ("cfl = 0.4", "cfl = 0.4\ncfl = 0.5"),
        ("[[body]]\nname = \"tank\"", "[body]\nname = \"tank\""),
        ("spacing = 0.02", "spacing = 0.02.1"),
        ("open_top = true", "open_top = yes"),
        ("[world.solver]", "[world.solver"),
        ("position = [-0.4, 0.25, 0.0]", "position = [-0.4, 0.25, 0.0"),
    ];
    for (from, to) in edits {
        assert!(src.contains(from), "{from}");
        let e = parse(&src.replacen(from, to, 1), Path::new("scenes/dam-break.toml")).unwrap_err();
        println!("{e}");
    }
}

/// Smallest distance between two particles of different bodies (up to 2 spacings; larger gaps give 2 spacings).
fn closest_foreign_pair(position: &[Vec3], body: &[u32], spacing: f32) -> f32 {
    use std::collections::HashMap;
    let cell = |p: Vec3| (p / spacing).floor().as_ivec3();
    let mut grid: HashMap<glam::IVec3, Vec<usize>> = HashMap::new();
    for (i, p) in position.iter().enumerate() {
        grid.entry(cell(*p)).or_default().push(i);
    }
    let mut best = 2.0 * spacing;
    for (i, p) in position.iter().enumerate() {
        let c = cell(*p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    for &j in grid.get(&(c + glam::IVec3::new(dx, dy, dz))).into_iter().flatten() {
                        if body[i] != body[j] {
                            best = best.min(p.distance(position[j]));
                        }
                    }
                }
            }
        }
    }
    best
}

#[test]
fn tearing_keys() {
    let deformable = BASE.replace("state = \"rigid\"", "state = \"deformable\"");
    let s = ok(&deformable.replace("{ density = 500 }", "{ density = 500, tear_strain = 0.3, tear_stress = 2e4 }"));
    let m = s.desc.bodies[1].material;
    assert_eq!((m.tear_strain, m.tear_stress), (Some(0.3), Some(2.0e4)));
    assert_eq!(ok(&deformable).desc.bodies[1].material.tear_strain, None, "no key: the body never tears");
    check(&deformable.replace("{ density = 500 }", "{ density = 500, tear_strain = 0 }"), 18, "body \"ball\".material.tear_strain", "a positive number");
    check(&deformable.replace("{ density = 500 }", "{ density = 500, tear_strain = -0.2 }"), 18, "body \"ball\".material.tear_strain", "a positive number");
    check(&deformable.replace("{ density = 500 }", "{ density = 500, tear_stress = 1e4 }"), 18, "body \"ball\".material.tear_stress", "needs `tear_strain`");
    check(&BASE.replace("{ density = 500 }", "{ density = 500, tear_strain = 0.3 }"), 18, "body \"ball\".material.tear_strain", "only applies to deformable bodies");
}

/// `material.friction` and `material.static_friction` (issue 17): read on solids; negative values, static
/// below kinetic, or friction on a fluid are errors naming the field and its line.
#[test]
fn friction_keys() {
    let rough = ok(&BASE.replace("material = { density = 500 }", "material = { density = 500, friction = 0.4, static_friction = 0.6 }"));
    let ball = &rough.desc.bodies[1].material;
    assert_eq!((ball.friction, ball.static_friction), (0.4, Some(0.6)));
    let plain = ok(BASE);
    assert_eq!((plain.desc.bodies[1].material.friction, plain.desc.bodies[1].material.static_friction), (0.0, None));
    check(&BASE.replace("material = { density = 500 }", "material = { density = 500, friction = -0.1 }"), 18, "body \"ball\".material.friction", "≥ 0");
    check(&BASE.replace("material = { density = 500 }", "material = { density = 500, static_friction = -1 }"), 18, "body \"ball\".material.static_friction", "≥ 0");
    check(
        &BASE.replace("material = { density = 500 }", "material = { density = 500, friction = 0.5, static_friction = 0.3 }"),
        18,
        "body \"ball\".material.static_friction",
        "≥ material.friction (0.5), got 0.3",
    );
    check(&BASE.replace("viscosity = 0.05", "viscosity = 0.05\nfriction = 0.3"), 12, "body \"water\".material.friction", "does not apply to a fluid");
}

/// `world.solver.elastic_substeps` is read (default 1, no sub-steps).
#[test]
fn elastic_substeps_key_is_read() {
    let scene = parse(&format!("{BASE}\n[world.solver]\nelastic_substeps = 4\n"), Path::new("sub.toml")).unwrap();
    assert_eq!(scene.desc.world.solver.elastic_substeps, 4);
    assert_eq!(parse(BASE, Path::new("base.toml")).unwrap().desc.world.solver.elastic_substeps, 1);
}

/// `world.solver.pressure` and DFSPH's error bounds are read (issue 11); the default is the weakly
/// compressible solver with 0.1% bounds.
#[test]
fn pressure_solver_keys_are_read() {
    let scene = parse(&format!("{BASE}\n[world.solver]\npressure = \"dfsph\"\nmax_density_error = 0.0005\nmax_divergence_error = 0.002\n"), Path::new("dfsph.toml")).unwrap();
    let s = &scene.desc.world.solver;
    assert_eq!(s.pressure, tactus_core::PressureSolver::Dfsph);
    assert_eq!((s.max_density_error, s.max_divergence_error), (0.0005, 0.002));
    let scene = parse(BASE, Path::new("base.toml")).unwrap();
    let s = &scene.desc.world.solver;
    assert_eq!((s.pressure, s.max_density_error, s.max_divergence_error), (tactus_core::PressureSolver::Wcsph, 0.001, 0.001));
    // Density diffusion is on by default (0.1); DFSPH without it in the file reads (build ignores it).
    assert_eq!(s.density_diffusion, tactus_core::DEFAULT_DENSITY_DIFFUSION);
    let scene = parse(&format!("{BASE}\n[world.solver]\npressure = \"dfsph\"\ndensity_diffusion = 0\n"), Path::new("dfsph.toml")).unwrap();
    assert_eq!(scene.desc.world.solver.density_diffusion, 0.0);
}

/// `world.settle = { duration = T }` (the settled start, tactus_core::settle) is read, absent by default;
/// a duration that is not a positive number, a missing one or an unknown key is an error at its line;
/// on a scene without a fluid the build refuses it at the `settle` line.
#[test]
fn settle_key_is_read_and_checked() {
    let with = |settle: &str| BASE.replace("spacing = 0.02", &format!("spacing = 0.02\nsettle = {settle}"));
    assert_eq!(ok(&with("{ duration = 3.0 }")).desc.world.settle, Some(tactus_core::SettleDesc { duration: 3.0 }));
    assert_eq!(ok(BASE).desc.world.settle, None);
    check(&with("{ duration = -1.0 }"), 3, "world.settle.duration", "a positive number (s)");
    check(&with("{ duration = nan }"), 3, "world.settle.duration", "a positive number (s)");
    check(&with("{ duration = \"long\" }"), 3, "world.settle.duration", "a positive number (s)");
    check(&with("{ }"), 3, "world.settle.duration", "missing key `duration`");
    check(&with("{ duration = 1.0, damping = 0.9 }"), 3, "world.settle.damping", "known keys: duration");
    check(&with("3.0"), 3, "world.settle", "expected a table");
    let dry = ok(&with("{ duration = 1.0 }").replace("state = \"fluid\"", "state = \"deformable\""));
    let e = dry.build().map(|_| ()).unwrap_err();
    assert_eq!((e.line, e.field.as_str()), (Some(3), "world.settle"), "{e}");
    assert!(e.message.contains("no fluid body"), "{e}");
}
