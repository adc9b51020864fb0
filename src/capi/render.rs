//! Rendering through the C ABI: the versioned settings struct, rendering into a caller's RGBA
//! float buffer or to an EXR file, and the progress callback.
//!
//! The settings map onto `RenderSettings` exactly as the `restir render` command line does
//! (same defaults, same camera selection), so the same scene, size, samples and seed give the
//! same image bit for bit.

use std::ffi::{c_char, c_float, c_int, c_void};

use super::scene::restir_scene;
use super::{boundary, c_str_arg, restir_context, restir_result, BusyGuard, CapiError};
use crate::film::{self, Image};
use crate::integrators::{self, Budget, IntegratorSettings, PathSettings, RenderSettings};
use crate::lights::LightSamplerKind;
use crate::sampling::sampler::SamplerKind;
use crate::scene::select_camera;

/// Largest accepted image side in pixels (the command line's limit).
pub const RESTIR_MAX_IMAGE_SIDE: u32 = 16384;

use crate::integrators::{DEFAULT_HEIGHT, DEFAULT_SPP, DEFAULT_WIDTH};

// The header needs a literal; it must equal the renderer's limit.
const _: () = assert!(RESTIR_MAX_IMAGE_SIDE == crate::integrators::MAX_IMAGE_SIDE);

/// Integrators (the `integrator` field of `restir_render_settings`). Stable values.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(clippy::enum_variant_names)]
pub enum restir_integrator {
    /// The reference path tracer (next-event estimation with MIS).
    RESTIR_INTEGRATOR_PATH = 0,
    /// ReSTIR direct illumination with its default settings (`max_depth` must stay at its
    /// default: it applies to the path tracer and RESTIR_INTEGRATOR_RESTIR only).
    RESTIR_INTEGRATOR_RESTIR_DI = 1,
    /// ReSTIR DI for the direct light and ReSTIR GI for the indirect light, with their default
    /// settings: the complete image, converging to the path tracer's at the same `max_depth`.
    RESTIR_INTEGRATOR_RESTIR = 2,
}

/// Light samplers for next-event estimation (the `light_sampler` field). Stable values.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(clippy::enum_variant_names)]
pub enum restir_light_sampler {
    /// Every light equally likely.
    RESTIR_LIGHT_SAMPLER_UNIFORM = 0,
    /// Lights chosen in proportion to their power.
    RESTIR_LIGHT_SAMPLER_POWER = 1,
    /// A light BVH choosing lights by their importance at the shading point (ReSTIR DI then
    /// draws its light candidates without light tiles).
    RESTIR_LIGHT_SAMPLER_TREE = 2,
}

/// Samplers of the pixels' uniform numbers (the `sampler` field). Stable values.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(clippy::enum_variant_names)]
pub enum restir_sampler {
    /// Independent uniform numbers.
    RESTIR_SAMPLER_INDEPENDENT = 0,
    /// Owen-scrambled Sobol' points.
    RESTIR_SAMPLER_SOBOL = 1,
}

/// Progress callback: called after every iteration with the fraction of the budget spent, in
/// [0, 1], on the thread that called the render function. Return non-zero to cancel the render
/// (the call then returns RESTIR_CANCELLED and writes nothing). It must not throw or unwind.
pub type restir_progress_fn =
    Option<unsafe extern "C" fn(user: *mut c_void, fraction: c_float) -> c_int>;

