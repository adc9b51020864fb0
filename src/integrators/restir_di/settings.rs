//! The settings of ReSTIR DI: one struct, its defaults stated once (in [`Default`]), and the
//! check of every range ([`RestirDiSettings::validate`]).

use std::fmt;
use std::str::FromStr;

use crate::integrators::reuse::{BiasCorrection, ReuseParams};
use crate::lights::LightSamplerKind;

/// Where ReSTIR DI's BSDF samples meet its light candidates (docs/restir.md §3, §10).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum BsdfStrategy {
    /// [`Self::Resampled`] at glossy hits, [`Self::Shading`] at the others: only the glossy
    /// domains' targets include visibility. The default.
    #[default]
    Auto,
    /// MIS-combined with the final light sample at shading (the balance heuristic of a path
    /// tracer's light and BSDF sampling): not reused, and the reservoirs' targets stay
    /// unshadowed, so reuse needs no shadow rays.
    Shading,
    /// As RIS candidates in the initial reservoir, which neighbours then reuse; they are
    /// visible by construction, so every target includes visibility and the unbiased MIS
    /// weights of reuse trace shadow rays.
    Resampled,
}

/// A BSDF-strategy name that is not `auto`, `shading` or `resampled`.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[error("unknown BSDF strategy '{0}' (expected 'auto', 'shading' or 'resampled')")]
pub struct UnknownBsdfStrategy(pub String);

impl BsdfStrategy {
    /// Every strategy, in the order the CLI lists them.
    pub const ALL: [BsdfStrategy; 3] = [
        BsdfStrategy::Auto,
        BsdfStrategy::Shading,
        BsdfStrategy::Resampled,
    ];

    /// The name parsed by [`FromStr`].
    pub fn name(self) -> &'static str {
        match self {
            BsdfStrategy::Auto => "auto",
            BsdfStrategy::Shading => "shading",
            BsdfStrategy::Resampled => "resampled",
        }
    }
}

impl fmt::Display for BsdfStrategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for BsdfStrategy {
    type Err = UnknownBsdfStrategy;

    /// Parses `auto`, `shading` or `resampled` (case-insensitive, surrounding spaces ignored).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        BsdfStrategy::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(t))
            .ok_or_else(|| UnknownBsdfStrategy(s.to_string()))
    }
}

/// Errors of the ReSTIR DI settings.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum RestirDiError {
    /// A setting outside its range.
    #[error("invalid ReSTIR DI setting: {0}")]
    InvalidSetting(String),
}

/// Settings of ReSTIR DI. The defaults live in one place, the [`Default`] impl, with the reason
/// for each; the CLI's help and the C ABI take them from there.
#[derive(Clone, Debug, PartialEq)]
pub struct RestirDiSettings {
    /// Initial light candidates per pixel (M).
    pub candidates: u32,
    /// BSDF samples per pixel, MIS-combined with the light candidates (balance heuristic in
    /// area measure) where `bsdf_strategy` says: at shading, or as initial candidates (which
    /// implies the visibility test at the domains that draw them, or at every domain with
    /// [`BsdfStrategy::Resampled`]).
    pub bsdf_candidates: u32,
    /// Initial BSDF candidates per pixel where the primary hit is glossy
    /// ([`SurfaceParams::is_glossy`](crate::materials::SurfaceParams::is_glossy)), in place of
    /// `bsdf_candidates`: light candidates rarely land in a narrow lobe.
    pub glossy_bsdf_candidates: u32,
    /// Where the BSDF samples are combined with the light candidates.
    pub bsdf_strategy: BsdfStrategy,
    /// How light candidates choose a light (for the tree: at the domain's point and normal).
    pub light_sampler: LightSamplerKind,
    /// Draw light candidates from tiles of light points presampled once per iteration
    /// (Wyman & Panteleev 2021), which makes the candidate pass's cost independent of the light
    /// count; otherwise each candidate is drawn from the whole light set. Both are unbiased.
    /// Tiles are drawn before the receivers are known, so they need a light sampler that does
    /// not use the context: [`Self::with_light_sampler`] turns them off for the tree, and
    /// [`Self::validate`] rejects them with it.
    pub light_tiles: bool,
    /// Shadow-test each initial reservoir's sample and zero W when occluded (Bitterli 2020's
    /// visibility reuse).
    pub visibility_reuse: bool,
    /// Reuse the previous iteration's reservoir.
    pub temporal: bool,
    /// Cap of the history's confidence, in multiples of the current one.
    pub m_cap: f32,
    /// Spatial neighbours per pass (K, at most
    /// [`MAX_SPATIAL_SAMPLES`](crate::integrators::reuse::MAX_SPATIAL_SAMPLES)).
    pub spatial_samples: u32,
    /// Radius of the neighbour disk in pixels.
    pub radius: f32,
    /// Spatial passes (ping-pong).
    pub spatial_passes: u32,
    /// Samples the last spatial pass hands to shading per pixel, picked among the inputs it
    /// combined (1 to [`MAX_SHADING_SAMPLES`](crate::integrators::reuse::MAX_SHADING_SAMPLES);
    /// 1 shades the reservoir's sample alone; docs/restir.md §10).
    pub shading_samples: u32,
    /// Smallest cosine between a neighbour's shading normal and this pixel's.
    pub normal_threshold: f32,
    /// Largest relative depth difference of a neighbour.
    pub depth_threshold: f32,
    /// MIS weights of reuse.
    pub bias_correction: BiasCorrection,
    /// Reuse shadow-ray results for unchanged samples (an approximation, see the
    /// `visibility` stage).
    pub visibility_cache: bool,
    /// Oldest reusable visibility-cache entry, in iterations.
    pub visibility_cache_max_age: u32,
    /// Largest shading-point jitter for a cache hit, relative to the camera distance.
    pub visibility_cache_max_offset: f32,
}

