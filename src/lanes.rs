//! The SIMD lane types of `wide` as [`Num`] values, so the pair formulas
//! written once against `Num` also run on 4 to 16 pairs at a time.
//!
//! The width follows the build target: `wide` picks its instructions at
//! compile time only, so with AVX-512 (`-C target-cpu=native` on such a
//! machine, or `x86-64-v4`) f32 runs on 16 lanes and f64 on 8; otherwise on
//! 8 and 4 (AVX2 registers, or pairs of SSE registers on plain x86-64).
//! A mask is a lane vector with all bits set or clear, as `wide` returns it.

use crate::real::Num;
use wide::{f32x16, f32x4, f32x8, f64x2, f64x4, f64x8};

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
            fn larger(self, o: Self) -> Self {
                // vmaxps o, self on x86: o where o > self, else self (a
                // NaN in either gives self).
                <$v>::fast_max(o, self)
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
                HalvesMax::halves_max(self)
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
            fn count(m: $v) -> usize {
                m.to_bitmask().count_ones() as usize
            }
            #[inline(always)]
            fn bits(m: $v) -> u32 {
                m.to_bitmask()
            }
            #[inline(always)]
            fn rsqrt(self) -> Self {
                FastRsqrt::fast_rsqrt(self)
            }
        }
    };
}

/// The maximum of the lanes by halves: a vector max of the two halves per
/// level, not a chain of scalar ones (the j-blocks' boxes take five per
/// block). NaN lanes are dropped, as by `max`.
trait HalvesMax {
    type Scalar;
    fn halves_max(self) -> Self::Scalar;
}

macro_rules! halves_max {
    ($v:ident, $t:ty, $half:ident, $n:literal) => {
        impl HalvesMax for $v {
            type Scalar = $t;
            #[inline(always)]
            fn halves_max(self) -> $t {
                let a = self.to_array();
                let lo: [$t; $n / 2] = a[..$n / 2].try_into().unwrap();
                let hi: [$t; $n / 2] = a[$n / 2..].try_into().unwrap();
                $half::new(lo).max($half::new(hi)).halves_max()
            }
        }
    };
}

impl HalvesMax for f32x4 {
    type Scalar = f32;
    #[inline(always)]
    fn halves_max(self) -> f32 {
        let a = self.to_array();
        a[0].max(a[2]).max(a[1].max(a[3]))
    }
}

impl HalvesMax for f64x2 {
    type Scalar = f64;
    #[inline(always)]
    fn halves_max(self) -> f64 {
        let a = self.to_array();
        a[0].max(a[1])
    }
}

halves_max!(f32x8, f32, f32x4, 8);
halves_max!(f32x16, f32, f32x8, 16);
halves_max!(f64x4, f64, f64x2, 4);
halves_max!(f64x8, f64, f64x4, 8);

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
lanes_num!(f32x16, f32, 16);
lanes_num!(f64x4, f64, 4);
lanes_num!(f64x8, f64, 8);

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

    /// `larger` is `max` for a running maximum that is not NaN, lane by
    /// lane and on the scalars: numbers of both signs, ties, infinities,
    /// and a NaN `o`, which leaves `self`.
    fn larger_is_max_of_a_number<V: Num>()
    where
        V::Scalar: crate::real::Real,
    {
        use crate::real::Real;
        let n = V::LANES;
        let values = [-2.5, -0.0, 0.0, 1.0, 3.0, f64::INFINITY, f64::NEG_INFINITY];
        let mut with_nan = values.to_vec();
        with_nan.push(f64::NAN);
        let lane = |f: &dyn Fn(usize) -> f64| -> Vec<V::Scalar> {
            (0..n).map(|i| V::Scalar::from_f64(f(i))).collect()
        };
        for shift in 0..with_nan.len() {
            let x = lane(&|i| values[i % values.len()]);
            let o = lane(&|i| with_nan[(i + shift) % with_nan.len()]);
            let mut got = vec![V::Scalar::default(); n];
            V::load(&x, 0).larger(V::load(&o, 0)).store(&mut got, 0);
            for i in 0..n {
                let want = if o[i].to_f64().is_nan() {
                    x[i]
                } else {
                    x[i].max(o[i])
                };
                let scalar = x[i].larger(o[i]);
                for (what, g) in [("lanes", got[i]), ("scalar", scalar)] {
                    // Equal as numbers (a tie of zeros may give either sign).
                    assert!(
                        g == want,
                        "{what} lane {i}: larger({:?}, {:?}) = {g:?}",
                        x[i],
                        o[i]
                    );
                }
            }
        }
    }

    /// `reduce_max` finds the largest lane wherever it is, drops NaN
    /// lanes as `max` does, and gives -inf only for all -inf.
    fn reduce_max_is_the_largest_lane<V: Num>()
    where
        V::Scalar: crate::real::Real,
    {
        use crate::real::Real;
        let n = V::LANES;
        let of = |f: &dyn Fn(usize) -> f64| -> V {
            let x: Vec<V::Scalar> = (0..n).map(|i| V::Scalar::from_f64(f(i))).collect();
            V::load(&x, 0)
        };
        for at in 0..n {
            let v = of(&|i| if i == at { 7.5 } else { -(i as f64) - 1.0 });
            assert_eq!(v.reduce_max().to_f64(), 7.5, "largest at lane {at}");
            let nan = of(&|i| if i == at { f64::NAN } else { i as f64 });
            let want = if at == n - 1 {
                n as f64 - 2.0
            } else {
                n as f64 - 1.0
            };
            assert_eq!(nan.reduce_max().to_f64(), want, "NaN at lane {at}");
        }
        let low = of(&|_| f64::NEG_INFINITY);
        assert_eq!(low.reduce_max().to_f64(), f64::NEG_INFINITY);
    }

    #[test]
    fn reduce_max_finds_the_largest_lane() {
        reduce_max_is_the_largest_lane::<f32x8>();
        reduce_max_is_the_largest_lane::<f32x16>();
        reduce_max_is_the_largest_lane::<f64x4>();
        reduce_max_is_the_largest_lane::<f64x8>();
    }

    #[test]
    fn larger_is_max_where_self_is_a_number() {
        larger_is_max_of_a_number::<f32x8>();
        larger_is_max_of_a_number::<f32x16>();
        larger_is_max_of_a_number::<f64x4>();
        larger_is_max_of_a_number::<f64x8>();
    }

    #[test]
    fn lane_types_agree_with_scalars() {
        lanes_match_scalar::<f32x8>(1e-6);
        lanes_match_scalar::<f32x16>(1e-6);
        lanes_match_scalar::<f64x4>(1e-14);
        lanes_match_scalar::<f64x8>(1e-14);
    }
}
