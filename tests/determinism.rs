//! Determinism: the same input gives bit-identical output on repeated runs — two independent
//! models in this thread, and one in another thread (other stack and heap addresses).

use dunefield::State;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::developed_field;

/// Runs the standard model with `params` from `start` for `n` steps of the estimated step.
fn run(start: &State, params: &StandardParams, n: usize) -> State {
    let mut s = start.clone();
    let mut model = standard_model(s.grid(), params).unwrap();
    model.init(&s).unwrap();
    let dt = model.stable_dt(&s).unwrap();
    model.run(&mut s, dt, n).unwrap();
    s
}

/// Every field's bits, in one vector, so that any difference anywhere shows.
fn bits(s: &State) -> Vec<u64> {
    let mut v: Vec<u64> = Vec::new();
    for a in [
        &s.h, &s.ground, &s.h_sep, &s.tau_x, &s.tau_y, &s.qx, &s.qy, &s.rho, &s.ux, &s.uy,
    ] {
        v.extend(a.iter().map(|x| x.to_bits()));
    }
    v.extend(s.bubble.iter().map(|&b| u64::from(b)));
    v.extend(s.inflow.iter().map(|x| x.to_bits()));
    v.extend([s.time.to_bits(), s.steps]);
    v
}

fn assert_deterministic(start: State, params: StandardParams) {
    let a = run(&start, &params, 12);
    let b = run(&start, &params, 12);
    let (s2, p2) = (start.clone(), params.clone());
    let c = std::thread::spawn(move || run(&s2, &p2, 12))
        .join()
        .unwrap();
    assert_ne!(bits(&a), bits(&start), "the run changed nothing");
    assert_eq!(bits(&a), bits(&b), "two runs in one thread differ");
    assert_eq!(bits(&a), bits(&c), "a run in another thread differs");
}

/// A developed 2-D dune field, periodic in x and y.
#[test]
fn repeated_runs_are_bit_identical_on_a_periodic_2d_field() {
    assert_deterministic(
        developed_field(128, 8, 1.0).unwrap(),
        StandardParams::default(),
    );
}

/// An open 2-D field fed by an influx (open in x and y).
#[test]
fn repeated_runs_are_bit_identical_on_an_open_2d_field_with_influx() {
    let grid = Grid::new(96, 6, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Open).unwrap();
    let start = State::flat(&grid, 0.5)
        .unwrap()
        .with_random_hills(6, 1.5, 6.0, 42)
        .unwrap();
    let params = StandardParams {
        influx: 0.015,
        ..StandardParams::default()
    };
    assert_deterministic(start, params);
}
