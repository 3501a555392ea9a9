//! The separation bubble in the lee of a dune — [`Separation`].
//!
//! Downwind of a dune's brink the flow separates; the wind sees the *envelope* of the surface
//! and of the separation streamline instead of the slip face. Each slice along x (one row `j`)
//! is treated on its own.
//!
//! **Brink.** With `f` the surface `h` of the slice, optionally low-pass filtered
//! ([`BrinkFilter`]), and the downwind slope `d(i) = (f[i+1] − f[i]) / dx`, cell `i0` is a
//! brink where the downwind slope first drops below `−tan θb`:
//!
//! ```text
//! d(i0) < −tan θb   and   d(i0 − 1) ≥ −tan θb
//! ```
//!
//! **Streamline.** From the brink `x0` to a reattachment cell `x1` (cell centres, `L = x1 − x0`,
//! `t = (x − x0)/L`) the streamline is the cubic Hermite interpolant of the *unfiltered* surface:
//!
//! ```text
//! s(x) = h0 H00(t) + h1 H01(t) + L (m0 H10(t) + m1 H11(t))
//! H00 = 2t³ − 3t² + 1,  H01 = 3t² − 2t³,  H10 = t³ − 2t² + t,  H11 = t³ − t²
//! h0 = h(x0),  m0 = (h[i0] − h[i0−1]) / dx          (slope on the windward side of the brink)
//! h1 = h(x1),  m1 = (h[i1+1] − h[i1]) / dx          (slope on the downwind side of x1)
//! ```
//!
//! so that height and slope of the envelope are continuous at both ends (both slopes are taken
//! on the side outside the bubble). `x1` is the **first** cell downwind of `x0 + dx` for which
//!
//! ```text
//! min over [x0, x1] of s'(x) ≥ −tan θs        (θs: slope limit, 14°)
//! s(x_k) ≥ h(x_k) for every cell x0 < x_k < x1
//! ```
//!
//! `s'` is a quadratic in `t`, so its minimum is evaluated in closed form, not sampled. The search
//! continues past a next dune's windward slope ("the slope limit wins"), so a bubble may land on
//! the next dune, or cover a small dune in the wake of a large one.
//!
//! **Length.** The search ends at `L ≤ 3 (h0 − min h) / tan θs` ([`MAX_LENGTH_FACTOR`]; `min h`
//! the lowest point of the slice), three times the length a streamline needs to descend from the
//! brink to the lowest point at the slope limit (a cubic with level ends needs 1.5 times that;
//! landing on a windward slope of up to tan θs, about 2 times). The model sets no bound, and
//! without one the two conditions are met far downwind by arches: a cubic whose length is many
//! times its drop rises above the brink by up to `L m0 / 8` with the windward slope `m0`, clears
//! every dune and nowhere descends steeply. On a jagged crest (a brink just upwind of a higher
//! bump, a few cells apart) the first reattachment is such an arch; on a periodic 2 km profile
//! (`periodic_field` on its defaults, dx = 1 m) one arch of 1991 m, 128 m high, covered the whole
//! slice after ≈ 60 years, set the shear to zero everywhere and froze the field for the remaining
//! 130 years. With the bound such a brink finds no reattachment and gets no
//! bubble (below); the bump downwind has a brink and a bubble of its own.
//!
//! **Output.** `h_sep = max(h, s₁, s₂, …)` over all streamlines of the slice, and the mask of the
//! cells strictly inside a bubble, `x0 < x < x1`. Outside every bubble `h_sep = h` exactly.
//!
//! **Boundaries.** Periodic x: indices wrap, so a bubble may cross the boundary; the search ends
//! one cell before it would come back to its own brink. Open x: the surface is continued beyond
//! the outlet with zero gradient (ghost cells at the outlet height, as for the avalanches' open
//! edge), the search may reattach there, and the bubble is cut at the outlet. At the inlet the
//! windward slope of a brink in the first cell is taken as zero.
//!
//! **Choices where the paper is silent** (also in `docs/model.md`):
//! * The brink is searched on the filtered profile, the streamline anchored on `h`. If `h`'s
//!   windward slope at the brink is already steeper than `−tan θs` (possible only with a filter
//!   or with `θb > θs`), the start slope is clamped to `−tan θs`: the streamline then leaves the
//!   surface with a kink of slope instead of violating the limit.
//! * Several brinks in a slice each get their own streamline, also a brink inside another
//!   bubble; the envelope is their maximum. The maximum of curves that never descend more
//!   steeply than the limit does not either, and the ends of the union are ends of single
//!   streamlines, so the envelope stays C¹ there.
//! * If no cell satisfies both conditions (the search is bounded by the length above, by one
//!   domain length beyond the brink on a periodic axis, and by two on an open one), the brink
//!   gets no bubble and is counted in
//!   [`Separation::unattached`] (or the call fails with [`Error::NoReattachment`] if
//!   [`SeparationParams::strict`] is set). This needs a windward slope at the brink steeper than
//!   about `3 tan θs` (37° by default, steeper than the angle of repose), a bump just downwind
//!   of the brink that rises above every slope-limited streamline leaving it (the bump then has
//!   a brink and a bubble of its own), or a domain shorter than the bubble.
//! * With a filter, a brink found on the filtered slice is moved to the nearest brink of `h`
//!   itself within the kernel's half-width (so that the streamline leaves the surface where it
//!   really breaks); if there is none, it is moved upwind off the slip face.
//!
//! Source: Schwämmle & Herrmann, "Modelling transverse dunes" §2 (after Sauermann's thesis,
//! 2001), with the procedure stated here so that it has one answer.

