//! The [`Stepper`]: boundary plug-ins, one [`Chain`] of components run once per step, and
//! observers — assembled by the caller.

use crate::boundary::Boundary;
use crate::chain::{Audit, Chain, Place, audit};
use crate::error::Error;
use crate::model::{Model, Role, StepInfo};
use crate::state::State;

/// Something that watches the run: output, progress, checkpoints, diagnostics.
///
/// A closure `FnMut(&State, &StepInfo) -> Result<(), Error> + Send` is an observer (of every
/// step). [`Observer::init`] runs at [`Stepper::init`], [`Observer::observe`] after every
/// completed step, [`Observer::finish`] when the caller ends the run ([`Stepper::finish`]).
pub trait Observer: Send {
    /// Called once by [`Stepper::init`] with the initial state.
    ///
    /// # Errors
    /// The observer's own failure; `init` fails.
    fn init(&mut self, _state: &State) -> Result<(), Error> {
        Ok(())
    }

    /// Called after every completed step with the state and the step's report.
    ///
    /// # Errors
    /// The observer's own failure (e.g. a file could not be written). The step itself has
    /// completed (the state holds it); the error is reported after it.
    fn observe(&mut self, _state: &State, _info: &StepInfo) -> Result<(), Error> {
        Ok(())
    }

    /// Called by [`Stepper::finish`] at the end of a run, e.g. to write a last output.
    ///
    /// # Errors
    /// The observer's own failure.
    fn finish(&mut self, _state: &State) -> Result<(), Error> {
        Ok(())
    }
}

impl<F> Observer for F
where
    F: FnMut(&State, &StepInfo) -> Result<(), Error> + Send,
{
    fn observe(&mut self, state: &State, info: &StepInfo) -> Result<(), Error> {
        self(state, info)
    }
}

/// Calls an observer only every `n` steps (by `state.steps`); `init` and `finish` always.
pub struct Every<O> {
    n: u64,
    inner: O,
}

impl<O: Observer> Every<O> {
    /// Wraps `inner` so that it sees every `n`-th step (`n = 0` is taken as 1).
    pub fn new(n: u64, inner: O) -> Self {
        Every { n: n.max(1), inner }
    }
}

impl<O: Observer> Observer for Every<O> {
    fn init(&mut self, state: &State) -> Result<(), Error> {
        self.inner.init(state)
    }
    fn observe(&mut self, state: &State, info: &StepInfo) -> Result<(), Error> {
        if state.steps.is_multiple_of(self.n) {
            self.inner.observe(state, info)
        } else {
            Ok(())
        }
    }
    fn finish(&mut self, state: &State) -> Result<(), Error> {
        self.inner.finish(state)
    }
}

/// Boundary plug-ins, one [`Chain`] of components run once per step, and observers.
///
/// ```
/// use dunefield::surface::{BoundaryKind, Exner, Grid, RHO_SAND};
/// use dunefield::{ConstantInflux, State, Stepper};
///
/// let grid = Grid::profile(64, 1.0, BoundaryKind::Open)?;
/// let mut state = State::flat(&grid, 0.5)?;
/// let mut stepper = Stepper::new()
///     .with_boundary(ConstantInflux::new(0.01)?)
///     .with(Exner::new(&grid, RHO_SAND)?);
/// stepper.init(&state)?;
/// let info = stepper.step(&mut state, 3600.0)?;
/// assert!(info.ledger.volume_in >= 0.0);
/// assert_eq!(state.steps, 1);
/// # Ok::<(), dunefield::Error>(())
/// ```
///
/// One step of `dt` seconds runs: every boundary's [`Boundary::before_step`], the chain
/// ([`Chain::run`]: typically an [`crate::integrator::Integrator`] over the transport chain,
/// then relaxations and sources), every boundary's [`Boundary::after_step`], then advances
/// `state.time` and `state.steps`, brings the forcing up to the new time ([`Chain::sync`])
/// and calls the observers. Every boundary plug-in is checked after it runs as a chain checks
/// its components (fields finite, `h ≥ ground`, ledger valid and balanced; the error names
/// the plug-in). The returned [`StepInfo`] sums the ledgers of all of them;
/// [`Stepper::chain`]`.reports()` gives each component's own report.
///
/// A bare chain of components (bubble → shear → saltation → surface update → avalanches) is
/// forward Euler in time: one evaluation of the fluxes per step, which amplifies every
/// travelling mode. Put the transport in an [`crate::integrator::Integrator`] for the
/// Runge–Kutta schemes ([`crate::standard::standard_model`] does).
///
/// If a component fails, the step stops there with its error and the time is not advanced.
pub struct Stepper {
    chain: Chain,
    boundaries: Vec<Box<dyn Boundary>>,
    observers: Vec<Box<dyn Observer>>,
    initialised: bool,
    /// The state before the step in progress, to restore it if the step fails (made at
    /// `init`; copied into, never allocated, in a step).
    backup: Option<State>,
}

