//! Individual time steps in power-of-two bins.
//!
//! Time runs in blocks. A block starts where every particle is
//! synchronised (the start of the run, or the end of the previous block)
//! and is [`TICKS`] ticks long; every particle's step is a power-of-two
//! number of ticks, so a block of length L holds steps of L, L/2, L/4, ...
//! A particle's step begins at a multiple of its length (a step may only
//! grow where the hierarchy allows it, [`longest_from`]), so at the end of
//! the block every particle has finished its last step and the block ends
//! synchronised again.
//!
//! The integrator with bins is kick-drift-kick (docs/ARCHITECTURE.md): at
//! the start of a particle's step v and u get half a kick with the
//! acceleration and du/dt of that instant, every particle drifts with that
//! half-kicked v through its step, and at the end of its step the new
//! forces give the closing half kick. Between, its v and u at the current
//! time are predicted (`vel_pred`, `u_pred`) for its neighbours' forces.
//!
//! The limiter (Saitoh and Makino 2009): at the end of its step a particle
//! takes no step longer than `ratio` times the shortest step among its
//! neighbours, and a neighbour in the middle of a step longer than `ratio`
//! times the new one is woken up: its step is cut to end at the first
//! tick on the time line of steps `ratio` times the new one, with the half
//! kick it received for the part it will not run taken back (Durier and
//! Dalla Vecchia 2012), so energy is not lost.

use crate::domain::Domain;
use crate::engine::load_lanes;
use crate::grid::{CellGrid, Link};
use crate::particles::Particles;
use crate::real::{Num, Real};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Ticks in a block: steps down to 2^-40 of the block.
pub const TICKS: u64 = 1 << 40;

/// The block of time the bins are counted in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Block {
    /// Time at the start of the block.
    pub start: f64,
    /// Length of the block (the longest possible step).
    pub len: f64,
    /// The current tick (0..=TICKS): the time is `start + tick * len / TICKS`.
    pub tick: u64,
}

impl Block {
    /// Seconds (in the caller's unit) per tick.
    pub fn tick_len(&self) -> f64 {
        self.len / TICKS as f64
    }

    /// The time at `tick`; exactly `start + len` at the end.
    pub fn time_at(&self, tick: u64) -> f64 {
        if tick == TICKS {
            self.start + self.len
        } else {
            self.start + tick as f64 * self.tick_len()
        }
    }
}

/// The longest power-of-two step (in ticks of a block `len` long) not
/// longer than `dt`; None when `dt` is shorter than one tick.
pub fn ticks_for(len: f64, dt: f64) -> Option<u64> {
    if dt.is_nan() || dt <= 0.0 {
        return None;
    }
    let mut s = TICKS;
    let tick = len / TICKS as f64;
    while s as f64 * tick > dt {
        if s == 1 {
            return None;
        }
        s >>= 1;
    }
    Some(s)
}

/// The longest step that may begin at `tick`: the largest power of two
/// dividing it (the whole block at tick 0).
pub fn longest_from(tick: u64) -> u64 {
    if tick == 0 {
        TICKS
    } else {
        1 << tick.trailing_zeros()
    }
}

/// The limiter's power-of-two cap `ratio * step` (rounded down to a power
/// of two, at least `step`).
pub fn ratio_cap(step: u64, ratio: f64) -> u64 {
    let factor = (ratio.floor() as u64).max(2);
    let pow = 1u64 << (63 - factor.leading_zeros());
    step.saturating_mul(pow).min(TICKS)
}

/// `wake`'s value for a particle nobody woke up.
pub const NOT_WOKEN: u64 = u64::MAX;

/// The end of a woken particle's step: the first tick after `now` on the
/// time line of steps `cap` long (the longest its waker allows), so it
/// ends within `cap` of now at a tick from which it can step `cap` again
/// (cutting it to the very next update instead would leave it aligned
/// only to the shortest step: it would wake its own neighbours to that,
/// and they theirs, the short steps running out through the cold gas).
pub fn woken_end(now: u64, cap: u64) -> u64 {
    (now / cap + 1) * cap
}

