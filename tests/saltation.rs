//! Saltation (`saltation::Steady2D`, `docs/model.md`) against results derived independently: the
//! closed-form flat-bed algebra, the exact logistic relaxation, and invariants (symmetry,
//! uniformity, zero flux out of bubbles, nothing entering through open y edges).

use dunefield::saltation::{SaltationParams, Steady2D, grain_velocity, saturated};
use dunefield::surface::{BoundaryKind, BoundaryKind::*, Grid};
use dunefield::{Error, Field, Model, State};

/// The seed constants of the saltation model, written out here independently of the crate's
/// defaults.
const G: f64 = 9.81;
const KAPPA: f64 = 0.4;
const RHO_AIR: f64 = 1.225;
const RHO_QUARTZ: f64 = 2650.0;
const ZM: f64 = 0.04;
const Z1: f64 = 0.005;
const Z0: f64 = 2.5e-5;
const D: f64 = 250e-6;
const CD: f64 = 3.0;
const UT: f64 = 0.28;
const GAMMA: f64 = 0.4;
const ALPHA: f64 = 0.35;

/// Closed-form flat-bed state `(v_eff, u_s, ρs, q_s, Ts, ls)` from the formulas of `docs/model.md`,
/// with the signed ρs and Ts (negative below threshold, where the logistic law describes decay).
fn closed_form(u_star: f64) -> (f64, f64, f64, f64, f64, f64) {
    let v_eff = 2.0 / KAPPA * ((Z1 / ZM) * u_star * u_star + (1.0 - Z1 / ZM) * UT * UT).sqrt()
        + UT / KAPPA * ((Z1 / Z0).ln() - 2.0);
    let u_s = v_eff - (2.0 * G * D * RHO_QUARTZ / (3.0 * ALPHA * CD * RHO_AIR)).sqrt();
    let (tau, tau_t) = (RHO_AIR * u_star * u_star, RHO_AIR * UT * UT);
    let rho_s = 2.0 * ALPHA / G * (tau - tau_t);
    let t_s = 2.0 * ALPHA * u_s / G * tau_t / (GAMMA * (tau - tau_t));
    (v_eff, u_s, rho_s, rho_s * u_s, t_s, u_s * t_s)
}

