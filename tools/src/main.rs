//! The `simd-sph` command line: run a problem and print its summary,
//! resume it, and draw maps and profiles of its snapshots.

mod accuracy;
mod bench;
#[cfg(feature = "mpi")]
mod mpi_comm;
mod options;
mod plot;
mod ranks;
mod reference;
mod render;
mod run;

use clap::{Parser, Subcommand};

/// Smoothed particle hydrodynamics on a CPU core, fast.
#[derive(Parser)]
#[command(name = "simd-sph", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a problem (sod, sedov, kh, gresho, noh, uniform) or the particles of --ic FILE (.csv, .hdf5).
    Run(Box<run::RunArgs>),
    /// Continue a run from DIR/checkpoint.bin (written with --checkpoint-every).
    Resume {
        /// The run's output directory.
        dir: std::path::PathBuf,
        /// A new end time.
        #[arg(long)]
        t_end: Option<f64>,
        /// Stop after this many steps in total.
        #[arg(long)]
        max_steps: Option<u64>,
        /// Resume a checkpoint written by another build (precision, lane
        /// width, fma, avx512f or version): the run goes on, but is not
        /// bitwise identical to an uninterrupted one.
        #[arg(long)]
        allow_other_build: bool,
    },
    /// Draw a colour map (PNG) of rho, u, p or |v| of a 2D or 3D snapshot.
    Render(Box<render::RenderArgs>),
    /// Plot rho, v, P and u of a snapshot's particles against x or radius, with an exact solution.
    Plot(Box<plot::PlotArgs>),
    /// Time full steps of run problems (Sedov job, KH, uniform boxes; SIMD vs scalar, 1 vs 2 threads); --overhead: small problems' per-step cost.
    Bench(bench::BenchArgs),
    /// Check the transport of runs on many processes (for its tests).
    #[command(hide = true)]
    CommCheck,
}

fn main() {
    let cli = Cli::parse();
    let code = {
        // MPI lives until the end of this block (finalised on drop).
        let ranks = match ranks::Ranks::start() {
            Ok(ranks) => ranks,
            Err(e) => {
                eprintln!("error: {}", message(&e));
                std::process::exit(1);
            }
        };
        let result = match cli.command {
            Command::Run(args) => run::run(&args, &ranks),
            Command::Resume {
                dir,
                t_end,
                max_steps,
                allow_other_build,
            } => run::resume(&dir, t_end, max_steps, allow_other_build, &ranks),
            Command::CommCheck => ranks::check_transport(&ranks),
            _ if ranks.distributed() => Err(anyhow::anyhow!(
                "only `run` and `resume` go on many processes (this is one of {} ranks): \
                 start this command without mpirun",
                ranks.size()
            )),
            Command::Render(args) => render::render(&args),
            Command::Plot(args) => plot::plot(&args),
            Command::Bench(args) => bench::bench(&args),
        };
        // Every rank ends with the lowest failing rank's error, which rank
        // 0 prints.
        match ranks.agree(result) {
            Ok(()) => 0,
            Err(e) => {
                if ranks.is_root() {
                    eprintln!("error: {}", message(&e));
                }
                1
            }
        }
    };
    std::process::exit(code);
}

/// The error and its causes on one line, leaving out a cause whose text
/// the line already holds (the formats' errors quote their inner error).
fn message(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}
