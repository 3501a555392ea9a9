//! The sand surface: the [`Grid`], the model [`State`], and the mass-conserving surface update
//! [`Exner`] (DESIGN §2.4, §2.6).
//!
//! The surface update is `∂h/∂t = −(1/ρsand) div q` in finite-volume form on the cell faces, so
//! the sand volume changes only by what crosses the open edges — exactly, to round-off.

mod exner;
mod grid;
mod state;

pub use exner::{Exner, RHO_SAND};
pub use grid::{BoundaryKind, Grid};
pub use state::{State, Wind};

#[allow(unused_imports)] // used by the components as they land
pub(crate) use state::{all_finite, check_finite, check_shape, finite_fast};
