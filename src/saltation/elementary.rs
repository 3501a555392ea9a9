//! The exponential and the logarithm of the saltation's closed forms, computed by the crate
//! itself: the same bits on every machine and every C library, one value at a time
//! ([`exp`], [`exp_m1_small`], [`exp_m1`], [`decay`], [`ln`]) or a slice at a time ([`decay_slice`],
//! [`ln_slice`]) in the widest registers the CPU has.
//!
//! Each function is one branch-free formula of IEEE-exact operations (`+ − × ÷`, comparisons,
//! bit moves; no fused multiply-add), so a slice computed eight values per instruction has the
//! bits of the same values computed one at a time. Accuracy, against the C library's functions
//! over many decades of arguments (the tests): within 1 ulp.
//!
//! * `exp`: `x = n ln 2 + r`, `|r| ≤ ln 2 / 2`, with `n ln 2` in two parts (Cody & Waite), the
//!   Taylor polynomial of `e^r` to degree 13 (truncation below 5·10⁻¹⁸ of the value), and
//!   `2^n` applied as two powers of two, so that results in the subnormal range and the
//!   overflow to `∞` come out of the same formula.
//! * `exp_m1_small`: `e^x − 1 = x + x² (1/2! + x/3! + … + x^14/16!)` for `|x| ≤ 1/2` (truncation
//!   below 2·10⁻¹⁸ of the value).
//! * `ln`: `x = 2^k m`, `√½ ≤ m < √2`, `f = m − 1` (exact), `s = f/(2 + f)` and
//!   `ln(1 + f) = f − (f²/2 − s (f²/2 + R(s²)))` with `R` the series of `2 atanh(s)/s − 2`
//!   to `s²⁰` (the arrangement of fdlibm's `log`; truncation below 10⁻¹⁷), `k ln 2` in two
//!   parts.
//!
//! Source: W. J. Cody & W. Waite, *Software Manual for the Elementary Functions* (1980);
//! the arrangement of `ln` as in Sun's fdlibm `e_log.c` (1993).

/// `ln 2` in two parts: `LN2_HI` with its last 21 bits zero (so `n · LN2_HI` is exact for
/// `|n| < 2²¹`), and `LN2_LO = ln 2 − LN2_HI`.
const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
/// `1.5 · 2⁵²`: adding it rounds a number of magnitude below 2⁵¹ to an integer, which then
/// sits in the low bits of the sum.
const SHIFTER: f64 = 6_755_399_441_055_744.0;
/// `1 / k!` for `k = 0..=16`.
const INV_FACT: [f64; 17] = {
    let mut c = [1.0; 17];
    let mut k = 1;
    while k < 17 {
        c[k] = c[k - 1] / k as f64;
        k += 1;
    }
    c
};

/// `1 / (k + 2)!` for `k = 0..N`: the coefficients of `(e^x − 1 − x) / x²`.
const fn taylor_tail<const N: usize>() -> [f64; N] {
    let mut c = [0.0; N];
    let mut k = 0;
    while k < N {
        c[k] = INV_FACT[k + 2];
        k += 1;
    }
    c
}
const TAYLOR_EXP: [f64; 12] = taylor_tail();
const TAYLOR_EXP_M1: [f64; 15] = taylor_tail();

/// `Σ c[k] x^k` by Estrin's scheme: pairs `c[2i] + c[2i+1] x`, then pairs of those with `x²`,
/// and so on — a fixed order of operations (so fixed bits) with a chain of about `2 log₂ N`
/// operations instead of Horner's `2 N`.
#[inline(always)]
fn estrin<const N: usize>(x: f64, c: &[f64; N]) -> f64 {
    let mut a = *c;
    let (mut len, mut p) = (N, x);
    while len > 1 {
        let half = len.div_ceil(2);
        for i in 0..half {
            a[i] = if 2 * i + 1 < len {
                a[2 * i] + a[2 * i + 1] * p
            } else {
                a[2 * i]
            };
        }
        len = half;
        p = p * p;
    }
    a[0]
}

