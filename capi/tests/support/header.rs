//! The header as cbindgen writes it from the crate's source and
//! `cbindgen.toml`; shared by `examples/write_header.rs` and
//! `tests/header.rs`, so both make the same text.

use std::path::Path;

/// The text of `include/simd_sph.h` for the crate in `crate_dir`.
pub fn generate(crate_dir: &str) -> String {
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
