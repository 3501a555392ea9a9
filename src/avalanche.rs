//! Avalanches: relaxation of the surface to the angle of repose — [`Bouchaud`] (DESIGN §2.5).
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
//! `tolerance` of `tan θr`) keeps only its *room* — the rise that brings it to `tan θr` — of
//! what lands on it: the rest rolls on down the face (the rolling layer `R` of the model, which
//! deposits only where the surface is below the angle). So the toppling cell relaxes against
//! such a receiver raised by at most its room, not by all that lands; the receiver then
//! topples the surplus further down in the next round. Excess at the top of a slip face already
//! at the angle is thereby carried down the face, one cell per round, instead of coming back as
//! a halving topple at every step of its way. Where the rolling sand comes to rest (a receiver
//! draining onto cells below the angle) the plain rule applies, which keeps the flanks of a
//! pile exactly at the angle.
//!
//! *Split.* The x/y shares of a topple are those of the drops the move *leaves* (found by a
//! few fixed-point rounds from the present drops): a side drop that the move itself removes
//! sends nothing sideways. In particular, where the move stops at the level of its receiver on
//! one axis ("never raise a receiver above itself") while the cell is still over-steep, that
//! axis is dropped and the move solved again without it — kept if that receiver then stands at
//! or above the cell, else the fixed point alone decides. (Without this, the fixed point's share
//! for that axis only shrinks from round to round, and a brink holding a step's deposit gives
//! no more than its small side drop per topple: `tests/avalanche_cost.rs`,
//! `docs/performance.md` §27.)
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
//! 3. *Apply.* Each changed cell takes its new height from its own (scaled) outflows and its
//!    neighbours' (scaled) inflows: `h' = (h − ((o_W + o_E) + (o_S + o_N))) + ((i_W + i_E) +
//!    (i_S + i_N))`, the same number leaving the giver and reaching the receiver.
//!
//! The result of a round is a function of `h` alone, not of the order in which the cells are
//! listed or visited; and since the sums pair W with E and S with N, a surface mirrored in x or
//! y gives the mirrored result bit for bit, and a surface of identical rows keeps identical rows
//! (the same arithmetic in every row). An index-ordered relaxation does not have this: of a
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
//! *End state.* It is that of the earlier height-ordered toppling, which the same tests check:
//! every cell holding sand has `|∇h| ≤ tan θ + tolerance`, and a drop between two cells is
//! decreased only by a topple of its upper cell, which leaves that cell at `tan θr` (up to the
//! Newton stop, `tan θr · tolerance / 4`), or by sand landing on its lower cell. On a profile
//! the flanks of a collapsed column therefore end at the angle (every drop within `2 ·
//! tolerance` of `tan θ · dx`, tested) and the peak lies between the peaks of the steepest
//! piles of the same volume with those drops (`tests/avalanche.rs` derives the two bounds).
//!
//! *Cost.* A parcel rolling down a face at the angle moves one cell per round; the number of
//! rounds follows the length of the longest face, not a diffusion time. A parcel landing on a
//! cell that passes its own parcel on in the same round finds a hole there and fills it by the
//! plain rule, so on a profile a thin layer at the brink costs up to two topples per cell a
//! parcel crosses (`tests/avalanche_cost.rs`). See `RelaxInfo` and `docs/performance.md`.
//! Carrying the sand on down a face at the angle within a round (visiting the cells it reaches
//! from the highest down on the round's surface, so still independent of the order of the
//! cells) was tried and not kept: 1.5–5× fewer topples on the bench surfaces and 1.4–2.5×
//! faster on the standard model's, but only 1.24–1.30× on the per-step dune field at 512×64 and
//! up to 2.8× slower with hysteresis; in 2-D the topples that remain were the plain-rule ones
//! around the brink (`docs/performance.md` §14), since cut 2–3× by the axis rule of *Split*
//! (§27).
//!
//! # Source
//! J.-P. Bouchaud, M. E. Cates, J. Ravi Prakash, S. F. Edwards, "A model for the dynamics of
//! sandpile surfaces", J. Phys. I France 4 (1994) 1383; as used by V. Schwämmle &
//! H. J. Herrmann, "Modelling transverse dunes", Earth Surf. Process. Landforms (2004).

use ndarray::ArrayRef2;

use crate::error::Error;
use crate::model::{Field, Model, Role, StepInfo};
use crate::surface::{Grid, State, check_shape, finite_fast};

/// Newton iterations per topple (the local problem is piecewise quadratic; 2–4 suffice).
const NEWTON_ITERATIONS: usize = 40;

/// Rounds of the fixed point that takes the x/y split of a topple from the drops it leaves.
const SPLIT_ROUNDS: usize = 4;

/// Parameters of [`Bouchaud`]. `Default` gives the values of DESIGN §2.5.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AvalancheParams {
    /// Angle of repose θ, degrees, in (0°, 90°): sand steeper than `tan θ` slides. Default 34°.
    pub repose_angle_deg: f64,
    /// Angle θr a toppling cell relaxes to, degrees, in (0°, θ]. Default: equal to the angle of
    /// repose (34°), the steady state of the Bouchaud model. A smaller value models the paper's
    /// "relaxes to a somewhat smaller angle" (hysteresis) and makes avalanches run down a whole
    /// slip face at once.
    pub relaxed_angle_deg: f64,
    /// Slope tolerance (dimensionless, on `tan θ`), finite and > 0: a cell topples only if its
    /// `|∇h|` exceeds `tan θ + tolerance`, so after [`Bouchaud::relax`] every cell holding sand
    /// has `|∇h| ≤ tan θ + tolerance`. Default `1e-3` (0.03° at 34°; `1e-4` before 2026-12-17:
    /// the end state moves by a few cm in height on a dune field, and a mature field's
    /// relaxations need ≈ 35 % fewer topples, `docs/performance.md` §19).
    pub tolerance: f64,
    /// Most iterations (synchronous rounds over the unstable cells) per call, ≥ 1. Default
    /// 100 000.
    pub max_iterations: usize,
}

impl Default for AvalancheParams {
    fn default() -> Self {
        AvalancheParams {
            repose_angle_deg: 34.0,
            relaxed_angle_deg: 34.0,
            tolerance: 1e-3,
            max_iterations: 100_000,
        }
    }
}

impl AvalancheParams {
    /// Checks every parameter.
    ///
    /// # Errors
    /// [`Error::BadParameter`] naming the first parameter out of range, with its value.
    pub fn validate(&self) -> Result<(), Error> {
        let theta = self.repose_angle_deg;
        if !(theta.is_finite() && theta > 0.0 && theta < 90.0) {
            return Err(Error::param(
                "repose_angle_deg",
                theta,
                "finite, in (0, 90) degrees",
            ));
        }
        let relaxed = self.relaxed_angle_deg;
        if !(relaxed.is_finite() && relaxed > 0.0 && relaxed <= theta) {
            return Err(Error::param(
                "relaxed_angle_deg",
                relaxed,
                "finite, in (0, repose_angle_deg] degrees",
            ));
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(Error::param("tolerance", self.tolerance, "finite and > 0"));
        }
        if self.max_iterations == 0 {
            return Err(Error::param("max_iterations", 0.0, ">= 1"));
        }
        Ok(())
    }
}

