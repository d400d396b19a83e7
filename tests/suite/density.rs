//! Density and interpolation (SEED-NOTES.md, "Density", "Interpolation"):
//! the summation density of uniform lattices after the h iteration, the
//! neighbour target, exact interpolation of a linear field and of its
//! gradient, and the continuity-equation density against summation.

use crate::common;

use simd_sph::ic::{self, Lattice};
use simd_sph::interpolate::{self, GridSpec};
use simd_sph::kernel::unit_ball_volume;
use simd_sph::{Config, DensityMethod, Domain, Particles, Simulation};

const GAMMA: f64 = 5.0 / 3.0;

/// Particles at rest on `pts` with total mass `rho * volume`.
fn at_rest<const D: usize>(pts: [Vec<f64>; D], rho: f64, volume: f64) -> Particles<f64, D> {
    let n = pts[0].len();
    let m = rho * volume / n as f64;
    Particles::from_arrays(
        pts,
        std::array::from_fn(|_| vec![0.0; n]),
        vec![m; n],
        vec![1.0; n],
        Vec::new(),
    )
    .unwrap()
}

/// Density errors of a periodic lattice after `Simulation::new`: the
/// largest |rho/rho0 - 1| and the largest |N_eff/N - 1|, where
/// N_eff = V_d h^d rho / m is the neighbour number the h iteration aims at.
fn lattice_errors<const D: usize>(
    name: &str,
    p: Particles<f64, D>,
    domain: Domain<f64, D>,
    rho0: f64,
) -> (f64, f64) {
    let cfg = Config::new(D, GAMMA);
    let target = cfg.neighbours;
    let tol = cfg.h_tolerance;
    let sim = Simulation::new(p, domain, cfg).unwrap();
    let p = &sim.particles;
    let mut rho_err: f64 = 0.0;
    let mut n_err: f64 = 0.0;
    for i in 0..p.len() {
        rho_err = rho_err.max((p.rho[i] / rho0 - 1.0).abs());
        let n_eff = unit_ball_volume(D) * p.h[i].powi(D as i32) * p.rho[i] / p.mass[i];
        n_err = n_err.max((n_eff / target - 1.0).abs());
    }
    common::figure(
        "density",
        name,
        format!(
            "{} particles, max |rho/rho0 - 1| = {rho_err:.3e}, max |N_eff/N - 1| = {n_err:.3e} \
             (N = {target}, h tolerance {tol:e}), mean count inside h {:.2}, h iterations {}",
            p.len(),
            sim.stats.mean_neighbours,
            sim.stats.h_iterations
        ),
    );
    // The h iteration stops when the Newton step is below tol * h; N_eff
    // scales like h^d there, so it is within d * tol of the target.
    assert!(
        n_err <= D as f64 * tol * (1.0 + 1e-6) + 1e-12,
        "{name}: neighbour number off target by {n_err:e} > {D} * tolerance {tol:e}"
    );
    assert!(
        rho_err <= 0.01,
        "{name}: density off the lattice value by {rho_err:e} > 1%"
    );
    (rho_err, n_err)
}

#[test]
fn uniform_lattice_1d() {
    let rho0 = 2.5;
    let s = ic::uniform::<f64, 1>(200, rho0, 1.0, 0.0, 0).unwrap();
    lattice_errors("1D even lattice", s.particles, s.domain, rho0);
}

#[test]
fn uniform_lattices_2d() {
    let rho0 = 2.5;
    let s = ic::uniform::<f64, 2>(40, rho0, 1.0, 0.0, 0).unwrap();
    lattice_errors("2D square lattice", s.particles, s.domain, rho0);

    let pts = ic::lattice_points::<2>(Lattice::Hexagonal, 40, [0.0; 2], [1.0; 2], 0.0, 0).unwrap();
    let domain = Domain::periodic([0.0; 2], [1.0; 2]).unwrap();
    lattice_errors(
        "2D hexagonal lattice",
        at_rest(pts, rho0, 1.0),
        domain,
        rho0,
    );
}

