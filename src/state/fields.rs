//! The model state: every field on the grid, and the model time.

use super::scan::{all_finite_slice, largest_magnitude};
use ndarray::{Array1, Array2, ArrayRef2};

use super::Grid;
use crate::error::{Error, non_negative, positive};
use crate::memory;

/// Bytes of the fields of a [`State`] on an `nx × ny` grid (cells, faces and the inlet row),
/// saturating instead of overflowing.
pub(crate) fn state_bytes(nx: usize, ny: usize) -> u128 {
    // h, ground, h_sep, τx, τy, ρ, ux, uy; the bubble mask; qx, qy; the inflows.
    let cells = (nx as u128).saturating_mul(ny as u128);
    cells
        .saturating_mul(8 * 8 + 1)
        .saturating_add(memory::bytes_of::<f64>(super::faces(nx, ny)))
        .saturating_add(memory::bytes_of::<f64>(ny))
        .saturating_add(memory::bytes_of::<f64>(nx))
}

/// All fields of the dune model on one [`Grid`], and the model time.
///
/// Components read and write these fields; they own only parameters and scratch. The fields are
/// public so that a hand-written loop can read and set them; their shapes must stay as listed
/// (every component checks them, cheaply, before it touches anything).
///
/// | field | shape | unit | meaning |
/// |---|---|---|---|
/// | `h` | `(ny, nx)` | m | height of the sand surface |
/// | `ground` | `(ny, nx)` | m | height of the non-erodible ground, `ground ≤ h` |
/// | `h_sep` | `(ny, nx)` | m | separation envelope `max(h, s)` |
/// | `bubble` | `(ny, nx)` | – | `true` in cells inside a separation bubble |
/// | `tau_x`, `tau_y` | `(ny, nx)` | Pa | wind shear stress on the surface |
/// | `qx` | `(ny, nx + 1)` | kg m⁻¹ s⁻¹ | sand flux through the x faces; `qx[[j, i]]` is the face at `x = i dx` |
/// | `qy` | `(ny + 1, nx)` | kg m⁻¹ s⁻¹ | sand flux through the y faces; `qy[[j, i]]` is the face at `y = j dy` |
/// | `rho` | `(ny, nx)` | kg m⁻² | saltating grain density (height-integrated) |
/// | `ux`, `uy` | `(ny, nx)` | m s⁻¹ | grain velocity |
/// | `inflow` | `(ny)` | kg m⁻¹ s⁻¹ | flux entering through the open x edge the wind comes from, per row (set by a boundary plug-in) |
/// | `inflow_y` | `(nx)` | kg m⁻¹ s⁻¹ | flux entering through the open y edge the wind comes from, per column (set by a boundary plug-in) |
/// | `wind` | – | m s⁻¹, rad | the wind forcing: shear velocity and direction ([`Wind`]; calm until a forcing sets it) |
///
/// On a periodic axis the first and last face are the same face; components keep them equal.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    grid: Grid,
    /// Height of the sand surface, m.
    pub h: Array2<f64>,
    /// Height of the non-erodible ground, m.
    pub ground: Array2<f64>,
    /// Separation envelope `h_sep = max(h, s)`, m.
    pub h_sep: Array2<f64>,
    /// Bubble mask: `true` inside a separation bubble.
    pub bubble: Array2<bool>,
    /// Wind shear stress along x, Pa.
    pub tau_x: Array2<f64>,
    /// Wind shear stress along y, Pa.
    pub tau_y: Array2<f64>,
    /// Mass flux through the x faces, shape `(ny, nx + 1)`, kg m⁻¹ s⁻¹.
    pub qx: Array2<f64>,
    /// Mass flux through the y faces, shape `(ny + 1, nx)`, kg m⁻¹ s⁻¹.
    pub qy: Array2<f64>,
    /// Saltating grain density, kg m⁻².
    pub rho: Array2<f64>,
    /// Grain velocity along x, m s⁻¹.
    pub ux: Array2<f64>,
    /// Grain velocity along y, m s⁻¹.
    pub uy: Array2<f64>,
    /// Flux entering through the open x edge the wind comes from (the inlet: `x = 0` for a
    /// wind with a component along +x, `x = nx dx` for one along −x), per row, kg m⁻¹ s⁻¹ ≥ 0
    /// (ignored on a periodic x axis and under a wind along y).
    pub inflow: Array1<f64>,
    /// Flux entering through the open y edge the wind comes from (`y = 0` for a wind with a
    /// component along +y, `y = ny dy` for one along −y), per column, kg m⁻¹ s⁻¹ ≥ 0 (ignored
    /// on a periodic y axis, on a profile and under a wind along x).
    pub inflow_y: Array1<f64>,
    /// The wind: shear velocity of the undisturbed wind and its direction. Set by a forcing
    /// component ([`crate::forcing`]) from `time`, or by hand; read by the shear stress.
    /// Calm ([`Wind::default`]) in a new state.
    pub wind: Wind,
    /// Model time, s.
    pub time: f64,
    /// Steps taken since the state was made.
    pub steps: u64,
    /// The step an adaptive integrator proposes for the next step, s
    /// ([`crate::integrator::StepControl`]); `None` until it has taken a step. Part of the
    /// state so that a run resumed from a saved state continues with the same steps.
    pub dt_next: Option<f64>,
}

