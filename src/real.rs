//! Floating-point types: the scalar [`Real`] (f32, f64) and the value type
//! [`Num`] that physics formulas are written against.
//!
//! A pair formula is written once, generic over `V: Num`, and evaluated
//! either on one scalar (`V = T`, the reference path) or on a lane vector of
//! `wide` (the SIMD path). Masks replace branches: `select(mask, a, b)`.

use std::fmt::{Debug, Display};
use std::iter::Sum;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A value a pair formula computes with: a scalar or a vector of lanes.
pub trait Num:
    Copy
    + Send
    + Sync
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// The scalar type of one lane.
    type Scalar: Real;
    /// Result of a lane-wise comparison.
    type Mask: Copy;
    /// Number of lanes (1 for scalars).
    const LANES: usize;
    /// Every lane set to `x`.
    fn splat(x: Self::Scalar) -> Self;
    /// `LANES` contiguous values starting at `start` (the caller guarantees
    /// `start + LANES <= s.len()`).
    fn load(s: &[Self::Scalar], start: usize) -> Self;
    /// Writes the lanes to `s[start..start + LANES]`.
    fn store(self, s: &mut [Self::Scalar], start: usize);
    /// Square root.
    fn sqrt(self) -> Self;
    /// Lane-wise maximum.
    fn max(self, o: Self) -> Self;
    /// Lane-wise `o` where it is larger, else `self` (also where `o` is
    /// NaN): the maximum wherever `self` is not NaN, as for a running
    /// maximum that starts from a number. One instruction on lanes, where
    /// `max`, which also takes care of a NaN `self`, costs a compare and a
    /// blend more, and a masked store (slow on AMD) when the result goes
    /// back where `self` came from.
    fn larger(self, o: Self) -> Self;
    /// Lane-wise minimum.
    fn min(self, o: Self) -> Self;
    /// `self * a + b`, fused where the target has FMA.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// Lane-wise `self < o`.
    fn lt(self, o: Self) -> Self::Mask;
    /// Lane-wise `self > o`.
    fn gt(self, o: Self) -> Self::Mask;
    /// Lane-wise logical and.
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// `a` where `m` is set, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Sum of the lanes.
    fn reduce_add(self) -> Self::Scalar;
    /// Maximum of the lanes.
    fn reduce_max(self) -> Self::Scalar;
    /// Mask of the lanes with index in `lo..hi`: the tail of a cell
    /// (`0..count`) or a block without its first lane (the self pair).
    fn lane_range(lo: usize, hi: usize) -> Self::Mask;
    /// Whether any lane of `m` is set (lets the engine skip empty blocks).
    fn any(m: Self::Mask) -> bool;
    /// How many lanes of `m` are set (the engine's lane-use count).
    fn count(m: Self::Mask) -> usize;
    /// The lanes of `m` as bits (lane i set: bit i), to visit them in order.
    fn bits(m: Self::Mask) -> u32;
    /// 1 / sqrt(self): exact on scalars and f64 lanes; on f32 lanes the
    /// hardware estimate refined by one Newton step (relative error ~1e-7,
    /// one multiply chain instead of a square root and a division).
    #[inline(always)]
    fn rsqrt(self) -> Self {
        Self::splat(<Self::Scalar as Real>::from_f64(1.0)) / self.sqrt()
    }
}

/// A scalar floating-point type the solver runs in (f32 or f64).
pub trait Real:
    Num<Scalar = Self, Mask = bool>
    + PartialOrd
    + Debug
    + Display
    + Default
    + Sum
    + bytemuck::Pod
    + 'static
{
    /// Name for messages and snapshots ("f32", "f64").
    const NAME: &'static str;
    /// Machine epsilon.
    const EPSILON: Self;
    /// Conversion from f64 (rounding for f32).
    fn from_f64(x: f64) -> Self;
    /// Conversion to f64 (exact).
    fn to_f64(self) -> f64;
    /// Absolute value.
    fn abs(self) -> Self;
    /// `self^e`.
    fn powf(self, e: Self) -> Self;
    /// Finite (not NaN, not infinite).
    fn is_finite(self) -> bool;
    /// Round half away from zero.
    fn round(self) -> Self;
    /// Largest integer not above.
    fn floor(self) -> Self;
    /// The cell coordinates of positions `xs` on one axis, `floor((x -
    /// origin) * inv)` clamped to `0..=last` (a NaN to 0; `last` below
    /// 2^31), times `stride`: written into `out` (`add` false) or added to
    /// it. On lanes, with the bits of the scalar formula (the floor and
    /// the clamps are exact).
    fn cell_coords(
        xs: &[Self],
        origin: Self,
        inv: Self,
        last: u32,
        stride: u32,
        add: bool,
        out: &mut [u32],
    );
    /// The SIMD lane vector of this scalar (see [`crate::lanes`]): 16 or 8
    /// lanes of f32, 8 or 4 of f64, by whether the build target has AVX-512.
    type Lanes: Num<Scalar = Self>;
}

/// The largest f32 below 2^31, exact in f64 too: coordinates are clamped
/// to it as floats, then to the last cell as integers, which is exact
/// where the last cell is not an f32 (past 2^24).
const COORD_CAP: f64 = 2147483520.0;

