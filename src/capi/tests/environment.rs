//! The C ABI's environment light and emitter sampling (version 4 of the render settings): each
//! field changes the image, a scene's lights follow each render's settings (and go back with
//! them), misuse gets its code and message, and older structs render with the defaults.

use std::path::{Path, PathBuf};

use super::*;

/// A scratch folder for one test, removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new(tag: &str) -> Scratch {
        let dir = std::env::temp_dir().join(format!("restir-capi-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }

    /// `name` in the folder, as a C string.
    fn c_path(&self, name: &str) -> CString {
        CString::new(self.0.join(name).to_str().unwrap()).unwrap()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Writes an 8 × 4 equirectangular EXR map whose texels all differ.
fn write_map(path: &Path) {
    let rgb: Vec<[f32; 3]> = (0..32)
        .map(|i| [0.1 + 0.05 * (i % 8) as f32, 0.2 + 0.1 * (i / 8) as f32, 0.3])
        .collect();
    let image = crate::film::Image::from_rgb(8, 4, &rgb).unwrap();
    crate::film::write_exr(&image, path).unwrap();
}

/// The colour of a render of `scene` with `s` (RGBA), which must succeed.
fn colour(ctx: &Ctx, scene: &SceneHandle, s: &restir_render_settings) -> Vec<f32> {
    let mut rgba = vec![-1f32; (s.width * s.height * 4) as usize];
    let r = render_buffer(ctx, scene, s, &mut rgba);
    assert_eq!(r, restir_result::RESTIR_OK, "{}", ctx.error());
    rgba
}

/// The render's code and message, which must be a failure.
fn failure(ctx: &Ctx, scene: &SceneHandle, s: &restir_render_settings) -> (restir_result, String) {
    let mut rgba = vec![-1f32; (s.width * s.height * 4) as usize];
    let r = render_buffer(ctx, scene, s, &mut rgba);
    assert!(
        rgba.iter().all(|&v| v == -1.0),
        "the buffer was written on failure"
    );
    (r, ctx.error())
}

#[test]
fn each_environment_field_changes_the_image_and_the_next_render_resets_it() {
    let ctx = Ctx::new();
    let scene = build(&ctx, &Arrays::floor().desc()).unwrap();
    let dir = Scratch::new("env-fields");
    write_map(&dir.0.join("sky.exr"));
    let map = dir.c_path("sky.exr");
    let base = colour(&ctx, &scene, &small_settings());
    let background = [0.5f32, 0.25, 0.125];
    let mut s = small_settings();
    s.background = background.as_ptr();
    let with_background = colour(&ctx, &scene, &s);
    s.background = ptr::null();
    s.env = map.as_ptr();
    let with_map = colour(&ctx, &scene, &s);
    s.env_strength = 2.0;
    let stronger = colour(&ctx, &scene, &s);
    s.env_strength = 1.0;
    s.env_rotate_degrees = 90.0;
    let rotated = colour(&ctx, &scene, &s);
    let images = [
        ("none", &base),
        ("background", &with_background),
        ("map", &with_map),
        ("strength 2", &stronger),
        ("rotated", &rotated),
    ];
    for (i, (a, image_a)) in images.iter().enumerate() {
        for (b, image_b) in &images[i + 1..] {
            assert_ne!(image_a, image_b, "{a} and {b} give the same image");
        }
    }
    // Where every camera ray escapes (black without an environment, the point light being the
    // only light), a pixel is the sky it sees: the constant background exactly, and the map
    // twice as bright at strength 2 (the same rays, radiance scaled by a power of 2).
    let sky: Vec<usize> = (0..base.len() / 4)
        .filter(|&p| base[4 * p..4 * p + 3] == [0.0; 3])
        .collect();
    assert!(
        sky.len() >= 4,
        "only {} pixels see the sky: the test proves nothing",
        sky.len()
    );
    for &p in &sky {
        let px = |image: &[f32]| [image[4 * p], image[4 * p + 1], image[4 * p + 2]];
        assert_eq!(px(&with_background), background, "pixel {p}");
        assert_eq!(px(&stronger), px(&with_map).map(|v| 2.0 * v), "pixel {p}");
        assert!(px(&with_map).iter().all(|&v| v > 0.0), "pixel {p}");
    }
    // The next render without an environment removes it: the first image, bit for bit.
    assert_eq!(colour(&ctx, &scene, &small_settings()), base);
}

#[test]
fn emitter_sampling_changes_a_textured_emitter_and_follows_each_render() {
    let ctx = Ctx::new();
    let dir = Scratch::new("emitter-sampling");
    crate::scene::gltf_write::write_gltf(
        &crate::scene::generate::one_texel_emitter(),
        &dir.0.join("one_texel.gltf"),
    )
    .unwrap();
    let path = dir.c_path("one_texel.gltf");
    let mut out = ptr::null_mut();
    // SAFETY: a live context, a valid path, writable out.
    let r = unsafe { restir_scene_load_file(ctx.0, path.as_ptr(), &mut out) };
    assert_eq!(r, restir_result::RESTIR_OK, "{}", ctx.error());
    let scene = SceneHandle(out);
    let mut s = small_settings();
    (s.width, s.height) = (16, 12);
    let texel = colour(&ctx, &scene, &s);
    assert!(texel.iter().any(|&v| v > 0.0 && v != 1.0), "a black image");
    s.emitter_sampling = restir_emitter_sampling::RESTIR_EMITTER_SAMPLING_UNIFORM as u32;
    let uniform = colour(&ctx, &scene, &s);
    assert_ne!(texel, uniform, "texel and uniform emitter sampling agree");
    assert_eq!(colour(&ctx, &scene, &s), uniform, "uniform again");
    s.emitter_sampling = restir_emitter_sampling::RESTIR_EMITTER_SAMPLING_TEXEL as u32;
    assert_eq!(colour(&ctx, &scene, &s), texel, "back to texel sampling");
}

#[test]
fn environment_misuse_gives_its_code_and_a_message_naming_the_field_or_file() {
    let ctx = Ctx::new();
    let scene = build(&ctx, &Arrays::floor().desc()).unwrap();
    let dir = Scratch::new("env-misuse");
    write_map(&dir.0.join("sky.exr"));
    let mut bytes = std::fs::read(dir.0.join("sky.exr")).unwrap();
    bytes.truncate(bytes.len() / 2);
    std::fs::write(dir.0.join("truncated.exr"), bytes).unwrap();
    std::fs::write(dir.0.join("garbage.hdr"), b"#?RADIANCE\n\nhello\n").unwrap();
    std::fs::write(dir.0.join("sky.png"), b"x").unwrap();
    let [map, truncated, garbage, png, missing] = [
        "sky.exr",
        "truncated.exr",
        "garbage.hdr",
        "sky.png",
        "missing.hdr",
    ]
    .map(|name| dir.c_path(name));
    let grey = [0.5f32; 3];
    let nan = [0.5, f32::NAN, 0.5];
    let negative = [0.5, -1.0, 0.5];
    let invalid = restir_result::RESTIR_INVALID_ARGUMENT;
    let cases: [(&str, restir_render_settings, restir_result, &[&str]); 12] = [
        (
            "env and background",
            restir_render_settings {
                env: map.as_ptr(),
                background: grey.as_ptr(),
                ..small_settings()
            },
            invalid,
            &["settings.env and settings.background are both set"],
        ),
        (
            "NaN strength",
            restir_render_settings {
                env: map.as_ptr(),
                env_strength: f32::NAN,
                ..small_settings()
            },
            invalid,
            &["settings.env_strength", "NaN"],
        ),
        (
            "negative strength",
            restir_render_settings {
                env: map.as_ptr(),
                env_strength: -1.0,
                ..small_settings()
            },
            invalid,
            &["settings.env_strength", "-1"],
        ),
        (
            "infinite rotation",
            restir_render_settings {
                env: map.as_ptr(),
                env_rotate_degrees: f32::INFINITY,
                ..small_settings()
            },
            invalid,
            &["settings.env_rotate_degrees", "inf"],
        ),
        (
            "strength without a map",
            restir_render_settings {
                env_strength: 2.0,
                background: grey.as_ptr(),
                ..small_settings()
            },
            invalid,
            &["env_strength 2", "settings.env is NULL"],
        ),
        (
            "NaN background",
            restir_render_settings {
                background: nan.as_ptr(),
                ..small_settings()
            },
            invalid,
            &["settings.background", "finite"],
        ),
        (
            "negative background",
            restir_render_settings {
                background: negative.as_ptr(),
                ..small_settings()
            },
            invalid,
            &["settings.background", ">= 0"],
        ),
        (
            "missing file",
            restir_render_settings {
                env: missing.as_ptr(),
                ..small_settings()
            },
            restir_result::RESTIR_IO_ERROR,
            &["settings.env", "missing.hdr"],
        ),
        (
            "truncated EXR",
            restir_render_settings {
                env: truncated.as_ptr(),
                ..small_settings()
            },
            restir_result::RESTIR_PARSE_ERROR,
            &["settings.env", "truncated.exr"],
        ),
        (
            "malformed HDR",
            restir_render_settings {
                env: garbage.as_ptr(),
                ..small_settings()
            },
            restir_result::RESTIR_PARSE_ERROR,
            &["garbage.hdr", "resolution"],
        ),
        (
            "not a map type",
            restir_render_settings {
                env: png.as_ptr(),
                ..small_settings()
            },
            restir_result::RESTIR_PARSE_ERROR,
            &["sky.png", ".exr or .hdr"],
        ),
        (
            "unknown emitter sampling",
            restir_render_settings {
                emitter_sampling: 2,
                ..small_settings()
            },
            invalid,
            &["settings.emitter_sampling 2", "restir_emitter_sampling"],
        ),
    ];
    for (what, s, code, needles) in cases {
        let (r, e) = failure(&ctx, &scene, &s);
        assert_eq!(r, code, "{what}: expected {code:?}, got {r:?} ({e})");
        for needle in needles {
            assert!(e.contains(needle), "{what}: message `{e}` lacks `{needle}`");
        }
        assert!(!e.contains('\n'), "{what}: `{e}` is not one line");
    }
    // Negative control: the same map with valid settings renders.
    let ok = restir_render_settings {
        env: map.as_ptr(),
        env_strength: 0.5,
        env_rotate_degrees: -30.0,
        ..small_settings()
    };
    colour(&ctx, &scene, &ok);
}

#[test]
fn settings_of_version_3_render_without_environment_and_with_texel_sampling() {
    let ctx = Ctx::new();
    let scene = build(&ctx, &Arrays::floor().desc()).unwrap();
    let reference = colour(&ctx, &scene, &small_settings());
    // Fields past version 3 that would fail (or crash) if they were read.
    let s = restir_render_settings {
        struct_size: std::mem::offset_of!(restir_render_settings, env) as u32,
        env: c"no/such/map.exr".as_ptr(),
        env_strength: f32::NAN,
        env_rotate_degrees: f32::NAN,
        background: ptr::NonNull::dangling().as_ptr(),
        emitter_sampling: 77,
        ..small_settings()
    };
    assert_eq!(colour(&ctx, &scene, &s), reference);
    // Version 4 reads them.
    let s = restir_render_settings {
        struct_size: std::mem::size_of::<restir_render_settings>() as u32,
        background: ptr::null(),
        ..s
    };
    assert_eq!(
        failure(&ctx, &scene, &s).0,
        restir_result::RESTIR_INVALID_ARGUMENT
    );
}