/// Render settings. Fill with `restir_render_settings_default`, then change fields. The struct
/// only grows by appending fields; `struct_size` says which version the caller has.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct restir_render_settings {
    /// `sizeof(restir_render_settings)`, set by `restir_render_settings_default`.
    pub struct_size: u32,
    /// Image width in pixels, 1 to 16384. Default 640.
    pub width: u32,
    /// Image height in pixels, 1 to 16384. Default 360.
    pub height: u32,
    /// Samples (iterations) per pixel. Default 16. Must be 0 when `time_seconds` is set.
    pub spp: u32,
    /// When > 0, render for this many seconds (at least one iteration) instead of `spp`
    /// samples. Default 0.
    pub time_seconds: f64,
    /// Seed of every random number; the same seed gives the same image for any thread count.
    /// Default 0.
    pub seed: u64,
    /// Worker threads; 0 uses every core. Default 0.
    pub threads: u32,
    /// A `restir_integrator` value. Default RESTIR_INTEGRATOR_PATH.
    pub integrator: u32,
    /// Longest path in bounces (1 = direct lighting only), for the path tracer and
    /// RESTIR_INTEGRATOR_RESTIR. Default 8.
    pub max_depth: u32,
    /// A `restir_light_sampler` value. Default RESTIR_LIGHT_SAMPLER_POWER.
    pub light_sampler: u32,
    /// The camera by name or index (as the command line's `--camera`), or NULL for the scene's
    /// first camera, or a camera framing the scene when it has none. Default NULL. Only read
    /// during the render call.
    pub camera: *const c_char,
    /// A `restir_sampler` value. Default RESTIR_SAMPLER_SOBOL. (Appended in version 2: a
    /// caller whose `struct_size` ends before it gets the default.)
    pub sampler: u32,
}

/// `struct_size` of the first version of `restir_render_settings`, which ends after `camera`.
const SETTINGS_V1_SIZE: usize = std::mem::offset_of!(restir_render_settings, sampler);

impl restir_render_settings {
    /// The defaults: the command line's, from the same `Default` impls.
    fn defaults() -> restir_render_settings {
        let path = PathSettings::default();
        restir_render_settings {
            struct_size: std::mem::size_of::<restir_render_settings>() as u32,
            width: DEFAULT_WIDTH,
            height: DEFAULT_HEIGHT,
            spp: DEFAULT_SPP,
            time_seconds: 0.0,
            seed: 0,
            threads: 0,
            integrator: restir_integrator::RESTIR_INTEGRATOR_PATH as u32,
            max_depth: path.max_depth,
            light_sampler: light_sampler_code(path.light_sampler) as u32,
            camera: std::ptr::null(),
            sampler: sampler_code(SamplerKind::default()) as u32,
        }
    }
}

pub(super) fn sampler_code(kind: SamplerKind) -> restir_sampler {
    match kind {
        SamplerKind::Independent => restir_sampler::RESTIR_SAMPLER_INDEPENDENT,
        SamplerKind::Sobol => restir_sampler::RESTIR_SAMPLER_SOBOL,
    }
}

fn light_sampler_code(kind: LightSamplerKind) -> restir_light_sampler {
    match kind {
        LightSamplerKind::Uniform => restir_light_sampler::RESTIR_LIGHT_SAMPLER_UNIFORM,
        LightSamplerKind::Power => restir_light_sampler::RESTIR_LIGHT_SAMPLER_POWER,
        LightSamplerKind::Tree => restir_light_sampler::RESTIR_LIGHT_SAMPLER_TREE,
    }
}

/// Fills `*settings` with the defaults (those of the `restir render` command line) and sets
/// `struct_size`. Writes exactly `sizeof(restir_render_settings)` bytes of this version: a
/// later version that grows the struct adds a new function rather than changing this one.
///
/// Errors: RESTIR_NULL_ARGUMENT. Thread safety: may be called from any thread.
///
/// # Safety
/// `settings` must be NULL or point to writable storage for one `restir_render_settings`.
#[no_mangle]
pub unsafe extern "C" fn restir_render_settings_default(
    settings: *mut restir_render_settings,
) -> restir_result {
    if settings.is_null() {
        return restir_result::RESTIR_NULL_ARGUMENT;
    }
    super::boundary_infallible(restir_result::RESTIR_PANIC, || {
        let d = restir_render_settings::defaults();
        // SAFETY: non-null and writable by the caller's contract; unaligned writes are fine.
        unsafe { settings.write_unaligned(d) };
        restir_result::RESTIR_OK
    })
}

