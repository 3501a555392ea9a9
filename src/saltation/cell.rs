//! Exact integration of the grain density across one cell with uniform coefficients.
//!
//! Along x, with `ξ = x / ux` the travel time, the density obeys the autonomous Riccati
//! equation `dρ/dξ = c0 + c1 ρ − c2 ρ²` with `c0 ≥ 0`, `c2 ≥ 0` (lateral gain, linear growth
//! or loss, and the quadratic saturation term). Its solutions are monotone in ξ and known in
//! closed form; this module returns the value after a time `t` and the integral over `[0, t]`.

use super::grain::exact_square_root;

/// `(φ1, φ2)` = `((e^{c t} − 1)/c, (e^{c t} − 1 − c t)/c²)`, each stable as `c → 0`, from one
/// `e^{c t} − 1` (each as its own series or from the same `exp_m1`, so the bits of computing
/// them apart).
#[inline]
fn phis(c: f64, t: f64) -> (f64, f64) {
    let z = c * t;
    phis_with(c, t, if z.abs() < 1e-5 { 0.0 } else { z.exp_m1() })
}

/// [`phis`] with `m = e^{c t} − 1` given (read only where `|c t| ≥ 10⁻⁵`); no branch.
#[inline(always)]
pub(super) fn phis_with(c: f64, t: f64, m: f64) -> (f64, f64) {
    let z = c * t;
    let f1 = if z.abs() < 1e-5 {
        t * (1.0 + z / 2.0 + z * z / 6.0)
    } else {
        m / c
    };
    let f2 = if z.abs() < 1e-3 {
        t * t * (0.5 + z / 6.0 + z * z / 24.0 + z * z * z / 120.0)
    } else {
        (m - z) / (c * c)
    };
    (f1, f2)
}

/// Above this `λ t`, `1 − e^{−λ t}` is taken from `e^{−λ t}` itself (within 1.5 ulp there,
/// where `1 − e^{−λt} ≥ 0.39`): one `exp` serves both, and the library's `exp` is several
/// times cheaper than its `expm1`.
const EXP_DIRECT: f64 = 0.5;

/// `(e^{−λ t}, (1 − e^{−λ t})/λ, 1/λ)` for `λ ≥ 0`, the second stable as `λ → 0` (and the
/// third infinite at `λ = 0`): the division by `λ` is made once, for the callers that need
/// `1/λ` again.
#[inline]
fn exp_and_one_minus_exp_over(lambda: f64, t: f64) -> (f64, f64, f64) {
    let z = lambda * t;
    let e = (-z).exp();
    let inv = 1.0 / lambda;
    let h = if z > EXP_DIRECT {
        (1.0 - e) * inv
    } else if z < 1e-8 {
        t * (1.0 - z / 2.0)
    } else {
        -(-z).exp_m1() * inv
    };
    (e, h, inv)
}

/// `ln(1 + x)` for `x > −1` from one `ln` (cheaper than the library's `ln_1p`): with
/// `u = 1 + x` rounded, `ln(u) · x/(u − 1)` corrects the rounding of `u` to first order
/// (Goldberg 1991, *What every computer scientist should know about floating-point
/// arithmetic*, Theorem 4), within a few ulp.
#[inline]
fn ln_1p(x: f64) -> f64 {
    ln_1p_from(x, (1.0 + x).ln())
}

/// [`ln_1p`] from `ln_u`, the logarithm of `u = 1 + x` rounded, computed elsewhere (e.g. a
/// slice at a time).
#[inline(always)]
pub(super) fn ln_1p_from(x: f64, ln_u: f64) -> f64 {
    let u = 1.0 + x;
    // Both computed and one chosen (no branch, so that a slice vectorises).
    let corrected = ln_u * (x / (u - 1.0));
    if u == 1.0 { x } else { corrected }
}

