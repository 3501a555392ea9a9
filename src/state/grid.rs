//! The computational grid: cell counts, spacings and the boundary kind of each axis.

use std::fmt;

use crate::error::{Error, positive};

/// The smallest grid spacing accepted, m (1 nm).
pub const MIN_SPACING: f64 = 1e-9;
/// The largest grid spacing accepted, m (1000 km).
pub const MAX_SPACING: f64 = 1e6;

/// What happens at the two ends of an axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "lowercase")
)]
pub enum BoundaryKind {
    /// The axis wraps around: the last cell's downwind neighbour is the first cell. Sand that
    /// leaves one end enters the other; the first and last face are the same face.
    Periodic,
    /// The ends are open: nothing enters except a prescribed influx (set by a boundary plug-in,
    /// zero by default), and what saltation carries across an edge leaves the domain and is
    /// counted as outflux. Avalanches do not cross an open edge.
    Open,
}

impl BoundaryKind {
    /// `true` for [`BoundaryKind::Periodic`].
    pub fn is_periodic(self) -> bool {
        matches!(self, BoundaryKind::Periodic)
    }
}

/// A regular rectangular grid of `nx × ny` cells of size `dx × dy` (m).
///
/// x is the wind direction (the wind blows towards +x), y is lateral. Fields on the grid are
/// `ndarray::Array2<f64>` of shape `(ny, nx)`, indexed `[[j, i]]`, with x the contiguous axis.
/// Cell `(j, i)` has its centre at `((i + ½) dx, (j + ½) dy)`.
///
/// A profile model is simply `ny == 1` (see [`Grid::profile`]): a slice of width `dy` whose
/// volumes are m³ per `dy` of crest length.
///
/// ```
/// use dunefield::surface::{BoundaryKind, Grid};
/// let grid = Grid::new(400, 200, 2.0, 2.0, BoundaryKind::Periodic, BoundaryKind::Open)?;
/// assert_eq!(grid.shape(), (200, 400));
/// assert_eq!(grid.length_x(), 800.0);
/// # Ok::<(), dunefield::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    nx: usize,
    ny: usize,
    dx: f64,
    dy: f64,
    x_boundary: BoundaryKind,
    y_boundary: BoundaryKind,
}

impl Grid {
    /// A grid of `nx × ny` cells of `dx × dy` metres with the given boundary kinds along x and y.
    ///
    /// # Errors
    /// [`Error::ZeroSize`] if `nx` or `ny` is zero; [`Error::BadSpacing`] if a spacing is not
    /// finite or outside [`MIN_SPACING`]`..=`[`MAX_SPACING`] (so that cell areas, volumes and
    /// the surface update's factors stay normal, finite numbers); [`Error::GridTooLarge`] if
    /// the fields of a [`crate::State`] on this grid would exceed the machine's memory (or the
    /// address space). Nothing is allocated.
    pub fn new(
        nx: usize,
        ny: usize,
        dx: f64,
        dy: f64,
        x_boundary: BoundaryKind,
        y_boundary: BoundaryKind,
    ) -> Result<Self, Error> {
        if nx == 0 || ny == 0 {
            return Err(Error::ZeroSize { nx, ny });
        }
        for (name, value) in [("dx", dx), ("dy", dy)] {
            if positive(name, value).is_err() || !(MIN_SPACING..=MAX_SPACING).contains(&value) {
                return Err(Error::BadSpacing { name, value });
            }
        }
        let bytes = super::fields::state_bytes(nx, ny);
        let limit = crate::memory::limit();
        if bytes > limit {
            return Err(Error::GridTooLarge {
                nx,
                ny,
                bytes,
                limit,
            });
        }
        Ok(Grid {
            nx,
            ny,
            dx,
            dy,
            x_boundary,
            y_boundary,
        })
    }

    /// A profile (2-D model, `ny = 1`) of `nx` cells of `dx` metres, one metre wide, with the
    /// given boundary kind along x. The lateral axis is periodic, so no sand crosses it.
    ///
    /// # Errors
    /// As [`Grid::new`].
    pub fn profile(nx: usize, dx: f64, x_boundary: BoundaryKind) -> Result<Self, Error> {
        Grid::new(nx, 1, dx, 1.0, x_boundary, BoundaryKind::Periodic)
    }

