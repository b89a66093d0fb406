//! Mesh queries over a bounding volume hierarchy: the generalized winding number (Jacobson et al. 2013)
//! with far clusters approximated by their dipole term (Barill et al. 2018), the distance to the nearest
//! triangle, and the report on a mesh's edges and winding number that the scene reader prints.

use glam::DVec3;
use rayon::prelude::*;

use super::shape::{bounds, Shape, TriMesh};

/// What the reader reports about a mesh before sampling it: its edges, and its generalized winding
/// number on a lattice of `samples` points (16³ cell centres of its bounding box).
#[derive(Clone, Debug, PartialEq)]
pub struct MeshReport {
    pub triangles: usize,
    /// Edges used by one triangle only (holes; 0 for a closed mesh). Vertices at the same position count
    /// as one.
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub non_manifold_edges: usize,
    /// Edges whose two triangles run along them the same way (inconsistent orientation).
    pub misoriented_edges: usize,
    /// Signed volume (divergence theorem), m³: negative for an inside-out mesh.
    pub signed_volume: f64,
    /// 0 when the bounding box is flat (no thickness on some axis).
    pub samples: usize,
    /// Samples with |w| > 0.5 (what the sampler keeps).
    pub inside: usize,
    /// Samples with 0.1 < |w| < 0.9: neither clearly inside nor clearly outside (a hole, an open surface).
    pub ambiguous: usize,
    /// Samples inside with w < 0 (the inside-out orientation).
    pub negative: usize,
    pub w_min: f64,
    pub w_max: f64,
}

impl MeshReport {
    /// A closed, consistently and outward oriented mesh with a clean winding number.
    pub fn is_clean(&self) -> bool {
        self.boundary_edges == 0
            && self.non_manifold_edges == 0
            && self.misoriented_edges == 0
            && self.negative == 0
            && self.ambiguous * 20 <= self.samples
    }

    /// The winding number statistics in words.
    pub fn winding_words(&self) -> String {
        if self.samples == 0 {
            return "its bounding box is flat (no thickness on some axis), so nothing is inside it".into();
        }
        format!(
            "winding number at {} points of its bounding box: {} inside (|w| > 0.5), {} ambiguous \
             (0.1 < |w| < 0.9), range [{:.2}, {:.2}]",
            self.samples, self.inside, self.ambiguous, self.w_min, self.w_max
        )
    }
}

