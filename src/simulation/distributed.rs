//! A simulation spread over ranks (docs/ARCHITECTURE.md, "Beyond one
//! machine").
//!
//! The particles of the whole run have one order, the single process's:
//! sorted (stably) by the Morton key of their cell. Rank r owns the cells
//! whose keys lie in `split[r]..split[r + 1]`, so its particles are a
//! contiguous piece of that order, and the ranks' pieces concatenated in
//! rank order are the whole. Inside a force computation a rank also holds
//! copies (ghosts) of the whole cells of other ranks that can link to its
//! own; then its cells, their links and their chunks are those of the
//! single process, and every sum of its particles is formed in the
//! single-process order: bitwise the single-process result, for any
//! number of ranks.

use super::neighbours::{cell_support, REACH_MARGIN};
use super::pool::in_pool;
use super::*;
use crate::comm::{self, Comm, Wire};
use crate::morton;
use crate::schedule::{cell_cost, chunk_ids};
use crate::timebins::NOT_WOKEN;
use std::ops::Range;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;

/// Imbalance of the work per rank (largest over mean, less one) above
/// which the ranks' ranges are cut anew.
pub const REBALANCE_ABOVE: f64 = 0.10;

/// Halo and communication counters of one rank, summed over its force
/// computations.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HaloStats {
    /// Force computations counted.
    pub computations: u64,
    /// Particles owned, summed.
    pub owned: u64,
    /// Ghost particles held, summed.
    pub ghosts: u64,
    /// Bytes this rank sent to others (migration, ghosts, refreshes).
    pub bytes_sent: u64,
    /// Seconds in communication (packing, exchanges, unpacking).
    pub seconds: f64,
    /// Times the ranges were cut anew by work.
    pub rebalances: u64,
    /// Particles received from other ranks after the first distribution:
    /// they moved into this rank's cells (or their cells were given to it).
    pub migrated: u64,
}

/// The ranks of a distributed run and this rank's share.
pub(crate) struct Dist {
    pub(super) comm: Arc<dyn Comm>,
    /// Particles over all ranks.
    pub(super) n_global: u64,
    /// Owned particles on the lower ranks: the whole run's index of this
    /// rank's first one.
    first: u64,
    /// Rank r owns the cells with keys in `split[r]..split[r + 1]`.
    split: Vec<u64>,
    /// The grid the splitters were cut for (dims, origin, cell size).
    split_plan: Vec<u64>,
    /// While ghosts are held: the local range of the owned particles.
    pub(super) owned: Option<Range<usize>>,
    /// Per rank, the owned particles (from the owned range's start) sent
    /// to it as ghosts: whole cells in order.
    send: Vec<Vec<u32>>,
    /// Per rank, the local indices of the ghosts received from it.
    recv: Vec<Vec<u32>>,
    pub(super) halo: HaloStats,
}

impl Dist {
    fn new(comm: Arc<dyn Comm>, n_global: u64, first: u64) -> Self {
        let r = comm.size();
        Dist {
            comm,
            n_global,
            first,
            split: Vec::new(),
            split_plan: Vec::new(),
            owned: None,
            send: vec![Vec::new(); r],
            recv: vec![Vec::new(); r],
            halo: HaloStats::default(),
        }
    }

    /// An exchange over the ghost lists: `put(r, sent, received, out)`
    /// writes the message to rank r (`sent` and `received` the ghost
    /// lists with it); the messages received, by rank (this rank's empty).
    fn exchange_with(
        &mut self,
        mut put: impl FnMut(usize, &[u32], &[u32], &mut Vec<u8>),
    ) -> Vec<Vec<u8>> {
        let me = self.comm.rank();
        let mut send: Vec<Vec<u8>> = vec![Vec::new(); self.comm.size()];
        for (r, out) in send.iter_mut().enumerate() {
            if r != me {
                put(r, &self.send[r], &self.recv[r], out);
            }
        }
        self.exchange(send)
    }

    /// All ranks exchange `send` (timed and counted).
    fn exchange(&mut self, send: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        let me = self.comm.rank();
        self.halo.bytes_sent += send
            .iter()
            .enumerate()
            .filter(|&(r, _)| r != me)
            .map(|(_, b)| b.len() as u64)
            .sum::<u64>();
        self.comm.all_to_all(send)
    }
}

/// One value of the particles' type on the wire (f32 as f32).
#[inline]
fn put_real<T: Real>(x: T, out: &mut Vec<u8>) {
    if std::mem::size_of::<T>() == 4 {
        (x.to_f64() as f32).put(out);
    } else {
        x.to_f64().put(out);
    }
}

fn real_bytes<T: Real>() -> usize {
    if std::mem::size_of::<T>() == 4 {
        4
    } else {
        8
    }
}

#[inline]
fn get_real<T: Real>(b: &[u8]) -> T {
    if b.len() == 4 {
        T::from_f64(f32::get(b) as f64)
    } else {
        T::from_f64(f64::get(b))
    }
}

