//! The downwind march: one pass over the columns, each cell integrated exactly across its
//! length from the incoming flux ([`Steady2D::cell`]), and the y faces of a column.

use super::lateral::Column;
use super::profile::Profile;
use super::{Columns, Steady2D};
use crate::parallel;
use crate::saltation::cell::{bare, bare_d, riccati, riccati_d};
use crate::state::fold_lanes;

/// Smallest number of cells of a column that one leaf of the march integrates (a column of
/// fewer cells is one leaf: forking costs more than it saves).
const CELLS_PER_LEAF: usize = 16;

/// The per-cell inputs of the exact integration across a cell ([`Steady2D::cell_setup`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct CellSetup {
    /// Grain velocity along x, m s⁻¹ (> 0).
    pub(super) ux: f64,
    /// Travel time across the cell, `dx / ux`, s.
    pub(super) t: f64,
    /// Linear and quadratic rates (see [`Columns`]).
    pub(super) a: f64,
    pub(super) b: f64,
    /// Lateral loss rate `|uy| / dy`, s⁻¹ (0 without lateral exchange).
    pub(super) loss: f64,
    /// The entrainment floor of the incoming density on erodible sand above the threshold,
    /// which applies to the sand-covered share of a partly erodible cell (−∞ elsewhere: no
    /// floor).
    pub(super) floor: f64,
    /// Ground with too little sand to erode at the full rate, where erosion is possible: on its
    /// bare share the density switches between branches ([`bare`]).
    pub(super) bare_branches: bool,
    /// The share of the cell that erodes as sand ([`Columns::erode`]); the rest is bare.
    pub(super) erodibility: f64,
}

/// What [`CellConstants::rates`] takes from the grid and the parameters.
#[derive(Debug, Clone, Copy)]
pub(super) struct CellConstants {
    dx: f64,
    dy: f64,
    lateral: bool,
    entrainment_floor: f64,
}

impl CellConstants {
    /// The quotients of [`CellSetup`] for a moving cell (`ux > 0`): the travel time `t`, the
    /// lateral loss rate and the entrainment floor.
    #[inline(always)]
    pub(super) fn rates(
        &self,
        ux: f64,
        uy: f64,
        a: f64,
        b: f64,
        erodibility: f64,
    ) -> (f64, f64, f64) {
        let t = self.dx / ux;
        let loss = if self.lateral {
            uy.abs() / self.dy
        } else {
            0.0
        };
        let floor = if a > 0.0 && erodibility > 0.0 {
            self.entrainment_floor * a / b
        } else {
            f64::NEG_INFINITY
        };
        (t, loss, floor)
    }
}

/// [`CellSetup::bare_branches`] of a cell with linear rate `a` and erodible share
/// `erodibility`.
#[inline(always)]
pub(super) fn bare_branches(a: f64, erodibility: f64) -> bool {
    // `&`, not `&&`: no branch, so that a loop over cells vectorises.
    (a > 0.0) & (erodibility < 1.0)
}

/// Setup rows `[ux, uy, a, b, erode]` of `n` cells for the kernels' tests, from uniform
/// numbers `next()` in [0, 1): cells at rest (`ux = 0`, every 7th), without quadratic term
/// (`b = 0`, every 11th), growing and decaying (`a` of both signs), bare (erodible share
/// below 1), and clamped shares at 0 and 1.
#[cfg(test)]
pub(super) fn random_setup(next: &mut impl FnMut() -> f64, n: usize) -> [Vec<f64>; 5] {
    let mut row =
        |lo: f64, hi: f64| -> Vec<f64> { (0..n).map(|_| lo + (hi - lo) * next()).collect() };
    let mut ux = row(-0.5, 3.0);
    ux.iter_mut().step_by(7).for_each(|u| *u = 0.0);
    let (uy, a) = (row(-1.0, 1.0), row(-0.5, 2.0));
    let mut b = row(0.0, 0.3);
    b.iter_mut().step_by(11).for_each(|v| *v = 0.0);
    let erode: Vec<f64> = row(-0.5, 1.5)
        .into_iter()
        .map(|e| e.clamp(0.0, 1.0))
        .collect();
    [ux, uy, a, b, erode]
}

/// The cells `lo..hi` of `j0..end` that have both y neighbours in a column of `ny` cells
/// (`1 ≤ j < ny − 1`; `lo = hi` if none), with `j0 ≤ lo ≤ hi ≤ end`.
#[inline(always)]
pub(super) fn interior(ny: usize, j0: usize, end: usize) -> (usize, usize) {
    let lo = j0.max(1).min(end);
    let hi = end.min(ny.saturating_sub(1)).max(lo);
    (lo, hi)
}

