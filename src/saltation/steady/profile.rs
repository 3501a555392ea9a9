//! The march of a profile (`ny = 1`) without lateral exchange: the parts of each cell's
//! integration that do not depend on the incoming flux computed ahead of the downwind chain,
//! bit for bit the general march.

use super::march::upwind;
use super::{Columns, Steady2D};
use crate::saltation::cell::RiccatiParts;

/// How a profile's march treats a cell ([`ProfileCell::how`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
enum ProfileHow {
    /// No grains move: nothing leaves, the mean is zero.
    #[default]
    Blocked,
    /// The Riccati integration from the precomputed [`RiccatiParts`]; the mean after the chain.
    Riccati,
    /// Any other cell (bare ground that may erode, no quadratic term): [`Steady2D::cell`].
    General,
}

/// One cell of a profile's march without lateral exchange: its integration split into the part
/// that does not depend on the incoming flux (`exp` included), computed for every cell before
/// the downwind chain, and the part that does, so that the chain — serial by nature: each cell
/// waits for its upwind neighbour — carries a few multiplications and divisions per cell
/// instead of an `exp` and a `ln`. The same operations as [`Steady2D::cell`], bit for bit.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ProfileCell {
    how: ProfileHow,
    /// Travel time across the cell, `dx / ux`, s.
    t: f64,
    /// The entrainment floor of the incoming density (−∞ where none applies).
    floor: f64,
    parts: RiccatiParts,
    /// For a Riccati cell the `x` of [`RiccatiParts::end`], from which the mean follows
    /// (NaN where the incoming density was zero: the mean is then zero); else the mean itself.
    x_or_mean: f64,
}

impl Steady2D {
    /// The parts of every cell of a profile (`ny = 1`) without lateral exchange that do not
    /// depend on the incoming flux ([`ProfileCell`]), from the setup in `m`: what
    /// [`Self::cell_with`] computes before it reads the incoming flux.
    pub(super) fn prepare_profile(&self, m: &Columns, cells: &mut [ProfileCell]) {
        let all = m.profile();
        for (i, c) in cells.iter_mut().enumerate() {
            *c = match self.cell_setup(&all, i) {
                None => ProfileCell::default(),
                Some(s) if s.bare_branches || s.b == 0.0 => ProfileCell {
                    how: ProfileHow::General,
                    ..ProfileCell::default()
                },
                Some(s) => ProfileCell {
                    how: ProfileHow::Riccati,
                    t: s.t,
                    floor: s.floor,
                    parts: RiccatiParts::new(0.0, s.a - s.loss, s.b, s.t),
                    x_or_mean: 0.0,
                },
            };
        }
    }

    /// [`Self::march`] on a profile without lateral exchange, from the parts of
    /// [`Self::prepare_profile`]: the downwind chain of the face fluxes first, then the cell
    /// means (and the y faces) of the cells it reached. The same numbers as the general march,
    /// bit for bit, including the early end of a repeated pass: the means of the previous pass
    /// stay in `m.rho` until the chain is done, so a cell's new mean is compared with them
    /// where its outgoing flux repeats.
    pub(super) fn march_profile(
        &self,
        m: &mut Columns,
        cells: &mut [ProfileCell],
        repeat: bool,
    ) -> f64 {
        let nx = self.grid.nx();
        let mut qmax: f64 = 0.0;
        let mut reached = nx;
        for (i, c) in cells.iter_mut().enumerate() {
            let previous = m.qx[[i + 1, 0]];
            let q = match c.how {
                ProfileHow::Blocked => {
                    c.x_or_mean = 0.0;
                    0.0
                }
                ProfileHow::Riccati => {
                    let ux = m.ux[[i, 0]];
                    let rho0 = (m.qx[[i, 0]] / ux).max(c.floor);
                    if rho0 == 0.0 {
                        // ρ = 0 is an exact fixed point ([`riccati`]).
                        c.x_or_mean = f64::NAN;
                        0.0 * ux
                    } else {
                        let (end, x) = c.parts.end(m.b[[i, 0]], rho0);
                        c.x_or_mean = x;
                        end * ux
                    }
                }
                ProfileHow::General => {
                    let (q, mean) = self.cell(&m.profile(), i, 0.0);
                    c.x_or_mean = mean;
                    q
                }
            };
            m.qx[[i + 1, 0]] = q;
            qmax = qmax.max(q);
            if repeat
                && q.to_bits() == previous.to_bits()
                && profile_mean(c, m.b[[i, 0]]).to_bits() == m.rho[[i, 0]].to_bits()
            {
                // The rest of the pass is the previous one's.
                reached = i + 1;
                for q in m.qx.slice(ndarray::s![i + 2.., ..]) {
                    qmax = qmax.max(*q);
                }
                break;
            }
        }
        for (i, c) in cells.iter().enumerate().take(reached) {
            m.rho[[i, 0]] = profile_mean(c, m.b[[i, 0]]);
        }
        self.profile_faces(m, reached);
        qmax
    }

