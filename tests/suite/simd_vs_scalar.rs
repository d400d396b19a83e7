//! The lane engine against the scalar reference (`symmetric_scalar`,
//! `gather_scalar`), particle by particle: density sums, h after the
//! iteration, acceleration, du/dt and v_sig, on random and lattice inputs,
//! periodic and open, in 1, 2 and 3 dimensions. Cells hold arbitrary counts,
//! so most blocks have a masked tail; small chunks put many cells in halos.

use crate::common::{assert_close, particles, tol, Layout};
use simd_sph::density::Density;
use simd_sph::engine::{self, Engine, Geometry};
use simd_sph::force::Force;
use simd_sph::{Config, Num, Real, Simulation};

fn sim<T: Real, const D: usize>(
    layout: Layout,
    side: usize,
    periodic: bool,
    simd: bool,
    h_tolerance: f64,
) -> simd_sph::Result<Simulation<T, D>> {
    let (p, domain) = particles::<T, D>(layout, side, periodic, 11 + side as u64);
    let mut cfg = Config::new(D, 5.0 / 3.0);
    cfg.simd = simd;
    cfg.threads = 2;
    cfg.h_tolerance = h_tolerance;
    Simulation::new(p, domain, cfg)
}

/// Engine passes on lanes `V` against the reference on the same particles.
fn passes_match<T: Real, V: Num<Scalar = T>, const D: usize>(sim: &Simulation<T, D>, what: &str) {
    let p = &sim.particles;
    let mut grid = sim.grid().clone();
    grid.build_full_links();
    let grid = &grid;
    let geo = Geometry::of(p);
    let mut eng = Engine::<T>::new();
    eng.schedule.chunk_particles = 48;
    let t = tol::<T>();

    let dens = Density::of(p);
    let (mut want, mut got) = (vec![Vec::new(); 3], vec![Vec::new(); 3]);
    engine::symmetric_scalar(grid, geo, &dens, &mut want);
    eng.lane_use = Default::default();
    eng.symmetric::<V, D, _>(grid, geo, &dens, &mut got);
    // The lanes within reach are exactly the pairs within reach, each once,
    // and the self pairs: a tile skipped by its boxes or a row skipped by
    // its mask never held one.
    let within = pairs_within_reach(sim);
    let n = p.len() as u64;
    assert_eq!(
        eng.lane_use.within,
        n + within.iter().sum::<u64>() / 2,
        "{what}: symmetric lanes within reach"
    );
    assert!(eng.lane_use.within <= eng.lane_use.evaluated, "{what}");
    assert_close(&format!("{what} symmetric rho"), &got[0], &want[0], t);
    assert_close(&format!("{what} symmetric drho/dh"), &got[1], &want[1], t);
    assert_close(
        &format!("{what} symmetric neighbours"),
        &got[2],
        &want[2],
        0.0,
    );

    let list: Vec<u32> = (0..p.len() as u32).filter(|i| i % 3 != 1).collect();
    engine::gather_scalar(grid, geo, &dens, &list, &mut want);
    eng.lane_use = Default::default();
    eng.gather::<V, D, _>(grid, geo, &dens, &list, &mut got);
    // A gather's: each listed particle's pairs and its self pair.
    let listed: u64 = list.iter().map(|&a| 1 + within[a as usize]).sum();
    assert_eq!(
        eng.lane_use.within, listed,
        "{what}: gather lanes within reach"
    );
    let pick = |v: &[T]| list.iter().map(|&i| v[i as usize]).collect::<Vec<T>>();
    for (k, name) in ["rho", "drho/dh", "neighbours"].iter().enumerate() {
        let tk = if k == 2 { 0.0 } else { t };
        assert_close(
            &format!("{what} gather {name}"),
            &pick(&got[k]),
            &pick(&want[k]),
            tk,
        );
    }

    // The same list out of order (each half reversed, then the halves
    // swapped): each entry's sum is its own, written at its own index.
    let half = list.len() / 2;
    let shuffled: Vec<u32> = list[half..]
        .iter()
        .rev()
        .chain(list[..half].iter().rev())
        .copied()
        .collect();
    let mut again = vec![Vec::new(); 3];
    eng.gather::<V, D, _>(grid, geo, &dens, &shuffled, &mut again);
    for k in 0..3 {
        let bits = |v: &[T]| {
            pick(v)
                .iter()
                .map(|x| x.to_f64().to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(
            bits(&again[k]),
            bits(&got[k]),
            "{what}: gather out of order, slot {k}"
        );
    }

    let force = Force::of(p, T::from_f64(1.0), T::from_f64(2.0));
    let (mut want, mut got) = (vec![Vec::new(); D + 3], vec![Vec::new(); D + 3]);
    engine::symmetric_scalar(grid, geo, &force, &mut want);
    eng.symmetric::<V, D, _>(grid, geo, &force, &mut got);
    for k in 0..D + 3 {
        let name = if k < D {
            format!("acc[{k}]")
        } else {
            ["du/dt", "drho/dt", "v_sig"][k - D].to_string()
        };
        assert_close(&format!("{what} force {name}"), &got[k], &want[k], t);
    }
}

/// Per particle, how many others lie within r < max(h_a, h_b) (the nearest
/// periodic image), by brute force in the engine's arithmetic: dx = x_a -
/// (x_b + shift) and r2 = sum dx^2 in T, so pairs on the edge of reach
/// fall on the same side.
fn pairs_within_reach<T: Real, const D: usize>(sim: &Simulation<T, D>) -> Vec<u64> {
    let p = &sim.particles;
    let n = p.len();
    let zero = T::from_f64(0.0);
    let mut count = vec![0u64; n];
    for a in 0..n {
        for b in a + 1..n {
            let mut r2 = zero;
            for k in 0..D {
                let (xa, xb) = (p.pos[k][a], p.pos[k][b]);
                let mut d = xa - xb;
                if sim.domain.periodic[k] {
                    let l = sim.domain.length(k);
                    for s in [-l, l] {
                        let e = xa - (xb + s);
                        if e.abs() < d.abs() {
                            d = e;
                        }
                    }
                }
                r2 += d * d;
            }
            let h = p.h[a].max(p.h[b]);
            if r2 < h * h {
                count[a] += 1;
                count[b] += 1;
            }
        }
    }
    count
}

/// Whole force computations (density, h iteration, EOS, forces) with the
/// lanes against the reference path.
fn simulations_match<T: Real, const D: usize>(layout: Layout, side: usize, periodic: bool) {
    let what = format!(
        "{}D {} {layout:?} side {side} periodic {periodic}",
        D,
        T::NAME
    );
    // Tight enough that where the h iteration stops does not matter at
    // `tol`; where the reference iteration cannot get there (it fails on
    // some random 3D sets), the default, and h-dependent fields then agree
    // only to about 2 D h_tolerance.
    let (want, h_tol) = match sim::<T, D>(layout, side, periodic, false, 1e-12) {
        Ok(s) => (s, 1e-12),
        Err(e) => {
            println!("note: {what}: reference h iteration at 1e-12 failed ({e:?}); using 1e-6");
            (
                sim::<T, D>(layout, side, periodic, false, 1e-6).unwrap(),
                1e-6,
            )
        }
    };
    passes_match::<T, T::Lanes, D>(&want, &format!("{what} lanes"));
    passes_match::<T, T, D>(&want, &format!("{what} one lane"));
    let got = sim::<T, D>(layout, side, periodic, true, h_tol).unwrap_or_else(|e| {
        panic!("{what}: the lane path failed where the reference did not: {e:?}")
    });
    let t = tol::<T>().max(20.0 * D as f64 * h_tol.max(100.0 * T::EPSILON.to_f64()));
    // Sorted by id: an open box is gridded by the largest h, which may
    // differ in the last bits and then orders the particles differently.
    let (g, w) = (&got.particles, &want.particles);
    let by_id = |p: &simd_sph::Particles<T, D>, f: &[T]| {
        let mut v = vec![T::default(); f.len()];
        for (i, &id) in p.id.iter().enumerate() {
            v[id as usize] = f[i];
        }
        v
    };
    let check = |name: &str, gf: &[T], wf: &[T]| {
        assert_close(
            &format!("{what} sim {name}"),
            &by_id(g, gf),
            &by_id(w, wf),
            t,
        );
    };
    check("h", &g.h, &w.h);
    check("rho", &g.rho, &w.rho);
    for k in 0..D {
        check(&format!("acc[{k}]"), &g.acc[k], &w.acc[k]);
    }
    check("du/dt", &g.du_dt, &w.du_dt);
    check("v_sig", &g.v_sig, &w.v_sig);
}

fn all_inputs<T: Real>() {
    for periodic in [true, false] {
        for layout in [Layout::Random, Layout::Lattice] {
            simulations_match::<T, 1>(layout, 150, periodic);
            simulations_match::<T, 2>(layout, 20, periodic);
            simulations_match::<T, 3>(layout, 11, periodic);
        }
    }
    // A periodic box only three cells wide: the stencil wraps onto itself.
    simulations_match::<T, 2>(Layout::Lattice, 8, true);
    simulations_match::<T, 1>(Layout::Random, 12, true);
}

#[test]
fn f32_lanes_match_reference() {
    all_inputs::<f32>();
}

#[test]
fn f64_lanes_match_reference() {
    all_inputs::<f64>();
}

/// A developed Sedov blast (2D 64^2 to t = 0.02): h spreads over several
/// times (hot bubble, compressed shell), the cells carry very different
/// reaches, and the lane engine still matches the reference to 1e-10 (f64)
/// and 1e-4 (f32) on every density, gather and force sum.
fn sedov_state_matches<T: Real>() {
    let setup = simd_sph::ic::sedov::<T, 2>(64, 1.0, 1.0, 5.0 / 3.0).unwrap();
    let mut cfg = Config::new(2, setup.gamma);
    cfg.threads = 2;
    let mut sim = Simulation::new(setup.particles, setup.domain, cfg).unwrap();
    sim.run_until(0.02, |_, _| true).unwrap();
    let h = &sim.particles.h;
    let (lo, hi) = h.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| {
        (lo.min(x.to_f64()), hi.max(x.to_f64()))
    });
    assert!(
        hi / lo > 4.0,
        "h spread only {:.2}x: not the test intended",
        hi / lo
    );
    let grid = sim.grid();
    let reaches: Vec<f64> = grid
        .occupied
        .iter()
        .map(|&c| grid.cell_reach[c as usize].to_f64())
        .collect();
    let (rlo, rhi) = reaches
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
    // Reaches sit on link levels (grid.rs): the smallest is just short of
    // one cell, so a spread of 2.5 means wide and narrow stencils.
    assert!(
        rhi > 2.0 * grid.cell_size[0].to_f64() && rhi / rlo > 2.5,
        "cell reaches {rlo}..{rhi} with cells {:?}: wide stencils not exercised",
        grid.cell_size
    );
    passes_match::<T, T::Lanes, 2>(&sim, &format!("Sedov {} h spread {:.1}x", T::NAME, hi / lo));
}

#[test]
fn sedov_with_wide_h_spread_matches_reference() {
    sedov_state_matches::<f64>();
    sedov_state_matches::<f32>();
}
