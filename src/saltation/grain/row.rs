//! The grain velocities of a row of cells, four cells in lockstep ([`GrainBalance::solve_row`]):
//! the balance of each as [`GrainBalance::solve_with_norms`] solves it, up to a few Newton
//! corrections of the direction for four cells at a time with no branch within them, the
//! unsettled ones alone.

use super::{GrainBalance, LANES, SETTLED, admissible, exact_square_root, norm, stops};
#[cfg(target_arch = "x86_64")]
use crate::saltation::lane::F4Avx;
use crate::saltation::lane::{F4, Quad};

/// ([`GrainBalance::solve_row`]).
const ROW_CORRECTIONS: usize = 3;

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
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: AVX is available (checked just above).
            unsafe { self.solve_row_avx(row, skip) };
            return;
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

    /// [`Self::solve_row`] with the lanes of `Q`.
    #[inline(always)]
    fn solve_row_in<Q: Quad>(&self, row: &mut Row<'_>, skip: &[bool]) {
        let n = row.tx.len();
        let mut i0 = 0;
        while i0 < n {
            let m = LANES.min(n - i0);
            // The lanes past the end repeat the first cell of the chunk.
            let at = |l: usize| i0 + if l < m { l } else { 0 };
            // Along x only (a profile, or a uniform-in-y stretch): the explicit solution, with
            // no corrections.
            let along_x = (0..m).all(|l| row.ty[i0 + l] == 0.0 && row.sy[i0 + l] == 0.0);
            let lanes = self.solve_lanes(
                Q::new(std::array::from_fn(|l| row.tx[at(l)])),
                Q::new(std::array::from_fn(|l| row.ty[at(l)])),
                Q::new(std::array::from_fn(|l| row.sx[at(l)])),
                Q::new(std::array::from_fn(|l| row.sy[at(l)])),
                if along_x { 0 } else { ROW_CORRECTIONS },
            );
            row.ux[i0..i0 + m].copy_from_slice(&lanes[0][..m]);
            row.uy[i0..i0 + m].copy_from_slice(&lanes[1][..m]);
            row.tau[i0..i0 + m].copy_from_slice(&lanes[2][..m]);
            i0 += LANES;
        }
        for (i, &skipped) in skip.iter().enumerate().take(n) {
            if skipped {
                (row.ux[i], row.uy[i], row.tau[i], row.speed[i]) = (0.0, 0.0, 0.0, 0.0);
                continue;
            }
            if row.ux[i].is_nan() {
                // Not settled in lockstep (or not finite): alone, from the start.
                let (u, _, _) = self.solve_with_norms(row.tx[i], row.ty[i], row.sx[i], row.sy[i]);
                [row.ux[i], row.uy[i]] = u;
            }
            row.speed[i] = norm(row.ux[i], row.uy[i]);
        }
    }

    /// [`LANES`] cells' balances in lockstep: `[ux, uy, |τ|]`, with `ux = NaN` where the cell
    /// has not settled after `corrections` Newton corrections of the direction (0 where every
    /// lane is along x: those take the explicit solution whatever the corrections).
    #[inline(always)]
    fn solve_lanes<Q: Quad>(
        &self,
        tx: Q,
        ty: Q,
        sx: Q,
        sy: Q,
        corrections: usize,
    ) -> [[f64; LANES]; 3] {
        let st = if corrections == 0 {
            let (st, squared) = self.start_along_x(tx, ty, sx, sy);
            if squared
                .iter()
                .all(|x| x.lanes().into_iter().all(exact_square_root))
            {
                st
            } else {
                self.start(tx, ty, sx, sy)
            }
        } else {
            self.start(tx, ty, sx, sy)
        };
        let mut delta = Q::splat(0.0);
        let (u, along) = if corrections == 0 {
            (st.along, Q::splat(1.0))
        } else {
            let k = Q::splat(1.0) / norm(st.along[0], st.along[1]);
            let mut e = [st.along[0] * k, st.along[1] * k];
            for _ in 0..corrections {
                (e, delta) = self.turn(e, st.v, st.big_g);
                // Once every lane has settled, it stops as the one-cell solve does.
                if delta.lanes().into_iter().all(|d| d.abs() <= SETTLED) {
                    break;
                }
            }
            self.at_direction(e, st.v, st.big_g)
        };
        let (delta, along, pn) = (delta.lanes(), along.lanes(), st.pn.lanes());
        let (ux, uy, tau) = (u[0].lanes(), u[1].lanes(), st.tau.lanes());
        let (ax, ay) = (st.along[0].lanes(), st.along[1].lanes());
        let (ty, sy) = (ty.lanes(), sy.lanes());
        let mut out = [[0.0; LANES]; 3];
        for l in 0..LANES {
            let ok = delta[l].abs() <= SETTLED && admissible(along[l]);
            let u = if stops(pn[l], self.friction) {
                [0.0, 0.0]
            } else if ty[l] == 0.0 && sy[l] == 0.0 {
                [ax[l], ay[l]]
            } else if ok {
                [ux[l], uy[l]]
            } else {
                [f64::NAN, f64::NAN]
            };
            (out[0][l], out[1][l], out[2][l]) = (u[0], u[1], tau[l]);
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

    /// On x86-64 with AVX the row solve runs in AVX registers ([`F4Avx`]): every output bit
    /// equals that of the SSE2 code ([`F4`]), on [`mixed_cells`] with skipped ones among them.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx_row_solve_computes_the_bits_of_the_sse2_one() {
        if !std::arch::is_x86_feature_detected!("avx") {
            eprintln!("no AVX on this machine: nothing to compare");
            return;
        }
        let b = GrainBalance::new(&SaltationParams::default());
        let cells = mixed_cells();
        let n = cells.len();
        let skip: Vec<bool> = (0..n).map(|i| i % 13 == 5).collect();
        let solved = |avx: bool| {
            let mut buffer = Vec::new();
            let mut row = row_of(&mut buffer, &cells);
            if avx {
                // SAFETY: AVX is available (checked above).
                unsafe { b.solve_row_avx(&mut row, &skip) };
            } else {
                b.solve_row_in::<F4>(&mut row, &skip);
            }
            buffer.iter().map(|x| x.to_bits()).collect::<Vec<u64>>()
        };
        let (sse2, avx) = (solved(false), solved(true));
        let differ = sse2.iter().zip(&avx).filter(|(a, b)| a != b).count();
        assert_eq!(differ, 0, "{differ} of {} values differ", sse2.len());
    }

    /// A row along x only (a profile) takes the explicit solution in lockstep, without
    /// corrections, from [`GrainBalance::start_along_x`]: the bits of the one-cell solve,
    /// stopped and non-finite cells, zeros of either sign along y, stresses against x and
    /// stresses too small for [`exact_square_root`] (those lanes take the full start) included.
    #[test]
    fn a_row_along_x_is_the_explicit_solution_bit_for_bit() {
        let b = GrainBalance::new(&SaltationParams::default());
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
}
