//! Checkpoint and restart of a standard-model run (feature `checkpoint`).
//!
//! A checkpoint is a directory holding the complete [`State`] — one `.npy` array per field
//! (`h.npy`, `ground.npy`, `h_sep.npy`, `bubble.npy`, `tau_x.npy`, `tau_y.npy`, `qx.npy`,
//! `qy.npy`, `rho.npy`, `ux.npy`, `uy.npy`, `inflow.npy`) — and a plain-text parameter file
//! [`PARAMS_FILE`] with the format version, the [`Grid`], the state's `time`, `steps` and
//! `dt_next`, every field of [`StandardParams`] (nested parameter structs and enums included)
//! and a checksum of each array. Floating-point values are written in Rust's shortest round-trip form, so a value
//! read back is the value written, bit for bit. The format is described key by key in
//! `docs/reliability.md`.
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

use crate::avalanche::AvalancheParams;
use crate::bubble::{BrinkFilter, SeparationParams};
use crate::error::Error;
use crate::integrator::{Scheme, StepControl, StepPolicy};
use crate::model::StepInfo;
use crate::saltation::SaltationParams;
use crate::shear::{Filter, ShearParams};
use crate::standard::StandardParams;
use crate::state::{BoundaryKind, Grid, State};
use crate::stepper::Observer;

/// Version of the checkpoint format this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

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
    let mut entries = Entries::new(&text, &path)?;
    let format = entries.take("format")?;
    if format != FORMAT_NAME {
        return Err(fail(
            &path,
            format!("format = {format:?}, expected {FORMAT_NAME:?}"),
        ));
    }
    let version: u32 = entries.parse("version")?;
    if version != FORMAT_VERSION {
        return Err(fail(
            &path,
            format!("format version {version}; this build reads version {FORMAT_VERSION}"),
        ));
    }
    let grid = read_grid(&mut entries)?;
    let time: f64 = entries.parse("state.time")?;
    let steps: u64 = entries.parse("state.steps")?;
    let wind_u: f64 = entries.parse("state.wind.u_star")?;
    let wind_dir: f64 = entries.parse("state.wind.direction")?;
    let dt_next = match entries.take("state.dt_next")?.as_str() {
        "none" => None,
        text => Some(
            text.parse::<f64>()
                .map_err(|e| fail(&path, format!("state.dt_next = {text:?}: {e}")))?,
        ),
    };
    let mut params = StandardParams::default();
    visit_params(&mut Reader(&mut entries), &mut params)?;
    let mut sums = BTreeMap::new();
    for name in F64_FIELDS.iter().chain(&["bubble", "inflow"]) {
        let sum = entries.take(&format!("checksum.{name}"))?;
        let sum = u64::from_str_radix(&sum, 16)
            .map_err(|e| fail(&path, format!("checksum.{name} = {sum:?}: {e}")))?;
        sums.insert(*name, sum);
    }
    entries.finish()?;

    let h: Array2<f64> = read_array(&dir, "h", grid.shape(), sums["h"])?;
    let ground: Array2<f64> = read_array(&dir, "ground", grid.shape(), sums["ground"])?;
    let mut state = State::from_arrays(&grid, h, ground).map_err(|e| invalid(&dir, e))?;
    for (name, field) in state.f64_fields_mut().into_iter().skip(2) {
        let shape = field.dim();
        *field = read_array(&dir, name, shape, sums[name])?;
    }
    state.bubble = read_array(&dir, "bubble", grid.shape(), sums["bubble"])?;
    state.inflow = read_array(&dir, "inflow", grid.ny(), sums["inflow"])?;
    state.time = time;
    state.steps = steps;
    state.wind = crate::surface::Wind {
        u_star: wind_u,
        direction: wind_dir,
    };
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
        if state.steps % self.every != 0 {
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

// ---------------------------------------------------------------------------------------------
// State arrays

/// FNV-1a (64 bit) over the little-endian bytes of each word: a checksum that detects a
/// damaged or edited array.
fn checksum(words: impl IntoIterator<Item = u64>) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for w in words {
        for b in w.to_le_bytes() {
            hash ^= u64::from(b);
            hash = hash.wrapping_mul(0x0100_0000_01b3);
        }
    }
    hash
}

