//! Misuse and behaviour tests of the C ABI, calling the exported functions as C would.

mod environment;
mod options;

use std::ffi::{c_float, c_int, c_void, CStr, CString};
use std::ptr;

use super::render::*;
use super::scene::*;
use super::*;

/// A live context, freed on drop.
struct Ctx(*mut restir_context);

impl Ctx {
    fn new() -> Ctx {
        let mut p = ptr::null_mut();
        // SAFETY: `p` is writable.
        assert_eq!(
            unsafe { restir_context_new(&mut p) },
            restir_result::RESTIR_OK
        );
        assert!(!p.is_null());
        Ctx(p)
    }

    fn error(&self) -> String {
        // SAFETY: live context; the string is copied before the next call.
        unsafe { CStr::from_ptr(restir_context_last_error(self.0)) }
            .to_string_lossy()
            .into_owned()
    }
}

impl Drop for Ctx {
    fn drop(&mut self) {
        // SAFETY: from restir_context_new, freed once.
        unsafe { restir_context_free(self.0) };
    }
}

/// A scene, freed on drop.
struct SceneHandle(*mut restir_scene);

impl Drop for SceneHandle {
    fn drop(&mut self) {
        // SAFETY: from a constructor, freed once.
        unsafe { restir_scene_free(self.0) };
    }
}

const FLOOR: [f32; 12] = [
    -1.0, 0.0, -1.0, 1.0, 0.0, -1.0, 1.0, 0.0, 1.0, -1.0, 0.0, 1.0,
];

fn material(base: f32, emissive: f32) -> restir_material {
    restir_material {
        base_color: [base, base, base, 1.0],
        metallic: 0.0,
        roughness: 1.0,
        emissive: [emissive; 3],
        double_sided: 1,
        ..restir_material::defaults()
    }
}

/// A floor quad lit by a point light, seen from above.
struct Arrays {
    positions: Vec<f32>,
    indices: Vec<u32>,
    material_indices: Vec<u32>,
    materials: Vec<restir_material>,
    lights: Vec<restir_punctual_light>,
    camera: restir_camera,
}

impl Arrays {
    fn floor() -> Arrays {
        Arrays {
            positions: FLOOR.to_vec(),
            indices: vec![0, 2, 1, 0, 3, 2],
            material_indices: vec![0, 0],
            materials: vec![material(0.8, 0.0)],
            lights: vec![restir_punctual_light {
                kind: restir_light_kind::RESTIR_LIGHT_POINT as u32,
                intensity: [4.0; 3],
                position: [0.0, 1.0, 0.0],
                direction: [0.0; 3],
                inner_cone_angle: 0.0,
                outer_cone_angle: 0.0,
                range: 0.0,
            }],
            camera: restir_camera {
                eye: [0.0, 2.0, 2.0],
                target: [0.0, 0.0, 0.0],
                up: [0.0, 1.0, 0.0],
                yfov: 0.8,
            },
        }
    }

    fn desc(&self) -> restir_scene_desc {
        restir_scene_desc {
            struct_size: std::mem::size_of::<restir_scene_desc>() as u32,
            positions: self.positions.as_ptr(),
            vertex_count: self.positions.len() / 3,
            indices: self.indices.as_ptr(),
            triangle_count: self.indices.len() / 3,
            material_indices: self.material_indices.as_ptr(),
            materials: self.materials.as_ptr(),
            material_count: self.materials.len(),
            lights: self.lights.as_ptr(),
            light_count: self.lights.len(),
            camera: &self.camera,
            material_struct_size: std::mem::size_of::<restir_material>() as u32,
        }
    }
}

fn build(ctx: &Ctx, desc: &restir_scene_desc) -> Result<SceneHandle, (restir_result, String)> {
    let mut out = ptr::null_mut();
    // SAFETY: live context, valid desc, writable out.
    let r = unsafe { restir_scene_from_arrays(ctx.0, desc, &mut out) };
    if r == restir_result::RESTIR_OK {
        assert!(!out.is_null());
        Ok(SceneHandle(out))
    } else {
        assert!(out.is_null(), "out_scene written on failure ({r:?})");
        Err((r, ctx.error()))
    }
}

