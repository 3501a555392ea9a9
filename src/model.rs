//! The [`Model`] trait that joins the components, and what a step reports ([`StepInfo`]).

use crate::error::Error;
use crate::surface::State;

/// A named field of [`State`], used to declare what a component reads and writes so that a
/// [`crate::Stepper`] can check the order of its chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Field {
    /// Sand surface `h`.
    Surface,
    /// Non-erodible ground.
    Ground,
    /// Separation envelope `h_sep` and bubble mask.
    Envelope,
    /// Shear stress `tau_x`, `tau_y`.
    Shear,
    /// Face fluxes `qx`, `qy` (and `rho`, `ux`, `uy`).
    Flux,
    /// Inlet flux `inflow`.
    Inflow,
}

impl Field {
    /// The field's name as text.
    pub fn name(self) -> &'static str {
        match self {
            Field::Surface => "h",
            Field::Ground => "ground",
            Field::Envelope => "h_sep/bubble",
            Field::Shear => "tau",
            Field::Flux => "q",
            Field::Inflow => "inflow",
        }
    }
}

/// Bulk sand volume (m³) that entered and left the domain, or was added and removed by a
/// plug-in, during one step. Volumes are non-negative; the net change is `volume_in − volume_out`.
///
/// The invariant every component keeps: the state's [`State::sand_volume`] changes by exactly
/// `volume_in − volume_out` (to round-off).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Ledger {
    /// Volume entering (through open faces, or added by a plug-in), m³.
    pub volume_in: f64,
    /// Volume leaving (through open faces, or removed by a plug-in), m³.
    pub volume_out: f64,
}

impl Ledger {
    /// Net volume change `volume_in − volume_out`, m³.
    pub fn net(&self) -> f64 {
        self.volume_in - self.volume_out
    }
    /// A ledger for a signed volume change: positive goes to `volume_in`, negative to `volume_out`.
    pub fn from_net(volume: f64) -> Self {
        if volume >= 0.0 {
            Ledger {
                volume_in: volume,
                volume_out: 0.0,
            }
        } else {
            Ledger {
                volume_in: 0.0,
                volume_out: -volume,
            }
        }
    }
}

impl std::ops::AddAssign for Ledger {
    fn add_assign(&mut self, other: Ledger) {
        self.volume_in += other.volume_in;
        self.volume_out += other.volume_out;
    }
}

/// What one step of a component (or of a whole [`crate::Stepper`]) did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepInfo {
    /// Sand that crossed the boundaries or was added/removed, m³.
    pub ledger: Ledger,
    /// Iterations of the component's inner solver (summed over a chain).
    pub iterations: usize,
    /// Final residual of the component's inner solver (largest over a chain).
    pub residual: f64,
    /// Cells whose outgoing flux was limited to the sand they hold (surface update).
    pub cells_limited: usize,
    /// Largest remaining surface slope `|∇h|` after relaxation (avalanches), or 0.
    pub max_slope: f64,
}

impl StepInfo {
    /// A report with only a ledger.
    pub fn with_ledger(ledger: Ledger) -> Self {
        StepInfo {
            ledger,
            ..StepInfo::default()
        }
    }

    /// Folds `other` (a later component of the same step) into `self`: ledgers and counts add,
    /// residual and slope take the maximum.
    pub fn absorb(&mut self, other: &StepInfo) {
        self.ledger += other.ledger;
        self.iterations += other.iterations;
        self.residual = self.residual.max(other.residual);
        self.cells_limited += other.cells_limited;
        self.max_slope = self.max_slope.max(other.max_slope);
    }
}

/// One physical process acting on the [`State`] over a time step.
///
/// Only [`Model::step`] and [`Model::name`] are required; the other methods have defaults.
/// Components own their parameters, FFT plans and scratch — never the state — and each also
/// offers a plain method (`envelope_into`, `shear_into`, `flux_into`, `relax`, `update`) for
/// hand-written loops, of which `step` is a thin adapter.
///
/// ```
/// use dunefield::{Error, Field, Model, State, StepInfo};
///
/// /// Sprinkles a uniform layer of sand at a constant rate (m/s): the ledger records it.
/// struct Rain { rate: f64 }
///
/// impl Model for Rain {
///     fn name(&self) -> &'static str { "rain" }
///     fn writes(&self) -> &'static [Field] { &[Field::Surface] }
///     fn step(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
///         state.h.mapv_inplace(|h| h + self.rate * dt);
///         let added = self.rate * dt * state.grid().cell_area() * state.grid().cells() as f64;
///         Ok(StepInfo::with_ledger(dunefield::Ledger::from_net(added)))
///     }
/// }
/// # Ok::<(), Error>(())
/// ```
pub trait Model {
    /// Short name used in errors and diagnostics.
    fn name(&self) -> &'static str;

    /// Advances `state` by `dt` seconds (for an instantaneous relaxation, `dt` may be ignored).
    ///
    /// # Errors
    /// Whatever the component detects: a shape or grid mismatch, a non-finite result, a solver
    /// that did not converge. A component that fails must leave `h` untouched.
    fn step(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error>;

    /// Checks once, before the first step, that the component fits the state (grid, shapes).
    ///
    /// # Errors
    /// [`Error::GridMismatch`] or [`Error::ShapeMismatch`] by default checks.
    fn init(&mut self, state: &State) -> Result<(), Error> {
        state.check_shapes()
    }

    /// The fields this component reads.
    fn reads(&self) -> &'static [Field] {
        &[]
    }

    /// The fields this component writes.
    fn writes(&self) -> &'static [Field] {
        &[]
    }

    /// The largest step (s) this component considers stable on `state`, if it has a limit.
    fn stable_dt(&self, _state: &State) -> Option<f64> {
        None
    }
}

/// Checks that the fields `model` declares it writes ([`Model::writes`]) hold only finite
/// values after it ran on `state`, so that a non-finite value is stopped where it arises —
/// before the surface update applies it — and reported with the component that produced it.
/// Scans `h` ([`Field::Surface`]), `h_sep` ([`Field::Envelope`]), `tau_x`, `tau_y`
/// ([`Field::Shear`]), `qx`, `qy`, `rho`, `ux`, `uy` ([`Field::Flux`]) and `inflow`
/// ([`Field::Inflow`]); one comparison per value, no allocation.
///
/// # Errors
/// [`Error::NonFiniteInStep`] naming `model`, the field and the first offending index.
pub(crate) fn check_written(model: &dyn Model, state: &State) -> Result<(), Error> {
    let found = |field: &'static str, a: &ndarray::ArrayRef2<f64>| {
        crate::surface::check_finite(field, a).map_err(|e| match e {
            Error::NonFinite { field, j, i, value } => Error::NonFiniteInStep {
                component: model.name(),
                field,
                j,
                i,
                value,
            },
            other => other,
        })
    };
    for &field in model.writes() {
        match field {
            Field::Surface => found("h", &state.h)?,
            Field::Ground => found("ground", &state.ground)?,
            Field::Envelope => found("h_sep", &state.h_sep)?,
            Field::Shear => {
                found("tau_x", &state.tau_x)?;
                found("tau_y", &state.tau_y)?;
            }
            Field::Flux => {
                for (name, a) in [
                    ("qx", &state.qx),
                    ("qy", &state.qy),
                    ("rho", &state.rho),
                    ("ux", &state.ux),
                    ("uy", &state.uy),
                ] {
                    found(name, a)?;
                }
            }
            // The inlet flux as a column: row j, column 0, as it is reported.
            Field::Inflow => found("inflow", &state.inflow.view().insert_axis(ndarray::Axis(1)))?,
        }
    }
    Ok(())
}
