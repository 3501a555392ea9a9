//! Criterion group `bubble`: the separation envelope of a developed transverse-dune field.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use dunefield::bubble::{Separation, SeparationParams};
use dunefield::testing::developed_field;

fn bubble(c: &mut Criterion) {
    let mut group = c.benchmark_group("bubble");
    for &(nx, ny) in &[(4096usize, 1usize), (512, 128)] {
        let mut state = developed_field(nx, ny, 1.0).expect("valid grid");
        let grid = *state.grid();
        let mut sep = Separation::new(&grid, SeparationParams::default()).expect("valid params");
        let n = sep
            .envelope_into(&state.h, &mut state.h_sep, &mut state.bubble)
            .expect("dune field");
        assert_eq!(n, ny * (nx / 128), "one bubble per dune and row");
        assert_eq!(sep.unattached(), 0);
        group.throughput(Throughput::Elements(grid.cells() as u64));
        group.bench_function(BenchmarkId::from_parameter(format!("{nx}x{ny}")), |b| {
            b.iter(|| {
                sep.envelope_into(&state.h, &mut state.h_sep, &mut state.bubble)
                    .expect("dune field")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bubble);
criterion_main!(benches);
