//! The rolling on (*Rolling on* in the module docs): the room of a receiver, how far it can
//! rise before its own `|∇h|` exceeds `tan θr`, and the passing on of what lands beyond it.
//! Sand landing on a receiver at the angle beyond its room rolls on down the face in the same
//! round, so a toppling cell relaxes against such a receiver raised by at most its room.

use super::Bouchaud;
use super::topple::{Receivers, Rule, descent};

/// How far a cell of height `c` with neighbours of heights `nbr` (`[W, E, S, N]`, +∞ for a
/// slot without a cell: it is never below the cell) can rise (m) before its own `|∇h|` exceeds
/// `tan θr`, its neighbours held at their heights except a lowest neighbour level with it,
/// which rises with it (the rows of a face uniform across the wind receive alike, so their
/// lateral drop stays zero): 0 if it is at or above `tan θr` already, infinite if no
/// neighbour could ever be below it. Unless `any`, only for a cell at the angle
/// (`|∇h| ≥ tan θr − tolerance`): infinite if it is below the angle by more than the
/// tolerance. `EXACT` as in [`Divisor::of`](super::slope::Divisor::of).
#[inline(always)]
fn room_at<const EXACT: bool>(rule: &Rule, c: f64, nbr: [f64; 4], any: bool) -> f64 {
    // Drop to the lowest real neighbour on an axis (−∞ if the axis has none: a ghost
    // rises with the cell, so its drop stays zero).
    let lowest = |a: f64, b: f64| -> f64 { c - a.min(b) };
    let (dx, dy) = (rule.dx.d, rule.dy.d);
    let (ux, uy) = (lowest(nbr[0], nbr[1]), lowest(nbr[2], nbr[3]));
    let target = rule.target;
    let (sx, sy) = (
        rule.dx.of::<EXACT>(ux.max(0.0)),
        rule.dy.of::<EXACT>(uy.max(0.0)),
    );
    let sq = sx * sx + sy * sy;
    if sq >= target * target {
        return 0.0;
    }
    if !any && rule.band.below(sq) {
        return f64::INFINITY;
    }
    // Rise a with one axis active: (u + a)/d = target. A lowest neighbour level with the
    // cell rises with it (identical rows, a flat axis): that axis stays inactive.
    let (ux, uy) = (
        if ux == 0.0 { f64::NEG_INFINITY } else { ux },
        if uy == 0.0 { f64::NEG_INFINITY } else { uy },
    );
    let one = |u: f64, d: f64| target * d - u;
    if ux == f64::NEG_INFINITY && uy == f64::NEG_INFINITY {
        return f64::INFINITY;
    }
    let (a_x, a_y) = (one(ux, dx), one(uy, dy));
    // The axis that reaches the target first alone, if the other is still inactive there.
    let a1 = a_x.min(a_y);
    let other = if a_x <= a_y { uy } else { ux };
    if other + a1 <= 0.0 {
        return a1.max(0.0);
    }
    // Both active: (ux + a)²/dx² + (uy + a)²/dy² = target².
    let (ix, iy) = (1.0 / (dx * dx), 1.0 / (dy * dy));
    let qa = ix + iy;
    let qb = 2.0 * (ux * ix + uy * iy);
    let qc = ux * ux * ix + uy * uy * iy - target * target;
    let disc = (qb * qb - 4.0 * qa * qc).max(0.0);
    ((-qb + disc.sqrt()) / (2.0 * qa)).max(0.0)
}

impl Bouchaud {
    /// The heights of the neighbours of `m` in `h`, +∞ for a slot without a cell.
    #[inline]
    fn neighbour_heights<const PROFILE: bool>(&self, h: &[f64], m: usize) -> [f64; 4] {
        self.neighbours_of::<PROFILE>(m)
            .map(|q| q.map_or(f64::INFINITY, |q| h[q]))
    }

