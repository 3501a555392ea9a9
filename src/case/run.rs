//! A case being run: the state, the model and the outputs, stepped to the case's end.

use std::fs;
use std::path::{Path, PathBuf};

use super::{Case, case_error};
use crate::checkpoint::{self, Checkpointer};
use crate::error::Error;
use crate::netcdf::{Attribute, Snapshots};
use crate::state::{Grid, State};
use crate::stepper::Stepper;

/// The columns of `series.csv`, one line per snapshot, with their units.
pub const SERIES_HEADER: [&str; 8] = [
    "time_s",
    "time_yr",
    "steps",
    "u_star_m_per_s",
    "sand_volume_m3",
    "h_max_m",
    "h_mean_m",
    "bubble_cells",
];

/// Where a run is, for a progress display.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Model time, s.
    pub time: f64,
    /// Model time at the end of the run, s.
    pub end: f64,
    /// Steps taken.
    pub steps: u64,
    /// The last step, s.
    pub dt: f64,
    /// Snapshots written so far.
    pub snapshots: u32,
}

/// A case being run ([`Run::new`] or [`Run::resume`], then [`Run::run`]): it writes into the
/// case's output folder
///
/// - `case.toml`: the case as run (every parameter, overrides applied; what
///   [`Run::resume`] reads),
/// - `snapshots.nc`: the snapshots as CF NetCDF ([`crate::netcdf`]; unless `output.netcdf =
///   false`),
/// - `series.csv`: one line per snapshot ([`SERIES_HEADER`]),
/// - `h_<record>.npy` with `output.npy = true`, and `checkpoint/` with
///   `output.checkpoint_every`.
///
/// The steps are those of the examples: each the model's estimate times `run.step_fraction`,
/// shortened (or stretched by up to 1 %) to land on the next output time (with
/// `output.land`, the default) and on `run.duration`.
pub struct Run {
    case: Case,
    grid: Grid,
    state: State,
    model: Stepper,
    dir: PathBuf,
    snapshots: Option<Snapshots>,
    series: csv::Writer<fs::File>,
    /// The output times (s, ascending, the end last) and the index of the next one.
    times: Vec<f64>,
    next: usize,
    records: u32,
    last_dt: f64,
}

