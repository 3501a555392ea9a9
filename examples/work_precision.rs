//! The work–precision diagram of the time stepping: processor seconds per simulated year
//! against the migration error of mature dunes, for each scheme and step policy, at several
//! winds and grid spacings.
//!
//! Each case is a year of the developed periodic field of `dunefield::testing::developed_field`
//! (1024 m; dunes of 3–7 m growing to 5–11 m) run with one policy and compared dune by dune
//! with a run at a 0.1-h step (SSP-RK3): the error is the mean shift of the dunes as a share of
//! how far they travelled (`examples/common/mature.rs`). The policies:
//!
//! * `fixed`: SSP-RK3 at fixed steps;
//! * `deposit`: SSP-RK3 at the proposed step with `StepPolicy::deposit_limit` set to 0.25, 0.5
//!   and off;
//! * `migration`: SSP-RK3 at the proposed step of `StepPolicy::for_migration` at 0.5 %, 1 % and
//!   1.5 % (the default policy, ringed in the figure);
//! * `flat-bed`: the proposed step with the flat-bed `StepPolicy::tolerance` at 0.3 % and 3 %
//!   (default 1 %);
//! * `rk4`: RK4 at the proposed step, deposit limit 0.5, 1 and off;
//! * `adaptive`: SSP-RK3 with the adaptive control (`StepControl::default()`).
//!
//! Writes `work_precision.csv` (one row per case) and `work_precision.png` (one panel per wind
//! and spacing) to `--out`. The default set (3 winds × 2 spacings × 16 runs) takes about 10
//! processor minutes; `--jobs 2` runs two cases at a time (each case's time is its own
//! thread's processor time).
//!
//! ```sh
//! cargo run --release --example work_precision                      # the full diagram
//! cargo run --release --example work_precision -- --u-star 0.45 --dx 2 --days 120
//! ```

use std::error::Error as StdError;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use clap::Parser;
use dunefield::YEAR;
use dunefield::integrator::{Scheme, StepControl, StepPolicy};
use dunefield::standard::StandardParams;

mod common;
#[path = "common/mature.rs"]
mod mature;

/// Processor time per simulated year against migration error, per scheme and policy.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Shear velocities, m/s.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.4, 0.45, 0.5])]
    u_star: Vec<f64>,
    /// Grid spacings, m.
    #[arg(long, value_delimiter = ',', default_values_t = vec![1.0, 2.0])]
    dx: Vec<f64>,
    /// Length of the periodic profile, m (one dune per 128 cells).
    #[arg(long, default_value_t = 1024.0)]
    length: f64,
    /// Simulated days.
    #[arg(long, default_value_t = 365.0)]
    days: f64,
    /// Step of the reference runs, hours.
    #[arg(long, default_value_t = 0.1)]
    reference_step: f64,
    /// Cases run at a time.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Output folder.
    #[arg(long, default_value = "output/work_precision")]
    out: PathBuf,
}

/// One policy of the diagram.
#[derive(Debug, Clone)]
struct Policy {
    /// The family (one line in the figure).
    family: &'static str,
    label: String,
    scheme: Scheme,
    /// Fixed step, hours; 0 = the proposal before every step.
    dt_hours: f64,
    deposit_limit: Option<f64>,
    flat_bed_tolerance: Option<f64>,
    control: bool,
}

impl Policy {
    fn new(family: &'static str, label: String) -> Self {
        Policy {
            family,
            label,
            scheme: Scheme::SspRk3,
            dt_hours: 0.0,
            deposit_limit: StandardParams::default().policy.deposit_limit,
            flat_bed_tolerance: None,
            control: false,
        }
    }

    fn params(&self, u_star: f64) -> StandardParams {
        let mut params = StandardParams {
            u_star,
            scheme: self.scheme,
            allow_unstable: true,
            control: self.control.then(StepControl::default),
            ..StandardParams::default()
        };
        params.policy.deposit_limit = self.deposit_limit;
        if let Some(t) = self.flat_bed_tolerance {
            params.policy.tolerance = t;
        }
        params
    }
}

