//! Stage 6, shading: the final reservoir's contribution `f_q(y) · W` with f including
//! visibility (one shadow ray, unless the sample's visibility from this pixel is already known
//! from visibility reuse or from a visibility-aware MIS evaluation, or the visibility cache
//! holds it), plus the emission the camera ray saw directly.
//!
//! With [`BsdfStrategy::Shading`](super::BsdfStrategy) the domain's `M_b` BSDF samples are
//! traced here and combined with the light sample by the balance heuristic of the candidates'
//! densities (docs/restir.md §10): the reservoir's sample counts with
//! `m_l(y) = M_l p_light(y) / (M_l p_light(y) + M_b p_bsdf(y))`, and each BSDF sample x that
//! reaches an emitter adds `f_q(x) / (M_l p_light(x) + M_b p_bsdf(x))`. The two weights sum to
//! one at every light point, so the sum is unbiased whatever the reservoir's own density: RIS
//! estimates the integral of `f · m_l` as well as that of `f` (§2).

use glam::Vec3;
use rayon::prelude::*;

use crate::integrators::gbuffer::GBufferTexel;
use crate::integrators::iteration::View;
use crate::lights::LightSampler;
use crate::sampling::sampler::Sampler;
use crate::world::World;

use super::candidates::{bsdf_candidate, Stop};
use super::shift::{DiReservoir, DiSample};
use super::target::Balance;
use super::target::Contribution;
use super::visibility::{
    visible_at_pixel, CacheEntry, CachePolicy, VisibilityCache, VisibilityCounters,
};
use super::{RestirDiSettings, STAGE_SHADING};
use crate::integrators::domain::Domain;
use crate::integrators::reuse::ShadingPicks;

/// What the BSDF samples at shading need: the candidates' light sampler and counts, and the
/// iteration's random streams.
#[derive(Clone, Copy)]
pub(crate) struct BsdfAtShading<'a> {
    pub sampler: &'a dyn LightSampler,
    pub settings: &'a RestirDiSettings,
    pub view: &'a View<'a>,
    pub iteration: u32,
    /// A test-only scale of the BSDF samples' MIS weights (1 = correct), the negative control
    /// of the tests that hold this combination unbiased.
    #[cfg(test)]
    pub fault: f32,
}

/// Stage 6 over the image: every pixel's estimate (emission seen by the camera and direct
/// light) into `direct`, row-major; with `bsdf`, the BSDF samples at shading too. Returns the
/// rays traced and saved.
#[allow(clippy::too_many_arguments)]
pub(crate) fn pass(
    world: &World,
    width: u32,
    gbuffer: &[GBufferTexel],
    domains: &[Option<Domain>],
    reservoirs: &[DiReservoir],
    picks: Option<(&[ShadingPicks], &[DiReservoir])>,
    cache: &mut VisibilityCache,
    policy: &CachePolicy,
    bsdf: Option<BsdfAtShading<'_>>,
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
                let texel = &gbuffer[pixel];
                *out = texel.emission;
                let Some(domain) = domain else {
                    continue;
                };
                let mis = bsdf.and_then(|b| {
                    let m_b = b.settings.shading_bsdf_samples(domain.glossy);
                    (m_b > 0).then(|| Balance::new(b.sampler, domain, b.settings.candidates, m_b))
                });
                *out += match picks {
                    Some((picks, sources)) if picks[pixel].count > 0 => picked_samples(
                        world,
                        domain,
                        &picks[pixel],
                        sources,
                        mis.as_ref(),
                        &mut vis,
                    ),
                    _ => light_sample(
                        world,
                        texel,
                        domain,
                        r,
                        mis.as_ref(),
                        cache,
                        policy,
                        &mut vis,
                    ),
                };
                if let (Some(b), Some(mis)) = (&bsdf, &mis) {
                    let mut rng = b.view.stage_sampler(pixel, STAGE_SHADING, b.iteration);
                    let l = bsdf_samples(world, domain, mis, &mut rng, &mut vis);
                    #[cfg(test)]
                    let l = l * b.fault;
                    *out += l;
                }
            }
            vis
        })
        .reduce(VisibilityCounters::default, VisibilityCounters::add)
}

