//! One topple: the move of a single over-steep cell, as a function of its stencil alone (the
//! cell, its ground, its four neighbours and the room of its receivers), and the room of a
//! receiver. The rule is that of the module docs' *The relaxation*; [`Bouchaud`] gathers the
//! stencils of a round from the surface and applies their moves.

use super::Bouchaud;
use super::slope::{Divisor, RootBound};

/// Newton iterations per topple (the local problem is piecewise quadratic; 2–4 suffice).
const NEWTON_ITERATIONS: usize = 40;

/// Rounds of the fixed point that takes the x/y split of a topple from the drops it leaves.
const SPLIT_ROUNDS: usize = 4;

/// What a topple takes from the grid and the parameters: the spacings, the trigger slope and
/// the slope a toppling cell relaxes to.
#[derive(Debug, Clone, Copy)]
pub(super) struct Rule {
    /// Division by `dx`, `dy`, `dx²` and `dy²` (see [`Divisor`]).
    pub(super) dx: Divisor,
    pub(super) dy: Divisor,
    pub(super) dx2: Divisor,
    pub(super) dy2: Divisor,
    /// Whether all four divisors are powers of two (so that `EXACT` may be used).
    pub(super) exact: bool,
    /// `tan θ + tolerance`: a cell topples only if its `|∇h|` exceeds it.
    pub(super) threshold: f64,
    /// `tan θr`, the slope a toppling cell relaxes to.
    pub(super) target: f64,
    /// The slope tolerance of [`AvalancheParams`](super::AvalancheParams).
    pub(super) tolerance: f64,
    /// `tan θr − tolerance`, the lower edge of the band of a cell at the angle, as a bound on
    /// the root of a squared slope.
    pub(super) band: RootBound,
    /// [`Rule::threshold`] as a bound on the root of a squared slope.
    pub(super) steep: RootBound,
}

impl Rule {
    /// The rule for spacings `dx`, `dy`, `tan θ`, `tan θr` and the tolerance.
    pub(super) fn new(dx: f64, dy: f64, tan_repose: f64, tan_relaxed: f64, tolerance: f64) -> Self {
        let per = [dx, dy, dx * dx, dy * dy].map(Divisor::new);
        Rule {
            dx: per[0],
            dy: per[1],
            dx2: per[2],
            dy2: per[3],
            exact: per.iter().all(|p| p.exact()),
            threshold: tan_repose + tolerance,
            target: tan_relaxed,
            tolerance,
            band: RootBound::new(tan_relaxed - tolerance),
            steep: RootBound::new(tan_repose + tolerance),
        }
    }
}

/// A cell and its four neighbours in the slots `[W, E, S, N]`, as a topple sees them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Stencil {
    /// The height of the cell (m).
    pub(super) h: f64,
    /// Its non-erodible ground (m), at most `h`: it gives at most `h − ground`.
    pub(super) ground: f64,
    /// The height of the neighbour in each slot (m); `None` where the slot holds no other cell
    /// (an open edge's ghost, or a periodic axis of one cell): its drop is zero and it receives
    /// nothing.
    pub(super) nbr: [Option<f64>; 4],
    /// Whether the two slots of the axis `[x, y]` hold the same cell (a periodic axis of two
    /// cells): that cell then receives in its first slot only.
    pub(super) twin: [bool; 2],
    /// The room of the neighbour in each slot if it is a receiver ([`Receivers`]): the
    /// rise it keeps of what lands on it, the rest rolling on (∞: it keeps all). Read only for
    /// the receivers.
    pub(super) room: [f64; 4],
}

/// The receivers of one axis: the first, the second of a tie between two distinct cells, and
/// the drop to them (0 and no receiver if no neighbour on the axis is below the cell).
type Axis = (Option<usize>, Option<usize>, f64);

impl Stencil {
    /// The height of slot `s` (the cell's own for a slot without a cell).
    #[inline]
    fn height(&self, s: usize) -> f64 {
        self.nbr[s].unwrap_or(self.h)
    }