impl Default for Stepper {
    fn default() -> Self {
        Stepper::new()
    }
}

impl Stepper {
    /// An empty stepper.
    pub fn new() -> Self {
        Stepper {
            chain: Chain::new(Place::Step),
            boundaries: Vec::new(),
            observers: Vec::new(),
            initialised: false,
            backup: None,
        }
    }

    /// Appends a component to the chain (consuming builder).
    pub fn with(mut self, model: impl Model) -> Self {
        self.push(Box::new(model));
        self
    }

    /// Appends a boundary plug-in (consuming builder).
    pub fn with_boundary(mut self, boundary: impl Boundary + 'static) -> Self {
        self.boundaries.push(Box::new(boundary));
        self.initialised = false;
        self
    }

    /// Appends an observer (consuming builder).
    pub fn with_observer(mut self, observer: impl Observer + 'static) -> Self {
        self.observers.push(Box::new(observer));
        self
    }

    /// Appends a boxed component to the chain.
    pub fn push(&mut self, model: Box<dyn Model>) {
        self.chain.push(model);
        self.initialised = false;
    }

    /// Appends a boundary plug-in.
    pub fn push_boundary(&mut self, boundary: Box<dyn Boundary>) {
        self.boundaries.push(boundary);
        self.initialised = false;
    }

    /// Replaces the boundary plug-in called `name` (e.g. the standard model's
    /// `"constant influx"`) and returns the old one. Call [`Stepper::init`] again before
    /// stepping.
    ///
    /// # Errors
    /// [`Error::NoSuchPart`] if no plug-in is called `name`.
    pub fn replace_boundary(
        &mut self,
        name: &str,
        boundary: impl Boundary + 'static,
    ) -> Result<Box<dyn Boundary>, Error> {
        let k = self
            .boundaries
            .iter()
            .position(|b| b.name() == name)
            .ok_or_else(|| Error::NoSuchPart {
                name: name.to_string(),
            })?;
        self.initialised = false;
        Ok(std::mem::replace(
            &mut self.boundaries[k],
            Box::new(boundary),
        ))
    }

    /// Appends an observer.
    pub fn push_observer(&mut self, observer: Box<dyn Observer>) {
        self.observers.push(observer);
    }

    /// The chain of components.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The chain of components, to reach or change its parts ([`Chain::get_mut`],
    /// [`Chain::insert_after`], [`Chain::replace`]).
    pub fn chain_mut(&mut self) -> &mut Chain {
        &mut self.chain
    }

    /// The components, in chain order.
    pub fn models(&self) -> impl Iterator<Item = &dyn Model> {
        self.chain.models()
    }

    /// The first component of type `T`, also inside an integrator ([`Chain::get_mut`]).
    pub fn part_mut<T: Model>(&mut self) -> Option<&mut T> {
        self.chain.get_mut::<T>()
    }

    /// The first component of type `T`, also inside an integrator ([`Chain::get`]).
    pub fn part<T: Model>(&self) -> Option<&T> {
        self.chain.get::<T>()
    }

    /// Inserts `model` right after the part called `name`, also inside an integrator's
    /// transport chain ([`Chain::insert_after`]). Call [`Stepper::init`] again before stepping.
    ///
    /// # Errors
    /// [`Error::NoSuchPart`].
    pub fn insert_after(&mut self, name: &str, model: impl Model) -> Result<(), Error> {
        self.initialised = false;
        self.chain.insert_after(name, Box::new(model))
    }

