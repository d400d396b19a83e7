//! `simd-sph run`: set up a problem, advance it, write snapshots and
//! diagnostics, and print a one-screen summary.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use clap::builder::TypedValueParser;
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use simd_sph::ic::{self, Setup, State};
use simd_sph::{
    AlphaSource, Config, DensityMethod, Domain, KernelKind, Real, Simulation, TimeStepping,
    ViscosityForm,
};
use simd_sph_formats::checkpoint;
use simd_sph_formats::convert;
use simd_sph_formats::csv::{self, DiagnosticsRow, DiagnosticsWriter, MetaLine, StepCounts};
use simd_sph_formats::render::{self, MapField};
use simd_sph_formats::snapfile::{self, SnapFormat};
use simd_sph_formats::snapshot::{Snapshot, Units};

use crate::accuracy::{self, Accuracy};
use crate::options::{self, HConvArg, MapFieldArg, SnapFormatArg};
use crate::ranks::Ranks;
use crate::reference::{self, Reference, Tube};

/// The built-in problems are the library's (`simd_sph::problem::Problem`):
/// the command line reads their names and shows their one-line help.
pub use simd_sph::problem::Problem;

/// Parses a problem's name, offering every name with its help.
fn problem_value() -> impl TypedValueParser<Value = Problem> {
    let names = Problem::ALL.map(|p| clap::builder::PossibleValue::new(p.name()).help(p.about()));
    clap::builder::PossibleValuesParser::new(names).map(|name| {
        name.parse::<Problem>()
            .expect("the parser offers only problem names")
    })
}

/// Particle arrangement of the built-in problems (`--lattice`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LatticeArg {
    /// Square (cubic in 3D).
    Square,
    /// Hexagonal in 2D, face-centred cubic in 3D.
    Hex,
    /// A relaxed glass (made once, then read from the cache).
    Glass,
}

impl From<LatticeArg> for ic::Lattice {
    fn from(l: LatticeArg) -> Self {
        match l {
            LatticeArg::Square => ic::Lattice::Square,
            LatticeArg::Hex => ic::Lattice::Hexagonal,
            LatticeArg::Glass => ic::Lattice::Glass,
        }
    }
}

/// Floating-point precision of the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Precision {
    /// Single precision.
    F32,
    /// Double precision.
    F64,
}

/// On or off.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Switch {
    /// Enabled.
    On,
    /// Disabled.
    Off,
}

/// A set of hydrodynamics options at once (each can still be set alone).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SchemeName {
    /// The seed's equations: Monaghan (1992) viscosity, alpha 1, beta 2,
    /// no switch, no grad-h terms, no conduction.
    Seed,
    /// The default: signal-velocity viscosity, alpha 0.7 with the Balsara
    /// factor, grad-h terms, conduction 0.1 (ACCURACY.md says why).
    Recommended,
}

/// The artificial viscosity's form.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ViscosityName {
    /// Monaghan (1992): (-alpha c mu + beta mu^2) / rho, mu = h v.r / (r^2 + 0.01 h^2).
    M92,
    /// Monaghan (1997): -alpha/2 v_sig w / rho (SWIFT's and PHANTOM's form).
    M97,
}

/// What raises the time-dependent alpha.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum AlphaSourceName {
    /// max(0, -div v) (Morris and Monaghan 1997).
    Mm97,
    /// max(0, -d(div v)/dt) (Cullen and Dehnen 2010).
    Cd10,
}

/// How the particles share the time step (`--timestep`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TimestepName {
    /// One step for all, the smallest any particle needs (drift-kick-drift).
    Global,
    /// Individual power-of-two steps in blocks of time (kick-drift-kick);
    /// only the particles whose step ends are computed.
    Bins,
}

