//! The command line as a user meets it: bad input gives one error line and exit code 2, never
//! a panic; a small render writes its files and summary.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn restir(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_restir"))
        .args(args)
        .output()
        .expect("running restir")
}

fn data(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
        .display()
        .to_string()
}

fn out_dir(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(test);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Exit code 2, exactly one line on stderr starting `error:` and containing each of `needles`,
/// and no panic.
fn assert_one_line_error(out: &Output, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "exit code; stderr: {stderr}");
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| !l.starts_with("warning:"))
        .collect();
    assert_eq!(lines.len(), 1, "one error line expected, got: {stderr}");
    assert!(lines[0].starts_with("error: "), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for n in needles {
        assert!(
            lines[0].contains(n),
            "error line should mention `{n}`: {}",
            lines[0]
        );
    }
}

#[test]
fn bad_scenes_give_one_error_line_and_exit_2() {
    let dir = out_dir("bad_scenes");
    let out = dir.join("x.exr").display().to_string();
    let cases: [(&str, &[&str]); 6] = [
        ("bad/truncated.glb", &["truncated.glb", "truncated"]),
        (
            "bad/accessor_out_of_range.gltf",
            &["accessor_out_of_range.gltf", "accessor 0"],
        ),
        (
            "bad/missing_texture.gltf",
            &["missing_texture.gltf", "missing_wood.png"],
        ),
        (
            "bad/nan_vertices.gltf",
            &["nan_vertices.gltf", "non-finite"],
        ),
        (
            "bad/zero_area_emitter.gltf",
            &["zero_area_emitter.gltf", "zero area"],
        ),
        (
            "bad/negative_alpha_cutoff.gltf",
            &["negative_alpha_cutoff.gltf", "alphaCutoff", "-0.5"],
        ),
    ];
    for (file, needles) in cases {
        let path = data(file);
        let r = restir(&[
            "render", &path, "-o", &out, "--width", "8", "--height", "8", "--spp", "1",
        ]);
        assert_one_line_error(&r, needles);
        let i = restir(&["info", &path]);
        assert_one_line_error(&i, needles);
    }
}

