//! Rendering through the C ABI: the versioned settings struct, rendering into a caller's RGBA
//! float buffer or to an EXR file, and the progress callback.
//!
//! The settings map onto `RenderSettings` and the scene's lights (environment, emitter
//! sampling) exactly as the `restir render` command line does (same defaults, same checks,
//! same camera selection), so the same scene, size, samples and seed give the same image bit
//! for bit. Each render sets the scene's lights to its own settings before it starts.

use std::ffi::{c_char, c_float, c_int, c_void};
use std::path::Path;

use glam::Vec3;

use super::restir_settings::{di_settings, gi_settings, restir_di_settings, restir_gi_settings};
use super::scene::restir_scene;
use super::{
    boundary, c_str_arg, read_sized, restir_context, restir_result, BusyGuard, CapiError, Versioned,
};
use crate::film::{self, AovSet, Image};
use crate::integrators::{
    self, Budget, IntegratorSettings, PathSettings, RenderError, RenderOutput, RenderSettings,
};
use crate::lights::{
    EmitterSampling, Environment, EnvironmentError, EnvironmentSettings, LightSamplerKind,
};
use crate::sampling::sampler::SamplerKind;
use crate::scene::select_camera;
use crate::world::World;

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
    /// Each part's own default, as the command line without `--light-sampler`: today the tree
    /// for every part (next-event estimation on paths, ReSTIR DI's light candidates).
    RESTIR_LIGHT_SAMPLER_DEFAULT = 3,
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

/// How points are drawn on emitters with an emissive texture (the `emitter_sampling` field;
/// the command line's `--emitter-sampling`). Stable values.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(clippy::enum_variant_names)]
pub enum restir_emitter_sampling {
    /// By texel: cells of each textured emitter in proportion to the emission they hold, and
    /// its power from the texels it covers.
    RESTIR_EMITTER_SAMPLING_TEXEL = 0,
    /// Uniformly by area, with the power of the texture's mean (for comparisons).
    RESTIR_EMITTER_SAMPLING_UNIFORM = 1,
}

/// Progress callback: called after every iteration with the fraction of the budget spent, in
/// [0, 1], on the thread that called the render function. Return non-zero to cancel the render
/// (`restir_render_to_buffer` and `restir_render_to_exr` then return RESTIR_CANCELLED and write
/// nothing; `restir_render` succeeds with the iterations done and says `cancelled` in its
/// statistics). It must not throw or unwind.
pub type restir_progress_fn =
    Option<unsafe extern "C" fn(user: *mut c_void, fraction: c_float) -> c_int>;

