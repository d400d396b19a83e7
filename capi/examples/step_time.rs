//! The Rust side of the C path's overhead figure (docs/benchmarks-history.md): the same
//! 2D Sedov set-up as `examples/c/sedov.c --bench SIDE STEPS`, stepped
//! through the facade `simd_sph_embed::Sim` directly.
//!
//! `cargo run --release -p simd-sph-capi --example step_time -- 128 200 [THREADS]`

use std::time::Instant;

use simd_sph_embed::{Arrays, Boundary, Precision, Sim};

/// The shape of the M4 cubic spline in support-radius form (as sedov.c).
fn cubic_shape(q: f64) -> f64 {
    if q < 0.5 {
        6.0 * q * q * q - 6.0 * q * q + 1.0
    } else if q < 1.0 {
        2.0 * (1.0 - q).powi(3)
    } else {
        0.0
    }
}

/// CPU seconds of the whole process (utime + stime of /proc/self/stat, in
/// USER_HZ ticks), as sedov.c measures them; -1 where there is no /proc.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // After the name in parentheses: state (field 3) ... utime (14), stime (15).
    let after = stat.rsplit_once(')').map_or("", |(_, rest)| rest);
    let ticks: Vec<f64> = after
        .split_whitespace()
        .skip(11)
        .take(2)
        .filter_map(|t| t.parse().ok())
        .collect();
    match ticks[..] {
        [utime, stime] => (utime + stime) / 100.0,
        _ => -1.0,
    }
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("usage: step_time SIDE STEPS [THREADS]"))
        .collect();
    let (side, steps, threads) = match args[..] {
        [side, steps] => (side, steps, None),
        [side, steps, threads] => (side, steps, Some(threads.to_string())),
        _ => (128, 200, None),
    };
    let n = side * side;
    let dx = 1.0 / side as f64;
    let gamma = 5.0 / 3.0;
    let mut pos = vec![0.0; 2 * n];
    let mut weight = vec![0.0; n];
    for l in 0..n {
        let x = -0.5 + ((l % side) as f64 + 0.5) * dx;
        let y = -0.5 + ((l / side) as f64 + 0.5) * dx;
        pos[2 * l] = x;
        pos[2 * l + 1] = y;
        weight[l] = cubic_shape((x * x + y * y).sqrt() / (2.4 * dx));
    }
    let wsum: f64 = weight.iter().sum();
    let m = 1.0 / n as f64;
    let u: Vec<f64> = weight
        .iter()
        .map(|w| 1e-6 / (gamma - 1.0) + w / (wsum * m))
        .collect();
    let arrays = Arrays {
        pos: &pos,
        vel: &vec![0.0; 2 * n],
        mass: &vec![m; n],
        u: &u,
        h: None,
    };
    let boundary = Boundary::Periodic {
        lo: &[-0.5, -0.5],
        hi: &[0.5, 0.5],
    };
    let mut options = vec![("gamma", "1.6666666666666667"), ("timestep", "global")];
    if let Some(threads) = &threads {
        options.push(("threads", threads));
    }
    let mut sim = Sim::from_arrays(2, Precision::F32, &arrays, &boundary, &options)
        .unwrap_or_else(|e| panic!("{e}"));
    sim.step().unwrap_or_else(|e| panic!("{e}"));
    let (t0, c0) = (Instant::now(), cpu_seconds());
    for _ in 0..steps {
        sim.step().unwrap_or_else(|e| panic!("{e}"));
    }
    let (wall, cpu) = (t0.elapsed().as_secs_f64(), cpu_seconds() - c0);
    println!(
        "rust: {n} particles, {steps} steps, {wall:.3} s, {:.4} ms/step, cpu {:.4} ms/step",
        1e3 * wall / steps as f64,
        1e3 * cpu / steps as f64
    );
}
