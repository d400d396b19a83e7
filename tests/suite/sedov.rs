//! The 2D Sedov-Taylor blast (gamma 5/3, E = 1, rho = 1, 128^2 particles in
//! the periodic box [-0.5, 0.5)^2): the shock radius against the
//! similarity solution R = 1.1538 (E t^2 / rho)^(1/4), and total energy
//! conservation.
//!
//! End time t = 0.05: R = 0.258, about 33 particle spacings, so the shock is
//! resolved by many bins, and it stays well inside the box (0.24 from the
//! edge, where the cold background is still at rest).

use crate::common;

use simd_sph::exact::sedov::Sedov;
use simd_sph::{ic, Config, Simulation};

const GAMMA: f64 = 5.0 / 3.0;
const N: usize = 128;
const T_END: f64 = 0.05;

#[test]
fn sedov_2d_shock_radius_and_energy() {
    let wall = std::time::Instant::now();
    let s = ic::sedov::<f64, 2>(N, 1.0, 1.0, GAMMA).unwrap();
    let cfg = Config::new(2, GAMMA);
    let cfl = cfg.cfl;
    let mut sim = Simulation::new(s.particles, s.domain, cfg).unwrap();
    let d0 = sim.diagnostics();
    let mut worst_drift: f64 = 0.0;
    let mut worst_momentum: f64 = 0.0;
    sim.run_until(T_END, |_, d| {
        worst_drift = worst_drift.max((d.total - d0.total).abs() / d0.total);
        for k in 0..2 {
            worst_momentum = worst_momentum.max(d.momentum[k].abs() / d.momentum_scale.max(1e-300));
        }
        true
    })
    .unwrap();
    let d = sim.diagnostics();
    let drift = (d.total - d0.total) / d0.total;

    let p = &sim.particles;
    let dx = 1.0 / N as f64;
    let profile = common::radial_profile(&p.pos, &p.rho, dx, 0.5);
    let (r_peak, rho_peak) = common::peak(&profile, dx);
    let r_exact = 1.1538 * (1.0 * T_END * T_END / 1.0f64).powf(0.25);
    let err = (r_peak - r_exact) / r_exact;
    // The same radius from the exact solution module (its own xi0).
    let sedov = Sedov::new(2, GAMMA, 1.0, 1.0).unwrap();
    let r_module = sedov.shock_radius(T_END).unwrap();
    let err_module = (r_peak - r_module) / r_module;
    // The blast must not have reached the box: the outer gas is at rest.
    let v_far = (0..p.len())
        .filter(|&i| p.pos[0][i].abs().max(p.pos[1][i].abs()) > 0.45)
        .map(|i| p.vel[0][i].hypot(p.vel[1][i]))
        .fold(0.0, f64::max);

    let name = format!("2D Sedov {N}^2, gamma 5/3, t = {T_END}, cfl {cfl}");
    common::figure(
        "sedov",
        &name,
        format!("{} steps, wall {:.1?}", sim.steps, wall.elapsed()),
    );
    common::figure(
        "sedov",
        "shock radius",
        format!(
            "density peak at r = {r_peak:.4} (rho {rho_peak:.3}), similarity R = {r_exact:.4}, \
             error {:+.2}% (bound 3%); exact::sedov R = {r_module:.4} (xi0 = {:.4}), error \
             {:+.2}%",
            100.0 * err,
            sedov.xi0(),
            100.0 * err_module
        ),
    );
    common::figure(
        "sedov",
        "energy drift",
        format!(
            "(E(t) - E(0))/E(0) = {drift:+.3e}, max over the run {worst_drift:.3e} (bound 1e-3); \
             kinetic {:.4}, thermal {:.4}",
            d.kinetic, d.thermal
        ),
    );
    common::figure(
        "sedov",
        "momentum and far field",
        format!("max |sum m v|/sum m|v| = {worst_momentum:.1e}; max |v| beyond 0.45 = {v_far:.1e}"),
    );
    assert!(
        err.abs() <= 0.03,
        "shock radius {r_peak} vs {r_exact}: error {err:+e} beyond 3%"
    );
    assert!(
        err_module.abs() <= 0.03,
        "shock radius {r_peak} vs exact::sedov {r_module}: error {err_module:+e} beyond 3%"
    );
    assert_rel!(
        sedov.xi0(),
        1.1538,
        1e-3,
        "xi0 of exact::sedov against the literature value"
    );
    assert!(worst_drift <= 1e-3, "energy drift {worst_drift:e} > 1e-3");
    assert!(worst_momentum <= 1e-12, "momentum {worst_momentum:e}");
    assert!(
        v_far < 1e-3,
        "the blast reached the box edge: |v| = {v_far} beyond 0.45"
    );
    assert!(rho_peak > 2.0, "no shock: peak density {rho_peak}");
}
