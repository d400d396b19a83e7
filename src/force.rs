//! The symmetric momentum and energy equations with Monaghan (1992)
//! artificial viscosity (SEED-NOTES.md, "Divergence, momentum, energy" and
//! "Artificial viscosity"):
//!
//!   dv_a/dt = - sum_b m_b (P_a/rho_a^2 + P_b/rho_b^2 + Pi_ab) grad_a W_ab
//!   du_a/dt =   P_a/rho_a^2 sum_b m_b v_ab . grad_a W_ab
//!             + 1/2 sum_b m_b Pi_ab v_ab . grad_a W_ab
//!
//! with grad_a W_ab the mean of the gradients with h_a and h_b, so the pair
//! force is antisymmetric (F_ab = -F_ba) and momentum is conserved to
//! round-off. Also collects d rho/dt (continuity equation) and the signal
//! velocity v_sig = c_a + c_b - 3 min(0, v_ab . r_ab / r) (Monaghan 1997)
//! for the time step.

use crate::engine::{Accum, Interaction};
use crate::kernel::{pow_dim, shape, sigma};
use crate::real::{c, Num, Real};

/// The force interaction over the predicted velocities.
pub struct Force<'a, T, const D: usize> {
    /// Predicted velocity v_pred per axis.
    pub vel: &'a [Vec<T>; D],
    /// Mass.
    pub mass: &'a [T],
    /// Support radius h.
    pub h: &'a [T],
    /// Density.
    pub rho: &'a [T],
    /// Pressure.
    pub pressure: &'a [T],
    /// Sound speed.
    pub sound_speed: &'a [T],
    /// Viscosity alpha.
    pub alpha: T,
    /// Viscosity beta.
    pub beta: T,
    /// 1/h and P/rho^2 per particle, computed once per pass by the caller
    /// ([`Force::with_derived`]); without them every load divides.
    pub derived: Option<(&'a [T], &'a [T])>,
}

impl<'a, T: Real, const D: usize> Force<'a, T, D> {
    /// The force interaction over the particles' predicted velocities and
    /// derived fields, with viscosity alpha and beta.
    pub fn of(p: &'a crate::particles::Particles<T, D>, alpha: T, beta: T) -> Self {
        Force {
            vel: &p.vel_pred,
            mass: &p.mass,
            h: &p.h,
            rho: &p.rho,
            pressure: &p.pressure,
            sound_speed: &p.sound_speed,
            alpha,
            beta,
            derived: None,
        }
    }

    /// The same interaction reading 1/h and P/rho^2 from `h_inv` and
    /// `p_over_rho2` (one value per particle, as [`derive`] fills them).
    pub fn with_derived(mut self, h_inv: &'a [T], p_over_rho2: &'a [T]) -> Self {
        self.derived = Some((h_inv, p_over_rho2));
        self
    }
}

/// 1/h and P/rho^2 of every particle, for [`Force::with_derived`]: two
/// divisions per particle instead of two per pair and lane.
pub fn derive<T: Real>(h: &[T], rho: &[T], pressure: &[T], h_inv: &mut [T], p_over_rho2: &mut [T]) {
    let one = T::from_f64(1.0);
    for i in 0..h.len() {
        h_inv[i] = one / h[i];
        p_over_rho2[i] = pressure[i] / (rho[i] * rho[i]);
    }
}

/// What the force pair needs of a particle.
#[derive(Clone, Copy)]
pub struct ForceParticle<V, const D: usize> {
    vel: [V; D],
    mass: V,
    h: V,
    h_inv: V,
    rho: V,
    p_over_rho2: V,
    sound_speed: V,
}

/// Force sums of one particle: acceleration (D slots), du/dt, d rho/dt, v_sig (max).
#[derive(Clone, Copy)]
pub struct ForceSums<V, const D: usize> {
    /// Acceleration.
    pub acc: [V; D],
    /// du/dt.
    pub du_dt: V,
    /// d rho/dt.
    pub drho_dt: V,
    /// Largest signal velocity.
    pub v_sig: V,
}

impl<V: Num, const D: usize> Accum<V> for ForceSums<V, D> {
    const LEN: usize = D + 3;
    #[inline(always)]
    fn zero() -> Self {
        let z = V::splat(Default::default());
        ForceSums {
            acc: [z; D],
            du_dt: z,
            drho_dt: z,
            v_sig: z,
        }
    }
    #[inline(always)]
    fn get(&self, k: usize) -> V {
        if k < D {
            self.acc[k]
        } else if k == D {
            self.du_dt
        } else if k == D + 1 {
            self.drho_dt
        } else {
            self.v_sig
        }
    }
    #[inline(always)]
    fn set(&mut self, k: usize, v: V) {
        if k < D {
            self.acc[k] = v
        } else if k == D {
            self.du_dt = v
        } else if k == D + 1 {
            self.drho_dt = v
        } else {
            self.v_sig = v
        }
    }
    #[inline(always)]
    fn is_max(k: usize) -> bool {
        k == D + 2
    }
}