use ndarray::ArrayRef2;

use crate::error::{Error, positive};
use crate::memory;
use crate::model::{Field, Model, StepInfo};
use crate::state::{Grid, State, check_finite, check_shape};

/// The low-pass filter applied to a slice before its brinks are searched (the
/// paper's remedy for grid noise at the brink). The streamline is always anchored on the
/// unfiltered surface.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)
)]
pub enum BrinkFilter {
    /// No filter: brinks are searched on `h` itself.
    Off,
    /// A Gaussian moving average along x, `f(x) = Σ w(ξ) h(x − ξ)`, `w ∝ exp(−ξ²/(2σ²))`,
    /// truncated at `|ξ| ≤ 3σ` and normalised to unit sum. It damps wavelengths below about
    /// `2πσ`. Periodic x wraps; open x continues the slice with zero gradient.
    Gaussian {
        /// Standard deviation σ of the kernel, m (finite, > 0, at most the domain length).
        sigma: f64,
    },
}

/// Parameters of [`Separation`]. `Default` gives the seed values of the model.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct SeparationParams {
    /// Brink angle θb, degrees: a brink is where the downwind slope first drops below `−tan θb`.
    /// Default 14° (the streamline limit). Valid: finite, in (0, 90).
    pub brink_angle_deg: f64,
    /// Slope limit θs of the separation streamline, degrees: the streamline never descends more
    /// steeply than `tan θs`. Default 14°. Valid: finite, in (0, 90).
    pub slope_limit_deg: f64,
    /// Low-pass filter for the brink search. Default [`BrinkFilter::Off`].
    pub filter: BrinkFilter,
    /// What to do with a brink whose streamline finds no reattachment point: `false` (default)
    /// leaves that brink without a bubble and counts it ([`Separation::unattached`]); `true`
    /// fails with [`Error::NoReattachment`].
    pub strict: bool,
}

impl Default for SeparationParams {
    fn default() -> Self {
        SeparationParams {
            brink_angle_deg: 14.0,
            slope_limit_deg: 14.0,
            filter: BrinkFilter::Off,
            strict: false,
        }
    }
}

