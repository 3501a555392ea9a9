//! The component: steady saltation on the grid, marched downwind in x.

use ndarray::{Array2, ArrayViewMut2, Axis};

use super::SaltationParams;
use super::cell::{RiccatiParts, bare, bare_d, riccati, riccati_d};
use super::grain::{GrainBalance, Row, ShiftArgs};
use crate::error::Error;
use crate::model::{Field, Model, StepInfo};
use crate::parallel;
use crate::surface::{Grid, State, all_finite};

/// Flux scale (kg m⁻¹ s⁻¹) below which the periodic-x residual is measured absolutely: the
/// residual is `max_j |q_out − q_in| / max(q_max, PERIODIC_FLUX_SCALE)`, so a field whose flux
/// dies out (below threshold) converges instead of chasing relative changes of vanishing fluxes.
pub const PERIODIC_FLUX_SCALE: f64 = 1e-3;

/// Smallest number of cells of a column that one leaf of the march integrates (a column of
/// fewer cells is one leaf: forking costs more than it saves).
const CELLS_PER_LEAF: usize = 16;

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
/// * **Threads** (feature `rayon`): the setup (grain velocity, rates) by blocks of rows and the
///   cells of each column run on rayon's current pool; the columns follow one another and each
///   column's lateral solve is serial. Results are bit-identical for any number of threads
///   (crate docs, *Threads*).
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
    /// The per-cell fields of the march, column by column.
    cols: Columns,
    /// Whether lateral transport couples cells (false on a single periodic row, where a cell
    /// exchanges sand only with itself).
    lateral: bool,
    /// Column scratch (length ny) of the linearised lateral solve.
    column: Column,
    /// Rows per leaf of the setup (see [`crate::parallel`]), and per leaf the slopes
    /// ∂h/∂x, ∂h/∂y of one row and the row scratch of the grain balance ([`Row`]; length
    /// `(2 + Row::LEN) nx`).
    rows_per_leaf: usize,
    slopes: Vec<Vec<f64>>,
    /// On a profile (`ny = 1`), per cell what the march's downwind chain needs, computed for
    /// all cells ahead of it ([`ProfileCell`]); empty on a 2-D grid.
    profile: Vec<ProfileCell>,
}

/// How a profile's march treats a cell ([`ProfileCell::how`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
enum ProfileHow {
    /// No grains move: nothing leaves, the mean is zero.
    #[default]
    Blocked,
    /// The Riccati integration from the precomputed [`RiccatiParts`]; the mean after the chain.
    Riccati,
    /// Any other cell (bare ground that may erode, no quadratic term): [`Steady2D::cell`].
    General,
}

/// One cell of a profile's march without lateral exchange: its integration split into the part
/// that does not depend on the incoming flux (`exp` included), computed for every cell before
/// the downwind chain, and the part that does, so that the chain — serial by nature: each cell
/// waits for its upwind neighbour — carries a few multiplications and divisions per cell
/// instead of an `exp` and a `ln`. The same operations as [`Steady2D::cell`], bit for bit.
#[derive(Debug, Clone, Copy, Default)]
struct ProfileCell {
    how: ProfileHow,
    /// Travel time across the cell, `dx / ux`, s.
    t: f64,
    /// The entrainment floor of the incoming density (−∞ where none applies).
    floor: f64,
    parts: RiccatiParts,
    /// For a Riccati cell the `x` of [`RiccatiParts::end`], from which the mean follows
    /// (NaN where the incoming density was zero: the mean is then zero); else the mean itself.
    x_or_mean: f64,
}

/// The per-cell inputs of the exact integration across a cell ([`Steady2D::cell_setup`]).
#[derive(Debug, Clone, Copy)]
struct CellSetup {
    /// Grain velocity along x, m s⁻¹ (> 0).
    ux: f64,
    /// Travel time across the cell, `dx / ux`, s.
    t: f64,
    /// Linear and quadratic rates (see [`Columns`]).
    a: f64,
    b: f64,
    /// Lateral loss rate `|uy| / dy`, s⁻¹ (0 without lateral exchange).
    loss: f64,
    /// The entrainment floor of the incoming density on erodible sand above the threshold
    /// (−∞ elsewhere: no floor).
    floor: f64,
    /// Bare ground that could erode: the density switches between branches ([`bare`]).
    bare_branches: bool,
}

/// The fields the downwind march reads and writes, stored **column-major** (`[[i, j]]`, shape
/// `(nx, ny)`; faces `(nx + 1, ny)` and `(nx, ny + 1)`): the march visits one column at a time
/// and couples its cells in y, so this keeps its memory access contiguous. Filled by
/// `prepare` (rates, kinds, grain velocity) and the march; the fluxes and means are copied
/// into the row-major [`State`] once at the end.
#[derive(Debug, Clone, Default)]
struct Columns {
    /// Cell kind: [`BLOCKED`], [`ERODIBLE`] or [`BARE`].
    kind: Array2<u8>,
    /// Linear rate `a = 1/Ts` (s⁻¹; negative below threshold).
    a: Array2<f64>,
    /// Quadratic rate `b = a/ρs` (m² kg⁻¹ s⁻¹).
    b: Array2<f64>,
    /// Grain velocity, m s⁻¹ (a copy of `State::ux`, `State::uy`).
    ux: Array2<f64>,
    uy: Array2<f64>,
    /// Face fluxes, kg m⁻¹ s⁻¹, and cell-mean density, kg m⁻².
    qx: Array2<f64>,
    qy: Array2<f64>,
    rho: Array2<f64>,
}

impl Columns {
    fn new(grid: &Grid) -> Self {
        let (ny, nx) = grid.shape();
        Columns {
            kind: Array2::from_elem((nx, ny), BLOCKED),
            a: Array2::zeros((nx, ny)),
            b: Array2::zeros((nx, ny)),
            ux: Array2::zeros((nx, ny)),
            uy: Array2::zeros((nx, ny)),
            qx: Array2::zeros((nx + 1, ny)),
            qy: Array2::zeros((nx, ny + 1)),
            rho: Array2::zeros((nx, ny)),
        }
    }

