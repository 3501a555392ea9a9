//! `avalanche::Bouchaud`: the work of a relaxation follows the sand. A thin layer on the top of
//! a slip face already at the angle of repose (the situation after every surface update) is
//! carried down the face in one cascade per released parcel instead of diffusing down it, as
//! is a brink deposit standing above slightly lower deposits in the neighbouring rows; and a
//! surface made of identical rows relaxes row by row exactly as the profile does (no spurious
//! sideways flow from the order in which the cells are visited).

use dunefield::avalanche::{AvalancheParams, Bouchaud, RelaxInfo};
use dunefield::surface::{BoundaryKind, Grid};
use ndarray::Array2;

use BoundaryKind::{Open, Periodic};

fn tan_deg(a: f64) -> f64 {
    a.to_radians().tan()
}

/// A profile of `nx` cells: a 10° stoss slope up to a brink at x = 60 m, a slip face at exactly
/// 34° down to a 1 m sand floor; then `layer` m on the brink and the three cells below it.
fn dune_with_layer(nx: usize, layer: f64) -> Array2<f64> {
    dune_with_brink(nx, 60, layer)
}

/// [`dune_with_layer`] with the brink at x = `brink` m (a face of `brink · tan 10° / tan 34°`
/// cells).
fn dune_with_brink(nx: usize, brink: usize, layer: f64) -> Array2<f64> {
    let (t10, t) = (tan_deg(10.0), tan_deg(34.0));
    let top = brink as f64;
    let mut h = Array2::from_shape_fn((1, nx), |(_, i)| {
        let x = i as f64;
        let z = if x <= top {
            x * t10
        } else {
            top * t10 - (x - top) * t
        };
        1.0 + z.max(0.0)
    });
    for i in brink..brink + 4 {
        h[[0, i]] += layer;
    }
    h
}

fn relax(grid: &Grid, h: &mut Array2<f64>) -> RelaxInfo {
    let ground = Array2::zeros(grid.shape());
    Bouchaud::new(grid, AvalancheParams::default())
        .unwrap()
        .relax(h, &ground)
        .unwrap()
}

/// Cost bound: the layer makes only the lowest layer cell over-steep; once it has passed its
/// excess down, the next one up is, and so on: four parcels. Each parcel rolls down the face
/// in the round it is released (every face cell keeps its room, the rise to the angle, and
/// passes the rest on), so the cost does not depend on the length of the face: the same
/// topples and rounds for faces of 8 to 63 cells and layers of 0.5 to 5 cm, at most two
/// topples and two rounds per parcel (its release, and its rest at the foot). Measured: 8
/// topples in 5 rounds for every face and layer below. (Without rolling on, every receiver
/// keeping what lands, the 16-cell face took 904 topples in 134 rounds; with sand rolling on
/// one cell per round, 64 topples in 16 rounds.) The passed sand reaches the lower half of
/// the face.
#[test]
fn a_thin_layer_on_a_slip_face_costs_one_cascade_per_parcel() {
    let t = tan_deg(34.0);
    let mut first = None;
    for brink in [30, 60, 120, 240] {
        let nx = brink + 80;
        let grid = Grid::profile(nx, 1.0, Open).unwrap();
        let face = (brink as f64 * tan_deg(10.0) / t).ceil() as usize;
        for layer in [0.005, 0.015, 0.05] {
            let case = format!("face {face}, layer {layer}");
            let mut h = dune_with_brink(nx, brink, layer);
            let before = h.clone();
            let volume = h.sum();
            let info = relax(&grid, &mut h);
            assert!(info.topples > 0, "{case}");
            let cost = (info.topples, info.iterations);
            assert!(cost.0 <= 2 * 4 && cost.1 <= 2 * 4, "{case}: {info:?}");
            assert_eq!(cost, *first.get_or_insert(cost), "{case}: {info:?}");
            assert!(
                info.max_slope <= t + AvalancheParams::default().tolerance,
                "{case}"
            );
            assert!((h.sum() - volume).abs() <= 1e-12 * volume, "{case}");
            let lower: f64 = (brink + face / 2..nx)
                .map(|i| h[[0, i]] - before[[0, i]])
                .sum();
            assert!(
                lower > 0.0,
                "{case}: nothing reached the lower half of the face"
            );
        }
    }
}

