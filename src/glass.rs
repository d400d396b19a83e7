//! Glass initial conditions: particles relaxed to uniform SPH density with
//! no lattice order, made (as SWIFT's glass files are) by running the code
//! itself with damping, and cached on disk.
//!
//! **Start.** `n^D` points uniformly at random in cells of 2^D lattice
//! sites, as many points in each cell as it has sites ([`random_start`]):
//! exactly uniform on scales above two spacings (no density fluctuation
//! the size of the box for the relaxation to carry away), random below
//! (nothing of a lattice left for the relaxation to fall back into: a
//! start of one point per site relaxes back to the square lattice, with a
//! Bragg peak P ~ N/5).
//!
//! **Relaxation.** An isothermal gas (c = 1, P = rho) of equal masses in the
//! periodic unit cube, advanced by [`Simulation`] with the default neighbour
//! target and viscosity at Courant factor [`CFL`] = 0.3; after every step
//! the velocities are multiplied by [`DAMPING`] = 0.9; [`STEPS`] = 100
//! steps (dt and the distance to move both scale with h, so the count does
//! not grow with `n`). This leaves the pressure force in balance, which is
//! not uniform density: rms `|rho/<rho> - 1|` 0.6 %, max 2-3 % (more steps
//! do not lower it: 0.55 % after 400). So [`POLISH`] = 80 shifts follow,
//! each moving every particle down the SPH density gradient in the
//! difference form, which vanishes only at uniform density (dx = -beta h^2
//! grad rho / rho, [`BETA`] = 0.3; 0.5 is unstable).
//!
//! Measured (SPH density with the default neighbour targets; P(k) as in
//! tests/suite/glass.rs, mean about 1): 2D n = 32: rms 0.064 %, max 0.24 %, max
//! P(k) 20 (mean 0.96); 2D n = 128: rms 0.084 %, max 0.32 %, max P(k) 31
//! (mean 0.97, |k| up to 2 pi 160; a lattice has P = N = 16384 there); 3D
//! n = 16: rms 0.093 %, max 0.40 %; 3D n = 32: rms 0.092 %, max 0.41 %.
//!
//! The result depends only on (D, n, seed, [`VERSION`]): the simulation is
//! bitwise the same for any thread count, and positions are returned in the
//! order of particle id (the cell order of the start).
//!
//! **Cache.** [`glass`] keeps each glass in a file
//! `glass-v{VERSION}-{D}d-n{n}-s{seed}.bin` in [`cache_dir`]:
//! the one given to [`set_cache_dir`], else `$SIMD_SPH_CACHE` if set
//! (empty: no cache), else
//! `$XDG_CACHE_HOME/simd-sph`, else `$HOME/.cache/simd-sph`. The file holds
//! a header (magic, version, D, n, seed, count), the coordinates as
//! little-endian f64, and an FNV-1a checksum of everything before it; a
//! file of the wrong length, header or checksum, or with a coordinate
//! outside [0, 1), is ignored and rewritten. Files are written to a
//! temporary name and renamed, so a reader never sees half a file. When the
//! cache cannot be read or written the glass is simply computed.

use std::path::{Path, PathBuf};

use crate::config::Config;
use crate::domain::Domain;
use crate::eos::Eos;
use crate::error::{Error, Result};
use crate::ic::SplitMix64;
use crate::particles::Particles;
use crate::simulation::Simulation;

/// Version of the relaxation: bump it whenever the start, the parameters or
/// the code that computes a glass change its result, so stale cache files
/// are not used.
pub const VERSION: u32 = 1;

/// Damped relaxation steps (see the module documentation for the
/// measurements behind the numbers).
pub const STEPS: usize = 100;

/// Density-gradient shifts after the damped steps.
pub const POLISH: usize = 80;

/// Shift factor of the density-gradient shifts (0.5 is unstable in 2D).
pub const BETA: f64 = 0.3;

/// Velocity factor applied after every step.
pub const DAMPING: f64 = 0.9;