    /// The room of receiver `m` for the lookahead of a topple: the rise that brings `m` to
    /// `tan θr` ([`room_at`] whatever its slope now) if each of its receivers (its lowest
    /// neighbour on each axis, if below it) is *at the angle* ([`Self::room`] finite: what lands
    /// there rolls on, so `m` ends exactly raised by its room); otherwise infinite (`m` keeps
    /// what lands, as in a plain topple). This second level keeps the end state exact where the
    /// rolling sand comes to rest (the foot of a face, the flanks of a growing pile): there the
    /// plain rule applies.
    #[inline(always)]
    pub(super) fn pass_through_room<const EXACT: bool, const PROFILE: bool>(
        &self,
        h: &[f64],
        m: usize,
    ) -> f64 {
        let hm = h[m];
        let nb = self.neighbours_of::<PROFILE>(m);
        let heights = nb.map(|q| q.map_or(f64::INFINITY, |q| h[q]));
        for s0 in [0, 2] {
            // The receivers of m on this axis: its lower neighbour(s) there, if below m.
            let low = heights[s0].min(heights[s0 + 1]);
            if low >= hm {
                continue;
            }
            for q in [nb[s0], nb[s0 + 1]].into_iter().flatten() {
                if h[q] == low && self.room::<EXACT, PROFILE>(h, q) == f64::INFINITY {
                    return f64::INFINITY;
                }
            }
        }
        room_at::<EXACT>(&self.rule, hm, heights, true)
    }

    /// [`room_at`] of cell `m` at the angle: how far it can rise (m) before its own `|∇h|`
    /// exceeds `tan θr`, if it is at the angle (`|∇h| ≥ tan θr − tolerance`), else infinite.
    fn room<const EXACT: bool, const PROFILE: bool>(&self, h: &[f64], m: usize) -> f64 {
        room_at::<EXACT>(
            &self.rule,
            h[m],
            self.neighbour_heights::<PROFILE>(h, m),
            false,
        )
    }
}

/// A cell queued for the rolling on of a round, by its height at the start of the round (the
/// highest first; sand rolls only to lower cells), then its index.
#[derive(Debug, Clone, Copy)]
pub(super) struct Queued(pub(super) f64, pub(super) usize);

impl PartialEq for Queued {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other).is_eq()
    }
}

impl Eq for Queued {}

impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Queued {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0).then(self.1.cmp(&other.1))
    }
}

impl Bouchaud {
    /// The rolling on of a round, after its moves are planned and limited: a cell that
    /// receives more sand than its room ([`Self::pass_through_room`], the rise the givers'
    /// plans took it to keep) keeps its room and passes the rest on to its own receivers along
    /// its steepest descent, cell by cell down the face, in the same round — unless it topples
    /// in the round or has no receiver, and then it keeps all. `pass[c]` holds what `c` passes
    /// to each slot; a pass never raises a receiver above the passer's new height (a pass so
    /// bounded leaves the rest with the passer). `EXACT` as in
    /// [`Divisor::of`](super::slope::Divisor::of).
    pub(super) fn roll_on<const EXACT: bool, const PROFILE: bool>(&mut self, h: &[f64], g: &[f64]) {
        // Only a receiver given more than its room passes on, unless passes reach it too: it
        // is queued then.
        for idx in 0..self.touched.len() {
            let k = self.touched[idx];
            if self.room_of[k] < f64::INFINITY && self.gained::<PROFILE>(k) > self.room_of[k] {
                self.queued[k] = true;
                self.queue.push(Queued(h[k], k));
            }
        }
        while let Some(Queued(hc, c)) = self.queue.pop() {
            self.queued[c] = false;
            // A giver of this round keeps what lands on it: its own move was planned against
            // its receivers keeping no more than their rooms.
            if self.out[c] != [0.0; 4] {
                continue;
            }
            let arrived = self.gained::<PROFILE>(c) + self.passed_in::<PROFILE>(c);
            let room = if self.room_of[c].is_nan() {
                self.pass_through_room::<EXACT, PROFILE>(h, c)
            } else {
                self.room_of[c]
            };
            if arrived <= room {
                continue;
            }
            let (st, nb) = self.stencil::<PROFILE>(h, g, c);
            let receivers = Receivers::of(&st);
            let fx = descent(&self.rule, receivers.slopes::<EXACT>(&self.rule));
            // (NaN: no receiver; the cell keeps it all.)
            if fx.is_nan() {
                continue;
            }
            let mut flows = receivers.flows(fx, arrived - room);
            // No pass raises its receiver above the passer's new height, `hc + room`.
            let top = hc + room;
            for s in 0..4 {
                if flows[s] > 0.0
                    && let Some(r) = nb[s]
                {
                    flows[s] = flows[s].min((top - h[r]).max(0.0));
                }
            }
            self.pass[c] = flows;
            self.rolling[c] = true;
            self.touch(c);
            for s in 0..4 {
                if flows[s] > 0.0
                    && let Some(r) = nb[s]
                {
                    self.rolling[r] = true;
                    self.touch(r);
                    if !self.queued[r] {
                        self.queued[r] = true;
                        self.queue.push(Queued(h[r], r));
                    }
                }
            }
        }
    }

