//! The standard model: the paper's chain, assembled from the public components with the
//! paper's defaults, as an open [`Stepper`] whose parts are named.
//!
//! ```text
//! boundary "constant influx" (open x only)
//!   → "integrator" [ "wind" → "bubble" → "shear" → "saltation" ; surface update ]
//!   → "avalanche"
//! ```
//!
//! Reach a part between steps by its type ([`Stepper::part_mut`], e.g.
//! `model.part_mut::<Steady2D>()`), replace one by name ([`Stepper::replace`], e.g. the
//! `"wind"` by a [`crate::forcing::WindSeries`]), or insert your own at the documented
//! insertion points:
//!
//! - [`AFTER_TRANSPORT`] (`"saltation"`): `model.insert_after(AFTER_TRANSPORT, cap)` puts a
//!   transport component (a flux cap, a vegetation filter) inside the transport chain, where
//!   it runs at every Runge–Kutta stage before the fluxes are applied;
//! - [`AFTER_RELAXATION`] (`"avalanche"`): `model.insert_after(AFTER_RELAXATION, source)` runs a
//!   relaxation or a source (a deposition, a sand trap) once per step after the avalanches.
//!
//! The pieces are also available alone ([`integrator`], [`avalanches`]) for a hand-written
//! loop that gives the stepper's results bit for bit.

/// The insertion point inside the transport chain: after the saltation, before the fluxes are
/// applied.
pub const AFTER_TRANSPORT: &str = "saltation";
/// The insertion point after the step's relaxation (the avalanches).
pub const AFTER_RELAXATION: &str = "avalanche";

use crate::avalanche::{AvalancheParams, Bouchaud};
use crate::boundary::ConstantInflux;
use crate::bubble::{Separation, SeparationParams};
use crate::error::{Error, non_negative, positive};
use crate::forcing::ConstantWind;
use crate::integrator::{
    FlatBed, Integrator, Scheme, SpectralControl, StepControl, StepEstimate, StepPolicy,
};
use crate::memory;
use crate::model::Model;
use crate::saltation::{SaltationParams, Steady2D};
use crate::shear::{Filter, ShearParams, WengFourier};
use crate::stability::Dispersion;
use crate::state::{Grid, State, Wind};
use crate::stepper::Stepper;
use crate::surface::{Exner, RHO_SAND};

/// Parameters of the standard model; `Default` gives the paper's set-up at u* = 0.45 m s⁻¹.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct StandardParams {
    /// Shear velocity of the undisturbed wind, m s⁻¹: the standard model's constant wind
    /// (its part `"wind"`, a [`ConstantWind`]), and the wind the shear filter's cutoff is
    /// set for.
    pub u_star: f64,
    /// Separation bubble.
    pub separation: SeparationParams,
    /// Shear stress.
    pub shear: ShearParams,
    /// Saltation.
    pub saltation: SaltationParams,
    /// Avalanches: the relaxation after every step.
    pub avalanche: AvalancheParams,
    /// Slope tolerance of the avalanche relaxation of the integrator's *stage* surfaces
    /// ([`AvalancheParams::tolerance`] of the stage relaxation; everything else as
    /// `avalanche`). The stage surfaces only feed the next stage's fluxes, and the surface a
    /// step ends with is relaxed to `avalanche.tolerance` whatever this is. Default
    /// [`STAGE_TOLERANCE`] (1e-2; measured against 1e-4 in
    /// `docs/notes/2026-12-time-stepping-log.md` §2).
    pub stage_tolerance: f64,
    /// Bulk density of the sand bed, kg m⁻³.
    pub rho_sand: f64,
    /// Time-integration scheme of the transport chain.
    pub scheme: Scheme,
    /// Step-size policy: the flat-bed estimate (the first step, and the stability ceiling of an
    /// adaptive step).
    pub policy: StepPolicy,
    /// Adaptive step ([`SpectralControl`] with these parameters): each step is chosen from the
    /// modes the present surface holds, below the policy's stability ceiling. Default `None`:
    /// the fixed, state-independent estimate of `policy` (on the surfaces measured so far the
    /// adaptive step was no longer, `docs/notes/2026-12-time-stepping-log.md` §6).
    #[cfg_attr(feature = "serde", serde(with = "crate::off"))]
    pub control: Option<StepControl>,
    /// Sand influx through an open x inlet, kg m⁻¹ s⁻¹ (ignored on a periodic x).
    pub influx: f64,
    /// Control of the stiff short modes: when `Some(f)`, the shear perturbation is low-passed
    /// at `f` times the flat bed's neutral wavelength ([`Filter::Cutoff`], order 16), replacing
    /// `shear.filter`; `None` keeps `shear.filter` as given. Default `Some(0.75)`: the factor is
    /// 0.993 at the neutral wavelength, so the unstable band is untouched, while the decaying
    /// modes shorter than 0.75 λc no longer limit the step (`docs/time_stepping.md`).
    #[cfg_attr(feature = "serde", serde(with = "crate::off"))]
    pub filter_fraction: Option<f64>,
    /// Allows fixed steps above the stable estimate (tests and experiments only).
    pub allow_unstable: bool,
}

