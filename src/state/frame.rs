//! The frame of the favoured axis: the grid mirrored or transposed so that the wind blows
//! within 45° of +x. Components that march or slice along +x (the saltation, the separation
//! bubble) work in this frame and map their results back.
//!
//! A frame is one of four symmetries of a rectangular grid, chosen by the wind's direction θ
//! (rad from +x towards +y):
//!
//! | frame | wind | frame coordinates | grid of the frame |
//! |---|---|---|---|
//! | [`Frame::AlongX`] | `|θ| ≤ 45°` | `(x, y)` | the grid |
//! | [`Frame::AgainstX`] | `|θ| ≥ 135°` | `(−x, y)` (mirrored) | the grid |
//! | [`Frame::AlongY`] | `45° < θ < 135°` | `(y, x)` (transposed) | the transposed grid |
//! | [`Frame::AgainstY`] | `−135° < θ < −45°` | `(−y, x)` | the transposed grid |
//!
//! A field in the frame is the grid's field seen through [`Frame::orient`], which is the same
//! view for cells and for faces (the x faces of the frame are the grid's x faces, or its y faces
//! in a transposed frame). A vector's frame-x component is the grid component along the frame's
//! x axis times [`Frame::sign`]; its frame-y component is the other grid component. Mirror
//! images map onto one another: the frames of `θ` and of `−θ` (or of `π − θ`) see the same
//! field, so a result mapped back is the exact mirror image.

use ndarray::{Array1, Array2, ArrayBase, Axis, Data, Ix2, RawData};

use super::{Grid, Wind};
use crate::error::Error;

/// Whether a turned wind on `grid` needs a second component on the transposed grid: on a
/// grid whose transposed frames cannot be turned in place (not square, or with different
/// spacings or boundary kinds on its axes).
pub(crate) fn turns_by_copy(grid: &Grid) -> bool {
    !Frame::AlongY.in_place(grid)
}

/// The frame of the favoured axis of a wind direction (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Frame {
    /// The grid itself: the wind within 45° of +x.
    AlongX,
    /// The grid mirrored in x: the wind within 45° of −x.
    AgainstX,
    /// The grid transposed: the wind more than 45° from the x axis, towards +y.
    AlongY,
    /// The grid transposed and mirrored in its x: the wind more than 45° from the x axis,
    /// towards −y.
    AgainstY,
}

impl Frame {
    /// The frame of a wind blowing towards `direction` (rad), and the wind's direction in that
    /// frame, within `[−π/4, π/4]`. Exactly `0` where the wind is along an axis.
    pub(crate) fn of(direction: f64) -> (Frame, f64) {
        let (s, c) = direction.sin_cos();
        let quarter = std::f64::consts::FRAC_PI_4;
        // Along an axis the angle in the frame is exactly 0 (not a round-off of cos, sin).
        let (frame, (vx, vy)) = if s.abs() <= c {
            (Frame::AlongX, (c, s))
        } else if s.abs() <= -c {
            (Frame::AgainstX, (-c, s))
        } else if s > 0.0 {
            (Frame::AlongY, (s, c))
        } else {
            (Frame::AgainstY, (-s, c))
        };
        let angle = if direction == 0.0 || vy == 0.0 {
            0.0
        } else {
            vy.atan2(vx).clamp(-quarter, quarter)
        };
        // A wind given along an axis up to round-off of π/2 or π (e.g. 90° in radians).
        let angle = if angle.abs() < 1e-15 { 0.0 } else { angle };
        (frame, angle)
    }

    /// [`Frame::of`] the direction of `wind`.
    ///
    /// # Errors
    /// [`Error::BadParameter`] for a direction that is not finite.
    pub(crate) fn of_wind(wind: &Wind) -> Result<(Frame, f64), Error> {
        if !wind.direction.is_finite() {
            return Err(Error::param("wind.direction", wind.direction, "finite"));
        }
        Ok(Frame::of(wind.direction))
    }

    /// Whether the frame's axes are the grid's axes swapped.
    pub(crate) fn transposes(self) -> bool {
        matches!(self, Frame::AlongY | Frame::AgainstY)
    }

    /// The sign of a vector's frame-x component against the grid component along it.
    pub(crate) fn sign(self) -> f64 {
        match self {
            Frame::AlongX | Frame::AlongY => 1.0,
            Frame::AgainstX | Frame::AgainstY => -1.0,
        }
    }

