//! Time integration of the transport chain: explicit Runge–Kutta schemes in flux form
//! ([`Scheme`]), the step-size estimate from a flat bed's dispersion relation
//! ([`StepEstimate`], [`FlatBed`]), the adaptive step ([`SpectralControl`]) and the driver
//! ([`Integrator`]). Nothing here knows the physics: the chain and the dispersion relation
//! are given by the caller ([`crate::standard`] wires in the paper's). Analysis in
//! `docs/time_stepping.md`.
//!
//! The transport chain (separation bubble → shear → saltation) maps a surface `h` to face
//! fluxes `q(h)`; the surface update turns fluxes into `∂h/∂t = −div q / ρsand`. A Runge–Kutta
//! step evaluates the chain at a few stage surfaces and applies **one** flux-form update with
//! the weighted mean of the stage fluxes, so mass is conserved exactly whatever the scheme:
//!
//! ```text
//! RK4 (classical):      q0 = q(h),  h1 = h − dt div(q0/2) / ρ
//!                       q1 = q(h1), h2 = h − dt div(q1/2) / ρ
//!                       q2 = q(h2), h3 = h − dt div q2 / ρ
//!                       q3 = q(h3), h' = h − dt div(q0/6 + q1/3 + q2/3 + q3/6) / ρ
//!
//! SSP-RK3 (Shu–Osher):  q0 = q(h),  h1 = h − dt div q0 / ρ
//!                       q1 = q(h1), h2 = h − dt div((q0 + q1)/4) / ρ
//!                       q2 = q(h2), h' = h − dt div(q0/6 + q1/6 + 2 q2/3) / ρ
//! ```
//!
//! The standard model uses SSP-RK3. RK4's steps are about twice as long for the same accuracy
//! criterion (about 1.5× fewer chain evaluations per simulated day), but on a dune at dx = 1 m
//! it is the less accurate of the two; at dx = 2 m and u* = 0.4 m/s it is the cheaper choice
//! (`docs/notes/2026-12-time-stepping-log.md` §8).
//!
//! The stage surfaces are limited like the final one (never below the ground). Avalanches are
//! an instantaneous relaxation and run after the step, outside the integrator.

mod control;
mod estimate;
mod scheme;

pub use control::{SpectralControl, StepControl};
pub(crate) use estimate::largest_passing;
pub use estimate::{FlatBed, MIGRATION_LAG_PER_DEPOSIT, StepEstimate, StepPolicy};
pub use scheme::Scheme;

use ndarray::Array2;

use crate::chain::{Chain, Place};
use crate::error::{Error, positive};
use crate::memory;
use crate::model::{Field, Model, StepInfo};
use crate::parallel;
use crate::state::{Grid, State, Wind, max_abs};
use crate::surface::Exner;

