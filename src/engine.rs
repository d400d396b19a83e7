//! The pair engine: walks cell pairs and feeds an [`Interaction`].
//!
//! It owns cells, periodic shifts, the distance mask and the symmetric
//! accumulation (a's sums in registers, b's written back), and knows no
//! physics. Density and force are Interactions; they are written once,
//! generic over the value type `V` (a scalar here, lanes on the SIMD path).
//!
//! Pair criterion: a and b interact when r_ab < max(h_a, h_b); each
//! interaction's kernel vanishes beyond its own support.
//!
//! Two implementations of the same passes: the scalar reference
//! (`symmetric_scalar`, `gather_scalar`: sequential, kept as the oracle) and
//! the lane [`Engine`], in parallel over the chunks of a [`Schedule`],
//! bitwise independent of the number of threads. The lane engine tests
//! `V::LANES` contiguous candidates b at once for distance, then packs the
//! pairs within reach into a queue and evaluates the interaction only on
//! full lane vectors (a and b gathered per lane, both sides scattered
//! back), so every lane of the costly pair formula does useful work.

use crate::grid::{CellGrid, Link};
use crate::lanes::MAX_LANES;
use crate::real::{Num, Real};
use crate::schedule::{Schedule, DEFAULT_CHUNK_PARTICLES};
use rayon::prelude::*;

/// Per-particle sums of one interaction (e.g. rho, d rho/dh, neighbour count).
pub trait Accum<V: Num>: Copy {
    /// Number of slots.
    const LEN: usize;
    /// All slots zero.
    fn zero() -> Self;
    /// Slot k.
    fn get(&self, k: usize) -> V;
    /// Sets slot k.
    fn set(&mut self, k: usize, v: V);
    /// Whether slot k combines by maximum (e.g. signal velocity) instead of sum.
    fn is_max(_k: usize) -> bool {
        false
    }
}

/// The physics of one pass: what a pair needs of a particle, and what a
/// pair adds to each of its two members.
pub trait Interaction<T: Real, const D: usize>: Sync {
    /// What a pair needs of one particle (loaded once for a, per block for b).
    type P<V: Num<Scalar = T>>: Copy;
    /// The sums one particle collects.
    type Acc<V: Num<Scalar = T>>: Accum<V>;
    /// Reads particle data through `get`, which the engine supplies: it
    /// returns one field's value(s) for the particle(s) being loaded.
    fn load<V: Num<Scalar = T>>(&self, get: impl Fn(&[T]) -> V) -> Self::P<V>;
    /// Contributions of the pair (a, b) to a and to b; `dx = r_a - r_b`
    /// (nearest image), `r2 = |dx|^2`. Must give finite zeros at r2 = 0.
    fn pair<V: Num<Scalar = T>>(
        &self,
        a: &Self::P<V>,
        b: &Self::P<V>,
        dx: [V; D],
        r2: V,
    ) -> (Self::Acc<V>, Self::Acc<V>);
}

/// Positions and support radii the engine needs for distances and masks.
#[derive(Clone, Copy)]
pub struct Geometry<'a, T, const D: usize> {
    /// Positions per axis.
    pub pos: &'a [Vec<T>; D],
    /// Support radius h per particle.
    pub h: &'a [T],
}

impl<'a, T: Real, const D: usize> Geometry<'a, T, D> {
    /// Positions and support radii of the particles.
    pub fn of(p: &'a crate::particles::Particles<T, D>) -> Self {
        Geometry {
            pos: &p.pos,
            h: &p.h,
        }
    }
}

/// Zeroes `out` (one Vec per slot) for `n` particles.
fn clear_outputs<T: Real>(out: &mut [Vec<T>], n: usize) {
    for o in out.iter_mut() {
        o.clear();
        o.resize(n, T::splat(Default::default()));
    }
}

#[inline(always)]
fn add_acc<T: Real, A: Accum<T>>(acc: &mut A, inc: &A) {
    for k in 0..A::LEN {
        acc.set(k, combine::<T, A>(k, acc.get(k), inc.get(k)));
    }
}

#[inline(always)]
fn add_to_out<T: Real, A: Accum<T>>(out: &mut [Vec<T>], i: usize, inc: &A) {
    for (k, o) in out.iter_mut().enumerate().take(A::LEN) {
        o[i] = combine::<T, A>(k, o[i], inc.get(k));
    }
}

