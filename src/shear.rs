//! Wind shear stress over the surface and its separation bubble — [`WengFourier`].
//!
//! The first-order Weng et al. (1991) / Kroy, Sauermann & Herrmann (2002) perturbation of the
//! shear stress, computed in Fourier space on the separation envelope `h_sep`:
//!
//! ```text
//! τ̂x'(k) = ĥ(k) · kx²/|k| · 2/U(l)² · [1 + (2 ln(L|kx|) + 4γE + 1 + i sign(kx) π) / ln(l/z0)]
//! τ̂y'(k) = ĥ(k) · kx ky/|k| · 2/U(l)²
//! τx = τ0 (1 + τx'),  τy = τ0 τy',  τ0 = ρair u*²
//! ```
//!
//! with `h(x, y) = Σ ĥ(k) e^{+i(kx x + ky y)}` (so the `+ i sign(kx) π` term puts the stress
//! maximum *upwind* of a crest), `k` the angular wavenumber (rad m⁻¹), γE = 0.5772156649, the
//! shear roughness `z0` (0.0025 m), the characteristic length `L` (10 m) and the layer heights
//!
//! ```text
//! l · ln(l/z0) = 2 κ² L              (inner layer)
//! hm · sqrt(ln(hm/z0)) = L           (middle layer)
//! U(l) = ln(l/z0) / ln(hm/z0)
//! ```
//!
//! solved to machine precision by [`layer_heights`]. The transfer function is [`Kernel`] (and
//! the one-shot [`kernel()`]). `L` is fixed unless [`ShearParams::l_from_mode`] takes it from the
//! surface's strongest mode at each evaluation. The rules the kernel adds to the formula are:
//!
//! * `kx = 0` (including `k = 0`) contributes nothing: raising the bed, or a ridge parallel to
//!   the wind, leaves `τ = τ0`.
//! * **Long waves**: the in-phase factor `1 + (2 ln(L|kx|) + 4γE + 1)/ln(l/z0)` turns negative
//!   for wavelengths above λc ≈ 5.0 km (an artefact of the fixed `L`); it is held at zero there,
//!   leaving only the quadrature part (see [`Kernel`]).
//! * **Nyquist modes** of an even transform length are the equal sum of `e^{+ikN x}` and
//!   `e^{−ikN x}`, so their transfer function is the average over both signs: the odd parts (the
//!   quadrature term of `τx`, all of `τy`) vanish there, as for any odd derivative.
//!
//! After the inverse transform: inside the separation bubble both components are zero, and
//! where `1 + τx'` would be negative (deep lee of a large hill) both are set to zero rather than
//! reversing the wind. `τ'` does not depend on u*, so u* may change every step at no cost.
//!
//! **Wind direction.** For a wind towards θ from +x ([`WengFourier::shear_towards`], or the
//! state's wind in a chain) the formula holds in the wind's frame: `kx` becomes the
//! wavenumber along the wind `k∥ = k·ŵ`, `ky` the one across it `k⊥ = k·ŵ⊥`
//! (`ŵ = (cos θ, sin θ)`, `ŵ⊥ = (−sin θ, cos θ)`), the perturbation along and across the wind
//! is turned back into x and y, and `τ = τ0 (ŵ + τ')`, zero where `τ·ŵ < 0`. A wind along +y
//! thus gives the transposed stress of a wind along +x over the transposed surface
//! (`tests/shear_direction.rs`). On open axes the continuation into the pad follows the
//! wind too (*Open axes under a turned wind* below). [`ShearParams::l_from_mode`] still takes
//! the mode along x.
//!
//! # Open axes: padding and continuation
//! The discrete transform is periodic. Along an **open** axis of `n` cells the transform length
//! is the smallest `N ≥ padding · n` (default `padding = 2`) of the form 2^a 3^b 5^c with
//! a ≥ 1, and the surface is continued smoothly into the `N − n` pad cells:
//!
//! 1. The domain mean of `h_sep` is subtracted (a constant has `kx = 0`: no effect).
//! 2. **x (wind) axis**: from each row the straight line through its first and last cell is
//!    removed. A ramp has no perturbation in the linear theory (its transform is confined to
//!    `kx = 0`; in 1-D the stress is the Hilbert transform of the slope, zero for a constant
//!    slope), so a uniformly tilted bed gives exactly τ0. In 2-D this neglects the lateral stress
//!    of an inlet-to-outlet ramp that varies across the wind, which is of order of the ramp's
//!    slope `Δh / (nx dx)`.
//! 3. Each end of the remaining profile `r` is continued with its value and its one-sided slope,
//!    each tapered to zero: `r_end W(t / T) + s·t W(t / T_s)`, where `t` is the distance past
//!    the end, `W(u) = 1 − 10u³ + 15u⁴ − 6u⁵` (`W(0) = 1`, `W' = W'' = 0` at both ends, 0 for
//!    `u ≥ 1`), the value's taper length `T` is one eighth of the domain length and the slope's
//!    `T_s` is [`SLOPE_TAPER_LENGTH`] (10 m; at least two cells, at most `T`). So beyond the
//!    edge lies flat land at the edge's level, joined C¹ (C² where the surface has no curvature
//!    there), and the continuation is zero over the middle of the pad (`2T` ≤ a quarter of the
//!    pad). The slope is not continued over `T`: a 34° slip face at an influx inlet would then
//!    stand at the foot of a phantom hill `0.27 tan 34° T` high (≈ 90 m on a 4 km profile),
//!    which shelters the inlet and lets it pile up (`tests/shear_open.rs` compares the stress
//!    with that of the profile preceded, or followed, by a real plateau). The continued surface does not depend on the
//!    padding length, so neither does the stress, beyond the images of the domain one period
//!    away: measured on a 400 m profile with a 4 m hill straddling the outlet, changing the
//!    padding from 2× to 3×, 4× or 8× changes τ by ≈ 1e-4 τ0 (1e-5 τ0 on a 4 km profile). A
//!    longer taper makes a taller continuation of a steep edge and a larger dependence (2e-3 τ0
//!    for `T` = half the domain).
//! 4. **y axis** (open, `ny ≥ 2`): beyond an open lateral edge the field continues as its
//!    lateral mean row `M(x)` (the mean over y of the x-continued field): each column's
//!    deviation from `M` is continued the same way as along x, with its edge value and slope
//!    tapered to zero over an eighth of the domain width (without removing a line, since a
//!    function of x alone does act on the wind), and `M` fills the rest of the pad. So a field
//!    that does not depend on y stays y-independent in the pad (transverse crests run on past
//!    the edges, as in a wide field: `τy = 0`, and every row sees the same `τx`), while the
//!    lateral structure at one edge fades out before it could reach the other. A profile
//!    (`ny = 1`) has no lateral structure and is never padded, whatever its y boundary kind.
//!
//! A periodic axis is transformed as it is, with no padding, at any length.
//!
//! # Open axes under a turned wind
//! Removing each row's inlet-to-outlet line (step 2) is neutral only for a wind along the x
//! axis (a function of y alone has `k·ŵ = 0` only then). For any other direction:
//!
//! * The domain's mean slope along each open axis is removed instead — `(h[nx − 1] − h[0]) /
//!   (nx − 1)` averaged over the rows, and the same along y over the columns — a plane, which
//!   acts on no wind, so a uniformly tilted bed gives exactly `τ0 ŵ`.
//! * Along an open x axis each row continues towards its own mean `N(y)`, with its edge
//!   value and slope tapered as in step 3: `N + (r_end − N) W(t/T) + s t W(t/T_s)`. This is the
//!   x-axis counterpart of the lateral mean row of step 4: a field that does not depend on x
//!   stays x-independent in the pad, so ridges along x run on past the inlet and outlet
//!   (`tests/shear_direction.rs`: equal to the periodic grid's stress to 1e-12 τ0).
//! * The y axis is continued as in step 4.
//!
//! A wind along −x keeps step 2 (the continuation is the same at both ends, so the stress is
//! the mirror image of the wind along +x). A pattern with no row or column mean (so a flat
//! continuation) in the middle of an open 96 m square gets, under winds at 30°, 120° and −45°,
//! the stress of the same pattern on a periodic grid four times as wide to within 5e-5 τ0.
//!
//! # Spectral filter
//! [`Filter::Exponential`] multiplies the transfer function by
//! `exp(−α((|kx| dx/π)^p + (|ky| dy/π)^p))`, damping grid-scale modes of the stress. Off by
//! default.
//!
//! # Numerics
//! realfft (real-to-complex along the contiguous x axis) and rustfft (along y, on a transposed
//! spectrum so each y transform is contiguous); plans, transfer functions (with the `1/N`
//! normalisation folded in), continuation weights and every buffer are made in
//! [`WengFourier::new`]; [`WengFourier::shear_into`] allocates nothing. The pad rows of an open
//! y axis are formed directly in spectral space, as the continuation is linear in the edge rows.
//! With the `rayon` feature the row transforms and the column transforms run on rayon's
//! current pool, in blocks with scratch of their own (made in `new`); the results are
//! bit-identical for any number of threads (crate docs, *Threads*).

