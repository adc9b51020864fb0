//! GI stage 2, the initial sample (Ouyang et al. 2021 §4.1; docs/restir.md §11): one direction
//! ω per pixel sampled from the BSDF at the primary hit (density p(ω) in solid angle), traced
//! to its sample point x_s; there, one next-event estimate and one path continued to the
//! maximum depth from a folded BSDF sample give the light leaving x_s ([`GiSample`],
//! [`continuations`]). A sharply glossy x_s instead continues [`GlossyPaths::count`] paths as
//! the path tracer would and keeps their mean (splitting, docs/restir.md §11). The reservoir
//! holds the sample with `W = 1 / p`, p its density in its measure (p(ω), times p_l · q(ω_b)
//! for a glossy reconnectable one), as RIS of one candidate, confidence 1, and is known to be
//! visible. A ray that escapes, a direction the BSDF cannot reflect into or a sample point that
//! leaves no light gives an empty reservoir of confidence 1.

use glam::Vec3;
use rayon::prelude::*;

use crate::embree::Ray;
use crate::integrators::domain::{target_of, Domain};
use crate::integrators::iteration::View;
use crate::integrators::path::{vertex_dimension, vertex_dims, PathState, PathTracer};
use crate::lights::{LightContext, LightSampler};
use crate::materials::{Bsdf, SurfaceParams};
use crate::sampling::sampler::{PixelSampler, Sampler};
use crate::world::{offset_origin, SurfaceInteraction, World};

use super::sample::{is_fixed, BsdfPath, GiSample, LightSample, Outgoing};
use super::shift::GiReservoir;
use super::{STAGE_GLOSSY, STAGE_INITIAL};

/// The paths continued from a glossy sample point of one pixel in one iteration (splitting,
/// docs/restir.md §11): `count` BSDF-sampled paths, each distributed as the path tracer's,
/// whose mean is the light the sample point reflects. Path k of iteration t draws from index
/// `t · count + k` of the pixel's own glossy stream: with the Sobol' sampler the paths of all
/// iterations are consecutive points of one scrambled sequence, with the independent sampler
/// independent streams.
#[derive(Clone, Copy, Debug)]
pub(crate) struct GlossyPaths<'a> {
    /// Paths per glossy sample point (1 to
    /// [`MAX_GLOSSY_PATHS`](super::MAX_GLOSSY_PATHS)).
    pub count: u32,
    /// The view whose streams the paths draw from.
    pub view: View<'a>,
    /// The pixel index.
    pub pixel: usize,
    /// The iteration.
    pub iteration: u32,
}

impl GlossyPaths<'_> {
    /// The sampler of path `k`.
    pub(super) fn sampler(&self, k: u32) -> PixelSampler {
        debug_assert!(self.count >= 1 && k < self.count);
        let index = self.iteration.wrapping_mul(self.count).wrapping_add(k);
        self.view.stage_sampler(self.pixel, STAGE_GLOSSY, index)
    }
}

/// GI stage 2 over the image: every pixel's initial reservoir into `out` (empty where the
/// camera ray escaped or the maximum depth leaves no indirect light). Returns the rays traced.
pub(crate) fn pass(
    world: &World,
    tracer: &PathTracer<'_>,
    domains: &[Option<Domain>],
    view: &View<'_>,
    iteration: u32,
    glossy_paths: u32,
    out: &mut [GiReservoir],
) -> u64 {
    let width = view.width as usize;
    out.par_chunks_mut(width)
        .enumerate()
        .map(|(y, row)| {
            let mut rays = 0u64;
            for (x, out) in row.iter_mut().enumerate() {
                let pixel = y * width + x;
                *out = GiReservoir::default();
                let Some(domain) = &domains[pixel] else {
                    continue;
                };
                let mut rng = view.stage_sampler(pixel, STAGE_INITIAL, iteration);
                let glossy = GlossyPaths {
                    count: glossy_paths,
                    view: *view,
                    pixel,
                    iteration,
                };
                let (r, n) = initial_reservoir(world, tracer, domain, &mut rng, &glossy);
                *out = r;
                rays += n;
            }
            rays
        })
        .sum()
}

