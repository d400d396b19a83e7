//! The Rust side of python/bench/overhead.py: times the same facade calls
//! that `simd_sph.Simulation.step()` makes, from Rust.
//!
//! `step_timer PROBLEM N DIM PRECISION WARMUP STEPS [name=value ...]` sets
//! up the named problem with the options, takes WARMUP steps, then prints
//! the wall time of the next STEPS steps in seconds (one number).

use std::time::Instant;

use simd_sph_embed::{Precision, Sim};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 6 {
        return Err(
            "usage: step_timer PROBLEM N DIM PRECISION WARMUP STEPS [name=value ...]".into(),
        );
    }
    let dim: usize = args[2].parse()?;
    let precision: Precision = args[3].parse()?;
    let warmup: usize = args[4].parse()?;
    let steps: usize = args[5].parse()?;
    let mut options: Vec<(&str, &str)> = vec![("n", args[1].as_str())];
    for pair in &args[6..] {
        let (name, value) = pair.split_once('=').ok_or("options are name=value")?;
        options.push((name, value));
    }
    let mut sim = Sim::problem(&args[0], dim, precision, &options)?;
    for _ in 0..warmup {
        sim.step()?;
    }
    let start = Instant::now();
    for _ in 0..steps {
        sim.step()?;
    }
    println!("{:.9}", start.elapsed().as_secs_f64());
    Ok(())
}
