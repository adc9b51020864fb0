//! What every integrator shares, below the render loop: the [`Iterate`] trait (one iteration
//! over the whole film), the [`View`] it renders, camera rays and per-pixel random streams.
//!
//! Determinism: every pixel's random numbers come from a sampler keyed by the seed, the pixel,
//! the purpose and the iteration ([`SamplerKind::sampler`]), so an image depends on the seed and
//! the number of iterations, never on the thread count or the order in which pixels are visited.

use glam::Vec2;

use crate::embree::Ray;
use crate::film::Film;
use crate::sampling::sampler::{PixelSampler, Sampler, SamplerKind};
use crate::scene::Camera;

/// What one iteration renders: the image size, the seed of its random numbers and the camera.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Seed of every random number of the render.
    pub seed: u64,
    /// The camera.
    pub camera: &'a Camera,
    /// Where the pixels' uniform numbers come from.
    pub sampler: SamplerKind,
}

/// The dimension of the camera ray's jitter, the first of a pixel's sample.
pub(crate) const CAMERA_DIMENSION: u32 = 0;

impl View<'_> {
    /// Number of pixels.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The sampler of pixel (x, y)'s camera path in `iteration` (the camera ray's jitter comes
    /// first, so the path tracer and ReSTIR see the same primary hits).
    pub fn pixel_sampler(&self, x: u32, y: u32, iteration: u32) -> PixelSampler {
        let pixel = y as u64 * self.width as u64 + x as u64;
        self.sampler.sampler(self.seed, pixel, None, iteration)
    }

    /// The sampler of stage `stage` at pixel index `pixel` in `iteration`.
    pub fn stage_sampler(&self, pixel: usize, stage: u64, iteration: u32) -> PixelSampler {
        self.sampler
            .sampler(self.seed, pixel as u64, Some(stage), iteration)
    }

    /// The camera ray through a jittered position in pixel (x, y), the jitter drawn from
    /// `sampler` (in [`CAMERA_DIMENSION`]).
    pub fn camera_ray(&self, x: u32, y: u32, sampler: &mut impl Sampler) -> Ray {
        sampler.start_dimension(CAMERA_DIMENSION);
        let film = Vec2::new(x as f32, y as f32) + sampler.next_vec2();
        let (origin, dir) = self.camera.generate_ray(film, self.width, self.height);
        Ray::new(origin, dir, f32::INFINITY)
    }
}

/// One iteration ("frame") of an integrator over the whole film. Integrators with state across
/// iterations (ReSTIR's temporal reservoirs) keep it in `self`.
pub trait Iterate {
    /// Renders iteration `iteration` (0, 1, 2, ...) of `view` into `film`, on the current rayon
    /// pool; returns the rays it traced.
    fn iterate(&mut self, view: &View<'_>, iteration: u32, film: &mut Film) -> u64;
}

/// Times consecutive passes of one iteration (one `Instant` pair per pass, never per pixel).
pub(crate) struct PassClock(std::time::Instant);

impl PassClock {
    /// Starts timing the first pass.
    pub fn start() -> Self {
        PassClock(std::time::Instant::now())
    }

    /// Adds the time since the previous lap to `seconds` and starts the next pass.
    pub fn lap(&mut self, seconds: &mut f64) {
        let now = std::time::Instant::now();
        *seconds += (now - self.0).as_secs_f64();
        self.0 = now;
    }
}
