//! The smoothing kernels: the M4 cubic spline (SEED-NOTES.md, "Kernel")
//! and the Wendland C2 and C4 functions (Dehnen & Aly 2012). Normalisation
//! in 1, 2 and 3 dimensions, derivatives against finite differences,
//! continuity at q = 1/2 and compact support (W = 0 for q >= 1, h the
//! support radius), lanes against scalars, the run-time choice, and the
//! neighbour targets on a lattice.

use crate::common;

use simd_sph::kernel;
use std::f64::consts::PI;

/// Shell measure: the d-volume of the sphere of radius r per dr.
fn shell(dim: usize, r: f64) -> f64 {
    match dim {
        1 => 2.0,
        2 => 2.0 * PI * r,
        _ => 4.0 * PI * r * r,
    }
}

/// Composite Simpson rule of `f` over `[a, b]` with `n` (even) intervals.
fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let step = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for i in 1..n {
        let w = if i % 2 == 1 { 4.0 } else { 2.0 };
        s += w * f(a + i as f64 * step);
    }
    s * step / 3.0
}

#[test]
fn integral_of_w_is_one() {
    for dim in 1..=3 {
        for h in [0.37, 1.0, 2.9] {
            // Each piece of the spline is a polynomial: integrate the two
            // pieces separately so the quadrature never straddles the joint.
            let f = |r: f64| kernel::w(dim, r, h) * shell(dim, r);
            let integral = simpson(f, 0.0, 0.5 * h, 2000) + simpson(f, 0.5 * h, h, 2000);
            // Beyond the support nothing is left.
            let tail = simpson(f, h, 2.0 * h, 2000);
            common::figure(
                "kernel",
                &format!("integral of W, {dim}D, h = {h}"),
                integral,
            );
            assert_close!(integral, 1.0, 1e-6, "dim {dim}, h {h}");
            assert_eq!(tail, 0.0, "dim {dim}, h {h}: W nonzero beyond the support");
        }
    }
}

/// Relative step of the central differences, and the error they allow:
/// the truncation error is O(step^2) and the rounding error O(eps/step),
/// both far below 1e-6 of the derivative scale sigma/h^(d+1).
const FD_STEP: f64 = 1e-5;
const FD_TOL: f64 = 1e-6;

#[test]
fn dw_dr_matches_finite_difference() {
    for dim in 1..=3 {
        for h in [0.5f64, 1.0, 3.0] {
            let scale = kernel::sigma(dim) / h.powi(dim as i32 + 1);
            let mut worst: f64 = 0.0;
            for i in 1..200 {
                let r = h * i as f64 / 200.0;
                let e = FD_STEP * h;
                let fd = (kernel::w(dim, r + e, h) - kernel::w(dim, r - e, h)) / (2.0 * e);
                let exact = kernel::dw_dr(dim, r, h);
                worst = worst.max((fd - exact).abs() / scale);
                assert_close!(fd / scale, exact / scale, FD_TOL, "dim {dim}, h {h}, r {r}");
            }
            common::figure(
                "kernel",
                &format!("max |dW/dr - FD| / (sigma/h^(d+1)), {dim}D, h = {h}"),
                worst,
            );
            // At r = 0 the gradient vanishes (the spline is flat there).
            assert_eq!(kernel::dw_dr(dim, 0.0, h), 0.0);
        }
    }
}

#[test]
fn dw_dh_matches_finite_difference() {
    for dim in 1..=3 {
        for h in [0.5f64, 1.0, 3.0] {
            let scale = kernel::sigma(dim) / h.powi(dim as i32 + 1);
            let mut worst: f64 = 0.0;
            for i in 0..240 {
                // r from 0 to 1.2 h: outside the support dW/dh must be 0 too.
                let r = h * i as f64 / 200.0;
                let e = FD_STEP * h;
                let fd = (kernel::w(dim, r, h + e) - kernel::w(dim, r, h - e)) / (2.0 * e);
                let exact = kernel::dw_dh(dim, r, h);
                worst = worst.max((fd - exact).abs() / scale);
                assert_close!(fd / scale, exact / scale, FD_TOL, "dim {dim}, h {h}, r {r}");
            }
            common::figure(
                "kernel",
                &format!("max |dW/dh - FD| / (sigma/h^(d+1)), {dim}D, h = {h}"),
                worst,
            );
        }
    }
}

