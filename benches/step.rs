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
//! * `step-field-3d`: the `step` chain on the grid of issue 10's periodic 3-D field (200 × 200
//!   cells, dx = 2 m, u* = 0.4 m/s) at the step that run takes (the standard estimate, 7.41 h),
//!   on the developed field of [`developed_field`] at that spacing (`200x200`), and on the
//!   field of that run itself after 8.0 years (`mature-200x200`: `field_3d --setup periodic
//!   --years 8`, its `snapshot_4_h.npy`, stored in `benches/data/`; three full-width slip faces
//!   and small dunes between them, over flat ground at 0); the state evolves.
mod common;

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use dunefield::HOUR;
use dunefield::bubble::Separation;
use dunefield::integrator::Integrator;
use dunefield::saltation::Steady2D;
use dunefield::shear::WengFourier;
use dunefield::standard::{StandardParams, shear_params, standard_model, step_estimate};
use dunefield::surface::Exner;
use dunefield::testing::developed_field;
use dunefield::{Model, State};

/// The grids of the comparison, then the 1-D field and the large 2-D one.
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
    mut state: State,
    params: &StandardParams,
    dt: f64,
    label: &str,
) {
    let grid = *state.grid();
    let mut model = standard_model(&grid, params).expect("valid parameters");
    model.init(&state).expect("valid state");
    model.step(&mut state, dt).expect("step");
    group.throughput(Throughput::Elements(grid.cells() as u64));
    group.bench_function(BenchmarkId::from_parameter(label), |b| {
        b.iter(|| model.step(&mut state, dt).expect("step"))
    });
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
        let chain: Vec<Box<dyn Model>> = vec![
            Box::new(Separation::new(&grid, params.separation).expect("valid")),
            Box::new(
                WengFourier::new(&grid, shear_params(&params).expect("valid")).expect("valid"),
            ),
            Box::new(Steady2D::new(&grid, params.saltation).expect("valid")),
        ];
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

criterion_group!(benches, step, step_no_avalanche, step_field_3d);
criterion_main!(benches);
