//! Run parameters, with the defaults a user gets when they say nothing.

use crate::eos::Eos;
use crate::error::{Error, Result};
use crate::kernel::{CubicSpline, Kernel, KernelKind};

/// How density is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DensityMethod {
    /// rho_a = sum_b m_b W(r_ab, h_a), with h iterated to the neighbour target (default).
    Summation,
    /// Integrate d rho_a/dt = sum_b m_b v_ab . grad_a W_ab; h follows from
    /// rho as h = (N m / (V_d rho))^(1/d).
    Continuity,
}

/// The form of the artificial viscosity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViscosityForm {
    /// Monaghan (1992): Pi = (-alpha c mu + beta mu^2) / rho, mu = h v.r /
    /// (r^2 + 0.01 h^2), h the mean support radius (the seed's form).
    Monaghan1992,
    /// Monaghan (1997), signal-velocity form: Pi = -alpha/2 v_sig w / rho,
    /// w = min(0, v.r/|r|), v_sig = c_a + c_b - 3 w. Independent of the h
    /// convention, so alpha means what it means in SWIFT and PHANTOM.
    SignalVelocity,
}

/// What raises the time-dependent viscosity's alpha.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlphaSource {
    /// Morris and Monaghan (1997): d alpha/dt = S (alpha_max - alpha) with
    /// S = max(0, -div v), integrated; alpha grows while the shock crosses.
    Compression,
    /// Cullen and Dehnen (2010): alpha jumps at once to alpha_max h^2 A /
    /// (h^2 A + c^2), A = max(0, -d(div v)/dt), where the flow starts to
    /// converge, i.e. before the shock arrives.
    CompressionRate,
}

/// How particles share the time step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeStepping {
    /// One step for every particle, the smallest any particle needs: the
    /// seed's drift-kick-drift leapfrog with predicted v and u.
    Global,
    /// Each particle on its own power-of-two fraction of a block of time,
    /// kick-drift-kick, only the particles whose step ends computed (see
    /// `timebins`).
    Bins,
}

/// Everything that steers a run. Numbers are f64 whatever the precision of
/// the particles; they are converted where they are used.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// The dimension the defaults were made for (`Config::new`); a
    /// simulation of another dimension refuses the config, since the
    /// neighbour target depends on it.
    pub dim: usize,
    /// Equation of state.
    pub eos: Eos,
    /// Viscosity alpha (Monaghan 1992; default 1).
    pub alpha: f64,
    /// Viscosity beta (default 2 alpha).
    pub beta: f64,
    /// The viscosity's form (default the seed's Monaghan 1992).
    pub viscosity: ViscosityForm,
    /// Multiply the viscosity by the Balsara (1995) factor
    /// |div v| / (|div v| + |curl v| + 1e-4 c/h), which switches it off in
    /// shear flows (default false).
    pub balsara: bool,
    /// Time-dependent viscosity (Morris and Monaghan 1997): each particle's
    /// alpha relaxes to this alpha_min on a time h / (0.2 c) and grows
    /// towards `alpha` (then alpha_max) where the flow converges. None keeps
    /// alpha constant (default).
    pub alpha_min: Option<f64>,
    /// What raises alpha when `alpha_min` is set (default Morris and
    /// Monaghan's compression source).
    pub alpha_source: AlphaSource,
    /// The grad-h ("Omega") terms in the momentum and energy equations
    /// (Springel and Hernquist 2002; Price 2012), so that the equations
    /// follow from a Lagrangian with varying h (default false).
    pub grad_h: bool,
    /// Artificial conduction of u (Price 2008) with this alpha_u and the
    /// signal speed sqrt(|P_a - P_b| / rho_ab); 0 turns it off (default).
    pub conduction: f64,
    /// Courant factor: dt = cfl * min_a h_a / v_sig_a, h the support radius
    /// (default 0.1, about 0.2 in the convention h = support / 2; the 2D Sedov blast then
    /// conserves total energy to 1e-3).
    pub cfl: f64,
    /// Use this fixed time step instead of the Courant condition.
    pub fixed_dt: Option<f64>,
    /// One global step or individual power-of-two steps (default global).
    pub timestep: TimeStepping,
    /// With bins: no particle's step exceeds this factor times the shortest
    /// step among its neighbours, and a neighbour whose step is longer is
    /// woken up (Saitoh and Makino 2009). None turns the limiter off
    /// (default Some(4), as in SWIFT and GADGET-4).
    pub max_step_ratio: Option<f64>,
    /// Smoothing kernel (default the M4 cubic spline). Set it with
    /// [`Config::with_kernel`], which also sets the kernel's neighbour target.
    pub kernel: KernelKind,
    /// Neighbour target: particles inside the support at uniform density,
    /// V_d h^d n (2 h n, pi h^2 n, 4/3 pi h^3 n). Defaults follow the kernel
    /// ([`Kernel::default_neighbours`]): cubic spline 1D 5, 2D 18, 3D 58,
    /// i.e. h = 2.5, 2.39, 2.4 times the mean spacing; Wendland C2 6, 26,
    /// 100 and C4 7.5, 41, 200 (h = 2.9 and 3.6 spacings; Dehnen & Aly 2012).
    pub neighbours: f64,
    /// Relative tolerance of the h iteration, |dh|/h (default 1e-4, the default of
    /// SWIFT's `SPH:h_tolerance`; never below 100 machine epsilons).
    pub h_tolerance: f64,
    /// Newton iterations allowed per density pass before giving up (default 100).
    pub max_h_iterations: usize,
    /// Summation (default) or continuity density.
    pub density: DensityMethod,
    /// Use the SIMD pair loops (default true); false selects the scalar
    /// reference path (`engine::symmetric_scalar` / `gather_scalar`, one
    /// thread), to compare against.
    pub simd: bool,
    /// Worker threads; 0 uses rayon's global pool (default 0), 1 the
    /// caller's own thread (no hand-off to a worker), more a pool of their
    /// own; systems below 2048 particles always step on the caller's
    /// thread. Results are bitwise the same for any number. At most
    /// [`MAX_THREADS`].
    pub threads: usize,
}

