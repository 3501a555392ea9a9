//! The component: steady saltation on the grid, marched downwind in x.

use ndarray::Array2;

use super::SaltationParams;
use super::grain::GrainBalance;
use crate::error::Error;
use crate::memory;
use crate::model::{Field, Model, StepInfo};
use crate::parallel;
use crate::state::{Frame, turns_by_copy};
use crate::surface::{Grid, State, Wind, all_finite};

// The lateral coupling of a column: the (cyclic) tridiagonal solve, Thomas elimination.
mod lateral;
// The downwind march over the columns and the exact integration across a cell.
mod march;
// The march of a profile without lateral exchange, from parts computed ahead of the chain.
mod profile;
// The setup of the rows: slopes, sampled coefficients, grain velocity, rates, erodible shares.
mod setup;

use lateral::Column;
use profile::Profile;

/// Flux scale (kg m⁻¹ s⁻¹) below which the periodic-x residual is measured absolutely: the
/// residual is `max_j |q_out − q_in| / max(q_max, PERIODIC_FLUX_SCALE)`, so a field whose flux
/// dies out (below threshold) converges instead of chasing relative changes of vanishing fluxes.
pub const PERIODIC_FLUX_SCALE: f64 = 1e-3;

/// Steady two-dimensional saltation with a saturation length (Sauermann, Kroy &
/// Herrmann 2001; Schwämmle & Herrmann, *Modelling transverse dunes*).
///
/// Solves `div(ρ u) = Γ` with the grain velocity of [`super::grain_velocity`] in every cell and
/// writes the face fluxes `qx`, `qy` (kg m⁻¹ s⁻¹), the cell-mean grain density
/// `rho` (kg m⁻²) and the grain velocity `ux`, `uy` (m s⁻¹) into the [`State`]. It reads `h`,
/// `ground`, `tau_x`, `tau_y` (Pa), `bubble`, the wind's direction and, on an open x axis,
/// `inflow`. It marches along the axis nearest to the wind (module docs, *Wind direction*). The equations,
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
    /// ∂h/∂x, ∂h/∂y of one row, the row scratch of the grain balance ([`Row`](super::grain::Row)) and the rows
    /// gathered for the column-major fields (length `setup::LEAF_ROWS · nx`).
    rows_per_leaf: usize,
    slopes: Vec<Vec<f64>>,
    /// On a profile (`ny = 1`), per cell what the march's downwind chain needs, computed for
    /// all cells ahead of it ([`Profile`]); empty on a 2-D grid.
    profile: Profile,
    /// On a grid periodic on both axes that is not square, the state in the transposed frames
    /// and the component of the transposed grid, for a wind more than 45° from the x axis
    /// (module docs, *Wind direction*); `None` on other grids (and inside a frame).
    across: Option<Box<(State, Steady2D)>>,
}

/// The fields the downwind march reads and writes, stored **column-major** (`[[i, j]]`, shape
/// `(nx, ny)`; faces `(nx + 1, ny)` and `(nx, ny + 1)`): the march visits one column at a time
/// and couples its cells in y, so this keeps its memory access contiguous. Filled by
/// `prepare` (rates, erodible shares, grain velocity) and the march; the fluxes and means are copied
/// into the row-major [`State`] once at the end.
#[derive(Debug, Clone, Default)]
struct Columns {
    /// Erodibility: the share of the cell that erodes as sand (the rest is bare), from the sand
    /// depth `h − ground` and [`SaltationParams::erodible_depth`] (`setup::erodibility`); 1 over
    /// sand at least δ deep, 0 on bare ground and where no grains move.
    erode: Array2<f64>,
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
    /// Per column, the flux entering through the y edge the wind comes from, kg m⁻¹ s⁻¹
    /// (`State::inflow_y` on an open y axis under a wind with a y component; else 0), and
    /// whether that edge is the last one (`y = ny dy`, a wind towards −y).
    edge_in: Vec<f64>,
    edge_top: bool,
}

impl Columns {
    fn new(grid: &Grid) -> Result<Self, Error> {
        let (ny, nx) = grid.shape();
        let what = "saltation columns";
        let cell = || memory::array(what, (nx, ny), 0.0);
        Ok(Columns {
            erode: cell()?,
            a: cell()?,
            b: cell()?,
            ux: cell()?,
            uy: cell()?,
            qx: memory::array(what, (nx + 1, ny), 0.0)?,
            qy: memory::array(what, (nx, ny + 1), 0.0)?,
            rho: cell()?,
            edge_in: memory::filled(what, nx, 0.0)?,
            edge_top: false,
        })
    }

