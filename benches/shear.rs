//! Criterion group `shear`: `WengFourier::shear_into` on a field of Gaussian hills.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use dunefield::State;
use dunefield::shear::{ShearParams, WengFourier};
use dunefield::surface::{BoundaryKind, Grid};

fn shear(c: &mut Criterion) {
    let mut group = c.benchmark_group("shear");
    for &(nx, ny) in &[
        (256usize, 1usize),
        (4096, 1),
        (256, 64),
        (512, 128),
        (1024, 256),
    ] {
        for (label, kind) in [
            ("periodic", BoundaryKind::Periodic),
            ("open", BoundaryKind::Open),
        ] {
            let grid = Grid::new(nx, ny, 1.0, 1.0, kind, kind).expect("valid grid");
            let mut state = State::flat(&grid, 1.0)
                .expect("valid depth")
                .with_random_hills(nx * ny / 2000 + 3, 3.0, 12.0, 7)
                .expect("valid hills");
            let mut model = WengFourier::new(&grid, ShearParams::default()).expect("valid");
            group.throughput(Throughput::Elements(grid.cells() as u64));
            group.bench_function(BenchmarkId::new(label, format!("{nx}x{ny}")), |b| {
                b.iter(|| {
                    model
                        .shear_into(
                            &state.h_sep,
                            &state.bubble,
                            0.45,
                            &mut state.tau_x,
                            &mut state.tau_y,
                        )
                        .expect("finite surface")
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, shear);
criterion_main!(benches);
