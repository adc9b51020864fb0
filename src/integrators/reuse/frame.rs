//! The per-pixel state of the ReSTIR integrators across iterations, as two ping-pong pairs
//! swapped in one place each:
//! - [`Surfaces`]: the current and previous iteration's G-buffer and shading domains, shared by
//!   every ReSTIR variant that renders the frame (DI and GI see the same primary hits);
//! - [`Reservoirs`]: one variant's current and previous reservoirs and the scratch buffer its
//!   reuse passes write into.
//!
//! [`ReuseFrame`] is the view of them that temporal and spatial reuse read.

use rayon::prelude::*;

use crate::integrators::gbuffer::{GBufferTexel, SimilarityKey};
use crate::integrators::iteration::{PassClock, View};
use crate::sampling::Rng;
use crate::scene::Camera;

use super::mis::{self, ReuseInput};
use super::spatial::FixedNeighbours;
use super::{temporal, PixelReservoir, Resampling, ReuseParams, ShadingPicks};

/// The side in pixels of the tiles in which the reuse passes visit the image
/// ([`ReuseFrame::map_pixels`]): with the disk of neighbours around it, a tile's window of the
/// per-pixel buffers fits a core's L2 cache. On the default scene at 640x360 it took 18% off
/// `restir`'s GI spatial pass (medians of 3 runs interleaved with row order; images identical).
const REUSE_TILE: usize = 16;

/// One iteration's primary hits and shading domains, row-major.
pub struct SurfaceBuffers<D> {
    /// Primary hits.
    pub gbuffer: Vec<GBufferTexel>,
    /// The primary hits' similarity keys ([`Self::derive_keys`]).
    pub keys: Vec<SimilarityKey>,
    /// Shading domains (`None` where the camera ray escaped).
    pub domains: Vec<Option<D>>,
}

impl<D: Clone> SurfaceBuffers<D> {
    fn new(pixels: usize) -> Self {
        SurfaceBuffers {
            gbuffer: vec![GBufferTexel::default(); pixels],
            keys: vec![SimilarityKey::default(); pixels],
            domains: vec![None; pixels],
        }
    }
}

impl<D> SurfaceBuffers<D> {
    /// Derives the similarity keys from the G-buffer, once it is filled.
    pub fn derive_keys(&mut self) {
        self.keys
            .par_iter_mut()
            .zip(&self.gbuffer)
            .for_each(|(key, texel)| *key = texel.similarity_key());
    }
}

/// The current and previous iteration's surfaces, and the camera that saw the previous one.
pub struct Surfaces<D> {
    width: u32,
    height: u32,
    /// Whether `previous` is kept (sized and filled by [`Self::advance`]).
    keep_history: bool,
    /// This iteration's primary hits and domains.
    pub current: SurfaceBuffers<D>,
    /// The previous iteration's (the domains of the temporal history).
    pub previous: SurfaceBuffers<D>,
    /// The previous iteration's camera; `None` before the first iteration and after a resize.
    previous_camera: Option<Camera>,
}

impl<D: Clone + Send + Sync> Default for Surfaces<D> {
    fn default() -> Self {
        Surfaces {
            width: 0,
            height: 0,
            keep_history: false,
            current: SurfaceBuffers::new(0),
            previous: SurfaceBuffers::new(0),
            previous_camera: None,
        }
    }
}

impl<D: Clone + Send + Sync> Surfaces<D> {
    /// Sizes the buffers for `width × height`, with the previous iteration's buffers only when
    /// `keep_history` (some variant reuses temporally; stills without temporal reuse need half
    /// the memory); a new size or a change of `keep_history` drops all history. Returns whether
    /// the buffers were reallocated (the variants' [`Reservoirs`] must then be resized too).
    pub fn resize(&mut self, width: u32, height: u32, keep_history: bool) -> bool {
        if self.width == width && self.height == height && self.keep_history == keep_history {
            return false;
        }
        let n = width as usize * height as usize;
        *self = Surfaces {
            width,
            height,
            keep_history,
            current: SurfaceBuffers::new(n),
            previous: SurfaceBuffers::new(if keep_history { n } else { 0 }),
            previous_camera: None,
        };
        true
    }

