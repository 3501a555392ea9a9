//! The profile march: its kernels on every path, and its solution against the general
//! march's.

use super::{ProfileHow, Steady2D};
use crate::bubble::{Separation, SeparationParams};
use crate::model::Model;
use crate::saltation::SaltationParams;
use crate::shear::{ShearParams, WengFourier};
use crate::surface::{BoundaryKind, Grid, State};
use ndarray::Array2;

/// The profile's kernels give the same bits on every path this CPU has, for cells of
/// every kind (blocked, growing, decaying, bare, without quadratic term).
#[test]
fn the_kernels_give_the_same_bits_on_every_path() {
    use super::{
        Rates, chain_kernel, gains_kernel, ground_gains_kernel, ground_means_kernel, means_kernel,
        rates_kernel,
    };
    let grid = Grid::profile(8, 0.5, BoundaryKind::Open).unwrap();
    let k = Steady2D::new(&grid, SaltationParams::default())
        .unwrap()
        .cell_constants();
    let mut uniform = crate::saltation::uniform(0x6c62_272e_07bb_0142);
    let n = 203;
    let [ux, uy, a, b, erode] = super::super::march::random_setup(&mut uniform, n);
    let mut row =
        |lo: f64, hi: f64| -> Vec<f64> { (0..n).map(|_| lo + (hi - lo) * uniform()).collect() };
    let setup = [&ux[..], &uy[..], &a[..], &b[..], &erode[..]];
    let kinds = [
        ProfileHow::Blocked,
        ProfileHow::Riccati,
        ProfileHow::General,
        ProfileHow::Bare,
    ];
    let how: Vec<ProfileHow> = (0..n).map(|i| kinds[(i * 7 + i / 5) % 4]).collect();
    // The chain's incoming reciprocal fluxes of the bare cells, with zero fluxes (∞).
    let mut y_in = row(0.0, 40.0);
    y_in.iter_mut().step_by(5).for_each(|y| *y = f64::INFINITY);
    type RatesPath = unsafe fn(&super::CellConstants, [&[f64]; 5], &mut Rates);
    type ChainPath = unsafe fn(&[f64], &mut Rates);
    type GainsPath = unsafe fn(&[ProfileHow], &[f64], &mut Rates);
    type MeansPath = unsafe fn(&[ProfileHow], &[f64], &Rates, &mut [f64]);
    type GroundPath = unsafe fn(&[ProfileHow], [&[f64]; 2], &Rates, &mut [f64]);
    type Paths = (
        RatesPath,
        ChainPath,
        GainsPath,
        MeansPath,
        GainsPath,
        GroundPath,
    );
    let mut paths: Vec<(&str, Paths)> = vec![(
        "portable",
        (
            |k, s, o| rates_kernel(k, s, o),
            |b, o| chain_kernel(b, o),
            |h, b, o| gains_kernel(h, b, o),
            |h, b, o, m| means_kernel(h, b, o, m),
            |h, b, o| ground_gains_kernel(h, b, o),
            |h, rows, o, m| ground_means_kernel(h, rows, o, m),
        ),
    )];
    #[cfg(target_arch = "x86_64")]
    {
        use super::{
            chain_avx2, chain_avx512, gains_avx2, gains_avx512, ground_gains_avx2,
            ground_gains_avx512, ground_means_avx2, ground_means_avx512, means_avx2, means_avx512,
            rates_avx2, rates_avx512,
        };
        if std::arch::is_x86_feature_detected!("avx2") {
            let avx2: Paths = (
                rates_avx2,
                chain_avx2,
                gains_avx2,
                means_avx2,
                ground_gains_avx2,
                ground_means_avx2,
            );
            paths.push(("AVX2", avx2));
        }
        if std::arch::is_x86_feature_detected!("avx512f") {
            let wide: Paths = (
                rates_avx512,
                chain_avx512,
                gains_avx512,
                means_avx512,
                ground_gains_avx512,
                ground_means_avx512,
            );
            paths.push(("AVX-512F", wide));
        }
    }
    let mut first: Option<Vec<Vec<u64>>> = None;
    for (name, (rates_path, chain_path, gains_path, means_path, ground_gains, ground_means)) in
        paths
    {
        let mut r = Rates::new(n).unwrap();
        let mut means = vec![0.0; n];
        // SAFETY: each path was listed only where its instructions are available.
        unsafe { rates_path(&k, setup, &mut r) };
        let args = r.arg_then_h.to_vec();
        crate::saltation::elementary::decay_slice(&args, &mut r.decay_then_e, &mut r.d);
        // SAFETY: as above.
        unsafe { chain_path(&b, &mut r) };
        // The means, with the c1 row standing for the chain's y0 (values of both signs).
        // SAFETY: as above.
        unsafe { gains_path(&how, &b, &mut r) };
        crate::saltation::elementary::ln_slice(&mut r.log);
        // SAFETY: as above.
        unsafe { means_path(&how, &b, &r, &mut means) };
        assert!(means.iter().any(|m| *m > 0.0), "{name}");
        r.y_in.copy_from_slice(&y_in);
        // SAFETY: as above.
        unsafe { ground_gains(&how, &b, &mut r) };
        crate::saltation::elementary::ln_slice(&mut r.ground_log);
        let sand = means.clone();
        // SAFETY: as above.
        unsafe { ground_means(&how, [&b, &erode], &r, &mut means) };
        let bare = |i: &usize| how[*i] == ProfileHow::Bare;
        assert!((0..n).filter(bare).any(|i| means[i] != sand[i]), "{name}");
        let bits: Vec<Vec<u64>> = r
            .all()
            .into_iter()
            .chain([&means[..]])
            .map(|v| v.iter().map(|x| x.to_bits()).collect())
            .collect();
        assert!(r.t.iter().any(|t| t.is_finite() && *t > 0.0));
        match &first {
            None => first = Some(bits),
            Some(want) => assert_eq!(&bits, want, "{name}"),
        }
    }
}

