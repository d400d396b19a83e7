//! The parallel schedule of the symmetric pass: chunks and their halos.
//!
//! A chunk is a run of consecutive occupied cells in Morton order, hence a
//! contiguous range of the sorted particles and a compact piece of space,
//! which one task owns. The runs are cut so that every chunk holds about
//! the same pair-test work (particles times the candidates of their
//! cell's links), not the same number of particles: around a hot bubble a
//! few cells with wide links cost as much as many ordinary ones. Its cells'
//! half stencils also reach cells of other chunks (the halo); b's side for
//! those goes to a buffer of the chunk and is added to the owner afterwards,
//! chunk by chunk in index order. No two tasks write the same memory, so no
//! `unsafe` and no atomics; every particle's sum is formed in an order fixed
//! by the grid alone, so the result does not depend on the number of threads.
//! The chunk size depends on the grid only (never on the thread count).

use crate::grid::CellGrid;
use crate::real::Real;
use rayon::prelude::*;

/// Particles per chunk aimed at (on average; chunks are cut by work):
/// large enough that the halo stays small, small enough for several
/// tasks per thread at 16k particles.
pub const DEFAULT_CHUNK_PARTICLES: usize = 1024;

/// The halo of one chunk: cells of other chunks its half stencils reach.
#[derive(Debug, Clone, Default)]
pub struct Halo {
    /// Linear cell indices, in Morton order ([`cell_key`] ascending).
    pub cells: Vec<u32>,
    /// Start of each cell's particles in the halo buffer; one entry more
    /// than `cells` (the last is the total).
    pub offset: Vec<u32>,
}

/// Chunks, halos and the order in which halo buffers are added.
#[derive(Debug, Clone, Default)]
pub struct Schedule {
    /// Particles per chunk aimed at on average: the number of chunks is
    /// N / this (at least 1); each gets an equal share of the work.
    pub chunk_particles: usize,
    /// Per chunk, its cells as a range of positions in `CellGrid::occupied`.
    pub chunk_cells: Vec<(u32, u32)>,
    /// Per chunk, its particle index range.
    pub chunk_range: Vec<(u32, u32)>,
    /// Per chunk, its number in the whole run (ascending; in a single
    /// process, with gaps where a cell's work spans several shares).
    pub chunk_id: Vec<u64>,
    /// Chunk of every linear cell (`u32::MAX` for empty cells).
    pub chunk_of_cell: Vec<u32>,
    /// Per chunk, its halo.
    pub halo: Vec<Halo>,
    /// Per chunk y, the halo entries (chunk x, index in x's halo) that are
    /// cells of y, x ascending: the order phase 2 adds them in.
    pub incoming: Vec<Vec<(u32, u32)>>,
    /// The grid links the plan was made for (`CellGrid::generation`) and
    /// the chunk size (the density and force passes of a step share them).
    planned_for: (u64, usize),
    /// Halos and incoming lists of chunks the plan no longer has, kept
    /// with their memory for when it has them again.
    spare_halos: Vec<Halo>,
    spare_incoming: Vec<Vec<(u32, u32)>>,
    /// The cells' work and chunk numbers of the last plan (scratch).
    scratch: (Vec<u64>, Vec<u64>),
}

/// Resizes `v` to `n` through `spare`: what `v` sheds goes there, and
/// growth takes from there first, so the inner Vecs keep their memory.
fn resize_keeping<X: Default>(v: &mut Vec<X>, spare: &mut Vec<X>, n: usize) {
    while v.len() > n {
        spare.extend(v.pop());
    }
    while v.len() < n {
        v.push(spare.pop().unwrap_or_default());
    }
}

impl Schedule {
    /// An empty schedule aiming at `chunk_particles` particles per chunk.
    pub fn new(chunk_particles: usize) -> Self {
        Schedule {
            chunk_particles: chunk_particles.max(1),
            ..Default::default()
        }
    }

    /// The grid generation and chunk size of the current plan.
    pub fn planned_for(&self) -> (u64, usize) {
        self.planned_for
    }

    /// Plans for `grid` unless the last plan was made for the same links
    /// and chunk size.
    pub fn plan_if_changed<T: Real, const D: usize>(&mut self, grid: &CellGrid<T, D>, n: usize) {
        if self.planned_for != (grid.generation, self.chunk_particles) {
            self.plan(grid, n);
        }
    }

