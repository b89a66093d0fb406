//! The driver's step allocates nothing either: device wrench, backend step, publication to a lockstep
//! haptic session (the simulated user) and an observer, 200 steps with neighbour list rebuilds. The
//! scene is the haptic case of `tactus bench --mixed` (fluid, jelly and the proxy in a closed tank: the
//! neighbour grid keeps its size; in an open scene a spreading fluid outgrows the cells its grid
//! reserved, and the grid is hashed instead of reallocated: `solver/neighbors.rs`). (One test per binary: the counting allocator sees every thread of the
//! process.)

use tactus::alloc::{allocation_count, CountingAlloc};
use tactus::driver::{from_fn, make_backend, BackendChoice, Driver, DriverOptions, Status};
use tactus_haptics::{DeviceSpec, HapticLog};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn a_driver_step_with_haptics_and_an_observer_does_not_allocate() {
    // Not settled: the collapsing pool rebuilds its lists often (the measured steps must include rebuilds).
    let mut scene = tactus::bench::mixed_scene(2000, 0.025, tactus::bench::MixedSolver::default());
    scene.world.settle = None;
    let (model, state) = tactus_core::build(&scene).unwrap();
    let desc = tactus_haptics::HapticConfig::new("probe");
    let session = tactus_haptics::setup::open_with(&model, &state, Some(&desc), &DeviceSpec::Sim { realtime: false }, |c| c.log = HapticLog::Off).unwrap();
    let mut driver = Driver::new(make_backend(model, state, BackendChoice::Cpu).unwrap(), DriverOptions::until(400));
    driver.attach_haptics(session);
    tactus::run::in_pool(|| {
        // What an observer of the proxy reads every step (the host state, no particle arrays): its
        // largest drop below the start.
        let probe = driver.model().body_index("probe").unwrap();
        let k = driver.model().bodies()[probe].rigid.unwrap();
        let y0 = driver.state().rigids[k].position.y;
        let mut drop = 0.0f64;
        let mut observer = from_fn(|tick| {
            drop = drop.max(y0 - tick.state().rigids[k].position.y);
            Ok(())
        });
        driver.start(&mut [&mut observer]).unwrap();
        for _ in 0..200 {
            assert_eq!(driver.advance(&mut [&mut observer]).unwrap(), Status::Running);
        }
        let rebuilds = driver.state().neighbor_rebuilds;
        let before = allocation_count();
        let mut status = Status::Running;
        while status == Status::Running {
            status = driver.advance(&mut [&mut observer]).unwrap();
        }
        let allocations = allocation_count() - before;
        assert_eq!((status, driver.state().step), (Status::Finished, 400));
        assert!(driver.state().neighbor_rebuilds > rebuilds, "the measured steps must include neighbour list rebuilds");
        assert_eq!(allocations, 0, "{allocations} allocations in 200 steady-state driver steps");
        // Free fall would take it 0.78 m down in 0.4 s: the coupling to the simulated user (who holds
        // still) carries its weight.
        assert!(drop.is_finite() && drop < 0.01, "the proxy is held: it dropped {drop} m");
    });
    let report = driver.take_haptics().unwrap().finish();
    assert!(report.stats.ticks >= 390, "the haptic loop ticked along: {} ticks", report.stats.ticks);
}
