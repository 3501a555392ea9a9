//! Time integration of the transport chain: explicit Runge–Kutta schemes in flux form, and the
//! step-size estimate that goes with them (DESIGN §2.4 "Time step"; analysis in
//! `docs/time_stepping.md`).
//!
//! The transport chain (separation bubble → shear → saltation) maps a surface `h` to face
//! fluxes `q(h)`; the surface update turns fluxes into `∂h/∂t = −div q / ρsand`. A Runge–Kutta
//! step evaluates the chain at a few stage surfaces and applies **one** flux-form update with
//! the weighted mean of the stage fluxes, so mass is conserved exactly whatever the scheme:
//!
//! ```text
//! RK4 (classical):      q0 = q(h),  h1 = h − dt div(q0/2) / ρ
//!                       q1 = q(h1), h2 = h − dt div(q1/2) / ρ
//!                       q2 = q(h2), h3 = h − dt div q2 / ρ
//!                       q3 = q(h3), h' = h − dt div(q0/6 + q1/3 + q2/3 + q3/6) / ρ
//!
//! SSP-RK3 (Shu–Osher):  q0 = q(h),  h1 = h − dt div q0 / ρ
//!                       q1 = q(h1), h2 = h − dt div((q0 + q1)/4) / ρ
//!                       q2 = q(h2), h' = h − dt div(q0/6 + q1/6 + 2 q2/3) / ρ
//! ```
//!
//! The standard model uses SSP-RK3. RK4's steps are about twice as long for the same accuracy
//! criterion (about 1.5× fewer chain evaluations per simulated day), but on a dune at dx = 1 m
//! it is the less accurate of the two; at dx = 2 m and u* = 0.4 m/s it is the cheaper choice
//! (`docs/time_stepping.md` §8).
//!
//! The stage surfaces are limited like the final one (never below the ground). Avalanches are
//! an instantaneous relaxation and run after the step, outside the integrator.

use std::sync::Arc;

use ndarray::Array2;
use num_complex::Complex64;
use realfft::{RealFftPlanner, RealToComplex};

use crate::error::{Error, positive};
use crate::model::{Field, Model, StepInfo};
use crate::stability::Dispersion;
use crate::surface::{Exner, Grid, State};

