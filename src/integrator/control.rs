//! The adaptive, state-dependent step: [`SpectralControl`].

use std::sync::Arc;

use ndarray::Array2;
use num_complex::Complex64;
use realfft::{RealFftPlanner, RealToComplex};

use super::{Scheme, largest_passing};
use crate::error::{Error, positive};
use crate::state::Grid;

/// Parameters of the adaptive step ([`SpectralControl`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct StepControl {
    /// Relative error per step allowed in the linearised change of the present surface
    /// (dimensionless, > 0). Default 0.005: for a single travelling mode it allows
    /// `|σ dt| ≤ 0.49` with SSP-RK3, the bound the flat-bed estimate sets at the neutral
    /// wavelength.
    pub tolerance: f64,
    /// Largest growth of the step from one step to the next, > 1. Default 1.5.
    pub max_growth: f64,
}

impl Default for StepControl {
    fn default() -> Self {
        StepControl {
            tolerance: 0.005,
            max_growth: 1.5,
        }
    }
}

impl StepControl {
    /// Checks the parameters.
    ///
    /// # Errors
    /// [`Error::BadParameter`] naming the first bad value.
    pub fn validate(&self) -> Result<(), Error> {
        positive("tolerance", self.tolerance)?;
        if !(self.max_growth.is_finite() && self.max_growth > 1.0) {
            return Err(Error::param(
                "max_growth",
                self.max_growth,
                "finite and > 1",
            ));
        }
        Ok(())
    }
}

/// The adaptive, state-dependent step (`docs/notes/2026-12-time-stepping-log.md` §6): the accuracy
/// criterion of [`StepEstimate`](super::StepEstimate) applied to the modes the present surface
/// actually holds.
///
/// The flat-bed estimate holds every surface to the accuracy its fastest resolved unstable
/// modes need. A surface that holds little relief at those wavelengths (a field of mature
/// dunes, whose relief sits at wavelengths many times the neutral one) does not need it. The
/// control takes the power spectrum of the present surface along x, `P(k)` (summed over the
/// rows; on an open axis each row is detrended first, so the jump between its ends does not
/// leak into the short modes), and weighs each mode's one-step error by its share of the
/// surface's change:
///
/// ```text
/// r(dt)² = Σ_k P(k) |R(σ(k) dt) − e^{σ(k) dt}|²  /  Σ_k P(k) |e^{σ(k) dt} − 1|²
/// ```
///
/// with `σ(k)` the flat-bed dispersion relation (with the shear filter's gain) and `R` the
/// scheme's amplification. The proposed step is the largest `dt` with `r(dt) ≤ tolerance`,
/// at most `max_growth` times the previous step and at most the estimate's stability
/// ceiling `min(max_dt, safety · stable_dt)` — stability always holds for every resolved mode,
/// present or not. For a single mode `r ≈ |σ dt|³ / 24` (SSP-RK3).
///
/// The spectrum is linear theory applied to a nonlinear surface: a slip face's harmonics are
/// counted as if they were free bedforms of their wavelength, which makes the criterion
/// conservative for mature dunes. The proposal is kept in [`State::dt_next`](crate::State::dt_next), so
/// [`crate::Stepper::run_until`] follows it and a run resumed from a saved state repeats the
/// same steps.
pub struct SpectralControl {
    control: StepControl,
    scheme: Scheme,
    open_x: bool,
    sigma: Vec<Complex64>,
    power: Vec<f64>,
    row: Vec<f64>,
    spectrum: Vec<Complex64>,
    scratch: Vec<Complex64>,
    fft: Arc<dyn RealToComplex<f64>>,
}

impl std::fmt::Debug for SpectralControl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SpectralControl")
            .field("control", &self.control)
            .field("scheme", &self.scheme)
            .field("modes", &self.sigma.len())
            .finish()
    }
}

impl SpectralControl {
    /// The control for `scheme` on `grid`, with the flat-bed `dispersion` and the shear
    /// filter's gain, as `flat_bed` gives it for the wind it was last set to (as
    /// [`super::StepEstimate::new`]). The control keeps that dispersion relation: when the
    /// wind changes, an integrator renews its stability ceiling, not the control's modes.
    ///
    /// # Errors
    /// [`Error::BadParameter`] for a bad `control`.
    pub fn new(
        flat_bed: &dyn super::FlatBed,
        grid: &Grid,
        scheme: Scheme,
        control: StepControl,
    ) -> Result<Self, Error> {
        control.validate()?;
        let nx = grid.nx();
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(nx);
        let modes = nx / 2 + 1;
        let two_pi = 2.0 * std::f64::consts::PI;
        let sigma = (0..modes)
            .map(|n| {
                let k = two_pi * n as f64 / grid.length_x();
                if n == 0 {
                    Complex64::new(0.0, 0.0)
                } else {
                    flat_bed.sigma(k)
                }
            })
            .collect();
        Ok(SpectralControl {
            control,
            scheme,
            open_x: !grid.x_boundary().is_periodic(),
            sigma,
            power: vec![0.0; modes],
            row: vec![0.0; nx],
            spectrum: vec![Complex64::new(0.0, 0.0); modes],
            scratch: vec![Complex64::new(0.0, 0.0); fft.get_scratch_len()],
            fft,
        })
    }

    /// The parameters.
    pub fn control(&self) -> &StepControl {
        &self.control
    }

    /// Takes the power spectrum of `h` (shape `(ny, nx)` of the grid given to `new`).
    fn measure(&mut self, h: &Array2<f64>) {
        self.power.fill(0.0);
        let nx = self.row.len();
        for row in h.rows() {
            for (r, &v) in self.row.iter_mut().zip(row) {
                *r = v;
            }
            if self.open_x && nx > 1 {
                let (first, last) = (self.row[0], self.row[nx - 1]);
                let slope = (last - first) / (nx - 1) as f64;
                for (i, r) in self.row.iter_mut().enumerate() {
                    *r -= first + slope * i as f64;
                }
            }
            // The lengths were fixed in `new`; the transform cannot fail.
            let _ =
                self.fft
                    .process_with_scratch(&mut self.row, &mut self.spectrum, &mut self.scratch);
            for (p, c) in self.power.iter_mut().zip(&self.spectrum) {
                *p += c.norm_sqr();
            }
        }
        self.power[0] = 0.0;
    }

    /// `r(dt)` on the last measured spectrum.
    fn ratio(&self, dt: f64) -> f64 {
        let (mut err, mut change) = (0.0, 0.0);
        for (&p, &s) in self.power.iter().zip(&self.sigma) {
            if p > 0.0 {
                let z = s * dt;
                let exact = z.exp();
                err += p * (self.scheme.amplification(z) - exact).norm_sqr();
                change += p * (exact - 1.0).norm_sqr();
            }
        }
        if err == 0.0 {
            0.0
        } else if change > 0.0 {
            (err / change).sqrt()
        } else {
            f64::INFINITY
        }
    }

    /// The step for the surface `h` after a step of `previous` seconds: the largest `dt` up to
    /// `min(ceiling, max_growth · previous)` with `r(dt) ≤ tolerance` (to 1 %), and at least
    /// `previous / max_growth` unless the ceiling is lower, s.
    pub fn propose(&mut self, h: &Array2<f64>, previous: f64, ceiling: f64) -> f64 {
        self.measure(h);
        let hi = ceiling.min(self.control.max_growth * previous);
        let lo = (previous / self.control.max_growth).min(hi);
        let tol = self.control.tolerance;
        largest_passing(lo, hi, 1.01, |dt| self.ratio(dt) <= tol)
    }
}
