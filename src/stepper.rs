//! The [`Stepper`]: an ordered chain of [`Model`]s with boundary plug-ins and observers, that
//! callers assemble themselves.

use crate::boundary::Boundary;
use crate::error::Error;
use crate::model::{Field, Model, StepInfo};
use crate::surface::State;

/// Something that watches the run after every step: output, progress, diagnostics.
///
/// A closure `FnMut(&State, &StepInfo) -> Result<(), Error>` is an observer.
pub trait Observer {
    /// Called after every completed step with the state and the step's report.
    ///
    /// # Errors
    /// The observer's own failure (e.g. a file could not be written); the run stops.
    fn observe(&mut self, _state: &State, _info: &StepInfo) -> Result<(), Error> {
        Ok(())
    }
}

impl<F> Observer for F
where
    F: FnMut(&State, &StepInfo) -> Result<(), Error>,
{
    fn observe(&mut self, state: &State, info: &StepInfo) -> Result<(), Error> {
        self(state, info)
    }
}

/// Calls an observer only every `n` steps (by `state.steps`).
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
    fn observe(&mut self, state: &State, info: &StepInfo) -> Result<(), Error> {
        if state.steps % self.n == 0 {
            self.inner.observe(state, info)
        } else {
            Ok(())
        }
    }
}

/// An ordered chain of components, run once per step, with boundary plug-ins around it and
/// observers after it.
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
/// One step of `dt` seconds runs: every boundary's [`Boundary::before_step`], every component's
/// [`Model::step`] in order, every boundary's [`Boundary::after_step`], then advances
/// `state.time` and `state.steps` and calls the observers. The returned [`StepInfo`] sums the
/// ledgers of all of them; [`Stepper::last_infos`] gives each component's own report.
///
/// If a component fails, the step stops there with its error; the state then holds what the
/// components before it wrote (the surface is only changed by components that succeeded) and
/// the time is not advanced. After each component the fields it declares in
/// [`Model::writes`] are checked for non-finite values ([`Error::NonFiniteInStep`] names the
/// component), so a NaN a component produces stops the step before a later component (such as
/// the surface update) applies it.
#[derive(Default)]
pub struct Stepper {
    models: Vec<Box<dyn Model>>,
    boundaries: Vec<Box<dyn Boundary>>,
    observers: Vec<Box<dyn Observer>>,
    infos: Vec<StepInfo>,
    initialised: bool,
}

impl Stepper {
    /// An empty chain.
    pub fn new() -> Self {
        Stepper::default()
    }

    /// Appends a component to the chain (consuming builder).
    pub fn with(mut self, model: impl Model + 'static) -> Self {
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
        self.models.push(model);
        self.infos.push(StepInfo::default());
        self.initialised = false;
    }

    /// The components, in chain order.
    pub fn models(&self) -> impl Iterator<Item = &dyn Model> {
        self.models.iter().map(|m| m.as_ref())
    }

    /// Validates the chain and the state once, before the first step: the state's fields
    /// ([`State::validate`]), the chain order (a component must not read a field that a later
    /// component of the chain writes, unless an earlier one writes it too — e.g. saltation
    /// before shear is an error), and every component's and plug-in's own `init`.
    ///
    /// # Errors
    /// [`Error::ChainOrder`] or whatever a component's `init` reports.
    pub fn init(&mut self, state: &State) -> Result<(), Error> {
        state.validate()?;
        for (k, model) in self.models.iter().enumerate() {
            for &field in model.reads() {
                let earlier = self.models[..k].iter().any(|m| m.writes().contains(&field));
                if earlier {
                    continue;
                }
                if let Some(writer) = self.models[k..]
                    .iter()
                    .find(|m| m.writes().contains(&field))
                {
                    if !matches!(field, Field::Surface | Field::Ground) {
                        return Err(Error::ChainOrder {
                            component: model.name(),
                            field: field.name(),
                            writer: writer.name(),
                        });
                    }
                }
            }
        }
        for model in &mut self.models {
            model.init(state)?;
        }
        for boundary in &mut self.boundaries {
            boundary.init(state)?;
        }
        self.initialised = true;
        Ok(())
    }

