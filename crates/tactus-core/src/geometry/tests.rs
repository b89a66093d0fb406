//! Tests of shapes, mesh queries and lattice sampling.

use glam::{DVec3, Vec3};

use super::mesh_query::{solid_angle, MeshQuery};
use super::shape::sdf;
use super::*;
use crate::desc::FillDesc;
use crate::math::{morton_decode, morton_encode};
use glam::Quat;
use std::collections::HashMap;
use std::time::Instant;

fn solid() -> FillDesc {
    FillDesc::default()
}

fn shell(t: f32, open_top: bool) -> FillDesc {
    FillDesc { shell_thickness: Some(t), open_top }
}

fn sampled_volume(points: &[Vec3], s: f32) -> f32 {
    points.len() as f32 * s * s * s
}

fn assert_close(what: &str, got: f32, want: f32, rel: f32) {
    let e = (got - want).abs() / want;
    assert!(e <= rel, "{what}: sampled {got}, expected {want}, relative error {e:.4} > {rel}");
}

fn sample_err(shape: &Shape, fill: &FillDesc, s: f32) -> String {
    match sample(shape, fill, s) {
        Ok(p) => panic!("expected an error for {shape:?} / {fill:?} at {s}, got {} points", p.len()),
        Err(e) => e.to_string(),
    }
}

/// Unit icosphere scaled to `radius`, outward oriented, `levels` subdivisions (20·4^levels triangles).
fn icosphere(radius: f32, levels: u32) -> TriMesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut v: Vec<Vec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| Vec3::from_array(*p).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut m = |a: u32, b: u32, v: &mut Vec<Vec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                v.len() as u32 - 1
            })
        };
        let mut nf = Vec::with_capacity(f.len() * 4);
        for [a, b, c] in f {
            let ab = m(a, b, &mut v);
            let bc = m(b, c, &mut v);
            let ca = m(c, a, &mut v);
            nf.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = nf;
    }
    TriMesh { vertices: v.into_iter().map(|p| p * radius).collect(), triangles: f }
}

/// Axis-aligned cube mesh, outward oriented, 12 triangles.
fn cube_mesh(h: Vec3) -> TriMesh {
    let vertices = (0..8)
        .map(|i| {
            let s = |b: u32| if i & b != 0 { 1.0 } else { -1.0 };
            Vec3::new(s(1) * h.x, s(2) * h.y, s(4) * h.z)
        })
        .collect();
    // Faces as quads (outward, counter-clockwise), split into two triangles.
    let quads = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
    let triangles = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    TriMesh { vertices, triangles }
}

fn transformed(m: &TriMesh, rot: Quat, offset: Vec3) -> TriMesh {
    TriMesh {
        vertices: m.vertices.iter().map(|p| rot * *p + offset).collect(),
        triangles: m.triangles.clone(),
    }
}

fn arbitrary_rotation() -> Quat {
    Quat::from_axis_angle(Vec3::new(1.0, 2.0, 3.0).normalize(), 0.77)
}

fn brute_winding(m: &TriMesh, q: DVec3) -> f64 {
    m.triangles.iter().map(|t| solid_angle(&t.map(|v| m.vertices[v as usize].as_dvec3()), q)).sum::<f64>()
        / (4.0 * std::f64::consts::PI)
}

#[test]
fn sampling_box_lattice_is_centred_and_exact() {
    let pts = sample(&Shape::Box { half_extents: Vec3::splat(0.25) }, &solid(), 0.02).unwrap();
    assert_eq!(pts.len(), 25 * 25 * 25);
    let mut xs: Vec<i32> = pts.iter().map(|p| (p.x / 0.01).round() as i32).collect();
    xs.sort();
    xs.dedup();
    assert_eq!(xs, (-12..=12).map(|k| 2 * k).collect::<Vec<_>>(), "odd count: points at 0, ±0.02, ...");

    let pts = sample(&Shape::Box { half_extents: Vec3::new(0.2, 0.1, 0.05) }, &solid(), 0.02).unwrap();
    assert_eq!(pts.len(), 20 * 10 * 5);
    let mut xs: Vec<i32> = pts.iter().map(|p| (p.x / 0.01).round() as i32).collect();
    xs.sort();
    xs.dedup();
    assert_eq!(
        xs,
        (-10..10).map(|k| 2 * k + 1).collect::<Vec<_>>(),
        "even count: points at ±0.01, ±0.03, ..."
    );
    let mut zs: Vec<i32> = pts.iter().map(|p| (p.z / 0.01).round() as i32).collect();
    zs.sort();
    zs.dedup();
    assert_eq!(zs, vec![-4, -2, 0, 2, 4]);
    // Every point lies on the lattice exactly once.
    let mut keys: Vec<_> = pts
        .iter()
        .map(|p| ((p.x / 0.01).round() as i32, (p.y / 0.01).round() as i32, (p.z / 0.01).round() as i32))
        .collect();
    keys.sort();
    keys.dedup();
    assert_eq!(keys.len(), pts.len());
    // Deterministic.
    assert_eq!(
        pts,
        sample(&Shape::Box { half_extents: Vec3::new(0.2, 0.1, 0.05) }, &solid(), 0.02).unwrap()
    );
}

