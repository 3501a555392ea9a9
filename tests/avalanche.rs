//! `avalanche::Bouchaud` (`docs/model.md`, "Avalanches"): the relaxed surface obeys the slope
//! limit, keeps its volume to round-off, never cuts the non-erodible ground, wraps across periodic
//! edges and never crosses open ones; a stable surface is returned bit-identical.
//!
//! Slopes here are evaluated by `slope`, an independent implementation of the measure
//! documented in `src/avalanche.rs`: `|∇h| = sqrt((Dx/dx)² + (Dy/dy)²)` with
//! `Dx = max(0, h − h_W, h − h_E)`, `Dy = max(0, h − h_S, h − h_N)`, periodic neighbours
//! wrapping and open-edge ghosts equal to the cell itself.

use dunefield::avalanche::{AvalancheParams, Bouchaud};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::{grids, surfaces};
use dunefield::{Error, Model, State};
use ndarray::{Array2, s};
use proptest::prelude::*;

use BoundaryKind::{Open, Periodic};

/// The default slope tolerance of the relaxation (pinned by the first test).
const TOLERANCE: f64 = 1e-3;

#[test]
fn the_bounds_below_use_the_default_tolerance() {
    assert_eq!(AvalancheParams::default().tolerance, TOLERANCE);
}

fn tan_deg(a: f64) -> f64 {
    a.to_radians().tan()
}

/// The documented slope measure at `(j, i)`, written out independently of the crate.
fn slope(grid: &Grid, h: &Array2<f64>, j: usize, i: usize) -> f64 {
    let (ny, nx) = (grid.ny() as isize, grid.nx() as isize);
    let c = h[[j, i]];
    let at = |jj: isize, ii: isize| -> f64 {
        let inside_x = (0..nx).contains(&ii);
        let inside_y = (0..ny).contains(&jj);
        if (!inside_x && !grid.x_boundary().is_periodic())
            || (!inside_y && !grid.y_boundary().is_periodic())
        {
            return c; // zero-gradient ghost
        }
        h[[jj.rem_euclid(ny) as usize, ii.rem_euclid(nx) as usize]]
    };
    let (j, i) = (j as isize, i as isize);
    let dxd = (c - at(j, i - 1)).max(c - at(j, i + 1)).max(0.0) / grid.dx();
    let dyd = (c - at(j - 1, i)).max(c - at(j + 1, i)).max(0.0) / grid.dy();
    (dxd * dxd + dyd * dyd).sqrt()
}

/// Largest measured slope over the cells that hold sand.
fn max_sand_slope(grid: &Grid, h: &Array2<f64>, ground: &Array2<f64>) -> f64 {
    let mut m = 0.0f64;
    for ((j, i), &v) in h.indexed_iter() {
        if v > ground[[j, i]] {
            m = m.max(slope(grid, h, j, i));
        }
    }
    m
}

fn sand(h: &Array2<f64>, ground: &Array2<f64>) -> f64 {
    h.iter().zip(ground.iter()).map(|(a, b)| a - b).sum()
}

