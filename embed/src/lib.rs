//! One simulation whose dimension (1, 2, 3) and precision (f32, f64) are
//! chosen at run time: the layer the C ABI (`capi/`) and the Python
//! package (`python/`) are thin wrappers of, so that both front ends take
//! the same options, refuse the same input with the same message and read
//! the same fields.
//!
//! Conventions at this boundary:
//! - every array is f64 whatever the precision inside, vectors row-major
//!   (particle i's x, y, z at `i * dim ..`);
//! - particles are in the caller's order: particle i of the arrays a
//!   simulation was made from is at index i of every field read back,
//!   although the library keeps them in Morton order (by their ids, which
//!   are 0..n);
//! - options are (name, text) pairs with the command line's names
//!   ([`simd_sph::options`]);
//! - h is the kernel's support radius.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use simd_sph::ic::{Lattice, State};
use simd_sph::problem::{self, Problem, ProblemOptions};
use simd_sph::{options, Config, Domain, Particles, Real, Simulation};

mod fields;

pub use fields::{FIELDS, WRITABLE};

/// The precision of the particle state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    /// 32-bit floats (twice the SIMD lanes; the command line's default).
    F32,
    /// 64-bit floats.
    F64,
}

impl FromStr for Precision {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s.trim() {
            "f32" | "float32" | "single" => Ok(Precision::F32),
            "f64" | "float64" | "double" => Ok(Precision::F64),
            _ => Err(Error::argument(format!(
                "precision {s:?}: expected f32 or f64"
            ))),
        }
    }
}

impl fmt::Display for Precision {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        })
    }
}

/// What kind of failure an error is; the C status codes (0 is success).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum ErrorKind {
    /// A bad argument of the call: a wrong length or shape, an unknown
    /// name, a null pointer, text that is not UTF-8.
    Argument = 1,
    /// The library refused the particles or the configuration (the message
    /// names the particle id, the field and the value).
    Input = 2,
    /// A step failed (a non-finite value, h not converging, ...); the
    /// simulation keeps the state before the step.
    Failed = 3,
    /// Reading or writing a file failed.
    Io = 4,
    /// A panic caught at the boundary: a bug in simd-sph.
    Internal = 5,
}

/// An error with the library's message.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    /// What kind of failure.
    pub kind: ErrorKind,
    /// What is wrong, in the library's words.
    pub message: String,
}

impl Error {
    fn new(kind: ErrorKind, message: impl Into<String>) -> Error {
        Error {
            kind,
            message: message.into(),
        }
    }

    /// A bad argument of the call.
    pub fn argument(message: impl Into<String>) -> Error {
        Error::new(ErrorKind::Argument, message)
    }

    fn input(e: simd_sph::Error) -> Error {
        Error::new(ErrorKind::Input, e.to_string())
    }

    fn failed(e: simd_sph::Error) -> Error {
        Error::new(ErrorKind::Failed, e.to_string())
    }

    fn io(e: impl fmt::Display) -> Error {
        Error::new(ErrorKind::Io, e.to_string())
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}

/// The result of every call.
pub type Result<T> = std::result::Result<T, Error>;

/// The caller's particles: `pos` and `vel` row-major with n * dim values,
/// the others n values.
#[derive(Debug, Clone, Copy)]
pub struct Arrays<'a> {
    /// Positions.
    pub pos: &'a [f64],
    /// Velocities.
    pub vel: &'a [f64],
    /// Masses.
    pub mass: &'a [f64],
    /// Specific internal energies.
    pub u: &'a [f64],
    /// Support radius per particle; None: estimated, then iterated to the
    /// neighbour target.
    pub h: Option<&'a [f64]>,
}

/// The box.
#[derive(Debug, Clone, Copy)]
pub enum Boundary<'a> {
    /// Open on every axis.
    Open,
    /// Periodic on every axis over [lo, hi) (dim values each).
    Periodic {
        /// Lower corner.
        lo: &'a [f64],
        /// Upper corner.
        hi: &'a [f64],
    },
}

/// Options as (name, text) pairs; see the crate docs.
pub type Options<'a> = [(&'a str, &'a str)];

