//! `Steady2D::flux_into` allocates nothing after construction (DESIGN §3): counted with a
//! global allocator wrapper. This file holds a single test so no other thread allocates while
//! it counts. With the `rayon` feature the calls run in a pool of one thread (the serial code)
//! and of two (the parallel loops), counted on every thread of the pool ([`CountedThreads`]).

use dunefield::State;
use dunefield::saltation::{SaltationParams, Steady2D};
use dunefield::surface::{BoundaryKind::Open, BoundaryKind::Periodic, Grid};
use dunefield::testing::{CountedThreads, CountingAllocator};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn flux_into_allocates_nothing() {
    // Every lateral path: none (one periodic row), open y, cyclic y (ny = 2 and ny > 2), with
    // open and periodic x, a hill (2-D grain balance) and an oblique shear.
    for threads in CountedThreads::each() {
        for (nx, ny, bx, by) in [
            (100, 1, Open, Periodic),
            (97, 1, Periodic, Periodic),
            (48, 30, Open, Open),
            (45, 14, Periodic, Periodic),
            (40, 2, Periodic, Periodic),
            (40, 9, Periodic, Open),
            (60, 70, Periodic, Periodic),
        ] {
            let grid = Grid::new(nx, ny, 1.0, 1.0, bx, by).unwrap();
            let mut state = State::flat(&grid, 1.0)
                .unwrap()
                .with_hill(20.0, 5.0, 2.0, 5.0)
                .unwrap();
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