    /// Cells along x (the wind direction).
    pub fn nx(&self) -> usize {
        self.nx
    }
    /// Cells along y (lateral).
    pub fn ny(&self) -> usize {
        self.ny
    }
    /// Cell size along x, m.
    pub fn dx(&self) -> f64 {
        self.dx
    }
    /// Cell size along y, m.
    pub fn dy(&self) -> f64 {
        self.dy
    }
    /// Boundary kind of the x axis.
    pub fn x_boundary(&self) -> BoundaryKind {
        self.x_boundary
    }
    /// Boundary kind of the y axis.
    pub fn y_boundary(&self) -> BoundaryKind {
        self.y_boundary
    }
    /// Shape `(ny, nx)` of a cell field.
    pub fn shape(&self) -> (usize, usize) {
        (self.ny, self.nx)
    }

    /// The grid with its axes swapped (x ↔ y, with their spacings and boundary kinds).
    pub(crate) fn transposed(&self) -> Grid {
        Grid {
            nx: self.ny,
            ny: self.nx,
            dx: self.dy,
            dy: self.dx,
            x_boundary: self.y_boundary,
            y_boundary: self.x_boundary,
        }
    }
    /// Shape `(ny, nx + 1)` of the x-face flux field `qx`.
    pub fn x_faces_shape(&self) -> (usize, usize) {
        (self.ny, self.nx + 1)
    }
    /// Shape `(ny + 1, nx)` of the y-face flux field `qy`.
    pub fn y_faces_shape(&self) -> (usize, usize) {
        (self.ny + 1, self.nx)
    }
    /// Number of cells, `nx · ny`.
    pub fn cells(&self) -> usize {
        self.nx * self.ny
    }
    /// Area of one cell, m².
    pub fn cell_area(&self) -> f64 {
        self.dx * self.dy
    }
    /// Domain length along x, `nx · dx`, m.
    pub fn length_x(&self) -> f64 {
        self.nx as f64 * self.dx
    }
    /// Domain width along y, `ny · dy`, m.
    pub fn length_y(&self) -> f64 {
        self.ny as f64 * self.dy
    }
    /// x coordinate of the centre of column `i`, m.
    pub fn x(&self, i: usize) -> f64 {
        (i as f64 + 0.5) * self.dx
    }
    /// y coordinate of the centre of row `j`, m.
    pub fn y(&self, j: usize) -> f64 {
        (j as f64 + 0.5) * self.dy
    }

    /// The column upwind of `i` (`i − 1`): wraps on a periodic x, `None` beyond an open inlet.
    pub fn x_before(&self, i: usize) -> Option<usize> {
        neighbour_before(i, self.nx, self.x_boundary)
    }
    /// The column downwind of `i` (`i + 1`): wraps on a periodic x, `None` beyond an open outlet.
    pub fn x_after(&self, i: usize) -> Option<usize> {
        neighbour_after(i, self.nx, self.x_boundary)
    }
    /// The row below `j` (`j − 1`): wraps on a periodic y, `None` beyond an open edge.
    pub fn y_before(&self, j: usize) -> Option<usize> {
        neighbour_before(j, self.ny, self.y_boundary)
    }
    /// The row above `j` (`j + 1`): wraps on a periodic y, `None` beyond an open edge.
    pub fn y_after(&self, j: usize) -> Option<usize> {
        neighbour_after(j, self.ny, self.y_boundary)
    }

    /// Checks that `found` (a state's grid) is this grid.
    ///
    /// # Errors
    /// [`Error::GridMismatch`] describing both grids.
    pub fn ensure_same(&self, found: &Grid) -> Result<(), Error> {
        if self == found {
            Ok(())
        } else {
            Err(Error::GridMismatch {
                expected: self.to_string(),
                found: found.to_string(),
            })
        }
    }
}

impl fmt::Display for Grid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}x{} cells of {} m x {} m ({:?} in x, {:?} in y)",
            self.nx, self.ny, self.dx, self.dy, self.x_boundary, self.y_boundary
        )
    }
}

fn neighbour_before(k: usize, n: usize, kind: BoundaryKind) -> Option<usize> {
    if k > 0 {
        Some(k - 1)
    } else if kind.is_periodic() {
        Some(n - 1)
    } else {
        None
    }
}

/// Number of faces of an `nx × ny` grid, x faces `(nx + 1) · ny` and y faces `nx · (ny + 1)`
/// (saturating), for the memory estimates of the face fields.
pub(crate) fn faces(nx: usize, ny: usize) -> usize {
    (nx.saturating_add(1))
        .saturating_mul(ny)
        .saturating_add(nx.saturating_mul(ny.saturating_add(1)))
}

