//! Three-dimensional fields under the full standard step (bubble, 2-D shear with τx and τy,
//! lateral saltation, 2-D avalanches, in SSP-RK3): translational invariance is preserved, sand
//! leaving through open lateral edges is accounted for exactly, and the mirror symmetry about
//! the field's centre line is kept.

use dunefield::integrator::Integrator;
use dunefield::shear::WengFourier;
use dunefield::standard::{
    StandardParams, shear_params, standard_model, step_estimate, transport_chain,
};
use dunefield::surface::{BoundaryKind, Exner, Grid, RHO_SAND};
use dunefield::testing::{Dune, dune_field};
use dunefield::{State, Stepper};
use ndarray::{Array2, ArrayRef2};

/// Steps of each run: enough for the flux, the bubbles and the avalanches of a developed field
/// to act several times (each step is three chain evaluations and four relaxations).
const STEPS: usize = 5;

/// Two transverse dunes (2.5 m and 1.5 m high, 34° slip faces, so the separation bubble and
/// the avalanches act from the first step) on a 1 m bed, periodic in x.
fn dunes(sway: f64) -> [Dune; 2] {
    let dune = |crest_x, height| Dune {
        crest_x,
        height,
        windward_slope: 0.12,
        crest_slope_fraction: 0.3,
        lee_angle_deg: 34.0,
        sway,
    };
    [dune(40.0, 2.5), dune(100.0, 1.5)]
}

fn grid(y: BoundaryKind) -> Grid {
    Grid::new(64, 12, 2.0, 2.0, BoundaryKind::Periodic, y).unwrap()
}

fn model(grid: &Grid, state: &State) -> (Stepper, f64) {
    let mut model = standard_model(grid, &StandardParams::default()).unwrap();
    model.init(state).unwrap();
    let dt = model.stable_dt(state).unwrap();
    (model, dt)
}

/// The standard model's transport alone: the same SSP-RK3 integrator over bubble → shear →
/// saltation with the surface update, at the same step, but with no avalanche relaxation
/// (neither of the stages nor of the result).
fn transport(grid: &Grid, state: &State) -> (Stepper, f64) {
    let params = StandardParams::default();
    let chain = transport_chain(grid, &params).unwrap();
    let exner = Exner::new(grid, params.rho_sand).unwrap();
    let integrator = Integrator::new(grid, chain, exner, params.scheme)
        .unwrap()
        .with_estimate(step_estimate(grid, &params).unwrap());
    let mut model = Stepper::new().with(integrator);
    model.init(state).unwrap();
    let dt = model.stable_dt(state).unwrap();
    (model, dt)
}

/// Which chain a symmetry test runs.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Chain {
    /// [`transport`]: no avalanches.
    Transport,
    /// The full standard step.
    Full,
}

fn build(chain: Chain, grid: &Grid, state: &State) -> (Stepper, f64) {
    match chain {
        Chain::Transport => transport(grid, state),
        Chain::Full => model(grid, state),
    }
}

/// Largest `|a[[j, i]] − b(j, i)|` over the field.
fn max_diff(a: &ArrayRef2<f64>, b: impl Fn(usize, usize) -> f64) -> f64 {
    a.indexed_iter()
        .map(|((j, i), &v)| (v - b(j, i)).abs())
        .fold(0.0, f64::max)
}

