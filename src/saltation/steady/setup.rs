//! The setup of the march, row by row: the slopes of each row, the coefficients sampled a
//! fraction of a cell downwind ([`sampling_shift`]), the grain velocity of every cell and its
//! linear and quadratic rates and erodible share.

use ndarray::{ArrayViewMut2, Axis, aview1, s};

use super::{Columns, Steady2D};
use crate::dispatch::dispatched;
use crate::error::Error;
use crate::parallel;
use crate::saltation::elementary::decay;
use crate::saltation::grain::{Row, ShiftArgs};
use crate::state::{contiguous, differences};
use crate::surface::State;

/// Rows of a leaf whose column-major values ([`GATHERED`] fields) are gathered in the leaf's
/// scratch before they are written: a column's values of consecutive rows are adjacent in
/// memory, so writing each row's values one by one, `ny` values apart, would take a cache line
/// per value.
const GROUP: usize = 8;

/// Column-major fields the setup writes: `a`, `b`, `erode`, `ux`, `uy` of [`Columns`].
const GATHERED: usize = 5;

/// Slices of `nx` values in the scratch of a leaf of the setup: the slopes along x and y, the
/// row of the grain balance ([`Row`]) and the gathered rows ([`GROUP`] per gathered field).
pub(super) const LEAF_ROWS: usize = 2 + Row::LEN + GATHERED * GROUP;

/// The fields the setup reads (row-major, the whole grid).
struct SetupInput<'a> {
    h: &'a [f64],
    ground: &'a [f64],
    tau_x: &'a [f64],
    tau_y: &'a [f64],
    bubble: &'a [bool],
}

/// What the setup of a block of rows writes: the column-major fields of [`Columns`] (shape
/// `(nx, rows)`), the grain velocity of the state (shape `(rows, nx)`), and the slope scratch
/// of the block's leaves.
struct SetupPart<'a> {
    erode: ArrayViewMut2<'a, f64>,
    a: ArrayViewMut2<'a, f64>,
    b: ArrayViewMut2<'a, f64>,
    col_ux: ArrayViewMut2<'a, f64>,
    col_uy: ArrayViewMut2<'a, f64>,
    ux: ArrayViewMut2<'a, f64>,
    uy: ArrayViewMut2<'a, f64>,
    slopes: &'a mut [Vec<f64>],
}

impl SetupPart<'_> {
    /// The first `leaves` leaves (the first `rows` rows, at most all) and the rest.
    fn split(self, leaves: usize, rows: usize) -> (Self, Self) {
        let rows = rows.min(self.ux.nrows());
        let leaves = leaves.min(self.slopes.len());
        fn col(
            v: ArrayViewMut2<'_, f64>,
            rows: usize,
        ) -> (ArrayViewMut2<'_, f64>, ArrayViewMut2<'_, f64>) {
            v.split_at(Axis(1), rows)
        }
        let (e0, e1) = col(self.erode, rows);
        let (a0, a1) = col(self.a, rows);
        let (b0, b1) = col(self.b, rows);
        let (cux0, cux1) = col(self.col_ux, rows);
        let (cuy0, cuy1) = col(self.col_uy, rows);
        let (ux0, ux1) = self.ux.split_at(Axis(0), rows);
        let (uy0, uy1) = self.uy.split_at(Axis(0), rows);
        let (s0, s1) = self.slopes.split_at_mut(leaves);
        (
            SetupPart {
                erode: e0,
                a: a0,
                b: b0,
                col_ux: cux0,
                col_uy: cuy0,
                ux: ux0,
                uy: uy0,
                slopes: s0,
            },
            SetupPart {
                erode: e1,
                a: a1,
                b: b1,
                col_ux: cux1,
                col_uy: cuy1,
                ux: ux1,
                uy: uy1,
                slopes: s1,
            },
        )
    }
}

