//! A steady-state step with friction between solid bodies (issue 17) allocates nothing either: the
//! friction scratch is kept in `State` too. The scene of `no_allocation.rs`, with friction on the solids.
//! (One test per binary: the counting allocator sees every thread of the process.)

mod steady;

use tactus::alloc::CountingAlloc;
use tactus_core::*;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn steady_state_step_with_friction_does_not_allocate() {
    let (model, mut state) = build(&steady::scene(true)).unwrap();
    assert!(model.friction_active());
    tactus::run::in_pool(|| steady::steady_state(&model, &mut state));
}