    /// Copies the march's fluxes and means into `state` (row-major).
    fn write_back(&self, state: &mut State) {
        state.qx.assign(&self.qx.t());
        state.qy.assign(&self.qy.t());
        state.rho.assign(&self.rho.t());
    }
}

/// The fields the setup reads (row-major, the whole grid).
struct SetupInput<'a> {
    h: &'a Array2<f64>,
    ground: &'a Array2<f64>,
    tau_x: &'a Array2<f64>,
    tau_y: &'a Array2<f64>,
    bubble: &'a Array2<bool>,
}

/// What the setup of a block of rows writes: the column-major fields of [`Columns`] (shape
/// `(nx, rows)`), the grain velocity of the state (shape `(rows, nx)`), and the slope scratch
/// of the block's leaves.
struct SetupPart<'a> {
    kind: ArrayViewMut2<'a, u8>,
    a: ArrayViewMut2<'a, f64>,
    b: ArrayViewMut2<'a, f64>,
    col_ux: ArrayViewMut2<'a, f64>,
    col_uy: ArrayViewMut2<'a, f64>,
    ux: ArrayViewMut2<'a, f64>,
    uy: ArrayViewMut2<'a, f64>,
    slopes: &'a mut [Vec<f64>],
}

impl SetupPart<'_> {
    /// The first `leaves` leaves (the first `rows` rows, at most all) and the rest.
    fn split(self, leaves: usize, rows: usize) -> (Self, Self) {
        let rows = rows.min(self.ux.nrows());
        let leaves = leaves.min(self.slopes.len());
        fn col(
            v: ArrayViewMut2<'_, f64>,
            rows: usize,
        ) -> (ArrayViewMut2<'_, f64>, ArrayViewMut2<'_, f64>) {
            v.split_at(Axis(1), rows)
        }
        let (kind0, kind1) = self.kind.split_at(Axis(1), rows);
        let (a0, a1) = col(self.a, rows);
        let (b0, b1) = col(self.b, rows);
        let (cux0, cux1) = col(self.col_ux, rows);
        let (cuy0, cuy1) = col(self.col_uy, rows);
        let (ux0, ux1) = self.ux.split_at(Axis(0), rows);
        let (uy0, uy1) = self.uy.split_at(Axis(0), rows);
        let (s0, s1) = self.slopes.split_at_mut(leaves);
        (
            SetupPart {
                kind: kind0,
                a: a0,
                b: b0,
                col_ux: cux0,
                col_uy: cuy0,
                ux: ux0,
                uy: uy0,
                slopes: s0,
            },
            SetupPart {
                kind: kind1,
                a: a1,
                b: b1,
                col_ux: cux1,
                col_uy: cuy1,
                ux: ux1,
                uy: uy1,
                slopes: s1,
            },
        )
    }
}

/// Per-column scratch of the linearised lateral coupling, allocated in [`Steady2D::new`].
#[derive(Debug, Clone, Default)]
struct Column {
    /// Per cell of the column, the integration with the upwind gain:
    /// `[gain, end, d_end, lo, up, rhs]` (lateral) or `[q, mean, …]` (no lateral exchange).
    cells: Vec<[f64; 6]>,
    /// Linearisation gain `c0*` of each cell, kg m⁻² s⁻¹.
    gain: Vec<f64>,
    /// Outgoing face flux at `c0*` and its derivative in `c0` (kg m⁻¹ s⁻¹, m).
    end: Vec<f64>,
    d_end: Vec<f64>,
    /// Sub- and super-diagonal of the (cyclic) tridiagonal system for the cell means.
    lo: Vec<f64>,
    up: Vec<f64>,
    /// Right-hand side in, solution (the cell means) out.
    x: Vec<f64>,
    /// Elimination scratch.
    cp: Vec<f64>,
    bb: Vec<f64>,
    den: Vec<f64>,
    z: Vec<f64>,
    /// The column's outgoing x fluxes and means of the previous pass, kg m⁻¹ s⁻¹ and kg m⁻²
    /// (the repeated march's early end).
    prev_q: Vec<f64>,
    prev_rho: Vec<f64>,
}

impl Column {
    fn new(ny: usize) -> Self {
        let v = || vec![0.0; ny];
        Column {
            cells: vec![[0.0; 6]; ny],
            gain: v(),
            end: v(),
            d_end: v(),
            lo: v(),
            up: v(),
            x: v(),
            cp: v(),
            bb: v(),
            den: v(),
            z: v(),
            prev_q: v(),
            prev_rho: v(),
        }
    }
}

/// [`Error::NonFinite`] for the first non-finite `h`, `ground`, `tau_x` or `tau_y` in memory
/// order (cell by cell, in that order of the fields within a cell).
fn check_finite(state: &State) -> Result<(), Error> {
    let fields = [
        ("h", &state.h),
        ("ground", &state.ground),
        ("tau_x", &state.tau_x),
        ("tau_y", &state.tau_y),
    ];
    if fields.iter().all(|(_, f)| all_finite(f)) {
        return Ok(());
    }
    for ((j, i), _) in state.h.indexed_iter() {
        for (field, f) in fields {
            let value = f[[j, i]];
            if !value.is_finite() {
                return Err(Error::NonFinite { field, j, i, value });
            }
        }
    }
    Ok(())
}

/// Thomas elimination of `lo[j] x[j−1] + bb[j] x[j] + up[j] x[j+1] = x[j]` (no corner terms,
/// `lo[0]` and `up[n−1]` ignored), in place in `x`, and of a second right-hand side of the same
/// matrix in `z` if given (the cyclic systems' Sherman–Morrison vector). Stable without pivoting
/// for the diagonally dominant systems here. The elimination of the matrix and the forward
/// sweeps run in one loop, so that their chains of divisions overlap; each value is computed by
/// the same operations as in separate sweeps.
fn thomas(
    lo: &[f64],
    bb: &[f64],
    up: &[f64],
    x: &mut [f64],
    z: Option<&mut [f64]>,
    cp: &mut [f64],
    den: &mut [f64],
) {
    match z {
        Some(z) => eliminate::<true>(lo, bb, up, x, z, cp, den),
        None => eliminate::<false>(lo, bb, up, x, &mut [], cp, den),
    }
}