#[test]
fn continuous_at_half() {
    // Both pieces meet at q = 1/2 with f = 1/4 and f' = -3/2 (and f'' = 6,
    // the M4 spline is C2). Evaluate each piece on its own side, closer and
    // closer to the joint, and at the joint itself.
    let (f_mid, fd_mid) = kernel::shape(0.5f64);
    assert_close!(f_mid, 0.25, 1e-15);
    assert_close!(fd_mid, -1.5, 1e-15);
    for e in [1e-4, 1e-8, 1e-12] {
        let (fl, fdl) = kernel::shape(0.5 - e);
        let (fr, fdr) = kernel::shape(0.5 + e);
        // The jump allowed is the change over the gap 2e: |f'| 2e, |f''| 2e.
        assert_close!(fl, fr, 1.5 * 2.0 * e + 1e-15, "value at q = 1/2 -+ {e}");
        assert_close!(
            fdl,
            fdr,
            6.0 * 2.0 * e + 1e-14,
            "derivative at q = 1/2 -+ {e}"
        );
    }
    // The same through W and dW/dr with a physical h.
    for dim in 1..=3 {
        let h = 1.7f64;
        let r = 0.5 * h;
        let e = 1e-10 * h;
        // Over the gap 2e (in q: 2e-10) f changes by |f'| 2e-10 = 3e-10 and
        // f' by f'' 2e-10 = 1.2e-9: allow 1.3 times that.
        let scale = kernel::sigma(dim) / h.powi(dim as i32);
        assert_close!(
            kernel::w(dim, r - e, h) / scale,
            kernel::w(dim, r + e, h) / scale,
            1.3 * 3e-10
        );
        assert_close!(
            kernel::dw_dr(dim, r - e, h) * h / scale,
            kernel::dw_dr(dim, r + e, h) * h / scale,
            1.3 * 1.2e-9
        );
    }
    // f32 as well: the generic shape function on the other precision; the
    // gap of 2e-6 in q allows 3e-6 in f and 1.2e-5 in f', plus rounding.
    let (a, da) = kernel::shape(0.5f32 - 1e-6);
    let (b, db) = kernel::shape(0.5f32 + 1e-6);
    assert_close!(a, b, 3e-6 + 1e-6);
    assert_close!(da, db, 1.2e-5 + 2e-6);
}

#[test]
fn zero_outside_support() {
    for dim in 1..=3 {
        for h in [0.1, 1.0, 7.0] {
            for q in [1.0, 1.0 + 1e-15, 1.0 + 1e-9, 1.3, 2.0, 10.0, 1e10] {
                let r = q * h;
                assert_eq!(kernel::w(dim, r, h), 0.0, "W at q = {q}, dim {dim}, h {h}");
                assert_eq!(kernel::dw_dr(dim, r, h), 0.0, "dW/dr at q = {q}, dim {dim}");
                assert_eq!(kernel::dw_dh(dim, r, h), 0.0, "dW/dh at q = {q}, dim {dim}");
            }
            // Just inside the support, W is positive.
            let r = (1.0 - 1e-6) * h;
            assert!(
                kernel::w(dim, r, h) > 0.0,
                "W just inside the support, dim {dim}"
            );
        }
    }
    assert_eq!(kernel::shape(1.0f64), (0.0, 0.0));
    assert_eq!(kernel::shape(1.0f32), (0.0, 0.0));
    assert_eq!(kernel::shape(1.5f32), (0.0, 0.0));
    // And W(0) = sigma / h^d, the self contribution of the density sum.
    for dim in 1..=3 {
        let h = 0.8f64;
        assert_rel!(
            kernel::w(dim, 0.0, h),
            kernel::sigma(dim) / h.powi(dim as i32),
            1e-15
        );
    }
}

#[test]
fn unit_ball_volume_matches_neighbour_count() {
    // V_d is the volume of the unit ball: check it by quadrature of the
    // shell measure, since the neighbour target V_d h^d n depends on it.
    for dim in 1..=3 {
        let v = simpson(|r| shell(dim, r), 0.0, 1.0, 1000);
        assert_close!(kernel::unit_ball_volume(dim), v, 1e-12, "dim {dim}");
    }
}

// ---- Every kernel through the `Kernel` trait ----

use simd_sph::kernel::{CubicSpline, Kernel, WendlandC2, WendlandC4};
use simd_sph::{Config, KernelKind, Num, Real};

/// Runs `check::<K>()` for every kernel.
macro_rules! for_each_kernel {
    ($check:ident) => {
        $check::<CubicSpline>();
        $check::<WendlandC2>();
        $check::<WendlandC4>();
    };
}

