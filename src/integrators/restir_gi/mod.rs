//! ReSTIR GI (Ouyang et al. 2021): indirect light by spatiotemporal reservoir resampling of
//! sample points, in the GRIS formulation (Lin et al. 2022) that docs/restir.md §11 sets out.
//!
//! The ReSTIR driver ([`crate::integrators::restir`]) builds the surfaces (stage 1) and runs
//! ReSTIR DI for the direct light at the primary hits; GI adds, per iteration,
//! [`RestirGi::resample`]:
//! 2. `initial`: one BSDF-sampled direction per pixel traced to its sample point x_s, the light
//!    leaving x_s estimated by next-event estimation there and a path continued to the maximum
//!    depth from a BSDF sample at x_s, kept so that every domain can weigh them for its own
//!    direction ([`GiSample`]); a sharply glossy x_s is path-traced instead, `glossy_paths`
//!    times, and never shifted ([`Outgoing::Fixed`]);
//! 3. [`temporal`](crate::integrators::reuse::temporal) and
//! 4. [`spatial`](crate::integrators::reuse::spatial) reuse: the generic passes with the
//!    reconnection shift of `shift` (its Jacobian, its reconnection shadow rays);
//!
//! and [`RestirGi::shade`]: `f_q(y) · W`, the pixel's indirect light. The film adds it to the
//! direct light; in the unbiased modes the mean converges to the path tracer's image at the same
//! maximum depth.
//!
//! # Measured
//! - The unbiased modes match the path tracer's indirect light (`tests.rs`, z-tests at a 0.22%
//!   relative standard error) on the Cornell box with temporal and spatial reuse, either alone,
//!   Talbot and pairwise; on the glossy scene (its floor reconnected), on that scene with its
//!   floor polished (fixed sample points) and on the punctual-light scene; and the whole image
//!   of the textured emitter. Swapping the squared distances in the Jacobian moves the Cornell box's
//!   indirect light by −3.6% and +5.1% (Talbot, pairwise): caught.
//! - `none` (1/M) was biased low by 4.9% on the Cornell box's indirect light.
//!
//! # Bias correction and visibility
//! A sample point is the first hit of its pixel's ray, so GI's domains are visibility-filtered
//! and the unbiased modes (`talbot`, `pairwise`) trace the reconnection of every sample to every
//! domain their weights evaluate it at; the output's visibility is then known. The 1/M mode
//! (`none`) traces none inside its weights and tests the final reconnection at shading; it is
//! biased wherever domains differ.

mod initial;
mod sample;
mod settings;
mod shade;
mod shift;
mod stats;

#[cfg(test)]
mod tests;

use glam::Vec3;

use crate::world::World;

use super::domain::Domain;
use super::iteration::{PassClock, View};
use super::path::PathTracer;
use super::reuse::frame::{Reservoirs, Surfaces};
use super::reuse::ReuseParams;

pub use sample::{BsdfPath, GiSample, LightSample, Outgoing, FIXED_MAX_ALPHA};
pub use settings::{RestirGiError, RestirGiSettings, MAX_GLOSSY_PATHS};
pub use shift::GiReservoir;
pub use stats::{RestirGiPassSeconds, RestirGiStats};

/// Random-stream tags of the stages (keys beside the pixel and iteration), distinct from
/// ReSTIR DI's.
const STAGE_INITIAL: u64 = 11;
const STAGE_TEMPORAL: u64 = 12;
const STAGE_SPATIAL: u64 = 13;
/// The stream of the paths continued from glossy sample points (a purpose of its own, indexed
/// by iteration and path: [`initial::GlossyPaths`]).
const STAGE_GLOSSY: u64 = 14;

/// ReSTIR GI over one [`World`]: its settings and the per-pixel state it keeps across
/// iterations (the surfaces it shades are the driver's).
pub struct RestirGi<'w> {
    world: &'w World,
    settings: RestirGiSettings,
    reuse: ReuseParams,
    /// Continues paths from sample points (its light sampler also serves their next-event
    /// estimation, so that both MIS weights there use one light density).
    tracer: PathTracer<'w>,
    shift: shift::GiShift<'w>,
    reservoirs: Reservoirs<GiSample>,
    stats: RestirGiStats,
}

