//! Stage 6, shading: the final reservoir's contribution `f_q(y) · W` with f including
//! visibility (one shadow ray, unless the sample's visibility from this pixel is already known
//! from visibility reuse or from a visibility-aware MIS evaluation, or the visibility cache
//! holds it), plus the emission the camera ray saw directly.

use glam::Vec3;
use rayon::prelude::*;

use crate::film::{Film, FilmSample, ReservoirAovs};
use crate::integrators::gbuffer::GBufferTexel;
use crate::world::World;

use super::domain::Domain;
use super::shift::DiReservoir;
use super::visibility::{visible_at_pixel, CacheEntry, CachePolicy, VisibilityCounters};

/// Stage 6 over the image: every pixel's estimate into `film`, with the first-hit AOVs and the
/// final reservoir's M, W and light (the reservoir AOVs). Returns the rays traced and saved.
pub(crate) fn pass(
    world: &World,
    gbuffer: &[GBufferTexel],
    domains: &[Option<Domain>],
    reservoirs: &[DiReservoir],
    cache: &mut [CacheEntry],
    policy: &CachePolicy,
    film: &mut Film,
) -> VisibilityCounters {
    let width = film.width() as usize;
    film.rows_mut()
        .zip(cache.par_chunks_mut(width))
        .map(|(mut row, cache_row)| {
            let y = row.y() as usize;
            let mut vis = VisibilityCounters::default();
            for (x, cache) in cache_row.iter_mut().enumerate() {
                let pixel = y * width + x;
                let texel = &gbuffer[pixel];
                let r = &reservoirs[pixel];
                let domain = domains[pixel].as_ref();
                let radiance = shade(world, texel, domain, r, cache, policy, &mut vis);
                let sample = FilmSample {
                    radiance,
                    albedo: texel.albedo,
                    normal: texel.normal,
                    depth: texel.hit.then_some(texel.depth),
                    direct: Vec3::ZERO,
                    indirect: Vec3::ZERO,
                };
                // The ReSTIR AOVs: the final reservoir, its light only when it is usable.
                let light = r
                    .light_point()
                    .filter(|_| r.reservoir.big_w > 0.0)
                    .map(|y| y.light);
                let reservoirs = ReservoirAovs {
                    m: r.reservoir.m,
                    w: r.reservoir.big_w,
                    light,
                    gi_m: 0.0,
                    gi_w: 0.0,
                };
                row.add_reservoir_sample(x as u32, &sample, &reservoirs);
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
    cache: &mut CacheEntry,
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