/// The most worker threads a run may ask for. Far above any machine this
/// crate is run on (oversubscribing a few cores is allowed and bitwise
/// harmless); a count beyond it is a slip or a damaged file, and starting
/// that many threads would take minutes and gigabytes of stacks.
pub const MAX_THREADS: usize = 1024;

impl Config {
    /// The defaults for dimension `dim` and an ideal gas with `gamma`: the
    /// recommended scheme ([`Config::use_recommended_scheme`]).
    pub fn new(dim: usize, gamma: f64) -> Self {
        let mut c = Config::seed(dim, gamma);
        c.use_recommended_scheme();
        c
    }

    /// The seed's scheme (SEED-NOTES.md): Monaghan (1992) viscosity with
    /// alpha 1, beta 2, no switch, mean kernel gradients, no conduction;
    /// the rest as [`Config::new`].
    pub fn seed(dim: usize, gamma: f64) -> Self {
        Config {
            dim,
            eos: Eos::IdealGas { gamma },
            alpha: 1.0,
            beta: 2.0,
            viscosity: ViscosityForm::Monaghan1992,
            balsara: false,
            alpha_min: None,
            alpha_source: AlphaSource::Compression,
            grad_h: false,
            conduction: 0.0,
            cfl: 0.1,
            fixed_dt: None,
            timestep: TimeStepping::Global,
            max_step_ratio: Some(4.0),
            kernel: KernelKind::CubicSpline,
            neighbours: default_neighbours(dim),
            h_tolerance: 1e-4,
            max_h_iterations: 100,
            density: DensityMethod::Summation,
            simd: true,
            threads: 0,
        }
    }

    /// The seed's viscosity and equations (see [`Config::seed`]), the rest
    /// unchanged.
    pub fn use_seed_scheme(&mut self) {
        self.viscosity = ViscosityForm::Monaghan1992;
        self.alpha = 1.0;
        self.beta = 2.0;
        self.balsara = false;
        self.alpha_min = None;
        self.alpha_source = AlphaSource::Compression;
        self.grad_h = false;
        self.conduction = 0.0;
    }

    /// The scheme chosen from the measurements in ACCURACY.md: Monaghan
    /// (1997) signal-velocity viscosity with constant alpha 0.7 and the
    /// Balsara factor, the grad-h terms, conduction alpha_u 0.1. Against
    /// the seed's scheme it keeps the Sod L1 error of SWIFT's minimal SPH
    /// (order 0.72 instead of 0.52), lets Kelvin-Helmholtz rolls form, and
    /// halves the Gresho vortex error; the time-dependent alpha, stronger
    /// conduction and the Wendland kernels stay options (each wins one test
    /// and loses another, see ACCURACY.md).
    pub fn use_recommended_scheme(&mut self) {
        self.viscosity = ViscosityForm::SignalVelocity;
        self.alpha = 0.7;
        self.beta = 1.4;
        self.balsara = true;
        self.alpha_min = None;
        self.alpha_source = AlphaSource::Compression;
        self.grad_h = true;
        self.conduction = 0.1;
    }

    /// Whether the density pass also sums div v and curl v (a viscosity
    /// switch is on).
    pub fn needs_flow(&self) -> bool {
        self.balsara || self.alpha_min.is_some()
    }