fn no_floor() -> SaltationParams {
    SaltationParams {
        entrainment_floor: 0.0,
        ..SaltationParams::default()
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

/// The logistic law `q(x) = qs / (1 + (qs/q0 − 1) e^{−x/ls})`.
fn logistic(qs: f64, ls: f64, q0: f64, x: f64) -> f64 {
    qs / (1.0 + (qs / q0 - 1.0) * (-x / ls).exp())
}

/// A flat profile of `nx` cells of `dx` under uniform u*, with `depth` of sand.
fn flat_profile(nx: usize, dx: f64, x: BoundaryKind, depth: f64, u_star: f64) -> State {
    let grid = Grid::profile(nx, dx, x).unwrap();
    let mut s = State::flat(&grid, depth).unwrap();
    s.tau_x.fill(RHO_AIR * u_star * u_star);
    s
}

#[test]
fn flat_bed_state_matches_the_closed_form_algebra() {
    let p = SaltationParams::default();
    for &u_star in &[0.3, 0.35, 0.5, 0.7, 1.0] {
        let s = saturated(u_star, &p).unwrap();
        let (v, u, r, q, t, l) = closed_form(u_star);
        for (got, want, name) in [
            (s.v_eff, v, "v_eff"),
            (s.u_s, u, "u_s"),
            (s.rho_s, r, "rho_s"),
            (s.q_s, q, "q_s"),
            (s.t_s, t, "t_s"),
            (s.l_s, l, "l_s"),
        ] {
            assert!(
                rel(got, want) <= 1e-10,
                "{name} at u* = {u_star}: {got} vs {want}"
            );
        }
    }
    // Physical orders of magnitude at u* = 0.5 m/s: grains near 2 m/s (not the 13 m/s of the
    // misprinted formula), a saturation length of some decimetres.
    let s = saturated(0.5, &p).unwrap();
    assert!(s.u_s > 1.5 && s.u_s < 2.5 && s.l_s > 0.2 && s.l_s < 0.5);
}

#[test]
fn below_threshold_there_is_no_saturated_transport() {
    let p = SaltationParams::default();
    for &u_star in &[0.0, 0.1, 0.28] {
        let s = saturated(u_star, &p).unwrap();
        assert_eq!((s.rho_s, s.q_s), (0.0, 0.0));
        assert!(s.t_s.is_infinite() && s.l_s.is_infinite());
        assert!(rel(s.v_eff, closed_form(u_star).0) <= 1e-12 && s.u_s > 0.0);
    }
}

#[test]
fn grain_velocity_on_a_slope_along_the_wind_is_the_explicit_solution() {
    // Along x the balance A (v − u)² = g/(2α) + g h' gives u = v − sqrt((g/2α + g h')/A).
    let p = SaltationParams::default();
    let a = 0.75 * CD * RHO_AIR / (RHO_QUARTZ * D);
    for &(u_star, slope) in &[(0.5, 0.0), (0.5, 0.3), (0.4, -0.6), (0.8, 0.6)] {
        let v = closed_form(u_star).0;
        let want = v - ((G / (2.0 * ALPHA) + G * slope) / a).sqrt();
        let [ux, uy] = grain_velocity(RHO_AIR * u_star * u_star, 0.0, slope, 0.0, &p);
        assert!(rel(ux, want) <= 1e-12, "{u_star} {slope}: {ux} vs {want}");
        assert_eq!(uy, 0.0);
    }
    // Steep enough uphill that |A v² − g h'| ≤ g/(2α): the grains stop (u = 0, no NaN).
    let v = closed_form(0.3).0;
    let stop = (a * v * v) / G; // g h' = A v² lies inside the friction cone
    assert_eq!(
        grain_velocity(RHO_AIR * 0.09, 0.0, stop, 0.0, &p),
        [0.0, 0.0]
    );
}

#[test]
fn grain_velocity_in_2d_solves_the_balance_and_is_rotation_invariant() {
    let p = SaltationParams::default();
    let a = 0.75 * CD * RHO_AIR / (RHO_QUARTZ * D);
    let (tx, ty, sx, sy) = (0.3, 0.08, 0.2, -0.35);
    let [ux, uy] = grain_velocity(tx, ty, sx, sy, &p);
    // Residual of the vector balance, evaluated directly.
    let tau = f64::hypot(tx, ty);
    let veff = closed_form((tau / RHO_AIR).sqrt()).0;
    let (vx, vy) = (veff * tx / tau, veff * ty / tau);
    let (wx, wy) = (vx - ux, vy - uy);
    let (wn, un) = (wx.hypot(wy), ux.hypot(uy));
    let fx = a * wx * wn - G / (2.0 * ALPHA) * ux / un - G * sx;
    let fy = a * wy * wn - G / (2.0 * ALPHA) * uy / un - G * sy;
    assert!(
        fx.hypot(fy) <= 1e-11 * (a * veff * veff),
        "residual {fx} {fy}"
    );
    // The balance is isotropic: rotating τ and ∇h rotates u.
    for &angle in &[0.3f64, 1.1, -0.7] {
        let (c, s) = (angle.cos(), angle.sin());
        let [rx, ry] = grain_velocity(
            c * tx - s * ty,
            s * tx + c * ty,
            c * sx - s * sy,
            s * sx + c * sy,
            &p,
        );
        assert!((rx - (c * ux - s * uy)).abs() <= 1e-11 && (ry - (s * ux + c * uy)).abs() <= 1e-11);
    }
}

#[test]
fn flux_relaxes_downwind_of_an_inlet_as_the_exact_logistic_law() {
    let u_star = 0.5;
    let (_, _, _, qs, _, ls) = closed_form(u_star);
    let mut worst: f64 = 0.0;
    // dx = 0.1 m < ls ≈ 0.34 m and dx = 1 m > ls; under- and over-saturated influx.
    for &(nx, dx) in &[(60usize, 0.1), (12, 1.0), (8, 0.5 * ls.max(0.0) * 10.0)] {
        for &ratio in &[0.2, 3.0, 1e-3] {
            let mut s = flat_profile(nx, dx, Open, 1.0, u_star);
            s.inflow.fill(ratio * qs);
            let mut salt = Steady2D::new(s.grid(), no_floor()).unwrap();
            let info = salt.flux_into(&mut s).unwrap();
            assert_eq!(info.iterations, 1);
            assert_eq!(s.qx[[0, 0]], ratio * qs);
            for i in 0..=nx {
                let want = logistic(qs, ls, ratio * qs, i as f64 * dx);
                worst = worst.max((s.qx[[0, i]] - want).abs() / qs);
            }
        }
    }
    println!("logistic relaxation: largest error {worst:e} of q_s");
    assert!(worst <= 1e-12, "largest error {worst:e} of q_s");
}

#[test]
fn below_threshold_a_flux_only_decays_as_the_signed_logistic_law() {
    // u* = 0.2 < u*t: Γ = (ρ/Ts)(1 − ρ/ρs) with ρs, Ts < 0 — pure deposition, and the same
    // logistic formula with the signed ρs, ls.
    let u_star = 0.2;
    let (_, _, _, qs, _, ls) = closed_form(u_star);
    assert!(qs < 0.0 && ls < 0.0);
    let q0 = 0.02;
    let mut s = flat_profile(40, 0.5, Open, 1.0, u_star);
    s.inflow.fill(q0);
    Steady2D::new(s.grid(), SaltationParams::default())
        .unwrap()
        .flux_into(&mut s)
        .unwrap();
    for i in 0..40 {
        // Nothing is eroded: every cell loses flux.
        assert!(s.qx[[0, i + 1]] < s.qx[[0, i]] && s.qx[[0, i + 1]] >= 0.0);
        let want = logistic(qs, ls, q0, (i + 1) as f64 * 0.5);
        assert!(
            rel(s.qx[[0, i + 1]], want) <= 1e-10,
            "{i}: {} vs {want}",
            s.qx[[0, i + 1]]
        );
    }
    // With no influx nothing moves at all, also with the floor on (|τ| < τt) and without wind.
    for u_star in [0.2, 0.0] {
        let mut s = flat_profile(40, 0.5, Open, 1.0, u_star);
        Steady2D::new(s.grid(), SaltationParams::default())
            .unwrap()
            .flux_into(&mut s)
            .unwrap();
        assert!(s.qx.iter().chain(s.rho.iter()).all(|&v| v == 0.0));
        assert!(s.ux.iter().all(|&u| u.is_finite() && u > 0.0));
    }
    // Periodic: the steady state below threshold is no transport at all.
    let mut s = flat_profile(20, 1.0, Periodic, 1.0, 0.2);
    s.qx.fill(0.05);
    let info = Steady2D::new(s.grid(), SaltationParams::default())
        .unwrap()
        .flux_into(&mut s)
        .unwrap();
    assert!(
        s.qx.iter()
            .all(|&q| q.is_finite() && (0.0..1e-12).contains(&q)),
        "{info:?}"
    );
}

/// Sand thinner than the erodible depth δ covers the share `Θ = s²(3 − 2s)` of a cell,
/// `s = depth/δ`: on a flat bed each cell's outflow is the bare cell's (transit below
/// saturation) and the sand's (one exact logistic step) weighted by their shares, cell after
/// cell; above saturation both decay as the same logistic law.
#[test]
fn a_thin_sand_cover_weighs_the_bare_and_the_sand_solutions_by_its_share() {
    let u_star = 0.5;
    let (_, _, _, qs, _, ls) = closed_form(u_star);
    let delta = no_floor().erodible_depth;
    for &(s_depth, dx) in &[(0.5, 1.0), (0.2, 0.25), (1e-9, 1.0), (1.0, 1.0)] {
        let share = s_depth * s_depth * (3.0 - 2.0 * s_depth);
        let mut s = flat_profile(24, dx, Open, s_depth * delta, u_star);
        s.inflow.fill(0.05 * qs);
        let mut salt = Steady2D::new(s.grid(), no_floor()).unwrap();
        salt.flux_into(&mut s).unwrap();
        let mut q = 0.05 * qs;
        for i in 0..24 {
            q = (1.0 - share) * q + share * logistic(qs, ls, q, dx);
            assert!(
                rel(s.qx[[0, i + 1]], q) <= 1e-12,
                "s {s_depth}, cell {i}: {} vs {q}",
                s.qx[[0, i + 1]]
            );
        }
        s.inflow.fill(2.0 * qs);
        salt.flux_into(&mut s).unwrap();
        for i in 0..=24 {
            let want = logistic(qs, ls, 2.0 * qs, i as f64 * dx);
            assert!(rel(s.qx[[0, i]], want) <= 1e-12, "s {s_depth}, face {i}");
        }
    }
}

#[test]
fn bare_ground_passes_an_undersaturated_flux_and_decays_an_oversaturated_one() {
    let u_star = 0.5;
    let (_, _, _, qs, _, ls) = closed_form(u_star);
    for &dx in &[0.1, 1.0] {
        // h = ground: no erodible sand.
        let mut s = flat_profile(30, dx, Open, 0.0, u_star);
        s.inflow.fill(0.4 * qs);
        let mut salt = Steady2D::new(s.grid(), SaltationParams::default()).unwrap();
        salt.flux_into(&mut s).unwrap();
        // Transit: unchanged, also with the entrainment floor on (it needs erodible sand).
        assert!(s.qx.iter().all(|&q| rel(q, 0.4 * qs) <= 1e-14));
        s.inflow.fill(2.5 * qs);
        salt.flux_into(&mut s).unwrap();
        for i in 0..=30 {
            let want = logistic(qs, ls, 2.5 * qs, i as f64 * dx);
            assert!(
                rel(s.qx[[0, i]], want) <= 1e-12,
                "{i}: {} vs {want}",
                s.qx[[0, i]]
            );
        }
    }
}

#[test]
fn periodic_flat_bed_converges_to_saturation_and_reports_its_iterations() {
    let (_, u_s, rho_s, qs, _, _) = closed_form(0.45);
    let mut s = flat_profile(32, 1.0, Periodic, 1.0, 0.45);
    s.qx.fill(0.3 * qs); // the previous step's inlet flux: a warm start
    s.inflow.fill(1.0); // ignored on a periodic axis
    let p = no_floor();
    let info = Steady2D::new(s.grid(), p)
        .unwrap()
        .flux_into(&mut s)
        .unwrap();
    assert!(
        info.iterations >= 2 && info.residual <= p.periodic_tolerance,
        "{info:?}"
    );
    assert_eq!(s.qx[[0, 0]], s.qx[[0, 32]]);
    assert!(s.qx.iter().all(|&q| rel(q, qs) <= 1e-9));
    assert!(rel(s.rho[[0, 7]], rho_s) <= 1e-9 && rel(s.ux[[0, 7]], u_s) <= 1e-12);
}

/// A periodic profile under a sand cover 10 µm deep (1 % of the erodible depth): each pass of
/// the periodic iteration brings the flux only a few per cent closer to saturation, so 500
/// plain passes end short of the tolerance. Extrapolated to the fixed point of each row's
/// inlet-to-outlet map, the iteration reaches the saturated flux, the closed form.
#[test]
fn a_slowly_contracting_periodic_iteration_is_accelerated_to_saturation() {
    let (_, _, _, qs, _, _) = closed_form(0.45);
    let mut s = flat_profile(64, 1.0, Periodic, 1e-5, 0.45);
    let p = SaltationParams::default();
    let info = Steady2D::new(s.grid(), p)
        .unwrap()
        .flux_into(&mut s)
        .unwrap();
    assert!(
        info.iterations < 150 && info.residual <= p.periodic_tolerance,
        "{info:?}"
    );
    let worst = s.qx.iter().map(|&q| rel(q, qs)).fold(0.0, f64::max);
    assert!(worst <= 1e-7, "{worst:e} from saturation after {info:?}");
}

#[test]
fn no_flux_leaves_a_bubble_and_the_floor_restarts_transport_behind_it() {
    let u_star = 0.5;
    let (_, _, _, qs, _, ls) = closed_form(u_star);
    let mut s = flat_profile(40, 0.5, Open, 1.0, u_star);
    for i in 10..15 {
        s.bubble[[0, i]] = true;
    }
    s.inflow.fill(qs);
    let mut salt = Steady2D::new(s.grid(), no_floor()).unwrap();
    salt.flux_into(&mut s).unwrap();
    assert!(rel(s.qx[[0, 10]], qs) <= 1e-12); // saturated flux enters the bubble ...
    assert!((11..=40).all(|i| s.qx[[0, i]] == 0.0)); // ... and nothing leaves it or follows
    assert!((10..15).all(|i| s.rho[[0, i]] == 0.0 && s.ux[[0, i]] == 0.0));
    // With a floor f the density entering each erodible cell is at least f ρs: behind the
    // bubble the flux follows the logistic law from f qs in the first cell, saturating.
    let f = 1e-3;
    let mut salt = Steady2D::new(
        s.grid(),
        SaltationParams {
            entrainment_floor: f,
            ..SaltationParams::default()
        },
    )
    .unwrap();
    salt.flux_into(&mut s).unwrap();
    let want = logistic(qs, ls, f * qs, 0.5);
    assert!(
        rel(s.qx[[0, 16]], want) <= 1e-12,
        "{} vs {want}",
        s.qx[[0, 16]]
    );
    assert!(rel(s.qx[[0, 40]], qs) <= 1e-6);
}

/// A 2-D grid with uniform shear `tau` along x.
fn flat_2d(nx: usize, ny: usize, by: BoundaryKind, u_star: f64) -> State {
    let grid = Grid::new(nx, ny, 1.0, 1.0, Open, by).unwrap();
    let mut s = State::flat(&grid, 1.0).unwrap();
    s.tau_x.fill(RHO_AIR * u_star * u_star);
    s
}

#[test]
fn a_flux_uniform_in_y_stays_uniform() {
    let qs = closed_form(0.5).3;
    for by in [Periodic, Open] {
        let mut s = flat_2d(30, 6, by, 0.5);
        s.inflow.fill(0.3 * qs);
        Steady2D::new(s.grid(), no_floor())
            .unwrap()
            .flux_into(&mut s)
            .unwrap();
        for j in 1..6 {
            assert_eq!(s.qx.row(j), s.qx.row(0));
        }
        assert!(s.qy.iter().all(|&q| q == 0.0));
        // A uniform lateral wind on a periodic y axis moves sand sideways, still uniformly.
        if by.is_periodic() {
            s.tau_y.fill(0.2 * s.tau_x[[0, 0]]);
            Steady2D::new(s.grid(), no_floor())
                .unwrap()
                .flux_into(&mut s)
                .unwrap();
            for j in 1..6 {
                for i in 0..=30 {
                    assert!(rel(s.qx[[j, i]], s.qx[[0, i]]) <= 1e-12);
                }
            }
            assert!(s.qy.iter().skip(1).all(|&q| q > 0.0));
        }
    }
}

#[test]
fn mirror_symmetry_of_a_symmetric_hill_is_kept() {
    let (nx, ny) = (48, 17);
    for by in [Open, Periodic] {
        let grid = Grid::new(nx, ny, 1.0, 1.0, Open, by).unwrap();
        let yc = grid.length_y() / 2.0;
        let mut s = State::flat(&grid, 0.5)
            .unwrap()
            .with_hill(20.0, yc, 1.5, 4.0)
            .unwrap();
        // A shear field symmetric in τx and antisymmetric in τy about y = yc, with a bubble.
        let tau0 = RHO_AIR * 0.45 * 0.45;
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = (grid.x(i) - 18.0, grid.y(j) - yc);
                let bump = (-(x * x + y * y) / 32.0).exp();
                s.tau_x[[j, i]] = tau0 * (1.0 + 0.6 * bump);
                s.tau_y[[j, i]] = tau0 * 0.4 * y / 4.0 * bump;
            }
        }
        for j in 6..11 {
            s.bubble[[j, 26]] = true;
        }
        s.inflow.fill(0.01);
        let info = Steady2D::new(&grid, SaltationParams::default())
            .unwrap()
            .flux_into(&mut s)
            .unwrap();
        assert!(s.qy.iter().any(|&q| q.abs() > 1e-4), "{info:?}");
        for j in 0..ny {
            for i in 0..=nx {
                let (a, b) = (s.qx[[j, i]], s.qx[[ny - 1 - j, i]]);
                assert!(
                    (a - b).abs() <= 1e-12 * a.abs().max(1e-3),
                    "qx {j} {i}: {a} {b}"
                );
            }
        }
        for j in 0..=ny {
            for i in 0..nx {
                let (a, b) = (s.qy[[j, i]], -s.qy[[ny - j, i]]);
                assert!(
                    (a - b).abs() <= 1e-12 * a.abs().max(1e-3),
                    "qy {j} {i}: {a} {b}"
                );
            }
        }
    }
}

