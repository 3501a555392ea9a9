//! The shear stress turns with the wind (`WengFourier::shear_towards`): on square periodic
//! grids a wind along +y gives the transposed stress of the wind along +x on the transposed
//! surface, a wind along −x the mirrored one, winds at +θ and −θ mirror images; a single
//! Fourier mode under an oblique wind gets the kernel of the wind's frame, turned back into x
//! and y (evaluated here from `shear::kernel`); along +x it is `shear_into` bit for bit.

use std::f64::consts::{FRAC_PI_2, PI};

use dunefield::shear::{ShearParams, WengFourier, kernel};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{Error, Wind};
use ndarray::Array2;

mod common;
use common::periodic;

const N: usize = 48;
const TAU0: f64 = 1.225 * 0.4 * 0.4;

/// A smooth surface of a few oblique modes with no symmetry.
fn surface() -> Array2<f64> {
    Array2::from_shape_fn((N, N), |(j, i)| {
        let (x, y) = (
            2.0 * PI * i as f64 / N as f64,
            2.0 * PI * j as f64 / N as f64,
        );
        0.4 * (x + 0.3).cos()
            + 0.3 * (2.0 * x - y + 1.1).sin()
            + 0.2 * (x + 3.0 * y).cos()
            + 0.15 * (3.0 * y - 0.7).sin()
    })
}

/// `(τx, τy)` of `h` under the wind towards `direction` (u* = 0.4 m/s, no bubble).
fn stress(shear: &mut WengFourier, h: &Array2<f64>, direction: f64) -> (Array2<f64>, Array2<f64>) {
    let bubble = Array2::from_elem(h.dim(), false);
    let (mut tx, mut ty) = (Array2::zeros(h.dim()), Array2::zeros(h.dim()));
    let wind = Wind {
        u_star: 0.4,
        direction,
    };
    shear
        .shear_towards(h, &bubble, wind, &mut tx, &mut ty)
        .unwrap();
    (tx, ty)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * TAU0
}

#[test]
fn a_wind_along_y_is_the_transposed_wind_along_x() {
    let mut shear = WengFourier::new(&periodic(N, N), ShearParams::default()).unwrap();
    let h = surface();
    let (tx, ty) = stress(&mut shear, &h, FRAC_PI_2);
    let (sx, sy) = stress(&mut shear, &h.t().to_owned(), 0.0);
    let mut moved = 0.0f64;
    for j in 0..N {
        for i in 0..N {
            assert!(close(ty[[j, i]], sx[[i, j]]), "τy at ({j}, {i})");
            assert!(close(tx[[j, i]], sy[[i, j]]), "τx at ({j}, {i})");
            moved = moved.max((ty[[j, i]] - TAU0).abs());
        }
    }
    assert!(
        moved > 0.1 * TAU0,
        "the surface perturbs the stress: {moved}"
    );
}

#[test]
fn a_wind_along_minus_x_is_the_mirrored_wind_along_x() {
    let mut shear = WengFourier::new(&periodic(N, N), ShearParams::default()).unwrap();
    let h = surface();
    let mirrored = Array2::from_shape_fn((N, N), |(j, i)| h[[j, N - 1 - i]]);
    let (tx, ty) = stress(&mut shear, &h, PI);
    let (sx, sy) = stress(&mut shear, &mirrored, 0.0);
    for j in 0..N {
        for i in 0..N {
            assert!(close(tx[[j, i]], -sx[[j, N - 1 - i]]), "τx at ({j}, {i})");
            assert!(close(ty[[j, i]], sy[[j, N - 1 - i]]), "τy at ({j}, {i})");
        }
    }
}

