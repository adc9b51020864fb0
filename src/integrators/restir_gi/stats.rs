//! What ReSTIR GI counts: rays per stage and wall-clock seconds per pass, since the integrator
//! was created.

/// Accumulated wall-clock seconds of each ReSTIR GI pass since the integrator was created.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RestirGiPassSeconds {
    /// The initial sample: the ray to the sample point and the paths continued from it.
    pub initial_sample: f64,
    /// Temporal reuse.
    pub temporal: f64,
    /// Spatial reuse, all passes.
    pub spatial: f64,
    /// Shading.
    pub shading: f64,
}

impl RestirGiPassSeconds {
    /// The sum over the passes.
    pub fn total(&self) -> f64 {
        self.initial_sample + self.temporal + self.spatial + self.shading
    }
}

/// Counters of a ReSTIR GI integrator since it was created.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RestirGiStats {
    /// Rays of the initial samples: to the sample points, their next-event estimates and the
    /// continued paths.
    pub sample_rays: u64,
    /// Reconnection shadow rays traced inside MIS weights.
    pub mis_shadow_rays: u64,
    /// Reconnection shadow rays of shading.
    pub shading_rays: u64,
    /// Wall-clock seconds per pass.
    pub pass_seconds: RestirGiPassSeconds,
}

impl RestirGiStats {
    /// Every ray traced, of all stages.
    pub fn rays(&self) -> u64 {
        self.sample_rays + self.mis_shadow_rays + self.shading_rays
    }
}
