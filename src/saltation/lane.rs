//! The arithmetic of the grain balance over one cell (`f64`), four cells at once ([`F4`],
//! [`F4Avx`]) or eight ([`F8Avx512`]), so that one piece of code serves the single-cell solve
//! and the lockstep row solve of [`super::grain::GrainBalance::solve_row`]. Only IEEE-exact
//! operations (`+ − × ÷ √`, comparisons): each lane computes the same bits as the `f64` code.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A number type of the grain balance: `f64`, or four `f64` lanes.
pub(super) trait Lane:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// Square root, lane by lane.
    fn sqrt(self) -> Self;
    /// Absolute value (the sign bit cleared), lane by lane.
    fn abs(self) -> Self;
    /// `if self > other { a } else { b }`, lane by lane.
    fn if_gt(self, other: Self, a: Self, b: Self) -> Self;
}

impl Lane for f64 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn if_gt(self, other: Self, a: Self, b: Self) -> Self {
        if self > other { a } else { b }
    }
}

/// Four or eight lanes, read and written through arrays of eight (the first [`Pack::N`] used):
/// the lanes of the row solve's lockstep groups.
pub(super) trait Pack: Lane {
    /// Number of lanes, a multiple of four.
    const N: usize;
    /// The lanes `x[..N]`.
    fn load8(x: [f64; 8]) -> Self;
    /// The lanes in `[..N]` (the rest zero).
    fn lanes8(self) -> [f64; 8];
}

/// A four-lane type over the module `$imp` of its instructions (`V`, `load`, `store`, `add`,
/// `sub`, `mul`, `div`, `neg`, `sqrt`, `abs`, `if_gt`): the operators and [`Lane`], [`Pack`].
macro_rules! quad {
    ($ty:ident, $imp:ident) => {
        impl Pack for $ty {
            const N: usize = 4;
            #[inline(always)]
            fn load8(x: [f64; 8]) -> Self {
                $ty($imp::load([x[0], x[1], x[2], x[3]]))
            }
            #[inline(always)]
            fn lanes8(self) -> [f64; 8] {
                let x = $imp::store(self.0);
                [x[0], x[1], x[2], x[3], 0.0, 0.0, 0.0, 0.0]
            }
        }
        lanes!(@ops $ty, $imp);
    };
}

/// The operators and [`Lane`] of a lane type over the module `$imp` of its instructions
/// (`V`, `splat`, `add`, `sub`, `mul`, `div`, `neg`, `sqrt`, `abs`, `if_gt`).
macro_rules! lanes {
    (@ops $ty:ident, $imp:ident) => {
        lanes!(@op $ty, $imp, Add, add);
        lanes!(@op $ty, $imp, Sub, sub);
        lanes!(@op $ty, $imp, Mul, mul);
        lanes!(@op $ty, $imp, Div, div);
        impl Neg for $ty {
            type Output = $ty;
            #[inline(always)]
            fn neg(self) -> $ty {
                $ty($imp::neg(self.0))
            }
        }
        impl Lane for $ty {
            #[inline(always)]
            fn splat(x: f64) -> Self {
                $ty($imp::splat(x))
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                $ty($imp::sqrt(self.0))
            }
            #[inline(always)]
            fn abs(self) -> Self {
                $ty($imp::abs(self.0))
            }
            #[inline(always)]
            fn if_gt(self, other: Self, a: Self, b: Self) -> Self {
                $ty($imp::if_gt(self.0, other.0, a.0, b.0))
            }
        }
    };
    (@op $ty:ident, $imp:ident, $trait:ident, $method:ident) => {
        impl $trait for $ty {
            type Output = $ty;
            #[inline(always)]
            fn $method(self, o: $ty) -> $ty {
                $ty($imp::$method(self.0, o.0))
            }
        }
    };
}

/// Four lanes of `f64`. On x86-64 two SSE2 registers (SSE2 is part of the x86-64 baseline,
/// so no feature detection is needed), elsewhere an array the compiler may vectorise.
/// Read and written through arrays ([`Pack::load8`], [`Pack::lanes8`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct F4(imp::V);
quad!(F4, imp);

/// Four lanes of `f64` in one AVX register. Its operations are AVX instructions, so a value
/// may only be made and used in code that runs where AVX is available (a function with
/// `#[target_feature(enable = "avx")]` called after `is_x86_feature_detected!("avx")`, into
/// which these `#[inline(always)]` operations are inlined). The same IEEE operations as
/// [`F4`]'s SSE2 code, four lanes at a time: the same bits.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
pub(super) struct F4Avx(avx::V);
#[cfg(target_arch = "x86_64")]
quad!(F4Avx, avx);

/// `pub fn $name(args) -> V` calling the intrinsic `$intr` with them, in a module of
/// instructions (`avx`, `avx512`) whose lane type exists only where they are available.
#[cfg(target_arch = "x86_64")]
macro_rules! intrinsic {
    ($name:ident($($arg:ident: $t:ty),+) = $intr:ident) => {
        #[inline(always)]
        pub fn $name($($arg: $t),+) -> V {
            // SAFETY: the module's instruction set is available (the contract of its lane type).
            unsafe { $intr($($arg),+) }
        }
    };
}

