//! Dune analysis of a surface: crests, troughs, brinks, slip faces, dune heights, crest spacing
//! and migration velocity by tracking crests between two snapshots, or by the least-squares
//! shift of a stretch of profile ([`profile_shift`]).
//!
//! Everything here works on plain height arrays (a row `j` of an `(ny, nx)` field is one slice
//! along the wind, x), so it can be used on the model's `State::h`, on measured profiles, or on
//! synthetic ones. It allocates freely: analysis is not part of the time-step loop.
//!
//! # Definitions
//!
//! Cell `i` of a slice has its centre at `x = (i + ½) dx` (as [`Grid::x`]); positions are in
//! metres, in `[0, L)` with `L = nx dx` on a periodic slice (positions wrap). The wind blows
//! towards +x, so "downwind" is +x and the lee slope is `−∂h/∂x`.
//!
//! - **Crest**: a local maximum of `h` (a cell, or a flat run of equal cells, higher than both
//!   neighbours; on an open slice not touching either end) whose *topographic prominence* is at
//!   least [`DuneParams::min_height`]. The prominence of a maximum of height `p` is
//!   `p − max(b_left, b_right)`, where `b_left` is the lowest `h` met walking upwind from the
//!   maximum until the surface rises higher than `p` (or the inlet end of an open slice is
//!   reached), and `b_right` likewise downwind. Ties are broken so that of two equal maxima the
//!   one with the smaller cell index counts as higher. On a periodic slice the walks wrap. This
//!   is the usual peak-prominence definition (as `scipy.signal.peak_prominences`); it rejects
//!   grid noise and ripples whose relief is below `min_height` however many there are, and
//!   guarantees that each crest stands at least `min_height` above the trough on either side.
//!   A crest whose lee leaves an open slice before dropping `min_height` is not counted.
//! - **Sub-cell crest**: the vertex of the parabola through the maximum cell `i` and its two
//!   neighbours, `x = x_i + δ dx` with `δ = ½ (h₋ − h₊) / (h₋ − 2h₀ + h₊)` (`|δ| < ½`), and
//!   crest height `h₀ − ¼ (h₋ − h₊) δ`. This is exact when the crest is a parabola over the
//!   three cells, so slow dunes' velocities are not quantised to `dx`. Two equal highest cells
//!   give `δ = ½` (the apex midway between them); a wider flat top (three or more equal cells)
//!   is placed at the middle of the run, at the run's height. On a *sharp* crest (a kink, as
//!   where a transverse dune's crest is its brink) the parabola is biased by up to ~0.6 cells;
//!   [`CrestFit::Lines`] instead intersects the windward line through the two cells upwind of
//!   the top with the lee line through the two cells downwind, which is exact there.
//! - **Trough**: the lowest cell between two consecutive crests (the middle of the run if the
//!   lowest cells form a flat run, e.g. a flat interdune bed; the first such run otherwise).
//!   Each dune's *upwind trough* is the trough between it and the crest upwind of it; on a
//!   periodic slice the first dune's upwind crest is the last one (wrapping; with a single dune,
//!   itself); on an open slice the first dune's upwind trough is the lowest cell between the
//!   inlet and its crest.
//! - **Dune height**: `crest_h − trough_h`, the crest above its *upwind* trough (the stoss,
//!   windward, relief). It is always `≥ min_height`.
//! - **Brink and slip face**: the lee slope is evaluated on the faces between cells,
//!   `s_{i+½} = (h_i − h_{i+1}) / dx` at `x = (i + 1) dx`, and interpolated linearly between
//!   faces. The **brink** is the first point downwind of the crest (and before the downwind
//!   trough) where the lee slope reaches `tan θ` (θ = [`DuneParams::slip_slope_deg`]); the
//!   **foot** is the next point where it falls below `tan θ` again (or the downwind trough, if the
//!   slope stays steep down to it). The **slip face** is the stretch from brink to foot. A dune
//!   whose lee never reaches `tan θ` has no brink and no slip face. On a smooth surface whose
//!   slope varies linearly over three cells the brink is exact; at a kink (a sharp brink, the
//!   foot of a slip face on a flat bed) it is located to within one cell.
//! - **Spacing**: the crest-to-crest distances between consecutive dunes of a slice
//!   ([`spacings`]); on a periodic slice there are as many spacings as dunes (the last wraps to
//!   the first) and they sum to `L`.
//! - **Migration**: [`track`] matches each crest of a later snapshot to the crest of the earlier
//!   snapshot that lies nearest upwind of it, displacement `d = x_after − x_before` in
//!   `[−max_back, max_shift]` (unwrapped across a periodic boundary), and reports
//!   `v = d / dt` (m s⁻¹) with the dune's height.
//!
//! ```
//! use dunefield::analysis::{DuneParams, dunes_in_slice};
//! use ndarray::Array1;
//!
//! // A 1 m high triangular dune (windward 10°, lee 34°) with its crest at x = 40.25 m on a
//! // flat bed, on a 1 m grid.
//! let (up, lee) = (10f64.to_radians().tan(), 34f64.to_radians().tan());
//! let h = Array1::from_shape_fn(100, |i| {
//!     let x = i as f64 + 0.5;
//!     (1.0 - (40.25 - x).max(0.0) * up - (x - 40.25).max(0.0) * lee).max(0.0)
//! });
//! let dunes = dunes_in_slice(h.view(), 1.0, false, &DuneParams::default())?;
//! assert_eq!(dunes.len(), 1);
//! assert!((dunes[0].crest_x - 40.25).abs() < 0.5);
//! assert!(dunes[0].slip_face.is_some());
//! # Ok::<(), dunefield::Error>(())
//! ```

