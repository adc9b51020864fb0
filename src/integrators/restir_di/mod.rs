//! ReSTIR DI (Bitterli et al. 2020): direct lighting by spatiotemporal reservoir resampling, in
//! the GRIS formulation of RESTIR.md (Lin et al. 2022; the 2023 course notes).
//!
//! One iteration ("frame") at a fixed or moving camera runs, each stage in its own file:
//! 1. [`gbuffer`]: one jittered primary hit per pixel; emission seen by the camera;
//! 2. `light_tiles` and `candidates`: `candidates` light samples (and optionally
//!    `bsdf_candidates`) per pixel, RIS with the unshadowed target p̂ = luminance(f_s · L_e · G);
//!    light candidates come from presampled tiles of light points (`light_tiles`) unless
//!    `light_tiles` is off;
//! 3. `visibility`: when enabled, `W = 0` for an occluded selected sample;
//! 4. [`temporal`]: the previous iteration's final reservoir at the reprojected pixel;
//! 5. `spatial`: `spatial_passes` ping-pong passes over `spatial_samples` neighbours;
//! 6. `shade`: `f_q(y) · W` with one shadow ray.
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
//! [`BiasCorrection::Pairwise`] (O(k)) are unbiased. When the domains' supports are filtered by
//! visibility (`visibility_reuse`, or BSDF candidates, which are visible by construction), the
//! target of each domain becomes `p̂ · V` and the unbiased modes trace the shadow rays those
//! weights need ("ray-traced" bias correction): for pairwise two per neighbour, for Talbot one
//! per (input, other domain) pair, none for a sample at its own domain whose visibility is known.
//! They are counted in the render's ray counter and in [`RestirDiStats::mis_shadow_rays`]. The
//! output sample's visibility from its pixel is then known, so shading needs no further ray.
//!
//! # Confidence
//! Confidences add on combination; temporal reuse caps the history's at `m_cap` × the current
//! reservoir's (which keeps correct MIS weights unbiased and bounds how long history dominates).
//!
//! # Measured (the tests in `tests.rs` print these; 128 runs of 16 × 16 pixels each)
//! - `talbot` and `pairwise` match the path tracer within the tests' tolerance on the Cornell
//!   box, a glossy scene and punctual lights (relative errors −0.30% to +0.04%, every |z| < 2.4),
//!   with and without visibility reuse, light tiles and temporal reuse.
//! - `none` at the defaults is biased low: −0.22% (Cornell box), −0.37% (glossy), −0.62%
//!   (punctual lights); with visibility reuse on it was −1.09%, −1.54% and −0.46%.
//! - The visibility cache (an approximation, off by default) changed the Cornell box's mean by
//!   −0.10%, below the tests' noise.
//!
//! # Stills
//! The defaults are the paper's real-time ones. For a still at a small resolution the spatial
//! radius matters most: in the many-light benchmark at 160 × 90 pixels a 3 px radius (the
//! paper's 30 px per 1920 px of width) has 3–4x lower error in the same time than the default
//! 30 px. At a fixed camera temporal reuse correlates the iterations the film averages: with the
//! default M cap of 20 it was about 1.2x worse than `--no-temporal`, with an M cap of 5 about
//! 1.15x better (32k lights, 3 seeds, 3 s each).

pub mod gbuffer;
pub mod temporal;

mod candidates;
mod domain;
mod light_tiles;
mod mis;
mod shade;
mod spatial;
mod visibility;

#[cfg(test)]
mod tests;

use std::fmt;
use std::str::FromStr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use crate::film::{Film, FilmSample};
use crate::lights::{LightPoint, LightSampler, LightSamplerKind, TriangleEmission};
use crate::sampling::reservoir::Reservoir;
use crate::sampling::Rng;
use crate::scene::Camera;
use crate::world::World;

use super::render::{Iterate, RenderSettings};
use domain::Domain;
use gbuffer::GBufferTexel;
use light_tiles::LightTiles;
use mis::ReuseInput;
use visibility::{CacheEntry, CachePolicy, VisibilityCounters};

