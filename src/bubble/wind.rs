//! The separation bubble along the wind. A wind more than 45° from +x is taken into the frame
//! of its favoured axis (the grid mirrored or transposed, [`Frame`]), where it blows within 45°
//! of +x; there the slices run along the rows if the wind is along the axis, and along the wind
//! itself if it is oblique:
//!
//! * **Slices along an oblique wind** (angle φ from the frame's +x, `0 < |φ| ≤ 45°`): the slice
//!   `k` is the line `y = y_k + (x − x_0) tan φ`, sampled at every column `x_i`, its heights
//!   interpolated linearly in y between the two rows it passes (periodic in y); its points are
//!   `dx / cos φ` apart. On a grid periodic in x a line does not close on itself after one
//!   domain length (it comes back `Lx tan φ` to the side), so it is followed for two domain
//!   lengths (plus the half-width of the brink filter upwind), and its brinks are searched
//!   over the first. Each slice is treated as a slice of the row code on an open axis.
//! * **Back onto the grid**: the excess `s − h` of the envelope over the slice and the mask are
//!   read at every cell from the two slices that pass its column just below and above it (the
//!   excess linearly interpolated, the mask of the nearer one), once for the first domain
//!   length of the slices and once for the second, which passes the cell at other heights; the
//!   envelope is `h` plus the larger of the two excesses, the mask where either is in a bubble.
//!   Outside every bubble `h_sep = h` exactly; under a wind along an axis the rows themselves
//!   are the slices and nothing is interpolated.

use ndarray::{ArrayView2, ArrayViewMut2};

use super::{Separation, Slice};
use crate::error::Error;
use crate::memory;
use crate::model::{Field, Model, StepInfo};
use crate::state::{Frame, Grid, State, check_finite, turns};

/// Length of the longest slice on `grid` with a brink filter of half-width `w` cells: a row,
/// or on a grid that follows the wind, a slice along an oblique wind (`w + 1` points upwind and
/// two domain lengths).
pub(super) fn slice_len(grid: &Grid, w: usize) -> usize {
    if turns(grid) {
        w + 1 + 2 * grid.nx()
    } else {
        grid.nx()
    }
}

/// The scratch of the slices along an oblique wind (module docs).
#[derive(Debug, Clone)]
pub(super) struct Along {
    /// Points upwind of the first column on each slice (the filter's half-width and one).
    pad: usize,
    /// One slice: heights, envelope, mask.
    line: Vec<f64>,
    env: Vec<f64>,
    mask: Vec<bool>,
    /// Excess of the envelope over the slice and the mask, slice by slice (`k · nx + i`), at
    /// the points of the first domain length (`near`) and of the second (`far`).
    near: Vec<f64>,
    far: Vec<f64>,
    near_mask: Vec<bool>,
    far_mask: Vec<bool>,
}

impl Along {
    /// The scratch on `grid` with a filter of half-width `w` cells; `None` on a grid that does
    /// not follow the wind.
    pub(super) fn new(grid: &Grid, w: usize) -> Result<Option<Box<Along>>, Error> {
        if !turns(grid) {
            return Ok(None);
        }
        let (len, cells) = (slice_len(grid, w), grid.cells());
        let what = "separation slices along the wind";
        Ok(Some(Box::new(Along {
            pad: w + 1,
            line: memory::filled(what, len, 0.0)?,
            env: memory::filled(what, len, 0.0)?,
            mask: memory::filled(what, len, false)?,
            near: memory::filled(what, cells, 0.0)?,
            far: memory::filled(what, cells, 0.0)?,
            near_mask: memory::filled(what, cells, false)?,
            far_mask: memory::filled(what, cells, false)?,
        })))
    }

    /// Bytes of [`Along::new`]'s buffers (without a filter's few extra points).
    pub(super) fn memory_bytes(grid: &Grid) -> u128 {
        if !turns(grid) {
            return 0;
        }
        let (len, cells) = (slice_len(grid, 0), grid.cells());
        memory::bytes_of::<f64>(len)
            .saturating_mul(2)
            .saturating_add(memory::bytes_of::<bool>(len))
            .saturating_add(memory::bytes_of::<f64>(cells).saturating_mul(2))
            .saturating_add(memory::bytes_of::<bool>(cells).saturating_mul(2))
    }
}

/// The row `r` (a real number of rows) as the lower row of the two around it, wrapped onto
/// `0..ny`, and the weight of the upper one.
fn rows_around(r: f64, ny: usize) -> (usize, usize, f64) {
    let below = r.floor();
    let w = r - below;
    let j = (below as i64).rem_euclid(ny as i64) as usize;
    (j, (j + 1) % ny, w)
}