/// Render settings. Fill with `restir_render_settings_init(&s, sizeof s)`, then change fields.
/// The struct only grows by appending fields; `struct_size` says which version the caller has.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct restir_render_settings {
    /// `sizeof(restir_render_settings)`, set by `restir_render_settings_init` (the size of
    /// version 2 by `restir_render_settings_default`).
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
    /// A `restir_light_sampler` value. Default RESTIR_LIGHT_SAMPLER_DEFAULT.
    pub light_sampler: u32,
    /// The camera by name or index (as the command line's `--camera`), or NULL for the scene's
    /// first camera, or a camera framing the scene when it has none. Default NULL. Only read
    /// during the render call.
    pub camera: *const c_char,
    /// A `restir_sampler` value. Default RESTIR_SAMPLER_SOBOL. (Appended in version 2: a
    /// caller whose `struct_size` ends before it gets the default.)
    pub sampler: u32,
    /// ReSTIR DI options (see `restir_di_settings`), for RESTIR_INTEGRATOR_RESTIR_DI and
    /// RESTIR_INTEGRATOR_RESTIR; NULL for the defaults. Must be NULL for the path tracer. Only
    /// read during the render call. Default NULL. (Appended in version 3, as are the fields
    /// after it: a caller whose `struct_size` ends before them gets their defaults.)
    pub restir_di: *const restir_di_settings,
    /// ReSTIR GI options (see `restir_gi_settings`), for RESTIR_INTEGRATOR_RESTIR; NULL for the
    /// defaults. Must be NULL for the other integrators. Only read during the render call.
    /// Default NULL.
    pub restir_gi: *const restir_gi_settings,
    /// AOV layers to record beside the colour: a comma list of the command line's `--aov`
    /// names (albedo, normal, depth, direct, indirect; m, w, light with a ReSTIR integrator;
    /// gi.m, gi.w with RESTIR_INTEGRATOR_RESTIR), or NULL or "" for none. `restir_render_to_exr`
    /// and `restir_render_result_write_exr` write them into the file, `restir_render` makes them
    /// readable with `restir_render_result_copy_layer`; `restir_render_to_buffer` (colour only)
    /// rejects them. Only read during the render call. Default NULL.
    pub aovs: *const c_char,
    /// Environment light (the command line's `--env`): the path of an equirectangular
    /// (latitude-longitude) map of linear RGB radiance in W/(m² sr), `.exr` (channels R, G, B)
    /// or `.hdr` (Radiance RGBE), whose top row is +Y, whose centre looks along +X and u = 0.75
    /// along +Z; NULL for none. Must be NULL when `background` is set. The file is read by
    /// every render call (RESTIR_IO_ERROR when it cannot be read, RESTIR_PARSE_ERROR when it is
    /// not a valid map). Default NULL. (Appended in version 4, as are the fields after it: a
    /// caller whose `struct_size` ends before them gets their defaults.)
    pub env: *const c_char,
    /// Multiplier of the `env` map's radiance, finite and >= 0 (`--env-strength`); must stay
    /// at its default when `env` is NULL. Default 1.
    pub env_strength: f32,
    /// Rotation of the `env` map about +Y in degrees, finite (`--env-rotate`; right-handed: 90
    /// turns the map's centre from +X to -Z); must stay at its default when `env` is NULL.
    /// Default 0.
    pub env_rotate_degrees: f32,
    /// A constant sky instead of a map (`--background`): NULL for none, or 3 floats of linear
    /// RGB radiance in W/(m² sr), each finite and >= 0. Must be NULL when `env` is set. Only
    /// read during the render call. Default NULL.
    pub background: *const f32,
    /// A `restir_emitter_sampling` value. Default RESTIR_EMITTER_SAMPLING_TEXEL.
    pub emitter_sampling: u32,
}

/// `struct_size` of the first version of `restir_render_settings`, which ends after `camera`.
const SETTINGS_V1_SIZE: usize = std::mem::offset_of!(restir_render_settings, sampler);
/// `struct_size` of the second version, which ends after `sampler` (and its padding).
const SETTINGS_V2_SIZE: usize = std::mem::offset_of!(restir_render_settings, restir_di);
/// `struct_size` of the third version, which ends after `aovs`.
const SETTINGS_V3_SIZE: usize = std::mem::offset_of!(restir_render_settings, env);

// Version 3 begins where a C compiler ends version 2: after `sampler`, padded to the struct's
// alignment (a platform where this fails would need an explicit padding field).
const _: () = assert!(
    SETTINGS_V2_SIZE
        == (std::mem::offset_of!(restir_render_settings, sampler) + 4)
            .next_multiple_of(std::mem::align_of::<restir_render_settings>())
);
// Version 4 begins where a C compiler ends version 3: right after `aovs` (a pointer, so no
// padding between them).
const _: () = assert!(
    SETTINGS_V3_SIZE
        == (std::mem::offset_of!(restir_render_settings, aovs)
            + std::mem::size_of::<*const c_char>())
        .next_multiple_of(std::mem::align_of::<restir_render_settings>())
);