/// Every field of the particles `idx` (in that order), as bytes.
fn pack<T: Real, const D: usize>(p: &mut Particles<T, D>, idx: &[u32], out: &mut Vec<u8>) {
    out.reserve(8 + idx.len() * (real_fields(p) * real_bytes::<T>() + 24));
    (idx.len() as u64).put(out);
    p.for_each_real_field(|_, f| {
        for &i in idx {
            put_real(f[i as usize], out);
        }
    });
    for field in [&p.id, &p.step_begin, &p.step_end] {
        for &i in idx {
            field[i as usize].put(out);
        }
    }
}

/// The number of real fields of the particles.
fn real_fields<T: Real, const D: usize>(p: &mut Particles<T, D>) -> usize {
    let mut k = 0;
    p.for_each_real_field(|_, _| k += 1);
    k
}

/// Calls `put(field, j, value)` for every value of a [`pack`] message
/// (field-major: the real fields, then id, step_begin, step_end), through
/// `reals` for the real fields and `ints` for the others.
fn unpack<T: Real, const D: usize>(
    p: &mut Particles<T, D>,
    b: &[u8],
    mut reals: impl FnMut(&mut Vec<T>, usize, T),
    mut ints: impl FnMut(&mut Vec<u64>, usize, u64),
) -> usize {
    let n = u64::get(&b[..8]) as usize;
    let w = real_bytes::<T>();
    let fields = real_fields(p);
    assert_eq!(
        b.len(),
        8 + n * (fields * w + 24),
        "a particle message of another layout"
    );
    let mut k = 0;
    p.for_each_real_field(|_, f| {
        let base = 8 + k * n * w;
        for j in 0..n {
            reals(f, j, get_real(&b[base + j * w..base + (j + 1) * w]));
        }
        k += 1;
    });
    let base = 8 + fields * n * w;
    for (m, f) in [&mut p.id, &mut p.step_begin, &mut p.step_end]
        .into_iter()
        .enumerate()
    {
        let at = base + m * n * 8;
        for j in 0..n {
            ints(f, j, u64::get(&b[at + j * 8..at + j * 8 + 8]));
        }
    }
    n
}

/// Appends the particles of a [`pack`] message.
fn unpack_append<T: Real, const D: usize>(p: &mut Particles<T, D>, b: &[u8]) {
    unpack(p, b, |f, _, v| f.push(v), |f, _, v| f.push(v));
}

/// Overwrites the particles `at` with those of a [`pack`] message.
fn unpack_into<T: Real, const D: usize>(p: &mut Particles<T, D>, b: &[u8], at: &[u32]) {
    let n = unpack(
        p,
        b,
        |f, j, v| f[at[j] as usize] = v,
        |f, j, v| f[at[j] as usize] = v,
    );
    assert_eq!(n, at.len(), "a refresh of other ghosts than were sent");
}

/// Appends the particles `idx` of `from` to `to`.
fn append_selected<T: Real, const D: usize>(
    to: &mut Particles<T, D>,
    from: &mut Particles<T, D>,
    idx: &[u32],
) {
    for ((_, t), (_, f)) in to.real_fields_mut().into_iter().zip(from.real_fields_mut()) {
        t.extend(idx.iter().map(|&i| f[i as usize]));
    }
    for (t, f) in [
        (&mut to.id, &from.id),
        (&mut to.step_begin, &from.step_begin),
        (&mut to.step_end, &from.step_end),
    ] {
        t.extend(idx.iter().map(|&i| f[i as usize]));
    }
}

/// Keeps the particles in `keep` only.
fn keep_range<T: Real, const D: usize>(p: &mut Particles<T, D>, keep: Range<usize>) {
    p.for_each_real_field(|_, f| {
        f.truncate(keep.end);
        f.drain(..keep.start);
    });
    for f in [&mut p.id, &mut p.step_begin, &mut p.step_end] {
        f.truncate(keep.end);
        f.drain(..keep.start);
    }
}

/// The Morton key of every particle's cell in `grid`.
fn keys_of<T: Real, const D: usize>(grid: &CellGrid<T, D>, p: &Particles<T, D>) -> Vec<u64> {
    (0..p.len())
        .map(|i| morton::key(grid.coords_of(std::array::from_fn(|a| p.pos[a][i]))))
        .collect()
}

/// A fingerprint of the cells of `grid` (keys mean the same cells only
/// for the same fingerprint).
fn plan_of<T: Real, const D: usize>(grid: &CellGrid<T, D>) -> Vec<u64> {
    let mut v = Vec::new();
    for a in 0..D {
        v.push(grid.dims[a] as u64);
        v.push(grid.origin[a].to_f64().to_bits());
        v.push(grid.cell_size[a].to_f64().to_bits());
    }
    v
}

impl<T: Real, const D: usize> Simulation<T, D> {
    /// A simulation over the ranks of `comm` (collective). Rank r passes
    /// its contiguous share of the particles, in the order a single
    /// process would be given them (ranks 0, 1, ... concatenated); every
    /// result is then bitwise the one [`Simulation::new`] gives with all
    /// of them, with a global step or time bins. Errors on any rank stop
    /// every rank ([`comm::agree`]).
    pub fn new_distributed(
        particles: Particles<T, D>,
        domain: Domain<T, D>,
        config: Config,
        comm: Arc<dyn Comm>,
    ) -> Result<Self> {
        if comm.size() == 1 {
            return Self::new(particles, domain, config);
        }
        // Every fallible piece inside is agreed on where it happens.
        super::compiled::new(particles, domain, config, Some(comm))
    }

