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
//! the lane [`Engine`], which evaluates tiles (up to 8 particles a of one
//! cell against a j-block of `V::LANES` contiguous b; V = `Real::Lanes`, or
//! the scalar itself) in parallel over the chunks of a [`Schedule`],
//! bitwise independent of the number of threads. Both walk the cell links
//! of the [`CellGrid`]; docs/ARCHITECTURE.md ("Tiles of contiguous blocks")
//! has the design and its measurements.

use crate::grid::{CellGrid, Link};
use crate::lanes::MAX_LANES;
use crate::real::{Num, Real};
use crate::schedule::{Schedule, DEFAULT_CHUNK_PARTICLES};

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
// The lane engine: the same pairs as the scalar reference, evaluated on
// `V::LANES` contiguous b at a time, in parallel over the chunks of a
// `Schedule`, with a result that does not depend on the number of threads.
// ---------------------------------------------------------------------------

/// `LANES` values of field `f` from `start`; lanes past the end of the array
/// are zero (they always lie past a cell's end too, so they are masked).
#[inline(always)]
pub(crate) fn load_lanes<V: Num>(f: &[V::Scalar], start: usize) -> V {
    if start + V::LANES <= f.len() {
        V::load(f, start)
    } else {
        let mut buf = [<V::Scalar as Default>::default(); MAX_LANES];
        let m = f.len() - start;
        buf[..m].copy_from_slice(&f[start..]);
        V::load(&buf, 0)
    }
}