/// Symmetric pass, scalar reference: every unordered pair within support is
/// evaluated once and added to both members; every particle also gets its
/// self term (a, a) at r = 0. `out` gets `Acc::LEN` vectors.
#[inline(never)]
pub fn symmetric_scalar<T: Real, const D: usize, I: Interaction<T, D>>(
    grid: &CellGrid<T, D>,
    geo: Geometry<'_, T, D>,
    inter: &I,
    out: &mut [Vec<T>],
) {
    let n = geo.h.len();
    clear_outputs(out, n);
    let zero = T::splat(Default::default());
    for (p, &cell) in grid.occupied.iter().enumerate() {
        let ra = grid.range(cell as usize);
        let links = grid.half(p);
        for a in ra.clone() {
            let pa = inter.load(|f: &[T]| f[a]);
            let xa: [T; D] = std::array::from_fn(|k| geo.pos[k][a]);
            let ha = geo.h[a];
            let mut acc = inter.pair(&pa, &pa, [zero; D], zero).0;
            // Same cell: pairs a < b.
            for b in a + 1..ra.end {
                pair_into(inter, &pa, &mut acc, xa, ha, [zero; D], geo, b, out);
            }
            // The linked cells.
            for l in links {
                let shift = grid.shift(l.image);
                for b in grid.range(l.cell as usize) {
                    pair_into(inter, &pa, &mut acc, xa, ha, shift, geo, b, out);
                }
            }
            add_to_out(out, a, &acc);
        }
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_into<T: Real, const D: usize, I: Interaction<T, D>>(
    inter: &I,
    pa: &I::P<T>,
    acc: &mut I::Acc<T>,
    xa: [T; D],
    ha: T,
    shift: [T; D],
    geo: Geometry<'_, T, D>,
    b: usize,
    out: &mut [Vec<T>],
) {
    let dx: [T; D] = std::array::from_fn(|k| xa[k] - (geo.pos[k][b] + shift[k]));
    let mut r2 = T::splat(Default::default());
    for d in dx {
        r2 += d * d;
    }
    let hm = ha.max(geo.h[b]);
    if r2 < hm * hm {
        let pb = inter.load(|f: &[T]| f[b]);
        let (fa, fb) = inter.pair(pa, &pb, dx, r2);
        add_acc(acc, &fa);
        add_to_out(out, b, &fb);
    }
}

/// One-sided (gather) pass, scalar reference: for each particle of `list`,
/// the sum over all its neighbours b (itself included) of the a-side
/// contribution. Only the listed entries of `out` are written (overwritten).
/// Needs the grid's full links ([`CellGrid::build_full_links`]).
#[inline(never)]
pub fn gather_scalar<T: Real, const D: usize, I: Interaction<T, D>>(
    grid: &CellGrid<T, D>,
    geo: Geometry<'_, T, D>,
    inter: &I,
    list: &[u32],
    out: &mut [Vec<T>],
) {
    assert!(
        grid.has_full_links(),
        "gather pass without the grid's full links"
    );
    for o in out.iter_mut() {
        o.resize(geo.h.len(), T::splat(Default::default()));
    }
    for &a in list {
        let acc = gather_one(grid, geo, inter, a as usize);
        for (k, o) in out
            .iter_mut()
            .enumerate()
            .take(<I::Acc<T> as Accum<T>>::LEN)
        {
            o[a as usize] = acc.get(k);
        }
    }
}

/// The gather sum of one particle: its own cell (itself included) and
/// every cell linked to it.
#[inline]
pub fn gather_one<T: Real, const D: usize, I: Interaction<T, D>>(
    grid: &CellGrid<T, D>,
    geo: Geometry<'_, T, D>,
    inter: &I,
    a: usize,
) -> I::Acc<T> {
    let pa = inter.load(|f: &[T]| f[a]);
    let xa: [T; D] = std::array::from_fn(|k| geo.pos[k][a]);
    let ha = geo.h[a];
    let cell = grid.cell_of[a] as usize;
    let p = grid.occupied_pos[cell] as usize;
    let mut acc = <I::Acc<T> as Accum<T>>::zero();
    let own = Link {
        cell: cell as u32,
        image: 0,
    };
    for l in std::iter::once(&own).chain(grid.full(p)) {
        let shift = grid.shift(l.image);
        for b in grid.range(l.cell as usize) {
            let dx: [T; D] = std::array::from_fn(|k| xa[k] - (geo.pos[k][b] + shift[k]));
            let mut r2 = T::splat(Default::default());
            for d in dx {
                r2 += d * d;
            }
            let hm = ha.max(geo.h[b]);
            if r2 < hm * hm {
                let pb = inter.load(|f: &[T]| f[b]);
                add_acc(&mut acc, &inter.pair(&pa, &pb, dx, r2).0);
            }
        }
    }
    acc
}

// ---------------------------------------------------------------------------
// The lane engine: the same pairs as the scalar reference, found V::LANES
// candidates at a time, queued, and evaluated on full lane vectors, in
// parallel over the chunks of a `Schedule`, with a result that does not
// depend on the number of threads.
// ---------------------------------------------------------------------------

/// `LANES` values of field `f` from `start`; lanes past the end of the array
/// are zero (they always lie past a cell's end too, so they are masked).
#[inline(always)]
fn load_lanes<V: Num>(f: &[V::Scalar], start: usize) -> V {
    if start + V::LANES <= f.len() {
        V::load(f, start)
    } else {
        let mut buf = [<V::Scalar as Default>::default(); MAX_LANES];
        let m = f.len() - start;
        buf[..m].copy_from_slice(&f[start..]);
        V::load(&buf, 0)
    }
}

#[inline(always)]
/// Slot k of two sums combined: maximum for `is_max` slots, else sum
/// (scalars and lanes alike).
fn combine<V: Num, A: Accum<V>>(k: usize, x: V, y: V) -> V {
    if A::is_max(k) {
        x.max(y)
    } else {
        x + y
    }
}

/// Where a task's sums go: index `i < own_len` is `own[k][i]` (the task's
/// own particles), a larger one `extra[k][i - own_len]` (its halo buffer,
/// whose last `MAX_LANES` entries are a sink for sides nobody keeps).
struct Sinks<'s, 'o, T> {
    own: &'s mut [&'o mut [T]],
    extra: &'s mut [Vec<T>],
    own_len: usize,
    /// A sink index nobody reads (b's side of the self pair).
    trash: u32,
}

impl<T: Real> Sinks<'_, '_, T> {
    #[inline(always)]
    fn add<A: Accum<T>>(&mut self, k: usize, i: u32, v: T) {
        let i = i as usize;
        let o = if i < self.own_len {
            &mut self.own[k][i]
        } else {
            &mut self.extra[k][i - self.own_len]
        };
        *o = combine::<T, A>(k, *o, v);
    }
}

/// One particle a with its sums in registers, and the neighbours b found
/// within reach, queued until they fill one lane vector: their indices,
/// where b's sums go, and the separation the distance test computed.
struct PairQueue<T: Real, V: Num<Scalar = T>, const D: usize, I: Interaction<T, D>> {
    pa: I::P<V>,
    acc: I::Acc<V>,
    b: [u32; MAX_LANES],
    sink_b: [u32; MAX_LANES],
    dx: [[T; MAX_LANES]; D],
    r2: [T; MAX_LANES],
    len: usize,
}

impl<T: Real, V: Num<Scalar = T>, const D: usize, I: Interaction<T, D>> PairQueue<T, V, D, I> {
    /// An empty queue for particle a.
    #[inline(always)]
    fn new(inter: &I, a: usize) -> Self {
        let z = T::splat(Default::default());
        PairQueue {
            pa: inter.load(|f: &[T]| V::splat(f[a])),
            acc: <I::Acc<V> as Accum<V>>::zero(),
            b: [a as u32; MAX_LANES],
            sink_b: [0; MAX_LANES],
            dx: [[z; MAX_LANES]; D],
            r2: [z; MAX_LANES],
            len: 0,
        }
    }

    /// Queues neighbour b (separation dx, r2; b's sums to `sink_b`).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn push<const SYM: bool>(
        &mut self,
        inter: &I,
        sinks: &mut Sinks<'_, '_, T>,
        b: usize,
        sink_b: u32,
        dx: [T; D],
        r2: T,
    ) {
        let j = self.len;
        self.b[j] = b as u32;
        self.sink_b[j] = sink_b;
        for k in 0..D {
            self.dx[k][j] = dx[k];
        }
        self.r2[j] = r2;
        self.len = j + 1;
        if self.len == V::LANES {
            self.flush::<SYM>(inter, sinks);
        }
    }

    /// Evaluates the queued pairs as one lane vector: a's side into the
    /// registers, b's (with `SYM`) to the sinks. Lanes past `len` hold a
    /// stale or self pair and are masked out of a's sums and not written.
    #[inline(always)]
    fn flush<const SYM: bool>(&mut self, inter: &I, sinks: &mut Sinks<'_, '_, T>) {
        let count = self.len;
        if count == 0 {
            return;
        }
        let pb = inter.load(|f: &[T]| V::gather(f, &self.b));
        let dx: [V; D] = std::array::from_fn(|k| V::load(&self.dx[k], 0));
        let r2 = V::load(&self.r2, 0);
        let (fa, fb) = inter.pair(&self.pa, &pb, dx, r2);
        let zero = V::splat(Default::default());
        let lanes = V::lane_range(0, count);
        for k in 0..<I::Acc<V> as Accum<V>>::LEN {
            let v = V::select(lanes, fa.get(k), zero);
            self.acc.set(k, combine::<V, I::Acc<V>>(k, self.acc.get(k), v));
        }
        if SYM {
            // b's sums by lane: to the own particles or to the halo buffer.
            let own_len = sinks.own_len as u32;
            let mut own = 0u32;
            for l in 0..count {
                own |= u32::from(self.sink_b[l] < own_len) << l;
            }
            let extra = ((1u32 << count) - 1) & !own;
            for k in 0..<I::Acc<V> as Accum<V>>::LEN {
                let is_max = I::Acc::<V>::is_max(k);
                let v = fb.get(k);
                v.scatter_combine(sinks.own[k], &self.sink_b, 0, own, is_max);
                if extra != 0 {
                    v.scatter_combine(&mut sinks.extra[k], &self.sink_b, own_len, extra, is_max);
                }
            }
        }
        self.len = 0;
    }

    /// Starts over for particle a (the buffers are kept).
    #[inline(always)]
    fn reset(&mut self, inter: &I, a: usize) {
        self.pa = inter.load(|f: &[T]| V::splat(f[a]));
        self.acc = <I::Acc<V> as Accum<V>>::zero();
        self.len = 0;
    }

    /// Flushes what is left and adds a's sums to sink `sink_a`.
    #[inline(always)]
    fn finish<const SYM: bool>(&mut self, inter: &I, sinks: &mut Sinks<'_, '_, T>, sink_a: u32) {
        self.flush::<SYM>(inter, sinks);
        let sums: I::Acc<T> = reduce::<T, V, _, _>(&self.acc);
        for k in 0..<I::Acc<T> as Accum<T>>::LEN {
            sinks.add::<I::Acc<T>>(k, sink_a, sums.get(k));
        }
    }
}