use ndarray::{ArrayRef2, ArrayView1, Axis};

use crate::error::{Error, non_negative, positive};
use crate::surface::{Grid, check_finite, check_shape};

/// How the sub-cell crest position is estimated from the cells around the highest one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CrestFit {
    /// Vertex of the parabola through the highest cell and its two neighbours (default). Exact
    /// on a rounded crest that is a parabola over three cells; on a sharp crest (a kink) it is
    /// biased by up to about 0.6 cells, depending on where the kink falls between cell centres.
    #[default]
    Parabola,
    /// Intersection of the windward line through the two cells upwind of the top and the lee
    /// line through the two cells downwind of it. Exact on a sharp crest between straight
    /// flanks (a triangular dune, a transverse dune whose crest is its brink); on a rounded
    /// crest it gives the apex of the tangents, above and usually downwind of the true top.
    /// Falls back to the parabola where the lines do not meet within a cell of the top, or
    /// within two cells of an open end.
    Lines,
}

/// Parameters of dune detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DuneParams {
    /// Minimum prominence of a crest, m (default 0.1 m): maxima standing less than this above
    /// the surface on either side (grid noise, ripples) are not dunes. Finite and > 0.
    pub min_height: f64,
    /// Slope angle of a slip face, degrees (default 20°): the brink is where the lee slope first
    /// reaches it. In (0, 90).
    pub slip_slope_deg: f64,
    /// Sub-cell crest estimate (default [`CrestFit::Parabola`]).
    pub crest_fit: CrestFit,
}

impl Default for DuneParams {
    fn default() -> Self {
        DuneParams {
            min_height: 0.1,
            slip_slope_deg: 20.0,
            crest_fit: CrestFit::Parabola,
        }
    }
}

impl DuneParams {
    /// Validated parameters.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `min_height` is not finite and > 0, or `slip_slope_deg` is not
    /// in (0, 90).
    pub fn new(min_height: f64, slip_slope_deg: f64) -> Result<Self, Error> {
        let p = DuneParams {
            min_height,
            slip_slope_deg,
            crest_fit: CrestFit::Parabola,
        };
        p.validate()?;
        Ok(p)
    }

    /// The same parameters with another sub-cell crest estimate.
    pub fn with_crest_fit(self, crest_fit: CrestFit) -> Self {
        DuneParams { crest_fit, ..self }
    }

    /// Checks the parameters (every function of this module does so before use).
    ///
    /// # Errors
    /// As [`DuneParams::new`].
    pub fn validate(&self) -> Result<(), Error> {
        positive("min_height", self.min_height)?;
        if !(self.slip_slope_deg > 0.0 && self.slip_slope_deg < 90.0) {
            return Err(Error::param(
                "slip_slope_deg",
                self.slip_slope_deg,
                "in (0, 90) degrees",
            ));
        }
        Ok(())
    }
}

/// A slip face: the steep lee stretch from the brink down to its foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlipFace {
    /// Position of the brink, m (periodic: in `[0, L)`).
    pub brink_x: f64,
    /// Surface height at the brink (linear between cell centres), m.
    pub brink_h: f64,
    /// Position of the foot, m (periodic: in `[0, L)`, so it may be `< brink_x` after a wrap).
    pub foot_x: f64,
    /// Surface height at the foot (linear between cell centres), m.
    pub foot_h: f64,
}

impl SlipFace {
    /// Horizontal extent of the slip face, m (wrap-aware: pass the slice length `L`).
    pub fn length(&self, length: f64) -> f64 {
        let d = self.foot_x - self.brink_x;
        if d < 0.0 { d + length } else { d }
    }
    /// Height drop from brink to foot, m.
    pub fn drop(&self) -> f64 {
        self.brink_h - self.foot_h
    }
}