impl SeparationParams {
    /// Checks the parameters for `grid`.
    ///
    /// # Errors
    /// [`Error::BadParameter`] naming the offending field and value.
    pub fn validate(&self, grid: &Grid) -> Result<(), Error> {
        for (name, v) in [
            ("brink_angle_deg", self.brink_angle_deg),
            ("slope_limit_deg", self.slope_limit_deg),
        ] {
            if !(v.is_finite() && v > 0.0 && v < 90.0) {
                return Err(Error::param(name, v, "finite and in (0, 90) degrees"));
            }
        }
        if let BrinkFilter::Gaussian { sigma } = self.filter {
            positive("filter.sigma", sigma)?;
            if sigma > grid.length_x() {
                return Err(Error::param(
                    "filter.sigma",
                    sigma,
                    "at most the domain length nx·dx",
                ));
            }
        }
        Ok(())
    }
}

/// One separation streamline found by the last call of [`Separation::envelope_into`].
///
/// Indices are cell columns `i` of row `row`. `reattachment` is *unwrapped*: it may be `≥ nx`.
/// On a periodic x it then lies at column `reattachment − nx` (the bubble crosses the boundary);
/// on an open x it lies beyond the outlet and the bubble is cut there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bubble {
    /// Row (slice) `j`.
    pub row: usize,
    /// Column of the brink `x0` (not itself inside the bubble).
    pub brink: usize,
    /// Unwrapped column of the reattachment point `x1` (not itself inside the bubble).
    pub reattachment: usize,
}

impl Bubble {
    /// Length `x1 − x0` of the bubble, in cells.
    pub fn cells(&self) -> usize {
        self.reattachment - self.brink
    }
}

/// The separation bubble: brinks, separation streamlines and the envelope `h_sep`
/// (the equations are in the [module docs](self)).
///
/// * **Units**: heights in m, angles in degrees (parameters), slopes dimensionless.
/// * **Input/output**: reads `h`, writes `h_sep = max(h, s)` (m) and the bubble mask.
/// * **Boundaries**: periodic x wraps (bubbles cross the boundary); open x continues the surface
///   with zero gradient beyond the outlet and cuts the bubble there. Rows are independent.
/// * **Limits**: a brink whose streamline finds no reattachment point (a windward slope steeper
///   than about `3 tan θs` at the brink, a bump just downwind of it that rises above every
///   slope-limited streamline, or a domain shorter than the bubble) is left without a bubble and
///   counted in [`Separation::unattached`], or fails with [`Error::NoReattachment`] if
///   `strict` is set. Cost: linear in the number of cells for dune-like surfaces (each candidate
///   reattachment is tested in O(1) for the slope before the O(bubble length) height test).
/// * **Allocation**: all scratch is made in [`Separation::new`].
///
/// Source: Schwämmle & Herrmann, "Modelling transverse dunes"; Sauermann (2001).
///
/// ```
/// use dunefield::bubble::{Separation, SeparationParams};
/// use dunefield::surface::{BoundaryKind, Grid};
/// use dunefield::State;
/// use ndarray::Array2;
///
/// // A triangular dune 5 m high (windward 10°, slip face 34°) on a flat bed, open in x.
/// let grid = Grid::profile(200, 1.0, BoundaryKind::Open)?;
/// let (crest, h) = (50.5, 5.0);
/// let profile = Array2::from_shape_fn(grid.shape(), |(_, i)| {
///     let x = grid.x(i);
///     if x <= crest {
///         (h - (crest - x) * 10f64.to_radians().tan()).max(0.0)
///     } else {
///         (h - (x - crest) * 34f64.to_radians().tan()).max(0.0)
///     }
/// });
/// let mut state = State::from_arrays(&grid, profile, Array2::zeros(grid.shape()))?;
///
/// let mut sep = Separation::new(&grid, SeparationParams::default())?;
/// let n = sep.envelope_into(&state.h, &mut state.h_sep, &mut state.bubble)?;
/// assert_eq!(n, 1);
/// let b = sep.bubbles()[0];
/// assert_eq!(b.brink, 50); // the crest cell
/// // The envelope covers the slip face and lies on or above the surface everywhere.
/// assert!(state.bubble[[0, 55]]);
/// assert!(state.h_sep.iter().zip(state.h.iter()).all(|(s, h)| s >= h));
/// # Ok::<(), dunefield::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Separation {
    grid: Grid,
    params: SeparationParams,
    tan_brink: f64,
    tan_limit: f64,
    /// Gaussian weights for offsets `−w..=w` (empty when the filter is off).
    kernel: Vec<f64>,
    /// The unfiltered slice, when `h` is a strided view (contiguous rows are read in place).
    row: Vec<f64>,
    /// The filtered slice (used only when the filter is on).
    filtered: Vec<f64>,
    /// Envelope of the slice, when `h_sep` is a strided view (else written in place).
    env: Vec<f64>,
    /// Bubble mask of the slice, when `bubble` is a strided view (else written in place).
    mask: Vec<bool>,
    /// Downwind slopes `d(i)` of the slice the brinks are searched on.
    slopes: Vec<f64>,
    /// Streamlines of the last call; capacity for the most brinks a grid can hold.
    bubbles: Vec<Bubble>,
    /// Brinks of the last call left without a bubble (no reattachment point).
    unattached: usize,
}