/// The reduced a-side sums: lane sums, or lane maxima for `is_max` slots.
#[inline(always)]
fn reduce<T: Real, V: Num<Scalar = T>, A: Accum<V>, S: Accum<T>>(acc: &A) -> S {
    let mut s = S::zero();
    for k in 0..A::LEN {
        let v = acc.get(k);
        s.set(
            k,
            if A::is_max(k) {
                v.reduce_max()
            } else {
                v.reduce_add()
            },
        );
    }
    s
}

/// Tests the queue's particle a (at `xa`, support `ha`) against the
/// candidates `run` (`V::LANES` at a time, shifted by `shift`) and queues
/// those within max(h_a, h_b); b's side goes to sink `sink_b + (b' -
/// run.start)` for candidate b'. With `flush_after` the queue is emptied
/// at the end (when another run may name the same particles through
/// another periodic image: one lane vector must not hold a b twice).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn queue_run<T: Real, V: Num<Scalar = T>, const D: usize, I: Interaction<T, D>, const SYM: bool>(
    inter: &I,
    geo: Geometry<'_, T, D>,
    q: &mut PairQueue<T, V, D, I>,
    sinks: &mut Sinks<'_, '_, T>,
    xa: [V; D],
    ha: V,
    shift: [T; D],
    run: std::ops::Range<usize>,
    sink_b: u32,
    flush_after: bool,
    self_first: bool,
) {
    let shift = shift.map(V::splat);
    let trash = sinks.trash;
    let mut b = run.start;
    let mut tmp_dx = [[T::splat(Default::default()); MAX_LANES]; D];
    let mut tmp_r2 = [T::splat(Default::default()); MAX_LANES];
    while b < run.end {
        let lanes = V::lane_range(0, run.end - b);
        let dx: [V; D] =
            std::array::from_fn(|k| xa[k] - (load_lanes::<V>(&geo.pos[k], b) + shift[k]));
        let mut r2 = V::splat(Default::default());
        for d in dx {
            r2 += d * d;
        }
        let hm = ha.max(load_lanes::<V>(geo.h, b));
        let m = V::and(r2.lt(hm * hm), lanes);
        let mut bits = V::bitmask(m);
        if bits.count_ones() as usize >= direct_min::<V>() {
            // Enough lanes within reach: evaluate the block where it lies
            // (contiguous loads and stores) instead of packing it.
            let pb = inter.load(|f: &[T]| load_lanes::<V>(f, b));
            let (fa, fb) = inter.pair(&q.pa, &pb, dx, r2);
            let zero = V::splat(Default::default());
            for k in 0..<I::Acc<V> as Accum<V>>::LEN {
                let v = V::select(m, fa.get(k), zero);
                q.acc.set(k, combine::<V, I::Acc<V>>(k, q.acc.get(k), v));
            }
            if SYM {
                let off = (sink_b + (b - run.start) as u32) as usize;
                // The self pair (lane 0 of the first block) adds to a only.
                let mb = if self_first && b == run.start {
                    V::and(m, V::lane_range(1, V::LANES))
                } else {
                    m
                };
                for k in 0..<I::Acc<V> as Accum<V>>::LEN {
                    let is_max = I::Acc::<V>::is_max(k);
                    let v = b_side::<T, V, _>(&fb, mb, k);
                    if off < sinks.own_len {
                        add_lanes(sinks.own[k], off, v, is_max);
                    } else {
                        add_lanes(&mut sinks.extra[k], off - sinks.own_len, v, is_max);
                    }
                }
            }
        } else if bits != 0 {
            for k in 0..D {
                dx[k].store(&mut tmp_dx[k], 0);
            }
            r2.store(&mut tmp_r2, 0);
            while bits != 0 {
                let l = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let sink = if self_first && b + l == run.start {
                    trash
                } else {
                    sink_b + (b - run.start + l) as u32
                };
                q.push::<SYM>(
                    inter,
                    sinks,
                    b + l,
                    sink,
                    std::array::from_fn(|k| tmp_dx[k][l]),
                    tmp_r2[l],
                );
            }
        }
        b += V::LANES;
    }
    if flush_after {
        q.flush::<SYM>(inter, sinks);
    }
}

