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
//!   over the first. On an open x axis it runs once from the inlet to the outlet. On an open
//!   y axis the field beyond a lateral edge is its edge row, and the slices start as far
//!   beyond the upwind lateral edge as they move to the side over their length, so that every
//!   cell has a slice below and above it. Each slice is treated as a slice of the row code on
//!   an open axis.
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
use crate::state::{Frame, Grid, State, check_finite};

/// Points upwind of the first column on a slice along an oblique wind with a brink filter of
/// half-width `w` cells (the filter's half-width and one on a periodic x axis, none on an open
/// one), and the domain lengths the slice follows (two on a periodic x axis, one on an open).
fn slice_parts(grid: &Grid, w: usize) -> (usize, usize) {
    if grid.x_boundary().is_periodic() {
        (w + 1, 2)
    } else {
        (0, 1)
    }
}

/// Length of the longest slice on `grid` with a brink filter of half-width `w` cells: a slice
/// along an oblique wind (module docs), at least a row.
pub(super) fn slice_len(grid: &Grid, w: usize) -> usize {
    let (pad, lengths) = slice_parts(grid, w);
    pad + lengths * grid.nx()
}

/// Rows of the slices along an oblique wind: on a periodic y axis one slice per row; on an
/// open one also the slices that enter the domain through its upwind lateral edge, `reach`
/// rows beyond it (`shift` rows to the side per column over `len` points), and one more.
fn slices(grid: &Grid, len: usize, shift: f64) -> (usize, usize) {
    if grid.y_boundary().is_periodic() {
        (grid.ny(), 0)
    } else {
        let reach = ((len.saturating_sub(1)) as f64 * shift.abs()).ceil() as usize;
        (grid.ny() + reach + 1, reach)
    }
}

/// The most slices along an oblique wind on `grid` with a filter of half-width `w` (the
/// steepest slice, 45° from x).
pub(super) fn slices_max(grid: &Grid, w: usize) -> usize {
    slices(grid, slice_len(grid, w), grid.dx() / grid.dy()).0
}

/// The scratch of the slices along an oblique wind (module docs).
#[derive(Debug, Clone)]
pub(super) struct Along {
    /// Points upwind of the first column on each slice, and the domain lengths it follows.
    pad: usize,
    lengths: usize,
    /// One slice: heights, envelope, mask.
    line: Vec<f64>,
    env: Vec<f64>,
    mask: Vec<bool>,
    /// Excess of the envelope over the slice and the mask, slice by slice (`k · nx + i`), at
    /// the points of the first domain length (`near`) and of the second (`far`; periodic x).
    near: Vec<f64>,
    far: Vec<f64>,
    near_mask: Vec<bool>,
    far_mask: Vec<bool>,
}

impl Along {
    /// The scratch on `grid` with a filter of half-width `w` cells.
    pub(super) fn new(grid: &Grid, w: usize) -> Result<Box<Along>, Error> {
        let (pad, lengths) = slice_parts(grid, w);
        let len = slice_len(grid, w);
        let cells = slices_max(grid, w) * grid.nx();
        let far = if lengths > 1 { cells } else { 0 };
        let what = "separation slices along the wind";
        Ok(Box::new(Along {
            pad,
            lengths,
            line: memory::filled(what, len, 0.0)?,
            env: memory::filled(what, len, 0.0)?,
            mask: memory::filled(what, len, false)?,
            near: memory::filled(what, cells, 0.0)?,
            far: memory::filled(what, far, 0.0)?,
            near_mask: memory::filled(what, cells, false)?,
            far_mask: memory::filled(what, far, false)?,
        }))
    }

