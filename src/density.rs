//! Density by kernel summation, rho_a = sum_b m_b W(r_ab, h_a) (self
//! included), and the smoothing-length iteration that keeps a fixed number
//! of neighbours inside the support (SEED-NOTES.md, "Density").

use crate::engine::{Accum, Interaction};
use crate::kernel::{pow_dim, shape, sigma};
use crate::real::{c, Num, Real};

/// The density interaction: gathers rho, d rho/dh and the neighbour count
/// (particles with r < h_a, itself included) with each particle's own h.
pub struct Density<'a, T> {
    /// Support radius per particle.
    pub h: &'a [T],
    /// Mass per particle.
    pub mass: &'a [T],
    /// 1/h per particle when the caller computed it once for the pass
    /// ([`Density::with_h_inv`]); without it every load divides.
    pub h_inv: Option<&'a [T]>,
}

impl<'a, T: Real> Density<'a, T> {
    /// The density interaction over the particles' h and mass.
    pub fn of<const D: usize>(p: &'a crate::particles::Particles<T, D>) -> Self {
        Density {
            h: &p.h,
            mass: &p.mass,
            h_inv: None,
        }
    }

    /// The same interaction reading 1/h from `h_inv` (one per particle).
    pub fn with_h_inv(mut self, h_inv: &'a [T]) -> Self {
        self.h_inv = Some(h_inv);
        self
    }
}

/// What the density pair needs of a particle.
#[derive(Clone, Copy)]
pub struct DensityParticle<V> {
    h_inv: V,
    mass: V,
}

/// Density sums of one particle: rho, d rho / dh, neighbour count.
#[derive(Clone, Copy)]
pub struct DensitySums<V>(pub [V; 3]);

impl<V: Num> Accum<V> for DensitySums<V> {
    const LEN: usize = 3;
    #[inline(always)]
    fn zero() -> Self {
        DensitySums([V::splat(Default::default()); 3])
    }
    #[inline(always)]
    fn get(&self, k: usize) -> V {
        self.0[k]
    }
    #[inline(always)]
    fn set(&mut self, k: usize, v: V) {
        self.0[k] = v;
    }
}

/// m W(r, h) and m dW/dh (r, h) and [r < h] for one side of a pair.
#[inline(always)]
fn one_side<V: Num, const D: usize>(r: V, h_inv: V, mass: V) -> [V; 3] {
    let q = r * h_inv;
    let (f, fd) = shape(q);
    let norm = c::<V>(sigma(D)) * pow_dim::<V, D>(h_inv);
    let w = norm * f;
    // dW/dh = -sigma / h^(d+1) (d f + q f')
    let dw_dh = -(norm * h_inv) * (c::<V>(D as f64) * f + q * fd);
    let inside = V::select(q.lt(c::<V>(1.0)), c::<V>(1.0), c::<V>(0.0));
    [mass * w, mass * dw_dh, inside]
}

impl<T: Real, const D: usize> Interaction<T, D> for Density<'_, T> {
    type P<V: Num<Scalar = T>> = DensityParticle<V>;
    type Acc<V: Num<Scalar = T>> = DensitySums<V>;

    #[inline(always)]
    fn load<V: Num<Scalar = T>>(&self, get: impl Fn(&[T]) -> V) -> DensityParticle<V> {
        DensityParticle {
            h_inv: match self.h_inv {
                Some(h_inv) => get(h_inv),
                None => c::<V>(1.0) / get(self.h),
            },
            mass: get(self.mass),
        }
    }

    #[inline(always)]
    fn pair<V: Num<Scalar = T>>(
        &self,
        a: &DensityParticle<V>,
        b: &DensityParticle<V>,
        _dx: [V; D],
        r2: V,
    ) -> (DensitySums<V>, DensitySums<V>) {
        let r = r2.sqrt();
        (
            DensitySums(one_side::<V, D>(r, a.h_inv, b.mass)),
            DensitySums(one_side::<V, D>(r, b.h_inv, a.mass)),
        )
    }
}

/// Outcome of one Newton step of the smoothing-length equation for one particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HStep<T> {
    /// |dh| / h below the tolerance: keep h (rho is consistent with it).
    Converged,
    /// Try this h next.
    Next(T),
}

/// One safeguarded Newton step for h: solve
/// f(h) = rho(h) - m N / (V_d h^d) = 0, i.e. N particles inside the support
/// at the local density. `lo`/`hi` bracket the root and are narrowed here;
/// a Newton step that leaves the bracket is replaced by bisection (or by
/// doubling/halving while one side is still open, marked by 0 / infinity).
#[allow(clippy::too_many_arguments)]
pub fn newton_h(
    dim: usize,
    h: f64,
    rho: f64,
    drho_dh: f64,
    mass: f64,
    neighbours: f64,
    tolerance: f64,
    lo: &mut f64,
    hi: &mut f64,
) -> HStep<f64> {
    let vd = crate::kernel::unit_ball_volume(dim);
    let target = mass * neighbours / (vd * h.powi(dim as i32));
    let f = rho - target;
    let df = drho_dh + dim as f64 * target / h;
    if f < 0.0 {
        *lo = lo.max(h);
    } else {
        *hi = hi.min(h);
    }
    let newton = if df > 0.0 { h - f / df } else { f64::NAN };
    let mut next = newton;
    if !(next > *lo && next < *hi && next.is_finite()) {
        next = if hi.is_finite() && *lo > 0.0 {
            0.5 * (*lo + *hi)
        } else if f < 0.0 {
            2.0 * h
        } else {
            0.5 * h
        };
    }
    // Never jump by more than a factor 2 in one step.
    next = next.clamp(0.5 * h, 2.0 * h);
    if (next - h).abs() <= tolerance * h {
        HStep::Converged
    } else {
        HStep::Next(next)
    }
}