/// The symmetric pass for the particles a of one cell (`range`): the pairs
/// a <= b < `run_end` (the cell, possibly continued by a linked cell that
/// follows it in memory; the first pair is the self term) and the pairs
/// with the linked `targets`. a's sums stay in registers and are reduced
/// once per a.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn symmetric_cell<T: Real, V: Num<Scalar = T>, const D: usize, I: Interaction<T, D>>(
    inter: &I,
    geo: Geometry<'_, T, D>,
    range: std::ops::Range<usize>,
    run_end: usize,
    base: usize,
    targets: &[Target<T, D>],
    sinks: &mut Sinks<'_, '_, T>,
) {
    let twice = runs_overlap(&(range.start..run_end), targets);
    let no_shift = [T::splat(Default::default()); D];
    let mut q = PairQueue::<T, V, D, I>::new(inter, range.start);
    for a in range.clone() {
        let xa: [V; D] = std::array::from_fn(|k| V::splat(geo.pos[k][a]));
        let ha = V::splat(geo.h[a]);
        let sink_a = (a - base) as u32;
        q.reset(inter, a);
        queue_run::<T, V, D, I, true>(
            inter, geo, &mut q, sinks, xa, ha, no_shift, a..run_end, sink_a, twice, true,
        );
        for t in targets {
            queue_run::<T, V, D, I, true>(
                inter, geo, &mut q, sinks, xa, ha, t.shift, t.start..t.end, t.sink, twice, false,
            );
        }
        q.finish::<true>(inter, sinks, sink_a);
    }
}

