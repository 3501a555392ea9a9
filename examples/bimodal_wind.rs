//! Dune orientation under a bimodal wind, against Rubin & Hunter's gross bedform-normal rule.
//!
//! A thick flat sand bed with small random bumps in a periodic square is blown by two winds of
//! equal strength, towards `+δ/2` and `−δ/2` from +x, in turn (`--phase-hours` each, much
//! shorter than the bed's growth time), at the divergence angles `δ` of `--angles`. The crests'
//! orientation is measured every `--sample-days` from the power spectrum of the relief
//! (`analysis::crest_orientation`: the power-weighted direction of the crests' normal).
//!
//! Rubin & Hunter (1987): crests align so that the gross transport normal to them is largest;
//! for two winds of equal transport at `±δ/2` the normal at `β` receives
//! `|cos(δ/2 − β)| + |cos(δ/2 + β)|`, largest at `β = 0` (crests transverse to the resultant)
//! for `δ < 90°` and at `β = 90°` (longitudinal, parallel to the resultant) for `δ > 90°`.
//!
//! ```sh
//! cargo run --release --example bimodal_wind                  # 128 m square, 4 angles, 240 days
//! cargo run --release --example bimodal_wind -- --quick       # a small square, a minute
//! cargo run --release --example bimodal_wind -- --help
//! ```
//!
//! Writes into the output folder it names: `orientation_<δ>.csv` (time, normal, coherence,
//! wavelength, rms relief) for each angle, `summary.csv`, `relief_<δ>.png` and
//! `bimodal_wind.png` (the final reliefs and the measured normal against the rule).

use std::error::Error as StdError;
use std::fmt::Write as _;
use std::fs;
use std::path::PathBuf;

use clap::Parser;
use dunefield::analysis::crest_orientation;
use dunefield::forcing::WindSeries;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{DAY, HOUR, State};
use plotters::prelude::*;

mod common;

/// Dunes under two alternating winds at several divergence angles.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Side of the periodic square, m.
    #[arg(long, default_value_t = 128.0)]
    size: f64,
    /// Cell size, m.
    #[arg(long, default_value_t = 1.0)]
    dx: f64,
    /// Shear velocity of both winds, m/s.
    #[arg(long, default_value_t = 0.45)]
    u_star: f64,
    /// Divergence angles between the two winds, degrees.
    #[arg(long, value_delimiter = ',', default_values_t = vec![60.0, 90.0, 120.0, 150.0])]
    angles: Vec<f64>,
    /// How long each wind blows before the other takes over, hours.
    #[arg(long, default_value_t = 12.0)]
    phase_hours: f64,
    /// Simulated days.
    #[arg(long, default_value_t = 240.0)]
    days: f64,
    /// Days between samples of the orientation.
    #[arg(long, default_value_t = 10.0)]
    sample_days: f64,
    /// Height of the initial bumps, m (uniform in [0, this]).
    #[arg(long, default_value_t = 0.1)]
    bump_height: f64,
    /// Seed of the bumps.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// A 64 m square for 120 days.
    #[arg(long)]
    quick: bool,
    /// Output folder.
    #[arg(long, default_value = "output/bimodal_wind")]
    out: PathBuf,
}

/// The crest normal (degrees from the resultant, in [0, 90]) that receives the largest gross
/// transport from two equal winds at ±δ/2: Rubin & Hunter's rule, by a fine search (at
/// δ = 90° both ends tie and 0 is returned).
fn gross_normal(delta_deg: f64) -> f64 {
    let half = 0.5 * delta_deg.to_radians();
    let gross = |b: f64| (half - b).cos().abs() + (half + b).cos().abs();
    let n = 9000;
    let mut best = (0.0, f64::MIN);
    for k in 0..=n {
        let b = std::f64::consts::FRAC_PI_2 * k as f64 / n as f64;
        let g = gross(b);
        if g > best.1 + 1e-12 {
            best = (b, g);
        }
    }
    best.0.to_degrees()
}