/// The AVX instructions of [`F4Avx`]. Every `unsafe` block here relies on the type's contract:
/// an `F4Avx` exists only where AVX is available.
#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::{
        __m256d, _CMP_GT_OQ, _mm256_add_pd, _mm256_andnot_pd, _mm256_blendv_pd, _mm256_cmp_pd,
        _mm256_div_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd, _mm256_sqrt_pd,
        _mm256_storeu_pd, _mm256_sub_pd, _mm256_xor_pd,
    };

    pub type V = __m256d;

    intrinsic!(splat(x: f64) = _mm256_set1_pd);
    #[inline(always)]
    pub fn load(x: [f64; 4]) -> V {
        // SAFETY: AVX is available (module docs); reads four f64 from a local array.
        unsafe { _mm256_loadu_pd(x.as_ptr()) }
    }
    #[inline(always)]
    pub fn store(v: V) -> [f64; 4] {
        let mut x = [0.0; 4];
        // SAFETY: AVX is available (module docs); writes four f64 into a local array.
        unsafe { _mm256_storeu_pd(x.as_mut_ptr(), v) };
        x
    }
    intrinsic!(add(a: V, b: V) = _mm256_add_pd);
    intrinsic!(sub(a: V, b: V) = _mm256_sub_pd);
    intrinsic!(mul(a: V, b: V) = _mm256_mul_pd);
    intrinsic!(div(a: V, b: V) = _mm256_div_pd);
    intrinsic!(sqrt(a: V) = _mm256_sqrt_pd);
    #[inline(always)]
    pub fn neg(a: V) -> V {
        // SAFETY: AVX is available (module docs).
        unsafe { _mm256_xor_pd(a, _mm256_set1_pd(-0.0)) }
    }
    #[inline(always)]
    pub fn abs(a: V) -> V {
        // SAFETY: AVX is available (module docs).
        unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), a) }
    }
    #[inline(always)]
    pub fn if_gt(x: V, y: V, a: V, b: V) -> V {
        // SAFETY: AVX is available (module docs). Ordered `>` (false where either is NaN), as
        // SSE2's `cmpgt`.
        unsafe { _mm256_blendv_pd(b, a, _mm256_cmp_pd::<_CMP_GT_OQ>(x, y)) }
    }
}

/// Eight lanes of `f64` in one AVX-512 register, under the contract of [`F4Avx`] with AVX-512F
/// in place of AVX: made and used only in code compiled for AVX-512F where it is available. The
/// same IEEE operations as [`F4`], eight lanes at a time: the same bits.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
pub(super) struct F8Avx512(avx512::V);
#[cfg(target_arch = "x86_64")]
impl Pack for F8Avx512 {
    const N: usize = 8;
    #[inline(always)]
    fn load8(x: [f64; 8]) -> Self {
        F8Avx512(avx512::load(x))
    }
    #[inline(always)]
    fn lanes8(self) -> [f64; 8] {
        avx512::store(self.0)
    }
}
#[cfg(target_arch = "x86_64")]
lanes!(@ops F8Avx512, avx512);

/// The AVX-512F instructions of [`F8Avx512`]. Every `unsafe` block here relies on the type's
/// contract: an `F8Avx512` exists only where AVX-512F is available.
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::{
        __m512d, _CMP_GT_OQ, _mm512_abs_pd, _mm512_add_pd, _mm512_castpd_si512,
        _mm512_castsi512_pd, _mm512_cmp_pd_mask, _mm512_div_pd, _mm512_loadu_pd,
        _mm512_mask_blend_pd, _mm512_mul_pd, _mm512_set1_epi64, _mm512_set1_pd, _mm512_sqrt_pd,
        _mm512_storeu_pd, _mm512_sub_pd, _mm512_xor_si512,
    };

    pub type V = __m512d;

    intrinsic!(splat(x: f64) = _mm512_set1_pd);
    #[inline(always)]
    pub fn load(x: [f64; 8]) -> V {
        // SAFETY: AVX-512F is available (module docs); reads eight f64 from a local array.
        unsafe { _mm512_loadu_pd(x.as_ptr()) }
    }
    #[inline(always)]
    pub fn store(v: V) -> [f64; 8] {
        let mut x = [0.0; 8];
        // SAFETY: AVX-512F is available (module docs); writes eight f64 into a local array.
        unsafe { _mm512_storeu_pd(x.as_mut_ptr(), v) };
        x
    }
    intrinsic!(add(a: V, b: V) = _mm512_add_pd);
    intrinsic!(sub(a: V, b: V) = _mm512_sub_pd);
    intrinsic!(mul(a: V, b: V) = _mm512_mul_pd);
    intrinsic!(div(a: V, b: V) = _mm512_div_pd);
    intrinsic!(sqrt(a: V) = _mm512_sqrt_pd);
    intrinsic!(abs(a: V) = _mm512_abs_pd);
    #[inline(always)]
    pub fn neg(a: V) -> V {
        // SAFETY: AVX-512F is available (module docs). The sign bit flipped (an integer xor:
        // the floating-point one is AVX-512DQ).
        unsafe {
            let sign = _mm512_set1_epi64(i64::MIN);
            _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(a), sign))
        }
    }
    #[inline(always)]
    pub fn if_gt(x: V, y: V, a: V, b: V) -> V {
        // SAFETY: AVX-512F is available (module docs). Ordered `>` (false where either is
        // NaN), as SSE2's `cmpgt`.
        unsafe { _mm512_mask_blend_pd(_mm512_cmp_pd_mask::<_CMP_GT_OQ>(x, y), b, a) }
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unused_unsafe)] // the SSE2 intrinsics are `unsafe fn` before Rust 1.87, safe after
mod imp {
    use std::arch::x86_64::{
        __m128d, _mm_add_pd, _mm_and_pd, _mm_andnot_pd, _mm_cmpgt_pd, _mm_div_pd, _mm_loadu_pd,
        _mm_mul_pd, _mm_or_pd, _mm_set1_pd, _mm_sqrt_pd, _mm_storeu_pd, _mm_sub_pd, _mm_xor_pd,
    };