    /// `a` (a field of cells or of faces of the grid) seen in the frame:
    /// `orient(a)[[j', i']]` is the value at the frame's cell or face `(j', i')`.
    pub(crate) fn orient<S: RawData>(self, mut a: ArrayBase<S, Ix2>) -> ArrayBase<S, Ix2> {
        if self.transposes() {
            a.swap_axes(0, 1);
        }
        if self.sign() < 0.0 {
            a.invert_axis(Axis(1));
        }
        a
    }

    /// Copies the grid's `field` into the frame's `out` (of the frame's shape).
    pub(crate) fn to_frame<T: Copy, S: Data<Elem = T>>(
        self,
        field: &ArrayBase<S, Ix2>,
        out: &mut ndarray::Array2<T>,
    ) {
        out.assign(&self.orient(field.view()));
    }

    /// Copies the frame's `field` back into the grid's `out`.
    pub(crate) fn to_grid<T: Copy>(self, field: &ndarray::Array2<T>, out: &mut ndarray::Array2<T>) {
        self.orient(out.view_mut()).assign(field);
    }

    /// Copies the grid's vector field `(vx, vy)` into the frame's `(out_x, out_y)`.
    pub(crate) fn vector_to_frame(
        self,
        (vx, vy): (&ndarray::Array2<f64>, &ndarray::Array2<f64>),
        (out_x, out_y): (&mut ndarray::Array2<f64>, &mut ndarray::Array2<f64>),
    ) {
        let (along, across) = if self.transposes() {
            (vy, vx)
        } else {
            (vx, vy)
        };
        let sign = self.sign();
        ndarray::Zip::from(&mut *out_x)
            .and(&self.orient(along.view()))
            .for_each(|o, &v| *o = sign * v);
        self.to_frame(across, out_y);
    }

    /// Copies the frame's vector field `(fx, fy)` back into the grid's `(out_x, out_y)`.
    pub(crate) fn vector_to_grid(
        self,
        (fx, fy): (&ndarray::Array2<f64>, &ndarray::Array2<f64>),
        (out_x, out_y): (&mut ndarray::Array2<f64>, &mut ndarray::Array2<f64>),
    ) {
        let (along, across) = if self.transposes() {
            (out_y, out_x)
        } else {
            (out_x, out_y)
        };
        let sign = self.sign();
        ndarray::Zip::from(self.orient(along.view_mut()))
            .and(fx)
            .for_each(|o, &v| *o = sign * v);
        self.to_grid(fy, across);
    }
}

/// The inflows: `inflow` (per row, through the x edge the wind comes from) and `inflow_y` (per
/// column, through the y edge it comes from). In a transposed frame they exchange roles; in a
/// mirrored frame the columns run backwards.
impl Frame {
    /// Copies the grid's inflows `(inflow, inflow_y)` into the frame's.
    pub(crate) fn inflows_to_frame(
        self,
        (ix, iy): (&Array1<f64>, &Array1<f64>),
        (out_x, out_y): (&mut Array1<f64>, &mut Array1<f64>),
    ) {
        let (x, y) = if self.transposes() {
            (iy, ix)
        } else {
            (ix, iy)
        };
        out_x.assign(x);
        if self.sign() < 0.0 {
            out_y.assign(&y.slice(ndarray::s![..;-1]));
        } else {
            out_y.assign(y);
        }
    }

    /// Turns the grid's inflows into the frame's in place (of equal length if the frame
    /// transposes).
    pub(crate) fn turn_inflows(self, ix: &mut Array1<f64>, iy: &mut Array1<f64>) {
        if self.transposes() {
            std::mem::swap(ix, iy);
        }
        if self.sign() < 0.0 {
            reverse(iy);
        }
    }

    /// The inverse of [`Frame::turn_inflows`].
    pub(crate) fn unturn_inflows(self, ix: &mut Array1<f64>, iy: &mut Array1<f64>) {
        if self.sign() < 0.0 {
            reverse(iy);
        }
        if self.transposes() {
            std::mem::swap(ix, iy);
        }
    }
}

/// Reverses `a` in place.
fn reverse(a: &mut Array1<f64>) {
    let n = a.len();
    for k in 0..n / 2 {
        a.swap(k, n - 1 - k);
    }
}

/// In place, on a grid whose frame is the grid itself (every frame on a square grid with equal
/// spacings and boundary kinds; the mirrored frame on any grid): the maps of
/// [`Frame::to_frame`] and [`Frame::vector_to_frame`] and their inverses, without a second
/// field. Exact: values are moved, and a sign flipped.
impl Frame {
    /// Whether fields on `grid` can be turned into this frame in place.
    pub(crate) fn in_place(self, grid: &Grid) -> bool {
        !self.transposes()
            || (grid.nx() == grid.ny()
                && grid.dx() == grid.dy()
                && grid.x_boundary() == grid.y_boundary())
    }