#[test]
fn nothing_enters_through_an_open_y_edge() {
    // A wind blowing obliquely towards −y carries sand out through the lower edge; the upper
    // edge (upwind) passes nothing in.
    let mut s = flat_2d(20, 5, Open, 0.5);
    s.tau_y.fill(-0.3 * s.tau_x[[0, 0]]);
    s.inflow.fill(0.02);
    Steady2D::new(s.grid(), no_floor())
        .unwrap()
        .flux_into(&mut s)
        .unwrap();
    assert!((0..20).all(|i| s.qy[[5, i]] == 0.0 && s.qy[[0, i]] < 0.0));
}

#[test]
fn the_model_adapter_gives_the_same_numbers_and_declares_its_fields() {
    let mut a = flat_2d(25, 4, Periodic, 0.5);
    a.tau_y.fill(0.01);
    a.h[[2, 5]] += 0.3;
    a.inflow.fill(0.01);
    let mut b = a.clone();
    let mut salt = Steady2D::new(a.grid(), SaltationParams::default()).unwrap();
    salt.flux_into(&mut a).unwrap();
    let model: &mut dyn Model = &mut salt;
    model.init(&b).unwrap();
    model.step(&mut b, 3600.0).unwrap();
    assert_eq!(a, b);
    assert!(model.reads().contains(&Field::Shear) && model.writes() == [Field::Flux]);
}

