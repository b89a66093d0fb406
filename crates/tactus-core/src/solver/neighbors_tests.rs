//! Tests of `neighbors.rs` (brute force against the grid, list order, capacity, buffers).

use super::*;

fn brute(points: &[Vec3], r: f32) -> Vec<Vec<u32>> {
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut v: Vec<u32> = (0..points.len() as u32)
                .filter(|&j| j as usize != i && (points[j as usize] - *p).length_squared() < r * r)
                .collect();
            v.sort();
            v
        })
        .collect()
}

fn check(points: &[Vec3], r: f32) {
    let mut g = NeighborGrid::new();
    g.update(points, r);
    let expect = brute(points, r);
    for (i, e) in expect.iter().enumerate() {
        let mut got = g.neighbors(i).to_vec();
        got.sort();
        assert_eq!(&got, e, "particle {i} at {}", points[i]);
    }
}

struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
}

#[test]
fn matches_brute_force_on_random_clouds() {
    let mut rng = Rng(0x9E3779B97F4A7C15);
    for n in [1usize, 2, 50, 700, 3000] {
        let pts: Vec<Vec3> = (0..n).map(|_| Vec3::new(rng.f(), rng.f(), rng.f()) * 0.6 - 0.3).collect();
        check(&pts, 0.04);
    }
}

#[test]
fn points_on_cell_borders() {
    // A lattice whose points sit exactly on cell boundaries and at exactly the radius.
    let r = 0.04f32;
    let mut pts = Vec::new();
    for i in 0..12 {
        for j in 0..12 {
            for k in 0..6 {
                pts.push(Vec3::new(i as f32, j as f32, k as f32) * (r * 0.5));
            }
        }
    }
    check(&pts, r);
}

#[test]
fn far_outside_the_initial_bounds_uses_hashing_and_stays_exact() {
    let mut rng = Rng(77);
    let mut pts: Vec<Vec3> = (0..2000).map(|_| Vec3::new(rng.f(), rng.f(), rng.f()) * 0.3).collect();
    // Particles far away (as after a blow-up) and a cluster there.
    for k in 0..50 {
        pts.push(Vec3::new(1.0e4, -3.0e4, 2.0e4) + Vec3::new(rng.f(), rng.f(), rng.f()) * 0.05 + Vec3::X * k as f32 * 1e-3);
    }
    pts.push(Vec3::new(-5.0e5, 0.0, 0.0));
    let mut g = NeighborGrid::new();
    g.update(&pts, 0.04);
    assert!(g.moving.frame.hashed, "a huge bounding box should switch to hashing");
    check(&pts, 0.04);
    // Re-using the same grid for a compact cloud goes back to dense and is still exact.
    let compact: Vec<Vec3> = pts[..2000].to_vec();
    g.update(&compact, 0.04);
    assert!(!g.moving.frame.hashed);
    check(&compact, 0.04);
}

#[test]
fn grouped_lists_leave_out_exactly_the_same_group_pairs() {
    let mut rng = Rng(5);
    let pts: Vec<Vec3> = (0..1500).map(|_| Vec3::new(rng.f(), rng.f(), rng.f()) * 0.3).collect();
    let groups: Vec<u32> = (0..pts.len()).map(|i| if i % 3 == 0 { NO_GROUP } else { (i % 2) as u32 }).collect();
    let keep = |i: usize, j: usize| groups[i] == NO_GROUP || groups[i] != groups[j];
    let mut g = NeighborGrid::new();
    g.update_grouped(&pts, 0.04, Some(&groups), None);
    for (i, e) in brute(&pts, 0.04).iter().enumerate() {
        let mut got = g.neighbors(i).to_vec();
        got.sort();
        let want: Vec<u32> = e.iter().copied().filter(|&j| keep(i, j as usize)).collect();
        assert_eq!(got, want);
    }
}

#[test]
fn non_finite_points_have_no_neighbours() {
    let pts = vec![Vec3::ZERO, Vec3::splat(f32::NAN), Vec3::new(0.01, 0.0, 0.0)];
    let mut g = NeighborGrid::new();
    g.update(&pts, 0.04);
    assert_eq!(g.neighbors(0), &[2]);
    assert!(g.neighbors(1).is_empty());
}

