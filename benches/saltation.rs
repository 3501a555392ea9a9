//! Criterion group `saltation`: `Steady2D::flux_into` over a field of smooth hills with a
//! lateral shear component and a few bubbles, periodic in x (the converged-inlet iteration
//! included) and in y.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use dunefield::State;
use dunefield::saltation::{SaltationParams, Steady2D};
use dunefield::surface::{BoundaryKind, Grid};

fn saltation(c: &mut Criterion) {
    let mut group = c.benchmark_group("saltation");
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
        let mut state = State::flat(&grid, 1.0).expect("valid depth");
        let tau0 = 1.225 * 0.45 * 0.45;
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = (i as f64 * 0.05, j as f64 * 0.1);
                state.h[[j, i]] += 0.5 * (1.0 + x.sin() * y.cos());
                state.tau_x[[j, i]] = tau0 * (1.0 + 0.3 * (x + 0.3).cos() * y.cos());
                state.tau_y[[j, i]] = if ny > 1 {
                    -0.1 * tau0 * x.cos() * y.sin()
                } else {
                    0.0
                };
                state.bubble[[j, i]] = i % 256 == 200;
            }
        }
        let mut salt = Steady2D::new(&grid, SaltationParams::default()).expect("valid params");
        salt.flux_into(&mut state).expect("converges");
        group.throughput(Throughput::Elements(grid.cells() as u64));
        group.bench_function(BenchmarkId::from_parameter(format!("{nx}x{ny}")), |b| {
            b.iter(|| salt.flux_into(&mut state).expect("converges"))
        });
    }
    group.finish();
}

criterion_group!(benches, saltation);
criterion_main!(benches);
