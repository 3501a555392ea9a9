//! Avalanches: relaxation of the surface to the angle of repose — [`Bouchaud`].
//!
//! Where the surface is steeper than the angle of repose θ (34° by default) sand slides down the
//! steepest descent until the surface is stable again. The paper (Schwämmle & Herrmann) uses the
//! two-species model of Bouchaud et al. (1994),
//!
//! ```text
//! ∂h/∂t = −C_a R (|∇h| − tan θ),      ∂R/∂t + div(R u_a) = C_a R (|∇h| − tan θ),
//! u_a = −u_a ∇h / tan θ,
//! ```
//!
//! (R the height of the rolling layer) and relaxes it to its steady state at every step: the
//! steady state has `R = 0` and `|∇h| ≤ tan θ` wherever sand lies, with the sand that was
//! above the angle moved downhill. [`Bouchaud::relax`] computes that state directly, by local
//! toppling in synchronous rounds (below), instead of integrating the transient.
//!
//! # The slope measure
//!
//! On the grid, `|∇h|` at cell `c` is the *downhill (upwind) gradient norm* — the one of
//! Rouy & Tourin's scheme for the eikonal equation:
//!
//! ```text
//! |∇h|_c = sqrt( (Dx / dx)² + (Dy / dy)² ),
//! Dx = max(0, h_c − h_W, h_c − h_E),   Dy = max(0, h_c − h_S, h_c − h_N),
//! ```
//!
//! the largest drop from `c` to a neighbour along x and along y. It is exact for any plane, at
//! any orientation (a plane at 33° whose fall line runs at 45° to the grid has
//! `|∇h| = tan 33°`), which a per-face slope `|Δh| / dx` is not: relaxing each face alone would
//! leave diagonal slip faces at `atan(√2 tan 34°) = 43.6°`. On a profile (`ny = 1`) it is the
//! steeper of the two one-sided slopes. Neighbours across a periodic edge wrap; beyond an open
//! edge the ghost cell has the cell's own height (zero gradient), so that drop is zero and no
//! sand crosses an open edge.
//!
//! # The relaxation
//!
//! A cell holding erodible sand (`h > ground`) whose `|∇h|` exceeds `tan θ + tolerance`
//! *topples*: it lowers by the volume that brings its own `|∇h|` back to exactly the relaxed
//! angle, `tan θr` (`θr = θ` by default), *after* that volume has landed on its downhill
//! receivers (the lowest x- and the lowest y-neighbour; an exact tie shares equally). The
//! volume is split between the x- and y-receivers along the steepest descent, in proportion to
//! `(Dx/dx)·dy : (Dy/dy)·dx`, the fluxes through the two faces: the mean step of the sand is
//! then along the gradient, so sand dropped on a face at the angle comes to rest on the fall
//! line through where it fell, whatever the face's orientation to the grid
//! (`tests/avalanche.rs`, within 0.5° on planes at 10–40° to x). A cell never gives more than its
//! erodible sand (the non-erodible ground is never cut), and never raises a receiver above
//! itself. Every move takes a volume from one cell and gives it to a neighbour, so the sand
//! volume is conserved to round-off with no correction step.
//!
//! *Rolling on.* A receiver that drains onto cells at the angle (their `|∇h|` within
//! `tolerance` of `tan θr`) keeps only its *room* — the rise that brings it to `tan θr`, a
//! lowest neighbour level with it rising with it — of what lands on it: the rest rolls on down
//! the face (the rolling layer `R` of the model, which deposits only where the surface is below
//! the angle). So the toppling cell relaxes against such a receiver raised by at most its room,
//! not by all that lands, and in the same round the receiver passes the surplus on to its own
//! receivers, split along its steepest descent as a topple's volume is; each of them keeps its
//! own room and passes the rest on, down the face, until the sand reaches a cell that keeps
//! all (one draining onto cells below the angle). A cell that topples in the round keeps what
//! lands on it, and no pass raises its receiver above the passer's new height. Excess at the
//! top of a slip face already at the angle thereby reaches the foot of the face in one round,
//! instead of coming back as a halving topple at every step of its way. Where the rolling sand
//! comes to rest the plain rule applies, which keeps the flanks of a pile exactly at the angle.
//!
//! *Split.* The x/y shares of a topple are those of the drops the move *leaves* (found by a
//! few fixed-point rounds from the present drops): a side drop that the move itself removes
//! sends nothing sideways. In particular, where the move stops at the level of its receiver on
//! one axis ("never raise a receiver above itself") while the cell is still over-steep, that
//! axis is dropped and the move solved again without it — kept if that receiver then stands at
//! or above the cell, else the fixed point alone decides. (Without this, the fixed point's share
//! for that axis only shrinks from round to round, and a brink holding a step's deposit gives
//! no more than its small side drop per topple: `tests/avalanche_cost.rs`.)
//!
//! # Rounds: independent of the order of the cells
//!
//! An *iteration* is one synchronous (Jacobi) round over the cells listed as over-steep:
//!
//! 1. *Plan.* Every listed cell computes its move, as above, from the same surface `h` (nothing
//!    is written while planning).
//! 2. *Limit.* A receiver fed by several givers in the round would rise by the sum of their
//!    moves, each of which was planned as if alone. If that sum would lift it above the lowest
//!    of its givers' planned heights `hg − (all g gives)`, every move into it is scaled by
//!    `(min_g (hg − gives_g) − h_r) / inflow`, so it ends no higher than any of them (a single
//!    giver already keeps it below itself). A giver whose moves are scaled ends higher than it
//!    planned and tries again in the next round.
//! 3. *Roll on.* The cells that receive, highest first (sand rolls only to lower cells), keep
//!    their room of what reaches them, `(i_W + i_E) + (i_S + i_N)` and the passes of their
//!    neighbours `(p_W + p_E) + (p_S + p_N)`, and pass the rest on (*Rolling on*).
//! 4. *Apply.* Each changed cell takes its new height from its own (scaled) outflows, its
//!    neighbours' (scaled) inflows and the passes: `h' = ((h − ((o_W + o_E) + (o_S + o_N))) +
//!    ((i_W + i_E) + (i_S + i_N))) + (((p_W + p_E) + (p_S + p_N)) − passed)`, the same number
//!    leaving the giver and reaching the receiver.
//!
//! The result of a round is a function of `h` alone, not of the order in which the cells are
//! listed or visited (a cell rolls on only once everything that reaches it is known); and
//! since the sums pair W with E and S with N, a surface mirrored in x or y gives the mirrored
//! result bit for bit, and a surface of identical rows keeps identical rows (the same
//! arithmetic in every row). An index-ordered relaxation does not have this: of a
//! straight slip face the first row topples first and the others then see a lateral drop into
//! it and send sand sideways.
//!
//! A move changes only the giver and its receivers, whose four neighbours' slopes are the only
//! ones it can change — and a cell that rose cannot steepen a neighbour (a slope takes the
//! lowest neighbour on each axis); so after a round only the changed cells and the neighbours
//! of those that fell are examined for the next one (a worklist with a flag per cell, made in
//! [`Bouchaud::new`]): the work follows the avalanche.
//! One sweep over the grid (row by row) finds the unstable cells and records the largest slope
//! of each block of 16 cells. No second sweep is needed to check the result: a cell whose slope
//! a round changed was examined after that round, so when the worklist is empty every sand cell
//! is stable, and the exact largest slope is found from the blocks around the changed cells and
//! the record of the others (the whole grid is swept again only if a listed cell planned no
//! move, which lists it again).
//!
//! *End state.* Every cell holding sand has `|∇h| ≤ tan θ + tolerance`, and a drop between two cells is
//! decreased only by a topple of its upper cell, which leaves that cell at `tan θr` (up to the
//! Newton stop, `tan θr · tolerance / 4`), or by sand landing on its lower cell. On a profile
//! the flanks of a collapsed column therefore end at the angle (every drop within `2 ·
//! tolerance` of `tan θ · dx`, tested) and the peak lies between the peaks of the steepest
//! piles of the same volume with those drops (`tests/avalanche.rs` derives the two bounds).
//!
//! *Cost.* A parcel released at the top of a face at the angle reaches the foot of the face in
//! the round it is released, so the work of a relaxation follows the parcels, not the length of
//! the faces they cross nor a diffusion time: on a profile a thin layer on the brink of a slip
//! face takes the same topples and rounds (8 in 5) on faces of 8 to 63 cells
//! (`tests/avalanche_cost.rs`). See `RelaxInfo` and `docs/performance.md`.
//!
//! # Source
//! J.-P. Bouchaud, M. E. Cates, J. Ravi Prakash, S. F. Edwards, "A model for the dynamics of
//! sandpile surfaces", J. Phys. I France 4 (1994) 1383; as used by V. Schwämmle &
//! H. J. Herrmann, "Modelling transverse dunes", Earth Surf. Process. Landforms (2004).

