//! The surface update keeps the sand ledger exact: for random surfaces and random face fluxes,
//! on every combination of boundary kinds, the sand volume changes by exactly the volume that
//! crossed the open edges, |ΔV − (V_in − V_out)| ≤ 1e-12 · V_total, and h never drops below the
//! non-erodible ground.

use dunefield::surface::{BoundaryKind, Exner, Grid, RHO_SAND};
use dunefield::testing::{assert_ledger_exact, surface_with_fluxes};
use proptest::prelude::*;

fn grids_with(bx: BoundaryKind, by: BoundaryKind) -> impl Strategy<Value = Grid> {
    (1usize..=24, 1usize..=8, 0.5f64..4.0, 0.5f64..4.0)
        .prop_map(move |(nx, ny, dx, dy)| Grid::new(nx, ny, dx, dy, bx, by).unwrap())
}

fn ledger_is_exact(grid: Grid) -> impl Strategy<Value = (dunefield::State, f64)> {
    (surface_with_fluxes(grid), 1.0f64..1.0e6)
}

macro_rules! ledger_case {
    ($name:ident, $bx:expr, $by:expr) => {
        proptest! {
            #![proptest_config(ProptestConfig::with_cases(256))]
            #[test]
            fn $name((state, dt) in grids_with($bx, $by).prop_flat_map(ledger_is_exact)) {
                let mut state = state;
                let mut exner = Exner::new(state.grid(), RHO_SAND).unwrap();
                assert_ledger_exact(&mut exner, &mut state, dt)?;
                // The applied fluxes are finite and the two copies of a periodic face agree.
                let (ny, nx) = state.grid().shape();
                if state.grid().x_boundary().is_periodic() {
                    for j in 0..ny {
                        prop_assert_eq!(state.qx[[j, 0]], state.qx[[j, nx]]);
                    }
                }
                if state.grid().y_boundary().is_periodic() {
                    for i in 0..nx {
                        prop_assert_eq!(state.qy[[0, i]], state.qy[[ny, i]]);
                    }
                }
            }
        }
    };
}

ledger_case!(
    periodic_x_periodic_y,
    BoundaryKind::Periodic,
    BoundaryKind::Periodic
);
ledger_case!(
    periodic_x_open_y,
    BoundaryKind::Periodic,
    BoundaryKind::Open
);
ledger_case!(
    open_x_periodic_y,
    BoundaryKind::Open,
    BoundaryKind::Periodic
);
ledger_case!(open_x_open_y, BoundaryKind::Open, BoundaryKind::Open);

proptest! {
    /// A periodic box exchanges nothing with the outside: the ledger is empty and the volume
    /// is unchanged.
    #[test]
    fn periodic_box_conserves_volume(state in grids_with(BoundaryKind::Periodic, BoundaryKind::Periodic).prop_flat_map(surface_with_fluxes)) {
        let mut state = state;
        let mut exner = Exner::new(state.grid(), RHO_SAND).unwrap();
        let info = assert_ledger_exact(&mut exner, &mut state, 3600.0)?;
        prop_assert_eq!(info.ledger.volume_in, 0.0);
        prop_assert_eq!(info.ledger.volume_out, 0.0);
    }
}

/// The case proptest found in CI: no sand at all, a circulating flux in a periodic column.
/// The limiter scales the faces to (almost) nothing, the clamp at the ground removes a
/// round-off undershoot, and the volume changes by ≈ 6e-21 m³ — round-off of the ≈ 3e-5 m³
/// carried through the faces, which is the scale the ledger is measured against, not the
/// zero sand volume.
#[test]
fn empty_periodic_column_with_circulating_flux() {
    let grid = Grid::new(
        1,
        2,
        2.858432218978533,
        0.6582455837169972,
        BoundaryKind::Periodic,
        BoundaryKind::Periodic,
    )
    .unwrap();
    let mut state = dunefield::State::flat(&grid, 0.0).unwrap();
    state.qy = ndarray::arr2(&[
        [0.032409803867623106],
        [0.030123494140756286],
        [0.032409803867623106],
    ]);
    let mut exner = Exner::new(&grid, RHO_SAND).unwrap();
    let info = assert_ledger_exact(&mut exner, &mut state, 1.0).unwrap();
    assert_eq!(info.ledger.net(), 0.0);
    assert!(state.h.iter().all(|&h| h >= 0.0));
    assert!(state.sand_volume().abs() < 1e-18);
}