impl Default for RestirDiSettings {
    fn default() -> Self {
        RestirDiSettings {
            // Two candidates from the light tree, which already chooses by importance at the
            // shading point (Bitterli et al. 2020's M = 32 is for power or uniform proposals).
            // Equal time, restir-di, pairwise, seeds 1/2, relMSE against long references (the
            // benchmark plaza 160x90, 3 s; the default scene 320x180, 8 s): 32 power candidates
            // from light tiles 1.09e-2 / 1.13e-2 (1k lights), 1.76e-2 / 1.76e-2 (32k), 3.32e-3 /
            // 3.17e-3 (default scene); 2 tree candidates 5.55e-3 / 5.58e-3, 9.95e-3 / 9.65e-3,
            // 2.70e-3 / 2.98e-3; 4: 5.58e-3 / 5.92e-3, 9.85e-3 / 8.79e-3, 3.28e-3 / 3.22e-3; 8:
            // 6.32e-3 / 6.91e-3, 1.14e-2 / 1.17e-2. The glossy scene: equal within noise.
            candidates: 2,
            // One BSDF candidate, MIS-combined with the light candidates, as production
            // renderers pair light with BSDF sampling: without it a dim emitter among bright
            // ones is almost never proposed (the test `a_dim_softbox_among_bright_lamps_is_found`).
            // Resampled into the reservoirs, its price on the benchmark plaza (160x90, 3 s,
            // pairwise, 1k and 32k lights) was 29-43% more relMSE at equal time than light
            // candidates alone (its ray, visibility reuse and the ray-traced MIS weights it
            // implies); combined at shading (`bsdf_strategy`), 5-20% less than resampled.
            bsdf_candidates: 1,
            // On a glossy surface ReSTIR DI is as good as its BSDF candidates (light candidates
            // rarely land in the lobe, and neighbours' samples rarely fit it). Default scene,
            // 320x180, 12 iterations, 2 seeds, relMSE of the direct light on the gold sphere
            // (α = 0.014) with 1, 4 and 8: 0.049, 0.032, 0.025 (whole image 0.0175, 0.0168,
            // 0.0165). On the glossy test scene (a metal floor of α = 0.09) the error did not
            // change while 4 and 8 cost 5% and 11% more time: 4 is the compromise.
            glossy_bsdf_candidates: 4,
            // Resampled at glossy hits, at shading elsewhere. Equal-time relMSE of the direct
            // light, medians of 3 seeds (shading / resampled / auto): the glossy test scene
            // (metal floor, 320x180, 6 s) 9.7e-4 / 6.6e-4 / 5.9e-4; the default scene
            // (320x180, 8 s) 3.7e-3 / 4.0e-3 / 3.9e-3; the benchmark plaza (160x90, 3 s, no
            // glossy surface, so auto = shading) 0.187 / 0.197 of the path tracer's at 1k
            // lights and 0.090 / 0.113 at 32k. Resampling pays on a glossy floor, where the
            // reuse of what BSDF samples find matters; elsewhere the shadow rays it costs in
            // reuse (visibility enters every target) do not.
            bsdf_strategy: BsdfStrategy::Auto,
            // The light tree, as on paths (see `candidates`).
            light_sampler: LightSamplerKind::Tree,
            // Tiles cannot draw from the tree (it needs the receiver). With power selection
            // they make the candidate pass's cost independent of the light count (measured
            // in the benchmark: 70.6 ms against 279.5 ms at a million lights, 32 candidates).
            light_tiles: false,
            // At a fixed camera it costs more shadow rays (one here and the ray-traced MIS
            // weights it makes necessary) than it saves in variance (measured in the benchmark).
            visibility_reuse: false,
            // Off for stills: the film averages the iterations, and temporal reuse correlates
            // them. Measured on the default scene (320x180, 16 iterations, radius 5, 2 seeds,
            // relMSE of the direct light): no temporal reuse 0.0136, M cap 1 0.0139, M cap 3
            // 0.0148; at equal time, with the paper's cap 20 and 30 px, 2.1x worse than without
            // (the benchmark plaza: 3-4x, bench/results-*.md). Turn it on for animation.
            // Without it each pixel keeps its spatial neighbours for the whole render, which
            // lowered relMSE × iterations 1.1-1.3x (docs/restir.md §8).
            temporal: false,
            // The paper's cap of 20 × the current confidence (when temporal reuse is on).
            m_cap: 20.0,
            // The paper's k = 5 neighbours, one pass: 8 neighbours or a second pass gain 5% and
            // 11% per iteration and cost 17% and 30% more time (default scene, 320x180).
            spatial_samples: 5,
            // A small disk: neighbours close by have similar domains, so their MIS weights are
            // high. Default scene, no temporal reuse, relMSE of the direct light: at 320x180
            // (8 s, 2 seeds, per iteration) 3 px ≈ 6 px < 10 px (+5%) < 20 px (+13%); at
            // 640x360 (8 iterations) 5 px 0.0194, 10 px 0.0200, 20 px 0.0216. The paper's
            // 30 px is for a moving camera at 1920x1080.
            radius: 5.0,
            spatial_passes: 1,
            // Three picks: most of the selection coin's noise (visibility, colour) goes for two
            // more shadow rays. Equal time, relMSE against long references, seeds 1 / 2 (1, 2,
            // 3, 4 picks): the benchmark plaza at 256x192, 8 s, 1k lights 2.78e-3 / 3.15e-3,
            // 2.32e-3 / 2.74e-3, 2.11e-3 / 2.49e-3, 2.16e-3 / 2.39e-3; 32k lights 1.04e-2 /
            // 9.27e-3, 8.70e-3 / 7.80e-3, 7.64e-3 / 8.24e-3, 7.86e-3 / 8.42e-3; the default
            // scene's direct light at 320x180, 8 s, 2.40e-3 / 2.39e-3, 1.93e-3 / 1.89e-3,
            // 1.76e-3 / 1.73e-3, 1.70e-3 / 1.72e-3. Scenes not used to choose it (320x180, 4 s,
            // 1 and 3 picks): punctual_lights 2.80e-4 / 2.94e-4 and 1.96e-4 / 1.96e-4,
            // many_light_room 1.05e-2 / 1.15e-2 and 7.31e-3 / 8.13e-3.
            shading_samples: 3,
            // The paper's similarity tests: normals within 25°, depths within 10%.
            normal_threshold: 0.9,
            depth_threshold: 0.1,
            // Unbiased at O(k) cost.
            bias_correction: BiasCorrection::Pairwise,
            // An approximation (biased), so off.
            visibility_cache: false,
            visibility_cache_max_age: 4,
            visibility_cache_max_offset: 0.01,
        }
    }
}

