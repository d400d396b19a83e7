//! The command line's integration tests, as one test binary (one link of
//! the CLI's dependencies instead of one per file). A new test file goes
//! beside these and gets a `mod` line below. The runs on many processes
//! (`tools/tests/mpi.rs`) stay a binary of their own: they need the cargo
//! feature `mpi`.
//!
//! One file's tests: `cargo test --release -p simd-sph-tools --test suite cli::`.

#[path = "../common/mod.rs"]
mod common;

mod accuracy;
mod bench;
mod cli;
mod formats;
mod ic;
mod pictures;
mod swiftsimio;
