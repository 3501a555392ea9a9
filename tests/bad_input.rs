//! Bad input: every invalid parameter, grid, surface and time step gives the documented
//! [`Error`] variant naming what is wrong — never a panic, never a NaN in the state — and a
//! non-finite value produced inside a step is stopped before the surface update applies it and
//! is reported with the component that produced it.

use dunefield::avalanche::Bouchaud;
use dunefield::bubble::{BrinkFilter, Separation};
use dunefield::forcing::{ConstantWind, Interpolation, WindSeries};
use dunefield::integrator::Integrator;
use dunefield::saltation::{SaltationParams, Steady2D};
use dunefield::shear::{Filter, WengFourier};
use dunefield::standard::{StandardParams, standard_model, step_estimate};
use dunefield::surface::{BoundaryKind, Exner, Grid, RHO_SAND};
use dunefield::testing::dune_field;
use dunefield::testing::{Dune, surfaces};
use dunefield::{Error, Field, Model, State, StepInfo, Stepper};
use ndarray::Array2;
use proptest::prelude::*;

/// Cases per property: 1000 (7 properties, so 7000 bad inputs at CI's fixed seed); set
/// `DUNEFIELD_BAD_INPUT_CASES` for more, locally.
fn cases() -> u32 {
    std::env::var("DUNEFIELD_BAD_INPUT_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000)
}

/// Which component's own constructor validates a parameter.
#[derive(Debug, Clone, Copy)]
enum Owner {
    Standard,
    Separation,
    Shear,
    Saltation,
    Avalanche,
    Policy,
}

/// The kind of range a parameter must lie in, and so the values outside it.
#[derive(Debug, Clone, Copy)]
enum Range {
    /// finite and > 0
    Positive,
    /// finite and ≥ 0
    NonNegative,
    /// an angle in (0°, 90°)
    Angle,
    /// a fraction in (0, 1]
    Fraction,
    /// a count ≥ 1 (set as a float, cast)
    Count,
}

impl Range {
    fn bad_values(self) -> &'static [f64] {
        match self {
            Range::Positive => &[
                0.0,
                -0.0,
                -1.0,
                -1e-300,
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ],
            Range::NonNegative => &[-1e-3, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY],
            Range::Angle => &[0.0, 90.0, -10.0, 90.5, 180.0, f64::NAN, f64::INFINITY],
            Range::Fraction => &[0.0, -0.5, 1.5, f64::NAN, f64::INFINITY],
            Range::Count => &[0.0],
        }
    }
}

type Set = fn(&mut StandardParams, f64);

