//! Forcing as data: the wind, set in [`State::wind`] by a [`Role::Forcing`] component from the
//! state's time — a constant wind ([`ConstantWind`]) or a time series ([`WindSeries`]) of shear
//! velocities and directions, also a periodic regime of several winds
//! ([`WindSeries::regime`]).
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

    /// A constant wind of shear velocity `u_star` (m s⁻¹) blowing towards `direction` (rad
    /// from +x towards +y).
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `u_star` is negative or a value is not finite.
    pub fn towards(u_star: f64, direction: f64) -> Result<Self, Error> {
        let wind = Wind { u_star, direction };
        wind.validate()?;
        Ok(ConstantWind { wind })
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

/// A wind given as a table of times (s), shear velocities (m s⁻¹) and directions (rad from +x
/// towards +y; all 0, along +x, unless given by [`WindSeries::with_directions`]).
///
/// Before the first time the wind is the first value, after the last time the last value;
/// between, [`Interpolation`] decides: a linear series turns the direction along the shorter
/// arc between two points (from 170° to −170° through 180°, not through 0°). The table is made
/// once; looking a time up allocates nothing.
///
/// The standard model follows any direction, on periodic and open axes (an open edge the wind
/// comes from lets in the [`crate::ConstantInflux`]). A component of your own reads
/// [`State::wind`].
#[derive(Debug, Clone, PartialEq)]
pub struct WindSeries {
    times: Vec<f64>,
    u_star: Vec<f64>,
    direction: Vec<f64>,
    interpolation: Interpolation,
}

/// The signed turn (rad) from the direction `from` to `to` along the shorter arc, in
/// `[−π, π]`; exactly 0 where the two are equal.
fn turn(from: f64, to: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let d = (to - from) % TAU;
    if d > PI {
        d - TAU
    } else if d < -PI {
        d + TAU
    } else {
        d
    }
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
            direction: vec![0.0; times.len()],
            interpolation,
        })
    }

    /// The series with the wind at its `k`-th time blowing towards `directions[k]` (rad from
    /// +x towards +y).
    ///
    /// ```
    /// use dunefield::forcing::{Interpolation, WindSeries};
    /// use std::f64::consts::PI;
    /// let s = WindSeries::new(&[0.0, 10.0], &[0.4, 0.4], Interpolation::Linear)?
    ///     .with_directions(&[0.9 * PI, -0.9 * PI])?;
    /// // Half way the wind has turned through π (the shorter arc), not through 0.
    /// assert!((s.at(5.0).direction.abs() - PI).abs() < 1e-12);
    /// # Ok::<(), dunefield::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `directions` is not as long as the table or holds a value
    /// that is not finite.
    pub fn with_directions(mut self, directions: &[f64]) -> Result<Self, Error> {
        if directions.len() != self.times.len() {
            return Err(Error::param(
                "directions.len()",
                directions.len() as f64,
                "equal to times.len()",
            ));
        }
        if let Some(&d) = directions.iter().find(|d| !d.is_finite()) {
            return Err(Error::param("directions", d, "finite"));
        }
        self.direction = directions.to_vec();
        Ok(self)
    }

    /// A periodic regime: `u_star[k]` for `durations[k]` seconds in turn, repeated `cycles`
    /// times from `t = 0` (piecewise constant; after the last cycle the last value holds).
    ///
    /// # Errors
    /// [`Error::BadParameter`] for empty or unequal tables, a duration that is not finite and
    /// > 0, or `cycles = 0`.
    pub fn periodic(u_star: &[f64], durations: &[f64], cycles: usize) -> Result<Self, Error> {
        WindSeries::regime(u_star, &vec![0.0; u_star.len()], durations, cycles)
    }

    /// A periodic regime of winds that blow from different directions: `u_star[k]` (m s⁻¹)
    /// towards `directions[k]` (rad from +x towards +y) for `durations[k]` seconds in turn,
    /// repeated `cycles` times from `t = 0` — e.g. wind A for a days, then wind B for b days.
    /// Piecewise constant; after the last cycle the last wind holds.
    ///
    /// ```
    /// use dunefield::forcing::WindSeries;
    /// use dunefield::DAY;
    /// // A bimodal regime: 0.45 m/s at +30° for 10 days, then at −30° for 10 days, 5 times.
    /// let a = 30f64.to_radians();
    /// let s = WindSeries::regime(&[0.45, 0.45], &[a, -a], &[10.0 * DAY, 10.0 * DAY], 5)?;
    /// assert_eq!(s.at(12.0 * DAY).direction, -a);
    /// assert_eq!(s.at(21.0 * DAY).direction, a);
    /// # Ok::<(), dunefield::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::BadParameter`] for empty or unequal tables, a duration that is not positive
    /// and finite, a shear velocity that is negative or not finite, a direction that is not
    /// finite, or `cycles = 0`.
    pub fn regime(
        u_star: &[f64],
        directions: &[f64],
        durations: &[f64],
        cycles: usize,
    ) -> Result<Self, Error> {
        if u_star.is_empty()
            || u_star.len() != durations.len()
            || directions.len() != durations.len()
            || cycles == 0
        {
            return Err(Error::param(
                "durations.len()",
                durations.len() as f64,
                "equal to u_star.len() and directions.len(), at least 1, with cycles >= 1",
            ));
        }
        let n = cycles.saturating_mul(u_star.len());
        let (mut times, mut values, mut dirs, mut t) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            0.0,
        );
        for _ in 0..cycles {
            for ((&u, &a), &d) in u_star.iter().zip(directions).zip(durations) {
                crate::error::positive("durations", d)?;
                times.push(t);
                values.push(u);
                dirs.push(a);
                t += d;
            }
        }
        WindSeries::new(&times, &values, Interpolation::Constant)?.with_directions(&dirs)
    }

    /// The wind at time `t` (s).
    pub fn at(&self, t: f64) -> Wind {
        let n = self.times.len();
        // The first index whose time is > t.
        let k = self.times.partition_point(|&tk| tk <= t);
        let point = |k: usize| Wind {
            u_star: self.u_star[k],
            direction: self.direction[k],
        };
        if k == 0 {
            point(0)
        } else if k == n {
            point(n - 1)
        } else {
            match self.interpolation {
                Interpolation::Constant => point(k - 1),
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
                    let f = f.clamp(0.0, 1.0);
                    let d0 = self.direction[k - 1];
                    Wind {
                        u_star: u0 + (u1 - u0) * f,
                        direction: d0 + turn(d0, self.direction[k]) * f,
                    }
                }
            }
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
    fn directions_step_turn_the_short_way_and_default_to_along_x() {
        use std::f64::consts::PI;
        let plain = WindSeries::new(&[0.0, 5.0], &[0.3, 0.5], Interpolation::Linear).unwrap();
        assert_eq!(plain.at(2.5).direction.to_bits(), 0f64.to_bits());
        let s = plain.with_directions(&[0.1, 0.5]).unwrap();
        assert!((s.at(2.5).direction - 0.3).abs() < 1e-15);
        assert_eq!((s.at(-1.0).direction, s.at(9.0).direction), (0.1, 0.5));
        // Across the ±π cut, and from just below 2π to just above 0: the shorter arc.
        let wrap = WindSeries::new(&[0.0, 4.0], &[0.4, 0.4], Interpolation::Linear)
            .unwrap()
            .with_directions(&[0.9 * PI, -0.9 * PI])
            .unwrap();
        assert!((wrap.at(1.0).direction - 0.95 * PI).abs() < 1e-12);
        assert!((wrap.at(2.0).direction - PI).abs() < 1e-12);
        let near = WindSeries::new(&[0.0, 2.0], &[0.4, 0.4], Interpolation::Linear)
            .unwrap()
            .with_directions(&[2.0 * PI - 0.1, 0.1])
            .unwrap();
        assert!((near.at(1.0).direction - 2.0 * PI).abs() < 1e-12);
        assert_eq!(turn(-3.0, -3.0), 0.0);
        // The turn ends on the same direction, by at most half a circle.
        for (a, b) in [(0.0, 3.0), (3.0, -3.0), (-3.1, 3.1), (10.0, -10.0)] {
            let t: f64 = turn(a, b);
            assert!(t.abs() <= PI, "{a} → {b}: {t}");
            let end: f64 = a + t;
            assert!(
                (end.cos() - b.cos()).abs() < 1e-12 && (end.sin() - b.sin()).abs() < 1e-12,
                "{a} → {b}: {t}"
            );
        }
        let c = WindSeries::new(&[0.0, 5.0], &[0.3, 0.5], Interpolation::Constant)
            .unwrap()
            .with_directions(&[1.0, -1.0])
            .unwrap();
        assert_eq!([c.at(4.9).direction, c.at(5.0).direction], [1.0, -1.0]);
    }

    #[test]
    fn a_regime_of_directions_alternates_and_periodic_is_along_x() {
        let s = WindSeries::regime(&[0.4, 0.5], &[0.5, -0.5], &[2.0, 3.0], 2).unwrap();
        let at = |t: f64| (s.at(t).u_star, s.at(t).direction);
        assert_eq!(
            [at(0.0), at(2.0), at(5.0), at(7.5)],
            [(0.4, 0.5), (0.5, -0.5), (0.4, 0.5), (0.5, -0.5)]
        );
        let p = WindSeries::periodic(&[0.4, 0.5], &[2.0, 3.0], 2).unwrap();
        assert!((0..20).all(|k| p.at(f64::from(k) * 0.5).direction == 0.0));
        assert!(WindSeries::regime(&[0.4], &[0.0, 1.0], &[2.0], 1).is_err());
        assert!(WindSeries::regime(&[0.4], &[f64::NAN], &[2.0], 1).is_err());
        assert!(WindSeries::regime(&[-0.4], &[0.0], &[2.0], 1).is_err());
    }

    #[test]
    fn bad_tables_are_refused() {
        let s = WindSeries::new(&[0.0, 1.0], &[0.3, 0.4], Interpolation::Linear).unwrap();
        assert!(matches!(
            s.clone().with_directions(&[0.0]),
            Err(Error::BadParameter {
                name: "directions.len()",
                ..
            })
        ));
        assert!(matches!(
            s.with_directions(&[0.0, f64::INFINITY]),
            Err(Error::BadParameter { name: "directions", value, .. }) if value == f64::INFINITY
        ));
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