    /// Bytes of [`Along::new`]'s buffers (without a filter's few extra points).
    pub(super) fn memory_bytes(grid: &Grid) -> u128 {
        let len = slice_len(grid, 0);
        let cells = slices_max(grid, 0) * grid.nx();
        let stored = if slice_parts(grid, 0).1 > 1 { 2 } else { 1 };
        memory::bytes_of::<f64>(len)
            .saturating_mul(2)
            .saturating_add(memory::bytes_of::<bool>(len))
            .saturating_add(memory::bytes_of::<f64>(cells).saturating_mul(stored))
            .saturating_add(memory::bytes_of::<bool>(cells).saturating_mul(stored))
    }
}

/// The row `r` (a real number of rows) as the lower row of the two around it and the weight
/// of the upper one: wrapped onto `0..ny` on a periodic y axis; on an open one held at the
/// edge rows beyond them (the field continues as its edge row).
fn rows_around(r: f64, ny: usize, periodic: bool) -> (usize, usize, f64) {
    if !periodic {
        if r <= 0.0 {
            return (0, 0, 0.0);
        }
        if r >= (ny - 1) as f64 {
            return (ny - 1, ny - 1, 0.0);
        }
    }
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
            return Err(Error::Internal(
                "the slices along the wind are missing".into(),
            ));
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
        let py = self.grid.y_boundary().is_periodic();
        let tan = angle.tan();
        // Rows the slice moves to the side per column.
        let shift = dx * tan / dy;
        let (pad, lengths) = (along.pad, along.lengths);
        let n = pad + lengths * nx;
        let geo = Slice {
            n,
            dx: dx * (1.0 + tan * tan).sqrt(),
            periodic: false,
            brinks: pad..pad + nx,
        };
        // On an open y axis the slices start `reach` rows beyond the upwind lateral edge.
        let (count, reach) = slices(&self.grid, n, shift);
        let first_row = if shift > 0.0 { -(reach as i64) } else { 0 };
        for k in 0..count {
            let row = (first_row + k as i64) as f64;
            for (p, v) in along.line[..n].iter_mut().enumerate() {
                let m = p as i64 - pad as i64;
                let i = m.rem_euclid(nx as i64) as usize;
                let (ja, jb, w) = rows_around(row + m as f64 * shift, ny, py);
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
                let a = pad + i;
                along.near[k * nx + i] = env[a] - line[a];
                along.near_mask[k * nx + i] = mask[a];
                if lengths > 1 {
                    let b = pad + nx + i;
                    along.far[k * nx + i] = env[b] - line[b];
                    along.far_mask[k * nx + i] = mask[b];
                }
            }
        }
        // Back onto the cells, from the slices passing each cell's column below and above it.
        let read = |excess: &[f64], flags: &[bool], j: usize, i: usize, m: usize| {
            let r = j as f64 - m as f64 * shift;
            let (ka, kb, w) = if py {
                rows_around(r, ny, true)
            } else {
                let below = r.floor();
                let k = (below as i64 - first_row) as usize;
                (k, (k + 1).min(count - 1), r - below)
            };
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
                let (mut e, mut inside) = read(&along.near, &along.near_mask, j, i, i);
                if lengths > 1 {
                    let (e_far, in_far) = read(&along.far, &along.far_mask, j, i, nx + i);
                    e = e.max(e_far);
                    inside |= in_far;
                }
                // Zero outside every bubble (the envelope is the slice there): h_sep = h.
                h_sep[[j, i]] = h[[j, i]] + e;
                bubble[[j, i]] = inside;
            }
        }
        Ok(self.bubbles.len())
    }
}

impl Model for Separation {
    fn name(&self) -> &'static str {
        "bubble"
    }

    /// Writes `state.h_sep` and `state.bubble` from `state.h` along the wind's direction
    /// (module docs); `dt` is not used.
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        self.grid.ensure_same(state.grid())?;
        let (frame, angle) = Frame::of_wind(&state.wind)?;
        let direction = state.wind.direction;
        if frame == Frame::AlongX && angle == 0.0 {
            self.envelope_into(&state.h, &mut state.h_sep, &mut state.bubble)?;
            return Ok(StepInfo::default());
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