/// An explicit Runge–Kutta scheme for the transport chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheme {
    /// Forward Euler: one chain evaluation per step, first order. Amplifies every travelling
    /// mode (`|1 + iθ| > 1`): for reference and tests only.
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
    /// `O(|σ dt|⁴)`, so the accuracy criterion allows longer steps (`docs/time_stepping.md`
    /// §8). Not strong-stability-preserving; its stage weights are all non-negative, so stage
    /// surfaces are formed and limited as for the other schemes.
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
    fn weights(self) -> &'static [&'static [f64]] {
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

/// How the step size is chosen: the accuracy and stability criteria of
/// `docs/time_stepping.md`, evaluated on the dispersion relation of the flat bed.
#[derive(Debug, Clone, PartialEq)]
pub struct StepPolicy {
    /// Largest step, s.
    pub max_dt: f64,
    /// Relative error allowed per mode in the growth rate and in the migration speed, over the
    /// accuracy band (default 1 %).
    pub tolerance: f64,
    /// The accuracy band, in multiples of the neutral wavelength (default 2 to 10).
    pub band: (f64, f64),
    /// Fraction of the largest linearly stable step that is used (default 0.8).
    pub safety: f64,
    /// The growth rate is also held from this multiple of the neutral wavelength up to the band
    /// (default 1.2), to three times the tolerance and relative to the growth rate at the band's
    /// short end: this keeps the neutral wavelength in place (`docs/time_stepping.md` §4).
    pub growth_from: f64,
    /// The deposit condition (`docs/time_stepping.md` §7), `Some(c)`: the sand a step carries
    /// into one cell across a face, `|q| dt / (ρsand d)` (m, `d` = dx or dy), is at most `c`
    /// times the drop of one cell of a slip face at the angle of repose, `tan θ · d`:
    /// `dt ≤ c · tan θ · ρsand · d² / max |q|` on each axis. Where a brink feeds a separation
    /// bubble all of that sand lands in the first cell of the bubble, and a dune lags behind the
    /// converged solution by about 1 % of its migration per unit of `q dt / (ρsand tan θ d²)`
    /// (a single dune at u* = 0.4 m/s; a mature field at u* = 0.5 m/s and dx = 1 m loses 1.4 %
    /// of a year's migration with the default, 0.4 % with 0.4, `docs/time_stepping.md` §9).
    /// The condition depends on the fluxes of the present surface, so the integrator applies it
    /// ([`Integrator::proposed_dt`]), not [`StepEstimate`]; it shortens the step as `d²`, so it
    /// binds on fine grids (measured: dx ≤ 1 m at u* = 0.4–0.45 m/s, not at dx = 2 m).
    /// Default `Some(1.0)`; `None` switches it off.
    pub deposit_limit: Option<f64>,
}

impl Default for StepPolicy {
    fn default() -> Self {
        StepPolicy {
            max_dt: 24.0 * 3600.0,
            tolerance: 0.01,
            band: (2.0, 10.0),
            safety: 0.8,
            growth_from: 1.2,
            deposit_limit: Some(1.0),
        }
    }
}

impl StepPolicy {
    fn validate(&self) -> Result<(), Error> {
        positive("max_dt", self.max_dt)?;
        positive("tolerance", self.tolerance)?;
        positive("band.0", self.band.0)?;
        if !(self.growth_from.is_finite()
            && self.growth_from >= 1.0
            && self.growth_from <= self.band.0)
        {
            return Err(Error::param(
                "growth_from",
                self.growth_from,
                "in [1, band.0]",
            ));
        }
        if !(self.band.1.is_finite() && self.band.1 > self.band.0) {
            return Err(Error::param("band.1", self.band.1, "finite and > band.0"));
        }
        if !(self.safety > 0.0 && self.safety <= 1.0) {
            return Err(Error::param("safety", self.safety, "in (0, 1]"));
        }
        if let Some(c) = self.deposit_limit {
            positive("deposit_limit", c)?;
        }
        Ok(())
    }
}

/// The step-size estimate of a scheme on a grid, from the flat-bed dispersion relation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepEstimate {
    /// Largest step whose amplification of every resolved decaying mode is ≤ 1, s.
    pub stable_dt: f64,
    /// Largest step that keeps the migration speed of every mode of the accuracy band, and the
    /// growth rate of every mode from the neutral wavelength to the band's long end, within the
    /// tolerance (growth errors relative to the larger of the mode's own growth rate and that at
    /// the band's short end), s.
    pub accurate_dt: f64,
    /// The step used: `min(max_dt, accurate_dt, safety · stable_dt)`, s.
    pub dt: f64,
    /// The longest step an adaptive step ([`SpectralControl`]) may take:
    /// `min(max_dt, safety · stable_dt)`, s.
    pub ceiling_dt: f64,
    /// Neutral wavelength of the flat bed, m.
    pub neutral_wavelength: f64,
}