fn out_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Output {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// The case's parameters as NetCDF attributes: the whole case file as text, and every number
/// and string under its dotted key.
fn attributes(case: &Case) -> Vec<(String, Attribute)> {
    let text = case.to_toml();
    let mut attrs = vec![
        ("title".to_string(), Attribute::Text(case.name.clone())),
        ("dunefield_case".to_string(), Attribute::Text(text.clone())),
    ];
    if let Ok(value) = toml::Value::try_from(case) {
        for (key, v) in checkpoint::flat(&value) {
            let value = match v {
                toml::Value::Float(x) => Attribute::Double(vec![x]),
                toml::Value::Integer(i) => Attribute::Double(vec![i as f64]),
                toml::Value::Array(a) => {
                    let nums: Option<Vec<f64>> = a
                        .iter()
                        .map(|x| x.as_float().or(x.as_integer().map(|i| i as f64)))
                        .collect();
                    match nums {
                        Some(n) if !n.is_empty() => Attribute::Double(n),
                        _ => continue,
                    }
                }
                toml::Value::String(s) => Attribute::Text(s),
                other => Attribute::Text(other.to_string()),
            };
            if key != "name" {
                // `surface.hills[0].x` → `surface.hills.0.x`: NetCDF names have no brackets.
                attrs.push((key.replace('[', ".").replace(']', ""), value));
            }
        }
    }
    attrs
}

impl Run {
    /// Starts `case` from its initial state: creates the output folder, writes `case.toml`,
    /// and records the initial state.
    ///
    /// # Errors
    /// [`Error::Output`] if the folder or a file cannot be written; as [`Case::grid`],
    /// [`Case::initial_state`] and [`Case::model`].
    pub fn new(mut case: Case) -> Result<Run, Error> {
        let grid = case.grid()?;
        let state = case.initial_state(&grid)?;
        let dir = case.output_dir();
        case.output.dir = Some(dir.clone());
        fs::create_dir_all(&dir).map_err(|e| out_err(&dir, e))?;
        let case_file = dir.join("case.toml");
        fs::write(&case_file, case.to_toml()).map_err(|e| out_err(&case_file, e))?;
        let snapshots = if case.output.netcdf {
            Some(Snapshots::create(
                dir.join("snapshots.nc"),
                &grid,
                &attributes(&case),
            )?)
        } else {
            None
        };
        let series = series_writer(&dir, &[])?;
        let mut run = Run::assemble(case, grid, state, dir, snapshots, series, 0)?;
        run.record()?;
        Ok(run)
    }

    /// Resumes the run whose checkpoint is `checkpoint_dir` (a run's `<dir>/checkpoint`): reads
    /// the case from `case.toml` beside it, the state from the checkpoint, drops the snapshots
    /// and series lines written after the checkpoint, and goes on to the case's end, bit for
    /// bit as if it had not stopped. `overrides` may change what does not alter the results
    /// (`run.duration`, the outputs); the model's parameters are checked against the
    /// checkpoint's.
    ///
    /// # Errors
    /// [`Error::Checkpoint`] as [`checkpoint::read_matching`]; [`Error::Case`] if `case.toml`
    /// is missing or wrong; [`Error::Output`] if an output cannot be reopened.
    pub fn resume(
        checkpoint_dir: impl AsRef<Path>,
        overrides: &[(&str, &str)],
    ) -> Result<Run, Error> {
        let ck = checkpoint_dir.as_ref();
        // The outputs stay beside the checkpoint, wherever the folder has moved.
        let dir = ck.parent().unwrap_or(Path::new(".")).to_path_buf();
        let case_file = dir.join("case.toml");
        let written = Case::load(&case_file, &[])?;
        let case = Case::load(&case_file, overrides)?;
        let grid = case.grid()?;
        let state = checkpoint::read_matching(ck, &grid, &case.model)?;
        if !overrides.is_empty() {
            fs::write(&case_file, case.to_toml()).map_err(|e| out_err(&case_file, e))?;
        }
        let snapshots = if case.output.netcdf {
            Some(Snapshots::resume(
                dir.join("snapshots.nc"),
                &grid,
                &attributes(&written),
                &attributes(&case),
                state.time,
            )?)
        } else {
            None
        };
        let kept = keep_series(&dir.join("series.csv"), state.time)?;
        let series = series_writer(&dir, &kept)?;
        let records = kept.len() as u32;
        Run::assemble(case, grid, state, dir, snapshots, series, records)
    }

    fn assemble(
        case: Case,
        grid: Grid,
        state: State,
        dir: PathBuf,
        snapshots: Option<Snapshots>,
        series: csv::Writer<fs::File>,
        records: u32,
    ) -> Result<Run, Error> {
        let mut model = case.model(&grid)?;
        if let Some(every) = case.output.checkpoint_every {
            model.push_observer(Box::new(Checkpointer::new(
                dir.join("checkpoint"),
                every,
                &case.model,
            )?));
        }
        model.init(&state)?;
        // The forcing's wind at the start, so that the first snapshot shows it.
        let mut state = state;
        model.sync(&mut state)?;
        // The first step of the run, for the partners of log-spaced output times: on a
        // resumed run, that of the initial state.
        let first_step = match &case.output.log {
            Some(log) if log.pairs => {
                let mut initial = if state.steps == 0 {
                    state.try_clone()?
                } else {
                    case.initial_state(&grid)?
                };
                model.sync(&mut initial)?;
                model.stable_dt(&initial).unwrap_or(0.0) * case.run.step_fraction
            }
            _ => 0.0,
        };
        let times = case.output_times(first_step);
        let next = times.iter().filter(|&&t| reached(state.time, t)).count();
        Ok(Run {
            case,
            grid,
            state,
            model,
            dir,
            snapshots,
            series,
            times,
            next,
            records,
            last_dt: 0.0,
        })
    }

    /// The case being run.
    pub fn case(&self) -> &Case {
        &self.case
    }

    /// The present state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The model (the case's standard model).
    pub fn model(&self) -> &Stepper {
        &self.model
    }

    /// The output folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where the run is.
    pub fn progress(&self) -> Progress {
        Progress {
            time: self.state.time,
            end: self.case.run.duration.0,
            steps: self.state.steps,
            dt: self.last_dt,
            snapshots: self.records,
        }
    }

    /// Takes one step (recording a snapshot when it reaches the next output time); returns
    /// `false`, and does nothing, once the run has reached its end.
    ///
    /// # Errors
    /// As [`Stepper::step`]; [`Error::Output`] if a snapshot cannot be written.
    pub fn step(&mut self) -> Result<bool, Error> {
        let end = self.case.run.duration.0;
        if self.state.time >= end * (1.0 - 1e-12) {
            return Ok(false);
        }
        let dt =
            self.model.stable_dt(&self.state).ok_or_else(|| {
                Error::Internal("the standard model gives no step estimate".into())
            })? * self.case.run.step_fraction;
        let target = if self.case.output.land {
            self.times.get(self.next).copied().unwrap_or(end)
        } else {
            end
        };
        let dt = crate::stepper::step_towards(target - self.state.time, dt);
        self.model.step(&mut self.state, dt)?;
        self.last_dt = dt;
        let due = self.times[self.next..]
            .iter()
            .take_while(|&&t| reached(self.state.time, t))
            .count();
        if due > 0 {
            self.next += due;
            if reached(self.state.time, end) {
                self.model.finish(&self.state)?;
            }
            self.record()?;
        }
        Ok(true)
    }

    /// Steps to the end, calling `progress` after every step.
    ///
    /// # Errors
    /// As [`Run::step`].
    pub fn run(&mut self, mut progress: impl FnMut(&Progress)) -> Result<(), Error> {
        while self.step()? {
            progress(&self.progress());
        }
        Ok(())
    }

    /// Writes the present state as a snapshot: a NetCDF record, a series line, an `.npy`.
    fn record(&mut self) -> Result<(), Error> {
        let s = &self.state;
        if let Some(nc) = &mut self.snapshots {
            nc.write(s)?;
        }
        let cells = (self.grid.nx() * self.grid.ny()) as f64;
        let h_max = s.h.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let bubble = s.bubble.iter().filter(|&&b| b).count();
        let row = [
            format!("{:?}", s.time),
            format!("{:?}", s.time / crate::YEAR),
            s.steps.to_string(),
            format!("{:?}", s.wind.u_star),
            format!("{:?}", s.sand_volume()),
            format!("{h_max:?}"),
            format!("{:?}", s.h.sum() / cells),
            bubble.to_string(),
        ];
        let path = self.dir.join("series.csv");
        self.series
            .write_record(&row)
            .and_then(|()| self.series.flush().map_err(csv::Error::from))
            .map_err(|e| out_err(&path, e))?;
        if self.case.output.npy {
            let path = self.dir.join(format!("h_{:05}.npy", self.records));
            ndarray_npy::write_npy(&path, &s.h).map_err(|e| out_err(&path, e))?;
        }
        self.records += 1;
        Ok(())
    }
}

/// A new `series.csv` in `dir`: the header, then `rows` (those kept by a resumed run).
fn series_writer(dir: &Path, rows: &[Vec<String>]) -> Result<csv::Writer<fs::File>, Error> {
    let path = dir.join("series.csv");
    let mut w = csv::Writer::from_path(&path).map_err(|e| out_err(&path, e))?;
    let mut fill = || -> Result<(), csv::Error> {
        w.write_record(SERIES_HEADER)?;
        for row in rows {
            w.write_record(row)?;
        }
        Ok(w.flush()?)
    };
    fill().map_err(|e| out_err(&path, e))?;
    Ok(w)
}

/// Whether the model time `t` has reached the output time `target` (to 1e-9 relative: a step
/// that lands on it may end a rounding error short).
fn reached(t: f64, target: f64) -> bool {
    t >= target * (1.0 - 1e-9)
}

/// The data rows of `series.csv` up to model time `until`.
fn keep_series(path: &Path, until: f64) -> Result<Vec<Vec<String>>, Error> {
    let mut reader = csv::Reader::from_path(path).map_err(|e| out_err(path, e))?;
    let mut kept = Vec::new();
    for row in reader.records() {
        let row = row.map_err(|e| out_err(path, e))?;
        let t: f64 = row
            .get(0)
            .and_then(|t| t.parse().ok())
            .ok_or_else(|| case_error(&path.display().to_string(), "time_s", "not a number"))?;
        if t > until {
            break;
        }
        kept.push(row.iter().map(String::from).collect());
    }
    Ok(kept)
}