    /// The receivers along the axis of slots `(s0, s0 + 1)`: the lower neighbour(s), if below
    /// the cell.
    #[inline]
    fn axis(&self, s0: usize) -> Axis {
        let (a, b) = (s0, s0 + 1);
        let (ha, hb) = (self.height(a), self.height(b));
        let low = ha.min(hb);
        let drop = self.h - low;
        if drop <= 0.0 {
            return (None, None, 0.0);
        }
        let (real_a, real_b) = (self.nbr[a].is_some(), self.nbr[b].is_some());
        match (ha == low && real_a, hb == low && real_b) {
            (true, true) if !self.twin[s0 / 2] => (Some(a), Some(b), drop),
            (true, _) => (Some(a), None, drop),
            (false, true) => (Some(b), None, drop),
            (false, false) => (None, None, 0.0),
        }
    }

    /// The share of each slot within its axis (ties halve; both slots of a twin axis hold the
    /// one receiver) given the receivers of the two axes.
    #[inline]
    fn shares(&self, x: Axis, y: Axis) -> [f64; 4] {
        let share = |s: usize, (r1, r2, _): Axis| -> f64 {
            let is = |r: Option<usize>| r.is_some_and(|r| r == s || self.twin[s / 2]);
            if self.nbr[s].is_none() || (!is(r1) && !is(r2)) {
                0.0
            } else if r2.is_some() {
                0.5
            } else {
                1.0
            }
        };
        [share(0, x), share(1, x), share(2, y), share(3, y)]
    }
}

/// The receivers of a stencil along each axis ([`Stencil::axis`]) and each slot's share
/// within its axis ([`Stencil::shares`]): found once by [`Bouchaud::plan`] for the rooms it
/// fetches, and used by the topple.
#[derive(Debug, Clone, Copy)]
pub(super) struct Receivers {
    x: Axis,
    y: Axis,
    shares: [f64; 4],
}

impl Receivers {
    #[inline(always)]
    pub(super) fn of(st: &Stencil) -> Self {
        // Along each axis the lower neighbour(s), if below the cell.
        let (x, y) = (st.axis(0), st.axis(2));
        Receivers {
            x,
            y,
            shares: st.shares(x, y),
        }
    }

    /// Whether slot `s` holds a receiver (its room is read).
    #[inline(always)]
    pub(super) fn at(&self, s: usize) -> bool {
        self.shares[s] > 0.0
    }
}

