//! Tests of `shear::WengFourier` (`docs/model.md`, "Shear stress"). Every expected value is derived
//! independently of the FFT code: the layer heights by bisection, the stress by the closed form of
//! the seed formula or by a direct (slow) discrete Fourier transform.

use std::f64::consts::PI;

use dunefield::State;
use dunefield::shear::{Kernel, ShearParams, WengFourier, kernel, layer_heights};
use dunefield::surface::{BoundaryKind, BoundaryKind::Open, BoundaryKind::Periodic, Grid};
use ndarray::Array2;
use num_complex::Complex64;

const GAMMA_E: f64 = 0.5772156649;

/// Root of an increasing function by plain bisection (the independent oracle of the layers).
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    for _ in 0..2000 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The seed formula of the shear stress, written out here from `docs/model.md`, with the long-wave
/// rule (in-phase factor held at zero) and kx = 0 → 0. Layer heights by bisection.
struct Seed {
    l_char: f64,
    ln_l: f64,
    amp: f64,
}

impl Seed {
    fn new(p: &ShearParams) -> Seed {
        let (z0, l_char, kappa) = (p.z0, p.l_char, p.kappa);
        let l = bisect(
            |l| l * (l / z0).ln() - 2.0 * kappa * kappa * l_char,
            z0,
            1e3 * l_char,
        );
        let hm = bisect(|h| h * (h / z0).ln().sqrt() - l_char, z0, 1e3 * l_char);
        let u = (l / z0).ln() / (hm / z0).ln();
        Seed {
            l_char,
            ln_l: (l / z0).ln(),
            amp: 2.0 / (u * u),
        }
    }
    fn t(&self, kx: f64, ky: f64) -> (Complex64, Complex64) {
        if kx == 0.0 {
            return (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
        }
        let k = (kx * kx + ky * ky).sqrt();
        let a = 1.0 + (2.0 * (self.l_char * kx.abs()).ln() + 4.0 * GAMMA_E + 1.0) / self.ln_l;
        let b = kx.signum() * PI / self.ln_l;
        (
            Complex64::new(a.max(0.0), b) * (kx * kx / k * self.amp),
            Complex64::new(kx * ky / k * self.amp, 0.0),
        )
    }
}

/// τ' = T ĥ by a direct double DFT on a periodic box, Nyquist bins averaged over both signs
/// (a real Nyquist mode is the equal sum of e^{+ikN x} and e^{−ikN x}). O((nx ny)²).
fn oracle(h: &Array2<f64>, dx: f64, dy: f64, seed: &Seed) -> (Array2<f64>, Array2<f64>) {
    let (ny, nx) = h.dim();
    let kw = |m: usize, n: usize, d: f64| {
        let s = if m <= n / 2 {
            m as f64
        } else {
            m as f64 - n as f64
        };
        2.0 * PI * s / (n as f64 * d)
    };
    let mut hat = Array2::<Complex64>::zeros((ny, nx));
    for n in 0..ny {
        for m in 0..nx {
            let mut s = Complex64::new(0.0, 0.0);
            for j in 0..ny {
                for i in 0..nx {
                    let ph = -2.0
                        * PI
                        * (m as f64 * i as f64 / nx as f64 + n as f64 * j as f64 / ny as f64);
                    s += Complex64::from_polar(h[[j, i]], ph);
                }
            }
            hat[[n, m]] = s / (nx * ny) as f64;
        }
    }
    let mut tx = Array2::<Complex64>::zeros((ny, nx));
    let mut ty = Array2::<Complex64>::zeros((ny, nx));
    for n in 0..ny {
        for m in 0..nx {
            let xs: &[f64] = if nx % 2 == 0 && m == nx / 2 {
                &[1.0, -1.0]
            } else {
                &[1.0]
            };
            let ys: &[f64] = if ny % 2 == 0 && n == ny / 2 {
                &[1.0, -1.0]
            } else {
                &[1.0]
            };
            let (kx, ky) = (kw(m, nx, dx), kw(n, ny, dy));
            let mut a = Complex64::new(0.0, 0.0);
            let mut b = Complex64::new(0.0, 0.0);
            for &sx in xs {
                for &sy in ys {
                    let (p, q) = seed.t(sx * kx, sy * ky);
                    a += p;
                    b += q;
                }
            }
            let w = (xs.len() * ys.len()) as f64;
            tx[[n, m]] = a / w * hat[[n, m]];
            ty[[n, m]] = b / w * hat[[n, m]];
        }
    }
    let mut px = Array2::zeros((ny, nx));
    let mut py = Array2::zeros((ny, nx));
    let mut max_imag: f64 = 0.0;
    for j in 0..ny {
        for i in 0..nx {
            let (mut sx, mut sy) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
            for n in 0..ny {
                for m in 0..nx {
                    let e = Complex64::from_polar(
                        1.0,
                        2.0 * PI
                            * (m as f64 * i as f64 / nx as f64 + n as f64 * j as f64 / ny as f64),
                    );
                    sx += tx[[n, m]] * e;
                    sy += ty[[n, m]] * e;
                }
            }
            max_imag = max_imag.max(sx.im.abs()).max(sy.im.abs());
            px[[j, i]] = sx.re;
            py[[j, i]] = sy.re;
        }
    }
    assert!(max_imag < 1e-12, "oracle result not real: {max_imag}");
    (px, py)
}

fn gaussian(grid: &Grid, x0: f64, y0: f64, height: f64, width: f64) -> Array2<f64> {
    let mut h = Array2::zeros(grid.shape());
    for ((j, i), v) in h.indexed_iter_mut() {
        let (x, y) = (
            grid.x(i) - x0,
            if grid.ny() > 1 { grid.y(j) - y0 } else { 0.0 },
        );
        *v = 1.0 + height * (-(x * x + y * y) / (2.0 * width * width)).exp();
    }
    h
}

/// Runs the model and returns τx/τ0 − 1 and τy/τ0 with u* = 1.
fn perturbation(
    shear: &mut WengFourier,
    h: &Array2<f64>,
    bubble: Option<&Array2<bool>>,
) -> (Array2<f64>, Array2<f64>) {
    let shape = h.dim();
    let no_bubble = Array2::from_elem(shape, false);
    let mut tx = Array2::zeros(shape);
    let mut ty = Array2::zeros(shape);
    shear
        .shear_into(h, bubble.unwrap_or(&no_bubble), 1.0, &mut tx, &mut ty)
        .unwrap();
    let tau0 = shear.params().rho_air;
    (tx.mapv(|t| t / tau0 - 1.0), ty.mapv(|t| t / tau0))
}

fn max_abs_diff(a: &Array2<f64>, b: &Array2<f64>) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn max_abs(a: &Array2<f64>) -> f64 {
    a.iter().fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn layer_heights_satisfy_their_defining_equations() {
    for &(z0, l_char, kappa) in &[
        (0.0025, 10.0, 0.4),
        (0.001, 10.0, 0.41),
        (0.0025, 1.0, 0.4),
        (0.01, 50.0, 0.4),
        (1e-5, 0.5, 0.4),
    ] {
        let lh = layer_heights(z0, l_char, kappa).unwrap();
        let c = 2.0 * kappa * kappa * l_char;
        let r1 = (lh.l * (lh.l / z0).ln() - c) / c;
        let r2 = (lh.hm * (lh.hm / z0).ln().sqrt() - l_char) / l_char;
        assert!(
            r1.abs() <= 1e-12 && r2.abs() <= 1e-12,
            "residuals {r1:e} {r2:e}"
        );
        // Independent oracle: bisection to the last bit.
        let l = bisect(|l| l * (l / z0).ln() - c, z0, 1e3 * l_char);
        let hm = bisect(|h| h * (h / z0).ln().sqrt() - l_char, z0, 1e3 * l_char);
        assert!(((lh.l - l) / l).abs() < 1e-14, "l {} vs {l}", lh.l);
        assert!(((lh.hm - hm) / hm).abs() < 1e-14, "hm {} vs {hm}", lh.hm);
        let u = (l / z0).ln() / (hm / z0).ln();
        assert!(((lh.u_l - u) / u).abs() < 1e-13);
    }
    assert!(layer_heights(0.0, 10.0, 0.4).is_err());
    assert!(layer_heights(0.0025, f64::NAN, 0.4).is_err());
    assert!(layer_heights(0.0025, 10.0, -0.4).is_err());
}

#[test]
fn kernel_is_the_seed_formula_with_zero_at_kx_zero_and_a_long_wave_floor() {
    let p = ShearParams::default();
    let seed = Seed::new(&p);
    let k = Kernel::new(&p).unwrap();
    for &(kx, ky) in &[
        (0.3, 0.0),
        (-0.3, 0.1),
        (1.0, -2.0),
        (0.01, 0.5),
        (1e-4, 0.0),
    ] {
        let (a, b) = k.eval(kx, ky);
        let (ea, eb) = seed.t(kx, ky);
        assert!(
            (a - ea).norm() <= 1e-13 * ea.norm().max(1e-300),
            "{a} vs {ea}"
        );
        assert!((b - eb).norm() <= 1e-13 * eb.norm().max(1e-300));
        // Hermitian: T(−k) = conj T(k), so a real surface gives a real stress.
        let (na, nb) = k.eval(-kx, -ky);
        assert!((na - a.conj()).norm() <= 1e-15 * a.norm());
        assert!((nb - b.conj()).norm() <= 1e-15 * b.norm().max(1e-300));
    }
    // kx = 0, whatever ky: nothing.
    for ky in [0.0, 0.5, -3.0] {
        let (a, b) = kernel(0.0, ky, &p).unwrap();
        assert_eq!((a.norm(), b.norm()), (0.0, 0.0));
    }
    // The in-phase factor vanishes at kc = exp(−(ln(l/z0) + 4γE + 1)/2)/L and is held at zero
    // below; λc ≈ 5 km with the defaults (`docs/model.md`).
    let kc = (-(seed.ln_l + 4.0 * GAMMA_E + 1.0) / 2.0).exp() / p.l_char;
    assert!(((k.long_wave_cutoff() - kc) / kc).abs() < 1e-13);
    assert!(
        (2.0 * PI / kc - 5000.0).abs() < 200.0,
        "λc = {}",
        2.0 * PI / kc
    );
    assert!(k.eval(1.01 * kc, 0.0).0.re > 0.0);
    assert_eq!(k.eval(0.99 * kc, 0.0).0.re, 0.0);
    assert!(k.eval(0.5 * kc, 0.0).0.im > 0.0);
    assert!(kernel(f64::NAN, 0.0, &p).is_err());
    assert!(kernel(1.0, f64::INFINITY, &p).is_err());
}

#[test]
fn sinusoid_in_a_periodic_box_has_the_closed_form_amplitude_and_upwind_phase() {
    // h = 1 + H cos(k x), 6 whole wavelengths of 20 m in 240 cells of 0.5 m.
    let grid = Grid::profile(240, 0.5, Periodic).unwrap();
    let (amp_h, k) = (0.05, 2.0 * PI / 20.0);
    let h = Array2::from_shape_fn(grid.shape(), |(_, i)| 1.0 + amp_h * (k * grid.x(i)).cos());
    let seed = Seed::new(&ShearParams::default());
    let (t, _) = seed.t(k, 0.0);
    let (amp, phase) = (amp_h * t.norm(), t.arg());
    let mut shear = WengFourier::new(&grid, ShearParams::default()).unwrap();
    let (px, py) = perturbation(&mut shear, &h, None);
    let expected =
        Array2::from_shape_fn(grid.shape(), |(_, i)| amp * (k * grid.x(i) + phase).cos());
    let err = max_abs_diff(&px, &expected);
    assert!(err <= 1e-13 * amp, "error {err:e} of amplitude {amp:e}");
    assert!(max_abs(&py) <= 1e-15);
    // The maximum lies upwind of the crest, by phase/k (0 < phase < π/2).
    assert!(phase > 0.0 && phase < PI / 2.0, "phase {phase}");
    let window = 70..90; // around the crest at x = 40 m (cells 70..90 span 35..45 m)
    let i_max = window
        .clone()
        .max_by(|&a, &b| px[[0, a]].total_cmp(&px[[0, b]]))
        .unwrap();
    assert!(
        grid.x(i_max) < 40.0,
        "maximum at x = {} not upwind of the crest at 40 m",
        grid.x(i_max)
    );
    assert!((grid.x(i_max) - (40.0 - phase / k)).abs() <= 0.5 * grid.dx());
}

#[test]
fn oblique_sinusoid_gives_the_closed_form_of_both_components() {
    // h = H cos(kx x + ky y) with whole wavelengths in both directions of a 60 x 40 m box.
    let grid = Grid::new(48, 32, 1.25, 1.25, Periodic, Periodic).unwrap();
    let (kx, ky) = (2.0 * PI * 3.0 / 60.0, -2.0 * PI * 2.0 / 40.0);
    let amp_h = 0.02;
    let h = Array2::from_shape_fn(grid.shape(), |(j, i)| {
        amp_h * (kx * grid.x(i) + ky * grid.y(j)).cos()
    });
    let seed = Seed::new(&ShearParams::default());
    let (t, s) = seed.t(kx, ky);
    let mut shear = WengFourier::new(&grid, ShearParams::default()).unwrap();
    let (px, py) = perturbation(&mut shear, &h, None);
    let ex = Array2::from_shape_fn(grid.shape(), |(j, i)| {
        amp_h * t.norm() * (kx * grid.x(i) + ky * grid.y(j) + t.arg()).cos()
    });
    let ey = Array2::from_shape_fn(grid.shape(), |(j, i)| {
        amp_h * s.re * (kx * grid.x(i) + ky * grid.y(j)).cos()
    });
    assert!(max_abs_diff(&px, &ex) <= 1e-13 * amp_h * t.norm());
    assert!(max_abs_diff(&py, &ey) <= 1e-13 * amp_h * s.norm());
}

#[test]
fn gaussian_hill_matches_a_direct_dft_in_1d() {
    // Even (Nyquist present) and odd lengths, neither a power of two.
    for &(nx, dx) in &[(90usize, 1.0), (75, 1.3)] {
        let grid = Grid::profile(nx, dx, Periodic).unwrap();
        let h = gaussian(&grid, 0.4 * grid.length_x(), 0.0, 1.5, 6.0);
        let params = ShearParams::default();
        let (ex, ey) = oracle(&h, dx, 1.0, &Seed::new(&params));
        let mut shear = WengFourier::new(&grid, params).unwrap();
        let (px, py) = perturbation(&mut shear, &h, None);
        let err = max_abs_diff(&px, &ex);
        assert!(
            err <= 1e-12 * max_abs(&ex),
            "nx = {nx}: error {err:e} of {:e}",
            max_abs(&ex)
        );
        assert!(max_abs(&py) <= 1e-15 && max_abs(&ey) <= 1e-15);
    }
}

#[test]
fn gaussian_hill_matches_a_direct_dft_in_2d() {
    for &(nx, ny, dx, dy) in &[
        (24usize, 18usize, 2.0, 2.5),
        (15, 11, 3.0, 2.0),
        (20, 7, 2.0, 4.0),
    ] {
        let grid = Grid::new(nx, ny, dx, dy, Periodic, Periodic).unwrap();
        // Off-centre so that τy has no symmetry that could hide a sign error.
        let h = gaussian(
            &grid,
            0.45 * grid.length_x(),
            0.37 * grid.length_y(),
            1.0,
            7.0,
        );
        let params = ShearParams::default();
        let (ex, ey) = oracle(&h, dx, dy, &Seed::new(&params));
        let mut shear = WengFourier::new(&grid, params).unwrap();
        let (px, py) = perturbation(&mut shear, &h, None);
        let (errx, erry) = (max_abs_diff(&px, &ex), max_abs_diff(&py, &ey));
        assert!(
            errx <= 1e-12 * max_abs(&ex),
            "{nx}x{ny}: τx' error {errx:e}"
        );
        assert!(
            erry <= 1e-12 * max_abs(&ey),
            "{nx}x{ny}: τy' error {erry:e}"
        );
        assert!(max_abs(&ey) > 1e-3, "the test needs a lateral stress");
    }
}

#[test]
fn stress_is_zero_in_the_bubble_and_where_the_wind_would_reverse() {
    // A tall narrow hill: the unclamped 1 + τx' goes negative in its lee (checked below).
    let grid = Grid::new(40, 12, 1.0, 1.0, Periodic, Periodic).unwrap();
    let h = gaussian(&grid, 20.0, 6.0, 6.0, 3.0);
    let params = ShearParams::default();
    let (ex, ey) = oracle(&h, 1.0, 1.0, &Seed::new(&params));
    assert!(
        ex.iter().any(|&p| 1.0 + p < 0.0),
        "the test needs a reversing lee"
    );
    let mut bubble = Array2::from_elem(grid.shape(), false);
    for j in 0..12 {
        for i in 22..26 {
            bubble[[j, i]] = true;
        }
    }
    let mut shear = WengFourier::new(&grid, params).unwrap();
    let u = 0.37;
    let tau0 = params.rho_air * u * u;
    let mut tx = Array2::zeros(grid.shape());
    let mut ty = Array2::zeros(grid.shape());
    shear.shear_into(&h, &bubble, u, &mut tx, &mut ty).unwrap();
    for ((j, i), &t) in tx.indexed_iter() {
        if bubble[[j, i]] || 1.0 + ex[[j, i]] < 0.0 {
            assert_eq!((t, ty[[j, i]]), (0.0, 0.0), "at [{j}, {i}]");
        } else {
            assert!((t - tau0 * (1.0 + ex[[j, i]])).abs() <= 1e-12 * tau0 * max_abs(&ex));
            assert!((ty[[j, i]] - tau0 * ey[[j, i]]).abs() <= 1e-12 * tau0 * max_abs(&ex));
        }
    }
}

fn all_kinds() -> [(BoundaryKind, BoundaryKind); 4] {
    [
        (Periodic, Periodic),
        (Open, Periodic),
        (Periodic, Open),
        (Open, Open),
    ]
}

#[test]
fn a_flat_bed_raised_by_ten_metres_gives_exactly_tau0() {
    for (bx, by) in all_kinds() {
        for &(nx, ny) in &[(64usize, 1usize), (30, 9)] {
            let grid = Grid::new(nx, ny, 1.0, 1.0, bx, by).unwrap();
            let state = State::flat(&grid, 10.0).unwrap();
            let mut shear = WengFourier::new(&grid, ShearParams::default()).unwrap();
            let (mut tx, mut ty) = (state.tau_x.clone(), state.tau_y.clone());
            shear
                .shear_into(&state.h_sep, &state.bubble, 0.5, &mut tx, &mut ty)
                .unwrap();
            let tau0 = 1.225 * 0.5 * 0.5;
            assert!(tx.iter().all(|&t| t == tau0), "{bx:?}/{by:?}: {tx}");
            assert!(ty.iter().all(|&t| t == 0.0));
        }
    }
}

#[test]
fn raising_a_hill_by_ten_metres_changes_nothing() {
    for (bx, by) in all_kinds() {
        let grid = Grid::new(48, 16, 1.5, 1.5, bx, by).unwrap();
        let h = gaussian(&grid, 30.0, 12.0, 2.0, 6.0);
        let mut shear = WengFourier::new(&grid, ShearParams::default()).unwrap();
        let (ax, ay) = perturbation(&mut shear, &h, None);
        let (bx2, by2) = perturbation(&mut shear, &h.mapv(|v| v + 10.0), None);
        // Only the rounding of h + 10 differs (≈ 1e-15 m on 11 m).
        let (ex, ey) = (max_abs_diff(&ax, &bx2), max_abs_diff(&ay, &by2));
        assert!(ex <= 1e-12 && ey <= 1e-12, "{bx:?}/{by:?}: {ex:e} {ey:e}");
    }
}

#[test]
fn a_ridge_parallel_to_the_wind_gives_no_perturbation() {
    // h depends on y only: every mode has kx = 0.
    for (bx, by) in all_kinds() {
        let grid = Grid::new(40, 24, 1.0, 2.0, bx, by).unwrap();
        let h = Array2::from_shape_fn(grid.shape(), |(j, _)| {
            1.0 + 3.0 * (-(grid.y(j) - 20.0).powi(2) / 50.0).exp()
        });
        let mut shear = WengFourier::new(&grid, ShearParams::default()).unwrap();
        let (px, py) = perturbation(&mut shear, &h, None);
        assert!(
            max_abs(&px) <= 1e-14 && max_abs(&py) <= 1e-14,
            "{bx:?}/{by:?}: {} {}",
            max_abs(&px),
            max_abs(&py)
        );
    }
}

#[test]
fn a_uniformly_tilted_bed_on_an_open_axis_gives_tau0() {
    // A ramp has no perturbation in the linear theory (its transform sits at kx = 0).
    let grid = Grid::new(50, 6, 2.0, 2.0, Open, Periodic).unwrap();
    let h = Array2::from_shape_fn(grid.shape(), |(_, i)| 5.0 + 0.03 * grid.x(i));
    let mut shear = WengFourier::new(&grid, ShearParams::default()).unwrap();
    let (px, py) = perturbation(&mut shear, &h, None);
    assert!(
        max_abs(&px) <= 1e-14 && max_abs(&py) <= 1e-14,
        "{} {}",
        max_abs(&px),
        max_abs(&py)
    );
}

#[test]
fn tau_y_is_antisymmetric_about_the_axis_of_a_symmetric_hill() {
    for by in [Periodic, Open] {
        let grid = Grid::new(64, 20, 1.0, 1.5, Periodic, by).unwrap();
        // Centred between rows 9 and 10, i.e. y = 15 m.
        let h = gaussian(&grid, 30.0, 15.0, 1.5, 5.0);
        let mut shear = WengFourier::new(&grid, ShearParams::default()).unwrap();
        let (px, py) = perturbation(&mut shear, &h, None);
        assert!(max_abs(&py) > 1e-2);
        for j in 0..20 {
            for i in 0..64 {
                assert!(
                    (py[[j, i]] + py[[19 - j, i]]).abs() <= 1e-13,
                    "{by:?} [{j}, {i}]"
                );
                assert!((px[[j, i]] - px[[19 - j, i]]).abs() <= 1e-13);
            }
        }
        // And the flow is deflected round the hill: outwards (away from the axis) upwind of it.
        assert!(
            py[[14, 22]] > 0.0 && py[[5, 22]] < 0.0,
            "{} {}",
            py[[14, 22]],
            py[[5, 22]]
        );
    }
}
