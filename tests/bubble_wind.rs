//! The separation bubble along an oblique wind: slip faces of straight ridges whose crests are
//! normal to a wind at 45° on a square lattice, where the slices along the wind pass through
//! cell centres (`dx / cos 45°` apart), so the envelope must equal, cell by cell and to
//! round-off, the row code's envelope of the same profile sampled along the wind. On a 64 × 48
//! grid the slices do not close on themselves after one domain length (they come back 16 rows
//! to the side), which exercises their continuation. Under a wind along +y the bubble is the
//! transposed bubble of the wind along +x.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, SQRT_2};

use dunefield::bubble::{Separation, SeparationParams};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{Model, State, Wind};
use ndarray::Array2;

mod common;
use common::periodic;

/// Writes the envelope and mask of `state`'s surface for its wind (the component's step on a
/// component made for the state's grid).
fn envelope(state: &mut State) {
    let grid = *state.grid();
    Separation::new(&grid, SeparationParams::default())
        .unwrap()
        .step(state, 1.0)
        .unwrap();
}

/// A dune ridge along the coordinate `s` (m) with period `lambda`: a 10° windward slope up to
/// `height`, a 34° slip face down, flat between.
fn ridge(s: f64, lambda: f64, height: f64) -> f64 {
    let s = s.rem_euclid(lambda);
    let up = height / 10f64.to_radians().tan();
    let down = height / 34f64.to_radians().tan();
    if s <= up {
        height * s / up
    } else if s <= up + down {
        height * (1.0 - (s - up) / down)
    } else {
        0.0
    }
}

/// Ridges normal to the wind at 45°, of period `period` cells in `x + y`, on an `nx × ny`
/// grid: the envelope against the row code on the profile of each slice.
fn ridges_at_45_degrees(nx: usize, ny: usize, period: usize, height: f64) {
    assert!(nx.is_multiple_of(period) && ny.is_multiple_of(period) && period.is_multiple_of(2));
    let g = periodic(nx, ny);
    let lambda = period as f64 / SQRT_2;
    // The cell (j, i) lies at s = (x + y)/√2 with x = i + 1/2, y = j + 1/2.
    let s_of = |phase: usize| phase as f64 / SQRT_2;
    let h = Array2::from_shape_fn(g.shape(), |(j, i)| ridge(s_of(i + j + 1), lambda, height));
    let mut state = State::from_arrays(&g, h, Array2::zeros(g.shape())).unwrap();
    state.wind = Wind {
        u_star: 0.4,
        direction: FRAC_PI_4,
    };
    let mut sep = Separation::new(&g, SeparationParams::default()).unwrap();
    sep.step(&mut state, 1.0).unwrap();
    assert!(!sep.bubbles().is_empty());
    // The reference: the slice through row k of the first column samples s = (2i + k + 1)/√2,
    // `period / 2` points √2 apart per ridge.
    let n1 = period / 2;
    let line = Grid::profile(n1, SQRT_2, BoundaryKind::Periodic).unwrap();
    let mut one = Separation::new(&line, SeparationParams::default()).unwrap();
    let reference: Vec<(Array2<f64>, Array2<bool>)> = (0..period)
        .map(|k| {
            let profile =
                Array2::from_shape_fn((1, n1), |(_, i)| ridge(s_of(2 * i + k + 1), lambda, height));
            let mut env = Array2::zeros((1, n1));
            let mut mask = Array2::from_elem((1, n1), false);
            one.envelope_into(&profile, &mut env, &mut mask).unwrap();
            assert_eq!(one.bubbles().len(), 1);
            (env, mask)
        })
        .collect();
    let mut inside = 0;
    for ((j, i), &v) in state.h_sep.indexed_iter() {
        // The cell lies on the slice through row k = j − i of the first column, at its point i.
        let k = (j + ny * nx - i) % ny % period;
        let (env, mask) = &reference[k];
        let want = env[[0, i % n1]];
        assert!(
            (v - want).abs() <= 1e-12 * height,
            "cell ({j}, {i}): {v} against the slice's {want}"
        );
        assert_eq!(state.bubble[[j, i]], mask[[0, i % n1]], "cell ({j}, {i})");
        inside += mask[[0, i % n1]] as usize;
    }
    assert!(inside > 0);
    // Outside every bubble the envelope is the surface itself.
    for ((j, i), &b) in state.bubble.indexed_iter() {
        if !b && state.h_sep[[j, i]] != state.h[[j, i]] {
            assert!(state.h_sep[[j, i]] - state.h[[j, i]] <= 1e-12 * height);
        }
    }
}

