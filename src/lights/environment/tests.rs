//! Tests of the environment light: the mapping convention, the direction sampler against its
//! density (chi-square), the power, and the file readers' errors.

use super::*;
use crate::sampling::chi2::{SphereGrid, SIGNIFICANCE};
use crate::sampling::Rng;

/// A 16 × 8 map, black in a block of texels and otherwise varying by a factor of 50, so that
/// the sampler is far from uniform; `(map, is the texel black)`.
pub(crate) fn test_map() -> (Vec<Vec3>, impl Fn(usize) -> bool) {
    let (w, h) = (16usize, 8usize);
    let black = move |k: usize| {
        let (x, y) = (k % w, k / w);
        (3..6).contains(&x) && (2..5).contains(&y)
    };
    let texels = (0..w * h)
        .map(|k| {
            if black(k) {
                Vec3::ZERO
            } else {
                let (x, y) = (k % w, k / w);
                Vec3::new(
                    0.1 + (x % 5) as f32,
                    0.2 * (1 + y) as f32,
                    0.05 * (x + y) as f32,
                )
            }
        })
        .collect();
    (texels, black)
}

fn settings(rotate_degrees: f32) -> EnvironmentSettings {
    EnvironmentSettings {
        strength: 1.0,
        rotate_degrees,
    }
}

#[test]
fn the_mapping_is_cycles_equirectangular_in_gltf_axes() {
    let env = Environment::constant(Vec3::ONE).expect("environment");
    let close = |a: Vec2, b: Vec2| (a - b).abs().max_element() < 1e-5;
    // The map's centre looks along +X, u = 0.75 along +Z, u = 0.25 along −Z; the top row is +Y.
    assert!(close(env.uv_of(Vec3::X), Vec2::new(0.5, 0.5)));
    assert!(close(env.uv_of(Vec3::Z), Vec2::new(0.75, 0.5)));
    assert!(close(env.uv_of(Vec3::NEG_Z), Vec2::new(0.25, 0.5)));
    assert!(env.uv_of(Vec3::Y).y < 1e-6);
    assert!(env.uv_of(Vec3::NEG_Y).y > 1.0 - 1e-6);
    let u_back = env.uv_of(Vec3::NEG_X).x;
    assert!(!(1e-6..=1.0 - 1e-6).contains(&u_back), "−X at u = {u_back}");
    // Round trips.
    let mut rng = Rng::new(3, 1);
    let turned = Environment::new(1, 1, vec![Vec3::ONE], settings(37.0)).expect("environment");
    for _ in 0..1000 {
        let uv = rng
            .next_vec2()
            .clamp(Vec2::splat(1e-3), Vec2::splat(1.0 - 1e-3));
        for e in [&env, &turned] {
            let back = e.uv_of(e.direction_of(uv));
            assert!(
                close(back, uv) || (back.x - uv.x).abs() > 0.999,
                "{uv} -> {back}"
            );
        }
    }
    // Rotating by 90° about +Y turns the map's centre from +X to −Z.
    let quarter = Environment::new(1, 1, vec![Vec3::ONE], settings(90.0)).expect("environment");
    let centre = quarter.direction_of(Vec2::new(0.5, 0.5));
    assert!((centre - Vec3::NEG_Z).length() < 1e-5, "centre at {centre}");
}

#[test]
fn lookup_is_nearest_texel_and_strength_scales() {
    let texels = vec![
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(1.0, 1.0, 1.0),
    ];
    let env = Environment::new(
        2,
        2,
        texels.clone(),
        EnvironmentSettings {
            strength: 2.0,
            rotate_degrees: 0.0,
        },
    )
    .expect("environment");
    // Upper hemisphere: row 0; u < 0.5 (φ < 0, toward −Z): column 0.
    let up_back = Vec3::new(0.0, 0.5, -1.0);
    let up_front = Vec3::new(0.0, 0.5, 1.0);
    let down_front = Vec3::new(0.0, -0.5, 1.0);
    assert_eq!(env.radiance(up_back), 2.0 * texels[0]);
    assert_eq!(env.radiance(up_front), 2.0 * texels[1]);
    assert_eq!(env.radiance(down_front), 2.0 * texels[3]);
    assert_eq!(env.radiance(Vec3::ZERO), Vec3::ZERO);
}

