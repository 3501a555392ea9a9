//! The separation bubble (`docs/model.md`, "Separation bubble") against hand-derived and
//! independently computed results.

use dunefield::bubble::{BrinkFilter, Separation, SeparationParams};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::{Dune, dune_field, dune_fields};
use dunefield::{Error, Field, Model, State};
use ndarray::Array2;
use proptest::prelude::*;

fn tan_deg(a: f64) -> f64 {
    a.to_radians().tan()
}

/// A triangular dune of height `h` with its crest at the centre of cell `crest`.
fn triangle(grid: &Grid, crest: usize, h: f64, windward_deg: f64, lee_deg: f64) -> State {
    let xc = grid.x(crest);
    let profile = Array2::from_shape_fn(grid.shape(), |(_, i)| {
        let x = grid.x(i);
        if x <= xc {
            (h - (xc - x) * tan_deg(windward_deg)).max(0.0)
        } else {
            (h - (x - xc) * tan_deg(lee_deg)).max(0.0)
        }
    });
    State::from_arrays(grid, profile, Array2::zeros(grid.shape())).unwrap()
}

fn run(sep: &mut Separation, state: &mut State) -> usize {
    sep.envelope_into(&state.h, &mut state.h_sep, &mut state.bubble)
        .unwrap()
}

/// Reference: the reattachment rule of `docs/model.md` evaluated directly and slowly, independent
/// of the crate's code: for each candidate cell, the Hermite cubic's slope is sampled at 4001
/// points from its textbook derivative and its height compared with every interior cell.
fn reference_reattachment(h: &[f64], i0: usize, dx: f64, limit: f64) -> usize {
    let n = h.len();
    let at = |k: usize| h[k.min(n - 1)];
    let fwd = |k: usize| {
        if k + 1 < n {
            (h[k + 1] - h[k]) / dx
        } else {
            0.0
        }
    };
    let m0 = (h[i0] - h[i0 - 1]) / dx;
    for i1 in i0 + 2..2 * n {
        let len = (i1 - i0) as f64 * dx;
        let (y0, y1, m1) = (h[i0], at(i1), fwd(i1));
        let s = |t: f64| {
            y0 * (2.0 * t.powi(3) - 3.0 * t * t + 1.0)
                + y1 * (3.0 * t * t - 2.0 * t.powi(3))
                + len * (m0 * (t.powi(3) - 2.0 * t * t + t) + m1 * (t.powi(3) - t * t))
        };
        let ds = |t: f64| {
            (y0 * (6.0 * t * t - 6.0 * t) + y1 * (6.0 * t - 6.0 * t * t)) / len
                + m0 * (3.0 * t * t - 4.0 * t + 1.0)
                + m1 * (3.0 * t * t - 2.0 * t)
        };
        let steep = (0..=4000).any(|q| ds(q as f64 / 4000.0) < -limit);
        let below = (1..i1 - i0).any(|k| s(k as f64 / (i1 - i0) as f64) < at(i0 + k) - 1e-12);
        if !steep && !below {
            return i1;
        }
    }
    panic!("reference found no reattachment");
}

/// The bubble rule by hand for a triangle (windward tan α = m0, lee 34°) on a flat bed: the
/// streamline runs from the crest (height H, slope m0) to the bed (height 0, slope 0). Its slope
/// is s'(t) = (6r + 3m0) t² − (6r + 4m0) t + m0 with r = H/L; the minimum over t is
/// m0 − (6r + 4m0)² / (4(6r + 3m0)), and it is ≥ −T exactly when
/// r ≤ r* = [(T − m0) + sqrt(T (T + m0))] / 3. The first cell centre with L ≥ H / r* is x1.
#[test]
fn triangular_dune_reattaches_at_the_hand_derived_distance() {
    let t = tan_deg(14.0);
    let m0 = tan_deg(10.0);
    let r_star = ((t - m0) + (t * (t + m0)).sqrt()) / 3.0;
    for &(height, dx) in &[(10.0, 1.0), (5.0, 0.5), (3.0, 1.0), (20.0, 2.0)] {
        let l_min = height / r_star;
        let cells = l_min / dx;
        assert!((cells - cells.round()).abs() > 1e-6, "ambiguous case");
        let expected = cells.ceil() as usize;
        let grid = Grid::profile((400.0 / dx) as usize, dx, BoundaryKind::Open).unwrap();
        let crest = (60.0 / dx) as usize;
        let mut state = triangle(&grid, crest, height, 10.0, 34.0);
        let mut sep = Separation::new(&grid, SeparationParams::default()).unwrap();
        assert_eq!(run(&mut sep, &mut state), 1);
        let b = sep.bubbles()[0];
        assert_eq!(b.brink, crest, "H = {height}");
        assert_eq!(b.cells(), expected, "H = {height}, L_min = {l_min} m");
        // The mask is exactly the open interval (x0, x1).
        for i in 0..grid.nx() {
            assert_eq!(
                state.bubble[[0, i]],
                i > crest && i < crest + expected,
                "i = {i}"
            );
        }
        // The reattachment is barely beyond L_min, so the steepest descent of the envelope is
        // just above the limit: −T ≤ min slope ≤ −T (L_min / L)·0.97.
        let steepest = (crest..crest + expected)
            .map(|i| (state.h_sep[[0, i + 1]] - state.h_sep[[0, i]]) / dx)
            .fold(f64::INFINITY, f64::min);
        assert!(steepest >= -t - 1e-12, "{steepest}");
        assert!(
            steepest <= -0.97 * t * l_min / (expected as f64 * dx),
            "{steepest}"
        );
    }
}