/// Lanes within reach from which a block is evaluated in place rather
/// than packed (a packed pair costs gathers and scatters; a block in place
/// costs the full lane vector however few of its lanes count).
#[inline(always)]
fn direct_min<V: Num>() -> usize {
    static M: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *M.get_or_init(|| match std::env::var("DIRECT_MIN") { Ok(v) => v.parse().unwrap(), Err(_) => 3 })
}

/// Adds (or maxes) `v` into `s[off..off + LANES]`; masked lanes of `v` hold
/// the identity (-0 or -inf), so writing them back changes nothing. Only
/// the lanes inside `s` are written.
#[inline(always)]
fn add_lanes<V: Num>(s: &mut [V::Scalar], off: usize, v: V, is_max: bool) {
    let combine = |old: V| if is_max { old.max(v) } else { old + v };
    if off + V::LANES <= s.len() {
        combine(V::load(s, off)).store(s, off);
    } else {
        let mut buf = [<V::Scalar as Default>::default(); MAX_LANES];
        let m = s.len() - off;
        buf[..m].copy_from_slice(&s[off..]);
        combine(V::load(&buf, 0)).store(&mut buf, 0);
        s[off..].copy_from_slice(&buf[..m]);
    }
}

/// b's side of a block, masked lanes set to the identity of their slot.
#[inline(always)]
fn b_side<T: Real, V: Num<Scalar = T>, A: Accum<V>>(fb: &A, m: V::Mask, k: usize) -> V {
    let identity = if A::is_max(k) {
        V::splat(T::from_f64(f64::NEG_INFINITY))
    } else {
        -V::splat(Default::default())
    };
    V::select(m, fb.get(k), identity)
}

