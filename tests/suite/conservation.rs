//! Conservation laws: momentum to round-off (the pair force is
//! antisymmetric, SEED-NOTES.md "Divergence, momentum, energy"), mass
//! exactly, total energy in a smooth run to the time-integration error, and
//! F_ab = -F_ba with the pair's energy exchange balanced, pair by pair.

use crate::common;

use simd_sph::domain::Domain;
use simd_sph::engine::{self, Geometry};
use simd_sph::force::Force;
use simd_sph::grid::CellGrid;
use simd_sph::ic::{self, SplitMix64};
use simd_sph::{Config, Particles, Simulation};

const GAMMA: f64 = 5.0 / 3.0;

/// A jittered periodic lattice with masses varying by +-20% and random
/// velocities of amplitude `v_amp` sound speeds per component; the total
/// momentum is removed.
fn random_box<const D: usize>(n: usize, v_amp: f64, seed: u64) -> Simulation<f64, D> {
    random_box_with(n, v_amp, seed, Config::new(D, GAMMA))
}

/// `random_box` with a given configuration.
fn random_box_with<const D: usize>(
    n: usize,
    v_amp: f64,
    seed: u64,
    cfg: Config,
) -> Simulation<f64, D> {
    let s = ic::uniform::<f64, D>(n, 1.0, 1.0, 0.2, seed).unwrap();
    let mut p = s.particles;
    let mut rng = SplitMix64(seed ^ 0x5eed);
    let c0 = (GAMMA * (GAMMA - 1.0) * 1.0f64).sqrt();
    for i in 0..p.len() {
        p.mass[i] *= common::uniform(&mut rng, 0.8, 1.2);
        for k in 0..D {
            p.vel[k][i] = common::uniform(&mut rng, -v_amp, v_amp) * c0;
        }
    }
    let total: f64 = p.mass.iter().sum();
    for k in 0..D {
        let mean = (0..p.len()).map(|i| p.mass[i] * p.vel[k][i]).sum::<f64>() / total;
        p.vel[k].iter_mut().for_each(|v| *v -= mean);
    }
    Simulation::new(p, s.domain, cfg).unwrap()
}

/// Total mass summed in id order (independent of the Morton order).
fn mass_by_id<const D: usize>(p: &Particles<f64, D>) -> (f64, Vec<f64>) {
    let idx = common::index_of(&p.id);
    let m: Vec<f64> = idx.iter().map(|&i| p.mass[i]).collect();
    (m.iter().sum(), m)
}

fn momentum_case<const D: usize>(n: usize, seed: u64) {
    let mut sim = random_box::<D>(n, 1.0, seed);
    let (m0, masses0) = mass_by_id(&sim.particles);
    let d0 = sim.diagnostics();
    let mut worst: f64 = 0.0;
    for step in 0..100 {
        let d = sim.step().unwrap();
        for k in 0..D {
            let ratio = d.momentum[k].abs() / d.momentum_scale;
            worst = worst.max(ratio);
            assert!(
                d.momentum[k].abs() <= 1e-12 * d.momentum_scale,
                "{D}D step {step}: momentum[{k}] = {:e} exceeds 1e-12 * sum m|v| = {:e}",
                d.momentum[k],
                1e-12 * d.momentum_scale
            );
        }
        // Mass: every particle keeps its mass bit for bit, so the total in
        // id order is exactly the initial one.
        let (m, masses) = mass_by_id(&sim.particles);
        assert_eq!(m, m0, "{D}D step {step}: total mass changed");
        assert_eq!(
            masses, masses0,
            "{D}D step {step}: a particle's mass changed"
        );
    }
    let d = sim.diagnostics();
    common::figure(
        "conservation",
        &format!(
            "{D}D momentum, {} particles, 100 steps to t = {:.3}",
            sim.particles.len(),
            d.time
        ),
        format!(
            "max |sum m v_k| / sum m |v| = {worst:.2e} (bound 1e-12); start {:.2e}; total \
             mass {} exactly constant; energy drift {:.2e}",
            d0.momentum.iter().map(|x| x.abs()).fold(0.0, f64::max) / d0.momentum_scale,
            d.mass,
            (d.total - d0.total) / d0.total
        ),
    );
}

#[test]
fn momentum_to_round_off_2d() {
    momentum_case::<2>(32, 1);
}

#[test]
fn momentum_to_round_off_3d() {
    momentum_case::<3>(14, 2);
}

