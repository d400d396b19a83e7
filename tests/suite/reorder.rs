//! The Morton reordering: `sort_and_fill` permutes every field of the
//! particles consistently, the ids stay a permutation (and the original
//! order can be restored exactly), the particles end up in non-decreasing
//! Morton order of their cells, and every cell is the contiguous range
//! `cell_start..cell_end`.

use crate::common;

use simd_sph::domain::Domain;
use simd_sph::grid::CellGrid;
use simd_sph::ic::SplitMix64;
use simd_sph::morton;
use simd_sph::Particles;

/// Every floating-point field by name, written out by destructuring (no
/// `..`), so a field added to `Particles` must be added here too: the test
/// then checks that reordering carries it.
fn fields<const D: usize>(p: &mut Particles<f64, D>) -> Vec<(String, &mut Vec<f64>)> {
    let Particles {
        id: _,
        pos,
        vel,
        mass,
        u,
        h,
        rho,
        pressure,
        sound_speed,
        acc,
        du_dt,
        drho_dt,
        v_sig,
        vel_pred,
        u_pred,
        rho_state,
        alpha,
        div_v,
        omega,
        strength,
        // Integers: checked in `check_sorted` (tagged from the id).
        step_begin: _,
        step_end: _,
    } = p;
    let mut f: Vec<(String, &mut Vec<f64>)> = Vec::new();
    for (name, arr) in [
        ("pos", pos),
        ("vel", vel),
        ("acc", acc),
        ("vel_pred", vel_pred),
    ] {
        for (k, v) in arr.iter_mut().enumerate() {
            f.push((format!("{name}[{k}]"), v));
        }
    }
    for (name, v) in [
        ("mass", mass),
        ("u", u),
        ("h", h),
        ("rho", rho),
        ("pressure", pressure),
        ("sound_speed", sound_speed),
        ("du_dt", du_dt),
        ("drho_dt", drho_dt),
        ("v_sig", v_sig),
        ("u_pred", u_pred),
        ("rho_state", rho_state),
        ("alpha", alpha),
        ("div_v", div_v),
        ("omega", omega),
        ("strength", strength),
    ] {
        f.push((name.to_string(), v));
    }
    f
}

/// A distinct value for field number `k` (in the order of `fields`,
/// positions excluded) of the particle with id `id`.
fn tag(k: usize, id: u64) -> f64 {
    1000.0 * (k as f64 + 1.0) + id as f64 + 0.25
}

/// Random positions in the box, every other field filled with `tag`.
fn tagged<const D: usize>(seed: u64, n: usize, lo: [f64; D], hi: [f64; D]) -> Particles<f64, D> {
    let mut rng = SplitMix64(seed);
    let mut p = Particles::<f64, D>::zeros(n);
    p.pos = common::random_points(&mut rng, n, lo, hi);
    // Ids the caller chose: not 0..n, to see that they travel with the data.
    p.id = (0..n as u64).map(|i| 7 * i + 3).collect();
    let ids = p.id.clone();
    p.step_begin = ids.iter().map(|&id| 3 * id).collect();
    p.step_end = ids.iter().map(|&id| 5 * id + 1).collect();
    for (k, (_, field)) in fields(&mut p).into_iter().enumerate().skip(D) {
        for (i, x) in field.iter_mut().enumerate() {
            *x = tag(k, ids[i]);
        }
    }
    p
}