/// Default slope tolerance of the standard model's stage relaxation
/// ([`StandardParams::stage_tolerance`]).
pub const STAGE_TOLERANCE: f64 = 1e-2;

/// Order of the standard model's shear low-pass ([`Filter::Cutoff`]).
pub const FILTER_ORDER: f64 = 16.0;

impl Default for StandardParams {
    fn default() -> Self {
        StandardParams {
            u_star: 0.45,
            separation: SeparationParams::default(),
            shear: ShearParams::default(),
            saltation: SaltationParams::default(),
            avalanche: AvalancheParams::default(),
            stage_tolerance: STAGE_TOLERANCE,
            rho_sand: RHO_SAND,
            scheme: Scheme::SspRk3,
            policy: StepPolicy::default(),
            control: None,
            influx: 0.0,
            filter_fraction: Some(0.75),
            allow_unstable: false,
        }
    }
}

/// The flat bed of the standard model: its dispersion relation ([`Dispersion`]) with the
/// shear filter's gain, for the wind it is set to — what the step estimate follows
/// ([`Integrator::with_flat_bed`]). The filter's cutoff stays the one set for
/// `params.u_star` ([`shear_params`]); only the transport's response changes with the wind.
#[derive(Debug, Clone)]
pub struct StandardFlatBed {
    shear: ShearParams,
    saltation: SaltationParams,
    rho_sand: f64,
    dx: f64,
    dy: f64,
    /// The direction of the wind last set, rad (the shear filter acts on the mode along it).
    direction: f64,
    dispersion: Option<Dispersion>,
}

impl StandardFlatBed {
    /// The flat bed of `params` on `grid`, set to the wind `params.u_star`.
    ///
    /// # Errors
    /// As [`shear_params`] and [`Dispersion::new`].
    pub fn new(grid: &Grid, params: &StandardParams) -> Result<Self, Error> {
        let mut bed = StandardFlatBed {
            shear: shear_params(params)?,
            saltation: params.saltation,
            rho_sand: params.rho_sand,
            dx: grid.dx(),
            dy: grid.dy(),
            direction: 0.0,
            dispersion: None,
        };
        bed.set_wind(&Wind::along_x(params.u_star)?)?;
        Ok(bed)
    }
}

impl FlatBed for StandardFlatBed {
    fn set_wind(&mut self, wind: &Wind) -> Result<bool, Error> {
        wind.validate()?;
        self.direction = wind.direction;
        if wind.u_star <= self.saltation.u_star_t {
            self.dispersion = None;
            return Ok(false);
        }
        self.dispersion = Some(Dispersion::new(
            wind.u_star,
            &self.shear,
            &self.saltation,
            self.rho_sand,
        )?);
        Ok(true)
    }
    fn sigma(&self, k: f64) -> num_complex::Complex64 {
        match &self.dispersion {
            Some(d) => {
                // The shear filter's gain for the mode along the wind.
                let (s, c) = if self.direction == 0.0 {
                    (0.0, 1.0)
                } else {
                    self.direction.sin_cos()
                };
                let gain = self.shear.filter.factor(k * c, k * s, self.dx, self.dy);
                d.sigma_with_gain(k, gain)
            }
            None => num_complex::Complex64::new(0.0, 0.0),
        }
    }
    fn neutral_wavelength(&self) -> Result<f64, Error> {
        match &self.dispersion {
            Some(d) => d.neutral_wavelength(),
            None => Err(Error::param(
                "wind.u_star",
                0.0,
                "above the threshold (no sand moves, no neutral wavelength)",
            )),
        }
    }
}