/// Options of `simd-sph run`.
#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// The problem; omit it with --ic.
    #[arg(value_parser = problem_value(), required_unless_present = "ic")]
    pub problem: Option<Problem>,
    /// Start from the particles of a snapshot: CSV (columns id, x[, y[, z]],
    /// vx[, vy[, vz]], m, [h,] [rho,] u[, p]) or HDF5 in the SWIFT/GADGET
    /// layout (.hdf5, .h5; cargo feature hdf5); h is estimated when absent.
    #[arg(long, conflicts_with = "problem")]
    pub ic: Option<PathBuf>,
    /// What the file's smoothing length means when the file does not say:
    /// swift (support radius = kernel_gamma h, SWIFT's makeIC files) or
    /// support. Default: support for CSV, swift for HDF5; a file's own
    /// marker (simd-sph's `Convention` attribute or `# simd-sph` line,
    /// SWIFT's HydroScheme group) wins.
    #[arg(long, value_enum, requires = "ic")]
    pub h_convention: Option<HConvArg>,
    /// Periodic box for --ic: L (the box [0, L) on every axis) or lo,hi per
    /// axis (x0,x1[,y0,y1[,z0,z1]]). Default: the file's box (HDF5
    /// Header/BoxSize L: [0, L), or [-L/2, L/2) if the particles lie there;
    /// the CSV `# simd-sph` line likewise), else open boundaries.
    #[arg(long = "box", value_delimiter = ',', allow_hyphen_values = true)]
    pub box_edges: Option<Vec<f64>>,
    /// The units of the numbers, as HDF5 snapshots state them (their Units
    /// group, read by SWIFT's tools): cgs, si, or L,M,t, the cgs values of
    /// the units of length, mass and time (e.g. 3.0857e24,1.989e43,3.0857e19
    /// for Mpc, 1e10 solar masses, km/s). simd-sph itself has no units.
    /// Default: the --ic file's (HDF5), else cgs.
    #[arg(long, value_parser = parse_units)]
    pub units: Option<Units>,
    /// Dimensions (1, 2 or 3); default: the --ic file's, else 2 (1 for sod).
    #[arg(long)]
    pub dim: Option<usize>,
    /// Particles per side (sod: along x in the left state; 1D: in total).
    #[arg(long)]
    pub n: Option<usize>,
    /// Particle arrangement of sedov, gresho, kh and noh: square, hex or
    /// glass (default: square; hex for gresho). A glass of n per side and
    /// --seed is made once (a few seconds) and cached in $SIMD_SPH_CACHE,
    /// else $XDG_CACHE_HOME/simd-sph, else ~/.cache/simd-sph.
    #[arg(long, value_enum)]
    pub lattice: Option<LatticeArg>,
    /// Adiabatic index (default: the problem's, 5/3 or 1.4 for sod).
    #[arg(long)]
    pub gamma: Option<f64>,
    /// End time (default: the problem's customary one).
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Stop after this many steps even if t_end is not reached.
    #[arg(long)]
    pub max_steps: Option<u64>,
    /// Courant factor (dt = cfl h / v_sig with h the support radius).
    #[arg(long)]
    pub cfl: Option<f64>,
    /// Fixed time step instead of the Courant condition.
    #[arg(long)]
    pub dt: Option<f64>,
    // The help texts name the library's defaults (`Config::new`), which
    // the options leave alone when not given.
    #[arg(long, value_enum, help = timestep_help())]
    pub timestep: Option<TimestepName>,
    #[arg(long, value_name = "R|off", value_parser = parse_max_step_ratio, help = ratio_help())]
    pub max_step_ratio: Option<MaxStepRatio>,
    /// Viscosity alpha (beta = 2 alpha).
    #[arg(long)]
    pub alpha: Option<f64>,
    /// A set of hydrodynamics options (viscosity form and switches, grad-h,
    /// conduction); the options below override it one by one.
    #[arg(long, value_enum)]
    pub scheme: Option<SchemeName>,
    /// Form of the artificial viscosity.
    #[arg(long, value_enum)]
    pub viscosity: Option<ViscosityName>,
    /// Balsara (1995) factor on the viscosity (off in shear flows).
    #[arg(long, value_enum)]
    pub balsara: Option<Switch>,
    /// Time-dependent viscosity (Morris and Monaghan 1997): alpha_min;
    /// --alpha is then alpha_max. 'off' keeps alpha constant.
    #[arg(long, value_parser = parse_alpha_min)]
    pub alpha_min: Option<AlphaMin>,
    /// What raises the time-dependent alpha: the compression (Morris and
    /// Monaghan 1997) or its rate (Cullen and Dehnen 2010).
    #[arg(long, value_enum)]
    pub alpha_source: Option<AlphaSourceName>,
    /// grad-h (Omega) terms in the momentum and energy equations.
    #[arg(long, value_enum)]
    pub grad_h: Option<Switch>,
    /// Artificial conduction of u (Price 2008): alpha_u, 0 for none.
    #[arg(long)]
    pub conduction: Option<f64>,
    /// Smoothing kernel: cubic (M4 spline), wendland-c2 or wendland-c4
    /// (Dehnen & Aly 2012); it sets the default --neighbours.
    #[arg(long, default_value_t = KernelKind::CubicSpline)]
    pub kernel: KernelKind,
    /// Neighbour target: particles inside the support at uniform density
    /// (2 h n, pi h^2 n, 4/3 pi h^3 n); defaults by kernel in 1D, 2D, 3D:
    /// cubic 5, 18, 58; wendland-c2 6, 26, 100; wendland-c4 7.5, 41, 200.
    #[arg(long)]
    pub neighbours: Option<f64>,
    /// Density from the continuity equation instead of summation (with the
    /// seed's scheme unless --scheme or the options say otherwise: the
    /// switches and grad-h need the summation pass).
    #[arg(long)]
    pub continuity: bool,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Precision (default f32: for the README's Sedov blast it gives the
    /// same shock radius and energy error as f64, at twice the lanes).
    #[arg(long, value_enum, default_value_t = Precision::F32)]
    pub precision: Precision,
    /// SIMD pair loops (off: the scalar reference path).
    #[arg(long, value_enum, default_value_t = Switch::On)]
    pub simd: Switch,
    /// Output directory (snapshots, final.csv, diagnostics.csv, run.txt).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Write a snapshot every K steps (0: only the final state).
    #[arg(long, default_value_t = 0)]
    pub snap_every: u64,
    /// Snapshot formats: csv, hdf5 (cargo feature hdf5), vtk (.vtu);
    /// repeat the option or give a list (csv,vtk). The final state is
    /// always final.csv, plus final.<ext> of each format.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "csv")]
    pub snap_format: Vec<SnapFormatArg>,
    /// Write a picture DIR/frame_NNNNNN.png every K steps, from step 0
    /// (0: none). 3D runs show the slice through the box centre.
    #[arg(long, default_value_t = 0)]
    pub render_every: u64,
    /// The field of the frames: rho, u, p, v (speed).
    #[arg(long, value_enum, default_value_t = MapFieldArg::Rho)]
    pub field: MapFieldArg,
    /// Frames on a log10 colour scale.
    #[arg(long)]
    pub log: bool,
    /// Write a restart file DIR/checkpoint.bin every K steps (0: never).
    #[arg(long, default_value_t = 0)]
    pub checkpoint_every: u64,
    /// Write DIR/step_times.csv: per step its number of particles updated
    /// and its wall seconds, in all and per phase (neighbours, density,
    /// force, other). For profiling: unlike every other output its
    /// figures differ from run to run.
    #[arg(long)]
    pub step_times: bool,
    /// Shock tube left state rho,v,P.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub left: Option<Vec<f64>>,
    /// Shock tube right state rho,v,P.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub right: Option<Vec<f64>>,
    /// Sedov explosion energy.
    #[arg(long, default_value_t = 1.0)]
    pub energy: f64,
    /// Lattice jitter of the uniform box, as a fraction of the spacing.
    #[arg(long, default_value_t = 0.05)]
    pub jitter: f64,
    /// Seed of the jitter and of the glass.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl RunArgs {
    /// The dimension without --dim or --ic: 2, 1 for sod.
    pub(crate) fn default_dim(&self) -> usize {
        if self.problem == Some(Problem::Sod) {
            1
        } else {
            2
        }
    }
}

/// Reads the initial conditions, then dispatches on precision and
/// dimension (by default the file's). Every rank of a distributed run
/// reads them.
pub fn run(args: &RunArgs, ranks: &Ranks) -> anyhow::Result<()> {
    for &f in &args.snap_format {
        SnapFormat::from(f).check_available()?;
    }
    let ic = match &args.ic {
        Some(path) => Some(
            ranks.agree(
                snapfile::read(path, args.h_convention.map(Into::into))
                    .with_context(|| format!("reading initial conditions {}", path.display())),
            )?,
        ),
        None => None,
    };
    let dim = args
        .dim
        .unwrap_or_else(|| ic.as_ref().map_or(args.default_dim(), |s| s.dim));
    if args.render_every > 0 && dim == 1 {
        bail!("--render-every draws maps of 2D and 3D runs; this run is 1D");
    }
    match (args.precision, dim) {
        (Precision::F32, 1) => run_typed::<f32, 1>(args, ic, ranks),
        (Precision::F32, 2) => run_typed::<f32, 2>(args, ic, ranks),
        (Precision::F32, 3) => run_typed::<f32, 3>(args, ic, ranks),
        (Precision::F64, 1) => run_typed::<f64, 1>(args, ic, ranks),
        (Precision::F64, 2) => run_typed::<f64, 2>(args, ic, ranks),
        (Precision::F64, 3) => run_typed::<f64, 3>(args, ic, ranks),
        (_, d) => bail!("--dim {d}: the dimension must be 1, 2 or 3"),
    }
}

fn state(name: &str, v: &Option<Vec<f64>>, default: State) -> anyhow::Result<State> {
    match v {
        None => Ok(default),
        Some(v) if v.len() == 3 => Ok(State {
            rho: v[0],
            v: v[1],
            p: v[2],
        }),
        Some(v) => bail!(
            "--{name} takes rho,v,P (three numbers), got {} numbers",
            v.len()
        ),
    }
}

use simd_sph::problem::{self, ProblemOptions, SOD_LEFT, SOD_RIGHT};

/// The box of initial conditions: --box, else the file's periodic axes
/// (length L from the file, starting at 0, or at -L/2 when the particles
/// lie in [-L/2, L/2) as in simd-sph's own centred problems).
fn ic_domain<T: Real, const D: usize>(
    args: &RunArgs,
    snap: &Snapshot,
) -> anyhow::Result<Domain<T, D>> {
    let axes = match &args.box_edges {
        Some(b) => options::parse_box(b, D)?,
        None => {
            let mut axes = [None; 3];
            for (k, axis) in axes.iter_mut().enumerate().take(D) {
                let l = snap.box_size[k];
                if snap.periodic[k] && l > 0.0 {
                    let lo = snapfile::box_origin(&snap.pos[k], l).unwrap_or(0.0);
                    *axis = Some((lo, lo + l));
                }
            }
            axes
        }
    };
    snapfile::domain(&axes)
}

/// `[0, 1) x [0, 1)` or `open`, for the summary.
fn describe_box<T: Real, const D: usize>(d: &Domain<T, D>) -> String {
    let axes: Vec<String> = (0..D)
        .map(|k| {
            if d.periodic[k] {
                format!("[{}, {})", d.lo[k], d.hi[k])
            } else {
                "open".to_string()
            }
        })
        .collect();
    axes.join(" x ")
}