/// All values of a field of [`Columns`], in memory order (column-major: contiguous in y).
#[inline(always)]
pub(super) fn values(a: &ndarray::Array2<f64>) -> &[f64] {
    a.as_slice().expect("standard layout")
}

/// [`values`], mutable.
#[inline(always)]
pub(super) fn values_mut(a: &mut ndarray::Array2<f64>) -> &mut [f64] {
    a.as_slice_mut().expect("standard layout")
}

/// The values of column `i` of a field of [`Columns`].
#[inline(always)]
pub(super) fn span(a: &ndarray::Array2<f64>, i: usize) -> &[f64] {
    let n = a.ncols();
    &values(a)[i * n..(i + 1) * n]
}

/// [`span`], mutable.
#[inline(always)]
pub(super) fn span_mut(a: &mut ndarray::Array2<f64>, i: usize) -> &mut [f64] {
    let n = a.ncols();
    &mut values_mut(a)[i * n..(i + 1) * n]
}

/// What the integration of the cells of one column reads from the setup ([`Columns`]), as
/// contiguous slices in y ([`Columns::column`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct ColumnSetup<'a> {
    /// Grain velocity, m s⁻¹.
    pub(super) ux: &'a [f64],
    pub(super) uy: &'a [f64],
    /// Rates and erodible shares ([`Columns`]).
    pub(super) a: &'a [f64],
    pub(super) b: &'a [f64],
    pub(super) erode: &'a [f64],
    /// The incoming x face fluxes, kg m⁻¹ s⁻¹.
    pub(super) q_in: &'a [f64],
    /// The flux entering through the y edge the wind comes from ([`Columns::edge_in`]) and
    /// whether that edge is the last one.
    edge_in: f64,
    edge_top: bool,
}

impl<'a> ColumnSetup<'a> {
    /// The same cells with the incoming x face fluxes `q_in` instead (the cells' layout).
    #[inline]
    pub(super) fn with_q_in<'b>(self, q_in: &'b [f64]) -> ColumnSetup<'b>
    where
        'a: 'b,
    {
        ColumnSetup { q_in, ..self }
    }
}

impl Columns {
    /// Column `i` of the setup, with its incoming faces `qx[[i, ·]]`.
    #[inline]
    pub(super) fn column(&self, i: usize) -> ColumnSetup<'_> {
        let ny = self.ux.ncols();
        self.cells(i * ny..(i + 1) * ny, self.edge_in[i])
    }

    /// On a profile (`ny = 1`), all its cells as one column: the cell index `i` as the row.
    /// What [`Steady2D::cell`] reads of cell `i` is then that of column `i`; the lateral
    /// edge is not part of it (`edge_in` is zero).
    #[inline]
    pub(super) fn profile(&self) -> ColumnSetup<'_> {
        debug_assert_eq!(self.ux.ncols(), 1);
        self.cells(0..self.ux.nrows(), 0.0)
    }

    /// The setup of the cells at `range` in memory order, with the x faces entering them
    /// (`qx` has the cells' layout, one column more) and the lateral inflow `edge_in`.
    #[inline(always)]
    fn cells(&self, range: std::ops::Range<usize>, edge_in: f64) -> ColumnSetup<'_> {
        let at = |a| &values(a)[range.clone()];
        ColumnSetup {
            ux: at(&self.ux),
            uy: at(&self.uy),
            a: at(&self.a),
            b: at(&self.b),
            erode: at(&self.erode),
            q_in: at(&self.qx),
            edge_in,
            edge_top: self.edge_top,
        }
    }
}

impl Steady2D {
    /// Exact integration across cell `j` of column `c` with lateral gain `c0` (kg m⁻² s⁻¹):
    /// returns the outgoing face flux and the cell-mean density.
    pub(super) fn cell(&self, c: &ColumnSetup<'_>, j: usize, c0: f64) -> (f64, f64) {
        let [q, mean, _, _] = self.cell_with(c, j, c0, false);
        (q, mean)
    }