/// [`thomas`], with the second right-hand side `z` swept only if `BOTH` (else `z` is not
/// read and may be empty): one loop body for both cases.
#[inline(always)]
fn eliminate<const BOTH: bool>(
    lo: &[f64],
    bb: &[f64],
    up: &[f64],
    x: &mut [f64],
    z: &mut [f64],
    cp: &mut [f64],
    den: &mut [f64],
) {
    let n = x.len();
    let (lo, bb, up, cp, den) = (&lo[..n], &bb[..n], &up[..n], &mut cp[..n], &mut den[..n]);
    let z = if BOTH { &mut z[..n] } else { z };
    den[0] = bb[0];
    cp[0] = up[0] / den[0];
    x[0] /= den[0];
    if BOTH {
        z[0] /= den[0];
    }
    for j in 1..n {
        den[j] = bb[j] - lo[j] * cp[j - 1];
        cp[j] = up[j] / den[j];
        x[j] = (x[j] - lo[j] * x[j - 1]) / den[j];
        if BOTH {
            z[j] = (z[j] - lo[j] * z[j - 1]) / den[j];
        }
    }
    for j in (0..n - 1).rev() {
        x[j] -= cp[j] * x[j + 1];
        if BOTH {
            z[j] -= cp[j] * z[j + 1];
        }
    }
}

