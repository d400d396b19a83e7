//! The hydrodynamics options beyond the seed's scheme (issue "More accurate
//! than SWIFT"): signal-velocity viscosity, the Balsara factor, the
//! time-dependent alpha, the grad-h terms and artificial conduction. Each
//! keeps momentum to round-off and the pair energy exchange balanced, the
//! lanes agree with the scalar reference, and each does what it is for:
//! the switch keeps alpha low in a shear flow and raises it at a shock,
//! conduction removes the pressure blip of a contact discontinuity, and
//! the grad-h terms keep the entropy of a smooth flow whose h varies.

use crate::common;

use crate::common::{assert_close, particles, tol, Layout};
use simd_sph::ic::{self, State};
use simd_sph::kernel::KernelKind;
use simd_sph::{Config, Real, Simulation, ViscosityForm};

const GAMMA: f64 = 5.0 / 3.0;

/// The options one at a time and all together, by name.
fn schemes(dim: usize) -> Vec<(&'static str, Config)> {
    let base = Config::new(dim, GAMMA);
    let mut out = vec![("seed", base.clone())];
    let mut c = base.clone();
    c.viscosity = ViscosityForm::SignalVelocity;
    out.push(("signal velocity", c));
    let mut c = base.clone();
    c.balsara = true;
    out.push(("balsara", c));
    let mut c = base.clone();
    c.alpha_min = Some(0.1);
    out.push(("time-dependent alpha", c));
    let mut c = base.clone();
    c.grad_h = true;
    out.push(("grad-h", c));
    let mut c = base.clone();
    c.conduction = 1.0;
    out.push(("conduction", c));
    let mut c = base;
    c.viscosity = ViscosityForm::SignalVelocity;
    c.balsara = true;
    c.alpha_min = Some(0.05);
    c.grad_h = true;
    c.conduction = 1.0;
    out.push(("all", c.clone()));
    // Every option with each of the other kernels too (the tiles evaluate
    // the kernels on lanes, the reference on scalars), at the cubic
    // spline's neighbour number, in 1D and 2D: the 3D sets here (8^3 in a
    // unit box) are too small for the Wendland kernels' support.
    if dim <= 2 {
        for (name, kind) in [
            ("all, Wendland C2", KernelKind::WendlandC2),
            ("all, Wendland C4", KernelKind::WendlandC4),
        ] {
            let mut k = c.clone();
            k.kernel = kind;
            out.push((name, k));
        }
    }
    out
}

/// A random periodic set (strong random velocities, so every viscosity
/// and conduction term is active), stepped `steps` times.
fn random_sim<T: Real, const D: usize>(
    side: usize,
    cfg: &Config,
    simd: bool,
    steps: usize,
) -> Simulation<T, D> {
    let (p, domain) = particles::<T, D>(Layout::Lattice, side, true, 5);
    let mut cfg = cfg.clone();
    cfg.simd = simd;
    cfg.threads = 1;
    let mut sim = Simulation::new(p, domain, cfg).unwrap();
    for _ in 0..steps {
        sim.step().unwrap();
    }
    sim
}

/// Total momentum rate sum m a and power sum m (v_pred . a + du/dt), each
/// relative to the sum of the magnitudes of its terms: both vanish to
/// round-off when every pair force is antisymmetric and every pair's
/// energy exchange balanced (the du/dt terms here include the viscous
/// heating and the conduction, which moves energy between the two).
fn balance<const D: usize>(sim: &Simulation<f64, D>) -> (f64, f64) {
    let p = &sim.particles;
    let (mut mom, mut mom_scale) = ([0.0f64; D], 0.0f64);
    let (mut power, mut power_scale) = (0.0f64, 0.0f64);
    for i in 0..p.len() {
        for k in 0..D {
            mom[k] += p.mass[i] * p.acc[k][i];
            mom_scale += (p.mass[i] * p.acc[k][i]).abs();
            let w = p.mass[i] * p.vel_pred[k][i] * p.acc[k][i];
            power += w;
            power_scale += w.abs();
        }
        power += p.mass[i] * p.du_dt[i];
        power_scale += (p.mass[i] * p.du_dt[i]).abs();
    }
    let mom = mom.iter().map(|x| x * x).sum::<f64>().sqrt();
    (mom / mom_scale, power.abs() / power_scale)
}

fn conserving_case<const D: usize>(side: usize) {
    for (name, cfg) in schemes(D) {
        let sim = random_sim::<f64, D>(side, &cfg, true, 2);
        let (mom, power) = balance(&sim);
        common::figure(
            "schemes",
            &format!("{D}D {name}: |sum m a| and |sum m (v.a + du/dt)|, relative"),
            format!("{mom:.1e}, {power:.1e}"),
        );
        assert!(mom < 1e-13, "{D}D {name}: momentum rate {mom:e}");
        assert!(power < 1e-12, "{D}D {name}: power balance {power:e}");
    }
}

