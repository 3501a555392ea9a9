//! The crate's single error type.

use thiserror::Error;

/// Everything that can go wrong in `dunefield`, with the offending values.
///
/// The enum is `#[non_exhaustive]`: new variants may be added in minor releases, so match it
/// with a wildcard arm.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum Error {
    /// A grid dimension is zero.
    #[error("grid size must be at least 1 in each direction, got nx = {nx}, ny = {ny}")]
    ZeroSize {
        /// Requested cells along x.
        nx: usize,
        /// Requested cells along y.
        ny: usize,
    },
    /// A grid this large would not fit in memory: its state alone ([`crate::surface::Grid::new`])
    /// or the whole model ([`crate::standard::memory_estimate`]).
    #[error(
        "a {nx} x {ny} grid needs about {bytes} bytes, more than the {limit} bytes this process may use"
    )]
    GridTooLarge {
        /// Requested cells along x.
        nx: usize,
        /// Requested cells along y.
        ny: usize,
        /// Estimated bytes (saturated at `u128::MAX`).
        bytes: u128,
        /// The limit the estimate was compared with: the least of physical memory, the
        /// control group's limit and the address space left (where these can be read).
        limit: u128,
    },
    /// A buffer could not be allocated: the machine (or the process's limits) refused it.
    #[error("could not allocate {bytes} bytes for {what}")]
    OutOfMemory {
        /// The buffer, e.g. `"shear spectrum"`.
        what: &'static str,
        /// Its size in bytes (saturated at `u128::MAX`).
        bytes: u128,
    },
    /// A grid spacing is zero, negative or not finite.
    #[error("grid spacing {name} must be finite and > 0 m, got {value}")]
    BadSpacing {
        /// `"dx"` or `"dy"`.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A scalar parameter is outside its valid range.
    #[error("parameter {name} = {value} is invalid: must be {expected}")]
    BadParameter {
        /// Name of the parameter (as spelt in its struct).
        name: &'static str,
        /// The value given.
        value: f64,
        /// What was expected, e.g. `"finite and > 0"`.
        expected: &'static str,
    },
    /// An array does not have the shape the grid requires.
    #[error("field {field} has shape {found:?}, expected {expected:?}")]
    ShapeMismatch {
        /// Name of the field.
        field: &'static str,
        /// Shape required by the grid, `(rows, columns)`.
        expected: (usize, usize),
        /// Shape found.
        found: (usize, usize),
    },
    /// A field of the state is not in row-major (standard) memory layout.
    #[error("field {field} is not in row-major (standard) layout; use as_standard_layout()")]
    Layout {
        /// Name of the field.
        field: &'static str,
    },
    /// A field holds NaN or an infinity.
    #[error("field {field} holds the non-finite value {value} at [{j}, {i}]")]
    NonFinite {
        /// Name of the field.
        field: &'static str,
        /// Row (y index).
        j: usize,
        /// Column (x index).
        i: usize,
        /// The offending value.
        value: f64,
    },
    /// A component produced a non-finite value during a step; the surface was not updated.
    #[error("component {component} produced the non-finite value {value} in {field} at [{j}, {i}]")]
    NonFiniteInStep {
        /// Name of the component (its [`crate::Model::name`]).
        component: &'static str,
        /// Field it was writing.
        field: &'static str,
        /// Row (y index).
        j: usize,
        /// Column (x index).
        i: usize,
        /// The offending value.
        value: f64,
    },
    /// The sand surface lies below the non-erodible ground.
    #[error("sand surface h = {h} m lies below the non-erodible ground {ground} m at [{j}, {i}]")]
    SandBelowGround {
        /// Row (y index).
        j: usize,
        /// Column (x index).
        i: usize,
        /// Surface height, m.
        h: f64,
        /// Ground height, m.
        ground: f64,
    },
    /// A state was built for a different grid than the component or stepper.
    #[error("state grid {found} differs from the grid {expected} this component was built for")]
    GridMismatch {
        /// The component's grid, as text.
        expected: String,
        /// The state's grid, as text.
        found: String,
    },
    /// A time step is zero, negative or not finite.
    #[error("time step dt = {dt} s must be finite and > 0")]
    BadTimeStep {
        /// The step given, s.
        dt: f64,
    },
    /// A fixed time step exceeds the stability estimate.
    #[error(
        "time step dt = {dt} s exceeds the stable estimate {limit} s (opt out explicitly to force it)"
    )]
    UnstableTimeStep {
        /// The step given, s.
        dt: f64,
        /// The stable estimate, s.
        limit: f64,
    },
    /// A chain's order is inconsistent: a component reads a field that only a later component
    /// writes.
    #[error("invalid chain: {component} reads {field}, which {writer} writes later in the chain")]
    ChainOrder {
        /// The component that reads too early.
        component: &'static str,
        /// The field it reads.
        field: &'static str,
        /// The component that writes it.
        writer: &'static str,
    },
    /// A component sits where its role may not: e.g. a [`crate::Role::Source`] inside an
    /// integrator's transport chain.
    #[error("invalid chain: {component} ({role}) cannot run in {place}")]
    ChainRole {
        /// The component.
        component: &'static str,
        /// Its role, e.g. `"Role::Source"`.
        role: &'static str,
        /// The place, e.g. `"a transport chain"`.
        place: &'static str,
    },
    /// No part of a chain has this name.
    #[error("the chain has no part called {name:?}")]
    NoSuchPart {
        /// The name looked for.
        name: String,
    },
    /// A component or plug-in reported a ledger with a non-finite or negative entry, or a
    /// non-zero one although its role adds and removes no sand.
    #[error(
        "{component} ({role}) reported the ledger volume_in = {volume_in} m3, volume_out = {volume_out} m3: entries must be finite and >= 0, and zero unless the role is Role::Source"
    )]
    BadLedger {
        /// The component or plug-in.
        component: &'static str,
        /// Its role.
        role: &'static str,
        /// The volume it reported entering, m³.
        volume_in: f64,
        /// The volume it reported leaving, m³.
        volume_out: f64,
    },
    /// A component or plug-in left the sand surface below the non-erodible ground.
    #[error(
        "{component} left the sand surface h = {h} m below the ground {ground} m at [{j}, {i}]"
    )]
    BelowGroundInStep {
        /// The component or plug-in.
        component: &'static str,
        /// Row (y index).
        j: usize,
        /// Column (x index).
        i: usize,
        /// Surface height, m.
        h: f64,
        /// Ground height, m.
        ground: f64,
    },
    /// A component or plug-in changed the sand volume by other than what its ledger says.
    #[error("{component} changed the sand volume by {change} m3 but its ledger says {ledger} m3")]
    Unbalanced {
        /// The component or plug-in.
        component: &'static str,
        /// The change of [`crate::State::sand_volume`], m³.
        change: f64,
        /// The ledger's net `volume_in − volume_out`, m³.
        ledger: f64,
    },
    /// A component or plug-in left a wind with a negative or non-finite value.
    #[error(
        "{component} set the wind to u* = {u_star} m/s, direction {direction} rad: must be finite, u* >= 0"
    )]
    BadWind {
        /// The component or plug-in.
        component: &'static str,
        /// Shear velocity, m s⁻¹.
        u_star: f64,
        /// Direction, rad.
        direction: f64,
    },
    /// The stepper was stepped before `init`, or after a component was added.
    #[error("the stepper must be initialised with `init` before stepping")]
    NotInitialised,
    /// An iterative solver did not converge.
    #[error("{component} did not converge in {iterations} iterations (residual {residual})")]
    NotConverged {
        /// Name of the component.
        component: &'static str,
        /// Iterations done.
        iterations: usize,
        /// Residual reached.
        residual: f64,
    },
    /// A user plug-in (boundary condition, observer) failed.
    #[error("plug-in {name} failed: {message}")]
    PlugIn {
        /// Name of the plug-in.
        name: &'static str,
        /// Its message.
        message: String,
    },
    /// A user's component, plug-in or observer failed with an error of its own, kept as the
    /// [`std::error::Error::source`] of this one.
    #[error("{name} failed: {source}")]
    User {
        /// Name of the component or plug-in.
        name: String,
        /// The user's error.
        #[source]
        source: UserError,
    },
    /// An internal invariant of the crate was broken. This is a bug: please report it.
    #[error("internal error (a bug in dunefield, please report it): {0}")]
    Internal(String),
    /// A separation streamline found no reattachment point downwind of its brink
    /// ([`crate::bubble::Separation`]).
    #[error(
        "the separation streamline from the brink at [{j}, {i}] found no reattachment point within {searched} cells downwind (windward slope at the brink steeper than about 3·tan(slope limit), or a domain shorter than the bubble)"
    )]
    NoReattachment {
        /// Row (y index) of the brink.
        j: usize,
        /// Column (x index) of the brink.
        i: usize,
        /// Candidate reattachment cells tested.
        searched: usize,
    },
    /// A checkpoint could not be written or read, or does not fit what the caller expects
    /// (see `docs/reliability.md`): an I/O failure (the operating system's message is in
    /// `reason`), a missing, truncated or malformed file, a format version this build does not
    /// read, an array of the wrong shape or with a non-finite value, a checksum that does not
    /// match, or a grid or parameter that differs from the caller's.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// The checkpoint directory or the file in it.
        path: String,
        /// What went wrong, with the values involved.
        reason: String,
    },
    /// An output file (snapshots, series, case copy) could not be written or reopened.
    #[error("output {path}: {reason}")]
    Output {
        /// The file.
        path: String,
        /// What went wrong.
        reason: String,
    },
    /// A case file could not be read, or a value in it is unknown, of the wrong type or unit,
    /// or out of range; `key` is the value's dotted path in the file (e.g. `grid.dx`).
    #[error("case {path}: {key}: {reason}")]
    Case {
        /// The case file (or `--set` for an override).
        path: String,
        /// The dotted key, or `-` when the error concerns the whole file.
        key: String,
        /// What is wrong, with the value found.
        reason: String,
    },
}