/// The policies of the diagram (module docs).
fn policies() -> Vec<Policy> {
    let mut list = Vec::new();
    for dt in [0.5, 1.0, 2.0, 3.0] {
        list.push(Policy {
            dt_hours: dt,
            ..Policy::new("fixed", format!("fixed {dt} h"))
        });
    }
    for c in [Some(0.25), Some(0.5), None] {
        let name = c.map_or("off".to_string(), |c| c.to_string());
        list.push(Policy {
            deposit_limit: c,
            ..Policy::new("deposit", format!("deposit {name}"))
        });
    }
    for t in [0.005, 0.01, 0.015] {
        list.push(Policy {
            deposit_limit: StepPolicy::for_migration(t)
                .expect("a valid tolerance")
                .deposit_limit,
            ..Policy::new("migration", format!("migration {t}"))
        });
    }
    for t in [0.003, 0.03] {
        list.push(Policy {
            flat_bed_tolerance: Some(t),
            ..Policy::new("flat-bed", format!("flat-bed tolerance {t}"))
        });
    }
    for c in [Some(0.5), Some(1.0), None] {
        let name = c.map_or("off".to_string(), |c| c.to_string());
        list.push(Policy {
            scheme: Scheme::Rk4,
            deposit_limit: c,
            ..Policy::new("rk4", format!("rk4, deposit {name}"))
        });
    }
    list.push(Policy {
        control: true,
        ..Policy::new("adaptive", "adaptive".to_string())
    });
    list
}

/// One row of the diagram.
#[derive(Debug, Clone)]
struct Point {
    u_star: f64,
    dx: f64,
    family: &'static str,
    label: String,
    steps: usize,
    mean_step_h: f64,
    seconds_per_year: f64,
    /// Mean shift of the dunes as a share of their travel, % (− behind).
    error_pct: f64,
    /// Largest and smallest height change of a dune, %.
    height_pct: (f64, f64),
}

/// The diagram at one wind and spacing: the reference, then every policy.
fn case(args: &Args, u_star: f64, dx: f64) -> Result<Vec<Point>, Box<dyn StdError + Send + Sync>> {
    let fail = |e: Box<dyn StdError>| -> Box<dyn StdError + Send + Sync> { e.to_string().into() };
    let reference_params = Policy::new("reference", String::new()).params(u_star);
    let reference = mature::run(
        &reference_params,
        args.length,
        dx,
        args.days,
        args.reference_step,
        format!("reference {} h", args.reference_step),
        true,
    )
    .map_err(fail)?;
    let reference = mature::Reference::new(reference, dx).map_err(fail)?;
    let years = args.days * dunefield::DAY / YEAR;
    let mut points = Vec::new();
    for p in policies() {
        let run = mature::run(
            &p.params(u_star),
            args.length,
            dx,
            args.days,
            p.dt_hours,
            p.label.clone(),
            false,
        )
        .map_err(fail)?;
        let dunes = reference.compare(&run)?;
        let height_pct = dunes
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), d| {
                (a.min(d.height_change_pct), b.max(d.height_change_pct))
            });
        let point = Point {
            u_star,
            dx,
            family: p.family,
            label: p.label,
            steps: run.steps,
            mean_step_h: run.mean_step_h,
            seconds_per_year: run.seconds / years,
            error_pct: mature::mean_relative_shift_pct(&dunes),
            height_pct,
        };
        println!(
            "u* {u_star} dx {dx}: {:<24} {:>6} steps, mean {:.2} h, {:.2} s/yr, {:+.3} %",
            point.label, point.steps, point.mean_step_h, point.seconds_per_year, point.error_pct
        );
        points.push(point);
    }
    Ok(points)
}

fn check(args: &Args) -> Result<(), String> {
    let mut options = vec![
        ("length", args.length),
        ("days", args.days),
        ("reference-step", args.reference_step),
    ];
    options.extend(args.u_star.iter().map(|&u| ("u-star", u)));
    options.extend(args.dx.iter().map(|&d| ("dx", d)));
    common::check_positive(&options)?;
    if args.length < 256.0 {
        return Err(format!(
            "--length must be at least 256 m (two dunes), got {}",
            args.length
        ));
    }
    if args.jobs == 0 {
        return Err("--jobs must be at least 1".into());
    }
    Ok(())
}

fn write_csv(path: &Path, points: &[Point]) -> Result<(), Box<dyn StdError>> {
    let mut csv = csv::Writer::from_path(path)?;
    csv.write_record([
        "u_star_m_per_s",
        "dx_m",
        "family_id",
        "policy_id",
        "steps_count",
        "mean_step_h",
        "cpu_s_per_yr",
        "migration_error_frac",
        "height_change_min_frac",
        "height_change_max_frac",
    ])?;
    for p in points {
        csv.write_record([
            p.u_star.to_string(),
            p.dx.to_string(),
            p.family.to_string(),
            p.label.clone(),
            p.steps.to_string(),
            format!("{:.4}", p.mean_step_h),
            format!("{:.4}", p.seconds_per_year),
            format!("{:.6}", p.error_pct / 100.0),
            format!("{:.6}", p.height_pct.0 / 100.0),
            format!("{:.6}", p.height_pct.1 / 100.0),
        ])?;
    }
    csv.flush()?;
    Ok(())
}