    pub(super) fn new_on_ranks(
        particles: Particles<T, D>,
        domain: Domain<T, D>,
        config: Config,
        comm: Arc<dyn Comm>,
    ) -> Result<Self> {
        let c = &*comm;
        let local = (|| {
            config.validate()?;
            check_config_dim::<D>(&config)?;
            thread_pool(&config)
        })();
        let pool = comm::agree(c, local)?;
        let zero = T::splat(Default::default());
        let all_zero = !comm::any(c, particles.h.iter().any(|&h| h != zero));
        let (first, n_global) = comm::exscan_u64(c, particles.len() as u64);
        if n_global == 0 {
            return Err(Error::Empty);
        }
        crate::particles::check_count(n_global as usize)?;
        let valid = if particles.is_empty() {
            Ok(())
        } else {
            particles.validate(&domain, !all_zero)
        };
        // The share's index is its place after `first` in the whole input.
        comm::agree(c, valid.map_err(|e| e.map_index(|i| first as usize + i)))?;
        let mut sim = Self::assemble(particles, domain, config, 0.0, 0, 0.0, pool);
        sim.dist = Some(Dist::new(comm.clone(), n_global, first));
        if all_zero {
            let h = sim.estimate_h();
            sim.agreed(h)?;
        }
        sim.start_state();
        let forces = sim.first_forces();
        sim.agreed(forces)?;
        sim.next_dt = sim.courant_dt()?;
        Ok(sim)
    }

    /// [`Simulation::restore`] over the ranks of `comm` (collective), each
    /// with its contiguous share of the checkpoint's particles (in the
    /// checkpoint's order): the run continues as the single process would.
    pub fn restore_distributed(
        particles: Particles<T, D>,
        domain: Domain<T, D>,
        config: Config,
        time: f64,
        steps: u64,
        next_dt: f64,
        comm: Arc<dyn Comm>,
    ) -> Result<Self> {
        if comm.size() == 1 {
            return Self::restore(particles, domain, config, time, steps, next_dt);
        }
        let c = &*comm;
        let (first, n_global) = comm::exscan_u64(c, particles.len() as u64);
        let local = (|| {
            if n_global == 0 {
                return Err(Error::Empty);
            }
            if particles.is_empty() {
                config.validate()?;
                check_config_dim::<D>(&config)?;
                Ok(None)
            } else {
                Self::restore(particles, domain, config.clone(), time, steps, next_dt).map(Some)
            }
        })();
        let local = local.map_err(|e| e.map_index(|i| first as usize + i));
        let restored = comm::agree(c, local)?;
        let mut sim = match restored {
            Some(s) => s,
            None => {
                let pool = thread_pool(&config)?;
                Self::assemble(
                    Particles::zeros(0),
                    domain,
                    config,
                    time,
                    steps,
                    next_dt,
                    pool,
                )
            }
        };
        sim.dist = Some(Dist::new(comm.clone(), n_global, first));
        Ok(sim)
    }

    /// The whole simulation on rank 0, as one process would hold it (the
    /// particles in its order, the time, steps, next step and counters),
    /// for writing outputs with the single-process code; `None` on the
    /// other ranks. Collective in a distributed run.
    pub fn gathered(&self) -> Result<Option<Simulation<T, D>>> {
        let Some(d) = &self.dist else {
            return self.copy_with(self.particles.clone()).map(Some);
        };
        let c = &*d.comm;
        let mut mine = self.particles.clone();
        let idx: Vec<u32> = (0..mine.len() as u32).collect();
        let mut send = vec![Vec::new(); c.size()];
        pack(&mut mine, &idx, &mut send[0]);
        let got = c.all_to_all(send);
        if c.rank() != 0 {
            return Ok(None);
        }
        let mut all = Particles::zeros(0);
        for b in &got {
            unpack_append(&mut all, b);
        }
        self.copy_with(all).map(Some)
    }

    /// A single-process simulation with `particles` and this one's state.
    fn copy_with(&self, particles: Particles<T, D>) -> Result<Simulation<T, D>> {
        let mut s = Self::restore(
            particles,
            self.domain,
            self.config.clone(),
            self.time,
            self.steps,
            self.next_dt,
        )?;
        s.updates = self.updates;
        s.stats = self.stats;
        s.block = self.block;
        Ok(s)
    }

    /// This rank's halo and communication counters (None in one process).
    pub fn halo_stats(&self) -> Option<HaloStats> {
        self.dist.as_ref().map(|d| d.halo)
    }

    /// The ranks' communicator, in a distributed run.
    pub(super) fn comm(&self) -> Option<&dyn Comm> {
        self.dist.as_ref().map(|d| &*d.comm)
    }

    /// The number of particles over all ranks (this process's in one).
    pub fn total_particles(&self) -> usize {
        self.n_total()
    }

    /// The number of particles over all ranks.
    pub(super) fn n_total(&self) -> usize {
        self.dist
            .as_ref()
            .map_or(self.particles.len(), |d| d.n_global as usize)
    }

    /// The range of the particles this rank owns (all of them outside a
    /// force computation).
    pub(super) fn owned(&self) -> Range<usize> {
        self.dist
            .as_ref()
            .and_then(|d| d.owned.clone())
            .unwrap_or(0..self.particles.len())
    }

