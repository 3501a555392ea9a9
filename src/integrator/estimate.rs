//! The step-size estimate from a flat bed's dispersion relation: the accuracy and stability
//! criteria of [`StepPolicy`], evaluated by [`StepEstimate`].

use num_complex::Complex64;

use super::Scheme;
use crate::error::{Error, positive};
use crate::state::{Grid, Wind};

/// The linear response of a flat sand bed in saturated transport to a small sinusoid
/// `e^{ikx}`: the dispersion relation `σ(k)` (s⁻¹) that the step estimate is built from, for
/// the wind it was last set to. The time stepping knows nothing else of the physics;
/// [`crate::standard::StandardFlatBed`] gives the paper's model's.
pub trait FlatBed: Send {
    /// Sets the wind. Returns `Ok(false)` if no sand moves under it (e.g. below the transport
    /// threshold): every step is then stable and accurate.
    ///
    /// # Errors
    /// The model's own failure to linearise.
    fn set_wind(&mut self, wind: &Wind) -> Result<bool, Error>;

    /// `σ(k)` at angular wavenumber `k` (rad m⁻¹) for the wind last set: `Re σ` the growth
    /// rate, `−Im σ / k` the migration speed. Includes whatever the model does to short waves
    /// (e.g. a shear filter's gain).
    fn sigma(&self, k: f64) -> Complex64;

    /// The neutral wavelength (m) for the wind last set: where `Re σ` changes sign.
    ///
    /// # Errors
    /// [`Error::NotConverged`] if there is none.
    fn neutral_wavelength(&self) -> Result<f64, Error>;
}

/// Wavenumbers sampled for the stability criterion.
const SAMPLES: usize = 600;
/// Wavenumbers sampled for the accuracy criterion.
const BAND_SAMPLES: usize = 150;

/// How the step size is chosen: the accuracy and stability criteria of
/// `docs/time_stepping.md`, evaluated on the dispersion relation of the flat bed.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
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
    /// short end: this keeps the neutral wavelength in place
    /// (`docs/notes/2026-12-time-stepping-log.md` §4).
    pub growth_from: f64,
    /// The deposit condition (`docs/notes/2026-12-time-stepping-log.md` §7), `Some(c)`: the sand a
    /// step carries into one cell across a face, `|q| dt / (ρsand d)` (m, `d` = dx or dy), is at
    /// most `c` times the drop of one cell of a slip face at the angle of repose, `tan θ · d`:
    /// `dt ≤ c · tan θ · ρsand · d² / max |q|` on each axis. Where a brink feeds a separation
    /// bubble all of that sand lands in the first cell of the bubble, and a dune lags behind the
    /// converged solution by about 1 % of its migration per unit of `q dt / (ρsand tan θ d²)`
    /// (a single dune at u* = 0.4 m/s; a mature field at u* = 0.5 m/s and dx = 1 m loses 1.4 %
    /// of a year's migration with the default, 0.4 % with 0.4,
    /// `docs/notes/2026-12-time-stepping-log.md` §9). The condition depends on the fluxes of the
    /// present surface, so the integrator applies it
    /// ([`Integrator::proposed_dt`](super::Integrator::proposed_dt)), not [`StepEstimate`]; it
    /// shortens the step as `d²`, so it binds on fine grids (measured: dx ≤ 1 m at u* = 0.4–0.45
    /// m/s, not at dx = 2 m). Default `Some(1.0)`; `None` switches it off.
    #[cfg_attr(feature = "serde", serde(with = "crate::off"))]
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

/// How much of its migration a mature dune loses per unit of the deposit number
/// `|q| dt / (ρsand tan θ d²)` against a converged run (fraction per unit): a bound over the
/// lags measured on mature periodic fields over a year at u* = 0.4–0.5 m/s and dx = 1 m
/// (0.96–1.45 % at the default limit 1; `docs/time_stepping.md` §6), which
/// [`StepPolicy::for_migration`] turns a migration tolerance into a deposit limit with.
pub const MIGRATION_LAG_PER_DEPOSIT: f64 = 0.015;

