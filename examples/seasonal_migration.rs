//! A dune's migration under a seasonal wind against the time-averaged transport.
//!
//! The hill of `cases/seasonal_wind.toml` (3 m, 15 m wide, in a 300 m periodic profile,
//! dx = 1 m), here on a 1 m sand bed, runs for `--years` under the seasonal regime of that case
//! (0.5 m/s for four months, 0.35 m/s for eight; `WindSeries::periodic`), and under two
//! constant winds: the one whose saturated flux is the regime's time-averaged saturated flux
//! `⟨q_s(u*(t))⟩`, and the time average of u* itself. A dune's speed follows the transport, so
//! the first should migrate as fast as the regime, the second not. Migration is the distance
//! the profile's first Fourier mode moves per year after the first year (the hill turns into a
//! dune in it), followed every ten days.
//!
//! ```sh
//! cargo run --release --example seasonal_migration
//! ```

use std::error::Error as StdError;

use clap::Parser;
use dunefield::forcing::WindSeries;
use dunefield::saltation::{SaltationParams, saturated};
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{DAY, State, YEAR};

mod common;

/// A seasonal regime against constant winds of the same mean transport and the same mean u*.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Simulated years (the first is not measured).
    #[arg(long, default_value_t = 5.0)]
    years: f64,
    /// The strong season's shear velocity, m/s.
    #[arg(long, default_value_t = 0.5)]
    strong: f64,
    /// The weak season's shear velocity, m/s.
    #[arg(long, default_value_t = 0.35)]
    weak: f64,
    /// The strong season's share of a year.
    #[arg(long, default_value_t = 1.0 / 3.0)]
    strong_share: f64,
}

/// The migration (m per year) of the hill after the first year under `wind` (`None`: constant
/// `params.u_star`), followed every ten days by the first Fourier mode.
fn migration(
    params: &StandardParams,
    wind: Option<WindSeries>,
    years: f64,
) -> Result<f64, Box<dyn StdError>> {
    let grid = Grid::profile(300, 1.0, BoundaryKind::Periodic)?;
    let mut state = State::flat(&grid, 1.0)?.with_hill(100.0, 0.0, 3.0, 15.0)?;
    let mut model = standard_model(&grid, params)?;
    if let Some(w) = wind {
        model.replace("wind", w)?;
    }
    model.init(&state)?;
    let k = 2.0 * std::f64::consts::PI / 300.0;
    let (mut x, mut last) = (0.0, common::first_mode_position(&state, k));
    let mut at_one_year = None;
    let mut t = 10.0 * DAY;
    while t <= years * YEAR + 1.0 {
        model.run_until(&mut state, t)?;
        let p = common::first_mode_position(&state, k);
        // Unwrap: a step of the mode's position is less than half the box in ten days.
        let mut d = p - last;
        d -= 300.0 * (d / 300.0).round();
        x += d;
        last = p;
        if at_one_year.is_none() && state.time >= YEAR {
            at_one_year = Some((state.time, x));
        }
        t += 10.0 * DAY;
    }
    let (t1, x1) = at_one_year.ok_or("the run is shorter than a year")?;
    Ok((x - x1) / ((state.time - t1) / YEAR))
}

/// The shear velocity (m/s) whose saturated flux is `q`, by bisection above the threshold.
fn u_star_of_flux(q: f64, salt: &SaltationParams) -> Result<f64, dunefield::Error> {
    let (mut lo, mut hi) = (salt.u_star_t, 2.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if saturated(mid, salt)?.q_s < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

fn main() -> Result<(), Box<dyn StdError>> {
    let args = Args::parse();
    common::check_positive(&[
        ("years", args.years),
        ("strong", args.strong),
        ("weak", args.weak),
        ("strong-share", args.strong_share),
    ])?;
    if args.years <= 1.0 || args.strong_share >= 1.0 {
        return Err("--years must exceed 1 and --strong-share be below 1".into());
    }
    let salt = SaltationParams::default();
    let seasons = [args.strong_share * YEAR, (1.0 - args.strong_share) * YEAR];
    let cycles = args.years.ceil() as usize;
    let regime = WindSeries::periodic(&[args.strong, args.weak], &seasons, cycles)?;
    let year = |f: &dyn Fn(f64) -> f64| regime.mean_of(0.0, YEAR, 36_500, f);
    let mean_q = year(&|u| saturated(u, &salt).map_or(f64::NAN, |s| s.q_s));
    let mean_u = year(&|u| u);
    let u_q = u_star_of_flux(mean_q, &salt)?;
    println!(
        "seasons: {} m/s for {:.0} % of the year, {} m/s for the rest; {} years",
        args.strong,
        100.0 * args.strong_share,
        args.weak,
        args.years
    );
    println!(
        "mean saturated flux {mean_q:.5} kg/m/s (u* of that flux {u_q:.4} m/s); mean u* {mean_u:.4} m/s"
    );
    // The regime runs with the step estimate and the shear cutoff of the typical wind.
    let typical = StandardParams {
        u_star: u_q,
        ..StandardParams::default()
    };
    let v_regime = migration(&typical, Some(regime), args.years)?;
    let v_q = migration(&typical, None, args.years)?;
    let v_u = migration(
        &StandardParams {
            u_star: mean_u,
            ..StandardParams::default()
        },
        None,
        args.years,
    )?;
    println!("\n| wind | migration (m/yr) | against the regime |");
    println!("|---|---|---|");
    println!("| seasonal regime | {v_regime:.2} | |");
    for (label, v) in [
        (format!("constant {u_q:.4} m/s (mean flux)"), v_q),
        (format!("constant {mean_u:.4} m/s (mean u*)"), v_u),
    ] {
        println!(
            "| {label} | {v:.2} | {:+.2} % |",
            100.0 * (v / v_regime - 1.0)
        );
    }
    Ok(())
}