    pub type V = [__m128d; 2];

    #[inline(always)]
    pub fn splat(x: f64) -> V {
        load([x; 4])
    }
    #[inline(always)]
    pub fn load(x: [f64; 4]) -> V {
        // SAFETY: reads two f64 from each half of a local array.
        unsafe { [_mm_loadu_pd(x.as_ptr()), _mm_loadu_pd(x.as_ptr().add(2))] }
    }
    #[inline(always)]
    pub fn store(v: V) -> [f64; 4] {
        let mut x = [0.0; 4];
        // SAFETY: writes two f64 into each half of a local array.
        unsafe {
            _mm_storeu_pd(x.as_mut_ptr(), v[0]);
            _mm_storeu_pd(x.as_mut_ptr().add(2), v[1]);
        }
        x
    }
    macro_rules! binary {
        ($name:ident, $intr:ident) => {
            #[inline(always)]
            pub fn $name(a: V, b: V) -> V {
                // SAFETY: SSE2 is enabled on every x86-64 target.
                unsafe { [$intr(a[0], b[0]), $intr(a[1], b[1])] }
            }
        };
    }
    binary!(add, _mm_add_pd);
    binary!(sub, _mm_sub_pd);
    binary!(mul, _mm_mul_pd);
    binary!(div, _mm_div_pd);
    #[inline(always)]
    pub fn neg(a: V) -> V {
        // SAFETY: SSE2 is enabled on every x86-64 target.
        unsafe {
            let sign = _mm_set1_pd(-0.0);
            [_mm_xor_pd(a[0], sign), _mm_xor_pd(a[1], sign)]
        }
    }
    #[inline(always)]
    pub fn sqrt(a: V) -> V {
        // SAFETY: SSE2 is enabled on every x86-64 target.
        unsafe { [_mm_sqrt_pd(a[0]), _mm_sqrt_pd(a[1])] }
    }
    #[inline(always)]
    pub fn abs(a: V) -> V {
        // SAFETY: SSE2 is enabled on every x86-64 target.
        unsafe {
            let sign = _mm_set1_pd(-0.0);
            [_mm_andnot_pd(sign, a[0]), _mm_andnot_pd(sign, a[1])]
        }
    }
    #[inline(always)]
    pub fn if_gt(x: V, y: V, a: V, b: V) -> V {
        // SAFETY: SSE2 is enabled on every x86-64 target.
        unsafe {
            let pick = |k: usize| {
                let m = _mm_cmpgt_pd(x[k], y[k]);
                _mm_or_pd(_mm_and_pd(m, a[k]), _mm_andnot_pd(m, b[k]))
            };
            [pick(0), pick(1)]
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod imp {
    pub type V = [f64; 4];

    #[inline(always)]
    pub fn splat(x: f64) -> V {
        [x; 4]
    }
    #[inline(always)]
    pub fn load(x: [f64; 4]) -> V {
        x
    }
    #[inline(always)]
    pub fn store(v: V) -> [f64; 4] {
        v
    }
    macro_rules! binary {
        ($name:ident, $op:tt) => {
            #[inline(always)]
            pub fn $name(a: V, b: V) -> V {
                std::array::from_fn(|l| a[l] $op b[l])
            }
        };
    }
    binary!(add, +);
    binary!(sub, -);
    binary!(mul, *);
    binary!(div, /);
    #[inline(always)]
    pub fn neg(a: V) -> V {
        a.map(|x| -x)
    }
    #[inline(always)]
    pub fn sqrt(a: V) -> V {
        a.map(f64::sqrt)
    }
    #[inline(always)]
    pub fn abs(a: V) -> V {
        a.map(f64::abs)
    }
    #[inline(always)]
    pub fn if_gt(x: V, y: V, a: V, b: V) -> V {
        std::array::from_fn(|l| if x[l] > y[l] { a[l] } else { b[l] })
    }
}
