//! The step is continuous in the sand depth: a film of round-off sand on exhausted cells
//! changes the fluxes by a like relative amount, and a uniform offset of the surface and the
//! ground (which changes the rounding of every depth) leaves a run where the ground is reached
//! unchanged to round-off.

use dunefield::State;
use dunefield::saltation::saturated;
use dunefield::standard::{StandardParams, standard_model, transport_chain};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::{Dune, dune_field, dune_fields};
use ndarray::Array2;
use proptest::prelude::*;

/// The transport chain's fluxes `(qx, qy)` of `state` (wind, bubble, shear, saltation).
fn fluxes(state: &State, params: &StandardParams) -> (Array2<f64>, Array2<f64>) {
    let mut s = state.clone();
    for mut m in transport_chain(s.grid(), params).unwrap() {
        m.init(&s).unwrap();
        m.step(&mut s, 0.0).unwrap();
    }
    (s.qx, s.qy)
}

/// `max |a − b| / max |a|` over both flux arrays (0 where `a` equals `b`), or relative to
/// `q_ref` where `a` is all zero (a field whose sand is all exhausted moves none, and any
/// film then moves a little).
fn relative_change(
    a: &(Array2<f64>, Array2<f64>),
    b: &(Array2<f64>, Array2<f64>),
    q_ref: f64,
) -> f64 {
    let largest =
        a.0.iter()
            .chain(a.1.iter())
            .fold(0.0f64, |m, q| m.max(q.abs()));
    let scale = if largest > 0.0 { largest } else { q_ref };
    let diff =
        a.0.iter()
            .zip(b.0.iter())
            .chain(a.1.iter().zip(b.1.iter()))
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    if diff == 0.0 { 0.0 } else { diff / scale }
}

/// Profiles and small 2-D grids at 0.5–2 m, either boundary kind along x.
fn depth_grids() -> impl Strategy<Value = Grid> {
    (
        8usize..=96,
        prop_oneof![3 => Just(1usize), 1 => 2usize..=6],
        0.5f64..2.0,
        prop_oneof![Just(BoundaryKind::Periodic), Just(BoundaryKind::Open)],
    )
        .prop_map(|(nx, ny, dx, bx)| {
            Grid::new(nx, ny, dx, dx, bx, BoundaryKind::Periodic).expect("a valid grid")
        })
}

/// A dune field whose ground lies `lift` above the bed's base, so the bed between the dunes and
/// their toes is exhausted (`h = ground`), with a film of `film ∈ (0, 1e-12]` m added to the
/// exhausted cells picked by `pick`.
fn exhausted(state: State, lift: f64, pick: &[bool], film: &[f64]) -> (State, State) {
    let grid = *state.grid();
    let ground = state.h.mapv(|h| h.min(1.0 + lift));
    let h = state.h.clone();
    let clean = State::from_arrays(&grid, h.clone(), ground.clone()).unwrap();
    let mut with_film = h.clone();
    for (k, ((v, &g), &p)) in with_film
        .iter_mut()
        .zip(ground.iter())
        .zip(pick)
        .enumerate()
    {
        if p && *v == g {
            *v = g + film[k];
        }
    }
    let filmed = State::from_arrays(&grid, with_film, ground).unwrap();
    (clean, filmed)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// A film of at most 1e-12 m on random exhausted cells changes the fluxes of the transport
    /// chain by at most 1e-9 of the largest flux (measured: at most ~4e-12; with the paper's switch
/// the same films change them by up to ~190 %).
    #[test]
    fn a_film_on_exhausted_cells_barely_changes_the_fluxes(
        (state, pick, film) in depth_grids().prop_flat_map(|g| {
            let n = g.cells();
            (
                dune_fields(g),
                proptest::collection::vec(any::<bool>(), n),
                proptest::collection::vec(1e-18f64..=1e-12, n),
            )
        }),
        lift in 0.0f64..0.3,
        u_star in 0.35f64..0.6,
        influx in prop_oneof![Just(0.0), 0.0f64..0.02],
    ) {
        let params = StandardParams { u_star, influx, ..StandardParams::default() };
        let (clean, filmed) = exhausted(state, lift, &pick, &film);
        let mut a = clean.clone();
        let mut b = filmed.clone();
        a.inflow.fill(influx);
        b.inflow.fill(influx);
        // Relative to the largest flux, or to the flat bed's saturated flux where no sand
        // moves without the film.
        let q_s = saturated(u_star, &params.saltation).unwrap().q_s;
        let change = relative_change(&fluxes(&a, &params), &fluxes(&b, &params), q_s);
        prop_assert!(change <= 1e-9, "relative change {change:e}");
    }
}

