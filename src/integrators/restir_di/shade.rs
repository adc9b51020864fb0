//! Stage 6, shading: the final reservoir's contribution `f_q(y) · W` with f including
//! visibility (one shadow ray, unless the sample's visibility from this pixel is already known
//! from visibility reuse or from a visibility-aware MIS evaluation, or the visibility cache
//! holds it), plus the emission the camera ray saw directly.

use glam::Vec3;

use crate::world::World;

use super::domain::Domain;
use super::gbuffer::GBufferTexel;
use super::visibility::{visible_at_pixel, CacheEntry, CachePolicy, VisibilityCounters};
use super::PixelReservoir;

/// The radiance estimate of one pixel.
pub(crate) fn shade(
    world: &World,
    texel: &GBufferTexel,
    domain: Option<&Domain>,
    r: &PixelReservoir,
    cache: &mut CacheEntry,
    policy: &CachePolicy,
    counters: &mut VisibilityCounters,
) -> Vec3 {
    let mut l = texel.emission;
    let Some(domain) = domain else {
        return l;
    };
    if r.reservoir.w <= 0.0 || r.reservoir.w.is_nan() {
        return l;
    }
    let Some((y, c)) = r.contribution_at(world, domain) else {
        return l;
    };
    let visible =
        r.visible || visible_at_pixel(world, domain, texel.depth, &y, &c, cache, policy, counters);
    if visible {
        l += c.f * r.reservoir.w;
    }
    l
}