/// Reads the caller's settings after checking `struct_size`.
///
/// # Safety
/// `settings` must be non-null and point to at least `struct_size` readable bytes.
unsafe fn read_settings(
    settings: *const restir_render_settings,
) -> Result<restir_render_settings, CapiError> {
    // SAFETY: non-null; the first field is always readable by the caller's contract.
    let struct_size = unsafe { settings.cast::<u32>().read_unaligned() } as usize;
    let ours = std::mem::size_of::<restir_render_settings>();
    if struct_size == SETTINGS_V1_SIZE {
        // A version-1 caller: its fields, and the defaults of the fields appended since.
        let mut s = restir_render_settings::defaults();
        // SAFETY: the caller's `struct_size` bytes are readable, `s` has more than that many
        // writable bytes, and the two do not overlap; every field of version 1 lies within
        // them and takes any bit pattern the caller's struct holds.
        unsafe {
            std::ptr::copy_nonoverlapping(
                settings.cast::<u8>(),
                (&mut s as *mut restir_render_settings).cast::<u8>(),
                struct_size,
            )
        };
        return Ok(s);
    }
    if struct_size < ours {
        return Err(CapiError::InvalidArgument(format!(
            "restir_render_settings.struct_size {struct_size} is smaller than {ours}; fill the \
             struct with restir_render_settings_default"
        )));
    }
    if struct_size > ours {
        return Err(CapiError::Unsupported(format!(
            "restir_render_settings.struct_size {struct_size} is larger than this library's \
             {ours}: the header is newer than the library"
        )));
    }
    // SAFETY: `struct_size` bytes (the whole struct) are readable.
    Ok(unsafe { settings.read_unaligned() })
}

/// Maps the C settings onto `RenderSettings` for `scene`, as the command line does.
///
/// # Safety
/// `s.camera` must be NULL or a nul-terminated string.
pub(super) unsafe fn render_settings(
    s: &restir_render_settings,
    scene: &restir_scene,
) -> Result<RenderSettings, CapiError> {
    for (name, v) in [("width", s.width), ("height", s.height)] {
        if v == 0 || v > RESTIR_MAX_IMAGE_SIDE {
            return Err(CapiError::InvalidArgument(format!(
                "settings.{name} {v} is out of range (1 to {RESTIR_MAX_IMAGE_SIDE})"
            )));
        }
    }
    let t = s.time_seconds;
    let budget = if t != 0.0 {
        if !(t > 0.0 && t.is_finite()) {
            return Err(CapiError::InvalidArgument(format!(
                "settings.time_seconds {t} must be a positive number of seconds (or 0 to use spp)"
            )));
        }
        if s.spp != 0 {
            return Err(CapiError::InvalidArgument(format!(
                "settings.spp is {} and time_seconds {t}: set spp to 0 to render by time",
                s.spp
            )));
        }
        Budget::Seconds(t)
    } else {
        if s.spp == 0 {
            return Err(CapiError::InvalidArgument(
                "settings.spp must be at least 1 (or time_seconds > 0)".to_string(),
            ));
        }
        Budget::Samples(s.spp)
    };
    let light_sampler = match s.light_sampler {
        v if v == restir_light_sampler::RESTIR_LIGHT_SAMPLER_UNIFORM as u32 => {
            LightSamplerKind::Uniform
        }
        v if v == restir_light_sampler::RESTIR_LIGHT_SAMPLER_POWER as u32 => {
            LightSamplerKind::Power
        }
        v if v == restir_light_sampler::RESTIR_LIGHT_SAMPLER_TREE as u32 => LightSamplerKind::Tree,
        v => {
            return Err(CapiError::InvalidArgument(format!(
                "settings.light_sampler {v} is not a restir_light_sampler (0 uniform, 1 power, 2 \
                 tree)"
            )))
        }
    };
    let sampler = match s.sampler {
        v if v == restir_sampler::RESTIR_SAMPLER_INDEPENDENT as u32 => SamplerKind::Independent,
        v if v == restir_sampler::RESTIR_SAMPLER_SOBOL as u32 => SamplerKind::Sobol,
        v => {
            return Err(CapiError::InvalidArgument(format!(
                "settings.sampler {v} is not a restir_sampler (0 independent, 1 sobol)"
            )))
        }
    };
    let integrator = match s.integrator {
        v if v == restir_integrator::RESTIR_INTEGRATOR_PATH as u32 => {
            IntegratorSettings::Path(PathSettings {
                max_depth: s.max_depth,
                light_sampler,
                ..PathSettings::default()
            })
        }
        v if v == restir_integrator::RESTIR_INTEGRATOR_RESTIR_DI as u32 => {
            if s.max_depth != PathSettings::default().max_depth {
                return Err(CapiError::InvalidArgument(format!(
                    "settings.max_depth {} applies to the path tracer; ReSTIR DI is direct \
                     lighting only (leave max_depth at its default)",
                    s.max_depth
                )));
            }
            let r = integrators::RestirDiSettings::default().with_light_sampler(light_sampler);
            r.validate()
                .map_err(|e| CapiError::InvalidArgument(e.to_string()))?;
            IntegratorSettings::RestirDi(r)
        }
        v if v == restir_integrator::RESTIR_INTEGRATOR_RESTIR as u32 => {
            let di = integrators::RestirDiSettings::default().with_light_sampler(light_sampler);
            let gi = integrators::RestirGiSettings {
                max_depth: s.max_depth,
                light_sampler,
                ..integrators::RestirGiSettings::default()
            };
            di.validate()
                .map_err(|e| CapiError::InvalidArgument(e.to_string()))?;
            gi.validate()
                .map_err(|e| CapiError::InvalidArgument(e.to_string()))?;
            IntegratorSettings::Restir(integrators::RestirSettings { di, gi })
        }
        v => {
            return Err(CapiError::InvalidArgument(format!(
                "settings.integrator {v} is not a restir_integrator (0 path, 1 restir-di, 2 \
                 restir)"
            )))
        }
    };
    let threads = usize::try_from(s.threads)
        .map_err(|_| CapiError::InvalidArgument(format!("settings.threads {}", s.threads)))?;
    let wanted = if s.camera.is_null() {
        None
    } else {
        // SAFETY: non-null and nul-terminated by the caller's contract.
        Some(unsafe { c_str_arg(s.camera, "settings.camera") }?)
    };
    let world_scene = &scene.world.scene;
    let camera = select_camera(&world_scene.cameras, wanted, &world_scene.bounds())
        .map_err(|e| CapiError::InvalidArgument(e.to_string()))?;
    Ok(RenderSettings {
        width: s.width,
        height: s.height,
        budget,
        seed: s.seed,
        threads,
        camera,
        aovs: Default::default(),
        integrator,
        sampler,
    })
}