/// Relative round-off allowance when testing that a streamline lies on or above the surface.
const HEIGHT_TOLERANCE: f64 = 1e-12;

/// The most bubbles a surface on `grid` can have: two brinks of a row are at least two cells
/// apart (d(i0 − 1) ≥ −tan θb > d(i0)).
fn max_bubbles(grid: &Grid) -> usize {
    grid.ny().saturating_mul(grid.nx() / 2 + 1)
}

impl Separation {
    /// Bytes of the buffers [`Separation::new`] allocates on `grid`: room for the most
    /// bubbles the grid can hold (reserved, written only as bubbles are found) and one row of
    /// slopes, heights and flags.
    pub fn memory_bytes(grid: &Grid) -> u128 {
        let row = memory::bytes_of::<f64>(grid.nx()) * 4 + memory::bytes_of::<bool>(grid.nx());
        memory::bytes_of::<Bubble>(max_bubbles(grid)).saturating_add(row)
    }

    /// A separation-bubble component for `grid`.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `params` is invalid (see [`SeparationParams::validate`]);
    /// [`Error::OutOfMemory`] if the list of bubbles cannot be allocated.
    pub fn new(grid: &Grid, params: SeparationParams) -> Result<Self, Error> {
        params.validate(grid)?;
        let nx = grid.nx();
        let kernel = match params.filter {
            BrinkFilter::Off => Vec::new(),
            BrinkFilter::Gaussian { sigma } => {
                let w = (3.0 * sigma / grid.dx()).ceil() as isize;
                let raw: Vec<f64> = (-w..=w)
                    .map(|k| {
                        let xi = k as f64 * grid.dx();
                        (-xi * xi / (2.0 * sigma * sigma)).exp()
                    })
                    .collect();
                let sum: f64 = raw.iter().sum();
                raw.into_iter().map(|v| v / sum).collect()
            }
        };
        Ok(Separation {
            grid: *grid,
            params,
            tan_brink: params.brink_angle_deg.to_radians().tan(),
            tan_limit: params.slope_limit_deg.to_radians().tan(),
            filtered: if kernel.is_empty() {
                Vec::new()
            } else {
                vec![0.0; nx]
            },
            kernel,
            row: vec![0.0; nx],
            env: vec![0.0; nx],
            mask: vec![false; nx],
            slopes: vec![0.0; nx],
            bubbles: memory::with_capacity("separation bubbles", max_bubbles(grid))?,
            unattached: 0,
        })
    }

    /// The grid this component was built for.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The parameters.
    pub fn params(&self) -> &SeparationParams {
        &self.params
    }

    /// The streamlines found by the last call of [`Separation::envelope_into`], row by row and
    /// brink by brink in downwind order.
    pub fn bubbles(&self) -> &[Bubble] {
        &self.bubbles
    }

    /// Brinks of the last call whose streamline found no reattachment point and which were
    /// left without a bubble (only with `strict = false`; see [`Error::NoReattachment`] for
    /// when this happens).
    pub fn unattached(&self) -> usize {
        self.unattached
    }

