//! The rounds of the relaxation: the synchronous plan, limit and apply of the module docs'
//! *Rounds*, over a worklist that follows the avalanche, and the validation and restoring of
//! the surface.

use super::slope::CHUNK;
use super::{Bouchaud, RelaxInfo};
use crate::error::Error;
use crate::parallel;
use crate::surface::finite_fast;

/// Listed (or changing) cells from which a round's plans (or its receivers' scales and new
/// heights) are computed in parallel (with threads): below it the fork costs more than the
/// work.
pub(super) const PARALLEL_CELLS: usize = 256;

/// Fewest cells per leaf of the parallel plans, scales and heights.
const CELLS_PER_LEAF: usize = 64;

impl Bouchaud {
    /// [`Bouchaud::relax`] on contiguous slices: the detection sweep, the rounds until no cell
    /// is listed, and the final largest slope.
    pub(super) fn relax_slices(&mut self, h: &mut [f64], g: &[f64]) -> Result<RelaxInfo, Error> {
        if self.grid.ny() == 1 {
            self.relax_rounds::<true>(h, g)
        } else {
            self.relax_rounds::<false>(h, g)
        }
    }

    /// [`Self::relax_slices`]; `PROFILE` only where the grid has one row
    /// ([`Self::neighbours_of`]).
    fn relax_rounds<const PROFILE: bool>(
        &mut self,
        h: &mut [f64],
        g: &[f64],
    ) -> Result<RelaxInfo, Error> {
        // Validation: one pass over the contiguous arrays; the first bad cell is reported.
        // By chunks, each without an early exit, so that the compiler vectorises it.
        let valid = h.chunks(CHUNK).zip(g.chunks(CHUNK)).all(|(hc, gc)| {
            hc.iter().zip(gc).fold(true, |ok, (&a, &b)| {
                ok & finite_fast(a) & finite_fast(b) & (a >= b)
            })
        });
        if !valid && let Some(err) = self.first_bad(h, g) {
            return Err(err);
        }
        // Detection sweep: the unstable cells, the largest slope, and its record per block.
        let max_slope = self.sweep(h, g, self.rule.steep, true);
        // A listed cell that plans no move (none found so far): the final check then sweeps
        // the whole grid, which lists it again, as before the blocks.
        let mut stuck = false;
        let mut info = RelaxInfo {
            max_slope,
            ..RelaxInfo::default()
        };
        loop {
            while !self.next.is_empty() {
                if info.iterations == self.params.max_iterations {
                    let residual = self.next.iter().fold(0.0f64, |m, &k| {
                        m.max(self.slope::<PROFILE>(h, k) - self.tan_repose)
                    });
                    self.restore(h);
                    return Err(Error::NotConverged {
                        component: "avalanche",
                        iterations: info.iterations,
                        residual,
                    });
                }
                info.iterations += 1;
                // One round. Plan: every over-steep cell's move from the same iterate.
                std::mem::swap(&mut self.active, &mut self.next);
                for idx in 0..self.active.len() {
                    let k = self.active[idx];
                    self.listed[k] = false;
                }
                // Each plan reads `h` and `g` alone: with threads, a long list is planned in
                // parallel first (the same numbers), then recorded in list order.
                let planned = parallel::enabled() && self.active.len() >= PARALLEL_CELLS;
                if planned {
                    self.plan_listed::<PROFILE>(h, g);
                }
                for idx in 0..self.active.len() {
                    let k = self.active[idx];
                    let plan = if planned {
                        self.plans[idx]
                    } else {
                        self.plan_of::<PROFILE>(h, g, k)
                    };
                    let Some((flows, rooms)) = plan else {
                        stuck = true;
                        continue;
                    };
                    info.topples += 1;
                    self.out[k] = flows;
                    self.lowered[k] = h[k] - ((flows[0] + flows[1]) + (flows[2] + flows[3]));
                    self.touch(k);
                    let nb = self.neighbours_of::<PROFILE>(k);
                    for s in 0..4 {
                        if flows[s] > 0.0
                            && let Some(r) = nb[s]
                        {
                            self.room_of[r] = rooms[s];
                            self.touch(r);
                        }
                    }
                }
                self.active.clear();
                // Several givers into one receiver: scale its inflows so that it does not
                // rise above the lowest of them (each plan alone keeps it below its giver).
                // Each scale reads the plans and `h`, each new height the plans, the scales
                // and its own cell of `h`: with threads, for many changing cells, both are
                // computed in parallel first (the same numbers), then written in list order.
                let touched = std::mem::take(&mut self.touched);
                let mut values = std::mem::take(&mut self.values);
                let spread = parallel::enabled() && touched.len() >= PARALLEL_CELLS;
                if spread {
                    map_cells(&touched, &mut values, &|k| self.scale_of::<PROFILE>(h, k));
                }
                for (idx, &k) in touched.iter().enumerate() {
                    let scale = if spread {
                        values[idx]
                    } else {
                        self.scale_of::<PROFILE>(h, k)
                    };
                    self.scale[k] = scale;
                }
                // Rolling on: what lands beyond a receiver's room passes on down the face.
                (self.touched, self.values) = (touched, values);
                if self.rule.exact {
                    self.roll_on::<true, PROFILE>(h, g);
                } else {
                    self.roll_on::<false, PROFILE>(h, g);
                }
                let touched = std::mem::take(&mut self.touched);
                let mut values = std::mem::take(&mut self.values);
                // Apply all moves together (each cell's new height depends only on the plans).
                if spread {
                    map_cells(&touched, &mut values, &|k| self.settled::<PROFILE>(h, g, k));
                }
                for (idx, &k) in touched.iter().enumerate() {
                    let new = if spread {
                        values[idx]
                    } else {
                        self.settled::<PROFILE>(h, g, k)
                    };
                    self.remember(h, k);
                    self.lowered[k] = h[k];
                    h[k] = new;
                }
                (self.touched, self.values) = (touched, values);
                // Only the changed cells and their neighbours can have become steeper; and a
                // neighbour only of cells that rose cannot: its slope takes the lowest
                // neighbour on each axis, which a rise does not lower. So the neighbours of a
                // cell are examined only if it fell (or if a listed cell planned no move in
                // this call: it may be over-steep and not listed, and is listed again as
                // before, when a neighbour changes).
                self.epoch += 1;
                for idx in 0..self.touched.len() {
                    let k = self.touched[idx];
                    self.is_touched[k] = false;
                    self.out[k] = [0.0; 4];
                    if self.rolling[k] {
                        self.rolling[k] = false;
                        self.pass[k] = [0.0; 4];
                    }
                    self.room_of[k] = f64::NAN;
                    self.scale[k] = 1.0;
                    self.list::<PROFILE>(h, g, k);
                    if h[k] < self.lowered[k] || stuck {
                        for m in self.neighbours_of::<PROFILE>(k).into_iter().flatten() {
                            self.list::<PROFILE>(h, g, m);
                        }
                    }
                }
                self.touched.clear();
            }
            if self.changed.is_empty() {
                break;
            }
            // Final check: the exact largest slope, and a guard that nothing was missed. Every
            // cell whose slope a round changed was examined after it (the worklist), so only a
            // listed cell that planned no move can still be over-steep: then the whole grid is
            // swept, else only the blocks around the changed cells.
            info.max_slope = if stuck {
                self.sweep(h, g, self.rule.steep, false)
            } else {
                self.final_max_slope::<PROFILE>(h, g)
            };
            if self.next.is_empty() {
                break;
            }
        }
        info.cells_changed = self.changed.len();
        for idx in 0..self.changed.len() {
            let k = self.changed[idx];
            self.is_changed[k] = false;
        }
        self.changed.clear();
        Ok(info)
    }

