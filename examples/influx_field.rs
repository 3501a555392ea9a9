//! The paper's 2-D open field with a constant sand influx (Schwämmle & Herrmann, section
//! "two dimensional dunes with constant sand influx", Figs. of the profiles at 0.23, 1.14, 4.56
//! and 45.58 years and of the laws of the first dunes).
//!
//! A flat sand bed (no seed: the dunes start at the inlet, where the influx differs from the
//! saturated flux) on a profile open in x, the standard model with `q_in` at the inlet.
//!
//! ```sh
//! cargo run --release --example influx_field             # the paper's set-up (4 km, 45.6 yr)
//! cargo run --release --example influx_field -- --quick  # 1 km, 1 yr, under a minute
//! cargo run --release --example influx_field -- --help   # options
//! cargo run --release --example influx_field -- --checkpoint-every 5000
//! cargo run --release --example influx_field -- --resume output/influx_field/checkpoint
//! ```
//!
//! Writes into the output folder it names on start:
//! - `profiles.csv`, `profiles.png`: h(x) at the four snapshot times;
//! - `timeseries.csv`: height of the first three dunes (most upwind first), dune count, mean
//!   crest spacing, first spacing, largest height, against time (log-spaced samples);
//! - `dunes.csv`: every dune of every sample (rank from the inlet, 0 the most upwind; crest,
//!   height, spacing to the next dune downwind, slip-face length);
//! - `velocity.csv`: crest velocities tracked between each sample and a partner snapshot shortly
//!   after it (`analysis::track`), with the dune height;
//! - `height_vs_time.png` (log–log, fitted exponent), `spacing_vs_time.png`,
//!   `spacing_vs_height.png`, `velocity_vs_height.png` (fit of v = Φ/(h + C)).
//!
//! Snapshot times: the paper's when the run reaches 45.58 years; otherwise the paper's times
//! scaled by `years / 45.58` (so `--quick` has the same outputs).

use std::error::Error as StdError;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Parser;
use dunefield::analysis::{CrestFit, DuneParams, dunes_in_slice};
use dunefield::saltation::saturated;
use dunefield::standard::StandardParams;
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{HOUR, State, YEAR};
use plotters::prelude::*;

#[path = "common/checkpoint.rs"]
mod checkpoint_args;
use checkpoint_args::CheckpointArgs;
mod common;
#[path = "common/laws.rs"]
mod laws;
use common::{Fit, lin_range};
use laws::{
    Laws, Sample, Velocity, first_spacing, highest, mean_spacing, series, tracked_velocities,
    write_dunes, write_timeseries, write_velocities,
};

/// The paper's snapshot times, years.
const PAPER_SNAPSHOTS: [f64; 4] = [0.23, 1.14, 4.56, 45.58];

/// Open 2-D dune field fed by a constant sand influx.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Shear velocity, m/s (the paper: 0.5, and 0.4 for the laws at the lower wind).
    #[arg(long, default_value_t = 0.5)]
    u_star: f64,
    /// Simulated time, years.
    #[arg(long, default_value_t = 45.6)]
    years: f64,
    /// Profile length, m.
    #[arg(long, default_value_t = 4000.0)]
    length: f64,
    /// Grid spacing, m.
    #[arg(long, default_value_t = 1.0)]
    dx: f64,
    /// Depth of the initial flat sand bed over the non-erodible ground, m.
    #[arg(long, default_value_t = 5.0)]
    depth: f64,
    /// Sand influx at the inlet, kg/m/s.
    #[arg(long, default_value_t = 0.017)]
    influx: f64,
    /// Smallest dune (crest prominence), m. The default, 1 m, leaves out the bedforms of ≈ 5 m
    /// wavelength and < 1 m relief that ride on the windward sides (`docs/time_stepping.md`).
    #[arg(long, default_value_t = 1.0)]
    min_height: f64,
    /// Number of log-spaced samples of the time series.
    #[arg(long, default_value_t = 200)]
    samples: usize,
    /// Step as a fraction of the estimated stable and accurate step (≤ 1).
    #[arg(long, default_value_t = 1.0)]
    step_fraction: f64,
    /// A short run: 1 km and 1 year (overrides --length and --years).
    #[arg(long)]
    quick: bool,
    /// Time integrator.
    #[arg(long, value_enum, default_value_t = common::SchemeArg::SspRk3)]
    scheme: common::SchemeArg,
    /// Output folder.
    #[arg(long, default_value = "output/influx_field")]
    out: PathBuf,
    #[command(flatten)]
    checkpoint: CheckpointArgs,
}

