//! The separation bubble in the lee of a dune — [`Separation`].
//!
//! Downwind of a dune's brink the flow separates; the wind sees the *envelope* of the surface
//! and of the separation streamline instead of the slip face. Each slice along the wind is
//! treated on its own: below, a slice is one row `j` along +x (a wind along +x, and
//! [`Separation::envelope_into`]); the step of the component follows the wind's direction,
//! with slices along the other axes or along an oblique wind (see *Wind direction* at the
//! end).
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
//! **Wind direction** (the component's [`Model::step`](crate::Model::step); `src/bubble/wind.rs`).
//! A wind within 45° of −x, +y or −y is taken into the frame of that axis (the grid mirrored or
//! transposed), where it blows within 45° of +x. Along the axis the slices are the frame's
//! rows. Under an oblique wind (angle φ to the frame's +x) slice `k` is the line through row `k`
//! of the first column along the wind, sampled at every column (points `dx / cos φ` apart, each
//! height interpolated linearly between the two rows the line passes); on the periodic x axis
//! it is followed for two domain lengths (it comes back `Lx tan φ` to the side), with brinks
//! searched over the first, as a slice of an open axis. The excess `s − h` and the mask are read
//! back at every cell from the two slices passing its column just below and above it (excess
//! interpolated, mask of the nearer one), for both domain lengths, and `h_sep = h + max`.
//! On an open x axis a slice runs from the inlet to the outlet (one domain length, nothing
//! upwind of the inlet); on an open y axis the slices that enter through the upwind lateral
//! edge start beyond it, where the field is taken as its edge row (as the shear's continuation
//! does), and a slice that leaves through a lateral edge ends there.
//!
//! Source: Schwämmle & Herrmann, "Modelling transverse dunes" §2 (after Sauermann's thesis,
//! 2001), with the procedure stated here so that it has one answer.

use ndarray::ArrayRef2;

use crate::error::{Error, positive};
use crate::memory;
use crate::state::{Grid, check_finite, check_shape, turns_by_copy};

// One slice: brinks, streamlines, envelope.
mod slice;
// The bubble along the wind: the frame of its favoured axis and slices along an oblique wind.
mod wind;

use slice::Slice;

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
    /// The heights of a candidate streamline (twice the longest slice: a streamline on an
    /// open axis may reach one slice length beyond the outlet).
    curve: Vec<f64>,
    /// Streamlines of the last call; capacity for the most brinks a grid can hold.
    bubbles: Vec<Bubble>,
    /// Brinks of the last call left without a bubble (no reattachment point).
    unattached: usize,
    /// The scratch of the slices along an oblique wind, and, if the grid's transposed frames
    /// cannot be turned in place, the component of the transposed grid (for a wind more than
    /// 45° from the x axis); which of the two components found the last call's bubbles.
    along: Option<Box<wind::Along>>,
    across: Option<Box<Separation>>,
    across_last: bool,
}

/// The most bubbles a surface on `grid` can have: two brinks of a row are at least two cells
/// apart (d(i0 − 1) ≥ −tan θb > d(i0)).
fn max_bubbles(grid: &Grid) -> usize {
    // At least a row per slice, and on an open y axis the slices entering from beyond it.
    wind::slices_max(grid, 0).saturating_mul(grid.nx() / 2 + 1)
}

impl Separation {
    /// Bytes of the buffers [`Separation::new`] allocates on `grid`: room for the most
    /// bubbles the grid can hold (reserved, written only as bubbles are found), one row of
    /// slopes, heights and flags, and the heights of one streamline.
    ///
    /// Also the scratch of a turned wind: the slices along the wind (on a periodic x axis two
    /// fields of heights and two of flags per slice and column, one of each on an open x axis;
    /// on an open y axis with the slices entering through the lateral edge) and, if the grid's
    /// transposed frames cannot be turned in place, the same component on the transposed grid.
    pub fn memory_bytes(grid: &Grid) -> u128 {
        let own = Self::memory_bytes_here(grid);
        if turns_by_copy(grid) {
            own.saturating_add(Self::memory_bytes_here(&grid.transposed()))
        } else {
            own
        }
    }

    /// [`Self::memory_bytes`] of the component itself, without the transposed one.
    fn memory_bytes_here(grid: &Grid) -> u128 {
        let len = wind::slice_len(grid, 0);
        // Heights, envelope and flags of a row; slopes and filtered heights of the longest
        // slice, and a streamline twice its length.
        let row = memory::bytes_of::<f64>(grid.nx()) * 2
            + memory::bytes_of::<f64>(len) * 4
            + memory::bytes_of::<bool>(grid.nx());
        memory::bytes_of::<Bubble>(max_bubbles(grid))
            .saturating_add(row)
            .saturating_add(wind::Along::memory_bytes(grid))
    }