/// Translational invariance: a field that does not depend on y (straight transverse crests) is
/// mapped by a step to a field that does not depend on y, on a periodic and on an open y axis.
/// In exact arithmetic every row stays identical: the bubble and the saltation march are per
/// row on identical rows; the shear of a y-independent envelope has only ky = 0 modes, so
/// τy = 0 (its kernel ∝ kx ky) and τx is the same in each row — on an open y axis because the
/// continuation into the lateral pad is the lateral mean row, itself y-independent; with τy = 0
/// and no lateral slope the grains move along x only; and an avalanche of identical rows has no
/// reason to move sand sideways.
///
/// In floating point the y transforms of identical columns leave round-off (~1e-16 relative) at
/// ky ≠ 0. Rows agree to 1e-12 m in h after 5 steps (about 2000 ulps of a 3.5 m surface),
/// 1e-12 τ0 in τ, 1e-12 kg m⁻¹ s⁻¹ in q, and the bubble masks are identical — a threshold of the
/// bubble decided differently in one row would show as millimetres. Measured: **transport**
/// (bubble, shear, saltation, surface update in SSP-RK3, no avalanches) 0 with periodic y,
/// 3.1e-14 m with open y; the **full step** (with the 2-D avalanche relaxation of the stages
/// and of the result) 0 with periodic y, 1.9e-14 m with open y (3.0e-15 Pa in τx). The
/// relaxation plans every move of a round from the same iterate and applies them together,
/// with the same arithmetic in every row, so identical rows stay identical; the earlier
/// index-ordered toppling made rows differ by 2.7e-5 m here.
#[test]
fn a_field_uniform_in_y_stays_uniform_in_y() {
    let tau0 = 1.225 * 0.45 * 0.45;
    for chain in [Chain::Transport, Chain::Full] {
        let (tol_h, tol_tau, tol_q) = (1e-12, 1e-12 * tau0, 1e-12);
        for y in [BoundaryKind::Periodic, BoundaryKind::Open] {
            let grid = grid(y);
            let mut state = dune_field(&grid, 1.0, &dunes(0.0)).unwrap();
            // The initial field is exactly uniform in y.
            assert_eq!(max_diff(&state.h, |_, i| state.h[[0, i]]), 0.0);
            let (mut model, dt) = build(chain, &grid, &state);
            let h0 = state.h.clone();
            for _ in 0..STEPS {
                model.step(&mut state, dt).unwrap();
            }
            let dh = max_diff(&state.h, |_, i| state.h[[0, i]]);
            let dtx = max_diff(&state.tau_x, |_, i| state.tau_x[[0, i]]);
            let ty = max_diff(&state.tau_y, |_, _| 0.0);
            let dqx = max_diff(&state.qx, |_, i| state.qx[[0, i]]);
            let qy = max_diff(&state.qy, |_, _| 0.0);
            let moved = max_diff(&state.h, |j, i| h0[[j, i]]);
            let bubbles = state.bubble.iter().filter(|&&b| b).count();
            eprintln!(
                "{chain:?}, {y:?} y: rows differ by {dh:.1e} m in h (moved {moved:.2} m), {dtx:.1e} Pa in τx, |τy| ≤ {ty:.1e} Pa, {dqx:.1e} in qx, |qy| ≤ {qy:.1e} kg/m/s; {bubbles} bubble cells"
            );
            // The step did something: the dunes moved and have bubbles in every row.
            assert!(moved > 0.05, "{chain:?}, {y:?}: the surface hardly changed");
            assert!(
                bubbles >= 2 * grid.ny(),
                "{chain:?}, {y:?}: {bubbles} bubble cells"
            );
            assert!(dh <= tol_h, "{chain:?}, {y:?}: rows of h differ by {dh} m");
            assert!(
                dtx <= tol_tau,
                "{chain:?}, {y:?}: rows of τx differ by {dtx} Pa"
            );
            assert!(ty <= tol_tau, "{chain:?}, {y:?}: |τy| = {ty} Pa");
            assert!(dqx <= tol_q, "{chain:?}, {y:?}: rows of qx differ by {dqx}");
            assert!(qy <= tol_q, "{chain:?}, {y:?}: |qy| = {qy} kg/m/s");
            for j in 1..grid.ny() {
                assert_eq!(
                    state.bubble.row(j),
                    state.bubble.row(0),
                    "{chain:?}, {y:?}: row {j}"
                );
            }
        }
    }
}