/// Adds (or maxes) `v` into `s[off..off + LANES]`; masked lanes of `v` hold
/// the identity (-0 or -inf), so writing them back changes nothing. Only
/// the lanes inside `s` are written.
#[inline(always)]
fn add_lanes<V: Num>(s: &mut [V::Scalar], off: usize, v: V, is_max: bool) {
    let combine = |old: V| if is_max { old.larger(v) } else { old + v };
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

#[inline(always)]
/// Slot k of two sums combined: maximum for `is_max` slots, else sum
/// (scalars and lanes alike). `x` is the running one, never NaN: a NaN
/// `y` is dropped, as by `max`.
fn combine<V: Num, A: Accum<V>>(k: usize, x: V, y: V) -> V {
    if A::is_max(k) {
        x.larger(y)
    } else {
        x + y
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

/// The most axes a pass handles (the grid's Morton keys have three).
const MAX_DIM: usize = 3;

/// The most sums an interaction may have (the force pass has D + 3).
const MAX_SLOTS: usize = 8;

/// A neighbouring cell of the half stencil and where its b side goes.
#[derive(Debug, Clone, Copy)]
/// Kept for every cell between plans, so it is small: 20 bytes.
struct Target {
    start: u32,
    end: u32,
    /// The periodic image of the cell (see [`Link`]); its shift is
    /// [`image_shift`].
    image: u32,
    /// Index of the cell's first particle in the sink.
    offset: u32,
    /// The sink: the chunk's own output (true) or its halo buffer.
    own: bool,
}

/// The shift of periodic image `image`, zero past the pass's D axes.
#[inline]
fn image_shift<T: Real, const D: usize>(grid: &CellGrid<T, D>, image: u32) -> [T; MAX_DIM] {
    let mut shift = [T::splat(Default::default()); MAX_DIM];
    shift[..D].copy_from_slice(&grid.shift(image));
    shift
}

/// How a pass used its lanes, summed over its tiles: the (a, j-block) rows
/// whose distances were computed, the lanes of the rows that were
/// evaluated (a row is evaluated when one of its lanes holds a pair within
/// reach), and those of its lanes that did (self pairs included). Integer
/// sums, so the same for any thread count.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct LaneUse {
    /// Rows whose distances were computed.
    pub tested: u64,
    /// Lanes evaluated by the pair function.
    pub evaluated: u64,
    /// Evaluated lanes within reach (r < max(h_a, h_b)).
    pub within: u64,
}

impl LaneUse {
    /// Adds `o` into `self`.
    pub fn add(&mut self, o: &LaneUse) {
        self.tested += o.tested;
        self.evaluated += o.evaluated;
        self.within += o.within;
    }

    /// The fraction of evaluated lanes within reach (0 when none were).
    pub fn fraction(&self) -> f64 {
        if self.evaluated == 0 {
            0.0
        } else {
            self.within as f64 / self.evaluated as f64
        }
    }
}

/// One j-block of a tile: up to `LANES` consecutive b of one target
/// (or of the cell's own run), their bounding box (shifted) and largest h,
/// and where their side goes.
#[derive(Debug, Clone, Copy)]
struct JBlock<T> {
    start: usize,
    /// Lanes in use (`1..=LANES`).
    count: usize,
    shift: [T; MAX_DIM],
    lo: [T; MAX_DIM],
    hi: [T; MAX_DIM],
    h: T,
    /// Index of `start` in the sink.
    offset: usize,
    own: bool,
}

/// The i-side of a tile: this many consecutive a of a cell, evaluated
/// against one j-block (b's fields loaded once, b's sums written back once
/// for all of them).
const GROUP: usize = 8;

/// Relative slack of the box test, far above the rounding of the distances
/// it stands for, so a skipped tile never holds a pair within reach.
const BOX_SLACK: f64 = 1e-3;

/// The j-block of `count` b from `start`, shifted by `shift`.
#[inline(always)]
fn jblock<T: Real, V: Num<Scalar = T>, const D: usize>(
    geo: Geometry<'_, T, D>,
    start: usize,
    count: usize,
    shift: [T; MAX_DIM],
    offset: usize,
    own: bool,
) -> JBlock<T> {
    let lanes = V::lane_range(0, count);
    let inf = V::splat(T::from_f64(f64::INFINITY));
    let mut lo = [T::splat(Default::default()); MAX_DIM];
    let mut hi = lo;
    for k in 0..D {
        let x = load_lanes::<V>(&geo.pos[k], start);
        // min x = -max(-x); rounding is monotonic, so min(x) + s is the
        // minimum of the shifted positions the pairs see.
        lo[k] = -V::select(lanes, -x, -inf).reduce_max() + shift[k];
        hi[k] = V::select(lanes, x, -inf).reduce_max() + shift[k];
    }
    let h = V::select(lanes, load_lanes::<V>(geo.h, start), -inf).reduce_max();
    JBlock {
        start,
        count,
        shift,
        lo,
        hi,
        h,
        offset,
        own,
    }
}

/// The i side of a tile: up to `GROUP` particles a, splatted, with their
/// bounding box and largest h, and their sums.
struct Group<T: Real, V: Num<Scalar = T>, const D: usize, I: Interaction<T, D>> {
    len: usize,
    p: [I::P<V>; GROUP],
    x: [[V; D]; GROUP],
    h: [V; GROUP],
    acc: [I::Acc<V>; GROUP],
    lo: [T; MAX_DIM],
    hi: [T; MAX_DIM],
    h_max: T,
}

impl<T: Real, V: Num<Scalar = T>, const D: usize, I: Interaction<T, D>> Group<T, V, D, I> {
    /// An empty group, its entries zero (made once per cell or gather
    /// piece and refilled per group: the arrays are kilobytes, and most
    /// gather groups use one or two entries).
    #[inline(always)]
    fn empty(inter: &I) -> Self {
        let zero = V::splat(Default::default());
        Group {
            len: 0,
            p: [inter.load(|_: &[T]| zero); GROUP],
            x: [[zero; D]; GROUP],
            h: [zero; GROUP],
            acc: [<I::Acc<V> as Accum<V>>::zero(); GROUP],
            lo: [T::from_f64(f64::INFINITY); MAX_DIM],
            hi: [T::from_f64(f64::NEG_INFINITY); MAX_DIM],
            h_max: T::splat(Default::default()),
        }
    }

    /// The group of the particles `members` (at least one, `GROUP` at
    /// most): its first entries, their sums zero; the entries past them are
    /// never read.
    #[inline(always)]
    fn fill(&mut self, inter: &I, geo: Geometry<'_, T, D>, members: impl Iterator<Item = usize>) {
        let g = self;
        g.len = 0;
        g.lo = [T::from_f64(f64::INFINITY); MAX_DIM];
        g.hi = [T::from_f64(f64::NEG_INFINITY); MAX_DIM];
        g.h_max = T::splat(Default::default());
        for a in members {
            let i = g.len;
            g.p[i] = inter.load(|f: &[T]| V::splat(f[a]));
            for k in 0..D {
                let x = geo.pos[k][a];
                g.x[i][k] = V::splat(x);
                g.lo[k] = g.lo[k].min(x);
                g.hi[k] = g.hi[k].max(x);
            }
            g.h[i] = V::splat(geo.h[a]);
            g.h_max = g.h_max.max(geo.h[a]);
            g.acc[i] = <I::Acc<V> as Accum<V>>::zero();
            g.len += 1;
        }
        debug_assert!(g.len >= 1 && g.len <= GROUP);
    }

    /// Whether the boxes of the group and of `blk` lie beyond reach of each
    /// other (with `BOX_SLACK`): then no pair of the tile is within reach.
    #[inline(always)]
    fn beyond(&self, blk: &JBlock<T>) -> bool {
        let zero = T::splat(Default::default());
        let mut gap2 = zero;
        for k in 0..D {
            let d = (blk.lo[k] - self.hi[k])
                .max(self.lo[k] - blk.hi[k])
                .max(zero);
            gap2 += d * d;
        }
        let hm = self.h_max.max(blk.h);
        gap2 * T::from_f64(1.0 - BOX_SLACK) >= hm * hm
    }

    /// Member `g` against the block's lanes `b`: the mask of the pairs
    /// within reach, dx and r2.
    #[inline(always)]
    fn row(&self, g: usize, b: &BlockLanes<V, D>) -> (V::Mask, [V; D], V) {
        let dx: [V; D] = std::array::from_fn(|k| self.x[g][k] - b.x[k]);
        let mut r2 = V::splat(Default::default());
        for d in dx {
            r2 += d * d;
        }
        // No h is NaN (the lanes past an array's end hold zero).
        let hm = self.h[g].larger(b.h);
        (V::and(r2.lt(hm * hm), b.lanes), dx, r2)
    }

    /// Adds `fa`, masked by `m`, to member `g`'s sums.
    #[inline(always)]
    fn add(&mut self, g: usize, m: V::Mask, fa: &I::Acc<V>) {
        let zero = V::splat(Default::default());
        for k in 0..<I::Acc<V> as Accum<V>>::LEN {
            let v = V::select(m, fa.get(k), zero);
            self.acc[g].set(k, combine::<V, I::Acc<V>>(k, self.acc[g].get(k), v));
        }
    }

    /// Member `g`'s sums, reduced over the lanes.
    #[inline(always)]
    fn sums(&self, g: usize) -> I::Acc<T> {
        reduce::<T, V, _, _>(&self.acc[g])
    }
}

/// A j-block's shifted positions, h and lanes in use, loaded once per tile.
struct BlockLanes<V: Num, const D: usize> {
    x: [V; D],
    h: V,
    lanes: V::Mask,
}

impl<T: Real, V: Num<Scalar = T>, const D: usize> BlockLanes<V, D> {
    #[inline(always)]
    fn of(geo: Geometry<'_, T, D>, blk: &JBlock<T>) -> Self {
        BlockLanes {
            x: std::array::from_fn(|k| {
                load_lanes::<V>(&geo.pos[k], blk.start) + V::splat(blk.shift[k])
            }),
            h: load_lanes::<V>(geo.h, blk.start),
            lanes: V::lane_range(0, blk.count),
        }
    }
}

/// Symmetric pass for the particles a of one cell (`run.start..cell_end`)
/// on tiles: `GROUP` consecutive a against one j-block. The cell's own
/// pairs a < b run over `run` (the cell, possibly continued by a neighbour
/// that follows it in memory and in Morton order), cut into j-blocks from
/// its start, then the other cells of the half stencil (`targets`). In a
/// cell of more than one group, a tile whose boxes lie beyond reach is
/// skipped without touching its particles (`group` is the chunk's,
/// refilled here); in the others each a whose lanes hold a pair within reach
/// is evaluated. a's sums stay in registers over all its tiles and are
/// reduced once; b's are summed over the group and added once per tile.
/// Every sum is formed in an order fixed by the cell and its links alone
/// (not by the chunk, thread or rank that runs it).
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn symmetric_cell<T: Real, V: Num<Scalar = T>, const D: usize, I: Interaction<T, D>>(
    grid: &CellGrid<T, D>,
    inter: &I,
    geo: Geometry<'_, T, D>,
    group: &mut Group<T, V, D, I>,
    run: std::ops::Range<usize>,
    cell_end: usize,
    base: usize,
    targets: &[Target],
    blocks: &mut Vec<JBlock<T>>,
    count: &mut LaneUse,
    own: &mut [&mut [T]],
    halo: &mut [Vec<T>],
) {
    let len = <I::Acc<V> as Accum<V>>::LEN;
    // The j-blocks: the own run's, then the targets'. With boxes only
    // where the cell holds more than one group: a block's box costs about
    // what testing one group's rows against it does.
    let boxed = cell_end - run.start > GROUP;
    blocks.clear();
    let own_run = Target {
        start: run.start as u32,
        end: run.end as u32,
        image: 0,
        offset: (run.start - base) as u32,
        own: true,
    };
    target_blocks::<T, V, D>(grid, geo, &own_run, boxed, blocks);
    let own_blocks = blocks.len();
    for t in targets {
        target_blocks::<T, V, D>(grid, geo, t, boxed, blocks);
    }
    let mut g0 = run.start;
    while g0 < cell_end {
        let gn = (cell_end - g0).min(GROUP);
        group.fill(inter, geo, g0..g0 + gn);
        for (j, blk) in blocks.iter().enumerate() {
            let is_own_run = j < own_blocks;
            // Own run: only blocks holding some b >= the group's first a.
            if (is_own_run && blk.start + blk.count <= g0) || group.beyond(blk) {
                continue;
            }
            let bl = BlockLanes::<V, D>::of(geo, blk);
            // Which a have a pair within reach here (a's side: b >= a in
            // the own run, so with its self pair).
            let row = |group: &Group<T, V, D, I>, g: usize| {
                let (mut m, dx, r2) = group.row(g, &bl);
                if is_own_run {
                    m = V::and(
                        m,
                        V::lane_range((g0 + g).saturating_sub(blk.start), V::LANES),
                    );
                }
                (m, dx, r2)
            };
            let mut hit = 0u32;
            for g in 0..gn {
                if V::any(row(group, g).0) {
                    hit |= 1 << g;
                }
            }
            count.tested += gn as u64;
            if hit == 0 {
                continue;
            }
            let pb = inter.load(|f: &[T]| load_lanes::<V>(f, blk.start));
            // b's side summed over the group, from each slot's identity.
            let mut bsum = <I::Acc<V> as Accum<V>>::zero();
            for k in 0..len {
                bsum.set(k, b_side::<T, V, _>(&bsum, V::lane_range(0, 0), k));
            }
            for g in 0..gn {
                if hit & (1 << g) == 0 {
                    continue;
                }
                // Recomputed rather than kept: cheaper than spilling
                // GROUP distance vectors.
                let (m, dx, r2) = row(group, g);
                count.evaluated += V::LANES as u64;
                count.within += V::count(m) as u64;
                let (fa, fb) = inter.pair(&group.p[g], &pb, dx, r2);
                group.add(g, m, &fa);
                // b's side without the self pair.
                let mb = if is_own_run {
                    V::and(
                        m,
                        V::lane_range((g0 + g + 1).saturating_sub(blk.start), V::LANES),
                    )
                } else {
                    m
                };
                for k in 0..len {
                    let w = b_side::<T, V, _>(&fb, mb, k);
                    bsum.set(k, combine::<V, I::Acc<V>>(k, bsum.get(k), w));
                }
            }
            for k in 0..len {
                let s: &mut [T] = if blk.own { own[k] } else { &mut halo[k] };
                add_lanes(s, blk.offset, bsum.get(k), I::Acc::<V>::is_max(k));
            }
        }
        for g in 0..gn {
            let sums = group.sums(g);
            for (k, s) in own.iter_mut().enumerate().take(len) {
                let o = &mut s[g0 + g - base];
                *o = combine::<T, I::Acc<T>>(k, *o, sums.get(k));
            }
        }
        g0 += gn;
    }
}

/// Gather sums of the particles `members` of one cell (at most `GROUP`, any
/// of its particles) on tiles over the j-blocks of its neighbour segments
/// (see [`merge_targets`]), a's side only, written to `out` (the members
/// are entries `first..` of the piece's list). Each a's sum runs over the
/// same j-blocks in the same order whichever group it is in, so the result
/// does not depend on how the list is cut. `group` is the piece's,
/// refilled here.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn gather_group<T: Real, V: Num<Scalar = T>, const D: usize, I: Interaction<T, D>>(
    geo: Geometry<'_, T, D>,
    inter: &I,
    blocks: &[JBlock<T>],
    members: &[u32],
    group: &mut Group<T, V, D, I>,
    out: &mut Sink<'_, T>,
    first: usize,
    count: &mut LaneUse,
) {
    let len = <I::Acc<V> as Accum<V>>::LEN;
    let gn = members.len();
    debug_assert!(gn <= GROUP);
    group.fill(inter, geo, members.iter().map(|&a| a as usize));
    // Member g's row against b's lanes `pb`, with its mask and distances.
    let evaluate = |group: &mut Group<T, V, D, I>,
                    count: &mut LaneUse,
                    g: usize,
                    pb: &I::P<V>,
                    (m, dx, r2): (V::Mask, [V; D], V)| {
        count.evaluated += V::LANES as u64;
        count.within += V::count(m) as u64;
        let fa = inter.pair(&group.p[g], pb, dx, r2).0;
        group.add(g, m, &fa);
    };
    // (The blocks have no boxes: see `segment_blocks`.)
    for blk in blocks {
        let bl = BlockLanes::<V, D>::of(geo, blk);
        count.tested += gn as u64;
        if gn == 1 {
            // One member (the usual gather group with time bins): its
            // row's distances serve the test and the pair.
            let row = group.row(0, &bl);
            if V::any(row.0) {
                let pb = inter.load(|f: &[T]| load_lanes::<V>(f, blk.start));
                evaluate(group, count, 0, &pb, row);
            }
            continue;
        }
        let mut hit = 0u32;
        for g in 0..gn {
            if V::any(group.row(g, &bl).0) {
                hit |= 1 << g;
            }
        }
        if hit == 0 {
            continue;
        }
        let pb = inter.load(|f: &[T]| load_lanes::<V>(f, blk.start));
        for g in 0..gn {
            if hit & (1 << g) != 0 {
                // Recomputed rather than kept: cheaper than spilling
                // GROUP distance vectors.
                let row = group.row(g, &bl);
                evaluate(group, count, g, &pb, row);
            }
        }
    }
    for (g, &a) in members.iter().enumerate() {
        let sums = group.sums(g);
        match out {
            Sink::Rows(rows) => {
                let row = &mut rows[(first + g) * len..(first + g + 1) * len];
                for (k, x) in row.iter_mut().enumerate() {
                    *x = sums.get(k);
                }
            }
            Sink::Slots(own, base) => {
                let i = a as usize - *base;
                for (k, o) in own.iter_mut().enumerate().take(len) {
                    o[i] = sums.get(k);
                }
            }
        }
    }
}

/// Where a gather piece writes its entries' sums: rows of `Acc::LEN` in
/// list order (copied into the outputs after the pieces), or straight into
/// the output slots at the entries' indices (slots that start at particle
/// `base`: a piece of an ascending list owns that range of them).
enum Sink<'a, T> {
    Rows(&'a mut [T]),
    Slots([&'a mut [T]; MAX_SLOTS], usize),
}

impl<'a, T> Sink<'a, T> {
    /// The sinks of the entries before `cut` and of those from it on
    /// (`at`: the index of entry `cut`, if there is one; `len` slots).
    fn split(self, cut: usize, at: Option<usize>, len: usize) -> (Self, Self) {
        match self {
            Sink::Rows(rows) => {
                let (l, r) = rows.split_at_mut(cut * len);
                (Sink::Rows(l), Sink::Rows(r))
            }
            Sink::Slots(mut own, base) => {
                // The right half's indices start at its first entry's
                // (the list ascends).
                let at = at.unwrap_or(base);
                let mut right: [&mut [T]; MAX_SLOTS] = Default::default();
                for (l, r) in own.iter_mut().zip(right.iter_mut()).take(len) {
                    (*l, *r) = std::mem::take(l).split_at_mut(at - base);
                }
                (Sink::Slots(own, base), Sink::Slots(right, at))
            }
        }
    }
}

/// The j-blocks of `segments` for a gather (offsets unused: a gather
/// writes no b side), without boxes: a gather's group holds the few
/// listed particles of one cell, whose rows' own distance masks cost less
/// than the blocks' boxes (README job, callgrind, 1 thread: boxes for
/// cells of 6 or more listed particles 37.51 G, never 36.89 G).
fn segment_blocks<T: Real, V: Num<Scalar = T>, const D: usize>(
    grid: &CellGrid<T, D>,
    geo: Geometry<'_, T, D>,
    segments: &[CellRun],
    blocks: &mut Vec<JBlock<T>>,
) {
    blocks.clear();
    for s in segments {
        let t = Target {
            start: grid.cell_start[s.first as usize],
            end: grid.cell_end[s.last as usize],
            image: s.image,
            offset: grid.cell_start[s.first as usize],
            own: true,
        };
        target_blocks::<T, V, D>(grid, geo, &t, false, blocks);
    }
}

/// Appends the j-blocks of target `t` (`LANES` b each, from its start; its
/// shift, sink and offsets). With `boxed` false they get no boxes (an
/// infinite one, which no group is beyond; see `segment_blocks`).
fn target_blocks<T: Real, V: Num<Scalar = T>, const D: usize>(
    grid: &CellGrid<T, D>,
    geo: Geometry<'_, T, D>,
    t: &Target,
    boxed: bool,
    blocks: &mut Vec<JBlock<T>>,
) {
    let inf = T::from_f64(f64::INFINITY);
    let shift = image_shift(grid, t.image);
    let (start, end) = (t.start as usize, t.end as usize);
    let mut b = start;
    while b < end {
        let count = (end - b).min(V::LANES);
        let offset = t.offset as usize + (b - start);
        blocks.push(if boxed {
            jblock::<T, V, D>(geo, b, count, shift, offset, t.own)
        } else {
            JBlock {
                start: b,
                count,
                shift,
                lo: [-inf; MAX_DIM],
                hi: [inf; MAX_DIM],
                h: inf,
                offset,
                own: t.own,
            }
        });
        b += V::LANES;
    }
}

/// Sorts the targets by particle index and joins those that continue each
/// other (same shift, same sink, contiguous there too): Morton order makes
/// neighbouring cells adjacent in memory often, and one run of blocks over
/// two cells fills the lanes better than two runs.
///
/// Only cells whose Morton keys follow each other are joined (not cells
/// that merely follow each other in memory because the cells between
/// them are empty): then the lanes a's sums are formed in are the same
/// in every window of the global order that holds the two cells, so a
/// rank of a distributed run forms them as one process does.
fn merge_targets<T: Real, const D: usize>(grid: &CellGrid<T, D>, targets: &mut Vec<Target>) {
    targets.sort_unstable_by_key(|t| t.start);
    let mut w = 0;
    for r in 0..targets.len() {
        let t = targets[r];
        if w > 0 {
            let last = &mut targets[w - 1];
            if last.end == t.start
                && follows(grid, last.end as usize - 1, t.start as usize)
                && last.own == t.own
                && last.offset + (last.end - last.start) == t.offset
                && last.image == t.image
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

/// Whether particle `b`'s cell is the one after particle `a`'s in Morton
/// order (keys one apart).
#[inline]
fn follows<T: Real, const D: usize>(grid: &CellGrid<T, D>, a: usize, b: usize) -> bool {
    let key = |i: usize| grid.key_of(grid.cell_of[i] as usize);
    key(a) + 1 == key(b)
}

/// The non-empty cells of `links` as targets (offset = start), after the
/// cell `own` itself when given.
fn link_targets<T: Real, const D: usize>(
    grid: &CellGrid<T, D>,
    own: Option<usize>,
    links: &[Link],
    targets: &mut Vec<Target>,
) {
    targets.clear();
    for (cell, image) in own
        .map(|c| (c, 0))
        .into_iter()
        .chain(links.iter().map(|l| (l.cell as usize, l.image)))
    {
        let r = grid.range(cell);
        if !r.is_empty() {
            targets.push(Target {
                start: r.start as u32,
                end: r.end as u32,
                image,
                offset: r.start as u32,
                own: true,
            });
        }
    }
}

/// Runs `f(x, own, scratch)` for the chunks `first..first + ranges.len()`
/// (their particle ranges), in parallel by halves: `own` are the first
/// `len` output slots over those chunks' particles, cut at the chunks;
/// `scratch` has one entry per chunk. Halving hands every task its pieces
/// without a Vec of them.
fn each_chunk<T: Send, S: Send>(
    ranges: &[(u32, u32)],
    first: usize,
    mut own: [&mut [T]; MAX_SLOTS],
    len: usize,
    scratch: &mut [S],
    f: &(impl Fn(usize, &mut [&mut [T]], &mut S) + Sync),
) {
    match ranges.len() {
        0 => {}
        1 => f(first, &mut own[..len], &mut scratch[0]),
        m => {
            let mid = m / 2;
            let cut = (ranges[mid].0 - ranges[0].0) as usize;
            let mut right: [&mut [T]; MAX_SLOTS] = Default::default();
            for (l, r) in own.iter_mut().zip(right.iter_mut()).take(len) {
                (*l, *r) = std::mem::take(l).split_at_mut(cut);
            }
            let (sl, sr) = scratch.split_at_mut(mid);
            crate::parallel::join(
                || each_chunk(&ranges[..mid], first, own, len, sl, f),
                || each_chunk(&ranges[mid..], first + mid, right, len, sr, f),
            );
        }
    }
}

/// The output slots as slices (the rest empty).
fn slots<T>(out: &mut [Vec<T>]) -> [&mut [T]; MAX_SLOTS] {
    let mut own: [&mut [T]; MAX_SLOTS] = Default::default();
    for (s, o) in own.iter_mut().zip(out.iter_mut()) {
        *s = &mut o[..];
    }
    own
}

/// Runs `f(list, sink, scratch)` on `scratch.len()` near-equal pieces of
/// `list`, in parallel by halves; each piece has its own scratch entry.
/// When the list ascends, the pieces own disjoint index ranges of `out`
/// (split off safely) and write their entries' sums there; else each
/// writes rows to its piece of `buf` (`len` per entry), copied into `out`
/// at the entries' indices after all of them.
fn each_piece<T: Send + Copy + Default, S: Send>(
    list: &[u32],
    buf: &mut Vec<T>,
    len: usize,
    out: &mut [Vec<T>],
    scratch: &mut [S],
    f: &(impl Fn(&[u32], &mut Sink<'_, T>, &mut S) + Sync),
) {
    if list.windows(2).all(|w| w[0] < w[1]) {
        pieces_into(list, Sink::Slots(slots(out), 0), len, scratch, f);
    } else {
        // Every entry is written by the pieces: grown, not cleared.
        let need = list.len() * len;
        if buf.len() < need {
            buf.resize(need, T::default());
        }
        pieces_into(list, Sink::Rows(&mut buf[..need]), len, scratch, f);
        copy_out(list, &buf[..need], len, &mut slots(out));
    }
}

/// `each_piece`'s halving: each half of the pieces gets its half of the
/// list and of the sink.
fn pieces_into<T: Send + Copy, S: Send>(
    list: &[u32],
    mut sink: Sink<'_, T>,
    len: usize,
    scratch: &mut [S],
    f: &(impl Fn(&[u32], &mut Sink<'_, T>, &mut S) + Sync),
) {
    if scratch.len() <= 1 {
        if let Some(s) = scratch.first_mut() {
            f(list, &mut sink, s);
        }
        return;
    }
    let mid = scratch.len() / 2;
    let cut = list.len() * mid / scratch.len();
    let (l0, l1) = list.split_at(cut);
    let (s0, s1) = scratch.split_at_mut(mid);
    let (k0, k1) = sink.split(cut, l1.first().map(|&a| a as usize), len);
    crate::parallel::join(
        || pieces_into(l0, k0, len, s0, f),
        || pieces_into(l1, k1, len, s1, f),
    );
}

/// Each entry's `len`-wide row of `buf` into the slots `own`, at the
/// entry's index.
fn copy_out<T: Copy>(list: &[u32], buf: &[T], len: usize, own: &mut [&mut [T]; MAX_SLOTS]) {
    for (&a, row) in list.iter().zip(buf.chunks(len.max(1))) {
        for (o, &x) in own.iter_mut().zip(row) {
            o[a as usize] = x;
        }
    }
}

/// Gather list entries per piece at least (a piece pays for a task: a
/// steal by the awake second worker, see `simulation::pool`).
const GATHER_MIN_PIECE: usize = 16;

/// One cell of a chunk as the symmetric pass visits it.
#[derive(Debug, Clone, Copy)]
struct CellVisit {
    /// The cell's particles `start..end`.
    start: u32,
    end: u32,
    /// The end of the cell's own run of pairs a < b (past `end` when the
    /// run continues into the cell that follows it in memory and in Morton
    /// order).
    run_end: u32,
    /// Its targets, a range of the chunk's `targets`.
    targets: (u32, u32),
}

/// The cells of chunk `x` with their runs and targets (the sinks of their b
/// side: the chunk's own output or its halo buffer), into `scratch`.
fn plan_chunk<T: Real, const D: usize>(
    grid: &CellGrid<T, D>,
    sched: &Schedule,
    x: usize,
    scratch: &mut ChunkScratch<T>,
) {
    let halo = &sched.halo[x];
    let base = sched.chunk_range[x].0 as usize;
    let (c0, c1) = sched.chunk_cells[x];
    scratch.cells.clear();
    scratch.targets.clear();
    let one = &mut scratch.cell_targets;
    for p in c0 as usize..c1 as usize {
        let cell = grid.occupied[p] as usize;
        link_targets(grid, None, grid.half(p), one);
        for t in one.iter_mut() {
            let nb = grid.cell_of[t.start as usize] as usize;
            if sched.chunk_of_cell[nb] == x as u32 {
                t.offset = t.start - base as u32;
            } else {
                let key = crate::schedule::cell_key(grid, nb as u32);
                let i = halo
                    .cells
                    .binary_search_by_key(&key, |&c| crate::schedule::cell_key(grid, c))
                    .unwrap();
                (t.own, t.offset) = (false, halo.offset[i]);
            }
        }
        merge_targets(grid, one);
        // The cell's own pairs a < b continue into a target that follows
        // it in memory and in Morton order, unshifted and in the own
        // output.
        let range = grid.range(cell);
        let mut run_end = range.end;
        if let Some(i) = one.iter().position(|t| {
            t.start as usize == range.end
                && t.own
                && t.image == 0
                && follows(grid, range.end - 1, t.start as usize)
        }) {
            run_end = one.remove(i).end as usize;
        }
        let t0 = scratch.targets.len() as u32;
        scratch.targets.extend_from_slice(one);
        scratch.cells.push(CellVisit {
            start: range.start as u32,
            end: range.end as u32,
            run_end: run_end as u32,
            targets: (t0, scratch.targets.len() as u32),
        });
    }
}

/// What one chunk of the symmetric pass keeps between passes.
#[derive(Debug, Default)]
struct ChunkScratch<T> {
    /// b's side for the halo cells, one buffer per slot.
    halo: Vec<Vec<T>>,
    /// The chunk's cells in visiting order, with their own runs and targets:
    /// made once per plan of the schedule (a new grid or new links) and
    /// walked by every symmetric pass until the next (the density pass, its
    /// re-passes, the force pass).
    cells: Vec<CellVisit>,
    /// The targets of every cell of `cells`, one after the other.
    targets: Vec<Target>,
    /// The schedule plan `cells` and `targets` were made for.
    planned_for: Option<(u64, usize)>,
    /// The j-blocks of the cell being visited (and of its own run).
    blocks: Vec<JBlock<T>>,
    /// Scratch of `plan_chunk`: one cell's targets.
    cell_targets: Vec<Target>,
    /// The chunk's lane use in the current pass.
    count: LaneUse,
}

/// What one piece of a gather keeps between passes.
#[derive(Debug, Default)]
struct GatherScratch<T> {
    /// The j-blocks of the neighbour segments of the cell being visited.
    blocks: Vec<JBlock<T>>,
    /// The piece's lane use in the current pass.
    count: LaneUse,
}

/// The merged neighbour segments ([`link_targets`], [`merge_targets`]) of
/// the cells the gathers visited, by cells ([`CellRun`]), kept while the
/// grid keeps its links (its link generation): the passes of one step (the
/// h iteration's, the refresh of the inactive neighbours, the force pass)
/// and of the sub-steps until the next link visit the same cells, and made
/// once they are a lookup.
#[derive(Debug, Default)]
struct SegmentCache {
    /// The grid's link generation the segments belong to.
    generation: u64,
    /// Per occupied cell (position in `occupied`), its range in
    /// `segments`; `u32::MAX` at the start where not made yet.
    at: Vec<(u32, u32)>,
    segments: Vec<CellRun>,
    /// The cells (linear index, position in `occupied`) `cover` makes
    /// (scratch).
    todo: Vec<(u32, u32)>,
    /// Per parallel piece of `todo`, its cells' segments (scratch).
    pieces: Vec<CoverPiece>,
}

/// The segments one piece of `SegmentCache::cover` made: per cell its
/// number of them, and all of them in the cells' order.
#[derive(Debug, Default)]
struct CoverPiece {
    one: Vec<Target>,
    counts: Vec<u32>,
    runs: Vec<CellRun>,
}

/// Cells per piece of `SegmentCache::cover` at least (a cell's segments
/// take some hundred instructions).
const COVER_MIN_PIECE: usize = 64;

/// A merged neighbour segment by its cells: the particles of cells `first`
/// to `last` (linear indices; cells whose Morton keys follow each other,
/// so their particles are one range) in periodic image `image`. By cells
/// rather than particle ranges, it stands while the links do (a sort that
/// moves particles between cells moves the ranges, not which cells merge:
/// two occupied cells with consecutive keys are always adjacent).
#[derive(Debug, Clone, Copy)]
struct CellRun {
    first: u32,
    last: u32,
    image: u32,
}

impl SegmentCache {
    /// Makes the segments of every cell of `list` not made yet (for the
    /// grid's current links).
    fn cover<T: Real, const D: usize>(&mut self, grid: &CellGrid<T, D>, list: &[u32]) {
        if self.generation != grid.link_generation || self.at.len() != grid.occupied.len() {
            self.generation = grid.link_generation;
            self.at.clear();
            self.at.resize(grid.occupied.len(), (u32::MAX, 0));
            self.segments.clear();
        }
        // The cells not made yet, each once (marked as listed).
        self.todo.clear();
        for (c, p) in grid.cells_of(list) {
            if self.at[p].0 == u32::MAX {
                self.at[p].0 = u32::MAX - 1;
                self.todo.push((c as u32, p as u32));
            }
        }
        if self.todo.is_empty() {
            return;
        }
        // Their segments in parallel pieces (each cell's its own: the same
        // whichever piece makes them), then appended in the pieces' order.
        let pieces = pieces_for(self.todo.len(), COVER_MIN_PIECE);
        if self.pieces.len() < pieces {
            self.pieces.resize_with(pieces, Default::default);
        }
        let per = self.todo.len().div_ceil(pieces);
        cover_pieces(grid, &mut self.pieces[..pieces], &self.todo, per);
        for (piece, cells) in self.pieces.iter().zip(self.todo.chunks(per)) {
            let mut start = self.segments.len() as u32;
            self.segments.extend_from_slice(&piece.runs);
            for (&(_, p), &n) in cells.iter().zip(&piece.counts) {
                self.at[p as usize] = (start, start + n);
                start += n;
            }
        }
    }

    /// The segments of the occupied cell at position `p` (after `cover`).
    fn of(&self, p: usize) -> &[CellRun] {
        let (s, e) = self.at[p];
        &self.segments[s as usize..e as usize]
    }
}

/// How many pieces `len` entries make with at least `min` in each, a few
/// per thread.
fn pieces_for(len: usize, min: usize) -> usize {
    len.div_ceil(min)
        .min(8 * rayon::current_num_threads())
        .max(1)
}

/// The segments of the cells `todo`, `per` of them into each of `pieces`
/// (halves of the pieces in parallel).
fn cover_pieces<T: Real, const D: usize>(
    grid: &CellGrid<T, D>,
    pieces: &mut [CoverPiece],
    todo: &[(u32, u32)],
    per: usize,
) {
    if pieces.len() > 1 {
        let half = pieces.len() / 2;
        let (l, r) = pieces.split_at_mut(half);
        let (tl, tr) = todo.split_at((half * per).min(todo.len()));
        crate::parallel::join(
            || cover_pieces(grid, l, tl, per),
            || cover_pieces(grid, r, tr, per),
        );
        return;
    }
    let Some(piece) = pieces.first_mut() else {
        return;
    };
    piece.counts.clear();
    piece.runs.clear();
    for &(c, p) in todo {
        let one = &mut piece.one;
        link_targets(grid, Some(c as usize), grid.full(p as usize), one);
        merge_targets(grid, one);
        piece.counts.push(one.len() as u32);
        piece.runs.extend(one.iter().map(|t: &Target| CellRun {
            first: grid.cell_of[t.start as usize],
            last: grid.cell_of[t.end as usize - 1],
            image: t.image,
        }));
    }
}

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
    /// Per chunk (at least as many as the schedule has).
    chunks: Vec<ChunkScratch<T>>,
    /// The rows of a gather over a list that does not ascend.
    gather_buf: Vec<T>,
    /// Per piece of a gather.
    segments: Vec<GatherScratch<T>>,
    /// The merged neighbour segments of the cells gathers visited.
    visited: SegmentCache,
    /// Lane use of the lane passes since the caller last reset it.
    pub lane_use: LaneUse,
}

impl<T: Real> Engine<T> {
    /// An engine with the default chunk size.
    pub fn new() -> Self {
        Engine {
            schedule: Schedule::new(DEFAULT_CHUNK_PARTICLES),
            chunks: Vec::new(),
            gather_buf: Vec::new(),
            segments: Vec::new(),
            visited: SegmentCache::default(),
            lane_use: LaneUse::default(),
        }
    }

    /// Symmetric pass on lanes of `V` (same meaning as [`symmetric_scalar`]).
    ///
    /// Phase 1, one task per chunk: all cell pairs of the chunk's cells, b's
    /// side written to the chunk's own output or to its halo buffer (cells
    /// of other chunks). Phase 2, one task per chunk: add the halo buffers
    /// of the other chunks that hold this chunk's cells, in chunk order.
    #[inline(never)]
    pub fn symmetric<V: Num<Scalar = T>, const D: usize, I: Interaction<T, D>>(
        &mut self,
        grid: &CellGrid<T, D>,
        geo: Geometry<'_, T, D>,
        inter: &I,
        out: &mut [Vec<T>],
    ) {
        let len = <I::Acc<T> as Accum<T>>::LEN;
        assert!(len <= MAX_SLOTS && D <= MAX_DIM);
        let n = geo.h.len();
        let zero = T::splat(Default::default());
        for o in out.iter_mut() {
            o.resize(n, zero);
        }
        self.schedule.plan_if_changed(grid, n);
        let sched = &self.schedule;
        let chunks = sched.chunk_range.len();
        // Grown, never shrunk: the buffers inside keep their memory.
        if self.chunks.len() < chunks {
            self.chunks.resize_with(chunks, Default::default);
        }
        let phase1 = |x: usize, own: &mut [&mut [T]], scratch: &mut ChunkScratch<T>| {
            let planned = sched.planned_for();
            if scratch.planned_for != Some(planned) {
                plan_chunk(grid, sched, x, scratch);
                scratch.planned_for = Some(planned);
            }
            let halo = &sched.halo[x];
            let halo_len = *halo.offset.last().unwrap_or(&0) as usize;
            if scratch.halo.len() < len {
                scratch.halo.resize_with(len, Vec::new);
            }
            let hb = &mut scratch.halo[..len];
            for v in hb.iter_mut() {
                v.clear();
                v.resize(halo_len + MAX_LANES, zero);
            }
            for s in own.iter_mut() {
                s.fill(zero);
            }
            let base = sched.chunk_range[x].0 as usize;
            let ChunkScratch {
                cells,
                targets,
                blocks,
                count,
                ..
            } = scratch;
            *count = LaneUse::default();
            // One group for the chunk, refilled per group of a cell: its
            // arrays are kilobytes, too many to set up per cell.
            let mut group = Group::<T, V, D, I>::empty(inter);
            for c in cells.iter() {
                symmetric_cell::<T, V, D, I>(
                    grid,
                    inter,
                    geo,
                    &mut group,
                    c.start as usize..c.run_end as usize,
                    c.end as usize,
                    base,
                    &targets[c.targets.0 as usize..c.targets.1 as usize],
                    blocks,
                    count,
                    own,
                    hb,
                );
            }
        };
        let ranges = &sched.chunk_range[..];
        each_chunk(
            ranges,
            0,
            slots(&mut out[..len]),
            len,
            &mut self.chunks[..chunks],
            &phase1,
        );
        for c in &self.chunks[..chunks] {
            self.lane_use.add(&c.count);
        }
        let scratch = &self.chunks;
        let phase2 = |y: usize, own: &mut [&mut [T]], _: &mut ()| {
            let base = sched.chunk_range[y].0 as usize;
            for &(x, i) in &sched.incoming[y] {
                let halo = &sched.halo[x as usize];
                let r = grid.range(halo.cells[i as usize] as usize);
                let src = halo.offset[i as usize] as usize;
                for (k, s) in own.iter_mut().enumerate() {
                    let from = &scratch[x as usize].halo[k][src..src + r.len()];
                    let to = &mut s[r.start - base..r.end - base];
                    for (t, &f) in to.iter_mut().zip(from) {
                        *t = combine::<T, I::Acc<T>>(k, *t, f);
                    }
                }
            }
        };
        // A Vec of () never allocates.
        let mut units = vec![(); chunks];
        each_chunk(ranges, 0, slots(&mut out[..len]), len, &mut units, &phase2);
    }

    /// Gather pass on lanes of `V` (same meaning as [`gather_scalar`]), in
    /// parallel over `list`. Needs the grid's full links.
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
        assert!(D <= MAX_DIM);
        let zero = T::splat(Default::default());
        for o in out.iter_mut() {
            o.resize(geo.h.len(), zero);
        }
        // A few pieces per thread (each particle's sum is its own, so the
        // split does not change the result).
        let pieces = pieces_for(list.len(), GATHER_MIN_PIECE);
        if self.segments.len() < pieces {
            self.segments.resize_with(pieces, Default::default);
        }
        self.visited.cover(grid, list);
        let visited = &self.visited;
        let piece = |list: &[u32], sink: &mut Sink<'_, T>, scratch: &mut GatherScratch<T>| {
            let GatherScratch { blocks, count } = scratch;
            *count = LaneUse::default();
            let mut group = Group::<T, V, D, I>::empty(inter);
            let mut cell = usize::MAX;
            let mut i = 0;
            while i < list.len() {
                let c = grid.cell_of[list[i] as usize] as usize;
                if c != cell {
                    let segments = visited.of(grid.occupied_pos[c] as usize);
                    segment_blocks::<T, V, D>(grid, geo, segments, blocks);
                    cell = c;
                }
                // The next entries of the same cell, GROUP at most.
                let mut j = i + 1;
                while j < list.len()
                    && j - i < GROUP
                    && grid.cell_of[list[j] as usize] as usize == c
                {
                    j += 1;
                }
                gather_group::<T, V, D, I>(
                    geo,
                    inter,
                    blocks,
                    &list[i..j],
                    &mut group,
                    sink,
                    i,
                    count,
                );
                i = j;
            }
        };
        each_piece(
            list,
            &mut self.gather_buf,
            len,
            out,
            &mut self.segments[..pieces],
            &piece,
        );
        for c in &self.segments[..pieces] {
            self.lane_use.add(&c.count);
        }
    }
}