/// An array type the checkpoint stores: its checksum and shape.
trait Stored: ReadNpyExt + Sized {
    type Shape: PartialEq + std::fmt::Debug;
    fn sum(&self) -> u64;
    fn shape_of(&self) -> Self::Shape;
}

impl Stored for Array2<f64> {
    type Shape = (usize, usize);
    fn sum(&self) -> u64 {
        checksum(self.iter().map(|v| v.to_bits()))
    }
    fn shape_of(&self) -> (usize, usize) {
        self.dim()
    }
}

impl Stored for Array2<bool> {
    type Shape = (usize, usize);
    fn sum(&self) -> u64 {
        checksum(self.iter().map(|&v| u64::from(v)))
    }
    fn shape_of(&self) -> (usize, usize) {
        self.dim()
    }
}

impl Stored for Array1<f64> {
    type Shape = usize;
    fn sum(&self) -> u64 {
        checksum(self.iter().map(|v| v.to_bits()))
    }
    fn shape_of(&self) -> usize {
        self.len()
    }
}

fn read_array<A: Stored>(dir: &Path, name: &str, shape: A::Shape, sum: u64) -> Result<A, Error> {
    let path = dir.join(format!("{name}.npy"));
    let file = File::open(&path).map_err(|e| io(&path, e))?;
    let a = A::read_npy(std::io::BufReader::new(file)).map_err(|e| fail(&path, e.to_string()))?;
    if a.shape_of() != shape {
        return Err(fail(
            &path,
            format!("shape {:?}, the grid needs {shape:?}", a.shape_of()),
        ));
    }
    let found = a.sum();
    if found != sum {
        return Err(fail(
            &path,
            format!(
                "checksum {found:016x} differs from {sum:016x} in {PARAMS_FILE}: the file was \
                 damaged or changed"
            ),
        ));
    }
    Ok(a)
}

// ---------------------------------------------------------------------------------------------
// Files

/// `<dir>.partial` and `<dir>.previous`, beside `dir`.
fn siblings(dir: &Path) -> Result<(PathBuf, PathBuf), Error> {
    let name = dir
        .file_name()
        .ok_or_else(|| fail(dir, "a checkpoint path must end in a directory name"))?
        .to_string_lossy()
        .into_owned();
    Ok((
        dir.with_file_name(format!("{name}.partial")),
        dir.with_file_name(format!("{name}.previous")),
    ))
}

/// An existing `dir` may be replaced only if it is empty or a checkpoint.
fn is_replaceable(dir: &Path) -> bool {
    let marked = fs::read_to_string(dir.join(PARAMS_FILE)).is_ok_and(|t| {
        t.lines().any(|l| {
            l.split_once('=').map(|(k, v)| (k.trim(), v.trim())) == Some(("format", FORMAT_NAME))
        })
    });
    marked || fs::read_dir(dir).is_ok_and(|mut d| d.next().is_none())
}

/// Creates `dir/name`, fills it with `fill`, flushes it and syncs it to disk.
fn write_file<E: std::fmt::Display>(
    dir: &Path,
    name: &str,
    fill: impl FnOnce(&mut BufWriter<File>) -> Result<(), E>,
) -> Result<(), Error> {
    let path = dir.join(name);
    let file = File::create(&path).map_err(|e| io(&path, e))?;
    let mut w = BufWriter::new(file);
    fill(&mut w).map_err(|e| fail(&path, e.to_string()))?;
    let file = w.into_inner().map_err(|e| io(&path, e.into_error()))?;
    file.sync_all().map_err(|e| io(&path, e))
}

/// Syncs a directory's entries to disk (on Unix; elsewhere a no-op).
fn sync_dir(dir: &Path) -> Result<(), Error> {
    #[cfg(unix)]
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| io(dir, e))?;
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