    /// Advances `state` by one step of `dt` seconds.
    ///
    /// # Errors
    /// [`Error::NotInitialised`] before [`Stepper::init`], [`Error::BadTimeStep`] for a `dt`
    /// that is not finite and positive, or the first error of a plug-in or component.
    pub fn step(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
        if !self.initialised {
            return Err(Error::NotInitialised);
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::BadTimeStep { dt });
        }
        let mut total = StepInfo::default();
        for boundary in &mut self.boundaries {
            total.ledger += boundary.before_step(state, dt)?;
        }
        for (model, info) in self.models.iter_mut().zip(self.infos.iter_mut()) {
            *info = model.step(state, dt)?;
            crate::model::check_written(model.as_ref(), state)?;
            total.absorb(info);
        }
        for boundary in &mut self.boundaries {
            total.ledger += boundary.after_step(state, dt)?;
        }
        state.time += dt;
        state.steps += 1;
        for observer in &mut self.observers {
            observer.observe(state, &total)?;
        }
        Ok(total)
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
    /// [`Stepper::stable_dt`] (shortened to land exactly on `t_end`). Returns the summed report.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `t_end` is not finite or no component of the chain gives a
    /// step estimate, or as [`Stepper::step`].
    pub fn run_until(&mut self, state: &mut State, t_end: f64) -> Result<StepInfo, Error> {
        if !t_end.is_finite() {
            return Err(Error::param("t_end", t_end, "finite"));
        }
        let mut total = StepInfo::default();
        while state.time < t_end {
            let Some(dt) = self.stable_dt(state) else {
                return Err(Error::param(
                    "stable_dt",
                    f64::NAN,
                    "given by a component of the chain (add an integrator with an estimate)",
                ));
            };
            let remaining = t_end - state.time;
            // Avoid a sliver of a last step: stretch the step to the end within 1 %.
            let dt = if remaining <= dt * 1.01 {
                remaining
            } else {
                dt
            };
            total.absorb(&self.step(state, dt)?);
        }
        Ok(total)
    }

    /// Each component's report from the last step, in chain order.
    pub fn last_infos(&self) -> &[StepInfo] {
        &self.infos
    }

    /// The smallest stable-step hint of the chain's components (s), if any has one.
    pub fn stable_dt(&self, state: &State) -> Option<f64> {
        self.models
            .iter()
            .filter_map(|m| m.stable_dt(state))
            .reduce(f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Ledger;
    use crate::surface::{BoundaryKind, Exner, Grid, RHO_SAND};

    /// A stand-in that declares it reads or writes the flux, to test the chain check.
    struct Declares {
        reads: &'static [Field],
        writes: &'static [Field],
    }
    impl Model for Declares {
        fn name(&self) -> &'static str {
            "declares"
        }
        fn reads(&self) -> &'static [Field] {
            self.reads
        }
        fn writes(&self) -> &'static [Field] {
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
                field: "q",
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
        use std::cell::Cell;
        use std::rc::Rc;
        let seen = Rc::new(Cell::new(0));
        let seen2 = Rc::clone(&seen);
        let mut s = State::flat(&grid(), 1.0).unwrap();
        let mut st = Stepper::new()
            .with(Exner::new(&grid(), RHO_SAND).unwrap())
            .with_observer(Every::new(
                2,
                move |_: &State, _: &StepInfo| -> Result<(), Error> {
                    seen2.set(seen2.get() + 1);
                    Ok(())
                },
            ));
        st.init(&s).unwrap();
        st.run(&mut s, 1.0, 5).unwrap();
        assert_eq!(seen.get(), 2);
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