    /// `rebuild_grid` of a distributed run: the cells of the whole run,
    /// the particles sorted into them and sent to the ranks owning them,
    /// ghosts of the cells within reach of other ranks, links and chunks.
    pub(super) fn rebuild_grid_distributed(&mut self) -> Result<()> {
        let start = Instant::now();
        let typical = self.check_h()?;
        let support = T::from_f64(cell_support(typical));
        let d = self.dist.as_mut().expect("a distributed run");
        let c = &*d.comm.clone();
        let p = &self.particles;
        let mut lo = [f64::INFINITY; D];
        let mut hi = [f64::INFINITY; D];
        for a in 0..D {
            for &x in &p.pos[a] {
                lo[a] = lo[a].min(x.to_f64());
                hi[a] = hi[a].min(-x.to_f64());
            }
        }
        let lo = comm::min_f64(c, lo);
        let hi = comm::min_f64(c, hi);
        let bounds = std::array::from_fn(|a| (lo[a], -hi[a]));
        let planned = self
            .grid
            .plan_with(&self.domain, bounds, d.n_global as usize, support);
        comm::agree(c, planned)?;
        let t0 = Instant::now();
        let plan = plan_of(&self.grid);
        if d.split_plan != plan {
            let keys = keys_of(&self.grid, &self.particles);
            d.split = sample_splitters(c, &keys, d.n_global);
            d.split_plan = plan;
        }
        d.halo.seconds += t0.elapsed().as_secs_f64();
        self.migrate();
        self.place_ghosts();
        if self.imbalance() > REBALANCE_ABOVE {
            let split = self.work_splitters();
            let d = self.dist.as_mut().expect("a distributed run");
            if split != d.split {
                d.split = split;
                d.halo.rebalances += 1;
                self.drop_ghosts();
                self.migrate();
                self.place_ghosts();
            }
        }
        let (owned, held) = (self.owned().len() as u64, self.particles.len() as u64);
        let d = self.dist.as_mut().expect("a distributed run");
        d.halo.computations += 1;
        d.halo.owned += owned;
        d.halo.ghosts += held - owned;
        self.stats.time_neighbours += start.elapsed().as_secs_f64();
        Ok(())
    }

    /// Sends every particle to the rank owning its cell; each rank then
    /// holds its own, sorted, in the single-process order (whatever each
    /// rank sends keeps its order, and the pieces arrive in rank order).
    fn migrate(&mut self) {
        let t0 = Instant::now();
        let d = self.dist.as_mut().expect("a distributed run");
        let c = d.comm.clone();
        let (me, ranks) = (c.rank(), c.size());
        let keys = keys_of(&self.grid, &self.particles);
        let mut lists = vec![Vec::new(); ranks];
        for (i, &k) in keys.iter().enumerate() {
            let to = d.split.partition_point(|&s| s <= k) - 1;
            lists[to.min(ranks - 1)].push(i as u32);
        }
        let p = &mut self.particles;
        let mut send: Vec<Vec<u8>> = vec![Vec::new(); ranks];
        for (r, l) in lists.iter().enumerate() {
            if r != me {
                pack(p, l, &mut send[r]);
            }
        }
        let got = d.exchange(send);
        let count = |b: &[u8]| if b.len() < 8 { 0 } else { u64::get(&b[..8]) };
        let arrived: u64 = got.iter().map(|b| count(b)).sum();
        let left = p.len() - lists[me].len();
        if arrived > 0 || left > 0 {
            // In rank order: the particles from lower ranks, the kept ones,
            // those from higher ranks.
            let mut all = Particles::zeros(0);
            for (r, b) in got.iter().enumerate() {
                if r == me {
                    append_selected(&mut all, p, &lists[me]);
                } else {
                    unpack_append(&mut all, b);
                }
            }
            self.particles = all;
        }
        if d.halo.computations > 0 {
            d.halo.migrated += arrived;
        }
        d.first = comm::exscan_u64(&*c, self.particles.len() as u64).0;
        d.owned = None;
        d.halo.seconds += t0.elapsed().as_secs_f64();
        let (grid, particles, scratch) = (&mut self.grid, &mut self.particles, &mut self.scratch);
        in_pool(&self.pool, || {
            grid.sort_and_fill(particles, scratch);
            // The reaches pick the ghosts; the links follow with them.
            grid.reaches(&particles.h, REACH_MARGIN);
        });
    }

