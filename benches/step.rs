//! Criterion groups `step` and `step-no-avalanche`: one step at a fixed `dt` on the developed
//! periodic dune field of [`developed_field`] (slip faces and bubbles on every dune), one
//! thread, at 256×8, 512×64, 1024×128, 4096×1 and 1024×1024 cells.
//!
//! * `step`: the standard chain of [`standard_model`] — the SSP-RK3 integrator (bubble → shear
//!   → saltation on three stage surfaces, the stage surfaces relaxed by avalanches, one
//!   flux-form surface update) followed by the avalanche relaxation. The state evolves from
//!   step to step (the avalanches keep it a developed field).
//! * `step-no-avalanche`: the same integrator without any avalanche relaxation (neither of the
//!   stage surfaces nor after the step), every step from the same developed field (the copy of
//!   the state is outside the timed routine): the transport chain and surface update alone, so
//!   that `step − step-no-avalanche` is the share of the avalanches.
//!
//! `dt = min(standard::step_estimate(..).dt, 2 h)`, fixed over the run.
//!
//! * `step-field-3d`: the `step` chain on the grid of `field_3d`'s periodic 3-D field (200 × 200
//!   cells, dx = 2 m, u* = 0.4 m/s) at the step that run takes (the standard estimate, 7.41 h),
//!   on the developed field of [`developed_field`] at that spacing (`200x200`), and on the
//!   field of that run itself after 8.0 years (`mature-200x200`: `field_3d --setup periodic
//!   --years 8`, its `snapshot_4_h.npy`, stored in `benches/data/`; three full-width slip faces
//!   and small dunes between them, over flat ground at 0); the state evolves.
//! * `step-parts`: one call of each part of a chain evaluation on the developed field after one
//!   standard step, at the grids of `step` but 1024×1024 — `bubble` (`envelope_into`),
//!   `shear` (`shear_into`), `saltation` (`flux_into`), `exner` (the flux-form update at `dt` with the
//!   fluxes of that state) and `avalanche` (the relaxation of the surface that update leaves,
//!   with the parameters of the final relaxation; the surface copied back outside the timed
//!   routine), `avalanche-stage` (the same surface relaxed at the stage tolerance of the
//!   integrator's stage surfaces, `standard::stage_avalanche`) — and `fft`: the transforms one shear call needs and nothing else (the
//!   rows forward, real to complex, the columns forward and two inverse, the rows of the two
//!   stresses back, and the one copy of the spectrum the second stress needs; `realfft` and
//!   `rustfft` planned once, as `WengFourier` does), the floor of
//!   any Fourier-space shear stress on that grid. A step of the standard chain (SSP-RK3) costs
//!   three bubble, shear, saltation calls, one update and three relaxations (two of the stage
//!   surfaces, at the looser stage tolerance).
mod common;

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use dunefield::HOUR;
use dunefield::avalanche::Bouchaud;
use dunefield::bubble::Separation;
use dunefield::forcing::ConstantWind;
use dunefield::integrator::Integrator;
use dunefield::saltation::Steady2D;
use dunefield::shear::WengFourier;
use dunefield::standard::{
    StandardParams, shear_params, stage_avalanche, standard_model, step_estimate, transport_chain,
};
use dunefield::surface::{BoundaryKind, Exner, Grid};
use dunefield::testing::developed_field;
use dunefield::{Model, State};

/// The grids of the comparison with the C++ Coastal Dune Model, then the 1-D field and the large 2-D one.
const SIZES: [(usize, usize); 5] = [(256, 8), (512, 64), (1024, 128), (4096, 1), (1024, 1024)];

/// The developed field at `nx × ny`, the step used and the label.
fn case(nx: usize, ny: usize) -> (State, f64, String) {
    let state = developed_field(nx, ny, 1.0).expect("valid grid");
    let dt = step_estimate(state.grid(), &StandardParams::default())
        .expect("estimate")
        .dt
        .min(2.0 * HOUR);
    (state, dt, format!("{nx}x{ny}"))
}

