//! Runs of a mature dune field at a given step policy, compared dune by dune with a reference
//! run at a small step (`mature_accuracy`, `work_precision`).
//!
//! The field is the developed periodic profile of `dunefield::testing::developed_field` (dunes
//! of 3–7 m on a 2 m sand bed, one per 128 cells). A run's error is, for each dune of the
//! reference's final profile (a crest of its 41-m running mean at least 2 m above the lowest
//! point), how far the run's dune lies behind (−) or ahead of the reference's (the least-squares
//! shift of the profiles within ±60 m of the crest), as a fraction of how far the reference's dune
//! travelled (followed back ten days at a time).

#![allow(dead_code)]

use std::error::Error as StdError;
use std::time::Instant;

use dunefield::analysis::profile_shift;
use dunefield::standard::{StandardParams, standard_model};
use dunefield::{DAY, Error, HOUR, State};
use ndarray::ArrayView1;

/// The processor time this thread has used, s: the scheduler's count
/// (`/proc/thread-self/schedstat`, ns) where there is one, else `None`.
pub fn thread_cpu_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// A clock of processor time where the system has one ([`thread_cpu_seconds`]), else of wall
/// time.
pub struct CpuClock {
    cpu: Option<f64>,
    wall: Instant,
}

impl CpuClock {
    pub fn start() -> Self {
        CpuClock {
            cpu: thread_cpu_seconds(),
            wall: Instant::now(),
        }
    }

    /// Seconds since [`Self::start`]: processor time where there is a processor clock
    /// ([`thread_cpu_seconds`]), else wall time.
    pub fn seconds(&self) -> f64 {
        match (self.cpu, thread_cpu_seconds()) {
            (Some(a), Some(b)) => b - a,
            _ => self.wall.elapsed().as_secs_f64(),
        }
    }
}

/// One run: its steps, the processor time its steps took, and its surface at the end of every
/// day, or only at the end (the last entry is always the final surface).
pub struct Run {
    pub label: String,
    pub steps: usize,
    pub mean_step_h: f64,
    /// Processor (or wall, see [`CpuClock`]) seconds of the stepping loop.
    pub seconds: f64,
    pub days: Vec<Vec<f64>>,
}

impl Run {
    /// The final surface.
    pub fn h(&self) -> &[f64] {
        self.days.last().expect("at least the initial surface")
    }
}

/// A run of the mature field of `length` m at `dx` for `days` with `params` (its scheme and
/// policy), at fixed steps of `dt_hours`, or at the model's proposal before every step for
/// `dt_hours = 0`. With `daily`, the surface at the end of every day is kept.
pub fn run(
    params: &StandardParams,
    length: f64,
    dx: f64,
    days: f64,
    dt_hours: f64,
    label: String,
    daily: bool,
) -> Result<Run, Box<dyn StdError>> {
    let nx = (length / dx).round() as usize;
    let mut state: State = dunefield::testing::developed_field(nx, 1, dx)?;
    let mut model = standard_model(state.grid(), params)?;
    model.init(&state)?;
    let t_end = days * DAY;
    let (mut steps, mut next_sample) = (0usize, DAY);
    let mut surfaces = vec![state.h.iter().copied().collect::<Vec<f64>>()];
    let clock = CpuClock::start();
    while !crate::common::reached(state.time, t_end) {
        let dt = crate::common::fixed_or_proposed(&model, &state, dt_hours)?;
        let step = crate::common::step_towards(t_end - state.time, dt);
        model.step(&mut state, step)?;
        steps += 1;
        if daily && (state.time >= next_sample || crate::common::reached(state.time, t_end)) {
            surfaces.push(state.h.iter().copied().collect());
            next_sample += DAY;
        }
    }
    let seconds = clock.seconds();
    if !daily {
        surfaces.push(state.h.iter().copied().collect());
    }
    Ok(Run {
        label,
        steps,
        mean_step_h: state.time / steps as f64 / HOUR,
        seconds,
        days: surfaces,
    })
}

/// How far `later` lies downwind of `earlier` (cells) on the cells `lo..hi`
/// ([`profile_shift`]).
fn shift(earlier: &[f64], later: &[f64], lo: i64, hi: i64, max: i64) -> Result<f64, Error> {
    profile_shift(
        ArrayView1::from(earlier),
        ArrayView1::from(later),
        lo as isize..hi as isize,
        max as usize,
    )
}