/// The shear of a y-independent surface on an open (padded) y axis is the shear of its profile
/// on a single row (which is never padded in y): the lateral continuation adds no lateral
/// structure, so transverse crests are not seen by the wind as ending at the open edges.
#[test]
fn an_open_y_axis_sees_a_y_independent_surface_as_its_profile() {
    let params = StandardParams::default();
    let shear = shear_params(&params).unwrap();
    let tau0 = shear.rho_air * params.u_star * params.u_star;
    let state = dune_field(&grid(BoundaryKind::Open), 1.0, &dunes(0.0)).unwrap();
    let grid = *state.grid();
    let profile = Grid::profile(grid.nx(), grid.dx(), BoundaryKind::Periodic).unwrap();
    let stress = |g: &Grid, h: &Array2<f64>| {
        let mut w = WengFourier::new(g, shear).unwrap();
        let bubble = Array2::from_elem(g.shape(), false);
        let (mut tx, mut ty) = (Array2::zeros(g.shape()), Array2::zeros(g.shape()));
        w.shear_into(h, &bubble, params.u_star, &mut tx, &mut ty)
            .unwrap();
        (tx, ty)
    };
    let (tx, ty) = stress(&grid, &state.h);
    let (px, _) = stress(&profile, &state.h.slice(ndarray::s![0..1, ..]).to_owned());
    let d = max_diff(&tx, |_, i| px[[0, i]]);
    let perturbation = max_diff(&px, |_, _| tau0);
    let lateral = max_diff(&ty, |_, _| 0.0);
    eprintln!(
        "τx differs from the profile's by {d:.1e} Pa (perturbation {perturbation:.2} Pa); |τy| ≤ {lateral:.1e} Pa"
    );
    assert!(
        perturbation > 0.1 * tau0,
        "the dunes hardly perturb the wind"
    );
    assert!(d <= 1e-12 * tau0, "τx differs from the profile's by {d} Pa");
    assert!(lateral <= 1e-12 * tau0, "|τy| = {lateral} Pa");
}

/// Open lateral edges: over each step the sand volume changes by exactly minus the volume that
/// crossed the two open y edges, summed here from the applied edge-face fluxes
/// (`Σ_i (qy[ny, i] − qy[0, i]) dx dt / ρsand`), with x periodic so nothing else crosses a
/// boundary; nothing enters through an open y edge, and avalanches do not cross
/// it. The field's two dunes have sinuous crests that run into both edges, so their flanks
/// steer sand out laterally: the test asserts that sand does leave.
#[test]
fn open_lateral_edges_lose_exactly_the_lateral_outflux() {
    let grid = grid(BoundaryKind::Open);
    let mut state = dune_field(&grid, 1.0, &dunes(6.0)).unwrap();
    let (mut model, dt) = model(&grid, &state);
    let (ny, nx) = grid.shape();
    let v_total = state.sand_volume();
    let mut total_out = 0.0;
    for step in 0..STEPS {
        let before = state.sand_volume();
        let info = model.step(&mut state, dt).unwrap();
        let after = state.sand_volume();
        let mut out = 0.0;
        for i in 0..nx {
            let (low, high) = (state.qy[[0, i]], state.qy[[ny, i]]);
            assert!(
                low <= 0.0 && high >= 0.0,
                "step {step}: sand enters through an open y edge at column {i} ({low}, {high})"
            );
            out += (high - low) * grid.dx() * dt / RHO_SAND;
        }
        let err = (after - before) + out;
        eprintln!(
            "step {step}: ΔV = {:.6e} m³, lateral outflux {out:.6e} m³, ledger out {:.6e} m³, |ΔV + out| = {:.1e} m³ ({:.1e} V)",
            after - before,
            info.ledger.volume_out,
            err.abs(),
            err.abs() / v_total
        );
        assert!(
            err.abs() <= 1e-12 * v_total,
            "step {step}: ΔV = {} m³ but the lateral outflux was {out} m³",
            after - before
        );
        assert_eq!(info.ledger.volume_in, 0.0, "step {step}");
        assert!(
            (info.ledger.volume_out - out).abs() <= 1e-12 * v_total,
            "step {step}: ledger {} m³, faces {out} m³",
            info.ledger.volume_out
        );
        total_out += out;
    }
    // Sand left: more than a part in a million of the volume over the run.
    assert!(
        total_out > 1e-6 * v_total,
        "only {total_out} m³ of {v_total} m³ left"
    );
}

