//! Every scene in `scenes/` with a reference in `scenes/ref/` is rendered at low sample count and
//! diffed against its reference with `oiiotool --diff` (Debian's openimageio-tools).
//!
//! Thresholds come from the noise itself: two renders with different seeds, A and B, give
//! σ̂ = RMS(A − B)/√2, the per-pixel noise of one render. Against a reference with 64× the
//! samples, RMS(A − ref) ≈ σ̂·√(1 + 1/64) ≈ 1.01 σ̂ when unbiased, so we require
//! RMS(A − ref) < 1.2 σ̂ (a bias adds in quadrature: this fails for a bias of ≈ 0.65 σ̂ per
//! pixel), and `oiiotool --fail 5σ̂ --failpercent 3`: at most 3% of pixels further than 5 σ̂
//! from the reference. A Gaussian would put 6e-5% there, but Monte Carlo noise is heavy-tailed
//! and σ̂ is an image-wide figure while noise varies from pixel to pixel: the glossy scene's
//! fireflies put 1.4% of its pixels beyond 5 σ̂ with an unbiased renderer.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Size and samples of the references (scenes/ref/README.md records the commands).
const WIDTH: &str = "64";
const HEIGHT: &str = "48";
const TEST_SPP: &str = "64";

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn render(scene: &Path, out: &Path, seed: &str) {
    let r = Command::new(env!("CARGO_BIN_EXE_restir"))
        .args([
            "render",
            scene.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .args([
            "--width", WIDTH, "--height", HEIGHT, "--spp", TEST_SPP, "--seed", seed,
        ])
        .output()
        .expect("running restir");
    assert!(
        r.status.success(),
        "{}: {}",
        scene.display(),
        String::from_utf8_lossy(&r.stderr)
    );
}

/// The "RMS error" oiiotool prints for `a --diff b` with the given failure thresholds, and
/// whether oiiotool judged it a pass.
fn oiiotool_diff(a: &Path, b: &Path, fail: f64) -> (f64, bool, String) {
    let out = Command::new("oiiotool")
        .arg(a)
        .arg(b)
        .args(["--fail", &format!("{fail}"), "--failpercent", "3", "--diff"])
        .output()
        .expect("oiiotool (apt-get install openimageio-tools)");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let rms = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("RMS error = "))
        .and_then(|v| v.trim().parse::<f64>().ok())
        .unwrap_or_else(|| panic!("no RMS error in oiiotool output: {text}"));
    (rms, out.status.success(), text)
}

fn scenes_with_references() -> Vec<(PathBuf, PathBuf)> {
    let mut v = Vec::new();
    let refs = root().join("scenes/ref");
    for e in std::fs::read_dir(&refs).expect("scenes/ref") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|x| x == "exr") {
            let stem = p.file_stem().unwrap().to_str().unwrap().to_string();
            let scene = root().join("scenes").join(format!("{stem}.gltf"));
            assert!(
                scene.is_file(),
                "reference {} has no scene {}",
                p.display(),
                scene.display()
            );
            v.push((scene, p));
        }
    }
    v.sort();
    v
}

#[test]
fn every_scene_matches_its_reference() {
    let list = scenes_with_references();
    assert!(
        list.len() >= 6,
        "expected the six test scenes to have references, found {}",
        list.len()
    );
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("references");
    std::fs::create_dir_all(&dir).unwrap();
    let mut failures: Vec<String> = Vec::new();
    for (scene, reference) in list {
        let name = scene.file_stem().unwrap().to_str().unwrap();
        let a = dir.join(format!("{name}_a.exr"));
        let b = dir.join(format!("{name}_b.exr"));
        render(&scene, &a, "101");
        render(&scene, &b, "202");
        let (rms_ab, _, _) = oiiotool_diff(&a, &b, 1e30);
        let sigma = rms_ab / 2f64.sqrt();
        assert!(sigma > 0.0, "{name}: two seeds gave identical images");
        let (rms, pass, text) = oiiotool_diff(&a, &reference, 5.0 * sigma);
        eprintln!(
            "{name}: σ̂ {sigma:.5}, RMS vs reference {rms:.5} ({:.3} σ̂)",
            rms / sigma
        );
        if !pass {
            failures.push(format!(
                "{name}: more than 3% of pixels beyond 5σ̂ = {:.4}:\n{text}",
                5.0 * sigma
            ));
        }
        if rms >= 1.2 * sigma {
            failures.push(format!(
                "{name}: RMS vs reference {rms:.5} exceeds 1.2 σ̂ = {:.5} (noise alone gives ≈ 1.01 σ̂)",
                1.2 * sigma
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