impl StepEstimate {
    /// Evaluates the criteria for `scheme` on `grid`. `shear_gain(k)` is the factor (in
    /// `[0, 1]`) by which the shear model's low-pass filter multiplies the perturbation at
    /// wavenumber `k` (1 without a filter).
    ///
    /// # Errors
    /// [`Error::NotConverged`] if the dispersion relation has no neutral wavelength.
    pub fn new(
        dispersion: &Dispersion,
        grid: &Grid,
        scheme: Scheme,
        policy: &StepPolicy,
        shear_gain: impl Fn(f64) -> f64,
    ) -> Result<Self, Error> {
        policy.validate()?;
        let neutral = dispersion.neutral_wavelength()?;
        let two_pi = 2.0 * std::f64::consts::PI;
        // Resolved wavenumbers: from the domain length (at least the padded 2× of an open
        // axis) up to the grid Nyquist, sampled densely on a log scale.
        let k_min = two_pi / (2.0 * grid.length_x());
        let k_max = std::f64::consts::PI / grid.dx();
        let samples = 600;
        let ks = (0..=samples).map(|n| k_min * (k_max / k_min).powf(n as f64 / samples as f64));
        let sigmas: Vec<(f64, Complex64)> = ks
            .map(|k| (k, dispersion.sigma_with_gain(k, shear_gain(k))))
            .collect();

        // Stability: |R(σ dt)| ≤ 1 for every decaying mode (bisection on dt, in log space).
        let unstable_at = |dt: f64| {
            sigmas
                .iter()
                .any(|&(_, s)| s.re <= 0.0 && scheme.amplification(s * dt).norm() > 1.0 + 1e-12)
        };
        let stable_dt = largest_passing(1.0, 1e9, 1.001, |dt| !unstable_at(dt));

        // Accuracy: growth rate and celerity from ln R(σ dt) / dt: the celerity over the band,
        // the growth rate from the neutral wavelength to the band's long end. Growth errors are
        // measured against the larger of the mode's own growth rate and the growth rate at the
        // band's short end (2 λc by default), so the neutral wavelength stays in place too.
        let (k_lo, k_hi) = (
            two_pi / (policy.band.1 * neutral),
            two_pi / (policy.band.0 * neutral),
        );
        let k_neutral = two_pi / (policy.growth_from * neutral);
        let band: Vec<(f64, Complex64)> = (0..=150)
            .map(|n| k_lo * (k_neutral / k_lo).powf(n as f64 / 150.0))
            .filter(|&k| k >= k_min && k <= k_max)
            .map(|k| (k, dispersion.sigma_with_gain(k, shear_gain(k))))
            .collect();
        let growth_scale = dispersion.sigma_with_gain(k_hi, shear_gain(k_hi)).re.abs();
        let accurate = |dt: f64| {
            band.iter().all(|&(k, s)| {
                let rate = scheme.amplification(s * dt).ln() / dt;
                // Near-neutral modes (shorter than the band) get three times the tolerance.
                let tol = if k > k_hi * (1.0 + 1e-12) {
                    3.0 * policy.tolerance
                } else {
                    policy.tolerance
                };
                let growth_ok = (rate.re - s.re).abs() <= tol * s.re.abs().max(growth_scale);
                // Celerity: over the band itself (the near-neutral modes only need their growth).
                let celerity_ok = k > k_hi * (1.0 + 1e-12)
                    || (rate.im - s.im).abs() <= policy.tolerance * s.im.abs();
                growth_ok && celerity_ok
            })
        };
        let accurate_dt = largest_passing(1.0, 1e9, 1.001, accurate);
        let ceiling_dt = policy.max_dt.min(policy.safety * stable_dt);
        let dt = ceiling_dt.min(accurate_dt);
        Ok(StepEstimate {
            stable_dt,
            accurate_dt,
            dt,
            ceiling_dt,
            neutral_wavelength: neutral,
        })
    }
}

/// Parameters of the adaptive step ([`SpectralControl`]).
#[derive(Debug, Clone, Copy, PartialEq)]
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

