//! One dune in a periodic profile, migrating with a steady shape, at several steps: how its
//! speed depends on the step. The smallest case of the mature-field lag of
//! `docs/notes/2026-12-time-stepping-log.md` §9 — a few seconds per run instead of the hours of
//! `mature_accuracy`.
//!
//! A 6 m dune (`testing::dune_field`) on a 2 m sand bed is spun up at `--spin-up-step` for
//! `--spin-up` days; from that state each step of `--steps` runs `--days` more. The dune's
//! position is the phase of the first Fourier mode of the profile (a sub-cell measure that needs
//! no crest or brink), sampled daily; its speed is the mean over the second half of the run.
//! Also per run, averaged over the daily samples: the highest cell, the largest face flux, and
//! the coefficient of variation of the shear stress outside the bubbles (how strong the
//! superimposed bedforms on the windward side are); and the run's deposit number
//! `r = |q|max dt / (ρsand tan θ dx²)` (`docs/notes/2026-12-time-stepping-log.md` §7) with the
//! first run's largest flux and the run's mean step. Writes `speeds.csv` into `--out`.
//!
//! ```sh
//! cargo run --release --example single_dune_step                   # u* 0.5, dx 1 m
//! cargo run --release --example single_dune_step -- --dx 2 --u-star 0.4
//! ```

use std::error::Error as StdError;
use std::fs;
use std::path::PathBuf;

use clap::Parser;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::{Dune, dune_field};
use dunefield::{DAY, HOUR, State};

mod common;

/// One dune's steady migration speed at several steps.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    wind: common::WindAndGrid,
    /// Length of the periodic profile, m.
    #[arg(long, default_value_t = 128.0)]
    length: f64,
    /// Spin-up, days (at `--spin-up-step`).
    #[arg(long, default_value_t = 150.0)]
    spin_up: f64,
    /// Step of the spin-up, hours.
    #[arg(long, default_value_t = 0.25)]
    spin_up_step: f64,
    /// Days run at each step after the spin-up.
    #[arg(long, default_value_t = 60.0)]
    days: f64,
    /// Steps to compare, hours; 0 = the standard model's proposal before every step. The first
    /// is the reference of the lag column.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.1, 0.25, 0.5, 1.0, 2.0, 3.0, 0.0])]
    steps: Vec<f64>,
    /// Time integrator.
    #[arg(long, value_enum, default_value_t = common::SchemeArg::SspRk3)]
    scheme: common::SchemeArg,
    /// Output folder.
    #[arg(long, default_value = "output/single_dune_step")]
    out: PathBuf,
}

/// The coefficient of variation of `tau_x` over the cells outside the bubbles.
fn shear_variation(state: &State) -> f64 {
    let (mut n, mut sum, mut sq) = (0.0, 0.0, 0.0);
    for (t, _) in state
        .tau_x
        .iter()
        .zip(state.bubble.iter())
        .filter(|&(_, b)| !b)
    {
        n += 1.0;
        sum += t;
        sq += t * t;
    }
    let mean = sum / n;
    (sq / n - mean * mean).max(0.0).sqrt() / mean
}

/// What one run measured.
struct Measured {
    step_h: f64,
    steps: usize,
    travel: f64,
    speed: f64,
    crest: f64,
    q_max: f64,
    shear_cv: f64,
}

/// Runs `days` from `start` at steps of `step_h` hours (0: the model's proposal).
fn run(
    start: &State,
    params: &StandardParams,
    step_h: f64,
    days: usize,
    length: f64,
) -> Result<Measured, Box<dyn StdError>> {
    let mut state = start.clone();
    let mut model = standard_model(state.grid(), params)?;
    model.init(&state)?;
    let k = 2.0 * std::f64::consts::PI / length;
    let t0 = state.time;
    let mut last = common::first_mode_position(&state, k);
    let mut travelled = vec![0.0];
    let (mut crest, mut q_max, mut shear_cv) = (0.0, 0.0, 0.0);
    let mut steps = 0;
    for day in 1..=days {
        let t_end = t0 + day as f64 * DAY;
        while !common::reached(state.time, t_end) {
            let dt = common::fixed_or_proposed(&model, &state, step_h)?;
            let dt = common::step_towards(t_end - state.time, dt);
            model.step(&mut state, dt)?;
            steps += 1;
        }
        // Unwrapped: a day's travel is far below half the profile.
        let p = common::first_mode_position(&state, k);
        let d = (p - last + length / 2.0).rem_euclid(length) - length / 2.0;
        last = p;
        travelled.push(travelled[day - 1] + d);
        crest += state.h.iter().fold(f64::MIN, |a, &b| a.max(b));
        q_max += state.qx.iter().fold(f64::MIN, |a, &b| a.max(b));
        shear_cv += shear_variation(&state);
    }
    let half = days / 2;
    let n = days as f64;
    Ok(Measured {
        step_h: (days as f64 * DAY / steps as f64) / HOUR,
        steps,
        travel: travelled[days],
        speed: (travelled[days] - travelled[half]) / ((days - half) as f64 * DAY),
        crest: crest / n,
        q_max: q_max / n,
        shear_cv: shear_cv / n,
    })
}

