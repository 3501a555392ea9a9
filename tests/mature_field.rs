//! A mature dune field at u* = 0.5 m/s against a run at a small step (`docs/time_stepping.md`
//! §9, the CI-sized version of `examples/mature_accuracy.rs`): how far each dune ends behind the
//! reference's, as a fraction of how far the reference's dune travelled, after 45 days: within
//! the 2 % of issue 7 at dx = 1 m with the standard model's own step (measured 0.6–0.7 %) and at
//! dx = 2 m with steps of 3 h (1.4 %). Over a year the example measures 1.9 % and, on average
//! over eight dunes, 0.3 %; a dune's shift scatters by a few metres at dx = 2 m. Steps of 3 h
//! at dx = 1 m fail the first test (one dune 0.64 m, 2.4 %, behind; tried by hand).

use dunefield::analysis::profile_shift;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::testing::developed_field;
use dunefield::{DAY, HOUR, State};
use ndarray::ArrayView1;

/// The field after `days` at u* = 0.5 m/s with SSP-RK3: fixed steps of `step_h` hours, or the
/// model's proposal before every step for `None`. Returns the initial and the final surface.
fn run(nx: usize, dx: f64, days: f64, step_h: Option<f64>) -> (Vec<f64>, Vec<f64>) {
    let mut state: State = developed_field(nx, 1, dx).unwrap();
    let params = StandardParams {
        u_star: 0.5,
        allow_unstable: true,
        ..StandardParams::default()
    };
    let mut model = standard_model(state.grid(), &params).unwrap();
    model.init(&state).unwrap();
    let start: Vec<f64> = state.h.iter().copied().collect();
    let t_end = days * DAY;
    while state.time < t_end * (1.0 - 1e-12) {
        let dt = step_h.map_or_else(|| model.stable_dt(&state).unwrap(), |h| h * HOUR);
        let dt = dt.min(t_end - state.time);
        model.step(&mut state, dt).unwrap();
    }
    (start, state.h.iter().copied().collect())
}

/// The crests (cells) of the 21-cell running mean of `h` at least 2 m above its lowest point.
fn crests(h: &[f64]) -> Vec<usize> {
    let n = h.len();
    let mean: Vec<f64> = (0..n)
        .map(|i| (0..21).map(|j| h[(i + n + j - 10) % n]).sum::<f64>() / 21.0)
        .collect();
    let low = mean.iter().copied().fold(f64::INFINITY, f64::min);
    (0..n)
        .filter(|&i| {
            let (l, c, r) = (mean[(i + n - 1) % n], mean[i], mean[(i + 1) % n]);
            c > l && c >= r && c > low + 2.0
        })
        .collect()
}

/// For each dune of the reference's final surface: the run's shift against it and the
/// reference's travel since the start (both m, from [`profile_shift`] on ±`half` cells around
/// the crest).
fn lags(reference: &(Vec<f64>, Vec<f64>), run: &[f64], dx: f64, half: isize) -> Vec<(f64, f64)> {
    let (start, end) = (
        ArrayView1::from(&reference.0[..]),
        ArrayView1::from(&reference.1[..]),
    );
    let dunes = crests(&reference.1);
    assert!(!dunes.is_empty(), "the reference field holds dunes");
    dunes
        .iter()
        .map(|&c| {
            let window = c as isize - half..c as isize + half;
            let shift =
                profile_shift(end, ArrayView1::from(run), window.clone(), half as usize).unwrap();
            // Travel: where the final dune lay at the start (the window on the end surface).
            let travel = -profile_shift(end, start, window, half as usize).unwrap();
            (shift * dx, travel * dx)
        })
        .collect()
}

#[test]
fn the_standard_step_keeps_a_mature_field_within_two_percent_at_dx_1() {
    let (nx, dx, days) = (256, 1.0, 45.0);
    let reference = run(nx, dx, days, Some(0.2));
    let (_, proposed) = run(nx, dx, days, None);
    for (shift, travel) in lags(&reference, &proposed, dx, 60) {
        println!("shift {shift:+.3} m of {travel:.2} m travel");
        assert!(travel > 10.0, "the dunes travel: {travel} m");
        assert!(
            shift.abs() <= 0.02 * travel,
            "{shift} m of {travel} m travel"
        );
    }
}

#[test]
fn three_hour_steps_keep_a_mature_field_within_two_percent_at_dx_2() {
    let (nx, dx, days) = (128, 2.0, 45.0);
    let reference = run(nx, dx, days, Some(0.2));
    let (_, long) = run(nx, dx, days, Some(3.0));
    for (shift, travel) in lags(&reference, &long, dx, 30) {
        println!("shift {shift:+.3} m of {travel:.2} m travel");
        assert!(travel > 10.0, "the dunes travel: {travel} m");
        assert!(
            shift.abs() <= 0.02 * travel,
            "{shift} m of {travel} m travel"
        );
    }
}
