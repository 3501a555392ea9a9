//! Case files: a whole run — grid, initial surface, wind, model parameters, duration, outputs
//! and checkpoints — in one TOML file, run by the `dunefield` command (feature `cli`) or from
//! Rust with [`Run`].
//!
//! ```toml
//! name = "hill"
//!
//! [grid]
//! nx = 200          # cells along the wind
//! dx = 1.0          # m
//! x = "periodic"    # or "open" (then sand enters at model.influx)
//!
//! [surface]
//! depth = 0.0       # sand over the non-erodible ground, m
//! hills = [{ x = 60.0, height = 3.0, width = 12.0 }]
//!
//! [model]           # the standard model's parameters; every key optional
//! u_star = 0.45     # m/s
//!
//! [run]
//! duration = "60 d" # a number of seconds, or "<number> <unit>" with s, min, h, d, yr
//!
//! [output]
//! every = "10 d"    # a snapshot (NetCDF record, series line) every 10 days
//! ```
//!
//! Every key is checked: an unknown key, a value of the wrong type or unit, or a value out of
//! range is an [`Error::Case`] naming the key's dotted path (`grid.dx`). The sections and their
//! keys are the fields of [`Case`] and its parts; `[model]` takes the fields of
//! [`StandardParams`] (an option such as `filter_fraction` is switched off with `"off"`). A
//! key may be overridden from the command line or in code with [`Case::parse_with`]
//! (`grid.dx=0.5`).
//!
//! ```
//! use dunefield::case::Case;
//!
//! let text = r#"
//!     [grid]
//!     nx = 64
//!     dx = 1.0
//!     [surface]
//!     depth = 0.5
//!     [run]
//!     duration = "1 d"
//! "#;
//! let case = Case::parse_with(text, "example.toml", &[("grid.dx", "0.5")])?;
//! assert_eq!(case.grid.dx, 0.5);
//! let bad = Case::parse_with(text, "example.toml", &[("grid.dx", "-1")]).unwrap_err();
//! assert_eq!(bad.to_string(), "case example.toml: grid.dx: -1 must be finite and > 0");
//! # Ok::<(), dunefield::Error>(())
//! ```

mod run;
mod units;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use crate::state::GridSpec;
pub use run::{Progress, Run, SERIES_HEADER};
pub use units::{Seconds, TIME_UNITS};

use crate::error::Error;
use crate::forcing::{Interpolation, WindSeries};
use crate::standard::{StandardParams, standard_model};
use crate::state::{Grid, State};
use crate::stepper::Stepper;

/// A run, as read from a case file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Name of the run (default: the file's stem); the default output folder is
    /// `output/<name>`.
    #[serde(default)]
    pub name: String,
    /// The grid.
    pub grid: GridSpec,
    /// The initial surface.
    #[serde(default)]
    pub surface: SurfaceSpec,
    /// A wind that changes in time; without it the wind is constant at `model.u_star`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wind: Option<WindSpec>,
    /// The standard model's parameters ([`StandardParams`]; absent keys take its defaults).
    #[serde(default)]
    pub model: StandardParams,
    /// How long to run, and the step.
    pub run: RunSpec,
    /// What to write, and where.
    #[serde(default)]
    pub output: OutputSpec,
}

fn one() -> usize {
    1
}

/// The initial surface: a flat bed (or arrays from `.npy` files), then the hills, then the
/// random hills, in that order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SurfaceSpec {
    /// Depth of the flat sand bed over flat ground at height 0, m.
    pub depth: f64,
    /// The surface h, m, from a file (relative to the case file), replacing the flat bed: a
    /// `.npy` of shape (ny, nx), or a NetCDF-3 file (`.nc`, e.g. a previous run's
    /// `snapshots.nc`) with a variable `h` of (y, x) or (time, y, x). Its ground is
    /// `ground_file`; else, from a `.nc`, its variable `ground` if it has one; else 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
    /// The non-erodible ground, m (with `file` only): a `.npy`, or a `.nc` with a variable
    /// `ground`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ground_file: Option<PathBuf>,
    /// The record of a `.nc` file's (time, y, x) variables to read; default the last.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub record: Option<u64>,
    /// Gaussian hills added to the sand ([`State::with_hill`]).
    pub hills: Vec<Hill>,
    /// Seeded random Gaussian hills added after them ([`State::with_random_hills`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub random_hills: Option<RandomHills>,
}

