//! Helpers shared by the examples (`mod common;` in each): the progress display, the step that
//! lands on the next output time, CSV cells, a plotting range and a colour bar.
//!
//! CSV headers carry the unit of their column (`time_yr`, `height_m`, `q_kg_per_m_s`, ...) or
//! say what kind of number it is: `_count` a count, `_flag` a yes/no (0/1 or true/false),
//! `_id`/`_index` a label, `_frac` a dimensionless share or relative change, `_ratio` another
//! dimensionless number.
//!
//! Not every example uses every helper, hence the `dead_code` allowance.
#![allow(dead_code)]

use std::borrow::Cow;
use std::cell::{Cell, RefCell};
use std::time::{Duration, Instant};

use dunefield::analysis::Dune;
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

/// `Err` naming the first of `options` (flag name, value) that is not finite and ≥ 0.
pub fn check_non_negative(options: &[(&str, f64)]) -> Result<(), String> {
    for &(name, v) in options {
        if !(v.is_finite() && v >= 0.0) {
            return Err(format!("--{name} must be finite and >= 0, got {v}"));
        }
    }
    Ok(())
}

/// Wall time between two plain progress lines.
const LOG_EVERY: Duration = Duration::from_secs(30);

/// Progress over simulated time: an indicatif bar on a terminal; where the bar is hidden
/// (stderr a file or a pipe), a plain line on stderr at most every 30 s of wall time, and one
/// at the end. The position is the model time in s; the message names the model time (a line
/// of a message-less display gives it in s).
pub struct TimeBar {
    bar: ProgressBar,
    /// The plain log, when the bar is hidden.
    log: Option<PlainLog>,
}

/// What the plain log lines report.
struct PlainLog {
    start: Instant,
    last: Cell<Instant>,
    /// A line is due (30 s have passed); written at the next message, or the next position if
    /// none comes, so that its position and message belong together.
    due: Cell<bool>,
    position: Cell<u64>,
    steps: Cell<Option<usize>>,
    message: RefCell<String>,
}

impl TimeBar {
    /// Moves the display to model time `position`, s.
    pub fn set_position(&self, position: u64) {
        self.bar.set_position(position);
        if let Some(log) = &self.log {
            if log.due.get() {
                self.log_line("progress");
            }
            log.position.set(position);
            log.due.set(log.last.get().elapsed() >= LOG_EVERY);
        }
    }

    /// The number of steps taken so far, for the plain lines (the bar does not show it).
    pub fn set_steps(&self, steps: usize) {
        if let Some(log) = &self.log {
            log.steps.set(Some(steps));
        }
    }

    /// The message after the bar (the model time, and whatever else the example reports).
    pub fn set_message(&self, message: impl Into<Cow<'static, str>>) {
        let message = message.into();
        if let Some(log) = &self.log {
            log.message.replace(message.to_string());
            if log.due.get() || log.last.get().elapsed() >= LOG_EVERY {
                self.log_line("progress");
            }
        }
        self.bar.set_message(message);
    }

    /// Runs `f` (which prints) with the bar cleared, and redraws it after.
    pub fn suspend<R>(&self, f: impl FnOnce() -> R) -> R {
        self.bar.suspend(f)
    }

    /// Finishes the bar; the plain log writes its last line (with the position, steps and
    /// message last set: set them to the end of the run first).
    pub fn finish(&self) {
        self.bar.finish();
        if self.log.is_some() {
            self.log_line("done");
        }
    }

    /// Writes a plain line: share of the run, model time (the message), steps, wall time.
    fn log_line(&self, what: &str) {
        let Some(log) = &self.log else { return };
        let position = log.position.get();
        let message = log.message.borrow();
        let time = if message.is_empty() {
            format!("t = {position} s")
        } else {
            message.clone()
        };
        let percent = 100.0 * position as f64 / self.bar.length().unwrap_or(0).max(1) as f64;
        let steps = log
            .steps
            .get()
            .map_or(String::new(), |n| format!("; {n} steps"));
        eprintln!(
            "{what} {percent:.1} %: {time}{steps}; {:.0} s wall",
            log.start.elapsed().as_secs_f64()
        );
        log.last.set(Instant::now());
        log.due.set(false);
    }
}