/// Value at `t` and integral over `[0, t]` of the solution of `ρ' = c0 + c1 ρ − c2 ρ²`,
/// `ρ(0) = rho0 ≥ 0`, for `c0 ≥ 0`, `c2 ≥ 0`, `t ≥ 0`. The value is clamped at ≥ 0 against
/// round-off (the exact solution stays ≥ 0).
/// [`riccati`] where `c2 = 0` (and not at the zero fixed point), from `(φ1, φ2)` of `c1`
/// ([`phis`]).
#[inline]
fn linear(c0: f64, c1: f64, rho0: f64, t: f64, (f1, f2): (f64, f64)) -> (f64, f64) {
    let end = rho0 * (c1 * t).exp() + c0 * f1;
    let integral = rho0 * f1 + c0 * f2;
    (end.max(0.0), integral.max(0.0))
}

pub(super) fn riccati(c0: f64, c1: f64, c2: f64, rho0: f64, t: f64) -> (f64, f64) {
    if c0 == 0.0 && rho0 == 0.0 {
        // ρ = 0 is an exact fixed point.
        return (0.0, 0.0);
    }
    if c2 == 0.0 {
        return linear(c0, c1, rho0, t, phis(c1, t));
    }
    let parts = RiccatiParts::new(c0, c1, c2, t);
    let (end, x) = parts.end(c2, rho0);
    (end, parts.integral(c2, x, t))
}

/// The part of [`riccati`] (for `c2 ≠ 0`) that does not depend on the initial density: the
/// stable root `ρ+` and, with `λ = c2 (ρ+ − ρ−)`, `e^{−λt}` and `H = (1 − e^{−λt})/λ`. A march
/// whose cells have no lateral gain computes these for every cell ahead of the downwind chain,
/// so that the chain itself carries no `exp`; [`RiccatiParts::end`] and
/// [`RiccatiParts::integral`] finish the cell, bit for bit as [`riccati`] does.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct RiccatiParts {
    plus: f64,
    e: f64,
    h: f64,
}

impl RiccatiParts {
    pub(super) fn new(c0: f64, c1: f64, c2: f64, t: f64) -> Self {
        let (lambda, plus) = Self::rate_and_root(c0, c1, c2);
        let (e, h, _) = exp_and_one_minus_exp_over(lambda, t);
        RiccatiParts { plus, e, h }
    }

    /// `λ = c2 (ρ+ − ρ−)` and the stable root `ρ+` of [`Self::new`].
    #[inline]
    pub(super) fn rate_and_root(c0: f64, c1: f64, c2: f64) -> (f64, f64) {
        // Roots of c2 ρ² − c1 ρ − c0: ρ+ ≥ 0 (stable) and ρ− ≤ 0; λ = c2 (ρ+ − ρ−).
        let lambda = if c0 == 0.0 && c2.is_finite() && exact_square_root(c1) {
            // No gain: 4 c0 c2 is a zero and c1² + 0 = c1², whose root is |c1|, bit for bit.
            c1.abs()
        } else {
            (c1 * c1 + 4.0 * c0 * c2).sqrt()
        };
        (lambda, stable_root(c0, c1, c2, lambda))
    }

    /// [`Self::new`] from [`Self::rate_and_root`] and the decay over the cell computed
    /// elsewhere: `e = e^{−λt}` and `one_minus = 1 − e^{−λt}` without cancellation (the
    /// library's `exp` and `expm1` in [`Self::new`]; a slice at a time on a profile).
    #[inline(always)]
    pub(super) fn from_decay(plus: f64, lambda: f64, t: f64, e: f64, one_minus: f64) -> Self {
        let z = lambda * t;
        // Both computed and one chosen (no branch, so that a slice of cells vectorises).
        let series = t * (1.0 - z / 2.0);
        let closed = one_minus * (1.0 / lambda);
        let h = if z < 1e-8 { series } else { closed };
        RiccatiParts { plus, e, h }
    }