#[test]
fn sampling_output_is_morton_ordered() {
    let s = 0.02;
    let pts = sample(&Shape::Box { half_extents: Vec3::splat(0.08) }, &solid(), s).unwrap();
    assert_eq!(pts.len(), 512);
    let idx = |p: Vec3| ((p / s + Vec3::splat(3.5)).round()).as_uvec3();
    let keys: Vec<u64> = pts
        .iter()
        .map(|p| {
            let i = idx(*p);
            morton_encode(i.x as u64, i.y as u64, i.z as u64)
        })
        .collect();
    assert!(keys.windows(2).all(|w| w[0] < w[1]));
    assert_eq!(keys[0], 0);
    assert_eq!(morton_decode(morton_encode(12345, 2_000_000, 7)), (12345, 2_000_000, 7));
}

#[test]
fn sampling_primitive_volumes_and_inside() {
    let s = 0.02;
    let shapes = [
        Shape::Box { half_extents: Vec3::new(0.31, 0.17, 0.23) },
        Shape::Sphere { radius: 0.2 },
        Shape::Cylinder { radius: 0.15, half_height: 0.2 },
        Shape::Capsule { radius: 0.1, half_height: 0.15 },
        Shape::Capsule { radius: 0.15, half_height: 0.0 },
    ];
    for shape in &shapes {
        let t0 = Instant::now();
        let pts = sample(shape, &solid(), s).unwrap();
        assert_close(&format!("{shape:?}"), sampled_volume(&pts, s), analytic_volume(shape), 0.03);
        for p in &pts {
            assert!(sdf(shape, *p) <= 1e-6, "{shape:?}: point {p} outside");
        }
        eprintln!("{shape:?}: {} points in {:?}", pts.len(), t0.elapsed());
    }
}

#[test]
fn sampling_mesh_sphere_rotated() {
    let s = 0.02;
    let rot = arbitrary_rotation();
    let mesh = transformed(&icosphere(0.2, 3), rot, Vec3::new(0.3, -0.1, 0.05));
    let shape = Shape::Mesh(mesh);
    let want = analytic_volume(&shape);
    assert_close("icosphere mesh volume vs sphere", want, 4.0 / 3.0 * std::f32::consts::PI * 0.008, 0.02);
    let t0 = Instant::now();
    let pts = sample(&shape, &solid(), s).unwrap();
    eprintln!("icosphere (1280 triangles): {} points in {:?}", pts.len(), t0.elapsed());
    assert_close("mesh sphere", sampled_volume(&pts, s), want, 0.03);
    let c = Vec3::new(0.3, -0.1, 0.05);
    for p in &pts {
        assert!((*p - c).length() <= 0.2 + 1e-5, "point {p} outside the mesh sphere");
    }
}

#[test]
fn sampling_mesh_box_rotated_matches_volume() {
    let s = 0.015;
    let h = Vec3::new(0.15, 0.1, 0.12);
    let rot = arbitrary_rotation();
    let c = Vec3::new(-0.2, 0.4, 0.1);
    let shape = Shape::Mesh(transformed(&cube_mesh(h), rot, c));
    assert_close("cube mesh analytic", analytic_volume(&shape), 8.0 * h.x * h.y * h.z, 1e-5);
    let pts = sample(&shape, &solid(), s).unwrap();
    assert_close("rotated mesh box", sampled_volume(&pts, s), analytic_volume(&shape), 0.03);
    let box_shape = Shape::Box { half_extents: h };
    for p in &pts {
        let local = rot.inverse() * (*p - c);
        assert!(sdf(&box_shape, local) <= 1e-5, "point {p} outside the rotated box");
    }
    // Unrotated mesh box samples exactly like the primitive box.
    let mesh = Shape::Mesh(cube_mesh(Vec3::new(0.1, 0.06, 0.05)));
    let prim = Shape::Box { half_extents: Vec3::new(0.1, 0.06, 0.05) };
    assert_eq!(
        sample(&mesh, &solid(), 0.02).unwrap().len(),
        sample(&prim, &solid(), 0.02).unwrap().len()
    );
}