/// Checks every property of one sorted state against the unsorted original.
fn check_sorted<const D: usize>(
    label: &str,
    original: &Particles<f64, D>,
    p: &mut Particles<f64, D>,
    grid: &CellGrid<f64, D>,
) {
    let n = original.len();
    // Ids: a permutation of the original ones.
    let mut ids = p.id.clone();
    ids.sort_unstable();
    let mut want = original.id.clone();
    want.sort_unstable();
    assert_eq!(
        ids, want,
        "{label}: ids are not a permutation of the original ids"
    );
    // Position of every original id.
    let orig_index: std::collections::HashMap<u64, usize> = original
        .id
        .iter()
        .enumerate()
        .map(|(i, &id)| (id, i))
        .collect();
    let ids = p.id.clone();
    for (i, &id) in ids.iter().enumerate() {
        assert_eq!(
            (p.step_begin[i], p.step_end[i]),
            (3 * id, 5 * id + 1),
            "{label}: step_begin/step_end of particle {i} (id {id}) did not travel with it"
        );
    }
    let mut original = original.clone();
    let orig_fields = fields(&mut original);
    for (k, (name, field)) in fields(p).into_iter().enumerate() {
        for (i, &x) in field.iter().enumerate() {
            let want = if k < D {
                orig_fields[k].1[orig_index[&ids[i]]]
            } else {
                tag(k, ids[i])
            };
            assert_eq!(
                x, want,
                "{label}: field {name} of particle id {} (index {i}) = {x}, expected {want}",
                ids[i]
            );
        }
    }
    // Morton order of the cells, each particle in the cell holding it.
    assert_eq!(grid.cell_of.len(), n, "{label}: cell_of length");
    let mut last_key = 0u64;
    for i in 0..n {
        let x: [f64; D] = std::array::from_fn(|a| p.pos[a][i]);
        let c = grid.coords_of(x);
        assert_eq!(
            grid.linear(c),
            grid.cell_of[i] as usize,
            "{label}: particle index {i} at {x:?} is recorded in cell {} but lies in {c:?}",
            grid.cell_of[i]
        );
        assert_eq!(
            grid.coords(grid.linear(c)),
            c,
            "{label}: coords/linear round trip"
        );
        let key = morton::key(c);
        assert!(
            key >= last_key,
            "{label}: Morton key {key} of index {i} below {last_key} of index {}",
            i.saturating_sub(1)
        );
        last_key = key;
    }
    // Cells: contiguous ranges covering every particle once; occupied cells
    // listed in Morton order; empty cells have empty ranges.
    let cells: usize = grid.dims.iter().product();
    assert_eq!(grid.cell_start.len(), cells, "{label}: cell_start length");
    assert_eq!(grid.cell_end.len(), cells, "{label}: cell_end length");
    let mut covered = 0;
    let mut next = 0usize;
    let mut last_key = None;
    for &c in &grid.occupied {
        let c = c as usize;
        let r = grid.range(c);
        assert!(!r.is_empty(), "{label}: occupied cell {c} is empty");
        assert_eq!(
            r.start, next,
            "{label}: cell {c} starts at {} not {next}",
            r.start
        );
        for i in r.clone() {
            assert_eq!(
                grid.cell_of[i] as usize, c,
                "{label}: index {i} inside cell {c}'s range"
            );
        }
        let key = morton::key(grid.coords(c));
        assert!(
            last_key < Some(key),
            "{label}: occupied cells out of Morton order"
        );
        last_key = Some(key);
        next = r.end;
        covered += r.len();
    }
    assert_eq!(
        covered, n,
        "{label}: cells cover {covered} of {n} particles"
    );
    let occupied: std::collections::HashSet<u32> = grid.occupied.iter().copied().collect();
    for c in 0..cells {
        if !occupied.contains(&(c as u32)) {
            assert!(
                grid.range(c).is_empty(),
                "{label}: empty cell {c} has a range"
            );
        } else {
            assert_eq!(
                grid.cell_start[c] as usize..grid.cell_end[c] as usize,
                grid.range(c)
            );
        }
    }
}

/// Restores the original order with the inverse permutation.
fn restore<const D: usize>(
    original: &Particles<f64, D>,
    p: &Particles<f64, D>,
) -> Particles<f64, D> {
    let at: std::collections::HashMap<u64, u32> =
        p.id.iter()
            .enumerate()
            .map(|(i, &id)| (id, i as u32))
            .collect();
    let inverse: Vec<u32> = original.id.iter().map(|id| at[id]).collect();
    let mut q = p.clone();
    q.permute(&inverse, &mut Vec::new());
    q
}

fn case<const D: usize>(seed: u64, n: usize, lo: [f64; D], hi: [f64; D], periodic: [bool; D]) {
    let label = format!("{D}D n {n} periodic {periodic:?}");
    let domain = Domain::new(lo, hi, periodic).unwrap();
    let original = tagged(seed, n, lo, hi);
    for (reach, support) in [(1, 0.1), (2, 0.1), (1, 0.03)] {
        let label = format!("{label} reach {reach} support {support}");
        let mut p = original.clone();
        let mut grid = CellGrid::<f64, D>::new(reach);
        grid.plan(&domain, &p.pos, support).unwrap();
        grid.sort_and_fill(&mut p, &mut Vec::new());
        assert_ne!(
            p, original,
            "{label}: random particles were already sorted?"
        );
        check_sorted(&label, &original, &mut p, &grid);
        // Round trip: the inverse permutation gives back the original exactly.
        assert_eq!(restore(&original, &p), original, "{label}: round trip");
        // Sorting an already sorted set changes nothing.
        let sorted = p.clone();
        grid.sort_and_fill(&mut p, &mut Vec::new());
        assert_eq!(
            p, sorted,
            "{label}: re-sorting a sorted set moved particles"
        );
        check_sorted(&label, &original, &mut p, &grid);
        // Move the particles (by a pure function of the id, wrapped into
        // the box) and sort again from the sorted state.
        let mut moved_original = original.clone();
        for q in [&mut p, &mut moved_original] {
            for i in 0..n {
                let id = q.id[i];
                for a in 0..D {
                    let shift = 0.37 * ((id % 13) as f64 / 13.0 - 0.5) * (hi[a] - lo[a]);
                    let x = q.pos[a][i] + shift;
                    q.pos[a][i] = if periodic[a] { domain.wrap(a, x) } else { x };
                }
            }
        }
        grid.plan(&domain, &p.pos, support).unwrap();
        grid.sort_and_fill(&mut p, &mut Vec::new());
        check_sorted(&format!("{label}, moved"), &moved_original, &mut p, &grid);
        assert_eq!(
            restore(&moved_original, &p),
            moved_original,
            "{label}: moved round trip"
        );
        common::figure(
            "reorder",
            &label,
            format!(
                "{} cells, {} occupied: fields, ids, Morton order and ranges consistent",
                grid.dims.iter().product::<usize>(),
                grid.occupied.len()
            ),
        );
    }
}

