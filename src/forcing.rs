//! Forcing as data: the wind, set in [`State::wind`] by a [`Role::Forcing`] component from the
//! state's time — a constant wind ([`ConstantWind`]) or a time series ([`WindSeries`]).
//!
//! A forcing component sits first in a transport chain (the standard model's part `"wind"`):
//! an integrator runs it at every stage at the stage's time, and a stepper brings it to the
//! state's time after every step, so the step estimate follows the wind
//! ([`crate::integrator::Integrator::with_flat_bed`]) and observers see the wind of the time
//! they are shown.
//!
//! ```
//! use dunefield::forcing::{Interpolation, WindSeries};
//! use dunefield::standard::{StandardParams, standard_model};
//! use dunefield::surface::{BoundaryKind, Grid};
//! use dunefield::{DAY, State};
//!
//! let grid = Grid::profile(128, 1.0, BoundaryKind::Periodic)?;
//! let mut state = State::flat(&grid, 0.5)?.with_hill(40.0, 0.0, 2.0, 8.0)?;
//! let mut model = standard_model(&grid, &StandardParams::default())?;
//! // A calm first day, then a wind rising to 0.5 m/s over the second.
//! let series = WindSeries::new(
//!     &[0.0, DAY, 2.0 * DAY],
//!     &[0.0, 0.3, 0.5],
//!     Interpolation::Linear,
//! )?;
//! model.replace("wind", series)?;
//! model.init(&state)?;
//! model.run_until(&mut state, 3.0 * DAY)?;
//! assert_eq!(state.wind.u_star, 0.5);
//! # Ok::<(), dunefield::Error>(())
//! ```

use crate::error::{Error, non_negative};
use crate::model::{Field, Model, Role, StepInfo};
use crate::state::{State, Wind};

/// A wind constant in time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantWind {
    wind: Wind,
}

impl ConstantWind {
    /// A constant wind of shear velocity `u_star` (m s⁻¹) along +x.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `u_star` is negative or not finite.
    pub fn new(u_star: f64) -> Result<Self, Error> {
        Ok(ConstantWind {
            wind: Wind::along_x(u_star)?,
        })
    }

    /// The wind.
    pub fn wind(&self) -> Wind {
        self.wind
    }

    /// Sets the wind from now on (e.g. between steps).
    ///
    /// # Errors
    /// [`Error::BadParameter`] for a bad value.
    pub fn set(&mut self, wind: Wind) -> Result<(), Error> {
        wind.validate()?;
        self.wind = wind;
        Ok(())
    }
}

impl Model for ConstantWind {
    fn name(&self) -> &'static str {
        "wind"
    }
    fn role(&self) -> Role {
        Role::Forcing
    }
    fn writes(&self) -> &[Field] {
        &[Field::Wind]
    }
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        state.wind = self.wind;
        Ok(StepInfo::default())
    }
}

/// How a [`WindSeries`] gives the wind between its times.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "lowercase")
)]
pub enum Interpolation {
    /// The value of the last time at or before `t` (piecewise constant).
    Constant,
    /// Linear between the two times around `t`.
    Linear,
}

/// A wind given as a table of times (s) and shear velocities (m s⁻¹) along +x.
///
/// Before the first time the wind is the first value, after the last time the last value;
/// between, [`Interpolation`] decides. The table is made once; looking a time up allocates
/// nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct WindSeries {
    times: Vec<f64>,
    u_star: Vec<f64>,
    interpolation: Interpolation,
}

impl WindSeries {
    /// A series of the shear velocities `u_star` (m s⁻¹) at `times` (s, strictly
    /// increasing).
    ///
    /// # Errors
    /// [`Error::BadParameter`] for an empty table, tables of different lengths, times that are
    /// not finite and strictly increasing, or a shear velocity that is negative or not finite.
    pub fn new(times: &[f64], u_star: &[f64], interpolation: Interpolation) -> Result<Self, Error> {
        if times.is_empty() || times.len() != u_star.len() {
            return Err(Error::param(
                "u_star.len()",
                u_star.len() as f64,
                "equal to times.len() and at least 1",
            ));
        }
        for (k, &t) in times.iter().enumerate() {
            if !t.is_finite() || (k > 0 && t <= times[k - 1]) {
                return Err(Error::param("times", t, "finite and strictly increasing"));
            }
        }
        for &u in u_star {
            non_negative("u_star", u)?;
        }
        Ok(WindSeries {
            times: times.to_vec(),
            u_star: u_star.to_vec(),
            interpolation,
        })
    }

    /// A periodic regime: `u_star[k]` for `durations[k]` seconds in turn, repeated `cycles`
    /// times from `t = 0` (piecewise constant; after the last cycle the last value holds).
    ///
    /// # Errors
    /// [`Error::BadParameter`] for empty or unequal tables, a duration that is not finite and
    /// > 0, or `cycles = 0`.
    pub fn periodic(u_star: &[f64], durations: &[f64], cycles: usize) -> Result<Self, Error> {
        if u_star.is_empty() || u_star.len() != durations.len() || cycles == 0 {
            return Err(Error::param(
                "durations.len()",
                durations.len() as f64,
                "equal to u_star.len(), at least 1, with cycles >= 1",
            ));
        }
        let (mut times, mut values, mut t) = (Vec::new(), Vec::new(), 0.0);
        for _ in 0..cycles {
            for (&u, &d) in u_star.iter().zip(durations) {
                crate::error::positive("durations", d)?;
                times.push(t);
                values.push(u);
                t += d;
            }
        }
        WindSeries::new(&times, &values, Interpolation::Constant)
    }