/// One sample of a run.
struct Sample {
    day: f64,
    normal: f64,
    coherence: f64,
    wavelength: f64,
    rms: f64,
}

/// The run at divergence `delta_deg`: its samples and the final surface.
fn run(args: &Args, delta_deg: f64) -> Result<(Vec<Sample>, State), Box<dyn StdError>> {
    let n = (args.size / args.dx).round() as usize;
    let p = BoundaryKind::Periodic;
    let grid = Grid::new(n, n, args.dx, args.dx, p, p)?;
    // One bump per 25 m², 2 m wide, on a 2 m bed.
    let bumps = (args.size * args.size / 25.0).round() as usize;
    let mut state =
        State::flat(&grid, 2.0)?.with_random_hills(bumps, args.bump_height, 2.0, args.seed)?;
    let half = 0.5 * delta_deg.to_radians();
    let phase = args.phase_hours * HOUR;
    let cycles = (args.days * DAY / (2.0 * phase)).ceil() as usize + 1;
    let wind = WindSeries::regime(
        &[args.u_star, args.u_star],
        &[half, -half],
        &[phase, phase],
        cycles,
    )?;
    let params = StandardParams {
        u_star: args.u_star,
        ..StandardParams::default()
    };
    let mut model = standard_model(&grid, &params)?;
    model.replace("wind", wind)?;
    model.init(&state)?;
    let mut samples = Vec::new();
    let mut day = 0.0;
    let bar = common::time_bar(args.days * DAY)?;
    bar.set_message(format!("δ = {delta_deg}°"));
    loop {
        let mean = state.h.sum() / grid.cells() as f64;
        let rms =
            (state.h.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / grid.cells() as f64).sqrt();
        let o = crest_orientation(&state.h, &grid)?;
        samples.push(Sample {
            day,
            normal: o.normal_deg,
            coherence: o.coherence,
            wavelength: o.wavelength,
            rms,
        });
        if day >= args.days - 1e-9 {
            break;
        }
        day = (day + args.sample_days).min(args.days);
        model.run_until(&mut state, day * DAY)?;
        bar.set_position((state.time.min(args.days * DAY)) as u64);
    }
    bar.finish();
    Ok((samples, state))
}