/// The limiter over the particles of `list` (whose steps end now): each
/// takes no step longer than `ratio` times the shortest step among its
/// neighbours (`span` holds every particle's step length, the listed ones'
/// candidates included), written into `steps` (aligned with `list`).
/// Neighbours are the pairs within the larger support radius (the passes'
/// criterion). `spans` (from [`cell_spans`]) holds the (shortest, longest)
/// span of every cell and of every listed particle's neighbourhood of
/// cells: cells that cannot change the answer are skipped without looking
/// at their particles, and a walk none of whose cells can, is not taken.
/// Needs the grid's full links. The result does not depend on the split.
#[allow(clippy::too_many_arguments)]
pub fn limit<T: Real, const D: usize>(
    grid: &CellGrid<T, D>,
    pos: &[Vec<T>; D],
    h: &[T],
    list: &[u32],
    span: &[u64],
    spans: &CellSpans,
    ratio: f64,
    steps: &mut Vec<u64>,
) {
    assert!(
        grid.has_full_links(),
        "limiter without the grid's full links"
    );
    let cell_span = &spans.cell;
    let cap = |s: u64| ratio_cap(s, ratio);
    list.par_iter()
        .with_min_len(LIMIT_MIN_LEN)
        .map(|&a| {
            let a = a as usize;
            // What a's own cell and its links hold: most particles need
            // no walk.
            let near = spans.near[grid.occupied_pos[grid.cell_of[a] as usize] as usize];
            // The step is min(span a, min over b of cap(span b)), cap being
            // monotonic: only a b whose cap is below the least so far can
            // change it, and a cell none of whose spans has such a cap
            // (most near a particle, whose neighbours' steps are within the
            // ratio of its own) is not walked.
            let least = std::cell::Cell::new(span[a]);
            if cap(near.0) < span[a] {
                each_neighbour(
                    grid,
                    pos,
                    h,
                    a,
                    |c| cap(cell_span[c].0) < least.get(),
                    |b| cap(span[b]) < least.get(),
                    |b| least.set(cap(span[b])),
                );
            }
            least.get()
        })
        .collect_into_vec(steps);
}

/// The wake-ups of the limiter's final steps (`steps`, aligned with
/// `list`, as [`limit`] gave them and `span` holds them): `wake[j]` (and
/// `woke`) is set for every particle j not `is_listed` whose step is
/// longer than `ratio` times a listed neighbour's step, to the shortest
/// such `ratio` times the step ([`NOT_WOKEN`] if none). Taken once, after
/// the limiter's rounds: the other particles' steps do not change in
/// them, and a round's steps are never shorter than the final ones, so
/// the final steps wake the same particles to the same caps as all the
/// rounds would. `spans` as for [`limit`] with the final steps.
#[allow(clippy::too_many_arguments)]
pub fn wake_neighbours<T: Real, const D: usize>(
    grid: &CellGrid<T, D>,
    pos: &[Vec<T>; D],
    h: &[T],
    list: &[u32],
    steps: &[u64],
    span: &[u64],
    spans: &CellSpans,
    ratio: f64,
    wake: &[AtomicU64],
    woke: &AtomicBool,
    is_listed: impl Fn(usize) -> bool + Sync,
) {
    assert!(
        grid.has_full_links(),
        "limiter without the grid's full links"
    );
    let cell_span = &spans.cell;
    list.par_iter()
        .zip(steps.par_iter())
        .with_min_len(LIMIT_MIN_LEN)
        .for_each(|(&a, &step)| {
            let a = a as usize;
            let near = spans.near[grid.occupied_pos[grid.cell_of[a] as usize] as usize];
            let cap = ratio_cap(step, ratio);
            if near.1 > cap {
                each_neighbour(
                    grid,
                    pos,
                    h,
                    a,
                    |c| cell_span[c].1 > cap,
                    |b| span[b] > cap && !is_listed(b),
                    |b| {
                        wake[b].fetch_min(cap, Ordering::Relaxed);
                        woke.store(true, Ordering::Relaxed);
                    },
                );
            }
        });
}

/// The least number of listed particles per parallel piece of the
/// limiter's walks.
const LIMIT_MIN_LEN: usize = 64;

