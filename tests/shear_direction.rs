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
fn a_turned_wind_on_an_open_grid_is_refused() {
    let grid = Grid::new(N, 8, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Periodic).unwrap();
    let mut shear = WengFourier::new(&grid, ShearParams::default()).unwrap();
    let h = Array2::zeros((8, N));
    let bubble = Array2::from_elem((8, N), false);
    let (mut tx, mut ty) = (Array2::zeros((8, N)), Array2::zeros((8, N)));
    let wind = Wind {
        u_star: 0.4,
        direction: 0.2,
    };
    let err = shear
        .shear_towards(&h, &bubble, wind, &mut tx, &mut ty)
        .unwrap_err();
    assert!(
        matches!(err, Error::BadParameter { name: "wind.direction", value, .. } if value == 0.2),
        "{err}"
    );
    let bad = Wind {
        u_star: 0.4,
        direction: f64::NAN,
    };
    assert!(
        shear
            .shear_towards(&h, &bubble, bad, &mut tx, &mut ty)
            .is_err()
    );
}