/// The final reservoir's contribution `f(y) · W` at `domain`, times the light strategy's MIS
/// weight `m_l(y)` when BSDF samples are combined at shading.
#[allow(clippy::too_many_arguments)]
fn light_sample(
    world: &World,
    texel: &GBufferTexel,
    domain: &Domain,
    r: &DiReservoir,
    mis: Option<&Balance<'_>>,
    cache: Option<&mut CacheEntry>,
    policy: &CachePolicy,
    counters: &mut VisibilityCounters,
) -> Vec3 {
    let big_w = r.reservoir.big_w;
    if big_w <= 0.0 || big_w.is_nan() {
        return Vec3::ZERO;
    }
    let Some((y, c)) = r.contribution_at(world, domain) else {
        return Vec3::ZERO;
    };
    let visible =
        r.visible || visible_at_pixel(world, domain, texel.depth, &y, &c, cache, policy, counters);
    if !visible {
        return Vec3::ZERO;
    }
    let Some(sample) = r.reservoir.y else {
        return Vec3::ZERO;
    };
    c.f * big_w * light_weight(world, domain, &sample, &c, mis)
}

/// The light strategy's MIS weight `m_l(y)` of the light point `y` (integrand `c` at
/// `domain`): 1 without BSDF samples at shading.
fn light_weight(
    world: &World,
    domain: &Domain,
    y: &DiSample,
    c: &Contribution,
    mis: Option<&Balance<'_>>,
) -> f32 {
    mis.map_or(1.0, |mis| {
        mis.light_weight(world, domain, &y.point, y.emission.as_ref(), c)
    })
}

/// The samples the last spatial pass picked for shading (docs/restir.md §10):
/// `Σ_j weight_j · f_q(y_j) · V(y_j) · m_l(y_j)`, one shadow ray for each pick whose visibility
/// is not known. `sources` holds the picks' samples (the pass's input reservoirs).
fn picked_samples(
    world: &World,
    domain: &Domain,
    picks: &ShadingPicks,
    sources: &[DiReservoir],
    mis: Option<&Balance<'_>>,
    counters: &mut VisibilityCounters,
) -> Vec3 {
    let mut l = Vec3::ZERO;
    for (y, weight, visible) in picks.samples(sources) {
        let Some(c) = domain.contribution_of(world, &y.point, y.emission.as_ref()) else {
            continue;
        };
        if !visible {
            counters.rays += 1;
            if !domain.visible(world, &y.point, &c) {
                continue;
            }
        }
        l += c.f * weight * light_weight(world, domain, &y, &c, mis);
    }
    l
}

/// The domain's BSDF samples at shading, each `f(x) / (M_l p_light(x) + M_b p_bsdf(x))` where
/// its ray (which meets alpha as shadow rays do) reaches an emitter or the environment.
fn bsdf_samples(
    world: &World,
    domain: &Domain,
    mis: &Balance<'_>,
    rng: &mut impl Sampler,
    counters: &mut VisibilityCounters,
) -> Vec3 {
    let mut l = Vec3::ZERO;
    for j in 0..mis.bsdf_samples() {
        rng.start_dimension(3 * j);
        let u_lobe = rng.next_f32();
        let u = rng.next_vec2();
        let Some((point, emission, c)) =
            bsdf_candidate(world, domain, u_lobe, u, Stop::Any, &mut counters.rays)
        else {
            continue;
        };
        let (light, bsdf) = mis.densities(world, domain, &point, emission.as_ref(), &c);
        if bsdf > 0.0 {
            l += c.f / (light + bsdf);
        }
    }
    l
}
