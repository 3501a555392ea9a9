//! The march of a profile (`ny = 1`) without lateral exchange: the parts of each cell's
//! integration that do not depend on the incoming flux computed ahead of the downwind chain,
//! and the cell means after it, a profile at a time (their quotients, exponentials and
//! logarithms in wide registers, `saltation::elementary`); the general march's solution to
//! round-off.
//!
//! Without lateral gain the density obeys the logistic `ρ' = c1 ρ − c2 ρ²` (`c1 = a`,
//! `c2 = b`), whose reciprocal is affine: `1/ρ(t) = E/ρ0 + D` with `E = e^{−c1 t}` and
//! `D = c2 (1 − E)/c1` (`c2 t` at `c1 = 0`). In the reciprocal of the face flux,
//! `Y = 1/q = 1/(ρ ux)`, with the entrainment floor `ρ0 = max(q/ux, floor)`:
//! `Y_out = E min(Y_in, y_floor) + d`, `d = D/ux`, `y_floor = 1/(floor ux)`. A zero flux is
//! `Y = ∞`, the fixed point. So the chain — serial by nature: each cell waits for its upwind
//! neighbour — carries a multiplication, an addition and a minimum per cell. The mean follows
//! after the chain, from `ρ0 = 1/(min(Y_in, y_floor) ux)` as the general march takes it
//! ([`RiccatiParts::integral`]).
//!
//! On ground with too little sand to erode at the full rate (`a > 0`, erodible share
//! `s < 1`) the bare share of a cell only deposits: from above saturation (`Y_in < Y_s`,
//! `Y_s = c2/(c1 ux)`) the same logistic, below it no change, so `Y_bare = max(Y_in, E Y_in +
//! d)` (the two agree at `Y_s`). The cell's flux is that of its two shares,
//! `q = (1 − s)/Y_bare + s/(E min(Y_in, y_floor) + d)`, and its mean likewise (each branch's
//! mean as above), as [`crate::saltation::cell::bare`] gives them without lateral exchange.

use super::march::{CellConstants, bare_branches, largest, upwind, values, values_mut};
use super::{Columns, Steady2D};
use crate::dispatch::dispatched;
use crate::error::Error;
use crate::memory;
use crate::saltation::cell::{RiccatiParts, ln_1p_from};
use crate::saltation::elementary::{decay_slice, ln, ln_slice};

/// How a profile's march treats a cell ([`Profile`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[repr(u8)]
pub(super) enum ProfileHow {
    /// No grains move: nothing leaves, the mean is zero.
    #[default]
    Blocked,
    /// The Riccati integration from the precomputed parts; the mean after the chain.
    Riccati,
    /// Any other cell (no quadratic term): [`Steady2D::cell`].
    General,
    /// Ground with too little sand to erode at the full rate: a Riccati cell's sand-covered
    /// share and the bare share's two branches (module docs), from the same parts.
    Bare,
}

/// The record of a profile's march without lateral exchange, one row per quantity and one
/// value per cell ([`Rates`]), and how each cell is marched: empty on a 2-D grid.
#[derive(Debug, Clone, Default)]
pub(super) struct Profile {
    pub(super) how: Vec<ProfileHow>,
    rates: Rates,
    /// The x faces of a pass of the chain (`nx + 1`).
    faces: Vec<f64>,
    /// Whether any cell is [`ProfileHow::Bare`].
    bare: bool,
}

/// Number of rows of [`Rates`].
const RATES: usize = 12;

/// The rows of a [`Profile`], one value per cell, as [`rates_kernel`], [`chain_kernel`], the
/// chain, [`means_kernel`] and [`ground_means_kernel`] fill them. Blocked and general cells
/// get values that are not used.
#[derive(Debug, Clone, Default)]
struct Rates {
    /// Travel time across the cell `t = dx/ux`, s, and `1/ux`.
    t: Vec<f64>,
    per_ux: Vec<f64>,
    /// `c1 = a − loss`; after the chain, `min(Y_in, y_floor)` of a Riccati cell (the
    /// reciprocal of its incoming flux after the floor) and the mean of a general cell.
    c1_then_y0: Vec<f64>,
    /// `y_floor` (∞ where no floor applies).
    y_floor: Vec<f64>,
    /// `λ` and `ρ+` ([`RiccatiParts::rate_and_root`]).
    lambda: Vec<f64>,
    plus: Vec<f64>,
    /// The decay argument `λ t`, then `H = (1 − e^{−λt})/λ` ([`RiccatiParts::from_decay`]).
    arg_then_h: Vec<f64>,
    /// `e^{−λt}`, then the chain's `E`.
    decay_then_e: Vec<f64>,
    /// `1 − e^{−λt}`, then the chain's `d`.
    d: Vec<f64>,
    /// After the chain the means' `1 + x`, then `ln(1 + x)`.
    log: Vec<f64>,
    /// After the chain, the reciprocal `Y_in` of a bare cell's incoming flux.
    y_in: Vec<f64>,
    /// After the chain the `1 + x` of a bare share's mean, then `ln(1 + x)`.
    ground_log: Vec<f64>,
}

