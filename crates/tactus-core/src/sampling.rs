//! Shapes and their sampling into particles on a lattice at the scene's spacing.
//! (Placeholder signature; the sampling module is being written.)

use glam::Vec3;

/// A closed triangle mesh in its local frame (m).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    pub vertices: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
}

/// Shapes in their local frame, centred on the local origin (meshes: as given).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Axis-aligned box with the given half extents.
    Box { half_extents: Vec3 },
    Sphere { radius: f32 },
    /// Cylinder along the local y axis.
    Cylinder { radius: f32, half_height: f32 },
    /// Capsule along the local y axis: `half_height` is half the length of the straight part.
    Capsule { radius: f32, half_height: f32 },
    Mesh(TriMesh),
}

use crate::desc::FillDesc;

/// Why a shape could not be sampled.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleError(pub String);

/// Lattice points (local frame) inside `shape`, at `spacing`, filled as `fill` says.
pub fn sample(shape: &Shape, fill: &FillDesc, spacing: f32) -> Result<Vec<Vec3>, SampleError> {
    let _ = (shape, fill, spacing);
    unimplemented!("sampling is being written")
}
