//! A finished render through the C ABI: `restir_render` returns a `restir_render_result`
//! handle that owns the image (colour and AOV layers) and the render's counters until
//! `restir_render_result_free`. Layers are read by index (name, channel count) and copied out
//! by name; the counters come in a versioned `restir_render_stats`.

use std::ffi::{c_char, c_void, CString};

use super::render::{render_output, restir_render_settings};
use super::scene::restir_scene;
use super::{
    boundary, c_str_arg, restir_context, restir_result, write_sized, CapiError, Versioned,
};
use crate::film;
use crate::integrators::RenderOutput;

/// The name of the colour layer (channels R, G, B), layer 0 of every result.
const COLOR_LAYER: &str = "color";

/// One layer of a result: its name and the image channels it groups.
struct Layer {
    /// Nul-terminated, handed to C; lives as long as the result.
    name: CString,
    /// Indices into the image's channels, in the layer's channel order.
    channels: Vec<usize>,
}

/// A finished render: the image with its AOV layers and the counters. Created by
/// `restir_render`, freed with `restir_render_result_free`; read-only in between.
pub struct restir_render_result {
    output: RenderOutput,
    layers: Vec<Layer>,
}

impl restir_render_result {
    /// The result of `output`, whose image holds the colour and the layers of `aovs`.
    fn new(output: RenderOutput, aovs: film::AovSet) -> Result<restir_render_result, CapiError> {
        let channels = output.image.channels();
        let index = |name: &str| {
            channels.iter().position(|c| c.name == name).ok_or_else(|| {
                CapiError::Render(format!("the rendered image lacks its channel {name}"))
            })
        };
        let mut layers = vec![(COLOR_LAYER, &["R", "G", "B"][..])];
        layers.extend(aovs.iter().map(|a| (a.name(), a.channel_names())));
        let layers = layers
            .into_iter()
            .map(|(name, names)| {
                Ok(Layer {
                    name: CString::new(name).expect("layer names have no nul byte"),
                    channels: names.iter().map(|n| index(n)).collect::<Result<_, _>>()?,
                })
            })
            .collect::<Result<_, CapiError>>()?;
        Ok(restir_render_result { output, layers })
    }
}

/// The counters of a finished render (`restir_render_result_stats`). Set `struct_size =
/// sizeof(restir_render_stats)` before the call; the library writes that many bytes. The
/// struct only grows by appending fields. The ReSTIR counters are 0 unless `restir_di` (or
/// `restir_gi`) is 1.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct restir_render_stats {
    /// `sizeof(restir_render_stats)`, set by the caller.
    pub struct_size: u32,
    /// Iterations completed (samples per pixel for the path tracer).
    pub iterations: u32,
    /// Camera samples taken: iterations x width x height.
    pub camera_samples: u64,
    /// Rays traced, closest-hit and shadow, by every stage.
    pub rays: u64,
    /// Samples dropped because they were NaN or infinite (none reaches the image).
    pub rejected_samples: u64,
    /// Wall-clock seconds spent iterating.
    pub seconds: f64,
    /// 1 when the progress callback stopped the render early, else 0.
    pub cancelled: u32,
    /// 1 when ReSTIR DI rendered (RESTIR_INTEGRATOR_RESTIR_DI or RESTIR_INTEGRATOR_RESTIR).
    pub restir_di: u32,
    /// 1 when ReSTIR GI rendered (RESTIR_INTEGRATOR_RESTIR).
    pub restir_gi: u32,
    /// ReSTIR DI: camera rays of the G-buffer.
    pub di_primary_rays: u64,
    /// ReSTIR DI: rays of the BSDF candidates resampled into the initial reservoirs.
    pub di_bsdf_candidate_rays: u64,
    /// ReSTIR DI: shadow rays of visibility reuse.
    pub di_visibility_rays: u64,
    /// ReSTIR DI: shadow rays of the unbiased reuse weights.
    pub di_mis_shadow_rays: u64,
    /// ReSTIR DI: rays of the final shading (its shadow rays, and the BSDF samples combined at
    /// shading).
    pub di_shading_rays: u64,
    /// ReSTIR DI: shadow rays the visibility cache saved.
    pub di_cache_saved_rays: u64,
    /// ReSTIR DI: seconds in the G-buffer pass (all iterations).
    pub di_seconds_gbuffer: f64,
    /// ReSTIR DI: seconds drawing the initial candidates.
    pub di_seconds_initial_candidates: f64,
    /// ReSTIR DI: seconds of visibility reuse.
    pub di_seconds_visibility: f64,
    /// ReSTIR DI: seconds of temporal reuse.
    pub di_seconds_temporal: f64,
    /// ReSTIR DI: seconds of spatial reuse.
    pub di_seconds_spatial: f64,
    /// ReSTIR DI: seconds of the final shading.
    pub di_seconds_shading: f64,
    /// ReSTIR GI: rays tracing the initial samples' paths.
    pub gi_sample_rays: u64,
    /// ReSTIR GI: shadow rays of the unbiased reuse weights.
    pub gi_mis_shadow_rays: u64,
    /// ReSTIR GI: rays of the final shading.
    pub gi_shading_rays: u64,
    /// ReSTIR GI: seconds drawing the initial samples.
    pub gi_seconds_initial_sample: f64,
    /// ReSTIR GI: seconds of temporal reuse.
    pub gi_seconds_temporal: f64,
    /// ReSTIR GI: seconds of spatial reuse.
    pub gi_seconds_spatial: f64,
    /// ReSTIR GI: seconds of the final shading.
    pub gi_seconds_shading: f64,
}