/// Renders `scene`; marks the context and the scene busy for the duration.
///
/// # Safety
/// `scene` and `settings` must be NULL or live/readable; `progress` must be NULL or a callback
/// safe to call with `user`.
unsafe fn render_image(
    ctx: &restir_context,
    scene: *const restir_scene,
    settings: *const restir_render_settings,
    progress: restir_progress_fn,
    user: *mut c_void,
    check_output: impl FnOnce(&RenderSettings) -> Result<(), CapiError>,
) -> Result<Image, CapiError> {
    // SAFETY: NULL or live by the caller's contract; scenes are only used through `&`.
    let scene = unsafe { scene.as_ref() }.ok_or(CapiError::NullArgument("scene"))?;
    if settings.is_null() {
        return Err(CapiError::NullArgument("settings"));
    }
    // SAFETY: non-null, readable by the caller's contract.
    let s = unsafe { read_settings(settings) }?;
    // SAFETY: `s.camera` is NULL or nul-terminated by the caller's contract.
    let rs = unsafe { render_settings(&s, scene) }?;
    check_output(&rs)?;
    let _ctx_busy = ctx.begin_render()?;
    let _scene_busy = BusyGuard::acquire(&scene.rendering, "scene")?;
    let out = ctx
        .with_pool(rs.threads, |pool| {
            integrators::render_on(pool, &scene.world, &rs, &mut |p| match progress {
                None => true,
                // SAFETY: the caller passed a callback valid with `user`.
                Some(f) => (unsafe { f(user, p.fraction as f32) }) == 0,
            })
        })
        .and_then(|r| r)
        .map_err(|e| CapiError::Render(e.to_string()))?;
    if out.stats.cancelled {
        return Err(CapiError::Cancelled {
            iterations: out.stats.iterations,
        });
    }
    Ok(out.image)
}