/// Most spatial neighbours one pass may take (per-pixel state is on the stack).
pub const MAX_SPATIAL_SAMPLES: u32 = 16;

/// Errors of the ReSTIR DI settings.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum RestirDiError {
    /// A bias-correction name that is not `none`, `talbot` or `pairwise`.
    #[error("unknown bias correction '{0}' (expected 'none', 'talbot' or 'pairwise')")]
    UnknownBiasCorrection(String),
    /// A setting outside its range.
    #[error("invalid ReSTIR DI setting: {0}")]
    InvalidSetting(String),
}

/// How reservoirs from other domains are weighted (RESTIR.md, "Reuse").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum BiasCorrection {
    /// `m_i = c_i / Σ c_j` (the paper's 1/M): cheap, biased where domains differ.
    None,
    /// Generalised balance heuristic `m_i = c_i T_i / Σ_j c_j T_j`: unbiased, O(k²).
    Talbot,
    /// Pairwise MIS with the canonical sample (Bitterli 2022): unbiased, O(k). The default.
    #[default]
    Pairwise,
}

impl BiasCorrection {
    /// Every mode, in the order the CLI lists them.
    pub const ALL: [BiasCorrection; 3] = [
        BiasCorrection::None,
        BiasCorrection::Talbot,
        BiasCorrection::Pairwise,
    ];

    /// The name parsed by [`FromStr`].
    pub fn name(self) -> &'static str {
        match self {
            BiasCorrection::None => "none",
            BiasCorrection::Talbot => "talbot",
            BiasCorrection::Pairwise => "pairwise",
        }
    }
}

impl fmt::Display for BiasCorrection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for BiasCorrection {
    type Err = RestirDiError;

    /// Parses `none`, `talbot` or `pairwise` (case-insensitive, surrounding spaces ignored).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        BiasCorrection::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(t))
            .ok_or_else(|| RestirDiError::UnknownBiasCorrection(s.to_string()))
    }
}

/// Settings of ReSTIR DI, with the defaults of Bitterli et al. 2020 where they exist.
#[derive(Clone, Debug, PartialEq)]
pub struct RestirDiSettings {
    /// Initial light candidates per pixel (M). Default 32.
    pub candidates: u32,
    /// Initial BSDF candidates per pixel, MIS-combined with the light candidates (balance
    /// heuristic in area measure); implies the visibility test. Default 0.
    pub bsdf_candidates: u32,
    /// How light candidates choose a light. Default power-proportional.
    pub light_sampler: LightSamplerKind,
    /// Draw light candidates from tiles of light points presampled once per iteration
    /// (Wyman & Panteleev 2021), which makes the candidate pass's cost independent of the light
    /// count; otherwise each candidate is drawn from the whole light set. Both are unbiased.
    /// Default true.
    pub light_tiles: bool,
    /// Shadow-test each initial reservoir's sample and zero W when occluded (Bitterli 2020's
    /// visibility reuse). Default false: at a fixed camera it costs more shadow rays (one here
    /// and the ray-traced MIS weights it makes necessary) than it saves in variance, measured in
    /// the benchmark.
    pub visibility_reuse: bool,
    /// Reuse the previous iteration's reservoir. Default true.
    pub temporal: bool,
    /// Cap of the history's confidence, in multiples of the current one. Default 20.
    pub m_cap: f32,
    /// Spatial neighbours per pass (K, at most [`MAX_SPATIAL_SAMPLES`]). Default 5.
    pub spatial_samples: u32,
    /// Radius of the neighbour disk in pixels. Default 30.
    pub radius: f32,
    /// Spatial passes (ping-pong). Default 1.
    pub spatial_passes: u32,
    /// Smallest cosine between a neighbour's shading normal and this pixel's. Default 0.9.
    pub normal_threshold: f32,
    /// Largest relative depth difference of a neighbour. Default 0.1.
    pub depth_threshold: f32,
    /// MIS weights of reuse. Default pairwise.
    pub bias_correction: BiasCorrection,
    /// Reuse shadow-ray results for unchanged samples (an approximation, see the
    /// `visibility` stage). Default false.
    pub visibility_cache: bool,
    /// Oldest reusable visibility-cache entry, in iterations. Default 4.
    pub visibility_cache_max_age: u32,
    /// Largest shading-point jitter for a cache hit, relative to the camera distance.
    /// Default 0.01.
    pub visibility_cache_max_offset: f32,
}

