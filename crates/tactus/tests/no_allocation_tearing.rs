//! Tearing allocates nothing: bonds broken, corrections rebuilt, particles freed (and the neighbour lists
//! rebuilt for them) all reuse the buffers made at build. One test per binary: the counting allocator sees
//! every thread of the process.

#[path = "common/tearing_bar.rs"]
mod tearing_bar;

use tactus::alloc::CountingAlloc;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn tearing_does_not_allocate() {
    tearing_bar::tear_the_bar_without_allocating(1);
}