/// Profiles of every kind of cell: dunes with slip faces and bubbles, bare ground (a
/// non-erodible floor that the sand leaves uncovered or covers thinly), stress below the threshold, on
/// periodic and open x, with and without influx and entrainment floor.
fn cases() -> Vec<(State, SaltationParams)> {
    let mut out = Vec::new();
    for (x, influx) in [
        (BoundaryKind::Periodic, 0.0),
        (BoundaryKind::Open, 0.0),
        (BoundaryKind::Open, 0.02),
    ] {
        for (u_star, floor) in [(0.45, None), (0.5, Some(0.0)), (0.25, None)] {
            let grid = Grid::profile(400, 1.0, x).unwrap();
            let (h, ground) = (
                Array2::from_shape_fn(grid.shape(), |(_, i)| {
                    let x = i as f64;
                    let dune = |c: f64, hgt: f64| {
                        let d = x - c;
                        if d < 0.0 {
                            hgt * (-(d * d) / 800.0).exp()
                        } else {
                            (hgt - 0.67 * d).max(0.0)
                        }
                    };
                    0.3 + 0.4 * (0.37 * x).sin() + dune(120.0, 5.0).max(dune(300.0, 3.0))
                }),
                Array2::from_shape_fn(grid.shape(), |(_, i)| {
                    if (180..230).contains(&i) { 0.75 } else { 0.0 }
                }),
            );
            // On the floor, a cover thinner than the erodible depth (1 mm) in places.
            let h = ndarray::Zip::indexed(&h)
                .and(&ground)
                .map_collect(|(_, i), &a, &b| {
                    let cover = 1.2e-3 * (0.9 * i as f64).sin().max(0.0);
                    a.max(b + if b > 0.0 { cover } else { 0.0 })
                });
            let mut state = State::from_arrays(&grid, h, ground).unwrap();
            state.inflow.fill(influx);
            // A periodic march starts from the previous fluxes; a turned frame leaves −0.
            state.qx.fill(-0.0);
            let mut params = SaltationParams::default();
            if let Some(f) = floor {
                params.entrainment_floor = f;
            }
            state.wind = crate::surface::Wind::along_x(u_star).unwrap();
            let shear = ShearParams::default();
            Separation::new(&grid, SeparationParams::default())
                .unwrap()
                .step(&mut state, 1.0)
                .unwrap();
            WengFourier::new(&grid, shear)
                .unwrap()
                .step(&mut state, 1.0)
                .unwrap();
            out.push((state, params));
        }
    }
    // A gentle periodic hill: no bubble and no blocked cell to restart the chain.
    let grid = Grid::profile(200, 1.0, BoundaryKind::Periodic).unwrap();
    let mut state = State::flat(&grid, 1.0)
        .unwrap()
        .with_hill(80.0, 0.0, 1.0, 20.0)
        .unwrap();
    state.wind = crate::surface::Wind::along_x(0.45).unwrap();
    WengFourier::new(&grid, ShearParams::default())
        .unwrap()
        .step(&mut state, 1.0)
        .unwrap();
    state.qx.fill(-0.0);
    out.push((state, SaltationParams::default()));
    // Grains driven almost across the profile: on some cells a stress nearly along y, so a
    // long travel time (its decay underflows to 0) where no sand enters and no floor seeds
    // it, and elsewhere a stress along x from upwind sand.
    let grid = Grid::profile(300, 1.0, BoundaryKind::Open).unwrap();
    let mut state = State::flat(&grid, 1.0).unwrap();
    state.tau_x = Array2::from_shape_fn(grid.shape(), |(_, i)| match i % 50 {
        0..20 => 0.0,
        20..25 => 1e-4,
        _ => 0.3,
    });
    state.tau_y = Array2::from_shape_fn(grid.shape(), |(_, i)| {
        if (20..25).contains(&(i % 50)) {
            -0.27
        } else {
            0.0
        }
    });
    state.qx.fill(-0.0);
    let params = SaltationParams {
        entrainment_floor: 0.0,
        ..SaltationParams::default()
    };
    out.push((state, params));
    out
}