/// The initial conditions; `notes`: print what was changed in them (rank
/// 0 of a distributed run and a single process do).
fn setup<T: Real, const D: usize>(
    args: &RunArgs,
    ic: Option<Snapshot>,
    notes: bool,
) -> anyhow::Result<(Setup<T, D>, String)> {
    if let (Some(path), Some(snap)) = (&args.ic, ic) {
        let mut particles = convert::from_snapshot::<T, D>(&snap)
            .with_context(|| format!("initial conditions {}", path.display()))?;
        let domain = ic_domain::<T, D>(args, &snap)?;
        let wrapped = convert::wrap_positions(&mut particles, &domain);
        if wrapped > 0 && notes {
            eprintln!(
                "{}: wrapped {wrapped} particle positions into the periodic box {}",
                path.display(),
                describe_box(&domain)
            );
        }
        let gamma = args.gamma.unwrap_or(snap.gamma);
        let name = format!("{} (box {})", path.display(), describe_box(&domain));
        return Ok((
            Setup {
                particles,
                domain,
                gamma,
                t_end: args.t_end.unwrap_or(0.1),
            },
            name,
        ));
    }
    let problem = args.problem.expect("clap requires a problem without --ic");
    if problem.only_2d() && D != 2 {
        bail!("the {} problem is two-dimensional: use --dim 2", problem);
    }
    if args.lattice.is_some() && matches!(problem, Problem::Sod | Problem::Uniform) {
        bail!("--lattice applies to sedov, gresho, kh and noh");
    }
    let options = ProblemOptions {
        n: args.n,
        lattice: args.lattice.map(ic::Lattice::from),
        gamma: args.gamma,
        energy: args.energy,
        seed: args.seed,
        jitter: args.jitter,
        left: state("left", &args.left, SOD_LEFT)?,
        right: state("right", &args.right, SOD_RIGHT)?,
    };
    let s: Setup<T, D> = problem::setup(problem, &options)?;
    let name = format!("{problem:?}").to_lowercase();
    Ok((s, name))
}

/// The kernel and hydrodynamics options of a run, for its summary.
pub fn describe_scheme(c: &Config) -> String {
    let mut parts = vec![format!("kernel {}", c.kernel)];
    let alpha = match c.alpha_min {
        Some(min) => format!(
            "alpha {min}..{} ({})",
            c.alpha,
            match c.alpha_source {
                AlphaSource::Compression => "Morris-Monaghan",
                AlphaSource::CompressionRate => "Cullen-Dehnen",
            }
        ),
        None => format!("alpha {}", c.alpha),
    };
    parts.push(match c.viscosity {
        ViscosityForm::Monaghan1992 => format!("viscosity M92 {alpha} beta {}", c.beta),
        ViscosityForm::SignalVelocity => format!("viscosity M97 {alpha}"),
    });
    if c.balsara {
        parts.push("Balsara".into());
    }
    if c.grad_h {
        parts.push("grad-h".into());
    }
    if c.conduction > 0.0 {
        parts.push(format!("conduction {}", c.conduction));
    }
    parts.join(", ")
}

/// `--alpha-min`: a number, or `off`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlphaMin(pub Option<f64>);

fn parse_alpha_min(s: &str) -> Result<AlphaMin, String> {
    if s == "off" {
        return Ok(AlphaMin(None));
    }
    s.parse::<f64>()
        .map(|x| AlphaMin(Some(x)))
        .map_err(|e| format!("`{s}` is neither a number nor `off`: {e}"))
}

/// `--max-step-ratio`: a number >= 2, or `off` (None).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaxStepRatio(pub Option<f64>);

fn parse_max_step_ratio(s: &str) -> Result<MaxStepRatio, String> {
    if s == "off" {
        return Ok(MaxStepRatio(None));
    }
    let r: f64 = s
        .parse()
        .map_err(|e| format!("`{s}` is neither a number nor `off`: {e}"))?;
    if !(r.is_finite() && r >= 2.0) {
        return Err(format!(
            "the limiter ratio must be a finite number >= 2 (or `off`), got {s}"
        ));
    }
    Ok(MaxStepRatio(Some(r)))
}

/// `--timestep`'s help, with the library's default.
fn timestep_help() -> String {
    let default = match Config::new(2, 5.0 / 3.0).timestep {
        TimeStepping::Global => "global",
        TimeStepping::Bins => "bins",
    };
    format!(
        "How particles share the time step: global (one step for all) or bins \
         (individual power-of-two steps, only the particles whose step ends are \
         computed) [default: bins for sedov and noh, else {default}]"
    )
}

/// `--max-step-ratio`'s help, with the library's default.
fn ratio_help() -> String {
    let default = match Config::new(2, 5.0 / 3.0).max_step_ratio {
        Some(r) => r.to_string(),
        None => "off".into(),
    };
    format!(
        "With --timestep bins: no particle's step longer than R times the shortest among \
         its neighbours, longer ones woken up (Saitoh and Makino 2009); R >= 2 (rounded \
         down to a power of two), or off [default: {default}]"
    )
}

/// The time stepping of a run, for its summary: `global`, `bins (limiter
/// ratio 4)` or `bins (limiter off)`.
pub fn describe_timestep(c: &Config) -> String {
    match (c.timestep, c.max_step_ratio) {
        (TimeStepping::Global, _) => "global".into(),
        (TimeStepping::Bins, Some(r)) => {
            // The limiter works in powers of two (`timebins::ratio_cap`).
            let acting = simd_sph::timebins::ratio_cap(1, r);
            if acting as f64 == r {
                format!("bins (limiter ratio {r})")
            } else {
                format!("bins (limiter ratio {r}, acting as {acting})")
            }
        }
        (TimeStepping::Bins, None) => "bins (limiter off)".into(),
    }
}

/// The preset's options, then each option the user gave.
fn apply_scheme(c: &mut Config, args: &RunArgs) {
    if args.continuity && args.scheme.is_none() {
        c.use_seed_scheme();
    }
    match args.scheme {
        Some(SchemeName::Seed) => c.use_seed_scheme(),
        Some(SchemeName::Recommended) => c.use_recommended_scheme(),
        None => {}
    }
    if let Some(v) = args.viscosity {
        c.viscosity = match v {
            ViscosityName::M92 => ViscosityForm::Monaghan1992,
            ViscosityName::M97 => ViscosityForm::SignalVelocity,
        };
    }
    if let Some(a) = args.alpha {
        c.alpha = a;
        c.beta = 2.0 * a;
    }
    if let Some(b) = args.balsara {
        c.balsara = b == Switch::On;
    }
    if let Some(AlphaMin(a)) = args.alpha_min {
        c.alpha_min = a;
    }
    if let Some(src) = args.alpha_source {
        c.alpha_source = match src {
            AlphaSourceName::Mm97 => AlphaSource::Compression,
            AlphaSourceName::Cd10 => AlphaSource::CompressionRate,
        };
    }
    if let Some(g) = args.grad_h {
        c.grad_h = g == Switch::On;
    }
    if let Some(k) = args.conduction {
        c.conduction = k;
    }
}

fn config(args: &RunArgs, dim: usize, gamma: f64) -> Config {
    // The kernel first: it sets the default neighbour target.
    let mut c = Config::new(dim, gamma).with_kernel(args.kernel);
    apply_scheme(&mut c, args);
    if let Some(x) = args.cfl {
        c.cfl = x;
    }
    c.fixed_dt = args.dt;
    // Without --timestep: the problem's (`Problem::default_timestep`:
    // bins for the blasts), else the library's global step.
    match args.timestep {
        Some(TimestepName::Global) => c.timestep = TimeStepping::Global,
        Some(TimestepName::Bins) => c.timestep = TimeStepping::Bins,
        None => {
            if let Some(t) = args.problem.and_then(|p| p.default_timestep()) {
                c.timestep = t;
            }
        }
    }
    if let Some(MaxStepRatio(r)) = args.max_step_ratio {
        c.max_step_ratio = r;
    }
    if let Some(x) = args.neighbours {
        c.neighbours = x;
    }
    if args.continuity {
        c.density = DensityMethod::Continuity;
    }
    c.simd = args.simd == Switch::On;
    c.threads = args.threads;
    c
}