/// The library's default settings, of this version.
fn default_settings() -> restir_render_settings {
    let mut s = std::mem::MaybeUninit::<restir_render_settings>::uninit();
    let size = std::mem::size_of::<restir_render_settings>();
    // SAFETY: writable storage for one settings struct.
    assert_eq!(
        unsafe { restir_render_settings_init(s.as_mut_ptr(), size) },
        restir_result::RESTIR_OK
    );
    // SAFETY: fully written by restir_render_settings_init.
    unsafe { s.assume_init() }
}

fn small_settings() -> restir_render_settings {
    let mut s = default_settings();
    s.width = 8;
    s.height = 6;
    s.spp = 2;
    s.threads = 2;
    s
}

fn render_buffer(
    ctx: &Ctx,
    scene: &SceneHandle,
    s: &restir_render_settings,
    buf: &mut [f32],
) -> restir_result {
    // SAFETY: live handles, valid settings, `buf.len()` writable floats.
    unsafe {
        restir_render_to_buffer(
            ctx.0,
            scene.0,
            s,
            buf.as_mut_ptr(),
            buf.len(),
            None,
            ptr::null_mut(),
        )
    }
}

#[test]
fn result_names_are_stable_and_unknown_codes_are_named() {
    for (i, r) in restir_result::ALL.iter().enumerate() {
        assert_eq!(
            *r as usize, i,
            "{r:?} has value {}, expected {i}",
            *r as c_int
        );
        // SAFETY: static nul-terminated string.
        let name = unsafe { CStr::from_ptr(restir_result_name(*r as c_int)) };
        assert_eq!(name.to_str().unwrap(), format!("{r:?}"));
    }
    // SAFETY: as above.
    let unknown = unsafe { CStr::from_ptr(restir_result_name(999)) };
    assert_eq!(unknown.to_str().unwrap(), "RESTIR_UNKNOWN_RESULT");
}

#[test]
fn version_matches_the_package() {
    // SAFETY: static nul-terminated string.
    let v = unsafe { CStr::from_ptr(restir_version()) }
        .to_str()
        .unwrap();
    assert_eq!(v, env!("CARGO_PKG_VERSION"));
    let numbers = format!(
        "{}.{}.{}",
        restir_version_major(),
        restir_version_minor(),
        restir_version_patch()
    );
    assert_eq!(numbers, v);
}

#[test]
fn null_handles_and_out_params() {
    // SAFETY: every call passes NULL where the API allows it to be checked.
    unsafe {
        assert_eq!(
            restir_context_new(ptr::null_mut()),
            restir_result::RESTIR_NULL_ARGUMENT
        );
        restir_context_free(ptr::null_mut());
        restir_scene_free(ptr::null_mut());
        assert!(restir_context_last_error(ptr::null()).is_null());
        assert_eq!(
            restir_render_settings_default(ptr::null_mut()),
            restir_result::RESTIR_NULL_ARGUMENT
        );
        let path = c"x.gltf";
        let mut out = ptr::null_mut();
        assert_eq!(
            restir_scene_load_file(ptr::null(), path.as_ptr(), &mut out),
            restir_result::RESTIR_NULL_ARGUMENT
        );
        let ctx = Ctx::new();
        assert_eq!(
            restir_scene_load_file(ctx.0, ptr::null(), &mut out),
            restir_result::RESTIR_NULL_ARGUMENT
        );
        assert!(ctx.error().contains("`path` is NULL"), "{}", ctx.error());
        assert_eq!(
            restir_scene_load_file(ctx.0, path.as_ptr(), ptr::null_mut()),
            restir_result::RESTIR_NULL_ARGUMENT
        );
        assert!(ctx.error().contains("out_scene"), "{}", ctx.error());
        assert_eq!(
            restir_scene_load_memory(ctx.0, ptr::null(), 10, ptr::null(), &mut out),
            restir_result::RESTIR_NULL_ARGUMENT
        );
        assert_eq!(
            restir_scene_from_arrays(ctx.0, ptr::null(), &mut out),
            restir_result::RESTIR_NULL_ARGUMENT
        );
        assert!(out.is_null());
        let s = small_settings();
        let mut buf = vec![0f32; 8 * 6 * 4];
        let r = restir_render_to_buffer(
            ctx.0,
            ptr::null(),
            &s,
            buf.as_mut_ptr(),
            buf.len(),
            None,
            ptr::null_mut(),
        );
        assert_eq!(r, restir_result::RESTIR_NULL_ARGUMENT);
        assert!(ctx.error().contains("`scene` is NULL"), "{}", ctx.error());
        let arrays = Arrays::floor();
        let scene = build(&ctx, &arrays.desc()).unwrap();
        let r = restir_render_to_buffer(
            ctx.0,
            scene.0,
            ptr::null(),
            buf.as_mut_ptr(),
            buf.len(),
            None,
            ptr::null_mut(),
        );
        assert_eq!(r, restir_result::RESTIR_NULL_ARGUMENT);
        let r = restir_render_to_buffer(
            ctx.0,
            scene.0,
            &s,
            ptr::null_mut(),
            buf.len(),
            None,
            ptr::null_mut(),
        );
        assert_eq!(r, restir_result::RESTIR_NULL_ARGUMENT);
        assert!(ctx.error().contains("`rgba` is NULL"), "{}", ctx.error());
        let r = restir_render_to_exr(ctx.0, scene.0, &s, ptr::null(), None, ptr::null_mut());
        assert_eq!(r, restir_result::RESTIR_NULL_ARGUMENT);
    }
}

