//! Grid convergence of one steady dune: a dune alone in a periodic profile, spun up until it
//! migrates with a steady shape, at several grid spacings (each half the last), on bare ground
//! and on a sand bed. Per run: its migration speed (the phase of the profile's first Fourier
//! mode, a sub-cell measure that needs no crest, fitted over the measuring window), its height
//! (highest minus lowest cell) and its slip-face angle (the steepest lee face, `atan` of the
//! largest downwind drop per metre), both averaged over daily samples. For each quantity and
//! each three successive spacings: the observed order of convergence `p` and Roache's grid
//! convergence index of the finest of the three, `GCI = 1.25 |f₂ − f₁| / |f₁| / (2^p − 1)`
//! (f₁ on the finest grid), and the relative change `(f₁ − f₂)/f₁` between the two finest
//! (where the differences do not shrink monotonically there is no order; the change is then
//! the measure).
//!
//! The dune holds the same sand volume on every grid: it is the `testing::Dune` shape (crest
//! slope fraction 0.3, windward slope 0.12, lee 34°) sampled at the cell centres, rescaled to the
//! volume of the coarsest grid's.
//!
//! ```sh
//! cargo run --release --example grid_convergence                     # u* 0.45, dx 1, 0.5, 0.25 m
//! cargo run --release --example grid_convergence -- --dx 2,1,0.5 --beds 0
//! ```
//!
//! Writes `runs.csv` (one row per bed and spacing) and `convergence.csv` (order and GCI per bed
//! and quantity) into `--out`, and prints both as tables.

use std::error::Error as StdError;
use std::fs;
use std::path::PathBuf;

use clap::Parser;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::{Dune, dune_field};
use dunefield::{DAY, State, YEAR};

mod common;

/// One steady dune at successively halved grid spacings: speed, height, slip-face angle,
/// observed order and grid convergence index.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Shear velocity, m/s.
    #[arg(long, default_value_t = 0.45)]
    u_star: f64,
    /// Grid spacings, m, coarsest first, each half the one before.
    #[arg(long, value_delimiter = ',', default_values_t = vec![1.0, 0.5, 0.25])]
    dx: Vec<f64>,
    /// Sand bed depths under the dune, m (0: the dune on bare ground).
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.0, 0.5])]
    beds: Vec<f64>,
    /// Length of the periodic profile, m.
    #[arg(long, default_value_t = 128.0)]
    length: f64,
    /// Height of the initial dune, m.
    #[arg(long, default_value_t = 4.0)]
    height: f64,
    /// Spin-up, days.
    #[arg(long, default_value_t = 300.0)]
    spin_up: f64,
    /// Measuring window after the spin-up, days (sampled daily).
    #[arg(long, default_value_t = 90.0)]
    days: f64,
    /// Output folder.
    #[arg(long, default_value = "output/grid_convergence")]
    out: PathBuf,
}

/// The steepest lee face of a periodic profile, degrees.
fn lee_angle(state: &State) -> f64 {
    let (nx, dx) = (state.grid().nx(), state.grid().dx());
    let drop = (0..nx)
        .map(|i| state.h[[0, i]] - state.h[[0, (i + 1) % nx]])
        .fold(f64::MIN, f64::max);
    (drop / dx).atan().to_degrees()
}

/// What one run measured.
#[derive(Debug, Clone, Copy)]
struct Measured {
    speed: f64,
    height: f64,
    lee: f64,
    steps: usize,
}

/// The initial surface on `grid`: the dune on `bed` m of sand, its volume scaled to `volume`
/// (m² per metre of width; `None`: as sampled).
fn initial(
    grid: &Grid,
    bed: f64,
    height: f64,
    volume: Option<f64>,
) -> Result<State, dunefield::Error> {
    let dune = Dune {
        crest_x: grid.length_x() / 2.0,
        height,
        windward_slope: 0.12,
        crest_slope_fraction: 0.3,
        lee_angle_deg: 34.0,
        sway: 0.0,
    };
    let alone = dune_field(grid, 0.0, &[dune])?;
    let scale = volume.map_or(1.0, |v| v / (alone.h.sum() * grid.dx()));
    State::from_arrays(grid, alone.h.mapv(|h| bed + scale * h), alone.ground)
}

/// Spins the dune up and measures it (see the module docs).
fn run(args: &Args, state: State) -> Result<Measured, Box<dyn StdError>> {
    let mut state = state;
    let params = StandardParams {
        u_star: args.u_star,
        ..StandardParams::default()
    };
    let mut model = standard_model(state.grid(), &params)?;
    model.init(&state)?;
    let k = 2.0 * std::f64::consts::PI / args.length;
    let mut steps = 0;
    let mut advance = |state: &mut State, t_end: f64| -> Result<(), Box<dyn StdError>> {
        while !common::reached(state.time, t_end) {
            let dt = common::regular_step(&model, state, 1.0)?;
            model.step(state, common::step_towards(t_end - state.time, dt))?;
            steps += 1;
        }
        Ok(())
    };
    let t0 = args.spin_up * DAY;
    advance(&mut state, t0)?;
    let days = args.days.round() as usize;
    let (mut travelled, mut last) = (0.0, common::first_mode_position(&state, k));
    let mut track = vec![(0.0, 0.0)];
    let (mut height, mut lee) = (0.0, 0.0);
    for day in 1..=days {
        advance(&mut state, t0 + day as f64 * DAY)?;
        let p = common::first_mode_position(&state, k);
        // Unwrapped: a day's travel is far below half the profile.
        travelled += (p - last + args.length / 2.0).rem_euclid(args.length) - args.length / 2.0;
        last = p;
        track.push((day as f64 * DAY, travelled));
        let (lo, hi) = state
            .h
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &h| (a.min(h), b.max(h)));
        height += (hi - lo) / days as f64;
        lee += lee_angle(&state) / days as f64;
    }
    let fit = common::linear_fit(&track).ok_or("--days too short for a speed")?;
    Ok(Measured {
        speed: fit.slope * YEAR,
        height,
        lee,
        steps,
    })
}

