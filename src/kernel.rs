//! Smoothing kernels with support radius h: the M4 cubic spline (SEED-NOTES.md,
//! "Kernel"; the default) and the Wendland C2 and C4 functions (Wendland
//! 1995; as SPH kernels Dehnen & Aly 2012, MNRAS 425, 1068).
//!
//! W(r, h) = sigma / h^d f(q), q = r / h, so W = 0 for r >= h: h is the
//! support radius (Dehnen & Aly's H), not half of it. The M4 spline is
//! f(q) = 6q^3 - 6q^2 + 1 (q < 1/2), 2(1 - q)^3 (1/2 <= q < 1), 0 otherwise.
//!
//! Each kernel is a zero-sized type implementing [`Kernel`], so that a pair
//! loop generic over `K: Kernel` and `const D: usize` calls
//! `K::shape::<V, D>(q)` and `K::sigma(D)` with everything resolved at compile
//! time; [`KernelKind`] is the run-time choice (`Config::kernel`, the CLI's
//! `--kernel`). The free functions [`sigma`], [`shape`], [`w`], [`dw_dr`] and
//! [`dw_dh`] are the cubic spline's.

use std::fmt;
use std::str::FromStr;

use crate::real::{c, Num};

/// A smoothing kernel W = sigma(d) / h^d f(q), q = r / h, h the support radius.
///
/// Implementors are zero-sized markers; every method is an associated
/// function, so `K::shape::<V, D>(q)` in `#[inline(always)]` code costs
/// exactly the kernel's arithmetic.
pub trait Kernel: Copy + Send + Sync + Default + fmt::Debug + 'static {
    /// The run-time name (`KernelKind`'s, e.g. "wendland-c2").
    const NAME: &'static str;
    /// This kernel as a run-time choice.
    const KIND: KernelKind;

    /// Normalisation sigma in d dimensions, so that the integral of W over
    /// space is 1.
    fn sigma(dim: usize) -> f64;

    /// Shape function f(q) and its derivative f'(q) in D dimensions (the
    /// Wendland functions differ between 1D and 2D/3D), for any q >= 0:
    /// f(0) = 1, f = f' = 0 exactly for q >= 1. Branch free (max, min and
    /// select), so it vectorises on lanes.
    fn shape<V: Num, const D: usize>(q: V) -> (V, V);

    /// Default neighbour target: particles inside the support at uniform
    /// density, V_d h^d n (see `Config::neighbours`).
    fn default_neighbours(dim: usize) -> f64;

    /// f(q), f'(q) for a run-time dimension (1, 2, anything else 3), scalar.
    fn shape_in(dim: usize, q: f64) -> (f64, f64) {
        match dim {
            1 => Self::shape::<f64, 1>(q),
            2 => Self::shape::<f64, 2>(q),
            _ => Self::shape::<f64, 3>(q),
        }
    }

    /// W(r, h) in d dimensions, scalar, for tests and interpolation.
    fn w(dim: usize, r: f64, h: f64) -> f64 {
        Self::sigma(dim) / h.powi(dim as i32) * Self::shape_in(dim, r / h).0
    }

    /// dW/dr (r, h) in d dimensions, scalar.
    fn dw_dr(dim: usize, r: f64, h: f64) -> f64 {
        Self::sigma(dim) / h.powi(dim as i32 + 1) * Self::shape_in(dim, r / h).1
    }

    /// dW/dh (r, h) = -sigma / h^(d+1) (d f(q) + q f'(q)), scalar.
    fn dw_dh(dim: usize, r: f64, h: f64) -> f64 {
        let q = r / h;
        let (f, fd) = Self::shape_in(dim, q);
        -Self::sigma(dim) / h.powi(dim as i32 + 1) * (dim as f64 * f + q * fd)
    }
}

/// The M4 cubic spline (the default kernel).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CubicSpline;

/// Wendland C2: f = (1-q)^3 (1+3q) in 1D, (1-q)^4 (1+4q) in 2D and 3D.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WendlandC2;

