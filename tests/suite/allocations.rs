//! Steady-state steps allocate nothing: every buffer a step needs is kept
//! between steps (cleared, not freed; grown only when the problem needs
//! more), so a long run does not churn the allocator.
//!
//! The counting allocator is process-wide, and a test running in parallel
//! would be counted too: so the one test here runs itself again in a fresh
//! process of this test binary, alone (`--exact`, one test thread), and
//! counts there. It is installed for the whole binary but counts nothing
//! until that test arms it. `ALLOC_BACKTRACE=1` prints where each counted
//! allocation comes from.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use simd_sph::ic::{self, Setup, SplitMix64};
use simd_sph::{Config, Real, Simulation};

/// Counts allocations (and reallocations) while `COUNTING` is set.
struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Set while printing a backtrace (which allocates itself).
    static TRACING: Cell<bool> = const { Cell::new(false) };
}

/// Counts one allocation; with `ALLOC_BACKTRACE` set, prints where it came from.
fn note() {
    if !COUNTING.load(Ordering::Relaxed) {
        return;
    }
    ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    if TRACE.load(Ordering::Relaxed) && !TRACING.with(|t| t.replace(true)) {
        eprintln!("{}", std::backtrace::Backtrace::force_capture());
        TRACING.with(|t| t.set(false));
    }
}

static TRACE: AtomicBool = AtomicBool::new(false);

// SAFETY: every call is forwarded unchanged to `System`; `note` only touches
// atomics and a const-initialised thread-local (it allocates only while
// tracing, guarded against re-entry).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller's contract, passed on.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller's contract, passed on.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: the caller's contract, passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract, passed on.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// What the measured steps did and allocated.
#[derive(Debug, Default)]
struct Measured {
    allocations: usize,
    h_iterations: usize,
    regrids: usize,
    /// Steps whose Morton sort reordered the particles.
    reorders: usize,
}

/// Shrinks h to 0.6 of itself in all but the top 5% of the box in x: the
/// cells are sized from the shrunk h (their 90% quantile), so the h that
/// grow back outgrow their cells' reach and the step relinks; the cells
/// change size from step to step, so the particles are re-sorted; the
/// particles left alone converge early and the rest iterate by gathers.
fn shrink_h<T: Real, const D: usize>(sim: &mut Simulation<T, D>) {
    let p = &mut sim.particles;
    let (lo, hi) = (sim.domain.lo[0], sim.domain.hi[0]);
    let cut = lo + (hi - lo) * T::from_f64(0.95);
    for (h, &x) in p.h.iter_mut().zip(&p.pos[0]) {
        if x < cut {
            *h *= T::from_f64(0.6);
        }
    }
}

/// Steps `warm_up` times, then `steps` more twice from the same state: once
/// to grow the buffers to what these steps need, then counted. So any
/// allocation counted is one a step makes anew every time (a flow that
/// grows needs more memory, which the first run takes).
///
/// Runs on a thread of its own: a thread that stepped a 1-thread
/// simulation is the worker of its own 1-thread pool from then on, and
/// rayon calls from it stay there instead of reaching the global pool.
fn measure<T: Real, const D: usize>(
    setup: &Setup<T, D>,
    simd: bool,
    threads: usize,
    warm_up: usize,
    steps: usize,
) -> Measured {
    std::thread::scope(|s| {
        s.spawn(|| {
            let mut config = Config::new(D, setup.gamma);
            config.simd = simd;
            config.threads = threads;
            let mut sim = Simulation::new(setup.particles.clone(), setup.domain, config).unwrap();
            for _ in 0..warm_up {
                shrink_h(&mut sim);
                sim.step().unwrap();
            }
            let saved = (sim.particles.clone(), sim.time, sim.steps, sim.next_dt);
            for _ in 0..steps {
                shrink_h(&mut sim);
                sim.step().unwrap();
            }
            let end = sim.particles.clone();
            (sim.particles, sim.time, sim.steps, sim.next_dt) = saved;
            let mut m = Measured::default();
            for _ in 0..steps {
                shrink_h(&mut sim);
                let ids = sim.particles.id.clone();
                ALLOCATIONS.store(0, Ordering::Relaxed);
                COUNTING.store(true, Ordering::SeqCst);
                let r = sim.step();
                COUNTING.store(false, Ordering::SeqCst);
                m.allocations += ALLOCATIONS.load(Ordering::Relaxed);
                r.unwrap();
                m.h_iterations += sim.stats.h_iterations;
                m.regrids += sim.stats.regrids;
                m.reorders += usize::from(ids != sim.particles.id);
            }
            assert!(sim.particles == end, "the replayed steps went elsewhere");
            m
        })
        .join()
        .unwrap()
    })
}