impl<T: Real, const D: usize> Interaction<T, D> for Force<'_, T, D> {
    type P<V: Num<Scalar = T>> = ForceParticle<V, D>;
    type Acc<V: Num<Scalar = T>> = ForceSums<V, D>;

    #[inline(always)]
    fn load<V: Num<Scalar = T>>(&self, get: impl Fn(&[T]) -> V) -> ForceParticle<V, D> {
        let h = get(self.h);
        let rho = get(self.rho);
        let (h_inv, p_over_rho2) = match self.derived {
            Some((h_inv, p)) => (get(h_inv), get(p)),
            None => (c::<V>(1.0) / h, get(self.pressure) / (rho * rho)),
        };
        ForceParticle {
            vel: std::array::from_fn(|k| get(&self.vel[k])),
            mass: get(self.mass),
            h,
            h_inv,
            rho,
            p_over_rho2,
            sound_speed: get(self.sound_speed),
        }
    }

    #[inline(always)]
    fn pair<V: Num<Scalar = T>>(
        &self,
        a: &ForceParticle<V, D>,
        b: &ForceParticle<V, D>,
        dx: [V; D],
        r2: V,
    ) -> (ForceSums<V, D>, ForceSums<V, D>) {
        let zero = c::<V>(0.0);
        let r_inv = V::select(r2.gt(zero), r2.rsqrt(), zero);
        let r = r2 * r_inv;
        // dW/dr with each h, then the mean: grad_a W_ab = dx / r * dW.
        let norm = c::<V>(sigma(D));
        let dwa = norm * pow_dim::<V, D>(a.h_inv) * a.h_inv * shape(r * a.h_inv).1;
        let dwb = norm * pow_dim::<V, D>(b.h_inv) * b.h_inv * shape(r * b.h_inv).1;
        let dw_over_r = c::<V>(0.5) * (dwa + dwb) * r_inv;
        let mut v_dot_dx = zero;
        let mut dv = [zero; D];
        for k in 0..D {
            dv[k] = a.vel[k] - b.vel[k];
            v_dot_dx = dv[k].mul_add(dx[k], v_dot_dx);
        }
        // Monaghan viscosity: only for approaching pairs.
        let h_ab = c::<V>(0.5) * (a.h + b.h);
        let mu = h_ab * v_dot_dx / (r2 + c::<V>(0.01) * h_ab * h_ab);
        let c_ab = c::<V>(0.5) * (a.sound_speed + b.sound_speed);
        let rho_ab = c::<V>(0.5) * (a.rho + b.rho);
        let approaching = v_dot_dx.lt(zero);
        let pi_ab = V::select(
            approaching,
            (self.beta_v::<V>() * mu - self.alpha_v::<V>() * c_ab) * mu / rho_ab,
            zero,
        );
        // v_ab . grad W and the common pair factor.
        let v_dot_grad = v_dot_dx * dw_over_r;
        let pair_p = a.p_over_rho2 + b.p_over_rho2 + pi_ab;
        let mut out_a = ForceSums::<V, D>::zero();
        let mut out_b = ForceSums::<V, D>::zero();
        let sa = -(b.mass * pair_p * dw_over_r);
        let sb = a.mass * pair_p * dw_over_r;
        for k in 0..D {
            out_a.acc[k] = sa * dx[k];
            out_b.acc[k] = sb * dx[k];
        }
        let half_pi = c::<V>(0.5) * pi_ab;
        out_a.du_dt = b.mass * (a.p_over_rho2 + half_pi) * v_dot_grad;
        out_b.du_dt = a.mass * (b.p_over_rho2 + half_pi) * v_dot_grad;
        out_a.drho_dt = b.mass * v_dot_grad;
        out_b.drho_dt = a.mass * v_dot_grad;
        let w = v_dot_dx * r_inv;
        let v_sig = a.sound_speed + b.sound_speed - c::<V>(3.0) * w.min(zero);
        out_a.v_sig = v_sig;
        out_b.v_sig = v_sig;
        (out_a, out_b)
    }
}

impl<T: Real, const D: usize> Force<'_, T, D> {
    #[inline(always)]
    fn alpha_v<V: Num<Scalar = T>>(&self) -> V {
        V::splat(self.alpha)
    }
    #[inline(always)]
    fn beta_v<V: Num<Scalar = T>>(&self) -> V {
        V::splat(self.beta)
    }
}
