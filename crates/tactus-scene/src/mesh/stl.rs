//! STL (`.stl`), ASCII or binary. A file is read as ASCII when it starts with `solid` and parses as
//! ASCII STL; otherwise as binary when its size is exactly `84 + 50 × count`. Identical vertices are
//! merged so that the triangles share them.

use std::collections::HashMap;
use std::path::Path;

use glam::Vec3;
use tactus_core::TriMesh;

use super::{coordinate, error, lines, shown, MeshError};

/// Merges identical vertices (bitwise, with −0 = +0) into an indexed mesh.
#[derive(Default)]
struct Welder {
    map: HashMap<[u32; 3], u32>,
    mesh: TriMesh,
}

impl Welder {
    fn vertex(&mut self, p: [f32; 3]) -> u32 {
        let key = p.map(|c| (c + 0.0).to_bits());
        let vertices = &mut self.mesh.vertices;
        *self.map.entry(key).or_insert_with(|| {
            vertices.push(Vec3::from_array(p));
            vertices.len() as u32 - 1
        })
    }

    fn polygon(&mut self, corners: &[[f32; 3]]) {
        let idx: Vec<u32> = corners.iter().map(|p| self.vertex(*p)).collect();
        for i in 1..idx.len().saturating_sub(1) {
            self.mesh.triangles.push([idx[0], idx[i], idx[i + 1]]);
        }
    }
}

pub(super) fn parse_stl(bytes: &[u8], path: &Path, scale: f32) -> Result<TriMesh, MeshError> {
    let len = bytes.len() as u64;
    let count = (bytes.len() >= 84).then(|| u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]));
    let binary_size_ok = count.is_some_and(|n| 84 + 50 * n as u64 == len);
    let first = bytes.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(bytes.len());
    let starts_solid = bytes[first..].len() >= 5 && bytes[first..first + 5].eq_ignore_ascii_case(b"solid");

    if starts_solid {
        match parse_ascii_stl(bytes, path, scale) {
            Ok(m) => return Ok(m),
            Err(e) if !binary_size_ok && !bytes.contains(&0) => return Err(e),
            Err(e) if !binary_size_ok => {
                // Binary-looking data behind a "solid" header: report it as a binary file.
                return Err(binary_size_error(path, len, count).unwrap_or(e));
            }
            Err(_) => {}
        }
    }
    if binary_size_ok {
        return parse_binary_stl(bytes, path, scale);
    }
    Err(binary_size_error(path, len, count)
        .unwrap_or_else(|| error(path, None, "not a valid STL file".into())))
}

fn binary_size_error(path: &Path, len: u64, count: Option<u32>) -> Option<MeshError> {
    let message = match count {
        None => format!(
            "not a valid STL file: it does not start with 'solid' (ASCII STL) and is too short for a binary \
             STL ({len} bytes, a binary STL has at least 84)"
        ),
        Some(n) => {
            let want = 84 + 50 * n as u64;
            if want == len {
                return None;
            }
            format!(
                "not a valid binary STL file: its header says {n} triangles, which take 84 + 50 x {n} = {want} \
                 bytes, but the file has {len} bytes (truncated or not an STL file; an ASCII STL must start \
                 with 'solid')"
            )
        }
    };
    Some(error(path, None, message))
}

fn parse_binary_stl(bytes: &[u8], path: &Path, scale: f32) -> Result<TriMesh, MeshError> {
    let n = (bytes.len() - 84) / 50;
    if n == 0 {
        return Err(error(
            path,
            None,
            "binary STL has no triangles; a closed triangle mesh is needed".into(),
        ));
    }
    let mut welder = Welder::default();
    welder.mesh.triangles.reserve(n);
    for t in 0..n {
        let rec = &bytes[84 + 50 * t..84 + 50 * (t + 1)];
        let mut corners = [[0.0f32; 3]; 3];
        for (v, corner) in corners.iter_mut().enumerate() {
            for (a, c) in corner.iter_mut().enumerate() {
                let o = 12 + 12 * v + 4 * a;
                let raw = f32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]]);
                *c = raw * scale;
                if !c.is_finite() {
                    return Err(error(
                        path,
                        None,
                        format!(
                            "binary STL triangle {} (of {n}) has a non-finite vertex coordinate {raw}",
                            t + 1
                        ),
                    ));
                }
            }
        }
        welder.polygon(&corners);
    }
    Ok(welder.mesh)
}