/// One dune of a slice (see the [module docs](self) for the definitions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dune {
    /// Index of the highest cell of the crest (the first of a flat-topped run).
    pub crest_index: usize,
    /// Sub-cell crest position, m (periodic: in `[0, L)`).
    pub crest_x: f64,
    /// Crest height (vertex of the interpolating parabola), m.
    pub crest_h: f64,
    /// Position of the upwind trough, m (periodic: in `[0, L)`).
    pub trough_x: f64,
    /// Height of the upwind trough, m.
    pub trough_h: f64,
    /// Dune height `crest_h − trough_h`, m (≥ `min_height`).
    pub height: f64,
    /// Prominence of the crest, m (≥ `min_height`).
    pub prominence: f64,
    /// The slip face, if the lee slope reaches the slip-face angle.
    pub slip_face: Option<SlipFace>,
}

impl Dune {
    /// Position of the brink, m, if the dune has a slip face.
    pub fn brink_x(&self) -> Option<f64> {
        self.slip_face.map(|s| s.brink_x)
    }
}

/// A slice in unrolled cell coordinates: on a periodic slice, index `k` is cell `(g + k) mod n`
/// where `g` is the (first) global minimum, so no maximum straddles index 0 and a walk over
/// `0..=n` visits the whole ring from the global minimum back to itself.
struct Slice<'a> {
    h: &'a [f64],
    g: usize,
    periodic: bool,
}

impl Slice<'_> {
    fn n(&self) -> usize {
        self.h.len()
    }
    fn at(&self, k: usize) -> f64 {
        if self.periodic {
            self.h[(self.g + k) % self.n()]
        } else {
            self.h[k]
        }
    }
    /// Last index of the linear walk: `n` (= index 0 again) if periodic, `n − 1` if open.
    fn last(&self) -> usize {
        if self.periodic {
            self.n()
        } else {
            self.n() - 1
        }
    }
    /// Lee slope of the face between unrolled cells `k` and `k + 1`, in units of h per cell.
    fn lee(&self, k: usize) -> f64 {
        self.at(k) - self.at(k + 1)
    }
    /// Height at unrolled (fractional) cell position `pos`, linear between cell centres.
    fn height_at(&self, pos: f64) -> f64 {
        let k = pos.floor().max(0.0) as usize;
        let f = pos - k as f64;
        if f <= 0.0 || (!self.periodic && k + 1 >= self.n()) {
            self.at(k.min(self.last()))
        } else {
            (1.0 - f) * self.at(k) + f * self.at(k + 1)
        }
    }
    /// Unrolled position (cells) → x in metres, wrapped into `[0, L)` if periodic.
    fn x(&self, pos: f64, dx: f64) -> f64 {
        let x = (pos + self.g as f64 + 0.5) * dx;
        if self.periodic {
            let l = self.n() as f64 * dx;
            let w = x.rem_euclid(l);
            // rem_euclid can round up to l itself for tiny negative x.
            if w >= l { 0.0 } else { w }
        } else {
            x
        }
    }
    /// The first lowest cell over unrolled `from..=to`, and the middle of its flat run.
    fn trough(&self, from: usize, to: usize) -> (usize, f64, f64) {
        let mut best = from;
        for k in from..=to {
            if self.at(k) < self.at(best) {
                best = k;
            }
        }
        let v = self.at(best);
        let mut end = best;
        while end < to && self.at(end + 1) == v {
            end += 1;
        }
        (best, (best + end) as f64 / 2.0, v)
    }
}

/// A local maximum: the flat run `a..=b` of equal cells (unrolled indices).
struct Peak {
    a: usize,
    b: usize,
    prominence: f64,
}

fn peaks(s: &Slice<'_>, min_height: f64) -> Vec<Peak> {
    let last = s.last();
    let mut out = Vec::new();
    let mut k = 1;
    while k < last {
        let p = s.at(k);
        if s.at(k - 1) >= p {
            k += 1;
            continue;
        }
        let mut b = k;
        while b + 1 < last && s.at(b + 1) == p {
            b += 1;
        }
        if s.at(b + 1) < p {
            // Walk upwind until a point as high (equal counts as higher: smaller index).
            let mut left = p;
            let mut j = k;
            while j > 0 {
                j -= 1;
                let v = s.at(j);
                if v >= p {
                    break;
                }
                left = left.min(v);
            }
            // Walk downwind until a strictly higher point.
            let mut right = p;
            for j in b + 1..=last {
                let v = s.at(j);
                if v > p {
                    break;
                }
                right = right.min(v);
            }
            let prominence = p - left.max(right);
            if prominence >= min_height {
                out.push(Peak {
                    a: k,
                    b,
                    prominence,
                });
            }
        }
        k = b + 1;
    }
    out
}

