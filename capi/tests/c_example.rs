//! The C example `examples/c/sedov.c`, compiled with the system C compiler
//! (`$CC`, else `cc`) against this crate's static library and run: a 2D
//! Sedov blast set up from the program's own arrays must put the shock
//! within 3% of the exact radius, and bad input must give the documented
//! status and message (the program checks those and exits non-zero).

use std::path::{Path, PathBuf};
use std::process::Command;

/// The profile directory this test runs from (`target/release`): the test
/// binary is `target/release/deps/c_example-HASH`.
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test's own path");
    exe.parent()
        .and_then(Path::parent)
        .expect("the test binary lives in <target>/<profile>/deps")
        .to_path_buf()
}

/// The static library. Cargo compiles this crate's library for its
/// integration tests with all its crate types, so the staticlib of the very
/// code under test is in `<target>/<profile>/deps` (cargo does not copy it
/// up to `<target>/<profile>` in a test run). Run outside cargo, or if that
/// ever changes, the library is built with this test's profile and target
/// dir.
fn static_library() -> PathBuf {
    let profile = profile_dir();
    let fresh = profile.join("deps/libsimd_sph_c.a");
    if fresh.exists() {
        return fresh;
    }
    let target_dir = profile.parent().expect("<target>/<profile>");
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let mut build = Command::new(cargo);
    build
        .current_dir(&workspace)
        .args(["build", "-p", "simd-sph-capi", "--lib", "--target-dir"])
        .arg(target_dir);
    match profile.file_name().and_then(|n| n.to_str()) {
        Some("debug") => {}
        Some("release") => {
            build.arg("--release");
        }
        Some(other) => {
            build.args(["--profile", other]);
        }
        None => panic!("no profile directory above {}", profile.display()),
    }
    let status = build.status().expect("running cargo build");
    assert!(status.success(), "cargo build -p simd-sph-capi failed");
    let lib = profile.join("libsimd_sph_c.a");
    assert!(lib.exists(), "{} was not built", lib.display());
    lib
}

#[test]
fn sedov_from_c_finds_the_shock_within_three_percent() {
    let lib = static_library();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let exe = profile_dir().join("sedov-c-example");
    // $CC may carry words of its own ("ccache gcc", "gcc -m64").
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".to_string());
    let mut words = cc.split_whitespace();
    let compile = Command::new(words.next().unwrap_or("cc"))
        .args(words)
        .args([
            "-O2",
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-pedantic",
            "-Werror",
        ])
        .arg("-I")
        .arg(root.join("capi/include"))
        .arg("-o")
        .arg(&exe)
        .arg(root.join("examples/c/sedov.c"))
        .arg(&lib)
        .args(["-lm", "-lpthread", "-ldl"])
        .output()
        .unwrap_or_else(|e| panic!("running the C compiler {cc:?}: {e}"));
    assert!(
        compile.status.success(),
        "{cc} failed on examples/c/sedov.c:\n{}",
        String::from_utf8_lossy(&compile.stderr)
    );

    let run = Command::new(&exe).output().expect("running the C example");
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    println!("{stdout}");
    assert!(
        run.status.success(),
        "the C example failed ({}):\n{stdout}\n{stderr}",
        run.status
    );
    // "shock radius 0.36321 exact 0.36486 error -0.45%"
    let line = stdout
        .lines()
        .find(|l| l.starts_with("shock radius"))
        .unwrap_or_else(|| panic!("no shock radius printed:\n{stdout}"));
    let words: Vec<&str> = line.split_whitespace().collect();
    let measured: f64 = words[2].parse().expect("the measured radius");
    let exact: f64 = words[4].parse().expect("the exact radius");
    let error = measured / exact - 1.0;
    assert!(
        error.abs() <= 0.03,
        "shock radius {measured} vs exact {exact}: {:+.2}%",
        100.0 * error
    );
    assert!(
        stdout.contains("negative mass at particle 7: status 2"),
        "the bad-input check did not report SIMD_SPH_ERROR_INPUT:\n{stdout}"
    );
}
