//! A step is all or nothing, every plug-in is checked, and numbers that break the arithmetic
//! are refused — from a user's side, with the public API only.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use dunefield::avalanche::{AvalancheParams, Bouchaud};
use dunefield::standard::{AFTER_RELAXATION, AFTER_TRANSPORT, StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Exner, Grid, RHO_SAND};
use dunefield::{Boundary, Error, Field, Ledger, Model, Observer, Role, State, StepInfo, Stepper};
use ndarray::{Array2, ShapeBuilder};
use proptest::prelude::*;

fn dune_profile() -> (Grid, State) {
    let grid = Grid::profile(96, 1.0, BoundaryKind::Periodic).unwrap();
    let state = State::flat(&grid, 0.5)
        .unwrap()
        .with_hill(40.0, 0.0, 3.0, 6.0)
        .unwrap();
    (grid, state)
}

/// A run of `steps` steps of the model's own proposal.
fn run(model: &mut Stepper, state: &mut State, steps: usize) -> Result<(), Error> {
    for _ in 0..steps {
        model.sync(state)?;
        let dt = model.stable_dt(state).unwrap();
        model.step(state, dt)?;
    }
    Ok(())
}

#[test]
fn spacings_that_break_the_arithmetic_are_refused() {
    for (dx, dy) in [
        (1.0, 5e-324),
        (1e-320, 1.0),
        (1e300, 1.0),
        (1.0, f64::MAX),
        (1e-12, 1.0),
    ] {
        assert!(
            matches!(
                Grid::new(5, 1, dx, dy, BoundaryKind::Periodic, BoundaryKind::Open),
                Err(Error::BadSpacing { .. })
            ),
            "dx = {dx}, dy = {dy}"
        );
    }
    assert!(Grid::new(5, 1, 1e-9, 1e6, BoundaryKind::Open, BoundaryKind::Open).is_ok());
}

#[test]
fn a_hill_too_narrow_for_the_arithmetic_is_an_error_not_nan() {
    let grid = Grid::profile(16, 1.0, BoundaryKind::Periodic).unwrap();
    // Centred on a cell centre: r = 0 there, and r² / (2 width²) = 0 / 0.
    let r = State::flat(&grid, 1.0)
        .unwrap()
        .with_hill(grid.x(8), 0.0, 1.0, 1e-170);
    assert!(
        matches!(r, Err(Error::NonFinite { field: "h", .. })),
        "{r:?}"
    );
}

#[test]
fn a_nan_made_by_the_surface_update_never_reaches_the_state() {
    // A bulk density so small that dt / (ρsand · area) is infinite: the step either limits
    // every cell to the sand it holds, or fails with the state as it was; never a NaN.
    let (grid, mut state) = dune_profile();
    let mut model = Stepper::new().with(dunefield::surface::Exner::new(&grid, 1e-300).unwrap());
    for (i, q) in state.qx.iter_mut().enumerate() {
        *q = 0.01 * (i % 3) as f64;
    }
    model.init(&state).unwrap();
    let before = state.clone();
    match model.step(&mut state, 600.0) {
        Ok(info) => {
            assert!(info.cells_limited > 0);
            assert!(state.validate().is_ok());
            let change = state.sand_volume() - before.sand_volume();
            assert!(change.abs() <= 1e-12 * before.sand_volume());
        }
        Err(_) => assert_eq!(state, before),
    }
    assert!(state.h.iter().all(|h| h.is_finite()));
}

#[test]
fn a_failure_after_the_integrator_undoes_the_whole_step_and_a_retry_matches() {
    // A hill steeper than the angle of repose: its first relaxation needs many rounds.
    let (grid, start) = dune_profile();
    let start = start.with_hill(60.0, 0.0, 3.0, 2.0).unwrap();
    let params = StandardParams::default();
    // The reference: six steps that never fail.
    let mut reference = start.clone();
    let mut model = standard_model(&grid, &params).unwrap();
    model.init(&reference).unwrap();
    run(&mut model, &mut reference, 6).unwrap();

    // The same run whose final avalanche may take one round only: it fails on the hill's lee.
    let mut state = start.clone();
    let mut model = standard_model(&grid, &params).unwrap();
    let one_round = AvalancheParams {
        max_iterations: 1,
        ..params.avalanche
    };
    model
        .replace("avalanche", Bouchaud::new(&grid, one_round).unwrap())
        .unwrap();
    model.init(&state).unwrap();
    model.sync(&mut state).unwrap();
    let dt = model.stable_dt(&state).unwrap();
    let before = state.clone();
    let e = model.step(&mut state, dt);
    assert!(
        matches!(
            e,
            Err(Error::NotConverged {
                component: "avalanche",
                ..
            })
        ),
        "{e:?}"
    );
    assert_eq!(
        state, before,
        "every field, the time and the steps as before"
    );
    // Fix the fault and go on: the run is the one that never failed.
    model
        .replace("avalanche", Bouchaud::new(&grid, params.avalanche).unwrap())
        .unwrap();
    model.init(&state).unwrap();
    run(&mut model, &mut state, 6).unwrap();
    assert_eq!(state, reference);
}

