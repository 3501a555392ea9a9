//! `Steady2D::flux_into` allocates nothing after construction (DESIGN §3): counted with a
//! global allocator wrapper. This file holds a single test so no other thread allocates while
//! it counts.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use dunefield::State;
use dunefield::saltation::{SaltationParams, Steady2D};
use dunefield::surface::{BoundaryKind::Open, BoundaryKind::Periodic, Grid};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn flux_into_allocates_nothing() {
    // Every lateral path: none (one periodic row), open y, cyclic y (ny = 2 and ny > 2), with
    // open and periodic x, a hill (2-D grain balance) and an oblique shear.
    for (nx, ny, bx, by) in [
        (100, 1, Open, Periodic),
        (97, 1, Periodic, Periodic),
        (48, 30, Open, Open),
        (45, 14, Periodic, Periodic),
        (40, 2, Periodic, Periodic),
        (40, 9, Periodic, Open),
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
        let counted = ALLOCATIONS.load(Ordering::SeqCst);
        let mut saltation = Steady2D::new(&grid, SaltationParams::default()).unwrap();
        // The counter is live: construction does allocate (scratch).
        assert!(ALLOCATIONS.load(Ordering::SeqCst) > counted);
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for scale in [1.0, 1.2, 0.9] {
            state.tau_x.fill(scale * tau);
            saltation.flux_into(&mut state).unwrap();
        }
        assert_eq!(
            ALLOCATIONS.load(Ordering::SeqCst),
            before,
            "{nx}x{ny} {bx:?} {by:?}"
        );
        // The fluxes are really there (the calls did the work).
        assert!(state.qx.iter().any(|&q| q > 0.0));
        if ny > 1 {
            assert!(state.qy.iter().any(|&q| q != 0.0));
        }
    }
}
