//! The slope measure `|∇h|` (the downhill gradient norm of the module docs), the neighbours it
//! takes, and the sweeps that find the over-steep cells and the largest slope.

use super::Bouchaud;
use crate::state::fold_lanes;

/// A grid spacing (or its square) as a divisor. Where `d` is a power of two its reciprocal is
/// exact, and `x · (1/d)` is the same correctly rounded number as `x / d`, bit for bit: the
/// topples then multiply (a fraction of the latency of a division, on the Newton's critical
/// path), else they divide. The common spacings (1 m, 2 m) are powers of two.
#[derive(Debug, Clone, Copy)]
pub(super) struct Divisor {
    /// The divisor.
    pub(super) d: f64,
    inv: f64,
}

impl Divisor {
    pub(super) fn new(d: f64) -> Self {
        Divisor { d, inv: 1.0 / d }
    }

    /// Whether `d` and `1/d` are normal powers of two (so that `x · inv` is `x / d`).
    pub(super) fn exact(self) -> bool {
        let power_of_two = |x: f64| x.is_normal() && x.to_bits() & ((1u64 << 52) - 1) == 0;
        power_of_two(self.d) && power_of_two(self.inv)
    }

    /// `x / d`, by the reciprocal if `EXACT` (only where [`Self::exact`]).
    #[inline(always)]
    pub(super) fn of<const EXACT: bool>(self, x: f64) -> f64 {
        if EXACT { x * self.inv } else { x / self.d }
    }
}

/// A bound `b` on the root `√q` of a square `q ≥ 0` (a squared slope), decided from `q`
/// alone where `q` is more than 10⁻⁹ (relative) from `b²`, else by the root: a correctly
/// rounded root is monotone, so the answers are those of comparing `√q` with `b`, bit for
/// bit, whatever `b` (NaN takes the root).
#[derive(Debug, Clone, Copy)]
pub(super) struct RootBound {
    b: f64,
    /// Squares below `lo` have roots below `b`, squares above `hi` roots above it.
    lo: f64,
    hi: f64,
}

impl RootBound {
    pub(super) fn new(b: f64) -> Self {
        let (lo, hi) = if b > 0.0 {
            ((b * (1.0 - 1e-9)).powi(2), (b * (1.0 + 1e-9)).powi(2))
        } else if b == 0.0 {
            // Only the root of 0 is not above 0.
            (0.0, 0.0)
        } else {
            // Every root is above a negative bound.
            (-1.0, -1.0)
        };
        RootBound { b, lo, hi }
    }

    /// `√q < b`.
    #[inline(always)]
    pub(super) fn below(self, q: f64) -> bool {
        if q < self.lo {
            true
        } else if q > self.hi {
            false
        } else {
            q.sqrt() < self.b
        }
    }

    /// `√q > b`.
    #[inline(always)]
    pub(super) fn above(self, q: f64) -> bool {
        if q > self.hi {
            true
        } else if q < self.lo {
            false
        } else {
            q.sqrt() > self.b
        }
    }
}