/// The options of [`Sim::problem`] that shape the particles rather than the
/// scheme (`gamma` is both).
pub const PROBLEM_OPTIONS: [&str; 7] =
    ["n", "lattice", "energy", "seed", "jitter", "left", "right"];

/// Conserved quantities now.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Diagnostics {
    /// Time.
    pub time: f64,
    /// The last step (0 before the first).
    pub dt: f64,
    /// Steps taken (sub-steps with time bins).
    pub steps: u64,
    /// Particle-updates so far (N per global step).
    pub updates: u64,
    /// Total mass.
    pub mass: f64,
    /// Total momentum (unused axes 0).
    pub momentum: [f64; 3],
    /// Sum m |v|, the scale of momentum round-off.
    pub momentum_scale: f64,
    /// Kinetic energy.
    pub kinetic: f64,
    /// Thermal energy.
    pub thermal: f64,
    /// Kinetic plus thermal.
    pub total: f64,
}

/// A simulation of any dimension and precision.
enum Any {
    F32D1(Simulation<f32, 1>),
    F32D2(Simulation<f32, 2>),
    F32D3(Simulation<f32, 3>),
    F64D1(Simulation<f64, 1>),
    F64D2(Simulation<f64, 2>),
    F64D3(Simulation<f64, 3>),
}

/// Runs `$body` with `$s` bound to the typed simulation inside `$any`.
macro_rules! each {
    ($any:expr, $s:ident => $body:expr) => {
        match $any {
            Any::F32D1($s) => $body,
            Any::F32D2($s) => $body,
            Any::F32D3($s) => $body,
            Any::F64D1($s) => $body,
            Any::F64D2($s) => $body,
            Any::F64D3($s) => $body,
        }
    };
}

/// Calls generic `$f::<T, D>(args)` for a run-time `precision` and `dim`,
/// wrapping the typed simulation it returns.
macro_rules! typed {
    ($precision:expr, $dim:expr, $f:ident ( $($arg:expr),* )) => {
        match ($precision, $dim) {
            (Precision::F32, 1) => $f::<f32, 1>($($arg),*).map(Any::F32D1),
            (Precision::F32, 2) => $f::<f32, 2>($($arg),*).map(Any::F32D2),
            (Precision::F32, 3) => $f::<f32, 3>($($arg),*).map(Any::F32D3),
            (Precision::F64, 1) => $f::<f64, 1>($($arg),*).map(Any::F64D1),
            (Precision::F64, 2) => $f::<f64, 2>($($arg),*).map(Any::F64D2),
            (Precision::F64, 3) => $f::<f64, 3>($($arg),*).map(Any::F64D3),
            (_, d) => Err(Error::argument(format!("dimension {d}: must be 1, 2 or 3"))),
        }
    };
}

/// A running simulation.
pub struct Sim {
    any: Any,
    end_time: Option<f64>,
    /// The last step's length (0 before the first).
    last_dt: f64,
}

impl Sim {
    /// A simulation of the caller's particles, with `options` on top of the
    /// recommended scheme (`Config::new`, gamma 5/3). Forces at t = 0 are
    /// computed here, so bad input is refused here.
    pub fn from_arrays(
        dim: usize,
        precision: Precision,
        arrays: &Arrays,
        boundary: &Boundary,
        options: &Options,
    ) -> Result<Sim> {
        let any = typed!(precision, dim, from_arrays(arrays, boundary, options))?;
        Ok(Sim {
            any,
            end_time: None,
            last_dt: 0.0,
        })
    }

    /// A named problem (`sod`, `sedov`, `kh`, `gresho`, `noh`, `uniform`,
    /// as `simd-sph run` sets them up) with `options`: the problem's own
    /// ([`PROBLEM_OPTIONS`], and `gamma`) and any scheme option. Without a
    /// `timestep` option the blasts run on time bins, as on the command
    /// line.
    pub fn problem(name: &str, dim: usize, precision: Precision, options: &Options) -> Result<Sim> {
        let problem: Problem = name.parse().map_err(Error::input)?;
        let (shape, scheme) = split_problem_options(options)?;
        let mut end_time = None;
        let any = typed!(
            precision,
            dim,
            from_problem(problem, &shape, &scheme, &mut end_time)
        )?;
        Ok(Sim {
            any,
            end_time,
            last_dt: 0.0,
        })
    }