/// A Runge–Kutta integrator for a transport chain: the components that compute the face
/// fluxes from the surface (e.g. a wind forcing → bubble → shear → saltation), and the surface
/// update.
///
/// The chain is a [`Chain`] in [`Place::Transport`]: it takes [`crate::Role::Forcing`] and
/// [`crate::Role::Transport`] components and checks each after every stage as any chain does.
/// Stage `s` is evaluated at the time `t + c_s dt` ([`Scheme::stage_times`]), on a scratch copy
/// of the state made once in [`Integrator::new`] (stage 0 on the state itself); the state
/// then holds the chain evaluated at the start of the step (its `tau`, `h_sep`, `bubble`,
/// `rho`, `u`, `wind` are those of stage 0) and, in `qx`, `qy`, the weighted fluxes actually
/// applied.
///
/// # A hand-written loop
///
/// [`Integrator::advance`] is one Runge–Kutta step of the transport; a relaxation after it,
/// and the time, are the caller's. This loop gives the standard model's results bit for bit:
///
/// ```
/// use dunefield::standard::{self, StandardParams, standard_model};
/// use dunefield::surface::{BoundaryKind, Grid};
/// use dunefield::{Model, State};
///
/// let grid = Grid::profile(128, 1.0, BoundaryKind::Periodic)?;
/// let start = State::flat(&grid, 0.5)?.with_hill(40.0, 0.0, 2.0, 8.0)?;
/// let params = StandardParams::default();
///
/// // By hand: the standard integrator and avalanches, the loop written out.
/// let mut integrator = standard::integrator(&grid, &params)?;
/// let mut avalanches = standard::avalanches(&grid, &params)?;
/// let mut state = start.clone();
/// integrator.init(&state)?;
/// avalanches.init(&state)?;
/// for _ in 0..5 {
///     integrator.sync(&mut state)?; // the wind at this time, and the estimate for it
///     let dt = integrator.proposed_dt(&state).unwrap();
///     integrator.advance(&mut state, dt)?;
///     avalanches.step(&mut state, dt)?;
///     state.time += dt;
///     state.steps += 1;
/// }
///
/// // The same five steps by the stepper.
/// let mut model = standard_model(&grid, &params)?;
/// let mut reference = start.clone();
/// model.init(&reference)?;
/// for _ in 0..5 {
///     model.sync(&mut reference)?;
///     let dt = model.stable_dt(&reference).unwrap();
///     model.step(&mut reference, dt)?;
/// }
/// assert_eq!(state.h, reference.h);
/// assert_eq!(state.time, reference.time);
/// # Ok::<(), dunefield::Error>(())
/// ```
///
/// Calling the components one by one instead (bubble, shear, saltation, surface update) is
/// forward Euler ([`Scheme::ForwardEuler`]): it amplifies every travelling mode, and its
/// honest step estimate is seconds, not hours.
pub struct Integrator {
    grid: Grid,
    chain: Chain,
    exner: Exner,
    scheme: Scheme,
    estimate: Option<StepEstimate>,
    flat_bed: Option<(Box<dyn FlatBed>, StepPolicy)>,
    /// The wind the estimate was made for (with a flat bed).
    estimate_wind: Option<Wind>,
    control: Option<SpectralControl>,
    allow_unstable: bool,
    /// `c · tan θ · ρsand` of the deposit condition ([`StepPolicy::deposit_limit`]).
    deposit: Option<f64>,
    relaxation: Option<Box<dyn Model>>,
    reads: Vec<Field>,
    writes: Vec<Field>,
    /// Whether a stage component writes the ground or the inflow ([`Model::init`]).
    stages_write_inputs: bool,
    stage: State,
    stage_qx: Vec<Array2<f64>>,
    stage_qy: Vec<Array2<f64>>,
}

impl Integrator {
    /// An integrator of `scheme` for the flux `chain` (run in order on each stage surface; a
    /// part must write the face fluxes) followed by the surface update `exner`, on `grid`.
    ///
    /// # Errors
    /// [`Error::BadParameter`] if no part of the chain writes [`Field::Flux`];
    /// [`Error::OutOfMemory`] if the stage buffers cannot be allocated.
    pub fn new(
        grid: &Grid,
        chain: Vec<Box<dyn Model>>,
        exner: Exner,
        scheme: Scheme,
    ) -> Result<Self, Error> {
        if !chain.iter().any(|m| m.writes().contains(&Field::Flux)) {
            return Err(Error::param(
                "chain",
                chain.len() as f64,
                "a chain with a component that writes the face fluxes",
            ));
        }
        let mut parts = Chain::new(Place::Transport);
        for model in chain {
            parts.push(model);
        }
        let stage = State::flat(grid, 0.0)?;
        let n = scheme.stages();
        Ok(Integrator {
            grid: *grid,
            chain: parts,
            exner,
            scheme,
            estimate: None,
            flat_bed: None,
            estimate_wind: None,
            control: None,
            allow_unstable: false,
            deposit: None,
            relaxation: None,
            reads: Vec::new(),
            writes: Vec::new(),
            stages_write_inputs: true,
            stage_qx: (0..n)
                .map(|_| memory::array("stage fluxes", grid.x_faces_shape(), 0.0))
                .collect::<Result<_, _>>()?,
            stage_qy: (0..n)
                .map(|_| memory::array("stage fluxes", grid.y_faces_shape(), 0.0))
                .collect::<Result<_, _>>()?,
            stage,
        })
    }

    /// Bytes of the grid-sized buffers [`Integrator::new`] allocates on `grid` for `scheme`:
    /// the stage state and every stage's face fluxes (its components' own buffers not
    /// included).
    pub fn memory_bytes(grid: &Grid, scheme: Scheme) -> u128 {
        let faces = crate::state::faces(grid.nx(), grid.ny());
        let stages = memory::bytes_of::<f64>(faces).saturating_mul(scheme.stages() as u128);
        State::memory_bytes(grid).saturating_add(stages)
    }