impl Versioned for restir_render_settings {
    const NAME: &'static str = "restir_render_settings";
    const SIZES: &'static [usize] = &[
        SETTINGS_V1_SIZE,
        SETTINGS_V2_SIZE,
        SETTINGS_V3_SIZE,
        std::mem::size_of::<restir_render_settings>(),
    ];

    /// The defaults: the command line's, from the same `Default` impls.
    fn defaults() -> restir_render_settings {
        let path = PathSettings::default();
        let env = EnvironmentSettings::default();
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
            light_sampler: restir_light_sampler::RESTIR_LIGHT_SAMPLER_DEFAULT as u32,
            camera: std::ptr::null(),
            sampler: sampler_code(SamplerKind::default()) as u32,
            restir_di: std::ptr::null(),
            restir_gi: std::ptr::null(),
            aovs: std::ptr::null(),
            env: std::ptr::null(),
            env_strength: env.strength,
            env_rotate_degrees: env.rotate_degrees,
            background: std::ptr::null(),
            emitter_sampling: emitter_sampling_code(EmitterSampling::default()) as u32,
        }
    }
}

pub(super) fn sampler_code(kind: SamplerKind) -> restir_sampler {
    match kind {
        SamplerKind::Independent => restir_sampler::RESTIR_SAMPLER_INDEPENDENT,
        SamplerKind::Sobol => restir_sampler::RESTIR_SAMPLER_SOBOL,
    }
}

pub(super) fn emitter_sampling_code(sampling: EmitterSampling) -> restir_emitter_sampling {
    match sampling {
        EmitterSampling::Texel => restir_emitter_sampling::RESTIR_EMITTER_SAMPLING_TEXEL,
        EmitterSampling::Uniform => restir_emitter_sampling::RESTIR_EMITTER_SAMPLING_UNIFORM,
    }
}

/// Fills `*settings` with the defaults of version 2 of the struct (those of the
/// `restir render` command line) and sets `struct_size` to that version's size: it writes the
/// fields up to `sampler` and nothing after them, as it always has, so a program built against
/// an older header stays safe. New code calls `restir_render_settings_init(&s, sizeof s)`,
/// which also fills the fields appended since (a struct filled here renders with their
/// defaults, whatever they hold).
///
/// Errors: RESTIR_NULL_ARGUMENT. Thread safety: may be called from any thread.
///
/// # Safety
/// `settings` must be NULL or point to writable storage for a version-2
/// `restir_render_settings` (the fields up to `sampler`).
#[no_mangle]
pub unsafe extern "C" fn restir_render_settings_default(
    settings: *mut restir_render_settings,
) -> restir_result {
    // SAFETY: NULL or the version-2 size writable by the caller's contract.
    unsafe { super::init_struct(settings, SETTINGS_V2_SIZE) }
}

/// Fills the first `struct_size` bytes of `*settings` with the defaults (those of the
/// `restir render` command line) and sets `struct_size`. Pass `sizeof(restir_render_settings)`.
///
/// Errors: RESTIR_NULL_ARGUMENT; RESTIR_INVALID_ARGUMENT when `struct_size` is not the size of a
/// version of the struct, RESTIR_UNSUPPORTED when it is larger than this library's (a header
/// newer than the library); nothing is written then. Thread safety: may be called from any
/// thread.
///
/// # Safety
/// `settings` must be NULL or point to `struct_size` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn restir_render_settings_init(
    settings: *mut restir_render_settings,
    struct_size: usize,
) -> restir_result {
    // SAFETY: NULL or `struct_size` writable bytes by the caller's contract.
    unsafe { super::init_struct(settings, struct_size) }
}

/// A render the C settings ask for: the renderer's settings, and the lights to set on the
/// scene's world before it starts.
pub(super) struct RenderRequest {
    /// The renderer's settings.
    pub(super) settings: RenderSettings,
    /// The environment light, loaded (`env` or `background`), or none.
    pub(super) environment: Option<Environment>,
    /// How textured emitters are sampled.
    pub(super) emitter_sampling: EmitterSampling,
}