    /// The problem's customary end time (None for the caller's arrays).
    pub fn problem_end_time(&self) -> Option<f64> {
        self.end_time
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        each!(&self.any, s => dim_of(s))
    }

    /// Precision of the particle state.
    pub fn precision(&self) -> Precision {
        match self.any {
            Any::F32D1(_) | Any::F32D2(_) | Any::F32D3(_) => Precision::F32,
            _ => Precision::F64,
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        each!(&self.any, s => s.particles.len())
    }

    /// Never true (a simulation holds at least one particle).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Current time.
    pub fn time(&self) -> f64 {
        each!(&self.any, s => s.time)
    }

    /// Steps taken (sub-steps with time bins).
    pub fn steps(&self) -> u64 {
        each!(&self.any, s => s.steps)
    }

    /// Particle-updates so far.
    pub fn updates(&self) -> u64 {
        each!(&self.any, s => s.updates)
    }

    /// Whether every particle is at the current time (always with a global
    /// step; with bins at the end of a block). Fields can be written then.
    pub fn synchronised(&self) -> bool {
        each!(&self.any, s => s.block.is_none())
    }

    /// One step (a sub-step with time bins). On failure the simulation
    /// keeps its state before the step.
    pub fn step(&mut self) -> Result<()> {
        let dt = each!(&mut self.any, s => s.step().map(|d| d.dt).map_err(Error::failed))?;
        self.last_dt = dt;
        Ok(())
    }

    /// Steps until `t_end`; every particle is synchronised at t_end after.
    pub fn run_until(&mut self, t_end: f64) -> Result<()> {
        if !t_end.is_finite() {
            return Err(Error::argument(format!("t_end = {t_end}: must be finite")));
        }
        let mut dt = self.last_dt;
        let result = each!(&mut self.any, s => s.run_until(t_end, |_, d| {
            dt = d.dt;
            true
        }));
        self.last_dt = dt;
        result.map_err(Error::failed)
    }

    /// Conserved quantities now.
    pub fn diagnostics(&self) -> Diagnostics {
        let mut d = each!(&self.any, s => diagnostics_of(s));
        d.dt = self.last_dt;
        d
    }

    /// Every option name ([`simd_sph::options::NAMES`]).
    pub fn option_names() -> &'static [&'static str] {
        &options::NAMES
    }

    /// The current value of option `name`, as text.
    pub fn option(&self, name: &str) -> Result<String> {
        each!(&self.any, s => options::get(&s.config, name).map_err(map_option_error))
    }

    /// Sets option `name` between steps; it takes effect from the next
    /// step. Before the first step the forces at t = 0 are computed again
    /// with it, so the first step starts from them.
    pub fn set_option(&mut self, name: &str, value: &str) -> Result<()> {
        each!(&mut self.any, s => {
            let mut config = s.config.clone();
            options::set(&mut config, name, value).map_err(map_option_error)?;
            reconfigure(s, config)
        })
    }

