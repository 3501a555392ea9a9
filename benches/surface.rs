//! Criterion group `surface`: the surface update (Exner) on random face fluxes.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use dunefield::State;
use dunefield::surface::{BoundaryKind, Exner, Grid, RHO_SAND};

fn surface(c: &mut Criterion) {
    let mut group = c.benchmark_group("surface");
    for &(nx, ny) in &[(4096usize, 1usize), (512, 128), (1024, 256)] {
        let grid = Grid::new(
            nx,
            ny,
            1.0,
            1.0,
            BoundaryKind::Periodic,
            BoundaryKind::Periodic,
        )
        .expect("valid grid");
        let mut state = State::flat(&grid, 2.0).expect("valid depth");
        // A smooth flux field that converges and diverges, none of it limited.
        for ((j, i), q) in state.qx.indexed_iter_mut() {
            *q = 0.02 * (1.0 + 0.5 * ((i as f64) * 0.05).sin() * ((j as f64) * 0.1).cos());
        }
        let mut exner = Exner::new(&grid, RHO_SAND).expect("valid density");
        group.throughput(Throughput::Elements(grid.cells() as u64));
        group.bench_function(BenchmarkId::from_parameter(format!("{nx}x{ny}")), |b| {
            b.iter(|| exner.update(&mut state, 1.0).expect("finite fluxes"))
        });
    }
    group.finish();
}

criterion_group!(benches, surface);
criterion_main!(benches);
