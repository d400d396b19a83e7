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
//!
//! That is [`Scheme::SEED`]. The other options ([`Scheme`]): the
//! signal-velocity viscosity with a per-particle strength (Balsara factor,
//! time-dependent alpha), the grad-h form of the pressure terms, and
//! conduction of u. Every combination keeps F_ab = -F_ba and the pair's
//! energy exchange balanced (tests/suite/schemes.rs).

use crate::engine::{Accum, Interaction};
use crate::kernel::{pow_dim, CubicSpline, Kernel};
use crate::real::{c, Num, Real};
use std::marker::PhantomData;

/// The options beyond the seed's scheme; [`Scheme::SEED`] is the seed's
/// equations exactly.
#[derive(Clone, Copy)]
pub struct Scheme<'a, T> {
    /// Monaghan (1997) signal-velocity viscosity, Pi = -s_ab/2 v_sig w /
    /// rho_ab with w = min(0, v_ab . r_ab / r), instead of Monaghan (1992).
    pub signal_velocity: bool,
    /// Per-particle viscosity strength s_a (alpha_a times the Balsara
    /// factor), used as the pair mean; None: the constant `alpha`.
    pub strength: Option<&'a [T]>,
    /// grad-h form: the pressure terms use each side's own kernel gradient
    /// (P_a / (Omega_a rho_a^2) grad W(h_a) + P_b / (Omega_b rho_b^2) grad W(h_b)),
    /// and the caller's `p_over_rho2` holds P / (Omega rho^2).
    pub grad_h: bool,
    /// Artificial conduction (Price 2008): alpha_u and the predicted
    /// energies u it diffuses, du_a/dt += sum_b m_b alpha_u v_u (u_a - u_b)
    /// / rho_ab dW_ab/dr with v_u = sqrt(|P_a - P_b| / rho_ab).
    pub conduction: Option<(T, &'a [T])>,
}

impl<T> Scheme<'_, T> {
    /// The seed's scheme: Monaghan (1992) viscosity with constant alpha and
    /// beta, mean kernel gradients, no conduction.
    pub const SEED: Self = Scheme {
        signal_velocity: false,
        strength: None,
        grad_h: false,
        conduction: None,
    };
}

/// The force interaction over the predicted velocities; `K` is the
/// smoothing kernel (the cubic spline unless told).
pub struct Force<'a, T, const D: usize, K = CubicSpline> {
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
    /// Viscosity alpha (alpha_max with a per-particle strength).
    pub alpha: T,
    /// Viscosity beta (Monaghan 1992 form).
    pub beta: T,
    /// 1/h and P/rho^2 per particle, computed once per pass by the caller
    /// ([`Force::with_derived`]); without them every load divides.
    pub derived: Option<(&'a [T], &'a [T])>,
    /// Viscosity form, switches, grad-h and conduction.
    pub scheme: Scheme<'a, T>,
    /// The kernel, a type.
    pub kernel: PhantomData<K>,
}

impl<'a, T: Real, const D: usize> Force<'a, T, D> {
    /// The force interaction over the particles' predicted velocities and
    /// derived fields, with viscosity alpha and beta (the seed's scheme).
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
            scheme: Scheme::SEED,
            kernel: PhantomData,
        }
    }
}

impl<'a, T: Real, const D: usize, K: Kernel> Force<'a, T, D, K> {
    /// The same interaction with kernel `K2`.
    pub fn with_kernel<K2: Kernel>(self) -> Force<'a, T, D, K2> {
        Force {
            vel: self.vel,
            mass: self.mass,
            h: self.h,
            rho: self.rho,
            pressure: self.pressure,
            sound_speed: self.sound_speed,
            alpha: self.alpha,
            beta: self.beta,
            derived: self.derived,
            scheme: self.scheme,
            kernel: PhantomData,
        }
    }

    /// The same interaction reading 1/h and P/rho^2 from `h_inv` and
    /// `p_over_rho2` (one value per particle, as [`derive`] fills them).
    pub fn with_derived(mut self, h_inv: &'a [T], p_over_rho2: &'a [T]) -> Self {
        self.derived = Some((h_inv, p_over_rho2));
        self
    }

    /// The same interaction with the scheme options `scheme`.
    pub fn with_scheme(mut self, scheme: Scheme<'a, T>) -> Self {
        self.scheme = scheme;
        self
    }
}

/// 1/h and P/rho^2 of every particle, for [`Force::with_derived`]: two
/// divisions per particle instead of two per pair and lane.
pub fn derive<T: Real>(h: &[T], rho: &[T], pressure: &[T], h_inv: &mut [T], p_over_rho2: &mut [T]) {
    for i in 0..h.len() {
        (h_inv[i], p_over_rho2[i]) = derived(h[i], rho[i], pressure[i]);
    }
}

