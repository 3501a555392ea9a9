//! `--checkpoint-every N` and `--resume DIR` for the examples. Include it with
//!
//! ```ignore
//! #[path = "common/checkpoint.rs"]
//! mod checkpoint_args;
//! ```
//!
//! flatten [`CheckpointArgs`] into the example's `clap` arguments (`#[command(flatten)]`),
//! start from [`CheckpointArgs::begin`] and call [`Checkpoints::after_step`] after every step
//! and [`Checkpoints::finish`] at the end.

use std::path::{Path, PathBuf};

use dunefield::checkpoint::{self, Checkpointer};
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::Grid;
use dunefield::{Error, State, Stepper};

/// Checkpoint options shared by the long examples.
#[derive(clap::Args, Debug, Clone)]
pub struct CheckpointArgs {
    /// Write a checkpoint to <out>/checkpoint every N steps (and at the end of the run).
    #[arg(long, value_name = "N")]
    pub checkpoint_every: Option<u64>,
    /// Continue from the checkpoint in DIR. The grid and model parameters given must be those of
    /// the checkpointed run; the run length may be longer. Diagnostics cover the resumed part.
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
}

impl CheckpointArgs {
    /// What a run starts with: the state ([`Self::start`]), its checkpoints into
    /// `out/checkpoint` ([`Self::checkpoints`]) and the standard model, initialised on the state.
    pub fn begin(
        &self,
        grid: &Grid,
        params: &StandardParams,
        out: &Path,
        fresh: impl FnOnce() -> Result<State, Error>,
    ) -> Result<(State, Checkpoints, Stepper), Error> {
        let state = self.start(grid, params, fresh)?;
        let checkpoints = self.checkpoints(out, params)?;
        let mut model = standard_model(grid, params)?;
        model.init(&state)?;
        Ok((state, checkpoints, model))
    }

    /// The state to start from: the checkpoint of `--resume` (checked against `grid` and
    /// `params`), or `fresh()`.
    fn start(
        &self,
        grid: &Grid,
        params: &StandardParams,
        fresh: impl FnOnce() -> Result<State, Error>,
    ) -> Result<State, Error> {
        match &self.resume {
            Some(dir) => {
                let state = checkpoint::read_matching(dir, grid, params)?;
                println!(
                    "resuming from {} at step {}, t = {:.0} s",
                    dir.display(),
                    state.steps,
                    state.time
                );
                Ok(state)
            }
            None => fresh(),
        }
    }

    /// The checkpoints of this run, written into `out/checkpoint` if `--checkpoint-every` was
    /// given.
    fn checkpoints(&self, out: &Path, params: &StandardParams) -> Result<Checkpoints, Error> {
        let inner = match self.checkpoint_every {
            Some(n) => {
                let ck = Checkpointer::new(out.join("checkpoint"), n, params)?;
                println!("checkpoint every {n} steps into {}", ck.dir().display());
                Some(ck)
            }
            None => None,
        };
        Ok(Checkpoints { inner })
    }
}

/// Periodic checkpoints of a run (nothing if `--checkpoint-every` was not given).
pub struct Checkpoints {
    inner: Option<Checkpointer>,
}

impl Checkpoints {
    /// Writes a checkpoint if this step is one of them.
    pub fn after_step(&mut self, state: &State) -> Result<(), Error> {
        match &mut self.inner {
            Some(ck) => ck.after_step(state).map(|_| ()),
            None => Ok(()),
        }
    }

    /// Writes the final checkpoint.
    pub fn finish(&self, state: &State) -> Result<(), Error> {
        match &self.inner {
            Some(ck) => ck.write(state),
            None => Ok(()),
        }
    }
}
