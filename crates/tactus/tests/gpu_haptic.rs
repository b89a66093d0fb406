//! A short haptic session on the GPU backend through the driver's pipelined path (lavapipe in CI): the
//! simulated user presses a rigid tool into water, two steps per submission, the proxy state coming
//! back two steps late. Every wrench sent is finite and within the device's limits, the passivity
//! observer stays non-negative, the age of the proxy state the haptic loop was given is what the
//! pipeline holds, and observers see each state back once.

use glam::{DQuat, DVec3, Vec3};
use tactus::driver::{from_fn, make_backend, BackendChoice, Driver, DriverOptions, Pipeline, Status};
use tactus_core::{build, BodyDesc, MaterialDesc, MatterState, SceneDesc, Shape, WorldDesc};
use tactus_haptics::sim::Keyframe;
use tactus_haptics::{DeviceSpec, HapticConfig};

fn scene() -> SceneDesc {
    let s = 0.02;
    let tank = BodyDesc::open_tank(s, Vec3::new(0.16, 0.12, 0.16), 2);
    let water = BodyDesc::new("water", MatterState::Fluid, Shape::Box { half_extents: Vec3::new(0.08, 0.04, 0.08) }, Vec3::new(0.0, 0.04, 0.0), MaterialDesc {
        viscosity: 0.5,
        ..MaterialDesc::default()
    });
    let tool = BodyDesc::new("tool", MatterState::Rigid, Shape::Sphere { radius: 0.03 }, Vec3::new(0.0, 0.12, 0.0), MaterialDesc { density: 1500.0, ..MaterialDesc::default() });
    let mut world = WorldDesc { spacing: s, domain_min: Vec3::splat(-0.5), domain_max: Vec3::splat(0.5), dt: Some(1e-3), ..Default::default() };
    world.solver.speed_of_sound = Some(8.0);
    SceneDesc { world, bodies: vec![tank, water, tool] }
}

#[test]
fn a_gpu_haptic_session_through_the_pipeline_stays_finite_limited_and_passive() {
    if tactus_gpu::adapters().is_empty() {
        println!("SKIPPED: no GPU adapter at all (install mesa-vulkan-drivers for lavapipe)");
        return;
    }
    let (model, state) = build(&scene()).unwrap();
    let start = state.rigids[0].position;
    let mut config = HapticConfig::new("tool");
    // The hand presses the tool 4 cm down, into the water, over 40 ms, and holds.
    config.keyframes = vec![
        Keyframe { time: 0.0, position: start, orientation: DQuat::IDENTITY },
        Keyframe { time: 0.04, position: start - DVec3::new(0.0, 0.04, 0.0), orientation: DQuat::IDENTITY },
    ];
    config.workspace_offset = Some(DVec3::ZERO);
    let steps = 60;
    let options = DriverOptions { end_step: Some(steps), pipeline: Some(Pipeline { max_steps: 2, adaptive: false }), ..Default::default() };
    let mut driver = Driver::new(make_backend(model, state, BackendChoice::Gpu).unwrap(), options);
    driver.start(&mut []).unwrap();
    let session = tactus_haptics::setup::open(driver.model(), driver.state(), Some(&config), &DeviceSpec::Sim { realtime: false }).unwrap();
    driver.attach_haptics(session);
    let mut seen = Vec::new();
    let mut record = from_fn(|tick| {
        seen.push(tick.state().step);
        Ok(())
    });
    assert_eq!(driver.run(&mut [&mut record]).unwrap(), Status::Finished);
    // Two steps per submission: the observers see every second step, each once, in order.
    assert_eq!(seen, (1..=steps / 2).map(|s| 2 * s).collect::<Vec<_>>());
    assert_eq!((driver.state().step, driver.backend().in_flight()), (steps, 0), "the run settles at its end step");
    let age = driver.readback_age();
    // A rigid proxy: one submission in flight (the next one's first step needs its body wrench), so at
    // every publication the proxy state is exactly 2 steps old (the end step's, settled, is published
    // besides).
    assert_eq!((age.publications, age.max_steps), (steps / 2, 2), "{age:?}");
    assert!((age.mean_steps_per_submission - 2.0).abs() < 1e-12 && (age.mean_steps - 2.0).abs() < 1e-12, "{age:?}");
    let pressed = driver.state().rigids[0].position.y;
    let report = driver.take_haptics().unwrap().finish();
    let st = &report.stats;
    let limits = st.limits.unwrap();
    println!(
        "tool {:.4} -> {:.4} m; ticks {}; max force sent {:.3} N (limit {}); passivity energy min {:.3e} J, final {:.3e} J; saturated {}, rate-limited {}",
        start.y, pressed, st.ticks, st.max_force_sent_n, limits.max_force, st.passivity_energy_min_j, st.passivity_energy_final_j, st.saturated_ticks, st.rate_limited_ticks
    );
    assert!(st.ticks >= 55, "the 1 kHz loop ticked through the 60 ms: {}", st.ticks);
    assert!(pressed < start.y - 0.01, "the hand pressed the tool down: {} -> {pressed}", start.y);
    assert_eq!(st.nonfinite_wrenches, 0);
    assert!(st.max_force_sent_n > 0.01, "the user felt something: {} N", st.max_force_sent_n);
    assert!(st.max_force_sent_n <= limits.max_force * (1.0 + 1e-9));
    for row in &report.log {
        let (f, t) = (row.wrench.force, row.wrench.torque);
        assert!(f.is_finite() && t.is_finite(), "tick at {} s", row.time);
        assert!(f.length() <= limits.max_force * (1.0 + 1e-9) && t.length() <= limits.max_torque * (1.0 + 1e-9), "tick at {} s: {f}", row.time);
        assert!(row.energy >= 0.0, "passivity observer below zero at {} s: {} J", row.time, row.energy);
    }
    assert!(st.passivity_energy_min_j >= 0.0, "{}", st.passivity_energy_min_j);
}