#[test]
fn uniform_lattices_3d() {
    let rho0 = 2.5;
    let s = ic::uniform::<f64, 3>(16, rho0, 1.0, 0.0, 0).unwrap();
    lattice_errors("3D cubic lattice", s.particles, s.domain, rho0);

    let pts = ic::lattice_points::<3>(Lattice::Hexagonal, 16, [0.0; 3], [1.0; 3], 0.0, 0).unwrap();
    let domain = Domain::periodic([0.0; 3], [1.0; 3]).unwrap();
    lattice_errors("3D FCC lattice", at_rest(pts, rho0, 1.0), domain, rho0);
}

/// A = 3 + 2x - y (+ 0.5 z in 3D) on a lattice in an open box: A_a and
/// grad A_a at the particles more than 2h from the edges, and A on a grid
/// of points in the interior. `grad_tol` is the allowed relative error of
/// the gradient: the seed's gradient is exact only up to the lattice second
/// moment M = -sum_b V_b x_ab x_ab / r dW/dr, which the test computes and
/// prints (2D, 18 neighbours: 0.990; 3D, 58 neighbours: 0.982).
fn linear_field<const D: usize>(n: usize, grad_tol: f64) {
    let slope: [f64; 3] = [2.0, -1.0, 0.5];
    let field = |x: [f64; D]| 3.0 + (0..D).map(|k| slope[k] * x[k]).sum::<f64>();
    let pts = ic::lattice_points::<D>(Lattice::Square, n, [0.0; D], [1.0; D], 0.0, 0).unwrap();
    let sim = Simulation::new(
        at_rest(pts, 1.0, 1.0),
        Domain::open(),
        Config::new(D, GAMMA),
    )
    .unwrap();
    let p = &sim.particles;
    let a: Vec<f64> = (0..p.len())
        .map(|i| field(std::array::from_fn(|k| p.pos[k][i])))
        .collect();
    let (value, grad) = sim.interpolate(&a).unwrap();
    let (lo, hi): ([f64; D], [f64; D]) = (
        std::array::from_fn(|k| p.pos[k].iter().cloned().fold(f64::INFINITY, f64::min)),
        std::array::from_fn(|k| p.pos[k].iter().cloned().fold(f64::NEG_INFINITY, f64::max)),
    );
    let (mut interior, mut worst_value, mut worst_grad) = (0, 0.0f64, 0.0f64);
    let (mut worst_formula, mut moment) = (0.0f64, [0.0f64; D]);
    for i in 0..p.len() {
        let h = p.h[i];
        if (0..D).any(|k| p.pos[k][i] - lo[k] <= 2.0 * h || hi[k] - p.pos[k][i] <= 2.0 * h) {
            continue;
        }
        interior += 1;
        // The seed's formulas by brute force over all particles: A_a, grad
        // A_a, and the second moment of the kernel gradient.
        let mut bf_value = 0.0;
        let mut bf_grad = [0.0; D];
        let mut m2 = [0.0; D];
        for b in 0..p.len() {
            let dx: [f64; D] = std::array::from_fn(|k| p.pos[k][i] - p.pos[k][b]);
            let r = dx.iter().map(|d| d * d).sum::<f64>().sqrt();
            let vol = p.mass[b] / p.rho[b];
            bf_value += vol * a[b] * simd_sph::kernel::w(D, r, h);
            if r > 0.0 {
                let dw = simd_sph::kernel::dw_dr(D, r, h);
                for k in 0..D {
                    bf_grad[k] += vol * a[b] * dw * dx[k] / r;
                    m2[k] -= vol * dw * dx[k] * dx[k] / r;
                }
            }
        }
        worst_formula = worst_formula.max((value[i] - bf_value).abs() / bf_value.abs());
        for k in 0..D {
            worst_formula = worst_formula.max((grad[k][i] - bf_grad[k]).abs() / slope[k].abs());
            moment[k] = m2[k];
        }
        let e = (value[i] - a[i]).abs() / a[i].abs();
        worst_value = worst_value.max(e);
        assert!(
            e <= 0.01,
            "{D}D: A at particle id {} = {} but exact {} (relative error {e:e})",
            p.id[i],
            value[i],
            a[i]
        );
        for k in 0..D {
            let e = (grad[k][i] - slope[k]).abs() / slope[k].abs();
            worst_grad = worst_grad.max(e);
            assert!(
                e <= grad_tol,
                "{D}D: grad A[{k}] at particle id {} = {} but exact {} (relative error {e:e} > \
                 {grad_tol:e}; lattice second moment {:.5})",
                p.id[i],
                grad[k][i],
                slope[k],
                m2[k]
            );
        }
    }
    assert!(interior >= 100, "{D}D: only {interior} interior particles");
    assert!(
        worst_formula <= 1e-12,
        "{D}D: interpolation differs from the brute-force seed formula by {worst_formula:e}"
    );
    common::figure(
        "density",
        &format!("{D}D linear field at {interior} interior particles"),
        format!(
            "max rel error of A {worst_value:.3e}, of grad A {worst_grad:.3e} (bound {grad_tol}; \
             lattice second moment {moment:.5?}); against brute force {worst_formula:.1e}"
        ),
    );

    // On a grid of points well inside (each particle scatters over its own h).
    let h_max = p.h.iter().cloned().fold(0.0, f64::max);
    let spec = GridSpec {
        lo: std::array::from_fn(|k| lo[k] + 2.0 * h_max),
        hi: std::array::from_fn(|k| hi[k] - 2.0 * h_max),
        dims: [if D == 3 { 6 } else { 13 }; D],
    };
    let on_grid = interpolate::to_grid(p, &sim.domain, &a, &spec).unwrap();
    let mut worst: f64 = 0.0;
    for (l, &v) in on_grid.iter().enumerate() {
        let mut r = l;
        let x: [f64; D] = std::array::from_fn(|k| {
            let i = r % spec.dims[k];
            r /= spec.dims[k];
            spec.centre(k, i)
        });
        let exact = field(x);
        let e = (v - exact).abs() / exact.abs();
        worst = worst.max(e);
        assert!(
            e <= 0.01,
            "{D}D: A on the grid at {x:?} = {v} but exact {exact} (relative error {e:e})"
        );
    }
    // The same points given one by one: the same sums (the kernel of the
    // run, here the cubic spline that to_grid uses), to round-off.
    let points: Vec<[f64; D]> = (0..on_grid.len())
        .map(|l| {
            let mut r = l;
            std::array::from_fn(|k| {
                let i = r % spec.dims[k];
                r /= spec.dims[k];
                spec.centre(k, i)
            })
        })
        .collect();
    let at = interpolate::at_points(p, &sim.domain, sim.config.kernel, &a, &points).unwrap();
    for (l, (&g, &v)) in on_grid.iter().zip(&at).enumerate() {
        assert!(
            (g - v).abs() <= 1e-12 * g.abs(),
            "{D}D: at point {:?} at_points gives {v}, to_grid {g}",
            points[l]
        );
    }
    common::figure(
        "density",
        &format!("{D}D linear field on {} grid points", on_grid.len()),
        format!("max rel error {worst:.3e}"),
    );
}

