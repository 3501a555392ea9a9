//! The cells of a column with lateral exchange, integrated a column at a time: the closed form
//! of [`riccati_d`](crate::saltation::cell::riccati_d) (value, integral and their derivatives
//! in the lateral gain) for every cell with a quadratic term, its exponentials and logarithms
//! computed by `saltation::elementary` a slice at a time in wide registers, and the few other
//! cells (bare ground, no quadratic term, the zero fixed point, a vanishing rate) one at a
//! time by [`Steady2D::cell_with`], as before.
//!
//! The numbers are those of the cell-by-cell integration up to the exponential and the
//! logarithm, which here are the crate's own instead of the C library's: each within 1 ulp of
//! the library's (the `elementary` tests), so a cell's four values agree with
//! `cell_with`'s to a few ulps (tested below).

use super::super::Steady2D;
use super::super::march::{CellConstants, ColumnSetup, bare_branches, cell_values};
use crate::dispatch::dispatched;
use crate::saltation::cell::{RiccatiParts, ln_1p_from, phis_with, riccati_d_from, stable_root};
use crate::saltation::elementary::{decay_slice, exp_m1, ln_slice};

/// Number of rows of [`Lanes`], in the order [`Steady2D::lateral_cells`] names them: the
/// travel time across the cell `t = dx/ux` (s); the lateral gain `c0` (kg m⁻² s⁻¹); the Riccati
/// coefficient `c1 = a − loss`, then `q`; the incoming density after the entrainment floor `ρ0`
/// (kg m⁻²); `λ = sqrt(c1² + 4 c0 c2)`; the decay argument `λ t`, then
/// `H = (1 − e^{−λt})/λ`; `e^{−λt}`; `1 − e^{−λt}`, then `∂mean/∂c0`; the stable root `ρ+`;
/// `1/λ`; `x = c2 (ρ0 − ρ+) H`, then the mean; `1 + x`, then `ln(1 + x)`, then `∂q/∂c0`;
/// the linear rate `c1` of a cell at the zero fixed point ([`ZERO`]). (`c2 = b` and `ux` are
/// the setup's.)
const ROWS: usize = 13;

/// The form of a cell's integration ([`stage_kernel`]): `riccati_d`'s other forms, one cell
/// at a time by [`Steady2D::cell_with`].
const GENERAL: u8 = 0;
/// The closed form, in lanes.
const CLOSED: u8 = 1;
/// The zero fixed point (no incoming sand, no gain, no entrainment: `ρ = 0` throughout), in
/// lanes: only the derivatives are not zero, those of the linearised equation
/// `ρ' = c0 + c1 ρ` ([`zero_kernel`]).
const ZERO: u8 = 2;

/// The rows of [`Lanes`] that hold each cell's `[q, mean, ∂q/∂c0, ∂mean/∂c0]` after
/// [`Steady2D::lateral_cells`].
#[cfg(test)]
const VALUES: [usize; 4] = [2, 10, 11, 7];

/// Per-column scratch of the cells in lanes, allocated with the column: the rows of
/// [`ROWS`] and each cell's form ([`GENERAL`], [`CLOSED`], [`ZERO`]).
#[derive(Debug, Clone, Default)]
pub(in crate::saltation::steady) struct Lanes {
    form: Vec<u8>,
    rows: [Vec<f64>; ROWS],
}

impl Lanes {
    pub(in crate::saltation::steady) fn new(ny: usize) -> Self {
        Lanes {
            form: vec![GENERAL; ny],
            rows: std::array::from_fn(|_| vec![0.0; ny]),
        }
    }

    /// All rows, with the rows `out` of the column's lateral system that
    /// [`Steady2D::lateral_cells`] fills (`[gain, end, d_end, lo, up, x]`, as long), for it to
    /// cut into leaves.
    pub(in crate::saltation::steady) fn part<'a>(
        &'a mut self,
        out: [&'a mut [f64]; 6],
    ) -> Part<'a> {
        Part {
            form: &mut self.form,
            rows: self.rows.each_mut().map(|r| &mut r[..]),
            out,
        }
    }
}

