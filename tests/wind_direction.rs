//! The whole standard model follows the wind's direction on a periodic grid: a run with the
//! wind along +y equals the transposed run with the wind along +x (on the transposed grid), a
//! run with the wind along −x the mirrored run, and winds at +θ and −θ give mirror images —
//! all to round-off, over steps in which dunes grow slip faces, separation bubbles and
//! avalanches. Mass is exact under any direction (property test). On open axes the mirror
//! symmetries hold too, and the volume changes by what the ledger counts through the edges.

use std::f64::consts::PI;

use dunefield::forcing::ConstantWind;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{Error, State};
use ndarray::{Array2, s};
use proptest::prelude::*;

mod common;
use common::periodic;

const DT: f64 = 1800.0;

/// A sand bed with two hills of no symmetry on a 40 × 32 grid.
fn surface() -> Array2<f64> {
    surface_on(40, 32)
}

/// The bed of [`surface`] on an `nx × ny` grid.
fn surface_on(nx: usize, ny: usize) -> Array2<f64> {
    let g = periodic(nx, ny);
    State::flat(&g, 0.5)
        .unwrap()
        .with_hill(12.0, 13.0, 3.0, 4.0)
        .unwrap()
        .with_hill(28.0, 22.0, 1.5, 3.0)
        .unwrap()
        .h
}

/// `steps` steps of the standard model at u* = 0.45 m/s towards `direction` from `h`.
fn run(h: Array2<f64>, direction: f64, steps: usize) -> Result<State, Error> {
    let p = BoundaryKind::Periodic;
    run_on(h, (p, p), direction, steps).map(|(state, _)| state)
}

/// [`run`] on a grid of the boundary kinds `(x, y)`, with an influx of 0.01 kg m⁻¹ s⁻¹
/// through the open edges upwind; also the sand volume the run's ledger counts in, net.
fn run_on(
    h: Array2<f64>,
    (bx, by): (BoundaryKind, BoundaryKind),
    direction: f64,
    steps: usize,
) -> Result<(State, f64), Error> {
    let (ny, nx) = h.dim();
    let g = Grid::new(nx, ny, 1.0, 1.0, bx, by)?;
    let mut state = State::from_arrays(&g, h, Array2::zeros((ny, nx)))?;
    let params = StandardParams {
        u_star: 0.45,
        influx: 0.01,
        ..StandardParams::default()
    };
    let mut model = standard_model(&g, &params)?;
    model.replace("wind", ConstantWind::towards(0.45, direction)?)?;
    model.init(&state)?;
    let info = model.run(&mut state, DT, steps)?;
    Ok((state, info.ledger.net()))
}