/// Runs `steps` steps of the standard model from `state` and returns it.
fn run(mut state: State, params: &StandardParams, steps: usize) -> State {
    let mut model = standard_model(state.grid(), params).unwrap();
    model.init(&state).unwrap();
    for _ in 0..steps {
        let dt = model.stable_dt(&state).unwrap();
        model.step(&mut state, dt).unwrap();
    }
    state
}

/// The largest difference (m) between the surfaces of a 200-step run and of the same run with
/// surface and ground raised by 10 m, on a profile whose ground is reached (exhausted cells
/// appear and vanish).
fn offset_difference(grid: Grid, state: State, params: &StandardParams) -> f64 {
    let offset = 10.0;
    let raised = State::from_arrays(&grid, &state.h + offset, &state.ground + offset).unwrap();
    let a = run(state, params, 200);
    let b = run(raised, params, 200);
    let exhausted =
        a.h.iter()
            .zip(a.ground.iter())
            .filter(|(h, g)| h == g)
            .count();
    assert!(exhausted > 0, "the ground must be reached");
    a.h.iter()
        .zip(b.h.iter())
        .fold(0.0f64, |m, (x, y)| m.max((x - (y - offset)).abs()))
}

/// The offset changes a run with `params` by at most 1e-9 m, and the same run with the paper's
/// switch (`erodible_depth = 0`) by more than 1 mm, so the test can tell the two apart.
fn assert_offset_is_harmless(grid: Grid, state: State, params: &StandardParams) {
    let diff = offset_difference(grid, state.clone(), params);
    assert!(diff <= 1e-9, "surfaces differ by {diff:e} m");
    let mut switch = params.clone();
    switch.saltation.erodible_depth = 0.0;
    let diff = offset_difference(grid, state, &switch);
    assert!(diff > 1e-3, "with the switch: {diff:e} m");
}

fn dune_on_thin_bed(grid: &Grid, bed: f64) -> State {
    let dune = Dune {
        crest_x: 0.6 * grid.length_x(),
        height: 3.0,
        windward_slope: 0.12,
        crest_slope_fraction: 0.3,
        lee_angle_deg: 33.0,
        sway: 0.0,
    };
    dune_field(grid, bed, &[dune]).unwrap()
}

/// An open profile: a 3 m dune on a 0.5 m bed without influx, whose upwind bed is stripped to
/// the ground. With the paper's switch (`erodible_depth = 0`) the round-off of the offset
/// decides which cells erode and the runs part by centimetres, so the test can tell.
#[test]
fn a_uniform_offset_leaves_an_open_profile_unchanged() {
    let grid = Grid::profile(160, 1.0, BoundaryKind::Open).unwrap();
    let params = StandardParams {
        influx: 0.0,
        ..StandardParams::default()
    };
    assert_offset_is_harmless(grid, dune_on_thin_bed(&grid, 0.5), &params);
}

/// A periodic profile: a 3 m dune on bare ground.
#[test]
fn a_uniform_offset_leaves_a_periodic_profile_unchanged() {
    let grid = Grid::profile(128, 1.0, BoundaryKind::Periodic).unwrap();
    assert_offset_is_harmless(
        grid,
        dune_on_thin_bed(&grid, 0.0),
        &StandardParams::default(),
    );
}