impl State {
    /// A flat sand bed `depth` metres thick over flat non-erodible ground at height 0.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `depth` is negative or not finite; [`Error::OutOfMemory`] if
    /// the fields cannot be allocated.
    pub fn flat(grid: &Grid, depth: f64) -> Result<Self, Error> {
        non_negative("depth", depth)?;
        let h = memory::array("State::h", grid.shape(), depth)?;
        let ground = memory::array("State::ground", grid.shape(), 0.0)?;
        Self::assemble(grid, h, ground)
    }

    /// The user's own surface `h` over the user's own ground (e.g. read from `.npy`).
    ///
    /// Arrays in any memory layout are accepted (a column-major array is copied into the
    /// row-major layout the components need).
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] if a shape is not `(ny, nx)`, [`Error::NonFinite`] for NaN or
    /// infinite values, [`Error::SandBelowGround`] where `h < ground`; [`Error::OutOfMemory`]
    /// if the other fields cannot be allocated.
    pub fn from_arrays(grid: &Grid, h: Array2<f64>, ground: Array2<f64>) -> Result<Self, Error> {
        check_shape("h", &h, grid.shape())?;
        check_shape("ground", &ground, grid.shape())?;
        check_finite("h", &h)?;
        check_finite("ground", &ground)?;
        let standard = |what, a: Array2<f64>| {
            if a.is_standard_layout() {
                Ok(a)
            } else {
                memory::copy(what, &a)
            }
        };
        let (h, ground) = (standard("State::h", h)?, standard("State::ground", ground)?);
        let state = Self::assemble(grid, h, ground)?;
        state.check_ground()?;
        Ok(state)
    }

    /// Adds one Gaussian hill `height · exp(−r² / (2 width²))` centred at `(x0, y0)` (m) to the
    /// sand surface. On a profile (`ny = 1`) `r = |x − x0|` and `y0` is ignored. Distances wrap
    /// across periodic axes, so a hill near an edge continues on the other side.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if a value is not finite or `width ≤ 0`; [`Error::NonFinite`]
    /// if the hill's heights are not finite numbers (e.g. a width so small that `r² / width²`
    /// is not a number).
    pub fn with_hill(mut self, x0: f64, y0: f64, height: f64, width: f64) -> Result<Self, Error> {
        for (name, v) in [("x0", x0), ("y0", y0), ("height", height)] {
            if !v.is_finite() {
                return Err(Error::param(name, v, "finite"));
            }
        }
        positive("width", width)?;
        self.add_hill(x0, y0, height, width);
        check_finite("h", &self.h)?;
        self.check_ground()?;
        Ok(self)
    }

    /// Adds `count` small Gaussian hills (as [`State::with_hill`]) of heights drawn uniformly in
    /// `[0, height]` at centres drawn uniformly over the domain, from a seeded generator
    /// (SplitMix64), so the same seed gives the same surface on every machine and version.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `height < 0`, `width ≤ 0` or a value is not finite.
    pub fn with_random_hills(
        mut self,
        count: usize,
        height: f64,
        width: f64,
        seed: u64,
    ) -> Result<Self, Error> {
        non_negative("height", height)?;
        positive("width", width)?;
        let mut rng = SplitMix64(seed);
        let (lx, ly) = (self.grid.length_x(), self.grid.length_y());
        for _ in 0..count {
            let x0 = rng.uniform() * lx;
            let y0 = rng.uniform() * ly;
            let hh = rng.uniform() * height;
            self.add_hill(x0, y0, hh, width);
        }
        check_finite("h", &self.h)?;
        Ok(self)
    }

    fn add_hill(&mut self, x0: f64, y0: f64, height: f64, width: f64) {
        let g = self.grid;
        let dist = |d: f64, len: f64, periodic: bool| {
            if periodic {
                d - len * (d / len).round()
            } else {
                d
            }
        };
        let px = g.x_boundary().is_periodic();
        let py = g.y_boundary().is_periodic();
        for ((j, i), h) in self.h.indexed_iter_mut() {
            let rx = dist(g.x(i) - x0, g.length_x(), px);
            let ry = if g.ny() == 1 {
                0.0
            } else {
                dist(g.y(j) - y0, g.length_y(), py)
            };
            *h += height * (-(rx * rx + ry * ry) / (2.0 * width * width)).exp();
        }
        self.h_sep.assign(&self.h);
    }

    fn assemble(grid: &Grid, h: Array2<f64>, ground: Array2<f64>) -> Result<Self, Error> {
        let shape = grid.shape();
        let cell = |what| memory::array(what, shape, 0.0);
        Ok(State {
            grid: *grid,
            h_sep: memory::copy("State::h_sep", &h)?,
            h,
            ground,
            bubble: memory::array("State::bubble", shape, false)?,
            tau_x: cell("State::tau_x")?,
            tau_y: cell("State::tau_y")?,
            qx: memory::array("State::qx", grid.x_faces_shape(), 0.0)?,
            qy: memory::array("State::qy", grid.y_faces_shape(), 0.0)?,
            rho: cell("State::rho")?,
            ux: cell("State::ux")?,
            uy: cell("State::uy")?,
            inflow: Array1::from(memory::filled("State::inflow", shape.0, 0.0)?),
            inflow_y: Array1::from(memory::filled("State::inflow_y", shape.1, 0.0)?),
            wind: Wind::default(),
            time: 0.0,
            steps: 0,
            dt_next: None,
        })
    }

    /// Bytes of the fields of a state on `grid` (what [`State::flat`] allocates).
    pub fn memory_bytes(grid: &Grid) -> u128 {
        state_bytes(grid.nx(), grid.ny())
    }

    /// A copy of this state, or [`Error::OutOfMemory`] where `clone` would abort the process.
    ///
    /// # Errors
    /// [`Error::OutOfMemory`] if the copy's fields cannot be allocated.
    pub fn try_clone(&self) -> Result<State, Error> {
        let mut copy = Self::assemble(
            &self.grid,
            memory::copy("State::h", &self.h)?,
            memory::copy("State::ground", &self.ground)?,
        )?;
        copy.copy_from(self);
        Ok(copy)
    }

    /// The grid this state lives on.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Erodible sand thickness `h − ground` summed over the grid times the cell area: the bulk
    /// sand volume, m³ (per `dy` of width on a profile).
    pub fn sand_volume(&self) -> f64 {
        let sum: f64 = self
            .h
            .iter()
            .zip(self.ground.iter())
            .map(|(h, g)| h - g)
            .sum();
        sum * self.grid.cell_area()
    }

    /// Checks every field's shape and memory layout (cheap, O(1)); components call it before
    /// touching the state.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] naming the first field whose shape is wrong; [`Error::Layout`]
    /// for a field that is not in row-major (standard) layout, e.g. a column-major array
    /// assigned to `state.h`.
    pub fn check_shapes(&self) -> Result<(), Error> {
        let cell = self.grid.shape();
        for (field, a) in self.f64_fields() {
            if !a.is_standard_layout() {
                return Err(Error::Layout { field });
            }
        }
        if !self.bubble.is_standard_layout() {
            return Err(Error::Layout { field: "bubble" });
        }
        check_shape("h", &self.h, cell)?;
        check_shape("ground", &self.ground, cell)?;
        check_shape("h_sep", &self.h_sep, cell)?;
        if self.bubble.dim() != cell {
            return Err(Error::ShapeMismatch {
                field: "bubble",
                expected: cell,
                found: self.bubble.dim(),
            });
        }
        check_shape("tau_x", &self.tau_x, cell)?;
        check_shape("tau_y", &self.tau_y, cell)?;
        check_shape("qx", &self.qx, self.grid.x_faces_shape())?;
        check_shape("qy", &self.qy, self.grid.y_faces_shape())?;
        check_shape("rho", &self.rho, cell)?;
        check_shape("ux", &self.ux, cell)?;
        check_shape("uy", &self.uy, cell)?;
        if self.inflow.len() != cell.0 {
            return Err(Error::ShapeMismatch {
                field: "inflow",
                expected: (cell.0, 1),
                found: (self.inflow.len(), 1),
            });
        }
        if self.inflow_y.len() != cell.1 {
            return Err(Error::ShapeMismatch {
                field: "inflow_y",
                expected: (cell.1, 1),
                found: (self.inflow_y.len(), 1),
            });
        }
        Ok(())
    }

    /// Full validation (O(cells), run once by [`crate::Stepper::init`]): shapes, every field
    /// finite (`h`, `ground`, `h_sep`, `tau_x`, `tau_y`, `qx`, `qy`, `rho`, `ux`, `uy`,
    /// `inflow`, `time`), and `h ≥ ground` everywhere.
    ///
    /// # Errors
    /// The first problem found, as [`Error::ShapeMismatch`], [`Error::NonFinite`] (naming the
    /// field and index; `inflow[j]` is reported at `[j, 0]`, `inflow_y[i]` at `[0, i]`), [`Error::BadParameter`] for a
    /// non-finite `time`, or [`Error::SandBelowGround`].
    pub fn validate(&self) -> Result<(), Error> {
        self.check_shapes()?;
        if let Some((field, j, i, value)) = self.first_non_finite() {
            return Err(Error::NonFinite { field, j, i, value });
        }
        if !self.time.is_finite() {
            return Err(Error::param("time", self.time, "finite"));
        }
        self.wind.validate()?;
        if let Some(dt) = self.dt_next {
            crate::error::positive("dt_next", dt)?;
        }
        self.check_ground()
    }

    /// Makes `self` a copy of `other` (a state on the same grid, shapes checked), reusing
    /// `self`'s arrays: no allocation.
    pub(crate) fn copy_from(&mut self, other: &State) {
        let State {
            grid,
            h,
            ground,
            h_sep,
            bubble,
            tau_x,
            tau_y,
            qx,
            qy,
            rho,
            ux,
            uy,
            inflow,
            inflow_y,
            wind,
            time,
            steps,
            dt_next,
        } = self;
        *grid = other.grid;
        h.assign(&other.h);
        ground.assign(&other.ground);
        h_sep.assign(&other.h_sep);
        bubble.assign(&other.bubble);
        tau_x.assign(&other.tau_x);
        tau_y.assign(&other.tau_y);
        qx.assign(&other.qx);
        qy.assign(&other.qy);
        rho.assign(&other.rho);
        ux.assign(&other.ux);
        uy.assign(&other.uy);
        inflow.assign(&other.inflow);
        inflow_y.assign(&other.inflow_y);
        *wind = other.wind;
        *time = other.time;
        *steps = other.steps;
        *dt_next = other.dt_next;
    }

    /// The `f64` cell and face fields with their names, in a fixed order (`h`, `ground`,
    /// `h_sep`, `tau_x`, `tau_y`, `qx`, `qy`, `rho`, `ux`, `uy`). Destructures the state
    /// exhaustively, so a field added to `State` fails to compile here until it is listed (the
    /// checkpoint writes what this lists).
    pub(crate) fn f64_fields(&self) -> [(&'static str, &Array2<f64>); 10] {
        let State {
            grid: _,
            h,
            ground,
            h_sep,
            bubble: _,
            tau_x,
            tau_y,
            qx,
            qy,
            rho,
            ux,
            uy,
            inflow: _,
            inflow_y: _,
            wind: _,
            time: _,
            steps: _,
            dt_next: _,
        } = self;
        [
            ("h", h),
            ("ground", ground),
            ("h_sep", h_sep),
            ("tau_x", tau_x),
            ("tau_y", tau_y),
            ("qx", qx),
            ("qy", qy),
            ("rho", rho),
            ("ux", ux),
            ("uy", uy),
        ]
    }

    /// As [`State::f64_fields`], mutable.
    #[cfg(feature = "checkpoint")]
    pub(crate) fn f64_fields_mut(&mut self) -> [(&'static str, &mut Array2<f64>); 10] {
        let s = self;
        [
            ("h", &mut s.h),
            ("ground", &mut s.ground),
            ("h_sep", &mut s.h_sep),
            ("tau_x", &mut s.tau_x),
            ("tau_y", &mut s.tau_y),
            ("qx", &mut s.qx),
            ("qy", &mut s.qy),
            ("rho", &mut s.rho),
            ("ux", &mut s.ux),
            ("uy", &mut s.uy),
        ]
    }

    pub(crate) fn check_ground(&self) -> Result<(), Error> {
        match self.first_below_ground() {
            Some((j, i, h, ground)) => Err(Error::SandBelowGround { j, i, h, ground }),
            None => Ok(()),
        }
    }

    /// The first cell (in row-major order) with `h < ground`, as `(j, i, h, ground)`.
    pub(crate) fn first_below_ground(&self) -> Option<(usize, usize, f64, f64)> {
        self.h
            .indexed_iter()
            .zip(self.ground.iter())
            .find(|((_, h), g)| **h < **g)
            .map(|(((j, i), h), g)| (j, i, *h, *g))
    }

    /// The first non-finite value of the `f64` fields (in [`State::f64_fields`] order) or of
    /// `inflow` (reported at `[j, 0]`) or `inflow_y` (at `[0, i]`), as `(field, j, i, value)`. Each field is first scanned
    /// without an early exit ([`all_finite`]); the index is looked for only where that fails.
    pub(crate) fn first_non_finite(&self) -> Option<(&'static str, usize, usize, f64)> {
        self.first_non_finite_field()
            .or_else(|| self.first_non_finite_forcing())
    }

    /// [`State::first_non_finite`] of the `f64` fields alone.
    pub(crate) fn first_non_finite_field(&self) -> Option<(&'static str, usize, usize, f64)> {
        for (field, a) in self.f64_fields() {
            if !all_finite(a)
                && let Some(((j, i), &value)) = a.indexed_iter().find(|(_, v)| !v.is_finite())
            {
                return Some((field, j, i, value));
            }
        }
        None
    }

    /// [`State::first_non_finite`] of `inflow`, `inflow_y` and the wind alone.
    pub(crate) fn first_non_finite_forcing(&self) -> Option<(&'static str, usize, usize, f64)> {
        // One vectorised pass first (the search below walks the arrays value by value).
        let finite = |a: &ndarray::Array1<f64>| a.as_slice().is_some_and(all_finite_slice);
        if finite(&self.inflow)
            && finite(&self.inflow_y)
            && self.wind.u_star.is_finite()
            && self.wind.direction.is_finite()
        {
            return None;
        }
        let wind = [
            ("wind.u_star", self.wind.u_star),
            ("wind.direction", self.wind.direction),
        ];
        self.inflow
            .indexed_iter()
            .find(|(_, v)| !v.is_finite())
            .map(|(j, &value)| ("inflow", j, 0, value))
            .or_else(|| {
                self.inflow_y
                    .indexed_iter()
                    .find(|(_, v)| !v.is_finite())
                    .map(|(i, &value)| ("inflow_y", 0, i, value))
            })
            .or_else(|| {
                wind.into_iter()
                    .find(|(_, v)| !v.is_finite())
                    .map(|(field, value)| (field, 0, 0, value))
            })
    }
}

/// The wind that drives the model: the shear velocity `u*` of the undisturbed boundary layer
/// over a flat bed, and the direction it blows towards.
///
/// The direction is an angle in radians from the +x axis towards +y. Every component of the
/// standard model follows any direction (the shear kernel, the separation bubble and the
/// saltation march along the wind or its favoured axis, the step estimate for the modes along
/// it), on periodic and open axes; sand enters through the open edges the wind comes from
/// (`State::inflow`, `State::inflow_y`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct Wind {
    /// Shear velocity, m s⁻¹ (≥ 0; 0 is calm).
    pub u_star: f64,
    /// Direction the wind blows towards, rad from +x (0: along +x).
    pub direction: f64,
}

