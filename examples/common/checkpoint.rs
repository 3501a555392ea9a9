//! `--checkpoint-every N` and `--resume DIR` for the examples. Include it with
//!
//! ```ignore
//! #[path = "common/checkpoint.rs"]
//! mod checkpoint_args;
//! ```
//!
//! flatten [`CheckpointArgs`] into the example's `clap` arguments (`#[command(flatten)]`) and
//! start from [`CheckpointArgs::begin`]: the model it returns writes the checkpoints itself (a
//! [`Checkpointer`] observer); call `model.finish(&state)` at the end for the last one.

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
    ) -> Result<(State, Stepper), Error> {
        let state = self.start(grid, params, fresh)?;
        let mut model = standard_model(grid, params)?;
        if let Some(ck) = self.checkpointer(out, params)? {
            model.push_observer(Box::new(ck));
        }
        model.init(&state)?;
        Ok((state, model))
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

    /// The checkpointer of this run, writing into `out/checkpoint`, if `--checkpoint-every` was
    /// given.
    fn checkpointer(
        &self,
        out: &Path,
        params: &StandardParams,
    ) -> Result<Option<Checkpointer>, Error> {
        Ok(match self.checkpoint_every {
            Some(n) => {
                let ck = Checkpointer::new(out.join("checkpoint"), n, params)?;
                println!("checkpoint every {n} steps into {}", ck.dir().display());
                Some(ck)
            }
            None => None,
        })
    }
}