mod kernel;
// The continuation of an open axis into the padding of its transform.
mod continuation;
// The transfer functions on the transform grid, for the wind's direction and `L`.
mod transfer;

use std::fmt;
use std::sync::Arc;

use ndarray::{ArrayRef2, ArrayViewMut2, Axis};
use num_complex::Complex64;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::{Fft, FftPlanner};

pub use kernel::{EULER_GAMMA, Filter, Kernel, LayerHeights, ShearParams, kernel, layer_heights};

use crate::error::{Error, non_negative};
use crate::memory;
use crate::model::{Field, Model, StepInfo};
use crate::parallel;
use crate::state::{Frame, Grid, State, Wind, check_shape};

pub use continuation::SLOPE_TAPER_LENGTH;
use continuation::{continue_row, continue_row_to_mean, plane_slopes};
use transfer::{fill_transfer, follow_mode};

/// The Fourier shear-stress model on one [`Grid`]: the seed's first-order
/// Weng/Kroy kernel applied to the separation envelope.
///
/// * **Equation**: see the [module docs](self): `τx = τ0 (1 + τx')`, `τy = τ0 τy'`,
///   `τ0 = ρair u*²`, `τ̂' = T(k) ĥ(k)` with the transfer function [`Kernel`].
/// * **Units**: heights in m, wavenumbers in rad m⁻¹, u* in m s⁻¹, stresses in Pa.
/// * **Boundaries**: a periodic axis is transformed as it is; an open axis is padded (≥ 2×,
///   a 2^a 3^b 5^c length) and the surface continued smoothly into the pad (module docs).
/// * **Limits**: a linear (small-slope) theory; zero stress in the bubble, and both components
///   zero where `1 + τx' < 0`. The seed kernel is the O(1/ln(l/z0)) expansion of the full Weng
///   kernel (≈ 10° of phase apart at λ = 20 m); wavelengths above ≈ 5 km keep only the
///   quadrature part.
/// * **Source**: Weng et al. (1991), Kroy, Sauermann & Herrmann (2002), as used by Schwämmle &
///   Herrmann, *Modelling transverse dunes*.
///
/// ```
/// use dunefield::shear::{ShearParams, WengFourier};
/// use dunefield::surface::{BoundaryKind, Grid};
/// use dunefield::State;
///
/// // A 2 m high Gaussian hill on a 256 m open profile.
/// let grid = Grid::profile(256, 1.0, BoundaryKind::Open)?;
/// let mut state = State::flat(&grid, 1.0)?.with_hill(128.0, 0.0, 2.0, 15.0)?;
/// let mut shear = WengFourier::new(&grid, ShearParams::default())?;
/// let u_star = 0.4;
/// shear.shear_into(&state.h_sep, &state.bubble, u_star, &mut state.tau_x, &mut state.tau_y)?;
///
/// // The wind speeds up over the hill; the maximum lies upwind of the crest (i = 127).
/// let tau0 = 1.225 * u_star * u_star;
/// let (i_max, &tau_max) = state.tau_x.row(0).indexed_iter()
///     .max_by(|a, b| a.1.total_cmp(b.1)).unwrap();
/// assert!(tau_max > 1.2 * tau0 && i_max < 127);
/// # Ok::<(), dunefield::Error>(())
/// ```
#[derive(Clone)]
pub struct WengFourier {
    grid: Grid,
    params: ShearParams,
    kernel: Kernel,
    /// The direction (rad from +x) the transfer functions are filled for.
    direction: f64,
    /// Transform length along x and y.
    nxp: usize,
    nyp: usize,
    /// Complex length along x, `nxp / 2 + 1`.
    nkx: usize,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    fft_y: Option<YPlans>,
    /// Transfer functions of τx', τy' in the transposed layout `[m · nyp + n]`, with the
    /// filter and `1 / (nxp nyp)` folded in.
    tx: Vec<Complex64>,
    ty: Vec<Complex64>,
    /// Whether every τy' transfer is zero (then τy' is, and its inverse transform is skipped).
    ty_zero: bool,
    /// Transposed spectrum `[m · nyp + n]` (becomes τ̂x'), and τ̂y'.
    spec: Vec<Complex64>,
    spec_y: Vec<Complex64>,
    /// Per leaf (see [`crate::parallel`]) one real row of the transform domain, one complex
    /// row and the FFT scratch.
    lanes: Vec<Lane>,
    /// Domain rows per leaf of the row transforms, spectral columns (length `nyp`) per leaf of
    /// the column transforms (even: see [`WengFourier::new`]).
    rows_per_leaf: usize,
    cols_per_leaf: usize,
    /// Open x: per pad cell `p`, the weights of the outlet value, the outlet slope, the inlet
    /// value and the inlet slope (slopes per cell) in the continued surface.
    x_taper: Vec<[f64; 4]>,
    /// Open y: per pad row `p`, the weights of rows `ny − 1`, `ny − 2`, `0`, `1` and of the
    /// lateral mean row.
    y_weights: Vec<[f64; 5]>,
}

