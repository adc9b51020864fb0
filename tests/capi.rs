//! The C ABI from the outside: the checked-in header matches the code (pinned cbindgen), and
//! the C++ examples, built against an installed prefix by CMake and by pkg-config, render the
//! same pixels as the command line, with no leaks or invalid accesses under valgrind.
//!
//! The example tests need the release libraries (`cargo build --release`), `cmake`, `g++`,
//! `pkg-config` and `valgrind`; they build the release artifacts themselves when missing.

use std::path::{Path, PathBuf};
use std::process::Command;

const MANIFEST_DIR: &str = env!("CARGO_MANIFEST_DIR");

/// The header cbindgen generates from the sources now.
fn generated_header() -> String {
    let root = Path::new(MANIFEST_DIR);
    let config = cbindgen::Config::from_file(root.join("cbindgen.toml"))
        .unwrap_or_else(|e| panic!("reading cbindgen.toml: {e}"));
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(root.join("src/capi/mod.rs"))
        .generate()
        .unwrap_or_else(|e| panic!("cbindgen could not generate the header: {e}"));
    let mut out = Vec::new();
    bindings.write(&mut out);
    String::from_utf8(out).expect("cbindgen writes UTF-8")
}

#[test]
fn header_matches_the_code() {
    let path = Path::new(MANIFEST_DIR).join("include/restir.h");
    let now = generated_header();
    if std::env::var_os("RESTIR_UPDATE_HEADER").is_some() {
        std::fs::write(&path, &now).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        return;
    }
    let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
    if checked_in != now {
        let first = checked_in
            .lines()
            .zip(now.lines())
            .position(|(a, b)| a != b)
            .unwrap_or_else(|| checked_in.lines().count().min(now.lines().count()));
        panic!(
            "include/restir.h is out of date with src/capi (first difference at line {}: \
             checked in `{}`, generated `{}`); regenerate it with \
             `RESTIR_UPDATE_HEADER=1 cargo test --test capi header` and commit it",
            first + 1,
            checked_in.lines().nth(first).unwrap_or("<end of file>"),
            now.lines().nth(first).unwrap_or("<end of file>"),
        );
    }
}