/// The diagnostics row of `d`, the state `sim` is in after its last step
/// (`stepped`: false for the initial state, whose row counts no step).
fn row<T: Real, const D: usize>(
    d: &simd_sph::Diagnostics<D>,
    sim: &Simulation<T, D>,
    stepped: bool,
) -> DiagnosticsRow {
    let mut momentum = [0.0; 3];
    momentum[..D].copy_from_slice(&d.momentum);
    let st = &sim.stats;
    DiagnosticsRow {
        t: d.time,
        dt: d.dt,
        mass: d.mass,
        momentum,
        ekin: d.kinetic,
        eth: d.thermal,
        etot: d.total,
        counts: Some(StepCounts {
            active: if stepped { st.active as u64 } else { 0 },
            updates: sim.updates,
            bins: if stepped { st.bins as u64 } else { 0 },
        }),
    }
}

/// Writes the state as DIR/STEM.EXT in each of `formats`.
fn write_snapshots<T: Real, const D: usize>(
    sim: &Simulation<T, D>,
    plan: &Plan,
    stem: &str,
    formats: &[SnapFormat],
) -> anyhow::Result<()> {
    let part = |r: std::ops::Range<usize>| {
        convert::to_snapshot_range(
            &sim.particles,
            &sim.domain,
            plan.gamma,
            sim.time,
            sim.steps,
            r,
        )
    };
    let n = sim.particles.len();
    // CSV goes out in parts of this many particles (no f64 copy of the
    // whole state); the other formats need whole arrays.
    const PART: usize = 1 << 16;
    let mut whole = None;
    for f in formats {
        let path = plan.out.join(format!("{stem}.{}", f.extension()));
        if *f == SnapFormat::Csv {
            let rest = (PART..n).step_by(PART).map(|s| part(s..(s + PART).min(n)));
            csv::write_snapshot_parts(&path, &part(0..PART.min(n)), rest, MetaLine::Write)?;
        } else {
            let whole = whole.get_or_insert_with(|| {
                let mut s = part(0..n);
                s.kernel = sim.config.kernel;
                s.units = plan.units;
                s
            });
            f.write(&path, whole)?;
        }
    }
    Ok(())
}

/// The picture DIR/frame_NNNNNN.png of the current step.
fn write_frame<T: Real, const D: usize>(sim: &Simulation<T, D>, plan: &Plan) -> anyhow::Result<()> {
    let path = plan.out.join(format!("frame_{:06}.png", sim.steps));
    render::write_frame(
        &sim.particles,
        &sim.domain,
        sim.time,
        plan.field,
        plan.log,
        &path,
    )
    .with_context(|| format!("frame {}", path.display()))
}

/// The file in the output directory that says which problem made the
/// snapshots there, so that `simd-sph plot` can find the exact solution.
pub const RUN_FILE: &str = "run.txt";

/// The initial conditions and name of the run, its end time and Config:
/// `simd-sph bench` starts its problems here too, so it measures exactly
/// what `run` runs.
pub(crate) fn prepare<T: Real, const D: usize>(
    args: &RunArgs,
    ic: Option<Snapshot>,
) -> anyhow::Result<(Setup<T, D>, String, f64, Config)> {
    prepare_notes(args, ic, true)
}

/// [`prepare`]; `notes`: as in [`setup`].
fn prepare_notes<T: Real, const D: usize>(
    args: &RunArgs,
    ic: Option<Snapshot>,
    notes: bool,
) -> anyhow::Result<(Setup<T, D>, String, f64, Config)> {
    let (s, name) = setup::<T, D>(args, ic, notes)?;
    let t_end = args.t_end.unwrap_or(s.t_end);
    let cfg = config(args, D, s.gamma);
    Ok((s, name, t_end, cfg))
}

fn parse_units(s: &str) -> Result<Units, String> {
    s.parse()
}

/// A run from its initial conditions. In a distributed run every rank
/// has made them all, keeps its share and steps it; rank 0 writes.
fn run_typed<T: Real, const D: usize>(
    args: &RunArgs,
    ic: Option<Snapshot>,
    ranks: &Ranks,
) -> anyhow::Result<()> {
    let units = args
        .units
        .or_else(|| ic.as_ref().map(|s| s.units))
        .unwrap_or_default();
    let (s, name, t_end, cfg) = prepare_notes::<T, D>(args, ic, ranks.is_root())?;
    ranks.on_root(|| {
        std::fs::create_dir_all(&args.out)
            .with_context(|| format!("creating the output directory {}", args.out.display()))
    })?;
    let t_setup = Instant::now();
    let accuracy = accuracy_spec(args, &s.particles);
    let sim = if ranks.distributed() {
        let share = ranks.share(s.particles);
        let sim = Simulation::new_distributed(share, s.domain, cfg, ranks.comm());
        ranks.agree(sim.map_err(anyhow::Error::from))?
    } else {
        Simulation::new(s.particles, s.domain, cfg)?
    };
    // The initial conserved quantities, on rank 0 (which reports them).
    let first = ranks.with_whole(&sim, |w| Ok(w.diagnostics()))?;
    let initial = first.map_or(
        Initial {
            mass: f64::NAN,
            momentum: [f64::NAN; 3],
            energy: f64::NAN,
        },
        |first| Initial {
            mass: first.mass,
            momentum: pad3(&first.momentum),
            energy: first.total,
        },
    );
    let plan = Plan {
        name,
        gamma: s.gamma,
        t_end,
        max_steps: args.max_steps.unwrap_or(u64::MAX),
        snap_every: args.snap_every,
        checkpoint_every: args.checkpoint_every,
        formats: dedup(&args.snap_format),
        render_every: args.render_every,
        field: args.field.into(),
        log: args.log,
        step_times: args.step_times,
        quiet: args.quiet,
        out: args.out.clone(),
        initial,
        exact: exact_spec(args, s.gamma),
        accuracy,
        units,
    };
    let diag = ranks.on_root(|| {
        let run_file = args.out.join(RUN_FILE);
        std::fs::write(
            &run_file,
            format!("# simd-sph run settings\n{}", plan.to_text()),
        )
        .with_context(|| format!("writing {}", run_file.display()))?;
        let mut diag = DiagnosticsWriter::create(&args.out.join("diagnostics.csv"), D)?;
        let first = first.as_ref().expect("rank 0 has the initial diagnostics");
        diag.write_row(&row(first, &sim, false))?;
        Ok(diag)
    })?;
    drive(sim, &plan, diag, t_setup.elapsed().as_secs_f64(), ranks)
}

/// The formats in their first order, each once.
fn dedup(formats: &[SnapFormatArg]) -> Vec<SnapFormat> {
    let mut out = Vec::new();
    for f in formats.iter().map(|&f| SnapFormat::from(f)) {
        if !out.contains(&f) {
            out.push(f);
        }
    }
    out
}

/// Conserved quantities at t = 0, kept so a resumed run reports its errors
/// against the true start.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Initial {
    mass: f64,
    momentum: [f64; 3],
    energy: f64,
}

/// Everything that steers the stepping loop; saved in checkpoints.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    name: String,
    gamma: f64,
    t_end: f64,
    max_steps: u64,
    snap_every: u64,
    checkpoint_every: u64,
    formats: Vec<SnapFormat>,
    render_every: u64,
    field: MapField,
    log: bool,
    /// Write DIR/step_times.csv (`--step-times`).
    step_times: bool,
    quiet: bool,
    out: PathBuf,
    initial: Initial,
    exact: Option<ExactSpec>,
    accuracy: Option<Accuracy>,
    /// The units HDF5 snapshots state (`--units`).
    units: Units,
}