#[cfg(test)]
impl Lanes {
    /// Cell `j`'s `[q, mean, ∂q/∂c0, ∂mean/∂c0]` after [`Steady2D::lateral_cells`] ([`VALUES`]).
    fn values(&self, j: usize) -> [f64; 4] {
        VALUES.map(|r| self.rows[r][j])
    }
}

/// The rows of some consecutive cells of a column ([`Lanes::part`]).
pub(in crate::saltation::steady) struct Part<'a> {
    form: &'a mut [u8],
    rows: [&'a mut [f64]; ROWS],
    out: [&'a mut [f64]; 6],
}

impl<'a> Part<'a> {
    /// The first `n` cells and the rest.
    pub(in crate::saltation::steady) fn split(self, n: usize) -> (Self, Self) {
        let n = n.min(self.form.len());
        let (f0, f1) = self.form.split_at_mut(n);
        let (rows, rows_hi) = split_rows(self.rows, n);
        let (out, out_hi) = split_rows(self.out, n);
        (
            Part {
                form: f0,
                rows,
                out,
            },
            Part {
                form: f1,
                rows: rows_hi,
                out: out_hi,
            },
        )
    }
}

/// Each row cut into its first `n` values and the rest.
fn split_rows<const R: usize>(
    rows: [&mut [f64]; R],
    n: usize,
) -> ([&mut [f64]; R], [&mut [f64]; R]) {
    let mut lo: [&mut [f64]; R] = std::array::from_fn(|_| Default::default());
    let mut hi: [&mut [f64]; R] = std::array::from_fn(|_| Default::default());
    for (k, r) in rows.into_iter().enumerate() {
        (lo[k], hi[k]) = r.split_at_mut(n);
    }
    (lo, hi)
}

impl Steady2D {
    /// The rows of the lateral system (`part`'s `out`) of the cells `j0..` of column `c` (as
    /// many as `part` holds), with their gains from the upwind densities `upwind`: each cell's
    /// `[q, mean, ∂q/∂c0, ∂mean/∂c0]` as [`Self::cell_with`] gives them with the derivatives,
    /// the exponentials and logarithms of the closed form a slice at a time (module docs),
    /// then its row ([`Self::lateral_rows`]).
    pub(in crate::saltation::steady) fn lateral_cells(
        &self,
        c: &ColumnSetup<'_>,
        j0: usize,
        upwind: &[f64],
        part: Part<'_>,
    ) {
        let Part { form, rows, out } = part;
        let n = form.len();
        let [
            t,
            c0,
            c1,
            rho0,
            lambda,
            z,
            e,
            one_minus,
            plus,
            inv,
            x,
            log,
            rate,
        ] = rows;
        self.gains_into(c, j0, upwind, &mut c0[..n]);
        let range = j0..j0 + n;
        let [ux, uy, a, b, erode, q_in] =
            [c.ux, c.uy, c.a, c.b, c.erode, c.q_in].map(|r| &r[range.clone()]);
        stage_slice(
            &self.cell_constants(),
            [ux, uy, a, b, erode, q_in],
            &c0[..n],
            &mut form[..n],
            [
                &mut t[..n],
                &mut c1[..n],
                &mut rho0[..n],
                &mut lambda[..n],
                &mut z[..n],
                &mut rate[..n],
            ],
        );
        decay_slice(&z[..n], &mut e[..n], &mut one_minus[..n]);
        parts_slice(
            [
                &t[..n],
                &c0[..n],
                &c1[..n],
                b,
                &rho0[..n],
                &lambda[..n],
                &e[..n],
            ],
            &mut z[..n],
            &one_minus[..n],
            [&mut plus[..n], &mut inv[..n], &mut x[..n], &mut log[..n]],
        );
        ln_slice(&mut log[..n]);
        // The four values of every cell into the rows `c1`, `x`, `log` and `one_minus`
        // ([`VALUES`]; those of the other cells below).
        finish_slice(
            [
                &lambda[..n],
                &plus[..n],
                &e[..n],
                &z[..n],
                &inv[..n],
                b,
                &rho0[..n],
                &t[..n],
                ux,
            ],
            [
                &mut c1[..n],
                &mut x[..n],
                &mut log[..n],
                &mut one_minus[..n],
            ],
        );
        let form = &form[..n];
        if form.iter().fold(false, |any, &f| any | (f == ZERO)) {
            zero_slice(
                [&t[..n], &rate[..n], ux],
                form,
                [
                    &mut c1[..n],
                    &mut x[..n],
                    &mut log[..n],
                    &mut one_minus[..n],
                ],
            );
        }
        for k in 0..n {
            if form[k] == GENERAL {
                [c1[k], x[k], log[k], one_minus[k]] = self.cell_with(c, j0 + k, c0[k], true);
            }
        }
        let values = [&c1[..n], &x[..n], &log[..n], &one_minus[..n]];
        self.lateral_rows(c, j0, &c0[..n], values, out);
    }
}

/// `[q, mean, ∂q/∂c0, ∂mean/∂c0]` of every cell from its parts, as
/// [`Steady2D::cell_with`] computes them from `riccati_d`'s: on entry the rows of the
/// parts, `x` and `ln(1 + x)` in `out`'s second and third rows; on return the four values.
#[inline(always)]
fn finish_kernel(parts: [&[f64]; 9], out: [&mut [f64]; 4]) {
    let n = parts[0].len();
    let [lambda, plus, e, h, inv, c2, rho0, t, ux] = parts.map(|r| &r[..n]);
    let [q, x_then_mean, log_then_dq, d_mean] = out.map(|r| &mut r[..n]);
    for k in 0..n {
        let p = RiccatiParts::of(plus[k], e[k], h[k]);
        let ln_1p_x = ln_1p_from(x_then_mean[k], log_then_dq[k]);
        let density = riccati_d_from(p, lambda[k], inv[k], c2[k], rho0[k], t[k], ln_1p_x);
        [q[k], x_then_mean[k], log_then_dq[k], d_mean[k]] = cell_values(density, ux[k], t[k]);
    }
}

dispatched!(
    /// [`finish_kernel`] in the widest registers the CPU has (the same bits on every path).
    fn finish_slice, finish_avx512, finish_avx2 (parts: [&[f64]; 9], out: [&mut [f64]; 4])
        => finish_kernel
);

/// Each cell's form and, if [`CLOSED`], its rows (`t`, `c1`, `ρ0`, `λ`, `λ t`), if [`ZERO`],
/// its `t` and its rate `c1` in `rate` (benign values else). Closed: a cell that moves, not on
/// bare ground, with a quadratic term, off the zero fixed point and with `λ t ≥ 10⁻⁶` — the
/// cells whose [`Steady2D::cell_with`] reaches `riccati_d`'s closed form. Zero: a cell that
/// moves, not on bare ground, at the zero fixed point (no gain, incoming density 0 after the
/// entrainment floor). From the setup rows `[ux, uy, a, b, erode, q_in]` and the gains `c0`,
/// every quotient computed and the results chosen.
#[inline(always)]
fn stage_kernel(
    k: &CellConstants,
    setup: [&[f64]; 6],
    c0: &[f64],
    form: &mut [u8],
    out: [&mut [f64]; 6],
) {
    let n = form.len();
    let [ux, uy, a, b, erode, q_in] = setup.map(|r| &r[..n]);
    let c0 = &c0[..n];
    let [t, c1, rho0, lambda, z, rate] = out.map(|r| &mut r[..n]);
    for j in 0..n {
        let (u, g) = (ux[j], c0[j]);
        let (time, loss, floor) = k.rates(u, uy[j], a[j], b[j], erode[j]);
        let r0 = (q_in[j] / u).max(floor);
        let (a1, a2) = (a[j] - loss, b[j]);
        let l = (a1 * a1 + 4.0 * g * a2).sqrt();
        let arg = l * time;
        // `cell_setup` gives no cell where ux ≤ 0; `cell_with` takes the general path on
        // bare ground, and `riccati_d` its other forms at c2 = 0, at the zero fixed point and
        // where λ t < 10⁻⁶.
        let fixed = (g == 0.0) & (r0 == 0.0);
        let special = (a2 == 0.0) | fixed | (arg < 1e-6);
        let moves = (u > 0.0) & !bare_branches(a[j], erode[j]);
        let take = moves & !special;
        let zero = moves & fixed;
        form[j] = if take {
            CLOSED
        } else if zero {
            ZERO
        } else {
            GENERAL
        };
        // Each row chosen on its own, so that the loop vectorises.
        let pick = |v: f64, benign: f64| if take { v } else { benign };
        t[j] = if take | zero { time } else { 1.0 };
        c1[j] = pick(a1, 1.0);
        rho0[j] = pick(r0, 0.0);
        lambda[j] = pick(l, 1.0);
        z[j] = pick(arg, 0.0);
        rate[j] = if zero { a1 } else { 0.0 };
    }
}

dispatched!(
    /// [`stage_kernel`] in the widest registers the CPU has (the same bits on every path).
    fn stage_slice, stage_avx512, stage_avx2
        (k: &CellConstants, setup: [&[f64]; 6], c0: &[f64], form: &mut [u8],
         out: [&mut [f64]; 6]) => stage_kernel
);

/// `[q, mean, ∂q/∂c0, ∂mean/∂c0]` into `out` of every cell whose form is [`ZERO`] (the others
/// left as they are), from the rows `[t, rate, ux]`: `q` and the mean 0, the derivatives those
/// of `riccati_d` at the zero fixed point, `φ1(c1, t) ux` and `φ2(c1, t)/t`
/// ([`phis_with`]), with the crate's `e^{c1 t} − 1` ([`exp_m1`]) in place of the library's.
#[inline(always)]
fn zero_kernel(rows: [&[f64]; 3], form: &[u8], out: [&mut [f64]; 4]) {
    let n = form.len();
    let [t, rate, ux] = rows.map(|r| &r[..n]);
    let [q, mean, d_q, d_mean] = out.map(|r| &mut r[..n]);
    for k in 0..n {
        let zero = form[k] == ZERO;
        let (f1, f2) = phis_with(rate[k], t[k], exp_m1(rate[k] * t[k]));
        let v = cell_values([0.0, 0.0, f1, f2], ux[k], t[k]);
        let keep = |v: f64, old: f64| if zero { v } else { old };
        (q[k], mean[k], d_q[k], d_mean[k]) = (
            keep(v[0], q[k]),
            keep(v[1], mean[k]),
            keep(v[2], d_q[k]),
            keep(v[3], d_mean[k]),
        );
    }
}

dispatched!(
    /// [`zero_kernel`] in the widest registers the CPU has (the same bits on every path).
    fn zero_slice, zero_avx512, zero_avx2 (rows: [&[f64]; 3], form: &[u8], out: [&mut [f64]; 4])
        => zero_kernel
);

/// The stable root `ρ+`, `1/λ`, `H` (over `λ t` in `z`), `x = c2 (ρ0 − ρ+) H` and `1 + x` of
/// every cell, as [`riccati_d`](crate::saltation::cell::riccati_d) computes them, from the rows
/// `[t, c0, c1, c2, ρ0, λ, e^{−λt}]` and `1 − e^{−λt}` ([`RiccatiParts::from_decay`]).
#[inline(always)]
fn parts_kernel(coef: [&[f64]; 7], z: &mut [f64], one_minus: &[f64], out: [&mut [f64]; 4]) {
    let n = z.len();
    let [t, c0, c1, c2, rho0, lambda, e] = coef.map(|r| &r[..n]);
    let one_minus = &one_minus[..n];
    let [plus, inv, x, log] = out.map(|r| &mut r[..n]);
    for k in 0..n {
        let l = lambda[k];
        let root = stable_root(c0[k], c1[k], c2[k], l);
        let p = RiccatiParts::from_decay(root, l, t[k], e[k], one_minus[k]);
        let xk = p.gain_term(c2[k], rho0[k]);
        (plus[k], inv[k], x[k], log[k]) = (root, 1.0 / l, xk, 1.0 + xk);
        z[k] = p.one_minus_decay_over();
    }
}

dispatched!(
    /// [`parts_kernel`] in the widest registers the CPU has (the same bits on every path).
    fn parts_slice, parts_avx512, parts_avx2
        (coef: [&[f64]; 7], z: &mut [f64], one_minus: &[f64], out: [&mut [f64]; 4])
        => parts_kernel
);

#[cfg(test)]
mod tests {
    use super::super::super::Steady2D;
    use super::super::super::march::CellConstants;
    use super::super::super::march::span;
    use super::{
        CLOSED, GENERAL, Lanes, ZERO, finish_kernel, parts_kernel, stage_kernel, zero_kernel,
    };
    use crate::bubble::{Separation, SeparationParams};
    use crate::model::Model;
    use crate::saltation::SaltationParams;
    use crate::shear::{ShearParams, WengFourier};
    use crate::surface::{BoundaryKind, Grid, State};
    use crate::testing::{Dune, dune_field};

    /// 2-D fields with lateral flow after their bubble and shear: swaying dunes on periodic
    /// axes, and on open axes with an influx, a lateral inflow at an oblique wind's edge and
    /// patches of bare or thinly covered ground.
    fn fields() -> Vec<(Steady2D, State)> {
        let dunes: Vec<Dune> = (0..2)
            .map(|k| Dune {
                crest_x: 128.0 * k as f64 + 90.0,
                height: 3.0 + 1.7 * k as f64,
                windward_slope: 0.1,
                crest_slope_fraction: 0.3,
                lee_angle_deg: 34.0,
                sway: 3.0,
            })
            .collect();
        let mut out = Vec::new();
        for (axes, influx, u_star) in [
            (BoundaryKind::Periodic, 0.0, 0.45),
            (BoundaryKind::Open, 0.02, 0.5),
        ] {
            let grid = Grid::new(256, 24, 1.0, 1.0, axes, axes).unwrap();
            let mut state = dune_field(&grid, 0.4, &dunes).unwrap();
            if axes == BoundaryKind::Open {
                // Bare ground, with a cover thinner than the erodible depth in places.
                for ((j, i), g) in state.ground.indexed_iter_mut() {
                    if (200..240).contains(&i) && j > 4 {
                        *g = state.h[[j, i]] - 1e-3 * ((i + j) % 3) as f64;
                    }
                }
            }
            state.inflow.fill(influx);
            state.wind = crate::surface::Wind::along_x(u_star).unwrap();
            Separation::new(&grid, SeparationParams::default())
                .unwrap()
                .step(&mut state, 1.0)
                .unwrap();
            WengFourier::new(&grid, ShearParams::default())
                .unwrap()
                .step(&mut state, 1.0)
                .unwrap();
            let mut s = Steady2D::new(&grid, SaltationParams::default()).unwrap();
            s.flux_into(&mut state).unwrap();
            out.push((s, state));
        }
        out
    }

    /// Every cell of every column (after the first) in lanes against [`Steady2D::cell_with`]
    /// with the derivatives: within 1e-12 of the field's largest value of each of the four
    /// quantities (the exponential and logarithm differ from the library's by up to an ulp);
    /// its row of the lateral system bit for bit that of its gain, neighbours and edge gain
    /// one cell at a time; the same bits whatever the cut of the column into leaves; and every
    /// kind of cell met.
    #[test]
    fn the_cells_in_lanes_are_the_cells_one_by_one() {
        let (mut closed, mut zeros, mut other, mut moving) = (0, 0, 0, 0);
        let mut worst = 0.0f64;
        for (s, state) in fields() {
            let (ny, nx) = state.grid().shape();
            let mut lanes = Lanes::new(ny);
            let mut rows = [0; 6].map(|_| vec![0.0; ny]);
            let mut cut_rows = rows.clone();
            let mut pairs = Vec::new();
            let bits = |v: &[Vec<f64>]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
            let per_dy = 1.0 / s.grid.dy();
            for i in 1..nx {
                let c = s.cols.column(i);
                let up = span(&s.cols.rho, i - 1);
                s.lateral_cells(&c, 0, up, lanes.part(rows.each_mut().map(|r| &mut r[..])));
                let values: Vec<[f64; 4]> = (0..ny).map(|j| lanes.values(j)).collect();
                // Cut into two leaves: the same bits.
                let at = 1 + i % (ny - 1);
                let (a, b) = lanes
                    .part(cut_rows.each_mut().map(|r| &mut r[..]))
                    .split(at);
                s.lateral_cells(&c, 0, up, a);
                s.lateral_cells(&c, at, up, b);
                assert_eq!(bits(&rows), bits(&cut_rows), "column {i}, cut at {at}");
                for (j, v) in values.iter().enumerate() {
                    assert_eq!(v.map(f64::to_bits), lanes.values(j).map(f64::to_bits));
                }
                for j in 0..ny {
                    // The row of cell j by its neighbours and edge gain, one cell at a time.
                    let c0 = s.gain(&c, j, up);
                    let (below, above) = s.neighbours(j);
                    let w_below = below.map_or(0.0, |m| c.uy[m].max(0.0) * per_dy);
                    let w_above = above.map_or(0.0, |m| -c.uy[m].min(0.0) * per_dy);
                    let edge = s.edge_gain(&c, (below, above));
                    let want = super::super::system_row(c0, values[j], w_below, w_above, edge);
                    let got: [f64; 6] = std::array::from_fn(|r| rows[r][j]);
                    assert_eq!(
                        got.map(f64::to_bits),
                        want.map(f64::to_bits),
                        "column {i}, cell {j}"
                    );
                    pairs.push((i, values[j], s.cell_with(&c, j, c0, true)));
                }
                let count = |f: u8| lanes.form.iter().filter(|&&c| c == f).count();
                closed += count(CLOSED);
                zeros += count(ZERO);
                other += count(GENERAL);
                moving += (0..ny)
                    .filter(|&j| c.ux[j] > 0.0 && lanes.form[j] == GENERAL)
                    .count();
            }
            // The general march's `1 + c2 y0 H` cancels where the incoming density is far
            // below saturation: there the logarithm's ulp grows to a few hundred.
            for q in 0..4 {
                let scale = pairs.iter().fold(0.0f64, |m, p| m.max(p.2[q].abs()));
                for (i, got, want) in &pairs {
                    let d = (got[q] - want[q]).abs();
                    worst = worst.max(d / scale);
                    assert!(
                        d <= 1e-12 * scale,
                        "column {i}, value {q}: {} vs {} (largest {scale})",
                        got[q],
                        want[q]
                    );
                }
            }
        }
        println!(
            "worst {worst:e}; closed {closed}, at the fixed point {zeros}, other {other} \
             ({moving} moving)"
        );
        assert!(
            closed > 5000 && zeros > 100 && moving > 100 && other > moving,
            "{closed} {zeros} {other} {moving}"
        );
    }

    /// [`stage_kernel`], [`parts_kernel`] and [`finish_kernel`] give the same bits on every
    /// path this CPU has: the stage for cells of every kind, the parts and values for roots of
    /// both signs of `c1`, a decay argument below the series bound and a cell where `1 + x`
    /// rounds to 1.
    #[test]
    fn the_kernels_give_the_same_bits_on_every_path() {
        let mut next = crate::saltation::uniform(0x94d0_49bb_1331_11eb);
        let n = 203;
        let mut row =
            |lo: f64, hi: f64| -> Vec<f64> { (0..n).map(|_| lo + (hi - lo) * next()).collect() };
        let (t, c0, c1) = (row(0.1, 3.0), row(0.0, 0.1), row(-2.0, 2.0));
        let (mut c2, rho0, ux) = (row(0.01, 0.3), row(0.0, 0.2), row(0.1, 4.0));
        c2[5] = 1e-30;
        let lambda: Vec<f64> = (0..n)
            .map(|k| (c1[k] * c1[k] + 4.0 * c0[k] * c2[k]).sqrt())
            .collect();
        let mut z: Vec<f64> = (0..n).map(|k| lambda[k] * t[k]).collect();
        z[3] = 1e-9;
        let (mut e, mut one_minus) = (vec![0.0; n], vec![0.0; n]);
        crate::saltation::elementary::decay_slice(&z, &mut e, &mut one_minus);
        // The stage's setup: cells at rest (ux ≤ 0), without quadratic term, on bare ground
        // (a > 0, erode < 1), at the zero fixed point, and ordinary ones.
        let [ux_in, uy, a, b, erode] = super::super::super::march::random_setup(&mut next, n);
        let mut row =
            |lo: f64, hi: f64| -> Vec<f64> { (0..n).map(|_| lo + (hi - lo) * next()).collect() };
        let mut q_in = row(0.0, 0.05);
        q_in.iter_mut().step_by(5).for_each(|q| *q = 0.0);
        let mut gains = row(0.0, 0.01);
        gains.iter_mut().step_by(3).for_each(|g| *g = 0.0);
        let grid = Grid::new(8, 8, 0.7, 1.3, BoundaryKind::Open, BoundaryKind::Open).unwrap();
        let k = Steady2D::new(&grid, SaltationParams::default())
            .unwrap()
            .cell_constants();
        type Stage = unsafe fn(&CellConstants, [&[f64]; 6], &[f64], &mut [u8], [&mut [f64]; 6]);
        type Parts = unsafe fn([&[f64]; 7], &mut [f64], &[f64], [&mut [f64]; 4]);
        type Finish = unsafe fn([&[f64]; 9], [&mut [f64]; 4]);
        type Zero = unsafe fn([&[f64]; 3], &[u8], [&mut [f64]; 4]);
        let mut paths: Vec<(&str, Stage, Parts, Finish, Zero)> = vec![(
            "portable",
            |k, s, g, c, o| stage_kernel(k, s, g, c, o),
            |a, b, c, d| parts_kernel(a, b, c, d),
            |a, b| finish_kernel(a, b),
            |a, b, c| zero_kernel(a, b, c),
        )];
        #[cfg(target_arch = "x86_64")]
        {
            use super::{
                finish_avx2, finish_avx512, parts_avx2, parts_avx512, stage_avx2, stage_avx512,
                zero_avx2, zero_avx512,
            };
            if std::arch::is_x86_feature_detected!("avx2") {
                paths.push(("AVX2", stage_avx2, parts_avx2, finish_avx2, zero_avx2));
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                paths.push((
                    "AVX-512F",
                    stage_avx512,
                    parts_avx512,
                    finish_avx512,
                    zero_avx512,
                ));
            }
        }
        let mut first: Option<Vec<u64>> = None;
        for (name, stage, parts, finish, zero) in paths {
            let mut form = vec![GENERAL; n];
            let mut o = [0; 6].map(|_| vec![0.0; n]);
            let [o0, o1, o2, o3, o4, o5] = &mut o;
            // SAFETY: each path was listed only where its instructions are available.
            unsafe {
                stage(
                    &k,
                    [&ux_in, &uy, &a, &b, &erode, &q_in],
                    &gains,
                    &mut form,
                    [o0, o1, o2, o3, o4, o5],
                )
            };
            let count = |f: u8| form.iter().filter(|&&c| c == f).count();
            let (taken, zeros) = (count(CLOSED), count(ZERO));
            assert!(taken > n / 4 && taken < n - n / 4, "{name}: {taken} of {n}");
            assert!(
                zeros >= 3 && zeros < n / 4,
                "{name}: {zeros} of {n} at the fixed point"
            );
            let staged: Vec<u64> = o.iter().flatten().map(|x| x.to_bits()).collect();
            let mut h = z.clone();
            let [mut plus, mut inv, mut x, mut log] = [0; 4].map(|_| vec![0.0; n]);
            // SAFETY: each path was listed only where its instructions are available.
            unsafe {
                parts(
                    [&t, &c0, &c1, &c2, &rho0, &lambda, &e],
                    &mut h,
                    &one_minus,
                    [&mut plus, &mut inv, &mut x, &mut log],
                )
            };
            assert!(log.contains(&1.0), "{name}");
            crate::saltation::elementary::ln_slice(&mut log);
            let [mut q, mut d_mean] = [0; 2].map(|_| vec![0.0; n]);
            // SAFETY: as above.
            unsafe {
                finish(
                    [&lambda, &plus, &e, &h, &inv, &c2, &rho0, &t, &ux],
                    [&mut q, &mut x, &mut log, &mut d_mean],
                )
            };
            // The cells at the zero fixed point on top (the others' values kept).
            // SAFETY: as above.
            unsafe {
                zero(
                    [&o[0], &o[5], &ux_in],
                    &form,
                    [&mut q, &mut x, &mut log, &mut d_mean],
                )
            };
            let bits: Vec<u64> = [&plus, &inv, &h, &q, &x, &log, &d_mean]
                .into_iter()
                .flatten()
                .map(|x| x.to_bits())
                .chain(staged)
                .chain(form.iter().map(|&c| u64::from(c)))
                .collect();
            match &first {
                None => first = Some(bits),
                Some(want) => assert_eq!(&bits, want, "{name}"),
            }
        }
    }
}