    /// The value at `t` from `ρ(0) = rho0` (clamped at ≥ 0), and `x = c2 y0 H` (with
    /// `y0 = rho0 − ρ+`), which [`Self::integral`] needs: y = ρ − ρ+ obeys
    /// y' = −c2 y (y + ρ+ − ρ−), so y(ξ) = y0 e^{−λξ} / (1 + c2 y0 H(ξ)).
    #[inline]
    pub(super) fn end(&self, c2: f64, rho0: f64) -> (f64, f64) {
        let x = self.gain_term(c2, rho0);
        let end = self.plus + (rho0 - self.plus) * self.e / (1.0 + x);
        (end.max(0.0), x)
    }

    /// The stable root `ρ+`: without gain (`c0 = 0`, `c1 > 0`) the saturated density.
    #[inline]
    pub(super) fn root(&self) -> f64 {
        self.plus
    }

    /// The `x = c2 y0 H` of [`Self::end`] alone, which [`Self::integral`] needs.
    #[inline]
    pub(super) fn gain_term(&self, c2: f64, rho0: f64) -> f64 {
        c2 * (rho0 - self.plus) * self.h
    }

    /// The parts [`Self::gain_term`] and [`Self::integral`] read: `ρ+` and
    /// `H = (1 − e^{−λt})/λ` (from [`Self::from_decay`]); the decay itself is left NaN.
    #[inline]
    pub(super) fn for_mean(plus: f64, h: f64) -> Self {
        Self::of(plus, f64::NAN, h)
    }

    /// The parts from `ρ+`, `e^{−λt}` and `H = (1 − e^{−λt})/λ` computed elsewhere (from
    /// [`Self::from_decay`], a slice at a time).
    #[inline(always)]
    pub(super) fn of(plus: f64, e: f64, h: f64) -> Self {
        RiccatiParts { plus, e, h }
    }

    /// `(1 − e^{−λ t})/λ` (`t` at `λ = 0`).
    pub(super) fn one_minus_decay_over(&self) -> f64 {
        self.h
    }

    /// The integral over `[0, t]` (clamped at ≥ 0) from the `x` of [`Self::end`]:
    /// ∫ y = ln(1 + c2 y0 H)/c2.
    #[inline]
    pub(super) fn integral(&self, c2: f64, x: f64, t: f64) -> f64 {
        self.integral_from(c2, t, ln_1p(x))
    }

    /// [`Self::integral`] from `ln(1 + x)` computed elsewhere.
    #[inline]
    pub(super) fn integral_from(&self, c2: f64, t: f64, ln_1p_x: f64) -> f64 {
        (self.plus * t + ln_1p_x / c2).max(0.0)
    }
}

/// The root `ρ+ ≥ 0` of `c2 ρ² − c1 ρ − c0`, given `λ = sqrt(c1² + 4 c0 c2)`, in the form
/// without cancellation for either sign of `c1`.
/// Both forms computed and one chosen (no branch, so that a slice of cells vectorises).
#[inline(always)]
pub(super) fn stable_root(c0: f64, c1: f64, c2: f64, lambda: f64) -> f64 {
    let rising = (c1 + lambda) / (2.0 * c2);
    let falling = 2.0 * c0 / (lambda - c1);
    if c1 >= 0.0 { rising } else { falling }
}

/// `d/dλ (1 − e^{−λ t})/λ`, given `e = e^{−λ t}`, `h = (1 − e)/λ` and `inv = 1/λ`; stable as
/// `λ → 0`.
#[inline(always)]
fn d_one_minus_exp_over(lambda: f64, t: f64, e: f64, h: f64, inv: f64) -> f64 {
    let z = lambda * t;
    // Both sides computed and one chosen (no branch, so that a column vectorises).
    let series = t * t * (-0.5 + z / 3.0 - z * z / 8.0);
    let closed = (t * e - h) * inv;
    if z < 1e-3 { series } else { closed }
}