impl Default for RestirDiSettings {
    fn default() -> Self {
        RestirDiSettings {
            candidates: 32,
            bsdf_candidates: 0,
            light_sampler: LightSamplerKind::Power,
            light_tiles: true,
            visibility_reuse: false,
            temporal: true,
            m_cap: 20.0,
            spatial_samples: 5,
            radius: 30.0,
            spatial_passes: 1,
            normal_threshold: 0.9,
            depth_threshold: 0.1,
            bias_correction: BiasCorrection::Pairwise,
            visibility_cache: false,
            visibility_cache_max_age: 4,
            visibility_cache_max_offset: 0.01,
        }
    }
}

impl RestirDiSettings {
    /// Checks every setting's range.
    pub fn validate(&self) -> Result<(), RestirDiError> {
        let bad = |m: String| Err(RestirDiError::InvalidSetting(m));
        if self.candidates == 0 && self.bsdf_candidates == 0 {
            return bad("at least one light or BSDF candidate is needed".into());
        }
        if self.spatial_samples > MAX_SPATIAL_SAMPLES {
            return bad(format!(
                "spatial samples {} exceed the maximum {MAX_SPATIAL_SAMPLES}",
                self.spatial_samples
            ));
        }
        if !(self.m_cap > 0.0 && self.m_cap.is_finite()) {
            return bad(format!("m_cap {} must be positive", self.m_cap));
        }
        if !(self.radius >= 0.0 && self.radius.is_finite()) {
            return bad(format!("radius {} must be non-negative", self.radius));
        }
        if !(-1.0..=1.0).contains(&self.normal_threshold) {
            return bad(format!(
                "normal threshold {} outside [-1, 1]",
                self.normal_threshold
            ));
        }
        if self.depth_threshold < 0.0 || self.depth_threshold.is_nan() {
            return bad(format!(
                "depth threshold {} is negative",
                self.depth_threshold
            ));
        }
        if self.visibility_cache_max_offset < 0.0 || self.visibility_cache_max_offset.is_nan() {
            return bad("visibility cache offset is negative".into());
        }
        Ok(())
    }

    /// Whether the domains' supports are visibility-filtered (see the module docs).
    fn filtered(&self) -> bool {
        self.visibility_reuse || self.bsdf_candidates > 0
    }
}

/// One pixel's reservoir and whether its sample is known to be visible from the pixel.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PixelReservoir {
    /// The reservoir over light points.
    pub reservoir: Reservoir<LightPoint>,
    /// True when the sample has been found unoccluded from this pixel's shading point.
    pub visible: bool,
    /// The sample's emission when it is a triangle light point (carried with the sample so
    /// that evaluating the target at any domain needs no look-up in the light set).
    pub emission: Option<TriangleEmission>,
}

impl PixelReservoir {
    /// The selected light point.
    pub fn sample(&self) -> Option<LightPoint> {
        self.reservoir.y
    }

    /// The unshadowed integrand of the sample at `domain` (`None` without a sample or where it
    /// is zero).
    pub(crate) fn contribution_at(
        &self,
        world: &World,
        domain: &Domain,
    ) -> Option<(LightPoint, domain::Contribution)> {
        let y = self.reservoir.y?;
        let c = domain.contribution_of(world, &y, self.emission.as_ref())?;
        Some((y, c))
    }
}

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
    /// Shadow rays of shading.
    pub shading_rays: u64,
    /// Shadow rays the visibility cache saved.
    pub cache_saved_rays: u64,
    /// Wall-clock seconds per pass.
    pub pass_seconds: RestirDiPassSeconds,
}

#[derive(Default)]
struct AtomicStats {
    primary_rays: AtomicU64,
    bsdf_candidate_rays: AtomicU64,
    visibility_rays: AtomicU64,
    mis_shadow_rays: AtomicU64,
    shading_rays: AtomicU64,
    cache_saved_rays: AtomicU64,
}

