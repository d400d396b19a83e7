//! The SIMD lane types of `wide` as [`Num`] values, so the pair formulas
//! written once against `Num` also run on 4 to 16 pairs at a time.
//!
//! The width follows the build target: `wide` picks its instructions at
//! compile time only, so with AVX-512 (`-C target-cpu=native` on such a
//! machine, or `x86-64-v4`) f32 runs on 16 lanes and f64 on 8; otherwise on
//! 8 and 4 (AVX2 registers, or pairs of SSE registers on plain x86-64).
//! A mask is a lane vector with all bits set or clear, as `wide` returns it.

use crate::real::Num;
use wide::{f32x16, f32x8, f64x4, f64x8};

/// The lane type of f32 on this build target.
#[cfg(target_feature = "avx512f")]
pub type F32Lanes = f32x16;
/// The lane type of f32 on this build target.
#[cfg(not(target_feature = "avx512f"))]
pub type F32Lanes = f32x8;
/// The lane type of f64 on this build target.
#[cfg(target_feature = "avx512f")]
pub type F64Lanes = f64x8;
/// The lane type of f64 on this build target.
#[cfg(not(target_feature = "avx512f"))]
pub type F64Lanes = f64x4;

/// The widest lane count of any lane type (sizes stack buffers for tails).
pub const MAX_LANES: usize = 16;

