//! ReSTIR DI and GI options through the C ABI: one versioned struct per integrator, with the
//! options `restir render` has (`--candidates` ... `--light-tiles`, `--gi-temporal` ...
//! `--gi-bias-correction`), filled from the library's `Default` by `restir_di_settings_init` and
//! `restir_gi_settings_init`, and reachable from `restir_render_settings` (NULL = defaults).
//! The options the command line does not have (similarity thresholds, Russian roulette, the
//! visibility cache's age and offset) keep the library's defaults.

use super::{CapiError, Versioned};
use crate::integrators::{BiasCorrection, BsdfStrategy, RestirDiSettings, RestirGiSettings};
use crate::lights::LightSamplerKind;

/// The MIS weights of ReSTIR's reuse (the `bias_correction` fields). Stable values.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(clippy::enum_variant_names)]
pub enum restir_bias_correction {
    /// The paper's 1/M weights: cheap, biased where the pixels' domains differ.
    RESTIR_BIAS_CORRECTION_NONE = 0,
    /// The generalised balance heuristic: unbiased, cost quadratic in the neighbours.
    RESTIR_BIAS_CORRECTION_TALBOT = 1,
    /// Pairwise MIS with the canonical sample: unbiased, cost linear in the neighbours.
    RESTIR_BIAS_CORRECTION_PAIRWISE = 2,
}

/// Where ReSTIR DI's BSDF samples meet its light candidates (the `bsdf_strategy` field).
/// Stable values.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(clippy::enum_variant_names)]
pub enum restir_bsdf_strategy {
    /// RESTIR_BSDF_STRATEGY_RESAMPLED at glossy hits, RESTIR_BSDF_STRATEGY_SHADING elsewhere.
    RESTIR_BSDF_STRATEGY_AUTO = 0,
    /// MIS-combined with the final light sample at shading; not reused, and reuse needs no
    /// shadow rays.
    RESTIR_BSDF_STRATEGY_SHADING = 1,
    /// RIS candidates in the initial reservoirs, reused by neighbours; every target then
    /// includes visibility.
    RESTIR_BSDF_STRATEGY_RESAMPLED = 2,
}

/// ReSTIR DI options (the `restir render` flags of the same names). Fill with
/// `restir_di_settings_init(&s, sizeof s)`, change fields, and point
/// `restir_render_settings.restir_di` at it. Booleans are 0 or 1. The struct only grows by
/// appending fields; `struct_size` says which version the caller has.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct restir_di_settings {
    /// `sizeof(restir_di_settings)`, set by `restir_di_settings_init`.
    pub struct_size: u32,
    /// Initial light candidates per pixel, at least 1. Default 2.
    pub candidates: u32,
    /// BSDF samples per pixel, MIS-combined with the light candidates as initial candidates or
    /// at shading, as `bsdf_strategy` says. Default 1.
    pub bsdf_candidates: u32,
    /// BSDF samples per pixel where the first hit is glossy (GGX alpha < 0.2), in place of
    /// `bsdf_candidates`. Default 4.
    pub glossy_bsdf_candidates: u32,
    /// Shadow-test each initial sample (resampled BSDF candidates imply it). Default 0.
    pub visibility_reuse: u32,
    /// Temporal reuse of the previous iteration's reservoirs. Default 0.
    pub temporal: u32,
    /// Cap of the history's confidence in multiples of the current one, > 0. Default 20.
    pub m_cap: f32,
    /// Spatial neighbours per pass, at most 16. Default 5.
    pub spatial_samples: u32,
    /// Spatial reuse radius in pixels, >= 0. Default 5.
    pub radius: f32,
    /// Spatial reuse passes. Default 1.
    pub spatial_passes: u32,
    /// A `restir_bias_correction` value. Default RESTIR_BIAS_CORRECTION_PAIRWISE.
    pub bias_correction: u32,
    /// Reuse the shadow-ray results of unchanged samples (biased; needs `temporal`, and
    /// `shading_samples` 1 with spatial reuse). Default 0.
    pub visibility_cache: u32,
    /// Draw light candidates from tiles of light points presampled each iteration. 1 needs
    /// RESTIR_LIGHT_SAMPLER_POWER or RESTIR_LIGHT_SAMPLER_UNIFORM: tiles cannot draw from the
    /// tree, the default. Default 0.
    pub light_tiles: u32,
    /// A `restir_bsdf_strategy` value. Default RESTIR_BSDF_STRATEGY_AUTO. (Appended in
    /// version 2: a caller whose `struct_size` ends before it gets the default, AUTO, where the
    /// library before version 2 always resampled its BSDF candidates.)
    pub bsdf_strategy: u32,
    /// Samples the last spatial pass picks among the reservoirs it combined for shading, 1 to
    /// 4 (1 shades the reservoir's sample alone). Default 3. (Appended in version 3: a caller
    /// whose `struct_size` ends before it gets the default, or 1 with `visibility_cache`,
    /// which keeps one shaded sample per pixel.)
    pub shading_samples: u32,
}