/// Shaded relief of `state` into `path`.
fn relief(state: &State, path: &PathBuf, title: &str) -> Result<(), Box<dyn StdError>> {
    let g = *state.grid();
    let (ny, nx) = g.shape();
    let root = BitMapBackend::new(path, (520, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let lo = state.h.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = state.h.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut c = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(0.0..g.length_x(), 0.0..g.length_y())?;
    c.configure_mesh()
        .disable_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .draw()?;
    let span = (hi - lo).max(1e-9);
    c.draw_series(
        (0..ny)
            .flat_map(|j| (0..nx).map(move |i| (j, i)))
            .map(|(j, i)| {
                let v = (state.h[[j, i]] - lo) / span;
                // Light from the left: the slope along x darkens lee faces.
                let i1 = (i + 1) % nx;
                let shade =
                    (1.0 - 2.0 * (state.h[[j, i1]] - state.h[[j, i]]) / g.dx()).clamp(0.4, 1.4);
                let c = |a: f64| ((a * shade).clamp(0.0, 1.0) * 255.0) as u8;
                let colour = RGBColor(c(0.55 + 0.45 * v), c(0.45 + 0.35 * v), c(0.25 + 0.25 * v));
                let (x, y) = (i as f64 * g.dx(), j as f64 * g.dy());
                Rectangle::new([(x, y), (x + g.dx(), y + g.dy())], colour.filled())
            }),
    )?;
    root.present()?;
    Ok(())
}

fn main() -> Result<(), Box<dyn StdError>> {
    let mut args = Args::parse();
    if args.quick {
        args.size = 64.0;
        args.days = 120.0;
    }
    common::check_positive(&[
        ("size", args.size),
        ("dx", args.dx),
        ("u-star", args.u_star),
        ("phase-hours", args.phase_hours),
        ("days", args.days),
        ("sample-days", args.sample_days),
    ])?;
    if args
        .angles
        .iter()
        .any(|a| !(a.is_finite() && *a >= 0.0 && *a <= 180.0))
    {
        return Err("--angles must lie in [0, 180] degrees".into());
    }
    fs::create_dir_all(&args.out)?;
    println!("writing into {}", args.out.display());
    let mut summary = String::from(
        "divergence_deg,predicted_normal_deg,measured_normal_deg,coherence,wavelength_m,rms_m\n",
    );
    let mut rows = Vec::new();
    for &delta in &args.angles {
        let (samples, state) = run(&args, delta)?;
        let mut csv = String::from("day,normal_deg,coherence,wavelength_m,rms_m\n");
        for s in &samples {
            writeln!(
                csv,
                "{},{:.3},{:.4},{:.3},{:.5}",
                s.day, s.normal, s.coherence, s.wavelength, s.rms
            )?;
        }
        fs::write(args.out.join(format!("orientation_{delta}.csv")), csv)?;
        let last = samples.last().ok_or("no sample")?;
        let predicted = gross_normal(delta);
        // The measured normal from the resultant, folded into [0, 90].
        let measured = last.normal.abs();
        writeln!(
            summary,
            "{delta},{predicted:.2},{measured:.2},{:.4},{:.2},{:.4}",
            last.coherence, last.wavelength, last.rms
        )?;
        // At 90° both orientations receive the same gross transport.
        let rule = if (delta - 90.0).abs() < 1e-9 {
            "0° or 90°".to_string()
        } else {
            format!("{predicted:.1}°")
        };
        println!(
            "δ = {delta:5.1}°: crest normal {measured:5.1}° from the resultant (rule {rule}), coherence {:.3}, wavelength {:.1} m, rms relief {:.3} m",
            last.coherence, last.wavelength, last.rms
        );
        relief(
            &state,
            &args.out.join(format!("relief_{delta}.png")),
            &format!("δ = {delta}°, day {}", last.day),
        )?;
        rows.push((delta, predicted, measured, samples));
    }
    fs::write(args.out.join("summary.csv"), summary)?;
    plot(&args.out.join("bimodal_wind.png"), &rows)?;
    Ok(())
}

/// The measured normal against the divergence (with the rule), and against time.
fn plot(path: &PathBuf, rows: &[(f64, f64, f64, Vec<Sample>)]) -> Result<(), Box<dyn StdError>> {
    let root = BitMapBackend::new(path, (1100, 460)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(520);
    let mut c = ChartBuilder::on(&left)
        .caption("Crest normal under two equal winds", ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..180.0, -5.0..95.0)?;
    c.configure_mesh()
        .x_desc("divergence angle δ (°)")
        .y_desc("crest normal from the resultant (°)")
        .draw()?;
    c.draw_series(LineSeries::new(
        (0..=180).map(|d| (d as f64, gross_normal(d as f64))),
        BLUE.stroke_width(2),
    ))?
    .label("Rubin & Hunter: largest gross normal transport")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    c.draw_series(
        rows.iter()
            .map(|(d, _, m, _)| Circle::new((*d, *m), 6, RED.filled())),
    )?
    .label("dunefield, end of run")
    .legend(|(x, y)| Circle::new((x + 10, y), 5, RED.filled()));
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    let days = rows
        .iter()
        .flat_map(|r| r.3.last().map(|s| s.day))
        .fold(1.0, f64::max);
    let mut t = ChartBuilder::on(&right)
        .caption("Crest normal against time", ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..days, -5.0..95.0)?;
    t.configure_mesh()
        .x_desc("time (days)")
        .y_desc("crest normal from the resultant (°)")
        .draw()?;
    for (k, (d, _, _, samples)) in rows.iter().enumerate() {
        let colour = Palette99::pick(k).to_rgba();
        t.draw_series(LineSeries::new(
            samples.iter().skip(1).map(|s| (s.day, s.normal.abs())),
            colour.stroke_width(2),
        ))?
        .label(format!("δ = {d}°"))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    }
    t.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