macro_rules! lanes_num {
    ($v:ident, $t:ty, $n:literal) => {
        lanes_num!($v, $t, $n, {});
    };
    ($v:ident, $t:ty, $n:literal, {$($extra:item)*}) => {
        impl Num for $v {
            type Scalar = $t;
            type Mask = $v;
            const LANES: usize = $n;
            #[inline(always)]
            fn splat(x: $t) -> Self {
                <$v>::splat(x)
            }
            #[inline(always)]
            fn load(s: &[$t], start: usize) -> Self {
                let a: [$t; $n] = s[start..start + $n].try_into().unwrap();
                <$v>::new(a)
            }
            #[inline(always)]
            fn store(self, s: &mut [$t], start: usize) {
                s[start..start + $n].copy_from_slice(self.as_array());
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$v>::sqrt(self)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                <$v>::max(self, o)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                <$v>::min(self, o)
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                <$v>::mul_add(self, a, b)
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $v {
                self.simd_lt(o)
            }
            #[inline(always)]
            fn gt(self, o: Self) -> $v {
                self.simd_gt(o)
            }
            #[inline(always)]
            fn and(a: $v, b: $v) -> $v {
                a & b
            }
            #[inline(always)]
            fn select(m: $v, a: Self, b: Self) -> Self {
                m.select(a, b)
            }
            #[inline(always)]
            fn reduce_add(self) -> $t {
                <$v>::reduce_add(self)
            }
            #[inline(always)]
            fn reduce_max(self) -> $t {
                self.to_array()
                    .into_iter()
                    .fold(<$t>::NEG_INFINITY, <$t>::max)
            }
            #[inline(always)]
            fn lane_range(lo: usize, hi: usize) -> $v {
                let index = <$v>::new(std::array::from_fn(|i| i as $t));
                index.simd_ge(<$v>::splat(lo as $t)) & index.simd_lt(<$v>::splat(hi as $t))
            }
            #[inline(always)]
            fn any(m: $v) -> bool {
                m.any()
            }
            #[inline(always)]
            fn bitmask(m: $v) -> u32 {
                m.to_bitmask()
            }
            #[inline(always)]
            fn rsqrt(self) -> Self {
                FastRsqrt::fast_rsqrt(self)
            }
            $($extra)*
        }
    };
}

/// How each lane type computes 1/sqrt(x).
trait FastRsqrt {
    fn fast_rsqrt(self) -> Self;
}

macro_rules! rsqrt_estimate {
    ($v:ident) => {
        impl FastRsqrt for $v {
            #[inline(always)]
            fn fast_rsqrt(self) -> Self {
                // Estimate (12-14 bits) plus one Newton step y (3 - x y^2) / 2.
                let y = self.recip_sqrt();
                y * (<$v>::splat(1.5) - <$v>::splat(0.5) * self * y * y)
            }
        }
    };
}

macro_rules! rsqrt_exact {
    ($v:ident) => {
        impl FastRsqrt for $v {
            #[inline(always)]
            fn fast_rsqrt(self) -> Self {
                <$v>::splat(1.0) / self.sqrt()
            }
        }
    };
}

rsqrt_estimate!(f32x8);
rsqrt_estimate!(f32x16);
rsqrt_exact!(f64x4);
rsqrt_exact!(f64x8);

lanes_num!(f32x8, f32, 8);
lanes_num!(f64x4, f64, 4);
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
lanes_num!(f32x16, f32, 16);
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
lanes_num!(f64x8, f64, 8);

// With AVX-512 the engine's gathers of b's fields and scatters of b's sums
// are single instructions (vgatherdps / vscatterdps and the pd forms)
// instead of 8-16 scalar loads and stores each.
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
lanes_num!(f32x16, f32, 16, {
    #[inline(always)]
    fn gather(s: &[f32], idx: &[u32]) -> Self {
        avx512::gather_f32(s, idx)
    }
    #[inline(always)]
    fn scatter_combine(self, s: &mut [f32], idx: &[u32], offset: u32, mask: u32, is_max: bool) {
        avx512::scatter_combine_f32(self, s, idx, offset, mask, is_max)
    }
});
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
lanes_num!(f64x8, f64, 8, {
    #[inline(always)]
    fn gather(s: &[f64], idx: &[u32]) -> Self {
        avx512::gather_f64(s, idx)
    }
    #[inline(always)]
    fn scatter_combine(self, s: &mut [f64], idx: &[u32], offset: u32, mask: u32, is_max: bool) {
        avx512::scatter_combine_f64(self, s, idx, offset, mask, is_max)
    }
});

/// Hardware gathers and scatters. Every index is checked against the slice
/// length (one vector compare) before memory is touched, so these are as
/// safe as the scalar loops they replace; tests/simd_vs_scalar.rs and
/// tests/neighbours.rs compare them with the scalar engine, and the unit
/// tests below with plain indexing.
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
mod avx512 {
    use std::arch::x86_64::*;
    use wide::{f32x16, f64x8};

    // SAFETY (every `unsafe` below, for the intrinsics as such): this
    // module is compiled only when the build target has AVX-512F, so the
    // instructions exist on every machine the binary is built for.

    /// Lane vector of wide as the intrinsics' register type and back:
    /// both are 64 bytes of plain lanes, any bit pattern valid.
    #[inline(always)]
    fn to_m512(x: f32x16) -> __m512 {
        // SAFETY: same size, both plain-data vectors of 16 f32.
        unsafe { std::mem::transmute::<f32x16, __m512>(x) }
    }
    #[inline(always)]
    fn from_m512(x: __m512) -> f32x16 {
        // SAFETY: as in `to_m512`.
        unsafe { std::mem::transmute::<__m512, f32x16>(x) }
    }
    #[inline(always)]
    fn to_m512d(x: f64x8) -> __m512d {
        // SAFETY: same size, both plain-data vectors of 8 f64.
        unsafe { std::mem::transmute::<f64x8, __m512d>(x) }
    }
    #[inline(always)]
    fn from_m512d(x: __m512d) -> f64x8 {
        // SAFETY: as in `to_m512d`.
        unsafe { std::mem::transmute::<__m512d, f64x8>(x) }
    }

    /// The 16 indices, minus `offset`, as a vector, after checking that the
    /// lanes of `mask` lie inside a slice of length `len`.
    #[inline(always)]
    fn indices16(idx: &[u32], offset: u32, len: usize, mask: u16) -> __m512i {
        let idx: &[u32; 16] = idx[..16].try_into().unwrap();
        // SAFETY: reads the 64 bytes of a [u32; 16] (unaligned load); AVX-512F
        // is present (see above).
        let outside = unsafe {
            let v = _mm512_loadu_si512(idx.as_ptr().cast());
            let v = _mm512_sub_epi32(v, _mm512_set1_epi32(offset as i32));
            // Unsigned compare: an index below `offset` wraps and fails too.
            let limit = _mm512_set1_epi32(len.min(i32::MAX as usize) as i32);
            (_mm512_mask_cmpge_epu32_mask(mask, v, limit), v)
        };
        assert!(outside.0 == 0, "gather/scatter index out of bounds");
        outside.1
    }

    #[inline(always)]
    pub fn gather_f32(s: &[f32], idx: &[u32]) -> f32x16 {
        let v = indices16(idx, 0, s.len(), u16::MAX);
        // SAFETY: every lane's index was checked to be < s.len() above; the
        // gather reads those 16 elements of `s` and nothing else.
        from_m512(unsafe { _mm512_i32gather_ps::<4>(v, s.as_ptr()) })
    }

    #[inline(always)]
    pub fn scatter_combine_f32(x: f32x16, s: &mut [f32], idx: &[u32], offset: u32, mask: u32, is_max: bool) {
        let mask = mask as u16;
        if mask == 0 {
            return;
        }
        let v = indices16(idx, offset, s.len(), mask);
        let x = to_m512(x);
        // SAFETY: the lanes of `mask` hold indices < s.len() (checked
        // above); the masked gather and scatter touch only those elements.
        // The caller guarantees distinct indices, so the read-modify-write
        // of one lane never overlaps another's.
        unsafe {
            let old = _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), mask, v, s.as_ptr());
            let new = if is_max { _mm512_max_ps(old, x) } else { _mm512_add_ps(old, x) };
            _mm512_mask_i32scatter_ps::<4>(s.as_mut_ptr(), mask, v, new);
        }
    }

    /// The first 8 indices, minus `offset`, checked as in `indices16`.
    #[inline(always)]
    fn indices8(idx: &[u32], offset: u32, len: usize, mask: u8) -> __m256i {
        let idx: &[u32; 8] = idx[..8].try_into().unwrap();
        // SAFETY: reads the 32 bytes of a [u32; 8]; AVX-512F/VL present.
        let outside = unsafe {
            let v = _mm256_loadu_si256(idx.as_ptr().cast());
            let v = _mm256_sub_epi32(v, _mm256_set1_epi32(offset as i32));
            let limit = _mm256_set1_epi32(len.min(i32::MAX as usize) as i32);
            (_mm256_mask_cmpge_epu32_mask(mask, v, limit), v)
        };
        assert!(outside.0 == 0, "gather/scatter index out of bounds");
        outside.1
    }

    #[inline(always)]
    pub fn gather_f64(s: &[f64], idx: &[u32]) -> f64x8 {
        let v = indices8(idx, 0, s.len(), u8::MAX);
        // SAFETY: every lane's index was checked to be < s.len() above.
        from_m512d(unsafe { _mm512_i32gather_pd::<8>(v, s.as_ptr()) })
    }

    #[inline(always)]
    pub fn scatter_combine_f64(x: f64x8, s: &mut [f64], idx: &[u32], offset: u32, mask: u32, is_max: bool) {
        let mask = mask as u8;
        if mask == 0 {
            return;
        }
        let v = indices8(idx, offset, s.len(), mask);
        let x = to_m512d(x);
        // SAFETY: as in `scatter_combine_f32`: checked indices of the set
        // lanes, distinct by the caller's guarantee.
        unsafe {
            let old = _mm512_mask_i32gather_pd::<8>(_mm512_setzero_pd(), mask, v, s.as_ptr());
            let new = if is_max { _mm512_max_pd(old, x) } else { _mm512_add_pd(old, x) };
            _mm512_mask_i32scatter_pd::<8>(s.as_mut_ptr(), mask, v, new);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::shape;
    use crate::real::c;

    /// Every lane of a lane formula equals the scalar formula on that lane
    /// (up to FMA rounding).
    fn lanes_match_scalar<V: Num>(tol: f64)
    where
        V::Scalar: crate::real::Real,
    {
        use crate::real::Real;
        let n = V::LANES;
        let q: Vec<V::Scalar> = (0..n)
            .map(|i| V::Scalar::from_f64(1.2 * i as f64 / n as f64))
            .collect();
        let v = V::load(&q, 0);
        let (f, fd) = shape(v);
        let r = (v * v + c::<V>(0.5)).sqrt();
        let mut out = vec![V::Scalar::default(); 3 * n];
        f.store(&mut out, 0);
        fd.store(&mut out[n..], 0);
        r.store(&mut out[2 * n..], 0);
        for i in 0..n {
            let (sf, sfd) = shape(q[i]);
            let sr = (q[i] * q[i] + V::Scalar::from_f64(0.5)).sqrt();
            for (got, want) in [(out[i], sf), (out[n + i], sfd), (out[2 * n + i], sr)] {
                let (g, w) = (got.to_f64(), want.to_f64());
                assert!(
                    (g - w).abs() <= tol * (1.0 + w.abs()),
                    "lane {i}: {g} vs {w}"
                );
            }
        }
        let m = V::lane_range(1, n - 1);
        let picked = V::select(m, c::<V>(1.0), c::<V>(0.0));
        assert_eq!(picked.reduce_add().to_f64(), (n - 2) as f64);
        assert!(!V::any(V::lane_range(n, n + 3)));
        assert_eq!(v.reduce_max(), q[n - 1]);
    }

    #[test]
    fn lane_types_agree_with_scalars() {
        lanes_match_scalar::<f32x8>(1e-6);
        lanes_match_scalar::<f32x16>(1e-6);
        lanes_match_scalar::<f64x4>(1e-14);
        lanes_match_scalar::<f64x8>(1e-14);
    }
}
