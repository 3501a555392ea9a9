//! Composition from a user's side (public API only): one chain mechanism with one set of
//! checks wherever a component sits, an open standard model, the wind as forcing data, and a
//! hand-written loop at the stepper's accuracy.

use std::sync::{Arc, Mutex};

use dunefield::forcing::{ConstantWind, Interpolation, WindSeries};
use dunefield::integrator::{Integrator, Scheme, StepEstimate};
use dunefield::saltation::{SaltationParams, Steady2D};
use dunefield::shear::{ShearParams, WengFourier};
use dunefield::standard::{
    self, AFTER_RELAXATION, AFTER_TRANSPORT, StandardFlatBed, StandardParams, standard_model,
};
use dunefield::surface::{BoundaryKind, Exner, Grid, RHO_SAND};
use dunefield::{DAY, Error, Field, HOUR, Ledger, Model, Role, State, StepInfo, Stepper, Wind};

/// A flux cap: reads and writes the face fluxes, holding every face at most `q_max`.
struct Cap {
    q_max: f64,
}

impl Model for Cap {
    fn name(&self) -> &'static str {
        "cap"
    }
    fn reads(&self) -> &[Field] {
        &[Field::Flux]
    }
    fn writes(&self) -> &[Field] {
        &[Field::Flux]
    }
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        let m = self.q_max;
        state.qx.mapv_inplace(|q| q.clamp(-m, m));
        state.qy.mapv_inplace(|q| q.clamp(-m, m));
        Ok(StepInfo::default())
    }
}

/// The `Rain` of the `Model` docs: a uniform layer at a constant rate, with its ledger.
struct Rain {
    rate: f64,
}

impl Model for Rain {
    fn name(&self) -> &'static str {
        "rain"
    }
    fn role(&self) -> Role {
        Role::Source
    }
    fn writes(&self) -> &[Field] {
        &[Field::Surface]
    }
    fn step(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
        state.h.mapv_inplace(|h| h + self.rate * dt);
        let added = self.rate * dt * state.grid().cell_area() * state.grid().cells() as f64;
        Ok(StepInfo::with_ledger(Ledger::from_net(added)))
    }
}

fn profile(boundary: BoundaryKind) -> (Grid, State) {
    let grid = Grid::profile(96, 1.0, boundary).unwrap();
    let state = State::flat(&grid, 0.5)
        .unwrap()
        .with_hill(40.0, 0.0, 2.0, 8.0)
        .unwrap();
    (grid, state)
}

// ---- 1. A component may read what it writes itself ----

#[test]
fn a_flux_cap_before_the_surface_update_is_a_valid_chain() {
    let (grid, mut state) = profile(BoundaryKind::Periodic);
    state.qx.fill(0.02);
    let mut stepper = Stepper::new()
        .with(Cap { q_max: 0.01 })
        .with(Exner::new(&grid, RHO_SAND).unwrap());
    stepper.init(&state).unwrap();
    stepper.step(&mut state, HOUR).unwrap();
    assert!(state.qx.iter().all(|&q| q == 0.01));
}

#[test]
fn a_reader_before_its_writer_names_the_field_as_the_api_spells_it() {
    let (grid, state) = profile(BoundaryKind::Periodic);
    let mut stepper = Stepper::new()
        .with(Exner::new(&grid, RHO_SAND).unwrap())
        .with(Cap { q_max: 0.01 });
    match stepper.init(&state) {
        Err(e @ Error::ChainOrder { .. }) => {
            let text = e.to_string();
            assert!(text.contains("Field::Flux"), "{text}");
            assert!(text.contains("surface") && text.contains("cap"), "{text}");
        }
        other => panic!("expected a chain-order error, got {other:?}"),
    }
}

// ---- 2. The integrator's chain has the stepper's guarantees ----

fn integrator_of(grid: &Grid, chain: Vec<Box<dyn Model>>) -> Integrator {
    Integrator::new(
        grid,
        chain,
        Exner::new(grid, RHO_SAND).unwrap(),
        Scheme::SspRk3,
    )
    .unwrap()
}

#[test]
fn the_integrators_chain_order_is_checked() {
    let (grid, state) = profile(BoundaryKind::Periodic);
    let p = StandardParams::default();
    let mut chain = standard::transport_chain(&grid, &p).unwrap();
    chain.reverse(); // saltation → shear → bubble → wind
    let mut stepper = Stepper::new().with(integrator_of(&grid, chain));
    assert!(matches!(
        stepper.init(&state),
        Err(Error::ChainOrder {
            component: "saltation",
            ..
        })
    ));
}

