//! `Passes`: how one pair pass (density or force) runs, on the lane
//! engine in the simulation's pool or on the sequential scalar reference,
//! symmetric over everybody or gathered over a list. Shared by the h
//! iteration and the force computation, so it sits apart from both.

use super::pool::{in_pool, Pool};
use crate::engine::{self, Engine, Geometry, Interaction};
use crate::grid::CellGrid;
use crate::real::Real;

/// Runs a pass on the configured path: the lane engine in the simulation's
/// pool (or rayon's global one), or the sequential scalar reference.
pub(super) struct Passes<'a, T: Real, const D: usize> {
    pub(super) simd: bool,
    pub(super) pool: &'a Pool,
    pub(super) grid: &'a CellGrid<T, D>,
}

impl<T: Real, const D: usize> Passes<'_, T, D> {
    fn in_pool<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        in_pool(self.pool, f)
    }

    fn symmetric<I: Interaction<T, D>>(
        &self,
        engine: &mut Engine<T>,
        geo: Geometry<'_, T, D>,
        inter: &I,
        out: &mut [Vec<T>],
    ) {
        if self.simd {
            let grid = self.grid;
            self.in_pool(|| engine.symmetric::<T::Lanes, D, I>(grid, geo, inter, out));
        } else {
            engine::symmetric_scalar(self.grid, geo, inter, out);
        }
    }

    /// A symmetric pass over everybody, or a gather over `list`.
    pub(super) fn pass<I: Interaction<T, D>>(
        &self,
        engine: &mut Engine<T>,
        geo: Geometry<'_, T, D>,
        inter: &I,
        everybody: bool,
        list: &[u32],
        out: &mut [Vec<T>],
    ) {
        if everybody {
            self.symmetric(engine, geo, inter, out);
        } else {
            debug_assert!(self.grid.has_full_links());
            self.gather(engine, geo, inter, list, out);
        }
    }

    fn gather<I: Interaction<T, D>>(
        &self,
        engine: &mut Engine<T>,
        geo: Geometry<'_, T, D>,
        inter: &I,
        list: &[u32],
        out: &mut [Vec<T>],
    ) {
        if self.simd {
            let grid = self.grid;
            self.in_pool(|| engine.gather::<T::Lanes, D, I>(grid, geo, inter, list, out));
        } else {
            engine::gather_scalar(self.grid, geo, inter, list, out);
        }
    }
}