#[test]
fn sampling_mesh_inverted_orientation_is_tolerated() {
    let mut mesh = icosphere(0.15, 2);
    for t in &mut mesh.triangles {
        t.swap(1, 2);
    }
    let shape = Shape::Mesh(mesh);
    let pts = sample(&shape, &solid(), 0.02).unwrap();
    assert_close("inverted mesh", sampled_volume(&pts, 0.02), analytic_volume(&shape), 0.05);
}

#[test]
fn sampling_mesh_with_hole() {
    let s = 0.02;
    let mut mesh = transformed(&icosphere(0.2, 3), arbitrary_rotation(), Vec3::ZERO);
    let full = sample(&Shape::Mesh(mesh.clone()), &solid(), s).unwrap().len();
    mesh.triangles.remove(100);
    let holed = Shape::Mesh(mesh);
    let pts = sample(&holed, &solid(), s).unwrap();
    let want = 4.0 / 3.0 * std::f32::consts::PI * 0.2f32.powi(3);
    assert_close("mesh with a hole", sampled_volume(&pts, s), want, 0.03);
    assert!((pts.len() as i64 - full as i64).abs() <= 10, "hole changed count {full} -> {}", pts.len());
}

#[test]
fn sampling_fast_winding_matches_brute_force() {
    let mesh = transformed(&icosphere(0.2, 3), arbitrary_rotation(), Vec3::new(0.01, 0.02, -0.03));
    let q = MeshQuery::new(&mesh);
    let mut seed = 12345u64;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut max_err = 0.0f64;
    for _ in 0..2000 {
        let p = DVec3::new(rnd(), rnd(), rnd()) * 0.3;
        let exact = brute_winding(&mesh, p);
        let fast = q.winding_number(p);
        max_err = max_err.max((exact - fast).abs());
    }
    eprintln!("fast winding number: max error {max_err:.2e} over 2000 points");
    assert!(max_err < 0.02, "fast winding number error {max_err}");
}

#[test]
fn sampling_large_mesh_is_fast() {
    // 5120 triangles, ~50,000 candidate lattice points.
    let mesh = transformed(&icosphere(0.2, 4), arbitrary_rotation(), Vec3::ZERO);
    let shape = Shape::Mesh(mesh);
    let s = 0.0108;
    let t0 = Instant::now();
    let pts = sample(&shape, &solid(), s).unwrap();
    let dt = t0.elapsed();
    eprintln!(
        "icosphere (5120 triangles), ~{} candidates: {} points in {dt:?}",
        (0.4f32 / s).round().powi(3),
        pts.len()
    );
    assert_close("large mesh", sampled_volume(&pts, s), analytic_volume(&shape), 0.03);
    assert!(dt.as_secs_f32() < 5.0, "sampling took {dt:?}");
    let t0 = Instant::now();
    let shell_pts = sample(&shape, &shell(0.03, true), s).unwrap();
    eprintln!("  as an open shell: {} points in {:?}", shell_pts.len(), t0.elapsed());
}

#[test]
fn sampling_box_shell_volume() {
    let s = 0.02;
    let h = Vec3::new(0.3, 0.2, 0.25);
    let t = 0.04;
    let pts = sample(&Shape::Box { half_extents: h }, &shell(t, false), s).unwrap();
    let inner = h - Vec3::splat(t);
    let want = 8.0 * (h.x * h.y * h.z - inner.x * inner.y * inner.z);
    assert_close("box shell", sampled_volume(&pts, s), want, 0.05);
    for p in &pts {
        let d = sdf(&Shape::Box { half_extents: h }, *p);
        assert!(d <= 0.0 && d >= -t - 1e-6, "point {p} not in the shell (sdf {d})");
    }
    // The same shell from a mesh box (unsigned distance to the triangles).
    let mesh_pts = sample(&Shape::Mesh(cube_mesh(h)), &shell(t, false), s).unwrap();
    assert_close("mesh box shell", sampled_volume(&mesh_pts, s), want, 0.05);
}