/// A progress display over simulated time, `t_end` seconds (position = model time in s): a bar
/// on a terminal, plain lines otherwise ([`TimeBar`]).
///
/// # Errors
/// If the template does not parse (never for this one).
pub fn time_bar(t_end: f64) -> Result<TimeBar, indicatif::style::TemplateError> {
    let bar = ProgressBar::new(t_end.ceil() as u64);
    bar.set_style(ProgressStyle::with_template(
        "{bar:40} {percent:>3}% {msg} [{elapsed_precise} < {eta_precise}]",
    )?);
    let log = bar.is_hidden().then(|| {
        let now = Instant::now();
        PlainLog {
            start: now,
            last: Cell::new(now),
            due: Cell::new(false),
            position: Cell::new(0),
            steps: Cell::new(None),
            message: RefCell::new(String::new()),
        }
    });
    Ok(TimeBar { bar, log })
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
/// one column `h_m_at_<t>_yr` per snapshot.
pub fn write_profiles(
    path: &std::path::Path,
    xs: &[f64],
    snapshots: &[(f64, Vec<f64>)],
) -> csv::Result<()> {
    let mut f = csv::Writer::from_path(path)?;
    let mut header = vec!["x_m".to_string()];
    header.extend(
        snapshots
            .iter()
            .map(|(t, _)| format!("h_m_at_{:.2}_yr", t / dunefield::YEAR)),
    );
    f.write_record(&header)?;
    for (i, x) in xs.iter().enumerate() {
        let mut row = vec![format!("{x:.3}")];
        row.extend(snapshots.iter().map(|(_, h)| format!("{:.5}", h[i])));
        f.write_record(&row)?;
    }
    f.flush()?;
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

/// A colour bar in `area`: a thin vertical strip of the colour scale over `range` (`colour`
/// maps a value to its colour, as in the map it explains), with tick labels and `label` (name
/// and unit) on its right. The strip spans the pixel rows `rows` (absolute, those of the map's
/// plotting area: `chart.plotting_area().get_pixel_range().1`), so that it lines up with the
/// map; rows outside `area` are clipped to it.
///
/// # Errors
/// If drawing fails.
pub fn colour_bar(
    area: &plotters::drawing::DrawingArea<
        plotters::prelude::BitMapBackend<'_>,
        plotters::coord::Shift,
    >,
    range: std::ops::Range<f64>,
    rows: std::ops::Range<i32>,
    label: &str,
    colour: impl Fn(f64) -> plotters::prelude::RGBColor,
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let (lo, hi) = if range.end > range.start {
        (range.start, range.end)
    } else {
        (range.start - 0.5, range.start + 0.5)
    };
    let (_, top) = area.get_base_pixel();
    let (_, height) = area.dim_in_pixel();
    let bottom = top + height as i32;
    let margin_top = (rows.start - top).clamp(0, height as i32) as u32;
    let margin_bottom = (bottom - rows.end).clamp(0, height as i32) as u32;
    let mut c = ChartBuilder::on(area)
        .margin_top(margin_top)
        .margin_bottom(margin_bottom)
        .margin_left(20)
        .margin_right(6)
        .right_y_label_area_size(66)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    c.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_formatter(&|v| format!("{v:.2}"))
        // Fixed sizes: the defaults scale with the (narrow) area.
        .y_label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 14))
        .y_desc(label)
        .draw()?;
    // One band per pixel row of the strip.
    let n = c.plotting_area().dim_in_pixel().1.max(2) as usize;
    c.draw_series((0..n).map(|k| {
        let (a, b) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
        let v = lo + (hi - lo) * 0.5 * (a + b);
        Rectangle::new(
            [(0.0, lo + (hi - lo) * a), (1.0, lo + (hi - lo) * b)],
            colour(v).filled(),
        )
    }))?;
    c.draw_series(std::iter::once(Rectangle::new(
        [(0.0, lo), (1.0, hi)],
        BLACK.stroke_width(1),
    )))?;
    Ok(())
}

/// Position of the first row of a profile (m): minus the phase of its first Fourier mode over
/// the wavenumber `k` (a sub-cell measure of where a periodic profile's sand lies, which needs
/// no crest or brink).
pub fn first_mode_position(state: &dunefield::State, k: f64) -> f64 {
    let grid = state.grid();
    let c: num_complex::Complex64 = (0..grid.nx())
        .map(|i| state.h[[0, i]] * num_complex::Complex64::from_polar(1.0, -k * grid.x(i)))
        .sum();
    -c.arg() / k
}

/// The heights of `dunes`, m, one decimal, comma-separated (for the summaries).
pub fn heights(dunes: &[Dune]) -> String {
    let hs: Vec<String> = dunes.iter().map(|d| format!("{:.1}", d.height)).collect();
    hs.join(", ")
}
