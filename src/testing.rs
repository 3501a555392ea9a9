//! Property-test support for users' own components and boundary conditions (feature
//! `proptest`): strategies for random grids, surfaces and face-flux fields, and assertions that
//! a [`Model`] or a whole [`Stepper`] keeps the sand ledger exact.
//!
//! ```
//! use dunefield::surface::{Exner, RHO_SAND};
//! use dunefield::testing::{assert_ledger_exact, grids, surface_with_fluxes};
//! use proptest::prelude::*;
//!
//! proptest!(|(state in grids().prop_flat_map(surface_with_fluxes))| {
//!     let mut state = state;
//!     let mut exner = Exner::new(state.grid(), RHO_SAND).unwrap();
//!     assert_ledger_exact(&mut exner, &mut state, 3600.0)?;
//! });
//! ```

use ndarray::Array2;
/// The property-testing crate these strategies are written for, so that a user's property
/// tests use the same version.
pub use proptest;

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

use crate::model::{Model, StepInfo};
use crate::state::{BoundaryKind, Grid, State};
use crate::stepper::Stepper;
use crate::surface::RHO_SAND;

/// Relative tolerance of the ledger assertions: `|ΔV − (V_in − V_out)| ≤ 1e-12 · V`, with `V`
/// the volume scale of [`ledger_error`].
pub const LEDGER_TOLERANCE: f64 = 1e-12;

/// Either boundary kind.
pub fn boundary_kinds() -> impl Strategy<Value = BoundaryKind> {
    prop_oneof![Just(BoundaryKind::Periodic), Just(BoundaryKind::Open)]
}

/// Small grids (1–24 × 1–8 cells, spacings 0.5–4 m) with every combination of boundary kinds.
pub fn grids() -> impl Strategy<Value = Grid> {
    (
        1usize..=24,
        1usize..=8,
        0.5f64..4.0,
        0.5f64..4.0,
        boundary_kinds(),
        boundary_kinds(),
    )
        .prop_map(|(nx, ny, dx, dy, bx, by)| {
            Grid::new(nx, ny, dx, dy, bx, by).expect("the strategy only makes valid grids")
        })
}

/// A random surface on `grid`: ground between −1 and 1 m, sand 0–3 m thick (about one cell in
/// five bare).
pub fn surfaces(grid: Grid) -> impl Strategy<Value = State> {
    let n = grid.cells();
    (
        proptest::collection::vec(-1.0f64..1.0, n),
        proptest::collection::vec(prop_oneof![1 => Just(0.0), 4 => 0.0f64..3.0], n),
    )
        .prop_map(move |(ground, sand)| {
            let ground = Array2::from_shape_vec(grid.shape(), ground).expect("n = nx ny values");
            let sand = Array2::from_shape_vec(grid.shape(), sand).expect("n = nx ny values");
            let h = &ground + &sand;
            State::from_arrays(&grid, h, ground).expect("sand ≥ 0 by construction")
        })
}

/// Random face fluxes `(qx, qy)` on `grid`, of either sign, up to 0.1 kg m⁻¹ s⁻¹, with the two
/// copies of each periodic face equal.
pub fn face_fluxes(grid: Grid) -> impl Strategy<Value = (Array2<f64>, Array2<f64>)> {
    let (ny, nx) = grid.shape();
    let flux = || prop_oneof![1 => Just(0.0), 4 => -0.1f64..0.1];
    (
        proptest::collection::vec(flux(), ny * (nx + 1)),
        proptest::collection::vec(flux(), (ny + 1) * nx),
    )
        .prop_map(move |(qx, qy)| {
            let mut qx = Array2::from_shape_vec((ny, nx + 1), qx).expect("sized to the faces");
            let mut qy = Array2::from_shape_vec((ny + 1, nx), qy).expect("sized to the faces");
            if grid.x_boundary().is_periodic() {
                for j in 0..ny {
                    qx[[j, nx]] = qx[[j, 0]];
                }
            }
            if grid.y_boundary().is_periodic() {
                for i in 0..nx {
                    qy[[ny, i]] = qy[[0, i]];
                }
            }
            (qx, qy)
        })
}

/// A random surface on `grid` with random face fluxes already in `qx`, `qy`.
pub fn surface_with_fluxes(grid: Grid) -> impl Strategy<Value = State> {
    (surfaces(grid), face_fluxes(grid)).prop_map(|(mut state, (qx, qy))| {
        state.qx = qx;
        state.qy = qy;
        state
    })
}