/// Largest difference of two surfaces, m.
fn max_diff(a: &Array2<f64>, b: &Array2<f64>) -> f64 {
    assert_eq!(a.dim(), b.dim());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn mirrored_x(a: &Array2<f64>) -> Array2<f64> {
    a.slice(s![.., ..;-1]).to_owned()
}

fn mirrored_y(a: &Array2<f64>) -> Array2<f64> {
    a.slice(s![..;-1, ..]).to_owned()
}

fn transposed(a: &Array2<f64>) -> Array2<f64> {
    a.t().as_standard_layout().to_owned()
}

/// The surface moved: the run did something worth comparing.
fn moved(before: &Array2<f64>, after: &State) -> f64 {
    max_diff(before, &after.h)
}

const STEPS: usize = 12;
/// Round-off allowed in the height after [`STEPS`] steps, m.
const TOL: f64 = 1e-9;

#[test]
fn a_wind_along_y_is_the_transposed_run() {
    let h = surface();
    let along_x = run(h.clone(), 0.0, STEPS).unwrap();
    let along_y = run(transposed(&h), PI / 2.0, STEPS).unwrap();
    assert!(moved(&h, &along_x) > 1e-3);
    assert!(along_x.bubble.iter().any(|&b| b), "no bubble formed");
    let d = max_diff(&transposed(&along_y.h), &along_x.h);
    assert!(d <= TOL, "transposed runs differ by {d:e} m");
}

#[test]
fn on_a_square_grid_the_turned_runs_are_the_same() {
    // Here the fields are turned in place rather than copied onto the transposed grid.
    let h = surface_on(36, 36);
    let along_x = run(h.clone(), 0.0, STEPS).unwrap();
    assert!(along_x.bubble.iter().any(|&b| b), "no bubble formed");
    let along_y = run(transposed(&h), PI / 2.0, STEPS).unwrap();
    let d = max_diff(&transposed(&along_y.h), &along_x.h);
    assert!(d <= TOL, "transposed runs differ by {d:e} m");
    let against_y = run(transposed(&mirrored_x(&h)), -PI / 2.0, STEPS).unwrap();
    let d = max_diff(&mirrored_x(&transposed(&against_y.h)), &along_x.h);
    assert!(d <= TOL, "runs against y differ by {d:e} m");
    let theta = 120f64.to_radians();
    let plus = run(h.clone(), theta, STEPS).unwrap();
    let minus = run(mirrored_y(&h), -theta, STEPS).unwrap();
    let d = max_diff(&mirrored_y(&minus.h), &plus.h);
    assert!(d <= TOL, "120°: mirror runs differ by {d:e} m");
}

#[test]
fn a_wind_against_x_is_the_mirrored_run() {
    let h = surface();
    let along = run(h.clone(), 0.0, STEPS).unwrap();
    let against = run(mirrored_x(&h), PI, STEPS).unwrap();
    let d = max_diff(&mirrored_x(&against.h), &along.h);
    assert!(d <= TOL, "mirrored runs differ by {d:e} m");
    // And against y: the transposed and mirrored run.
    let against_y = run(transposed(&mirrored_x(&h)), -PI / 2.0, STEPS).unwrap();
    let d = max_diff(&mirrored_x(&transposed(&against_y.h)), &along.h);
    assert!(d <= TOL, "runs against y differ by {d:e} m");
}

#[test]
fn winds_at_plus_and_minus_theta_give_mirror_images() {
    let h = surface();
    for deg in [20.0, 45.0, 110.0, 160.0] {
        let theta = deg * PI / 180.0;
        let plus = run(h.clone(), theta, STEPS).unwrap();
        let minus = run(mirrored_y(&h), -theta, STEPS).unwrap();
        assert!(moved(&h, &plus) > 1e-3, "{deg}°: nothing moved");
        assert!(plus.bubble.iter().any(|&b| b), "{deg}°: no bubble");
        let d = max_diff(&mirrored_y(&minus.h), &plus.h);
        assert!(d <= TOL, "{deg}°: mirror runs differ by {d:e} m");
    }
}

/// On open axes (sand entering through the edges upwind): a wind along −x is the mirrored run
/// of a wind along +x, and winds at ±θ give mirror images (the continuations of the shear, the
/// bubble's slices and the inflows are the same at both ends of an axis).
#[test]
fn on_open_axes_mirrored_winds_give_mirrored_runs() {
    let h = surface();
    let (o, p) = (BoundaryKind::Open, BoundaryKind::Periodic);
    for kinds in [(o, o), (p, o), (o, p)] {
        let (along, _) = run_on(h.clone(), kinds, 0.0, STEPS).unwrap();
        let (against, _) = run_on(mirrored_x(&h), kinds, PI, STEPS).unwrap();
        assert!(moved(&h, &along) > 1e-3, "{kinds:?}: nothing moved");
        let d = max_diff(&mirrored_x(&against.h), &along.h);
        assert!(d <= TOL, "{kinds:?}: mirrored runs differ by {d:e} m");
        for deg in [20.0, 110.0] {
            let theta = deg * PI / 180.0;
            let (plus, _) = run_on(h.clone(), kinds, theta, STEPS).unwrap();
            let (minus, _) = run_on(mirrored_y(&h), kinds, -theta, STEPS).unwrap();
            assert!(
                plus.bubble.iter().any(|&b| b),
                "{kinds:?} {deg}°: no bubble"
            );
            let d = max_diff(&mirrored_y(&minus.h), &plus.h);
            assert!(d <= TOL, "{kinds:?} {deg}°: mirror runs differ by {d:e} m");
        }
    }
}

#[test]
fn an_oblique_wind_moves_the_hill_along_it() {
    // The hill's centre of mass moves along the wind (within the lateral spread of a few
    // degrees that its asymmetric shape gives), here towards 30°.
    let g = periodic(64, 64);
    let h = State::flat(&g, 0.5)
        .unwrap()
        .with_hill(20.0, 20.0, 2.0, 6.0)
        .unwrap()
        .h;
    let centre = |h: &Array2<f64>| {
        let excess = h.mapv(|v| (v - 0.5).max(0.0));
        let m: f64 = excess.sum();
        let x: f64 = excess
            .indexed_iter()
            .map(|((_, i), v)| (i as f64 + 0.5) * v)
            .sum();
        let y: f64 = excess
            .indexed_iter()
            .map(|((j, _), v)| (j as f64 + 0.5) * v)
            .sum();
        (x / m, y / m)
    };
    let theta = 30f64.to_radians();
    let (x0, y0) = centre(&h);
    let after = run(h, theta, 48).unwrap();
    let (x1, y1) = centre(&after.h);
    let (dx, dy) = (x1 - x0, y1 - y0);
    assert!(dx.hypot(dy) > 0.05, "the hill did not move: ({dx}, {dy})");
    let angle = dy.atan2(dx).to_degrees();
    assert!(
        (angle - 30.0).abs() < 5.0,
        "moved towards {angle}°, not 30°"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, ..ProptestConfig::default() })]

    #[test]
    fn mass_is_exact_under_any_direction(direction in -PI..PI) {
        let h = surface();
        let g = periodic(40, 32);
        let v0 = State::from_arrays(&g, h.clone(), Array2::zeros(h.dim())).unwrap().sand_volume();
        let after = run(h, direction, 4).unwrap();
        let v1 = after.sand_volume();
        prop_assert!((v1 - v0).abs() <= 1e-12 * v0, "volume {v0} -> {v1}");
    }

    /// On open axes the sand volume changes by what the ledger counts through the edges
    /// (the influx upwind, the outflux downwind), whatever the direction.
    #[test]
    fn on_open_axes_the_volume_changes_by_the_ledger(direction in -PI..PI, y_open in any::<bool>()) {
        let h = surface();
        let (o, p) = (BoundaryKind::Open, BoundaryKind::Periodic);
        let kinds = (o, if y_open { o } else { p });
        let g = Grid::new(40, 32, 1.0, 1.0, kinds.0, kinds.1).unwrap();
        let v0 = State::from_arrays(&g, h.clone(), Array2::zeros(h.dim())).unwrap().sand_volume();
        let (after, net) = run_on(h, kinds, direction, 4).unwrap();
        let v1 = after.sand_volume();
        prop_assert!(net != 0.0, "nothing crossed an edge");
        prop_assert!((v1 - v0 - net).abs() <= 1e-12 * v0, "volume {v0} -> {v1}, ledger {net}");
    }
}

