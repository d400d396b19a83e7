//! One symmetric density pass (rho, d rho/dh, neighbour count) and one
//! symmetric force pass (acceleration, du/dt, d rho/dt, v_sig) over a
//! stepped benchmark box: the lane engine (`Engine::symmetric` on
//! `Real::Lanes`) on 1 and 2 threads, and the scalar reference
//! (`engine::symmetric_scalar`, sequential: one thread only).
//! Throughput: particles per pass. The h iteration is not included (see
//! the `step` benchmark and `simd-sph bench`).
//!
//! At 2^16 in 2D f32 also: the lane engine on a single lane
//! (`2d_f32_lane1_1t`: the engine's cost without the SIMD width), and the
//! gather density pass of the h iteration over every particle
//! (`density_gather`, lane engine and scalar reference).

#[macro_use]
mod support;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use simd_sph::density::Density;
use simd_sph::engine::{self, Engine, Geometry, Interaction};
use simd_sph::force::Force;
use simd_sph::{Real, Simulation};
use std::cell::OnceCell;
use std::hint::black_box;
use support::Setting;

/// Which pass.
#[derive(Clone, Copy)]
enum Pass {
    Density,
    Force,
    Gather,
}

/// Which implementation.
#[derive(Clone, Copy)]
enum Kind {
    /// `Engine` on `Real::Lanes`.
    Lanes,
    /// `Engine` on one lane (`V = T`).
    OneLane,
    /// The scalar reference.
    Scalar,
}

/// What a benchmark keeps between criterion's calls of its closure: the
/// pool, and the engine with its schedule and buffers (planned once, as in
/// a step, so that no sample pays for the plan).
struct Workspace<T> {
    pool: rayon::ThreadPool,
    engine: Engine<T>,
    out: Vec<Vec<T>>,
    list: Vec<u32>,
}

impl<T: Real> Workspace<T> {
    fn new(threads: usize, n: usize) -> Self {
        Workspace {
            pool: support::pool(threads),
            engine: Engine::new(),
            out: Vec::new(),
            list: (0..n as u32).collect(),
        }
    }
}

/// Runs one pass of `inter` over the simulation's grid (symmetric, or
/// gather over every particle).
fn run<T: Real, const D: usize, I: Interaction<T, D>>(
    b: &mut criterion::Bencher<'_>,
    sim: &Simulation<T, D>,
    ws: &mut Workspace<T>,
    (kind, gather): (Kind, bool),
    inter: &I,
    slots: usize,
) {
    let p = &sim.particles;
    let mut grid = sim.grid().clone();
    grid.build_full_links();
    let grid = &grid;
    let geo = Geometry::of(p);
    let Workspace {
        pool,
        engine,
        out,
        list,
    } = ws;
    out.resize_with(slots, Vec::new);
    b.iter(|| {
        match (kind, gather) {
            (Kind::Lanes, false) => {
                pool.install(|| engine.symmetric::<T::Lanes, D, I>(grid, geo, inter, out))
            }
            (Kind::OneLane, false) => {
                pool.install(|| engine.symmetric::<T, D, I>(grid, geo, inter, out))
            }
            (Kind::Scalar, false) => engine::symmetric_scalar(grid, geo, inter, out),
            (Kind::Lanes, true) => {
                pool.install(|| engine.gather::<T::Lanes, D, I>(grid, geo, inter, list, out))
            }
            (Kind::OneLane, true) => {
                pool.install(|| engine.gather::<T, D, I>(grid, geo, inter, list, out))
            }
            (Kind::Scalar, true) => engine::gather_scalar(grid, geo, inter, list, out),
        }
        black_box(&*out);
    });
}

fn pass<T: Real, const D: usize>(
    b: &mut criterion::Bencher<'_>,
    sim: &Simulation<T, D>,
    ws: &mut Workspace<T>,
    kind: Kind,
    which: Pass,
) {
    let p = &sim.particles;
    let density = Density::of(p);
    match which {
        Pass::Density => run(b, sim, ws, (kind, false), &density, 3),
        Pass::Gather => run(b, sim, ws, (kind, true), &density, 3),
        Pass::Force => {
            let force = Force::of(
                p,
                T::from_f64(sim.config.alpha),
                T::from_f64(sim.config.beta),
            );
            run(b, sim, ws, (kind, false), &force, D + 3);
        }
    }
}

/// Benchmarks `passes` of `sim` (built on first use) as `id/n`.
fn bench_sim<T: Real, const D: usize>(
    c: &mut Criterion,
    sim: &OnceCell<Simulation<T, D>>,
    (n, s): (usize, Setting),
    (id, kind): (&str, Kind),
    passes: &[(&str, Pass)],
) {
    for &(name, which) in passes {
        let mut g = support::pass_group(c, name);
        support::per_particle(&mut g, n);
        let mut ws = None;
        g.bench_function(BenchmarkId::new(id, n), |b| {
            let sim = sim.get_or_init(|| support::box_sim::<T, D>(n, s, 1));
            let ws = ws.get_or_insert_with(|| Workspace::new(s.threads, n));
            pass(b, sim, ws, kind, which)
        });
        g.finish();
    }
}

fn bench_case<T: Real, const D: usize>(c: &mut Criterion, n: usize, s: Setting) {
    let sim = OnceCell::<Simulation<T, D>>::new();
    let id = support::label(D, T::NAME, s);
    let kind = if s.simd { Kind::Lanes } else { Kind::Scalar };
    let symmetric = [("density", Pass::Density), ("force", Pass::Force)];
    bench_sim(c, &sim, (n, s), (&id, kind), &symmetric);
    if D == 2 && T::NAME == "f32" && n == support::CROSS_N && s.threads == 1 {
        bench_sim(
            c,
            &sim,
            (n, s),
            (&id, kind),
            &[("density_gather", Pass::Gather)],
        );
        if s.simd {
            let id = "2d_f32_lane1_1t";
            bench_sim(c, &sim, (n, s), (id, Kind::OneLane), &symmetric);
        }
    }
}

fn passes(c: &mut Criterion) {
    // The scalar reference is sequential: a second thread changes nothing.
    let settings = &support::ALL_SETTINGS[..3];
    for_each_case!(c, settings, bench_case);
}

criterion_group! {
    name = benches;
    config = support::criterion();
    targets = passes
}
criterion_main!(benches);
