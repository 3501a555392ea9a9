//! The surface update (Exner equation) in flux form.
//!
//! ```text
//! ∂h/∂t = −(1/ρsand) div q
//! h_new(j,i) = h(j,i) − dt / (ρsand dx dy) · [ dy (qx[j,i+1] − qx[j,i]) + dx (qy[j+1,i] − qy[j,i]) ]
//! ```
//!
//! Every face flux leaves one cell and enters its neighbour, so the sum over the grid of the
//! change telescopes to the boundary faces: the sand volume changes by exactly what crosses the
//! open edges, to round-off, with no correction step.

use ndarray::{Array2, Zip, s};

use crate::error::{Error, positive};
use crate::memory;
use crate::model::{Field, Ledger, Model, StepInfo};
use crate::state::{Grid, State, check_finite, contiguous, contiguous_mut, max_abs};

/// Bulk density of a sand bed, kg m⁻³ (Sauermann/Kroy's value, packing fraction 0.62).
pub const RHO_SAND: f64 = 1650.0;

/// Sweeps of the flux limiter's fixed-point iteration before it falls back to the always-safe
/// limit that ignores incoming sand (per candidate cell, see [`Exner::update`]).
const LIMITER_SWEEPS: usize = 64;

/// The mass-conserving surface update `∂h/∂t = −div q / ρsand` on the face fluxes of a
/// [`State`].
///
/// * **Units**: `q` in kg m⁻¹ s⁻¹, `ρsand` in kg m⁻³, `h` in m, `dt` in s.
/// * **Boundaries**: on a periodic axis the first and last face are one face; the update reads
///   the first (`qx[[j, 0]]`, `qy[[0, i]]`) and writes it into the last, so they stay equal. On
///   an open axis the edge faces carry sand in or out and are counted in the [`Ledger`].
/// * **Limiter**: a cell never loses more sand than it holds plus what enters it during the
///   step, so `h` never drops below the non-erodible ground. The outgoing faces of a cell that
///   would over-draw are scaled down by one common factor; the scaled fluxes are written back
///   into `qx`, `qy`, so the state shows the fluxes actually applied. The number of limited
///   cells is [`StepInfo::cells_limited`].
/// * **Errors**: a non-finite face flux is refused before `h` is touched.
/// * **Stability**: the update is exact for the fluxes given; the step limit belongs to the
///   transport that computes them.
#[derive(Debug, Clone)]
pub struct Exner {
    grid: Grid,
    rho_sand: f64,
    /// Limiter factor per cell, in `[0, 1]`.
    factor: Array2<f64>,
    /// The cells whose outflow exceeds the sand they hold ([`Candidate`]).
    candidates: Vec<Candidate>,
}

/// A cell of the limiter whose outflow exceeds the sand it holds: its flat index, and the two
/// rates of its factor that the sweeps do not change (kg s⁻¹).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    k: usize,
    /// Outgoing mass rate ([`Exner::outflow`]).
    out: f64,
    /// The sand it holds as a rate over the step.
    avail: f64,
}

impl Exner {
    /// A surface update for `grid` with bulk sand density `rho_sand` (kg m⁻³, e.g. [`RHO_SAND`]).
    ///
    /// # Errors
    /// [`Error::BadParameter`] if `rho_sand` is not finite and positive, or so small or large
    /// that the mass of a cell's sand column, `rho_sand · dx · dy` per metre, or its
    /// reciprocal is not a normal, finite number; [`Error::OutOfMemory`] if its buffers cannot
    /// be allocated.
    pub fn new(grid: &Grid, rho_sand: f64) -> Result<Self, Error> {
        positive("rho_sand", rho_sand)?;
        let mass = rho_sand * grid.cell_area();
        if !(mass.is_normal() && mass.recip().is_normal()) {
            return Err(Error::param(
                "rho_sand",
                rho_sand,
                "a density whose product with the cell area and its reciprocal are normal numbers",
            ));
        }
        Ok(Exner {
            grid: *grid,
            rho_sand,
            factor: memory::array("Exner factors", grid.shape(), 1.0)?,
            candidates: memory::with_capacity("Exner candidates", grid.cells())?,
        })
    }

