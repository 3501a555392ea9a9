//! The orientation of a field's crests from the power spectrum of its relief.

use ndarray::ArrayRef2;
use num_complex::Complex64;
use rustfft::FftPlanner;

use crate::error::Error;
use crate::state::{Grid, check_finite, check_shape};

/// The dominant orientation of the crests of a relief ([`crest_orientation`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orientation {
    /// Direction of the crests' normal, degrees from +x towards +y, in `(−90, 90]`: 0 for crests
    /// along y (transverse to a wind along x), 90 for crests along x.
    pub normal_deg: f64,
    /// How well the power agrees on that direction, `|Σ P e^{2iβ}| / Σ P` over the modes
    /// (β the direction of a mode's wavevector, P its power): 1 for a relief of parallel
    /// crests, 0 for one with no preferred direction.
    pub coherence: f64,
    /// Power-weighted mean wavelength `Σ P λ / Σ P` of the modes, m.
    pub wavelength: f64,
}

/// The crest orientation of the relief `h` on `grid` (the axes taken as periodic, whatever
/// their kind): the power-weighted mean direction of the wavevectors of the 2-D discrete
/// Fourier transform of `h − mean(h)`, averaged as doubled angles (a wavevector and its
/// opposite, or a crest normal and its reverse, are one direction). A single Fourier mode of
/// wavevector `(kx, ky)` gives `atan(ky / kx)` exactly.
///
/// Allocates (plans and a transform of the grid's size): for analysis, not the step loop.
///
/// # Errors
/// [`Error::ShapeMismatch`], [`Error::NonFinite`]; [`Error::BadParameter`] for a flat relief
/// (no power).
///
/// ```
/// use dunefield::analysis::crest_orientation;
/// use dunefield::surface::{BoundaryKind, Grid};
/// use ndarray::Array2;
///
/// // Crests whose normal points along (2, 1) on a 64 m periodic square.
/// let p = BoundaryKind::Periodic;
/// let grid = Grid::new(64, 64, 1.0, 1.0, p, p)?;
/// let k = 2.0 * std::f64::consts::PI / 64.0;
/// let h = Array2::from_shape_fn(grid.shape(), |(j, i)| (k * (2.0 * i as f64 + j as f64)).sin());
/// let o = crest_orientation(&h, &grid)?;
/// assert!((o.normal_deg - 0.5f64.atan().to_degrees()).abs() < 1e-9);
/// assert!((o.coherence - 1.0).abs() < 1e-12);
/// # Ok::<(), dunefield::Error>(())
/// ```
pub fn crest_orientation(h: &ArrayRef2<f64>, grid: &Grid) -> Result<Orientation, Error> {
    check_shape("h", h, grid.shape())?;
    check_finite("h", h)?;
    let (ny, nx) = grid.shape();
    let mean = h.sum() / grid.cells() as f64;
    let mut data: Vec<Complex64> = h.iter().map(|&v| Complex64::new(v - mean, 0.0)).collect();
    let mut planner = FftPlanner::new();
    // Rows (x), then columns (y).
    let fft_x = planner.plan_fft_forward(nx);
    for row in data.chunks_exact_mut(nx) {
        fft_x.process(row);
    }
    let fft_y = planner.plan_fft_forward(ny);
    let mut column = vec![Complex64::new(0.0, 0.0); ny];
    for i in 0..nx {
        for (j, c) in column.iter_mut().enumerate() {
            *c = data[j * nx + i];
        }
        fft_y.process(&mut column);
        for (j, c) in column.iter().enumerate() {
            data[j * nx + i] = *c;
        }
    }
    let two_pi = 2.0 * std::f64::consts::PI;
    // Signed wavenumber of index m of n points spaced d.
    let wavenumber = |m: usize, n: usize, d: f64| {
        let m = if m <= n / 2 {
            m as f64
        } else {
            m as f64 - n as f64
        };
        two_pi * m / (n as f64 * d)
    };
    let (mut total, mut c2, mut s2, mut lambda) = (0.0, 0.0, 0.0, 0.0);
    for j in 0..ny {
        let ky = wavenumber(j, ny, grid.dy());
        for i in 0..nx {
            let kx = wavenumber(i, nx, grid.dx());
            let k2 = kx * kx + ky * ky;
            if k2 == 0.0 {
                continue;
            }
            let p = data[j * nx + i].norm_sqr();
            // cos 2β, sin 2β of the wavevector's direction β.
            c2 += p * (kx * kx - ky * ky) / k2;
            s2 += p * 2.0 * kx * ky / k2;
            lambda += p * two_pi / k2.sqrt();
            total += p;
        }
    }
    if total <= 0.0 || total.is_nan() {
        return Err(Error::param("h", 0.0, "a relief that is not flat"));
    }
    let normal = 0.5 * s2.atan2(c2);
    let mut normal_deg = normal.to_degrees();
    if normal_deg <= -90.0 {
        normal_deg += 180.0;
    }
    Ok(Orientation {
        normal_deg,
        coherence: c2.hypot(s2) / total,
        wavelength: lambda / total,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::BoundaryKind;
    use ndarray::Array2;

    fn grid(nx: usize, ny: usize, dx: f64, dy: f64) -> Grid {
        let p = BoundaryKind::Periodic;
        Grid::new(nx, ny, dx, dy, p, p).unwrap()
    }

    #[test]
    fn a_single_mode_gives_its_wavevector_direction() {
        // Modes (mx, my) on a 48 × 32 grid of 1 × 1.5 m cells: direction atan(ky / kx).
        let g = grid(48, 32, 1.0, 1.5);
        for (mx, my) in [(1, 0), (0, 1), (3, 2), (2, -3), (-1, 4)] {
            let (kx, ky) = (
                2.0 * std::f64::consts::PI * mx as f64 / 48.0,
                2.0 * std::f64::consts::PI * my as f64 / 48.0,
            );
            let h = Array2::from_shape_fn(g.shape(), |(j, i)| {
                2.0 + (kx * (i as f64 + 0.5) + ky * 1.5 * (j as f64 + 0.5) + 0.3).cos()
            });
            let o = crest_orientation(&h, &g).unwrap();
            let mut want = ky.atan2(kx).to_degrees();
            if want > 90.0 {
                want -= 180.0;
            } else if want <= -90.0 {
                want += 180.0;
            }
            assert!(
                (o.normal_deg - want).abs() < 1e-9,
                "{mx},{my}: {} vs {want}",
                o.normal_deg
            );
            assert!((o.coherence - 1.0).abs() < 1e-12);
            let lambda = 2.0 * std::f64::consts::PI / kx.hypot(ky);
            assert!((o.wavelength - lambda).abs() < 1e-9 * lambda);
        }
    }

    #[test]
    fn crossed_modes_of_equal_power_have_no_coherence_and_unequal_ones_the_stronger_direction() {
        let g = grid(64, 64, 1.0, 1.0);
        let k = 2.0 * std::f64::consts::PI / 64.0;
        let cross = |a: f64, b: f64| {
            Array2::from_shape_fn(g.shape(), |(j, i)| {
                a * (4.0 * k * i as f64).sin() + b * (4.0 * k * j as f64).sin()
            })
        };
        let even = crest_orientation(&cross(1.0, 1.0), &g).unwrap();
        assert!(even.coherence < 1e-12, "{}", even.coherence);
        // Powers 4 : 1 along x and y: coherence (4 − 1)/(4 + 1), direction x.
        let uneven = crest_orientation(&cross(2.0, 1.0), &g).unwrap();
        assert!(uneven.normal_deg.abs() < 1e-9);
        assert!((uneven.coherence - 0.6).abs() < 1e-12);
    }

    #[test]
    fn a_flat_relief_is_an_error() {
        let g = grid(8, 8, 1.0, 1.0);
        assert!(crest_orientation(&Array2::from_elem(g.shape(), 1.0), &g).is_err());
    }
}
