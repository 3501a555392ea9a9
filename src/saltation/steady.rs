//! The component: steady saltation on the grid, marched downwind in x.

use ndarray::Array2;

use super::SaltationParams;
use super::cell::{bare, riccati};
use super::grain::GrainBalance;
use crate::error::Error;
use crate::model::{Field, Model, StepInfo};
use crate::surface::{Grid, State};

/// Flux scale (kg m⁻¹ s⁻¹) below which the periodic-x residual is measured absolutely: the
/// residual is `max_j |q_out − q_in| / max(q_max, PERIODIC_FLUX_SCALE)`, so a field whose flux
/// dies out (below threshold) converges instead of chasing relative changes of vanishing fluxes.
pub const PERIODIC_FLUX_SCALE: f64 = 1e-3;

/// Most symmetric Gauss–Seidel sweeps of the lateral coupling in one column.
const LATERAL_SWEEPS: usize = 1000;
/// Relative change of the column's densities at which the lateral sweeps stop.
const LATERAL_TOLERANCE: f64 = 1e-14;

/// Cell kinds of the march.
const BLOCKED: u8 = 0;
const ERODIBLE: u8 = 1;
const BARE: u8 = 2;

/// Steady two-dimensional saltation with a saturation length (DESIGN §2.3; Sauermann, Kroy &
/// Herrmann 2001; Schwämmle & Herrmann, *Modelling transverse dunes*).
///
/// Solves `div(ρ u) = Γ` with the grain velocity of [`super::grain_velocity`] in every cell and
/// writes the face fluxes `qx`, `qy` (kg m⁻¹ s⁻¹, DESIGN §2.4), the cell-mean grain density
/// `rho` (kg m⁻²) and the grain velocity `ux`, `uy` (m s⁻¹) into the [`State`]. It reads `h`,
/// `ground`, `tau_x`, `tau_y` (Pa), `bubble` and, on an open x axis, `inflow`. The equations,
/// the exact per-cell integration, the lateral coupling and the boundary treatment are in the
/// [module documentation](super).
///
/// * **Output faces**: `qx[[j, i + 1]]` is the flux leaving cell `(j, i)` downwind, which is
///   the flux entering cell `(j, i + 1)`; it is zero out of a bubble cell or where the grains
///   stop. Open x: `qx[[j, 0]] = inflow[j]`. Periodic x or y: first and last face equal.
///   Nothing enters through an open y edge.
/// * **Accuracy**: exact (to round-off) for coefficients uniform over a cell, so a flat bed
///   reproduces the logistic relaxation at any `dx / l_s`.
/// * **Cost**: allocation-free after [`Steady2D::new`]; one pass on an open x axis, a few on a
///   periodic one (reported in [`StepInfo::iterations`], with the residual).
///
/// ```
/// use dunefield::saltation::{SaltationParams, Steady2D, saturated};
/// use dunefield::surface::{BoundaryKind, Grid};
/// use dunefield::State;
///
/// // A 50 m flat sand bed under u* = 0.5 m/s, fed at its inlet with 20 % of saturation.
/// let params = SaltationParams { entrainment_floor: 0.0, ..SaltationParams::default() };
/// let grid = Grid::profile(50, 1.0, BoundaryKind::Open)?;
/// let mut state = State::flat(&grid, 1.0)?;
/// state.tau_x.fill(params.rho_air * 0.5 * 0.5);
/// let sat = saturated(0.5, &params)?;
/// state.inflow.fill(0.2 * sat.q_s);
///
/// let mut saltation = Steady2D::new(&grid, params)?;
/// saltation.flux_into(&mut state)?;
///
/// // Downwind, the flux follows the logistic law towards saturation.
/// let x = 3.0;
/// let logistic = sat.q_s / (1.0 + (1.0 / 0.2 - 1.0) * (-x / sat.l_s).exp());
/// assert!((state.qx[[0, 3]] - logistic).abs() < 1e-12 * sat.q_s);
/// # Ok::<(), dunefield::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Steady2D {
    grid: Grid,
    params: SaltationParams,
    balance: GrainBalance,
    tau_t: f64,
    /// Cell kind: [`BLOCKED`], [`ERODIBLE`] or [`BARE`].
    kind: Array2<u8>,
    /// Linear rate `a = 1/Ts` (s⁻¹; negative below threshold).
    a: Array2<f64>,
    /// Quadratic rate `b = a/ρs` (m² kg⁻¹ s⁻¹).
    b: Array2<f64>,
    /// Whether lateral transport couples cells (false on a single periodic row, where a cell
    /// exchanges sand only with itself).
    lateral: bool,
}

