//! Geometry: shapes and their sampling into particles on a lattice at the scene's spacing (kept apart
//! from the solver, as Rapier keeps its geometry in parry). `shape.rs`: the shapes, their volumes and
//! signed distances; `mesh_query.rs`: the mesh BVH, winding number and distance queries; `lattice.rs`:
//! the lattice fill.
//!
//! # Lattice
//! Every shape is sampled on a regular cubic lattice of step `spacing` in its local frame. Along each axis
//! the lattice is centred on the centre of the shape's local bounding box `[lo, hi]`: with
//! `n = round((hi - lo) / spacing)` the points are `centre + (i + 0.5 - n/2)·spacing`, `i = 0..n`.
//! For the primitives (centred on the origin, extent `[-a, a]`) this means the points are symmetric about
//! 0: offsets `(k + 0.5)·spacing` when `n` is even and `k·spacing` when `n` is odd, and a box of size
//! `n·spacing` gets exactly `n` particles per axis (half extent 0.2 at spacing 0.02: 20 per axis at
//! ±0.01, ±0.03, …; half extent 0.25: 25 per axis at 0, ±0.02, …). For a mesh the lattice is anchored at
//! its bounding box min + spacing/2 when the box is a whole number of spacings long, and otherwise shifted
//! by half the left-over so that it stays centred (so a mesh box samples exactly like [`Shape::Box`]).
//! These are exactly the lattice points inside the bounding box.
//!
//! Kept points are returned in Morton (z-order) order of their lattice indices (lexicographic, x fastest,
//! for lattices longer than 2²¹ points along an axis). The output is deterministic.
//!
//! # Inside tests
//! Primitives use their signed distance function (a point on the surface counts as inside). Meshes use
//! the generalized winding number (Jacobson et al. 2013): inside when `|w| > 0.5`, so small holes and an
//! inverted orientation are tolerated. It is evaluated with a bounding volume hierarchy whose far clusters
//! are approximated by their dipole term (Barill et al. 2018); near clusters are summed exactly.
//!
//! # Shells
//! With `shell_thickness = Some(t)` only inside points within distance `t` of the surface are kept
//! (primitives: signed distance ≥ −t; meshes: unsigned distance to the nearest triangle ≤ t).
//! The other inside points form the *cavity*. With `open_top` the lid is removed: in every vertical
//! (local y) lattice column that contains cavity points, the shell points above the topmost cavity point
//! are dropped. For a box this drops exactly the points with `y > half_extents.y − t` that are not within
//! `t` of a side wall (an open tank), likewise for a cylinder (a cup); a sphere becomes a bowl whose rim is
//! the ring of the shell that has no cavity below it, a capsule a rounded cup, a mesh loses whatever lies
//! above its cavity. `open_top` without a shell is ignored (a solid has no cavity).

mod lattice;
mod mesh_query;
mod shape;
#[cfg(test)]
mod tests;

pub use lattice::{sample, MAX_CANDIDATES};
pub use mesh_query::{mesh_report, MeshReport};
pub use shape::{analytic_volume, SampleError, Shape, TriMesh};
pub(crate) use lattice::estimate_count;
pub(crate) use shape::Material;