/// The (shortest, longest) spans [`limit`] reads: per cell (`cell`,
/// indexed by cell) and per occupied cell's neighbourhood, itself and
/// the cells linked to it (`near`, indexed by position in `occupied`).
#[derive(Debug, Default)]
pub struct CellSpans {
    /// Per cell, the spans of its particles.
    pub cell: Vec<(u64, u64)>,
    /// Per occupied cell, the spans of it and its linked cells together.
    pub near: Vec<(u64, u64)>,
    /// Per cell, whether `cell` is set this round (scratch).
    seen: Vec<bool>,
}

/// The spans of the cells [`limit`] looks at for the particles of `list`
/// (their own cells and the cells linked to them) and of those
/// neighbourhoods: the others keep what they held, which `limit` does
/// not read. Needs the grid's full links.
pub fn cell_spans<T: Real, const D: usize>(
    grid: &CellGrid<T, D>,
    span: &[u64],
    list: &[u32],
    out: &mut CellSpans,
) {
    let cells = grid.cell_start.len();
    let CellSpans { cell, near, seen } = out;
    cell.resize(cells, (u64::MAX, 0));
    near.resize(grid.occupied.len(), (u64::MAX, 0));
    seen.clear();
    seen.resize(cells, false);
    let linked =
        |c: usize, p: usize| std::iter::once(c).chain(grid.full(p).iter().map(|l| l.cell as usize));
    // The (shortest, longest) of some (shortest, longest) pairs.
    let widest = |all: &mut dyn Iterator<Item = (u64, u64)>| {
        all.fold((u64::MAX, 0), |(lo, hi), (a, b)| (lo.min(a), hi.max(b)))
    };
    for (c, p) in grid.cells_of(list) {
        for l in linked(c, p) {
            if !std::mem::replace(&mut seen[l], true) {
                cell[l] = widest(&mut span[grid.range(l)].iter().map(|&s| (s, s)));
            }
        }
    }
    for (c, p) in grid.cells_of(list) {
        near[p] = widest(&mut linked(c, p).map(|l| cell[l]));
    }
}

/// Calls `f(b)` for every b within max(h_a, h_b) of a (a itself included)
/// for which `wanted(b)`, in the cells c (a's own and those linked to it)
/// where `visit(c)`, in the order of the cells and of the particles in
/// them. The distances of a cell's particles are taken on lanes, a vector
/// of them at a time (the same operations as one at a time, so the same
/// bits), and `wanted` is asked of those within reach only.
fn each_neighbour<T: Real, const D: usize>(
    grid: &CellGrid<T, D>,
    pos: &[Vec<T>; D],
    h: &[T],
    a: usize,
    visit: impl Fn(usize) -> bool,
    wanted: impl Fn(usize) -> bool,
    mut f: impl FnMut(usize),
) {
    type Lanes<T> = <T as Real>::Lanes;
    let n = <Lanes<T> as Num>::LANES;
    let xa: [Lanes<T>; D] = std::array::from_fn(|k| Lanes::<T>::splat(pos[k][a]));
    let ha = Lanes::<T>::splat(h[a]);
    let cell = grid.cell_of[a] as usize;
    let p = grid.occupied_pos[cell] as usize;
    let own = Link {
        cell: cell as u32,
        image: 0,
    };
    for l in std::iter::once(&own).chain(grid.full(p)) {
        if !visit(l.cell as usize) {
            continue;
        }
        let shift = grid.shift(l.image);
        let range = grid.range(l.cell as usize);
        let mut start = range.start;
        while start < range.end {
            let mut r2 = Lanes::<T>::splat(T::splat(Default::default()));
            for k in 0..D {
                let x = load_lanes::<Lanes<T>>(&pos[k], start) + Lanes::<T>::splat(shift[k]);
                let d = xa[k] - x;
                r2 += d * d;
            }
            // No h is NaN (lanes past the array's end hold zero, and
            // those past the cell's end are not looked at).
            let hm = ha.larger(load_lanes::<Lanes<T>>(h, start));
            let lanes = Lanes::<T>::lane_range(0, range.end - start);
            let mut near = Lanes::<T>::bits(Lanes::<T>::and(r2.lt(hm * hm), lanes));
            while near != 0 {
                let b = start + near.trailing_zeros() as usize;
                near &= near - 1;
                if wanted(b) {
                    f(b);
                }
            }
            start += n;
        }
    }
}