fn main() -> Result<(), Box<dyn StdError>> {
    let mut args = Args::parse();
    if args.quick {
        args.length = 1000.0;
        args.years = 1.0;
    }
    fs::create_dir_all(&args.out)?;
    println!("writing to {}", args.out.display());
    let wall = Instant::now();

    let nx = (args.length / args.dx).round() as usize;
    let grid = Grid::profile(nx, args.dx, BoundaryKind::Open)?;
    let params = StandardParams {
        u_star: args.u_star,
        scheme: args.scheme.scheme(),
        influx: args.influx,
        ..StandardParams::default()
    };
    let (mut state, mut model) = args
        .checkpoint
        .begin(&grid, &params, &args.out, || State::flat(&grid, args.depth))?;
    let q_s = saturated(args.u_star, &params.saltation)?.q_s;
    let dt = common::regular_step(&model, &state, args.step_fraction)?;
    println!(
        "{} cells of {} m (open), sand {} m deep, u* = {} m/s, influx {} kg/m/s (saturated flux {:.4} kg/m/s), first step {:.2} h ({:?}), {:.2} years",
        nx,
        args.dx,
        args.depth,
        args.u_star,
        args.influx,
        q_s,
        dt / HOUR,
        params.scheme,
        args.years
    );

    let t_end = args.years * YEAR;
    let scale = if args.years >= PAPER_SNAPSHOTS[3] {
        1.0
    } else {
        args.years / PAPER_SNAPSHOTS[3]
    };
    let snap_times: Vec<f64> = PAPER_SNAPSHOTS.iter().map(|t| t * scale * YEAR).collect();
    // Log-spaced samples from t_end / 1000 to t_end; each has a partner snapshot a third of
    // the way to the next sample (at least one step later), for the crest velocities.
    let n = args.samples.max(2);
    let sample_times: Vec<f64> = (0..n)
        .map(|k| t_end * 1e-3f64.powf(1.0 - k as f64 / (n - 1) as f64))
        .collect();
    let partner_times: Vec<f64> = sample_times
        .windows(2)
        .map(|w| w[0] + ((w[1] - w[0]) / 3.0).max(dt))
        .collect();

    let dune_params = DuneParams::new(args.min_height, 20.0)?.with_crest_fit(CrestFit::Lines);
    let bar = common::time_bar(t_end)?;

    let volume0 = state.sand_volume();
    let mut entered = 0.0;
    let mut left = 0.0;
    let mut samples: Vec<Sample> = Vec::new();
    let mut velocities: Vec<Velocity> = Vec::new();
    let mut snapshots: Vec<(f64, Vec<f64>)> = Vec::new();
    // On a resumed run, the events before the checkpoint are past.
    let past = |times: &[f64]| common::behind(times, state.time);
    let (mut ks, mut kp, mut kn) = (past(&sample_times), past(&partner_times), past(&snap_times));
    let mut pending: Option<Sample> = None;
    let mut steps = 0usize;
    loop {
        // Record whatever is due at this time.
        let t = state.time;
        let due = |target: f64| common::reached(t, target);
        if kn < snap_times.len() && due(snap_times[kn]) {
            snapshots.push((t, state.h.row(0).to_vec()));
            kn += 1;
        }
        if kp < partner_times.len() && due(partner_times[kp]) {
            if let Some(before) = pending.take() {
                let after = dunes_in_slice(state.h.row(0), args.dx, false, &dune_params)?;
                velocities.extend(tracked_velocities(&before, &after, t, &grid)?);
            }
            kp += 1;
        }
        if ks < sample_times.len() && due(sample_times[ks]) {
            let dunes = dunes_in_slice(state.h.row(0), args.dx, false, &dune_params)?;
            let sample = Sample { t, dunes };
            if ks < partner_times.len() {
                pending = Some(Sample {
                    t,
                    dunes: sample.dunes.clone(),
                });
            }
            samples.push(sample);
            ks += 1;
        }
        if t >= t_end * (1.0 - 1e-12) {
            break;
        }
        let next = common::earliest([
            snap_times.get(kn),
            partner_times.get(kp),
            sample_times.get(ks),
            Some(&t_end),
        ]);
        // Land on the next event; stretch the step by up to 1 % rather than leave a sliver.
        let dt = common::regular_step(&model, &state, args.step_fraction)?;
        let step = common::step_towards(next - t, dt);
        let info = model.step(&mut state, step)?;
        entered += info.ledger.volume_in;
        left += info.ledger.volume_out;
        steps += 1;
        if steps.is_multiple_of(64) || common::reached(state.time, t_end) {
            bar.set_position(state.time as u64);
            bar.set_steps(steps);
            bar.set_message(format!("t = {:.3} yr", state.time / YEAR));
        }
    }
    bar.finish();
    model.finish(&state)?;
    let elapsed = wall.elapsed().as_secs_f64();
    let balance = state.sand_volume() - volume0 - (entered - left);
    println!(
        "{steps} steps in {elapsed:.1} s ({:.1} s per simulated year); sand in {entered:.1} m³/m, out {left:.1} m³/m, balance error {balance:.2e} m³/m",
        elapsed / args.years
    );

    let xs: Vec<f64> = (0..grid.nx()).map(|i| grid.x(i)).collect();
    common::write_profiles(&args.out.join("profiles.csv"), &xs, &snapshots)?;
    common::plot_profiles(
        &args.out.join("profiles.png"),
        &format!(
            "Open field with constant influx ({}), wind from the left",
            setup(&args)
        ),
        &xs,
        grid.length_x(),
        &snapshots,
    )?;
    write_timeseries(&args.out.join("timeseries.csv"), &samples)?;
    write_dunes(&args.out.join("dunes.csv"), &samples)?;
    write_velocities(&args.out.join("velocity.csv"), &velocities)?;

    let laws = Laws::new(&samples, &velocities, t_end);
    plot_height_vs_time(
        &args.out.join("height_vs_time.png"),
        &samples,
        [laws.h_fit, laws.hmax_fit],
        &args,
    )?;
    plot_spacing_vs_time(
        &args.out.join("spacing_vs_time.png"),
        &samples,
        laws.s_fit,
        laws.b_mean,
        &args,
    )?;
    plot_spacing_vs_height(
        &args.out.join("spacing_vs_height.png"),
        &laws.sh,
        laws.sh_fit,
        &args,
    )?;
    plot_velocity(
        &args.out.join("velocity_vs_height.png"),
        &velocities,
        &laws.medians,
        laws.bagnold,
        &args,
    )?;

    laws.print(&samples);
    println!("wrote profiles.csv/png, timeseries.csv, dunes.csv, velocity.csv, and 4 figures");
    Ok(())
}

