//! Checkpoint and restart: a run resumed from a checkpoint continues bit-identically to the
//! uninterrupted run; a checkpoint round-trips every parameter exactly; a damaged, truncated,
//! wrong-version or mismatched checkpoint is rejected; a crash mid-write never loses the last
//! good checkpoint.

use std::fs;
use std::path::{Path, PathBuf};

use dunefield::avalanche::AvalancheParams;
use dunefield::bubble::{BrinkFilter, SeparationParams};
use dunefield::checkpoint::{self, Checkpointer, FORMAT_VERSION, PARAMS_FILE};
use dunefield::integrator::{Scheme, StepControl, StepPolicy};
use dunefield::saltation::SaltationParams;
use dunefield::shear::{Filter, ShearParams};
use dunefield::standard::{StandardParams, standard_model};
use dunefield::surface::{BoundaryKind, Grid};
use dunefield::testing::{Dune, dune_field};
use dunefield::{Error, State};
use ndarray::Array2;
use ndarray_npy::write_npy;
use proptest::prelude::*;

/// A fresh, empty scratch directory for one test, removed first if a previous run left it.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dunefield-ckpt-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// One dune 3 m high on a 1 m bed, its crest at 0.6 of the domain: it has a slip face, so the
/// separation bubble and avalanches take part from the first step.
fn dune_state(grid: &Grid) -> State {
    let dune = Dune {
        crest_x: 0.6 * grid.length_x(),
        height: 3.0,
        windward_slope: 0.12,
        crest_slope_fraction: 0.3,
        lee_angle_deg: 33.0,
        sway: if grid.ny() > 1 { 2.0 } else { 0.0 },
    };
    dune_field(grid, 1.0, &[dune]).unwrap()
}

/// The first field (and index) where `a` and `b` differ in their bits, if any.
fn first_difference(a: &State, b: &State) -> Option<String> {
    let f64_fields = |s: &State| {
        [
            ("h", s.h.clone()),
            ("ground", s.ground.clone()),
            ("h_sep", s.h_sep.clone()),
            ("tau_x", s.tau_x.clone()),
            ("tau_y", s.tau_y.clone()),
            ("qx", s.qx.clone()),
            ("qy", s.qy.clone()),
            ("rho", s.rho.clone()),
            ("ux", s.ux.clone()),
            ("uy", s.uy.clone()),
        ]
    };
    for ((name, x), (_, y)) in f64_fields(a).into_iter().zip(f64_fields(b)) {
        if x.dim() != y.dim() {
            return Some(format!("{name}: shapes {:?} / {:?}", x.dim(), y.dim()));
        }
        if let Some((ji, (p, q))) = x
            .indexed_iter()
            .zip(y.iter())
            .map(|((ji, p), q)| (ji, (p, q)))
            .find(|(_, (p, q))| p.to_bits() != q.to_bits())
        {
            return Some(format!("{name}{ji:?}: {p:e} / {q:e}"));
        }
    }
    if a.bubble != b.bubble {
        return Some("bubble".into());
    }
    let bits = |s: &State| s.inflow.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    if bits(a) != bits(b) {
        return Some("inflow".into());
    }
    if a.time.to_bits() != b.time.to_bits() || a.steps != b.steps {
        return Some(format!(
            "time/steps: {}/{} vs {}/{}",
            a.time, a.steps, b.time, b.steps
        ));
    }
    None
}

/// Runs `n` steps of the standard model from `start` in one go, and again as `k` steps, a
/// checkpoint, a fresh model built from the parameters read back, and `n − k` more steps.
/// Returns both end states and the state at the checkpoint.
fn run_with_restart(
    start: &State,
    params: &StandardParams,
    n: usize,
    k: usize,
    dir: &Path,
) -> (State, State, State) {
    let grid = *start.grid();
    let mut model = standard_model(&grid, params).unwrap();
    let mut whole = start.clone();
    model.init(&whole).unwrap();
    let dt = model.stable_dt(&whole).unwrap();
    model.run(&mut whole, dt, n).unwrap();

    let mut first = standard_model(&grid, params).unwrap();
    let mut part = start.clone();
    first.init(&part).unwrap();
    first.run(&mut part, dt, k).unwrap();
    checkpoint::write(dir, &part, params).unwrap();
    drop(first);
    let at_checkpoint = part;

    let back = checkpoint::read(dir).unwrap();
    let mut second = standard_model(back.grid(), &back.params).unwrap();
    let mut resumed = back.state;
    second.init(&resumed).unwrap();
    second.run(&mut resumed, dt, n - k).unwrap();
    (whole, resumed, at_checkpoint)
}

