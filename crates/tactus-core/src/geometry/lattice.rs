//! Sampling a shape into particles on the lattice at the scene's spacing (see the module documentation
//! of [`crate::geometry`]): candidate lattice points, their classification (out, kept, cavity), the
//! open top, and the Morton order of the kept points.

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use super::mesh_query::MeshQuery;
use super::shape::{analytic_volume, bounds, err, inradius, inradius_words, mesh_area, sdf, validate_shape, SampleError, Shape};
use crate::desc::FillDesc;
use crate::math::{morton_decode, morton_encode};

/// The most lattice points (inside the bounding box) a single shape may be sampled from.
pub const MAX_CANDIDATES: u64 = 20_000_000;

/// Lattice points (local frame) inside `shape`, at `spacing`, filled as `fill` says.
/// See the module documentation for the lattice, the inside tests, shells and open tops.
pub fn sample(shape: &Shape, fill: &FillDesc, spacing: f32) -> Result<Vec<Vec3>, SampleError> {
    if !(spacing.is_finite() && spacing > 0.0) {
        return err(format!("spacing must be finite and > 0, got {spacing}"));
    }
    validate_shape(shape)?;
    let shell = match fill.shell_thickness {
        None => None,
        Some(t) if t.is_finite() && t > 0.0 => Some(t),
        Some(t) => return err(format!("shell_thickness must be finite and > 0, got {t}")),
    };

    if let (Some(t), Some(r)) = (shell, inradius(shape)) {
        if t >= r {
            return err(format!(
                "shell of thickness {t} m is as thick as the shape itself ({}), so it would leave no cavity; \
                 use a shell thinner than {r} m, or leave the shell out for a solid body",
                inradius_words(shape)
            ));
        }
    }
    let (n, c0) = lattice_dims(shape, spacing);
    let s = spacing as f64;
    if n.iter().any(|&v| v < 1.0) {
        return err(no_particles(spacing, None));
    }
    let total = n[0] * n[1] * n[2];
    if total > MAX_CANDIDATES as f64 {
        return err(format!(
            "shape needs {total:.0} candidate lattice points ({} x {} x {}) at spacing {spacing}, more than the \
             limit of {MAX_CANDIDATES}; increase the spacing or make the shape smaller",
            n[0], n[1], n[2]
        ));
    }
    let dims = [n[0] as usize, n[1] as usize, n[2] as usize];
    let lattice = Lattice { dims, c0, s };

    let tol = 1e-5 * spacing.max(shell.unwrap_or(0.0));
    let classifier = Classifier::new(shape, shell.map(|t| t + tol));
    let total = dims[0] * dims[1] * dims[2];
    let mut grid: Vec<u8> = (0..total)
        .into_par_iter()
        .with_min_len(256)
        .map(|idx| classifier.classify(lattice.point(lattice.ijk(idx))))
        .collect();

    if fill.open_top && shell.is_some() {
        let (nx, ny) = (dims[0], dims[1]);
        grid.par_chunks_mut(nx * ny).for_each(|layer| {
            for i in 0..nx {
                let top_cavity = (0..ny).rev().find(|&j| layer[i + nx * j] == CAVITY);
                if let Some(jc) = top_cavity {
                    for j in jc + 1..ny {
                        if layer[i + nx * j] == KEEP {
                            layer[i + nx * j] = OUT;
                        }
                    }
                }
            }
        });
    }

    let morton = dims.iter().all(|&d| d <= 1 << 21);
    let points: Vec<Vec3> = if morton {
        let mut keys: Vec<u64> = grid
            .par_iter()
            .enumerate()
            .with_min_len(1024)
            .filter(|(_, &c)| c == KEEP)
            .map(|(idx, _)| {
                let [i, j, k] = lattice.ijk(idx);
                morton_encode(i as u64, j as u64, k as u64)
            })
            .collect();
        keys.par_sort_unstable();
        keys.par_iter()
            .with_min_len(1024)
            .map(|&key| {
                let (i, j, k) = morton_decode(key);
                lattice.point([i as usize, j as usize, k as usize])
            })
            .collect()
    } else {
        grid.par_iter()
            .enumerate()
            .with_min_len(1024)
            .filter(|(_, &c)| c == KEEP)
            .map(|(idx, _)| lattice.point(lattice.ijk(idx)))
            .collect()
    };
    if points.is_empty() {
        return err(no_particles(spacing, shell));
    }
    if let (Some(t), Shape::Mesh(_)) = (shell, shape) {
        if !grid.contains(&CAVITY) {
            return err(format!(
                "shell of thickness {t} m leaves no cavity in this mesh at spacing {spacing} (every inside lattice \
                 point is within {t} m of the surface): the shell is as thick as the shape; use a thinner shell, \
                 or leave the shell out for a solid body"
            ));
        }
    }
    Ok(points)
}