    /// The names of the fields [`Sim::read_field`] knows.
    pub fn field_names() -> &'static [&'static str] {
        &FIELDS
    }

    /// Values per particle of field `name`: dim for vectors, else 1.
    pub fn field_width(&self, name: &str) -> Result<usize> {
        fields::width(name, self.dim())
    }

    /// Field `name` into `out` (n * width values) in the caller's order.
    /// Mid-block (bins) velocities and energies are the predicted values
    /// at the current time, as in the diagnostics.
    pub fn read_field(&self, name: &str, out: &mut [f64]) -> Result<()> {
        each!(&self.any, s => fields::read(s, name, out))
    }

    /// Field `name` as a new vector (n * width values).
    pub fn field(&self, name: &str) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.len() * self.field_width(name)?];
        self.read_field(name, &mut out)?;
        Ok(out)
    }

    /// Writes field `name` (one of [`WRITABLE`]) from `data` in the caller's
    /// order, between steps when every particle is synchronised; checked
    /// like the input at creation (on error nothing changes). The forces
    /// are those of the last step until the next computes them anew.
    pub fn write_field(&mut self, name: &str, data: &[f64]) -> Result<()> {
        each!(&mut self.any, s => fields::write(s, name, data))
    }

    /// SPH interpolation sum_b m_b/rho_b A_b W(|x - r_b|, h_b) of the
    /// scalar field `field` at the points (m * dim values, row-major).
    pub fn interpolate(&self, field: &str, points: &[f64]) -> Result<Vec<f64>> {
        each!(&self.any, s => fields::interpolate(s, field, points))
    }

    /// Writes a checkpoint that [`Sim::load_checkpoint`] (and `simd-sph
    /// resume`) continue bitwise. An external acceleration is not saved.
    pub fn save_checkpoint(&self, path: &Path) -> Result<()> {
        let settings = format!(
            "written by simd-sph-embed; problem end time {:?}\n",
            self.end_time
        );
        each!(&self.any, s => simd_sph_formats::checkpoint::save(path, s, &settings).map_err(Error::io))
    }

    /// Writes a snapshot of the particles now: `format` "csv", "vtk" or
    /// "hdf5" (the last with the cargo feature `hdf5`), or "" for the one
    /// the extension names (.csv, .vtu, .hdf5/.h5). Mid-block (bins) it
    /// holds the predicted velocities and energies, every particle's at the
    /// current time.
    pub fn write_snapshot(&self, path: &Path, format: &str) -> Result<()> {
        use simd_sph_formats::snapfile::{self, SnapFormat};
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        let chosen = match format.trim() {
            "" if snapfile::is_hdf5(path) => Some(SnapFormat::Hdf5),
            "" => match ext.as_deref() {
                Some("csv") => Some(SnapFormat::Csv),
                Some("vtu") => Some(SnapFormat::Vtk),
                _ => None,
            },
            name => SnapFormat::from_name(name),
        };
        let format = chosen.ok_or_else(|| {
            Error::argument(format!(
                "snapshot {}: format {format:?}: expected csv, vtk or hdf5 (or \"\" with a .csv, \
                 .vtu or .hdf5 file name)",
                path.display()
            ))
        })?;
        let snap = each!(&self.any, s => snapshot_of(s));
        format
            .write(path, &snap)
            .map_err(|e| Error::io(format!("{e:#}")))
    }

    /// A simulation from a checkpoint; its dimension and precision are the
    /// file's.
    pub fn load_checkpoint(path: &Path) -> Result<Sim> {
        use simd_sph_formats::checkpoint;
        let kind = checkpoint::kind(path).map_err(Error::io)?;
        let precision = match kind.value_bytes {
            4 => Precision::F32,
            8 => Precision::F64,
            b => {
                return Err(Error::io(format!(
                    "checkpoint {}: {b}-byte values",
                    path.display()
                )))
            }
        };
        let any = typed!(precision, kind.dim, load(path))?;
        let sim = Sim {
            any,
            end_time: None,
            last_dt: 0.0,
        };
        each!(&sim.any, s => check_ids(&s.particles).map_err(Error::input))?;
        Ok(sim)
    }
}

fn load<T: Real, const D: usize>(path: &Path) -> Result<Simulation<T, D>> {
    simd_sph_formats::checkpoint::load::<T, D>(path)
        .map(|(s, _)| s)
        .map_err(Error::io)
}

fn snapshot_of<T: Real, const D: usize>(
    s: &Simulation<T, D>,
) -> simd_sph_formats::snapshot::Snapshot {
    let gamma = s.config.eos.gamma();
    let p = &s.particles;
    let range = 0..p.len();
    let mut snap = if s.block.is_none() {
        simd_sph_formats::convert::to_snapshot_range(p, &s.domain, gamma, s.time, s.steps, range)
    } else {
        let mut now = p.clone();
        now.vel.clone_from(&p.vel_pred);
        now.u.clone_from(&p.u_pred);
        simd_sph_formats::convert::to_snapshot_range(&now, &s.domain, gamma, s.time, s.steps, range)
    };
    // HDF5 files name the kernel and write h in its SWIFT convention.
    snap.kernel = s.config.kernel;
    snap
}