#[test]
fn uniform_group_cells_are_skipped_but_other_groups_are_found() {
    // Two touching lattice blocks, each one group: only pairs across the interface remain.
    let mut pts = Vec::new();
    let mut groups = Vec::new();
    for i in 0..16 {
        for j in 0..8 {
            for k in 0..8 {
                pts.push(Vec3::new(i as f32, j as f32, k as f32) * 0.02);
                groups.push(if i < 8 { 0 } else { 1 });
            }
        }
    }
    let mut g = NeighborGrid::new();
    g.update_grouped(&pts, 0.04, Some(&groups), None);
    for (i, e) in brute(&pts, 0.04).iter().enumerate() {
        let mut got = g.neighbors(i).to_vec();
        got.sort();
        let want: Vec<u32> = e.iter().copied().filter(|&j| groups[j as usize] != groups[i]).collect();
        assert_eq!(got, want, "particle {i}");
    }
}

#[test]
fn fixed_particles_are_found_and_find_only_moving_ones() {
    // A fixed floor (one group) under a moving cloud; the floor is sorted once and reused while the
    // cloud moves.
    let mut rng = Rng(11);
    let mut pts = Vec::new();
    let mut fixed = Vec::new();
    for i in 0..20 {
        for k in 0..20 {
            for j in 0..3 {
                pts.push(Vec3::new(i as f32 * 0.02, -(j as f32) * 0.02, k as f32 * 0.02));
                fixed.push(true);
            }
        }
    }
    for _ in 0..800 {
        pts.push(Vec3::new(rng.f() * 0.4, rng.f() * 0.1 + 0.005, rng.f() * 0.4));
        fixed.push(false);
    }
    let groups: Vec<u32> = fixed.iter().map(|&f| if f { 7 } else { NO_GROUP }).collect();
    let mut g = NeighborGrid::new();
    for round in 0..3 {
        g.update_grouped(&pts, 0.04, Some(&groups), Some(&fixed));
        for (i, e) in brute(&pts, 0.04).iter().enumerate() {
            let mut got = g.neighbors(i).to_vec();
            got.sort();
            let want: Vec<u32> = e.iter().copied().filter(|&j| !(fixed[i] && fixed[j as usize])).collect();
            assert_eq!(got, want, "round {round}, particle {i}");
        }
        // Move the cloud (only the moving particles).
        for (p, &f) in pts.iter_mut().zip(&fixed) {
            if !f {
                *p += Vec3::new(0.003, -0.002, 0.001) * (round + 1) as f32;
            }
        }
    }
}

#[test]
fn moving_particles_around_and_beyond_a_fixed_tank_find_exactly_their_wall_neighbours() {
    // An open tank of fixed particles (floor and four walls, two layers) and a moving cloud that fills
    // it and spills past it on every side, up to three radii beyond the fixed table's cells: queries
    // from inside the fixed table (its row masks), from beside it (x cell outside it: the chord path)
    // and from far outside must all give exactly the brute-force lists.
    let (r, s) = (0.04f32, 0.02f32);
    let mut rng = Rng(41);
    let (mut pts, mut fixed) = (Vec::new(), Vec::new());
    for i in 0..16 {
        for j in 0..10 {
            for k in 0..16 {
                let wall = i < 2 || i >= 14 || k < 2 || k >= 14 || j < 2;
                if wall {
                    pts.push(Vec3::new(i as f32, j as f32, k as f32) * s);
                    fixed.push(true);
                }
            }
        }
    }
    for _ in 0..2500 {
        pts.push(Vec3::new(rng.f() * 0.6 - 0.15, rng.f() * 0.45 - 0.12, rng.f() * 0.6 - 0.15));
        fixed.push(false);
    }
    let groups: Vec<u32> = fixed.iter().map(|&f| if f { 7 } else { NO_GROUP }).collect();
    let mut g = NeighborGrid::new();
    g.update_grouped(&pts, r, Some(&groups), Some(&fixed));
    assert!(!g.fixed.rows.is_empty() && !g.fixed.frame.hashed, "the fixed table should be dense, with row masks");
    let beside = pts.iter().zip(&fixed).filter(|&(p, &f)| {
        let c = g.fixed.frame.coords(*p);
        !f && (c[0] < 0 || c[0] >= g.fixed.frame.dims[0]) && (0..3).all(|a| c[a] + SUB >= 0 && c[a] - SUB < g.fixed.frame.dims[a])
    });
    assert!(beside.count() > 10, "some moving particles should query the fixed table from beside it");
    for (i, e) in brute(&pts, r).iter().enumerate() {
        let mut got = g.neighbors(i).to_vec();
        got.sort();
        let want: Vec<u32> = e.iter().copied().filter(|&j| !(fixed[i] && fixed[j as usize])).collect();
        assert_eq!(got, want, "particle {i} at {}", pts[i]);
    }
}

