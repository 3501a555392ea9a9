//! Bit-level fingerprints of the standard model on a fixed set of small runs.
//!
//! A refactoring that must not change results is checked by running this before and after it:
//! the printed lines must be identical. Each line names the case and gives a 64-bit FNV-1a hash
//! of the bits of `h`, `qx`, `qy`, `tau_x`, `tau_y` and `h_sep` after the run, with the step
//! count, the model time and the sand volume.
//!
//! ```sh
//! cargo run --release --example fingerprint
//! ```

use clap::Parser;
use dunefield::forcing::ConstantWind;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::developed_field;
use dunefield::{Error, State};

/// FNV-1a over the bits of every value of `arrays`.
fn fnv(arrays: &[&ndarray::Array2<f64>]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for a in arrays {
        for v in a.iter() {
            for b in v.to_bits().to_le_bytes() {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

/// One case: a grid, its initial surface, the wind and influx, and the number of steps.
struct Case {
    name: &'static str,
    grid: Grid,
    state: State,
    params: StandardParams,
    steps: usize,
    /// The direction the wind blows towards, rad from +x (u* of `params`).
    direction: f64,
}

fn cases() -> Result<Vec<Case>, Error> {
    use BoundaryKind::{Open, Periodic};
    let mut out = Vec::new();
    let g = Grid::profile(256, 1.0, Periodic)?;
    out.push(Case {
        name: "profile-periodic",
        state: State::flat(&g, 0.5)?.with_hill(80.0, 0.0, 3.0, 12.0)?,
        grid: g,
        params: StandardParams::default(),
        steps: 40,
        direction: 0.0,
    });
    let g = Grid::profile(256, 1.0, Open)?;
    out.push(Case {
        name: "profile-open-influx",
        state: State::flat(&g, 0.2)?.with_hill(80.0, 0.0, 2.5, 10.0)?,
        grid: g,
        params: StandardParams {
            u_star: 0.5,
            influx: 0.01,
            ..StandardParams::default()
        },
        steps: 40,
        direction: 0.0,
    });
    let g = Grid::new(64, 16, 1.0, 1.0, Periodic, Periodic)?;
    out.push(Case {
        name: "field-periodic",
        state: State::flat(&g, 0.5)?.with_random_hills(12, 0.5, 3.0, 7)?,
        grid: g,
        params: StandardParams::default(),
        steps: 15,
        direction: 0.0,
    });
    let g = Grid::new(64, 16, 1.0, 1.0, Open, Open)?;
    out.push(Case {
        name: "field-open",
        state: State::flat(&g, 0.3)?.with_hill(30.0, 8.0, 2.0, 6.0)?,
        grid: g,
        params: StandardParams {
            influx: 0.005,
            ..StandardParams::default()
        },
        steps: 15,
        direction: 0.0,
    });
    // A wind turned by 30° on a grid open on both axes: sand enters through two edges.
    let g = Grid::new(64, 48, 1.0, 1.0, Open, Open)?;
    out.push(Case {
        name: "field-open-30deg",
        state: State::flat(&g, 0.3)?.with_hill(24.0, 20.0, 2.0, 6.0)?,
        grid: g,
        params: StandardParams {
            influx: 0.005,
            ..StandardParams::default()
        },
        steps: 12,
        direction: 30f64.to_radians(),
    });
    // The developed transverse-dune field: slip faces and bubbles on every dune.
    let g = Grid::new(256, 16, 1.0, 1.0, Periodic, Periodic)?;
    out.push(Case {
        name: "field-developed",
        state: developed_field(256, 16, 1.0)?,
        grid: g,
        params: StandardParams::default(),
        steps: 8,
        direction: 0.0,
    });
    Ok(out)
}

/// Bit-level fingerprints of the standard model on a fixed set of small runs.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {}

fn main() -> Result<(), Error> {
    Args::parse();
    for mut case in cases()? {
        let mut model = standard_model(&case.grid, &case.params)?;
        if case.direction != 0.0 {
            model.replace(
                "wind",
                ConstantWind::towards(case.params.u_star, case.direction)?,
            )?;
        }
        model.init(&case.state)?;
        let s = &mut case.state;
        for _ in 0..case.steps {
            let dt = model.stable_dt(s).unwrap_or(3600.0);
            model.step(s, dt)?;
        }
        let hash = fnv(&[&s.h, &s.qx, &s.qy, &s.tau_x, &s.tau_y, &s.h_sep]);
        println!(
            "{:<20} {:016x} steps {} time {:.17e} volume {:.17e}",
            case.name,
            hash,
            s.steps,
            s.time,
            s.sand_volume()
        );
    }
    Ok(())
}
