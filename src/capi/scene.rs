//! Scenes through the C ABI: loaded from a glTF file or memory buffer, or built from arrays of
//! positions, indices, materials, punctual lights and an optional camera.

use std::ffi::c_char;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use glam::{Affine3A, Mat4, Vec3, Vec4};

use super::{
    boundary, c_str_arg, read_sized, read_versioned, restir_context, restir_result, slice_arg,
    CapiError, Versioned,
};
use crate::integrators::RenderPool;
use crate::materials::{AlphaMode, Material};
use crate::scene::{self, Camera, Instance, LoadError, Mesh, PunctualKind, PunctualLight, Scene};
use crate::world::World;

/// A scene made ready to render (its ray-tracing structure built). Create with
/// `restir_scene_load_file`, `restir_scene_load_memory` or `restir_scene_from_arrays`; free
/// with `restir_scene_free`.
pub struct restir_scene {
    /// The world (scene, lights, acceleration structure), locked only by a render (which holds
    /// the `rendering` flag): it sets the lights its settings ask for (the environment, the
    /// emitter sampling), then renders.
    world: Mutex<World>,
    /// The world's scene, for what needs no lights (camera selection, counts) without the lock.
    scene: Arc<Scene>,
    /// Warnings of the loader, one line each.
    pub(super) warnings: Vec<String>,
    /// Set while a render of this scene runs.
    pub(super) rendering: AtomicBool,
}

impl restir_scene {
    /// Builds the world of `scene` and boxes the handle. The light set is built on threads of
    /// a pool started for this call and joined before it returns.
    fn build(mut scene: Scene) -> Result<*mut restir_scene, CapiError> {
        let warnings = std::mem::take(&mut scene.warnings);
        let pool = RenderPool::new(0).map_err(|e| CapiError::Scene(e.to_string()))?;
        let world = pool
            .install(|| World::new(scene))
            .map_err(|e| CapiError::Scene(e.to_string()))?;
        drop(pool);
        Ok(Box::into_raw(Box::new(restir_scene {
            scene: Arc::clone(&world.scene),
            world: Mutex::new(world),
            warnings,
            rendering: AtomicBool::new(false),
        })))
    }

