//! Glass initial conditions (src/glass.rs): uniform SPH density, no lattice
//! peak in the power spectrum, deterministic, and a cache that never
//! trusts a damaged file.

use std::path::PathBuf;
use std::sync::Once;

use simd_sph::glass;
use simd_sph::ic::{self, Lattice};

/// A cache directory of this test run (also the process's cache, for the
/// set-ups that go through `glass::glass`).
fn cache() -> PathBuf {
    static ONCE: Once = Once::new();
    let dir = std::env::temp_dir().join(format!("simd-sph-glass-test-{}", std::process::id()));
    ONCE.call_once(|| {
        let _ = std::fs::remove_dir_all(&dir);
        glass::set_cache_dir(Some(dir.clone()));
    });
    dir
}

/// max and mean of P(k) = |sum_j exp(i k . x_j)|^2 / N over the wave
/// vectors k = 2 pi m of the periodic unit square, 0 < |m| <= kmax, one of
/// each pair +-m.
fn spectrum(pts: &[Vec<f64>; 2], kmax: i64) -> (f64, f64) {
    let n = pts[0].len();
    let tau = std::f64::consts::TAU;
    let (mut max, mut sum, mut count) = (0.0f64, 0.0, 0usize);
    for my in 0..=kmax {
        for mx in -kmax..=kmax {
            if mx * mx + my * my > kmax * kmax || (my == 0 && mx <= 0) {
                continue;
            }
            let (mut re, mut im) = (0.0, 0.0);
            for j in 0..n {
                let ph = tau * (mx as f64 * pts[0][j] + my as f64 * pts[1][j]);
                re += ph.cos();
                im += ph.sin();
            }
            let p = (re * re + im * im) / n as f64;
            max = max.max(p);
            sum += p;
            count += 1;
        }
    }
    (max, sum / count as f64)
}

/// Positions of a set-up as f64 per axis, shifted into the unit square.
fn unit(pts: [Vec<f64>; 2], lo: f64) -> [Vec<f64>; 2] {
    pts.map(|v| v.into_iter().map(|x| (x - lo).rem_euclid(1.0)).collect())
}

/// The peak criterion: max P(k) over 30 times the mean.
const PEAK: f64 = 30.0;

#[test]
fn glass_density_is_uniform_within_one_percent() {
    // 2D n = 32: rms 0.064 %, max 0.24 %; 3D n = 12 (measured below).
    let g = glass::relax::<2>(32, 1).unwrap();
    let (rms, max) = glass::density_contrast(&g).unwrap();
    eprintln!("2D 32^2 glass: rho/<rho> - 1 rms {rms:.2e}, max {max:.2e}");
    assert!(max < 0.01 && rms < 0.002, "rms {rms}, max {max}");
    // The start it relaxed from is far from uniform.
    let (rms0, _) = glass::density_contrast(&glass::random_start::<2>(32, 1).unwrap()).unwrap();
    assert!(rms0 > 0.1, "start rms {rms0}");
    let g = glass::relax::<3>(12, 1).unwrap();
    let (rms, max) = glass::density_contrast(&g).unwrap();
    eprintln!("3D 12^3 glass: rho/<rho> - 1 rms {rms:.2e}, max {max:.2e}");
    assert!(max < 0.01 && rms < 0.002, "rms {rms}, max {max}");
}

#[test]
fn glass_power_spectrum_has_no_lattice_peak() {
    let n = 32;
    // Up to 1.25 n: past the square lattice's first reciprocal vectors
    // (|m| = n) and the hexagonal one's (|m| = 1.07 n).
    let kmax = (n + n / 4) as i64;
    let g = glass::relax::<2>(n, 1).unwrap();
    let (max, mean) = spectrum(&g, kmax);
    eprintln!("glass: max P {max:.2}, mean {mean:.3}");
    assert!(max < PEAK * mean, "glass: max P(k) {max} vs mean {mean}");
    // The same test finds the lattices (P = N at their reciprocal vectors),
    // also with the uniform box's jitter.
    for (kind, jitter) in [
        (Lattice::Square, 0.0),
        (Lattice::Hexagonal, 0.0),
        (Lattice::Square, 0.05),
    ] {
        let pts = ic::lattice_points::<2>(kind, n, [0.0; 2], [1.0; 2], jitter, 3).unwrap();
        let (max, mean) = spectrum(&pts, kmax);
        eprintln!("{kind:?} jitter {jitter}: max P {max:.1}, mean {mean:.3}");
        assert!(max > PEAK * mean, "{kind:?}: max P(k) {max} vs mean {mean}");
    }
}