fn pad3<const D: usize>(v: &[f64; D]) -> [f64; 3] {
    let mut p = [0.0; 3];
    p[..D].copy_from_slice(v);
    p
}

impl Plan {
    /// key=value lines (floats in round-trip form).
    fn to_text(&self) -> String {
        let i = &self.initial;
        let mut t = format!(
            "name={}\ngamma={:?}\nt_end={:?}\nmax_steps={}\nsnap_every={}\ncheckpoint_every={}\nquiet={}\nmass0={:?}\np0={:?},{:?},{:?}\nenergy0={:?}\n",
            self.name, self.gamma, self.t_end, self.max_steps, self.snap_every, self.checkpoint_every, self.quiet,
            i.mass, i.momentum[0], i.momentum[1], i.momentum[2], i.energy
        );
        let formats: Vec<&str> = self.formats.iter().map(|f| f.name()).collect();
        t.push_str(&format!(
            "formats={}\nrender_every={}\nfield={}\nlog={}\nstep_times={}\n",
            formats.join(","),
            self.render_every,
            self.field.name(),
            self.log,
            self.step_times
        ));
        if let Some(e) = &self.exact {
            t.push_str(&format!("exact={}\n", e.to_text()));
        }
        if let Some(a) = &self.accuracy {
            t.push_str(&format!("accuracy={}\n", a.to_text()));
        }
        let u = &self.units;
        t.push_str(&format!(
            "units={:?},{:?},{:?}\n",
            u.length_cgs, u.mass_cgs, u.time_cgs
        ));
        t
    }

    fn from_text(text: &str, out: PathBuf) -> anyhow::Result<Plan> {
        let get = |key: &str| -> anyhow::Result<&str> {
            text.lines()
                .find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
                .with_context(|| format!("the checkpoint's run settings lack `{key}`"))
        };
        let f = |key: &str| -> anyhow::Result<f64> {
            get(key)?
                .parse()
                .with_context(|| format!("run setting `{key}`"))
        };
        let u = |key: &str| -> anyhow::Result<u64> {
            get(key)?
                .parse()
                .with_context(|| format!("run setting `{key}`"))
        };
        let p: Vec<f64> = get("p0")?
            .split(',')
            .map(|x| x.parse())
            .collect::<Result<_, _>>()
            .context("run setting `p0`")?;
        anyhow::ensure!(p.len() == 3, "run setting `p0` needs three numbers");
        Ok(Plan {
            name: get("name")?.to_string(),
            gamma: f("gamma")?,
            t_end: f("t_end")?,
            max_steps: u("max_steps")?,
            snap_every: u("snap_every")?,
            checkpoint_every: u("checkpoint_every")?,
            // Checkpoints from before snapshot formats and frames lack
            // these settings: CSV snapshots, no frames.
            formats: match get("formats") {
                Err(_) => vec![SnapFormat::Csv],
                Ok(text) => text
                    .split(',')
                    .map(|n| {
                        SnapFormat::from_name(n)
                            .with_context(|| format!("run setting `formats`: unknown format {n}"))
                    })
                    .collect::<anyhow::Result<_>>()?,
            },
            render_every: get("render_every").map_or(Ok(0), |_| u("render_every"))?,
            field: match get("field") {
                Err(_) => MapField::Rho,
                Ok(n) => MapField::from_name(n)
                    .with_context(|| format!("run setting `field`: unknown field {n}"))?,
            },
            log: get("log").is_ok_and(|v| v == "true"),
            // Checkpoints from before `--step-times` write none.
            step_times: get("step_times").is_ok_and(|v| v == "true"),
            quiet: get("quiet")? == "true",
            out,
            initial: Initial {
                mass: f("mass0")?,
                momentum: [p[0], p[1], p[2]],
                energy: f("energy0")?,
            },
            exact: match get("exact") {
                Ok(e) => Some(ExactSpec::from_text(e)?),
                Err(_) => None,
            },
            accuracy: match get("accuracy") {
                Ok(a) => Some(Accuracy::from_text(a)?),
                Err(_) => None,
            },
            // Checkpoints from before --units: cgs.
            units: match get("units") {
                Ok(text) => text
                    .parse()
                    .map_err(|e: String| anyhow::anyhow!("run setting `units`: {e}"))?,
                Err(_) => Units::CGS,
            },
        })
    }
}

/// `simd-sph resume DIR`: continue the run whose checkpoint is DIR/checkpoint.bin.
/// Every rank of a distributed run reads the checkpoint, whatever number
/// of ranks wrote it.
pub fn resume(
    dir: &Path,
    t_end: Option<f64>,
    max_steps: Option<u64>,
    allow_other_build: bool,
    ranks: &Ranks,
) -> anyhow::Result<()> {
    let path = dir.join("checkpoint.bin");
    let kind = ranks.agree(checkpoint::kind(&path).map_err(anyhow::Error::from))?;
    let notes = ranks.is_root();
    let here = match kind.value_bytes {
        4 => checkpoint::Build::current::<f32>(),
        _ => checkpoint::Build::current::<f64>(),
    };
    match checkpoint::build(&path)? {
        None if !notes => {}
        None => eprintln!(
            "warning: checkpoint {} records no build (format 1, unknown build): the resumed \
             run is bitwise identical only if this build ({here}) wrote it",
            path.display()
        ),
        Some(there) if there != here => {
            let what = format!(
                "checkpoint {} was written by the build {there}, this is {here}: the resumed \
                 run would not be bitwise identical to an uninterrupted one",
                path.display()
            );
            if !allow_other_build {
                bail!("{what}; resume it with that build, or pass --allow-other-build");
            }
            if notes {
                eprintln!("warning: {what} (--allow-other-build)");
            }
        }
        Some(_) => {}
    }
    match (kind.value_bytes, kind.dim) {
        (4, 1) => resume_typed::<f32, 1>(dir, t_end, max_steps, ranks),
        (4, 2) => resume_typed::<f32, 2>(dir, t_end, max_steps, ranks),
        (4, 3) => resume_typed::<f32, 3>(dir, t_end, max_steps, ranks),
        (8, 1) => resume_typed::<f64, 1>(dir, t_end, max_steps, ranks),
        (8, 2) => resume_typed::<f64, 2>(dir, t_end, max_steps, ranks),
        (8, 3) => resume_typed::<f64, 3>(dir, t_end, max_steps, ranks),
        (b, d) => bail!(
            "checkpoint {}: unsupported {b}-byte values in {d} dimensions",
            path.display()
        ),
    }
}