    /// What `k` receives in this round's (limited) moves: `(i_W + i_E) + (i_S + i_N)`.
    #[inline(always)]
    pub(super) fn gained<const PROFILE: bool>(&self, k: usize) -> f64 {
        let nb = self.neighbours_of::<PROFILE>(k);
        let received = |s: usize| match nb[s] {
            Some(m) if self.out[m][s ^ 1] > 0.0 => self.out[m][s ^ 1] * self.scale[k],
            _ => 0.0,
        };
        (received(0) + received(1)) + (received(2) + received(3))
    }

    /// What `k` receives in this round's rolling on: `(p_W + p_E) + (p_S + p_N)`.
    #[inline(always)]
    pub(super) fn passed_in<const PROFILE: bool>(&self, k: usize) -> f64 {
        let nb = self.neighbours_of::<PROFILE>(k);
        // (Only a cell flagged as rolling passes: the flags stay in cache, the passes may not.)
        let received = |s: usize| match nb[s] {
            Some(m) if self.rolling[m] => self.pass[m][s ^ 1],
            _ => 0.0,
        };
        (received(0) + received(1)) + (received(2) + received(3))
    }
}

#[cfg(test)]
mod tests {
    use crate::avalanche::{AvalancheParams, Bouchaud};
    use crate::surface::BoundaryKind::Open;
    use crate::surface::Grid;

    /// `room` is the rise that brings a cell at the angle exactly to `tan θr`: checked against
    /// a bisection on the slope measure itself, for cells whose drops make x alone, y alone
    /// or both axes active at the root, and 0 / ∞ outside the band of the tolerance.
    #[test]
    fn room_is_the_rise_to_the_relaxed_angle() {
        let grid = Grid::new(3, 3, 1.0, 2.0, Open, Open).unwrap();
        let b = Bouchaud::new(&grid, AvalancheParams::default()).unwrap();
        let t = b.rule.target;
        let tol = b.params.tolerance;
        // The rise of cell 4 by bisection on the slope measure, its neighbours level with it
        // rising with it.
        let bisect = |h: &[f64]| {
            let (mut lo, mut hi) = (0.0, 10.0);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                let mut g = h.to_vec();
                for k in [1, 3, 4, 5, 7] {
                    if h[k] == h[4] {
                        g[k] += mid;
                    }
                }
                if b.slope::<false>(&g, 4) > t {
                    hi = mid
                } else {
                    lo = mid
                }
            }
            0.5 * (lo + hi)
        };
        // Centre cell 4 at height c; its W neighbour (3) and S neighbour (1) set the drops.
        let cases = [
            // x only (S above the cell), y only (dy = 2; W level with the cell), and both.
            (t - 0.5 * tol, -5.0),
            (0.0, 2.0 * t - 0.3 * tol),
            (0.6, 2.0 * ((t * t - 0.36).sqrt() - 0.3 * tol)),
        ];
        for (drop_x, drop_y) in cases {
            let mut h = vec![1.0 + 100.0; 9];
            h[4] = 1.0;
            h[3] = 1.0 - drop_x;
            h[1] = 1.0 - drop_y;
            let s0 = b.slope::<false>(&h, 4);
            assert!(
                s0 < t && s0 >= t - tol,
                "case ({drop_x}, {drop_y}) not in the band"
            );
            let r = b.room::<false, false>(&h, 4);
            assert!(b.rule.exact);
            assert_eq!(b.room::<true, false>(&h, 4).to_bits(), r.to_bits());
            assert!(r > 0.0);
            let expect = bisect(&h);
            assert!(
                (r - expect).abs() < 1e-12,
                "room {r} vs bisection {expect} ({drop_x}, {drop_y})"
            );
        }
        // Already steeper than the angle: no room. Well below it: unbounded.
        let mut h = vec![5.0; 9];
        h[3] = 5.0 - 2.0 * t;
        assert_eq!(b.room::<false, false>(&h, 4), 0.0);
        h[3] = 5.0 - 0.5 * t;
        assert_eq!(b.room::<false, false>(&h, 4), f64::INFINITY);
    }
}