fn integral_is_one<K: Kernel>() {
    for dim in 1..=3 {
        for h in [0.37, 1.0, 2.9] {
            let f = |r: f64| K::w(dim, r, h) * shell(dim, r);
            // Split at h/2 (the spline's joint; harmless for the others).
            let integral = simpson(f, 0.0, 0.5 * h, 2000) + simpson(f, 0.5 * h, h, 2000);
            common::figure(
                "kernel",
                &format!("integral of W, {}, {dim}D, h = {h}", K::NAME),
                integral,
            );
            assert_close!(integral, 1.0, 1e-6, "{} dim {dim}, h {h}", K::NAME);
            // The same from the shape function: sigma times the integral
            // of f(q) over the unit ball.
            let unit = simpson(
                |q| K::sigma(dim) * K::shape_in(dim, q).0 * shell(dim, q),
                0.0,
                1.0,
                4000,
            );
            assert_close!(unit, 1.0, 1e-6, "{} dim {dim}", K::NAME);
            assert_eq!(simpson(f, h, 2.0 * h, 2000), 0.0, "{} beyond h", K::NAME);
        }
    }
}

#[test]
fn every_kernel_integrates_to_one() {
    for_each_kernel!(integral_is_one);
}

fn gradients_match_finite_differences<K: Kernel>() {
    for dim in 1..=3 {
        // f' against the central difference of f.
        let mut worst: f64 = 0.0;
        for i in 1..400 {
            let q = 1.1 * i as f64 / 400.0;
            let e = FD_STEP;
            let fd = (K::shape_in(dim, q + e).0 - K::shape_in(dim, q - e).0) / (2.0 * e);
            let exact = K::shape_in(dim, q).1;
            worst = worst.max((fd - exact).abs());
            assert_close!(fd, exact, FD_TOL, "{} f'({q}) in {dim}D", K::NAME);
        }
        common::figure(
            "kernel",
            &format!("max |f' - FD|, {}, {dim}D", K::NAME),
            worst,
        );
        for h in [0.5f64, 1.0, 3.0] {
            let scale = K::sigma(dim) / h.powi(dim as i32 + 1);
            let e = FD_STEP * h;
            for i in 0..240 {
                let r = h * i as f64 / 200.0;
                if i > 0 {
                    let fd = (K::w(dim, r + e, h) - K::w(dim, r - e, h)) / (2.0 * e);
                    assert_close!(
                        fd / scale,
                        K::dw_dr(dim, r, h) / scale,
                        FD_TOL,
                        "{} dW/dr, dim {dim}, h {h}, r {r}",
                        K::NAME
                    );
                }
                let fd = (K::w(dim, r, h + e) - K::w(dim, r, h - e)) / (2.0 * e);
                assert_close!(
                    fd / scale,
                    K::dw_dh(dim, r, h) / scale,
                    FD_TOL,
                    "{} dW/dh, dim {dim}, h {h}, r {r}",
                    K::NAME
                );
            }
            // Flat at the centre.
            assert_eq!(K::dw_dr(dim, 0.0, h), 0.0, "{}", K::NAME);
        }
    }
}

#[test]
fn every_kernel_gradient_matches_finite_differences() {
    for_each_kernel!(gradients_match_finite_differences);
}