impl AtomicStats {
    fn add(c: &AtomicU64, v: u64) {
        if v > 0 {
            c.fetch_add(v, Ordering::Relaxed);
        }
    }

    fn snapshot(&self) -> RestirDiStats {
        let g = |c: &AtomicU64| c.load(Ordering::Relaxed);
        RestirDiStats {
            primary_rays: g(&self.primary_rays),
            bsdf_candidate_rays: g(&self.bsdf_candidate_rays),
            visibility_rays: g(&self.visibility_rays),
            mis_shadow_rays: g(&self.mis_shadow_rays),
            shading_rays: g(&self.shading_rays),
            cache_saved_rays: g(&self.cache_saved_rays),
            pass_seconds: RestirDiPassSeconds::default(),
        }
    }
}

/// Random-stream tags of the stages (keys beside the pixel, or tile, and iteration).
const STAGE_CANDIDATES: u64 = 1;
const STAGE_TEMPORAL: u64 = 2;
const STAGE_SPATIAL: u64 = 3;
const STAGE_TILES: u64 = 4;

/// This iteration's state that the reuse passes (temporal and spatial) read.
pub(crate) struct ReuseFrame<'a> {
    world: &'a World,
    settings: &'a RestirDiSettings,
    width: u32,
    gbuffer: &'a [GBufferTexel],
    domains: &'a [Option<Domain>],
    seed: u64,
    iteration: u32,
    #[cfg(test)]
    fault: mis::MisFault,
}

impl ReuseFrame<'_> {
    /// Image height in pixels.
    fn height(&self) -> u32 {
        (self.gbuffer.len() / self.width.max(1) as usize) as u32
    }

    /// Fills `out` pixel by pixel: with `reuse(pixel, x, y, domain)` where the pixel has a
    /// domain and `reuse` combines something (it returns the reservoir and the MIS shadow rays
    /// traced), with the pixel's `canonical` reservoir otherwise. Returns the rays, summed.
    fn map_pixels<F>(
        &self,
        canonical: &[PixelReservoir],
        out: &mut [PixelReservoir],
        reuse: F,
    ) -> u64
    where
        F: Fn(usize, u32, u32, &Domain) -> Option<(PixelReservoir, u64)> + Sync,
    {
        let width = self.width as usize;
        out.par_chunks_mut(width)
            .enumerate()
            .map(|(y, row)| {
                let mut rays = 0u64;
                for (x, out) in row.iter_mut().enumerate() {
                    let pixel = y * width + x;
                    *out = canonical[pixel];
                    let Some(domain) = &self.domains[pixel] else {
                        continue;
                    };
                    if let Some((r, n)) = reuse(pixel, x as u32, y as u32, domain) {
                        *out = r;
                        rays += n;
                    }
                }
                rays
            })
            .sum()
    }

    /// Combines `inputs` (index 0 canonical) at the canonical domain with the settings' bias
    /// correction ([`mis::combine`]); returns the reservoir and the MIS shadow rays traced.
    fn combine(&self, inputs: &[ReuseInput<'_>], rng: &mut Rng) -> (PixelReservoir, u64) {
        let (r, counters) = mis::combine(
            self.world,
            inputs,
            self.settings.bias_correction,
            self.settings.filtered(),
            rng,
            #[cfg(test)]
            self.fault,
        );
        (r, counters.shadow_rays)
    }
}

/// The ReSTIR DI integrator over one [`World`], holding the per-pixel state across iterations.
pub struct RestirDi<'w> {
    world: &'w World,
    settings: RestirDiSettings,
    sampler: Box<dyn LightSampler>,
    width: u32,
    height: u32,
    gbuffer: Vec<GBufferTexel>,
    prev_gbuffer: Vec<GBufferTexel>,
    domains: Vec<Option<Domain>>,
    prev_domains: Vec<Option<Domain>>,
    reservoirs: Vec<PixelReservoir>,
    scratch: Vec<PixelReservoir>,
    prev_reservoirs: Vec<PixelReservoir>,
    cache: Vec<CacheEntry>,
    tiles: LightTiles,
    prev_camera: Option<Camera>,
    stats: AtomicStats,
    pass_seconds: RestirDiPassSeconds,
    #[cfg(test)]
    fault: mis::MisFault,
}