impl Steady2D {
    /// Grain velocity, rates and erodible shares of every cell; writes `ux`, `uy`. Row by row in
    /// memory order, with the slopes of a row computed once into the leaf's scratch; the leaves
    /// (blocks of rows) are independent ([`crate::parallel`]).
    ///
    /// # Errors
    /// [`Error::Layout`] for an input field not in row-major layout.
    pub(super) fn prepare(
        &self,
        state: &mut State,
        m: &mut Columns,
        slopes: &mut [Vec<f64>],
    ) -> Result<(), Error> {
        let len = self.rows_per_leaf;
        let input = SetupInput {
            h: contiguous("h", &state.h)?,
            ground: contiguous("ground", &state.ground)?,
            tau_x: contiguous("tau_x", &state.tau_x)?,
            tau_y: contiguous("tau_y", &state.tau_y)?,
            bubble: contiguous("bubble", &state.bubble)?,
        };
        let part = SetupPart {
            erode: m.erode.view_mut(),
            a: m.a.view_mut(),
            b: m.b.view_mut(),
            col_ux: m.ux.view_mut(),
            col_uy: m.uy.view_mut(),
            ux: state.ux.view_mut(),
            uy: state.uy.view_mut(),
            slopes,
        };
        let leaves = parallel::leaf_count(self.grid.ny(), len);
        let done: Result<(), std::convert::Infallible> = parallel::for_each_leaf(
            part,
            0..leaves,
            &|part: SetupPart<'_>, n| part.split(n, n * len),
            &|part, k| {
                self.prepare_rows(&input, part, k * len);
                Ok(())
            },
        );
        let Ok(()) = done;
        Ok(())
    }

