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

/// One case: its initial surface (on its grid), the parameters (wind speed, influx), the wind's
/// direction and the number of steps.
struct Case {
    name: &'static str,
    state: State,
    params: StandardParams,
    steps: usize,
    /// The direction the wind blows towards, rad from +x (u* of `params`).
    direction: f64,
}

impl Case {
    /// A case under a wind along +x.
    fn new(name: &'static str, state: State, params: StandardParams, steps: usize) -> Self {
        Case {
            name,
            state,
            params,
            steps,
            direction: 0.0,
        }
    }

    /// The case under a wind towards `direction` (rad from +x).
    fn towards(self, direction: f64) -> Self {
        Case { direction, ..self }
    }
}

fn cases() -> Result<Vec<Case>, Error> {
    use BoundaryKind::{Open, Periodic};
    let default = StandardParams::default;
    let influx = |q: f64| StandardParams {
        influx: q,
        ..default()
    };
    let profile = |x| Grid::profile(256, 1.0, x);
    let field = |x, y| Grid::new(64, 16, 1.0, 1.0, x, y);
    Ok(vec![
        Case::new(
            "profile-periodic",
            State::flat(&profile(Periodic)?, 0.5)?.with_hill(80.0, 0.0, 3.0, 12.0)?,
            default(),
            40,
        ),
        Case::new(
            "profile-open-influx",
            State::flat(&profile(Open)?, 0.2)?.with_hill(80.0, 0.0, 2.5, 10.0)?,
            StandardParams {
                u_star: 0.5,
                ..influx(0.01)
            },
            40,
        ),
        Case::new(
            "field-periodic",
            State::flat(&field(Periodic, Periodic)?, 0.5)?.with_random_hills(12, 0.5, 3.0, 7)?,
            default(),
            15,
        ),
        Case::new(
            "field-open",
            State::flat(&field(Open, Open)?, 0.3)?.with_hill(30.0, 8.0, 2.0, 6.0)?,
            influx(0.005),
            15,
        ),
        // A wind turned by 30° on a grid open on both axes: sand enters through two edges.
        Case::new(
            "field-open-30deg",
            State::flat(&Grid::new(64, 48, 1.0, 1.0, Open, Open)?, 0.3)?
                .with_hill(24.0, 20.0, 2.0, 6.0)?,
            influx(0.005),
            12,
        )
        .towards(30f64.to_radians()),
        // The developed transverse-dune field: slip faces and bubbles on every dune.
        Case::new(
            "field-developed",
            developed_field(256, 16, 1.0)?,
            default(),
            8,
        ),
    ])
}

/// Bit-level fingerprints of the standard model on a fixed set of small runs.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {}

fn main() -> Result<(), Error> {
    Args::parse();
    for mut case in cases()? {
        let mut model = standard_model(case.state.grid(), &case.params)?;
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
