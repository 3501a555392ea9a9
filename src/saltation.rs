//! Steady two-dimensional saltation transport with a saturation length — [`Steady2D`],
//! after Sauermann, Kroy & Herrmann (2001) as used by Schwämmle & Herrmann,
//! *Modelling transverse dunes*.
//!
//! # Equations
//!
//! The height-integrated grain density ρ (kg m⁻²) and grain velocity **u** (m s⁻¹) are in a
//! steady state with the wind shear stress **τ** (Pa) over the sand surface h (m):
//!
//! ```text
//! div(ρ u) = Γ,    q = ρ u                                              (mass)
//! Γ = (ρ/Ts)(1 − ρ/ρs) · [Θ(h) if ρ < ρs, else 1]
//!   = (g γ ρ / (2α |u| τt)) · (|τ| − τt − g ρ/(2α)) · [Θ ...]           (product form)
//! ρs = (2α/g)(|τ| − τt),   Ts = (2α|u|/g) · τt / (γ (|τ| − τt)),   τt = ρair u*t²
//! 0 = (3/4) Cd (ρair/ρquartz) d⁻¹ (v_eff − u)|v_eff − u| − (g/2α) u/|u| − g ∇h   (grains)
//! v_eff = (τ/|τ|) · [ (2/κ) sqrt( (z1/zm) u*² + (1 − z1/zm) u*t² ) + (u*t/κ)(ln(z1/z0) − 2) ]
//! u* = sqrt(|τ| / ρair)
//! ```
//!
//! `v_eff` is the corrected formula of Sauermann et al. (2001) (the transverse-dunes paper
//! typesets a misplaced bracket). `z0` here is the *grain* roughness 2.5·10⁻⁵ m, not the
//! shear roughness. Θ(h) = 1 where erodible sand lies above the non-erodible ground, 0 on
//! bare ground, where sand can deposit or pass but is not eroded. A cell holding less sand
//! than the erodible depth δ = [`SaltationParams::erodible_depth`] (1 mm by default) counts as
//! covered by sand over the share `Θ = s²(3 − 2s)` of its width, `s = (h − ground)/δ`: its
//! outgoing flux and mean density are the exact solutions of the covered and the bare cell,
//! weighted by their shares. So the fluxes are continuous (and differentiable) in the sand
//! depth: a film of round-off sand on the ground (`s ≈ 10⁻⁹`) weighs ~10⁻¹⁸, where the switch
//! would erode it at the full rate. With δ = 0, Θ is the paper's switch, 1 where
//! `h > ground` and 0 elsewhere.
//!
//! On a flat bed the grain balance is explicit, `u_s = v_eff − sqrt(2 g d ρquartz / (3 α Cd
//! ρair))`, and the saturated state is `ρs`, `q_s = ρs u_s`, `Ts`, `l_s = u_s Ts` — see
//! [`saturated`]. Downwind of a change of flux the flux relaxes as the logistic law
//! `q(x) = q_s / (1 + (q_s/q0 − 1) e^{−x/l_s})`.
//!
//! # Numerics
//!
//! * **Grain velocity** ([`grain_velocity`]): per cell, the balance is the stationarity
//!   condition of the strictly convex function `Φ(u) = (A/3)|v_eff − u|³ + (g/2α)|u| + g∇h·u`
//!   (`A = (3/4) Cd ρair/(ρquartz d)`), so it has exactly one solution. Where the minimum is at
//!   `u = 0` — `|A v_eff|v_eff| − g∇h| ≤ g/(2α)`, a slope too steep uphill or a wind too weak —
//!   the grains stop. Along x only the balance is explicit. Otherwise the solution is found as
//!   the root of a condition on its *direction* alone: for a unit direction `e` the balance
//!   gives `u(e) = v_eff − R/S` with `R = (g/2α) e + g∇h`, `S = sqrt(A |R|)`, and `e` is the
//!   direction of the solution where `f(e) = S (e × v_eff) − e × g∇h = 0` with `e·u(e) > 0`.
//!   Newton on the angle of `e` settles in 2–3 corrections; [`Steady2D`] solves a row of cells
//!   four at a time in lockstep (three corrections each, no branches: SSE2 vector
//!   instructions on x86-64, AVX where the processor has it, two groups of four to a register
//!   with AVX-512F; each lane computing the bits of the one-cell code), and a cell
//!   whose last correction exceeds 1e-7 rad continues alone. Damped Newton on Φ remains as
//!   the fallback where the direction iteration does not settle. The solutions agree with
//!   the descent on Φ to 7e-15 v_eff (unit tests in `saltation/grain.rs`).
//! * **Density march**: in each cell the coefficients are taken uniform and the mass equation
//!   is integrated *exactly* across the cell along x. With the lateral exchange of §2-D below,
//!   `ux dρ/dx = c0 + c1 ρ − c2 ρ²` is a Riccati equation with constant coefficients, solved in
//!   closed form; its value at the downwind face gives the face flux and its mean over the cell
//!   is stored as `rho`. On a flat bed this reproduces the logistic law to round-off at any
//!   `dx/l_s`, including `dx > l_s` where a first-order upwind march is wrong by O(dx/l_s).
//! * **Lateral coupling** (2-D): the y face fluxes are upwind by flux-vector splitting,
//!   `qy = ρ̄_below max(uy_below, 0) + ρ̄_above min(uy_above, 0)` with ρ̄ the cell means. A
//!   cell's lateral loss `ρ|uy|/dy` enters `c1` (exactly integrated, implicit in the cell), its
//!   lateral gain `c0` from its neighbours couples the cells of a column: `ρ̄_j = F_j(c0_j)`,
//!   `c0_j = (ρ̄_{j−1} max(uy_{j−1}, 0) − ρ̄_{j+1} min(uy_{j+1}, 0))/dy`. This implicit system
//!   is solved *linearly implicitly*: each cell is integrated once with the gain `c0*` of
//!   the upwind column's means (the inlet densities in the first column), together with the
//!   closed-form derivatives `∂ρ̄/∂c0`, `∂q/∂c0`; the means then follow from one (cyclic)
//!   tridiagonal solve of the system linearised about `c0*`, and the outgoing flux from its
//!   linearisation. One cell integration per cell and call, no iteration. The system matrix
//!   has unit diagonal and off-diagonal column sums `(∂ρ̄/∂c0)_nb |uy|/dy`; with
//!   `∂ρ̄/∂c0 ≤ min(dx/(2ux), dy/|uy|)` in cells that do not grow, it is diagonally dominant
//!   (an M-matrix: unique, non-negative means) when `|uy|/ux · dx/dy ≤ 2` — the resolution
//!   condition of the lateral coupling. Beyond it (grains crossing more than a cell
//!   sideways per cell downwind) the solve is still carried out and its means clamped at
//!   ≥ 0, but lateral transport is then under-resolved and the grid should be refined in x.
//!   A cell that *grows* fast (far below saturation, a long travel time) can answer its gain
//!   by more than the bound; there the response `∂ρ̄/∂c0` (and with it `∂q/∂c0`) is scaled
//!   down so that the row's off-diagonal sum stays at most 0.9, which keeps the system
//!   strictly diagonally dominant — else, with the lateral flow running one way around a
//!   periodic column (an oblique wind), it can become nearly singular and the densities
//!   diverge. The scaling is a partial lag of the gain in those cells only; on a flat bed
//!   under an oblique wind downwind of a bubble the means stay within 0.5 % of `ρs`
//!   (`tests/saltation_oblique.rs`).
//!   The result is
//!   exact where `F` is affine in the gain (transit without saturation, pure lateral
//!   transport) and differs from the fully implicit solution by `O((c0 − c0*)²)` elsewhere —
//!   second order in the change from one column to the next (≈ 10⁻⁶ relative on the bench
//!   field of smooth hills). A purely explicit lag of the gain (no linearised solve) would
//!   instead slow the lateral drift by the factor `1/(1 + |uy| dx/(ux dy))` — an O(1) error
//!   at fixed cell aspect ratio — which is why it is not used.
//! * **Bubbles and stopped grains**: the equations are not solved in a bubble cell nor where
//!   the grains stop; the flux out of such a cell is zero, so everything entering it deposits
//!   there (avalanches then carry it down the slip face).
//! * **Entrainment floor**: ρ = 0 is an exact fixed point (Γ ∝ ρ), so downwind of a bubble no
//!   sand would ever be picked up again. With [`SaltationParams::entrainment_floor`] `= f > 0`
//!   the density entering an erodible cell with `|τ| > τt` is raised to at least `f · ρs` (on
//!   the sand-covered share of a thin cell; the sand comes from that cell's bed, so mass stays
//!   consistent). `f = 0` turns it off.
//!
//! # Boundaries
//!
//! * Open x: the flux through the inlet face (the x edge the wind comes from) is
//!   `state.inflow[j]` (set by a boundary plug-in such as [`crate::ConstantInflux`]); what
//!   reaches the outlet face leaves.
//! * Periodic x: the inlet flux is the outlet flux; the march is repeated from the previous
//!   step's inlet flux until `max_j |q_out − q_in| / max(q_max, Q_REF) ≤ periodic_tolerance`
//!   with `Q_REF` = [`PERIODIC_FLUX_SCALE`]; the passes and the final residual are in
//!   [`crate::StepInfo`]. A repeated pass ends at the first column whose outgoing fluxes and
//!   means equal the previous pass's bit for bit (everything downwind would repeat too), so
//!   the confirming pass usually costs a few tens of columns. An iteration that has not
//!   converged after 24 passes is accelerated: every third pass each row's next inlet flux is
//!   extrapolated to the fixed point of a linear inlet-to-outlet map from its last two
//!   changes (where their ratio is in `(0, 0.999]`); the residual is still that of a plain
//!   pass. Over bare ground, where a flux changes only where it passes sand, this turns
//!   iterations of many hundred passes into a few tens; a flux that must first grow from
//!   nearly nothing, or spread sideways row by row around a sand source, still needs many.
//! * Open y: under a wind with a y component, `state.inflow_y[i]` enters through the face of
//!   the edge the wind comes from (as a gain of the edge cell, a constant of the lateral
//!   system); nothing enters through the other edge, and sand moving out leaves.
//!   Periodic y: the first and last y face are one face.
//!
//! # Wind direction
//!
//! The march runs along the axis nearest to the wind's direction (`State::wind`): along +x for
//! a wind within 45° of it, the lateral transport above carrying the rest. For a wind nearer
//! to −x, +y or −y the fields are mirrored or transposed into the frame of that axis, marched
//! along the frame's +x and turned back, exactly (values are moved, signs flipped), so the run
//! of a wind along +y is the transposed run of a wind along +x. On a square grid with equal
//! spacings and boundary kinds the fields are turned in place; otherwise [`Steady2D::new`]
//! keeps a state and a march of the transposed grid. The inflows turn with the frame (the
//! x edge's inflow becomes the y edge's).
//!
//! # Limits
//!
//! The march runs downwind along its axis, so grains must not move against it: where the
//! balance gives a component `≤ 0` along the march (shear against it, or an uphill slope
//! steeper than `1/(2α)` ≈ 55°) the grains are stopped. The shear component never reverses
//! the wind.