#[test]
fn every_scheme_conserves_momentum_and_energy_2d() {
    conserving_case::<2>(16);
}

#[test]
fn every_scheme_conserves_momentum_and_energy_3d() {
    conserving_case::<3>(8);
}

fn lanes_case<T: Real, const D: usize>(side: usize) {
    for (name, cfg) in schemes(D) {
        let want = random_sim::<T, D>(side, &cfg, false, 3);
        let got = random_sim::<T, D>(side, &cfg, true, 3);
        let (g, w) = (&got.particles, &want.particles);
        assert_eq!(g.id, w.id, "{D}D {name}: orders differ");
        // Three steps amplify the last bits a little.
        let t = 100.0 * tol::<T>();
        let what = |f: &str| format!("{D}D {} {name}: {f}", T::NAME);
        for k in 0..D {
            assert_close(&what("acc"), &g.acc[k], &w.acc[k], t);
            assert_close(&what("vel"), &g.vel[k], &w.vel[k], t);
        }
        assert_close(&what("du/dt"), &g.du_dt, &w.du_dt, t);
        assert_close(&what("rho"), &g.rho, &w.rho, t);
        assert_close(&what("alpha"), &g.alpha, &w.alpha, t);
    }
}

#[test]
fn lanes_match_the_reference_for_every_scheme() {
    lanes_case::<f64, 2>(16);
    lanes_case::<f32, 2>(16);
    lanes_case::<f64, 3>(8);
    lanes_case::<f32, 1>(64);
}

/// Mean and largest alpha of the particles selected by `pick`.
fn alpha_stats<const D: usize>(
    sim: &Simulation<f64, D>,
    pick: impl Fn(usize) -> bool,
) -> (f64, f64) {
    let p = &sim.particles;
    let (mut sum, mut max, mut n) = (0.0, 0.0f64, 0);
    for i in (0..p.len()).filter(|&i| pick(i)) {
        sum += p.alpha[i];
        max = max.max(p.alpha[i]);
        n += 1;
    }
    (sum / n as f64, max)
}

/// The time-dependent alpha with the Balsara factor: in the Gresho vortex
/// (a steady shear flow, no shock) alpha falls to near alpha_min; at the
/// shock of a Sod tube it rises well above alpha_min (Morris and
/// Monaghan's source grows alpha by about the velocity jump over the shock
/// speed while the shock crosses a particle: ~0.44 here), while the
/// undisturbed gas ahead of the shock stays at alpha_min.
#[test]
fn switch_is_low_in_shear_and_high_at_a_shock() {
    let mut cfg = Config::new(2, GAMMA);
    cfg.balsara = true;
    cfg.alpha_min = Some(0.05);
    let s = ic::gresho::<f64>(32).unwrap();
    let mut sim = Simulation::new(s.particles, s.domain, cfg).unwrap();
    sim.run_until(0.5, |_, _| true).unwrap();
    let (mean, max) = alpha_stats(&sim, |_| true);
    common::figure(
        "schemes",
        "Gresho 32, t = 0.5: alpha mean, max (alpha_min 0.05, alpha_max 1)",
        format!("{mean:.4}, {max:.4}"),
    );
    assert!(mean < 0.1, "Gresho: mean alpha {mean} (alpha_min 0.05)");

    let mut cfg = Config::new(1, 1.4);
    cfg.balsara = true;
    cfg.alpha_min = Some(0.05);
    let left = State {
        rho: 1.0,
        v: 0.0,
        p: 1.0,
    };
    let right = State {
        rho: 0.125,
        v: 0.0,
        p: 0.1,
    };
    let s = ic::shock_tube::<f64, 1>(200, left, right, 1.4).unwrap();
    let mut sim = Simulation::new(s.particles, s.domain, cfg).unwrap();
    sim.run_until(0.1, |_, _| true).unwrap();
    // Sod at t = 0.1: the shock is at x = 0.175 (shock speed 1.752).
    let p = &sim.particles;
    let (_, at_shock) = alpha_stats(&sim, |i| (p.pos[0][i] - 0.175).abs() < 0.03);
    let (ahead, _) = alpha_stats(&sim, |i| p.pos[0][i] > 0.3 && p.pos[0][i] < 0.7);
    common::figure(
        "schemes",
        "Sod 1D 200, t = 0.1: largest alpha at the shock, mean alpha ahead of it",
        format!("{at_shock:.3}, {ahead:.4}"),
    );
    assert!(at_shock > 0.3, "Sod: alpha at the shock only {at_shock}");
    assert!(ahead < 0.1, "Sod: alpha ahead of the shock {ahead}");
}