/// Sub-cell crest position (unrolled cells) and height of a peak.
fn crest(s: &Slice<'_>, peak: &Peak, fit: CrestFit) -> (f64, f64) {
    let (a, b) = (peak.a, peak.b);
    if b - a > 1 {
        return ((a + b) as f64 / 2.0, s.at(a));
    }
    if fit == CrestFit::Lines {
        // Cells a−2, a−1 upwind (a − 2 taken one period on if periodic) and b+1, b+2 downwind.
        let left = if s.periodic {
            Some(a + s.n() - 2)
        } else {
            a.checked_sub(2)
        };
        let right_ok = s.periodic || b + 2 <= s.last();
        if let (Some(l2), true) = (left, right_ok) {
            let (y1, m1) = (s.at(a - 1), s.at(a - 1) - s.at(l2));
            let (y2, m2) = (s.at(b + 1), s.at(b + 2) - s.at(b + 1));
            if m1 > m2 {
                // In cells from a (so the result does not depend on where the slice starts):
                // y1 + m1 (x + 1) = y2 + m2 (x − w − 1), w = b − a.
                let w = (b - a) as f64;
                let x = (y2 - y1 - m1 - m2 * (w + 1.0)) / (m1 - m2);
                if (-1.0..=w + 1.0).contains(&x) {
                    return (a as f64 + x, y1 + m1 * (x + 1.0));
                }
            }
        }
    }
    // A two-cell flat top is a parabola's apex midway between them: the formula gives δ = ½.
    let (l, c, r) = (s.at(a - 1), s.at(a), s.at(a + 1));
    let d = 0.5 * (l - r) / (l - 2.0 * c + r);
    (a as f64 + d, c - 0.25 * (l - r) * d)
}

/// The slip face on the lee of a crest ending at unrolled cell `b`, searched up to the downwind
/// trough at unrolled cell `t`, with the threshold `tan_th` in h per cell. Returns unrolled
/// positions (brink, foot).
fn slip_face(s: &Slice<'_>, b: usize, t: usize, tan_th: f64) -> Option<(f64, f64)> {
    let brink_face = (b..t).find(|&k| s.lee(k) >= tan_th)?;
    // The face before the brink face has a lee slope below the threshold (it is on the crest or
    // is the first face checked, which lies on the crest's windward side or flat top).
    let (s0, s1) = (s.lee(brink_face - 1), s.lee(brink_face));
    let brink = brink_face as f64 - 0.5 + (tan_th - s0) / (s1 - s0);
    let foot = match (brink_face + 1..t).find(|&k| s.lee(k) < tan_th) {
        Some(k) => {
            let (s0, s1) = (s.lee(k - 1), s.lee(k));
            k as f64 - 0.5 + (s0 - tan_th) / (s0 - s1)
        }
        None => t as f64,
    };
    Some((brink, foot))
}

/// Detects the dunes of one slice along x (see the [module docs](self) for the definitions).
///
/// `h` is the surface height of the slice, m, cell `i` centred at `(i + ½) dx`; `periodic` says
/// whether the slice wraps around (its last cell's downwind neighbour is the first). Dunes are
/// returned in order of increasing `crest_x`. A slice with no crest of prominence
/// `≥ min_height` (a flat bed, grid noise) gives an empty list.
///
/// # Errors
/// [`Error::BadParameter`] for an empty slice, a `dx` that is not finite and > 0, or invalid
/// `params`; [`Error::NonFinite`] (field `"h"`, row 0) if `h` holds NaN or an infinity.
pub fn dunes_in_slice(
    h: ArrayView1<'_, f64>,
    dx: f64,
    periodic: bool,
    params: &DuneParams,
) -> Result<Vec<Dune>, Error> {
    params.validate()?;
    slice_dunes(h, dx, periodic, params, 0)
}