    /// The scene as loaded.
    pub(super) fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The world, for a render (which sets its lights first).
    pub(super) fn lock_world(&self) -> MutexGuard<'_, World> {
        // A poisoned lock only means a panic happened while it was held: the world is whole
        // (its setters replace fields in one assignment).
        self.world.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The C code of a loader error.
fn load_error(e: LoadError) -> CapiError {
    match e {
        LoadError::Io { .. } => CapiError::Io(e.to_string()),
        LoadError::Unsupported { .. } => CapiError::Unsupported(e.to_string()),
        LoadError::Container { .. }
        | LoadError::Json { .. }
        | LoadError::Data { .. }
        | LoadError::Image { .. } => CapiError::Parse(e.to_string()),
    }
}

/// Writes `scene` to `*out_scene` (checked for NULL before any work by the callers).
///
/// # Safety
/// `out_scene` must be non-null and writable.
unsafe fn write_scene(out_scene: *mut *mut restir_scene, scene: Scene) -> Result<(), CapiError> {
    let handle = restir_scene::build(scene)?;
    // SAFETY: non-null and writable by the caller's contract.
    unsafe { out_scene.write(handle) };
    Ok(())
}

/// Loads a `.gltf` or `.glb` file (external buffers and images relative to its folder), builds
/// its ray-tracing structure, and writes the new scene to `*out_scene`.
///
/// Errors: RESTIR_NULL_ARGUMENT, RESTIR_IO_ERROR (missing or unreadable file),
/// RESTIR_PARSE_ERROR (not valid glTF, bad data), RESTIR_UNSUPPORTED (a required extension
/// this loader lacks), RESTIR_SCENE_ERROR. `*out_scene` is written only on success.
/// Ownership: the caller owns the new scene and frees it with `restir_scene_free`; `path` is
/// only read during the call. Thread safety: may be called from any thread; calls with the
/// same context must not overlap (the context's last error would be shared).
///
/// # Safety
/// `ctx` must be NULL or a live context; `path` NULL or a nul-terminated UTF-8 string;
/// `out_scene` NULL or writable storage for one pointer.
#[no_mangle]
pub unsafe extern "C" fn restir_scene_load_file(
    ctx: *const restir_context,
    path: *const c_char,
    out_scene: *mut *mut restir_scene,
) -> restir_result {
    // SAFETY: `ctx` is NULL or live by the caller's contract.
    let ctx = unsafe { ctx.as_ref() };
    boundary(ctx, |_| {
        // SAFETY: `path` is NULL or nul-terminated by the caller's contract.
        let path = unsafe { c_str_arg(path, "path") }?;
        if out_scene.is_null() {
            return Err(CapiError::NullArgument("out_scene"));
        }
        let scene = scene::load(Path::new(path)).map_err(load_error)?;
        // SAFETY: checked non-null above; writable by the caller's contract.
        unsafe { write_scene(out_scene, scene) }
    })
}

/// Loads a glTF scene held in memory: GLB bytes, or glTF JSON whose buffers and images are
/// embedded (`data:` URIs); external URIs are a RESTIR_PARSE_ERROR. `label` (may be NULL)
/// names the scene in error messages. Writes the new scene to `*out_scene` on success only.
///
/// Ownership: the caller owns the new scene (free with `restir_scene_free`); `data` and
/// `label` are only read during the call and stay the caller's. Thread safety: as
/// `restir_scene_load_file`.
///
/// # Safety
/// `ctx` NULL or live; `data` NULL or `size` readable bytes; `label` NULL or a nul-terminated
/// string; `out_scene` NULL or writable storage for one pointer.
#[no_mangle]
pub unsafe extern "C" fn restir_scene_load_memory(
    ctx: *const restir_context,
    data: *const u8,
    size: usize,
    label: *const c_char,
    out_scene: *mut *mut restir_scene,
) -> restir_result {
    // SAFETY: `ctx` is NULL or live by the caller's contract.
    let ctx = unsafe { ctx.as_ref() };
    boundary(ctx, |_| {
        if data.is_null() {
            return Err(CapiError::NullArgument("data"));
        }
        if out_scene.is_null() {
            return Err(CapiError::NullArgument("out_scene"));
        }
        // SAFETY: `data` holds `size` bytes by the caller's contract.
        let bytes = unsafe { slice_arg(data, size, "data") }?;
        let label = if label.is_null() {
            "memory buffer"
        } else {
            // SAFETY: non-null and nul-terminated by the caller's contract.
            unsafe { c_str_arg(label, "label") }?
        };
        let scene = scene::load_from_slice(bytes, None, label).map_err(load_error)?;
        // SAFETY: checked non-null above.
        unsafe { write_scene(out_scene, scene) }
    })
}

/// Frees a scene. NULL is ignored.
///
/// Thread safety: no other call may use the scene during or after this call (in particular no
/// render of it may be running, not even one whose progress callback is calling this).
///
/// # Safety
/// `scene` must be NULL or a scene from a `restir_scene_*` constructor not yet freed.
#[no_mangle]
pub unsafe extern "C" fn restir_scene_free(scene: *mut restir_scene) {
    if scene.is_null() {
        return;
    }
    super::boundary_infallible((), || {
        // SAFETY: `scene` came from `Box::into_raw` in `restir_scene::build`, freed once.
        drop(unsafe { Box::from_raw(scene) });
    });
}

/// The number of warnings the loader reported for `scene` (skipped primitives, ignored
/// extensions, ...); 0 for a NULL scene.
///
/// Thread safety: may be called from any thread, also during a render of the scene.
///
/// # Safety
/// `scene` must be NULL or a live scene.
#[no_mangle]
pub unsafe extern "C" fn restir_scene_warning_count(scene: *const restir_scene) -> usize {
    // SAFETY: NULL or live by the caller's contract.
    match unsafe { scene.as_ref() } {
        Some(s) => s.warnings.len(),
        None => 0,
    }
}

/// The number of triangles in the scene's world (instances counted as often as they are
/// placed); 0 for a NULL scene.
///
/// Thread safety: may be called from any thread, also during a render of the scene.
///
/// # Safety
/// `scene` must be NULL or a live scene.
#[no_mangle]
pub unsafe extern "C" fn restir_scene_triangle_count(scene: *const restir_scene) -> usize {
    // SAFETY: NULL or live by the caller's contract.
    match unsafe { scene.as_ref() } {
        Some(s) => super::boundary_infallible(0, || s.scene().world_triangle_count()),
        None => 0,
    }
}

/// How a material's base colour alpha shapes its surface (the `alpha_mode` field of
/// `restir_material`; glTF's `alphaMode`). Stable values.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(clippy::enum_variant_names)]
pub enum restir_alpha_mode {
    /// The surface is solid everywhere; alpha is ignored.
    RESTIR_ALPHA_OPAQUE = 0,
    /// The surface exists where alpha >= `alpha_cutoff` and is cut away elsewhere.
    RESTIR_ALPHA_MASK = 1,
    /// Stochastic transparency: a ray meets the surface with probability alpha.
    RESTIR_ALPHA_BLEND = 2,
}

/// A glTF metallic-roughness material for `restir_scene_from_arrays`. Fields not listed
/// (textures, KHR_materials_specular) take glTF's defaults. An array of them has the stride
/// `restir_scene_desc.material_struct_size`: the struct only grows by appending fields, and a
/// caller whose materials end before a field gets its default.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct restir_material {
    /// Linear RGBA base colour, each in [0, 1].
    pub base_color: [f32; 4],
    /// Metallic factor in [0, 1].
    pub metallic: f32,
    /// Perceptual roughness in [0, 1] (GGX alpha = roughness²).
    pub roughness: f32,
    /// Emitted radiance, W/(m² sr) per channel, each >= 0 and finite.
    pub emissive: [f32; 3],
    /// Non-zero: back faces shade and emit like front faces.
    pub double_sided: u32,
    /// A `restir_alpha_mode` value; the alpha is `base_color[3]`. Default RESTIR_ALPHA_OPAQUE.
    /// (Appended in version 2, as is `alpha_cutoff`.)
    pub alpha_mode: u32,
    /// RESTIR_ALPHA_MASK: the smallest alpha that is solid, finite and >= 0 (above 1 cuts the
    /// whole surface away, which the scene reports as a warning); unused by the other modes.
    /// Default 0.5 (glTF's).
    pub alpha_cutoff: f32,
}

