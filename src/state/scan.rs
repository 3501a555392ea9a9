//! Passes over contiguous values: whether all are finite and the sums of the sand-volume
//! audit, which the chain's checks make after every component, two extremes, the largest
//! magnitude of a flux field (the surface update, the deposit condition) and the lowest point
//! of a bubble's slice, and the finite differences of a row (the saltation's slopes, a bubble
//! slice's downwind slopes). Each is a loop without an early exit (the folds over independent
//! lanes), which the compiler vectorises, compiled for AVX2 and AVX-512F too and chosen at run
//! time ([`dispatched`]).

use crate::dispatch::dispatched;

/// Lanes of the loops of this module: enough to keep the widest adders busy. None of the
/// answers depends on the lanes but [`volume_sums`]', whose lanes are [`SUM_LANES`] on
/// every path.
const LANES: usize = 32;

dispatched!(
    /// Whether every value of `s` is finite. It sums `v − v` in independent lanes: a sum stays
    /// exactly 0 while every value is finite and becomes NaN at the first that is not (`∞ − ∞`
    /// and `NaN − NaN` are NaN, and NaN absorbs every later addition). The answer does not
    /// depend on the lanes.
    pub(crate) fn all_finite_slice, finite_avx512, finite_avx2 (s: &[f64]) -> bool
        => finite_kernel
);

/// [`all_finite_slice`]'s loop.
#[inline(always)]
fn finite_kernel(s: &[f64]) -> bool {
    finite_lanes::<LANES>(s)
}

/// [`all_finite_slice`] in `N` lanes.
#[inline(always)]
#[allow(clippy::eq_op)]
fn finite_lanes<const N: usize>(s: &[f64]) -> bool {
    let mut acc = [0.0f64; N];
    let chunks = s.chunks_exact(N);
    let tail = chunks.remainder();
    for c in chunks {
        for k in 0..N {
            acc[k] += c[k] - c[k];
        }
    }
    for (k, &v) in tail.iter().enumerate() {
        acc[k] += v - v;
    }
    acc.iter().all(|&x| x == 0.0)
}

dispatched!(
    /// `out[i] = (ahead[i] − behind[i]) / d` for the cells of `out` (the inputs at least as
    /// long): the differences of a row. Each value is the one division of one cell, on every
    /// path.
    pub(crate) fn differences, differences_avx512, differences_avx2
        (out: &mut [f64], ahead: &[f64], behind: &[f64], d: f64) => difference_kernel
);

/// [`differences`]' loop.
#[inline(always)]
fn difference_kernel(out: &mut [f64], ahead: &[f64], behind: &[f64], d: f64) {
    for ((o, &a), &b) in out.iter_mut().zip(ahead).zip(behind) {
        *o = (a - b) / d;
    }
}

dispatched!(
    /// The largest `|v|` of `s`, ignoring NaN as `f64::max` does (0 for an empty slice or one
    /// of NaN alone): the value of the fold in order, since the largest of a set does not
    /// depend on the order it is taken in ([`fold_lanes`]).
    pub(crate) fn largest_magnitude, largest_avx512, largest_avx2 (s: &[f64]) -> f64
        => largest_kernel
);

/// [`largest_magnitude`]'s loop.
#[inline(always)]
fn largest_kernel(s: &[f64]) -> f64 {
    fold_lanes::<LANES>(s, 0.0, magnitude)
}

dispatched!(
    /// The lowest value of `s`, ignoring NaN as `f64::min` does (∞ for an empty slice or one of
    /// NaN alone): the value of the fold in order ([`fold_lanes`]), up to the sign of a zero.
    pub(crate) fn lowest_value, lowest_avx512, lowest_avx2 (s: &[f64]) -> f64 => lowest_kernel
);

/// [`lowest_value`]'s loop.
#[inline(always)]
fn lowest_kernel(s: &[f64]) -> f64 {
    fold_lanes::<LANES>(s, f64::INFINITY, f64::min)
}

/// The step of [`largest_magnitude`]'s fold.
#[inline(always)]
fn magnitude(m: f64, v: f64) -> f64 {
    m.max(v.abs())
}

