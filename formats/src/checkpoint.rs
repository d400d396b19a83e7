//! Restart files: the complete state of a run at full precision, so that a
//! resumed run is bitwise identical to one that was never interrupted.
//!
//! Layout (little endian): magic `SIMDSPH-CKPT`, format version, precision
//! (4 or 8 bytes per value), dimension, the build record (a text block, see
//! [`Build`]; format 2 on, format 1 files have none), particle count, time, steps, next dt,
//! the configuration (format 3 on with the kernel, format 5 on with the
//! time stepping), format 5 on the run's particle-updates and time-bin
//! block, the box, a text block of run settings (key=value lines, for
//! `simd-sph resume`), then every particle field as raw values (format 5
//! on ending with the integer step ticks), then an FNV-1a 64 checksum of
//! everything before it. A checkpoint is
//! written to a temporary file and renamed over the old one, so a crash
//! while writing never destroys the previous checkpoint.

use std::fmt;
use std::path::{Path, PathBuf};

use simd_sph::timebins::{Block, TICKS};
use simd_sph::{
    AlphaSource, Config, DensityMethod, Domain, Eos, KernelKind, Particles, Real, Simulation,
    TimeStepping, ViscosityForm,
};

use crate::atomic;

const MAGIC: &[u8; 12] = b"SIMDSPH-CKPT";
/// Format 2 added the build record, format 3 the kernel (after the thread
/// count), format 4 the hydrodynamics options after it (viscosity form,
/// Balsara, alpha_min, alpha source, grad-h, conduction) and the particle
/// fields alpha and div_v at the end; format 5 the time stepping after
/// the conduction (global or bins, the limiter ratio: flag and value),
/// then the run's particle-updates and the time-bin block (flag, start,
/// length, tick), the particle fields omega and strength after div_v and
/// the integer fields step_begin and step_end after all the real ones.
/// Older files still load (with the cubic spline and the seed's scheme,
/// the only ones before; before 5 with a global step, see `load`).
const VERSION: u32 = 5;

/// Particle fields that formats before 4 do not hold (in the order of
/// `Particles::real_fields_mut`); they load as zero.
const FIELDS_SINCE_4: [&str; 2] = ["alpha", "div_v"];

/// Particle fields that formats before 5 do not hold, after
/// `FIELDS_SINCE_4`; they load as `Particles::zeros` makes them (omega 1,
/// strength 0). Format 4 files written by the builds between the time
/// bins' first commit (a741a1d) and format 5 do hold them (those builds
/// wrote every real field under format 4): read when present.
const FIELDS_SINCE_5: [&str; 2] = ["omega", "strength"];

/// What makes a run bitwise reproducible besides its state: the same
/// precision, lane width and fused multiply-add (lane sums and `mul_add`
/// round differently otherwise), and the same code (crate version).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Build {
    /// `f32` or `f64`.
    pub precision: String,
    /// Values per SIMD vector.
    pub lanes: usize,
    /// Compiled with the `fma` target feature.
    pub fma: bool,
    /// Compiled with the `avx512f` target feature.
    pub avx512f: bool,
    /// The simd-sph-formats crate version (the command line's too).
    pub version: String,
}

impl Build {
    /// This executable's build for precision T.
    pub fn current<T: Real>() -> Build {
        Build {
            precision: T::NAME.to_string(),
            lanes: <<T as Real>::Lanes as simd_sph::Num>::LANES,
            fma: cfg!(target_feature = "fma"),
            avx512f: cfg!(target_feature = "avx512f"),
            version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }

    /// The record as stored: `precision=f32 lanes=8 fma=1 avx512f=0 version=0.1.0`.
    fn parse(text: &str) -> Option<Build> {
        let mut b = Build {
            precision: String::new(),
            lanes: 0,
            fma: false,
            avx512f: false,
            version: String::new(),
        };
        let flag = |v: &str| match v {
            "0" => Some(false),
            "1" => Some(true),
            _ => None,
        };
        for kv in text.split_whitespace() {
            let (k, v) = kv.split_once('=')?;
            match k {
                "precision" => b.precision = v.to_string(),
                "lanes" => b.lanes = v.parse().ok()?,
                "fma" => b.fma = flag(v)?,
                "avx512f" => b.avx512f = flag(v)?,
                "version" => b.version = v.to_string(),
                // Newer writers may record more; it does not change these.
                _ => {}
            }
        }
        Some(b)
    }
}

impl fmt::Display for Build {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "precision={} lanes={} fma={} avx512f={} version={}",
            self.precision, self.lanes, self.fma as u8, self.avx512f as u8, self.version
        )
    }
}