    /// Image width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Whether a previous iteration exists to reuse from.
    pub fn has_history(&self) -> bool {
        self.previous_camera.is_some()
    }

    /// Ends an iteration seen by `camera`: its buffers become the previous ones (when history
    /// is kept).
    pub fn advance(&mut self, camera: &Camera) {
        if self.keep_history {
            std::mem::swap(&mut self.current, &mut self.previous);
            self.previous_camera = Some(camera.clone());
        }
    }

    /// What the reuse passes of this iteration read.
    pub fn reuse_frame<'a, R: Resampling<Domain = D>>(
        &'a self,
        technique: &'a R,
        params: &'a ReuseParams,
        seed: u64,
        iteration: u32,
    ) -> ReuseFrame<'a, R> {
        ReuseFrame {
            technique,
            params,
            width: self.width,
            gbuffer: &self.current.gbuffer,
            keys: &self.current.keys,
            domains: &self.current.domains,
            seed,
            iteration,
        }
    }
}

/// One ReSTIR variant's reservoirs: this iteration's, the previous iteration's final ones (the
/// temporal history) and the scratch buffer a reuse pass writes before it becomes `current`.
pub struct Reservoirs<S> {
    /// This iteration's reservoirs: after an iteration, its final ones.
    pub current: Vec<PixelReservoir<S>>,
    /// The previous iteration's final reservoirs.
    pub previous: Vec<PixelReservoir<S>>,
    scratch: Vec<PixelReservoir<S>>,
    /// The spatial neighbours of every pixel without temporal reuse, drawn once per render.
    fixed_neighbours: FixedNeighbours,
    /// The last spatial pass's picks for shading, one per pixel (empty when it makes none).
    picks: Vec<ShadingPicks>,
}

impl<S: Copy + Send + Sync> Default for Reservoirs<S> {
    fn default() -> Self {
        Reservoirs {
            current: Vec::new(),
            previous: Vec::new(),
            scratch: Vec::new(),
            fixed_neighbours: FixedNeighbours::default(),
            picks: Vec::new(),
        }
    }
}

impl<S: Copy + Send + Sync> Reservoirs<S> {
    /// Empty reservoirs for `pixels` pixels (no history), with room for the previous
    /// iteration's only when `temporal`.
    pub fn resize(&mut self, pixels: usize, temporal: bool) {
        *self = Reservoirs {
            current: vec![PixelReservoir::default(); pixels],
            previous: vec![PixelReservoir::default(); if temporal { pixels } else { 0 }],
            scratch: vec![PixelReservoir::default(); pixels],
            fixed_neighbours: std::mem::take(&mut self.fixed_neighbours),
            picks: Vec::new(),
        };
    }

    /// Empties the reservoirs when the image size changed, or when a variant that reuses
    /// temporally (`temporal`) finds no history in `surfaces` (its first iteration); returns
    /// whether it did.
    pub fn reset_without_history<D: Clone + Send + Sync>(
        &mut self,
        surfaces: &Surfaces<D>,
        pixels: usize,
        temporal: bool,
    ) -> bool {
        let kept = !self.previous.is_empty();
        let stale = self.current.len() != pixels
            || kept != temporal
            || (temporal && !surfaces.has_history());
        if stale {
            self.resize(pixels, temporal);
        }
        stale
    }

    /// The final reservoirs of the last iteration ended by [`Self::advance`].
    pub fn last(&self) -> &[PixelReservoir<S>] {
        if self.previous.is_empty() {
            &self.current
        } else {
            &self.previous
        }
    }

