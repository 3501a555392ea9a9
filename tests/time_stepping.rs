//! The time integration of the standard model: accuracy of the estimated step against a
//! reference run at a ten times smaller step, and the control of grid-scale modes.

use dunefield::integrator::Scheme;
use dunefield::standard::{StandardParams, measure_mode, standard_model, step_estimate};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{DAY, HOUR, State};

/// Growth rate and migration speed of linear bedforms at 2 and 10 neutral wavelengths, at the
/// estimated step, agree with a run at a ten times smaller step within 5 % (the measured
/// errors are ≤ 1.5 %, `docs/notes/2026-12-time-stepping-log.md` §4).
#[test]
fn estimated_step_is_accurate_for_linear_bedforms() {
    let (u, dx) = (0.45, 1.0);
    let params = StandardParams {
        u_star: u,
        ..StandardParams::default()
    };
    let grid = Grid::profile(256, dx, BoundaryKind::Periodic).unwrap();
    let est = step_estimate(&grid, &params).unwrap();
    assert!(est.dt >= 2.0 * HOUR, "step {} h", est.dt / HOUR);
    let t = 20.0 * DAY;
    let n = (t / est.dt).ceil() as usize;
    for f in [2.0, 10.0] {
        let lambda = f * est.neutral_wavelength;
        let a = measure_mode(&params, lambda, dx, 1e-3, t / n as f64, n).unwrap();
        let r = measure_mode(&params, lambda, dx, 1e-3, t / (10 * n) as f64, 10 * n).unwrap();
        assert!(a.sigma.re > 0.0, "λ = {lambda}: the mode must grow");
        let growth = a.sigma.re / r.sigma.re - 1.0;
        let speed = a.sigma.im / r.sigma.im - 1.0;
        eprintln!("λ = {lambda:.1} m: growth {growth:+.2e}, speed {speed:+.2e} (relative)");
        assert!(growth.abs() < 0.05, "λ = {lambda}: growth off by {growth}");
        assert!(speed.abs() < 0.05, "λ = {lambda}: speed off by {speed}");
    }
}

/// Each scheme converges at its order through the full model: the error of the measured σ of
/// a linear bedform (against a run at a sixteenth of the step) falls by 2^p when the step is
/// halved — 4 for Heun, 8 for SSP-RK3, 16 for RK4 (measured: 7.95–7.99 and 15.73–15.92 at 1.5,
/// 2 and 4 λc). A wrong stage weight breaks this even where the step stays accurate.
#[test]
fn each_scheme_converges_at_its_order_through_the_full_model() {
    let grid = Grid::profile(256, 1.0, BoundaryKind::Periodic).unwrap();
    let rk3 = StandardParams {
        u_star: 0.45,
        allow_unstable: true,
        ..StandardParams::default()
    };
    let rk3_dt = step_estimate(&grid, &rk3).unwrap().dt;
    let t = 20.0 * DAY;
    for (scheme, order) in [(Scheme::Heun, 2), (Scheme::SspRk3, 3), (Scheme::Rk4, 4)] {
        let p = StandardParams {
            scheme,
            ..rk3.clone()
        };
        // Heun has no estimate of its own (it amplifies travelling modes): SSP-RK3's step.
        let est = step_estimate(&grid, &p).unwrap();
        let dt = if scheme == Scheme::Heun {
            rk3_dt
        } else {
            est.dt
        };
        let n = (t / dt).ceil() as usize;
        let lambda = 2.0 * est.neutral_wavelength;
        let sigma = |m: usize| {
            measure_mode(&p, lambda, 1.0, 1e-3, t / (m * n) as f64, m * n)
                .unwrap()
                .sigma
        };
        let (a, b, r) = (sigma(1), sigma(2), sigma(16));
        let ratio = (a - r).norm() / (b - r).norm();
        let expected = 2f64.powi(order);
        eprintln!(
            "{scheme:?}, dt {:.2} h: error ratio {ratio:.2} (2^{order} = {expected})",
            dt / HOUR
        );
        assert!(
            (ratio / expected - 1.0).abs() < 0.15,
            "{scheme:?}: halving the step divides the error by {ratio}, not {expected}"
        );
    }
}