#[test]
fn missing_and_unparsable_scenes_give_their_codes() {
    let ctx = Ctx::new();
    let mut out = ptr::null_mut();
    let missing = c"no/such/dir/scene.gltf";
    // SAFETY: live context, valid strings, writable out.
    let r = unsafe { restir_scene_load_file(ctx.0, missing.as_ptr(), &mut out) };
    assert_eq!(r, restir_result::RESTIR_IO_ERROR, "{}", ctx.error());
    assert!(
        ctx.error().contains("no/such/dir/scene.gltf"),
        "{}",
        ctx.error()
    );
    assert!(out.is_null());

    let garbage = b"{ this is not json";
    // SAFETY: `garbage` has that many bytes.
    let r = unsafe {
        restir_scene_load_memory(
            ctx.0,
            garbage.as_ptr(),
            garbage.len(),
            c"garbage".as_ptr(),
            &mut out,
        )
    };
    assert_eq!(r, restir_result::RESTIR_PARSE_ERROR, "{}", ctx.error());
    assert!(ctx.error().starts_with("garbage: "), "{}", ctx.error());
    assert!(out.is_null());

    let bad = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/bad/accessor_out_of_range.gltf"
    );
    let bad = CString::new(bad).unwrap();
    // SAFETY: as above.
    let r = unsafe { restir_scene_load_file(ctx.0, bad.as_ptr(), &mut out) };
    assert_eq!(r, restir_result::RESTIR_PARSE_ERROR, "{}", ctx.error());
    assert!(out.is_null());

    let not_utf8 = [0xffu8, 0xfe, 0];
    // SAFETY: nul-terminated.
    let r = unsafe { restir_scene_load_file(ctx.0, not_utf8.as_ptr().cast(), &mut out) };
    assert_eq!(r, restir_result::RESTIR_INVALID_ARGUMENT, "{}", ctx.error());
}

#[test]
fn glb_from_memory_loads_and_success_clears_the_error() {
    let ctx = Ctx::new();
    let bytes = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/loader/scene.glb"
    ))
    .unwrap();
    let mut out = ptr::null_mut();
    // SAFETY: provoke an error first so that the success must clear it.
    unsafe { restir_scene_load_file(ctx.0, ptr::null(), &mut out) };
    assert!(!ctx.error().is_empty());
    // SAFETY: `bytes` is readable; label NULL is allowed.
    let r = unsafe {
        restir_scene_load_memory(ctx.0, bytes.as_ptr(), bytes.len(), ptr::null(), &mut out)
    };
    assert_eq!(r, restir_result::RESTIR_OK, "{}", ctx.error());
    let scene = SceneHandle(out);
    assert_eq!(ctx.error(), "");
    // SAFETY: live scene.
    assert!(unsafe { restir_scene_triangle_count(scene.0) } > 0);
}