/// Whether any two of the runs overlap (sorted by start, as after
/// `merge_targets`), or one overlaps `own`: then a particle can be met
/// twice by one a, through two periodic images (tiny boxes only).
fn runs_overlap<T: Real, const D: usize>(own: &std::ops::Range<usize>, targets: &[Target<T, D>]) -> bool {
    targets.windows(2).any(|w| w[1].start < w[0].end)
        || targets.iter().any(|t| t.start < own.end && own.start < t.end)
}

/// A linked cell (or a run of adjacent ones) and where its b side goes.
#[derive(Clone, Copy)]
struct Target<T, const D: usize> {
    start: usize,
    end: usize,
    shift: [T; D],
    /// Sink index of the first particle.
    sink: u32,
}

/// Sorts the targets by particle index and joins those that continue each
/// other (same shift, contiguous sinks): Morton order makes linked cells
/// adjacent in memory often, and one run of blocks over two cells fills
/// the lanes of the distance test better than two runs.
fn merge_targets<T: Real, const D: usize>(targets: &mut Vec<Target<T, D>>, own_len: usize) {
    targets.sort_unstable_by_key(|t| t.start);
    let mut w = 0;
    for r in 0..targets.len() {
        let t = targets[r];
        if w > 0 {
            let last = &mut targets[w - 1];
            if last.end == t.start
                && last.sink as usize + (last.end - last.start) == t.sink as usize
                && ((last.sink as usize) < own_len) == ((t.sink as usize) < own_len)
                && last.shift == t.shift
            {
                last.end = t.end;
                continue;
            }
        }
        targets[w] = t;
        w += 1;
    }
    targets.truncate(w);
}

/// `v` cut into the consecutive pieces `bounds` (which cover it in order).
fn split_ranges<'a, T>(mut v: &'a mut [T], bounds: &[(u32, u32)]) -> Vec<&'a mut [T]> {
    let mut pieces = Vec::with_capacity(bounds.len());
    for &(s, e) in bounds {
        let (head, tail) = std::mem::take(&mut v).split_at_mut((e - s) as usize);
        pieces.push(head);
        v = tail;
    }
    pieces
}

/// Particles of a gather list per task (fixed, so the split does not depend
/// on the number of threads; the sums do not depend on it anyway).
const GATHER_PIECE: usize = 256;

/// The lane engine with its schedule and scratch buffers (reused between
/// passes, so a step allocates nothing once the buffers have grown).
///
/// Parallel passes run in the current rayon pool (`ThreadPool::install`).
/// Their results are bitwise independent of the number of threads: every
/// chunk is a sequential task in a fixed order, and halo contributions are
/// added in the order of the chunks that made them.
#[derive(Debug, Default)]
pub struct Engine<T> {
    /// The chunks and halos of the symmetric pass.
    pub schedule: Schedule,
    halo_buf: Vec<Vec<Vec<T>>>,
    gather_buf: Vec<Vec<T>>,
}

