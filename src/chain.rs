//! The [`Chain`]: the one mechanism that runs components in order, with the same checks
//! wherever it runs — in a [`crate::Stepper`] once per step, or inside an
//! [`crate::integrator::Integrator`] at every Runge–Kutta stage.
//!
//! See [`Chain`] for what a chain guarantees.

use std::any::Any;

use crate::error::Error;
use crate::model::{Field, Ledger, Model, Role, StepInfo};
use crate::parallel;
use crate::state::{State, all_finite, all_finite_slice, volume_sums};

/// Where a chain runs, which decides the roles it accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Place {
    /// Inside an integrator: evaluated at every stage, on the stage surface at the stage time;
    /// only [`Role::Forcing`] and [`Role::Transport`] components.
    Transport,
    /// Once per step (a [`crate::Stepper`]'s chain): every role.
    Step,
}

impl Place {
    fn name(self) -> &'static str {
        match self {
            Place::Transport => "a transport chain",
            Place::Step => "a step chain",
        }
    }
}

struct Part {
    model: Box<dyn Model>,
    info: StepInfo,
}

/// An ordered list of components, run with the same checks wherever the chain runs.
///
/// What a chain guarantees, after **every** component (and every boundary plug-in of a
/// stepper, which is checked the same way):
///
/// - **order**: a component does not read a field that only a later component writes
///   ([`Error::ChainOrder`]); a component may read what it writes itself (a flux cap reads and
///   writes [`Field::Flux`]). The surface and the ground are the state itself and exempt.
/// - **roles**: inside a transport chain only [`Role::Forcing`] and [`Role::Transport`]
///   components may sit ([`Error::ChainRole`]); a step chain takes every role.
/// - **finite fields**: every field of the state is finite, whatever the component declared it
///   writes ([`Error::NonFiniteInStep`] names the component and the field).
/// - **sand stays above the ground**: `h ≥ ground` everywhere ([`Error::BelowGroundInStep`]).
/// - **the ledger**: the component's ledger entries are finite and ≥ 0, zero unless its role
///   is [`Role::Source`] ([`Error::BadLedger`]), and the sand volume changed by what the
///   ledger says ([`Error::Unbalanced`]), to `1e-10` of the scale `Σ(|h| + |ground|) · area`
///   plus the ledger's own entries. A component that changes `h` without saying so is caught
///   here, whatever role it claims.
///
/// The checks cost one pass over the fields per component, with no allocation.
///
/// Parts are found by name ([`Chain::position`], [`Chain::insert_after`], [`Chain::replace`])
/// or by type ([`Chain::get_mut`]), also inside nested chains (an integrator's transport
/// chain). Changing a chain makes it uninitialised until the next `init` of its stepper or
/// integrator ([`Error::NotInitialised`] otherwise).
pub struct Chain {
    place: Place,
    parts: Vec<Part>,
    initialised: bool,
}

impl std::fmt::Debug for Chain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Chain")
            .field("place", &self.place)
            .field("parts", &self.names().collect::<Vec<_>>())
            .finish()
    }
}

impl Chain {
    /// An empty chain for `place`.
    pub fn new(place: Place) -> Self {
        Chain {
            place,
            parts: Vec::new(),
            initialised: false,
        }
    }

    /// Where the chain runs.
    pub fn place(&self) -> Place {
        self.place
    }

    /// Number of parts (not counting nested ones).
    pub fn len(&self) -> usize {
        self.parts.len()
    }

    /// Whether the chain has no parts.
    pub fn is_empty(&self) -> bool {
        self.parts.is_empty()
    }

    /// Appends a component.
    pub fn push(&mut self, model: Box<dyn Model>) {
        self.parts.push(Part {
            model,
            info: StepInfo::default(),
        });
        self.initialised = false;
    }