/// Volume (m³, at bulk density [`RHO_SAND`]) that the face fluxes now in `state` carry through
/// all faces, interior ones included, in `dt`: the scale of the round-off that a flux-form
/// update makes, even where no sand crosses an open edge and the sand volume is zero.
pub fn volume_through_faces(state: &State, dt: f64) -> f64 {
    let g = state.grid();
    let mass = g.dy() * state.qx.iter().map(|q| q.abs()).sum::<f64>()
        + g.dx() * state.qy.iter().map(|q| q.abs()).sum::<f64>();
    mass * dt / RHO_SAND
}

/// `|ΔV − (V_in − V_out)|` relative to the largest of the volumes before and after, the volume
/// through the open edges and the volume through all faces ([`volume_through_faces`] of the
/// state after the step, i.e. of the fluxes last applied), for a step of `dt` that took the
/// sand volume from `before` to `state.sand_volume()`.
pub fn ledger_error(before: f64, state: &State, dt: f64, info: &StepInfo) -> f64 {
    let after = state.sand_volume();
    let scale = before
        .abs()
        .max(after.abs())
        .max(info.ledger.volume_in + info.ledger.volume_out)
        .max(volume_through_faces(state, dt))
        .max(f64::MIN_POSITIVE);
    ((after - before) - info.ledger.net()).abs() / scale
}

fn check(
    before: f64,
    state: &State,
    dt: f64,
    info: &StepInfo,
    what: &str,
) -> Result<(), TestCaseError> {
    let err = ledger_error(before, state, dt, info);
    if err <= LEDGER_TOLERANCE {
        Ok(())
    } else {
        Err(TestCaseError::fail(format!(
            "{what}: sand volume changed by {} m³ but the ledger says {} m³ (relative error {err:e})",
            state.sand_volume() - before,
            info.ledger.net()
        )))
    }
}

/// Steps `model` once and fails the property test unless the sand volume changed by exactly the
/// ledger (to [`LEDGER_TOLERANCE`]) and `h` stayed above the ground and finite.
///
/// # Errors
/// A [`TestCaseError`] describing the violation, or the model's own error.
pub fn assert_ledger_exact(
    model: &mut dyn Model,
    state: &mut State,
    dt: f64,
) -> Result<StepInfo, TestCaseError> {
    let before = state.sand_volume();
    let info = model
        .step(state, dt)
        .map_err(|e| TestCaseError::fail(format!("{}: {e}", model.name())))?;
    check(before, state, dt, &info, model.name())?;
    state
        .validate()
        .map_err(|e| TestCaseError::fail(format!("{}: {e}", model.name())))?;
    Ok(info)
}

/// As [`assert_ledger_exact`] for one step of a whole (initialised) [`Stepper`], including its
/// boundary plug-ins.
///
/// # Errors
/// A [`TestCaseError`] describing the violation, or the stepper's own error.
pub fn assert_stepper_ledger_exact(
    stepper: &mut Stepper,
    state: &mut State,
    dt: f64,
) -> Result<StepInfo, TestCaseError> {
    let before = state.sand_volume();
    let info = stepper
        .step(state, dt)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    check(before, state, dt, &info, "stepper")?;
    state
        .validate()
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    Ok(info)
}

/// A random surface on `grid` (as [`surfaces`]) with a random wind over it: `tau_x` in
/// `[0, 1]` Pa (never reversed, as the shear component guarantees), `tau_y` in `[−0.3, 0.3]`
/// Pa, about one cell in eight inside a separation bubble, and a random inlet flux up to
/// 0.1 kg m⁻¹ s⁻¹ per row.
pub fn surface_with_wind(grid: Grid) -> impl Strategy<Value = State> {
    let n = grid.cells();
    (
        surfaces(grid),
        proptest::collection::vec(prop_oneof![1 => Just(0.0), 6 => 0.0f64..1.0], n),
        proptest::collection::vec(-0.3f64..0.3, n),
        proptest::collection::vec(proptest::bool::weighted(0.125), n),
        proptest::collection::vec(0.0f64..0.1, grid.ny()),
    )
        .prop_map(move |(mut state, tx, ty, bubble, inflow)| {
            state.tau_x = Array2::from_shape_vec(grid.shape(), tx).expect("n = nx ny values");
            state.tau_y = Array2::from_shape_vec(grid.shape(), ty).expect("n = nx ny values");
            state.bubble = Array2::from_shape_vec(grid.shape(), bubble).expect("n = nx ny values");
            state.inflow = ndarray::Array1::from(inflow);
            state
        })
}