/// Every scalar parameter of the standard model: (its name in the error, its owner, its range,
/// whether `standard_model` uses it as given, how to set it).
fn table() -> Vec<(&'static str, Owner, Range, bool, Set)> {
    use Owner::*;
    use Range::*;
    vec![
        ("u_star", Standard, Positive, true, |p, v| p.u_star = v),
        ("rho_sand", Standard, Positive, true, |p, v| p.rho_sand = v),
        ("influx", Standard, NonNegative, true, |p, v| p.influx = v),
        ("stage_tolerance", Standard, Positive, true, |p, v| {
            p.stage_tolerance = v
        }),
        ("filter_fraction", Standard, Positive, true, |p, v| {
            p.filter_fraction = Some(v)
        }),
        ("brink_angle_deg", Separation, Angle, true, |p, v| {
            p.separation.brink_angle_deg = v
        }),
        ("slope_limit_deg", Separation, Angle, true, |p, v| {
            p.separation.slope_limit_deg = v
        }),
        ("filter.sigma", Separation, Positive, true, |p, v| {
            p.separation.filter = BrinkFilter::Gaussian { sigma: v }
        }),
        ("z0", Shear, Positive, true, |p, v| p.shear.z0 = v),
        ("l_char", Shear, Positive, true, |p, v| p.shear.l_char = v),
        ("kappa", Shear, Positive, true, |p, v| p.shear.kappa = v),
        ("rho_air", Shear, Positive, true, |p, v| p.shear.rho_air = v),
        // Replaced by the cutoff of `filter_fraction` (default Some) in the standard model.
        ("filter.order", Shear, Positive, false, |p, v| {
            p.shear.filter = Filter::Exponential {
                order: v,
                strength: 36.0,
            }
        }),
        ("filter.strength", Shear, NonNegative, false, |p, v| {
            p.shear.filter = Filter::Exponential {
                order: 8.0,
                strength: v,
            }
        }),
        ("filter.wavelength", Shear, Positive, false, |p, v| {
            p.shear.filter = Filter::Cutoff {
                wavelength: v,
                order: 16.0,
            }
        }),
        ("g", Saltation, Positive, true, |p, v| p.saltation.g = v),
        ("kappa", Saltation, Positive, true, |p, v| {
            p.saltation.kappa = v
        }),
        ("rho_air", Saltation, Positive, true, |p, v| {
            p.saltation.rho_air = v
        }),
        ("rho_quartz", Saltation, Positive, true, |p, v| {
            p.saltation.rho_quartz = v
        }),
        ("d", Saltation, Positive, true, |p, v| p.saltation.d = v),
        ("c_d", Saltation, Positive, true, |p, v| p.saltation.c_d = v),
        ("u_star_t", Saltation, Positive, true, |p, v| {
            p.saltation.u_star_t = v
        }),
        ("gamma", Saltation, Positive, true, |p, v| {
            p.saltation.gamma = v
        }),
        ("alpha", Saltation, Positive, true, |p, v| {
            p.saltation.alpha = v
        }),
        ("entrainment_floor", Saltation, NonNegative, true, |p, v| {
            p.saltation.entrainment_floor = v
        }),
        ("periodic_tolerance", Saltation, Positive, true, |p, v| {
            p.saltation.periodic_tolerance = v
        }),
        ("max_iterations", Saltation, Count, true, |p, v| {
            p.saltation.max_iterations = v as usize
        }),
        ("repose_angle_deg", Avalanche, Angle, true, |p, v| {
            p.avalanche.repose_angle_deg = v
        }),
        ("relaxed_angle_deg", Avalanche, Angle, true, |p, v| {
            p.avalanche.relaxed_angle_deg = v
        }),
        ("tolerance", Avalanche, Positive, true, |p, v| {
            p.avalanche.tolerance = v
        }),
        ("max_iterations", Avalanche, Count, true, |p, v| {
            p.avalanche.max_iterations = v as usize
        }),
        ("max_dt", Policy, Positive, true, |p, v| p.policy.max_dt = v),
        ("tolerance", Policy, Positive, true, |p, v| {
            p.policy.tolerance = v
        }),
        ("safety", Policy, Fraction, true, |p, v| p.policy.safety = v),
    ]
}

fn small_grids() -> impl Strategy<Value = Grid> {
    (
        16usize..=48,
        1usize..=3,
        prop_oneof![Just(BoundaryKind::Periodic), Just(BoundaryKind::Open)],
    )
        .prop_map(|(nx, ny, bx)| Grid::new(nx, ny, 1.0, 1.0, bx, BoundaryKind::Periodic).unwrap())
}