/// The size of the first version of `restir_material`, which ends after `double_sided`.
const MATERIAL_V1_SIZE: usize = std::mem::offset_of!(restir_material, alpha_mode);

impl Versioned for restir_material {
    const NAME: &'static str = "restir_material";
    const SIZES: &'static [usize] = &[MATERIAL_V1_SIZE, std::mem::size_of::<restir_material>()];

    /// glTF's defaults (those a glTF file's material without the field gets).
    fn defaults() -> Self {
        let d = Material::default();
        restir_material {
            base_color: d.base_color.into(),
            metallic: d.metallic,
            roughness: d.roughness,
            emissive: d.emissive.into(),
            double_sided: d.double_sided.into(),
            alpha_mode: alpha_mode_code(d.alpha_mode) as u32,
            alpha_cutoff: AlphaMode::DEFAULT_CUTOFF,
        }
    }
}

fn alpha_mode_code(mode: AlphaMode) -> restir_alpha_mode {
    match mode {
        AlphaMode::Opaque => restir_alpha_mode::RESTIR_ALPHA_OPAQUE,
        AlphaMode::Mask { .. } => restir_alpha_mode::RESTIR_ALPHA_MASK,
        AlphaMode::Blend => restir_alpha_mode::RESTIR_ALPHA_BLEND,
    }
}