/// Chi-square of the directions drawn from a non-uniform, partly black, rotated map against
/// `pdf_direction` (Šidák-corrected over the tests of this file at [`SIGNIFICANCE`]); the
/// density integrates to 1 over the sphere; black texels are never drawn. Negative control: the
/// same counts tested against a density missing the 1/sin θ of the Jacobian must fail.
#[test]
fn direction_sampler_matches_its_density() {
    let (texels, black) = test_map();
    // Texel edges (22.5° apart, turned by 45°) on the grid's lines (11.25° apart), so that the
    // integration of the density over the cells is exact up to quadrature of a smooth 1/sin θ.
    let env = Environment::new(16, 8, texels, settings(45.0)).expect("environment");
    let grid = SphereGrid::new(16, 32);
    let n = 400_000;
    let mut rng = Rng::new(41, 5);
    let mut draws = Vec::with_capacity(n);
    for _ in 0..n {
        let s = env.sample_direction(rng.next_vec2()).expect("a sample");
        assert!(s.pdf_solid_angle > 0.0 && luminance(s.radiance) > 0.0);
        assert_eq!(s.radiance, env.radiance(s.wi));
        assert!((s.pdf_solid_angle - env.pdf_direction(s.wi)).abs() <= 1e-6 * s.pdf_solid_angle);
        assert!(!black(env.texel(s.uv)), "drew a black texel at {}", s.uv);
        // The sphere grid measures θ from +z: test in a frame where the map's +Y is +z.
        draws.push(Vec3::new(s.wi.x, -s.wi.z, s.wi.y));
    }
    let to_world = |w: Vec3| Vec3::new(w.x, w.z, -w.y);
    let pdf = |w: Vec3| env.pdf_direction(to_world(w)) as f64;
    grid.test(n, |k| Some(draws[k]), pdf)
        .check(SIGNIFICANCE, 2)
        .expect("the direction sampler follows pdf_direction");
    // ∫ pdf dω = 1 (Gauss–Legendre over the grid's cells).
    let integral: f64 = grid.with_sub(8).expected_counts(1, pdf).iter().sum();
    assert!((integral - 1.0).abs() < 2e-3, "∫ pdf dω = {integral}");
    // The negative control: a density without the Jacobian's 1/sin θ (renormalised).
    let wrong = |w: Vec3| {
        let d = to_world(w);
        let sin_theta = (1.0 - d.y * d.y).max(0.0).sqrt() as f64;
        pdf(w) * sin_theta
    };
    let norm: f64 = grid.expected_counts(1, wrong).iter().sum();
    let outcome = grid.test(n, |k| Some(draws[k]), |w| wrong(w) / norm);
    assert!(
        outcome.check(SIGNIFICANCE, 2).is_err(),
        "a density without 1/sin θ was accepted"
    );
}

#[test]
fn power_is_pi_r_squared_times_the_luminance_integral() {
    let env = Environment::constant(Vec3::splat(2.0)).expect("environment");
    let four_pi = 4.0 * PI;
    assert!((env.luminance_integral() - 2.0 * four_pi).abs() < 1e-4);
    assert!((env.power(3.0) - PI * 9.0 * 2.0 * four_pi).abs() < 1e-2);
    // A map: the integral by texel solid angles equals a Monte Carlo estimate by the sampler.
    let (texels, _) = test_map();
    let env = Environment::new(16, 8, texels, settings(0.0)).expect("environment");
    let mut rng = Rng::new(9, 9);
    let n = 200_000;
    let (mut sum, mut sum2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let s = env.sample_direction(rng.next_vec2()).expect("a sample");
        let f = (luminance(s.radiance) / s.pdf_solid_angle) as f64;
        sum += f;
        sum2 += f * f;
    }
    let mean = sum / n as f64;
    let se = ((sum2 / n as f64 - mean * mean) / n as f64).sqrt();
    let exact = env.luminance_integral() as f64;
    assert!(
        (mean - exact).abs() < 4.0 * se,
        "∫ luminance dω: exact {exact}, Monte Carlo {mean} ± {se}"
    );
    // Black: no samples, no density, no power.
    let black = Environment::constant(Vec3::ZERO).expect("environment");
    assert!(black.sample_direction(Vec2::splat(0.5)).is_none());
    assert_eq!(black.pdf_direction(Vec3::X), 0.0);
    assert_eq!(black.power(1.0), 0.0);
}

