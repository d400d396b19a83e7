//! The simulation box: periodic or open per axis, with minimum-image wrapping.

use crate::error::{Error, Result};
use crate::real::Real;

/// Box `[lo, hi)` per axis; an axis is either periodic (particles wrap, pairs
/// use the nearest image) or open (no walls: the gas may expand freely, and
/// `lo`/`hi` are not used).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain<T: Real, const D: usize> {
    /// Lower edge per axis.
    pub lo: [T; D],
    /// Upper edge per axis.
    pub hi: [T; D],
    /// Periodic axes.
    pub periodic: [bool; D],
}

impl<T: Real, const D: usize> Domain<T, D> {
    /// A box periodic on every axis.
    pub fn periodic(lo: [T; D], hi: [T; D]) -> Result<Self> {
        Self::new(lo, hi, [true; D])
    }

    /// Open on every axis (no box).
    pub fn open() -> Self {
        Domain {
            lo: [T::splat(Default::default()); D],
            hi: [T::splat(Default::default()); D],
            periodic: [false; D],
        }
    }

    /// A box with the given periodic axes; periodic axes need `lo < hi`.
    pub fn new(lo: [T; D], hi: [T; D], periodic: [bool; D]) -> Result<Self> {
        for k in 0..D {
            if periodic[k] && !(lo[k].is_finite() && hi[k].is_finite() && lo[k] < hi[k]) {
                return Err(Error::InvalidConfig {
                    name: "box",
                    value: format!("[{}, {}) on axis {k}", lo[k], hi[k]),
                    reason: "a periodic axis needs finite edges with lo < hi".into(),
                });
            }
        }
        Ok(Domain { lo, hi, periodic })
    }

    /// Box length on an axis (meaningful for periodic axes).
    pub fn length(&self, axis: usize) -> T {
        self.hi[axis] - self.lo[axis]
    }

    /// Maps a coordinate back into `[lo, hi)` on a periodic axis.
    #[inline]
    pub fn wrap(&self, axis: usize, x: T) -> T {
        if !self.periodic[axis] {
            return x;
        }
        wrap_into(x, self.length(axis), self.lo[axis], self.hi[axis])
    }

    /// `wrap` of every coordinate in `x` on `axis`, in one plain loop (which
    /// the compiler vectorises; the same operations, so the same values).
    pub fn wrap_slice(&self, axis: usize, x: &mut [T]) {
        if !self.periodic[axis] {
            return;
        }
        let (l, lo, hi) = (self.length(axis), self.lo[axis], self.hi[axis]);
        for x in x {
            *x = wrap_into(*x, l, lo, hi);
        }
    }

    /// Minimum-image separation `a - b` on an axis.
    #[inline]
    pub fn separation(&self, axis: usize, a: T, b: T) -> T {
        let d = a - b;
        if self.periodic[axis] {
            let l = self.length(axis);
            d - l * (d / l).round()
        } else {
            d
        }
    }
}

/// x mapped into [lo, hi) of a periodic axis of length l.
#[inline(always)]
fn wrap_into<T: Real>(x: T, l: T, lo: T, hi: T) -> T {
    let y = x - l * ((x - lo) / l).floor();
    // Rounding can land exactly on hi; fold it onto lo.
    let y = if y >= hi { y - l } else { y };
    if y < lo {
        lo
    } else {
        y
    }
}
