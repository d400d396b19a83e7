//! Where a simulation's parallel loops run: its thread pool (rayon's
//! global one, one of its own, or the caller's thread) and `in_pool`,
//! which every parallel loop of the step goes through. Apart from the
//! physics because it is about threads only: the results are the same
//! for any pool.

use crate::config::Config;
use crate::error::{Error, Result};

/// Where the parallel loops of a simulation run.
pub(super) enum Pool {
    /// rayon's global pool (`threads = 0`).
    Global,
    /// The simulation's own pool of `threads >= 2` workers.
    Own(rayon::ThreadPool),
    /// One thread, the caller's own: no hand-off to a worker and back per
    /// pass or step (see [`caller_pool`]).
    Caller,
    /// Already inside the step's pool (`advance`): run where we are, and
    /// the parallel loops use the pool of the current thread.
    Inline,
}

thread_local! {
    /// Per thread, a one-worker rayon pool whose worker is that thread
    /// itself, so `install` runs inline: a 1-thread simulation pays no
    /// synchronisation. Built on first use; where the thread cannot join a
    /// pool of its own (it already is a rayon worker), an ordinary
    /// one-thread pool instead.
    static CALLER_POOL: rayon::ThreadPool = {
        let joined = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .use_current_thread()
            .build();
        JOINED_CALLER_POOL.with(|j| j.set(joined.is_ok()));
        joined
            .or_else(|_| rayon::ThreadPoolBuilder::new().num_threads(1).build())
            .expect("cannot start a one-thread rayon pool")
    };

    /// Whether this thread became the worker of its `CALLER_POOL`: from then
    /// on rayon sees it as a worker of that one-thread pool, and
    /// `rayon::scope` would run a `threads = 0` simulation there, on one
    /// thread.
    static JOINED_CALLER_POOL: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// The stand-in for rayon's global pool on threads that joined their
/// `CALLER_POOL` (rayon offers no handle to install into its global pool
/// from another pool's worker): as many threads as the global pool.
static GLOBAL_STAND_IN: std::sync::OnceLock<rayon::ThreadPool> = std::sync::OnceLock::new();

/// Runs `f` in `pool` (nested calls inside it run inline).
pub(super) fn in_pool<R: Send>(pool: &Pool, f: impl FnOnce() -> R + Send) -> R {
    crate::parallel::erased(|job| run_in(pool, job), f)
}

/// [`in_pool`] for a job run once, compiled once (see `crate::parallel`).
#[inline(never)]
fn run_in(pool: &Pool, job: &mut (dyn FnMut() + Send)) {
    match pool {
        // On one of the global pool's workers (scope moves `job` there when
        // called from outside; inside, it runs `job` where it is).
        Pool::Global if JOINED_CALLER_POOL.with(|j| j.get()) && !inside_stand_in() => {
            GLOBAL_STAND_IN
                .get_or_init(|| {
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(
                            rayon::current_num_threads()
                                .max(std::thread::available_parallelism().map_or(1, |n| n.get())),
                        )
                        .build()
                        .expect("cannot start the thread pool")
                })
                .install(job)
        }
        Pool::Global => rayon::scope(|_| job()),
        Pool::Inline => job(),
        Pool::Own(p) => p.install(job),
        Pool::Caller => CALLER_POOL.with(|p| p.install(job)),
    }
}

/// Runs `f` (a step, inside the simulation's own pool) while the pool's
/// second worker stays awake for it: a task that steals and runs the
/// step's jobs until `f` returns, instead of rayon's idle worker, which
/// goes to sleep within some 30 us without work and then has to be woken
/// for the next parallel loop. A sub-step runs dozens of loops with short
/// serial stretches between them, and on these VMs a wake-up costs tens
/// of microseconds (README job, 2 threads, medians of 5 alternating runs:
/// 1.59 s asleep, 1.38 s awake). Between polls the task yields the core,
/// so a busy machine (more threads than cores) loses nothing to it. The
/// same jobs run, only sooner: the results do not change.
pub(super) fn with_worker_awake<R: Send>(pool: &Pool, f: impl FnOnce() -> R + Send) -> R {
    use std::sync::atomic::{AtomicBool, Ordering};
    if !matches!(pool, Pool::Own(_)) || rayon::current_num_threads() < 2 {
        return f();
    }
    let done = AtomicBool::new(false);
    let mut out = None;
    // The waiting task is the oldest job on this worker's deque, so the
    // other worker takes it first, and then the step's jobs behind it.
    crate::parallel::join(
        || {
            // Set when the step ends, also by a panic (the join waits for
            // the waiting task before it passes the panic on).
            struct Ended<'a>(&'a AtomicBool);
            impl Drop for Ended<'_> {
                fn drop(&mut self) {
                    self.0.store(true, Ordering::Release);
                }
            }
            let _ended = Ended(&done);
            out = Some(f());
        },
        || {
            while !done.load(Ordering::Acquire) {
                if rayon::yield_now() != Some(rayon::Yield::Executed) {
                    std::thread::yield_now();
                }
            }
        },
    );
    out.expect("the step ran")
}