#[test]
fn invalid_settings_are_rejected_before_rendering() {
    let ctx = Ctx::new();
    let arrays = Arrays::floor();
    let scene = build(&ctx, &arrays.desc()).unwrap();
    let mut buf = vec![-7f32; 8 * 6 * 4];
    type Change = Box<dyn Fn(&mut restir_render_settings)>;
    let cases: Vec<(&str, Change, restir_result, &str)> = vec![
        (
            "zero width",
            Box::new(|s| s.width = 0),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "width 0",
        ),
        (
            "absurd height",
            Box::new(|s| s.height = 1 << 30),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "height",
        ),
        (
            "zero spp",
            Box::new(|s| s.spp = 0),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "spp",
        ),
        (
            "time and spp",
            Box::new(|s| s.time_seconds = 1.0),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "spp to 0",
        ),
        (
            "NaN time",
            Box::new(|s| {
                s.spp = 0;
                s.time_seconds = f64::NAN
            }),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "time_seconds",
        ),
        (
            "struct_size too small",
            Box::new(|s| s.struct_size = 8),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "struct_size 8",
        ),
        (
            "struct_size from a newer header",
            Box::new(|s| s.struct_size += 8),
            restir_result::RESTIR_UNSUPPORTED,
            "newer",
        ),
        (
            "unknown integrator",
            Box::new(|s| s.integrator = 7),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "integrator 7",
        ),
        (
            "unknown light sampler",
            Box::new(|s| s.light_sampler = 9),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "light_sampler 9",
        ),
        (
            "unknown sampler",
            Box::new(|s| s.sampler = 5),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "sampler 5",
        ),
        (
            "unknown camera",
            Box::new(|s| s.camera = c"nope".as_ptr()),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "`nope`",
        ),
    ];
    for (what, change, code, message) in cases {
        let mut s = small_settings();
        change(&mut s);
        let r = render_buffer(&ctx, &scene, &s, &mut buf);
        let e = ctx.error();
        assert_eq!(r, code, "{what}: expected {code:?}, got {r:?} ({e})");
        assert!(
            e.contains(message),
            "{what}: message `{e}` lacks `{message}`"
        );
        assert!(
            buf.iter().all(|&v| v == -7.0),
            "{what}: buffer written on failure"
        );
    }
}

/// A caller of the first version (its `struct_size` ends after `camera`) renders, with the
/// default sampler: the bytes after its struct are not read (here they hold an invalid
/// sampler), and its image is the one of the full struct with the default sampler.
#[test]
fn settings_of_the_first_version_get_the_default_sampler() {
    let ctx = Ctx::new();
    let scene = build(&ctx, &Arrays::floor().desc()).unwrap();
    let full = small_settings();
    let mut buf_full = vec![-7f32; 8 * 6 * 4];
    assert_eq!(
        render_buffer(&ctx, &scene, &full, &mut buf_full),
        restir_result::RESTIR_OK
    );
    let mut v1 = small_settings();
    v1.struct_size = std::mem::offset_of!(restir_render_settings, sampler) as u32;
    v1.sampler = 77;
    let mut buf_v1 = vec![-7f32; 8 * 6 * 4];
    let r = render_buffer(&ctx, &scene, &v1, &mut buf_v1);
    assert_eq!(r, restir_result::RESTIR_OK, "{}", ctx.error());
    assert_eq!(buf_v1, buf_full);
    // A size between the versions is an error.
    v1.struct_size += 4;
    let r = render_buffer(&ctx, &scene, &v1, &mut buf_v1);
    assert_eq!(r, restir_result::RESTIR_INVALID_ARGUMENT);
}