impl<'w> RestirGi<'w> {
    /// Checks the settings ([`RestirGiSettings::validate`]) and prepares the light sampler;
    /// per-pixel buffers are sized on the first iteration.
    pub fn new(world: &'w World, settings: RestirGiSettings) -> Result<Self, RestirGiError> {
        settings.validate()?;
        Ok(RestirGi {
            world,
            reuse: settings.reuse_params(),
            tracer: PathTracer::new(world, settings.path_settings()),
            shift: shift::GiShift::new(world),
            settings,
            reservoirs: Reservoirs::default(),
            stats: RestirGiStats::default(),
        })
    }

    /// The settings in use.
    pub fn settings(&self) -> &RestirGiSettings {
        &self.settings
    }

    /// Counters since creation.
    pub fn stats(&self) -> RestirGiStats {
        self.stats
    }

    /// The final reservoirs of the last iteration, row-major.
    pub fn final_reservoirs(&self) -> &[GiReservoir] {
        self.reservoirs.last()
    }

    /// This iteration's reservoirs (after [`Self::resample`], the ones shading uses).
    pub(crate) fn current_reservoirs(&self) -> &[GiReservoir] {
        &self.reservoirs.current
    }

    /// Corrupts the MIS weights of reuse (the unbiasedness tests' negative control).
    #[cfg(test)]
    pub(crate) fn set_fault(&mut self, fault: super::reuse::mis::MisFault) {
        self.reuse.fault = fault;
    }

    /// Corrupts the reconnection Jacobian (the unbiasedness tests' negative control).
    #[cfg(test)]
    pub(crate) fn set_jacobian_fault(&mut self, fault: shift::JacobianFault) {
        self.shift.fault = fault;
    }

    /// The initial sample and reuse of one iteration on the driver's `surfaces` (stage 1
    /// done). Returns the rays traced.
    pub(crate) fn resample(
        &mut self,
        surfaces: &Surfaces<Domain>,
        view: &View<'_>,
        iteration: u32,
    ) -> u64 {
        self.reservoirs
            .reset_without_history(surfaces, view.pixels(), self.settings.temporal);
        if self.settings.max_depth < 2 {
            // No indirect light: the reservoirs stay empty.
            return 0;
        }
        let rays_before = self.stats.rays();
        let (reuse, technique) = (&self.reuse, &self.shift);
        let (stats, reservoirs) = (&mut self.stats, &mut self.reservoirs);
        let seconds = &mut stats.pass_seconds;
        let mut clock = PassClock::start();

        stats.sample_rays += initial::pass(
            self.world,
            &self.tracer,
            &surfaces.current.domains,
            view,
            iteration,
            self.settings.glossy_paths,
            &mut reservoirs.current,
        );
        clock.lap(&mut seconds.initial_sample);

        stats.mis_shadow_rays += reservoirs.reuse(
            surfaces,
            technique,
            reuse,
            view,
            iteration,
            &mut clock,
            (&mut seconds.temporal, &mut seconds.spatial),
        );
        stats.rays() - rays_before
    }

    /// Every pixel's indirect light into `indirect` (row-major). Returns the rays traced.
    pub(crate) fn shade(&mut self, surfaces: &Surfaces<Domain>, indirect: &mut [Vec3]) -> u64 {
        let mut clock = PassClock::start();
        let rays = shade::pass(
            self.world,
            surfaces.width(),
            &surfaces.current.domains,
            &self.reservoirs.current,
            self.reservoirs.shading_picks(),
            indirect,
        );
        self.stats.shading_rays += rays;
        clock.lap(&mut self.stats.pass_seconds.shading);
        rays
    }

    /// Ends an iteration: its final reservoirs become the history.
    pub(crate) fn advance(&mut self) {
        self.reservoirs.advance();
    }
}