/// Wendland C4: f = (1-q)^5 (1+5q+8q^2) in 1D, (1-q)^6 (1+6q+35/3 q^2) in
/// 2D and 3D.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WendlandC4;

impl Kernel for CubicSpline {
    const NAME: &'static str = "cubic";
    const KIND: KernelKind = KernelKind::CubicSpline;

    /// 4/3, 40/(7 pi), 8/pi.
    #[inline(always)]
    fn sigma(dim: usize) -> f64 {
        sigma(dim)
    }

    #[inline(always)]
    fn shape<V: Num, const D: usize>(q: V) -> (V, V) {
        shape(q)
    }

    /// 5, 18, 58: h = 2.5, 2.39, 2.4 mean spacings.
    fn default_neighbours(dim: usize) -> f64 {
        match dim {
            1 => 5.0,
            2 => 18.0,
            _ => 58.0,
        }
    }
}

// Normalisations of the Wendland functions in support-radius form, from
// Dehnen & Aly (2012), MNRAS 425, 1068, Table 1 (their C for nu = 1, 2, 3,
// W = C / H^nu psi(r/H)); tests/suite/kernel.rs checks them by quadrature:
//   C2: 5/4, 7/pi, 21/(2 pi);   C4: 3/2, 9/pi, 495/(32 pi).
//
// Neighbour targets. Dehnen & Aly's N_H = 4 pi/3 H^3 n, H the support
// radius, is our `Config::neighbours` in 3D. They find the Wendland
// kernels free of the pairing instability at any N_H, and recommend
// N_H ~ 100 for C2 and ~ 200 for C4 in 3D (more neighbours for the
// smoother kernel, whose resolution scale is a smaller fraction of H).
// These set H = 2.88 and 3.63 mean spacings; 1D and 2D take the same
// ratio H / spacing: 2 H n = 5.76 and 7.26, pi H^2 n = 26.0 and 41.4,
// rounded to 6, 26 and 7.5, 41. A uniform lattice then has the density
// right to 0.6% or better in every dimension (tests/suite/kernel.rs).

impl Kernel for WendlandC2 {
    const NAME: &'static str = "wendland-c2";
    const KIND: KernelKind = KernelKind::WendlandC2;

    #[inline(always)]
    fn sigma(dim: usize) -> f64 {
        match dim {
            1 => 5.0 / 4.0,
            2 => 7.0 / std::f64::consts::PI,
            _ => 21.0 / (2.0 * std::f64::consts::PI),
        }
    }

    #[inline(always)]
    fn shape<V: Num, const D: usize>(q: V) -> (V, V) {
        let zero = V::splat(Default::default());
        let om = (c::<V>(1.0) - q).max(zero);
        // The polynomial factor of q clamped to the support, so that it stays
        // finite however far outside q lies (it is multiplied by 0 there).
        let qc = q.min(c::<V>(1.0));
        let om2 = om * om;
        if D == 1 {
            // (1-q)^3 (1+3q), f' = -12 q (1-q)^2
            (
                om2 * om * c::<V>(3.0).mul_add(qc, c::<V>(1.0)),
                c::<V>(-12.0) * qc * om2,
            )
        } else {
            // (1-q)^4 (1+4q), f' = -20 q (1-q)^3
            let om3 = om2 * om;
            (
                om3 * om * c::<V>(4.0).mul_add(qc, c::<V>(1.0)),
                c::<V>(-20.0) * qc * om3,
            )
        }
    }

    /// 6, 26, 100 (see the comment above).
    fn default_neighbours(dim: usize) -> f64 {
        match dim {
            1 => 6.0,
            2 => 26.0,
            _ => 100.0,
        }
    }
}

impl Kernel for WendlandC4 {
    const NAME: &'static str = "wendland-c4";
    const KIND: KernelKind = KernelKind::WendlandC4;

    #[inline(always)]
    fn sigma(dim: usize) -> f64 {
        match dim {
            1 => 3.0 / 2.0,
            2 => 9.0 / std::f64::consts::PI,
            _ => 495.0 / (32.0 * std::f64::consts::PI),
        }
    }

