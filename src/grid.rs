//! The cell grid: cells sized from the typical support radius, each a
//! contiguous range of the Morton-sorted particles, and per cell the links
//! to the neighbouring cells its particles can reach.
//!
//! Each cell has its own reach (a margin times the largest h of its
//! particles), so the cost per particle does not depend on how widely h
//! varies: a cold particle beside a hot bubble is handed the candidates
//! of its own h, and the few large-h particles reach further through a
//! wider, distance-pruned stencil of their own cell. A pair of cells (A, B)
//! is linked when the nearest points of the two cells are closer than the
//! larger reach: from the cell whose reach covers the gap, or, when both
//! do, from the side whose offset is in the half stencil; so every pair of
//! particles within max(h_a, h_b) is in exactly one linked cell pair (or
//! in one cell).

use crate::domain::Domain;
use crate::error::{Error, Result};
use crate::morton;
use crate::particles::Particles;
use crate::real::Real;
use rayon::prelude::*;

/// A neighbouring cell seen from another: its linear index and the shift to
/// add to its particles' positions to get the images next to the first cell.
#[derive(Debug, Clone, Copy)]
pub struct Neighbour<T, const D: usize> {
    /// Linear index of the neighbouring cell.
    pub cell: usize,
    /// Periodic image shift (zero on open axes and inside the box).
    pub shift: [T; D],
    /// The shift as an image code (see [`Link`]).
    pub image: u32,
}

/// A link from one cell to a neighbouring cell: its linear index and the
/// periodic image, two bits per axis (0: no shift, 1: -L, 2: +L), which
/// [`CellGrid::shift`] turns into the shift of its positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Link {
    /// Linear index of the neighbouring cell.
    pub cell: u32,
    /// Periodic image code.
    pub image: u32,
}

/// The same image seen from the other cell (-L and +L swapped per axis).
#[inline]
pub fn inverse_image(image: u32) -> u32 {
    ((image & 0x5555_5555) << 1) | ((image >> 1) & 0x5555_5555)
}

/// Cell geometry plus the particle range of every cell.
#[derive(Debug, Clone)]
pub struct CellGrid<T: Real, const D: usize> {
    /// Cells per axis.
    pub dims: [usize; D],
    /// Corner of cell (0, ..., 0).
    pub origin: [T; D],
    /// Cell edge length per axis.
    pub cell_size: [T; D],
    inv_cell_size: [T; D],
    pub(crate) periodic: [bool; D],
    box_len: [T; D],
    /// The shift of every periodic image code (`shift`), from `box_len`.
    shifts: Vec<[T; D]>,
    /// The support radius the cells were sized for (`plan`).
    pub support: T,
    /// Cells per support radius of `plan`.
    pub reach: usize,
    /// Per linear cell: the largest h its links serve (a margin times the
    /// largest h of its particles when linked; 0 for empty cells). A
    /// particle whose h grows to this needs new links.
    pub cell_reach: Vec<T>,
    /// Per linear cell, the wanted reaches r (a margin times its largest
    /// h) with `lo2 <= r^2` and `r <= hi` for which `served_reach` gives
    /// its reach again, at the margin `band_margin` (see `serve`);
    /// an empty band where the reach followed r itself.
    reach_band: Vec<(f64, f64)>,
    band_margin: f64,
    /// Position of every linear cell in `occupied` (`u32::MAX` if empty).
    pub occupied_pos: Vec<u32>,
    /// Per occupied cell (position in `occupied`), its half links:
    /// `half_links[half_start[p]..half_start[p + 1]]`. Each unordered pair
    /// of distinct (cell, image) is linked from exactly one side.
    pub half_start: Vec<u32>,
    /// See `half_start`.
    pub half_links: Vec<Link>,
    /// Per piece of cells, the half links `link` walked for its dirty cells.
    link_pieces: Vec<Vec<Link>>,
    /// Scratch of `reaches`: each occupied cell's served reach and band.
    served_scratch: Vec<(f64, (f64, f64))>,
    /// What the last `link` linked, so the next one walks the stencils of
    /// only the cells near a change (see `link`): per linear cell its
    /// reach then (empty: no last link for these cells) and the range of
    /// its half links among those (`u32::MAX` where it was empty), kept in
    /// `half_links` until `set_reaches` moves them to `prev_links`.
    prev_reach: Vec<T>,
    prev_at: Vec<(u32, u32)>,
    prev_links: Vec<Link>,
    /// Whether the last link's links are in `prev_links` (moved there by
    /// `set_reaches`) rather than still in `half_links`.
    links_in_prev: bool,
    /// Per linear cell, whether its links must be walked anew (scratch).
    dirty: Vec<bool>,
    /// Per occupied cell, all its links (its half links and the half links
    /// of other cells to it, inverted): `full_links[full_start[p]..
    /// full_start[p + 1]]`; built on demand by [`CellGrid::build_full_links`].
    pub full_start: Vec<u32>,
    /// See `full_start`.
    pub full_links: Vec<Link>,
    /// Scratch of `build_full_links`: the next free entry per cell.
    full_fill: Vec<u32>,
    /// Set anew (unique over all grids) by every `link`: what a schedule
    /// was planned for.
    pub generation: u64,
    /// Set anew (unique over all grids) by every `link` only: the links
    /// and the occupied cells stand while it does, whatever the particle
    /// ranges (what the gathers' merged segments of cells depend on).
    pub link_generation: u64,
    full_built: bool,
    /// `cell_start[c]..cell_end[c]` are the particles of cell c (linear index).
    pub cell_start: Vec<u32>,
    /// One past the last particle of each cell.
    pub cell_end: Vec<u32>,
    /// Non-empty cells in Morton order: the engine's visiting order.
    pub occupied: Vec<u32>,
    /// Linear cell index of every particle, in the sorted order.
    pub cell_of: Vec<u32>,
    /// The Morton key of every linear cell (set by `plan`): the sort's keys
    /// and the engine's test of cells that follow each other, a load
    /// instead of a division and a bit spread per use.
    cell_key: Vec<u64>,
    keys: Vec<u64>,
    pairs: Vec<(u64, u32)>,
    order: Vec<u32>,
    /// The packed keys of the particles that changed cell (scratch of
    /// `merge_moved`).
    moved: Vec<u64>,
    /// The particles that changed cell (scratch of `merge_moved`).
    moved_at: Vec<u32>,
    /// The runs of `order` (scratch of `sort_and_fill`).
    runs: Vec<crate::particles::Run>,
    /// Per run, whether the permutation moves it in place
    /// (`particles::kept_runs`).
    runs_kept: Vec<bool>,
    /// The second half's scratch of the parallel permutation.
    permute_scratch: Vec<T>,
    /// `occupied` before the last `fill_ranges` (scratch).
    occupied_before: Vec<u32>,
    /// Whether the last `fill_ranges` left `occupied` as it was.
    same_occupied: bool,
    sorted_cells: Vec<u32>,
    /// The support `plan` was asked for (0 before the first plan).
    requested: f64,
    /// The squared gaps between a cell and its neighbours up to
    /// `LEVEL_CELLS` cells away, sorted: the reaches at which a cell's
    /// links change (see `served_reach`).
    levels: Vec<f64>,
}

/// Occupied cells per task of `reaches` (a few microseconds of work).
const REACH_PIECE: usize = 1024;

/// Offsets per axis (in cells) covered by the table of link levels.
const LEVEL_CELLS: i32 = 6;