    /// [`Self::lateral_faces`] of the first `cells` columns of a profile (`ny = 1`), in one
    /// loop over the contiguous arrays: the same arithmetic, so the same bits.
    fn profile_faces(&self, m: &mut Columns, cells: usize) {
        let py = self.grid.y_boundary().is_periodic();
        let (rho, uy) = (&m.rho.as_slice().expect("standard layout")[..cells], &m.uy);
        let uy = &uy.as_slice().expect("standard layout")[..cells];
        let qy = &mut m.qy.as_slice_mut().expect("standard layout")[..2 * cells];
        for ((q, &r), &u) in qy.chunks_exact_mut(2).zip(rho).zip(uy) {
            let (up, down) = upwind(r, u);
            if py {
                let q0 = up + down;
                (q[0], q[1]) = (q0, q0);
            } else {
                (q[0], q[1]) = (down, up);
            }
        }
    }
}

/// The cell mean of a profile cell after the chain of [`Steady2D::march_profile`] (`b` its
/// quadratic rate): as [`Steady2D::cell`] returns it.
fn profile_mean(c: &ProfileCell, b: f64) -> f64 {
    match c.how {
        ProfileHow::Riccati if c.x_or_mean.is_nan() => 0.0 / c.t,
        ProfileHow::Riccati => c.parts.integral(b, c.x_or_mean, c.t) / c.t,
        _ => c.x_or_mean,
    }
}

#[cfg(test)]
mod profile_tests {
    use super::Steady2D;
    use crate::bubble::{Separation, SeparationParams};
    use crate::model::Model;
    use crate::saltation::SaltationParams;
    use crate::shear::{ShearParams, WengFourier};
    use crate::surface::{BoundaryKind, Grid, State};
    use ndarray::Array2;

    /// Profiles of every kind of cell: dunes with slip faces and bubbles, bare ground (a
    /// non-erodible floor that the sand leaves uncovered), stress below the threshold, on
    /// periodic and open x, with and without influx and entrainment floor.
    fn cases() -> Vec<(State, SaltationParams)> {
        let mut out = Vec::new();
        for (x, influx) in [
            (BoundaryKind::Periodic, 0.0),
            (BoundaryKind::Open, 0.0),
            (BoundaryKind::Open, 0.02),
        ] {
            for (u_star, floor) in [(0.45, None), (0.5, Some(0.0)), (0.25, None)] {
                let grid = Grid::profile(400, 1.0, x).unwrap();
                let (h, ground) = (
                    Array2::from_shape_fn(grid.shape(), |(_, i)| {
                        let x = i as f64;
                        let dune = |c: f64, hgt: f64| {
                            let d = x - c;
                            if d < 0.0 {
                                hgt * (-(d * d) / 800.0).exp()
                            } else {
                                (hgt - 0.67 * d).max(0.0)
                            }
                        };
                        0.3 + 0.4 * (0.37 * x).sin() + dune(120.0, 5.0).max(dune(300.0, 3.0))
                    }),
                    Array2::from_shape_fn(grid.shape(), |(_, i)| {
                        if (180..230).contains(&i) { 0.75 } else { 0.0 }
                    }),
                );
                let h = ndarray::Zip::from(&h)
                    .and(&ground)
                    .map_collect(|&a, &b| a.max(b));
                let mut state = State::from_arrays(&grid, h, ground).unwrap();
                state.inflow.fill(influx);
                let mut params = SaltationParams::default();
                if let Some(f) = floor {
                    params.entrainment_floor = f;
                }
                state.wind = crate::surface::Wind::along_x(u_star).unwrap();
                let shear = ShearParams::default();
                Separation::new(&grid, SeparationParams::default())
                    .unwrap()
                    .step(&mut state, 1.0)
                    .unwrap();
                WengFourier::new(&grid, shear)
                    .unwrap()
                    .step(&mut state, 1.0)
                    .unwrap();
                out.push((state, params));
            }
        }
        out
    }

    /// The profile march (its parts computed ahead of the downwind chain) gives the general
    /// march's fluxes, means and grain velocities bit for bit, and the same passes.
    #[test]
    fn the_profile_march_gives_the_bits_of_the_general_march() {
        let bits = |a: &Array2<f64>| a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let mut kinds = [0usize; 3];
        let mut repeated = 0;
        for (state, params) in cases() {
            let grid = *state.grid();
            let mut fast = Steady2D::new(&grid, params).unwrap();
            let mut general = Steady2D::new(&grid, params).unwrap();
            general.profile.clear();
            let (mut a, mut b) = (state.clone(), state.clone());
            let info_a = fast.flux_into(&mut a).unwrap();
            let info_b = general.flux_into(&mut b).unwrap();
            assert_eq!(info_a.iterations, info_b.iterations);
            if info_a.iterations > 1 {
                repeated += 1;
            }
            assert_eq!(info_a.residual.to_bits(), info_b.residual.to_bits());
            for (f, g) in [
                (&a.qx, &b.qx),
                (&a.qy, &b.qy),
                (&a.rho, &b.rho),
                (&a.ux, &b.ux),
            ] {
                assert_eq!(bits(f), bits(g));
            }
            for c in &fast.profile {
                kinds[c.how as usize] += 1;
            }
        }
        // Every kind of cell was met, and repeated passes (with their early end) were run.
        assert!(kinds.iter().all(|&k| k > 100), "{kinds:?}");
        assert!(repeated >= 2, "{repeated} cases with repeated passes");
    }
}