/// The step-size estimate of the standard model's transport chain on `grid` (from the flat-bed
/// dispersion relation at `params.u_star`, with the shear filter of `params.shear`).
///
/// # Errors
/// As [`Dispersion::new`] and [`StepEstimate::new`].
pub fn step_estimate(grid: &Grid, params: &StandardParams) -> Result<StepEstimate, Error> {
    let bed = StandardFlatBed::new(grid, params)?;
    StepEstimate::new(&bed, grid, params.scheme, &params.policy)
}

/// The adaptive step control of the standard model's transport chain on `grid`, with the
/// flat-bed dispersion relation and shear filter of `params`.
///
/// # Errors
/// As [`Dispersion::new`] and [`SpectralControl::new`].
pub fn spectral_control(
    grid: &Grid,
    params: &StandardParams,
    control: StepControl,
) -> Result<SpectralControl, Error> {
    let bed = StandardFlatBed::new(grid, params)?;
    SpectralControl::new(&bed, grid, params.scheme, control)
}

/// The standard model's transport chain, in order: `"wind"` ([`ConstantWind`] at
/// `params.u_star`), `"bubble"` ([`Separation`]), `"shear"` ([`WengFourier`]) and
/// `"saltation"` ([`Steady2D`]).
///
/// # Errors
/// Any component's parameter error.
pub fn transport_chain(grid: &Grid, params: &StandardParams) -> Result<Vec<Box<dyn Model>>, Error> {
    // First, so that a bad u* is named as the parameter `u_star`.
    let shear = shear_params(params)?;
    Ok(vec![
        Box::new(ConstantWind::new(params.u_star)?),
        Box::new(Separation::new(grid, params.separation)?),
        Box::new(WengFourier::new(grid, shear)?),
        Box::new(Steady2D::new(grid, params.saltation)?),
    ])
}

/// The standard model's integrator alone: the [`transport_chain`] and the surface update
/// under `params.scheme`, with the step estimate following the wind ([`StandardFlatBed`],
/// `params.policy`), the stage avalanches ([`stage_avalanche`]), the deposit condition and,
/// with `params.control`, the adaptive step. For a hand-written loop (see [`Integrator`]).
///
/// # Errors
/// Any component's parameter error.
pub fn integrator(grid: &Grid, params: &StandardParams) -> Result<Integrator, Error> {
    positive("stage_tolerance", params.stage_tolerance)?;
    params.avalanche.validate()?;
    let exner = Exner::new(grid, params.rho_sand)?;
    let bed = StandardFlatBed::new(grid, params)?;
    let control = match params.control {
        Some(c) => Some(SpectralControl::new(&bed, grid, params.scheme, c)?),
        None => None,
    };
    let mut integrator =
        Integrator::new(grid, transport_chain(grid, params)?, exner, params.scheme)?
            .with_flat_bed(bed, params.policy.clone())?
            .allow_unstable(params.allow_unstable)
            .with_stage_relaxation(Box::new(Bouchaud::new(grid, stage_avalanche(params))?));
    if let Some(courant) = params.policy.deposit_limit {
        integrator = integrator.with_deposit_limit(courant, params.avalanche.tan_repose())?;
    }
    if let Some(control) = control {
        integrator = integrator.with_control(control);
    }
    Ok(integrator)
}

