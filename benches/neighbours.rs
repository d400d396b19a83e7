//! The neighbour build of a step: largest h, grid plan, Morton keys, sort,
//! permutation of every field, cell ranges (`CellGrid::plan` +
//! `sort_and_fill`, as the simulation's regrid does), on 1 and 2 threads.
//! The input is a stepped benchmark box in Morton order with one adjacent
//! pair in 64 swapped, so the sort has work and every field is permuted.
//! The engine (SIMD or scalar) plays no part here.
//!
//! `relink`: a sub-step's relink when the h of a patch of particles cross
//! their cells' reach levels (as at a Sedov shock): the reaches' test,
//! the half links of the cells near the change (the others copied) and
//! the full links, on 1 and 2 threads, 2D f32 at 2^16 particles.

#[macro_use]
mod support;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use simd_sph::grid::CellGrid;
use simd_sph::Real;
use std::hint::black_box;
use support::Setting;

fn bench_case<T: Real, const D: usize>(c: &mut Criterion, n: usize, s: Setting) {
    let mut state = None;
    let mut g = support::pass_group(c, "neighbours");
    support::per_particle(&mut g, n);
    let id = format!("{D}d_{}_{}t", T::NAME, s.threads);
    g.bench_function(criterion::BenchmarkId::new(id, n), |b| {
        let (input, domain, pool, grid, scratch) = state.get_or_insert_with(|| {
            let sim = support::box_sim::<T, D>(n, s, 1);
            let input = support::nearly_sorted(&sim.particles);
            let grid = CellGrid::<T, D>::new(1);
            (
                input,
                sim.domain,
                support::pool(s.threads),
                grid,
                Vec::new(),
            )
        });
        b.iter_batched_ref(
            || input.clone(),
            |p| {
                pool.install(|| {
                    let hmax =
                        p.h.iter().fold(
                            T::splat(Default::default()),
                            |m, &h| {
                                if h > m {
                                    h
                                } else {
                                    m
                                }
                            },
                        );
                    let support = T::from_f64(hmax.to_f64() * 1.1);
                    grid.plan(domain, &p.pos, support).expect("plan");
                    grid.sort_and_fill(p, scratch);
                });
                black_box(grid.occupied.len())
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

fn relink_case(c: &mut Criterion, threads: usize) {
    let n = 1 << 16;
    let s = Setting {
        simd: true,
        threads,
    };
    let sim = support::box_sim::<f32, 2>(n, s, 1);
    let (mut p, domain) = (sim.particles.clone(), sim.domain);
    let pool = support::pool(threads);
    let mut grid = CellGrid::<f32, 2>::new(1);
    let support = 1.1 * p.h.iter().fold(0.0f32, |m, &h| m.max(h));
    pool.install(|| {
        grid.plan(&domain, &p.pos, support).expect("plan");
        grid.sort_and_fill(&mut p, &mut Vec::new());
        grid.link(&p.h, 1.05);
    });
    // A patch of 1/64 of the particles (consecutive in Morton order: one
    // region), their h grown by 30% and shrunk back in turn.
    let patch = n / 2..n / 2 + n / 64;
    let mut grown = false;
    let mut g = support::pass_group(c, "relink");
    support::per_particle(&mut g, n);
    g.bench_function(
        criterion::BenchmarkId::new(format!("2d_f32_{threads}t"), n),
        |b| {
            b.iter(|| {
                let f = if grown { 1.0 / 1.3 } else { 1.3 };
                grown = !grown;
                p.h[patch.clone()].iter_mut().for_each(|h| *h *= f);
                pool.install(|| {
                    let linked = grid.link_unless_same_reach(&p.h, 1.05);
                    grid.build_full_links();
                    black_box(linked)
                })
            })
        },
    );
    g.finish();
}

fn relink(c: &mut Criterion) {
    relink_case(c, 1);
    relink_case(c, 2);
}

fn neighbours(c: &mut Criterion) {
    let threads = [1, 2].map(|threads| Setting {
        simd: true,
        threads,
    });
    for_each_case!(c, &threads, bench_case);
}

criterion_group! {
    name = benches;
    config = support::criterion();
    targets = neighbours, relink
}
criterion_main!(benches);