impl Profile {
    /// The record of a profile of `len` cells (0 on a 2-D grid).
    pub(super) fn new(len: usize) -> Result<Self, Error> {
        Ok(Profile {
            how: memory::filled("saltation profile", len, ProfileHow::Blocked)?,
            rates: Rates::new(len)?,
            faces: memory::filled("saltation profile", len + usize::from(len > 0), 0.0)?,
            bare: false,
        })
    }

    /// Bytes [`Profile::new`] allocates for `len` cells.
    pub(super) fn memory_bytes(len: usize) -> u128 {
        memory::bytes_of::<ProfileHow>(len)
            .saturating_add(memory::bytes_of::<f64>(len).saturating_mul(RATES as u128 + 1))
            .saturating_add(memory::bytes_of::<f64>(usize::from(len > 0)))
    }

    /// Whether this is the empty record of a 2-D grid.
    pub(super) fn is_empty(&self) -> bool {
        self.how.is_empty()
    }
}

impl Rates {
    /// Rows of `len` zeros.
    fn new(len: usize) -> Result<Self, Error> {
        let row = || memory::filled("saltation profile", len, 0.0);
        Ok(Rates {
            t: row()?,
            per_ux: row()?,
            c1_then_y0: row()?,
            y_floor: row()?,
            lambda: row()?,
            plus: row()?,
            arg_then_h: row()?,
            decay_then_e: row()?,
            d: row()?,
            log: row()?,
            y_in: row()?,
            ground_log: row()?,
        })
    }

    /// Every row, in the order of the fields.
    #[cfg(test)]
    fn all(&self) -> [&[f64]; RATES] {
        [
            &self.t,
            &self.per_ux,
            &self.c1_then_y0,
            &self.y_floor,
            &self.lambda,
            &self.plus,
            &self.arg_then_h,
            &self.decay_then_e,
            &self.d,
            &self.log,
            &self.y_in,
            &self.ground_log,
        ]
    }
}

/// The quotients and rates of every cell of a profile from the setup's rows (`ux`, `uy`, `a`,
/// `b`, `erode`): the same expressions as [`Steady2D::cell_setup`] and [`RiccatiParts::new`].
#[inline(always)]
fn rates_kernel(k: &CellConstants, setup: [&[f64]; 5], out: &mut Rates) {
    let [ux, uy, a, b, erode] = setup;
    let n = ux.len();
    let (uy, a, b, erode) = (&uy[..n], &a[..n], &b[..n], &erode[..n]);
    let (t, per_ux, c1, y_floor) = (
        &mut out.t[..n],
        &mut out.per_ux[..n],
        &mut out.c1_then_y0[..n],
        &mut out.y_floor[..n],
    );
    let (lambda, plus, arg) = (
        &mut out.lambda[..n],
        &mut out.plus[..n],
        &mut out.arg_then_h[..n],
    );
    for i in 0..n {
        let (time, loss, floor) = k.rates(ux[i], uy[i], a[i], b[i], erode[i]);
        let c = a[i] - loss;
        let (rate, root) = RiccatiParts::rate_and_root(0.0, c, b[i]);
        let inv = 1.0 / ux[i];
        (t[i], per_ux[i], c1[i], lambda[i], plus[i]) = (time, inv, c, rate, root);
        y_floor[i] = if floor > 0.0 {
            inv / floor
        } else {
            f64::INFINITY
        };
        arg[i] = rate * time;
    }
}