/// One idealised dune of a [`dune_field`]: a smooth windward side rising over `height /
/// windward_slope` metres to a sharp brink at the crest, and a plane slip face at
/// `lee_angle_deg` down to the bed. In 2-D its crest line is straight (transverse), displaced
/// downwind by `sway · sin(2π y / Ly)`.
///
/// The windward side, with `u ∈ [0, 1]` from its foot to the crest and `c = crest_slope_fraction`,
/// is `height · ((1 − c)(3u² − 2u³) + c u)`: its slope at the brink is `c · windward_slope`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dune {
    /// x of the crest (brink), m.
    pub crest_x: f64,
    /// Height above the bed, m.
    pub height: f64,
    /// Mean windward slope `height / windward length` (dimensionless, > 0).
    pub windward_slope: f64,
    /// Windward slope at the brink as a fraction of the mean, in `[0, 1]`.
    pub crest_slope_fraction: f64,
    /// Angle of the slip face, degrees, in (0, 90).
    pub lee_angle_deg: f64,
    /// Amplitude of the crest line's lateral sinuosity, m (0 for a straight crest).
    pub sway: f64,
}

impl Dune {
    /// Height of the dune above the bed at a distance `xi` (m) downwind of its crest.
    pub fn profile(&self, xi: f64) -> f64 {
        let lw = self.height / self.windward_slope;
        let lee = self.lee_angle_deg.to_radians().tan();
        if (-lw..=0.0).contains(&xi) {
            let u = (xi + lw) / lw;
            let c = self.crest_slope_fraction;
            self.height * ((1.0 - c) * (3.0 * u * u - 2.0 * u * u * u) + c * u)
        } else if xi > 0.0 {
            (self.height - xi * lee).max(0.0)
        } else {
            0.0
        }
    }

    /// Length of the dune along x (windward side plus slip face), m.
    pub fn length(&self) -> f64 {
        self.height / self.windward_slope + self.height / self.lee_angle_deg.to_radians().tan()
    }
}

/// A dune field: a flat sand bed `depth` metres thick over flat ground at 0, with the `dunes`
/// on it (where dunes overlap the surface is the highest of them). Distances wrap across a
/// periodic x, so a dune may cross the boundary; a dune should be shorter than the domain.
///
/// # Errors
/// As [`State::from_arrays`] (never for valid dunes and `depth ≥ 0`).
pub fn dune_field(grid: &Grid, depth: f64, dunes: &[Dune]) -> Result<State, crate::Error> {
    let lx = grid.length_x();
    let ly = grid.length_y();
    let h = Array2::from_shape_fn(grid.shape(), |(j, i)| {
        let (x, y) = (grid.x(i), grid.y(j));
        let top = dunes
            .iter()
            .map(|d| {
                let crest = d.crest_x + d.sway * (2.0 * std::f64::consts::PI * y / ly).sin();
                let lw = d.height / d.windward_slope;
                let xi = if grid.x_boundary().is_periodic() {
                    (x - crest + lw).rem_euclid(lx) - lw
                } else {
                    x - crest
                };
                d.profile(xi)
            })
            .fold(0.0, f64::max);
        depth + top
    });
    State::from_arrays(grid, h, Array2::zeros(grid.shape()))
}

/// Random dune fields on `grid` ([`dune_field`] on a 1 m bed): one to four dunes 0.3–6 m high
/// (each shorter than the domain), mean windward slopes 0.04–0.18, brink slopes 0–1 of the
/// mean, slip faces at 20–34°, crest sinuosity up to 3 m in 2-D.
pub fn dune_fields(grid: Grid) -> impl Strategy<Value = State> {
    let dune = (
        0.0f64..1.0,
        0.05f64..1.0,
        0.04f64..0.18,
        0.0f64..1.0,
        20.0f64..34.0,
        0.0f64..3.0,
    );
    proptest::collection::vec(dune, 1..=4).prop_map(move |raw| {
        let lx = grid.length_x();
        let dunes: Vec<Dune> = raw
            .into_iter()
            .map(|(at, size, ws, c, lee, sway)| {
                let span = 1.0 / ws + 1.0 / lee.to_radians().tan();
                let height = (6.0 * size).min(0.8 * lx / span).max(1e-3);
                Dune {
                    crest_x: at * lx,
                    height,
                    windward_slope: ws,
                    crest_slope_fraction: c,
                    lee_angle_deg: lee,
                    sway: if grid.ny() > 1 { sway } else { 0.0 },
                }
            })
            .collect();
        dune_field(&grid, 1.0, &dunes).expect("dunes lie above the ground")
    })
}

