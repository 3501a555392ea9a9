//! Linear stability of a flat saturated sand bed: the dispersion relation `σ(k)`, the neutral
//! and the fastest-growing wavelength.
//!
//! A small bedform `h = ε e^{ikx}` on a flat bed in saturated transport at shear velocity `u*`
//! evolves as `e^{σ(k) t}`. Linearising the model about that bed
//! (profile, `ky = 0`; derivation in `docs/notes/2026-12-time-stepping-log.md` §1):
//!
//! ```text
//! shear       τ1 = τ0 A(k) ε                       A(k): the Weng/Kroy kernel (shear::kernel)
//! grains      u1 = (dus/dτ) τ1 − α w ∂x h1          w = v_eff − u_s = sqrt(2 g d ρq / (3 α Cd ρair))
//! saltation   (1 + i k ls) q1 = (dqs/dτ) τ1 + ρs (−α w i k ε)      (the saturation transient)
//! Exner       σ ε = −i k q1 / ρsand
//! ⇒ σ(k) = −i k [K A(k) − i k ρs α w] / (ρsand (1 + i k ls)),      K = τ0 dqs/dτ
//! ```
//!
//! `Re σ` is the growth rate (s⁻¹) and `−Im σ / k` the migration speed (m s⁻¹) of the mode.
//! Long waves grow (the shear maximum lies upwind of the crest), short waves decay (the
//! saturation length delays the flux response and the slope term drives grains downhill).

use num_complex::Complex64;

use crate::error::{Error, positive};
use crate::saltation::{SaltationParams, saturated};
use crate::shear::{Kernel, ShearParams};

/// The dispersion relation of a flat bed in saturated transport at one shear velocity.
///
/// ```
/// use dunefield::stability::Dispersion;
/// use dunefield::saltation::SaltationParams;
/// use dunefield::shear::ShearParams;
///
/// let d = Dispersion::new(0.5, &ShearParams::default(), &SaltationParams::default(), 1650.0)?;
/// let neutral = d.neutral_wavelength()?;
/// assert!(d.growth_rate(2.0 * std::f64::consts::PI / (2.0 * neutral)) > 0.0);
/// assert!(d.growth_rate(2.0 * std::f64::consts::PI / (0.5 * neutral)) < 0.0);
/// # Ok::<(), dunefield::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Dispersion {
    kernel: Kernel,
    /// `K = τ0 dqs/dτ`, kg m⁻¹ s⁻¹.
    k_tau: f64,
    /// `ρs α w`, kg m⁻¹ s⁻¹ (the slope term's flux per unit slope).
    k_slope: f64,
    /// Saturation length, m.
    ls: f64,
    rho_sand: f64,
    /// Saturated flux, kg m⁻¹ s⁻¹.
    qs: f64,
}

impl Dispersion {
    /// The dispersion relation at shear velocity `u_star` (m s⁻¹, above the threshold) for the
    /// given shear and saltation parameters and bulk sand density `rho_sand` (kg m⁻³).
    ///
    /// # Errors
    /// [`Error::BadParameter`] for `u_star` at or below the threshold, or bad parameters.
    pub fn new(
        u_star: f64,
        shear: &ShearParams,
        saltation: &SaltationParams,
        rho_sand: f64,
    ) -> Result<Self, Error> {
        positive("rho_sand", rho_sand)?;
        // First, so that a bad threshold is reported as itself, not as a u* below it.
        saltation.validate()?;
        if !(u_star.is_finite() && u_star > saltation.u_star_t) {
            return Err(Error::param(
                "u_star",
                u_star,
                "finite and above the threshold u_star_t (no transport below it)",
            ));
        }
        let s = saturated(u_star, saltation)?;
        // dqs/du* by a central difference of the flat-bed flux law (relative step 1e-5: the
        // error is O(1e-10) relative, far below what any use of σ needs).
        let du = 1e-5 * u_star;
        let qp = saturated(u_star + du, saltation)?.q_s;
        let qm = saturated(u_star - du, saltation)?.q_s;
        let dq_du = (qp - qm) / (2.0 * du);
        // τ0 = ρair u*², so τ0 dqs/dτ = (u*/2) dqs/du*.
        let k_tau = 0.5 * u_star * dq_du;
        let w = s.v_eff - s.u_s;
        Ok(Dispersion {
            kernel: Kernel::new(shear)?,
            k_tau,
            k_slope: s.rho_s * saltation.alpha * w,
            ls: s.l_s,
            rho_sand,
            qs: s.q_s,
        })
    }