fn fail(path: &Path, reason: impl Into<String>) -> Error {
    Error::Checkpoint {
        path: path.display().to_string(),
        reason: reason.into(),
    }
}

fn io(path: &Path, e: std::io::Error) -> Error {
    fail(path, e.to_string())
}

fn invalid(dir: &Path, e: Error) -> Error {
    fail(dir, format!("the stored state is invalid: {e}"))
}

// ---------------------------------------------------------------------------------------------
// The parameter file

/// The parameter file's text for `state` and `params`.
fn params_text(state: &State, params: &StandardParams) -> Result<String, Error> {
    let g = state.grid();
    let b = |k: BoundaryKind| boundary_name(k).to_string();
    let mut lines = vec![
        ("format".to_string(), FORMAT_NAME.to_string()),
        ("version".into(), FORMAT_VERSION.to_string()),
        ("grid.nx".into(), g.nx().to_string()),
        ("grid.ny".into(), g.ny().to_string()),
        ("grid.dx".into(), format!("{:?}", g.dx())),
        ("grid.dy".into(), format!("{:?}", g.dy())),
        ("grid.x_boundary".into(), b(g.x_boundary())),
        ("grid.y_boundary".into(), b(g.y_boundary())),
        ("state.time".into(), format!("{:?}", state.time)),
        ("state.steps".into(), state.steps.to_string()),
        (
            "state.wind.u_star".into(),
            format!("{:?}", state.wind.u_star),
        ),
        (
            "state.wind.direction".into(),
            format!("{:?}", state.wind.direction),
        ),
        (
            "state.dt_next".into(),
            state.dt_next.map_or("none".into(), |dt| format!("{dt:?}")),
        ),
    ];
    lines.extend(params_lines(params)?);
    for (name, a) in state.f64_fields() {
        lines.push((format!("checksum.{name}"), format!("{:016x}", a.sum())));
    }
    lines.push((
        "checksum.bubble".into(),
        format!("{:016x}", state.bubble.sum()),
    ));
    lines.push((
        "checksum.inflow".into(),
        format!("{:016x}", state.inflow.sum()),
    ));
    let mut text = String::from(
        "# dunefield checkpoint: grid, model time and step count, the standard model's\n\
         # parameters, and a checksum (FNV-1a 64) of each array. `key = value`, one a line;\n\
         # numbers in Rust's shortest round-trip form. See docs/reliability.md.\n",
    );
    for (k, v) in lines {
        text.push_str(&format!("{k} = {v}\n"));
    }
    Ok(text)
}

/// Every parameter as `(key, value)`, in file order.
fn params_lines(params: &StandardParams) -> Result<Vec<(String, String)>, Error> {
    let mut w = Writer(Vec::new());
    visit_params(&mut w, &mut params.clone())?;
    Ok(w.0)
}

fn boundary_name(k: BoundaryKind) -> &'static str {
    match k {
        BoundaryKind::Periodic => "periodic",
        BoundaryKind::Open => "open",
    }
}

fn read_grid(e: &mut Entries) -> Result<Grid, Error> {
    let nx = e.parse("grid.nx")?;
    let ny = e.parse("grid.ny")?;
    let dx = e.parse("grid.dx")?;
    let dy = e.parse("grid.dy")?;
    let mut boundary = |key: &str| -> Result<BoundaryKind, Error> {
        match e.take(key)?.as_str() {
            "periodic" => Ok(BoundaryKind::Periodic),
            "open" => Ok(BoundaryKind::Open),
            other => Err(e.bad(key, other, "periodic or open")),
        }
    };
    let x = boundary("grid.x_boundary")?;
    let y = boundary("grid.y_boundary")?;
    Grid::new(nx, ny, dx, dy, x, y).map_err(|err| fail(&e.path, format!("grid: {err}")))
}

