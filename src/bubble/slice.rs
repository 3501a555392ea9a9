//! One slice of the surface: its brinks, the separation streamline from each brink to its
//! reattachment point, and the envelope and mask they give (the equations are in the
//! [module docs](super)).

use super::{Bubble, MAX_LENGTH_FACTOR, Separation};
use crate::error::Error;
use crate::state::{Grid, differences, lowest_value};

/// Relative round-off allowance when testing that a streamline lies on or above the surface.
const HEIGHT_TOLERANCE: f64 = 1e-12;

/// Cells per block of the search for brinks.
const BRINK_BLOCK: usize = 16;

impl Separation {
    /// Envelope and mask of the slice `h` (a row of the surface, or a slice along an oblique
    /// wind) with geometry `geo`, into `env` and `mask`; the bubbles found are pushed with
    /// row `j`.
    pub(super) fn slice(
        &mut self,
        j: usize,
        h: &[f64],
        env: &mut [f64],
        mask: &mut [bool],
        geo: &Slice,
    ) -> Result<(), Error> {
        let (nx, periodic, dx) = (geo.n, geo.periodic, geo.dx);
        env.copy_from_slice(h);
        mask.fill(false);
        if !self.kernel.is_empty() {
            filter_row(&self.kernel, h, &mut self.filtered[..nx], periodic);
        }
        let row_start = self.bubbles.len();
        let mut curve = std::mem::take(&mut self.curve);
        // The lowest point of the slice, which bounds every streamline's length.
        let lowest = lowest_value(h);
        // The downwind slope of every cell once (each serves a cell and its downwind neighbour).
        {
            let f: &[f64] = if self.kernel.is_empty() {
                h
            } else {
                &self.filtered[..nx]
            };
            differences(&mut self.slopes[..nx - 1], &f[1..], &f[..nx - 1], dx);
            self.slopes[nx - 1] = forward_slope(f, nx - 1, periodic, dx);
        }
        // By blocks: a block without a downwind slope steeper than the brink angle holds no
        // brink (the test below needs one at the brink itself) and is skipped.
        let (end, tan_brink) = (geo.brinks.end, self.tan_brink);
        for start in geo.brinks.clone().step_by(BRINK_BLOCK) {
            let block = start..(start + BRINK_BLOCK).min(end);
            let steep = self.slopes[block.clone()]
                .iter()
                .fold(false, |any, &d| any | (d < -tan_brink));
            if !steep {
                continue;
            }
            for i0 in block {
                let here = self.slopes[i0];
                let before = if i0 > 0 {
                    self.slopes[i0 - 1]
                } else if periodic {
                    self.slopes[nx - 1]
                } else {
                    0.0
                };
                if here < -self.tan_brink && before >= -self.tan_brink {
                    let brink = self.snap(h, i0, geo);
                    // Snapping keeps the brinks in order, so a duplicate (two filtered brinks
                    // snapped to one cell) can only be the previous brink of the row, or
                    // (wrapping) its first.
                    let row = &self.bubbles[row_start..];
                    let seen = |b: Option<&Bubble>| b.is_some_and(|b| b.brink == brink);
                    if seen(row.last()) || seen(row.first()) {
                        continue;
                    }
                    match self.streamline(j, brink, lowest, h, env, mask, geo, &mut curve) {
                        Ok(i1) => self.bubbles.push(Bubble {
                            row: j,
                            brink,
                            reattachment: i1,
                        }),
                        Err(e) if self.params.strict => {
                            self.curve = curve;
                            return Err(e);
                        }
                        Err(_) => self.unattached += 1,
                    }
                }
            }
        }
        self.curve = curve;
        Ok(())
    }

    /// `true` where the unfiltered slice `h` itself has a brink at column `i`.
    fn is_brink_of_h(&self, h: &[f64], i: usize, geo: &Slice) -> bool {
        let (nx, periodic, dx) = (geo.n, geo.periodic, geo.dx);
        let before = if i > 0 {
            forward_slope(h, i - 1, periodic, dx)
        } else if periodic {
            forward_slope(h, nx - 1, periodic, dx)
        } else {
            0.0
        };
        forward_slope(h, i, periodic, dx) < -self.tan_brink && before >= -self.tan_brink
    }