    /// [`Self::prepare`] on the rows `j0..j0 + part.rows()`.
    fn prepare_rows(&self, input: &SetupInput<'_>, mut part: SetupPart<'_>, j0: usize) {
        let g = self.grid;
        let (ny, nx) = g.shape();
        let (px, py) = (g.x_boundary().is_periodic(), g.y_boundary().is_periodic());
        let (dx, dy) = (g.dx(), g.dy());
        let p = &self.params;
        let rate = p.g * p.gamma / (2.0 * p.alpha * self.tau_t);
        let friction = p.friction();
        let slip = p.slip();
        let rates = RateConstants {
            rate,
            friction,
            tau_t: self.tau_t,
            erodible_depth: p.erodible_depth,
        };
        let shift = ShiftArgs {
            rate,
            slip,
            tau_t: self.tau_t,
            dx,
        };
        let (raw, rest) = part.slopes[0].split_at_mut(2 * nx);
        let (sx, sy) = raw.split_at_mut(nx);
        let (rest, gathered) = rest.split_at_mut(Row::LEN * nx);
        let mut row = Row::new(rest, nx);
        let rows = part.ux.nrows();
        for g0 in (0..rows).step_by(GROUP) {
            let group = GROUP.min(rows - g0);
            for r in 0..group {
                let (jj, j) = (g0 + r, j0 + g0 + r);
                let span = |j: usize| j * nx..(j + 1) * nx;
                let h = &input.h[span(j)];
                // Central differences; one-sided at an open edge; zero along an axis of one cell.
                if nx == 1 {
                    sx[0] = 0.0;
                } else {
                    sx[0] = if px {
                        (h[1] - h[nx - 1]) / (2.0 * dx)
                    } else {
                        (h[1] - h[0]) / dx
                    };
                    if nx > 2 {
                        differences(&mut sx[1..nx - 1], &h[2..], &h[..nx - 2], 2.0 * dx);
                    }
                    sx[nx - 1] = if px {
                        (h[0] - h[nx - 2]) / (2.0 * dx)
                    } else {
                        (h[nx - 1] - h[nx - 2]) / dx
                    };
                }
                if ny == 1 {
                    sy.fill(0.0);
                } else {
                    let (lo, hi, d) = if j == 0 {
                        if py {
                            (ny - 1, 1, 2.0 * dy)
                        } else {
                            (0, 1, dy)
                        }
                    } else if j == ny - 1 {
                        if py {
                            (ny - 2, 0, 2.0 * dy)
                        } else {
                            (ny - 2, ny - 1, dy)
                        }
                    } else {
                        (j - 1, j + 1, 2.0 * dy)
                    };
                    let (below, above) = (&input.h[span(lo)], &input.h[span(hi)]);
                    differences(sy, above, below, d);
                }
                let ground = &input.ground[span(j)];
                let (tau_x, tau_y) = (&input.tau_x[span(j)], &input.tau_y[span(j)]);
                let bubble = &input.bubble[span(j)];
                // Sample the cell's coefficients a fraction θ of a cell downwind of its centre
                // (see `sampling_shift`), towards the next cell unless that one is in a bubble or
                // beyond an open outlet. (Bubble cells get no grain velocity.) First, for every
                // cell, the argument `dx / ls` of the shift, with the saturation length of the flat
                // bed at the cell's stress (slope ignored), NaN below the threshold, four cells per
                // instruction (`GrainBalance::shift_arguments`); `row.speed` is scratch until the
                // grain balance.
                self.balance
                    .shift_arguments(row.speed, tau_x, tau_y, &shift);
                // The shifts θ (0 where the argument is NaN), a row at a time.
                sampling_shifts(row.speed);
                // Every cell but the last has its next cell in the row: in wide registers.
                let last = nx - 1;
                downwind(
                    [
                        &mut row.tx[..last],
                        &mut row.ty[..last],
                        &mut row.sx[..last],
                        &mut row.sy[..last],
                    ],
                    [tau_x, tau_y, sx, sy],
                    row.speed,
                    bubble,
                );
                let next = g.x_after(last).filter(|&n| !bubble[last] && !bubble[n]);
                for (out, at) in [
                    (&mut row.tx[last], tau_x),
                    (&mut row.ty[last], tau_y),
                    (&mut row.sx[last], &sx[..]),
                    (&mut row.sy[last], &sy[..]),
                ] {
                    *out = match next.filter(|_| row.speed[last] > 0.0) {
                        Some(n) => at[last] + row.speed[last] * (at[n] - at[last]),
                        None => at[last],
                    };
                }
                // The grain velocity with |τ| (of the sampled stress) and |u|, the row in lockstep.
                self.balance.solve_row(&mut row, bubble);
                // Row r of each field's block of `gathered`, and the state's rows.
                let mut out = gathered
                    .chunks_mut(GROUP * nx)
                    .map(|f| &mut f[r * nx..][..nx]);
                let mut next = || out.next().expect("a block per gathered field");
                let (fa, fb, fe, fux, fuy) = (next(), next(), next(), next(), next());
                coefficients(
                    [fa, fb, fe, fux, fuy],
                    [row.ux, row.uy, row.tau, row.speed, h, ground],
                    &rates,
                );
                part.ux.row_mut(jj).assign(&aview1(fux));
                part.uy.row_mut(jj).assign(&aview1(fuy));
            }
            // The group's column-major values: per column, one run of `group` rows (a cache
            // line where the group is aligned) instead of one value per row.
            let fields = [
                &mut part.a,
                &mut part.b,
                &mut part.erode,
                &mut part.col_ux,
                &mut part.col_uy,
            ];
            for (dest, src) in fields.into_iter().zip(gathered.chunks(GROUP * nx)) {
                let mut dest = dest.slice_mut(s![.., g0..g0 + group]);
                if group == 1
                    && let Some(d) = dest.as_slice_mut()
                {
                    // A profile: the group is its one row, contiguous in the field too.
                    d.copy_from_slice(&src[..nx]);
                    continue;
                }
                for (i, mut run) in dest.outer_iter_mut().enumerate() {
                    for (r, v) in run.iter_mut().enumerate() {
                        *v = src[r * nx + i];
                    }
                }
            }
        }
    }
}