/// The size of the first version of `restir_di_settings`, which ends after `light_tiles`.
const DI_V1_SIZE: usize = std::mem::offset_of!(restir_di_settings, bsdf_strategy);
/// The size of the second version, which ends after `bsdf_strategy`.
const DI_V2_SIZE: usize = std::mem::offset_of!(restir_di_settings, shading_samples);

/// ReSTIR GI options (the `restir render` flags `--gi-*`). Fill with
/// `restir_gi_settings_init(&s, sizeof s)`, change fields, and point
/// `restir_render_settings.restir_gi` at it. The longest path and the light sampler are
/// `restir_render_settings.max_depth` and `.light_sampler`. Booleans are 0 or 1. The struct only
/// grows by appending fields; `struct_size` says which version the caller has.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct restir_gi_settings {
    /// `sizeof(restir_gi_settings)`, set by `restir_gi_settings_init`.
    pub struct_size: u32,
    /// Temporal reuse of the previous iteration's reservoirs. Default 1.
    pub temporal: u32,
    /// Cap of the history's confidence in multiples of the current one, > 0. Default 5.
    pub m_cap: f32,
    /// Spatial neighbours per pass, at most 16. Default 5.
    pub spatial_samples: u32,
    /// Spatial reuse radius in pixels, >= 0. Default 10.
    pub radius: f32,
    /// Spatial reuse passes. Default 2.
    pub spatial_passes: u32,
    /// A `restir_bias_correction` value. Default RESTIR_BIAS_CORRECTION_PAIRWISE.
    pub bias_correction: u32,
    /// Samples the last spatial pass picks among the reservoirs it combined for shading, 1 to
    /// 4 (1 shades the reservoir's sample alone). Default 3. (Appended in version 2: a caller
    /// whose `struct_size` ends before it gets the default.)
    pub shading_samples: u32,
    /// Paths continued from a sharply glossy sample point (GGX α below 0.016), whose mean is its
    /// light, 1 to 16. Default 4. (Appended in version 3: a caller whose `struct_size` ends
    /// before it gets the default, where libraries before version 3 traced one path.)
    pub glossy_paths: u32,
}

/// The size of the first version of `restir_gi_settings`, which ends after `bias_correction`.
const GI_V1_SIZE: usize = std::mem::offset_of!(restir_gi_settings, shading_samples);
/// The size of its second version, which ends after `shading_samples`.
const GI_V2_SIZE: usize = std::mem::offset_of!(restir_gi_settings, glossy_paths);

fn bias_correction_code(b: BiasCorrection) -> u32 {
    (match b {
        BiasCorrection::None => restir_bias_correction::RESTIR_BIAS_CORRECTION_NONE,
        BiasCorrection::Talbot => restir_bias_correction::RESTIR_BIAS_CORRECTION_TALBOT,
        BiasCorrection::Pairwise => restir_bias_correction::RESTIR_BIAS_CORRECTION_PAIRWISE,
    }) as u32
}

fn bias_correction(v: u32, what: &str) -> Result<BiasCorrection, CapiError> {
    BiasCorrection::ALL
        .into_iter()
        .find(|&b| bias_correction_code(b) == v)
        .ok_or_else(|| {
            CapiError::InvalidArgument(format!(
                "{what} {v} is not a restir_bias_correction (0 none, 1 talbot, 2 pairwise)"
            ))
        })
}