impl Versioned for restir_render_stats {
    const NAME: &'static str = "restir_render_stats";
    const SIZES: &'static [usize] = &[std::mem::size_of::<restir_render_stats>()];

    fn defaults() -> Self {
        restir_render_stats {
            struct_size: std::mem::size_of::<restir_render_stats>() as u32,
            ..Default::default()
        }
    }
}

impl restir_render_stats {
    /// The counters of `out`.
    fn of(out: &RenderOutput) -> restir_render_stats {
        let s = out.stats;
        let mut c = restir_render_stats {
            iterations: s.iterations,
            camera_samples: s.camera_samples,
            rays: s.rays,
            rejected_samples: s.rejected_samples,
            seconds: s.seconds,
            cancelled: s.cancelled.into(),
            ..restir_render_stats::defaults()
        };
        if let Some(di) = out.restir_di {
            let t = di.pass_seconds;
            c = restir_render_stats {
                restir_di: 1,
                di_primary_rays: di.primary_rays,
                di_bsdf_candidate_rays: di.bsdf_candidate_rays,
                di_visibility_rays: di.visibility_rays,
                di_mis_shadow_rays: di.mis_shadow_rays,
                di_shading_rays: di.shading_rays,
                di_cache_saved_rays: di.cache_saved_rays,
                di_seconds_gbuffer: t.gbuffer,
                di_seconds_initial_candidates: t.initial_candidates,
                di_seconds_visibility: t.visibility,
                di_seconds_temporal: t.temporal,
                di_seconds_spatial: t.spatial,
                di_seconds_shading: t.shading,
                ..c
            };
        }
        if let Some(gi) = out.restir_gi {
            let t = gi.pass_seconds;
            c = restir_render_stats {
                restir_gi: 1,
                gi_sample_rays: gi.sample_rays,
                gi_mis_shadow_rays: gi.mis_shadow_rays,
                gi_shading_rays: gi.shading_rays,
                gi_seconds_initial_sample: t.initial_sample,
                gi_seconds_temporal: t.temporal,
                gi_seconds_spatial: t.spatial,
                gi_seconds_shading: t.shading,
                ..c
            };
        }
        c
    }
}

/// Renders `scene` as `settings` say (with the AOV layers `settings.aovs` asks for) and writes
/// a new result handle to `*out_result`. A render the progress callback stops early still
/// succeeds: its result holds the iterations done, and its stats say `cancelled = 1`.
///
/// Errors: as `restir_render_to_buffer` without RESTIR_BUFFER_TOO_SMALL and RESTIR_CANCELLED;
/// `*out_result` is written only on success. Ownership: the caller owns the result and frees it
/// with `restir_render_result_free`; it holds no reference to the scene, the context or the
/// settings, which may be freed first. Thread safety: as `restir_render_to_buffer`.
///
/// # Safety
/// As `restir_render_to_buffer`; `out_result` NULL or writable storage for one pointer.
#[no_mangle]
pub unsafe extern "C" fn restir_render(
    ctx: *const restir_context,
    scene: *const restir_scene,
    settings: *const restir_render_settings,
    progress: super::render::restir_progress_fn,
    user: *mut c_void,
    out_result: *mut *mut restir_render_result,
) -> restir_result {
    // SAFETY: `ctx` is NULL or live by the caller's contract.
    let ctx = unsafe { ctx.as_ref() };
    boundary(ctx, |ctx| {
        if out_result.is_null() {
            return Err(CapiError::NullArgument("out_result"));
        }
        // SAFETY: pointers by the caller's contract.
        let (out, aovs) =
            unsafe { render_output(ctx, scene, settings, progress, user, |_| Ok(())) }?;
        let result = Box::into_raw(Box::new(restir_render_result::new(out, aovs)?));
        // SAFETY: non-null (checked) and writable by the caller's contract.
        unsafe { out_result.write(result) };
        Ok(())
    })
}

