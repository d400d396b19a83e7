//! Density by kernel summation, rho_a = sum_b m_b W(r_ab, h_a) (self
//! included), and the smoothing-length iteration that keeps a fixed number
//! of neighbours inside the support (SEED-NOTES.md, "Density").

use crate::engine::{Accum, Interaction};
use crate::kernel::{pow_dim, CubicSpline, Kernel};
use crate::real::{c, Num, Real};
use std::marker::PhantomData;

/// The density interaction: gathers rho, d rho/dh and the neighbour count
/// (particles with r < h_a, itself included) with each particle's own h.
/// `K` is the smoothing kernel (the cubic spline unless told).
pub struct Density<'a, T, K = CubicSpline> {
    /// Support radius per particle.
    pub h: &'a [T],
    /// Mass per particle.
    pub mass: &'a [T],
    /// 1/h per particle when the caller computed it once for the pass
    /// ([`Density::with_h_inv`]); without it every load divides.
    pub h_inv: Option<&'a [T]>,
    /// The kernel, a type.
    pub kernel: PhantomData<K>,
}

impl<'a, T: Real> Density<'a, T> {
    /// The density interaction over the particles' h and mass, with the
    /// cubic spline.
    pub fn of<const D: usize>(p: &'a crate::particles::Particles<T, D>) -> Self {
        Density {
            h: &p.h,
            mass: &p.mass,
            h_inv: None,
            kernel: PhantomData,
        }
    }
}

impl<'a, T: Real, K: Kernel> Density<'a, T, K> {
    /// The same interaction reading 1/h from `h_inv` (one per particle).
    pub fn with_h_inv(mut self, h_inv: &'a [T]) -> Self {
        self.h_inv = Some(h_inv);
        self
    }

    /// The same interaction with kernel `K2`.
    pub fn with_kernel<K2: Kernel>(self) -> Density<'a, T, K2> {
        Density {
            h: self.h,
            mass: self.mass,
            h_inv: self.h_inv,
            kernel: PhantomData,
        }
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
fn one_side<V: Num, const D: usize, K: Kernel>(r: V, h_inv: V, mass: V) -> [V; 3] {
    side_terms::<V, D, K>(r, h_inv, mass).0
}

/// [`one_side`]'s slots and m dW/dr (r, h) (unused values vanish when
/// inlined, so the plain density pass pays nothing for the second).
#[inline(always)]
fn side_terms<V: Num, const D: usize, K: Kernel>(r: V, h_inv: V, mass: V) -> ([V; 3], V) {
    let q = r * h_inv;
    let (f, fd) = K::shape::<V, D>(q);
    let norm = c::<V>(K::sigma(D)) * pow_dim::<V, D>(h_inv);
    let w = norm * f;
    // dW/dh = -sigma / h^(d+1) (d f + q f')
    let dw_dh = -(norm * h_inv) * (c::<V>(D as f64) * f + q * fd);
    let inside = V::select(q.lt(c::<V>(1.0)), c::<V>(1.0), c::<V>(0.0));
    ([mass * w, mass * dw_dh, inside], mass * norm * h_inv * fd)
}

impl<T: Real, const D: usize, K: Kernel> Interaction<T, D> for Density<'_, T, K> {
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
            DensitySums(one_side::<V, D, K>(r, a.h_inv, b.mass)),
            DensitySums(one_side::<V, D, K>(r, b.h_inv, a.mass)),
        )
    }
}

/// Slots of the velocity curl: none in 1D, the z component in 2D, three in 3D.
pub const fn curl_len(dim: usize) -> usize {
    match dim {
        1 => 0,
        2 => 1,
        _ => 3,
    }
}

/// The density interaction that also sums the velocity field's divergence
/// and curl over the same pairs, for the viscosity switches:
///
///   rho_a div v_a  = -sum_b m_b v_ab . grad_a W(r_ab, h_a)
///   rho_a curl v_a = -sum_b m_b v_ab x grad_a W(r_ab, h_a)
///
/// (Monaghan 1992, with a's own h on its side), over the predicted
/// velocities. Slots: rho, d rho/dh, count, then -rho div v, then the curl
/// sums ([`curl_len`] of them); the caller divides by rho.
pub struct FlowDensity<'a, T, const D: usize, K = CubicSpline> {
    /// h and mass, as [`Density`].
    pub density: Density<'a, T, K>,
    /// Predicted velocity per axis.
    pub vel: &'a [Vec<T>; D],
}

/// What the flow-density pair needs of a particle.
#[derive(Clone, Copy)]
pub struct FlowParticle<V, const D: usize> {
    density: DensityParticle<V>,
    vel: [V; D],
}

/// Flow-density sums: rho, d rho/dh, count, -rho div v, rho curl v (up to 3).
#[derive(Clone, Copy)]
pub struct FlowSums<V, const D: usize>(pub [V; 7]);