    /// `σ(k)` (s⁻¹) for the angular wavenumber `k` (rad m⁻¹) along the wind.
    pub fn sigma(&self, k: f64) -> Complex64 {
        self.sigma_with_gain(k, 1.0)
    }

    /// `σ(k)` when the shear perturbation is multiplied by `gain` (a low-pass filter's transfer
    /// at `k`; 1 = unfiltered, 0 = no shear perturbation: only the slope term is left).
    pub fn sigma_with_gain(&self, k: f64, gain: f64) -> Complex64 {
        if k == 0.0 {
            return Complex64::new(0.0, 0.0);
        }
        let (a, _) = self.kernel.eval(k, 0.0);
        let ik = Complex64::new(0.0, k);
        -ik * (a * gain * self.k_tau - ik * self.k_slope) / (self.rho_sand * (1.0 + ik * self.ls))
    }

    /// Growth rate `Re σ(k)`, s⁻¹.
    pub fn growth_rate(&self, k: f64) -> f64 {
        self.sigma(k).re
    }

    /// Migration speed `−Im σ(k) / k` of the mode, m s⁻¹ (positive downwind).
    pub fn celerity(&self, k: f64) -> f64 {
        -self.sigma(k).im / k
    }

    /// The saturation length `ls` of the flat bed, m.
    pub fn saturation_length(&self) -> f64 {
        self.ls
    }

    /// The saturated flux of the flat bed, kg m⁻¹ s⁻¹.
    pub fn saturated_flux(&self) -> f64 {
        self.qs
    }

    /// The neutral wavelength `λc = 2π/kc` (m), where `Re σ(kc) = 0`: longer waves grow,
    /// shorter ones decay. Found by bisection to 1e-12 relative.
    ///
    /// # Errors
    /// [`Error::NotConverged`] if no sign change of the growth rate is found between 1 mm and
    /// 100 km wavelengths.
    pub fn neutral_wavelength(&self) -> Result<f64, Error> {
        // Scan from short to long waves for the first change from decay to growth.
        let (mut lo, mut hi) = (None, None);
        let mut prev = 2.0 * std::f64::consts::PI / 1e-3;
        let steps = 400;
        for n in 1..=steps {
            let lambda = 1e-3 * (1e8f64).powf(n as f64 / steps as f64);
            let k = 2.0 * std::f64::consts::PI / lambda;
            if self.growth_rate(prev) <= 0.0 && self.growth_rate(k) > 0.0 {
                lo = Some(k); // growing
                hi = Some(prev); // decaying
                break;
            }
            prev = k;
        }
        let (Some(mut grow), Some(mut decay)) = (lo, hi) else {
            return Err(Error::NotConverged {
                component: "stability",
                iterations: steps,
                residual: f64::NAN,
            });
        };
        for _ in 0..200 {
            let mid = 0.5 * (grow + decay);
            if self.growth_rate(mid) > 0.0 {
                grow = mid;
            } else {
                decay = mid;
            }
            if (decay - grow).abs() <= 1e-13 * grow {
                break;
            }
        }
        Ok(2.0 * std::f64::consts::PI / (0.5 * (grow + decay)))
    }

    /// The wavelength of fastest growth (m), maximising `Re σ` over the growing band by a
    /// golden-section search on `ln k`.
    ///
    /// # Errors
    /// As [`Dispersion::neutral_wavelength`].
    pub fn fastest_growing_wavelength(&self) -> Result<f64, Error> {
        let kc = 2.0 * std::f64::consts::PI / self.neutral_wavelength()?;
        // The maximum lies between kc/1000 and kc (Re σ > 0 there, → 0 at both ends).
        let (mut a, mut b) = ((kc / 1000.0).ln(), kc.ln());
        let r = 0.5 * (5f64.sqrt() - 1.0);
        let f = |x: f64| -self.growth_rate(x.exp());
        let mut c = b - r * (b - a);
        let mut d = a + r * (b - a);
        for _ in 0..200 {
            if f(c) < f(d) {
                b = d;
            } else {
                a = c;
            }
            c = b - r * (b - a);
            d = a + r * (b - a);
            if (b - a).abs() < 1e-12 {
                break;
            }
        }
        Ok(2.0 * std::f64::consts::PI / (0.5 * (a + b)).exp())
    }
}