/// The value at `t` and the integral of [`riccati`] (first two entries) with their
/// derivatives with respect to the gain `c0` (last two): `[ρ(t), ∫ρ, ∂ρ(t)/∂c0, ∂∫ρ/∂c0]`.
pub(super) fn riccati_d(c0: f64, c1: f64, c2: f64, rho0: f64, t: f64) -> [f64; 4] {
    if c2 == 0.0 || (c0 == 0.0 && rho0 == 0.0) {
        // Linear in c0 (c2 = 0), or the zero fixed point, whose response to a small gain is
        // that of the linearised equation ρ' = c0 + c1 ρ.
        let f = phis(c1, t);
        let (end, integral) = if c0 == 0.0 && rho0 == 0.0 {
            (0.0, 0.0)
        } else {
            linear(c0, c1, rho0, t, f)
        };
        return [end, integral, f.0, f.1];
    }
    let lambda = (c1 * c1 + 4.0 * c0 * c2).sqrt();
    if lambda * t < 1e-6 {
        // λ ∝ sqrt(c0) here (c1 ≈ 0, c0 ≈ 0): the closed-form derivative is 0·∞.
        return riccati_fd(
            |g| riccati(g, c1, c2, rho0, t),
            c0,
            rho0 / t + c1.abs() * rho0,
        );
    }
    let plus = stable_root(c0, c1, c2, lambda);
    let (e, h, inv) = exp_and_one_minus_exp_over(lambda, t);
    let parts = RiccatiParts { plus, e, h };
    let x = parts.gain_term(c2, rho0);
    riccati_d_from(parts, lambda, inv, c2, rho0, t, ln_1p(x))
}

/// The closed form of [`riccati_d`] (`c2 ≠ 0`, `λ t ≥ 10⁻⁶`) from the cell's
/// [`RiccatiParts`], `λ = sqrt(c1² + 4 c0 c2)`, `1/λ` and the logarithm `ln(1 + x)` of the
/// parts' [`RiccatiParts::gain_term`] `x`, computed elsewhere (the library's in [`riccati_d`];
/// a column at a time in the lateral march): `[ρ(t), ∫ρ, ∂ρ(t)/∂c0, ∂∫ρ/∂c0]`. No branch.
#[inline(always)]
pub(super) fn riccati_d_from(
    p: RiccatiParts,
    lambda: f64,
    inv: f64,
    c2: f64,
    rho0: f64,
    t: f64,
    ln_1p_x: f64,
) -> [f64; 4] {
    let RiccatiParts { plus, e, h } = p;
    let y0 = rho0 - plus;
    let (end, x) = p.end(c2, rho0);
    let integral = p.integral_from(c2, t, ln_1p_x);
    let denom = 1.0 + x;
    // ρ+ is a root of c2 ρ² − c1 ρ − c0, so ∂ρ+/∂c0 = 1/(2 c2 ρ+ − c1) = 1/λ; ∂λ/∂c0 = 2c2/λ.
    let d_lambda = 2.0 * c2 * inv;
    let d_plus = inv;
    let d_y0 = -d_plus;
    let d_h = d_one_minus_exp_over(lambda, t, e, h, inv) * d_lambda;
    let d_e = -t * e * d_lambda;
    let d_c2y0h = c2 * (d_y0 * h + y0 * d_h);
    // The derivatives with one more division, by the denominator, instead of three.
    let inv_denom = 1.0 / denom;
    let d_end =
        d_plus + (d_y0 * e + y0 * d_e) * inv_denom - y0 * e * d_c2y0h * (inv_denom * inv_denom);
    let d_integral = d_plus * t + d_c2y0h * inv_denom / c2;
    [end, integral, d_end, d_integral]
}

/// `[value, integral, ∂value/∂c0, ∂integral/∂c0]` of a cell map `f(c0)` by a one-sided
/// difference (forward, so that `c0 ≥ 0` stays valid) with a step relative to `scale`
/// (a gain, kg m⁻² s⁻¹, typical of the cell).
fn riccati_fd(f: impl Fn(f64) -> (f64, f64), c0: f64, scale: f64) -> [f64; 4] {
    let (end, integral) = f(c0);
    let step = 1e-7 * (c0 + scale).max(f64::MIN_POSITIVE.sqrt());
    let (e1, i1) = f(c0 + step);
    [end, integral, (e1 - end) / step, (i1 - integral) / step]
}