fn slice_dunes(
    h: ArrayView1<'_, f64>,
    dx: f64,
    periodic: bool,
    params: &DuneParams,
    row: usize,
) -> Result<Vec<Dune>, Error> {
    positive("dx", dx)?;
    if h.is_empty() {
        return Err(Error::param("h.len()", 0.0, "at least 1 cell"));
    }
    if let Some((i, &value)) = h.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(Error::NonFinite {
            field: "h",
            j: row,
            i,
            value,
        });
    }
    let h = h.to_vec();
    let g = if periodic {
        (0..h.len()).fold(0, |g, i| if h[i] < h[g] { i } else { g })
    } else {
        0
    };
    let s = Slice { h: &h, g, periodic };
    let n = s.n();
    let peaks = peaks(&s, params.min_height);
    if peaks.is_empty() {
        return Ok(Vec::new());
    }
    // Upwind trough of each crest, unrolled (the first one of a periodic slice is searched from
    // the last crest to the first crest plus one period, so its index may exceed n).
    let np = peaks.len();
    let troughs: Vec<(usize, f64, f64)> = (0..np)
        .map(|p| {
            if p > 0 {
                s.trough(peaks[p - 1].b, peaks[p].a)
            } else if periodic {
                s.trough(peaks[np - 1].b, peaks[0].a + n)
            } else {
                s.trough(0, peaks[0].a)
            }
        })
        .collect();
    let tan_th = params.slip_slope_deg.to_radians().tan() * dx;
    let mut dunes = Vec::with_capacity(np);
    for (p, peak) in peaks.iter().enumerate() {
        let (pos, crest_h) = crest(&s, peak, params.crest_fit);
        let (_, t_pos, t_h) = troughs[p];
        // Downwind trough, unrolled beyond this crest.
        let down = if p + 1 < np {
            troughs[p + 1].0
        } else if periodic {
            troughs[0].0
        } else {
            s.trough(peak.b, n - 1).0
        };
        let slip = slip_face(&s, peak.b, down, tan_th).map(|(brink, foot)| SlipFace {
            brink_x: s.x(brink, dx),
            brink_h: s.height_at(brink),
            foot_x: s.x(foot, dx),
            foot_h: s.height_at(foot),
        });
        dunes.push(Dune {
            crest_index: (peak.a + g) % n,
            crest_x: s.x(pos, dx),
            crest_h,
            trough_x: s.x(t_pos, dx),
            trough_h: t_h,
            height: crest_h - t_h,
            prominence: peak.prominence,
            slip_face: slip,
        });
    }
    dunes.sort_by(|a, b| a.crest_x.total_cmp(&b.crest_x));
    Ok(dunes)
}

/// Crest-to-crest distances of `dunes` (in order of `crest_x`, as [`dunes_in_slice`] returns
/// them), m. On a periodic slice of length `length` the last distance wraps from the last crest
/// to the first, so there are as many spacings as dunes (a single dune: `[length]`); on an open
/// slice there is one fewer.
pub fn spacings(dunes: &[Dune], length: f64, periodic: bool) -> Vec<f64> {
    let mut out: Vec<f64> = dunes
        .windows(2)
        .map(|w| w[1].crest_x - w[0].crest_x)
        .collect();
    if let (true, Some(first), Some(last)) = (periodic, dunes.first(), dunes.last()) {
        out.push(first.crest_x + length - last.crest_x);
    }
    out
}

/// Dune statistics of a whole field, slice by slice (rows `j`).
#[derive(Debug, Clone, PartialEq)]
pub struct FieldStats {
    /// The dunes of each row `j`, in order of `crest_x`.
    pub slices: Vec<Vec<Dune>>,
    /// Crest-to-crest spacings of each row ([`spacings`]), m.
    pub spacings: Vec<Vec<f64>>,
    /// Total number of dunes over all rows.
    pub count: usize,
    /// Number of those with a slip face.
    pub with_slip_face: usize,
    /// Mean dune height, m (`None` if there are no dunes).
    pub mean_height: Option<f64>,
    /// Largest dune height, m (`None` if there are no dunes).
    pub max_height: Option<f64>,
    /// Mean crest-to-crest spacing over all rows, m (`None` if no row has a spacing).
    pub mean_spacing: Option<f64>,
}

/// Analyses every row of the field `h` (shape `(ny, nx)`, m) on `grid`, periodic or open along x
/// as the grid's x boundary says.
///
/// # Errors
/// [`Error::ShapeMismatch`] if `h` is not `grid.shape()`; [`Error::NonFinite`] for NaN or
/// infinite heights; [`Error::BadParameter`] for invalid `params`.
pub fn analyse(h: &ArrayRef2<f64>, grid: &Grid, params: &DuneParams) -> Result<FieldStats, Error> {
    params.validate()?;
    check_shape("h", h, grid.shape())?;
    check_finite("h", h)?;
    let periodic = grid.x_boundary().is_periodic();
    let slices = (0..grid.ny())
        .map(|j| slice_dunes(h.row(j), grid.dx(), periodic, params, j))
        .collect::<Result<Vec<_>, _>>()?;
    let spacings: Vec<Vec<f64>> = slices
        .iter()
        .map(|d| spacings(d, grid.length_x(), periodic))
        .collect();
    let heights: Vec<f64> = slices.iter().flatten().map(|d| d.height).collect();
    let all_spacings: Vec<f64> = spacings.iter().flatten().copied().collect();
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    Ok(FieldStats {
        count: heights.len(),
        with_slip_face: slices
            .iter()
            .flatten()
            .filter(|d| d.slip_face.is_some())
            .count(),
        mean_height: mean(&heights),
        max_height: heights.iter().copied().reduce(f64::max),
        mean_spacing: mean(&all_spacings),
        slices,
        spacings,
    })
}

