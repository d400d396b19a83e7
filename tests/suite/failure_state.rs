//! What a failed step leaves behind: one consistent state, and NaN or
//! infinity caught in the step that produced it.

use simd_sph::density::Density;
use simd_sph::engine::{self, Geometry};
use simd_sph::grid::CellGrid;
use simd_sph::{ic, Config, Error, Particles, Simulation};

fn sedov(n: usize) -> Simulation<f64, 2> {
    let setup = ic::sedov::<f64, 2>(n, 1.0, 1.0, 5.0 / 3.0).unwrap();
    let mut cfg = Config::new(2, setup.gamma);
    cfg.threads = 2;
    Simulation::new(setup.particles, setup.domain, cfg).unwrap()
}

/// A step whose h iteration fails (no Newton pass allowed) keeps every
/// particle's h and rho together: rho is the density sum at the h kept
/// (to the h tolerance), and P follows from that rho and u.
#[test]
fn failed_h_iteration_leaves_consistent_h_and_rho() {
    let mut sim = sedov(48);
    for _ in 0..20 {
        sim.step().unwrap();
    }
    sim.config.max_h_iterations = 0;
    let mut failed = None;
    for _ in 0..50 {
        match sim.step() {
            Ok(_) => {}
            Err(e) => {
                failed = Some(e);
                break;
            }
        }
    }
    match failed {
        Some(Error::NotConverged { .. }) => {}
        other => panic!("expected NotConverged within 50 steps, got {other:?}"),
    }
    // The density sum at the kept h, on a grid of its own.
    let mut p = sim.particles.clone();
    let hmax = p.h.iter().cloned().fold(0.0, f64::max);
    let mut grid = CellGrid::<f64, 2>::new(1);
    grid.plan(&sim.domain, &p.pos, hmax * 1.1).unwrap();
    grid.sort_and_fill(&mut p, &mut Vec::new());
    grid.link(&p.h, 1.0);
    let mut out = vec![Vec::new(); 3];
    engine::symmetric_scalar(&grid, Geometry::of(&p), &Density::of(&p), &mut out);
    let mut worst = (0.0f64, 0u64);
    for i in 0..p.len() {
        let rel = (out[0][i] - p.rho[i]).abs() / out[0][i];
        if rel > worst.0 {
            worst = (rel, p.id[i]);
        }
    }
    println!(
        "largest |rho - sum(h)| / sum(h) = {:.3e} (id {})",
        worst.0, worst.1
    );
    assert!(
        worst.0 < 2e-5,
        "particle id {}: rho differs from the density sum at its h by {:.3e} (relative)",
        worst.1,
        worst.0
    );
    let q = &sim.particles;
    for i in 0..q.len() {
        let want = (5.0 / 3.0 - 1.0) * q.rho[i] * q.u[i];
        assert!(
            (q.pressure[i] - want).abs() <= 1e-12 * want.abs(),
            "particle id {}: P = {} but (gamma - 1) rho u = {want}",
            q.id[i],
            q.pressure[i]
        );
    }
}

/// A NaN velocity put into one particle between steps stops the next step
/// with an error naming that step, the particle and the field.
#[test]
fn nan_mid_run_is_named_in_the_step_it_appears() {
    let mut sim = sedov(32);
    for _ in 0..5 {
        sim.step().unwrap();
    }
    let i = sim.particles.id.iter().position(|&id| id == 7).unwrap();
    sim.particles.vel[1][i] = f64::NAN;
    match sim.step() {
        Err(Error::NonFinite {
            step,
            time,
            id,
            field,
            value,
            ..
        }) => {
            assert_eq!((step, id), (6, 7), "step and particle");
            assert!(["y", "vy"].contains(&field), "field {field}");
            assert!(value.is_nan() && time > 0.0);
        }
        other => panic!("expected NonFinite for particle id 7 in step 6, got {other:?}"),
    }
    // Infinity in u likewise.
    let mut sim = sedov(32);
    sim.step().unwrap();
    let i = sim.particles.id.iter().position(|&id| id == 100).unwrap();
    sim.particles.u[i] = f64::INFINITY;
    match sim.step() {
        Err(Error::NonFinite { id, .. }) => assert_eq!(id, 100),
        Err(e) => {
            // Other particles may go bad through the pair with it first;
            // the error must still be a named one.
            println!("infinite u reported as: {e}");
            assert!(
                matches!(e, Error::NonFinite { .. } | Error::InvalidValue { .. }),
                "{e:?}"
            );
        }
        Ok(_) => panic!("an infinite u went unnoticed"),
    }
}