/// A walk over every parameter, shared by the writer and the reader so that the two cannot
/// disagree on a key. Each method writes the value under `key` (writer) or replaces it by the
/// file's (reader).
trait Visit {
    fn f64(&mut self, key: &str, v: &mut f64) -> Result<(), Error>;
    fn usize(&mut self, key: &str, v: &mut usize) -> Result<(), Error>;
    fn bool(&mut self, key: &str, v: &mut bool) -> Result<(), Error>;
    /// One of `options`: the tag of an enum.
    fn tag(
        &mut self,
        key: &str,
        v: &mut &'static str,
        options: &[&'static str],
    ) -> Result<(), Error>;
    /// `none` or a number.
    fn opt_f64(&mut self, key: &str, v: &mut Option<f64>) -> Result<(), Error>;
}

/// Every field of `p`, destructured exhaustively so that a field added to any of these structs
/// fails to compile here until it is given a key.
fn visit_params(v: &mut impl Visit, p: &mut StandardParams) -> Result<(), Error> {
    let StandardParams {
        u_star,
        separation,
        shear,
        saltation,
        avalanche,
        stage_tolerance,
        rho_sand,
        scheme,
        policy,
        influx,
        filter_fraction,
        allow_unstable,
        control,
    } = p;
    v.f64("u_star", u_star)?;
    visit_separation(v, separation)?;
    visit_shear(v, shear)?;
    visit_saltation(v, saltation)?;
    visit_avalanche(v, avalanche)?;
    v.f64("stage_tolerance", stage_tolerance)?;
    v.f64("rho_sand", rho_sand)?;
    let mut tag = match scheme {
        Scheme::ForwardEuler => "forward_euler",
        Scheme::Heun => "heun",
        Scheme::SspRk3 => "ssp_rk3",
        Scheme::Rk4 => "rk4",
    };
    v.tag(
        "scheme",
        &mut tag,
        &["forward_euler", "heun", "ssp_rk3", "rk4"],
    )?;
    *scheme = match tag {
        "forward_euler" => Scheme::ForwardEuler,
        "heun" => Scheme::Heun,
        "rk4" => Scheme::Rk4,
        _ => Scheme::SspRk3,
    };
    visit_policy(v, policy)?;
    v.f64("influx", influx)?;
    v.opt_f64("filter_fraction", filter_fraction)?;
    v.bool("allow_unstable", allow_unstable)?;
    let mut tag = if control.is_some() {
        "spectral"
    } else {
        "none"
    };
    v.tag("control", &mut tag, &["none", "spectral"])?;
    if tag == "none" {
        *control = None;
        return Ok(());
    }
    let StepControl {
        tolerance,
        max_growth,
    } = control.get_or_insert_with(StepControl::default);
    v.f64("control.tolerance", tolerance)?;
    v.f64("control.max_growth", max_growth)
}

fn visit_separation(v: &mut impl Visit, p: &mut SeparationParams) -> Result<(), Error> {
    let SeparationParams {
        brink_angle_deg,
        slope_limit_deg,
        filter,
        strict,
    } = p;
    v.f64("separation.brink_angle_deg", brink_angle_deg)?;
    v.f64("separation.slope_limit_deg", slope_limit_deg)?;
    let mut tag = match filter {
        BrinkFilter::Off => "off",
        BrinkFilter::Gaussian { .. } => "gaussian",
    };
    v.tag("separation.filter", &mut tag, &["off", "gaussian"])?;
    match (tag, &mut *filter) {
        ("off", _) => *filter = BrinkFilter::Off,
        (_, BrinkFilter::Gaussian { sigma }) => v.f64("separation.filter.sigma", sigma)?,
        _ => {
            let mut sigma = 0.0;
            v.f64("separation.filter.sigma", &mut sigma)?;
            *filter = BrinkFilter::Gaussian { sigma };
        }
    }
    v.bool("separation.strict", strict)
}

fn visit_shear(v: &mut impl Visit, p: &mut ShearParams) -> Result<(), Error> {
    let ShearParams {
        z0,
        l_char,
        kappa,
        rho_air,
        filter,
        padding,
    } = p;
    v.f64("shear.z0", z0)?;
    v.f64("shear.l_char", l_char)?;
    v.f64("shear.kappa", kappa)?;
    v.f64("shear.rho_air", rho_air)?;
    // The filter's numbers, as (key suffix, value) in a fixed order per variant.
    let (mut tag, mut a, mut b) = match *filter {
        Filter::Off => ("off", 0.0, 0.0),
        Filter::Exponential { order, strength } => ("exponential", order, strength),
        Filter::Cutoff { wavelength, order } => ("cutoff", wavelength, order),
    };
    v.tag("shear.filter", &mut tag, &["off", "exponential", "cutoff"])?;
    *filter = match tag {
        "off" => Filter::Off,
        "exponential" => {
            v.f64("shear.filter.order", &mut a)?;
            v.f64("shear.filter.strength", &mut b)?;
            Filter::Exponential {
                order: a,
                strength: b,
            }
        }
        _ => {
            v.f64("shear.filter.wavelength", &mut a)?;
            v.f64("shear.filter.order", &mut b)?;
            Filter::Cutoff {
                wavelength: a,
                order: b,
            }
        }
    };
    v.f64("shear.padding", padding)
}

fn visit_saltation(v: &mut impl Visit, p: &mut SaltationParams) -> Result<(), Error> {
    let SaltationParams {
        g,
        kappa,
        rho_air,
        rho_quartz,
        z_m,
        z_1,
        z0,
        d,
        c_d,
        u_star_t,
        gamma,
        alpha,
        entrainment_floor,
        periodic_tolerance,
        max_iterations,
    } = p;
    for (key, x) in [
        ("saltation.g", g),
        ("saltation.kappa", kappa),
        ("saltation.rho_air", rho_air),
        ("saltation.rho_quartz", rho_quartz),
        ("saltation.z_m", z_m),
        ("saltation.z_1", z_1),
        ("saltation.z0", z0),
        ("saltation.d", d),
        ("saltation.c_d", c_d),
        ("saltation.u_star_t", u_star_t),
        ("saltation.gamma", gamma),
        ("saltation.alpha", alpha),
        ("saltation.entrainment_floor", entrainment_floor),
        ("saltation.periodic_tolerance", periodic_tolerance),
    ] {
        v.f64(key, x)?;
    }
    v.usize("saltation.max_iterations", max_iterations)
}

fn visit_avalanche(v: &mut impl Visit, p: &mut AvalancheParams) -> Result<(), Error> {
    let AvalancheParams {
        repose_angle_deg,
        relaxed_angle_deg,
        tolerance,
        max_iterations,
    } = p;
    v.f64("avalanche.repose_angle_deg", repose_angle_deg)?;
    v.f64("avalanche.relaxed_angle_deg", relaxed_angle_deg)?;
    v.f64("avalanche.tolerance", tolerance)?;
    v.usize("avalanche.max_iterations", max_iterations)
}

fn visit_policy(v: &mut impl Visit, p: &mut StepPolicy) -> Result<(), Error> {
    let StepPolicy {
        max_dt,
        tolerance,
        band,
        safety,
        growth_from,
        deposit_limit,
    } = p;
    v.f64("policy.max_dt", max_dt)?;
    v.f64("policy.tolerance", tolerance)?;
    v.f64("policy.band.0", &mut band.0)?;
    v.f64("policy.band.1", &mut band.1)?;
    v.f64("policy.safety", safety)?;
    v.f64("policy.growth_from", growth_from)?;
    v.opt_f64("policy.deposit_limit", deposit_limit)
}

/// Records every parameter as text.
struct Writer(Vec<(String, String)>);

impl Visit for Writer {
    fn f64(&mut self, key: &str, v: &mut f64) -> Result<(), Error> {
        if !v.is_finite() {
            return Err(Error::Checkpoint {
                path: PARAMS_FILE.into(),
                reason: format!("parameter {key} = {v} is not finite and cannot be stored"),
            });
        }
        self.0.push((key.into(), format!("{v:?}")));
        Ok(())
    }
    fn usize(&mut self, key: &str, v: &mut usize) -> Result<(), Error> {
        self.0.push((key.into(), v.to_string()));
        Ok(())
    }
    fn bool(&mut self, key: &str, v: &mut bool) -> Result<(), Error> {
        self.0.push((key.into(), v.to_string()));
        Ok(())
    }
    fn tag(&mut self, key: &str, v: &mut &'static str, _: &[&'static str]) -> Result<(), Error> {
        self.0.push((key.into(), (*v).into()));
        Ok(())
    }
    fn opt_f64(&mut self, key: &str, v: &mut Option<f64>) -> Result<(), Error> {
        match v {
            None => {
                self.0.push((key.into(), "none".into()));
                Ok(())
            }
            Some(x) => self.f64(key, x),
        }
    }
}