/// Two dunes close together: the first streamline cannot come down to the bed before the second
/// dune's windward slope, lands on it, and matches the direct slow evaluation of the rule.
#[test]
fn a_bubble_lands_on_the_next_dune_as_the_rule_says() {
    let grid = Grid::profile(300, 1.0, BoundaryKind::Open).unwrap();
    let a = triangle(&grid, 50, 8.0, 10.0, 34.0);
    // The second dune's windward foot is 30 m behind the first brink; its crest is at cell 150.
    let b = triangle(&grid, 150, 12.0, 10.0, 34.0);
    let h = Array2::from_shape_fn(grid.shape(), |ji| a.h[ji].max(b.h[ji]));
    let mut state = State::from_arrays(&grid, h, Array2::zeros(grid.shape())).unwrap();
    let mut sep = Separation::new(&grid, SeparationParams::default()).unwrap();
    assert_eq!(run(&mut sep, &mut state), 2);
    let row: Vec<f64> = state.h.row(0).to_vec();
    let limit = tan_deg(14.0);
    let first = sep.bubbles()[0];
    assert_eq!(first.brink, 50);
    assert_eq!(
        first.reattachment,
        reference_reattachment(&row, 50, 1.0, limit)
    );
    // It landed on the windward slope of the second dune (above the bed, before its crest).
    assert!(state.h[[0, first.reattachment]] > 0.5);
    assert!(first.reattachment < 150);
    let second = sep.bubbles()[1];
    assert_eq!(second.brink, 150);
    assert_eq!(
        second.reattachment,
        reference_reattachment(&row, 150, 1.0, limit)
    );
}

/// A Gaussian hill H exp(−x²/(2w²)) has its steepest slope H / (w √e) at x = w. With
/// H / (w √e) = 0.2 < tan 14° there is no brink and the envelope is the surface itself; the same
/// hill twice as high (0.4) has a bubble, so the test can fail.
#[test]
fn a_smooth_hill_below_the_limit_has_no_bubble() {
    let grid = Grid::profile(400, 0.5, BoundaryKind::Periodic).unwrap();
    let w = 15.0;
    let gentle = 0.2 * w * std::f64::consts::E.sqrt();
    let mut state = State::flat(&grid, 1.0)
        .unwrap()
        .with_hill(100.0, 0.0, gentle, w)
        .unwrap();
    let mut sep = Separation::new(&grid, SeparationParams::default()).unwrap();
    state.h_sep.fill(-1.0);
    assert_eq!(run(&mut sep, &mut state), 0);
    assert_eq!(state.h_sep, state.h);
    assert!(state.bubble.iter().all(|&b| !b));
    let mut steep = State::flat(&grid, 1.0)
        .unwrap()
        .with_hill(100.0, 0.0, 2.0 * gentle, w)
        .unwrap();
    assert_eq!(run(&mut sep, &mut steep), 1);
}