/// Identical rows on a periodic y axis have no y drop anywhere, so the relaxed surface must
/// be the relaxed profile in every row, with `ny` times its topples: every row keeps its own
/// volume and its heights match the profile's, both to 1e-6 m — the accuracy of the local
/// Newton solves (stopped at 1/4 of the slope tolerance), far below the 4 × 1.5 cm of sand
/// that moves and the tolerance band of 1e-3 m per cell. Before the x/y split was taken from
/// the drops a topple leaves, the order of the visits sent sand sideways here (a 2-D field of
/// identical rows took ≈ 17× the topples of its rows as profiles). Since every move of a round
/// is planned from the same iterate and applied together, the rows are also bit-identical to
/// one another.
#[test]
fn identical_rows_relax_like_the_profile() {
    let nx = 120;
    let profile = Grid::profile(nx, 1.0, Open).unwrap();
    let mut h1 = dune_with_layer(nx, 0.015);
    let info1 = relax(&profile, &mut h1);
    for ny in [2, 5] {
        let grid = Grid::new(nx, ny, 1.0, 1.0, Open, Periodic).unwrap();
        let row = dune_with_layer(nx, 0.015);
        let mut h = Array2::from_shape_fn((ny, nx), |(_, i)| row[[0, i]]);
        let info = relax(&grid, &mut h);
        // Every row is planned and updated with the same arithmetic: bit-identical rows.
        for j in 1..ny {
            assert_eq!(h.row(j), h.row(0), "ny {ny}: row {j}");
        }
        for j in 0..ny {
            let row_volume: f64 = h.row(j).sum();
            assert!(
                (row_volume - h1.sum()).abs() <= 1e-6,
                "ny {ny}: row {j} holds {row_volume}, the profile {}",
                h1.sum()
            );
            for i in 0..nx {
                assert!(
                    (h[[j, i]] - h1[[0, i]]).abs() <= 1e-6,
                    "ny {ny}: row {j} cell {i}: {} vs {}",
                    h[[j, i]],
                    h1[[0, i]]
                );
            }
        }
        assert_eq!(info.topples, ny * info1.topples, "ny {ny}");
    }
}

/// A step's deposit on the first cell of a slip face in three rows (periodic in y), the middle
/// row's 0.114 m higher than its neighbours' (0.6 m against 0.486 m above the angle; the
/// lateral difference of neighbouring brinks on a dune field): each row's excess runs down its
/// face in one go, as on a profile. Bound: three parcels, each crossing at most the face plus
/// four cells at up to two topples per cell, 2 · 3 · (face + 4) (the bound of a parcel that
/// rolls one cell per round; with the rolling on of a whole face in one round the two cases
/// take 28 and 7 topples, measured). Before a topple that stops at the level of its lower side
/// neighbour dropped that side, the middle brink gave at most its 0.114 m side drop per topple,
/// and the relaxation took 1919 topples in 117 rounds (550 for deposits of 0.34 / 0.226 m;
/// measured).
#[test]
fn a_brink_deposit_above_its_neighbour_rows_runs_down_in_one_go() {
    let nx = 120;
    let grid = Grid::new(nx, 3, 1.0, 1.0, Open, Periodic).unwrap();
    let t = tan_deg(34.0);
    let profile = dune_with_layer(nx, 0.0);
    let face = (60.0 * tan_deg(10.0) / t).ceil() as usize;
    for (middle, sides) in [(0.6, 0.486), (0.34, 0.226)] {
        let mut h = Array2::from_shape_fn((3, nx), |(_, i)| profile[[0, i]]);
        h[[1, 61]] += middle;
        h[[0, 61]] += sides;
        h[[2, 61]] += sides;
        let volume = h.sum();
        let info = relax(&grid, &mut h);
        assert!(info.topples > 0);
        assert!(
            info.topples <= 2 * 3 * (face + 4),
            "{middle}/{sides}: {} topples for three parcels over a face of {face} cells",
            info.topples
        );
        assert!(info.max_slope <= t + AvalancheParams::default().tolerance);
        assert!((h.sum() - volume).abs() <= 1e-12 * volume);
        // Rows 0 and 2 are mirror images about row 1: they end identical.
        assert_eq!(h.row(0), h.row(2), "{middle}/{sides}");
    }
}
