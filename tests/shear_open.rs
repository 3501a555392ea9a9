//! Open axes of `shear::WengFourier`: padding and continuation (`docs/model.md`, "Shear stress").

use dunefield::shear::{ShearParams, WengFourier};
use dunefield::surface::{BoundaryKind::Open, BoundaryKind::Periodic, Grid};
use ndarray::Array2;

fn hill(grid: &Grid, x0: f64, y0: f64, height: f64, width: f64) -> Array2<f64> {
    Array2::from_shape_fn(grid.shape(), |(j, i)| {
        let x = grid.x(i) - x0;
        let y = if grid.ny() > 1 { grid.y(j) - y0 } else { 0.0 };
        height * (-(x * x + y * y) / (2.0 * width * width)).exp()
    })
}

fn tau(grid: &Grid, params: ShearParams, h: &Array2<f64>) -> (Array2<f64>, Array2<f64>) {
    let mut shear = WengFourier::new(grid, params).unwrap();
    let b = Array2::from_elem(grid.shape(), false);
    let mut tx = Array2::zeros(grid.shape());
    let mut ty = Array2::zeros(grid.shape());
    let u = 0.45;
    shear.shear_into(h, &b, u, &mut tx, &mut ty).unwrap();
    let tau0 = params.rho_air * u * u;
    (tx.mapv(|t| t / tau0), ty.mapv(|t| t / tau0))
}

fn max_diff_cols(a: &Array2<f64>, b: &Array2<f64>, cols: std::ops::Range<usize>) -> f64 {
    let mut m: f64 = 0.0;
    for j in 0..a.nrows() {
        for i in cols.clone() {
            m = m.max((a[[j, i]] - b[[j, i]]).abs());
        }
    }
    m
}

/// A dune-sized hill (2 m high, 8 m wide) 60 m before the outlet of a 400 m profile barely
/// changes the stress in the first 40 m: its true upwind far field there is ~2.5e-4 τ0
/// (∝ volume / distance²), and no image of it may wrap round to the inlet. The same hill in a
/// periodic box (no padding) changes the inlet by far more, which shows the test can fail.
#[test]
fn a_hill_near_the_outlet_does_not_reach_the_inlet() {
    for (kind, ny) in [(Open, 1usize), (Open, 48)] {
        let grid = Grid::new(400, ny, 1.0, 1.0, kind, kind).unwrap();
        let y0 = 0.5 * grid.length_y();
        let base = hill(&grid, 150.0, y0, 3.0, 10.0);
        let with = &base + &hill(&grid, 340.0, y0, 2.0, 8.0);
        let p = ShearParams::default();
        let (a, ay) = tau(&grid, p, &base);
        let (b, by) = tau(&grid, p, &with);
        let dx = max_diff_cols(&a, &b, 0..40);
        let dy = max_diff_cols(&ay, &by, 0..40);
        assert!(
            dx < 1e-3 && dy < 1e-3,
            "ny = {ny}: inlet changed by {dx:e}, {dy:e} τ0"
        );

        let periodic = Grid::new(400, ny, 1.0, 1.0, Periodic, Periodic).unwrap();
        let (a, _) = tau(&periodic, p, &base);
        let (b, _) = tau(&periodic, p, &with);
        let dp = max_diff_cols(&a, &b, 0..40);
        assert!(
            dp > 3e-3,
            "ny = {ny}: periodic inlet changed by only {dp:e}"
        );
    }
}

/// The continued surface does not depend on the pad length (the taper length is fixed by the
/// domain), so only the images one period away move: the stress over a profile with a hill
/// straddling the outlet and a ramp changes by less than the stated tolerance when the pad
/// grows from 2x to 3x, 4x and 8x. The 4 km case reaches the long-wave floor (λ > 5 km).
#[test]
fn the_stress_does_not_depend_on_the_padding_length() {
    for &(nx, dx, tol) in &[(400usize, 1.0, 2e-4), (1000, 4.0, 2e-5)] {
        let grid = Grid::profile(nx, dx, Open).unwrap();
        let l = grid.length_x();
        let h = &(&hill(&grid, 0.5 * l, 0.0, 3.0, 0.03 * l)
            + &hill(&grid, 0.95 * l, 0.0, 4.0, 0.02 * l))
            + &Array2::from_shape_fn(grid.shape(), |(_, i)| 0.001 * grid.x(i));
        let (a, _) = tau(&grid, ShearParams::default(), &h);
        for pad in [3.0, 4.0, 8.0] {
            let p = ShearParams {
                padding: pad,
                ..ShearParams::default()
            };
            let (b, _) = tau(&grid, p, &h);
            let d = max_diff_cols(&a, &b, 0..nx);
            assert!(d < tol, "L = {l} m, padding {pad}: changed by {d:e} τ0");
        }
    }
    // 2-D, both axes open.
    let grid = Grid::new(96, 64, 2.0, 2.0, Open, Open).unwrap();
    let h = &hill(&grid, 100.0, 60.0, 3.0, 12.0) + &hill(&grid, 185.0, 120.0, 2.0, 8.0);
    let (a, ay) = tau(&grid, ShearParams::default(), &h);
    for pad in [3.0, 4.0] {
        let p = ShearParams {
            padding: pad,
            ..ShearParams::default()
        };
        let (b, by) = tau(&grid, p, &h);
        let (d, e) = (max_diff_cols(&a, &b, 0..96), max_diff_cols(&ay, &by, 0..96));
        assert!(
            d < 1e-3 && e < 1e-3,
            "2-D padding {pad}: changed by {d:e}, {e:e} τ0"
        );
    }
}

