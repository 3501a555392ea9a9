//! Helpers shared by the examples (`mod common;` in each): the progress bar, the step that lands
//! on the next output time, a CSV cell and a plotting range.
//!
//! Not every example uses every helper, hence the `dead_code` allowance.
#![allow(dead_code)]

use dunefield::integrator::Scheme;
use indicatif::{ProgressBar, ProgressStyle};

/// The time integrator of an example run (`--scheme`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SchemeArg {
    /// SSP-RK3, three chain evaluations per step (the standard model's default).
    SspRk3,
    /// Classical RK4, four evaluations per step, about twice as long steps
    /// (`docs/notes/2026-12-time-stepping-log.md` §8).
    Rk4,
}

impl SchemeArg {
    /// The integrator's scheme.
    pub fn scheme(self) -> Scheme {
        match self {
            SchemeArg::SspRk3 => Scheme::SspRk3,
            SchemeArg::Rk4 => Scheme::Rk4,
        }
    }
}

/// The wind and the grid spacing of the step-size experiments (`mature_accuracy`,
/// `single_dune_step`): `--u-star`, `--dx`.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct WindAndGrid {
    /// Shear velocity, m/s.
    #[arg(long, default_value_t = 0.5)]
    pub u_star: f64,
    /// Grid spacing, m.
    #[arg(long, default_value_t = 1.0)]
    pub dx: f64,
}

/// `Err` naming the first of `options` (flag name, value) that is not finite and > 0.
pub fn check_positive(options: &[(&str, f64)]) -> Result<(), String> {
    for &(name, v) in options {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("--{name} must be finite and > 0, got {v}"));
        }
    }
    Ok(())
}

/// A progress bar over simulated time, `t_end` seconds (position = model time in s).
///
/// # Errors
/// If the template does not parse (never for this one).
pub fn time_bar(t_end: f64) -> Result<ProgressBar, indicatif::style::TemplateError> {
    let bar = ProgressBar::new(t_end.ceil() as u64);
    bar.set_style(ProgressStyle::with_template(
        "{bar:40} {percent:>3}% {msg} [{elapsed_precise} < {eta_precise}]",
    )?);
    Ok(bar)
}

/// The step to take with `remaining` seconds to the next output time and a regular step `dt`:
/// land on the output time, stretching the step by up to 1 % rather than leave a sliver.
pub fn step_towards(remaining: f64, dt: f64) -> f64 {
    if remaining <= dt * 1.01 {
        remaining
    } else {
        dt
    }
}

/// The regular step for `state`: `fraction` times the model's proposal, s — the standard
/// model's flat-bed estimate, shortened where the fluxes of the last step break the deposit
/// condition (`StepPolicy::deposit_limit`), so it is asked for before every step.
///
/// # Errors
/// If the model proposes no step.
pub fn regular_step(
    model: &dunefield::Stepper,
    state: &dunefield::State,
    fraction: f64,
) -> Result<f64, &'static str> {
    model
        .stable_dt(state)
        .map(|dt| fraction * dt)
        .ok_or("no step estimate")
}

/// The step of a run at fixed steps of `hours`, or, for `hours = 0`, the model's proposal
/// before every step ([`regular_step`]), s.
///
/// # Errors
/// If the model proposes no step.
pub fn fixed_or_proposed(
    model: &dunefield::Stepper,
    state: &dunefield::State,
    hours: f64,
) -> Result<f64, &'static str> {
    if hours > 0.0 {
        Ok(hours * dunefield::HOUR)
    } else {
        regular_step(model, state, 1.0)
    }
}

/// `true` once the model time `t` has reached `target` (to a relative 1e-9).
pub fn reached(t: f64, target: f64) -> bool {
    t >= target * (1.0 - 1e-9)
}

/// How many of `times` lie before the model time `t`, i.e. have not been reached by a run that
/// starts at `t` (a run resumed from a checkpoint skips them; a time `t` has just reached is
/// not skipped).
pub fn behind(times: &[f64], t: f64) -> usize {
    times.iter().filter(|&&x| !reached(x, t)).count()
}

/// A CSV cell: the value to 4 decimals, or empty for `None`.
pub fn opt4(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| format!("{v:.4}"))
}

/// A linear plotting range over the finite values, from `min(lo, 0)` to 5 % above the largest.
pub fn lin_range(v: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if lo.is_finite() && hi > lo {
        (lo.min(0.0))..hi * 1.05
    } else {
        0.0..1.0
    }
}