#[test]
fn the_step_estimate_takes_the_modes_along_the_wind() {
    use dunefield::Wind;
    use dunefield::integrator::{FlatBed, StepEstimate};
    use dunefield::standard::StandardFlatBed;
    let p = BoundaryKind::Periodic;
    let (a, t) = (
        Grid::new(96, 12, 1.0, 8.0, p, p).unwrap(),
        Grid::new(12, 96, 8.0, 1.0, p, p).unwrap(),
    );
    let params = StandardParams::default();
    let estimate = |grid: &Grid, direction: f64| {
        let mut bed = StandardFlatBed::new(grid, &params).unwrap();
        bed.set_wind(&Wind {
            u_star: 0.45,
            direction,
        })
        .unwrap();
        StepEstimate::along(&bed, grid, direction, params.scheme, &params.policy).unwrap()
    };
    let x = estimate(&a, 0.0);
    assert_eq!(
        x,
        StepEstimate::new(
            &StandardFlatBed::new(&a, &params).unwrap(),
            &a,
            params.scheme,
            &params.policy
        )
        .unwrap()
    );
    // Along +y on the transposed grid: the same modes (to the round-off of cos 90°).
    for y in [estimate(&t, PI / 2.0), estimate(&t, -PI / 2.0)] {
        for (u, v) in [
            (x.stable_dt, y.stable_dt),
            (x.accurate_dt, y.accurate_dt),
            (x.dt, y.dt),
        ] {
            assert!((u - v).abs() <= 1e-9 * u, "{u} vs {v}");
        }
    }
    // Along the diagonal of square cells the shortest resolved wave is √2 shorter than along
    // an axis, so the stability bound can only tighten.
    let sq = Grid::new(64, 64, 1.0, 1.0, p, p).unwrap();
    let (axis, diagonal) = (estimate(&sq, 0.0), estimate(&sq, PI / 4.0));
    assert!(
        diagonal.stable_dt <= axis.stable_dt,
        "{} > {}",
        diagonal.stable_dt,
        axis.stable_dt
    );
}

/// A profile (`ny = 1`) is a slice of a field uniform in y: under a wind along x or beyond
/// 45° from it (turned into the transposed frame) its run equals, in every row, the run of the
/// same field spread over a 2-D grid periodic in y. (Under a wind within 45° of x and oblique to
/// it the 2-D grid's lateral exchange, computed from cell means, differs from the profile, which
/// has none: by 0.7 % of the change at 30° and 4.3 % at 160° here.)
#[test]
fn a_profile_under_a_turned_wind_is_a_field_uniform_in_y() {
    let (o, p) = (BoundaryKind::Open, BoundaryKind::Periodic);
    for bx in [o, p] {
        let line = Grid::new(96, 1, 1.0, 1.0, bx, p).unwrap();
        let profile = State::flat(&line, 1.0)
            .unwrap()
            .with_hill(40.0, 0.0, 3.0, 8.0)
            .unwrap()
            .h;
        let field = Array2::from_shape_fn((6, 96), |(_, i)| profile[[0, i]]);
        for deg in [0.0, 100.0, -90.0, 180.0] {
            let theta = deg * PI / 180.0;
            let (a, _) = run_on(profile.clone(), (bx, p), theta, 4).unwrap();
            let (b, _) = run_on(field.clone(), (bx, p), theta, 4).unwrap();
            assert!(moved(&profile, &a) > 1e-4, "{bx:?} {deg}°: nothing moved");
            for j in 0..6 {
                let row = b.h.slice(s![j..j + 1, ..]).to_owned();
                let d = max_diff(&row, &a.h);
                assert!(d <= TOL, "{bx:?} {deg}°, row {j}: {d:e} m");
            }
        }
    }
}
