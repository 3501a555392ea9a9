//! Checkpoint and restart of a standard-model run (feature `checkpoint`).
//!
//! A checkpoint is a directory holding the complete [`State`] — one `.npy` array per field
//! (`h.npy`, `ground.npy`, `h_sep.npy`, `bubble.npy`, `tau_x.npy`, `tau_y.npy`, `qx.npy`,
//! `qy.npy`, `rho.npy`, `ux.npy`, `uy.npy`, `inflow.npy`, `inflow_y.npy`) — and a TOML parameter file
//! [`PARAMS_FILE`] with the format version, the [`Grid`], the state's `time`, `steps`, wind and
//! `dt_next`, every field of [`StandardParams`] in the serde representation a case file's
//! `[model]` uses, a checksum of each array and, last, of the file itself. Floating-point
//! values are written in Rust's shortest round-trip form, so a value read back is the value
//! written, bit for bit. The format is described key by key in `docs/reliability.md`.
//!
//! A run continued from a checkpoint is **bit-identical** to the uninterrupted run: the
//! standard model's components keep no state across steps other than what is in [`State`]
//! (their scratch, the integrator's stage surface included, is overwritten before it is read
//! in every step; what a step does read from the previous one — `qx` as the warm start of the
//! periodic saltation iteration — the checkpoint holds), and `tests/checkpoint.rs` checks every
//! field's bits after a restart on periodic and open grids, 1-D and 2-D.
//!
//! ```
//! use dunefield::checkpoint;
//! use dunefield::standard::{StandardParams, standard_model};
//! use dunefield::surface::{BoundaryKind, Grid};
//! use dunefield::State;
//!
//! let dir = std::env::temp_dir().join(format!("dunefield-doc-{}", std::process::id()));
//! let grid = Grid::profile(64, 1.0, BoundaryKind::Periodic)?;
//! let params = StandardParams::default();
//! let mut state = State::flat(&grid, 1.0)?.with_hill(32.0, 0.0, 1.0, 8.0)?;
//! let mut model = standard_model(&grid, &params)?;
//! model.init(&state)?;
//! let dt = model.stable_dt(&state).unwrap();
//! model.run(&mut state, dt, 3)?;
//! checkpoint::write(&dir, &state, &params)?;
//!
//! // Later, perhaps in another process: the same grid and parameters, the same state.
//! let back = checkpoint::read_matching(&dir, &grid, &params)?;
//! assert_eq!(back, state);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! # Ok::<(), dunefield::Error>(())
//! ```
//!
//! **Atomic replacement.** [`write()`] writes into a sibling directory `<dir>.partial`, syncs
//! every file and the directory to disk, moves the previous checkpoint aside to
//! `<dir>.previous`, renames the new one to `<dir>` and only then deletes the previous one. A
//! crash at any point leaves a complete checkpoint at `<dir>` or, between the two renames, at
//! `<dir>.previous`, which [`read`] falls back to when `<dir>` is missing.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use ndarray::{Array1, Array2};
use ndarray_npy::{ReadNpyExt, WriteNpyExt};

use crate::error::Error;
use crate::model::StepInfo;
use crate::standard::StandardParams;
use crate::state::{Grid, State, Wind};
use crate::stepper::Observer;

mod arrays;
mod files;
mod params;

use arrays::*;
use files::*;
use params::*;

/// Every leaf of a TOML value under its dotted key (also the case files' NetCDF attributes).
#[cfg(feature = "case")]
pub(crate) use params::flat;

/// Version of the checkpoint format this build writes and reads. It also reads version 3
/// (which had no `model.saltation.erodible_depth`: such a file resumes with the paper's
/// switch, `0`, as the build that wrote it ran).
pub const FORMAT_VERSION: u32 = 4;

/// Name of the parameter file inside a checkpoint directory.
pub const PARAMS_FILE: &str = "params.txt";

/// Value of the `format` key that marks a directory as a dunefield checkpoint.
const FORMAT_NAME: &str = "dunefield-checkpoint";

/// The `f64` cell and face fields of a [`State`], in the order they are written
/// ([`State::f64_fields`] lists the same).
const F64_FIELDS: [&str; 10] = [
    "h", "ground", "h_sep", "tau_x", "tau_y", "qx", "qy", "rho", "ux", "uy",
];

/// A checkpoint read back by [`read`]: the state (which carries its grid) and the parameters
/// of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// The complete state, `time` and `steps` included.
    pub state: State,
    /// The parameters of the run.
    pub params: StandardParams,
}

impl Checkpoint {
    /// The grid of the checkpointed state.
    pub fn grid(&self) -> &Grid {
        self.state.grid()
    }
}