/// The share of a cell holding `depth` m of sand that erodes as sand (the rest is bare ground):
/// with `s = depth / δ` clamped to `[0, 1]`, the smooth step `s² (3 − 2s)`, which rises from 0
/// on bare ground to 1 at the depth δ with zero slope at both ends. So the step is continuous,
/// and differentiable, in the sand depth, and a film of round-off sand (`s ≈ 10⁻⁹`) weighs
/// ~10⁻¹⁸. With `δ = 0` the switch of the paper: 1 where there is any sand, 0 on bare ground.
pub(crate) fn erodibility(depth: f64, delta: f64) -> f64 {
    if delta > 0.0 {
        let s = (depth / delta).clamp(0.0, 1.0);
        s * s * (3.0 - 2.0 * s)
    } else if depth > 0.0 {
        1.0
    } else {
        0.0
    }
}

/// Where in a cell its uniform coefficients are sampled, as a fraction of a cell downwind of
/// the centre, for `r = dx / ls`.
///
/// The march integrates each cell with uniform coefficients. For the linearised relaxation
/// `ls dq/dx = qs(x) − q` with `qs` varying linearly across the cell, the exact outflow equals
/// the uniform-coefficient one if `qs` is sampled at `x* = dx / (1 − e^{−r}) − ls` from the
/// upwind face, i.e. `θ = 1/(1 − e^{−r}) − 1/r − 1/2` cells downwind of the centre: 0 (the
/// midpoint) when `ls ≫ dx`, → ½ (the downwind face) when `ls ≪ dx`. Sampling at the centre
/// instead delays the flux by up to half a cell, a first-order error in the growth rate of
/// bedforms (`docs/time_stepping.md`). 0 where `r` is NaN (stress at or below the threshold)
/// or not positive.
#[inline(always)]
pub(crate) fn sampling_shift(r: f64) -> f64 {
    // 1 − e^{−r} without cancellation (`decay`); every branch computed, then one chosen, so
    // that a row of cells takes the same path in wide registers.
    let (_, one_minus) = decay(r);
    let full = 1.0 / one_minus - 1.0 / r - 0.5;
    // Series for small r: 1/(1 − e^{−r}) = 1/r + 1/2 + r/12 − r³/720 + …
    let series = r / 12.0 - r * r * r / 720.0;
    if r.is_nan() || r <= 0.0 {
        0.0
    } else if r < 1e-3 {
        series
    } else {
        full
    }
}

#[inline(always)]
fn sampling_shift_kernel(r: &mut [f64]) {
    for x in r.iter_mut() {
        *x = sampling_shift(*x);
    }
}

dispatched!(
    /// `r[i] = sampling_shift(r[i])` for a row of cells, in the widest registers the CPU has
    /// (the bits of one cell at a time).
    fn sampling_shifts, sampling_shifts_avx512, sampling_shifts_avx2
        (r: &mut [f64]) => sampling_shift_kernel
);

/// The downwind sample of a row's fields: for every cell `i` of `out` (each `n` long; the
/// fields `at` and `bubble` hold `n + 1` cells), `out[f][i] = v + θ (at[f][i + 1] − v)` with
/// `v = at[f][i]` and `θ = theta[i]`, where `θ > 0` and neither the cell nor the next is in a
/// bubble; else `v`. Both sides computed, then one chosen, so that the row vectorises.
#[inline(always)]
fn downwind_kernel(out: [&mut [f64]; 4], at: [&[f64]; 4], theta: &[f64], bubble: &[bool]) {
    let [o0, o1, o2, o3] = out;
    let n = o0.len();
    let (o1, o2, o3) = (&mut o1[..n], &mut o2[..n], &mut o3[..n]);
    let [a0, a1, a2, a3] = at.map(|a| &a[..=n]);
    let (theta, bubble) = (&theta[..n], &bubble[..=n]);
    for i in 0..n {
        let t = theta[i];
        let shifted = (t > 0.0) & !(bubble[i] | bubble[i + 1]);
        let lerp = |a: &[f64]| {
            let v = a[i];
            let moved = v + t * (a[i + 1] - v);
            if shifted { moved } else { v }
        };
        (o0[i], o1[i], o2[i], o3[i]) = (lerp(a0), lerp(a1), lerp(a2), lerp(a3));
    }
}