impl Wind {
    /// A wind of shear velocity `u_star` (m s⁻¹) along +x.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `u_star` is negative or not finite.
    pub fn along_x(u_star: f64) -> Result<Self, Error> {
        non_negative("wind.u_star", u_star)?;
        Ok(Wind {
            u_star,
            direction: 0.0,
        })
    }

    /// Checks that `u_star` is finite and ≥ 0 and `direction` finite.
    ///
    /// # Errors
    /// [`Error::BadParameter`] naming the value.
    pub fn validate(&self) -> Result<(), Error> {
        non_negative("wind.u_star", self.u_star)?;
        if !self.direction.is_finite() {
            return Err(Error::param("wind.direction", self.direction, "finite"));
        }
        Ok(())
    }
}

/// Checks that `a` has shape `expected`.
pub(crate) fn check_shape(
    field: &'static str,
    a: &ArrayRef2<f64>,
    expected: (usize, usize),
) -> Result<(), Error> {
    if a.dim() == expected {
        Ok(())
    } else {
        Err(Error::ShapeMismatch {
            field,
            expected,
            found: a.dim(),
        })
    }
}

/// `v.is_finite()` as one floating-point comparison, which a loop without an early exit
/// vectorises with baseline x86-64 instructions (a test of the exponent bits needs 64-bit
/// integer compares, which SSE2 lacks): `v − v` is exactly 0 for a finite `v` and NaN for an
/// infinite or NaN one, and NaN compares unequal.
#[inline(always)]
#[allow(clippy::eq_op)]
pub(crate) fn finite_fast(v: f64) -> bool {
    v - v == 0.0
}