/// 1/h and P/rho^2 of one particle (what [`derive`] gives each).
#[inline(always)]
pub fn derived<T: Real>(h: T, rho: T, pressure: T) -> (T, T) {
    (T::from_f64(1.0) / h, pressure / (rho * rho))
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
    /// Viscosity strength (zero when the scheme has none per particle).
    strength: V,
    /// u and P, for conduction (zero without it).
    u: V,
    pressure: V,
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

impl<T: Real, const D: usize, K: Kernel> Interaction<T, D> for Force<'_, T, D, K> {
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
            strength: match self.scheme.strength {
                Some(s) => get(s),
                None => c::<V>(0.0),
            },
            u: match self.scheme.conduction {
                Some((_, u)) => get(u),
                None => c::<V>(0.0),
            },
            pressure: match self.scheme.conduction {
                Some(_) => get(self.pressure),
                None => c::<V>(0.0),
            },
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
        let norm = c::<V>(K::sigma(D));
        let dwa = norm * pow_dim::<V, D>(a.h_inv) * a.h_inv * K::shape::<V, D>(r * a.h_inv).1;
        let dwb = norm * pow_dim::<V, D>(b.h_inv) * b.h_inv * K::shape::<V, D>(r * b.h_inv).1;
        let dw_over_r = c::<V>(0.5) * (dwa + dwb) * r_inv;
        let mut v_dot_dx = zero;
        let mut dv = [zero; D];
        for k in 0..D {
            dv[k] = a.vel[k] - b.vel[k];
            v_dot_dx = dv[k].mul_add(dx[k], v_dot_dx);
        }
        let rho_ab = c::<V>(0.5) * (a.rho + b.rho);
        // One division for the three terms that divide by rho_ab.
        let rho_ab_inv = c::<V>(1.0) / rho_ab;
        let approaching = v_dot_dx.lt(zero);
        let pi_ab = if self.scheme.signal_velocity {
            // Monaghan (1997): Pi = -s/2 v_sig w / rho, w = min(0, v.r/|r|).
            let w = (v_dot_dx * r_inv).min(zero);
            let v_sig = a.sound_speed + b.sound_speed - c::<V>(3.0) * w;
            let s = match self.scheme.strength {
                Some(_) => c::<V>(0.5) * (a.strength + b.strength),
                None => self.alpha_v::<V>(),
            };
            -(c::<V>(0.5) * s * v_sig * w) * rho_ab_inv
        } else {
            // Monaghan (1992): only for approaching pairs.
            let h_ab = c::<V>(0.5) * (a.h + b.h);
            let mu = h_ab * v_dot_dx / (r2 + c::<V>(0.01) * h_ab * h_ab);
            let c_ab = c::<V>(0.5) * (a.sound_speed + b.sound_speed);
            let pi = V::select(
                approaching,
                (self.beta_v::<V>() * mu - self.alpha_v::<V>() * c_ab) * mu * rho_ab_inv,
                zero,
            );
            match self.scheme.strength {
                // Both terms scale with the pair's strength over alpha.
                Some(_) => pi * (c::<V>(0.5) * (a.strength + b.strength)) * self.alpha_inv(),
                None => pi,
            }
        };
        // v_ab . grad W and the common pair factor.
        let v_dot_grad = v_dot_dx * dw_over_r;
        let mut out_a = ForceSums::<V, D>::zero();
        let mut out_b = ForceSums::<V, D>::zero();
        let half_pi = c::<V>(0.5) * pi_ab;
        if self.scheme.grad_h {
            // Each side's pressure term with its own h (the Omega factors
            // are in p_over_rho2); the viscosity with the mean gradient.
            let pa = a.p_over_rho2 * dwa * r_inv;
            let pb = b.p_over_rho2 * dwb * r_inv;
            let pair_f = pa + pb + pi_ab * dw_over_r;
            let sa = -(b.mass * pair_f);
            let sb = a.mass * pair_f;
            for k in 0..D {
                out_a.acc[k] = sa * dx[k];
                out_b.acc[k] = sb * dx[k];
            }
            let visc = half_pi * v_dot_grad;
            out_a.du_dt = b.mass * (pa * v_dot_dx + visc);
            out_b.du_dt = a.mass * (pb * v_dot_dx + visc);
        } else {
            let pair_p = a.p_over_rho2 + b.p_over_rho2 + pi_ab;
            let sa = -(b.mass * pair_p * dw_over_r);
            let sb = a.mass * pair_p * dw_over_r;
            for k in 0..D {
                out_a.acc[k] = sa * dx[k];
                out_b.acc[k] = sb * dx[k];
            }
            out_a.du_dt = b.mass * (a.p_over_rho2 + half_pi) * v_dot_grad;
            out_b.du_dt = a.mass * (b.p_over_rho2 + half_pi) * v_dot_grad;
        }
        if let Some((alpha_u, _)) = self.scheme.conduction {
            // Heat flows down the u gradient; b loses what a gains.
            let dp = a.pressure - b.pressure;
            let v_u = (dp.max(-dp) * rho_ab_inv).sqrt();
            let k = V::splat(alpha_u) * v_u * (a.u - b.u) * rho_ab_inv * (dw_over_r * r);
            out_a.du_dt = b.mass.mul_add(k, out_a.du_dt);
            out_b.du_dt = -(a.mass * k) + out_b.du_dt;
        }
        out_a.drho_dt = b.mass * v_dot_grad;
        out_b.drho_dt = a.mass * v_dot_grad;
        let w = v_dot_dx * r_inv;
        let v_sig = a.sound_speed + b.sound_speed - c::<V>(3.0) * w.min(zero);
        out_a.v_sig = v_sig;
        out_b.v_sig = v_sig;
        (out_a, out_b)
    }
}

impl<T: Real, const D: usize, K: Kernel> Force<'_, T, D, K> {
    #[inline(always)]
    fn alpha_v<V: Num<Scalar = T>>(&self) -> V {
        V::splat(self.alpha)
    }
    #[inline(always)]
    fn alpha_inv<V: Num<Scalar = T>>(&self) -> V {
        let zero = T::from_f64(0.0);
        V::splat(if self.alpha > zero {
            T::from_f64(1.0) / self.alpha
        } else {
            zero
        })
    }
    #[inline(always)]
    fn beta_v<V: Num<Scalar = T>>(&self) -> V {
        V::splat(self.beta)
    }
}