impl<'w> RestirDi<'w> {
    /// Prepares the light sampler; per-pixel buffers are sized on the first iteration.
    /// Settings beyond their ranges ([`RestirDiSettings::validate`]) are clamped.
    pub fn new(world: &'w World, settings: RestirDiSettings) -> Self {
        let mut settings = settings;
        settings.spatial_samples = settings.spatial_samples.min(MAX_SPATIAL_SAMPLES);
        let sampler = settings.light_sampler.build(&world.scene, &world.lights);
        RestirDi {
            world,
            settings,
            sampler,
            width: 0,
            height: 0,
            gbuffer: Vec::new(),
            prev_gbuffer: Vec::new(),
            domains: Vec::new(),
            prev_domains: Vec::new(),
            reservoirs: Vec::new(),
            scratch: Vec::new(),
            prev_reservoirs: Vec::new(),
            cache: Vec::new(),
            tiles: LightTiles::default(),
            prev_camera: None,
            stats: AtomicStats::default(),
            pass_seconds: RestirDiPassSeconds::default(),
            #[cfg(test)]
            fault: mis::MisFault::None,
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &RestirDiSettings {
        &self.settings
    }

    /// Counters since creation, with the time per pass.
    pub fn stats(&self) -> RestirDiStats {
        RestirDiStats {
            pass_seconds: self.pass_seconds,
            ..self.stats.snapshot()
        }
    }

    /// Accumulated wall-clock seconds of each pass since creation (divide by the iterations
    /// rendered for the time per pass and iteration).
    pub fn pass_seconds(&self) -> RestirDiPassSeconds {
        self.pass_seconds
    }

    /// The final reservoirs of the last iteration, row-major.
    pub fn final_reservoirs(&self) -> &[PixelReservoir] {
        &self.prev_reservoirs
    }

    fn resize(&mut self, width: u32, height: u32) {
        if self.width == width && self.height == height {
            return;
        }
        let n = width as usize * height as usize;
        self.width = width;
        self.height = height;
        self.gbuffer = vec![GBufferTexel::default(); n];
        self.prev_gbuffer = vec![GBufferTexel::default(); n];
        self.domains = vec![None; n];
        self.prev_domains = vec![None; n];
        self.reservoirs = vec![PixelReservoir::default(); n];
        self.scratch = vec![PixelReservoir::default(); n];
        self.prev_reservoirs = vec![PixelReservoir::default(); n];
        self.cache = vec![CacheEntry::default(); n];
        self.prev_camera = None;
    }

    /// Stage 1 (second half): the shading domain of every pixel, its material resolved once
    /// for all later stages.
    fn build_domains(&mut self) {
        let world = self.world;
        self.domains
            .par_iter_mut()
            .zip(self.gbuffer.par_iter())
            .with_min_len(256)
            .for_each(|(d, texel)| *d = Domain::from_texel(world, texel));
    }

    /// Stage 2: initial candidates into `self.reservoirs`.
    fn initial_pass(&mut self, seed: u64, iteration: u32) {
        let (world, settings, sampler, stats) =
            (self.world, &self.settings, &*self.sampler, &self.stats);
        let width = self.width as usize;
        let use_tiles = settings.light_tiles && settings.candidates > 0;
        if use_tiles {
            let count = LightTiles::tile_count(self.reservoirs.len());
            self.tiles.build(world, sampler, count, seed, iteration);
        }
        let tiles = use_tiles.then_some(&self.tiles);
        let domains = &self.domains;
        self.reservoirs
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(y, row)| {
                let mut bsdf_rays = 0u64;
                for (x, out) in row.iter_mut().enumerate() {
                    let pixel = y * width + x;
                    *out = PixelReservoir::default();
                    let Some(domain) = &domains[pixel] else {
                        continue;
                    };
                    let mut rng =
                        Rng::for_key(seed, &[pixel as u64, iteration as u64, STAGE_CANDIDATES]);
                    let tile = tiles.map(|t| t.choose_tile(&mut rng));
                    let (r, rays) = candidates::initial_reservoir(
                        world,
                        sampler,
                        tile,
                        domain,
                        settings.candidates,
                        settings.bsdf_candidates,
                        &mut rng,
                    );
                    bsdf_rays += rays;
                    *out = r;
                }
                AtomicStats::add(&stats.bsdf_candidate_rays, bsdf_rays);
            });
    }

    /// Stage 3: visibility reuse, `W = 0` for an occluded initial sample.
    fn visibility_pass(&mut self, iteration: u32) {
        let (world, stats) = (self.world, &self.stats);
        let width = self.width as usize;
        let (gbuffer, domains) = (&self.gbuffer, &self.domains);
        let policy = self.cache_policy(iteration);
        self.reservoirs
            .par_chunks_mut(width)
            .zip(self.cache.par_chunks_mut(width))
            .enumerate()
            .for_each(|(y, (row, cache_row))| {
                let mut vis = VisibilityCounters::default();
                for (x, (r, cache)) in row.iter_mut().zip(cache_row.iter_mut()).enumerate() {
                    let pixel = y * width + x;
                    let Some(domain) = &domains[pixel] else {
                        continue;
                    };
                    let contribution = (r.reservoir.w > 0.0)
                        .then(|| r.contribution_at(world, domain))
                        .flatten();
                    match contribution {
                        Some((y, c))
                            if visibility::visible_at_pixel(
                                world,
                                domain,
                                gbuffer[pixel].depth,
                                &y,
                                &c,
                                cache,
                                &policy,
                                &mut vis,
                            ) =>
                        {
                            r.visible = true
                        }
                        _ => r.reservoir.discard_sample(),
                    }
                }
                AtomicStats::add(&stats.visibility_rays, vis.rays);
                AtomicStats::add(&stats.cache_saved_rays, vis.saved);
            });
    }

    /// Adds the time since `start` to one pass's seconds; returns the new start.
    fn lap(
        &mut self,
        start: Instant,
        pass: impl FnOnce(&mut RestirDiPassSeconds) -> &mut f64,
    ) -> Instant {
        let now = Instant::now();
        *pass(&mut self.pass_seconds) += (now - start).as_secs_f64();
        now
    }

    fn cache_policy(&self, iteration: u32) -> CachePolicy {
        CachePolicy {
            enabled: self.settings.visibility_cache,
            iteration,
            max_age: self.settings.visibility_cache_max_age,
            max_offset: self.settings.visibility_cache_max_offset,
        }
    }

    /// What the reuse passes of this iteration read.
    fn reuse_frame(&self, seed: u64, iteration: u32) -> ReuseFrame<'_> {
        ReuseFrame {
            world: self.world,
            settings: &self.settings,
            width: self.width,
            gbuffer: &self.gbuffer,
            domains: &self.domains,
            seed,
            iteration,
            #[cfg(test)]
            fault: self.fault,
        }
    }

