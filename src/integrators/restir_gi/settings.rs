//! The settings of ReSTIR GI: one struct, its defaults stated once (in [`Default`]), and the
//! check of every range ([`RestirGiSettings::validate`]).

use crate::integrators::path::PathSettings;
use crate::integrators::reuse::{BiasCorrection, ReuseParams};
use crate::lights::LightSamplerKind;

/// Errors of the ReSTIR GI settings.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum RestirGiError {
    /// A setting outside its range.
    #[error("invalid ReSTIR GI setting: {0}")]
    InvalidSetting(String),
}

/// Most paths continued from one glossy sample point ([`RestirGiSettings::glossy_paths`]).
pub const MAX_GLOSSY_PATHS: u32 = 16;

/// Settings of ReSTIR GI. The defaults live in one place, the [`Default`] impl, with the reason
/// for each; the CLI's help and the C ABI take them from there.
#[derive(Clone, Debug, PartialEq)]
pub struct RestirGiSettings {
    /// Longest path in bounces, as the path tracer's (1: no indirect light at all).
    pub max_depth: u32,
    /// Russian roulette of the paths continued from a sample point starts after this many
    /// bounces, as the path tracer's.
    pub rr_start: u32,
    /// How next-event estimation at sample points and along their paths chooses a light.
    pub light_sampler: LightSamplerKind,
    /// Reuse the previous iteration's reservoir.
    pub temporal: bool,
    /// Cap of the history's confidence, in multiples of the current one.
    pub m_cap: f32,
    /// Spatial neighbours per pass (at most
    /// [`MAX_SPATIAL_SAMPLES`](crate::integrators::reuse::MAX_SPATIAL_SAMPLES)).
    pub spatial_samples: u32,
    /// Radius of the neighbour disk in pixels.
    pub radius: f32,
    /// Spatial passes (ping-pong).
    pub spatial_passes: u32,
    /// Samples the last spatial pass picks among the reservoirs it combined for shading (1 to
    /// [`MAX_SHADING_SAMPLES`](crate::integrators::reuse::MAX_SHADING_SAMPLES); 1 shades the
    /// reservoir's sample alone; docs/restir.md §10).
    pub shading_samples: u32,
    /// Paths continued from a sharply glossy sample point (a specular lobe of GGX α below 0.016,
    /// the fixed ones of docs/restir.md §11), whose mean is its light (1 to
    /// [`MAX_GLOSSY_PATHS`]; docs/restir.md §11): such a sample is never shared, so this is
    /// the only way to give it more than one path per iteration.
    pub glossy_paths: u32,
    /// Smallest cosine between a neighbour's shading normal and this pixel's.
    pub normal_threshold: f32,
    /// Largest relative depth difference of a neighbour.
    pub depth_threshold: f32,
    /// MIS weights of reuse. The unbiased modes trace the visibility of every reconnection
    /// their weights need.
    pub bias_correction: BiasCorrection,
}

impl Default for RestirGiSettings {
    fn default() -> Self {
        let path = PathSettings::default();
        RestirGiSettings {
            // The same paths as the path tracer, so that `restir` converges to its image.
            max_depth: path.max_depth,
            rr_start: path.rr_start,
            light_sampler: path.light_sampler,
            // Measured for stills (320x180, 8 s, 2 seeds, relMSE against 4096-spp path-traced
            // references, on the default scene and the window room; README, "ReSTIR GI options"):
            // a 10-pixel disk with an M cap of 5 beat the paper's 30 px and cap 20 by 1.5x and
            // 1.7x; at 10 px, the cap of 5 beat no temporal reuse by 1.2x and 2.1x, 5 neighbours
            // beat 3 by 1.2x and 1.6x, and 20 px was 1.1x worse on the default scene.
            // A second spatial pass: per iteration 1.3x (default scene) and 2.4x (window room)
            // lower relMSE for 20% more time (320x180, 16 iterations); at 8 s, 2 seeds, 1.0x and
            // 1.7x. A third was worse on the default scene (1.2-1.3x), 3 neighbours in 2 passes
            // 1.3x worse in the window room, and a 20 px disk in 2 passes worse on both.
            temporal: true,
            m_cap: 5.0,
            spatial_samples: 5,
            radius: 10.0,
            spatial_passes: 2,
            // Three picks, as DI's: their reconnections were traced by the MIS weights, so they
            // cost a BSDF evaluation each. `restir` at 320x180, 8 s, seeds 1 / 2, relMSE against
            // 4096-spp references (1 and 3 picks): the default scene 1.20e-2 / 1.49e-2 and
            // 1.05e-2 / 1.08e-2; the window room 2.07e-2 / 2.30e-2 and 2.34e-2 / 2.37e-2, equal
            // per iteration there (20 iterations: 2.56e-2 / 2.39e-2 and 2.53e-2 / 2.37e-2) for
            // 7 ms more shading per iteration of 330. Not used to choose it: the Cornell box at
            // 320x180, 4 s, against a 1024-spp reference, 8.26e-4 / 8.34e-4 and 5.80e-4 / 6.05e-4.
            shading_samples: 3,
            // Four paths per fixed (sharply glossy) sample point. `restir` at 320x180, seeds 1-3,
            // relMSE against path-traced references, with 1 / 4 / 8 paths: per iteration (16
            // iterations) the default scene (its gold sphere) 1.12e-2 / 9.0e-3 / 8.7e-3 for about
            // 2% / 4.5% more time, and the glossy scene (32 iterations; its silver floor, α 0.09,
            // was fixed then) 5.27e-2 / 2.54e-2 / 2.32e-2 for 11% / 14% more; at equal time (8 s,
            // medians) the default scene 1.14e-2 / 9.06e-3 with 1 / 4. Eight was 1% better in
            // error × time on the default scene and 7% on the glossy one; four keeps the cost down
            // where most sample points are fixed (there each path is a path sample's worth of
            // rays). Sixteen gained nothing more on the default scene.
            glossy_paths: 4,
            // The DI similarity tests: normals within 25°, depths within 10%.
            normal_threshold: 0.9,
            depth_threshold: 0.1,
            // Unbiased at O(k) cost.
            bias_correction: BiasCorrection::Pairwise,
        }
    }
}

impl RestirGiSettings {
    /// Checks every setting's range.
    pub fn validate(&self) -> Result<(), RestirGiError> {
        if self.max_depth == 0 {
            // ReSTIR DI always adds the direct light (depth 1).
            return Err(RestirGiError::InvalidSetting(
                "max depth 0 (emission only) is the path tracer's; restir renders depth 1 and more"
                    .into(),
            ));
        }
        if !(1..=MAX_GLOSSY_PATHS).contains(&self.glossy_paths) {
            return Err(RestirGiError::InvalidSetting(format!(
                "glossy paths {} (1 to {MAX_GLOSSY_PATHS})",
                self.glossy_paths
            )));
        }
        self.reuse_params()
            .validate()
            .map_err(RestirGiError::InvalidSetting)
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

    /// The path tracer that continues paths from sample points.
    pub(crate) fn path_settings(&self) -> PathSettings {
        PathSettings {
            max_depth: self.max_depth,
            light_sampler: self.light_sampler,
            rr_start: self.rr_start,
        }
    }
}
