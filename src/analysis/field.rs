//! Dune statistics of a whole field, slice by slice.

use ndarray::ArrayRef2;

use super::slice::{Dune, DuneParams, slice_dunes, spacings};
use crate::error::Error;
use crate::surface::{Grid, check_finite, check_shape};

/// Dune statistics of a whole field, slice by slice (rows `j`).
#[derive(Debug, Clone, PartialEq)]
pub struct FieldStats {
    /// The dunes of each row `j`, in order of `crest_x`.
    pub slices: Vec<Vec<Dune>>,
    /// The superimposed bedforms of each row (crests that are not dunes by
    /// [`DuneParams::min_slip_drop`]; empty without it), in order of `crest_x`.
    pub superimposed: Vec<Vec<Dune>>,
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
    let (slices, superimposed): (Vec<_>, Vec<_>) = (0..grid.ny())
        .map(|j| slice_dunes(h.row(j), grid.dx(), periodic, params, j))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .map(|b| (b.dunes, b.superimposed))
        .unzip();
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
        superimposed,
        spacings,
    })
}