    /// Bytes of the columns on `grid`.
    fn memory_bytes(grid: &Grid) -> u128 {
        let (ny, nx) = grid.shape();
        let cells = nx.saturating_mul(ny);
        let faces = crate::state::faces(nx, ny);
        memory::bytes_of::<f64>(cells)
            .saturating_mul(6)
            .saturating_add(memory::bytes_of::<f64>(faces))
            .saturating_add(memory::bytes_of::<f64>(nx))
    }

    /// Copies the march's fluxes and means into `state` (row-major).
    fn write_back(&self, state: &mut State) {
        transpose_into(&mut state.qx, &self.qx);
        transpose_into(&mut state.qy, &self.qy);
        transpose_into(&mut state.rho, &self.rho);
    }
}

/// Side of the square tiles of [`transpose_into`].
const TILE: usize = 16;

/// `dest = srcᵀ` (`dest` of shape `(m, n)`, `src` of shape `(n, m)`): tile by tile where both
/// are in standard layout, so that the reads of a tile's rows stay within a few cache lines
/// instead of one line per value; else element by element.
fn transpose_into(dest: &mut Array2<f64>, src: &Array2<f64>) {
    let (m, n) = dest.dim();
    debug_assert_eq!(src.dim(), (n, m));
    let (Some(d), Some(s)) = (dest.as_slice_mut(), src.as_slice()) else {
        dest.assign(&src.t());
        return;
    };
    if m == 1 || n == 1 {
        // A single row or column: the same values in the same order.
        d.copy_from_slice(s);
        return;
    }
    for i0 in (0..m).step_by(TILE) {
        for j0 in (0..n).step_by(TILE) {
            for i in i0..(i0 + TILE).min(m) {
                let row = &mut d[i * n..(i + 1) * n];
                for j in j0..(j0 + TILE).min(n) {
                    row[j] = s[j * m + i];
                }
            }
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

/// Passes of the periodic-x iteration after which it is accelerated ([`extrapolated`]). Runs
/// that converge within them are not touched.
const ACCELERATE_AFTER: usize = 24;

/// The inlet flux of a row for the next pass of the periodic-x iteration, extrapolated to the
/// fixed point of a linear map from the last two changes: a row whose outlet flux follows its
/// inlet flux as `q_out = a q_in + b` changes by `a` times its previous change each pass, and
/// its fixed point is `q_out + change · a / (1 − a)`. Used only where the last two passes were
/// plain iterations, the ratio `a = change / previous` is in `(0, 0.999]` and the previous
/// change is above round-off (relative to the flux `scale`); the result is held at ≥ 0. The
/// iteration's residual is still that of a plain pass, so the accepted fluxes meet the same
/// tolerance.
fn extrapolated(q_out: f64, change: f64, previous: f64, scale: f64) -> f64 {
    if previous.abs() <= 1e-13 * scale {
        return q_out;
    }
    let a = change / previous;
    if !(a > 0.0 && a <= 0.999) {
        return q_out;
    }
    (q_out + change * (a / (1.0 - a))).max(0.0)
}

/// Fills the march's lateral inflow ([`Columns::edge_in`]) from `state.inflow_y` for a wind at
/// `angle` (rad, within 45° of +x): on an open y axis of more than one row, through the edge
/// the wind comes from; zero elsewhere.
///
/// # Errors
/// [`Error::NonFinite`] (at `[0, i]`) or [`Error::BadParameter`] for an inflow that is not
/// finite or negative, where it is read.
fn lateral_inflow(grid: &Grid, state: &State, angle: f64, m: &mut Columns) -> Result<(), Error> {
    m.edge_top = angle < 0.0;
    if grid.y_boundary().is_periodic() || grid.ny() < 2 || angle == 0.0 {
        m.edge_in.fill(0.0);
        return Ok(());
    }
    for (i, (e, &q)) in m.edge_in.iter_mut().zip(&state.inflow_y).enumerate() {
        *e = checked_inflow("inflow_y", 0, i, q)?;
    }
    Ok(())
}

/// An inflow `q` (kg m⁻¹ s⁻¹) of `field` at `[j, i]`, if it is finite and ≥ 0.
///
/// # Errors
/// [`Error::NonFinite`] or [`Error::BadParameter`].
fn checked_inflow(field: &'static str, j: usize, i: usize, q: f64) -> Result<f64, Error> {
    if !q.is_finite() {
        return Err(Error::NonFinite {
            field,
            j,
            i,
            value: q,
        });
    }
    if q < 0.0 {
        return Err(Error::param(field, q, "finite and >= 0"));
    }
    Ok(q)
}

/// Rows per leaf: whole cache lines of the column-major fields (8 f64).
fn rows_per_leaf(grid: &Grid) -> usize {
    parallel::leaf_len(grid.ny(), 8)
}

/// Cells of the profile march's record: one per cell on a profile, none in 2-D.
fn profile_len(grid: &Grid) -> usize {
    if grid.ny() == 1 { grid.nx() } else { 0 }
}

impl Steady2D {
    /// A saltation component for `grid` with `params`.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if a parameter is invalid ([`SaltationParams::validate`]);
    /// [`Error::OutOfMemory`] if its buffers cannot be allocated.
    pub fn new(grid: &Grid, params: SaltationParams) -> Result<Self, Error> {
        let mut component = Self::along_x(grid, params)?;
        if turns_by_copy(grid) {
            let t = grid.transposed();
            component.across = Some(Box::new((
                State::flat(&t, 0.0)?,
                Self::along_x(&t, params)?,
            )));
        }
        Ok(component)
    }

    /// The component without the frames of a turned wind.
    fn along_x(grid: &Grid, params: SaltationParams) -> Result<Self, Error> {
        params.validate()?;
        let rows_per_leaf = rows_per_leaf(grid);
        let slopes = (0..parallel::leaf_count(grid.ny(), rows_per_leaf))
            .map(|_| memory::filled("saltation rows", setup::LEAF_ROWS * grid.nx(), 0.0))
            .collect::<Result<_, _>>()?;
        Ok(Steady2D {
            grid: *grid,
            params,
            balance: GrainBalance::new(&params),
            tau_t: params.tau_t(),
            cols: Columns::new(grid)?,
            lateral: !(grid.ny() == 1 && grid.y_boundary().is_periodic()),
            column: Column::new(grid.ny()),
            rows_per_leaf,
            slopes,
            profile: Profile::new(profile_len(grid))?,
            across: None,
        })
    }

    /// Bytes of the grid-sized buffers [`Steady2D::new`] allocates on `grid`: the fields of the
    /// downwind march, stored column-major, and the rows its leaves work in; on a grid periodic
    /// on both axes that is not square also a state and the march of the transposed grid (for
    /// a turned wind).
    pub fn memory_bytes(grid: &Grid) -> u128 {
        let own = Self::memory_bytes_along_x(grid);
        if !turns_by_copy(grid) {
            return own;
        }
        let t = grid.transposed();
        own.saturating_add(State::memory_bytes(&t))
            .saturating_add(Self::memory_bytes_along_x(&t))
    }

    /// [`Self::memory_bytes`] without the frames of a turned wind.
    fn memory_bytes_along_x(grid: &Grid) -> u128 {
        let rows_per_leaf = rows_per_leaf(grid);
        let rows = memory::bytes_of::<f64>(setup::LEAF_ROWS * grid.nx())
            .saturating_mul(parallel::leaf_count(grid.ny(), rows_per_leaf) as u128);
        Columns::memory_bytes(grid)
            .saturating_add(rows)
            .saturating_add(Profile::memory_bytes(profile_len(grid)))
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
    /// negative `inflow`, or for a wind direction that is not finite or, on a grid not
    /// periodic on both axes, more than 45° from +x, [`Error::NotConverged`] if the periodic iteration did not converge —
    /// the fluxes of the last pass are then in `state`.
    pub fn flux_into(&mut self, state: &mut State) -> Result<StepInfo, Error> {
        self.grid.ensure_same(state.grid())?;
        state.check_shapes()?;
        check_finite(state)?;
        let (frame, angle) = Frame::of_wind(&state.wind)?;
        if frame != Frame::AlongX {
            return self.flux_in_frame(state, frame, angle);
        }
        let mut m = std::mem::take(&mut self.cols);
        let mut slopes = std::mem::take(&mut self.slopes);
        let mut column = std::mem::take(&mut self.column);
        let mut profile = std::mem::take(&mut self.profile);
        let this = &*self;
        let result = parallel::on_pool(|| {
            this.solve(state, angle, &mut m, &mut slopes, &mut column, &mut profile)
        });
        self.cols = m;
        self.slopes = slopes;
        self.column = column;
        self.profile = profile;
        result
    }

    /// [`Self::flux_into`] in `frame` (not [`Frame::AlongX`]), where the wind blows towards
    /// `angle`: the state turned into the frame, marched along the frame's +x and turned back.
    /// Where the frame's grid is the grid itself (mirrored frames; every frame on a square grid)
    /// the fields are turned in place; otherwise they are copied into the state on the
    /// transposed grid, marched by the component of that grid, and copied back.
    fn flux_in_frame(
        &mut self,
        state: &mut State,
        frame: Frame,
        angle: f64,
    ) -> Result<StepInfo, Error> {
        let wind = state.wind;
        let frame_wind = Wind {
            u_star: wind.u_star,
            direction: angle,
        };
        if !frame.in_place(&self.grid) {
            // Built wherever a grid that turns cannot be turned in place.
            let Some(across) = self.across.as_mut() else {
                return Err(Error::param(
                    "wind.direction",
                    wind.direction,
                    "within 45° of the x axis (no march of the transposed grid)",
                ));
            };
            let (f, component) = &mut **across;
            frame.to_frame(&state.h, &mut f.h);
            frame.to_frame(&state.ground, &mut f.ground);
            frame.to_frame(&state.bubble, &mut f.bubble);
            frame.vector_to_frame((&state.tau_x, &state.tau_y), (&mut f.tau_x, &mut f.tau_y));
            // The previous fluxes: the warm start of the periodic march.
            frame.vector_to_frame((&state.qx, &state.qy), (&mut f.qx, &mut f.qy));
            frame.inflows_to_frame(
                (&state.inflow, &state.inflow_y),
                (&mut f.inflow, &mut f.inflow_y),
            );
            f.wind = frame_wind;
            let result = component.flux_into(f);
            frame.vector_to_grid((&f.qx, &f.qy), (&mut state.qx, &mut state.qy));
            frame.vector_to_grid((&f.ux, &f.uy), (&mut state.ux, &mut state.uy));
            frame.to_grid(&f.rho, &mut state.rho);
            return result;
        }
        // The inputs, and the previous fluxes (the warm start of the periodic march).
        frame.turn(&mut state.h);
        frame.turn(&mut state.ground);
        frame.turn(&mut state.bubble);
        frame.turn_vector(&mut state.tau_x, &mut state.tau_y);
        frame.turn_vector(&mut state.qx, &mut state.qy);
        frame.turn_inflows(&mut state.inflow, &mut state.inflow_y);
        state.wind = frame_wind;
        let result = self.flux_into(state);
        state.wind = wind;
        frame.unturn(&mut state.h);
        frame.unturn(&mut state.ground);
        frame.unturn(&mut state.bubble);
        frame.unturn_vector(&mut state.tau_x, &mut state.tau_y);
        frame.unturn_vector(&mut state.qx, &mut state.qy);
        frame.unturn_inflows(&mut state.inflow, &mut state.inflow_y);
        frame.unturn_vector(&mut state.ux, &mut state.uy);
        frame.unturn(&mut state.rho);
        result
    }

    /// [`Self::flux_into`] after the checks, with the scratch taken out of `self`.
    fn solve(
        &self,
        state: &mut State,
        angle: f64,
        m: &mut Columns,
        slopes: &mut [Vec<f64>],
        column: &mut Column,
        profile: &mut Profile,
    ) -> Result<StepInfo, Error> {
        self.prepare(state, m, slopes)?;
        lateral_inflow(&self.grid, state, angle, m)?;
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
                m.qx[[0, j]] = checked_inflow("inflow", j, 0, state.inflow[j])?;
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
                let extrapolate = passes > ACCELERATE_AFTER && passes % 3 == 0;
                let scale = qmax.max(PERIODIC_FLUX_SCALE);
                for j in 0..ny {
                    let (q_in, q_out) = (m.qx[[0, j]], m.qx[[nx, j]]);
                    let change = q_out - q_in;
                    diff = diff.max(change.abs());
                    let previous = column.change[j];
                    column.change[j] = change;
                    m.qx[[0, j]] = if extrapolate {
                        extrapolated(q_out, change, previous, scale)
                    } else {
                        q_out
                    };
                }
                residual = diff / scale;
                if residual <= self.params.periodic_tolerance {
                    break;
                }
            }
            // The first face is the last one (the next inlet flux may have been extrapolated
            // in the last pass).
            for j in 0..ny {
                m.qx[[0, j]] = m.qx[[nx, j]];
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
            Field::Wind,
        ]
    }

    fn writes(&self) -> &'static [Field] {
        &[Field::Flux]
    }
}