    /// Computes the envelope `h_sep = max(h, s)` and the bubble mask of surface `h`, and returns
    /// the number of separation streamlines (one per brink; [`Separation::bubbles`] lists them).
    ///
    /// Allocates nothing.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] if an array is not of shape `(ny, nx)`, [`Error::NonFinite`] for
    /// a non-finite `h` (then nothing has been written); with `strict = true`,
    /// [`Error::NoReattachment`] if a streamline finds no reattachment point (then `h_sep` and
    /// `bubble` hold the rows before the failing one; the failing row may hold part of its
    /// envelope and mask, the rows after it are untouched).
    pub fn envelope_into(
        &mut self,
        h: &ArrayRef2<f64>,
        h_sep: &mut ArrayRef2<f64>,
        bubble: &mut ArrayRef2<bool>,
    ) -> Result<usize, Error> {
        let shape = self.grid.shape();
        check_shape("h", h, shape)?;
        check_shape("h_sep", h_sep, shape)?;
        if bubble.dim() != shape {
            return Err(Error::ShapeMismatch {
                field: "bubble",
                expected: shape,
                found: bubble.dim(),
            });
        }
        check_finite("h", h)?;
        self.bubbles.clear();
        self.unattached = 0;
        for j in 0..shape.0 {
            let (h_row, mut env_row, mut mask_row) =
                (h.row(j), h_sep.row_mut(j), bubble.row_mut(j));
            if let (Some(h_row), Some(env_row), Some(mask_row)) = (
                h_row.to_slice(),
                env_row.as_slice_mut(),
                mask_row.as_slice_mut(),
            ) {
                // Contiguous rows (the arrays of a `State`): the slice is worked in place.
                self.slice(j, h_row, env_row, mask_row)?;
                continue;
            }
            // Rows of strided views: through the scratch rows.
            let (mut row, mut env, mut mask) = (
                std::mem::take(&mut self.row),
                std::mem::take(&mut self.env),
                std::mem::take(&mut self.mask),
            );
            ndarray::aview_mut1(&mut row).assign(&h_row);
            let done = self.slice(j, &row, &mut env, &mut mask);
            env_row.assign(&ndarray::aview1(&env));
            mask_row.assign(&ndarray::aview1(&mask));
            (self.row, self.env, self.mask) = (row, env, mask);
            done?;
        }
        Ok(self.bubbles.len())
    }

    /// Envelope and mask of the slice `h` (one row of the surface), into `env` and `mask`.
    fn slice(
        &mut self,
        j: usize,
        h: &[f64],
        env: &mut [f64],
        mask: &mut [bool],
    ) -> Result<(), Error> {
        let nx = self.grid.nx();
        let periodic = self.grid.x_boundary().is_periodic();
        env.copy_from_slice(h);
        mask.fill(false);
        if !self.kernel.is_empty() {
            filter_row(&self.kernel, h, &mut self.filtered, periodic);
        }
        let dx = self.grid.dx();
        let row_start = self.bubbles.len();
        // The lowest point of the slice, which bounds every streamline's length.
        let lowest = h.iter().copied().fold(f64::INFINITY, f64::min);
        // The downwind slope of every cell once (each serves a cell and its downwind neighbour).
        {
            let f: &[f64] = if self.kernel.is_empty() {
                h
            } else {
                &self.filtered
            };
            for (d, w) in self.slopes.iter_mut().zip(f.windows(2)) {
                *d = (w[1] - w[0]) / dx;
            }
            self.slopes[nx - 1] = forward_slope(f, nx - 1, periodic, dx);
        }
        for i0 in 0..nx {
            let here = self.slopes[i0];
            let before = if i0 > 0 {
                self.slopes[i0 - 1]
            } else if periodic {
                self.slopes[nx - 1]
            } else {
                0.0
            };
            if here < -self.tan_brink && before >= -self.tan_brink {
                let brink = self.snap(h, i0);
                // Snapping keeps the brinks in order, so a duplicate (two filtered brinks snapped
                // to one cell) can only be the previous brink of the row, or (wrapping) its first.
                let row = &self.bubbles[row_start..];
                let seen = |b: Option<&Bubble>| b.is_some_and(|b| b.brink == brink);
                if seen(row.last()) || seen(row.first()) {
                    continue;
                }
                match self.streamline(j, brink, lowest, h, env, mask) {
                    Ok(i1) => self.bubbles.push(Bubble {
                        row: j,
                        brink,
                        reattachment: i1,
                    }),
                    Err(e) if self.params.strict => return Err(e),
                    Err(_) => self.unattached += 1,
                }
            }
        }
        Ok(())
    }