fn bsdf_strategy_code(b: BsdfStrategy) -> u32 {
    (match b {
        BsdfStrategy::Auto => restir_bsdf_strategy::RESTIR_BSDF_STRATEGY_AUTO,
        BsdfStrategy::Shading => restir_bsdf_strategy::RESTIR_BSDF_STRATEGY_SHADING,
        BsdfStrategy::Resampled => restir_bsdf_strategy::RESTIR_BSDF_STRATEGY_RESAMPLED,
    }) as u32
}

fn bsdf_strategy(v: u32, what: &str) -> Result<BsdfStrategy, CapiError> {
    BsdfStrategy::ALL
        .into_iter()
        .find(|&b| bsdf_strategy_code(b) == v)
        .ok_or_else(|| {
            CapiError::InvalidArgument(format!(
                "{what} {v} is not a restir_bsdf_strategy (0 auto, 1 shading, 2 resampled)"
            ))
        })
}

/// A C boolean: 0 or 1 (anything else is most likely an unset field).
fn flag(v: u32, what: &str) -> Result<bool, CapiError> {
    match v {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err(CapiError::InvalidArgument(format!(
            "{what} {v} must be 0 or 1"
        ))),
    }
}

impl Versioned for restir_di_settings {
    const NAME: &'static str = "restir_di_settings";
    const SIZES: &'static [usize] = &[
        DI_V1_SIZE,
        DI_V2_SIZE,
        std::mem::size_of::<restir_di_settings>(),
    ];

    fn defaults() -> Self {
        let d = RestirDiSettings::default();
        restir_di_settings {
            struct_size: std::mem::size_of::<restir_di_settings>() as u32,
            candidates: d.candidates,
            bsdf_candidates: d.bsdf_candidates,
            glossy_bsdf_candidates: d.glossy_bsdf_candidates,
            visibility_reuse: d.visibility_reuse.into(),
            temporal: d.temporal.into(),
            m_cap: d.m_cap,
            spatial_samples: d.spatial_samples,
            radius: d.radius,
            spatial_passes: d.spatial_passes,
            bias_correction: bias_correction_code(d.bias_correction),
            visibility_cache: d.visibility_cache.into(),
            light_tiles: d.light_tiles.into(),
            bsdf_strategy: bsdf_strategy_code(d.bsdf_strategy),
            shading_samples: d.shading_samples,
        }
    }
}

impl Versioned for restir_gi_settings {
    const NAME: &'static str = "restir_gi_settings";
    const SIZES: &'static [usize] = &[
        GI_V1_SIZE,
        GI_V2_SIZE,
        std::mem::size_of::<restir_gi_settings>(),
    ];

    fn defaults() -> Self {
        let d = RestirGiSettings::default();
        restir_gi_settings {
            struct_size: std::mem::size_of::<restir_gi_settings>() as u32,
            temporal: d.temporal.into(),
            m_cap: d.m_cap,
            spatial_samples: d.spatial_samples,
            radius: d.radius,
            spatial_passes: d.spatial_passes,
            bias_correction: bias_correction_code(d.bias_correction),
            shading_samples: d.shading_samples,
            glossy_paths: d.glossy_paths,
        }
    }
}