/// What one call of [`Bouchaud::relax`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RelaxInfo {
    /// Synchronous rounds over the list of unstable cells (0 if the surface was already stable).
    pub iterations: usize,
    /// Topples done (each moves sand from one cell to its downhill neighbours): the work.
    pub topples: usize,
    /// Distinct cells whose height changed.
    pub cells_changed: usize,
    /// Largest remaining `|∇h|` (the measure of the module docs, dimensionless) over the cells
    /// that hold erodible sand; bare non-erodible ground may be steeper. 0 if no cell holds sand.
    pub max_slope: f64,
}

/// Relaxation of the sand surface to the angle of repose: the steady state of the Bouchaud et
/// al. avalanche model (DESIGN §2.5). See the [module docs](self) for the slope measure and the
/// scheme.
///
/// * **Equation**: find `h'` with the same sand volume, `ground ≤ h'`, and `|∇h'| ≤ tan θ`
///   (+ tolerance) at every cell holding sand, sand having moved only downhill.
/// * **Units**: heights in m; slopes dimensionless; angles in degrees.
/// * **Boundaries**: periodic axes wrap; an open edge is a zero-gradient ghost, so no sand
///   crosses it (DESIGN §2.6) and the ledger of a step is always zero.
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
    /// `tan θr`, the slope a toppling cell relaxes to.
    tan_relaxed: f64,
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
    /// Division by `dx`, `dy`, `dx²` and `dy²` in the topples, and whether all four are
    /// powers of two (see [`Divisor`]).
    per_dx: Divisor,
    per_dy: Divisor,
    per_dx2: Divisor,
    per_dy2: Divisor,
    exact_reciprocals: bool,
}

/// A grid spacing (or its square) as a divisor. Where `d` is a power of two its reciprocal is
/// exact, and `x · (1/d)` is the same correctly rounded number as `x / d`, bit for bit: the
/// topples then multiply (a fraction of the latency of a division, on the Newton's critical
/// path), else they divide. The common spacings (1 m, 2 m) are powers of two.
#[derive(Debug, Clone, Copy)]
struct Divisor {
    d: f64,
    inv: f64,
}

impl Divisor {
    fn new(d: f64) -> Self {
        Divisor { d, inv: 1.0 / d }
    }

    /// Whether `d` and `1/d` are normal powers of two (so that `x · inv` is `x / d`).
    fn exact(self) -> bool {
        let power_of_two = |x: f64| x.is_normal() && x.to_bits() & ((1u64 << 52) - 1) == 0;
        power_of_two(self.d) && power_of_two(self.inv)
    }

    /// `x / d`, by the reciprocal if `EXACT` (only where [`Self::exact`]).
    #[inline(always)]
    fn of<const EXACT: bool>(self, x: f64) -> f64 {
        if EXACT { x * self.inv } else { x / self.d }
    }
}

/// Flat indices per block of [`Bouchaud`]'s record of the largest slope.
const BLOCK: usize = 16;

/// Cells per chunk of a row in the sweeps.
const CHUNK: usize = 64;

/// A neighbour slot: `None` is the cell itself (an open edge's ghost, or a periodic axis of one
/// cell), whose drop is always zero.
type Nbr = Option<usize>;

