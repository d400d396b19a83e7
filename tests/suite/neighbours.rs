//! The neighbour search against brute force: every pair with
//! r < max(h_a, h_b) (nearest periodic image) is visited exactly once by the
//! symmetric pass and once from each side by the gather pass, and no other
//! pair is; in 1, 2 and 3 dimensions, periodic, open and mixed boxes, with
//! a spread of h, with cells of one and of half a support radius, and with
//! only 2 or 3 cells per periodic axis (support close to half the box).

use crate::common;

use simd_sph::domain::Domain;
use simd_sph::engine::{self, Accum, Engine, Geometry, Interaction};
use simd_sph::grid::CellGrid;
use simd_sph::ic::SplitMix64;
use simd_sph::real::{Num, Real};
use simd_sph::Particles;

/// Per-particle sums: neighbour count, sum of neighbour ids, sum of their
/// squares. Ids are small integers, so every sum is exact in f64 and a pair
/// found twice (or one missed, or a wrong one) shows up.
#[derive(Clone, Copy)]
struct IdSums<V>([V; 3]);

impl<V: Num> Accum<V> for IdSums<V> {
    const LEN: usize = 3;
    fn zero() -> Self {
        IdSums([V::splat(Default::default()); 3])
    }
    fn get(&self, k: usize) -> V {
        self.0[k]
    }
    fn set(&mut self, k: usize, v: V) {
        self.0[k] = v;
    }
}

/// The interaction: a collects b's id, b collects a's.
struct CountIds<'a> {
    id: &'a [f64],
}

impl<const D: usize> Interaction<f64, D> for CountIds<'_> {
    type P<V: Num<Scalar = f64>> = V;
    type Acc<V: Num<Scalar = f64>> = IdSums<V>;

    fn load<V: Num<Scalar = f64>>(&self, get: impl Fn(&[f64]) -> V) -> V {
        get(self.id)
    }

    fn pair<V: Num<Scalar = f64>>(
        &self,
        a: &V,
        b: &V,
        _dx: [V; D],
        _r2: V,
    ) -> (IdSums<V>, IdSums<V>) {
        let one = V::splat(1.0);
        (IdSums([one, *b, *b * *b]), IdSums([one, *a, *a * *a]))
    }
}

/// Brute force over all pairs and all periodic images (shift -L, 0, +L per
/// periodic axis), with the engine's arithmetic: dx = x_a - (x_b + shift),
/// pair if |dx|^2 < max(h_a, h_b)^2. Self included once (shift 0). Returns
/// the sums per particle and the largest number of images of one pair
/// within range (must be 1: nearest image only).
fn brute_force<const D: usize>(
    pos: &[Vec<f64>; D],
    h: &[f64],
    id: &[f64],
    domain: &Domain<f64, D>,
) -> (Vec<[f64; 3]>, usize) {
    let n = h.len();
    let mut shifts: Vec<[f64; D]> = vec![[0.0; D]];
    for a in 0..D {
        if domain.periodic[a] {
            let l = domain.length(a);
            let mut more = Vec::new();
            for s in &shifts {
                for sign in [-1.0, 1.0] {
                    let mut t = *s;
                    t[a] = sign * l;
                    more.push(t);
                }
            }
            shifts.extend(more);
        }
    }
    let mut out = vec![[0.0; 3]; n];
    let mut max_images = 0;
    for a in 0..n {
        for b in 0..n {
            let hm = h[a].max(h[b]);
            let mut images = 0;
            for s in &shifts {
                let mut r2 = 0.0;
                for k in 0..D {
                    let d = pos[k][a] - (pos[k][b] + s[k]);
                    r2 += d * d;
                }
                if r2 < hm * hm {
                    images += 1;
                    out[a][0] += 1.0;
                    out[a][1] += id[b];
                    out[a][2] += id[b] * id[b];
                }
            }
            if a != b {
                max_images = max_images.max(images);
            }
        }
    }
    (out, max_images)
}

