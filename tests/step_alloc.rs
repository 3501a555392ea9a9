//! A step of the standard model allocates nothing after the first: counted with a
//! global allocator wrapper, for periodic and open (with influx) grids, 1-D and 2-D. This file
//! holds a single test so no other thread allocates while it counts. With the `rayon` feature
//! the steps run in a pool of one thread (the serial code) and of two (the parallel loops),
//! counted on every thread of the pool ([`CountedThreads`]).

use dunefield::Wind;
use dunefield::forcing::ConstantWind;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::{CountedThreads, CountingAllocator, allocations};
use dunefield::testing::{Dune, dune_field};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Moves the standard model into the pool and back: a `Stepper` holds `Box<dyn Model>`, which
/// is not `Send` in general.
struct Moved<T>(T);
// SAFETY: the wrapped `Stepper` of `standard_model` holds only the crate's own components and
// the constant-influx boundary, all plain owned data (vectors, arrays, `Arc`s of FFT plans that
// are `Send + Sync`); it is used by one thread at a time (`install` blocks the caller).
unsafe impl<T> Send for Moved<T> {}

/// A dune with its crest at `crest_x` (m), `height` (m) high, swaying `sway` m across the
/// field: windward slope 0.1, brink slope 0.3 of it, a 34° slip face.
fn dune(crest_x: f64, height: f64, sway: f64) -> Dune {
    Dune {
        crest_x,
        height,
        windward_slope: 0.1,
        crest_slope_fraction: 0.3,
        lee_angle_deg: 34.0,
        sway,
    }
}

#[test]
fn standard_step_allocates_nothing_after_the_first() {
    // The counter is live: a vector allocates once.
    let before = allocations();
    let v = std::hint::black_box(vec![0u8; 64]);
    assert!(allocations() > before);
    drop(v);
    for threads in CountedThreads::each() {
        for (nx, ny, bx, by) in [
            (256, 1, BoundaryKind::Periodic, BoundaryKind::Periodic),
            (256, 1, BoundaryKind::Open, BoundaryKind::Periodic),
            (128, 6, BoundaryKind::Periodic, BoundaryKind::Open),
            (128, 6, BoundaryKind::Open, BoundaryKind::Periodic),
            (160, 40, BoundaryKind::Periodic, BoundaryKind::Periodic),
        ] {
            let grid = Grid::new(nx, ny, 1.0, 1.0, bx, by).unwrap();
            let dunes = [dune(90.0, 4.0, if ny > 1 { 2.0 } else { 0.0 })];
            let params = StandardParams {
                influx: 0.01,
                ..StandardParams::default()
            };
            let mut state = dune_field(&grid, 1.0, &dunes).unwrap();
            let mut model = Moved(standard_model(&grid, &params).unwrap());
            let dt = threads.run(|| {
                let model = &mut model;
                model.0.init(&state).unwrap();
                let dt = model.0.stable_dt(&state).unwrap();
                model.0.step(&mut state, dt).unwrap();
                dt
            });
            let before = threads.allocations();
            threads.run(|| {
                let model = &mut model;
                for _ in 0..5 {
                    model.0.step(&mut state, dt).unwrap();
                }
            });
            let allocated = threads.allocations() - before;
            assert_eq!(
                allocated,
                0,
                "{nx}x{ny} {bx:?}/{by:?}, {} thread(s): {allocated} allocations in 5 steps",
                threads.threads()
            );
        }
    }
}

#[test]
fn a_turning_wind_steps_without_allocating() {
    // A wind that turns between steps through every frame of the saltation and the bubble,
    // on a grid that is copied onto its transpose (160 × 40) and on one turned in place, and
    // on open axes (with the influx through the edges upwind).
    let (p, o) = (BoundaryKind::Periodic, BoundaryKind::Open);
    for threads in CountedThreads::each() {
        for (nx, ny, bx, by) in [
            (160, 40, p, p),
            (64, 64, p, p),
            (96, 40, o, o),
            (64, 64, p, o),
            (64, 64, o, o),
        ] {
            let grid = Grid::new(nx, ny, 1.0, 1.0, bx, by).unwrap();
            let dunes = [dune(30.0, 3.0, 2.0)];
            let mut state = dune_field(&grid, 1.0, &dunes).unwrap();
            let params = StandardParams {
                influx: 0.01,
                ..StandardParams::default()
            };
            let mut model = Moved(standard_model(&grid, &params).unwrap());
            model
                .0
                .replace("wind", ConstantWind::new(0.45).unwrap())
                .unwrap();
            threads.run(|| {
                let model = &mut model;
                model.0.init(&state).unwrap();
                model.0.step(&mut state, 1800.0).unwrap();
            });
            let before = threads.allocations();
            threads.run(|| {
                let model = &mut model;
                for direction in [0.3, 2.0, 3.1, -1.2, -1.6, 1.57, -0.7] {
                    let wind = model.0.part_mut::<ConstantWind>().unwrap();
                    wind.set(Wind {
                        u_star: 0.45,
                        direction,
                    })
                    .unwrap();
                    model.0.step(&mut state, 1800.0).unwrap();
                }
            });
            let allocated = threads.allocations() - before;
            assert_eq!(
                allocated,
                0,
                "{nx}x{ny} {bx:?}/{by:?}, {} thread(s): {allocated} allocations while the wind turned",
                threads.threads()
            );
        }
    }
}