/// Frees a result from `restir_render`, and with it the layer names it handed out. NULL is
/// ignored.
///
/// Thread safety: no other call may use the result during or after this call.
///
/// # Safety
/// `result` must be NULL or a result from `restir_render` not yet freed.
#[no_mangle]
pub unsafe extern "C" fn restir_render_result_free(result: *mut restir_render_result) {
    if result.is_null() {
        return;
    }
    super::boundary_infallible((), || {
        // SAFETY: from `Box::into_raw` in `restir_render`, freed once.
        drop(unsafe { Box::from_raw(result) });
    });
}

/// The live result behind `p`.
///
/// # Safety
/// `p` must be NULL or a live result.
unsafe fn result_arg<'a>(
    p: *const restir_render_result,
) -> Result<&'a restir_render_result, CapiError> {
    // SAFETY: NULL or live by the caller's contract.
    unsafe { p.as_ref() }.ok_or(CapiError::NullArgument("result"))
}

/// Writes the render's counters to `*out_stats`, whose `struct_size` the caller sets to
/// `sizeof(restir_render_stats)`; exactly that many bytes are written.
///
/// Errors: RESTIR_NULL_ARGUMENT; RESTIR_INVALID_ARGUMENT when `struct_size` is not the size of
/// a version of the struct, RESTIR_UNSUPPORTED when it is larger than this library's (a header
/// newer than the library); nothing is written then. Thread safety: any number of threads may
/// read one result at the same time.
///
/// # Safety
/// `ctx` NULL or live; `result` NULL or live; `out_stats` NULL or `struct_size` writable bytes
/// whose first four hold `struct_size`.
#[no_mangle]
pub unsafe extern "C" fn restir_render_result_stats(
    ctx: *const restir_context,
    result: *const restir_render_result,
    out_stats: *mut restir_render_stats,
) -> restir_result {
    // SAFETY: `ctx` is NULL or live by the caller's contract.
    let ctx = unsafe { ctx.as_ref() };
    boundary(ctx, |_| {
        // SAFETY: NULL or live by the caller's contract.
        let result = unsafe { result_arg(result) }?;
        if out_stats.is_null() {
            return Err(CapiError::NullArgument("out_stats"));
        }
        // SAFETY: non-null; the first field is readable by the caller's contract.
        let size = unsafe { out_stats.cast::<u32>().read_unaligned() } as usize;
        let stats = restir_render_stats::of(&result.output);
        // SAFETY: `size` writable bytes by the caller's contract.
        unsafe { write_sized(out_stats, size, stats, "restir_render_stats.struct_size") }
    })
}

/// The number of layers of a result: 1 (the colour, layer 0, named "color", channels R, G, B)
/// plus one per AOV the settings asked for, in the order of the command line's `--aov` list
/// (albedo, normal, depth, direct, indirect, m, w, light, gi.m, gi.w). 0 for a NULL result.
///
/// Thread safety: any number of threads may read one result at the same time.
///
/// # Safety
/// `result` must be NULL or a live result.
#[no_mangle]
pub unsafe extern "C" fn restir_render_result_layer_count(
    result: *const restir_render_result,
) -> usize {
    // SAFETY: NULL or live by the caller's contract.
    match unsafe { result.as_ref() } {
        Some(r) => r.layers.len(),
        None => 0,
    }
}

/// The name and channel count of layer `index` (0 to `restir_render_result_layer_count - 1`):
/// "color" (3: R, G, B), "albedo" (3: R, G, B), "normal" (3: X, Y, Z), "depth" (1),
/// "direct" (3), "indirect" (3), "m" (1), "w" (1), "light" (1), "gi.m" (1), "gi.w" (1).
///
/// Errors: RESTIR_NULL_ARGUMENT, RESTIR_INVALID_ARGUMENT (index out of range). The out-params
/// are written only on success; either may be NULL when not wanted. Ownership: the name
/// belongs to the result and stays valid until `restir_render_result_free`. Thread safety: as
/// `restir_render_result_stats`.
///
/// # Safety
/// `ctx` NULL or live; `result` NULL or live; `out_name` NULL or writable for one pointer;
/// `out_channels` NULL or writable for one `uint32_t`.
#[no_mangle]
pub unsafe extern "C" fn restir_render_result_layer(
    ctx: *const restir_context,
    result: *const restir_render_result,
    index: usize,
    out_name: *mut *const c_char,
    out_channels: *mut u32,
) -> restir_result {
    // SAFETY: `ctx` is NULL or live by the caller's contract.
    let ctx = unsafe { ctx.as_ref() };
    boundary(ctx, |_| {
        // SAFETY: NULL or live by the caller's contract.
        let result = unsafe { result_arg(result) }?;
        let layer = result.layers.get(index).ok_or_else(|| {
            CapiError::InvalidArgument(format!(
                "layer index {index} is out of range: the result has {} layers",
                result.layers.len()
            ))
        })?;
        // SAFETY: NULL or writable for one pointer by the caller's contract.
        if let Some(n) = unsafe { out_name.as_mut() } {
            *n = layer.name.as_ptr();
        }
        // SAFETY: NULL or writable for one `uint32_t` by the caller's contract.
        if let Some(c) = unsafe { out_channels.as_mut() } {
            *c = layer.channels.len() as u32;
        }
        Ok(())
    })
}