impl Separation {
    /// The envelope and mask of the frame's surface `h` (a view in the frame of this component's
    /// grid), for a wind at `angle` (rad, within 45°) from the frame's +x.
    fn envelope_along(
        &mut self,
        h: ArrayView2<'_, f64>,
        mut h_sep: ArrayViewMut2<'_, f64>,
        mut bubble: ArrayViewMut2<'_, bool>,
        angle: f64,
    ) -> Result<usize, Error> {
        if angle == 0.0 {
            return self.envelope_into(&h, &mut h_sep, &mut bubble);
        }
        check_finite("h", &h)?;
        let Some(mut along) = self.along.take() else {
            return Err(unsupported(angle));
        };
        let result = self.oblique(&mut along, h, h_sep, bubble, angle);
        self.along = Some(along);
        result
    }

    /// [`Self::envelope_along`] for an oblique wind, with the scratch taken out of `self`.
    fn oblique(
        &mut self,
        along: &mut Along,
        h: ArrayView2<'_, f64>,
        mut h_sep: ArrayViewMut2<'_, f64>,
        mut bubble: ArrayViewMut2<'_, bool>,
        angle: f64,
    ) -> Result<usize, Error> {
        self.bubbles.clear();
        self.unattached = 0;
        self.across_last = false;
        let (ny, nx) = self.grid.shape();
        let (dx, dy) = (self.grid.dx(), self.grid.dy());
        let tan = angle.tan();
        // Rows the slice moves to the side per column.
        let shift = dx * tan / dy;
        let pad = along.pad;
        let n = pad + 2 * nx;
        let geo = Slice {
            n,
            dx: dx * (1.0 + tan * tan).sqrt(),
            periodic: false,
            brinks: pad..pad + nx,
        };
        for k in 0..ny {
            for (p, v) in along.line[..n].iter_mut().enumerate() {
                let m = p as i64 - pad as i64;
                let i = m.rem_euclid(nx as i64) as usize;
                let (ja, jb, w) = rows_around(k as f64 + m as f64 * shift, ny);
                *v = (1.0 - w) * h[[ja, i]] + w * h[[jb, i]];
            }
            let first = self.bubbles.len();
            let (line, env, mask) = (&along.line[..n], &mut along.env[..n], &mut along.mask[..n]);
            self.slice(k, line, env, mask, &geo)?;
            // The slice's points from the first column on.
            for b in &mut self.bubbles[first..] {
                b.brink -= pad;
                b.reattachment -= pad;
            }
            for i in 0..nx {
                let (a, b) = (pad + i, pad + nx + i);
                along.near[k * nx + i] = env[a] - line[a];
                along.near_mask[k * nx + i] = mask[a];
                along.far[k * nx + i] = env[b] - line[b];
                along.far_mask[k * nx + i] = mask[b];
            }
        }
        // Back onto the cells, from the slices passing each cell's column below and above it.
        let read = |excess: &[f64], flags: &[bool], j: usize, i: usize, m: usize| {
            let (ka, kb, w) = rows_around(j as f64 - m as f64 * shift, ny);
            let e = (1.0 - w) * excess[ka * nx + i] + w * excess[kb * nx + i];
            let inside = if w < 0.5 {
                flags[ka * nx + i]
            } else {
                flags[kb * nx + i]
            };
            (e, inside)
        };
        for j in 0..ny {
            for i in 0..nx {
                let (e_near, in_near) = read(&along.near, &along.near_mask, j, i, i);
                let (e_far, in_far) = read(&along.far, &along.far_mask, j, i, nx + i);
                // Zero outside every bubble (the envelope is the slice there): h_sep = h.
                h_sep[[j, i]] = h[[j, i]] + e_near.max(e_far);
                bubble[[j, i]] = in_near || in_far;
            }
        }
        Ok(self.bubbles.len())
    }
}

/// The error for a wind the component cannot follow on its grid.
fn unsupported(direction: f64) -> Error {
    Error::param(
        "wind.direction",
        direction,
        "0 (along +x) on a grid not periodic on both axes",
    )
}

impl Model for Separation {
    fn name(&self) -> &'static str {
        "bubble"
    }

    /// Writes `state.h_sep` and `state.bubble` from `state.h` along the wind's direction
    /// (module docs); `dt` is not used. On a grid not periodic on both axes, a wind direction
    /// other than +x (0) is refused.
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        self.grid.ensure_same(state.grid())?;
        let (frame, angle) = Frame::of_wind(&state.wind)?;
        let direction = state.wind.direction;
        if frame == Frame::AlongX && angle == 0.0 {
            self.envelope_into(&state.h, &mut state.h_sep, &mut state.bubble)?;
            return Ok(StepInfo::default());
        }
        if !turns(&self.grid) {
            return Err(unsupported(direction));
        }
        let h = frame.orient(state.h.view());
        let h_sep = frame.orient(state.h_sep.view_mut());
        let bubble = frame.orient(state.bubble.view_mut());
        if !frame.in_place(&self.grid) {
            let Some(across) = self.across.as_mut() else {
                return Err(Error::param(
                    "wind.direction",
                    direction,
                    "within 45° of the x axis (the brink filter is wider than the domain in y)",
                ));
            };
            across.envelope_along(h, h_sep, bubble, angle)?;
            self.across_last = true;
        } else {
            self.envelope_along(h, h_sep, bubble, angle)?;
        }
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