/// Edge and winding number statistics of a mesh (triangles with out-of-range indices are skipped).
pub fn mesh_report(m: &TriMesh) -> MeshReport {
    use std::collections::HashMap;
    let nv = m.vertices.len();
    let tris: Vec<[u32; 3]> = m.triangles.iter().copied().filter(|t| t.iter().all(|&v| (v as usize) < nv)).collect();
    // Vertices at the same position are one vertex (OBJ files often split them by normal).
    let mut canon: HashMap<[u32; 3], u32> = HashMap::new();
    let id: Vec<u32> = m.vertices.iter().enumerate().map(|(i, p)| *canon.entry(p.to_array().map(f32::to_bits)).or_insert(i as u32)).collect();
    let mut edges: HashMap<(u32, u32), (u32, i32)> = HashMap::new();
    for t in &tris {
        for k in 0..3 {
            let (a, b) = (id[t[k] as usize], id[t[(k + 1) % 3] as usize]);
            if a == b {
                continue;
            }
            let e = edges.entry((a.min(b), a.max(b))).or_insert((0, 0));
            e.0 += 1;
            e.1 += if a < b { 1 } else { -1 };
        }
    }
    let boundary_edges = edges.values().filter(|e| e.0 == 1).count();
    let non_manifold_edges = edges.values().filter(|e| e.0 > 2).count();
    let misoriented_edges = edges.values().filter(|e| e.0 == 2 && e.1 != 0).count();
    let mesh = TriMesh { vertices: m.vertices.clone(), triangles: tris };
    let signed_volume = {
        let v = |i: u32| mesh.vertices[i as usize].as_dvec3();
        mesh.triangles.iter().map(|t| v(t[0]).dot(v(t[1]).cross(v(t[2])))).sum::<f64>() / 6.0
    };
    const N: usize = 16;
    let mut report = MeshReport {
        triangles: mesh.triangles.len(),
        boundary_edges,
        non_manifold_edges,
        misoriented_edges,
        signed_volume,
        samples: 0,
        inside: 0,
        ambiguous: 0,
        negative: 0,
        w_min: 0.0,
        w_max: 0.0,
    };
    if mesh.triangles.is_empty() || !mesh.vertices.iter().all(|p| p.is_finite()) {
        return report;
    }
    let (lo, hi) = bounds(&Shape::Mesh(mesh.clone()));
    if (hi - lo).min_element() <= 0.0 {
        // Flat: it has no inside to sample.
        return report;
    }
    let query = MeshQuery::new(&mesh);
    let w: Vec<f64> = (0..N * N * N)
        .into_par_iter()
        .map(|idx| {
            let f = DVec3::new((idx % N) as f64, ((idx / N) % N) as f64, (idx / (N * N)) as f64);
            query.winding_number(lo + (hi - lo) * (f + 0.5) / N as f64)
        })
        .collect();
    report.samples = w.len();
    report.inside = w.iter().filter(|w| w.abs() > 0.5).count();
    report.ambiguous = w.iter().filter(|w| w.abs() > 0.1 && w.abs() < 0.9).count();
    report.negative = w.iter().filter(|&&w| w < -0.5).count();
    report.w_min = w.iter().copied().fold(f64::INFINITY, f64::min);
    report.w_max = w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    report
}

/// Far-field criterion: a cluster is approximated by its dipole when the query point is farther than
/// `BETA` × the cluster radius from the cluster centre.
const BETA: f64 = 3.0;
const LEAF_SIZE: usize = 8;

struct Node {
    lo: DVec3,
    hi: DVec3,
    /// Area-weighted centroid of the cluster's triangles.
    centre: DVec3,
    /// Largest distance from `centre` to a vertex of the cluster.
    radius: f64,
    /// Sum of the area vectors (½ (b − a) × (c − a)) of the cluster's triangles.
    area: DVec3,
    start: u32,
    /// Number of triangles for a leaf, 0 for an inner node (children: `self + 1` and `right`).
    count: u32,
    right: u32,
}

pub(super) struct MeshQuery {
    tris: Vec<[DVec3; 3]>,
    nodes: Vec<Node>,
}

impl MeshQuery {
    pub(super) fn new(m: &TriMesh) -> Self {
        let mut tris: Vec<[DVec3; 3]> =
            m.triangles.iter().map(|t| t.map(|v| m.vertices[v as usize].as_dvec3())).collect();
        let mut nodes = Vec::with_capacity(2 * tris.len() / LEAF_SIZE + 2);
        build_node(&mut tris, 0, &mut nodes);
        MeshQuery { tris, nodes }
    }

    /// Generalized winding number at `q`: ≈ 1 inside an outward-oriented closed mesh, 0 outside.
    pub(super) fn winding_number(&self, q: DVec3) -> f64 {
        let mut stack = [0u32; 128];
        let mut sp = 1;
        let mut sum = 0.0;
        while sp > 0 {
            sp -= 1;
            let ni = stack[sp];
            let node = &self.nodes[ni as usize];
            let d = node.centre - q;
            let d2 = d.length_squared();
            if d2 > (BETA * node.radius).powi(2) {
                sum += node.area.dot(d) / (d2 * d2.sqrt());
            } else if node.count > 0 {
                let start = node.start as usize;
                for t in &self.tris[start..start + node.count as usize] {
                    sum += solid_angle(t, q);
                }
            } else {
                stack[sp] = ni + 1;
                stack[sp + 1] = node.right;
                sp += 2;
            }
        }
        sum / (4.0 * std::f64::consts::PI)
    }