/// Times one standard step at `dt` from `state` (after one untimed step, so the field has
/// bubbles and fluxes and scratch is warm); the state evolves from step to step.
fn bench_step<M: criterion::measurement::Measurement>(
    group: &mut criterion::BenchmarkGroup<'_, M>,
    state: State,
    params: &StandardParams,
    dt: f64,
    label: &str,
) {
    bench_step_as(
        group,
        BenchmarkId::from_parameter(label),
        state,
        params,
        dt,
        None,
    );
}

/// [`bench_step`] under `id`, with the standard model's wind replaced by one blowing towards
/// `direction` (rad) if given.
fn bench_step_as<M: criterion::measurement::Measurement>(
    group: &mut criterion::BenchmarkGroup<'_, M>,
    id: BenchmarkId,
    mut state: State,
    params: &StandardParams,
    dt: f64,
    direction: Option<f64>,
) {
    let grid = *state.grid();
    let mut model = standard_model(&grid, params).expect("valid parameters");
    if let Some(direction) = direction {
        model
            .replace(
                "wind",
                ConstantWind::towards(params.u_star, direction).expect("wind"),
            )
            .expect("a wind part");
    }
    model.init(&state).expect("valid state");
    model.step(&mut state, dt).expect("step");
    group.throughput(Throughput::Elements(grid.cells() as u64));
    group.bench_function(id, |b| b.iter(|| model.step(&mut state, dt).expect("step")));
}

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("step");
    for (nx, ny) in SIZES {
        let (state, dt, label) = case(nx, ny);
        group.sample_size(if nx * ny > 200_000 { 10 } else { 20 });
        bench_step(&mut group, state, &StandardParams::default(), dt, &label);
    }
    group.finish();
}

