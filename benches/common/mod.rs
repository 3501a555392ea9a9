//! What the bench targets share: the mature periodic 3-D field of `field_3d`, read from `benches/data/`.

use dunefield::State;
use dunefield::standard::{StandardParams, step_estimate};
use dunefield::surface::{BoundaryKind, Grid};
use ndarray::Array2;

/// The field of the `field_3d` periodic run itself after 8.0 years (`field_3d --setup periodic --years 8`,
/// its `snapshot_4_h.npy`, stored as `benches/data/field_3d_periodic_8yr_h.npy`: three
/// full-width slip faces and small dunes between them, over flat ground at 0), on that run's
/// grid (200 × 200 cells, dx = 2 m, periodic), with its parameters (u* = 0.4 m/s) and its step
/// (the standard estimate, 7.41 h).
pub fn mature_field() -> (State, StandardParams, f64) {
    let grid = Grid::new(
        200,
        200,
        2.0,
        2.0,
        BoundaryKind::Periodic,
        BoundaryKind::Periodic,
    )
    .expect("valid grid");
    let params = StandardParams {
        u_star: 0.4,
        ..StandardParams::default()
    };
    let dt = step_estimate(&grid, &params).expect("estimate").dt;
    let h = read_npy_f64(
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/benches/data/field_3d_periodic_8yr_h.npy"
        ),
        grid.shape(),
    );
    let state = State::from_arrays(&grid, h, Array2::zeros(grid.shape())).expect("valid field");
    (state, params, dt)
}

/// A C-ordered little-endian `f64` array of `shape` from a `.npy` file (format 1.0), read
/// without the `checkpoint` feature.
fn read_npy_f64(path: &str, shape: (usize, usize)) -> Array2<f64> {
    let bytes = std::fs::read(path).expect("bench data file");
    assert_eq!(&bytes[..6], b"\x93NUMPY", "{path}: not a .npy file");
    let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + len]).expect("header");
    let want = format!("'shape': ({}, {})", shape.0, shape.1);
    assert!(
        header.contains("'descr': '<f8'")
            && header.contains("'fortran_order': False")
            && header.contains(&want),
        "{path}: header {header}"
    );
    let data: Vec<f64> = bytes[10 + len..]
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
        .collect();
    Array2::from_shape_vec(shape, data).expect("shape")
}