    /// The parts' names, in order (not nested ones).
    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.parts.iter().map(|p| p.model.name())
    }

    /// The components, in order.
    pub fn models(&self) -> impl Iterator<Item = &dyn Model> {
        self.parts.iter().map(|p| p.model.as_ref())
    }

    /// Each part's report of the last run, by name, in order (for a transport chain, summed
    /// over the stages of the last step: iterations add, residual and slope take the largest).
    pub fn reports(&self) -> impl Iterator<Item = (&'static str, &StepInfo)> {
        self.parts.iter().map(|p| (p.model.name(), &p.info))
    }

    /// The report of the part called `name` in the last run, here or in a nested chain.
    pub fn report(&self, name: &str) -> Option<&StepInfo> {
        self.parts.iter().find_map(|p| {
            if p.model.name() == name {
                Some(&p.info)
            } else {
                p.model.parts().and_then(|c| c.report(name))
            }
        })
    }

    /// The index of the part called `name` in this chain (not nested ones).
    pub fn position(&self, name: &str) -> Option<usize> {
        self.parts.iter().position(|p| p.model.name() == name)
    }

    /// The chain (this one or a nested one) that holds a part called `name`, and its index.
    fn holder_mut(&mut self, name: &str) -> Option<(&mut Chain, usize)> {
        if let Some(k) = self.position(name) {
            return Some((self, k));
        }
        self.parts
            .iter_mut()
            .find_map(|p| p.model.parts_mut().and_then(|c| c.holder_mut(name)))
    }

    /// Inserts `model` right after the part called `name` (searched here, then in nested
    /// chains), in the chain that holds that part.
    ///
    /// # Errors
    /// [`Error::NoSuchPart`] if no part is called `name`.
    pub fn insert_after(&mut self, name: &str, model: Box<dyn Model>) -> Result<(), Error> {
        self.insert_at(name, 1, model)
    }

    /// Inserts `model` right before the part called `name` (as [`Chain::insert_after`]).
    ///
    /// # Errors
    /// [`Error::NoSuchPart`] if no part is called `name`.
    pub fn insert_before(&mut self, name: &str, model: Box<dyn Model>) -> Result<(), Error> {
        self.insert_at(name, 0, model)
    }

    fn insert_at(&mut self, name: &str, offset: usize, model: Box<dyn Model>) -> Result<(), Error> {
        self.initialised = false;
        let (chain, k) = self.holder_mut(name).ok_or_else(|| no_such(name))?;
        chain.parts.insert(
            k + offset,
            Part {
                model,
                info: StepInfo::default(),
            },
        );
        chain.initialised = false;
        Ok(())
    }

    /// Replaces the part called `name` (here or nested) by `model` and returns the old one.
    ///
    /// # Errors
    /// [`Error::NoSuchPart`] if no part is called `name`.
    pub fn replace(&mut self, name: &str, model: Box<dyn Model>) -> Result<Box<dyn Model>, Error> {
        self.initialised = false;
        let (chain, k) = self.holder_mut(name).ok_or_else(|| no_such(name))?;
        chain.initialised = false;
        chain.parts[k].info = StepInfo::default();
        Ok(std::mem::replace(&mut chain.parts[k].model, model))
    }

    /// Removes the part called `name` (here or nested) and returns it.
    ///
    /// # Errors
    /// [`Error::NoSuchPart`] if no part is called `name`.
    pub fn remove(&mut self, name: &str) -> Result<Box<dyn Model>, Error> {
        self.initialised = false;
        let (chain, k) = self.holder_mut(name).ok_or_else(|| no_such(name))?;
        chain.initialised = false;
        Ok(chain.parts.remove(k).model)
    }

    /// The first component of type `T` (here, then in nested chains), to read its parameters.
    pub fn get<T: Model>(&self) -> Option<&T> {
        self.parts.iter().find_map(|p| {
            let any: &dyn Any = p.model.as_ref();
            any.downcast_ref::<T>()
                .or_else(|| p.model.parts().and_then(|c| c.get::<T>()))
        })
    }

    /// The first component of type `T` (here, then in nested chains), to change it between
    /// steps (e.g. `chain.get_mut::<WengFourier>()`). A change of a part's parameters needs no
    /// new `init`; a part added, removed or replaced does.
    pub fn get_mut<T: Model>(&mut self) -> Option<&mut T> {
        for p in &mut self.parts {
            let found = {
                let any: &mut dyn Any = p.model.as_mut();
                any.is::<T>()
            };
            if found {
                let any: &mut dyn Any = p.model.as_mut();
                return any.downcast_mut::<T>();
            }
            if let Some(t) = p.model.parts_mut().and_then(|c| c.get_mut::<T>()) {
                return Some(t);
            }
        }
        None
    }

    /// The component called `name` (here, then in nested chains).
    pub fn by_name_mut(&mut self, name: &str) -> Option<&mut dyn Model> {
        let (chain, k) = self.holder_mut(name)?;
        Some(chain.parts[k].model.as_mut())
    }

    /// Whether the chain (and every nested chain) was initialised since its last change.
    pub fn is_initialised(&self) -> bool {
        self.initialised
            && self
                .parts
                .iter()
                .all(|p| p.model.parts().is_none_or(Chain::is_initialised))
    }

    /// Validates the chain once, before the first run: every component's own `init`, the
    /// roles for this chain's place, and the order of reads and writes.
    ///
    /// # Errors
    /// [`Error::ChainRole`], [`Error::ChainOrder`] or whatever a component's `init` reports.
    pub fn init(&mut self, state: &State) -> Result<(), Error> {
        self.initialised = false;
        for part in &mut self.parts {
            let role = part.model.role();
            if self.place == Place::Transport && !matches!(role, Role::Forcing | Role::Transport) {
                return Err(Error::ChainRole {
                    component: part.model.name(),
                    role: role.name(),
                    place: self.place.name(),
                });
            }
            part.model.init(state)?;
        }
        for (k, part) in self.parts.iter().enumerate() {
            for &field in part.model.reads() {
                if matches!(field, Field::Surface | Field::Ground)
                    || self.parts[..=k]
                        .iter()
                        .any(|p| p.model.writes().contains(&field))
                {
                    continue;
                }
                if let Some(writer) = self.parts[k + 1..]
                    .iter()
                    .find(|p| p.model.writes().contains(&field))
                {
                    return Err(Error::ChainOrder {
                        component: part.model.name(),
                        field: field.name(),
                        writer: writer.model.name(),
                    });
                }
            }
        }
        self.initialised = true;
        Ok(())
    }

    /// The fields the chain reads before any of its parts writes them (its inputs).
    pub(crate) fn inputs(&self) -> Vec<Field> {
        let mut out: Vec<Field> = Vec::new();
        for (k, part) in self.parts.iter().enumerate() {
            for &f in part.model.reads() {
                let written = self.parts[..k]
                    .iter()
                    .any(|p| p.model.writes().contains(&f));
                if !written && !out.contains(&f) {
                    out.push(f);
                }
            }
        }
        out
    }

    /// Every field a part writes.
    pub(crate) fn outputs(&self) -> Vec<Field> {
        let mut out: Vec<Field> = Vec::new();
        for part in &self.parts {
            for &f in part.model.writes() {
                if !out.contains(&f) {
                    out.push(f);
                }
            }
        }
        out
    }

    /// Clears the reports before the first of several runs that [`Chain::run`] sums.
    pub(crate) fn clear_reports(&mut self) {
        for p in &mut self.parts {
            p.info = StepInfo::default();
        }
    }

    /// Runs every part on `state` for a step of `dt` seconds, with the checks of [`Chain`]
    /// after each; returns the sum of their reports and adds each part's report to its own
    /// ([`Chain::reports`]).
    ///
    /// # Errors
    /// [`Error::NotInitialised`], or the first error of a part or of a check, naming the part.
    pub fn run(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
        let volume = Audit::of(state).volume;
        self.run_from(state, dt, volume).map(|(info, _)| info)
    }

    /// As [`Chain::run`], given the sand volume before the run; returns the volume after it.
    pub(crate) fn run_from(
        &mut self,
        state: &mut State,
        dt: f64,
        volume: f64,
    ) -> Result<(StepInfo, f64), Error> {
        if !self.initialised {
            return Err(Error::NotInitialised);
        }
        let mut total = StepInfo::default();
        let mut volume = volume;
        for part in &mut self.parts {
            let info = part.model.step(state, dt)?;
            volume = audit(
                state,
                part.model.name(),
                part.model.role(),
                &info.ledger,
                volume,
            )?;
            part.info.absorb(&info);
            total.absorb(&info);
        }
        Ok((total, volume))
    }

    /// Brings every part up to `state.time` without stepping ([`Model::sync`]): runs the
    /// [`Role::Forcing`] parts (checked as in a run) and passes the call on to the others.
    ///
    /// # Errors
    /// The first error of a part or of a check.
    pub fn sync(&mut self, state: &mut State) -> Result<(), Error> {
        let mut volume = None;
        for part in &mut self.parts {
            if part.model.role() == Role::Forcing {
                let before = *volume.get_or_insert_with(|| Audit::of(state).volume);
                let info = part.model.step(state, 0.0)?;
                volume = Some(audit(
                    state,
                    part.model.name(),
                    Role::Forcing,
                    &info.ledger,
                    before,
                )?);
            } else {
                part.model.sync(state)?;
            }
        }
        Ok(())
    }

    /// The smallest stable-step hint of the parts (s), if any has one.
    pub fn stable_dt(&self, state: &State) -> Option<f64> {
        self.parts
            .iter()
            .filter_map(|p| p.model.stable_dt(state))
            .reduce(f64::min)
    }
}