impl fmt::Debug for WengFourier {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("WengFourier")
            .field("grid", &self.grid)
            .field("params", &self.params)
            .field("kernel", &self.kernel)
            .field("transform", &(self.nyp, self.nxp))
            .finish_non_exhaustive()
    }
}

/// Scratch of one leaf of the transforms.
#[derive(Clone)]
struct Lane {
    row: Vec<f64>,
    row_c: Vec<Complex64>,
    scratch: Vec<Complex64>,
}

/// Forward and inverse complex plans along y.
type YPlans = (Arc<dyn Fft<f64>>, Arc<dyn Fft<f64>>);

/// Smallest even `n ≥ target` whose only prime factors are 2, 3 and 5.
fn fast_len(target: usize) -> usize {
    let mut n = target.max(2);
    loop {
        if n.is_multiple_of(2) {
            let mut m = n;
            for p in [2, 3, 5] {
                while m.is_multiple_of(p) {
                    m /= p;
                }
            }
            if m == 1 {
                return n;
            }
        }
        n += 1;
    }
}

/// The transforms' lengths along x and y and the number of x wavenumbers kept, `nxp/2 + 1`.
fn transform_shape(grid: &Grid, padding: f64) -> (usize, usize, usize) {
    let (ny, nx) = grid.shape();
    let open_x = !grid.x_boundary().is_periodic();
    let open_y = !grid.y_boundary().is_periodic() && ny > 1;
    let nxp = transform_len(nx, open_x, padding);
    (nxp, transform_len(ny, open_y, padding), nxp / 2 + 1)
}