/// Fills the first `struct_size` bytes of `*material` with glTF's default material (white,
/// metallic 1, roughness 1, no emission, single-sided, opaque, cutoff 0.5). Pass
/// `sizeof(restir_material)`.
///
/// Errors: RESTIR_NULL_ARGUMENT; RESTIR_INVALID_ARGUMENT when `struct_size` is not the size of
/// a version of the struct, RESTIR_UNSUPPORTED when it is larger than this library's; nothing
/// is written then. Thread safety: may be called from any thread.
///
/// # Safety
/// `material` must be NULL or point to `struct_size` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn restir_material_init(
    material: *mut restir_material,
    struct_size: usize,
) -> restir_result {
    if material.is_null() {
        return restir_result::RESTIR_NULL_ARGUMENT;
    }
    super::boundary_infallible(restir_result::RESTIR_PANIC, || {
        // SAFETY: non-null, `struct_size` writable bytes by the caller's contract.
        match unsafe {
            super::write_versioned(
                material,
                struct_size,
                restir_material::defaults(),
                "struct_size",
            )
        } {
            Ok(()) => restir_result::RESTIR_OK,
            Err(e) => e.code(),
        }
    })
}

/// Kinds of `restir_punctual_light` (the `kind` field). Stable values.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(clippy::enum_variant_names)]
pub enum restir_light_kind {
    /// Emits `intensity` W/sr in every direction from `position`.
    RESTIR_LIGHT_POINT = 0,
    /// A point light limited to a cone around `direction` (KHR_lights_punctual falloff).
    RESTIR_LIGHT_SPOT = 1,
    /// Parallel light along `direction`, irradiance `intensity` W/m².
    RESTIR_LIGHT_DIRECTIONAL = 2,
}

/// A punctual light (KHR_lights_punctual semantics, radiometric units) for
/// `restir_scene_from_arrays`.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct restir_punctual_light {
    /// A `restir_light_kind` value.
    pub kind: u32,
    /// Linear RGB colour times intensity (W/sr for point and spot, W/m² for directional), >= 0.
    pub intensity: [f32; 3],
    /// World position (point and spot; must be finite, unused for directional).
    pub position: [f32; 3],
    /// World direction the light shines along (spot and directional; normalised by the
    /// library, must be non-zero for those kinds).
    pub direction: [f32; 3],
    /// Spot: full intensity inside this angle (radians), 0 <= inner < outer.
    pub inner_cone_angle: f32,
    /// Spot: zero outside this angle (radians), at most pi/2.
    pub outer_cone_angle: f32,
    /// Distance beyond which the light contributes nothing (KHR smooth window); 0 = infinite.
    pub range: f32,
}

/// A pinhole camera for `restir_scene_from_arrays`: at `eye`, looking at `target`, with `up`
/// giving the image's upward direction.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct restir_camera {
    /// Eye position (world).
    pub eye: [f32; 3],
    /// The point the camera looks at; must differ from `eye`.
    pub target: [f32; 3],
    /// Up direction; must not be parallel to `target - eye`.
    pub up: [f32; 3],
    /// Vertical field of view in radians, in (0, pi).
    pub yfov: f32,
}