/// Rms of the second difference: the grid-scale roughness of a profile, m.
fn grid_roughness(s: &State) -> f64 {
    let h = s.h.row(0);
    let n = h.len();
    let sum: f64 = (0..n)
        .map(|i| {
            let d2 = h[(i + 1) % n] - 2.0 * h[i] + h[(i + n - 1) % n];
            d2 * d2
        })
        .sum();
    (sum / n as f64).sqrt()
}

fn roughness_after(params: &StandardParams, dt: f64, steps: usize) -> (f64, f64) {
    let grid = Grid::profile(256, 1.0, BoundaryKind::Periodic).unwrap();
    let mut state = State::flat(&grid, 2.0)
        .unwrap()
        .with_random_hills(256, 2e-3, 0.5, 5)
        .unwrap();
    let before = grid_roughness(&state);
    let mut model = standard_model(&grid, params).unwrap();
    model.init(&state).unwrap();
    for _ in 0..steps {
        if model.step(&mut state, dt).is_err() {
            return (before, f64::INFINITY);
        }
    }
    let after = grid_roughness(&state);
    (
        before,
        if after.is_finite() {
            after
        } else {
            f64::INFINITY
        },
    )
}

/// A flat bed with grid-scale noise does not roughen at the estimated step (the shear
/// low-pass leaves the short modes only their slope diffusion); with the low-pass switched
/// off, the same step — more than four times the unfiltered stable step — roughens it.
#[test]
fn grid_noise_stays_smooth_at_the_estimated_step_and_not_without_the_control() {
    let grid = Grid::profile(256, 1.0, BoundaryKind::Periodic).unwrap();
    let on = StandardParams::default();
    let dt = step_estimate(&grid, &on).unwrap().dt;
    let off = StandardParams {
        filter_fraction: None,
        allow_unstable: true,
        ..StandardParams::default()
    };
    let unfiltered = step_estimate(&grid, &off).unwrap();
    assert!(
        dt > 4.0 * unfiltered.stable_dt,
        "{dt} vs {}",
        unfiltered.stable_dt
    );
    let steps = 40;
    let (r0, r_on) = roughness_after(&on, dt, steps);
    let (_, r_off) = roughness_after(&off, dt, steps);
    assert!(r_on < r0, "filtered: roughness {r0} → {r_on}");
    assert!(r_off > 10.0 * r0, "unfiltered: roughness {r0} → {r_off}");
    // And without the control the stable estimate itself keeps the noise down.
    let (_, r_off_small) = roughness_after(&off, unfiltered.dt, steps);
    eprintln!(
        "roughness {r0:.3e} m → {r_on:.3e} (filtered, dt {:.2} h), {r_off:.3e} (unfiltered, same dt), {r_off_small:.3e} (unfiltered, dt {:.2} h)",
        dt / HOUR,
        unfiltered.dt / HOUR
    );
    assert!(
        r_off_small < r0,
        "unfiltered at its own step: {r0} → {r_off_small}"
    );
}

/// A fixed step above the stable estimate is refused unless explicitly allowed.
#[test]
fn a_step_above_the_estimate_is_an_error_without_the_opt_out() {
    let grid = Grid::profile(64, 1.0, BoundaryKind::Periodic).unwrap();
    let state = State::flat(&grid, 1.0).unwrap();
    let params = StandardParams::default();
    let est = step_estimate(&grid, &params).unwrap();
    let mut model = standard_model(&grid, &params).unwrap();
    model.init(&state).unwrap();
    let mut s = state.clone();
    let err = model.step(&mut s, 2.0 * est.stable_dt).unwrap_err();
    assert!(
        matches!(err, dunefield::Error::UnstableTimeStep { .. }),
        "{err}"
    );
    assert_eq!(s.h, state.h);
    let allowed = StandardParams {
        allow_unstable: true,
        ..StandardParams::default()
    };
    let mut model = standard_model(&grid, &allowed).unwrap();
    model.init(&state).unwrap();
    model.step(&mut s, 2.0 * est.stable_dt).unwrap();
}