#[test]
fn buffer_size_is_checked_and_the_buffer_written_only_on_success() {
    let ctx = Ctx::new();
    let arrays = Arrays::floor();
    let scene = build(&ctx, &arrays.desc()).unwrap();
    let s = small_settings();
    let mut short = vec![-7f32; 8 * 6 * 4 - 1];
    let r = render_buffer(&ctx, &scene, &s, &mut short);
    assert_eq!(r, restir_result::RESTIR_BUFFER_TOO_SMALL);
    assert!(
        ctx.error().contains("191 floats") && ctx.error().contains("192"),
        "{}",
        ctx.error()
    );
    assert!(short.iter().all(|&v| v == -7.0));

    // A larger buffer is fine; the floats past the image stay untouched.
    let mut buf = vec![-7f32; 8 * 6 * 4 + 3];
    assert_eq!(
        render_buffer(&ctx, &scene, &s, &mut buf),
        restir_result::RESTIR_OK,
        "{}",
        ctx.error()
    );
    let (image, tail) = buf.split_at(8 * 6 * 4);
    assert!(tail.iter().all(|&v| v == -7.0));
    assert!(image
        .chunks_exact(4)
        .all(|p| p[3] == 1.0 && p[..3].iter().all(|v| v.is_finite() && *v >= 0.0)));
    let lit = image.chunks_exact(4).filter(|p| p[0] > 0.0).count();
    assert!(
        lit >= 8 * 6 / 3,
        "the lit floor covers about half the image, but {lit} of 48 pixels are lit"
    );
}

#[test]
fn invalid_arrays_are_rejected_with_their_reason() {
    let ctx = Ctx::new();
    let base = Arrays::floor();
    type Change = Box<dyn Fn(&mut Arrays, &mut restir_scene_desc)>;
    let cases: Vec<(&str, Change, restir_result, &str)> = vec![
        (
            "index out of range",
            Box::new(|a, d| {
                a.indices[4] = 4;
                d.indices = a.indices.as_ptr();
            }),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "vertex 4 >= vertex_count 4",
        ),
        (
            "material index out of range",
            Box::new(|a, d| {
                a.material_indices[1] = 1;
                d.material_indices = a.material_indices.as_ptr();
            }),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "material_indices[1]",
        ),
        (
            "NaN position",
            Box::new(|a, d| {
                a.positions[5] = f32::NAN;
                d.positions = a.positions.as_ptr();
            }),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "positions[1]",
        ),
        (
            "NULL positions",
            Box::new(|_, d| d.positions = ptr::null()),
            restir_result::RESTIR_NULL_ARGUMENT,
            "positions",
        ),
        (
            "overflowing count",
            Box::new(|_, d| d.vertex_count = usize::MAX / 2),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "vertex_count",
        ),
        (
            "no materials",
            Box::new(|_, d| d.material_count = 0),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "material_count is 0",
        ),
        (
            "roughness above 1",
            Box::new(|a, d| {
                a.materials[0].roughness = 1.5;
                d.materials = a.materials.as_ptr();
            }),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "roughness",
        ),
        (
            "unknown light kind",
            Box::new(|a, d| {
                a.lights[0].kind = 3;
                d.lights = a.lights.as_ptr();
            }),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "kind 3",
        ),
        (
            "spot cone inverted",
            Box::new(|a, d| {
                a.lights[0].kind = restir_light_kind::RESTIR_LIGHT_SPOT as u32;
                a.lights[0].direction = [0.0, -1.0, 0.0];
                a.lights[0].inner_cone_angle = 0.5;
                a.lights[0].outer_cone_angle = 0.2;
                d.lights = a.lights.as_ptr();
            }),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "cone angles",
        ),
        (
            "camera up parallel",
            Box::new(|a, d| {
                a.camera.up = [0.0, -1.0, -1.0];
                d.camera = &a.camera;
            }),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "parallel",
        ),
        (
            "struct_size too small",
            Box::new(|_, d| d.struct_size = 4),
            restir_result::RESTIR_INVALID_ARGUMENT,
            "struct_size 4",
        ),
    ];
    for (what, change, code, message) in cases {
        let mut a = Arrays {
            positions: base.positions.clone(),
            indices: base.indices.clone(),
            material_indices: base.material_indices.clone(),
            materials: base.materials.clone(),
            lights: base.lights.clone(),
            camera: base.camera,
        };
        let mut d = a.desc();
        change(&mut a, &mut d);
        match build(&ctx, &d) {
            Ok(_) => panic!("{what}: expected {code:?}, the scene was built"),
            Err((r, e)) => {
                assert_eq!(r, code, "{what}: expected {code:?}, got {r:?} ({e})");
                assert!(
                    e.contains(message),
                    "{what}: message `{e}` lacks `{message}`"
                );
            }
        }
    }
}

