//! The many-light benchmark behind `restir bench`: equal-time error of ReSTIR DI against the
//! path tracer on [`many_lights`](crate::scene::generate::many_lights) scenes.
//!
//! For every light count the benchmark
//! 1. renders a converged reference with the path tracer at `max_depth = 1` (direct lighting,
//!    power light selection) as two independent halves of `reference_spp / 2` samples each; the
//!    reference is their mean, and its own relMSE is estimated from their difference
//!    ([`half_reference_rel_mse`]);
//! 2. renders each [`Method`] for `seconds` ([`Budget::Seconds`]) and measures its relMSE
//!    against the reference, `repeat` times with different seeds (the median is reported);
//! 3. reports iterations done, time per iteration, and the ratio of each method's error to that
//!    of the power-selection path tracer.
//!
//! # Reference noise
//! A test image `t` and the reference `r` are independent, so the expected relMSE measured
//! against `r` is the true one plus the reference's own (to first order in the noise). The
//! report therefore gives the measured relMSE and the relMSE with the reference's estimate
//! subtracted; ratios use the latter, and the report says how large the reference's share is.
//!
//! # Seeds
//! Every method of one repeat renders with the same seed, derived from the benchmark seed and the
//! repeat index; the two reference halves use seeds of their own, so reference noise is
//! independent of every test image. All images are deterministic; only the number of
//! iterations an equal-time run completes depends on the machine.

use std::fmt::{self, Write as _};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use crate::film::{self, FilmError, Image, REL_MSE_EPSILON};
use crate::integrators::{
    self, BiasCorrection, Budget, IntegratorSettings, PathSettings, RenderError, RenderOutput,
    RenderSettings, RestirDiError, RestirDiPassSeconds, RestirDiSettings, RestirDiStats,
};
use crate::lights::LightSamplerKind;
use crate::scene::{self, generate};
use crate::world::{World, WorldError};

/// Errors of the benchmark.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A setting out of range.
    #[error("invalid benchmark setting: {0}")]
    InvalidSetting(String),
    /// The base ReSTIR DI settings of the ReSTIR rows are out of range.
    #[error("invalid ReSTIR DI settings of the benchmark: {0}")]
    Restir(#[from] RestirDiError),
    /// Building a scene's ray-tracing structure failed.
    #[error("{lights} lights: {source}")]
    World {
        /// The light count of the scene.
        lights: usize,
        /// The cause.
        source: WorldError,
    },
    /// A render failed.
    #[error("{lights} lights, {what}: {source}")]
    Render {
        /// The light count of the scene.
        lights: usize,
        /// Which render.
        what: String,
        /// The cause.
        source: RenderError,
    },
    /// Comparing images failed (a NaN or infinite pixel).
    #[error("{lights} lights, {what}: {source}")]
    Compare {
        /// The light count of the scene.
        lights: usize,
        /// Which comparison.
        what: String,
        /// The cause.
        source: FilmError,
    },
}

/// The settings of one benchmark run. The defaults are those of `restir bench`.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchSettings {
    /// Emissive triangle counts of the scenes. Default 1 000, 32 000, 1 000 000.
    pub lights: Vec<usize>,
    /// Image width in pixels. Default 160.
    pub width: u32,
    /// Image height in pixels. Default 90.
    pub height: u32,
    /// Seconds each method renders per repeat. Default 3.
    pub seconds: f64,
    /// Samples per pixel of the reference (split in two halves; must be even). Default 2048.
    pub reference_spp: u32,
    /// Seed of the renders. Default 0.
    pub seed: u64,
    /// Seed of the scene generator. Default 1 (the seed of `restir generate`).
    pub scene_seed: u64,
    /// Worker threads; 0 uses every core. Default 0.
    pub threads: usize,
    /// Equal-time measurements per method and light count (median reported). Default 1.
    pub repeat: u32,
    /// The ReSTIR DI settings of the RIS and ReSTIR rows (see [`Method::integrator`]); each
    /// ReSTIR row overrides `bias_correction`. Default [`RestirDiSettings::default`].
    pub restir: RestirDiSettings,
}

impl Default for BenchSettings {
    fn default() -> Self {
        BenchSettings {
            lights: vec![1_000, 32_000, 1_000_000],
            width: 160,
            height: 90,
            seconds: 3.0,
            reference_spp: 2048,
            seed: 0,
            scene_seed: 1,
            threads: 0,
            repeat: 1,
            restir: RestirDiSettings::default(),
        }
    }
}

/// Largest accepted light count (memory bounds the generator).
pub const MAX_LIGHTS: usize = 50_000_000;

impl BenchSettings {
    /// Checks every setting's range.
    pub fn validate(&self) -> Result<(), BenchError> {
        let bad = |m: String| Err(BenchError::InvalidSetting(m));
        if self.lights.is_empty() {
            return bad("no light counts".into());
        }
        if let Some(n) = self.lights.iter().find(|&&n| n == 0 || n > MAX_LIGHTS) {
            return bad(format!("light count {n} outside 1 to {MAX_LIGHTS}"));
        }
        if self.width == 0 || self.height == 0 {
            return bad(format!("image size {}x{}", self.width, self.height));
        }
        if !(self.seconds > 0.0 && self.seconds.is_finite()) {
            return bad(format!("{} seconds per method", self.seconds));
        }
        if self.reference_spp < 2 || self.reference_spp % 2 != 0 {
            return bad(format!(
                "reference spp {} must be even and at least 2 (two halves)",
                self.reference_spp
            ));
        }
        if self.repeat == 0 {
            return bad("repeat must be at least 1".into());
        }
        for method in self.methods() {
            if let IntegratorSettings::RestirDi(r) = method.integrator(&self.restir) {
                r.validate()?;
            }
        }
        Ok(())
    }

    /// True when [`restir`](Self::restir) equals [`RestirDiSettings::default`] in everything
    /// but `bias_correction` (which the ReSTIR rows choose themselves).
    pub fn restir_is_default(&self) -> bool {
        let d = RestirDiSettings::default();
        RestirDiSettings {
            bias_correction: d.bias_correction,
            ..self.restir.clone()
        } == d
    }

    /// The methods this benchmark measures, in table order: every [`Method::ALL`] entry, with
    /// [`Method::RestirPairwiseDefaults`] only when [`restir`](Self::restir) is not the default
    /// (otherwise it would repeat [`Method::RestirPairwise`]).
    pub fn methods(&self) -> Vec<Method> {
        let with_defaults = !self.restir_is_default();
        Method::ALL
            .into_iter()
            .filter(|&m| with_defaults || m != Method::RestirPairwiseDefaults)
            .collect()
    }
}

/// The methods compared, in table order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// Path tracer, `max_depth = 1`, uniform light selection.
    PathUniform,
    /// Path tracer, `max_depth = 1`, power light selection (the baseline of the ratios).
    PathPower,
    /// Plain RIS with M candidates: ReSTIR DI without temporal, spatial or visibility reuse.
    Ris,
    /// ReSTIR DI, bias correction `none` (1/M weights; biased).
    RestirNone,
    /// ReSTIR DI, bias correction `talbot`.
    RestirTalbot,
    /// ReSTIR DI, bias correction `pairwise`.
    RestirPairwise,
    /// ReSTIR DI at [`RestirDiSettings::default`] (pairwise), whatever the benchmark's base
    /// settings; measured only when they differ from the defaults.
    RestirPairwiseDefaults,
}

impl Method {
    /// Every method, in table order.
    pub const ALL: [Method; 7] = [
        Method::PathUniform,
        Method::PathPower,
        Method::Ris,
        Method::RestirNone,
        Method::RestirTalbot,
        Method::RestirPairwise,
        Method::RestirPairwiseDefaults,
    ];