    /// Replaces the part called `name` (also inside an integrator) and returns the old one.
    /// Call [`Stepper::init`] again before stepping.
    ///
    /// # Errors
    /// [`Error::NoSuchPart`].
    pub fn replace(&mut self, name: &str, model: impl Model) -> Result<Box<dyn Model>, Error> {
        self.initialised = false;
        self.chain.replace(name, Box::new(model))
    }

    /// Validates the state ([`State::validate`]), the chain ([`Chain::init`]: roles, order,
    /// every component's `init`) and every plug-in's `init`, then brings the forcing to the
    /// state's time ([`Chain::sync`], on a copy: `init` does not change the state) and calls
    /// the observers' `init`.
    ///
    /// # Errors
    /// [`Error::ChainOrder`], [`Error::ChainRole`] or whatever a component's, plug-in's or
    /// observer's `init` reports.
    pub fn init(&mut self, state: &State) -> Result<(), Error> {
        self.initialised = false;
        state.validate()?;
        self.chain.init(state)?;
        for boundary in &mut self.boundaries {
            boundary.init(state)?;
        }
        for observer in &mut self.observers {
            observer.init(state)?;
        }
        // Made here, so that a step only copies into it.
        back_up(&mut self.backup, state)?;
        self.initialised = true;
        Ok(())
    }

    /// Brings the forcing up to `state.time` without stepping ([`Chain::sync`]): the wind a
    /// forcing component gives for this time is set in `state.wind`, and the step estimate of
    /// an integrator follows it. [`Stepper::run_until`] calls it before each step and
    /// [`Stepper::step`] after each step; call it yourself after you change `state.time` or
    /// the forcing by hand between steps.
    ///
    /// # Errors
    /// [`Error::NotInitialised`], or the error of a forcing component.
    pub fn sync(&mut self, state: &mut State) -> Result<(), Error> {
        if !self.initialised || !self.chain.is_initialised() {
            return Err(Error::NotInitialised);
        }
        self.chain.sync(state)
    }

