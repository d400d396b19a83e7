//! File formats and pictures of simd-sph: snapshots (CSV, VTK, HDF5),
//! checkpoints and PNG pictures.
//!
//! A crate of its own so that every front end (the `simd-sph` command
//! line in tools/, the C ABI, the Python package) reads and writes the
//! same files with the same code.
//!
//! Independent of the library's particle buffers: everything goes through
//! the plain [`snapshot::Snapshot`], so the formats can be tested and
//! changed without touching the simulation core; [`convert`] is the one
//! place that turns particles into snapshots and back.

mod atomic;
pub mod checkpoint;
pub mod convert;
pub mod csv;
/// Needs the system HDF5 library; see `.ci/install-hdf5.sh`.
#[cfg(feature = "hdf5")]
pub mod hdf5;
pub mod picture;
pub mod render;
pub mod snapfile;
pub mod snapshot;
pub mod vtk;
