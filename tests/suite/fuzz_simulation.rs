//! Property tests: `Simulation::new` and three `step`s on generated particle
//! sets in 1D, 2D and 3D, periodic and open, in f64 and f32: duplicates and
//! coincident particles, smoothing lengths from 1e-30 to 1e30 (or none, to
//! be estimated), mass ratios up to 1e40, zero and negative energies,
//! particles outside the box, 0 to 200 particles. The outcome must be `Ok`
//! or a named `simd_sph::Error`, never a panic (proptest catches it and
//! shrinks the input) or a hang (a watchdog aborts the run, printing the
//! input, if one case takes over `HANG` seconds). Sizes are kept small so
//! that a case takes milliseconds; the h iteration is bounded by
//! `Config::max_h_iterations` (default 100).
//!
//! CI runs `CASES` cases per property; for a longer local search set the
//! environment variable, e.g.
//! `PROPTEST_CASES=5000 cargo test --release --test suite fuzz_simulation::`.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, Once};
use std::time::{Duration, Instant};

use proptest::prelude::*;
use simd_sph::{Config, Domain, Error, Particles, Real, Simulation};

/// Cases per property in CI, unless `PROPTEST_CASES` says otherwise.
const CASES: u32 = 1000;
/// Seconds after which one case counts as a hang.
const HANG: u64 = 60;
/// Steps per case.
const STEPS: usize = 3;

fn config() -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(CASES);
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

// ---- watchdog ---------------------------------------------------------

static STARTED: Mutex<Vec<(u64, Instant, String)>> = Mutex::new(Vec::new());
static NEXT: AtomicU64 = AtomicU64::new(0);

fn watchdog() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        std::thread::spawn(|| loop {
            std::thread::sleep(Duration::from_secs(1));
            let running = STARTED.lock().unwrap_or_else(|e| e.into_inner());
            for (_, t, input) in running.iter() {
                if t.elapsed() > Duration::from_secs(HANG) {
                    eprintln!("fuzz_simulation: a case ran over {HANG} s (a hang): {input}");
                    std::process::abort();
                }
            }
        });
    });
}

/// Runs `f` under the watchdog.
fn watched<R>(input: &dyn std::fmt::Debug, f: impl FnOnce() -> R) -> R {
    watchdog();
    let key = NEXT.fetch_add(1, Ordering::Relaxed);
    STARTED.lock().unwrap_or_else(|e| e.into_inner()).push((
        key,
        Instant::now(),
        format!("{input:?}"),
    ));
    let r = f();
    STARTED
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .retain(|(k, _, _)| *k != key);
    r
}

// ---- generated input --------------------------------------------------

/// One particle; `copy` makes it a duplicate of the previous one (same
/// position, or everything the same); `far` moves it far out (open box
/// only: a periodic box keeps it inside).
#[derive(Clone, Debug)]
struct P {
    pos: [f64; 3],
    vel: [f64; 3],
    mass: f64,
    u: f64,
    h: f64,
    /// A smoothing length from 1e-30 to 1e30 (`Case::h_mode`).
    h_wide: f64,
    copy: u8,
    far: Option<f64>,
}

/// One bad value put into one particle's field (0-2 position, 3-5
/// velocity, 6 mass, 7 u, 8 h).
#[derive(Clone, Debug)]
struct Poison {
    index: usize,
    field: u8,
    value: f64,
}

#[derive(Clone, Debug)]
struct Case {
    periodic: bool,
    /// Periodic box [0, l) on every axis.
    l: f64,
    /// Whether h is given (else estimated by the library).
    with_h: bool,
    /// 0: h near the spacing; 1: each particle's h from 1e-30 to 1e30
    /// (`P::h_wide`); 2: every h the same, `h_same`.
    h_mode: u8,
    h_same: f64,
    /// Whether masses spread over 40 decades (`P::mass`), else all 1.
    mass_wide: bool,
    particles: Vec<P>,
    /// Most cases are valid input (if extreme) and reach the steps; some
    /// carry a bad value somewhere.
    poison: Option<Poison>,
}

/// log10-uniform magnitudes from 10^lo to 10^hi.
fn magnitude(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo..hi).prop_map(|e| 10f64.powf(e))
}

/// Inside [0, 1), with the edges and shared values often.
fn coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => 0.0..1.0f64,
        1 => Just(0.5),
        1 => Just(0.0),
        1 => prop::sample::select(vec![1e-300, 0.5 + 1e-15, 1.0 - 1e-16, 0.999_999]),
    ]
}

fn velocity() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => Just(0.0),
        4 => -1.0..1.0f64,
        1 => prop::sample::select(vec![1e10, -1e10, 1e30, 1e-30]),
    ]
}