    /// Sets a fixed step-size estimate that [`Model::stable_dt`] reports and that a fixed `dt`
    /// is checked against (it does not follow the wind; see [`Integrator::with_flat_bed`]).
    pub fn with_estimate(mut self, estimate: StepEstimate) -> Self {
        self.estimate = Some(estimate);
        self.flat_bed = None;
        self
    }

    /// Makes the step estimate follow the wind: at `init` and whenever `state.wind` has changed
    /// ([`Model::sync`]), the estimate is made anew ([`StepEstimate::new`], no allocation) from
    /// `flat_bed`'s dispersion relation for the state's wind and `policy`; while no sand moves
    /// ([`FlatBed::set_wind`] returns `false`) it is [`StepEstimate::at_rest`].
    ///
    /// # Errors
    /// [`Error::BadParameter`] for a bad `policy`.
    pub fn with_flat_bed(
        mut self,
        flat_bed: impl FlatBed + 'static,
        policy: StepPolicy,
    ) -> Result<Self, Error> {
        StepEstimate::at_rest(&policy)?;
        self.flat_bed = Some((Box::new(flat_bed), policy));
        self.estimate = None;
        self.estimate_wind = None;
        Ok(self)
    }

    /// Makes the step adaptive: after every step the integrator proposes the next one from the
    /// present surface ([`SpectralControl`]) in [`State::dt_next`], which
    /// [`Model::stable_dt`] reports. Without an estimate the steps are not held below a
    /// stability ceiling.
    pub fn with_control(mut self, control: SpectralControl) -> Self {
        self.control = Some(control);
        self
    }

    /// The adaptive control, if one was set.
    pub fn control(&self) -> Option<&SpectralControl> {
        self.control.as_ref()
    }

    /// Adds the deposit condition of [`StepPolicy::deposit_limit`] to the proposed step:
    /// `dt ≤ courant · tan_repose · ρsand · d² / max |q|` on each axis (`d` = dx or dy, ρsand
    /// that of the surface update, `q` the fluxes the last step applied, `state.qx` and
    /// `state.qy`).
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `courant` or `tan_repose` is not finite and positive.
    pub fn with_deposit_limit(mut self, courant: f64, tan_repose: f64) -> Result<Self, Error> {
        positive("deposit_limit", courant)?;
        positive("tan_repose", tan_repose)?;
        self.deposit = Some(courant * tan_repose * self.exner.rho_sand());
        Ok(self)
    }

    /// The longest step the deposit condition ([`Integrator::with_deposit_limit`]) allows for
    /// the fluxes in `state`, s: infinite without the condition, and on an axis without flux
    /// (e.g. before the first step).
    pub fn deposit_dt(&self, state: &State) -> f64 {
        let Some(k) = self.deposit else {
            return f64::INFINITY;
        };
        let along = |d: f64, q: &Array2<f64>| {
            let q_max = max_abs(q);
            if q_max > 0.0 {
                k * d * d / q_max
            } else {
                f64::INFINITY
            }
        };
        along(self.grid.dx(), &state.qx).min(along(self.grid.dy(), &state.qy))
    }

    /// The step this integrator proposes for `state`: without a control, the estimate's `dt`;
    /// with one, `state.dt_next` (before the first step, the estimate's `dt`) held below the
    /// estimate's `ceiling_dt`; in both cases at most the deposit condition's
    /// [`Integrator::deposit_dt`]. `None` without an estimate or a proposal. With a flat bed
    /// ([`Integrator::with_flat_bed`]) the estimate is that of the wind at the last
    /// [`Model::sync`] or `init`.
    pub fn proposed_dt(&self, state: &State) -> Option<f64> {
        // A proposal that is not a finite, positive step is no proposal.
        let next = state.dt_next.filter(|dt| dt.is_finite() && *dt > 0.0);
        let dt = match (&self.control, self.estimate, next) {
            (Some(_), Some(e), Some(next)) => Some(next.min(e.ceiling_dt)),
            (Some(_), None, next) => next,
            (_, Some(e), _) => Some(e.dt),
            (None, None, _) => None,
        };
        dt.map(|dt| dt.min(self.deposit_dt(state)))
    }