impl<V: Num, const D: usize> Accum<V> for FlowSums<V, D> {
    const LEN: usize = 4 + curl_len(D);
    #[inline(always)]
    fn zero() -> Self {
        FlowSums([V::splat(Default::default()); 7])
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

impl<T: Real, const D: usize, K: Kernel> Interaction<T, D> for FlowDensity<'_, T, D, K> {
    type P<V: Num<Scalar = T>> = FlowParticle<V, D>;
    type Acc<V: Num<Scalar = T>> = FlowSums<V, D>;

    #[inline(always)]
    fn load<V: Num<Scalar = T>>(&self, get: impl Fn(&[T]) -> V) -> FlowParticle<V, D> {
        FlowParticle {
            density: <Density<'_, T, K> as Interaction<T, D>>::load(&self.density, &get),
            vel: std::array::from_fn(|k| get(&self.vel[k])),
        }
    }

    #[inline(always)]
    fn pair<V: Num<Scalar = T>>(
        &self,
        a: &FlowParticle<V, D>,
        b: &FlowParticle<V, D>,
        dx: [V; D],
        r2: V,
    ) -> (FlowSums<V, D>, FlowSums<V, D>) {
        let zero = c::<V>(0.0);
        // r as the plain density pass takes it (so rho and h are the same
        // bits with or without the flow sums).
        let r = r2.sqrt();
        let r_inv = V::select(r2.gt(zero), c::<V>(1.0) / r, zero);
        let (a_side, fa) = flow_side::<V, D, K>(r, r_inv, a.density.h_inv, b.density.mass);
        let (b_side, fb) = flow_side::<V, D, K>(r, r_inv, b.density.h_inv, a.density.mass);
        let mut out_a = FlowSums::<V, D>::zero();
        let mut out_b = FlowSums::<V, D>::zero();
        out_a.0[..3].copy_from_slice(&a_side);
        out_b.0[..3].copy_from_slice(&b_side);
        let dv: [V; D] = std::array::from_fn(|k| a.vel[k] - b.vel[k]);
        let mut v_dot_dx = zero;
        for k in 0..D {
            v_dot_dx = dv[k].mul_add(dx[k], v_dot_dx);
        }
        // v_ba . r_ba = v_ab . r_ab and v_ba x r_ba = v_ab x r_ab: both
        // sides get the same sign, each with its own gradient factor.
        out_a.0[3] = fa * v_dot_dx;
        out_b.0[3] = fb * v_dot_dx;
        let mut curl = [zero; 3];
        if D == 2 {
            curl[0] = dv[0] * dx[1] - dv[1] * dx[0];
        } else if D == 3 {
            curl[0] = dv[1] * dx[2] - dv[2] * dx[1];
            curl[1] = dv[2] * dx[0] - dv[0] * dx[2];
            curl[2] = dv[0] * dx[1] - dv[1] * dx[0];
        }
        for k in 0..curl_len(D) {
            out_a.0[4 + k] = -(fa * curl[k]);
            out_b.0[4 + k] = -(fb * curl[k]);
        }
        (out_a, out_b)
    }
}

/// The density slots of one side ([`one_side`]) and m dW/dr / r with that
/// side's h: grad W = dx (dW/dr) / r.
#[inline(always)]
fn flow_side<V: Num, const D: usize, K: Kernel>(r: V, r_inv: V, h_inv: V, mass: V) -> ([V; 3], V) {
    let (slots, m_dw_dr) = side_terms::<V, D, K>(r, h_inv, mass);
    (slots, m_dw_dr * r_inv)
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
    // h^dim as powi forms it (repeated squaring: h, h h, h (h h)), in
    // products instead of its call.
    let h_dim = match dim {
        1 => h,
        2 => h * h,
        3 => h * (h * h),
        _ => h.powi(dim as i32),
    };
    let target = mass * neighbours / (vd * h_dim);
    let f = rho - target;
    let df = drho_dh + dim as f64 * target / h;
    if f < 0.0 {
        *lo = lo.max(h);
    } else {
        *hi = hi.min(h);
    }
    let newton = if df > 0.0 { h - f / df } else { f64::NAN };
    // Converged by the Newton step itself, before the bracket is asked: a
    // step that rounds onto h (or just past the side of the bracket that h
    // itself set) would otherwise read as leaving it and double or halve a
    // converged h.
    if newton.is_finite() && (newton - h).abs() <= tolerance * h {
        return HStep::Converged;
    }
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

#[cfg(test)]
mod tests {
    /// The Newton step's h^dim in products is powi's own value, to the bit,
    /// over many h (so the h iteration is the one it was with powi).
    #[test]
    fn newton_step_takes_powi_bits() {
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..100_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let h = f64::from_bits(0x3F50_0000_0000_0000 | (x >> 12)) * 3.7;
            // The exponent as the step has it, unknown to the compiler (a
            // constant one with a constant h is folded to the correctly
            // rounded power, which is not what the step computed).
            let [two, three] = std::hint::black_box([2, 3]);
            assert_eq!((h * h).to_bits(), h.powi(two).to_bits(), "h {h}");
            assert_eq!((h * (h * h)).to_bits(), h.powi(three).to_bits(), "h {h}");
        }
    }
}