#[test]
fn a_failing_observer_undoes_the_step_it_was_shown() {
    let (grid, mut state) = dune_profile();
    let fail = Arc::new(AtomicBool::new(true));
    let flag = Arc::clone(&fail);
    let mut model = standard_model(&grid, &StandardParams::default())
        .unwrap()
        .with_observer(move |_: &State, _: &StepInfo| -> Result<(), Error> {
            if flag.load(Ordering::Relaxed) {
                Err(Error::PlugIn {
                    name: "writer",
                    message: "no such directory".into(),
                })
            } else {
                Ok(())
            }
        });
    model.init(&state).unwrap();
    let before = state.clone();
    let dt = model.stable_dt(&state).unwrap();
    assert!(matches!(
        model.step(&mut state, dt),
        Err(Error::PlugIn { .. })
    ));
    assert_eq!(state, before);
    fail.store(false, Ordering::Relaxed);
    model.step(&mut state, dt).unwrap();
    assert_eq!(state.steps, 1);
}

/// A boundary plug-in that does one wrong thing after the step.
struct BadBoundary {
    what: usize,
}

impl Boundary for BadBoundary {
    fn name(&self) -> &'static str {
        "bad boundary"
    }
    fn after_step(&mut self, state: &mut State, _dt: f64) -> Result<Ledger, Error> {
        Ok(match self.what {
            0 => {
                state.h[[0, 3]] = f64::NAN;
                Ledger::default()
            }
            1 => Ledger {
                volume_in: f64::NAN,
                volume_out: -5.0,
            },
            2 => {
                state.h[[0, 3]] = state.ground[[0, 3]] - 1.0;
                Ledger::default()
            }
            _ => {
                state.h[[0, 3]] += 1.0;
                Ledger::default()
            }
        })
    }
}

#[test]
fn boundary_plug_ins_are_checked_and_named() {
    let (grid, state) = dune_profile();
    for what in 0..4 {
        let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
        model.push_boundary(Box::new(BadBoundary { what }));
        model.init(&state).unwrap();
        let mut s = state.clone();
        let dt = model.stable_dt(&s).unwrap();
        let e = model.step(&mut s, dt).unwrap_err();
        let named = match e {
            Error::NonFiniteInStep { component, .. }
            | Error::BadLedger { component, .. }
            | Error::BelowGroundInStep { component, .. }
            | Error::Unbalanced { component, .. } => component,
            other => panic!("case {what}: {other:?}"),
        };
        assert_eq!(named, "bad boundary", "case {what}");
        assert_eq!(s, state, "case {what}");
    }
}

#[test]
fn sand_below_the_ground_edited_between_steps_is_refused() {
    let (grid, mut state) = dune_profile();
    let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
    model.init(&state).unwrap();
    state.h[[0, 10]] = state.ground[[0, 10]] - 0.2;
    let before = state.clone();
    assert!(matches!(
        model.step(&mut state, 600.0),
        Err(Error::SandBelowGround { i: 10, .. })
    ));
    assert_eq!(state, before);
}

#[test]
fn times_and_counters_that_break_the_arithmetic_are_refused() {
    let (grid, state) = dune_profile();
    let params = StandardParams {
        allow_unstable: true,
        ..StandardParams::default()
    };
    let mut model = standard_model(&grid, &params).unwrap();
    model.init(&state).unwrap();
    // A step that would make the time infinite.
    let mut s = state.clone();
    s.time = f64::MAX;
    assert!(matches!(
        model.step(&mut s, 1e300),
        Err(Error::BadTimeStep { .. })
    ));
    // The longest step there is: refused somewhere, or taken, but never an infinite time.
    let mut s = state.clone();
    for _ in 0..2 {
        let _ = model.step(&mut s, f64::MAX);
        assert!(s.time.is_finite());
        assert!(s.h.iter().all(|h| h.is_finite()));
    }
    // A step too small to move a large time.
    s.time = 1e20;
    assert!(matches!(
        model.step(&mut s, 1e-3),
        Err(Error::BadTimeStep { .. })
    ));
    // A NaN time set after init: refused by step and by run_until.
    s.time = f64::NAN;
    assert!(matches!(
        model.step(&mut s, 60.0),
        Err(Error::BadParameter { name: "time", .. })
    ));
    assert!(matches!(
        model.run_until(&mut s, 1e6),
        Err(Error::BadParameter { name: "time", .. })
    ));
    // A step counter at its largest value: an error, not an overflow.
    let mut s = state.clone();
    s.steps = u64::MAX;
    assert!(matches!(
        model.step(&mut s, 60.0),
        Err(Error::BadParameter { name: "steps", .. })
    ));
    // A negative proposal is no proposal, and a step refuses it.
    let mut s = state.clone();
    s.dt_next = Some(-1.0);
    assert!(model.stable_dt(&s).is_some_and(|dt| dt > 0.0));
    assert!(matches!(
        model.step(&mut s, 60.0),
        Err(Error::BadParameter {
            name: "dt_next",
            ..
        })
    ));
}

