//! The ReSTIR driver: one iteration of ReSTIR DI alone (`--integrator restir-di`, direct light)
//! or of ReSTIR DI and ReSTIR GI together (`--integrator restir`, the complete image), on one
//! set of surfaces.
//!
//! Per iteration: stage 1 ([`gbuffer`](super::gbuffer) and [`domain`](super::domain)) once
//! for both variants; DI's resampling ([`RestirDi::resample`]); GI's
//! ([`RestirGi::resample`]); shading, DI's direct light (with the emission the camera sees) and
//! GI's indirect light, into the film; then every buffer becomes the next iteration's history.

use glam::Vec3;
use rayon::prelude::*;

use super::domain::{self, Domain};
use super::gbuffer;
use super::iteration::{Iterate, PassClock, View};
use super::restir_di::{RestirDi, RestirDiError, RestirDiSettings};
use super::restir_gi::{RestirGi, RestirGiError, RestirGiSettings};
use super::reuse::frame::Surfaces;
use crate::film::{Film, FilmSample, ReservoirAovs};
use crate::world::World;

/// Errors of the ReSTIR settings.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum RestirError {
    /// A DI setting out of range.
    #[error(transparent)]
    Di(#[from] RestirDiError),
    /// A GI setting out of range.
    #[error(transparent)]
    Gi(#[from] RestirGiError),
}

/// The ReSTIR integrator: DI, and GI when enabled, over one [`World`].
pub struct Restir<'w> {
    world: &'w World,
    surfaces: Surfaces<Domain>,
    di: RestirDi<'w>,
    gi: Option<RestirGi<'w>>,
    /// This iteration's direct light (with the emission seen by the camera), row-major.
    direct: Vec<Vec3>,
    /// This iteration's indirect light, row-major (zero without GI).
    indirect: Vec<Vec3>,
}

impl<'w> Restir<'w> {
    /// ReSTIR DI with `di`, and ReSTIR GI with `gi` when given; both settings are checked.
    pub fn new(
        world: &'w World,
        di: RestirDiSettings,
        gi: Option<RestirGiSettings>,
    ) -> Result<Self, RestirError> {
        Ok(Restir {
            world,
            surfaces: Surfaces::default(),
            di: RestirDi::new(world, di)?,
            gi: gi.map(|s| RestirGi::new(world, s)).transpose()?,
            direct: Vec::new(),
            indirect: Vec::new(),
        })
    }

    /// ReSTIR DI's state and counters.
    pub fn di(&self) -> &RestirDi<'w> {
        &self.di
    }

    /// ReSTIR GI's state and counters, when it runs.
    pub fn gi(&self) -> Option<&RestirGi<'w>> {
        self.gi.as_ref()
    }

    /// ReSTIR DI, to corrupt it in tests.
    #[cfg(test)]
    pub(crate) fn di_mut(&mut self) -> &mut RestirDi<'w> {
        &mut self.di
    }

    /// ReSTIR GI, to corrupt it in tests.
    #[cfg(test)]
    pub(crate) fn gi_mut(&mut self) -> Option<&mut RestirGi<'w>> {
        self.gi.as_mut()
    }

    /// Writes this iteration's light and the first-hit and reservoir AOVs into `film`.
    fn write_film(&self, film: &mut Film) {
        let width = film.width() as usize;
        let current = &self.surfaces.current;
        let di = self.di.current_reservoirs();
        let gi = self.gi.as_ref().map(|g| g.current_reservoirs());
        film.rows_mut().for_each(|mut row| {
            let y = row.y() as usize;
            for x in 0..width {
                let pixel = y * width + x;
                let texel = &current.gbuffer[pixel];
                let (direct, indirect) = (self.direct[pixel], self.indirect[pixel]);
                let sample = FilmSample {
                    radiance: direct + indirect,
                    direct,
                    indirect,
                    albedo: texel.albedo,
                    normal: texel.normal,
                    depth: texel.hit.then_some(texel.depth),
                };
                let r = &di[pixel];
                // The light AOV only for a usable sample.
                let light = r
                    .light_point()
                    .filter(|_| r.reservoir.big_w > 0.0)
                    .map(|y| y.light);
                let (gi_m, gi_w) = gi.map_or((0.0, 0.0), |g| {
                    let r = &g[pixel].reservoir;
                    (r.m, r.big_w)
                });
                let aovs = ReservoirAovs {
                    m: r.reservoir.m,
                    w: r.reservoir.big_w,
                    light,
                    gi_m,
                    gi_w,
                };
                row.add_reservoir_sample(x as u32, &sample, &aovs);
            }
        });
    }
}

impl Iterate for Restir<'_> {
    fn iterate(&mut self, view: &View<'_>, iteration: u32, film: &mut Film) -> u64 {
        let world = self.world;
        let temporal =
            self.di.settings().temporal || self.gi.as_ref().is_some_and(|g| g.settings().temporal);
        if self.surfaces.resize(view.width, view.height, temporal) {
            self.direct = vec![Vec3::ZERO; view.pixels()];
            self.indirect = vec![Vec3::ZERO; view.pixels()];
        }
        let mut clock = PassClock::start();

        // 1. Primary hits and their shading domains.
        let current = &mut self.surfaces.current;
        let primary = gbuffer::build(world, view, iteration, &mut current.gbuffer);
        domain::build(world, &current.gbuffer, &mut current.domains);
        current.derive_keys();
        let di_stats = self.di.stats_mut();
        di_stats.primary_rays += primary;
        clock.lap(&mut di_stats.pass_seconds.gbuffer);
        let mut rays = primary;

        // 2. Resampling: DI's stages, then GI's.
        rays += self.di.resample(&self.surfaces, view, iteration);
        if let Some(gi) = &mut self.gi {
            rays += gi.resample(&self.surfaces, view, iteration);
        }

        // 3. Shading.
        let mut clock = PassClock::start();
        rays += self
            .di
            .shade(&self.surfaces, view, iteration, &mut self.direct);
        clock.lap(&mut self.di.stats_mut().pass_seconds.shading);
        if let Some(gi) = &mut self.gi {
            rays += gi.shade(&self.surfaces, &mut self.indirect);
        }
        self.write_film(film);

        // This iteration's buffers become the next one's history.
        self.di.advance();
        if let Some(gi) = &mut self.gi {
            gi.advance();
        }
        self.surfaces.advance(view.camera);
        rays
    }
}