/// The initial reservoir of one domain and the rays traced for it (`glossy`: the paths a
/// glossy sample point continues).
pub(crate) fn initial_reservoir(
    world: &World,
    tracer: &PathTracer<'_>,
    domain: &Domain,
    rng: &mut impl Sampler,
    glossy: &GlossyPaths<'_>,
) -> (GiReservoir, u64) {
    let mut r = GiReservoir::default();
    r.reservoir.m = 1.0;
    if tracer.settings().max_depth < 2 {
        return (r, 0);
    }
    let (sample, rays) = sample_point(world, tracer, domain, rng, glossy);
    let Some((y, pdf)) = sample else {
        return (r, rays);
    };
    let Some(f) = y.contribution_at(domain) else {
        return (r, rays);
    };
    let p_hat = target_of(f);
    r.reservoir.y = Some(y);
    r.reservoir.w_sum = p_hat / pdf;
    r.reservoir.finalize(p_hat);
    r.visible = r.reservoir.big_w > 0.0;
    (r, rays)
}

/// Samples ω from the domain's BSDF and builds the sample at its first hit, with its density
/// in its measure (docs/restir.md §11: ω's in solid angle, times the continuations' `p_l · q`
/// for a reconnectable sample point); `None` without one. Also returns the rays traced.
pub(super) fn sample_point(
    world: &World,
    tracer: &PathTracer<'_>,
    domain: &Domain,
    rng: &mut impl Sampler,
    glossy: &GlossyPaths<'_>,
) -> (Option<(GiSample, f32)>, u64) {
    let scene = &world.scene;
    // Dimensions as the path tracer's: ω is the BSDF sample of vertex 1 (the primary hit),
    // and x_s is vertex 2.
    rng.start_dimension(vertex_dimension(1) + vertex_dims::BSDF_LOBE);
    let u_lobe = rng.next_f32();
    let u = rng.next_vec2();
    let Some(bs) = domain.bsdf.sample(domain.wo, u_lobe, u) else {
        return (None, 0);
    };
    if bs.wi.dot(domain.ng) <= 0.0 {
        return (None, 0);
    }
    let ray = Ray::new(
        offset_origin(domain.p, domain.ng, bs.wi),
        bs.wi,
        f32::INFINITY,
    );
    let Some(hit) = world.intersect(&ray) else {
        return (None, 1);
    };
    let mut rays = 1u64;
    let si = world.surface(&ray, &hit);
    let wo = -bs.wi;
    let pdf_omega = bs.pdf_solid_angle;
    let (ns, ng) = si.facing(wo);
    let Some(material) = scene.materials.get(si.material as usize) else {
        return (None, rays);
    };
    let surface = material.resolve(&scene.textures, &si.uvs);
    if is_fixed(&surface) {
        // A glossy sample point: the mean of the path tracer's estimates of the light it
        // reflects toward this primary hit (its own emission excluded: that is direct light),
        // from x_s on, over `glossy.count` independent paths (a non-finite one counts zero).
        let state = PathState {
            ray,
            depth: 1,
            beta: Vec3::ONE,
            prev_pdf_bsdf: bs.pdf_solid_angle,
            prev_p: domain.p,
            prev_n: Some(domain.ng),
            hit: Some(hit),
            count_emission: true,
        };
        let count = glossy.count;
        let mut l = Vec3::ZERO;
        for k in 0..count {
            let traced = tracer.trace(state, &mut glossy.sampler(k), None);
            rays += traced.rays;
            if traced.indirect.is_finite() {
                l += traced.indirect;
            }
        }
        let y = GiSample {
            p: si.p,
            ng,
            ns,
            surface,
            outgoing: Outgoing::Fixed(if l.is_finite() {
                l / count as f32
            } else {
                Vec3::ZERO
            }),
        };
        return (Some((y, bs.pdf_solid_angle)), rays);
    }
    let (sample, traced) = continuations(world, tracer, &si, ns, ng, &surface, wo, rng);
    rays += traced;
    // The density of the sample in its measure: ω's, then p_l's and q's (§11).
    let sample = sample.map(|(y, density)| (y, pdf_omega * density));
    (sample, rays)
}