/// Slack of the links, in cells, for the rounding of positions to cells.
const SLACK: f64 = 1e-3;

impl<T: Real, const D: usize> CellGrid<T, D> {
    /// An empty grid; `plan` sizes it.
    pub fn new(reach: usize) -> Self {
        let z = T::splat(Default::default());
        CellGrid {
            dims: [1; D],
            origin: [z; D],
            cell_size: [z; D],
            inv_cell_size: [z; D],
            periodic: [false; D],
            box_len: [z; D],
            shifts: Vec::new(),
            support: z,
            reach: reach.max(1),
            cell_start: Vec::new(),
            cell_end: Vec::new(),
            occupied: Vec::new(),
            cell_reach: Vec::new(),
            reach_band: Vec::new(),
            band_margin: f64::NAN,
            occupied_pos: Vec::new(),
            half_start: Vec::new(),
            half_links: Vec::new(),
            link_pieces: Vec::new(),
            served_scratch: Vec::new(),
            prev_reach: Vec::new(),
            prev_at: Vec::new(),
            prev_links: Vec::new(),
            links_in_prev: false,
            dirty: Vec::new(),
            full_start: Vec::new(),
            full_links: Vec::new(),
            full_fill: Vec::new(),
            generation: 0,
            link_generation: 0,
            full_built: false,
            cell_of: Vec::new(),
            cell_key: Vec::new(),
            keys: Vec::new(),
            pairs: Vec::new(),
            order: Vec::new(),
            moved: Vec::new(),
            moved_at: Vec::new(),
            runs: Vec::new(),
            runs_kept: Vec::new(),
            permute_scratch: Vec::new(),
            occupied_before: Vec::new(),
            same_occupied: false,
            sorted_cells: Vec::new(),
            requested: 0.0,
            levels: Vec::new(),
        }
    }

