//! Criterion group `avalanche`: one relaxation call on a developed dune field
//! ([`dunefield::testing::developed_field`]: a dune every 128 cells, 34° slip faces, crests
//! swaying 3 m in 2-D so the faces are oblique), relaxed once, then
//!
//! * `dune-field`: 0.1 m dumped on the brink cell of every row of every dune (4096×1, 512×128);
//! * `dune-field-step`: a thin 1.5 cm layer on the brink and the three cells below it, making
//!   the top of every slip face slightly over-steep (4096×1, 512×64, 512×128, 1024×128);
//! * `standard-step`: the surface the standard model's final avalanche relaxation receives
//!   (the integrator's step of `standard::standard_model`'s chain at dt = min(stable, 2 h),
//!   after one warm-up step) at 512×64 and 1024×128, and at 200×200 with dx = 2 m (the
//!   400 m × 400 m field of `field_3d`);
//! * `mature`: the three surfaces the relaxations of one step receive on `field_3d`'s field after
//!   8 years (`benches/common`: 200×200, dx = 2 m, u* = 0.4 m/s, dt = 7.41 h, after one warm-up
//!   step): the two stage surfaces of the integrator (`200x200-stage1`, `-stage2`) and the
//!   one the final relaxation gets (`200x200-final`), each relaxed with the parameters of the
//!   relaxation that receives it (the stage surfaces at `StandardParams::stage_tolerance`);
//!
//! and the worst case, a freshly dumped pile (`dumped-pile`); the same 4 m block of 16 × 16
//! cells on a 1 m sand bed in grids of 128², 512² and 1024² cells (`local-pile`), with the bed
//! alone (`flat-bed`), to show what the grid's size adds to a fixed amount of work; and, as the
//! unit of a full-grid pass, `stable`: a relaxed surface relaxed again (4096×1, 512×64,
//! 512×128, 1024×128 of the developed field, and the mature 200×200 field), which validates and
//! sweeps the grid once and moves nothing. Setup (copying the surface back) is outside the
//! timed routine via `iter_batched_ref`.

mod common;

use std::sync::{Arc, Mutex};

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use dunefield::avalanche::{AvalancheParams, Bouchaud};
use dunefield::integrator::Integrator;
use dunefield::standard::{
    StandardParams, stage_avalanche, standard_model, step_estimate, transport_chain,
};
use dunefield::surface::{BoundaryKind, Exner, Grid};
use dunefield::testing::developed_field;
use dunefield::{Error, Field, HOUR, Model, State, StepInfo};
use ndarray::Array2;

/// The developed field on `nx × ny`, relaxed once with `params`; then `layer` m of sand is
/// added on each of the `cells` cells from the brink (the top cell of each slip face, found
/// per row as the first cell whose drop to the next is above half the angle) down the face.
fn dune_field(
    nx: usize,
    ny: usize,
    params: AvalancheParams,
    layer: f64,
    cells: usize,
) -> (Grid, Array2<f64>, Array2<f64>) {
    let state = developed_field(nx, ny, 1.0).expect("valid grid");
    let grid = *state.grid();
    let (mut h, ground) = (state.h, state.ground);
    let mut av = Bouchaud::new(&grid, params).expect("valid params");
    av.relax(&mut h, &ground).expect("converges");
    let half = 0.5 * av.tan_repose();
    let drop = |h: &Array2<f64>, j: usize, i: usize| h[[j, i]] - h[[j, (i + 1) % nx]];
    let brinks: Vec<(usize, usize)> = (0..ny)
        .flat_map(|j| (0..nx).map(move |i| (j, i)))
        .filter(|&(j, i)| drop(&h, j, i) > half && drop(&h, j, (i + nx - 1) % nx) <= half)
        .collect();
    for (j, i) in brinks {
        for c in 0..cells {
            h[[j, (i + c) % nx]] += layer;
        }
    }
    (grid, h, ground)
}