    /// Distance from `q` to the nearest triangle.
    pub(super) fn distance(&self, q: DVec3) -> f64 {
        let mut best2 = f64::INFINITY;
        let mut stack = [0u32; 128];
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let ni = stack[sp];
            let node = &self.nodes[ni as usize];
            let gap = (node.lo - q).max(q - node.hi).max(DVec3::ZERO);
            if gap.length_squared() >= best2 {
                continue;
            }
            if node.count > 0 {
                let start = node.start as usize;
                for tri in &self.tris[start..start + node.count as usize] {
                    best2 = best2.min((closest_point_triangle(q, tri) - q).length_squared());
                }
            } else {
                stack[sp] = ni + 1;
                stack[sp + 1] = node.right;
                sp += 2;
            }
        }
        best2.sqrt()
    }

    /// Whether some triangle is within distance `t` of `q`.
    pub(super) fn within(&self, q: DVec3, t: f64) -> bool {
        let t2 = t * t;
        let mut stack = [0u32; 128];
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let ni = stack[sp];
            let node = &self.nodes[ni as usize];
            let gap = (node.lo - q).max(q - node.hi).max(DVec3::ZERO);
            if gap.length_squared() > t2 {
                continue;
            }
            if node.count > 0 {
                let start = node.start as usize;
                for tri in &self.tris[start..start + node.count as usize] {
                    if (closest_point_triangle(q, tri) - q).length_squared() <= t2 {
                        return true;
                    }
                }
            } else {
                stack[sp] = ni + 1;
                stack[sp + 1] = node.right;
                sp += 2;
            }
        }
        false
    }
}

fn build_node(tris: &mut [[DVec3; 3]], start: usize, nodes: &mut Vec<Node>) -> u32 {
    let me = nodes.len();
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    let mut area = DVec3::ZERO;
    let mut weighted = DVec3::ZERO;
    let mut weight = 0.0;
    for t in tris.iter() {
        for v in t {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        let n = 0.5 * (t[1] - t[0]).cross(t[2] - t[0]);
        area += n;
        let a = n.length();
        weighted += a * (t[0] + t[1] + t[2]) / 3.0;
        weight += a;
    }
    let centre = if weight > 0.0 { weighted / weight } else { 0.5 * (lo + hi) };
    let radius = tris.iter().flat_map(|t| t.iter()).map(|v| (*v - centre).length()).fold(0.0, f64::max);
    nodes.push(Node { lo, hi, centre, radius, area, start: start as u32, count: 0, right: 0 });
    if tris.len() <= LEAF_SIZE {
        nodes[me].count = tris.len() as u32;
        return me as u32;
    }
    // Median split of the centroids along the longest axis of their bounds.
    let centroid = |t: &[DVec3; 3]| t[0] + t[1] + t[2];
    let mut clo = DVec3::splat(f64::INFINITY);
    let mut chi = DVec3::splat(f64::NEG_INFINITY);
    for t in tris.iter() {
        clo = clo.min(centroid(t));
        chi = chi.max(centroid(t));
    }
    let ext = chi - clo;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = tris.len() / 2;
    tris.select_nth_unstable_by(mid, |a, b| centroid(a)[axis].total_cmp(&centroid(b)[axis]));
    let (left, right) = tris.split_at_mut(mid);
    build_node(left, start, nodes);
    let r = build_node(right, start + mid, nodes);
    nodes[me].right = r;
    me as u32
}

/// Signed solid angle of triangle `t` seen from `q` (Van Oosterom & Strackee 1983).
#[inline]
pub(super) fn solid_angle(t: &[DVec3; 3], q: DVec3) -> f64 {
    let a = t[0] - q;
    let b = t[1] - q;
    let c = t[2] - q;
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let det = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    2.0 * det.atan2(den)
}

/// Closest point to `p` on triangle `t` (Ericson, Real-Time Collision Detection, 5.1.5).
fn closest_point_triangle(p: DVec3, t: &[DVec3; 3]) -> DVec3 {
    let [a, b, c] = *t;
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}