    /// The method's name in the table.
    pub fn name(self) -> &'static str {
        match self {
            Method::PathUniform => "path, uniform",
            Method::PathPower => "path, power",
            Method::Ris => "RIS (no reuse)",
            Method::RestirNone => "ReSTIR DI, none",
            Method::RestirTalbot => "ReSTIR DI, talbot",
            Method::RestirPairwise => "ReSTIR DI, pairwise",
            Method::RestirPairwiseDefaults => "ReSTIR DI, pairwise, defaults",
        }
    }

    /// True for the ReSTIR DI rows (reuse as configured, a bias correction of their own); false
    /// for the path tracers and RIS.
    pub fn is_restir(self) -> bool {
        matches!(
            self,
            Method::RestirNone
                | Method::RestirTalbot
                | Method::RestirPairwise
                | Method::RestirPairwiseDefaults
        )
    }

    /// The integrator settings of the method. The path tracers use `max_depth = 1` and ignore
    /// `restir`; RIS is `restir` with temporal, spatial and visibility reuse off; the ReSTIR
    /// rows are `restir` with their own `bias_correction`, except
    /// [`RestirPairwiseDefaults`](Method::RestirPairwiseDefaults), which is
    /// [`RestirDiSettings::default`].
    pub fn integrator(self, restir: &RestirDiSettings) -> IntegratorSettings {
        let path = |light_sampler| {
            IntegratorSettings::Path(PathSettings {
                max_depth: 1,
                light_sampler,
                ..PathSettings::default()
            })
        };
        let with_bias_correction = |bias_correction| {
            IntegratorSettings::RestirDi(RestirDiSettings {
                bias_correction,
                ..restir.clone()
            })
        };
        match self {
            Method::PathUniform => path(LightSamplerKind::Uniform),
            Method::PathPower => path(LightSamplerKind::Power),
            Method::Ris => IntegratorSettings::RestirDi(RestirDiSettings {
                temporal: false,
                spatial_passes: 0,
                visibility_reuse: false,
                ..restir.clone()
            }),
            Method::RestirNone => with_bias_correction(BiasCorrection::None),
            Method::RestirTalbot => with_bias_correction(BiasCorrection::Talbot),
            Method::RestirPairwise => with_bias_correction(BiasCorrection::Pairwise),
            Method::RestirPairwiseDefaults => {
                IntegratorSettings::RestirDi(RestirDiSettings::default())
            }
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The reference of one light count.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceInfo {
    /// Samples per pixel of the whole reference.
    pub spp: u32,
    /// Seconds spent rendering it (both halves).
    pub seconds: f64,
    /// The reference's own relMSE over every pixel, estimated from its two halves.
    pub rel_mse: f64,
    /// The same over the surface pixels.
    pub rel_mse_surfaces: f64,
    /// Fraction of the pixels that are surface pixels.
    pub surface_fraction: f64,
}

/// One equal-time measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Run {
    /// relMSE against the reference over every pixel, as measured.
    pub rel_mse: f64,
    /// relMSE against the reference over the surface pixels only (see [`surface_mask`]).
    pub rel_mse_surfaces: f64,
    /// Iterations (samples per pixel) completed in the time budget.
    pub iterations: u32,
    /// Wall-clock seconds of the render.
    pub seconds: f64,
    /// ReSTIR DI's ray counters, for the ReSTIR methods.
    pub restir_di: Option<RestirDiStats>,
}

impl Run {
    /// Seconds per iteration.
    pub fn seconds_per_iteration(&self) -> f64 {
        self.seconds / f64::from(self.iterations.max(1))
    }
}

/// Reads one pass's accumulated seconds.
pub type PassSecondsOf = fn(&RestirDiPassSeconds) -> f64;

/// The ReSTIR DI passes of the per-pass timing table, in frame order: the column name and the
/// pass's accumulated seconds.
pub const PASSES: [(&str, PassSecondsOf); 6] = [
    ("G-buffer", |p| p.gbuffer),
    ("candidates", |p| p.initial_candidates),
    ("visibility", |p| p.visibility),
    ("temporal", |p| p.temporal),
    ("spatial", |p| p.spatial),
    ("shading", |p| p.shading),
];

/// Shortest time per iteration (at the smallest light count) a growth ratio of
/// [`BenchReport::pass_growth_table`] is computed from: 0.005 ms, the resolution of the table.
pub const PASS_RATIO_MIN_SECONDS: f64 = 5e-6;

/// Seconds per iteration of each ReSTIR DI pass, medians over the repeats.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassTimes {
    /// One entry per [`PASSES`] entry, in that order.
    pub passes: [f64; PASSES.len()],
    /// The median over the repeats of the sum over the passes (the sum of `passes` when there
    /// is one repeat).
    pub total: f64,
}

/// The measurements of one method at one light count.
#[derive(Clone, Debug, PartialEq)]
pub struct MethodResult {
    /// The method.
    pub method: Method,
    /// One entry per repeat, in repeat order.
    pub runs: Vec<Run>,
}

impl MethodResult {
    /// Median of `f` over the repeats (NaN without runs or with a NaN value).
    fn median_over_runs(&self, f: impl Fn(&Run) -> f64) -> f64 {
        median(&self.runs.iter().map(f).collect::<Vec<_>>()).unwrap_or(f64::NAN)
    }

    /// Median measured relMSE over the repeats.
    pub fn rel_mse(&self) -> f64 {
        self.median_over_runs(|r| r.rel_mse)
    }

    /// Median measured relMSE over the surface pixels, over the repeats.
    pub fn rel_mse_surfaces(&self) -> f64 {
        self.median_over_runs(|r| r.rel_mse_surfaces)
    }

    /// Median iterations over the repeats.
    pub fn iterations(&self) -> f64 {
        self.median_over_runs(|r| f64::from(r.iterations))
    }

    /// Median seconds per iteration over the repeats.
    pub fn seconds_per_iteration(&self) -> f64 {
        self.median_over_runs(Run::seconds_per_iteration)
    }

    /// Seconds per iteration of each ReSTIR DI pass ([`RestirDiStats::pass_seconds`] divided by
    /// the run's iterations), medians over the repeats; `None` for the path tracer.
    pub fn pass_seconds_per_iteration(&self) -> Option<PassTimes> {
        let per_run: Vec<(RestirDiPassSeconds, f64)> = self
            .runs
            .iter()
            .map(|r| Some((r.restir_di?.pass_seconds, f64::from(r.iterations.max(1)))))
            .collect::<Option<_>>()?;
        let med = |f: &dyn Fn(&RestirDiPassSeconds) -> f64| {
            median(&per_run.iter().map(|(p, n)| f(p) / n).collect::<Vec<_>>()).unwrap_or(f64::NAN)
        };
        Some(PassTimes {
            passes: PASSES.map(|(_, pass)| med(&pass)),
            total: med(&RestirDiPassSeconds::total),
        })
    }

    /// Rays per pixel per iteration by ReSTIR DI stage (primary, visibility reuse, MIS shadow
    /// rays, shading), summed over the repeats; `None` for the path tracer.
    pub fn restir_rays_per_pixel(&self, pixels: u64) -> Option<[f64; 4]> {
        let mut total = [0u64; 4];
        let mut iterations = 0u64;
        for r in &self.runs {
            let s = r.restir_di?;
            total[0] += s.primary_rays;
            total[1] += s.visibility_rays;
            total[2] += s.mis_shadow_rays;
            total[3] += s.shading_rays;
            iterations += u64::from(r.iterations);
        }
        let d = (iterations * pixels).max(1) as f64;
        Some(total.map(|t| t as f64 / d))
    }
}

/// Every measurement at one light count.
#[derive(Clone, Debug, PartialEq)]
pub struct LightCountResult {
    /// Emissive triangles in the scene.
    pub lights: usize,
    /// The reference.
    pub reference: ReferenceInfo,
    /// One entry per measured method, in [`BenchSettings::methods`] order.
    pub methods: Vec<MethodResult>,
}

impl LightCountResult {
    /// The measurements of `method`.
    pub fn method(&self, method: Method) -> Option<&MethodResult> {
        self.methods.iter().find(|m| m.method == method)
    }

