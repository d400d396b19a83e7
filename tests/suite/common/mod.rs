//! Shared support of the integration tests: approximate comparisons that
//! print the failing numbers, seeded random inputs and particle sets, and a
//! line format for the measured figures (`cargo test --release -- --nocapture`
//! shows them).
#![allow(dead_code)]

use simd_sph::ic::{lattice_points, Lattice, SplitMix64};
use simd_sph::{Domain, Particles, Real, Simulation};

mod exact;
pub use exact::{peak, radial_profile, Tube};

/// `|actual - expected| <= tol` (absolute), printing both numbers, their
/// difference and the tolerance when it fails; extra arguments are a
/// `format!` context.
#[macro_export]
macro_rules! assert_close {
    ($actual:expr, $expected:expr, $tol:expr $(,)?) => {
        $crate::assert_close!($actual, $expected, $tol, "")
    };
    ($actual:expr, $expected:expr, $tol:expr, $($ctx:tt)+) => {{
        let (a, e, t): (f64, f64, f64) = ($actual as f64, $expected as f64, $tol as f64);
        let d = (a - e).abs();
        assert!(
            d <= t,
            "assert_close failed: {} = {a:e}, expected {} = {e:e}, |diff| = {d:e} > tol {t:e} {}",
            stringify!($actual),
            stringify!($expected),
            format!($($ctx)+)
        );
    }};
}

/// `|actual - expected| <= tol |expected|` (relative), printing the numbers
/// when it fails.
#[macro_export]
macro_rules! assert_rel {
    ($actual:expr, $expected:expr, $tol:expr $(,)?) => {
        $crate::assert_rel!($actual, $expected, $tol, "")
    };
    ($actual:expr, $expected:expr, $tol:expr, $($ctx:tt)+) => {{
        let (a, e, t): (f64, f64, f64) = ($actual as f64, $expected as f64, $tol as f64);
        let d = (a - e).abs();
        assert!(
            d <= t * e.abs(),
            "assert_rel failed: {} = {a:e}, expected {} = {e:e}, relative diff = {:e} > tol {t:e} {}",
            stringify!($actual),
            stringify!($expected),
            d / e.abs(),
            format!($($ctx)+)
        );
    }};
}

/// Prints one measured figure in a fixed, greppable form:
/// `FIGURE <test>: <name> = <value>`.
pub fn figure(test: &str, name: &str, value: impl std::fmt::Display) {
    eprintln!("FIGURE {test}: {name} = {value}");
}

/// Uniform in `[a, b)`.
pub fn uniform(rng: &mut SplitMix64, a: f64, b: f64) -> f64 {
    a + (b - a) * rng.uniform()
}

/// `n` points uniformly at random in the box `[lo, hi)`.
pub fn random_points<const D: usize>(
    rng: &mut SplitMix64,
    n: usize,
    lo: [f64; D],
    hi: [f64; D],
) -> [Vec<f64>; D] {
    let mut pts: [Vec<f64>; D] = std::array::from_fn(|_| Vec::with_capacity(n));
    for _ in 0..n {
        for a in 0..D {
            let x = uniform(rng, lo[a], hi[a]);
            // Rounding can land on hi; keep the point inside [lo, hi).
            pts[a].push(if x < hi[a] { x } else { lo[a] });
        }
    }
    pts
}

/// `n` values uniformly at random in `[lo, hi)` (e.g. a spread of h).
pub fn random_values(rng: &mut SplitMix64, n: usize, lo: f64, hi: f64) -> Vec<f64> {
    (0..n).map(|_| uniform(rng, lo, hi)).collect()
}

/// Index of every id: `index_of[id] = i` where `ids[i] = id` (ids 0..n).
pub fn index_of(ids: &[u64]) -> Vec<usize> {
    let mut inv = vec![usize::MAX; ids.len()];
    for (i, &id) in ids.iter().enumerate() {
        inv[id as usize] = i;
    }
    inv
}

// Seeded particle sets and field comparisons (SIMD vs scalar, threads).

/// How the positions are laid out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Layout {
    /// Uniform random positions.
    Random,
    /// A square lattice with 10% jitter.
    Lattice,
}

