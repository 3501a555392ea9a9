//! Dune identification in one slice along the wind: crests (by prominence), their sub-cell
//! position, troughs, brinks and slip faces, and the crest-to-crest spacing.

use ndarray::ArrayView1;

use crate::error::{Error, positive};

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
    /// Which crests are dunes. `None` (default): every crest of prominence `≥ min_height`.
    /// `Some(f)`: only a crest with a slip face whose lee drops at least `f` times its height
    /// over faces as steep as `slip_slope_deg` (all of them between the crest and the downwind
    /// trough, so a slip face broken by a ledge counts whole); the other crests are
    /// *superimposed bedforms* (reported by [`bedforms_in_slice`]), and the
    /// dunes' troughs and heights are taken between the dunes alone. This is the
    /// geomorphologist's dune — a bedform with a slip face — and does not depend on the grid
    /// the way a prominence threshold does: a finer grid resolves more small bedforms on the
    /// windward sides, but they have no slip face. In `(0, 1]`.
    pub min_slip_drop: Option<f64>,
}

impl Default for DuneParams {
    fn default() -> Self {
        DuneParams {
            min_height: 0.1,
            slip_slope_deg: 20.0,
            crest_fit: CrestFit::Parabola,
            min_slip_drop: None,
        }
    }
}

impl DuneParams {
    /// Validated parameters.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `min_height` is not finite and > 0, `slip_slope_deg` is not
    /// in (0, 90), or `min_slip_drop` is not in (0, 1].
    pub fn new(min_height: f64, slip_slope_deg: f64) -> Result<Self, Error> {
        let p = DuneParams {
            min_height,
            slip_slope_deg,
            ..DuneParams::default()
        };
        p.validate()?;
        Ok(p)
    }

    /// The same parameters with another sub-cell crest estimate.
    pub fn with_crest_fit(self, crest_fit: CrestFit) -> Self {
        DuneParams { crest_fit, ..self }
    }

    /// The same parameters counting as dunes only crests whose steep lee drops at least
    /// `fraction` of their height ([`DuneParams::min_slip_drop`]).
    pub fn with_min_slip_drop(self, fraction: f64) -> Self {
        DuneParams {
            min_slip_drop: Some(fraction),
            ..self
        }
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
        if let Some(f) = self.min_slip_drop
            && !(f > 0.0 && f <= 1.0)
        {
            return Err(Error::param("min_slip_drop", f, "in (0, 1]"));
        }
        Ok(())
    }
}

/// The crests of a slice sorted into dunes and superimposed bedforms ([`bedforms_in_slice`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Bedforms {
    /// The dunes, in order of `crest_x`.
    pub dunes: Vec<Dune>,
    /// The crests that are not dunes, in order of `crest_x`: each described among the crests
    /// that were still counted when it was set apart. Its `prominence` is its own relief; its
    /// `height` is to the lowest cell back to the crest upwind of it, which for the first
    /// bedform on a windward side is the interdune trough. Empty unless
    /// [`DuneParams::min_slip_drop`] is set.
    pub superimposed: Vec<Dune>,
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

/// One dune of a slice (see the [module docs](super) for the definitions).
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

/// Detects the dunes of one slice along x (see the [module docs](super) for the definitions).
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
    Ok(bedforms_in_slice(h, dx, periodic, params)?.dunes)
}

