//! Property tests of `saltation::Steady2D` over random surfaces, winds, bubbles and boundary
//! kinds: the fluxes are finite, never flow against the wind, vanish out of bubbles, respect
//! the boundary rules, and feed the surface update a mass-exact step.

use dunefield::saltation::{SaltationParams, Steady2D};
use dunefield::surface::{Exner, RHO_SAND};
use dunefield::testing::{assert_ledger_exact, grids, surface_with_wind};
use dunefield::{Error, State};
use proptest::prelude::*;

fn check_fluxes(s: &State) -> Result<(), TestCaseError> {
    let g = *s.grid();
    let (ny, nx) = g.shape();
    prop_assert!(s.qx.iter().chain(s.qy.iter()).all(|q| q.is_finite()));
    prop_assert!(s.rho.iter().all(|&r| r.is_finite() && r >= 0.0));
    // Downwind march: no x flux against the wind.
    prop_assert!(s.qx.iter().all(|&q| q >= 0.0));
    for j in 0..ny {
        for i in 0..nx {
            if s.bubble[[j, i]] {
                // Nothing leaves a bubble cell, downwind or sideways.
                prop_assert_eq!(s.qx[[j, i + 1]], 0.0);
                prop_assert!(s.qy[[j, i]] >= 0.0 && s.qy[[j + 1, i]] <= 0.0);
            }
        }
    }
    if g.x_boundary().is_periodic() {
        prop_assert!((0..ny).all(|j| s.qx[[j, 0]] == s.qx[[j, nx]]));
    } else {
        prop_assert!((0..ny).all(|j| s.qx[[j, 0]] == s.inflow[j]));
    }
    if g.y_boundary().is_periodic() {
        prop_assert!((0..nx).all(|i| s.qy[[0, i]] == s.qy[[ny, i]]));
    } else {
        // Nothing enters through an open y edge.
        prop_assert!((0..nx).all(|i| s.qy[[0, i]] <= 0.0 && s.qy[[ny, i]] >= 0.0));
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn fluxes_are_finite_downwind_and_obey_the_boundaries(
        state in grids().prop_flat_map(surface_with_wind),
        floor in prop_oneof![Just(0.0), Just(1e-3), Just(1e-2)],
    ) {
        let mut state = state;
        let params = SaltationParams { entrainment_floor: floor, ..SaltationParams::default() };
        let mut salt = Steady2D::new(state.grid(), params).unwrap();
        match salt.flux_into(&mut state) {
            Ok(info) => prop_assert!(info.iterations >= 1 && info.residual.is_finite()),
            // A periodic field near threshold may converge slowly; the fluxes of the last pass
            // must still be sound.
            Err(Error::NotConverged { .. }) => {}
            Err(e) => return Err(TestCaseError::fail(e.to_string())),
        }
        check_fluxes(&state)?;
        // The surface update applies them with an exact ledger.
        let mut exner = Exner::new(state.grid(), RHO_SAND).unwrap();
        assert_ledger_exact(&mut exner, &mut state, 3600.0)?;
    }
}