    /// The median relMSE of `method` (over every pixel, or the surface pixels only) with the
    /// reference's own relMSE subtracted (floored at zero).
    pub fn corrected_rel_mse(&self, method: Method, surfaces: bool) -> Option<f64> {
        self.method(method).map(|m| {
            if surfaces {
                (m.rel_mse_surfaces() - self.reference.rel_mse_surfaces).max(0.0)
            } else {
                (m.rel_mse() - self.reference.rel_mse).max(0.0)
            }
        })
    }

    /// Reference-corrected relMSE of `method` over that of the power-selection path tracer
    /// (the "ratio" columns; below 1 is better than the path tracer).
    pub fn ratio_to_path_power(&self, method: Method, surfaces: bool) -> Option<f64> {
        let base = self.corrected_rel_mse(Method::PathPower, surfaces)?;
        let e = self.corrected_rel_mse(method, surfaces)?;
        (base > 0.0).then(|| e / base)
    }
}

/// What the results file says about the machine.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MachineInfo {
    /// CPU model name (from the kernel's CPU information, "unknown CPU" when unavailable).
    pub cpu_model: String,
    /// Logical cores available to this process.
    pub cores: usize,
    /// The `restir` version.
    pub restir_version: String,
    /// The Embree version traced with (filled once a world exists).
    pub embree_version: String,
    /// UTC date of the run, `YYYY-MM-DD`.
    pub date: String,
}

impl MachineInfo {
    /// Reads the CPU model and core count of this machine and today's date.
    pub fn detect() -> MachineInfo {
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| cpu_model_from_cpuinfo(&s))
            .unwrap_or_else(|| "unknown CPU".to_string());
        let cores = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1);
        let days = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_secs() / 86_400)
            .unwrap_or(0);
        MachineInfo {
            cpu_model,
            cores,
            restir_version: env!("CARGO_PKG_VERSION").to_string(),
            embree_version: String::new(),
            date: civil_date(days as i64),
        }
    }

    /// A file-name-safe name of the machine: the CPU model in lower case, words joined by `-`,
    /// and the core count (e.g. `intel-r-xeon-r-processor-2c`).
    pub fn slug(&self) -> String {
        let mut s = String::new();
        for word in self
            .cpu_model
            .split(|c: char| !c.is_ascii_alphanumeric())
            .filter(|w| !w.is_empty())
        {
            s.push_str(&word.to_ascii_lowercase());
            s.push('-');
        }
        format!("{s}{}c", self.cores)
    }
}

/// The first `model name` of a `/proc/cpuinfo` text.
pub fn cpu_model_from_cpuinfo(cpuinfo: &str) -> Option<String> {
    cpuinfo.lines().find_map(|line| {
        let (key, value) = line.split_once(':')?;
        (key.trim() == "model name" && !value.trim().is_empty()).then(|| value.trim().to_string())
    })
}

/// `YYYY-MM-DD` of the day `days` after 1970-01-01 (proleptic Gregorian; H. Hinnant's
/// `civil_from_days`).
pub fn civil_date(days: i64) -> String {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}")
}

/// The median of `values` (mean of the middle two for an even count); `None` when empty or when
/// a value is NaN.
pub fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// The relMSE of the mean of two independent half references `a` and `b`, estimated from their
/// difference: with per-pixel noise variance σ² in each half, E[(a − b)²] = 2σ² and the mean
/// has variance σ²/2, so the estimate is mean over pixels and RGB of (a − b)² / (4 (r² + ε)),
/// r = (a + b)/2, ε = [`REL_MSE_EPSILON`], over the pixels where `mask` is true (every pixel
/// when `None`; 0 when no pixel is). Returns the estimate and the reference image r.
pub fn half_reference_rel_mse(
    a: &Image,
    b: &Image,
    mask: Option<&[bool]>,
) -> Result<(f64, Image), FilmError> {
    // rel_mse checks sizes and finiteness.
    film::rel_mse(a, b)?;
    let (ra, rb) = (a.rgb()?, b.rgb()?);
    let (mut sum, mut count) = (0.0f64, 0usize);
    let mut mean = Vec::with_capacity(ra.len());
    for (i, (pa, pb)) in ra.iter().zip(&rb).enumerate() {
        let counted = mask.map_or(true, |m| m.get(i).copied().unwrap_or(false));
        let mut m = [0f32; 3];
        for c in 0..3 {
            let (x, y) = (f64::from(pa[c]), f64::from(pb[c]));
            let r = 0.5 * (x + y);
            if counted {
                sum += (x - y) * (x - y) / (4.0 * (r * r + REL_MSE_EPSILON));
            }
            m[c] = r as f32;
        }
        count += usize::from(counted);
        mean.push(m);
    }
    let estimate = if count > 0 {
        sum / (3 * count) as f64
    } else {
        0.0
    };
    Ok((estimate, Image::from_rgb(a.width(), a.height(), &mean)?))
}

/// [`film::rel_mse`] over the pixels where `mask` is true only (0 when no pixel is).
pub fn rel_mse_masked(test: &Image, reference: &Image, mask: &[bool]) -> Result<f64, FilmError> {
    // rel_mse checks sizes and finiteness.
    film::rel_mse(test, reference)?;
    let (t, r) = (test.rgb()?, reference.rgb()?);
    let (mut sum, mut count) = (0.0f64, 0usize);
    for ((pt, pr), _) in t.iter().zip(&r).zip(mask).filter(|(_, &m)| m) {
        for c in 0..3 {
            let (x, y) = (f64::from(pt[c]), f64::from(pr[c]));
            sum += (x - y) * (x - y) / (y * y + REL_MSE_EPSILON);
        }
        count += 1;
    }
    Ok(if count > 0 {
        sum / (3 * count) as f64
    } else {
        0.0
    })
}

/// Stratified primary rays per pixel side of [`surface_mask`].
pub const SURFACE_MASK_RAYS_PER_SIDE: u32 = 8;

/// The surface pixels of an image: those where none of `per_side`² stratified primary rays
/// hits an emitter. Emitters seen by the camera are noise of pixel antialiasing, the same for
/// every light-sampling method (each spends one primary ray per iteration); leaving their pixels
/// out measures the direct lighting of surfaces alone. Row-major, `width × height` entries.
pub fn surface_mask(
    world: &World,
    camera: &scene::Camera,
    width: u32,
    height: u32,
    per_side: u32,
) -> Vec<bool> {
    use rayon::prelude::*;
    let per_side = per_side.max(1);
    let inv = 1.0 / per_side as f32;
    (0..width as usize * height as usize)
        .into_par_iter()
        .map(|i| {
            let (x, y) = ((i % width as usize) as f32, (i / width as usize) as f32);
            (0..per_side * per_side).all(|k| {
                let film = glam::Vec2::new(
                    x + ((k % per_side) as f32 + 0.5) * inv,
                    y + ((k / per_side) as f32 + 0.5) * inv,
                );
                let (origin, dir) = camera.generate_ray(film, width, height);
                let ray = crate::embree::Ray::new(origin, dir, f32::INFINITY);
                world.intersect(&ray).map_or(true, |hit| {
                    let m = world.surface(&ray, &hit).material as usize;
                    !world
                        .scene
                        .materials
                        .get(m)
                        .is_some_and(|m| m.is_emissive())
                })
            })
        })
        .collect()
}

/// A seed for `role` (0: test runs, 1 and 2: reference halves) and `index` (the repeat), mixed
/// from `seed` by SplitMix64 so that different roles never share random streams.
pub fn derive_seed(seed: u64, role: u64, index: u64) -> u64 {
    let mut z =
        seed ^ role.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03);
    for _ in 0..2 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
    }
    z
}

/// A finished benchmark.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchReport {
    /// The settings it ran with.
    pub settings: BenchSettings,
    /// The machine.
    pub machine: MachineInfo,
    /// The command line that ran it, as it should be quoted in the results file.
    pub command_line: String,
    /// Total wall-clock seconds.
    pub seconds: f64,
    /// One entry per light count, in settings order.
    pub results: Vec<LightCountResult>,
}

