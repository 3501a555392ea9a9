//! Writing your own boundary conditions, outside the crate.
//!
//! Two plug-ins on an open profile:
//! * `SeasonalInflux` — an inlet flux that varies through the year (it sets `state.inflow`,
//!   which the surface update counts as sand entering);
//! * `SandTrap` — a trench at the outlet that removes all sand above the ground in the last
//!   `width` cells after every step, and reports what it removed to the ledger.
//!
//! The run checks the ledger after every step: the sand volume changes by exactly what the
//! ledger says, whatever the plug-ins do.
//!
//! Run with `cargo run --release --example custom_boundary`.

use dunefield::surface::{BoundaryKind, Exner, Grid, RHO_SAND};
use dunefield::{Boundary, Error, HOUR, Ledger, Model, State, StepInfo, Stepper, YEAR};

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

/// A stand-in transport until the saltation component is used: it carries the inlet flux
/// unchanged along the profile, except that it deposits a fraction `f` of it in every cell
/// (so that there is something for the trap to catch at the outlet).
struct LeakyTransport {
    f: f64,
}

impl Model for LeakyTransport {
    fn name(&self) -> &'static str {
        "leaky transport"
    }
    fn writes(&self) -> &'static [dunefield::Field] {
        &[dunefield::Field::Flux]
    }
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        let (ny, nx) = state.grid().shape();
        for j in 0..ny {
            let mut q = state.inflow[j];
            for i in 0..=nx {
                state.qx[[j, i]] = q;
                q *= 1.0 - self.f;
            }
        }
        Ok(StepInfo::default())
    }
}

fn main() -> Result<(), Error> {
    let grid = Grid::profile(200, 1.0, BoundaryKind::Open)?;
    let mut state = State::flat(&grid, 0.0)?;
    let mut stepper = Stepper::new()
        .with_boundary(SeasonalInflux { q0: 0.01, a: 0.5 })
        .with_boundary(SandTrap { width: 5 })
        .with(LeakyTransport { f: 0.01 })
        .with(Exner::new(&grid, RHO_SAND)?);
    stepper.init(&state)?;

    let dt = 6.0 * HOUR;
    let mut ledger = Ledger::default();
    let mut worst: f64 = 0.0;
    let steps = (YEAR / dt) as usize;
    for _ in 0..steps {
        let before = state.sand_volume();
        let info = stepper.step(&mut state, dt)?;
        let error = (state.sand_volume() - before - info.ledger.net()).abs();
        worst = worst.max(error / state.sand_volume().max(1e-300));
        ledger += info.ledger;
    }
    println!("one year in {steps} steps of {} h:", dt / HOUR);
    println!(
        "  sand entered        {:10.4} m³ per metre of crest",
        ledger.volume_in
    );
    println!("  sand trapped / out  {:10.4} m³", ledger.volume_out);
    println!("  sand on the profile {:10.4} m³", state.sand_volume());
    println!("  worst ledger error  {worst:10.2e} (relative)");
    println!("  trap cells hold     {:10.4} m", state.h[[0, 199]]);
    assert!(worst <= 1e-12, "the ledger must be exact");
    Ok(())
}