    /// Advances `state` by one step of `dt` seconds. The step is all or nothing: it either
    /// succeeds, or returns the error with the **whole** state — every field, the wind, `time`,
    /// `steps` and `dt_next` — as it was before the step, whatever failed: a boundary plug-in,
    /// a component (also one after the integrator), a check, or an observer. (A failing
    /// observer undoes the step it was shown, so a retry does not apply that step twice; what
    /// the observer had already written outside the state stays written. Components that keep
    /// memory of their own across steps are not rolled back.)
    ///
    /// # Errors
    /// [`Error::NotInitialised`] before [`Stepper::init`] (or after a change of the chain);
    /// [`Error::BadTimeStep`] for a `dt` that is not finite and positive or that does not
    /// advance a finite `time` to a finite, later time; [`Error::BadParameter`] for a `time`
    /// that is not finite, a `dt_next` that is not finite and positive, or `steps` at its
    /// largest value; [`Error::SandBelowGround`] if `h < ground` somewhere (e.g. after an edit
    /// between steps); [`Error::ShapeMismatch`] or [`Error::Layout`]; or the first error of a
    /// plug-in, a component, a check or an observer.
    pub fn step(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::BadTimeStep { dt });
        }
        if !self.initialised || !self.chain.is_initialised() {
            return Err(Error::NotInitialised);
        }
        if !state.time.is_finite() {
            return Err(Error::param("time", state.time, "finite"));
        }
        let end = state.time + dt;
        if !(end.is_finite() && end > state.time) {
            return Err(Error::BadTimeStep { dt });
        }
        if state.steps == u64::MAX {
            return Err(Error::param(
                "steps",
                state.steps as f64,
                "below the largest u64 (the count would overflow)",
            ));
        }
        if let Some(next) = state.dt_next {
            crate::error::positive("dt_next", next)?;
        }
        state.check_shapes()?;
        let start = Audit::of(state);
        if let Some((j, i, h, ground)) = start.below {
            return Err(Error::SandBelowGround { j, i, h, ground });
        }
        back_up(&mut self.backup, state)?;
        match self.advance(state, dt, start.volume) {
            Ok(total) => Ok(total),
            Err(e) => {
                if let Some(b) = &mut self.backup {
                    state.copy_from(b);
                    // The components' view of the forcing (an integrator's step estimate) as
                    // it was before the step: brought to the restored time on the backup,
                    // which is scratch from here on (a failure here changes nothing of the
                    // state and is not reported over the step's own error).
                    let _ = self.chain.sync(b);
                }
                Err(e)
            }
        }
    }

    /// The step itself, on a state that [`Stepper::step`] has checked and backed up.
    fn advance(&mut self, state: &mut State, dt: f64, volume: f64) -> Result<StepInfo, Error> {
        self.chain.clear_reports();
        let mut total = StepInfo::default();
        let mut volume = volume;
        for boundary in &mut self.boundaries {
            let ledger = boundary.before_step(state, dt)?;
            volume = audit(state, boundary.name(), Role::Source, &ledger, volume)?;
            total.ledger += ledger;
        }
        let (info, mut volume) = self.chain.run_from(state, dt, volume)?;
        total.absorb(&info);
        for boundary in &mut self.boundaries {
            let ledger = boundary.after_step(state, dt)?;
            volume = audit(state, boundary.name(), Role::Source, &ledger, volume)?;
            total.ledger += ledger;
        }
        state.time += dt;
        state.steps += 1;
        self.chain.sync(state)?;
        for observer in &mut self.observers {
            observer.observe(state, &total)?;
        }
        Ok(total)
    }

    /// Calls every observer's [`Observer::finish`] with the final state.
    ///
    /// # Errors
    /// The first observer's failure.
    pub fn finish(&mut self, state: &State) -> Result<(), Error> {
        for observer in &mut self.observers {
            observer.finish(state)?;
        }
        Ok(())
    }

    /// Runs `n` steps of `dt` seconds and returns their summed report.
    ///
    /// # Errors
    /// As [`Stepper::step`]; the run stops at the first error.
    pub fn run(&mut self, state: &mut State, dt: f64, n: usize) -> Result<StepInfo, Error> {
        let mut total = StepInfo::default();
        for _ in 0..n {
            total.absorb(&self.step(state, dt)?);
        }
        Ok(total)
    }

    /// Runs adaptive steps until `state.time` reaches `t_end` (s): each step is the chain's
    /// [`Stepper::stable_dt`] for the forcing at the step's start (shortened to land exactly
    /// on `t_end`). Returns the summed report.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `t_end` or `state.time` is not finite or no component of the
    /// chain gives a step estimate, or as [`Stepper::step`].
    pub fn run_until(&mut self, state: &mut State, t_end: f64) -> Result<StepInfo, Error> {
        if !t_end.is_finite() {
            return Err(Error::param("t_end", t_end, "finite"));
        }
        if !state.time.is_finite() {
            return Err(Error::param("time", state.time, "finite"));
        }
        let mut total = StepInfo::default();
        while state.time < t_end {
            self.sync(state)?;
            let Some(dt) = self.stable_dt(state) else {
                return Err(Error::param(
                    "stable_dt",
                    f64::NAN,
                    "given by a component of the chain (add an integrator with an estimate)",
                ));
            };
            let dt = step_towards(t_end - state.time, dt);
            total.absorb(&self.step(state, dt)?);
        }
        Ok(total)
    }

    /// The smallest stable-step hint of the chain's components (s), if any has one.
    pub fn stable_dt(&self, state: &State) -> Option<f64> {
        self.chain.stable_dt(state)
    }
}

/// Copies `state` into `backup`, reusing its arrays when it is on the same grid (allocating
/// only the first time, or for a state on another grid).
fn back_up(backup: &mut Option<State>, state: &State) -> Result<(), Error> {
    match backup {
        Some(b) if b.grid() == state.grid() => b.copy_from(state),
        other => *other = Some(state.try_clone()?),
    }
    Ok(())
}

