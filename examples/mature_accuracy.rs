//! How long a step a mature dune field can take: the developed field of
//! `dunefield::testing::developed_field` (dunes of 3–7 m on a 2 m sand bed, one per 128 cells,
//! periodic profile) run at several steps and compared dune by dune with a run at a small
//! reference step. For each dune of the reference's final profile (a crest of its 41-m running
//! mean at least 2 m above the lowest point) the table gives how far the run's dune lies behind
//! (−) or ahead of it (the least-squares shift of the profiles within ±60 m of the crest) and
//! how much its height differs; as the scale, how far the reference's dune travelled (followed
//! back ten days at a time). `output/mature_accuracy/dunes.csv` has the numbers per dune;
//! `docs/notes/2026-12-time-stepping-log.md` §9 the results.
//!
//! ```sh
//! cargo run --release --example mature_accuracy                    # u* 0.5, dx 1 m, one year
//! cargo run --release --example mature_accuracy -- --dx 2
//! cargo run --release --example mature_accuracy -- --scheme rk4 --steps 0,3
//! ```

use std::error::Error as StdError;
use std::fs;
use std::path::PathBuf;

use clap::Parser;
use dunefield::standard::StandardParams;

mod common;
#[path = "common/mature.rs"]
mod mature;

/// A year of a mature field at several steps against a small reference step.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    wind: common::WindAndGrid,
    /// Length of the periodic profile, m (one dune per 128 cells).
    #[arg(long, default_value_t = 1024.0)]
    length: f64,
    /// Simulated days.
    #[arg(long, default_value_t = 365.0)]
    days: f64,
    /// Time integrator (also of the reference).
    #[arg(long, value_enum, default_value_t = common::SchemeArg::SspRk3)]
    scheme: common::SchemeArg,
    /// Steps to compare, hours; 0 = the standard model's proposal before every step.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.0, 2.0, 3.0])]
    steps: Vec<f64>,
    /// Deposit condition of the proposed step (`StepPolicy::deposit_limit`; the standard
    /// model's default is 1).
    #[arg(long)]
    deposit_limit: Option<f64>,
    /// Step of the reference run, hours.
    #[arg(long, default_value_t = 0.1)]
    reference_step: f64,
    /// Output folder.
    #[arg(long, default_value = "output/mature_accuracy")]
    out: PathBuf,
}

impl Args {
    /// The model's parameters: the wind, the scheme and the deposit condition.
    fn params(&self) -> StandardParams {
        let mut params = StandardParams {
            u_star: self.wind.u_star,
            scheme: self.scheme.scheme(),
            allow_unstable: true,
            ..StandardParams::default()
        };
        if let Some(c) = self.deposit_limit {
            params.policy.deposit_limit = Some(c);
        }
        params
    }

    /// A run at fixed steps of `dt` hours, or at the proposal for `dt = 0`.
    fn run(&self, dt: f64, label: String, daily: bool) -> Result<mature::Run, Box<dyn StdError>> {
        let (length, dx, days) = (self.length, self.wind.dx, self.days);
        mature::run(&self.params(), length, dx, days, dt, label, daily)
    }
}

/// The options a run needs, checked before anything runs.
fn check(args: &Args) -> Result<(), String> {
    common::check_positive(&[
        ("u-star", args.wind.u_star),
        ("dx", args.wind.dx),
        ("days", args.days),
        ("reference-step", args.reference_step),
    ])?;
    if !(args.length >= 256.0 && args.length.is_finite()) {
        return Err(format!(
            "--length must be at least 256 m (two dunes), got {}",
            args.length
        ));
    }
    if let Some(s) = args.steps.iter().find(|s| !(s.is_finite() && **s >= 0.0)) {
        return Err(format!(
            "--steps must be ≥ 0 hours (0 = the proposed step), got {s}"
        ));
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn StdError>> {
    let args = Args::parse();
    check(&args)?;
    fs::create_dir_all(&args.out)?;
    println!("writing to {}", args.out.display());
    println!(
        "developed field, {} m at dx = {} m, u* = {} m/s, {:?}, {} days; reference step {} h; deposit limit {:?}",
        args.length,
        args.wind.dx,
        args.wind.u_star,
        args.scheme.scheme(),
        args.days,
        args.reference_step,
        args.deposit_limit
    );
    let reference = mature::Reference::new(
        args.run(
            args.reference_step,
            format!("reference {} h", args.reference_step),
            true,
        )?,
        args.wind.dx,
    )?;
    let list = |v: &[f64]| {
        v.iter()
            .map(|d| format!("{d:.1}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!(
        "reference: {} steps; {} dunes of {} m, which travelled {} m",
        reference.run.steps,
        reference.crests.len(),
        list(&reference.heights()),
        list(&reference.travel)
    );
    let mut csv = csv::Writer::from_path(args.out.join("dunes.csv"))?;
    csv.write_record([
        "run_label",
        "steps_count",
        "mean_step_h",
        "dune_crest_m",
        "shift_m",
        "reference_travel_m",
        "height_change_pct",
    ])?;
    println!(
        "\n| step | steps | mean step (h) | shift of each dune (m) | mean shift | shift / travel | heights |"
    );
    println!("|---|---|---|---|---|---|---|");
    for &dt in &args.steps {
        let label = if dt > 0.0 {
            format!("{dt} h")
        } else {
            "proposed".to_string()
        };
        let r = args.run(dt, label, false)?;
        let dunes = reference.compare(&r)?;
        for d in &dunes {
            csv.write_record([
                r.label.clone(),
                r.steps.to_string(),
                format!("{:.4}", r.mean_step_h),
                format!("{:.1}", d.crest_m),
                format!("{:.4}", d.shift_m),
                format!("{:.4}", d.travel_m),
                format!("{:.4}", d.height_change_pct),
            ])?;
        }
        let mean = dunes.iter().map(|d| d.shift_m).sum::<f64>() / dunes.len() as f64;
        let (hlo, hhi) = dunes
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), d| {
                (a.min(d.height_change_pct), b.max(d.height_change_pct))
            });
        println!(
            "| {} | {} | {:.2} | {} | {:+.2} m | {:+.2} % | {:+.1} to {:+.1} % |",
            r.label,
            r.steps,
            r.mean_step_h,
            dunes
                .iter()
                .map(|d| format!("{:+.1}", d.shift_m))
                .collect::<Vec<_>>()
                .join(" "),
            mean,
            mature::mean_relative_shift_pct(&dunes),
            hlo,
            hhi
        );
    }
    csv.flush()?;
    Ok(())
}