/// A scene as arrays, for `restir_scene_from_arrays`. One triangle mesh placed once (object
/// space = world space). Set `struct_size = sizeof(restir_scene_desc)` and
/// `material_struct_size = sizeof(restir_material)`. The struct only grows by appending
/// fields; `struct_size` says which version the caller has.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct restir_scene_desc {
    /// `sizeof(restir_scene_desc)` as the caller's header declares it.
    pub struct_size: u32,
    /// `3 * vertex_count` floats: x, y, z of each vertex.
    pub positions: *const f32,
    /// Number of vertices.
    pub vertex_count: usize,
    /// `3 * triangle_count` vertex indices, counter-clockwise front faces.
    pub indices: *const u32,
    /// Number of triangles (at least 1).
    pub triangle_count: usize,
    /// `triangle_count` indices into `materials`, one per triangle; NULL: all use material 0.
    pub material_indices: *const u32,
    /// `material_count` materials (at least 1).
    pub materials: *const restir_material,
    /// Number of materials.
    pub material_count: usize,
    /// `light_count` punctual lights; may be NULL when `light_count` is 0.
    pub lights: *const restir_punctual_light,
    /// Number of punctual lights.
    pub light_count: usize,
    /// The camera, or NULL for one that frames the geometry (as the CLI does for a scene
    /// without cameras).
    pub camera: *const restir_camera,
    /// The stride of `materials` in bytes: `sizeof(restir_material)` (or the size of an older
    /// version of it). 0 is an error, not a default. (Appended in version 2: a caller whose
    /// `struct_size` ends before it has materials of the first version, without alpha.)
    pub material_struct_size: u32,
}

/// The size of the first version of `restir_scene_desc`, which ends after `camera`.
const DESC_V1_SIZE: usize = std::mem::offset_of!(restir_scene_desc, material_struct_size);

impl Versioned for restir_scene_desc {
    const NAME: &'static str = "restir_scene_desc";
    const SIZES: &'static [usize] = &[DESC_V1_SIZE, std::mem::size_of::<restir_scene_desc>()];

    /// No arrays; materials of the first version for a caller of the first version.
    fn defaults() -> Self {
        restir_scene_desc {
            struct_size: std::mem::size_of::<restir_scene_desc>() as u32,
            positions: std::ptr::null(),
            vertex_count: 0,
            indices: std::ptr::null(),
            triangle_count: 0,
            material_indices: std::ptr::null(),
            materials: std::ptr::null(),
            material_count: 0,
            lights: std::ptr::null(),
            light_count: 0,
            camera: std::ptr::null(),
            material_struct_size: MATERIAL_V1_SIZE as u32,
        }
    }
}

fn finite3(v: [f32; 3], what: &str) -> Result<Vec3, CapiError> {
    let v = Vec3::from(v);
    if v.is_finite() {
        Ok(v)
    } else {
        Err(CapiError::InvalidArgument(format!(
            "{what} {v} is not finite"
        )))
    }
}

fn in_range(values: &[f32], lo: f32, hi: f32, what: &str) -> Result<(), CapiError> {
    if values.iter().all(|v| (lo..=hi).contains(v)) {
        Ok(())
    } else {
        Err(CapiError::InvalidArgument(format!(
            "{what} {values:?} is outside [{lo}, {hi}]"
        )))
    }
}

/// The material of `m`; a warning for a cutoff that cuts everything away goes to `warnings`.
fn material_from(
    m: &restir_material,
    i: usize,
    warnings: &mut Vec<String>,
) -> Result<Material, CapiError> {
    let what = |f: &str| format!("materials[{i}].{f}");
    in_range(&m.base_color, 0.0, 1.0, &what("base_color"))?;
    in_range(&[m.metallic], 0.0, 1.0, &what("metallic"))?;
    in_range(&[m.roughness], 0.0, 1.0, &what("roughness"))?;
    in_range(&m.emissive, 0.0, f32::MAX, &what("emissive"))?;
    let alpha_mode = match m.alpha_mode {
        v if v == restir_alpha_mode::RESTIR_ALPHA_OPAQUE as u32 => AlphaMode::Opaque,
        v if v == restir_alpha_mode::RESTIR_ALPHA_BLEND as u32 => AlphaMode::Blend,
        v if v == restir_alpha_mode::RESTIR_ALPHA_MASK as u32 => {
            let cutoff = m.alpha_cutoff;
            in_range(&[cutoff], 0.0, f32::MAX, &what("alpha_cutoff"))?;
            if cutoff > 1.0 {
                warnings.push(format!(
                    "{} {cutoff} is above 1, so the whole surface is cut away",
                    what("alpha_cutoff")
                ));
            }
            AlphaMode::Mask { cutoff }
        }
        v => {
            return Err(CapiError::InvalidArgument(format!(
                "{} {v} is not a restir_alpha_mode (0 opaque, 1 mask, 2 blend)",
                what("alpha_mode")
            )))
        }
    };
    Ok(Material {
        name: format!("material{i}"),
        base_color: Vec4::from(m.base_color),
        metallic: m.metallic,
        roughness: m.roughness,
        emissive: Vec3::from(m.emissive),
        double_sided: m.double_sided != 0,
        alpha_mode,
        ..Material::default()
    })
}

