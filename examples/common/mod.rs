//! Helpers shared by the examples (`mod common;` in each): the progress bar, the step that lands
//! on the next output time, a CSV cell and a plotting range.
//!
//! Not every example uses every helper, hence the `dead_code` allowance.
#![allow(dead_code)]

use indicatif::{ProgressBar, ProgressStyle};

/// A progress bar over simulated time, `t_end` seconds (position = model time in s).
///
/// # Errors
/// If the template does not parse (never for this one).
pub fn time_bar(t_end: f64) -> Result<ProgressBar, indicatif::style::TemplateError> {
    let bar = ProgressBar::new(t_end.ceil() as u64);
    bar.set_style(ProgressStyle::with_template(
        "{bar:40} {percent:>3}% {msg} [{elapsed_precise} < {eta_precise}]",
    )?);
    Ok(bar)
}

/// The step to take with `remaining` seconds to the next output time and a regular step `dt`:
/// land on the output time, stretching the step by up to 1 % rather than leave a sliver.
pub fn step_towards(remaining: f64, dt: f64) -> f64 {
    if remaining <= dt * 1.01 {
        remaining
    } else {
        dt
    }
}

/// `true` once the model time `t` has reached `target` (to a relative 1e-9).
pub fn reached(t: f64, target: f64) -> bool {
    t >= target * (1.0 - 1e-9)
}

/// A CSV cell: the value to 4 decimals, or empty for `None`.
pub fn opt4(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| format!("{v:.4}"))
}

/// A linear plotting range over the finite values, from `min(lo, 0)` to 5 % above the largest.
pub fn lin_range(v: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if lo.is_finite() && hi > lo {
        (lo.min(0.0))..hi * 1.05
    } else {
        0.0..1.0
    }
}
