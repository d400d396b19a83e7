//! The neighbour structure: the checks on h and the typical h that sizes
//! the cells, the Morton sort into the cells and their links (rebuilt for
//! every force computation, relinked when an h outgrows its cell's reach
//! during the h iteration). Apart because the h iteration, the time-bin
//! limiter and the distributed grid all build on it.

use std::time::Instant;

use rayon::prelude::*;

use super::pool::in_pool;
use super::{Simulation, MIN_LEN};
use crate::error::{Error, Result};
use crate::grid::larger_h;
use crate::real::Real;

/// Cells are `CELL_MARGIN` times this quantile of h wide: the typical
/// particle's support fits one cell, whatever the spread of h (the few
/// larger h reach further through their own cells' links).
pub(super) const CELL_QUANTILE: f64 = 0.9;
/// See `CELL_QUANTILE`.
pub(super) const CELL_MARGIN: f64 = 1.1;
/// Each cell's links serve h up to this factor times its largest h, so h
/// may grow a little during the iteration without new links.
pub(super) const REACH_MARGIN: f64 = 1.05;

/// The support the cells are sized for from a typical h: `CELL_MARGIN`
/// times it, rounded up to a level 2^(1/8) apart, so the cells change only
/// when the typical h has moved by a level.
pub(super) fn cell_support(typical: f64) -> f64 {
    ((8.0 * (typical * CELL_MARGIN).log2()).ceil() / 8.0).exp2()
}

/// Typical h that give surely the cell support `support` (away from the
/// level's edges by far more than the rounding of `cell_support`).
fn same_level(support: f64) -> (f64, f64) {
    let m = (8.0 * support.log2()).round();
    let lo = ((m - 1.0) / 8.0).exp2() / CELL_MARGIN;
    let hi = (m / 8.0).exp2() / CELL_MARGIN;
    (lo * (1.0 + 1e-9), hi * (1.0 - 1e-9))
}

/// Whether every h of `c` is finite and positive, and the largest (where
/// they are: otherwise it is not used). Eight running values, so that the
/// loop vectorises (a fold through `max`, which minds NaN, does not); the
/// largest of finite values is the same in any order.
fn good_and_largest<T: Real>(c: &[T], zero: T) -> (bool, T) {
    const W: usize = 8;
    let mut good = [true; W];
    let mut most = [zero; W];
    let whole = c.chunks_exact(W);
    let rest = whole.remainder();
    for w in whole {
        for k in 0..W {
            let h = w[k];
            good[k] &= h.is_finite() & (h > zero);
            most[k] = larger_h(most[k], h);
        }
    }
    let mut all = good.iter().all(|&g| g);
    let mut m = most.iter().fold(zero, |m, &x| m.max(x));
    for &h in rest {
        all &= h.is_finite() & (h > zero);
        m = m.max(h);
    }
    (all, m)
}

impl<T: Real, const D: usize> Simulation<T, D> {
    /// Checks every h (finite, positive, below half the shortest periodic
    /// box length) and returns a typical one: the `CELL_QUANTILE` of a
    /// sample of at most 4096 h, taken at a fixed stride, or the last
    /// typical h where that quantile surely has its `cell_support` (two
    /// counts over the sample instead of a selection: the support, all
    /// the callers use, is the same).
    pub(super) fn check_h(&mut self) -> Result<f64> {
        let local = self.check_h_local();
        let (hmax, limit) = match self.comm() {
            None => local?,
            Some(c) => {
                let (h, limit) = self.agreed(local)?;
                (crate::comm::max_f64(c, [h])[0], limit)
            }
        };
        let n = self.n_total();
        if n < 2 {
            return Ok(hmax);
        }
        // Every stride-th particle of the (whole run's) order.
        let stride = n.div_ceil(4096).max(1);
        let p = &self.particles;
        self.h_sample.clear();
        match self.comm() {
            None => self
                .h_sample
                .extend(p.h.iter().step_by(stride).map(|h| h.to_f64())),
            Some(c) => {
                let (before, _) = crate::comm::exscan_u64(c, p.len() as u64);
                let first = (stride - before as usize % stride) % stride;
                let mine: Vec<f64> =
                    p.h.iter()
                        .skip(first)
                        .step_by(stride)
                        .map(|h| h.to_f64())
                        .collect();
                self.h_sample = crate::comm::gather_values(c, &mine).concat();
            }
        }
        let k = ((self.h_sample.len() - 1) as f64 * CELL_QUANTILE) as usize;
        let last = self.last_typical;
        if last > 0.0 {
            // The k-th smallest is in (a, b] when at most k samples are at
            // or below a and more than k at or below b.
            let (a, b) = same_level(cell_support(last));
            let (below_a, below_b) = self.h_sample.iter().fold((0, 0), |(x, y), &h| {
                (x + (h <= a) as usize, y + (h <= b) as usize)
            });
            if b < limit && below_a <= k && below_b > k {
                return Ok(last);
            }
        }
        let (_, typical, _) = self.h_sample.select_nth_unstable_by(k, f64::total_cmp);
        let typical = (*typical).min(limit);
        self.last_typical = typical;
        Ok(typical)
    }

