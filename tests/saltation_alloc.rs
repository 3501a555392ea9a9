//! `Steady2D::flux_into` allocates nothing after construction: counted with a
//! global allocator wrapper. This file holds a single test so no other thread allocates while
//! it counts. With the `rayon` feature the calls run in a pool of one thread (the serial code)
//! and of two (the parallel loops), counted on every thread of the pool ([`CountedThreads`]).

use dunefield::saltation::{SaltationParams, Steady2D};
use dunefield::testing::{CountedThreads, CountingAllocator};

mod common;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn flux_into_allocates_nothing() {
    // Every lateral path (`common::GRIDS`), a hill (2-D grain balance) and an oblique shear.
    for threads in CountedThreads::each() {
        for case in common::GRIDS {
            let (nx, ny, bx, by) = case;
            let (grid, mut state) = common::hill(case);
            let tau = 1.225 * 0.45 * 0.45;
            state.tau_x.fill(tau);
            state.tau_y.fill(if ny > 1 { 0.15 * tau } else { 0.0 });
            state.inflow.fill(0.01);
            let counted = threads.allocations();
            let mut saltation =
                threads.run(|| Steady2D::new(&grid, SaltationParams::default()).unwrap());
            // The counter is live: construction does allocate (scratch).
            assert!(threads.allocations() > counted);
            let before = threads.allocations();
            threads.run(|| {
                for scale in [1.0, 1.2, 0.9] {
                    state.tau_x.fill(scale * tau);
                    saltation.flux_into(&mut state).unwrap();
                }
            });
            assert_eq!(
                threads.allocations(),
                before,
                "{nx}x{ny} {bx:?} {by:?}, {} thread(s)",
                threads.threads()
            );
            // The fluxes are really there (the calls did the work).
            assert!(state.qx.iter().any(|&q| q > 0.0));
            if ny > 1 {
                assert!(state.qy.iter().any(|&q| q != 0.0));
            }
        }
    }
}