/// From the decays, every cell's `H` and the chain's `E` and `d`: `E = e^{−c1 t}`,
/// `d = c2 (1 − E)/(c1 ux)`, from `e^{−|c1| t}` and `H = (1 − e^{−|c1| t})/|c1|` without
/// cancellation (for `c1 < 0`, `E = 1/e^{−|c1| t}` and `(1 − E)/c1 = H/e^{−|c1| t}`).
#[inline(always)]
fn chain_kernel(b: &[f64], out: &mut Rates) {
    let n = b.len();
    let (t, c1, per_ux) = (&out.t[..n], &out.c1_then_y0[..n], &out.per_ux[..n]);
    let (lambda, plus) = (&out.lambda[..n], &out.plus[..n]);
    let (h_row, e_row, d_row) = (
        &mut out.arg_then_h[..n],
        &mut out.decay_then_e[..n],
        &mut out.d[..n],
    );
    for i in 0..n {
        let (ex, om) = (e_row[i], d_row[i]);
        let h = RiccatiParts::from_decay(plus[i], lambda[i], t[i], ex, om).one_minus_decay_over();
        let (e, one_minus_over_c1) = if c1[i] >= 0.0 {
            (ex, h)
        } else {
            (1.0 / ex, h / ex)
        };
        (h_row[i], e_row[i], d_row[i]) = (h, e, b[i] * one_minus_over_c1 * per_ux[i]);
    }
}

/// The means' `1 + x` ([`mean_gain`]) of every cell into `log`.
#[inline(always)]
fn gains_kernel(how: &[ProfileHow], b: &[f64], out: &mut Rates) {
    gains_into::<false>(how, b, out);
}

/// `1 + x` of every cell: with `GROUND` that of its bare share's mean ([`ground_gain`], from
/// `y_in`) into `ground_log`, else that of its mean ([`mean_gain`], from `y0`) into `log`.
#[inline(always)]
fn gains_into<const GROUND: bool>(how: &[ProfileHow], b: &[f64], out: &mut Rates) {
    let n = how.len();
    let b = &b[..n];
    let (y, u) = if GROUND {
        (&out.y_in[..n], &mut out.ground_log[..n])
    } else {
        (&out.c1_then_y0[..n], &mut out.log[..n])
    };
    let (t, per_ux) = (&out.t[..n], &out.per_ux[..n]);
    let (plus, h) = (&out.plus[..n], &out.arg_then_h[..n]);
    for i in 0..n {
        let cell = cell_of(how[i], t[i], per_ux[i], plus[i], h[i], y[i]);
        let x = if GROUND {
            ground_gain(&cell, b[i])
        } else {
            mean_gain(&cell, b[i])
        };
        u[i] = 1.0 + x.unwrap_or(0.0);
    }
}

/// The mean of every cell ([`mean_from`]) from `ln(1 + x)` in `log`, into `rho`.
#[inline(always)]
fn means_kernel(how: &[ProfileHow], b: &[f64], out: &Rates, rho: &mut [f64]) {
    let n = how.len();
    let (b, rho) = (&b[..n], &mut rho[..n]);
    let (t, per_ux, y0) = (&out.t[..n], &out.per_ux[..n], &out.c1_then_y0[..n]);
    let (plus, h, ln_u) = (&out.plus[..n], &out.arg_then_h[..n], &out.log[..n]);
    for i in 0..n {
        let cell = cell_of(how[i], t[i], per_ux[i], plus[i], h[i], y0[i]);
        rho[i] = mean_from(&cell, b[i], ln_u[i]);
    }
}

/// The `1 + x` of every bare share's mean ([`ground_gain`]) into `ground_log`.
#[inline(always)]
fn ground_gains_kernel(how: &[ProfileHow], b: &[f64], out: &mut Rates) {
    gains_into::<true>(how, b, out);
}

/// The mean of every bare cell from its shares ([`shares_mean`]): the bare share's from
/// `ln(1 + x)` in `ground_log`, the sand-covered share's as [`means_kernel`] left it in `rho`.
#[inline(always)]
fn ground_means_kernel(how: &[ProfileHow], [b, erode]: [&[f64]; 2], out: &Rates, rho: &mut [f64]) {
    let n = how.len();
    let (b, erode, rho) = (&b[..n], &erode[..n], &mut rho[..n]);
    let (t, per_ux, y_in) = (&out.t[..n], &out.per_ux[..n], &out.y_in[..n]);
    let (plus, h, ln_u) = (&out.plus[..n], &out.arg_then_h[..n], &out.ground_log[..n]);
    for i in 0..n {
        let cell = cell_of(how[i], t[i], per_ux[i], plus[i], h[i], y_in[i]);
        rho[i] = shares_mean(&cell, b[i], erode[i], ln_u[i], rho[i]);
    }
}