    /// Cuts the occupied cells of `grid` (for `n` particles) into chunks and
    /// finds their halos.
    pub fn plan<T: Real, const D: usize>(&mut self, grid: &CellGrid<T, D>, n: usize) {
        // Kept between plans, so a step allocates nothing.
        let (mut costs, mut ids) = std::mem::take(&mut self.scratch);
        costs.clear();
        costs.extend((0..grid.occupied.len()).map(|p| cell_cost(grid, p)));
        let total: u64 = costs.iter().sum();
        chunk_ids(&costs, 0, total, self.chunk_count(n as u64), &mut ids);
        self.plan_from_ids(grid, &ids);
        self.scratch = (costs, ids);
    }

    /// The number of chunks the work of `n` particles (over all ranks) is
    /// cut into.
    pub fn chunk_count(&self, n: u64) -> u64 {
        n.div_ceil(self.chunk_particles as u64).max(1)
    }

    /// The chunks given by the chunk number of every occupied cell of
    /// `grid` (`ids[p]` for `grid.occupied[p]`, non-decreasing): a run of
    /// cells with one number is a chunk, and chunks are added in the order
    /// of their numbers. A rank of a distributed run plans its cells and
    /// halo cells with the numbers the single process gives them, so its
    /// particles' sums are formed in the same order.
    pub fn plan_from_ids<T: Real, const D: usize>(&mut self, grid: &CellGrid<T, D>, ids: &[u64]) {
        assert_eq!(ids.len(), grid.occupied.len(), "one chunk number per cell");
        self.planned_for = (grid.generation, self.chunk_particles);
        self.chunk_cells.clear();
        self.chunk_range.clear();
        self.chunk_id.clear();
        let total: usize = grid.dims.iter().product();
        self.chunk_of_cell.clear();
        self.chunk_of_cell.resize(total, u32::MAX);
        for (p, &cell) in grid.occupied.iter().enumerate() {
            let r = grid.range(cell as usize);
            if self.chunk_id.last() != Some(&ids[p]) {
                debug_assert!(self.chunk_id.last().is_none_or(|&l| l < ids[p]));
                self.chunk_id.push(ids[p]);
                self.chunk_cells.push((p as u32, p as u32));
                self.chunk_range.push((r.start as u32, r.start as u32));
            }
            let x = self.chunk_cells.len() - 1;
            self.chunk_cells[x].1 = p as u32 + 1;
            self.chunk_range[x].1 = r.end as u32;
            self.chunk_of_cell[cell as usize] = x as u32;
        }
        let chunks = self.chunk_cells.len();
        resize_keeping(&mut self.halo, &mut self.spare_halos, chunks);
        let (chunk_cells, chunk_of_cell) = (&self.chunk_cells, &self.chunk_of_cell);
        self.halo.par_iter_mut().enumerate().for_each(|(x, h)| {
            h.cells.clear();
            let (c0, c1) = chunk_cells[x];
            for p in c0 as usize..c1 as usize {
                for l in grid.half(p) {
                    let owner = chunk_of_cell[l.cell as usize];
                    if owner != u32::MAX && owner != x as u32 {
                        h.cells.push(l.cell);
                    }
                }
            }
            // In Morton order: cells whose keys follow each other are then
            // next to each other in the buffer whichever other cells the
            // halo holds, so the engine joins them the same way in every
            // window of the run (a rank sees only part of some chunks).
            h.cells.sort_unstable_by_key(|&c| cell_key(grid, c));
            h.cells.dedup();
            h.offset.clear();
            let mut total = 0u32;
            for &c in &h.cells {
                h.offset.push(total);
                total += grid.range(c as usize).len() as u32;
            }
            h.offset.push(total);
        });
        resize_keeping(&mut self.incoming, &mut self.spare_incoming, chunks);
        for v in &mut self.incoming {
            v.clear();
        }
        for (x, h) in self.halo.iter().enumerate() {
            for (i, &c) in h.cells.iter().enumerate() {
                let y = self.chunk_of_cell[c as usize] as usize;
                self.incoming[y].push((x as u32, i as u32));
            }
        }
    }
}