impl Steady2D {
    /// A saltation component for `grid` with `params`.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if a parameter is invalid ([`SaltationParams::validate`]).
    pub fn new(grid: &Grid, params: SaltationParams) -> Result<Self, Error> {
        params.validate()?;
        Ok(Steady2D {
            grid: *grid,
            params,
            balance: GrainBalance::new(&params),
            tau_t: params.tau_t(),
            kind: Array2::from_elem(grid.shape(), BLOCKED),
            a: Array2::zeros(grid.shape()),
            b: Array2::zeros(grid.shape()),
            lateral: !(grid.ny() == 1 && grid.y_boundary().is_periodic()),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &SaltationParams {
        &self.params
    }

    /// The grid this component was built for.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Computes the steady saltation fluxes of `state` (see [`Steady2D`]): reads `h`, `ground`,
    /// `tau_x`, `tau_y`, `bubble`, `inflow`; writes `qx`, `qy`, `rho`, `ux`, `uy`.
    ///
    /// Returns the number of march passes (1 on an open x axis) and, on a periodic x axis,
    /// the final inlet residual. The ledger is empty: saltation moves no sand by itself.
    ///
    /// # Errors
    /// [`Error::GridMismatch`], [`Error::ShapeMismatch`], [`Error::NonFinite`] for a
    /// non-finite `h`, `ground`, `tau_x`, `tau_y` or `inflow`, [`Error::BadParameter`] for a
    /// negative `inflow`, [`Error::NotConverged`] if the periodic iteration (or a column's
    /// lateral sweeps) did not converge — the fluxes of the last pass are then in `state`.
    pub fn flux_into(&mut self, state: &mut State) -> Result<StepInfo, Error> {
        self.grid.ensure_same(state.grid())?;
        state.check_shapes()?;
        self.prepare(state)?;
        let (ny, nx) = self.grid.shape();
        let mut info = StepInfo::default();
        if !self.grid.x_boundary().is_periodic() {
            for j in 0..ny {
                let q = state.inflow[j];
                if !q.is_finite() {
                    return Err(Error::NonFinite {
                        field: "inflow",
                        j,
                        i: 0,
                        value: q,
                    });
                }
                if q < 0.0 {
                    return Err(Error::param("inflow", q, "finite and >= 0"));
                }
                state.qx[[j, 0]] = q;
            }
            self.march(state, false)?;
            info.iterations = 1;
        } else {
            // Warm start from the previous inlet flux.
            for j in 0..ny {
                let q = state.qx[[j, 0]];
                if !(q.is_finite() && q >= 0.0) {
                    state.qx[[j, 0]] = 0.0;
                }
            }
            let mut residual = f64::INFINITY;
            let mut passes = 0;
            while passes < self.params.max_iterations {
                let pass = self.march(state, passes > 0);
                passes += 1;
                let mut diff: f64 = 0.0;
                for j in 0..ny {
                    diff = diff.max((state.qx[[j, nx]] - state.qx[[j, 0]]).abs());
                    state.qx[[j, 0]] = state.qx[[j, nx]];
                }
                let qmax = pass?;
                residual = diff / qmax.max(PERIODIC_FLUX_SCALE);
                if residual <= self.params.periodic_tolerance {
                    break;
                }
            }
            info.iterations = passes;
            info.residual = residual;
            if residual > self.params.periodic_tolerance {
                return Err(Error::NotConverged {
                    component: "saltation",
                    iterations: passes,
                    residual,
                });
            }
        }
        Ok(info)
    }

    /// Grain velocity, rates and cell kinds of every cell; writes `ux`, `uy`.
    fn prepare(&mut self, state: &mut State) -> Result<(), Error> {
        let g = self.grid;
        let (ny, nx) = g.shape();
        let (px, py) = (g.x_boundary().is_periodic(), g.y_boundary().is_periodic());
        let (dx, dy) = (g.dx(), g.dy());
        let p = &self.params;
        let h = &state.h;
        // Central differences; one-sided at an open edge; zero along an axis of one cell.
        let slope = |j: usize, i: usize| -> (f64, f64) {
            let sx = if nx == 1 {
                0.0
            } else if i == 0 {
                if px {
                    (h[[j, 1]] - h[[j, nx - 1]]) / (2.0 * dx)
                } else {
                    (h[[j, 1]] - h[[j, 0]]) / dx
                }
            } else if i == nx - 1 {
                if px {
                    (h[[j, 0]] - h[[j, nx - 2]]) / (2.0 * dx)
                } else {
                    (h[[j, nx - 1]] - h[[j, nx - 2]]) / dx
                }
            } else {
                (h[[j, i + 1]] - h[[j, i - 1]]) / (2.0 * dx)
            };
            let sy = if ny == 1 {
                0.0
            } else if j == 0 {
                if py {
                    (h[[1, i]] - h[[ny - 1, i]]) / (2.0 * dy)
                } else {
                    (h[[1, i]] - h[[0, i]]) / dy
                }
            } else if j == ny - 1 {
                if py {
                    (h[[0, i]] - h[[ny - 2, i]]) / (2.0 * dy)
                } else {
                    (h[[ny - 1, i]] - h[[ny - 2, i]]) / dy
                }
            } else {
                (h[[j + 1, i]] - h[[j - 1, i]]) / (2.0 * dy)
            };
            (sx, sy)
        };
        let rate = p.g * p.gamma / (2.0 * p.alpha * self.tau_t);
        let friction = p.friction();
        for j in 0..ny {
            for i in 0..nx {
                for (field, v) in [
                    ("h", h[[j, i]]),
                    ("ground", state.ground[[j, i]]),
                    ("tau_x", state.tau_x[[j, i]]),
                    ("tau_y", state.tau_y[[j, i]]),
                ] {
                    if !v.is_finite() {
                        return Err(Error::NonFinite {
                            field,
                            j,
                            i,
                            value: v,
                        });
                    }
                }
                let (tx, ty) = (state.tau_x[[j, i]], state.tau_y[[j, i]]);
                let u = if state.bubble[[j, i]] {
                    [0.0, 0.0]
                } else {
                    let (sx, sy) = slope(j, i);
                    self.balance.solve(tx, ty, sx, sy)
                };
                let moving = u[0] > 0.0 && u[0].is_finite() && u[1].is_finite();
                if moving {
                    let speed = u[0].hypot(u[1]);
                    let common = rate / speed;
                    self.a[[j, i]] = common * (tx.hypot(ty) - self.tau_t);
                    self.b[[j, i]] = common * friction;
                    self.kind[[j, i]] = if h[[j, i]] > state.ground[[j, i]] {
                        ERODIBLE
                    } else {
                        BARE
                    };
                    state.ux[[j, i]] = u[0];
                    state.uy[[j, i]] = u[1];
                } else {
                    self.kind[[j, i]] = BLOCKED;
                    self.a[[j, i]] = 0.0;
                    self.b[[j, i]] = 0.0;
                    state.ux[[j, i]] = 0.0;
                    state.uy[[j, i]] = 0.0;
                }
            }
        }
        Ok(())
    }

    /// Exact integration across cell `(j, i)` with lateral gain `c0` (kg m⁻² s⁻¹): returns
    /// the outgoing face flux and the cell-mean density.
    fn cell(&self, state: &State, j: usize, i: usize, c0: f64) -> (f64, f64) {
        let kind = self.kind[[j, i]];
        if kind == BLOCKED {
            return (0.0, 0.0);
        }
        let ux = state.ux[[j, i]];
        let loss = if self.lateral {
            state.uy[[j, i]].abs() / self.grid.dy()
        } else {
            0.0
        };
        let t = self.grid.dx() / ux;
        let (a, b) = (self.a[[j, i]], self.b[[j, i]]);
        let mut rho0 = state.qx[[j, i]] / ux;
        let (end, integral) = if kind == ERODIBLE {
            if a > 0.0 {
                rho0 = rho0.max(self.params.entrainment_floor * a / b);
            }
            riccati(c0, a - loss, b, rho0, t)
        } else if a > 0.0 {
            bare(c0, loss, a, b, rho0, t)
        } else {
            riccati(c0, a - loss, b, rho0, t)
        };
        (end * ux, integral / t)
    }

    /// Lateral gain of cell `(j, i)` from its y neighbours, kg m⁻² s⁻¹.
    fn gain(&self, state: &State, j: usize, i: usize) -> f64 {
        let ny = self.grid.ny();
        let py = self.grid.y_boundary().is_periodic();
        let below = if j > 0 {
            Some(j - 1)
        } else if py {
            Some(ny - 1)
        } else {
            None
        };
        let above = if j + 1 < ny {
            Some(j + 1)
        } else if py {
            Some(0)
        } else {
            None
        };
        let mut gain = 0.0;
        if let Some(k) = below {
            gain += state.rho[[k, i]] * state.uy[[k, i]].max(0.0);
        }
        if let Some(k) = above {
            gain -= state.rho[[k, i]] * state.uy[[k, i]].min(0.0);
        }
        gain / self.grid.dy()
    }

    /// One downwind pass over all columns from the inlet faces `qx[[·, 0]]`. Returns the
    /// largest outgoing x face flux.
    fn march(&self, state: &mut State, warm: bool) -> Result<f64, Error> {
        let (ny, nx) = self.grid.shape();
        let mut qmax: f64 = 0.0;
        let mut failure = None;
        for i in 0..nx {
            // On a single periodic row the lateral exchange is with the cell itself: zero net.
            let lateral = self.lateral && (0..ny).any(|j| state.uy[[j, i]] != 0.0);
            if !lateral {
                for j in 0..ny {
                    let (q, mean) = self.cell(state, j, i, 0.0);
                    state.qx[[j, i + 1]] = q;
                    state.rho[[j, i]] = mean;
                }
            } else {
                if !warm {
                    for j in 0..ny {
                        state.rho[[j, i]] = 0.0;
                    }
                }
                let mut converged = false;
                let mut change = f64::INFINITY;
                for sweep in 0..LATERAL_SWEEPS {
                    let mut biggest: f64 = 0.0;
                    change = 0.0;
                    for k in 0..ny {
                        let j = if sweep % 2 == 0 { k } else { ny - 1 - k };
                        let c0 = self.gain(state, j, i);
                        let (q, mean) = self.cell(state, j, i, c0);
                        change = change.max((mean - state.rho[[j, i]]).abs());
                        biggest = biggest.max(mean);
                        state.qx[[j, i + 1]] = q;
                        state.rho[[j, i]] = mean;
                    }
                    if change <= LATERAL_TOLERANCE * biggest {
                        converged = true;
                        break;
                    }
                }
                if !converged && failure.is_none() {
                    // Finish the pass so that every face is written, then report.
                    failure = Some(Error::NotConverged {
                        component: "saltation",
                        iterations: LATERAL_SWEEPS,
                        residual: change,
                    });
                }
            }
            self.lateral_faces(state, i);
            for j in 0..ny {
                qmax = qmax.max(state.qx[[j, i + 1]]);
            }
        }
        match failure {
            None => Ok(qmax),
            Some(e) => Err(e),
        }
    }

    /// The y face fluxes of column `i` by flux-vector splitting of the cell means.
    fn lateral_faces(&self, state: &mut State, i: usize) {
        let ny = self.grid.ny();
        let py = self.grid.y_boundary().is_periodic();
        let up = |s: &State, k: usize| s.rho[[k, i]] * s.uy[[k, i]].max(0.0);
        let down = |s: &State, k: usize| s.rho[[k, i]] * s.uy[[k, i]].min(0.0);
        for j in 1..ny {
            state.qy[[j, i]] = up(state, j - 1) + down(state, j);
        }
        if py {
            let q = up(state, ny - 1) + down(state, 0);
            state.qy[[0, i]] = q;
            state.qy[[ny, i]] = q;
        } else {
            state.qy[[0, i]] = down(state, 0);
            state.qy[[ny, i]] = up(state, ny - 1);
        }
    }
}

impl Model for Steady2D {
    fn name(&self) -> &'static str {
        "saltation"
    }

    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        self.flux_into(state)
    }

    fn init(&mut self, state: &State) -> Result<(), Error> {
        self.grid.ensure_same(state.grid())?;
        state.check_shapes()
    }

    fn reads(&self) -> &'static [Field] {
        &[
            Field::Surface,
            Field::Ground,
            Field::Envelope,
            Field::Shear,
            Field::Inflow,
        ]
    }

    fn writes(&self) -> &'static [Field] {
        &[Field::Flux]
    }
}