/// The crests of one slice sorted into dunes and superimposed bedforms by
/// [`DuneParams::min_slip_drop`]: its dunes are those of [`dunes_in_slice`], and the crests
/// that are not dunes are reported apart (their count, heights and positions; the spacing of
/// consecutive ones is their wavelength).
///
/// ```
/// use dunefield::analysis::{DuneParams, bedforms_in_slice};
/// use ndarray::Array1;
///
/// // A 4 m dune (windward 5°, lee 34°) with a 0.5 m, 6 m long bedform on its windward side.
/// let (up, lee) = (5f64.to_radians().tan(), 34f64.to_radians().tan());
/// let h = Array1::from_shape_fn(200, |i| {
///     let x = 0.5 * (i as f64 + 0.5);
///     let dune = (4.0 - (70.0 - x).max(0.0) * up - (x - 70.0).max(0.0) * lee).max(0.0);
///     let ripple = if (40.0..46.0).contains(&x) {
///         0.5 * (std::f64::consts::PI * (x - 40.0) / 6.0).sin().powi(2)
///     } else {
///         0.0
///     };
///     dune + ripple
/// });
/// let params = DuneParams::default().with_min_slip_drop(0.5);
/// let found = bedforms_in_slice(h.view(), 0.5, false, &params)?;
/// assert_eq!((found.dunes.len(), found.superimposed.len()), (1, 1));
/// assert!((found.dunes[0].height - 4.0).abs() < 0.05);
/// # Ok::<(), dunefield::Error>(())
/// ```
///
/// # Errors
/// As [`dunes_in_slice`].
pub fn bedforms_in_slice(
    h: ArrayView1<'_, f64>,
    dx: f64,
    periodic: bool,
    params: &DuneParams,
) -> Result<Bedforms, Error> {
    params.validate()?;
    slice_dunes(h, dx, periodic, params, 0)
}

/// [`bedforms_in_slice`] of row `row` of a field (the row an error names), `params` validated.
pub(super) fn slice_dunes(
    h: ArrayView1<'_, f64>,
    dx: f64,
    periodic: bool,
    params: &DuneParams,
    row: usize,
) -> Result<Bedforms, Error> {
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
    let mut peaks = peaks(&s, params.min_height);
    let mut superimposed = Vec::new();
    let (mut dunes, mut steep) = describe(&s, &peaks, dx, params);
    if let Some(fraction) = params.min_slip_drop {
        // Set apart the crests whose steep lee drops too little, then describe the rest among
        // themselves, until every crest left is a dune (crests only leave: this ends).
        loop {
            let is_dune =
                |d: &Dune, steep: f64| d.slip_face.is_some() && steep >= fraction * d.height;
            if dunes.iter().zip(&steep).all(|(d, &st)| is_dune(d, st)) {
                break;
            }
            let mut kept = Vec::with_capacity(peaks.len());
            for ((peak, dune), st) in peaks.into_iter().zip(dunes).zip(steep) {
                if is_dune(&dune, st) {
                    kept.push(peak);
                } else {
                    superimposed.push(dune);
                }
            }
            peaks = kept;
            (dunes, steep) = describe(&s, &peaks, dx, params);
        }
    }
    dunes.sort_by(|a, b| a.crest_x.total_cmp(&b.crest_x));
    superimposed.sort_by(|a, b| a.crest_x.total_cmp(&b.crest_x));
    Ok(Bedforms {
        dunes,
        superimposed,
    })
}

/// The dunes of `peaks` (in unrolled order), each with its upwind trough, height and slip face
/// among these crests alone, and the steep drop of each one's lee: the sum of the drops of the
/// faces at least as steep as the slip-face angle between the crest and the downwind trough (a
/// slip face interrupted by a ledge counts whole).
fn describe(s: &Slice<'_>, peaks: &[Peak], dx: f64, params: &DuneParams) -> (Vec<Dune>, Vec<f64>) {
    let (n, g, periodic) = (s.n(), s.g, s.periodic);
    if peaks.is_empty() {
        return (Vec::new(), Vec::new());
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
    let mut steep = Vec::with_capacity(np);
    for (p, peak) in peaks.iter().enumerate() {
        let (pos, crest_h) = crest(s, peak, params.crest_fit);
        let (_, t_pos, t_h) = troughs[p];
        // Downwind trough, unrolled beyond this crest.
        let down = if p + 1 < np {
            troughs[p + 1].0
        } else if periodic {
            troughs[0].0
        } else {
            s.trough(peak.b, n - 1).0
        };
        steep.push(
            (peak.b..down)
                .map(|k| s.lee(k))
                .filter(|&d| d >= tan_th)
                .sum::<f64>(),
        );
        let slip = slip_face(s, peak.b, down, tan_th).map(|(brink, foot)| SlipFace {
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
    (dunes, steep)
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