    /// Bytes of the grid-sized buffers [`Exner::new`] allocates on `grid`: the limiter's
    /// factors and room for its list of cells.
    pub fn memory_bytes(grid: &Grid) -> u128 {
        memory::bytes_of::<f64>(grid.cells()) + memory::bytes_of::<Candidate>(grid.cells())
    }

    /// Bulk sand density, kg m⁻³.
    pub fn rho_sand(&self) -> f64 {
        self.rho_sand
    }

    /// Applies the face fluxes of `state` over `dt` seconds to `state.h`.
    ///
    /// Returns the ledger of the open edges and the number of limited cells.
    ///
    /// # Errors
    /// [`Error::BadTimeStep`] for a `dt` that is not finite and > 0 or so long that a height
    /// would change by more than a finite number; [`Error::GridMismatch`],
    /// [`Error::ShapeMismatch`], or [`Error::NonFiniteInStep`] for a non-finite face flux (in
    /// each case `h` is unchanged).
    pub fn update(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::BadTimeStep { dt });
        }
        self.grid.ensure_same(state.grid())?;
        state.check_shapes()?;
        let g = self.grid;
        let (ny, nx) = g.shape();
        if g.x_boundary().is_periodic() {
            for j in 0..ny {
                state.qx[[j, nx]] = state.qx[[j, 0]];
            }
        }
        if g.y_boundary().is_periodic() {
            let (first, mut last) = state.qy.multi_slice_mut((s![0, ..], s![ny, ..]));
            last.assign(&first);
        }
        let mut q_max = 0.0f64;
        for (name, q) in [("qx", &state.qx), ("qy", &state.qy)] {
            if let Err(Error::NonFinite { j, i, value, .. }) = check_finite(name, q) {
                return Err(Error::NonFiniteInStep {
                    component: "surface",
                    field: name,
                    j,
                    i,
                    value,
                });
            }
            q_max = q_max.max(max_abs(q));
        }
        // The largest change of a height, c · |div|, must be a finite number: else the step
        // is too long for these fluxes (and h is left as it was).
        let c = dt / (self.rho_sand * g.cell_area());
        if !(c * 2.0 * (g.dx() + g.dy()) * q_max).is_finite() {
            return Err(Error::BadTimeStep { dt });
        }
        let cells_limited = self.limit(state, dt)?;
        let ledger = self.ledger(state, dt);
        let (dx, dy) = (g.dx(), g.dy());
        // Row by row; the arrays are in standard layout (checked above).
        let (h, ground) = (
            contiguous_mut("h", &mut state.h)?,
            contiguous("ground", &state.ground)?,
        );
        let (qx, qy) = (contiguous("qx", &state.qx)?, contiguous("qy", &state.qy)?);
        for j in 0..ny {
            let row = j * nx..(j + 1) * nx;
            let cells = h[row.clone()].iter_mut().zip(&ground[row]);
            for ((h, &ground), [w, e, s, n]) in cells.zip(row_faces(qx, qy, nx, j)) {
                let div = dy * (e - w) + dx * (n - s);
                let new = *h - c * div;
                // The limiter guarantees h ≥ ground in exact arithmetic; this only removes
                // a round-off undershoot of a few ulps.
                *h = if new < ground { ground } else { new };
            }
        }
        Ok(StepInfo {
            ledger,
            cells_limited,
            ..StepInfo::default()
        })
    }

    /// Outgoing mass rate (kg s⁻¹) of a cell from its face fluxes `[W, E, S, N]`.
    #[inline(always)]
    fn outflow(g: &Grid, [west, east, south, north]: [f64; 4]) -> f64 {
        g.dy() * (east.max(0.0) + (-west).max(0.0)) + g.dx() * (north.max(0.0) + (-south).max(0.0))
    }

    /// Incoming mass rate (kg s⁻¹) of cell `(j, i)`, each face scaled by the limiter factor of
    /// the cell it comes from (1 for sand entering from outside an open edge).
    fn in_rate(&self, qx: &Array2<f64>, qy: &Array2<f64>, j: usize, i: usize) -> f64 {
        let g = &self.grid;
        let f = &self.factor;
        // Sand from beyond an open edge is not limited (factor 1).
        let factor = |n: Option<usize>, row: bool| {
            n.map_or(1.0, |k| if row { f[[k, i]] } else { f[[j, k]] })
        };
        let left = factor(g.x_before(i), false);
        let right = factor(g.x_after(i), false);
        let below = factor(g.y_before(j), true);
        let above = factor(g.y_after(j), true);
        g.dy() * (qx[[j, i]].max(0.0) * left + (-qx[[j, i + 1]]).max(0.0) * right)
            + g.dx() * (qy[[j, i]].max(0.0) * below + (-qy[[j + 1, i]]).max(0.0) * above)
    }

    /// Computes the limiter factors and scales the outgoing faces; returns the limited cells.
    ///
    /// A cell's factor is `min(1, (available + incoming) / outgoing)`, where `incoming` is
    /// itself scaled by the upwind cells' factors. Only cells whose outflow exceeds the sand
    /// they hold can be limited (the candidates); for them the factors are found by sweeping
    /// to the exact fixed point (factors only decrease). If that has not settled after
    /// [`LIMITER_SWEEPS`] sweeps, the candidates take the always-safe factor that ignores their
    /// incoming sand.
    fn limit(&mut self, state: &mut State, dt: f64) -> Result<usize, Error> {
        let g = self.grid;
        let (ny, nx) = g.shape();
        let to_rate = self.rho_sand * g.cell_area() / dt;
        self.candidates.clear();
        // Row by row; the arrays are in standard layout (checked by `update`).
        let (h, ground) = (
            contiguous("h", &state.h)?,
            contiguous("ground", &state.ground)?,
        );
        let (qx, qy) = (contiguous("qx", &state.qx)?, contiguous("qy", &state.qy)?);
        for j in 0..ny {
            let row = j * nx..(j + 1) * nx;
            let cells = h[row.clone()].iter().zip(&ground[row]);
            for (i, ((&h, &ground), faces)) in cells.zip(row_faces(qx, qy, nx, j)).enumerate() {
                let out = Self::outflow(&g, faces);
                let avail = (h - ground) * to_rate;
                if out > avail {
                    self.candidates.push(Candidate {
                        k: j * nx + i,
                        out,
                        avail,
                    });
                }
            }
        }
        if self.candidates.is_empty() {
            return Ok(0);
        }
        self.factor.fill(1.0);
        let mut settled = false;
        for _ in 0..LIMITER_SWEEPS {
            let mut changed = false;
            for n in 0..self.candidates.len() {
                let Candidate { k, out, avail } = self.candidates[n];
                let (j, i) = (k / nx, k % nx);
                let incoming = self.in_rate(&state.qx, &state.qy, j, i);
                let f = ((avail + incoming) / out).min(1.0);
                if f < self.factor[[j, i]] {
                    self.factor[[j, i]] = f;
                    changed = true;
                }
            }
            if !changed {
                settled = true;
                break;
            }
        }
        if !settled {
            for &Candidate { k, out, avail } in &self.candidates {
                self.factor[[k / nx, k % nx]] = (avail / out).min(1.0);
            }
        }
        // Scale every outgoing face of a limited cell (each face is outgoing from one cell).
        let mut limited = 0;
        for &Candidate { k, .. } in &self.candidates {
            let (j, i) = (k / nx, k % nx);
            let f = self.factor[[j, i]];
            if f >= 1.0 {
                continue;
            }
            limited += 1;
            let (qx, qy) = (&mut state.qx, &mut state.qy);
            if qx[[j, i + 1]] > 0.0 {
                qx[[j, i + 1]] *= f;
            }
            if qx[[j, i]] < 0.0 {
                qx[[j, i]] *= f;
            }
            if qy[[j + 1, i]] > 0.0 {
                qy[[j + 1, i]] *= f;
            }
            if qy[[j, i]] < 0.0 {
                qy[[j, i]] *= f;
            }
        }
        // Keep the two copies of each periodic face equal after scaling.
        if g.x_boundary().is_periodic() {
            for j in 0..ny {
                // A positive flux was scaled (if at all) as the outlet face of cell nx − 1,
                // a negative one as the inlet face of cell 0.
                let q = if state.qx[[j, 0]] > 0.0 {
                    state.qx[[j, nx]]
                } else {
                    state.qx[[j, 0]]
                };
                state.qx[[j, 0]] = q;
                state.qx[[j, nx]] = q;
            }
        }
        if g.y_boundary().is_periodic() {
            let (mut first, mut last) = state.qy.multi_slice_mut((s![0, ..], s![ny, ..]));
            Zip::from(&mut first).and(&mut last).for_each(|a, b| {
                let q = if *a > 0.0 { *b } else { *a };
                (*a, *b) = (q, q);
            });
        }
        Ok(limited)
    }

    /// Volume through the open edge faces over the step, m³.
    fn ledger(&self, state: &State, dt: f64) -> Ledger {
        let g = &self.grid;
        let (ny, nx) = g.shape();
        let mut ledger = Ledger::default();
        let mut count = |q_inward: f64, width: f64| {
            let v = q_inward * width * dt / self.rho_sand;
            if v >= 0.0 {
                ledger.volume_in += v;
            } else {
                ledger.volume_out -= v;
            }
        };
        if !g.x_boundary().is_periodic() {
            for j in 0..ny {
                count(state.qx[[j, 0]], g.dy());
                count(-state.qx[[j, nx]], g.dy());
            }
        }
        if !g.y_boundary().is_periodic() {
            for i in 0..nx {
                count(state.qy[[0, i]], g.dx());
                count(-state.qy[[ny, i]], g.dx());
            }
        }
        ledger
    }
}