fn no_such(name: &str) -> Error {
    Error::NoSuchPart {
        name: name.to_string(),
    }
}

/// Cells per block of an [`Audit`]'s pass. The blocks depend on the grid alone, and their sums
/// are combined in a fixed tree ([`parallel::reduce`]), so the volume is the same number for
/// any number of threads.
const AUDIT_BLOCK: usize = 1 << 14;

/// One pass over `h` and `ground`: the sand volume, the scale of its round-off, and the first
/// cell below the ground; with [`Audit::checked`], over every `f64` field of the state too.
pub(crate) struct Audit {
    /// Sand volume, m³.
    pub volume: f64,
    /// `Σ(|h| + |ground|) · area`, m³.
    pub scale: f64,
    /// The first cell with `h < ground`, with its values.
    pub below: Option<(usize, usize, f64, f64)>,
}

/// What one block of an audit's pass found.
#[derive(Clone, Copy)]
struct Tally {
    /// `Σ(h − ground)` and `Σ(|h| + |ground|)` over the block's cells.
    sum: f64,
    abs: f64,
    /// Some cell has `h < ground`.
    below: bool,
    /// Every value of the fields examined is finite.
    finite: bool,
}

impl Tally {
    fn join(a: Tally, b: Tally) -> Tally {
        Tally {
            sum: a.sum + b.sum,
            abs: a.abs + b.abs,
            below: a.below | b.below,
            finite: a.finite & b.finite,
        }
    }

