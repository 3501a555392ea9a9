//! Criterion group `step`: one step of the standard chain (integrator with bubble, shear,
//! saltation and surface update; avalanches) at a fixed step on a developed dune field.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use dunefield::HOUR;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::testing::developed_field;

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("step");
    group.sample_size(10);
    for &(nx, ny) in &[(256usize, 8usize), (4096, 1), (512, 64), (1024, 128)] {
        let mut state = developed_field(nx, ny, 1.0).expect("valid grid");
        let grid = *state.grid();
        let mut model = standard_model(&grid, &StandardParams::default()).expect("defaults");
        model.init(&state).expect("valid state");
        let dt = model.stable_dt(&state).expect("estimate").min(2.0 * HOUR);
        // One step first, so the field has bubbles and fluxes and scratch is warm.
        model.step(&mut state, dt).expect("step");
        group.throughput(Throughput::Elements(grid.cells() as u64));
        group.bench_function(BenchmarkId::from_parameter(format!("{nx}x{ny}")), |b| {
            b.iter(|| model.step(&mut state, dt).expect("step"))
        });
    }
    group.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