    /// The checks of `check_h` on this rank's particles: the largest h
    /// and the limit on it.
    fn check_h_local(&self) -> Result<(f64, f64)> {
        let p = &self.particles;
        let zero = T::splat(Default::default());
        // Own particles only: a ghost's owner checks it.
        let owned = self.owned();
        let mut limit = f64::INFINITY;
        for k in 0..D {
            if self.domain.periodic[k] {
                limit = limit.min(0.5 * self.domain.length(k).to_f64());
            }
        }
        // The common case first, in a pass that branches on nothing: every
        // h finite and positive, the largest below the limit. Only when
        // that fails does the pass below find the particle to name.
        let (good, hmax) = in_pool(&self.pool, || {
            p.h[owned.clone()]
                .par_chunks(MIN_LEN)
                .map(|c| good_and_largest(c, zero))
                .reduce(|| (true, zero), |a, b| (a.0 & b.0, a.1.max(b.1)))
        });
        if good && hmax.to_f64() < limit {
            return Ok((hmax.to_f64(), limit));
        }
        // The first bad h, else the first largest (the same for any split).
        let (bad, imax, hmax) = in_pool(&self.pool, || {
            p.h[owned.clone()]
                .par_iter()
                .enumerate()
                .map(|(k, h)| (k + owned.start, h))
                .with_min_len(MIN_LEN)
                .map(|(i, &h)| (!(h.is_finite() && h > zero), i, h))
                .reduce(
                    || (false, usize::MAX, zero),
                    |x, y| {
                        let first = if x.1 <= y.1 { (x, y) } else { (y, x) };
                        match first {
                            (a, _) if a.0 => a,
                            (_, b) if b.0 => b,
                            (a, b) if b.2 > a.2 => b,
                            (a, _) => a,
                        }
                    },
                )
        });
        if bad {
            let h = p.h[imax];
            return Err(Error::InvalidValue {
                id: p.id[imax],
                index: imax,
                field: "h",
                value: h.to_f64(),
                expected: "finite and positive",
            });
        }
        let h = hmax.to_f64();
        if h >= limit {
            return Err(Error::SupportTooLarge {
                id: p.id[imax],
                index: imax,
                h,
                limit,
            });
        }
        Ok((h, limit))
    }

    /// Sizes the cells from the typical h, sorts the particles into them
    /// and links every cell to the cells its own largest h reaches.
    pub(super) fn rebuild_grid(&mut self) -> Result<()> {
        if self.dist.is_some() {
            return self.rebuild_grid_distributed();
        }
        let start = Instant::now();
        let typical = self.check_h()?;
        // On levels 2^(1/8) apart, so the cells change only when the typical
        // h has moved by a level.
        let support = T::from_f64(cell_support(typical));
        let (grid, particles, scratch) = (&mut self.grid, &mut self.particles, &mut self.scratch);
        let (domain, pos) = (&self.domain, &particles.pos);
        let keep = in_pool(&self.pool, || grid.serves(domain, pos, support));
        if !keep {
            grid.plan(domain, pos, support)?;
        }
        in_pool(&self.pool, || {
            let moved = grid.sort_and_fill(particles, scratch);
            // The links stay when the same cells are occupied and no
            // cell's reach changed level (a quiet gas, or a step with few
            // active particles: links join cells, whatever particles they
            // hold); particles that moved between such cells only need the
            // schedules planned again. Either way the links are a function
            // of the particles alone, whatever they were before, so a
            // resumed run finds the same ones.
            if !keep || !grid.same_cells() {
                grid.link(&particles.h, REACH_MARGIN);
            } else if !grid.link_unless_same_reach(&particles.h, REACH_MARGIN) && moved {
                grid.renew_generation();
            }
        });
        self.stats.time_neighbours += start.elapsed().as_secs_f64();
        Ok(())
    }

    /// New links for the current h (the cells and the order stay): after
    /// an h outgrew its cell's reach during the iteration.
    pub(super) fn relink(&mut self) -> Result<()> {
        let start = Instant::now();
        self.check_h()?;
        let (grid, particles) = (&mut self.grid, &self.particles);
        in_pool(&self.pool, || grid.link(&particles.h, REACH_MARGIN));
        self.stats.time_neighbours += start.elapsed().as_secs_f64();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::good_and_largest;

    /// The eight-lane pass says what the plain fold says: whether every h
    /// is finite and positive, and (then) the largest, for every length
    /// around the lanes and a bad value at every place.
    #[test]
    fn good_and_largest_is_the_plain_fold() {
        let plain = |c: &[f32]| {
            c.iter().fold((true, 0.0f32), |(good, m), &h| {
                (good & (h.is_finite() & (h > 0.0)), m.max(h))
            })
        };
        for n in 0..40 {
            let c: Vec<f32> = (0..n).map(|i| 0.1 + ((i * 7919) % 23) as f32).collect();
            assert_eq!(good_and_largest(&c, 0.0), plain(&c), "{n} good values");
            for at in 0..n {
                for bad in [f32::NAN, f32::INFINITY, 0.0, -1.0] {
                    let mut d = c.clone();
                    d[at] = bad;
                    let (good, _) = good_and_largest(&d, 0.0);
                    assert!(!good, "{bad} at {at} of {n}");
                    assert_eq!(good, plain(&d).0);
                }
            }
        }
    }
}