#[test]
fn linear_field_is_interpolated_exactly_2d() {
    linear_field::<2>(40, 0.01);
}

#[test]
fn linear_field_is_interpolated_exactly_3d() {
    // The seed gradient's lattice error at 58 neighbours is 1.8% (moment
    // 0.982), beyond the 1% that 2D meets: allow 2.5% here.
    linear_field::<3>(18, 0.025);
}

/// A smooth compressive flow (a standing sound wave plus a shear) in a
/// periodic box, run with the continuity density; at the end its density
/// is compared with the summation density at the same positions.
fn continuity_case<const D: usize>(n: usize, t_end: f64) {
    let s = ic::uniform::<f64, D>(n, 1.0, 1.0, 0.0, 0).unwrap();
    let mut p = s.particles;
    let c0 = (GAMMA * (GAMMA - 1.0) * 1.0f64).sqrt();
    let tau = 2.0 * std::f64::consts::PI;
    for i in 0..p.len() {
        let x = p.pos[0][i];
        let y = p.pos[D - 1][i];
        p.vel[0][i] = 0.05 * c0 * (tau * x).sin();
        if D > 1 {
            p.vel[1][i] = 0.05 * c0 * (tau * x).cos() + 0.03 * c0 * (tau * y).sin();
        }
    }
    let mut cfg = Config::seed(D, GAMMA);
    cfg.density = DensityMethod::Continuity;
    let mut sim = Simulation::new(p, s.domain, cfg).unwrap();
    let mut max_change: f64 = 0.0;
    sim.run_until(t_end, |sim, _| {
        for &r in &sim.particles.rho_state {
            max_change = max_change.max((r - 1.0).abs());
        }
        true
    })
    .unwrap();
    let cont = sim.particles.clone();
    // The summation density at the same positions (h iterated afresh).
    let summ = Simulation::new(cont.clone(), sim.domain, Config::new(D, GAMMA)).unwrap();
    let idx = common::index_of(&summ.particles.id);
    let mut worst: f64 = 0.0;
    for i in 0..cont.len() {
        let j = idx[cont.id[i] as usize];
        let rs = summ.particles.rho[j];
        let e = (cont.rho_state[i] - rs).abs() / rs;
        worst = worst.max(e);
        assert!(
            e <= 0.01,
            "{D}D: continuity density of id {} = {} but summation {rs} (relative {e:e})",
            cont.id[i],
            cont.rho_state[i]
        );
    }
    common::figure(
        "density",
        &format!("{D}D continuity vs summation density, t = {t_end}, {} steps", sim.steps),
        format!("max relative difference {worst:.3e} (density itself changed by up to {max_change:.3e})"),
    );
    assert!(
        max_change > 0.01,
        "{D}D: the flow hardly compressed the gas ({max_change:e})"
    );
}

