//! Triangle mesh files (OBJ, STL) to `TriMesh`.
//!
//! * Wavefront OBJ (`.obj`): [`obj`].
//! * STL (`.stl`), ASCII or binary: [`stl`].
//!
//! Here: the part they share (the error, the format from the extension, lines, coordinates).
//! Coordinates are multiplied by `scale`. Errors name the file, the line (OBJ and ASCII STL) and what is
//! wrong. Any input, however malformed, gives a `MeshError` rather than a panic.

use std::fmt;
use std::path::{Path, PathBuf};

use tactus_core::TriMesh;

mod obj;
mod stl;

use obj::parse_obj;
use stl::parse_stl;

/// Why a mesh file could not be read.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshError {
    /// The mesh file.
    pub path: PathBuf,
    /// 1-based line of the problem (OBJ and ASCII STL), if it has one.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for MeshError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "mesh file {}, line {l}: {}", self.path.display(), self.message),
            None => write!(f, "mesh file {}: {}", self.path.display(), self.message),
        }
    }
}

impl std::error::Error for MeshError {}

/// Mesh file formats, chosen by the file extension (case-insensitive).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    Obj,
    Stl,
}

impl MeshFormat {
    /// The format of `path` from its extension, or an error listing the allowed ones.
    pub fn of_path(path: &Path) -> Result<Self, MeshError> {
        match path.extension() {
            None => Err(error(path, None, "mesh file has no extension, allowed: .obj, .stl".into())),
            Some(ext) => {
                let ext = ext.to_string_lossy();
                if ext.eq_ignore_ascii_case("obj") {
                    Ok(Self::Obj)
                } else if ext.eq_ignore_ascii_case("stl") {
                    Ok(Self::Stl)
                } else {
                    Err(error(path, None, format!("unsupported mesh extension .{ext}, allowed: .obj, .stl")))
                }
            }
        }
    }
}

/// Reads an OBJ or STL file (by extension) into a triangle mesh, coordinates multiplied by `scale`
/// (finite and > 0).
pub fn load_mesh(path: &Path, scale: f32) -> Result<TriMesh, MeshError> {
    MeshFormat::of_path(path)?;
    check_scale(path, scale)?;
    let bytes =
        std::fs::read(path).map_err(|e| error(path, None, format!("cannot read the mesh file: {e}")))?;
    parse_mesh(&bytes, path, scale)
}

/// Parses the contents of a mesh file; `path` chooses the format by its extension and names the file in
/// errors (it is not read).
pub fn parse_mesh(bytes: &[u8], path: &Path, scale: f32) -> Result<TriMesh, MeshError> {
    let format = MeshFormat::of_path(path)?;
    check_scale(path, scale)?;
    // A UTF-8 byte order mark before a text file's first line is skipped (a binary STL never has one:
    // its size would then not match its triangle count).
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    match format {
        MeshFormat::Obj => parse_obj(bytes, path, scale),
        MeshFormat::Stl => parse_stl(bytes, path, scale),
    }
}

fn error(path: &Path, line: Option<usize>, message: String) -> MeshError {
    MeshError { path: path.to_path_buf(), line, message }
}

fn check_scale(path: &Path, scale: f32) -> Result<(), MeshError> {
    if scale.is_finite() && scale > 0.0 {
        Ok(())
    } else {
        Err(error(path, None, format!("mesh scale must be finite and > 0, got {scale}")))
    }
}

/// Lines of a file as (1-based number, text without the line ending); invalid UTF-8 is replaced by U+FFFD
/// (and then fails to parse where it matters).
fn lines(bytes: &[u8]) -> impl Iterator<Item = (usize, std::borrow::Cow<'_, str>)> {
    bytes.split(|&b| b == b'\n').enumerate().map(|(i, l)| {
        let l = l.strip_suffix(b"\r").unwrap_or(l);
        (i + 1, String::from_utf8_lossy(l))
    })
}