/// Writes `state` and `params` as a checkpoint into the directory `dir`, atomically replacing
/// the checkpoint already there (see the [module documentation](self)). The parent of `dir`
/// must exist.
///
/// # Errors
/// The state's own validation error ([`State::validate`]) or [`Error::NonFinite`] for a
/// non-finite value in any field — a state that cannot be resumed is never written over a good
/// checkpoint; [`Error::Checkpoint`] for a parameter that is not finite, for an I/O failure
/// (with the operating system's message), or if `dir` exists and is neither empty nor a
/// checkpoint (it is then left untouched). On error the previous checkpoint is intact.
pub fn write(dir: impl AsRef<Path>, state: &State, params: &StandardParams) -> Result<(), Error> {
    let dir = dir.as_ref();
    state.validate()?;
    let text = params_text(state, params)?;
    let (partial, previous) = siblings(dir)?;
    if dir.exists() && !is_replaceable(dir) {
        return Err(fail(
            dir,
            "exists and is not a dunefield checkpoint (no params.txt with format = \
             dunefield-checkpoint); refusing to replace it",
        ));
    }
    if partial.exists() {
        fs::remove_dir_all(&partial).map_err(|e| io(&partial, e))?;
    }
    fs::create_dir(&partial).map_err(|e| io(&partial, e))?;
    for (name, a) in state.f64_fields() {
        write_file(&partial, &format!("{name}.npy"), |w| a.write_npy(w))?;
    }
    write_file(&partial, "bubble.npy", |w| state.bubble.write_npy(w))?;
    write_file(&partial, "inflow.npy", |w| state.inflow.write_npy(w))?;
    write_file(&partial, "inflow_y.npy", |w| state.inflow_y.write_npy(w))?;
    write_file(&partial, PARAMS_FILE, |w| w.write_all(text.as_bytes()))?;
    sync_dir(&partial)?;
    // Publish: move the old checkpoint aside, the new one in, then drop the old one. If `dir`
    // is missing but `previous` exists, a crash between the renames left `previous` as the
    // last good checkpoint: keep it until the new one is in place.
    if dir.exists() {
        if previous.exists() {
            fs::remove_dir_all(&previous).map_err(|e| io(&previous, e))?;
        }
        fs::rename(dir, &previous).map_err(|e| io(dir, e))?;
    }
    fs::rename(&partial, dir).map_err(|e| io(dir, e))?;
    sync_dir(
        dir.parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new(".")),
    )?;
    if previous.exists() {
        fs::remove_dir_all(&previous).map_err(|e| io(&previous, e))?;
    }
    Ok(())
}

/// Reads the checkpoint in `dir` (or, if `dir` does not exist, the `<dir>.previous` that an
/// interrupted [`write()`] left), checking its format version, every key of the parameter file,
/// every array's shape against the grid, every value's finiteness, every array's checksum and
/// the state's invariants (`h ≥ ground`).
///
/// # Errors
/// [`Error::Checkpoint`] naming the file and what is wrong with it.
pub fn read(dir: impl AsRef<Path>) -> Result<Checkpoint, Error> {
    let mut dir = dir.as_ref().to_path_buf();
    if !dir.exists() {
        let (_, previous) = siblings(&dir)?;
        if previous.join(PARAMS_FILE).exists() {
            dir = previous;
        }
    }
    let path = dir.join(PARAMS_FILE);
    let text = fs::read_to_string(&path).map_err(|e| io(&path, e))?;
    let Parsed {
        grid,
        time,
        steps,
        dt_next,
        wind,
        params,
        sums,
    } = parse_params(&text, &path)?;
    if steps == u64::MAX {
        return Err(fail(
            &path,
            "state.steps = 18446744073709551615: the step count would overflow",
        ));
    }

    let h: Array2<f64> = read_array(&dir, "h", grid.shape(), sums["h"])?;
    let ground: Array2<f64> = read_array(&dir, "ground", grid.shape(), sums["ground"])?;
    let mut state = State::from_arrays(&grid, h, ground).map_err(|e| invalid(&dir, e))?;
    for (name, field) in state.f64_fields_mut().into_iter().skip(2) {
        let shape = field.dim();
        *field = read_array(&dir, name, shape, sums[name])?;
    }
    state.bubble = read_array(&dir, "bubble", grid.shape(), sums["bubble"])?;
    state.inflow = read_array(&dir, "inflow", grid.ny(), sums["inflow"])?;
    // Checkpoints written before the lateral inflow existed have none (zero).
    if let Some(&sum) = sums.get("inflow_y") {
        state.inflow_y = read_array(&dir, "inflow_y", grid.nx(), sum)?;
    }
    state.time = time;
    state.steps = steps;
    state.wind = wind;
    state
        .wind
        .validate()
        .map_err(|e| fail(&path, format!("state.wind: {e}")))?;
    state.dt_next = dt_next;
    state.validate().map_err(|e| invalid(&dir, e))?;
    Ok(Checkpoint { state, params })
}