/// An open outlet continues the surface with zero gradient: the envelope of a domain cut through
/// a bubble equals, cell by cell, the envelope of a longer domain whose extra cells hold the
/// outlet height; the cut bubble reaches the last cell.
#[test]
fn an_open_outlet_cuts_the_bubble() {
    let long = Grid::profile(200, 1.0, BoundaryKind::Open).unwrap();
    let short = Grid::profile(120, 1.0, BoundaryKind::Open).unwrap();
    let cut = triangle(&short, 100, 6.0, 10.0, 34.0);
    let outlet = cut.h[[0, 119]];
    let h = Array2::from_shape_fn(
        long.shape(),
        |(_, i)| {
            if i < 120 { cut.h[[0, i]] } else { outlet }
        },
    );
    let mut full = State::from_arrays(&long, h, Array2::zeros(long.shape())).unwrap();
    let mut cut = cut;
    run(
        &mut Separation::new(&long, SeparationParams::default()).unwrap(),
        &mut full,
    );
    let mut sep = Separation::new(&short, SeparationParams::default()).unwrap();
    assert_eq!(run(&mut sep, &mut cut), 1);
    assert!(sep.bubbles()[0].reattachment >= 120);
    assert!(cut.bubble[[0, 119]]);
    for i in 0..120 {
        assert_eq!(cut.h_sep[[0, i]], full.h_sep[[0, i]], "i = {i}");
        assert_eq!(cut.bubble[[0, i]], full.bubble[[0, i]], "i = {i}");
    }
}

/// With a windward slope m0 at the brink, the streamline's slope tends to −m0/3 (at t = 2/3) as
/// the bubble grows; for m0 = 0.9 > 3 tan 14° no length works: a strict call reports the brink.
#[test]
fn an_impossible_streamline_is_an_error_naming_the_brink() {
    let grid = Grid::profile(100, 1.0, BoundaryKind::Open).unwrap();
    let h = Array2::from_shape_fn(
        grid.shape(),
        |(_, i)| {
            if i <= 40 { 0.9 * i as f64 } else { 0.0 }
        },
    );
    let mut state = State::from_arrays(&grid, h, Array2::zeros(grid.shape())).unwrap();
    let strict = SeparationParams {
        strict: true,
        ..Default::default()
    };
    let mut sep = Separation::new(&grid, strict).unwrap();
    let err = sep
        .envelope_into(&state.h, &mut state.h_sep, &mut state.bubble)
        .unwrap_err();
    assert!(
        matches!(err, Error::NoReattachment { j: 0, i: 40, .. }),
        "{err}"
    );
    // By default the brink is left without a bubble, and counted.
    let mut sep = Separation::new(&grid, SeparationParams::default()).unwrap();
    assert_eq!(run(&mut sep, &mut state), 0);
    assert_eq!(sep.unattached(), 1);
    assert_eq!(state.h_sep, state.h);
}

/// A jagged crest (the crest cells of `periodic_field`'s 2 km profile at 190 years, dx = 1 m): a
/// brink at 30.17 m with a higher bump (30.47 m) two cells downwind. Without a bound on the
/// length, the two conditions of the rule first hold for that brink 1991 m downwind, for an arch
/// that rises to 128 m above the ground and covers the whole periodic slice (the shear is then zero
/// everywhere and the field froze). The bubbles now stay in the lee: none is longer than
/// `MAX_LENGTH_FACTOR (h0 − min h)/tan θs`, the envelope nowhere rises above the crest by more
/// than the windward rise of a streamline (here < 1 m), and the bare bed between the lee and the
/// next windward slope is outside every bubble.
#[test]
fn a_jagged_crest_gets_no_arch_over_the_whole_slice() {
    let crest = [
        30.002, 30.337, 30.775, 31.075, 31.035, 30.797, 30.797, 30.897, 31.561, 31.616, 31.364,
        30.689, 30.015, 30.165, 29.856, 30.466, 30.209, 29.969,
    ];
    let (nx, start) = (2000, 238);
    let grid = Grid::profile(nx, 1.0, BoundaryKind::Periodic).unwrap();
    let lee = tan_deg(34.0);
    let last = start + crest.len() - 1;
    let profile = Array2::from_shape_fn(grid.shape(), |(_, i)| {
        if i < start {
            crest[0] * i as f64 / start as f64
        } else if i <= last {
            crest[i - start]
        } else {
            (crest[crest.len() - 1] - (i - last) as f64 * lee).max(0.0)
        }
    });
    let mut state = State::from_arrays(&grid, profile, Array2::zeros(grid.shape())).unwrap();
    let mut sep = Separation::new(&grid, SeparationParams::default()).unwrap();
    run(&mut sep, &mut state);
    let limit = tan_deg(14.0);
    let h = state.h.row(0).to_vec();
    assert!(!sep.bubbles().is_empty());
    for b in sep.bubbles() {
        let len = (b.reattachment - b.brink) as f64;
        let bound = dunefield::bubble::MAX_LENGTH_FACTOR * h[b.brink] / limit + 2.0;
        assert!(len <= bound, "bubble {b:?}: {len} m > {bound} m");
    }
    let top = crest.iter().copied().fold(0.0, f64::max);
    let highest = state.h_sep.iter().copied().fold(0.0, f64::max);
    assert!(
        highest <= top + 1.0,
        "envelope {highest} m over a crest of {top} m"
    );
    // The lee ends at 29.969 / tan 34° ≈ 44 m past the crest; the bed from 600 m to the windward
    // foot is far outside any streamline of a 30 m brink (≤ 3 · 30 / tan 14° ≈ 361 m).
    let inside = state.bubble.iter().filter(|&&b| b).count();
    assert!(inside < 400, "{inside} cells in bubbles");
    assert!(state.bubble.row(0).iter().skip(700).all(|&b| !b));
}