#[test]
fn winds_at_plus_and_minus_theta_give_mirror_images() {
    let mut shear = WengFourier::new(&periodic(N, N), ShearParams::default()).unwrap();
    let h = surface();
    let mirrored = Array2::from_shape_fn((N, N), |(j, i)| h[[N - 1 - j, i]]);
    for theta in [0.35, 1.0, 2.5] {
        let (tx, ty) = stress(&mut shear, &h, -theta);
        let (sx, sy) = stress(&mut shear, &mirrored, theta);
        for j in 0..N {
            for i in 0..N {
                assert!(
                    close(tx[[j, i]], sx[[N - 1 - j, i]]),
                    "θ {theta}: τx at ({j}, {i})"
                );
                assert!(
                    close(ty[[j, i]], -sy[[N - 1 - j, i]]),
                    "θ {theta}: τy at ({j}, {i})"
                );
            }
        }
    }
}

/// `h = a cos(k·x)`: the stress is `τ0 (ŵ + Re(T e^{ik·x}) a)` with `T` the kernel at
/// `(k·ŵ, k·ŵ⊥)` turned back into x and y.
#[test]
fn a_single_mode_under_an_oblique_wind_gets_the_turned_kernel() {
    let params = ShearParams::default();
    let mut shear = WengFourier::new(&periodic(N, N), params).unwrap();
    let (a, mx, my) = (0.05, 3.0, 2.0);
    let (kx, ky) = (2.0 * PI * mx / N as f64, 2.0 * PI * my / N as f64);
    let h = Array2::from_shape_fn((N, N), |(j, i)| a * (kx * i as f64 + ky * j as f64).cos());
    for theta in [0.3, -1.2, 2.0] {
        let (s, c) = f64::sin_cos(theta);
        let (t_along, t_across) = kernel(c * kx + s * ky, c * ky - s * kx, &params).unwrap();
        let t_x = t_along * c - t_across * s;
        let t_y = t_along * s + t_across * c;
        let (tx, ty) = stress(&mut shear, &h, theta);
        for j in 0..N {
            for i in 0..N {
                let e = num_complex::Complex64::from_polar(1.0, kx * i as f64 + ky * j as f64);
                let want_x = TAU0 * (c + a * (t_x * e).re);
                let want_y = TAU0 * (s + a * (t_y * e).re);
                assert!(close(tx[[j, i]], want_x), "θ {theta}: τx at ({j}, {i})");
                assert!(close(ty[[j, i]], want_y), "θ {theta}: τy at ({j}, {i})");
            }
        }
    }
}

#[test]
fn along_x_it_is_shear_into_bit_for_bit_after_any_turn() {
    let grid = periodic(N, N);
    let h = surface();
    let bubble = Array2::from_elem(h.dim(), false);
    let mut plain = WengFourier::new(&grid, ShearParams::default()).unwrap();
    let (mut px, mut py) = (Array2::zeros(h.dim()), Array2::zeros(h.dim()));
    plain
        .shear_into(&h, &bubble, 0.4, &mut px, &mut py)
        .unwrap();
    let mut turning = WengFourier::new(&grid, ShearParams::default()).unwrap();
    let _ = stress(&mut turning, &h, 0.7);
    let (tx, ty) = stress(&mut turning, &h, 0.0);
    let bits = |a: &Array2<f64>| a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert!(bits(&tx) == bits(&px) && bits(&ty) == bits(&py));
    // And back to the turned wind: the same bits as the first time.
    let first = stress(
        &mut WengFourier::new(&grid, ShearParams::default()).unwrap(),
        &h,
        0.7,
    );
    let again = stress(&mut turning, &h, 0.7);
    assert!(bits(&first.0) == bits(&again.0) && bits(&first.1) == bits(&again.1));
}

#[test]
fn a_wind_direction_that_is_not_finite_is_refused() {
    let grid = Grid::new(N, 8, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Periodic).unwrap();
    let mut shear = WengFourier::new(&grid, ShearParams::default()).unwrap();
    let h = Array2::zeros((8, N));
    let bubble = Array2::from_elem((8, N), false);
    let (mut tx, mut ty) = (Array2::zeros((8, N)), Array2::zeros((8, N)));
    for direction in [f64::NAN, f64::INFINITY] {
        let bad = Wind {
            u_star: 0.4,
            direction,
        };
        let err = shear
            .shear_towards(&h, &bubble, bad, &mut tx, &mut ty)
            .unwrap_err();
        assert!(
            matches!(
                err,
                Error::BadParameter {
                    name: "wind.direction",
                    ..
                }
            ),
            "{err}"
        );
    }
}