/// Positive masses over 40 decades (ratios up to 1e40).
fn mass() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => Just(1.0),
        4 => magnitude(-20.0, 20.0),
        1 => prop::sample::select(vec![1e-20, 1e20]),
    ]
}

/// Positive energies over 40 decades (zero and negative ones, which the
/// library refuses: `Poison`).
fn energy() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => Just(1.0),
        1 => prop::sample::select(vec![1e-300, 1e-20, 1e20]),
        3 => magnitude(-20.0, 20.0),
    ]
}

/// Smoothing lengths near the spacing.
fn smoothing() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => magnitude(-1.5, -0.3),
        1 => prop::sample::select(vec![0.5, 0.499_999, 1e-3]),
    ]
}

/// Smoothing lengths from 1e-30 to 1e30.
fn smoothing_wide() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => magnitude(-30.0, 30.0),
        1 => prop::sample::select(vec![1e-30, 1e30]),
    ]
}

fn particle() -> impl Strategy<Value = P> {
    (
        [coordinate(), coordinate(), coordinate()],
        [velocity(), velocity(), velocity()],
        mass(),
        energy(),
        (smoothing(), smoothing_wide()),
        prop_oneof![6 => Just(0u8), 1 => Just(1u8), 1 => Just(2u8)],
        prop_oneof![
            12 => Just(None),
            1 => prop::sample::select(vec![1e3, -1e6, 1e15, 1e30, -1e30]).prop_map(Some),
        ],
    )
        .prop_map(|(pos, vel, mass, u, (h, h_wide), copy, far)| P {
            pos,
            vel,
            mass,
            u,
            h,
            h_wide,
            copy,
            far,
        })
}

fn poison() -> impl Strategy<Value = Poison> {
    (
        any::<usize>(),
        0u8..9,
        prop::sample::select(vec![
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -1.0,
            -1e-300,
            0.0,
            -0.0,
            1e300,
            -1e300,
            1.0,
            2.0,
            -0.5,
        ]),
    )
        .prop_map(|(index, field, value)| Poison {
            index,
            field,
            value,
        })
}

fn case() -> impl Strategy<Value = Case> {
    (
        any::<bool>(),
        prop_oneof![4 => Just(1.0), 1 => magnitude(-10.0, 10.0)],
        prop_oneof![3 => Just(true), 1 => Just(false)],
        (
            prop_oneof![3 => Just(0u8), 1 => Just(1u8), 1 => Just(2u8)],
            prop_oneof![
                2 => smoothing_wide(),
                1 => prop::sample::select(vec![1e-30, 1e30, 1e-3, 0.3]),
            ],
        ),
        prop_oneof![2 => Just(false), 1 => Just(true)],
        prop_oneof![
            3 => prop::collection::vec(particle(), 0..12),
            2 => prop::collection::vec(particle(), 12..64),
            1 => prop::collection::vec(particle(), 64..=200),
        ],
        prop_oneof![3 => Just(None), 1 => poison().prop_map(Some)],
    )
        .prop_map(
            |(periodic, l, with_h, (h_mode, h_same), mass_wide, particles, poison)| Case {
                periodic,
                l,
                with_h,
                h_mode,
                h_same,
                mass_wide,
                particles,
                poison,
            },
        )
}

// ---- the property -----------------------------------------------------