mod cell;
// exp and ln computed by the crate: the same bits everywhere, a slice at a time.
mod elementary;
mod grain;
mod lane;
mod steady;

pub use grain::grain_velocity;
pub use steady::{PERIODIC_FLUX_SCALE, Steady2D};

use crate::error::{Error, non_negative, positive};

/// Parameters of the saltation model, SI units. [`Default`] gives the seed constants of
/// Sauermann et al. (2001) used by Schwämmle & Herrmann.
///
/// The bulk sand density of the bed (1650 kg m⁻³) is not here: it belongs to the surface
/// update, [`crate::surface::RHO_SAND`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct SaltationParams {
    /// Gravitational acceleration g, m s⁻². Default 9.81.
    pub g: f64,
    /// von Kármán constant κ, –. Default 0.4.
    pub kappa: f64,
    /// Air density ρair, kg m⁻³. Default 1.225.
    pub rho_air: f64,
    /// Grain (quartz) density ρquartz, kg m⁻³. Default 2650.
    pub rho_quartz: f64,
    /// Reference height zm of the modified log profile, m. Default 0.04.
    pub z_m: f64,
    /// Height z1 at which the effective wind speed is taken, m. Default 0.005.
    pub z_1: f64,
    /// Grain roughness z0 (not the shear roughness), m. Default 2.5·10⁻⁵.
    pub z0: f64,
    /// Grain diameter d, m. Default 250·10⁻⁶.
    pub d: f64,
    /// Drag coefficient Cd, –. Default 3.
    pub c_d: f64,
    /// Threshold shear velocity u*t, m s⁻¹. Default 0.28.
    pub u_star_t: f64,
    /// γ of the saturation time (entrainment efficiency), –. Default 0.4.
    pub gamma: f64,
    /// α, the effective restitution coefficient (grain–bed friction `g/2α`), –. Default 0.35.
    pub alpha: f64,
    /// Entrainment floor `f`, –: the density entering an erodible cell with `|τ| > τt` is at
    /// least `f · ρs`. In `[0, 1)`; 0 turns it off. Default 10⁻⁴.
    pub entrainment_floor: f64,
    /// Erodible depth δ, m: a cell holding `depth < δ` of sand counts as covered by sand over
    /// the share `s²(3 − 2s)`, `s = depth/δ`, and bare elsewhere (module docs), so the fluxes
    /// are continuous in the sand depth as the ground is reached. 0 gives the paper's switch
    /// (erodible over any sand, bare without). Finite and ≥ 0. Default 10⁻³ (four grain
    /// diameters).
    pub erodible_depth: f64,
    /// Convergence tolerance of the periodic-x inlet iteration (relative flux residual), –.
    /// Default 10⁻¹⁰.
    pub periodic_tolerance: f64,
    /// Largest number of march passes of the periodic-x iteration. Default 500.
    pub max_iterations: usize,
}

