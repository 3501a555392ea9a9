//! `Separation::envelope_into` allocates nothing after construction: a counting global
//! allocator (this test binary only) sees no allocation during repeated calls on a 2-D dune
//! field, with and without the brink filter, on periodic and open grids.

use dunefield::bubble::{BrinkFilter, Separation, SeparationParams};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::{CountingAllocator, allocations};
use dunefield::testing::{Dune, dune_field};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn envelope_into_does_not_allocate() {
    for bx in [BoundaryKind::Periodic, BoundaryKind::Open] {
        for filter in [BrinkFilter::Off, BrinkFilter::Gaussian { sigma: 2.0 }] {
            let grid = Grid::new(256, 8, 1.0, 1.0, bx, BoundaryKind::Periodic).unwrap();
            let dunes = [60.0, 150.0, 230.0].map(|x| Dune {
                crest_x: x,
                height: 4.0,
                windward_slope: 0.1,
                crest_slope_fraction: 0.3,
                lee_angle_deg: 34.0,
                sway: 2.0,
            });
            let mut state = dune_field(&grid, 1.0, &dunes).unwrap();
            let params = SeparationParams {
                filter,
                ..Default::default()
            };
            let mut sep = Separation::new(&grid, params).unwrap();
            let before = allocations();
            let mut found = 0;
            for _ in 0..3 {
                found = sep
                    .envelope_into(&state.h, &mut state.h_sep, &mut state.bubble)
                    .unwrap();
            }
            let after = allocations();
            assert!(found >= 8 * 2, "{bx:?} {filter:?}: {found} bubbles");
            assert_eq!(after - before, 0, "{bx:?} {filter:?}");
        }
    }
}
