//! Memory: the standard model's estimate against the resident peak measured on Linux, and a
//! grid too large for the process refused with an error instead of an abort.
//!
//! Each measurement runs in a child process of its own (this test binary, started again with
//! `DUNEFIELD_MEMORY_CHILD` set), so that its peak resident size is its own.
#![cfg(target_os = "linux")]

use std::process::Command;

use dunefield::Error;
use dunefield::State;
use dunefield::avalanche::{AvalancheParams, Bouchaud};
use dunefield::shear::{ShearParams, WengFourier};
use dunefield::standard::{StandardParams, memory_estimate, standard_model};
use dunefield::surface::{BoundaryKind, Grid};

const CHILD: &str = "DUNEFIELD_MEMORY_CHILD";

/// A `Name:   123 kB` line of `/proc/self/status`, in bytes.
fn status(name: &str) -> u64 {
    let text = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = text.lines().find(|l| l.starts_with(name)).unwrap();
    line.split_whitespace()
        .nth(1)
        .unwrap()
        .parse::<u64>()
        .unwrap()
        * 1024
}

fn kind(c: char) -> BoundaryKind {
    if c == 'o' {
        BoundaryKind::Open
    } else {
        BoundaryKind::Periodic
    }
}

/// Runs this binary's test `name` in a child process with `case` in [`CHILD`], under `sh -c
/// prefix`, and returns its standard output.
fn child(name: &str, case: &str, prefix: &str) -> String {
    let exe = std::env::current_exe().unwrap();
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!("{prefix} exec \"$0\" \"$@\""))
        .arg(exe)
        .args(["--exact", name, "--nocapture", "--test-threads=1"])
        .env(CHILD, case)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "child {case} failed: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// The value after `key=` in a child's output.
fn field(out: &str, key: &str) -> f64 {
    let start = out
        .find(&format!("{key}="))
        .unwrap_or_else(|| panic!("{key} in {out}"))
        + key.len()
        + 1;
    out[start..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

/// In a child: builds the standard model on the case's grid, takes two steps over a field of
/// hills, and prints the resident peak and the estimate, both per cell.
#[test]
fn measure_one_case() {
    let Ok(case) = std::env::var(CHILD) else {
        return;
    };
    let Some(case) = case.strip_prefix("measure:") else {
        return;
    };
    let parts: Vec<&str> = case.split(',').collect();
    let (nx, ny): (usize, usize) = (parts[0].parse().unwrap(), parts[1].parse().unwrap());
    let kinds: Vec<char> = parts[2].chars().collect();
    let grid = Grid::new(nx, ny, 1.0, 1.0, kind(kinds[0]), kind(kinds[1])).unwrap();
    let params = StandardParams::default();
    let before = status("VmRSS:");
    let mut state = State::flat(&grid, 0.5)
        .unwrap()
        .with_random_hills(nx * ny / 400 + 1, 3.0, 6.0, 7)
        .unwrap();
    let mut model = standard_model(&grid, &params).unwrap();
    model.init(&state).unwrap();
    let dt = model.stable_dt(&state).unwrap();
    model.run(&mut state, dt, 2).unwrap();
    let peak = status("VmHWM:");
    let cells = (nx * ny) as f64;
    let estimate = memory_estimate(&grid, &params).unwrap() as f64;
    println!(
        "peak={} estimate={}",
        (peak - before) as f64 / cells,
        estimate / cells
    );
}

#[test]
fn the_estimate_is_within_1_5x_of_the_measured_peak() {
    if std::env::var(CHILD).is_ok() {
        return;
    }
    // Profiles and 2-D grids, periodic and open (x, y).
    for case in [
        "32768,1,pp",
        "32768,1,op",
        "256,256,pp",
        "256,256,op",
        "256,256,po",
        "256,256,oo",
    ] {
        let out = child("measure_one_case", &format!("measure:{case}"), "");
        let (peak, estimate) = (field(&out, "peak"), field(&out, "estimate"));
        println!("{case}: peak {peak:.0} B/cell, estimate {estimate:.0} B/cell");
        assert!(
            estimate <= 1.5 * peak && peak <= 1.5 * estimate,
            "{case}: estimate {estimate} B/cell, measured peak {peak} B/cell"
        );
    }
}

/// In a child under an address-space limit: a grid whose state fits but whose model does not.
#[test]
fn refuse_one_case() {
    let Ok(case) = std::env::var(CHILD) else {
        return;
    };
    if case != "refuse" {
        return;
    }
    let open = BoundaryKind::Open;
    let grid = Grid::new(4096, 4096, 1.0, 1.0, open, open).unwrap();
    let params = StandardParams::default();
    let Err(err) = standard_model(&grid, &params) else {
        panic!("a model too large was built");
    };
    assert!(
        matches!(
            err,
            Error::GridTooLarge {
                nx: 4096,
                ny: 4096,
                ..
            }
        ),
        "{err}"
    );
    // Built directly, each component asks for its buffers and gets an error, not an abort.
    let err = WengFourier::new(&grid, ShearParams::default()).unwrap_err();
    assert!(matches!(err, Error::OutOfMemory { .. }), "{err}");
    let err = Bouchaud::new(&grid, AvalancheParams::default()).unwrap_err();
    assert!(matches!(err, Error::OutOfMemory { .. }), "{err}");
    println!("refused: {err}");
}

#[test]
fn a_model_too_large_for_the_process_is_an_error() {
    if std::env::var(CHILD).is_ok() {
        return;
    }
    // 1.8 GiB of address space: the 4096² state (1.4 GB) fits, the shear's four padded spectra
    // (2.1 GB) and the avalanche scratch (1.9 GB) do not.
    let out = child("refuse_one_case", "refuse", "ulimit -v 1800000 &&");
    assert!(out.contains("refused: could not allocate"), "{out}");
}
