//! The laws of an influx field from a run's snapshots: reads the `snapshots.nc` and `case.toml`
//! that `dunefield run` writes (for example of `cases/influx_field.toml` at another grid
//! spacing or wind), finds the dunes of each log-spaced sample, tracks their crests to the
//! partner snapshot after it, and fits the growth, spacing and migration laws as
//! `influx_field` does — with a dune analysis chosen here, so one run can be analysed in
//! several ways without running it again.
//!
//! By default a dune is a crest with a slip face that drops at least half its height
//! (`DuneParams::min_slip_drop`); the other crests are superimposed bedforms, counted apart.
//! `--slip-drop 0` counts every crest of prominence `--min-height` (`influx_field`'s analysis).
//! `--crest-fit`, `--brinks`, `--fit-from` and `--bins` change how the velocities are measured
//! and fitted.
//!
//! ```sh
//! cargo run --release --features cli --bin dunefield -- run cases/influx_field.toml \
//!     --set model.u_star=0.4 --set grid.dx=0.5 --set grid.nx=8000 \
//!     --set 'output.dir="output/influx_dx0.5"'
//! cargo run --release --features case --example field_laws -- output/influx_dx0.5
//! ```
//!
//! Writes `timeseries.csv`, `dunes.csv`, `velocity.csv` (as `influx_field`) and `bedforms.csv`
//! (per sample: count, mean and largest relief of the superimposed bedforms, and their mean
//! wavelength over neighbours less than 50 m apart) into `--out` (default: the run's folder,
//! under `laws/`).

use std::error::Error as StdError;
use std::path::PathBuf;

use clap::Parser;
use dunefield::YEAR;
use dunefield::analysis::{CrestFit, Dune, DuneParams, bedforms_in_slice};
use dunefield::case::Case;
use dunefield::netcdf::Reader;

mod common;
#[path = "common/laws.rs"]
mod laws;

use laws::{Laws, Sample, tracked_velocities};

/// The laws of an influx field from the snapshots of a case run.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// The run's output folder (with `snapshots.nc` and `case.toml`).
    run: PathBuf,
    /// Smallest crest prominence, m.
    #[arg(long, default_value_t = 0.1)]
    min_height: f64,
    /// A dune's slip face drops at least this fraction of its height (0: every crest is a dune).
    #[arg(long, default_value_t = 0.5)]
    slip_drop: f64,
    /// Sub-cell crest estimate.
    #[arg(long, value_enum, default_value_t = Fit::Lines)]
    crest_fit: Fit,
    /// Track the brinks of dunes with a slip face instead of their crests.
    #[arg(long)]
    brinks: bool,
    /// Fit the laws from this fraction of the run's duration on.
    #[arg(long, default_value_t = 0.01)]
    fit_from: f64,
    /// Use only the records up to this model time, years (a run still going, or the same
    /// horizon for runs of different lengths); the fits then start at `--fit-from` of it.
    #[arg(long)]
    until: Option<f64>,
    /// Height bins of Bagnold's fit.
    #[arg(long, default_value_t = 20)]
    bins: usize,
    /// Output folder (default: `<run>/laws`).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The sub-cell crest estimate (`--crest-fit`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Fit {
    Lines,
    Parabola,
}

/// The record nearest to `t` among `times`, if within a relative 1e-6 (or 1 s).
fn record_at(times: &[f64], t: f64) -> Option<usize> {
    let (k, d) = times
        .iter()
        .map(|&x| (x - t).abs())
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    (d <= (1e-6 * t).max(1.0)).then_some(k)
}