    /// Stages 4 and 5: temporal reuse when `params.temporal`, then `params.spatial_passes`
    /// spatial passes when there are spatial samples, each pass's time lapped on `clock` into
    /// `seconds` (temporal, spatial). Returns the MIS shadow rays traced.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn reuse<R: Resampling<Sample = S>>(
        &mut self,
        surfaces: &Surfaces<R::Domain>,
        technique: &R,
        params: &ReuseParams,
        view: &View<'_>,
        iteration: u32,
        clock: &mut PassClock,
        seconds: (&mut f64, &mut f64),
    ) -> u64
    where
        R::Domain: Clone,
    {
        let mut rays = 0;
        if params.temporal {
            rays += self.temporal_pass(surfaces, technique, params, view, iteration);
        }
        clock.lap(seconds.0);
        let pixels = self.current.len();
        if params.picks_for_shading() {
            self.picks.resize(pixels, ShadingPicks::default());
        } else {
            self.picks = Vec::new();
        }
        if params.spatial_samples > 0 {
            for pass in 0..params.spatial_passes {
                rays += self.spatial_pass(surfaces, technique, params, view.seed, iteration, pass);
            }
        }
        clock.lap(seconds.1);
        rays
    }

    /// The last spatial pass's picks for shading and the reservoirs their `source` indexes
    /// (that pass's input), or `None` when it made none (shade [`Self::current`]).
    pub fn shading_picks(&self) -> Option<(&[ShadingPicks], &[PixelReservoir<S>])> {
        (!self.picks.is_empty()).then_some((&self.picks[..], &self.scratch[..]))
    }

    /// Ends an iteration: its final reservoirs become the history (when it is kept; otherwise
    /// they stay where [`Self::last`] finds them until the next iteration).
    pub fn advance(&mut self) {
        if !self.previous.is_empty() {
            std::mem::swap(&mut self.current, &mut self.previous);
        }
    }

    /// Stage 4: temporal reuse of the previous iteration's final reservoirs into the current
    /// ones (nothing before the first iteration). Returns the MIS shadow rays traced.
    fn temporal_pass<R: Resampling<Sample = S>>(
        &mut self,
        surfaces: &Surfaces<R::Domain>,
        technique: &R,
        params: &ReuseParams,
        view: &View<'_>,
        iteration: u32,
    ) -> u64
    where
        R::Domain: Clone,
    {
        let Some(previous_camera) = surfaces.previous_camera.as_ref() else {
            return 0;
        };
        let mut out = std::mem::take(&mut self.scratch);
        let history = temporal::History {
            camera: previous_camera,
            keys: &surfaces.previous.keys,
            domains: &surfaces.previous.domains,
            reservoirs: &self.previous,
        };
        let frame = surfaces.reuse_frame(technique, params, view.seed, iteration);
        let rays = temporal::pass(&frame, view.camera, &history, &self.current, &mut out);
        self.scratch = std::mem::replace(&mut self.current, out);
        rays
    }

    /// Stage 5: spatial pass `pass` from the current reservoirs into new ones (ping-pong).
    /// Returns the MIS shadow rays traced.
    fn spatial_pass<R: Resampling<Sample = S>>(
        &mut self,
        surfaces: &Surfaces<R::Domain>,
        technique: &R,
        params: &ReuseParams,
        seed: u64,
        iteration: u32,
        pass: u32,
    ) -> u64
    where
        R::Domain: Clone,
    {
        let mut out = std::mem::take(&mut self.scratch);
        let frame = surfaces.reuse_frame(technique, params, seed, iteration);
        let fixed = if params.temporal {
            None
        } else {
            let (w, h) = (frame.width, frame.height());
            self.fixed_neighbours
                .prepare(w, h, seed, R::SPATIAL_STREAM, params);
            Some(&self.fixed_neighbours)
        };
        // Only the last pass hands samples to shading.
        let last = pass + 1 == params.spatial_passes;
        let picks: &mut [ShadingPicks] = if last { &mut self.picks } else { &mut [] };
        let rays = super::spatial::pass(&frame, pass, fixed, &self.current, &mut out, picks);
        self.scratch = std::mem::replace(&mut self.current, out);
        rays
    }
}

