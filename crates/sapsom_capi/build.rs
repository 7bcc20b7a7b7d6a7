//! Generates the C header from the crate's `extern "C"` surface into
//! `OUT_DIR/sapsom.h`; `tests/header.rs` holds `include/sapsom.h` to it.

fn main() {
    let crate_dir = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it");
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it"));
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=cbindgen.toml");
    let config = cbindgen::Config::from_file(format!("{crate_dir}/cbindgen.toml"))
        .expect("crates/sapsom_capi/cbindgen.toml is valid");
    cbindgen::Builder::new()
        .with_crate(&crate_dir)
        .with_config(config)
        .generate()
        .expect("the C surface can be expressed in C")
        .write_to_file(out.join("sapsom.h"));
}