use ndarray::ArrayRef2;

use crate::error::Error;
use crate::memory;
use crate::model::{Field, Model, Role, StepInfo};
use crate::parallel;
use crate::surface::{Grid, State, check_shape};

// The parameters and the report of a relaxation.
mod params;
// The rolling on: the room of a receiver at the angle.
mod room;
// The rounds (plan, limit, apply) over the worklist; validation and restoring.
mod rounds;
// The slope measure |∇h|, the neighbours, and the sweeps over the grid.
mod slope;
// One topple: the move of one over-steep cell from its stencil.
mod topple;

pub use params::{AvalancheParams, RelaxInfo};

use slope::{BLOCK, Nbr};
use topple::Rule;

/// Relaxation of the sand surface to the angle of repose: the steady state of the Bouchaud et
/// al. avalanche model. See the [module docs](self) for the slope measure and the
/// scheme.
///
/// * **Equation**: find `h'` with the same sand volume, `ground ≤ h'`, and `|∇h'| ≤ tan θ`
///   (+ tolerance) at every cell holding sand, sand having moved only downhill.
/// * **Units**: heights in m; slopes dimensionless; angles in degrees.
/// * **Boundaries**: periodic axes wrap; an open edge is a zero-gradient ghost, so no sand
///   crosses it and the ledger of a step is always zero.
/// * **Limits**: every move takes sand from a cell to a lower neighbour without raising it
///   above the giver (with the scaling of several givers into one receiver); returns
///   [`Error::NotConverged`] after
///   [`AvalancheParams::max_iterations`] rounds, with `h` restored. The result does not depend
///   on the order in which cells are visited (mirror images relax to mirror images, identical
///   rows stay identical). Allocation-free after [`Bouchaud::new`].
/// * **Source**: Bouchaud, Cates, Ravi Prakash & Edwards (1994); Schwämmle & Herrmann (2004).
///
/// ```
/// use dunefield::avalanche::{AvalancheParams, Bouchaud};
/// use dunefield::surface::{BoundaryKind, Grid};
/// use ndarray::Array2;
///
/// // A 5 m column of sand on a bare floor collapses into a pile at 34°.
/// let grid = Grid::profile(64, 1.0, BoundaryKind::Open)?;
/// let ground = Array2::zeros(grid.shape());
/// let mut h = Array2::zeros(grid.shape());
/// h[[0, 32]] = 5.0;
/// let mut avalanche = Bouchaud::new(&grid, AvalancheParams::default())?;
/// let info = avalanche.relax(&mut h, &ground)?;
/// assert!(info.max_slope <= 34f64.to_radians().tan() + AvalancheParams::default().tolerance);
/// assert!((h.sum() - 5.0).abs() < 1e-12);
/// # Ok::<(), dunefield::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Bouchaud {
    grid: Grid,
    params: AvalancheParams,
    /// `tan θ`, the trigger slope.
    tan_repose: f64,
    /// What a topple takes from the grid and the parameters (`tan θr`, the spacings).
    rule: Rule,
    /// Cells to plan in this round (over-steep and holding sand).
    active: Vec<usize>,
    /// Cells to plan in the next round.
    next: Vec<usize>,
    /// `true` while a cell is in `next`.
    listed: Vec<bool>,
    /// The listing epoch in which each cell's slope was last examined, and the current epoch
    /// (one per round): a cell next to several changed cells is examined once.
    checked: Vec<u64>,
    epoch: u64,
    /// Planned outflow of each cell of this round to its neighbour slots `[W, E, S, N]` (m),
    /// before the scaling of its receivers.
    out: Vec<[f64; 4]>,
    /// A giver's planned height after its move (all its outflows, none of its inflows); after
    /// the moves of a round are applied, the height of each changed cell before them.
    lowered: Vec<f64>,
    /// What each cell passes on to its neighbour slots in this round's rolling on (m).
    pass: Vec<[f64; 4]>,
    /// Whether a cell passes sand on or receives a pass in this round.
    rolling: Vec<bool>,
    /// The cells waiting in this round's rolling on, highest first, and their flags.
    queue: std::collections::BinaryHeap<room::Queued>,
    queued: Vec<bool>,
    /// The room of each receiver of this round's moves, as their plans took it (NaN: none).
    room_of: Vec<f64>,
    /// The factor on every inflow of a receiver in this round (1 unless several givers would
    /// raise it above one of them).
    scale: Vec<f64>,
    /// Cells whose height this round changes (givers and receivers), and their flags.
    touched: Vec<usize>,
    is_touched: Vec<bool>,
    /// Cells changed in this call, and their heights before it (to restore on failure).
    changed: Vec<usize>,
    saved: Vec<f64>,
    is_changed: Vec<bool>,
    /// Contiguous copies for inputs that are not in standard layout.
    h_buf: Vec<f64>,
    ground_buf: Vec<f64>,
    /// The largest `|∇h|` over the sand cells of each block of [`BLOCK`] flat indices, as found
    /// by the detection sweep, and a flag per block: the final largest slope re-examines only
    /// the blocks holding a changed cell or a neighbour of one (the others keep their slopes).
    block_max: Vec<f64>,
    dirty: Vec<bool>,
    dirty_blocks: Vec<usize>,
    /// The squared slopes of one row, for the sweeps.
    row_sq: Vec<f64>,
    /// With the `rayon` feature, the planned moves of a round's listed cells, in list order,
    /// planned in parallel (`rounds::PARALLEL_CELLS`); empty without it.
    plans: Vec<Option<([f64; 4], [f64; 4])>>,
    /// With the `rayon` feature, the scales and then the new heights of a round's changing
    /// cells, in list order, computed in parallel; empty without it.
    values: Vec<f64>,
}