/// This iteration's state that the reuse passes (temporal and spatial) read.
pub struct ReuseFrame<'a, R: Resampling> {
    /// The variant's shift and target.
    pub technique: &'a R,
    /// The reuse settings.
    pub params: &'a ReuseParams,
    /// Image width in pixels.
    pub width: u32,
    /// This iteration's G-buffer.
    pub gbuffer: &'a [GBufferTexel],
    /// Its similarity keys.
    pub keys: &'a [SimilarityKey],
    /// This iteration's domains.
    pub domains: &'a [Option<R::Domain>],
    /// The render's seed.
    pub seed: u64,
    /// The iteration.
    pub iteration: u32,
}
impl<R: Resampling> ReuseFrame<'_, R> {
    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        (self.gbuffer.len() / self.width.max(1) as usize) as u32
    }

    /// Fills `out` pixel by pixel: with `reuse(pixel, x, y, domain)` where the pixel has a
    /// domain and `reuse` combines something (it returns the reservoir, the MIS shadow rays
    /// traced and what `extra` keeps for the pixel), with the pixel's `canonical` reservoir (and
    /// `X::default()`) otherwise. `extra` is empty or one entry per pixel. Returns the rays,
    /// summed.
    ///
    /// Pixels are visited in tiles of [`REUSE_TILE`]² (bands of that many rows in parallel,
    /// the tiles of a band in turn), so that the neighbours a pixel reads lie in a small window
    /// of the buffers that stays in the cache; every pixel's result depends on its own random
    /// numbers only, so the order changes nothing else.
    pub fn map_pixels<X, F>(
        &self,
        canonical: &[PixelReservoir<R::Sample>],
        out: &mut [PixelReservoir<R::Sample>],
        extra: &mut [X],
        reuse: F,
    ) -> u64
    where
        X: Copy + Default + Send,
        F: Fn(usize, u32, u32, &R::Domain) -> Option<(PixelReservoir<R::Sample>, u64, X)> + Sync,
    {
        let width = self.width as usize;
        let band = width * REUSE_TILE;
        assert!(
            extra.is_empty() || extra.len() == out.len(),
            "one extra entry per pixel or none"
        );
        // One chunk of `extra` per band, empty ones when it is not kept.
        let extras: Vec<&mut [X]> = if extra.is_empty() {
            out.chunks(band).map(|_| <&mut [X]>::default()).collect()
        } else {
            extra.chunks_mut(band).collect()
        };
        out.par_chunks_mut(band)
            .zip(extras)
            .enumerate()
            .map(|(band, (rows, extra))| {
                let mut rays = 0u64;
                for x0 in (0..width).step_by(REUSE_TILE) {
                    for (dy, row) in rows.chunks_mut(width).enumerate() {
                        let y = band * REUSE_TILE + dy;
                        for (x, out) in row.iter_mut().enumerate().skip(x0).take(REUSE_TILE) {
                            let pixel = y * width + x;
                            let mut kept = X::default();
                            let reused = self.domains[pixel]
                                .as_ref()
                                .and_then(|domain| reuse(pixel, x as u32, y as u32, domain));
                            if let Some((r, n, e)) = reused {
                                *out = r;
                                rays += n;
                                kept = e;
                            } else {
                                *out = canonical[pixel];
                            }
                            if let Some(slot) = extra.get_mut(dy * width + x) {
                                *slot = kept;
                            }
                        }
                    }
                }
                rays
            })
            .sum()
    }

    /// Combines `inputs` (index 0 canonical) at the canonical domain ([`mis::combine`]);
    /// returns the reservoir and the MIS shadow rays traced.
    pub fn combine(
        &self,
        inputs: &[ReuseInput<'_, R>],
        shading_samples: u32,
        rng: &mut Rng,
    ) -> (PixelReservoir<R::Sample>, u64, ShadingPicks) {
        let (r, counters, picks) =
            mis::combine(self.technique, inputs, self.params, shading_samples, rng);
        (r, counters.shadow_rays, picks)
    }
}