#[test]
fn any_memory_layout_works_or_is_refused_at_the_api() {
    let (grid, state) = dune_profile();
    // Column-major arrays are accepted by `from_arrays` and give the same run.
    let h_f = state.h.t().to_owned().reversed_axes();
    assert!(!h_f.is_standard_layout() || grid.ny() == 1);
    let g_f = state.ground.t().to_owned().reversed_axes();
    let mut a = State::from_arrays(&grid, h_f, g_f).unwrap();
    let mut b = state.clone();
    for s in [&mut a, &mut b] {
        let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
        model.init(s).unwrap();
        run(&mut model, s, 2).unwrap();
    }
    assert_eq!(a.h, b.h);
    // A column-major array put into a 2-D state by hand is refused, not a panic.
    let g2 = Grid::new(
        8,
        4,
        1.0,
        1.0,
        BoundaryKind::Periodic,
        BoundaryKind::Periodic,
    )
    .unwrap();
    let mut s = State::flat(&g2, 1.0).unwrap();
    let mut model = standard_model(&g2, &StandardParams::default()).unwrap();
    model.init(&s).unwrap();
    s.h = Array2::from_shape_vec((4, 8).f(), vec![1.0; 32]).unwrap();
    assert!(!s.h.is_standard_layout());
    assert!(matches!(
        model.step(&mut s, 60.0),
        Err(Error::Layout { field: "h" })
    ));
}

// ---- Fault injection ----

/// What an injected fault does.
#[derive(Debug, Clone, Copy)]
enum Fault {
    Fail,
    Nan,
    BelowGround,
    BadLedger,
}

/// A component that misbehaves at step `at` (by `state.steps`, so it keeps no memory) while
/// `armed`.
struct Faulty {
    fault: Fault,
    at: u64,
    armed: Arc<AtomicBool>,
    source: bool,
}

impl Faulty {
    fn fires(&self, state: &State) -> bool {
        self.armed.load(Ordering::Relaxed) && state.steps == self.at
    }
    fn act(&self, state: &mut State) -> Result<Ledger, Error> {
        if !self.fires(state) {
            return Ok(Ledger::default());
        }
        match self.fault {
            Fault::Fail => Err(Error::PlugIn {
                name: "faulty",
                message: "injected".into(),
            }),
            Fault::Nan => {
                state.rho[[0, 4]] = f64::NAN;
                Ok(Ledger::default())
            }
            Fault::BelowGround => {
                state.h[[0, 4]] = state.ground[[0, 4]] - 0.5;
                Ok(Ledger::default())
            }
            Fault::BadLedger => Ok(Ledger {
                volume_in: 0.0,
                volume_out: -1.0,
            }),
        }
    }
}

impl Model for Faulty {
    fn name(&self) -> &'static str {
        "faulty"
    }
    fn role(&self) -> Role {
        if self.source {
            Role::Source
        } else {
            Role::Transport
        }
    }
    fn writes(&self) -> &[Field] {
        &[Field::Flux]
    }
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        self.act(state).map(StepInfo::with_ledger)
    }
}

impl Boundary for Faulty {
    fn name(&self) -> &'static str {
        "faulty"
    }
    fn before_step(&mut self, state: &mut State, _dt: f64) -> Result<Ledger, Error> {
        self.act(state)
    }
}

impl Observer for Faulty {
    fn observe(&mut self, state: &State, _info: &StepInfo) -> Result<(), Error> {
        // An observer can only fail (its state is read-only); it sees the step's new count.
        if self.armed.load(Ordering::Relaxed) && state.steps == self.at + 1 {
            return Err(Error::PlugIn {
                name: "faulty",
                message: "injected".into(),
            });
        }
        Ok(())
    }
}