    /// Applies an instantaneous relaxation (e.g. [`crate::avalanche::Bouchaud`]) to every
    /// intermediate stage surface, so that the chain is never evaluated on a surface steeper
    /// than the angle of repose (the sand a stage deposits at a brink is carried down the slip
    /// face before the next stage sees it). The final surface is not relaxed here: keep the
    /// relaxation after the integrator in the stepper's chain.
    pub fn with_stage_relaxation(mut self, relaxation: Box<dyn Model>) -> Self {
        self.relaxation = Some(relaxation);
        self
    }

    /// Allows steps longer than the stable estimate (for tests and experiments).
    pub fn allow_unstable(mut self, allow: bool) -> Self {
        self.allow_unstable = allow;
        self
    }

    /// The scheme.
    pub fn scheme(&self) -> Scheme {
        self.scheme
    }

    /// The step-size estimate in use, if there is one (with a flat bed: for the wind at the
    /// last `init` or [`Model::sync`]).
    pub fn estimate(&self) -> Option<&StepEstimate> {
        self.estimate.as_ref()
    }

    /// The transport chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The transport chain, to reach or change its parts between steps ([`Chain::get_mut`],
    /// [`Chain::insert_after`]); a change of its parts needs a new `init`.
    pub fn chain_mut(&mut self) -> &mut Chain {
        &mut self.chain
    }

    /// The surface update, to change its parameters between steps.
    pub fn exner_mut(&mut self) -> &mut Exner {
        &mut self.exner
    }

    /// The relaxation of the stage surfaces, if one was set.
    pub fn stage_relaxation_mut(&mut self) -> Option<&mut (dyn Model + 'static)> {
        self.relaxation.as_deref_mut()
    }

    /// Makes the estimate for `wind` if it has changed since the last one (with a flat bed),
    /// else keeps it.
    fn follow_wind(&mut self, wind: Wind) -> Result<(), Error> {
        let Some((flat_bed, policy)) = &mut self.flat_bed else {
            return Ok(());
        };
        if self.estimate_wind == Some(wind) && self.estimate.is_some() {
            return Ok(());
        }
        let estimate = if flat_bed.set_wind(&wind)? {
            StepEstimate::along(
                flat_bed.as_ref(),
                &self.grid,
                wind.direction,
                self.scheme,
                policy,
            )?
        } else {
            StepEstimate::at_rest(policy)?
        };
        self.estimate = Some(estimate);
        self.estimate_wind = Some(wind);
        Ok(())
    }