    #[inline(always)]
    fn shape<V: Num, const D: usize>(q: V) -> (V, V) {
        let zero = V::splat(Default::default());
        let om = (c::<V>(1.0) - q).max(zero);
        let qc = q.min(c::<V>(1.0));
        let om2 = om * om;
        let om4 = om2 * om2;
        if D == 1 {
            // (1-q)^5 (1+5q+8q^2), f' = -14 q (1+4q) (1-q)^4
            let poly = c::<V>(8.0)
                .mul_add(qc, c::<V>(5.0))
                .mul_add(qc, c::<V>(1.0));
            (
                om4 * om * poly,
                c::<V>(-14.0) * qc * c::<V>(4.0).mul_add(qc, c::<V>(1.0)) * om4,
            )
        } else {
            // (1-q)^6 (1+6q+35/3 q^2), f' = -56/3 q (1+5q) (1-q)^5
            let poly = c::<V>(35.0 / 3.0)
                .mul_add(qc, c::<V>(6.0))
                .mul_add(qc, c::<V>(1.0));
            let om5 = om4 * om;
            (
                om5 * om * poly,
                c::<V>(-56.0 / 3.0) * qc * c::<V>(5.0).mul_add(qc, c::<V>(1.0)) * om5,
            )
        }
    }

    /// 7.5, 41, 200 (see the comment above).
    fn default_neighbours(dim: usize) -> f64 {
        match dim {
            1 => 7.5,
            2 => 41.0,
            _ => 200.0,
        }
    }
}

/// The kernel as a run-time choice (`Config::kernel`, `--kernel`); names
/// "cubic", "wendland-c2", "wendland-c4".
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub enum KernelKind {
    /// The M4 cubic spline ([`CubicSpline`], the default).
    #[default]
    CubicSpline,
    /// Wendland C2 ([`WendlandC2`]).
    WendlandC2,
    /// Wendland C4 ([`WendlandC4`]).
    WendlandC4,
}

impl KernelKind {
    /// Every kernel, in the order of their tags.
    pub const ALL: [KernelKind; 3] = [
        KernelKind::CubicSpline,
        KernelKind::WendlandC2,
        KernelKind::WendlandC4,
    ];

    /// The name `FromStr` reads and `Display` writes.
    pub fn name(self) -> &'static str {
        match self {
            KernelKind::CubicSpline => CubicSpline::NAME,
            KernelKind::WendlandC2 => WendlandC2::NAME,
            KernelKind::WendlandC4 => WendlandC4::NAME,
        }
    }

    /// A small stable number for binary files (0, 1, 2); see [`Self::from_tag`].
    pub fn tag(self) -> u32 {
        match self {
            KernelKind::CubicSpline => 0,
            KernelKind::WendlandC2 => 1,
            KernelKind::WendlandC4 => 2,
        }
    }

    /// The kernel of a [`Self::tag`], None for an unknown one.
    pub fn from_tag(tag: u32) -> Option<KernelKind> {
        Self::ALL.into_iter().find(|k| k.tag() == tag)
    }

    /// The kernel's normalisation in `dim` dimensions ([`Kernel::sigma`]).
    pub fn sigma(self, dim: usize) -> f64 {
        match self {
            KernelKind::CubicSpline => CubicSpline::sigma(dim),
            KernelKind::WendlandC2 => WendlandC2::sigma(dim),
            KernelKind::WendlandC4 => WendlandC4::sigma(dim),
        }
    }

    /// The kernel's default neighbour target ([`Kernel::default_neighbours`]).
    pub fn default_neighbours(self, dim: usize) -> f64 {
        match self {
            KernelKind::CubicSpline => CubicSpline::default_neighbours(dim),
            KernelKind::WendlandC2 => WendlandC2::default_neighbours(dim),
            KernelKind::WendlandC4 => WendlandC4::default_neighbours(dim),
        }
    }

    /// W(r, h) of this kernel in `dim` dimensions, scalar ([`Kernel::w`]).
    pub fn w(self, dim: usize, r: f64, h: f64) -> f64 {
        match self {
            KernelKind::CubicSpline => CubicSpline::w(dim, r, h),
            KernelKind::WendlandC2 => WendlandC2::w(dim, r, h),
            KernelKind::WendlandC4 => WendlandC4::w(dim, r, h),
        }
    }
}