fn resume_typed<T: Real, const D: usize>(
    dir: &Path,
    t_end: Option<f64>,
    max_steps: Option<u64>,
    ranks: &Ranks,
) -> anyhow::Result<()> {
    let t_setup = Instant::now();
    let loaded = checkpoint::load::<T, D>(&dir.join("checkpoint.bin"));
    let (mut sim, text) = ranks.agree(loaded.map_err(anyhow::Error::from))?;
    let mut plan = Plan::from_text(&text, dir.to_path_buf())?;
    if let Some(t) = t_end {
        plan.t_end = t;
    }
    if let Some(m) = max_steps {
        plan.max_steps = m;
    }
    // An earlier end inside an open block of time bins is fine: the
    // library cuts the steps reaching past it, so the particles meet there.
    for f in &plan.formats {
        f.check_available()?;
    }
    // Keep the diagnostics up to the checkpoint; later rows (of the run
    // that was interrupted) are replaced by the continued run's.
    let diag = ranks.on_root(|| {
        let diag_path = dir.join("diagnostics.csv");
        // A file from before the count columns goes on without them.
        let old = csv::read_diagnostics_file(&diag_path)?;
        let mut diag = DiagnosticsWriter::create_layout(&diag_path, D, old.counts)?;
        for r in old.rows.iter().filter(|r| r.t <= sim.time) {
            diag.write_row(r)?;
        }
        Ok(diag)
    })?;
    if ranks.distributed() {
        // Every rank read all particles: each keeps its share.
        let all = std::mem::replace(&mut sim.particles, simd_sph::Particles::zeros(0));
        let restored = Simulation::restore_distributed(
            ranks.share(all),
            sim.domain,
            sim.config.clone(),
            sim.time,
            sim.steps,
            sim.next_dt,
            ranks.comm(),
        );
        let mut mine = ranks.agree(restored.map_err(anyhow::Error::from))?;
        mine.updates = sim.updates;
        // Mid-block (time bins): the share's steps hold the block's tick,
        // as the whole's were checked to.
        let block = mine.set_block(sim.block);
        ranks.agree(block.map_err(anyhow::Error::from))?;
        sim = mine;
    }
    drive(sim, &plan, diag, t_setup.elapsed().as_secs_f64(), ranks)
}

/// The per-step timings of `--step-times`, in the output directory.
const STEP_TIMES_FILE: &str = "step_times.csv";

/// Writes DIR/step_times.csv, a row per step: its number, time, particles
/// updated, wall seconds and the seconds of each phase the run summary
/// names (on rank 0, rank 0's own).
struct StepTimes {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
}

impl StepTimes {
    const HEADER: &'static str = "step,t,active,wall_s,neighbours_s,density_s,force_s,other_s";

    /// A new file, or (resuming at step `from`) the rows of an earlier
    /// file up to that step kept and the rest of it replaced.
    fn open(path: &Path, from: u64) -> anyhow::Result<StepTimes> {
        let mut kept = String::new();
        if from > 0 {
            if let Ok(old) = std::fs::read_to_string(path) {
                for line in old.lines().skip(1) {
                    let step = line.split(',').next().and_then(|f| f.parse::<u64>().ok());
                    match step {
                        Some(k) if k <= from => {
                            kept.push_str(line);
                            kept.push('\n');
                        }
                        Some(_) => {}
                        None => bail!(
                            "{}: the row `{line}` does not start with a step number",
                            path.display()
                        ),
                    }
                }
            }
        }
        let file =
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut out = std::io::BufWriter::new(file);
        write!(out, "{}\n{kept}", Self::HEADER)
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(StepTimes {
            path: path.to_path_buf(),
            out,
        })
    }

    fn write_row<T: Real, const D: usize>(
        &mut self,
        sim: &Simulation<T, D>,
        wall: f64,
    ) -> anyhow::Result<()> {
        let st = &sim.stats;
        writeln!(
            self.out,
            "{},{:?},{},{:.9},{:.9},{:.9},{:.9},{:.9}",
            sim.steps,
            sim.time,
            st.active,
            wall,
            st.time_neighbours,
            st.time_density,
            st.time_force,
            st.time_other
        )
        .with_context(|| format!("writing {}", self.path.display()))
    }

