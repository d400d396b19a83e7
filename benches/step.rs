//! Full leapfrog steps of the benchmark box (drift, neighbour build,
//! density with the h iteration, EOS, forces, kick, drift, time step,
//! diagnostics): `Simulation::step`, lane engine or scalar reference, on 1
//! and 2 threads (the scalar reference runs its passes on one thread; the
//! per-particle loops use the pool). Throughput: particle-updates. And the
//! diagnostics pass alone (throughput: particles).

#[macro_use]
mod support;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use simd_sph::Real;
use std::hint::black_box;
use support::Setting;

fn bench_case<T: Real, const D: usize>(c: &mut Criterion, n: usize, s: Setting) {
    let mut sim = None;
    let mut g = support::pass_group(c, "step");
    support::per_particle(&mut g, n);
    g.bench_function(BenchmarkId::new(support::label(D, T::NAME, s), n), |b| {
        // Two steps first: h predicted from d rho/dt, as in a long run.
        let sim = sim.get_or_insert_with(|| support::box_sim::<T, D>(n, s, 2));
        b.iter(|| black_box(sim.step().expect("step")))
    });
    g.finish();
}

fn step(c: &mut Criterion) {
    for_each_case!(c, &support::ALL_SETTINGS, bench_case);
}

/// The diagnostics alone (the exact sums and the NaN canary, one pass over
/// every particle that a step with time bins makes in every sub-step), 2D
/// f32 on 1 thread: the README job's size and the cross's.
fn diagnostics(c: &mut Criterion) {
    let s = support::ALL_SETTINGS[0];
    let mut g = support::pass_group(c, "diagnostics");
    for n in [1 << 14, support::CROSS_N] {
        let sim = support::box_sim::<f32, 2>(n, s, 2);
        support::per_particle(&mut g, n);
        g.bench_function(BenchmarkId::new(support::label(2, "f32", s), n), |b| {
            b.iter(|| black_box(sim.diagnostics()))
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = support::criterion();
    targets = step, diagnostics
}
criterion_main!(benches);