impl RestirDiSettings {
    /// These settings with light candidates chosen by `light_sampler`, and without light tiles
    /// when that sampler needs the receiver (the light tree), which tiles cannot give it.
    pub fn with_light_sampler(self, light_sampler: LightSamplerKind) -> Self {
        RestirDiSettings {
            light_sampler,
            light_tiles: self.light_tiles && !light_sampler.uses_context(),
            ..self
        }
    }

    /// Checks every setting's range.
    pub fn validate(&self) -> Result<(), RestirDiError> {
        let bad = |m: String| Err(RestirDiError::InvalidSetting(m));
        if self.candidates == 0 {
            // BSDF candidates alone never find punctual lights, which every target includes.
            return bad("at least one light candidate is needed (BSDF candidates cannot sample punctual lights)".into());
        }
        if self.light_tiles && self.light_sampler.uses_context() {
            return bad(format!(
                "light tiles are presampled before the shading points are known, so they cannot \
                 draw from the '{}' light sampler, which chooses by importance at the shading \
                 point: turn light tiles off (--light-tiles false)",
                self.light_sampler
            ));
        }
        self.reuse_params()
            .validate()
            .map_err(RestirDiError::InvalidSetting)?;
        if self.visibility_cache && !self.temporal {
            return bad("the visibility cache serves the samples temporal reuse keeps: it needs temporal reuse".into());
        }
        if self.visibility_cache && self.reuse_params().picks_for_shading() {
            return bad("the visibility cache keeps the visibility of one shaded sample per pixel: use it with --shading-samples 1".into());
        }
        if self.visibility_cache_max_offset < 0.0 || self.visibility_cache_max_offset.is_nan() {
            return bad("visibility cache offset is negative".into());
        }
        Ok(())
    }

