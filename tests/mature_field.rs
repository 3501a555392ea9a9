//! A mature dune field at u* = 0.5 m/s against a run at a small step
//! (`docs/notes/2026-12-time-stepping-log.md` §9, the CI-sized version of
//! `examples/mature_accuracy.rs`): how far each dune ends behind the reference's, as a fraction of
//! how far the reference's dune travelled, after 45 days: within the 2 % of issue 7 at dx = 1 m
//! with the standard model's own step (measured 0.4–0.7 %) and at dx = 2 m with steps of 3 h (1.4
//! %). Over a year the example measures 1.4 % and, on average over eight dunes, 0.3 %; a dune's shift scatters by a few metres at dx = 2 m. Steps of 3 h
//! at dx = 1 m fail the first test (one dune 0.64 m, 2.4 %, behind; tried by hand).

use dunefield::analysis::profile_shift;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::testing::{developed_field, dune_crests};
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
    match step_h {
        None => model.run_until(&mut state, t_end),
        Some(h) => {
            let steps = t_end / (h * HOUR);
            assert_eq!(steps.fract(), 0.0, "{days} days are whole steps of {h} h");
            model.run(&mut state, h * HOUR, steps as usize)
        }
    }
    .unwrap();
    (start, state.h.iter().copied().collect())
}

/// For each dune of the reference's final surface: the run's shift against it and the
/// reference's travel since the start (both m, from [`profile_shift`] on ±`half` cells around
/// the crest).
fn lags(reference: &(Vec<f64>, Vec<f64>), run: &[f64], dx: f64, half: isize) -> Vec<(f64, f64)> {
    let (start, end) = (
        ArrayView1::from(&reference.0[..]),
        ArrayView1::from(&reference.1[..]),
    );
    let dunes = dune_crests(&reference.1, dx, 41.0, 2.0);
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

/// Runs the field at `dx` for 45 days with `step` (`None`: the proposal) and with a 0.2-h
/// reference, and checks each dune's shift against `bound` times its travel (windows of
/// ±`half` cells around the reference's crests).
fn assert_within(nx: usize, dx: f64, step: Option<f64>, half: isize, bound: f64) {
    let days = 45.0;
    let reference = run(nx, dx, days, Some(0.2));
    let (_, tested) = run(nx, dx, days, step);
    for (shift, travel) in lags(&reference, &tested, dx, half) {
        println!("shift {shift:+.3} m of {travel:.2} m travel");
        assert!(travel > 10.0, "the dunes travel: {travel} m");
        assert!(
            shift.abs() <= bound * travel,
            "{shift} m of {travel} m travel"
        );
    }
}

#[test]
fn the_standard_step_keeps_a_mature_field_within_two_percent_at_dx_1() {
    assert_within(256, 1.0, None, 60, 0.02);
}

#[test]
fn three_hour_steps_keep_a_mature_field_within_two_percent_at_dx_2() {
    assert_within(128, 2.0, Some(3.0), 30, 0.02);
}