/// Shortens a token for an error message.
fn shown(tok: &str) -> String {
    if tok.chars().count() > 40 {
        format!("{}...", tok.chars().take(40).collect::<String>())
    } else {
        tok.to_string()
    }
}

/// Parses a coordinate, scales it and checks it is finite.
fn coordinate(tok: &str, scale: f32) -> Result<f32, String> {
    let v: f32 = tok.parse().map_err(|_| format!("vertex coordinate '{}' is not a number", shown(tok)))?;
    if !v.is_finite() {
        return Err(format!("vertex coordinate '{}' is not finite", shown(tok)));
    }
    let s = v * scale;
    if !s.is_finite() {
        return Err(format!("vertex coordinate {v} times the scale {scale} overflows"));
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use tactus_core::geometry::{analytic_volume, sample};
    use tactus_core::{FillDesc, Shape};

    /// A temporary directory removed on drop.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(name: &str) -> Self {
            static N: AtomicUsize = AtomicUsize::new(0);
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.subsec_nanos())
                .unwrap_or(0);
            let dir = std::env::temp_dir().join(format!(
                "tactus-mesh-{name}-{}-{}-{nanos}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            std::fs::create_dir_all(&dir).unwrap();
            TempDir(dir)
        }

        fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
            let p = self.0.join(name);
            std::fs::write(&p, bytes).unwrap();
            p
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    /// Unit cube [0, 1]^3: vertices and outward quads (1-based, OBJ order).
    const CUBE_V: [[f32; 3]; 8] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [1.0, 1.0, 1.0],
        [0.0, 1.0, 1.0],
    ];
    const CUBE_Q: [[usize; 4]; 6] =
        [[1, 4, 3, 2], [5, 6, 7, 8], [1, 2, 6, 5], [2, 3, 7, 6], [3, 4, 8, 7], [4, 1, 5, 8]];

    fn cube_obj() -> String {
        let mut s = String::from("# a cube\r\nmtllib cube.mtl\no cube\n");
        for v in CUBE_V {
            s += &format!("v {} {} {}\n", v[0], v[1], v[2]);
        }
        s += "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\ng side\nusemtl red\ns off\n";
        let q = CUBE_Q;
        s += &format!("f {} {} {} {}\n", q[0][0], q[0][1], q[0][2], q[0][3]);
        s += &format!("f {}/1 {}/2 {}/3 {}/4\r\n", q[1][0], q[1][1], q[1][2], q[1][3]);
        s += &format!("f {}/1/1 {}/2/1 {}/3/1 {}/4/1   # comment\n", q[2][0], q[2][1], q[2][2], q[2][3]);
        s += &format!("f {}//1 {}//1 {}//1 {}//1\n", q[3][0], q[3][1], q[3][2], q[3][3]);
        let neg = |i: usize| i as i64 - 9;
        s += &format!("f {} {} {} {}\n", neg(q[4][0]), neg(q[4][1]), neg(q[4][2]), neg(q[4][3]));
        s += &format!("\tf  {} {}  {} {}\n", q[5][0], q[5][1], q[5][2], q[5][3]);
        s += "l 1 2\n";
        s
    }

    fn cube_triangles() -> Vec<[[f32; 3]; 3]> {
        CUBE_Q
            .iter()
            .flat_map(|q| {
                let v = |i: usize| CUBE_V[q[i] - 1];
                [[v(0), v(1), v(2)], [v(0), v(2), v(3)]]
            })
            .collect()
    }

    fn cube_ascii_stl() -> String {
        let mut s = String::from("solid cube\n");
        for t in cube_triangles() {
            s += "  facet normal 0 0 0\n    outer loop\n";
            for v in t {
                s += &format!("      vertex {:e} {} {}\n", v[0], v[1], v[2]);
            }
            s += "    endloop\n  endfacet\n";
        }
        s += "endsolid cube\n";
        s
    }

    fn cube_binary_stl() -> Vec<u8> {
        // A header that starts with "solid", as some exporters write, must not fool the detection.
        let mut b = b"solid exported by a binary writer".to_vec();
        b.resize(80, 0);
        let tris = cube_triangles();
        b.extend((tris.len() as u32).to_le_bytes());
        for t in tris {
            b.extend([0u8; 12]);
            for v in t {
                for c in v {
                    b.extend(c.to_le_bytes());
                }
            }
            b.extend([0u8; 2]);
        }
        b
    }

    fn check_cube(m: &TriMesh, scale: f32) {
        assert_eq!(m.triangles.len(), 12);
        assert_eq!(m.vertices.len(), 8);
        let vol = analytic_volume(&Shape::Mesh(m.clone()));
        assert!((vol - scale.powi(3)).abs() < 1e-6 * scale.powi(3).max(1.0), "volume {vol}");
        // Consistently outward: signed volume positive.
        let six: f32 = m
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.vertices[i as usize]);
                a.dot(b.cross(c))
            })
            .sum();
        assert!(six > 0.0);
    }

    fn msg(r: Result<TriMesh, MeshError>) -> (Option<usize>, String) {
        match r {
            Ok(m) => panic!("expected an error, got {} triangles", m.triangles.len()),
            Err(e) => (e.line, e.to_string()),
        }
    }

    #[test]
    fn mesh_cube_obj() {
        let dir = TempDir::new("obj");
        let p = dir.write("cube.obj", cube_obj().as_bytes());
        let m = load_mesh(&p, 0.1).unwrap();
        check_cube(&m, 0.1);
        // Upper-case extension, and the mesh samples like a box.
        let p2 = dir.write("CUBE.OBJ", cube_obj().as_bytes());
        let m2 = load_mesh(&p2, 0.1).unwrap();
        assert_eq!(m, m2);
        let pts = sample(&Shape::Mesh(m), &FillDesc::default(), 0.01).unwrap();
        assert_eq!(pts.len(), 1000);
    }

    #[test]
    fn mesh_cube_stl_ascii_and_binary() {
        let dir = TempDir::new("stl");
        let a = load_mesh(&dir.write("a.stl", cube_ascii_stl().as_bytes()), 2.0).unwrap();
        check_cube(&a, 2.0);
        let bin = cube_binary_stl();
        assert_eq!(bin.len(), 84 + 50 * 12);
        let b = load_mesh(&dir.write("b.stl", &bin), 2.0).unwrap();
        check_cube(&b, 2.0);
        assert_eq!(a, b);
        // Windows line endings, upper-case keywords, two solids in one file.
        let s = cube_ascii_stl().replace('\n', "\r\n").replace("vertex", "VERTEX");
        check_cube(&parse_mesh(s.as_bytes(), Path::new("c.stl"), 1.0).unwrap(), 1.0);
        let bom = format!("\u{feff}{}", cube_ascii_stl());
        check_cube(&parse_mesh(bom.as_bytes(), Path::new("bom.stl"), 1.0).unwrap(), 1.0);
        let two = format!("{}\n{}", cube_ascii_stl(), cube_ascii_stl());
        let m = parse_mesh(two.as_bytes(), Path::new("two.stl"), 1.0).unwrap();
        assert_eq!((m.vertices.len(), m.triangles.len()), (8, 24));
        // A missing final endsolid means a truncated file.
        let s = cube_ascii_stl().replace("endsolid cube\n", "");
        let (line, m) = msg(parse_mesh(s.as_bytes(), Path::new("c.stl"), 1.0));
        assert_eq!(line, Some(85));
        assert!(m.contains("c.stl, line 85: the file ends without 'endsolid'"), "{m}");
    }

    #[test]
    fn mesh_errors_name_file_and_line() {
        let dir = TempDir::new("err");
        let obj = |body: &str| load_mesh(&dir.write("bad.obj", body.as_bytes()), 1.0);
        let cube = cube_obj();
        let lines: Vec<&str> = cube.lines().collect();
        let face_line = lines.iter().position(|l| l.starts_with("f ")).unwrap() + 1;

        let bad = cube.replacen("f 1 4 3 2", "f 1 4 3 12", 1);
        let (line, m) = msg(obj(&bad));
        assert_eq!(line, Some(face_line));
        assert!(m.contains("bad.obj"), "{m}");
        assert!(
            m.contains(&format!("line {face_line}: face index 12 out of range (file has 8 vertices)")),
            "{m}"
        );

        let (line, m) = msg(obj("v 0 0 0\nv 1 x 0\nv 0 1 0\nf 1 2 3\n"));
        assert_eq!(line, Some(2));
        assert!(m.contains("vertex coordinate 'x' is not a number"), "{m}");
        let (_, m) = msg(obj("v 0 0\n"));
        assert!(m.contains("line 1: vertex needs 3 coordinates 'v x y z', found 2"), "{m}");
        let (_, m) = msg(obj("v 0 0 nan\n"));
        assert!(m.contains("line 1: vertex coordinate 'nan' is not finite"), "{m}");
        let (_, m) = msg(obj("v 0 0 1e39\n"));
        assert!(m.contains("line 1: vertex coordinate '1e39' is not finite"), "{m}");
        let (_, m) = msg(obj("v 0 0 0\nv 1 0 0\nf 1 2\n"));
        assert!(m.contains("line 3: face needs at least 3 vertices, found 2"), "{m}");
        let (_, m) = msg(obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"));
        assert!(m.contains("line 4: face index 0 is invalid (OBJ indices start at 1"), "{m}");
        let (_, m) = msg(obj("v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n"));
        assert!(
            m.contains("line 3: face index -3 out of range (only 2 vertices are defined before this line)"),
            "{m}"
        );
        let (_, m) = msg(obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 a/1\n"));
        assert!(m.contains("line 4: face index 'a' is not an integer"), "{m}");
        let (_, m) = msg(obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 /1\n"));
        assert!(m.contains("line 4: face corner '/1' has no vertex index"), "{m}");
        let (_, m) = msg(obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n"));
        assert!(m.contains("face index '99999999999999999999' is not an integer"), "{m}");
        let (line, m) = msg(obj("v 0 0 0\n"));
        assert_eq!(line, None);
        assert!(m.contains("no faces ('f' lines) found (1 vertices)"), "{m}");

        let stl = |body: &[u8]| load_mesh(&dir.write("bad.stl", body), 1.0);
        let (line, m) = msg(stl(cube_ascii_stl().replacen("vertex", "vertx", 1).as_bytes()));
        assert_eq!(line, Some(4));
        assert!(m.contains("bad.stl, line 4: expected 'vertex x y z' or 'endloop', found 'vertx"), "{m}");
        let (_, m) = msg(stl(cube_ascii_stl().replacen("outer loop", "outer", 1).as_bytes()));
        assert!(m.contains("line 3: expected 'outer loop', found 'outer'"), "{m}");
        let (_, m) =
            msg(stl(cube_ascii_stl().replacen("vertex 0e0 0 0\n", "vertex 0e0 0 zz\n", 1).as_bytes()));
        assert!(m.contains("vertex coordinate 'zz' is not a number"), "{m}");
        let text = cube_ascii_stl();
        let (line, m) = msg(stl(&text.as_bytes()[..text.len() / 2]));
        assert!(line.is_some() && (m.contains("the file ends") || m.contains("expected")), "{m}");
        let (_, m) = msg(stl(b"solid empty\nendsolid empty\n"));
        assert!(m.contains("ASCII STL has no facets"), "{m}");
        let bin = cube_binary_stl();
        let (line, m) = msg(stl(&bin[..bin.len() - 7]));
        assert_eq!(line, None);
        assert!(
            m.contains("header says 12 triangles, which take 84 + 50 x 12 = 684 bytes, but the file has 677"),
            "{m}"
        );
        let (_, m) = msg(stl(&bin[..40]));
        assert!(m.contains("too short for a binary STL (40 bytes"), "{m}");
        let mut nan = bin.clone();
        nan[84 + 50 * 3 + 16..84 + 50 * 3 + 20].copy_from_slice(&f32::NAN.to_le_bytes());
        let (_, m) = msg(stl(&nan));
        assert!(m.contains("binary STL triangle 4 (of 12) has a non-finite vertex coordinate NaN"), "{m}");
        let mut huge = bin[..84].to_vec();
        huge[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
        let (_, m) = msg(stl(&huge));
        assert!(m.contains("header says 4294967295 triangles"), "{m}");

        let (_, m) = msg(load_mesh(&dir.write("x.ply", b"ply"), 1.0));
        assert!(m.ends_with("unsupported mesh extension .ply, allowed: .obj, .stl"), "{m}");
        let (_, m) = msg(load_mesh(&dir.0.join("noext"), 1.0));
        assert!(m.contains("mesh file has no extension, allowed: .obj, .stl"), "{m}");
        let (_, m) = msg(load_mesh(&dir.0.join("missing.obj"), 1.0));
        assert!(m.contains("missing.obj: cannot read the mesh file"), "{m}");
        let good = dir.write("good.obj", cube_obj().as_bytes());
        for s in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            let (_, m) = msg(load_mesh(&good, s));
            assert!(m.contains("mesh scale must be finite and > 0, got"), "{m}");
        }
        let big = dir.write("big.obj", b"v 0 0 0\nv 10 0 0\nv 0 1 0\nf 1 2 3\n");
        let (_, m) = msg(load_mesh(&big, 1e38));
        assert!(m.contains("line 2: vertex coordinate 10 times the scale 100000000000000000000000000000000000000 overflows"), "{m}");
    }

    /// Parses `bytes` as both formats; whatever comes back must be a valid mesh or an error.
    fn no_panic(bytes: &[u8]) -> usize {
        let mut ok = 0;
        for name in ["f.obj", "f.stl"] {
            if let Ok(m) = parse_mesh(bytes, Path::new(name), 1.0) {
                assert!(!m.triangles.is_empty());
                assert!(m.vertices.iter().all(|v| v.is_finite()));
                assert!(m.triangles.iter().flatten().all(|&i| (i as usize) < m.vertices.len()));
                ok += 1;
            }
        }
        ok
    }

    #[test]
    fn mesh_garbage_never_panics() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let words: [&[u8]; 24] = [
            b"v",
            b"f",
            b"vt",
            b"1",
            b"-1",
            b"3",
            b"0",
            b"/",
            b"//",
            b" ",
            b" ",
            b"\n",
            b"\r\n",
            b"nan",
            b"1e39",
            b"solid",
            b"facet normal 0 0 1",
            b"outer loop",
            b"vertex",
            b"endloop",
            b"endfacet",
            b"endsolid",
            b"\xff\xfe",
            b"#",
        ];
        let valid = [cube_obj().into_bytes(), cube_ascii_stl().into_bytes(), cube_binary_stl()];
        let mut ok = 0;
        for i in 0..2000 {
            let len = (rnd() % 300) as usize;
            let bytes: Vec<u8> = if i % 2 == 0 {
                (0..len).map(|_| rnd() as u8).collect()
            } else {
                let mut b = Vec::new();
                for _ in 0..len / 3 {
                    b.extend_from_slice(words[(rnd() % words.len() as u64) as usize]);
                    b.push(b' ');
                }
                b
            };
            ok += no_panic(&bytes);
            // Mutations of valid files.
            let mut m = valid[i % 3].clone();
            for _ in 0..1 + rnd() % 4 {
                let at = (rnd() % m.len() as u64) as usize;
                m[at] = rnd() as u8;
            }
            ok += no_panic(&m);
        }
        // Every truncation of the valid files.
        for v in &valid {
            for n in 0..=v.len() {
                ok += no_panic(&v[..n]);
            }
        }
        assert!(ok > 0);
    }
}
