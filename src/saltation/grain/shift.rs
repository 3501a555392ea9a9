//! The argument `dx / ls` of the sampling shift of a row of cells, four or eight cells per
//! instruction ([`GrainBalance::shift_arguments`]).

use super::{GrainBalance, norm};
use crate::saltation::lane::{F4, Lane, Pack};
#[cfg(target_arch = "x86_64")]
use crate::saltation::lane::{F4Avx, F8Avx512};

/// The constants of [`GrainBalance::shift_arguments`]: the entrainment rate factor `rate`
/// (`g γ / (2 α τt)`), the slip velocity, the threshold stress `τt` (Pa) and the spacing `dx`
/// (m).
#[derive(Debug, Clone, Copy)]
pub(in crate::saltation) struct ShiftArgs {
    pub rate: f64,
    pub slip: f64,
    pub tau_t: f64,
    pub dx: f64,
}

impl GrainBalance {
    /// For a row of cells with shear stress `(tx, ty)` (Pa), the argument `dx / ls` of the
    /// sampling shift (`steady::setup::sampling_shift`), with the saturation length of the flat bed
    /// at the cell's stress, `ls = us² / (rate (|τ| − τt))`, `us = max(v_eff(u*) − slip,
    /// 10⁻³)`; NaN at or below the threshold `τt`. Eight cells per instruction with AVX-512F,
    /// four with AVX or else SSE2 (the same IEEE operations lane by lane as one cell at a time,
    /// so the same bits — `f64::max` against a positive constant is the select
    /// `x > c ? x : c`, NaN included).
    pub(in crate::saltation) fn shift_arguments(
        &self,
        out: &mut [f64],
        tx: &[f64],
        ty: &[f64],
        k: &ShiftArgs,
    ) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: AVX-512F is available (checked just above).
                unsafe { self.shift_arguments_avx512(out, tx, ty, k) };
                return;
            }
            if std::arch::is_x86_feature_detected!("avx") {
                // SAFETY: AVX is available (checked just above).
                unsafe { self.shift_arguments_avx(out, tx, ty, k) };
                return;
            }
        }
        self.shift_arguments_in::<F4>(out, tx, ty, k);
    }

    /// [`Self::shift_arguments`] in AVX-512 registers.
    ///
    /// # Safety
    /// Only where AVX-512F is available.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn shift_arguments_avx512(
        &self,
        out: &mut [f64],
        tx: &[f64],
        ty: &[f64],
        k: &ShiftArgs,
    ) {
        self.shift_arguments_in::<F8Avx512>(out, tx, ty, k);
    }

    /// [`Self::shift_arguments`] in AVX registers.
    ///
    /// # Safety
    /// Only where AVX is available.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn shift_arguments_avx(&self, out: &mut [f64], tx: &[f64], ty: &[f64], k: &ShiftArgs) {
        self.shift_arguments_in::<F4Avx>(out, tx, ty, k);
    }

    /// [`Self::shift_arguments`] with the `P::N` lanes of `P`, the cells past the last full
    /// group one at a time.
    #[inline(always)]
    fn shift_arguments_in<P: Pack>(&self, out: &mut [f64], tx: &[f64], ty: &[f64], k: &ShiftArgs) {
        let n = out.len();
        let (tx, ty) = (&tx[..n], &ty[..n]);
        let lanes = P::N;
        let groups = n / lanes * lanes;
        for i0 in (0..groups).step_by(lanes) {
            let at = |v: &[f64]| P::load8(std::array::from_fn(|l| v[i0 + l.min(lanes - 1)]));
            let r = self.shift_argument(at(tx), at(ty), k).lanes8();
            out[i0..i0 + lanes].copy_from_slice(&r[..lanes]);
        }
        for i in groups..n {
            out[i] = self.shift_argument(tx[i], ty[i], k);
        }
    }

    /// One cell's (or lane's) [`Self::shift_arguments`].
    #[inline(always)]
    fn shift_argument<L: Lane>(&self, tx: L, ty: L, k: &ShiftArgs) -> L {
        let tn = norm(tx, ty);
        let floor = L::splat(1e-3);
        let us = self.v_eff((tn / L::splat(self.rho_air)).sqrt()) - L::splat(k.slip);
        let us = us.if_gt(floor, us, floor);
        let tau_t = L::splat(k.tau_t);
        let ls = us * us / (L::splat(k.rate) * (tn - tau_t));
        tn.if_gt(tau_t, L::splat(k.dx) / ls, L::splat(f64::NAN))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::saltation::SaltationParams;
    use crate::saltation::grain::tests::sample;

    /// The sampling-shift arguments of a row, four or eight lanes at a time (SSE2, and AVX and
    /// AVX-512F where the CPU has them), are the bits of the one-cell formula with `f64::max`: stresses below, at and
    /// above the threshold, zero, against x, with a y component, rows of any length.
    #[test]
    fn the_shift_arguments_of_a_row_are_those_of_one_cell() {
        let p = SaltationParams::default();
        let b = GrainBalance::new(&p);
        let tau_t = p.tau_t();
        let k = ShiftArgs {
            rate: p.g * p.gamma / (2.0 * p.alpha * tau_t),
            slip: p.slip(),
            tau_t,
            dx: 0.5,
        };
        let mut cells: Vec<[f64; 2]> = sample(203).iter().map(|c| [c[0], c[1]]).collect();
        cells.extend([
            [0.0, 0.0],
            [tau_t, 0.0],
            [-tau_t, 0.0],
            [0.0, tau_t],
            [tau_t * 1.000001, 0.0],
        ]);
        let one = |tx: f64, ty: f64, k: &ShiftArgs| {
            let tn = norm(tx, ty);
            let us = (b.v_eff((tn / p.rho_air).sqrt()) - k.slip).max(1e-3);
            let ls = us * us / (k.rate * (tn - tau_t));
            if tn > tau_t { k.dx / ls } else { f64::NAN }
        };
        // A slip velocity that puts the floor of `us` in effect above the threshold too.
        let floored = ShiftArgs {
            slip: b.v_eff((3.0 * tau_t / p.rho_air).sqrt()),
            ..k
        };
        let floor_used = cells
            .iter()
            .filter(|c| {
                let tn = norm(c[0], c[1]);
                tn > tau_t && b.v_eff((tn / p.rho_air).sqrt()) - floored.slip < 1e-3
            })
            .count();
        assert!(floor_used > 10, "{floor_used}");
        let cases = [0, 1, 3, 4, 5, 7, 8, 9, 11, 17, cells.len()].map(|n| [(&k, n), (&floored, n)]);
        for (k, n) in cases.into_iter().flatten() {
            let (tx, ty): (Vec<f64>, Vec<f64>) = cells[..n].iter().map(|c| (c[0], c[1])).unzip();
            let want: Vec<u64> = (0..n).map(|i| one(tx[i], ty[i], k).to_bits()).collect();
            let mut out = vec![0.0; n];
            b.shift_arguments_in::<F4>(&mut out, &tx, &ty, k);
            assert_eq!(
                out.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                want,
                "SSE2, n {n}"
            );
            #[cfg(target_arch = "x86_64")]
            {
                type Path = unsafe fn(&GrainBalance, &mut [f64], &[f64], &[f64], &ShiftArgs);
                let mut paths: Vec<(&str, Path)> = Vec::new();
                if std::arch::is_x86_feature_detected!("avx") {
                    paths.push(("AVX", GrainBalance::shift_arguments_avx));
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    paths.push(("AVX-512F", GrainBalance::shift_arguments_avx512));
                }
                for (name, path) in paths {
                    let mut out = vec![0.0; n];
                    // SAFETY: each path was listed only where its instructions are available.
                    unsafe { path(&b, &mut out, &tx, &ty, k) };
                    assert_eq!(
                        out.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                        want,
                        "{name}, n {n}"
                    );
                }
            }
            let mut out = vec![0.0; n];
            b.shift_arguments(&mut out, &tx, &ty, k);
            assert_eq!(
                out.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                want,
                "n {n}"
            );
        }
        let (below, above) = cells.iter().fold((0, 0), |(lo, hi), c| {
            let moving = norm(c[0], c[1]) > tau_t;
            (lo + usize::from(!moving), hi + usize::from(moving))
        });
        assert!(
            below > 10 && above > 100,
            "{below} below, {above} above the threshold"
        );
    }
}