/// Bytes the standard model on `grid` takes at its peak, together with one [`State`] of the
/// caller's: three states (the caller's, the stepper's backup for an all-or-nothing step and
/// the integrator's stage state), the stage fluxes, the shear's padded spectra, the
/// saltation's column-major fields, the two avalanche relaxations' scratch and the surface
/// update's. Every grid-sized buffer is allocated and written when the model is built, so the
/// peak is reached then and a run does not grow.
///
/// Per cell this is about 645 bytes on a periodic 2-D grid, 680 with one open axis and 740
/// with both (the shear's transform grid doubles along an open axis), and 850–900 on a
/// profile, where the row buffers count per cell. The resident peak measured on Linux is
/// within 1.5× of it (`tests/memory.rs`; figures in the reliability guide of the crate's
/// `docs`).
///
/// ```
/// use dunefield::standard::{StandardParams, memory_estimate};
/// use dunefield::surface::{BoundaryKind, Grid};
///
/// let grid = Grid::new(512, 512, 1.0, 1.0, BoundaryKind::Periodic, BoundaryKind::Periodic)?;
/// let bytes = memory_estimate(&grid, &StandardParams::default())?;
/// assert!(bytes < 1 << 30); // under 1 GiB
/// # Ok::<(), dunefield::Error>(())
/// ```
///
/// # Errors
/// [`Error::BadParameter`] for a bad shear parameter (the padding sets the transform size).
pub fn memory_estimate(grid: &Grid, params: &StandardParams) -> Result<u128, Error> {
    let shear = shear_params(params)?;
    let parts = [
        State::memory_bytes(grid).saturating_mul(2),
        Integrator::memory_bytes(grid, params.scheme),
        Exner::memory_bytes(grid),
        Separation::memory_bytes(grid),
        WengFourier::memory_bytes(grid, &shear),
        Steady2D::memory_bytes(grid),
        Bouchaud::memory_bytes(grid).saturating_mul(2),
    ];
    Ok(parts.into_iter().fold(0u128, u128::saturating_add))
}

/// The standard model's relaxation after every step: avalanches with `params.avalanche`.
///
/// # Errors
/// [`Error::BadParameter`] for bad avalanche parameters.
pub fn avalanches(grid: &Grid, params: &StandardParams) -> Result<Bouchaud, Error> {
    Bouchaud::new(grid, params.avalanche)
}

/// The standard chain on `grid`, as an open [`Stepper`]: the [`integrator`] (wind → bubble →
/// shear → saltation, then the surface update) with its step estimate, followed by the
/// [`avalanches`]; on a grid with an open edge a [`ConstantInflux`] of `params.influx`
/// through the edges the wind comes from. The parts are
/// named (module docs) and can be reached, replaced and added to between steps.
///
/// ```
/// use dunefield::standard::{AFTER_TRANSPORT, StandardParams, standard_model};
/// use dunefield::saltation::Steady2D;
/// use dunefield::surface::{BoundaryKind, Grid};
/// use dunefield::State;
///
/// let grid = Grid::profile(128, 1.0, BoundaryKind::Periodic)?;
/// let mut state = State::flat(&grid, 1.0)?.with_hill(64.0, 0.0, 1.0, 10.0)?;
/// let mut model = standard_model(&grid, &StandardParams::default())?;
/// model.init(&state)?;
/// let dt = model.stable_dt(&state).unwrap();
/// let volume = state.sand_volume();
/// model.run(&mut state, dt, 5)?;
/// assert!((state.sand_volume() - volume).abs() < 1e-12 * volume);
/// // The parts are reachable by type and by name.
/// assert!(model.part::<Steady2D>().is_some());
/// assert!(model.chain().report(AFTER_TRANSPORT).is_some());
/// # Ok::<(), dunefield::Error>(())
/// ```
///
/// # Errors
/// Any component's parameter error ([`Error::BadParameter`] naming the field), e.g. a negative
/// or non-finite `influx` (checked on a periodic x too, where it is unused);
/// [`Error::GridTooLarge`] if the [`memory_estimate`] exceeds what the process may use (the
/// least of physical memory, its control group's limit and the address space left under
/// `ulimit -v`, where these can be read); [`Error::OutOfMemory`] if a buffer cannot be
/// allocated all the same.
pub fn standard_model(grid: &Grid, params: &StandardParams) -> Result<Stepper, Error> {
    // Checked on every grid, also where it is unused (periodic x): a NaN is a bug upstream.
    non_negative("influx", params.influx)?;
    let (bytes, limit) = (memory_estimate(grid, params)?, memory::limit());
    if bytes > limit {
        return Err(Error::GridTooLarge {
            nx: grid.nx(),
            ny: grid.ny(),
            bytes,
            limit,
        });
    }
    let mut stepper = Stepper::new()
        .with(integrator(grid, params)?)
        .with(avalanches(grid, params)?);
    if ConstantInflux::has_edge(grid) {
        stepper = stepper.with_boundary(ConstantInflux::new(params.influx)?);
    }
    Ok(stepper)
}