    /// A separation-bubble component for `grid`.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `params` is invalid (see [`SeparationParams::validate`]);
    /// [`Error::OutOfMemory`] if the list of bubbles cannot be allocated.
    pub fn new(grid: &Grid, params: SeparationParams) -> Result<Self, Error> {
        let mut component = Self::here(grid, params)?;
        if turns_by_copy(grid) {
            let across = grid.transposed();
            // A filter wider than the transposed domain leaves a wind across x unsupported.
            if params.validate(&across).is_ok() {
                component.across = Some(Box::new(Self::here(&across, params)?));
            }
        }
        Ok(component)
    }

    /// The component on `grid` without the transposed one.
    fn here(grid: &Grid, params: SeparationParams) -> Result<Self, Error> {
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
        // Room for the longest slice: a row, or a slice along an oblique wind.
        let len = wind::slice_len(grid, kernel.len() / 2);
        Ok(Separation {
            grid: *grid,
            params,
            tan_brink: params.brink_angle_deg.to_radians().tan(),
            tan_limit: params.slope_limit_deg.to_radians().tan(),
            filtered: if kernel.is_empty() {
                Vec::new()
            } else {
                vec![0.0; len]
            },
            row: vec![0.0; nx],
            env: vec![0.0; nx],
            mask: vec![false; nx],
            slopes: vec![0.0; len],
            curve: vec![0.0; 2 * len],
            bubbles: memory::with_capacity("separation bubbles", max_bubbles(grid))?,
            unattached: 0,
            along: Some(wind::Along::new(grid, kernel.len() / 2)?),
            across: None,
            across_last: false,
            kernel,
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
    ///
    /// After a step under a wind more than 45° from the x axis, the rows and columns are those
    /// of the transposed grid (mirrored where the wind has a negative component along the
    /// slices' axis), and under an oblique wind a bubble's `row` is the slice along the wind
    /// that leaves the first column at that row, its columns the slice's points, one per
    /// column of the grid.
    pub fn bubbles(&self) -> &[Bubble] {
        match (&self.across, self.across_last) {
            (Some(across), true) => &across.bubbles,
            _ => &self.bubbles,
        }
    }

    /// Brinks of the last call whose streamline found no reattachment point and which were
    /// left without a bubble (only with `strict = false`; see [`Error::NoReattachment`] for
    /// when this happens).
    pub fn unattached(&self) -> usize {
        match (&self.across, self.across_last) {
            (Some(across), true) => across.unattached,
            _ => self.unattached,
        }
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
        self.across_last = false;
        let geo = Slice::row(&self.grid);
        for j in 0..shape.0 {
            let (h_row, mut env_row, mut mask_row) =
                (h.row(j), h_sep.row_mut(j), bubble.row_mut(j));
            if let (Some(h_row), Some(env_row), Some(mask_row)) = (
                h_row.to_slice(),
                env_row.as_slice_mut(),
                mask_row.as_slice_mut(),
            ) {
                // Contiguous rows (the arrays of a `State`): the slice is worked in place.
                self.slice(j, h_row, env_row, mask_row, &geo)?;
                continue;
            }
            // Rows of strided views: through the scratch rows.
            let (mut row, mut env, mut mask) = (
                std::mem::take(&mut self.row),
                std::mem::take(&mut self.env),
                std::mem::take(&mut self.mask),
            );
            ndarray::aview_mut1(&mut row[..geo.n]).assign(&h_row);
            let n = geo.n;
            let done = self.slice(j, &row[..n], &mut env[..n], &mut mask[..n], &geo);
            env_row.assign(&ndarray::aview1(&env[..geo.n]));
            mask_row.assign(&ndarray::aview1(&mask[..geo.n]));
            (self.row, self.env, self.mask) = (row, env, mask);
            done?;
        }
        Ok(self.bubbles.len())
    }
}

/// A streamline is at most this many times the length the slope limit needs to descend from
/// its brink to the lowest point of the slice, `(h0 − min h) / tan θs` (module docs, "Length").
pub const MAX_LENGTH_FACTOR: f64 = 3.0;

#[cfg(test)]
mod tests {
    use super::*;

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
