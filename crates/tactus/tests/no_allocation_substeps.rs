//! Elastic sub-steps (`world.solver.elastic_substeps`) allocate nothing: the sub-steps' stress, packed terms
//! and elastic forces reuse the buffers made at build, also while the sub-stepped body tears (the scene of
//! `no_allocation_tearing.rs` with 3 sub-steps). One test per binary: the counting allocator sees every
//! thread of the process.

#[path = "common/tearing_bar.rs"]
mod tearing_bar;

use tactus::alloc::CountingAlloc;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn substepped_elasticity_does_not_allocate() {
    tearing_bar::tear_the_bar_without_allocating(3);
}
