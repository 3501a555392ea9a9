//! Criterion group `saltation`: `Steady2D::flux_into` over a field of smooth hills with a
//! lateral shear component and a few bubbles, periodic in x (the converged-inlet iteration
//! included) and in y; and over the developed dune field of `testing::developed_field` at the
//! 200×200 cells (dx = 2 m, u* = 0.4 m/s) of `field_3d`, with its bubbles and shear stress from
//! one pass of the standard chain's `Separation` and `WengFourier` under that wind.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use dunefield::bubble::Separation;
use dunefield::saltation::{SaltationParams, Steady2D};
use dunefield::shear::WengFourier;
use dunefield::standard::{StandardParams, shear_params};
use dunefield::surface::{BoundaryKind, Grid, Wind};
use dunefield::testing::developed_field;
use dunefield::{Model, State};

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
    // The developed field of `field_3d`: 400 m × 400 m at dx = 2 m, u* = 0.4 m/s.
    let params = StandardParams {
        u_star: 0.4,
        ..StandardParams::default()
    };
    let mut state = developed_field(200, 200, 2.0).expect("valid grid");
    // The wind the shear is computed for (the developed field itself is calm).
    state.wind = Wind::along_x(params.u_star).expect("valid wind");
    let grid = *state.grid();
    let mut bubble = Separation::new(&grid, params.separation).expect("valid params");
    let mut shear =
        WengFourier::new(&grid, shear_params(&params).expect("valid")).expect("valid params");
    bubble.step(&mut state, 0.0).expect("bubble");
    shear.step(&mut state, 0.0).expect("shear");
    let mut salt = Steady2D::new(&grid, params.saltation).expect("valid params");
    salt.flux_into(&mut state).expect("converges");
    group.throughput(Throughput::Elements(grid.cells() as u64));
    group.bench_function(BenchmarkId::from_parameter("developed-200x200"), |b| {
        b.iter(|| salt.flux_into(&mut state).expect("converges"))
    });
    group.finish();
}

criterion_group!(benches, saltation);
criterion_main!(benches);