    /// Sizes the grid for support radius `support` (>= every h the passes
    /// will use): periodic axes are cut into `floor(L k / support)` cells,
    /// open axes cover the particles' bounding box. Errors if the support
    /// exceeds half a periodic box.
    pub fn plan(&mut self, domain: &Domain<T, D>, pos: &[Vec<T>; D], support: T) -> Result<()> {
        let bounds: [(f64, f64); D] = std::array::from_fn(|a| {
            pos[a]
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(mn, mx), &x| {
                    (mn.min(x.to_f64()), mx.max(x.to_f64()))
                })
        });
        self.plan_with(domain, bounds, pos[0].len(), support)
    }

    /// [`CellGrid::plan`] from the particles' bounding box (`(min, max)`
    /// per axis; only open axes use it) and count, which a distributed run
    /// reduces over its ranks so every rank plans the one grid.
    pub fn plan_with(
        &mut self,
        domain: &Domain<T, D>,
        bounds: [(f64, f64); D],
        n: usize,
        support: T,
    ) -> Result<()> {
        self.requested = 0.0;
        // The bands belong to the levels of the old cells, and so do the
        // last links.
        self.reach_band.clear();
        self.prev_reach.clear();
        // New cells: the ranges must be filled anew even where every
        // particle keeps its cell number.
        self.cell_start.clear();
        self.cell_end.clear();
        let k = self.reach as f64;
        let s = support.to_f64();
        if !(s.is_finite() && s > 0.0) {
            return Err(Error::InvalidConfig {
                name: "support radius",
                value: s.to_string(),
                reason: "must be finite and positive".into(),
            });
        }
        let mut lo = [0.0f64; D];
        let mut ext = [0.0f64; D];
        for a in 0..D {
            if domain.periodic[a] {
                lo[a] = domain.lo[a].to_f64();
                ext[a] = domain.length(a).to_f64();
                if s > 0.5 * ext[a] {
                    return Err(Error::InvalidConfig {
                        name: "support radius",
                        value: s.to_string(),
                        reason: format!(
                            "exceeds half the periodic box length {} on axis {a}",
                            ext[a]
                        ),
                    });
                }
            } else {
                let (mn, mx) = bounds[a];
                lo[a] = mn;
                ext[a] = mx - mn;
            }
        }
        // Cells no smaller than support / k; grow them while there are far
        // more cells than particles (a sparse open box), so memory stays O(N).
        let mut size = s / k;
        // Also no more cells per axis than the Morton key has bits for
        // (cell coordinates beyond them would alias and split cells).
        let max_cells = 2 * n + 64;
        let max_per_axis = 1usize << morton::BITS_PER_AXIS[D - 1].min(usize::BITS - 1);
        let dims = loop {
            let mut dims = [1usize; D];
            let mut total = 1usize;
            let mut fits = true;
            for a in 0..D {
                // `as usize` saturates, so a far outlier cannot wrap the count.
                dims[a] = if domain.periodic[a] {
                    ((ext[a] / size).floor() as usize).max(1)
                } else {
                    ((ext[a] / size).floor() as usize).saturating_add(1)
                };
                total = total.saturating_mul(dims[a]);
                fits &= dims[a] <= max_per_axis;
            }
            if total <= max_cells && fits {
                break dims;
            }
            size *= 1.25;
        };
        for a in 0..D {
            self.dims[a] = dims[a];
            self.periodic[a] = domain.periodic[a];
            let cs = if domain.periodic[a] {
                ext[a] / dims[a] as f64
            } else {
                size
            };
            self.origin[a] = T::from_f64(lo[a]);
            self.cell_size[a] = T::from_f64(cs);
            self.inv_cell_size[a] = T::from_f64(1.0 / cs);
            self.box_len[a] = T::from_f64(ext[a]);
        }
        // Two bits per axis: 4^D codes.
        self.shifts = (0..1u32 << (2 * D)).map(|i| self.image_shift(i)).collect();
        // The support actually served: a pair closer than k cell edges on
        // every axis is inside the stencil.
        let min_cell = (0..D)
            .map(|a| self.cell_size[a].to_f64())
            .fold(f64::INFINITY, f64::min);
        self.support = T::from_f64(min_cell * k);
        self.requested = s;
        self.levels.clear();
        let side = (2 * LEVEL_CELLS + 1) as usize;
        for l in 0..side.pow(D as u32) {
            let mut rest = l;
            let off: [i32; D] = std::array::from_fn(|_| {
                let v = (rest % side) as i32 - LEVEL_CELLS;
                rest /= side;
                v
            });
            self.levels.push(self.gap2(off));
        }
        self.levels.sort_by(f64::total_cmp);
        self.levels.dedup();
        let total: usize = self.dims.iter().product();
        let mut table = std::mem::take(&mut self.cell_key);
        table.clear();
        table.extend((0..total).map(|l| morton::key(self.coords(l))));
        self.cell_key = table;
        Ok(())
    }

    /// Squared distance between the nearest points of a cell and the cell
    /// at offset `off` (in cells per axis), less the slack.
    fn gap2(&self, off: [i32; D]) -> f64 {
        let mut d2 = 0.0;
        for a in 0..D {
            let gap = ((off[a].abs() as f64 - 1.0 - SLACK).max(0.0)) * self.cell_size[a].to_f64();
            d2 += gap * gap;
        }
        d2
    }

    /// The reach a cell gets for a wanted reach `r`: just short of the next
    /// gap at which its links would change, so the links are the same for
    /// every r up to it (an h may grow that far without new links), and a
    /// function of the cells and h alone, not of earlier links.
    #[cfg(test)]
    fn served_reach(&self, r: f64, limit: f64) -> f64 {
        self.served_reach_band(r, limit).0
    }

    /// [`CellGrid::served_reach`] and the band of wanted reaches around
    /// `r` that give the same (`(lo2, hi)`: those with `lo2 <= r^2` and
    /// `r <= hi`; empty where the reach is r itself): between two gaps of
    /// `levels`, up to just short of the next.
    fn served_reach_band(&self, r: f64, limit: f64) -> (f64, (f64, f64)) {
        let i = self.levels.partition_point(|&l| l <= r * r);
        let lo2 = match i {
            0 => f64::NEG_INFINITY,
            _ => self.levels[i - 1],
        };
        let q = match self.levels.get(i) {
            Some(&l) => l.sqrt() * (1.0 - 1e-6),
            None => r,
        };
        // For lo2 <= r'^2 and r' <= q the count of levels at or below
        // r'^2 is i (q is short of the next level), so r' gets q too.
        let band = if r <= q && self.levels.get(i).is_some() {
            (lo2, q)
        } else {
            (f64::INFINITY, f64::NEG_INFINITY)
        };
        (q.max(r).min(limit), band)
    }

    /// Half the shortest periodic box length: no reach goes beyond it.
    fn reach_limit(&self) -> f64 {
        let mut limit = f64::INFINITY;
        for a in 0..D {
            if self.periodic[a] {
                limit = limit.min(0.5 * self.box_len[a].to_f64());
            }
        }
        limit
    }

    /// Links anew (as `link`) unless every cell's reach for `h` is the one
    /// it has: then `link` would give the same links, and this returns
    /// false without touching them. The cells' reaches are found once for
    /// the test and the links.
    pub fn link_unless_same_reach(&mut self, h: &[T], margin: f64) -> bool {
        if self.serve(h, margin) {
            return false;
        }
        self.set_reaches(margin);
        self.link_served();
        true
    }

    /// Each occupied cell's served reach and band for `h` at `margin` into
    /// `served_scratch` (in the order of `occupied`), in parallel: a fold
    /// over the cell's h, then a binary search and a root unless the
    /// wanted reach lies in the band of the reach the cell has. Returns
    /// whether every cell has the reach found.
    fn serve(&mut self, h: &[T], margin: f64) -> bool {
        let limit = self.reach_limit();
        let z = T::splat(Default::default());
        let current =
            self.cell_of.len() == h.len() && self.cell_reach.len() == self.cell_start.len();
        let banded =
            current && margin == self.band_margin && self.reach_band.len() == self.cell_reach.len();
        let mut served = std::mem::take(&mut self.served_scratch);
        served.resize(self.occupied.len(), (0.0, (0.0, 0.0)));
        let grid = &*self;
        // In pieces, each a plain loop (rayon's map per item costs more
        // than a cell's fold), which also tells whether its cells keep
        // their reaches.
        let same = served
            .par_chunks_mut(REACH_PIECE)
            .zip(grid.occupied.par_chunks(REACH_PIECE))
            .map(|(served, occupied)| {
                let mut same = current;
                for (s, &c) in served.iter_mut().zip(occupied) {
                    let c = c as usize;
                    let hmax = h[grid.range(c)]
                        .iter()
                        .fold(z, |m, &x| larger_h(m, x))
                        .to_f64();
                    let r = hmax * margin;
                    if banded {
                        // Within the band the reach was given for: the same.
                        let (lo2, hi) = grid.reach_band[c];
                        if lo2 <= r * r && r <= hi {
                            *s = (grid.cell_reach[c].to_f64(), (lo2, hi));
                            continue;
                        }
                    }
                    *s = grid.served_reach_band(r, limit);
                    // (`same` starts false where the grid has no reaches
                    // to compare with.)
                    same = same && T::from_f64(s.0) == grid.cell_reach[c];
                }
                same
            })
            .reduce(|| true, |a, b| a & b);
        self.served_scratch = served;
        same
    }

    /// Whether `plan(domain, pos, support)` would give the cells there
    /// are: planned for this support, particle count and periodic box. A
    /// grid with an open axis is planned anew (its cells follow the
    /// particles' extent).
    pub fn serves(&self, domain: &Domain<T, D>, pos: &[Vec<T>; D], support: T) -> bool {
        self.requested > 0.0
            && support.to_f64() == self.requested
            && self.cell_of.len() == pos[0].len()
            && (0..D).all(|a| {
                domain.periodic[a] && self.periodic[a] && domain.length(a) == self.box_len[a]
            })
    }

    /// Integer cell coordinates of a position (clamped into the grid).
    #[inline]
    pub fn coords_of(&self, x: [T; D]) -> [u32; D] {
        std::array::from_fn(|a| self.coord_of(a, x[a]))
    }

    /// The cell coordinate on axis `a` of position coordinate `x`, clamped
    /// into the grid (a NaN gives 0). In range after the clamp, so the
    /// signed cast serves, and it vectorises where `as u32` does not.
    #[inline(always)]
    fn coord_of(&self, a: usize, x: T) -> u32 {
        self.axis(a).coord(x)
    }

    /// What [`CellGrid::coord_of`] needs of axis `a`.
    #[inline(always)]
    fn axis(&self, a: usize) -> Axis<T> {
        Axis {
            origin: self.origin[a],
            inv_cell_size: self.inv_cell_size[a],
            last: (self.dims[a] - 1) as u32,
        }
    }

    /// Linear index of integer cell coordinates.
    #[inline]
    pub fn linear(&self, c: [u32; D]) -> usize {
        let mut l = 0usize;
        for a in (0..D).rev() {
            l = l * self.dims[a] + c[a] as usize;
        }
        l
    }

    /// The Morton key of a linear cell index.
    #[inline]
    pub fn key_of(&self, cell: usize) -> u64 {
        self.cell_key[cell]
    }

    /// Integer coordinates of a linear cell index.
    #[inline]
    pub fn coords(&self, mut l: usize) -> [u32; D] {
        std::array::from_fn(|a| {
            let c = l % self.dims[a];
            l /= self.dims[a];
            c as u32
        })
    }

    /// The cell at `offset` from cell `c`, with its periodic shift; `None`
    /// past an open edge.
    #[inline]
    pub fn neighbour(&self, c: [u32; D], offset: [i32; D]) -> Option<Neighbour<T, D>> {
        let mut shift = [T::splat(Default::default()); D];
        let mut nc = [0u32; D];
        let mut image = 0u32;
        for a in 0..D {
            let n = self.dims[a] as i64;
            let mut x = c[a] as i64 + offset[a] as i64;
            if x < 0 || x >= n {
                if !self.periodic[a] {
                    return None;
                }
                if x < 0 {
                    x += n;
                    shift[a] = -self.box_len[a];
                    image |= 1 << (2 * a);
                } else {
                    x -= n;
                    shift[a] = self.box_len[a];
                    image |= 2 << (2 * a);
                }
                if !(0..n).contains(&x) {
                    // More than one box length away: never within reach
                    // (links reach at most half a periodic box).
                    return None;
                }
            }
            nc[a] = x as u32;
        }
        Some(Neighbour {
            cell: self.linear(nc),
            shift,
            image,
        })
    }

    /// The position shift of a periodic image code (see [`Link`]).
    #[inline]
    pub fn shift(&self, image: u32) -> [T; D] {
        match self.shifts.get(image as usize) {
            Some(&s) => s,
            None => self.image_shift(image),
        }
    }

    /// [`CellGrid::shift`] from the box lengths (a table lookup there).
    fn image_shift(&self, image: u32) -> [T; D] {
        std::array::from_fn(|a| match (image >> (2 * a)) & 3 {
            1 => -self.box_len[a],
            2 => self.box_len[a],
            _ => T::splat(Default::default()),
        })
    }

    /// The reach of every occupied cell (see [`CellGrid::link`]) without
    /// the links: what a distributed run needs to pick the ghosts before
    /// it links the cells with them. The links are stale until `link`.
    pub fn reaches(&mut self, h: &[T], margin: f64) {
        self.serve(h, margin);
        self.set_reaches(margin);
    }

    /// Writes the reaches `serve` found to the cells; the links are stale.
    fn set_reaches(&mut self, margin: f64) {
        let total: usize = self.dims.iter().product();
        let z = T::splat(Default::default());
        let mut reach = std::mem::take(&mut self.cell_reach);
        reach.clear();
        reach.resize(total, z);
        let mut pos = std::mem::take(&mut self.occupied_pos);
        pos.clear();
        pos.resize(total, u32::MAX);
        let mut band = std::mem::take(&mut self.reach_band);
        band.clear();
        band.resize(total, (f64::INFINITY, f64::NEG_INFINITY));
        for (p, (&c, &(r, b))) in self.occupied.iter().zip(&self.served_scratch).enumerate() {
            reach[c as usize] = T::from_f64(r);
            band[c as usize] = b;
            pos[c as usize] = p as u32;
        }
        self.cell_reach = reach;
        self.occupied_pos = pos;
        self.reach_band = band;
        self.band_margin = margin;
        // The links are stale: no schedule may take them for current ones.
        // The last link's links are what the next keeps of them.
        if !self.links_in_prev {
            std::mem::swap(&mut self.prev_links, &mut self.half_links);
            self.links_in_prev = true;
        }
        self.half_links.clear();
        self.half_start.clear();
        self.generation = 0;
        self.link_generation = 0;
        self.full_built = false;
    }

    /// Links every occupied cell to the cells its particles can reach: each
    /// cell serves h up to `margin` times the largest h of its particles
    /// (capped at half the shortest periodic box length), and a cell pair is
    /// linked when its nearest points are closer than the larger of the two
    /// reaches. Call after `sort_and_fill` (and again when an h outgrows its
    /// cell's reach; the cells and the order stay as they are). `h` is in
    /// the sorted order.
    pub fn link(&mut self, h: &[T], margin: f64) {
        self.reaches(h, margin);
        self.link_served();
    }

    /// The links of the reaches the cells have (`set_reaches`).
    fn link_served(&mut self) {
        self.mark_dirty();
        // Two passes over pieces of LINK_PIECE cells, in parallel: every
        // cell's count of links, then, with the counts summed, each piece
        // writes its cells' links into its own part of `half_links`: the
        // same links in the same order for any split. A cell not `dirty`
        // has the links it had (they are a function of its reach and of
        // the occupancy and reaches of the cells in its stencil, all
        // unchanged): counted and copied from the last link's, not walked;
        // a dirty cell's stencil is walked once, into its piece's buffer.
        const LINK_PIECE: usize = 256;
        let mut start = std::mem::take(&mut self.half_start);
        let mut links = std::mem::take(&mut self.half_links);
        let mut walked = std::mem::take(&mut self.link_pieces);
        let cells = self.occupied.len();
        let used = cells.div_ceil(LINK_PIECE);
        if walked.len() < used {
            walked.resize_with(used, Vec::new);
        }
        start.clear();
        start.resize(cells + 1, 0);
        let grid = &*self;
        start[..cells]
            .par_chunks_mut(LINK_PIECE)
            .zip(walked.par_iter_mut())
            .zip(grid.occupied.par_chunks(LINK_PIECE))
            .for_each(|((counts, walked), occupied)| {
                walked.clear();
                for (k, &c) in counts.iter_mut().zip(occupied) {
                    let c = c as usize;
                    *k = if grid.dirty[c] {
                        let before = walked.len();
                        grid.half_links_of(c, |l| walked.push(l));
                        (walked.len() - before) as u32
                    } else {
                        let (s, e) = grid.prev_at[c];
                        e - s
                    };
                }
            });
        let mut sum = 0u32;
        for s in start.iter_mut() {
            let k = *s;
            *s = sum;
            sum += k;
        }
        links.clear();
        links.resize(sum as usize, Link { cell: 0, image: 0 });
        /// Writes the links of the cells of pieces `pieces` into `out`
        /// (their part of the links), halving the pieces over the pool.
        fn fill<T: Real, const D: usize>(
            grid: &CellGrid<T, D>,
            start: &[u32],
            walked: &[Vec<Link>],
            out: &mut [Link],
            pieces: std::ops::Range<usize>,
        ) {
            let first = |piece: usize| start[(piece * LINK_PIECE).min(start.len() - 1)];
            if pieces.len() > 1 {
                let mid = pieces.start + pieces.len() / 2;
                let (lo, hi) = out.split_at_mut((first(mid) - first(pieces.start)) as usize);
                crate::parallel::join(
                    || fill(grid, start, walked, lo, pieces.start..mid),
                    || fill(grid, start, walked, hi, mid..pieces.end),
                );
                return;
            }
            let cells = pieces.start * LINK_PIECE..(pieces.end * LINK_PIECE).min(start.len() - 1);
            let (mut k, mut w) = (0, 0);
            for (&c, p) in grid.occupied[cells.clone()].iter().zip(cells) {
                let c = c as usize;
                let n = (start[p + 1] - start[p]) as usize;
                let from = if grid.dirty[c] {
                    w += n;
                    &walked[pieces.start][w - n..w]
                } else {
                    let (s, e) = grid.prev_at[c];
                    &grid.prev_links[s as usize..e as usize]
                };
                out[k..k + n].copy_from_slice(from);
                k += n;
            }
            debug_assert_eq!(k, out.len());
        }
        fill(&*self, &start, &walked, &mut links, 0..used);
        self.link_pieces = walked;
        self.half_start = start;
        self.half_links = links;
        self.keep_links();
        self.renew_generation();
        self.link_generation = self.generation;
        self.full_built = false;
    }

    /// Marks (`dirty`) the cells whose links `link` must walk: all of them
    /// after a new plan; else those within the largest stencil of a cell
    /// whose occupancy or reach differs from the last link's (a cell's
    /// links read only cells within its stencil, `half_links_of`).
    fn mark_dirty(&mut self) {
        let total: usize = self.dims.iter().product();
        self.dirty.clear();
        if self.prev_reach.len() != total || self.prev_at.len() != total {
            self.dirty.resize(total, true);
            return;
        }
        let mut dirty = std::mem::take(&mut self.dirty);
        dirty.resize(total, false);
        let z = T::splat(Default::default());
        let rmax = self
            .cell_reach
            .iter()
            .fold(z, |m, &r| larger_h(m, r))
            .to_f64();
        let k = self.stencil(rmax);
        let side: usize = k.iter().map(|&k| 2 * k as usize + 1).product();
        let mut marked = 0usize;
        for c in 0..total {
            let occupied = self.cell_start[c] != self.cell_end[c];
            let was = self.prev_at[c].0 != u32::MAX;
            if occupied == was && self.cell_reach[c] == self.prev_reach[c] {
                continue;
            }
            marked += side;
            if marked > total {
                // Changes all over: every cell is walked.
                dirty.iter_mut().for_each(|d| *d = true);
                break;
            }
            // The cells of the largest stencil around it (as
            // `half_links_of` finds them).
            let cc = self.coords(c);
            each_offset(k, |off| {
                if let Some(nb) = self.neighbour(cc, off) {
                    dirty[nb.cell] = true;
                }
            });
        }
        self.dirty = dirty;
    }

    /// Keeps what `link` just linked for the next (`prev_*`).
    fn keep_links(&mut self) {
        let total: usize = self.dims.iter().product();
        self.prev_reach.clear();
        self.prev_reach.extend_from_slice(&self.cell_reach);
        self.prev_at.clear();
        self.prev_at.resize(total, (u32::MAX, 0));
        for (p, &c) in self.occupied.iter().enumerate() {
            self.prev_at[c as usize] = (self.half_start[p], self.half_start[p + 1]);
        }
        // The links themselves stay in `half_links` until the next
        // `set_reaches` moves them here (`links_in_prev`): no copy.
        self.links_in_prev = false;
    }

    /// A new `generation` with the links kept: after a sort that moved
    /// particles between cells that all stay occupied, with the reaches
    /// they had, the links are the same (they join cells, whatever their
    /// particles), but a schedule planned for the old particle ranges must
    /// be planned again.
    pub fn renew_generation(&mut self) {
        // Unique over all grids, so a schedule never mistakes another
        // grid's links for the ones it was planned for.
        static GENERATION: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        self.generation = GENERATION.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }

    /// Whether the last `sort_and_fill` left the same cells occupied as
    /// before it (then links made before it still join the right cells).
    pub fn same_cells(&self) -> bool {
        self.same_occupied
    }

    /// Calls `f` with every half link of occupied cell `cell`: the cells B
    /// (with image) whose nearest point is closer than this cell's reach,
    /// unless B's reach covers the gap too and the offset is not in the half
    /// stencil (its last non-zero component positive): then B links.
    fn half_links_of(&self, cell: usize, mut f: impl FnMut(Link)) {
        let r = self.cell_reach[cell].to_f64();
        let cc = self.coords(cell);
        each_offset(self.stencil(r), |off| {
            if off.iter().all(|&o| o == 0) {
                return;
            }
            // Nearest points of the two cells: (|o| - 1) cells apart per axis.
            let d2 = self.gap2(off);
            if d2 >= r * r {
                return;
            }
            let Some(nb) = self.neighbour(cc, off) else {
                return;
            };
            if self.cell_start[nb.cell] == self.cell_end[nb.cell] {
                return;
            }
            // Both reaches cover the gap: the half-stencil offset links
            // (as in a uniform grid, so linked cells tend to follow each
            // other in memory); else the one whose reach covers it.
            let r_other = self.cell_reach[nb.cell].to_f64();
            let half = off.iter().rev().find(|&&v| v != 0).is_some_and(|&v| v > 0);
            let mine = d2 >= r_other * r_other || half;
            if mine {
                f(Link {
                    cell: nb.cell as u32,
                    image: nb.image,
                });
            }
        });
    }

    /// The offsets per axis (in cells) of the stencil of reach `r`:
    /// enough cells to cover it, plus the slack, at most the axis.
    fn stencil(&self, r: f64) -> [i32; D] {
        std::array::from_fn(|a| {
            let k = (r / self.cell_size[a].to_f64() + SLACK).ceil() as i64;
            k.clamp(1, self.dims[a] as i64) as i32
        })
    }

    /// Builds `full_links` (every cell's links in both directions) from the
    /// half links, unless they are already built for this `link`.
    pub fn build_full_links(&mut self) {
        if self.full_built {
            return;
        }
        let cells = self.occupied.len();
        let mut start = std::mem::take(&mut self.full_start);
        start.clear();
        start.resize(cells + 1, 0);
        for p in 0..cells {
            start[p + 1] += self.half_start[p + 1] - self.half_start[p];
            for l in &self.half_links[self.half_start[p] as usize..self.half_start[p + 1] as usize]
            {
                start[self.occupied_pos[l.cell as usize] as usize + 1] += 1;
            }
        }
        for p in 0..cells {
            start[p + 1] += start[p];
        }
        let mut fill = std::mem::take(&mut self.full_fill);
        fill.clear();
        fill.extend_from_slice(&start[..cells]);
        let mut links = std::mem::take(&mut self.full_links);
        links.clear();
        links.resize(start[cells] as usize, Link { cell: 0, image: 0 });
        for p in 0..cells {
            let from = self.occupied[p];
            for l in &self.half_links[self.half_start[p] as usize..self.half_start[p + 1] as usize]
            {
                links[fill[p] as usize] = *l;
                fill[p] += 1;
                let q = self.occupied_pos[l.cell as usize] as usize;
                links[fill[q] as usize] = Link {
                    cell: from,
                    image: inverse_image(l.image),
                };
                fill[q] += 1;
            }
        }
        self.full_start = start;
        self.full_links = links;
        self.full_fill = fill;
        self.full_built = true;
    }

    /// Whether `full_links` belong to the current links.
    pub fn has_full_links(&self) -> bool {
        self.full_built
    }

    /// Half links of the occupied cell at position `p` of `occupied`.
    #[inline]
    pub fn half(&self, p: usize) -> &[Link] {
        &self.half_links[self.half_start[p] as usize..self.half_start[p + 1] as usize]
    }

    /// All links of the occupied cell at position `p` (after `build_full_links`).
    #[inline]
    pub fn full(&self, p: usize) -> &[Link] {
        debug_assert!(self.full_built, "full links not built");
        &self.full_links[self.full_start[p] as usize..self.full_start[p + 1] as usize]
    }

    /// Sorts the particles into Morton order of their cells (one gather per
    /// field) and records every cell's range. Call after `plan`. Returns
    /// whether any particle changed its cell or its place.
    pub fn sort_and_fill(&mut self, p: &mut Particles<T, D>, scratch: &mut Vec<T>) -> bool {
        // Keys and cells of every particle, in parallel (element-wise, so
        // the same for any thread count; runs in the caller's rayon pool).
        // In pieces of PIECE particles, each a plain loop.
        const PIECE: usize = 4096;
        let n = p.len();
        // The cells before, to tell whether anything moved.
        std::mem::swap(&mut self.cell_of, &mut self.sorted_cells);
        let mut cells = std::mem::take(&mut self.cell_of);
        cells.resize(n, 0);
        {
            // Axis by axis over slices, on lanes: the linear index is the
            // sum of each coordinate times its axis' stride.
            let grid = &*self;
            let mut strides = [1u32; D];
            for a in 1..D {
                strides[a] = strides[a - 1] * grid.dims[a - 1] as u32;
            }
            cells
                .par_chunks_mut(PIECE)
                .enumerate()
                .for_each(|(j, cells)| {
                    let start = j * PIECE;
                    for a in 0..D {
                        let xs = &p.pos[a][start..start + cells.len()];
                        let axis = grid.axis(a);
                        T::cell_coords(
                            xs,
                            axis.origin,
                            axis.inv_cell_size,
                            axis.last,
                            strides[a],
                            a > 0,
                            cells,
                        );
                    }
                });
        }
        self.cell_of = cells;
        if self.cell_of == self.sorted_cells && !self.cell_start.is_empty() {
            // Every particle in the cell it was sorted into: the order
            // and the ranges stand.
            self.same_occupied = true;
            return false;
        }
        // Few changed cell (a sub-step): the order from the cells' keys
        // looked up where the merge reads them, without writing every
        // particle's key first.
        if self.merge_moved() {
            return self.permute_and_fill(p, scratch);
        }
        let mut keys = std::mem::take(&mut self.keys);
        keys.resize(n, 0);
        let (cells, table) = (&self.cell_of, &self.cell_key);
        // The keys, whether they are in order and whether each fits in 32
        // bits, in one pass (one fork): a piece compares its first key
        // with the key of the cell before it.
        let (ordered, narrow) = keys
            .par_chunks_mut(PIECE)
            .zip(cells.par_chunks(PIECE))
            .enumerate()
            .map(|(j, (keys, piece))| {
                for (key, &c) in keys.iter_mut().zip(piece) {
                    *key = table[c as usize];
                }
                let after_last = j == 0 || table[cells[j * PIECE - 1] as usize] <= keys[0];
                let ordered = keys.windows(2).fold(true, |ok, w| ok & (w[0] <= w[1]));
                let narrow = keys.iter().fold(true, |ok, &k| ok & (k < 1 << 32));
                (after_last & ordered, narrow)
            })
            .reduce(|| (true, true), |a, b| (a.0 & b.0, a.1 & b.1));
        self.keys = keys;
        if ordered {
            // Already in order (a gas that did not move across cells).
            let moved = self.cell_of != self.sorted_cells || self.cell_start.is_empty();
            if moved {
                self.fill_ranges();
            } else {
                self.same_occupied = true;
            }
            return moved;
        }
        if narrow {
            // Key and index in one u64: sorts the same as (key, index)
            // pairs, in half the memory and time. The packed values are
            // distinct, so the parallel sort has one possible result.
            // In pieces, each a plain loop (which vectorises; rayon's
            // enumerate per item does not).
            self.keys
                .par_chunks_mut(PIECE)
                .enumerate()
                .for_each(|(j, keys)| {
                    let first = (j * PIECE) as u64;
                    for (i, k) in (first..).zip(keys.iter_mut()) {
                        *k = (*k << 32) | i;
                    }
                });
            self.keys.par_sort_unstable();
            self.keys
                .par_iter()
                .map(|&k| k as u32)
                .collect_into_vec(&mut self.order);
        } else {
            morton::sort_order(&self.keys, &mut self.pairs, &mut self.order);
        }
        self.permute_and_fill(p, scratch)
    }

    /// The particles and their cells permuted by `order`, and the cells'
    /// ranges; true (something moved).
    fn permute_and_fill(&mut self, p: &mut Particles<T, D>, scratch: &mut Vec<T>) -> bool {
        // The keys are spent: they hold the permuted ids meanwhile.
        crate::particles::order_runs(&self.order, &mut self.runs);
        crate::particles::kept_runs(&self.runs, &mut self.runs_kept);
        p.permute_runs(
            &self.order,
            &self.runs,
            &self.runs_kept,
            [scratch, &mut self.permute_scratch],
            &mut self.keys,
        );
        crate::particles::permuted(
            &self.cell_of,
            &self.order,
            &self.runs,
            &mut self.sorted_cells,
        );
        std::mem::swap(&mut self.cell_of, &mut self.sorted_cells);
        self.fill_ranges();
        true
    }

    /// The sort's order when few particles changed cell since the last
    /// sort: the others are still in key order, so the order is theirs
    /// with the changed ones' (sorted) inserted where they belong, by the
    /// packed keys (key << 32 | index, distinct: the one order a full sort
    /// gives, in a pass over N instead of a sort of N), each looked up
    /// from its cell where it is read (no pass writes every particle's
    /// key). False, with `order` not set, when the particles that kept
    /// their cell are out of key order (a new plan numbers the cells
    /// anew), too many changed cell, or a key does not fit in 32 bits.
    fn merge_moved(&mut self) -> bool {
        const PIECE: usize = 64;
        let n = self.cell_of.len();
        if self.cell_start.is_empty() || self.sorted_cells.len() != n {
            return false;
        }
        let (now, before, table) = (&self.cell_of, &self.sorted_cells, &self.cell_key);
        // A particle's packed key (key << 32 | index), None where its cell's
        // key does not fit in 32 bits (then the full sort's path decides).
        let key = |i: usize| {
            let k = table[now[i] as usize];
            (k < 1 << 32).then_some((k << 32) | i as u64)
        };
        // The particles that changed cell, in index order (pieces compared
        // whole first: most hold none). The scratch gets room for the most
        // it takes, so a steady step allocates nothing.
        let at = &mut self.moved_at;
        at.clear();
        at.reserve(n / 8 + PIECE);
        for (j, (a, b)) in now.chunks(PIECE).zip(before.chunks(PIECE)).enumerate() {
            if a != b {
                let changed = a.iter().zip(b).enumerate().filter(|(_, (x, y))| x != y);
                at.extend(changed.map(|(k, _)| (j * PIECE + k) as u32));
                if at.len() > n / 8 {
                    return false;
                }
            }
        }
        let moved = &mut self.moved;
        moved.clear();
        moved.reserve(n / 8 + PIECE);
        for &i in at.iter() {
            match key(i as usize) {
                Some(k) => moved.push(k),
                None => return false,
            }
        }
        moved.sort_unstable();
        let order = &mut self.order;
        order.clear();
        order.reserve(n);
        let mut j = 0;
        let mut last = None;
        let mut start = 0;
        // Each run of particles between two that changed cell: in order
        // when their cells' keys do not decrease (the indices increase).
        for end in at.iter().map(|&i| i as usize).chain([n]) {
            if start < end {
                let cells = &now[start..end];
                let ordered = cells.windows(2).fold(true, |ok, w| {
                    ok & (table[w[0] as usize] <= table[w[1] as usize])
                });
                let (Some(first), Some(top)) = (key(start), key(end - 1)) else {
                    return false;
                };
                if !ordered || last.is_some_and(|l| l > first) {
                    return false;
                }
                last = Some(top);
                let mut from = start;
                while j < moved.len() && moved[j] < top {
                    // The first place in from..end whose key is not below
                    // the moved one's (the keys there are in order).
                    let (mut lo, mut hi) = (from, end);
                    while lo < hi {
                        let mid = lo + (hi - lo) / 2;
                        if key(mid).is_some_and(|k| k < moved[j]) {
                            lo = mid + 1;
                        } else {
                            hi = mid;
                        }
                    }
                    order.extend(from as u32..lo as u32);
                    order.push(moved[j] as u32);
                    (from, j) = (lo, j + 1);
                }
                order.extend(from as u32..end as u32);
            }
            start = end + 1;
        }
        order.extend(moved[j..].iter().map(|&k| k as u32));
        true
    }

    /// Cell ranges from `cell_of` (particles already sorted by cell).
    fn fill_ranges(&mut self) {
        let total: usize = self.dims.iter().product();
        std::mem::swap(&mut self.occupied, &mut self.occupied_before);
        self.fill_occupied(total);
        self.same_occupied = self.occupied == self.occupied_before;
    }

    fn fill_occupied(&mut self, total: usize) {
        if self.cell_start.len() == total && self.cell_end.len() == total {
            // The same cells (a plan clears the ranges): only the cells
            // occupied before hold a range, cleared one by one instead of
            // the whole grid (a sub-step's sort after a few particles
            // changed cell).
            for &c in &self.occupied_before {
                self.cell_start[c as usize] = 0;
                self.cell_end[c as usize] = 0;
            }
        } else {
            self.cell_start.clear();
            self.cell_start.resize(total, 0);
            self.cell_end.clear();
            self.cell_end.resize(total, 0);
        }
        self.occupied.clear();
        let cells = &self.cell_of;
        let n = cells.len();
        if n == 0 {
            return;
        }
        // The first particle of every run of one cell, found 64 at a time
        // as the bits of a word (a compare of neighbours that vectorises,
        // not a branch per particle), then walked bit by bit.
        let mut first = 0usize;
        let mut cell = cells[0];
        for w in 0..n.div_ceil(64) {
            let lo = w * 64;
            let hi = (lo + 64).min(n);
            let from = lo.max(1);
            let mut starts = cells[from..hi]
                .iter()
                .zip(&cells[from - 1..hi - 1])
                .enumerate()
                .fold(0u64, |m, (k, (a, b))| m | (((a != b) as u64) << k))
                << (from - lo);
            while starts != 0 {
                let i = lo + starts.trailing_zeros() as usize;
                starts &= starts - 1;
                self.cell_start[cell as usize] = first as u32;
                self.cell_end[cell as usize] = i as u32;
                self.occupied.push(cell);
                (first, cell) = (i, cells[i]);
            }
        }
        self.cell_start[cell as usize] = first as u32;
        self.cell_end[cell as usize] = n as u32;
        self.occupied.push(cell);
    }

    /// The cells of the particles of `list` (particle indices), once per
    /// run of entries in the same cell: (linear cell, its position in
    /// `occupied`). A list in index order gives every cell once.
    pub fn cells_of<'a>(&'a self, list: &'a [u32]) -> impl Iterator<Item = (usize, usize)> + 'a {
        let mut last = usize::MAX;
        list.iter().filter_map(move |&a| {
            let c = self.cell_of[a as usize] as usize;
            let new = c != last;
            last = c;
            new.then(|| (c, self.occupied_pos[c] as usize))
        })
    }

    /// Particle range of a cell.
    #[inline]
    pub fn range(&self, cell: usize) -> std::ops::Range<usize> {
        self.cell_start[cell] as usize..self.cell_end[cell] as usize
    }
}

