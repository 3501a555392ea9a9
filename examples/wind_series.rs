//! The paper's chain under a wind that changes with time, with one user component inserted.
//!
//! A 3 m hill in a 200 m periodic box under a wind that rises from 0.38 to 0.55 m/s over ten
//! days and falls back over the next ten. A user component — a patch of vegetation that takes
//! away half the transport over 20 m of the box — sits inside the transport chain, after the
//! saltation, where it acts at every Runge–Kutta stage. The run prints, and writes to
//! `output/wind_series/steps.csv`, the wind and the step estimate of every step: the estimate
//! follows the wind.
//!
//! Run with `cargo run --release --example wind_series`.

use clap::Parser;
use dunefield::forcing::{Interpolation, WindSeries};
use dunefield::standard::{AFTER_TRANSPORT, StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{DAY, Error, Field, Model, State, StepInfo};

/// Vegetation over `cells`: the face fluxes there are multiplied by `1 − cover`.
struct Vegetation {
    cells: std::ops::Range<usize>,
    cover: f64,
}

impl Model for Vegetation {
    fn name(&self) -> &'static str {
        "vegetation"
    }
    fn reads(&self) -> &[Field] {
        &[Field::Flux]
    }
    fn writes(&self) -> &[Field] {
        &[Field::Flux]
    }
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        for mut row in state.qx.rows_mut() {
            for i in self.cells.clone() {
                row[i] *= 1.0 - self.cover;
            }
        }
        Ok(StepInfo::default())
    }
}

/// A hill under a wind that rises and falls, with a vegetation patch in the transport chain.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    Args::parse();
    let grid = Grid::profile(200, 1.0, BoundaryKind::Periodic)?;
    let mut state = State::flat(&grid, 0.5)?.with_hill(60.0, 0.0, 3.0, 12.0)?;

    // The paper's chain, its wind replaced by a series, and one part of our own.
    let mut model = standard_model(&grid, &StandardParams::default())?;
    let wind = WindSeries::new(
        &[0.0, 10.0 * DAY, 20.0 * DAY],
        &[0.38, 0.55, 0.38],
        Interpolation::Linear,
    )?;
    model.replace("wind", wind)?;
    let patch = Vegetation {
        cells: 140..160,
        cover: 0.5,
    };
    model.insert_after(AFTER_TRANSPORT, patch)?;
    model.init(&state)?;

    std::fs::create_dir_all("output/wind_series")?;
    let mut csv = csv::Writer::from_path("output/wind_series/steps.csv")?;
    csv.write_record(["time_d", "u_star_m_per_s", "dt_s"])?;
    let volume = state.sand_volume();
    let mut next_print = 0.0;
    println!("{:>6} {:>8} {:>9}", "day", "u* m/s", "dt s");
    while state.time < 20.0 * DAY {
        model.sync(&mut state)?;
        let dt = model.stable_dt(&state).ok_or("no step estimate")?;
        csv.write_record([
            (state.time / DAY).to_string(),
            state.wind.u_star.to_string(),
            dt.to_string(),
        ])?;
        if state.time >= next_print {
            println!(
                "{:6.1} {:8.3} {:9.0}",
                state.time / DAY,
                state.wind.u_star,
                dt
            );
            next_print += 2.0 * DAY;
        }
        let dt = dt.min(20.0 * DAY - state.time);
        model.step(&mut state, dt)?;
    }
    csv.flush()?;
    let drift = (state.sand_volume() - volume).abs() / volume;
    println!(
        "{} steps; crest at {:.1} m; sand volume drift {drift:.1e} (relative)",
        state.steps,
        state
            .h
            .row(0)
            .indexed_iter()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or(0.0, |(i, _)| grid.x(i)),
    );
    assert!(drift <= 1e-12, "mass is conserved");
    Ok(())
}