    /// `true` where the unfiltered slice `h` itself has a brink at column `i`.
    fn is_brink_of_h(&self, h: &[f64], i: usize) -> bool {
        let nx = self.grid.nx();
        let periodic = self.grid.x_boundary().is_periodic();
        let dx = self.grid.dx();
        let before = if i > 0 {
            forward_slope(h, i - 1, periodic, dx)
        } else if periodic {
            forward_slope(h, nx - 1, periodic, dx)
        } else {
            0.0
        };
        forward_slope(h, i, periodic, dx) < -self.tan_brink && before >= -self.tan_brink
    }

    /// Moves a brink found on the filtered slice onto the unfiltered surface (a no-op without a
    /// filter): to the nearest brink of `h` itself within the kernel's half-width (upwind first
    /// on a tie); if there is none, upwind while the windward slope of `h` at the cell is
    /// steeper than `−tan θb` (the cell lies on the slip face).
    fn snap(&self, h: &[f64], i0: usize) -> usize {
        if self.kernel.is_empty() {
            return i0;
        }
        let nx = self.grid.nx();
        let periodic = self.grid.x_boundary().is_periodic();
        let dx = self.grid.dx();
        let reach = (self.kernel.len() / 2).max(1).min(nx / 2);
        for r in 0..=reach {
            let up = if periodic {
                Some((i0 + nx - r % nx) % nx)
            } else {
                i0.checked_sub(r)
            };
            let down = if periodic {
                Some((i0 + r) % nx)
            } else {
                Some(i0 + r).filter(|&c| c < nx)
            };
            for c in [up, down].into_iter().flatten() {
                if self.is_brink_of_h(h, c) {
                    return c;
                }
            }
        }
        let mut i0 = i0;
        for _ in 0..nx {
            let prev = if i0 > 0 {
                i0 - 1
            } else if periodic {
                nx - 1
            } else {
                break;
            };
            if (h[i0] - h[prev]) / dx >= -self.tan_brink {
                break;
            }
            i0 = prev;
        }
        i0
    }

    /// Finds the reattachment of the streamline from brink `i0` of the slice `h`, writes it
    /// into the slice's envelope `env` and mask `mask`, and returns its unwrapped column.
    /// `lowest`: the lowest height of the slice.
    fn streamline(
        &self,
        j: usize,
        i0: usize,
        lowest: f64,
        h: &[f64],
        env: &mut [f64],
        mask: &mut [bool],
    ) -> Result<usize, Error> {
        let nx = self.grid.nx();
        let dx = self.grid.dx();
        let periodic = self.grid.x_boundary().is_periodic();
        let y0 = h[i0];
        let back = if i0 > 0 {
            (h[i0] - h[i0 - 1]) / dx
        } else if periodic {
            (h[0] - h[nx - 1]) / dx
        } else {
            0.0
        };
        let m0 = back.max(-self.tan_limit);
        // Last candidate: one cell before the brink itself (periodic), or one more domain length
        // of flat continuation beyond the outlet (open) — and no further than
        // `MAX_LENGTH_FACTOR` times the length the slope limit needs to descend from the brink
        // to the lowest point of the slice (module docs, "Length").
        let reach = MAX_LENGTH_FACTOR * (y0 - lowest).max(0.0) / self.tan_limit;
        let reach = (reach / dx).ceil().min(2.0 * nx as f64) as usize + 2;
        let last = if periodic { i0 + nx - 1 } else { 2 * nx - 1 }.min(i0 + reach);
        for i1 in i0 + 2..=last {
            let n = i1 - i0;
            let len = n as f64 * dx;
            let y1 = height(h, i1, periodic);
            let m1 = forward_slope(h, i1, periodic, dx);
            if min_slope((y1 - y0) / len, m0, m1) < -self.tan_limit {
                continue;
            }
            let cubic = Hermite {
                y0,
                y1,
                m0,
                m1,
                len,
            };
            let above = (1..n).all(|k| {
                let hk = height(h, i0 + k, periodic);
                cubic.at(k as f64 / n as f64) >= hk - HEIGHT_TOLERANCE * (1.0 + hk.abs())
            });
            if !above {
                continue;
            }
            let end = if periodic { n } else { n.min(nx - i0) };
            for k in 1..end {
                let c = (i0 + k) % nx;
                let s = cubic.at(k as f64 / n as f64);
                if s > env[c] {
                    env[c] = s;
                }
                mask[c] = true;
            }
            return Ok(i1);
        }
        Err(Error::NoReattachment {
            j,
            i: i0,
            searched: last - i0 - 1,
        })
    }
}

