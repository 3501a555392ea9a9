//! The lateral coupling of a column, linearly implicit: the linearised cell means solved as
//! one (cyclic) tridiagonal system by Thomas elimination (Sherman–Morrison for the corners).

use super::march::{ColumnSetup, interior, span, span_mut};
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

/// The row of a cell in the lateral system, `[c0, q, ∂q/∂c0, lo, up, rhs]`, from its gain `c0`,
/// `[q, mean, ∂q/∂c0, ∂mean/∂c0]`, the lateral weights `w⁺` of the neighbour below and `w⁻` of
/// the one above (`|uy| / dy` of the neighbours feeding the cell) and the gain through an edge
/// `edge` (a constant of the system), with the response to the gain bounded ([`DOMINANCE`]).
/// No branch.
#[inline(always)]
fn system_row(
    c0: f64,
    [q, mean, dq, dmean]: [f64; 4],
    w_below: f64,
    w_above: f64,
    edge: f64,
) -> [f64; 6] {
    // Row j: ρ̄_j − dmean (w⁺_{j−1} ρ̄_{j−1} + w⁻_{j+1} ρ̄_{j+1}) / dy
    //   = mean − dmean (c0* − e), with e the gain through an edge.
    // The response to the gain, at most DOMINANCE / (w⁺ + w⁻): the row's off-diagonal sum
    // stays below 1 (module docs, "dominance"). Both sides computed and one chosen.
    let room = DOMINANCE / (w_below + w_above);
    let shrink = room / dmean;
    let s = if dmean > room { shrink } else { 1.0 };
    let (dq, dmean) = (s * dq, s * dmean);
    [
        c0,
        q,
        dq,
        -dmean * w_below,
        -dmean * w_above,
        mean - dmean * (c0 - edge),
    ]
}

/// Per-column scratch of the linearised lateral coupling, allocated in [`Steady2D::new`].
#[derive(Debug, Clone, Default)]
pub(super) struct Column {
    /// Per cell of a column without lateral exchange, its integration: `[q, mean]`.
    pub(super) cells: Vec<[f64; 2]>,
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
            cells: vec![[0.0; 2]; ny],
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
    /// The rows `out = [gain, end, d_end, lo, up, x]` of the lateral system for the cells
    /// `j0..` of column `c` (as many as `c0` holds), from their gains `c0` and `values =
    /// [q, mean, ∂q/∂c0, ∂mean/∂c0]` ([`system_row`]): the cells with both y neighbours in one
    /// loop without branches, the edge cells ([`Self::neighbours`], [`Self::edge_gain`]) one at
    /// a time.
    #[inline(always)]
    pub(super) fn lateral_rows(
        &self,
        c: &ColumnSetup<'_>,
        j0: usize,
        c0: &[f64],
        values: [&[f64]; 4],
        out: [&mut [f64]; 6],
    ) {
        let per_dy = 1.0 / self.grid.dy();
        let n = c0.len();
        let [q, mean, dq, dmean] = values.map(|r| &r[..n]);
        let [gain, end, d_end, lo, up, x] = out.map(|r| &mut r[..n]);
        let mut put = |k: usize, r: [f64; 6]| {
            (gain[k], end[k], d_end[k], lo[k], up[k], x[k]) = (r[0], r[1], r[2], r[3], r[4], r[5]);
        };
        let (inner_lo, inner_hi) = interior(self.grid.ny(), j0, j0 + n);
        for j in (j0..inner_lo).chain(inner_hi..j0 + n) {
            let k = j - j0;
            let (below, above) = self.neighbours(j);
            let w_below = below.map_or(0.0, |m| c.uy[m].max(0.0) * per_dy);
            let w_above = above.map_or(0.0, |m| -c.uy[m].min(0.0) * per_dy);
            let edge = self.edge_gain(c, (below, above));
            let v = [q[k], mean[k], dq[k], dmean[k]];
            put(k, system_row(c0[k], v, w_below, w_above, edge));
        }
        if inner_lo < inner_hi {
            let uy = &c.uy[inner_lo - 1..inner_hi + 1];
            for (m, k) in (inner_lo - j0..inner_hi - j0).enumerate() {
                let w_below = uy[m].max(0.0) * per_dy;
                let w_above = -uy[m + 2].min(0.0) * per_dy;
                let v = [q[k], mean[k], dq[k], dmean[k]];
                put(k, system_row(c0[k], v, w_below, w_above, 0.0));
            }
        }
    }

    /// Column `i` with lateral exchange, linearly implicit: every cell is integrated once
    /// with the gain `c0*` of the upwind densities (the means of column `i − 1`; the inlet
    /// densities in column 0), and the coupled cell means `ρ̄ = F(c0(ρ̄))` are then solved
    /// with `F` linearised about `c0*` — one (cyclic) tridiagonal solve. Exact where `F` is
    /// affine in the gain; else the difference from the fully implicit solution is
    /// `O((c0 − c0*)²)`, second order in the column-to-column change.
    pub(super) fn lateral_column(&self, m: &mut Columns, i: usize, col: &mut Column, len: usize) {
        let ny = self.grid.ny();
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
        let rows = [
            &mut col.gain[..],
            &mut col.end[..],
            &mut col.d_end[..],
            &mut col.lo[..],
            &mut col.up[..],
            &mut col.x[..],
        ];
        let done: Result<(), std::convert::Infallible> = parallel::for_each_leaf(
            col.lanes.part(rows),
            0..leaves,
            &|lanes, n| lanes.split(n * len),
            &|lanes, k| {
                self.lateral_cells(&c, k * len, upwind, lanes);
                Ok(())
            },
        );
        let Ok(()) = done;
        col.bb.fill(1.0);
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
        // The gains of the solved densities, into the elimination's scratch (free now).
        let (c, rho) = (m.column(i), span(&m.rho, i));
        let c0 = &mut col.den[..ny];
        self.gains_into(&c, 0, rho, c0);
        for (((end, &d_end), &gain), &c0) in
            col.end.iter_mut().zip(&col.d_end).zip(&col.gain).zip(&*c0)
        {
            let q = *end + d_end * (c0 - gain);
            *end = q.max(0.0);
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