dispatched!(
    /// [`ground_gains_kernel`] in the widest registers the CPU has (the same bits on every
    /// path).
    fn ground_gains_slice, ground_gains_avx512, ground_gains_avx2
        (how: &[ProfileHow], b: &[f64], out: &mut Rates) => ground_gains_kernel
);
dispatched!(
    /// [`ground_means_kernel`] in the widest registers the CPU has (the same bits on every
    /// path).
    fn ground_means_slice, ground_means_avx512, ground_means_avx2
        (how: &[ProfileHow], rows: [&[f64]; 2], out: &Rates, rho: &mut [f64])
        => ground_means_kernel
);
dispatched!(
    /// [`rates_kernel`] in the widest registers the CPU has (the same bits on every path).
    fn rates_slice, rates_avx512, rates_avx2
        (k: &CellConstants, setup: [&[f64]; 5], out: &mut Rates) => rates_kernel
);
dispatched!(
    /// [`chain_kernel`] in the widest registers the CPU has (the same bits on every path).
    fn chain_slice, chain_avx512, chain_avx2 (b: &[f64], out: &mut Rates) => chain_kernel
);
dispatched!(
    /// [`gains_kernel`] in the widest registers the CPU has (the same bits on every path).
    fn gains_slice, gains_avx512, gains_avx2
        (how: &[ProfileHow], b: &[f64], out: &mut Rates) => gains_kernel
);
dispatched!(
    /// [`means_kernel`] in the widest registers the CPU has (the same bits on every path).
    fn means_slice, means_avx512, means_avx2
        (how: &[ProfileHow], b: &[f64], out: &Rates, rho: &mut [f64]) => means_kernel
);

impl Steady2D {
    /// The parts of every cell of a profile (`ny = 1`) without lateral exchange that do not
    /// depend on the incoming flux ([`Profile`]), from the setup in `m`: the quotients and
    /// rates of all cells, their decays ([`crate::saltation::elementary`]) and the chain's
    /// coefficients, each a profile at a time, and how each cell is marched.
    pub(super) fn prepare_profile(&self, m: &Columns, profile: &mut Profile) {
        let n = profile.how.len();
        let setup = [&m.ux, &m.uy, &m.a, &m.b, &m.erode].map(|f| &values(f)[..n]);
        let r = &mut profile.rates;
        rates_slice(&self.cell_constants(), setup, r);
        decay_slice(&r.arg_then_h[..n], &mut r.decay_then_e[..n], &mut r.d[..n]);
        chain_slice(setup[3], r);
        let [ux, _, a, b, erode] = setup;
        // Each choice made from all three tests (selects, not branches: bare and covered cells
        // alternate along the interdune ground).
        for (i, how) in profile.how.iter_mut().enumerate() {
            let sand = if bare_branches(a[i], erode[i]) {
                ProfileHow::Bare
            } else {
                ProfileHow::Riccati
            };
            let moving = if b[i] == 0.0 {
                ProfileHow::General
            } else {
                sand
            };
            // The setup leaves ux = 0 where no grains move ([`Steady2D::cell_setup`]).
            *how = if ux[i] <= 0.0 {
                ProfileHow::Blocked
            } else {
                moving
            };
        }
        profile.bare = profile.how.contains(&ProfileHow::Bare);
    }

