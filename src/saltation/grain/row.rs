//! The grain velocities of a row of cells, four cells in lockstep ([`GrainBalance::solve_row`]):
//! the balance of each as [`GrainBalance::solve_with_norms`] solves it, up to a few Newton
//! corrections of the direction for four cells at a time with no branch within them, the
//! unsettled ones alone.

use super::{GrainBalance, LANES, SETTLED, admissible, exact_square_root, norm, stops};
use crate::saltation::lane::{F4, Pack};
#[cfg(target_arch = "x86_64")]
use crate::saltation::lane::{F4Avx, F8Avx512};

/// ([`GrainBalance::solve_row`]).
const ROW_CORRECTIONS: usize = 3;

/// The lanes of a register of two groups that still turn (1) after a correction, by which of
/// the two have settled (`done[0] | done[1] << 1`; both settled ends the corrections).
const TURNING: [[f64; 8]; 4] = [
    turning(false, false),
    turning(true, false),
    turning(false, true),
    turning(true, true),
];

/// The lanes of [`TURNING`] where the first and the second group have `done` or not.
const fn turning(first_done: bool, second_done: bool) -> [f64; 8] {
    let mut lanes = [0.0; 8];
    let mut l = 0;
    while l < 2 * LANES {
        let done = if l < LANES { first_done } else { second_done };
        lanes[l] = if done { 0.0 } else { 1.0 };
        l += 1;
    }
    lanes
}

/// Row scratch of [`GrainBalance::solve_row`]: inputs and outputs.
pub(in crate::saltation) struct Row<'a> {
    pub tx: &'a mut [f64],
    pub ty: &'a mut [f64],
    pub sx: &'a mut [f64],
    pub sy: &'a mut [f64],
    pub ux: &'a mut [f64],
    pub uy: &'a mut [f64],
    pub tau: &'a mut [f64],
    pub speed: &'a mut [f64],
}

impl<'a> Row<'a> {
    /// Slices of a row of `n` cells from `buffer` (at least [`Row::LEN`]` · n` long).
    pub fn new(buffer: &'a mut [f64], n: usize) -> Self {
        let mut chunks = buffer.chunks_mut(n.max(1));
        let mut next = || chunks.next().expect("a buffer of Row::LEN rows");
        Row {
            tx: next(),
            ty: next(),
            sx: next(),
            sy: next(),
            ux: next(),
            uy: next(),
            tau: next(),
            speed: next(),
        }
    }

    /// Slices per cell in the buffer of [`Row::new`].
    pub const LEN: usize = 8;
}

