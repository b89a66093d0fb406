//! Shapes in their local frame: primitives and closed triangle meshes, their validation, bounds,
//! volumes, signed distance functions, and the signed distance to a body's material (the overlap check).

use glam::{DVec3, Vec3};

use super::mesh_query::MeshQuery;
use crate::desc::FillDesc;

/// A closed triangle mesh in its local frame (m).
///
/// Triangles are counter-clockwise seen from outside (outward normals) by convention; the sampler also
/// accepts a consistently inverted mesh, and small holes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    pub vertices: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
}

/// Shapes in their local frame, centred on the local origin (meshes: as given).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Axis-aligned box with the given half extents (each finite and > 0).
    Box { half_extents: Vec3 },
    /// Sphere of the given radius (finite and > 0).
    Sphere { radius: f32 },
    /// Cylinder along the local y axis: radius > 0, `half_height` (half its length) > 0.
    Cylinder { radius: f32, half_height: f32 },
    /// Capsule along the local y axis: `half_height` is half the length of the straight part (≥ 0;
    /// 0 gives a sphere), radius > 0. Total length `2·(half_height + radius)`.
    Capsule { radius: f32, half_height: f32 },
    /// Closed triangle mesh, in its own coordinates (not re-centred).
    Mesh(TriMesh),
}

/// Why a shape could not be sampled. The message says what is wrong and what is allowed.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleError(pub String);

impl std::fmt::Display for SampleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SampleError {}

/// The thickest shell a primitive can have and keep a cavity: its inradius (box: half its smallest size;
/// sphere and capsule: the radius; cylinder: the smaller of radius and half height). `None` for meshes,
/// whose cavity is checked on the lattice.
pub fn inradius(shape: &Shape) -> Option<f32> {
    match shape {
        Shape::Box { half_extents } => Some(half_extents.min_element()),
        Shape::Sphere { radius } | Shape::Capsule { radius, .. } => Some(*radius),
        Shape::Cylinder { radius, half_height } => Some(radius.min(*half_height)),
        Shape::Mesh(_) => None,
    }
}

pub(super) fn inradius_words(shape: &Shape) -> String {
    match shape {
        Shape::Box { half_extents: h } => {
            let axis = if h.x <= h.y && h.x <= h.z { "x" } else if h.y <= h.z { "y" } else { "z" };
            format!("the box is {} m thick on {axis}, half of it {} m", 2.0 * h.min_element(), h.min_element())
        }
        Shape::Sphere { radius } => format!("the sphere's radius is {radius} m"),
        Shape::Capsule { radius, .. } => format!("the capsule's radius is {radius} m"),
        Shape::Cylinder { radius, half_height } if radius <= half_height => format!("the cylinder's radius is {radius} m"),
        Shape::Cylinder { half_height, .. } => format!("the cylinder's half height is {half_height} m"),
        Shape::Mesh(_) => "a mesh".into(),
    }
}

/// Total triangle area of a mesh, m².
pub(super) fn mesh_area(m: &TriMesh) -> f64 {
    m.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|v| m.vertices[v as usize].as_dvec3());
            0.5 * (b - a).cross(c - a).length()
        })
        .sum()
}

/// Exact volume of a shape in m³. Meshes: divergence theorem over the triangles, absolute value
/// (triangles with out-of-range indices are skipped; a non-closed mesh gives an approximate value).
pub fn analytic_volume(shape: &Shape) -> f32 {
    use std::f32::consts::PI;
    match shape {
        Shape::Box { half_extents: h } => 8.0 * h.x * h.y * h.z,
        Shape::Sphere { radius: r } => 4.0 / 3.0 * PI * r * r * r,
        Shape::Cylinder { radius: r, half_height: h } => PI * r * r * 2.0 * h,
        Shape::Capsule { radius: r, half_height: h } => PI * r * r * 2.0 * h + 4.0 / 3.0 * PI * r * r * r,
        Shape::Mesh(m) => {
            let v = |i: u32| m.vertices.get(i as usize).map(|p| p.as_dvec3());
            let mut six_vol = 0.0f64;
            for t in &m.triangles {
                if let (Some(a), Some(b), Some(c)) = (v(t[0]), v(t[1]), v(t[2])) {
                    six_vol += a.dot(b.cross(c));
                }
            }
            (six_vol / 6.0).abs() as f32
        }
    }
}

pub(super) fn err<T>(msg: String) -> Result<T, SampleError> {
    Err(SampleError(msg))
}

fn positive(what: &str, v: f32) -> Result<(), SampleError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        err(format!("{what} must be finite and > 0, got {v}"))
    }
}

