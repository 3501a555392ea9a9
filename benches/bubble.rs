//! Criterion group `bubble`: the separation envelope of a developed transverse-dune field.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use dunefield::bubble::{Separation, SeparationParams};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::{Dune, dune_field};

/// Dunes 3–7 m high every 128 m (windward ~6°, brink slope 0.3 of the mean, 34° slip faces),
/// with sinuous crests in 2-D.
fn field(nx: usize, ny: usize) -> dunefield::State {
    let grid = Grid::new(
        nx,
        ny,
        1.0,
        1.0,
        BoundaryKind::Periodic,
        BoundaryKind::Periodic,
    )
    .expect("valid grid");
    let dunes: Vec<Dune> = (0..nx / 128)
        .map(|k| Dune {
            crest_x: 128.0 * k as f64 + 90.0,
            height: 3.0 + 4.0 * ((k * 7919) % 11) as f64 / 10.0,
            windward_slope: 0.1,
            crest_slope_fraction: 0.3,
            lee_angle_deg: 34.0,
            sway: if ny > 1 { 3.0 } else { 0.0 },
        })
        .collect();
    dune_field(&grid, 2.0, &dunes).expect("valid dunes")
}

fn bubble(c: &mut Criterion) {
    let mut group = c.benchmark_group("bubble");
    for &(nx, ny) in &[(4096usize, 1usize), (512, 128)] {
        let mut state = field(nx, ny);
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
