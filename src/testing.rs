//! Property-test support for users' own components and boundary conditions (feature
//! `proptest`): strategies for random grids, surfaces and face-flux fields, and assertions that
//! a [`Model`] or a whole [`Stepper`] keeps the sand ledger exact.
//!
//! ```
//! use dunefield::surface::{Exner, RHO_SAND};
//! use dunefield::testing::{assert_ledger_exact, grids, surface_with_fluxes};
//! use proptest::prelude::*;
//!
//! proptest!(|(state in grids().prop_flat_map(surface_with_fluxes))| {
//!     let mut state = state;
//!     let mut exner = Exner::new(state.grid(), RHO_SAND).unwrap();
//!     assert_ledger_exact(&mut exner, &mut state, 3600.0)?;
//! });
//! ```

use ndarray::Array2;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

use crate::model::{Model, StepInfo};
use crate::stepper::Stepper;
use crate::surface::{BoundaryKind, Grid, State};

/// Relative tolerance of the ledger assertions: `|ΔV − (V_in − V_out)| ≤ 1e-12 · V_total`.
pub const LEDGER_TOLERANCE: f64 = 1e-12;

/// Either boundary kind.
pub fn boundary_kinds() -> impl Strategy<Value = BoundaryKind> {
    prop_oneof![Just(BoundaryKind::Periodic), Just(BoundaryKind::Open)]
}

/// Small grids (1–24 × 1–8 cells, spacings 0.5–4 m) with every combination of boundary kinds.
pub fn grids() -> impl Strategy<Value = Grid> {
    (
        1usize..=24,
        1usize..=8,
        0.5f64..4.0,
        0.5f64..4.0,
        boundary_kinds(),
        boundary_kinds(),
    )
        .prop_map(|(nx, ny, dx, dy, bx, by)| {
            Grid::new(nx, ny, dx, dy, bx, by).expect("the strategy only makes valid grids")
        })
}

/// A random surface on `grid`: ground between −1 and 1 m, sand 0–3 m thick (about one cell in
/// five bare).
pub fn surfaces(grid: Grid) -> impl Strategy<Value = State> {
    let n = grid.cells();
    (
        proptest::collection::vec(-1.0f64..1.0, n),
        proptest::collection::vec(prop_oneof![1 => Just(0.0), 4 => 0.0f64..3.0], n),
    )
        .prop_map(move |(ground, sand)| {
            let ground = Array2::from_shape_vec(grid.shape(), ground).expect("n = nx ny values");
            let sand = Array2::from_shape_vec(grid.shape(), sand).expect("n = nx ny values");
            let h = &ground + &sand;
            State::from_arrays(&grid, h, ground).expect("sand ≥ 0 by construction")
        })
}

/// Random face fluxes `(qx, qy)` on `grid`, of either sign, up to 0.1 kg m⁻¹ s⁻¹, with the two
/// copies of each periodic face equal.
pub fn face_fluxes(grid: Grid) -> impl Strategy<Value = (Array2<f64>, Array2<f64>)> {
    let (ny, nx) = grid.shape();
    let flux = || prop_oneof![1 => Just(0.0), 4 => -0.1f64..0.1];
    (
        proptest::collection::vec(flux(), ny * (nx + 1)),
        proptest::collection::vec(flux(), (ny + 1) * nx),
    )
        .prop_map(move |(qx, qy)| {
            let mut qx = Array2::from_shape_vec((ny, nx + 1), qx).expect("sized to the faces");
            let mut qy = Array2::from_shape_vec((ny + 1, nx), qy).expect("sized to the faces");
            if grid.x_boundary().is_periodic() {
                for j in 0..ny {
                    qx[[j, nx]] = qx[[j, 0]];
                }
            }
            if grid.y_boundary().is_periodic() {
                for i in 0..nx {
                    qy[[ny, i]] = qy[[0, i]];
                }
            }
            (qx, qy)
        })
}

