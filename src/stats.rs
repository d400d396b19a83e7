//! Diagnostics of the neighbour search: how much of the work the cell
//! stencil hands to the pair engine is real.
//!
//! The engine tests every candidate pair the half stencil produces (the
//! pairs a < b of a cell, and a against every b of the half-stencil cells)
//! and evaluates those within support, r_ab < max(h_a, h_b). The fraction
//! within support is the candidate-pair efficiency: with cells one support
//! radius wide it is about V_d / 3^d at best (the ball of radius h inside
//! the (3h)^d block of the full stencil: 0.67 in 1D, 0.35 in 2D, 0.16 in
//! 3D), lower by the grid's margin on the support. Sequential and scalar:
//! this is for reports, not for the step.

use crate::grid::CellGrid;
use crate::real::Real;

/// Pair counts of one symmetric pass over a grid.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PairStatistics {
    /// Unordered candidate pairs the half stencil visits (self pairs excluded).
    pub candidates: u64,
    /// Candidates with r_ab < max(h_a, h_b): the pair interactions of a pass.
    pub in_support: u64,
}

impl PairStatistics {
    /// `in_support / candidates` (0 without candidates).
    pub fn efficiency(&self) -> f64 {
        if self.candidates == 0 {
            0.0
        } else {
            self.in_support as f64 / self.candidates as f64
        }
    }
}

impl<T: Real, const D: usize> CellGrid<T, D> {
    /// Counts the candidate pairs of a symmetric pass over this grid and
    /// those within support, with the same distances (nearest image, in
    /// `T`) and criterion as the engine. `pos` and `h` are the particles in
    /// the grid's (sorted) order.
    pub fn pair_statistics(&self, pos: &[Vec<T>; D], h: &[T]) -> PairStatistics {
        let mut s = PairStatistics::default();
        let zero = [T::splat(Default::default()); D];
        for (p, &cell) in self.occupied.iter().enumerate() {
            let ra = self.range(cell as usize);
            let others: Vec<_> = self
                .half(p)
                .iter()
                .map(|l| (self.range(l.cell as usize), self.shift(l.image)))
                .collect();
            for a in ra.clone() {
                let xa: [T; D] = std::array::from_fn(|k| pos[k][a]);
                let mut count = |b: usize, shift: &[T; D]| {
                    let mut r2 = T::splat(Default::default());
                    for k in 0..D {
                        let d = xa[k] - (pos[k][b] + shift[k]);
                        r2 += d * d;
                    }
                    let hm = h[a].max(h[b]);
                    s.candidates += 1;
                    s.in_support += u64::from(r2 < hm * hm);
                };
                for b in a + 1..ra.end {
                    count(b, &zero);
                }
                for (rb, shift) in &others {
                    for b in rb.clone() {
                        count(b, shift);
                    }
                }
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use crate::domain::Domain;
    use crate::grid::CellGrid;
    use crate::ic::SplitMix64;
    use crate::particles::Particles;

    /// In-support pairs agree with a brute-force count under the minimum
    /// image; candidates with the cell occupancies.
    fn check<const D: usize>(n: usize, h: f64) {
        let mut rng = SplitMix64(3);
        let mut p = Particles::<f64, D>::zeros(n);
        for x in p.pos.iter_mut().flatten() {
            *x = rng.uniform();
        }
        for (i, x) in p.h.iter_mut().enumerate() {
            *x = h * (0.7 + 0.3 * (i % 5) as f64 / 4.0);
        }
        let domain = Domain::periodic([0.0; D], [1.0; D]).unwrap();
        let mut grid = CellGrid::new(1);
        grid.plan(&domain, &p.pos, h * 1.1).unwrap();
        assert!(grid.dims.iter().all(|&d| d >= 3), "{:?}", grid.dims);
        grid.sort_and_fill(&mut p, &mut Vec::new());
        grid.link(&p.h, 1.1);
        let s = grid.pair_statistics(&p.pos, &p.h);
        let mut brute = 0u64;
        for a in 0..n {
            for b in a + 1..n {
                let r2: f64 = (0..D)
                    .map(|k| domain.separation(k, p.pos[k][a], p.pos[k][b]).powi(2))
                    .sum();
                brute += u64::from(r2 < p.h[a].max(p.h[b]).powi(2));
            }
        }
        let mut candidates = 0u64;
        for (i, &c) in grid.occupied.iter().enumerate() {
            let m = grid.range(c as usize).len() as u64;
            candidates += m * (m - 1) / 2;
            for l in grid.half(i) {
                candidates += m * grid.range(l.cell as usize).len() as u64;
            }
        }
        assert_eq!(
            (s.in_support, s.candidates),
            (brute, candidates),
            "{D}D: (in support, candidates)"
        );
        assert!(s.efficiency() > 0.05 && s.efficiency() < 0.7, "{s:?}");
    }

    #[test]
    fn counts_match_brute_force() {
        check::<1>(300, 0.05);
        check::<2>(1500, 0.08);
        check::<3>(1500, 0.2);
    }
}
