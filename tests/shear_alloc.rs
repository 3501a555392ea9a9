//! `WengFourier::shear_into` allocates nothing after construction (DESIGN §3): counted with a
//! global allocator wrapper. This file holds a single test so no other thread allocates while
//! it counts.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use dunefield::State;
use dunefield::shear::{Filter, ShearParams, WengFourier};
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
fn shear_into_allocates_nothing() {
    for (nx, ny, bx, by) in [
        (100, 1, Open, Periodic),
        (97, 1, Periodic, Periodic),
        (48, 30, Open, Open),
        (45, 14, Periodic, Periodic),
        (40, 9, Periodic, Open),
    ] {
        let grid = Grid::new(nx, ny, 1.0, 1.0, bx, by).unwrap();
        let mut state = State::flat(&grid, 1.0)
            .unwrap()
            .with_hill(20.0, 5.0, 2.0, 5.0)
            .unwrap();
        let params = ShearParams {
            filter: Filter::Exponential {
                order: 8.0,
                strength: 36.0,
            },
            ..ShearParams::default()
        };
        let counted = ALLOCATIONS.load(Ordering::SeqCst);
        let mut shear = WengFourier::new(&grid, params).unwrap();
        // The counter is live: construction does allocate (plans, buffers).
        assert!(ALLOCATIONS.load(Ordering::SeqCst) > counted);
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for u in [0.3, 0.4, 0.5] {
            shear
                .shear_into(
                    &state.h_sep,
                    &state.bubble,
                    u,
                    &mut state.tau_x,
                    &mut state.tau_y,
                )
                .unwrap();
        }
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        assert_eq!(after - before, 0, "{nx}x{ny} {bx:?}/{by:?}");
    }
}
