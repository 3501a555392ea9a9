//! Case files and the runner: parsing and its errors, the shipped cases, the runner against
//! the examples' loop, NetCDF read back by an independent reader, and resume.
#![cfg(feature = "cli")]

use std::path::{Path, PathBuf};
use std::process::Command;

use dunefield::case::{Case, Run};
use dunefield::standard::standard_model;
use dunefield::{DAY, Error, State};

mod netcdf_reader;
use netcdf_reader::NcFile;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dunefield-cases-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const SMALL: &str = r#"
name = "small"
[grid]
nx = 120
dx = 1.0
[surface]
hills = [{ x = 40.0, height = 2.0, width = 8.0 }]
[model]
u_star = 0.45
[run]
duration = "20 d"
[output]
every = "2 d"
checkpoint_every = 40
"#;

fn small(dir: &Path, overrides: &[(&str, &str)]) -> Case {
    let mut all = vec![("output.dir", "")];
    let dir_value = toml_string(&dir.to_string_lossy());
    all[0].1 = &dir_value;
    all.extend_from_slice(overrides);
    Case::parse_with(SMALL, "small.toml", &all).unwrap()
}

fn toml_string(s: &str) -> String {
    format!("{s:?}")
}

#[test]
fn errors_name_the_key() {
    let err = |over: &[(&str, &str)]| Case::parse_with(SMALL, "small.toml", over).unwrap_err();
    assert_eq!(
        err(&[("grid.dx", "-1")]).to_string(),
        "case small.toml: grid.dx: -1 must be finite and > 0"
    );
    assert_eq!(
        err(&[("grid.dy", "0")]).to_string(),
        "case small.toml: grid.dy: 0 must be finite and > 0"
    );
    assert_eq!(
        err(&[("grid.nx", "0")]).to_string(),
        "case small.toml: grid.nx: 0 must be at least 1"
    );
    assert_eq!(
        err(&[("grid.ny", "0")]).to_string(),
        "case small.toml: grid.ny: 0 must be at least 1"
    );
    let e = err(&[("grid.dxx", "1")]).to_string();
    assert!(
        e.starts_with("case small.toml: grid.dxx: unknown field `dxx`"),
        "{e}"
    );
    let e = err(&[("model.shear.z00", "1")]).to_string();
    assert!(
        e.starts_with("case small.toml: model.shear.z00: unknown field `z00`"),
        "{e}"
    );
    let e = err(&[("run.duration", "\"3 m\"")]).to_string();
    assert!(
        e.starts_with("case small.toml: run.duration: unknown time unit \"m\""),
        "{e}"
    );
    let e = err(&[("model.saltation.u_star_t", "-0.2")]).to_string();
    assert!(
        e.starts_with("case small.toml: model.saltation.u_star_t: -0.2"),
        "{e}"
    );
    let e = err(&[("grid.x", "\"closed\"")]).to_string();
    assert!(
        e.starts_with("case small.toml: grid.x: unknown variant `closed`"),
        "{e}"
    );
    let e = err(&[("model.filter_fraction", "\"of\"")]).to_string();
    assert!(
        e.starts_with("case small.toml: model.filter_fraction:"),
        "{e}"
    );
    for e in [
        err(&[("grid.dx", "-1")]),
        err(&[("grid.dxx", "1")]),
        err(&[("run.duration", "\"3 m\"")]),
    ] {
        assert!(matches!(e, Error::Case { .. }));
        assert_eq!(e.to_string().lines().count(), 1, "{e}");
    }
    // "off" switches an option off; a missing key keeps the default.
    let c = Case::parse_with(SMALL, "s", &[("model.filter_fraction", "\"off\"")]).unwrap();
    assert_eq!(c.model.filter_fraction, None);
    let c = Case::parse_with(SMALL, "s", &[]).unwrap();
    assert_eq!(c.model.filter_fraction, Some(0.75));
    assert_eq!(c.run.duration.0, 20.0 * DAY);
}