/// Renders `scene` into the caller's buffer: `width × height` RGBA pixels of 32-bit floats,
/// row-major, top row first, linear radiance in RGB and A = 1. `rgba_len` is the buffer's
/// size in floats and must be at least `width × height × 4`; only that many are written, and
/// only on success.
///
/// Errors: RESTIR_NULL_ARGUMENT, RESTIR_INVALID_ARGUMENT (settings), RESTIR_UNSUPPORTED,
/// RESTIR_BUFFER_TOO_SMALL, RESTIR_RENDER_ERROR, RESTIR_CANCELLED (the callback returned
/// non-zero), RESTIR_BUSY (the context or the scene is already rendering).
/// Ownership: nothing changes hands; `rgba`, `settings` and `user` stay the caller's.
/// Thread safety: renders of different scenes with different contexts may run at the same
/// time on different threads; a second render with a context or a scene that is rendering
/// returns RESTIR_BUSY (also from inside the progress callback). The scene and context must
/// stay alive until the call returns.
///
/// # Safety
/// `ctx` NULL or live; `scene` NULL or live; `settings` NULL or a readable settings struct of
/// `struct_size` bytes; `rgba` NULL or `rgba_len` writable floats not accessed by anyone else
/// during the call; `progress` NULL or a function safe to call with `user`.
#[no_mangle]
pub unsafe extern "C" fn restir_render_to_buffer(
    ctx: *const restir_context,
    scene: *const restir_scene,
    settings: *const restir_render_settings,
    rgba: *mut f32,
    rgba_len: usize,
    progress: restir_progress_fn,
    user: *mut c_void,
) -> restir_result {
    // SAFETY: `ctx` is NULL or live by the caller's contract.
    let ctx = unsafe { ctx.as_ref() };
    boundary(ctx, |ctx| {
        let mut needed = 0usize;
        let check = |rs: &RenderSettings| {
            if rgba.is_null() {
                return Err(CapiError::NullArgument("rgba"));
            }
            needed = (rs.width as usize)
                .checked_mul(rs.height as usize)
                .and_then(|n| n.checked_mul(4))
                .ok_or_else(|| CapiError::InvalidArgument("image too large".to_string()))?;
            if rgba_len < needed {
                return Err(CapiError::BufferTooSmall {
                    needed,
                    got: rgba_len,
                });
            }
            if (rgba as usize) % std::mem::align_of::<f32>() != 0 {
                return Err(CapiError::InvalidArgument(
                    "`rgba` is not aligned to 4 bytes".to_string(),
                ));
            }
            Ok(())
        };
        // SAFETY: pointers by the caller's contract.
        let image = unsafe { render_image(ctx, scene, settings, progress, user, check) }?;
        let rgb = image.rgb().map_err(|e| CapiError::Render(e.to_string()))?;
        debug_assert_eq!(rgb.len() * 4, needed);
        // SAFETY: non-null, aligned and at least `needed` floats (checked before
        // rendering); exclusive for the call by the caller's contract.
        let out = unsafe { std::slice::from_raw_parts_mut(rgba, needed) };
        for (px, c) in out.chunks_exact_mut(4).zip(&rgb) {
            px.copy_from_slice(&[c[0], c[1], c[2], 1.0]);
        }
        Ok(())
    })
}

/// Renders `scene` and writes an OpenEXR file at `path` (32-bit float R, G, B, lossless),
/// the same file the `restir render` command line writes for the same settings. The file is
/// written only on success.
///
/// Errors: as `restir_render_to_buffer` (without RESTIR_BUFFER_TOO_SMALL), plus
/// RESTIR_IO_ERROR when the file cannot be written. Ownership: `path` is only read during the
/// call. Thread safety: as `restir_render_to_buffer`.
///
/// # Safety
/// As `restir_render_to_buffer`; `path` NULL or a nul-terminated UTF-8 string.
#[no_mangle]
pub unsafe extern "C" fn restir_render_to_exr(
    ctx: *const restir_context,
    scene: *const restir_scene,
    settings: *const restir_render_settings,
    path: *const c_char,
    progress: restir_progress_fn,
    user: *mut c_void,
) -> restir_result {
    // SAFETY: `ctx` is NULL or live by the caller's contract.
    let ctx = unsafe { ctx.as_ref() };
    boundary(ctx, |ctx| {
        // SAFETY: NULL or nul-terminated by the caller's contract.
        let path = unsafe { c_str_arg(path, "path") }?;
        // SAFETY: pointers by the caller's contract.
        let image = unsafe { render_image(ctx, scene, settings, progress, user, |_| Ok(())) }?;
        film::write_exr(&image, path).map_err(|e| CapiError::Io(e.to_string()))
    })
}