/// The C code of an error loading or checking an environment light.
fn environment_error(field: &str, e: EnvironmentError) -> CapiError {
    let message = format!("settings.{field}: {e}");
    match e {
        EnvironmentError::Io { .. } => CapiError::Io(message),
        EnvironmentError::File { .. } | EnvironmentError::Exr(_) => CapiError::Parse(message),
        EnvironmentError::Strength(_)
        | EnvironmentError::Rotation(_)
        | EnvironmentError::Invalid(_) => CapiError::InvalidArgument(message),
    }
}

/// The environment light `s.env` or `s.background` asks for, checked and loaded as the
/// command line's `--env`, `--env-strength`, `--env-rotate` and `--background` are.
///
/// # Safety
/// `s.env` must be NULL or a nul-terminated string, `s.background` NULL or 3 readable floats.
unsafe fn environment(s: &restir_render_settings) -> Result<Option<Environment>, CapiError> {
    let settings = EnvironmentSettings {
        strength: s.env_strength,
        rotate_degrees: s.env_rotate_degrees,
    };
    settings.validate().map_err(|e| {
        let field = match e {
            EnvironmentError::Strength(_) => "env_strength",
            _ => "env_rotate_degrees",
        };
        environment_error(field, e)
    })?;
    let background = (!s.background.is_null()).then(|| {
        // SAFETY: non-null, 3 readable floats by the caller's contract.
        Vec3::from_array(unsafe { s.background.cast::<[f32; 3]>().read_unaligned() })
    });
    if s.env.is_null() {
        if settings != EnvironmentSettings::default() {
            return Err(CapiError::InvalidArgument(format!(
                "settings.env_strength {} and env_rotate_degrees {} apply to an environment map, \
                 and settings.env is NULL (leave them at their defaults)",
                settings.strength, settings.rotate_degrees
            )));
        }
        return background
            .map(|rgb| Environment::constant(rgb).map_err(|e| environment_error("background", e)))
            .transpose();
    }
    if background.is_some() {
        return Err(CapiError::InvalidArgument(
            "settings.env and settings.background are both set: the environment is a map or a \
             constant sky (set one of them to NULL)"
                .to_string(),
        ));
    }
    // SAFETY: non-null and nul-terminated by the caller's contract.
    let path = unsafe { c_str_arg(s.env, "settings.env") }?;
    Environment::load(Path::new(path), settings)
        .map(Some)
        .map_err(|e| environment_error("env", e))
}