/// The surface the final avalanche relaxation of the standard model sees on the developed
/// field: one full step (warm-up), then the integrator's step alone.
fn standard_step(nx: usize, ny: usize, dx: f64) -> (Grid, Array2<f64>, Array2<f64>) {
    let state = developed_field(nx, ny, dx).expect("valid grid");
    let (grid, mut surfaces, ground) = relaxed_surfaces(state, &StandardParams::default(), None);
    (grid, surfaces.pop().expect("final surface"), ground)
}

/// The three surfaces the avalanche relaxations of one standard step at `dt` receive (the two
/// stage surfaces of the integrator, then its result for the final relaxation), after one full
/// step from `state` (warm-up); `dt` by default `min(stable, 2 h)`.
fn relaxed_surfaces(
    mut state: State,
    params: &StandardParams,
    dt: Option<f64>,
) -> (Grid, Vec<Array2<f64>>, Array2<f64>) {
    let grid = *state.grid();
    let mut model = standard_model(&grid, params).expect("valid parameters");
    model.init(&state).expect("valid state");
    let dt = dt.unwrap_or_else(|| model.stable_dt(&state).expect("estimate").min(2.0 * HOUR));
    model.step(&mut state, dt).expect("step");
    let chain = transport_chain(&grid, params).expect("valid");
    let exner = Exner::new(&grid, params.rho_sand).expect("valid");
    let seen = Arc::new(Mutex::new(Vec::new()));
    let stage_relaxation = Recorded {
        inner: Bouchaud::new(&grid, stage_avalanche(params)).expect("valid"),
        seen: Arc::clone(&seen),
    };
    let mut integrator = Integrator::new(&grid, chain, exner, params.scheme)
        .expect("valid chain")
        .with_estimate(step_estimate(&grid, params).expect("valid"))
        .with_stage_relaxation(Box::new(stage_relaxation));
    integrator.init(&state).expect("valid state");
    integrator.step(&mut state, dt).expect("step");
    let mut surfaces = std::mem::take(&mut *seen.lock().expect("not poisoned"));
    surfaces.push(state.h);
    (grid, surfaces, state.ground)
}

/// A stage relaxation that keeps a copy of each surface it receives.
struct Recorded {
    inner: Bouchaud,
    seen: Arc<Mutex<Vec<Array2<f64>>>>,
}

impl Model for Recorded {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn role(&self) -> dunefield::Role {
        self.inner.role()
    }
    fn reads(&self) -> &[Field] {
        self.inner.reads()
    }
    fn writes(&self) -> &[Field] {
        self.inner.writes()
    }
    fn init(&mut self, state: &State) -> Result<(), Error> {
        self.inner.init(state)
    }
    fn step(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
        self.seen
            .lock()
            .expect("not poisoned")
            .push(state.h.clone());
        self.inner.step(state, dt)
    }
}