// Open axes under a turned wind.

const DEG: f64 = PI / 180.0;

/// The largest `|a − b|` over two pairs of fields.
fn largest_difference(a: &(Array2<f64>, Array2<f64>), b: &(Array2<f64>, Array2<f64>)) -> f64 {
    a.0.iter()
        .zip(&b.0)
        .chain(a.1.iter().zip(&b.1))
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f64::max)
}

/// A tilted plane acts on no wind: on open grids the stress is τ0 ŵ for every direction.
#[test]
fn a_tilted_plane_on_open_axes_is_neutral_for_every_wind() {
    let (o, p) = (BoundaryKind::Open, BoundaryKind::Periodic);
    for (bx, by) in [(o, o), (o, p), (p, o)] {
        let grid = Grid::new(40, 24, 1.0, 2.0, bx, by).unwrap();
        let mut shear = WengFourier::new(&grid, ShearParams::default()).unwrap();
        // Tilted only along the open axes (a periodic axis has no mean slope).
        let (sx, sy) = (
            if bx == o { 0.03 } else { 0.0 },
            if by == o { -0.02 } else { 0.0 },
        );
        let h = Array2::from_shape_fn((24, 40), |(j, i)| 5.0 + sx * i as f64 + sy * 2.0 * j as f64);
        for deg in [0.0, 30.0, 100.0, 180.0, 200.0, -70.0] {
            let (tx, ty) = stress(&mut shear, &h, deg * DEG);
            let (s, c) = (deg * DEG).sin_cos();
            for (&x, &y) in tx.iter().zip(&ty) {
                assert!(
                    close(x, TAU0 * c) && close(y, TAU0 * s),
                    "{bx:?}/{by:?} {deg}°: ({x}, {y}) against {:?}",
                    (TAU0 * c, TAU0 * s)
                );
            }
        }
    }
}

/// A field that does not depend on x continues x-independent into the pad of an open x axis
/// (and one that does not depend on y into that of an open y axis), so under any wind it gets
/// the stress it gets on the periodic grid: the ridges run on past the edges.
#[test]
fn ridges_run_on_past_open_edges_under_any_wind() {
    let (o, p) = (BoundaryKind::Open, BoundaryKind::Periodic);
    let (nx, ny) = (40, 32);
    let along_x = Array2::from_shape_fn((ny, nx), |(j, _)| {
        let y = 2.0 * PI * j as f64 / ny as f64;
        0.5 * (y + 0.4).cos() + 0.2 * (2.0 * y).sin()
    });
    let along_y = Array2::from_shape_fn((ny, nx), |(_, i)| {
        let x = 2.0 * PI * i as f64 / nx as f64;
        0.5 * (x - 0.3).sin() + 0.25 * (3.0 * x).cos()
    });
    let mut reference = WengFourier::new(&periodic(nx, ny), ShearParams::default()).unwrap();
    for (open, h) in [((o, p), &along_x), ((p, o), &along_y)] {
        let grid = Grid::new(nx, ny, 1.0, 1.0, open.0, open.1).unwrap();
        let mut shear = WengFourier::new(&grid, ShearParams::default()).unwrap();
        for deg in [30.0, 90.0, 135.0, -60.0] {
            let got = stress(&mut shear, h, deg * DEG);
            let want = stress(&mut reference, h, deg * DEG);
            let d = largest_difference(&got, &want);
            assert!(d <= 1e-12 * TAU0, "{open:?} {deg}°: {:.2e} τ0", d / TAU0);
            // The ridge acts on the wind (not removed with the rows' lines).
            let speed_up = got
                .0
                .iter()
                .zip(&got.1)
                .map(|(x, y)| x.hypot(*y))
                .fold(0.0, f64::max);
            let (s, c) = (deg * DEG).sin_cos();
            let across = if open.0 == o { s } else { c };
            if across.abs() > 0.1 {
                assert!(speed_up > 1.05 * TAU0, "{open:?} {deg}°: {speed_up}");
            }
        }
    }
}