impl<T: Real> Engine<T> {
    /// An engine with the default chunk size.
    pub fn new() -> Self {
        Engine {
            schedule: Schedule::new(DEFAULT_CHUNK_PARTICLES),
            halo_buf: Vec::new(),
            gather_buf: Vec::new(),
        }
    }

    /// Symmetric pass on lanes of `V` (same meaning as [`symmetric_scalar`]).
    ///
    /// Phase 1, one task per chunk: all pairs of the chunk's cells and
    /// their links, b's side written to the chunk's own output or to its
    /// halo buffer (cells of other chunks). Phase 2, one task per chunk:
    /// add the halo buffers of the other chunks that hold this chunk's
    /// cells, in chunk order.
    #[inline(never)]
    pub fn symmetric<V: Num<Scalar = T>, const D: usize, I: Interaction<T, D>>(
        &mut self,
        grid: &CellGrid<T, D>,
        geo: Geometry<'_, T, D>,
        inter: &I,
        out: &mut [Vec<T>],
    ) {
        let len = <I::Acc<T> as Accum<T>>::LEN;
        let n = geo.h.len();
        let zero = T::splat(Default::default());
        for o in out.iter_mut() {
            o.resize(n, zero);
        }
        self.schedule.plan_if_changed(grid, n);
        let sched = &self.schedule;
        let chunks = sched.chunk_range.len();
        self.halo_buf.resize_with(chunks, Vec::new);
        let mut slots: Vec<_> = out[..len]
            .iter_mut()
            .map(|o| split_ranges(o, &sched.chunk_range).into_iter())
            .collect();
        let mut pieces: Vec<&mut [T]> = Vec::with_capacity(chunks * len);
        for _ in 0..chunks {
            pieces.extend(slots.iter_mut().map(|s| s.next().unwrap()));
        }
        pieces
            .par_chunks_mut(len)
            .zip(self.halo_buf.par_iter_mut())
            .enumerate()
            .for_each(|(x, (own, hb))| {
                let halo = &sched.halo[x];
                let halo_len = *halo.offset.last().unwrap_or(&0) as usize;
                hb.resize_with(len, Vec::new);
                for v in hb.iter_mut() {
                    v.clear();
                    v.resize(halo_len + MAX_LANES, zero);
                }
                for s in own.iter_mut() {
                    s.fill(zero);
                }
                let base = sched.chunk_range[x].0 as usize;
                let own_len = (sched.chunk_range[x].1 - sched.chunk_range[x].0) as usize;
                let trash = (own_len + halo_len) as u32;
                let mut sinks = Sinks {
                    own,
                    extra: hb,
                    own_len,
                    trash,
                };
                let (c0, c1) = sched.chunk_cells[x];
                let mut targets = Vec::with_capacity(16);
                for p in c0 as usize..c1 as usize {
                    let cell = grid.occupied[p] as usize;
                    targets.clear();
                    for l in grid.half(p) {
                        let r = grid.range(l.cell as usize);
                        let sink = if sched.chunk_of_cell[l.cell as usize] == x as u32 {
                            r.start - base
                        } else {
                            let i = halo.cells.binary_search(&l.cell).unwrap();
                            own_len + halo.offset[i] as usize
                        };
                        targets.push(Target {
                            start: r.start,
                            end: r.end,
                            shift: grid.shift(l.image),
                            sink: sink as u32,
                        });
                    }
                    merge_targets(&mut targets, own_len);
                    let range = grid.range(cell);
                    // The cell's own run b >= a continues into a target that
                    // follows it in memory, unshifted and in the own output:
                    // one run of blocks instead of two.
                    let mut run_end = range.end;
                    if let Some(i) = targets.iter().position(|t| {
                        t.start == range.end
                            && t.sink as usize == range.end - base
                            && t.shift == [zero; D]
                    }) {
                        run_end = targets.remove(i).end;
                    }
                    symmetric_cell::<T, V, D, I>(
                        inter, geo, range, run_end, base, &targets, &mut sinks,
                    );
                }
            });
        let halo_buf = &self.halo_buf;
        pieces.par_chunks_mut(len).enumerate().for_each(|(y, own)| {
            let base = sched.chunk_range[y].0 as usize;
            for &(x, i) in &sched.incoming[y] {
                let halo = &sched.halo[x as usize];
                let r = grid.range(halo.cells[i as usize] as usize);
                let src = halo.offset[i as usize] as usize;
                for (k, s) in own.iter_mut().enumerate() {
                    let from = &halo_buf[x as usize][k][src..src + r.len()];
                    let to = &mut s[r.start - base..r.end - base];
                    for (t, &f) in to.iter_mut().zip(from) {
                        *t = combine::<T, I::Acc<T>>(k, *t, f);
                    }
                }
            }
        });
    }