#[test]
fn bad_texels_and_settings_are_errors() {
    let bad = |texels: Vec<Vec3>, s: EnvironmentSettings| {
        Environment::new(2, 1, texels, s)
            .expect_err("an error")
            .to_string()
    };
    let ok = vec![Vec3::ONE; 2];
    let e = bad(
        vec![Vec3::ONE, Vec3::new(0.0, f32::NAN, 0.0)],
        settings(0.0),
    );
    assert!(e.contains("texel (1, 0)") && e.contains("finite"), "{e}");
    let e = bad(vec![Vec3::new(-1.0, 0.0, 0.0), Vec3::ONE], settings(0.0));
    assert!(e.contains("texel (0, 0)"), "{e}");
    let e = bad(
        ok.clone(),
        EnvironmentSettings {
            strength: f32::INFINITY,
            rotate_degrees: 0.0,
        },
    );
    assert!(e.contains("strength"), "{e}");
    let e = bad(ok.clone(), settings(f32::NAN));
    assert!(e.contains("rotation"), "{e}");
    let e = bad(vec![Vec3::ONE; 3], settings(0.0));
    assert!(e.contains("3 texels"), "{e}");
    assert!(Environment::new(0, 1, vec![], settings(0.0)).is_err());
    assert!(Environment::constant(Vec3::new(1.0, -1.0, 1.0)).is_err());
}

/// A flat (uncompressed) `.hdr` file of `w × h` RGBE pixels.
fn flat_hdr(w: usize, h: usize, pixel: impl Fn(usize, usize) -> [u8; 4]) -> Vec<u8> {
    let mut out =
        format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\nEXPOSURE=1.0\n\n-Y {h} +X {w}\n").into_bytes();
    for y in 0..h {
        for x in 0..w {
            out.extend(pixel(x, y));
        }
    }
    out
}

/// The same pixels as an adaptive run-length encoded file (one run for component 0, literal
/// spans of at most 128 for the others).
fn rle_hdr(w: usize, h: usize, pixel: impl Fn(usize, usize) -> [u8; 4]) -> Vec<u8> {
    let mut out = format!("#?RGBE\n\n-Y {h} +X {w}\n").into_bytes();
    for y in 0..h {
        out.extend([2, 2, (w >> 8) as u8, (w & 0xff) as u8]);
        for c in 0..4 {
            let values: Vec<u8> = (0..w).map(|x| pixel(x, y)[c]).collect();
            let same = values.iter().all(|&v| v == values[0]);
            if same && c == 0 {
                let mut left = w;
                while left > 0 {
                    let run = left.min(127);
                    out.extend([128 + run as u8, values[0]]);
                    left -= run;
                }
            } else {
                for chunk in values.chunks(128) {
                    out.push(chunk.len() as u8);
                    out.extend(chunk);
                }
            }
        }
    }
    out
}