    /// The sums of `h` and `g` (one block) ([`volume_sums`]).
    fn of(h: &[f64], g: &[f64]) -> Tally {
        let (sum, abs, below) = volume_sums(h, g);
        Tally {
            sum,
            abs,
            below,
            finite: true,
        }
    }
}

impl Audit {
    /// The volume, its scale and the first cell below the ground.
    pub(crate) fn of(state: &State) -> Audit {
        Self::pass(state, false).0
    }

    /// [`Audit::of`], and whether every `f64` field of the state is finite, in the same pass
    /// (each block of cells read once, for all the fields).
    pub(crate) fn checked(state: &State) -> (Audit, bool) {
        Self::pass(state, true)
    }

    fn pass(state: &State, fields: bool) -> (Audit, bool) {
        let area = state.grid().cell_area();
        // The arrays the pass reads: `h` and `ground` (the first two), and with `fields` all.
        let all = state.f64_fields().map(|(_, a)| a.as_slice());
        let read = if fields { &all[..] } else { &all[..2] };
        let tally = if read.iter().all(Option::is_some) {
            // In blocks of values (in parallel with threads): the fields are in standard layout
            // (`State::check_shapes`), so block `b` is the range `b · AUDIT_BLOCK ..` of each
            // slice, clipped to its length (the face fields are a row or column longer).
            let slices = all.map(Option::unwrap_or_default);
            let slices = &slices[..read.len()];
            let longest = slices.iter().map(|s| s.len()).max().unwrap_or(0);
            fn of(s: &[f64], b: usize) -> &[f64] {
                &s[(b * AUDIT_BLOCK).min(s.len())..((b + 1) * AUDIT_BLOCK).min(s.len())]
            }
            // `h` and `ground` need no pass of their own: the block's `Σ(|h| + |ground|)` is
            // finite only if each of its values is (NaN and ∞ propagate through the sum; an
            // overflow of finite values only sends the check to its search, which finds none).
            let block = |b: usize| {
                let mut t = Tally::of(of(slices[0], b), of(slices[1], b));
                t.finite = !fields
                    || (t.abs.is_finite()
                        && slices[2..].iter().all(|&s| all_finite_slice(of(s, b))));
                t
            };
            parallel::reduce(
                0..longest.div_ceil(AUDIT_BLOCK).max(1),
                &block,
                &Tally::join,
            )
        } else {
            // An array a component left in another layout: element by element.
            let (mut sum, mut abs, mut below) = (0.0, 0.0, false);
            for (&h, &g) in state.h.iter().zip(state.ground.iter()) {
                sum += h - g;
                abs += h.abs() + g.abs();
                below |= h < g;
            }
            let finite = !fields || state.f64_fields().iter().all(|(_, a)| all_finite(a));
            Tally {
                sum,
                abs,
                below,
                finite,
            }
        };
        let below = if tally.below {
            state.first_below_ground()
        } else {
            None
        };
        let audit = Audit {
            volume: tally.sum * area,
            scale: tally.abs * area,
            below,
        };
        (audit, tally.finite)
    }
}