#[test]
fn transform_lengths_are_padded_fast_lengths_only_on_open_axes() {
    let p = ShearParams::default();
    let s = WengFourier::new(&Grid::new(250, 37, 1.0, 1.0, Open, Periodic).unwrap(), p).unwrap();
    assert_eq!(s.transform_shape(), (37, 500));
    let s = WengFourier::new(&Grid::new(251, 37, 1.0, 1.0, Periodic, Open).unwrap(), p).unwrap();
    assert_eq!(s.transform_shape(), (80, 251)); // 74 → 80 = 2^4·5
    let s = WengFourier::new(&Grid::new(7, 1, 1.0, 1.0, Open, Open).unwrap(), p).unwrap();
    assert_eq!(s.transform_shape(), (1, 16)); // a profile is never padded laterally
}

/// What lies beyond an open edge is flat land at the edge's level, not a continuation of the
/// edge's slope. At the inlet: a profile that starts on the 34° lee of a 10 m dune whose crest is
/// just upwind of the domain (an influx inlet that has built a pile) must see, downwind of the
/// slip face, the stress of the same profile preceded by a plateau at the crest's height on a
/// longer domain. At the outlet: a profile that ends on the 10° windward side of a dune leaving
/// the domain, against the same profile followed by a plateau. Continuing the edge slope over
/// the long taper (an eighth of the domain) built a phantom hill, ≈ 0.27 · tan 34° · 500 m ≈ 90 m
/// high on this 4 km profile: the stress was off by 0.52 τ0 (inlet) and 0.29 τ0 (outlet); with
/// the slope continued over `SLOPE_TAPER_LENGTH` only, by 0.0012 τ0 and 0.0073 τ0.
#[test]
fn a_slope_at_an_edge_does_not_build_a_hill_beyond_it() {
    let (n, plateau) = (4000usize, 1000usize);
    let p = ShearParams::default();
    let grid = Grid::new(n, 1, 1.0, 1.0, Open, Open).unwrap();
    let long = Grid::new(n + plateau, 1, 1.0, 1.0, Open, Open).unwrap();
    let lee = 34f64.to_radians().tan();
    let stoss = 10f64.to_radians().tan();
    let inlet = |i: usize| (10.0 - lee * (i as f64 + 0.5)).max(0.0);
    let outlet = |i: usize| (10.0 - stoss * ((n - i) as f64 - 0.5)).max(0.0);
    // Inlet: compare 50–400 m (downwind of the slip face's foot at 15 m).
    let (a, _) = tau(&grid, p, &Array2::from_shape_fn((1, n), |(_, i)| inlet(i)));
    let hl = Array2::from_shape_fn((1, n + plateau), |(_, i)| {
        if i < plateau {
            10.0
        } else {
            inlet(i - plateau)
        }
    });
    let (b, _) = tau(&long, p, &hl);
    let worst_in = (50..400)
        .map(|i| (a[[0, i]] - b[[0, i + plateau]]).abs())
        .fold(0.0, f64::max);
    // Outlet: compare from 400 m to 20 m before it (the last cells see the kink of the
    // reference, where its slope meets the plateau).
    let (a, _) = tau(&grid, p, &Array2::from_shape_fn((1, n), |(_, i)| outlet(i)));
    let hl = Array2::from_shape_fn(
        (1, n + plateau),
        |(_, i)| {
            if i < n { outlet(i) } else { 10.0 }
        },
    );
    let (b, _) = tau(&long, p, &hl);
    let worst_out = (n - 400..n - 20)
        .map(|i| (a[[0, i]] - b[[0, i]]).abs())
        .fold(0.0, f64::max);
    assert!(
        worst_in < 0.01 && worst_out < 0.02,
        "stress off by {worst_in:.4} τ0 (inlet), {worst_out:.4} τ0 (outlet)"
    );
}