/// Drifts every particle from tick `from` to `to` of `block`: positions
/// with the half-kicked velocity, and the predicted v and u at `to`
/// (v_pred = v + a (t - t_mid), t_mid the middle of the particle's step,
/// which is the velocity at the step's start plus a (t - t_begin)); rho
/// and h follow the continuity equation, rho ~ exp(int d rho/dt / rho),
/// h ~ rho^(-1/d), so that a particle between its steps shows its
/// neighbours its density now (and a particle whose step ends starts the
/// h iteration close to its root).
pub fn drift<T: Real, const D: usize>(
    block: &Block,
    from: u64,
    to: u64,
    domain: &Domain<T, D>,
    p: &mut Particles<T, D>,
    since_mid: &mut Vec<T>,
) {
    let Particles {
        pos,
        vel,
        acc,
        vel_pred,
        u,
        du_dt,
        u_pred,
        step_begin,
        step_end,
        rho,
        h,
        drho_dt,
        ..
    } = p;
    since_mid.resize(step_begin.len(), T::from_f64(1.0));
    let mut pos_k: [&mut [T]; 3] = Default::default();
    let mut vp_k: [&mut [T]; 3] = Default::default();
    let mut v_k: [&[T]; 3] = Default::default();
    let mut a_k: [&[T]; 3] = Default::default();
    for (k, (x, vp)) in pos.iter_mut().zip(vel_pred.iter_mut()).enumerate() {
        (pos_k[k], vp_k[k]) = (&mut x[..], &mut vp[..]);
        (v_k[k], a_k[k]) = (&vel[k][..], &acc[k][..]);
    }
    let fields = DriftFields {
        since_mid,
        rho,
        h,
        u_pred,
        pos: pos_k,
        vel_pred: vp_k,
        u,
        du_dt,
        drho_dt,
        vel: v_k,
        acc: a_k,
        begin: step_begin,
        end: step_end,
    };
    let how = DriftBy {
        to,
        tick: block.tick_len(),
        dt: T::from_f64((to - from) as f64 * block.tick_len()),
        domain,
    };
    drift_pieces::<T, D>(fields, &how);
}

/// Particles per piece of the drift at least: a piece is a task, and one
/// drifts in a few microseconds.
const DRIFT_MIN_LEN: usize = 4096;

/// What every piece of a drift needs besides its particles.
struct DriftBy<'a, T: Real, const D: usize> {
    to: u64,
    tick: f64,
    dt: T,
    domain: &'a Domain<T, D>,
}

/// The fields a drift reads and writes, for a range of particles (the
/// axes past `D` empty).
struct DriftFields<'a, T> {
    since_mid: &'a mut [T],
    rho: &'a mut [T],
    h: &'a mut [T],
    u_pred: &'a mut [T],
    pos: [&'a mut [T]; 3],
    vel_pred: [&'a mut [T]; 3],
    u: &'a [T],
    du_dt: &'a [T],
    drho_dt: &'a [T],
    vel: [&'a [T]; 3],
    acc: [&'a [T]; 3],
    begin: &'a [u64],
    end: &'a [u64],
}

impl<'a, T> DriftFields<'a, T> {
    fn len(&self) -> usize {
        self.rho.len()
    }

    /// The first `at` particles, split off the front (`self` keeps the
    /// rest).
    fn split_off_front(&mut self, at: usize) -> Self {
        fn front<'s, T>(s: &mut &'s mut [T], at: usize) -> &'s mut [T] {
            let at = at.min(s.len());
            let (a, b) = std::mem::take(s).split_at_mut(at);
            *s = b;
            a
        }
        fn front_ref<'s, T>(s: &mut &'s [T], at: usize) -> &'s [T] {
            let (a, b) = s.split_at(at.min(s.len()));
            *s = b;
            a
        }
        DriftFields {
            since_mid: front(&mut self.since_mid, at),
            rho: front(&mut self.rho, at),
            h: front(&mut self.h, at),
            u_pred: front(&mut self.u_pred, at),
            pos: self.pos.each_mut().map(|f| front(f, at)),
            vel_pred: self.vel_pred.each_mut().map(|f| front(f, at)),
            u: front_ref(&mut self.u, at),
            du_dt: front_ref(&mut self.du_dt, at),
            drho_dt: front_ref(&mut self.drho_dt, at),
            vel: self.vel.each_mut().map(|f| front_ref(f, at)),
            acc: self.acc.each_mut().map(|f| front_ref(f, at)),
            begin: front_ref(&mut self.begin, at),
            end: front_ref(&mut self.end, at),
        }
    }
}