/// A streamline is at most this many times the length the slope limit needs to descend from
/// its brink to the lowest point of the slice, `(h0 − min h) / tan θs` (module docs, "Length").
pub const MAX_LENGTH_FACTOR: f64 = 3.0;

/// A cubic Hermite segment of length `len` (m) between heights `y0`, `y1` with slopes `m0`, `m1`.
struct Hermite {
    y0: f64,
    y1: f64,
    m0: f64,
    m1: f64,
    len: f64,
}

impl Hermite {
    /// Height at the fraction `t ∈ [0, 1]` of the segment.
    fn at(&self, t: f64) -> f64 {
        let t2 = t * t;
        let t3 = t2 * t;
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h01 = 3.0 * t2 - 2.0 * t3;
        let h10 = t3 - 2.0 * t2 + t;
        let h11 = t3 - t2;
        self.y0 * h00 + self.y1 * h01 + self.len * (self.m0 * h10 + self.m1 * h11)
    }
}

/// Smallest slope `s'(x)` over a Hermite segment with mean slope `mean = (y1 − y0)/L` and end
/// slopes `m0`, `m1`: `s'(t) = a t² + b t + m0`, exactly.
fn min_slope(mean: f64, m0: f64, m1: f64) -> f64 {
    let a = -6.0 * mean + 3.0 * m0 + 3.0 * m1;
    let b = 6.0 * mean - 4.0 * m0 - 2.0 * m1;
    let mut m = m0.min(m1);
    if a > 0.0 {
        let t = -b / (2.0 * a);
        if t > 0.0 && t < 1.0 {
            m = m.min(m0 - b * b / (4.0 * a));
        }
    }
    m
}

/// Height of the slice at unwrapped column `k`: wrapped on a periodic axis, held at the outlet
/// value beyond an open one.
fn height(h: &[f64], k: usize, periodic: bool) -> f64 {
    let nx = h.len();
    if periodic {
        h[k % nx]
    } else {
        h[k.min(nx - 1)]
    }
}

/// Downwind slope `(h[k+1] − h[k]) / dx` at unwrapped column `k` (zero at and beyond an open
/// outlet).
fn forward_slope(h: &[f64], k: usize, periodic: bool, dx: f64) -> f64 {
    let nx = h.len();
    if periodic {
        (h[(k + 1) % nx] - h[k % nx]) / dx
    } else if k + 1 < nx {
        (h[k + 1] - h[k]) / dx
    } else {
        0.0
    }
}

/// Gaussian moving average of `h` into `out` (wrapping, or zero-gradient at open ends).
fn filter_row(kernel: &[f64], h: &[f64], out: &mut [f64], periodic: bool) {
    let nx = h.len() as isize;
    let w = (kernel.len() / 2) as isize;
    for (i, o) in out.iter_mut().enumerate() {
        let mut acc = 0.0;
        for (q, &wt) in kernel.iter().enumerate() {
            let k = i as isize + q as isize - w;
            let k = if periodic {
                k.rem_euclid(nx)
            } else {
                k.clamp(0, nx - 1)
            };
            acc += wt * h[k as usize];
        }
        *o = acc;
    }
}