/// Courant factor of the relaxation.
pub const CFL: f64 = 0.3;

/// Smallest `n` per side: the support (about 2.4 spacings) must stay below
/// half the box.
pub const MIN_N: usize = 8;

/// Cell size of the random start, in mean spacings.
pub const START_CELL: usize = 2;

const MAGIC: &[u8; 8] = b"SPHGLASS";
const HEADER: usize = 8 + 4 + 4 + 8 + 8 + 8;

fn config_err(name: &'static str, value: impl ToString, reason: &str) -> Error {
    Error::InvalidConfig {
        name,
        value: value.to_string(),
        reason: reason.into(),
    }
}

fn check<const D: usize>(n: usize) -> Result<usize> {
    if !(1..=3).contains(&D) {
        return Err(config_err("dimension", D, "must be 1, 2 or 3"));
    }
    if n < MIN_N {
        return Err(config_err(
            "n",
            n,
            &format!("a glass needs at least {MIN_N} particles per side"),
        ));
    }
    let count = (n as f64).powi(D as i32);
    if count > crate::particles::MAX_PARTICLES as f64 {
        return Err(config_err("n", n, "too many particles for a glass"));
    }
    Ok(n.pow(D as u32))
}

/// `n^D` points, uniformly at random in cells of [`START_CELL`]^D lattice
/// sites (the last cell along an axis is narrower when `START_CELL` does
/// not divide `n`), each cell holding as many points as lattice sites
/// (seeded): random below the cell size, exactly uniform above it.
pub fn random_start<const D: usize>(n: usize, seed: u64) -> Result<[Vec<f64>; D]> {
    let count = check::<D>(n)?;
    let c = START_CELL;
    let mut rng = SplitMix64(seed);
    let mut pts: [Vec<f64>; D] = std::array::from_fn(|_| Vec::with_capacity(count));
    for l in 0..count {
        let mut r = l;
        for a in 0..D {
            let i = r % n;
            r /= n;
            let lo = i / c * c;
            let width = c.min(n - lo);
            let x = ((lo as f64 + width as f64 * rng.uniform()) / n as f64).min(1.0 - f64::EPSILON);
            pts[a].push(x);
        }
    }
    Ok(pts)
}

/// A glass of `n^D` points in the periodic unit cube `[0, 1)^D`, computed
/// now (no cache): the random start relaxed by [`STEPS`] damped steps,
/// then [`POLISH`] density-gradient shifts.
pub fn relax<const D: usize>(n: usize, seed: u64) -> Result<[Vec<f64>; D]> {
    relax_with::<D>(n, seed, STEPS, DAMPING, CFL, POLISH, BETA)
}

/// [`relax`] with explicit parameters (for measuring the relaxation).
#[doc(hidden)]
pub fn relax_with<const D: usize>(
    n: usize,
    seed: u64,
    steps: usize,
    damping: f64,
    cfl: f64,
    polish: usize,
    beta: f64,
) -> Result<[Vec<f64>; D]> {
    let start = random_start::<D>(n, seed)?;
    let mut sim = periodic_gas(&start, cfl)?;
    for _ in 0..steps {
        sim.step()?;
        for v in sim.particles.vel.iter_mut() {
            v.iter_mut().for_each(|x| *x *= damping);
        }
    }
    let mut p = sim.particles;
    for _ in 0..polish {
        p = shift(p, beta)?;
    }
    let mut out: [Vec<f64>; D] = std::array::from_fn(|_| vec![0.0; p.len()]);
    for i in 0..p.len() {
        for a in 0..D {
            out[a][p.id[i] as usize] = p.pos[a][i];
        }
    }
    Ok(out)
}