/// State shared with the progress callbacks below.
struct Nested {
    ctx: *const restir_context,
    scene: *const restir_scene,
    other_ctx: *const restir_context,
    settings: restir_render_settings,
    inner: Vec<restir_result>,
    calls: u32,
}

unsafe extern "C" fn render_again(user: *mut c_void, _fraction: c_float) -> c_int {
    // SAFETY: `user` is the `Nested` the test passed, alive for the render.
    let n = unsafe { &mut *user.cast::<Nested>() };
    let mut buf = vec![0f32; 8 * 6 * 4];
    for ctx in [n.ctx, n.other_ctx] {
        // SAFETY: live handles, valid settings and buffer.
        let r = unsafe {
            restir_render_to_buffer(
                ctx,
                n.scene,
                &n.settings,
                buf.as_mut_ptr(),
                buf.len(),
                None,
                ptr::null_mut(),
            )
        };
        n.inner.push(r);
    }
    0
}

#[test]
fn a_second_render_on_a_busy_context_or_scene_is_busy() {
    let ctx = Ctx::new();
    let other = Ctx::new();
    let arrays = Arrays::floor();
    let scene = build(&ctx, &arrays.desc()).unwrap();
    let s = small_settings();
    let mut nested = Nested {
        ctx: ctx.0,
        scene: scene.0,
        other_ctx: other.0,
        settings: s,
        inner: Vec::new(),
        calls: 0,
    };
    let mut buf = vec![0f32; 8 * 6 * 4];
    // SAFETY: live handles; `nested` outlives the call.
    let r = unsafe {
        restir_render_to_buffer(
            ctx.0,
            scene.0,
            &s,
            buf.as_mut_ptr(),
            buf.len(),
            Some(render_again),
            (&mut nested as *mut Nested).cast(),
        )
    };
    assert_eq!(r, restir_result::RESTIR_OK, "{}", ctx.error());
    // Two iterations, two inner renders each: same context (busy context), other context
    // (busy scene).
    assert_eq!(
        nested.inner,
        vec![restir_result::RESTIR_BUSY; 4],
        "expected every nested render to be BUSY"
    );
    assert!(
        other.error().contains("scene is already rendering"),
        "{}",
        other.error()
    );
    // Once the first render is done, both are free again.
    assert_eq!(
        render_buffer(&other, &scene, &s, &mut buf),
        restir_result::RESTIR_OK
    );
    assert_eq!(nested.calls, 0);
}

unsafe extern "C" fn cancel_at_once(user: *mut c_void, fraction: c_float) -> c_int {
    // SAFETY: `user` is the `Nested` the test passed.
    let n = unsafe { &mut *user.cast::<Nested>() };
    n.calls += 1;
    assert!((0.0..=1.0).contains(&fraction));
    1
}