#[test]
fn shapes_and_values_are_checked_before_anything_is_written() {
    let grid = Grid::new(20, 3, 1.0, 1.0, BoundaryKind::Periodic, BoundaryKind::Open).unwrap();
    let mut sep = Separation::new(&grid, SeparationParams::default()).unwrap();
    let h = Array2::<f64>::zeros((3, 20));
    let mut out = Array2::<f64>::from_elem((3, 20), 7.0);
    let mut wrong = Array2::<f64>::zeros((3, 19));
    let mut mask = Array2::from_elem((3, 20), false);
    let mut wrong_mask = Array2::from_elem((2, 20), false);
    assert!(matches!(
        sep.envelope_into(&h, &mut wrong, &mut mask),
        Err(Error::ShapeMismatch { field: "h_sep", .. })
    ));
    assert!(matches!(
        sep.envelope_into(&h, &mut out, &mut wrong_mask),
        Err(Error::ShapeMismatch {
            field: "bubble",
            ..
        })
    ));
    let mut nan = h.clone();
    nan[[1, 4]] = f64::NAN;
    assert!(matches!(
        sep.envelope_into(&nan, &mut out, &mut mask),
        Err(Error::NonFinite {
            field: "h",
            j: 1,
            i: 4,
            ..
        })
    ));
    assert!(out.iter().all(|&v| v == 7.0));
}

/// The `Model` adapter gives the same numbers as the plain method and declares its fields.
/// One swaying dune on a 128 × 4 field, periodic in x, open in y, on 1 m of sand.
fn swaying_dune() -> (Grid, State) {
    let grid = Grid::new(128, 4, 1.0, 2.0, BoundaryKind::Periodic, BoundaryKind::Open).unwrap();
    let dunes = [Dune {
        crest_x: 40.0,
        height: 5.0,
        windward_slope: 0.12,
        crest_slope_fraction: 0.3,
        lee_angle_deg: 33.0,
        sway: 2.0,
    }];
    (grid, dune_field(&grid, 1.0, &dunes).unwrap())
}

#[test]
fn the_model_adapter_matches_envelope_into() {
    let (grid, mut by_hand) = swaying_dune();
    let mut by_model = by_hand.clone();
    let mut sep = Separation::new(&grid, SeparationParams::default()).unwrap();
    assert_eq!(run(&mut sep, &mut by_hand), 4);
    assert_eq!(sep.unattached(), 0);
    let mut model = Separation::new(&grid, SeparationParams::default()).unwrap();
    model.init(&by_model).unwrap();
    let info = model.step(&mut by_model, 3600.0).unwrap();
    assert_eq!(info.ledger.net(), 0.0);
    assert_eq!(by_model.h_sep, by_hand.h_sep);
    assert_eq!(by_model.bubble, by_hand.bubble);
    assert_eq!(model.reads(), &[Field::Surface, Field::Wind]);
    assert_eq!(model.writes(), &[Field::Envelope]);
    // A wind direction that is not finite is refused, the state unchanged.
    let mut turned = by_model.clone();
    turned.wind.direction = f64::NAN;
    let before = turned.clone();
    assert!(matches!(
        model.step(&mut turned, 3600.0),
        Err(Error::BadParameter {
            name: "wind.direction",
            ..
        })
    ));
    assert_eq!(turned.h_sep, before.h_sep);
    let other = State::flat(&Grid::profile(128, 1.0, BoundaryKind::Open).unwrap(), 1.0).unwrap();
    assert!(matches!(
        model.init(&other),
        Err(Error::GridMismatch { .. })
    ));
}