#[test]
fn each_pair_found_once_gives_the_lists_of_the_full_scan_entry_for_entry() {
    // The lists are built from the forward half of each query block (each moving pair tested once,
    // written to both particles). Their order must be the full scan's, which every pass's summation
    // order (and so every output hash) follows: moving neighbours in the moving table's cell order,
    // then fixed ones in the fixed table's, then ordered by block; a fixed particle's list is the
    // moving particles that list it, in index order. Checked against that order built from brute
    // force, for a tank of fixed particles, a moving cloud in and around it in random index order
    // (so that index order is not cell order), a grouped (rigid-like) part of the cloud, and blocks.
    let (r, s) = (0.04f32, 0.02f32);
    let mut rng = Rng(97);
    let (mut pts, mut fixed) = (Vec::new(), Vec::new());
    for i in 0..14 {
        for j in 0..8 {
            for k in 0..14 {
                if i < 2 || i >= 12 || k < 2 || k >= 12 || j < 2 {
                    pts.push(Vec3::new(i as f32, j as f32, k as f32) * s);
                    fixed.push(true);
                }
            }
        }
    }
    let first_moving = pts.len() as u32;
    for _ in 0..2400 {
        pts.push(Vec3::new(rng.f() * 0.34 - 0.03, rng.f() * 0.2 - 0.03, rng.f() * 0.34 - 0.03));
        fixed.push(false);
    }
    let n = pts.len() as u32;
    let groups: Vec<u32> = (0..n).map(|i| if fixed[i as usize] { 7 } else if i % 5 == 0 { 3 } else { NO_GROUP }).collect();
    let blocks: Vec<(u32, u32)> = (0..n)
        .map(|i| if i < first_moving { (i, i + 1) } else { let lo = first_moving + (i - first_moving) / 64 * 64; (lo, (lo + 64).min(n)) })
        .collect();
    let mut g = NeighborGrid::new();
    for round in 0..2 {
        g.update_blocked(&pts, r, Some(&groups), Some(&fixed), Some(&blocks));
        assert!(!g.moving.frame.hashed);
        let pairs = |i: usize| -> Vec<u32> {
            let keep = |j: usize| j != i && (pts[j] - pts[i]).length_squared() < r * r && !(fixed[i] && fixed[j]) && (groups[i] == NO_GROUP || groups[i] != groups[j]);
            (0..n).filter(|&j| keep(j as usize)).collect()
        };
        for i in 0..n as usize {
            let mut want = pairs(i);
            if !fixed[i] {
                want.sort_by_key(|&j| (fixed[j as usize], if fixed[j as usize] { g.fixed.rank[j as usize] } else { g.moving.rank[j as usize] }));
                let (lo, hi) = blocks[i];
                let above = |j: u32| j as usize > i && j < hi;
                let shared = partition(&mut want, above);
                partition(&mut want[shared..], |j| !above(j) && !(lo..i as u32).contains(&j));
            }
            assert_eq!(g.neighbors(i), &want[..], "round {round}, particle {i} (fixed: {})", fixed[i]);
        }
        for (p, &f) in pts.iter_mut().zip(&fixed) {
            if !f {
                *p += Vec3::new(rng.f() - 0.5, rng.f() - 0.5, rng.f() - 0.5) * 0.01;
            }
        }
    }
}

#[test]
fn floor_without_the_library_call_is_the_library_floor() {
    let mut rng = Rng(13);
    let mut xs = vec![0.0f32, -0.0, 0.5, -0.5, 1.0, -1.0, -1.5, 8388607.5, -8388607.5, 8388608.0, -8388609.0, 3.0e9, -3.0e9, f32::MAX, f32::MIN, f32::INFINITY, f32::NEG_INFINITY, f32::NAN];
    xs.extend((0..100_000).map(|k| (rng.f() - 0.5) * 10f32.powi(k % 9 - 2)));
    xs.extend([f32::EPSILON, -f32::EPSILON, 1.0 - f32::EPSILON / 2.0, -1.0 + f32::EPSILON / 2.0, -1.0e-30]);
    for x in xs {
        assert_eq!(floor(x), x.floor() as i64, "x = {x:e}");
    }
}

