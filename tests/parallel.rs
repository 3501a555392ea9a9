//! The `rayon` feature changes no number: several full standard steps on 2-D and 1-D dune
//! fields give bit-identical fields in a pool of one thread (dunefield's serial code, no rayon
//! call) and in pools of two and three threads (the parallel loops), on periodic and open grids.
#![cfg(feature = "rayon")]

use dunefield::State;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::{Dune, developed_field, dune_field};

/// The state after `steps` standard steps from `start`, every call inside a pool of `threads`.
fn run(threads: usize, start: &State, influx: f64, direction: f64, steps: usize) -> State {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        assert_eq!(rayon::current_num_threads(), threads);
        let mut state = start.clone();
        let params = StandardParams {
            influx,
            ..StandardParams::default()
        };
        let mut model = standard_model(state.grid(), &params).unwrap();
        let wind = dunefield::forcing::ConstantWind::towards(params.u_star, direction).unwrap();
        model.replace("wind", wind).unwrap();
        model.init(&state).unwrap();
        let dt = model.stable_dt(&state).unwrap();
        for _ in 0..steps {
            model.step(&mut state, dt).unwrap();
        }
        state
    })
}

fn bits(a: &ndarray::Array2<f64>) -> Vec<u64> {
    a.iter().map(|v| v.to_bits()).collect()
}

/// Asserts every output field of `a` and `b` equal bit for bit.
fn assert_identical(case: &str, a: &State, b: &State) {
    let fields = [
        ("h", &a.h, &b.h),
        ("h_sep", &a.h_sep, &b.h_sep),
        ("tau_x", &a.tau_x, &b.tau_x),
        ("tau_y", &a.tau_y, &b.tau_y),
        ("qx", &a.qx, &b.qx),
        ("qy", &a.qy, &b.qy),
        ("rho", &a.rho, &b.rho),
        ("ux", &a.ux, &b.ux),
        ("uy", &a.uy, &b.uy),
    ];
    for (name, x, y) in fields {
        assert!(bits(x) == bits(y), "{case}: {name} differs");
    }
    assert_eq!(a.bubble, b.bubble, "{case}: bubble differs");
}

#[test]
fn parallel_steps_are_bit_identical_to_serial() {
    let open = Grid::new(200, 37, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Open).unwrap();
    let dunes = [Dune {
        crest_x: 120.0,
        height: 4.0,
        windward_slope: 0.1,
        crest_slope_fraction: 0.3,
        lee_angle_deg: 34.0,
        sway: 3.0,
    }];
    let on_open = dune_field(&open, 1.0, &dunes).unwrap();
    let cases = [
        (
            "developed 256x64",
            developed_field(256, 64, 1.0).unwrap(),
            0.0,
            0.0,
        ),
        ("open 200x37", on_open.clone(), 0.01, 0.0),
        // Turned winds on open axes: the influx through both upwind edges, an oblique bubble,
        // and a wind near +y (the state copied onto the transposed grid).
        (
            "open 200x37 at 30°",
            on_open.clone(),
            0.01,
            std::f64::consts::FRAC_PI_6,
        ),
        ("open 200x37 at 100°", on_open, 0.01, 100f64.to_radians()),
        (
            "developed 512x1",
            developed_field(512, 1, 1.0).unwrap(),
            0.0,
            0.0,
        ),
    ];
    for (case, start, influx, direction) in &cases {
        let serial = run(1, start, *influx, *direction, 4);
        // The steps did move sand, laterally too in 2-D (the comparison is not of zeros).
        assert!(serial.qx.iter().any(|&q| q > 1e-3), "{case}");
        assert!(serial.h != start.h, "{case}");
        if start.grid().ny() > 1 {
            assert!(serial.qy.iter().any(|&q| q.abs() > 1e-6), "{case}");
            assert!(serial.tau_y.iter().any(|&t| t.abs() > 1e-4), "{case}");
        }
        for threads in [2, 3] {
            let parallel = run(threads, start, *influx, *direction, 4);
            assert_identical(&format!("{case}, {threads} threads"), &serial, &parallel);
        }
    }
}

/// The avalanche relaxation plans long lists of cells in parallel: a relaxation whose rounds
/// list thousands of cells (a layer over the brinks of a 256 × 64 developed field, a dumped
/// column) gives the same surface and report in pools of one, two and three threads.
#[test]
fn parallel_relaxations_are_bit_identical_to_serial() {
    use dunefield::avalanche::{AvalancheParams, Bouchaud};
    let mut start = developed_field(256, 64, 1.0).unwrap();
    // A 5 cm layer on the 12 cells upwind of every brink: the first round lists them all.
    let h0 = start.h.clone();
    for j in 0..64 {
        for i in 1..256 {
            if h0[[j, i]] - h0[[j, i - 1]] < -0.3 && h0[[j, i - 1]] > h0[[j, (i + 254) % 256]] {
                for k in 1..=12 {
                    start.h[[j, (i + 256 - k) % 256]] += 0.05;
                }
            }
        }
    }
    start.h[[20, 100]] += 15.0;
    let relax = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut h = start.h.clone();
            let mut b = Bouchaud::new(start.grid(), AvalancheParams::default()).unwrap();
            let info = b.relax(&mut h, &start.ground).unwrap();
            (h, info)
        })
    };
    let (h1, i1) = relax(1);
    assert!(i1.topples > 2000, "{i1:?}");
    for threads in [2, 3] {
        let (h, info) = relax(threads);
        assert!(bits(&h) == bits(&h1), "{threads} threads: h differs");
        assert_eq!(info, i1, "{threads} threads");
    }
}