/// The smallest error drawn, %: the reference's own error is of this order.
const ERROR_FLOOR: f64 = 0.01;

fn plot(
    path: &Path,
    points: &[Point],
    winds: &[f64],
    spacings: &[f64],
) -> Result<(), Box<dyn StdError>> {
    use plotters::prelude::*;
    let (cols, rows) = (winds.len(), spacings.len());
    let root = BitMapBackend::new(path, (420 * cols as u32, 360 * rows as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let families = [
        "fixed",
        "deposit",
        "migration",
        "flat-bed",
        "rk4",
        "adaptive",
    ];
    let colours = [BLUE, RED, CYAN, GREEN, MAGENTA, BLACK];
    let err = |p: &Point| p.error_pct.abs().max(ERROR_FLOOR);
    let (e_lo, e_hi) = points.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(err(p)), b.max(err(p)))
    });
    let (s_lo, s_hi) = points.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.seconds_per_year), b.max(p.seconds_per_year))
    });
    let panels = root.split_evenly((rows, cols));
    for (k, area) in panels.iter().enumerate() {
        let (dx, u) = (spacings[k / cols], winds[k % cols]);
        let mut chart = ChartBuilder::on(area)
            .caption(format!("u* = {u} m/s, dx = {dx} m"), ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d(
                (e_lo * 0.8..e_hi * 1.25).log_scale(),
                (s_lo * 0.8..s_hi * 1.25).log_scale(),
            )?;
        chart
            .configure_mesh()
            .x_desc("|migration error| (% of travel)")
            .y_desc("CPU s per simulated year")
            .draw()?;
        for (family, colour) in families.iter().zip(colours) {
            let mut line: Vec<(f64, f64)> = points
                .iter()
                .filter(|p| p.u_star == u && p.dx == dx && p.family == *family)
                .map(|p| (err(p), p.seconds_per_year))
                .collect();
            line.sort_by(|a, b| a.1.total_cmp(&b.1));
            chart
                .draw_series(LineSeries::new(line.clone(), colour.stroke_width(1)))?
                .label(*family)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour));
            chart.draw_series(line.iter().map(|&c| Circle::new(c, 3, colour.filled())))?;
        }
        // The standard model's default policy, ringed.
        for p in points
            .iter()
            .filter(|p| p.u_star == u && p.dx == dx && p.label == "migration 0.015")
        {
            chart.draw_series(std::iter::once(Circle::new(
                (err(p), p.seconds_per_year),
                7,
                BLACK.stroke_width(1),
            )))?;
        }
        if k == 0 {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()?;
        }
    }
    root.present()?;
    Ok(())
}

fn main() -> Result<(), Box<dyn StdError>> {
    let args = Args::parse();
    check(&args)?;
    fs::create_dir_all(&args.out)?;
    println!(
        "writing to {}; {} m periodic profile, {} days, reference step {} h; time: {}",
        args.out.display(),
        args.length,
        args.days,
        args.reference_step,
        if mature::thread_cpu_seconds().is_some() {
            "processor time of each case's thread"
        } else {
            "wall time (no processor clock here)"
        }
    );
    let cases: Vec<(f64, f64)> = args
        .dx
        .iter()
        .flat_map(|&dx| args.u_star.iter().map(move |&u| (u, dx)))
        .collect();
    let queue = Mutex::new(cases.clone().into_iter());
    let results = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..args.jobs.min(cases.len()) {
            s.spawn(|| {
                loop {
                    let next = queue.lock().expect("queue").next();
                    let Some((u, dx)) = next else { break };
                    let r = case(&args, u, dx);
                    results.lock().expect("results").push(((u, dx), r));
                }
            });
        }
    });
    let mut points = Vec::new();
    let mut results = results.into_inner().expect("results");
    results.sort_by(|a, b| {
        let key = |x: &(f64, f64)| (x.1, x.0);
        key(&a.0).partial_cmp(&key(&b.0)).expect("finite")
    });
    for ((u, dx), r) in results {
        points.extend(r.map_err(|e| format!("u* {u}, dx {dx}: {e}"))?);
    }
    write_csv(&args.out.join("work_precision.csv"), &points)?;
    plot(
        &args.out.join("work_precision.png"),
        &points,
        &args.u_star,
        &args.dx,
    )?;
    println!("\n| u* (m/s) | dx (m) | policy | mean step (h) | CPU s/yr | migration error |");
    println!("|---|---|---|---|---|---|");
    for p in &points {
        println!(
            "| {} | {} | {} | {:.2} | {:.2} | {:+.2} % |",
            p.u_star, p.dx, p.label, p.mean_step_h, p.seconds_per_year, p.error_pct
        );
    }
    Ok(())
}