/// Replaces every parameter by the file's value.
struct Reader<'a>(&'a mut Entries);

impl Visit for Reader<'_> {
    fn f64(&mut self, key: &str, v: &mut f64) -> Result<(), Error> {
        *v = self.0.parse(key)?;
        if !v.is_finite() {
            return Err(self.0.bad(key, &v.to_string(), "a finite number"));
        }
        Ok(())
    }
    fn usize(&mut self, key: &str, v: &mut usize) -> Result<(), Error> {
        *v = self.0.parse(key)?;
        Ok(())
    }
    fn bool(&mut self, key: &str, v: &mut bool) -> Result<(), Error> {
        *v = self.0.parse(key)?;
        Ok(())
    }
    fn tag(
        &mut self,
        key: &str,
        v: &mut &'static str,
        options: &[&'static str],
    ) -> Result<(), Error> {
        let found = self.0.take(key)?;
        *v = options
            .iter()
            .copied()
            .find(|o| *o == found)
            .ok_or_else(|| self.0.bad(key, &found, &options.join(" or ")))?;
        Ok(())
    }
    fn opt_f64(&mut self, key: &str, v: &mut Option<f64>) -> Result<(), Error> {
        if self.0.map.get(key).is_some_and(|(_, s)| s == "none") {
            self.0.take(key)?;
            *v = None;
        } else {
            let mut x = 0.0;
            self.f64(key, &mut x)?;
            *v = Some(x);
        }
        Ok(())
    }
}