dispatched!(
    /// [`downwind_kernel`] in the widest registers the CPU has (the same bits).
    fn downwind, downwind_avx512, downwind_avx2
        (out: [&mut [f64]; 4], at: [&[f64]; 4], theta: &[f64], bubble: &[bool]) => downwind_kernel
);

/// The constants of a cell's rates ([`coefficient_kernel`]).
struct RateConstants {
    /// `g γ / (2 α τt)`.
    rate: f64,
    /// The friction term of the quadratic rate.
    friction: f64,
    tau_t: f64,
    erodible_depth: f64,
}

/// The march's coefficients of a row from its grain balance: with `[ux, uy, tau, speed, h,
/// ground] = input`, where grains move (`ux > 0`, both components finite) `out = [a, b,
/// erode, ux, uy]` with `a = r (τ − τt)`, `b = r · friction`, `r = rate / |u|`, and the
/// erodible share of the sand depth; elsewhere zeros (`ux = 0` marks the cell as blocked for
/// the march). Both sides computed, then one chosen, so that the row vectorises.
#[inline(always)]
fn coefficient_kernel(out: [&mut [f64]; 5], input: [&[f64]; 6], k: &RateConstants) {
    let [fa, fb, fe, fux, fuy] = out;
    let n = fa.len();
    let (fb, fe, fux, fuy) = (&mut fb[..n], &mut fe[..n], &mut fux[..n], &mut fuy[..n]);
    let [ux, uy, tau, speed, h, ground] = input.map(|v| &v[..n]);
    for i in 0..n {
        let (u0, u1) = (ux[i], uy[i]);
        let moving = (u0 > 0.0) & u0.is_finite() & u1.is_finite();
        let common = k.rate / speed[i];
        let f = erodibility(h[i] - ground[i], k.erodible_depth);
        let pick = |v: f64| if moving { v } else { 0.0 };
        fa[i] = pick(common * (tau[i] - k.tau_t));
        fb[i] = pick(common * k.friction);
        fe[i] = pick(f);
        fux[i] = pick(u0);
        fuy[i] = pick(u1);
    }
}

dispatched!(
    /// [`coefficient_kernel`] in the widest registers the CPU has (the same bits).
    fn coefficients, coefficients_avx512, coefficients_avx2
        (out: [&mut [f64]; 5], input: [&[f64]; 6], k: &RateConstants) => coefficient_kernel
);

#[cfg(test)]
mod sampling_tests {
    use super::{erodibility, sampling_shift, sampling_shifts};

    /// The share rises from 0 to 1 over the erodible depth, monotone, with the paper's switch
    /// at `δ = 0`.
    #[test]
    fn the_erodible_share_is_a_smooth_step_of_the_depth() {
        let delta = 1e-3;
        assert_eq!(erodibility(0.0, delta), 0.0);
        assert_eq!(erodibility(-1e-300, delta), 0.0);
        assert_eq!(erodibility(delta, delta), 1.0);
        assert_eq!(erodibility(7.0, delta), 1.0);
        assert_eq!(erodibility(0.5 * delta, delta), 0.5);
        assert!((erodibility(1e-12, delta) / 3e-18 - 1.0).abs() < 1e-8);
        let mut last = 0.0;
        for k in 0..=1000 {
            let f = erodibility(delta * f64::from(k) / 1000.0, delta);
            assert!(f >= last && f <= 1.0);
            last = f;
        }
        assert_eq!(erodibility(1e-300, 0.0), 1.0);
        assert_eq!(erodibility(0.0, 0.0), 0.0);
    }