    /// As [`Self::cell`], returning `[q, mean, ∂q/∂c0, ∂mean/∂c0]`; the derivatives only if
    /// `derivative` (else zero).
    #[inline]
    pub(super) fn cell_with(
        &self,
        c: &ColumnSetup<'_>,
        j: usize,
        c0: f64,
        derivative: bool,
    ) -> [f64; 4] {
        let Some(CellSetup {
            ux,
            t,
            a,
            b,
            loss,
            floor,
            bare_branches,
            erodibility,
        }) = self.cell_setup(c, j)
        else {
            return [0.0; 4];
        };
        let rho_in = c.q_in[j] / ux;
        let sand = |derivative: bool| {
            let rho0 = rho_in.max(floor);
            if derivative {
                riccati_d(c0, a - loss, b, rho0, t)
            } else {
                let (e, m) = riccati(c0, a - loss, b, rho0, t);
                [e, m, 0.0, 0.0]
            }
        };
        let density = if bare_branches {
            let ground = if derivative {
                bare_d(c0, loss, a, b, rho_in, t)
            } else {
                let (e, m) = bare(c0, loss, a, b, rho_in, t);
                [e, m, 0.0, 0.0]
            };
            if erodibility > 0.0 {
                // Sand covers the fraction `erodibility` of the cell: the two exact solutions
                // weighted by their shares, continuous in the sand depth.
                let covered = sand(derivative);
                let bare_share = 1.0 - erodibility;
                [0, 1, 2, 3].map(|k| bare_share * ground[k] + erodibility * covered[k])
            } else {
                ground
            }
        } else {
            sand(derivative)
        };
        cell_values(density, ux, t)
    }

    /// What the integration of cell `j` of column `c` takes from the setup, before the
    /// incoming flux and the lateral gain: `None` where no grains move (a blocked cell).
    #[inline(always)]
    pub(super) fn cell_setup(&self, c: &ColumnSetup<'_>, j: usize) -> Option<CellSetup> {
        // The setup leaves ux = 0 where no grains move, and ux > 0 elsewhere.
        let ux = c.ux[j];
        if ux <= 0.0 {
            return None;
        }
        let (a, b) = (c.a[j], c.b[j]);
        let erodibility = c.erode[j];
        let (t, loss, floor) = self.cell_constants().rates(ux, c.uy[j], a, b, erodibility);
        Some(CellSetup {
            ux,
            t,
            a,
            b,
            loss,
            floor,
            bare_branches: bare_branches(a, erodibility),
            erodibility,
        })
    }

    /// The grid's and parameters' constants of [`CellConstants::rates`].
    #[inline(always)]
    pub(super) fn cell_constants(&self) -> CellConstants {
        CellConstants {
            dx: self.grid.dx(),
            dy: self.grid.dy(),
            lateral: self.lateral,
            entrainment_floor: self.params.entrainment_floor,
        }
    }

    /// The y neighbours `(below, above)` of row `j`: wrapped on a periodic y, `None` beyond an
    /// open edge ([`crate::surface::Grid::y_before`], [`crate::surface::Grid::y_after`]).
    #[inline(always)]
    pub(super) fn neighbours(&self, j: usize) -> (Option<usize>, Option<usize>) {
        let ny = self.grid.ny();
        if j > 0 && j + 1 < ny {
            (Some(j - 1), Some(j + 1))
        } else {
            (self.grid.y_before(j), self.grid.y_after(j))
        }
    }

    /// Lateral gain of cell `j` of column `c` from its y neighbours, kg m⁻² s⁻¹, with the
    /// neighbours' densities `rho` (kg m⁻²) and the lateral grain velocities of the column.
    #[inline(always)]
    pub(super) fn gain(&self, c: &ColumnSetup<'_>, j: usize, rho: &[f64]) -> f64 {
        let (below, above) = self.neighbours(j);
        // A missing neighbour adds +0 and takes away +0: the same bits as leaving it out.
        let from_below = below.map_or(0.0, |k| upwind(rho[k], c.uy[k]).0);
        let from_above = above.map_or(0.0, |k| upwind(rho[k], c.uy[k]).1);
        inflow(from_below, from_above, self.grid.dy()) + self.edge_gain(c, (below, above))
    }

    /// `out[k]` = [`Self::gain`] of cell `j0 + k` of column `c` for every value of `out`: the
    /// cells with both y neighbours in one loop without branches (the same operations), the
    /// edge cells one at a time.
    #[inline(always)]
    pub(super) fn gains_into(&self, c: &ColumnSetup<'_>, j0: usize, rho: &[f64], out: &mut [f64]) {
        let end = j0 + out.len();
        let (lo, hi) = interior(self.grid.ny(), j0, end);
        for j in (j0..lo).chain(hi..end) {
            out[j - j0] = self.gain(c, j, rho);
        }
        if lo < hi {
            let (uy, rho) = (&c.uy[lo - 1..hi + 1], &rho[lo - 1..hi + 1]);
            let dy = self.grid.dy();
            for (k, o) in out[lo - j0..hi - j0].iter_mut().enumerate() {
                let (from_below, from_above) =
                    (upwind(rho[k], uy[k]).0, upwind(rho[k + 2], uy[k + 2]).1);
                // No edge gain away from the edges (`edge_gain`).
                *o = inflow(from_below, from_above, dy) + 0.0;
            }
        }
    }