#[test]
fn a_case_round_trips_through_its_toml() {
    let c = Case::parse_with(
        SMALL,
        "s",
        &[
            ("model.control", "{ tolerance = 0.01 }"),
            ("model.policy.deposit_limit", "\"off\""),
            ("model.scheme", "\"rk4\""),
            (
                "model.shear.filter",
                "{ kind = \"exponential\", order = 8, strength = 36 }",
            ),
            ("model.saltation.z0", "3.3e-5"),
        ],
    )
    .unwrap();
    let again = Case::parse_with(&c.to_toml(), "again", &[]).unwrap();
    assert_eq!(again, c);
    assert_eq!(again.model.scheme, dunefield::integrator::Scheme::Rk4);
    assert_eq!(again.model.policy.deposit_limit, None);
}

#[test]
fn binary_errors_are_one_line_naming_the_key_or_path() {
    let exe = env!("CARGO_BIN_EXE_dunefield");
    let dir = scratch("binary");
    let case = dir.join("c.toml");
    std::fs::write(&case, SMALL).unwrap();
    let run = |args: &[&str]| {
        let out = Command::new(exe).args(args).output().unwrap();
        assert!(!out.status.success(), "{args:?} succeeded");
        String::from_utf8(out.stderr).unwrap()
    };
    let case_s = case.to_str().unwrap();
    let e = run(&["run", case_s, "--set", "grid.dx=-1"]);
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    assert!(e.contains("grid.dx: -1 must be finite and > 0"), "{e}");
    let e = run(&["run", case_s, "--set", "grid.wind=1"]);
    assert!(e.contains("grid.wind: unknown field `wind`"), "{e}");
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    let missing = dir.join("missing.toml");
    let e = run(&["run", missing.to_str().unwrap()]);
    assert!(
        e.contains("missing.toml") && e.contains("cannot read"),
        "{e}"
    );
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    let e = run(&["run", case_s, "--set", "surface.file=\"nowhere.npy\""]);
    assert!(
        e.contains("surface.file") && e.contains("nowhere.npy"),
        "{e}"
    );
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every shipped case is valid and builds its state and model.
#[test]
fn shipped_cases_build() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let case = Case::load(&path, &[]).unwrap();
            let grid = case.grid().unwrap();
            let state = case.initial_state(&grid).unwrap();
            let mut model = case.model(&grid).unwrap();
            model.init(&state).unwrap();
            assert!(state.sand_volume() > 0.0, "{}", path.display());
            n += 1;
        }
    }
    assert!(n >= 6, "{n} cases");
}