/// Whether every value of `a` is finite: one contiguous pass in the usual case, without an
/// early exit, so that the pass vectorises ([`all_finite_slice`]).
pub(crate) fn all_finite(a: &ArrayRef2<f64>) -> bool {
    match a.as_slice_memory_order() {
        Some(s) => all_finite_slice(s),
        None => !a.iter().fold(false, |bad, v| bad | !finite_fast(*v)),
    }
}

/// The largest `|v|` of `a`, ignoring NaN as `f64::max` does (0 if there is none): one
/// contiguous pass in lanes in the usual case ([`largest_magnitude`]), the same value.
pub(crate) fn max_abs(a: &ArrayRef2<f64>) -> f64 {
    match a.as_slice_memory_order() {
        Some(s) => largest_magnitude(s),
        None => a.iter().fold(0.0, |m, v| m.max(v.abs())),
    }
}

/// The contiguous values of a row-major array, or [`Error::Layout`] naming `field`.
pub(crate) fn contiguous<'a, T>(field: &'static str, a: &'a Array2<T>) -> Result<&'a [T], Error> {
    a.as_slice().ok_or(Error::Layout { field })
}

/// [`contiguous`], mutable.
pub(crate) fn contiguous_mut<'a, T>(
    field: &'static str,
    a: &'a mut Array2<T>,
) -> Result<&'a mut [T], Error> {
    a.as_slice_mut().ok_or(Error::Layout { field })
}

