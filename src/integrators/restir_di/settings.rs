//! The settings of ReSTIR DI: one struct, its defaults stated once (in [`Default`]), and the
//! check of every range ([`RestirDiSettings::validate`]).

use crate::integrators::reuse::{BiasCorrection, ReuseParams};
use crate::lights::LightSamplerKind;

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
    /// Initial BSDF candidates per pixel, MIS-combined with the light candidates (balance
    /// heuristic in area measure); implies the visibility test.
    pub bsdf_candidates: u32,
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
            // Bitterli et al. 2020's M = 32 light candidates.
            candidates: 32,
            // One BSDF candidate, MIS-combined with the light candidates, as production
            // renderers pair light with BSDF sampling: without it a dim emitter among bright
            // ones is almost never proposed (the test `a_dim_softbox_among_bright_lamps_is_found`).
            // Its price on the benchmark plaza (160x90, 2 s, no temporal, radius 3, pairwise):
            // 23-50% more time per iteration (its ray, visibility reuse and the ray-traced MIS
            // weights it implies) and 1-8% more relMSE at equal time, at 1k and 32k lights.
            bsdf_candidates: 1,
            light_sampler: LightSamplerKind::Power,
            // A candidate pass whose cost does not grow with the light count (measured in the
            // benchmark: 70.6 ms against 279.5 ms at a million lights).
            light_tiles: true,
            // At a fixed camera it costs more shadow rays (one here and the ray-traced MIS
            // weights it makes necessary) than it saves in variance (measured in the benchmark).
            visibility_reuse: false,
            temporal: true,
            // The paper's cap of 20 × the current confidence.
            m_cap: 20.0,
            // The paper's k = 5 neighbours in a 30-pixel disk, one pass.
            spatial_samples: 5,
            radius: 30.0,
            spatial_passes: 1,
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
        if self.visibility_cache_max_offset < 0.0 || self.visibility_cache_max_offset.is_nan() {
            return bad("visibility cache offset is negative".into());
        }
        Ok(())
    }

    /// Whether the domains' supports are visibility-filtered (docs/restir.md §4): visibility
    /// reuse zeroes occluded samples, and BSDF candidates are visible by construction.
    pub(crate) fn filtered(&self) -> bool {
        self.visibility_reuse || self.bsdf_candidates > 0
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
            filtered: self.filtered(),
            #[cfg(test)]
            fault: crate::integrators::reuse::mis::MisFault::None,
        }
    }
}