/// The checks after one component or plug-in `name` of role `role` reported `ledger` on
/// `state`, whose sand volume before it ran was `before`. Returns the new volume.
pub(crate) fn audit(
    state: &State,
    name: &'static str,
    role: Role,
    ledger: &Ledger,
    before: f64,
) -> Result<f64, Error> {
    check_ledger(name, role, ledger)?;
    let Ledger {
        volume_in,
        volume_out,
    } = *ledger;
    let (a, finite) = Audit::checked(state);
    check_all_finite(state, name, finite)?;
    if let Some((j, i, h, ground)) = a.below {
        return Err(Error::BelowGroundInStep {
            component: name,
            j,
            i,
            h,
            ground,
        });
    }
    let change = a.volume - before;
    let tolerance = 1e-10 * (a.scale + volume_in + volume_out);
    let balanced = (change - ledger.net()).abs() <= tolerance;
    if !balanced {
        return Err(Error::Unbalanced {
            component: name,
            change,
            ledger: ledger.net(),
        });
    }
    Ok(a.volume)
}

/// The ledger's entries are finite and ≥ 0, and zero unless `role` has a ledger.
fn check_ledger(name: &'static str, role: Role, ledger: &Ledger) -> Result<(), Error> {
    let Ledger {
        volume_in,
        volume_out,
    } = *ledger;
    let valid =
        volume_in.is_finite() && volume_out.is_finite() && volume_in >= 0.0 && volume_out >= 0.0;
    if !valid || (!role.has_ledger() && (volume_in != 0.0 || volume_out != 0.0)) {
        return Err(Error::BadLedger {
            component: name,
            role: role.name(),
            volume_in,
            volume_out,
        });
    }
    Ok(())
}

