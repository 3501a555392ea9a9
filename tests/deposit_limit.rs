//! The deposit condition of the step (`StepPolicy::deposit_limit`,
//! `docs/notes/2026-12-time-stepping-log.md` §7): the step the standard model proposes is the
//! flat-bed estimate shortened to `c · tan θ · ρsand · d² / max |q|`, and on a fine grid (dx = 0.5
//! m) it keeps a dune's migration within 2 % of a run at a much smaller step, which the flat-bed
//! estimate alone does not.

use std::f64::consts::PI;

use dunefield::integrator::StepPolicy;
use dunefield::standard::{StandardParams, standard_model, step_estimate};
use dunefield::surface::{BoundaryKind, Grid, RHO_SAND};
use dunefield::{HOUR, State, YEAR};

fn params(deposit_limit: Option<f64>) -> StandardParams {
    StandardParams {
        u_star: 0.4,
        policy: StepPolicy {
            deposit_limit,
            ..StepPolicy::default()
        },
        ..StandardParams::default()
    }
}

/// The proposal against the formula evaluated here, on a 2-D grid with dx ≠ dy, for fluxes
/// that bind on x, on y, and on neither; and before any flux (the flat-bed estimate).
#[test]
fn the_proposed_step_is_the_estimate_held_to_the_deposit_formula() {
    let grid = Grid::new(32, 8, 0.5, 2.0, BoundaryKind::Periodic, BoundaryKind::Open).unwrap();
    let c = 1.5;
    let p = params(Some(c));
    let estimate = step_estimate(&grid, &p).unwrap().dt;
    let mut model = standard_model(&grid, &p).unwrap();
    let mut state = State::flat(&grid, 1.0).unwrap();
    model.init(&state).unwrap();
    assert_eq!(model.stable_dt(&state), Some(estimate));
    let k = c * 34f64.to_radians().tan() * RHO_SAND;
    for (qx, qy) in [(0.05, 0.0), (0.01, 0.02), (1e-4, 1e-4)] {
        state.qx.fill(0.0);
        state.qy.fill(0.0);
        state.qx[[3, 7]] = -qx; // the largest |q|, whatever its sign
        state.qx[[4, 8]] = 0.5 * qx;
        state.qy[[2, 5]] = qy;
        let expected = estimate.min(k * 0.25 / qx).min(if qy > 0.0 {
            k * 4.0 / qy
        } else {
            f64::INFINITY
        });
        let got = model.stable_dt(&state).unwrap();
        assert!(
            (got - expected).abs() <= 1e-12 * expected,
            "q = ({qx}, {qy}): {got} s against {expected} s"
        );
    }
    assert!(k * 0.25 / 0.05 < estimate, "the first case must bind");
    assert!(k * 0.25 / 1e-4 > estimate, "the last case must not");
    // Switched off: the flat-bed estimate whatever the fluxes.
    let mut off = standard_model(&grid, &params(None)).unwrap();
    off.init(&state).unwrap();
    state.qx[[3, 7]] = -0.05;
    assert_eq!(off.stable_dt(&state), Some(estimate));
}

#[test]
fn a_bad_deposit_limit_is_rejected() {
    let grid = Grid::profile(32, 1.0, BoundaryKind::Periodic).unwrap();
    for c in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let err = standard_model(&grid, &params(Some(c))).err();
        assert!(
            matches!(err, Some(dunefield::Error::BadParameter { .. })),
            "deposit_limit {c}: {err:?}"
        );
    }
}

/// A migration tolerance sets the deposit limit `ε / MIGRATION_LAG_PER_DEPOSIT` and nothing else;
/// the default policy is that of 1.5 %; a tolerance that is not finite and positive is refused
/// with its value.
#[test]
fn a_migration_tolerance_sets_the_deposit_limit() {
    use dunefield::integrator::MIGRATION_LAG_PER_DEPOSIT;
    for eps in [0.001, 0.005, 0.01, 0.02] {
        let p = StepPolicy::for_migration(eps).unwrap();
        let c = p.deposit_limit.unwrap();
        assert!(
            (c * MIGRATION_LAG_PER_DEPOSIT - eps).abs() <= 1e-15,
            "{eps}: {c}"
        );
        let rest = StepPolicy {
            deposit_limit: StepPolicy::default().deposit_limit,
            ..p
        };
        assert_eq!(rest, StepPolicy::default());
    }
    assert_eq!(
        StepPolicy::for_migration(0.015).unwrap(),
        StepPolicy::default()
    );
    for eps in [0.0, -0.01, f64::NAN, f64::INFINITY] {
        let err = StepPolicy::for_migration(eps).err();
        assert!(
            matches!(err, Some(dunefield::Error::BadParameter { value, .. }) if value.to_bits() == eps.to_bits()),
            "tolerance {eps}: {err:?}"
        );
    }
}