fn vanishes_smoothly_at_the_support<K: Kernel>() {
    for dim in 1..=3 {
        assert_eq!(K::shape_in(dim, 0.0).0, 1.0, "{} f(0), {dim}D", K::NAME);
        assert_eq!(K::shape_in(dim, 0.0).1, 0.0, "{} f'(0), {dim}D", K::NAME);
        for q in [1.0, 1.0 + 1e-15, 1.0 + 1e-9, 1.3, 2.0, 10.0, 1e10] {
            assert_eq!(
                K::shape_in(dim, q),
                (0.0, 0.0),
                "{} q = {q}, {dim}D",
                K::NAME
            );
            assert_eq!(K::w(dim, q * 0.7, 0.7), 0.0);
            assert_eq!(K::dw_dh(dim, q * 0.7, 0.7), 0.0);
        }
        // Continuity of f and f' at q = 1 from inside: f ~ (1-q)^3 at
        // least, f' ~ (1-q)^2.
        for e in [1e-3, 1e-5] {
            let (f, fd) = K::shape_in(dim, 1.0 - e);
            assert!(
                f > 0.0 && f < 10.0 * e * e * e,
                "{} f(1-{e}) = {f}",
                K::NAME
            );
            assert!(
                fd < 0.0 && -fd < 20.0 * e * e,
                "{} f'(1-{e}) = {fd}",
                K::NAME
            );
        }
        // Positive and decreasing inside the support, continuous
        // everywhere (the largest step between neighbouring points is the
        // derivative bound times the spacing).
        let n = 10_000;
        let mut prev = K::shape_in(dim, 0.0);
        for i in 1..=n {
            let q = i as f64 / n as f64;
            let cur = K::shape_in(dim, q);
            assert!(cur.0 <= prev.0 && cur.1 <= 1e-12, "{} at q = {q}", K::NAME);
            assert!(
                (cur.0 - prev.0).abs() < 3.0 / n as f64,
                "{} jump of f",
                K::NAME
            );
            assert!(
                (cur.1 - prev.1).abs() < 30.0 / n as f64,
                "{} jump of f'",
                K::NAME
            );
            prev = cur;
        }
    }
    // f32 too, far outside included (the polynomial factor stays finite).
    for q in [1.0f32, 1.5, 1e10, 3e38] {
        assert_eq!(K::shape::<f32, 1>(q), (0.0, 0.0), "{} f32 q {q}", K::NAME);
        assert_eq!(K::shape::<f32, 3>(q), (0.0, 0.0), "{} f32 q {q}", K::NAME);
    }
}

#[test]
fn every_kernel_vanishes_smoothly_at_the_support() {
    for_each_kernel!(vanishes_smoothly_at_the_support);
}

/// The lane evaluation of `shape::<V, D>` equals the scalar one, lane by lane,
/// up to the rounding of fused multiply-adds.
fn lanes_match<K: Kernel, T: Real, const D: usize>(tol: f64) {
    let n = <T::Lanes as Num>::LANES;
    let total = 37 * n;
    let q: Vec<T> = (0..total)
        .map(|i| T::from_f64(1.25 * i as f64 / total as f64))
        .collect();
    let mut f = vec![T::default(); total];
    let mut fd = vec![T::default(); total];
    for start in (0..total).step_by(n) {
        let (a, b) = K::shape::<T::Lanes, D>(T::Lanes::load(&q, start));
        a.store(&mut f, start);
        b.store(&mut fd, start);
    }
    for i in 0..total {
        let (sf, sfd) = K::shape::<T, D>(q[i]);
        for (lane, scalar) in [(f[i], sf), (fd[i], sfd)] {
            let (l, s) = (lane.to_f64(), scalar.to_f64());
            assert!(
                (l - s).abs() <= tol * (1.0 + s.abs()),
                "{} {}D {}: lane {l} vs scalar {s} at q = {}",
                K::NAME,
                D,
                T::NAME,
                q[i]
            );
            // Outside the support both are exactly zero.
            if q[i].to_f64() >= 1.0 {
                assert_eq!((l, s), (0.0, 0.0));
            }
        }
    }
}

fn lanes_match_scalars<K: Kernel>() {
    lanes_match::<K, f32, 1>(2e-6);
    lanes_match::<K, f32, 2>(2e-6);
    lanes_match::<K, f32, 3>(2e-6);
    lanes_match::<K, f64, 1>(1e-14);
    lanes_match::<K, f64, 2>(1e-14);
    lanes_match::<K, f64, 3>(1e-14);
}

#[test]
fn every_kernel_on_lanes_matches_scalars() {
    for_each_kernel!(lanes_match_scalars);
}

#[test]
fn cubic_spline_trait_is_the_free_functions_bitwise() {
    // The pair loops call the free functions today and `K::shape` once
    // they are generic: the spline's results must not change.
    for i in 0..=1200 {
        let q = i as f64 / 1000.0;
        let free = kernel::shape(q);
        for got in [
            CubicSpline::shape::<f64, 1>(q),
            CubicSpline::shape::<f64, 2>(q),
            CubicSpline::shape::<f64, 3>(q),
        ] {
            assert_eq!(got.0.to_bits(), free.0.to_bits(), "q {q}");
            assert_eq!(got.1.to_bits(), free.1.to_bits(), "q {q}");
        }
        let qf = q as f32;
        assert_eq!(CubicSpline::shape::<f32, 3>(qf), kernel::shape(qf));
        for dim in 1..=3 {
            let r = q * 1.3;
            assert_eq!(CubicSpline::w(dim, r, 1.3), kernel::w(dim, r, 1.3));
            assert_eq!(CubicSpline::dw_dr(dim, r, 1.3), kernel::dw_dr(dim, r, 1.3));
            assert_eq!(CubicSpline::dw_dh(dim, r, 1.3), kernel::dw_dh(dim, r, 1.3));
        }
    }
    for dim in 1..=3 {
        assert_eq!(CubicSpline::sigma(dim), kernel::sigma(dim));
        assert_eq!(
            CubicSpline::default_neighbours(dim),
            simd_sph::config::default_neighbours(dim)
        );
    }
}