/// One shift of every particle down the SPH density gradient, in the
/// difference form (zero at uniform density, unlike the pressure force):
/// dx_a = -beta h_a^2 grad rho_a / rho_a, grad rho_a = sum_b m_b / rho_b
/// (rho_b - rho_a) grad_a W_ab(h_a), each step at most h_a / 20. Density
/// and h come from the code (a `Simulation` on the particles, h iterated
/// from the previous h).
fn shift<const D: usize>(p: Particles<f64, D>, beta: f64) -> Result<Particles<f64, D>> {
    let domain = Domain::periodic([0.0; D], [1.0; D])?;
    let sim = Simulation::new(p, domain, gas_config::<D>(CFL))?;
    let mut p = sim.particles;
    let ones = vec![1.0; p.len()];
    let (_, g_rho) = crate::interpolate::at_particles(&p, &domain, &p.rho)?;
    let (_, g_one) = crate::interpolate::at_particles(&p, &domain, &ones)?;
    for i in 0..p.len() {
        let h = p.h[i];
        for a in 0..D {
            let grad = g_rho[a][i] - p.rho[i] * g_one[a][i];
            let dx = (-beta * h * h * grad / p.rho[i]).clamp(-0.05 * h, 0.05 * h);
            p.pos[a][i] = domain.wrap(a, p.pos[a][i] + dx);
        }
    }
    Ok(p)
}

fn gas_config<const D: usize>(cfl: f64) -> Config {
    let mut config = Config::seed(D, 5.0 / 3.0);
    config.eos = Eos::Isothermal { sound_speed: 1.0 };
    config.cfl = cfl;
    config
}

/// An isothermal gas (c = 1) of equal masses at rest at the points, in the
/// periodic unit cube (densities, h and forces computed).
fn periodic_gas<const D: usize>(pts: &[Vec<f64>; D], cfl: f64) -> Result<Simulation<f64, D>> {
    let count = pts[0].len();
    if count == 0 {
        return Err(Error::Empty);
    }
    let mut p = Particles::<f64, D>::zeros(count);
    for a in 0..D {
        p.pos[a].copy_from_slice(&pts[a]);
    }
    p.mass.iter_mut().for_each(|m| *m = 1.0 / count as f64);
    p.u.iter_mut().for_each(|u| *u = 1.0);
    let domain = Domain::periodic([0.0; D], [1.0; D])?;
    Simulation::new(p, domain, gas_config::<D>(cfl))
}

/// The SPH summation density of equal masses at the points in the periodic
/// unit cube, as contrasts `rho/<rho> - 1`: (rms, largest absolute value).
pub fn density_contrast<const D: usize>(pts: &[Vec<f64>; D]) -> Result<(f64, f64)> {
    let sim = periodic_gas(pts, CFL)?;
    let rho = &sim.particles.rho;
    let mean = rho.iter().sum::<f64>() / rho.len() as f64;
    let (mut sum2, mut max) = (0.0f64, 0.0f64);
    for &r in rho {
        let d = r / mean - 1.0;
        sum2 += d * d;
        max = max.max(d.abs());
    }
    Ok(((sum2 / rho.len() as f64).sqrt(), max))
}

/// Every later [`cache_dir`] of this process returns `dir` (`None`: no
/// cache) instead of looking at the environment (tests use a directory of
/// their own this way, without changing the environment under running
/// threads).
pub fn set_cache_dir(dir: Option<PathBuf>) {
    *CACHE_OVERRIDE.lock().unwrap_or_else(|e| e.into_inner()) = Some(dir);
}

static CACHE_OVERRIDE: std::sync::Mutex<Option<Option<PathBuf>>> = std::sync::Mutex::new(None);

/// The cache directory: the one given to [`set_cache_dir`], else
/// `$SIMD_SPH_CACHE` (empty: none), else `$XDG_CACHE_HOME/simd-sph`, else
/// `$HOME/.cache/simd-sph`; `None` when none of these is set.
pub fn cache_dir() -> Option<PathBuf> {
    if let Some(dir) = CACHE_OVERRIDE
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clone()
    {
        return dir;
    }
    let var = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty());
    if let Some(v) = std::env::var_os("SIMD_SPH_CACHE") {
        return (!v.is_empty()).then(|| PathBuf::from(v));
    }
    if let Some(x) = var("XDG_CACHE_HOME") {
        return Some(PathBuf::from(x).join("simd-sph"));
    }
    var("HOME").map(|h| PathBuf::from(h).join(".cache").join("simd-sph"))
}

