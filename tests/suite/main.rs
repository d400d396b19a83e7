//! The kernel crate's integration tests, as one test binary.
//!
//! Every file here is a module of this one crate, so the generic engine
//! (three kernels x two precisions x three dimensions x the passes) is
//! monomorphised and optimised once for the whole suite, not once per file:
//! that is most of the suite's build time in release mode. A new test file
//! goes beside these and gets a `mod` line below. `allocations` installs a
//! counting global allocator for the binary; its test runs itself again in
//! a process of its own, where nothing else is counted.
//!
//! One file's tests: `cargo test --release --test suite sedov::`.

#[macro_use]
mod common;

mod allocations;
mod bad_input;
mod bins;
mod conservation;
mod density;
mod determinism;
mod distributed;
mod failure_state;
mod fuzz_simulation;
mod glass;
mod kernel;
mod neighbours;
mod problem;
mod reorder;
mod schemes;
mod sedov;
mod simd_vs_scalar;
mod sod;