    fn finish(mut self) -> anyhow::Result<()> {
        self.out
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

/// The stepping loop shared by `run` and `resume`, then the summary.
/// Distributed: every rank steps its share; rank 0 (which alone has
/// `diag`) writes every output from the gathered simulation.
fn drive<T: Real, const D: usize>(
    mut sim: Simulation<T, D>,
    plan: &Plan,
    mut diag: Option<DiagnosticsWriter>,
    setup_time: f64,
    ranks: &Ranks,
) -> anyhow::Result<()> {
    let t_end = plan.t_end;
    if !(t_end.is_finite() && t_end > 0.0) {
        bail!("--t-end {t_end}: the end time must be finite and positive");
    }
    let bar = if plan.quiet || !ranks.is_root() {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(1000)
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} t = {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let t_run = Instant::now();
    let steps_before = sim.steps;
    let updates_before = sim.updates;
    // The most distinct step lengths any step of this run used (bins).
    let mut max_bins = 0;
    let mut snapshots = 0;
    let mut frames = 0;
    if plan.render_every > 0 && sim.steps == 0 {
        ranks.with_whole(&sim, |w| write_frame(w, plan))?;
        frames += 1;
    }
    // Per step its wall seconds (`--step-times`), on rank 0.
    let mut times = match plan.step_times {
        true => ranks.on_root(|| StepTimes::open(&plan.out.join(STEP_TIMES_FILE), sim.steps))?,
        false => None,
    };
    // The KH mode amplitude, one row per step (DIR/kh_mode.csv), which
    // needs the whole simulation every step.
    let logs_mode = plan.accuracy.as_ref().is_some_and(|a| a.logs_mode(D));
    // The last diagnostics (on rank 0 until a step gives them to all).
    let (mut last, mut mode) = match ranks.with_whole(&sim, |w| {
        let mode = match &plan.accuracy {
            Some(a) => a.mode_log(&plan.out, w)?,
            None => None,
        };
        Ok((w.diagnostics(), mode))
    })? {
        Some((last, mode)) => (Some(last), mode),
        None => (None, None),
    };
    // Seconds per phase, summed over the steps of this run.
    let mut phases = [0.0f64; 4];
    // Lane use of the density and force passes, summed over the steps.
    let mut lanes = [simd_sph::engine::LaneUse::default(); 2];
    let mut result = Ok(());
    while sim.time < t_end * (1.0 - 1e-12) && sim.steps < plan.max_steps {
        let t_step = Instant::now();
        match ranks.agree_lib(sim.step_to(t_end)) {
            Ok(d) => {
                let wall = t_step.elapsed().as_secs_f64();
                last = Some(d);
                let st = &sim.stats;
                if let Some(times) = &mut times {
                    times.write_row(&sim, wall)?;
                }
                max_bins = max_bins.max(st.bins);
                lanes[0].add(&st.lanes_density);
                lanes[1].add(&st.lanes_force);
                for (acc, t) in phases.iter_mut().zip([
                    st.time_neighbours,
                    st.time_density,
                    st.time_force,
                    st.time_other,
                ]) {
                    *acc += t;
                }
                let mut record = |w: &Simulation<T, D>| -> anyhow::Result<()> {
                    let diag = diag.as_mut().expect("rank 0 writes the diagnostics");
                    diag.write_row(&row(&d, w, true))?;
                    if let Some(m) = &mut mode {
                        m.record(w.time, accuracy::mode_amplitude(w))?;
                    }
                    Ok(())
                };
                if logs_mode {
                    ranks.with_whole(&sim, record)?;
                } else {
                    ranks.on_root(|| record(&sim))?;
                }
            }
            Err(e) => {
                result = Err(e);
                break;
            }
        }
        let due = |every: u64| every > 0 && sim.steps.is_multiple_of(every);
        let (snap, frame, save) = (
            due(plan.snap_every),
            due(plan.render_every),
            due(plan.checkpoint_every),
        );
        if snap || frame || save {
            ranks.with_whole(&sim, |w| {
                if snap {
                    write_snapshots(w, plan, &format!("snap_{:06}", w.steps), &plan.formats)?;
                }
                if frame {
                    write_frame(w, plan)?;
                }
                if save {
                    checkpoint::save(&plan.out.join("checkpoint.bin"), w, &plan.to_text())?;
                }
                Ok(())
            })?;
            snapshots += snap as usize;
            frames += frame as usize;
        }
        let rate = (sim.steps - steps_before) as f64 / t_run.elapsed().as_secs_f64().max(1e-9);
        bar.set_position((sim.time / t_end * 1000.0) as u64);
        bar.set_message(format!(
            "{:.5} / {t_end}  step {}  {rate:.1} steps/s",
            sim.time, sim.steps
        ));
    }
    bar.finish_and_clear();
    let wall = t_run.elapsed().as_secs_f64();
    if let Some(times) = times {
        times.finish()?;
    }
    let final_path = plan.out.join("final.csv");
    let mut final_formats = vec![SnapFormat::Csv];
    final_formats.extend(plan.formats.iter().filter(|&&f| f != SnapFormat::Csv));
    let whole = ranks.whole(&sim)?;
    ranks.on_root(|| {
        let w = whole.as_deref().expect("rank 0 holds the whole simulation");
        write_snapshots(w, plan, "final", &final_formats)
    })?;
    if let Err(e) = result {
        // What the failed step left (docs/CLI.md: "When a step fails").
        let held = match &e {
            simd_sph::Error::NonFinite { .. } => {
                "the state in which the value was found".to_string()
            }
            simd_sph::Error::NotConverged { .. } | simd_sph::Error::SupportTooLarge { .. }
                if sim.block.is_some() =>
            {
                format!(
                    "the failing step's state: positions drifted to t = {} where the step \
                     failed (time bins: velocities and u as kicked at the start of each \
                     particle's own step), h and rho consistent from the last density pass, \
                     P from them",
                    sim.time
                )
            }
            simd_sph::Error::NotConverged { .. } | simd_sph::Error::SupportTooLarge { .. } => {
                format!(
                    "the failing step's state: positions drifted by half a step (dt/2 = {:e}) \
                     past t = {}, velocities and u at t, h and rho consistent from the last \
                     density pass, P from them",
                    0.5 * sim.next_dt.min(t_end - sim.time),
                    sim.time
                )
            }
            _ => "the state as the failing step left it".to_string(),
        };
        bail!(
            "step {} at t = {} failed: {e} ({} holds {held})",
            sim.steps + 1,
            sim.time,
            final_path.display()
        );
    }

    // The halo over all ranks (collective): ghosts per owned particle,
    // bytes sent per particle and force computation, time in exchanges.
    let halo = sim.halo_stats().map(|h| {
        let c = ranks.comm();
        // Both summed over ranks and force computations.
        let [owned, ghosts, bytes] =
            simd_sph::comm::sum_u64(&*c, [h.owned, h.ghosts, h.bytes_sent]);
        let [seconds] = simd_sph::comm::max_f64(&*c, [h.seconds]);
        format!(
            "  halo               {:.3} ghosts per owned particle, {:.0} B sent per particle \
             per force computation, {seconds:.3} s of {wall:.3} s in exchanges (slowest rank)",
            ghosts as f64 / owned.max(1) as f64,
            bytes as f64 / owned.max(1) as f64,
        )
    });
    // Every rank's lanes (collective).
    if ranks.distributed() {
        let c = ranks.comm();
        let [a, b, c_, d, e, f] = simd_sph::comm::sum_u64(
            &*c,
            [
                lanes[0].tested,
                lanes[0].evaluated,
                lanes[0].within,
                lanes[1].tested,
                lanes[1].evaluated,
                lanes[1].within,
            ],
        );
        lanes = [
            simd_sph::engine::LaneUse {
                tested: a,
                evaluated: b,
                within: c_,
            },
            simd_sph::engine::LaneUse {
                tested: d,
                evaluated: e,
                within: f,
            },
        ];
    }
    // The summary: rank 0's, of the whole simulation.
    let Some(sim) = whole.as_deref() else {
        return Ok(());
    };
    let last = last.expect("rank 0 has the last diagnostics");
    let n = sim.particles.len();
    let steps = sim.steps - steps_before;
    // Particles whose density and force were computed (N per global step,
    // the active ones per step with bins).
    let updates = sim.updates - updates_before;
    let mut summary: Vec<String> = Vec::new();
    let c = &sim.config;
    let threads = if c.threads == 0 {
        rayon_threads()
    } else {
        c.threads
    };
    let on_ranks = if ranks.distributed() {
        format!(" on each of {} ranks", ranks.size())
    } else {
        String::new()
    };
    summary.push(format!(
        "simd-sph run {}: {D}D, {}, SIMD {}, {threads} thread(s){on_ranks}",
        plan.name,
        T::NAME,
        if c.simd { "on" } else { "off" }
    ));
    summary.push(format!("  scheme             {}", describe_scheme(c)));
    summary.push(format!("  time steps         {}", describe_timestep(c)));
    summary.push(format!("  particles          {n}"));
    if let Some(h) = halo {
        summary.push(h);
    }
    summary.push(format!(
        "  steps              {steps}   (t = {:.6}, last dt = {:.3e})",
        sim.time, last.dt
    ));
    let mut work = format!("{:.2} full-box equivalents", updates as f64 / n as f64);
    if c.timestep == TimeStepping::Bins && steps > 0 {
        work.push_str(&format!(
            "; mean {:.1} active per step, at most {max_bins} bins",
            updates as f64 / steps as f64
        ));
    }
    summary.push(format!("  particle-updates   {updates}   ({work})"));
    summary.push(format!(
        "  wall time          {wall:.3} s   (+ set-up {setup_time:.3} s)"
    ));
    summary.push(format!(
        "  throughput         {:.3e} particle-updates/s",
        updates as f64 / wall.max(1e-12)
    ));
    let i = plan.initial;
    summary.push(format!(
        "  mass error         {:.3e} (relative)",
        (last.mass - i.mass) / i.mass
    ));
    let dp: f64 = (0..D)
        .map(|k| (last.momentum[k] - i.momentum[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    summary.push(format!(
        "  momentum error     |dp| = {dp:.3e}   (sum m|v| = {:.3e})",
        last.momentum_scale
    ));
    summary.push(format!(
        "  energy error       {:.3e} (relative; E = {:.6})",
        (last.total - i.energy) / i.energy,
        last.total
    ));
    summary.push(format!(
        "  neighbours         {:.2} per particle (target {})",
        sim.stats.mean_neighbours, c.neighbours
    ));
    if updates > 0 {
        let per = |t: f64| t / updates as f64 * 1e9;
        summary.push(format!(
            "  ns/particle-step   neighbours {:.0}, density {:.0}, force {:.0}, other {:.0}",
            per(phases[0]),
            per(phases[1]),
            per(phases[2]),
            per(phases[3])
        ));
    }
    if lanes[0].evaluated + lanes[1].evaluated > 0 {
        let lanes_per_row = <T::Lanes as simd_sph::Num>::LANES as f64;
        summary.push(format!(
            "  lanes in reach     density {:.1}%, force {:.1}% (of the lanes the pair function evaluated: {:.1} and {:.1} rows of {} per particle-update, of {:.1} and {:.1} tested)",
            100.0 * lanes[0].fraction(),
            100.0 * lanes[1].fraction(),
            lanes[0].evaluated as f64 / lanes_per_row / updates.max(1) as f64,
            lanes[1].evaluated as f64 / lanes_per_row / updates.max(1) as f64,
            lanes_per_row,
            lanes[0].tested as f64 / updates.max(1) as f64,
            lanes[1].tested as f64 / updates.max(1) as f64,
        ));
    }
    if let Some(e) = &plan.exact {
        if let Some(line) = e.compare(sim) {
            summary.push(format!("  {line}"));
        }
    }
    if let Some(a) = &plan.accuracy {
        for line in a.lines(sim, mode.as_ref()) {
            summary.push(format!("  {line}"));
        }
    }
    let mut output = final_path.display().to_string();
    for f in &final_formats[1..] {
        output.push_str(&format!(", final.{}", f.extension()));
    }
    if snapshots > 0 {
        let names: Vec<&str> = plan.formats.iter().map(|f| f.name()).collect();
        output.push_str(&format!(", {snapshots} snapshots ({})", names.join(", ")));
    }
    if frames > 0 {
        output.push_str(&format!(", {frames} frames"));
    }
    summary.push(format!("  output             {output}"));
    // A closed pipe (e.g. `| head`) is not an error of the run.
    let mut out = std::io::stdout().lock();
    for line in summary {
        let _ = writeln!(out, "{line}");
    }
    Ok(())
}

fn rayon_threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Which exact solution a run can be compared with.
#[derive(Debug, Clone, PartialEq)]
pub enum ExactSpec {
    /// Shock tube: left and right states, gamma.
    Tube(State, State, f64),
    /// Sedov blast: energy, ambient density, gamma.
    Sedov(f64, f64, f64),
    /// Noh implosion (rho0 = 1, v0 = 1): gamma.
    Noh(f64),
}

/// The library's shock-tube state as the exact solver's.
pub fn riemann_state(s: State) -> simd_sph::exact::riemann::State {
    simd_sph::exact::riemann::State::new(s.rho, s.v, s.p)
}

/// Sod's states, for `plot --exact sod` without a run file.
pub const SOD: (State, State) = (SOD_LEFT, SOD_RIGHT);

/// Half-width of the region where the shock-tube L1 error is measured: the
/// waves from x = 0 stay inside and those from the box edges stay outside
/// until t = 0.2 for Sod's states.
const TUBE_WINDOW: f64 = 0.4;

impl ExactSpec {
    pub fn to_text(&self) -> String {
        match self {
            ExactSpec::Tube(l, r, g) => format!(
                "tube,{:?},{:?},{:?},{:?},{:?},{:?},{:?}",
                l.rho, l.v, l.p, r.rho, r.v, r.p, g
            ),
            ExactSpec::Sedov(e, rho, g) => format!("sedov,{e:?},{rho:?},{g:?}"),
            ExactSpec::Noh(g) => format!("noh,{g:?}"),
        }
    }

    pub fn from_text(t: &str) -> anyhow::Result<Self> {
        let mut it = t.split(',');
        let kind = it.next().unwrap_or("");
        let v: Vec<f64> = it
            .map(|x| x.parse())
            .collect::<Result<_, _>>()
            .context("run setting `exact`")?;
        match (kind, v.len()) {
            ("tube", 7) => Ok(ExactSpec::Tube(
                State {
                    rho: v[0],
                    v: v[1],
                    p: v[2],
                },
                State {
                    rho: v[3],
                    v: v[4],
                    p: v[5],
                },
                v[6],
            )),
            ("sedov", 3) => Ok(ExactSpec::Sedov(v[0], v[1], v[2])),
            ("noh", 1) => Ok(ExactSpec::Noh(v[0])),
            _ => bail!("run setting `exact` = {t} is not understood"),
        }
    }

    /// The exact solution in `dim` dimensions; `box_x` is the periodic
    /// extent along x (for the tube's second interface).
    pub fn reference(&self, dim: usize, box_x: Option<(f64, f64)>) -> anyhow::Result<Reference> {
        use simd_sph::exact::{noh::Noh, sedov::Sedov};
        Ok(match *self {
            ExactSpec::Tube(l, r, g) => {
                Reference::Tube(Tube::new(riemann_state(l), riemann_state(r), g, box_x)?)
            }
            ExactSpec::Sedov(e, rho, g) => Reference::Sedov(Sedov::new(dim, g, e, rho)?),
            ExactSpec::Noh(g) => Reference::Noh(Noh::new(dim, g, 1.0, 1.0)?),
        })
    }

    /// One summary line comparing the run with the exact solution: the
    /// shock tube's L1 density error over |x| < 0.4, the Sedov shock radius
    /// (peak of the radially averaged density, bins one initial particle
    /// spacing wide) against the exact one. None where there is nothing
    /// to say (Noh, t = 0) or the exact solution cannot be built.
    fn compare<T: Real, const D: usize>(&self, sim: &Simulation<T, D>) -> Option<String> {
        let p = &sim.particles;
        let t = sim.time;
        if t.is_nan() || t <= 0.0 || p.is_empty() {
            return None;
        }
        let f = |v: &[T]| v.iter().map(|x| x.to_f64()).collect::<Vec<f64>>();
        match *self {
            ExactSpec::Tube(l, r, g) => {
                let exact = simd_sph::exact::riemann::RiemannSolution::new(
                    riemann_state(l),
                    riemann_state(r),
                    g,
                )
                .ok()?;
                let x = f(&p.pos[0]);
                let rho = f(&p.rho);
                let mut sum = 0.0;
                let mut count = 0usize;
                for (&x, &rho) in x.iter().zip(&rho) {
                    if x.abs() < TUBE_WINDOW {
                        sum += (rho - exact.sample(x, 0.0, t).ok()?.rho).abs();
                        count += 1;
                    }
                }
                (count > 0).then(|| {
                    format!(
                        "density L1 error   {:.4e}   (mean |rho - rho_exact| over {count} \
                         particles in -{TUBE_WINDOW} < x < {TUBE_WINDOW}, exact Riemann solution)",
                        sum / count as f64
                    )
                })
            }
            ExactSpec::Sedov(e, rho0, g) => {
                let exact = simd_sph::exact::sedov::Sedov::new(D, g, e, rho0).ok()?;
                let r_exact = exact.shock_radius(t).ok()?;
                let d = &sim.domain;
                let centre: [f64; D] = std::array::from_fn(|k| {
                    if d.periodic[k] {
                        0.5 * (d.lo[k].to_f64() + d.hi[k].to_f64())
                    } else {
                        0.0
                    }
                });
                let radius: Vec<f64> = (0..p.len())
                    .map(|i| {
                        (0..D)
                            .map(|k| {
                                let c = T::from_f64(centre[k]);
                                d.separation(k, p.pos[k][i], c).to_f64().powi(2)
                            })
                            .sum::<f64>()
                            .sqrt()
                    })
                    .collect();
                let mass = p.mass.iter().map(|m| m.to_f64()).sum::<f64>() / p.len() as f64;
                let spacing = (mass / rho0).powf(1.0 / D as f64);
                let half_box = (0..D)
                    .filter(|&k| d.periodic[k])
                    .map(|k| 0.5 * d.length(k).to_f64())
                    .fold(f64::INFINITY, f64::min);
                let max = if half_box.is_finite() {
                    half_box
                } else {
                    radius.iter().copied().fold(0.0, f64::max)
                };
                let r = reference::density_peak_radius(&radius, &f(&p.rho), spacing, max)?;
                Some(format!(
                    "shock radius       {r:.4}   (exact {r_exact:.4}, relative error {:+.2}%; \
                     peak of the radially averaged density)",
                    100.0 * (r - r_exact) / r_exact
                ))
            }
            ExactSpec::Noh(_) => None,
        }
    }
}

fn exact_spec(args: &RunArgs, gamma: f64) -> Option<ExactSpec> {
    match args.problem? {
        Problem::Sod => Some(ExactSpec::Tube(
            state("left", &args.left, SOD_LEFT).ok()?,
            state("right", &args.right, SOD_RIGHT).ok()?,
            gamma,
        )),
        Problem::Sedov => Some(ExactSpec::Sedov(args.energy, 1.0, gamma)),
        Problem::Noh => Some(ExactSpec::Noh(gamma)),
        _ => None,
    }
}

/// The Gresho and KH figures (issue 13), from the set-up's particles: the
/// KH band is known by the ids of the particles that start in it.
fn accuracy_spec<T: Real, const D: usize>(
    args: &RunArgs,
    p: &simd_sph::Particles<T, D>,
) -> Option<Accuracy> {
    match args.problem? {
        Problem::Gresho => Some(Accuracy::Gresho),
        Problem::Kh => Accuracy::kh(p),
        _ => None,
    }
}