fn assert_restart_is_bit_identical(start: State, influx: f64, name: &str) {
    let dir = scratch(name).join("ckpt");
    let params = StandardParams {
        influx,
        ..StandardParams::default()
    };
    let (whole, resumed, at) = run_with_restart(&start, &params, 30, 11, &dir);
    // The run did something between the checkpoint and the end, so identity is not trivial.
    assert!(first_difference(&at, &whole).is_some());
    if let Some(d) = first_difference(&whole, &resumed) {
        panic!("{name}: the resumed run differs from the uninterrupted one at {d}");
    }
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

/// A dune with a slip face on `grid`, checked to keep a separation bubble (so the bubble and
/// avalanches take part in the restart).
fn dune_with_bubble(grid: &Grid) -> State {
    let s = dune_state(grid);
    let mut probe = s.clone();
    let mut model = standard_model(grid, &StandardParams::default()).unwrap();
    model.init(&probe).unwrap();
    model.step(&mut probe, 60.0).unwrap();
    assert!(probe.bubble.iter().any(|&b| b), "no bubble on {grid}");
    s
}

/// A low hill (no slip face, no bubble) on a periodic profile: the saltation's periodic inlet
/// iteration then converges to its tolerance from the previous step's `qx`, so the result
/// depends on the stored fluxes, not on the surface alone.
fn low_hill(grid: &Grid) -> State {
    State::flat(grid, 1.0)
        .unwrap()
        .with_hill(0.5 * grid.length_x(), 0.0, 0.4, 10.0)
        .unwrap()
}

/// Restart on a periodic profile with a dune: every bit of every field matches.
#[test]
fn restart_is_bit_identical_on_a_periodic_profile() {
    let grid = Grid::profile(96, 1.0, BoundaryKind::Periodic).unwrap();
    assert_restart_is_bit_identical(dune_with_bubble(&grid), 0.0, "p1");
}

/// Restart on a periodic profile without a bubble, where the saltation warm-starts from `qx`.
#[test]
fn restart_is_bit_identical_on_a_periodic_profile_without_a_bubble() {
    let grid = Grid::profile(96, 1.0, BoundaryKind::Periodic).unwrap();
    assert_restart_is_bit_identical(low_hill(&grid), 0.0, "p1h");
}

/// Restart on an open profile fed by a constant influx (the `ConstantInflux` plug-in).
#[test]
fn restart_is_bit_identical_on_an_open_profile_with_influx() {
    let grid = Grid::profile(96, 1.0, BoundaryKind::Open).unwrap();
    assert_restart_is_bit_identical(dune_with_bubble(&grid), 0.012, "o1");
}

/// Restart on a 2-D field periodic in x and y.
#[test]
fn restart_is_bit_identical_on_a_periodic_2d_field() {
    let grid = Grid::new(
        64,
        8,
        1.0,
        1.0,
        BoundaryKind::Periodic,
        BoundaryKind::Periodic,
    )
    .unwrap();
    assert_restart_is_bit_identical(dune_with_bubble(&grid), 0.0, "p2");
}

/// Restart on a 2-D field open in x (with influx) and in y.
#[test]
fn restart_is_bit_identical_on_an_open_2d_field_with_influx() {
    let grid = Grid::new(64, 8, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Open).unwrap();
    assert_restart_is_bit_identical(dune_with_bubble(&grid), 0.012, "o2");
}

/// The restart comparison can fail: resuming from a checkpoint whose surface differs from the
/// true one by one unit in the last place in one cell ends in a different state.
/// With the adaptive step the proposal for the next step (`State::dt_next`) is part of the
/// checkpoint: a resumed run takes the same steps as the uninterrupted one, bit for bit.
#[test]
fn restart_is_bit_identical_with_the_adaptive_step() {
    let grid = Grid::profile(96, 1.0, BoundaryKind::Periodic).unwrap();
    let start = dune_state(&grid);
    let params = StandardParams {
        control: Some(StepControl::default()),
        ..StandardParams::default()
    };
    let adaptive = |model: &mut dunefield::Stepper, s: &mut State, n: usize| {
        for _ in 0..n {
            let dt = model.stable_dt(s).unwrap();
            model.step(s, dt).unwrap();
        }
    };
    let dir = scratch("adaptive").join("ckpt");
    let mut whole = start.clone();
    let mut model = standard_model(&grid, &params).unwrap();
    model.init(&whole).unwrap();
    adaptive(&mut model, &mut whole, 20);

    let mut part = start.clone();
    let mut first = standard_model(&grid, &params).unwrap();
    first.init(&part).unwrap();
    adaptive(&mut first, &mut part, 7);
    assert!(part.dt_next.is_some());
    checkpoint::write(&dir, &part, &params).unwrap();
    let back = checkpoint::read(&dir).unwrap();
    assert_eq!(
        back.state.dt_next.map(f64::to_bits),
        part.dt_next.map(f64::to_bits)
    );
    let mut second = standard_model(back.grid(), &back.params).unwrap();
    let mut resumed = back.state;
    second.init(&resumed).unwrap();
    adaptive(&mut second, &mut resumed, 13);
    assert_eq!(whole.time.to_bits(), resumed.time.to_bits());
    assert_eq!(
        whole.dt_next.map(f64::to_bits),
        resumed.dt_next.map(f64::to_bits)
    );
    if let Some(d) = first_difference(&whole, &resumed) {
        panic!("the resumed adaptive run differs at {d}");
    }
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn a_one_ulp_change_at_the_restart_is_detected() {
    let grid = Grid::profile(96, 1.0, BoundaryKind::Periodic).unwrap();
    let params = StandardParams::default();
    let dir = scratch("one-ulp").join("ckpt");
    let (whole, _, at) = run_with_restart(&dune_with_bubble(&grid), &params, 30, 11, &dir);
    let mut nudged = at.clone();
    nudged.h[[0, 40]] = f64::from_bits(at.h[[0, 40]].to_bits() + 1);
    let mut model = standard_model(&grid, &params).unwrap();
    model.init(&nudged).unwrap();
    let dt = model.stable_dt(&nudged).unwrap();
    model.run(&mut nudged, dt, 19).unwrap();
    assert!(first_difference(&whole, &nudged).is_some());
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

/// A `Checkpointer` observer writes at every multiple of its period, and the file holds the
/// state of that step exactly.
#[test]
fn checkpointer_writes_every_n_steps() {
    let dir = scratch("observer").join("ckpt");
    let grid = Grid::profile(64, 1.0, BoundaryKind::Open).unwrap();
    let params = StandardParams {
        influx: 0.01,
        ..StandardParams::default()
    };
    let mut state = dune_state(&grid);
    let mut model = standard_model(&grid, &params).unwrap();
    let mut ck = Checkpointer::new(&dir, 4, &params).unwrap();
    model.init(&state).unwrap();
    let dt = model.stable_dt(&state).unwrap();
    let mut at_8 = None;
    for _ in 0..10 {
        model.step(&mut state, dt).unwrap();
        let wrote = ck.after_step(&state).unwrap();
        assert_eq!(wrote, state.steps.is_multiple_of(4));
        if state.steps == 8 {
            at_8 = Some(state.clone());
        }
    }
    let back = checkpoint::read(&dir).unwrap();
    assert_eq!(back.state.steps, 8);
    assert_eq!(first_difference(&back.state, &at_8.unwrap()), None);
    assert_eq!(back.params, params);
    assert!(matches!(
        Checkpointer::new(&dir, 0, &params),
        Err(Error::BadParameter { .. })
    ));
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

// ---------------------------------------------------------------------------------------------
// Parameter round trip

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>().prop_filter("finite", |v| v.is_finite()),
        Just(-0.0),
        Just(f64::MIN_POSITIVE / 8.0),
        Just(f64::MAX),
        (0.01f64..100.0),
    ]
}

/// Any parameter set whose numbers are finite (valid or not: the file stores what it is given),
/// with every variant of every enum. Written as struct literals, so a new field fails to
/// compile here too.
fn any_params() -> impl Strategy<Value = StandardParams> {
    let shear_filter = prop_oneof![
        Just(Filter::Off),
        (finite(), finite()).prop_map(|(order, strength)| Filter::Exponential { order, strength }),
        (finite(), finite()).prop_map(|(wavelength, order)| Filter::Cutoff { wavelength, order }),
    ];
    let brink = prop_oneof![
        Just(BrinkFilter::Off),
        finite().prop_map(|sigma| BrinkFilter::Gaussian { sigma })
    ];
    let scheme = prop_oneof![
        Just(Scheme::ForwardEuler),
        Just(Scheme::Heun),
        Just(Scheme::SspRk3),
        Just(Scheme::Rk4)
    ];
    (
        proptest::collection::vec(finite(), 43),
        shear_filter,
        brink,
        scheme,
        any::<(bool, bool, bool)>(),
        // TOML's integers are i64: larger counts are refused by `write`.
        (0..=i64::MAX as usize, 0..=i64::MAX as usize),
    )
        .prop_map(|(x, filter, brink, scheme, flags, iters)| StandardParams {
            u_star: x[0],
            separation: SeparationParams {
                brink_angle_deg: x[1],
                slope_limit_deg: x[2],
                filter: brink,
                strict: flags.0,
            },
            shear: ShearParams {
                z0: x[3],
                l_char: x[4],
                l_from_mode: flags.1.then_some(x[42]),
                kappa: x[5],
                rho_air: x[6],
                filter,
                padding: x[8],
            },
            saltation: SaltationParams {
                g: x[9],
                kappa: x[10],
                rho_air: x[11],
                rho_quartz: x[12],
                z_m: x[13],
                z_1: x[14],
                z0: x[15],
                d: x[16],
                c_d: x[17],
                u_star_t: x[18],
                gamma: x[19],
                alpha: x[20],
                entrainment_floor: x[21],
                erodible_depth: x[41],
                periodic_tolerance: x[22],
                max_iterations: iters.0,
            },
            avalanche: AvalancheParams {
                repose_angle_deg: x[23],
                relaxed_angle_deg: x[24],
                tolerance: x[25],
                max_iterations: iters.1,
            },
            stage_tolerance: x[40],
            rho_sand: x[26],
            scheme,
            policy: StepPolicy {
                max_dt: x[27],
                tolerance: x[28],
                band: (x[29], x[30]),
                safety: x[31],
                growth_from: x[32],
                deposit_limit: if x[38] > 0.0 { Some(x[39]) } else { None },
            },
            influx: x[33],
            filter_fraction: if flags.1 { Some(x[34]) } else { None },
            allow_unstable: flags.2,
            control: if x[35] > 0.0 {
                Some(StepControl {
                    tolerance: x[36],
                    max_growth: x[37],
                })
            } else {
                None
            },
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Every parameter survives the text file bit for bit (`{:?}` is Rust's shortest
    /// round-trip form; `Debug` tells −0.0 from 0.0), whatever its value and enum variant.
    #[test]
    fn parameters_round_trip_exactly(params in any_params(), time in finite(), steps in 0..=i64::MAX as u64) {
        let dir = scratch("roundtrip").join("ckpt");
        let grid = Grid::new(3, 2, 0.5, 2.0, BoundaryKind::Open, BoundaryKind::Periodic).unwrap();
        let mut state = State::flat(&grid, 1.0).unwrap();
        state.time = time;
        state.steps = steps;
        checkpoint::write(&dir, &state, &params).unwrap();
        let back = checkpoint::read(&dir).unwrap();
        prop_assert_eq!(format!("{:?}", back.params), format!("{params:?}"));
        prop_assert_eq!(&back.params, &params);
        prop_assert_eq!(back.state.time.to_bits(), time.to_bits());
        prop_assert_eq!(back.state.steps, steps);
        prop_assert_eq!(back.grid(), &grid);
        fs::remove_dir_all(dir.parent().unwrap()).unwrap();
    }
}

// ---------------------------------------------------------------------------------------------
// Rejection of bad checkpoints

/// A written checkpoint of a small open 2-D state with nonzero fields, and its parameters.
fn written(name: &str) -> (PathBuf, State, StandardParams) {
    let dir = scratch(name).join("ckpt");
    let grid = Grid::new(32, 3, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Periodic).unwrap();
    let params = StandardParams {
        influx: 0.01,
        ..StandardParams::default()
    };
    let mut state = dune_state(&grid);
    let mut model = standard_model(&grid, &params).unwrap();
    model.init(&state).unwrap();
    let dt = model.stable_dt(&state).unwrap();
    model.run(&mut state, dt, 2).unwrap();
    checkpoint::write(&dir, &state, &params).unwrap();
    (dir, state, params)
}

fn reason(e: Error) -> String {
    match e {
        Error::Checkpoint { reason, .. } => reason,
        other => panic!("expected Error::Checkpoint, got {other:?}"),
    }
}

fn edit_params(dir: &Path, f: impl FnOnce(String) -> String) {
    let path = dir.join(PARAMS_FILE);
    let text = fs::read_to_string(&path).unwrap();
    fs::write(&path, f(text)).unwrap();
}

/// FNV-1a 64 over the little-endian bytes of each value's bits, as `docs/reliability.md`
/// defines the checksum (written out here independently of the crate).
fn fnv1a(a: &Array2<f64>) -> String {
    let mut hash: u64 = 0xcbf29ce484222325;
    for v in a.iter() {
        for b in v.to_bits().to_le_bytes() {
            hash = (hash ^ b as u64).wrapping_mul(0x100000001b3);
        }
    }
    format!("{hash:016x}")
}

/// FNV-1a 64 over the bytes of a text: the parameter file's own checksum, its last line
/// `checksum.text` over every byte before it, as `docs/reliability.md` defines it.
fn fnv1a_text(text: &str) -> String {
    let mut hash: u64 = 0xcbf29ce484222325;
    for b in text.bytes() {
        hash = (hash ^ b as u64).wrapping_mul(0x100000001b3);
    }
    format!("{hash:016x}")
}

/// Replaces the array `name` by `a` and its checksum line to match (and the file's own
/// checksum), so that only the check under test can reject it.
fn replace_array(dir: &Path, name: &str, a: &Array2<f64>) {
    write_npy(dir.join(format!("{name}.npy")), a).unwrap();
    let sum = fnv1a(a);
    edit_params(dir, |t| {
        let mut body = String::new();
        let mut in_checksum = false;
        for l in t.lines().filter(|l| !l.starts_with("text = ")) {
            if l.starts_with('[') {
                in_checksum = l == "[checksum]";
            }
            if in_checksum && l.starts_with(&format!("{name} = ")) {
                body.push_str(&format!("{name} = \"{sum}\"\n"));
            } else {
                body.push_str(l);
                body.push('\n');
            }
        }
        let own = fnv1a_text(&body);
        format!("{body}text = \"{own}\"\n")
    });
}

#[test]
fn the_documented_checksum_matches_the_file() {
    let (dir, state, _) = written("checksum-doc");
    let text = fs::read_to_string(dir.join(PARAMS_FILE)).unwrap();
    let table = &text[text.find("\n[checksum]\n").unwrap()..];
    assert!(table.contains(&format!("\nh = \"{}\"\n", fnv1a(&state.h))));
    assert!(table.contains(&format!("\nqx = \"{}\"\n", fnv1a(&state.qx))));
    let at = text.rfind("\ntext = ").unwrap() + 1;
    assert_eq!(
        text[at..].trim_end(),
        format!("text = \"{}\"", fnv1a_text(&text[..at]))
    );
    // The model's parameters are the same TOML as a case file's `[model]`.
    assert!(text.contains("\n[model]\nu_star = 0.45\n"), "{text}");
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn a_missing_checkpoint_reports_the_io_error() {
    let dir = scratch("missing").join("nothing-here");
    let r = reason(checkpoint::read(&dir).unwrap_err());
    assert!(r.contains("No such file"), "{r}");
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn a_wrong_format_version_is_rejected() {
    let (dir, _, _) = written("version");
    edit_params(&dir, |t| {
        t.replace(
            &format!("version = {FORMAT_VERSION}\n"),
            &format!("version = {}\n", FORMAT_VERSION + 1),
        )
    });
    let r = reason(checkpoint::read(&dir).unwrap_err());
    assert!(
        r.contains(&format!("format version {}", FORMAT_VERSION + 1)),
        "{r}"
    );
    edit_params(&dir, |t| {
        t.replace("format = \"dunefield-checkpoint\"", "format = \"other\"")
    });
    assert!(reason(checkpoint::read(&dir).unwrap_err()).contains("format"));
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

/// A version-3 file (written before `model.saltation.erodible_depth` existed) reads with that
/// depth 0, the switch its build applied; everything else as written.
#[test]
fn a_version_3_file_reads_with_the_erosion_switch_of_its_build() {
    let (dir, state, params) = written("version-3");
    edit_params(&dir, |t| {
        let body: String = t
            .lines()
            .filter(|l| !l.starts_with("text = ") && !l.starts_with("erodible_depth = "))
            .map(|l| {
                if l == format!("version = {FORMAT_VERSION}") {
                    "version = 3\n".to_string()
                } else {
                    format!("{l}\n")
                }
            })
            .collect();
        assert_eq!(body.lines().count() + 2, t.lines().count());
        let own = fnv1a_text(&body);
        format!("{body}text = \"{own}\"\n")
    });
    let back = checkpoint::read(&dir).unwrap();
    assert_eq!(back.params.saltation.erodible_depth, 0.0);
    let mut want = params.clone();
    want.saltation.erodible_depth = 0.0;
    assert_eq!(back.params, want);
    assert!(first_difference(&back.state, &state).is_none());
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn a_truncated_parameter_file_is_rejected() {
    let (dir, _, _) = written("trunc-params");
    edit_params(&dir, |t| t[..t.len() / 2].to_string());
    let r = reason(checkpoint::read(&dir).unwrap_err());
    // Cut mid-line or at a line end: a TOML error, a missing key, or the file's checksum.
    assert!(!r.is_empty());
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn malformed_duplicate_unknown_and_non_finite_keys_are_rejected() {
    let (dir, _, _) = written("malformed");
    let original = fs::read_to_string(dir.join(PARAMS_FILE)).unwrap();
    type Edit = Box<dyn Fn(&str) -> String>;
    let cases: [(&str, Edit); 6] = [
        ("key with no value", Box::new(|t| format!("{t}garbage\n"))),
        (
            "duplicate key",
            Box::new(|t| t.replace("[model]\n", "[model]\nu_star = 0.45\n")),
        ),
        (
            "model.wind_direction: unknown field",
            Box::new(|t| t.replace("[model]\n", "[model]\nwind_direction = 3\n")),
        ),
        (
            "expected a finite number",
            Box::new(|t| t.replace("\nu_star = 0.45\n", "\nu_star = nan\n")),
        ),
        (
            "expected `false`",
            Box::new(|t| t.replace("\nu_star = 0.45\n", "\nu_star = fast\n")),
        ),
        (
            "model.scheme: unknown variant `rk5`",
            Box::new(|t| t.replace("scheme = \"ssp_rk3\"", "scheme = \"rk5\"")),
        ),
    ];
    for (expect, edit) in cases {
        fs::write(dir.join(PARAMS_FILE), edit(&original)).unwrap();
        let r = reason(checkpoint::read(&dir).unwrap_err());
        assert!(r.contains(expect), "expected {expect:?} in {r:?}");
    }
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn a_truncated_array_is_rejected() {
    let (dir, _, _) = written("trunc-array");
    let path = dir.join("qx.npy");
    let bytes = fs::read(&path).unwrap();
    fs::write(&path, &bytes[..bytes.len() - 8]).unwrap();
    let r = reason(checkpoint::read(&dir).unwrap_err());
    assert!(r.contains("EOF") || r.contains("missing"), "{r}");
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn a_damaged_array_fails_its_checksum() {
    let (dir, state, _) = written("damaged");
    let mut h = state.h.clone();
    h[[1, 7]] += 1e-9; // a plausible, finite value: only the checksum can tell
    write_npy(dir.join("h.npy"), &h).unwrap();
    let r = reason(checkpoint::read(&dir).unwrap_err());
    assert!(r.contains("checksum"), "{r}");
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn a_wrong_shape_a_nan_and_sand_below_ground_are_rejected() {
    let (dir, state, _) = written("content");
    replace_array(&dir, "tau_x", &Array2::zeros((3, 31)));
    let r = reason(checkpoint::read(&dir).unwrap_err());
    assert!(r.contains("shape (3, 31)") && r.contains("(3, 32)"), "{r}");
    replace_array(&dir, "tau_x", &state.tau_x);
    checkpoint::read(&dir).unwrap();

    let mut rho = state.rho.clone();
    rho[[2, 5]] = f64::NAN;
    replace_array(&dir, "rho", &rho);
    let r = reason(checkpoint::read(&dir).unwrap_err());
    assert!(r.contains("rho") && r.contains("NaN"), "{r}");
    replace_array(&dir, "rho", &state.rho);

    let mut ground = state.ground.clone();
    ground[[0, 3]] = state.h[[0, 3]] + 1.0;
    replace_array(&dir, "ground", &ground);
    let r = reason(checkpoint::read(&dir).unwrap_err());
    assert!(r.contains("below the non-erodible ground"), "{r}");
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn a_checkpoint_of_another_run_is_rejected_by_read_matching() {
    let (dir, state, params) = written("mismatch");
    let back = checkpoint::read_matching(&dir, state.grid(), &params).unwrap();
    assert_eq!(back, state);
    let other = StandardParams {
        u_star: 0.5,
        ..params.clone()
    };
    let r = reason(checkpoint::read_matching(&dir, state.grid(), &other).unwrap_err());
    assert!(
        r.contains("u_star is 0.45 in the checkpoint but 0.5"),
        "{r}"
    );
    let nested = StandardParams {
        shear: ShearParams {
            filter: Filter::Exponential {
                order: 8.0,
                strength: 36.0,
            },
            ..params.shear
        },
        ..params.clone()
    };
    let r = reason(checkpoint::read_matching(&dir, state.grid(), &nested).unwrap_err());
    assert!(r.contains("shear.filter.kind is \"off\""), "{r}");
    let grid = Grid::new(32, 3, 1.0, 1.0, BoundaryKind::Open, BoundaryKind::Open).unwrap();
    let r = reason(checkpoint::read_matching(&dir, &grid, &params).unwrap_err());
    assert!(r.contains("grid"), "{r}");
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

// ---------------------------------------------------------------------------------------------
// Atomic replacement

/// After a simulated crash that left `leftover` beside `dir`: reading gives the last good
/// `state`, and the next write publishes a newer one and removes `leftover`.
fn reads_the_old_then_writes_over(
    dir: &Path,
    state: &State,
    params: &StandardParams,
    leftover: &Path,
) {
    assert_eq!(&checkpoint::read(dir).unwrap().state, state);
    let mut later = state.clone();
    later.steps += 1;
    checkpoint::write(dir, &later, params).unwrap();
    assert!(!leftover.exists());
    assert_eq!(checkpoint::read(dir).unwrap().state.steps, state.steps + 1);
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

/// A crash while writing leaves a partial directory: it does not disturb reading the last good
/// checkpoint, and the next write clears it.
#[test]
fn a_crash_mid_write_keeps_the_last_good_checkpoint() {
    let (dir, state, params) = written("crash");
    let partial = dir.with_file_name("ckpt.partial");
    fs::create_dir(&partial).unwrap();
    fs::write(partial.join("h.npy"), b"\x93NUMPY half a fi").unwrap();
    reads_the_old_then_writes_over(&dir, &state, &params, &partial);
}

/// A crash between the two renames leaves only `<dir>.previous`: reading falls back to it, and
/// the next write publishes the new checkpoint and removes it.
#[test]
fn a_crash_between_the_renames_falls_back_to_the_previous_checkpoint() {
    let (dir, state, params) = written("renames");
    let previous = dir.with_file_name("ckpt.previous");
    fs::rename(&dir, &previous).unwrap();
    reads_the_old_then_writes_over(&dir, &state, &params, &previous);
}

/// A state that could not be resumed (a NaN in a flux) is refused, and the checkpoint on disk
/// is the previous one, untouched; a directory that is not a checkpoint is never replaced.
#[test]
fn a_failed_write_leaves_the_previous_checkpoint_and_foreign_directories_alone() {
    let (dir, state, params) = written("refused");
    let mut bad = state.clone();
    bad.qx[[1, 4]] = f64::INFINITY;
    assert!(matches!(
        checkpoint::write(&dir, &bad, &params),
        Err(Error::NonFinite { field: "qx", .. })
    ));
    assert_eq!(checkpoint::read(&dir).unwrap().state, state);
    let nan_params = StandardParams {
        influx: f64::NAN,
        ..params.clone()
    };
    let r = reason(checkpoint::write(&dir, &state, &nan_params).unwrap_err());
    assert!(r.contains("influx"), "{r}");
    assert_eq!(checkpoint::read(&dir).unwrap().params, params);

    let foreign = dir.with_file_name("results");
    fs::create_dir(&foreign).unwrap();
    fs::write(foreign.join("notes.txt"), "keep me").unwrap();
    let r = reason(checkpoint::write(&foreign, &state, &params).unwrap_err());
    assert!(r.contains("not a dunefield checkpoint"), "{r}");
    assert_eq!(
        fs::read_to_string(foreign.join("notes.txt")).unwrap(),
        "keep me"
    );
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

/// Every single-bit change of every file of a small checkpoint is either refused by `read` or
/// reads back the same state and parameters: nothing reads back silently different.
#[test]
fn every_flipped_bit_of_a_checkpoint_is_refused_or_harmless() {
    let dir = scratch("bitflip").join("ckpt");
    let grid = Grid::profile(4, 1.0, BoundaryKind::Periodic).unwrap();
    let params = StandardParams::default();
    let mut state = State::flat(&grid, 0.5)
        .unwrap()
        .with_hill(2.0, 0.0, 0.2, 1.0)
        .unwrap();
    state.time = 1234.5;
    state.steps = 7;
    checkpoint::write(&dir, &state, &params).unwrap();
    let original = checkpoint::read(&dir).unwrap();
    let mut files: Vec<PathBuf> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let (mut flips, mut refused) = (0usize, 0usize);
    for path in &files {
        let bytes = fs::read(path).unwrap();
        for byte in 0..bytes.len() {
            for bit in 0..8 {
                let mut changed = bytes.clone();
                changed[byte] ^= 1 << bit;
                fs::write(path, &changed).unwrap();
                flips += 1;
                match checkpoint::read(&dir) {
                    Err(_) => refused += 1,
                    Ok(back) => assert!(
                        back == original,
                        "{} byte {byte} bit {bit}: read back a different checkpoint",
                        path.display()
                    ),
                }
            }
        }
        fs::write(path, &bytes).unwrap();
    }
    assert_eq!(checkpoint::read(&dir).unwrap(), original);
    eprintln!("{refused} of {flips} single-bit changes refused, the others harmless");
    // Nearly every flip is refused (the harmless ones are in the padding of array headers).
    assert!(refused * 100 >= flips * 95, "{refused} of {flips} refused");
    // A step counter above TOML's largest integer is refused when written.
    let mut s = state.clone();
    s.steps = u64::MAX;
    let r = reason(checkpoint::write(&dir, &s, &params).unwrap_err());
    assert!(r.contains("largest integer"), "{r}");
    fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}