/// Limits of the crest matching of [`track`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackParams {
    /// Largest downwind crest displacement between the snapshots, m. Finite and > 0; keep it
    /// below the dune spacing so that a crest cannot be matched to the dune upwind of its own.
    pub max_shift: f64,
    /// Largest upwind (negative) displacement accepted, m (default 0: dunes only move
    /// downwind). A small value tolerates the jitter of a stationary crest. Finite and ≥ 0.
    pub max_back: f64,
}

impl TrackParams {
    /// Validated limits.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `max_shift` is not finite and > 0 or `max_back` is not finite
    /// and ≥ 0.
    pub fn new(max_shift: f64, max_back: f64) -> Result<Self, Error> {
        positive("max_shift", max_shift)?;
        non_negative("max_back", max_back)?;
        Ok(TrackParams {
            max_shift,
            max_back,
        })
    }
}

/// A crest found in both snapshots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracked {
    /// Index of the dune in the earlier snapshot's list.
    pub before: usize,
    /// Index of the dune in the later snapshot's list.
    pub after: usize,
    /// Crest displacement `x_after − x_before`, unwrapped across a periodic boundary, m.
    pub displacement: f64,
    /// Migration velocity `displacement / dt`, m s⁻¹.
    pub velocity: f64,
    /// Height of the dune in the later snapshot, m.
    pub height: f64,
    /// Height of the dune in the earlier snapshot, m.
    pub height_before: f64,
}

/// Tracks crests between two snapshots of one slice taken `dt` seconds apart.
///
/// Each crest of `after` is matched to the crest of `before` with the smallest `|d|` among those
/// with displacement `d = x_after − x_before` in `[−max_back, max_shift]`; on a periodic slice of
/// length `length`, `d` is taken modulo `length` into `[−max_back, length − max_back)` first, so
/// a dune that crossed the boundary has its true displacement. With `max_back = 0` this is "the
/// nearest crest upwind". If two crests of `after` claim the same crest of `before` (a dune that
/// split, or calved), the one with the smaller `|d|` keeps it and the other is unmatched (a new
/// dune); crests of `before` without a match have merged or left the slice. The result is in
/// the order of `after`.
///
/// # Errors
/// [`Error::BadParameter`] if `dt` or `length` is not finite and > 0, if `limits` is invalid,
/// or if on a periodic slice `max_shift + max_back ≥ length` (a crest would match itself
/// around the ring).
pub fn track(
    before: &[Dune],
    after: &[Dune],
    dt: f64,
    length: f64,
    periodic: bool,
    limits: &TrackParams,
) -> Result<Vec<Tracked>, Error> {
    positive("dt", dt)?;
    positive("length", length)?;
    let TrackParams {
        max_shift,
        max_back,
    } = TrackParams::new(limits.max_shift, limits.max_back)?;
    if periodic && max_shift + max_back >= length {
        return Err(Error::param(
            "max_shift",
            max_shift,
            "such that max_shift + max_back < the slice length",
        ));
    }
    let displacement = |xa: f64, xb: f64| {
        let d = xa - xb;
        if periodic {
            let d = d.rem_euclid(length);
            if d >= length - max_back {
                d - length
            } else {
                d
            }
        } else {
            d
        }
    };
    // Best candidate of `before` for each crest of `after`.
    let mut claim: Vec<Option<(usize, f64)>> = after
        .iter()
        .map(|a| {
            before
                .iter()
                .enumerate()
                .map(|(ib, b)| (ib, displacement(a.crest_x, b.crest_x)))
                .filter(|&(_, d)| d >= -max_back && d <= max_shift)
                .min_by(|x, y| x.1.abs().total_cmp(&y.1.abs()))
        })
        .collect();
    // Resolve double claims: the smaller |d| wins.
    for ia in 0..claim.len() {
        let Some((ib, d)) = claim[ia] else { continue };
        let beaten = claim.iter().enumerate().any(|(ja, c)| match *c {
            Some((jb, e)) => {
                ja != ia && jb == ib && (e.abs() < d.abs() || (e.abs() == d.abs() && ja < ia))
            }
            None => false,
        });
        if beaten {
            claim[ia] = None;
        }
    }
    Ok(claim
        .iter()
        .enumerate()
        .filter_map(|(ia, c)| {
            c.map(|(ib, d)| Tracked {
                before: ib,
                after: ia,
                displacement: d,
                velocity: d / dt,
                height: after[ia].height,
                height_before: before[ib].height,
            })
        })
        .collect())
}