/// Small random velocities (5% of the sound speed): no strong shocks, so
/// total energy changes only by the leapfrog's error.
///
/// The error is bounded relative to the initial kinetic energy, not the
/// total: the thermal energy is about 1000 times the kinetic one here, so a
/// bound of 1e-3 of the total would be the whole kinetic energy, and would
/// pass with the viscous heating (which turns some 95% of that kinetic
/// energy into heat in this run) off. Measured max |E(t) - E(0)| / K(0):
/// 2D 0.066, 3D 0.035 (this session's release build); the bounds `bound`
/// are about 1.5 times those. Checked to fail: with the viscous heating in
/// `force.rs` (`half_pi` in du/dt) 5% short (0.475 Pi_ab), max |dE| / K(0)
/// is 0.67 in 2D and 0.38 in 3D, while |dE| / E(0) is only 6.0e-4 and 5.3e-4,
/// which the old bound of 1e-3 of the total let through; halved, 6.1 and 3.5.
fn energy_case<const D: usize>(n: usize, steps: usize, bound: f64) {
    let mut sim = random_box::<D>(n, 0.05, 3);
    let d0 = sim.diagnostics();
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        let d = sim.step().unwrap();
        worst = worst.max((d.total - d0.total).abs() / d0.kinetic);
    }
    let d = sim.diagnostics();
    common::figure(
        "conservation",
        &format!(
            "{D}D energy, smooth run, {steps} steps to t = {:.3}",
            d.time
        ),
        format!(
            "|E(t) - E(0)|/K(0) final {:.2e}, max {worst:.2e} (bound {bound}); relative to \
             the total energy {:.2e}; kinetic energy {:.3e} -> {:.3e}, total {:.3e}",
            (d.total - d0.total) / d0.kinetic,
            (d.total - d0.total) / d0.total,
            d0.kinetic,
            d.kinetic,
            d0.total
        ),
    );
    assert!(
        worst <= bound,
        "{D}D: energy drift {worst:e} of the initial kinetic energy > {bound}"
    );
}

#[test]
fn energy_in_smooth_run_2d() {
    energy_case::<2>(32, 200, 0.1);
}

#[test]
fn energy_in_smooth_run_3d() {
    energy_case::<3>(12, 100, 0.055);
}

/// The energy error of the smooth run is the leapfrog's: it falls like
/// dt^2 when the Courant factor is halved (the pair terms conserve energy
/// exactly at every instant; see `pair_forces_are_antisymmetric`).
#[test]
fn energy_error_is_second_order_in_dt() {
    let mut drift = Vec::new();
    for cfl in [0.1, 0.05] {
        let mut cfg = Config::new(2, GAMMA);
        cfg.cfl = cfl;
        let mut sim = random_box_with::<2>(32, 0.05, 3, cfg);
        let d0 = sim.diagnostics();
        sim.run_until(0.3, |_, _| true).unwrap();
        let d = sim.diagnostics();
        drift.push(((d.total - d0.total) / d0.total).abs());
        common::figure(
            "conservation",
            &format!(
                "2D energy, smooth run to t = 0.3, cfl {cfl}, {} steps",
                sim.steps
            ),
            format!("|E(t) - E(0)|/E(0) = {:.3e}", drift.last().unwrap()),
        );
    }
    let ratio = drift[1] / drift[0];
    common::figure(
        "conservation",
        "energy error ratio cfl 0.05 / 0.1",
        format!("{ratio:.3} (dt^2: 0.25)"),
    );
    assert!(
        ratio <= 0.35,
        "energy error fell only by {ratio} when dt was halved"
    );
}

/// One handpicked pair: positions, predicted velocities, and per particle
/// (mass, h, rho, P).
struct Pair<const D: usize> {
    dx: [f64; D],
    dv: [f64; D],
    a: [f64; 4],
    b: [f64; 4],
}

