//! Long-run stability: 10⁵ steps of the standard model on a small open profile fed by an
//! influx stay finite, keep the sand ledger exact step by step and in total, and keep every
//! slope within the angle of repose.

use dunefield::State;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::{Dune, LEDGER_TOLERANCE, dune_field, ledger_error};

const STEPS: usize = 100_000;

/// The steepest downhill one-sided slope of any cell of a profile that holds erodible sand
/// (`h > ground`), with zero gradient beyond the open ends — the slope the avalanches bound
/// by `tan θ + tolerance` on a profile (`src/avalanche.rs`, "The slope measure").
fn steepest_sand_slope(s: &State) -> f64 {
    let (h, g, dx) = (s.h.row(0), s.ground.row(0), s.grid().dx());
    let n = h.len();
    (0..n)
        .filter(|&i| h[i] > g[i])
        .map(|i| {
            let w = if i > 0 { h[i - 1] } else { h[i] };
            let e = if i + 1 < n { h[i + 1] } else { h[i] };
            (h[i] - w).max(h[i] - e).max(0.0) / dx
        })
        .fold(0.0, f64::max)
}

#[test]
fn a_hundred_thousand_steps_stay_finite_exact_and_below_the_angle_of_repose() {
    let grid = Grid::profile(64, 1.0, BoundaryKind::Open).unwrap();
    let params = StandardParams {
        influx: 0.01,
        ..StandardParams::default()
    };
    let dune = Dune {
        crest_x: 40.0,
        height: 2.0,
        windward_slope: 0.1,
        crest_slope_fraction: 0.3,
        lee_angle_deg: 33.0,
        sway: 0.0,
    };
    let mut state = dune_field(&grid, 0.3, &[dune]).unwrap();
    let mut model = standard_model(&grid, &params).unwrap();
    model.init(&state).unwrap();
    let dt = model.stable_dt(&state).unwrap();
    let limit = params.avalanche.repose_angle_deg.to_radians().tan() + params.avalanche.tolerance;

    let v0 = state.sand_volume();
    let (mut entered, mut left) = (0.0, 0.0);
    let mut worst_step = 0.0f64;
    let mut steepest = 0.0f64;
    let mut volume = v0;
    for n in 0..STEPS {
        let info = model.step(&mut state, dt).unwrap();
        let after = state.sand_volume();
        let err = ledger_error(volume, &state, dt, &info);
        assert!(
            err <= LEDGER_TOLERANCE,
            "step {n}: ledger error {err:e} (ΔV = {}, net {})",
            after - volume,
            info.ledger.net()
        );
        worst_step = worst_step.max(err);
        entered += info.ledger.volume_in;
        left += info.ledger.volume_out;
        volume = after;
        // Finite everywhere and above the ground (cheap: 64 cells); slopes every step.
        assert!(
            state
                .h
                .iter()
                .zip(state.ground.iter())
                .all(|(h, g)| h.is_finite() && h >= g),
            "step {n}: non-finite or below-ground surface"
        );
        let slope = steepest_sand_slope(&state);
        assert!(
            slope <= limit * (1.0 + 1e-12),
            "step {n}: slope {slope} above tan θ + tolerance = {limit}"
        );
        steepest = steepest.max(slope);
    }
    state.validate().unwrap();
    assert_eq!(state.steps, STEPS as u64);
    // Cumulative: the volume changed by exactly what entered minus what left.
    let total = (state.sand_volume() - v0) - (entered - left);
    let scale = v0.max(state.sand_volume()).max(entered + left);
    println!(
        "{STEPS} steps of {dt:.0} s: worst step ledger error {worst_step:e}, cumulative {:e} \
         (in {entered:.3} m³, out {left:.3} m³), steepest slope {steepest:.6} (limit {limit:.6})",
        total.abs() / scale
    );
    assert!(
        total.abs() <= LEDGER_TOLERANCE * scale,
        "cumulative ledger error {total:e} m³"
    );
    // The run moved sand through the domain: the test is not of a field at rest.
    assert!(entered > 0.1 * v0 && left > 0.1 * v0);
}