    /// The planned move of `k` from the surface `h` over the ground `g`.
    #[inline]
    fn plan_of<const PROFILE: bool>(
        &self,
        h: &[f64],
        g: &[f64],
        k: usize,
    ) -> Option<([f64; 4], [f64; 4])> {
        if self.rule.exact {
            self.plan::<true, PROFILE>(h, g, k)
        } else {
            self.plan::<false, PROFILE>(h, g, k)
        }
    }

    /// `plans[idx]` = the planned move of `active[idx]` for every listed cell ([`map_cells`]).
    fn plan_listed<const PROFILE: bool>(&mut self, h: &[f64], g: &[f64]) {
        let mut plans = std::mem::take(&mut self.plans);
        map_cells(&self.active, &mut plans, &|k| {
            self.plan_of::<PROFILE>(h, g, k)
        });
        self.plans = plans;
    }

    /// The factor on every inflow of receiver `k` in this round: 1 unless the planned inflows
    /// would raise it above the lowest planned height of its givers, else the share that
    /// brings it to that height.
    #[inline]
    fn scale_of<const PROFILE: bool>(&self, h: &[f64], k: usize) -> f64 {
        let (inflow, lowest) = self.inflow::<PROFILE>(k);
        if inflow <= 0.0 || h[k] + inflow <= lowest {
            1.0
        } else {
            ((lowest - h[k]) / inflow).clamp(0.0, 1.0)
        }
    }