#[test]
fn glass_is_deterministic_and_thread_independent() {
    // 48^2 = 2304 particles: above the size that always steps on one thread.
    let pool = |t: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap()
    };
    let one = pool(1).install(|| glass::relax::<2>(48, 5).unwrap());
    let two = pool(2).install(|| glass::relax::<2>(48, 5).unwrap());
    assert_eq!(one, two);
    let other = glass::relax::<2>(48, 6).unwrap();
    assert_ne!(one, other);
    for a in 0..2 {
        assert_eq!(one[a].len(), 48 * 48);
        assert!(one[a].iter().all(|x| (0.0..1.0).contains(x)));
    }
}

#[test]
fn glass_cache_is_reused_and_never_trusted_when_damaged() {
    let dir = cache().join("direct");
    let (n, seed) = (8, 2);
    let file = dir.join(glass::cache_file_name::<2>(n, seed));
    let fresh = glass::relax::<2>(n, seed).unwrap();
    assert_eq!(glass::glass_in::<2>(Some(&dir), n, seed).unwrap(), fresh);
    let good = std::fs::read(&file).unwrap();
    assert_eq!(good.len(), 40 + 2 * 8 * 64 + 8);
    // A valid file is what is returned (a planted, different but valid
    // glass proves the file is read, not recomputed).
    let planted = glass::glass_in::<2>(None, n, seed + 1).unwrap();
    let other = dir.join(glass::cache_file_name::<2>(n, seed + 1));
    glass::glass_in::<2>(Some(&dir), n, seed + 1).unwrap();
    let mut bytes = std::fs::read(&other).unwrap();
    // Re-label the seed-3 file as seed 2 with a fixed checksum: trusted.
    bytes[24..32].copy_from_slice(&seed.to_le_bytes());
    let body = bytes.len() - 8;
    let sum = fnv1a(&bytes[..body]);
    bytes[body..].copy_from_slice(&sum.to_le_bytes());
    std::fs::write(&file, &bytes).unwrap();
    assert_eq!(glass::glass_in::<2>(Some(&dir), n, seed).unwrap(), planted);
    // Damaged files: short, one flipped byte, empty, wrong header. Each is
    // ignored, the glass recomputed, and the file rewritten whole.
    let mut flipped = good.clone();
    flipped[100] ^= 1;
    let mut version = good.clone();
    version[8] ^= 1;
    for bad in [
        good[..good.len() - 8].to_vec(),
        flipped,
        Vec::new(),
        version,
    ] {
        std::fs::write(&file, &bad).unwrap();
        assert_eq!(glass::glass_in::<2>(Some(&dir), n, seed).unwrap(), fresh);
        assert_eq!(std::fs::read(&file).unwrap(), good);
    }
    // No temporary files left behind.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    // No cache directory at all: computed.
    assert_eq!(glass::glass_in::<2>(None, n, seed).unwrap(), fresh);
    assert!(glass::relax::<2>(glass::MIN_N - 1, 1).is_err());
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

#[test]
fn problems_on_glass() {
    let dir = cache();
    let n = 32;
    // Sedov: the glass shifted to [-0.5, 0.5)^2, all of the energy.
    let s = ic::sedov_with::<f64, 2>(n, 1.0, 1.0, 5.0 / 3.0, Lattice::Glass, 1).unwrap();
    let p = &s.particles;
    assert_eq!(p.len(), n * n);
    let g = glass::glass::<2>(n, 1).unwrap();
    assert!(dir.join(glass::cache_file_name::<2>(n, 1)).exists());
    assert!((unit([p.pos[0].clone(), p.pos[1].clone()], -0.5)[0][7] - g[0][7]).abs() < 1e-12);
    let e: f64 = (0..p.len()).map(|i| p.mass[i] * p.u[i]).sum();
    assert!((e - 1.0).abs() < 1e-4, "{e}");
    // Gresho and Noh on the same glass, scaled.
    let s = ic::gresho_with::<f64>(n, Lattice::Glass, 1).unwrap();
    assert_eq!(s.particles.len(), n * n);
    let s = ic::noh_with::<f64, 2>(n, Lattice::Glass, 1).unwrap();
    assert_eq!(s.particles.len(), n * n);
    assert!((s.particles.pos[0][5] - (2.0 * g[0][5] - 1.0)).abs() < 1e-12);
    // Kelvin-Helmholtz: each region cut from its own glass; equal masses
    // to within the cut's count noise, every particle in the box.
    let s = ic::kelvin_helmholtz_with::<f64>(n, Lattice::Glass, 1).unwrap();
    let p = &s.particles;
    let (mut m_out, mut m_in) = (0.0, 0.0);
    for i in 0..p.len() {
        let y = p.pos[1][i];
        assert!((0.0..1.0).contains(&y) && (0.0..1.0).contains(&p.pos[0][i]));
        if p.vel[0][i] > 0.0 {
            m_in = p.mass[i];
            assert!((0.25..0.75).contains(&y), "band particle at y = {y}");
        } else {
            m_out = p.mass[i];
            assert!(!(0.25..0.75).contains(&y), "outer particle at y = {y}");
        }
    }
    assert!((m_in / m_out - 1.0).abs() < 0.03, "{m_in} vs {m_out}");
    let total: f64 = p.mass.iter().sum();
    assert!((total - 1.5).abs() < 1e-12, "{total}");
    // The defaults are the lattices they were.
    let a = ic::kelvin_helmholtz::<f64>(n).unwrap();
    let b = ic::kelvin_helmholtz_with::<f64>(n, Lattice::Square, 9).unwrap();
    assert_eq!(a.particles, b.particles);
}

/// The two glasses meet at y = 0.25 and 0.75 without gaps or pile-ups:
/// the SPH density near the interfaces stays within 10 % of the two
/// densities' range (measured, n = 32: glass [0.958, 2.132]; the square
/// lattices [1.000, 2.000]; in the bulk the glass is within 0.64 %). Two
/// independent glasses cut at a line are not relaxed against each other,
/// so particles of the two sides come closer than the spacing in places.
#[test]
fn kelvin_helmholtz_glass_interfaces_have_no_gaps() {
    cache();
    for lattice in [Lattice::Square, Lattice::Glass] {
        let s = ic::kelvin_helmholtz_with::<f64>(32, lattice, 1).unwrap();
        let cfg = simd_sph::Config::new(2, s.gamma);
        let sim = simd_sph::Simulation::new(s.particles, s.domain, cfg).unwrap();
        let p = &sim.particles;
        let (mut bulk, mut edge) = (0.0f64, (f64::INFINITY, 0.0f64));
        for i in 0..p.len() {
            let y = p.pos[1][i];
            let d = (y - 0.25).abs().min((y - 0.75).abs());
            let target = if (0.25..0.75).contains(&y) { 2.0 } else { 1.0 };
            if d > 0.1 {
                bulk = bulk.max((p.rho[i] / target - 1.0).abs());
            } else {
                edge = (edge.0.min(p.rho[i]), edge.1.max(p.rho[i]));
            }
        }
        eprintln!("{lattice:?}: bulk max |rho/rho0 - 1| {bulk:.4}, near the interfaces rho in [{:.3}, {:.3}]", edge.0, edge.1);
        assert!(bulk < 0.02, "{lattice:?}: {bulk}");
        assert!(edge.0 > 0.9 && edge.1 < 2.2, "{lattice:?}: {edge:?}");
    }
}
