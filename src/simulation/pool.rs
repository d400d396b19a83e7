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