#[test]
fn bad_input_is_refused() {
    let mut s = flat_2d(10, 3, Open, 0.5);
    s.tau_x[[1, 4]] = f64::NAN;
    let mut salt = Steady2D::new(s.grid(), SaltationParams::default()).unwrap();
    assert!(matches!(
        salt.flux_into(&mut s),
        Err(Error::NonFinite {
            field: "tau_x",
            j: 1,
            i: 4,
            ..
        })
    ));
    let mut s = flat_2d(10, 3, Open, 0.5);
    s.inflow[2] = -1.0;
    assert!(matches!(
        salt.flux_into(&mut s),
        Err(Error::BadParameter { name: "inflow", .. })
    ));
    let other = flat_2d(11, 3, Open, 0.5);
    assert!(matches!(
        salt.flux_into(&mut other.clone()),
        Err(Error::GridMismatch { .. })
    ));
    let bad = SaltationParams {
        alpha: 0.0,
        ..SaltationParams::default()
    };
    assert!(Steady2D::new(s.grid(), bad).is_err());
}

#[test]
fn lateral_transport_conserves_mass_and_drifts_at_the_grain_direction() {
    // Transit of a thin stripe of sand over bare ground (no erosion, density ≪ ρs) under an
    // oblique uniform wind: `ux ∂ρ/∂x + uy ∂ρ/∂y = 0`. The discrete column equations are
    // linear here, so the sum over a column of the x fluxes is conserved from column to
    // column and its centroid moves sideways by exactly `uy/ux · dx` per column (first
    // moment of the implicit upwind coupling, independent of the numerical spreading). A
    // purely explicit lag of the lateral gain would drift by `(uy/ux) dx/(1 + uy dx/(ux dy))`.
    let (nx, ny) = (40, 61);
    let grid = Grid::new(nx, ny, 1.0, 1.0, Open, Open).unwrap();
    let mut s = State::flat(&grid, 1.0).unwrap();
    s.ground.assign(&s.h);
    let tau = RHO_AIR * 0.45 * 0.45;
    s.tau_x.fill(tau);
    s.tau_y.fill(0.3 * tau);
    for j in 10..15 {
        s.inflow[j] = 1e-4;
    }
    Steady2D::new(&grid, no_floor())
        .unwrap()
        .flux_into(&mut s)
        .unwrap();
    let ratio = s.uy[[0, 0]] / s.ux[[0, 0]];
    assert!(
        (ratio - 0.3).abs() < 1e-9,
        "grains follow the wind on a flat bed: {ratio}"
    );
    let moments = |i: usize| {
        let m: f64 = (0..ny).map(|j| s.qx[[j, i]]).sum();
        let y: f64 = (0..ny).map(|j| j as f64 * s.qx[[j, i]]).sum();
        (m, y / m)
    };
    let (m0, y0) = moments(0);
    for i in 1..=nx {
        let (m, y) = moments(i);
        assert!(rel(m, m0) <= 1e-9, "mass at face {i}: {m} vs {m0}");
        let expected = y0 + ratio * i as f64;
        assert!(
            (y - expected).abs() <= 1e-7,
            "centroid at face {i}: {y} vs {expected}"
        );
    }
    // Nothing reached the y edges (so the moments above are those of an unbounded domain).
    assert!((0..=nx).all(|i| s.qx[[ny - 1, i]] < 1e-12 * m0 && s.qx[[0, i]] < 1e-12 * m0));
}