    /// Stage 4: temporal reuse of `prev_reservoirs` into `self.reservoirs`.
    fn temporal_pass(&mut self, seed: u64, iteration: u32, camera: &Camera) {
        let Some(prev_camera) = self.prev_camera.as_ref() else {
            return;
        };
        let mut out = std::mem::take(&mut self.scratch);
        let history = temporal::History {
            camera: prev_camera,
            gbuffer: &self.prev_gbuffer,
            domains: &self.prev_domains,
            reservoirs: &self.prev_reservoirs,
        };
        let frame = self.reuse_frame(seed, iteration);
        let rays = temporal::pass(&frame, camera, &history, &self.reservoirs, &mut out);
        AtomicStats::add(&self.stats.mis_shadow_rays, rays);
        self.scratch = std::mem::replace(&mut self.reservoirs, out);
    }

    /// Stage 5: one spatial pass from `self.reservoirs` into new reservoirs.
    fn spatial_pass(&mut self, seed: u64, iteration: u32, pass: u32) {
        let mut out = std::mem::take(&mut self.scratch);
        let frame = self.reuse_frame(seed, iteration);
        let rays = spatial::pass(&frame, pass, &self.reservoirs, &mut out);
        AtomicStats::add(&self.stats.mis_shadow_rays, rays);
        self.scratch = std::mem::replace(&mut self.reservoirs, out);
    }