#[test]
fn sampling_sphere_and_mesh_shells() {
    let s = 0.02;
    let (r, t) = (0.3, 0.06);
    let want = 4.0 / 3.0 * std::f32::consts::PI * (r * r * r - (r - t) * (r - t) * (r - t));
    let pts = sample(&Shape::Sphere { radius: r }, &shell(t, false), s).unwrap();
    assert_close("sphere shell", sampled_volume(&pts, s), want, 0.05);
    for p in &pts {
        let l = p.length();
        assert!(l <= r + 1e-6 && l >= r - t - 1e-6, "point {p} not in the shell");
    }
    let mesh = Shape::Mesh(icosphere(r, 4));
    let mpts = sample(&mesh, &shell(t, false), s).unwrap();
    assert_close("mesh sphere shell", sampled_volume(&mpts, s), want, 0.06);
}

#[test]
fn sampling_open_top_box_is_a_tank() {
    let s = 0.02;
    let h = Vec3::new(0.3, 0.2, 0.25);
    let t = 0.04;
    let shape = Shape::Box { half_extents: h };
    let closed = sample(&shape, &shell(t, false), s).unwrap();
    let pts = sample(&shape, &shell(t, true), s).unwrap();
    let in_wall = |p: &Vec3| p.x.abs() > h.x - t || p.z.abs() > h.z - t;
    // No particles in the lid region.
    for p in &pts {
        assert!(p.y <= h.y - t || in_wall(p), "lid particle at {p}");
    }
    // Exactly the lid was removed: the lid has 26 x 21 columns x 2 layers.
    assert_eq!(closed.len() - pts.len(), 26 * 21 * 2);
    // The walls reach the top lattice layer, the floor is there.
    let top = pts.iter().map(|p| p.y).fold(f32::MIN, f32::max);
    assert!((top - (h.y - s / 2.0)).abs() < 1e-6, "top {top}");
    let top_layer: Vec<_> = pts.iter().filter(|p| (p.y - top).abs() < 1e-6).collect();
    assert!(top_layer.iter().all(|p| in_wall(p)));
    assert_eq!(top_layer.len(), 30 * 25 - 26 * 21);
    assert!(pts.iter().any(|p| p.y < -h.y + t && p.x.abs() < 0.011 && p.z.abs() < 0.011), "no floor");

    // Cylinder cup: same thing in cylindrical coordinates.
    let (r, hh) = (0.2, 0.15);
    let cup = sample(&Shape::Cylinder { radius: r, half_height: hh }, &shell(t, true), s).unwrap();
    let wall = |p: &Vec3| (p.x * p.x + p.z * p.z).sqrt() > r - t - 1e-6;
    assert!(cup.iter().all(|p| p.y <= hh - t || wall(p)));
    assert!(cup.iter().any(|p| wall(p) && p.y > hh - s));
    assert!(cup.iter().any(|p| p.y < -hh + t && p.x.abs() < 0.02 && p.z.abs() < 0.02));

    // Sphere bowl: nothing directly above the cavity.
    let (r, t) = (0.3, 0.05);
    let bowl = sample(&Shape::Sphere { radius: r }, &shell(t, true), s).unwrap();
    for p in &bowl {
        let rho = (p.x * p.x + p.z * p.z).sqrt();
        assert!(!(p.y > 0.0 && rho < r - t - s), "sphere lid particle at {p}");
    }
    assert!(bowl.iter().any(|p| p.y < -r + t));
}