#[test]
fn reorder_1d() {
    case::<1>(1, 500, [-1.0], [1.0], [true]);
    case::<1>(2, 500, [-1.0], [1.0], [false]);
}

#[test]
fn reorder_2d() {
    case::<2>(3, 2000, [0.0; 2], [1.0, 2.0], [true; 2]);
    case::<2>(4, 2000, [0.0; 2], [1.0; 2], [false; 2]);
    case::<2>(5, 2000, [0.0; 2], [1.0; 2], [false, true]);
}

#[test]
fn reorder_3d() {
    case::<3>(6, 4000, [0.0; 3], [1.0; 3], [true; 3]);
    case::<3>(7, 4000, [-0.5; 3], [0.5; 3], [false; 3]);
}

/// Particles sharing one cell keep their relative order (the sort is
/// stable on ties), so the result is a pure function of the input.
#[test]
fn ties_keep_their_order() {
    let n = 300;
    let domain = Domain::<f64, 2>::periodic([0.0; 2], [1.0; 2]).unwrap();
    let mut p = tagged::<2>(8, n, [0.0; 2], [1.0; 2]);
    let mut grid = CellGrid::<f64, 2>::new(1);
    grid.plan(&domain, &p.pos, 0.3).unwrap();
    let before = p.id.clone();
    grid.sort_and_fill(&mut p, &mut Vec::new());
    let rank: std::collections::HashMap<u64, usize> =
        before.iter().enumerate().map(|(i, &id)| (id, i)).collect();
    for &c in &grid.occupied {
        let r = grid.range(c as usize);
        for i in r.start + 1..r.end {
            assert!(
                rank[&p.id[i - 1]] < rank[&p.id[i]],
                "cell {c}: ids {} and {} swapped",
                p.id[i - 1],
                p.id[i]
            );
        }
    }
}

/// The library's own field list (which `permute` walks) has as many fields
/// as the struct: none is left out of reordering.
#[test]
fn library_field_list_is_complete() {
    for n in [1, 5] {
        let mut p = Particles::<f64, 3>::zeros(n);
        let ours = fields(&mut p).len();
        let theirs = p.real_fields_mut().len();
        assert_eq!(
            theirs, ours,
            "Particles::real_fields_mut lists {theirs} of {ours} fields"
        );
        let mut q = Particles::<f64, 1>::zeros(n);
        assert_eq!(q.real_fields_mut().len(), fields(&mut q).len());
    }
}

/// A few particles changing cell after a sort (the time bins' usual
/// sub-step): the grid sorts them again from its last order, which must be
/// the order a fresh grid finds by sorting everything, in 2D and 3D.
#[test]
fn few_movers_sort_into_the_order_of_a_fresh_sort() {
    fn check<const D: usize>(seed: u64, n: usize) {
        let domain = Domain::<f64, D>::periodic([0.0; D], [1.0; D]).unwrap();
        let mut p = tagged::<D>(seed, n, [0.0; D], [1.0; D]);
        let mut grid = CellGrid::<f64, D>::new(1);
        grid.plan(&domain, &p.pos, 0.05).unwrap();
        grid.sort_and_fill(&mut p, &mut Vec::new());
        for round in 0..4u64 {
            // Every 40th particle (shifted per round) jumps by a third of
            // the box; the rest stay in their cells. The last round moves
            // every 5th, more than the grid merges into its order (a sort
            // of all).
            let every = if round == 3 { 5 } else { 40 };
            for i in (round as usize..n).step_by(every) {
                for a in 0..D {
                    let x = p.pos[a][i] + 0.33 + 0.01 * a as f64;
                    p.pos[a][i] = domain.wrap(a, x);
                }
            }
            let mut fresh_p = p.clone();
            let mut fresh = CellGrid::<f64, D>::new(1);
            fresh.plan(&domain, &fresh_p.pos, 0.05).unwrap();
            fresh.sort_and_fill(&mut fresh_p, &mut Vec::new());
            assert!(grid.sort_and_fill(&mut p, &mut Vec::new()), "nothing moved");
            assert_eq!(p, fresh_p, "{D}D round {round}: merged order differs");
            assert_eq!(
                grid.cell_of, fresh.cell_of,
                "{D}D round {round}: cells differ"
            );
        }
    }
    check::<2>(11, 3000);
    check::<3>(12, 4000);
}
