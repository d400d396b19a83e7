//! The committed header is the one cbindgen makes from the source.

#[path = "support/header.rs"]
mod header;

#[test]
fn committed_header_is_current() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let path = std::path::Path::new(dir).join("include/simd_sph.h");
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    let fresh = header::generate(dir);
    if committed != fresh {
        let line = committed
            .lines()
            .zip(fresh.lines())
            .position(|(a, b)| a != b)
            .unwrap_or_else(|| committed.lines().count().min(fresh.lines().count()))
            + 1;
        panic!(
            "{} is out of date (first difference at line {line}): run \
             `cargo run -p simd-sph-capi --example write_header` and commit it",
            path.display()
        );
    }
}