/// Cells of [`Bouchaud::plans`] and [`Bouchaud::values`] on `grid`: one per cell with the
/// `rayon` feature, else none.
fn plan_len(grid: &Grid) -> usize {
    if cfg!(feature = "rayon") {
        grid.cells()
    } else {
        0
    }
}

impl Bouchaud {
    /// An avalanche relaxation for `grid` with `params`; all scratch is made here.
    ///
    /// # Errors
    /// [`Error::BadParameter`] from [`AvalancheParams::validate`]; [`Error::OutOfMemory`] if
    /// the scratch cannot be allocated.
    pub fn new(grid: &Grid, params: AvalancheParams) -> Result<Self, Error> {
        params.validate()?;
        let n = grid.cells();
        let tan_repose = params.tan_repose();
        let tan_relaxed = params.relaxed_angle_deg.to_radians().tan();
        let rule = Rule::new(
            grid.dx(),
            grid.dy(),
            tan_repose,
            tan_relaxed,
            params.tolerance,
        );
        let (what, blocks) = ("avalanche scratch", n.div_ceil(BLOCK));
        Ok(Bouchaud {
            grid: *grid,
            params,
            tan_repose,
            rule,
            active: memory::with_capacity(what, n)?,
            next: memory::with_capacity(what, n)?,
            listed: memory::filled(what, n, false)?,
            checked: memory::filled(what, n, 0)?,
            epoch: 0,
            out: memory::filled(what, n, [0.0; 4])?,
            lowered: memory::filled(what, n, 0.0)?,
            pass: memory::filled(what, n, [0.0; 4])?,
            rolling: memory::filled(what, n, false)?,
            queue: std::collections::BinaryHeap::from(memory::with_capacity(what, n)?),
            queued: memory::filled(what, n, false)?,
            room_of: memory::filled(what, n, f64::NAN)?,
            scale: memory::filled(what, n, 1.0)?,
            touched: memory::with_capacity(what, n)?,
            is_touched: memory::filled(what, n, false)?,
            changed: memory::with_capacity(what, n)?,
            saved: memory::filled(what, n, 0.0)?,
            is_changed: memory::filled(what, n, false)?,
            h_buf: memory::with_capacity(what, n)?,
            ground_buf: memory::with_capacity(what, n)?,
            block_max: memory::filled(what, blocks, 0.0)?,
            dirty: memory::filled(what, blocks, false)?,
            dirty_blocks: memory::with_capacity(what, blocks)?,
            row_sq: vec![0.0; grid.nx()],
            plans: memory::filled(what, plan_len(grid), None)?,
            values: memory::filled(what, plan_len(grid), 0.0)?,
        })
    }