#[test]
fn slices_along_a_wind_at_45_degrees_match_the_row_code() {
    ridges_at_45_degrees(64, 64, 64, 4.0);
}

#[test]
fn slices_that_do_not_close_after_one_domain_length_are_continued() {
    ridges_at_45_degrees(64, 48, 16, 1.0);
}

#[test]
fn a_wind_along_y_gives_the_transposed_bubble() {
    let (nx, ny) = (60, 36);
    let g = periodic(nx, ny);
    let h = Array2::from_shape_fn(g.shape(), |(j, i)| {
        ridge(i as f64 + 0.5, 30.0, 3.0) * (1.0 + 0.2 * (j as f64 * 0.3).sin())
    });
    let mut a = State::from_arrays(&g, h.clone(), Array2::zeros(g.shape())).unwrap();
    a.wind = Wind::along_x(0.4).unwrap();
    envelope(&mut a);
    let t = periodic(ny, nx);
    let ht = h.t().as_standard_layout().to_owned();
    let mut b = State::from_arrays(&t, ht, Array2::zeros(t.shape())).unwrap();
    b.wind = Wind {
        u_star: 0.4,
        direction: FRAC_PI_2,
    };
    envelope(&mut b);
    assert!(a.bubble.iter().any(|&x| x));
    assert_eq!(b.h_sep.t(), a.h_sep);
    assert_eq!(b.bubble.t(), a.bubble);
}

/// A steep cone on flat ground, centred at `(x0, y0)` (cells).
fn cone(shape: (usize, usize), x0: f64, y0: f64) -> Array2<f64> {
    Array2::from_shape_fn(shape, |(j, i)| {
        (4.0 - 0.6 * (i as f64 - x0).hypot(j as f64 - y0)).max(0.0)
    })
}

/// On open axes the slices along an oblique wind start at the inlet (or beyond the upwind
/// lateral edge, held at the edge row there) and end at the outlet. A dune on flat ground
/// then has, cell by cell, the envelope and mask of the same dune on a periodic grid three
/// times as wide, where the slices pass the dune at the same points (the offsets times the
/// slices' sideways step are whole rows). The dunes sit where the slices through them enter
/// through the lateral edge, and a second dune near the far lateral edge is where a slice
/// wrapped around the open axis would see it; the 64 × 48 grid turns a wind near y by a
/// second component.
#[test]
fn a_dune_on_open_axes_has_the_bubble_of_the_dune_on_a_wider_periodic_grid() {
    let (o, p) = (BoundaryKind::Open, BoundaryKind::Periodic);
    // Slices a third of a row to the side per column: no cell lies halfway between two.
    let third = (1.0f64 / 3.0).atan().to_degrees();
    for (nx, ny, bx, by, deg, at) in [
        (64, 64, o, o, 45.0, (44.0, 18.0)),
        (64, 64, o, o, -third, (40.0, 50.0)),
        (64, 64, o, o, 180.0 - 45.0, (18.0, 40.0)),
        (64, 48, o, o, 90.0 - third, (20.0, 34.0)),
        (64, 48, o, o, -90.0 - third, (40.0, 12.0)),
        (64, 48, p, o, 45.0, (44.0, 30.0)),
        (48, 64, o, p, 90.0 + third, (30.0, 40.0)),
    ] {
        let grid = Grid::new(nx, ny, 1.0, 1.0, bx, by).unwrap();
        let wide = (192, 192);
        let (wnx, wny) = (
            if bx == p { nx } else { wide.0 },
            if by == p { ny } else { wide.1 },
        );
        let (ox, oy) = ((wnx - nx) / 2, (wny - ny) / 2);
        let (ox, oy) = (ox - ox % 12, oy - oy % 12);
        let reference = periodic(wnx, wny);
        let wind = Wind {
            u_star: 0.4,
            direction: deg.to_radians(),
        };
        // A second dune near the far lateral edge, which the slices entering through the near
        // one must not see (the field beyond an open edge is its edge row).
        let second = (10.0, ny as f64 - 10.0);
        let dunes = |shape, (dx, dy): (usize, usize)| {
            let (d, e) = (dx as f64, dy as f64);
            cone(shape, at.0 + d, at.1 + e) + cone(shape, second.0 + d, second.1 + e)
        };
        let mut a = State::flat(&grid, 0.0).unwrap();
        a.h.assign(&dunes((ny, nx), (0, 0)));
        let mut b = State::flat(&reference, 0.0).unwrap();
        b.h.assign(&dunes((wny, wnx), (ox, oy)));
        a.wind = wind;
        b.wind = wind;
        envelope(&mut a);
        envelope(&mut b);
        let label = format!("{nx}x{ny} {bx:?}/{by:?} {deg:.1}°");
        let cells = a.bubble.iter().filter(|&&x| x).count();
        assert!(cells > 10, "{label}: {cells} bubble cells");
        let mut worst = 0.0f64;
        for j in 0..ny {
            for i in 0..nx {
                let (jw, iw) = (j + oy, i + ox);
                assert_eq!(
                    a.bubble[[j, i]],
                    b.bubble[[jw, iw]],
                    "{label}: mask at ({j}, {i})"
                );
                worst = worst.max((a.h_sep[[j, i]] - b.h_sep[[jw, iw]]).abs());
            }
        }
        assert!(worst <= 1e-12, "{label}: {worst:.2e} m");
    }
}