#[test]
fn a_source_inside_a_transport_chain_is_refused_by_name() {
    let (grid, state) = profile(BoundaryKind::Periodic);
    let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
    model
        .insert_after(AFTER_TRANSPORT, Rain { rate: 1e-6 })
        .unwrap();
    assert!(matches!(
        model.init(&state),
        Err(Error::ChainRole {
            component: "rain",
            role: "Role::Source",
            ..
        })
    ));
}

/// Claims to be a transport component but moves sand without saying so.
struct Liar;

impl Model for Liar {
    fn name(&self) -> &'static str {
        "liar"
    }
    fn writes(&self) -> &[Field] {
        &[Field::Flux]
    }
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        state.h[[0, 3]] += 0.01;
        Ok(StepInfo::default())
    }
}

/// Declares the flux and writes NaN into a field it did not declare.
struct Vandal {
    field: &'static str,
}

impl Model for Vandal {
    fn name(&self) -> &'static str {
        "vandal"
    }
    fn writes(&self) -> &[Field] {
        &[Field::Flux]
    }
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        match self.field {
            "ground" => state.ground[[0, 5]] = f64::NAN,
            "tau_x" => state.tau_x[[0, 5]] = f64::NAN,
            _ => state.h_sep[[0, 5]] = f64::NAN,
        }
        Ok(StepInfo::default())
    }
}

#[test]
fn undeclared_writes_are_caught_and_named_inside_the_transport_chain() {
    let (grid, state) = profile(BoundaryKind::Periodic);
    for field in ["ground", "tau_x", "h_sep"] {
        let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
        model
            .insert_after(AFTER_TRANSPORT, Vandal { field })
            .unwrap();
        model.init(&state).unwrap();
        let mut s = state.clone();
        match model.step(&mut s, 600.0) {
            Err(Error::NonFiniteInStep {
                component: "vandal",
                field: f,
                ..
            }) => assert_eq!(f, field),
            other => panic!("expected the vandal to be named for {field}, got {other:?}"),
        }
    }
    let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
    model.insert_after(AFTER_TRANSPORT, Liar).unwrap();
    model.init(&state).unwrap();
    let mut s = state.clone();
    assert!(matches!(
        model.step(&mut s, 600.0),
        Err(Error::Unbalanced {
            component: "liar",
            ..
        })
    ));
}

#[test]
fn a_source_after_the_relaxation_is_in_the_ledger() {
    let (grid, mut state) = profile(BoundaryKind::Periodic);
    let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
    model
        .insert_after(AFTER_RELAXATION, Rain { rate: 1e-7 })
        .unwrap();
    model.init(&state).unwrap();
    let v0 = state.sand_volume();
    let dt = model.stable_dt(&state).unwrap();
    let info = model.step(&mut state, dt).unwrap();
    let added = 1e-7 * dt * 96.0;
    assert!((info.ledger.volume_in - added).abs() <= 1e-15 * added);
    assert!((state.sand_volume() - v0 - info.ledger.net()).abs() <= 1e-12 * v0);
    assert!(model.chain().report("rain").unwrap().ledger.volume_in > 0.0);
}

// ---- 3. An open standard model ----

#[test]
fn the_standard_models_parts_can_be_reached_changed_and_added_to() {
    let (grid, mut state) = profile(BoundaryKind::Periodic);
    let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
    assert!(model.part::<WengFourier>().is_some());
    assert!(model.part::<Steady2D>().is_some());
    assert!(model.part::<dunefield::avalanche::Bouchaud>().is_some());
    // The wind is a part of its own: set it between steps, and the shear follows.
    model.init(&state).unwrap();
    model
        .part_mut::<ConstantWind>()
        .unwrap()
        .set(Wind::along_x(0.5).unwrap())
        .unwrap();
    let dt = model.stable_dt(&state).unwrap();
    model.step(&mut state, dt).unwrap();
    assert_eq!(state.wind.u_star, 0.5);
    let tau0 = 1.225 * 0.5 * 0.5;
    let far = state.tau_x[[0, 90]];
    assert!(
        (far / tau0 - 1.0).abs() < 0.2,
        "far-field τ/τ0 = {}",
        far / tau0
    );
}

/// Records the times at which it is evaluated.
struct Clock {
    seen: Arc<Mutex<Vec<f64>>>,
}

impl Model for Clock {
    fn name(&self) -> &'static str {
        "clock"
    }
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        self.seen.lock().unwrap().push(state.time);
        Ok(StepInfo::default())
    }
}