/// A periodic jittered box in random motion (particles cross cells, so the
/// sort reorders them).
fn moving_box<T: Real, const D: usize>(n: usize) -> Setup<T, D> {
    let mut s = ic::uniform::<T, D>(n, 1.0, 1.0, 0.3, 7).unwrap();
    let mut rng = SplitMix64(11);
    for v in s.particles.vel.iter_mut().flatten() {
        *v = T::from_f64(rng.uniform() - 0.5);
    }
    s
}

/// The 2D Sedov blast, 48 x 48 particles.
fn sedov<T: Real>() -> Setup<T, 2> {
    ic::sedov(48, 1.0, 1.0, 5.0 / 3.0).unwrap()
}

/// Measures `setup` on both paths, on one thread and in rayon's global
/// pool; returns what went wrong.
///
/// One thread (the caller's): no allocation at all. The global pool: each
/// step enters it once from outside, which queues a job in rayon's
/// injector, a list of blocks of 63 jobs, allocated as it fills (measured:
/// 16 allocations per 1000 `rayon::scope` calls). So at most one
/// allocation per 63 steps, however many particles and passes; everything
/// else, none.
fn check<T: Real, const D: usize>(name: &str, setup: Setup<T, D>) -> Vec<String> {
    assert!(
        setup.particles.len() >= 2048,
        "{name}: too small for the multi-threaded path"
    );
    let mut failures = Vec::new();
    for simd in [true, false] {
        let what = format!("{name} {}", if simd { "simd" } else { "scalar" });
        let steps = 20;
        let m = measure(&setup, simd, 1, 8, steps);
        println!("{what}, 1 thread, {steps} steps: {m:?}");
        if !(m.h_iterations > 0 && m.regrids > 0 && m.reorders > 0) {
            failures.push(format!(
                "{what}: the steps do not exercise gathers, relinks and the sort: {m:?}"
            ));
        }
        if m.allocations != 0 {
            failures.push(format!("{what}, 1 thread: {} allocations", m.allocations));
        }
        let steps = 32;
        let m = measure(&setup, simd, 0, 8, steps);
        println!("{what}, global pool, {steps} steps: {m:?}");
        if m.allocations > steps.div_ceil(63) {
            failures.push(format!(
                "{what}, global pool: {} allocations",
                m.allocations
            ));
        }
    }
    failures
}

/// Set in the child process that runs the test alone.
const ALONE: &str = "SIMD_SPH_ALLOCATIONS_ALONE";

#[test]
fn steady_state_steps_do_not_allocate() {
    if std::env::var_os(ALONE).is_none() {
        run_alone("allocations::steady_state_steps_do_not_allocate");
        return;
    }
    TRACE.store(
        std::env::var_os("ALLOC_BACKTRACE").is_some(),
        Ordering::Relaxed,
    );
    let mut failures = check::<f64, 2>("2D Sedov f64", sedov());
    failures.extend(check::<f32, 2>("2D Sedov f32", sedov()));
    failures.extend(check::<f64, 3>("3D moving box f64", moving_box(13)));
    failures.extend(check::<f32, 3>("3D moving box f32", moving_box(13)));
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Runs the test `name` of this binary in a child process, alone, and
/// passes on its output and its verdict.
fn run_alone(name: &str) {
    let out = std::process::Command::new(std::env::current_exe().expect("the test binary"))
        .args([name, "--exact", "--test-threads=1", "--nocapture"])
        .env(ALONE, "1")
        .output()
        .expect("the test binary runs again");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    println!("{stdout}");
    eprintln!("{stderr}");
    assert!(out.status.success(), "{name} failed in its own process");
    assert!(
        stdout.contains("1 passed"),
        "{name} did not run in its own process"
    );
}