impl Model for Exner {
    fn name(&self) -> &'static str {
        "surface"
    }
    fn reads(&self) -> &'static [Field] {
        &[Field::Flux]
    }
    fn writes(&self) -> &'static [Field] {
        &[Field::Surface]
    }
    fn init(&mut self, state: &State) -> Result<(), Error> {
        self.grid.ensure_same(state.grid())?;
        state.check_shapes()
    }
    fn step(&mut self, state: &mut State, dt: f64) -> Result<StepInfo, Error> {
        self.update(state, dt)
    }
}

/// The faces `[W, E, S, N]` of the cells of row `j`, in order, from the flat x faces `qx`
/// (`nx + 1` per row) and y faces `qy` (`nx` per row of faces).
fn row_faces<'a>(
    qx: &'a [f64],
    qy: &'a [f64],
    nx: usize,
    j: usize,
) -> impl Iterator<Item = [f64; 4]> + 'a {
    let x = &qx[j * (nx + 1)..(j + 1) * (nx + 1)];
    let (south, north) = (&qy[j * nx..(j + 1) * nx], &qy[(j + 1) * nx..(j + 2) * nx]);
    x[..nx]
        .iter()
        .zip(&x[1..])
        .zip(south)
        .zip(north)
        .map(|(((&w, &e), &s), &n)| [w, e, s, n])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::BoundaryKind::{Open, Periodic};
    use approx::assert_relative_eq;

    #[test]
    fn uniform_flux_through_a_periodic_box_changes_nothing() {
        let g = Grid::profile(8, 1.0, Periodic).unwrap();
        let mut s = State::flat(&g, 1.0).unwrap();
        s.qx.fill(0.02);
        let mut e = Exner::new(&g, RHO_SAND).unwrap();
        let info = e.update(&mut s, 3600.0).unwrap();
        assert!(s.h.iter().all(|&h| h == 1.0));
        assert_eq!(info.ledger, Ledger::default());
    }

    #[test]
    fn a_single_convergent_face_deposits_its_flux() {
        // Flux 0.033 kg/m/s enters cell 3 from the left and nothing leaves: over 1000 s that is
        // 33 kg per metre of width, i.e. 33 / 1650 = 0.02 m³ on a 1 m² cell.
        let g = Grid::profile(8, 1.0, Periodic).unwrap();
        let mut s = State::flat(&g, 1.0).unwrap();
        s.qx[[0, 3]] = 0.033;
        // Cell 2 must hold the sand it sends: 1 m of sand is plenty.
        let mut e = Exner::new(&g, RHO_SAND).unwrap();
        e.update(&mut s, 1000.0).unwrap();
        assert_relative_eq!(s.h[[0, 3]], 1.02, max_relative = 1e-14);
        assert_relative_eq!(s.h[[0, 2]], 0.98, max_relative = 1e-14);
    }

    #[test]
    fn open_edges_are_counted_in_the_ledger() {
        let g = Grid::new(4, 2, 2.0, 3.0, Open, Open).unwrap();
        let mut s = State::flat(&g, 1.0).unwrap();
        s.qx.column_mut(0).fill(0.0165); // in through the inlet, 2 rows of 3 m
        s.qx.column_mut(4).fill(0.033); // out through the outlet
        s.qy.row_mut(2).fill(0.0); // nothing through the lateral edges
        let mut e = Exner::new(&g, RHO_SAND).unwrap();
        let info = e.update(&mut s, 100.0).unwrap();
        // in: 0.0165 * 6 m * 100 s / 1650 = 0.006 m³; out: 0.012 m³.
        assert_relative_eq!(info.ledger.volume_in, 0.006, max_relative = 1e-14);
        assert_relative_eq!(info.ledger.volume_out, 0.012, max_relative = 1e-14);
        // 8 cells of 6 m² held 1 m of sand: 48 m³.
        assert_relative_eq!(s.sand_volume(), 48.0 - 0.006, max_relative = 1e-14);
    }

    #[test]
    fn erosion_never_cuts_the_ground_and_transit_over_bare_ground_passes() {
        // Cells 0..4 of an open profile are bare except cell 1, which holds 1 mm of sand.
        // The flux 0.01 passes cells 0, 2, 3 (in = out); cell 1 would send 0.05 over 1000 s,
        // i.e. 50 kg, but holds 1.65 kg + 10 kg entering, so its outflow is limited.
        let g = Grid::profile(4, 1.0, Open).unwrap();
        let mut h = Array2::zeros((1, 4));
        h[[0, 1]] = 0.001;
        let mut s = State::from_arrays(&g, h, Array2::zeros((1, 4))).unwrap();
        s.qx.assign(&ndarray::arr2(&[[0.01, 0.01, 0.05, 0.05, 0.05]]));
        let mut e = Exner::new(&g, RHO_SAND).unwrap();
        let v0 = s.sand_volume();
        let info = e.update(&mut s, 1000.0).unwrap();
        assert!(s.h.iter().zip(s.ground.iter()).all(|(h, g)| h >= g));
        // Cell 1 sends exactly what it had plus what came in: 11.65 kg over 1000 s.
        assert_relative_eq!(s.qx[[0, 2]], 0.01165, max_relative = 1e-12);
        assert_relative_eq!(s.h[[0, 1]], 0.0, epsilon = 1e-15);
        // Cells 2 and 3 are bare: they pass on at most what they receive.
        assert_relative_eq!(s.qx[[0, 4]], 0.01165, max_relative = 1e-12);
        assert_eq!(info.cells_limited, 3);
        assert_relative_eq!(s.sand_volume() - v0, info.ledger.net(), epsilon = 1e-15);
    }

    #[test]
    fn non_finite_fluxes_are_refused_before_h_changes() {
        let g = Grid::profile(4, 1.0, Open).unwrap();
        let mut s = State::flat(&g, 1.0).unwrap();
        s.qx[[0, 2]] = f64::NAN;
        s.qx[[0, 1]] = 0.5;
        let before = s.h.clone();
        let err = Exner::new(&g, RHO_SAND)
            .unwrap()
            .update(&mut s, 1.0)
            .unwrap_err();
        assert!(matches!(
            err,
            Error::NonFiniteInStep {
                field: "qx",
                j: 0,
                i: 2,
                ..
            }
        ));
        assert_eq!(s.h, before);
    }

    #[test]
    fn bad_arguments_are_errors() {
        let g = Grid::profile(4, 1.0, Open).unwrap();
        assert!(Exner::new(&g, 0.0).is_err());
        let mut e = Exner::new(&g, RHO_SAND).unwrap();
        let mut s = State::flat(&g, 1.0).unwrap();
        for dt in [0.0, -1.0, f64::NAN] {
            assert!(matches!(
                e.update(&mut s, dt),
                Err(Error::BadTimeStep { .. })
            ));
        }
        let other = Grid::profile(5, 1.0, Open).unwrap();
        let mut s5 = State::flat(&other, 1.0).unwrap();
        assert!(matches!(
            e.update(&mut s5, 1.0),
            Err(Error::GridMismatch { .. })
        ));
        s.qy = Array2::zeros((3, 4));
        assert!(matches!(
            e.update(&mut s, 1.0),
            Err(Error::ShapeMismatch { field: "qy", .. })
        ));
    }
}
