//! A step of the standard model allocates nothing after the first (DESIGN §3): counted with a
//! global allocator wrapper, for periodic and open (with influx) grids, 1-D and 2-D. This file
//! holds a single test so no other thread allocates while it counts.

use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::{CountingAllocator, allocations};
use dunefield::testing::{Dune, dune_field};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn standard_step_allocates_nothing_after_the_first() {
    // The counter is live: a vector allocates once.
    let before = allocations();
    let v = std::hint::black_box(vec![0u8; 64]);
    assert!(allocations() > before);
    drop(v);
    for (nx, ny, bx, by) in [
        (256, 1, BoundaryKind::Periodic, BoundaryKind::Periodic),
        (256, 1, BoundaryKind::Open, BoundaryKind::Periodic),
        (128, 6, BoundaryKind::Periodic, BoundaryKind::Open),
        (128, 6, BoundaryKind::Open, BoundaryKind::Periodic),
    ] {
        let grid = Grid::new(nx, ny, 1.0, 1.0, bx, by).unwrap();
        let dunes = [Dune {
            crest_x: 90.0,
            height: 4.0,
            windward_slope: 0.1,
            crest_slope_fraction: 0.3,
            lee_angle_deg: 34.0,
            sway: if ny > 1 { 2.0 } else { 0.0 },
        }];
        let mut state = dune_field(&grid, 1.0, &dunes).unwrap();
        let params = StandardParams {
            influx: 0.01,
            ..StandardParams::default()
        };
        let mut model = standard_model(&grid, &params).unwrap();
        model.init(&state).unwrap();
        let dt = model.stable_dt(&state).unwrap();
        model.step(&mut state, dt).unwrap();
        let before = allocations();
        for _ in 0..5 {
            model.step(&mut state, dt).unwrap();
        }
        let allocated = allocations() - before;
        assert_eq!(
            allocated, 0,
            "{nx}x{ny} {bx:?}/{by:?}: {allocated} allocations in 5 steps"
        );
    }
}
