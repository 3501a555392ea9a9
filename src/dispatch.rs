//! The run-time choice of the widest registers: a loop written once for slices, compiled for
//! AVX-512F, for AVX2 and for the baseline, the widest path the processor has taken at each
//! call (the detection is cached by the standard library).

/// A loop over slices (`$kernel`, `#[inline(always)]`) compiled for AVX-512F, for AVX2 and
/// for the baseline, the widest chosen at run time: `$name` with the paths `$avx512`, `$avx2`
/// (x86-64 only) that the tests call one by one. The kernels use only IEEE-exact operations
/// (no fused multiply-add, no reassociation), so every path gives the same bits.
macro_rules! dispatched {
    ($(#[$doc:meta])* $vis:vis fn $name:ident, $avx512:ident, $avx2:ident
        ($($arg:ident: $ty:ty),*) $(-> $ret:ty)? => $kernel:path) => {
        $(#[$doc])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: AVX-512F is available (checked just above).
                    return unsafe { $avx512($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: AVX2 is available (checked just above).
                    return unsafe { $avx2($($arg),*) };
                }
            }
            $kernel($($arg),*)
        }

        /// The kernel compiled for AVX-512F.
        ///
        /// # Safety
        /// Only where AVX-512F is available.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f")]
        unsafe fn $avx512($($arg: $ty),*) $(-> $ret)? {
            $kernel($($arg),*)
        }

        /// The kernel compiled for AVX2.
        ///
        /// # Safety
        /// Only where AVX2 is available.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        unsafe fn $avx2($($arg: $ty),*) $(-> $ret)? {
            $kernel($($arg),*)
        }
    };
}
pub(crate) use dispatched;
