//! rayon's fork-join entry points behind one non-generic instance each.
//!
//! rayon compiles its whole job machinery (stack jobs, the cold and cross
//! paths into a pool, unwinding) once per closure type it is handed, and
//! every parallel loop of every simulation instance hands it new ones:
//! before this module more than a third of the library's LLVM IR was
//! rayon's, instantiated per call site (`cargo llvm-lines`). Here a
//! closure is run through `&mut dyn FnMut`, so that machinery is compiled
//! once; the price is one indirect call per task, which is nothing beside
//! a task's work. The results do not change: the same closures run in the
//! same tasks.

/// `rayon::join(a, b)`: runs `a` and `b`, potentially in parallel.
#[inline]
pub(crate) fn join<A: FnOnce() + Send, B: FnOnce() + Send>(a: A, b: B) {
    let (mut a, mut b) = (Some(a), Some(b));
    join_erased(&mut || once(&mut a), &mut || once(&mut b));
}

#[inline(never)]
fn join_erased(a: &mut (dyn FnMut() + Send), b: &mut (dyn FnMut() + Send)) {
    rayon::join(a, b);
}

/// Runs `f` where `run` puts it (a pool's `install`, a scope), through
/// one instance of `run`: returns `f`'s result.
#[inline]
pub(crate) fn erased<R: Send>(
    run: impl FnOnce(&mut (dyn FnMut() + Send)),
    f: impl FnOnce() -> R + Send,
) -> R {
    let mut f = Some(f);
    let mut r = None;
    run(&mut || r = Some(once(&mut f)));
    r.expect("the job ran")
}

/// Calls the closure in `f` (taken, so a second call is a bug).
#[inline(always)]
fn once<R>(f: &mut Option<impl FnOnce() -> R>) -> R {
    (f.take().expect("a job runs once"))()
}