fn light_from(l: &restir_punctual_light, i: usize) -> Result<PunctualLight, CapiError> {
    let what = |f: &str| format!("lights[{i}].{f}");
    in_range(&l.intensity, 0.0, f32::MAX, &what("intensity"))?;
    let position = finite3(l.position, &what("position"))?;
    let direction = finite3(l.direction, &what("direction"))?;
    let kind = match l.kind {
        k if k == restir_light_kind::RESTIR_LIGHT_POINT as u32 => PunctualKind::Point,
        k if k == restir_light_kind::RESTIR_LIGHT_DIRECTIONAL as u32 => PunctualKind::Directional,
        k if k == restir_light_kind::RESTIR_LIGHT_SPOT as u32 => {
            let (inner, outer) = (l.inner_cone_angle, l.outer_cone_angle);
            if !(inner >= 0.0 && inner < outer && outer <= std::f32::consts::FRAC_PI_2) {
                return Err(CapiError::InvalidArgument(format!(
                    "lights[{i}]: cone angles inner {inner}, outer {outer} must satisfy \
                     0 <= inner < outer <= pi/2"
                )));
            }
            PunctualKind::Spot {
                inner_cone_angle: inner,
                outer_cone_angle: outer,
            }
        }
        k => {
            return Err(CapiError::InvalidArgument(format!(
                "{} {k} is not a restir_light_kind (0 point, 1 spot, 2 directional)",
                what("kind")
            )))
        }
    };
    let needs_direction = kind != PunctualKind::Point;
    let direction = match direction.try_normalize() {
        Some(d) => d,
        None if !needs_direction => Vec3::NEG_Z,
        None => {
            return Err(CapiError::InvalidArgument(format!(
                "{} {direction} has no length",
                what("direction")
            )))
        }
    };
    let range = match l.range {
        0.0 => None,
        r if r > 0.0 && r.is_finite() => Some(r),
        r => {
            return Err(CapiError::InvalidArgument(format!(
                "{} {r} must be positive and finite, or 0 for infinite",
                what("range")
            )))
        }
    };
    Ok(PunctualLight {
        name: format!("light{i}"),
        kind,
        intensity: Vec3::from(l.intensity),
        position,
        direction,
        range,
    })
}

/// The camera looking from `eye` at `target`.
fn camera_from(c: &restir_camera) -> Result<Camera, CapiError> {
    let eye = finite3(c.eye, "camera.eye")?;
    let target = finite3(c.target, "camera.target")?;
    let up = finite3(c.up, "camera.up")?;
    let forward = (target - eye)
        .try_normalize()
        .ok_or_else(|| CapiError::InvalidArgument("camera.target equals camera.eye".to_string()))?;
    if forward.cross(up).try_normalize().is_none() {
        return Err(CapiError::InvalidArgument(format!(
            "camera.up {up} is zero or parallel to the viewing direction"
        )));
    }
    if !(c.yfov > 0.0 && c.yfov < std::f32::consts::PI) {
        return Err(CapiError::InvalidArgument(format!(
            "camera.yfov {} must be in (0, pi) radians",
            c.yfov
        )));
    }
    let view = Mat4::look_at_rh(eye, target, up);
    Ok(Camera {
        name: "camera".to_string(),
        world_from_camera: Affine3A::from_mat4(view.inverse()),
        yfov: c.yfov,
    })
}