impl Steady2D {
    /// A saltation component for `grid` with `params`.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if a parameter is invalid ([`SaltationParams::validate`]).
    pub fn new(grid: &Grid, params: SaltationParams) -> Result<Self, Error> {
        params.validate()?;
        // Leaves of whole cache lines of the column-major fields (8 f64).
        let rows_per_leaf = parallel::leaf_len(grid.ny(), 8);
        Ok(Steady2D {
            grid: *grid,
            params,
            balance: GrainBalance::new(&params),
            tau_t: params.tau_t(),
            cols: Columns::new(grid),
            lateral: !(grid.ny() == 1 && grid.y_boundary().is_periodic()),
            column: Column::new(grid.ny()),
            rows_per_leaf,
            slopes: vec![
                vec![0.0; (2 + Row::LEN) * grid.nx()];
                parallel::leaf_count(grid.ny(), rows_per_leaf)
            ],
            profile: vec![ProfileCell::default(); if grid.ny() == 1 { grid.nx() } else { 0 }],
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
    /// negative `inflow`, [`Error::NotConverged`] if the periodic iteration did not converge —
    /// the fluxes of the last pass are then in `state`.
    pub fn flux_into(&mut self, state: &mut State) -> Result<StepInfo, Error> {
        self.grid.ensure_same(state.grid())?;
        state.check_shapes()?;
        check_finite(state)?;
        let mut m = std::mem::take(&mut self.cols);
        let mut slopes = std::mem::take(&mut self.slopes);
        let mut column = std::mem::take(&mut self.column);
        let mut profile = std::mem::take(&mut self.profile);
        let this = &*self;
        let result =
            parallel::on_pool(|| this.solve(state, &mut m, &mut slopes, &mut column, &mut profile));
        self.cols = m;
        self.slopes = slopes;
        self.column = column;
        self.profile = profile;
        result
    }

    /// [`Self::flux_into`] after the checks, with the scratch taken out of `self`.
    fn solve(
        &self,
        state: &mut State,
        m: &mut Columns,
        slopes: &mut [Vec<f64>],
        column: &mut Column,
        profile: &mut [ProfileCell],
    ) -> Result<StepInfo, Error> {
        self.prepare(state, m, slopes);
        // A profile without lateral exchange marches its cells from precomputed parts.
        let coupled = self.lateral && m.uy.iter().any(|&u| u != 0.0);
        let mut profile = if profile.is_empty() || coupled {
            None
        } else {
            self.prepare_profile(m, profile);
            Some(profile)
        };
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
                m.qx[[0, j]] = q;
            }
            self.march(m, column, profile.as_deref_mut(), false);
            info.iterations = 1;
        } else {
            // Warm start from the previous inlet flux.
            for j in 0..ny {
                let q = state.qx[[j, 0]];
                m.qx[[0, j]] = if q.is_finite() && q >= 0.0 { q } else { 0.0 };
            }
            let mut residual = f64::INFINITY;
            let mut passes = 0;
            while passes < self.params.max_iterations {
                // From the second pass on, a column whose outputs repeat the previous pass's
                // bit for bit ends the pass (see `march`).
                let qmax = self.march(m, column, profile.as_deref_mut(), passes > 0);
                passes += 1;
                let mut diff: f64 = 0.0;
                for j in 0..ny {
                    diff = diff.max((m.qx[[nx, j]] - m.qx[[0, j]]).abs());
                    m.qx[[0, j]] = m.qx[[nx, j]];
                }
                residual = diff / qmax.max(PERIODIC_FLUX_SCALE);
                if residual <= self.params.periodic_tolerance {
                    break;
                }
            }
            info.iterations = passes;
            info.residual = residual;
            if residual > self.params.periodic_tolerance {
                m.write_back(state);
                return Err(Error::NotConverged {
                    component: "saltation",
                    iterations: passes,
                    residual,
                });
            }
        }
        m.write_back(state);
        Ok(info)
    }

    /// Grain velocity, rates and cell kinds of every cell; writes `ux`, `uy`. Row by row in
    /// memory order, with the slopes of a row computed once into the leaf's scratch; the leaves
    /// (blocks of rows) are independent ([`crate::parallel`]).
    fn prepare(&self, state: &mut State, m: &mut Columns, slopes: &mut [Vec<f64>]) {
        let len = self.rows_per_leaf;
        let part = SetupPart {
            kind: m.kind.view_mut(),
            a: m.a.view_mut(),
            b: m.b.view_mut(),
            col_ux: m.ux.view_mut(),
            col_uy: m.uy.view_mut(),
            ux: state.ux.view_mut(),
            uy: state.uy.view_mut(),
            slopes,
        };
        let input = SetupInput {
            h: &state.h,
            ground: &state.ground,
            tau_x: &state.tau_x,
            tau_y: &state.tau_y,
            bubble: &state.bubble,
        };
        let leaves = parallel::leaf_count(self.grid.ny(), len);
        let done: Result<(), std::convert::Infallible> = parallel::for_each_leaf(
            part,
            0..leaves,
            &|part: SetupPart<'_>, n| part.split(n, n * len),
            &|part, k| {
                self.prepare_rows(&input, part, k * len);
                Ok(())
            },
        );
        let Ok(()) = done;
    }

    /// [`Self::prepare`] on the rows `j0..j0 + part.rows()`.
    fn prepare_rows(&self, input: &SetupInput<'_>, mut part: SetupPart<'_>, j0: usize) {
        let g = self.grid;
        let (ny, nx) = g.shape();
        let (px, py) = (g.x_boundary().is_periodic(), g.y_boundary().is_periodic());
        let (dx, dy) = (g.dx(), g.dy());
        let p = &self.params;
        let rate = p.g * p.gamma / (2.0 * p.alpha * self.tau_t);
        let friction = p.friction();
        let slip = p.slip();
        let shift = ShiftArgs {
            rate,
            slip,
            tau_t: self.tau_t,
            dx,
        };
        let (raw, rest) = part.slopes[0].split_at_mut(2 * nx);
        let (sx, sy) = raw.split_at_mut(nx);
        let mut row = Row::new(rest, nx);
        for jj in 0..part.ux.nrows() {
            let j = j0 + jj;
            let h = input.h.row(j);
            let h = h.as_slice().expect("standard layout");
            // Central differences; one-sided at an open edge; zero along an axis of one cell.
            if nx == 1 {
                sx[0] = 0.0;
            } else {
                sx[0] = if px {
                    (h[1] - h[nx - 1]) / (2.0 * dx)
                } else {
                    (h[1] - h[0]) / dx
                };
                for i in 1..nx - 1 {
                    sx[i] = (h[i + 1] - h[i - 1]) / (2.0 * dx);
                }
                sx[nx - 1] = if px {
                    (h[0] - h[nx - 2]) / (2.0 * dx)
                } else {
                    (h[nx - 1] - h[nx - 2]) / dx
                };
            }
            if ny == 1 {
                sy.fill(0.0);
            } else {
                let (lo, hi, d) = if j == 0 {
                    if py {
                        (ny - 1, 1, 2.0 * dy)
                    } else {
                        (0, 1, dy)
                    }
                } else if j == ny - 1 {
                    if py {
                        (ny - 2, 0, 2.0 * dy)
                    } else {
                        (ny - 2, ny - 1, dy)
                    }
                } else {
                    (j - 1, j + 1, 2.0 * dy)
                };
                let (below, above) = (input.h.row(lo), input.h.row(hi));
                for ((s, &a), &b) in sy.iter_mut().zip(above).zip(below) {
                    *s = (a - b) / d;
                }
            }
            let ground = input.ground.row(j);
            let (tau_x, tau_y) = (input.tau_x.row(j), input.tau_y.row(j));
            let bubble = input.bubble.row(j);
            let bubble = bubble.as_slice().expect("standard layout");
            // Sample the cell's coefficients a fraction θ of a cell downwind of its centre
            // (see `sampling_shift`), towards the next cell unless that one is in a bubble or
            // beyond an open outlet. (Bubble cells get no grain velocity.) First, for every
            // cell, the argument `dx / ls` of the shift, with the saturation length of the flat
            // bed at the cell's stress (slope ignored), NaN below the threshold, four cells per
            // instruction (`GrainBalance::shift_arguments`); `row.speed` is scratch until the
            // grain balance.
            let (tx_row, ty_row) = (
                tau_x.as_slice().expect("standard layout"),
                tau_y.as_slice().expect("standard layout"),
            );
            self.balance
                .shift_arguments(row.speed, tx_row, ty_row, &shift);
            for i in 0..nx {
                let (mut tx, mut ty) = (tau_x[i], tau_y[i]);
                let (mut sxi, mut syi) = (sx[i], sy[i]);
                let next = g.x_after(i).filter(|&n| !bubble[i] && !bubble[n]);
                let r = row.speed[i];
                if let Some(n) = next.filter(|_| !r.is_nan()) {
                    let theta = sampling_shift(r);
                    tx += theta * (tau_x[n] - tx);
                    ty += theta * (tau_y[n] - ty);
                    sxi += theta * (sx[n] - sxi);
                    syi += theta * (sy[n] - syi);
                }
                (row.tx[i], row.ty[i], row.sx[i], row.sy[i]) = (tx, ty, sxi, syi);
            }
            // The grain velocity with |τ| (of the sampled stress) and |u|, the row in lockstep.
            self.balance.solve_row(&mut row, bubble);
            for i in 0..nx {
                let (u, tau, speed) = ([row.ux[i], row.uy[i]], row.tau[i], row.speed[i]);
                let moving = u[0] > 0.0 && u[0].is_finite() && u[1].is_finite();
                let (a, b, kind, u) = if moving {
                    let common = rate / speed;
                    let kind = if h[i] > ground[i] { ERODIBLE } else { BARE };
                    (common * (tau - self.tau_t), common * friction, kind, u)
                } else {
                    (0.0, 0.0, BLOCKED, [0.0, 0.0])
                };
                part.a[[i, jj]] = a;
                part.b[[i, jj]] = b;
                part.kind[[i, jj]] = kind;
                (part.ux[[jj, i]], part.uy[[jj, i]]) = (u[0], u[1]);
                (part.col_ux[[i, jj]], part.col_uy[[i, jj]]) = (u[0], u[1]);
            }
        }
    }

    /// Exact integration across cell `(j, i)` with lateral gain `c0` (kg m⁻² s⁻¹): returns
    /// the outgoing face flux and the cell-mean density.
    fn cell(&self, m: &Columns, j: usize, i: usize, c0: f64) -> (f64, f64) {
        let [q, mean, _, _] = self.cell_with(m, j, i, c0, false);
        (q, mean)
    }

    /// As [`Self::cell`], returning `[q, mean, ∂q/∂c0, ∂mean/∂c0]`; the derivatives only if
    /// `derivative` (else zero).
    fn cell_with(&self, m: &Columns, j: usize, i: usize, c0: f64, derivative: bool) -> [f64; 4] {
        let Some(CellSetup {
            ux,
            t,
            a,
            b,
            loss,
            floor,
            bare_branches,
        }) = self.cell_setup(m, j, i)
        else {
            return [0.0; 4];
        };
        let rho0 = (m.qx[[i, j]] / ux).max(floor);
        let [end, integral, d_end, d_integral] = match (bare_branches, derivative) {
            (true, true) => bare_d(c0, loss, a, b, rho0, t),
            (false, true) => riccati_d(c0, a - loss, b, rho0, t),
            (true, false) => {
                let (e, m) = bare(c0, loss, a, b, rho0, t);
                [e, m, 0.0, 0.0]
            }
            (false, false) => {
                let (e, m) = riccati(c0, a - loss, b, rho0, t);
                [e, m, 0.0, 0.0]
            }
        };
        [end * ux, integral / t, d_end * ux, d_integral / t]
    }

    /// What the integration of cell `(j, i)` takes from the setup, before the incoming flux and
    /// the lateral gain: `None` where no grains move (a blocked cell).
    #[inline(always)]
    fn cell_setup(&self, m: &Columns, j: usize, i: usize) -> Option<CellSetup> {
        let kind = m.kind[[i, j]];
        if kind == BLOCKED {
            return None;
        }
        let ux = m.ux[[i, j]];
        let (a, b) = (m.a[[i, j]], m.b[[i, j]]);
        Some(CellSetup {
            ux,
            t: self.grid.dx() / ux,
            a,
            b,
            loss: if self.lateral {
                m.uy[[i, j]].abs() / self.grid.dy()
            } else {
                0.0
            },
            floor: if kind == ERODIBLE && a > 0.0 {
                self.params.entrainment_floor * a / b
            } else {
                f64::NEG_INFINITY
            },
            bare_branches: kind == BARE && a > 0.0,
        })
    }

    /// Lateral gain of cell `(j, i)` from its y neighbours, kg m⁻² s⁻¹, with the neighbours'
    /// densities `rho(k)` (kg m⁻²) and the lateral grain velocities of column `i`.
    fn gain(&self, m: &Columns, j: usize, i: usize, rho: impl Fn(usize) -> f64) -> f64 {
        let (below, above) = (self.grid.y_before(j), self.grid.y_after(j));
        let mut gain = 0.0;
        if let Some(k) = below {
            gain += rho(k) * m.uy[[i, k]].max(0.0);
        }
        if let Some(k) = above {
            gain -= rho(k) * m.uy[[i, k]].min(0.0);
        }
        gain / self.grid.dy()
    }

    /// One downwind pass over all columns from the inlet faces `qx[[·, 0]]`. Returns the
    /// largest outgoing x face flux.
    ///
    /// With `repeat` (a pass after another over the same setup, in the periodic-x iteration),
    /// the pass ends at the first column whose outgoing fluxes and means equal those of the
    /// previous pass bit for bit: column `i + 1` reads only column `i`'s outputs and the setup,
    /// so every later column would repeat the previous pass exactly, and its values are still
    /// in `m` — the result is the full pass's, bit for bit.
    fn march(
        &self,
        m: &mut Columns,
        column: &mut Column,
        profile: Option<&mut [ProfileCell]>,
        repeat: bool,
    ) -> f64 {
        if let Some(cells) = profile {
            return self.march_profile(m, cells, repeat);
        }
        let (ny, nx) = self.grid.shape();
        let mut qmax: f64 = 0.0;
        // One leaf of a column per thread: a column is forked and joined once per thread, the
        // march's only synchronisation (the cells of a column are independent, so the cut
        // changes no number).
        let len = ny.div_ceil(parallel::threads()).max(CELLS_PER_LEAF);
        for i in 0..nx {
            if repeat {
                for j in 0..ny {
                    column.prev_q[j] = m.qx[[i + 1, j]];
                    column.prev_rho[j] = m.rho[[i, j]];
                }
            }
            // On a single periodic row the lateral exchange is with the cell itself: zero net.
            let lateral = self.lateral && (0..ny).any(|j| m.uy[[i, j]] != 0.0);
            if lateral {
                self.lateral_column(m, i, column, len);
            } else {
                let mm = &*m;
                self.each_cell(&mut column.cells, len, |j| {
                    let (q, mean) = self.cell(mm, j, i, 0.0);
                    [q, mean, 0.0, 0.0, 0.0, 0.0]
                });
                for (j, c) in column.cells.iter().enumerate() {
                    m.qx[[i + 1, j]] = c[0];
                    m.rho[[i, j]] = c[1];
                }
            }
            self.lateral_faces(m, i);
            for j in 0..ny {
                qmax = qmax.max(m.qx[[i + 1, j]]);
            }
            if repeat
                && (0..ny).all(|j| {
                    m.qx[[i + 1, j]].to_bits() == column.prev_q[j].to_bits()
                        && m.rho[[i, j]].to_bits() == column.prev_rho[j].to_bits()
                })
            {
                // The rest of the pass is the previous one's.
                for q in m.qx.slice(ndarray::s![i + 2.., ..]) {
                    qmax = qmax.max(*q);
                }
                break;
            }
        }
        qmax
    }

    /// The parts of every cell of a profile (`ny = 1`) without lateral exchange that do not
    /// depend on the incoming flux ([`ProfileCell`]), from the setup in `m`: what
    /// [`Self::cell_with`] computes before it reads the incoming flux.
    fn prepare_profile(&self, m: &Columns, cells: &mut [ProfileCell]) {
        for (i, c) in cells.iter_mut().enumerate() {
            *c = match self.cell_setup(m, 0, i) {
                None => ProfileCell::default(),
                Some(s) if s.bare_branches || s.b == 0.0 => ProfileCell {
                    how: ProfileHow::General,
                    ..ProfileCell::default()
                },
                Some(s) => ProfileCell {
                    how: ProfileHow::Riccati,
                    t: s.t,
                    floor: s.floor,
                    parts: RiccatiParts::new(0.0, s.a - s.loss, s.b, s.t),
                    x_or_mean: 0.0,
                },
            };
        }
    }

    /// [`Self::march`] on a profile without lateral exchange, from the parts of
    /// [`Self::prepare_profile`]: the downwind chain of the face fluxes first, then the cell
    /// means (and the y faces) of the cells it reached. The same numbers as the general march,
    /// bit for bit, including the early end of a repeated pass: the means of the previous pass
    /// stay in `m.rho` until the chain is done, so a cell's new mean is compared with them
    /// where its outgoing flux repeats.
    fn march_profile(&self, m: &mut Columns, cells: &mut [ProfileCell], repeat: bool) -> f64 {
        let nx = self.grid.nx();
        let mut qmax: f64 = 0.0;
        let mut reached = nx;
        for (i, c) in cells.iter_mut().enumerate() {
            let previous = m.qx[[i + 1, 0]];
            let q = match c.how {
                ProfileHow::Blocked => {
                    c.x_or_mean = 0.0;
                    0.0
                }
                ProfileHow::Riccati => {
                    let ux = m.ux[[i, 0]];
                    let rho0 = (m.qx[[i, 0]] / ux).max(c.floor);
                    if rho0 == 0.0 {
                        // ρ = 0 is an exact fixed point ([`riccati`]).
                        c.x_or_mean = f64::NAN;
                        0.0 * ux
                    } else {
                        let (end, x) = c.parts.end(m.b[[i, 0]], rho0);
                        c.x_or_mean = x;
                        end * ux
                    }
                }
                ProfileHow::General => {
                    let (q, mean) = self.cell(m, 0, i, 0.0);
                    c.x_or_mean = mean;
                    q
                }
            };
            m.qx[[i + 1, 0]] = q;
            qmax = qmax.max(q);
            if repeat
                && q.to_bits() == previous.to_bits()
                && profile_mean(c, m.b[[i, 0]]).to_bits() == m.rho[[i, 0]].to_bits()
            {
                // The rest of the pass is the previous one's.
                reached = i + 1;
                for q in m.qx.slice(ndarray::s![i + 2.., ..]) {
                    qmax = qmax.max(*q);
                }
                break;
            }
        }
        for (i, c) in cells.iter().enumerate().take(reached) {
            m.rho[[i, 0]] = profile_mean(c, m.b[[i, 0]]);
        }
        self.profile_faces(m, reached);
        qmax
    }

    /// [`Self::lateral_faces`] of the first `cells` columns of a profile (`ny = 1`), in one
    /// loop over the contiguous arrays: the same arithmetic, so the same bits.
    fn profile_faces(&self, m: &mut Columns, cells: usize) {
        let py = self.grid.y_boundary().is_periodic();
        let (rho, uy) = (&m.rho.as_slice().expect("standard layout")[..cells], &m.uy);
        let uy = &uy.as_slice().expect("standard layout")[..cells];
        let qy = &mut m.qy.as_slice_mut().expect("standard layout")[..2 * cells];
        for ((q, &r), &u) in qy.chunks_exact_mut(2).zip(rho).zip(uy) {
            let (up, down) = upwind(r, u);
            if py {
                let q0 = up + down;
                (q[0], q[1]) = (q0, q0);
            } else {
                (q[0], q[1]) = (down, up);
            }
        }
    }

    /// `cells[j] = f(j)` for every cell of a column, in leaves of `len` cells
    /// ([`crate::parallel`]).
    fn each_cell(&self, cells: &mut [[f64; 6]], len: usize, f: impl Fn(usize) -> [f64; 6] + Sync) {
        let leaves = parallel::leaf_count(cells.len(), len);
        let done: Result<(), std::convert::Infallible> = parallel::for_each_leaf(
            cells,
            0..leaves,
            &|c: &mut [[f64; 6]], n| c.split_at_mut((n * len).min(c.len())),
            &|c, k| {
                for (o, j) in c.iter_mut().zip(k * len..) {
                    *o = f(j);
                }
                Ok(())
            },
        );
        let Ok(()) = done;
    }

    /// Column `i` with lateral exchange, linearly implicit: every cell is integrated once
    /// with the gain `c0*` of the upwind densities (the means of column `i − 1`; the inlet
    /// densities in column 0), and the coupled cell means `ρ̄ = F(c0(ρ̄))` are then solved
    /// with `F` linearised about `c0*` — one (cyclic) tridiagonal solve. Exact where `F` is
    /// affine in the gain; else the difference from the fully implicit solution is
    /// `O((c0 − c0*)²)`, second order in the column-to-column change.
    fn lateral_column(&self, m: &mut Columns, i: usize, col: &mut Column, len: usize) {
        let ny = self.grid.ny();
        let dy = self.grid.dy();
        let py = self.grid.y_boundary().is_periodic();
        let mm = &*m;
        self.each_cell(&mut col.cells, len, |j| {
            let c0 = if i > 0 {
                self.gain(mm, j, i, |k| mm.rho[[i - 1, k]])
            } else {
                self.gain(mm, j, i, |k| {
                    let ux = mm.ux[[0, k]];
                    if ux > 0.0 { mm.qx[[0, k]] / ux } else { 0.0 }
                })
            };
            let [q, mean, dq, dmean] = self.cell_with(mm, j, i, c0, true);
            // Row j: ρ̄_j − dmean (w⁺_{j−1} ρ̄_{j−1} + w⁻_{j+1} ρ̄_{j+1}) / dy = mean − dmean c0*.
            let (below, above) = (self.grid.y_before(j), self.grid.y_after(j));
            [
                c0,
                q,
                dq,
                below.map_or(0.0, |k| -dmean * mm.uy[[i, k]].max(0.0) / dy),
                above.map_or(0.0, |k| dmean * mm.uy[[i, k]].min(0.0) / dy),
                mean - dmean * c0,
            ]
        });
        for (j, c) in col.cells.iter().enumerate() {
            col.gain[j] = c[0];
            col.end[j] = c[1];
            col.d_end[j] = c[2];
            col.lo[j] = c[3];
            col.up[j] = c[4];
            col.bb[j] = 1.0;
            col.x[j] = c[5];
        }
        if py && ny == 2 {
            // Both neighbours of a cell are the other cell.
            let (e0, e1) = (col.lo[0] + col.up[0], col.lo[1] + col.up[1]);
            let det = 1.0 - e0 * e1;
            let (r0, r1) = (col.x[0], col.x[1]);
            col.x[0] = (r0 - e0 * r1) / det;
            col.x[1] = (r1 - e1 * r0) / det;
        } else {
            // Tridiagonal (open y, or ny = 1), or cyclic (periodic y, ny > 2): Sherman–Morrison
            // on the corners A[0][n−1] = lo[0], A[n−1][0] = up[n−1].
            let corners = (py && ny > 2).then(|| (col.lo[0], col.up[ny - 1], -col.bb[0]));
            if let Some((beta, alpha, gamma)) = corners {
                col.bb[0] -= gamma;
                col.bb[ny - 1] -= alpha * beta / gamma;
            }
            let z = corners.map(|(_, alpha, gamma)| {
                col.z.fill(0.0);
                col.z[0] = gamma;
                col.z[ny - 1] = alpha;
                &mut col.z[..]
            });
            // With the corners, the same matrix solves for the correction vector `z` too.
            thomas(
                &col.lo,
                &col.bb,
                &col.up,
                &mut col.x,
                z,
                &mut col.cp,
                &mut col.den,
            );
            if let Some((beta, _, gamma)) = corners {
                let fact = (col.x[0] + beta * col.x[ny - 1] / gamma)
                    / (1.0 + col.z[0] + beta * col.z[ny - 1] / gamma);
                for j in 0..ny {
                    col.x[j] -= fact * col.z[j];
                }
            }
        }
        for j in 0..ny {
            m.rho[[i, j]] = col.x[j].max(0.0);
        }
        for j in 0..ny {
            let c0 = self.gain(m, j, i, |k| m.rho[[i, k]]);
            let q = col.end[j] + col.d_end[j] * (c0 - col.gain[j]);
            m.qx[[i + 1, j]] = q.max(0.0);
        }
    }

    /// The y face fluxes of column `i` by flux-vector splitting of the cell means.
    #[inline]
    fn lateral_faces(&self, m: &mut Columns, i: usize) {
        let ny = self.grid.ny();
        let py = self.grid.y_boundary().is_periodic();
        let up = |m: &Columns, k: usize| upwind(m.rho[[i, k]], m.uy[[i, k]]).0;
        let down = |m: &Columns, k: usize| upwind(m.rho[[i, k]], m.uy[[i, k]]).1;
        for j in 1..ny {
            m.qy[[i, j]] = up(m, j - 1) + down(m, j);
        }
        if py {
            let q = up(m, ny - 1) + down(m, 0);
            m.qy[[i, 0]] = q;
            m.qy[[i, ny]] = q;
        } else {
            m.qy[[i, 0]] = down(m, 0);
            m.qy[[i, ny]] = up(m, ny - 1);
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

/// The flux-vector splitting of a cell's lateral flux `ρ uy`: the parts carried towards +y and
/// towards −y, `(ρ max(uy, 0), ρ min(uy, 0))` ([`Steady2D::lateral_faces`]).
#[inline(always)]
fn upwind(rho: f64, uy: f64) -> (f64, f64) {
    (rho * uy.max(0.0), rho * uy.min(0.0))
}

/// The cell mean of a profile cell after the chain of [`Steady2D::march_profile`] (`b` its
/// quadratic rate): as [`Steady2D::cell`] returns it.
fn profile_mean(c: &ProfileCell, b: f64) -> f64 {
    match c.how {
        ProfileHow::Riccati if c.x_or_mean.is_nan() => 0.0 / c.t,
        ProfileHow::Riccati => c.parts.integral(b, c.x_or_mean, c.t) / c.t,
        _ => c.x_or_mean,
    }
}

/// Where in a cell its uniform coefficients are sampled, as a fraction of a cell downwind of
/// the centre, for `r = dx / ls`.
///
/// The march integrates each cell with uniform coefficients. For the linearised relaxation
/// `ls dq/dx = qs(x) − q` with `qs` varying linearly across the cell, the exact outflow equals
/// the uniform-coefficient one if `qs` is sampled at `x* = dx / (1 − e^{−r}) − ls` from the
/// upwind face, i.e. `θ = 1/(1 − e^{−r}) − 1/r − 1/2` cells downwind of the centre: 0 (the
/// midpoint) when `ls ≫ dx`, → ½ (the downwind face) when `ls ≪ dx`. Sampling at the centre
/// instead delays the flux by up to half a cell, a first-order error in the growth rate of
/// bedforms (`docs/time_stepping.md`).
pub(crate) fn sampling_shift(r: f64) -> f64 {
    if r.is_nan() || r <= 0.0 {
        return 0.0;
    }
    if r < 1e-3 {
        // Series: 1/(1 − e^{−r}) = 1/r + 1/2 + r/12 − r³/720 + …
        return r / 12.0 - r * r * r / 720.0;
    }
    // 1 − e^{−r} from `exp` where it is ≥ 0.39 (within 1.5 ulp; `exp` is cheaper than `expm1`).
    let one_minus = if r > 0.5 {
        1.0 - (-r).exp()
    } else {
        -(-r).exp_m1()
    };
    1.0 / one_minus - 1.0 / r - 0.5
}

#[cfg(test)]
mod thomas_tests {
    use super::thomas;

    /// The elimination solves a diagonally dominant tridiagonal system (checked against the
    /// matrix itself), and a second right-hand side solved alongside gets the bits of its own
    /// solve.
    #[test]
    fn the_elimination_solves_both_right_hand_sides() {
        let mut uniform = crate::saltation::uniform(0x853c_49e6_748f_ea9b);
        let mut next = move || uniform() - 0.5;
        for n in [1, 2, 3, 8, 37] {
            let lo: Vec<f64> = (0..n).map(|_| next()).collect();
            let up: Vec<f64> = (0..n).map(|_| next()).collect();
            let bb: Vec<f64> = (0..n)
                .map(|j| 1.5 + next() + lo[j].abs() + up[j].abs())
                .collect();
            let r1: Vec<f64> = (0..n).map(|_| next()).collect();
            let r2: Vec<f64> = (0..n).map(|_| next()).collect();
            let (mut cp, mut den) = (vec![0.0; n], vec![0.0; n]);
            let (mut a, mut b) = (r1.clone(), r2.clone());
            thomas(&lo, &bb, &up, &mut a, Some(&mut b), &mut cp, &mut den);
            let (mut a1, mut b1) = (r1.clone(), r2.clone());
            thomas(&lo, &bb, &up, &mut a1, None, &mut cp, &mut den);
            thomas(&lo, &bb, &up, &mut b1, None, &mut cp, &mut den);
            for (got, alone, rhs) in [(&a, &a1, &r1), (&b, &b1, &r2)] {
                assert_eq!(
                    got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    alone.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
                );
                for j in 0..n {
                    let mut row = bb[j] * got[j];
                    if j > 0 {
                        row += lo[j] * got[j - 1];
                    }
                    if j + 1 < n {
                        row += up[j] * got[j + 1];
                    }
                    assert!(
                        (row - rhs[j]).abs() <= 1e-14,
                        "n {n}, row {j}: {row} vs {}",
                        rhs[j]
                    );
                }
            }
        }
    }
}

#[cfg(test)]
mod sampling_tests {
    use super::sampling_shift;

    /// The shifted sample makes the uniform-coefficient outflow exact for a linear target:
    /// with `qs(x) = a + b x`, the exact solution of `ls q' = qs − q` from `q0` over `dx` is
    /// `a + b (dx − ls) + (q0 − a + b ls) e^{−r}`.
    #[test]
    fn shifted_sample_is_exact_for_a_linear_target() {
        let (a, b, q0) = (0.02, 0.003, 0.011);
        for &(dx, ls) in &[(1.0, 0.3), (1.0, 3.0), (0.25, 0.5), (2.0, 0.05), (1.0, 1e5)] {
            let r: f64 = dx / ls;
            let exact = a + b * (dx - ls) + (q0 - a + b * ls) * (-r).exp();
            let x_star = (0.5 + sampling_shift(r)) * dx;
            let target = a + b * x_star;
            let uniform = target + (q0 - target) * (-r).exp();
            assert!(
                (uniform - exact).abs() < 1e-10 * exact.abs(),
                "dx {dx}, ls {ls}: {uniform} vs {exact}"
            );
        }
        assert!(sampling_shift(1e-9).abs() < 1e-9);
        assert!((sampling_shift(1e6) - 0.5).abs() < 1e-5);
    }
}

#[cfg(test)]
mod profile_tests {
    use super::Steady2D;
    use crate::bubble::{Separation, SeparationParams};
    use crate::model::Model;
    use crate::saltation::SaltationParams;
    use crate::shear::{ShearParams, WengFourier};
    use crate::surface::{BoundaryKind, Grid, State};
    use ndarray::Array2;

    /// Profiles of every kind of cell: dunes with slip faces and bubbles, bare ground (a
    /// non-erodible floor that the sand leaves uncovered), stress below the threshold, on
    /// periodic and open x, with and without influx and entrainment floor.
    fn cases() -> Vec<(State, SaltationParams)> {
        let mut out = Vec::new();
        for (x, influx) in [
            (BoundaryKind::Periodic, 0.0),
            (BoundaryKind::Open, 0.0),
            (BoundaryKind::Open, 0.02),
        ] {
            for (u_star, floor) in [(0.45, None), (0.5, Some(0.0)), (0.25, None)] {
                let grid = Grid::profile(400, 1.0, x).unwrap();
                let (h, ground) = (
                    Array2::from_shape_fn(grid.shape(), |(_, i)| {
                        let x = i as f64;
                        let dune = |c: f64, hgt: f64| {
                            let d = x - c;
                            if d < 0.0 {
                                hgt * (-(d * d) / 800.0).exp()
                            } else {
                                (hgt - 0.67 * d).max(0.0)
                            }
                        };
                        0.3 + 0.4 * (0.37 * x).sin() + dune(120.0, 5.0).max(dune(300.0, 3.0))
                    }),
                    Array2::from_shape_fn(grid.shape(), |(_, i)| {
                        if (180..230).contains(&i) { 0.75 } else { 0.0 }
                    }),
                );
                let h = ndarray::Zip::from(&h)
                    .and(&ground)
                    .map_collect(|&a, &b| a.max(b));
                let mut state = State::from_arrays(&grid, h, ground).unwrap();
                state.inflow.fill(influx);
                let mut params = SaltationParams::default();
                if let Some(f) = floor {
                    params.entrainment_floor = f;
                }
                state.wind = crate::surface::Wind::along_x(u_star).unwrap();
                let shear = ShearParams::default();
                Separation::new(&grid, SeparationParams::default())
                    .unwrap()
                    .step(&mut state, 1.0)
                    .unwrap();
                WengFourier::new(&grid, shear)
                    .unwrap()
                    .step(&mut state, 1.0)
                    .unwrap();
                out.push((state, params));
            }
        }
        out
    }

    /// The profile march (its parts computed ahead of the downwind chain) gives the general
    /// march's fluxes, means and grain velocities bit for bit, and the same passes.
    #[test]
    fn the_profile_march_gives_the_bits_of_the_general_march() {
        let bits = |a: &Array2<f64>| a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let mut kinds = [0usize; 3];
        let mut repeated = 0;
        for (state, params) in cases() {
            let grid = *state.grid();
            let mut fast = Steady2D::new(&grid, params).unwrap();
            let mut general = Steady2D::new(&grid, params).unwrap();
            general.profile.clear();
            let (mut a, mut b) = (state.clone(), state.clone());
            let info_a = fast.flux_into(&mut a).unwrap();
            let info_b = general.flux_into(&mut b).unwrap();
            assert_eq!(info_a.iterations, info_b.iterations);
            if info_a.iterations > 1 {
                repeated += 1;
            }
            assert_eq!(info_a.residual.to_bits(), info_b.residual.to_bits());
            for (f, g) in [
                (&a.qx, &b.qx),
                (&a.qy, &b.qy),
                (&a.rho, &b.rho),
                (&a.ux, &b.ux),
            ] {
                assert_eq!(bits(f), bits(g));
            }
            for c in &fast.profile {
                kinds[c.how as usize] += 1;
            }
        }
        // Every kind of cell was met, and repeated passes (with their early end) were run.
        assert!(kinds.iter().all(|&k| k > 100), "{kinds:?}");
        assert!(repeated >= 2, "{repeated} cases with repeated passes");
    }
}