    /// Moves a brink found on the filtered slice onto the unfiltered surface (a no-op without a
    /// filter): to the nearest brink of `h` itself within the kernel's half-width (upwind first
    /// on a tie); if there is none, upwind while the windward slope of `h` at the cell is
    /// steeper than `−tan θb` (the cell lies on the slip face).
    fn snap(&self, h: &[f64], i0: usize, geo: &Slice) -> usize {
        if self.kernel.is_empty() {
            return i0;
        }
        let (nx, periodic, dx) = (geo.n, geo.periodic, geo.dx);
        let reach = (self.kernel.len() / 2).max(1).min(nx / 2);
        for r in 0..=reach {
            let up = if periodic {
                Some((i0 + nx - r % nx) % nx)
            } else {
                i0.checked_sub(r)
            };
            let down = if periodic {
                Some((i0 + r) % nx)
            } else {
                Some(i0 + r).filter(|&c| c < nx)
            };
            for c in [up, down].into_iter().flatten() {
                if self.is_brink_of_h(h, c, geo) {
                    return c;
                }
            }
        }
        let mut i0 = i0;
        for _ in 0..nx {
            let prev = if i0 > 0 {
                i0 - 1
            } else if periodic {
                nx - 1
            } else {
                break;
            };
            if (h[i0] - h[prev]) / dx >= -self.tan_brink {
                break;
            }
            i0 = prev;
        }
        i0
    }

    /// Finds the reattachment of the streamline from brink `i0` of the slice `h`, writes it
    /// into the slice's envelope `env` and mask `mask`, and returns its unwrapped column.
    /// `lowest`: the lowest height of the slice; `curve`: scratch for the heights of a
    /// candidate streamline, at least twice the slice's length.
    #[allow(clippy::too_many_arguments)]
    fn streamline(
        &self,
        j: usize,
        i0: usize,
        lowest: f64,
        h: &[f64],
        env: &mut [f64],
        mask: &mut [bool],
        geo: &Slice,
        curve: &mut [f64],
    ) -> Result<usize, Error> {
        let (nx, periodic, dx) = (geo.n, geo.periodic, geo.dx);
        let y0 = h[i0];
        let back = if i0 > 0 {
            (h[i0] - h[i0 - 1]) / dx
        } else if periodic {
            (h[0] - h[nx - 1]) / dx
        } else {
            0.0
        };
        let m0 = back.max(-self.tan_limit);
        // Last candidate: one cell before the brink itself (periodic), or one more domain length
        // of flat continuation beyond the outlet (open) — and no further than
        // `MAX_LENGTH_FACTOR` times the length the slope limit needs to descend from the brink
        // to the lowest point of the slice (module docs, "Length").
        let reach = MAX_LENGTH_FACTOR * (y0 - lowest).max(0.0) / self.tan_limit;
        let reach = (reach / dx).ceil().min(2.0 * nx as f64) as usize + 2;
        let last = if periodic { i0 + nx - 1 } else { 2 * nx - 1 }.min(i0 + reach);
        for i1 in i0 + 2..=last {
            let n = i1 - i0;
            let len = n as f64 * dx;
            let y1 = height(h, i1, periodic);
            let m1 = forward_slope(h, i1, periodic, dx);
            if min_slope((y1 - y0) / len, m0, m1) < -self.tan_limit {
                continue;
            }
            let cubic = Hermite {
                y0,
                y1,
                m0,
                m1,
                len,
            };
            // The streamline's heights, kept for the envelope if it passes.
            let line = &mut curve[..n];
            let above = (1..n).all(|k| {
                let hk = height(h, i0 + k, periodic);
                line[k] = cubic.at(k as f64 / n as f64);
                line[k] >= hk - HEIGHT_TOLERANCE * (1.0 + hk.abs())
            });
            if !above {
                continue;
            }
            let end = if periodic { n } else { n.min(nx - i0) };
            for (k, &s) in line.iter().enumerate().take(end).skip(1) {
                let c = (i0 + k) % nx;
                if s > env[c] {
                    env[c] = s;
                }
                mask[c] = true;
            }
            return Ok(i1);
        }
        Err(Error::NoReattachment {
            j,
            i: i0,
            searched: last - i0 - 1,
        })
    }
}

/// The geometry of a slice: `n` cells `dx` apart, wrapping or open, and the cells where brinks
/// are searched.
pub(super) struct Slice {
    /// Points of the slice.
    pub(super) n: usize,
    /// Their spacing, m.
    pub(super) dx: f64,
    /// Whether the slice wraps (a row of a periodic x axis).
    pub(super) periodic: bool,
    /// The points where brinks are searched.
    pub(super) brinks: std::ops::Range<usize>,
}

impl Slice {
    /// A row of `grid`.
    pub(super) fn row(grid: &Grid) -> Slice {
        Slice {
            n: grid.nx(),
            dx: grid.dx(),
            periodic: grid.x_boundary().is_periodic(),
            brinks: 0..grid.nx(),
        }
    }
}

