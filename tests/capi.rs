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

/// Runs `cmd`, panicking with its output when it fails; returns its stdout.
fn run(cmd: &mut Command) -> String {
    let shown = format!("{cmd:?}");
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {shown}: {e}"));
    if !out.status.success() {
        panic!(
            "{shown} failed ({}):\n--- stdout\n{}\n--- stderr\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `restir render SCENE -o OUT` at 32x24 with `spp` samples, seed `seed` and `flags`.
fn cli_render(scene: &Path, out: &Path, spp: u32, seed: u32, flags: &[&str]) -> String {
    run(Command::new(env!("CARGO_BIN_EXE_restir"))
        .arg("render")
        .arg(scene)
        .arg("-o")
        .arg(out)
        .args(["--width", "32", "--height", "24"])
        .args(["--spp", &spp.to_string(), "--seed", &seed.to_string()])
        .args(flags))
}

/// The cargo target directory this test runs from (`<target>/<profile>/deps/capi-*`).
fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test knows its path");
    exe.ancestors()
        .nth(3)
        .expect("the test runs from <target>/<profile>/deps")
        .to_path_buf()
}

/// A fresh scratch directory for this test run.
fn scratch(name: &str) -> PathBuf {
    let dir = target_dir()
        .join("capi-tests")
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

/// The RGB pixels of an EXR file.
fn pixels(path: &Path) -> (u32, u32, Vec<[f32; 3]>) {
    restir::film::read_exr_rgb(path).unwrap_or_else(|e| panic!("{e}"))
}

fn assert_same_pixels(what: &str, a: &Path, b: &Path) {
    let (pa, pb) = (pixels(a), pixels(b));
    assert_eq!((pa.0, pa.1), (pb.0, pb.1), "{what}: sizes differ");
    let differing = pa.2.iter().zip(&pb.2).filter(|(x, y)| {
        x.iter()
            .zip(y.iter())
            .any(|(u, v)| u.to_bits() != v.to_bits())
    });
    let n = differing.count();
    assert_eq!(
        n,
        0,
        "{what}: expected bit-identical pixels in {} and {}, {n} of {} pixels differ",
        a.display(),
        b.display(),
        pa.2.len()
    );
    assert!(
        pa.2.iter().any(|p| p[0] > 0.0),
        "{what}: the image is black, the comparison would prove nothing"
    );
}

/// Runs `exe args` under valgrind, failing on any leak or invalid access; `run` names the log.
fn valgrind(dir: &Path, exe: &Path, args: &[&std::ffi::OsStr], run: u32) {
    let supp = Path::new(MANIFEST_DIR).join("cmake/valgrind.supp");
    let log = dir.join(format!(
        "valgrind-{}-{run}.log",
        exe.file_name().unwrap().to_string_lossy()
    ));
    let status = Command::new("valgrind")
        .arg("--error-exitcode=1")
        .arg("--leak-check=full")
        .arg("--show-leak-kinds=definite,indirect,possible")
        .arg("--errors-for-leak-kinds=definite,indirect,possible")
        .arg(format!("--suppressions={}", supp.display()))
        .arg(format!("--log-file={}", log.display()))
        .arg(exe)
        .args(args)
        .status()
        .unwrap_or_else(|e| panic!("cannot run valgrind: {e}"));
    let report = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(
        status.success(),
        "valgrind found errors or leaks in {}:\n{report}",
        exe.display()
    );
}

/// The scene of `examples/cpp/from_arrays.cpp`, built and rendered (32x24, 2 spp, seed 0)
/// through the C ABI from this process.
fn render_from_arrays_in_process(out: &Path) {
    use restir::capi::*;
    use std::ptr;
    let positions: [f32; 24] = [
        -1.0, 0.0, -1.0, 1.0, 0.0, -1.0, 1.0, 0.0, 1.0, -1.0, 0.0, 1.0, -0.25, 1.5, -0.25, 0.25,
        1.5, -0.25, 0.25, 1.5, 0.25, -0.25, 1.5, 0.25,
    ];
    let indices: [u32; 12] = [0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7];
    let material_indices: [u32; 4] = [0, 0, 1, 1];
    // Materials start from glTF's defaults, as in the C++ example.
    // SAFETY: a zeroed material is valid plain data, then filled by its init function.
    let default_material = unsafe {
        let mut m: restir_material = std::mem::zeroed();
        let size = std::mem::size_of_val(&m);
        assert_eq!(restir_material_init(&mut m, size), restir_result::RESTIR_OK);
        m
    };
    let materials = [
        restir_material {
            base_color: [0.8, 0.8, 0.8, 1.0],
            metallic: 0.0,
            roughness: 0.9,
            emissive: [0.0; 3],
            double_sided: 0,
            ..default_material
        },
        restir_material {
            base_color: [0.0, 0.0, 0.0, 1.0],
            metallic: 0.0,
            roughness: 1.0,
            emissive: [10.0, 9.0, 8.0],
            double_sided: 0,
            ..default_material
        },
    ];
    let spot = restir_punctual_light {
        kind: restir_light_kind::RESTIR_LIGHT_SPOT as u32,
        intensity: [2.0, 1.0, 0.5],
        position: [0.6, 1.0, 0.0],
        direction: [0.0, -1.0, 0.0],
        inner_cone_angle: 0.2,
        outer_cone_angle: 0.5,
        range: 0.0,
    };
    let camera = restir_camera {
        eye: [0.0, 2.0, 2.5],
        target: [0.0, 0.3, 0.0],
        up: [0.0, 1.0, 0.0],
        yfov: 0.9,
    };
    let desc = restir_scene_desc {
        struct_size: std::mem::size_of::<restir_scene_desc>() as u32,
        positions: positions.as_ptr(),
        vertex_count: 8,
        indices: indices.as_ptr(),
        triangle_count: 4,
        material_indices: material_indices.as_ptr(),
        materials: materials.as_ptr(),
        material_count: 2,
        lights: &spot,
        light_count: 1,
        camera: &camera,
        material_struct_size: std::mem::size_of::<restir_material>() as u32,
    };
    let path = std::ffi::CString::new(out.to_str().unwrap()).unwrap();
    // SAFETY: every pointer is live for the calls; handles are freed once.
    unsafe {
        let mut ctx = ptr::null_mut();
        assert_eq!(restir_context_new(&mut ctx), restir_result::RESTIR_OK);
        let mut scene = ptr::null_mut();
        assert_eq!(
            restir_scene_from_arrays(ctx, &desc, &mut scene),
            restir_result::RESTIR_OK
        );
        // The current way to fill the settings, as the C++ example does (the old-header program
        // uses restir_render_settings_default, of version 2): the same image.
        let mut settings: restir_render_settings = std::mem::zeroed();
        assert_eq!(
            restir_render_settings_init(&mut settings, std::mem::size_of_val(&settings)),
            restir_result::RESTIR_OK
        );
        settings.width = 32;
        settings.height = 24;
        settings.spp = 2;
        let r = restir_render_to_exr(ctx, scene, &settings, path.as_ptr(), None, ptr::null_mut());
        assert_eq!(r, restir_result::RESTIR_OK);
        restir_scene_free(scene);
        restir_context_free(ctx);
    }
}

/// Writes an 8 × 4 equirectangular EXR map whose texels all differ.
fn write_env_map(path: &Path) {
    let rgb: Vec<[f32; 3]> = (0..32)
        .map(|i| [0.2 + 0.1 * (i % 8) as f32, 0.3 + 0.2 * (i / 8) as f32, 0.5])
        .collect();
    let image = restir::film::Image::from_rgb(8, 4, &rgb).unwrap_or_else(|e| panic!("{e}"));
    restir::film::write_exr(&image, path).unwrap_or_else(|e| panic!("{e}"));
}

/// The environment light and the emitter sampling through the C ABI write the command line's
/// file byte for byte, render after render of one scene handle (each render sets the scene's
/// lights to its own settings), and each of them changes the image.
#[test]
fn environment_and_emitter_sampling_write_the_cli_file() {
    use restir::capi::*;
    use std::ffi::CString;
    use std::ptr;
    let dir = scratch("environment");
    // A textured emitter over a floor, open to the sky.
    let scene = dir.join("one_texel.gltf");
    run(Command::new(env!("CARGO_BIN_EXE_restir"))
        .args(["generate", "--kind", "one-texel-emitter", "-o"])
        .arg(&scene));
    let map = dir.join("sky.exr");
    write_env_map(&map);
    let map_arg = map.to_str().unwrap();
    let c_map = CString::new(map_arg).unwrap();
    let background = [0.25f32, 0.5, 1.0];
    type Change<'a> = Box<dyn Fn(&mut restir_render_settings) + 'a>;
    // (name, the CLI's flags, the same in the C settings); the default last, after the others
    // have changed the scene's lights.
    let cases: [(&str, Vec<&str>, Change); 4] = [
        (
            "env",
            vec![
                "--env",
                map_arg,
                "--env-strength",
                "0.5",
                "--env-rotate",
                "30",
            ],
            Box::new(|s| {
                s.env = c_map.as_ptr();
                s.env_strength = 0.5;
                s.env_rotate_degrees = 30.0;
            }),
        ),
        (
            "background",
            vec!["--background", "0.25,0.5,1"],
            Box::new(|s| s.background = background.as_ptr()),
        ),
        (
            "uniform",
            vec!["--emitter-sampling", "uniform"],
            Box::new(|s| {
                s.emitter_sampling = restir_emitter_sampling::RESTIR_EMITTER_SAMPLING_UNIFORM as u32
            }),
        ),
        ("default", vec![], Box::new(|_| {})),
    ];
    let c_scene = CString::new(scene.to_str().unwrap()).unwrap();
    let mut files = Vec::new();
    // SAFETY: every pointer is live for the calls; handles are freed once.
    unsafe {
        let mut ctx = ptr::null_mut();
        assert_eq!(restir_context_new(&mut ctx), restir_result::RESTIR_OK);
        let mut handle = ptr::null_mut();
        assert_eq!(
            restir_scene_load_file(ctx, c_scene.as_ptr(), &mut handle),
            restir_result::RESTIR_OK
        );
        for (name, flags, change) in &cases {
            let cli = dir.join(format!("{name}-cli.exr"));
            cli_render(&scene, &cli, 2, 5, flags);
            let mut settings: restir_render_settings = std::mem::zeroed();
            assert_eq!(
                restir_render_settings_init(&mut settings, std::mem::size_of_val(&settings)),
                restir_result::RESTIR_OK
            );
            (settings.width, settings.height, settings.spp, settings.seed) = (32, 24, 2, 5);
            change(&mut settings);
            let c_abi = dir.join(format!("{name}-c.exr"));
            let out = CString::new(c_abi.to_str().unwrap()).unwrap();
            let r =
                restir_render_to_exr(ctx, handle, &settings, out.as_ptr(), None, ptr::null_mut());
            let message = std::ffi::CStr::from_ptr(restir_context_last_error(ctx));
            assert_eq!(r, restir_result::RESTIR_OK, "{name}: {message:?}");
            assert_same_pixels(&format!("{name}: the C ABI vs the CLI"), &c_abi, &cli);
            let bytes = std::fs::read(&c_abi).unwrap();
            assert!(
                bytes == std::fs::read(&cli).unwrap(),
                "{name}: the C ABI and the CLI wrote different files"
            );
            files.push((*name, bytes));
        }
        restir_scene_free(handle);
        restir_context_free(ctx);
    }
    let default = &files.last().unwrap().1;
    for (name, bytes) in &files[..files.len() - 1] {
        assert!(bytes != default, "{name} renders the default image");
    }
    std::fs::remove_dir_all(&dir).unwrap_or_default();
}

/// The examples, installed and built both ways, render the CLI's image; misuse is caught;
/// valgrind finds nothing. One test so that the install and builds happen once.
#[test]
fn cpp_examples_build_both_ways_and_match_the_cli() {
    let root = Path::new(MANIFEST_DIR);
    let target = target_dir();
    let dir = scratch("examples");

    // Fresh release libraries (the install takes them from <target>/release).
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    run(Command::new(&cargo)
        .current_dir(root)
        .args(["build", "--release", "--lib", "--target-dir"])
        .arg(&target));

    let prefix = dir.join("prefix");
    run(Command::new("cmake")
        .arg(format!("-DPREFIX={}", prefix.display()))
        .arg(format!("-DTARGET_DIR={}", target.display()))
        .arg("-P")
        .arg(root.join("cmake/install.cmake")));
    for f in [
        "include/restir.h",
        "lib/librestir.a",
        "lib/librestir.so",
        "lib/pkgconfig/restir.pc",
        "lib/cmake/restir/restirConfig.cmake",
    ] {
        assert!(prefix.join(f).exists(), "the install lacks {f}");
    }
    let pc = std::fs::read_to_string(prefix.join("lib/pkgconfig/restir.pc")).unwrap();
    assert!(pc.contains(&format!("prefix={}", prefix.display())), "{pc}");
    assert!(pc.contains("Libs.private: -lembree"), "{pc}");

    // CMake: find_package(restir) with the imported target.
    let build = dir.join("build-cmake");
    run(Command::new("cmake")
        .arg("-S")
        .arg(root.join("examples/cpp"))
        .arg("-B")
        .arg(&build)
        .arg(format!("-DCMAKE_PREFIX_PATH={}", prefix.display()))
        .arg("-DCMAKE_BUILD_TYPE=Release"));
    run(Command::new("cmake").arg("--build").arg(&build));

    // pkg-config: g++ $(pkg-config --cflags --libs restir).
    let pkg = dir.join("build-pkgconfig");
    std::fs::create_dir_all(&pkg).unwrap();
    let flags = run(Command::new("pkg-config")
        .env("PKG_CONFIG_PATH", prefix.join("lib/pkgconfig"))
        .args(["--cflags", "--libs", "restir"]));
    for example in ["render_gltf", "from_arrays", "restir_options"] {
        run(Command::new("g++")
            .args(["-std=c++17", "-Wall", "-Wextra", "-Werror", "-o"])
            .arg(pkg.join(example))
            .arg(root.join(format!("examples/cpp/{example}.cpp")))
            .args(flags.split_whitespace())
            .arg(format!("-Wl,-rpath,{}", prefix.join("lib").display())));
    }

    // The CLI's image of the same scene, size, samples and seed.
    let scene = root.join("scenes/cornell_box.gltf");
    let cli = dir.join("cli.exr");
    cli_render(&scene, &cli, 2, 7, &[]);
    for (how, bin) in [("cmake", &build), ("pkg-config", &pkg)] {
        let out = dir.join(format!("render_gltf-{how}.exr"));
        run(Command::new(bin.join("render_gltf"))
            .arg(&scene)
            .arg(&out)
            .args(["32", "24", "2", "7"]));
        assert_same_pixels(&format!("render_gltf ({how}) vs the CLI"), &out, &cli);
    }

    // from_arrays, both builds, against the same arrays scene rendered in this process.
    let arrays_cmake = dir.join("from_arrays-cmake.exr");
    let arrays_pkg = dir.join("from_arrays-pkg-config.exr");
    let stdout = run(Command::new(build.join("from_arrays")).arg(&arrays_cmake));
    assert!(stdout.starts_with("mean radiance "), "{stdout}");
    run(Command::new(pkg.join("from_arrays")).arg(&arrays_pkg));
    assert_same_pixels(
        "from_arrays cmake vs pkg-config",
        &arrays_cmake,
        &arrays_pkg,
    );
    let arrays_rust = dir.join("from_arrays-rust.exr");
    render_from_arrays_in_process(&arrays_rust);
    assert_same_pixels(
        "from_arrays (C++) vs the same arrays from Rust",
        &arrays_cmake,
        &arrays_rust,
    );

    // A C program built against the header before the ReSTIR options, AOVs, statistics and
    // alpha materials (a verbatim copy) renders the same image against the current library.
    let fixtures = root.join("tests/data/capi");
    let old = pkg.join("old_header");
    run(Command::new("gcc")
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&old)
        .arg(fixtures.join("old_header.c"))
        .arg(format!("-I{}", fixtures.display()))
        .args(flags.split_whitespace())
        .arg(format!("-Wl,-rpath,{}", prefix.join("lib").display())));
    let arrays_old = dir.join("from_arrays-old-header.exr");
    run(Command::new(&old).arg(&arrays_old));
    assert_same_pixels(
        "the old-header program vs the same arrays from Rust",
        &arrays_old,
        &arrays_rust,
    );

    // ReSTIR options, AOVs and an environment map through the C ABI write the command line's
    // file, byte for byte (colour and every layer), and print statistics of the iterations
    // asked for.
    let env_map = dir.join("sky.exr");
    write_env_map(&env_map);
    let options_cli = dir.join("restir_options-cli.exr");
    let env_arg = env_map.to_str().unwrap();
    cli_render(
        &scene,
        &options_cli,
        4,
        3,
        &[
            "--integrator",
            "restir",
            "--max-depth",
            "4",
            "--candidates",
            "8",
            "--bsdf-candidates",
            "2",
            "--radius",
            "3",
            "--gi-spatial-samples",
            "3",
            "--gi-bias-correction",
            "talbot",
            "--aov",
            "albedo,normal,depth,m,w,gi.m",
            "--env-strength",
            "0.5",
            "--env-rotate",
            "30",
            "--env",
            env_arg,
        ],
    );
    let options_c = dir.join("restir_options-cmake.exr");
    let stdout = run(Command::new(build.join("restir_options"))
        .arg(&scene)
        .arg(&env_map)
        .arg(&options_c));
    assert!(
        stdout.starts_with(&format!("iterations 4 camera_samples {} ", 4 * 32 * 24)),
        "{stdout}"
    );
    assert!(stdout.contains(" cancelled 0 "), "{stdout}");
    for layer in [
        "color 3", "albedo 3", "normal 3", "depth 1", "m 1", "w 1", "gi.m 1",
    ] {
        assert!(
            stdout.contains(&format!("\nlayer {layer} ")),
            "no layer {layer}: {stdout}"
        );
    }
    assert_same_pixels("restir_options vs the CLI", &options_c, &options_cli);
    assert!(
        std::fs::read(&options_c).unwrap() == std::fs::read(&options_cli).unwrap(),
        "restir_options and the CLI wrote different files (the AOV layers differ)"
    );

    // Misuse from C++.
    let report = run(&mut Command::new(build.join("misuse")));
    assert!(report.ends_with("0 failure(s)\n"), "{report}");

    // No leaks, no invalid accesses (only Embree/TBB's one-time allocations suppressed).
    let vg = dir.join("valgrind");
    std::fs::create_dir_all(&vg).unwrap();
    valgrind(
        &vg,
        &build.join("render_gltf"),
        &[
            scene.as_os_str(),
            vg.join("render_gltf.exr").as_os_str(),
            "32".as_ref(),
            "24".as_ref(),
            "2".as_ref(),
            "7".as_ref(),
        ],
        0,
    );
    valgrind(
        &vg,
        &build.join("from_arrays"),
        &[vg.join("from_arrays.exr").as_os_str()],
        0,
    );
    valgrind(&vg, &old, &[vg.join("old_header.exr").as_os_str()], 0);
    valgrind(
        &vg,
        &build.join("restir_options"),
        &[
            scene.as_os_str(),
            env_map.as_os_str(),
            vg.join("restir_options.exr").as_os_str(),
        ],
        0,
    );
    // A render's threads are joined before it returns, and the context's when it is freed: no
    // thread is left winding down at exit, run after run (a leak seen once in four runs before).
    for run in 0..4 {
        valgrind(&vg, &build.join("misuse"), &[], run);
    }
    std::fs::remove_dir_all(&dir).unwrap_or_default();
}
