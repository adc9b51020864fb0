//! Stage 3, visibility reuse (Bitterli 2020 §4): one shadow ray for the sample each initial
//! reservoir selected, `W = 0` when it is occluded; and the optional visibility cache.
//!
//! The visibility cache reuses a shadow-ray result traced at the same pixel for the same light
//! point (same light, same barycentrics) when it is at most `max_age` iterations old and the
//! shading point has moved by at most `max_offset` × the camera distance since (the sub-pixel
//! jitter moves the primary hit every iteration). It is an approximation: near a shadow
//! boundary the cached answer can be wrong for the jittered point, which biases the image
//! slightly; the ReSTIR tests measure that bias. It is therefore off by default.

use glam::{Vec2, Vec3};
use rayon::iter::Either;
use rayon::prelude::*;

use crate::integrators::gbuffer::GBufferTexel;
use crate::lights::LightPoint;
use crate::world::World;

use super::shift::DiReservoir;
use super::target::{same_point, Contribution};
use crate::integrators::domain::Domain;

/// Stage 3 over the image: at each domain whose support is visibility-filtered (`filtered_at`
/// of its glossiness), the initial reservoir's sample is shadow-tested from its pixel (through
/// the cache, see the module docs); an occluded sample gets `W = 0`, a visible one is marked
/// visible. Returns the rays traced and saved.
#[allow(clippy::too_many_arguments)]
pub(crate) fn pass(
    world: &World,
    width: u32,
    gbuffer: &[GBufferTexel],
    domains: &[Option<Domain>],
    reservoirs: &mut [DiReservoir],
    cache: &mut VisibilityCache,
    policy: &CachePolicy,
    filtered_at: impl Fn(bool) -> bool + Sync,
) -> VisibilityCounters {
    let width = width as usize;
    let rows = reservoirs.len() / width.max(1);
    reservoirs
        .par_chunks_mut(width)
        .zip(cache.rows_mut(width, rows))
        .enumerate()
        .map(|(y, (row, mut cache_row))| {
            let mut vis = VisibilityCounters::default();
            for (x, r) in row.iter_mut().enumerate() {
                let pixel = y * width + x;
                let cache = cache_row.as_deref_mut().map(|c| &mut c[x]);
                let Some(domain) = domains[pixel].as_ref().filter(|d| filtered_at(d.glossy)) else {
                    continue;
                };
                let contribution = (r.reservoir.big_w > 0.0)
                    .then(|| r.contribution_at(world, domain))
                    .flatten();
                let depth = gbuffer[pixel].depth;
                match contribution {
                    Some((y, c))
                        if visible_at_pixel(
                            world, domain, depth, &y, &c, cache, policy, &mut vis,
                        ) =>
                    {
                        r.visible = true
                    }
                    _ => r.reservoir.discard_sample(),
                }
            }
            vis
        })
        .reduce(VisibilityCounters::default, VisibilityCounters::add)
}

/// One pixel's cached shadow-ray result.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct CacheEntry {
    /// Whether the entry holds a result.
    pub valid: bool,
    /// Light of the cached sample.
    pub light: u32,
    /// Barycentrics of the cached sample.
    pub bary: Vec2,
    /// Shading point the ray was traced from.
    pub p: Vec3,
    /// Iteration the ray was traced in.
    pub iteration: u32,
    /// The result.
    pub visible: bool,
}

/// The visibility cache: an entry per pixel while it is enabled, and none otherwise (so that
/// renders without it do not hold its 36 bytes per pixel).
#[derive(Debug, Default)]
pub(crate) struct VisibilityCache {
    entries: Vec<CacheEntry>,
}

impl VisibilityCache {
    /// Empties the cache, with an entry for each of `pixels` pixels when `enabled`.
    pub fn reset(&mut self, pixels: usize, enabled: bool) {
        self.entries = vec![CacheEntry::default(); if enabled { pixels } else { 0 }];
    }

    /// The entries in rows of `width`, for each of the image's `rows` rows: `None` for every
    /// row when the cache is off.
    pub fn rows_mut(
        &mut self,
        width: usize,
        rows: usize,
    ) -> impl IndexedParallelIterator<Item = Option<&mut [CacheEntry]>> {
        if self.entries.is_empty() {
            Either::Left((0..rows).into_par_iter().map(|_| None))
        } else {
            debug_assert_eq!(self.entries.len(), width * rows);
            Either::Right(self.entries.par_chunks_mut(width).map(Some))
        }
    }
}

/// How the cache may be used this iteration (when there is one).
#[derive(Clone, Copy, Debug)]
pub(crate) struct CachePolicy {
    /// The current iteration.
    pub iteration: u32,
    /// Oldest usable entry, in iterations.
    pub max_age: u32,
    /// Largest shading-point offset, relative to the camera distance.
    pub max_offset: f32,
}

/// Counters of visibility queries at a pixel's own domain.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct VisibilityCounters {
    /// Shadow rays traced.
    pub rays: u64,
    /// Shadow rays the cache saved.
    pub saved: u64,
}

impl VisibilityCounters {
    /// The sum of two counts.
    pub fn add(self, other: Self) -> Self {
        VisibilityCounters {
            rays: self.rays + other.rays,
            saved: self.saved + other.saved,
        }
    }
}

/// Visibility of `y` from the pixel's own domain (depth `depth`), through the cache.
#[allow(clippy::too_many_arguments)]
pub(crate) fn visible_at_pixel(
    world: &World,
    domain: &Domain,
    depth: f32,
    y: &LightPoint,
    c: &Contribution,
    cache: Option<&mut CacheEntry>,
    policy: &CachePolicy,
    counters: &mut VisibilityCounters,
) -> bool {
    if let Some(cache) = &cache {
        if cache.valid
            && same_point(y, cache.light, cache.bary)
            && policy.iteration.wrapping_sub(cache.iteration) <= policy.max_age
            && cache.p.distance(domain.p) <= policy.max_offset * depth
        {
            counters.saved += 1;
            return cache.visible;
        }
    }
    counters.rays += 1;
    let visible = domain.visible(world, y, c);
    if let Some(cache) = cache {
        *cache = CacheEntry {
            valid: true,
            light: y.light,
            bary: y.bary,
            p: domain.p,
            iteration: policy.iteration,
            visible,
        };
    }
    visible
}