/// `e^x`, within 1 ulp of the C library's (module docs); `∞` above 709.78, 0 below −745.13,
/// NaN for NaN.
#[inline(always)]
pub(crate) fn exp(x: f64) -> f64 {
    // Beyond ±1100 the result is 0 or ∞ already; the bound keeps n within the scaling's range.
    let xc = x.clamp(-1100.0, 1100.0);
    let shifted = xc * std::f64::consts::LOG2_E + SHIFTER;
    let nf = shifted - SHIFTER;
    let n = (shifted.to_bits() as i64).wrapping_sub(SHIFTER.to_bits() as i64);
    let r = (xc - nf * LN2_HI) - nf * LN2_LO;
    // e^r = 1 + (r + r² q(r)), q(r) = Σ r^(k−2)/k! for k = 2..=13.
    let q = estrin(r, &TAYLOR_EXP);
    let p = 1.0 + (r + (r * r) * q);
    // 2^n as 2^(n/2) · 2^(n − n/2): both factors are normal numbers for |n| ≤ 1587.
    let n1 = n >> 1;
    let n2 = n.wrapping_sub(n1);
    let pow2 = |m: i64| f64::from_bits((m.wrapping_add(1023) as u64) << 52);
    let e = p * pow2(n1) * pow2(n2);
    if x.is_nan() { x } else { e }
}

/// `e^x − 1` for `|x| ≤ 1/2`, within 1 ulp of the C library's `expm1` (module docs).
#[inline(always)]
pub(crate) fn exp_m1_small(x: f64) -> f64 {
    let p = estrin(x, &TAYLOR_EXP_M1);
    // x plus a correction below a quarter of it: its rounding is a fraction of an ulp of x.
    x + x * (x * p)
}

/// `e^x − 1` for every `x`: [`exp_m1_small`] for `|x| ≤ 1/2`, else `exp(x) − 1` (there
/// `|e^x − 1| > 0.39`, so the subtraction costs at most an ulp). Within 2 ulp of the C
/// library's `expm1` (the tests); `−1` below −37, `∞` above 709.78, NaN for NaN.
#[inline(always)]
pub(crate) fn exp_m1(x: f64) -> f64 {
    let small = exp_m1_small(x.clamp(-0.5, 0.5));
    if x.abs() <= 0.5 { small } else { exp(x) - 1.0 }
}

/// The coefficients `2/(2i + 1)`, `i = 1..=10`, of `R(z) = Σ 2 zⁱ/(2i + 1)`.
const ATANH: [f64; 10] = {
    let mut c = [0.0; 10];
    let mut i = 0;
    while i < 10 {
        c[i] = 2.0 / (2 * i + 3) as f64;
        i += 1;
    }
    c
};

/// `ln x`, within 1 ulp of the C library's (module docs); `−∞` at ±0, NaN below 0 and for
/// NaN, `∞` at `∞`.
#[inline(always)]
pub(crate) fn ln(x: f64) -> f64 {
    const TWO54: f64 = 18_014_398_509_481_984.0;
    const TWO52: f64 = 4_503_599_627_370_496.0;
    // A subnormal x is scaled into the normal range first.
    let tiny = x < f64::MIN_POSITIVE;
    let xs = if tiny { x * TWO54 } else { x };
    let bits = xs.to_bits();
    // The biased exponent as a float, exactly: 2⁵² + e − 2⁵².
    let biased = f64::from_bits(0x4330_0000_0000_0000 | (bits >> 52)) - TWO52;
    let m = f64::from_bits((bits & 0x000F_FFFF_FFFF_FFFF) | 0x3FF0_0000_0000_0000);
    let big = m > std::f64::consts::SQRT_2;
    let m = if big { 0.5 * m } else { m };
    let k = biased - 1023.0 + if big { 1.0 } else { 0.0 } - if tiny { 54.0 } else { 0.0 };
    let f = m - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    let r = z * estrin(z, &ATANH);
    let hfsq = 0.5 * f * f;
    let value = k * LN2_HI - ((hfsq - (s * (hfsq + r) + k * LN2_LO)) - f);
    if x > 0.0 && x < f64::INFINITY {
        value
    } else if x == 0.0 {
        f64::NEG_INFINITY
    } else if x == f64::INFINITY {
        x
    } else {
        f64::NAN
    }
}

use crate::dispatch::dispatched;

/// `e^{−z}` and `1 − e^{−z}` for `z ≥ 0`, the second without cancellation: `1 − e^{−z}`
/// above `z = 1/2` (where it is at least 0.39, so within 1.5 ulp of the rounded `e^{−z}`),
/// `−(e^{−z} − 1)` from [`exp_m1_small`] below.
#[inline(always)]
pub(crate) fn decay(z: f64) -> (f64, f64) {
    let e = exp(-z);
    let small = exp_m1_small(-if z < 0.5 { z } else { 0.5 });
    (e, if z > 0.5 { 1.0 - e } else { -small })
}

#[inline(always)]
fn ln_kernel(v: &mut [f64]) {
    for x in v.iter_mut() {
        *x = ln(*x);
    }
}

#[inline(always)]
fn decay_kernel(z: &[f64], e: &mut [f64], one_minus: &mut [f64]) {
    let n = z.len();
    for ((&z, e), m) in z.iter().zip(&mut e[..n]).zip(&mut one_minus[..n]) {
        (*e, *m) = decay(z);
    }
}

