//! The lateral coupling of a column, linearly implicit: the linearised cell means solved as
//! one (cyclic) tridiagonal system by Thomas elimination (Sherman–Morrison for the corners).

use super::march::{ColumnSetup, span, span_mut};
use super::{Columns, Steady2D};
use crate::parallel;

// The cells of a column a column at a time.
mod cells;

use cells::Lanes;

/// The largest off-diagonal row sum of the lateral system: a cell's response to its lateral
/// gain, `∂ρ̄/∂c0` and with it `∂q/∂c0`, is scaled down where
/// `∂ρ̄/∂c0 (w⁺_{j−1} + w⁻_{j+1}) > DOMINANCE` (`w = |uy| / dy` of the neighbours feeding the
/// cell). The system is then strictly diagonally dominant, so its solution is unique and at
/// most `1 / (1 − DOMINANCE)` times its right-hand side. Without the bound, a cell that grows
/// fast (far below saturation, with a long travel time) under a strong lateral inflow answers
/// the linearised gain by more than it receives, and where the lateral flow runs one way
/// around a periodic column the system becomes nearly singular.
const DOMINANCE: f64 = 0.9;

/// Per-column scratch of the linearised lateral coupling, allocated in [`Steady2D::new`].
#[derive(Debug, Clone, Default)]
pub(super) struct Column {
    /// Per cell of the column, the integration with the upwind gain:
    /// `[gain, end, d_end, lo, up, rhs]` (lateral) or `[q, mean, …]` (no lateral exchange).
    pub(super) cells: Vec<[f64; 6]>,
    /// Linearisation gain `c0*` of each cell, kg m⁻² s⁻¹.
    pub(super) gain: Vec<f64>,
    /// Outgoing face flux at `c0*` and its derivative in `c0` (kg m⁻¹ s⁻¹, m).
    pub(super) end: Vec<f64>,
    pub(super) d_end: Vec<f64>,
    /// Sub- and super-diagonal of the (cyclic) tridiagonal system for the cell means.
    pub(super) lo: Vec<f64>,
    pub(super) up: Vec<f64>,
    /// Right-hand side in, solution (the cell means) out.
    pub(super) x: Vec<f64>,
    /// The incoming densities of the inlet column, kg m⁻².
    pub(super) upwind: Vec<f64>,
    /// Elimination scratch.
    pub(super) cp: Vec<f64>,
    pub(super) bb: Vec<f64>,
    pub(super) den: Vec<f64>,
    pub(super) z: Vec<f64>,
    /// The column's outgoing x fluxes and means of the previous pass, kg m⁻¹ s⁻¹ and kg m⁻²
    /// (the repeated march's early end).
    pub(super) prev_q: Vec<f64>,
    pub(super) prev_rho: Vec<f64>,
    /// Per row, the change `q_out − q_in` of the last pass of the periodic-x iteration,
    /// kg m⁻¹ s⁻¹ (its acceleration).
    pub(super) change: Vec<f64>,
    /// The cells' closed forms in lanes ([`Steady2D::lateral_cells`]).
    lanes: Lanes,
}

impl Column {
    pub(super) fn new(ny: usize) -> Self {
        let v = || vec![0.0; ny];
        Column {
            cells: vec![[0.0; 6]; ny],
            gain: v(),
            end: v(),
            d_end: v(),
            lo: v(),
            up: v(),
            x: v(),
            upwind: v(),
            cp: v(),
            bb: v(),
            den: v(),
            z: v(),
            prev_q: v(),
            prev_rho: v(),
            change: v(),
            lanes: Lanes::new(ny),
        }
    }
}

/// Thomas elimination of `lo[j] x[j−1] + bb[j] x[j] + up[j] x[j+1] = x[j]` (no corner terms,
/// `lo[0]` and `up[n−1]` ignored), in place in `x`, and of a second right-hand side of the same
/// matrix in `z` if given (the cyclic systems' Sherman–Morrison vector). Stable without pivoting
/// for the diagonally dominant systems here. The elimination of the matrix and the forward
/// sweeps run in one loop, so that their chains of divisions overlap; each value is computed by
/// the same operations as in separate sweeps.
fn thomas(
    lo: &[f64],
    bb: &[f64],
    up: &[f64],
    x: &mut [f64],
    z: Option<&mut [f64]>,
    cp: &mut [f64],
    den: &mut [f64],
) {
    match z {
        Some(z) => eliminate::<true>(lo, bb, up, x, z, cp, den),
        None => eliminate::<false>(lo, bb, up, x, &mut [], cp, den),
    }
}