fn bench_relax(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    case: &str,
    size: &str,
    params: AvalancheParams,
    (grid, h0, ground): (Grid, Array2<f64>, Array2<f64>),
) {
    let mut av = Bouchaud::new(&grid, params).expect("valid params");
    // The work of one call (`RelaxInfo`) and a hash of the relaxed surface's bits (FNV-1a, to
    // show that a change is bit-identical), printed once per case, also for cases the filter
    // leaves out (their surfaces are made anyway).
    let mut h = h0.clone();
    let info = av.relax(&mut h, &ground).expect("converges");
    let hash = h.iter().fold(0xcbf2_9ce4_8422_2325u64, |a, v| {
        (a ^ v.to_bits()).wrapping_mul(0x0100_0000_01b3)
    });
    eprintln!(
        "{case}/{size}: rounds {} topples {} cells changed {} max slope {:.6} h {hash:016x}",
        info.iterations, info.topples, info.cells_changed, info.max_slope
    );
    c.throughput(Throughput::Elements(grid.cells() as u64));
    c.bench_function(BenchmarkId::new(case, size), |b| {
        b.iter_batched_ref(
            || h0.clone(),
            |h| av.relax(h, &ground).expect("converges"),
            BatchSize::LargeInput,
        )
    });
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
            ("dune-field-step", 0.015, 4, 512, 64),
            ("dune-field-step", 0.015, 4, 512, 128),
            ("dune-field-step", 0.015, 4, 1024, 128),
        ] {
            bench_relax(
                &mut group,
                &format!("{case}{label}"),
                &format!("{nx}x{ny}"),
                params,
                dune_field(nx, ny, params, layer, cells),
            );
        }
        // Worst case: a freshly dumped 20 m column (1-D) / 10 m column (2-D) on a bare floor.
        for &(nx, ny, height) in &[(4096usize, 1usize, 20.0), (512, 128, 10.0)] {
            let grid = Grid::new(nx, ny, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Open)
                .expect("valid grid");
            let mut h0 = Array2::zeros(grid.shape());
            h0[[ny / 2, nx / 2]] = height;
            bench_relax(
                &mut group,
                &format!("dumped-pile{label}"),
                &format!("{nx}x{ny}"),
                params,
                (grid, h0, Array2::zeros(grid.shape())),
            );
        }
    }
    // Cost against the grid at fixed work: the same 4 m block of 16 × 16 cells dumped on a 1 m
    // sand bed in the middle of ever larger grids (`local-pile`: the same rounds, topples and
    // cells changed on every grid), and the bed alone (`flat-bed`: the full-grid pass, nothing
    // moves). The difference of the two is the work of the avalanche, which should not grow
    // with the grid.
    for n in [128usize, 512, 1024] {
        let grid = Grid::new(
            n,
            n,
            1.0,
            1.0,
            BoundaryKind::Periodic,
            BoundaryKind::Periodic,
        )
        .expect("valid grid");
        let bed = Array2::from_elem(grid.shape(), 1.0);
        let mut pile = bed.clone();
        for j in n / 2 - 8..n / 2 + 8 {
            for i in n / 2 - 8..n / 2 + 8 {
                pile[[j, i]] += 4.0;
            }
        }
        let ground = Array2::zeros(grid.shape());
        let params = AvalancheParams::default();
        let size = format!("{n}x{n}");
        bench_relax(
            &mut group,
            "local-pile",
            &size,
            params,
            (grid, pile, ground.clone()),
        );
        bench_relax(&mut group, "flat-bed", &size, params, (grid, bed, ground));
    }
    // The price of one full-grid pass: the relaxed developed field relaxed again (validation
    // and the detection sweep, nothing moves; the call returns it bit-identical), the unit in
    // which the cases above and below are measured against the grid.
    for (nx, ny) in [(4096usize, 1usize), (512, 64), (512, 128), (1024, 128)] {
        let params = AvalancheParams::default();
        bench_relax(
            &mut group,
            "stable",
            &format!("{nx}x{ny}"),
            params,
            dune_field(nx, ny, params, 0.0, 0),
        );
    }
    // 200×200 at dx = 2 m: the 400 m × 400 m field of `field_3d`.
    for (nx, ny, dx) in [(512usize, 64usize, 1.0), (1024, 128, 1.0), (200, 200, 2.0)] {
        bench_relax(
            &mut group,
            "standard-step",
            &format!("{nx}x{ny}"),
            AvalancheParams::default(),
            standard_step(nx, ny, dx),
        );
    }
    // The mature field of `field_3d`: the surfaces of one standard step (stage 1, stage 2, final).
    let (state, params, dt) = common::mature_field();
    let (grid, surfaces, ground) = relaxed_surfaces(state, &params, Some(dt));
    // Each surface with the parameters of the relaxation that receives it.
    let (stage, last) = (stage_avalanche(&params), params.avalanche);
    let cases = [("stage1", stage), ("stage2", stage), ("final", last)];
    let surfaces_final = surfaces.last().expect("final surface").clone();
    for ((label, relaxation), h0) in cases.into_iter().zip(surfaces) {
        bench_relax(
            &mut group,
            "mature",
            &format!("200x200-{label}"),
            relaxation,
            (grid, h0, ground.clone()),
        );
    }
    // The same unit on `field_3d`'s field: its final surface, relaxed, relaxed again.
    let mut h = surfaces_final;
    Bouchaud::new(&grid, last)
        .expect("valid params")
        .relax(&mut h, &ground)
        .expect("converges");
    bench_relax(&mut group, "stable", "200x200", last, (grid, h, ground));
    group.finish();
}

criterion_group!(benches, avalanche);
criterion_main!(benches);