#[test]
fn sampling_errors() {
    let s = 0.02;
    let bx = |x: f32, y: f32, z: f32| Shape::Box { half_extents: Vec3::new(x, y, z) };
    let ok = bx(0.1, 0.1, 0.1);
    let cases: Vec<(Shape, FillDesc, f32, &str)> = vec![
        (ok.clone(), solid(), 0.0, "spacing must be finite and > 0, got 0"),
        (ok.clone(), solid(), -1.0, "spacing must be finite and > 0, got -1"),
        (ok.clone(), solid(), f32::NAN, "spacing must be finite and > 0, got NaN"),
        (bx(0.1, -0.1, 0.1), solid(), s, "box half_extents must be finite and > 0 on every axis, got [0.1, -0.1, 0.1]"),
        (bx(0.1, f32::INFINITY, 0.1), solid(), s, "box half_extents must be finite and > 0"),
        (Shape::Sphere { radius: 0.0 }, solid(), s, "sphere radius must be finite and > 0, got 0"),
        (Shape::Cylinder { radius: 0.1, half_height: 0.0 }, solid(), s, "cylinder half_height must be finite and > 0, got 0"),
        (Shape::Cylinder { radius: f32::NAN, half_height: 0.1 }, solid(), s, "cylinder radius must be finite and > 0, got NaN"),
        (Shape::Capsule { radius: 0.1, half_height: -0.1 }, solid(), s, "capsule half_height must be finite and >= 0 (0 gives a sphere), got -0.1"),
        (Shape::Capsule { radius: -0.1, half_height: 0.1 }, solid(), s, "capsule radius must be finite and > 0, got -0.1"),
        (ok.clone(), shell(0.0, false), s, "shell_thickness must be finite and > 0, got 0"),
        (ok.clone(), shell(-0.1, true), s, "shell_thickness must be finite and > 0, got -0.1"),
        (bx(0.004, 0.1, 0.1), solid(), s, "shape yields no particles at spacing 0.02; make it larger than the spacing"),
        (Shape::Sphere { radius: 0.004 }, solid(), s, "shape yields no particles at spacing 0.02"),
        (ok.clone(), shell(0.005, false), s, "shell of thickness 0.005 yields no particles at spacing 0.02"),
        (bx(10.0, 10.0, 10.0), solid(), 0.02, "shape needs 1000000000 candidate lattice points (1000 x 1000 x 1000) at spacing 0.02, more than the limit of 20000000"),
        (ok.clone(), solid(), 1e-30, "more than the limit of 20000000"),
        (bx(0.001, 1e30, 0.1), solid(), s, "shape yields no particles at spacing 0.02"),
        (Shape::Mesh(TriMesh::default()), solid(), s, "mesh has no triangles"),
        (
            Shape::Mesh(TriMesh { vertices: vec![Vec3::ZERO; 3], triangles: vec![[0, 1, 2], [0, 1, 3]] }),
            solid(), s, "mesh triangle 1 refers to vertex 3, but the mesh has 3 vertices (allowed indices 0..=2)",
        ),
        (
            Shape::Mesh(TriMesh { vertices: vec![], triangles: vec![[0, 1, 2]] }),
            solid(), s, "mesh triangle 0 refers to vertex 0, but the mesh has no vertices",
        ),
        (
            Shape::Mesh(TriMesh { vertices: vec![Vec3::ZERO, Vec3::X, Vec3::new(0.0, f32::NAN, 0.0)], triangles: vec![[0, 1, 2]] }),
            solid(), s, "mesh vertex 2 is not finite: [0, NaN, 0]",
        ),
        (
            Shape::Mesh(TriMesh { vertices: vec![Vec3::ZERO, Vec3::X, Vec3::Y], triangles: vec![[0, 1, 2]] }),
            solid(), s, "shape yields no particles at spacing 0.02",
        ),
    ];
    for (shape, fill, sp, want) in cases {
        let msg = sample_err(&shape, &fill, sp);
        assert!(msg.contains(want), "for {shape:?}: message {msg:?} does not contain {want:?}");
    }
}

#[test]
fn estimates_match_the_sampled_counts() {
    let s = 0.02;
    let cases: Vec<(Shape, FillDesc, f64)> = vec![
        (Shape::Box { half_extents: Vec3::new(0.2, 0.1, 0.05) }, solid(), 0.0),
        (Shape::Sphere { radius: 0.15 }, solid(), 0.06),
        (Shape::Cylinder { radius: 0.1, half_height: 0.2 }, solid(), 0.06),
        (Shape::Capsule { radius: 0.08, half_height: 0.1 }, solid(), 0.06),
        (Shape::Box { half_extents: Vec3::new(0.3, 0.2, 0.3) }, shell(0.06, false), 0.001),
        (Shape::Sphere { radius: 0.2 }, shell(0.05, false), 0.08),
        (Shape::Mesh(icosphere(0.15, 3)), solid(), 0.06),
    ];
    for (shape, fill, tol) in cases {
        let got = sample(&shape, &fill, s).unwrap().len() as f64;
        let est = estimate_count(&shape, &fill, s) as f64;
        let e = (est - got).abs() / got;
        assert!(e <= tol + 1e-9, "{shape:?} {fill:?}: estimate {est}, sampled {got} ({e:.3})");
    }
    // A mesh shell is estimated as area × thickness: an over-estimate, by 40% for this thick one.
    let m = Shape::Mesh(cube_mesh(Vec3::new(0.2, 0.1, 0.1)));
    let (est, got) = (estimate_count(&m, &shell(0.04, false), s), sample(&m, &shell(0.04, false), s).unwrap().len());
    assert!(est as usize >= got && (est as f64) < 1.5 * got as f64, "{est} {got}");
    // An open top keeps the lid in the estimate: an over-estimate, never under.
    let tank = Shape::Box { half_extents: Vec3::new(0.3, 0.2, 0.3) };
    assert!(estimate_count(&tank, &shell(0.06, true), s) as usize >= sample(&tank, &shell(0.06, true), s).unwrap().len());
    // Invalid shapes estimate nothing (sampling reports them).
    assert_eq!(estimate_count(&Shape::Sphere { radius: -1.0 }, &solid(), s), 0);
}

