//! SWIFT users' own tool opens our snapshots: for a 2D Sedov blast, a 1D
//! Sod tube and a 3D Sedov blast written by `simd-sph run --snap-format
//! csv,hdf5`, swiftsimio loads the HDF5 file without warnings, its
//! masses, densities, smoothing lengths and ids match the CSV of the same
//! run by id, `project_gas` holds the mass (and in 2D shows the shock ring
//! at the exact radius), `slice_gas` of the 3D box is finite and holds the
//! mass, and `simd-sph render` of the snapshot agrees with swiftsimio's
//! projection pixel by pixel (tests/check_swiftsimio.py does the Python
//! side).
//!
//! swiftsimio comes from `.ci/install-swiftsimio.sh` (a venv under
//! target/); the tests use the python of SIMD_SPH_SWIFTSIMIO_PYTHON, else
//! that venv's, else python3. Without swiftsimio they are skipped, unless
//! SIMD_SPH_REQUIRE_SWIFTSIMIO=1 (CI), where that fails them.
#![cfg(feature = "hdf5")]

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::{dir, ok, s};

fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("SIMD_SPH_SWIFTSIMIO_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/venv-swiftsimio/bin/python");
    if venv.exists() {
        venv
    } else {
        PathBuf::from("python3")
    }
}

/// Runs tests/check_swiftsimio.py on `snapshot` with `args`; asserts that
/// every check passed and returns what it printed (None: skipped, no
/// swiftsimio).
fn check(snapshot: &Path, args: &[&str]) -> Option<String> {
    let required = std::env::var("SIMD_SPH_REQUIRE_SWIFTSIMIO").is_ok_and(|v| v == "1");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/check_swiftsimio.py");
    let py = python();
    let out = Command::new(&py)
        .arg(&script)
        .arg(snapshot)
        .args(args)
        .output();
    // The script exits 2 when it cannot import swiftsimio.
    let missing = match &out {
        Err(_) => true,
        Ok(o) => o.status.code() == Some(2),
    };
    if missing {
        assert!(
            !required,
            "SIMD_SPH_REQUIRE_SWIFTSIMIO=1 but {} cannot import swiftsimio \
             (run .ci/install-swiftsimio.sh): {out:?}",
            py.display()
        );
        eprintln!(
            "skipping the swiftsimio check: no swiftsimio for {}",
            py.display()
        );
        return None;
    }
    let out = out.unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    // The figures, for `cargo test -- --nocapture`.
    eprintln!("{stdout}");
    assert!(
        out.status.success(),
        "check_swiftsimio.py failed on {}:\n{stdout}\n{}",
        snapshot.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    Some(stdout)
}

/// `simd-sph run RUN --snap-format csv,hdf5` in a fresh directory, then,
/// with `render` options, `simd-sph render` of its final.hdf5 (from the
/// HDF5 file, so that our reader's shift and h conversion are in the
/// comparison too) with the grid as CSV. Returns the directory.
fn run_and_render(name: &str, run: &str, render: Option<&str>) -> PathBuf {
    let d = dir(name);
    let mut args: Vec<&str> = run.split_whitespace().collect();
    args.extend(["--snap-format", "csv,hdf5", "--out", s(&d)]);
    ok(&args);
    if let Some(render) = render {
        let (snap, png, grid) = (d.join("final.hdf5"), d.join("map.png"), d.join("grid.csv"));
        let mut args = vec!["render", s(&snap), "--out", s(&png), "--grid-out", s(&grid)];
        args.extend(render.split_whitespace());
        ok(&args);
    }
    d
}

#[test]
fn swiftsimio_projects_a_2d_sedov_snapshot() {
    let d = run_and_render(
        "swiftsimio2",
        "run sedov --n 32 --t-end 0.01",
        Some("--res 128"),
    );
    let exact = simd_sph::exact::sedov::Sedov::new(2, 5.0 / 3.0, 1.0, 1.0)
        .unwrap()
        .shock_radius(0.01)
        .unwrap()
        .to_string();
    let (csv, grid) = (d.join("final.csv"), d.join("grid.csv"));
    let args = [
        "--csv",
        s(&csv),
        "--ring",
        &exact,
        "--render",
        s(&grid),
        "--res",
        "128",
    ];
    let Some(out) = check(&d.join("final.hdf5"), &args) else {
        return;
    };
    for what in [
        "holds the total mass",
        "shock ring",
        "agree to a few percent",
    ] {
        assert!(out.contains(what), "{what}: {out}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn swiftsimio_loads_a_1d_sod_snapshot() {
    let d = run_and_render("swiftsimio1", "run sod --n 100", None);
    if check(&d.join("final.hdf5"), &["--csv", s(&d.join("final.csv"))]).is_some() {
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn swiftsimio_slices_and_projects_a_3d_sedov_snapshot() {
    // Wendland C2 and SI units: the file's kernel gamma and Units change,
    // and swiftsimio must still get h and the units right.
    let d = run_and_render(
        "swiftsimio3",
        "run sedov --dim 3 --n 16 --t-end 0.01 --kernel wendland-c2 --units si",
        Some("--project --res 64"),
    );
    let (csv, grid) = (d.join("final.csv"), d.join("grid.csv"));
    let args = ["--csv", s(&csv), "--render", s(&grid), "--res", "64"];
    let Some(out) = check(&d.join("final.hdf5"), &args) else {
        return;
    };
    assert!(out.contains("slice_gas map finite"), "{out}");
    assert!(out.contains("units L = 1.0 m"), "{out}");
    let _ = std::fs::remove_dir_all(&d);
}