/// The adaptive, state-dependent step (`docs/time_stepping.md` §5): the accuracy criterion of
/// [`StepEstimate`] applied to the modes the present surface actually holds.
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
/// conservative for mature dunes. The proposal is kept in [`State::dt_next`], so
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
    /// filter's gain `shear_gain(k)` (as [`StepEstimate::new`]).
    ///
    /// # Errors
    /// [`Error::BadParameter`] for a bad `control`.
    pub fn new(
        dispersion: &Dispersion,
        grid: &Grid,
        scheme: Scheme,
        control: StepControl,
        shear_gain: impl Fn(f64) -> f64,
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
                    dispersion.sigma_with_gain(k, shear_gain(k))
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

/// Largest `dt` in `[lo, hi]` for which `pass(dt)` holds, assuming `pass` holds below some
/// threshold and fails above it: `hi` if it passes, `lo` if even `lo` fails, else a bisection in
/// log space until the bracket is narrower than the factor `resolution` (> 1).
fn largest_passing(lo: f64, hi: f64, resolution: f64, pass: impl Fn(f64) -> bool) -> f64 {
    let (mut lo, mut hi) = (lo, hi);
    if !pass(lo) {
        return lo;
    }
    if pass(hi) {
        return hi;
    }
    while hi / lo > resolution {
        let mid = (lo * hi).sqrt();
        if pass(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// A Runge–Kutta integrator for a transport chain: the components that compute the face
/// fluxes from the surface (e.g. bubble → shear → saltation), and the surface update.
///
/// Usable from a hand-written loop ([`Integrator::advance`]) and as a [`Model`]. The stage
/// surfaces are evaluated on a scratch copy of the state made once in [`Integrator::new`]; the
/// state itself sees the chain evaluated at the start of the step (its `tau`, `h_sep`, `bubble`,
/// `rho`, `u` are those of stage 0) and, in `qx`, `qy`, the weighted fluxes actually applied.
pub struct Integrator {
    grid: Grid,
    chain: Vec<Box<dyn Model>>,
    exner: Exner,
    scheme: Scheme,
    estimate: Option<StepEstimate>,
    control: Option<SpectralControl>,
    allow_unstable: bool,
    /// `c · tan θ · ρsand` of the deposit condition ([`StepPolicy::deposit_limit`]).
    deposit: Option<f64>,
    relaxation: Option<Box<dyn Model>>,
    stage: State,
    stage_qx: Vec<Array2<f64>>,
    stage_qy: Vec<Array2<f64>>,
}

impl Integrator {
    /// An integrator of `scheme` for the flux `chain` (run in order on each stage surface; the
    /// last must write the face fluxes) followed by the surface update `exner`, on `grid`.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if the chain is empty.
    pub fn new(
        grid: &Grid,
        chain: Vec<Box<dyn Model>>,
        exner: Exner,
        scheme: Scheme,
    ) -> Result<Self, Error> {
        if !chain.iter().any(|m| m.writes().contains(&Field::Flux)) {
            return Err(Error::param(
                "chain",
                chain.len() as f64,
                "a chain with a component that writes the face fluxes",
            ));
        }
        let stage = State::flat(grid, 0.0)?;
        let n = scheme.stages();
        Ok(Integrator {
            grid: *grid,
            chain,
            exner,
            scheme,
            estimate: None,
            control: None,
            allow_unstable: false,
            deposit: None,
            relaxation: None,
            stage_qx: vec![Array2::zeros(grid.x_faces_shape()); n],
            stage_qy: vec![Array2::zeros(grid.y_faces_shape()); n],
            stage,
        })
    }

    /// Sets the step-size estimate that [`Model::stable_dt`] reports and that a fixed `dt` is
    /// checked against.
    pub fn with_estimate(mut self, estimate: StepEstimate) -> Self {
        self.estimate = Some(estimate);
        self
    }

    /// Makes the step adaptive: after every step the integrator proposes the next one from the
    /// present surface ([`SpectralControl`]) in [`State::dt_next`], which
    /// [`Model::stable_dt`] reports. Without an estimate ([`Integrator::with_estimate`]) the
    /// steps are not held below a stability ceiling.
    pub fn with_control(mut self, control: SpectralControl) -> Self {
        self.control = Some(control);
        self
    }

    /// The adaptive control, if one was set.
    pub fn control(&self) -> Option<&SpectralControl> {
        self.control.as_ref()
    }

    /// Adds the deposit condition of [`StepPolicy::deposit_limit`] to the proposed step:
    /// `dt ≤ courant · tan_repose · ρsand · d² / max |q|` on each axis (`d` = dx or dy, ρsand
    /// that of the surface update, `q` the fluxes the last step applied, `state.qx` and
    /// `state.qy`).
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `courant` or `tan_repose` is not finite and positive.
    pub fn with_deposit_limit(mut self, courant: f64, tan_repose: f64) -> Result<Self, Error> {
        positive("deposit_limit", courant)?;
        positive("tan_repose", tan_repose)?;
        self.deposit = Some(courant * tan_repose * self.exner.rho_sand());
        Ok(self)
    }

    /// The longest step the deposit condition ([`Integrator::with_deposit_limit`]) allows for
    /// the fluxes in `state`, s: infinite without the condition, and on an axis without flux
    /// (e.g. before the first step).
    pub fn deposit_dt(&self, state: &State) -> f64 {
        let Some(k) = self.deposit else {
            return f64::INFINITY;
        };
        let along = |d: f64, q: &Array2<f64>| {
            let q_max = q.iter().fold(0.0f64, |m, &q| m.max(q.abs()));
            if q_max > 0.0 {
                k * d * d / q_max
            } else {
                f64::INFINITY
            }
        };
        along(self.grid.dx(), &state.qx).min(along(self.grid.dy(), &state.qy))
    }

    /// The step this integrator proposes for `state`: without a control, the estimate's `dt`;
    /// with one, `state.dt_next` (before the first step, the estimate's `dt`) held below the
    /// estimate's `ceiling_dt`; in both cases at most the deposit condition's
    /// [`Integrator::deposit_dt`]. `None` without an estimate or a proposal.
    pub fn proposed_dt(&self, state: &State) -> Option<f64> {
        let dt = match (&self.control, self.estimate, state.dt_next) {
            (Some(_), Some(e), Some(next)) => Some(next.min(e.ceiling_dt)),
            (Some(_), None, next) => next,
            (_, Some(e), _) => Some(e.dt),
            (None, None, _) => None,
        };
        dt.map(|dt| dt.min(self.deposit_dt(state)))
    }

    /// Applies an instantaneous relaxation (e.g. [`crate::avalanche::Bouchaud`]) to every
    /// intermediate stage surface, so that the chain is never evaluated on a surface steeper
    /// than the angle of repose (the sand a stage deposits at a brink is carried down the slip
    /// face before the next stage sees it). The final surface is not relaxed here: keep the
    /// relaxation after the integrator in the chain.
    pub fn with_stage_relaxation(mut self, relaxation: Box<dyn Model>) -> Self {
        self.relaxation = Some(relaxation);
        self
    }

    /// Allows steps longer than the stable estimate (for tests and experiments).
    pub fn allow_unstable(mut self, allow: bool) -> Self {
        self.allow_unstable = allow;
        self
    }

    /// The scheme.
    pub fn scheme(&self) -> Scheme {
        self.scheme
    }

    /// The step-size estimate, if one was set.
    pub fn estimate(&self) -> Option<&StepEstimate> {
        self.estimate.as_ref()
    }

    /// The components of the flux chain, in order (to adjust parameters between steps).
    pub fn chain_mut(&mut self) -> &mut [Box<dyn Model>] {
        &mut self.chain
    }

    /// Advances `state` by one step of `dt` seconds.
    ///
    /// # Errors
    /// [`Error::BadTimeStep`]; [`Error::UnstableTimeStep`] if `dt` exceeds the stable estimate
    /// and [`Integrator::allow_unstable`] was not set; or the first error of a component (the
    /// surface `h` of `state` is then unchanged) — [`Error::NonFiniteInStep`] naming the chain
    /// component that wrote a non-finite value into a field it declares.
    pub fn advance(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::BadTimeStep { dt });
        }
        if let Some(e) = &self.estimate {
            let limit = e.stable_dt;
            if dt > limit * (1.0 + 1e-9) && !self.allow_unstable {
                return Err(Error::UnstableTimeStep { dt, limit });
            }
        }
        self.grid.ensure_same(state.grid())?;
        state.check_shapes()?;
        let mut info = StepInfo::default();
        let stages = self.scheme.stages();
        for (s, w) in self.scheme.weights().iter().enumerate() {
            // Evaluate the chain on stage surface s (stage 0 is the state itself).
            let target = if s == 0 { &mut *state } else { &mut self.stage };
            for model in &mut self.chain {
                let i = model.step(target, dt)?;
                crate::model::check_written(model.as_ref(), target)?;
                info.iterations += i.iterations;
                info.residual = info.residual.max(i.residual);
            }
            if s == 0 {
                self.stage_qx[s].assign(&target.qx);
                self.stage_qy[s].assign(&target.qy);
            } else {
                // On the scratch state, keep the stage fluxes by swapping buffers instead of
                // copying: its fluxes are overwritten by `combine` before anything reads them.
                std::mem::swap(&mut self.stage_qx[s], &mut target.qx);
                std::mem::swap(&mut self.stage_qy[s], &mut target.qy);
            }
            if s + 1 < stages {
                // Next stage surface: h − dt div(Σ w q) / ρ, on the scratch state (the ground
                // and inflow are copied once per step unless a stage component writes them).
                self.stage.h.assign(&state.h);
                if s == 0 || self.stages_write_inputs() {
                    self.stage.ground.assign(&state.ground);
                    self.stage.inflow.assign(&state.inflow);
                }
                self.stage.time = state.time;
                combine(&mut self.stage.qx, &self.stage_qx[..=s], w);
                combine(&mut self.stage.qy, &self.stage_qy[..=s], w);
                self.exner.update(&mut self.stage, dt)?;
                if let Some(relax) = &mut self.relaxation {
                    relax.step(&mut self.stage, dt)?;
                }
            } else {
                combine(&mut state.qx, &self.stage_qx[..=s], w);
                combine(&mut state.qy, &self.stage_qy[..=s], w);
                let applied = self.exner.update(state, dt)?;
                info.ledger = applied.ledger;
                info.cells_limited = applied.cells_limited;
            }
        }
        if let Some(control) = &mut self.control {
            let ceiling = self.estimate.map_or(f64::INFINITY, |e| e.ceiling_dt);
            state.dt_next = Some(control.propose(&state.h, dt, ceiling));
        }
        Ok(info)
    }
}

impl Integrator {
    /// Whether a component run on the stage surfaces writes the ground or the inflow.
    fn stages_write_inputs(&self) -> bool {
        self.chain
            .iter()
            .map(|m| &**m)
            .chain(self.relaxation.as_deref())
            .any(|m| {
                m.writes()
                    .iter()
                    .any(|f| matches!(f, Field::Ground | Field::Inflow))
            })
    }
}

/// `out = Σ w[s] q[s]`.
fn combine(out: &mut Array2<f64>, q: &[Array2<f64>], w: &[f64]) {
    out.fill(0.0);
    // A zero weight (RK4's stage rows) adds ±0 to every face: skipped, the same bits (the
    // fluxes are finite: the saltation and the surface update refuse any other).
    for (qs, &ws) in q.iter().zip(w).filter(|&(_, &ws)| ws != 0.0) {
        out.scaled_add(ws, qs);
    }
}

impl Model for Integrator {
    fn name(&self) -> &'static str {
        "integrator"
    }
    fn reads(&self) -> &'static [Field] {
        &[Field::Surface, Field::Ground, Field::Inflow]
    }
    fn writes(&self) -> &'static [Field] {
        &[Field::Surface, Field::Envelope, Field::Shear, Field::Flux]
    }
    fn init(&mut self, state: &State) -> Result<(), Error> {
        self.grid.ensure_same(state.grid())?;
        for model in &mut self.chain {
            model.init(state)?;
        }
        if let Some(relax) = &mut self.relaxation {
            relax.init(state)?;
        }
        self.exner.init(state)
    }
    fn step(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
        self.advance(state, dt)
    }
    fn stable_dt(&self, state: &State) -> Option<f64> {
        self.proposed_dt(state)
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
    fn weights_are_consistent() {
        // Each final row sums to 1 (consistency) and there is one row per stage.
        for scheme in SCHEMES {
            let w = scheme.weights();
            assert_eq!(w.len(), scheme.stages());
            assert!((w.last().unwrap().iter().sum::<f64>() - 1.0).abs() < 1e-15);
        }
    }
}