/// The move of the cell of `st` if it holds sand and is steeper than the rule's threshold: the
/// volume (m of height) it gives to each neighbour slot `[W, E, S, N]`. Each receiver appears
/// in one slot only (a twin axis: its first slot). `None` if the cell does not topple.
///
/// The cell lowers by the `δ` that brings its own `|∇h|` to `tan θr` after each receiver has
/// risen by `min(gain · δ, room)`, `gain` its share of the move; the x/y split is that of the
/// fluxes through the faces, `(Dx/dx)·dy : (Dy/dy)·dx`, of the drops the move leaves. `δ` is at
/// most the cell's sand and never raises a receiver above the cell.
///
/// `receivers` are those of `st` ([`Receivers::of`]). `EXACT`: divide by the spacings through
/// their reciprocals ([`Divisor`]; only where [`Rule::exact`]).
#[inline(always)]
pub(super) fn topple<const EXACT: bool>(
    rule: &Rule,
    st: &Stencil,
    receivers: Receivers,
) -> Option<[f64; 4]> {
    let c = st.h;
    let sand = c - st.ground;
    if sand <= 0.0 {
        return None;
    }
    let real = |s: usize| st.nbr[s].is_some();
    let (dx, dy) = (rule.dx.d, rule.dy.d);
    let Receivers { x, y, shares } = receivers;
    let ((_, _, drop_x), (_, _, drop_y)) = (x, y);
    let (sx, sy) = receivers.slopes::<EXACT>(rule);
    let slope = (sx * sx + sy * sy).sqrt();
    if slope <= rule.threshold {
        return None;
    }
    // Share of each neighbour slot within its axis (ties halve), and the room of each
    // receiver that is at the angle (and drains onto cells at the angle): sand landing on
    // it beyond that room rolls on, so the cell relaxes against the receiver raised by at
    // most its room. Other receivers keep what lands (room ∞).
    let heights = [st.height(0), st.height(1), st.height(2), st.height(3)];
    let mut rooms = [f64::INFINITY; 4];
    for s in 0..4 {
        if shares[s] > 0.0 && real(s) {
            rooms[s] = st.room[s];
        }
    }
    let target = rule.target;
    let stop = 0.25 * target * rule.tolerance;
    // Drop along the axis of slots (s0, s1) after lowering δ with the given gains, its
    // derivative in δ, and the slot it is taken at (4 if none is below): each receiver
    // rises by min(gain·δ, room).
    let axis_drop = |gains: &[f64; 4], delta: f64, s0: usize, s1: usize| {
        let mut best = (0.0, 0.0, 4);
        for s in [s0, s1] {
            if real(s) {
                let landed = gains[s] * delta;
                let (rise, slope) = if landed < rooms[s] {
                    (landed, -(1.0 + gains[s]))
                } else {
                    (rooms[s], -1.0)
                };
                let d = (c - delta) - (heights[s] + rise);
                if d > best.0 {
                    best = (d, slope, s);
                }
            }
        }
        best
    };
    // At δ = 0 nothing has landed (gain · 0 = 0 whatever the split), so the drops and the
    // slots they are taken at are those of every split round; only their derivatives
    // depend on the gains: −(1 + gain) if the slot has room, else −1 (as in `axis_drop`).
    let (ax0, _, slot_x0) = axis_drop(&[0.0; 4], 0.0, 0, 1);
    let (ay0, _, slot_y0) = axis_drop(&[0.0; 4], 0.0, 2, 3);
    let slope_at_zero = |gains: &[f64; 4], s: usize| match s {
        4 => 0.0,
        s if 0.0 < rooms[s] => -(1.0 + gains[s]),
        _ => -1.0,
    };
    // (Dx/dx, Dy/dy), φ and φ′ from each axis' drop and its derivative in δ.
    let phi = |(ax, dax): (f64, f64), (ay, day): (f64, f64)| {
        let (qx, qy) = (rule.dx.of::<EXACT>(ax), rule.dy.of::<EXACT>(ay));
        let v = qx.powi(2) + qy.powi(2) - target * target;
        let dv = rule.dx2.of::<EXACT>(2.0 * ax * dax) + rule.dy2.of::<EXACT>(2.0 * ay * day);
        ((qx, qy), v, dv)
    };
    let drops = |gains: &[f64; 4], delta: f64| {
        let (ax, dax, _) = axis_drop(gains, delta, 0, 1);
        let (ay, day, _) = axis_drop(gains, delta, 2, 3);
        ((ax, dax), (ay, day))
    };
    // Share of the x-receivers: the flux through the x faces, (Dx/dx)·dy : (Dy/dy)·dx,
    // taken from the drops the move leaves (the steepest descent of the relaxed cell; a
    // transient side drop that the move itself removes sends nothing sideways). A few
    // fixed-point rounds, starting from the present drops.
    //
    // Where the move stops at the level of a receiver on one axis (the bound "never raise
    // a receiver above the cell") while the cell is still over-steep, that axis' share
    // would only shrink from one split round to the next, and the cell give no more than
    // that receiver's drop: a brink cell holding a step's deposit, 0.3 m above the angle
    // with a neighbour row's brink 0.1 m below it, gave 0.1 m per topple. So the axis is
    // dropped (its receiver gets nothing) and the move solved again without it; kept if
    // that receiver then stands at or above the cell (no drop to it left, so no share by
    // the rule above), else the split is found by the fixed point alone, from the start.
    let fx_start = descent(rule, (sx, sy));
    let mut fx;
    let mut delta;
    let mut allow_drop = true;
    'split: loop {
        fx = fx_start;
        delta = 0.0f64;
        let mut dropped = false;
        for round in 0..=SPLIT_ROUNDS {
            let fy = 1.0 - fx;
            let gains = [
                shares[0] * fx,
                shares[1] * fx,
                shares[2] * fy,
                shares[3] * fy,
            ];
            // Largest lowering that keeps every receiver at or below c, and the sand
            // available; `bound`: the slot whose receiver sets it (4: the sand).
            let mut delta_max = sand;
            let mut bound = 4;
            for s in 0..4 {
                if gains[s] > 0.0 {
                    let level = (c - heights[s]) / (1.0 + gains[s]);
                    if level < delta_max {
                        delta_max = level;
                        bound = s;
                    }
                }
            }
            // Newton on φ(δ) = |∇h|²(δ) − tan²θr, convex and decreasing (each receiver
            // rises by min(gain·δ, room), concave in δ): from δ = 0 it approaches the root
            // from below, so the cell does not lower past the relaxed angle against the
            // receivers' assumed rise. `at` keeps (Dx/dx, Dy/dy) at δ while φ was last
            // evaluated there.
            delta = 0.0;
            let mut at = None;
            for iteration in 0..NEWTON_ITERATIONS {
                let (x, y) = if iteration == 0 {
                    (
                        (ax0, slope_at_zero(&gains, slot_x0)),
                        (ay0, slope_at_zero(&gains, slot_y0)),
                    )
                } else {
                    drops(&gains, delta)
                };
                let (slopes, v, dv) = phi(x, y);
                at = Some(slopes);
                if v <= stop || dv >= 0.0 {
                    break;
                }
                let next = (delta - v / dv).min(delta_max);
                if next <= delta {
                    break;
                }
                delta = next;
                at = None;
                if delta >= delta_max {
                    break;
                }
            }
            // (`steep`: φ above the stop where the Newton ended on the bound.)
            let ((qx, qy), steep) = match at {
                Some(slopes) => (slopes, false),
                None => {
                    let (x, y) = drops(&gains, delta);
                    let (slopes, v, _) = phi(x, y);
                    (slopes, v > stop)
                }
            };
            let (wx, wy) = (qx * dy, qy * dx);
            if wx + wy <= 0.0 {
                break;
            }
            let fx_new = wx / (wx + wy);
            if dropped {
                // The move without the dropped axis: kept if no drop to it is left.
                if fx_new == fx {
                    break;
                }
                allow_drop = false;
                continue 'split;
            }
            // Stopped at the level of a receiver while still over-steep (the Newton ended
            // on the bound, not at the root): the split without that receiver's axis, if
            // the other axis has a receiver. (A restart after a rejected drop repeats the
            // rounds before it; 0.7–1.6 % of the topples on the standard step's surfaces.)
            if allow_drop && steep && delta >= delta_max {
                let without = match bound {
                    0 | 1 if fx > 0.0 && drop_y > 0.0 => Some(0.0),
                    2 | 3 if fx < 1.0 && drop_x > 0.0 => Some(1.0),
                    _ => None,
                };
                if let Some(f) = without {
                    (fx, dropped) = (f, true);
                    continue;
                }
            }
            // An axis whose drop the move removes gets nothing; re-solve without it, since
            // "never raise a receiver above the cell" bound δ by that (tiny) drop.
            let axis_dropped = (fx_new == 1.0 && fx < 1.0) || (fx_new == 0.0 && fx > 0.0);
            if ((fx_new - fx).abs() <= 1e-9 && !axis_dropped) || round + 1 >= SPLIT_ROUNDS {
                break;
            }
            fx = fx_new;
        }
        break;
    }
    if delta <= 0.0 {
        return None;
    }
    // All the sand if the move takes it all (the giver then settles on the ground).
    Some(receivers.flows(fx, delta.min(sand)))
}

