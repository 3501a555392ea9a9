//! The standard chain as a whole: exact ledger of a full step, the linear stability of a flat
//! bed through the full chain against the dispersion relation, and a smoke run of a field.

use std::f64::consts::PI;

use dunefield::avalanche::Bouchaud;
use dunefield::bubble::{Separation, SeparationParams};
use dunefield::saltation::{SaltationParams, Steady2D, saturated};
use dunefield::shear::{ShearParams, WengFourier};
use dunefield::stability::Dispersion;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid, RHO_SAND};
use dunefield::testing::{assert_stepper_ledger_exact, dune_fields};
use dunefield::{HOUR, Model, State};
use num_complex::Complex64;
use proptest::prelude::*;

fn profile_grids() -> impl Strategy<Value = Grid> {
    (
        64usize..=160,
        prop_oneof![Just(0.5), Just(1.0), Just(2.0)],
        prop_oneof![Just(BoundaryKind::Periodic), Just(BoundaryKind::Open)],
    )
        .prop_map(|(nx, dx, bx)| Grid::profile(nx, dx, bx).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    /// A full step of the standard model (integrator stages, surface update, avalanches, the
    /// influx plug-in) changes the sand volume by exactly the ledger, periodic (ΔV = 0) and open
    /// with influx (ΔV = V_in − V_out): |ΔV − (V_in − V_out)| ≤ 1e-12 V_total.
    #[test]
    fn full_step_keeps_the_ledger_exact(
        state in profile_grids().prop_flat_map(dune_fields),
        u_star in 0.35f64..0.55,
        influx in 0.0f64..0.05,
    ) {
        let mut state = state;
        let grid = *state.grid();
        let params = StandardParams { u_star, influx, ..StandardParams::default() };
        let mut model = standard_model(&grid, &params).unwrap();
        model.init(&state).unwrap();
        let dt = model.stable_dt(&state).unwrap();
        for _ in 0..3 {
            let info = assert_stepper_ledger_exact(&mut model, &mut state, dt)?;
            if grid.x_boundary().is_periodic() {
                prop_assert_eq!(info.ledger.volume_in, 0.0);
                prop_assert_eq!(info.ledger.volume_out, 0.0);
            } else {
                // The influx entered through the inlet face.
                let expected = influx * grid.dy() * dt / RHO_SAND;
                prop_assert!((info.ledger.volume_in - expected).abs() <= 1e-12 * expected + 1e-300);
            }
        }
    }
}

/// One evaluation of the chain on a flat saturated bed with a 1 mm sinusoid gives
/// `∂h/∂t = −div q / ρsand`; its projection on the mode is `σ ε`. The dispersion relation is
/// derived separately (`stability`), from the continuous equations.
fn chain_sigma(u_star: f64, lambda: f64, dx: f64) -> Complex64 {
    let n = (8.0 * lambda / dx).round() as usize;
    let grid = Grid::profile(n, dx, BoundaryKind::Periodic).unwrap();
    let k = 2.0 * PI / lambda;
    let eps = 1e-3;
    let mut s = State::flat(&grid, 1.0).unwrap();
    for i in 0..n {
        s.h[[0, i]] += eps * (k * grid.x(i)).cos();
    }
    let salt = SaltationParams {
        entrainment_floor: 0.0,
        ..SaltationParams::default()
    };
    // Warm start of the periodic march at the saturated flux.
    s.qx.fill(saturated(u_star, &salt).unwrap().q_s);
    s.wind = dunefield::Wind::along_x(u_star).unwrap();
    let shear = ShearParams::default();
    let mut chain: Vec<Box<dyn Model>> = vec![
        Box::new(Separation::new(&grid, SeparationParams::default()).unwrap()),
        Box::new(WengFourier::new(&grid, shear).unwrap()),
        Box::new(Steady2D::new(&grid, salt).unwrap()),
    ];
    for m in chain.iter_mut() {
        m.step(&mut s, 1.0).unwrap();
    }
    assert!(!s.bubble.iter().any(|&b| b), "a 1 mm ripple has no bubble");
    let mut proj = Complex64::new(0.0, 0.0);
    for i in 0..n {
        let dhdt = -(s.qx[[0, i + 1]] - s.qx[[0, i]]) / dx / RHO_SAND;
        proj += dhdt * Complex64::from_polar(1.0, -k * grid.x(i));
    }
    proj * 2.0 / (n as f64) / eps
}

#[test]
fn flat_bed_growth_through_the_chain_matches_the_dispersion_relation() {
    let u = 0.45;
    let d = Dispersion::new(
        u,
        &ShearParams::default(),
        &SaltationParams::default(),
        RHO_SAND,
    )
    .unwrap();
    let dx = 0.25;
    // Long waves grow, short ones decay.
    assert!(chain_sigma(u, 40.0, dx).re > 0.0);
    assert!(chain_sigma(u, 6.0, dx).re < 0.0);
    // Migration speed within 1 %, growth rate within 10 % over the growing band (the chain
    // converges to σ at first order in dx: see docs/time_stepping.md).
    for lambda in [20.0, 40.0, 100.0] {
        let k = 2.0 * PI / lambda;
        let (num, theory) = (chain_sigma(u, lambda, dx), d.sigma(k));
        assert!(
            (num.im / theory.im - 1.0).abs() < 0.01,
            "λ = {lambda}: {num} vs {theory}"
        );
        assert!(
            (num.re / theory.re - 1.0).abs() < 0.10,
            "λ = {lambda}: {num} vs {theory}"
        );
    }
    // The neutral wavelength of the chain (first growing λ on a 0.25 m scan) lies within 5 %
    // of the dispersion relation's.
    let neutral = d.neutral_wavelength().unwrap();
    let mut lambda = 0.8 * neutral;
    while chain_sigma(u, lambda, dx).re <= 0.0 {
        lambda += 0.25;
        assert!(lambda < 2.0 * neutral, "no neutral wavelength found");
    }
    assert!(
        (lambda / neutral - 1.0).abs() < 0.05,
        "chain neutral {lambda} vs {neutral}"
    );
}

#[test]
fn smoke_run_of_a_small_field_stays_finite_with_an_exact_ledger_and_slip_faces_at_repose() {
    let grid = Grid::profile(200, 1.0, BoundaryKind::Periodic).unwrap();
    let mut state = State::flat(&grid, 0.5)
        .unwrap()
        .with_random_hills(6, 1.5, 8.0, 11)
        .unwrap();
    let params = StandardParams::default();
    let mut model = standard_model(&grid, &params).unwrap();
    model.init(&state).unwrap();
    let dt = model.stable_dt(&state).unwrap();
    assert!(dt >= 2.0 * HOUR, "step {dt} s");
    let v0 = state.sand_volume();
    let tan_repose = params.avalanche.repose_angle_deg.to_radians().tan();
    for _ in 0..2000 {
        model.step(&mut state, dt).unwrap();
    }
    assert!(state.h.iter().all(|h| h.is_finite()));
    assert!(((state.sand_volume() - v0) / v0).abs() < 1e-12);
    // Slopes (cell to cell, where there is sand) do not exceed the angle of repose beyond
    // the avalanche tolerance.
    let h = state.h.row(0);
    let mut steepest: f64 = 0.0;
    for i in 0..grid.nx() {
        let j = (i + 1) % grid.nx();
        steepest = steepest.max((h[i] - h[j]).abs() / grid.dx());
    }
    assert!(steepest <= tan_repose + 2e-3, "steepest slope {steepest}");
    // Dunes with slip faces formed: some cell-to-cell drop is close to the angle of repose.
    assert!(
        steepest > 0.9 * tan_repose,
        "no slip face: steepest {steepest}"
    );
}

/// Centre of mass of the sand along x (m), unwrapped around `reference` on a periodic profile.
fn centroid(state: &State, reference: f64) -> f64 {
    let g = state.grid();
    let l = g.length_x();
    let (mut m, mut mx) = (0.0, 0.0);
    for i in 0..g.nx() {
        let w = state.h[[0, i]] - state.ground[[0, i]];
        let mut x = g.x(i);
        x -= l * ((x - reference) / l).round();
        m += w;
        mx += w * x;
    }
    mx / m
}

/// A dune of fixed shape migrates with `v = (q_brink − q_foot) / (ρsand (h_brink − h_foot))`:
/// all sand crossing the brink is deposited on the slip face, which advances by that volume.
/// Here the dune sits on bare ground (`q_foot = 0`, `h_foot = 0`); `v` is measured from the
/// displacement of the dune's centre of mass, which is exact for a shape-preserving dune.
#[test]
fn steady_dune_migrates_with_the_flux_over_its_brink() {
    let grid = Grid::profile(300, 1.0, BoundaryKind::Periodic).unwrap();
    let mut state = State::flat(&grid, 0.0)
        .unwrap()
        .with_hill(100.0, 0.0, 3.0, 15.0)
        .unwrap();
    let params = StandardParams::default();
    let mut model = standard_model(&grid, &params).unwrap();
    model.init(&state).unwrap();
    let dt = model.stable_dt(&state).unwrap();
    // Reach a steady shape (about half a year), then measure over 40 days.
    model.run_until(&mut state, 1.0 * dunefield::YEAR).unwrap();
    let steps = (40.0 * dunefield::DAY / dt).round() as usize;
    let x0 = centroid(&state, 150.0);
    let mut predicted = 0.0;
    for _ in 0..steps {
        model.step(&mut state, dt).unwrap();
        let first = (0..grid.nx())
            .find(|&i| state.bubble[[0, i]] && !state.bubble[[0, (i + grid.nx() - 1) % grid.nx()]])
            .expect("the dune has a bubble");
        let brink = (first + grid.nx() - 1) % grid.nx();
        let q_brink = state.qx[[0, first]];
        // Height at the brink face, interpolated between the cells on either side of it.
        let h_brink = 0.5 * (state.h[[0, brink]] + state.h[[0, first]]) - state.ground[[0, first]];
        predicted += q_brink / (RHO_SAND * h_brink) / steps as f64;
    }
    let measured = (centroid(&state, x0) - x0) / (steps as f64 * dt);
    eprintln!("migration: measured {measured:.4e} m/s, from the brink flux {predicted:.4e} m/s");
    assert!(
        (measured / predicted - 1.0).abs() < 0.03,
        "measured {measured} vs {predicted}"
    );
}

/// The entrainment floor (`docs/model.md`, "Saltation") only restarts transport where no sand
/// arrives; a dune's migration and height after a few months change by less than 2 % when it
/// changes tenfold. The height is the mean over the last 30 days of the highest cell after each
/// step: the highest cell of the flat-topped crest alone jumps by ±2 % (σ ≈ 0.1 m of 4.2 m
/// between snapshots 5 days apart in the 1-year `transverse_dune` run), more than the effect measured.
#[test]
fn entrainment_floor_changes_a_dune_by_less_than_two_percent_per_decade() {
    let run = |floor: f64| {
        let mut params = StandardParams::default();
        params.saltation.entrainment_floor = floor;
        dune_after(&params, 0.25)
    };
    // Around the default of 1e-4.
    let (d3, h3) = run(1e-4);
    for floor in [1e-5, 1e-3] {
        let (d, h) = run(floor);
        eprintln!("floor {floor:e}: moved {d:.3} m (vs {d3:.3}), height {h:.3} m (vs {h3:.3})");
        assert!((d / d3 - 1.0).abs() < 0.02, "floor {floor}: {d} vs {d3}");
        assert!((h / h3 - 1.0).abs() < 0.02, "floor {floor}: {h} vs {h3}");
    }
}

/// A 3 m hill on bare ground (300 m periodic profile, dx = 1 m) after `years` at the standard
/// step of `params`: how far its centre of mass travelled (m, followed step by step, so across
/// the periodic edge too) and its height (m), the mean over the last 30 days of the highest
/// cell after each step.
fn dune_after(params: &StandardParams, years: f64) -> (f64, f64) {
    let grid = Grid::profile(300, 1.0, BoundaryKind::Periodic).unwrap();
    let mut state = State::flat(&grid, 0.0)
        .unwrap()
        .with_hill(100.0, 0.0, 3.0, 15.0)
        .unwrap();
    let mut model = standard_model(&grid, params).unwrap();
    model.init(&state).unwrap();
    let end = years * dunefield::YEAR;
    let (mut x, mut travelled) = (100.0, 0.0);
    let (mut sum, mut n) = (0.0, 0usize);
    while state.time < end {
        let dt = model.stable_dt(&state).unwrap().min(end - state.time);
        model.step(&mut state, dt).unwrap();
        let next = centroid(&state, x);
        travelled += next - x;
        x = next;
        if state.time > end - 30.0 * dunefield::DAY {
            sum += state.h.iter().cloned().fold(0.0, f64::max);
            n += 1;
        }
    }
    (travelled, sum / n as f64)
}

/// The stage surfaces are relaxed to `stage_tolerance` (default 1e-2) instead of the former
/// 1e-4 (`docs/notes/2026-12-time-stepping-log.md` §2): a dune's migration after a year stays
/// within 1 % and its height within 2 % of those with the stage surfaces relaxed to 1e-4 (the
/// height of the highest cell alone jumps by ±2 %, see above).
#[test]
fn a_loose_stage_tolerance_changes_a_dune_by_less_than_two_percent() {
    let tight = StandardParams {
        stage_tolerance: 1e-4,
        ..StandardParams::default()
    };
    let (d_tight, h_tight) = dune_after(&tight, 1.0);
    let (d, h) = dune_after(&StandardParams::default(), 1.0);
    eprintln!(
        "stage tolerance {:e}: moved {d:.3} m, height {h:.3} m; 1e-4: {d_tight:.3} m, {h_tight:.3} m",
        StandardParams::default().stage_tolerance
    );
    assert!((d / d_tight - 1.0).abs() < 0.01, "{d} vs {d_tight}");
    assert!((h / h_tight - 1.0).abs() < 0.02, "{h} vs {h_tight}");
}

/// Whatever the stage relaxation leaves, the surface a step ends with is relaxed to the final
/// relaxation's tolerance: on a 2-D dune field with a very loose stage tolerance every cell
/// holding sand has `|∇h| ≤ tan θ + avalanche.tolerance` after every step.
#[test]
fn the_step_ends_at_the_final_tolerance_whatever_the_stage_tolerance() {
    let grid = Grid::new(
        96,
        16,
        1.0,
        1.0,
        BoundaryKind::Periodic,
        BoundaryKind::Periodic,
    )
    .unwrap();
    let mut state = State::flat(&grid, 0.5)
        .unwrap()
        .with_random_hills(8, 2.5, 6.0, 3)
        .unwrap();
    let params = StandardParams {
        stage_tolerance: 0.2,
        ..StandardParams::default()
    };
    let mut model = standard_model(&grid, &params).unwrap();
    model.init(&state).unwrap();
    let slopes = Bouchaud::new(&grid, params.avalanche).unwrap();
    let limit = slopes.tan_repose() + params.avalanche.tolerance;
    let mut steepest_seen: f64 = 0.0;
    for _ in 0..300 {
        let dt = model.stable_dt(&state).unwrap();
        model.step(&mut state, dt).unwrap();
        for j in 0..grid.ny() {
            for i in 0..grid.nx() {
                if state.h[[j, i]] > state.ground[[j, i]] {
                    let s = slopes.slope_at(&state.h, j, i);
                    assert!(
                        s <= limit,
                        "slope {s} at ({j}, {i}) after t = {} s",
                        state.time
                    );
                    steepest_seen = steepest_seen.max(s);
                }
            }
        }
    }
    // Slip faces formed, so the bound was tested where it binds.
    assert!(steepest_seen > limit - 1e-3, "steepest {steepest_seen}");
}