/// Observed order and the finest grid's GCI of three values on grids refined by 2, coarsest
/// first; `None` where the differences do not shrink monotonically (oscillatory or converged
/// to round-off).
fn order_and_gci(f: [f64; 3]) -> Option<(f64, f64)> {
    let (e21, e32) = (f[1] - f[0], f[2] - f[1]);
    let ratio = e21 / e32;
    if !(ratio.is_finite() && ratio > 1.0) {
        return None;
    }
    let p = ratio.ln() / 2f64.ln();
    let gci = 1.25 * (e32 / f[2]).abs() / (2f64.powf(p) - 1.0);
    Some((p, gci))
}

fn main() -> Result<(), Box<dyn StdError>> {
    let args = Args::parse();
    common::check_positive(&[
        ("u-star", args.u_star),
        ("length", args.length),
        ("height", args.height),
        ("days", args.days),
    ])?;
    if args.dx.is_empty() || args.dx.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
        return Err(format!("--dx must be finite and > 0, got {:?}", args.dx).into());
    }
    if args.dx.windows(2).any(|w| (w[0] / w[1] - 2.0).abs() > 1e-9) {
        return Err(format!("--dx must halve from one to the next, got {:?}", args.dx).into());
    }
    if args.beds.iter().any(|b| !(b.is_finite() && *b >= 0.0))
        || !(args.spin_up.is_finite() && args.spin_up >= 0.0)
    {
        return Err("--beds and --spin-up must be finite and >= 0".into());
    }
    fs::create_dir_all(&args.out)?;
    println!("output folder: {}", args.out.display());
    println!(
        "one dune in {} m periodic, u* = {} m/s, spin-up {} d, measured over {} d",
        args.length, args.u_star, args.spin_up, args.days
    );
    let mut runs = csv::Writer::from_path(args.out.join("runs.csv"))?;
    runs.write_record([
        "bed_m",
        "dx_m",
        "speed_m_per_yr",
        "height_m",
        "lee_angle_deg",
        "steps_count",
    ])?;
    let mut conv = csv::Writer::from_path(args.out.join("convergence.csv"))?;
    conv.write_record([
        "bed_m",
        "quantity",
        "finest_dx_m",
        "observed_order",
        "gci_ratio",
        "change_fine_frac",
    ])?;
    println!("bed (m) | dx (m) | speed (m/yr) | height (m) | lee (°) | steps");
    let mut all = Vec::new();
    for &bed in &args.beds {
        let coarse = Grid::profile(
            (args.length / args.dx[0]).round() as usize,
            args.dx[0],
            BoundaryKind::Periodic,
        )?;
        let volume = initial(&coarse, 0.0, args.height, None)?.h.sum() * args.dx[0];
        let mut measured = Vec::new();
        for &dx in &args.dx {
            let nx = (args.length / dx).round() as usize;
            let grid = Grid::profile(nx, dx, BoundaryKind::Periodic)?;
            let m = run(&args, initial(&grid, bed, args.height, Some(volume))?)?;
            println!(
                "{bed:7.2} | {dx:6.3} | {:12.2} | {:10.3} | {:7.2} | {}",
                m.speed, m.height, m.lee, m.steps
            );
            runs.write_record([
                bed.to_string(),
                dx.to_string(),
                m.speed.to_string(),
                m.height.to_string(),
                m.lee.to_string(),
                m.steps.to_string(),
            ])?;
            runs.flush()?;
            measured.push(m);
        }
        all.push((bed, measured));
    }
    println!("bed (m) | quantity | finest dx (m) | observed order | GCI | change, two finest");
    for (bed, measured) in &all {
        for (name, get) in [
            ("speed", (|m: &Measured| m.speed) as fn(&Measured) -> f64),
            ("height", |m: &Measured| m.height),
            ("lee_angle", |m: &Measured| m.lee),
        ] {
            for (w, dx) in measured.windows(3).zip(args.dx.iter().skip(2)) {
                let f = [get(&w[0]), get(&w[1]), get(&w[2])];
                let change = (f[2] - f[1]) / f[2];
                let found = order_and_gci(f);
                let (p, gci) = found.map_or((String::new(), String::new()), |(p, g)| {
                    (format!("{p:.2}"), format!("{g:.2e}"))
                });
                println!(
                    "{bed:7.2} | {name:9} | {dx:13.3} | {:>14} | {:>9} | {change:+.2e}",
                    if p.is_empty() { "not monotone" } else { &p },
                    gci
                );
                conv.write_record([
                    bed.to_string(),
                    name.to_string(),
                    dx.to_string(),
                    p,
                    gci,
                    change.to_string(),
                ])?;
            }
        }
    }
    runs.flush()?;
    conv.flush()?;
    Ok(())
}