fn main() -> Result<(), Box<dyn StdError>> {
    let args = Args::parse();
    common::check_positive(&[
        ("u-star", args.wind.u_star),
        ("dx", args.wind.dx),
        ("length", args.length),
        ("spin-up-step", args.spin_up_step),
    ])?;
    if args.steps.is_empty() || args.steps.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
        return Err(format!("--steps must be finite and >= 0, got {:?}", args.steps).into());
    }
    if !(args.days >= 2.0 && args.days.is_finite() && args.spin_up >= 0.0) {
        return Err("--days must be at least 2 and --spin-up at least 0".into());
    }
    fs::create_dir_all(&args.out)?;
    println!("output folder: {}", args.out.display());
    let nx = (args.length / args.wind.dx).round() as usize;
    let grid = Grid::profile(nx, args.wind.dx, BoundaryKind::Periodic)?;
    let dune = Dune {
        crest_x: args.length / 2.0,
        height: 6.0,
        windward_slope: 0.12,
        crest_slope_fraction: 0.3,
        lee_angle_deg: 34.0,
        sway: 0.0,
    };
    let mut state = dune_field(&grid, 2.0, &[dune])?;
    let params = StandardParams {
        u_star: args.wind.u_star,
        scheme: args.scheme.scheme(),
        allow_unstable: true,
        ..StandardParams::default()
    };
    let mut model = standard_model(&grid, &params)?;
    model.init(&state)?;
    let t_spin = args.spin_up * DAY;
    while !common::reached(state.time, t_spin) {
        let dt = common::step_towards(t_spin - state.time, args.spin_up_step * HOUR);
        model.step(&mut state, dt)?;
    }
    println!(
        "u* = {} m/s, dx = {} m, {} m periodic, {:?}; spun up {} days at {} h",
        args.wind.u_star, args.wind.dx, args.length, args.scheme, args.spin_up, args.spin_up_step
    );
    let mut csv = csv::Writer::from_path(args.out.join("speeds.csv"))?;
    csv.write_record([
        "step_h",
        "mean_step_h",
        "steps_count",
        "travel_m",
        "speed_m_per_yr",
        "lag_frac",
        "crest_m",
        "q_max_kg_per_m_s",
        "shear_cv_ratio",
        "deposit_number_ratio",
    ])?;
    println!(
        "step (h) | mean (h) | steps | travel (m) | speed (m/yr) | against the first | crest (m) | largest flux | shear cv | deposit number"
    );
    // The deposit number r = |q|max dt / (ρsand tan θ dx²) of
    // `docs/notes/2026-12-time-stepping-log.md` §7, with the first run's largest flux.
    let capacity = params.rho_sand
        * params.avalanche.repose_angle_deg.to_radians().tan()
        * args.wind.dx
        * args.wind.dx;
    let (mut reference, mut q_reference) = (None, None);
    for &step in &args.steps {
        let m = run(
            &state,
            &params,
            step,
            args.days.round() as usize,
            args.length,
        )?;
        let speed = m.speed * dunefield::YEAR;
        let r = *reference.get_or_insert(speed);
        let lag = speed / r - 1.0;
        let deposit = *q_reference.get_or_insert(m.q_max) * m.step_h * HOUR / capacity;
        let label = if step > 0.0 {
            format!("{step:8.2}")
        } else {
            "proposed".to_string()
        };
        println!(
            "{label} | {:8.2} | {:5} | {:10.3} | {:12.2} | {:+16.2} % | {:9.3} | {:12.4} | {:8.3} | {:14.2}",
            m.step_h,
            m.steps,
            m.travel,
            speed,
            100.0 * lag,
            m.crest,
            m.q_max,
            m.shear_cv,
            deposit
        );
        csv.write_record([
            step.to_string(),
            m.step_h.to_string(),
            m.steps.to_string(),
            m.travel.to_string(),
            speed.to_string(),
            lag.to_string(),
            m.crest.to_string(),
            m.q_max.to_string(),
            m.shear_cv.to_string(),
            deposit.to_string(),
        ])?;
    }
    csv.flush()?;
    Ok(())
}