/// The drift of `f`'s particles: halves in parallel down to pieces of
/// `DRIFT_MIN_LEN`, each piece all its fields in one task (one fork for
/// the whole drift, not one per field), each field a plain loop over its
/// slice (which the compiler vectorises).
fn drift_pieces<T: Real, const D: usize>(f: DriftFields<'_, T>, how: &DriftBy<'_, T, D>) {
    let n = f.len();
    if n >= 2 * DRIFT_MIN_LEN {
        // Cut at a multiple of the piece length: the pieces are those of
        // a loop over `DRIFT_MIN_LEN` chunks.
        let at = (n / 2).div_ceil(DRIFT_MIN_LEN) * DRIFT_MIN_LEN;
        let mut right = f;
        let left = right.split_off_front(at);
        crate::parallel::join(
            || drift_pieces::<T, D>(left, how),
            || drift_pieces::<T, D>(right, how),
        );
        return;
    }
    let (one, half, fifth) = (T::from_f64(1.0), T::from_f64(0.5), T::from_f64(0.2));
    let d = T::from_f64(D as f64);
    let (to, tick, dt) = (how.to, how.tick, how.dt);
    // Time from the middle of each particle's step to `to`, once.
    for ((s, &b), &e) in f.since_mid.iter_mut().zip(f.begin).zip(f.end) {
        *s = T::from_f64((to as f64 - 0.5 * (b as f64 + e as f64)) * tick);
    }
    let s = &*f.since_mid;
    for (rho, (h, &drho)) in f.rho.iter_mut().zip(f.h.iter_mut().zip(f.drho_dt)) {
        // Per dimension, clamped as the global step's first guess of h;
        // exp to second order (w is small: the step is a Courant step).
        let w = (dt * drho / (d * *rho)).max(-fifth).min(fifth);
        *rho *= one + d * w * (one + half * d * w);
        *h *= one - w * (one - half * w);
    }
    for (up, ((&u, &du), &s)) in f.u_pred.iter_mut().zip(f.u.iter().zip(f.du_dt).zip(s)) {
        *up = u + du * s;
    }
    let (pos, vel_pred) = (f.pos, f.vel_pred);
    for (k, (x, vp)) in pos.into_iter().zip(vel_pred).enumerate().take(D) {
        for (x, &v) in x.iter_mut().zip(f.vel[k]) {
            *x += v * dt;
        }
        how.domain.wrap_slice(k, x);
        for (vp, ((&v, &a), &s)) in vp.iter_mut().zip(f.vel[k].iter().zip(f.acc[k]).zip(s)) {
            *vp = v + a * s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_are_powers_of_two_not_longer_than_asked() {
        assert_eq!(ticks_for(1.0, 2.0), Some(TICKS));
        assert_eq!(ticks_for(1.0, 1.0), Some(TICKS));
        assert_eq!(ticks_for(1.0, 0.99), Some(TICKS / 2));
        assert_eq!(ticks_for(1.0, 0.26), Some(TICKS / 4));
        assert_eq!(ticks_for(1.0, 0.25), Some(TICKS / 4));
        assert_eq!(ticks_for(1.0, 1e-30), None);
        assert_eq!(ticks_for(1.0, 0.0), None);
    }

    #[test]
    fn steps_grow_only_where_aligned() {
        assert_eq!(longest_from(0), TICKS);
        assert_eq!(longest_from(TICKS / 2), TICKS / 2);
        assert_eq!(longest_from(12), 4);
        assert_eq!(longest_from(7), 1);
    }

    #[test]
    fn ratio_cap_is_a_power_of_two() {
        assert_eq!(ratio_cap(8, 4.0), 32);
        assert_eq!(ratio_cap(8, 5.5), 32);
        assert_eq!(ratio_cap(8, 8.0), 64);
        assert_eq!(ratio_cap(TICKS / 2, 4.0), TICKS);
        assert_eq!(ratio_cap(u64::MAX, 4.0), TICKS);
    }
}