fn setup(args: &Args) -> String {
    format!(
        "u* = {} m/s, q_in = {} kg/m/s, dx = {} m",
        args.u_star, args.influx, args.dx
    )
}

/// Range of positive values, widened by a factor on each side (for log axes).
fn log_range(v: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = v
        .filter(|&x| x > 0.0 && x.is_finite())
        .fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
    if lo.is_finite() && hi > lo {
        lo / 1.2..hi * 1.2
    } else {
        0.1..10.0
    }
}

fn plot_height_vs_time(
    path: &Path,
    samples: &[Sample],
    [fit, max_fit]: [Option<Fit>; 2],
    args: &Args,
) -> Result<(), Box<dyn StdError>> {
    let mut series: Vec<Vec<(f64, f64)>> = (0..3)
        .map(|k| {
            samples
                .iter()
                .filter_map(|s| s.dunes.get(k).map(|d| (s.t / YEAR, d.height)))
                .collect()
        })
        .collect();
    series.push(
        samples
            .iter()
            .filter_map(|s| highest(&s.dunes).map(|d| (s.t / YEAR, d.height)))
            .collect(),
    );
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let exponent = |f: Option<Fit>| f.map_or("–".to_string(), |f| format!("{:.3}", f.slope));
    let title = format!(
        "Dune heights: first h ∝ t^{}, highest h ∝ t^{} (paper: t^0.5); {}",
        exponent(fit),
        exponent(max_fit),
        setup(args)
    );
    let xr = log_range(series.iter().flatten().map(|p| p.0));
    let yr = log_range(series.iter().flatten().map(|p| p.1));
    let mut c = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(xr.clone().log_scale(), yr.log_scale())?;
    c.configure_mesh()
        .x_desc("t (years)")
        .y_desc("height (m)")
        .draw()?;
    for (k, (pts, colour)) in series.iter().zip([BLACK, BLUE, GREEN, HIGHEST]).enumerate() {
        c.draw_series(
            pts.iter()
                .map(|&p| Circle::new(p, 3, ShapeStyle::from(&colour).filled())),
        )?
        .label(["first dune", "second dune", "third dune", "highest dune"][k])
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, colour.filled()));
    }
    let t0 = samples.last().map_or(1.0, |s| s.t / YEAR) / 100.0;
    draw_power_fits(&mut c, &[(fit, RED), (max_fit, HIGHEST)], t0, xr.end)?;
    root.present()?;
    Ok(())
}

