//! Flagship example: a Gaussian hill in a periodic box grows a slip face and becomes a
//! transverse dune (the paper's Figs. 2–3: the profile h(x), the sand flux q(x) and the
//! separation bubble s(x)).
//!
//! ```sh
//! cargo run --release --example transverse_dune            # defaults
//! cargo run --release --example transverse_dune -- --help  # options
//! cargo run --release --example transverse_dune -- --checkpoint-every 1000  # restartable
//! cargo run --release --example transverse_dune -- --resume output/transverse_dune/checkpoint --years 2
//! ```
//!
//! Writes `profile.csv` (x, h, s = envelope, q, bubble flag), `history.csv` (time, height, crest,
//! brink, slip-face length) and `transverse_dune.png` into the output folder it names on start.

use std::error::Error as StdError;
use std::fs;
use std::path::PathBuf;

use clap::Parser;
use dunefield::analysis::{CrestFit, DuneParams, dunes_in_slice};
use dunefield::standard::StandardParams;
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{DAY, HOUR, State, YEAR};
use plotters::prelude::*;

#[path = "common/checkpoint.rs"]
mod checkpoint_args;
use checkpoint_args::CheckpointArgs;
mod common;

/// A Gaussian hill in a periodic box becomes a transverse dune.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Box length, m.
    #[arg(long, default_value_t = 300.0)]
    length: f64,
    /// Grid spacing, m.
    #[arg(long, default_value_t = 1.0)]
    dx: f64,
    /// Shear velocity, m/s.
    #[arg(long, default_value_t = 0.45)]
    u_star: f64,
    /// Initial hill height, m.
    #[arg(long, default_value_t = 3.0)]
    height: f64,
    /// Initial hill width (standard deviation of the Gaussian), m.
    #[arg(long, default_value_t = 15.0)]
    width: f64,
    /// Sand depth under the hill, m (the bed between dunes can be eroded down to it).
    #[arg(long, default_value_t = 0.0)]
    depth: f64,
    /// Simulated time, years.
    #[arg(long, default_value_t = 1.0)]
    years: f64,
    /// Step as a fraction of the estimated stable and accurate step (≤ 1).
    #[arg(long, default_value_t = 1.0)]
    step_fraction: f64,
    /// Time integrator.
    #[arg(long, value_enum, default_value_t = common::SchemeArg::SspRk3)]
    scheme: common::SchemeArg,
    /// Output folder.
    #[arg(long, default_value = "output/transverse_dune")]
    out: PathBuf,
    #[command(flatten)]
    checkpoint: CheckpointArgs,
}

fn main() -> Result<(), Box<dyn StdError>> {
    let args = Args::parse();
    fs::create_dir_all(&args.out)?;
    println!("writing to {}", args.out.display());

    let nx = (args.length / args.dx).round() as usize;
    let grid = Grid::profile(nx, args.dx, BoundaryKind::Periodic)?;
    let params = StandardParams {
        u_star: args.u_star,
        scheme: args.scheme.scheme(),
        ..StandardParams::default()
    };
    let (mut state, mut model) = args.checkpoint.begin(&grid, &params, &args.out, || {
        State::flat(&grid, args.depth)?.with_hill(args.length / 3.0, 0.0, args.height, args.width)
    })?;
    let dt = common::regular_step(&model, &state, args.step_fraction)?;
    println!(
        "{} cells of {} m, u* = {} m/s, first step {:.2} h ({:?}), {:.2} years",
        nx,
        args.dx,
        args.u_star,
        dt / HOUR,
        params.scheme,
        args.years
    );

    let t_end = args.years * YEAR;
    let bar = common::time_bar(t_end)?;
    let volume0 = state.sand_volume();
    let dune_params = DuneParams::new(0.2, 20.0)?.with_crest_fit(CrestFit::Lines);
    let mut history = csv::Writer::from_path(args.out.join("history.csv"))?;
    history.write_record([
        "time_days",
        "height_m",
        "crest_x_m",
        "brink_x_m",
        "slip_face_length_m",
    ])?;
    let sample = 5.0 * DAY;
    let mut next_sample = state.time;
    let mut steps = 0usize;
    while state.time < t_end {
        if state.time >= next_sample {
            record(&mut history, &state, &grid, &dune_params)?;
            next_sample += sample;
        }
        let dt = common::regular_step(&model, &state, args.step_fraction)?;
        let step = dt.min(t_end - state.time);
        model.step(&mut state, step)?;
        steps += 1;
        bar.set_position(state.time as u64);
        bar.set_steps(steps);
        bar.set_message(format!("t = {:.0} d", state.time / DAY));
    }
    record(&mut history, &state, &grid, &dune_params)?;
    history.flush()?;
    bar.finish();
    model.finish(&state)?;

    let drift = (state.sand_volume() - volume0) / volume0;
    println!("{steps} steps; relative change of sand volume {drift:.2e}");
    let dunes = dunes_in_slice(state.h.row(0), args.dx, true, &dune_params)?;
    for d in &dunes {
        println!(
            "dune: crest at {:.1} m, height {:.2} m, slip face {}",
            d.crest_x,
            d.height,
            d.slip_face
                .map(|s| format!(
                    "{:.1} m long, brink at {:.1} m",
                    s.length(args.length),
                    s.brink_x
                ))
                .unwrap_or_else(|| "none".into())
        );
    }

    write_profile(&args.out.join("profile.csv"), &state, &grid)?;
    plot(&args.out.join("transverse_dune.png"), &state, &grid)?;
    println!("wrote profile.csv, history.csv, transverse_dune.png");
    Ok(())
}