/// Reads the caller's description (of any version; see `restir_scene_desc`) and its arrays.
///
/// # Safety
/// `desc` must be non-null and point to at least `struct_size` readable bytes of a
/// `restir_scene_desc` whose pointers obey the field docs.
unsafe fn scene_from_desc(desc: *const restir_scene_desc) -> Result<Scene, CapiError> {
    // SAFETY: `desc` is non-null and readable for its `struct_size` by the contract.
    let d: restir_scene_desc = unsafe { read_sized(desc) }?;
    let material_size = d.material_struct_size as usize;
    if material_size == 0 {
        return Err(CapiError::InvalidArgument(
            "restir_scene_desc.material_struct_size is 0: set it to sizeof(restir_material)"
                .to_string(),
        ));
    }
    super::check_version::<restir_material>(
        material_size,
        "restir_scene_desc.material_struct_size",
    )?;
    let vertex_floats = d
        .vertex_count
        .checked_mul(3)
        .ok_or_else(|| CapiError::InvalidArgument("vertex_count overflows".to_string()))?;
    let index_count = d
        .triangle_count
        .checked_mul(3)
        .ok_or_else(|| CapiError::InvalidArgument("triangle_count overflows".to_string()))?;
    if d.triangle_count == 0 {
        return Err(CapiError::InvalidArgument(
            "triangle_count is 0; a scene needs at least one triangle".to_string(),
        ));
    }
    if d.material_count == 0 {
        return Err(CapiError::InvalidArgument(
            "material_count is 0; a scene needs at least one material".to_string(),
        ));
    }
    if d.vertex_count > u32::MAX as usize {
        return Err(CapiError::InvalidArgument(format!(
            "vertex_count {} exceeds 2^32 - 1",
            d.vertex_count
        )));
    }
    // SAFETY (all four): the pointers hold the documented counts by the caller's contract.
    let positions = unsafe { slice_arg(d.positions, vertex_floats, "positions") }?;
    let indices = unsafe { slice_arg(d.indices, index_count, "indices") }?;
    let materials = unsafe { material_bytes(d.materials, d.material_count, material_size) }?;
    let lights = unsafe { slice_arg(d.lights, d.light_count, "lights") }?;
    let material_indices = if d.material_indices.is_null() {
        None
    } else {
        // SAFETY: non-null, `triangle_count` entries by the caller's contract.
        Some(unsafe { slice_arg(d.material_indices, d.triangle_count, "material_indices") }?)
    };

    let positions: Vec<Vec3> = positions
        .chunks_exact(3)
        .enumerate()
        .map(|(i, p)| finite3([p[0], p[1], p[2]], &format!("positions[{i}]")))
        .collect::<Result<_, _>>()?;
    let mut triangles = Vec::with_capacity(d.triangle_count);
    for (t, tri) in indices.chunks_exact(3).enumerate() {
        if let Some(&bad) = tri.iter().find(|&&v| v as usize >= d.vertex_count) {
            return Err(CapiError::InvalidArgument(format!(
                "indices of triangle {t}: vertex {bad} >= vertex_count {}",
                d.vertex_count
            )));
        }
        triangles.push([tri[0], tri[1], tri[2]]);
    }
    let material_of_triangle = match material_indices {
        None => vec![0; d.triangle_count],
        Some(m) => {
            if let Some((t, &bad)) = m
                .iter()
                .enumerate()
                .find(|(_, &v)| v as usize >= d.material_count)
            {
                return Err(CapiError::InvalidArgument(format!(
                    "material_indices[{t}] {bad} >= material_count {}",
                    d.material_count
                )));
            }
            m.to_vec()
        }
    };
    let mut warnings = Vec::new();
    let materials = materials
        .chunks_exact(material_size)
        .enumerate()
        .map(|(i, bytes)| {
            // SAFETY: `bytes` holds one material of the caller's version, `material_size`
            // bytes (a version size, checked above).
            let m = unsafe {
                read_versioned::<restir_material>(bytes.as_ptr().cast(), material_size, "")
            }?;
            material_from(&m, i, &mut warnings)
        })
        .collect::<Result<_, _>>()?;
    let lights = lights
        .iter()
        .enumerate()
        .map(|(i, l)| light_from(l, i))
        .collect::<Result<_, _>>()?;
    // SAFETY: NULL or one readable camera by the caller's contract.
    let cameras = match unsafe { d.camera.as_ref() } {
        Some(c) => vec![camera_from(c)?],
        None => Vec::new(),
    };
    Ok(Scene {
        meshes: vec![Mesh {
            name: "mesh".to_string(),
            positions,
            indices: triangles,
            material_of_triangle,
            ..Mesh::default()
        }],
        instances: vec![Instance {
            mesh: 0,
            world_from_object: Affine3A::IDENTITY,
            name: "instance".to_string(),
        }],
        materials,
        lights,
        cameras,
        warnings,
        ..Scene::default()
    })
}

