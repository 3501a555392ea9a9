//! The data of the model: the [`Grid`] (geometry and the boundary kind of each axis) and the
//! [`State`] (every field on the grid, the wind and the time). This module imports nothing of
//! the physics or of the time stepping; everything else builds on it. Public as
//! `dunefield::surface::{Grid, BoundaryKind, State, Wind}` and `dunefield::{State, Wind}`.

mod fields;
mod frame;
mod grid;
// Vectorised passes of the checks: finiteness and the volume sums.
mod scan;

pub use fields::{State, Wind};
pub(crate) use frame::{Frame, turns_by_copy};
#[cfg(feature = "serde")]
pub use grid::GridSpec;
pub(crate) use grid::faces;
pub use grid::{BoundaryKind, Grid, MAX_SPACING, MIN_SPACING};

#[allow(unused_imports)] // used by the components
pub(crate) use fields::{
    all_finite, check_finite, check_shape, contiguous, contiguous_mut, finite_fast, max_abs,
};
pub(crate) use scan::{all_finite_slice, differences, fold_lanes, lowest_value, volume_sums};