fn dim_of<T: Real, const D: usize>(_: &Simulation<T, D>) -> usize {
    D
}

/// An unknown option name is the caller's mistake; a bad value the input's.
fn map_option_error(e: simd_sph::Error) -> Error {
    match &e {
        simd_sph::Error::InvalidConfig { name: "option", .. } => Error::argument(e.to_string()),
        _ => Error::input(e),
    }
}

fn apply_options(config: &mut Config, options: &Options) -> Result<()> {
    // In the order of options::NAMES: the kernel and the scheme first, as
    // they set options of their own.
    let mut sorted: Vec<(usize, &str, &str)> = Vec::with_capacity(options.len());
    for &(name, value) in options {
        let canonical = options::canonical(name)
            .ok_or_else(|| map_option_error(options::set(config, name, value).unwrap_err()))?;
        let rank = options::NAMES
            .iter()
            .position(|&n| n == canonical)
            .unwrap_or(0);
        sorted.push((rank, name, value));
    }
    sorted.sort_by_key(|o| o.0);
    for (_, name, value) in sorted {
        options::set(config, name, value).map_err(map_option_error)?;
    }
    Ok(())
}

fn from_arrays<T: Real, const D: usize>(
    a: &Arrays,
    boundary: &Boundary,
    options: &Options,
) -> Result<Simulation<T, D>> {
    let n = a.mass.len();
    let check = |name: &str, len: usize, want: usize| {
        if len == want {
            Ok(())
        } else {
            Err(Error::argument(format!(
                "{name}: {len} values for {n} particles in {D}D (expected {want})"
            )))
        }
    };
    check("pos", a.pos.len(), n * D)?;
    check("vel", a.vel.len(), n * D)?;
    check("u", a.u.len(), n)?;
    if let Some(h) = a.h {
        check("h", h.len(), n)?;
    }
    simd_sph::particles::check_count(n).map_err(Error::input)?;
    let column =
        |v: &[f64], k: usize| -> Vec<T> { (0..n).map(|i| T::from_f64(v[i * D + k])).collect() };
    let scalar = |v: &[f64]| -> Vec<T> { v.iter().map(|&x| T::from_f64(x)).collect() };
    let particles = Particles::from_arrays(
        std::array::from_fn(|k| column(a.pos, k)),
        std::array::from_fn(|k| column(a.vel, k)),
        scalar(a.mass),
        scalar(a.u),
        a.h.map(scalar).unwrap_or_default(),
    )
    .map_err(Error::input)?;
    let domain = match boundary {
        Boundary::Open => Domain::open(),
        Boundary::Periodic { lo, hi } => {
            check("box lo", lo.len(), D)?;
            check("box hi", hi.len(), D)?;
            Domain::periodic(
                std::array::from_fn(|k| T::from_f64(lo[k])),
                std::array::from_fn(|k| T::from_f64(hi[k])),
            )
            .map_err(Error::input)?
        }
    };
    let mut config = Config::new(D, 5.0 / 3.0);
    apply_options(&mut config, options)?;
    Simulation::new(particles, domain, config).map_err(Error::input)
}

/// The options of a problem: its shape (n, lattice, ..., gamma) and the
/// scheme's (gamma too, so the EOS follows the problem's gamma).
fn split_problem_options<'a>(
    options: &Options<'a>,
) -> Result<(ProblemOptions, Vec<(&'a str, &'a str)>)> {
    let mut shape = ProblemOptions::default();
    let mut scheme = Vec::new();
    let number = |name: &str, v: &str| -> Result<f64> {
        v.trim()
            .parse::<f64>()
            .map_err(|_| Error::input(invalid(name, v, "a number")))
    };
    let state = |name: &str, v: &str| -> Result<State> {
        let x: Vec<f64> = v
            .split(',')
            .map(|s| number(name, s))
            .collect::<Result<_>>()?;
        match x[..] {
            [rho, v, p] => Ok(State { rho, v, p }),
            _ => Err(Error::input(invalid(name, v, "rho,v,P (three numbers)"))),
        }
    };
    for &(name, value) in options {
        let v = value.trim();
        match name.trim().replace('-', "_").as_str() {
            "n" => {
                shape.n = Some(
                    v.parse()
                        .map_err(|_| Error::input(invalid("n", v, "a whole number")))?,
                )
            }
            "lattice" => {
                shape.lattice = Some(match v {
                    "square" => Lattice::Square,
                    "hex" | "hexagonal" => Lattice::Hexagonal,
                    "glass" => Lattice::Glass,
                    _ => return Err(Error::input(invalid("lattice", v, "square, hex or glass"))),
                })
            }
            "energy" => shape.energy = number("energy", v)?,
            "seed" => {
                shape.seed = v
                    .parse()
                    .map_err(|_| Error::input(invalid("seed", v, "a whole number")))?
            }
            "jitter" => shape.jitter = number("jitter", v)?,
            "left" => shape.left = state("left", v)?,
            "right" => shape.right = state("right", v)?,
            "gamma" => shape.gamma = Some(number("gamma", v)?),
            _ => scheme.push((name, value)),
        }
    }
    Ok((shape, scheme))
}