/// Every `f64` field, the inlet flux and the time of `state` are finite, and the wind valid;
/// else the first offending value as [`Error::NonFiniteInStep`] or [`Error::BadWind`] naming
/// `name`. The fields are searched only unless `fields_finite` (a pass found them finite).
pub(crate) fn check_all_finite(
    state: &State,
    name: &'static str,
    fields_finite: bool,
) -> Result<(), Error> {
    let first = if fields_finite {
        state.first_non_finite_forcing()
    } else {
        state.first_non_finite()
    };
    if let Some((field, j, i, value)) = first {
        return Err(Error::NonFiniteInStep {
            component: name,
            field,
            j,
            i,
            value,
        });
    }
    if !state.time.is_finite() {
        return Err(Error::NonFiniteInStep {
            component: name,
            field: "time",
            j: 0,
            i: 0,
            value: state.time,
        });
    }
    let w = state.wind;
    if w.validate().is_err() {
        return Err(Error::BadWind {
            component: name,
            u_star: w.u_star,
            direction: w.direction,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::{BoundaryKind, Grid};
    use ndarray::{Array2, ShapeBuilder};

    /// A state over three blocks of the audit's pass (the last one short), with sand of
    /// varying depth on a varying ground.
    fn state() -> State {
        let grid = Grid::new(
            211,
            200,
            1.5,
            0.5,
            BoundaryKind::Periodic,
            BoundaryKind::Open,
        )
        .expect("valid grid");
        assert!(grid.cells() > 2 * AUDIT_BLOCK && grid.cells() < 3 * AUDIT_BLOCK);
        let mut s = State::flat(&grid, 0.0).expect("valid");
        for ((j, i), g) in s.ground.indexed_iter_mut() {
            *g = 0.3 * ((j as f64) * 0.01).sin() - 0.1 * ((i as f64) * 0.02).cos();
        }
        s.h = &s.ground + &s.ground.mapv(|g| 2.0 + g * g);
        s
    }

    /// The blocked pass gives the volume and its scale of a direct sum, the first cell below
    /// the ground wherever it lies, and finds a non-finite value in any field and any block,
    /// with the field and cell then named as before; also for a field left in column-major
    /// layout by a component (the element-by-element path).
    #[test]
    fn the_audit_pass_finds_what_a_direct_scan_finds() {
        let s = state();
        let area = s.grid().cell_area();
        let direct: f64 = s.h.iter().zip(s.ground.iter()).map(|(h, g)| h - g).sum();
        let scale: f64 =
            s.h.iter()
                .zip(s.ground.iter())
                .map(|(h, g)| h.abs() + g.abs())
                .sum();
        let (a, finite) = Audit::checked(&s);
        assert!(finite && a.below.is_none());
        assert!((a.volume - direct * area).abs() <= 1e-13 * scale * area);
        assert!((a.scale - scale * area).abs() <= 1e-13 * scale * area);
        assert_eq!(Audit::of(&s).volume.to_bits(), a.volume.to_bits());
        // Below the ground in the last block, then also in the first: the first is reported.
        let (ny, nx) = s.h.dim();
        let mut b = s.clone();
        b.h[[ny - 1, nx - 3]] = b.ground[[ny - 1, nx - 3]] - 1e-9;
        assert_eq!(
            Audit::of(&b).below.map(|x| (x.0, x.1)),
            Some((ny - 1, nx - 3))
        );
        b.h[[2, 5]] = b.ground[[2, 5]] - 1e-9;
        assert_eq!(Audit::of(&b).below.map(|x| (x.0, x.1)), Some((2, 5)));
        // A non-finite value in each field, in the last block.
        for field in 0..10 {
            for value in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut b = s.clone();
                let (name, a) = &mut b.f64_fields_mut()[field];
                let name = *name;
                let (rows, cols) = a.dim();
                a[[rows - 1, cols - 1]] = value;
                let (_, finite) = Audit::checked(&b);
                assert!(!finite, "{name}");
                assert!(Audit::of(&b).below.is_none() || field < 2);
                match check_all_finite(&b, "test", finite) {
                    Err(Error::NonFiniteInStep { field: f, j, i, .. }) => {
                        assert_eq!((f, j, i), (name, rows - 1, cols - 1));
                    }
                    other => panic!("{name}: {other:?}"),
                }
            }
        }
        // Finite heights whose sum overflows: the pass cannot vouch for them, and the search
        // that follows finds every value finite.
        let mut big = s.clone();
        big.h.fill(1e308);
        big.ground.fill(1e308);
        let (_, finite) = Audit::checked(&big);
        assert!(!finite);
        assert!(check_all_finite(&big, "test", finite).is_ok());
        // A field in column-major layout: the element-by-element path, the same findings.
        let mut c = s.clone();
        let (rows, cols) = c.tau_x.dim();
        let mut t = Array2::zeros((rows, cols).f());
        t.assign(&c.tau_x);
        c.tau_x = t;
        assert!(c.tau_x.as_slice().is_none());
        // The volume alone reads `h` and `ground`, whose layout is unchanged: the blocked pass.
        assert_eq!(
            Audit::of(&c).volume.to_bits(),
            Audit::of(&s).volume.to_bits()
        );
        let (a, finite) = Audit::checked(&c);
        assert!(finite);
        assert!((a.volume - direct * area).abs() <= 1e-13 * scale * area);
        c.tau_x[[rows - 1, 0]] = f64::NAN;
        assert!(!Audit::checked(&c).1);
    }
}