/// `envelope_into` works contiguous rows in place and the rows of strided views through
/// scratch: both give the same bits, for every mix of layouts, with and without the filter.
#[test]
fn strided_views_give_the_bits_of_contiguous_arrays() {
    use ndarray::ShapeBuilder;
    let (grid, state) = swaying_dune();
    let (ny, nx) = grid.shape();
    let column_major = |a: &Array2<f64>| Array2::from_shape_fn((ny, nx).f(), |(j, i)| a[[j, i]]);
    for filter in [BrinkFilter::Off, BrinkFilter::Gaussian { sigma: 1.5 }] {
        let params = SeparationParams {
            filter,
            ..Default::default()
        };
        let mut sep = Separation::new(&grid, params).unwrap();
        let (mut env, mut mask) = (state.h_sep.clone(), state.bubble.clone());
        let bubbles = sep.envelope_into(&state.h, &mut env, &mut mask).unwrap();
        assert!(bubbles >= ny, "one bubble per row at least: {bubbles}");
        assert!(mask.iter().any(|&b| b));
        let h_f = column_major(&state.h);
        assert!(
            h_f.row(0).as_slice().is_none(),
            "the rows of the copy are strided"
        );
        for (strided_h, strided_out) in [(true, false), (false, true), (true, true)] {
            let mut env_f = if strided_out {
                column_major(&state.h_sep)
            } else {
                state.h_sep.clone()
            };
            let mut mask_f = if strided_out {
                Array2::from_shape_fn((ny, nx).f(), |_| false)
            } else {
                Array2::from_elem((ny, nx), false)
            };
            let h_in = if strided_h { &h_f } else { &state.h };
            let n = sep.envelope_into(h_in, &mut env_f, &mut mask_f).unwrap();
            assert_eq!(n, bubbles);
            for j in 0..ny {
                for i in 0..nx {
                    assert_eq!(env_f[[j, i]].to_bits(), env[[j, i]].to_bits(), "({j}, {i})");
                    assert_eq!(mask_f[[j, i]], mask[[j, i]], "({j}, {i})");
                }
            }
        }
    }
}

/// Shifts a periodic profile by a fraction `delta` of a cell with the exact (spectral)
/// interpolation h(x − δ dx) = Σ ĥ(k) e^{ik(x − δ dx)}; the Nyquist mode keeps its real part.
fn spectral_shift(h: &[f64], delta: f64) -> Vec<f64> {
    use realfft::RealFftPlanner;
    let n = h.len();
    let mut planner = RealFftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(n);
    let inv = planner.plan_fft_inverse(n);
    let mut input = h.to_vec();
    let mut spec = fwd.make_output_vec();
    fwd.process(&mut input, &mut spec).unwrap();
    for (k, c) in spec.iter_mut().enumerate() {
        let phase = -2.0 * std::f64::consts::PI * k as f64 * delta / n as f64;
        *c *= num_complex::Complex::from_polar(1.0 / n as f64, phase);
    }
    spec[0].im = 0.0;
    if n.is_multiple_of(2) {
        spec[n / 2].im = 0.0;
    }
    let mut out = inv.make_output_vec();
    inv.process(&mut spec, &mut out).unwrap();
    out
}