    /// Advances `state` by one step of `dt` seconds: the transport chain at every stage (at the
    /// stage's time), the stage surfaces relaxed, and one flux-form update of the surface with
    /// the weighted stage fluxes. `state.time` is left as it was (the caller advances it).
    ///
    /// # Errors
    /// [`Error::NotInitialised`] before `init`; [`Error::BadTimeStep`];
    /// [`Error::UnstableTimeStep`] if `dt` exceeds the stable estimate and
    /// [`Integrator::allow_unstable`] was not set; or the first error of a component or of a
    /// chain's checks (the surface `h` of `state` is then unchanged).
    pub fn advance(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::BadTimeStep { dt });
        }
        if let Some(e) = &self.estimate {
            let limit = e.stable_dt;
            if dt > limit * (1.0 + 1e-9) && !self.allow_unstable {
                return Err(Error::UnstableTimeStep { dt, limit });
            }
        }
        self.grid.ensure_same(state.grid())?;
        state.check_shapes()?;
        let mut info = StepInfo::default();
        let stages = self.scheme.stages();
        let times = self.scheme.stage_times();
        self.chain.clear_reports();
        for (s, w) in self.scheme.weights().iter().enumerate() {
            // Evaluate the chain on stage surface s (stage 0 is the state itself).
            let target = if s == 0 { &mut *state } else { &mut self.stage };
            let i = self.chain.run(target, dt)?;
            info.iterations += i.iterations;
            info.residual = info.residual.max(i.residual);
            if s == 0 {
                self.stage_qx[s].assign(&target.qx);
                self.stage_qy[s].assign(&target.qy);
            } else {
                // On the scratch state, keep the stage fluxes by swapping buffers instead of
                // copying: its fluxes are overwritten by `combine` before anything reads them.
                std::mem::swap(&mut self.stage_qx[s], &mut target.qx);
                std::mem::swap(&mut self.stage_qy[s], &mut target.qy);
            }
            if s + 1 < stages {
                // Next stage surface: h − dt div(Σ w q) / ρ, on the scratch state (the ground
                // and inflow are copied once per step unless a stage component writes them;
                // the wind, a scalar, every stage).
                self.stage.h.assign(&state.h);
                if s == 0 || self.stages_write_inputs {
                    self.stage.ground.assign(&state.ground);
                    self.stage.inflow.assign(&state.inflow);
                    self.stage.inflow_y.assign(&state.inflow_y);
                }
                self.stage.wind = state.wind;
                self.stage.time = state.time + times[s + 1] * dt;
                combine(&mut self.stage.qx, &self.stage_qx[..=s], w);
                combine(&mut self.stage.qy, &self.stage_qy[..=s], w);
                self.exner.update(&mut self.stage, dt)?;
                if let Some(relax) = &mut self.relaxation {
                    relax.step(&mut self.stage, dt)?;
                }
            } else {
                combine(&mut state.qx, &self.stage_qx[..=s], w);
                combine(&mut state.qy, &self.stage_qy[..=s], w);
                let applied = self.exner.update(state, dt)?;
                info.ledger = applied.ledger;
                info.cells_limited = applied.cells_limited;
            }
        }
        if let Some(control) = &mut self.control {
            let ceiling = self.estimate.map_or(f64::INFINITY, |e| e.ceiling_dt);
            state.dt_next = Some(control.propose(&state.h, dt, ceiling));
        }
        Ok(info)
    }

    /// Whether a component run on the stage surfaces writes the ground or the inflow (found
    /// at `init`, after which the chain does not change).
    fn find_stages_write_inputs(&self) -> bool {
        self.chain
            .models()
            .chain(self.relaxation.as_deref())
            .any(|m| {
                m.writes()
                    .iter()
                    .any(|f| matches!(f, Field::Ground | Field::Inflow))
            })
    }
}

/// Faces per block of [`combine`]: a block of the sum stays in the first-level cache while
/// every stage is added to it.
const COMBINE_BLOCK: usize = 512;

/// `out = Σ w[s] q[s]`: each face `((0 + w₀ q₀) + w₁ q₁) + …` in stage order, a block of faces
/// at a time (in parallel with threads: the same numbers, each face being its own sum).
fn combine(out: &mut Array2<f64>, q: &[Array2<f64>], w: &[f64]) {
    // A zero weight (RK4's stage rows) adds ±0 to every face: skipped, the same bits (the
    // fluxes are finite: the chain refuses any other).
    let weighted = || q.iter().zip(w).filter(|&(_, &ws)| ws != 0.0);
    let len = out.len();
    let contiguous = weighted().all(|(qs, _)| qs.len() == len && qs.as_slice().is_some());
    let Some(sum) = out.as_slice_mut().filter(|_| contiguous) else {
        out.fill(0.0);
        for (qs, &ws) in weighted() {
            out.scaled_add(ws, qs);
        }
        return;
    };
    let leaves = parallel::leaf_count(sum.len(), COMBINE_BLOCK);
    let done: Result<(), std::convert::Infallible> = parallel::for_each_leaf(
        sum,
        0..leaves,
        &|s: &mut [f64], n| s.split_at_mut((n * COMBINE_BLOCK).min(s.len())),
        &|block, k| {
            let start = k * COMBINE_BLOCK;
            let mut first = true;
            for (qs, &ws) in weighted() {
                let qs = &qs.as_slice().unwrap_or_default()[start..start + block.len()];
                // The first term added to +0 (as to the zeros of an empty sum: the same bits).
                if first {
                    for (x, &y) in block.iter_mut().zip(qs) {
                        *x = 0.0 + ws * y;
                    }
                    first = false;
                } else {
                    for (x, &y) in block.iter_mut().zip(qs) {
                        *x += ws * y;
                    }
                }
            }
            if first {
                block.fill(0.0);
            }
            Ok(())
        },
    );
    let Ok(()) = done;
}