    /// Bytes of the grid-sized buffers [`Bouchaud::new`] allocates on `grid` (lists, flags,
    /// outflows and copies of the surface; the lists' room is reserved, not written).
    pub fn memory_bytes(grid: &Grid) -> u128 {
        let n = grid.cells();
        // active, next, touched, changed; listed, is_touched, is_changed, queued, rolling;
        // checked; out, pass; queue; lowered, scale, room_of, saved, h_buf, ground_buf; with
        // `rayon`, plans and values.
        let per_cell = 4 * size_of::<usize>()
            + 5 * size_of::<bool>()
            + size_of::<u64>()
            + 2 * size_of::<[f64; 4]>()
            + size_of::<room::Queued>()
            + 6 * size_of::<f64>();
        memory::bytes_of::<u8>(n)
            .saturating_mul(per_cell as u128)
            .saturating_add(memory::bytes_of::<Option<([f64; 4], [f64; 4])>>(plan_len(
                grid,
            )))
            .saturating_add(memory::bytes_of::<f64>(plan_len(grid)))
    }

    /// The parameters.
    pub fn params(&self) -> &AvalancheParams {
        &self.params
    }

    /// `tan θ` of the angle of repose.
    pub fn tan_repose(&self) -> f64 {
        self.tan_repose
    }

