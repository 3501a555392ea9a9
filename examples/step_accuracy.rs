//! The tables of `docs/notes/2026-12-time-stepping-log.md` §4: the step estimate, the
//! amplification per step mode by mode (scheme against the exact `e^{σ dt}`), and the accuracy
//! of the estimated step through the full model against a run at a ten times smaller step.
//!
//! ```sh
//! cargo run --release --example step_accuracy                 # SSP-RK3, the default
//! cargo run --release --example step_accuracy -- --scheme rk4
//! ```

use clap::Parser;
use dunefield::integrator::Scheme;
use dunefield::stability::Dispersion;
use dunefield::standard::{StandardParams, measure_mode, shear_params, step_estimate};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{DAY, Error, HOUR};
use num_complex::Complex64;

mod common;

/// Step-size tables of one time integrator: step estimate, amplification, accuracy.
///
/// The tables of docs/notes/2026-12-time-stepping-log.md §4: the step estimate, the
/// amplification per step mode by mode, and the full model against a ten times smaller step.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Time integrator.
    #[arg(long, value_enum, default_value_t = common::SchemeArg::SspRk3)]
    scheme: common::SchemeArg,
}

fn main() -> Result<(), Error> {
    let scheme = Args::parse().scheme.scheme();
    let cases = [(0.4, 1.0), (0.45, 1.0), (0.5, 1.0), (0.4, 2.0), (0.5, 2.0)];
    println!("## Step estimate ({scheme:?}, shear low-pass at 0.75 λc)\n");
    println!(
        "| u* (m/s) | dx (m) | λc (m) | unfiltered stable (h) | stable (h) | accurate (h) | step (h) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for &(u, dx) in &cases {
        let grid = Grid::profile(1024, dx, BoundaryKind::Periodic)?;
        let p = StandardParams {
            u_star: u,
            scheme,
            ..StandardParams::default()
        };
        let off = StandardParams {
            filter_fraction: None,
            ..p.clone()
        };
        let e = step_estimate(&grid, &p)?;
        let e0 = step_estimate(&grid, &off)?;
        println!(
            "| {u} | {dx} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
            e.neutral_wavelength,
            e0.stable_dt / HOUR,
            e.stable_dt / HOUR,
            e.accurate_dt / HOUR,
            e.dt / HOUR
        );
    }

    // Mode by mode at u* = 0.45, dx = 1 m, at the estimated step.
    let (u, dx) = (0.45, 1.0);
    let grid = Grid::profile(1024, dx, BoundaryKind::Periodic)?;
    let p = StandardParams {
        u_star: u,
        allow_unstable: true,
        scheme,
        ..StandardParams::default()
    };
    let e = step_estimate(&grid, &p)?;
    let filtered = Dispersion::new(u, &shear_params(&p)?, &p.saltation, p.rho_sand)?;
    let unfiltered = Dispersion::new(
        u,
        &StandardParams {
            filter_fraction: None,
            ..p.clone()
        }
        .shear,
        &p.saltation,
        p.rho_sand,
    )?;
    println!(
        "\n## Amplification per step at u* = {u} m/s, dx = {dx} m, dt = {:.2} h\n",
        e.dt / HOUR
    );
    println!(
        "| λ (m) | σ dt (filtered) | \\|e^σdt\\| | \\|R\\| {scheme:?} | \\|R\\| Euler | σ dt (unfiltered) | \\|R\\| {scheme:?} unfiltered |"
    );
    println!("|---|---|---|---|---|---|---|");
    for lambda in [2.0, 3.0, 5.0, 8.0, 12.0, 24.0, 48.0, 120.0, 480.0] {
        let k = 2.0 * std::f64::consts::PI / lambda;
        let gain = shear_params(&p)?.filter.factor(k, 0.0, dx, dx);
        let z = filtered.sigma_with_gain(k, gain) * e.dt;
        let z0 = unfiltered.sigma(k) * e.dt;
        let fmt = |z: Complex64| format!("{:+.3}{:+.3}i", z.re, z.im);
        println!(
            "| {lambda} | {} | {:.4} | {:.4} | {:.4} | {} | {:.3} |",
            fmt(z),
            z.exp().norm(),
            scheme.amplification(z).norm(),
            Scheme::ForwardEuler.amplification(z).norm(),
            fmt(z0),
            scheme.amplification(z0).norm()
        );
    }

    println!("\n## Full model against a ten times smaller step (30 days, 1 mm sinusoid)\n");
    println!(
        "| u* | dx | λ (m) | step (h) | growth error | speed error | Euler growth error | Euler speed error | growth vs dispersion relation |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let t = 30.0 * DAY;
    for &(u, dx) in &cases {
        let grid = Grid::profile(1024, dx, BoundaryKind::Periodic)?;
        let p = StandardParams {
            u_star: u,
            allow_unstable: true,
            scheme,
            ..StandardParams::default()
        };
        let e = step_estimate(&grid, &p)?;
        let d = Dispersion::new(u, &shear_params(&p)?, &p.saltation, p.rho_sand)?;
        let n = (t / e.dt).ceil() as usize;
        let euler = StandardParams {
            scheme: Scheme::ForwardEuler,
            ..p.clone()
        };
        for f in [2.0, 4.0, 10.0] {
            let lambda = f * e.neutral_wavelength;
            let a = measure_mode(&p, lambda, dx, 1e-3, t / n as f64, n)?;
            let r = measure_mode(&p, lambda, dx, 1e-3, t / (10 * n) as f64, 10 * n)?;
            let eu = measure_mode(&euler, lambda, dx, 1e-3, t / n as f64, n)?;
            let k = 2.0 * std::f64::consts::PI / a.wavelength;
            let pct = |x: f64, y: f64| 100.0 * (x / y - 1.0);
            println!(
                "| {u} | {dx} | {:.1} | {:.2} | {:+.2} % | {:+.3} % | {:+.0} % | {:+.0} % | {:+.0} % |",
                a.wavelength,
                t / n as f64 / HOUR,
                pct(a.sigma.re, r.sigma.re),
                pct(a.sigma.im, r.sigma.im),
                pct(eu.sigma.re, r.sigma.re),
                pct(eu.sigma.im, r.sigma.im),
                pct(r.sigma.re, d.sigma(k).re),
            );
        }
        // Neutral wavelength: the zero of the measured growth rate (secant on a 0.25 λc grid).
        let growth = |lambda: f64, steps: usize| -> Result<(f64, f64), Error> {
            let m = measure_mode(&p, lambda, dx, 1e-3, t / steps as f64, steps)?;
            Ok((m.wavelength, m.sigma.re))
        };
        let neutral = |steps: usize| -> Result<f64, Error> {
            let mut prev = growth(0.75 * e.neutral_wavelength, steps)?;
            for j in 4..=16 {
                let next = growth(0.25 * j as f64 * e.neutral_wavelength, steps)?;
                if prev.1 <= 0.0 && next.1 > 0.0 {
                    return Ok(prev.0 + (next.0 - prev.0) * (-prev.1) / (next.1 - prev.1));
                }
                prev = next;
            }
            Ok(f64::NAN)
        };
        let (na, nr) = (neutral(n)?, neutral(10 * n)?);
        println!(
            "| {u} | {dx} | neutral | | {:.2} m vs {:.2} m ({:+.2} %) | | | | dispersion relation {:.2} m |",
            na,
            nr,
            100.0 * (na / nr - 1.0),
            e.neutral_wavelength
        );
    }
    Ok(())
}