    /// The part of a lateral gain in column `c` that enters through the y edge the wind comes
    /// from ([`Columns::edge_in`]), kg m⁻² s⁻¹, for a cell with the y neighbours
    /// `(below, above)`: a constant of the lateral system, nonzero only at that edge.
    #[inline(always)]
    pub(super) fn edge_gain(
        &self,
        c: &ColumnSetup<'_>,
        (below, above): (Option<usize>, Option<usize>),
    ) -> f64 {
        let edge = if c.edge_top { above } else { below };
        if edge.is_none() {
            c.edge_in / self.grid.dy()
        } else {
            0.0
        }
    }

    /// One downwind pass over all columns from the inlet faces `qx[[·, 0]]`. Returns the
    /// largest outgoing x face flux.
    ///
    /// With `repeat` (a pass after another over the same setup, in the periodic-x iteration),
    /// the pass ends at the first column whose outgoing fluxes and means equal those of the
    /// previous pass bit for bit: column `i + 1` reads only column `i`'s outputs and the setup,
    /// so every later column would repeat the previous pass exactly, and its values are still
    /// in `m` — the result is the full pass's, bit for bit.
    pub(super) fn march(
        &self,
        m: &mut Columns,
        column: &mut Column,
        profile: Option<&mut Profile>,
        repeat: bool,
    ) -> f64 {
        if let Some(profile) = profile {
            return self.march_profile(m, profile, repeat);
        }
        let (ny, nx) = self.grid.shape();
        let mut qmax: f64 = 0.0;
        // One leaf of a column per thread: a column is forked and joined once per thread, the
        // march's only synchronisation (the cells of a column are independent, so the cut
        // changes no number).
        let len = ny.div_ceil(parallel::threads()).max(CELLS_PER_LEAF);
        for i in 0..nx {
            if repeat {
                column.prev_q.copy_from_slice(span(&m.qx, i + 1));
                column.prev_rho.copy_from_slice(span(&m.rho, i));
            }
            // On a single periodic row the lateral exchange is with the cell itself: zero net.
            // (A fold without an early exit, so that it vectorises.)
            let moves_sideways = || {
                span(&m.uy, i)
                    .iter()
                    .fold(false, |any, &u| any | (u != 0.0))
            };
            let lateral = self.lateral && (m.edge_in[i] > 0.0 || moves_sideways());
            if lateral {
                self.lateral_column(m, i, column, len);
            } else {
                let c = m.column(i);
                self.each_cell(&mut column.cells, len, |j| {
                    let (q, mean) = self.cell(&c, j, 0.0);
                    [q, mean]
                });
                for ((q, r), cell) in span_mut(&mut m.qx, i + 1)
                    .iter_mut()
                    .zip(span_mut(&mut m.rho, i))
                    .zip(&column.cells)
                {
                    (*q, *r) = (cell[0], cell[1]);
                }
            }
            self.lateral_faces(m, i);
            let out = span(&m.qx, i + 1);
            qmax = qmax.max(largest(out));
            if repeat
                && same_bits(out, &column.prev_q)
                && same_bits(span(&m.rho, i), &column.prev_rho)
            {
                // The rest of the pass is the previous one's: the faces after column i + 1.
                qmax = qmax.max(largest(&values(&m.qx)[(i + 2) * m.qx.ncols()..]));
                break;
            }
        }
        qmax
    }

    /// `cells[j] = f(j)` for every cell of a column, in leaves of `len` cells
    /// ([`crate::parallel`]).
    pub(super) fn each_cell(
        &self,
        cells: &mut [[f64; 2]],
        len: usize,
        f: impl Fn(usize) -> [f64; 2] + Sync,
    ) {
        let leaves = parallel::leaf_count(cells.len(), len);
        let done: Result<(), std::convert::Infallible> = parallel::for_each_leaf(
            cells,
            0..leaves,
            &|c: &mut [[f64; 2]], n| c.split_at_mut((n * len).min(c.len())),
            &|c, k| {
                for (o, j) in c.iter_mut().zip(k * len..) {
                    *o = f(j);
                }
                Ok(())
            },
        );
        let Ok(()) = done;
    }

