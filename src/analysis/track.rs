//! Migration by tracking crests between two snapshots: each crest of the later one matched to
//! the crest of the earlier one nearest upwind of it.

use ndarray::ArrayRef2;

use super::field::analyse;
use super::slice::{Dune, DuneParams};
use crate::error::{Error, non_negative, positive};
use crate::surface::Grid;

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
