//! # dunefield
//!
//! A continuum model of aeolian sand dunes: the minimal dune model of Sauermann, Kroy &
//! Herrmann as extended by Schwämmle & Herrmann, "Modelling transverse dunes". Each physical
//! process is a component in a module of its own:
//!
//! | module | component | process |
//! |---|---|---|
//! | [`surface`] | [`surface::Grid`], [`State`], [`surface::Exner`] | grid, fields, mass-conserving surface update |
//! | [`bubble`] | [`bubble::Separation`] | separation bubble in the lee of a brink |
//! | [`shear`] | [`shear::WengFourier`] | wind shear stress, in Fourier space |
//! | [`saltation`] | [`saltation::Steady2D`] | steady saltation with a saturation length |
//! | [`avalanche`] | [`avalanche::Bouchaud`] | relaxation to the angle of repose |
//!
//! Around them: [`integrator`] (flux-form Runge–Kutta time stepping and the step estimate),
//! [`stability`] (the flat bed's dispersion relation), [`standard`] (the paper's chain with its
//! defaults, [`standard::standard_model`]) and [`analysis`] (dunes, heights, spacing,
//! migration). With the `checkpoint` feature, [`checkpoint`](crate#modules) writes and reads
//! restartable checkpoints (`docs/reliability.md`).
//!
//! Components own their parameters and scratch, never the state. They are joined by the
//! [`Model`] trait, each with a [`Role`], and run by one mechanism, the [`Chain`], with the same
//! checks wherever it runs: in a [`Stepper`] (with boundary plug-ins ([`Boundary`]) and
//! observers around it) or inside an [`integrator::Integrator`] at every Runge–Kutta stage. The
//! wind is forcing data in the state ([`Wind`], set by [`forcing`]). The standard model is an
//! open stepper with named parts (`docs/writing_a_component.md`). Units are SI throughout; time
//! is in seconds ([`YEAR`], [`HOUR`] help).
//!
//! ```
//! use dunefield::surface::{BoundaryKind, Exner, Grid, RHO_SAND};
//! use dunefield::{ConstantInflux, State, Stepper};
//!
//! // A 200 m profile, open in x, with a sand bed 0.5 m deep and one Gaussian hill.
//! let grid = Grid::profile(200, 1.0, BoundaryKind::Open)?;
//! let mut state = State::flat(&grid, 0.5)?.with_hill(100.0, 0.0, 2.0, 10.0)?;
//! let volume = state.sand_volume();
//!
//! // The surface update alone, fed by a constant inlet flux of 0.017 kg/m/s.
//! let mut stepper = Stepper::new()
//!     .with_boundary(ConstantInflux::new(0.017)?)
//!     .with(Exner::new(&grid, RHO_SAND)?);
//! stepper.init(&state)?;
//! state.qx.column_mut(0).fill(0.017);
//! let info = stepper.step(&mut state, dunefield::HOUR)?;
//!
//! // Every cubic metre is accounted for.
//! let change = state.sand_volume() - volume;
//! assert!((change - info.ledger.net()).abs() <= 1e-12 * volume);
//! # Ok::<(), dunefield::Error>(())
//! ```
//!
//! The model, its parameters and the map from equations to files are in `docs/model.md`.
//!
//! # Threads
//! With the `rayon` feature, the shear's transforms and the saltation run their independent
//! loops (rows, blocks of rows, the cells of a column) on rayon's current thread pool: the
//! global pool (its size set by `RAYON_NUM_THREADS`), or a pool of your own when the calls run
//! inside its `ThreadPool::install` (a `Stepper` is `Send`: build it anywhere and move it in). The results are bit-identical to the serial build for any number of threads, and a
//! pool of one thread runs the serial code. The other components are serial
//! (`docs/performance.md`).
#![warn(missing_docs)]

pub mod analysis;
pub mod avalanche;
pub mod boundary;
pub mod bubble;
#[cfg(feature = "case")]
pub mod case;
mod chain;
#[cfg(feature = "checkpoint")]
pub mod checkpoint;
mod dispatch;
mod error;
pub mod forcing;
pub mod integrator;
mod memory;
mod model;
#[cfg(feature = "case")]
pub mod netcdf;
#[cfg(feature = "serde")]
mod off;
mod parallel;
pub mod saltation;
pub mod shear;
pub mod stability;
pub mod standard;
mod state;
mod stepper;
pub mod surface;
#[cfg(feature = "proptest")]
pub mod testing;

/// The array crate of the API (ndarray 0.17), so that callers use the same version.
pub use ndarray;

pub use boundary::{Boundary, ConstantInflux};
pub use chain::{Chain, Place};
pub use error::{Error, UserError};
pub use model::{Field, Ledger, Model, Role, StepInfo};
pub use stepper::{Every, Observer, Stepper};
pub use surface::{State, Wind};

/// One hour, s.
pub const HOUR: f64 = 3600.0;
/// One day, s.
pub const DAY: f64 = 86_400.0;
/// One Julian year (365.25 days), s.
pub const YEAR: f64 = 365.25 * DAY;

/// The README's usage example, compiled and run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;

/// The examples of `docs/writing_a_component.md`, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../docs/writing_a_component.md")]
struct WritingAComponentDoctests;

/// The example of `docs/getting_started.md`, compiled and run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../docs/getting_started.md")]
struct GettingStartedDoctests;
