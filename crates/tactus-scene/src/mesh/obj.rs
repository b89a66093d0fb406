//! Wavefront OBJ (`.obj`): `v x y z [w]` and `f` lines; face corners may be written `v`, `v/vt`,
//! `v/vt/vn` or `v//vn`; indices start at 1, negative ones count back from the last vertex defined so
//! far; polygons are fan-triangulated. Every other line is ignored.

use std::path::Path;

use glam::Vec3;
use tactus_core::TriMesh;

use super::{coordinate, error, lines, shown, MeshError};

/// One face corner after parsing: the line, the index as written and its 0-based value (negative indices
/// already resolved against the vertices defined so far).
struct Corner {
    line: usize,
    written: i64,
    index: i64,
}

pub(super) fn parse_obj(bytes: &[u8], path: &Path, scale: f32) -> Result<TriMesh, MeshError> {
    let mut vertices: Vec<Vec3> = Vec::new();
    // Faces as runs of corners, triangulated once all vertices are known (positive indices may legally be
    // checked only against the whole file).
    let mut corners: Vec<Corner> = Vec::new();
    let mut faces: Vec<(usize, usize)> = Vec::new();
    for (ln, text) in lines(bytes) {
        let text = text.split('#').next().unwrap_or("");
        let mut toks = text.split_ascii_whitespace();
        let fail = |m: String| error(path, Some(ln), m);
        match toks.next() {
            Some("v") => {
                let c: Vec<&str> = toks.collect();
                if c.len() < 3 {
                    return Err(fail(format!("vertex needs 3 coordinates 'v x y z', found {}", c.len())));
                }
                let mut p = [0.0f32; 3];
                for (a, tok) in c.iter().take(3).enumerate() {
                    p[a] = coordinate(tok, scale).map_err(fail)?;
                }
                vertices.push(Vec3::from_array(p));
            }
            Some("f") => {
                let start = corners.len();
                for tok in toks {
                    let first = tok.split('/').next().unwrap_or("");
                    if first.is_empty() {
                        return Err(fail(format!("face corner '{}' has no vertex index", shown(tok))));
                    }
                    let written: i64 = first
                        .parse()
                        .map_err(|_| fail(format!("face index '{}' is not an integer", shown(first))))?;
                    let index = if written > 0 {
                        written - 1
                    } else if written < 0 {
                        let index = vertices.len() as i64 + written;
                        if index < 0 {
                            return Err(fail(format!(
                                "face index {written} out of range (only {} vertices are defined before \
                                 this line)",
                                vertices.len()
                            )));
                        }
                        index
                    } else {
                        return Err(fail(
                            "face index 0 is invalid (OBJ indices start at 1; negative ones count back \
                             from the last vertex)"
                                .into(),
                        ));
                    };
                    corners.push(Corner { line: ln, written, index });
                }
                let n = corners.len() - start;
                if n < 3 {
                    return Err(fail(format!("face needs at least 3 vertices, found {n}")));
                }
                faces.push((start, n));
            }
            _ => {}
        }
    }
    if faces.is_empty() {
        return Err(error(
            path,
            None,
            format!(
                "no faces ('f' lines) found ({} vertices); a closed triangle mesh is needed",
                vertices.len()
            ),
        ));
    }
    let nv = vertices.len();
    let mut resolved = Vec::with_capacity(corners.len());
    for c in &corners {
        if c.index as u64 >= nv as u64 || c.index > u32::MAX as i64 {
            return Err(error(
                path,
                Some(c.line),
                format!("face index {} out of range (file has {nv} vertices)", c.written),
            ));
        }
        resolved.push(c.index as u32);
    }
    let mut triangles = Vec::with_capacity(corners.len());
    for &(start, n) in &faces {
        let f = &resolved[start..start + n];
        for i in 1..n - 1 {
            triangles.push([f[0], f[i], f[i + 1]]);
        }
    }
    Ok(TriMesh { vertices, triangles })
}
