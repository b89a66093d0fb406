//! A deformable body's surface skinned to its particles: point-based skinning after Müller et al. 2004.
//!
//! At rest every vertex `X_v` is bound to the particles `j` within the binding radius `h` of it, with
//! weights `w_j = (1 − |X_v − X_j|² / h²)³` (the nearest particle alone when none is that close). Each frame
//! the vertex follows the corotated motion of its particles:
//!
//! `x_v = Σ_j w_j (x_j + R_j (X_v − X_j)) / Σ_j w_j`
//!
//! with `R_j` the particle's corotation (the rotation the elastic solver extracts from its deformation
//! gradient), and its normal is turned the same way, `n_v ∝ Σ_j w_j R_j N_v`. A triangle is dropped when one
//! of its edges has grown by more than the tear length beyond its rest length: where the body has torn,
//! the particles on either side have separated and the surface between them is gone. The particles that
//! those triangles' vertices follow most ([`Skin::torn_particles`]) are the torn edge, which the renderer
//! draws with its screen-space surface.

use std::collections::HashMap;

use glam::{IVec3, Quat, Vec3};

use crate::SurfaceMesh;

/// A surface bound to a body's particles.
#[derive(Clone, Debug)]
pub struct Skin {
    rest: SurfaceMesh,
    /// Per vertex, its bound particles: `bound[start[v]..start[v + 1]]`, (particle, weight), weights
    /// normalised to sum 1.
    start: Vec<u32>,
    bound: Vec<(u32, f32)>,
    /// Per bound entry: the vertex at rest relative to its particle at rest, `X_v − X_j` (what the device
    /// skinning pass needs instead of the rest particles).
    offsets: Vec<Vec3>,
    tear: f32,
    mesh: SurfaceMesh,
    /// Triangles dropped at the last [`Skin::deform`].
    torn: usize,
    /// The particles with the largest weight of the vertices of those triangles (each once).
    torn_particles: Vec<u32>,
    /// Per particle: already in `torn_particles` (scratch).
    marked: Vec<bool>,
}

