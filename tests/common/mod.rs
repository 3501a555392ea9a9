//! Cases and grids shared by several test crates (`mod common;` in each; each uses a part).
#![allow(dead_code)]

use dunefield::State;
use dunefield::surface::BoundaryKind::{self, Open, Periodic};
use dunefield::surface::Grid;

/// Grids that take every boundary and lateral path of the components: a profile open or
/// periodic in x, open y, cyclic y with `ny = 2` and `ny > 2`, periodic x with open y, and two
/// larger periodic fields. `(nx, ny, x boundary, y boundary)`, dx = dy = 1 m.
pub const GRIDS: [(usize, usize, BoundaryKind, BoundaryKind); 8] = [
    (100, 1, Open, Periodic),
    (97, 1, Periodic, Periodic),
    (48, 30, Open, Open),
    (45, 14, Periodic, Periodic),
    (40, 2, Periodic, Periodic),
    (40, 9, Periodic, Open),
    (60, 70, Periodic, Periodic),
    (64, 80, Periodic, Periodic),
];

/// The grid of a [`GRIDS`] entry and a 2 m Gaussian hill (width 5 m) centred at (20 m, 5 m) on
/// a 1 m sand bed over it.
pub fn hill((nx, ny, bx, by): (usize, usize, BoundaryKind, BoundaryKind)) -> (Grid, State) {
    let grid = Grid::new(nx, ny, 1.0, 1.0, bx, by).unwrap();
    let state = State::flat(&grid, 1.0)
        .unwrap()
        .with_hill(20.0, 5.0, 2.0, 5.0)
        .unwrap();
    (grid, state)
}

/// A grid of `nx × ny` cells of 1 m, periodic on both axes.
pub fn periodic(nx: usize, ny: usize) -> Grid {
    Grid::new(nx, ny, 1.0, 1.0, Periodic, Periodic).unwrap()
}