fn main() -> Result<(), Box<dyn StdError>> {
    let args = Args::parse();
    if !(args.slip_drop >= 0.0 && args.slip_drop <= 1.0) {
        return Err(format!("--slip-drop must be in [0, 1], got {}", args.slip_drop).into());
    }
    let case = Case::load(args.run.join("case.toml"), &[])?;
    let grid = case.grid()?;
    let file = Reader::open(args.run.join("snapshots.nc"))?;
    let mut times = file.series("time")?;
    if let Some(until) = args.until {
        // A record being written when the file was read is left out with the limit.
        times.retain(|&t| t <= until * YEAR * (1.0 + 1e-9));
    }
    let Some(log) = &case.output.log else {
        return Err("the case has no output.log: no log-spaced samples to fit".into());
    };
    let t_end = *times.last().ok_or("the file has no records")?;
    let fit = match args.crest_fit {
        Fit::Lines => CrestFit::Lines,
        Fit::Parabola => CrestFit::Parabola,
    };
    if !(args.fit_from > 0.0 && args.fit_from < 1.0) || args.bins < 2 {
        return Err("--fit-from must be in (0, 1) and --bins at least 2".into());
    }
    let mut params = DuneParams::new(args.min_height, 20.0)?.with_crest_fit(fit);
    if args.slip_drop > 0.0 {
        params = params.with_min_slip_drop(args.slip_drop);
    }
    let out = args.out.clone().unwrap_or_else(|| args.run.join("laws"));
    std::fs::create_dir_all(&out)?;
    println!(
        "{}: {} records to {:.2} yr, {grid}; writing to {}",
        args.run.display(),
        times.len(),
        t_end / YEAR,
        out.display()
    );
    let mut sample_times = log.times(case.run.duration.0);
    sample_times.retain(|&t| t <= t_end * (1.0 + 1e-9));
    let analyse = |record: usize| -> Result<(Vec<Dune>, Vec<Dune>), Box<dyn StdError>> {
        let h = file.field("h", Some(record as u64))?;
        let mut found = bedforms_in_slice(h.row(0), grid.dx(), false, &params)?;
        if args.brinks {
            // A dune with a slip face is placed at its brink (its crest otherwise).
            for d in &mut found.dunes {
                d.crest_x = d.brink_x().unwrap_or(d.crest_x);
            }
        }
        Ok((found.dunes, found.superimposed))
    };
    let (mut samples, mut velocities) = (Vec::new(), Vec::new());
    let mut bedforms = csv::Writer::from_path(out.join("bedforms.csv"))?;
    bedforms.write_record([
        "time_yr",
        "dunes_count",
        "bedforms_count",
        "mean_relief_m",
        "max_relief_m",
        "mean_wavelength_m",
    ])?;
    for (k, &t) in sample_times.iter().enumerate() {
        let Some(r) = record_at(&times, t) else {
            continue;
        };
        let (dunes, superimposed) = analyse(r)?;
        let reliefs: Vec<f64> = superimposed.iter().map(|d| d.prominence).collect();
        let waves: Vec<f64> = superimposed
            .windows(2)
            .map(|w| w[1].crest_x - w[0].crest_x)
            .filter(|&d| d < 50.0)
            .collect();
        let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
        bedforms.write_record([
            format!("{:.6}", times[r] / YEAR),
            dunes.len().to_string(),
            superimposed.len().to_string(),
            common::opt4(mean(&reliefs)),
            common::opt4(reliefs.iter().copied().reduce(f64::max)),
            common::opt4(mean(&waves)),
        ])?;
        // The partner: the record after the sample nearest to a third of the way to the next.
        if let Some(&next) = sample_times.get(k + 1) {
            let target = t + (next - t) / 3.0;
            let partner = (r + 1..times.len())
                .take_while(|&p| times[p] < next * (1.0 - 1e-9))
                .min_by(|&a, &b| {
                    (times[a] - target)
                        .abs()
                        .total_cmp(&(times[b] - target).abs())
                });
            if let Some(p) = partner {
                let (after, _) = analyse(p)?;
                let before = Sample {
                    t: times[r],
                    dunes: dunes.clone(),
                };
                velocities.extend(tracked_velocities(&before, &after, times[p], &grid)?);
            }
        }
        samples.push(Sample { t: times[r], dunes });
    }
    bedforms.flush()?;
    if samples.is_empty() {
        return Err("no record lies at the case's log-spaced sample times".into());
    }
    laws::write_timeseries(&out.join("timeseries.csv"), &samples)?;
    laws::write_dunes(&out.join("dunes.csv"), &samples)?;
    laws::write_velocities(&out.join("velocity.csv"), &velocities)?;
    let rule = if args.slip_drop > 0.0 {
        format!("slip face dropping ≥ {} of the height", args.slip_drop)
    } else {
        "every crest".to_string()
    };
    println!(
        "{} samples, {} velocities; dunes: prominence ≥ {} m, {rule}",
        samples.len(),
        velocities.len(),
        args.min_height
    );
    Laws::fitted(&samples, &velocities, args.fit_from * t_end, args.bins).print(&samples);
    Ok(())
}
