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
//! Cell `i` of a slice has its centre at `x = (i + ½) dx` (as [`Grid::x`](crate::surface::Grid::x)); positions are in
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
//! - **Dunes and superimposed bedforms**: by default every crest is a dune. With
//!   [`DuneParams::min_slip_drop`] `= Some(f)` a crest is a dune only if it has a slip face
//!   and its lee drops at least `f` times its height over faces as steep as the slip-face
//!   angle; the other crests (bedforms riding on the windward
//!   sides, young hills without a slip face) are set apart as *superimposed bedforms*
//!   ([`bedforms_in_slice`], [`FieldStats::superimposed`]), and troughs, heights and spacings
//!   are those between the dunes alone. A prominence threshold alone counts more crests on a
//!   finer grid, which resolves more small bedforms; the slip-face rule does not.
//! - **Spacing**: the crest-to-crest distances between consecutive dunes of a slice
//!   ([`spacings`]); on a periodic slice there are as many spacings as dunes (the last wraps to
//!   the first) and they sum to `L`.
//! - **Migration**: [`track()`] matches each crest of a later snapshot to the crest of the earlier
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

// Dune statistics of a whole field, row by row.
mod field;
// Least-squares fit of Bagnold's law v = Φ / (h + C).
mod fit;
// The crests' orientation from the power spectrum of the relief.
mod orientation;
// Migration by the least-squares shift of a stretch of profile.
mod shift;
// Dune identification in one slice: crests, troughs, brinks, slip faces; crest spacing.
mod slice;
// Migration by tracking crests between two snapshots.
mod track;

pub use field::{FieldStats, analyse};
pub use fit::{BagnoldFit, bagnold_fit};
pub use orientation::{Orientation, crest_orientation};
pub use shift::profile_shift;
pub use slice::{
    Bedforms, CrestFit, Dune, DuneParams, SlipFace, bedforms_in_slice, dunes_in_slice, spacings,
};
pub use track::{TrackParams, Tracked, TrackedInRow, migration, track};