impl StepPolicy {
    /// The default policy with the deposit condition set from a migration tolerance: the
    /// fraction of a year's migration a mature dune may lose against a converged run (e.g.
    /// `0.005` for 0.5 %). The deposit limit becomes `tolerance / MIGRATION_LAG_PER_DEPOSIT`
    /// ([`MIGRATION_LAG_PER_DEPOSIT`]); the default policy is `for_migration(0.015)`.
    ///
    /// The lag a step leaves grows with the deposit number, so this is the knob that trades
    /// speed for dune speed on grids where the condition binds (dx ≤ 1 m at u* = 0.4–0.5 m/s:
    /// each halving of the tolerance doubles the steps). On coarser grids the flat-bed estimate
    /// binds and the lag measured was at most 0.3 % whatever the tolerance. Measured to hold for
    /// tolerances of 0.5–1.5 %; below about 0.3 % the other errors of a step dominate
    /// (`docs/time_stepping.md` §6).
    ///
    /// ```
    /// use dunefield::integrator::StepPolicy;
    /// let p = StepPolicy::for_migration(0.005)?;
    /// assert!((p.deposit_limit.unwrap() - 1.0 / 3.0).abs() < 1e-12);
    /// assert_eq!(StepPolicy::for_migration(0.015)?, StepPolicy::default());
    /// # Ok::<(), dunefield::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `tolerance` is not finite and > 0.
    pub fn for_migration(tolerance: f64) -> Result<StepPolicy, Error> {
        positive("migration tolerance", tolerance)?;
        Ok(StepPolicy {
            deposit_limit: Some(tolerance / MIGRATION_LAG_PER_DEPOSIT),
            ..StepPolicy::default()
        })
    }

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
    /// The longest step an adaptive step ([`SpectralControl`](super::SpectralControl)) may take:
    /// `min(max_dt, safety · stable_dt)`, s.
    pub ceiling_dt: f64,
    /// Neutral wavelength of the flat bed, m.
    pub neutral_wavelength: f64,
}

impl StepEstimate {
    /// Evaluates the criteria for `scheme` on `grid` with the dispersion relation of
    /// `flat_bed` (for the wind it was last set to). Allocates nothing, so an integrator can
    /// renew the estimate whenever the wind changes.
    ///
    /// Both searches run from 1 s upwards; where even 1 s fails (a scheme that amplifies
    /// travelling modes, such as forward Euler), they continue downwards to 1 µs, and below
    /// that the estimate is an error: no step of a length worth taking is stable.
    ///
    /// # Errors
    /// [`Error::NotConverged`] if the dispersion relation has no neutral wavelength;
    /// [`Error::BadParameter`] for a bad policy or if no step of 1 µs or more is stable.
    pub fn new(
        flat_bed: &dyn FlatBed,
        grid: &Grid,
        scheme: Scheme,
        policy: &StepPolicy,
    ) -> Result<Self, Error> {
        Self::along(flat_bed, grid, 0.0, scheme, policy)
    }

