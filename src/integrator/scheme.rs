//! The explicit Runge–Kutta schemes of the time integration: stage weights, stage times and
//! the amplification factor of a linear mode.

use num_complex::Complex64;

/// An explicit Runge–Kutta scheme for the transport chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum Scheme {
    /// Forward Euler: one chain evaluation per step, first order — what calling the components
    /// one after the other amounts to. Amplifies every travelling mode that grows
    /// (`|1 + iθ| > 1`), and damps a decaying mode `σ = a + ib` only for `dt ≤ −2a/|σ|²`, which
    /// goes to 0 towards the neutral wavelength: its step estimate is seconds (about 16 s at
    /// u* = 0.45 m s⁻¹, dx = 1 m). For reference and tests only.
    ForwardEuler,
    /// Heun's method (explicit trapezoid), two evaluations, second order. Travelling modes grow
    /// slowly (`|R(iθ)|² = 1 + θ⁴/4`).
    Heun,
    /// Strong-stability-preserving third-order Runge–Kutta (Shu & Osher 1988), three
    /// evaluations. Stable for travelling modes up to `|σ dt| = √3`. The standard model's
    /// default.
    SspRk3,
    /// The classical fourth-order Runge–Kutta method, four evaluations. Stable for travelling
    /// modes up to `|σ dt| = 2√2`; its error per step is `O(|σ dt|⁵)` against SSP-RK3's
    /// `O(|σ dt|⁴)`, so the accuracy criterion allows longer steps
    /// (`docs/notes/2026-12-time-stepping-log.md` §8). Not strong-stability-preserving; its stage
    /// weights are all non-negative, so stage surfaces are formed and limited as for the other
    /// schemes.
    Rk4,
}

impl Scheme {
    /// Chain evaluations per step.
    pub fn stages(self) -> usize {
        match self {
            Scheme::ForwardEuler => 1,
            Scheme::Heun => 2,
            Scheme::SspRk3 => 3,
            Scheme::Rk4 => 4,
        }
    }

