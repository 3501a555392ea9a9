//! `WengFourier::shear_into` (and `shear_towards` as the wind turns) allocates nothing after
//! construction: counted with a
//! global allocator wrapper. This file holds a single test so no other thread allocates while
//! it counts. With the `rayon` feature the calls run in a pool of one thread (the serial code)
//! and of two (the parallel loops), counted on every thread of the pool ([`CountedThreads`]).

use dunefield::shear::{Filter, ShearParams, WengFourier};
use dunefield::testing::{CountedThreads, CountingAllocator};

mod common;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn shear_into_allocates_nothing() {
    for threads in CountedThreads::each() {
        for case in common::GRIDS {
            let (nx, ny, bx, by) = case;
            let (grid, mut state) = common::hill(case);
            let params = ShearParams {
                filter: Filter::Exponential {
                    order: 8.0,
                    strength: 36.0,
                },
                ..ShearParams::default()
            };
            let counted = threads.allocations();
            let mut shear = threads.run(|| WengFourier::new(&grid, params).unwrap());
            // The counter is live: construction does allocate (plans, buffers).
            assert!(threads.allocations() > counted);
            let before = threads.allocations();
            threads.run(|| {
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
            });
            let after = threads.allocations();
            assert_eq!(
                after - before,
                0,
                "{nx}x{ny} {bx:?}/{by:?}, {} thread(s)",
                threads.threads()
            );
            // `L` from the strongest mode: the surface alternates between the hill and ripples
            // of four cells, so the kernel is rebuilt at every call, in place.
            let from_mode = ShearParams {
                l_from_mode: Some(2.0),
                ..params
            };
            let mut shear = threads.run(|| WengFourier::new(&grid, from_mode).unwrap());
            let ripples = state
                .h_sep
                .indexed_iter()
                .map(|((_, i), _)| 3.0 * (0.5 * std::f64::consts::PI * i as f64).sin())
                .collect::<Vec<f64>>();
            let ripples = ndarray::Array2::from_shape_vec(state.h_sep.dim(), ripples).unwrap();
            let before = threads.allocations();
            threads.run(|| {
                for h in [&state.h_sep, &ripples, &state.h_sep, &ripples] {
                    shear
                        .shear_into(h, &state.bubble, 0.4, &mut state.tau_x, &mut state.tau_y)
                        .unwrap();
                }
            });
            assert_eq!(
                threads.allocations() - before,
                0,
                "l_from_mode, {nx}x{ny} {bx:?}/{by:?}, {} thread(s)",
                threads.threads()
            );
            // A wind that turns (on the periodic grids): the transfer functions are refilled
            // in place at every call.
            if bx.is_periodic() && (by.is_periodic() || ny == 1) {
                let before = threads.allocations();
                threads.run(|| {
                    for direction in [0.4, -1.0, 0.0, 2.0] {
                        let wind = dunefield::Wind {
                            u_star: 0.4,
                            direction,
                        };
                        shear
                            .shear_towards(
                                &state.h_sep,
                                &state.bubble,
                                wind,
                                &mut state.tau_x,
                                &mut state.tau_y,
                            )
                            .unwrap();
                    }
                });
                assert_eq!(
                    threads.allocations() - before,
                    0,
                    "turning wind, {nx}x{ny} {bx:?}/{by:?}, {} thread(s)",
                    threads.threads()
                );
            }
        }
    }
}
