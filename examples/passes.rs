//! Times the density and force passes: scalar reference, lane engine on one
//! lane, lane engine on `Real::Lanes`, each with 1 and 2 threads.
//! `cargo run --release --features dev-examples --example passes [log2 N] [reps]` (2D f32, uniform periodic box).
use simd_sph::density::Density;
use simd_sph::engine::{self, Engine, Geometry};
use simd_sph::force::Force;
use simd_sph::*;
use std::time::Instant;

fn time(reps: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}

fn main() {
    let log2: u32 = std::env::args().nth(1).map_or(16, |s| s.parse().unwrap());
    let reps: usize = std::env::args().nth(2).map_or(5, |s| s.parse().unwrap());
    // "all", or "lanes" with a thread count: only the lane passes (for perf stat).
    let only: Option<usize> = std::env::args().nth(3).map(|s| s.parse().unwrap());
    let side = 1usize << (log2 / 2);
    let s = ic::uniform::<f32, 2>(side, 1.0, 1.0, 0.3, 7).unwrap();
    let cfg = Config::new(2, s.gamma);
    let sim = Simulation::new(s.particles, s.domain, cfg).unwrap();
    // REACH=k regrids with cells of support / k (the simulation uses 1).
    let reach: usize = std::env::var("REACH").map_or(1, |s| s.parse().unwrap());
    let mut parts = sim.particles.clone();
    let mut grid = sim.grid().clone();
    if reach != 1 {
        let hmax = parts.h.iter().cloned().fold(0.0f32, f32::max);
        grid = simd_sph::grid::CellGrid::new(reach);
        grid.plan(&sim.domain, &parts.pos, hmax * 1.1).unwrap();
        grid.sort_and_fill(&mut parts, &mut Vec::new());
        grid.link(&parts.h, 1.0);
    }
    grid.build_full_links();
    let p = &parts;
    let n = p.len();
    println!(
        "N = {n}, mean neighbours {:.1}, lanes {}",
        sim.stats.mean_neighbours,
        <<f32 as Real>::Lanes as Num>::LANES
    );
    let geo = Geometry {
        pos: &p.pos,
        h: &p.h,
    };
    let dens = Density {
        h: &p.h,
        mass: &p.mass,
        h_inv: None,
        kernel: std::marker::PhantomData::<simd_sph::kernel::CubicSpline>,
    };
    let force = Force {
        vel: &p.vel_pred,
        mass: &p.mass,
        h: &p.h,
        rho: &p.rho,
        pressure: &p.pressure,
        sound_speed: &p.sound_speed,
        alpha: 1.0,
        beta: 2.0,
        derived: None,
        scheme: simd_sph::force::Scheme::SEED,
        kernel: std::marker::PhantomData::<simd_sph::kernel::CubicSpline>,
    };
    let list: Vec<u32> = (0..n as u32).collect();
    let mut out3 = vec![Vec::new(); 3];
    let mut out5 = vec![Vec::new(); 5];
    let mut eng = Engine::<f32>::new();
    let pools: Vec<_> = [1, 2]
        .iter()
        .map(|&t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap()
        })
        .collect();
    if let Some(threads) = only {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let t = time(reps, || {
                eng.symmetric::<<f32 as Real>::Lanes, 2, _>(&grid, geo, &dens, &mut out3);
                eng.symmetric::<<f32 as Real>::Lanes, 2, _>(&grid, geo, &force, &mut out5);
            });
            println!("density + force lanes {threads} threads {:8.2} ms", t * 1e3);
        });
        return;
    }
    let t = time(reps, || {
        engine::symmetric_scalar(&grid, geo, &dens, &mut out3)
    });
    println!(
        "density symmetric  reference   1 thread  {:8.2} ms",
        t * 1e3
    );
    let t = time(reps, || {
        engine::symmetric_scalar(&grid, geo, &force, &mut out5)
    });
    println!(
        "force   symmetric  reference   1 thread  {:8.2} ms",
        t * 1e3
    );
    let t = time(reps, || {
        engine::gather_scalar(&grid, geo, &dens, &list, &mut out3)
    });
    println!(
        "density gather     reference   1 thread  {:8.2} ms",
        t * 1e3
    );
    for (i, pool) in pools.iter().enumerate() {
        let th = i + 1;
        pool.install(|| {
            let t = time(reps, || {
                eng.symmetric::<f32, 2, _>(&grid, geo, &dens, &mut out3)
            });
            println!(
                "density symmetric  engine x1   {th} thread  {:8.2} ms",
                t * 1e3
            );
            let t = time(reps, || {
                eng.symmetric::<<f32 as Real>::Lanes, 2, _>(&grid, geo, &dens, &mut out3)
            });
            println!(
                "density symmetric  lanes       {th} thread  {:8.2} ms",
                t * 1e3
            );
            let t = time(reps, || {
                eng.symmetric::<f32, 2, _>(&grid, geo, &force, &mut out5)
            });
            println!(
                "force   symmetric  engine x1   {th} thread  {:8.2} ms",
                t * 1e3
            );
            let t = time(reps, || {
                eng.symmetric::<<f32 as Real>::Lanes, 2, _>(&grid, geo, &force, &mut out5)
            });
            println!(
                "force   symmetric  lanes       {th} thread  {:8.2} ms",
                t * 1e3
            );
            let t = time(reps, || {
                eng.gather::<<f32 as Real>::Lanes, 2, _>(&grid, geo, &dens, &list, &mut out3)
            });
            println!(
                "density gather     lanes       {th} thread  {:8.2} ms",
                t * 1e3
            );
        });
    }
}