    /// [`StepEstimate::new`] for a wind blowing towards `direction` (rad from +x towards +y):
    /// the modes along the wind, `k ŵ`, from the domain's length along the wind,
    /// `min(Lx / |cos θ|, Ly / |sin θ|)`, up to the grid's Nyquist wavenumber along it,
    /// `π / max(dx |cos θ|, dy |sin θ|)`. (`flat_bed` gives `σ(k)` for the wind it was set
    /// to, direction included.) With `direction = 0` this is [`StepEstimate::new`].
    ///
    /// # Errors
    /// As [`StepEstimate::new`]; [`Error::BadParameter`] for a non-finite `direction`.
    pub fn along(
        flat_bed: &dyn FlatBed,
        grid: &Grid,
        direction: f64,
        scheme: Scheme,
        policy: &StepPolicy,
    ) -> Result<Self, Error> {
        policy.validate()?;
        if !direction.is_finite() {
            return Err(Error::param("wind.direction", direction, "finite"));
        }
        let neutral = flat_bed.neutral_wavelength()?;
        let two_pi = 2.0 * std::f64::consts::PI;
        // Resolved wavenumbers along the wind: from the domain length (at least the padded 2×
        // of an open axis) up to the grid Nyquist, sampled densely on a log scale. Along an
        // axis exactly that axis's length and spacing.
        let (s, c) = if direction == 0.0 {
            (0.0, 1.0)
        } else {
            let (s, c) = direction.sin_cos();
            (s.abs(), c.abs())
        };
        let over = |length: f64, share: f64| {
            if share > 0.0 {
                length / share
            } else {
                f64::INFINITY
            }
        };
        let length = over(grid.length_x(), c).min(over(grid.length_y(), s));
        let k_min = two_pi / (2.0 * length);
        let k_max = std::f64::consts::PI / (grid.dx() * c).max(grid.dy() * s);
        let mut sigmas = [(0.0, Complex64::new(0.0, 0.0)); SAMPLES + 1];
        for (n, slot) in sigmas.iter_mut().enumerate() {
            let k = k_min * (k_max / k_min).powf(n as f64 / SAMPLES as f64);
            *slot = (k, flat_bed.sigma(k));
        }

        // Stability: |R(σ dt)| ≤ 1 for every decaying mode (bisection on dt, in log space).
        let unstable_at = |dt: f64| {
            sigmas
                .iter()
                .any(|&(_, s)| s.re <= 0.0 && scheme.amplification(s * dt).norm() > 1.0 + 1e-12)
        };
        let stable_dt = search(|dt| !unstable_at(dt), "stable_dt")?;

        // Accuracy: growth rate and celerity from ln R(σ dt) / dt: the celerity over the band,
        // the growth rate from the neutral wavelength to the band's long end. Growth errors are
        // measured against the larger of the mode's own growth rate and the growth rate at the
        // band's short end (2 λc by default), so the neutral wavelength stays in place too.
        let (k_lo, k_hi) = (
            two_pi / (policy.band.1 * neutral),
            two_pi / (policy.band.0 * neutral),
        );
        let k_neutral = two_pi / (policy.growth_from * neutral);
        let mut band = [(0.0, Complex64::new(0.0, 0.0)); BAND_SAMPLES + 1];
        let mut used = 0;
        for n in 0..=BAND_SAMPLES {
            let k = k_lo * (k_neutral / k_lo).powf(n as f64 / BAND_SAMPLES as f64);
            if k >= k_min && k <= k_max {
                band[used] = (k, flat_bed.sigma(k));
                used += 1;
            }
        }
        let band = &band[..used];
        let growth_scale = flat_bed.sigma(k_hi).re.abs();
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
        let accurate_dt = search(accurate, "accurate_dt")?;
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

    /// The estimate when no sand moves: every step up to `policy.max_dt` is stable and
    /// accurate.
    ///
    /// # Errors
    /// [`Error::BadParameter`] for a bad policy.
    pub fn at_rest(policy: &StepPolicy) -> Result<Self, Error> {
        policy.validate()?;
        Ok(StepEstimate {
            stable_dt: f64::INFINITY,
            accurate_dt: f64::INFINITY,
            dt: policy.max_dt,
            ceiling_dt: policy.max_dt,
            neutral_wavelength: f64::INFINITY,
        })
    }
}

/// The largest step in `[1 s, 1e9 s]` that passes, or, where 1 s fails, in `[1 µs, 1 s]`;
/// an error where even 1 µs fails.
fn search(pass: impl Fn(f64) -> bool, name: &'static str) -> Result<f64, Error> {
    if pass(1.0) {
        return Ok(largest_passing(1.0, 1e9, 1.001, pass));
    }
    if !pass(1e-6) {
        return Err(Error::param(
            name,
            1e-6,
            "a step of at least 1 µs that passes the criterion (the scheme amplifies the modes of this bed)",
        ));
    }
    Ok(largest_passing(1e-6, 1.0, 1.001, pass))
}

/// Largest `dt` in `[lo, hi]` for which `pass(dt)` holds, assuming `pass` holds below some
/// threshold and fails above it: `hi` if it passes, `lo` if even `lo` fails, else a bisection in
/// log space until the bracket is narrower than the factor `resolution` (> 1).
pub(crate) fn largest_passing(
    lo: f64,
    hi: f64,
    resolution: f64,
    pass: impl Fn(f64) -> bool,
) -> f64 {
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