#[test]
fn material_distance_of_a_mesh_matches_the_primitive() {
    let h = Vec3::new(0.2, 0.1, 0.15);
    let (bx, mesh) = (Shape::Box { half_extents: h }, Shape::Mesh(cube_mesh(h)));
    for fill in [solid(), shell(0.03, false)] {
        let (a, b) = (Material::new(&bx, &fill), Material::new(&mesh, &fill));
        for k in 0..500 {
            // Points inside and around the box, away from its edges (where the box distance is exact
            // only outside).
            let t = k as f32 * 0.618;
            let p = Vec3::new((t * 1.3).sin() * 0.3, (t * 2.1).sin() * 0.2, (t * 0.7).cos() * 0.25);
            let (da, db) = (a.signed_distance(p), b.signed_distance(p));
            assert!((da - db).abs() < 1e-5, "{p}: box {da}, mesh {db}, {fill:?}");
        }
    }
    // A point in a shell's cavity is outside the material.
    let m = Material::new(&bx, &shell(0.03, false));
    assert!((m.signed_distance(Vec3::ZERO) - 0.07).abs() < 1e-6);
}

#[test]
fn mesh_report_of_closed_open_and_inverted_meshes() {
    let cube = cube_mesh(Vec3::splat(0.1));
    let r = mesh_report(&cube);
    assert!(r.is_clean(), "{r:?}");
    assert_eq!((r.boundary_edges, r.samples, r.inside, r.negative), (0, 4096, 4096, 0));
    assert!((r.signed_volume - 0.008).abs() < 1e-9);
    // Two triangles (one face) removed: its four outer edges and the diagonal are open.
    let open = TriMesh { vertices: cube.vertices.clone(), triangles: cube.triangles[2..].to_vec() };
    let r = mesh_report(&open);
    assert_eq!(r.boundary_edges, 4, "{r:?}");
    assert!(!r.is_clean());
    // Inverted.
    let inv = TriMesh { vertices: cube.vertices.clone(), triangles: cube.triangles.iter().map(|t| [t[0], t[2], t[1]]).collect() };
    let r = mesh_report(&inv);
    assert_eq!((r.negative, r.inside), (4096, 4096));
    assert!(r.signed_volume < 0.0 && !r.is_clean());
    // One triangle flipped: three misoriented edges.
    let mut one = cube.clone();
    one.triangles[0] = [one.triangles[0][0], one.triangles[0][2], one.triangles[0][1]];
    assert_eq!(mesh_report(&one).misoriented_edges, 3);
    // Split vertices (as OBJ exporters write them) are merged for the edge count.
    let mut split = TriMesh::default();
    for t in &cube.triangles {
        let base = split.vertices.len() as u32;
        split.vertices.extend(t.iter().map(|&v| cube.vertices[v as usize]));
        split.triangles.push([base, base + 1, base + 2]);
    }
    assert_eq!(mesh_report(&split).boundary_edges, 0);
}

#[test]
fn a_shell_as_thick_as_its_shape_is_refused() {
    let s = 0.02;
    let e = sample_err(&Shape::Box { half_extents: Vec3::new(0.2, 0.05, 0.2) }, &shell(0.05, false), s);
    assert!(e.contains("as thick as the shape itself (the box is 0.1 m thick on y, half of it 0.05 m)"), "{e}");
    let e = sample_err(&Shape::Cylinder { radius: 0.1, half_height: 0.3 }, &shell(0.12, true), s);
    assert!(e.contains("the cylinder's radius is 0.1 m"), "{e}");
    let e = sample_err(&Shape::Mesh(cube_mesh(Vec3::new(0.2, 0.05, 0.2))), &shell(0.05, false), s);
    assert!(e.contains("leaves no cavity in this mesh"), "{e}");
    // Just thinner: a hollow shell.
    assert!(sample(&Shape::Box { half_extents: Vec3::new(0.2, 0.05, 0.2) }, &shell(0.03, false), s).is_ok());
}