/// Force on both members of a pair through the engine's symmetric pass and
/// through the one-sided gather pass; checks F_ab = -F_ba, the energy
/// balance, and symmetric = one-sided. Returns |F_a + F_b| / |F_a|.
fn pair_case<const D: usize>(name: &str, pair: &Pair<D>) -> f64 {
    let mut p = Particles::<f64, D>::zeros(2);
    for k in 0..D {
        p.pos[k] = vec![0.1 * k as f64 + pair.dx[k], 0.1 * k as f64];
        p.vel_pred[k] = vec![0.3 + pair.dv[k], 0.3];
    }
    for (i, s) in [pair.a, pair.b].into_iter().enumerate() {
        p.mass[i] = s[0];
        p.h[i] = s[1];
        p.rho[i] = s[2];
        p.pressure[i] = s[3];
        // Ideal gas: c = sqrt(gamma P / rho).
        p.sound_speed[i] = (GAMMA * s[3] / s[2]).sqrt();
    }
    let h_max = p.h[0].max(p.h[1]);
    let mut grid = CellGrid::<f64, D>::new(1);
    grid.plan(&Domain::open(), &p.pos, h_max).unwrap();
    grid.sort_and_fill(&mut p, &mut Vec::new());
    grid.link(&p.h, 1.0);
    grid.build_full_links();
    let force = Force::of(&p, 1.0, 2.0);
    let geo = Geometry::of(&p);
    let mut sym = vec![Vec::new(); D + 3];
    engine::symmetric_scalar(&grid, geo, &force, &mut sym);
    let mut one = vec![Vec::new(); D + 3];
    engine::gather_scalar(&grid, geo, &force, &[0, 1], &mut one);
    let (a, b) = if p.id[0] == 0 { (0, 1) } else { (1, 0) };
    let fa: [f64; D] = std::array::from_fn(|k| p.mass[a] * sym[k][a]);
    let fb: [f64; D] = std::array::from_fn(|k| p.mass[b] * sym[k][b]);
    let norm = fa.iter().map(|f| f * f).sum::<f64>().sqrt();
    assert!(norm > 0.0, "{name}: no force at all");
    let sum = (0..D).map(|k| (fa[k] + fb[k]).powi(2)).sum::<f64>().sqrt();
    assert!(
        sum <= 1e-14 * norm,
        "{name}: F_a = {fa:?}, F_b = {fb:?}, |F_a + F_b| = {sum:e} (|F_a| = {norm:e})"
    );
    // Along the line of centres (central force).
    let dx: [f64; D] = std::array::from_fn(|k| p.pos[k][a] - p.pos[k][b]);
    let r = dx.iter().map(|d| d * d).sum::<f64>().sqrt();
    let along = (0..D).map(|k| fa[k] * dx[k]).sum::<f64>() / r;
    assert!(
        (along.abs() - norm).abs() <= 1e-14 * norm,
        "{name}: force not along the line of centres"
    );
    // Energy: m_a v_a.a_a + m_b v_b.a_b + m_a du_a/dt + m_b du_b/dt = 0.
    let work: f64 = (0..D)
        .map(|k| fa[k] * p.vel_pred[k][a] + fb[k] * p.vel_pred[k][b])
        .sum();
    let heat = p.mass[a] * sym[D][a] + p.mass[b] * sym[D][b];
    let scale = work.abs().max(heat.abs()).max(1e-300);
    assert!(
        (work + heat).abs() <= 1e-13 * scale,
        "{name}: kinetic power {work:e} + heating {heat:e} = {:e} != 0",
        work + heat
    );
    // Symmetric pass = two one-sided passes (all slots, v_sig included).
    for (k, (s, o)) in sym.iter().zip(&one).enumerate() {
        for i in 0..2 {
            let tol = 1e-14 * s[i].abs().max(o[i].abs()) + 1e-300;
            assert!(
                (s[i] - o[i]).abs() <= tol,
                "{name}: slot {k} of particle {i}: symmetric {} vs one-sided {}",
                s[i],
                o[i]
            );
        }
    }
    let sep = sum / norm;
    common::figure(
        "conservation",
        &format!("pair {name}"),
        format!(
            "r = {r:.3}, h = ({}, {}), F_a = {fa:?}, |F_a + F_b|/|F_a| = {sep:.1e}, \
             energy balance {:.1e}",
            p.h[a],
            p.h[b],
            (work + heat).abs() / scale
        ),
    );
    sep
}