#[test]
fn continuity_density_follows_summation_1d() {
    continuity_case::<1>(200, 0.3);
}

#[test]
fn continuity_density_follows_summation_2d() {
    continuity_case::<2>(40, 0.3);
}

/// A Newton step that rounds onto h ends the iteration: it must not read as
/// leaving the bracket that h itself closed, which doubled (or halved) a
/// converged h and sent the iteration on a detour of tens of passes or past
/// the support limit (seen on a 2D periodic lattice at tolerance 1e-12).
#[test]
fn newton_step_onto_h_converges() {
    use simd_sph::density::{newton_h, HStep};
    let (h, mass, neighbours) = (0.3, 1.0 / 64.0, 18.0);
    let target = mass * neighbours / (std::f64::consts::PI * h * h);
    for rho in [target * (1.0 - 1e-16), target, target * (1.0 + 1e-16)] {
        let (mut lo, mut hi) = (0.0, f64::INFINITY);
        let step = newton_h(
            2,
            h,
            rho,
            -target / h,
            mass,
            neighbours,
            1e-12,
            &mut lo,
            &mut hi,
        );
        assert_eq!(step, HStep::Converged, "rho = target * {}", rho / target);
    }
    // Far from the root it still steps, towards it.
    let (mut lo, mut hi) = (0.0, f64::INFINITY);
    match newton_h(
        2,
        h,
        0.5 * target,
        -target / h,
        mass,
        neighbours,
        1e-12,
        &mut lo,
        &mut hi,
    ) {
        HStep::Next(next) => assert!(next > h, "too few neighbours: h grows ({next})"),
        HStep::Converged => panic!("converged at half the target density"),
    }
}