impl fmt::Display for KernelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The error of parsing a kernel name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownKernel(pub String);

impl fmt::Display for UnknownKernel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "unknown kernel {:?}: expected cubic, wendland-c2 or wendland-c4",
            self.0
        )
    }
}

impl std::error::Error for UnknownKernel {}

impl FromStr for KernelKind {
    type Err = UnknownKernel;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        KernelKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownKernel(s.to_string()))
    }
}

/// The cubic spline's normalisation sigma in d dimensions: 4/3, 40/(7 pi),
/// 8/pi, so that the integral of W over space is 1.
pub fn sigma(dim: usize) -> f64 {
    match dim {
        1 => 4.0 / 3.0,
        2 => 40.0 / (7.0 * std::f64::consts::PI),
        _ => 8.0 / std::f64::consts::PI,
    }
}

/// Volume of the unit ball in d dimensions (2, pi, 4 pi / 3): the number of
/// particles inside the support at uniform number density n is
/// `unit_ball_volume(d) * h^d * n`.
pub fn unit_ball_volume(dim: usize) -> f64 {
    match dim {
        1 => 2.0,
        2 => std::f64::consts::PI,
        _ => 4.0 / 3.0 * std::f64::consts::PI,
    }
}

/// Shape function f(q) and its derivative f'(q) of the M4 spline, for any q >= 0
/// (the same in every dimension; [`CubicSpline::shape`] is this).
#[inline(always)]
pub fn shape<V: Num>(q: V) -> (V, V) {
    let zero = V::splat(Default::default());
    let one_minus = (c::<V>(1.0) - q).max(zero);
    let om2 = one_minus * one_minus;
    let outer = c::<V>(2.0) * om2 * one_minus;
    let outer_d = c::<V>(-6.0) * om2;
    let q2 = q * q;
    // 6q^3 - 6q^2 + 1 and 18q^2 - 12q
    let inner = (c::<V>(6.0) * q - c::<V>(6.0)).mul_add(q2, c::<V>(1.0));
    let inner_d = (c::<V>(18.0) * q - c::<V>(12.0)) * q;
    let is_inner = q.lt(c::<V>(0.5));
    (
        V::select(is_inner, inner, outer),
        V::select(is_inner, inner_d, outer_d),
    )
}

/// W(r, h) of the cubic spline in d dimensions, scalar, for tests and
/// interpolation (`K::w` for kernel K).
pub fn w(dim: usize, r: f64, h: f64) -> f64 {
    sigma(dim) / h.powi(dim as i32) * shape(r / h).0
}

/// dW/dr (r, h) of the cubic spline in d dimensions, scalar.
pub fn dw_dr(dim: usize, r: f64, h: f64) -> f64 {
    sigma(dim) / h.powi(dim as i32 + 1) * shape(r / h).1
}

/// dW/dh (r, h) = -sigma / h^(d+1) (d f(q) + q f'(q)) of the cubic spline, scalar.
pub fn dw_dh(dim: usize, r: f64, h: f64) -> f64 {
    let q = r / h;
    let (f, fd) = shape(q);
    -sigma(dim) / h.powi(dim as i32 + 1) * (dim as f64 * f + q * fd)
}

/// `h^d` for a generic value.
#[inline(always)]
pub fn pow_dim<V: Num, const D: usize>(h: V) -> V {
    match D {
        1 => h,
        2 => h * h,
        _ => h * h * h,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn continuous_at_half_and_zero_outside() {
        let (a, da) = shape(0.5f64 - 1e-12);
        let (b, db) = shape(0.5f64 + 1e-12);
        assert!((a - b).abs() < 1e-9 && (da - db).abs() < 1e-9);
        assert_eq!(shape(1.0f64), (0.0, 0.0));
        assert_eq!(shape(1.7f64), (0.0, 0.0));
        assert_eq!(shape(0.0f64).0, 1.0);
    }
}