/// [`bare`] with its derivatives with respect to `c0`, as [`riccati_d`] (by a difference:
/// the branch switch makes the closed form piecewise).
pub(super) fn bare_d(c0: f64, k: f64, a: f64, b: f64, rho0: f64, t: f64) -> [f64; 4] {
    let scale = (k + a) * (a / b).max(rho0);
    riccati_fd(|g| bare(g, k, a, b, rho0, t), c0, scale)
}

/// As [`riccati`] for a cell on bare ground with `a > 0` (erosion possible but no sand to
/// erode): `ρ' = c0 − k ρ + min(0, a ρ − b ρ²)`, i.e. the linear transit branch below
/// `ρs = a/b` and the full Riccati branch above it. The solution crosses `ρs` at most once
/// (it is monotone); the crossing time is found by bisection on the exact branch solution.
pub(super) fn bare(c0: f64, k: f64, a: f64, b: f64, rho0: f64, t: f64) -> (f64, f64) {
    let rho_s = a / b;
    let upper = |r0: f64, tt: f64| riccati(c0, a - k, b, r0, tt);
    let lower = |r0: f64, tt: f64| riccati(c0, -k, 0.0, r0, tt);
    // Drift at ρs is the same on both branches: c0 − k ρs.
    let rising = c0 - k * rho_s > 0.0;
    let start_upper = rho0 > rho_s || (rho0 == rho_s && rising);
    let (end, integral) = if start_upper {
        upper(rho0, t)
    } else {
        lower(rho0, t)
    };
    let crossed = if start_upper {
        end < rho_s
    } else {
        end > rho_s
    };
    if !crossed {
        return (end, integral);
    }
    // Bisection for the crossing time on the starting branch.
    let (mut lo, mut hi) = (0.0, t);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        let (r, _) = if start_upper {
            upper(rho0, mid)
        } else {
            lower(rho0, mid)
        };
        let before = if start_upper { r >= rho_s } else { r <= rho_s };
        if before {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let tc = 0.5 * (lo + hi);
    let (_, first) = if start_upper {
        upper(rho0, tc)
    } else {
        lower(rho0, tc)
    };
    let (end, second) = if start_upper {
        lower(rho_s, t - tc)
    } else {
        upper(rho_s, t - tc)
    };
    (end, first + second)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Without gain (`c0` a zero of either sign) the parts take `λ = |c1|` instead of
    /// `sqrt(c1² + 4 c0 c2)`: the same bits, for linear rates of both signs over many binades,
    /// zero, and rates too small for the shortcut (which take the square root).
    #[test]
    fn the_parts_without_gain_are_those_of_the_square_root() {
        let mut next = crate::saltation::uniform(0x2545_f491_4f6c_dd1d);
        let mut rates = vec![0.0, -0.0, 1e-160, -1e-170, 2.0f64.powi(-511)];
        for _ in 0..20_000 {
            let m = (1.0 + next()) * 10f64.powf(-8.0 + 10.0 * next());
            rates.push(if next() < 0.5 { m } else { -m });
        }
        for (k, &c1) in rates.iter().enumerate() {
            let c0 = if k % 2 == 0 { 0.0 } else { -0.0 };
            let (c2, t) = (
                10f64.powf(-3.0 + 4.0 * next()),
                10f64.powf(-3.0 + 2.0 * next()),
            );
            let lambda = (c1 * c1 + 4.0 * c0 * c2).sqrt();
            let (e, h, _) = exp_and_one_minus_exp_over(lambda, t);
            let want = [stable_root(c0, c1, c2, lambda), e, h];
            let got = RiccatiParts::new(c0, c1, c2, t);
            assert_eq!(
                [got.plus, got.e, got.h].map(f64::to_bits),
                want.map(f64::to_bits),
                "c1 {c1:e}, c2 {c2:e}, t {t:e}"
            );
        }
    }

    /// Classical fourth-order Runge–Kutta with many small steps: an independent reference.
    fn rk4(f: impl Fn(f64) -> f64, rho0: f64, t: f64, n: usize) -> (f64, f64) {
        let h = t / n as f64;
        let (mut r, mut integral) = (rho0, 0.0);
        for _ in 0..n {
            // Integrate (ρ, ∫ρ) together.
            let k1 = f(r);
            let k2 = f(r + 0.5 * h * k1);
            let k3 = f(r + 0.5 * h * k2);
            let k4 = f(r + h * k3);
            let i1 = r;
            let i2 = r + 0.5 * h * k1;
            let i3 = r + 0.5 * h * k2;
            let i4 = r + h * k3;
            integral += h / 6.0 * (i1 + 2.0 * i2 + 2.0 * i3 + i4);
            r += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        (r, integral)
    }

    #[test]
    fn one_exp_and_one_log_agree_with_the_library_expm1_and_ln_1p_within_a_few_ulp() {
        // (1 − e^{−z})/z from e^{−z} where z > EXP_DIRECT, against the library's expm1; and
        // Goldberg's ln(1 + x) against the library's ln_1p, over many decades of both signs.
        for k in 0..=2200 {
            let z = 10f64.powf(-10.0 + 12.0 * f64::from(k) / 2200.0);
            let (e, h, _) = exp_and_one_minus_exp_over(z, 1.0);
            assert_eq!(e.to_bits(), (-z).exp().to_bits());
            let want = -(-z).exp_m1() / z;
            assert!(
                (h - want).abs() <= 4.0 * f64::EPSILON * want,
                "z {z}: {h} vs {want}"
            );
        }
        for k in 0..=2400 {
            let m = 10f64.powf(-20.0 + 24.0 * f64::from(k) / 2400.0);
            for x in [m, -m.min(0.999_999)] {
                let want = x.ln_1p();
                let got = ln_1p(x);
                assert!(
                    (got - want).abs() <= 6.0 * f64::EPSILON * want.abs(),
                    "x {x}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn riccati_matches_a_fine_runge_kutta_integration() {
        // Growth, decay, lateral gain, pure deposition, degenerate (c1 = 0) cases.
        for &(c0, c1, c2, r0, t) in &[
            (0.0, 6.0, 400.0, 0.001, 0.5),
            (0.0, 6.0, 400.0, 0.05, 0.5),
            (0.01, 6.0, 400.0, 0.0, 2.0),
            (0.02, -3.0, 400.0, 0.01, 1.0),
            (0.0, -1.5, 450.0, 0.02, 3.0),
            (0.0, 0.0, 450.0, 0.02, 3.0),
            (0.003, -0.5, 0.0, 0.01, 4.0),
            (0.0, 1e-12, 300.0, 0.01, 0.7),
        ] {
            let (end, integral) = riccati(c0, c1, c2, r0, t);
            let (re, ri) = rk4(|r| c0 + c1 * r - c2 * r * r, r0, t, 200_000);
            assert!(
                (end - re).abs() <= 1e-10 * re.abs().max(1e-6),
                "{c0} {c1} {c2} {r0}: {end} vs {re}"
            );
            assert!(
                (integral - ri).abs() <= 1e-10 * ri.abs().max(1e-6),
                "{c0} {c1} {c2} {r0}: {integral} vs {ri}"
            );
        }
    }

    #[test]
    fn gain_derivatives_match_central_differences_of_the_closed_form() {
        // ∂/∂c0 of the value and the integral, against a central difference of `riccati`
        // (a derivation independent of the closed-form derivative), including the zero fixed
        // point (one-sided there, c0 ≥ 0) and the linear case.
        for &(c0, c1, c2, r0, t) in &[
            (0.0, 6.0, 400.0, 0.001, 0.5),
            (0.01, 6.0, 400.0, 0.0, 2.0),
            (0.02, -3.0, 400.0, 0.01, 1.0),
            (0.001, -1.5, 450.0, 0.02, 0.1),
            (0.003, -0.5, 0.0, 0.01, 4.0),
            (0.0, -0.2, 450.0, 0.0, 0.3),
            (0.05, 1e-4, 450.0, 0.02, 1e-3),
        ] {
            let [end, integral, de, di] = riccati_d(c0, c1, c2, r0, t);
            let (e0, i0) = riccati(c0, c1, c2, r0, t);
            assert_eq!((end, integral), (e0, i0));
            let step = 1e-6 * (c0 + 1e-3);
            let (lo, hi) = if c0 >= step {
                (c0 - step, c0 + step)
            } else {
                (c0, c0 + step)
            };
            let (el, il) = riccati(lo, c1, c2, r0, t);
            let (eh, ih) = riccati(hi, c1, c2, r0, t);
            let (fe, fi) = ((eh - el) / (hi - lo), (ih - il) / (hi - lo));
            assert!(
                (de - fe).abs() <= 1e-5 * fe.abs().max(1e-3 * t),
                "{c0} {c1}: {de} vs {fe}"
            );
            assert!(
                (di - fi).abs() <= 1e-5 * fi.abs().max(1e-3 * t * t),
                "{c0} {c1}: {di} vs {fi}"
            );
        }
        // Bare ground, across the branch switch.
        let [_, _, de, di] = bare_d(0.2, 2.0, 6.0, 400.0, 0.0, 1.5);
        let (el, il) = bare(0.2 - 1e-6, 2.0, 6.0, 400.0, 0.0, 1.5);
        let (eh, ih) = bare(0.2 + 1e-6, 2.0, 6.0, 400.0, 0.0, 1.5);
        assert!((de - (eh - el) / 2e-6).abs() <= 1e-4 * de.abs());
        assert!((di - (ih - il) / 2e-6).abs() <= 1e-4 * di.abs());
    }

    #[test]
    fn bare_ground_switches_branch_where_the_density_crosses_saturation() {
        // Lateral gain pushes a transit density above ρs (= 0.015), and lateral loss pulls an
        // over-saturated one below it.
        let (a, b) = (6.0, 400.0);
        for &(c0, k, r0) in &[(0.2, 2.0, 0.0), (0.0, 3.0, 0.05), (0.01, 0.5, 0.001)] {
            let f = |r: f64| c0 - k * r + (a * r - b * r * r).min(0.0);
            let (end, integral) = bare(c0, k, a, b, r0, 1.5);
            let (re, ri) = rk4(f, r0, 1.5, 400_000);
            assert!((end - re).abs() <= 1e-9 * re.max(1e-6), "{end} vs {re}");
            assert!(
                (integral - ri).abs() <= 1e-9 * ri.max(1e-6),
                "{integral} vs {ri}"
            );
        }
    }

    /// `(φ1, φ2)` of [`phis`] against their integrals, `φ1 = ∫₀ᵗ e^{cs} ds` and
    /// `φ2 = ∫₀ᵗ (t − s) e^{cs} ds`, by Simpson's rule: rates of both signs on each side of the
    /// series' thresholds (`|ct|` of 10⁻⁵ and 10⁻³) and far from them, and zero.
    #[test]
    fn the_linear_responses_are_their_integrals() {
        let simpson = |f: &dyn Fn(f64) -> f64, t: f64| {
            let n = 20_000;
            let h = t / n as f64;
            let inner: f64 = (1..n)
                .map(|k| f(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 })
                .sum();
            (f(0.0) + inner + f(t)) * h / 3.0
        };
        for t in [0.3, 2.0] {
            for z in [0.0, 3e-7, 9e-6, 2e-5, 5e-4, 2e-3, 0.4, 3.0] {
                for c in [z / t, -z / t] {
                    let (f1, f2) = phis(c, t);
                    let r1 = simpson(&|s| (c * s).exp(), t);
                    let r2 = simpson(&|s| (t - s) * (c * s).exp(), t);
                    assert!((f1 - r1).abs() <= 1e-13 * r1, "φ1({c}, {t}) = {f1} vs {r1}");
                    assert!((f2 - r2).abs() <= 1e-12 * r2, "φ2({c}, {t}) = {f2} vs {r2}");
                }
            }
        }
    }
}