/// The Morton key of linear cell `c` of `grid`.
#[inline]
pub fn cell_key<T: Real, const D: usize>(grid: &CellGrid<T, D>, c: u32) -> u64 {
    crate::morton::key(grid.coords(c as usize))
}

/// Work of occupied cell `p` of `grid`: its particles times the
/// candidates they test (their own cell and the linked cells), plus one
/// per particle.
pub fn cell_cost<T: Real, const D: usize>(grid: &CellGrid<T, D>, p: usize) -> u64 {
    let m = grid.range(grid.occupied[p] as usize).len() as u64;
    let others: u64 = grid
        .half(p)
        .iter()
        .map(|l| grid.range(l.cell as usize).len() as u64)
        .sum();
    m * (m + others) + m
}

/// Chunk numbers of consecutive cells with work `costs`, when the cells
/// before them hold work `before` and all cells `total`: a cell's number
/// is the share, of `chunks` equal shares of the total, in which its work
/// begins. A function of the running sum alone, so a rank that knows the
/// work before its cells (an exclusive scan) numbers them as one process
/// numbers all.
pub fn chunk_ids(costs: &[u64], before: u64, total: u64, chunks: u64, ids: &mut Vec<u64>) {
    ids.clear();
    let mut done = before;
    for &c in costs {
        let id = if total == 0 {
            0
        } else {
            ((done as u128 * chunks as u128) / total as u128) as u64
        };
        ids.push(id.min(chunks - 1));
        done += c;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ic::SplitMix64;

    /// Chunks partition the cells and particles in order; every half-stencil
    /// neighbour of a chunk's cell is the chunk's own or in its halo; the
    /// incoming lists are exactly the halos, inverted, in chunk order.
    fn check<const D: usize>(n: usize, periodic: bool, support: f32, chunk: usize) {
        let (mut p, domain) = crate::ic::random_unit_box::<D>(n, &mut SplitMix64(42), periodic);
        let mut grid = CellGrid::new(1);
        grid.plan(&domain, &p.pos, support).unwrap();
        grid.sort_and_fill(&mut p, &mut Vec::new());
        p.h.iter_mut().for_each(|h| *h = support);
        grid.link(&p.h, 1.0);
        grid.build_full_links();
        let mut s = Schedule::new(chunk);
        s.plan(&grid, n);
        assert!(
            s.chunk_range.len() > 2,
            "{D}D: only {} chunks",
            s.chunk_range.len()
        );
        let (mut next_cell, mut next_particle) = (0, 0);
        for (x, (&(c0, c1), &(p0, p1))) in s.chunk_cells.iter().zip(&s.chunk_range).enumerate() {
            assert_eq!(
                (c0, p0),
                (next_cell, next_particle),
                "chunk {x} leaves a gap"
            );
            (next_cell, next_particle) = (c1, p1);
            for p in c0 as usize..c1 as usize {
                let cell = grid.occupied[p];
                assert_eq!(s.chunk_of_cell[cell as usize], x as u32);
                for l in grid.half(p) {
                    let owner = s.chunk_of_cell[l.cell as usize];
                    assert_ne!(owner, u32::MAX, "link to an empty cell");
                    if owner != x as u32 {
                        assert!(s.halo[x].cells.contains(&l.cell));
                    }
                }
            }
            for &h in &s.halo[x].cells {
                assert_ne!(s.chunk_of_cell[h as usize], x as u32, "own cell in halo");
            }
        }
        assert_eq!(
            (next_cell as usize, next_particle as usize),
            (grid.occupied.len(), n)
        );
        let mut inverted = vec![Vec::new(); s.halo.len()];
        for (x, h) in s.halo.iter().enumerate() {
            for (i, &c) in h.cells.iter().enumerate() {
                inverted[s.chunk_of_cell[c as usize] as usize].push((x as u32, i as u32));
            }
        }
        assert_eq!(inverted, s.incoming);
    }

    #[test]
    fn chunks_partition_and_halos_cover_the_stencil() {
        check::<1>(500, true, 0.02, 16);
        check::<2>(3000, true, 0.07, 64);
        check::<2>(3000, false, 0.07, 64);
        check::<3>(4000, true, 0.15, 64);
    }
}