/// The profile march (its parts computed ahead of the downwind chain, the chain in the
/// reciprocal of the flux) gives the general march's fluxes and means to round-off (on a
/// periodic x, where both end within the iteration's tolerance of the fixed point, within
/// that tolerance), its grain velocities bit for bit, and the same passes.
#[test]
fn the_profile_march_gives_the_solution_of_the_general_march() {
    let bits = |a: &Array2<f64>| a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let mut kinds = [0usize; 4];
    // Bare cells partly covered by sand (erodible share between 0 and 1).
    let mut partly = 0;
    let mut repeated = 0;
    let mut worst = [0.0f64; 2];
    for (state, params) in cases() {
        let grid = *state.grid();
        let mut fast = Steady2D::new(&grid, params).unwrap();
        let mut general = Steady2D::new(&grid, params).unwrap();
        general.profile = super::Profile::default();
        let (mut a, mut b) = (state.clone(), state.clone());
        let info_a = fast.flux_into(&mut a).unwrap();
        let info_b = general.flux_into(&mut b).unwrap();
        assert_eq!(info_a.iterations, info_b.iterations);
        if info_a.iterations > 1 {
            repeated += 1;
        }
        let periodic = grid.x_boundary().is_periodic();
        // The general march's `1 + c2 y0 H` cancels where the incoming density is far
        // below saturation and the cell long: a few hundred ulp there.
        let bound = if periodic {
            params.periodic_tolerance
        } else {
            1e-12
        };
        for (f, g) in [(&a.qx, &b.qx), (&a.qy, &b.qy), (&a.rho, &b.rho)] {
            let scale = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (x, y) in f.iter().zip(g) {
                let d = (x - y).abs();
                let w = &mut worst[usize::from(periodic)];
                *w = w.max(d / scale.max(f64::MIN_POSITIVE));
                assert!(d <= bound * scale, "{x} vs {y} (largest {scale})");
            }
        }
        assert_eq!(bits(&a.ux), bits(&b.ux));
        for (i, &how) in fast.profile.how.iter().enumerate() {
            kinds[how as usize] += 1;
            let depth = state.h[[0, i]] - state.ground[[0, i]];
            if how == ProfileHow::Bare && depth > 0.0 {
                partly += usize::from(depth < params.erodible_depth);
            }
        }
    }
    println!(
        "largest difference of the field's largest value: open {:e}, periodic {:e}; kinds {kinds:?}",
        worst[0], worst[1]
    );
    // Every kind of cell was met but the general one (no quadratic term: only where g = 0
    // or the rate underflows), and repeated passes (with their early end) were run.
    let general = ProfileHow::General as usize;
    assert!((0..4).all(|k| k == general || kinds[k] > 100), "{kinds:?}");
    assert!(partly > 0, "no partly covered bare cell");
    assert!(repeated >= 2, "{repeated} cases with repeated passes");
}
