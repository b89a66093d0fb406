//! A DFSPH step allocates nothing either: the fluid cuboid of `tactus bench --peer splishsplash` (2,000
//! particles in its open tank) with `world.solver.pressure = "dfsph"`, 150 driver steps with neighbour
//! list rebuilds after a warm-up that grew the solver's per-step pair list. (One test per binary: the
//! counting allocator sees every thread of the process.)

use tactus::alloc::{allocation_count, CountingAlloc};
use tactus::driver::{make_backend, BackendChoice, Driver, DriverOptions, Status};
use tactus_core::desc::{MatterState, PressureSolver};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn a_dfsph_driver_step_does_not_allocate() {
    let mut d = tactus::bench::scene(MatterState::Fluid, 2000, 0.02);
    d.world.solver.pressure = PressureSolver::Dfsph;
    let (model, state) = tactus_core::build(&d).unwrap();
    let mut driver = Driver::new(make_backend(model, state, BackendChoice::Cpu).unwrap(), DriverOptions::until(300));
    tactus::run::in_pool(|| {
        driver.start(&mut []).unwrap();
        for _ in 0..150 {
            assert_eq!(driver.advance(&mut []).unwrap(), Status::Running);
        }
        let (rebuilds, solves) = (driver.state().neighbor_rebuilds, driver.state().dfsph.report.solves);
        let before = allocation_count();
        let mut status = Status::Running;
        while status == Status::Running {
            status = driver.advance(&mut []).unwrap();
        }
        let allocations = allocation_count() - before;
        assert_eq!((status, driver.state().step), (Status::Finished, 300));
        assert!(driver.state().neighbor_rebuilds > rebuilds, "the measured steps must include neighbour list rebuilds");
        let report = driver.state().dfsph.report;
        assert_eq!(report.solves - solves, 150, "every measured step solved the pressure: {report}");
        assert!(report.total_density_iterations > 0 && report.density_error <= 0.001, "the solves ran and met their bound: {report}");
        assert_eq!(allocations, 0, "{allocations} allocations in 150 steady-state DFSPH driver steps");
    });
}