impl Default for SaltationParams {
    fn default() -> Self {
        SaltationParams {
            g: 9.81,
            kappa: 0.4,
            rho_air: 1.225,
            rho_quartz: 2650.0,
            z_m: 0.04,
            z_1: 0.005,
            z0: 2.5e-5,
            d: 250e-6,
            c_d: 3.0,
            u_star_t: 0.28,
            gamma: 0.4,
            alpha: 0.35,
            entrainment_floor: 1e-4,
            erodible_depth: 1e-3,
            periodic_tolerance: 1e-10,
            max_iterations: 500,
        }
    }
}

impl SaltationParams {
    /// Checks every parameter.
    ///
    /// # Errors
    /// [`Error::BadParameter`] naming the first invalid one: every physical constant must be
    /// finite and > 0, the heights ordered `z0 < z_1 < z_m`, `0 ≤ entrainment_floor < 1`,
    /// finite `erodible_depth ≥ 0`, `periodic_tolerance > 0`, `max_iterations ≥ 1`.
    pub fn validate(&self) -> Result<(), Error> {
        positive("g", self.g)?;
        positive("kappa", self.kappa)?;
        positive("rho_air", self.rho_air)?;
        positive("rho_quartz", self.rho_quartz)?;
        positive("z_m", self.z_m)?;
        positive("z_1", self.z_1)?;
        positive("z0", self.z0)?;
        positive("d", self.d)?;
        positive("c_d", self.c_d)?;
        positive("u_star_t", self.u_star_t)?;
        positive("gamma", self.gamma)?;
        positive("alpha", self.alpha)?;
        if self.z_1 >= self.z_m {
            return Err(Error::param("z_1", self.z_1, "< z_m"));
        }
        if self.z0 >= self.z_1 {
            return Err(Error::param("z0", self.z0, "< z_1"));
        }
        non_negative("entrainment_floor", self.entrainment_floor)?;
        if self.entrainment_floor >= 1.0 {
            return Err(Error::param(
                "entrainment_floor",
                self.entrainment_floor,
                "< 1",
            ));
        }
        non_negative("erodible_depth", self.erodible_depth)?;
        positive("periodic_tolerance", self.periodic_tolerance)?;
        if self.max_iterations == 0 {
            return Err(Error::param("max_iterations", 0.0, ">= 1"));
        }
        Ok(())
    }