    /// Receives the ghosts: the whole cells of other ranks that may link to
    /// this rank's cells (a cell and a box of another rank's cells are
    /// closer than the larger of their reaches, periodic images included),
    /// merged into the Morton order; then the links of the whole run and
    /// the chunks of the single process for these cells. The particles are
    /// the owned ones, sorted and linked among themselves.
    fn place_ghosts(&mut self) {
        let t0 = Instant::now();
        let d = self.dist.as_mut().expect("a distributed run");
        let c = d.comm.clone();
        let (me, ranks) = (c.rank(), c.size());
        let grid = &self.grid;
        // This rank's cells in boxes (aligned Morton blocks) with their reach.
        let boxes = cell_boxes(grid);
        let mut b = Vec::new();
        for bx in &boxes {
            put_box::<D>(bx, &mut b);
        }
        let all_boxes: Vec<Vec<CellBox<D>>> =
            c.all_gather(&b).iter().map(|b| get_boxes::<D>(b)).collect();
        // The owned cells each other rank needs: box against box first,
        // then the cells of the boxes that are near.
        let mut cells_for: Vec<Vec<u32>> = vec![Vec::new(); ranks];
        let mut mark = vec![false; grid.occupied.len()];
        for (r, theirs) in all_boxes.iter().enumerate() {
            if r == me {
                continue;
            }
            mark.iter_mut().for_each(|m| *m = false);
            for a in &boxes {
                for b in theirs {
                    if !may_link(grid, a, b) {
                        continue;
                    }
                    for pos in a.cells.clone() {
                        let cell = grid.occupied[pos] as usize;
                        let g = grid.coords(cell);
                        let one = CellBox {
                            lo: g,
                            hi: g,
                            reach: grid.cell_reach[cell].to_f64(),
                            cells: 0..0,
                        };
                        if !mark[pos] && may_link(grid, &one, b) {
                            mark[pos] = true;
                        }
                    }
                }
            }
            cells_for[r].extend(
                (0..mark.len())
                    .filter(|&q| mark[q])
                    .map(|q| grid.occupied[q]),
            );
        }
        for (r, cells) in cells_for.iter().enumerate() {
            let s = &mut d.send[r];
            s.clear();
            for &cell in cells {
                s.extend(grid.range(cell as usize).map(|i| i as u32));
            }
        }
        let p = &mut self.particles;
        let mut send: Vec<Vec<u8>> = vec![Vec::new(); ranks];
        for (r, l) in d.send.iter().enumerate() {
            if r != me {
                pack(p, l, &mut send[r]);
            }
        }
        let got = d.exchange(send);
        let n_own = p.len();
        let mut from = vec![me as u32; n_own];
        for (r, m) in got.iter().enumerate() {
            if r != me {
                unpack_append(p, m);
                from.resize(p.len(), r as u32);
            }
        }
        // The Morton order of owned and ghost cells (each cell comes whole
        // from one rank, so a stable sort keeps every cell's order).
        let keys = keys_of(&self.grid, p);
        let mut order: Vec<u32> = (0..p.len() as u32).collect();
        order.sort_by_key(|&i| keys[i as usize]);
        p.permute(&order, &mut self.scratch);
        for r in d.recv.iter_mut() {
            r.clear();
        }
        let mut first = usize::MAX;
        let mut last = 0;
        for (new, &old) in order.iter().enumerate() {
            let r = from[old as usize] as usize;
            if r == me {
                first = first.min(new);
                last = new + 1;
            } else {
                d.recv[r].push(new as u32);
            }
        }
        if first == usize::MAX {
            // No particle of its own: the owned range is empty where the
            // rank's keys would begin.
            let at = keys.iter().filter(|&&k| k < d.split[me]).count();
            (first, last) = (at, at);
        }
        debug_assert_eq!(
            last - first,
            n_own,
            "the owned particles are not contiguous"
        );
        d.owned = Some(first..last);
        d.halo.seconds += t0.elapsed().as_secs_f64();
        let (grid, particles, scratch) = (&mut self.grid, &mut self.particles, &mut self.scratch);
        in_pool(&self.pool, || {
            grid.sort_and_fill(particles, scratch);
            grid.link(&particles.h, REACH_MARGIN);
        });
        self.plan_chunks();
    }

    /// The single process's chunks for this rank's cells: each owned
    /// cell's number from the work before it over all ranks (an exclusive
    /// scan), each ghost cell's from its owner.
    fn plan_chunks(&mut self) {
        let t0 = Instant::now();
        let d = self.dist.as_mut().expect("a distributed run");
        let c = d.comm.clone();
        let (me, ranks) = (c.rank(), c.size());
        let grid = &self.grid;
        let owned = d.owned.clone().expect("ghosts placed");
        let cells = grid.occupied.len();
        let (mine, costs) = owned_cells(grid, &owned);
        let (before, total) = comm::exscan_u64(&*c, costs.iter().sum());
        let chunks = self.engine.schedule.chunk_count(d.n_global);
        let mut ids = Vec::new();
        chunk_ids(&costs, before, total, chunks, &mut ids);
        let mut id_of = vec![u64::MAX; cells];
        for (&p, &id) in mine.iter().zip(&ids) {
            id_of[p] = id;
        }
        // The numbers of the cells sent as ghosts, cell by cell in order.
        let mut send: Vec<Vec<u8>> = vec![Vec::new(); ranks];
        for (r, l) in d.send.iter().enumerate() {
            if r == me {
                continue;
            }
            let mut last = u32::MAX;
            for &i in l {
                let cell = grid.cell_of[owned.start + i as usize];
                if cell != last {
                    id_of[grid.occupied_pos[cell as usize] as usize].put(&mut send[r]);
                    last = cell;
                }
            }
        }
        let got = d.exchange(send);
        for (r, m) in got.iter().enumerate() {
            if r == me {
                continue;
            }
            let ids: Vec<u64> = comm::get_all(m);
            let mut k = 0;
            let mut last = u32::MAX;
            for &i in &d.recv[r] {
                let cell = grid.cell_of[i as usize];
                if cell != last {
                    id_of[grid.occupied_pos[cell as usize] as usize] = ids[k];
                    k += 1;
                    last = cell;
                }
            }
            debug_assert_eq!(k, ids.len());
        }
        debug_assert!(id_of.iter().all(|&i| i != u64::MAX));
        d.halo.seconds += t0.elapsed().as_secs_f64();
        self.engine.schedule.plan_from_ids(&self.grid, &id_of);
    }