impl Model for Separation {
    fn name(&self) -> &'static str {
        "bubble"
    }

    /// Writes `state.h_sep` and `state.bubble` from `state.h`; `dt` is not used. Refuses a
    /// wind direction other than +x (0): the bubble is found along the rows.
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        self.grid.ensure_same(state.grid())?;
        if state.wind.direction != 0.0 {
            return Err(Error::param(
                "wind.direction",
                state.wind.direction,
                "0 (the separation bubble is found along +x)",
            ));
        }
        self.envelope_into(&state.h, &mut state.h_sep, &mut state.bubble)?;
        Ok(StepInfo::default())
    }

    fn init(&mut self, state: &State) -> Result<(), Error> {
        self.grid.ensure_same(state.grid())?;
        state.check_shapes()
    }

    fn reads(&self) -> &'static [Field] {
        &[Field::Surface, Field::Wind]
    }

    fn writes(&self) -> &'static [Field] {
        &[Field::Envelope]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `min_slope` against a dense direct sampling of the Hermite derivative.
    #[test]
    fn closed_form_minimum_slope_matches_sampling() {
        for &(y0, y1, m0, m1) in &[
            (5.0, 0.0, 0.18, 0.0),
            (1.0, 0.0, -0.2, 0.1),
            (0.0, 2.0, 0.3, -0.1),
            (3.0, 3.0, 0.5, 0.5),
            (0.0, -1.0, -0.1, -0.3),
        ] {
            let len = 10.0;
            let c = Hermite {
                y0,
                y1,
                m0,
                m1,
                len,
            };
            let n = 100_000;
            let sampled = (0..n)
                .map(|k| {
                    let (a, b) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
                    (c.at(b) - c.at(a)) / ((b - a) * len)
                })
                .fold(f64::INFINITY, f64::min);
            let exact = min_slope((y1 - y0) / len, m0, m1);
            // A chord of 1e-5 of the segment differs from the tangent by O(s'' · 1e-4 m).
            assert!((sampled - exact).abs() < 1e-4, "{sampled} vs {exact}");
        }
    }

    /// The Hermite segment interpolates heights at both ends and slopes at both ends.
    #[test]
    fn hermite_matches_ends() {
        let c = Hermite {
            y0: 2.0,
            y1: -1.0,
            m0: 0.3,
            m1: -0.1,
            len: 7.0,
        };
        assert!((c.at(0.0) - 2.0).abs() < 1e-15);
        assert!((c.at(1.0) + 1.0).abs() < 1e-15);
        let e = 1e-6;
        assert!(((c.at(e) - c.at(0.0)) / (e * 7.0) - 0.3).abs() < 1e-5);
        assert!(((c.at(1.0) - c.at(1.0 - e)) / (e * 7.0) + 0.1).abs() < 1e-5);
    }

    #[test]
    fn parameters_are_validated() {
        let g = Grid::profile(10, 1.0, crate::surface::BoundaryKind::Open).unwrap();
        let bad = |p: SeparationParams| Separation::new(&g, p).unwrap_err();
        for v in [0.0, -1.0, 90.0, f64::NAN] {
            let e = bad(SeparationParams {
                slope_limit_deg: v,
                ..Default::default()
            });
            assert!(matches!(
                e,
                Error::BadParameter {
                    name: "slope_limit_deg",
                    ..
                }
            ));
            let e = bad(SeparationParams {
                brink_angle_deg: v,
                ..Default::default()
            });
            assert!(matches!(
                e,
                Error::BadParameter {
                    name: "brink_angle_deg",
                    ..
                }
            ));
        }
        for s in [0.0, f64::INFINITY, 11.0] {
            let e = bad(SeparationParams {
                filter: BrinkFilter::Gaussian { sigma: s },
                ..Default::default()
            });
            assert!(matches!(
                e,
                Error::BadParameter {
                    name: "filter.sigma",
                    ..
                }
            ));
        }
    }
}
