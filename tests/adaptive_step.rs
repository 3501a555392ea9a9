//! The adaptive step (`integrator::SpectralControl`): the criterion it states, checked against a
//! direct evaluation of the dispersion relation, and its use through the stepper.

use dunefield::integrator::StepControl;
use dunefield::stability::Dispersion;
use dunefield::standard::{
    StandardParams, shear_params, spectral_control, standard_model, step_estimate,
};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{Error, HOUR, State};
use num_complex::Complex64;

fn params() -> StandardParams {
    StandardParams {
        control: Some(StepControl::default()),
        ..StandardParams::default()
    }
}

/// For a surface holding a single mode, the criterion reduces to that mode's own one-step error:
/// the proposed step is the `dt` at which `|R(σ dt) − e^{σ dt}| / |e^{σ dt} − 1|` equals the
/// tolerance, found here independently by a fine scan of the same closed form.
#[test]
fn a_single_mode_gets_the_step_its_own_error_allows() {
    let p = params();
    let dx = 1.0;
    let grid = Grid::profile(256, dx, BoundaryKind::Periodic).unwrap();
    let shear = shear_params(&p).unwrap();
    let disp = Dispersion::new(p.u_star, &shear, &p.saltation, p.rho_sand).unwrap();
    let mut control = spectral_control(&grid, &p, StepControl::default()).unwrap();
    // Four and sixteen cells per wavelength: near the neutral wavelength and well above it.
    for per_wave in [16usize, 32] {
        let k = 2.0 * std::f64::consts::PI / (per_wave as f64 * dx);
        let mut s = State::flat(&grid, 1.0).unwrap();
        for i in 0..256 {
            s.h[[0, i]] += 1e-3 * (k * grid.x(i)).cos();
        }
        let gain = shear.filter.factor(k, 0.0, dx, dx);
        let sigma = disp.sigma_with_gain(k, gain);
        let ratio = |dt: f64| {
            let z = sigma * dt;
            (p.scheme.amplification(z) - z.exp()).norm()
                / (z.exp() - Complex64::new(1.0, 0.0)).norm()
        };
        // Scan up from one minute in 0.1 % increments to the first dt over the tolerance.
        let mut expected = 60.0;
        while ratio(expected * 1.001) <= 0.005 && expected < 1e7 {
            expected *= 1.001;
        }
        // Start from a previous step near it, with no ceiling in the way.
        let proposed = control.propose(&s.h, expected, f64::INFINITY);
        assert!(
            (proposed / expected - 1.0).abs() < 0.02,
            "{per_wave} cells per wave: proposed {} h, expected {} h",
            proposed / HOUR,
            expected / HOUR
        );
        // The growth bound and the ceiling hold.
        assert!(
            control.propose(&s.h, expected / 10.0, f64::INFINITY)
                <= 1.5 * expected / 10.0 * (1.0 + 1e-12)
        );
        assert_eq!(
            control.propose(&s.h, expected, expected / 2.0),
            expected / 2.0
        );
    }
}

/// A flat surface has nothing to be inaccurate about: the step grows by `max_growth` up to the
/// stability ceiling, and the stepper follows the proposals in `State::dt_next`.
#[test]
fn a_flat_bed_steps_grow_to_the_stability_ceiling() {
    let p = params();
    let grid = Grid::profile(128, 1.0, BoundaryKind::Periodic).unwrap();
    let est = step_estimate(&grid, &p).unwrap();
    let mut model = standard_model(&grid, &p).unwrap();
    let mut s = State::flat(&grid, 1.0).unwrap();
    model.init(&s).unwrap();
    assert_eq!(model.stable_dt(&s), Some(est.dt));
    let mut last = 0.0;
    for _ in 0..12 {
        let dt = model.stable_dt(&s).unwrap();
        assert!(dt >= last && dt <= est.ceiling_dt * (1.0 + 1e-12));
        model.step(&mut s, dt).unwrap();
        assert_eq!(
            s.dt_next.map(|d| d.min(est.ceiling_dt)),
            model.stable_dt(&s)
        );
        last = dt;
    }
    assert!(
        (last / est.ceiling_dt - 1.0).abs() < 1e-12,
        "{} vs {}",
        last,
        est.ceiling_dt
    );
}

/// A run resumed from a copy of the state (with its `dt_next`) takes the same steps as the
/// uninterrupted run, bit for bit.
#[test]
fn the_proposal_travels_with_the_state() {
    let p = params();
    let grid = Grid::profile(128, 1.0, BoundaryKind::Periodic).unwrap();
    let start = State::flat(&grid, 1.0)
        .unwrap()
        .with_hill(60.0, 0.0, 1.5, 8.0)
        .unwrap();
    let run = |s: &mut State, n: usize, model: &mut dunefield::Stepper| {
        for _ in 0..n {
            let dt = model.stable_dt(s).unwrap();
            model.step(s, dt).unwrap();
        }
    };
    let mut a = start.clone();
    let mut ma = standard_model(&grid, &p).unwrap();
    ma.init(&a).unwrap();
    run(&mut a, 20, &mut ma);
    let mut b = start.clone();
    let mut mb = standard_model(&grid, &p).unwrap();
    mb.init(&b).unwrap();
    run(&mut b, 8, &mut mb);
    let mut c = b.clone();
    let mut mc = standard_model(&grid, &p).unwrap();
    mc.init(&c).unwrap();
    run(&mut c, 12, &mut mc);
    assert_eq!(a.time.to_bits(), c.time.to_bits());
    assert!(
        a.h.iter()
            .zip(&c.h)
            .all(|(x, y)| x.to_bits() == y.to_bits())
    );
}

#[test]
fn bad_controls_are_rejected() {
    let grid = Grid::profile(64, 1.0, BoundaryKind::Periodic).unwrap();
    for control in [
        StepControl {
            tolerance: 0.0,
            ..StepControl::default()
        },
        StepControl {
            tolerance: f64::NAN,
            ..StepControl::default()
        },
        StepControl {
            max_growth: 1.0,
            ..StepControl::default()
        },
        StepControl {
            max_growth: f64::INFINITY,
            ..StepControl::default()
        },
    ] {
        let p = StandardParams {
            control: Some(control),
            ..StandardParams::default()
        };
        assert!(
            matches!(standard_model(&grid, &p), Err(Error::BadParameter { .. })),
            "{control:?}"
        );
    }
    let mut s = State::flat(&grid, 1.0).unwrap();
    s.dt_next = Some(-1.0);
    assert!(matches!(s.validate(), Err(Error::BadParameter { .. })));
}