/// The grid the passes walk: cells of `support / reach`, the particles
/// sorted into them, every cell linked for its own largest h (both ways).
fn linked_grid<const D: usize>(
    domain: &Domain<f64, D>,
    p: &mut Particles<f64, D>,
    support: f64,
    reach: usize,
) -> CellGrid<f64, D> {
    let mut grid = CellGrid::<f64, D>::new(reach);
    grid.plan(domain, &p.pos, support).unwrap();
    grid.sort_and_fill(p, &mut Vec::new());
    grid.link(&p.h, 1.0);
    grid.build_full_links();
    grid
}

/// One case: `n` random particles in `[lo, hi)` with h uniform in
/// `[h_max / 3, h_max)`, a grid of `reach` cells per support radius.
/// Checks the symmetric and the gather pass against brute force; returns
/// (cells per axis, mean neighbour count).
fn check_case<const D: usize>(
    seed: u64,
    n: usize,
    lo: [f64; D],
    hi: [f64; D],
    periodic: [bool; D],
    h_max: f64,
    reach: usize,
) -> ([usize; D], f64) {
    check_spread(seed, n, lo, hi, periodic, h_max, 3.0, reach)
}

/// As `check_case` with h uniform in `[h_max / spread, h_max)` and cells
/// sized from the smallest h: the larger h reach over many cells through
/// their own cells' links. Also checks the lane engine (exact: the sums
/// are small integers).
#[allow(clippy::too_many_arguments)]
fn check_spread<const D: usize>(
    seed: u64,
    n: usize,
    lo: [f64; D],
    hi: [f64; D],
    periodic: [bool; D],
    h_max: f64,
    spread: f64,
    reach: usize,
) -> ([usize; D], f64) {
    let label = format!(
        "{D}D n {n} periodic {periodic:?} h_max {h_max} spread {spread} reach {reach} seed {seed}"
    );
    let mut rng = SplitMix64(seed);
    let domain = Domain::new(lo, hi, periodic).unwrap();
    let mut p = Particles::<f64, D>::zeros(n);
    p.pos = common::random_points(&mut rng, n, lo, hi);
    p.h = common::random_values(&mut rng, n, h_max / spread, h_max);
    let h_top = p.h.iter().cloned().fold(0.0, f64::max);
    let h_low = p.h.iter().cloned().fold(f64::INFINITY, f64::min);
    // Cells from the largest h for the classic spread, from the smallest
    // for a wide one.
    let cell_h = if spread > 3.0 { h_low } else { h_top };
    let grid = linked_grid(&domain, &mut p, cell_h, reach);
    for (i, &h) in p.h.iter().enumerate() {
        let reach = grid.cell_reach[grid.cell_of[i] as usize];
        assert!(
            h <= reach,
            "{label}: h {h} of index {i} beyond its cell's reach {reach}"
        );
    }
    let id: Vec<f64> = p.id.iter().map(|&i| i as f64).collect();
    let inter = CountIds { id: &id };
    let geo = Geometry::of(&p);
    let (expected, max_images) = brute_force(&p.pos, &p.h, &id, &domain);
    assert!(
        max_images <= 1,
        "{label}: a pair is within range through {max_images} images (test set-up wrong)"
    );

    let mut sym = vec![Vec::new(); 3];
    engine::symmetric_scalar(&grid, geo, &inter, &mut sym);
    // The gather pass on every other particle first, to check that it
    // writes only the listed entries, then on the rest.
    let mut gat = vec![vec![-1.0; n]; 3];
    let even: Vec<u32> = (0..n as u32).filter(|i| i % 2 == 0).collect();
    let odd: Vec<u32> = (0..n as u32).filter(|i| i % 2 == 1).collect();
    engine::gather_scalar(&grid, geo, &inter, &even, &mut gat);
    for &i in &odd {
        for (k, g) in gat.iter().enumerate() {
            assert_eq!(
                g[i as usize], -1.0,
                "{label}: gather wrote slot {k} of unlisted {i}"
            );
        }
    }
    engine::gather_scalar(&grid, geo, &inter, &odd, &mut gat);
    // The lane engine: the same sums, exactly.
    let mut eng = Engine::<f64>::new();
    let mut sym_lanes = vec![Vec::new(); 3];
    eng.symmetric::<<f64 as Real>::Lanes, D, _>(&grid, geo, &inter, &mut sym_lanes);
    let all: Vec<u32> = (0..n as u32).collect();
    let mut gat_lanes = vec![Vec::new(); 3];
    eng.gather::<<f64 as Real>::Lanes, D, _>(&grid, geo, &inter, &all, &mut gat_lanes);
    assert_eq!(
        sym_lanes, sym,
        "{label}: lane engine symmetric pass differs from the scalar one"
    );
    assert_eq!(
        gat_lanes, gat,
        "{label}: lane engine gather pass differs from the scalar one"
    );

    let names = ["count", "sum of ids", "sum of ids^2"];
    for i in 0..n {
        for k in 0..3 {
            assert_eq!(
                sym[k][i], expected[i][k],
                "{label}: symmetric pass, particle id {} (index {i}): {} = {} but brute force {}",
                p.id[i], names[k], sym[k][i], expected[i][k]
            );
            assert_eq!(
                gat[k][i], expected[i][k],
                "{label}: gather pass, particle id {} (index {i}): {} = {} but brute force {}",
                p.id[i], names[k], gat[k][i], expected[i][k]
            );
        }
    }
    let mean = expected.iter().map(|e| e[0]).sum::<f64>() / n as f64;
    (grid.dims, mean)
}