/// The runner takes the examples' steps: the estimate, landing on each output time (the step
/// before it shortened, or stretched by up to 1 %) — the same surface bit for bit as their
/// loop, written out here; and with `output.land = false` the steps of a run without outputs.
#[test]
fn runner_equals_the_examples_loop() {
    let dir = scratch("loop");
    for land in [true, false] {
        let land_value = land.to_string();
        let case = small(
            &dir,
            &[
                ("output.checkpoint_every", "\"off\""),
                ("output.land", land_value.as_str()),
            ],
        );
        let mut run = Run::new(case.clone()).unwrap();
        run.run(|_| {}).unwrap();

        let grid = case.grid().unwrap();
        let mut state = State::flat(&grid, 0.0)
            .unwrap()
            .with_hill(40.0, 0.0, 2.0, 8.0)
            .unwrap();
        let mut model = standard_model(&grid, &case.model).unwrap();
        model.init(&state).unwrap();
        let t_end = 20.0 * DAY;
        let times: Vec<f64> = (0..=10).map(|k| k as f64 * 2.0 * DAY).collect();
        let mut steps_at_outputs = Vec::new();
        while state.time < t_end * (1.0 - 1e-12) {
            let next = if land {
                *times
                    .iter()
                    .find(|&&t| state.time < t * (1.0 - 1e-9))
                    .unwrap()
            } else {
                t_end
            };
            let dt = model.stable_dt(&state).unwrap();
            let remaining = next - state.time;
            let step = if remaining <= dt * 1.01 {
                remaining
            } else {
                dt
            };
            model.step(&mut state, step).unwrap();
            if times.iter().any(|&t| (state.time - t).abs() <= 1e-9 * t) {
                steps_at_outputs.push(state.steps);
            }
        }
        assert_eq!(run.state().steps, state.steps, "land = {land}");
        assert_eq!(run.state().h, state.h, "land = {land}");
        assert_eq!(run.state().qx, state.qx, "land = {land}");
        if land {
            // Every output time was landed on, and recorded: 11 records.
            assert_eq!(steps_at_outputs.len(), 10);
            let nc = NcFile::open(&dir.join("snapshots.nc")).unwrap();
            assert_eq!(nc.numrecs, 11);
            for r in 0..nc.numrecs {
                let t = nc.doubles("time", Some(r))[0];
                assert!(
                    (t - times[r as usize]).abs() <= 1e-9 * times[r as usize],
                    "{t}"
                );
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The NetCDF file, read by a reader written from the format's specification: dimensions,
/// units, and every value bit-equal to the state.
#[test]
fn netcdf_reads_back_bit_equal() {
    let dir = scratch("netcdf");
    let case = small(
        &dir,
        &[
            ("grid.ny", "3"),
            ("grid.y", "\"open\""),
            ("output.checkpoint_every", "\"off\""),
            ("run.duration", "\"3 d\""),
        ],
    );
    let mut run = Run::new(case).unwrap();
    run.run(|_| {}).unwrap();
    let s = run.state();
    let nc = NcFile::open(&dir.join("snapshots.nc")).unwrap();
    assert_eq!(nc.dim("x"), Some(120));
    assert_eq!(nc.dim("y"), Some(3));
    assert_eq!(nc.dim("x_face"), Some(121));
    assert_eq!(nc.dim("y_face"), Some(4));
    assert_eq!(nc.numrecs, 3, "t = 0, 2 d, 3 d");
    assert_eq!(nc.text_attr(None, "Conventions").as_deref(), Some("CF-1.8"));
    assert_eq!(nc.text_attr(Some("h"), "units").as_deref(), Some("m"));
    assert_eq!(
        nc.text_attr(Some("qx"), "units").as_deref(),
        Some("kg m-1 s-1")
    );
    assert_eq!(nc.text_attr(Some("tau_x"), "units").as_deref(), Some("Pa"));
    assert!(
        nc.text_attr(Some("time"), "units")
            .unwrap()
            .starts_with("seconds since")
    );
    assert_eq!(nc.int_attr(Some("bubble"), "flag_values"), Some(vec![0, 1]));
    assert_eq!(nc.double_attr(None, "model.u_star"), Some(vec![0.45]));
    assert_eq!(nc.double_attr(None, "grid.nx"), Some(vec![120.0]));
    let last = nc.numrecs - 1;
    assert_eq!(nc.doubles("time", Some(last)), vec![s.time]);
    assert_eq!(nc.doubles("steps", Some(last)), vec![s.steps as f64]);
    for (name, a) in [
        ("h", &s.h),
        ("ground", &s.ground),
        ("tau_x", &s.tau_x),
        ("tau_y", &s.tau_y),
        ("qx", &s.qx),
        ("qy", &s.qy),
    ] {
        let v = nc.doubles(name, Some(last));
        let want: Vec<f64> = a.iter().copied().collect();
        assert_eq!(v.len(), want.len(), "{name}");
        assert!(
            v.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()),
            "{name}"
        );
    }
    let bubble = nc.bytes("bubble", Some(last));
    let want: Vec<u8> = s.bubble.iter().map(|&b| u8::from(b)).collect();
    assert_eq!(bubble, want);
    let x = nc.doubles("x", None);
    assert_eq!((x[0], x[119]), (0.5, 119.5));
    assert_eq!(nc.doubles("y_face", None), vec![0.0, 1.0, 2.0, 3.0]);
    // The crate's own reader agrees with the independent one on every record.
    let reader = dunefield::netcdf::Reader::open(dir.join("snapshots.nc")).unwrap();
    assert_eq!(reader.records(), u64::from(nc.numrecs));
    let times = reader.series("time").unwrap();
    for r in 0..nc.numrecs {
        assert_eq!(
            times[r as usize].to_bits(),
            nc.doubles("time", Some(r))[0].to_bits()
        );
        for name in ["h", "qx", "qy"] {
            let got: Vec<u64> = reader
                .field(name, Some(u64::from(r)))
                .unwrap()
                .iter()
                .map(|v| v.to_bits())
                .collect();
            let want: Vec<u64> = nc
                .doubles(name, Some(r))
                .iter()
                .map(|v| v.to_bits())
                .collect();
            assert_eq!(got, want, "{name} record {r}");
        }
    }
    assert!(reader.series("h").is_err() && reader.field("time", None).is_err());
    assert!(reader.field("h", Some(u64::from(nc.numrecs))).is_err());
    // The series has a header with units and one line per record.
    let series = std::fs::read_to_string(dir.join("series.csv")).unwrap();
    assert!(series.starts_with("time_s,time_yr,steps,"));
    assert_eq!(series.lines().count(), 1 + nc.numrecs as usize);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run stopped after a checkpoint and resumed writes the same records and series as a run
/// that was not stopped, and ends on the same state.
#[test]
fn resume_continues_bit_for_bit() {
    let (a, b) = (scratch("resume-a"), scratch("resume-b"));
    let mut whole = Run::new(small(&a, &[])).unwrap();
    whole.run(|_| {}).unwrap();

    let mut stopped = Run::new(small(&b, &[])).unwrap();
    // Past the checkpoint at step 40 and past a snapshot after it: both are undone on resume.
    while stopped.state().steps < 57 {
        assert!(stopped.step().unwrap());
    }
    drop(stopped);
    let mut resumed = Run::resume(b.join("checkpoint"), &[]).unwrap();
    assert_eq!(resumed.state().steps, 40);
    resumed.run(|_| {}).unwrap();
    assert_eq!(resumed.state().h, whole.state().h);
    assert_eq!(resumed.state().steps, whole.state().steps);

    let (na, nb) = (
        NcFile::open(&a.join("snapshots.nc")).unwrap(),
        NcFile::open(&b.join("snapshots.nc")).unwrap(),
    );
    assert_eq!(na.numrecs, nb.numrecs);
    for r in 0..na.numrecs {
        for v in ["time", "h", "qx", "tau_x"] {
            assert_eq!(
                na.doubles(v, Some(r)),
                nb.doubles(v, Some(r)),
                "{v} record {r}"
            );
        }
    }
    let series = |d: &Path| std::fs::read_to_string(d.join("series.csv")).unwrap();
    assert_eq!(series(&a), series(&b));
    // A longer duration on resume is taken, and recorded in the file's attributes.
    let mut longer = Run::resume(b.join("checkpoint"), &[("run.duration", "\"25 d\"")]).unwrap();
    longer.run(|_| {}).unwrap();
    let nb = NcFile::open(&b.join("snapshots.nc")).unwrap();
    assert_eq!(nb.double_attr(None, "run.duration"), Some(vec![25.0 * DAY]));
    assert_eq!(nb.doubles("time", Some(nb.numrecs - 1)), vec![25.0 * DAY]);
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

/// A wind series in a case replaces the constant wind.
#[test]
fn wind_series_drives_the_run() {
    let dir = scratch("wind");
    let case = small(
        &dir,
        &[
            ("wind.u_star", "[0.5, 0.35]"),
            ("wind.durations", "[\"2 d\", \"3 d\"]"),
            ("wind.cycles", "4"),
            ("output.checkpoint_every", "\"off\""),
        ],
    );
    let mut run = Run::new(case).unwrap();
    let mut seen = Vec::new();
    run.run(|_| {}).unwrap();
    let nc = NcFile::open(&dir.join("snapshots.nc")).unwrap();
    for r in 0..nc.numrecs {
        seen.push(nc.doubles("u_star", Some(r))[0]);
    }
    assert!(seen.contains(&0.5) && seen.contains(&0.35), "{seen:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A previous run's snapshots as the initial surface: the last record by default, or any.
#[test]
fn a_netcdf_snapshot_is_an_initial_surface() {
    let (a, b) = (scratch("from-nc-a"), scratch("from-nc-b"));
    let mut first = Run::new(small(
        &a,
        &[
            ("output.checkpoint_every", "\"off\""),
            ("surface.depth", "0.3"),
        ],
    ))
    .unwrap();
    first.run(|_| {}).unwrap();
    let nc = toml_string(&a.join("snapshots.nc").to_string_lossy());
    let next = small(
        &b,
        &[("surface.file", nc.as_str()), ("surface.hills", "[]")],
    );
    let grid = next.grid().unwrap();
    let state = next.initial_state(&grid).unwrap();
    assert_eq!(state.h, first.state().h);
    assert_eq!(state.ground, first.state().ground);
    let start = small(
        &b,
        &[
            ("surface.file", nc.as_str()),
            ("surface.record", "0"),
            ("surface.hills", "[]"),
        ],
    );
    let s0 = start.initial_state(&grid).unwrap();
    let fresh = State::flat(&grid, 0.3)
        .unwrap()
        .with_hill(40.0, 0.0, 2.0, 8.0)
        .unwrap();
    assert_eq!(s0.h, fresh.h);
    let bad = small(
        &b,
        &[
            ("surface.file", nc.as_str()),
            ("surface.record", "99"),
            ("surface.hills", "[]"),
        ],
    );
    let e = bad.initial_state(&grid).unwrap_err().to_string();
    assert!(e.contains("surface.file") && e.contains("record 99"), "{e}");
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

/// The output schedule: 0, the multiples of `every`, the divisions of `count`, the listed
/// times, the log-spaced times with their partners, and the end — ascending, each once.
#[test]
fn output_times_follow_the_schedule() {
    let c = Case::parse_with(
        SMALL,
        "s",
        &[
            ("output.every", "\"8 d\""),
            ("output.count", "4"),
            ("output.times", "[\"3 d\", \"30 d\"]"),
            ("output.log", "{ count = 3, from = 0.01, pairs = true }"),
        ],
    )
    .unwrap();
    let end = 20.0 * DAY;
    let first = 0.5 * DAY;
    let log = [0.01 * end, 0.1 * end, end];
    let mut want = vec![0.0, 8.0 * DAY, 16.0 * DAY, 3.0 * DAY, end];
    want.extend((0..=4).map(|k| end * k as f64 / 4.0));
    want.extend(log);
    want.push(log[0] + ((log[1] - log[0]) / 3.0).max(first));
    want.push(log[1] + ((log[2] - log[1]) / 3.0).max(first));
    want.sort_by(f64::total_cmp);
    let got = c.output_times(first);
    assert!(got.windows(2).all(|w| w[0] < w[1]), "{got:?}");
    for t in &want {
        assert!(
            got.iter().any(|g| (g - t).abs() <= 1e-12 * end),
            "{t} missing in {got:?}"
        );
    }
    assert_eq!(got.last(), Some(&end));
    assert!(got.iter().all(|&t| t <= end));
    let e = Case::parse_with(SMALL, "s", &[("output.log", "{ count = 1, from = 0.1 }")]);
    assert!(e.unwrap_err().to_string().contains("output.log.count"));
}

/// A periodic regime with directions in degrees reaches the forcing, round-trips through the
/// TOML and runs on the periodic profile (sand volume kept) and on an open one.
#[test]
fn a_regime_of_directions_reaches_the_wind_and_runs() {
    let regime = "{ u_star = [0.45, 0.45], direction_deg = [0.0, 30.0], durations = [\"5 d\", \"5 d\"], cycles = 2 }";
    for open in [false, true] {
        let mut over = vec![("wind", regime)];
        if open {
            over.push(("grid.x", "\"open\""));
        }
        let c = Case::parse_with(SMALL, "s", &over).unwrap();
        let again = Case::parse_with(&c.to_toml(), "again", &[]).unwrap();
        assert_eq!(again, c);
        let grid = c.grid().unwrap();
        let mut model = c.model(&grid).unwrap();
        let mut state = c.initial_state(&grid).unwrap();
        model.init(&state).unwrap();
        assert_eq!(state.wind.direction, 0.0);
        // The first phase (along +x) runs; the second (30°) runs on the periodic grid only.
        model.run_until(&mut state, 4.0 * DAY).unwrap();
        state.time = 5.0 * DAY;
        model.sync(&mut state).unwrap();
        assert!((state.wind.direction - 30f64.to_radians()).abs() < 1e-15);
        let before = state.clone();
        model.run_until(&mut state, 6.0 * DAY).unwrap();
        assert!(state.h != before.h && state.time == 6.0 * DAY);
        if !open {
            let (v0, v1) = (before.sand_volume(), state.sand_volume());
            assert!((v1 - v0).abs() <= 1e-12 * v0, "{v0} -> {v1}");
        }
    }
    // Unequal tables are refused with the key's path.
    let bad = "{ u_star = [0.45, 0.45], direction_deg = [0.0], durations = [\"5 d\", \"5 d\"] }";
    let e = Case::parse_with(SMALL, "s", &[("wind", bad)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("wind"), "{e}");
}
