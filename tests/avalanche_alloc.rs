//! `Bouchaud::relax` allocates nothing after construction: a counting global allocator (this
//! test binary only, one test so no other thread allocates while it counts) sees no
//! allocation during relaxations of a dumped column and of a dune field receiving a thin
//! layer at its brinks, on periodic and open grids, for owned arrays and strided views. With the
//! `rayon` feature the calls run in pools of one and two threads (a long list of over-steep
//! cells is then planned in parallel), counted on every thread of the pool
//! ([`CountedThreads`]).

use dunefield::avalanche::{AvalancheParams, Bouchaud};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::{CountedThreads, CountingAllocator};
use ndarray::{Array2, s};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn relax_does_not_allocate() {
    let t = 34f64.to_radians().tan();
    for threads in CountedThreads::each() {
        for bx in [BoundaryKind::Periodic, BoundaryKind::Open] {
            let grid = Grid::new(96, 64, 1.0, 1.0, bx, BoundaryKind::Periodic).unwrap();
            let ground = Array2::zeros(grid.shape());
            // A dune: 10° stoss to a brink at x = 40 m, slip face at the angle, a thin layer
            // on top.
            let mut dune = Array2::from_shape_fn(grid.shape(), |(_, i)| {
                let x = i as f64;
                let z = if x <= 40.0 {
                    x * 0.176
                } else {
                    40.0 * 0.176 - (x - 40.0) * t
                };
                1.0 + z.max(0.0)
            });
            dune.slice_mut(s![.., 37..41]).mapv_inplace(|v| v + 0.015);
            // A face at 42° over 40 cells of each of the 64 rows: the first round lists 2560
            // cells (planned in parallel with two threads).
            let mut wedge = Array2::from_shape_fn(grid.shape(), |(_, i)| {
                1.0 + 0.9 * (40.0 - i as f64).max(0.0)
            });
            let mut column = Array2::zeros(grid.shape());
            column[[3, 48]] = 12.0;
            // A strided view (not in standard layout) uses the scratch copies made in `new`.
            let mut wide = Array2::zeros((64, 100));
            wide.slice_mut(s![.., 2..98]).assign(&column);
            let mut av = threads.run(|| Bouchaud::new(&grid, AvalancheParams::default()).unwrap());
            let before = threads.allocations();
            let (a, b, c, d) = threads.run(|| {
                let d = av.relax(&mut wedge, &ground).unwrap();
                let a = av.relax(&mut dune, &ground).unwrap();
                let b = av.relax(&mut column, &ground).unwrap();
                let c = av
                    .relax(&mut wide.slice_mut(s![.., 2..98]), &ground)
                    .unwrap();
                (a, b, c, d)
            });
            assert!(a.topples > 0 && b.topples > 0 && c.topples > 0, "{a:?}");
            assert!(d.topples >= 2560, "{d:?}");
            assert_eq!(
                threads.allocations(),
                before,
                "{bx:?}, {} thread(s)",
                threads.threads()
            );
        }
    }
}