impl Error {
    /// An [`Error::User`] carrying `source`, the error of a user's component named `name`.
    pub fn user(
        name: impl Into<String>,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        Error::User {
            name: name.into(),
            source: UserError(std::sync::Arc::new(source)),
        }
    }

    /// Shorthand for a [`Error::BadParameter`].
    pub(crate) fn param(name: &'static str, value: f64, expected: &'static str) -> Self {
        Error::BadParameter {
            name,
            value,
            expected,
        }
    }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, Error> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::param(name, value, "finite and > 0"))
    }
}

/// Checks that `value` is finite and not negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64, Error> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(Error::param(name, value, "finite and >= 0"))
    }
}

/// A user's error inside an [`Error::User`]: shared, so that [`enum@Error`] stays `Clone`; two are
/// equal when they are the same error (the same allocation).
#[derive(Debug, Clone)]
pub struct UserError(pub std::sync::Arc<dyn std::error::Error + Send + Sync>);

impl PartialEq for UserError {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl std::fmt::Display for UserError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for UserError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_user_error_is_the_source() {
        let io = std::io::Error::other("sensor offline");
        let e = Error::user("vegetation", io);
        assert_eq!(e.to_string(), "vegetation failed: sensor offline");
        let source = std::error::Error::source(&e).expect("a source");
        assert_eq!(source.to_string(), "sensor offline");
        assert_eq!(e.clone(), e);
        assert_ne!(Error::user("a", std::io::Error::other("x")), e);
    }
}
