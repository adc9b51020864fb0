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
use rayon::prelude::*;

use crate::integrators::gbuffer::GBufferTexel;
use crate::lights::LightPoint;
use crate::world::World;

use super::shift::DiReservoir;
use super::target::{same_point, Contribution};
use crate::integrators::domain::Domain;

/// Stage 3 over the image: each initial reservoir's sample is shadow-tested from its pixel
/// (through the cache, see the module docs); an occluded sample gets `W = 0`, a visible one is
/// marked visible. Returns the rays traced and saved.
pub(crate) fn pass(
    world: &World,
    width: u32,
    gbuffer: &[GBufferTexel],
    domains: &[Option<Domain>],
    reservoirs: &mut [DiReservoir],
    cache: &mut [CacheEntry],
    policy: &CachePolicy,
) -> VisibilityCounters {
    let width = width as usize;
    reservoirs
        .par_chunks_mut(width)
        .zip(cache.par_chunks_mut(width))
        .enumerate()
        .map(|(y, (row, cache_row))| {
            let mut vis = VisibilityCounters::default();
            for (x, (r, cache)) in row.iter_mut().zip(cache_row.iter_mut()).enumerate() {
                let pixel = y * width + x;
                let Some(domain) = &domains[pixel] else {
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

/// How the cache may be used this iteration.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CachePolicy {
    /// Whether the cache is used at all.
    pub enabled: bool,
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
    cache: &mut CacheEntry,
    policy: &CachePolicy,
    counters: &mut VisibilityCounters,
) -> bool {
    if policy.enabled
        && cache.valid
        && same_point(y, cache.light, cache.bary)
        && policy.iteration.wrapping_sub(cache.iteration) <= policy.max_age
        && cache.p.distance(domain.p) <= policy.max_offset * depth
    {
        counters.saved += 1;
        return cache.visible;
    }
    counters.rays += 1;
    let visible = domain.visible(world, y, c);
    if policy.enabled {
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
