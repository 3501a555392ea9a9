//! The transfer functions of the shear perturbation on the transform grid: filled from the
//! kernel for the wind's direction ([`fill_transfer`]), and refilled when `L` follows the
//! surface's strongest mode ([`follow_mode`]).

use num_complex::Complex64;

use super::{Filter, Kernel, ShearParams};
use crate::error::Error;
use crate::state::Grid;

/// Signed angular wavenumber of FFT bin `m` of a length-`n` transform with spacing `d`.
pub(super) fn wavenumber(m: usize, n: usize, d: f64) -> f64 {
    let signed = if m <= n / 2 {
        m as f64
    } else {
        m as f64 - n as f64
    };
    2.0 * std::f64::consts::PI * signed / (n as f64 * d)
}

/// Fills the transfer functions of τx', τy' (transposed layout `[m · nyp + n]`) from `kernel`
/// for a wind blowing towards `direction` (rad from +x towards +y), averaged over the two signs
/// of a Nyquist wavenumber, with the filter and `1 / (nxp nyp)` folded in.
///
/// The kernel is evaluated at the wavenumber in the wind's frame, `k∥ = k·ŵ`, `k⊥ = k·ŵ⊥`
/// (`ŵ = (cos θ, sin θ)`, `ŵ⊥ = (−sin θ, cos θ)`), and the stress perturbation along and
/// across the wind is turned back into x and y: `T_x = cos θ T∥ − sin θ T⊥`, `T_y = sin θ T∥ + cos θ T⊥`. The filter
/// acts on `(kx, ky)` (the grid's modes) whatever the wind.
///
/// Returns whether every τy' transfer is zero (±0), as on a profile with the wind along x:
/// then τy' is zero and its inverse transform can be skipped.
#[allow(clippy::too_many_arguments)]
pub(super) fn fill_transfer(
    tx: &mut [Complex64],
    ty: &mut [Complex64],
    kernel: &Kernel,
    filter: &Filter,
    grid: &Grid,
    nxp: usize,
    nyp: usize,
    direction: f64,
) -> bool {
    let (s_dir, c_dir) = direction.sin_cos();
    let (dx, dy) = (grid.dx(), grid.dy());
    let norm = 1.0 / (nxp as f64 * nyp as f64);
    for m in 0..nxp / 2 + 1 {
        let kx = wavenumber(m, nxp, dx);
        let x_nyquist = nxp.is_multiple_of(2) && m == nxp / 2;
        for n in 0..nyp {
            let ky = wavenumber(n, nyp, dy);
            let y_nyquist = nyp.is_multiple_of(2) && n == nyp / 2;
            let xs: &[f64] = if x_nyquist { &[1.0, -1.0] } else { &[1.0] };
            let ys: &[f64] = if y_nyquist { &[1.0, -1.0] } else { &[1.0] };
            let (mut sx, mut sy) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
            for &a in xs {
                for &b in ys {
                    let (qx, qy) = (a * kx, b * ky);
                    let along = c_dir * qx + s_dir * qy;
                    let across = c_dir * qy - s_dir * qx;
                    let (t_along, t_across) = kernel.eval(along, across);
                    sx += t_along * c_dir - t_across * s_dir;
                    sy += t_along * s_dir + t_across * c_dir;
                }
            }
            let w = norm * filter.factor(kx, ky, dx, dy) / (xs.len() * ys.len()) as f64;
            tx[m * nyp + n] = sx * w;
            ty[m * nyp + n] = sy * w;
        }
    }
    ty.iter().all(|c| c.re == 0.0 && c.im == 0.0)
}

/// With [`ShearParams::l_from_mode`]: the strongest mode along the wind of the row spectra in
/// `spec` (transposed, `[m · nyp + n]`, rows `n < ny`), `kx ≠ 0`, the first of equal ones,
/// gives `L = max(l_char, f λ)`; if that is not the `L` of `kernel`, rebuilds it and refills the
/// transfer functions. Does nothing on a surface without a `kx ≠ 0` mode (a flat bed).
/// `ty_zero` is set as [`fill_transfer`] returns it when the transfer functions are refilled.
#[allow(clippy::too_many_arguments)]
pub(super) fn follow_mode(
    spec: &[Complex64],
    ny: usize,
    kernel: &mut Kernel,
    tx: &mut [Complex64],
    ty: &mut [Complex64],
    params: &ShearParams,
    grid: &Grid,
    nxp: usize,
    nyp: usize,
    direction: f64,
    ty_zero: &mut bool,
) -> Result<(), Error> {
    let Some(f) = params.l_from_mode else {
        return Ok(());
    };
    let (mut best, mut best_power) = (0, 0.0);
    for (m, col) in spec.chunks_exact(nyp).enumerate().skip(1) {
        let power: f64 = col[..ny].iter().map(|c| c.norm_sqr()).sum();
        if power > best_power {
            (best, best_power) = (m, power);
        }
    }
    if best == 0 {
        return Ok(());
    }
    let l_char = params.l_char.max(f * nxp as f64 * grid.dx() / best as f64);
    if l_char != kernel.l_char() {
        *kernel = Kernel::new(&ShearParams { l_char, ..*params })?;
        *ty_zero = fill_transfer(tx, ty, kernel, &params.filter, grid, nxp, nyp, direction);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::shear::{ShearParams, WengFourier};
    use crate::surface::BoundaryKind::{Open, Periodic};
    use crate::surface::{Grid, State, Wind};

    /// On a profile with the wind along x every τy' transfer is zero: the stresses computed
    /// without its inverse transform are those computed with it, bit for bit. A wind turned
    /// off the axis has a τy'.
    #[test]
    fn a_profile_along_x_has_no_lateral_stress_to_transform() {
        for x in [Open, Periodic] {
            let grid = Grid::profile(200, 1.0, x).unwrap();
            let s = State::flat(&grid, 1.0)
                .unwrap()
                .with_hill(80.0, 0.0, 2.0, 15.0)
                .unwrap();
            let mut fast = WengFourier::new(&grid, ShearParams::default()).unwrap();
            assert!(fast.ty_zero, "{x:?}");
            let mut full = fast.clone();
            full.ty_zero = false;
            let wind = Wind::along_x(0.45).unwrap();
            let (mut a, mut b) = (s.clone(), s.clone());
            fast.shear_towards(&s.h, &s.bubble, wind, &mut a.tau_x, &mut a.tau_y)
                .unwrap();
            full.shear_towards(&s.h, &s.bubble, wind, &mut b.tau_x, &mut b.tau_y)
                .unwrap();
            let bits = |v: &ndarray::Array2<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.tau_x), bits(&b.tau_x));
            assert_eq!(bits(&a.tau_y), bits(&b.tau_y));
            assert!(a.tau_x.iter().any(|&t| (t - a.tau_x[[0, 0]]).abs() > 1e-3));
            let turned = Wind {
                direction: 0.3,
                ..wind
            };
            fast.shear_towards(&s.h, &s.bubble, turned, &mut a.tau_x, &mut a.tau_y)
                .unwrap();
            assert!(!fast.ty_zero, "{x:?}");
            let mean = a.tau_y.mean().unwrap();
            assert!(a.tau_y.iter().any(|&t| (t - mean).abs() > 1e-3), "{x:?}");
        }
    }
}
