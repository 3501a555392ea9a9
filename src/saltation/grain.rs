//! The algebraic grain-velocity balance of one cell.

use super::SaltationParams;
use super::lane::Lane;

// The grain velocities of a row of cells in lockstep.
mod row;
// The sampling-shift arguments of a row of cells.
mod shift;

pub(super) use row::Row;
pub(super) use shift::ShiftArgs;

/// `|(x, y)|` without the overflow guard of `hypot` (several times faster; the arguments here
/// are velocities, slopes and stresses of order one, far from overflow).
#[inline(always)]
pub(super) fn norm<L: Lane>(x: L, y: L) -> L {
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

/// Most Newton steps on the direction of the grain velocity before the descent on Φ takes
/// over.
const ROTATION_ITERATIONS: usize = 12;

const LANES: usize = 4;

/// A direction whose last Newton correction was at most this (rad) has settled.
const SETTLED: f64 = 1e-7;

/// The quantities of a cell's balance before any iteration ([`GrainBalance::start`]).
#[derive(Debug, Clone, Copy)]
struct Start<L> {
    /// |τ|, Pa.
    tau: L,
    /// v_eff, m s⁻¹.
    veff: L,
    /// v_eff along τ, m s⁻¹.
    v: [L; 2],
    /// G = g ∇h, m s⁻².
    big_g: [L; 2],
    /// |A v_eff v − G|: at most the friction, the grains stop.
    pn: L,
    /// Direction of `A v_eff v − G`.
    e0: [L; 2],
    /// The exact solution if u were along `e0`.
    along: [L; 2],
}

/// Whether `sqrt(x · x)` is `|x|` bit for bit: in binary floating point with rounding to
/// nearest it is wherever `x · x` neither underflows nor overflows (S. Boldo, "Stupid is as
/// stupid does: taking the square root of the square of a floating-point number", 2015), and
/// at zero (`+0`); not for NaN.
#[inline(always)]
pub(super) fn exact_square_root(x: f64) -> bool {
    // 2^−511 and 2^511: x · x from 2^−1022 (the least normal number) to 2^1022.
    const LO: f64 = f64::from_bits((1023 - 511) << 52);
    const HI: f64 = f64::from_bits((1023 + 511) << 52);
    let m = x.abs();
    m == 0.0 || (LO..=HI).contains(&m)
}

/// The grains stop where `pn = |A v_eff v − G|` is at most the friction `g/(2α)` (the
/// subgradient of Φ at u = 0 contains 0), or where the input was not finite.
#[inline(always)]
fn stops(pn: f64, friction: f64) -> bool {
    pn <= friction || !pn.is_finite()
}

/// A direction `e` whose `u(e)` has the component `along` on it solves the balance (rather than
/// being the spurious root with `u` against `e`).
#[inline(always)]
fn admissible(along: f64) -> bool {
    along > 0.0 && along.is_finite()
}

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
    #[inline(always)]
    pub fn v_eff<L: Lane>(&self, u_star: L) -> L {
        L::splat(self.veff_scale)
            * (L::splat(self.veff_ratio) * u_star * u_star + L::splat(self.veff_floor)).sqrt()
            + L::splat(self.veff_offset)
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

    /// What the balance of a cell needs before any iteration, from the stress `(tx, ty)`
    /// and the slope `(sx, sy)`: no branch, so that it serves [`F4`](super::lane::F4) lanes too.
    #[inline(always)]
    fn start<L: Lane>(&self, tx: L, ty: L, sx: L, sy: L) -> Start<L> {
        self.start_in::<L, false>(tx, ty, sx, sy).0
    }

    /// [`Self::start`] for cells whose stress and slope lie along x (`ty` and `sy` zero, of
    /// either sign), with the operations whose results are known exactly left out — bit for
    /// bit the same, where [`exact_square_root`] holds for `tx` and for the x components of
    /// `A v_eff v − G` and of `R` (the second value: `false` where it may not, and then the
    /// start is not that of [`Self::start`]). With `ty = sy = 0` the norms are square roots of
    /// squares, `|τ|`, `pn` and `|r|` (the y terms add `+0`); `tx/|τ|` and `p/pn` are `±1`, and
    /// the y components are zeros that a division by a positive number leaves as they are.
    /// (`e0` is then not that of [`Self::start`] where `pn = 0`; such a cell stops, and
    /// [`Self::solve_lanes`] then reads only `tau` and `pn`.) Three divisions and three square
    /// roots instead of eight and six.
    #[inline(always)]
    fn start_along_x<L: Lane>(&self, tx: L, ty: L, sx: L, sy: L) -> (Start<L>, [L; 3]) {
        self.start_in::<L, true>(tx, ty, sx, sy)
    }

    /// [`Self::start`] (`ALONG_X` false) or [`Self::start_along_x`] (true), the two side by
    /// side where they differ; with the values whose squares' roots the second takes as
    /// absolute values: `[tx, p_x, r_x]`.
    #[inline(always)]
    fn start_in<L: Lane, const ALONG_X: bool>(
        &self,
        tx: L,
        ty: L,
        sx: L,
        sy: L,
    ) -> (Start<L>, [L; 3]) {
        let (zero, one) = (L::splat(0.0), L::splat(1.0));
        let (tau, ex, ey) = if ALONG_X {
            let tau = tx.abs();
            let ex = tx.if_gt(zero, one, (-tx).if_gt(zero, -one, one));
            (tau, ex, tau.if_gt(zero, ty, zero))
        } else {
            let tau = norm(tx, ty);
            (
                tau,
                tau.if_gt(zero, tx / tau, one),
                tau.if_gt(zero, ty / tau, zero),
            )
        };
        let veff = self.v_eff((tau / L::splat(self.rho_air)).sqrt());
        let v = [veff * ex, veff * ey];
        let big_g = [L::splat(self.g) * sx, L::splat(self.g) * sy];
        let (a, s) = (L::splat(self.drag), L::splat(self.friction));
        let p = [a * veff * v[0] - big_g[0], a * veff * v[1] - big_g[1]];
        let (pn, e0) = if ALONG_X {
            (p[0].abs(), [p[0].if_gt(zero, one, -one), p[1]])
        } else {
            let pn = norm(p[0], p[1]);
            (pn, [p[0] / pn, p[1] / pn])
        };
        // Exact solution when u is known to be along e0: A w|w| = s e0 + G.
        let (r, rn) = if ALONG_X {
            let r = [(s * e0[0] + big_g[0]) / a, s * e0[1] + big_g[1]];
            (r, r[0].abs())
        } else {
            let r = [(s * e0[0] + big_g[0]) / a, (s * e0[1] + big_g[1]) / a];
            (r, norm(r[0], r[1]))
        };
        let k = one / rn.sqrt();
        let along = [
            rn.if_gt(zero, v[0] - r[0] * k, v[0]),
            rn.if_gt(zero, v[1] - r[1] * k, v[1]),
        ];
        let start = Start {
            tau,
            veff,
            v,
            big_g,
            pn,
            e0,
            along,
        };
        (start, [tx, p[0], r[0]])
    }

    /// [`Self::solve`] with the two norms it has on the way: `(u, |τ|, |u|)`, bit for bit
    /// `norm(tx, ty)` and `norm(u[0], u[1])` (Pa, m s⁻¹).
    pub fn solve_with_norms(&self, tx: f64, ty: f64, sx: f64, sy: f64) -> ([f64; 2], f64, f64) {
        let st = self.start(tx, ty, sx, sy);
        let tau = st.tau;
        // Subgradient of Φ at u = 0 contains 0: the grains stop.
        if stops(st.pn, self.friction) {
            return ([0.0, 0.0], tau, 0.0);
        }
        if ty == 0.0 && sy == 0.0 {
            // One-dimensional: everything is along x and the balance is explicit.
            let u = st.along;
            return (u, tau, norm(u[0], u[1]));
        }
        // Newton on the direction from that of the solution along e0, else the descent on Φ.
        let u = match self.rotate_counted(st.v, st.big_g, st.along).0 {
            Some(u) => u,
            None => self.descend(st.v, st.big_g, st.e0, st.along, st.veff),
        };
        (u, tau, norm(u[0], u[1]))
    }

    /// `R = s e + G`, `|R|²` and `S = sqrt(A |R|)` at the unit direction `e`.
    #[inline(always)]
    fn reaction<L: Lane>(&self, e: [L; 2], big_g: [L; 2]) -> ([L; 2], L, L) {
        let s = L::splat(self.friction);
        let r = [s * e[0] + big_g[0], s * e[1] + big_g[1]];
        let r2 = r[0] * r[0] + r[1] * r[1];
        (r, r2, (L::splat(self.drag) * r2.sqrt()).sqrt())
    }

    /// `u(e) = v − R/S` and its component along `e`.
    #[inline(always)]
    fn at_direction<L: Lane>(&self, e: [L; 2], v: [L; 2], big_g: [L; 2]) -> ([L; 2], L) {
        let (r, _, big_s) = self.reaction(e, big_g);
        let k = L::splat(1.0) / big_s;
        let u = [v[0] - r[0] * k, v[1] - r[1] * k];
        (u, u[0] * e[0] + u[1] * e[1])
    }

    /// One Newton correction of the direction `e` on `f(e) = S (e × v) − e × G`: the turned
    /// direction and the correction δ (rad, to first order; `e` turns by `atan δ`).
    #[inline(always)]
    fn turn<L: Lane>(&self, e: [L; 2], v: [L; 2], big_g: [L; 2]) -> ([L; 2], L) {
        let (_, r2, big_s) = self.reaction(e, big_g);
        let (ev, eg) = (e[0] * v[1] - e[1] * v[0], e[0] * big_g[1] - e[1] * big_g[0]);
        let (dv, dg) = (e[0] * v[0] + e[1] * v[1], e[0] * big_g[0] + e[1] * big_g[1]);
        let f = big_s * ev - eg;
        // d/dφ of (e × v, e × G, S) is (−e·v, −e·G, s (e × G) S / (2|R|²)); the correction
        // −f/f' with numerator and denominator times 2|R|², so that it takes one division.
        let r2_2 = L::splat(2.0) * r2;
        let df = big_s * (L::splat(self.friction) * eg * ev - r2_2 * dv) + r2_2 * dg;
        let delta = -(r2_2 * f / df);
        // Turn e by atan(δ): e + δ e⊥, normalised.
        let t = [e[0] - delta * e[1], e[1] + delta * e[0]];
        let k = L::splat(1.0) / norm(t[0], t[1]);
        ([t[0] * k, t[1] * k], delta)
    }

    /// The grain velocity as the root of the one-dimensional condition on its direction `e`
    /// (see the module docs of [`super`] § Numerics): for a unit `e` the balance gives
    /// `u(e) = v − R/S` with `R = s e + G`, `S = sqrt(A |R|)`, and `e` is the direction of the
    /// solution where `f(e) = S (e × v) − e × G` vanishes with `e · u(e) > 0`. Newton on the
    /// angle of `e`, from the direction of `guess`; with the number of corrections made.
    /// `None` where it does not settle within [`ROTATION_ITERATIONS`] or ends on the wrong
    /// root: the caller then descends on Φ.
    #[inline]
    fn rotate_counted(
        &self,
        v: [f64; 2],
        big_g: [f64; 2],
        guess: [f64; 2],
    ) -> (Option<[f64; 2]>, usize) {
        let gn = norm(guess[0], guess[1]);
        if !(gn > 0.0 && gn.is_finite()) {
            return (None, 0);
        }
        let k = 1.0 / gn;
        let mut e = [guess[0] * k, guess[1] * k];
        for n in 0..ROTATION_ITERATIONS {
            let (next, delta) = self.turn(e, v, big_g);
            if !delta.is_finite() {
                return (None, n);
            }
            e = next;
            if delta.abs() <= SETTLED {
                // Newton's next error is of the order of δ² (on a wide sample of stresses and
                // slopes the result agrees with the descent on Φ to 7e-15 v_eff: unit test).
                let (u, along) = self.at_direction(e, v, big_g);
                return (admissible(along).then_some(u), n + 1);
            }
        }
        (None, ROTATION_ITERATIONS)
    }

    /// Damped Newton on the convex Φ from `u` (the fallback of [`Self::rotate_counted`]).
    fn descend(
        &self,
        v: [f64; 2],
        big_g: [f64; 2],
        e0: [f64; 2],
        mut u: [f64; 2],
        veff: f64,
    ) -> [f64; 2] {
        let (a, s) = (self.drag, self.friction);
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
        u
    }
}

/// The grain velocity `(ux, uy)` (m s⁻¹) from the algebraic balance of the model (module docs of `saltation`),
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

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(target_arch = "x86_64")]
    use crate::saltation::lane::F4Avx;
    use crate::saltation::lane::{F4, Pack};
    use crate::saltation::uniform;

    /// A deterministic sample of `n` cells `[tx, ty, sx, sy]`: shear stresses (up to 2 Pa,
    /// u* ≈ 1.3 m/s, at up to ±1.2 rad from x) and slopes (up to ±0.9 along each axis: beyond
    /// the angle of repose).
    pub(super) fn sample(n: usize) -> Vec<[f64; 4]> {
        let mut next = uniform(0x2545_f491_4f6c_dd1d);
        (0..n)
            .map(|_| {
                let (t, ang) = (2.0 * next(), 2.4 * (next() - 0.5));
                [
                    t * ang.cos(),
                    t * ang.sin(),
                    1.8 * (next() - 0.5),
                    1.8 * (next() - 0.5),
                ]
            })
            .collect()
    }

    /// The balance residual `|A|w|w − s û − G|` relative to `s + A v_eff²`.
    pub(super) fn residual(b: &GrainBalance, [tx, ty, sx, sy]: [f64; 4], u: [f64; 2]) -> f64 {
        let tau = norm(tx, ty);
        let veff = b.v_eff((tau / b.rho_air).sqrt());
        // v_eff along τ, along +x where τ = 0.
        let (vx, vy) = if tau > 0.0 {
            (veff * tx / tau, veff * ty / tau)
        } else {
            (veff, 0.0)
        };
        let (wx, wy) = (vx - u[0], vy - u[1]);
        let (wn, un) = (norm(wx, wy), norm(u[0], u[1]));
        let fx = b.drag * wx * wn - b.friction * u[0] / un - b.g * sx;
        let fy = b.drag * wy * wn - b.friction * u[1] / un - b.g * sy;
        norm(fx, fy) / (b.friction + b.drag * veff * veff)
    }

    #[test]
    fn the_direction_newton_agrees_with_the_descent_on_phi_and_rarely_falls_back() {
        let b = GrainBalance::new(&SaltationParams::default());
        let (mut moving, mut fallback, mut corrections, mut most) = (0usize, 0usize, 0usize, 0);
        let mut worst: f64 = 0.0;
        for c in sample(200_000) {
            let [tx, ty, sx, sy] = c;
            let (u, _, un) = b.solve_with_norms(tx, ty, sx, sy);
            if un == 0.0 {
                continue;
            }
            moving += 1;
            // The descent on Φ from the same start, as the solver had it before.
            let tau = norm(tx, ty);
            let veff = b.v_eff((tau / b.rho_air).sqrt());
            let v = [veff * tx / tau, veff * ty / tau];
            let big_g = [b.g * sx, b.g * sy];
            let p = [
                b.drag * veff * v[0] - big_g[0],
                b.drag * veff * v[1] - big_g[1],
            ];
            let pn = norm(p[0], p[1]);
            let e0 = [p[0] / pn, p[1] / pn];
            let r = [
                (b.friction * e0[0] + big_g[0]) / b.drag,
                (b.friction * e0[1] + big_g[1]) / b.drag,
            ];
            let k = 1.0 / norm(r[0], r[1]).sqrt();
            let start = [v[0] - r[0] * k, v[1] - r[1] * k];
            let reference = b.descend(v, big_g, e0, start, veff);
            let (rotated, n) = b.rotate_counted(v, big_g, start);
            match rotated {
                Some(_) => {
                    corrections += n;
                    most = most.max(n);
                }
                None => fallback += 1,
            }
            let d = norm(u[0] - reference[0], u[1] - reference[1]) / veff;
            worst = worst.max(d);
            assert!(d <= 1e-12, "{c:?}: {u:?} vs descent {reference:?}");
            let res = residual(&b, c, u);
            assert!(res <= 1e-13, "{c:?}: residual {res:e}");
            assert_eq!(un, norm(u[0], u[1]));
        }
        println!(
            "{moving} moving, {fallback} fallbacks, {:.2} corrections on average, at most {most}, \
             largest difference {worst:e} v_eff",
            corrections as f64 / (moving - fallback) as f64
        );
        assert!(moving > 100_000, "{moving}");
        assert!(
            fallback * 1000 <= moving,
            "{fallback} of {moving} fell back"
        );
    }

    /// Each lane of the four-lane arithmetic computes the bits of the one-cell code.
    #[test]
    fn four_lanes_compute_the_bits_of_one_cell() {
        let b = GrainBalance::new(&SaltationParams::default());
        four_lanes_against_one_cell::<F4>(&b);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            /// # Safety
            /// Only where AVX is available.
            #[target_feature(enable = "avx")]
            unsafe fn in_avx(b: &GrainBalance) {
                four_lanes_against_one_cell::<F4Avx>(b);
            }
            // SAFETY: AVX is available (checked above).
            unsafe { in_avx(&b) };
        }
    }

    /// The body of [`four_lanes_compute_the_bits_of_one_cell`] for the lanes of `Q`.
    #[inline(always)]
    fn four_lanes_against_one_cell<Q: Pack>(b: &GrainBalance) {
        let cells = sample(4000);
        for c in cells.chunks_exact(4) {
            let lane = |k: usize| Q::load8(std::array::from_fn(|l| c[l.min(3)][k]));
            let st = b.start(lane(0), lane(1), lane(2), lane(3));
            let e = [lane(0), lane(1)];
            let (turned, delta) = b.turn(e, st.v, st.big_g);
            let (u, along) = b.at_direction(e, st.v, st.big_g);
            for (l, cell) in c.iter().enumerate() {
                let one = b.start(cell[0], cell[1], cell[2], cell[3]);
                let e1 = [cell[0], cell[1]];
                let (t1, d1) = b.turn(e1, one.v, one.big_g);
                let (u1, a1) = b.at_direction(e1, one.v, one.big_g);
                let four = [
                    st.tau,
                    st.veff,
                    st.v[0],
                    st.v[1],
                    st.pn,
                    st.e0[0],
                    st.along[1],
                    turned[0],
                    turned[1],
                    delta,
                    u[0],
                    u[1],
                    along,
                ]
                .map(|x| x.lanes8()[l].to_bits());
                let single = [
                    one.tau,
                    one.veff,
                    one.v[0],
                    one.v[1],
                    one.pn,
                    one.e0[0],
                    one.along[1],
                    t1[0],
                    t1[1],
                    d1,
                    u1[0],
                    u1[1],
                    a1,
                ]
                .map(f64::to_bits);
                assert_eq!(four, single, "{cell:?}");
            }
        }
    }

    /// [`exact_square_root`]'s range: `sqrt(x · x)` is `|x|` bit for bit at its ends, at zero
    /// and on a sample of every binade in between (both signs).
    #[test]
    fn the_square_root_of_a_square_is_exact_in_the_range() {
        let exact = |x: f64| (x * x).sqrt().to_bits() == x.abs().to_bits();
        let (lo, hi) = (2.0f64.powi(-511), 2.0f64.powi(511));
        assert!(exact_square_root(lo) && exact_square_root(hi) && exact_square_root(-0.0));
        assert!(!exact_square_root(lo * (1.0 - f64::EPSILON)) && !exact_square_root(hi * 1.5));
        assert!(!exact_square_root(f64::NAN) && !exact_square_root(f64::INFINITY));
        let mut next = uniform(0x9e37_79b9_7f4a_7c15);
        let mut checked = 0;
        for e in -511..511 {
            for _ in 0..64 {
                let m = 1.0 + next();
                for v in [m * 2.0f64.powi(e), -m * 2.0f64.powi(e)] {
                    if exact_square_root(v) {
                        assert!(exact(v), "{v:e}");
                        checked += 1;
                    }
                }
            }
        }
        assert!(exact(0.0) && exact(-0.0) && exact(lo) && exact(hi));
        assert!(checked > 100_000, "{checked}");
    }
}