/// The caller's `count` materials of `size` bytes each as bytes, checking for NULL (allowed
/// only when `count` is 0), alignment and a byte size that overflows.
///
/// # Safety
/// When `count > 0`, `p` must point to `count * size` readable bytes that stay valid and
/// unmodified for `'a`.
unsafe fn material_bytes<'a>(
    p: *const restir_material,
    count: usize,
    size: usize,
) -> Result<&'a [u8], CapiError> {
    if count > 0 && (p as usize) % std::mem::align_of::<restir_material>() != 0 {
        return Err(CapiError::InvalidArgument(format!(
            "`materials` is not aligned to {} bytes",
            std::mem::align_of::<restir_material>()
        )));
    }
    let bytes = count.checked_mul(size).ok_or_else(|| {
        CapiError::InvalidArgument(format!("`materials`: {count} materials overflow"))
    })?;
    // SAFETY: `bytes` readable bytes at `p` by the caller's contract.
    unsafe { slice_arg(p.cast::<u8>(), bytes, "materials") }
}

/// Builds a scene from arrays (see `restir_scene_desc`), validating every index and value,
/// and writes it to `*out_scene` on success only.
///
/// Errors: RESTIR_NULL_ARGUMENT (a NULL pointer whose count is non-zero), RESTIR_INVALID_ARGUMENT
/// (an index out of range, a non-finite or out-of-range value, a bad `struct_size`),
/// RESTIR_UNSUPPORTED (`struct_size` from a newer header), RESTIR_SCENE_ERROR.
/// Ownership: the library copies everything it needs; the arrays stay the caller's and may be
/// freed after the call. The caller owns the new scene (free with `restir_scene_free`).
/// Thread safety: as `restir_scene_load_file`.
///
/// # Safety
/// `ctx` NULL or live; `desc` NULL or a readable `restir_scene_desc` whose pointers hold the
/// counts it states; `out_scene` NULL or writable storage for one pointer.
#[no_mangle]
pub unsafe extern "C" fn restir_scene_from_arrays(
    ctx: *const restir_context,
    desc: *const restir_scene_desc,
    out_scene: *mut *mut restir_scene,
) -> restir_result {
    // SAFETY: `ctx` is NULL or live by the caller's contract.
    let ctx = unsafe { ctx.as_ref() };
    boundary(ctx, |_| {
        if desc.is_null() {
            return Err(CapiError::NullArgument("desc"));
        }
        if out_scene.is_null() {
            return Err(CapiError::NullArgument("out_scene"));
        }
        // SAFETY: non-null; contents by the caller's contract.
        let scene = unsafe { scene_from_desc(desc) }?;
        // SAFETY: checked non-null above.
        unsafe { write_scene(out_scene, scene) }
    })
}