/// The ReSTIR DI settings of a render with `light_sampler` (`None`: the DI default): the
/// library's defaults for NULL options (light tiles off with the tree, as the command line
/// does), else the caller's.
pub(super) fn di_settings(
    options: Option<&restir_di_settings>,
    light_sampler: Option<LightSamplerKind>,
) -> Result<RestirDiSettings, CapiError> {
    let d = RestirDiSettings::default();
    let base = match light_sampler {
        Some(k) => d.with_light_sampler(k),
        None => d,
    };
    let light_sampler = base.light_sampler;
    let s = match options {
        None => base,
        Some(o) => {
            let what = |f: &str| format!("restir_di_settings.{f}");
            let light_tiles = flag(o.light_tiles, &what("light_tiles"))?;
            if light_tiles && light_sampler.uses_context() {
                return Err(CapiError::InvalidArgument(format!(
                    "restir_di_settings.light_tiles is 1 with the '{light_sampler}' light \
                     sampler, which chooses by importance at the shading point: tiles are \
                     presampled before the shading points are known, so set light_tiles to 0"
                )));
            }
            let visibility_cache = flag(o.visibility_cache, &what("visibility_cache"))?;
            // A caller from before `shading_samples` with the cache on keeps one shaded sample.
            let shading_samples = if (o.struct_size as usize) <= DI_V2_SIZE && visibility_cache {
                1
            } else {
                o.shading_samples
            };
            RestirDiSettings {
                candidates: o.candidates,
                bsdf_candidates: o.bsdf_candidates,
                glossy_bsdf_candidates: o.glossy_bsdf_candidates,
                visibility_reuse: flag(o.visibility_reuse, &what("visibility_reuse"))?,
                temporal: flag(o.temporal, &what("temporal"))?,
                m_cap: o.m_cap,
                spatial_samples: o.spatial_samples,
                radius: o.radius,
                spatial_passes: o.spatial_passes,
                bias_correction: bias_correction(o.bias_correction, &what("bias_correction"))?,
                visibility_cache,
                light_tiles,
                bsdf_strategy: bsdf_strategy(o.bsdf_strategy, &what("bsdf_strategy"))?,
                shading_samples,
                ..base
            }
        }
    };
    s.validate()
        .map_err(|e| CapiError::InvalidArgument(e.to_string()))?;
    Ok(s)
}

/// The ReSTIR GI settings of a render with `max_depth` and `light_sampler` (`None`: the GI
/// default): the library's defaults for NULL options, else the caller's.
pub(super) fn gi_settings(
    options: Option<&restir_gi_settings>,
    max_depth: u32,
    light_sampler: Option<LightSamplerKind>,
) -> Result<RestirGiSettings, CapiError> {
    let d = RestirGiSettings::default();
    let base = RestirGiSettings {
        max_depth,
        light_sampler: light_sampler.unwrap_or(d.light_sampler),
        ..d
    };
    let s = match options {
        None => base,
        Some(o) => {
            let what = |f: &str| format!("restir_gi_settings.{f}");
            RestirGiSettings {
                temporal: flag(o.temporal, &what("temporal"))?,
                m_cap: o.m_cap,
                spatial_samples: o.spatial_samples,
                radius: o.radius,
                spatial_passes: o.spatial_passes,
                bias_correction: bias_correction(o.bias_correction, &what("bias_correction"))?,
                shading_samples: o.shading_samples,
                glossy_paths: o.glossy_paths,
                ..base
            }
        }
    };
    s.validate()
        .map_err(|e| CapiError::InvalidArgument(e.to_string()))?;
    Ok(s)
}

/// Fills the first `struct_size` bytes of `*settings` with the library's ReSTIR DI defaults
/// (those of `restir render`) and sets `struct_size`. Pass `sizeof(restir_di_settings)`.
///
/// Errors: RESTIR_NULL_ARGUMENT; RESTIR_INVALID_ARGUMENT when `struct_size` is not the size of a
/// version of the struct, RESTIR_UNSUPPORTED when it is larger than this library's (a newer
/// header); nothing is written then. Thread safety: may be called from any thread.
///
/// # Safety
/// `settings` must be NULL or point to `struct_size` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn restir_di_settings_init(
    settings: *mut restir_di_settings,
    struct_size: usize,
) -> super::restir_result {
    // SAFETY: NULL or `struct_size` writable bytes by the caller's contract.
    unsafe { super::init_struct(settings, struct_size) }
}

/// Fills the first `struct_size` bytes of `*settings` with the library's ReSTIR GI defaults
/// (those of `restir render`) and sets `struct_size`. Pass `sizeof(restir_gi_settings)`.
///
/// Errors and thread safety: as `restir_di_settings_init`.
///
/// # Safety
/// `settings` must be NULL or point to `struct_size` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn restir_gi_settings_init(
    settings: *mut restir_gi_settings,
    struct_size: usize,
) -> super::restir_result {
    // SAFETY: NULL or `struct_size` writable bytes by the caller's contract.
    unsafe { super::init_struct(settings, struct_size) }
}