#[test]
fn dehnen_aly_normalisations() {
    // Table 1 of Dehnen & Aly (2012), support-radius form.
    let cases: [(&str, [f64; 3]); 2] = [
        ("wendland-c2", [5.0 / 4.0, 7.0 / PI, 21.0 / (2.0 * PI)]),
        ("wendland-c4", [3.0 / 2.0, 9.0 / PI, 495.0 / (32.0 * PI)]),
    ];
    for (name, sigmas) in cases {
        let k: KernelKind = name.parse().unwrap();
        for dim in 1..=3 {
            assert_eq!(k.sigma(dim), sigmas[dim - 1], "{name} {dim}D");
        }
    }
}

#[test]
fn kernel_kind_names_tags_and_config() {
    for (k, name) in [
        (KernelKind::CubicSpline, "cubic"),
        (KernelKind::WendlandC2, "wendland-c2"),
        (KernelKind::WendlandC4, "wendland-c4"),
    ] {
        assert_eq!(k.to_string(), name);
        assert_eq!(name.parse::<KernelKind>(), Ok(k));
        assert_eq!(KernelKind::from_tag(k.tag()), Some(k));
    }
    assert_eq!(KernelKind::from_tag(3), None);
    let err = "quintic".parse::<KernelKind>().unwrap_err();
    assert!(err.to_string().contains("wendland-c2"), "{err}");
    assert_eq!(KernelKind::default(), KernelKind::CubicSpline);
    assert_eq!(WendlandC2::KIND.name(), WendlandC2::NAME);

    for dim in 1..=3 {
        // `Config::new` stays the cubic spline with its neighbours.
        let c = Config::new(dim, 5.0 / 3.0);
        assert_eq!(c.kernel, KernelKind::CubicSpline);
        assert_eq!(c.neighbours, simd_sph::config::default_neighbours(dim));
        assert_eq!(c.clone().with_kernel(KernelKind::CubicSpline), c);
        for k in KernelKind::ALL {
            let ck = Config::new(dim, 5.0 / 3.0).with_kernel(k);
            assert_eq!(ck.kernel, k);
            assert_eq!(ck.neighbours, k.default_neighbours(dim));
            assert!(ck.validate().is_ok(), "{k}");
        }
    }
    // More neighbours for the smoother kernels, in every dimension.
    for dim in 1..=3 {
        let n: Vec<f64> = KernelKind::ALL
            .iter()
            .map(|k| k.default_neighbours(dim))
            .collect();
        assert!(n[0] < n[1] && n[1] < n[2], "{dim}D: {n:?}");
    }
}

/// Kernel sum sum_b W(r_ab, h) / n at a point of a unit-spacing square
/// lattice in `dim` dimensions, h from the neighbour target N: the density
/// estimate relative to the true one.
fn lattice_density(k: KernelKind, dim: usize, neighbours: f64) -> f64 {
    let h = (neighbours / kernel::unit_ball_volume(dim)).powf(1.0 / dim as f64);
    let m = h.ceil() as i64 + 1;
    let range = |active: bool| if active { -m..=m } else { 0..=0 };
    let mut sum = 0.0;
    for i in range(true) {
        for j in range(dim >= 2) {
            for l in range(dim >= 3) {
                let r = ((i * i + j * j + l * l) as f64).sqrt();
                sum += k.w(dim, r, h);
            }
        }
    }
    sum
}

#[test]
fn default_neighbours_give_the_lattice_density() {
    // The neighbour targets are sensible: at the default neighbour number a
    // uniform lattice's kernel sum (the summation density with unit masses
    // and spacing) is within 1% of the true density for every kernel.
    for k in KernelKind::ALL {
        for dim in 1..=3 {
            let rho = lattice_density(k, dim, k.default_neighbours(dim));
            common::figure(
                "kernel",
                &format!("lattice density / true, {k}, {dim}D"),
                rho,
            );
            assert_close!(rho, 1.0, 0.01, "{k} {dim}D");
        }
    }
}