/// The parsed `key = value` lines of a parameter file, consumed key by key.
struct Entries {
    path: PathBuf,
    map: BTreeMap<String, (usize, String)>,
}

impl Entries {
    fn new(text: &str, path: &Path) -> Result<Self, Error> {
        let mut map = BTreeMap::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let Some((k, v)) = line.split_once('=') else {
                return Err(fail(
                    path,
                    format!("line {}: {line:?} is not `key = value`", n + 1),
                ));
            };
            let k = k.trim().to_string();
            if map
                .insert(k.clone(), (n + 1, v.trim().to_string()))
                .is_some()
            {
                return Err(fail(path, format!("line {}: key {k} appears twice", n + 1)));
            }
        }
        Ok(Entries {
            path: path.to_path_buf(),
            map,
        })
    }

    fn take(&mut self, key: &str) -> Result<String, Error> {
        self.map.remove(key).map(|(_, v)| v).ok_or_else(|| {
            fail(
                &self.path,
                format!("key {key} is missing (a truncated or hand-edited file?)"),
            )
        })
    }

    fn parse<T: std::str::FromStr>(&mut self, key: &str) -> Result<T, Error>
    where
        T::Err: std::fmt::Display,
    {
        let v = self.take(key)?;
        v.parse()
            .map_err(|e: T::Err| fail(&self.path, format!("{key} = {v:?}: {e}")))
    }

    fn bad(&self, key: &str, value: &str, expected: &str) -> Error {
        fail(
            &self.path,
            format!("{key} = {value:?}, expected {expected}"),
        )
    }

    /// Fails on a key no reader took (a newer format or a typo).
    fn finish(self) -> Result<(), Error> {
        match self.map.into_iter().next() {
            None => Ok(()),
            Some((k, (line, _))) => Err(fail(&self.path, format!("line {line}: unknown key {k}"))),
        }
    }
}