/// The cell coordinate of one position (see [`Real::cell_coords`]).
#[inline(always)]
pub(crate) fn cell_coord<T: Real>(x: T, origin: T, inv: T, last: u32) -> u32 {
    let c = ((x - origin) * inv).floor();
    // `>=` is false for a NaN: it becomes 0 here.
    let c = if c >= T::splat(Default::default()) {
        c
    } else {
        T::splat(Default::default())
    };
    let cap = T::from_f64(COORD_CAP);
    ((if c < cap { c } else { cap }).to_f64() as u32).min(last)
}

macro_rules! scalar_num {
    ($t:ty, $lanes:ty, $coord_lanes:ty, $int_lanes:ty, $coord_n:literal, $to_int:expr) => {
        impl Num for $t {
            type Scalar = $t;
            type Mask = bool;
            const LANES: usize = 1;
            #[inline(always)]
            fn splat(x: $t) -> Self {
                x
            }
            #[inline(always)]
            fn load(s: &[$t], start: usize) -> Self {
                s[start]
            }
            #[inline(always)]
            fn store(self, s: &mut [$t], start: usize) {
                s[start] = self;
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                <$t>::max(self, o)
            }
            #[inline(always)]
            fn larger(self, o: Self) -> Self {
                // `max` itself (the same for a self that is not NaN): as a
                // branch, loops of it vectorise into masked stores.
                <$t>::max(self, o)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                <$t>::min(self, o)
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                // Plain multiply-add: `f64::mul_add` is a libm call without FMA
                // in the target, and the reference path should be simple.
                self * a + b
            }
            #[inline(always)]
            fn lt(self, o: Self) -> bool {
                self < o
            }
            #[inline(always)]
            fn gt(self, o: Self) -> bool {
                self > o
            }
            #[inline(always)]
            fn and(a: bool, b: bool) -> bool {
                a && b
            }
            #[inline(always)]
            fn select(m: bool, a: Self, b: Self) -> Self {
                if m {
                    a
                } else {
                    b
                }
            }
            #[inline(always)]
            fn reduce_add(self) -> $t {
                self
            }
            #[inline(always)]
            fn reduce_max(self) -> $t {
                self
            }
            #[inline(always)]
            fn lane_range(lo: usize, hi: usize) -> bool {
                lo == 0 && hi > 0
            }
            #[inline(always)]
            fn any(m: bool) -> bool {
                m
            }
            #[inline(always)]
            fn count(m: bool) -> usize {
                usize::from(m)
            }
            #[inline(always)]
            fn bits(m: bool) -> u32 {
                u32::from(m)
            }
        }

        impl Real for $t {
            const NAME: &'static str = stringify!($t);
            const EPSILON: $t = <$t>::EPSILON;
            type Lanes = $lanes;
            #[inline(always)]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn powf(self, e: Self) -> Self {
                <$t>::powf(self, e)
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline(always)]
            fn round(self) -> Self {
                <$t>::round(self)
            }
            #[inline(always)]
            fn floor(self) -> Self {
                <$t>::floor(self)
            }
            fn cell_coords(
                xs: &[$t],
                origin: $t,
                inv: $t,
                last: u32,
                stride: u32,
                add: bool,
                out: &mut [u32],
            ) {
                type L = $coord_lanes;
                type I = $int_lanes;
                const N: usize = $coord_n;
                let st = I::splat(stride as i32);
                assert_eq!(xs.len(), out.len(), "a coordinate per position");
                assert!(last <= COORD_CAP as u32, "{last} cells on an axis");
                let li = I::splat(last as i32);
                let (o, s, l, z) = (
                    L::splat(origin),
                    L::splat(inv),
                    L::splat(COORD_CAP as $t),
                    L::splat(0.0),
                );
                let whole = xs.len() / N * N;
                for (x, c) in xs[..whole]
                    .chunks_exact(N)
                    .zip(out[..whole].chunks_exact_mut(N))
                {
                    let x = L::from(<[$t; N]>::try_from(x).expect("N lanes"));
                    // The max takes its second operand where the first is
                    // NaN (vmaxps), so a NaN becomes 0 as in `cell_coord`.
                    let k = ((x - o) * s).floor().fast_max(z).fast_min(l);
                    let k = $to_int(k).min(li) * st;
                    let c: &mut [u32; N] = c.try_into().expect("N lanes");
                    let k = if add {
                        k + I::from(bytemuck::cast::<_, [i32; N]>(*c))
                    } else {
                        k
                    };
                    *c = bytemuck::cast(k.to_array());
                }
                for (x, c) in xs[whole..].iter().zip(&mut out[whole..]) {
                    let k = cell_coord(*x, origin, inv, last) * stride;
                    *c = if add { *c + k } else { k };
                }
            }
        }
    };
}

scalar_num!(
    f32,
    crate::lanes::F32Lanes,
    wide::f32x8,
    wide::i32x8,
    8,
    |k: wide::f32x8| k.fast_trunc_int()
);
// (f64x4 has no cheap conversion to i32 lanes: per lane, after the clamp.)
scalar_num!(
    f64,
    crate::lanes::F64Lanes,
    wide::f64x4,
    wide::i32x4,
    4,
    |k: wide::f64x4| { wide::i32x4::from(k.to_array().map(|k| k as i32)) }
);

/// Shorthand for a constant in a generic formula.
#[inline(always)]
pub fn c<V: Num>(x: f64) -> V {
    V::splat(<V::Scalar as Real>::from_f64(x))
}
