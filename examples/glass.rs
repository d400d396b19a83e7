//! Makes a glass (no cache) and prints its time, SPH density contrast and
//! power spectrum peak: `cargo run --release --features dev-examples --example glass [dim] [n]
//! [steps] [damping] [cfl] [polish] [beta] [seed]` (defaults: 2 128, the library's
//! relaxation, seed 1).
use simd_sph::glass;
use std::time::Instant;

/// Largest and mean P(k) = |sum_j exp(i k.x_j)|^2 / N over k = 2 pi m,
/// 0 < |m| <= kmax, m in one half-space.
fn spectrum<const D: usize>(pts: &[Vec<f64>; D], kmax: i64) -> (f64, f64) {
    let n = pts[0].len();
    let tau = std::f64::consts::TAU;
    let (mut max, mut sum, mut count) = (0.0f64, 0.0, 0usize);
    let side = 2 * kmax + 1;
    for l in 0..side.pow(D as u32) {
        let mut r = l;
        let m: Vec<i64> = (0..D)
            .map(|_| {
                let v = r % side - kmax;
                r /= side;
                v
            })
            .collect();
        let m2: i64 = m.iter().map(|x| x * x).sum();
        if m2 == 0 || m2 > kmax * kmax || m.iter().rev().find(|&&x| x != 0).unwrap() < &0 {
            continue;
        }
        let (mut re, mut im) = (0.0, 0.0);
        for j in 0..n {
            let ph: f64 = (0..D).map(|a| m[a] as f64 * pts[a][j]).sum::<f64>() * tau;
            re += ph.cos();
            im += ph.sin();
        }
        let p = (re * re + im * im) / n as f64;
        max = max.max(p);
        sum += p;
        count += 1;
    }
    (max, sum / count as f64)
}

fn run<const D: usize>(args: &[f64]) {
    let n = args
        .first()
        .map_or(if D == 2 { 128 } else { 32 }, |&x| x as usize);
    let steps = args.get(1).map_or(glass::STEPS, |&x| x as usize);
    let damping = args.get(2).copied().unwrap_or(glass::DAMPING);
    let cfl = args.get(3).copied().unwrap_or(glass::CFL);
    let polish = args.get(4).map_or(glass::POLISH, |&x| x as usize);
    let beta = args.get(5).copied().unwrap_or(glass::BETA);
    let seed = args.get(6).map_or(1, |&x| x as u64);
    let start = glass::random_start::<D>(n, seed).unwrap();
    let (r0, m0) = glass::density_contrast(&start).unwrap();
    let t = Instant::now();
    let g = glass::relax_with::<D>(n, seed, steps, damping, cfl, polish, beta).unwrap();
    let secs = t.elapsed().as_secs_f64();
    let (rms, max) = glass::density_contrast(&g).unwrap();
    let kmax = std::env::var("KMAX").map_or(n as i64, |s| s.parse().unwrap());
    let (pmax, pmean) = spectrum(&g, kmax);
    println!(
        "{D}D n={n} steps={steps} damping={damping} cfl={cfl} polish={polish} beta={beta}: {secs:.2} s; start rms {r0:.4} max {m0:.4}; glass rms {rms:.5} max {max:.5}; P(k<=2pi*{kmax}) max {pmax:.2} mean {pmean:.3}"
    );
}

fn main() {
    let a: Vec<f64> = std::env::args()
        .skip(1)
        .map(|s| s.parse().unwrap())
        .collect();
    match a.first().map_or(2, |&d| d as usize) {
        2 => run::<2>(a.get(1..).unwrap_or(&[])),
        3 => run::<3>(a.get(1..).unwrap_or(&[])),
        _ => run::<1>(a.get(1..).unwrap_or(&[])),
    }
}
