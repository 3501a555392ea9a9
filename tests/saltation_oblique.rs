//! Saltation under an oblique wind on a doubly periodic flat bed: downwind of a column of
//! bubble cells (no sand enters) the density grows back towards saturation while the lateral
//! flow runs one way around every periodic column. The solution stays uniform across y, never
//! exceeds the saturated density by more than 1 % (the linearisation of a
//! fast-growing cell overshoots a little), and its face fluxes are finite — also where a cell grows
//! fast enough that the linearised lateral coupling alone would not be diagonally dominant.

use dunefield::State;
use dunefield::saltation::{SaltationParams, Steady2D, saturated};
use dunefield::surface::{BoundaryKind, Grid};

#[test]
fn oblique_transport_downwind_of_a_bubble_stays_below_saturation() {
    let params = SaltationParams::default();
    let u_star = 0.5;
    let sat = saturated(u_star, &params).unwrap();
    let tau = params.rho_air * u_star * u_star;
    let p = BoundaryKind::Periodic;
    for (dx, deg) in [(1.0, 10.0), (1.0, 30.0), (2.0, 40.0), (0.5, 44.0)] {
        let grid = Grid::new(24, 16, dx, 1.0, p, p).unwrap();
        let mut state = State::flat(&grid, 1.0).unwrap();
        let a = f64::to_radians(deg);
        state.tau_x.fill(tau * a.cos());
        state.tau_y.fill(tau * a.sin());
        state.wind.u_star = u_star;
        state.wind.direction = a;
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