fn neighbour_after(k: usize, n: usize, kind: BoundaryKind) -> Option<usize> {
    if k + 1 < n {
        Some(k + 1)
    } else if kind.is_periodic() {
        Some(0)
    } else {
        None
    }
}

/// The serde form of a [`Grid`] (feature `serde`): a case file's `[grid]` and a checkpoint's.
/// [`GridSpec::grid`] checks it.
#[cfg(feature = "serde")]
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// Cells along x (the wind's axis), ≥ 1.
    pub nx: usize,
    /// Cells along y; default 1 (a profile).
    #[serde(default = "one")]
    pub ny: usize,
    /// Cell size along x, m.
    pub dx: f64,
    /// Cell size along y, m; default `dx`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dy: Option<f64>,
    /// Boundary along x: `"periodic"` (default) or `"open"`.
    #[serde(default = "periodic")]
    pub x: BoundaryKind,
    /// Boundary along y: `"periodic"` (default) or `"open"`.
    #[serde(default = "periodic")]
    pub y: BoundaryKind,
}

#[cfg(feature = "serde")]
fn one() -> usize {
    1
}

#[cfg(feature = "serde")]
fn periodic() -> BoundaryKind {
    BoundaryKind::Periodic
}

#[cfg(feature = "serde")]
impl GridSpec {
    /// The grid ([`Grid::new`], `dy` defaulting to `dx`).
    ///
    /// # Errors
    /// As [`Grid::new`].
    pub fn grid(&self) -> Result<Grid, Error> {
        Grid::new(
            self.nx,
            self.ny,
            self.dx,
            self.dy.unwrap_or(self.dx),
            self.x,
            self.y,
        )
    }
}

#[cfg(feature = "serde")]
impl From<&Grid> for GridSpec {
    fn from(g: &Grid) -> Self {
        GridSpec {
            nx: g.nx,
            ny: g.ny,
            dx: g.dx,
            dy: Some(g.dy),
            x: g.x_boundary,
            y: g.y_boundary,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use BoundaryKind::{Open, Periodic};

    #[test]
    fn zero_sizes_are_rejected() {
        assert_eq!(
            Grid::new(0, 4, 1.0, 1.0, Open, Open),
            Err(Error::ZeroSize { nx: 0, ny: 4 })
        );
        assert_eq!(
            Grid::new(4, 0, 1.0, 1.0, Open, Open),
            Err(Error::ZeroSize { nx: 4, ny: 0 })
        );
    }

    #[test]
    fn bad_spacings_are_rejected() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                Grid::new(4, 4, bad, 1.0, Open, Open),
                Err(Error::BadSpacing { name: "dx", .. })
            ));
            assert!(matches!(
                Grid::new(4, 4, 1.0, bad, Open, Open),
                Err(Error::BadSpacing { name: "dy", .. })
            ));
        }
    }

    #[test]
    fn huge_grids_are_rejected_before_allocation() {
        // 2^40 cells of ~90 bytes each exceed any machine's memory and the address space check.
        let err = Grid::new(1 << 20, 1 << 20, 1.0, 1.0, Periodic, Periodic).unwrap_err();
        assert!(matches!(err, Error::GridTooLarge { .. }), "{err}");
        let err = Grid::new(usize::MAX, usize::MAX, 1.0, 1.0, Periodic, Periodic).unwrap_err();
        assert!(matches!(err, Error::GridTooLarge { .. }), "{err}");
    }

    #[test]
    fn geometry_follows_from_sizes() {
        let g = Grid::new(10, 3, 2.0, 0.5, Periodic, Open).unwrap();
        assert_eq!(g.shape(), (3, 10));
        assert_eq!(g.x_faces_shape(), (3, 11));
        assert_eq!(g.y_faces_shape(), (4, 10));
        assert_eq!(g.cell_area(), 1.0);
        assert_eq!(g.length_x(), 20.0);
        assert_eq!(g.length_y(), 1.5);
        assert_eq!(g.x(0), 1.0);
        assert_eq!(g.y(2), 1.25);
        assert_eq!((g.x_before(0), g.x_after(9)), (Some(9), Some(0)));
        assert_eq!(
            (g.y_before(0), g.y_after(2), g.y_after(1)),
            (None, None, Some(2))
        );
        let p = Grid::profile(8, 1.0, Open).unwrap();
        assert_eq!((p.ny(), p.dy(), p.y_boundary()), (1, 1.0, Periodic));
    }
}