dispatched!(
    /// `v[i] = ln v[i]` ([`ln`]) for every value.
    pub(crate) fn ln_slice, ln_avx512, ln_avx2 (v: &mut [f64]) => ln_kernel
);
dispatched!(
    /// `(e[i], one_minus[i]) = decay(z[i])` ([`decay`]) for every value of `z` (`e` and
    /// `one_minus` at least as long).
    pub(crate) fn decay_slice, decay_avx512, decay_avx2
        (z: &[f64], e: &mut [f64], one_minus: &mut [f64]) => decay_kernel
);

#[cfg(test)]
mod tests {
    use super::*;

    /// The distance of `got` from `want` in units of the last place of `want` (0 for equal
    /// values, including equal infinities and two NaNs).
    fn ulps(got: f64, want: f64) -> f64 {
        if got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()) {
            return 0.0;
        }
        let spacing = if want == 0.0 || want.abs() < f64::MIN_POSITIVE {
            f64::from_bits(1)
        } else {
            let up = f64::from_bits(want.abs().to_bits() + 1);
            up - want.abs()
        };
        ((got - want) / spacing).abs()
    }

    /// Points spread over `[lo, hi]`: an even grid and a pseudo-random set.
    fn points(lo: f64, hi: f64, n: usize, seed: u64) -> Vec<f64> {
        let mut uniform = crate::saltation::uniform(seed);
        (0..n)
            .map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64)
            .chain((0..n).map(|_| lo + (hi - lo) * uniform()))
            .collect()
    }

    #[test]
    fn exp_is_within_one_ulp_of_the_library() {
        let mut worst = 0.0f64;
        for x in points(-745.0, 709.7, 200_000, 0x9e37_79b9_7f4a_7c15)
            .into_iter()
            .chain(points(-1.0, 1.0, 50_000, 0x2545_f491_4f6c_dd1d))
            .chain(points(-1e-6, 1e-6, 10_000, 0x1234_5678_9abc_def1))
        {
            let (got, want) = (exp(x), x.exp());
            let u = ulps(got, want);
            assert!(u <= 2.0, "exp({x:e}) = {got:e}, library {want:e}: {u} ulp");
            if want >= f64::MIN_POSITIVE {
                worst = worst.max(u);
            }
        }
        assert!(worst <= 1.0, "normal results: worst {worst} ulp");
        // The ends and the special values.
        for (x, want) in [
            (0.0, 1.0),
            (-0.0, 1.0),
            (710.0, f64::INFINITY),
            (1e300, f64::INFINITY),
            (f64::INFINITY, f64::INFINITY),
            (-746.0, 0.0),
            (-1e300, 0.0),
            (f64::NEG_INFINITY, 0.0),
        ] {
            assert_eq!(exp(x), want, "exp({x})");
        }
        assert!(exp(f64::NAN).is_nan());
    }

    /// [`exp_m1`] over the whole range, both signs, near the switch at ±1/2 and far from it.
    #[test]
    fn exp_m1_everywhere_is_within_two_ulp_of_the_library() {
        let mut worst = 0.0f64;
        for x in points(-40.0, 709.0, 100_000, 0x6c62_272e_07bb_0142)
            .into_iter()
            .chain(points(-0.6, 0.6, 50_000, 0x9e37_79b9_7f4a_7c15))
            .chain((0..2000).flat_map(|k| {
                let m = 10f64.powf(-300.0 + 302.0 * f64::from(k) / 2000.0);
                [m, -m]
            }))
        {
            let (got, want) = (exp_m1(x), x.exp_m1());
            let u = ulps(got, want);
            assert!(
                u <= 2.0,
                "exp_m1({x:e}) = {got:e}, library {want:e}: {u} ulp"
            );
            worst = worst.max(u);
        }
        assert!(exp_m1(f64::NAN).is_nan());
        assert_eq!(exp_m1(-1e300), -1.0);
        assert_eq!(exp_m1(1e300), f64::INFINITY);
        println!("exp_m1: worst {worst} ulp");
    }

    #[test]
    fn exp_m1_is_within_one_ulp_of_the_library_on_its_range() {
        let mut worst = 0.0f64;
        for x in points(-0.5, 0.5, 100_000, 0x5851_f42d_4c95_7f2d)
            .into_iter()
            .chain((0..2000).flat_map(|k| {
                let m = 10f64.powf(-300.0 + 300.0 * f64::from(k) / 2000.0) * 0.5;
                [m, -m]
            }))
        {
            let (got, want) = (exp_m1_small(x), x.exp_m1());
            worst = worst.max(ulps(got, want));
        }
        assert!(worst <= 1.0, "worst {worst} ulp");
        assert_eq!(exp_m1_small(0.0), 0.0);
    }

    #[test]
    fn ln_is_within_one_ulp_of_the_library() {
        let mut worst = 0.0f64;
        let decades = (0..40_000).map(|k| 10f64.powf(-320.0 + 628.0 * f64::from(k) / 40_000.0));
        for x in decades
            .chain(points(0.5, 2.0, 100_000, 0x6a09_e667_f3bc_c908))
            .chain(points(
                1.0 - 1e-6,
                1.0 + 1e-6,
                20_000,
                0xbb67_ae85_84ca_a73b,
            ))
            .chain([f64::MIN_POSITIVE, f64::from_bits(1), f64::MAX, 1.0])
        {
            let (got, want) = (ln(x), x.ln());
            let u = ulps(got, want);
            assert!(u <= 2.0, "ln({x:e}) = {got:e}, library {want:e}: {u} ulp");
            worst = worst.max(u);
        }
        assert!(worst <= 1.0, "worst {worst} ulp");
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(ln(0.0), f64::NEG_INFINITY);
        assert_eq!(ln(-0.0), f64::NEG_INFINITY);
        assert_eq!(ln(f64::INFINITY), f64::INFINITY);
        assert!(ln(-1.0).is_nan() && ln(f64::NAN).is_nan() && ln(f64::NEG_INFINITY).is_nan());
    }

    /// `decay` against the library's `exp` and `expm1`, on both sides of its switch.
    #[test]
    fn decay_is_within_one_ulp_of_the_library() {
        let mut worst = [0.0f64; 2];
        for z in points(0.0, 800.0, 100_000, 0x510e_527f_ade6_82d1)
            .into_iter()
            .chain(points(0.0, 1.0, 100_000, 0x9b05_688c_2b3e_6c1f))
            .chain((0..3000).map(|k| 10f64.powf(-300.0 + 302.0 * f64::from(k) / 3000.0)))
        {
            let (e, m) = decay(z);
            let (we, wm) = ((-z).exp(), -(-z).exp_m1());
            worst[0] = worst[0].max(ulps(e, we));
            worst[1] = worst[1].max(ulps(m, wm));
        }
        assert!(worst[0] <= 1.0 && worst[1] <= 1.0, "worst {worst:?} ulp");
        assert_eq!(decay(0.0), (1.0, 0.0));
        assert_eq!(decay(f64::INFINITY), (0.0, 1.0));
    }

    /// The slice functions give the bits of the one-value functions, on every path this CPU
    /// has, at every length around the register widths.
    #[test]
    fn slices_give_the_bits_of_one_value_at_a_time() {
        let mut uniform = crate::saltation::uniform(0x3c6e_f372_fe94_f82b);
        let mut values: Vec<f64> = (0..203)
            .map(|_| 10f64.powf(-12.0 + 15.0 * uniform()))
            .chain([0.0, 0.5, f64::NAN, f64::INFINITY, 1e-310, f64::MAX])
            .collect();
        values.rotate_left(97);
        let bits = |a: &[f64]| a.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        type Decay = unsafe fn(&[f64], &mut [f64], &mut [f64]);
        type Ln = unsafe fn(&mut [f64]);
        let mut paths: Vec<(&str, Decay, Ln)> = vec![("dispatched", decay_slice, ln_slice)];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                paths.push(("AVX2", decay_avx2, ln_avx2));
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                paths.push(("AVX-512F", decay_avx512, ln_avx512));
            }
        }
        for len in [0, 1, 3, 7, 8, 9, 15, 16, 17, 33, values.len()] {
            let xs = &values[..len];
            let (want_e, want_m): (Vec<f64>, Vec<f64>) = xs.iter().map(|&z| decay(z)).unzip();
            let want_ln: Vec<f64> = xs.iter().map(|&x| ln(x)).collect();
            for &(name, decay_path, ln_path) in &paths {
                let (mut e, mut m) = (vec![0.0; len], vec![0.0; len]);
                let mut l = xs.to_vec();
                // SAFETY: each path was listed only where its instructions are available.
                unsafe {
                    decay_path(xs, &mut e, &mut m);
                    ln_path(&mut l);
                }
                assert_eq!(bits(&e), bits(&want_e), "{name} decay, length {len}");
                assert_eq!(bits(&m), bits(&want_m), "{name} decay, length {len}");
                assert_eq!(bits(&l), bits(&want_ln), "{name} ln, length {len}");
            }
        }
    }
}