/// The error of the component that owns the parameter, built on its own.
fn component_error(owner: Owner, grid: &Grid, p: &StandardParams) -> Option<Error> {
    match owner {
        Owner::Standard => None,
        Owner::Separation => Separation::new(grid, p.separation).err(),
        Owner::Shear => WengFourier::new(grid, p.shear).err(),
        Owner::Saltation => Steady2D::new(grid, p.saltation).err(),
        Owner::Avalanche => Bouchaud::new(grid, p.avalanche).err(),
        Owner::Policy => step_estimate(grid, p).err(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    /// One parameter outside its range (every scalar of `StandardParams` and of the component
    /// parameter structs, every kind of bad value: zero, negative, NaN, ±∞, an angle at or
    /// beyond 0° or 90°) is refused with `Error::BadParameter` naming it — by the component's
    /// own constructor and by `standard_model` — and never panics.
    #[test]
    fn one_bad_parameter_is_named(
        row in 0usize..table().len(),
        pick in any::<prop::sample::Index>(),
        grid in small_grids(),
    ) {
        let (name, owner, range, used, set) = table()[row];
        let bad = *pick.get(range.bad_values());
        let mut p = StandardParams::default();
        set(&mut p, bad);
        if let Some(e) = component_error(owner, &grid, &p) {
            prop_assert!(
                matches!(&e, Error::BadParameter { name: n, .. } if *n == name),
                "{owner:?} {name} = {bad}: {e:?}"
            );
        } else {
            prop_assert!(matches!(owner, Owner::Standard), "{owner:?} {name} = {bad} accepted");
        }
        let r = standard_model(&grid, &p);
        if used {
            let e = r.err();
            prop_assert!(
                matches!(&e, Some(Error::BadParameter { name: n, .. }) if *n == name),
                "standard_model with {name} = {bad}: {e:?}"
            );
        }
    }

    /// Inconsistent combinations are refused too: the saltation heights out of order
    /// (`z0 < z_1 < z_m`), a relaxed angle above the angle of repose, a shear padding below 2,
    /// a step-policy band upside down or a `growth_from` outside `[1, band.0]`, a brink filter
    /// wider than the domain, an entrainment floor ≥ 1, and a wind below the threshold.
    #[test]
    fn inconsistent_combinations_are_named(case in 0usize..9, x in 0.0f64..1.0, grid in small_grids()) {
        let mut p = StandardParams::default();
        let d = SaltationParams::default();
        let expect = match case {
            0 => { p.saltation.z_1 = d.z_m * (1.0 + x); "z_1" }
            1 => { p.saltation.z0 = d.z_1 * (1.0 + x); "z0" }
            2 => { p.avalanche.relaxed_angle_deg = 34.0 + 1.0 + 50.0 * x; "relaxed_angle_deg" }
            3 => { p.policy.band = (2.0, 2.0 * (1.0 - 0.5 * x)); "band.1" }
            4 => { p.policy.growth_from = 2.0 + 0.1 + x; "growth_from" }
            5 => { p.separation.filter = BrinkFilter::Gaussian { sigma: grid.length_x() * (1.01 + x) }; "filter.sigma" }
            6 => { p.saltation.entrainment_floor = 1.0 + x; "entrainment_floor" }
            7 => { p.u_star = d.u_star_t * x; "u_star" }
            _ => { p.shear.padding = 2.0 * (1.0 - 0.5 * x) - 1e-9; p.filter_fraction = Some(0.75); "padding" }
        };
        let e = standard_model(&grid, &p).err();
        prop_assert!(
            matches!(&e, Some(Error::BadParameter { name, .. }) if *name == expect),
            "case {case}: {e:?}"
        );
    }

    /// Grids: a zero size is `ZeroSize`, a spacing that is zero, negative or not finite is
    /// `BadSpacing` naming it, and sizes whose fields exceed the machine's memory are
    /// `GridTooLarge` — checked before anything is allocated, in that order.
    #[test]
    fn bad_grids_are_rejected(
        nx in prop_oneof![Just(0usize), 1usize..64, (1usize << 20)..(1usize << 40), Just(usize::MAX)],
        ny in prop_oneof![Just(0usize), 1usize..64, (1usize << 20)..(1usize << 40), Just(usize::MAX)],
        dx in prop_oneof![Just(1.0), Just(0.0), Just(-2.0), Just(f64::NAN), Just(f64::INFINITY)],
        dy in prop_oneof![Just(0.5), Just(-0.0), Just(f64::NEG_INFINITY), Just(f64::NAN)],
        bx in prop_oneof![Just(BoundaryKind::Periodic), Just(BoundaryKind::Open)],
    ) {
        let r = Grid::new(nx, ny, dx, dy, bx, BoundaryKind::Open);
        let good = |v: f64| v.is_finite() && v > 0.0;
        // ~90 bytes of fields per cell: 2^40 bytes and more exceed any machine this runs on.
        let huge = (nx as u128) * (ny as u128) >= (1u128 << 34);
        match r {
            Err(Error::ZeroSize { .. }) => prop_assert!(nx == 0 || ny == 0),
            Err(Error::BadSpacing { name, value }) => {
                prop_assert!(nx > 0 && ny > 0);
                let right = if name == "dx" { !good(dx) && value.to_bits() == dx.to_bits() } else { good(dx) && !good(dy) };
                prop_assert!(right, "{name} = {value}");
            }
            Err(Error::GridTooLarge { bytes, limit, .. }) => {
                prop_assert!(nx > 0 && ny > 0 && good(dx) && good(dy) && bytes > limit);
            }
            Ok(g) => prop_assert!(nx > 0 && ny > 0 && good(dx) && good(dy) && !huge && g.shape() == (ny, nx)),
            Err(e) => prop_assert!(false, "unexpected {e:?}"),
        }
        if huge && nx > 0 && ny > 0 && good(dx) && good(dy) {
            let too_large = matches!(Grid::new(nx, ny, dx, dy, bx, BoundaryKind::Open), Err(Error::GridTooLarge { .. }));
            prop_assert!(too_large, "{nx} x {ny}");
        }
    }

    /// A non-finite value in any field of the state, at any index, is refused by the standard
    /// model's `init` as `Error::NonFinite` naming the field and the index; `from_arrays`
    /// refuses it in `h` and `ground` too.
    #[test]
    fn a_non_finite_value_in_any_field_is_named(
        state in small_grids().prop_flat_map(surfaces),
        field in 0usize..11,
        at in any::<prop::sample::Index>(),
        value in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
    ) {
        let grid = *state.grid();
        let mut s = state.clone();
        let names = ["h", "ground", "h_sep", "tau_x", "tau_y", "qx", "qy", "rho", "ux", "uy", "inflow"];
        let (j, i) = {
            let a: &mut Array2<f64> = match field {
                0 => &mut s.h, 1 => &mut s.ground, 2 => &mut s.h_sep, 3 => &mut s.tau_x,
                4 => &mut s.tau_y, 5 => &mut s.qx, 6 => &mut s.qy, 7 => &mut s.rho,
                8 => &mut s.ux, 9 => &mut s.uy,
                _ => {
                    let j = at.index(s.inflow.len());
                    s.inflow[j] = value;
                    return check_nan(&grid, &s, "inflow", j, 0);
                }
            };
            let k = at.index(a.len());
            let ji = (k / a.ncols(), k % a.ncols());
            a[ji] = value;
            ji
        };
        check_nan(&grid, &s, names[field], j, i)?;
        if field < 2 {
            let e = State::from_arrays(&grid, s.h.clone(), s.ground.clone()).err();
            prop_assert!(
                matches!(e, Some(Error::NonFinite { field: f, j: jj, i: ii, .. }) if f == names[field] && (jj, ii) == (j, i)),
                "{e:?}"
            );
        }
    }

    /// Ground above the surface in any cell is `SandBelowGround` at that cell, from
    /// `from_arrays` and from the model's `init`.
    #[test]
    fn ground_above_the_surface_is_named(
        state in small_grids().prop_flat_map(surfaces),
        at in any::<prop::sample::Index>(),
        above in 1e-9f64..5.0,
    ) {
        let grid = *state.grid();
        let mut s = state;
        // Raise the ground of the first cell at or after the picked one; every other cell keeps
        // h >= ground.
        let k = at.index(grid.cells());
        let (j, i) = (k / grid.nx(), k % grid.nx());
        s.ground[[j, i]] = s.h[[j, i]] + above;
        let e = State::from_arrays(&grid, s.h.clone(), s.ground.clone()).err();
        prop_assert!(matches!(e, Some(Error::SandBelowGround { j: jj, i: ii, .. }) if (jj, ii) == (j, i)), "{e:?}");
        let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
        let e = model.init(&s).err();
        prop_assert!(matches!(e, Some(Error::SandBelowGround { j: jj, i: ii, .. }) if (jj, ii) == (j, i)), "{e:?}");
    }

    /// A field of the wrong shape is `ShapeMismatch` naming it (from `init` and from `step`,
    /// which checks shapes every step); a state on another grid is `GridMismatch`. The state is
    /// untouched.
    #[test]
    fn wrong_shapes_and_grids_are_named(
        grid in small_grids(),
        field in 0usize..12,
        extra in 1usize..3,
    ) {
        let s0 = State::flat(&grid, 1.0).unwrap();
        let mut s = s0.clone();
        let (ny, nx) = grid.shape();
        // The field's own shape with `extra` more rows.
        let wrong = |a: &Array2<f64>| Array2::zeros((a.nrows() + extra, a.ncols()));
        let names = ["h", "ground", "h_sep", "bubble", "tau_x", "tau_y", "qx", "qy", "rho", "ux", "uy", "inflow"];
        match field {
            0 => s.h = wrong(&s.h), 1 => s.ground = wrong(&s.ground), 2 => s.h_sep = wrong(&s.h_sep),
            3 => s.bubble = Array2::from_elem((ny + extra, nx), false),
            4 => s.tau_x = wrong(&s.tau_x), 5 => s.tau_y = wrong(&s.tau_y),
            6 => s.qx = wrong(&s.qx), 7 => s.qy = wrong(&s.qy),
            8 => s.rho = wrong(&s.rho), 9 => s.ux = wrong(&s.ux), 10 => s.uy = wrong(&s.uy),
            _ => s.inflow = ndarray::Array1::zeros(ny + extra),
        }
        let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
        let e = model.init(&s).err();
        prop_assert!(matches!(e, Some(Error::ShapeMismatch { field: f, .. }) if f == names[field]), "{e:?}");
        model.init(&s0).unwrap();
        let before = s.clone();
        let e = model.step(&mut s, 60.0).err();
        prop_assert!(matches!(e, Some(Error::ShapeMismatch { .. })), "{e:?}");
        prop_assert_eq!(&s.h, &before.h);
        let other = Grid::new(nx + 1, ny, 1.0, 1.0, grid.x_boundary(), grid.y_boundary()).unwrap();
        let mut elsewhere = State::flat(&other, 1.0).unwrap();
        let e = model.step(&mut elsewhere, 60.0).err();
        prop_assert!(matches!(e, Some(Error::GridMismatch { .. })), "{e:?}");
    }

    /// A step that is zero, negative or not finite is `BadTimeStep`; a fixed step above the
    /// stable estimate is `UnstableTimeStep` unless `allow_unstable` opts out. The state is
    /// untouched by a refused step (bit for bit) and holds no NaN.
    #[test]
    fn bad_time_steps_are_refused(
        state in small_grids().prop_flat_map(surfaces),
        dt in prop_oneof![Just(0.0), Just(-0.0), -1e9f64..0.0, Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
        over in 1.001f64..100.0,
    ) {
        let grid = *state.grid();
        let mut s = state;
        let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
        model.init(&s).unwrap();
        let before = s.clone();
        let e = model.step(&mut s, dt).err();
        prop_assert!(matches!(e, Some(Error::BadTimeStep { .. })), "{e:?}");
        prop_assert_eq!(&s, &before);
        let limit = step_estimate(&grid, &StandardParams::default()).unwrap().stable_dt;
        let e = model.step(&mut s, limit * over).err();
        prop_assert!(matches!(e, Some(Error::UnstableTimeStep { limit: l, .. }) if l == limit), "{e:?}");
        prop_assert_eq!(&s, &before);
        let mut forced = standard_model(&grid, &StandardParams { allow_unstable: true, ..StandardParams::default() }).unwrap();
        forced.init(&s).unwrap();
        let r = forced.step(&mut s, limit * over);
        prop_assert!(!matches!(r, Err(Error::UnstableTimeStep { .. })), "{r:?}");
    }
}

/// `init` of the standard model on `s` must fail with `NonFinite { field, j, i }`, and not
/// change anything.
fn check_nan(grid: &Grid, s: &State, field: &str, j: usize, i: usize) -> Result<(), TestCaseError> {
    let mut model = standard_model(grid, &StandardParams::default()).unwrap();
    let e = model.init(s).err();
    prop_assert!(
        matches!(e, Some(Error::NonFinite { field: f, j: jj, i: ii, .. }) if f == field && (jj, ii) == (j, i)),
        "{field}[{j}, {i}]: {e:?}"
    );
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// A non-finite value arising inside a step

/// A stand-in component that writes one non-finite value into a field it declares, on its
/// `fire`-th call (0-based), and passes the state through otherwise.
struct Poison {
    field: Field,
    at: (usize, usize),
    fire: usize,
    calls: usize,
}

impl Model for Poison {
    fn name(&self) -> &'static str {
        "poison"
    }
    fn reads(&self) -> &'static [Field] {
        &[]
    }
    fn writes(&self) -> &'static [Field] {
        match self.field {
            Field::Shear => &[Field::Shear],
            _ => &[Field::Flux],
        }
    }
    fn step(&mut self, state: &mut State, _dt: f64) -> Result<StepInfo, Error> {
        if self.calls == self.fire {
            match self.field {
                Field::Shear => state.tau_x[self.at] = f64::NAN,
                _ => state.qx[self.at] = f64::INFINITY,
            }
        }
        self.calls += 1;
        Ok(StepInfo::default())
    }
}

fn poisoned_integrator(grid: &Grid, poison: Poison, after_shear: bool) -> Integrator {
    let p = StandardParams::default();
    let shear = dunefield::standard::shear_params(&p).unwrap();
    let mut chain: Vec<Box<dyn Model>> = vec![
        Box::new(dunefield::forcing::ConstantWind::new(p.u_star).unwrap()),
        Box::new(Separation::new(grid, p.separation).unwrap()),
        Box::new(WengFourier::new(grid, shear).unwrap()),
    ];
    if after_shear {
        chain.push(Box::new(poison));
        chain.push(Box::new(Steady2D::new(grid, p.saltation).unwrap()));
    } else {
        chain.push(Box::new(Steady2D::new(grid, p.saltation).unwrap()));
        chain.push(Box::new(poison));
    }
    Integrator::new(grid, chain, Exner::new(grid, RHO_SAND).unwrap(), p.scheme).unwrap()
}

fn dune(grid: &Grid) -> State {
    dune_field(
        grid,
        1.0,
        &[Dune {
            crest_x: 0.6 * grid.length_x(),
            height: 2.0,
            windward_slope: 0.1,
            crest_slope_fraction: 0.3,
            lee_angle_deg: 33.0,
            sway: 0.0,
        }],
    )
    .unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    /// A NaN written into the flux (after saltation) or into the shear stress (between shear
    /// and saltation) at any stage of an RK3 step is reported as `NonFiniteInStep` naming the
    /// component that wrote it, and the surface `h` of the state is unchanged, bit for bit.
    #[test]
    fn a_nan_produced_in_a_stage_is_caught_before_the_surface_update(
        grid in small_grids(),
        stage in 0usize..3,
        pick in any::<prop::sample::Index>(),
        in_shear in any::<bool>(),
    ) {
        let mut s = dune(&grid);
        let field = if in_shear { Field::Shear } else { Field::Flux };
        let shape = if in_shear { grid.shape() } else { grid.x_faces_shape() };
        let k = pick.index(shape.0 * shape.1);
        let at = (k / shape.1, k % shape.1);
        let poison = Poison { field, at, fire: stage, calls: 0 };
        let mut integrator = poisoned_integrator(&grid, poison, in_shear);
        integrator.init(&s).unwrap();
        let before = s.h.clone();
        let e = integrator.step(&mut s, 600.0).err();
        let name = if in_shear { "tau_x" } else { "qx" };
        prop_assert!(
            matches!(e, Some(Error::NonFiniteInStep { component: "poison", field: f, j, i, .. }) if f == name && (j, i) == at),
            "{e:?}"
        );
        prop_assert!(s.h.iter().zip(before.iter()).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}

/// In a hand-built `Stepper` chain a component that writes a non-finite flux is named, and the
/// surface update after it never applies the flux: `h` is unchanged.
#[test]
fn a_nan_flux_in_a_stepper_chain_is_named_and_never_applied() {
    let grid = Grid::profile(32, 1.0, BoundaryKind::Open).unwrap();
    let mut s = dune(&grid);
    let mut stepper = Stepper::new()
        .with(Poison {
            field: Field::Flux,
            at: (0, 7),
            fire: 0,
            calls: 0,
        })
        .with(Exner::new(&grid, RHO_SAND).unwrap());
    stepper.init(&s).unwrap();
    let before = s.clone();
    let e = stepper.step(&mut s, 60.0).unwrap_err();
    assert_eq!(
        e,
        Error::NonFiniteInStep {
            component: "poison",
            field: "qx",
            j: 0,
            i: 7,
            value: f64::INFINITY
        }
    );
    assert_eq!(s.h, before.h);
    assert_eq!((s.time, s.steps), (before.time, before.steps));
}

/// `run_until` with an end time that is not finite is refused (NaN would return at once having
/// done nothing, +∞ would never return).
#[test]
fn run_until_refuses_a_non_finite_end() {
    let grid = Grid::profile(32, 1.0, BoundaryKind::Periodic).unwrap();
    let mut s = dune(&grid);
    let mut model = standard_model(&grid, &StandardParams::default()).unwrap();
    model.init(&s).unwrap();
    for t_end in [f64::NAN, f64::INFINITY] {
        assert!(matches!(
            model.run_until(&mut s, t_end),
            Err(Error::BadParameter { name: "t_end", .. })
        ));
    }
    assert_eq!(s.steps, 0);
}

/// A number from the ends of the f64 range as often as from its middle.
fn any_number() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(f64::MAX),
        Just(-f64::MAX),
        Just(f64::MIN_POSITIVE),
        Just(5e-324),
        Just(0.0),
        Just(-0.0),
        -10.0f64..10.0,
        any::<f64>(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    /// The wind forcing's constructors refuse what is not a wind, and a wind series built from
    /// any table the constructors accept gives a finite shear velocity ≥ 0 at any time, and
    /// the forcing then leaves a finite wind in the state.
    #[test]
    fn bad_winds_are_refused_and_good_ones_stay_finite(
        times in prop::collection::vec(any_number(), 0..5),
        u in prop::collection::vec(any_number(), 0..5),
        linear in any::<bool>(),
        cycles in 0usize..3,
        at in prop::collection::vec(any_number(), 1..6),
    ) {
        let interpolation = if linear { Interpolation::Linear } else { Interpolation::Constant };
        let mut built = vec![];
        if let Ok(w) = ConstantWind::new(u.first().copied().unwrap_or(f64::NAN)) {
            prop_assert!(w.wind().u_star.is_finite() && w.wind().u_star >= 0.0);
        }
        if let Ok(s) = WindSeries::new(&times, &u, interpolation) {
            built.push(s);
        }
        if let Ok(s) = WindSeries::periodic(&u, &times, cycles) {
            built.push(s);
        }
        let grid = Grid::profile(4, 1.0, BoundaryKind::Periodic).unwrap();
        for mut series in built {
            for &t in &at {
                let wind = series.at(t);
                prop_assert!(wind.u_star.is_finite() && wind.u_star >= 0.0, "{wind:?} at {t}");
                let mean = series.mean_of(t, t + 1.0, 3, |u| u);
                prop_assert!(!mean.is_nan() || !t.is_finite(), "{mean} at {t}");
                let mut state = State::flat(&grid, 1.0).unwrap();
                state.time = t;
                if t.is_finite() {
                    series.step(&mut state, 1.0).unwrap();
                    prop_assert!(state.wind.u_star.is_finite());
                }
            }
        }
    }
}