/// One Gaussian hill.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hill {
    /// Centre along x, m.
    pub x: f64,
    /// Centre along y, m (default 0).
    #[serde(default)]
    pub y: f64,
    /// Height, m.
    pub height: f64,
    /// Width (standard deviation), m.
    pub width: f64,
}

/// Seeded random Gaussian hills: centres uniform over the domain, heights uniform in
/// `[0, height]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomHills {
    /// Number of hills.
    pub count: usize,
    /// Largest height, m.
    pub height: f64,
    /// Width (standard deviation), m.
    pub width: f64,
    /// Seed.
    #[serde(default)]
    pub seed: u64,
}

/// A wind that changes in time ([`WindSeries`]): either `times` and `u_star` (a series), or
/// `durations` and `u_star` repeated `cycles` times (a periodic regime); with `direction_deg`,
/// each point's or phase's direction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindSpec {
    /// Shear velocities, m s⁻¹.
    pub u_star: Vec<f64>,
    /// The direction each wind blows towards, degrees from +x towards +y, one per shear
    /// velocity (default: all 0, along +x).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction_deg: Option<Vec<f64>>,
    /// Times of the series' points (s, or with units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub times: Option<Vec<Seconds>>,
    /// How long each shear velocity blows in a periodic regime.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub durations: Option<Vec<Seconds>>,
    /// Repetitions of a periodic regime (default 1).
    #[serde(default = "one")]
    pub cycles: usize,
    /// Between the points of a series: `"constant"` (default) or `"linear"`.
    #[serde(default = "constant")]
    pub interpolation: Interpolation,
}

fn constant() -> Interpolation {
    Interpolation::Constant
}

/// Duration and step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Model time to run (from the initial state's time 0).
    pub duration: Seconds,
    /// Each step is this fraction of the model's estimate (in (0, 1]; default 1).
    #[serde(default = "unit")]
    pub step_fraction: f64,
}

fn unit() -> f64 {
    1.0
}

/// What a run writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputSpec {
    /// Output folder (relative to the working directory); default `output/<name>`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dir: Option<PathBuf>,
    /// A snapshot at every multiple of this interval of model time (`"off"`: none). The
    /// initial and final states are always recorded.
    #[serde(with = "crate::off")]
    pub every: Option<Seconds>,
    /// A snapshot at each of `count` equal divisions of `run.duration` (times
    /// `duration · k / count`, as the examples sample), `"off"`: none.
    #[serde(with = "crate::off")]
    pub count: Option<usize>,
    /// Snapshots at these model times as well.
    pub times: Vec<Seconds>,
    /// Snapshots at log-spaced times, as the `influx_field` example samples.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log: Option<LogTimes>,
    /// Steps land on the output times (the step before one is shortened, or stretched by up
    /// to 1 %); `false`: a snapshot is the first step at or after its time, and the steps are
    /// those of a run without outputs.
    pub land: bool,
    /// Write the snapshots to `snapshots.nc` (CF NetCDF).
    pub netcdf: bool,
    /// Also write each snapshot's h as `h_<record>.npy`.
    pub npy: bool,
    /// A checkpoint in `<dir>/checkpoint` every this many steps (`"off"`: none).
    #[serde(with = "crate::off")]
    pub checkpoint_every: Option<u64>,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            dir: None,
            every: None,
            count: None,
            times: Vec::new(),
            log: None,
            land: true,
            netcdf: true,
            npy: false,
            checkpoint_every: None,
        }
    }
}

/// Log-spaced output times: `count` times from `from · duration` to `duration`,
/// `duration · from^(1 − k/(count − 1))`, and with `pairs` a partner after each but the last, a
/// third of the way to the next (at least one first step later), for velocities measured
/// between the two.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogTimes {
    /// Number of times, ≥ 2.
    pub count: usize,
    /// The first time as a fraction of the duration, in (0, 1).
    pub from: f64,
    /// A partner time after each.
    #[serde(default)]
    pub pairs: bool,
}