impl Receivers {
    /// The volume `amount` sent to the receivers, the share `fx` to the x-receivers (all of it
    /// if `fx = 1`), each axis' volume halved between the two of a tie: per slot `[W, E, S, N]`.
    #[inline(always)]
    pub(super) fn flows(&self, fx: f64, amount: f64) -> [f64; 4] {
        let fy = 1.0 - fx;
        let to_x = if fy == 0.0 { amount } else { fx * amount };
        let to_y = amount - to_x;
        let mut flows = [0.0; 4];
        for ((r1, r2, _), amount) in [(self.x, to_x), (self.y, to_y)] {
            if amount <= 0.0 {
                continue;
            }
            if let Some(r1) = r1 {
                match r2 {
                    Some(r2) => {
                        let half = 0.5 * amount;
                        flows[r1] = half;
                        flows[r2] = amount - half;
                    }
                    None => flows[r1] = amount,
                }
            }
        }
        flows
    }

    /// The present drops along x and y over the spacings, `(Dx/dx, Dy/dy)`.
    #[inline(always)]
    pub(super) fn slopes<const EXACT: bool>(&self, rule: &Rule) -> (f64, f64) {
        (rule.dx.of::<EXACT>(self.x.2), rule.dy.of::<EXACT>(self.y.2))
    }
}