/// Reads the checkpoint in `dir` as [`read`] does and checks that it belongs to the run the
/// caller is about to continue: its grid must be `grid` and its parameters must equal `params`
/// exactly. Returns the state to resume from.
///
/// # Errors
/// As [`read`]; [`Error::Checkpoint`] naming the first key whose value differs.
pub fn read_matching(
    dir: impl AsRef<Path>,
    grid: &Grid,
    params: &StandardParams,
) -> Result<State, Error> {
    let dir = dir.as_ref();
    let back = read(dir)?;
    if back.grid() != grid {
        return Err(fail(
            dir,
            format!(
                "the checkpoint's grid is {}, the run's grid is {grid}",
                back.grid()
            ),
        ));
    }
    if back.params != *params {
        let ours = params_lines(params)?;
        let theirs = params_lines(&back.params)?;
        let diff = theirs.iter().zip(&ours).find(|(a, b)| a != b).map_or_else(
            || "the parameters differ".to_string(),
            |((key, a), (_, b))| {
                format!("parameter {key} is {a} in the checkpoint but {b} in this run")
            },
        );
        return Err(fail(dir, diff));
    }
    Ok(back.state)
}

/// Writes a checkpoint every `every` steps of a run, into one directory (each write replaces
/// the last, atomically). Use it from a hand-written loop ([`Checkpointer::after_step`]) or as
/// an [`Observer`] of a [`crate::Stepper`].
///
/// ```
/// use dunefield::checkpoint::Checkpointer;
/// use dunefield::standard::{StandardParams, standard_model};
/// use dunefield::surface::{BoundaryKind, Grid};
/// use dunefield::State;
///
/// let dir = std::env::temp_dir().join(format!("dunefield-doc-obs-{}", std::process::id()));
/// let grid = Grid::profile(32, 1.0, BoundaryKind::Periodic)?;
/// let params = StandardParams::default();
/// let mut model = standard_model(&grid, &params)?
///     .with_observer(Checkpointer::new(&dir, 2, &params)?);
/// let mut state = State::flat(&grid, 1.0)?;
/// model.init(&state)?;
/// model.run(&mut state, 60.0, 3)?;
/// // Written after steps 2 (not 3): the checkpoint holds step 2.
/// assert_eq!(dunefield::checkpoint::read(&dir)?.state.steps, 2);
/// # std::fs::remove_dir_all(&dir).unwrap();
/// # Ok::<(), dunefield::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Checkpointer {
    dir: PathBuf,
    every: u64,
    params: StandardParams,
}

impl Checkpointer {
    /// A checkpointer writing into `dir` whenever `state.steps` is a multiple of `every`.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `every` is zero.
    pub fn new(
        dir: impl Into<PathBuf>,
        every: u64,
        params: &StandardParams,
    ) -> Result<Self, Error> {
        if every == 0 {
            return Err(Error::param("every", 0.0, ">= 1 step"));
        }
        Ok(Checkpointer {
            dir: dir.into(),
            every,
            params: params.clone(),
        })
    }

    /// The checkpoint directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Steps between checkpoints.
    pub fn every(&self) -> u64 {
        self.every
    }

    /// Writes a checkpoint if `state.steps` is a multiple of [`Checkpointer::every`]; returns
    /// whether it did.
    ///
    /// # Errors
    /// As [`write()`].
    pub fn after_step(&mut self, state: &State) -> Result<bool, Error> {
        if !state.steps.is_multiple_of(self.every) {
            return Ok(false);
        }
        self.write(state)?;
        Ok(true)
    }

    /// Writes a checkpoint of `state` now (e.g. at the end of a run).
    ///
    /// # Errors
    /// As [`write()`].
    pub fn write(&self, state: &State) -> Result<(), Error> {
        write(&self.dir, state, &self.params)
    }
}

impl Observer for Checkpointer {
    /// Writes a checkpoint after every `every`-th step ([`Checkpointer::after_step`]).
    fn observe(&mut self, state: &State, _info: &StepInfo) -> Result<(), Error> {
        self.after_step(state).map(|_| ())
    }
    /// Writes the final checkpoint ([`crate::Stepper::finish`]).
    fn finish(&mut self, state: &State) -> Result<(), Error> {
        self.write(state)
    }
}