/// Calls `f` with every offset in -k..=k per axis, axis 0 fastest (the
/// order of the links).
fn each_offset<const D: usize>(k: [i32; D], mut f: impl FnMut([i32; D])) {
    let mut off: [i32; D] = std::array::from_fn(|a| -k[a]);
    loop {
        f(off);
        let mut a = 0;
        while a < D && off[a] == k[a] {
            off[a] = -k[a];
            a += 1;
        }
        if a == D {
            return;
        }
        off[a] += 1;
    }
}

/// One axis of the grid, for cell coordinates ([`CellGrid::coord_of`]).
#[derive(Clone, Copy)]
struct Axis<T> {
    origin: T,
    inv_cell_size: T,
    /// The last cell coordinate.
    last: u32,
}

impl<T: Real> Axis<T> {
    /// The cell coordinate of position coordinate `x`, clamped into the
    /// grid as `clamp` does (a NaN to 0); the formula of
    /// [`Real::cell_coords`], which the sort uses.
    #[inline(always)]
    fn coord(&self, x: T) -> u32 {
        crate::real::cell_coord(x, self.origin, self.inv_cell_size, self.last)
    }
}

/// The larger of a running largest h and an h, as `max` where neither is
/// NaN (the h are checked before the cells are linked; a NaN `x` leaves
/// `m`), in one compare and select rather than `max`'s NaN handling: for
/// folds kept in registers, which then vectorise (`Num::larger` is for
/// maxima stored back to memory).
#[inline(always)]
pub(crate) fn larger_h<T: Real>(m: T, x: T) -> T {
    if x > m {
        x
    } else {
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cell coordinate is what `clamp` and the cast give, NaN and the
    /// infinities included.
    #[test]
    fn axis_coord_is_the_clamped_floor() {
        fn check<T: Real>(last: u32, scale: f64) {
            let axis = Axis {
                origin: T::from_f64(-1.0),
                inv_cell_size: T::from_f64(4.0 * scale),
                last,
            };
            let reference = |x: T| {
                let c = ((x - axis.origin) * axis.inv_cell_size).to_f64().floor();
                c.clamp(0.0, axis.last as f64) as i32 as u32
            };
            let mut xs: Vec<T> = [
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
                -1.0,
                -0.0,
                1.5,
                1e30,
            ]
            .map(T::from_f64)
            .to_vec();
            xs.extend((-40..60).map(|i| T::from_f64(i as f64 * 0.0625 + 1e-3 * (i % 3) as f64)));
            for &x in &xs {
                assert_eq!(axis.coord(x), reference(x), "x = {x}, last {last}");
            }
            assert_eq!(axis.coord(T::from_f64(f64::NAN)), 0);
            assert_eq!(axis.coord(T::from_f64(1e30)), last);
            // On lanes, for every length around the lane widths and at
            // every offset: the same coordinates, times the stride, set or
            // added.
            let (o, inv) = (axis.origin, axis.inv_cell_size);
            for n in 0..xs.len() {
                let x = &xs[xs.len() - n..];
                let mut out = vec![0u32; n];
                T::cell_coords(x, o, inv, last, 1, false, &mut out);
                let want: Vec<u32> = x.iter().map(|&x| reference(x)).collect();
                assert_eq!(out, want, "{n} positions, last {last}");
                if last < 1000 {
                    T::cell_coords(x, o, inv, last, 10, true, &mut out);
                    let want: Vec<u32> = want.iter().map(|&c| c * 11).collect();
                    assert_eq!(out, want, "{n} positions, added with stride 10");
                }
            }
        }
        check::<f32>(9, 1.0);
        check::<f64>(9, 1.0);
        // A last cell past 2^24, which f32 does not hold exactly, reached
        // by positions that round to integers above and below it.
        for last in [(1 << 24) + 1, (1 << 25) + 3] {
            check::<f32>(last, last as f64 / 12.0);
            check::<f64>(last, last as f64 / 12.0);
        }
    }

    /// Every wanted reach in the band `served_reach_band` gives is served
    /// the reach of the one it was given for, at the band's edges too, and
    /// just outside a band the reach differs or follows r (so `serve`
    /// may take the band for the search).
    #[test]
    fn reach_band_serves_one_reach() {
        let domain = Domain::<f64, 2>::periodic([0.0; 2], [1.0; 2]).unwrap();
        let pos = [vec![0.1, 0.7], vec![0.3, 0.9]];
        let mut g = CellGrid::<f64, 2>::new(1);
        g.plan(&domain, &pos, 0.05).unwrap();
        let limit = g.reach_limit();
        let mut banded = 0;
        for k in 1..4000 {
            let r = k as f64 * 1.7e-4;
            let (served, (lo2, hi)) = g.served_reach_band(r, limit);
            assert_eq!(served, g.served_reach(r, limit), "r = {r}");
            if lo2 > hi * hi {
                // No band: the reach follows r (or the limit) here.
                continue;
            }
            banded += 1;
            assert!(lo2 <= r * r && r <= hi, "r = {r} outside its own band");
            let lo = lo2.max(0.0).sqrt();
            let below = f64::from_bits(lo.to_bits() + 1).max(lo);
            for x in [below, 0.5 * (lo + hi), hi, r] {
                if lo2 <= x * x && x <= hi {
                    assert_eq!(g.served_reach(x, limit), served, "r = {r}, x = {x}");
                }
            }
            let above = f64::from_bits(hi.to_bits() + 1);
            assert!(
                g.served_reach(above, limit) != served || above > limit,
                "r = {r}: {above} past the band is served the same reach"
            );
        }
        assert!(banded > 1000, "only {banded} reaches in a band");
    }

    /// `link` after moves of particles and changes of h walks only the
    /// cells near a change and copies the others' links: the same links,
    /// in the same order, as a walk of every cell, through a sequence of
    /// sorts and relinks (periodic and open boxes, 2D and 3D, h spread 3x).
    #[test]
    fn links_near_changes_are_the_links_of_a_full_walk() {
        fn check<const D: usize>(periodic: bool) {
            let mut rng = crate::ic::SplitMix64(7 + D as u64);
            let n = 3000;
            let (mut p, domain) = crate::ic::random_unit_box::<D>(n, &mut rng, periodic);
            let support = if D == 2 { 0.04 } else { 0.12 };
            for h in p.h.iter_mut() {
                *h = support * (0.5 + rng.uniform() as f32);
            }
            let mut grid = CellGrid::new(1);
            grid.plan(&domain, &p.pos, support).unwrap();
            let mut copied = 0;
            for round in 0..12 {
                grid.sort_and_fill(&mut p, &mut Vec::new());
                grid.link(&p.h, 1.05);
                let mut full = grid.clone();
                full.prev_reach.clear();
                full.link(&p.h, 1.05);
                assert_eq!(grid.half_start, full.half_start, "{D}D round {round}");
                assert_eq!(grid.half_links, full.half_links, "{D}D round {round}");
                copied += grid.dirty.iter().filter(|&&d| !d).count();
                // A few particles move (some across cells), a few h grow
                // or shrink (some past their cell's reach), the order stays.
                let moves = if round % 3 == 0 { 40 } else { 3 };
                for _ in 0..moves {
                    let i = (rng.uniform() * n as f64) as usize % n;
                    for a in 0..D {
                        let x = p.pos[a][i] + (rng.uniform() as f32 - 0.5) * 0.05;
                        p.pos[a][i] = if periodic {
                            x.rem_euclid(1.0)
                        } else {
                            x.clamp(0.0, 1.0)
                        };
                    }
                    let j = (rng.uniform() * n as f64) as usize % n;
                    p.h[j] *= 0.7 + 0.6 * rng.uniform() as f32;
                }
            }
            assert!(copied > 0, "{D}D: every cell walked in every round");
        }
        check::<2>(true);
        check::<2>(false);
        check::<3>(true);
        check::<3>(false);
    }

    /// `link_unless_same_reach` keeps the links exactly when a new `link`
    /// would give every cell the reach it has, and otherwise links as
    /// `link` does: the same reaches and links, through h that drift a
    /// little (mostly within their bands) or jump (past them).
    #[test]
    fn links_kept_only_for_the_same_reaches() {
        let mut rng = crate::ic::SplitMix64(11);
        let n = 2000;
        let (mut p, domain) = crate::ic::random_unit_box::<2>(n, &mut rng, true);
        let support = 0.05;
        for h in p.h.iter_mut() {
            *h = support * (0.5 + rng.uniform() as f32);
        }
        let mut grid = CellGrid::new(1);
        grid.plan(&domain, &p.pos, support).unwrap();
        grid.sort_and_fill(&mut p, &mut Vec::new());
        grid.link(&p.h, 1.05);
        let (mut kept, mut linked) = (0, 0);
        for round in 0..40 {
            let mut fresh = grid.clone();
            fresh.link(&p.h, 1.05);
            let same = fresh.cell_reach == grid.cell_reach;
            let before = grid.generation;
            let relinked = grid.link_unless_same_reach(&p.h, 1.05);
            assert_eq!(relinked, !same, "round {round}");
            assert_eq!(grid.cell_reach, fresh.cell_reach, "round {round}");
            assert_eq!(grid.half_start, fresh.half_start, "round {round}");
            assert_eq!(grid.half_links, fresh.half_links, "round {round}");
            if relinked {
                linked += 1;
                assert_ne!(
                    grid.generation, before,
                    "round {round}: relinked, same generation"
                );
            } else {
                kept += 1;
                assert_eq!(
                    grid.generation, before,
                    "round {round}: kept, new generation"
                );
            }
            // Every h drifts by a part in a thousand; in every third round
            // a few jump by up to 40%.
            for h in p.h.iter_mut() {
                *h *= 1.0 + 1e-3 * (rng.uniform() as f32 - 0.5);
            }
            if round % 3 == 2 {
                for _ in 0..5 {
                    let j = (rng.uniform() * n as f64) as usize % n;
                    p.h[j] *= 0.6 + 0.8 * rng.uniform() as f32;
                }
            }
        }
        assert!(
            kept > 5 && linked > 5,
            "kept {kept}, linked {linked}: both ways not tried"
        );
    }

    /// The full links `build_full_links` gives (a counting sort in place)
    /// are those of a plain walk of every half link in order (each pushed
    /// to its own cell's list and, inverted, to the list of the cell it
    /// links), for boxes of thousands of cells and for a box so small that
    /// cells link their own images.
    #[test]
    fn full_links_are_the_walk_of_every_half_link() {
        fn walk<T: Real, const D: usize>(g: &CellGrid<T, D>) -> (Vec<u32>, Vec<Link>) {
            let cells = g.occupied.len();
            let mut lists = vec![Vec::new(); cells];
            for p in 0..cells {
                for l in g.half(p) {
                    lists[p].push(*l);
                    let back = Link {
                        cell: g.occupied[p],
                        image: inverse_image(l.image),
                    };
                    lists[g.occupied_pos[l.cell as usize] as usize].push(back);
                }
            }
            let mut start = vec![0u32];
            for list in &lists {
                start.push(start.last().unwrap() + list.len() as u32);
            }
            (start, lists.concat())
        }
        fn check<const D: usize>(n: usize, support: f32, seed: u64) -> (usize, bool) {
            let mut rng = crate::ic::SplitMix64(seed);
            let (mut p, domain) = crate::ic::random_unit_box::<D>(n, &mut rng, true);
            for h in p.h.iter_mut() {
                *h = support * (0.3 + rng.uniform() as f32);
            }
            let mut g = CellGrid::new(1);
            g.plan(&domain, &p.pos, support).unwrap();
            g.sort_and_fill(&mut p, &mut Vec::new());
            g.link(&p.h, 1.05);
            g.build_full_links();
            let (start, links) = walk(&g);
            assert!(start.len() > 1, "{D}D: no cells");
            assert_eq!(g.full_start, start, "{D}D, {n} particles");
            assert_eq!(g.full_links, links, "{D}D, {n} particles");
            assert!(
                links.iter().any(|l| l.image != 0),
                "{D}D: no periodic images linked"
            );
            let own =
                (0..g.occupied.len()).any(|p| g.half(p).iter().any(|l| l.cell == g.occupied[p]));
            (g.occupied.len(), own)
        }
        // Thousands of cells (many pieces), then a box of a few cells.
        assert!(check::<2>(40000, 0.006, 3).0 > 4000);
        assert!(check::<3>(30000, 0.04, 5).0 > 4000);
        assert!(check::<2>(12, 0.4, 7).1, "2D: no cell links its own image");
        assert!(check::<3>(10, 0.45, 9).1, "3D: no cell links its own image");
    }

    #[test]
    fn inverse_image_swaps_minus_and_plus() {
        // axis 0: -L, axis 1: none, axis 2: +L
        let img = 1 | (2 << 4);
        assert_eq!(inverse_image(img), 2 | (1 << 4));
        assert_eq!(inverse_image(inverse_image(img)), img);
        assert_eq!(inverse_image(0), 0);
    }
}