#[test]
fn blocked_lists_give_each_block_pair_to_its_lower_particle() {
    // Blocks of 64 consecutive indices over a random cloud: same neighbour sets as without blocks,
    // ordered as (in block above i | outside block | in block below i).
    let mut rng = Rng(21);
    let pts: Vec<Vec3> = (0..1500).map(|_| Vec3::new(rng.f(), rng.f(), rng.f()) * 0.25).collect();
    let blocks: Vec<(u32, u32)> = (0..pts.len() as u32).map(|i| (i / 64 * 64, (i / 64 * 64 + 64).min(pts.len() as u32))).collect();
    let mut g = NeighborGrid::new();
    g.update_blocked(&pts, 0.04, None, None, Some(&blocks));
    let mut upper_pairs = std::collections::HashSet::new();
    for (i, e) in brute(&pts, 0.04).iter().enumerate() {
        let (lo, hi) = blocks[i];
        let mut got = g.neighbors(i).to_vec();
        got.sort();
        assert_eq!(&got, e, "particle {i}");
        let (upper, shared) = g.upper_neighbors(i);
        assert_eq!(upper, &g.neighbors(i)[..upper.len()]);
        let in_block = |j: u32| (lo..hi).contains(&j);
        assert!(upper[..shared].iter().all(|&j| in_block(j) && j as usize > i));
        assert!(upper[shared..].iter().all(|&j| !in_block(j)));
        assert!(g.neighbors(i)[upper.len()..].iter().all(|&j| in_block(j) && (j as usize) < i));
        for &j in &upper[..shared] {
            assert!(upper_pairs.insert((i, j as usize)));
        }
    }
    // Every pair inside a block is shared exactly once, from its lower particle.
    let inside: usize = (0..pts.len()).map(|i| g.neighbors(i).iter().filter(|&&j| blocks[i] == blocks[j as usize]).count()).sum();
    assert_eq!(2 * upper_pairs.len(), inside);
}

#[test]
fn a_spreading_cloud_keeps_its_buffers_and_its_list_order() {
    // A cloud that spreads to 8 times its volume (a fluid leaving an open tank): past the room reserved
    // at the first build the table is hashed at the same corner. The lists must equal brute force and,
    // entry for entry, those of a fresh (dense) grid, with no buffer of the cell table reallocated.
    let mut rng = Rng(31);
    let start: Vec<Vec3> = (0..1500).map(|_| Vec3::new(rng.f(), rng.f(), rng.f()) * 0.2).collect();
    let mut g = NeighborGrid::new();
    g.update(&start, 0.04);
    assert!(!g.moving.frame.hashed);
    let buffers = |g: &NeighborGrid| (g.moving.cell_start.as_ptr(), g.moving.cell_group.as_ptr(), g.moving.scatter.as_ptr());
    let before = buffers(&g);
    for scale in [1.2f32, 1.5, 2.0] {
        let pts: Vec<Vec3> = start.iter().map(|&p| p * scale).collect();
        g.update(&pts, 0.04);
        assert_eq!(buffers(&g), before, "scale {scale}: a cell table buffer moved");
        check(&pts, 0.04);
        let mut fresh = NeighborGrid::new();
        fresh.update(&pts, 0.04);
        assert!(!fresh.moving.frame.hashed);
        for i in 0..pts.len() {
            assert_eq!(g.neighbors(i), fresh.neighbors(i), "scale {scale}, particle {i}: order differs");
        }
    }
    assert!(g.moving.frame.hashed, "the cloud should have outgrown the reserved cells");
}

#[test]
fn capacity_grows_for_dense_clusters() {
    // 400 particles within one radius: everyone neighbours everyone.
    let mut rng = Rng(3);
    let pts: Vec<Vec3> = (0..400).map(|_| Vec3::new(rng.f(), rng.f(), rng.f()) * 0.02).collect();
    check(&pts, 0.04);
}