/// Random surfaces, plus a few tall sand columns (up to 20 m) on some of them.
fn rough_states() -> impl Strategy<Value = State> {
    grids().prop_flat_map(|g| {
        let n = g.cells();
        (
            surfaces(g),
            proptest::collection::vec((0..n, 0.0f64..20.0), 0..4),
        )
            .prop_map(move |(mut st, cols)| {
                for (k, add) in cols {
                    st.h[[k / g.nx(), k % g.nx()]] += add;
                }
                st
            })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(384))]

    /// After relaxation every cell holding sand has |∇h| ≤ tan θ + tolerance, the volume is
    /// unchanged to 1e-12 relative, h ≥ ground, the reported max slope is the measured one,
    /// and relaxing again changes nothing (a stable surface is a fixed point, bit for bit).
    #[test]
    fn relaxed_surfaces_obey_the_limit_and_keep_their_volume(
        state in rough_states(),
        theta in 25.0f64..40.0,
    ) {
        let grid = *state.grid();
        let params = AvalancheParams { repose_angle_deg: theta, relaxed_angle_deg: theta, ..Default::default() };
        let (mut h, ground) = (state.h.clone(), state.ground.clone());
        let before = sand(&h, &ground);
        let mut av = Bouchaud::new(&grid, params).unwrap();
        let info = av.relax(&mut h, &ground).unwrap();
        let limit = tan_deg(theta) + params.tolerance;
        let measured = max_sand_slope(&grid, &h, &ground);
        prop_assert!(measured <= limit * (1.0 + 1e-12), "slope {measured} > {limit}");
        prop_assert!((info.max_slope - measured).abs() <= 1e-12 * measured.max(1.0));
        let scale = h.iter().map(|v| v.abs()).sum::<f64>().max(1.0);
        prop_assert!((sand(&h, &ground) - before).abs() <= 1e-12 * scale,
            "volume {} -> {}", before, sand(&h, &ground));
        prop_assert!(h.iter().zip(ground.iter()).all(|(a, b)| a >= b));
        let again = h.clone();
        let info2 = av.relax(&mut h, &ground).unwrap();
        prop_assert_eq!(&h, &again);
        prop_assert_eq!((info2.iterations, info2.topples, info2.cells_changed), (0, 0, 0));
    }

    /// With a relaxed angle below the angle of repose (hysteresis) the same invariants hold.
    #[test]
    fn hysteresis_keeps_the_invariants(state in rough_states()) {
        let grid = *state.grid();
        let params = AvalancheParams { relaxed_angle_deg: 32.0, ..Default::default() };
        let (mut h, ground) = (state.h.clone(), state.ground.clone());
        let before = sand(&h, &ground);
        Bouchaud::new(&grid, params).unwrap().relax(&mut h, &ground).unwrap();
        prop_assert!(max_sand_slope(&grid, &h, &ground) <= (tan_deg(34.0) + params.tolerance) * (1.0 + 1e-12));
        let scale = h.iter().map(|v| v.abs()).sum::<f64>().max(1.0);
        prop_assert!((sand(&h, &ground) - before).abs() <= 1e-12 * scale);
        prop_assert!(h.iter().zip(ground.iter()).all(|(a, b)| a >= b));
    }
}

/// Volume (in m of height summed over cells) of the steepest pile of peak `peak` whose height
/// drops by `step` per cell of distance `dist(k)`: Σ max(0, peak − step·dist).
fn pile_volume(peak: f64, step: f64, dists: &[f64]) -> f64 {
    dists.iter().map(|d| (peak - step * d).max(0.0)).sum()
}