    /// The times of the stages as fractions of the step, `c_s`: stage `s` is evaluated at
    /// `t + c_s dt` (the sum of the weights of its stage surface; stage 0 at `t`).
    pub fn stage_times(self) -> &'static [f64] {
        match self {
            Scheme::ForwardEuler => &[0.0],
            Scheme::Heun => &[0.0, 1.0],
            Scheme::SspRk3 => &[0.0, 1.0, 0.5],
            Scheme::Rk4 => &[0.0, 0.5, 0.5, 1.0],
        }
    }

    /// Amplification factor `R(z)` of one step for the linear mode `ḣ = σ h`, `z = σ dt`
    /// (the exact factor is `e^z`).
    pub fn amplification(self, z: Complex64) -> Complex64 {
        let one = Complex64::new(1.0, 0.0);
        match self {
            Scheme::ForwardEuler => one + z,
            Scheme::Heun => one + z + z * z / 2.0,
            Scheme::SspRk3 => one + z + z * z / 2.0 + z * z * z / 6.0,
            Scheme::Rk4 => one + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0,
        }
    }

    /// Weights of the stage fluxes in the final update, and of the earlier stage fluxes in
    /// each stage surface: `stage_weights()[s]` gives, for stage surface `s + 1`, the weights
    /// of `q0 … qs`; the last row is the final update.
    pub(crate) fn weights(self) -> &'static [&'static [f64]] {
        match self {
            Scheme::ForwardEuler => &[&[1.0]],
            Scheme::Heun => &[&[1.0], &[0.5, 0.5]],
            Scheme::SspRk3 => &[&[1.0], &[0.25, 0.25], &[1.0 / 6.0, 1.0 / 6.0, 2.0 / 3.0]],
            Scheme::Rk4 => &[
                &[0.5],
                &[0.0, 0.5],
                &[0.0, 0.0, 1.0],
                &[1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0],
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn amplification_factors_match_the_taylor_series_of_exp() {
        // For small z each scheme agrees with e^z to its order: error O(z^{p+1}).
        let z = Complex64::new(-1e-3, 2e-3);
        for (scheme, order) in [
            (Scheme::ForwardEuler, 1),
            (Scheme::Heun, 2),
            (Scheme::SspRk3, 3),
            (Scheme::Rk4, 4),
        ] {
            let err = (scheme.amplification(z) - z.exp()).norm();
            let bound = z.norm().powi(order + 1); // (1/(p+1)!) |z|^{p+1} < |z|^{p+1}
            assert!(err < bound, "{scheme:?}: {err} vs {bound}");
            assert!(
                err > 1e-3 * bound,
                "{scheme:?} is more accurate than its order"
            );
        }
    }

    #[test]
    fn rk3_is_stable_on_the_imaginary_axis_up_to_sqrt_3() {
        // |R(iθ)|² = 1 − θ⁴/12 + θ⁶/36 ≤ 1 ⇔ θ² ≤ 3.
        let r = |t: f64| Scheme::SspRk3.amplification(Complex64::new(0.0, t)).norm();
        assert!(r(1.7) <= 1.0);
        assert!(r(1.74) > 1.0);
        assert!(
            Scheme::ForwardEuler
                .amplification(Complex64::new(0.0, 0.1))
                .norm()
                > 1.0
        );
        assert!(Scheme::Heun.amplification(Complex64::new(0.0, 0.1)).norm() > 1.0);
    }

    #[test]
    fn rk4_is_stable_on_the_imaginary_axis_up_to_2_sqrt_2() {
        // |R(iθ)|² = 1 − θ⁶/72 + θ⁸/576 ≤ 1 ⇔ θ² ≤ 8.
        let r = |t: f64| Scheme::Rk4.amplification(Complex64::new(0.0, t)).norm();
        let edge = 8f64.sqrt();
        assert!(r(0.999 * edge) <= 1.0);
        assert!(r(1.001 * edge) > 1.0);
    }

    /// Every scheme.
    const SCHEMES: [Scheme; 4] = [
        Scheme::ForwardEuler,
        Scheme::Heun,
        Scheme::SspRk3,
        Scheme::Rk4,
    ];

    #[test]
    fn the_stage_weights_give_the_amplification_factor() {
        // The flux-form step on the scalar problem y' = z y, stage by stage from the weights:
        // y_{s+1} = 1 + Σ_i w_{s,i} z y_i with y_0 = 1; the last row gives the step's factor.
        for scheme in SCHEMES {
            for z in [Complex64::new(-0.3, 0.7), Complex64::new(0.1, -1.9)] {
                let mut y = vec![Complex64::new(1.0, 0.0)];
                for row in scheme.weights() {
                    let next = Complex64::new(1.0, 0.0)
                        + row
                            .iter()
                            .zip(&y)
                            .map(|(w, yi)| *w * z * yi)
                            .sum::<Complex64>();
                    y.push(next);
                }
                let err = (y[scheme.stages()] - scheme.amplification(z)).norm();
                assert!(err < 1e-14, "{scheme:?} at {z}: {err}");
            }
        }
    }

    #[test]
    fn stage_times_are_the_sums_of_the_stage_weights() {
        for scheme in SCHEMES {
            let (w, c) = (scheme.weights(), scheme.stage_times());
            assert_eq!(c.len(), scheme.stages());
            assert_eq!(c[0], 0.0);
            for s in 1..scheme.stages() {
                assert_eq!(w[s - 1].iter().sum::<f64>(), c[s], "{scheme:?} stage {s}");
            }
        }
    }

    #[test]
    fn weights_are_consistent() {
        // Each final row sums to 1 (consistency) and there is one row per stage.
        for scheme in SCHEMES {
            let w = scheme.weights();
            assert_eq!(w.len(), scheme.stages());
            assert!((w.last().unwrap().iter().sum::<f64>() - 1.0).abs() < 1e-15);
        }
    }
}