/// Rows per leaf of the row transforms (at least four) on a grid of `ny` rows.
fn rows_per_leaf(ny: usize) -> usize {
    parallel::leaf_len(ny, 4)
}

/// Transform length along an axis of `n` cells.
fn transform_len(n: usize, open: bool, padding: f64) -> usize {
    if open {
        fast_len((padding * n as f64).ceil() as usize)
    } else {
        n
    }
}

impl WengFourier {
    /// A shear model for `grid`: solves the layer heights, plans the transforms and
    /// precomputes the transfer functions and the continuation weights.
    ///
    /// # Errors
    /// [`Error::BadParameter`] for an invalid parameter (see [`ShearParams::validate`]);
    /// [`Error::GridTooLarge`] if the padded transform would not fit in memory;
    /// [`Error::OutOfMemory`] if its spectra cannot be allocated.
    pub fn new(grid: &Grid, params: ShearParams) -> Result<Self, Error> {
        params.validate()?;
        let kernel = Kernel::new(&params)?;
        let (ny, nx) = grid.shape();
        let (nxp, nyp, nkx) = transform_shape(grid, params.padding);
        let open_x = !grid.x_boundary().is_periodic();
        let open_y = !grid.y_boundary().is_periodic() && ny > 1;
        let too_large = || Error::GridTooLarge {
            nx,
            ny,
            bytes: (nkx as u128) * (nyp as u128) * 64,
            limit: isize::MAX as u128 / 2,
        };
        let cells = nkx.checked_mul(nyp).ok_or_else(too_large)?;
        if (cells as u128) * 64 > isize::MAX as u128 / 2 {
            return Err(too_large());
        }

        let mut real_planner = RealFftPlanner::<f64>::new();
        let r2c = real_planner.plan_fft_forward(nxp);
        let c2r = real_planner.plan_fft_inverse(nxp);
        let mut scratch_len = r2c.get_scratch_len().max(c2r.get_scratch_len());
        let fft_y = if nyp > 1 {
            let mut planner = FftPlanner::<f64>::new();
            let forward = planner.plan_fft_forward(nyp);
            let inverse = planner.plan_fft_inverse(nyp);
            scratch_len = scratch_len
                .max(forward.get_inplace_scratch_len())
                .max(inverse.get_inplace_scratch_len());
            Some((forward, inverse))
        } else {
            None
        };

        let zero = Complex64::new(0.0, 0.0);
        let mut tx = memory::filled("shear transfer function", cells, zero)?;
        let mut ty = memory::filled("shear transfer function", cells, zero)?;
        let ty_zero = fill_transfer(
            &mut tx,
            &mut ty,
            &kernel,
            &params.filter,
            grid,
            nxp,
            nyp,
            0.0,
        );

        // Continuation weights of the open axes (taper length: an eighth of the domain, in cells).
        let x_taper = if open_x {
            continuation::x_weights(nx, nxp, grid.dx())
        } else {
            Vec::new()
        };
        let y_weights = if open_y {
            continuation::y_weights(ny, nyp)
        } else {
            Vec::new()
        };

        // Leaves of the column transforms hold an even number of columns, so that a transform
        // algorithm that processes two columns at once pairs the same columns as in one call
        // over the whole spectrum.
        let rows_per_leaf = rows_per_leaf(ny);
        let cols_per_leaf = parallel::leaf_len(nkx, 8).next_multiple_of(2);
        // Row leaves transform rows in `row`, `row_c`; column leaves need only the scratch.
        let row_leaves = parallel::leaf_count(ny, rows_per_leaf);
        let lanes = (0..row_leaves.max(parallel::leaf_count(nkx, cols_per_leaf)))
            .map(|k| {
                let rows = if k < row_leaves { (nxp, nkx) } else { (0, 0) };
                Ok(Lane {
                    row: memory::filled("shear rows", rows.0, 0.0)?,
                    row_c: memory::filled("shear rows", rows.1, zero)?,
                    scratch: memory::filled("shear scratch", scratch_len, zero)?,
                })
            })
            .collect::<Result<_, Error>>()?;
        Ok(WengFourier {
            grid: *grid,
            params,
            kernel,
            direction: 0.0,
            nxp,
            nyp,
            nkx,
            r2c,
            c2r,
            fft_y,
            tx,
            ty,
            ty_zero,
            spec: memory::filled("shear spectrum", cells, zero)?,
            spec_y: memory::filled("shear spectrum", cells, zero)?,
            lanes,
            rows_per_leaf,
            cols_per_leaf,
            x_taper,
            y_weights,
        })
    }