    /// The wind at time `t` (s).
    pub fn at(&self, t: f64) -> Wind {
        let n = self.times.len();
        // The first index whose time is > t.
        let k = self.times.partition_point(|&tk| tk <= t);
        let u_star = if k == 0 {
            self.u_star[0]
        } else if k == n {
            self.u_star[n - 1]
        } else {
            match self.interpolation {
                Interpolation::Constant => self.u_star[k - 1],
                Interpolation::Linear => {
                    let (t0, t1) = (self.times[k - 1], self.times[k]);
                    let (u0, u1) = (self.u_star[k - 1], self.u_star[k]);
                    // t0 ≤ t < t1, so t1 − t0 > 0; halved where it overflows (times of
                    // opposite signs near f64::MAX).
                    let width = t1 - t0;
                    let f = if width.is_finite() {
                        (t - t0) / width
                    } else {
                        (0.5 * t - 0.5 * t0) / (0.5 * t1 - 0.5 * t0)
                    };
                    u0 + (u1 - u0) * f.clamp(0.0, 1.0)
                }
            }
        };
        Wind {
            u_star,
            direction: 0.0,
        }
    }

    /// The time average of `f(u*)` over `[t0, t1]` (s), by the midpoint rule on `n` intervals
    /// (e.g. of the saturated flux, to compare a run's migration with the mean transport).
    pub fn mean_of(&self, t0: f64, t1: f64, n: usize, f: impl Fn(f64) -> f64) -> f64 {
        let n = n.max(1);
        let h = (t1 - t0) / n as f64;
        (0..n)
            .map(|k| f(self.at(t0 + (k as f64 + 0.5) * h).u_star))
            .sum::<f64>()
            / n as f64
    }
}

impl Model for WindSeries {
    fn name(&self) -> &'static str {
        "wind"
    }
    fn role(&self) -> Role {
        Role::Forcing
    }
    fn writes(&self) -> &[Field] {
        &[Field::Wind]
    }
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        state.wind = self.at(state.time);
        Ok(StepInfo::default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_linear_series_interpolates_and_holds_its_ends() {
        let s = WindSeries::new(&[10.0, 20.0], &[0.3, 0.5], Interpolation::Linear).unwrap();
        assert_eq!(s.at(0.0).u_star, 0.3);
        assert_eq!(s.at(10.0).u_star, 0.3);
        assert!((s.at(15.0).u_star - 0.4).abs() < 1e-15);
        assert_eq!(s.at(20.0).u_star, 0.5);
        assert_eq!(s.at(1e9).u_star, 0.5);
    }

    #[test]
    fn extreme_times_interpolate_to_finite_winds() {
        let tiny = WindSeries::new(&[0.0, 5e-324], &[0.3, 0.5], Interpolation::Linear).unwrap();
        assert_eq!(tiny.at(0.0).u_star, 0.3);
        let wide =
            WindSeries::new(&[-f64::MAX, f64::MAX], &[0.3, 0.5], Interpolation::Linear).unwrap();
        assert!((wide.at(0.0).u_star - 0.4).abs() < 1e-15);
        assert!((wide.at(f64::MAX / 2.0).u_star - 0.45).abs() < 1e-15);
    }

    #[test]
    fn a_constant_series_steps_at_its_times() {
        let s = WindSeries::new(&[0.0, 5.0], &[0.3, 0.5], Interpolation::Constant).unwrap();
        assert_eq!(s.at(4.999).u_star, 0.3);
        assert_eq!(s.at(5.0).u_star, 0.5);
    }

    #[test]
    fn a_periodic_regime_alternates() {
        let s = WindSeries::periodic(&[0.4, 0.5], &[2.0, 3.0], 2).unwrap();
        let at = |t: f64| s.at(t).u_star;
        assert_eq!(
            [at(0.0), at(1.9), at(2.0), at(4.9), at(5.0), at(7.0)],
            [0.4, 0.4, 0.5, 0.5, 0.4, 0.5]
        );
        // The mean of u* over one period: (2 · 0.4 + 3 · 0.5) / 5.
        assert!((s.mean_of(0.0, 5.0, 5000, |u| u) - 0.46).abs() < 1e-12);
    }

    #[test]
    fn bad_tables_are_refused() {
        use Interpolation::Linear;
        assert!(WindSeries::new(&[], &[], Linear).is_err());
        assert!(WindSeries::new(&[0.0, 1.0], &[0.3], Linear).is_err());
        assert!(WindSeries::new(&[1.0, 1.0], &[0.3, 0.4], Linear).is_err());
        assert!(WindSeries::new(&[0.0, f64::NAN], &[0.3, 0.4], Linear).is_err());
        assert!(WindSeries::new(&[0.0], &[-0.1], Linear).is_err());
        assert!(WindSeries::periodic(&[0.4], &[0.0], 1).is_err());
        assert!(ConstantWind::new(f64::INFINITY).is_err());
    }
}