#[test]
fn a_component_in_the_transport_chain_sees_every_stage_at_its_time() {
    let (grid, mut state) = profile(BoundaryKind::Periodic);
    let seen = Arc::new(Mutex::new(Vec::new()));
    let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
    model
        .insert_after(
            AFTER_TRANSPORT,
            Clock {
                seen: Arc::clone(&seen),
            },
        )
        .unwrap();
    model.init(&state).unwrap();
    state.time = 1000.0;
    model.step(&mut state, 300.0).unwrap();
    // SSP-RK3's stages: t, t + dt, t + dt/2.
    assert_eq!(*seen.lock().unwrap(), vec![1000.0, 1300.0, 1150.0]);
    assert_eq!(state.time, 1300.0);
}

// ---- Forcing as data ----

#[test]
fn the_step_estimate_follows_a_wind_series() {
    let (grid, mut state) = profile(BoundaryKind::Periodic);
    let params = StandardParams::default();
    let mut model = standard_model(&grid, &params).unwrap();
    let series = WindSeries::new(&[0.0, DAY], &[0.35, 0.55], Interpolation::Constant).unwrap();
    model.replace("wind", series).unwrap();
    model.init(&state).unwrap();
    model.sync(&mut state).unwrap();
    let slow = model.stable_dt(&state).unwrap();
    assert_eq!(state.wind.u_star, 0.35);
    model.run_until(&mut state, DAY + HOUR).unwrap();
    assert_eq!(state.wind.u_star, 0.55);
    let fast = model.stable_dt(&state).unwrap();
    // The estimate of each wind is the flat-bed estimate at that u*.
    let at = |u: f64| {
        let p = StandardParams {
            u_star: u,
            ..params.clone()
        };
        let mut bed = StandardFlatBed::new(&grid, &params).unwrap();
        use dunefield::integrator::FlatBed;
        bed.set_wind(&Wind::along_x(u).unwrap()).unwrap();
        let e = StepEstimate::new(&bed, &grid, p.scheme, &p.policy).unwrap();
        e.dt
    };
    assert_eq!(slow, at(0.35));
    assert!(
        fast < slow,
        "a stronger wind needs shorter steps: {fast} vs {slow}"
    );
    assert!(fast <= at(0.55));
}

#[test]
fn a_calm_wind_moves_nothing_and_allows_the_longest_step() {
    let (grid, mut state) = profile(BoundaryKind::Periodic);
    let params = StandardParams::default();
    let mut model = standard_model(&grid, &params).unwrap();
    model
        .replace("wind", ConstantWind::new(0.0).unwrap())
        .unwrap();
    model.init(&state).unwrap();
    let h0 = state.h.clone();
    model.sync(&mut state).unwrap();
    assert_eq!(model.stable_dt(&state), Some(params.policy.max_dt));
    model.step(&mut state, HOUR).unwrap();
    assert_eq!(state.h, h0);
}

// ---- 4. A hand loop at the stepper's accuracy ----

#[test]
fn a_hand_written_loop_gives_the_steppers_bits() {
    let grid = Grid::new(48, 8, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Periodic).unwrap();
    let start = State::flat(&grid, 0.4)
        .unwrap()
        .with_hill(20.0, 4.0, 1.5, 5.0)
        .unwrap();
    let params = StandardParams {
        influx: 0.004,
        ..StandardParams::default()
    };
    let mut integrator = standard::integrator(&grid, &params).unwrap();
    let mut avalanches = standard::avalanches(&grid, &params).unwrap();
    let mut influx = dunefield::ConstantInflux::new(params.influx).unwrap();
    use dunefield::Boundary;
    let mut hand = start.clone();
    integrator.init(&hand).unwrap();
    avalanches.init(&hand).unwrap();
    for _ in 0..6 {
        integrator.sync(&mut hand).unwrap();
        let dt = integrator.proposed_dt(&hand).unwrap();
        influx.before_step(&mut hand, dt).unwrap();
        integrator.advance(&mut hand, dt).unwrap();
        avalanches.step(&mut hand, dt).unwrap();
        hand.time += dt;
        hand.steps += 1;
    }
    let mut model = standard_model(&grid, &params).unwrap();
    let mut stepped = start.clone();
    model.init(&stepped).unwrap();
    for _ in 0..6 {
        model.sync(&mut stepped).unwrap();
        let dt = model.stable_dt(&stepped).unwrap();
        model.step(&mut stepped, dt).unwrap();
    }
    assert_eq!(hand.h, stepped.h);
    assert_eq!(hand.qx, stepped.qx);
    assert_eq!(hand.time, stepped.time);
}