impl Skin {
    /// Binds `rest` (the surface at rest, in the frame of the particles' rest positions) to the particles at
    /// `rest_particles` within `radius` of each vertex. `tear`: how far an edge may stretch beyond its rest
    /// length before its triangles are dropped.
    pub fn bind(rest: SurfaceMesh, rest_particles: &[Vec3], radius: f32, tear: f32) -> Self {
        let h = radius.max(1e-9);
        let cell = |p: Vec3| (p / h).floor().as_ivec3();
        let mut grid: HashMap<IVec3, Vec<u32>> = HashMap::new();
        for (j, &p) in rest_particles.iter().enumerate() {
            if p.is_finite() {
                grid.entry(cell(p)).or_default().push(j as u32);
            }
        }
        let mut start = Vec::with_capacity(rest.positions.len() + 1);
        let mut bound = Vec::new();
        let mut offsets = Vec::new();
        start.push(0);
        for &x in &rest.positions {
            let first = bound.len();
            let c = cell(x);
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        for &j in grid.get(&(c + IVec3::new(dx, dy, dz))).map_or(&[][..], |v| v.as_slice()) {
                            let q = 1.0 - (x - rest_particles[j as usize]).length_squared() / (h * h);
                            if q > 0.0 {
                                bound.push((j, q * q * q));
                            }
                        }
                    }
                }
            }
            if bound.len() == first {
                // Farther than the radius from every particle: follow the nearest one.
                let nearest = rest_particles
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| p.is_finite())
                    .min_by(|a, b| (x - *a.1).length_squared().total_cmp(&(x - *b.1).length_squared()));
                if let Some((j, _)) = nearest {
                    bound.push((j as u32, 1.0));
                }
            }
            let sum: f32 = bound[first..].iter().map(|b| b.1).sum();
            for b in &mut bound[first..] {
                b.1 /= sum;
                offsets.push(x - rest_particles[b.0 as usize]);
            }
            start.push(bound.len() as u32);
        }
        let mesh = rest.clone();
        let marked = vec![false; rest_particles.len()];
        Self { rest, start, bound, offsets, tear, mesh, torn: 0, torn_particles: Vec::new(), marked }
    }

    /// The binding as the device skinning pass reads it: per vertex the range of its entries, per entry
    /// (particle, weight, `X_v − X_j`); and the tear length.
    pub(crate) fn binding(&self) -> (&[u32], &[(u32, f32)], &[Vec3], f32) {
        (&self.start, &self.bound, &self.offsets, self.tear)
    }

    /// The rest surface.
    pub fn rest(&self) -> &SurfaceMesh {
        &self.rest
    }

    /// The surface as of the last [`Skin::deform`] (the rest surface before the first).
    pub fn mesh(&self) -> &SurfaceMesh {
        &self.mesh
    }

    /// How many triangles the last [`Skin::deform`] dropped as torn.
    pub fn torn_triangles(&self) -> usize {
        self.torn
    }

    /// The particles along the tear of the last [`Skin::deform`]: for each vertex of a dropped triangle, the
    /// particle it follows most (indices as given to [`Skin::bind`]).
    pub fn torn_particles(&self) -> &[u32] {
        &self.torn_particles
    }

    /// Moves the surface with the particles: `positions` and `rotations` (corotations R_j), indexed like the
    /// rest particles given to [`Skin::bind`]. Allocates nothing once the surface has been deformed once.
    pub fn deform(&mut self, positions: &[Vec3], rotations: &[Quat], rest_particles: &[Vec3]) {
        let m = &mut self.mesh;
        for v in 0..self.rest.positions.len() {
            let (xr, nr) = (self.rest.positions[v], self.rest.normals[v]);
            let (mut x, mut n) = (Vec3::ZERO, Vec3::ZERO);
            for &(j, w) in &self.bound[self.start[v] as usize..self.start[v + 1] as usize] {
                let j = j as usize;
                let r = rotations.get(j).copied().unwrap_or(Quat::IDENTITY);
                let (xj, xj0) = (positions.get(j).copied().unwrap_or(Vec3::NAN), rest_particles[j]);
                x += w * (xj + r * (xr - xj0));
                n += w * (r * nr);
            }
            m.positions[v] = x;
            let n = n.normalize_or(nr);
            m.normals[v] = n;
            m.outward[v] = n;
        }
        m.indices.clear();
        self.torn = 0;
        for &j in &self.torn_particles {
            self.marked[j as usize] = false;
        }
        self.torn_particles.clear();
        let tear = self.tear;
        for t in self.rest.indices.chunks_exact(3) {
            let stretched = (0..3).any(|e| {
                let (a, b) = (t[e] as usize, t[(e + 1) % 3] as usize);
                let rest = (self.rest.positions[a] - self.rest.positions[b]).length();
                (m.positions[a] - m.positions[b]).length() > rest + tear
            });
            if stretched {
                self.torn += 1;
                for &v in t {
                    let bound = &self.bound[self.start[v as usize] as usize..self.start[v as usize + 1] as usize];
                    if let Some(&(j, _)) = bound.iter().max_by(|a, b| a.1.total_cmp(&b.1)) {
                        if !self.marked[j as usize] {
                            self.marked[j as usize] = true;
                            self.torn_particles.push(j);
                        }
                    }
                }
            } else {
                m.indices.extend_from_slice(t);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Shell, Tessellation};

    fn lattice(half: Vec3, s: f32) -> Vec<Vec3> {
        let n = (half * 2.0 / s).round().as_ivec3();
        let mut pts = Vec::new();
        for i in 0..n.x {
            for j in 0..n.y {
                for k in 0..n.z {
                    pts.push(-half + (Vec3::new(i as f32, j as f32, k as f32) + 0.5) * s);
                }
            }
        }
        pts
    }

    #[test]
    fn a_rigid_motion_of_the_particles_moves_the_surface_rigidly() {
        let (half, s) = (Vec3::new(0.1, 0.06, 0.08), 0.02);
        let rest_pts = lattice(half, s);
        let mesh = SurfaceMesh::cuboid(half, None::<Shell>, &Tessellation { segments: 16, max_edge: s });
        let mut skin = Skin::bind(mesh.clone(), &rest_pts, 2.0 * s, 2.0 * s);
        let q = Quat::from_axis_angle(Vec3::new(1.0, 2.0, 0.5).normalize(), 0.9);
        let shift = Vec3::new(0.3, -0.1, 0.2);
        let moved: Vec<Vec3> = rest_pts.iter().map(|&p| q * p + shift).collect();
        skin.deform(&moved, &vec![q; rest_pts.len()], &rest_pts);
        for (v, (&x, &n)) in skin.mesh().positions.iter().zip(&skin.mesh().normals).enumerate() {
            let want = q * mesh.positions[v] + shift;
            assert!((x - want).length() < 1e-5, "vertex {v}: {x} vs {want}");
            assert!((n - q * mesh.normals[v]).length() < 1e-5);
        }
        assert_eq!(skin.torn_triangles(), 0);
    }

    #[test]
    fn separated_particles_tear_the_surface_between_them() {
        let (half, s) = (Vec3::new(0.1, 0.04, 0.04), 0.02);
        let rest_pts = lattice(half, s);
        let mesh = SurfaceMesh::cuboid(half, None, &Tessellation { segments: 16, max_edge: s });
        let mut skin = Skin::bind(mesh, &rest_pts, 1.5 * s, 2.0 * s);
        // The two halves (x < 0 and x > 0) move 0.1 m apart.
        let moved: Vec<Vec3> = rest_pts.iter().map(|&p| p + Vec3::X * if p.x > 0.0 { 0.05 } else { -0.05 }).collect();
        skin.deform(&moved, &vec![Quat::IDENTITY; rest_pts.len()], &rest_pts);
        assert!(skin.torn_triangles() > 0, "the torn middle should lose triangles");
        // The torn edge: particles of the middle (at rest within two spacings of the cut), each once.
        let torn = skin.torn_particles();
        assert!(!torn.is_empty());
        for &j in torn {
            assert!(rest_pts[j as usize].x.abs() < 2.0 * s, "particle {j} at {} is not at the tear", rest_pts[j as usize]);
        }
        let mut unique = torn.to_vec();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), torn.len());
        // Every kept triangle lies wholly on one side.
        for t in skin.mesh().indices.chunks(3) {
            let xs = t.iter().map(|&i| skin.mesh().positions[i as usize].x);
            let (lo, hi) = xs.fold((f32::MAX, f32::MIN), |(a, b), x| (a.min(x), b.max(x)));
            assert!(!(lo < -0.03 && hi > 0.03), "a kept triangle spans the tear: {lo}..{hi}");
        }
    }
}