    /// The shifted sample makes the uniform-coefficient outflow exact for a linear target:
    /// with `qs(x) = a + b x`, the exact solution of `ls q' = qs − q` from `q0` over `dx` is
    /// `a + b (dx − ls) + (q0 − a + b ls) e^{−r}`.
    #[test]
    fn shifted_sample_is_exact_for_a_linear_target() {
        let (a, b, q0) = (0.02, 0.003, 0.011);
        for &(dx, ls) in &[(1.0, 0.3), (1.0, 3.0), (0.25, 0.5), (2.0, 0.05), (1.0, 1e5)] {
            let r: f64 = dx / ls;
            let exact = a + b * (dx - ls) + (q0 - a + b * ls) * (-r).exp();
            let x_star = (0.5 + sampling_shift(r)) * dx;
            let target = a + b * x_star;
            let uniform = target + (q0 - target) * (-r).exp();
            assert!(
                (uniform - exact).abs() < 1e-10 * exact.abs(),
                "dx {dx}, ls {ls}: {uniform} vs {exact}"
            );
        }
        assert!(sampling_shift(1e-9).abs() < 1e-9);
        assert!((sampling_shift(1e6) - 0.5).abs() < 1e-5);
    }

    /// The shift against the same formula with the library's `exp` and `expm1`, within the
    /// rounding of the terms that cancel in it; and a row at a time on every path this CPU has,
    /// the bits of one cell at a time (0 for NaN).
    #[test]
    fn the_shift_matches_the_library_formula_and_a_row_gives_one_cells_bits() {
        let library = |r: f64| {
            let one_minus = if r > 0.5 {
                1.0 - (-r).exp()
            } else {
                -(-r).exp_m1()
            };
            1.0 / one_minus - 1.0 / r - 0.5
        };
        let rs: Vec<f64> = (0..4000)
            .map(|k| 10f64.powf(-3.0 + 6.0 * f64::from(k) / 4000.0))
            .collect();
        for &r in &rs {
            let (got, want) = (sampling_shift(r), library(r));
            assert!(
                (got - want).abs() <= 4.0 * f64::EPSILON * (1.0 / r + 1.0),
                "r {r:e}: {got:e} vs {want:e}"
            );
        }
        let mut row: Vec<f64> = rs.iter().copied().take(61).collect();
        row.extend([f64::NAN, 0.0, 1e-5, f64::INFINITY, 0.5, 0.25]);
        let want: Vec<u64> = row.iter().map(|&r| sampling_shift(r).to_bits()).collect();
        assert_eq!(sampling_shift(f64::NAN), 0.0);
        type Path = unsafe fn(&mut [f64]);
        let mut paths: Vec<Path> = vec![sampling_shifts];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                paths.push(super::sampling_shifts_avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                paths.push(super::sampling_shifts_avx512);
            }
        }
        for path in paths {
            let mut v = row.clone();
            // SAFETY: each path was listed only where its instructions are available.
            unsafe { path(&mut v) };
            assert_eq!(v.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), want);
        }
    }
}

#[cfg(test)]
mod row_tests {
    use super::{RateConstants, coefficients, downwind, erodibility};
    use crate::saltation::uniform;
    use crate::surface::{BoundaryKind, Grid};