/// The reconnectable sample at `si` (facing normals `ns`, `ng`, material `surface`) found from
/// the direction `wo` (toward the domain, away from x_s): its continuations, next-event
/// estimation and one path from the folded BSDF sample for `wo` ([`Outgoing::Reconnectable`],
/// or [`Outgoing::Diffuse`] for a Lambertian x_s), with their density in the sample's measure,
/// `p_l · q(ω_b)` (1 for [`Outgoing::Diffuse`]; docs/restir.md §11); `None` where `wo` lies
/// below the shading normal. Also returns the rays traced. For a maximum depth of 2 or more
/// (below, there is no indirect light and the caller draws no sample).
#[allow(clippy::too_many_arguments)]
pub(super) fn continuations(
    world: &World,
    tracer: &PathTracer<'_>,
    si: &SurfaceInteraction,
    ns: Vec3,
    ng: Vec3,
    surface: &SurfaceParams,
    wo: Vec3,
    rng: &mut impl Sampler,
) -> (Option<(GiSample, f32)>, u64) {
    let scene = &world.scene;
    let mut rays = 0u64;
    // Next-event estimation at x_s and a BSDF-sampled continuation, kept apart with what
    // another domain needs to weigh them again for its own direction toward x_s (the BSDF
    // value, the folded density and the MIS weights at x_s: `GiSample::outgoing_toward`;
    // docs/restir.md §11). Nothing stored here may depend on the direction toward this primary
    // hit but the continuation's direction, whose density every domain evaluates.
    let sampler: &dyn LightSampler = tracer.light_sampler();
    rng.start_dimension(vertex_dimension(2) + vertex_dims::LIGHT_CHOICE);
    let ctx = LightContext::surface(si.p, ng);
    let mut light = None;
    if let Some(chosen) = sampler.sample(ctx, rng.next_selection()) {
        let u = rng.next_vec2();
        if let Some(ls) = world.lights.sample_li(scene, chosen.light, si.p, u) {
            let pdf = chosen.pmf * ls.pdf_solid_angle;
            let mut li = Vec3::ZERO;
            if ls.wi.dot(ng) > 0.0 && ls.wi.dot(ns) > 0.0 {
                rays += 1;
                if world.light_visible(si.p, ng, &ls.point, ls.wi, ls.dist) {
                    li = ls.li;
                }
            }
            if pdf > 0.0 && pdf.is_finite() && li.is_finite() {
                light = Some(LightSample {
                    wi: ls.wi,
                    li,
                    pdf,
                    is_delta: ls.is_delta,
                });
            }
        }
    }

    // The continuation, drawn by the folded sampler (which never fails, so that its density is
    // the one every domain evaluates). Its throughput starts at 1 at x_s (and Russian roulette
    // with it): one that held the BSDF at x_s would depend on the direction toward the primary
    // hit.
    let bsdf = Bsdf::new(surface, ns);
    rng.start_dimension(vertex_dimension(2) + vertex_dims::BSDF_LOBE);
    let u_lobe = rng.next_f32();
    let u = rng.next_vec2();
    let Some(b) = bsdf.sample_folded(wo, u_lobe, u) else {
        // ω toward the primary hit lies below x_s's shading normal: no light leaves toward
        // it, nor toward any domain the shift could take the sample to (docs/restir.md §11).
        return (None, rays);
    };
    let q = b.pdf_solid_angle;
    let mut path = BsdfPath {
        wi: b.wi,
        le: Vec3::ZERO,
        pdf_light: 0.0,
        rest: Vec3::ZERO,
    };
    if b.wi.dot(ng) > 0.0 {
        let ray = Ray::new(si.spawn_origin(b.wi), b.wi, f32::INFINITY);
        rays += 1;
        let hit = world.intersect(&ray);
        // The emission found first, weighed by `outgoing_toward` for each domain.
        let point = match &hit {
            Some(hit) => {
                let next = world.surface(&ray, hit);
                world
                    .lights
                    .light_of_hit(next.instance, next.prim)
                    .and_then(|l| world.lights.triangle_point(l, next.bary))
            }
            None => world.lights.environment_point(b.wi),
        };
        if let Some(point) = point {
            let le = world.lights.radiance(scene, &point, -b.wi);
            let pdf_light = tracer.light_pdf(si.p, Some(ng), &point);
            if le != Vec3::ZERO && le.is_finite() && pdf_light.is_finite() {
                path.le = le;
                path.pdf_light = pdf_light;
            }
        }
        if let Some(hit) = hit {
            let state = PathState {
                ray,
                depth: 2,
                beta: Vec3::ONE,
                prev_pdf_bsdf: q,
                prev_p: si.p,
                prev_n: Some(ng),
                hit: Some(hit),
                count_emission: false,
            };
            let traced = tracer.trace(state, rng, None);
            rays += traced.rays;
            if traced.radiance.is_finite() {
                path.rest = traced.radiance;
            }
        }
    }
    let mut y = GiSample {
        p: si.p,
        ng,
        ns,
        surface: *surface,
        outgoing: Outgoing::Reconnectable { light, path },
    };
    let density = y.light_pdf() * q;
    if surface.is_lambertian() {
        // The same light toward every direction above the shading normal (ω toward this
        // primary hit is one), so it is weighed here once, in the measure without the
        // continuations' common density.
        let l = y.outgoing_toward(wo) / density;
        y.outgoing = Outgoing::Diffuse(if l.is_finite() { l } else { Vec3::ZERO });
        return (Some((y, 1.0)), rays);
    }
    (Some((y, density)), rays)
}
