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
    let (t10, t) = (tan_deg(10.0), tan_deg(34.0));
    let mut h = Array2::from_shape_fn((1, nx), |(_, i)| {
        let x = i as f64;
        let z = if x <= 60.0 {
            x * t10
        } else {
            60.0 * t10 - (x - 60.0) * t
        };
        1.0 + z.max(0.0)
    });
    for i in 60..64 {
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
/// excess down, the next one up is, and so on: four parcels, each rolling over at most the
/// face (crest height / tan 34° ≈ 15.7 cells) plus the four layer cells before coming to rest.
/// In the synchronous rounds of the relaxation a parcel that lands on a cell which passes its
/// own parcel on in the same round finds a hole there and fills it by the plain rule (half
/// the excess), so a parcel may take up to two topples per cell: at most 2 · 4 · (face + 4).
/// Without rolling on (every receiver keeping what lands, the plain diffusing rule) the same
/// relaxation takes 904 topples in 134 rounds (measured); with it 97 in 23.
#[test]
fn a_thin_layer_on_a_slip_face_costs_one_cascade_per_parcel() {
    let grid = Grid::profile(120, 1.0, Open).unwrap();
    let mut h = dune_with_layer(120, 0.015);
    let volume = h.sum();
    let info = relax(&grid, &mut h);
    let face = (60.0 * tan_deg(10.0) / tan_deg(34.0)).ceil() as usize;
    assert!(info.topples > 0);
    assert!(
        info.topples <= 2 * 4 * (face + 4),
        "{} topples for a face of {face} cells",
        info.topples
    );
    // A parcel moves one cell per round; with the same allowance of two per cell, the rounds
    // follow the cells the last parcel (released from the fourth layer cell) crosses, not a
    // diffusion time (the plain rule: 134 rounds).
    assert!(
        info.iterations <= 2 * (4 + face + 4),
        "{} rounds for a face of {face} cells",
        info.iterations
    );
    assert!(info.max_slope <= tan_deg(34.0) + AvalancheParams::default().tolerance);
    assert!((h.sum() - volume).abs() <= 1e-12 * volume);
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
/// face in one go, as on a profile. Bound, as for the thin layer above: three parcels, each
/// rolling over at most the face plus four cells at up to two topples per cell,
/// 2 · 3 · (face + 4). Identical deposits take 66 topples (measured); before a topple that
/// stops at the level of its lower side neighbour dropped that side, the middle brink gave at
/// most its 0.114 m side drop per topple, and the relaxation took 1919 topples in 117 rounds
/// (550 for deposits of 0.34 / 0.226 m; measured).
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