fn invalid(name: &str, value: &str, expected: &str) -> simd_sph::Error {
    simd_sph::Error::InvalidConfig {
        name: "problem option",
        value: format!("{name} = {value}"),
        reason: format!("expected {expected}"),
    }
}

fn from_problem<T: Real, const D: usize>(
    problem: Problem,
    shape: &ProblemOptions,
    scheme: &[(&str, &str)],
    end_time: &mut Option<f64>,
) -> Result<Simulation<T, D>> {
    let s = problem::setup::<T, D>(problem, shape).map_err(Error::input)?;
    let mut config = Config::new(D, s.gamma);
    if let Some(t) = problem.default_timestep() {
        config.timestep = t;
    }
    apply_options(&mut config, scheme)?;
    *end_time = Some(s.t_end);
    let sim = Simulation::new(s.particles, s.domain, config).map_err(Error::input)?;
    check_ids(&sim.particles).map_err(Error::input)?;
    Ok(sim)
}

/// Refuses ids that are not 0..n: the caller's order is the order of ids.
fn check_ids<T: Real, const D: usize>(p: &Particles<T, D>) -> simd_sph::Result<()> {
    let n = p.len();
    let mut seen = vec![false; n];
    for i in 0..n {
        let id = p.id[i];
        if id >= n as u64 || std::mem::replace(&mut seen[id as usize], true) {
            return Err(simd_sph::Error::InvalidValue {
                id,
                index: i,
                field: "id",
                value: id as f64,
                expected: "unique and below the number of particles (ids are the caller's order)",
            });
        }
    }
    Ok(())
}

fn diagnostics_of<T: Real, const D: usize>(s: &Simulation<T, D>) -> Diagnostics {
    let d = s.diagnostics();
    let mut momentum = [0.0; 3];
    momentum[..D].copy_from_slice(&d.momentum);
    Diagnostics {
        time: d.time,
        dt: d.dt,
        steps: s.steps,
        updates: s.updates,
        mass: d.mass,
        momentum,
        momentum_scale: d.momentum_scale,
        kinetic: d.kinetic,
        thermal: d.thermal,
        total: d.total,
    }
}

/// The simulation with a new config: before the first step made anew (the
/// forces at t = 0 with the new options), later restored from its state.
/// On error `s` is unchanged.
fn reconfigure<T: Real, const D: usize>(s: &mut Simulation<T, D>, config: Config) -> Result<()> {
    let external = s.external_acceleration().cloned();
    let mut particles = s.particles.clone();
    if let Some(e) = &external {
        // The rebuilt simulation adds it back when it is set again.
        fields::subtract_external(&mut particles, e);
    }
    let mut next = if s.steps == 0 {
        Simulation::new(particles, s.domain, config).map_err(Error::input)?
    } else {
        let mut r = Simulation::restore(particles, s.domain, config, s.time, s.steps, s.next_dt)
            .map_err(Error::input)?;
        r.set_block(s.block).map_err(Error::input)?;
        r.updates = s.updates;
        r
    };
    next.set_external_acceleration(external)
        .map_err(Error::input)?;
    *s = next;
    Ok(())
}