/// Builds the case's particles in `D` dimensions and precision `T`, runs
/// `Simulation::new` and `STEPS` steps; an error ends the case (it is a
/// named `Error`, by type). Returns the outcome for the tally.
fn run<T: Real, const D: usize>(c: &Case) -> Outcome {
    let n = c.particles.len();
    let mut ps: Vec<P> = Vec::with_capacity(n);
    for p in &c.particles {
        let mut q = p.clone();
        if let Some(prev) = ps.last() {
            match p.copy {
                1 => q.pos = prev.pos,
                2 => q = prev.clone(),
                _ => {}
            }
        }
        ps.push(q);
    }
    for p in &mut ps {
        match c.h_mode {
            1 => p.h = p.h_wide,
            2 => p.h = c.h_same,
            _ => {}
        }
        if !c.mass_wide {
            p.mass = 1.0;
        }
    }
    if !c.periodic {
        for p in &mut ps {
            if let Some(f) = p.far {
                p.pos[0] = f;
            }
        }
    }
    if let (Some(bad), false) = (&c.poison, ps.is_empty()) {
        let i = bad.index % ps.len();
        let p = &mut ps[i];
        match bad.field {
            0..=2 => p.pos[bad.field as usize] = bad.value,
            3..=5 => p.vel[bad.field as usize - 3] = bad.value,
            6 => p.mass = bad.value,
            7 => p.u = bad.value,
            _ => p.h = bad.value,
        }
    }
    let scale = if c.periodic { c.l } else { 1.0 };
    let t = |x: f64| T::from_f64(x);
    let pos: [Vec<T>; D] =
        std::array::from_fn(|k| ps.iter().map(|p| t(p.pos[k] * scale)).collect());
    let vel: [Vec<T>; D] = std::array::from_fn(|k| ps.iter().map(|p| t(p.vel[k])).collect());
    let mass = ps.iter().map(|p| t(p.mass)).collect();
    let u = ps.iter().map(|p| t(p.u)).collect();
    let h = if c.with_h {
        ps.iter().map(|p| t(p.h * scale)).collect()
    } else {
        Vec::new()
    };
    let outcome = |r: Result<(), Error>| match r {
        Ok(()) => Outcome::Ok,
        Err(e) => Outcome::Err(name(&e)),
    };
    let particles = match Particles::<T, D>::from_arrays(pos, vel, mass, u, h) {
        Ok(p) => p,
        Err(e) => return outcome(Err(e)),
    };
    let domain = if c.periodic {
        match Domain::periodic([t(0.0); D], [t(c.l); D]) {
            Ok(d) => d,
            Err(e) => return outcome(Err(e)),
        }
    } else {
        Domain::open()
    };
    let mut sim = match Simulation::new(particles, domain, Config::new(D, 5.0 / 3.0)) {
        Ok(s) => s,
        Err(e) => return outcome(Err(e)),
    };
    for _ in 0..STEPS {
        if let Err(e) = sim.step() {
            return outcome(Err(e));
        }
    }
    let p = &sim.particles;
    let finite = |v: &[T]| v.iter().all(|x| x.to_f64().is_finite());
    let state_finite = (0..D).all(|k| finite(&p.pos[k]) && finite(&p.vel[k]))
        && finite(&p.u)
        && finite(&p.h)
        && finite(&p.rho);
    if state_finite {
        Outcome::Ok
    } else {
        Outcome::OkNonFinite
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Outcome {
    Ok,
    /// `step` returned Ok but left a NaN or infinity in the state.
    OkNonFinite,
    Err(String),
}

fn name(e: &Error) -> String {
    let n = match e {
        Error::InvalidValue {
            field, expected, ..
        } => return format!("InvalidValue {field} {expected}"),
        Error::OutsideBox { .. } => "OutsideBox",
        Error::Empty => "Empty",
        Error::LengthMismatch { .. } => "LengthMismatch",
        Error::InvalidConfig { .. } => "InvalidConfig",
        Error::SupportTooLarge { .. } => "SupportTooLarge",
        Error::NotConverged { .. } => "NotConverged",
        Error::NonFinite { field, .. } => return format!("NonFinite {field}"),
        Error::OnRank { .. } => "OnRank",
    };
    n.to_string()
}

/// Outcome counts per property, printed at the end of each one (with
/// `--nocapture`) so a run says what the cases exercised.
struct Tally(Mutex<std::collections::BTreeMap<String, usize>>);

impl Tally {
    const fn new() -> Self {
        Tally(Mutex::new(std::collections::BTreeMap::new()))
    }
    fn add(&self, o: Outcome) {
        let key = match o {
            Outcome::Ok => "Ok".to_string(),
            Outcome::OkNonFinite => "Ok, non-finite state".to_string(),
            Outcome::Err(n) => format!("Err({n})"),
        };
        *self.0.lock().unwrap().entry(key).or_default() += 1;
    }
    fn print(&self, what: &str) {
        eprintln!("fuzz_simulation {what}: {:?}", self.0.lock().unwrap());
    }
}

fn check<T: Real, const D: usize>(c: &Case, tally: &Tally) -> Result<(), TestCaseError> {
    let o = watched(c, || run::<T, D>(c));
    tally.add(o);
    Ok(())
}

macro_rules! property {
    ($name:ident, $t:ty, $d:literal) => {
        #[test]
        fn $name() {
            static TALLY: Tally = Tally::new();
            let mut runner = proptest::test_runner::TestRunner::new(config());
            let r = runner.run(&case(), |c| check::<$t, $d>(&c, &TALLY));
            TALLY.print(stringify!($name));
            if let Err(e) = r {
                panic!("{e}");
            }
        }
    };
}

property!(simulation_1d_f64, f64, 1);
property!(simulation_2d_f64, f64, 2);
property!(simulation_3d_f64, f64, 3);
property!(simulation_1d_f32, f32, 1);
property!(simulation_2d_f32, f32, 2);
property!(simulation_3d_f32, f32, 3);