fn faults() -> impl Strategy<Value = Fault> {
    prop_oneof![
        Just(Fault::Fail),
        Just(Fault::Nan),
        Just(Fault::BelowGround),
        Just(Fault::BadLedger),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// A fault at a random place and step of the standard model (inside the transport chain,
    /// after the relaxation, in a boundary plug-in, in an observer): after the error the state
    /// is bit-identical to the one before the step, and retrying with the fault removed gives
    /// the run that never failed.
    #[test]
    fn a_failed_step_changes_nothing_and_a_retry_gives_the_unfailed_run(
        fault in faults(),
        place in 0usize..4,
        at in 0u64..4,
        open in any::<bool>(),
    ) {
        let kind = if open { BoundaryKind::Open } else { BoundaryKind::Periodic };
        let grid = Grid::profile(48, 1.0, kind).unwrap();
        let start = State::flat(&grid, 0.3).unwrap().with_hill(20.0, 0.0, 2.0, 4.0).unwrap();
        let params = StandardParams { influx: if open { 0.004 } else { 0.0 }, ..StandardParams::default() };
        let build = |armed: &Arc<AtomicBool>| {
            let mut model = standard_model(&grid, &params).unwrap();
            let f = Faulty { fault, at, armed: Arc::clone(armed), source: place == 1 };
            match place {
                0 => model.insert_after(AFTER_TRANSPORT, f).unwrap(),
                1 => model.insert_after(AFTER_RELAXATION, f).unwrap(),
                2 => model.push_boundary(Box::new(f)),
                _ => model.push_observer(Box::new(f)),
            }
            model
        };
        let steps = 5;
        let off = Arc::new(AtomicBool::new(false));
        let mut reference = start.clone();
        let mut model = build(&off);
        model.init(&reference).unwrap();
        run(&mut model, &mut reference, steps).unwrap();

        let armed = Arc::new(AtomicBool::new(true));
        let mut state = start.clone();
        let mut model = build(&armed);
        model.init(&state).unwrap();
        let mut failed = 0;
        while state.steps < steps as u64 {
            model.sync(&mut state).unwrap();
            let dt = model.stable_dt(&state).unwrap();
            let before = state.clone();
            match model.step(&mut state, dt) {
                Ok(_) => {}
                Err(_) => {
                    failed += 1;
                    prop_assert_eq!(&state, &before);
                    armed.store(false, Ordering::Relaxed);
                }
            }
        }
        // Faults that cannot show (an observer at a step it never sees) leave the run alone too.
        prop_assert!(failed <= 1);
        prop_assert_eq!(&state, &reference);
    }
}

#[test]
fn densities_that_break_the_arithmetic_are_refused() {
    let (kind, small) = (BoundaryKind::Periodic, 1e-9);
    let fine = Grid::new(5, 3, small, small, kind, kind).unwrap();
    let coarse = Grid::new(5, 3, 1e6, 1e6, kind, kind).unwrap();
    // Cell masses ρ·dx·dy of 0 (underflow), 1e-318 (subnormal), 1e312 and 1.8e320 (overflow).
    for (grid, rho_sand) in [
        (fine, 5e-324),
        (fine, 1e-300),
        (coarse, 1e300),
        (coarse, f64::MAX),
    ] {
        assert!(
            matches!(
                Exner::new(&grid, rho_sand),
                Err(Error::BadParameter {
                    name: "rho_sand",
                    ..
                })
            ),
            "rho_sand = {rho_sand}, dx = {}",
            grid.dx()
        );
    }
    let grid = fine;
    let params = StandardParams {
        rho_sand: 1e-300,
        ..StandardParams::default()
    };
    assert!(matches!(
        standard_model(&grid, &params),
        Err(Error::BadParameter {
            name: "rho_sand",
            ..
        })
    ));
    assert!(Exner::new(&grid, RHO_SAND).is_ok());
}

#[test]
fn a_step_too_long_for_its_fluxes_leaves_h_as_it_was() {
    let grid = Grid::profile(8, 1.0, BoundaryKind::Periodic).unwrap();
    let mut state = State::flat(&grid, 1.0).unwrap();
    state.qx.fill(1e300);
    state.qx[[0, 3]] = -1e300;
    let before = state.h.clone();
    let mut exner = Exner::new(&grid, RHO_SAND).unwrap();
    // c · |div| = 1e13 s / 1650 kg m⁻³ · 4e300 kg m⁻¹ s⁻¹ overflows.
    let err = exner.update(&mut state, 1e13).unwrap_err();
    assert_eq!(err, Error::BadTimeStep { dt: 1e13 });
    assert_eq!(state.h, before);
    // A step the fluxes allow is taken.
    state.qx.fill(1e-3);
    exner.update(&mut state, 10.0).unwrap();
    assert!(state.h.iter().all(|h| h.is_finite()));
}