impl LogTimes {
    /// The `count` log-spaced times of a run of `duration` s (without the partners), ascending.
    pub fn times(&self, duration: f64) -> Vec<f64> {
        let n = self.count;
        (0..n)
            .map(|k| duration * self.from.powf(1.0 - k as f64 / (n - 1) as f64))
            .collect()
    }
}

/// The error for `key` of the case at `path`.
fn case_error(path: &str, key: &str, reason: impl Into<String>) -> Error {
    Error::Case {
        path: path.to_string(),
        key: key.to_string(),
        reason: reason.into(),
    }
}

/// Turns a component's validation error into a case error at `section`.
fn at(path: &str, section: &str, e: Error) -> Error {
    match e {
        Error::BadParameter {
            name,
            value,
            expected,
        } => case_error(
            path,
            &format!("{section}.{name}"),
            format!("{value} must be {expected}"),
        ),
        Error::BadSpacing { name, value } => case_error(
            path,
            &format!("{section}.{name}"),
            format!("{value} must be finite and > 0"),
        ),
        Error::ZeroSize { nx, .. } => case_error(
            path,
            &format!("{section}.{}", if nx == 0 { "nx" } else { "ny" }),
            "0 must be at least 1",
        ),
        e => case_error(path, section, e.to_string()),
    }
}

/// Sets `key` (dotted) of `table` to `value`, read as a TOML value (a bare word is a string).
fn set_key(table: &mut toml::Table, key: &str, value: &str) -> Result<(), String> {
    let parsed: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(value.into())),
        Err(_) => toml::Value::String(value.to_string()),
    };
    let mut parts = key.split('.').peekable();
    let mut t = table;
    while let Some(part) = parts.next() {
        if part.is_empty() {
            return Err("empty key".into());
        }
        if parts.peek().is_none() {
            t.insert(part.to_string(), parsed);
            return Ok(());
        }
        let entry = t
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| format!("{part} is not a table"))?;
    }
    Err("empty key".into())
}

