//! Sod's shock tube (gamma 1.4, left (rho, v, P) = (1, 0, 1), right
//! (0.125, 0, 0.1), interface at x = 0) at t = 0.2 against the exact
//! Riemann solution, in 1D and in a narrow periodic 2D strip.
//!
//! The tube is the periodic box [-1, 1) of `ic::shock_tube`, so a second,
//! mirrored interface sits at x = +-1. Its waves must not reach the
//! measured window -0.4 < x < 0.4: checked analytically from the exact
//! wave speeds, and numerically by the pressure and density of the
//! particles between the two wave systems, which must still hold the
//! undisturbed states.

use crate::common;

use simd_sph::exact::riemann::{RiemannSolution, State, Wave};
use simd_sph::{ic, Config, Simulation};

const GAMMA: f64 = 1.4;
const T_END: f64 = 0.2;
const LEFT: State = State::new(1.0, 0.0, 1.0);
const RIGHT: State = State::new(0.125, 0.0, 0.1);
const WINDOW: f64 = 0.4;

fn ic_state(s: State) -> ic::State {
    ic::State {
        rho: s.rho,
        v: s.v,
        p: s.p,
    }
}

/// Speeds of the outermost wave fronts (slowest, fastest) of a solution.
fn front_speeds(sol: &RiemannSolution) -> (f64, f64) {
    let edge = |w: Wave| match w {
        Wave::Shock { speed } => speed,
        Wave::Rarefaction { head, .. } => head,
    };
    (edge(sol.left_wave()), edge(sol.right_wave()))
}

/// Figures of one run.
struct Figures {
    l1_rho: f64,
    l1_v: f64,
    l1_p: f64,
    quiet_p: f64,
    quiet_rho: f64,
    quiet_count: usize,
    quiet_span: (f64, f64, f64, f64),
    edge_p: f64,
    particles: usize,
    steps: u64,
    wall: std::time::Duration,
}

/// The seed's scheme (the bounds of `sod_1d` and `sod_2d_strip` are its).
fn run<const D: usize>(n_left: usize) -> Figures {
    run_with::<D>(n_left, Config::seed(D, GAMMA))
}

fn run_with<const D: usize>(n_left: usize, config: Config) -> Figures {
    let wall = std::time::Instant::now();
    let s = ic::shock_tube::<f64, D>(n_left, ic_state(LEFT), ic_state(RIGHT), GAMMA).unwrap();
    let mut sim = Simulation::new(s.particles, s.domain, config).unwrap();
    sim.run_until(T_END, |_, _| true).unwrap();
    let tube = common::Tube::new(LEFT, RIGHT, GAMMA);
    let p = &sim.particles;
    let (mut n, mut l1_rho, mut l1_v, mut l1_p) = (0usize, 0.0, 0.0, 0.0);
    let (mut quiet_p, mut quiet_rho, mut quiet_count) = (0.0f64, 0.0f64, 0usize);
    let mut span = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    let mut edge_p: f64 = 0.0;
    for i in 0..p.len() {
        let x = p.pos[0][i];
        // The window's left edge lies far (over 25 h) from every front.
        if (x + WINDOW).abs() < 0.05 {
            edge_p = edge_p.max((p.pressure[i] - LEFT.p).abs() / LEFT.p);
        }
        if x.abs() < WINDOW {
            let e = tube.at(x, T_END);
            n += 1;
            l1_rho += (p.rho[i] - e.rho).abs();
            l1_v += (p.vel[0][i] - e.v).abs();
            l1_p += (p.pressure[i] - e.p).abs();
        }
        // Between the wave systems, three smoothing lengths from any front.
        if let Some(s) = tube.quiet(x, 3.0 * p.h[i], T_END) {
            quiet_count += 1;
            quiet_p = quiet_p.max((p.pressure[i] - s.p).abs() / s.p);
            quiet_rho = quiet_rho.max((p.rho[i] - s.rho).abs() / s.rho);
            if s == LEFT {
                span.0 = span.0.min(x);
                span.1 = span.1.max(x);
            } else {
                span.2 = span.2.min(x);
                span.3 = span.3.max(x);
            }
        }
    }
    let n = n as f64;
    Figures {
        l1_rho: l1_rho / n,
        l1_v: l1_v / n,
        l1_p: l1_p / n,
        quiet_p,
        quiet_rho,
        quiet_count,
        quiet_span: span,
        edge_p,
        particles: p.len(),
        steps: sim.steps,
        wall: wall.elapsed(),
    }
}