    /// Threshold shear stress `τt = ρair u*t²`, Pa.
    pub fn tau_t(&self) -> f64 {
        self.rho_air * self.u_star_t * self.u_star_t
    }

    /// Effective wind speed `v_eff(u*)` (magnitude, m s⁻¹) for a shear velocity `u* ≥ 0`
    /// (m s⁻¹), from the modified log profile at `z1`.
    pub fn v_eff(&self, u_star: f64) -> f64 {
        let r = self.z_1 / self.z_m;
        let ut = self.u_star_t;
        (2.0 / self.kappa) * (r * u_star * u_star + (1.0 - r) * ut * ut).sqrt()
            + (ut / self.kappa) * ((self.z_1 / self.z0).ln() - 2.0)
    }

    /// Drag factor `A = (3/4) Cd ρair / (ρquartz d)`, m⁻¹: the drag acceleration on a grain is
    /// `A (v_eff − u)|v_eff − u|`.
    pub fn drag(&self) -> f64 {
        0.75 * self.c_d * self.rho_air / (self.rho_quartz * self.d)
    }

    /// Bed friction acceleration `g / (2α)`, m s⁻².
    pub fn friction(&self) -> f64 {
        self.g / (2.0 * self.alpha)
    }

    /// Slip speed of grains on a flat bed, `v_eff − u_s = sqrt(2 g d ρquartz / (3 α Cd ρair))`,
    /// m s⁻¹.
    pub fn slip(&self) -> f64 {
        (self.friction() / self.drag()).sqrt()
    }
}