impl Case {
    /// Reads the case file at `path`, with `overrides` (`(dotted key, TOML value)`) applied
    /// before the file is checked. Files named in it are relative to its folder.
    ///
    /// # Errors
    /// [`Error::Case`] if the file cannot be read or any value is wrong (as
    /// [`Case::parse_with`]).
    pub fn load(path: impl AsRef<Path>, overrides: &[(&str, &str)]) -> Result<Case, Error> {
        let path = path.as_ref();
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| case_error(&shown, "-", format!("cannot read the file: {e}")))?;
        let mut case = Case::parse_with(&text, &shown, overrides)?;
        if case.name.is_empty() {
            case.name = path
                .file_stem()
                .map_or_else(|| "case".into(), |s| s.to_string_lossy().into_owned());
        }
        let base = path.parent().unwrap_or(Path::new(""));
        for f in [&mut case.surface.file, &mut case.surface.ground_file]
            .into_iter()
            .flatten()
        {
            if f.is_relative() {
                // Absolute, so that the case written into the output folder (or a sweep's
                // folder) names the same file.
                *f = std::path::absolute(base.join(&*f)).unwrap_or_else(|_| base.join(&*f));
            }
        }
        Ok(case)
    }

    /// Parses a case from TOML `text` (named `path` in errors) with `overrides` applied, and
    /// checks every value.
    ///
    /// # Errors
    /// [`Error::Case`] naming the key: TOML syntax, an unknown key, a wrong type or unit, a
    /// value out of range, or an override that does not fit the file.
    pub fn parse_with(text: &str, path: &str, overrides: &[(&str, &str)]) -> Result<Case, Error> {
        let mut table: toml::Table = toml::from_str(text).map_err(|e| {
            let line = e.message().to_string();
            case_error(path, "-", line)
        })?;
        for (k, v) in overrides {
            set_key(&mut table, k, v).map_err(|e| case_error("--set", k, e))?;
        }
        let case: Case = serde_path_to_error::deserialize(table).map_err(|e| {
            let key = e.path().to_string();
            let reason = e.into_inner().message().to_string();
            case_error(path, if key == "." { "-" } else { &key }, reason)
        })?;
        case.check(path)?;
        Ok(case)
    }

    /// The case as TOML (every parameter, defaults included; times in seconds).
    pub fn to_toml(&self) -> String {
        // Every field is a number, a string, a table or an array of them: serialisation
        // cannot fail.
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks every value that the components would check later, so that an error names its
    /// key before anything is allocated.
    fn check(&self, path: &str) -> Result<(), Error> {
        let err =
            |key: &str, v: f64, what: &str| case_error(path, key, format!("{v} must be {what}"));
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(key, v, "finite and > 0"))
            }
        };
        let grid = self.grid().map_err(|e| at(path, "grid", e))?;
        let s = &self.surface;
        if !(s.depth.is_finite() && s.depth >= 0.0) {
            return Err(err("surface.depth", s.depth, "finite and >= 0"));
        }
        if s.ground_file.is_some() && s.file.is_none() {
            return Err(case_error(
                path,
                "surface.ground_file",
                "needs surface.file (the surface over that ground)",
            ));
        }
        for (i, hill) in s.hills.iter().enumerate() {
            positive(&format!("surface.hills[{i}].height"), hill.height)?;
            positive(&format!("surface.hills[{i}].width"), hill.width)?;
        }
        if let Some(r) = &s.random_hills {
            positive("surface.random_hills.height", r.height)?;
            positive("surface.random_hills.width", r.width)?;
        }
        let m = &self.model;
        m.shear.validate().map_err(|e| at(path, "model.shear", e))?;
        m.saltation
            .validate()
            .map_err(|e| at(path, "model.saltation", e))?;
        m.avalanche
            .validate()
            .map_err(|e| at(path, "model.avalanche", e))?;
        m.separation
            .validate(&grid)
            .map_err(|e| at(path, "model.separation", e))?;
        positive("model.u_star", m.u_star)?;
        positive("model.rho_sand", m.rho_sand)?;
        positive("model.stage_tolerance", m.stage_tolerance)?;
        if !(m.influx.is_finite() && m.influx >= 0.0) {
            return Err(err("model.influx", m.influx, "finite and >= 0"));
        }
        if let Some(c) = &m.control {
            c.validate().map_err(|e| at(path, "model.control", e))?;
        }
        crate::standard::shear_params(m).map_err(|e| at(path, "model", e))?;
        if let Some(w) = &self.wind {
            self.wind_series(w).map_err(|e| at(path, "wind", e))?;
        }
        let r = &self.run;
        if !(r.duration.0.is_finite() && r.duration.0 >= 0.0) {
            return Err(err("run.duration", r.duration.0, "finite and >= 0 s"));
        }
        if !(r.step_fraction > 0.0 && r.step_fraction <= 1.0) {
            return Err(err("run.step_fraction", r.step_fraction, "in (0, 1]"));
        }
        if let Some(e) = self
            .output
            .every
            .filter(|e| !(e.0.is_finite() && e.0 > 0.0))
        {
            return Err(err("output.every", e.0, "finite and > 0 s"));
        }
        if let Some(log) = &self.output.log {
            if log.count < 2 {
                return Err(err("output.log.count", log.count as f64, "at least 2"));
            }
            if !(log.from > 0.0 && log.from < 1.0) {
                return Err(err("output.log.from", log.from, "in (0, 1)"));
            }
        }
        if self.output.count == Some(0) {
            return Err(err("output.count", 0.0, "at least 1"));
        }
        if let Some((i, t)) = self
            .output
            .times
            .iter()
            .enumerate()
            .find(|(_, t)| !(t.0.is_finite() && t.0 >= 0.0))
        {
            return Err(err(&format!("output.times[{i}]"), t.0, "finite and >= 0 s"));
        }
        if self.output.checkpoint_every == Some(0) {
            return Err(err("output.checkpoint_every", 0.0, "at least 1 step"));
        }
        Ok(())
    }

    /// The grid.
    ///
    /// # Errors
    /// As [`Grid::new`].
    pub fn grid(&self) -> Result<Grid, Error> {
        self.grid.grid()
    }

    /// The output times, s: 0, those of `output.every`, `output.count`, `output.times` and
    /// `output.log` up to `run.duration`, and `run.duration` itself, ascending; `first_step`
    /// (s, the run's first step) is the least gap of a log time's partner.
    pub fn output_times(&self, first_step: f64) -> Vec<f64> {
        let end = self.run.duration.0;
        let o = &self.output;
        let mut times = vec![0.0, end];
        if let Some(every) = o.every {
            let n = (end / every.0 * (1.0 + 1e-9)).floor() as u64;
            times.extend((1..=n).map(|k| k as f64 * every.0));
        }
        if let Some(n) = o.count {
            times.extend((0..=n).map(|k| end * k as f64 / n as f64));
        }
        if let Some(log) = &o.log {
            let at = log.times(end);
            if log.pairs {
                let partners: Vec<f64> = at
                    .windows(2)
                    .map(|w| w[0] + ((w[1] - w[0]) / 3.0).max(first_step))
                    .collect();
                times.extend(partners);
            }
            times.extend(at);
        }
        times.extend(o.times.iter().map(|t| t.0));
        times.retain(|&t| t <= end);
        times.sort_by(f64::total_cmp);
        times.dedup();
        times
    }

    /// The output folder: `output.dir`, or `output/<name>`.
    pub fn output_dir(&self) -> PathBuf {
        self.output
            .dir
            .clone()
            .unwrap_or_else(|| Path::new("output").join(&self.name))
    }

    /// The initial state on `grid`.
    ///
    /// # Errors
    /// [`Error::Case`] if a surface file cannot be read or has the wrong shape, or as the
    /// [`State`] constructors.
    pub fn initial_state(&self, grid: &Grid) -> Result<State, Error> {
        let s = &self.surface;
        let mut state = match &s.file {
            None => State::flat(grid, s.depth)?,
            Some(file) => {
                let h = read_surface(file, "h", s.record, "surface.file")?;
                let ground = match &s.ground_file {
                    Some(g) => read_surface(g, "ground", s.record, "surface.ground_file")?,
                    None if is_netcdf(file) => {
                        read_surface(file, "ground", s.record, "surface.file")
                            .unwrap_or_else(|_| ndarray::Array2::zeros(h.raw_dim()))
                    }
                    None => ndarray::Array2::zeros(h.raw_dim()),
                };
                State::from_arrays(grid, h, ground).map_err(|e| at("-", "surface", e))?
            }
        };
        for hill in &s.hills {
            state = state.with_hill(hill.x, hill.y, hill.height, hill.width)?;
        }
        if let Some(r) = &s.random_hills {
            state = state.with_random_hills(r.count, r.height, r.width, r.seed)?;
        }
        Ok(state)
    }

    /// The standard model of the case on `grid`, its wind replaced by the case's series if
    /// it has one.
    ///
    /// # Errors
    /// As [`standard_model`].
    pub fn model(&self, grid: &Grid) -> Result<Stepper, Error> {
        let mut model = standard_model(grid, &self.model)?;
        if let Some(w) = &self.wind {
            model.replace("wind", self.wind_series(w)?)?;
        }
        Ok(model)
    }

    fn wind_series(&self, w: &WindSpec) -> Result<WindSeries, Error> {
        let secs = |v: &[Seconds]| v.iter().map(|s| s.0).collect::<Vec<_>>();
        let directions: Vec<f64> = match &w.direction_deg {
            Some(d) => d.iter().map(|a| a.to_radians()).collect(),
            None => vec![0.0; w.u_star.len()],
        };
        match (&w.times, &w.durations) {
            (Some(t), None) => {
                WindSeries::new(&secs(t), &w.u_star, w.interpolation)?.with_directions(&directions)
            }
            (None, Some(d)) => WindSeries::regime(&w.u_star, &directions, &secs(d), w.cycles),
            _ => Err(Error::param(
                "times",
                f64::NAN,
                "given, or durations given, but not both",
            )),
        }
    }
}

fn is_netcdf(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "nc")
}

/// A surface field from a `.npy` file, or the variable `variable` of a NetCDF-3 file.
fn read_surface(
    path: &Path,
    variable: &str,
    record: Option<u64>,
    key: &str,
) -> Result<ndarray::Array2<f64>, Error> {
    if is_netcdf(path) {
        return crate::netcdf::read_field(path, variable, record)
            .map_err(|e| case_error("-", key, e.to_string()));
    }
    ndarray_npy::read_npy(path).map_err(|e| {
        case_error(
            "-",
            key,
            format!("cannot read {} as a 2-D f64 .npy: {e}", path.display()),
        )
    })
}
