//! Figure 3 at a coarse spacing (0.05 m, so the test runs in seconds): every physical check of
//! `tactus validate sphere-drop` holds, and the CSV and plot are written as documented.

use tactus::validate::{checks, features, write_outputs, SphereDrop, Trace, MEDIA};

#[test]
fn sphere_drop_checks_hold_at_coarse_resolution() {
    let p = SphereDrop { spacing: 0.05, ..SphereDrop::default() };
    let traces: Vec<Trace> = MEDIA.iter().map(|&m| p.simulate(m, |_, _| {}).unwrap()).collect();
    let traces: [Trace; 3] = traces.try_into().unwrap();
    let table = checks(&p, &traces);
    assert_eq!(table.len(), 9);
    for c in &table {
        assert!(c.pass, "{} check failed: {} ({})", c.medium, c.statement, c.measured);
    }
    // The floating sphere's settled force is its weight (Archimedes), independently of the table.
    let f = features(&traces[2], p.sphere_radius as f64, p.settle_window);
    assert!((f.settled_force - f.weight).abs() < 0.1 * f.weight);

    let dir = std::env::temp_dir().join(format!("tactus-sphere-drop-{}", std::process::id()));
    write_outputs(&dir, &traces).unwrap();
    let csv = std::fs::read_to_string(dir.join("sphere_drop.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), "medium,time_s,force_x_n,force_y_n,force_z_n,sphere_y_m");
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), traces.iter().map(|t| t.samples.len()).sum::<usize>());
    for m in ["rigid", "deformable", "fluid"] {
        assert!(rows.iter().any(|r| r.starts_with(&format!("{m},"))));
    }
    let png = std::fs::read(dir.join("sphere_drop.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}