/// A developed transverse-dune field for benchmarks and tests, the same on every machine: on
/// an `nx × ny` grid of `dx` metres (periodic in x and y), one dune every 128 cells, 3–7 m high,
/// mean windward slope 0.1, brink slope 0.3 of it, 34° slip faces, on a 2 m sand bed, with
/// crests swaying 3 m in 2-D.
///
/// The slip faces are at 34° along x; where the crests sway the lateral drop adds to that, so
/// in 2-D the faces stand slightly above the angle of repose by the measure of
/// [`crate::avalanche`] (measured: `|∇h|` ≈ 0.684 against tan 34° = 0.675 on a face of the
/// 512 × 64 field) and a first relaxation moves sand on every face. Relax it once for a surface
/// at the angle.
///
/// # Errors
/// As [`Grid::new`].
pub fn developed_field(nx: usize, ny: usize, dx: f64) -> Result<State, crate::Error> {
    let grid = Grid::new(
        nx,
        ny,
        dx,
        dx,
        BoundaryKind::Periodic,
        BoundaryKind::Periodic,
    )?;
    let dunes: Vec<Dune> = (0..(nx / 128).max(1))
        .map(|k| Dune {
            crest_x: (128.0 * k as f64 + 90.0) * dx,
            height: 3.0 + 4.0 * ((k * 7919) % 11) as f64 / 10.0,
            windward_slope: 0.1,
            crest_slope_fraction: 0.3,
            lee_angle_deg: 34.0,
            sway: if ny > 1 { 3.0 } else { 0.0 },
        })
        .collect();
    dune_field(&grid, 2.0, &dunes)
}

/// The dunes of a periodic profile `h` (cells `dx` metres wide) at the scale of the dunes: the
/// local maxima of its running mean over `window` metres (an odd number of cells, at least 1)
/// that stand at least `relief` metres above that mean's lowest point, in ascending order.
/// Superimposed bedforms shorter than the window make no crests of their own (a dune much
/// longer than the window may still give two) — places at which to compare two runs dune by
/// dune (`tests/mature_field.rs`, `examples/mature_accuracy.rs`).
///
/// ```
/// use dunefield::testing::dune_crests;
///
/// // Two 4 m hills on a 2 m bed, 200 cells apart on a ring of 400 (so each is symmetric about
/// // its centre), under ripples of exactly five periods per 41 cells, which a 41-cell mean
/// // removes: the crests are the hills' centres.
/// let h: Vec<f64> = (0..400)
///     .map(|i| {
///         let x = i as f64;
///         let hill = |c: f64| 4.0 * (-((x - c) / 20.0).powi(2) / 2.0).exp();
///         let ripple = 0.3 * (std::f64::consts::TAU * 5.0 * x / 41.0).sin();
///         2.0 + hill(100.0) + hill(300.0) + ripple
///     })
///     .collect();
/// assert_eq!(dune_crests(&h, 1.0, 41.0, 2.0), vec![100, 300]);
/// // Without the mean (a window of one cell) every ripple on the hills is a crest.
/// assert!(dune_crests(&h, 1.0, 1.0, 2.0).len() > 2);
/// ```
pub fn dune_crests(h: &[f64], dx: f64, window: f64, relief: f64) -> Vec<usize> {
    let n = h.len();
    if n == 0 {
        return Vec::new();
    }
    // Odd, and at most the largest odd number ≤ n.
    let w = (((window / dx).round().max(1.0) as usize) | 1).min(n - 1 + n % 2);
    let mean: Vec<f64> = (0..n)
        .map(|i| (0..w).map(|j| h[(i + n + j - w / 2) % n]).sum::<f64>() / w as f64)
        .collect();
    let low = mean.iter().copied().fold(f64::INFINITY, f64::min);
    (0..n)
        .filter(|&i| {
            let (l, c, r) = (mean[(i + n - 1) % n], mean[i], mean[(i + 1) % n]);
            c > l && c >= r && c > low + relief
        })
        .collect()
}

