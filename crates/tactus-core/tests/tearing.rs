//! Tearing: reference bonds of a deformable body break for good once their strain exceeds the material's
//! `tear_strain` (`tear` in crates/tactus-core/src/solver/elastic.rs).

mod common;

use std::collections::HashSet;

use common::*;
use glam::Vec3;
use tactus_core::*;

const S: f32 = 0.01;

/// A bar along x, `n` × 4 × 4 particles, of a soft tissue that tears at `tear` strain.
fn bar(n: usize, tear: f32, viscosity: f32) -> BodyDesc {
    let mut b = body("bar", MatterState::Deformable, cuboid(Vec3::new(n as f32 * S, 4.0 * S, 4.0 * S)), Vec3::ZERO);
    b.material = MaterialDesc { density: 1000.0, viscosity, young_modulus: 2.0e4, poisson_ratio: 0.3, tear_strain: Some(tear), ..Default::default() };
    b
}

fn zero_g_world() -> WorldDesc {
    let mut w = world(S);
    w.gravity = Vec3::ZERO;
    // Without gravity the default speed of sound (and speed bound) is 1 m/s; pressure only acts between
    // freed particles here.
    w.solver.speed_of_sound = Some(10.0);
    w
}

/// The live bonds (i < j) of every particle.
fn live_bonds(model: &Model, state: &State) -> HashSet<(usize, usize)> {
    let mut set = HashSet::new();
    for i in 0..model.particle_count() {
        for b in state.bonds.of(model, i) {
            let j = b.j as usize;
            set.insert((i.min(j), i.max(j)));
        }
    }
    set
}

fn rest_of(model: &Model, i: usize, j: usize) -> Vec3 {
    model.particles().rest_position[j] - model.particles().rest_position[i]
}

/// The engineering strain of a bond: |x_j − x_i| / |x⁰_j − x⁰_i| − 1 (positive in tension).
fn bond_strain(xi: Vec3, xj: Vec3, rest: Vec3) -> f32 {
    (xj - xi).length() / rest.length() - 1.0
}

/// The two end slabs (two particles deep) of the bar.
fn ends(model: &Model) -> (Vec<usize>, Vec<usize>) {
    let r = model.bodies()[0].particles.clone();
    let (lo, hi) = r.clone().map(|i| model.particles().rest_position[i].x).fold((f32::MAX, f32::MIN), |(a, b), x| (a.min(x), b.max(x)));
    let left = r.clone().filter(|&i| model.particles().rest_position[i].x < lo + 1.5 * S).collect();
    let right = r.filter(|&i| model.particles().rest_position[i].x > hi - 1.5 * S).collect();
    (left, right)
}

/// Place the end slabs `pull` m out from their rest positions, at rest-relative velocity ±`speed`.
fn hold_ends(model: &Model, state: &mut State, (left, right): &(Vec<usize>, Vec<usize>), pull: f32, speed: f32) {
    for (set, sign) in [(left, -1.0f32), (right, 1.0)] {
        for &i in set {
            state.position[i] = model.particles().rest_position[i] + Vec3::X * (sign * pull);
            state.velocity[i] = Vec3::X * (sign * speed);
        }
    }
}