    /// These settings with kernel `kind` and that kernel's default neighbour
    /// target for `self.dim` (set `neighbours` afterwards to override it).
    pub fn with_kernel(mut self, kind: KernelKind) -> Self {
        self.kernel = kind;
        self.neighbours = kind.default_neighbours(self.dim);
        self
    }

    /// Checks every number, naming the one that cannot work.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &'static str, v: f64, reason: &str| {
            Err(Error::InvalidConfig {
                name,
                value: v.to_string(),
                reason: reason.into(),
            })
        };
        match self.eos {
            Eos::IdealGas { gamma } if !(gamma.is_finite() && gamma > 1.0) => {
                return bad("gamma", gamma, "must be finite and > 1")
            }
            Eos::Isothermal { sound_speed } if !(sound_speed.is_finite() && sound_speed > 0.0) => {
                return bad("sound_speed", sound_speed, "must be finite and positive")
            }
            _ => {}
        }
        if !(self.alpha.is_finite() && self.alpha >= 0.0) {
            return bad("alpha", self.alpha, "must be finite and >= 0");
        }
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return bad("beta", self.beta, "must be finite and >= 0");
        }
        if let Some(a) = self.alpha_min {
            if !(a.is_finite() && a >= 0.0 && a <= self.alpha) {
                return bad(
                    "alpha_min",
                    a,
                    "must be finite, >= 0 and <= alpha (alpha_max)",
                );
            }
        }
        if !(self.conduction.is_finite() && self.conduction >= 0.0) {
            return bad("conduction", self.conduction, "must be finite and >= 0");
        }
        if self.density == DensityMethod::Continuity && (self.needs_flow() || self.grad_h) {
            return Err(Error::InvalidConfig {
                name: "density",
                value: "continuity".into(),
                reason: "the viscosity switches and grad-h need the summation density \
                         (its pass gives div v, curl v and d rho/dh)"
                    .into(),
            });
        }
        if !(self.cfl.is_finite() && self.cfl > 0.0 && self.cfl <= 1.0) {
            return bad("cfl", self.cfl, "must be in (0, 1]");
        }
        if let Some(dt) = self.fixed_dt {
            if !(dt.is_finite() && dt > 0.0) {
                return bad("dt", dt, "must be finite and positive");
            }
        }
        if self.timestep == TimeStepping::Bins {
            if let Some(dt) = self.fixed_dt {
                return bad(
                    "dt",
                    dt,
                    "a fixed step and time bins exclude each other (use the global step)",
                );
            }
            if self.density == DensityMethod::Continuity {
                return Err(Error::InvalidConfig {
                    name: "density",
                    value: "continuity".into(),
                    reason: "time bins need the summation density (an inactive particle's \
                             integrated rho has no defined value between its steps)"
                        .into(),
                });
            }
        }
        if let Some(r) = self.max_step_ratio {
            if !(r.is_finite() && r >= 2.0) {
                return bad("max_step_ratio", r, "must be finite and >= 2 (or off)");
            }
        }
        if !(self.neighbours.is_finite() && self.neighbours > 1.0) {
            return bad("neighbours", self.neighbours, "must be finite and > 1");
        }
        if !(self.h_tolerance.is_finite() && self.h_tolerance > 0.0 && self.h_tolerance < 0.1) {
            return bad("h_tolerance", self.h_tolerance, "must be in (0, 0.1)");
        }
        if self.max_h_iterations == 0 {
            return bad("max_h_iterations", 0.0, "must be at least 1");
        }
        if self.threads > MAX_THREADS {
            return Err(Error::InvalidConfig {
                name: "threads",
                value: self.threads.to_string(),
                reason: format!("must be at most {MAX_THREADS} (0 takes rayon's global pool)"),
            });
        }
        Ok(())
    }
}

/// Default neighbour target per dimension of the cubic spline (the default
/// kernel; see [`Config::neighbours`], [`KernelKind::default_neighbours`]).
pub fn default_neighbours(dim: usize) -> f64 {
    CubicSpline::default_neighbours(dim)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Up to `MAX_THREADS` is a valid request; one more names `threads`.
    #[test]
    fn thread_count_is_bounded() {
        let mut c = Config::new(2, 5.0 / 3.0);
        for n in [0, 1, 2, 64, MAX_THREADS] {
            c.threads = n;
            assert!(c.validate().is_ok(), "{n} threads");
        }
        for n in [MAX_THREADS + 1, 1 << 20, usize::MAX] {
            c.threads = n;
            match c.validate() {
                Err(Error::InvalidConfig { name, value, .. }) => {
                    assert_eq!(name, "threads");
                    assert_eq!(value, n.to_string());
                }
                r => panic!("{n} threads: {r:?}"),
            }
        }
    }
}