impl Bouchaud {
    /// An avalanche relaxation for `grid` with `params`; all scratch is made here.
    ///
    /// # Errors
    /// [`Error::BadParameter`] from [`AvalancheParams::validate`].
    pub fn new(grid: &Grid, params: AvalancheParams) -> Result<Self, Error> {
        params.validate()?;
        let n = grid.cells();
        let (dx, dy) = (grid.dx(), grid.dy());
        let per = [dx, dy, dx * dx, dy * dy].map(Divisor::new);
        Ok(Bouchaud {
            grid: *grid,
            params,
            tan_repose: params.repose_angle_deg.to_radians().tan(),
            tan_relaxed: params.relaxed_angle_deg.to_radians().tan(),
            active: Vec::with_capacity(n),
            next: Vec::with_capacity(n),
            listed: vec![false; n],
            checked: vec![0; n],
            epoch: 0,
            out: vec![[0.0; 4]; n],
            lowered: vec![0.0; n],
            scale: vec![1.0; n],
            touched: Vec::with_capacity(n),
            is_touched: vec![false; n],
            changed: Vec::with_capacity(n),
            saved: vec![0.0; n],
            is_changed: vec![false; n],
            h_buf: Vec::with_capacity(n),
            ground_buf: Vec::with_capacity(n),
            block_max: vec![0.0; n.div_ceil(BLOCK)],
            dirty: vec![false; n.div_ceil(BLOCK)],
            dirty_blocks: Vec::with_capacity(n.div_ceil(BLOCK)),
            row_sq: vec![0.0; grid.nx()],
            per_dx: per[0],
            per_dy: per[1],
            per_dx2: per[2],
            per_dy2: per[3],
            exact_reciprocals: per.iter().all(|p| p.exact()),
        })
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

    /// The four neighbours `[W, E, S, N]` of flat index `k`.
    #[inline]
    fn neighbours(&self, k: usize) -> [Nbr; 4] {
        let nx = self.grid.nx();
        self.neighbours_at(k, k / nx, k % nx)
    }

    /// The four neighbours `[W, E, S, N]` of flat index `k = j · nx + i`.
    #[inline]
    fn neighbours_at(&self, k: usize, j: usize, i: usize) -> [Nbr; 4] {
        let (nx, ny) = (self.grid.nx(), self.grid.ny());
        let px = self.grid.x_boundary().is_periodic();
        let py = self.grid.y_boundary().is_periodic();
        let w = if i > 0 {
            Some(k - 1)
        } else if px && nx > 1 {
            Some(k + nx - 1)
        } else {
            None
        };
        let e = if i + 1 < nx {
            Some(k + 1)
        } else if px && nx > 1 {
            Some(k + 1 - nx)
        } else {
            None
        };
        let s = if j > 0 {
            Some(k - nx)
        } else if py && ny > 1 {
            Some(k + (ny - 1) * nx)
        } else {
            None
        };
        let n = if j + 1 < ny {
            Some(k + nx)
        } else if py && ny > 1 {
            Some(k - (ny - 1) * nx)
        } else {
            None
        };
        [w, e, s, n]
    }

    /// `|∇h|` at flat index `k`.
    #[inline]
    fn slope(&self, h: &[f64], k: usize) -> f64 {
        self.slope_nb(h, k, self.neighbours(k))
    }

    /// `|∇h|` at flat index `k` with neighbours `n`.
    #[inline]
    fn slope_nb(&self, h: &[f64], k: usize, n: [Nbr; 4]) -> f64 {
        self.slope_sq_nb(h, k, n).sqrt()
    }

    /// `|∇h|²` at flat index `k` (the square that [`Self::slope`] takes the root of).
    #[inline]
    fn slope_sq(&self, h: &[f64], k: usize) -> f64 {
        self.slope_sq_nb(h, k, self.neighbours(k))
    }

    /// `|∇h|²` at flat index `k` with neighbours `n`.
    #[inline]
    fn slope_sq_nb(&self, h: &[f64], k: usize, n: [Nbr; 4]) -> f64 {
        let c = h[k];
        let low = |a: Nbr, b: Nbr| {
            let ha = a.map_or(c, |m| h[m]);
            let hb = b.map_or(c, |m| h[m]);
            (c - ha.min(hb)).max(0.0)
        };
        let ax = low(n[0], n[1]) / self.grid.dx();
        let ay = low(n[2], n[3]) / self.grid.dy();
        ax * ax + ay * ay
    }

    /// Lists `k` for the next round if it holds sand and is steeper than `threshold`.
    #[inline(always)]
    fn list(&mut self, h: &[f64], g: &[f64], k: usize, threshold: f64) {
        if self.checked[k] == self.epoch {
            return;
        }
        self.checked[k] = self.epoch;
        if !self.listed[k] && h[k] > g[k] && self.slope(h, k) > threshold {
            self.listed[k] = true;
            self.next.push(k);
        }
    }

    /// Marks `k` as changing in this round.
    #[inline]
    fn touch(&mut self, k: usize) {
        if !self.is_touched[k] {
            self.is_touched[k] = true;
            self.touched.push(k);
        }
    }

    /// Records the height of `k` before its first change in this call.
    #[inline]
    fn remember(&mut self, h: &[f64], k: usize) {
        if !self.is_changed[k] {
            self.is_changed[k] = true;
            self.saved[k] = h[k];
            self.changed.push(k);
        }
    }

    /// The planned inflow of `k` from its neighbours' moves (before scaling) and the lowest
    /// planned height of the givers among them (∞ if none). The sum pairs W with E and S with
    /// N, so it does not depend on the orientation of the axes.
    #[inline]
    fn inflow(&self, k: usize) -> (f64, f64) {
        let nb = self.neighbours(k);
        let mut lowest = f64::INFINITY;
        // The slot of a neighbour that points back to k: W ↔ E, S ↔ N.
        let mut received = |s: usize| match nb[s] {
            Some(m) if self.out[m][s ^ 1] > 0.0 => {
                lowest = lowest.min(self.lowered[m]);
                self.out[m][s ^ 1]
            }
            _ => 0.0,
        };
        let (w, e, so, n) = (received(0), received(1), received(2), received(3));
        ((w + e) + (so + n), lowest)
    }

    /// The height of `k` after this round's moves: its own planned outflows and the inflows
    /// from its neighbours, every move into a receiver `r` multiplied by `scale[r]`. Each move
    /// is the same number on the giver's side and the receiver's, so volume is conserved to
    /// round-off; the sums pair W with E and S with N, so mirror images give mirror images.
    #[inline]
    fn settled(&self, h: &[f64], g: &[f64], k: usize) -> f64 {
        let nb = self.neighbours(k);
        let own = &self.out[k];
        let given = |s: usize| match nb[s] {
            Some(r) if own[s] > 0.0 => own[s] * self.scale[r],
            _ => 0.0,
        };
        let received = |s: usize| match nb[s] {
            Some(m) if self.out[m][s ^ 1] > 0.0 => self.out[m][s ^ 1] * self.scale[k],
            _ => 0.0,
        };
        let out = (given(0) + given(1)) + (given(2) + given(3));
        let gained = (received(0) + received(1)) + (received(2) + received(3));
        // An emptied giver may land an ulp below the ground: the ground bounds it.
        ((h[k] - out) + gained).max(g[k])
    }

    /// The first cell, in index order, with a non-finite height or ground or with sand below
    /// the ground, as the error [`Bouchaud::relax`] returns for it.
    fn first_bad(&self, h: &[f64], g: &[f64]) -> Option<Error> {
        let nx = self.grid.nx();
        for k in 0..h.len() {
            let (hk, gk) = (h[k], g[k]);
            let (j, i) = (k / nx, k % nx);
            if !hk.is_finite() {
                return Some(Error::NonFinite {
                    field: "h",
                    j,
                    i,
                    value: hk,
                });
            }
            if !gk.is_finite() {
                return Some(Error::NonFinite {
                    field: "ground",
                    j,
                    i,
                    value: gk,
                });
            }
            if hk < gk {
                return Some(Error::SandBelowGround {
                    j,
                    i,
                    h: hk,
                    ground: gk,
                });
            }
        }
        None
    }

    /// Lists `k` (a sand cell of slope `s`) for the next round if `s` is above `threshold`.
    #[inline]
    fn list_steep(&mut self, k: usize, s: f64, threshold: f64) {
        if s > threshold && !self.listed[k] {
            self.listed[k] = true;
            self.next.push(k);
        }
    }

    /// The largest `|∇h|` over the sand cells of the whole grid, listing every over-steep one.
    /// With `record`, also the largest slope of each block, into `block_max`. Row by row: the
    /// squared slopes `(Dx/dx)² + (Dy/dy)²` of a row's inner cells from the row and its two
    /// neighbour rows (the same arithmetic as [`Self::slope`] before its square root; an open
    /// edge's ghost row is the row itself), then the sand cells among them, by chunks of
    /// [`CHUNK`] cells: a chunk without sand is skipped.
    ///
    /// The square root is taken only where it decides something: a correctly rounded `√` is
    /// monotone, so the largest slope of a block (or of the grid) is the root of the largest
    /// square, bit for bit, and a cell is compared with `threshold` by its root only if its
    /// square is above `(threshold · (1 − 1e-9))²`, a bound below every square whose root could
    /// exceed `threshold`. The listing and the slopes are those of [`Self::slope`] cell by cell.
    fn sweep(&mut self, h: &[f64], g: &[f64], threshold: f64, record: bool) -> f64 {
        if self.exact_reciprocals {
            self.sweep_impl::<true>(h, g, threshold, record)
        } else {
            self.sweep_impl::<false>(h, g, threshold, record)
        }
    }

    fn sweep_impl<const EXACT: bool>(
        &mut self,
        h: &[f64],
        g: &[f64],
        threshold: f64,
        record: bool,
    ) -> f64 {
        let (nx, ny) = (self.grid.nx(), self.grid.ny());
        let (per_dx, per_dy) = (self.per_dx, self.per_dy);
        let candidate = {
            let t = threshold * (1.0 - 1e-9);
            t * t
        };
        if record {
            self.block_max.fill(0.0);
        }
        let mut row_sq = std::mem::take(&mut self.row_sq);
        let mut max_sq = 0.0f64;
        for j in 0..ny {
            let base = j * nx;
            // The S and N neighbours of the row's first cell start their rows (or are ghosts).
            let nb = self.neighbours_at(base, j, 0);
            let (s_base, n_base) = (nb[2].unwrap_or(base), nb[3].unwrap_or(base));
            let (row, grow) = (&h[base..base + nx], &g[base..base + nx]);
            let south = &h[s_base..s_base + nx];
            let north = &h[n_base..n_base + nx];
            // By chunks of a row; a chunk without sand has nothing to examine (a bare floor).
            for c0 in (0..nx).step_by(CHUNK) {
                let c1 = (c0 + CHUNK).min(nx);
                if !row[c0..c1].iter().zip(&grow[c0..c1]).any(|(a, b)| a > b) {
                    continue;
                }
                if nx >= 3 {
                    for i in c0.max(1)..c1.min(nx - 1) {
                        let c = row[i];
                        let ax = per_dx.of::<EXACT>((c - row[i - 1].min(row[i + 1])).max(0.0));
                        let ay = per_dy.of::<EXACT>((c - south[i].min(north[i])).max(0.0));
                        row_sq[i] = ax * ax + ay * ay;
                    }
                    if c0 == 0 {
                        row_sq[0] = self.slope_sq(h, base);
                    }
                    if c1 == nx {
                        row_sq[nx - 1] = self.slope_sq(h, base + nx - 1);
                    }
                } else {
                    for (i, q) in row_sq[c0..c1].iter_mut().enumerate() {
                        *q = self.slope_sq(h, base + c0 + i);
                    }
                }
                // Bare cells count as 0 (their slope is not measured); every value is finite
                // (validated), so plain comparisons take the maxima.
                let mut chunk_max = 0.0f64;
                for i in c0..c1 {
                    let q = if row[i] > grow[i] { row_sq[i] } else { 0.0 };
                    row_sq[i] = q;
                    chunk_max = if q > chunk_max { q } else { chunk_max };
                }
                max_sq = if chunk_max > max_sq {
                    chunk_max
                } else {
                    max_sq
                };
                if record {
                    let mut k = base + c0;
                    while k < base + c1 {
                        let end = ((k / BLOCK + 1) * BLOCK).min(base + c1);
                        let m = row_sq[k - base..end - base]
                            .iter()
                            .fold(0.0f64, |m, &q| if q > m { q } else { m });
                        let b = &mut self.block_max[k / BLOCK];
                        *b = if m > *b { m } else { *b };
                        k = end;
                    }
                }
                if chunk_max > candidate {
                    for (i, &q) in row_sq.iter().enumerate().take(c1).skip(c0) {
                        if q > candidate {
                            self.list_steep(base + i, q.sqrt(), threshold);
                        }
                    }
                }
            }
        }
        self.row_sq = row_sq;
        if record {
            self.block_max.iter_mut().for_each(|b| *b = b.sqrt());
        }
        max_sq.sqrt()
    }

    /// The largest `|∇h|` over the sand cells after the rounds, listing every over-steep one,
    /// from the blocks that hold a cell changed in this call or a neighbour of one (the only
    /// cells whose slope can differ from that of the detection sweep) and the detection
    /// sweep's record of the other blocks: the same number as a sweep over the whole grid.
    fn final_max_slope(&mut self, h: &[f64], g: &[f64], threshold: f64) -> f64 {
        for idx in 0..self.changed.len() {
            let k = self.changed[idx];
            let nb = self.neighbours(k);
            for m in [Some(k), nb[0], nb[1], nb[2], nb[3]].into_iter().flatten() {
                let b = m / BLOCK;
                if !self.dirty[b] {
                    self.dirty[b] = true;
                    self.dirty_blocks.push(b);
                }
            }
        }
        let mut max_slope = 0.0f64;
        for (b, &m) in self.block_max.iter().enumerate() {
            if !self.dirty[b] {
                max_slope = max_slope.max(m);
            }
        }
        for idx in 0..self.dirty_blocks.len() {
            let b = self.dirty_blocks[idx];
            self.dirty[b] = false;
            for k in b * BLOCK..((b + 1) * BLOCK).min(h.len()) {
                if h[k] > g[k] {
                    let s = self.slope(h, k);
                    max_slope = max_slope.max(s);
                    self.list_steep(k, s, threshold);
                }
            }
        }
        self.dirty_blocks.clear();
        max_slope
    }

    fn relax_slices(&mut self, h: &mut [f64], g: &[f64]) -> Result<RelaxInfo, Error> {
        let threshold = self.tan_repose + self.params.tolerance;
        // Validation: one pass over the contiguous arrays; the first bad cell is reported.
        // By chunks, each without an early exit, so that the compiler vectorises it.
        let valid = h.chunks(CHUNK).zip(g.chunks(CHUNK)).all(|(hc, gc)| {
            hc.iter().zip(gc).fold(true, |ok, (&a, &b)| {
                ok & finite_fast(a) & finite_fast(b) & (a >= b)
            })
        });
        if !valid {
            if let Some(err) = self.first_bad(h, g) {
                return Err(err);
            }
        }
        // Detection sweep: the unstable cells, the largest slope, and its record per block.
        let max_slope = self.sweep(h, g, threshold, true);
        // A listed cell that plans no move (none found so far): the final check then sweeps
        // the whole grid, which lists it again, as before the blocks.
        let mut stuck = false;
        let mut info = RelaxInfo {
            max_slope,
            ..RelaxInfo::default()
        };
        loop {
            while !self.next.is_empty() {
                if info.iterations == self.params.max_iterations {
                    let residual = self
                        .next
                        .iter()
                        .fold(0.0f64, |m, &k| m.max(self.slope(h, k) - self.tan_repose));
                    self.restore(h);
                    return Err(Error::NotConverged {
                        component: "avalanche",
                        iterations: info.iterations,
                        residual,
                    });
                }
                info.iterations += 1;
                // One round. Plan: every over-steep cell's move from the same iterate.
                std::mem::swap(&mut self.active, &mut self.next);
                for idx in 0..self.active.len() {
                    let k = self.active[idx];
                    self.listed[k] = false;
                }
                for idx in 0..self.active.len() {
                    let k = self.active[idx];
                    let plan = if self.exact_reciprocals {
                        self.plan::<true>(h, g, k, threshold)
                    } else {
                        self.plan::<false>(h, g, k, threshold)
                    };
                    let Some(flows) = plan else {
                        stuck = true;
                        continue;
                    };
                    info.topples += 1;
                    self.out[k] = flows;
                    self.lowered[k] = h[k] - ((flows[0] + flows[1]) + (flows[2] + flows[3]));
                    self.touch(k);
                    let nb = self.neighbours(k);
                    for s in 0..4 {
                        if flows[s] > 0.0 {
                            if let Some(r) = nb[s] {
                                self.touch(r);
                            }
                        }
                    }
                }
                self.active.clear();
                // Several givers into one receiver: scale its inflows so that it does not
                // rise above the lowest of them (each plan alone keeps it below its giver).
                for idx in 0..self.touched.len() {
                    let k = self.touched[idx];
                    let (inflow, lowest) = self.inflow(k);
                    self.scale[k] = if inflow <= 0.0 || h[k] + inflow <= lowest {
                        1.0
                    } else {
                        ((lowest - h[k]) / inflow).clamp(0.0, 1.0)
                    };
                }
                // Apply all moves together (each cell's new height depends only on the plans).
                for idx in 0..self.touched.len() {
                    let k = self.touched[idx];
                    let new = self.settled(h, g, k);
                    self.remember(h, k);
                    self.lowered[k] = h[k];
                    h[k] = new;
                }
                // Only the changed cells and their neighbours can have become steeper; and a
                // neighbour only of cells that rose cannot: its slope takes the lowest
                // neighbour on each axis, which a rise does not lower. So the neighbours of a
                // cell are examined only if it fell (or if a listed cell planned no move in
                // this call: it may be over-steep and not listed, and is listed again as
                // before, when a neighbour changes).
                self.epoch += 1;
                for idx in 0..self.touched.len() {
                    let k = self.touched[idx];
                    self.is_touched[k] = false;
                    self.out[k] = [0.0; 4];
                    self.scale[k] = 1.0;
                    self.list(h, g, k, threshold);
                    if h[k] < self.lowered[k] || stuck {
                        for m in self.neighbours(k).into_iter().flatten() {
                            self.list(h, g, m, threshold);
                        }
                    }
                }
                self.touched.clear();
            }
            if self.changed.is_empty() {
                break;
            }
            // Final check: the exact largest slope, and a guard that nothing was missed. Every
            // cell whose slope a round changed was examined after it (the worklist), so only a
            // listed cell that planned no move can still be over-steep: then the whole grid is
            // swept, else only the blocks around the changed cells.
            info.max_slope = if stuck {
                self.sweep(h, g, threshold, false)
            } else {
                self.final_max_slope(h, g, threshold)
            };
            if self.next.is_empty() {
                break;
            }
        }
        info.cells_changed = self.changed.len();
        for idx in 0..self.changed.len() {
            let k = self.changed[idx];
            self.is_changed[k] = false;
        }
        self.changed.clear();
        Ok(info)
    }

    /// Puts back the heights saved before the first change of each cell.
    fn restore(&mut self, h: &mut [f64]) {
        for &k in &self.changed {
            h[k] = self.saved[k];
            self.is_changed[k] = false;
        }
        self.changed.clear();
        for &k in &self.next {
            self.listed[k] = false;
        }
        self.next.clear();
    }

    /// The room of receiver `m` for the lookahead of [`Self::topple`]: the rise that brings
    /// `m` to `tan θr` ([`Self::room_any`]) if each of its receivers (its lowest neighbour on
    /// each axis, if below it) is *at the angle* ([`Self::room`] finite: what lands there rolls on, so `m` ends exactly
    /// raised by its room); otherwise infinite (`m` keeps what lands, as in a plain topple).
    /// This second level keeps the end state exact where the rolling sand comes to rest (the
    /// foot of a face, the flanks of a growing pile): there the plain rule applies.
    fn pass_through_room(&self, h: &[f64], m: usize) -> f64 {
        let hm = h[m];
        let nb = self.neighbours(m);
        let height = |q: Nbr| q.map_or(f64::INFINITY, |q| h[q]);
        for (a, b) in [(nb[0], nb[1]), (nb[2], nb[3])] {
            // The receivers of m on this axis: its lower neighbour(s) there, if below m.
            let low = height(a).min(height(b));
            if low >= hm {
                continue;
            }
            for q in [a, b].into_iter().flatten() {
                if h[q] == low && self.room(h, q) == f64::INFINITY {
                    return f64::INFINITY;
                }
            }
        }
        self.room_any(h, m)
    }

    /// How far cell `m` can rise (m) before its own `|∇h|` exceeds `tan θr`, its neighbours
    /// held at their heights, if it is at the angle (`|∇h| ≥ tan θr − tolerance`): 0 if it is
    /// already at or above `tan θr`. Infinite if it is below the angle by more than the
    /// tolerance, or has no neighbour that could ever be below it.
    fn room(&self, h: &[f64], m: usize) -> f64 {
        self.room_impl(h, m, false)
    }

    /// How far cell `m` can rise before its `|∇h|` exceeds `tan θr`, whatever its slope now:
    /// 0 if it is at or above `tan θr`, infinite if no neighbour could ever be below it.
    fn room_any(&self, h: &[f64], m: usize) -> f64 {
        self.room_impl(h, m, true)
    }

    /// [`Self::room`] (`any = false`) or [`Self::room_any`] (`any = true`).
    fn room_impl(&self, h: &[f64], m: usize, any: bool) -> f64 {
        let nb = self.neighbours(m);
        let c = h[m];
        // Drop to the lowest real neighbour on an axis (−∞ if the axis has none: a ghost
        // rises with the cell, so its drop stays zero).
        let lowest = |a: Nbr, b: Nbr| -> f64 {
            let ha = a.map_or(f64::INFINITY, |k| h[k]);
            let hb = b.map_or(f64::INFINITY, |k| h[k]);
            c - ha.min(hb)
        };
        let (dx, dy) = (self.grid.dx(), self.grid.dy());
        let (ux, uy) = (lowest(nb[0], nb[1]), lowest(nb[2], nb[3]));
        let target = self.tan_relaxed;
        let (sx, sy) = (ux.max(0.0) / dx, uy.max(0.0) / dy);
        if sx * sx + sy * sy >= target * target {
            return 0.0;
        }
        if !any && (sx * sx + sy * sy).sqrt() < target - self.params.tolerance {
            return f64::INFINITY;
        }
        // Rise a with one axis active: (u + a)/d = target.
        let one = |u: f64, d: f64| target * d - u;
        if ux == f64::NEG_INFINITY && uy == f64::NEG_INFINITY {
            return f64::INFINITY;
        }
        let (a_x, a_y) = (one(ux, dx), one(uy, dy));
        // The axis that reaches the target first alone, if the other is still inactive there.
        let a1 = a_x.min(a_y);
        let other = if a_x <= a_y { uy } else { ux };
        if other + a1 <= 0.0 {
            return a1.max(0.0);
        }
        // Both active: (ux + a)²/dx² + (uy + a)²/dy² = target².
        let (ix, iy) = (1.0 / (dx * dx), 1.0 / (dy * dy));
        let qa = ix + iy;
        let qb = 2.0 * (ux * ix + uy * iy);
        let qc = ux * ux * ix + uy * uy * iy - target * target;
        let disc = (qb * qb - 4.0 * qa * qc).max(0.0);
        ((-qb + disc.sqrt()) / (2.0 * qa)).max(0.0)
    }

    /// The move of cell `k` if it holds sand and is steeper than `threshold`: the volume (m of
    /// height) it gives to each neighbour slot `[W, E, S, N]`, computed from `h` alone. Each
    /// receiver appears in one slot only (a periodic axis of two cells has the same neighbour
    /// on both sides: its first slot).
    ///
    /// `EXACT`: divide by the spacings through their reciprocals ([`Divisor`]; only where
    /// `exact_reciprocals`).
    fn plan<const EXACT: bool>(
        &self,
        h: &[f64],
        g: &[f64],
        k: usize,
        threshold: f64,
    ) -> Option<[f64; 4]> {
        let c = h[k];
        let sand = c - g[k];
        if sand <= 0.0 {
            return None;
        }
        let nb = self.neighbours(k);
        let height = |m: Nbr| m.map_or(c, |m| h[m]);
        let (dx, dy) = (self.grid.dx(), self.grid.dy());
        // Receivers along each axis: the lower neighbour(s), if below c.
        // recv[a] = (first, second-if-distinct-tie, drop)
        let axis = |a: Nbr, b: Nbr| -> (Nbr, Nbr, f64) {
            let (ha, hb) = (height(a), height(b));
            let low = ha.min(hb);
            let drop = c - low;
            if drop <= 0.0 {
                return (None, None, 0.0);
            }
            match (ha == low && a.is_some(), hb == low && b.is_some()) {
                (true, true) if a != b => (a, b, drop),
                (true, _) => (a, None, drop),
                (false, true) => (b, None, drop),
                (false, false) => (None, None, 0.0),
            }
        };
        let (x1, x2, drop_x) = axis(nb[0], nb[1]);
        let (y1, y2, drop_y) = axis(nb[2], nb[3]);
        let (sx, sy) = (
            self.per_dx.of::<EXACT>(drop_x),
            self.per_dy.of::<EXACT>(drop_y),
        );
        let slope = (sx * sx + sy * sy).sqrt();
        if slope <= threshold {
            return None;
        }
        // Share of each neighbour slot within its axis (ties halve), and the room of each
        // receiver that is at the angle (and drains onto cells at the angle): sand landing on
        // it beyond that room rolls on, so the cell relaxes against the receiver raised by at
        // most its room. Other receivers keep what lands (room ∞).
        let share = |m: Nbr, r1: Nbr, r2: Nbr| -> f64 {
            if m.is_none() || (m != r1 && m != r2) {
                0.0
            } else if r2.is_some() {
                0.5
            } else {
                1.0
            }
        };
        let shares = [
            share(nb[0], x1, x2),
            share(nb[1], x1, x2),
            share(nb[2], y1, y2),
            share(nb[3], y1, y2),
        ];
        let heights = [height(nb[0]), height(nb[1]), height(nb[2]), height(nb[3])];
        let mut rooms = [f64::INFINITY; 4];
        for s in 0..4 {
            if shares[s] > 0.0 {
                if let Some(m) = nb[s] {
                    rooms[s] = self.pass_through_room(h, m);
                }
            }
        }
        let target = self.tan_relaxed;
        let stop = 0.25 * target * self.params.tolerance;
        // Drop along the axis of slots (s0, s1) after lowering δ with the given gains, its
        // derivative in δ, and the slot it is taken at (4 if none is below): each receiver
        // rises by min(gain·δ, room).
        let axis_drop = |gains: &[f64; 4], delta: f64, s0: usize, s1: usize| {
            let mut best = (0.0, 0.0, 4);
            for s in [s0, s1] {
                if nb[s].is_some() {
                    let landed = gains[s] * delta;
                    let (rise, slope) = if landed < rooms[s] {
                        (landed, -(1.0 + gains[s]))
                    } else {
                        (rooms[s], -1.0)
                    };
                    let d = (c - delta) - (heights[s] + rise);
                    if d > best.0 {
                        best = (d, slope, s);
                    }
                }
            }
            best
        };
        // At δ = 0 nothing has landed (gain · 0 = 0 whatever the split), so the drops and the
        // slots they are taken at are those of every split round; only their derivatives
        // depend on the gains: −(1 + gain) if the slot has room, else −1 (as in `axis_drop`).
        let (ax0, _, slot_x0) = axis_drop(&[0.0; 4], 0.0, 0, 1);
        let (ay0, _, slot_y0) = axis_drop(&[0.0; 4], 0.0, 2, 3);
        let slope_at_zero = |gains: &[f64; 4], s: usize| match s {
            4 => 0.0,
            s if 0.0 < rooms[s] => -(1.0 + gains[s]),
            _ => -1.0,
        };
        // (Dx/dx, Dy/dy), φ and φ′ from each axis' drop and its derivative in δ.
        let phi = |(ax, dax): (f64, f64), (ay, day): (f64, f64)| {
            let (qx, qy) = (self.per_dx.of::<EXACT>(ax), self.per_dy.of::<EXACT>(ay));
            let v = qx.powi(2) + qy.powi(2) - target * target;
            let dv =
                self.per_dx2.of::<EXACT>(2.0 * ax * dax) + self.per_dy2.of::<EXACT>(2.0 * ay * day);
            ((qx, qy), v, dv)
        };
        let drops = |gains: &[f64; 4], delta: f64| {
            let (ax, dax, _) = axis_drop(gains, delta, 0, 1);
            let (ay, day, _) = axis_drop(gains, delta, 2, 3);
            ((ax, dax), (ay, day))
        };
        // Share of the x-receivers: the flux through the x faces, (Dx/dx)·dy : (Dy/dy)·dx,
        // taken from the drops the move leaves (the steepest descent of the relaxed cell; a
        // transient side drop that the move itself removes sends nothing sideways). A few
        // fixed-point rounds, starting from the present drops.
        //
        // Where the move stops at the level of a receiver on one axis (the bound "never raise
        // a receiver above the cell") while the cell is still over-steep, that axis' share
        // would only shrink from one split round to the next, and the cell give no more than
        // that receiver's drop: a brink cell holding a step's deposit, 0.3 m above the angle
        // with a neighbour row's brink 0.1 m below it, gave 0.1 m per topple. So the axis is
        // dropped (its receiver gets nothing) and the move solved again without it; kept if
        // that receiver then stands at or above the cell (no drop to it left, so no share by
        // the rule above), else the split is found by the fixed point alone, from the start.
        let fx_start = sx * dy / (sx * dy + sy * dx);
        let mut fx;
        let mut delta;
        let mut allow_drop = true;
        'split: loop {
            fx = fx_start;
            delta = 0.0f64;
            let mut dropped = false;
            for round in 0..=SPLIT_ROUNDS {
                let fy = 1.0 - fx;
                let gains = [
                    shares[0] * fx,
                    shares[1] * fx,
                    shares[2] * fy,
                    shares[3] * fy,
                ];
                // Largest lowering that keeps every receiver at or below c, and the sand
                // available; `bound`: the slot whose receiver sets it (4: the sand).
                let mut delta_max = sand;
                let mut bound = 4;
                for s in 0..4 {
                    if gains[s] > 0.0 {
                        let level = (c - heights[s]) / (1.0 + gains[s]);
                        if level < delta_max {
                            delta_max = level;
                            bound = s;
                        }
                    }
                }
                // Newton on φ(δ) = |∇h|²(δ) − tan²θr, convex and decreasing (each receiver
                // rises by min(gain·δ, room), concave in δ): from δ = 0 it approaches the root
                // from below, so the cell does not lower past the relaxed angle against the
                // receivers' assumed rise. `at` keeps (Dx/dx, Dy/dy) at δ while φ was last
                // evaluated there.
                delta = 0.0;
                let mut at = None;
                for iteration in 0..NEWTON_ITERATIONS {
                    let (x, y) = if iteration == 0 {
                        (
                            (ax0, slope_at_zero(&gains, slot_x0)),
                            (ay0, slope_at_zero(&gains, slot_y0)),
                        )
                    } else {
                        drops(&gains, delta)
                    };
                    let (slopes, v, dv) = phi(x, y);
                    at = Some(slopes);
                    if v <= stop || dv >= 0.0 {
                        break;
                    }
                    let next = (delta - v / dv).min(delta_max);
                    if next <= delta {
                        break;
                    }
                    delta = next;
                    at = None;
                    if delta >= delta_max {
                        break;
                    }
                }
                // (`steep`: φ above the stop where the Newton ended on the bound.)
                let ((qx, qy), steep) = match at {
                    Some(slopes) => (slopes, false),
                    None => {
                        let (x, y) = drops(&gains, delta);
                        let (slopes, v, _) = phi(x, y);
                        (slopes, v > stop)
                    }
                };
                let (wx, wy) = (qx * dy, qy * dx);
                if wx + wy <= 0.0 {
                    break;
                }
                let fx_new = wx / (wx + wy);
                if dropped {
                    // The move without the dropped axis: kept if no drop to it is left.
                    if fx_new == fx {
                        break;
                    }
                    allow_drop = false;
                    continue 'split;
                }
                // Stopped at the level of a receiver while still over-steep (the Newton ended
                // on the bound, not at the root): the split without that receiver's axis, if
                // the other axis has a receiver. (A restart after a rejected drop repeats the
                // rounds before it; 0.7–1.6 % of the topples on the standard step's surfaces.)
                if allow_drop && steep && delta >= delta_max {
                    let without = match bound {
                        0 | 1 if fx > 0.0 && drop_y > 0.0 => Some(0.0),
                        2 | 3 if fx < 1.0 && drop_x > 0.0 => Some(1.0),
                        _ => None,
                    };
                    if let Some(f) = without {
                        (fx, dropped) = (f, true);
                        continue;
                    }
                }
                // An axis whose drop the move removes gets nothing; re-solve without it, since
                // "never raise a receiver above the cell" bound δ by that (tiny) drop.
                let axis_dropped = (fx_new == 1.0 && fx < 1.0) || (fx_new == 0.0 && fx > 0.0);
                if ((fx_new - fx).abs() <= 1e-9 && !axis_dropped) || round + 1 >= SPLIT_ROUNDS {
                    break;
                }
                fx = fx_new;
            }
            break;
        }
        let fy = 1.0 - fx;
        if delta <= 0.0 {
            return None;
        }
        // All the sand if the move takes it all (the giver then settles on the ground).
        let moved = delta.min(sand);
        let to_x = if fy == 0.0 { moved } else { fx * moved };
        let to_y = moved - to_x;
        let mut flows = [0.0; 4];
        for (s0, r1, r2, amount) in [(0, x1, x2, to_x), (2, y1, y2, to_y)] {
            if amount <= 0.0 {
                continue;
            }
            // The slot of a receiver: s0 if it is the first neighbour of the axis, else s0 + 1.
            let slot = |r: usize| if nb[s0] == Some(r) { s0 } else { s0 + 1 };
            if let Some(r1) = r1 {
                match r2 {
                    Some(r2) => {
                        let half = 0.5 * amount;
                        flows[slot(r1)] = half;
                        flows[slot(r2)] = amount - half;
                    }
                    None => flows[slot(r1)] = amount,
                }
            }
        }
        Some(flows)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::BoundaryKind::{Open, Periodic};

    #[test]
    fn defaults_are_the_design_values() {
        let p = AvalancheParams::default();
        assert_eq!((p.repose_angle_deg, p.relaxed_angle_deg), (34.0, 34.0));
        assert!(p.validate().is_ok());
        let grid = Grid::profile(4, 1.0, Open).unwrap();
        let b = Bouchaud::new(&grid, p).unwrap();
        assert!((b.tan_repose() - 0.674_508_516_842_427).abs() < 1e-14);
    }

    #[test]
    fn neighbours_wrap_on_periodic_axes_and_stop_at_open_ones() {
        let g = Grid::new(3, 2, 1.0, 1.0, Periodic, Open).unwrap();
        let b = Bouchaud::new(&g, AvalancheParams::default()).unwrap();
        // Cell (0, 0): W wraps to (0, 2); S is an open-edge ghost; N is (1, 0).
        assert_eq!(b.neighbours(0), [Some(2), Some(1), None, Some(3)]);
        // Cell (1, 2): E wraps to (1, 0); N is a ghost.
        assert_eq!(b.neighbours(5), [Some(4), Some(3), Some(2), None]);
        // A periodic axis of one cell has no neighbour but the cell itself.
        let g = Grid::profile(1, 1.0, Periodic).unwrap();
        let b = Bouchaud::new(&g, AvalancheParams::default()).unwrap();
        assert_eq!(b.neighbours(0), [None; 4]);
    }

    /// The final largest slope, taken from the blocks around the changed cells and the
    /// detection sweep's record of the others, is the number a sweep over the whole grid gives:
    /// bit-equal to the largest `slope` over the sand cells, on oblique slip faces (periodic and
    /// open axes, blocks across row ends: nx = 37) given a thin layer at their brinks, and on a
    /// surface already stable (nothing moves, the detection sweep's number).
    #[test]
    fn the_final_largest_slope_is_that_of_a_full_sweep() {
        let t = AvalancheParams::default()
            .repose_angle_deg
            .to_radians()
            .tan();
        for (bx, by) in [(Periodic, Periodic), (Open, Open), (Open, Periodic)] {
            let grid = Grid::new(37, 9, 1.0, 1.5, bx, by).unwrap();
            let (nx, ny) = (grid.nx(), grid.ny());
            let mut b = Bouchaud::new(&grid, AvalancheParams::default()).unwrap();
            let g = vec![0.0; nx * ny];
            // A stoss slope up to a brink that sways with y, a 34° face below it, a layer on top.
            let mut h: Vec<f64> = (0..nx * ny)
                .map(|k| {
                    let (j, i) = ((k / nx) as f64, (k % nx) as f64);
                    let brink = 20.0 + 3.0 * (0.7 * j).sin();
                    let z = if i <= brink {
                        0.15 * i
                    } else {
                        0.15 * brink - t * (i - brink)
                    };
                    let layer = if i <= brink && i > brink - 3.0 {
                        0.05
                    } else {
                        0.0
                    };
                    0.5 + z.max(0.0) + layer
                })
                .collect();
            let full = |b: &Bouchaud, h: &[f64]| {
                (0..h.len())
                    .filter(|&k| h[k] > g[k])
                    .fold(0.0f64, |m, k| m.max(b.slope(h, k)))
            };
            let info = b.relax_slices(&mut h, &g).unwrap();
            assert!(info.topples > 0, "{bx:?} {by:?}");
            assert_eq!(info.max_slope.to_bits(), full(&b, &h).to_bits());
            let again = b.relax_slices(&mut h, &g).unwrap();
            assert_eq!(again.topples, 0);
            assert_eq!(again.max_slope.to_bits(), full(&b, &h).to_bits());
        }
    }

    /// The detection sweep gives, bit for bit, what the per-cell slope gives: the largest
    /// slope over the sand cells, the largest of each block, and the list of the sand cells
    /// steeper than the threshold, in layout order — on grids whose spacings take the exact
    /// reciprocals and on others, on every kind of axis, with bare cells, and at thresholds
    /// equal to a cell's slope and one unit in the last place below it (the sweep compares
    /// squares and takes roots only near the threshold).
    #[test]
    fn the_sweep_gives_the_slopes_of_the_cells() {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut random = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let t = AvalancheParams::default()
            .repose_angle_deg
            .to_radians()
            .tan();
        let spacings = [(1.0, 1.0), (2.0, 2.0), (1.0, 1.5), (0.7, 0.3)];
        let axes = [(Periodic, Periodic), (Open, Open), (Periodic, Open)];
        for (nx, ny) in [(150usize, 7usize), (2, 5), (70, 1)] {
            for (dx, dy) in spacings {
                for (bx, by) in axes {
                    let grid = Grid::new(nx, ny, dx, dy, bx, by).unwrap();
                    let mut b = Bouchaud::new(&grid, AvalancheParams::default()).unwrap();
                    let n = nx * ny;
                    // A face near the angle with noise; about one cell in eight bare.
                    let h: Vec<f64> = (0..n)
                        .map(|k| {
                            let (j, i) = ((k / nx) as f64, (k % nx) as f64);
                            20.0 - t * dx * i * (0.9 + 0.2 * random())
                                + 0.1 * dy * j
                                + 0.05 * random()
                        })
                        .collect();
                    let g: Vec<f64> = h
                        .iter()
                        .map(|&v| if random() < 0.125 { v } else { v - 5.0 })
                        .collect();
                    let sand: Vec<usize> = (0..n).filter(|&k| h[k] > g[k]).collect();
                    let slopes: Vec<f64> = (0..n).map(|k| b.slope(&h, k)).collect();
                    // A sand cell with a positive slope (a threshold one unit in the last
                    // place below it is then a positive number too).
                    let steep_enough: Vec<usize> =
                        sand.iter().copied().filter(|&k| slopes[k] > 0.0).collect();
                    let pick = steep_enough[steep_enough.len() / 2];
                    let at = slopes[pick];
                    let below = f64::from_bits(at.to_bits() - 1);
                    for threshold in [t, at, below] {
                        let largest = b.sweep(&h, &g, threshold, true);
                        let expected = sand.iter().fold(0.0f64, |m, &k| m.max(slopes[k]));
                        assert_eq!(largest.to_bits(), expected.to_bits());
                        let steep: Vec<usize> = sand
                            .iter()
                            .copied()
                            .filter(|&k| slopes[k] > threshold)
                            .collect();
                        assert_eq!(b.next, steep, "{nx}x{ny} {dx} {dy} {bx:?} {by:?}");
                        if threshold == at {
                            assert!(!steep.contains(&pick));
                        }
                        if threshold == below {
                            assert!(steep.contains(&pick));
                        }
                        for (blk, &m) in b.block_max.iter().enumerate() {
                            let cells = blk * BLOCK..((blk + 1) * BLOCK).min(n);
                            let want = cells
                                .filter(|&k| h[k] > g[k])
                                .fold(0.0f64, |m, k| m.max(slopes[k]));
                            assert_eq!(m.to_bits(), want.to_bits(), "block {blk}");
                        }
                        for &k in &b.next {
                            b.listed[k] = false;
                        }
                        b.next.clear();
                    }
                }
            }
        }
    }

    /// Dividing by a power of two is multiplying by its reciprocal, bit for bit (both are the
    /// correctly rounded x·2⁻ᵏ, also where the result is subnormal), and only powers of two
    /// take that path.
    #[test]
    fn exact_reciprocals_give_the_bits_of_the_division() {
        for d in [1.0, 2.0, 0.5, 4.0, 0.25, 1024.0] {
            let p = Divisor::new(d);
            assert!(p.exact(), "{d}");
            let mut x = 0.123_456_789_f64;
            for _ in 0..10_000 {
                // A spread of magnitudes and signs, down to subnormal quotients.
                x = (x * 1.618_033_988_749_895 + 0.1).fract();
                for v in [x, -x * 1e300, x * 1e-305, 1.0 / (x + 1e-3), 5e-324] {
                    assert_eq!(p.of::<true>(v).to_bits(), (v / d).to_bits(), "{v} / {d}");
                }
            }
        }
        for d in [1.5, 0.1, 3.0, 0.3, f64::MIN_POSITIVE / 4.0, f64::MAX] {
            assert!(!Divisor::new(d).exact(), "{d}");
        }
    }

    /// `room` is the rise that brings a cell at the angle exactly to `tan θr`: checked against
    /// a bisection on the slope measure itself, for cells whose drops make x alone, y alone
    /// or both axes active at the root, and 0 / ∞ outside the band of the tolerance.
    #[test]
    fn room_is_the_rise_to_the_relaxed_angle() {
        let grid = Grid::new(3, 3, 1.0, 2.0, Open, Open).unwrap();
        let b = Bouchaud::new(&grid, AvalancheParams::default()).unwrap();
        let t = b.tan_relaxed;
        let tol = b.params.tolerance;
        let bisect = |h: &[f64]| {
            let (mut lo, mut hi) = (0.0, 10.0);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                let mut g = h.to_vec();
                g[4] += mid;
                if b.slope(&g, 4) > t {
                    hi = mid
                } else {
                    lo = mid
                }
            }
            0.5 * (lo + hi)
        };
        // Centre cell 4 at height c; its W neighbour (3) and S neighbour (1) set the drops.
        let cases = [
            // x only (S above the cell), y only (dy = 2; W level with the cell), and both.
            (t - 0.5 * tol, -5.0),
            (0.0, 2.0 * t - 0.3 * tol),
            (0.6, 2.0 * ((t * t - 0.36).sqrt() - 0.3 * tol)),
        ];
        for (drop_x, drop_y) in cases {
            let mut h = vec![1.0 + 100.0; 9];
            h[4] = 1.0;
            h[3] = 1.0 - drop_x;
            h[1] = 1.0 - drop_y;
            let s0 = b.slope(&h, 4);
            assert!(
                s0 < t && s0 >= t - tol,
                "case ({drop_x}, {drop_y}) not in the band"
            );
            let r = b.room(&h, 4);
            assert!(r > 0.0);
            let expect = bisect(&h);
            assert!(
                (r - expect).abs() < 1e-12,
                "room {r} vs bisection {expect} ({drop_x}, {drop_y})"
            );
        }
        // Already steeper than the angle: no room. Well below it: unbounded.
        let mut h = vec![5.0; 9];
        h[3] = 5.0 - 2.0 * t;
        assert_eq!(b.room(&h, 4), 0.0);
        h[3] = 5.0 - 0.5 * t;
        assert_eq!(b.room(&h, 4), f64::INFINITY);
    }
}