#[test]
fn pair_forces_are_antisymmetric() {
    // (mass, h, rho, P) of a and b.
    let pairs2: [(&str, Pair<2>); 4] = [
        (
            "2D r between h_b and h_a, approaching",
            Pair {
                dx: [0.5, 0.49],
                dv: [-0.8, -0.3],
                a: [1.0, 1.0, 1.1, 0.9],
                b: [0.7, 0.5, 0.8, 2.0],
            },
        ),
        (
            "2D r inside both, receding",
            Pair {
                dx: [0.1, -0.17],
                dv: [0.4, -0.9],
                a: [0.3, 0.3, 2.0, 1.0],
                b: [1.3, 0.9, 1.0, 0.1],
            },
        ),
        (
            "2D r between h_a and h_b, approaching",
            Pair {
                dx: [-0.4, 0.2],
                dv: [1.5, -0.2],
                a: [2.0, 0.41, 3.0, 5.0],
                b: [0.5, 1.7, 0.4, 0.2],
            },
        ),
        (
            "2D close pair, transverse velocity",
            Pair {
                dx: [0.03, 0.01],
                dv: [-0.01, 2.0],
                a: [1.0, 0.6, 1.0, 1.0],
                b: [1.0, 0.8, 1.2, 1.5],
            },
        ),
    ];
    for (name, p) in &pairs2 {
        pair_case::<2>(name, p);
    }
    let pairs3: [(&str, Pair<3>); 3] = [
        (
            "3D r between h_b and h_a, approaching",
            Pair {
                dx: [0.4, 0.3, -0.45],
                dv: [-1.0, -0.2, 0.6],
                a: [1.0, 1.0, 1.0, 1.0],
                b: [0.2, 0.6, 0.5, 3.0],
            },
        ),
        (
            "3D r inside both, receding",
            Pair {
                dx: [0.05, 0.1, 0.02],
                dv: [0.3, 0.3, 0.3],
                a: [0.9, 0.25, 1.0, 0.5],
                b: [1.1, 0.5, 1.3, 0.7],
            },
        ),
        (
            "3D r between h_a and h_b, approaching",
            Pair {
                dx: [-0.3, 0.3, 0.3],
                dv: [0.5, -0.5, -0.5],
                a: [3.0, 0.5, 2.0, 2.0],
                b: [1.0, 1.2, 0.7, 0.3],
            },
        ),
    ];
    for (name, p) in &pairs3 {
        pair_case::<3>(name, p);
    }
    let pairs1: [(&str, Pair<1>); 2] = [
        (
            "1D r between h_b and h_a, approaching",
            Pair {
                dx: [0.6],
                dv: [-1.0],
                a: [1.0, 1.0, 1.0, 1.0],
                b: [0.125, 0.4, 0.125, 0.1],
            },
        ),
        (
            "1D r inside both, receding",
            Pair {
                dx: [-0.2],
                dv: [-0.5],
                a: [0.5, 0.3, 0.6, 0.3],
                b: [1.0, 0.35, 1.0, 1.0],
            },
        ),
    ];
    for (name, p) in &pairs1 {
        pair_case::<1>(name, p);
    }
}

/// Pressure pushes a pair apart: with no viscosity (receding pair) the
/// acceleration of a points away from b.
#[test]
fn pressure_force_is_repulsive() {
    let pair = Pair::<2> {
        dx: [0.2, 0.1],
        dv: [0.1, 0.05],
        a: [1.0, 0.5, 1.0, 1.0],
        b: [1.0, 0.6, 1.0, 1.0],
    };
    let mut p = Particles::<f64, 2>::zeros(2);
    for k in 0..2 {
        p.pos[k] = vec![pair.dx[k], 0.0];
        p.vel_pred[k] = vec![pair.dv[k], 0.0];
    }
    for i in 0..2 {
        let s = [pair.a, pair.b][i];
        p.mass[i] = s[0];
        p.h[i] = s[1];
        p.rho[i] = s[2];
        p.pressure[i] = s[3];
        p.sound_speed[i] = 1.0;
    }
    let mut grid = CellGrid::<f64, 2>::new(1);
    grid.plan(&Domain::open(), &p.pos, 0.6).unwrap();
    grid.sort_and_fill(&mut p, &mut Vec::new());
    grid.link(&p.h, 1.0);
    grid.build_full_links();
    let force = Force::of(&p, 1.0, 2.0);
    let mut out = vec![Vec::new(); 5];
    engine::symmetric_scalar(&grid, Geometry::of(&p), &force, &mut out);
    let (a, b) = if p.id[0] == 0 { (0, 1) } else { (1, 0) };
    let push: f64 = (0..2)
        .map(|k| out[k][a] * (p.pos[k][a] - p.pos[k][b]))
        .sum();
    assert!(push > 0.0, "pressure force on a points towards b: {push:e}");
    // Receding pair: no viscous heating; du/dt = P/rho^2 m v.gradW < 0
    // (expansion cools).
    assert!(
        out[2][a] < 0.0,
        "receding pair heats: du/dt = {:e}",
        out[2][a]
    );
}