/// A field symmetric about y = Ly/2 (row `j` equal to row `ny − 1 − j`): dunes whose crests
/// bulge downwind at the centre line, `crest(y) = x0 + A cos(2π (y − Ly/2) / Ly)`.
fn symmetric_field(grid: &Grid) -> State {
    let (ny, nx) = grid.shape();
    let ly = grid.length_y();
    let mut h = Array2::zeros((ny, nx));
    for j in 0..ny.div_ceil(2) {
        let bulge = (2.0 * std::f64::consts::PI * (grid.y(j) - 0.5 * ly) / ly).cos();
        for i in 0..nx {
            let top = dunes(0.0)
                .iter()
                .map(|d| {
                    let crest = d.crest_x + 6.0 * bulge;
                    let lw = d.height / d.windward_slope;
                    d.profile((grid.x(i) - crest + lw).rem_euclid(grid.length_x()) - lw)
                })
                .fold(0.0, f64::max);
            h[[j, i]] = 1.0 + top;
            h[[ny - 1 - j, i]] = 1.0 + top;
        }
    }
    State::from_arrays(grid, h, Array2::zeros((ny, nx))).unwrap()
}

/// Mirror symmetry about y = Ly/2, periodic and open y. Every equation of the model is
/// invariant under y → Ly − y (τy and qy change sign, the rest is unchanged), so in exact
/// arithmetic a symmetric surface stays symmetric.
///
/// The scheme is not exactly mirror-symmetric in floating point: the y transforms of the shear
/// sum `j` and `ny − 1 − j` in different orders (~1e-16 relative) and the lateral saltation
/// column solve runs in increasing `j`. (The avalanche relaxation is mirror-symmetric by
/// construction: it pairs S with N in every sum.) Measured over 5 steps: transport alone (no
/// avalanches) 1.7e-14 m (periodic y) and 2.0e-14 m (open y) in h; the full step 2.2e-14 m
/// (periodic y) and 1.3e-14 m (open y) — before the relaxation was order-independent, 7.7e-8 m
/// with periodic y. Tolerances, both chains: 1e-10 m and 1e-10 τ0.
#[test]
fn a_mirror_symmetric_field_stays_symmetric() {
    let tau0 = 1.225 * 0.45 * 0.45;
    for chain in [Chain::Transport, Chain::Full] {
        let (tol_h, tol_tau, tol_q) = (1e-10, 1e-10 * tau0, 1e-10);
        for y in [BoundaryKind::Periodic, BoundaryKind::Open] {
            let grid = grid(y);
            let ny = grid.ny();
            let mut state = symmetric_field(&grid);
            assert_eq!(max_diff(&state.h, |j, i| state.h[[ny - 1 - j, i]]), 0.0);
            let (mut model, dt) = build(chain, &grid, &state);
            let h0 = state.h.clone();
            for _ in 0..STEPS {
                model.step(&mut state, dt).unwrap();
            }
            let dh = max_diff(&state.h, |j, i| state.h[[ny - 1 - j, i]]);
            let dtx = max_diff(&state.tau_x, |j, i| state.tau_x[[ny - 1 - j, i]]);
            let dty = max_diff(&state.tau_y, |j, i| -state.tau_y[[ny - 1 - j, i]]);
            let ty = max_diff(&state.tau_y, |_, _| 0.0);
            let dqy = max_diff(&state.qy, |j, i| -state.qy[[ny - j, i]]);
            let moved = max_diff(&state.h, |j, i| h0[[j, i]]);
            eprintln!(
                "{chain:?}, {y:?} y: asymmetry {dh:.1e} m in h (moved {moved:.2} m), {dtx:.1e} Pa in τx, {dty:.1e} Pa in τy (|τy| up to {ty:.2e} Pa), {dqy:.1e} kg/m/s in qy"
            );
            assert!(moved > 0.05, "{chain:?}, {y:?}: the surface hardly changed");
            // The test has lateral structure to keep: τy is far from zero.
            assert!(ty > 1e-3 * tau0, "{chain:?}, {y:?}: |τy| only {ty} Pa");
            assert!(dh <= tol_h, "{chain:?}, {y:?}: h asymmetric by {dh} m");
            assert!(
                dtx <= tol_tau,
                "{chain:?}, {y:?}: τx asymmetric by {dtx} Pa"
            );
            assert!(
                dty <= tol_tau,
                "{chain:?}, {y:?}: τy not antisymmetric by {dty} Pa"
            );
            assert!(
                dqy <= tol_q,
                "{chain:?}, {y:?}: qy not antisymmetric by {dqy}"
            );
        }
    }
}