/// `side` particles per axis in [0, 1)^D (periodic or open), random
/// velocities and energies (so forces and du/dt are far from zero),
/// masses within 20% of each other. Seeded: the same set every time.
pub fn particles<T: Real, const D: usize>(
    layout: Layout,
    side: usize,
    periodic: bool,
    seed: u64,
) -> (Particles<T, D>, Domain<T, D>) {
    let mut rng = SplitMix64(seed);
    let pts: [Vec<f64>; D] = match layout {
        Layout::Lattice => {
            lattice_points::<D>(Lattice::Square, side, [0.0; D], [1.0; D], 0.1, seed).unwrap()
        }
        Layout::Random => {
            let n = side.pow(D as u32);
            std::array::from_fn(|_| (0..n).map(|_| rng.uniform()).collect())
        }
    };
    let n = pts[0].len();
    let t = |x: f64| T::from_f64(x);
    let pos = std::array::from_fn(|k| pts[k].iter().map(|&x| t(x)).collect());
    let vel = std::array::from_fn(|_| (0..n).map(|_| t(rng.uniform() - 0.5)).collect());
    let m = 1.0 / n as f64;
    let mass = (0..n).map(|_| t(m * (0.8 + 0.4 * rng.uniform()))).collect();
    let u = (0..n).map(|_| t(0.5 + rng.uniform())).collect();
    let p = Particles::from_arrays(pos, vel, mass, u, Vec::new()).unwrap();
    let domain = if periodic {
        Domain::periodic([t(0.0); D], [t(1.0); D]).unwrap()
    } else {
        Domain::open()
    };
    (p, domain)
}

/// Largest |got - want| over the field, relative to the largest |want|;
/// panics naming the worst particle when it exceeds `tol`.
pub fn assert_close<T: Real>(what: &str, got: &[T], want: &[T], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: lengths differ");
    let scale = want.iter().map(|x| x.to_f64().abs()).fold(0.0, f64::max);
    let scale = if scale > 0.0 { scale } else { 1.0 };
    let (mut worst, mut at) = (0.0f64, 0);
    for i in 0..got.len() {
        let e = (got[i].to_f64() - want[i].to_f64()).abs() / scale;
        if e > worst || e.is_nan() {
            worst = e;
            at = i;
        }
    }
    assert!(
        worst <= tol,
        "{what}: particle {at}: got {} want {} (relative error {worst:e} of scale {scale:e} > {tol:e})",
        got[at],
        want[at]
    );
}

/// Precision-dependent tolerance: 1e-4 for f32, 1e-10 for f64.
pub fn tol<T: Real>() -> f64 {
    if T::EPSILON.to_f64() > 1e-10 {
        1e-4
    } else {
        1e-10
    }
}

/// Every field of `got` equals `want` bit for bit, the ids (the order) and
/// the step ticks too; names the first field and particle that differ.
pub fn assert_bitwise<T: Real, const D: usize>(
    what: &str,
    got: &Particles<T, D>,
    want: &Particles<T, D>,
) {
    assert_eq!(got.id, want.id, "{what}: ids (the order) differ");
    assert_eq!(
        got.step_begin, want.step_begin,
        "{what}: steps' beginnings differ"
    );
    assert_eq!(got.step_end, want.step_end, "{what}: steps' ends differ");
    let (mut g, mut w) = (got.clone(), want.clone());
    for ((name, a), (_, b)) in g.real_fields_mut().into_iter().zip(w.real_fields_mut()) {
        if let Some(i) = (0..a.len()).find(|&i| a[i].to_f64().to_bits() != b[i].to_f64().to_bits())
        {
            panic!(
                "{what}: field {name} of particle {i} (id {}): {} vs {}",
                got.id[i], a[i], b[i]
            );
        }
    }
}

/// A new simulation from `sim`'s particles and state (`Simulation::restore`,
/// as a resume from a checkpoint builds it; the block is not set).
pub fn restored<T: Real, const D: usize>(sim: &Simulation<T, D>) -> Simulation<T, D> {
    Simulation::restore(
        sim.particles.clone(),
        sim.domain,
        sim.config.clone(),
        sim.time,
        sim.steps,
        sim.next_dt,
    )
    .unwrap()
}
