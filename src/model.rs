//! The [`Model`] trait that joins the components, the [`Role`] a component plays in a step, and
//! what a step reports ([`StepInfo`]).

use std::any::Any;

use crate::chain::Chain;
use crate::error::Error;
use crate::state::State;

/// A named field of [`State`], used to declare what a component reads and writes so that a
/// [`crate::Chain`] can check its order. Displayed as `Field::Flux` etc.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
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
    /// The wind forcing `wind` (shear velocity and direction).
    Wind,
}

impl Field {
    /// The field's name as spelt in the API, e.g. `"Field::Flux"`.
    pub fn name(self) -> &'static str {
        match self {
            Field::Surface => "Field::Surface",
            Field::Ground => "Field::Ground",
            Field::Envelope => "Field::Envelope",
            Field::Shear => "Field::Shear",
            Field::Flux => "Field::Flux",
            Field::Inflow => "Field::Inflow",
            Field::Wind => "Field::Wind",
        }
    }

    /// The names of the [`State`] members this field stands for, e.g. `"qx, qy, rho, ux, uy"`.
    pub fn members(self) -> &'static str {
        match self {
            Field::Surface => "h",
            Field::Ground => "ground",
            Field::Envelope => "h_sep, bubble",
            Field::Shear => "tau_x, tau_y",
            Field::Flux => "qx, qy, rho, ux, uy",
            Field::Inflow => "inflow",
            Field::Wind => "wind",
        }
    }
}

impl std::fmt::Display for Field {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What a component is in a step: where a [`Chain`] may run it and what it may change.
///
/// | role | runs | may change `h` | ledger |
/// |---|---|---|---|
/// | [`Role::Forcing`] | at every evaluation, at the evaluation's time, and whenever the state's time moves ([`Chain::sync`]) | no | zero |
/// | [`Role::Transport`] | at every evaluation of a transport chain (every Runge–Kutta stage, on the stage surface at the stage time) | no | zero |
/// | [`Role::Relaxation`] | once per step, after the transport | yes, without changing the volume | zero |
/// | [`Role::Source`] | once per step | yes | what it added and removed |
///
/// The chain checks each of these after every component ([`Chain`]): a component that changes
/// the sand volume by more than its ledger says is caught, whatever role it claims.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// Sets forcing data (the wind, the inlet flux) from `state.time`; changes no sand.
    Forcing,
    /// Computes fields from the surface (the envelope, the shear, the fluxes — or changes the
    /// fluxes, e.g. a flux cap); changes no sand.
    Transport,
    /// Rearranges the sand instantly without adding or removing any (avalanches).
    Relaxation,
    /// Changes `h` over the step and reports the volume it added and removed: a user's
    /// deposition, a sand trap, the surface update, an integrator of a transport chain.
    Source,
}

impl Role {
    /// The role's name as spelt in the API, e.g. `"Role::Source"`.
    pub fn name(self) -> &'static str {
        match self {
            Role::Forcing => "Role::Forcing",
            Role::Transport => "Role::Transport",
            Role::Relaxation => "Role::Relaxation",
            Role::Source => "Role::Source",
        }
    }

    /// Whether a component of this role may report sand added or removed.
    pub fn has_ledger(self) -> bool {
        self == Role::Source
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
///
/// For a whole step the ledger and `cells_limited` are totals; `iterations`, `residual` and
/// `max_slope` fold together different components' solvers (saltation passes and avalanche
/// rounds), so read each component's own report from [`Chain::reports`] or
/// [`Chain::report`] (e.g. `stepper.chain().report("saltation")`).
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
/// A component is `Send` (a model can be built on one thread and run on another) and `'static`
/// (so that [`Chain::get_mut`] can find it by its type). Its [`Model::role`] says where a
/// [`Chain`] may run it; [`Model::reads`] and [`Model::writes`] let the chain check its order.
/// Components own their parameters, FFT plans and scratch — never the state — and each also
/// offers a plain method (`envelope_into`, `shear_into`, `flux_into`, `relax`, `update`) for
/// hand-written loops, of which `step` is a thin adapter.
///
/// ```
/// use dunefield::{Error, Field, Model, Role, State, StepInfo};
///
/// /// Sprinkles a uniform layer of sand at a constant rate (m/s): the ledger records it.
/// struct Rain { rate: f64 }
///
/// impl Model for Rain {
///     fn name(&self) -> &'static str { "rain" }
///     fn role(&self) -> Role { Role::Source }
///     fn writes(&self) -> &[Field] { &[Field::Surface] }
///     fn step(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
///         state.h.mapv_inplace(|h| h + self.rate * dt);
///         let added = self.rate * dt * state.grid().cell_area() * state.grid().cells() as f64;
///         Ok(StepInfo::with_ledger(dunefield::Ledger::from_net(added)))
///     }
/// }
/// # Ok::<(), Error>(())
/// ```
pub trait Model: Any + Send {
    /// Short name used in errors and diagnostics, and to find the component in a [`Chain`].
    fn name(&self) -> &'static str;

    /// What the component is in a step. Default: [`Role::Source`] if it declares that it writes
    /// [`Field::Surface`], else [`Role::Transport`].
    fn role(&self) -> Role {
        if self.writes().contains(&Field::Surface) {
            Role::Source
        } else {
            Role::Transport
        }
    }

    /// Advances `state` by `dt` seconds (for an instantaneous relaxation, `dt` may be ignored).
    ///
    /// # Errors
    /// Whatever the component detects: a shape or grid mismatch, a non-finite result, a solver
    /// that did not converge. A component that fails must leave `h` untouched.
    ///
    /// `state.time` is the time at which the component is evaluated: the start of the step, or
    /// a Runge–Kutta stage's time inside an integrator.
    fn step(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error>;

    /// Checks once, before the first step, that the component fits the state (grid, shapes).
    ///
    /// # Errors
    /// [`Error::GridMismatch`] or [`Error::ShapeMismatch`] by default checks.
    fn init(&mut self, state: &State) -> Result<(), Error> {
        state.check_shapes()
    }

    /// The fields this component reads.
    fn reads(&self) -> &[Field] {
        &[]
    }

    /// The fields this component writes.
    fn writes(&self) -> &[Field] {
        &[]
    }

    /// The largest step (s) this component considers stable on `state`, if it has a limit.
    fn stable_dt(&self, _state: &State) -> Option<f64> {
        None
    }

    /// Brings what the component keeps about the state up to `state.time`, without stepping:
    /// called by a [`Chain`] at `init` and whenever the state's time has moved. A chain runs
    /// [`Role::Forcing`] components' `step` here itself; a component holding a chain of its
    /// own (an integrator) passes the call on and refreshes its step estimate for the forcing.
    ///
    /// # Errors
    /// The component's own failure.
    fn sync(&mut self, _state: &mut State) -> Result<(), Error> {
        Ok(())
    }

    /// The chain of components this one runs inside it (an integrator's transport chain), so
    /// that a [`Chain`] can find and change parts nested in it. Default `None`.
    fn parts(&self) -> Option<&Chain> {
        None
    }

    /// As [`Model::parts`], mutable.
    fn parts_mut(&mut self) -> Option<&mut Chain> {
        None
    }
}