/// A developed dune (smooth windward side, sharp brink, 34° slip face) translated by a fraction
/// of a cell keeps one bubble, and its brink moves by at most one cell — with and without the
/// brink filter, despite the Gibbs ringing the interpolation puts at the brink and foot.
#[test]
fn brink_detection_is_stable_under_subcell_translation() {
    let grid = Grid::profile(256, 1.0, BoundaryKind::Periodic).unwrap();
    let dune = Dune {
        crest_x: 120.0,
        height: 6.0,
        windward_slope: 0.09,
        crest_slope_fraction: 0.2,
        lee_angle_deg: 34.0,
        sway: 0.0,
    };
    let base = dune_field(&grid, 1.0, &[dune]).unwrap();
    let row: Vec<f64> = base.h.row(0).to_vec();
    for filter in [BrinkFilter::Off, BrinkFilter::Gaussian { sigma: 1.5 }] {
        let params = SeparationParams {
            filter,
            ..Default::default()
        };
        let mut sep = Separation::new(&grid, params).unwrap();
        let mut state = base.clone();
        state.h = Array2::from_shape_vec((1, 256), spectral_shift(&row, 0.0)).unwrap();
        assert_eq!(run(&mut sep, &mut state), 1, "{filter:?}");
        let b0 = sep.bubbles()[0].brink;
        for q in 1..16 {
            let delta = q as f64 / 16.0;
            let shifted = spectral_shift(&row, delta);
            state.h = Array2::from_shape_vec((1, 256), shifted).unwrap();
            assert_eq!(run(&mut sep, &mut state), 1, "{filter:?}, δ = {delta}");
            assert_eq!(sep.unattached(), 0);
            let b = sep.bubbles()[0].brink;
            assert!(b.abs_diff(b0) <= 1, "{filter:?}, δ = {delta}: {b0} → {b}");
        }
    }
}

fn any_grid() -> impl Strategy<Value = Grid> {
    (
        24usize..=160,
        prop_oneof![3 => Just(1usize), 1 => 2usize..=4],
        0.5f64..2.0,
        prop_oneof![Just(BoundaryKind::Periodic), Just(BoundaryKind::Open)],
    )
        .prop_map(|(nx, ny, dx, bx)| Grid::new(nx, ny, dx, 1.0, bx, BoundaryKind::Open).unwrap())
}

fn any_filter() -> impl Strategy<Value = BrinkFilter> {
    prop_oneof![
        Just(BrinkFilter::Off),
        (0.5f64..2.0).prop_map(|sigma| BrinkFilter::Gaussian { sigma })
    ]
}