    /// Largest work per rank over the mean, less one.
    fn imbalance(&self) -> f64 {
        let d = self.dist.as_ref().expect("a distributed run");
        let work = self.owned_work();
        let all = comm::gather_values(&*d.comm, &[work]);
        let total: u64 = all.iter().map(|w| w[0]).sum();
        let max = all.iter().map(|w| w[0]).max().unwrap_or(0);
        if total == 0 {
            return 0.0;
        }
        max as f64 * all.len() as f64 / total as f64 - 1.0
    }

    /// The pair-test work of the owned cells (the chunks' measure).
    fn owned_work(&self) -> u64 {
        owned_cells(&self.grid, &self.owned()).1.iter().sum()
    }

    /// Splitters that give every rank an equal share of the work: rank b
    /// begins at the first cell whose work before it reaches b / R of the
    /// total.
    fn work_splitters(&self) -> Vec<u64> {
        let d = self.dist.as_ref().expect("a distributed run");
        let c = &*d.comm;
        let ranks = c.size();
        let grid = &self.grid;
        let (mine, costs) = owned_cells(grid, &self.owned());
        let (before, total) = comm::exscan_u64(c, costs.iter().sum());
        let mut proposal = vec![u64::MAX; ranks - 1];
        let mut done = before;
        for (&p, &cost) in mine.iter().zip(&costs) {
            let key = morton::key(grid.coords(grid.occupied[p] as usize));
            for (b, s) in proposal.iter_mut().enumerate() {
                if *s == u64::MAX && done as u128 * ranks as u128 >= (b as u128 + 1) * total as u128
                {
                    *s = key;
                }
            }
            done += cost;
        }
        let all = comm::gather_values(c, &proposal);
        let mut split = vec![0u64];
        for b in 0..ranks - 1 {
            split.push(all.iter().map(|r| r[b]).min().unwrap_or(u64::MAX));
        }
        split.push(u64::MAX);
        split
    }

    /// The latest values of the ghosts from their owners (the same cells as
    /// when they were placed).
    /// With bins (`self.partial`) only the ghosts their owners updated or
    /// refreshed (the ring) are sent: every other one's values, and what
    /// the EOS makes of them, are the ones it was placed with.
    pub(super) fn refresh_ghosts(&mut self) {
        let t0 = Instant::now();
        let changed = self.partial.then(|| {
            let mut c = vec![false; self.particles.len()];
            for &i in self.updating.iter().chain(&self.ring) {
                c[i as usize] = true;
            }
            c
        });
        let d = self.dist.as_mut().expect("a distributed run");
        let me = d.comm.rank();
        let owned = d.owned.clone().expect("ghosts placed");
        let p = &mut self.particles;
        let got = d.exchange_with(|_, sent, _, out| {
            // Positions in the list sent at placement, then the values.
            let mut at = Vec::new();
            let mut idx = Vec::new();
            for (j, &i) in sent.iter().enumerate() {
                let i = i + owned.start as u32;
                if changed.as_ref().is_none_or(|c| c[i as usize]) {
                    at.push(j as u32);
                    idx.push(i);
                }
            }
            (at.len() as u64).put(out);
            comm::put_all(&at, out);
            pack(p, &idx, out);
        });
        for (r, m) in got.iter().enumerate() {
            if r != me {
                let k = u64::get(&m[..8]) as usize;
                let at: Vec<u32> = comm::get_all::<u32>(&m[8..8 + 4 * k])
                    .into_iter()
                    .map(|j| d.recv[r][j as usize])
                    .collect();
                unpack_into(p, &m[8 + 4 * k..], &at);
            }
        }
        d.halo.seconds += t0.elapsed().as_secs_f64();
    }

    /// Drops the ghosts: only the owned particles stay (in their order).
    pub(super) fn drop_ghosts(&mut self) {
        let d = self.dist.as_mut().expect("a distributed run");
        if let Some(owned) = d.owned.take() {
            keep_range(&mut self.particles, owned);
        }
    }

    /// New links for grown h in a distributed run: the ghosts again (their
    /// cells' reaches have changed with their h), then the links. Returns
    /// by how much the owned particles' local indices moved.
    pub(super) fn relink_distributed(&mut self) -> Result<isize> {
        let start = Instant::now();
        self.check_h()?;
        let before = self.owned().start as isize;
        self.drop_ghosts();
        let (grid, particles, scratch) = (&mut self.grid, &mut self.particles, &mut self.scratch);
        in_pool(&self.pool, || {
            grid.sort_and_fill(particles, scratch);
            // The reaches pick the ghosts; the links follow with them.
            grid.reaches(&particles.h, REACH_MARGIN);
        });
        self.place_ghosts();
        self.stats.time_neighbours += start.elapsed().as_secs_f64();
        Ok(self.owned().start as isize - before)
    }
}

