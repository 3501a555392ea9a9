//! Migration by the least-squares shift of a stretch of a periodic profile.

use ndarray::{ArrayView1, Axis};

use crate::error::Error;
use crate::surface::check_finite;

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
/// twice its travel at one shear velocity and 0.6 of it at another
/// (`docs/notes/2026-12-time-stepping-log.md` §9); compare snapshots several cells of travel
/// apart. It does not tell dunes apart: keep `max_shift` below half their spacing.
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
