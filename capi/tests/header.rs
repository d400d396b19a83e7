//! The committed header is the one cbindgen makes from the source. With
//! `SIMD_SPH_WRITE_HEADER=1` the test writes that header instead: the way
//! to regenerate it (`SIMD_SPH_WRITE_HEADER=1 cargo test -p simd-sph-capi
//! --test header`). One program for both, so they make the same text (an
//! example beside it was one more cbindgen program to build for the tests).

use std::path::Path;

/// The text of `include/simd_sph.h` for the crate in `crate_dir`, as
/// cbindgen writes it from the source and `cbindgen.toml`.
fn generate(crate_dir: &str) -> String {
    let config = cbindgen::Config::from_file(Path::new(crate_dir).join("cbindgen.toml"))
        .expect("reading cbindgen.toml");
    let bindings = cbindgen::Builder::new()
        .with_crate(crate_dir)
        .with_config(config)
        .generate()
        .expect("cbindgen could not generate the header");
    let mut out = Vec::new();
    bindings.write(&mut out);
    String::from_utf8(out).expect("cbindgen wrote UTF-8")
}

#[test]
fn committed_header_is_current() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let path = Path::new(dir).join("include/simd_sph.h");
    let fresh = generate(dir);
    if std::env::var_os("SIMD_SPH_WRITE_HEADER").is_some() {
        std::fs::write(&path, &fresh).expect("writing the header");
        println!("wrote {}", path.display());
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed != fresh {
        let line = committed
            .lines()
            .zip(fresh.lines())
            .position(|(a, b)| a != b)
            .unwrap_or_else(|| committed.lines().count().min(fresh.lines().count()))
            + 1;
        panic!(
            "{} is out of date (first difference at line {line}): run \
             `SIMD_SPH_WRITE_HEADER=1 cargo test -p simd-sph-capi --test header` \
             and commit it",
            path.display()
        );
    }
}