/// A bar pulled at both ends: every bond that breaks is over the threshold when it breaks, no live bond
/// ever is, and the bar does come apart.
#[test]
fn pulled_bar_breaks_where_the_strain_first_exceeds_the_threshold_and_never_below() {
    let tear = 0.25;
    let (model, mut state) = build(&SceneDesc { world: zero_g_world(), bodies: vec![bar(16, tear, 1.0)] }).unwrap();
    let held = ends(&model);
    let speed = 0.05; // m/s per end: strain rate 0.1 / 0.16 m ≈ 0.6 /s
    let mut live = live_bonds(&model, &state);
    let total = live.len();
    let (mut t, mut first_break_at) = (0.0f32, None);
    while t < 1.0 {
        hold_ends(&model, &mut state, &held, speed * t, speed);
        step(&model, &mut state, &Inputs::default()).unwrap();
        t += model.solver().dt;
        // Positions do not change after the force pass of a step: the strains now are those tearing saw.
        let now = live_bonds(&model, &state);
        for &(i, j) in live.difference(&now) {
            let e = bond_strain(state.position[i], state.position[j], rest_of(&model, i, j));
            assert!(e > tear, "bond {i}-{j} broke at strain {e} ≤ the threshold {tear} (t = {t} s)");
            first_break_at.get_or_insert(t);
        }
        for &(i, j) in &now {
            let e = bond_strain(state.position[i], state.position[j], rest_of(&model, i, j));
            assert!(e <= tear, "bond {i}-{j} is at strain {e} over the threshold {tear} and did not break (t = {t} s)");
        }
        assert_eq!(state.bonds.broken as usize, total - now.len(), "broken bonds are counted once each");
        live = now;
    }
    let first = first_break_at.expect("the bar never tore");
    // The mean strain of the bar when it first tore is below the threshold (the strain is highest where it
    // breaks, next to the held ends), but of its order: the bar was pulled, not shaken apart.
    let mean = 2.0 * speed * first / (16.0 * S - S);
    assert!(mean > 0.25 * tear && mean <= tear, "first tear at mean strain {mean}, threshold {tear}");
    // Torn through: some cross-section has no bond left across it.
    let r = model.bodies()[0].particles.clone();
    let cut = (1..15).any(|k| {
        let x = -8.0 * S + k as f32 * S;
        !live.iter().any(|&(i, j)| (model.particles().rest_position[i].x - x) * (model.particles().rest_position[j].x - x) < 0.0)
    });
    assert!(cut, "the bar is not torn through after 1 s ({} of {total} bonds broken)", total - live.len());
    assert!(r.clone().all(|i| state.position[i].is_finite()));
}

/// A bar held at a strain below the threshold for 10 s breaks no bond.
#[test]
fn bar_held_below_the_threshold_for_ten_seconds_breaks_no_bond() {
    let tear = 0.25;
    let (model, mut state) = build(&SceneDesc { world: zero_g_world(), bodies: vec![bar(16, tear, 1.0)] }).unwrap();
    let held = ends(&model);
    // Stretch slowly to 8% mean strain over 1 s, then hold for 10 s (the strain is highest next to the held
    // ends: about 1.7 times the mean).
    let pull = 0.5 * 0.08 * 15.0 * S;
    let mut t = 0.0f32;
    let mut peak = 0.0f32;
    while t < 11.0 {
        let ramp = (t / 1.0).min(1.0);
        hold_ends(&model, &mut state, &held, pull * ramp, if t < 1.0 { pull } else { 0.0 });
        step(&model, &mut state, &Inputs::default()).unwrap();
        t += model.solver().dt;
        if state.step % 100 == 0 {
            for i in model.bodies()[0].particles.clone() {
                for b in state.bonds.of(&model, i) {
                    peak = peak.max(bond_strain(state.position[i], state.position[b.j as usize], rest_of(&model, i, b.j as usize)));
                }
            }
        }
    }
    assert!(peak > 0.08, "the bar was not really loaded (peak bond strain {peak})");
    assert_eq!(state.bonds.broken, 0, "bonds broke below the threshold (peak strain {peak}, threshold {tear})");
}

/// A bar flung apart in free space tears (into pieces and free particles) and keeps its total momentum.
#[test]
fn momentum_is_conserved_through_fracture() {
    let (model, mut state) = build(&SceneDesc { world: zero_g_world(), bodies: vec![bar(16, 0.1, 0.5)] }).unwrap();
    let r = model.bodies()[0].particles.clone();
    // A fast uneven stretch (strain rates 20 and 5 /s) plus a drift, so the total momentum is not zero by
    // symmetry: the bar breaks into pieces and free particles.
    for i in r.clone() {
        let x = model.particles().rest_position[i];
        state.velocity[i] = Vec3::new(20.0 * x.x + 0.3, 5.0 * x.y, 0.1);
    }
    let p0 = total_momentum(&model, &state);
    let scale: f64 = r.clone().map(|i| (state.velocity[i].length() * model.particles().mass[i]) as f64).sum();
    run(&model, &mut state, 0.3);
    assert!(state.bonds.broken > 20, "only {} bonds broke", state.bonds.broken);
    assert!(state.bonds.freed > 0, "no particle was freed: the free-particle path is not exercised");
    let p = total_momentum(&model, &state);
    assert!((p - p0).length() < 1e-5 * scale, "momentum {p0} -> {p} (scale {scale})");
}