    /// Bytes of the grid-sized buffers [`WengFourier::new`] allocates on `grid`: two transfer
    /// functions and two spectra on the padded transform grid (the padding makes them about
    /// twice as large per open axis).
    pub fn memory_bytes(grid: &Grid, params: &ShearParams) -> u128 {
        let (nxp, nyp, nkx) = transform_shape(grid, params.padding);
        let spectra = memory::bytes_of::<Complex64>(nkx.saturating_mul(nyp)).saturating_mul(4);
        let row_leaves = parallel::leaf_count(grid.ny(), rows_per_leaf(grid.ny()));
        let rows = memory::bytes_of::<f64>(nxp) + memory::bytes_of::<Complex64>(nkx);
        spectra.saturating_add(rows.saturating_mul(row_leaves as u128))
    }

    /// The grid this model was built for.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The parameters.
    pub fn params(&self) -> &ShearParams {
        &self.params
    }

    /// The transfer function in use (with [`ShearParams::l_from_mode`], that of the last
    /// evaluation's `L`).
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }

    /// Transform lengths `(ny_pad, nx_pad)` (equal to the grid's along periodic axes).
    pub fn transform_shape(&self) -> (usize, usize) {
        (self.nyp, self.nxp)
    }

    /// Computes the shear stress (Pa) over the envelope `h_sep` (m) for shear velocity
    /// `u_star` (m s⁻¹) into `tau_x`, `tau_y`, all of shape `(ny, nx)`. Cells where `bubble` is
    /// `true` get zero stress, as do cells where `1 + τx' < 0`. Allocates nothing.
    ///
    /// # Errors
    /// [`Error::BadParameter`] for a negative or non-finite `u_star`;
    /// [`Error::ShapeMismatch`] for a wrong shape; [`Error::NonFinite`] for a non-finite
    /// height. The outputs are untouched on error.
    pub fn shear_into(
        &mut self,
        h_sep: &ArrayRef2<f64>,
        bubble: &ArrayRef2<bool>,
        u_star: f64,
        tau_x: &mut ArrayRef2<f64>,
        tau_y: &mut ArrayRef2<f64>,
    ) -> Result<(), Error> {
        non_negative("u_star", u_star)?;
        self.shear_towards(h_sep, bubble, Wind::along_x(u_star)?, tau_x, tau_y)
    }

    /// As [`Self::shear_into`] for a wind of any direction: `τ = τ0 (ŵ + τ')`, with the
    /// perturbation of the kernel taken in the wind's frame (the wavenumber along the wind
    /// `k·ŵ` where the formula of the [module docs](self) has `kx`, and across it `k·ŵ⊥` for
    /// `ky`) and turned back into x and y. Cells where `τ·ŵ < 0` get zero stress (the wind is
    /// not reversed). Along +x (`wind.direction = 0`) this is [`Self::shear_into`], bit for bit.
    /// The transfer functions are refilled in place when the direction changes (no
    /// allocation; the cost of [`WengFourier::new`]'s fill, about one transform of the grid
    /// per evaluation of the kernel).
    ///
    /// ```
    /// use dunefield::shear::{ShearParams, WengFourier};
    /// use dunefield::surface::{BoundaryKind, Grid};
    /// use dunefield::{State, Wind};
    /// use std::f64::consts::FRAC_PI_2;
    ///
    /// // A ridge along x, under a wind along +y: it acts as a transverse ridge does on +x.
    /// let grid = Grid::new(64, 64, 1.0, 1.0, BoundaryKind::Periodic, BoundaryKind::Periodic)?;
    /// let h = ndarray::Array2::from_shape_fn((64, 64), |(j, _)| {
    ///     (2.0 * std::f64::consts::PI * j as f64 / 64.0).cos()
    /// });
    /// let bubble = ndarray::Array2::from_elem((64, 64), false);
    /// let (mut tx, mut ty) = (ndarray::Array2::zeros((64, 64)), ndarray::Array2::zeros((64, 64)));
    /// let mut shear = WengFourier::new(&grid, ShearParams::default())?;
    /// let wind = Wind { u_star: 0.4, direction: FRAC_PI_2 };
    /// shear.shear_towards(&h, &bubble, wind, &mut tx, &mut ty)?;
    /// let tau0 = 1.225 * 0.4 * 0.4;
    /// assert!(tx.iter().all(|t| t.abs() < 1e-12 * tau0)); // nothing across the wind
    /// assert!(ty.iter().any(|&t| t > 1.05 * tau0));      // speed-up over the ridge
    /// # Ok::<(), dunefield::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`Self::shear_into`]; [`Error::BadParameter`] for a wind that is not valid.
    pub fn shear_towards(
        &mut self,
        h_sep: &ArrayRef2<f64>,
        bubble: &ArrayRef2<bool>,
        wind: Wind,
        tau_x: &mut ArrayRef2<f64>,
        tau_y: &mut ArrayRef2<f64>,
    ) -> Result<(), Error> {
        wind.validate()?;
        let (u_star, direction) = (wind.u_star, wind.direction);
        let shape = self.grid.shape();
        check_shape("h_sep", h_sep, shape)?;
        if bubble.dim() != shape {
            return Err(Error::ShapeMismatch {
                field: "bubble",
                expected: shape,
                found: bubble.dim(),
            });
        }
        check_shape("tau_x", tau_x, shape)?;
        check_shape("tau_y", tau_y, shape)?;
        let (ny, nx) = shape;
        if direction != self.direction {
            let Self {
                tx,
                ty,
                ty_zero,
                kernel,
                params,
                grid,
                nxp,
                nyp,
                ..
            } = self;
            *ty_zero = fill_transfer(tx, ty, kernel, &params.filter, grid, *nxp, *nyp, direction);
            self.direction = direction;
        }
        let (s_dir, c_dir) = direction.sin_cos();

        // Mean level, and the finiteness check in the same pass.
        let mut sum = 0.0;
        for ((j, i), &v) in h_sep.indexed_iter() {
            if !v.is_finite() {
                return Err(Error::NonFinite {
                    field: "h_sep",
                    j,
                    i,
                    value: v,
                });
            }
            sum += v;
        }
        let mean = sum / (nx * ny) as f64;
        // A wind not along the x axis: on an open axis the mean slope across the domain is
        // removed (a plane acts on no wind) and the rows continue towards their means.
        let along_x_axis = matches!(Frame::of(direction), (Frame::AlongX | Frame::AgainstX, 0.0));
        let open_x = self.nxp != nx;
        let open_y = self.nyp != ny;
        let (slope_x, slope_y) = if along_x_axis {
            (0.0, 0.0)
        } else {
            plane_slopes(h_sep, open_x, open_y)
        };

        let (nxp, nyp, nkx) = (self.nxp, self.nyp, self.nkx);
        let self_rho_air = self.params.rho_air;
        let Self {
            grid,
            params,
            kernel,
            r2c,
            c2r,
            fft_y,
            tx,
            ty,
            ty_zero,
            spec,
            spec_y,
            lanes,
            x_taper,
            y_weights,
            rows_per_leaf,
            cols_per_leaf,
            ..
        } = self;
        let (rows_per_leaf, cols_per_leaf) = (*rows_per_leaf, *cols_per_leaf);
        let (r2c, c2r, fft_y) = (&*r2c, &*c2r, &*fft_y);
        let (x_taper, y_weights) = (&x_taper[..], &y_weights[..]);
        let row_leaves = parallel::leaf_count(ny, rows_per_leaf);

        parallel::on_pool(|| {
            // Rows: remove the mean (and on an open x the inlet→outlet line), continue into
            // the pad, transform, store transposed (`spec` as `(nkx, nyp)`).
            let spec_t =
                ArrayViewMut2::from_shape((nkx, nyp), &mut spec[..]).expect("nkx · nyp values");
            parallel::for_each_leaf(
                (spec_t, &mut lanes[..]),
                0..row_leaves,
                &|(v, l): (ArrayViewMut2<'_, Complex64>, &mut [Lane]), n| {
                    let at = (n * rows_per_leaf).min(v.ncols());
                    let (v0, v1) = v.split_at(Axis(1), at);
                    let (l0, l1) = l.split_at_mut(n);
                    ((v0, l0), (v1, l1))
                },
                &|(mut v, l), k| {
                    let lane = &mut l[0];
                    for jj in 0..rows_per_leaf.min(ny - k * rows_per_leaf) {
                        let j = k * rows_per_leaf + jj;
                        let row = &mut lane.row;
                        if along_x_axis {
                            for (r, &v) in row.iter_mut().zip(h_sep.row(j).iter()) {
                                *r = v - mean;
                            }
                            if open_x {
                                continue_row(row, nx, x_taper);
                            }
                        } else {
                            let y = slope_y * (j as f64 - 0.5 * (ny - 1) as f64);
                            for (i, (r, &v)) in row.iter_mut().zip(h_sep.row(j).iter()).enumerate()
                            {
                                *r = v - mean - y - slope_x * (i as f64 - 0.5 * (nx - 1) as f64);
                            }
                            if open_x {
                                continue_row_to_mean(row, nx, x_taper);
                            }
                        }
                        r2c.process_with_scratch(row, &mut lane.row_c, &mut lane.scratch)
                            .map_err(|e| Error::Internal(format!("forward real FFT: {e}")))?;
                        for (d, &c) in v.column_mut(jj).iter_mut().zip(&lane.row_c) {
                            *d = c;
                        }
                    }
                    Ok(())
                },
            )?;

            follow_mode(
                spec, ny, kernel, tx, ty, params, grid, nxp, nyp, direction, ty_zero,
            )?;
            let (tx, ty, ty_zero) = (&*tx, &*ty, *ty_zero);

            // Columns: on an open y the pad rows are a fixed linear combination of the edge
            // rows' spectra and of the lateral mean row's; then the y transform, the transfer
            // functions and the inverse y transforms.
            let col_len = cols_per_leaf * nyp;
            let col_leaves = parallel::leaf_count(nkx, cols_per_leaf);
            parallel::for_each_leaf(
                (
                    &mut spec[..],
                    &mut spec_y[..],
                    &tx[..],
                    &ty[..],
                    &mut lanes[..],
                ),
                0..col_leaves,
                &|(s, sy, tx, ty, l): ColumnPart<'_>, n| {
                    let at = (n * col_len).min(s.len());
                    let (s0, s1) = s.split_at_mut(at);
                    let (sy0, sy1) = sy.split_at_mut(at);
                    let (tx0, tx1) = tx.split_at(at);
                    let (ty0, ty1) = ty.split_at(at);
                    let (l0, l1) = l.split_at_mut(n);
                    ((s0, sy0, tx0, ty0, l0), (s1, sy1, tx1, ty1, l1))
                },
                &|(s, sy, tx, ty, l), _| {
                    let scratch = &mut l[0].scratch;
                    if !y_weights.is_empty() {
                        let (a, b, c, d) = (ny - 1, ny - 2, 0, 1);
                        let inv_ny = 1.0 / ny as f64;
                        for col in s.chunks_exact_mut(nyp) {
                            let (ra, rb, rc, rd) = (col[a], col[b], col[c], col[d]);
                            let mean = col[..ny].iter().sum::<Complex64>() * inv_ny;
                            for (dst, w) in col[ny..].iter_mut().zip(y_weights.iter()) {
                                *dst = ra * w[0] + rb * w[1] + rc * w[2] + rd * w[3] + mean * w[4];
                            }
                        }
                    }
                    if let Some((forward, _)) = fft_y {
                        forward.process_with_scratch(s, scratch);
                    }
                    for ((s, sy), (tx, ty)) in
                        s.iter_mut().zip(sy.iter_mut()).zip(tx.iter().zip(ty))
                    {
                        *sy = *s * ty;
                        *s *= tx;
                    }
                    if let Some((_, inverse)) = fft_y {
                        inverse.process_with_scratch(s, scratch);
                        inverse.process_with_scratch(sy, scratch);
                    }
                    Ok::<(), Error>(())
                },
            )?;

            // τx' of each domain row into tau_x (temporarily), then τy' and the final stresses.
            let tau0 = self_rho_air * u_star * u_star;
            let nyquist = nxp % 2 == 0;
            let (spec, spec_y) = (&spec[..], &spec_y[..]);
            parallel::for_each_leaf(
                (tau_x.view_mut(), tau_y.view_mut(), &mut lanes[..]),
                0..row_leaves,
                &|(a, b, l): (ArrayViewMut2<'_, f64>, ArrayViewMut2<'_, f64>, &mut [Lane]), n| {
                    let rows = (n * rows_per_leaf).min(a.nrows());
                    let (a0, a1) = a.split_at(Axis(0), rows);
                    let (b0, b1) = b.split_at(Axis(0), rows);
                    let (l0, l1) = l.split_at_mut(n);
                    ((a0, b0, l0), (a1, b1, l1))
                },
                &|(mut tau_x, mut tau_y, l), k| {
                    let lane = &mut l[0];
                    for jj in 0..tau_x.nrows() {
                        let j = k * rows_per_leaf + jj;
                        inverse_row(c2r.as_ref(), lane, spec, j, nyp, nyquist)?;
                        for (t, &r) in tau_x.row_mut(jj).iter_mut().zip(&lane.row) {
                            *t = r;
                        }
                        if ty_zero {
                            lane.row[..nx].fill(0.0);
                        } else {
                            inverse_row(c2r.as_ref(), lane, spec_y, j, nyp, nyquist)?;
                        }
                        for (((tx, ty), &b), &py) in tau_x
                            .row_mut(jj)
                            .iter_mut()
                            .zip(tau_y.row_mut(jj).iter_mut())
                            .zip(bubble.row(j).iter())
                            .zip(&lane.row)
                        {
                            // τ0 (ŵ + τ'); along +x (ŵ = (1, 0)) this is τ0 (1 + τx', τy').
                            let (fx, fy) = (c_dir + *tx, s_dir + py);
                            if b || fx * c_dir + fy * s_dir < 0.0 {
                                *tx = 0.0;
                                *ty = 0.0;
                            } else {
                                *tx = tau0 * fx;
                                *ty = tau0 * fy;
                            }
                        }
                    }
                    Ok(())
                },
            )
        })
    }
}

