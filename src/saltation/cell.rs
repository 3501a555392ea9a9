//! Exact integration of the grain density across one cell with uniform coefficients.
//!
//! Along x, with `ξ = x / ux` the travel time, the density obeys the autonomous Riccati
//! equation `dρ/dξ = c0 + c1 ρ − c2 ρ²` with `c0 ≥ 0`, `c2 ≥ 0` (lateral gain, linear growth
//! or loss, and the quadratic saturation term). Its solutions are monotone in ξ and known in
//! closed form; this module returns the value after a time `t` and the integral over `[0, t]`.

/// `(e^{c t} − 1)/c`, stable as `c → 0`.
fn phi1(c: f64, t: f64) -> f64 {
    let z = c * t;
    if z.abs() < 1e-5 {
        t * (1.0 + z / 2.0 + z * z / 6.0)
    } else {
        z.exp_m1() / c
    }
}

/// `(e^{c t} − 1 − c t)/c²`, stable as `c → 0`.
fn phi2(c: f64, t: f64) -> f64 {
    let z = c * t;
    if z.abs() < 1e-3 {
        t * t * (0.5 + z / 6.0 + z * z / 24.0 + z * z * z / 120.0)
    } else {
        (z.exp_m1() - z) / (c * c)
    }
}

/// `(1 − e^{−λ t})/λ` for `λ ≥ 0`, stable as `λ → 0`.
fn one_minus_exp_over(lambda: f64, t: f64) -> f64 {
    let z = lambda * t;
    if z < 1e-8 {
        t * (1.0 - z / 2.0)
    } else {
        -(-z).exp_m1() / lambda
    }
}

/// Value at `t` and integral over `[0, t]` of the solution of `ρ' = c0 + c1 ρ − c2 ρ²`,
/// `ρ(0) = rho0 ≥ 0`, for `c0 ≥ 0`, `c2 ≥ 0`, `t ≥ 0`. The value is clamped at ≥ 0 against
/// round-off (the exact solution stays ≥ 0).
pub(super) fn riccati(c0: f64, c1: f64, c2: f64, rho0: f64, t: f64) -> (f64, f64) {
    if c0 == 0.0 && rho0 == 0.0 {
        // ρ = 0 is an exact fixed point.
        return (0.0, 0.0);
    }
    if c2 == 0.0 {
        let f1 = phi1(c1, t);
        let end = rho0 * (c1 * t).exp() + c0 * f1;
        let integral = rho0 * f1 + c0 * phi2(c1, t);
        return (end.max(0.0), integral.max(0.0));
    }
    // Roots of c2 ρ² − c1 ρ − c0: ρ+ ≥ 0 (stable) and ρ− ≤ 0; λ = c2 (ρ+ − ρ−).
    let lambda = (c1 * c1 + 4.0 * c0 * c2).sqrt();
    let plus = if c1 >= 0.0 {
        (c1 + lambda) / (2.0 * c2)
    } else {
        2.0 * c0 / (lambda - c1)
    };
    // y = ρ − ρ+ obeys y' = −c2 y (y + ρ+ − ρ−): y(ξ) = y0 e^{−λξ} / (1 + c2 y0 H(ξ)),
    // H = (1 − e^{−λξ})/λ, and ∫ y = ln(1 + c2 y0 H)/c2.
    let y0 = rho0 - plus;
    let h = one_minus_exp_over(lambda, t);
    let denom = 1.0 + c2 * y0 * h;
    let end = plus + y0 * (-lambda * t).exp() / denom;
    let integral = plus * t + (c2 * y0 * h).ln_1p() / c2;
    (end.max(0.0), integral.max(0.0))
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
}
