//! Probes declared in the description (`BodyDesc::probe`): a static probe reads the contact force on it,
//! equal and opposite to the force on what it carries (Newton's third law, pair by pair); a static body
//! that is not a probe gets no force at all (its particles are skipped: they never move).

mod common;

use common::*;
use glam::Vec3;
use tactus_core::*;

const S: f32 = 0.02;

/// A rigid box dropped 1 cm onto a static ground (a probe or not); calls `each(model, state)` after every
/// step of 0.3 s.
fn drop_box(probe: bool, mut each: impl FnMut(&Model, &State)) {
    let mut floor = ground(S, 0.4, 3);
    floor.probe = probe;
    let mut boxed = body("box", MatterState::Rigid, cuboid(Vec3::splat(0.1)), Vec3::new(0.0, 0.05 + S + 0.01, 0.0));
    boxed.material.density = 500.0;
    let (model, mut state) = build(&SceneDesc { world: world(S), bodies: vec![floor, boxed] }).unwrap();
    assert_eq!(model.static_force(0), probe);
    let steps = (0.3 / model.solver().dt as f64).round() as usize;
    for _ in 0..steps {
        step(&model, &mut state, &Inputs::default()).unwrap();
        each(&model, &state);
    }
}

#[test]
fn a_static_probe_reads_the_reaction_of_what_it_carries() {
    let mut contact = 0;
    drop_box(true, |model, state| {
        let (on_ground, on_box) = (state.body_force[0], state.body_force[1]);
        if on_box.y > 0.2 * model.rigids()[0].mass * 9.81 {
            contact += 1;
        }
        // Action and reaction, to the rounding of the f32 pair forces summed in f64.
        assert!((on_ground + on_box).length() <= 1e-4 * on_box.length().max(1e-9), "ground {on_ground} vs box {on_box}");
    });
    assert!(contact > 10, "the box never pressed on the ground ({contact} steps)");
}

#[test]
fn a_static_body_that_is_not_a_probe_gets_no_force() {
    let mut contact = 0;
    drop_box(false, |model, state| {
        if state.body_force[1].y > 0.2 * model.rigids()[0].mass * 9.81 {
            contact += 1;
        }
        assert_eq!(state.body_force[0], glam::DVec3::ZERO);
        assert!(model.bodies()[0].particles.clone().all(|i| state.force[i] == Vec3::ZERO));
    });
    assert!(contact > 10, "the box never pressed on the ground ({contact} steps)");
}