fn report(name: &str, r: &Figures) {
    common::figure(
        "sod",
        name,
        format!(
            "{} particles, {} steps, wall {:.2?}: mean |rho - rho_exact| = {:.4}, \
             |v - v_exact| = {:.4}, |P - P_exact| = {:.4} over |x| < {WINDOW}",
            r.particles, r.steps, r.wall, r.l1_rho, r.l1_v, r.l1_p
        ),
    );
    common::figure(
        "sod",
        &format!("{name}, undisturbed zones"),
        format!(
            "{} particles in x in [{:.3}, {:.3}] (left state) and [{:.3}, {:.3}] (right \
             state): max |P/P_exact - 1| = {:.2e}, max |rho/rho_exact - 1| = {:.2e}; \
             within 0.05 of x = -{WINDOW}: max |P/P_exact - 1| = {:.2e}",
            r.quiet_count,
            r.quiet_span.0,
            r.quiet_span.1,
            r.quiet_span.2,
            r.quiet_span.3,
            r.quiet_p,
            r.quiet_rho,
            r.edge_p
        ),
    );
}

/// The second interface cannot reach the window by t = 0.2, and the
/// waves of the first stay inside |x| < 1/2 (so `Tube::at` is exact).
#[test]
fn tube_ends_stay_clear_of_the_window() {
    let tube = common::Tube::new(LEFT, RIGHT, GAMMA);
    let (slow, fast) = front_speeds(&tube.centre);
    let (end_slow, end_fast) = front_speeds(&tube.ends);
    let (centre_lo, centre_hi) = (slow * T_END, fast * T_END);
    // Fronts of the mirrored problem at x = 1 (moving left) and x = -1
    // (moving right).
    let (ends_hi, ends_lo) = (1.0 + end_slow * T_END, -1.0 + end_fast * T_END);
    common::figure(
        "sod",
        "wave fronts at t = 0.2",
        format!(
            "centre fans span [{centre_lo:.4}, {centre_hi:.4}]; the tube ends' fans reach \
             {ends_lo:.4} and {ends_hi:.4}; window |x| < {WINDOW}"
        ),
    );
    assert!(
        centre_lo > -0.5 && centre_hi < 0.5,
        "the centre waves leave |x| < 1/2"
    );
    assert!(
        ends_lo < -WINDOW - 0.3 && ends_hi > WINDOW + 0.2,
        "the tube ends reach the window"
    );
    // Sod's textbook values (Toro table 4.2): p* = 0.30313, u* = 0.92745.
    assert_close!(tube.centre.p_star(), 0.30313, 1e-5);
    assert_close!(tube.centre.v_star(), 0.92745, 1e-5);
    // And at the window edges the exact solution is the undisturbed state.
    assert_eq!(tube.at(-WINDOW, T_END), LEFT);
    assert_eq!(tube.at(WINDOW, T_END), RIGHT);
}

/// The undisturbed zones are checked to 2%: the sharp initial
/// discontinuity sends a small compression ahead of each rarefaction head
/// (1.4% in P in 1D, spread over some 20 h), a start-up error of SPH, not a
/// disturbance from the tube ends; those would be of order one. Far from
/// every front, at the window's left edge, the state holds to 0.5% (the
/// lattice density error of 1D with 5 neighbours is 0.27%).
fn check_undisturbed(dim: usize, r: &Figures, min_count: usize) {
    assert!(
        r.quiet_count > min_count,
        "{dim}D: only {} undisturbed particles",
        r.quiet_count
    );
    assert!(
        r.quiet_p <= 0.02,
        "{dim}D: undisturbed pressure off by {:e}",
        r.quiet_p
    );
    assert!(
        r.quiet_rho <= 0.02,
        "{dim}D: undisturbed density off by {:e}",
        r.quiet_rho
    );
    assert!(
        r.edge_p <= 0.005,
        "{dim}D: pressure at x = -0.4 off by {:e}",
        r.edge_p
    );
}

