//! ReSTIR DI (Bitterli et al. 2020): direct lighting by spatiotemporal reservoir resampling, in
//! the GRIS formulation (Lin et al. 2022) that docs/restir.md sets out.
//!
//! One iteration ("frame") at a fixed or moving camera runs, each stage in its own file. The
//! ReSTIR driver ([`crate::integrators::restir`]) runs stage 1 for every variant;
//! [`RestirDi::resample`] runs stages 2–5 and [`RestirDi::shade`] stage 6:
//! 1. [`gbuffer`](crate::integrators::gbuffer) and [`domain`](crate::integrators::domain): one
//!    jittered primary hit per pixel, the emission seen by the camera, and the pixel's shading
//!    domain;
//! 2. `light_tiles` and `candidates`: `candidates` light samples (and, where `bsdf_strategy`
//!    resamples them, `bsdf_candidates`) per pixel, RIS with the unshadowed target
//!    p̂ = luminance(f_s · L_e · G); light candidates are drawn by the light sampler at the
//!    domain (by default the light tree), or from presampled tiles of light points
//!    (`light_tiles`, for samplers that do not need the receiver);
//! 3. `visibility`: at the domains whose targets include visibility, `W = 0` for an occluded
//!    selected sample;
//! 4. [`temporal`](crate::integrators::reuse::temporal): the previous iteration's final
//!    reservoir at the reprojected pixel;
//! 5. [`spatial`](crate::integrators::reuse::spatial): `spatial_passes` ping-pong passes over
//!    `spatial_samples` neighbours;
//! 6. `shade`: `f_q(y) · W` with one shadow ray, and the BSDF samples combined at shading
//!    (docs/restir.md §10) where they are not resampled.
//!
//! Stages 4 and 5 are the generic reuse passes of [`crate::integrators::reuse`]; DI supplies
//! its sample, target and (identity) shift in `shift`. `settings` holds the options and their
//! defaults, `stats` the counters.
//!
//! Offline use averages the shaded iterations in the film; in the unbiased modes that mean
//! converges to the path tracer's direct lighting (`max_depth = 1`).
//!
//! # Measures
//! Triangle lights are sampled in area measure (`pmf · pdf_area`) and punctual lights are
//! discrete (`pmf`, a mass); a reservoir mixes both, each candidate's weight p̂/p_src being taken
//! in its own point's measure (see `domain`), which is exactly RIS on the mixed measure.
//!
//! # Bias correction and visibility
//! [`BiasCorrection::None`] weighs inputs by confidence (1/M): biased where domains differ.
//! [`BiasCorrection::Talbot`] (generalised balance heuristic, O(k²) target evaluations) and
//! [`BiasCorrection::Pairwise`] (O(k)) are unbiased. When a domain's support is filtered by
//! visibility (`visibility_reuse`, or resampled BSDF candidates, which are visible by
//! construction: at every domain with [`BsdfStrategy::Resampled`], at the glossy ones with
//! [`BsdfStrategy::Auto`]), its target becomes `p̂ · V` and the unbiased modes trace the shadow rays those
//! weights need ("ray-traced" bias correction): for pairwise two per neighbour, for Talbot one
//! per (input, other domain) pair, none for a sample at its own domain whose visibility is known.
//! They are counted in the render's ray counter and in [`RestirDiStats::mis_shadow_rays`]. The
//! output sample's visibility from its pixel is then known, so shading needs no further ray.
//!
//! # Confidence
//! Confidences add on combination; temporal reuse caps the history's at `m_cap` × the current
//! reservoir's (which keeps correct MIS weights unbiased and bounds how long history dominates).
//!
//! # Measured (the tests in `tests.rs` print these; 160 runs of 16 × 16 pixels each)
//! - `talbot` and `pairwise` match the path tracer within the tests' tolerance on the Cornell
//!   box, a glossy scene, punctual lights, 2048 lights, a softbox among bright lamps and a
//!   moving camera, with and without visibility reuse, BSDF candidates, light tiles, temporal
//!   reuse and spatial reuse whose neighbours land.
//! - `none` with light candidates only was biased low: −0.22% (Cornell box), −0.37% (glossy),
//!   −0.62% (punctual lights), −1.09%, −1.54% and −0.46% with visibility reuse; reusing
//!   neighbours of any orientation across the Cornell box's edges, −46%.
//! - The visibility cache (biased, off by default) moved the frame mean by less than 0.004% at
//!   640 × 360, single pixels by an RMS of 0.4–1.1% of the mean.
//!
//! # Stills
//! The defaults are for stills (the reasons, measured, are in `settings.rs`): temporal reuse
//! off, since at a fixed camera it correlates the iterations the film averages, and a 5 px
//! spatial radius, since close neighbours have similar domains. The paper's real-time settings
//! (temporal reuse with an M cap of 20, 30 px) were 2.1x worse at equal time on the default
//! scene and 3-4x worse in the many-light benchmark.