    /// Gather pass on lanes of `V` (same meaning as [`gather_scalar`]), in
    /// parallel over pieces of `list`. Needs the grid's full links.
    #[inline(never)]
    pub fn gather<V: Num<Scalar = T>, const D: usize, I: Interaction<T, D>>(
        &mut self,
        grid: &CellGrid<T, D>,
        geo: Geometry<'_, T, D>,
        inter: &I,
        list: &[u32],
        out: &mut [Vec<T>],
    ) {
        assert!(
            grid.has_full_links(),
            "gather pass without the grid's full links"
        );
        let len = <I::Acc<T> as Accum<T>>::LEN;
        let zero = T::splat(Default::default());
        for o in out.iter_mut() {
            o.resize(geo.h.len(), zero);
        }
        self.gather_buf.resize_with(len, Vec::new);
        for g in self.gather_buf.iter_mut() {
            g.clear();
            g.resize(list.len(), zero);
        }
        let pieces = list.len().div_ceil(GATHER_PIECE);
        let bounds: Vec<(u32, u32)> = (0..pieces)
            .map(|i| {
                (
                    (i * GATHER_PIECE) as u32,
                    ((i + 1) * GATHER_PIECE).min(list.len()) as u32,
                )
            })
            .collect();
        let mut slots: Vec<_> = self
            .gather_buf
            .iter_mut()
            .map(|o| split_ranges(o, &bounds).into_iter())
            .collect();
        let mut parts: Vec<&mut [T]> = Vec::with_capacity(pieces * len);
        for _ in 0..pieces {
            parts.extend(slots.iter_mut().map(|s| s.next().unwrap()));
        }
        parts
            .par_chunks_mut(len)
            .zip(bounds.par_iter())
            .for_each(|(own, &(j0, j1))| {
                let own_len = (j1 - j0) as usize;
                let mut none: [Vec<T>; 0] = [];
                let mut sinks = Sinks {
                    own,
                    extra: &mut none,
                    own_len,
                    trash: u32::MAX,
                };
                let mut targets: Vec<Target<T, D>> = Vec::with_capacity(32);
                let mut last_cell = usize::MAX;
                for j in j0 as usize..j1 as usize {
                    let a = list[j] as usize;
                    let cell = grid.cell_of[a] as usize;
                    if cell != last_cell {
                        last_cell = cell;
                        targets.clear();
                        let p = grid.occupied_pos[cell] as usize;
                        let own = Link {
                            cell: cell as u32,
                            image: 0,
                        };
                        for l in std::iter::once(&own).chain(grid.full(p)) {
                            let r = grid.range(l.cell as usize);
                            targets.push(Target {
                                start: r.start,
                                end: r.end,
                                shift: grid.shift(l.image),
                                sink: r.start as u32,
                            });
                        }
                        merge_targets(&mut targets, usize::MAX);
                    }
                    let xa: [V; D] = std::array::from_fn(|k| V::splat(geo.pos[k][a]));
                    let ha = V::splat(geo.h[a]);
                    let sink_a = (j - j0 as usize) as u32;
                    let mut q = PairQueue::<T, V, D, I>::new(inter, a);
                    for t in &targets {
                        queue_run::<T, V, D, I, false>(
                            inter,
                            geo,
                            &mut q,
                            &mut sinks,
                            xa,
                            ha,
                            t.shift,
                            t.start..t.end,
                            t.sink,
                            false,
                            false,
                        );
                    }
                    q.finish::<false>(inter, &mut sinks, sink_a);
                }
            });
        for (j, &a) in list.iter().enumerate() {
            for (k, o) in out.iter_mut().enumerate().take(len) {
                o[a as usize] = self.gather_buf[k][j];
            }
        }
    }
}