/// Runs the benchmark. `log` receives one line per finished render (for progress output).
pub fn run(
    settings: &BenchSettings,
    command_line: &str,
    log: &mut dyn FnMut(&str),
) -> Result<BenchReport, BenchError> {
    settings.validate()?;
    let start = Instant::now();
    let mut machine = MachineInfo::detect();
    let mut results = Vec::with_capacity(settings.lights.len());
    for &lights in &settings.lights {
        let scene = generate::many_lights(lights, settings.scene_seed);
        let camera = scene::select_camera(&scene.cameras, None, &scene.bounds())
            .unwrap_or_else(|_| scene::Camera::framing(&scene.bounds()));
        let world = World::new(scene).map_err(|source| BenchError::World { lights, source })?;
        machine.embree_version = world.embree_version().to_string();
        let render = |integrator: IntegratorSettings,
                      budget: Budget,
                      seed: u64,
                      what: &str|
         -> Result<RenderOutput, BenchError> {
            let s = RenderSettings {
                width: settings.width,
                height: settings.height,
                budget,
                seed,
                threads: settings.threads,
                camera: camera.clone(),
                aovs: Default::default(),
                integrator,
            };
            integrators::render(&world, &s, &mut |_| true).map_err(|source| BenchError::Render {
                lights,
                what: what.to_string(),
                source,
            })
        };
        // 1. The reference, as two independent halves.
        let half = Budget::Samples(settings.reference_spp / 2);
        let reference_method = Method::PathPower.integrator(&settings.restir);
        let a = render(
            reference_method.clone(),
            half,
            derive_seed(settings.seed, 1, 0),
            "reference",
        )?;
        let b = render(
            reference_method,
            half,
            derive_seed(settings.seed, 2, 0),
            "reference",
        )?;
        let compare_error = |what: &str| {
            let what = what.to_string();
            move |source| BenchError::Compare {
                lights,
                what,
                source,
            }
        };
        let mask = surface_mask(
            &world,
            &camera,
            settings.width,
            settings.height,
            SURFACE_MASK_RAYS_PER_SIDE,
        );
        let (ref_rel_mse, reference) = half_reference_rel_mse(&a.image, &b.image, None)
            .map_err(compare_error("reference halves"))?;
        let (ref_rel_mse_surfaces, _) = half_reference_rel_mse(&a.image, &b.image, Some(&mask))
            .map_err(compare_error("reference halves"))?;
        let reference_info = ReferenceInfo {
            spp: settings.reference_spp,
            seconds: a.stats.seconds + b.stats.seconds,
            rel_mse: ref_rel_mse,
            rel_mse_surfaces: ref_rel_mse_surfaces,
            surface_fraction: mask.iter().filter(|&&m| m).count() as f64 / mask.len().max(1) as f64,
        };
        log(&format!(
            "{lights} lights: reference {} spp in {:.1} s, own relMSE {:.3e} (surfaces {:.3e}, {:.0}% of the pixels)",
            reference_info.spp,
            reference_info.seconds,
            reference_info.rel_mse,
            reference_info.rel_mse_surfaces,
            100.0 * reference_info.surface_fraction
        ));
        // 2. Equal-time renders.
        let measured = settings.methods();
        let mut methods = Vec::with_capacity(measured.len());
        for method in measured {
            let mut runs = Vec::with_capacity(settings.repeat as usize);
            for repeat in 0..settings.repeat {
                let out = render(
                    method.integrator(&settings.restir),
                    Budget::Seconds(settings.seconds),
                    derive_seed(settings.seed, 0, u64::from(repeat)),
                    method.name(),
                )?;
                let rel_mse =
                    film::rel_mse(&out.image, &reference).map_err(compare_error(method.name()))?;
                let rel_mse_surfaces = rel_mse_masked(&out.image, &reference, &mask)
                    .map_err(compare_error(method.name()))?;
                let run = Run {
                    rel_mse,
                    rel_mse_surfaces,
                    iterations: out.stats.iterations,
                    seconds: out.stats.seconds,
                    restir_di: out.restir_di,
                };
                let passes = run
                    .restir_di
                    .map(|r| format_passes(&r.pass_seconds, run.iterations))
                    .unwrap_or_default();
                log(&format!(
                    "{lights} lights: {method} (repeat {}): relMSE {rel_mse:.3e} (surfaces {rel_mse_surfaces:.3e}), {} iterations, {:.1} ms/iteration{passes}",
                    repeat + 1,
                    run.iterations,
                    1e3 * run.seconds_per_iteration()
                ));
                runs.push(run);
            }
            methods.push(MethodResult { method, runs });
        }
        results.push(LightCountResult {
            lights,
            reference: reference_info,
            methods,
        });
    }
    Ok(BenchReport {
        settings: settings.clone(),
        machine,
        command_line: command_line.to_string(),
        seconds: start.elapsed().as_secs_f64(),
        results,
    })
}