/// A least-squares line `y = slope x + intercept` and its coefficient of determination.
#[derive(Debug, Clone, Copy)]
pub struct Fit {
    /// Slope of the line.
    pub slope: f64,
    /// Intercept of the line.
    pub intercept: f64,
    /// Coefficient of determination R².
    pub r2: f64,
}

/// The least-squares line through `pts` (`None` for fewer than 3 points or no spread in x).
pub fn linear_fit(pts: &[(f64, f64)]) -> Option<Fit> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let r2 = if syy > 0.0 {
        sxy * sxy / (sxx * syy)
    } else {
        1.0
    };
    Some(Fit {
        slope,
        intercept: my - slope * mx,
        r2,
    })
}

/// `y = A x^p` by least squares on `ln y = ln A + p ln x` (slope `p`, intercept `ln A`).
pub fn power_fit(pts: &[(f64, f64)]) -> Option<Fit> {
    let logs: Vec<(f64, f64)> = pts
        .iter()
        .filter(|p| p.0 > 0.0 && p.1 > 0.0)
        .map(|p| (p.0.ln(), p.1.ln()))
        .collect();
    linear_fit(&logs)
}

/// Writes the profiles `h(x)` of a slice at the snapshot times (s) as CSV: a column `x_m` and
/// one column per snapshot.
pub fn write_profiles(
    path: &std::path::Path,
    xs: &[f64],
    snapshots: &[(f64, Vec<f64>)],
) -> std::io::Result<()> {
    use std::io::Write;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    write!(f, "x_m")?;
    for (t, _) in snapshots {
        write!(f, ",h_m_at_{:.2}_yr", t / dunefield::YEAR)?;
    }
    writeln!(f)?;
    for (i, x) in xs.iter().enumerate() {
        write!(f, "{x:.3}")?;
        for (_, h) in snapshots {
            write!(f, ",{:.5}", h[i])?;
        }
        writeln!(f)?;
    }
    Ok(())
}

/// Plots the profiles `h(x)` at the snapshot times (s), one panel each, under `title`.
pub fn plot_profiles(
    path: &std::path::Path,
    title: &str,
    xs: &[f64],
    length: f64,
    snapshots: &[(f64, Vec<f64>)],
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (1400, 260 * snapshots.len().max(1) as u32 + 40))
        .into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let panels = root.split_evenly((snapshots.len().max(1), 1));
    for (panel, (t, h)) in panels.iter().zip(snapshots) {
        let lo = h.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = h.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let pad = 0.05 * (hi - lo).max(0.1);
        let mut c = ChartBuilder::on(panel)
            .caption(
                format!("t = {:.2} years", t / dunefield::YEAR),
                ("sans-serif", 18),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..length, (lo - pad)..(hi + pad))?;
        c.configure_mesh().x_desc("x (m)").y_desc("h (m)").draw()?;
        c.draw_series(LineSeries::new(
            xs.iter().zip(h).map(|(&x, &y)| (x, y)),
            ShapeStyle::from(&BLACK).stroke_width(1),
        ))?;
    }
    root.present()?;
    Ok(())
}

/// The earliest of the pending output times (`None` for a list that is done), s.
pub fn earliest<'a>(times: impl IntoIterator<Item = Option<&'a f64>>) -> f64 {
    times
        .into_iter()
        .flatten()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// The initial bed of the hill-field examples (`periodic_field`, `field_3d`): a flat sand bed
/// over flat non-erodible ground, disturbed by seeded Gaussian hills
/// ([`dunefield::State::with_random_hills`]). Flattened into the example's arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct HillyBed {
    /// Depth of the flat sand bed over the non-erodible ground, m (the paper: a completely
    /// filled bed).
    #[arg(long, default_value_t = 5.0)]
    pub depth: f64,
    /// Largest hill height, m (heights are uniform in [0, this]).
    #[arg(long, default_value_t = 0.5)]
    pub hill_height: f64,
    /// Hill width (standard deviation of the Gaussian), m.
    #[arg(long, default_value_t = 5.0)]
    pub hill_width: f64,
    /// Seed of the hills.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl HillyBed {
    /// The bed on `grid` with `hills` hills.
    pub fn state(
        &self,
        grid: &dunefield::surface::Grid,
        hills: usize,
    ) -> Result<dunefield::State, dunefield::Error> {
        dunefield::State::flat(grid, self.depth)?.with_random_hills(
            hills,
            self.hill_height,
            self.hill_width,
            self.seed,
        )
    }
}
