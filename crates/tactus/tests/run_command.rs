//! `tactus run` end to end: outputs exist, parse, and say what happened; divergence is reported by body
//! and step and never reaches the files as NaN.

mod common;
use common::{summary, tactus, temp_dir, write, BALL, DFSPH_TANK};

#[test]
fn run_writes_forces_summary_and_frames() {
    let dir = temp_dir("run");
    let scene = write(&dir, "ball.toml", BALL);
    let out = dir.join("out");
    let st = tactus().args(["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));

    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "ok");
    let steps = summary["steps"].as_u64().unwrap();
    let dt = summary["dt_s"].as_f64().unwrap();
    assert!((steps as f64 * dt - 0.3).abs() < dt, "steps {steps} × dt {dt} should cover 0.3 s");
    assert!(summary["particles"]["rigid"].as_u64().unwrap() > 50);
    assert!(summary["particles"]["static"].as_u64().unwrap() > 1000);
    assert!(summary["steps_per_second"].as_f64().unwrap() > 0.0);
    // The default backend, named (a `--backend gpu` run names its adapter: run_gpu_realtime.rs).
    assert_eq!(summary["backend"], serde_json::json!({ "kind": "cpu", "adapter": null }), "{summary}");

    // forces.csv: one row per step plus t = 0; the ball falls onto the ground and the ground pushes it up.
    let csv = std::fs::read_to_string(out.join("forces.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), "probe,time_s,force_x_n,force_y_n,force_z_n,torque_x_nm,torque_y_nm,torque_z_nm,pos_x_m,pos_y_m,pos_z_m");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').skip(1).map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len() as u64, steps + 1);
    assert!(rows.iter().all(|r| r.iter().all(|v| v.is_finite())));
    let max_up = rows.iter().map(|r| r[2]).fold(f64::MIN, f64::max);
    let mass = 800.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.06f64.powi(3);
    assert!(max_up > mass * 9.81, "the ground must push the ball up at least with its weight: {max_up} N");
    let y_end = rows.last().unwrap()[8];
    assert!(y_end > 0.04 && y_end < 0.1, "the ball should rest on the ground, centre at {y_end}");

    // Frames at 0, 0.1, 0.2, 0.3 s and the ParaView series.
    let pvd = std::fs::read_to_string(out.join("frames/series.pvd")).unwrap();
    for k in 0..4 {
        let name = format!("frame_{k:05}.vtu");
        assert!(out.join("frames").join(&name).exists());
        assert!(pvd.contains(&name));
    }
}

#[test]
fn divergence_names_body_and_step_and_writes_no_nan() {
    let dir = temp_dir("diverge");
    // A ball thrown faster than the divergence bound (the speed of sound above its speed: one below it is
    // refused at load).
    let scene = BALL.replace("material = { density = 800 }", "material = { density = 800 }\nvelocity = [0, -30, 0]")
        .replace("[output]", "[world.solver]\nspeed_of_sound = 40.0\nmax_speed = 25.0\n\n[output]");
    let scene = write(&dir, "bad.toml", &scene);
    let out = dir.join("out");
    let st = tactus().args(["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]).output().unwrap();
    assert!(!st.status.success());
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(err.contains("diverged at step") && err.contains("\"ball\""), "{err}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "error");
    assert!(summary["error"].as_str().unwrap().contains("ball"));
    let csv = std::fs::read_to_string(out.join("forces.csv")).unwrap();
    assert!(!csv.to_lowercase().contains("nan") && !csv.contains("inf"));
}

#[test]
fn bad_scene_reports_file_line_and_field() {
    let dir = temp_dir("badscene");
    let scene = write(&dir, "typo.toml", &BALL.replace("density = 800", "densty = 800"));
    let st = tactus().args(["run", scene.to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()]).output().unwrap();
    assert!(!st.status.success());
    let err = String::from_utf8_lossy(&st.stderr);
    let line = BALL.lines().position(|l| l.contains("density = 800")).unwrap() + 1;
    assert!(err.contains(&format!("typo.toml:{line}:")), "{err}");
    assert!(err.contains("densty") && err.contains("density"), "{err}");
}

#[test]
fn run_with_render_writes_frames_beside_the_data() {
    let dir = temp_dir("render");
    let scene = write(&dir, "ball.toml", BALL);
    let out = dir.join("out");
    let st = tactus()
        .args(["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--render", "--size", "96x64", "--fps", "10"])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    // 0.3 s at 10 frames per second: frames at 0, 0.1, 0.2, 0.3 s, each a 96 × 64 PNG, plus the preview.
    for k in 0..4 {
        let png = std::fs::read(out.join("render").join(format!("frame_{k:05}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 96);
        assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 64);
    }
    assert!(out.join("render/preview.gif").exists() || out.join("render/preview.mp4").exists());
    assert!(out.join("forces.csv").exists() && out.join("summary.json").exists());
}

/// Every example scene in `scenes/` loads, builds and takes steps without diverging (the README and
/// the docs point users at them).
#[test]
fn every_example_scene_loads_builds_and_steps() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let mut names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|x| x == "toml")).collect();
    names.sort();
    assert!(names.len() >= 5, "{names:?}");
    for path in names {
        let scene = tactus_scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let (model, mut state) = scene.build().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if let Some(h) = &scene.haptics {
            assert!(model.body_index(&h.proxy).is_some(), "{}: proxy {}", path.display(), h.proxy);
        }
        for _ in 0..20 {
            tactus_core::step(&model, &mut state, &tactus_core::Inputs::default()).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
    }
}

/// With `world.solver.pressure = "dfsph"` the summary records the solver: every step solved, its density
/// error under the scene's bound (0.1% by default) with no solve cut off at the iteration cap; without
/// it the record is absent.
#[test]
fn a_dfsph_run_records_its_solver_in_the_summary() {
    let dir = temp_dir("dfsph-summary");
    let scene = write(&dir, "tank.toml", DFSPH_TANK);
    let out = dir.join("out");
    let st = tactus().args(["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let s = summary(&out);
    let d = &s["dfsph"];
    let steps = s["steps"].as_u64().unwrap();
    assert!(d["solves"].as_u64().unwrap() >= steps && steps > 0, "{d}");
    let bound = d["max_density_error"].as_f64().unwrap();
    assert!((bound - 1e-3).abs() < 1e-9, "{d}");
    assert!(d["worst_density_error"].as_f64().unwrap() <= bound * 1.0001, "{d}");
    assert_eq!(d["capped_solves"].as_u64(), Some(0), "{d}");
    assert!(d["mean_density_iterations"].as_f64().unwrap() >= 2.0, "at least the minimum iterations: {d}");
    assert!(s["dt_limited_by"].as_str().unwrap().contains("flow speed"), "{s}");

    let wcsph = write(&dir, "wcsph.toml", &DFSPH_TANK.replace("solver = { pressure = \"dfsph\" }", ""));
    let out2 = dir.join("out2");
    let st = tactus().args(["run", wcsph.to_str().unwrap(), "--out", out2.to_str().unwrap(), "--quiet"]).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert!(summary(&out2).get("dfsph").is_none());
}
