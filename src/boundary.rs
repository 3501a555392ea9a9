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
use crate::state::State;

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

/// A constant sand influx `q_in` (kg m⁻¹ s⁻¹), uniform along y, through the open x inlet: the
/// paper's boundary condition for its open-field runs. It sets `state.inflow` before every step;
/// saltation takes it as the flux entering the first cell.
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
}

impl Boundary for ConstantInflux {
    fn name(&self) -> &'static str {
        "constant influx"
    }

    fn init(&mut self, state: &State) -> Result<(), Error> {
        if state.grid().x_boundary().is_periodic() {
            return Err(Error::PlugIn {
                name: self.name(),
                message: "an influx needs an open x axis; this grid is periodic in x".into(),
            });
        }
        Ok(())
    }

    fn before_step(&mut self, state: &mut State, _dt: f64) -> Result<Ledger, Error> {
        state.inflow.fill(self.q_in);
        Ok(Ledger::default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::{BoundaryKind, Grid};

    #[test]
    fn influx_sets_the_inlet_and_needs_an_open_axis() {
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