    /// The y face fluxes of column `i` by flux-vector splitting of the cell means.
    #[inline]
    pub(super) fn lateral_faces(&self, m: &mut Columns, i: usize) {
        let ny = self.grid.ny();
        let py = self.grid.y_boundary().is_periodic();
        let (rho, uy) = (span(&m.rho, i), span(&m.uy, i));
        let qy = span_mut(&mut m.qy, i);
        let up = |k: usize| upwind(rho[k], uy[k]).0;
        let down = |k: usize| upwind(rho[k], uy[k]).1;
        for (j, q) in qy.iter_mut().enumerate().take(ny).skip(1) {
            *q = up(j - 1) + down(j);
        }
        if py {
            let q = up(ny - 1) + down(0);
            qy[0] = q;
            qy[ny] = q;
        } else {
            // Sand enters through the edge the wind comes from (`Columns::edge_in`).
            let (bottom, top) = if m.edge_top {
                (0.0, m.edge_in[i])
            } else {
                (m.edge_in[i], 0.0)
            };
            qy[0] = bottom + down(0);
            qy[ny] = up(ny - 1) - top;
        }
    }
}

/// A cell's `[q, mean, ∂q/∂c0, ∂mean/∂c0]` from its density's `[ρ(t), ∫ρ, ∂ρ(t)/∂c0, ∂∫ρ/∂c0]`
/// over the travel time `t` at the velocity `ux`: the face flux `ρ(t) ux` and the mean `∫ρ / t`.
#[inline(always)]
pub(super) fn cell_values(
    [end, integral, d_end, d_integral]: [f64; 4],
    ux: f64,
    t: f64,
) -> [f64; 4] {
    [end * ux, integral / t, d_end * ux, d_integral / t]
}

/// The largest of `s` and +0 by `f64::max` (NaN skipped), in lanes ([`fold_lanes`]): the
/// value of the fold in order, up to the sign of a zero (which no use of the largest flux
/// sees: it is only ever taken with a positive scale).
#[inline]
pub(super) fn largest(s: &[f64]) -> f64 {
    fold_lanes::<8>(s, 0.0, f64::max)
}

/// Whether `a` and `b` hold the same bits, value by value (a fold without an early exit, so
/// that it vectorises).
#[inline]
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.iter()
        .zip(b)
        .fold(true, |same, (x, y)| same & (x.to_bits() == y.to_bits()))
}

/// The lateral gain (kg m⁻² s⁻¹) of a cell from the part of its lower neighbour's lateral
/// flux carried towards +y and the part of its upper neighbour's carried towards −y
/// ([`upwind`]; +0 for a missing neighbour), before the gain through an edge.
#[inline(always)]
fn inflow(from_below: f64, from_above: f64, dy: f64) -> f64 {
    let mut gain = 0.0;
    gain += from_below;
    gain -= from_above;
    gain / dy
}

/// The flux-vector splitting of a cell's lateral flux `ρ uy`: the parts carried towards +y and
/// towards −y, `(ρ max(uy, 0), ρ min(uy, 0))` ([`Steady2D::lateral_faces`]).
#[inline(always)]
pub(super) fn upwind(rho: f64, uy: f64) -> (f64, f64) {
    (rho * uy.max(0.0), rho * uy.min(0.0))
}

#[cfg(test)]
mod tests {
    use super::largest;

    /// The largest flux in lanes is the in-order fold's, bit for bit where it is not zero
    /// (a zero's sign may differ, which no use sees): rows of every length up to three
    /// chunks of lanes, with negative values, zeros of both signs and NaN among them.
    #[test]
    fn the_largest_in_lanes_is_the_fold_in_order() {
        let mut next = crate::saltation::uniform(0x2545_f491_4f6c_dd1d);
        let mut compared = 0;
        for n in 0..40 {
            for case in 0..6 {
                let row: Vec<f64> = (0..n)
                    .map(|k| match (k + case) % 9 {
                        0 => -0.0,
                        1 => 0.0,
                        2 if case == 5 => f64::NAN,
                        3 => -next(),
                        _ => next() * 0.02,
                    })
                    .collect();
                let in_order = row.iter().fold(0.0f64, |m, &q| m.max(q));
                let lanes = largest(&row);
                assert!(!lanes.is_nan(), "{row:?}");
                if in_order == 0.0 {
                    assert_eq!(lanes, 0.0, "{row:?}");
                } else {
                    assert_eq!(lanes.to_bits(), in_order.to_bits(), "{row:?}");
                }
                compared += 1;
            }
        }
        assert_eq!(compared, 240);
    }
}