fn step_no_avalanche(c: &mut Criterion) {
    let mut group = c.benchmark_group("step-no-avalanche");
    let params = StandardParams::default();
    for (nx, ny) in SIZES {
        let (mut state, dt, label) = case(nx, ny);
        let grid = *state.grid();
        group.sample_size(if nx * ny > 200_000 { 10 } else { 20 });
        // The chain of `standard_model`, without the avalanche relaxations.
        let chain = transport_chain(&grid, &params).expect("valid");
        let exner = Exner::new(&grid, params.rho_sand).expect("valid");
        let mut integrator =
            Integrator::new(&grid, chain, exner, params.scheme).expect("flux chain");
        integrator.init(&state).expect("valid state");
        integrator.advance(&mut state, dt).expect("step");
        let start = state.clone();
        group.throughput(Throughput::Elements(grid.cells() as u64));
        group.bench_function(BenchmarkId::from_parameter(label), |b| {
            b.iter_batched_ref(
                || start.clone(),
                |s| integrator.advance(s, dt).expect("step"),
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

fn step_field_3d(c: &mut Criterion) {
    let mut group = c.benchmark_group("step-field-3d");
    let (mature, params, dt) = common::mature_field();
    let state = developed_field(200, 200, 2.0).expect("valid grid");
    assert_eq!(state.grid(), mature.grid(), "the mature field's grid");
    group.sample_size(20);
    bench_step(&mut group, state, &params, dt, "200x200");
    bench_step(&mut group, mature, &params, dt, "mature-200x200");
    group.finish();
}

/// The standard step under a wind along +x, along +y (the field transposed, so the same
/// physics) and at 30° on the developed field: the cost of the frames of a turned wind (fields
/// turned in place on the square grid, copied onto the transposed grid on the other) and of
/// the bubble's slices along an oblique wind; and on the field's grid opened on both axes.
fn step_wind(c: &mut Criterion) {
    let mut group = c.benchmark_group("step-wind");
    let params = StandardParams::default();
    for (nx, ny) in [(256, 256), (512, 64)] {
        let (state, dt, label) = case(nx, ny);
        let across = {
            let grid = Grid::new(
                ny,
                nx,
                1.0,
                1.0,
                BoundaryKind::Periodic,
                BoundaryKind::Periodic,
            )
            .expect("valid grid");
            let h = state.h.t().as_standard_layout().into_owned();
            let ground = state.ground.t().as_standard_layout().into_owned();
            State::from_arrays(&grid, h, ground).expect("valid state")
        };
        group.sample_size(20);
        for (name, state, direction) in [
            ("along-x", state.clone(), 0.0),
            ("along-y", across, std::f64::consts::FRAC_PI_2),
            ("towards-30deg", state, 30f64.to_radians()),
        ] {
            let id = BenchmarkId::new(name, &label);
            bench_step_as(&mut group, id, state, &params, dt, Some(direction));
        }
    }
    // The same field on a grid open on both axes (no influx): the continuations of the shear,
    // the slices from the inlet and beyond the lateral edge, the inflows.
    let (periodic, dt, label) = case(512, 64);
    let open =
        Grid::new(512, 64, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Open).expect("valid grid");
    let on_open = State::from_arrays(&open, periodic.h, periodic.ground).expect("valid state");
    for (name, direction) in [
        ("open-along-x", 0.0),
        ("open-towards-30deg", 30f64.to_radians()),
    ] {
        let id = BenchmarkId::new(name, &label);
        bench_step_as(
            &mut group,
            id,
            on_open.clone(),
            &params,
            dt,
            Some(direction),
        );
    }
    group.finish();
}

/// A complex FFT plan (the columns').
type Plan = std::sync::Arc<dyn rustfft::Fft<f64>>;

/// The transforms of one shear call on an `nx × ny` periodic grid, planned once: `ny` rows
/// forward (real to complex), `nx / 2 + 1` columns forward and, for the two stresses, inverse,
/// then `2 ny` rows back (complex to real).
struct Transforms {
    r2c: std::sync::Arc<dyn realfft::RealToComplex<f64>>,
    c2r: std::sync::Arc<dyn realfft::ComplexToReal<f64>>,
    columns: Option<(Plan, Plan)>,
    rows: Vec<f64>,
    spec: [Vec<num_complex::Complex64>; 2],
    row_c: Vec<num_complex::Complex64>,
    scratch: Vec<num_complex::Complex64>,
    nx: usize,
    ny: usize,
}

impl Transforms {
    fn new(nx: usize, ny: usize) -> Self {
        let mut real = realfft::RealFftPlanner::<f64>::new();
        let (r2c, c2r) = (real.plan_fft_forward(nx), real.plan_fft_inverse(nx));
        let mut scratch = r2c.get_scratch_len().max(c2r.get_scratch_len());
        let columns = (ny > 1).then(|| {
            let mut planner = rustfft::FftPlanner::<f64>::new();
            let pair = (planner.plan_fft_forward(ny), planner.plan_fft_inverse(ny));
            scratch = scratch
                .max(pair.0.get_inplace_scratch_len())
                .max(pair.1.get_inplace_scratch_len());
            pair
        });
        let nk = nx / 2 + 1;
        let zero = num_complex::Complex64::new(0.0, 0.0);
        Transforms {
            r2c,
            c2r,
            columns,
            rows: vec![0.0; nx],
            spec: [vec![zero; nk * ny], vec![zero; nk * ny]],
            row_c: vec![zero; nk],
            scratch: vec![zero; scratch],
            nx,
            ny,
        }
    }

    /// One shear call's transforms of `h` (row-major `ny × nx`) into `out` (the two stresses).
    fn run(&mut self, h: &[f64], out: &mut [Vec<f64>; 2]) {
        let (nx, ny, nk) = (self.nx, self.ny, self.nx / 2 + 1);
        let [spec, spec_y] = &mut self.spec;
        for j in 0..ny {
            self.rows.copy_from_slice(&h[j * nx..(j + 1) * nx]);
            self.r2c
                .process_with_scratch(&mut self.rows, &mut self.row_c, &mut self.scratch)
                .expect("lengths");
            for (m, &c) in self.row_c.iter().enumerate() {
                spec[m * ny + j] = c;
            }
        }
        if let Some((forward, inverse)) = &self.columns {
            forward.process_with_scratch(spec, &mut self.scratch);
            spec_y.copy_from_slice(spec);
            inverse.process_with_scratch(spec, &mut self.scratch);
            inverse.process_with_scratch(spec_y, &mut self.scratch);
        } else {
            spec_y.copy_from_slice(spec);
        }
        for (s, o) in [&*spec, &*spec_y].into_iter().zip(out.iter_mut()) {
            for j in 0..ny {
                for m in 0..nk {
                    self.row_c[m] = s[m * ny + j];
                }
                // A real signal's spectrum: the imaginary parts at 0 and the Nyquist are zero.
                self.row_c[0].im = 0.0;
                if nx % 2 == 0 {
                    self.row_c[nk - 1].im = 0.0;
                }
                self.c2r
                    .process_with_scratch(
                        &mut self.row_c,
                        &mut o[j * nx..(j + 1) * nx],
                        &mut self.scratch,
                    )
                    .expect("lengths");
            }
        }
    }
}

fn step_parts(c: &mut Criterion) {
    let mut group = c.benchmark_group("step-parts");
    let params = StandardParams::default();
    for (nx, ny) in &SIZES[..4] {
        let (mut state, dt, label) = case(*nx, *ny);
        let grid = *state.grid();
        let mut model = standard_model(&grid, &params).expect("valid parameters");
        model.init(&state).expect("valid state");
        model.step(&mut state, dt).expect("step");
        group.throughput(Throughput::Elements(grid.cells() as u64));
        let h: Vec<f64> = state.h.iter().copied().collect();
        let mut fft = Transforms::new(*nx, *ny);
        let mut out = [vec![0.0; h.len()], vec![0.0; h.len()]];
        // Without transfer functions the transforms return the surface times the cell count.
        fft.run(&h, &mut out);
        let n = (nx * ny) as f64;
        let worst = (h.iter().zip(&out[1]))
            .map(|(a, b)| (b / n - a).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "round trip off by {worst} m");
        group.bench_function(BenchmarkId::new("fft", &label), |b| {
            b.iter(|| fft.run(&h, &mut out))
        });
        let mut bubble = Separation::new(&grid, params.separation).expect("valid");
        group.bench_function(BenchmarkId::new("bubble", &label), |b| {
            b.iter(|| {
                bubble
                    .envelope_into(&state.h, &mut state.h_sep, &mut state.bubble)
                    .expect("finite")
            })
        });
        let mut shear = WengFourier::new(&grid, shear_params(&params).expect("valid")).expect("ok");
        group.bench_function(BenchmarkId::new("shear", &label), |b| {
            b.iter(|| {
                shear
                    .shear_into(
                        &state.h_sep,
                        &state.bubble,
                        params.u_star,
                        &mut state.tau_x,
                        &mut state.tau_y,
                    )
                    .expect("finite")
            })
        });
        let mut saltation = Steady2D::new(&grid, params.saltation).expect("valid");
        group.bench_function(BenchmarkId::new("saltation", &label), |b| {
            b.iter(|| saltation.flux_into(&mut state).expect("finite"))
        });
        let mut exner = Exner::new(&grid, params.rho_sand).expect("valid");
        let start = state.clone();
        group.bench_function(BenchmarkId::new("exner", &label), |b| {
            b.iter_batched_ref(
                || start.clone(),
                |s| exner.update(s, dt).expect("update"),
                BatchSize::LargeInput,
            )
        });
        let mut relax = Bouchaud::new(&grid, params.avalanche).expect("valid");
        exner.update(&mut state, dt).expect("update");
        let (h1, ground) = (state.h.clone(), state.ground.clone());
        group.bench_function(BenchmarkId::new("avalanche", &label), |b| {
            b.iter_batched_ref(
                || h1.clone(),
                |h| relax.relax(h, &ground).expect("relaxes"),
                BatchSize::LargeInput,
            )
        });
        let mut stage = Bouchaud::new(&grid, stage_avalanche(&params)).expect("valid");
        group.bench_function(BenchmarkId::new("avalanche-stage", &label), |b| {
            b.iter_batched_ref(
                || h1.clone(),
                |h| stage.relax(h, &ground).expect("relaxes"),
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    step,
    step_no_avalanche,
    step_field_3d,
    step_parts,
    step_wind
);
criterion_main!(benches);