fn report<const D: usize>(name: &str, dims: [usize; D], mean: f64) {
    common::figure(
        "neighbours",
        name,
        format!("cells {dims:?}, mean neighbours {mean:.1}: all pairs match brute force"),
    );
}

#[test]
fn periodic_1d() {
    for (reach, seed) in [(1, 1), (2, 2), (3, 3)] {
        let (d, m) = check_case::<1>(seed, 400, [-1.0], [2.0], [true], 0.1, reach);
        report(&format!("1D periodic reach {reach}"), d, m);
    }
}

#[test]
fn open_1d() {
    for (reach, seed) in [(1, 11), (2, 12)] {
        let (d, m) = check_case::<1>(seed, 400, [0.0], [1.0], [false], 0.03, reach);
        report(&format!("1D open reach {reach}"), d, m);
    }
}

#[test]
fn periodic_2d() {
    for (reach, seed) in [(1, 21), (2, 22)] {
        let (d, m) = check_case::<2>(seed, 1200, [0.0, -0.5], [1.0, 1.0], [true; 2], 0.09, reach);
        report(&format!("2D periodic reach {reach}"), d, m);
    }
}

#[test]
fn open_and_mixed_2d() {
    for (reach, seed) in [(1, 31), (2, 32)] {
        let (d, m) = check_case::<2>(seed, 1200, [0.0; 2], [1.0; 2], [false; 2], 0.08, reach);
        report(&format!("2D open reach {reach}"), d, m);
        let (d, m) = check_case::<2>(
            seed + 5,
            1200,
            [0.0; 2],
            [1.0; 2],
            [true, false],
            0.08,
            reach,
        );
        report(&format!("2D periodic x, open y, reach {reach}"), d, m);
    }
}

#[test]
fn periodic_3d() {
    for (reach, seed) in [(1, 41), (2, 42)] {
        let (d, m) = check_case::<3>(seed, 2000, [0.0; 3], [1.0; 3], [true; 3], 0.2, reach);
        report(&format!("3D periodic reach {reach}"), d, m);
    }
}

#[test]
fn open_and_mixed_3d() {
    for (reach, seed) in [(1, 51), (2, 52)] {
        let (d, m) = check_case::<3>(seed, 2000, [0.0; 3], [1.0; 3], [false; 3], 0.2, reach);
        report(&format!("3D open reach {reach}"), d, m);
        let (d, m) = check_case::<3>(
            seed + 5,
            2000,
            [0.0; 3],
            [1.0, 1.0, 2.0],
            [true, false, true],
            0.2,
            reach,
        );
        report(&format!("3D periodic x z, open y, reach {reach}"), d, m);
    }
}