/// Appends the dune's height, crest and brink to the history.
fn record(
    out: &mut csv::Writer<fs::File>,
    state: &State,
    grid: &Grid,
    params: &DuneParams,
) -> Result<(), Box<dyn StdError>> {
    let dunes = dunes_in_slice(state.h.row(0), grid.dx(), true, params)?;
    if let Some(d) = dunes.iter().max_by(|a, b| a.height.total_cmp(&b.height)) {
        let (brink, slip) = d
            .slip_face
            .map_or((f64::NAN, 0.0), |s| (s.brink_x, s.length(grid.length_x())));
        out.write_record([
            format!("{:.3}", state.time / DAY),
            format!("{:.4}", d.height),
            format!("{:.3}", d.crest_x),
            format!("{brink:.3}"),
            format!("{slip:.3}"),
        ])?;
    }
    Ok(())
}

/// Flux at cell centres: the mean of the two faces, kg/m/s.
fn q_centre(state: &State, i: usize) -> f64 {
    0.5 * (state.qx[[0, i]] + state.qx[[0, i + 1]])
}

fn write_profile(path: &PathBuf, state: &State, grid: &Grid) -> Result<(), Box<dyn StdError>> {
    let mut f = csv::Writer::from_path(path)?;
    f.write_record(["x_m", "h_m", "s_m", "q_kg_per_m_s", "bubble_flag"])?;
    for i in 0..grid.nx() {
        f.write_record([
            format!("{:.3}", grid.x(i)),
            format!("{:.5}", state.h[[0, i]]),
            format!("{:.5}", state.h_sep[[0, i]]),
            format!("{:.6e}", q_centre(state, i)),
            u8::from(state.bubble[[0, i]]).to_string(),
        ])?;
    }
    f.flush()?;
    Ok(())
}

fn plot(path: &PathBuf, state: &State, grid: &Grid) -> Result<(), Box<dyn StdError>> {
    let root = BitMapBackend::new(path, (1200, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(480);
    let xs: Vec<f64> = (0..grid.nx()).map(|i| grid.x(i)).collect();
    let h: Vec<f64> = state.h.row(0).to_vec();
    let s: Vec<f64> = state.h_sep.row(0).to_vec();
    let q: Vec<f64> = (0..grid.nx()).map(|i| q_centre(state, i)).collect();
    let hmax = s.iter().cloned().fold(0.0, f64::max) * 1.1 + 0.1;
    let qmax = q.iter().cloned().fold(0.0, f64::max) * 1.1 + 1e-4;
    let title = format!(
        "Transverse dune after {:.2} years (wind from the left)",
        state.time / YEAR
    );
    let mut c = ChartBuilder::on(&top)
        .caption(title, ("sans-serif", 24))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..grid.length_x(), 0.0..hmax)?;
    c.configure_mesh()
        .x_desc("x (m)")
        .y_desc("height (m)")
        .draw()?;
    c.draw_series(LineSeries::new(
        xs.iter().zip(&s).map(|(&x, &y)| (x, y)),
        ShapeStyle::from(&RED).stroke_width(1),
    ))?
    .label("separation bubble s(x)")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    c.draw_series(LineSeries::new(
        xs.iter().zip(&h).map(|(&x, &y)| (x, y)),
        ShapeStyle::from(&BLACK).stroke_width(2),
    ))?
    .label("surface h(x)")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    let mut c = ChartBuilder::on(&bottom)
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..grid.length_x(), 0.0..qmax)?;
    c.configure_mesh()
        .x_desc("x (m)")
        .y_desc("flux q (kg/m/s)")
        .draw()?;
    c.draw_series(LineSeries::new(
        xs.iter().zip(&q).map(|(&x, &y)| (x, y)),
        ShapeStyle::from(&BLUE).stroke_width(2),
    ))?;
    root.present()?;
    Ok(())
}
