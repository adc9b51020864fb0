//! Stage 6, shading: the final reservoir's contribution `f_q(y) · W` with f including
//! visibility (one shadow ray, unless the sample's visibility from this pixel is already known
//! from visibility reuse or from a visibility-aware MIS evaluation, or the visibility cache
//! holds it), plus the emission the camera ray saw directly.

use glam::Vec3;
use rayon::prelude::*;

use crate::integrators::gbuffer::GBufferTexel;
use crate::world::World;

use super::shift::DiReservoir;
use super::visibility::{
    visible_at_pixel, CacheEntry, CachePolicy, VisibilityCache, VisibilityCounters,
};
use crate::integrators::domain::Domain;

/// Stage 6 over the image: every pixel's estimate (emission seen by the camera and direct
/// light) into `direct`, row-major. Returns the rays traced and saved.
#[allow(clippy::too_many_arguments)]
pub(crate) fn pass(
    world: &World,
    width: u32,
    gbuffer: &[GBufferTexel],
    domains: &[Option<Domain>],
    reservoirs: &[DiReservoir],
    cache: &mut VisibilityCache,
    policy: &CachePolicy,
    direct: &mut [Vec3],
) -> VisibilityCounters {
    let width = width as usize;
    let rows = direct.len() / width.max(1);
    direct
        .par_chunks_mut(width)
        .zip(cache.rows_mut(width, rows))
        .enumerate()
        .map(|(y, (row, mut cache_row))| {
            let mut vis = VisibilityCounters::default();
            for (x, out) in row.iter_mut().enumerate() {
                let pixel = y * width + x;
                let cache = cache_row.as_deref_mut().map(|c| &mut c[x]);
                let domain = domains[pixel].as_ref();
                let r = &reservoirs[pixel];
                *out = shade(world, &gbuffer[pixel], domain, r, cache, policy, &mut vis);
            }
            vis
        })
        .reduce(VisibilityCounters::default, VisibilityCounters::add)
}

/// The radiance estimate of one pixel.
pub(crate) fn shade(
    world: &World,
    texel: &GBufferTexel,
    domain: Option<&Domain>,
    r: &DiReservoir,
    cache: Option<&mut CacheEntry>,
    policy: &CachePolicy,
    counters: &mut VisibilityCounters,
) -> Vec3 {
    let mut l = texel.emission;
    let Some(domain) = domain else {
        return l;
    };
    let big_w = r.reservoir.big_w;
    if big_w <= 0.0 || big_w.is_nan() {
        return l;
    }
    let Some((y, c)) = r.contribution_at(world, domain) else {
        return l;
    };
    let visible =
        r.visible || visible_at_pixel(world, domain, texel.depth, &y, &c, cache, policy, counters);
    if visible {
        l += c.f * big_w;
    }
    l
}
