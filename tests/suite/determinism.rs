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

/// The diagnostics try the units of the last ones first: their sums must
/// be the bits a fresh simulation (no units yet) gets, whether the units
/// still fit (one pass) or the values moved out of them (two passes).
#[test]
fn diagnostics_do_not_depend_on_the_last_ones() {
    let setup = simd_sph::ic::sedov::<f64, 2>(24, 1.0, 1.0, 5.0 / 3.0).unwrap();
    let mut sim = simd_sph::Simulation::new(
        setup.particles,
        setup.domain,
        simd_sph::Config::new(2, 5.0 / 3.0),
    )
    .unwrap();
    for _ in 0..3 {
        sim.step().unwrap();
    }
    let bits = |d: &simd_sph::Diagnostics<2>| {
        [
            d.mass,
            d.momentum[0],
            d.momentum[1],
            d.momentum_scale,
            d.kinetic,
            d.thermal,
        ]
        .map(f64::to_bits)
    };
    let fresh = |s: &simd_sph::Simulation<f64, 2>| {
        let f = crate::common::restored(s);
        bits(&f.diagnostics())
    };
    // And the sums are the sums (plain f64 sums, to round-off).
    let near = |s: &simd_sph::Simulation<f64, 2>, d: &simd_sph::Diagnostics<2>| {
        assert!(
            s.block.is_none(),
            "a global step: v and u are everybody's now"
        );
        let p = &s.particles;
        let (mut m, mut ke, mut th) = (0.0, 0.0, 0.0);
        for i in 0..p.len() {
            m += p.mass[i];
            ke += 0.5 * p.mass[i] * (p.vel[0][i].powi(2) + p.vel[1][i].powi(2));
            th += p.mass[i] * p.u[i];
        }
        for (what, got, want) in [
            ("mass", d.mass, m),
            ("kinetic", d.kinetic, ke),
            ("thermal", d.thermal, th),
        ] {
            assert!(
                (got - want).abs() <= 1e-12 * want.abs(),
                "{what}: {got} against {want}"
            );
        }
    };
    let first = sim.diagnostics();
    near(&sim, &first);
    assert_eq!(bits(&first), fresh(&sim), "first diagnostics");
    // The same values again: the units fit.
    assert_eq!(bits(&sim.diagnostics()), fresh(&sim), "units kept");
    // Velocities 40 times larger, u 40 times smaller: other units.
    for k in 0..2 {
        sim.particles.vel[k].iter_mut().for_each(|v| *v *= 40.0);
    }
    sim.particles.u.iter_mut().for_each(|u| *u /= 40.0);
    let moved = sim.diagnostics();
    near(&sim, &moved);
    assert_ne!(bits(&moved), bits(&first), "the change changed nothing");
    assert_eq!(bits(&moved), fresh(&sim), "units renewed");
    assert_eq!(bits(&sim.diagnostics()), fresh(&sim), "renewed units kept");
    // Velocities 1e300 times larger: in the units tried the momentum terms
    // overflow (their parts are not finite, though the terms are), and
    // |v| and the kinetic terms are infinite. The momenta are summed in
    // their own units all the same; the sums of m |v| and of the kinetic
    // energy are NaN.
    for k in 0..2 {
        sim.particles.vel[k].iter_mut().for_each(|v| *v *= 1e300);
    }
    let huge = sim.diagnostics();
    assert!(
        huge.momentum.iter().all(|p| p.is_finite())
            && huge.momentum_scale.is_nan()
            && huge.kinetic.is_nan(),
        "{huge:?}"
    );
    assert_eq!(bits(&huge), fresh(&sim), "units far off");
}