fn parse_ascii_stl(bytes: &[u8], path: &Path, scale: f32) -> Result<TriMesh, MeshError> {
    #[derive(PartialEq)]
    enum St {
        Start,
        Solid,
        Facet,
        Loop,
        EndLoop,
        Done,
    }
    let mut st = St::Start;
    let mut welder = Welder::default();
    let mut poly: Vec<[f32; 3]> = Vec::new();
    let mut last_line = 0;
    for (ln, text) in lines(bytes) {
        let mut toks = text.split_ascii_whitespace();
        let Some(kw) = toks.next() else { continue };
        last_line = ln;
        let fail = |m: String| error(path, Some(ln), m);
        let is = |w: &str| kw.eq_ignore_ascii_case(w);
        let found = || format!("found '{}'", shown(text.trim()));
        match st {
            St::Start | St::Done => {
                if is("solid") {
                    st = St::Solid;
                } else if st == St::Start {
                    return Err(fail(format!("expected 'solid', {}", found())));
                } else {
                    return Err(fail(format!(
                        "expected 'solid' or the end of the file after 'endsolid', {}",
                        found()
                    )));
                }
            }
            St::Solid => {
                if is("facet") {
                    st = St::Facet;
                } else if is("endsolid") {
                    st = St::Done;
                } else {
                    return Err(fail(format!("expected 'facet normal nx ny nz' or 'endsolid', {}", found())));
                }
            }
            St::Facet => {
                if is("outer") && toks.next().is_some_and(|t| t.eq_ignore_ascii_case("loop")) {
                    poly.clear();
                    st = St::Loop;
                } else {
                    return Err(fail(format!("expected 'outer loop', {}", found())));
                }
            }
            St::Loop => {
                if is("vertex") {
                    let c: Vec<&str> = toks.collect();
                    if c.len() != 3 {
                        return Err(fail(format!(
                            "expected 'vertex x y z' with 3 coordinates, found {}",
                            c.len()
                        )));
                    }
                    let mut p = [0.0f32; 3];
                    for (a, tok) in c.iter().enumerate() {
                        p[a] = coordinate(tok, scale).map_err(fail)?;
                    }
                    poly.push(p);
                } else if is("endloop") {
                    if poly.len() < 3 {
                        return Err(fail(format!("a facet needs at least 3 vertices, found {}", poly.len())));
                    }
                    welder.polygon(&poly);
                    st = St::EndLoop;
                } else {
                    return Err(fail(format!("expected 'vertex x y z' or 'endloop', {}", found())));
                }
            }
            St::EndLoop => {
                if is("endfacet") {
                    st = St::Solid;
                } else {
                    return Err(fail(format!("expected 'endfacet', {}", found())));
                }
            }
        }
    }
    match st {
        St::Done => {}
        St::Start => {
            return Err(error(path, Some(last_line.max(1)), "expected 'solid', the file is empty".into()))
        }
        St::Solid => {
            return Err(error(
                path,
                Some(last_line),
                "the file ends without 'endsolid' (truncated ASCII STL?)".into(),
            ))
        }
        _ => {
            return Err(error(
                path,
                Some(last_line),
                "the file ends inside a facet (truncated ASCII STL?)".into(),
            ))
        }
    }
    if welder.mesh.triangles.is_empty() {
        return Err(error(path, None, "ASCII STL has no facets; a closed triangle mesh is needed".into()));
    }
    Ok(welder.mesh)
}