fn write(name: &str, bytes: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("restir-env-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, bytes).expect("write");
    path
}

#[test]
fn hdr_files_decode_flat_and_run_length_encoded() {
    let pixel = |x: usize, y: usize| [7, (x * 9) as u8, (y * 40) as u8, 128 + (x % 3) as u8];
    let (w, h) = (20, 3);
    for bytes in [flat_hdr(w, h, pixel), rle_hdr(w, h, pixel)] {
        let (dw, dh, texels) = rgbe::decode(&bytes).expect("decodes");
        assert_eq!((dw, dh), (w as u32, h as u32));
        for y in 0..h {
            for x in 0..w {
                let [r, g, b, e] = pixel(x, y);
                let f = 2f32.powi(e as i32 - 136);
                let want = Vec3::new(r as f32 + 0.5, g as f32 + 0.5, b as f32 + 0.5) * f;
                assert_eq!(texels[y * w + x], want, "pixel ({x}, {y})");
            }
        }
    }
    // An exponent of 0 is black.
    let (_, _, texels) = rgbe::decode(&flat_hdr(1, 1, |_, _| [200, 200, 200, 0])).unwrap();
    assert_eq!(texels[0], Vec3::ZERO);
    // Through the file reader, with strength.
    let path = write("map.hdr", &rle_hdr(w, h, pixel));
    let env = Environment::load(
        &path,
        EnvironmentSettings {
            strength: 3.0,
            rotate_degrees: 0.0,
        },
    )
    .expect("loads");
    assert_eq!(env.size(), (w as u32, h as u32));
}

#[test]
fn bad_hdr_files_are_errors_naming_the_problem() {
    let ok = flat_hdr(4, 2, |_, _| [1, 2, 3, 130]);
    let truncated = &ok[..ok.len() - 3];
    let mut rle = rle_hdr(16, 2, |x, _| [x as u8, 1, 2, 130]);
    rle.truncate(rle.len() - 5);
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("truncated.hdr", truncated.to_vec(), "truncated"),
        ("truncated_rle.hdr", rle, "truncated"),
        ("magic.hdr", b"P6\n4 2\n255\n".to_vec(), "#?"),
        (
            "absurd.hdr",
            b"#?RADIANCE\n\n-Y 100000 +X 100000\n".to_vec(),
            "at most",
        ),
        (
            "big.hdr",
            b"#?RADIANCE\n\n-Y 60000 +X 60000\n".to_vec(),
            "too large",
        ),
        ("empty.hdr", b"#?RADIANCE\n\n-Y 0 +X 4\n".to_vec(), "empty"),
        (
            "few_bytes.hdr",
            b"#?RADIANCE\n\n-Y 8192 +X 16384\n1234".to_vec(),
            "truncated",
        ),
        (
            "xyze.hdr",
            b"#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 1 +X 1\n0000".to_vec(),
            "FORMAT",
        ),
        (
            "flipped.hdr",
            b"#?RADIANCE\n\n+Y 1 +X 1\n0000".to_vec(),
            "orientation",
        ),
        (
            "no_resolution.hdr",
            b"#?RADIANCE\n\n".to_vec(),
            "truncated header",
        ),
        (
            "garbage.hdr",
            b"#?RADIANCE\n\nhello world\n".to_vec(),
            "resolution",
        ),
        (
            "old_rle.hdr",
            flat_hdr(2, 1, |x, _| [1, 1, 1, x as u8]),
            "old-style",
        ),
    ];
    for (name, bytes, needle) in cases {
        let path = write(name, &bytes);
        let e = Environment::load(&path, EnvironmentSettings::default())
            .expect_err(name)
            .to_string();
        assert!(
            e.contains(name) && e.contains(needle),
            "{name}: expected an error naming the file and `{needle}`, got {e:?}"
        );
    }
    for name in ["restir-env-missing.hdr", "restir-env-missing.exr"] {
        let missing = std::env::temp_dir().join(name);
        let e = Environment::load(&missing, EnvironmentSettings::default()).expect_err("missing");
        assert!(e.to_string().contains(name), "{e}");
        assert!(
            matches!(e, EnvironmentError::Io { .. }),
            "{name}: a missing file is an I/O error, got {e:?}"
        );
        // The settings are checked before the file is opened.
        let bad = EnvironmentSettings {
            strength: f32::NAN,
            ..EnvironmentSettings::default()
        };
        let e = Environment::load(&missing, bad).expect_err("bad strength");
        assert!(matches!(e, EnvironmentError::Strength(_)), "{e:?}");
    }
    // A file that is there but not a map is not an I/O error.
    let e = Environment::load(
        &write("not_a_map.hdr", b"#?RADIANCE\n\nhello\n"),
        Default::default(),
    )
    .expect_err("garbage");
    assert!(matches!(e, EnvironmentError::File { .. }), "{e:?}");
    let e = Environment::load(&write("map.png", b"x"), EnvironmentSettings::default())
        .expect_err("unknown type")
        .to_string();
    assert!(e.contains("map.png") && e.contains(".exr or .hdr"), "{e}");
}

#[test]
fn exr_maps_load_and_nan_texels_are_errors() {
    let rgb = vec![
        [1.0f32, 0.5, 0.25],
        [0.0, 0.0, 0.0],
        [2.0, 2.0, 2.0],
        [0.1, 0.2, 0.3],
    ];
    let image = crate::film::Image::from_rgb(2, 2, &rgb).expect("image");
    let path = write("map.exr", &[]);
    crate::film::write_exr(&image, &path).expect("write");
    let env = Environment::load(&path, EnvironmentSettings::default()).expect("loads");
    assert_eq!(env.size(), (2, 2));
    // Row 0 is the top: (u < 0.5, upper hemisphere) reads texel (0, 0).
    assert_eq!(
        env.radiance(Vec3::new(0.0, 0.5, -1.0)),
        Vec3::new(1.0, 0.5, 0.25)
    );
    let mut bad = rgb.clone();
    bad[2][1] = f32::NAN;
    let nan_path = write("nan.exr", &[]);
    crate::film::write_exr(
        &crate::film::Image::from_rgb(2, 2, &bad).unwrap(),
        &nan_path,
    )
    .expect("write");
    let e = Environment::load(&nan_path, EnvironmentSettings::default())
        .expect_err("NaN")
        .to_string();
    assert!(e.contains("nan.exr") && e.contains("texel (0, 1)"), "{e}");
}