mod candidates;
mod light_tiles;
mod settings;
mod shade;
mod shift;
mod stats;
mod target;
mod visibility;

#[cfg(test)]
pub(crate) mod tests;

use glam::Vec3;

use crate::lights::LightSampler;
use crate::world::World;

use super::domain::Domain;
use super::iteration::PassClock;
use super::iteration::View;
use super::reuse::frame::{Reservoirs, Surfaces};
use super::reuse::ReuseParams;
use light_tiles::LightTiles;
use visibility::{CachePolicy, VisibilityCache};

pub use settings::{BsdfStrategy, RestirDiError, RestirDiSettings, UnknownBsdfStrategy};
pub use shift::{DiReservoir, DiSample};
pub use stats::{RestirDiPassSeconds, RestirDiStats};

/// Random-stream tags of the stages (keys beside the pixel, or tile, and iteration).
const STAGE_CANDIDATES: u64 = 1;
const STAGE_TEMPORAL: u64 = 2;
const STAGE_SPATIAL: u64 = 3;
const STAGE_TILES: u64 = 4;
const STAGE_SHADING: u64 = 5;

/// ReSTIR DI over one [`World`]: its settings and the per-pixel state it keeps across
/// iterations (the surfaces it shades are the driver's).
pub struct RestirDi<'w> {
    world: &'w World,
    settings: RestirDiSettings,
    reuse: ReuseParams,
    sampler: Box<dyn LightSampler>,
    reservoirs: Reservoirs<DiSample>,
    cache: VisibilityCache,
    tiles: LightTiles,
    stats: RestirDiStats,
    /// The scale of the BSDF samples' MIS weights at shading (tests' negative control only).
    #[cfg(test)]
    bsdf_fault: f32,
}

impl<'w> RestirDi<'w> {
    /// Checks the settings ([`RestirDiSettings::validate`]) and prepares the light sampler;
    /// per-pixel buffers are sized on the first iteration.
    pub fn new(world: &'w World, settings: RestirDiSettings) -> Result<Self, RestirDiError> {
        settings.validate()?;
        let sampler = settings.light_sampler.build(&world.scene, &world.lights);
        Ok(RestirDi {
            world,
            reuse: settings.reuse_params(),
            settings,
            sampler,
            reservoirs: Reservoirs::default(),
            cache: VisibilityCache::default(),
            tiles: LightTiles::default(),
            stats: RestirDiStats::default(),
            #[cfg(test)]
            bsdf_fault: 1.0,
        })
    }

    /// The settings in use.
    pub fn settings(&self) -> &RestirDiSettings {
        &self.settings
    }

    /// Counters since creation, with the time per pass (divide by the iterations rendered for
    /// the time per pass and iteration).
    pub fn stats(&self) -> RestirDiStats {
        self.stats
    }

    /// Counters the driver keeps for DI (the G-buffer's rays and time, shading's time).
    pub(crate) fn stats_mut(&mut self) -> &mut RestirDiStats {
        &mut self.stats
    }

    /// The final reservoirs of the last iteration, row-major.
    pub fn final_reservoirs(&self) -> &[DiReservoir] {
        self.reservoirs.last()
    }

    /// This iteration's reservoirs (after [`Self::resample`], the ones shading uses).
    pub(crate) fn current_reservoirs(&self) -> &[DiReservoir] {
        &self.reservoirs.current
    }