/// A wind along −x on an open x axis gives the mirror image of the wind along +x over the
/// mirrored surface (the continuation is the same at both ends).
#[test]
fn a_wind_along_minus_x_on_an_open_axis_is_the_mirrored_wind_along_x() {
    let grid = Grid::new(N, 16, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Open).unwrap();
    let mut shear = WengFourier::new(&grid, ShearParams::default()).unwrap();
    let h = Array2::from_shape_fn((16, N), |(j, i)| {
        let (x, y) = (i as f64, j as f64);
        0.02 * x + 2.0 * (-((x - 30.0).powi(2) + (y - 6.0).powi(2)) / 40.0).exp()
    });
    let mirrored = Array2::from_shape_fn((16, N), |(j, i)| h[[j, N - 1 - i]]);
    let (tx, ty) = stress(&mut shear, &h, PI);
    let (mx, my) = stress(&mut shear, &mirrored, 0.0);
    let mut moved = 0.0f64;
    for j in 0..16 {
        for i in 0..N {
            let (a, b) = (
                (tx[[j, i]], ty[[j, i]]),
                (-mx[[j, N - 1 - i]], my[[j, N - 1 - i]]),
            );
            moved = moved.max((a.0 - b.0).abs()).max((a.1 - b.1).abs());
        }
    }
    assert!(moved <= 1e-12 * TAU0, "{:.2e} τ0", moved / TAU0);
}

/// Four hills and hollows in the middle of an open grid (no row or column has a mean, so the
/// continuation into the pads is flat) under an oblique wind get the stress of the same
/// pattern on a periodic grid four times as wide: the turned kernel on the padded transform,
/// with the domain's images only further away.
#[test]
fn a_pattern_on_an_open_grid_under_an_oblique_wind_matches_a_wide_periodic_grid() {
    let (n, wide) = (96, 384);
    let pattern = |n: usize| {
        let (a, b) = ((n / 2 - 10) as f64, (n / 2 + 10) as f64);
        let bump = |i: usize, j: usize, x0: f64, y0: f64| {
            let r2 = (i as f64 - x0).powi(2) + (j as f64 - y0).powi(2);
            (-r2 / (2.0 * 25.0)).exp()
        };
        Array2::from_shape_fn((n, n), |(j, i)| {
            bump(i, j, a, a) - bump(i, j, b, a) - bump(i, j, a, b) + bump(i, j, b, b)
        })
    };
    let open = Grid::new(n, n, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Open).unwrap();
    let mut shear = WengFourier::new(&open, ShearParams::default()).unwrap();
    let mut reference = WengFourier::new(&periodic(wide, wide), ShearParams::default()).unwrap();
    let (h, h_wide) = (pattern(n), pattern(wide));
    let off = (wide - n) / 2;
    for deg in [30.0, 120.0, -45.0, 0.0] {
        let (tx, ty) = stress(&mut shear, &h, deg * DEG);
        let (wx, wy) = stress(&mut reference, &h_wide, deg * DEG);
        let (mut worst, mut peak) = (0.0f64, 0.0f64);
        let (s, c) = (deg * DEG).sin_cos();
        for j in 0..n {
            for i in 0..n {
                let (a, b) = (
                    (tx[[j, i]], ty[[j, i]]),
                    (wx[[j + off, i + off]], wy[[j + off, i + off]]),
                );
                worst = worst.max((a.0 - b.0).abs()).max((a.1 - b.1).abs());
                peak = peak.max((b.0 - TAU0 * c).abs()).max((b.1 - TAU0 * s).abs());
            }
        }
        eprintln!(
            "{deg}°: largest difference {:.2e} τ0, perturbation {:.3} τ0",
            worst / TAU0,
            peak / TAU0
        );
        assert!(peak > 0.1 * TAU0, "{deg}°: the pattern acts ({peak})");
        assert!(
            worst < 2e-4 * peak,
            "{deg}°: {worst} against a perturbation of {peak}"
        );
    }
}