/// [`thomas`], with the second right-hand side `z` swept only if `BOTH` (else `z` is not
/// read and may be empty): one loop body for both cases.
#[inline(always)]
fn eliminate<const BOTH: bool>(
    lo: &[f64],
    bb: &[f64],
    up: &[f64],
    x: &mut [f64],
    z: &mut [f64],
    cp: &mut [f64],
    den: &mut [f64],
) {
    let n = x.len();
    let (lo, bb, up, cp, den) = (&lo[..n], &bb[..n], &up[..n], &mut cp[..n], &mut den[..n]);
    let z = if BOTH { &mut z[..n] } else { z };
    den[0] = bb[0];
    cp[0] = up[0] / den[0];
    x[0] /= den[0];
    if BOTH {
        z[0] /= den[0];
    }
    for j in 1..n {
        den[j] = bb[j] - lo[j] * cp[j - 1];
        cp[j] = up[j] / den[j];
        x[j] = (x[j] - lo[j] * x[j - 1]) / den[j];
        if BOTH {
            z[j] = (z[j] - lo[j] * z[j - 1]) / den[j];
        }
    }
    for j in (0..n - 1).rev() {
        x[j] -= cp[j] * x[j + 1];
        if BOTH {
            z[j] -= cp[j] * z[j + 1];
        }
    }
}

impl Steady2D {
    /// The row of cell `j` of column `c` in the lateral system, from its gain `c0` and
    /// `[q, mean, ∂q/∂c0, ∂mean/∂c0]`: `[c0, q, ∂q/∂c0, lo, up, rhs]`, with the response to
    /// the gain bounded ([`DOMINANCE`]).
    #[inline(always)]
    fn lateral_row(
        &self,
        c: &ColumnSetup<'_>,
        j: usize,
        c0: f64,
        [q, mean, dq, dmean]: [f64; 4],
        per_dy: f64,
    ) -> [f64; 6] {
        // Row j: ρ̄_j − dmean (w⁺_{j−1} ρ̄_{j−1} + w⁻_{j+1} ρ̄_{j+1}) / dy
        //   = mean − dmean (c0* − e), with e the gain through an edge (a constant).
        let (below, above) = self.neighbours(j);
        let w_below = below.map_or(0.0, |k| c.uy[k].max(0.0) * per_dy);
        let w_above = above.map_or(0.0, |k| -c.uy[k].min(0.0) * per_dy);
        // The response to the gain, at most DOMINANCE / (w⁺ + w⁻): the row's off-diagonal
        // sum stays below 1 (module docs, "dominance").
        let room = DOMINANCE / (w_below + w_above);
        let s = if dmean > room { room / dmean } else { 1.0 };
        let (dq, dmean) = (s * dq, s * dmean);
        [
            c0,
            q,
            dq,
            -dmean * w_below,
            -dmean * w_above,
            mean - dmean * (c0 - self.edge_gain(c, (below, above))),
        ]
    }