/// A bar that tears under its own weight across a static edge stays finite and comes to rest on the ground.
#[test]
fn torn_body_stays_finite_and_settles() {
    // Laid across a 2 cm edge, the bar's 7 cm overhangs bend it: the root strain 3 ρ g L² / (E t) ≈ 0.18
    // exceeds the threshold at the top face.
    let mut b = bar(16, 0.12, 2.0);
    b.position = Vec3::new(0.0, 0.12 + 0.5 * S, 0.0);
    let mut edge = body("edge", MatterState::Static, cuboid(Vec3::new(0.02, 0.1, 0.2)), Vec3::new(0.0, 0.05, 0.0));
    edge.material.viscosity = 1.0;
    let mut floor = ground(S, 0.8, 3);
    floor.material.viscosity = 2.0;
    let (model, mut state) = build(&SceneDesc { world: world(S), bodies: vec![b, edge, floor] }).unwrap();
    let r = model.bodies()[0].particles.clone();
    let kinetic = |state: &State| r.clone().map(|i| 0.5 * model.particles().mass[i] as f64 * state.velocity[i].length_squared() as f64).sum::<f64>();
    let k0 = kinetic(&state) + r.clone().map(|i| model.particles().mass[i] as f64 * 9.81 * 0.2).sum::<f64>();
    run(&model, &mut state, 3.0);
    assert!(state.bonds.broken > 0, "the bar did not tear on the edge");
    assert!(r.clone().all(|i| state.position[i].is_finite() && state.velocity[i].is_finite()));
    let k = kinetic(&state);
    assert!(k < 1e-3 * k0, "still moving after 3 s: kinetic energy {k} J of {k0} J");
    let vmax = r.clone().map(|i| state.velocity[i].length()).fold(0.0, f32::max);
    assert!(vmax < 0.05, "fastest particle at {vmax} m/s after 3 s");
}

/// `tear_strain` must be positive and only on a deformable body; each error names the field.
#[test]
fn bad_tearing_parameters_are_refused_naming_the_field() {
    let refuse = |b: BodyDesc, field: &str| {
        let e = build(&SceneDesc { world: world(S), bodies: vec![b] }).unwrap_err();
        assert_eq!(e.field, field, "{e}");
        e.message
    };
    for v in [0.0, -0.1, f32::NAN] {
        let mut b = bar(8, 0.1, 0.0);
        b.material.tear_strain = Some(v);
        assert!(refuse(b, "material.tear_strain").contains("> 0"));
    }
    let mut rigid = bar(8, 0.1, 0.0);
    rigid.state = MatterState::Rigid;
    assert!(refuse(rigid, "material.tear_strain").contains("only deformable bodies tear"));
    let mut b = bar(8, 0.1, 0.0);
    b.material.tear_stress = Some(-1.0);
    refuse(b, "material.tear_stress");
    let mut b = bar(8, 0.1, 0.0);
    b.material.tear_strain = None;
    b.material.tear_stress = Some(1.0e3);
    assert!(refuse(b, "material.tear_stress").contains("tear_strain"));
}

/// Without `tear_strain` nothing breaks, however far the body is stretched.
#[test]
fn a_body_without_tear_strain_never_tears() {
    let mut b = bar(16, 0.1, 1.0);
    b.material.tear_strain = None;
    let (model, mut state) = build(&SceneDesc { world: zero_g_world(), bodies: vec![b] }).unwrap();
    let held = ends(&model);
    let mut t = 0.0;
    while t < 0.5 {
        hold_ends(&model, &mut state, &held, 0.05 * t, 0.05);
        step(&model, &mut state, &Inputs::default()).unwrap();
        t += model.solver().dt;
    }
    assert_eq!(state.bonds.broken, 0);
}