impl Model for Integrator {
    fn name(&self) -> &'static str {
        "integrator"
    }
    /// What the transport chain reads before it writes it, and the surface, ground and inflow.
    fn reads(&self) -> &[Field] {
        &self.reads
    }
    /// What the transport chain writes, and the surface and the fluxes.
    fn writes(&self) -> &[Field] {
        &self.writes
    }
    fn init(&mut self, state: &State) -> Result<(), Error> {
        self.grid.ensure_same(state.grid())?;
        self.chain.init(state)?;
        if let Some(relax) = &mut self.relaxation {
            relax.init(state)?;
        }
        self.exner.init(state)?;
        let mut reads = self.chain.inputs();
        let mut writes = self.chain.outputs();
        for f in [Field::Surface, Field::Ground, Field::Inflow] {
            if !reads.contains(&f) {
                reads.push(f);
            }
        }
        for f in [Field::Surface, Field::Flux] {
            if !writes.contains(&f) {
                writes.push(f);
            }
        }
        self.reads = reads;
        self.writes = writes;
        self.stages_write_inputs = self.find_stages_write_inputs();
        // The estimate for the wind the forcing gives at the state's time, found on a copy in
        // the stage state (init does not change the state).
        if self.flat_bed.is_some() {
            state.check_shapes()?;
            self.stage.copy_from(state);
            self.chain.sync(&mut self.stage)?;
            self.estimate_wind = None;
            self.follow_wind(self.stage.wind)?;
        }
        Ok(())
    }
    fn step(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
        self.advance(state, dt)
    }
    fn stable_dt(&self, state: &State) -> Option<f64> {
        self.proposed_dt(state)
    }
    fn sync(&mut self, state: &mut State) -> Result<(), Error> {
        self.chain.sync(state)?;
        self.follow_wind(state.wind)
    }
    fn parts(&self) -> Option<&Chain> {
        Some(&self.chain)
    }
    fn parts_mut(&mut self) -> Option<&mut Chain> {
        Some(&mut self.chain)
    }
}

#[cfg(test)]
mod tests {
    use super::{COMBINE_BLOCK, Scheme, combine};
    use ndarray::Array2;

    /// The stage fluxes combined a block of faces at a time are the sums made stage by stage
    /// over the whole array (`fill(0)`, then `out += w q` per stage), bit for bit: every
    /// scheme's weights (RK4's zeros included), fluxes with zeros of both signs, arrays not a
    /// multiple of the block long, and a flux not in standard layout (the whole-array path).
    #[test]
    fn combined_fluxes_are_the_stage_by_stage_sums() {
        let mut next = crate::saltation::uniform(0x9e37_79b9_7f4a_7c15);
        let mut flux = |shape: (usize, usize)| {
            Array2::from_shape_fn(shape, |(j, i)| match (j * 7 + i) % 11 {
                0 => -0.0,
                1 => 0.0,
                _ => 0.05 * (next() - 0.5),
            })
        };
        let mut compared = 0;
        for shape in [(1, 4097), (9, 130), (3, COMBINE_BLOCK)] {
            for scheme in [
                Scheme::ForwardEuler,
                Scheme::Heun,
                Scheme::SspRk3,
                Scheme::Rk4,
            ] {
                let q: Vec<Array2<f64>> = (0..4).map(|_| flux(shape)).collect();
                for w in scheme.weights() {
                    let stages = &q[..w.len()];
                    let mut expected = Array2::from_elem(shape, 7.0);
                    expected.fill(0.0);
                    for (qs, &ws) in stages.iter().zip(w.iter()).filter(|&(_, &ws)| ws != 0.0) {
                        expected.scaled_add(ws, qs);
                    }
                    let mut out = Array2::from_elem(shape, 7.0);
                    combine(&mut out, stages, w);
                    let bits = |a: &Array2<f64>| a.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&out), bits(&expected), "{shape:?} {scheme:?} {w:?}");
                    compared += 1;
                }
            }
        }
        assert_eq!(compared, 3 * (1 + 2 + 3 + 4));
        // A flux not in standard layout takes the whole-array path, to the same sums.
        let wide = flux((4, 260));
        let mut columns = Array2::zeros((260, 4));
        columns.assign(&wide.t());
        let turned = columns.reversed_axes();
        assert!(turned.as_slice().is_none() && turned == wide);
        let mut out = Array2::zeros((4, 260));
        combine(&mut out, std::slice::from_ref(&turned), &[0.5]);
        let expected = wide.mapv(|x| 0.0 + 0.5 * x);
        assert!(
            out.iter()
                .zip(&expected)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
    }
}