/// `n` with thousands grouped by a thin space-free comma (`1,000,000`).
fn group_thousands(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// ` (G-buffer 1.20, candidates 3.40, ... ms)`: the passes' milliseconds per iteration of one
/// run, for the log.
fn format_passes(p: &RestirDiPassSeconds, iterations: u32) -> String {
    let n = f64::from(iterations.max(1));
    let parts: Vec<String> = PASSES
        .iter()
        .map(|(name, pass)| format!("{name} {:.2}", 1e3 * pass(p) / n))
        .collect();
    format!(" ({} ms)", parts.join(", "))
}

/// A ratio as `0.123x`, or `n/a`.
fn format_ratio(r: Option<f64>) -> String {
    match r {
        Some(r) if r.is_finite() => format!("{r:.3}x"),
        _ => "n/a".to_string(),
    }
}

impl BenchReport {
    /// The main table, Markdown: one row per (light count, method) with the measured relMSE over
    /// the surface pixels and over every pixel, each with its ratio to the power-selection path
    /// tracer's (both relMSEs less the reference's own), iterations and time per iteration.
    pub fn table(&self) -> String {
        let mut t = String::new();
        t.push_str("| lights | method | relMSE surfaces | vs path, power | relMSE all | vs path, power | iterations | ms/iteration |\n");
        t.push_str("|---:|:---|---:|---:|---:|---:|---:|---:|\n");
        for lc in &self.results {
            for m in &lc.methods {
                let _ = writeln!(
                    t,
                    "| {} | {} | {:.4e} | {} | {:.4e} | {} | {} | {:.1} |",
                    group_thousands(lc.lights),
                    m.method,
                    m.rel_mse_surfaces(),
                    format_ratio(lc.ratio_to_path_power(m.method, true)),
                    m.rel_mse(),
                    format_ratio(lc.ratio_to_path_power(m.method, false)),
                    format_number(m.iterations()),
                    1e3 * m.seconds_per_iteration(),
                );
            }
        }
        t
    }

    /// The reference table: per light count, spp, seconds, own relMSE and its share of the
    /// power path tracer's measured relMSE.
    pub fn reference_table(&self) -> String {
        let mut t = String::new();
        t.push_str("| lights | reference spp | seconds | surface pixels | own relMSE surfaces | share of path-power | share of best unbiased ReSTIR | own relMSE all | share of path-power |\n");
        t.push_str("|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
        for lc in &self.results {
            let share = |own: f64, m: Option<f64>| match m {
                Some(m) if m > 0.0 => format!("{:.1}%", 100.0 * own / m),
                _ => "n/a".to_string(),
            };
            let power = lc.method(Method::PathPower);
            let best_restir = lc
                .methods
                .iter()
                .filter(|m| m.method.is_restir() && m.method != Method::RestirNone)
                .map(MethodResult::rel_mse_surfaces)
                .fold(None, |acc: Option<f64>, e| {
                    Some(acc.map_or(e, |a| a.min(e)))
                });
            let r = &lc.reference;
            let _ = writeln!(
                t,
                "| {} | {} | {:.1} | {:.1}% | {:.3e} | {} | {} | {:.3e} | {} |",
                group_thousands(lc.lights),
                r.spp,
                r.seconds,
                100.0 * r.surface_fraction,
                r.rel_mse_surfaces,
                share(
                    r.rel_mse_surfaces,
                    power.map(MethodResult::rel_mse_surfaces)
                ),
                share(r.rel_mse_surfaces, best_restir),
                r.rel_mse,
                share(r.rel_mse, power.map(MethodResult::rel_mse)),
            );
        }
        t
    }

    /// Time per iteration of each method at every light count, and its growth relative to the
    /// first (smallest) light count.
    pub fn timing_table(&self) -> String {
        let mut t = String::from("| method |");
        let mut sep = String::from("|:---|");
        for lc in &self.results {
            let _ = write!(t, " ms/iter @ {} |", group_thousands(lc.lights));
            sep.push_str("---:|");
        }
        if let (Some(first), true) = (self.results.first(), self.results.len() > 1) {
            for lc in &self.results[1..] {
                let _ = write!(
                    t,
                    " {} / {} |",
                    group_thousands(lc.lights),
                    group_thousands(first.lights)
                );
                sep.push_str("---:|");
            }
        }
        t.push('\n');
        t.push_str(&sep);
        t.push('\n');
        for method in self.methods() {
            let times: Vec<Option<f64>> = self
                .results
                .iter()
                .map(|lc| lc.method(method).map(MethodResult::seconds_per_iteration))
                .collect();
            let _ = write!(t, "| {method} |");
            for s in &times {
                match s {
                    Some(s) => {
                        let _ = write!(t, " {:.1} |", 1e3 * s);
                    }
                    None => t.push_str(" n/a |"),
                }
            }
            if times.len() > 1 {
                for s in &times[1..] {
                    let r = match (times[0], *s) {
                        (Some(a), Some(b)) if a > 0.0 => Some(b / a),
                        _ => None,
                    };
                    let _ = write!(t, " {} |", format_ratio(r));
                }
            }
            t.push('\n');
        }
        t
    }

    /// The methods in the results, in table order (those of the first light count, then any
    /// others).
    pub fn methods(&self) -> Vec<Method> {
        let mut methods: Vec<Method> = Vec::new();
        for m in self.results.iter().flat_map(|lc| &lc.methods) {
            if !methods.contains(&m.method) {
                methods.push(m.method);
            }
        }
        methods
    }

    /// Milliseconds per iteration of each ReSTIR DI pass and their total, one row per light
    /// count and ReSTIR DI method (RIS and the ReSTIR rows), medians over the repeats.
    pub fn pass_table(&self) -> String {
        let mut t = String::from("| lights | method |");
        let mut sep = String::from("|---:|:---|");
        for (name, _) in PASSES {
            let _ = write!(t, " {name} |");
            sep.push_str("---:|");
        }
        t.push_str(" total |\n");
        sep.push_str("---:|\n");
        t.push_str(&sep);
        for lc in &self.results {
            for m in &lc.methods {
                if let Some(p) = m.pass_seconds_per_iteration() {
                    let _ = write!(t, "| {} | {} |", group_thousands(lc.lights), m.method);
                    for s in p.passes {
                        let _ = write!(t, " {:.2} |", 1e3 * s);
                    }
                    let _ = writeln!(t, " {:.2} |", 1e3 * p.total);
                }
            }
        }
        t
    }

    /// Growth of each pass's time per iteration of [`Method::RestirPairwise`] from the smallest
    /// to the largest light count: ms per iteration at both and their ratio, one row per pass
    /// and one for the total. `None` when fewer than two different light counts have that
    /// method's pass times. A ratio is `n/a` where the smaller count's time is below
    /// [`PASS_RATIO_MIN_SECONDS`] (a pass that is off or takes no measurable time).
    pub fn pass_growth_table(&self) -> Option<String> {
        let method = Method::RestirPairwise;
        let timed: Vec<(usize, PassTimes)> = self
            .results
            .iter()
            .filter_map(|lc| Some((lc.lights, lc.method(method)?.pass_seconds_per_iteration()?)))
            .collect();
        let small = timed.iter().min_by_key(|(n, _)| *n)?;
        let large = timed.iter().max_by_key(|(n, _)| *n)?;
        if small.0 == large.0 {
            return None;
        }
        let (ns, nl) = (group_thousands(small.0), group_thousands(large.0));
        let mut t = String::new();
        let _ = writeln!(
            t,
            "| pass ({method}) | ms/iter @ {ns} | ms/iter @ {nl} | {nl} / {ns} |"
        );
        t.push_str("|:---|---:|---:|---:|\n");
        let rows = PASSES
            .iter()
            .enumerate()
            .map(|(i, (name, _))| (*name, small.1.passes[i], large.1.passes[i]))
            .chain(std::iter::once(("total", small.1.total, large.1.total)));
        for (name, a, b) in rows {
            let ratio = (a >= PASS_RATIO_MIN_SECONDS).then(|| b / a);
            let _ = writeln!(
                t,
                "| {name} | {:.2} | {:.2} | {} |",
                1e3 * a,
                1e3 * b,
                format_ratio(ratio)
            );
        }
        Some(t)
    }

    /// ReSTIR DI rays per pixel per iteration, by stage.
    pub fn rays_table(&self) -> String {
        let pixels = u64::from(self.settings.width) * u64::from(self.settings.height);
        let mut t = String::new();
        t.push_str("| lights | method | primary | visibility reuse | MIS shadow | shading |\n");
        t.push_str("|---:|:---|---:|---:|---:|---:|\n");
        for lc in &self.results {
            for m in &lc.methods {
                if let Some(r) = m.restir_rays_per_pixel(pixels) {
                    let _ = writeln!(
                        t,
                        "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} |",
                        group_thousands(lc.lights),
                        m.method,
                        r[0],
                        r[1],
                        r[2],
                        r[3]
                    );
                }
            }
        }
        t
    }

    /// The whole results file, Markdown.
    pub fn to_markdown(&self) -> String {
        let s = &self.settings;
        let m = &self.machine;
        let mut out = String::new();
        let _ = writeln!(out, "# ReSTIR DI benchmark: {}\n", m.slug());
        let _ = writeln!(out, "- Machine: {}, {} logical cores", m.cpu_model, m.cores);
        let _ = writeln!(
            out,
            "- restir {}, Embree {}",
            m.restir_version, m.embree_version
        );
        let _ = writeln!(out, "- Date (UTC): {}", m.date);
        let _ = writeln!(out, "- Command: `{}`", self.command_line);
        let _ = writeln!(
            out,
            "- Scenes: `many_lights(n, {})` at {}x{}, camera \"overview\"; {} s per method, {} repeat(s) (median), seed {}, threads {}",
            s.scene_seed,
            s.width,
            s.height,
            s.seconds,
            s.repeat,
            s.seed,
            if s.threads == 0 { "all".to_string() } else { s.threads.to_string() }
        );
        let _ = writeln!(out, "- Total time: {:.0} s\n", self.seconds);
        out.push_str("## Equal-time error\n\n");
        out.push_str(
            "relMSE = mean of (t − r)² / (r² + 0.01) over pixels and RGB against the reference. \
             \"surfaces\" counts only the pixels where none of 8×8 stratified primary rays sees \
             an emitter (camera-visible emitters are antialiasing noise, the same per iteration \
             for every method); \"all\" counts every pixel. The ratios are of the relMSE less \
             the reference's own (below) to the power-selection path tracer's, same pixels \
             (below 1 is better). \
             All path tracers use `max_depth = 1`. ",
        );
        let rows = if s.restir_is_default() {
            "the ReSTIR rows use the default settings"
        } else {
            "the ReSTIR rows (except \"defaults\") use"
        };
        let _ = write!(
            out,
            "RIS is ReSTIR DI with temporal, spatial and visibility reuse off ({}); {rows}: {}.",
            describe_candidates(&s.restir),
            describe_restir(&s.restir)
        );
        if !s.restir_is_default() {
            let _ = write!(
                out,
                " \"{}\" uses the library defaults: {}.",
                Method::RestirPairwiseDefaults,
                describe_restir(&RestirDiSettings::default())
            );
        }
        out.push_str("\n\n");
        out.push_str(&self.table());
        out.push_str("\n## Reference\n\n");
        out.push_str(
            "Path tracer, `max_depth = 1`, power light selection, rendered as two independent \
             halves; its own relMSE is estimated from their difference and should be a small \
             share of the errors measured.\n\n",
        );
        out.push_str(&self.reference_table());
        out.push_str("\n## Time per iteration\n\n");
        out.push_str(
            "Wall-clock time of the equal-time renders divided by the iterations done (each \
             iteration of ReSTIR DI is a whole frame: G-buffer, candidates, visibility, temporal, \
             spatial, shading), and its growth with the light count.\n\n",
        );
        out.push_str(&self.timing_table());
        out.push_str("\n## Time per iteration by pass\n\n");
        out.push_str(
            "Milliseconds per iteration of each ReSTIR DI pass (the integrator's accumulated \
             wall-clock seconds per pass divided by the iterations done; median over the \
             repeats). The total is the sum over the passes; the rest of the time per iteration \
             above is the render loop's own (film, progress).\n\n",
        );
        out.push_str(&self.pass_table());
        match self.pass_growth_table() {
            Some(g) => {
                let _ = write!(
                    out,
                    "\nGrowth of each pass of {} with the light count:\n\n{g}",
                    Method::RestirPairwise
                );
            }
            None => out.push_str("\n(One light count: no growth per pass to show.)\n"),
        }
        out.push_str("\n## ReSTIR DI rays per pixel per iteration\n\n");
        out.push_str(&self.rays_table());
        out
    }
}

/// The initial candidates of `r` in words, e.g. `32 light candidates` or `32 light and 1 BSDF
/// candidates`.
pub fn describe_candidates(r: &RestirDiSettings) -> String {
    match r.bsdf_candidates {
        0 => format!("{} light candidates", r.candidates),
        b => format!("{} light and {b} BSDF candidates", r.candidates),
    }
}

/// The ReSTIR DI settings of `r` that shape the benchmark rows, in words: candidates, visibility
/// reuse, temporal reuse and its M cap, spatial reuse, the visibility cache, and the light
/// sampler when it is not the default power sampler.
pub fn describe_restir(r: &RestirDiSettings) -> String {
    let on_off = |b: bool| if b { "on" } else { "off" };
    let mut parts = vec![
        describe_candidates(r),
        format!("visibility reuse {}", on_off(r.visibility_reuse)),
        if r.temporal {
            format!("temporal reuse on with M cap {}", r.m_cap)
        } else {
            "temporal reuse off".to_string()
        },
        match r.spatial_passes {
            0 => "spatial reuse off".to_string(),
            n => format!(
                "{n} spatial pass{} of {} neighbours in {} px",
                if n == 1 { "" } else { "es" },
                r.spatial_samples,
                r.radius
            ),
        },
    ];
    if r.visibility_cache {
        parts.push("visibility cache on".to_string());
    }
    if !r.light_tiles {
        parts.push("light candidates drawn directly (no presampled light tiles)".to_string());
    }
    if r.light_sampler != RestirDiSettings::default().light_sampler {
        parts.push(format!("{} light sampler", r.light_sampler));
    }
    parts.join(", ")
}

/// An iteration count: integral when it is one, else with one decimal (medians of two).
fn format_number(x: f64) -> String {
    if x.fract() == 0.0 {
        format!("{x:.0}")
    } else {
        format!("{x:.1}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_even_and_bad_inputs() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[7.0]), Some(7.0));
        assert_eq!(median(&[]), None);
        assert_eq!(median(&[1.0, f64::NAN]), None);
    }

    #[test]
    fn civil_dates() {
        assert_eq!(civil_date(0), "1970-01-01");
        assert_eq!(civil_date(59), "1970-03-01");
        assert_eq!(civil_date(11_016), "2000-02-29");
        assert_eq!(civil_date(19_723), "2024-01-01");
        assert_eq!(civil_date(-1), "1969-12-31");
    }

    #[test]
    fn cpu_model_and_slug() {
        let text = "processor\t: 0\nvendor_id\t: GenuineIntel\nmodel name\t: Intel(R) Xeon(R) Gold 6230\nflags\t: fpu\n";
        let model = cpu_model_from_cpuinfo(text);
        assert_eq!(model.as_deref(), Some("Intel(R) Xeon(R) Gold 6230"));
        assert_eq!(cpu_model_from_cpuinfo("processor : 0\n"), None);
        let m = MachineInfo {
            cpu_model: model.unwrap_or_default(),
            cores: 2,
            restir_version: "0.1.0".into(),
            embree_version: "3.13.5".into(),
            date: "2024-01-01".into(),
        };
        assert_eq!(m.slug(), "intel-r-xeon-r-gold-6230-2c");
    }

    #[test]
    fn seeds_differ_by_role_and_index() {
        let seeds = [
            derive_seed(0, 0, 0),
            derive_seed(0, 0, 1),
            derive_seed(0, 1, 0),
            derive_seed(0, 2, 0),
            derive_seed(1, 0, 0),
        ];
        for i in 0..seeds.len() {
            for j in i + 1..seeds.len() {
                assert_ne!(seeds[i], seeds[j], "seeds {i} and {j} collide");
            }
        }
        assert_eq!(derive_seed(5, 1, 3), derive_seed(5, 1, 3));
    }

    #[test]
    fn half_reference_estimate_is_exact_on_known_images() {
        // Halves 1 ± d in every channel: r = 1, estimate (2d)² / (4 (1 + ε)) = d² / (1 + ε).
        let d = 0.1f32;
        let a = Image::from_rgb(2, 1, &[[1.0 + d; 3]; 2]).expect("image");
        let b = Image::from_rgb(2, 1, &[[1.0 - d; 3]; 2]).expect("image");
        let (e, r) = half_reference_rel_mse(&a, &b, None).expect("estimate");
        let expected = f64::from(d) * f64::from(d) / (1.0 + REL_MSE_EPSILON);
        assert!((e - expected).abs() < 1e-6, "expected {expected}, got {e}");
        assert_eq!(r.rgb().expect("rgb"), vec![[1.0f32; 3]; 2]);
        let (zero, _) = half_reference_rel_mse(&a, &a, None).expect("estimate");
        assert_eq!(zero, 0.0);
        let small = Image::from_rgb(1, 1, &[[1.0; 3]]).expect("image");
        assert!(half_reference_rel_mse(&a, &small, None).is_err());
        // A mask keeps the pixels it selects only.
        let c = Image::from_rgb(2, 1, &[[1.0 + d; 3], [1.0 - d; 3]]).expect("image");
        let (masked, _) = half_reference_rel_mse(&a, &c, Some(&[false, true])).expect("estimate");
        assert!(
            (masked - expected).abs() < 1e-6,
            "expected {expected}, got {masked}"
        );
        let full = film::rel_mse(&b, &a).expect("rel_mse");
        let kept = rel_mse_masked(&b, &a, &[true, false]).expect("rel_mse");
        assert!((kept - full).abs() < 1e-12, "expected {full}, got {kept}");
        assert_eq!(
            rel_mse_masked(&b, &c, &[false, true]).expect("rel_mse"),
            0.0
        );
    }

    #[test]
    fn half_reference_estimate_matches_true_error_statistically() {
        // Halves = truth + independent N(0, σ²)-like noise (sums of uniforms); the estimate
        // must match the mean's actual relMSE against the truth. 30 000 values: the relative
        // standard error of either is about 1%, the tolerance 6% is > 4 standard errors
        // (significance < 1e-4), and a factor-of-2 error (e.g. dividing by 2 instead of 4)
        // would be caught.
        let mut rng = crate::sampling::Rng::new(7, 11);
        let n = 10_000usize;
        let truth = 0.5f64;
        let mut noise = || {
            let s: f32 = (0..4).map(|_| rng.next_f32() - 0.5).sum();
            0.1 * s
        };
        let a: Vec<[f32; 3]> = (0..n)
            .map(|_| [0; 3].map(|_| truth as f32 + noise()))
            .collect();
        let b: Vec<[f32; 3]> = (0..n)
            .map(|_| [0; 3].map(|_| truth as f32 + noise()))
            .collect();
        let ia = Image::from_rgb(n as u32, 1, &a).expect("image");
        let ib = Image::from_rgb(n as u32, 1, &b).expect("image");
        let (estimate, reference) = half_reference_rel_mse(&ia, &ib, None).expect("estimate");
        let t = Image::from_rgb(n as u32, 1, &vec![[truth as f32; 3]; n]).expect("image");
        let actual = film::rel_mse(&reference, &t).expect("rel_mse");
        assert!(
            (estimate / actual - 1.0).abs() < 0.06,
            "expected the estimate {estimate:.4e} within 6% of the actual relMSE {actual:.4e}"
        );
    }

    /// The base ReSTIR settings of [`fake_report`]: temporal reuse off, radius 8.
    fn fake_restir() -> RestirDiSettings {
        RestirDiSettings {
            temporal: false,
            radius: 8.0,
            ..RestirDiSettings::default()
        }
    }

    /// Pass seconds of a run of `iterations` iterations: per iteration G-buffer 1 ms,
    /// candidates 2 ms × `candidates_factor`, visibility 0.5, temporal 0.25, spatial 1.5,
    /// shading 0.75 ms, all times `scale`.
    fn fake_passes(iterations: u32, candidates_factor: f64, scale: f64) -> RestirDiPassSeconds {
        let k = 1e-3 * scale * f64::from(iterations);
        RestirDiPassSeconds {
            gbuffer: k,
            initial_candidates: 2.0 * candidates_factor * k,
            visibility: 0.5 * k,
            temporal: 0.25 * k,
            spatial: 1.5 * k,
            shading: 0.75 * k,
        }
    }

    /// Every method at 1 000 and 1 000 000 lights, three repeats each. The ReSTIR DI methods'
    /// per-iteration pass times are [`fake_passes`] scaled by 1, 2 and 4 in the three repeats
    /// (median 2), with candidates 3 times slower at 1 000 000 lights.
    fn fake_report() -> BenchReport {
        let run = |rel_mse, iterations, stats: Option<RestirDiPassSeconds>| Run {
            rel_mse,
            rel_mse_surfaces: 0.5 * rel_mse,
            iterations,
            seconds: 1.0,
            restir_di: stats.map(|pass_seconds| RestirDiStats {
                pass_seconds,
                ..RestirDiStats::default()
            }),
        };
        let results = [1000usize, 1_000_000]
            .into_iter()
            .map(|lights| LightCountResult {
                lights,
                reference: ReferenceInfo {
                    spp: 64,
                    seconds: 2.0,
                    rel_mse: 0.001,
                    rel_mse_surfaces: 0.0005,
                    surface_fraction: 0.5,
                },
                methods: Method::ALL
                    .into_iter()
                    .enumerate()
                    .map(|(i, method)| {
                        let restir = matches!(
                            method.integrator(&fake_restir()),
                            IntegratorSettings::RestirDi(_)
                        );
                        let factor = if lights > 1000 { 3.0 } else { 1.0 };
                        let passes = |n, scale| restir.then(|| fake_passes(n, factor, scale));
                        MethodResult {
                            method,
                            runs: vec![
                                run(0.1 / (i + 1) as f64 + 0.001, 10, passes(10, 1.0)),
                                run(0.5, 20, passes(20, 2.0)),
                                run(0.0, 30, passes(30, 4.0)),
                            ],
                        }
                    })
                    .collect(),
            })
            .collect();
        BenchReport {
            settings: BenchSettings {
                restir: fake_restir(),
                ..BenchSettings::default()
            },
            machine: MachineInfo {
                cpu_model: "Test CPU".into(),
                cores: 2,
                restir_version: "0.1.0".into(),
                embree_version: "3.13.5".into(),
                date: "2024-01-01".into(),
            },
            command_line: "restir bench".into(),
            seconds: 10.0,
            results,
        }
    }

    #[test]
    fn table_formatting_medians_and_ratios() {
        let report = fake_report();
        let table = report.table();
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines.len(), 2 + 2 * Method::ALL.len(), "table:\n{table}");
        // Median of (0.1/(i+1) + 0.001, 0.5, 0) is the first run; path, power is i = 1:
        // corrected 0.05, RIS (i = 2) corrected 0.1/3, ratio 2/3.
        let ris = lines
            .iter()
            .find(|l| l.starts_with("| 1,000 | RIS (no reuse) |"))
            .expect("RIS row at 1,000 lights");
        // Surfaces: halved relMSEs and reference, the same ratio.
        assert_eq!(
            *ris,
            "| 1,000 | RIS (no reuse) | 1.7167e-2 | 0.667x | 3.4333e-2 | 0.667x | 20 | 50.0 |",
        );
        let power = lines
            .iter()
            .find(|l| l.starts_with("| 1,000,000 | path, power |"))
            .expect("power row at 1M lights");
        assert!(
            power.contains("| 1.000x | 5.1000e-2 | 1.000x |"),
            "row: {power}"
        );
        let md = report.to_markdown();
        for needle in [
            "Test CPU, 2 logical cores",
            "Embree 3.13.5",
            "2024-01-01",
            "`restir bench`",
            "| 1,000,000 / 1,000 |",
            "## Time per iteration by pass",
        ] {
            assert!(md.contains(needle), "expected {needle:?} in:\n{md}");
        }
    }

    #[test]
    fn header_states_the_restir_settings() {
        let md = fake_report().to_markdown();
        for needle in [
            "RIS is ReSTIR DI with temporal, spatial and visibility reuse off (32 light candidates)",
            "the ReSTIR rows (except \"defaults\") use: 32 light candidates, visibility reuse off, \
             temporal reuse off, 1 spatial pass of 5 neighbours in 8 px.",
            "\"ReSTIR DI, pairwise, defaults\" uses the library defaults: 32 light candidates, \
             visibility reuse off, temporal reuse on with M cap 20, 1 spatial pass of 5 neighbours \
             in 30 px.",
        ] {
            assert!(md.contains(needle), "expected {needle:?} in:\n{md}");
        }
        let mut report = fake_report();
        report.settings.restir = RestirDiSettings {
            bias_correction: BiasCorrection::Talbot,
            ..RestirDiSettings::default()
        };
        let md = report.to_markdown();
        assert!(
            md.contains("the ReSTIR rows use the default settings: 32 light candidates")
                && !md.contains("uses the library defaults"),
            "expected the defaults stated once in:\n{md}"
        );
        let other = RestirDiSettings {
            candidates: 8,
            bsdf_candidates: 1,
            m_cap: 5.0,
            spatial_passes: 2,
            spatial_samples: 3,
            visibility_reuse: false,
            visibility_cache: true,
            light_sampler: LightSamplerKind::Uniform,
            ..RestirDiSettings::default()
        };
        assert_eq!(
            describe_restir(&other),
            "8 light and 1 BSDF candidates, visibility reuse off, temporal reuse on with M cap 5, \
             2 spatial passes of 3 neighbours in 30 px, visibility cache on, uniform light sampler"
        );
        let none = RestirDiSettings {
            spatial_passes: 0,
            ..RestirDiSettings::default()
        };
        assert!(
            describe_restir(&none).ends_with("spatial reuse off"),
            "{}",
            describe_restir(&none)
        );
    }

    #[test]
    fn pass_tables_report_medians_per_iteration() {
        let report = fake_report();
        let table = report.pass_table();
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(
            lines[0],
            "| lights | method | G-buffer | candidates | visibility | temporal | spatial | shading | total |"
        );
        // RIS and four ReSTIR rows at two light counts; the path tracers have no passes.
        assert_eq!(lines.len(), 2 + 2 * 5, "table:\n{table}");
        assert!(!table.contains("path, "), "path tracer rows in:\n{table}");
        // Per-iteration scales 1, 2, 4 over runs of 10, 20, 30 iterations: the median is 2.
        assert!(
            lines.contains(
                &"| 1,000 | RIS (no reuse) | 2.00 | 4.00 | 1.00 | 0.50 | 3.00 | 1.50 | 12.00 |"
            ),
            "table:\n{table}"
        );
        assert!(
            lines.contains(&"| 1,000,000 | ReSTIR DI, pairwise, defaults | 2.00 | 12.00 | 1.00 | 0.50 | 3.00 | 1.50 | 20.00 |"),
            "table:\n{table}"
        );
        let growth = report.pass_growth_table().expect("two light counts");
        let lines: Vec<&str> = growth.lines().collect();
        assert_eq!(
            lines[0],
            "| pass (ReSTIR DI, pairwise) | ms/iter @ 1,000 | ms/iter @ 1,000,000 | 1,000,000 / 1,000 |"
        );
        assert_eq!(lines.len(), 2 + PASSES.len() + 1, "table:\n{growth}");
        for expected in [
            "| G-buffer | 2.00 | 2.00 | 1.000x |",
            "| candidates | 4.00 | 12.00 | 3.000x |",
            "| shading | 1.50 | 1.50 | 1.000x |",
            "| total | 12.00 | 20.00 | 1.667x |",
        ] {
            assert!(
                lines.contains(&expected),
                "expected {expected:?} in:\n{growth}"
            );
        }
        // Light counts out of order: still smallest to largest.
        let mut reversed = report.clone();
        reversed.results.reverse();
        assert_eq!(
            reversed.pass_growth_table().as_deref(),
            Some(growth.as_str())
        );
        // A pass that takes no time (temporal reuse off) has no ratio.
        let mut untimed = report.clone();
        for m in untimed.results.iter_mut().flat_map(|lc| &mut lc.methods) {
            for r in &mut m.runs {
                if let Some(stats) = &mut r.restir_di {
                    stats.pass_seconds.temporal = 1e-9;
                }
            }
        }
        let growth = untimed.pass_growth_table().expect("two light counts");
        assert!(
            growth.contains("| temporal | 0.00 | 0.00 | n/a |"),
            "expected no ratio for an untimed pass in:\n{growth}"
        );
        // One light count: no growth.
        let mut one = report;
        one.results.truncate(1);
        assert_eq!(one.pass_growth_table(), None);
        assert!(one.to_markdown().contains("no growth per pass"));
    }

    #[test]
    fn methods_follow_the_base_restir_settings() {
        let d = BenchSettings::default();
        assert!(d.restir_is_default());
        assert_eq!(d.methods(), Method::ALL[..6].to_vec());
        // The rows choose their bias correction: a base differing only there is the default.
        let talbot = BenchSettings {
            restir: RestirDiSettings {
                bias_correction: BiasCorrection::Talbot,
                ..RestirDiSettings::default()
            },
            ..BenchSettings::default()
        };
        assert_eq!(talbot.methods(), d.methods());
        let base = RestirDiSettings {
            candidates: 8,
            ..fake_restir()
        };
        let s = BenchSettings {
            restir: base.clone(),
            ..BenchSettings::default()
        };
        assert_eq!(s.methods(), Method::ALL.to_vec());
        let restir_of = |m: Method| match m.integrator(&base) {
            IntegratorSettings::RestirDi(r) => r,
            IntegratorSettings::Path(p) => panic!("{m}: expected ReSTIR DI, got {p:?}"),
        };
        assert_eq!(
            restir_of(Method::Ris),
            RestirDiSettings {
                temporal: false,
                spatial_passes: 0,
                visibility_reuse: false,
                ..base.clone()
            }
        );
        for (m, b) in [
            (Method::RestirNone, BiasCorrection::None),
            (Method::RestirTalbot, BiasCorrection::Talbot),
            (Method::RestirPairwise, BiasCorrection::Pairwise),
        ] {
            assert_eq!(
                restir_of(m),
                RestirDiSettings {
                    bias_correction: b,
                    ..base.clone()
                }
            );
        }
        assert_eq!(
            restir_of(Method::RestirPairwiseDefaults),
            RestirDiSettings::default()
        );
        match Method::PathPower.integrator(&base) {
            IntegratorSettings::Path(p) => {
                assert_eq!((p.max_depth, p.light_sampler), (1, LightSamplerKind::Power))
            }
            other => panic!("expected the path tracer, got {other:?}"),
        }
    }

    #[test]
    fn settings_are_validated() {
        assert!(BenchSettings::default().validate().is_ok());
        for bad in [
            BenchSettings {
                lights: vec![],
                ..Default::default()
            },
            BenchSettings {
                lights: vec![0],
                ..Default::default()
            },
            BenchSettings {
                reference_spp: 3,
                ..Default::default()
            },
            BenchSettings {
                seconds: 0.0,
                ..Default::default()
            },
            BenchSettings {
                repeat: 0,
                ..Default::default()
            },
            BenchSettings {
                width: 0,
                ..Default::default()
            },
        ] {
            assert!(
                matches!(bad.validate(), Err(BenchError::InvalidSetting(_))),
                "{bad:?} passed validation"
            );
        }
        let bad_restir = BenchSettings {
            restir: RestirDiSettings {
                m_cap: 0.0,
                ..RestirDiSettings::default()
            },
            ..Default::default()
        };
        assert!(
            matches!(bad_restir.validate(), Err(BenchError::Restir(_))),
            "m_cap 0 passed validation"
        );
    }

    #[test]
    fn smoke_end_to_end() {
        let settings = BenchSettings {
            lights: vec![100],
            width: 16,
            height: 16,
            seconds: 0.2,
            reference_spp: 32,
            threads: 2,
            ..Default::default()
        };
        let mut lines = 0;
        let report = run(&settings, "restir bench --lights 100", &mut |_| lines += 1).expect("run");
        assert_eq!(lines, 1 + settings.methods().len());
        let lc = &report.results[0];
        assert!(lc.reference.rel_mse.is_finite() && lc.reference.rel_mse > 0.0);
        assert!(
            lc.reference.surface_fraction > 0.0 && lc.reference.surface_fraction < 1.0,
            "expected some but not all pixels to be surface pixels, got {}",
            lc.reference.surface_fraction
        );
        for m in &lc.methods {
            assert!(
                m.rel_mse().is_finite() && m.rel_mse() > 0.0,
                "{}: relMSE {}",
                m.method,
                m.rel_mse()
            );
            assert!(m.iterations() >= 1.0, "{}: no iteration", m.method);
            assert_eq!(
                m.runs[0].restir_di.is_some(),
                m.method != Method::PathPower && m.method != Method::PathUniform
            );
        }
        let passes = report.pass_table();
        assert_eq!(passes.lines().count(), 2 + 4, "table:\n{passes}");
        for m in lc.methods.iter().filter(|m| m.runs[0].restir_di.is_some()) {
            let p = m.pass_seconds_per_iteration().expect("pass times");
            let sum: f64 = p.passes.iter().sum();
            assert!(
                p.total > 0.0 && (sum - p.total).abs() <= 1e-9 * p.total,
                "{}: expected a positive total equal to the sum {sum} of the passes, got {}",
                m.method,
                p.total
            );
            // The passes are timed inside the render, so they cannot exceed its wall clock.
            assert!(
                p.total <= m.seconds_per_iteration() * (1.0 + 1e-6),
                "{}: passes {} s/iteration exceed the render's {} s/iteration",
                m.method,
                p.total,
                m.seconds_per_iteration()
            );
        }
        let table = report.table();
        for method in settings.methods() {
            let row = table
                .lines()
                .find(|l| l.starts_with(&format!("| 100 | {} |", method.name())))
                .unwrap_or_else(|| panic!("no row for {method} in:\n{table}"));
            assert!(
                !row.contains("NaN") && !row.contains("inf"),
                "non-finite numbers in {row}"
            );
        }
        assert!(report
            .to_markdown()
            .contains(&report.machine.embree_version));
    }
}