impl<T: Real, const D: usize> Simulation<T, D> {
    /// [`Simulation::relink_distributed`] in the middle of the h iteration:
    /// rho (lent to the passes), the other density sums and the lists of
    /// particles move with the owned particles' new local indices.
    pub(super) fn relink_keeping_iteration(&mut self) -> Result<()> {
        std::mem::swap(&mut self.particles.rho, &mut self.density_out[0]);
        let old = self.owned();
        let moved = self.relink_distributed();
        std::mem::swap(&mut self.particles.rho, &mut self.density_out[0]);
        let delta = moved?;
        let new = self.owned();
        let n = self.particles.len();
        let zero = T::splat(Default::default());
        for slot in self.density_out.iter_mut().skip(1) {
            let mut v = vec![zero; n];
            v[new.clone()].copy_from_slice(&slot[old.clone()]);
            *slot = v;
        }
        for i in self
            .active
            .iter_mut()
            .chain(self.updating.iter_mut())
            .chain(self.ring.iter_mut())
        {
            *i = (*i as isize + delta) as u32;
        }
        Ok(())
    }

    /// `result` on every rank, failed everywhere if it failed on one
    /// ([`comm::agree`]), the particle it names at its index in the whole
    /// run's order; as it is in one process.
    pub(super) fn agreed<R>(&self, result: Result<R>) -> Result<R> {
        match &self.dist {
            Some(d) => {
                let owned = self.owned();
                let to_global = |i: usize| match i.checked_sub(owned.start) {
                    Some(k) if i < owned.end => d.first as usize + k,
                    // A ghost (its owner names it too).
                    _ => i,
                };
                comm::agree(&*d.comm, result.map_err(|e| e.map_index(to_global)))
            }
            None => result,
        }
    }

    /// Drops the ghosts if some are held (after a failed step).
    pub(super) fn drop_ghosts_if_held(&mut self) {
        if self.dist.as_ref().is_some_and(|d| d.owned.is_some()) {
            self.drop_ghosts();
        }
    }

    /// With bins, after the limiter: drops the ghosts, and the updated
    /// particles' list and the wake-up flags follow the owned particles
    /// to their indices without them.
    pub(super) fn drop_ghosts_keeping_steps(&mut self) {
        let Some(owned) = self.dist.as_ref().and_then(|d| d.owned.clone()) else {
            return;
        };
        let wake = &self.wake;
        let cap = |i: usize| wake.get(i).map_or(NOT_WOKEN, |w| w.load(Ordering::Relaxed));
        self.wake = owned.clone().map(|i| AtomicU64::new(cap(i))).collect();
        self.drop_ghosts();
        for i in self.updating.iter_mut() {
            *i -= owned.start as u32;
        }
    }

    /// The ghosts' entries of `values` (one per particle held) from their
    /// owners: the limiter's steps of particles updated on other ranks.
    pub(super) fn ghost_values(&mut self, values: &mut [u64]) {
        let t0 = Instant::now();
        let d = self.dist.as_mut().expect("a distributed run");
        let Some(owned) = d.owned.clone() else {
            return;
        };
        let me = d.comm.rank();
        let got = d.exchange_with(|_, sent, _, out| {
            for &i in sent {
                values[owned.start + i as usize].put(out);
            }
        });
        for (r, m) in got.iter().enumerate() {
            if r != me {
                let v: Vec<u64> = comm::get_all(m);
                debug_assert_eq!(v.len(), d.recv[r].len());
                for (&at, &x) in d.recv[r].iter().zip(&v) {
                    values[at as usize] = x;
                }
            }
        }
        d.halo.seconds += t0.elapsed().as_secs_f64();
    }

    /// The limiter's wake-ups of ghosts, to their owners: each owner wakes
    /// its particle as one process would have.
    pub(super) fn send_wakes_home(&mut self) {
        let t0 = Instant::now();
        let d = self.dist.as_mut().expect("a distributed run");
        let Some(owned) = d.owned.clone() else {
            return;
        };
        let me = d.comm.rank();
        let wake = &self.wake;
        let got = d.exchange_with(|_, _, received, out| {
            for (j, &at) in received.iter().enumerate() {
                let cap = wake
                    .get(at as usize)
                    .map_or(NOT_WOKEN, |w| w.swap(NOT_WOKEN, Ordering::Relaxed));
                if cap != NOT_WOKEN {
                    (j as u64).put(out);
                    cap.put(out);
                }
            }
        });
        for (r, m) in got.iter().enumerate() {
            if r != me {
                for w in comm::get_all::<u64>(m).chunks_exact(2) {
                    let i = owned.start + d.send[r][w[0] as usize] as usize;
                    self.wake[i].fetch_min(w[1], Ordering::Relaxed);
                    self.woke.store(true, Ordering::Relaxed);
                }
            }
        }
        d.halo.seconds += t0.elapsed().as_secs_f64();
    }

    /// 1/h and P/rho^2 (over Omega) of the ghosts, from their refreshed
    /// values: what the owners computed for them.
    pub(super) fn derive_ghosts(&mut self) {
        let owned = self.owned();
        let n = self.particles.len();
        let p = &self.particles;
        for r in [0..owned.start, owned.end..n] {
            crate::force::derive(
                &p.h[r.clone()],
                &p.rho[r.clone()],
                &p.pressure[r.clone()],
                &mut self.h_inv[r.clone()],
                &mut self.scratch[r.clone()],
            );
            if self.config.grad_h {
                for i in r {
                    let x = &mut self.scratch[i];
                    *x = T::from_f64(x.to_f64() / p.omega[i].to_f64());
                }
            }
        }
    }
}

