//! The named test problems, with the defaults every front end (the command
//! line, C, Python) gives them: `sod`, `sedov`, `kh`, `gresho`, `noh`,
//! `uniform`. The set-ups themselves are in [`crate::ic`].

use std::fmt;
use std::str::FromStr;

use crate::config::TimeStepping;
use crate::error::{Error, Result};
use crate::ic::{self, Lattice, Setup, State};
use crate::real::Real;

/// A named problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Problem {
    /// Sod's shock tube (1D, or a tube along x in 2D/3D).
    Sod,
    /// The Sedov-Taylor blast in a periodic box.
    Sedov,
    /// Kelvin-Helmholtz shear layers (2D; McNally et al. 2012).
    Kh,
    /// The Gresho-Chan vortex (2D).
    Gresho,
    /// Noh's implosion.
    Noh,
    /// A uniform periodic box at rest (with jitter: the benchmark box).
    Uniform,
}

impl Problem {
    /// Every problem, in the order of [`Problem::name`].
    pub const ALL: [Problem; 6] = [
        Problem::Sod,
        Problem::Sedov,
        Problem::Kh,
        Problem::Gresho,
        Problem::Noh,
        Problem::Uniform,
    ];

    /// The name `FromStr` reads.
    pub fn name(self) -> &'static str {
        match self {
            Problem::Sod => "sod",
            Problem::Sedov => "sedov",
            Problem::Kh => "kh",
            Problem::Gresho => "gresho",
            Problem::Noh => "noh",
            Problem::Uniform => "uniform",
        }
    }

    /// One line on what the problem is (the command line's help).
    pub fn about(self) -> &'static str {
        match self {
            Problem::Sod => "Shock tube along x (Sod's states unless --left/--right), 1D or 2D",
            Problem::Sedov => "Sedov-Taylor point explosion, 2D or 3D",
            Problem::Kh => "Kelvin-Helmholtz instability, 2D",
            Problem::Gresho => "Gresho-Chan vortex, 2D",
            Problem::Noh => "Noh implosion, 1D/2D/3D",
            Problem::Uniform => "Periodic box at rest at uniform density (the benchmark problem)",
        }
    }

    /// Particles per axis when none are asked for.
    pub fn default_n(self, dim: usize) -> usize {
        match (self, dim) {
            (Problem::Sod, 1) => 800,
            (Problem::Sod, _) => 200,
            (Problem::Uniform, 1) => 4096,
            (Problem::Uniform, 2) => 256,
            (Problem::Uniform, _) => 32,
            (Problem::Noh, 1) => 1000,
            (_, 3) => 32,
            (_, 1) => 1000,
            _ => 128,
        }
    }

    /// The time stepping a front end uses when none is asked for: bins for
    /// the blasts, whose steps span decades (README job, Sedov 128^2: 243
    /// against 1295 full-box updates); elsewhere the library's global step
    /// (bins cost 9-18% more on the uniform box and KH, where every
    /// particle needs about the same step: docs/benchmarks-history.md).
    pub fn default_timestep(self) -> Option<TimeStepping> {
        matches!(self, Problem::Sedov | Problem::Noh).then_some(TimeStepping::Bins)
    }

    /// Whether the problem exists only in 2D.
    pub fn only_2d(self) -> bool {
        matches!(self, Problem::Kh | Problem::Gresho)
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Problem {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        Problem::ALL
            .into_iter()
            .find(|p| p.name() == s.trim())
            .ok_or_else(|| Error::InvalidConfig {
                name: "problem",
                value: s.to_string(),
                reason: "expected sod, sedov, kh, gresho, noh or uniform".into(),
            })
    }
}

/// Sod's left state (Sod 1978).
pub const SOD_LEFT: State = State {
    rho: 1.0,
    v: 0.0,
    p: 1.0,
};

/// Sod's right state (Sod 1978).
pub const SOD_RIGHT: State = State {
    rho: 0.125,
    v: 0.0,
    p: 0.1,
};

/// The knobs of a named problem; `Default` gives the command line's.
#[derive(Debug, Clone, PartialEq)]
pub struct ProblemOptions {
    /// Particles per axis (None: [`Problem::default_n`]).
    pub n: Option<usize>,
    /// Lattice of sedov, kh, gresho and noh (None: the problem's own).
    pub lattice: Option<Lattice>,
    /// Adiabatic index (None: the problem's, 1.4 for Sod, 5/3 otherwise).
    pub gamma: Option<f64>,
    /// Sedov explosion energy.
    pub energy: f64,
    /// Seed of the jitter and of the glass.
    pub seed: u64,
    /// Lattice jitter of the uniform box, as a fraction of the spacing.
    pub jitter: f64,
    /// Sod's left and right states.
    pub left: State,
    /// See `left`.
    pub right: State,
}

impl Default for ProblemOptions {
    fn default() -> Self {
        ProblemOptions {
            n: None,
            lattice: None,
            gamma: None,
            energy: 1.0,
            seed: 1,
            jitter: 0.05,
            left: SOD_LEFT,
            right: SOD_RIGHT,
        }
    }
}

/// The set-up of `problem` in D dimensions.
pub fn setup<T: Real, const D: usize>(problem: Problem, o: &ProblemOptions) -> Result<Setup<T, D>> {
    if problem.only_2d() && D != 2 {
        return Err(Error::InvalidConfig {
            name: "dimension",
            value: D.to_string(),
            reason: format!("the {problem} problem is two-dimensional"),
        });
    }
    if o.lattice.is_some() && matches!(problem, Problem::Sod | Problem::Uniform) {
        return Err(Error::InvalidConfig {
            name: "lattice",
            value: format!("{:?}", o.lattice),
            reason: "a lattice applies to sedov, gresho, kh and noh".into(),
        });
    }
    let n = o.n.unwrap_or(problem.default_n(D));
    let lattice = |default: Lattice| o.lattice.unwrap_or(default);
    let mut s: Setup<T, D> = match problem {
        Problem::Sod => ic::shock_tube(n, o.left, o.right, o.gamma.unwrap_or(1.4))?,
        Problem::Sedov => ic::sedov_with(
            n,
            o.energy,
            1.0,
            o.gamma.unwrap_or(5.0 / 3.0),
            lattice(Lattice::Square),
            o.seed,
        )?,
        Problem::Kh => as_d(ic::kelvin_helmholtz_with::<T>(
            n,
            lattice(Lattice::Square),
            o.seed,
        )?),
        Problem::Gresho => as_d(ic::gresho_with::<T>(
            n,
            lattice(Lattice::Hexagonal),
            o.seed,
        )?),
        Problem::Noh => ic::noh_with(n, lattice(Lattice::Square), o.seed)?,
        Problem::Uniform => ic::uniform(n, 1.0, 1.0, o.jitter, o.seed)?,
    };
    if let (Some(g), false) = (o.gamma, matches!(problem, Problem::Sod | Problem::Sedov)) {
        s.gamma = g;
    }
    Ok(s)
}

/// A 2D set-up seen as dimension D (only called when D == 2).
fn as_d<T: Real, const D: usize>(s: Setup<T, 2>) -> Setup<T, D> {
    assert_eq!(D, 2, "only called for 2D problems in 2D");
    let any: Box<dyn std::any::Any> = Box::new(s);
    *any.downcast::<Setup<T, D>>().expect("D == 2")
}
