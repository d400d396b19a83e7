//! simd-sph: smoothed particle hydrodynamics on structure-of-arrays buffers
//! in Morton order, with cell lists feeding symmetric pair loops.
//!
//! Conventions: h is the kernel's support radius (M4 cubic spline, W = 0 for
//! r >= h); units are the caller's. See DESIGN.md in the repository.
#![warn(missing_docs)]

pub mod comm;
pub mod config;
pub mod density;
pub mod domain;
pub mod engine;
pub mod eos;
pub mod error;
pub mod exact;
pub mod force;
pub mod glass;
pub mod grid;
pub mod ic;
pub mod interpolate;
pub mod kernel;
pub mod lanes;
pub mod morton;
pub mod options;
mod parallel;
pub mod particles;
pub mod problem;
pub mod real;
pub mod schedule;
pub mod simulation;
pub mod stats;
pub mod sums;
pub mod timebins;

pub use config::{AlphaSource, Config, DensityMethod, TimeStepping, ViscosityForm, MAX_THREADS};
pub use domain::Domain;
pub use eos::Eos;
pub use error::{Error, Result};
pub use kernel::{Kernel, KernelKind};
pub use particles::Particles;
pub use real::{Num, Real};
pub use simulation::{Diagnostics, Simulation, StepStats};

/// The README's embedding example, compiled and run as a doctest.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
