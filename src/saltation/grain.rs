//! The algebraic grain-velocity balance of one cell.

use super::SaltationParams;

/// `|(x, y)|` without the overflow guard of `hypot` (several times faster; the arguments here
/// are velocities, slopes and stresses of order one, far from overflow).
#[inline]
pub(super) fn norm(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// Constants of the grain balance, computed once from the parameters.
#[derive(Debug, Clone, Copy)]
pub(super) struct GrainBalance {
    /// Drag factor A, m⁻¹.
    pub drag: f64,
    /// Friction g/(2α), m s⁻².
    pub friction: f64,
    /// g, m s⁻².
    pub g: f64,
    /// ρair, kg m⁻³.
    pub rho_air: f64,
    /// `v_eff(u*) = veff_scale · sqrt(veff_ratio u*² + veff_floor) + veff_offset`: the
    /// constants of [`SaltationParams::v_eff`], evaluated once (the same operations, so the
    /// same bits).
    veff_scale: f64,
    veff_ratio: f64,
    veff_floor: f64,
    veff_offset: f64,
}

/// Most Newton iterations; convergence is quadratic and takes 3–6 in practice.
const NEWTON_ITERATIONS: usize = 60;

impl GrainBalance {
    pub fn new(params: &SaltationParams) -> Self {
        GrainBalance {
            drag: params.drag(),
            friction: params.friction(),
            g: params.g,
            rho_air: params.rho_air,
            veff_scale: 2.0 / params.kappa,
            veff_ratio: params.z_1 / params.z_m,
            veff_floor: (1.0 - params.z_1 / params.z_m) * params.u_star_t * params.u_star_t,
            veff_offset: (params.u_star_t / params.kappa) * ((params.z_1 / params.z0).ln() - 2.0),
        }
    }

    /// [`SaltationParams::v_eff`] (m s⁻¹) for `u* ≥ 0` (m s⁻¹), bit for bit, without its
    /// logarithm.
    #[inline]
    pub fn v_eff(&self, u_star: f64) -> f64 {
        self.veff_scale * (self.veff_ratio * u_star * u_star + self.veff_floor).sqrt()
            + self.veff_offset
    }

    /// Φ(u) = (A/3)|v − u|³ + s|u| + G·u, whose minimiser is the grain velocity, with
    /// `|v − u|` and `|u|`: `(Φ, |v − u|, |u|)`.
    #[inline]
    fn phi(&self, v: [f64; 2], big_g: [f64; 2], u: [f64; 2]) -> (f64, f64, f64) {
        let w = norm(v[0] - u[0], v[1] - u[1]);
        let un = norm(u[0], u[1]);
        let f =
            self.drag / 3.0 * w * w * w + self.friction * un + big_g[0] * u[0] + big_g[1] * u[1];
        (f, w, un)
    }

    /// The grain velocity (m s⁻¹) for shear stress `(tx, ty)` (Pa) and surface slope
    /// `(sx, sy)` (–). See [`grain_velocity`].
    pub fn solve(&self, tx: f64, ty: f64, sx: f64, sy: f64) -> [f64; 2] {
        self.solve_with_norms(tx, ty, sx, sy).0
    }

    /// [`Self::solve`] with the two norms it has on the way: `(u, |τ|, |u|)`, bit for bit
    /// `norm(tx, ty)` and `norm(u[0], u[1])` (Pa, m s⁻¹).
    pub fn solve_with_norms(&self, tx: f64, ty: f64, sx: f64, sy: f64) -> ([f64; 2], f64, f64) {
        let tau = norm(tx, ty);
        let (ex, ey) = if tau > 0.0 {
            (tx / tau, ty / tau)
        } else {
            (1.0, 0.0)
        };
        let veff = self.v_eff((tau / self.rho_air).sqrt());
        let v = [veff * ex, veff * ey];
        let big_g = [self.g * sx, self.g * sy];
        let (a, s) = (self.drag, self.friction);
        // Subgradient of Φ at u = 0 contains 0: the grains stop.
        let p = [a * veff * v[0] - big_g[0], a * veff * v[1] - big_g[1]];
        let pn = norm(p[0], p[1]);
        if pn <= s || !pn.is_finite() {
            return ([0.0, 0.0], tau, 0.0);
        }
        let e0 = [p[0] / pn, p[1] / pn];
        // Exact solution when u is known to be along e0: A w|w| = s e0 + G.
        let along = |e: [f64; 2]| {
            let r = [(s * e[0] + big_g[0]) / a, (s * e[1] + big_g[1]) / a];
            let rn = norm(r[0], r[1]);
            if rn > 0.0 {
                let k = 1.0 / rn.sqrt();
                [v[0] - r[0] * k, v[1] - r[1] * k]
            } else {
                v
            }
        };
        if ey == 0.0 && sy == 0.0 {
            // One-dimensional: everything is along x and the balance is explicit.
            let u = along(e0);
            return (u, tau, norm(u[0], u[1]));
        }
        let mut u = along(e0);
        let along_e0 = u[0] * e0[0] + u[1] * e0[1];
        if along_e0.is_nan() || along_e0 <= 0.0 {
            u = [0.5 * veff * e0[0], 0.5 * veff * e0[1]];
        }
        let scale = s + a * veff * veff;
        // Φ and the two norms at the current iterate, carried over from the line search.
        let (mut f0, mut wn, mut un) = self.phi(v, big_g, u);
        for _ in 0..NEWTON_ITERATIONS {
            let w = [v[0] - u[0], v[1] - u[1]];
            let uh = [u[0] / un, u[1] / un];
            let grad = [
                -a * w[0] * wn + s * uh[0] + big_g[0],
                -a * w[1] * wn + s * uh[1] + big_g[1],
            ];
            let gn = norm(grad[0], grad[1]);
            if gn <= 1e-15 * scale {
                break;
            }
            // Hessian A(|w| I + w wᵀ/|w|) + (s/|u|)(I − û ûᵀ): symmetric positive definite.
            let (wx, wy) = if wn > 0.0 {
                (w[0] / wn, w[1] / wn)
            } else {
                (0.0, 0.0)
            };
            let c = s / un;
            let h11 = a * (wn + wn * wx * wx) + c * (1.0 - uh[0] * uh[0]);
            let h22 = a * (wn + wn * wy * wy) + c * (1.0 - uh[1] * uh[1]);
            let h12 = a * wn * wx * wy - c * uh[0] * uh[1];
            let det = h11 * h22 - h12 * h12;
            let step = if det > 0.0 && det.is_finite() {
                [
                    -(h22 * grad[0] - h12 * grad[1]) / det,
                    -(h11 * grad[1] - h12 * grad[0]) / det,
                ]
            } else {
                [-grad[0] / scale, -grad[1] / scale]
            };
            // Backtracking on the convex Φ (a little slack for round-off near the minimum).
            let slope = grad[0] * step[0] + grad[1] * step[1];
            let mut t = 1.0;
            let mut next = u;
            while t > 1e-12 {
                let cand = [u[0] + t * step[0], u[1] + t * step[1]];
                let (f, w_c, u_c) = self.phi(v, big_g, cand);
                if f <= f0 + 1e-4 * t * slope + 1e-15 * f0.abs() {
                    next = cand;
                    (f0, wn, un) = (f, w_c, u_c);
                    break;
                }
                t *= 0.5;
            }
            if next == u {
                break;
            }
            u = next;
        }
        // `un` is the norm of the accepted iterate (from Φ of the line search or the start).
        (u, tau, un)
    }
}

/// The grain velocity `(ux, uy)` (m s⁻¹) from the algebraic balance of DESIGN §2.3,
///
/// ```text
/// 0 = (3/4) Cd (ρair/ρquartz) d⁻¹ (v_eff − u)|v_eff − u| − (g/2α) u/|u| − g ∇h,
/// ```
///
/// for the shear stress `(tau_x, tau_y)` (Pa) and the surface slope `(dhdx, dhdy)` (–), with
/// `v_eff` along **τ** (along +x where `τ = 0`).
///
/// The balance is the stationarity condition of a strictly convex function of **u**, so it
/// has exactly one solution: `u = 0` where `|A v_eff|v_eff| − g∇h| ≤ g/(2α)` (grains stop:
/// too steep uphill or too weak a wind), else the Newton solution. On a slope along x only
/// it is explicit: `ux = v_eff − sqrt((g/(2α) + g ∂h/∂x)/A)` with `A = (3/4) Cd ρair /
/// (ρquartz d)`. A negative `ux` (grains rolling back down a slope steeper than `1/(2α)`) is
/// returned as it is; [`super::Steady2D`] treats it as stopped grains. Non-finite input gives
/// a non-finite or zero output; the parameters are not validated here.
///
/// ```
/// use dunefield::saltation::{SaltationParams, grain_velocity, saturated};
/// let p = SaltationParams::default();
/// let tau = p.rho_air * 0.5 * 0.5;
/// let [ux, uy] = grain_velocity(tau, 0.0, 0.0, 0.0, &p);
/// assert!((ux - saturated(0.5, &p)?.u_s).abs() < 1e-12 && uy == 0.0);
/// # Ok::<(), dunefield::Error>(())
/// ```
pub fn grain_velocity(
    tau_x: f64,
    tau_y: f64,
    dhdx: f64,
    dhdy: f64,
    params: &SaltationParams,
) -> [f64; 2] {
    GrainBalance::new(params).solve(tau_x, tau_y, dhdx, dhdy)
}