/// Copies the layer called `name` (see `restir_render_result_layer`) into the caller's buffer:
/// `width × height × channels` 32-bit floats, row-major, top row first, a pixel's channels
/// together. Colour, albedo, direct and indirect are linear RGB (radiance in W/(m² sr)), normal
/// a world-space vector, depth the camera distance in scene units (+infinity where no sample
/// hit), m and w ReSTIR's reservoir confidence and contribution weight, light a light index
/// (-1 for none). `out_len` is the buffer's size in floats; only the layer's floats are
/// written, and only on success.
///
/// Errors: RESTIR_NULL_ARGUMENT, RESTIR_INVALID_ARGUMENT (no such layer: the message lists the
/// result's layers), RESTIR_BUFFER_TOO_SMALL. Thread safety: as `restir_render_result_stats`
/// (the buffers must differ).
///
/// # Safety
/// `ctx` NULL or live; `result` NULL or live; `name` NULL or nul-terminated; `out` NULL or
/// `out_len` writable floats not accessed by anyone else during the call.
#[no_mangle]
pub unsafe extern "C" fn restir_render_result_copy_layer(
    ctx: *const restir_context,
    result: *const restir_render_result,
    name: *const c_char,
    out: *mut f32,
    out_len: usize,
) -> restir_result {
    // SAFETY: `ctx` is NULL or live by the caller's contract.
    let ctx = unsafe { ctx.as_ref() };
    boundary(ctx, |_| {
        // SAFETY: NULL or live by the caller's contract.
        let result = unsafe { result_arg(result) }?;
        // SAFETY: NULL or nul-terminated by the caller's contract.
        let name = unsafe { c_str_arg(name, "name") }?;
        if out.is_null() {
            return Err(CapiError::NullArgument("out"));
        }
        let layer = result
            .layers
            .iter()
            .find(|l| l.name.as_bytes() == name.as_bytes())
            .ok_or_else(|| {
                let names: Vec<_> = result
                    .layers
                    .iter()
                    .map(|l| l.name.to_string_lossy())
                    .collect();
                CapiError::InvalidArgument(format!(
                    "the result has no layer `{name}` (it has {})",
                    names.join(", ")
                ))
            })?;
        let planes: Vec<&[f32]> = layer
            .channels
            .iter()
            .map(|&c| result.output.image.channels()[c].data.as_slice())
            .collect();
        let per_pixel = planes.len();
        let pixels = planes.first().map_or(0, |p| p.len());
        let needed = pixels * per_pixel;
        if out_len < needed {
            return Err(CapiError::BufferTooSmall {
                needed,
                got: out_len,
                per_pixel,
            });
        }
        if (out as usize) % std::mem::align_of::<f32>() != 0 {
            return Err(CapiError::InvalidArgument(
                "`out` is not aligned to 4 bytes".to_string(),
            ));
        }
        // SAFETY: non-null, aligned, at least `needed` floats (checked); exclusive for the call
        // by the caller's contract.
        let dst = unsafe { std::slice::from_raw_parts_mut(out, needed) };
        for (i, px) in dst.chunks_exact_mut(per_pixel).enumerate() {
            for (v, plane) in px.iter_mut().zip(&planes) {
                *v = plane[i];
            }
        }
        Ok(())
    })
}

/// Writes the result as an OpenEXR file at `path`: the file `restir_render_to_exr` writes for
/// the same settings (R, G, B and the AOV layers, lossless 32-bit floats).
///
/// Errors: RESTIR_NULL_ARGUMENT, RESTIR_IO_ERROR (the file cannot be written). Ownership:
/// `path` is only read during the call. Thread safety: as `restir_render_result_stats`.
///
/// # Safety
/// `ctx` NULL or live; `result` NULL or live; `path` NULL or a nul-terminated UTF-8 string.
#[no_mangle]
pub unsafe extern "C" fn restir_render_result_write_exr(
    ctx: *const restir_context,
    result: *const restir_render_result,
    path: *const c_char,
) -> restir_result {
    // SAFETY: `ctx` is NULL or live by the caller's contract.
    let ctx = unsafe { ctx.as_ref() };
    boundary(ctx, |_| {
        // SAFETY: NULL or live by the caller's contract.
        let result = unsafe { result_arg(result) }?;
        // SAFETY: NULL or nul-terminated by the caller's contract.
        let path = unsafe { c_str_arg(path, "path") }?;
        film::write_exr(&result.output.image, path).map_err(|e| CapiError::Io(e.to_string()))
    })
}