/// What one leaf of the column transforms works on: the τx' and τy' spectra of its columns,
/// their transfer functions, and the leaf's scratch.
type ColumnPart<'a> = (
    &'a mut [Complex64],
    &'a mut [Complex64],
    &'a [Complex64],
    &'a [Complex64],
    &'a mut [Lane],
);

/// Inverse real FFT along x of row `j` of a transposed spectrum `spec` (`[m · nyp + j]`) into
/// `lane.row`; the imaginary parts at DC and (if `nyquist`) Nyquist are zeroed first, as the
/// c2r transform requires.
fn inverse_row(
    c2r: &dyn ComplexToReal<f64>,
    lane: &mut Lane,
    spec: &[Complex64],
    j: usize,
    nyp: usize,
    nyquist: bool,
) -> Result<(), Error> {
    for (m, c) in lane.row_c.iter_mut().enumerate() {
        *c = spec[m * nyp + j];
    }
    lane.row_c[0].im = 0.0;
    if nyquist {
        let last = lane.row_c.len() - 1;
        lane.row_c[last].im = 0.0;
    }
    c2r.process_with_scratch(&mut lane.row_c, &mut lane.row, &mut lane.scratch)
        .map_err(|e| Error::Internal(format!("inverse real FFT: {e}")))
}

impl Model for WengFourier {
    fn name(&self) -> &'static str {
        "shear"
    }
    fn reads(&self) -> &[Field] {
        &[Field::Envelope, Field::Wind]
    }
    fn writes(&self) -> &[Field] {
        &[Field::Shear]
    }
    fn init(&mut self, state: &State) -> Result<(), Error> {
        self.grid.ensure_same(state.grid())?;
        state.check_shapes()
    }
    /// Computes `state.tau_x`, `state.tau_y` from `state.h_sep` and `state.bubble` for the
    /// state's wind (`state.wind`: u* and direction, [`WengFourier::shear_towards`]); `dt` is
    /// ignored.
    ///
    /// # Errors
    /// As [`WengFourier::shear_towards`] for the state's wind.
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        self.grid.ensure_same(state.grid())?;
        self.shear_towards(
            &state.h_sep,
            &state.bubble,
            state.wind,
            &mut state.tau_x,
            &mut state.tau_y,
        )?;
        Ok(StepInfo::default())
    }
}