/// A crest tracked between two snapshots of a field, with its row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackedInRow {
    /// Row `j` of the slice.
    pub row: usize,
    /// The match within that row.
    pub tracked: Tracked,
}

/// Analyses two snapshots `before`, `after` of a field on `grid` taken `dt` seconds apart and
/// tracks the crests of each row ([`analyse`], then [`track`] row by row).
///
/// # Errors
/// As [`analyse`] for either field and as [`track`].
pub fn migration(
    before: &ArrayRef2<f64>,
    after: &ArrayRef2<f64>,
    grid: &Grid,
    dt: f64,
    params: &DuneParams,
    limits: &TrackParams,
) -> Result<Vec<TrackedInRow>, Error> {
    let b = analyse(before, grid, params)?;
    let a = analyse(after, grid, params)?;
    let periodic = grid.x_boundary().is_periodic();
    let mut out = Vec::new();
    for (row, (db, da)) in b.slices.iter().zip(&a.slices).enumerate() {
        for tracked in track(db, da, dt, grid.length_x(), periodic, limits)? {
            out.push(TrackedInRow { row, tracked });
        }
    }
    Ok(out)
}

/// How far a periodic slice moved between two snapshots, to a fraction of a cell: the shift `s`
/// (in cells; positive when `later` lies downwind, +x, of `earlier`) that minimises
///
/// ```text
/// E(s) = Σ_{i ∈ cells} (later[i + s] − earlier[i])²        (indices modulo n)
/// ```
///
/// over the whole shifts `|s| ≤ max_shift`, refined by the vertex of the parabola through `E`
/// at the best whole shift and its two neighbours (at most half a cell either way). `cells`
/// picks the part of `earlier` that is followed and may run below 0 or past `n` (it wraps):
/// a window of about one dune spacing around a crest follows that dune (whatever its crest
/// does: the whole shape is fitted), the whole slice gives the drift of a field. Where `E` is
/// symmetric about its minimum — a sinusoid moved by a whole number of cells, over whole
/// periods — the result is exact; a smooth profile moved by a fraction of a cell is recovered
/// to a few hundredths of a cell (`tests/analysis.rs`). A profile that changes its shape as it
/// moves is no shifted copy of itself, and the fraction of a cell is then biased: a model dune
/// whose slip face advances by filling cells, followed day by day (0.4–0.5 cells a day), gave
/// twice its travel at one shear velocity and 0.6 of it at another (`docs/time_stepping.md` §9);
/// compare snapshots several cells of travel apart. It does not tell dunes apart: keep
/// `max_shift` below half their spacing.
///
/// ```
/// use dunefield::analysis::profile_shift;
/// use ndarray::Array1;
///
/// let n = 256;
/// let dune = |x: f64| 2.0 + 3.0 * (-((x - 100.0) / 12.0).powi(2)).exp();
/// let earlier = Array1::from_shape_fn(n, |i| dune(i as f64));
/// let later = Array1::from_shape_fn(n, |i| dune(i as f64 - 4.3)); // 4.3 cells downwind
/// let s = profile_shift(earlier.view(), later.view(), 60..140, 20)?;
/// assert!((s - 4.3).abs() < 0.05);
/// # Ok::<(), dunefield::Error>(())
/// ```
///
/// # Errors
/// [`Error::BadParameter`] if the slices are empty or differ in length, if `cells` is empty,
/// or if `max_shift` is not below half the slice length; [`Error::NonFinite`] (field
/// `"earlier"` or `"later"`, row 0) for NaN or an infinity.
pub fn profile_shift(
    earlier: ArrayView1<'_, f64>,
    later: ArrayView1<'_, f64>,
    cells: std::ops::Range<isize>,
    max_shift: usize,
) -> Result<f64, Error> {
    let n = earlier.len();
    if n == 0 {
        return Err(Error::param("earlier.len()", 0.0, "at least 1 cell"));
    }
    if later.len() != n {
        return Err(Error::param(
            "later.len()",
            later.len() as f64,
            "the length of earlier",
        ));
    }
    if cells.is_empty() {
        return Err(Error::param(
            "cells",
            cells.end as f64 - cells.start as f64,
            "a non-empty range",
        ));
    }
    if 2 * max_shift >= n {
        return Err(Error::param(
            "max_shift",
            max_shift as f64,
            "below half the slice length",
        ));
    }
    check_finite("earlier", &earlier.insert_axis(Axis(0)))?;
    check_finite("later", &later.insert_axis(Axis(0)))?;
    let at = |v: &ArrayView1<'_, f64>, k: isize| v[k.rem_euclid(n as isize) as usize];
    let misfit = |s: isize| -> f64 {
        cells
            .clone()
            .map(|i| {
                let d = at(&later, i + s) - at(&earlier, i);
                d * d
            })
            .sum()
    };
    let m = max_shift as isize;
    let best = (-m..=m)
        .map(|s| (s, misfit(s)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0, |(s, _)| s);
    let (l, c, r) = (misfit(best - 1), misfit(best), misfit(best + 1));
    let curvature = l - 2.0 * c + r;
    let offset = if curvature > 0.0 {
        (0.5 * (l - r) / curvature).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    Ok(best as f64 + offset)
}

/// Least-squares fit of Bagnold's law `v = Φ / (h + C)` (see [`bagnold_fit`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BagnoldFit {
    /// Φ, in the units of `v` times those of `h` (m²/yr for `v` in m/yr and `h` in m).
    pub phi: f64,
    /// C, in the units of `h`.
    pub c: f64,
    /// Coefficient of determination of the fit in `v`, `1 − Σ (v − v̂)² / Σ (v − v̄)²`.
    pub r2: f64,
}

/// Fits `v = Φ / (h + C)` to the points `(h, v)` by least squares **in `v`**.
///
/// For a given `C` the best `Φ` is linear, `Φ(C) = Σ v g / Σ g²` with `g = 1 / (h + C)`, so the
/// fit minimises the residual `S(C)` over the one parameter `C > −min h` (every `h + C` positive):
/// a scan of 400 points over `(−min h, 10 max h + 10]` (denser near the pole), refined by golden
/// section in the bracket of the best point. Fitting in `v` rather than the linear fit of `1/v`
/// against `h` keeps a slow outlier (a crest that barely moved between two snapshots has a huge
/// `1/v`) from dominating the fit.
///
/// `None` with fewer than three finite points with `h > 0` and `v > 0`, or when the heights do
/// not vary.
///
/// ```
/// use dunefield::analysis::bagnold_fit;
///
/// let pts: Vec<(f64, f64)> = (1..=25).map(|h| (h as f64, 454.5 / (h as f64 + 0.45))).collect();
/// let fit = bagnold_fit(&pts).unwrap();
/// assert!((fit.phi - 454.5).abs() < 1e-3 && (fit.c - 0.45).abs() < 1e-5);
/// ```
pub fn bagnold_fit(points: &[(f64, f64)]) -> Option<BagnoldFit> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|&(h, v)| h.is_finite() && v.is_finite() && h > 0.0 && v > 0.0)
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let h_min = pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let h_max = pts.iter().map(|p| p.0).fold(0.0, f64::max);
    if h_max - h_min <= 1e-12 * h_max {
        return None;
    }
    // Φ(C) and the residual S(C).
    let phi_of = |c: f64| {
        let (vg, gg) = pts.iter().fold((0.0, 0.0), |(vg, gg), &(h, v)| {
            let g = 1.0 / (h + c);
            (vg + v * g, gg + g * g)
        });
        vg / gg
    };
    let residual = |c: f64| {
        let phi = phi_of(c);
        pts.iter()
            .map(|&(h, v)| (v - phi / (h + c)).powi(2))
            .sum::<f64>()
    };
    // C = −h_min + span · s², s in (0, 1]: dense near the pole, where S changes fastest.
    let span = h_min + 10.0 * h_max + 10.0;
    let c_of = |s: f64| -h_min + span * s * s;
    const SCAN: usize = 400;
    let best = (1..=SCAN)
        .map(|k| (k, residual(c_of(k as f64 / SCAN as f64))))
        .filter(|(_, r)| r.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1))?
        .0;
    let (mut lo, mut hi) = (
        (best - 1) as f64 / SCAN as f64,
        ((best + 1).min(SCAN)) as f64 / SCAN as f64,
    );
    let gold = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (hi - gold * (hi - lo), lo + gold * (hi - lo));
    let (mut ra, mut rb) = (residual(c_of(a)), residual(c_of(b)));
    for _ in 0..100 {
        if ra <= rb {
            hi = b;
            (b, rb) = (a, ra);
            a = hi - gold * (hi - lo);
            ra = residual(c_of(a));
        } else {
            lo = a;
            (a, ra) = (b, rb);
            b = lo + gold * (hi - lo);
            rb = residual(c_of(b));
        }
    }
    let c = c_of(0.5 * (lo + hi));
    let phi = phi_of(c);
    let mean = pts.iter().map(|p| p.1).sum::<f64>() / pts.len() as f64;
    let total: f64 = pts.iter().map(|p| (p.1 - mean).powi(2)).sum();
    let r2 = if total > 0.0 {
        1.0 - residual(c) / total
    } else {
        1.0
    };
    (phi.is_finite() && c.is_finite()).then_some(BagnoldFit { phi, c, r2 })
}