/// Whether the current thread is a worker of [`GLOBAL_STAND_IN`] (nested
/// loops there run inline).
fn inside_stand_in() -> bool {
    GLOBAL_STAND_IN
        .get()
        .is_some_and(|p| p.current_thread_index().is_some())
}

/// The pool for `config.threads`: rayon's global one for 0, the caller's
/// thread for 1, a pool of its own otherwise.
pub(super) fn thread_pool(config: &Config) -> Result<Pool> {
    match config.threads {
        0 => Ok(Pool::Global),
        1 => Ok(Pool::Caller),
        n => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map(Pool::Own)
            .map_err(|e| Error::InvalidConfig {
                name: "threads",
                value: n.to_string(),
                reason: format!("cannot start the thread pool: {e}"),
            }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A step run with the second worker awake gets the same answer from
    /// its parallel loops, nested or not, as without it, and returns:
    /// the waiting task ends with the step (no deadlock when the step's
    /// own worker takes the task back, as it does when nothing was
    /// stolen), on a pool of two and of three.
    #[test]
    fn a_step_with_the_worker_awake_runs_its_loops() {
        use rayon::prelude::*;
        for threads in [2, 3] {
            let pool = Pool::Own(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap(),
            );
            let sums = |n: u64| -> (u64, u64) {
                let flat = (0..n).into_par_iter().map(|i| i * i).sum();
                let nested = (0..n / 100)
                    .into_par_iter()
                    .map(|j| (0..100).into_par_iter().map(|i| j * 100 + i).sum::<u64>())
                    .sum();
                (flat, nested)
            };
            for n in [0, 1, 1000, 100_000] {
                let plain = in_pool(&pool, || sums(n));
                let awake = in_pool(&pool, || with_worker_awake(&pool, || sums(n)));
                assert_eq!(awake, plain, "{n} terms on {threads} threads");
                assert_eq!(plain.0, (0..n).map(|i| i * i).sum::<u64>());
            }
            // Nothing to steal: the step returns all the same.
            assert_eq!(in_pool(&pool, || with_worker_awake(&pool, || 7)), 7);
        }
        // Outside an own pool the step just runs.
        assert_eq!(with_worker_awake(&Pool::Caller, || 3), 3);
    }

    /// A step that panics with the worker awake passes the panic on (the
    /// waiting task ends with it: no hang), and the pool runs steps after.
    #[test]
    fn a_panicking_step_ends_the_wait() {
        let pool = Pool::Own(
            rayon::ThreadPoolBuilder::new()
                .num_threads(2)
                .build()
                .unwrap(),
        );
        let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            in_pool(&pool, || {
                with_worker_awake(&pool, || -> u32 { panic!("a failed step") })
            })
        }));
        assert!(caught.is_err());
        assert_eq!(in_pool(&pool, || with_worker_awake(&pool, || 5)), 5);
    }

    /// A thread that stepped a `threads = 1` simulation (and so became the
    /// worker of its one-thread pool) still runs a `threads = 0` one with
    /// the global pool's parallelism, not on its one thread.
    #[test]
    fn global_pool_after_the_callers_pool() {
        let global = std::thread::spawn(|| in_pool(&Pool::Global, rayon::current_num_threads))
            .join()
            .unwrap();
        let after = std::thread::spawn(|| {
            assert_eq!(in_pool(&Pool::Caller, rayon::current_num_threads), 1);
            in_pool(&Pool::Global, rayon::current_num_threads)
        })
        .join()
        .unwrap();
        assert_eq!(after, global);
    }
}
