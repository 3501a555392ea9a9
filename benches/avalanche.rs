//! Criterion group `avalanche`: one relaxation call on a developed dune field (a few slip faces
//! at the angle of repose receiving the sand of one step over their brinks) at 4096×1 and
//! 512×128 — `dune-field` (0.1 m dumped on each brink cell) and `dune-field-step` (the
//! per-step situation: a thin 1.5 cm layer on the brink and the three cells below it, making
//! the top of every slip face slightly over-steep) — and the worst case, a freshly dumped pile.
//! Setup (copying the surface back) is outside the timed routine via `iter_batched`.

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use dunefield::avalanche::{AvalancheParams, Bouchaud};
use dunefield::surface::{BoundaryKind, Grid};
use ndarray::Array2;

/// Transverse dunes every `spacing` m along x: a 10° stoss slope and a slip face at the angle,
/// relaxed once; then `layer` m of sand is added on each of the `cells` cells from the brink
/// down the slip face (the deposit of one step).
fn dune_field(
    nx: usize,
    ny: usize,
    spacing: usize,
    params: AvalancheParams,
    layer: f64,
    cells: usize,
) -> (Grid, Array2<f64>) {
    let grid = Grid::new(
        nx,
        ny,
        1.0,
        1.0,
        BoundaryKind::Periodic,
        BoundaryKind::Periodic,
    )
    .expect("valid grid");
    let t10 = 10f64.to_radians().tan();
    let t = 34f64.to_radians().tan();
    let stoss = (spacing as f64 * 0.7) as usize;
    let mut h = Array2::from_shape_fn(grid.shape(), |(j, i)| {
        let x = (i % spacing) as f64;
        let wobble = 1.0 + 0.1 * (j as f64 * 0.2).sin();
        let crest = stoss as f64 * t10 * wobble;
        let z = if x <= stoss as f64 {
            x * t10 * wobble
        } else {
            crest - (x - stoss as f64) * t
        };
        1.0 + z.max(0.0)
    });
    let ground = Array2::zeros(grid.shape());
    let mut av = Bouchaud::new(&grid, params).expect("valid params");
    av.relax(&mut h, &ground).expect("converges");
    for j in 0..ny {
        for d in 0..nx / spacing {
            for c in 0..cells {
                h[[j, d * spacing + stoss + c]] += layer;
            }
        }
    }
    (grid, h)
}

fn avalanche(c: &mut Criterion) {
    let mut group = c.benchmark_group("avalanche");
    for (label, relaxed) in [("", 34.0), ("-hysteresis33", 33.0)] {
        let params = AvalancheParams {
            relaxed_angle_deg: relaxed,
            ..Default::default()
        };
        for (case, layer, cells, nx, ny) in [
            ("dune-field", 0.1, 1, 4096usize, 1usize),
            ("dune-field", 0.1, 1, 512, 128),
            ("dune-field-step", 0.015, 4, 4096, 1),
            ("dune-field-step", 0.015, 4, 512, 128),
        ] {
            let (grid, h0) = dune_field(nx, ny, 128, params, layer, cells);
            let ground = Array2::zeros(grid.shape());
            let mut av = Bouchaud::new(&grid, params).expect("valid params");
            group.throughput(Throughput::Elements(grid.cells() as u64));
            group.bench_function(
                BenchmarkId::new(format!("{case}{label}"), format!("{nx}x{ny}")),
                |b| {
                    b.iter_batched_ref(
                        || h0.clone(),
                        |h| av.relax(h, &ground).expect("converges"),
                        BatchSize::LargeInput,
                    )
                },
            );
        }
        // Worst case: a freshly dumped 20 m column (1-D) / 10 m column (2-D) on a bare floor.
        for &(nx, ny, height) in &[(4096usize, 1usize, 20.0), (512, 128, 10.0)] {
            let grid = Grid::new(nx, ny, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Open)
                .expect("valid grid");
            let mut h0 = Array2::zeros(grid.shape());
            h0[[ny / 2, nx / 2]] = height;
            let ground = Array2::zeros(grid.shape());
            let mut av = Bouchaud::new(&grid, params).expect("valid params");
            group.throughput(Throughput::Elements(grid.cells() as u64));
            group.bench_function(
                BenchmarkId::new(format!("dumped-pile{label}"), format!("{nx}x{ny}")),
                |b| {
                    b.iter_batched_ref(
                        || h0.clone(),
                        |h| av.relax(h, &ground).expect("converges"),
                        BatchSize::LargeInput,
                    )
                },
            );
        }
    }
    group.finish();
}

criterion_group!(benches, avalanche);
criterion_main!(benches);