    /// Whether every domain's support is visibility-filtered (docs/restir.md §4): visibility
    /// reuse zeroes occluded samples, and resampled BSDF candidates are visible by construction
    /// (the targets of every domain then include visibility, also of those without BSDF
    /// candidates). With [`BsdfStrategy::Auto`] only the glossy domains' are
    /// ([`Self::filtered_at`]).
    pub(crate) fn filtered(&self) -> bool {
        self.visibility_reuse
            || (self.bsdf_strategy == BsdfStrategy::Resampled && self.any_bsdf_samples())
    }

    /// Whether the support of a domain (`glossy` or not) is visibility-filtered.
    pub(crate) fn filtered_at(&self, glossy: bool) -> bool {
        self.filtered() || self.resampled_at(glossy)
    }

    /// Whether any domain's support may be visibility-filtered (the visibility pass runs).
    pub(crate) fn any_filtered(&self) -> bool {
        self.filtered_at(false) || self.filtered_at(true)
    }

    /// Whether a domain (`glossy` or not) streams its BSDF samples into its initial reservoir.
    pub(crate) fn resampled_at(&self, glossy: bool) -> bool {
        let resampled = match self.bsdf_strategy {
            BsdfStrategy::Resampled => true,
            BsdfStrategy::Shading => false,
            BsdfStrategy::Auto => glossy,
        };
        resampled && self.bsdf_samples(glossy) > 0
    }

    /// The BSDF samples a domain (`glossy` or not) combines at shading.
    pub(crate) fn shading_bsdf_samples(&self, glossy: bool) -> u32 {
        if self.resampled_at(glossy) {
            0
        } else {
            self.bsdf_samples(glossy)
        }
    }

    /// Whether any domain combines BSDF samples at shading.
    pub(crate) fn bsdf_at_shading(&self) -> bool {
        self.shading_bsdf_samples(false) > 0 || self.shading_bsdf_samples(true) > 0
    }

    fn any_bsdf_samples(&self) -> bool {
        self.bsdf_candidates > 0 || self.glossy_bsdf_candidates > 0
    }

    /// The BSDF samples of a domain (`glossy` or not).
    pub(crate) fn bsdf_samples(&self, glossy: bool) -> u32 {
        if glossy {
            self.glossy_bsdf_candidates
        } else {
            self.bsdf_candidates
        }
    }

    /// The settings of the generic reuse passes.
    pub(crate) fn reuse_params(&self) -> ReuseParams {
        ReuseParams {
            temporal: self.temporal,
            m_cap: self.m_cap,
            spatial_samples: self.spatial_samples,
            spatial_passes: self.spatial_passes,
            radius: self.radius,
            normal_threshold: self.normal_threshold,
            depth_threshold: self.depth_threshold,
            bias_correction: self.bias_correction,
            shading_samples: self.shading_samples,
            #[cfg(test)]
            fault: crate::integrators::reuse::mis::MisFault::None,
        }
    }
}