/// The fold of `s` by `f` from `init` in `N` independent lanes (lane `k` takes the values `k,
/// k + N, …`), then the lanes in order: for an `f` whose result does not depend on the order
/// of the values (a largest or lowest value), the fold in order, without its chain of
/// dependent steps.
#[inline(always)]
pub(crate) fn fold_lanes<const N: usize>(s: &[f64], init: f64, f: impl Fn(f64, f64) -> f64) -> f64 {
    let mut acc = [init; N];
    let chunks = s.chunks_exact(N);
    let tail = chunks.remainder();
    for c in chunks {
        for k in 0..N {
            acc[k] = f(acc[k], c[k]);
        }
    }
    for (k, &v) in tail.iter().enumerate() {
        acc[k] = f(acc[k], v);
    }
    acc.iter().fold(init, |m, &a| f(m, a))
}

/// Lanes of [`volume_sums`]: the same on every instruction set, so that its sums are the same
/// numbers on every machine.
const SUM_LANES: usize = 16;

dispatched!(
    /// `(Σ(h − g), Σ(|h| + |g|), whether some h < g)` over the pairs of `h` and `g` (the
    /// shorter length), summed in [`SUM_LANES`] lanes (lane `k` takes the pairs `k, k + 16, …`
    /// in order), then the lanes in order.
    pub(crate) fn volume_sums, sums_avx512, sums_avx2 (h: &[f64], g: &[f64]) -> (f64, f64, bool)
        => sums_lanes
);