/// The occupied cells (positions in `grid.occupied`) whose particles lie
/// in `owned`, and their work (the chunks' measure).
fn owned_cells<T: Real, const D: usize>(
    grid: &CellGrid<T, D>,
    owned: &Range<usize>,
) -> (Vec<usize>, Vec<u64>) {
    let mine: Vec<usize> = (0..grid.occupied.len())
        .filter(|&p| owned.contains(&(grid.cell_start[grid.occupied[p] as usize] as usize)))
        .collect();
    let costs = mine.iter().map(|&p| cell_cost(grid, p)).collect();
    (mine, costs)
}

/// Provisional splitters from a sample of the keys (by count): before the
/// first rebalance by work, and when the cells change.
fn sample_splitters(c: &dyn Comm, keys: &[u64], n_global: u64) -> Vec<u64> {
    let ranks = c.size();
    let stride = (n_global / (64 * ranks as u64)).max(1) as usize;
    let mine: Vec<u64> = keys.iter().step_by(stride).copied().collect();
    let mut all: Vec<u64> = comm::gather_values(c, &mine).concat();
    all.sort_unstable();
    let mut split = vec![0u64];
    for b in 1..ranks {
        split.push(all.get(b * all.len() / ranks).copied().unwrap_or(u64::MAX));
    }
    split.push(u64::MAX);
    split
}

/// A box of cells (coordinates, inclusive) with the largest reach in it.
#[derive(Debug, Clone)]
struct CellBox<const D: usize> {
    lo: [u32; D],
    hi: [u32; D],
    reach: f64,
    /// Its cells, as positions in the grid's occupied list (this rank's
    /// boxes only).
    cells: Range<usize>,
}

/// The occupied cells of `grid` in boxes: runs of cells in one aligned
/// Morton block of about 64 cells.
fn cell_boxes<T: Real, const D: usize>(grid: &CellGrid<T, D>) -> Vec<CellBox<D>> {
    let shift = 6u32;
    let mut boxes: Vec<CellBox<D>> = Vec::new();
    let mut block = u64::MAX;
    for (pos, &cell) in grid.occupied.iter().enumerate() {
        let g = grid.coords(cell as usize);
        let reach = grid.cell_reach[cell as usize].to_f64();
        let b = morton::key(g) >> shift;
        if b != block || boxes.is_empty() {
            boxes.push(CellBox {
                lo: g,
                hi: g,
                reach,
                cells: pos..pos + 1,
            });
            block = b;
        } else {
            let bx = boxes.last_mut().expect("a box");
            bx.cells.end = pos + 1;
            for a in 0..D {
                bx.lo[a] = bx.lo[a].min(g[a]);
                bx.hi[a] = bx.hi[a].max(g[a]);
            }
            bx.reach = bx.reach.max(reach);
        }
    }
    boxes
}

fn put_box<const D: usize>(b: &CellBox<D>, out: &mut Vec<u8>) {
    for a in 0..D {
        b.lo[a].put(out);
        b.hi[a].put(out);
    }
    b.reach.put(out);
}

fn get_boxes<const D: usize>(b: &[u8]) -> Vec<CellBox<D>> {
    let w = 8 * D + 8;
    b.chunks_exact(w)
        .map(|c| {
            let mut bx = CellBox {
                lo: [0; D],
                hi: [0; D],
                reach: f64::get(&c[8 * D..]),
                cells: 0..0,
            };
            for a in 0..D {
                bx.lo[a] = u32::get(&c[8 * a..8 * a + 4]);
                bx.hi[a] = u32::get(&c[8 * a + 4..8 * a + 8]);
            }
            bx
        })
        .collect()
}

/// Whether a cell in box `a` may link to a cell in box `b`: the boxes'
/// nearest points (periodic images included) are closer than the larger
/// of their reaches. Never false where `CellGrid::link` would link two of
/// their cells (the gap is taken a little short).
fn may_link<T: Real, const D: usize>(
    grid: &CellGrid<T, D>,
    a: &CellBox<D>,
    b: &CellBox<D>,
) -> bool {
    let r = a.reach.max(b.reach);
    let mut d2 = 0.0;
    for k in 0..D {
        let (alo, ahi, blo, bhi) = (
            a.lo[k] as i64,
            a.hi[k] as i64,
            b.lo[k] as i64,
            b.hi[k] as i64,
        );
        let mut off = if ahi < blo {
            blo - ahi
        } else if bhi < alo {
            alo - bhi
        } else {
            0
        };
        if grid.periodic[k] && off > 0 {
            let n = grid.dims[k] as i64;
            // The other way round, through the boundary.
            let wrap = if ahi < blo {
                alo + n - bhi
            } else {
                blo + n - ahi
            };
            off = off.min(wrap);
        }
        let gap = ((off as f64) - 1.01).max(0.0) * grid.cell_size[k].to_f64();
        d2 += gap * gap;
    }
    d2 < r * r
}