/// Mean excess `mean(h_sep − h)` and area share of the bubbles of one ridge of period
/// `lambda` sampled every `ds` along the wind, averaged over ten offsets of the sampling.
fn profile_bubble(lambda: f64, height: f64, ds: f64) -> (f64, f64) {
    let m = (lambda / ds).round() as usize;
    let ds = lambda / m as f64;
    let line = Grid::profile(m, ds, BoundaryKind::Periodic).unwrap();
    let mut sep = Separation::new(&line, SeparationParams::default()).unwrap();
    let (mut excess, mut area) = (0.0, 0.0);
    for o in 0..10 {
        let profile = Array2::from_shape_fn((1, m), |(_, i)| {
            ridge((i as f64 + o as f64 / 10.0) * ds, lambda, height)
        });
        let (mut env, mut mask) = (Array2::zeros((1, m)), Array2::from_elem((1, m), false));
        sep.envelope_into(&profile, &mut env, &mut mask).unwrap();
        excess += (&env - &profile).sum() / m as f64 / 10.0;
        area += mask.iter().filter(|&&b| b).count() as f64 / m as f64 / 10.0;
    }
    (excess, area)
}

/// Ridges normal to a wind towards `atan(1/2)` (26.6°), whose slices pass between cell
/// centres (heights interpolated in y): the bubbles' mean excess height and area against the
/// row code's on the profile along the wind at the slices' spacing `dx / cos φ`. Measured:
/// −5.8 % and −2.1 % (the interpolation lowers the sharp crest a little); slices along x
/// would give −65 % and −34 %.
#[test]
fn slices_between_cell_centres_give_the_bubble_of_the_profile_along_the_wind() {
    let n = 128;
    let g = periodic(n, n);
    // Crests normal to (2, 1): ψ = 2π (2x + y) / n, periodic on the grid.
    let (height, lambda) = (3.0, n as f64 / 5f64.sqrt());
    let s_at = |x: f64, y: f64| (2.0 * x + y) / 5f64.sqrt();
    let h = Array2::from_shape_fn(g.shape(), |(j, i)| {
        ridge(s_at(i as f64 + 0.5, j as f64 + 0.5), lambda, height)
    });
    let mut state = State::from_arrays(&g, h, Array2::zeros(g.shape())).unwrap();
    let phi = 0.5f64.atan();
    state.wind = Wind {
        u_star: 0.4,
        direction: phi,
    };
    envelope(&mut state);
    let cells = (n * n) as f64;
    let excess = (&state.h_sep - &state.h).sum() / cells;
    let area = state.bubble.iter().filter(|&&b| b).count() as f64 / cells;
    let (want_excess, want_area) = profile_bubble(lambda, height, 1.0 / phi.cos());
    let (de, da) = (excess / want_excess - 1.0, area / want_area - 1.0);
    assert!(de.abs() < 0.1, "excess {excess} against {want_excess}");
    assert!(da.abs() < 0.05, "area {area} against {want_area}");
}