/// The cache file name of a glass.
pub fn cache_file_name<const D: usize>(n: usize, seed: u64) -> String {
    format!("glass-v{VERSION}-{D}d-n{n}-s{seed}.bin")
}

/// A glass of `n^D` points in the periodic unit cube, from the cache in
/// [`cache_dir`] when a valid file is there, else relaxed now and cached.
pub fn glass<const D: usize>(n: usize, seed: u64) -> Result<[Vec<f64>; D]> {
    glass_in::<D>(cache_dir().as_deref(), n, seed)
}

/// [`glass`] with the cache in `dir` (`None`: no cache).
pub fn glass_in<const D: usize>(dir: Option<&Path>, n: usize, seed: u64) -> Result<[Vec<f64>; D]> {
    let count = check::<D>(n)?;
    let Some(dir) = dir else {
        return relax::<D>(n, seed);
    };
    let path = dir.join(cache_file_name::<D>(n, seed));
    if let Ok(bytes) = std::fs::read(&path) {
        if let Some(pts) = decode::<D>(&bytes, n, seed, count) {
            return Ok(pts);
        }
    }
    let pts = relax::<D>(n, seed)?;
    // A cache that cannot be written only costs the next run the time.
    let _ = write_atomic(dir, &path, &encode(&pts, n, seed));
    Ok(pts)
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The cache file's bytes.
fn encode<const D: usize>(pts: &[Vec<f64>; D], n: usize, seed: u64) -> Vec<u8> {
    let count = pts[0].len();
    let mut b = Vec::with_capacity(HEADER + 8 * D * count + 8);
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&VERSION.to_le_bytes());
    b.extend_from_slice(&(D as u32).to_le_bytes());
    b.extend_from_slice(&(n as u64).to_le_bytes());
    b.extend_from_slice(&seed.to_le_bytes());
    b.extend_from_slice(&(count as u64).to_le_bytes());
    for axis in pts {
        for x in axis {
            b.extend_from_slice(&x.to_le_bytes());
        }
    }
    let sum = fnv1a(&b);
    b.extend_from_slice(&sum.to_le_bytes());
    b
}

/// The points of a cache file, or `None` unless every check passes.
fn decode<const D: usize>(b: &[u8], n: usize, seed: u64, count: usize) -> Option<[Vec<f64>; D]> {
    if b.len() != HEADER + 8 * D * count + 8 {
        return None;
    }
    let (body, tail) = b.split_at(b.len() - 8);
    if fnv1a(body).to_le_bytes() != tail {
        return None;
    }
    let u32_at = |o: usize| u32::from_le_bytes(body[o..o + 4].try_into().unwrap());
    let u64_at = |o: usize| u64::from_le_bytes(body[o..o + 8].try_into().unwrap());
    if &body[..8] != MAGIC
        || u32_at(8) != VERSION
        || u32_at(12) != D as u32
        || u64_at(16) != n as u64
        || u64_at(24) != seed
        || u64_at(32) != count as u64
    {
        return None;
    }
    let mut pts: [Vec<f64>; D] = std::array::from_fn(|_| Vec::with_capacity(count));
    for (i, c) in body[HEADER..].chunks_exact(8).enumerate() {
        let x = f64::from_le_bytes(c.try_into().unwrap());
        if !(0.0..1.0).contains(&x) {
            return None;
        }
        pts[i / count].push(x);
    }
    Some(pts)
}

/// Writes `bytes` to a temporary file in `dir`, then renames it to `path`.
fn write_atomic(dir: &Path, path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    std::fs::create_dir_all(dir)?;
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let tmp = path.with_extension(format!("tmp.{}.{nanos}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
