//! The pipelined path of the GPU backend (`Backend::submit`, the ring of read-backs): it steps as the
//! synchronous step does, and the host state it shows is never more than the steps in flight old.

mod common;

use common::*;
use glam::DVec3;
use tactus_core::*;
use tactus_gpu::GpuBackend;

/// A constant wrench on the box (body 3 of the sloshing tank): the inputs do not change.
fn push() -> Inputs {
    Inputs { wrenches: vec![ExternalWrench { body: 3, force: DVec3::new(0.2, -0.5, 0.0), torque: DVec3::new(0.0, 0.0, 1e-3) }] }
}

fn same_state(a: &State, b: &State, what: &str) {
    assert_eq!((a.step, a.time), (b.step, b.time), "{what}: clock");
    assert_eq!(a.position, b.position, "{what}: positions");
    assert_eq!(a.velocity, b.velocity, "{what}: velocities");
    for (k, (ra, rb)) in a.rigids.iter().zip(&b.rigids).enumerate() {
        assert_eq!((ra.position, ra.orientation, ra.linear_momentum, ra.angular_momentum), (rb.position, rb.orientation, rb.linear_momentum, rb.angular_momentum), "{what}: rigid {k}");
    }
    assert_eq!(a.body_force, b.body_force, "{what}: body forces");
}

/// One step per submission, the inputs constant: the pipelined path runs the same operations in the
/// same order as the synchronous step (only when the host waits changes), so the trajectory is the same
/// bit for bit; while a step is in flight the host state is the previous step's (age 1).
#[test]
fn one_step_per_submission_is_the_synchronous_trajectory_bit_for_bit() {
    if !has_adapter() {
        return;
    }
    let (model, state) = build(&sloshing_tank()).unwrap();
    let inputs = push();
    let mut sync = GpuBackend::new(model.clone(), state.clone()).unwrap();
    let mut piped = GpuBackend::new(model, state).unwrap();
    for n in 1..=15u64 {
        sync.step(&inputs, &mut |_| {}).unwrap();
        piped.submit(&inputs, 1).unwrap();
        assert_eq!(piped.in_flight(), 1, "step {n}: one step in flight");
        assert_eq!(piped.state().step, n - 1, "step {n}: the host shows the step before");
    }
    piped.settle().unwrap();
    assert_eq!(piped.in_flight(), 0);
    sync.sync();
    piped.sync();
    same_state(sync.state(), piped.state(), "after 15 steps");
    let l = piped.readback_latency().unwrap();
    assert_eq!((l.submissions, l.steps), (15, 15));
    assert!(l.max_ms >= l.mean_ms && l.mean_ms > 0.0, "{l:?}");
}

/// Several steps per submission without rigid bodies: nothing the host integrates depends on the steps
/// in flight, so the particles' trajectory is the synchronous one bit for bit (the body sums are taken
/// about an older reference centre, so a body's torque agrees within round-off only); up to the ring's
/// depth of submissions may be in flight, and the host state is at most that many steps old.
#[test]
fn several_steps_per_submission_without_rigid_bodies_are_the_synchronous_trajectory() {
    if !has_adapter() {
        return;
    }
    let mut desc = sloshing_tank();
    desc.bodies.pop();
    let (model, state) = build(&desc).unwrap();
    let none = Inputs::default();
    let mut sync = GpuBackend::new(model.clone(), state.clone()).unwrap();
    let mut piped = GpuBackend::new(model, state).unwrap();
    for _ in 0..16 {
        sync.step(&none, &mut |_| {}).unwrap();
    }
    for s in 1..=4u64 {
        piped.submit(&none, 4).unwrap();
        let age = piped.in_flight();
        assert!(age >= 4 && age <= 4 * 3 && age % 4 == 0, "submission {s}: {age} steps in flight");
        assert_eq!(piped.state().step + age, 4 * s, "the host state plus the steps in flight are the steps submitted");
    }
    piped.settle().unwrap();
    sync.sync();
    piped.sync();
    let (a, b) = (sync.state(), piped.state());
    assert_eq!((a.step, a.position.clone(), a.velocity.clone(), a.body_force.clone()), (b.step, b.position.clone(), b.velocity.clone(), b.body_force.clone()));
    for (ta, tb) in a.body_torque.iter().zip(&b.body_torque) {
        assert!((*ta - *tb).length() <= 1e-4 * ta.length().max(1e-9), "torque {ta} against {tb}");
    }
}

/// Several steps per submission with a rigid body: each submission's first step uses the body wrench
/// just read back (as the synchronous step), the later ones hold it. In free fall (the box above the
/// water, its body wrench about zero) that is the synchronous trajectory within 1e-5 m over 24 steps
/// (6 submissions of 4), with the host state exactly k steps behind while in flight. In contact the held
/// wrench reaches the box up to k − 1 steps late, a delay in a stiff coupling, which puts energy in: the
/// box dropped onto the water at 0.5 m/s bounces off faster than in the synchronous run. So the backend
/// offers one step per submission when the scene has rigid bodies (the driver then never batches).
#[test]
fn several_steps_per_submission_hold_the_rigid_wrench_and_are_offered_only_without_rigid_bodies() {
    if !has_adapter() {
        return;
    }
    let inputs = push();
    let run = |desc: &SceneDesc, k: u32| {
        let (model, state) = build(desc).unwrap();
        let mut gpu = GpuBackend::new(model, state).unwrap();
        for s in 1..=(24 / k as u64) {
            gpu.submit(&inputs, k).unwrap();
            assert_eq!((gpu.in_flight(), gpu.state().step), (k as u64, k as u64 * (s - 1)), "submission {s}");
        }
        gpu.settle().unwrap();
        assert_eq!(gpu.state().step, 24);
        (gpu.state().rigids[0], gpu.max_steps_per_submission())
    };
    let free = sloshing_tank();
    let ((sync, offered), (piped, _)) = (run(&free, 1), run(&free, 4));
    let apart = (sync.position - piped.position).length();
    println!("free fall: synchronous and 4 steps per submission {apart:.3e} m apart");
    assert!(apart < 1e-5, "{apart} m apart");
    assert_eq!(offered, 1, "a scene with a rigid body: one step per submission");
    let mut contact = sloshing_tank();
    contact.bodies[3].position.y = 0.12;
    contact.bodies[3].velocity = glam::Vec3::new(0.0, -0.5, 0.0);
    let ((sync, _), (piped, _)) = (run(&contact, 1), run(&contact, 4));
    println!("dropped at 0.5 m/s: after 24 ms the box rises at {:.3} m/s (synchronous), {:.3} m/s (4 steps per submission)", sync.velocity.y, piped.velocity.y);
    assert!(sync.velocity.y > 0.0, "the water stopped the box and pushes it back: {}", sync.velocity.y);
    assert!(piped.velocity.y > 2.0 * sync.velocity.y, "the late contact force puts energy in");
    let mut no_rigid = sloshing_tank();
    no_rigid.bodies.pop();
    let (model, state) = build(&no_rigid).unwrap();
    assert_eq!(GpuBackend::new(model, state).unwrap().max_steps_per_submission(), tactus_gpu::MAX_STEPS_PER_SUBMISSION);
}
