//! Results are bitwise independent of the number of threads: the engine's
//! passes with many small chunks, and a 20-step run compared field by field.

use crate::common::{particles, Layout};
use simd_sph::density::Density;
use simd_sph::engine::{Engine, Geometry};
use simd_sph::force::Force;
use simd_sph::{Config, Num, Real, Simulation};

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

fn bits<T: Real>(v: &[T]) -> Vec<u64> {
    v.iter().map(|x| x.to_f64().to_bits()).collect()
}

/// Density and force passes (and a gather) of the engine on lanes `V`, run
/// in pools of 1, 2 and 3 threads.
fn engine_is_deterministic<T: Real, V: Num<Scalar = T>, const D: usize>(side: usize) {
    let (p, domain) = particles::<T, D>(Layout::Random, side, true, 5);
    let sim = Simulation::new(p, domain, Config::new(D, 5.0 / 3.0)).unwrap();
    let p = &sim.particles;
    let mut grid = sim.grid().clone();
    grid.build_full_links();
    let grid = &grid;
    let geo = Geometry::of(p);
    let dens = Density::of(p);
    let force = Force::of(p, T::from_f64(1.0), T::from_f64(2.0));
    let list: Vec<u32> = (0..p.len() as u32).step_by(2).collect();
    let run = |threads: usize| {
        let mut eng = Engine::<T>::new();
        eng.schedule.chunk_particles = 32;
        let (mut d, mut g, mut f) = (
            vec![Vec::new(); 3],
            vec![Vec::new(); 3],
            vec![Vec::new(); D + 3],
        );
        pool(threads).install(|| {
            eng.symmetric::<V, D, _>(grid, geo, &dens, &mut d);
            eng.gather::<V, D, _>(grid, geo, &dens, &list, &mut g);
            eng.symmetric::<V, D, _>(grid, geo, &force, &mut f);
        });
        assert!(eng.schedule.chunk_range.len() > 4, "too few chunks to test");
        d.iter()
            .chain(&g)
            .chain(&f)
            .map(|v| bits(v))
            .collect::<Vec<_>>()
    };
    let one = run(1);
    for threads in [2, 3] {
        let other = run(threads);
        for (slot, (a, b)) in other.iter().zip(&one).enumerate() {
            if let Some(i) = (0..a.len()).find(|&i| a[i] != b[i]) {
                panic!(
                    "{D}D {} {} lanes, {threads} threads: output slot {slot} particle {i}: {:e} vs {:e}",
                    T::NAME,
                    V::LANES,
                    f64::from_bits(a[i]),
                    f64::from_bits(b[i])
                );
            }
        }
    }
}

#[test]
fn engine_passes_do_not_depend_on_threads() {
    engine_is_deterministic::<f32, <f32 as Real>::Lanes, 1>(400);
    engine_is_deterministic::<f32, <f32 as Real>::Lanes, 2>(24);
    engine_is_deterministic::<f64, <f64 as Real>::Lanes, 3>(10);
    engine_is_deterministic::<f64, f64, 2>(24);
}

fn run<T: Real, const D: usize>(side: usize, simd: bool, threads: usize) -> Simulation<T, D> {
    let (p, domain) = particles::<T, D>(Layout::Lattice, side, true, 3);
    let mut cfg = Config::new(D, 5.0 / 3.0);
    cfg.simd = simd;
    cfg.threads = threads;
    let mut sim = Simulation::new(p, domain, cfg).unwrap();
    for _ in 0..20 {
        sim.step().unwrap();
    }
    sim
}

/// 96^2 particles: 36 cells per axis, so 2x2 chunks of 32^2 cells and
/// halos between them (the engine test above covers many small chunks).
#[test]
fn twenty_steps_do_not_depend_on_threads() {
    let one = run::<f32, 2>(96, true, 1);
    for threads in [2, 3] {
        let other = run::<f32, 2>(96, true, threads);
        assert_eq!(other.time.to_bits(), one.time.to_bits(), "time differs");
        crate::common::assert_bitwise(
            &format!("2D f32 lanes, {threads} threads"),
            &other.particles,
            &one.particles,
        );
    }
    let one = run::<f64, 2>(32, false, 1);
    let other = run::<f64, 2>(32, false, 2);
    crate::common::assert_bitwise("2D f64 scalar, 2 threads", &other.particles, &one.particles);
}