/// A contact discontinuity at rest in pressure equilibrium (rho 1 | 4,
/// P = 1, in 1D): the seed's scheme keeps a pressure blip at the contact
/// (the u jump is not smoothed while rho is); conduction smooths u there
/// and removes most of it.
#[test]
fn conduction_removes_the_pressure_blip_at_a_contact() {
    let blip = |conduction: f64| {
        let state = |rho| State {
            rho,
            v: 0.0,
            p: 1.0,
        };
        let s = ic::shock_tube::<f64, 1>(100, state(4.0), state(1.0), GAMMA).unwrap();
        let mut cfg = Config::new(1, GAMMA);
        cfg.conduction = conduction;
        let mut sim = Simulation::new(s.particles, s.domain, cfg).unwrap();
        sim.run_until(0.2, |_, _| true).unwrap();
        let p = &sim.particles;
        (0..p.len())
            .map(|i| (p.pressure[i] - 1.0).abs())
            .fold(0.0, f64::max)
    };
    let (without, with) = (blip(0.0), blip(1.0));
    common::figure(
        "schemes",
        "1D contact rho 4 | 1 at rest, t = 0.2: max |P - 1| without / with conduction",
        format!("{without:.4} / {with:.4}"),
    );
    assert!(
        with < 0.5 * without,
        "conduction left a blip of {with} (without: {without})"
    );
}

/// Entropy A = P / rho^gamma of a smooth flow with strongly varying h: a
/// periodic 2D gas at rest whose density varies by a factor of about 3
/// (a lattice displaced by a sine), of uniform entropy, no viscosity, so
/// the flow is adiabatic and every particle's A should stay what it was.
/// The grad-h terms make du/dt consistent with the rho the summation gives
/// for varying h (Springel and Hernquist 2002); the seed's equations,
/// which conserve the total energy as exactly, are not, so A drifts more.
/// Returns the largest |A/A0 - 1| over the particles after the run.
fn entropy_drift(grad_h: bool) -> f64 {
    let n = 32;
    let pts = ic::lattice_points::<2>(ic::Lattice::Square, n, [0.0; 2], [1.0; 2], 0.0, 0).unwrap();
    let tau = 2.0 * std::f64::consts::PI;
    let amp = 0.08;
    let x: Vec<f64> = pts[0]
        .iter()
        .map(|&x| (x + amp * (tau * x).sin()).rem_euclid(1.0))
        .collect();
    let npart = x.len();
    let m = 1.0 / npart as f64;
    // The density of the displaced lattice is rho0 / (1 + amp tau cos(tau x0)).
    let u: Vec<f64> = pts[0]
        .iter()
        .map(|&x0| (1.0 / (1.0 + amp * tau * (tau * x0).cos())).powf(GAMMA - 1.0))
        .collect();
    let p = simd_sph::Particles::from_arrays(
        [x, pts[1].clone()],
        [vec![0.0; npart], vec![0.0; npart]],
        vec![m; npart],
        u,
        Vec::new(),
    )
    .unwrap();
    let domain = simd_sph::Domain::periodic([0.0; 2], [1.0; 2]).unwrap();
    let mut cfg = Config::seed(2, GAMMA);
    cfg.alpha = 0.0;
    cfg.beta = 0.0;
    cfg.grad_h = grad_h;
    let mut sim = Simulation::new(p, domain, cfg).unwrap();
    let entropy = |sim: &Simulation<f64, 2>| {
        let p = &sim.particles;
        let mut a = vec![0.0; p.len()];
        for i in 0..p.len() {
            a[p.id[i] as usize] = p.pressure[i] / p.rho[i].powf(GAMMA);
        }
        a
    };
    let a0 = entropy(&sim);
    sim.run_until(0.1, |_, _| true).unwrap();
    let a1 = entropy(&sim);
    a0.iter()
        .zip(&a1)
        .map(|(x, y)| (y / x - 1.0).abs())
        .fold(0.0, f64::max)
}

#[test]
fn grad_h_keeps_the_entropy_of_a_smooth_flow_with_varying_h() {
    let (seed, grad_h) = (entropy_drift(false), entropy_drift(true));
    common::figure(
        "schemes",
        "2D adiabatic flow, rho varying 3x, t = 0.1: max |A/A0 - 1| seed / grad-h",
        format!("{seed:.3e} / {grad_h:.3e}"),
    );
    assert!(grad_h < 0.5 * seed, "grad-h {grad_h:e} vs seed {seed:e}");
}
