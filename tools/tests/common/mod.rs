//! What the command-line tests share: running the binary, expecting
//! success or a clean failure, scratch directories.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn simd_sph(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_simd-sph"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// Runs `simd-sph args`, asserts success, returns stdout.
pub fn ok(args: &[&str]) -> String {
    let out = simd_sph(args);
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "simd-sph {args:?} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// Runs `simd-sph args`, asserts a failure without a panic, returns stderr.
pub fn fails(args: &[&str]) -> String {
    let out = simd_sph(args);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "simd-sph {args:?} should fail");
    assert!(
        !stderr.contains("panicked"),
        "simd-sph {args:?} panicked:\n{stderr}"
    );
    stderr
}

/// The tests that touch HDF5 take turns, across all the files of the test
/// binary: the HDF5 C library misbehaves when one process opens files from
/// several threads at once, and a child process started while another test
/// has an HDF5 file open inherits its descriptor (libhdf5 does not set
/// close-on-exec) and with it the file lock.
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// A fresh scratch directory for one test (removed first, not created).
pub fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("simd-sph-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

pub fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `p` as &str (test paths are UTF-8).
pub fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// Writing HDF5 test files by hand (attributes and datasets in the SWIFT
/// or GADGET layout), for the tests that read them back.
#[cfg(feature = "hdf5")]
pub mod h5w {
    use hdf5_metno as h5;
    use std::path::Path;

    /// Writes an HDF5 file at `path` with `write`, through a scratch file
    /// that is then copied into place.
    ///
    /// Why: HDF5 opens files without close-on-exec and locks them
    /// (flock). A `simd-sph` child that another test spawns while this
    /// process has the file open inherits the descriptor, and with it the
    /// lock, for as long as that child runs; a child of this test then
    /// fails to open the file ("unable to lock file, errno = 11"). The
    /// copy is a new inode that no descriptor from HDF5 ever pointed at.
    pub fn create(path: &Path, write: impl FnOnce(&h5::File)) {
        let scratch = path.with_extension("scratch.hdf5");
        let f = h5::File::create(&scratch).unwrap();
        write(&f);
        f.close().unwrap();
        place(&scratch, path);
    }

    /// Edits the HDF5 file at `path` in place with `edit`, through a
    /// scratch copy (see [`create`] for why).
    pub fn edit(path: &Path, edit: impl FnOnce(&h5::File)) {
        let scratch = path.with_extension("scratch.hdf5");
        std::fs::copy(path, &scratch).unwrap();
        let f = h5::File::open_rw(&scratch).unwrap();
        edit(&f);
        f.close().unwrap();
        place(&scratch, path);
    }

    /// `scratch` copied to a new `path` (a new inode), then removed.
    fn place(scratch: &Path, path: &Path) {
        let _ = std::fs::remove_file(path);
        std::fs::copy(scratch, path).unwrap();
        std::fs::remove_file(scratch).unwrap();
    }

    /// SWIFT's 2D header for `n` gas particles in the unit box: Dimension,
    /// BoxSize with three entries, 64-bit counts, Time 0.
    pub fn swift_2d_header(f: &h5::File, n: usize) {
        let h = f.create_group("Header").unwrap();
        scalar(&h, "Dimension", 2i32);
        attr(&h, "BoxSize", &[1.0f64, 1.0, 1.0]);
        attr(&h, "NumPart_ThisFile", &[n as u64, 0, 0, 0, 0, 0]);
        attr(&h, "NumPart_Total", &[n as u64, 0, 0, 0, 0, 0]);
        scalar(&h, "Time", 0.0f64);
    }

    /// An attribute holding the array `v`.
    pub fn attr<T: h5::H5Type>(g: &h5::Group, name: &str, v: &[T]) {
        g.new_attr::<T>()
            .shape(v.len())
            .create(name)
            .unwrap()
            .write_raw(v)
            .unwrap();
    }

    /// A scalar attribute.
    pub fn scalar<T: h5::H5Type>(g: &h5::Group, name: &str, v: T) {
        g.new_attr::<T>()
            .shape(())
            .create(name)
            .unwrap()
            .write_scalar(&v)
            .unwrap();
    }

    /// A dataset of `shape` holding `v`.
    pub fn dataset<T: h5::H5Type>(g: &h5::Group, name: &str, shape: &[usize], v: &[T]) {
        g.new_dataset::<T>()
            .shape(shape)
            .create(name)
            .unwrap()
            .write_raw(v)
            .unwrap();
    }
}