/// [`volume_sums`]' loop.
#[inline(always)]
fn sums_lanes(h: &[f64], g: &[f64]) -> (f64, f64, bool) {
    const N: usize = SUM_LANES;
    let n = h.len().min(g.len());
    let (h, g) = (&h[..n], &g[..n]);
    let (mut sum, mut abs, mut below) = ([0.0; N], [0.0; N], false);
    let (hc, gc) = (h.chunks_exact(N), g.chunks_exact(N));
    let (hr, gr) = (hc.remainder(), gc.remainder());
    for (h, g) in hc.zip(gc) {
        for k in 0..N {
            sum[k] += h[k] - g[k];
            abs[k] += h[k].abs() + g[k].abs();
            below |= h[k] < g[k];
        }
    }
    for (k, (&h, &g)) in hr.iter().zip(gr).enumerate() {
        sum[k] += h - g;
        abs[k] += h.abs() + g.abs();
        below |= h < g;
    }
    (sum.iter().sum(), abs.iter().sum(), below)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A non-finite value anywhere (in the lanes' body or the tail, at every length up to past
    /// two rounds of the widest lanes) is found by every path; finite values pass.
    #[test]
    fn every_path_finds_a_non_finite_value_anywhere() {
        let paths: [fn(&[f64]) -> bool; 3] = [finite_lanes::<8>, finite_kernel, all_finite_slice];
        for n in 0..80 {
            let v: Vec<f64> = (0..n).map(|i| (i as f64 - 30.0) * 1e300).collect();
            for f in paths {
                assert!(f(&v), "finite, n {n}");
            }
            for at in 0..n {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut w = v.clone();
                    w[at] = bad;
                    for f in paths {
                        assert!(!f(&w), "n {n}, {bad} at {at}");
                    }
                }
            }
        }
    }

    /// The dispatched sums are the portable loop's, bit for bit, and agree with a plain sum to
    /// round-off; `below` is found at every position.
    #[test]
    fn the_sums_are_the_same_numbers_on_every_path() {
        for n in [0, 1, 15, 16, 17, 100, 1000, 4099] {
            let h: Vec<f64> = (0..n).map(|i| 1.5 + (i as f64 * 0.37).sin()).collect();
            let g: Vec<f64> = (0..n).map(|i| 0.2 * (i as f64 * 0.11).cos()).collect();
            let (s, a, b) = volume_sums(&h, &g);
            let (s0, a0, b0) = sums_lanes(&h, &g);
            assert_eq!(
                (s.to_bits(), a.to_bits(), b),
                (s0.to_bits(), a0.to_bits(), b0)
            );
            assert!(!b);
            let plain: f64 = h.iter().zip(&g).map(|(h, g)| h - g).sum();
            let plain_abs: f64 = h.iter().zip(&g).map(|(h, g)| h.abs() + g.abs()).sum();
            assert!((s - plain).abs() <= 1e-12 * plain_abs.max(1.0), "n {n}");
            assert!((a - plain_abs).abs() <= 1e-12 * plain_abs.max(1.0), "n {n}");
            for at in 0..n.min(40) {
                let mut low = h.clone();
                low[at] = g[at] - 1e-3;
                assert!(volume_sums(&low, &g).2, "n {n}, below at {at}");
            }
        }
    }

    /// The largest magnitude and the lowest value are those of a fold in order on every path
    /// and at every length past two rounds of the widest lanes (the magnitude bit for bit, the
    /// lowest value up to the sign of a zero): with the extreme anywhere, of either sign, with
    /// NaN (ignored), with ±∞ and with signed zeros.
    #[test]
    fn the_extremes_are_those_of_a_fold_in_order() {
        let largest = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let lowest = |v: &[f64]| v.iter().fold(f64::INFINITY, |m, &x| m.min(x));
        let paths: [fn(&[f64]) -> f64; 4] = [
            |v| fold_lanes::<8>(v, 0.0, magnitude),
            |v| fold_lanes::<3>(v, 0.0, magnitude),
            largest_kernel,
            largest_magnitude,
        ];
        let low_paths: [fn(&[f64]) -> f64; 4] = [
            |v| fold_lanes::<8>(v, f64::INFINITY, f64::min),
            |v| fold_lanes::<3>(v, f64::INFINITY, f64::min),
            lowest_kernel,
            lowest_value,
        ];
        // A zero's sign aside (`f64::min` may give either of ±0).
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a == 0.0 && b == 0.0);
        let check = |v: &[f64], what: &str| {
            for f in paths {
                assert_eq!(f(v).to_bits(), largest(v).to_bits(), "{what}: {v:?}");
            }
            for f in low_paths {
                assert!(same(f(v), lowest(v)), "{what}: {v:?}");
            }
        };
        for n in 0..80 {
            let v: Vec<f64> = (0..n).map(|i| (i as f64 * 0.73).sin() * 1e-3).collect();
            check(&v, "plain");
            for at in 0..n {
                for special in [-5.0, 5.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0] {
                    let mut w = v.clone();
                    w[at] = special;
                    check(&w, "special");
                }
            }
            check(&vec![f64::NAN; n], "NaN alone");
            check(&vec![-0.0; n], "negative zeros");
        }
    }

    /// Every path of the differences gives each cell's own division, at every length past
    /// two rounds of the widest registers, with signed zeros, infinities and NaN.
    #[test]
    fn the_differences_are_each_cells_division_on_every_path() {
        type Path = unsafe fn(&mut [f64], &[f64], &[f64], f64);
        let mut paths: Vec<Path> = vec![differences, |o, a, b, d| difference_kernel(o, a, b, d)];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                paths.push(differences_avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                paths.push(differences_avx512);
            }
        }
        let special = [
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            1e-300,
        ];
        for n in 0..40 {
            let a: Vec<f64> = (0..n + 1).map(|i| (i as f64 * 0.61).sin()).collect();
            let mut b: Vec<f64> = (0..n + 2).map(|i| (i as f64 * 0.29).cos()).collect();
            for (i, v) in b.iter_mut().enumerate().step_by(5) {
                *v = special[i % special.len()];
            }
            for d in [0.7, 2.0, -0.0] {
                let want: Vec<u64> = (0..n).map(|i| ((a[i] - b[i]) / d).to_bits()).collect();
                for &path in &paths {
                    let mut out = vec![9.0; n];
                    // SAFETY: each path was listed only where its instructions are available.
                    unsafe { path(&mut out, &a, &b, d) };
                    let got: Vec<u64> = out.iter().map(|x| x.to_bits()).collect();
                    assert_eq!(got, want, "n {n}, d {d}");
                }
            }
        }
    }
}