/// Support close to half the box: only 2 or 3 cells per periodic axis, so
/// a cell is its own neighbour's neighbour and the same cell pair is met
/// through several periodic shifts; each image must still count once.
#[test]
fn few_cells_per_periodic_axis() {
    let mut seen = std::collections::BTreeSet::new();
    for (h_max, want) in [(0.49, 2), (0.45, 2), (0.34, 2), (0.33, 3), (0.26, 3)] {
        let (d, m) = check_case::<1>(60 + want as u64, 300, [0.0], [1.0], [true], h_max, 1);
        assert_eq!(d, [want], "1D h_max {h_max}: cells per axis");
        report(&format!("1D periodic h_max {h_max} L"), d, m);
        let (d, m) = check_case::<2>(70, 500, [0.0; 2], [1.0; 2], [true; 2], h_max, 1);
        assert_eq!(d, [want; 2], "2D h_max {h_max}: cells per axis");
        report(&format!("2D periodic h_max {h_max} L"), d, m);
        let (d, m) = check_case::<3>(80, 600, [0.0; 3], [1.0; 3], [true; 3], h_max, 1);
        assert_eq!(d, [want; 3], "3D h_max {h_max}: cells per axis");
        report(&format!("3D periodic h_max {h_max} L"), d, m);
        seen.insert(want);
    }
    // Half-support cells: 4 or 5 cells per axis, a stencil reaching 2 cells
    // each way, so offsets +2 and -2 can name the same cell.
    for (h_max, want) in [(0.49, 4), (0.45, 4), (0.4, 5)] {
        let (d, m) = check_case::<1>(89, 300, [0.0], [1.0], [true], h_max, 2);
        assert_eq!(d, [want], "1D reach 2, h_max {h_max}: cells per axis");
        report(&format!("1D periodic reach 2 h_max {h_max} L"), d, m);
        let (d, m) = check_case::<2>(90, 500, [0.0; 2], [1.0; 2], [true; 2], h_max, 2);
        assert_eq!(d, [want; 2], "2D reach 2, h_max {h_max}: cells per axis");
        report(&format!("2D periodic reach 2 h_max {h_max} L"), d, m);
        let (d, m) = check_case::<3>(91, 500, [0.0; 3], [1.0; 3], [true; 3], h_max, 2);
        assert_eq!(d, [want; 3], "3D reach 2, h_max {h_max}: cells per axis");
        report(&format!("3D periodic reach 2 h_max {h_max} L"), d, m);
    }
    assert!(seen.contains(&2) && seen.contains(&3));
}

/// Clustered particles with a large spread of h in a periodic box: most
/// cells empty, some crowded; pairs across the periodic edge.
#[test]
fn clustered_across_periodic_edge() {
    let mut rng = SplitMix64(99);
    let n = 800;
    let domain = Domain::<f64, 2>::periodic([0.0; 2], [1.0; 2]).unwrap();
    let mut p = Particles::<f64, 2>::zeros(n);
    for i in 0..n {
        // Two clumps straddling the corner (0, 0) and the edge x = 1.
        let (cx, cy) = if i % 2 == 0 { (0.0, 0.0) } else { (0.98, 0.5) };
        for (k, c) in [cx, cy].into_iter().enumerate() {
            let x: f64 = c + common::uniform(&mut rng, -0.06, 0.06);
            p.pos[k][i] = domain.wrap(k, x);
        }
    }
    p.h = common::random_values(&mut rng, n, 0.01, 0.1);
    let grid = linked_grid(&domain, &mut p, 0.1, 1);
    let id: Vec<f64> = p.id.iter().map(|&i| i as f64).collect();
    let inter = CountIds { id: &id };
    let geo = Geometry::of(&p);
    let (expected, _) = brute_force(&p.pos, &p.h, &id, &domain);
    let mut sym = vec![Vec::new(); 3];
    engine::symmetric_scalar(&grid, geo, &inter, &mut sym);
    let all: Vec<u32> = (0..n as u32).collect();
    let mut gat = vec![Vec::new(); 3];
    engine::gather_scalar(&grid, geo, &inter, &all, &mut gat);
    for i in 0..n {
        for k in 0..3 {
            assert_eq!(sym[k][i], expected[i][k], "symmetric, index {i}, slot {k}");
            assert_eq!(gat[k][i], expected[i][k], "gather, index {i}, slot {k}");
        }
    }
    let mean = expected.iter().map(|e| e[0]).sum::<f64>() / n as f64;
    report("2D clustered at the periodic corner", grid.dims, mean);
}