/// A cubic Hermite segment of length `len` (m) between heights `y0`, `y1` with slopes `m0`, `m1`.
struct Hermite {
    y0: f64,
    y1: f64,
    m0: f64,
    m1: f64,
    len: f64,
}

impl Hermite {
    /// Height at the fraction `t ∈ [0, 1]` of the segment.
    fn at(&self, t: f64) -> f64 {
        let t2 = t * t;
        let t3 = t2 * t;
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h01 = 3.0 * t2 - 2.0 * t3;
        let h10 = t3 - 2.0 * t2 + t;
        let h11 = t3 - t2;
        self.y0 * h00 + self.y1 * h01 + self.len * (self.m0 * h10 + self.m1 * h11)
    }
}

/// Smallest slope `s'(x)` over a Hermite segment with mean slope `mean = (y1 − y0)/L` and end
/// slopes `m0`, `m1`: `s'(t) = a t² + b t + m0`, exactly.
fn min_slope(mean: f64, m0: f64, m1: f64) -> f64 {
    let a = -6.0 * mean + 3.0 * m0 + 3.0 * m1;
    let b = 6.0 * mean - 4.0 * m0 - 2.0 * m1;
    let mut m = m0.min(m1);
    if a > 0.0 {
        let t = -b / (2.0 * a);
        if t > 0.0 && t < 1.0 {
            m = m.min(m0 - b * b / (4.0 * a));
        }
    }
    m
}

/// Height of the slice at unwrapped column `k`: wrapped on a periodic axis, held at the outlet
/// value beyond an open one.
fn height(h: &[f64], k: usize, periodic: bool) -> f64 {
    let nx = h.len();
    if periodic {
        h[k % nx]
    } else {
        h[k.min(nx - 1)]
    }
}

/// Downwind slope `(h[k+1] − h[k]) / dx` at unwrapped column `k` (zero at and beyond an open
/// outlet).
fn forward_slope(h: &[f64], k: usize, periodic: bool, dx: f64) -> f64 {
    let nx = h.len();
    if periodic {
        (h[(k + 1) % nx] - h[k % nx]) / dx
    } else if k + 1 < nx {
        (h[k + 1] - h[k]) / dx
    } else {
        0.0
    }
}

/// Gaussian moving average of `h` into `out` (wrapping, or zero-gradient at open ends).
fn filter_row(kernel: &[f64], h: &[f64], out: &mut [f64], periodic: bool) {
    let nx = h.len() as isize;
    let w = (kernel.len() / 2) as isize;
    for (i, o) in out.iter_mut().enumerate() {
        let mut acc = 0.0;
        for (q, &wt) in kernel.iter().enumerate() {
            let k = i as isize + q as isize - w;
            let k = if periodic {
                k.rem_euclid(nx)
            } else {
                k.clamp(0, nx - 1)
            };
            acc += wt * h[k as usize];
        }
        *o = acc;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `min_slope` against a dense direct sampling of the Hermite derivative.
    #[test]
    fn closed_form_minimum_slope_matches_sampling() {
        for &(y0, y1, m0, m1) in &[
            (5.0, 0.0, 0.18, 0.0),
            (1.0, 0.0, -0.2, 0.1),
            (0.0, 2.0, 0.3, -0.1),
            (3.0, 3.0, 0.5, 0.5),
            (0.0, -1.0, -0.1, -0.3),
        ] {
            let len = 10.0;
            let c = Hermite {
                y0,
                y1,
                m0,
                m1,
                len,
            };
            let n = 100_000;
            let sampled = (0..n)
                .map(|k| {
                    let (a, b) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
                    (c.at(b) - c.at(a)) / ((b - a) * len)
                })
                .fold(f64::INFINITY, f64::min);
            let exact = min_slope((y1 - y0) / len, m0, m1);
            // A chord of 1e-5 of the segment differs from the tangent by O(s'' · 1e-4 m).
            assert!((sampled - exact).abs() < 1e-4, "{sampled} vs {exact}");
        }
    }

    /// The Hermite segment interpolates heights at both ends and slopes at both ends.
    #[test]
    fn hermite_matches_ends() {
        let c = Hermite {
            y0: 2.0,
            y1: -1.0,
            m0: 0.3,
            m1: -0.1,
            len: 7.0,
        };
        assert!((c.at(0.0) - 2.0).abs() < 1e-15);
        assert!((c.at(1.0) + 1.0).abs() < 1e-15);
        let e = 1e-6;
        assert!(((c.at(e) - c.at(0.0)) / (e * 7.0) - 0.3).abs() < 1e-5);
        assert!(((c.at(1.0) - c.at(1.0 - e)) / (e * 7.0) + 0.1).abs() < 1e-5);
    }
}