/// Maps the C settings onto `RenderSettings` for `scene` and the lights to set, as the command
/// line does. The environment map, if any, is loaded last, after every other check.
///
/// # Safety
/// `s.camera`, `s.aovs` and `s.env` must be NULL or nul-terminated strings, `s.restir_di` and
/// `s.restir_gi` NULL or readable structs of their `struct_size`, `s.background` NULL or 3
/// readable floats.
pub(super) unsafe fn render_settings(
    s: &restir_render_settings,
    scene: &restir_scene,
) -> Result<RenderRequest, CapiError> {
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
    // `None`: each part's default.
    let light_sampler = match s.light_sampler {
        v if v == restir_light_sampler::RESTIR_LIGHT_SAMPLER_UNIFORM as u32 => {
            Some(LightSamplerKind::Uniform)
        }
        v if v == restir_light_sampler::RESTIR_LIGHT_SAMPLER_POWER as u32 => {
            Some(LightSamplerKind::Power)
        }
        v if v == restir_light_sampler::RESTIR_LIGHT_SAMPLER_TREE as u32 => {
            Some(LightSamplerKind::Tree)
        }
        v if v == restir_light_sampler::RESTIR_LIGHT_SAMPLER_DEFAULT as u32 => None,
        v => {
            return Err(CapiError::InvalidArgument(format!(
                "settings.light_sampler {v} is not a restir_light_sampler (0 uniform, 1 power, 2 \
                 tree, 3 default)"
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
    let di_options = if s.restir_di.is_null() {
        None
    } else {
        // SAFETY: non-null and readable by the caller's contract.
        Some(unsafe { read_sized(s.restir_di) }?)
    };
    let gi_options = if s.restir_gi.is_null() {
        None
    } else {
        // SAFETY: non-null and readable by the caller's contract.
        Some(unsafe { read_sized(s.restir_gi) }?)
    };
    let gi_needs_restir = || {
        CapiError::InvalidArgument(
            "settings.restir_gi is set, but ReSTIR GI options need RESTIR_INTEGRATOR_RESTIR \
             (set it to NULL for the other integrators)"
                .to_string(),
        )
    };
    let integrator = match s.integrator {
        v if v == restir_integrator::RESTIR_INTEGRATOR_PATH as u32 => {
            if di_options.is_some() {
                return Err(CapiError::InvalidArgument(
                    "settings.restir_di is set, but ReSTIR DI options need \
                     RESTIR_INTEGRATOR_RESTIR_DI or RESTIR_INTEGRATOR_RESTIR (set it to NULL for \
                     the path tracer)"
                        .to_string(),
                ));
            }
            if gi_options.is_some() {
                return Err(gi_needs_restir());
            }
            let d = PathSettings::default();
            IntegratorSettings::Path(PathSettings {
                max_depth: s.max_depth,
                light_sampler: light_sampler.unwrap_or(d.light_sampler),
                ..d
            })
        }
        v if v == restir_integrator::RESTIR_INTEGRATOR_RESTIR_DI as u32 => {
            if gi_options.is_some() {
                return Err(gi_needs_restir());
            }
            if s.max_depth != PathSettings::default().max_depth {
                return Err(CapiError::InvalidArgument(format!(
                    "settings.max_depth {} applies to the path tracer; ReSTIR DI is direct \
                     lighting only (leave max_depth at its default)",
                    s.max_depth
                )));
            }
            IntegratorSettings::RestirDi(di_settings(di_options.as_ref(), light_sampler)?)
        }
        v if v == restir_integrator::RESTIR_INTEGRATOR_RESTIR as u32 => {
            IntegratorSettings::Restir(integrators::RestirSettings {
                di: di_settings(di_options.as_ref(), light_sampler)?,
                gi: gi_settings(gi_options.as_ref(), s.max_depth, light_sampler)?,
            })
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
    let camera = select_camera(&scene.scene().cameras, wanted, &scene.scene().bounds())
        .map_err(|e| CapiError::InvalidArgument(e.to_string()))?;
    let aovs: AovSet = if s.aovs.is_null() {
        AovSet::EMPTY
    } else {
        // SAFETY: non-null and nul-terminated by the caller's contract.
        unsafe { c_str_arg(s.aovs, "settings.aovs") }?
            .parse()
            .map_err(|e| CapiError::InvalidArgument(format!("settings.aovs: {e}")))?
    };
    let emitter_sampling = match s.emitter_sampling {
        v if v == restir_emitter_sampling::RESTIR_EMITTER_SAMPLING_TEXEL as u32 => {
            EmitterSampling::Texel
        }
        v if v == restir_emitter_sampling::RESTIR_EMITTER_SAMPLING_UNIFORM as u32 => {
            EmitterSampling::Uniform
        }
        v => {
            return Err(CapiError::InvalidArgument(format!(
                "settings.emitter_sampling {v} is not a restir_emitter_sampling (0 texel, 1 \
                 uniform)"
            )))
        }
    };
    // SAFETY: `s.env` and `s.background` are NULL or valid by the caller's contract.
    let environment = unsafe { environment(s) }?;
    Ok(RenderRequest {
        settings: RenderSettings {
            width: s.width,
            height: s.height,
            budget,
            seed: s.seed,
            threads,
            camera,
            aovs,
            integrator,
            sampler,
        },
        environment,
        emitter_sampling,
    })
}

/// Renders `scene` as `settings` say, cancelled or not; marks the context and the scene busy
/// for the duration. `check_output` sees the settings before the render starts.
///
/// # Safety
/// `scene` and `settings` must be NULL or live/readable (with the pointers the settings hold);
/// `progress` must be NULL or a callback safe to call with `user`.
pub(super) unsafe fn render_output(
    ctx: &restir_context,
    scene: *const restir_scene,
    settings: *const restir_render_settings,
    progress: restir_progress_fn,
    user: *mut c_void,
    check_output: impl FnOnce(&RenderSettings) -> Result<(), CapiError>,
) -> Result<(RenderOutput, AovSet), CapiError> {
    // SAFETY: NULL or live by the caller's contract; scenes are only used through `&`.
    let scene = unsafe { scene.as_ref() }.ok_or(CapiError::NullArgument("scene"))?;
    if settings.is_null() {
        return Err(CapiError::NullArgument("settings"));
    }
    // SAFETY: non-null, readable by the caller's contract.
    let s: restir_render_settings = unsafe { read_sized(settings) }?;
    // SAFETY: the settings' pointers are NULL or valid by the caller's contract.
    let RenderRequest {
        settings: rs,
        environment,
        emitter_sampling,
    } = unsafe { render_settings(&s, scene) }?;
    check_output(&rs)?;
    let _ctx_busy = ctx.begin_render()?;
    let _scene_busy = BusyGuard::acquire(&scene.rendering, "scene")?;
    let out = ctx
        .with_pool(rs.threads, |pool| {
            // The lights this render asks for (the texel tables built on the render threads).
            let mut guard = scene.lock_world();
            let world: &mut World = &mut guard;
            pool.install(|| world.set_emitter_sampling(emitter_sampling));
            world.set_environment(environment);
            integrators::render_on(pool, world, &rs, &mut |p| match progress {
                None => true,
                // SAFETY: the caller passed a callback valid with `user`.
                Some(f) => (unsafe { f(user, p.fraction as f32) }) == 0,
            })
        })
        .and_then(|r| r)
        .map_err(|e| match e {
            // Settings the renderer rejects before it starts (e.g. AOVs the integrator cannot
            // record) are the caller's arguments.
            RenderError::Aovs(_) | RenderError::Restir(_) | RenderError::Budget(_) => {
                CapiError::InvalidArgument(format!("settings: {e}"))
            }
            RenderError::Film(_) | RenderError::Threads { .. } => CapiError::Render(e.to_string()),
        })?;
    Ok((out, rs.aovs))
}

/// Renders `scene`, failing with `Cancelled` when the progress callback stopped it.
///
/// # Safety
/// As [`render_output`].
unsafe fn render_image(
    ctx: &restir_context,
    scene: *const restir_scene,
    settings: *const restir_render_settings,
    progress: restir_progress_fn,
    user: *mut c_void,
    check_output: impl FnOnce(&RenderSettings) -> Result<(), CapiError>,
) -> Result<Image, CapiError> {
    // SAFETY: as the caller's contract.
    let (out, _) = unsafe { render_output(ctx, scene, settings, progress, user, check_output) }?;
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
/// RESTIR_IO_ERROR and RESTIR_PARSE_ERROR (the `env` map cannot be read, is not a valid map),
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
            if !rs.aovs.is_empty() {
                return Err(CapiError::InvalidArgument(format!(
                    "settings.aovs asks for {}, but restir_render_to_buffer writes the colour \
                     only: read AOV layers with restir_render and \
                     restir_render_result_copy_layer",
                    rs.aovs
                )));
            }
            needed = (rs.width as usize)
                .checked_mul(rs.height as usize)
                .and_then(|n| n.checked_mul(4))
                .ok_or_else(|| CapiError::InvalidArgument("image too large".to_string()))?;
            if rgba_len < needed {
                return Err(CapiError::BufferTooSmall {
                    needed,
                    got: rgba_len,
                    per_pixel: 4,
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

/// Renders `scene` and writes an OpenEXR file at `path` (32-bit float R, G, B and the AOV
/// layers `settings.aovs` asks for, lossless), the same file the `restir render` command line
/// writes for the same settings (`--aov` for `aovs`). The file is written only on success.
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