    /// Values that take every side of the kernels' choices: signed zeros, infinities, NaN,
    /// and ordinary numbers of both signs.
    fn values(n: usize, seed: u64) -> Vec<f64> {
        let mut u = uniform(seed);
        (0..n)
            .map(|_| match (u() * 12.0) as u32 {
                0 => 0.0,
                1 => -0.0,
                2 => f64::INFINITY,
                3 => f64::NAN,
                4 => -1.0 - u(),
                _ => 4.0 * u() - 1.0,
            })
            .collect()
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// Every path of the two row kernels gives the bits of the cell-by-cell loops they
    /// replaced, written here as they were: the downwind sample through `Grid::x_after` with
    /// early exits, the coefficients with an `if` per cell.
    #[test]
    fn the_row_kernels_give_the_cell_by_cell_bits() {
        type Down = unsafe fn([&mut [f64]; 4], [&[f64]; 4], &[f64], &[bool]);
        type Coef = unsafe fn([&mut [f64]; 5], [&[f64]; 6], &RateConstants);
        let mut paths: Vec<(Down, Coef)> = vec![(downwind, coefficients)];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                paths.push((super::downwind_avx2, super::coefficients_avx2));
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                paths.push((super::downwind_avx512, super::coefficients_avx512));
            }
        }
        for (nx, periodic, seed) in [(1, true, 1), (2, false, 2), (37, true, 3), (64, false, 4)] {
            let kind = if periodic {
                BoundaryKind::Periodic
            } else {
                BoundaryKind::Open
            };
            let g = Grid::profile(nx, 1.0, kind).unwrap();
            let field = |k: u64| values(nx, 100 * seed + k);
            let a = field(1);
            let at = [field(3), field(4), field(5), field(6)];
            let mut u = uniform(seed);
            let theta: Vec<f64> = field(7)
                .iter()
                .map(|&t| if u() < 0.6 { u() } else { t })
                .collect();
            let bubble: Vec<bool> = (0..nx).map(|_| u() < 0.3).collect();
            // The downwind sample of every cell but the last.
            let want_w: Vec<Vec<f64>> = at
                .iter()
                .map(|f| {
                    (0..nx - 1)
                        .map(|i| {
                            let mut v = f[i];
                            let next = g.x_after(i).filter(|&n| !bubble[i] && !bubble[n]);
                            if let Some(n) = next.filter(|_| theta[i] > 0.0) {
                                v += theta[i] * (f[n] - v);
                            }
                            v
                        })
                        .collect()
                })
                .collect();
            // The coefficients.
            let input: [Vec<f64>; 6] = [
                field(8),
                field(9),
                field(10),
                field(11),
                field(12),
                a.clone(),
            ];
            let h: Vec<f64> = input[4].iter().map(|x| x * 2e-3).collect();
            for delta in [1e-3, 0.0] {
                let k = RateConstants {
                    rate: 3.1,
                    friction: 0.37,
                    tau_t: 0.06,
                    erodible_depth: delta,
                };
                let mut want_c: [Vec<f64>; 5] = Default::default();
                for i in 0..nx {
                    let (u0, u1) = (input[0][i], input[1][i]);
                    let row = if u0 > 0.0 && u0.is_finite() && u1.is_finite() {
                        let common = k.rate / input[3][i];
                        [
                            common * (input[2][i] - k.tau_t),
                            common * k.friction,
                            erodibility(h[i] - input[5][i], delta),
                            u0,
                            u1,
                        ]
                    } else {
                        [0.0; 5]
                    };
                    for (w, v) in want_c.iter_mut().zip(row) {
                        w.push(v);
                    }
                }
                for &(down, coef) in &paths {
                    let mut w: [Vec<f64>; 4] = Default::default();
                    let mut c: [Vec<f64>; 5] = Default::default();
                    w.iter_mut().for_each(|v| *v = vec![9.0; nx - 1]);
                    c.iter_mut().for_each(|v| *v = vec![9.0; nx]);
                    let [w0, w1, w2, w3] = &mut w;
                    let [c0, c1, c2, c3, c4] = &mut c;
                    let inp = [
                        &input[0][..],
                        &input[1],
                        &input[2],
                        &input[3],
                        &h,
                        &input[5],
                    ];
                    // SAFETY: each path was listed only where its instructions are available.
                    unsafe {
                        down(
                            [w0, w1, w2, w3],
                            [&at[0], &at[1], &at[2], &at[3]],
                            &theta,
                            &bubble,
                        );
                        coef([c0, c1, c2, c3, c4], inp, &k);
                    }
                    for (got, want) in w.iter().zip(&want_w) {
                        assert_eq!(bits(got), bits(want), "downwind, {nx} cells");
                    }
                    for (got, want) in c.iter().zip(&want_c) {
                        assert_eq!(bits(got), bits(want), "coefficients, {nx} cells, δ {delta}");
                    }
                }
            }
        }
    }
}