/// The share of the x-receivers along the steepest descent of the drops over the spacings
/// `(sx, sy)` ([`Receivers::slopes`]), `(Dx/dx)·dy : (Dy/dy)·dx` (NaN where the cell has no
/// drop).
#[inline(always)]
pub(super) fn descent(rule: &Rule, (sx, sy): (f64, f64)) -> f64 {
    let (dx, dy) = (rule.dx.d, rule.dy.d);
    sx * dy / (sx * dy + sy * dx)
}

impl Bouchaud {
    /// The stencil of cell `k` of `h` over the ground `g` (rooms ∞), and its neighbours.
    #[inline(always)]
    pub(super) fn stencil<const PROFILE: bool>(
        &self,
        h: &[f64],
        g: &[f64],
        k: usize,
    ) -> (Stencil, [Option<usize>; 4]) {
        let nb = self.neighbours_of::<PROFILE>(k);
        let twin = |a: usize| nb[a].is_some() && nb[a] == nb[a + 1];
        let st = Stencil {
            h: h[k],
            ground: g[k],
            nbr: nb.map(|m| m.map(|m| h[m])),
            twin: [twin(0), twin(2)],
            room: [f64::INFINITY; 4],
        };
        (st, nb)
    }

    /// The move of cell `k` of `h` over the ground `g`: [`topple`] of its stencil, with the
    /// room of each receiver from [`Self::pass_through_room`]; computed from `h` alone.
    pub(super) fn plan<const EXACT: bool, const PROFILE: bool>(
        &self,
        h: &[f64],
        g: &[f64],
        k: usize,
    ) -> Option<([f64; 4], [f64; 4])> {
        let (mut st, nb) = self.stencil::<PROFILE>(h, g, k);
        let receivers = Receivers::of(&st);
        for (s, m) in nb.into_iter().enumerate() {
            if let (true, Some(m)) = (receivers.at(s), m) {
                st.room[s] = self.pass_through_room::<EXACT, PROFILE>(h, m);
            }
        }
        topple::<EXACT>(&self.rule, &st, receivers).map(|flows| (flows, st.room))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOL: f64 = 1e-3;

    /// The rule of the default angle of repose (34°) relaxing to `relaxed` degrees.
    fn rule(dx: f64, dy: f64, relaxed: f64) -> Rule {
        let tan = |deg: f64| deg.to_radians().tan();
        Rule::new(dx, dy, tan(34.0), tan(relaxed), TOL)
    }

    /// The move of `st`, by the path the relaxation takes for these spacings.
    fn plan(rule: &Rule, st: &Stencil) -> Option<[f64; 4]> {
        if rule.exact {
            topple::<true>(rule, st, Receivers::of(st))
        } else {
            topple::<false>(rule, st, Receivers::of(st))
        }
    }

    /// A cell at height `c` over a ground 10 m below, neighbours `nbr`, no twin, rooms ∞.
    fn stencil(c: f64, nbr: [Option<f64>; 4]) -> Stencil {
        Stencil {
            h: c,
            ground: c - 10.0,
            nbr,
            twin: [false; 2],
            room: [f64::INFINITY; 4],
        }
    }

    /// The cell of `st` on a plane of slope `tan` whose fall line makes `phi` degrees with x.
    fn on_plane(tan: f64, phi: f64, dx: f64, dy: f64) -> Stencil {
        let (gx, gy) = (tan * phi.to_radians().cos(), tan * phi.to_radians().sin());
        let c = 10.0;
        stencil(
            c,
            [
                Some(c + gx * dx),
                Some(c - gx * dx),
                Some(c + gy * dy),
                Some(c - gy * dy),
            ],
        )
    }

    /// The heights after `flows`: the cell's and its neighbours' (a twin axis' one cell in both
    /// of its slots).
    fn after(st: &Stencil, flows: [f64; 4]) -> (f64, [Option<f64>; 4]) {
        let given = (flows[0] + flows[1]) + (flows[2] + flows[3]);
        let mut nbr = st.nbr;
        for s in 0..4 {
            let landed = if st.twin[s / 2] {
                flows[s & !1]
            } else {
                flows[s]
            };
            nbr[s] = nbr[s].map(|v| v + landed);
        }
        (st.h - given, nbr)
    }

    /// The downhill gradient norm of the module docs, written out on its own.
    fn norm(c: f64, nbr: [Option<f64>; 4], dx: f64, dy: f64) -> f64 {
        let drop = |s: usize| nbr[s].map_or(0.0, |v| c - v);
        let ax = drop(0).max(drop(1)).max(0.0) / dx;
        let ay = drop(2).max(drop(3)).max(0.0) / dy;
        (ax * ax + ay * ay).sqrt()
    }

    /// On a plane steeper than the angle of repose, at any orientation to the grid and on any
    /// spacings, the planned move leaves the cell's downhill gradient norm at `tan θr` (within
    /// the Newton's stop, `tan θr · tolerance / 4` on the square), sends sand only to the two
    /// lower neighbours and gives no more than the cell holds; a fall line at 45° on a square
    /// grid sends the same volume both ways.
    #[test]
    fn a_cell_on_a_steep_plane_relaxes_to_the_relaxed_angle() {
        for (dx, dy) in [(1.0, 1.0), (2.0, 2.0), (1.0, 1.5), (0.7, 0.3)] {
            for relaxed in [34.0, 30.0] {
                let r = rule(dx, dy, relaxed);
                let t = relaxed.to_radians().tan();
                for deg in [36.0f64, 40.0, 55.0] {
                    for phi in [0.0, 20.0, 45.0, 70.0, 90.0] {
                        let st = on_plane(deg.to_radians().tan(), phi, dx, dy);
                        let flows = plan(&r, &st).expect("a steep cell topples");
                        let (c, nbr) = after(&st, flows);
                        let s = norm(c, nbr, dx, dy);
                        let case = format!("{dx}x{dy} θr {relaxed} {deg}° at {phi}°: {s}");
                        assert!(s >= t - 1e-9 && s <= t + TOL / 4.0, "{case}");
                        assert_eq!((flows[0], flows[2]), (0.0, 0.0), "{case}");
                        assert!(flows.iter().all(|&f| f >= 0.0), "{case}");
                        let given: f64 = flows.iter().sum();
                        assert!(given > 0.0 && given <= st.h - st.ground, "{case}");
                        if phi == 45.0 && dx == dy {
                            assert_eq!(flows[1], flows[3], "{case}");
                        }
                    }
                }
            }
        }
    }

    /// On a profile the relaxed drop is `tan θr · dx`: the cell and its one receiver meet it
    /// halfway, so the cell gives `(D − tan θr · dx) / 2` of a drop `D`.
    #[test]
    fn a_profile_cell_gives_half_its_excess_drop() {
        for dx in [1.0, 0.7] {
            let r = rule(dx, 1.0, 34.0);
            let t = 34f64.to_radians().tan();
            for drop in [0.8 * dx, 1.3 * dx, 4.0 * dx] {
                let st = stencil(0.0, [Some(0.2), Some(-drop), None, None]);
                let flows = plan(&r, &st).unwrap();
                let expect = (drop - t * dx) / 2.0;
                assert!((flows[1] - expect).abs() <= TOL * dx, "{dx} {drop}");
                assert_eq!([flows[0], flows[2], flows[3]], [0.0; 3]);
            }
        }
    }

    /// A cell at or below the angle of repose plus the tolerance, a cell without sand, and a
    /// cell with no lower neighbour plan nothing.
    #[test]
    fn a_stable_cell_plans_nothing() {
        let r = rule(1.0, 1.0, 34.0);
        let t = 34f64.to_radians().tan();
        for tan in [0.0, 0.3, t, t + 0.5 * TOL] {
            for phi in [0.0, 30.0, 45.0] {
                assert_eq!(plan(&r, &on_plane(tan, phi, 1.0, 1.0)), None, "{tan} {phi}");
            }
        }
        let mut bare = on_plane(1.0, 20.0, 1.0, 1.0);
        bare.ground = bare.h;
        assert_eq!(plan(&r, &bare), None);
        let pit = stencil(0.0, [Some(1.0), Some(2.0), None, Some(0.0)]);
        assert_eq!(plan(&r, &pit), None);
    }

    /// A thin layer on a steep face gives all its sand and no more: the ground is never cut.
    #[test]
    fn the_ground_is_never_cut() {
        let r = rule(1.0, 1.0, 34.0);
        for sand in [1e-9, 0.01, 0.3] {
            let mut st = on_plane(1.5, 30.0, 1.0, 1.0);
            st.ground = st.h - sand;
            let flows = plan(&r, &st).unwrap();
            let given: f64 = flows.iter().sum();
            assert!(given <= st.h - st.ground, "{sand}");
            assert!(given >= 0.999_999 * sand, "{sand}: all of it moves");
            assert!(st.h - given >= st.ground - 1e-15);
        }
    }

    /// A brink with a large drop on x and a tiny one on y: the y-receiver would bound the move
    /// at its level, so the y axis is dropped and the cell relaxes along x alone to the angle;
    /// no receiver ends above the giver, and the one on y gets nothing.
    #[test]
    fn no_receiver_is_raised_above_the_giver() {
        let r = rule(1.0, 1.0, 34.0);
        let t = 34f64.to_radians().tan();
        let st = stencil(0.0, [Some(1.0), Some(-5.0), Some(1.0), Some(-0.01)]);
        let flows = plan(&r, &st).unwrap();
        assert_eq!([flows[0], flows[2], flows[3]], [0.0; 3]);
        assert!((flows[1] - (5.0 - t) / 2.0).abs() <= TOL);
        let (c, nbr) = after(&st, flows);
        assert!(nbr[1].unwrap() < c && nbr[3].unwrap() > c);
        assert!((norm(c, nbr, 1.0, 1.0) - t).abs() <= TOL / 4.0);
    }

    /// A receiver with room `ρ` (at the angle, draining onto cells at the angle) is taken to
    /// rise by at most `ρ`, the rest rolling on: the cell gives `D − ρ − tan θr` of a drop `D`
    /// instead of `(D − tan θr) / 2`; a room larger than what lands is the plain rule; and the
    /// move still never lowers the cell below the receiver (it then stops level with it).
    #[test]
    fn a_receiver_with_room_lets_the_surplus_roll_on() {
        let r = rule(1.0, 1.0, 34.0);
        let t = 34f64.to_radians().tan();
        let with_room = |drop: f64, room: f64| {
            let mut st = stencil(0.0, [Some(0.5), Some(-drop), None, None]);
            st.room[1] = room;
            plan(&r, &st).unwrap()
        };
        assert!((with_room(1.0, 0.1)[1] - (1.0 - 0.1 - t)).abs() <= TOL);
        assert!((with_room(1.0, f64::INFINITY)[1] - (1.0 - t) / 2.0).abs() <= TOL);
        assert_eq!(with_room(1.0, 0.5), with_room(1.0, f64::INFINITY));
        // D − ρ − tan θr = 1.23 would pass the receiver: the move stops at the level, D / 2.
        assert_eq!(with_room(2.0, 0.1), [0.0, 1.0, 0.0, 0.0]);
    }

    /// Two distinct lowest neighbours on an axis share the move equally; the one cell of a
    /// periodic axis of two cells (both slots) takes it all in its first slot, rising once.
    #[test]
    fn ties_halve_and_a_twin_axis_receives_once() {
        let r = rule(1.0, 1.0, 34.0);
        let t = 34f64.to_radians().tan();
        let tie = stencil(0.0, [Some(-1.0), Some(-1.0), None, None]);
        let flows = plan(&r, &tie).unwrap();
        assert_eq!(flows[0], flows[1]);
        assert!((flows[0] + flows[1] - (1.0 - t) / 1.5).abs() <= TOL);
        let mut twin = tie;
        twin.twin = [true, false];
        let flows = plan(&r, &twin).unwrap();
        assert_eq!([flows[1], flows[2], flows[3]], [0.0; 3]);
        assert!((flows[0] - (1.0 - t) / 2.0).abs() <= TOL);
        let (c, nbr) = after(&twin, flows);
        assert!((norm(c, nbr, 1.0, 1.0) - t).abs() <= TOL / 4.0);
    }

    /// On random stencils: sand moves only to receivers, never more than the cell holds, no
    /// receiver ends above the giver, the cell never ends below `tan θr` against what landed,
    /// and mirror images (W ↔ E, S ↔ N) plan mirror images, bit for bit.
    #[test]
    fn random_stencils_keep_the_bounds_and_the_mirror_symmetry() {
        let mut random = crate::saltation::uniform(0x9e37_79b9_7f4a_7c15);
        let mut topples = 0;
        for n in 0..20_000 {
            let (dx, dy) = [(1.0, 1.0), (1.0, 1.5), (0.5, 2.0), (0.7, 0.3)][n % 4];
            let relaxed = if n % 3 == 0 { 30.0 } else { 34.0 };
            let r = rule(dx, dy, relaxed);
            let t = relaxed.to_radians().tan();
            let mut nbr = [None; 4];
            for (s, v) in nbr.iter_mut().enumerate() {
                let d = if s < 2 { dx } else { dy };
                if random() > 0.15 {
                    *v = Some(-d * (2.5 * random() - 0.8));
                }
            }
            let mut st = stencil(0.0, nbr);
            st.ground = -if random() < 0.2 { 0.05 } else { 3.0 } * random();
            if random() < 0.1 && st.nbr[0].is_some() {
                (st.nbr[1], st.twin[0]) = (st.nbr[0], true);
            }
            let Some(flows) = plan(&r, &st) else {
                continue;
            };
            topples += 1;
            let receivers = Receivers::of(&st);
            for (s, &f) in flows.iter().enumerate() {
                assert!(f >= 0.0 && (f == 0.0 || receivers.at(s)), "{st:?}");
            }
            // At most the sand, up to the round-off of the x/y split (the relaxation bounds
            // the giver by its ground).
            let given: f64 = flows.iter().sum();
            let sand = st.h - st.ground;
            assert!(
                given <= sand + 4.0 * f64::EPSILON * sand,
                "{st:?} {given} {sand}"
            );
            let (c, after_nbr) = after(&st, flows);
            for s in 0..4 {
                if flows[s] > 0.0 {
                    assert!(after_nbr[s].unwrap() <= c + 1e-12, "{st:?} {flows:?}");
                }
            }
            assert!(norm(c, after_nbr, dx, dy) >= t - 1e-9, "{st:?} {flows:?}");
            let mirror_x = |v: [f64; 4]| [v[1], v[0], v[2], v[3]];
            let mirror_y = |v: [f64; 4]| [v[0], v[1], v[3], v[2]];
            if !st.twin[0] {
                let mut m = st;
                m.nbr = [st.nbr[1], st.nbr[0], st.nbr[2], st.nbr[3]];
                let bits = |v: [f64; 4]| v.map(f64::to_bits);
                let mf = plan(&r, &m).unwrap();
                assert_eq!(bits(mf), bits(mirror_x(flows)), "{st:?}");
                let mut m = st;
                m.nbr = [st.nbr[0], st.nbr[1], st.nbr[3], st.nbr[2]];
                let mf = plan(&r, &m).unwrap();
                assert_eq!(bits(mf), bits(mirror_y(flows)), "{st:?}");
            }
        }
        assert!(topples > 5_000, "{topples}");
    }
}