    /// Turns the grid's cell field `a` into the frame's, in place (`a` square if the frame
    /// transposes).
    pub(crate) fn turn<T>(self, a: &mut Array2<T>) {
        if self.transposes() {
            transpose_square(a);
        }
        if self.sign() < 0.0 {
            reverse_rows(a);
        }
    }

    /// The inverse of [`Frame::turn`]: the frame's cell field back into the grid's.
    pub(crate) fn unturn<T>(self, a: &mut Array2<T>) {
        if self.sign() < 0.0 {
            reverse_rows(a);
        }
        if self.transposes() {
            transpose_square(a);
        }
    }

    /// Turns the grid's vector field `(vx, vy)` (cells, or the x and y faces) into the
    /// frame's, in place.
    pub(crate) fn turn_vector(self, vx: &mut Array2<f64>, vy: &mut Array2<f64>) {
        if self.transposes() {
            transpose_swap(vx, vy);
        }
        if self.sign() < 0.0 {
            reverse_rows(vx);
            reverse_rows(vy);
            vx.mapv_inplace(|v| -v);
        }
    }

    /// The inverse of [`Frame::turn_vector`].
    pub(crate) fn unturn_vector(self, vx: &mut Array2<f64>, vy: &mut Array2<f64>) {
        if self.sign() < 0.0 {
            vx.mapv_inplace(|v| -v);
            reverse_rows(vx);
            reverse_rows(vy);
        }
        if self.transposes() {
            transpose_swap(vx, vy);
        }
    }
}

/// Transposes the square `a` in place.
fn transpose_square<T>(a: &mut Array2<T>) {
    let n = a.nrows();
    for j in 0..n {
        for i in j + 1..n {
            a.swap([j, i], [i, j]);
        }
    }
}

/// Reverses every row of `a` in place.
fn reverse_rows<T>(a: &mut Array2<T>) {
    for mut row in a.rows_mut() {
        let n = row.len();
        for i in 0..n / 2 {
            row.swap(i, n - 1 - i);
        }
    }
}

