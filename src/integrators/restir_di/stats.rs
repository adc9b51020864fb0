//! What ReSTIR DI counts: rays per stage and wall-clock seconds per pass, since the integrator
//! was created.

/// Accumulated wall-clock seconds of each ReSTIR DI pass since the integrator was created (one
/// `Instant` pair per pass and iteration, never per pixel).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RestirDiPassSeconds {
    /// Stage 1: primary rays, G-buffer and the pixels' shading domains (resolved materials).
    pub gbuffer: f64,
    /// Stage 2: initial light (and BSDF) candidates.
    pub initial_candidates: f64,
    /// Stage 3: visibility reuse (shadow test of each initial sample).
    pub visibility: f64,
    /// Stage 4: temporal reuse.
    pub temporal: f64,
    /// Stage 5: spatial reuse, all passes.
    pub spatial: f64,
    /// Stage 6: shading into the film.
    pub shading: f64,
}

impl RestirDiPassSeconds {
    /// The sum over the passes.
    pub fn total(&self) -> f64 {
        self.gbuffer
            + self.initial_candidates
            + self.visibility
            + self.temporal
            + self.spatial
            + self.shading
    }
}

/// Counters of a ReSTIR DI integrator since it was created.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RestirDiStats {
    /// Primary rays.
    pub primary_rays: u64,
    /// Rays traced for BSDF candidates.
    pub bsdf_candidate_rays: u64,
    /// Shadow rays of visibility reuse.
    pub visibility_rays: u64,
    /// Shadow rays traced inside MIS weights (ray-traced bias correction).
    pub mis_shadow_rays: u64,
    /// Rays of shading: its shadow rays and the BSDF samples combined there.
    pub shading_rays: u64,
    /// Shadow rays the visibility cache saved (not traced, so not in [`Self::rays`]).
    pub cache_saved_rays: u64,
    /// Wall-clock seconds per pass.
    pub pass_seconds: RestirDiPassSeconds,
}

impl RestirDiStats {
    /// Every ray traced, of all stages.
    pub fn rays(&self) -> u64 {
        self.primary_rays
            + self.bsdf_candidate_rays
            + self.visibility_rays
            + self.mis_shadow_rays
            + self.shading_rays
    }
}