    /// Puts back the heights saved before the first change of each cell.
    fn restore(&mut self, h: &mut [f64]) {
        for &k in &self.changed {
            h[k] = self.saved[k];
            self.is_changed[k] = false;
        }
        self.changed.clear();
        for &k in &self.next {
            self.listed[k] = false;
        }
        self.next.clear();
    }

    /// Lists `k` for the next round if it holds sand and is steeper than the threshold.
    #[inline(always)]
    fn list<const PROFILE: bool>(&mut self, h: &[f64], g: &[f64], k: usize) {
        if self.checked[k] == self.epoch {
            return;
        }
        self.checked[k] = self.epoch;
        if !self.listed[k] && h[k] > g[k] && self.over_steep::<PROFILE>(h, k) {
            self.listed[k] = true;
            self.next.push(k);
        }
    }

    /// Marks `k` as changing in this round.
    #[inline]
    pub(super) fn touch(&mut self, k: usize) {
        if !self.is_touched[k] {
            self.is_touched[k] = true;
            self.touched.push(k);
        }
    }

    /// Records the height of `k` before its first change in this call.
    #[inline]
    fn remember(&mut self, h: &[f64], k: usize) {
        if !self.is_changed[k] {
            self.is_changed[k] = true;
            self.saved[k] = h[k];
            self.changed.push(k);
        }
    }

    /// The planned inflow of `k` from its neighbours' moves (before scaling) and the lowest
    /// planned height of the givers among them (∞ if none). The sum pairs W with E and S with
    /// N, so it does not depend on the orientation of the axes.
    #[inline]
    fn inflow<const PROFILE: bool>(&self, k: usize) -> (f64, f64) {
        let nb = self.neighbours_of::<PROFILE>(k);
        let mut lowest = f64::INFINITY;
        // The slot of a neighbour that points back to k: W ↔ E, S ↔ N.
        let mut received = |s: usize| match nb[s] {
            Some(m) if self.out[m][s ^ 1] > 0.0 => {
                lowest = lowest.min(self.lowered[m]);
                self.out[m][s ^ 1]
            }
            _ => 0.0,
        };
        let (w, e, so, n) = (received(0), received(1), received(2), received(3));
        ((w + e) + (so + n), lowest)
    }

    /// The height of `k` after this round's moves: its own planned outflows and the inflows
    /// from its neighbours, every move into a receiver `r` multiplied by `scale[r]`. Each move
    /// is the same number on the giver's side and the receiver's, so volume is conserved to
    /// round-off; the sums pair W with E and S with N, so mirror images give mirror images.
    #[inline]
    fn settled<const PROFILE: bool>(&self, h: &[f64], g: &[f64], k: usize) -> f64 {
        let nb = self.neighbours_of::<PROFILE>(k);
        let own = &self.out[k];
        let given = |s: usize| match nb[s] {
            Some(r) if own[s] > 0.0 => own[s] * self.scale[r],
            _ => 0.0,
        };
        let out = (given(0) + given(1)) + (given(2) + given(3));
        let moved = (h[k] - out) + self.gained::<PROFILE>(k);
        // (For a cell that neither passes nor receives a pass the term is +0, which changes
        // no height.)
        let moved = if self.rolling[k] {
            let p = self.pass[k];
            let passed = (p[0] + p[1]) + (p[2] + p[3]);
            moved + (self.passed_in::<PROFILE>(k) - passed)
        } else {
            moved
        };
        // An emptied giver may land an ulp below the ground: the ground bounds it.
        moved.max(g[k])
    }

