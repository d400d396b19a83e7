//! Regenerates `capi/include/simd_sph.h` from the crate's source with
//! cbindgen: `cargo run -p simd-sph-capi --example write_header`.

#[path = "../tests/support/header.rs"]
mod header;

fn main() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let path = std::path::Path::new(dir).join("include/simd_sph.h");
    std::fs::write(&path, header::generate(dir)).expect("writing the header");
    println!("wrote {}", path.display());
}