/// What went wrong reading or writing a checkpoint; names the file and the part.
#[derive(Debug)]
pub struct CheckpointError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong.
    pub what: String,
}

impl fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "checkpoint {}: {}", self.path.display(), self.what)
    }
}

impl std::error::Error for CheckpointError {}

/// Precision and dimension of a checkpoint, read before its body so the
/// caller can pick the right `load::<T, D>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Kind {
    /// Bytes per value: 4 (f32) or 8 (f64).
    pub value_bytes: usize,
    /// Dimension.
    pub dim: usize,
}

fn fnv1a(bytes: &[u8]) -> u64 {
    // FNV-1a 64-bit (Fowler, Noll, Vo): offset basis and prime from the spec.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

struct Writer(Vec<u8>);

impl Writer {
    fn u32(&mut self, x: u32) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn u64(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn f64(&mut self, x: f64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn bytes(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.0.extend_from_slice(b);
    }
    fn values<T: Real>(&mut self, v: &[T]) {
        // Little-endian machines only (x86-64, aarch64): raw bytes of the values.
        self.bytes(bytemuck::cast_slice(v));
    }
}

struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
    path: &'a Path,
}

impl<'a> Reader<'a> {
    fn err(&self, what: impl Into<String>) -> CheckpointError {
        CheckpointError {
            path: self.path.to_path_buf(),
            what: what.into(),
        }
    }
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], CheckpointError> {
        if self.buf.len() - self.at < n {
            return Err(self.err(format!(
                "truncated: {what} needs {n} bytes at offset {}, file has {}",
                self.at,
                self.buf.len()
            )));
        }
        let s = &self.buf[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u32(&mut self, what: &str) -> Result<u32, CheckpointError> {
        Ok(u32::from_le_bytes(
            self.take(4, what)?.try_into().expect("4 bytes"),
        ))
    }
    fn u64(&mut self, what: &str) -> Result<u64, CheckpointError> {
        Ok(u64::from_le_bytes(
            self.take(8, what)?.try_into().expect("8 bytes"),
        ))
    }
    fn f64(&mut self, what: &str) -> Result<f64, CheckpointError> {
        Ok(f64::from_le_bytes(
            self.take(8, what)?.try_into().expect("8 bytes"),
        ))
    }
    fn bytes(&mut self, what: &str) -> Result<&'a [u8], CheckpointError> {
        let n = self.u64(what)? as usize;
        self.take(n, what)
    }
    fn values<T: Real>(&mut self, n: usize, what: &str) -> Result<Vec<T>, CheckpointError> {
        let b = self.bytes(what)?;
        let size = std::mem::size_of::<T>();
        if b.len() != n * size {
            return Err(self.err(format!(
                "field {what} has {} bytes, expected {} for {n} particles",
                b.len(),
                n * size
            )));
        }
        Ok(b.chunks_exact(size)
            .map(bytemuck::pod_read_unaligned)
            .collect())
    }
}

/// Writes the complete state of `sim` plus the run settings `settings`
/// (free text, e.g. key=value lines) atomically to `path`.
pub fn save<T: Real, const D: usize>(
    path: &Path,
    sim: &Simulation<T, D>,
    settings: &str,
) -> Result<(), CheckpointError> {
    let p = &sim.particles;
    let mut w = Writer(Vec::with_capacity(
        256 + p.len() * (3 * 8 + (19 + 4 * D) * std::mem::size_of::<T>()),
    ));
    w.0.extend_from_slice(MAGIC);
    w.u32(VERSION);
    w.u32(std::mem::size_of::<T>() as u32);
    w.u32(D as u32);
    w.bytes(Build::current::<T>().to_string().as_bytes());
    w.u64(p.len() as u64);
    w.f64(sim.time);
    w.u64(sim.steps);
    w.f64(sim.next_dt);
    let c = &sim.config;
    match c.eos {
        Eos::IdealGas { gamma } => {
            w.u32(0);
            w.f64(gamma);
        }
        Eos::Isothermal { sound_speed } => {
            w.u32(1);
            w.f64(sound_speed);
        }
    }
    for x in [
        c.alpha,
        c.beta,
        c.cfl,
        c.fixed_dt.unwrap_or(0.0),
        c.neighbours,
        c.h_tolerance,
    ] {
        w.f64(x);
    }
    w.u32(c.fixed_dt.is_some() as u32);
    w.u64(c.max_h_iterations as u64);
    w.u32(matches!(c.density, DensityMethod::Continuity) as u32);
    w.u32(c.simd as u32);
    w.u64(c.threads as u64);
    w.u32(c.kernel.tag());
    w.u32(match c.viscosity {
        ViscosityForm::Monaghan1992 => 0,
        ViscosityForm::SignalVelocity => 1,
    });
    w.u32(c.balsara as u32);
    w.u32(c.alpha_min.is_some() as u32);
    w.f64(c.alpha_min.unwrap_or(0.0));
    w.u32(match c.alpha_source {
        AlphaSource::Compression => 0,
        AlphaSource::CompressionRate => 1,
    });
    w.u32(c.grad_h as u32);
    w.f64(c.conduction);
    w.u32(match c.timestep {
        TimeStepping::Global => 0,
        TimeStepping::Bins => 1,
    });
    w.u32(c.max_step_ratio.is_some() as u32);
    w.f64(c.max_step_ratio.unwrap_or(0.0));
    w.u64(sim.updates);
    let block = sim.block.unwrap_or(Block {
        start: 0.0,
        len: 0.0,
        tick: 0,
    });
    w.u32(sim.block.is_some() as u32);
    w.f64(block.start);
    w.f64(block.len);
    w.u64(block.tick);
    for k in 0..D {
        w.f64(sim.domain.lo[k].to_f64());
        w.f64(sim.domain.hi[k].to_f64());
        w.u32(sim.domain.periodic[k] as u32);
    }
    w.bytes(settings.as_bytes());
    w.bytes(bytemuck::cast_slice(&p.id));
    let mut q = p.clone();
    for (_, field) in q.real_fields_mut() {
        w.values(field);
    }
    w.bytes(bytemuck::cast_slice(&p.step_begin));
    w.bytes(bytemuck::cast_slice(&p.step_end));
    let sum = fnv1a(&w.0);
    w.u64(sum);
    let err = |e: std::io::Error| CheckpointError {
        path: path.to_path_buf(),
        what: e.to_string(),
    };
    atomic::replace_with(path, err, |tmp| {
        std::fs::write(tmp, &w.0).map_err(|e| CheckpointError {
            path: path.to_path_buf(),
            what: e.to_string(),
        })
    })
}

/// Reads the precision and dimension of a checkpoint (and checks its integrity).
pub fn kind(path: &Path) -> Result<Kind, CheckpointError> {
    let buf = read_checked(path)?;
    let mut r = Reader {
        buf: &buf,
        at: MAGIC.len() + 4,
        path,
    };
    let value_bytes = r.u32("precision")? as usize;
    let dim = r.u32("dimension")? as usize;
    Ok(Kind { value_bytes, dim })
}

/// The build that wrote a checkpoint; None for format 1 files, which
/// predate the record.
pub fn build(path: &Path) -> Result<Option<Build>, CheckpointError> {
    let buf = read_checked(path)?;
    let mut r = Reader {
        buf: &buf,
        at: MAGIC.len() + 4,
        path,
    };
    r.u32("precision")?;
    r.u32("dimension")?;
    read_build(&mut r, version_of(&buf))
}

fn version_of(buf: &[u8]) -> u32 {
    u32::from_le_bytes(
        buf[MAGIC.len()..MAGIC.len() + 4]
            .try_into()
            .expect("4 bytes"),
    )
}

fn read_build(r: &mut Reader, version: u32) -> Result<Option<Build>, CheckpointError> {
    if version < 2 {
        return Ok(None);
    }
    let b = r.bytes("build record")?;
    let text = std::str::from_utf8(b).map_err(|_| r.err("build record is not UTF-8"))?;
    Build::parse(text)
        .map(Some)
        .ok_or_else(|| r.err(format!("malformed build record {text:?}")))
}

fn read_checked(path: &Path) -> Result<Vec<u8>, CheckpointError> {
    let buf = std::fs::read(path).map_err(|e| CheckpointError {
        path: path.to_path_buf(),
        what: e.to_string(),
    })?;
    let err = |what: String| CheckpointError {
        path: path.to_path_buf(),
        what,
    };
    if buf.len() < MAGIC.len() + 4 + 8 || &buf[..MAGIC.len()] != MAGIC {
        return Err(err(
            "not a simd-sph checkpoint (bad magic or too short)".into()
        ));
    }
    let version = version_of(&buf);
    if !(1..=VERSION).contains(&version) {
        return Err(err(format!(
            "format version {version}, this build reads versions 1 to {VERSION}"
        )));
    }
    let (body, tail) = buf.split_at(buf.len() - 8);
    let stored = u64::from_le_bytes(tail.try_into().expect("8 bytes"));
    if fnv1a(body) != stored {
        return Err(err(
            "checksum mismatch: the file is truncated or corrupted".into()
        ));
    }
    Ok(buf)
}

/// Reads a checkpoint of precision T and dimension D: the simulation, ready
/// to continue, and the run settings text.
pub fn load<T: Real, const D: usize>(
    path: &Path,
) -> Result<(Simulation<T, D>, String), CheckpointError> {
    let buf = read_checked(path)?;
    let body = &buf[..buf.len() - 8];
    let mut r = Reader {
        buf: body,
        at: MAGIC.len() + 4,
        path,
    };
    let vb = r.u32("precision")? as usize;
    let dim = r.u32("dimension")? as usize;
    if vb != std::mem::size_of::<T>() || dim != D {
        return Err(r.err(format!(
            "holds {dim}D f{} data, asked for {D}D {}",
            vb * 8,
            T::NAME
        )));
    }
    read_build(&mut r, version_of(&buf))?;
    let n = r.u64("particle count")? as usize;
    let time = r.f64("time")?;
    let steps = r.u64("steps")?;
    let next_dt = r.f64("next dt")?;
    let eos = match r.u32("equation of state")? {
        0 => Eos::IdealGas {
            gamma: r.f64("gamma")?,
        },
        1 => Eos::Isothermal {
            sound_speed: r.f64("sound speed")?,
        },
        k => return Err(r.err(format!("unknown equation of state tag {k}"))),
    };
    // The seed's scheme, not `Config::new`'s: it is what formats 1-3 ran
    // (they predate the options), and every later format stores each field.
    let mut c = Config::seed(D, 5.0 / 3.0);
    c.eos = eos;
    c.alpha = r.f64("alpha")?;
    c.beta = r.f64("beta")?;
    c.cfl = r.f64("cfl")?;
    let dt = r.f64("fixed dt")?;
    c.neighbours = r.f64("neighbours")?;
    c.h_tolerance = r.f64("h tolerance")?;
    c.fixed_dt = (r.u32("fixed dt flag")? == 1).then_some(dt);
    c.max_h_iterations = r.u64("max h iterations")? as usize;
    c.density = if r.u32("density method")? == 1 {
        DensityMethod::Continuity
    } else {
        DensityMethod::Summation
    };
    c.simd = r.u32("simd")? == 1;
    c.threads = r.u64("threads")? as usize;
    if version_of(&buf) >= 3 {
        let tag = r.u32("kernel")?;
        c.kernel =
            KernelKind::from_tag(tag).ok_or_else(|| r.err(format!("unknown kernel tag {tag}")))?;
    }
    if version_of(&buf) >= 4 {
        c.viscosity = match r.u32("viscosity form")? {
            0 => ViscosityForm::Monaghan1992,
            1 => ViscosityForm::SignalVelocity,
            k => return Err(r.err(format!("unknown viscosity form tag {k}"))),
        };
        c.balsara = r.u32("balsara")? == 1;
        let has_min = r.u32("alpha_min flag")? == 1;
        let alpha_min = r.f64("alpha_min")?;
        c.alpha_min = has_min.then_some(alpha_min);
        c.alpha_source = match r.u32("alpha source")? {
            0 => AlphaSource::Compression,
            1 => AlphaSource::CompressionRate,
            k => return Err(r.err(format!("unknown alpha source tag {k}"))),
        };
        c.grad_h = r.u32("grad-h")? == 1;
        c.conduction = r.f64("conduction")?;
    }
    // Before format 5 there were only global steps, and the limiter's
    // default then (not whatever `Config::new` says now).
    c.timestep = TimeStepping::Global;
    c.max_step_ratio = Some(4.0);
    let mut updates = None;
    let mut block = None;
    if version_of(&buf) >= 5 {
        c.timestep = match r.u32("time stepping")? {
            0 => TimeStepping::Global,
            1 => TimeStepping::Bins,
            k => return Err(r.err(format!("unknown time stepping tag {k}"))),
        };
        let has_ratio = r.u32("max step ratio flag")? == 1;
        let ratio = r.f64("max step ratio")?;
        c.max_step_ratio = has_ratio.then_some(ratio);
        updates = Some(r.u64("particle-updates")?);
        let has_block = r.u32("time-bin block flag")? == 1;
        let b = Block {
            start: r.f64("block start")?,
            len: r.f64("block length")?,
            tick: r.u64("block tick")?,
        };
        if has_block {
            if !(b.start.is_finite() && b.len.is_finite() && b.len > 0.0 && b.tick < TICKS) {
                return Err(r.err(format!(
                    "time-bin block start {} length {} tick {}: needs a finite start, a \
                     finite positive length and a tick below {TICKS}",
                    b.start, b.len, b.tick
                )));
            }
            // The time is the block's at its tick, to the bit (the
            // simulation sets it so).
            if b.time_at(b.tick) != time {
                return Err(r.err(format!(
                    "time {time} is not the time-bin block's at its tick ({})",
                    b.time_at(b.tick)
                )));
            }
            block = Some(b);
        }
    }
    let mut lo = [T::from_f64(0.0); D];
    let mut hi = [T::from_f64(0.0); D];
    let mut periodic = [false; D];
    for k in 0..D {
        lo[k] = T::from_f64(r.f64("box")?);
        hi[k] = T::from_f64(r.f64("box")?);
        periodic[k] = r.u32("box")? == 1;
    }
    let domain = Domain::new(lo, hi, periodic).map_err(|e| r.err(e.to_string()))?;
    let settings = String::from_utf8(r.bytes("run settings")?.to_vec())
        .map_err(|_| r.err("run settings are not UTF-8"))?;
    let ids = r.bytes("ids")?;
    // Not `8 * n`: a count of 2^61 or more wraps it to a small number.
    if ids.len() % 8 != 0 || ids.len() / 8 != n {
        return Err(r.err(format!(
            "ids have {} bytes, expected 8 for each of {n} particles",
            ids.len()
        )));
    }
    let mut p = Particles::<T, D>::zeros(n);
    p.id = ids
        .chunks_exact(8)
        .map(bytemuck::pod_read_unaligned)
        .collect();
    let version = version_of(&buf);
    for (name, field) in p.real_fields_mut() {
        let absent = (version < 4
            && (FIELDS_SINCE_4.contains(&name) || FIELDS_SINCE_5.contains(&name)))
            // A format 4 file of the builds that wrote them (see
            // FIELDS_SINCE_5) goes on; one of the builds before ends here.
            || (version == 4 && FIELDS_SINCE_5.contains(&name) && r.at == body.len());
        if !absent {
            *field = r.values(n, name)?;
        }
    }
    if version >= 5 {
        p.step_begin = ticks(&mut r, n, "step_begin")?;
        p.step_end = ticks(&mut r, n, "step_end")?;
    }
    if let Some(b) = block {
        // Every particle is inside a step of the block that has begun by
        // its tick and ends after it.
        let bad = (0..n).find(|&i| {
            !(p.step_begin[i] <= b.tick && b.tick < p.step_end[i] && p.step_end[i] <= TICKS)
        });
        if let Some(i) = bad {
            return Err(r.err(format!(
                "particle id {} has the step ticks {}..{}, which do not hold the block's tick \
                 {} (at most {TICKS})",
                p.id[i], p.step_begin[i], p.step_end[i], b.tick
            )));
        }
    }
    if r.at != body.len() {
        return Err(r.err(format!(
            "{} unexpected bytes after the particle data",
            body.len() - r.at
        )));
    }
    let mut sim = Simulation::restore(p, domain, c, time, steps, next_dt)
        .map_err(|e| r.err(e.to_string()))?;
    // Formats before 5 hold global steps only, N updates each.
    sim.updates = updates.unwrap_or_else(|| steps.saturating_mul(n as u64));
    sim.set_block(block).map_err(|e| r.err(e.to_string()))?;
    Ok((sim, settings))
}

/// `n` integer ticks of a particle field (format 5 on).
fn ticks(r: &mut Reader, n: usize, what: &str) -> Result<Vec<u64>, CheckpointError> {
    let b = r.bytes(what)?;
    if b.len() % 8 != 0 || b.len() / 8 != n {
        return Err(r.err(format!(
            "field {what} has {} bytes, expected 8 for each of {n} particles",
            b.len()
        )));
    }
    Ok(b.chunks_exact(8)
        .map(bytemuck::pod_read_unaligned)
        .collect())
}