/// The saturated state of saltation over a flat bed for one shear velocity (see [`saturated`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturated {
    /// Effective wind speed `v_eff`, m s⁻¹.
    pub v_eff: f64,
    /// Grain speed `u_s = max(0, v_eff − sqrt(2 g d ρquartz / (3 α Cd ρair)))`, m s⁻¹.
    pub u_s: f64,
    /// Saturated grain density `ρs = (2α/g)(τ − τt)`, kg m⁻² (0 at or below threshold).
    pub rho_s: f64,
    /// Saturated flux `q_s = ρs u_s`, kg m⁻¹ s⁻¹ (0 at or below threshold).
    pub q_s: f64,
    /// Saturation time `Ts = (2α u_s/g) τt / (γ (τ − τt))`, s (`+∞` at or below threshold).
    pub t_s: f64,
    /// Saturation length `l_s = u_s Ts`, m (`+∞` at or below threshold).
    pub l_s: f64,
}

/// The flat-bed saturated saltation state for a shear velocity `u_star` (m s⁻¹), with
/// `τ = ρair u*²`: the flux law of the model on its own.
///
/// At or below the threshold (`u* ≤ u*t`) there is no saturated transport: `rho_s = q_s = 0`
/// and `t_s = l_s = +∞` (an incoming flux only deposits); `v_eff` and `u_s` are still the
/// speeds of the wind and of grains in transit.
///
/// ```
/// use dunefield::saltation::{SaltationParams, saturated};
/// let s = saturated(0.5, &SaltationParams::default())?;
/// assert!((s.q_s - s.rho_s * s.u_s).abs() < 1e-15);
/// assert!(s.l_s > 0.3 && s.l_s < 0.4); // a saturation length of about 34 cm
/// # Ok::<(), dunefield::Error>(())
/// ```
///
/// # Errors
/// [`Error::BadParameter`] if `u_star` is negative or not finite, or a parameter is invalid.
pub fn saturated(u_star: f64, params: &SaltationParams) -> Result<Saturated, Error> {
    params.validate()?;
    non_negative("u_star", u_star)?;
    let v_eff = params.v_eff(u_star);
    let u_s = (v_eff - params.slip()).max(0.0);
    let tau = params.rho_air * u_star * u_star;
    let tau_t = params.tau_t();
    if tau <= tau_t {
        return Ok(Saturated {
            v_eff,
            u_s,
            rho_s: 0.0,
            q_s: 0.0,
            t_s: f64::INFINITY,
            l_s: f64::INFINITY,
        });
    }
    let excess = tau - tau_t;
    let rho_s = 2.0 * params.alpha / params.g * excess;
    let t_s = 2.0 * params.alpha * u_s / params.g * tau_t / (params.gamma * excess);
    Ok(Saturated {
        v_eff,
        u_s,
        rho_s,
        q_s: rho_s * u_s,
        t_s,
        l_s: u_s * t_s,
    })
}

/// Uniform numbers in `[0, 1)` from a xorshift64 generator seeded with `seed` (non-zero): the
/// samples of the crate's unit tests, the same on every machine.
#[cfg(test)]
pub(crate) fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut x = seed;
    move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_seed_constants_and_valid() {
        let p = SaltationParams::default();
        assert!(p.validate().is_ok());
        assert_eq!(
            (p.z0, p.d, p.u_star_t, p.alpha),
            (2.5e-5, 250e-6, 0.28, 0.35)
        );
    }

    #[test]
    fn bad_parameters_are_rejected_with_their_value() {
        let bad = SaltationParams {
            d: -1.0,
            ..SaltationParams::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(Error::BadParameter { name: "d", value, .. }) if value == -1.0
        ));
        for p in [
            SaltationParams {
                z_1: 0.05,
                ..Default::default()
            },
            SaltationParams {
                z0: 0.01,
                ..Default::default()
            },
            SaltationParams {
                entrainment_floor: 1.0,
                ..Default::default()
            },
            SaltationParams {
                max_iterations: 0,
                ..Default::default()
            },
            SaltationParams {
                g: f64::NAN,
                ..Default::default()
            },
        ] {
            assert!(p.validate().is_err(), "{p:?}");
        }
        assert!(saturated(-0.1, &SaltationParams::default()).is_err());
    }
}
