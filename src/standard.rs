//! The standard model: the paper's chain, assembled from the public components with the
//! paper's defaults.
//!
//! ```text
//! boundary (influx) → integrator [ bubble → shear → saltation ; surface update ] → avalanches
//! ```
//!
//! [`standard_model`] returns an ordinary [`Stepper`]; to swap one component, build the same
//! chain by hand (the function's body is the recipe) with your own part in its place.

use crate::avalanche::{AvalancheParams, Bouchaud};
use crate::boundary::ConstantInflux;
use crate::bubble::{Separation, SeparationParams};
use crate::error::{Error, non_negative, positive};
use crate::integrator::{
    Integrator, Scheme, SpectralControl, StepControl, StepEstimate, StepPolicy,
};
use crate::model::Model;
use crate::saltation::{SaltationParams, Steady2D};
use crate::shear::{Filter, ShearParams, WengFourier};
use crate::stability::Dispersion;
use crate::stepper::Stepper;
use crate::surface::{Exner, Grid, RHO_SAND, State};

/// Parameters of the standard model; `Default` gives the paper's set-up at u* = 0.45 m s⁻¹.
#[derive(Debug, Clone, PartialEq)]
pub struct StandardParams {
    /// Shear velocity of the undisturbed wind, m s⁻¹ (overrides `shear.u_star`).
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
    /// [`STAGE_TOLERANCE`] (1e-2; measured against 1e-4 in `docs/time_stepping.md` §2).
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
    /// adaptive step was no longer, `docs/time_stepping.md` §6).
    pub control: Option<StepControl>,
    /// Sand influx through an open x inlet, kg m⁻¹ s⁻¹ (ignored on a periodic x).
    pub influx: f64,
    /// Control of the stiff short modes: when `Some(f)`, the shear perturbation is low-passed
    /// at `f` times the flat bed's neutral wavelength ([`Filter::Cutoff`], order 16), replacing
    /// `shear.filter`; `None` keeps `shear.filter` as given. Default `Some(0.75)`: the factor is
    /// 0.993 at the neutral wavelength, so the unstable band is untouched, while the decaying
    /// modes shorter than 0.75 λc no longer limit the step (`docs/time_stepping.md`).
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

/// The step-size estimate of the standard model's transport chain on `grid` (from the flat-bed
/// dispersion relation at `params.u_star`, with the shear filter of `params.shear`).
///
/// # Errors
/// As [`Dispersion::new`] and [`StepEstimate::new`].
pub fn step_estimate(grid: &Grid, params: &StandardParams) -> Result<StepEstimate, Error> {
    on_flat_bed(grid, params, |dispersion, gain| {
        StepEstimate::new(dispersion, grid, params.scheme, &params.policy, gain)
    })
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
    on_flat_bed(grid, params, |dispersion, gain| {
        SpectralControl::new(dispersion, grid, params.scheme, control, gain)
    })
}

/// Calls `build` with the flat bed's dispersion relation at `params` and the gain `k ↦ factor`
/// of the standard model's shear filter on `grid`: what [`step_estimate`] and
/// [`spectral_control`] are built from.
fn on_flat_bed<T>(
    grid: &Grid,
    params: &StandardParams,
    build: impl FnOnce(&Dispersion, &dyn Fn(f64) -> f64) -> Result<T, Error>,
) -> Result<T, Error> {
    let shear = shear_params(params)?;
    let dispersion = Dispersion::new(params.u_star, &shear, &params.saltation, params.rho_sand)?;
    let (filter, dx, dy) = (shear.filter, grid.dx(), grid.dy());
    build(&dispersion, &|k| filter.factor(k, 0.0, dx, dy))
}

/// The standard chain on `grid`: an [`Integrator`] (bubble → shear → saltation, then the
/// surface update) with the step estimate of [`step_estimate`], followed by avalanches; on an
/// open x axis a [`ConstantInflux`] of `params.influx`.
///
/// ```
/// use dunefield::standard::{StandardParams, standard_model};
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
/// # Ok::<(), dunefield::Error>(())
/// ```
///
/// # Errors
/// Any component's parameter error ([`Error::BadParameter`] naming the field), e.g. a negative
/// or non-finite `influx` (checked on a periodic x too, where it is unused).
pub fn standard_model(grid: &Grid, params: &StandardParams) -> Result<Stepper, Error> {
    // Checked on every grid, also where it is unused (periodic x): a NaN is a bug upstream.
    non_negative("influx", params.influx)?;
    positive("stage_tolerance", params.stage_tolerance)?;
    let shear = shear_params(params)?;
    let chain: Vec<Box<dyn Model>> = vec![
        Box::new(Separation::new(grid, params.separation)?),
        Box::new(WengFourier::new(grid, shear)?),
        Box::new(Steady2D::new(grid, params.saltation)?),
    ];
    let exner = Exner::new(grid, params.rho_sand)?;
    let estimate = step_estimate(grid, params)?;
    let avalanches = Bouchaud::new(grid, params.avalanche)?;
    let mut integrator = Integrator::new(grid, chain, exner, params.scheme)?
        .with_estimate(estimate)
        .allow_unstable(params.allow_unstable)
        .with_stage_relaxation(Box::new(Bouchaud::new(grid, stage_avalanche(params))?));
    if let Some(courant) = params.policy.deposit_limit {
        integrator = integrator.with_deposit_limit(courant, avalanches.tan_repose())?;
    }
    if let Some(control) = params.control {
        integrator = integrator.with_control(spectral_control(grid, params, control)?);
    }
    let mut stepper = Stepper::new().with(integrator).with(avalanches);
    if !grid.x_boundary().is_periodic() {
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

/// The shear parameters the standard model uses: `params.shear` with `u_star` set and, for
/// `filter_fraction = Some(f)`, the low-pass at `f` times the neutral wavelength.
///
/// # Errors
/// [`Error::BadParameter`] for a bad `u_star` or `filter_fraction`, or as [`Dispersion::new`].
pub fn shear_params(params: &StandardParams) -> Result<ShearParams, Error> {
    positive("u_star", params.u_star)?;
    let mut shear = params.shear;
    shear.u_star = params.u_star;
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