#[test]
fn a_cancelling_callback_gives_cancelled_and_writes_nothing() {
    let ctx = Ctx::new();
    let arrays = Arrays::floor();
    let scene = build(&ctx, &arrays.desc()).unwrap();
    let mut s = small_settings();
    s.spp = 50;
    let mut nested = Nested {
        ctx: ctx.0,
        scene: scene.0,
        other_ctx: ptr::null(),
        settings: s,
        inner: Vec::new(),
        calls: 0,
    };
    let mut buf = vec![-7f32; 8 * 6 * 4];
    let dir = std::env::temp_dir().join(format!("restir-capi-cancel-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let exr = dir.join("cancelled.exr");
    let exr_c = CString::new(exr.to_str().unwrap()).unwrap();
    let user = (&mut nested as *mut Nested).cast();
    // SAFETY: live handles; `nested` outlives the calls.
    let (r1, r2) = unsafe {
        (
            restir_render_to_buffer(
                ctx.0,
                scene.0,
                &s,
                buf.as_mut_ptr(),
                buf.len(),
                Some(cancel_at_once),
                user,
            ),
            restir_render_to_exr(
                ctx.0,
                scene.0,
                &s,
                exr_c.as_ptr(),
                Some(cancel_at_once),
                user,
            ),
        )
    };
    assert_eq!(
        (r1, r2),
        (
            restir_result::RESTIR_CANCELLED,
            restir_result::RESTIR_CANCELLED
        )
    );
    assert!(ctx.error().contains("cancelled"), "{}", ctx.error());
    assert_eq!(
        nested.calls, 2,
        "the callback runs once per render before the stop"
    );
    assert!(buf.iter().all(|&v| v == -7.0));
    assert!(!exr.exists(), "no EXR is written for a cancelled render");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn restir_di_renders_and_exr_io_errors_are_reported() {
    let ctx = Ctx::new();
    let arrays = Arrays::floor();
    let scene = build(&ctx, &arrays.desc()).unwrap();
    let mut s = small_settings();
    s.integrator = restir_integrator::RESTIR_INTEGRATOR_RESTIR_DI as u32;
    let mut buf = vec![0f32; 8 * 6 * 4];
    let r = render_buffer(&ctx, &scene, &s, &mut buf);
    assert_eq!(r, restir_result::RESTIR_OK, "{}", ctx.error());
    assert!(
        buf.chunks_exact(4).any(|p| p[0] > 0.0),
        "expected ReSTIR DI to light the floor, every pixel is black"
    );
    s.max_depth = 3;
    let r = render_buffer(&ctx, &scene, &s, &mut buf);
    assert_eq!(r, restir_result::RESTIR_INVALID_ARGUMENT);
    assert!(ctx.error().contains("max_depth"), "{}", ctx.error());
    // The complete image: ReSTIR DI and GI, at the path tracer's max_depth.
    s.integrator = restir_integrator::RESTIR_INTEGRATOR_RESTIR as u32;
    let r = render_buffer(&ctx, &scene, &s, &mut buf);
    assert_eq!(r, restir_result::RESTIR_OK, "{}", ctx.error());
    assert!(
        buf.chunks_exact(4).any(|p| p[0] > 0.0),
        "expected ReSTIR to light the floor, every pixel is black"
    );
    let s = small_settings();
    let path = c"/nonexistent-dir-of-restir/out.exr";
    // SAFETY: live handles and valid strings.
    let r =
        unsafe { restir_render_to_exr(ctx.0, scene.0, &s, path.as_ptr(), None, ptr::null_mut()) };
    assert_eq!(r, restir_result::RESTIR_IO_ERROR, "{}", ctx.error());
    assert!(ctx.error().contains("out.exr"), "{}", ctx.error());
}

#[test]
fn a_panic_inside_the_boundary_becomes_restir_panic_with_its_message() {
    let ctx = Ctx::new();
    // SAFETY: a live context.
    let c = unsafe { ctx.0.as_ref() };
    let r = boundary(c, |_| panic!("deliberate test panic"));
    assert_eq!(r, restir_result::RESTIR_PANIC);
    assert!(
        ctx.error().contains("deliberate test panic"),
        "{}",
        ctx.error()
    );
}

#[test]
fn default_settings_are_the_library_defaults() {
    use crate::integrators::{
        Budget, IntegratorSettings, PathSettings, RestirDiSettings, DEFAULT_HEIGHT, DEFAULT_SPP,
        DEFAULT_WIDTH,
    };
    use crate::sampling::sampler::SamplerKind;
    let ctx = Ctx::new();
    let scene = build(&ctx, &Arrays::floor().desc()).expect("a scene");
    let mut s = default_settings();
    // SAFETY: a live scene handle; `s.camera` is NULL.
    let rs = unsafe { render_settings(&s, &*scene.0) }
        .expect("default settings are valid")
        .settings;
    assert_eq!(
        (rs.width, rs.height, rs.budget, rs.seed, rs.threads),
        (
            DEFAULT_WIDTH,
            DEFAULT_HEIGHT,
            Budget::Samples(DEFAULT_SPP),
            0,
            0
        )
    );
    assert_eq!(
        rs.integrator,
        IntegratorSettings::Path(PathSettings::default())
    );
    // SAFETY: as above.
    let request = unsafe { render_settings(&s, &*scene.0) }.expect("default settings are valid");
    assert!(request.environment.is_none());
    assert_eq!(
        request.emitter_sampling,
        crate::lights::EmitterSampling::default()
    );
    s.integrator = restir_integrator::RESTIR_INTEGRATOR_RESTIR_DI as u32;
    // SAFETY: as above.
    let rs = unsafe { render_settings(&s, &*scene.0) }
        .expect("default settings are valid")
        .settings;
    assert_eq!(
        rs.integrator,
        IntegratorSettings::RestirDi(RestirDiSettings::default())
    );
    s.integrator = restir_integrator::RESTIR_INTEGRATOR_RESTIR as u32;
    // SAFETY: as above.
    let rs = unsafe { render_settings(&s, &*scene.0) }
        .expect("default settings are valid")
        .settings;
    assert_eq!(
        rs.integrator,
        IntegratorSettings::Restir(crate::integrators::RestirSettings::default())
    );
    assert_eq!(rs.sampler, SamplerKind::default());
    // A light sampler given applies to every part; the default leaves each its own.
    use crate::lights::LightSamplerKind;
    for (code, kind) in [
        (
            restir_light_sampler::RESTIR_LIGHT_SAMPLER_UNIFORM,
            LightSamplerKind::Uniform,
        ),
        (
            restir_light_sampler::RESTIR_LIGHT_SAMPLER_POWER,
            LightSamplerKind::Power,
        ),
        (
            restir_light_sampler::RESTIR_LIGHT_SAMPLER_TREE,
            LightSamplerKind::Tree,
        ),
    ] {
        s.light_sampler = code as u32;
        // SAFETY: as above.
        let rs = unsafe { render_settings(&s, &*scene.0) }
            .expect("valid settings")
            .settings;
        let IntegratorSettings::Restir(r) = rs.integrator else {
            panic!("not restir: {:?}", rs.integrator);
        };
        assert_eq!((r.di.light_sampler, r.gi.light_sampler), (kind, kind));
    }
    assert_eq!(
        default_settings().light_sampler,
        restir_light_sampler::RESTIR_LIGHT_SAMPLER_DEFAULT as u32
    );
    // The header documents the same defaults.
    let header = include_str!("../../include/restir.h");
    let d = PathSettings::default();
    for expected in [
        format!("Image width in pixels, 1 to 16384. Default {DEFAULT_WIDTH}."),
        format!("Image height in pixels, 1 to 16384. Default {DEFAULT_HEIGHT}."),
        format!("Samples (iterations) per pixel. Default {DEFAULT_SPP}."),
        format!("RESTIR_INTEGRATOR_RESTIR. Default {}.", d.max_depth),
        format!(
            "A `restir_sampler` value. Default {:?}.",
            sampler_code(SamplerKind::default())
        ),
        format!(
            "A `restir_light_sampler` value. Default {:?}.",
            restir_light_sampler::RESTIR_LIGHT_SAMPLER_DEFAULT
        ),
    ] {
        assert!(
            header.contains(&expected),
            "include/restir.h does not say {expected:?}"
        );
    }
}

#[test]
fn a_context_keeps_its_pool_and_rebuilds_it_for_a_new_thread_count() {
    let ctx = Ctx::new();
    let scene = build(&ctx, &Arrays::floor().desc()).expect("a scene");
    let mut s = small_settings();
    let mut images = Vec::new();
    for threads in [2, 2, 1, 3] {
        s.threads = threads;
        let mut buf = vec![0.0f32; 8 * 6 * 4];
        let r = render_buffer(&ctx, &scene, &s, &mut buf);
        assert_eq!(r, restir_result::RESTIR_OK, "{}", ctx.error());
        let pool = ctx_pool_threads(&ctx);
        assert_eq!(
            pool,
            Some(threads as usize),
            "the context's pool after a render"
        );
        images.push(buf);
    }
    assert!(
        images.windows(2).all(|w| w[0] == w[1]),
        "the same seed gave different images on different pools"
    );
}

/// The thread count of the pool `ctx` keeps, if any.
fn ctx_pool_threads(ctx: &Ctx) -> Option<usize> {
    // SAFETY: a live context.
    let c = unsafe { &*ctx.0 };
    let guard = c.pool.lock().unwrap_or_else(|p| p.into_inner());
    guard
        .as_ref()
        .map(crate::integrators::RenderPool::requested_threads)
}