/// A global allocator that counts allocations (and reallocations), for tests that a hot path
/// allocates nothing. Install it in a test binary of its own and read [`allocations`]:
///
/// ```ignore
/// #[global_allocator]
/// static GLOBAL: dunefield::testing::CountingAllocator = dunefield::testing::CountingAllocator;
/// ```
///
/// The count is per thread: the test harness's own thread (which records and prints the
/// running tests concurrently with the test) does not disturb it. Keep one test per such
/// binary all the same.
pub struct CountingAllocator;

std::thread_local! {
    // Const-initialised and without a destructor: reading it never allocates.
    static ALLOCATIONS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

fn count_one() {
    // `try_with`: during thread teardown the slot may be gone; those allocations are not
    // the test's.
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

// SAFETY: every call is forwarded unchanged to the system allocator; only a counter is added.
unsafe impl std::alloc::GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        count_one();
        // SAFETY: the caller's contract for `alloc` is passed on as it is.
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        // SAFETY: `ptr` came from `System` through this allocator.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new_size: usize) -> *mut u8 {
        count_one();
        // SAFETY: `ptr` came from `System` through this allocator.
        unsafe { std::alloc::System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations counted by [`CountingAllocator`] so far on the calling thread.
pub fn allocations() -> usize {
    ALLOCATIONS.with(|n| n.get())
}

/// The threads on which an allocation test runs the code it counts with [`CountingAllocator`]
/// (whose count is per thread), so that the count covers every thread that runs the code.
///
/// Without the `rayon` feature the code runs on the calling thread and the count is the
/// calling thread's ([`allocations`]). With it, the code runs inside a rayon thread pool of
/// `threads` threads of its own ([`rayon::ThreadPool::install`]) and the count is the sum over
/// the pool's threads: one thread runs dunefield's serial code, more run its parallel loops
/// (see `docs/performance.md`). The thread that calls [`CountedThreads::run`] only hands the
/// work over (which may allocate inside rayon) and is not counted.
///
/// ```
/// use dunefield::testing::CountedThreads;
/// let threads = CountedThreads::new(2);
/// // (In a test binary with `CountingAllocator` installed as the global allocator.)
/// let before = threads.allocations();
/// let sum = threads.run(|| (0..10).sum::<i32>());
/// assert_eq!(sum, 45);
/// assert_eq!(threads.allocations(), before);
/// ```
pub struct CountedThreads {
    #[cfg(feature = "rayon")]
    pool: rayon::ThreadPool,
}

impl std::fmt::Debug for CountedThreads {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CountedThreads")
            .field("threads", &self.threads())
            .finish()
    }
}

impl CountedThreads {
    /// `threads` threads (with the `rayon` feature; without it, the calling thread whatever
    /// `threads`).
    ///
    /// # Panics
    /// With the `rayon` feature, if the pool cannot be built (`threads` = 0 means rayon's
    /// default number).
    pub fn new(threads: usize) -> Self {
        #[cfg(feature = "rayon")]
        {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a rayon thread pool for the allocation test");
            CountedThreads { pool }
        }
        #[cfg(not(feature = "rayon"))]
        {
            let _ = threads;
            CountedThreads {}
        }
    }

    /// The thread counts an allocation test should cover: one thread (the serial code), and
    /// with the `rayon` feature also two (the parallel loops).
    pub fn each() -> Vec<CountedThreads> {
        let counts: &[usize] = if cfg!(feature = "rayon") {
            &[1, 2]
        } else {
            &[1]
        };
        counts.iter().map(|&n| CountedThreads::new(n)).collect()
    }

    /// Number of threads that run the code.
    pub fn threads(&self) -> usize {
        #[cfg(feature = "rayon")]
        {
            self.pool.current_num_threads()
        }
        #[cfg(not(feature = "rayon"))]
        {
            1
        }
    }

    /// Runs `f` on these threads (inside the pool with the `rayon` feature).
    pub fn run<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        #[cfg(feature = "rayon")]
        {
            self.pool.install(f)
        }
        #[cfg(not(feature = "rayon"))]
        {
            f()
        }
    }

    /// Allocations counted by [`CountingAllocator`] so far on these threads (summed over the
    /// pool's threads with the `rayon` feature).
    pub fn allocations(&self) -> usize {
        #[cfg(feature = "rayon")]
        {
            self.pool.broadcast(|_| allocations()).iter().sum()
        }
        #[cfg(not(feature = "rayon"))]
        {
            allocations()
        }
    }
}