#[test]
fn the_forward_euler_estimate_is_honest() {
    // Forward Euler amplifies every growing travelling mode, and damps a decaying one only for
    // dt ≤ −2a/|σ|² (σ = a + ib), which goes to 0 towards the neutral wavelength. Its estimate
    // (on the sampled wavenumbers of any box up to twice this one) is no longer than what the
    // modes of this box allow, computed here from the dispersion relation directly, and is
    // seconds, not hours.
    let grid = Grid::profile(256, 1.0, BoundaryKind::Periodic).unwrap();
    let params = StandardParams::default();
    let bed = StandardFlatBed::new(&grid, &params).unwrap();
    use dunefield::integrator::FlatBed;
    match StepEstimate::new(&bed, &grid, Scheme::ForwardEuler, &params.policy) {
        Ok(e) => {
            // The modes of this periodic box, k = 2πn/L: forward Euler damps a decaying mode
            // σ = a + ib (a < 0) for dt ≤ −2a/|σ|².
            let limit = (1..=128)
                .map(|n| bed.sigma(2.0 * std::f64::consts::PI * n as f64 / 256.0))
                .filter(|s| s.re < 0.0)
                .map(|s| -2.0 * s.re / s.norm_sqr())
                .fold(f64::INFINITY, f64::min);
            assert!(e.stable_dt <= limit * 1.01, "{e:?} against {limit}");
            assert!(e.dt <= e.stable_dt && e.dt < 60.0, "{e:?}");
        }
        Err(e) => assert!(matches!(e, Error::BadParameter { .. }), "{e:?}"),
    }
}

// ---- 5. Send, and reports per component ----

#[test]
fn a_model_built_on_one_thread_runs_on_another() {
    fn assert_send<T: Send>(_: &T) {}
    let (grid, mut state) = profile(BoundaryKind::Periodic);
    let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
    assert_send(&model);
    model.init(&state).unwrap();
    let done = std::thread::spawn(move || {
        let dt = model.stable_dt(&state).unwrap();
        model.step(&mut state, dt).map(|_| state.steps)
    })
    .join()
    .unwrap();
    assert_eq!(done, Ok(1));
}

#[test]
fn each_component_reports_on_its_own() {
    let (grid, mut state) = profile(BoundaryKind::Periodic);
    let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
    model.init(&state).unwrap();
    let dt = model.stable_dt(&state).unwrap();
    model.step(&mut state, dt).unwrap();
    let names: Vec<_> = model.chain().names().collect();
    assert_eq!(names, ["integrator", "avalanche"]);
    let inner = model.part::<Integrator>().unwrap();
    let parts: Vec<_> = inner.chain().names().collect();
    assert_eq!(parts, ["wind", "bubble", "shear", "saltation"]);
    // The saltation's passes are its own; the avalanche's slope is its own.
    let salt = model.chain().report("saltation").unwrap();
    assert!(salt.iterations >= 3, "{salt:?}");
    assert_eq!(salt.max_slope, 0.0);
    let av = model.chain().report("avalanche").unwrap();
    assert!(av.max_slope > 0.0 && av.max_slope <= 0.675 + 1e-2, "{av:?}");
}

// ---- The shear reads the state's wind, stored once ----

#[test]
fn the_shear_follows_the_states_wind() {
    let (grid, mut state) = profile(BoundaryKind::Periodic);
    let mut shear = WengFourier::new(&grid, ShearParams::default()).unwrap();
    shear.init(&state).unwrap();
    for u in [0.0, 0.3, 0.6] {
        state.wind = Wind::along_x(u).unwrap();
        shear.step(&mut state, 1.0).unwrap();
        let (mut tx, mut ty) = (state.tau_x.clone(), state.tau_y.clone());
        shear
            .shear_into(&state.h_sep, &state.bubble, u, &mut tx, &mut ty)
            .unwrap();
        assert_eq!(tx, state.tau_x);
    }
    // A turned wind: the shear of that direction on this periodic profile ...
    state.wind = Wind {
        u_star: 0.4,
        direction: 0.3,
    };
    shear.step(&mut state, 1.0).unwrap();
    let (mut tx, mut ty) = (state.tau_x.clone(), state.tau_y.clone());
    shear
        .shear_towards(&state.h_sep, &state.bubble, state.wind, &mut tx, &mut ty)
        .unwrap();
    assert_eq!((&tx, &ty), (&state.tau_x, &state.tau_y));
    assert!(ty.iter().any(|&t| t > 0.0));
    // ... and on an open one.
    let (open_grid, mut open) = profile(BoundaryKind::Open);
    let mut open_shear = WengFourier::new(&open_grid, ShearParams::default()).unwrap();
    open.wind = state.wind;
    open_shear.step(&mut open, 1.0).unwrap();
    let (mut tx, mut ty) = (open.tau_x.clone(), open.tau_y.clone());
    open_shear
        .shear_towards(&open.h_sep, &open.bubble, open.wind, &mut tx, &mut ty)
        .unwrap();
    assert_eq!((&tx, &ty), (&open.tau_x, &open.tau_y));
    assert!(ty.iter().any(|&t| t > 0.0));
    let _ = SaltationParams::default();
}