/// The larger of two values neither of which is NaN: `b` if it is above `a`, else `a`.
#[inline(always)]
fn larger(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// Flat indices per block of [`Bouchaud`]'s record of the largest slope.
pub(super) const BLOCK: usize = 16;

/// Cells per chunk of a row in the sweeps.
pub(super) const CHUNK: usize = 64;

/// A neighbour slot: `None` is the cell itself (an open edge's ghost, or a periodic axis of one
/// cell), whose drop is always zero.
pub(super) type Nbr = Option<usize>;

impl Bouchaud {
    /// The four neighbours `[W, E, S, N]` of flat index `k`.
    #[inline]
    pub(super) fn neighbours(&self, k: usize) -> [Nbr; 4] {
        if self.grid.ny() == 1 {
            self.neighbours_of::<true>(k)
        } else {
            self.neighbours_of::<false>(k)
        }
    }

    /// [`Self::neighbours`] of flat index `k`; `PROFILE` only where the grid has one row
    /// (`ny = 1`). Then `k` is the column, and the S and N slots are empty on either kind of y
    /// axis: the rounds, made generic in `PROFILE`, are compiled once for profiles without
    /// their y work, to the same numbers (each y term is a zero added or a slot skipped).
    #[inline(always)]
    pub(super) fn neighbours_of<const PROFILE: bool>(&self, k: usize) -> [Nbr; 4] {
        if PROFILE {
            let [w, e, _, _] = self.neighbours_at(k, 0, k);
            [w, e, None, None]
        } else {
            let nx = self.grid.nx();
            self.neighbours_at(k, k / nx, k % nx)
        }
    }

    /// The four neighbours `[W, E, S, N]` of flat index `k = j · nx + i`.
    #[inline]
    fn neighbours_at(&self, k: usize, j: usize, i: usize) -> [Nbr; 4] {
        let (nx, ny) = (self.grid.nx(), self.grid.ny());
        let px = self.grid.x_boundary().is_periodic();
        let py = self.grid.y_boundary().is_periodic();
        let w = if i > 0 {
            Some(k - 1)
        } else if px && nx > 1 {
            Some(k + nx - 1)
        } else {
            None
        };
        let e = if i + 1 < nx {
            Some(k + 1)
        } else if px && nx > 1 {
            Some(k + 1 - nx)
        } else {
            None
        };
        let s = if j > 0 {
            Some(k - nx)
        } else if py && ny > 1 {
            Some(k + (ny - 1) * nx)
        } else {
            None
        };
        let n = if j + 1 < ny {
            Some(k + nx)
        } else if py && ny > 1 {
            Some(k - (ny - 1) * nx)
        } else {
            None
        };
        [w, e, s, n]
    }

    /// `|∇h|` at flat index `k` (`PROFILE` as in [`Self::neighbours_of`]).
    #[inline]
    pub(super) fn slope<const PROFILE: bool>(&self, h: &[f64], k: usize) -> f64 {
        self.slope_nb(h, k, self.neighbours_of::<PROFILE>(k))
    }

    /// `|∇h|` at flat index `k` with neighbours `n`.
    #[inline]
    fn slope_nb(&self, h: &[f64], k: usize, n: [Nbr; 4]) -> f64 {
        self.slope_sq_nb(h, k, n).sqrt()
    }

    /// `|∇h|²` at flat index `k` (the square that [`Self::slope`] takes the root of).
    #[inline]
    fn slope_sq(&self, h: &[f64], k: usize) -> f64 {
        self.slope_sq_nb(h, k, self.neighbours(k))
    }

    /// Whether `|∇h|` at flat index `k` exceeds the threshold `tan θ + tolerance`, from its
    /// square ([`RootBound::above`]; `PROFILE` as in [`Self::neighbours_of`]).
    #[inline]
    pub(super) fn over_steep<const PROFILE: bool>(&self, h: &[f64], k: usize) -> bool {
        self.rule
            .steep
            .above(self.slope_sq_nb(h, k, self.neighbours_of::<PROFILE>(k)))
    }

    /// `|∇h|²` at flat index `k` with neighbours `n`.
    #[inline]
    fn slope_sq_nb(&self, h: &[f64], k: usize, n: [Nbr; 4]) -> f64 {
        let c = h[k];
        let low = |a: Nbr, b: Nbr| {
            let ha = a.map_or(c, |m| h[m]);
            let hb = b.map_or(c, |m| h[m]);
            (c - ha.min(hb)).max(0.0)
        };
        let ax = low(n[0], n[1]) / self.grid.dx();
        let ay = low(n[2], n[3]) / self.grid.dy();
        ax * ax + ay * ay
    }

    /// Lists `k` (a sand cell) for the next round if it is `steep`.
    #[inline]
    pub(super) fn list_steep(&mut self, k: usize, steep: bool) {
        if steep && !self.listed[k] {
            self.listed[k] = true;
            self.next.push(k);
        }
    }

    /// The largest `|∇h|` over the sand cells of the whole grid, listing every over-steep one.
    /// With `record`, also the largest slope of each block, into `block_max`. Row by row: the
    /// squared slopes `(Dx/dx)² + (Dy/dy)²` of a row's inner cells from the row and its two
    /// neighbour rows (the same arithmetic as [`Self::slope`] before its square root; an open
    /// edge's ghost row is the row itself), then the sand cells among them, by chunks of
    /// [`CHUNK`] cells: a chunk without sand is skipped.
    ///
    /// A cell is listed if its slope is above `steep`'s bound (the relaxation passes
    /// [`Rule::steep`](super::topple::Rule::steep), the threshold). The square root is taken
    /// only where it decides something: a correctly rounded `√` is monotone, so the largest
    /// slope of a block (or of the grid) is the root of the largest square, bit for bit, and
    /// [`RootBound::above`] compares squares unless a square is within 10⁻⁹ of the bound's. The
    /// listing and the slopes are those of [`Self::slope`] cell by cell.
    pub(super) fn sweep(&mut self, h: &[f64], g: &[f64], steep: RootBound, record: bool) -> f64 {
        match (self.rule.exact, self.grid.ny() == 1) {
            (true, true) => self.sweep_impl::<true, true>(h, g, steep, record),
            (true, false) => self.sweep_impl::<true, false>(h, g, steep, record),
            (false, true) => self.sweep_impl::<false, true>(h, g, steep, record),
            (false, false) => self.sweep_impl::<false, false>(h, g, steep, record),
        }
    }

    /// [`Self::sweep`]; `PROFILE` as in [`Self::neighbours_of`] (a row's y drops are zero).
    fn sweep_impl<const EXACT: bool, const PROFILE: bool>(
        &mut self,
        h: &[f64],
        g: &[f64],
        steep: RootBound,
        record: bool,
    ) -> f64 {
        let (nx, ny) = (self.grid.nx(), self.grid.ny());
        let (per_dx, per_dy) = (self.rule.dx, self.rule.dy);
        if record {
            self.block_max.fill(0.0);
        }
        let mut row_sq = std::mem::take(&mut self.row_sq);
        let mut max_sq = 0.0f64;
        for j in 0..ny {
            let base = j * nx;
            // The S and N neighbours of the row's first cell start their rows (or are ghosts).
            let nb = self.neighbours_at(base, j, 0);
            let (s_base, n_base) = (nb[2].unwrap_or(base), nb[3].unwrap_or(base));
            let (row, grow) = (&h[base..base + nx], &g[base..base + nx]);
            let south = &h[s_base..s_base + nx];
            let north = &h[n_base..n_base + nx];
            // By chunks of a row; a chunk without sand has nothing to examine (a bare floor).
            for c0 in (0..nx).step_by(CHUNK) {
                let c1 = (c0 + CHUNK).min(nx);
                let sand = |i: usize| row[i] > grow[i];
                if !(c0..c1).fold(false, |any, i| any | sand(i)) {
                    continue;
                }
                if nx >= 3 {
                    for i in c0.max(1)..c1.min(nx - 1) {
                        let c = row[i];
                        let ax = per_dx.of::<EXACT>((c - row[i - 1].min(row[i + 1])).max(0.0));
                        // On a profile the row is its own ghost row: the y drop is zero, and
                        // `ax² + 0` is `ax²`.
                        row_sq[i] = if PROFILE {
                            ax * ax
                        } else {
                            let ay = per_dy.of::<EXACT>((c - south[i].min(north[i])).max(0.0));
                            ax * ax + ay * ay
                        };
                    }
                    if c0 == 0 {
                        row_sq[0] = self.slope_sq(h, base);
                    }
                    if c1 == nx {
                        row_sq[nx - 1] = self.slope_sq(h, base + nx - 1);
                    }
                } else {
                    for (i, q) in row_sq[c0..c1].iter_mut().enumerate() {
                        *q = self.slope_sq(h, base + c0 + i);
                    }
                }
                // Bare cells count as 0 (their slope is not measured); every value is finite
                // (validated) and ≥ +0, so plain comparisons take the maxima, in lanes
                // (`fold_lanes`: the largest of a set does not depend on the order).
                for (i, q) in row_sq.iter_mut().enumerate().take(c1).skip(c0) {
                    *q = if sand(i) { *q } else { 0.0 };
                }
                let chunk_max = fold_lanes::<8>(&row_sq[c0..c1], 0.0, larger);
                max_sq = larger(max_sq, chunk_max);
                if record {
                    let mut k = base + c0;
                    while k < base + c1 {
                        let end = ((k / BLOCK + 1) * BLOCK).min(base + c1);
                        let m = fold_lanes::<8>(&row_sq[k - base..end - base], 0.0, larger);
                        let b = &mut self.block_max[k / BLOCK];
                        *b = larger(*b, m);
                        k = end;
                    }
                }
                // (No square at or below `steep.lo` has a root above the bound.)
                if chunk_max > steep.lo {
                    for (i, &q) in row_sq.iter().enumerate().take(c1).skip(c0) {
                        self.list_steep(base + i, steep.above(q));
                    }
                }
            }
        }
        self.row_sq = row_sq;
        if record {
            self.block_max.iter_mut().for_each(|b| *b = b.sqrt());
        }
        max_sq.sqrt()
    }

    /// The largest `|∇h|` over the sand cells after the rounds, listing every over-steep one,
    /// from the blocks that hold a cell changed in this call or a neighbour of one (the only
    /// cells whose slope can differ from that of the detection sweep) and the detection
    /// sweep's record of the other blocks: the same number as a sweep over the whole grid.
    pub(super) fn final_max_slope<const PROFILE: bool>(&mut self, h: &[f64], g: &[f64]) -> f64 {
        let threshold = self.rule.threshold;
        for idx in 0..self.changed.len() {
            let k = self.changed[idx];
            let nb = self.neighbours_of::<PROFILE>(k);
            for m in [Some(k), nb[0], nb[1], nb[2], nb[3]].into_iter().flatten() {
                let b = m / BLOCK;
                if !self.dirty[b] {
                    self.dirty[b] = true;
                    self.dirty_blocks.push(b);
                }
            }
        }
        let mut max_slope = 0.0f64;
        for (b, &m) in self.block_max.iter().enumerate() {
            if !self.dirty[b] {
                max_slope = max_slope.max(m);
            }
        }
        for idx in 0..self.dirty_blocks.len() {
            let b = self.dirty_blocks[idx];
            self.dirty[b] = false;
            for k in b * BLOCK..((b + 1) * BLOCK).min(h.len()) {
                if h[k] > g[k] {
                    let s = self.slope::<PROFILE>(h, k);
                    max_slope = max_slope.max(s);
                    self.list_steep(k, s > threshold);
                }
            }
        }
        self.dirty_blocks.clear();
        max_slope
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::avalanche::AvalancheParams;
    use crate::surface::BoundaryKind::{Open, Periodic};
    use crate::surface::Grid;

    /// A root bound gives the answers of the root's comparisons for squares near the bound's
    /// square (to the last ulps on both sides), far from it, at 0, ∞ and NaN, and for bounds
    /// of 0 and below.
    #[test]
    fn root_bounds_are_the_roots_comparisons() {
        for b in [0.6745 - 1e-3, 0.6745 + 1e-2, 0.2774, 1e-150, 0.0, -0.3] {
            let r = RootBound::new(b);
            let mut qs = vec![
                0.0,
                -0.0,
                f64::INFINITY,
                f64::NAN,
                1e-300,
                1e300,
                f64::MIN_POSITIVE,
            ];
            if b > 0.0 {
                let sq = b * b;
                let mut q = f64::from_bits(sq.to_bits().saturating_sub(64));
                for _ in 0..128 {
                    qs.push(q);
                    q = f64::from_bits(q.to_bits() + 1);
                }
                qs.extend((0..2000).map(|k| sq * (0.5 + f64::from(k) / 1000.0)));
            }
            for q in qs {
                assert_eq!(r.below(q), q.sqrt() < b, "below: q {q:e}, bound {b:e}");
                assert_eq!(r.above(q), q.sqrt() > b, "above: q {q:e}, bound {b:e}");
            }
        }
    }

    #[test]
    fn neighbours_wrap_on_periodic_axes_and_stop_at_open_ones() {
        let g = Grid::new(3, 2, 1.0, 1.0, Periodic, Open).unwrap();
        let b = Bouchaud::new(&g, AvalancheParams::default()).unwrap();
        // Cell (0, 0): W wraps to (0, 2); S is an open-edge ghost; N is (1, 0).
        assert_eq!(b.neighbours(0), [Some(2), Some(1), None, Some(3)]);
        // Cell (1, 2): E wraps to (1, 0); N is a ghost.
        assert_eq!(b.neighbours(5), [Some(4), Some(3), Some(2), None]);
        // A periodic axis of one cell has no neighbour but the cell itself.
        let g = Grid::profile(1, 1.0, Periodic).unwrap();
        let b = Bouchaud::new(&g, AvalancheParams::default()).unwrap();
        assert_eq!(b.neighbours(0), [None; 4]);
    }

    /// The final largest slope, taken from the blocks around the changed cells and the
    /// detection sweep's record of the others, is the number a sweep over the whole grid gives:
    /// bit-equal to the largest `slope` over the sand cells, on oblique slip faces (periodic and
    /// open axes, blocks across row ends: nx = 37) given a thin layer at their brinks, and on a
    /// surface already stable (nothing moves, the detection sweep's number).
    #[test]
    fn the_final_largest_slope_is_that_of_a_full_sweep() {
        let t = AvalancheParams::default()
            .repose_angle_deg
            .to_radians()
            .tan();
        for (bx, by) in [(Periodic, Periodic), (Open, Open), (Open, Periodic)] {
            let grid = Grid::new(37, 9, 1.0, 1.5, bx, by).unwrap();
            let (nx, ny) = (grid.nx(), grid.ny());
            let mut b = Bouchaud::new(&grid, AvalancheParams::default()).unwrap();
            let g = vec![0.0; nx * ny];
            // A stoss slope up to a brink that sways with y, a 34° face below it, a layer on top.
            let mut h: Vec<f64> = (0..nx * ny)
                .map(|k| {
                    let (j, i) = ((k / nx) as f64, (k % nx) as f64);
                    let brink = 20.0 + 3.0 * (0.7 * j).sin();
                    let z = if i <= brink {
                        0.15 * i
                    } else {
                        0.15 * brink - t * (i - brink)
                    };
                    let layer = if i <= brink && i > brink - 3.0 {
                        0.05
                    } else {
                        0.0
                    };
                    0.5 + z.max(0.0) + layer
                })
                .collect();
            let full = |b: &Bouchaud, h: &[f64]| {
                (0..h.len())
                    .filter(|&k| h[k] > g[k])
                    .fold(0.0f64, |m, k| m.max(b.slope::<false>(h, k)))
            };
            let info = b.relax_slices(&mut h, &g).unwrap();
            assert!(info.topples > 0, "{bx:?} {by:?}");
            assert_eq!(info.max_slope.to_bits(), full(&b, &h).to_bits());
            let again = b.relax_slices(&mut h, &g).unwrap();
            assert_eq!(again.topples, 0);
            assert_eq!(again.max_slope.to_bits(), full(&b, &h).to_bits());
        }
    }

    /// The detection sweep gives, bit for bit, what the per-cell slope gives: the largest
    /// slope over the sand cells, the largest of each block, and the list of the sand cells
    /// steeper than the threshold, in layout order — on grids whose spacings take the exact
    /// reciprocals and on others, on every kind of axis, with bare cells, and at thresholds
    /// equal to a cell's slope and one unit in the last place below it (the sweep compares
    /// squares and takes roots only near the threshold).
    #[test]
    fn the_sweep_gives_the_slopes_of_the_cells() {
        let mut random = crate::saltation::uniform(0x2545_f491_4f6c_dd1d);
        let t = AvalancheParams::default()
            .repose_angle_deg
            .to_radians()
            .tan();
        let spacings = [(1.0, 1.0), (2.0, 2.0), (1.0, 1.5), (0.7, 0.3)];
        let axes = [(Periodic, Periodic), (Open, Open), (Periodic, Open)];
        for (nx, ny) in [(150usize, 7usize), (2, 5), (70, 1)] {
            for (dx, dy) in spacings {
                for (bx, by) in axes {
                    let grid = Grid::new(nx, ny, dx, dy, bx, by).unwrap();
                    let mut b = Bouchaud::new(&grid, AvalancheParams::default()).unwrap();
                    let n = nx * ny;
                    // A face near the angle with noise; about one cell in eight bare.
                    let h: Vec<f64> = (0..n)
                        .map(|k| {
                            let (j, i) = ((k / nx) as f64, (k % nx) as f64);
                            20.0 - t * dx * i * (0.9 + 0.2 * random())
                                + 0.1 * dy * j
                                + 0.05 * random()
                        })
                        .collect();
                    let g: Vec<f64> = h
                        .iter()
                        .map(|&v| if random() < 0.125 { v } else { v - 5.0 })
                        .collect();
                    let sand: Vec<usize> = (0..n).filter(|&k| h[k] > g[k]).collect();
                    let slopes: Vec<f64> = (0..n).map(|k| b.slope::<false>(&h, k)).collect();
                    // A sand cell with a positive slope (a threshold one unit in the last
                    // place below it is then a positive number too).
                    let steep_enough: Vec<usize> =
                        sand.iter().copied().filter(|&k| slopes[k] > 0.0).collect();
                    let pick = steep_enough[steep_enough.len() / 2];
                    let at = slopes[pick];
                    let below = f64::from_bits(at.to_bits() - 1);
                    for threshold in [t, at, below] {
                        let largest = b.sweep(&h, &g, RootBound::new(threshold), true);
                        let expected = sand.iter().fold(0.0f64, |m, &k| m.max(slopes[k]));
                        assert_eq!(largest.to_bits(), expected.to_bits());
                        let steep: Vec<usize> = sand
                            .iter()
                            .copied()
                            .filter(|&k| slopes[k] > threshold)
                            .collect();
                        assert_eq!(b.next, steep, "{nx}x{ny} {dx} {dy} {bx:?} {by:?}");
                        if threshold == at {
                            assert!(!steep.contains(&pick));
                        }
                        if threshold == below {
                            assert!(steep.contains(&pick));
                        }
                        for (blk, &m) in b.block_max.iter().enumerate() {
                            let cells = blk * BLOCK..((blk + 1) * BLOCK).min(n);
                            let want = cells
                                .filter(|&k| h[k] > g[k])
                                .fold(0.0f64, |m, k| m.max(slopes[k]));
                            assert_eq!(m.to_bits(), want.to_bits(), "block {blk}");
                        }
                        for &k in &b.next {
                            b.listed[k] = false;
                        }
                        b.next.clear();
                    }
                }
            }
        }
    }

    /// Dividing by a power of two is multiplying by its reciprocal, bit for bit (both are the
    /// correctly rounded x·2⁻ᵏ, also where the result is subnormal), and only powers of two
    /// take that path.
    #[test]
    fn exact_reciprocals_give_the_bits_of_the_division() {
        for d in [1.0, 2.0, 0.5, 4.0, 0.25, 1024.0] {
            let p = Divisor::new(d);
            assert!(p.exact(), "{d}");
            let mut x = 0.123_456_789_f64;
            for _ in 0..10_000 {
                // A spread of magnitudes and signs, down to subnormal quotients.
                x = (x * 1.618_033_988_749_895 + 0.1).fract();
                for v in [x, -x * 1e300, x * 1e-305, 1.0 / (x + 1e-3), 5e-324] {
                    assert_eq!(p.of::<true>(v).to_bits(), (v / d).to_bits(), "{v} / {d}");
                }
            }
        }
        for d in [1.5, 0.1, 3.0, 0.3, f64::MIN_POSITIVE / 4.0, f64::MAX] {
            assert!(!Divisor::new(d).exact(), "{d}");
        }
    }
}