impl GrainBalance {
    /// Grain velocities of a row of cells, the balance of each solved as by
    /// [`Self::solve_with_norms`] but [`LANES`] cells in lockstep: up to [`ROW_CORRECTIONS`]
    /// Newton corrections of the direction for the four cells together, with no branch within
    /// them, so that the work vectorises and the cells' dependency chains (square roots,
    /// divisions) overlap. The four stop after the first correction that leaves each of them
    /// settled (at most [`SETTLED`]), the criterion of the one-cell solve; a cell that has not
    /// settled by the last one continues alone.
    /// On entry `row.{tx, ty, sx, sy}` hold each cell's stress (Pa) and slope; on return
    /// `row.{ux, uy, tau, speed}` hold `u`, `|τ|` and `|u|`. Cells where `skip` is set get
    /// zeros.
    pub(in crate::saltation) fn solve_row(&self, row: &mut Row<'_>, skip: &[bool]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: AVX-512F is available (checked just above).
                unsafe { self.solve_row_avx512(row, skip) };
                return;
            }
            if std::arch::is_x86_feature_detected!("avx") {
                // SAFETY: AVX is available (checked just above).
                unsafe { self.solve_row_avx(row, skip) };
                return;
            }
        }
        self.solve_row_in::<F4>(row, skip);
    }

    /// [`Self::solve_row`] in AVX registers, four lanes per instruction: the same bits.
    ///
    /// # Safety
    /// Only where AVX is available.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn solve_row_avx(&self, row: &mut Row<'_>, skip: &[bool]) {
        self.solve_row_in::<F4Avx>(row, skip);
    }

    /// [`Self::solve_row`] in AVX-512 registers: two lockstep groups of four in the eight lanes
    /// of one register (each group stopping as if alone), the same bits.
    ///
    /// # Safety
    /// Only where AVX-512F is available.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn solve_row_avx512(&self, row: &mut Row<'_>, skip: &[bool]) {
        if self.along_x_row(row, skip) {
            return;
        }
        let n = row.tx.len();
        let pairs = n / (2 * LANES) * (2 * LANES);
        for i0 in (0..pairs).step_by(2 * LANES) {
            // The two groups in one register where both take the same start (both along x
            // or neither), else each in four lanes.
            let (a, b) = (
                self.corrections(row, i0, LANES),
                self.corrections(row, i0 + LANES, LANES),
            );
            if a == b {
                self.solve_chunk::<F8Avx512>(row, i0, 2 * LANES, a);
            } else {
                self.solve_chunk::<F4Avx>(row, i0, LANES, a);
                self.solve_chunk::<F4Avx>(row, i0 + LANES, LANES, b);
            }
        }
        self.solve_fours::<F4Avx>(row, pairs);
        self.finish_row(row, skip);
    }

    /// [`Self::solve_row`] with the lanes of `Q`.
    #[inline(always)]
    fn solve_row_in<Q: Pack>(&self, row: &mut Row<'_>, skip: &[bool]) {
        if self.along_x_row(row, skip) {
            return;
        }
        self.solve_fours::<Q>(row, 0);
        self.finish_row(row, skip);
    }

    /// [`Self::solve_row`] where every cell of the row lies along x (`ty` and `sy` zero, of
    /// either sign: a profile, or a uniform-in-y field): the explicit solution
    /// ([`Self::start_along_x`]) cell by cell, in one loop of selects that the compiler
    /// vectorises, with the row's end ([`Self::finish_row`]) in the same loop. The lockstep
    /// groups give these cells the same bits: the explicit solution, where the roots of its
    /// squares are exact. `false`, with nothing settled, where a cell is not along x or a root
    /// may not be exact: the caller then solves the row in groups.
    #[inline(always)]
    fn along_x_row(&self, row: &mut Row<'_>, skip: &[bool]) -> bool {
        let n = row.tx.len();
        let (tx, ty, sx, sy) = (&row.tx[..n], &row.ty[..n], &row.sx[..n], &row.sy[..n]);
        let along_x = ty
            .iter()
            .zip(sy)
            .fold(true, |all, (&a, &b)| all & (a == 0.0) & (b == 0.0));
        if !along_x {
            return false;
        }
        let (ux, uy) = (&mut row.ux[..n], &mut row.uy[..n]);
        let (tau, speed, skip) = (&mut row.tau[..n], &mut row.speed[..n], &skip[..n]);
        let (mut exact, mut alone) = (true, false);
        for i in 0..n {
            let (st, squared) = self.start_along_x(tx[i], ty[i], sx[i], sy[i]);
            exact &= squared.iter().fold(true, |e, &x| e & exact_square_root(x));
            let stopped = stops(st.pn, self.friction);
            let u = [
                if stopped { 0.0 } else { st.along[0] },
                if stopped { 0.0 } else { st.along[1] },
            ];
            let (moved, off) = (!skip[i], |v: f64| if skip[i] { 0.0 } else { v });
            (ux[i], uy[i], tau[i]) = (off(u[0]), off(u[1]), off(st.tau));
            speed[i] = off(norm(u[0], u[1]));
            alone |= moved & u[0].is_nan();
        }
        if !exact {
            return false;
        }
        if alone {
            // Not finite: alone, as the row's end does.
            self.solve_unsettled(row, skip);
        }
        true
    }

    /// The cells from `from` to the end of the row in groups of [`LANES`] (the last one
    /// shorter), each in the lanes of `Q`.
    #[inline(always)]
    fn solve_fours<Q: Pack>(&self, row: &mut Row<'_>, from: usize) {
        let n = row.tx.len();
        for i0 in (from..n).step_by(LANES) {
            let m = LANES.min(n - i0);
            let c = self.corrections(row, i0, m);
            self.solve_chunk::<Q>(row, i0, m, c);
        }
    }

    /// The corrections of the group of the `m` cells from `i0`: none where they all lie along
    /// x only (a profile, or a uniform-in-y stretch: the explicit solution), else
    /// [`ROW_CORRECTIONS`].
    #[inline(always)]
    fn corrections(&self, row: &Row<'_>, i0: usize, m: usize) -> usize {
        let along_x = (i0..i0 + m).all(|i| row.ty[i] == 0.0 && row.sy[i] == 0.0);
        if along_x { 0 } else { ROW_CORRECTIONS }
    }

    /// The `m` cells from `i0` (`m ≤ P::N`) in the lanes of `P`, with `corrections`; the lanes
    /// past the end repeat the first cell of the chunk.
    #[inline(always)]
    fn solve_chunk<P: Pack>(&self, row: &mut Row<'_>, i0: usize, m: usize, corrections: usize) {
        // (Closures return plain arrays only: a closure does not inherit the target features of
        // the function it is written in, so the lanes' operations stay outside them.)
        let at = |l: usize| i0 + if l < m && l < P::N { l } else { 0 };
        let lanes = |f: &[f64]| -> [f64; 8] { std::array::from_fn(|l| f[at(l)]) };
        let (tx, ty, sx, sy) = (lanes(row.tx), lanes(row.ty), lanes(row.sx), lanes(row.sy));
        let solved = self.solve_lanes(
            P::load8(tx),
            P::load8(ty),
            P::load8(sx),
            P::load8(sy),
            corrections,
        );
        row.ux[i0..i0 + m].copy_from_slice(&solved[0][..m]);
        row.uy[i0..i0 + m].copy_from_slice(&solved[1][..m]);
        row.tau[i0..i0 + m].copy_from_slice(&solved[2][..m]);
    }

    /// After the lockstep groups: zeros where `skip`, the cells that did not settle solved
    /// alone, and `|u|`.
    #[inline(always)]
    fn finish_row(&self, row: &mut Row<'_>, skip: &[bool]) {
        let n = row.tx.len();
        let (ux, uy) = (&mut row.ux[..n], &mut row.uy[..n]);
        let (tau, speed, skip) = (&mut row.tau[..n], &mut row.speed[..n], &skip[..n]);
        // One loop of selects, which the compiler vectorises (`|u|` of a skipped cell is
        // `sqrt(0 + 0) = +0`); then the cells left unsettled.
        let mut alone = false;
        for i in 0..n {
            let off = |v: f64| if skip[i] { 0.0 } else { v };
            (ux[i], uy[i], tau[i]) = (off(ux[i]), off(uy[i]), off(tau[i]));
            speed[i] = norm(ux[i], uy[i]);
            alone |= ux[i].is_nan();
        }
        if alone {
            self.solve_unsettled(row, skip);
        }
    }

    /// The cells of the row that are not skipped and were left unsettled (`ux` NaN: not
    /// settled in lockstep, or not finite), each solved alone from the start, with `|u|`.
    #[inline(never)]
    fn solve_unsettled(&self, row: &mut Row<'_>, skip: &[bool]) {
        for (i, &skipped) in skip.iter().enumerate().take(row.tx.len()) {
            if !skipped && row.ux[i].is_nan() {
                self.solve_alone(row, i);
                row.speed[i] = norm(row.ux[i], row.uy[i]);
            }
        }
    }

    /// The grain velocity of cell `i` of the row by the one-cell solve, from the start.
    #[inline]
    fn solve_alone(&self, row: &mut Row<'_>, i: usize) {
        let (u, _, _) = self.solve_with_norms(row.tx[i], row.ty[i], row.sx[i], row.sy[i]);
        [row.ux[i], row.uy[i]] = u;
    }

    /// The balances of the lanes of `P` in lockstep, each group of [`LANES`] lanes as if
    /// alone: `[ux, uy, |τ|]` (in `[..P::N]`), with `ux = NaN` where the cell has not settled
    /// after `corrections` Newton corrections of the direction (0 where every lane is along x:
    /// those take the explicit solution whatever the corrections). A group stops after the
    /// first correction that leaves each of its lanes settled; in a register of two groups the
    /// one that stopped keeps its direction while the other goes on.
    #[inline(always)]
    fn solve_lanes<P: Pack>(
        &self,
        tx: P,
        ty: P,
        sx: P,
        sy: P,
        corrections: usize,
    ) -> [[f64; 8]; 3] {
        let n = P::N;
        let st = if corrections == 0 {
            let (st, squared) = self.start_along_x(tx, ty, sx, sy);
            let mut exact = true;
            for x in squared {
                exact &= x.lanes8()[..n].iter().all(|&x| exact_square_root(x));
            }
            if exact {
                st
            } else {
                self.start(tx, ty, sx, sy)
            }
        } else {
            self.start(tx, ty, sx, sy)
        };
        let mut delta = P::splat(0.0);
        let (u, along) = if corrections == 0 {
            (st.along, P::splat(1.0))
        } else {
            let k = P::splat(1.0) / norm(st.along[0], st.along[1]);
            let mut e = [st.along[0] * k, st.along[1] * k];
            let groups = n / LANES;
            let mut done = [false; 2];
            // 1 in the lanes of the groups still turning.
            let mut turning = P::splat(1.0);
            let zero = P::splat(0.0);
            for _ in 0..corrections {
                let (turned, d) = self.turn(e, st.v, st.big_g);
                if groups == 1 {
                    (e, delta) = (turned, d);
                } else {
                    e = [
                        turning.if_gt(zero, turned[0], e[0]),
                        turning.if_gt(zero, turned[1], e[1]),
                    ];
                    delta = turning.if_gt(zero, d, delta);
                }
                // Once every lane of a group has settled, it stops as the one-cell solve does.
                let d = delta.lanes8();
                for (g, done) in done.iter_mut().enumerate().take(groups) {
                    *done |= d[g * LANES..(g + 1) * LANES]
                        .iter()
                        .all(|d| d.abs() <= SETTLED);
                }
                if done[..groups].iter().all(|&d| d) {
                    break;
                }
                if groups > 1 {
                    turning = P::load8(TURNING[usize::from(done[0]) | usize::from(done[1]) << 1]);
                }
            }
            self.at_direction(e, st.v, st.big_g)
        };
        let (delta, along, pn) = (delta.lanes8(), along.lanes8(), st.pn.lanes8());
        let (ux, uy, tau) = (u[0].lanes8(), u[1].lanes8(), st.tau.lanes8());
        let (ax, ay) = (st.along[0].lanes8(), st.along[1].lanes8());
        let (ty, sy) = (ty.lanes8(), sy.lanes8());
        let mut out = [[0.0; 8]; 3];
        // Selects without branches (all conditions evaluated), so that they vectorise.
        for l in 0..n {
            let stopped = stops(pn[l], self.friction);
            let x_only = (ty[l] == 0.0) & (sy[l] == 0.0);
            let ok = (delta[l].abs() <= SETTLED) & admissible(along[l]);
            let pick = |x: f64, u: f64| {
                let solved = if ok { u } else { f64::NAN };
                if stopped {
                    0.0
                } else if x_only {
                    x
                } else {
                    solved
                }
            };
            (out[0][l], out[1][l], out[2][l]) = (pick(ax[l], ux[l]), pick(ay[l], uy[l]), tau[l]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::saltation::SaltationParams;
    use crate::saltation::grain::tests::{residual, sample};

    /// 4003 cells of the deterministic `sample` (a row with a remainder after chunks of four), every seventh made a
    /// special case: along x only, stopped grains, a non-finite slope, zero stress, or a slope
    /// beyond the angle of repose.
    fn mixed_cells() -> Vec<[f64; 4]> {
        let mut cells = sample(4003);
        for (k, c) in cells.iter_mut().enumerate().filter(|(k, _)| k % 7 == 0) {
            match k % 5 {
                0 => (c[1], c[3]) = (0.0, 0.0),
                1 => c[0] = 0.01,
                2 => c[2] = f64::NAN,
                3 => (c[0], c[1]) = (0.0, 0.0),
                _ => c[2] = 0.95,
            }
        }
        cells
    }

    /// A row of the cells `[tx, ty, sx, sy]`, its scratch in `buffer`.
    fn row_of<'a>(buffer: &'a mut Vec<f64>, cells: &[[f64; 4]]) -> Row<'a> {
        let n = cells.len();
        *buffer = vec![0.0; Row::LEN * n];
        let row = Row::new(buffer, n);
        for (i, c) in cells.iter().enumerate() {
            (row.tx[i], row.ty[i], row.sx[i], row.sy[i]) = (c[0], c[1], c[2], c[3]);
        }
        row
    }

    /// The lockstep row solve against the one-cell solve: the same solution to round-off,
    /// the explicit one-dimensional solution bit for bit, zeros where skipped or stopped, and
    /// rows of any length (chunks of four with a remainder).
    #[test]
    fn the_row_solve_is_the_one_cell_solve() {
        let b = GrainBalance::new(&SaltationParams::default());
        let cells = mixed_cells();
        let n = cells.len();
        let skip: Vec<bool> = (0..n).map(|i| i % 11 == 3).collect();
        let mut buffer = Vec::new();
        let mut row = row_of(&mut buffer, &cells);
        b.solve_row(&mut row, &skip);
        let (mut explicit, mut stopped) = (0, 0);
        for (i, c) in cells.iter().enumerate() {
            let got = ([row.ux[i], row.uy[i]], row.tau[i], row.speed[i]);
            if skip[i] {
                assert_eq!(got, ([0.0, 0.0], 0.0, 0.0));
                continue;
            }
            let (u, tau, speed) = b.solve_with_norms(c[0], c[1], c[2], c[3]);
            assert_eq!(got.1.to_bits(), tau.to_bits(), "{c:?}");
            if c[1] == 0.0 && c[3] == 0.0 || speed == 0.0 {
                assert_eq!(got.0.map(f64::to_bits), u.map(f64::to_bits), "{c:?}");
                assert_eq!(got.2.to_bits(), speed.to_bits(), "{c:?}");
                if speed == 0.0 {
                    stopped += 1;
                } else {
                    explicit += 1;
                }
                continue;
            }
            let veff = b.v_eff((tau / b.rho_air).sqrt());
            let d = norm(got.0[0] - u[0], got.0[1] - u[1]) / veff;
            assert!(d <= 1e-14, "{c:?}: {:?} vs {u:?} ({d:e})", got.0);
            assert_eq!(got.2, norm(got.0[0], got.0[1]));
            assert!(residual(&b, *c, got.0) <= 1e-13, "{c:?}");
        }
        assert!(
            explicit > 50 && stopped > 50,
            "{explicit} explicit, {stopped} stopped"
        );
    }

    /// On x86-64 the row solve runs in AVX registers ([`F4Avx`]) or, with AVX-512F, two groups
    /// to a register ([`F8Avx512`]): every output bit equals that of the SSE2 code ([`F4`]), on
    /// [`mixed_cells`] with skipped ones among them, and on a row whose groups of four lie
    /// along x and not in turn (so that a register's two groups take different starts, and
    /// are solved apart) with a remainder after the pairs of groups, and on gentle cells whose
    /// groups settle after different numbers of corrections.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx_row_solves_compute_the_bits_of_the_sse2_one() {
        let b = GrainBalance::new(&SaltationParams::default());
        let mut alternating = sample(8 * 61 + 6);
        for (k, c) in alternating.iter_mut().enumerate() {
            if (k / LANES) % 3 == 1 {
                (c[1], c[3]) = (0.0, 0.0);
            }
        }
        // Stresses near x and gentle slopes, as over dunes: most groups settle after two or
        // three corrections, so the two groups of a register often stop apart.
        let gentle: Vec<[f64; 4]> = sample(4003)
            .into_iter()
            .map(|[tx, ty, sx, sy]| [tx.abs() + 0.05, 0.1 * ty, 0.2 * sx, 0.1 * sy])
            .collect();
        for cells in [mixed_cells(), alternating, gentle] {
            let n = cells.len();
            let skip: Vec<bool> = (0..n).map(|i| i % 13 == 5).collect();
            let solved = |path: usize| {
                let mut buffer = Vec::new();
                let mut row = row_of(&mut buffer, &cells);
                match path {
                    // SAFETY: AVX is available (checked below before this path is taken).
                    1 => unsafe { b.solve_row_avx(&mut row, &skip) },
                    // SAFETY: AVX-512F is available (checked below before this path is taken).
                    2 => unsafe { b.solve_row_avx512(&mut row, &skip) },
                    _ => b.solve_row_in::<F4>(&mut row, &skip),
                }
                buffer.iter().map(|x| x.to_bits()).collect::<Vec<u64>>()
            };
            let sse2 = solved(0);
            let available = [
                std::arch::is_x86_feature_detected!("avx"),
                std::arch::is_x86_feature_detected!("avx512f"),
            ];
            for (path, name) in [(1, "AVX"), (2, "AVX-512F")] {
                if !available[path - 1] {
                    eprintln!("no {name} on this machine: not compared");
                    continue;
                }
                let other = solved(path);
                let differ = sse2.iter().zip(&other).filter(|(a, b)| a != b).count();
                assert_eq!(
                    differ,
                    0,
                    "{name}: {differ} of {} values differ",
                    sse2.len()
                );
            }
        }
    }

    /// 1001 cells of the deterministic `sample` along x (`ty = sy = 0`), every thirteenth a
    /// special case: stopped grains, a NaN slope, zero stress, a slope beyond the angle of
    /// repose, zeros of either sign along y and x, a stress against x, and a stress too small
    /// for [`exact_square_root`] (`1e-160`).
    fn along_x_cells() -> Vec<[f64; 4]> {
        let mut cells = sample(1001);
        for (k, c) in cells.iter_mut().enumerate() {
            (c[1], c[3]) = (0.0, 0.0);
            match k % 13 {
                1 => c[0] = 0.01,
                2 => c[2] = f64::NAN,
                3 => c[0] = 0.0,
                4 => c[2] = 0.95,
                5 => c[1] = -0.0,
                6 => c[3] = -0.0,
                7 => c[0] = 1e-160,
                8 => c[0] = -c[0].abs(),
                9 => (c[1], c[3]) = (-0.0, -0.0),
                10 => c[0] = -0.0,
                _ => {}
            }
        }
        cells
    }

    /// A row along x only (a profile) takes the explicit solution in lockstep, without
    /// corrections, from [`GrainBalance::start_along_x`]: the bits of the one-cell solve,
    /// stopped and non-finite cells, zeros of either sign along y, stresses against x and
    /// stresses too small for [`exact_square_root`] (those lanes take the full start) included.
    #[test]
    fn a_row_along_x_is_the_explicit_solution_bit_for_bit() {
        let b = GrainBalance::new(&SaltationParams::default());
        let cells = along_x_cells();
        let n = cells.len();
        let mut buffer = Vec::new();
        let mut row = row_of(&mut buffer, &cells);
        b.solve_row(&mut row, &vec![false; n]);
        let mut moving = 0;
        for (i, c) in cells.iter().enumerate() {
            let (u, tau, speed) = b.solve_with_norms(c[0], c[1], c[2], c[3]);
            let got = [row.ux[i], row.uy[i], row.tau[i], row.speed[i]];
            assert_eq!(
                got.map(f64::to_bits),
                [u[0], u[1], tau, speed].map(f64::to_bits),
                "{c:?}"
            );
            moving += usize::from(speed > 0.0);
        }
        assert!(moving > n / 2 && moving < n, "{moving} of {n} cells move");
    }

    /// A row along x with exact roots is solved in one loop ([`GrainBalance::along_x_row`]):
    /// on every path, every bit of the row equals that of the lockstep groups and their end,
    /// skipped and stopped cells, steep slopes and zeros of either sign included; a row with one
    /// cell off x, or one stress too small for [`exact_square_root`], is left to the groups.
    #[test]
    fn a_row_along_x_in_one_loop_is_the_lockstep_rows_bits() {
        let b = GrainBalance::new(&SaltationParams::default());
        // [`along_x_cells`] with exact roots: a steep downhill slope for the NaN, the least
        // stress whose square's root is exact for `1e-160`.
        let mut cells = along_x_cells();
        for c in &mut cells {
            if c[2].is_nan() {
                c[2] = -0.95;
            }
            if c[0] == 1e-160 {
                c[0] = f64::from_bits((1023 - 511) << 52);
            }
        }
        let n = cells.len();
        let skip: Vec<bool> = (0..n).map(|i| i % 17 == 4).collect();
        let bits = |buffer: &[f64]| buffer.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        let mut buffer = Vec::new();
        let mut row = row_of(&mut buffer, &cells);
        b.solve_fours::<F4>(&mut row, 0);
        b.finish_row(&mut row, &skip);
        let lockstep = bits(&buffer);
        type Path = unsafe fn(&GrainBalance, &mut Row<'_>, &[bool]);
        let mut paths: Vec<Path> = vec![|b, r, s| b.solve_row_in::<F4>(r, s)];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx") {
                paths.push(GrainBalance::solve_row_avx);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                paths.push(GrainBalance::solve_row_avx512);
            }
        }
        for path in paths {
            let mut buffer = Vec::new();
            let mut row = row_of(&mut buffer, &cells);
            // SAFETY: each path was listed only where its instructions are available.
            unsafe { path(&b, &mut row, &skip) };
            assert_eq!(bits(&buffer), lockstep);
        }
        let mut row = row_of(&mut buffer, &cells);
        assert!(b.along_x_row(&mut row, &skip), "the row is along x");
        for (k, off) in [(1, 1e-3), (0, 1e-160)] {
            let mut other = cells.clone();
            other[n / 2][k] = off;
            let mut row = row_of(&mut buffer, &other);
            assert!(!b.along_x_row(&mut row, &skip), "{off} in slot {k}");
        }
    }
}