/// Exchanges `a[[j, i]]` with `b[[i, j]]` for every cell of `a` (`b` of the transposed shape):
/// afterwards `a` holds the transpose of the old `b`, and `b` that of the old `a`.
fn transpose_swap(a: &mut Array2<f64>, b: &mut Array2<f64>) {
    debug_assert_eq!(a.dim(), (b.ncols(), b.nrows()));
    for ((j, i), v) in a.indexed_iter_mut() {
        std::mem::swap(v, &mut b[[i, j]]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::BoundaryKind;
    use ndarray::Array2;

    const DEG: f64 = std::f64::consts::PI / 180.0;

    #[test]
    fn the_frame_of_a_direction_brings_the_wind_within_45_degrees_of_x() {
        for (deg, frame, angle) in [
            (0.0, Frame::AlongX, 0.0),
            (30.0, Frame::AlongX, 30.0),
            (-30.0, Frame::AlongX, -30.0),
            (45.0, Frame::AlongX, 45.0),
            (90.0, Frame::AlongY, 0.0),
            (100.0, Frame::AlongY, -10.0),
            (80.0, Frame::AlongY, 10.0),
            (180.0, Frame::AgainstX, 0.0),
            (170.0, Frame::AgainstX, 10.0),
            (-170.0, Frame::AgainstX, -10.0),
            (-90.0, Frame::AgainstY, 0.0),
            (-100.0, Frame::AgainstY, -10.0),
            (270.0, Frame::AgainstY, 0.0),
        ] {
            let (f, a) = Frame::of(deg * DEG);
            assert_eq!(f, frame, "{deg}°");
            assert!((a - angle * DEG).abs() < 1e-12, "{deg}°: {a}");
        }
        // Along an axis the frame's angle is exactly zero.
        assert_eq!(Frame::of(std::f64::consts::FRAC_PI_2).1, 0.0);
        assert_eq!(Frame::of(std::f64::consts::PI).1, 0.0);
        // Mirror images in y share a frame's view (the transposed frames) or mirror it.
        for deg in [20.0, 100.0, 160.0] {
            let (fa, a) = Frame::of(deg * DEG);
            let (fb, b) = Frame::of(-deg * DEG);
            if fa.transposes() {
                assert_eq!((fa, fb, a), (Frame::AlongY, Frame::AgainstY, b));
            } else {
                assert_eq!((fa, a), (fb, -b));
            }
        }
    }

    #[test]
    fn cells_faces_and_vectors_map_into_the_frame_and_back() {
        let (p, o) = (BoundaryKind::Periodic, BoundaryKind::Open);
        check_maps(Grid::new(5, 3, 1.0, 2.0, p, o).unwrap());
        // Square: every frame also in place.
        let square = Grid::new(4, 4, 1.0, 1.0, p, p).unwrap();
        assert!(Frame::AgainstY.in_place(&square) && Frame::AlongY.in_place(&square));
        check_maps(square);
    }

    fn check_maps(grid: Grid) {
        let cells = Array2::from_shape_fn(grid.shape(), |(j, i)| (10 * j + i) as f64);
        let vy = Array2::from_shape_fn(grid.shape(), |(j, i)| -((10 * j + i) as f64) - 0.5);
        for frame in [
            Frame::AlongX,
            Frame::AgainstX,
            Frame::AlongY,
            Frame::AgainstY,
        ] {
            let fg = if frame.transposes() {
                grid.transposed()
            } else {
                grid
            };
            let mut f = Array2::zeros(fg.shape());
            frame.to_frame(&cells, &mut f);
            // The frame's cell (j', i') is the grid's cell at the mapped position.
            let (ny, nx) = grid.shape();
            for ((jp, ip), &v) in f.indexed_iter() {
                let (j, i) = match frame {
                    Frame::AlongX => (jp, ip),
                    Frame::AgainstX => (jp, nx - 1 - ip),
                    Frame::AlongY => (ip, jp),
                    Frame::AgainstY => (ny - 1 - ip, jp),
                };
                assert_eq!(v, cells[[j, i]], "{frame:?}");
            }
            let mut back = Array2::zeros(grid.shape());
            frame.to_grid(&f, &mut back);
            assert_eq!(back, cells);
            if frame.in_place(&grid) {
                let mut turned = cells.clone();
                frame.turn(&mut turned);
                assert_eq!(turned, f, "{frame:?} in place");
                frame.unturn(&mut turned);
                assert_eq!(turned, cells, "{frame:?} back in place");
            }
            // Faces: the frame's x faces are the grid's x (or y) faces, reversed when mirrored.
            let qx = Array2::from_shape_fn(grid.x_faces_shape(), |(j, i)| (10 * j + i) as f64);
            let qy = Array2::from_shape_fn(grid.y_faces_shape(), |(j, i)| (10 * j + i) as f64);
            let (fxs, fys) = (fg.x_faces_shape(), fg.y_faces_shape());
            let (mut fx, mut fy) = (Array2::zeros(fxs), Array2::zeros(fys));
            frame.vector_to_frame((&qx, &qy), (&mut fx, &mut fy));
            let (mut bx, mut by) = (
                Array2::zeros(grid.x_faces_shape()),
                Array2::zeros(grid.y_faces_shape()),
            );
            frame.vector_to_grid((&fx, &fy), (&mut bx, &mut by));
            assert_eq!((&bx, &by), (&qx, &qy), "{frame:?}");
            if frame.in_place(&grid) {
                let (mut ix, mut iy) = (qx.clone(), qy.clone());
                frame.turn_vector(&mut ix, &mut iy);
                assert_eq!((&ix, &iy), (&fx, &fy), "{frame:?} in place");
                frame.unturn_vector(&mut ix, &mut iy);
                assert_eq!((&ix, &iy), (&qx, &qy), "{frame:?} back in place");
            }
            // A vector of cells: the frame-x component is the component along the frame's x.
            let (mut fx, mut fy) = (Array2::zeros(fg.shape()), Array2::zeros(fg.shape()));
            frame.vector_to_frame((&cells, &vy), (&mut fx, &mut fy));
            let (s, c) = match frame {
                Frame::AlongX => (cells[[1, 0]], vy[[1, 0]]),
                Frame::AgainstX => (-cells[[1, nx - 1]], vy[[1, nx - 1]]),
                Frame::AlongY => (vy[[0, 1]], cells[[0, 1]]),
                Frame::AgainstY => (-vy[[ny - 1, 1]], cells[[ny - 1, 1]]),
            };
            let (jp, ip) = match frame {
                Frame::AlongX | Frame::AgainstX => (1, 0),
                Frame::AlongY | Frame::AgainstY => (1, 0),
            };
            assert_eq!((fx[[jp, ip]], fy[[jp, ip]]), (s, c), "{frame:?}");
        }
    }
}