    /// [`Self::march`] on a profile without lateral exchange, from the parts of
    /// [`Self::prepare_profile`]: the downwind chain of the reciprocal face fluxes, with the
    /// fluxes, then the cell means (and the y faces) of the cells it reached. The same
    /// solution as the general march to round-off, including the early end of a repeated pass:
    /// the faces and means of the previous pass stay in `m` until the chain is done, so a
    /// cell's new flux and mean are compared with them.
    pub(super) fn march_profile(
        &self,
        m: &mut Columns,
        profile: &mut Profile,
        repeat: bool,
    ) -> f64 {
        let nx = self.grid.nx();
        let mut qmax: f64 = 0.0;
        let mut reached = nx;
        let how = &profile.how[..];
        let r = &mut profile.rates;
        // This pass's faces go into `faces` (the layout of `qx`: face i enters cell i).
        let all = m.profile();
        let (old, b, rho) = (values(&m.qx), values(&m.b), values(&m.rho));
        let erode = values(&m.erode);
        let faces = &mut profile.faces[..];
        faces[0] = old[0];
        let mut y = reciprocal(faces[0]);
        for i in 0..nx {
            let q = match how[i] {
                ProfileHow::Blocked => {
                    y = f64::INFINITY;
                    0.0
                }
                ProfileHow::Riccati => {
                    let y0 = y.min(r.y_floor[i]);
                    r.c1_then_y0[i] = y0;
                    y = after(r.decay_then_e[i], y0, r.d[i]);
                    1.0 / y
                }
                ProfileHow::General => {
                    let (q, mean) = self.cell(&all.with_q_in(faces), i, 0.0);
                    r.c1_then_y0[i] = mean;
                    y = reciprocal(q);
                    q
                }
                ProfileHow::Bare => {
                    let (e, d) = (r.decay_then_e[i], r.d[i]);
                    let y0 = y.min(r.y_floor[i]);
                    (r.c1_then_y0[i], r.y_in[i]) = (y0, y);
                    // The bare share deposits towards saturation from above, else keeps its
                    // flux; `max` ignores the NaN of `0 · ∞` where the decay underflows.
                    let ground = 1.0 / y.max(e * y + d);
                    let s = erode[i];
                    let q = if s > 0.0 {
                        (1.0 - s) * ground + s / after(e, y0, d)
                    } else {
                        ground
                    };
                    y = reciprocal(q);
                    q
                }
            };
            faces[i + 1] = q;
            qmax = qmax.max(q);
            if repeat
                && q.to_bits() == old[i + 1].to_bits()
                && profile_mean(how[i], r, i, b[i], erode[i]).to_bits() == rho[i].to_bits()
            {
                // The rest of the pass is the previous one's.
                reached = i + 1;
                qmax = qmax.max(largest(&old[i + 2..]));
                break;
            }
        }
        values_mut(&mut m.qx)[1..=reached].copy_from_slice(&faces[1..=reached]);
        // The means: the logarithms of all reached cells a slice at a time, then each mean.
        let how = &how[..reached];
        gains_slice(how, &values(&m.b)[..reached], r);
        ln_slice(&mut r.log[..reached]);
        let (b, rho) = (values(&m.b), values_mut(&mut m.rho));
        means_slice(how, &b[..reached], r, &mut rho[..reached]);
        if profile.bare {
            // The bare shares' means, and each bare cell's mean from its shares.
            ground_gains_slice(how, &b[..reached], r);
            ln_slice(&mut r.ground_log[..reached]);
            let rows = [&b[..reached], &values(&m.erode)[..reached]];
            ground_means_slice(how, rows, r, &mut rho[..reached]);
        }
        self.profile_faces(m, reached);
        qmax
    }