/// The step to take with `remaining` seconds to a target time and a regular step `dt`: land on
/// the target, stretching the step by up to 1 % rather than leave a sliver of a step.
pub(crate) fn step_towards(remaining: f64, dt: f64) -> f64 {
    if remaining <= dt * 1.01 {
        remaining
    } else {
        dt
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Field, Ledger};
    use crate::state::{BoundaryKind, Grid};
    use crate::surface::{Exner, RHO_SAND};

    /// A stand-in that declares it reads or writes the flux, to test the chain check.
    struct Declares {
        reads: &'static [Field],
        writes: &'static [Field],
    }
    impl Model for Declares {
        fn name(&self) -> &'static str {
            "declares"
        }
        fn reads(&self) -> &[Field] {
            self.reads
        }
        fn writes(&self) -> &[Field] {
            self.writes
        }
        fn step(&mut self, _: &mut State, _: f64) -> Result<StepInfo, Error> {
            Ok(StepInfo::default())
        }
    }

    fn grid() -> Grid {
        Grid::profile(8, 1.0, BoundaryKind::Periodic).unwrap()
    }

    #[test]
    fn a_reader_before_its_writer_is_an_error() {
        let s = State::flat(&grid(), 1.0).unwrap();
        let writer = Declares {
            reads: &[],
            writes: &[Field::Flux],
        };
        let mut bad = Stepper::new()
            .with(Exner::new(&grid(), RHO_SAND).unwrap())
            .with(writer);
        assert!(matches!(
            bad.init(&s),
            Err(Error::ChainOrder {
                component: "surface",
                field: "Field::Flux",
                ..
            })
        ));
        let writer = Declares {
            reads: &[],
            writes: &[Field::Flux],
        };
        let mut good = Stepper::new()
            .with(writer)
            .with(Exner::new(&grid(), RHO_SAND).unwrap());
        good.init(&s).unwrap();
        // A chain nobody writes the flux of reads the user's own field: allowed.
        let mut alone = Stepper::new().with(Exner::new(&grid(), RHO_SAND).unwrap());
        alone.init(&s).unwrap();
    }

    #[test]
    fn step_needs_init_and_a_valid_dt_and_advances_time() {
        let mut s = State::flat(&grid(), 1.0).unwrap();
        let mut st = Stepper::new().with(Exner::new(&grid(), RHO_SAND).unwrap());
        assert_eq!(st.step(&mut s, 1.0), Err(Error::NotInitialised));
        st.init(&s).unwrap();
        assert!(matches!(
            st.step(&mut s, -1.0),
            Err(Error::BadTimeStep { .. })
        ));
        st.run(&mut s, 10.0, 3).unwrap();
        assert_eq!((s.time, s.steps), (30.0, 3));
    }

    #[test]
    fn observers_see_every_nth_step() {
        use std::sync::Arc;
        use std::sync::atomic::{AtomicUsize, Ordering};
        let seen = Arc::new(AtomicUsize::new(0));
        let seen2 = Arc::clone(&seen);
        let mut s = State::flat(&grid(), 1.0).unwrap();
        let mut st = Stepper::new()
            .with(Exner::new(&grid(), RHO_SAND).unwrap())
            .with_observer(Every::new(
                2,
                move |_: &State, _: &StepInfo| -> Result<(), Error> {
                    seen2.fetch_add(1, Ordering::Relaxed);
                    Ok(())
                },
            ));
        st.init(&s).unwrap();
        st.run(&mut s, 1.0, 5).unwrap();
        assert_eq!(seen.load(Ordering::Relaxed), 2);
    }

    #[test]
    fn plug_in_ledgers_are_summed() {
        struct Add;
        impl Boundary for Add {
            fn name(&self) -> &'static str {
                "add"
            }
            fn after_step(&mut self, s: &mut State, _: f64) -> Result<Ledger, Error> {
                s.h[[0, 0]] += 0.5;
                Ok(Ledger::from_net(0.5 * s.grid().cell_area()))
            }
        }
        let mut s = State::flat(&grid(), 1.0).unwrap();
        let mut st = Stepper::new()
            .with(Exner::new(&grid(), RHO_SAND).unwrap())
            .with_boundary(Add);
        st.init(&s).unwrap();
        let v0 = s.sand_volume();
        let info = st.step(&mut s, 1.0).unwrap();
        assert_eq!(info.ledger.volume_in, 0.5);
        assert_eq!(s.sand_volume() - v0, info.ledger.net());
    }
}