    /// The first cell, in index order, with a non-finite height or ground or with sand below
    /// the ground, as the error [`Bouchaud::relax`] returns for it.
    fn first_bad(&self, h: &[f64], g: &[f64]) -> Option<Error> {
        let nx = self.grid.nx();
        for k in 0..h.len() {
            let (hk, gk) = (h[k], g[k]);
            let (j, i) = (k / nx, k % nx);
            if !hk.is_finite() {
                return Some(Error::NonFinite {
                    field: "h",
                    j,
                    i,
                    value: hk,
                });
            }
            if !gk.is_finite() {
                return Some(Error::NonFinite {
                    field: "ground",
                    j,
                    i,
                    value: gk,
                });
            }
            if hk < gk {
                return Some(Error::SandBelowGround {
                    j,
                    i,
                    h: hk,
                    ground: gk,
                });
            }
        }
        None
    }
}

/// `out[idx] = f(cells[idx])` for every cell of `cells`, in leaves of at least
/// [`CELLS_PER_LEAF`] cells on the current pool ([`crate::parallel`]); `out` is at least as
/// long as `cells`.
fn map_cells<T: Send>(cells: &[usize], out: &mut [T], f: &(impl Fn(usize) -> T + Sync)) {
    let n = cells.len();
    let len = parallel::leaf_len(n, CELLS_PER_LEAF);
    let done: Result<(), std::convert::Infallible> = parallel::for_each_leaf(
        &mut out[..n],
        0..parallel::leaf_count(n, len),
        &|p: &mut [T], m| p.split_at_mut((m * len).min(p.len())),
        &|p, leaf| {
            for (o, &k) in p.iter_mut().zip(&cells[leaf * len..]) {
                *o = f(k);
            }
            Ok(())
        },
    );
    let Ok(()) = done;
}

#[cfg(test)]
mod tests {
    use crate::avalanche::{AvalancheParams, Bouchaud};
    use crate::surface::BoundaryKind::{Open, Periodic};
    use crate::surface::Grid;

    /// On a profile the rounds compiled for profiles (no y work) give the general rounds'
    /// result bit for bit, and the same report: rough surfaces of piles, steps and bare
    /// patches, on open and periodic axes, for two spacings (one with exact reciprocals) and
    /// both tolerances the standard model uses.
    #[test]
    fn the_profile_rounds_are_the_general_rounds() {
        let mut next = crate::saltation::uniform(0x9e37_79b9_7f4a_7c15);
        let mut compared = 0;
        for x in [Open, Periodic] {
            for (dx, ny_axis) in [(1.0, Open), (0.7, Periodic)] {
                for tolerance in [1e-2, 1e-3] {
                    let grid = Grid::new(300, 1, dx, 1.0, x, ny_axis).unwrap();
                    let params = AvalancheParams {
                        tolerance,
                        ..AvalancheParams::default()
                    };
                    let mut b = Bouchaud::new(&grid, params).unwrap();
                    for _ in 0..4 {
                        let g: Vec<f64> = (0..300).map(|i| 0.3 * (i as f64 / 40.0).sin()).collect();
                        let h: Vec<f64> = g
                            .iter()
                            .enumerate()
                            .map(|(i, &g)| {
                                let pile = if (i / 25) % 2 == 0 { 3.0 * next() } else { 0.0 };
                                g + (pile + 0.5 * next() - 0.2).max(0.0)
                            })
                            .collect();
                        let (mut general, mut profile) = (h.clone(), h.clone());
                        let a = b.relax_rounds::<false>(&mut general, &g).unwrap();
                        let p = b.relax_rounds::<true>(&mut profile, &g).unwrap();
                        assert!(a.topples > 100, "{a:?}");
                        assert_eq!(a, p);
                        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                        assert_eq!(bits(&general), bits(&profile));
                        compared += 1;
                    }
                }
            }
        }
        assert_eq!(compared, 32);
    }
}
