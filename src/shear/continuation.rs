//! The continuation of an open axis into the padding of its transform (module docs of
//! [`super`], *Open axes*): the taper, the weights of the pad cells and rows, the
//! continuation of a row, and the domain's mean slopes (removed first under a turned wind).

use ndarray::ArrayRef2;

/// Taper length of the continuation into the pad, as a fraction of the domain length.
const TAPER_FRACTION: f64 = 0.125;

/// Taper length (m) of the *slope* part of the continuation along an open x axis: the edge
/// slope is continued only this far (at least two cells, at most the value's taper), so a
/// steep edge is joined C¹ without a hill or hollow in the pad (module docs, step 3).
pub const SLOPE_TAPER_LENGTH: f64 = 10.0;

/// [`SLOPE_TAPER_LENGTH`] in cells of `dx`, between two cells and `value_taper` cells.
fn slope_taper_cells(dx: f64, value_taper: f64) -> f64 {
    (SLOPE_TAPER_LENGTH / dx).max(2.0).min(value_taper)
}

/// The taper `W(u) = 1 − 10u³ + 15u⁴ − 6u⁵` on `[0, 1]`, 0 beyond: C² at both ends.
fn taper(u: f64) -> f64 {
    if u >= 1.0 {
        0.0
    } else {
        let u3 = u * u * u;
        1.0 - u3 * (10.0 - 15.0 * u + 6.0 * u * u)
    }
}

/// The weights of the pad cells of an open x axis (`nx` domain cells, transform length `nxp`,
/// spacing `dx`): per pad cell, those of the outlet's value and slope and of the inlet's value
/// and slope ([`continue_row`]).
pub(super) fn x_weights(nx: usize, nxp: usize, dx: f64) -> Vec<[f64; 4]> {
    let t = nx as f64 * TAPER_FRACTION;
    let ts = slope_taper_cells(dx, t);
    let pad = nxp - nx;
    (0..pad)
        .map(|p| {
            let q_out = (p + 1) as f64;
            let q_in = (pad - p) as f64;
            [
                taper(q_out / t),
                q_out * taper(q_out / ts),
                taper(q_in / t),
                -q_in * taper(q_in / ts),
            ]
        })
        .collect()
}

/// The weights of the pad rows of an open y axis (`ny` domain rows, transform length `nyp`):
/// per pad row, those of the last two rows, the first two rows and the lateral mean row.
pub(super) fn y_weights(ny: usize, nyp: usize) -> Vec<[f64; 5]> {
    let t = ny as f64 * TAPER_FRACTION;
    let pad = nyp - ny;
    (0..pad)
        .map(|p| {
            let q_top = (p + 1) as f64;
            let q_bot = (pad - p) as f64;
            let (w_top, w_bot) = (taper(q_top / t), taper(q_bot / t));
            // M + (R[ny-1] − M + (R[ny-1] − R[ny-2]) q_top) W_top
            //   + (R[0] − M − (R[1] − R[0]) q_bot) W_bot,  M the lateral mean row.
            [
                (1.0 + q_top) * w_top,
                -q_top * w_top,
                (1.0 + q_bot) * w_bot,
                -q_bot * w_bot,
                1.0 - w_top - w_bot,
            ]
        })
        .collect()
}

/// Open x: removes from `row[..nx]` the straight line through its first and last cell and
/// continues it into the pad `row[nx..]` with the taper weights `x_taper` (module docs). For a
/// wind along the x axis.
pub(super) fn continue_row(row: &mut [f64], nx: usize, x_taper: &[[f64; 4]]) {
    let first = row[0];
    let ramp = if nx > 1 {
        (row[nx - 1] - first) / (nx - 1) as f64
    } else {
        0.0
    };
    for (i, r) in row[..nx].iter_mut().enumerate() {
        *r -= first + ramp * i as f64;
    }
    let (r_out, s_out, r_in, s_in) = edges(row, nx);
    for (r, w) in row[nx..].iter_mut().zip(x_taper) {
        *r = r_out * w[0] + s_out * w[1] + r_in * w[2] + s_in * w[3];
    }
}

/// Open x, for a wind not along the x axis: continues `row[..nx]` into the pad `row[nx..]`
/// towards the row's mean `N`, with its edge values and slopes tapered by `x_taper`:
/// `N + (r_end − N) W(t / T) + s t W(t / T_s)` (module docs, *Open axes under a turned
/// wind*). A row of constant height continues at that height, so a field that does not depend
/// on x stays x-independent in the pad.
pub(super) fn continue_row_to_mean(row: &mut [f64], nx: usize, x_taper: &[[f64; 4]]) {
    let mean = row[..nx].iter().sum::<f64>() / nx as f64;
    let (r_out, s_out, r_in, s_in) = edges(row, nx);
    for (r, w) in row[nx..].iter_mut().zip(x_taper) {
        *r = mean + (r_out - mean) * w[0] + s_out * w[1] + (r_in - mean) * w[2] + s_in * w[3];
    }
}

/// The outlet's value and slope and the inlet's value and slope of `row[..nx]`.
fn edges(row: &[f64], nx: usize) -> (f64, f64, f64, f64) {
    if nx > 1 {
        (
            row[nx - 1],
            row[nx - 1] - row[nx - 2],
            row[0],
            row[1] - row[0],
        )
    } else {
        (row[0], 0.0, row[0], 0.0)
    }
}

/// The mean slopes (m per cell) of `h` along an open x axis (`open_x`) and an open y axis
/// (`open_y`): the mean over rows of `(h[nx − 1] − h[0]) / (nx − 1)`, and over columns of
/// `(h[ny − 1] − h[0]) / (ny − 1)`; 0 along a periodic axis or a single cell.
pub(super) fn plane_slopes(h: &ArrayRef2<f64>, open_x: bool, open_y: bool) -> (f64, f64) {
    let (ny, nx) = h.dim();
    let x = if open_x && nx > 1 {
        h.rows().into_iter().map(|r| r[nx - 1] - r[0]).sum::<f64>() / (ny * (nx - 1)) as f64
    } else {
        0.0
    };
    let y = if open_y && ny > 1 {
        let (first, last) = (h.row(0), h.row(ny - 1));
        last.iter()
            .zip(first.iter())
            .map(|(a, b)| a - b)
            .sum::<f64>()
            / (nx * (ny - 1)) as f64
    } else {
        0.0
    };
    (x, y)
}
