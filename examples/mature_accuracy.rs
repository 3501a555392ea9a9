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
use dunefield::analysis::profile_shift;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::{DAY, Error, HOUR, State};
use ndarray::ArrayView1;

mod common;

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

/// One run: its steps and its surface at the end of every day, or only at the end (the last
/// entry is always the final surface).
struct Run {
    label: String,
    steps: usize,
    mean_step_h: f64,
    days: Vec<Vec<f64>>,
}

impl Run {
    /// The final surface.
    fn h(&self) -> &[f64] {
        self.days.last().expect("at least the initial surface")
    }
}

/// How far `later` lies downwind of `earlier` (cells) on the cells `lo..hi`
/// ([`profile_shift`]).
fn shift(earlier: &[f64], later: &[f64], lo: i64, hi: i64, max: i64) -> Result<f64, Error> {
    profile_shift(
        ArrayView1::from(earlier),
        ArrayView1::from(later),
        lo as isize..hi as isize,
        max as usize,
    )
}

fn run(args: &Args, dt_hours: f64, label: String, daily: bool) -> Result<Run, Box<dyn StdError>> {
    let nx = (args.length / args.wind.dx).round() as usize;
    let mut state: State = dunefield::testing::developed_field(nx, 1, args.wind.dx)?;
    let mut params = StandardParams {
        u_star: args.wind.u_star,
        scheme: args.scheme.scheme(),
        allow_unstable: true,
        ..StandardParams::default()
    };
    if let Some(c) = args.deposit_limit {
        params.policy.deposit_limit = Some(c);
    }
    let mut model = standard_model(state.grid(), &params)?;
    model.init(&state)?;
    let t_end = args.days * DAY;
    let (mut steps, mut next_sample) = (0usize, DAY);
    let mut days = vec![state.h.iter().copied().collect::<Vec<f64>>()];
    while !common::reached(state.time, t_end) {
        let dt = common::fixed_or_proposed(&model, &state, dt_hours)?;
        let step = common::step_towards(t_end - state.time, dt);
        model.step(&mut state, step)?;
        steps += 1;
        if daily && (state.time >= next_sample || common::reached(state.time, t_end)) {
            days.push(state.h.iter().copied().collect());
            next_sample += DAY;
        }
    }
    if !daily {
        days.push(state.h.iter().copied().collect());
    }
    Ok(Run {
        label,
        steps,
        mean_step_h: state.time / steps as f64 / HOUR,
        days,
    })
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
    let reference = run(
        &args,
        args.reference_step,
        format!("reference {} h", args.reference_step),
        true,
    )?;
    let dunes = dunefield::testing::dune_crests(reference.h(), args.wind.dx, 41.0, 2.0);
    if dunes.is_empty() {
        return Err("the reference ends with no dune 2 m above its lowest point".into());
    }
    let half = (60.0 / args.wind.dx).round() as i64;
    let max = (30.0 / args.wind.dx).round() as i64;
    let height = |h: &[f64], c: usize| {
        let n = h.len() as i64;
        let w = (c as i64 - half..c as i64 + half).map(|i| h[i.rem_euclid(n) as usize]);
        let (lo, hi) = w.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        hi - lo
    };
    // How far each final dune of the reference travelled: followed back by the shifts that
    // lay the profile of STRIDE days before over the later one (at most 30 m), the last
    // interval shorter. Not day by day: a day's travel is a fraction of a cell, and the
    // sub-cell refinement of `profile_shift` on an evolving slip face is biased at that scale
    // (measured: a daily chain gave 260–310 m in a year at u* = 0.4 m/s and dx = 1 m, where
    // the crests moved ≈ 140 m).
    const STRIDE: usize = 10;
    let last = reference.days.len() - 1;
    let mut marks: Vec<usize> = (0..=last).step_by(STRIDE).collect();
    if marks.last() != Some(&last) {
        marks.push(last);
    }
    let travel: Vec<f64> = dunes
        .iter()
        .map(|&c| -> Result<f64, Error> {
            let (mut x, mut d) = (c as f64, 0.0);
            for pair in marks.windows(2).rev() {
                let at = x.round() as i64;
                // The window on the later day, where the dune is known to be.
                let (earlier, later) = (&reference.days[pair[0]], &reference.days[pair[1]]);
                let v = -shift(later, earlier, at - half, at + half, max)?;
                x -= v;
                d += v;
            }
            Ok(d * args.wind.dx)
        })
        .collect::<Result<_, Error>>()?;
    println!(
        "reference: {} steps; {} dunes of {} m, which travelled {} m",
        reference.steps,
        dunes.len(),
        dunes
            .iter()
            .map(|&c| format!("{:.1}", height(reference.h(), c)))
            .collect::<Vec<_>>()
            .join(", "),
        travel
            .iter()
            .map(|d| format!("{d:.1}"))
            .collect::<Vec<_>>()
            .join(", ")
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
        let r = run(&args, dt, label, false)?;
        let mut shifts = Vec::new();
        let mut heights = Vec::new();
        let mut relative = Vec::new();
        for (&c, &d) in dunes.iter().zip(&travel) {
            // How far the run's dune lies downwind (+) of the reference's.
            let s =
                args.wind.dx * shift(reference.h(), r.h(), c as i64 - half, c as i64 + half, max)?;
            let dh = 100.0 * (height(r.h(), c) / height(reference.h(), c) - 1.0);
            csv.write_record([
                r.label.clone(),
                r.steps.to_string(),
                format!("{:.4}", r.mean_step_h),
                format!("{:.1}", c as f64 * args.wind.dx),
                format!("{s:.4}"),
                format!("{d:.4}"),
                format!("{dh:.4}"),
            ])?;
            shifts.push(s);
            relative.push(100.0 * s / d);
            heights.push(dh);
        }
        let mean = shifts.iter().sum::<f64>() / shifts.len() as f64;
        let mean_relative = relative.iter().sum::<f64>() / relative.len() as f64;
        let (hlo, hhi) = heights
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        println!(
            "| {} | {} | {:.2} | {} | {:+.2} m | {:+.2} % | {:+.1} to {:+.1} % |",
            r.label,
            r.steps,
            r.mean_step_h,
            shifts
                .iter()
                .map(|s| format!("{s:+.1}"))
                .collect::<Vec<_>>()
                .join(" "),
            mean,
            mean_relative,
            hlo,
            hhi
        );
    }
    csv.flush()?;
    Ok(())
}