    /// Stage 6: shading into the film.
    fn shade_pass(&mut self, iteration: u32, film: &mut Film) {
        let (world, stats) = (self.world, &self.stats);
        let width = self.width as usize;
        let (gbuffer, domains, reservoirs) = (&self.gbuffer, &self.domains, &self.reservoirs);
        let policy = self.cache_policy(iteration);
        film.rows_mut()
            .zip(self.cache.par_chunks_mut(width))
            .for_each(|(mut row, cache_row)| {
                let y = row.y() as usize;
                let mut vis = VisibilityCounters::default();
                for (x, cache) in cache_row.iter_mut().enumerate() {
                    let pixel = y * width + x;
                    let texel = &gbuffer[pixel];
                    let r = &reservoirs[pixel];
                    let radiance = shade::shade(
                        world,
                        texel,
                        domains[pixel].as_ref(),
                        r,
                        cache,
                        &policy,
                        &mut vis,
                    );
                    let sample = FilmSample {
                        radiance,
                        albedo: texel.albedo,
                        normal: texel.normal,
                        depth: texel.hit.then_some(texel.depth),
                    };
                    // The ReSTIR AOVs: the final reservoir, its light only when it is usable.
                    let light = r
                        .reservoir
                        .y
                        .filter(|_| r.reservoir.w > 0.0)
                        .map(|y| y.light);
                    row.add_reservoir_sample(
                        x as u32,
                        &sample,
                        r.reservoir.m,
                        r.reservoir.w,
                        light,
                    );
                }
                AtomicStats::add(&stats.shading_rays, vis.rays);
                AtomicStats::add(&stats.cache_saved_rays, vis.saved);
            });
    }
}

impl Iterate for RestirDi<'_> {
    fn iterate(&mut self, s: &RenderSettings, iteration: u32, film: &mut Film) -> u64 {
        let before = self.stats.snapshot();
        self.resize(s.width, s.height);
        let t = Instant::now();
        let primary = gbuffer::build(
            self.world,
            &s.camera,
            s.seed,
            s.width,
            s.height,
            iteration,
            &mut self.gbuffer,
        );
        AtomicStats::add(&self.stats.primary_rays, primary);
        self.build_domains();
        let t = self.lap(t, |p| &mut p.gbuffer);
        self.initial_pass(s.seed, iteration);
        let t = self.lap(t, |p| &mut p.initial_candidates);
        if self.settings.filtered() {
            self.visibility_pass(iteration);
        }
        let t = self.lap(t, |p| &mut p.visibility);
        if self.settings.temporal {
            self.temporal_pass(s.seed, iteration, &s.camera);
        }
        let t = self.lap(t, |p| &mut p.temporal);
        if self.settings.spatial_samples > 0 {
            for pass in 0..self.settings.spatial_passes {
                self.spatial_pass(s.seed, iteration, pass);
            }
        }
        let t = self.lap(t, |p| &mut p.spatial);
        self.shade_pass(iteration, film);
        self.lap(t, |p| &mut p.shading);
        // The final reservoirs, G-buffer and domains become the next iteration's history.
        std::mem::swap(&mut self.prev_reservoirs, &mut self.reservoirs);
        std::mem::swap(&mut self.prev_gbuffer, &mut self.gbuffer);
        std::mem::swap(&mut self.prev_domains, &mut self.domains);
        self.prev_camera = Some(s.camera.clone());
        let after = self.stats.snapshot();
        (after.primary_rays - before.primary_rays)
            + (after.bsdf_candidate_rays - before.bsdf_candidate_rays)
            + (after.visibility_rays - before.visibility_rays)
            + (after.mis_shadow_rays - before.mis_shadow_rays)
            + (after.shading_rays - before.shading_rays)
    }
}