    /// [`Self::lateral_faces`] of the first `cells` columns of a profile (`ny = 1`), in one
    /// loop over the contiguous arrays: the same arithmetic, so the same bits.
    fn profile_faces(&self, m: &mut Columns, cells: usize) {
        let py = self.grid.y_boundary().is_periodic();
        let (rho, uy) = (&values(&m.rho)[..cells], &values(&m.uy)[..cells]);
        let qy = &mut values_mut(&mut m.qy)[..2 * cells];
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

/// `Y_out = E y0 + d`, the reciprocal of the flux leaving a cell from the reciprocal
/// `y0 = min(Y_in, y_floor)` of what enters it: `∞` (no flux: the zero fixed point) where `y0`
/// is, also where the decay `E` underflows to 0 (a long travel time), whose product with `∞`
/// would be NaN.
#[inline(always)]
fn after(e: f64, y0: f64, d: f64) -> f64 {
    if y0 == f64::INFINITY {
        f64::INFINITY
    } else {
        e * y0 + d
    }
}

/// `1/q` for a face flux `q` of the chain, `∞` for no flux (either zero).
#[inline]
fn reciprocal(q: f64) -> f64 {
    if q > 0.0 { 1.0 / q } else { f64::INFINITY }
}

/// What the mean of a profile cell reads after the chain.
#[derive(Debug, Clone, Copy)]
struct MeanCell {
    how: ProfileHow,
    /// Travel time and `1/ux`.
    t: f64,
    per_ux: f64,
    /// The parts of the general integration (`ρ+` and `H`).
    parts: RiccatiParts,
    /// For a Riccati cell the reciprocal `min(Y_in, y_floor)` of its incoming flux after the
    /// floor, from which the mean follows; else the mean itself (0 for a blocked cell).
    y0_or_mean: f64,
}

/// The [`MeanCell`] of a cell from its rows.
#[inline(always)]
fn cell_of(how: ProfileHow, t: f64, per_ux: f64, plus: f64, h: f64, y0: f64) -> MeanCell {
    MeanCell {
        how,
        t,
        per_ux,
        parts: RiccatiParts::for_mean(plus, h),
        y0_or_mean: if how == ProfileHow::Blocked { 0.0 } else { y0 },
    }
}

/// The mean of cell `i` of a profile after the chain of [`Steady2D::march_profile`] (`b` its
/// quadratic rate, `s` its erodible share), as the kernels give it: for a Riccati cell that of
/// the general march from `ρ0 = 1/(y0 ux)` (0 where `y0 = ∞`, the fixed point, as in
/// [`crate::saltation::cell::riccati`]); for a bare cell from its shares ([`shares_mean`]).
fn profile_mean(how: ProfileHow, r: &Rates, i: usize, b: f64, s: f64) -> f64 {
    let at = |y0: f64| cell_of(how, r.t[i], r.per_ux[i], r.plus[i], r.arg_then_h[i], y0);
    let cell = at(r.c1_then_y0[i]);
    let sand = mean_from(&cell, b, ln(1.0 + mean_gain(&cell, b).unwrap_or(0.0)));
    if how != ProfileHow::Bare {
        return sand;
    }
    let ground = at(r.y_in[i]);
    let ln_u = ln(1.0 + ground_gain(&ground, b).unwrap_or(0.0));
    shares_mean(&ground, b, s, ln_u, sand)
}

/// Whether a cell's mean (of its sand-covered share, for a bare cell) is that of the
/// logistic from `y0`.
#[inline(always)]
fn logistic(how: ProfileHow) -> bool {
    matches!(how, ProfileHow::Riccati | ProfileHow::Bare)
}

/// For a Riccati cell (or a bare cell's sand-covered share) away from the fixed point, the
/// `x = c2 y0 H` of its mean ([`RiccatiParts::gain_term`]); `None` for any other cell.
#[inline(always)]
fn mean_gain(c: &MeanCell, b: f64) -> Option<f64> {
    let rho0 = c.per_ux / c.y0_or_mean;
    let x = c.parts.gain_term(b, rho0);
    (logistic(c.how) && rho0 != 0.0).then_some(x)
}

/// For a bare cell whose incoming density `ρ0 = 1/(Y_in ux)` (`c` carries `Y_in`) lies above
/// saturation `ρ+`, the `x` of its bare share's mean, that of the logistic from `ρ0`; `None`
/// for any other cell, and below saturation, where the bare share keeps `ρ0`.
#[inline(always)]
fn ground_gain(c: &MeanCell, b: f64) -> Option<f64> {
    let rho0 = c.per_ux / c.y0_or_mean;
    let x = c.parts.gain_term(b, rho0);
    (c.how == ProfileHow::Bare && rho0 > c.parts.root()).then_some(x)
}

/// A bare cell's mean from its shares: `(1 − s) ρ_bare + s sand` for the erodible share `s`
/// (`ρ_bare` alone where `s = 0`), with the sand-covered share's mean `sand` and the bare
/// share's from `ln_u = ln(1 + x)` of [`ground_gain`]'s `x` (`c` carries `Y_in`). Any other
/// cell's mean is `sand`, unchanged.
#[inline(always)]
fn shares_mean(c: &MeanCell, b: f64, s: f64, ln_u: f64, sand: f64) -> f64 {
    let ground = match ground_gain(c, b) {
        Some(x) => c.parts.integral_from(b, c.t, ln_1p_from(x, ln_u)) / c.t,
        None => c.per_ux / c.y0_or_mean,
    };
    if c.how != ProfileHow::Bare {
        sand
    } else if s > 0.0 {
        (1.0 - s) * ground + s * sand
    } else {
        ground
    }
}

/// [`profile_mean`] from `ln_u = ln(1 + x)` of the `x` of [`mean_gain`] (any value where that
/// is `None`).
#[inline(always)]
fn mean_from(c: &MeanCell, b: f64, ln_u: f64) -> f64 {
    let riccati = match mean_gain(c, b) {
        // ρ = 0 is an exact fixed point ([`riccati`]).
        None => 0.0 / c.t,
        Some(x) => c.parts.integral_from(b, c.t, ln_1p_from(x, ln_u)) / c.t,
    };
    if logistic(c.how) {
        riccati
    } else {
        c.y0_or_mean
    }
}

#[cfg(test)]
mod tests;