/// Distance (m) a single dune travels downwind in `years` on a periodic 300 m profile at
/// dx = 0.5 m, u* = 0.4 m/s, with steps of `fraction` times the proposed one (fixed at
/// `fixed_dt` instead if given): the phase of the profile's first Fourier mode, unwrapped
/// every step. Also the number of steps.
fn migration(p: &StandardParams, fraction: f64, fixed_dt: Option<f64>, years: f64) -> (f64, usize) {
    let (n, dx) = (600, 0.5);
    let length = n as f64 * dx;
    let grid = Grid::profile(n, dx, BoundaryKind::Periodic).unwrap();
    let mut state = State::flat(&grid, 0.0)
        .unwrap()
        .with_hill(100.0, 0.0, 3.0, 15.0)
        .unwrap();
    let mut model = standard_model(&grid, p).unwrap();
    model.init(&state).unwrap();
    let phase = |s: &State| {
        let (mut re, mut im) = (0.0, 0.0);
        for (i, &h) in s.h.row(0).iter().enumerate() {
            let a = 2.0 * PI * (i as f64 + 0.5) / n as f64;
            re += h * a.cos();
            im += h * a.sin();
        }
        im.atan2(re)
    };
    let (t_end, mut travelled, mut last, mut steps) = (years * YEAR, 0.0, phase(&state), 0);
    while state.time < t_end * (1.0 - 1e-12) {
        let dt = fixed_dt.unwrap_or_else(|| fraction * model.stable_dt(&state).unwrap());
        let dt = dt.min(t_end - state.time);
        model.step(&mut state, dt).unwrap();
        let now = phase(&state);
        // The mode's phase grows as the dune moves downwind; unwrap into (−π, π].
        let mut d = now - last;
        d -= 2.0 * PI * (d / (2.0 * PI)).round();
        travelled += d / (2.0 * PI) * length;
        last = now;
        steps += 1;
    }
    (travelled, steps)
}

/// On a 0.5 m grid the flat-bed estimate (7.4 h at u* = 0.4 m/s) drops several slip-face
/// cells' worth of sand into the first bubble cell per step and the dune lags; with the deposit
/// condition its migration over 0.4 years is within 2 % of a run at a twentieth of the
/// estimate, and it is clearly better than without the condition.
#[test]
fn a_dune_on_a_fine_grid_migrates_at_the_converged_speed() {
    let years = 0.4;
    let on = params(Some(1.0));
    let off = params(None);
    let grid = Grid::profile(600, 0.5, BoundaryKind::Periodic).unwrap();
    let estimate = step_estimate(&grid, &on).unwrap().dt;
    let (reference, n_ref) = migration(&off, 1.0, Some(0.05 * estimate), years);
    let (limited, n_on) = migration(&on, 1.0, None, years);
    let (plain, n_off) = migration(&off, 1.0, None, years);
    let err = |d: f64| d / reference - 1.0;
    eprintln!(
        "estimate {:.2} h; travelled {reference:.2} m (reference, {n_ref} steps), {limited:.2} m \
         (deposit condition, {n_on} steps, error {:+.2} %), {plain:.2} m (flat-bed estimate, \
         {n_off} steps, error {:+.2} %)",
        estimate / HOUR,
        100.0 * err(limited),
        100.0 * err(plain)
    );
    assert!(reference > 50.0, "the dune must travel: {reference} m");
    assert!(
        err(limited).abs() < 0.02,
        "deposit condition: {}",
        err(limited)
    );
    assert!(
        n_on > 2 * n_off,
        "the condition must bind: {n_on} vs {n_off} steps"
    );
    assert!(
        err(plain).abs() > 2.0 * err(limited).abs(),
        "without the condition: {} against {}",
        err(plain),
        err(limited)
    );
}