    /// The grid this component was built for.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The slope measure `|∇h|` of the module docs at cell `(j, i)` of `h` (dimensionless).
    ///
    /// # Panics
    /// If `h` does not have the grid's shape or `(j, i)` is outside it.
    pub fn slope_at(&self, h: &ArrayRef2<f64>, j: usize, i: usize) -> f64 {
        assert_eq!(h.dim(), self.grid.shape(), "h must have the grid's shape");
        let n = self.neighbours(j * self.grid.nx() + i);
        let at = |k: usize| h[[k / self.grid.nx(), k % self.grid.nx()]];
        let c = at(j * self.grid.nx() + i);
        let drop = |a: Nbr, b: Nbr| {
            let d = |m: Nbr| m.map_or(0.0, |m| c - at(m));
            d(a).max(d(b)).max(0.0)
        };
        let dx = drop(n[0], n[1]) / self.grid.dx();
        let dy = drop(n[2], n[3]) / self.grid.dy();
        (dx * dx + dy * dy).sqrt()
    }

    /// Relaxes `h` in place to the angle of repose over the non-erodible `ground`.
    ///
    /// A surface that is already stable (every cell holding sand at most `tan θ + tolerance`)
    /// is left bit-identical. Allocation-free.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] if a shape is not `(ny, nx)`; [`Error::NonFinite`] for a NaN or
    /// infinite height; [`Error::SandBelowGround`] where `h < ground`;
    /// [`Error::NotConverged`] after `max_iterations` rounds. On any error `h` is unchanged.
    pub fn relax(
        &mut self,
        h: &mut ArrayRef2<f64>,
        ground: &ArrayRef2<f64>,
    ) -> Result<RelaxInfo, Error> {
        let shape = self.grid.shape();
        check_shape("h", h, shape)?;
        check_shape("ground", ground, shape)?;
        // On a pool thread, so that the rounds' parallel plans fork from inside the pool.
        parallel::on_pool(|| self.relax_checked(h, ground))
    }

    /// [`Self::relax`] after the shape checks.
    fn relax_checked(
        &mut self,
        h: &mut ArrayRef2<f64>,
        ground: &ArrayRef2<f64>,
    ) -> Result<RelaxInfo, Error> {
        let mut h_buf = std::mem::take(&mut self.h_buf);
        let mut g_buf = std::mem::take(&mut self.ground_buf);
        let result = {
            let g: &[f64] = match ground.as_slice() {
                Some(s) => s,
                None => {
                    g_buf.clear();
                    g_buf.extend(ground.iter());
                    &g_buf
                }
            };
            match h.as_slice_mut() {
                Some(hs) => self.relax_slices(hs, g),
                None => {
                    h_buf.clear();
                    h_buf.extend(h.iter());
                    let r = self.relax_slices(&mut h_buf, g);
                    if r.as_ref().is_ok_and(|info| info.cells_changed > 0) {
                        h.iter_mut().zip(h_buf.iter()).for_each(|(a, &b)| *a = b);
                    }
                    r
                }
            }
        };
        self.h_buf = h_buf;
        self.ground_buf = g_buf;
        result
    }
}

impl Model for Bouchaud {
    fn name(&self) -> &'static str {
        "avalanche"
    }
    fn role(&self) -> Role {
        Role::Relaxation
    }
    fn reads(&self) -> &'static [Field] {
        &[Field::Surface, Field::Ground]
    }
    fn writes(&self) -> &'static [Field] {
        &[Field::Surface]
    }
    fn init(&mut self, state: &State) -> Result<(), Error> {
        self.grid.ensure_same(state.grid())?;
        state.check_shapes()
    }
    /// Relaxes `state.h` (`dt` is ignored: the relaxation is instantaneous). No sand crosses a
    /// boundary, so the ledger is zero; `iterations` and `max_slope` are those of
    /// [`Bouchaud::relax`], `residual` is `max(0, max_slope − tan θ)`.
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        self.grid.ensure_same(state.grid())?;
        let info = self.relax(&mut state.h, &state.ground)?;
        Ok(StepInfo {
            iterations: info.iterations,
            max_slope: info.max_slope,
            residual: (info.max_slope - self.tan_repose).max(0.0),
            ..StepInfo::default()
        })
    }
}