/// Wrapped index of column `i + k` on a periodic axis, or `None` outside an open one.
fn col(nx: usize, periodic: bool, i: usize, k: isize) -> Option<usize> {
    let c = i as isize + k;
    if periodic {
        Some(c.rem_euclid(nx as isize) as usize)
    } else if (0..nx as isize).contains(&c) {
        Some(c as usize)
    } else {
        None
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// Invariants of the bubble rule on random dune fields, 1-D and 2-D, periodic and open:
    /// envelope ≥ h everywhere and = h outside bubbles; inside each bubble (including its two
    /// ends) the envelope never descends more steeply than tan 14°; and the envelope is C¹ at
    /// both ends of every bubble to grid accuracy — the slope just inside differs from the
    /// surface's slope just outside by no more than
    /// the one-sided difference error of the cubic, O(s'' dx), read from the envelope's own
    /// second differences (runs of one cell are not checked: no second difference inside).
    #[test]
    fn envelope_invariants((state, filter) in any_grid().prop_flat_map(|g| (dune_fields(g), any_filter()))) {
        let mut state = state;
        let grid = *state.grid();
        let (ny, nx) = grid.shape();
        let dx = grid.dx();
        let periodic = grid.x_boundary().is_periodic();
        let limit = tan_deg(14.0);
        let mut sep = Separation::new(&grid, SeparationParams { filter, ..Default::default() }).unwrap();
        run(&mut sep, &mut state);
        let (h, env, mask) = (&state.h, &state.h_sep, &state.bubble);
        for j in 0..ny {
            for i in 0..nx {
                prop_assert!(env[[j, i]] >= h[[j, i]]);
                if !mask[[j, i]] {
                    prop_assert_eq!(env[[j, i]], h[[j, i]]);
                }
            }
        }
        for b in sep.bubbles() {
            let j = b.row;
            for k in 0..b.cells() {
                let (Some(a), Some(c)) = (col(nx, periodic, b.brink, k as isize), col(nx, periodic, b.brink, k as isize + 1)) else { continue };
                let slope = (env[[j, c]] - env[[j, a]]) / dx;
                prop_assert!(slope >= -limit - 1e-9, "slope {} at {} in {:?}", slope, a, b);
            }
        }
        // C¹ at the ends of each run of bubble cells (filter off: the start slope is h's own).
        if filter != BrinkFilter::Off { return Ok(()); }
        for j in 0..ny {
            for a in 0..nx {
                let prev = col(nx, periodic, a, -1);
                let starts = mask[[j, a]] && prev.is_some_and(|p| !mask[[j, p]]);
                if !starts { continue; }
                let mut end = a;
                let mut len = 1;
                while len <= nx {
                    match col(nx, periodic, end, 1) {
                        Some(n) if mask[[j, n]] => { end = n; len += 1; }
                        _ => break,
                    }
                }
                let e = |k: isize| col(nx, periodic, a, k).map(|c| env[[j, c]]);
                let hh = |k: isize| col(nx, periodic, a, k).map_or(h[[j, if k < 0 { 0 } else { nx - 1 }]], |c| h[[j, c]]);
                // Second difference of the envelope at run cell k (all three points on the run or
                // its end cells), exactly s''(x_k) on a single cubic.
                let c2 = |k: isize| Some((e(k - 1)? - 2.0 * e(k)? + e(k + 1)?) / (dx * dx));
                if len < 2 { continue; }
                let len = len as isize;
                // Start: brink at a − 1, outside slope (h[a−1] − h[a−2]) / dx. Inside, on a cubic,
                // (s(x0 + dx) − s(x0))/dx − s'(x0) = s''(x0 + dx) dx/2 − s''' dx²/3 exactly, with
                // s''' = (c2(1) − c2(0))/dx: bounded by (|c2(0)| + |c2(1) − c2(0)|)·dx.
                let (Some(p0), Some(p1)) = (c2(0), c2(1)) else { continue };
                let outside = (hh(-1) - hh(-2)) / dx;
                let inside = (e(0).unwrap() - e(-1).unwrap()) / dx;
                prop_assert!((inside - outside).abs() <= (p0.abs() + (p1 - p0).abs()) * dx + 1e-9,
                    "start of run at [{}, {}]: inside {} outside {}", j, a, inside, outside);
                // End: reattachment at a + len, if inside the domain; outside slope is the
                // downwind one (zero beyond an open outlet).
                if let (Some(x1), Some(last), Some(q0), Some(q1)) = (e(len), e(len - 1), c2(len - 1), c2(len - 2)) {
                    let outside = if col(nx, periodic, a, len + 1).is_none() { 0.0 } else { (hh(len + 1) - hh(len)) / dx };
                    let inside = (x1 - last) / dx;
                    prop_assert!((inside - outside).abs() <= (q0.abs() + (q1 - q0).abs()) * dx + 1e-9,
                        "end of run at [{}, {}]: inside {} outside {}", j, a, inside, outside);
                }
            }
        }
    }

    /// Periodic wrap: shifting a periodic surface by m cells shifts envelope and mask by m cells
    /// (to 1e-12), including bubbles that cross the boundary; and every row of a 2-D field gives
    /// what the same row gives as a profile (slices are independent).
    #[test]
    fn shift_equivariance_and_independent_rows(
        state in (32usize..=128, 1usize..=3, 0.5f64..2.0)
            .prop_map(|(nx, ny, dx)| Grid::new(nx, ny, dx, 1.0, BoundaryKind::Periodic, BoundaryKind::Periodic).unwrap())
            .prop_flat_map(dune_fields),
        shift in 0usize..1000,
        filter in any_filter(),
    ) {
        let mut state = state;
        let grid = *state.grid();
        let (ny, nx) = grid.shape();
        let m = shift % nx;
        let params = SeparationParams { filter, ..Default::default() };
        let mut sep = Separation::new(&grid, params).unwrap();
        let n = run(&mut sep, &mut state);
        let mut moved = state.clone();
        moved.h = Array2::from_shape_fn(grid.shape(), |(j, i)| state.h[[j, (i + nx - m) % nx]]);
        prop_assert_eq!(run(&mut sep, &mut moved), n);
        for j in 0..ny {
            for i in 0..nx {
                let src = (i + nx - m) % nx;
                prop_assert!((moved.h_sep[[j, i]] - state.h_sep[[j, src]]).abs() <= 1e-12);
                prop_assert_eq!(moved.bubble[[j, i]], state.bubble[[j, src]]);
            }
        }
        let profile = Grid::profile(nx, grid.dx(), BoundaryKind::Periodic).unwrap();
        let mut one = Separation::new(&profile, params).unwrap();
        for j in 0..ny {
            let h = state.h.slice(ndarray::s![j..j + 1, ..]).to_owned();
            let mut row = State::from_arrays(&profile, h, Array2::zeros((1, nx))).unwrap();
            run(&mut one, &mut row);
            prop_assert_eq!(row.h_sep.row(0), state.h_sep.row(j));
            prop_assert_eq!(row.bubble.row(0), state.bubble.row(j));
        }
    }
}