    /// Column `i` with lateral exchange, linearly implicit: every cell is integrated once
    /// with the gain `c0*` of the upwind densities (the means of column `i − 1`; the inlet
    /// densities in column 0), and the coupled cell means `ρ̄ = F(c0(ρ̄))` are then solved
    /// with `F` linearised about `c0*` — one (cyclic) tridiagonal solve. Exact where `F` is
    /// affine in the gain; else the difference from the fully implicit solution is
    /// `O((c0 − c0*)²)`, second order in the column-to-column change.
    pub(super) fn lateral_column(&self, m: &mut Columns, i: usize, col: &mut Column, len: usize) {
        let ny = self.grid.ny();
        let per_dy = 1.0 / self.grid.dy();
        let py = self.grid.y_boundary().is_periodic();
        let c = m.column(i);
        // The upwind densities the gain reads: the means of column i − 1, or at the inlet the
        // incoming densities.
        let upwind: &[f64] = if i > 0 {
            span(&m.rho, i - 1)
        } else {
            for ((r, &q), &ux) in col.upwind.iter_mut().zip(c.q_in).zip(c.ux) {
                *r = if ux > 0.0 { q / ux } else { 0.0 };
            }
            &col.upwind
        };
        let leaves = parallel::leaf_count(ny, len);
        let done: Result<(), std::convert::Infallible> = parallel::for_each_leaf(
            (&mut col.cells[..], col.lanes.part()),
            0..leaves,
            &|(cells, lanes), n| {
                let (a, b) = cells.split_at_mut((n * len).min(cells.len()));
                let (la, lb) = lanes.split(n * len);
                ((a, la), (b, lb))
            },
            &|(cells, lanes), k| {
                self.lateral_cells(
                    &c,
                    k * len,
                    |j| self.gain(&c, j, upwind),
                    lanes,
                    cells,
                    |j, c0, values| self.lateral_row(&c, j, c0, values, per_dy),
                );
                Ok(())
            },
        );
        let Ok(()) = done;
        for (j, c) in col.cells.iter().enumerate() {
            col.gain[j] = c[0];
            col.end[j] = c[1];
            col.d_end[j] = c[2];
            col.lo[j] = c[3];
            col.up[j] = c[4];
            col.bb[j] = 1.0;
            col.x[j] = c[5];
        }
        if py && ny == 2 {
            // Both neighbours of a cell are the other cell.
            let (e0, e1) = (col.lo[0] + col.up[0], col.lo[1] + col.up[1]);
            let det = 1.0 - e0 * e1;
            let (r0, r1) = (col.x[0], col.x[1]);
            col.x[0] = (r0 - e0 * r1) / det;
            col.x[1] = (r1 - e1 * r0) / det;
        } else {
            // Tridiagonal (open y, or ny = 1), or cyclic (periodic y, ny > 2): Sherman–Morrison
            // on the corners A[0][n−1] = lo[0], A[n−1][0] = up[n−1].
            let corners = (py && ny > 2).then(|| (col.lo[0], col.up[ny - 1], -col.bb[0]));
            if let Some((beta, alpha, gamma)) = corners {
                col.bb[0] -= gamma;
                col.bb[ny - 1] -= alpha * beta / gamma;
            }
            let z = corners.map(|(_, alpha, gamma)| {
                col.z.fill(0.0);
                col.z[0] = gamma;
                col.z[ny - 1] = alpha;
                &mut col.z[..]
            });
            // With the corners, the same matrix solves for the correction vector `z` too.
            thomas(
                &col.lo,
                &col.bb,
                &col.up,
                &mut col.x,
                z,
                &mut col.cp,
                &mut col.den,
            );
            if let Some((beta, _, gamma)) = corners {
                let fact = (col.x[0] + beta * col.x[ny - 1] / gamma)
                    / (1.0 + col.z[0] + beta * col.z[ny - 1] / gamma);
                for j in 0..ny {
                    col.x[j] -= fact * col.z[j];
                }
            }
        }
        for (r, &x) in span_mut(&mut m.rho, i).iter_mut().zip(&col.x) {
            *r = x.max(0.0);
        }
        let (c, rho) = (m.column(i), span(&m.rho, i));
        for j in 0..ny {
            let c0 = self.gain(&c, j, rho);
            let q = col.end[j] + col.d_end[j] * (c0 - col.gain[j]);
            col.end[j] = q.max(0.0);
        }
        span_mut(&mut m.qx, i + 1).copy_from_slice(&col.end);
    }
}

#[cfg(test)]
mod thomas_tests {
    use super::thomas;

    /// The elimination solves a diagonally dominant tridiagonal system (checked against the
    /// matrix itself), and a second right-hand side solved alongside gets the bits of its own
    /// solve.
    #[test]
    fn the_elimination_solves_both_right_hand_sides() {
        let mut uniform = crate::saltation::uniform(0x853c_49e6_748f_ea9b);
        let mut next = move || uniform() - 0.5;
        for n in [1, 2, 3, 8, 37] {
            let lo: Vec<f64> = (0..n).map(|_| next()).collect();
            let up: Vec<f64> = (0..n).map(|_| next()).collect();
            let bb: Vec<f64> = (0..n)
                .map(|j| 1.5 + next() + lo[j].abs() + up[j].abs())
                .collect();
            let r1: Vec<f64> = (0..n).map(|_| next()).collect();
            let r2: Vec<f64> = (0..n).map(|_| next()).collect();
            let (mut cp, mut den) = (vec![0.0; n], vec![0.0; n]);
            let (mut a, mut b) = (r1.clone(), r2.clone());
            thomas(&lo, &bb, &up, &mut a, Some(&mut b), &mut cp, &mut den);
            let (mut a1, mut b1) = (r1.clone(), r2.clone());
            thomas(&lo, &bb, &up, &mut a1, None, &mut cp, &mut den);
            thomas(&lo, &bb, &up, &mut b1, None, &mut cp, &mut den);
            for (got, alone, rhs) in [(&a, &a1, &r1), (&b, &b1, &r2)] {
                assert_eq!(
                    got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    alone.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
                );
                for j in 0..n {
                    let mut row = bb[j] * got[j];
                    if j > 0 {
                        row += lo[j] * got[j - 1];
                    }
                    if j + 1 < n {
                        row += up[j] * got[j + 1];
                    }
                    assert!(
                        (row - rhs[j]).abs() <= 1e-14,
                        "n {n}, row {j}: {row} vs {}",
                        rhs[j]
                    );
                }
            }
        }
    }
}