fn plot_spacing_vs_time(
    path: &Path,
    samples: &[Sample],
    fit: Option<Fit>,
    b: Option<f64>,
    args: &Args,
) -> Result<(), Box<dyn StdError>> {
    let mean = series(samples, mean_spacing);
    let first = series(samples, first_spacing);
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let title = match (fit, b) {
        (Some(f), Some(b)) => format!(
            "Mean crest spacing ∝ t^{:.3}, b = {:.2e} m²/s; {}",
            f.slope,
            b,
            setup(args)
        ),
        _ => format!("Crest spacing; {}", setup(args)),
    };
    let xr = log_range(mean.iter().chain(&first).map(|p| p.0));
    let yr = log_range(mean.iter().chain(&first).map(|p| p.1));
    let mut c = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(xr.clone().log_scale(), yr.log_scale())?;
    c.configure_mesh()
        .x_desc("t (years)")
        .y_desc("spacing (m)")
        .draw()?;
    c.draw_series(
        mean.iter()
            .map(|&p| Circle::new(p, 3, ShapeStyle::from(&BLACK).filled())),
    )?
    .label("mean crest spacing")
    .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.filled()));
    c.draw_series(
        first
            .iter()
            .map(|&p| Circle::new(p, 3, ShapeStyle::from(&BLUE).filled())),
    )?
    .label("first to second crest")
    .legend(|(x, y)| Circle::new((x + 10, y), 3, BLUE.filled()));
    let t0 = samples.last().map_or(1.0, |s| s.t / YEAR) / 100.0;
    draw_power_fits(&mut c, &[(fit, RED)], t0, xr.end)?;
    root.present()?;
    Ok(())
}

/// Draws the power law `exp(intercept) · t^slope` of `fit` on a log–log chart from `t0` to
/// `t1`, and the legend box.
/// Colour of the highest dune and its fit in the height plot.
const HIGHEST: RGBColor = RGBColor(230, 130, 0);

