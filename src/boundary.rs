//! Boundary plug-ins: the sand influx at an open inlet, and the trait through which users
//! write their own boundary conditions.
//!
//! A plug-in runs twice per step of a [`crate::Stepper`]: [`Boundary::before_step`] before the
//! chain of components (to set what enters, e.g. `state.inflow`), and
//! [`Boundary::after_step`] after it (to add or remove sand directly, e.g. a sand trap or a
//! fixed-height edge). Whatever a plug-in adds to or removes from `h` it reports as a
//! [`Ledger`], so the step's ledger stays exact whatever the user plugs in. Sand that enters
//! through `state.inflow` is counted by the surface update, not by the plug-in.
//!
//! See `examples/custom_boundary.rs` for a time-varying influx and a sand trap written outside
//! the crate.

use crate::error::{Error, non_negative};
use crate::model::Ledger;
use crate::state::{Frame, Grid, State};

/// A boundary condition, run by the [`crate::Stepper`] around its chain of components.
///
/// After each call the stepper checks the state as a chain checks a component
/// ([`crate::Chain`]): every field finite, `h ≥ ground`, the ledger finite, ≥ 0 and equal to
/// the change of the sand volume; an error names the plug-in.
pub trait Boundary: Send {
    /// Short name used in errors.
    fn name(&self) -> &'static str;

    /// Checks once, before the first step, that the plug-in fits the state.
    ///
    /// # Errors
    /// Whatever does not fit, e.g. an influx on a periodic axis.
    fn init(&mut self, _state: &State) -> Result<(), Error> {
        Ok(())
    }

    /// Runs before the components of a step of `dt` seconds. Returns the sand it added to or
    /// removed from `h` (m³).
    ///
    /// # Errors
    /// The plug-in's own failure; the step stops.
    fn before_step(&mut self, _state: &mut State, _dt: f64) -> Result<Ledger, Error> {
        Ok(Ledger::default())
    }

    /// Runs after the components of a step of `dt` seconds. Returns the sand it added to or
    /// removed from `h` (m³).
    ///
    /// # Errors
    /// The plug-in's own failure.
    fn after_step(&mut self, _state: &mut State, _dt: f64) -> Result<Ledger, Error> {
        Ok(Ledger::default())
    }
}

/// A constant sand influx `q_in` (kg m⁻¹ s⁻¹): the paper's boundary condition for its
/// open-field runs, and for a turned wind its continuation to every edge the wind comes from.
///
/// `q_in` is the flux along the wind of the sand arriving from upwind, uniform along the
/// edges. Before every step it sets, for a wind towards θ, the flux through the open x edge
/// the wind comes from to `q_in |cos θ|` (`state.inflow`, every row) and the flux through the
/// open y edge it comes from to `q_in |sin θ|` (`state.inflow_y`, every column; not on a
/// profile). Along +x this is `state.inflow = q_in` and nothing through the lateral edges;
/// saltation takes them as the fluxes entering the edge cells.
///
/// ```
/// use dunefield::surface::{BoundaryKind, Grid};
/// use dunefield::{Boundary, ConstantInflux, State, Wind};
///
/// let grid = Grid::new(40, 20, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Open)?;
/// let mut state = State::flat(&grid, 1.0)?;
/// state.wind = Wind { u_star: 0.45, direction: 30f64.to_radians() };
/// let mut influx = ConstantInflux::new(0.02)?;
/// influx.init(&state)?;
/// influx.before_step(&mut state, 60.0)?;
/// assert!((state.inflow[0] - 0.02 * 30f64.to_radians().cos()).abs() < 1e-15);
/// assert!((state.inflow_y[0] - 0.02 * 30f64.to_radians().sin()).abs() < 1e-15);
/// # Ok::<(), dunefield::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantInflux {
    q_in: f64,
}

impl ConstantInflux {
    /// An influx of `q_in` kg m⁻¹ s⁻¹.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `q_in` is negative or not finite.
    pub fn new(q_in: f64) -> Result<Self, Error> {
        non_negative("q_in", q_in)?;
        Ok(ConstantInflux { q_in })
    }

    /// The influx, kg m⁻¹ s⁻¹.
    pub fn q_in(&self) -> f64 {
        self.q_in
    }

    /// Whether `grid` has an edge sand can enter through: an open x axis, or an open y axis
    /// of more than one row.
    pub fn has_edge(grid: &Grid) -> bool {
        !grid.x_boundary().is_periodic() || (!grid.y_boundary().is_periodic() && grid.ny() > 1)
    }
}

impl Boundary for ConstantInflux {
    fn name(&self) -> &'static str {
        "constant influx"
    }

    fn init(&mut self, state: &State) -> Result<(), Error> {
        if !Self::has_edge(state.grid()) {
            return Err(Error::PlugIn {
                name: self.name(),
                message: "an influx needs an open edge; this grid is periodic on both axes".into(),
            });
        }
        Ok(())
    }

    fn before_step(&mut self, state: &mut State, _dt: f64) -> Result<Ledger, Error> {
        // The components along and across the favoured axis, from the angle in its frame
        // (exactly q_in and 0 along an axis).
        let (frame, angle) = Frame::of(state.wind.direction);
        let (along, across) = (self.q_in * angle.cos(), self.q_in * angle.sin().abs());
        let (x, y) = if frame.transposes() {
            (across, along)
        } else {
            (along, across)
        };
        state.inflow.fill(x);
        state.inflow_y.fill(y);
        Ok(Ledger::default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::{BoundaryKind, Grid};

    #[test]
    fn influx_sets_the_inlet_and_needs_an_open_edge() {
        let open = Grid::new(8, 3, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Open).unwrap();
        let mut s = State::flat(&open, 1.0).unwrap();
        let mut b = ConstantInflux::new(0.017).unwrap();
        b.init(&s).unwrap();
        let ledger = b.before_step(&mut s, 10.0).unwrap();
        assert_eq!(ledger, Ledger::default());
        assert!(s.inflow.iter().all(|&q| q == 0.017));
        let periodic = Grid::profile(8, 1.0, BoundaryKind::Periodic).unwrap();
        let s = State::flat(&periodic, 1.0).unwrap();
        assert!(matches!(b.init(&s), Err(Error::PlugIn { .. })));
        assert!(ConstantInflux::new(-1.0).is_err());
        assert!(ConstantInflux::new(f64::NAN).is_err());
    }
}