/// A random surface on `grid` with random face fluxes already in `qx`, `qy`.
pub fn surface_with_fluxes(grid: Grid) -> impl Strategy<Value = State> {
    (surfaces(grid), face_fluxes(grid)).prop_map(|(mut state, (qx, qy))| {
        state.qx = qx;
        state.qy = qy;
        state
    })
}

/// `|ΔV − (V_in − V_out)|` relative to the larger of the volumes before and after (and of the
/// volumes moved), for a step that took the sand volume from `before` to `after`.
pub fn ledger_error(before: f64, after: f64, info: &StepInfo) -> f64 {
    let scale = before
        .abs()
        .max(after.abs())
        .max(info.ledger.volume_in + info.ledger.volume_out)
        .max(f64::MIN_POSITIVE);
    ((after - before) - info.ledger.net()).abs() / scale
}

fn check(before: f64, after: f64, info: &StepInfo, what: &str) -> Result<(), TestCaseError> {
    let err = ledger_error(before, after, info);
    if err <= LEDGER_TOLERANCE {
        Ok(())
    } else {
        Err(TestCaseError::fail(format!(
            "{what}: sand volume changed by {} m³ but the ledger says {} m³ (relative error {err:e})",
            after - before,
            info.ledger.net()
        )))
    }
}

/// Steps `model` once and fails the property test unless the sand volume changed by exactly the
/// ledger (to [`LEDGER_TOLERANCE`]) and `h` stayed above the ground and finite.
///
/// # Errors
/// A [`TestCaseError`] describing the violation, or the model's own error.
pub fn assert_ledger_exact(
    model: &mut dyn Model,
    state: &mut State,
    dt: f64,
) -> Result<StepInfo, TestCaseError> {
    let before = state.sand_volume();
    let info = model
        .step(state, dt)
        .map_err(|e| TestCaseError::fail(format!("{}: {e}", model.name())))?;
    check(before, state.sand_volume(), &info, model.name())?;
    state
        .validate()
        .map_err(|e| TestCaseError::fail(format!("{}: {e}", model.name())))?;
    Ok(info)
}

/// As [`assert_ledger_exact`] for one step of a whole (initialised) [`Stepper`], including its
/// boundary plug-ins.
///
/// # Errors
/// A [`TestCaseError`] describing the violation, or the stepper's own error.
pub fn assert_stepper_ledger_exact(
    stepper: &mut Stepper,
    state: &mut State,
    dt: f64,
) -> Result<StepInfo, TestCaseError> {
    let before = state.sand_volume();
    let info = stepper
        .step(state, dt)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    check(before, state.sand_volume(), &info, "stepper")?;
    state
        .validate()
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    Ok(info)
}

/// A random surface on `grid` (as [`surfaces`]) with a random wind over it: `tau_x` in
/// `[0, 1]` Pa (never reversed, as the shear component guarantees), `tau_y` in `[−0.3, 0.3]`
/// Pa, about one cell in eight inside a separation bubble, and a random inlet flux up to
/// 0.1 kg m⁻¹ s⁻¹ per row.
pub fn surface_with_wind(grid: Grid) -> impl Strategy<Value = State> {
    let n = grid.cells();
    (
        surfaces(grid),
        proptest::collection::vec(prop_oneof![1 => Just(0.0), 6 => 0.0f64..1.0], n),
        proptest::collection::vec(-0.3f64..0.3, n),
        proptest::collection::vec(proptest::bool::weighted(0.125), n),
        proptest::collection::vec(0.0f64..0.1, grid.ny()),
    )
        .prop_map(move |(mut state, tx, ty, bubble, inflow)| {
            state.tau_x = Array2::from_shape_vec(grid.shape(), tx).expect("n = nx ny values");
            state.tau_y = Array2::from_shape_vec(grid.shape(), ty).expect("n = nx ny values");
            state.bubble = Array2::from_shape_vec(grid.shape(), bubble).expect("n = nx ny values");
            state.inflow = ndarray::Array1::from(inflow);
            state
        })
}