/// Returns the first non-finite value of `a` as an error.
pub(crate) fn check_finite(field: &'static str, a: &ArrayRef2<f64>) -> Result<(), Error> {
    // The index is looked for only when the pass fails.
    if all_finite(a) {
        return Ok(());
    }
    match a.indexed_iter().find(|(_, v)| !v.is_finite()) {
        None => Ok(()),
        Some(((j, i), &value)) => Err(Error::NonFinite { field, j, i, value }),
    }
}

/// SplitMix64 (Steele, Lea & Flood 2014): a tiny generator whose output for a seed is fixed
/// forever, so seeded initial surfaces are reproducible across versions and machines.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)` with 53 random bits.
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::BoundaryKind::{Open, Periodic};
    use approx::assert_relative_eq;

    fn grid() -> Grid {
        Grid::new(16, 4, 1.0, 2.0, Periodic, Open).unwrap()
    }

    #[test]
    fn flat_bed_has_the_requested_volume() {
        let s = State::flat(&grid(), 0.5).unwrap();
        // 64 cells of 2 m² holding 0.5 m of sand.
        assert_relative_eq!(s.sand_volume(), 64.0, max_relative = 1e-15);
        assert!(s.validate().is_ok());
        assert!(State::flat(&grid(), -1.0).is_err());
        assert!(State::flat(&grid(), f64::NAN).is_err());
    }

    #[test]
    fn user_arrays_are_validated() {
        let g = grid();
        let ok = Array2::from_elem(g.shape(), 1.0);
        let wrong = Array2::from_elem((3, 16), 1.0);
        assert!(matches!(
            State::from_arrays(&g, wrong.clone(), ok.clone()),
            Err(Error::ShapeMismatch { field: "h", .. })
        ));
        assert!(matches!(
            State::from_arrays(&g, ok.clone(), wrong),
            Err(Error::ShapeMismatch {
                field: "ground",
                ..
            })
        ));
        let mut nan = ok.clone();
        nan[[2, 5]] = f64::NAN;
        assert!(matches!(
            State::from_arrays(&g, nan, ok.clone()),
            Err(Error::NonFinite {
                field: "h",
                j: 2,
                i: 5,
                ..
            })
        ));
        let mut high = ok.clone();
        high[[1, 3]] = 1.5;
        assert!(matches!(
            State::from_arrays(&g, ok.clone(), high),
            Err(Error::SandBelowGround { j: 1, i: 3, .. })
        ));
    }

    #[test]
    fn a_hill_wraps_across_a_periodic_axis() {
        let g = Grid::profile(100, 1.0, Periodic).unwrap();
        // A hill centred on the left edge is symmetric about it: cell i and cell 99 - i match.
        let s = State::flat(&g, 0.0)
            .unwrap()
            .with_hill(0.0, 0.0, 2.0, 5.0)
            .unwrap();
        for i in 0..50 {
            assert_relative_eq!(s.h[[0, i]], s.h[[0, 99 - i]], max_relative = 1e-14);
        }
        // Its peak value at x = 0.5 m is 2 exp(-0.25 / 50).
        assert_relative_eq!(
            s.h[[0, 0]],
            2.0 * (-0.25f64 / 50.0).exp(),
            max_relative = 1e-14
        );
    }

    #[test]
    fn random_hills_are_reproducible_and_bounded() {
        let g = grid();
        let a = State::flat(&g, 1.0)
            .unwrap()
            .with_random_hills(10, 0.2, 2.0, 7)
            .unwrap();
        let b = State::flat(&g, 1.0)
            .unwrap()
            .with_random_hills(10, 0.2, 2.0, 7)
            .unwrap();
        let c = State::flat(&g, 1.0)
            .unwrap()
            .with_random_hills(10, 0.2, 2.0, 8)
            .unwrap();
        assert_eq!(a.h, b.h);
        assert_ne!(a.h, c.h);
        assert!(a.h.iter().all(|&h| (1.0..=3.0).contains(&h)));
        assert!(
            State::flat(&g, 1.0)
                .unwrap()
                .with_random_hills(1, -1.0, 2.0, 0)
                .is_err()
        );
    }

    #[test]
    fn splitmix_matches_its_reference_output() {
        // First outputs of SplitMix64 seeded with 0, from the reference C implementation.
        let mut r = SplitMix64(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    }
}