/// The velocity and pressure L1 errors against the exact Riemann solution
/// over |x| < WINDOW, each bounded (the bounds and their source are given
/// at each call).
fn check_l1(dim: usize, r: &Figures, v_bound: f64, p_bound: f64) {
    common::figure(
        "sod",
        &format!("{dim}D velocity and pressure bounds"),
        format!(
            "mean |v - v_exact| = {:.4} (bound {v_bound}), mean |P - P_exact| = {:.4} \
             (bound {p_bound})",
            r.l1_v, r.l1_p
        ),
    );
    assert!(
        r.l1_v <= v_bound,
        "{dim}D: mean |v - v_exact| = {} > {v_bound}",
        r.l1_v
    );
    assert!(
        r.l1_p <= p_bound,
        "{dim}D: mean |P - P_exact| = {} > {p_bound}",
        r.l1_p
    );
}

#[test]
fn sod_1d() {
    let r = run::<1>(800);
    report("1D Sod, n_left = 800", &r);
    assert!(
        r.l1_rho <= 0.01,
        "1D: mean |rho - rho_exact| = {} > 0.01",
        r.l1_rho
    );
    // Bounds on v and P: about 1.5 times the values measured at this
    // resolution (f64, default configuration, release build, 2026-12-15):
    // mean |v - v_exact| = 0.0138, |P - P_exact| = 0.0060 (printed above
    // by `report`).
    check_l1(1, &r, 0.02, 0.009);
    check_undisturbed(1, &r, 100);
}

/// The 2D strip (0.1 wide, periodic in y) at the resolution of the 1D run
/// divided by four. Bound 0.02, looser than 1D's 0.01: the 2D error does
/// not fall with resolution (0.0130, 0.0121, 0.0120 at n_left = 200, 300,
/// 400). In the rarefaction the lattice is stretched along x by up to
/// rho_L / rho* = 2.3, and an isotropic kernel holding 18 neighbours then
/// spans only about 1.6 particle spacings along x: a lattice error of the
/// method, independent of resolution, that shows as a 10% density excess
/// at the rarefaction's tail; it depends on the neighbour number instead
/// (at n_left = 200: 0.032 with 12 neighbours, 0.0071 with 28). 0.02 is
/// 1.5 times the measured value at the default 18.
#[test]
fn sod_2d_strip() {
    let bound = 0.02;
    let r = run::<2>(200);
    report("2D Sod strip, n_left = 200", &r);
    common::figure(
        "sod",
        "2D bound",
        format!(
            "{bound} (1.5 x the measured {:.4}; the 2D error plateaus near 0.012 with \
             resolution but falls with the neighbour number: stretched lattice in the \
             rarefaction)",
            r.l1_rho
        ),
    );
    assert!(
        r.l1_rho <= bound,
        "2D: mean |rho - rho_exact| = {} > {bound}",
        r.l1_rho
    );
    // Bounds on v and P: about 1.5 times the values measured at this
    // resolution (f64, default configuration, release build, 2026-12-15):
    // mean |v - v_exact| = 0.0267, |P - P_exact| = 0.0141; like the density
    // error, dominated by the stretched lattice of the rarefaction.
    check_l1(2, &r, 0.04, 0.021);
    check_undisturbed(2, &r, 1000);
}

/// The recommended scheme (`Config::new`: signal-velocity viscosity with
/// alpha 0.7, grad-h, conduction 0.1) against the seed's on the 1D tube:
/// its density error is lower (measured with the CLI at n_left = 900:
/// 0.00373 against 0.00500; ACCURACY.md), and its velocity and pressure
/// errors are no worse.
#[test]
fn recommended_scheme_beats_the_seed_on_sod() {
    let seed = run_with::<1>(800, Config::seed(1, GAMMA));
    let rec = run_with::<1>(800, Config::new(1, GAMMA));
    report("1D Sod, n_left = 800, recommended scheme", &rec);
    common::figure(
        "sod",
        "1D n_left = 800: L1(rho), L1(v), L1(P) recommended / seed",
        format!(
            "{:.3} / {:.3} / {:.3}",
            rec.l1_rho / seed.l1_rho,
            rec.l1_v / seed.l1_v,
            rec.l1_p / seed.l1_p
        ),
    );
    assert!(
        rec.l1_rho < 0.9 * seed.l1_rho,
        "recommended L1(rho) {} vs seed {}",
        rec.l1_rho,
        seed.l1_rho
    );
    assert!(rec.l1_v <= seed.l1_v && rec.l1_p <= seed.l1_p);
}
