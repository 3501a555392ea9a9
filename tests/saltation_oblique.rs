//! Saltation under an oblique wind on a doubly periodic flat bed: downwind of a column of
//! bubble cells (no sand enters) the density grows back towards saturation while the lateral
//! flow runs one way around every periodic column. The solution stays uniform across y, never
//! exceeds the saturated density by more than 1 % (the linearisation of a
//! fast-growing cell overshoots a little), and its face fluxes are finite — also where a cell grows
//! fast enough that the linearised lateral coupling alone would not be diagonally dominant.

use dunefield::State;
use dunefield::saltation::{SaltationParams, Steady2D, saturated};
use dunefield::surface::{BoundaryKind, Grid};

/// A flat sand bed 1 m deep on `grid` under the undisturbed stress of a wind of `u_star`
/// (m/s) towards `deg` degrees, with that wind in the state.
fn flat_bed(grid: &Grid, params: &SaltationParams, u_star: f64, deg: f64) -> State {
    let mut state = State::flat(grid, 1.0).unwrap();
    let tau = params.rho_air * u_star * u_star;
    let (s, c) = deg.to_radians().sin_cos();
    state.tau_x.fill(tau * c);
    state.tau_y.fill(tau * s);
    state.wind.u_star = u_star;
    state.wind.direction = deg.to_radians();
    state
}

#[test]
fn oblique_transport_downwind_of_a_bubble_stays_below_saturation() {
    let params = SaltationParams::default();
    let u_star = 0.5;
    let sat = saturated(u_star, &params).unwrap();
    let p = BoundaryKind::Periodic;
    for (dx, deg) in [(1.0, 10.0), (1.0, 30.0), (2.0, 40.0), (0.5, 44.0)] {
        let grid = Grid::new(24, 16, dx, 1.0, p, p).unwrap();
        let mut state = flat_bed(&grid, &params, u_star, deg);
        state.bubble.column_mut(0).fill(true);
        let mut s = Steady2D::new(&grid, params).unwrap();
        s.flux_into(&mut state).unwrap();
        for i in 1..grid.nx() {
            let col = state.rho.column(i);
            let first = col[0];
            assert!(
                col.iter().all(|&r| (r - first).abs() <= 1e-12 * sat.rho_s),
                "{deg}°, column {i}: not uniform in y: {col:?}"
            );
            assert!(
                first.is_finite() && first >= 0.0 && first <= sat.rho_s * 1.01,
                "{deg}°, dx {dx}: column {i} holds {first} kg/m² against ρs = {}",
                sat.rho_s
            );
        }
        assert!(
            state
                .qx
                .iter()
                .chain(state.qy.iter())
                .all(|q| q.is_finite())
        );
        // The sand recovers downwind.
        assert!(state.rho[[0, grid.nx() - 1]] > state.rho[[0, 1]]);
    }
}

/// A flat open bed under a wind of any direction, fed through both edges the wind comes from
/// with the saturated flux along the wind ([`ConstantInflux`]: `q_s |cos θ|` and `q_s |sin θ|`):
/// every cell is saturated, and every face carries the saturated flux's component,
/// `q_s cos θ` through the x faces and `q_s sin θ` through the y faces — also the faces of the
/// edges the wind leaves through. Without the lateral inflow the cells along the upwind lateral
/// edge lose sand.
#[test]
fn a_flat_open_bed_fed_through_its_upwind_edges_stays_saturated() {
    use dunefield::{Boundary, ConstantInflux};
    let params = SaltationParams::default();
    let u_star = 0.45;
    let sat = saturated(u_star, &params).unwrap();
    let o = BoundaryKind::Open;
    for (nx, ny, dx, dy, deg) in [
        (24, 16, 1.0, 1.0, 30.0),
        (24, 16, 1.0, 2.0, -20.0),
        (24, 16, 2.0, 1.0, 150.0),
        (20, 20, 1.0, 1.0, 100.0),
        (24, 16, 1.0, 1.0, -120.0),
        (24, 16, 1.0, 1.0, 90.0),
    ] {
        let grid = Grid::new(nx, ny, dx, dy, o, o).unwrap();
        let mut state = flat_bed(&grid, &params, u_star, deg);
        let (s, c) = f64::to_radians(deg).sin_cos();
        let mut influx = ConstantInflux::new(sat.q_s).unwrap();
        influx.init(&state).unwrap();
        influx.before_step(&mut state, 1.0).unwrap();
        let mut salt = Steady2D::new(&grid, params).unwrap();
        salt.flux_into(&mut state).unwrap();
        let label = format!("{nx}x{ny} {dx}/{dy} {deg}°");
        let worst = |f: &ndarray::Array2<f64>, want: f64| {
            f.iter().map(|v| (v - want).abs()).fold(0.0, f64::max)
        };
        assert!(
            worst(&state.rho, sat.rho_s) <= 1e-12 * sat.rho_s,
            "{label}: ρ {:.2e}",
            worst(&state.rho, sat.rho_s)
        );
        assert!(
            worst(&state.qx, sat.q_s * c) <= 1e-12 * sat.q_s,
            "{label}: qx {:.2e}",
            worst(&state.qx, sat.q_s * c)
        );
        assert!(
            worst(&state.qy, sat.q_s * s) <= 1e-12 * sat.q_s,
            "{label}: qy {:.2e}",
            worst(&state.qy, sat.q_s * s)
        );
        // Without the lateral inflow (where the wind has a lateral part), the edge starves.
        if (s * c).abs() > 1e-3 {
            state.inflow_y.fill(0.0);
            salt.flux_into(&mut state).unwrap();
            assert!(worst(&state.rho, sat.rho_s) > 0.01 * sat.rho_s, "{label}");
        }
    }
}