#[test]
fn missing_file_and_absurd_sizes_are_errors() {
    let dir = out_dir("bad_args");
    let out = dir.join("x.exr").display().to_string();
    let r = restir(&["render", "no/such/scene.glb", "-o", &out]);
    assert_one_line_error(&r, &["no/such/scene.glb"]);
    let r = restir(&["render", "-o", &out, "--width", "100000000"]);
    assert_one_line_error(&r, &["--width", "100000000"]);
    let r = restir(&["render", "-o", &out, "--height", "0"]);
    assert_one_line_error(&r, &["--height"]);
    let r = restir(&["render", "-o", &out, "--spp", "0"]);
    assert_one_line_error(&r, &["--spp"]);
    let r = restir(&["render", "-o", &out, "--time=-1"]);
    assert_one_line_error(&r, &["--time"]);
    let r = restir(&["render", "-o", &out, "--camera", "nope"]);
    assert_one_line_error(&r, &["nope"]);
    let r = restir(&["render", "-o", &out, "--aov", "albedo,bogus"]);
    assert_eq!(
        r.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(String::from_utf8_lossy(&r.stderr).contains("bogus"));
}

#[test]
fn restir_flags_without_restir_di_are_one_error_line() {
    let dir = out_dir("restir_flags");
    let out = dir.join("x.exr");
    let out_str = out.display().to_string();
    let _ = std::fs::remove_file(&out);
    let r = restir(&["render", "-o", &out_str, "--no-temporal"]);
    assert_one_line_error(
        &r,
        &["ReSTIR options need --integrator restir or restir-di"],
    );
    assert!(!out.exists(), "{} written despite the error", out.display());
    let r = restir(&["bench", "--bias-correction", "talbot", "-o", &out_str]);
    assert_one_line_error(&r, &["--bias-correction"]);
}

#[test]
fn default_scene_renders_exr_png_and_summary() {
    let dir = out_dir("default_scene");
    let exr = dir.join("default.exr");
    let r = restir(&[
        "render",
        "-o",
        exr.to_str().unwrap(),
        "--width",
        "32",
        "--height",
        "18",
        "--spp",
        "2",
        "--png",
        "--aov",
        "albedo,normal,depth",
    ]);
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(
        stdout.contains("32x18") && stdout.contains("rays/s"),
        "{stdout}"
    );
    let (w, h, rgb) = restir::film::read_exr_rgb(&exr).expect("EXR readable");
    assert_eq!((w, h), (32, 18));
    let mean: f64 = rgb
        .iter()
        .map(|p| (p[0] + p[1] + p[2]) as f64 / 3.0)
        .sum::<f64>()
        / rgb.len() as f64;
    assert!(
        mean > 0.01 && mean.is_finite(),
        "the default scene should be lit: mean {mean}"
    );
    assert!(dir.join("default.png").is_file());
    // Comparing against itself: zero error.
    let r2 = restir(&[
        "render",
        "-o",
        dir.join("again.exr").to_str().unwrap(),
        "--width",
        "32",
        "--height",
        "18",
        "--spp",
        "2",
        "--ref",
        exr.to_str().unwrap(),
    ]);
    let s2 = String::from_utf8_lossy(&r2.stdout);
    assert!(
        r2.status.success(),
        "{}",
        String::from_utf8_lossy(&r2.stderr)
    );
    assert!(
        s2.contains("RMSE 0.000000e0"),
        "same seed, same image: {s2}"
    );
}

#[test]
fn same_seed_same_image_for_any_thread_count() {
    let dir = out_dir("threads");
    let mut images = Vec::new();
    for t in ["1", "2", "3"] {
        let p = dir.join(format!("t{t}.exr"));
        let r = restir(&[
            "render",
            "-o",
            p.to_str().unwrap(),
            "--width",
            "24",
            "--height",
            "16",
            "--spp",
            "3",
            "--threads",
            t,
            "--seed",
            "9",
        ]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        images.push(restir::film::read_exr_rgb(&p).expect("EXR").2);
    }
    let bits = |v: &Vec<[f32; 3]>| {
        v.iter()
            .flat_map(|p| p.map(f32::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&images[0]), bits(&images[1]));
    assert_eq!(bits(&images[0]), bits(&images[2]));
}

/// The files of a folder (no subfolders) by name, with their bytes.
fn files_of(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.expect("folder entry").path())
        .filter(|p| p.is_file())
        .map(|p| {
            let name = p
                .file_name()
                .expect("file name")
                .to_string_lossy()
                .into_owned();
            let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            (name, bytes)
        })
        .collect()
}

#[test]
fn generate_test_scenes_writes_the_checked_in_files() {
    let dir = out_dir("generate_test_scenes");
    std::fs::remove_dir_all(&dir).expect("clearing the output folder");
    let r = restir(&[
        "generate",
        "--kind",
        "test-scenes",
        "--output",
        dir.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let written = files_of(&dir);
    let stdout = String::from_utf8_lossy(&r.stdout);
    let gltfs = written.keys().filter(|n| n.ends_with(".gltf")).count();
    assert!(gltfs > 0, "no .gltf written into {}", dir.display());
    assert_eq!(
        stdout.lines().count(),
        gltfs,
        "one line per scene expected: {stdout}"
    );
    // Every scene file checked in (the README aside) is written, byte for byte, and no other.
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut checked_in = files_of(&scenes);
    checked_in.remove("README.md");
    let fix = "rewrite them with `restir generate --kind test-scenes --output scenes/`";
    assert_eq!(
        written.keys().collect::<Vec<_>>(),
        checked_in.keys().collect::<Vec<_>>(),
        "the files written differ from those checked in under scenes/; {fix}"
    );
    for (name, bytes) in &written {
        assert!(
            checked_in[name] == *bytes,
            "scenes/{name} differs from what the generator writes now; {fix}"
        );
    }
    // A file where the folder should be: one error line naming it.
    let file = dir.join("cornell_box.gltf");
    let r = restir(&[
        "generate",
        "--kind",
        "test-scenes",
        "--output",
        file.to_str().unwrap(),
    ]);
    assert_one_line_error(&r, &["cornell_box.gltf"]);
}

/// `restir info` reports the alpha materials of a scene, and such a scene renders.
#[test]
fn info_reports_alpha_materials() {
    let dir = out_dir("alpha_info");
    let scene = dir.join("leaves.gltf");
    // Two triangles, one MASK (cutoff 0.3) and one BLEND material, and an emitter.
    let json = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,1,2]}],
        "nodes":[{"mesh":0},{"mesh":1},{"mesh":2,"translation":[0,0,2]}],
        "meshes":[{"name":"Leaf","primitives":[{"attributes":{"POSITION":0},"material":0}]},
                  {"name":"Glass","primitives":[{"attributes":{"POSITION":0},"material":1}]},
                  {"name":"Lamp","primitives":[{"attributes":{"POSITION":0},"material":2}]}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3",
                      "min":[0,0,0],"max":[1,1,0]}],
        "bufferViews":[{"buffer":0,"byteLength":36}],
        "buffers":[{"byteLength":36,
          "uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA"}],
        "materials":[
          {"name":"leaf","alphaMode":"MASK","alphaCutoff":0.3,
           "pbrMetallicRoughness":{"baseColorFactor":[0.2,0.6,0.1,0.5]}},
          {"name":"glass","alphaMode":"BLEND",
           "pbrMetallicRoughness":{"baseColorFactor":[1,1,1,0.25]}},
          {"name":"lamp","emissiveFactor":[1,1,1],"doubleSided":true}]}"#;
    std::fs::write(&scene, json).expect("write the scene");
    let path = scene.display().to_string();
    let info = restir(&["info", &path]);
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(
        info.status.success(),
        "{}",
        String::from_utf8_lossy(&info.stderr)
    );
    let line = "alpha materials: 2 (mask 1, blend 1): \"leaf\" mask 0.3, \"glass\" blend";
    assert!(
        text.lines().any(|l| l == line),
        "expected {line:?} in:\n{text}"
    );
    assert!(text.contains("problems: none"), "{text}");
    let out = dir.join("leaves.exr").display().to_string();
    let r = restir(&[
        "render", &path, "-o", &out, "--width", "8", "--height", "8", "--spp", "2",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
}

/// A flat Radiance `.hdr` of `w × h` pixels of one RGBE value.
fn hdr_file(path: &Path, w: usize, h: usize, pixel: [u8; 4]) {
    let mut bytes = format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n").into_bytes();
    for _ in 0..w * h {
        bytes.extend(pixel);
    }
    std::fs::write(path, bytes).expect("write the map");
}

#[test]
fn env_and_background_render_and_bad_ones_are_errors() {
    let dir = out_dir("environment");
    let out = dir.join("x.exr").display().to_string();
    let map = dir.join("sky.hdr");
    hdr_file(&map, 8, 4, [128, 128, 128, 129]);
    let map = map.display().to_string();
    let small = ["--width", "8", "--height", "8", "--spp", "1"];
    let run = |extra: &[&str]| {
        let mut args = vec!["render", "-o", out.as_str()];
        args.extend(small);
        args.extend(extra);
        restir(&args)
    };
    for extra in [
        vec!["--background", "0.5,0.4,0.3"],
        vec![
            "--env",
            map.as_str(),
            "--env-strength",
            "2",
            "--env-rotate",
            "30",
        ],
        vec!["--env", map.as_str(), "--integrator", "restir"],
    ] {
        let r = run(&extra);
        assert!(
            r.status.success(),
            "{extra:?}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
    }
    // Bad files: one error line naming the file.
    let truncated = dir.join("truncated.hdr");
    let mut bytes = std::fs::read(&map).expect("map");
    bytes.truncate(bytes.len() - 10);
    std::fs::write(&truncated, bytes).expect("write");
    let truncated = truncated.display().to_string();
    assert_one_line_error(
        &run(&["--env", &truncated]),
        &["truncated.hdr", "truncated"],
    );
    assert_one_line_error(&run(&["--env", "no/such/sky.exr"]), &["no/such/sky.exr"]);
    // Settings: one error line.
    assert_one_line_error(
        &run(&["--env", &map, "--env-strength=-1"]),
        &["--env-strength", "-1"],
    );
    assert_one_line_error(
        &run(&["--env", &map, "--env-rotate", "inf"]),
        &["--env-rotate"],
    );
    assert_one_line_error(&run(&["--env-strength", "2"]), &["--env-strength", "--env"]);
    // Conflicts and malformed colours: rejected by the parser with exit code 2.
    for (extra, needle) in [
        (
            vec!["--env", map.as_str(), "--background", "1,1,1"],
            "--background",
        ),
        (vec!["--background", "1,2"], "R,G,B"),
        (vec!["--background", "1,nan,1"], "finite"),
        (vec!["--background", "1,-1,1"], "finite"),
    ] {
        let r = run(&extra);
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{extra:?}: {stderr}");
        assert!(stderr.contains(needle), "{extra:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

/// The threshold of fixed GI sample points is typed by hand in the CLI help, the README and the
/// C header: each states the value the code uses.
#[test]
fn the_fixed_sample_threshold_is_stated_as_the_code_has_it() {
    let alpha = restir::integrators::restir_gi::FIXED_MAX_ALPHA;
    let stated = format!("GGX α below {alpha}");
    let help = restir(&["render", "--help"]);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let read = |f: &str| std::fs::read_to_string(root.join(f)).expect("a file of the repository");
    for (what, text) in [
        (
            "restir render --help",
            String::from_utf8_lossy(&help.stdout).into_owned(),
        ),
        ("README.md", read("README.md")),
        ("include/restir.h", read("include/restir.h")),
    ] {
        assert!(text.contains(&stated), "{what} does not say \"{stated}\"");
    }
}