    /// Corrupts the MIS weights of reuse (the unbiasedness tests' negative control).
    #[cfg(test)]
    pub(crate) fn set_fault(&mut self, fault: super::reuse::mis::MisFault) {
        self.reuse.fault = fault;
    }

    /// Scales the MIS weights of the BSDF samples at shading (a negative control).
    #[cfg(test)]
    pub(crate) fn set_bsdf_fault(&mut self, scale: f32) {
        self.bsdf_fault = scale;
    }

    fn cache_policy(&self, iteration: u32) -> CachePolicy {
        CachePolicy {
            iteration,
            max_age: self.settings.visibility_cache_max_age,
            max_offset: self.settings.visibility_cache_max_offset,
        }
    }

    /// Stages 2–5 of one iteration on the driver's `surfaces` (stage 1 done). Returns the rays
    /// traced.
    pub(crate) fn resample(
        &mut self,
        surfaces: &Surfaces<Domain>,
        view: &View<'_>,
        iteration: u32,
    ) -> u64 {
        let pixels = view.pixels();
        if self
            .reservoirs
            .reset_without_history(surfaces, pixels, self.settings.temporal)
        {
            self.cache.reset(pixels, self.settings.visibility_cache);
        }
        let rays_before = self.stats.rays();
        let (world, settings, reuse) = (self.world, &self.settings, &self.reuse);
        let technique = shift::DiShift {
            world,
            filtered_at: [settings.filtered_at(false), settings.filtered_at(true)],
        };
        let policy = self.cache_policy(iteration);
        let (stats, reservoirs) = (&mut self.stats, &mut self.reservoirs);
        let seconds = &mut stats.pass_seconds;
        let current = &surfaces.current;
        let mut clock = PassClock::start();

        // 2. Initial candidates (RIS).
        stats.bsdf_candidate_rays += candidates::pass(
            world,
            &*self.sampler,
            settings,
            &mut self.tiles,
            &current.domains,
            view,
            iteration,
            &mut reservoirs.current,
        );
        clock.lap(&mut seconds.initial_candidates);

        // 3. Visibility reuse, at the domains whose targets include visibility.
        if settings.any_filtered() {
            let vis = visibility::pass(
                world,
                view.width,
                &current.gbuffer,
                &current.domains,
                &mut reservoirs.current,
                &mut self.cache,
                &policy,
                |glossy| settings.filtered_at(glossy),
            );
            stats.visibility_rays += vis.rays;
            stats.cache_saved_rays += vis.saved;
        }
        clock.lap(&mut seconds.visibility);

        // 4–5. Temporal and spatial reuse.
        stats.mis_shadow_rays += reservoirs.reuse(
            surfaces,
            &technique,
            reuse,
            view,
            iteration,
            &mut clock,
            (&mut seconds.temporal, &mut seconds.spatial),
        );
        stats.rays() - rays_before
    }

    /// Stage 6: every pixel's direct light, emission seen by the camera included, into
    /// `direct` (row-major). Returns the rays traced.
    pub(crate) fn shade(
        &mut self,
        surfaces: &Surfaces<Domain>,
        view: &View<'_>,
        iteration: u32,
        direct: &mut [Vec3],
    ) -> u64 {
        let policy = self.cache_policy(iteration);
        let current = &surfaces.current;
        let settings = &self.settings;
        let bsdf = settings.bsdf_at_shading().then_some(shade::BsdfAtShading {
            sampler: &*self.sampler,
            settings,
            view,
            iteration,
            #[cfg(test)]
            fault: self.bsdf_fault,
        });
        let vis = shade::pass(
            self.world,
            surfaces.width(),
            &current.gbuffer,
            &current.domains,
            &self.reservoirs.current,
            self.reservoirs.shading_picks(),
            &mut self.cache,
            &policy,
            bsdf,
            direct,
        );
        self.stats.shading_rays += vis.rays;
        self.stats.cache_saved_rays += vis.saved;
        vis.rays
    }

    /// Ends an iteration: its final reservoirs become the history.
    pub(crate) fn advance(&mut self) {
        self.reservoirs.advance();
    }
}