/// h spread over 10x (and 30x in 1D) with cells sized from the smallest h:
/// every pair within max(h_a, h_b) found exactly once, in 1D, 2D and 3D,
/// periodic, open and mixed boxes.
#[test]
fn wide_spread_of_h() {
    let (d, m) = check_spread::<1>(101, 500, [0.0], [1.0], [true], 0.1, 30.0, 1);
    report("1D periodic, h spread 30x", d, m);
    let (d, m) = check_spread::<1>(102, 500, [0.0], [1.0], [false], 0.1, 10.0, 1);
    report("1D open, h spread 10x", d, m);
    let (d, m) = check_spread::<2>(103, 1500, [0.0; 2], [1.0; 2], [true; 2], 0.15, 10.0, 1);
    report("2D periodic, h spread 10x", d, m);
    let (d, m) = check_spread::<2>(104, 1500, [0.0; 2], [1.0; 2], [true, false], 0.15, 10.0, 1);
    report("2D periodic x, open y, h spread 10x", d, m);
    let (d, m) = check_spread::<3>(105, 2500, [0.0; 3], [1.0; 3], [true; 3], 0.3, 10.0, 1);
    report("3D periodic, h spread 10x", d, m);
    let (d, m) = check_spread::<3>(106, 2500, [0.0; 3], [1.0; 3], [false; 3], 0.3, 10.0, 1);
    report("3D open, h spread 10x", d, m);
}

/// One particle far from the others in an open box (1e25 away: the cell
/// count along that axis would overflow at the typical cell size): the
/// grid grows its cells instead of wrapping the count, nothing panics, and
/// every pair is still found exactly once.
#[test]
fn far_outlier_in_open_box() {
    let mut rng = SplitMix64(123);
    let n = 400;
    let domain = Domain::<f64, 2>::open();
    let mut p = Particles::<f64, 2>::zeros(n);
    p.pos = common::random_points(&mut rng, n, [0.0; 2], [1.0; 2]);
    p.pos[0][n - 1] = 1e25;
    p.h = common::random_values(&mut rng, n, 0.05, 0.1);
    let grid = linked_grid(&domain, &mut p, 0.1, 1);
    assert!(grid.dims.iter().all(|&d| d >= 1), "{:?}", grid.dims);
    let id: Vec<f64> = p.id.iter().map(|&i| i as f64).collect();
    let inter = CountIds { id: &id };
    let geo = Geometry::of(&p);
    let (expected, _) = brute_force(&p.pos, &p.h, &id, &domain);
    let mut sym = vec![Vec::new(); 3];
    engine::symmetric_scalar(&grid, geo, &inter, &mut sym);
    let mut lanes = vec![Vec::new(); 3];
    Engine::<f64>::new().symmetric::<<f64 as Real>::Lanes, 2, _>(&grid, geo, &inter, &mut lanes);
    for i in 0..n {
        for k in 0..3 {
            assert_eq!(sym[k][i], expected[i][k], "symmetric, index {i}, slot {k}");
            assert_eq!(lanes[k][i], expected[i][k], "lanes, index {i}, slot {k}");
        }
    }
}
