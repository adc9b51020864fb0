//! Finds the system Embree (4 preferred, else 3), tells rustc which one with `cfg(embree4)` or
//! `cfg(embree3)`, links it, and runs bindgen over `wrapper.h`.
//!
//! Search order: `EMBREE_DIR` (a prefix with `include/embree{4,3}/rtcore.h` and `lib/`), then
//! pkg-config `embree4`, then `/usr/include/embree4`, then `/usr/include/embree3` (Debian 12's
//! libembree-dev 3.13 ships no pkg-config file).

use std::env;
use std::path::{Path, PathBuf};
use std::process::Command;

struct Found {
    major: u32,
    include_dirs: Vec<PathBuf>,
    lib_dirs: Vec<PathBuf>,
}

fn from_prefix(prefix: &Path) -> Option<Found> {
    for major in [4, 3] {
        let inc = prefix.join("include");
        if inc.join(format!("embree{major}/rtcore.h")).is_file() {
            let lib_dirs = [
                "lib",
                "lib64",
                "lib/x86_64-linux-gnu",
                "lib/aarch64-linux-gnu",
            ]
            .iter()
            .map(|d| prefix.join(d))
            .filter(|d| d.is_dir())
            .collect();
            return Some(Found {
                major,
                include_dirs: vec![inc],
                lib_dirs,
            });
        }
    }
    None
}

fn from_pkg_config() -> Option<Found> {
    let out = Command::new("pkg-config")
        .args(["--cflags-only-I", "--libs-only-L", "embree4"])
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut found = Found {
        major: 4,
        include_dirs: Vec::new(),
        lib_dirs: Vec::new(),
    };
    for tok in text.split_whitespace() {
        if let Some(p) = tok.strip_prefix("-I") {
            // pkg-config may name `.../include` or `.../include/embree4`.
            let p = PathBuf::from(p);
            let p = if p.ends_with("embree4") {
                p.parent().map(Path::to_path_buf).unwrap_or(p)
            } else {
                p
            };
            found.include_dirs.push(p);
        } else if let Some(p) = tok.strip_prefix("-L") {
            found.lib_dirs.push(PathBuf::from(p));
        }
    }
    Some(found)
}

fn find() -> Option<Found> {
    println!("cargo:rerun-if-env-changed=EMBREE_DIR");
    if let Some(dir) = env::var_os("EMBREE_DIR") {
        let found = from_prefix(Path::new(&dir));
        if found.is_none() {
            println!(
                "cargo:warning=EMBREE_DIR={} has no include/embree4/rtcore.h or include/embree3/rtcore.h",
                Path::new(&dir).display()
            );
        }
        return found;
    }
    from_pkg_config().or_else(|| from_prefix(Path::new("/usr")))
}

fn main() {
    println!("cargo:rerun-if-changed=wrapper.h");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo::rustc-check-cfg=cfg(embree4)");
    println!("cargo::rustc-check-cfg=cfg(embree3)");

    let Some(found) = find() else {
        eprintln!(
            "error: Embree not found. Install it with `apt-get install libembree-dev` \
             (Embree 3 on Debian 12, Embree 4 on Debian 13) or set EMBREE_DIR to its prefix."
        );
        std::process::exit(1);
    };

    println!("cargo:rustc-cfg=embree{}", found.major);
    for d in &found.lib_dirs {
        println!("cargo:rustc-link-search=native={}", d.display());
    }
    println!("cargo:rustc-link-lib=dylib=embree{}", found.major);
    // The C ABI's shared library carries a SONAME so that installs can version it.
    println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,librestir.so.0");

    let mut builder = bindgen::Builder::default()
        .header("wrapper.h")
        .allowlist_function("rtc.*")
        .allowlist_type("RTC.*")
        .allowlist_var("RTC.*")
        .derive_default(true)
        .layout_tests(false)
        .generate_comments(false)
        .prepend_enum_name(false);
    if found.major == 4 {
        builder = builder.clang_arg("-DRESTIR_EMBREE4");
    }
    for d in &found.include_dirs {
        builder = builder.clang_arg(format!("-I{}", d.display()));
    }
    let bindings = match builder.generate() {
        Ok(b) => b,
        Err(e) => {
            eprintln!(
                "error: bindgen could not read Embree {}'s rtcore.h ({e}); is libclang-dev installed?",
                found.major
            );
            std::process::exit(1);
        }
    };
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("embree_sys.rs");
    bindings
        .write_to_file(&out)
        .expect("writing the Embree bindings to OUT_DIR");
}