/// Inverts `pile_volume` by bisection: the peak of the steepest pile holding `volume`.
fn steepest_peak(volume: f64, step: f64, dists: &[f64]) -> f64 {
    let (mut lo, mut hi) = (0.0, volume + 1.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if pile_volume(mid, step, dists) > volume {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

/// A 20 m column on a bare floor relaxes to a pile with flanks at the angle of repose.
///
/// Derivation: with every drop between neighbours at most `s' = (tan θ + tol) dx`, the heights
/// around the peak `H` satisfy `h_k ≥ H − |k| s'`, so `V ≥ Σ max(0, H − |k| s')`: the peak is at
/// most that of the steepest pile of volume V. If in addition every drop on the flanks above
/// the foot is exactly `s = tan θ dx`, the pile differs from the steepest pile of peak H only
/// in its two foot cells (each within `[0, s]`), so `V − 2s ≤ Σ max(0, H − |k| s)` and H is at
/// least the steepest peak of volume `V − 2s`. (Continuum: `H = sqrt(V tan θ)` = 3.673 m.)
#[test]
fn a_column_collapses_into_a_pile_at_the_angle_of_repose() {
    for bx in [Open, Periodic] {
        let grid = Grid::profile(201, 1.0, bx).unwrap();
        let ground = Array2::zeros(grid.shape());
        let mut h = Array2::zeros(grid.shape());
        h[[0, 100]] = 20.0;
        let params = AvalancheParams::default();
        let mut av = Bouchaud::new(&grid, params).unwrap();
        let info = av.relax(&mut h, &ground).unwrap();
        assert!(info.iterations > 0 && info.topples > 0);
        assert!((h.sum() - 20.0).abs() <= 1e-12 * 20.0, "volume {}", h.sum());
        let t = tan_deg(34.0);
        let dists: Vec<f64> = (0..201).map(|k: i32| (k - 100).abs() as f64).collect();
        let peak = h.iter().cloned().fold(0.0, f64::max);
        let upper = steepest_peak(20.0, t + params.tolerance, &dists);
        let lower = steepest_peak(20.0 - 2.0 * t, t, &dists);
        assert!(
            peak <= upper + 1e-9 && peak >= lower - 1e-9,
            "{bx:?}: peak {peak} outside [{lower}, {upper}]"
        );
        // The flanks sit at the angle: every drop between two cells both above one step s.
        let row = h.row(0);
        let mut flank = 0;
        for i in 0..200 {
            let (a, b) = (row[i], row[i + 1]);
            if a.min(b) > t {
                let d = (a - b).abs();
                assert!(
                    (d - t).abs() <= 2.0 * params.tolerance || d <= 1e-9,
                    "{bx:?}: drop {d} between cells {i} and {} (tan θ = {t})",
                    i + 1
                );
                flank += 1;
            }
        }
        assert!(flank >= 4, "{bx:?}: only {flank} flank faces");
    }
}

/// A 2-D column (10 m on one cell, dx = dy = 1 m) relaxes below the limit with its volume.
/// Bound: the measure limits every x- and y-drop to `s' = tan θ + tol`, so `h ≥ H − s'·(|Δi| +
/// |Δj|)` and the peak is at most that of the steepest square pyramid of volume V.
#[test]
fn a_column_in_2d_collapses_into_a_bounded_pile() {
    let grid = Grid::new(41, 41, 1.0, 1.0, Open, Periodic).unwrap();
    let ground = Array2::zeros(grid.shape());
    let mut h = Array2::zeros(grid.shape());
    h[[20, 20]] = 10.0;
    let params = AvalancheParams::default();
    let info = Bouchaud::new(&grid, params)
        .unwrap()
        .relax(&mut h, &ground)
        .unwrap();
    assert!((h.sum() - 10.0).abs() <= 1e-12 * 10.0);
    assert!(max_sand_slope(&grid, &h, &ground) <= tan_deg(34.0) + params.tolerance);
    assert!(info.max_slope <= tan_deg(34.0) + params.tolerance);
    let mut dists = Vec::new();
    for j in 0..41i32 {
        for i in 0..41i32 {
            dists.push(((j - 20).abs() + (i - 20).abs()) as f64);
        }
    }
    let peak = h.iter().cloned().fold(0.0, f64::max);
    let upper = steepest_peak(10.0, tan_deg(34.0) + params.tolerance, &dists);
    assert!(peak <= upper + 1e-9, "peak {peak} > {upper}");
    // The sand spread in both directions (the pile is not a ridge along x only): two cells out
    // along each axis (a cone of 10 m³ at 34° has radius (3V/(π tan θ))^(1/3) = 2.4 m).
    assert!(h[[18, 20]] > 0.0 && h[[20, 18]] > 0.0);
    // And it is exactly mirror-symmetric about both axes through the column (the relaxation
    // does not depend on the order in which the cells are visited).
    for j in 0..41 {
        for i in 0..41 {
            assert_eq!(h[[j, i]], h[[40 - j, i]], "y mirror at ({j}, {i})");
            assert_eq!(h[[j, i]], h[[j, 40 - i]], "x mirror at ({j}, {i})");
        }
    }
}

/// A straight slip face at 50°, 3 m high, uniform in y: the relaxed surface is uniform in y
/// bit for bit, on periodic and open y (the moves of a round are planned from one iterate and
/// applied together, with the same arithmetic in every row; the earlier index-ordered toppling
/// left such a face non-uniform by 1.4e-4 m). On a periodic y axis the relaxation also
/// commutes with a shift by one row of a surface that is not uniform in y.
#[test]
fn the_relaxation_does_not_depend_on_the_order_of_the_rows() {
    let face = |i: usize| 1.0 + (3.0 - (i as f64 - 20.0) * tan_deg(50.0)).clamp(0.0, 3.0);
    for by in [Periodic, Open] {
        let grid = Grid::new(48, 9, 1.0, 1.0, Open, by).unwrap();
        let ground = Array2::zeros(grid.shape());
        let mut h = Array2::from_shape_fn(grid.shape(), |(_, i)| face(i));
        let info = Bouchaud::new(&grid, AvalancheParams::default())
            .unwrap()
            .relax(&mut h, &ground)
            .unwrap();
        assert!(info.topples > 0);
        assert!(info.max_slope <= tan_deg(34.0) + TOLERANCE);
        for j in 1..grid.ny() {
            assert_eq!(h.row(j), h.row(0), "{by:?}: row {j}");
        }
    }
    // Shift by one row: a face whose foot sways with y, relaxed, then shifted, equals the
    // shifted face relaxed.
    let grid = Grid::new(48, 9, 1.0, 1.0, Open, Periodic).unwrap();
    let ground = Array2::zeros(grid.shape());
    let sway = |j: usize, i: usize| {
        let x0 = 20.0 + 2.0 * (2.0 * std::f64::consts::PI * j as f64 / 9.0).sin();
        1.0 + (3.0 - (i as f64 - x0) * tan_deg(50.0)).clamp(0.0, 3.0)
    };
    let mut av = Bouchaud::new(&grid, AvalancheParams::default()).unwrap();
    let mut a = Array2::from_shape_fn(grid.shape(), |(j, i)| sway(j, i));
    let mut b = Array2::from_shape_fn(grid.shape(), |(j, i)| sway((j + 1) % 9, i));
    let info = av.relax(&mut a, &ground).unwrap();
    av.relax(&mut b, &ground).unwrap();
    assert!(info.topples > 0);
    for j in 0..9 {
        assert_eq!(b.row(j), a.row((j + 1) % 9), "row {j}");
    }
}

/// A surface symmetric about the centre line (rows `j` and `ny − 1 − j` equal), with tall
/// columns at mirror positions, relaxes to a surface symmetric bit for bit, on periodic and
/// open y: the sums of a cell's moves pair its S with its N neighbour, so mirror images give
/// mirror images.
#[test]
fn a_mirror_symmetric_surface_relaxes_to_a_mirror_symmetric_one() {
    for by in [Periodic, Open] {
        let grid = Grid::new(30, 10, 1.0, 0.8, Open, by).unwrap();
        let (ny, nx) = grid.shape();
        let ground = Array2::from_shape_fn((ny, nx), |(_, i)| 0.05 * i as f64);
        let bump = |j: usize, i: usize| {
            let y = j.min(ny - 1 - j) as f64;
            0.3 + 0.2 * (0.7 * i as f64 + 1.3 * y).sin().abs() + 0.05 * i as f64
        };
        let mut h = Array2::from_shape_fn((ny, nx), |(j, i)| bump(j, i));
        for (j, i, add) in [(1, 7, 6.0), (3, 15, 4.0), (4, 22, 2.5)] {
            h[[j, i]] += add;
            h[[ny - 1 - j, i]] += add;
        }
        let info = Bouchaud::new(&grid, AvalancheParams::default())
            .unwrap()
            .relax(&mut h, &ground)
            .unwrap();
        assert!(info.topples > 0);
        assert!(max_sand_slope(&grid, &h, &ground) <= tan_deg(34.0) + TOLERANCE);
        for j in 0..ny {
            assert_eq!(h.row(j), h.row(ny - 1 - j), "{by:?}: row {j}");
        }
    }
}

/// A profile: a 10° stoss slope up to a crest at x = 60 m, then a slip face at `face_deg`
/// down to a sand floor 1 m deep over ground at 0.
fn dune(face_deg: f64) -> (Grid, Array2<f64>, Array2<f64>) {
    let grid = Grid::profile(200, 1.0, Open).unwrap();
    let crest = 60.0 * tan_deg(10.0);
    let mut h = Array2::zeros(grid.shape());
    for i in 0..200 {
        let x = i as f64;
        let top = if x <= 60.0 {
            x * tan_deg(10.0)
        } else {
            crest - (x - 60.0) * tan_deg(face_deg)
        };
        h[[0, i]] = 1.0 + top.max(0.0);
    }
    (grid, h, Array2::zeros((1, 200)))
}

/// A slip face at 40° relaxes to the angle of repose: afterwards no drop exceeds
/// tan 34° + tol, and the steepest drop is at the angle (within the tolerance), not below.
#[test]
fn a_slip_face_steeper_than_the_angle_relaxes_to_it() {
    let (grid, mut h, ground) = dune(40.0);
    let before = h.sum();
    let params = AvalancheParams::default();
    let info = Bouchaud::new(&grid, params)
        .unwrap()
        .relax(&mut h, &ground)
        .unwrap();
    assert!(info.topples > 0);
    let t = tan_deg(34.0);
    let steepest = max_sand_slope(&grid, &h, &ground);
    assert!(steepest <= t + params.tolerance, "{steepest}");
    assert!(steepest >= t - 2.0 * params.tolerance, "{steepest}");
    assert!((h.sum() - before).abs() <= 1e-12 * before);
    // Most of the face now sits at the angle.
    let at_angle = (60..120)
        .filter(|&i| ((h[[0, i]] - h[[0, i + 1]]) - t).abs() <= 2.0 * params.tolerance)
        .count();
    assert!(at_angle >= 10, "{at_angle} faces at the angle");
}

/// A slip face at 33° is stable: nothing moves, bit for bit.
#[test]
fn a_slip_face_at_33_degrees_does_not_move() {
    let (grid, mut h, ground) = dune(33.0);
    let before = h.clone();
    let info = Bouchaud::new(&grid, AvalancheParams::default())
        .unwrap()
        .relax(&mut h, &ground)
        .unwrap();
    assert_eq!(h, before);
    assert_eq!(
        (info.iterations, info.topples, info.cells_changed),
        (0, 0, 0)
    );
    // Its largest slope is the face's, tan 33° (measured on exact plane differences).
    assert!((info.max_slope - tan_deg(33.0)).abs() < 1e-12);
}

/// The measure is exact for a plane at any orientation: a plane at 33° whose fall line runs at
/// 45° to the grid is stable (bit-identical), and one at 36° is not, although each of its
/// per-axis slopes, tan 36°/√2 = 0.51, is far below tan 34° = 0.67.
#[test]
fn diagonal_planes_are_measured_by_their_true_slope() {
    let grid = Grid::new(30, 30, 1.0, 1.0, Open, Open).unwrap();
    let ground = Array2::zeros(grid.shape());
    let plane = |deg: f64| {
        let g = tan_deg(deg) / 2f64.sqrt();
        Array2::from_shape_fn(grid.shape(), |(j, i)| 1.0 + g * (58.0 - (i + j) as f64))
    };
    let mut av = Bouchaud::new(&grid, AvalancheParams::default()).unwrap();
    let mut h = plane(33.0);
    let before = h.clone();
    let info = av.relax(&mut h, &ground).unwrap();
    assert_eq!(h, before);
    assert!((info.max_slope - tan_deg(33.0)).abs() < 1e-12);
    let mut h = plane(36.0);
    let volume = h.sum();
    let info = av.relax(&mut h, &ground).unwrap();
    assert!(info.topples > 0);
    assert!(max_sand_slope(&grid, &h, &ground) <= tan_deg(34.0) + TOLERANCE);
    assert!((h.sum() - volume).abs() <= 1e-12 * volume);
}

/// Sand runs down the steepest descent, not along the grid. A plane at exactly 34° whose fall
/// line makes an angle α with x (drops `tan 34° · cos α` per cell in x and `tan 34° · sin α`
/// in y: every plane cell is at the angle, so sand landing on it rolls on) ends in a flat
/// floor; 0.5 m dropped on one cell near its top slides down and comes to rest at the foot.
/// The deposit's centroid, seen from the source, must lie on the fall line through it: at α
/// within 1° for α = 10°, 20°, 30°, 40° and −30° (towards −y), on square cells (measured:
/// within 0.1°) and on cells half as long in y (within 0.5°). Routing every topple to the
/// steeper axis alone (fewer, cheaper topples) leaves it at 0° for α = 10° and 2.5° for
/// α = 30°; a split 20 % off the face fluxes (`fx^0.8`), at 7.8° for α = 10°.
#[test]
fn sand_runs_down_the_fall_line() {
    let t = tan_deg(34.0);
    // Square cells, and cells half as long in y (the split weighs each axis' drop by the
    // length of its faces, so the fall line is followed in metres, not in cells).
    for (ny, dy) in [(96usize, 1.0f64), (192, 0.5)] {
        let nx = 96;
        let grid = Grid::new(nx, ny, 1.0, dy, Open, Open).unwrap();
        let ground = Array2::zeros(grid.shape());
        for alpha in [10.0f64, 20.0, 30.0, 40.0, -30.0] {
            let (c, s) = (alpha.to_radians().cos(), alpha.to_radians().sin());
            // The source near the top corner the fall line leaves from (8 m from both edges).
            let edge = (8.0 / dy) as usize;
            let (js, is) = (if alpha >= 0.0 { edge } else { ny - 1 - edge }, 8);
            let (ys, xs) = (js as f64 * dy, is as f64);
            let plane = Array2::from_shape_fn(grid.shape(), |(j, i)| {
                let along = i as f64 * c + (j as f64 * dy - ys) * s;
                (22.0 - t * along).max(2.0)
            });
            let mut h = plane.clone();
            h[[js, is]] += 0.5;
            let info = Bouchaud::new(&grid, AvalancheParams::default())
                .unwrap()
                .relax(&mut h, &ground)
                .unwrap();
            assert!(info.topples > 0);
            assert!(max_sand_slope(&grid, &h, &ground) <= t + TOLERANCE);
            let (mut v, mut vx, mut vy) = (0.0, 0.0, 0.0);
            for ((j, i), &z) in h.indexed_iter() {
                let d = z - plane[[j, i]];
                if d > 0.0 && (j, i) != (js, is) {
                    v += d;
                    vx += d * (i as f64 - xs);
                    vy += d * (j as f64 * dy - ys);
                }
            }
            // Nearly all of the parcel travelled (what stays on the source is its share of
            // the tolerance band), and far enough to measure a direction.
            assert!(
                v > 0.45 && v <= 0.5 + 1e-12,
                "dy {dy} alpha {alpha}: deposit {v}"
            );
            let (cx, cy) = (vx / v, vy / v);
            assert!(
                cx.hypot(cy) > 10.0,
                "dy {dy} alpha {alpha}: centroid ({cx}, {cy})"
            );
            let angle = cy.atan2(cx).to_degrees();
            assert!(
                (angle - alpha).abs() <= 1.0,
                "dy {dy} alpha {alpha}: the sand came to rest at {angle}° from the source"
            );
        }
    }
}

/// A column on the left edge spreads across a periodic edge onto the last cells, and never
/// across an open one (there the last cells stay bare and no volume is lost).
#[test]
fn periodic_edges_wrap_and_open_edges_hold_the_sand() {
    for bx in [Periodic, Open] {
        let grid = Grid::new(50, 3, 1.0, 1.0, bx, Open).unwrap();
        let ground = Array2::zeros(grid.shape());
        let mut h = Array2::zeros(grid.shape());
        h.column_mut(0).fill(8.0);
        Bouchaud::new(&grid, AvalancheParams::default())
            .unwrap()
            .relax(&mut h, &ground)
            .unwrap();
        assert!((h.sum() - 24.0).abs() <= 1e-12 * 24.0);
        let last = h.column(49).sum();
        match bx {
            Periodic => assert!(last > 0.5, "no sand wrapped: {last}"),
            Open => assert_eq!(last, 0.0),
        }
    }
}

/// Only erodible sand moves: sand on a 60° rock cliff slides off it, but the rock is never cut,
/// and the bare cliff (steeper than the angle) does not count in the reported slope.
#[test]
fn the_non_erodible_ground_is_never_cut() {
    let grid = Grid::profile(60, 1.0, Open).unwrap();
    let ground = Array2::from_shape_fn(grid.shape(), |(_, i)| {
        (20.0 - i as f64).clamp(0.0, 10.0) * tan_deg(60.0)
    });
    let mut h = ground.clone() + 0.3;
    let before = sand(&h, &ground);
    let info = Bouchaud::new(&grid, AvalancheParams::default())
        .unwrap()
        .relax(&mut h, &ground)
        .unwrap();
    assert!(h.iter().zip(ground.iter()).all(|(a, b)| a >= b));
    assert!((sand(&h, &ground) - before).abs() <= 1e-12 * before);
    // Every cliff cell left steeper than the angle lost all its sand; the pile at the foot
    // (about sqrt(18 m² · tan 34°) = 3.5 m high) buries only the lowest ones.
    let limit = tan_deg(34.0) + TOLERANCE;
    let mut bare = 0;
    for i in 11..20 {
        if slope(&grid, &h, 0, i) > limit {
            assert_eq!(h[[0, i]], ground[[0, i]], "cell {i} kept sand");
            bare += 1;
        }
    }
    assert!(bare >= 5, "only {bare} bare cliff cells");
    assert!(info.max_slope <= tan_deg(34.0) + TOLERANCE);
    assert!(max_sand_slope(&grid, &h, &ground) <= tan_deg(34.0) + TOLERANCE);
}

/// An iteration budget that is too small gives `NotConverged` and leaves `h` untouched.
#[test]
fn too_few_iterations_is_an_error_and_changes_nothing() {
    let grid = Grid::profile(100, 1.0, Open).unwrap();
    let ground = Array2::zeros(grid.shape());
    let mut h = Array2::zeros(grid.shape());
    h[[0, 50]] = 20.0;
    let before = h.clone();
    let params = AvalancheParams {
        max_iterations: 3,
        ..Default::default()
    };
    let mut av = Bouchaud::new(&grid, params).unwrap();
    let err = av.relax(&mut h, &ground).unwrap_err();
    assert!(
        matches!(
            err,
            Error::NotConverged {
                component: "avalanche",
                iterations: 3,
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(h, before);
    // The component is reusable afterwards.
    let mut av = Bouchaud::new(&grid, AvalancheParams::default()).unwrap();
    assert!(av.relax(&mut h, &ground).is_ok());
}

/// Bad input is refused before anything moves.
#[test]
fn bad_input_is_refused() {
    let grid = Grid::profile(10, 1.0, Open).unwrap();
    let mut av = Bouchaud::new(&grid, AvalancheParams::default()).unwrap();
    let ground = Array2::zeros((1, 10));
    let mut wrong = Array2::zeros((1, 9));
    assert!(matches!(
        av.relax(&mut wrong, &ground),
        Err(Error::ShapeMismatch { field: "h", .. })
    ));
    let mut h = Array2::zeros((1, 10));
    h[[0, 3]] = f64::NAN;
    assert!(matches!(
        av.relax(&mut h, &ground),
        Err(Error::NonFinite {
            field: "h",
            i: 3,
            ..
        })
    ));
    let mut h = Array2::from_elem((1, 10), -1.0);
    assert!(matches!(
        av.relax(&mut h, &ground),
        Err(Error::SandBelowGround { i: 0, .. })
    ));
    for bad in [
        AvalancheParams {
            repose_angle_deg: 90.0,
            ..Default::default()
        },
        AvalancheParams {
            repose_angle_deg: 0.0,
            ..Default::default()
        },
        AvalancheParams {
            repose_angle_deg: f64::NAN,
            ..Default::default()
        },
        AvalancheParams {
            relaxed_angle_deg: 35.0,
            ..Default::default()
        },
        AvalancheParams {
            tolerance: 0.0,
            ..Default::default()
        },
        AvalancheParams {
            max_iterations: 0,
            ..Default::default()
        },
    ] {
        assert!(matches!(
            Bouchaud::new(&grid, bad),
            Err(Error::BadParameter { .. })
        ));
    }
}

/// A view that is not in standard layout gives the same numbers as an owned array.
#[test]
fn views_and_arrays_give_the_same_result() {
    let grid = Grid::new(12, 5, 1.0, 2.0, Periodic, Periodic).unwrap();
    let ground = Array2::zeros(grid.shape());
    let mut h = Array2::zeros(grid.shape());
    h[[2, 6]] = 9.0;
    let mut wide = Array2::zeros((5, 20));
    wide.slice_mut(s![.., 3..15]).assign(&h);
    let mut av = Bouchaud::new(&grid, AvalancheParams::default()).unwrap();
    av.relax(&mut h, &ground).unwrap();
    let mut view = wide.slice_mut(s![.., 3..15]);
    av.relax(&mut view, &ground).unwrap();
    assert_eq!(wide.slice(s![.., 3..15]), h);
    assert_eq!(wide.slice(s![.., 0..3]).sum(), 0.0);
}

/// As a `Model`: the step relaxes `state.h`, reports iterations and the slope, and its ledger
/// is zero (no sand crosses any edge).
#[test]
fn the_model_adapter_reports_the_relaxation() {
    let grid = Grid::profile(80, 1.0, Open).unwrap();
    let mut state = State::flat(&grid, 0.5)
        .unwrap()
        .with_hill(40.0, 0.0, 6.0, 1.5)
        .unwrap();
    let volume = state.sand_volume();
    let mut av = Bouchaud::new(&grid, AvalancheParams::default()).unwrap();
    av.init(&state).unwrap();
    assert_eq!(av.name(), "avalanche");
    let info = av.step(&mut state, 3600.0).unwrap();
    assert!(info.iterations > 0);
    assert_eq!(info.ledger.net(), 0.0);
    assert!((state.sand_volume() - volume).abs() <= 1e-12 * volume);
    let measured = max_sand_slope(&grid, &state.h, &state.ground);
    assert!((info.max_slope - measured).abs() <= 1e-12);
    assert!(measured <= tan_deg(34.0) + TOLERANCE);
    let other = Grid::profile(81, 1.0, Open).unwrap();
    assert!(matches!(
        av.step(&mut State::flat(&other, 0.5).unwrap(), 1.0),
        Err(Error::GridMismatch { .. })
    ));
}
