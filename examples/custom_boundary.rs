//! Writing your own boundary conditions, outside the crate, on the paper's model.
//!
//! Two plug-ins on an open profile run by the standard model (bubble, shear, saltation,
//! surface update, avalanches):
//! * `SeasonalInflux` — an inlet flux that varies through the year (it sets `state.inflow`,
//!   which the surface update counts as sand entering);
//! * `SandTrap` — a trench at the outlet that removes all sand above the ground in the last
//!   `width` cells after every step, and reports what it removed to the ledger.
//!
//! The seasonal influx takes the place of the standard model's constant influx; the trap is
//! added after it. The run checks the ledger after every step: the sand volume changes by
//! exactly what the ledger says, whatever the plug-ins do (the stepper also checks every
//! plug-in's ledger against the volume itself, and names a plug-in whose ledger is wrong).
//!
//! Run with `cargo run --release --example custom_boundary`.

use clap::Parser;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::{Boundary, DAY, Error, Ledger, State, YEAR};

/// An inlet flux `q0 (1 + a sin(2π t / year))`, kg m⁻¹ s⁻¹.
struct SeasonalInflux {
    q0: f64,
    a: f64,
}

impl Boundary for SeasonalInflux {
    fn name(&self) -> &'static str {
        "seasonal influx"
    }
    fn before_step(&mut self, state: &mut State, _dt: f64) -> Result<Ledger, Error> {
        let phase = 2.0 * std::f64::consts::PI * state.time / YEAR;
        state.inflow.fill(self.q0 * (1.0 + self.a * phase.sin()));
        // Sand entering through `inflow` is counted by the surface update, not here.
        Ok(Ledger::default())
    }
}

/// Removes all sand from the last `width` columns after each step.
struct SandTrap {
    width: usize,
}

impl Boundary for SandTrap {
    fn name(&self) -> &'static str {
        "sand trap"
    }
    fn after_step(&mut self, state: &mut State, _dt: f64) -> Result<Ledger, Error> {
        let (ny, nx) = state.grid().shape();
        let area = state.grid().cell_area();
        let mut removed = 0.0;
        for j in 0..ny {
            for i in nx.saturating_sub(self.width)..nx {
                removed += (state.h[[j, i]] - state.ground[[j, i]]) * area;
                state.h[[j, i]] = state.ground[[j, i]];
            }
        }
        Ok(Ledger {
            volume_in: 0.0,
            volume_out: removed,
        })
    }
}

/// Your own boundary conditions: a seasonal inlet flux and a sand trap at the outlet.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    Args::parse();
    let grid = Grid::profile(200, 1.0, BoundaryKind::Open)?;
    let mut state = State::flat(&grid, 0.1)?.with_hill(60.0, 0.0, 2.0, 10.0)?;
    let mut model = standard_model(&grid, &StandardParams::default())?;
    model.replace_boundary("constant influx", SeasonalInflux { q0: 0.01, a: 0.5 })?;
    model.push_boundary(Box::new(SandTrap { width: 5 }));
    model.init(&state)?;

    let mut ledger = Ledger::default();
    let mut worst: f64 = 0.0;
    let t_end = 60.0 * DAY;
    while state.time < t_end {
        model.sync(&mut state)?;
        let dt = model.stable_dt(&state).ok_or("no step estimate")?;
        let before = state.sand_volume();
        let dt = dt.min(t_end - state.time);
        let info = model.step(&mut state, dt)?;
        let error = (state.sand_volume() - before - info.ledger.net()).abs();
        worst = worst.max(error / state.sand_volume().max(1e-300));
        ledger += info.ledger;
    }
    println!("{} days in {} steps:", t_end / DAY, state.steps);
    println!(
        "  sand entered        {:10.4} m³ per metre of crest",
        ledger.volume_in
    );
    println!("  sand trapped / out  {:10.4} m³", ledger.volume_out);
    println!("  sand on the profile {:10.4} m³", state.sand_volume());
    println!("  worst ledger error  {worst:10.2e} (relative)");
    println!(
        "  trap cells hold     {:10.4} m",
        state.h[[0, 199]] - state.ground[[0, 199]]
    );
    assert!(worst <= 1e-12, "the ledger must be exact");
    Ok(())
}
