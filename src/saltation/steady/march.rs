//! The downwind march: one pass over the columns, each cell integrated exactly across its
//! length from the incoming flux ([`Steady2D::cell`]), and the y faces of a column.

use super::lateral::Column;
use super::profile::ProfileCell;
use super::{Columns, Steady2D};
use crate::parallel;
use crate::saltation::cell::{bare, bare_d, riccati, riccati_d};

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

impl Steady2D {
    /// Exact integration across cell `(j, i)` with lateral gain `c0` (kg m⁻² s⁻¹): returns
    /// the outgoing face flux and the cell-mean density.
    pub(super) fn cell(&self, m: &Columns, j: usize, i: usize, c0: f64) -> (f64, f64) {
        let [q, mean, _, _] = self.cell_with(m, j, i, c0, false);
        (q, mean)
    }

    /// As [`Self::cell`], returning `[q, mean, ∂q/∂c0, ∂mean/∂c0]`; the derivatives only if
    /// `derivative` (else zero).
    pub(super) fn cell_with(
        &self,
        m: &Columns,
        j: usize,
        i: usize,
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
        }) = self.cell_setup(m, j, i)
        else {
            return [0.0; 4];
        };
        let rho_in = m.qx[[i, j]] / ux;
        let sand = |derivative: bool| {
            let rho0 = rho_in.max(floor);
            if derivative {
                riccati_d(c0, a - loss, b, rho0, t)
            } else {
                let (e, m) = riccati(c0, a - loss, b, rho0, t);
                [e, m, 0.0, 0.0]
            }
        };
        let [end, integral, d_end, d_integral] = if bare_branches {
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
        [end * ux, integral / t, d_end * ux, d_integral / t]
    }

    /// What the integration of cell `(j, i)` takes from the setup, before the incoming flux and
    /// the lateral gain: `None` where no grains move (a blocked cell).
    #[inline(always)]
    pub(super) fn cell_setup(&self, m: &Columns, j: usize, i: usize) -> Option<CellSetup> {
        // The setup leaves ux = 0 where no grains move, and ux > 0 elsewhere.
        let ux = m.ux[[i, j]];
        if ux <= 0.0 {
            return None;
        }
        let (a, b) = (m.a[[i, j]], m.b[[i, j]]);
        let erodibility = m.erode[[i, j]];
        Some(CellSetup {
            ux,
            t: self.grid.dx() / ux,
            a,
            b,
            loss: if self.lateral {
                m.uy[[i, j]].abs() / self.grid.dy()
            } else {
                0.0
            },
            floor: if a > 0.0 && erodibility > 0.0 {
                self.params.entrainment_floor * a / b
            } else {
                f64::NEG_INFINITY
            },
            bare_branches: a > 0.0 && erodibility < 1.0,
            erodibility,
        })
    }

    /// Lateral gain of cell `(j, i)` from its y neighbours, kg m⁻² s⁻¹, with the neighbours'
    /// densities `rho(k)` (kg m⁻²) and the lateral grain velocities of column `i`.
    pub(super) fn gain(&self, m: &Columns, j: usize, i: usize, rho: impl Fn(usize) -> f64) -> f64 {
        let (below, above) = (self.grid.y_before(j), self.grid.y_after(j));
        let mut gain = 0.0;
        if let Some(k) = below {
            gain += rho(k) * m.uy[[i, k]].max(0.0);
        }
        if let Some(k) = above {
            gain -= rho(k) * m.uy[[i, k]].min(0.0);
        }
        gain / self.grid.dy() + self.edge_gain(m, i, (below, above))
    }

    /// The part of a lateral gain in column `i` that enters through the y edge the wind comes
    /// from ([`Columns::edge_in`]), kg m⁻² s⁻¹, for a cell with the y neighbours
    /// `(below, above)`: a constant of the lateral system, nonzero only at that edge.
    #[inline(always)]
    pub(super) fn edge_gain(
        &self,
        m: &Columns,
        i: usize,
        (below, above): (Option<usize>, Option<usize>),
    ) -> f64 {
        let edge = if m.edge_top { above } else { below };
        if edge.is_none() {
            m.edge_in[i] / self.grid.dy()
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
        profile: Option<&mut [ProfileCell]>,
        repeat: bool,
    ) -> f64 {
        if let Some(cells) = profile {
            return self.march_profile(m, cells, repeat);
        }
        let (ny, nx) = self.grid.shape();
        let mut qmax: f64 = 0.0;
        // One leaf of a column per thread: a column is forked and joined once per thread, the
        // march's only synchronisation (the cells of a column are independent, so the cut
        // changes no number).
        let len = ny.div_ceil(parallel::threads()).max(CELLS_PER_LEAF);
        for i in 0..nx {
            if repeat {
                for j in 0..ny {
                    column.prev_q[j] = m.qx[[i + 1, j]];
                    column.prev_rho[j] = m.rho[[i, j]];
                }
            }
            // On a single periodic row the lateral exchange is with the cell itself: zero net.
            let lateral =
                self.lateral && (m.edge_in[i] > 0.0 || (0..ny).any(|j| m.uy[[i, j]] != 0.0));
            if lateral {
                self.lateral_column(m, i, column, len);
            } else {
                let mm = &*m;
                self.each_cell(&mut column.cells, len, |j| {
                    let (q, mean) = self.cell(mm, j, i, 0.0);
                    [q, mean, 0.0, 0.0, 0.0, 0.0]
                });
                for (j, c) in column.cells.iter().enumerate() {
                    m.qx[[i + 1, j]] = c[0];
                    m.rho[[i, j]] = c[1];
                }
            }
            self.lateral_faces(m, i);
            for j in 0..ny {
                qmax = qmax.max(m.qx[[i + 1, j]]);
            }
            if repeat
                && (0..ny).all(|j| {
                    m.qx[[i + 1, j]].to_bits() == column.prev_q[j].to_bits()
                        && m.rho[[i, j]].to_bits() == column.prev_rho[j].to_bits()
                })
            {
                // The rest of the pass is the previous one's.
                for q in m.qx.slice(ndarray::s![i + 2.., ..]) {
                    qmax = qmax.max(*q);
                }
                break;
            }
        }
        qmax
    }

    /// `cells[j] = f(j)` for every cell of a column, in leaves of `len` cells
    /// ([`crate::parallel`]).
    pub(super) fn each_cell(
        &self,
        cells: &mut [[f64; 6]],
        len: usize,
        f: impl Fn(usize) -> [f64; 6] + Sync,
    ) {
        let leaves = parallel::leaf_count(cells.len(), len);
        let done: Result<(), std::convert::Infallible> = parallel::for_each_leaf(
            cells,
            0..leaves,
            &|c: &mut [[f64; 6]], n| c.split_at_mut((n * len).min(c.len())),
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
        let up = |m: &Columns, k: usize| upwind(m.rho[[i, k]], m.uy[[i, k]]).0;
        let down = |m: &Columns, k: usize| upwind(m.rho[[i, k]], m.uy[[i, k]]).1;
        for j in 1..ny {
            m.qy[[i, j]] = up(m, j - 1) + down(m, j);
        }
        if py {
            let q = up(m, ny - 1) + down(m, 0);
            m.qy[[i, 0]] = q;
            m.qy[[i, ny]] = q;
        } else {
            // Sand enters through the edge the wind comes from (`Columns::edge_in`).
            let (bottom, top) = if m.edge_top {
                (0.0, m.edge_in[i])
            } else {
                (m.edge_in[i], 0.0)
            };
            m.qy[[i, 0]] = bottom + down(m, 0);
            m.qy[[i, ny]] = up(m, ny - 1) - top;
        }
    }
}

/// The flux-vector splitting of a cell's lateral flux `ρ uy`: the parts carried towards +y and
/// towards −y, `(ρ max(uy, 0), ρ min(uy, 0))` ([`Steady2D::lateral_faces`]).
#[inline(always)]
pub(super) fn upwind(rho: f64, uy: f64) -> (f64, f64) {
    (rho * uy.max(0.0), rho * uy.min(0.0))
}