/// The reference run and its dunes: the crest cell of each and how far it travelled, m.
pub struct Reference {
    pub run: Run,
    pub dx: f64,
    pub crests: Vec<usize>,
    pub travel: Vec<f64>,
}

/// One dune of a run against the reference.
pub struct DuneError {
    /// The reference's crest, m.
    pub crest_m: f64,
    /// How far the run's dune lies downwind (+) of the reference's, m.
    pub shift_m: f64,
    /// How far the reference's dune travelled, m.
    pub travel_m: f64,
    /// The run's dune height against the reference's, %.
    pub height_change_pct: f64,
}

/// Half the window of the shift, cells (±60 m).
fn half(dx: f64) -> i64 {
    (60.0 / dx).round() as i64
}

/// Largest shift looked for, cells (30 m).
fn max_shift(dx: f64) -> i64 {
    (30.0 / dx).round() as i64
}

/// The relief within ±60 m of cell `c`, m.
fn height(h: &[f64], c: usize, dx: f64) -> f64 {
    let n = h.len() as i64;
    let half = half(dx);
    let w = (c as i64 - half..c as i64 + half).map(|i| h[i.rem_euclid(n) as usize]);
    let (lo, hi) = w.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    hi - lo
}

impl Reference {
    /// The dunes of `run` (kept daily) and how far each travelled.
    ///
    /// # Errors
    /// If the run ends with no dune 2 m above its lowest point, or a shift is not found.
    pub fn new(run: Run, dx: f64) -> Result<Self, Box<dyn StdError>> {
        let crests = dunefield::testing::dune_crests(run.h(), dx, 41.0, 2.0);
        if crests.is_empty() {
            return Err("the reference ends with no dune 2 m above its lowest point".into());
        }
        let (half, max) = (half(dx), max_shift(dx));
        // Followed back by the shifts that lay the profile of STRIDE days before over the later
        // one (at most 30 m), the last interval shorter. Not day by day: a day's travel is a
        // fraction of a cell, and the sub-cell refinement of `profile_shift` on an evolving slip
        // face is biased at that scale (measured: a daily chain gave 260–310 m in a year at
        // u* = 0.4 m/s and dx = 1 m, where the crests moved ≈ 140 m).
        const STRIDE: usize = 10;
        let last = run.days.len() - 1;
        let mut marks: Vec<usize> = (0..=last).step_by(STRIDE).collect();
        if marks.last() != Some(&last) {
            marks.push(last);
        }
        let travel = crests
            .iter()
            .map(|&c| -> Result<f64, Error> {
                let (mut x, mut d) = (c as f64, 0.0);
                for pair in marks.windows(2).rev() {
                    let at = x.round() as i64;
                    let (earlier, later) = (&run.days[pair[0]], &run.days[pair[1]]);
                    let v = -shift(later, earlier, at - half, at + half, max)?;
                    x -= v;
                    d += v;
                }
                Ok(d * dx)
            })
            .collect::<Result<_, Error>>()?;
        Ok(Reference {
            run,
            dx,
            crests,
            travel,
        })
    }

    /// The heights of the reference's dunes, m.
    pub fn heights(&self) -> Vec<f64> {
        self.crests
            .iter()
            .map(|&c| height(self.run.h(), c, self.dx))
            .collect()
    }

    /// Each dune of `run` against the reference's.
    ///
    /// # Errors
    /// If a shift is not found.
    pub fn compare(&self, run: &Run) -> Result<Vec<DuneError>, Error> {
        let (dx, half, max) = (self.dx, half(self.dx), max_shift(self.dx));
        let reference = self.run.h();
        self.crests
            .iter()
            .zip(&self.travel)
            .map(|(&c, &travel_m)| {
                let s = shift(reference, run.h(), c as i64 - half, c as i64 + half, max)?;
                Ok(DuneError {
                    crest_m: c as f64 * dx,
                    shift_m: dx * s,
                    travel_m,
                    height_change_pct: 100.0
                        * (height(run.h(), c, dx) / height(reference, c, dx) - 1.0),
                })
            })
            .collect()
    }
}

/// The mean of the dunes' shifts as a share of their travel, %.
pub fn mean_relative_shift_pct(dunes: &[DuneError]) -> f64 {
    dunes
        .iter()
        .map(|d| 100.0 * d.shift_m / d.travel_m)
        .sum::<f64>()
        / dunes.len() as f64
}