pub(super) fn validate_shape(shape: &Shape) -> Result<(), SampleError> {
    match shape {
        Shape::Box { half_extents: h } => {
            if !(h.is_finite() && h.min_element() > 0.0) {
                return err(format!(
                    "box half_extents must be finite and > 0 on every axis, got [{}, {}, {}]",
                    h.x, h.y, h.z
                ));
            }
        }
        Shape::Sphere { radius } => positive("sphere radius", *radius)?,
        Shape::Cylinder { radius, half_height } => {
            positive("cylinder radius", *radius)?;
            positive("cylinder half_height", *half_height)?;
        }
        Shape::Capsule { radius, half_height } => {
            positive("capsule radius", *radius)?;
            if !(half_height.is_finite() && *half_height >= 0.0) {
                return err(format!(
                    "capsule half_height must be finite and >= 0 (0 gives a sphere), got {half_height}"
                ));
            }
        }
        Shape::Mesh(m) => {
            if m.triangles.is_empty() {
                return err("mesh has no triangles; a closed triangle mesh is needed".into());
            }
            let nv = m.vertices.len();
            for (ti, t) in m.triangles.iter().enumerate() {
                if let Some(&v) = t.iter().find(|&&v| v as usize >= nv) {
                    return err(if nv == 0 {
                        format!("mesh triangle {ti} refers to vertex {v}, but the mesh has no vertices")
                    } else {
                        format!(
                            "mesh triangle {ti} refers to vertex {v}, but the mesh has {nv} vertices \
                             (allowed indices 0..={})",
                            nv - 1
                        )
                    });
                }
            }
            if let Some((vi, p)) = m.vertices.iter().enumerate().find(|(_, p)| !p.is_finite()) {
                return err(format!(
                    "mesh vertex {vi} is not finite: [{}, {}, {}]; coordinates must be finite numbers",
                    p.x, p.y, p.z
                ));
            }
        }
    }
    Ok(())
}

/// Local bounding box (f64). Meshes: over the vertices their triangles use.
pub(super) fn bounds(shape: &Shape) -> (DVec3, DVec3) {
    let sym = |h: DVec3| (-h, h);
    match shape {
        Shape::Box { half_extents } => sym(half_extents.as_dvec3()),
        Shape::Sphere { radius } => sym(DVec3::splat(*radius as f64)),
        Shape::Cylinder { radius, half_height } => {
            let r = *radius as f64;
            sym(DVec3::new(r, *half_height as f64, r))
        }
        Shape::Capsule { radius, half_height } => {
            let r = *radius as f64;
            sym(DVec3::new(r, *half_height as f64 + r, r))
        }
        Shape::Mesh(m) => {
            let mut lo = DVec3::splat(f64::INFINITY);
            let mut hi = DVec3::splat(f64::NEG_INFINITY);
            for t in &m.triangles {
                for &v in t {
                    let p = m.vertices[v as usize].as_dvec3();
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
            }
            (lo, hi)
        }
    }
}

/// Signed distance of `p` to a primitive (negative inside). Not used for meshes.
pub(super) fn sdf(shape: &Shape, p: Vec3) -> f32 {
    match shape {
        Shape::Box { half_extents } => {
            let q = p.abs() - *half_extents;
            q.max(Vec3::ZERO).length() + q.max_element().min(0.0)
        }
        Shape::Sphere { radius } => p.length() - radius,
        Shape::Cylinder { radius, half_height } => {
            let dx = (p.x * p.x + p.z * p.z).sqrt() - radius;
            let dy = p.y.abs() - half_height;
            dx.max(dy).min(0.0) + (dx.max(0.0).powi(2) + dy.max(0.0).powi(2)).sqrt()
        }
        Shape::Capsule { radius, half_height } => {
            let c = Vec3::new(0.0, p.y.clamp(-half_height, *half_height), 0.0);
            (p - c).length() - radius
        }
        Shape::Mesh(_) => f32::NAN,
    }
}

/// Signed distance to a body's material in its local frame, for the overlap check (`crate::checks`):
/// negative inside the material, whose depth it gives. The material is the shape, or for a shell the wall
/// (points of the cavity are outside it). Primitives use their signed distance function; meshes the
/// winding number for the sign and the distance to the nearest triangle. An open top is not cut out: the
/// lid region counts as wall.
pub struct Material<'a> {
    shape: &'a Shape,
    shell: Option<f32>,
    mesh: Option<MeshQuery>,
}

impl<'a> Material<'a> {
    pub fn new(shape: &'a Shape, fill: &FillDesc) -> Self {
        let mesh = match shape {
            Shape::Mesh(m) if validate_shape(shape).is_ok() => Some(MeshQuery::new(m)),
            _ => None,
        };
        Material { shape, shell: fill.shell_thickness, mesh }
    }

    /// Signed distance (m) of local point `p` to the material: < 0 inside, > 0 outside.
    pub fn signed_distance(&self, p: Vec3) -> f32 {
        let d = match (&self.mesh, self.shape) {
            (Some(q), _) => {
                let p = p.as_dvec3();
                let d = q.distance(p) as f32;
                if q.winding_number(p).abs() > 0.5 { -d } else { d }
            }
            (None, Shape::Mesh(_)) => f32::INFINITY,
            (None, shape) => sdf(shape, p),
        };
        match self.shell {
            Some(t) => d.max(-t - d),
            None => d,
        }
    }
}