/// The avalanche parameters of the standard model's stage relaxation: `params.avalanche` with
/// the tolerance `params.stage_tolerance`.
pub fn stage_avalanche(params: &StandardParams) -> AvalancheParams {
    AvalancheParams {
        tolerance: params.stage_tolerance,
        ..params.avalanche
    }
}

/// The shear parameters the standard model uses: `params.shear` with, for
/// `filter_fraction = Some(f)`, the low-pass at `f` times the neutral wavelength at
/// `params.u_star`.
///
/// # Errors
/// [`Error::BadParameter`] for a bad `u_star` or `filter_fraction`, or as [`Dispersion::new`].
pub fn shear_params(params: &StandardParams) -> Result<ShearParams, Error> {
    positive("u_star", params.u_star)?;
    let mut shear = params.shear;
    if let Some(f) = params.filter_fraction {
        positive("filter_fraction", f)?;
        let unfiltered = ShearParams {
            filter: Filter::Off,
            ..shear
        };
        let neutral = Dispersion::new(
            params.u_star,
            &unfiltered,
            &params.saltation,
            params.rho_sand,
        )?
        .neutral_wavelength()?;
        shear.filter = Filter::Cutoff {
            wavelength: f * neutral,
            order: FILTER_ORDER,
        };
    }
    Ok(shear)
}

/// What [`measure_mode`] measured: the mode's σ through the full model, and the set-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeResponse {
    /// Measured `σ` (s⁻¹): `Re` the growth rate, `−Im / k` the migration speed.
    pub sigma: num_complex::Complex64,
    /// The wavelength used (a whole number of cells per box), m.
    pub wavelength: f64,
    /// Steps taken.
    pub steps: usize,
}

/// Runs the standard model (`params`, but without the entrainment floor) on a flat bed in
/// saturated transport disturbed by a sinusoid of `amplitude` (m) and wavelength close to
/// `wavelength` (m; rounded so that four wavelengths fill a periodic box of cells of `dx`), for
/// `steps` steps of `dt` (s), and measures the mode's `σ` from the growth and phase of its
/// Fourier coefficient, step by step. The reference problem of the time-stepping analysis
/// (`docs/time_stepping.md`), shipped so that tests and users measure the same thing.
///
/// # Errors
/// Any error of the model; [`Error::BadParameter`] for a non-positive argument.
pub fn measure_mode(
    params: &StandardParams,
    wavelength: f64,
    dx: f64,
    amplitude: f64,
    dt: f64,
    steps: usize,
) -> Result<ModeResponse, Error> {
    use num_complex::Complex64;
    positive("wavelength", wavelength)?;
    positive("amplitude", amplitude)?;
    let per_wave = (wavelength / dx).round().max(4.0) as usize;
    let nx = 4 * per_wave;
    let grid = Grid::profile(nx, dx, crate::surface::BoundaryKind::Periodic)?;
    let lambda = per_wave as f64 * dx;
    let k = 2.0 * std::f64::consts::PI / lambda;
    let mut state = State::flat(&grid, 2.0)?;
    for i in 0..nx {
        state.h[[0, i]] += amplitude * (k * grid.x(i)).cos();
    }
    let params = StandardParams {
        saltation: SaltationParams {
            entrainment_floor: 0.0,
            ..params.saltation
        },
        ..params.clone()
    };
    state
        .qx
        .fill(crate::saltation::saturated(params.u_star, &params.saltation)?.q_s);
    let mut model = standard_model(&grid, &params)?;
    model.init(&state)?;
    let project = |s: &State| -> Complex64 {
        (0..nx)
            .map(|i| s.h[[0, i]] * Complex64::from_polar(1.0, -k * grid.x(i)))
            .sum()
    };
    let mut before = project(&state);
    let mut log_sum = Complex64::new(0.0, 0.0);
    for _ in 0..steps {
        model.step(&mut state, dt)?;
        let after = project(&state);
        log_sum += (after / before).ln();
        before = after;
    }
    Ok(ModeResponse {
        sigma: log_sum / (steps as f64 * dt),
        wavelength: lambda,
        steps,
    })
}