/// The diagnostics of a state holding a NaN velocity or an infinite u are
/// NaN in the sums that term enters (not a sum with it dropped, nor the
/// garbage its bits would make), and as before in the others: for a
/// particle anywhere in the order, the four-particle loops and the tail.
#[test]
fn diagnostics_are_nan_where_a_term_is_not_finite() {
    let mut sim = sedov(32);
    sim.step().unwrap();
    let clean = sim.diagnostics();
    // v_y and u of particle i, current and predicted (mid-block the
    // diagnostics read the predicted ones).
    type Four = (f64, f64, f64, f64);
    let get =
        |p: &Particles<f64, 2>, i: usize| (p.vel[1][i], p.vel_pred[1][i], p.u[i], p.u_pred[i]);
    let put = |p: &mut Particles<f64, 2>, i: usize, s: Four| {
        (p.vel[1][i], p.vel_pred[1][i], p.u[i], p.u_pred[i]) = s;
    };
    let n = sim.particles.len();
    for i in [0, 5, n / 2 + 3, n - 1] {
        let s = get(&sim.particles, i);
        put(&mut sim.particles, i, (f64::NAN, f64::NAN, s.2, s.3));
        let d = sim.diagnostics();
        assert!(
            d.momentum[1].is_nan() && d.kinetic.is_nan(),
            "particle {i}: {d:?}"
        );
        assert_eq!(
            (d.mass, d.thermal),
            (clean.mass, clean.thermal),
            "particle {i}"
        );
        put(
            &mut sim.particles,
            i,
            (s.0, s.1, f64::INFINITY, f64::INFINITY),
        );
        let d = sim.diagnostics();
        assert!(d.thermal.is_nan(), "particle {i}: {d:?}");
        assert_eq!(d.kinetic, clean.kinetic, "particle {i}");
        put(&mut sim.particles, i, s);
        assert_eq!(sim.diagnostics(), clean, "particle {i} put back");
    }
}

/// Every h stays inside the reach its cell's links were built for, also
/// after the h iteration's last (first-order) step, through the growth of
/// a blast bubble: otherwise pairs between the reach and h would be missed.
#[test]
fn every_h_within_its_cells_reach() {
    let mut sim = sedov(48);
    for _ in 0..150 {
        sim.step().unwrap();
        assert_h_within_reach(&sim, "");
    }
}

/// Every particle's h is below its cell's reach (the links serve h up to it).
fn assert_h_within_reach(sim: &Simulation<f64, 2>, note: &str) {
    let g = sim.grid();
    let p = &sim.particles;
    for i in 0..p.len() {
        let reach = g.cell_reach[g.cell_of[i] as usize];
        assert!(
            p.h[i] < reach,
            "step {}: particle id {} h = {}{note} not below its cell's reach {reach}",
            sim.steps,
            p.id[i],
            p.h[i]
        );
    }
}

/// The h iteration's last (first-order) step checks the reach too: with a
/// loose tolerance (0.09, so steps up to 90% count as "small") and every h
/// starting 20% short, the first Newton step carries h 25% up, past the
/// reach (1.05 times its cell's largest h) in one small step. Without the
/// check h would end there, and the pairs between the reach and h would be
/// missed; with it the step relinks first.
#[test]
fn last_small_h_step_stays_within_reach() {
    let s = ic::uniform::<f64, 2>(16, 1.0, 1.0, 0.1, 3).unwrap();
    let mut p = s.particles;
    let n = p.len() as f64;
    let h = 0.8 * (18.0 / (n * std::f64::consts::PI)).sqrt();
    p.h.iter_mut().for_each(|x| *x = h);
    let mut config = Config::new(2, s.gamma);
    config.h_tolerance = 0.09;
    let mut sim = Simulation::new(p, s.domain, config).unwrap();
    for step in 0..3 {
        if step > 0 {
            sim.step().unwrap();
        }
        assert_h_within_reach(&sim, &format!(" (started at {h})"));
    }
}
