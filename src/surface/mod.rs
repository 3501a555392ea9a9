//! The sand surface: the [`Grid`], the model [`State`], and the mass-conserving surface update
//! [`Exner`].
//!
//! The surface update is `∂h/∂t = −(1/ρsand) div q` in finite-volume form on the cell faces, so
//! the sand volume changes only by what crosses the open edges — exactly, to round-off.

mod exner;

#[cfg(feature = "serde")]
pub use crate::state::GridSpec;
pub use crate::state::{BoundaryKind, Grid, MAX_SPACING, MIN_SPACING, State, Wind};
pub use exner::{Exner, RHO_SAND};

#[allow(unused_imports)] // the components import them from here
pub(crate) use crate::state::{all_finite, check_finite, check_shape, finite_fast, max_abs};