/// Lattice points per axis of `shape`'s local bounding box at `spacing` (see the module documentation),
/// and the first lattice point on each axis.
fn lattice_dims(shape: &Shape, spacing: f32) -> ([f64; 3], [f64; 3]) {
    let (lo, hi) = bounds(shape);
    let s = spacing as f64;
    let mut n = [0f64; 3];
    let mut c0 = [0f64; 3];
    for a in 0..3 {
        let ext = (hi[a] - lo[a]).max(0.0);
        n[a] = (ext / s).round();
        c0[a] = 0.5 * (lo[a] + hi[a]) - 0.5 * (n[a] - 1.0) * s;
    }
    (n, c0)
}

/// Estimated particle count of `shape` filled as `fill` at `spacing`, computed from volumes alone (no
/// sampling, nothing allocated): the volume of the material over spacing³, at most the number of lattice
/// points in the bounding box. The material is the whole shape, or for a shell the shape less its cavity
/// (primitives: the shape shrunk by the thickness; meshes: at most surface area × thickness). An open top
/// is not subtracted, so shells are over-estimated by their lid. Lattice counts of curved shapes differ
/// from the volume by a surface term (a sphere of radius 5 spacings: within 3%).
pub fn estimate_count(shape: &Shape, fill: &FillDesc, spacing: f32) -> u64 {
    if validate_shape(shape).is_err() || !(spacing.is_finite() && spacing > 0.0) {
        return 0;
    }
    let (n, _) = lattice_dims(shape, spacing);
    let candidates = n[0] * n[1] * n[2];
    let volume = analytic_volume(shape) as f64;
    let material = match fill.shell_thickness.filter(|t| t.is_finite() && *t > 0.0) {
        None => volume,
        Some(t) => {
            let t = t as f64;
            let cavity = match shape {
                Shape::Box { half_extents: h } => {
                    let h = h.as_dvec3() - DVec3::splat(t);
                    if h.min_element() > 0.0 { 8.0 * h.x * h.y * h.z } else { 0.0 }
                }
                Shape::Sphere { radius } => (4.0 / 3.0) * std::f64::consts::PI * (*radius as f64 - t).max(0.0).powi(3),
                Shape::Cylinder { radius, half_height } => {
                    let (r, h) = ((*radius as f64 - t).max(0.0), (*half_height as f64 - t).max(0.0));
                    std::f64::consts::PI * r * r * 2.0 * h
                }
                Shape::Capsule { radius, half_height } => {
                    let r = (*radius as f64 - t).max(0.0);
                    std::f64::consts::PI * r * r * (2.0 * *half_height as f64 + 4.0 / 3.0 * r)
                }
                Shape::Mesh(m) => (volume - mesh_area(m) * t).max(0.0),
            };
            (volume - cavity).max(0.0)
        }
    };
    let s3 = (spacing as f64).powi(3);
    (material / s3).ceil().min(candidates).max(0.0) as u64
}

fn no_particles(spacing: f32, shell: Option<f32>) -> String {
    match shell {
        None => format!("shape yields no particles at spacing {spacing}; make it larger than the spacing"),
        Some(t) => format!(
            "shell of thickness {t} yields no particles at spacing {spacing}; make the shell thicker \
             (at least half the spacing) or the shape larger than the spacing"
        ),
    }
}

struct Lattice {
    dims: [usize; 3],
    c0: [f64; 3],
    s: f64,
}

impl Lattice {
    #[inline]
    fn ijk(&self, idx: usize) -> [usize; 3] {
        let [nx, ny, _] = self.dims;
        [idx % nx, (idx / nx) % ny, idx / (nx * ny)]
    }

    #[inline]
    fn point(&self, [i, j, k]: [usize; 3]) -> Vec3 {
        Vec3::new(
            (self.c0[0] + i as f64 * self.s) as f32,
            (self.c0[1] + j as f64 * self.s) as f32,
            (self.c0[2] + k as f64 * self.s) as f32,
        )
    }
}

// ---------------------------------------------------------------------------------------------------------
// Classification of lattice points

const OUT: u8 = 0;
/// Kept: inside (solid fill) or in the shell.
const KEEP: u8 = 1;
/// Inside, deeper than the shell thickness (shell fills only).
const CAVITY: u8 = 2;

enum Classifier<'a> {
    Primitive { shape: &'a Shape, shell: Option<f32> },
    Mesh { query: MeshQuery, shell: Option<f64> },
}

impl<'a> Classifier<'a> {
    fn new(shape: &'a Shape, shell: Option<f32>) -> Self {
        match shape {
            Shape::Mesh(m) => Classifier::Mesh { query: MeshQuery::new(m), shell: shell.map(|t| t as f64) },
            _ => Classifier::Primitive { shape, shell },
        }
    }

    fn classify(&self, p: Vec3) -> u8 {
        match self {
            Classifier::Primitive { shape, shell } => {
                let d = sdf(shape, p);
                if d > 0.0 || d.is_nan() {
                    OUT
                } else {
                    match shell {
                        Some(t) if -d > *t => CAVITY,
                        _ => KEEP,
                    }
                }
            }
            Classifier::Mesh { query, shell } => {
                let q = p.as_dvec3();
                if query.winding_number(q).abs() <= 0.5 {
                    OUT
                } else {
                    match shell {
                        Some(t) if !query.within(q, *t) => CAVITY,
                        _ => KEEP,
                    }
                }
            }
        }
    }
}