/// Draws each fit `h = e^intercept · t^slope` from `t0` to `t1` in its colour, then the legend.
fn draw_power_fits<'a>(
    c: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>,
    fits: &[(Option<Fit>, RGBColor)],
    t0: f64,
    t1: f64,
) -> Result<(), Box<dyn StdError>> {
    for &(fit, colour) in fits {
        if let Some(f) = fit {
            c.draw_series(LineSeries::new(
                [t0, t1].map(|t| (t, f.intercept.exp() * t.powf(f.slope))),
                ShapeStyle::from(&colour).stroke_width(2),
            ))?
            .label(format!("fit {:.2} m · t^{:.3}", f.intercept.exp(), f.slope))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        }
    }
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

fn plot_spacing_vs_height(
    path: &Path,
    pts: &[(f64, f64)],
    fit: Option<Fit>,
    args: &Args,
) -> Result<(), Box<dyn StdError>> {
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let title = match fit {
        Some(f) => format!(
            "Spacing to the next crest = {:.2} h + {:.1} m; {}",
            f.slope,
            f.intercept,
            setup(args)
        ),
        None => format!("Spacing against height; {}", setup(args)),
    };
    let xr = lin_range(pts.iter().map(|p| p.0));
    let yr = lin_range(pts.iter().map(|p| p.1));
    let mut c = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(xr.clone(), yr)?;
    c.configure_mesh()
        .x_desc("dune height h (m)")
        .y_desc("spacing to the next dune downwind (m)")
        .draw()?;
    c.draw_series(
        pts.iter()
            .map(|&p| Circle::new(p, 2, ShapeStyle::from(&BLACK.mix(0.5)).filled())),
    )?;
    if let Some(f) = fit {
        c.draw_series(LineSeries::new(
            [xr.start, xr.end].map(|h| (h, f.slope * h + f.intercept)),
            ShapeStyle::from(&RED).stroke_width(2),
        ))?;
    }
    root.present()?;
    Ok(())
}

fn plot_velocity(
    path: &Path,
    v: &[Velocity],
    medians: &[(f64, f64)],
    fit: Option<(f64, f64, f64)>,
    args: &Args,
) -> Result<(), Box<dyn StdError>> {
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let title = match fit {
        Some((phi, c, _)) => format!(
            "Dune velocity: v = Φ/(h + C), Φ = {:.0} m²/yr, C = {:.2} m; {}",
            phi,
            c,
            setup(args)
        ),
        None => format!("Dune velocity; {}", setup(args)),
    };
    let pts: Vec<(f64, f64)> = v.iter().map(|v| (v.height, v.v * YEAR)).collect();
    let xr = lin_range(pts.iter().map(|p| p.0));
    // Up to three times the 95th percentile (a few crest jumps would flatten the rest).
    let mut vs: Vec<f64> = pts.iter().map(|p| p.1).collect();
    vs.sort_by(f64::total_cmp);
    let top = vs.get(vs.len() * 95 / 100).copied().unwrap_or(1.0) * 3.0;
    let yr = 0.0..top.max(1e-3);
    let mut c = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(xr.clone(), yr.clone())?;
    c.configure_mesh()
        .x_desc("dune height h (m)")
        .y_desc("crest velocity (m/yr)")
        .draw()?;
    c.draw_series(
        pts.iter()
            .filter(|p| p.1 <= yr.end)
            .map(|&p| Circle::new(p, 2, ShapeStyle::from(&BLACK.mix(0.5)).filled())),
    )?;
    c.draw_series(
        medians
            .iter()
            .map(|&p| Circle::new(p, 5, ShapeStyle::from(&BLUE).filled())),
    )?
    .label("bin medians (fitted)")
    .legend(|(x, y)| Circle::new((x + 10, y), 4, BLUE.filled()));
    if let Some((phi, cc, _)) = fit {
        let lo = xr.start.max(1e-3);
        let curve = (0..=200)
            .map(|k| lo + (xr.end - lo) * k as f64 / 200.0)
            .map(|h| (h, phi / (h + cc)))
            .filter(|p| p.1 <= yr.end && p.1 >= 0.0);
        c.draw_series(LineSeries::new(
            curve,
            ShapeStyle::from(&RED).stroke_width(2),
        ))?
        .label("fit Φ/(h + C)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
