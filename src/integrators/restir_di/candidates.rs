//! Stage 2, initial candidates (Bitterli 2020, Alg. 3; docs/restir.md §2–§3): `candidates`
//! light samples from the light sampler (O(1) alias table) and
//! [`LightSet::sample_point`](crate::lights::LightSet::sample_point), by default through the
//! iteration's presampled light tiles ([`super::light_tiles`]), optionally
//! `bsdf_candidates` BSDF-sampled directions that hit an emitter (`glossy_bsdf_candidates` at a
//! glossy primary hit), streamed through one reservoir. The counts M_l and M_b are the
//! domain's own: RIS at each domain stays unbiased whatever they are.
//!
//! Source densities are in the mixed area/counting measure of [`super::domain`]:
//! `p_light(x) = pmf · pdf_area` (a mass `pmf` for punctual lights) and, for BSDF sampling,
//! `p_bsdf(x) = pdf_solid_angle · |cos θ_x| / d²` (0 for punctual lights, which BSDF sampling
//! cannot hit). The environment's points are directions, in solid angle: `p_light = pmf ·
//! pdf_solid_angle` and `p_bsdf = pdf_solid_angle` of the BSDF, and a BSDF candidate that
//! escapes is an environment candidate (docs/restir.md §15). Both strategies are combined with
//! the balance heuristic in that common measure, `w = p̂(x) / (M_l p_light(x) + M_b p_bsdf(x))`,
//! which for M_b = 0 is the plain RIS weight `(1/M) p̂ / p_src`.
//!
//! A BSDF candidate is found by tracing a ray, so it is visible by construction, and the MIS
//! weights above sum to one only at light points that are visible from q: with BSDF candidates
//! the reservoir is an estimator for the visibility-filtered target, which is why they imply
//! the visibility test of [`super::visibility`].

use glam::Vec2;
use rayon::prelude::*;

use crate::embree::Ray;
use crate::integrators::iteration::View;
use crate::lights::{LightContext, LightPoint, LightSampler, TriangleEmission};
use crate::sampling::sampler::Sampler;
use crate::world::{offset_origin, World};

use super::light_tiles::{choose_run_start, presample, run_entry, LightTiles, PresampledLight};
use super::shift::{DiReservoir, DiSample};
use super::target::{Balance, Contribution};
use super::{RestirDiSettings, STAGE_CANDIDATES};
use crate::integrators::domain::Domain;

/// Stage 2 over the image: presamples this iteration's light tiles (unless `light_tiles` is
/// off) and fills `out` with every pixel's initial reservoir (empty where the camera ray
/// escaped). Returns the rays traced for BSDF candidates.
#[allow(clippy::too_many_arguments)]
pub(crate) fn pass(
    world: &World,
    sampler: &dyn LightSampler,
    settings: &RestirDiSettings,
    tiles: &mut LightTiles,
    domains: &[Option<Domain>],
    view: &View<'_>,
    iteration: u32,
    out: &mut [DiReservoir],
) -> u64 {
    let width = view.width as usize;
    let use_tiles = settings.light_tiles && settings.candidates > 0;
    debug_assert!(!use_tiles || !settings.light_sampler.uses_context());
    if use_tiles {
        let count = LightTiles::tile_count(out.len());
        tiles.build(world, sampler, count, view.seed, iteration);
    }
    let tiles = use_tiles.then_some(&*tiles);
    out.par_chunks_mut(width)
        .enumerate()
        .map(|(y, row)| {
            let mut bsdf_rays = 0u64;
            for (x, out) in row.iter_mut().enumerate() {
                let pixel = y * width + x;
                *out = DiReservoir::default();
                let Some(domain) = &domains[pixel] else {
                    continue;
                };
                let mut rng = view.stage_sampler(pixel, STAGE_CANDIDATES, iteration);
                let bsdf_candidates = if settings.resampled_at(domain.glossy) {
                    settings.bsdf_samples(domain.glossy)
                } else {
                    0
                };
                let dims = CandidateDims::new(bsdf_candidates);
                rng.start_dimension(dims.tile());
                let tile = tiles.map(|t| t.choose_tile(&mut rng));
                let (r, rays) = initial_reservoir(
                    world,
                    sampler,
                    tile,
                    domain,
                    settings.candidates,
                    bsdf_candidates,
                    &mut rng,
                );
                bsdf_rays += rays;
                *out = r;
            }
            bsdf_rays
        })
        .sum()
}

/// The dimensions of a pixel's candidate sample (docs/restir.md §12): the BSDF candidates
/// first (lobe, direction, reservoir coin; the draws stratification helps most), then the
/// light tile and the run start in it, then the light candidates (light choice, point on the
/// light, reservoir coin). With more than a few candidates the last ones lie beyond the
/// low-discrepancy dimensions and get independent numbers.
#[derive(Clone, Copy, Debug)]
struct CandidateDims {
    bsdf_candidates: u32,
}

impl CandidateDims {
    /// Dimensions per candidate.
    const PER_CANDIDATE: u32 = 3;

    fn new(bsdf_candidates: u32) -> Self {
        CandidateDims { bsdf_candidates }
    }

    /// The first dimension of BSDF candidate `j`.
    fn bsdf(self, j: u32) -> u32 {
        j * Self::PER_CANDIDATE
    }

    /// The tile choice; the run start follows it.
    fn tile(self) -> u32 {
        self.bsdf(self.bsdf_candidates)
    }

    /// The first dimension of light candidate `i`.
    fn light(self, i: u32) -> u32 {
        self.tile() + 2 + i * Self::PER_CANDIDATE
    }
}

/// The initial reservoir of one domain; returns it and the rays traced (BSDF candidates).
/// Light candidates are uniform picks from `tile` when given (see [`super::light_tiles`]),
/// otherwise direct draws from `sampler` for the domain's point and normal: both have the
/// density `pmf · pdf_area`.
pub(crate) fn initial_reservoir(
    world: &World,
    sampler: &dyn LightSampler,
    tile: Option<&[PresampledLight]>,
    domain: &Domain,
    light_candidates: u32,
    bsdf_candidates: u32,
    rng: &mut impl Sampler,
) -> (DiReservoir, u64) {
    let dims = CandidateDims::new(bsdf_candidates);
    let m_l = light_candidates as f32;
    let m_b = bsdf_candidates as f32;
    let mut out = DiReservoir::default();
    let r = &mut out.reservoir;
    let mut target_y = 0.0f32;
    let mut rays = 0u64;
    rng.start_dimension(dims.tile() + 1);
    let ctx = LightContext::surface(domain.p, domain.ng);
    let run = tile.map(|t| (t, choose_run_start(t, rng)));
    for i in 0..light_candidates {
        rng.start_dimension(dims.light(i));
        let entry = match run {
            Some((tile, start)) => *run_entry(tile, start, i as usize),
            None => {
                let u_light = rng.next_selection();
                presample(world, sampler, ctx, u_light, rng.next_vec2())
            }
        };
        rng.start_dimension(dims.light(i) + 2);
        let u_select = rng.next_f32();
        let Some(point) = entry.point else {
            r.m += 1.0;
            continue;
        };
        let contribution = match &entry.emission {
            Some(emission) => domain.contribution_triangle(&point, emission),
            None => domain.contribution(world, &point),
        };
        let (p_hat, p_bsdf) = match contribution {
            Some(c) => {
                let p_bsdf = if bsdf_candidates > 0 {
                    domain.pdf_bsdf_area(world, &point, entry.emission.as_ref(), &c)
                } else {
                    0.0
                };
                (crate::integrators::domain::target_of(c.f), p_bsdf)
            }
            None => (0.0, 0.0),
        };
        // p_src in the point's own measure: pmf · pdf_area (area) or pmf · 1 (mass).
        let w = p_hat / (m_l * entry.p_src + m_b * p_bsdf);
        let sample = DiSample {
            point,
            emission: entry.emission,
        };
        if r.update(sample, w, u_select) {
            target_y = p_hat;
        }
    }
    if bsdf_candidates > 0 {
        let balance = Balance::new(sampler, domain, light_candidates, bsdf_candidates);
        for j in 0..bsdf_candidates {
            rng.start_dimension(dims.bsdf(j));
            let u_lobe = rng.next_f32();
            let u = rng.next_vec2();
            let u_select = rng.next_f32();
            let Some((point, emission, c)) =
                bsdf_candidate(world, domain, u_lobe, u, Stop::Covered, &mut rays)
            else {
                r.m += 1.0;
                continue;
            };
            let p_hat = crate::integrators::domain::target_of(c.f);
            let (light, bsdf) = balance.densities(world, domain, &point, emission.as_ref(), &c);
            let w = p_hat / (light + bsdf);
            if r.update(DiSample { point, emission }, w, u_select) {
                target_y = p_hat;
            }
        }
    }
    r.finalize(target_y);
    (out, rays)
}

/// Which surfaces stop a BSDF sample's ray.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Stop {
    /// Only fully covered ones: a BSDF candidate seen through a partly transparent surface
    /// would have a density the resampling weight cannot know (docs/restir.md §14).
    Covered,
    /// Any surface, partly covered ones with the probability of their coverage (as a shadow
    /// ray meets them): a BSDF sample at shading estimates the visible integrand directly.
    Any,
}

/// Samples the domain's BSDF and traces the direction: the light point it reaches, with its
/// emission and unshadowed integrand at the domain, `None` where that is zero or nothing emits.
/// The point is the emitter point the ray hits (stopped by the surfaces `stop` names), or the
/// environment's point in its direction when it escapes (docs/restir.md §15).
pub(crate) fn bsdf_candidate(
    world: &World,
    domain: &Domain,
    u_lobe: f32,
    u: Vec2,
    stop: Stop,
    rays: &mut u64,
) -> Option<(LightPoint, Option<TriangleEmission>, Contribution)> {
    let bs = domain.bsdf.sample(domain.wo, u_lobe, u)?;
    if !(bs.wi.dot(domain.ng) > 0.0 && bs.pdf_solid_angle > 0.0) {
        return None;
    }
    *rays += 1;
    let ray = Ray::new(
        offset_origin(domain.p, domain.ng, bs.wi),
        bs.wi,
        f32::INFINITY,
    );
    let hit = match stop {
        Stop::Covered => world.intersect_covered(&ray),
        Stop::Any => world.intersect(&ray),
    };
    let point = match hit {
        None => world.lights.environment_point(bs.wi)?,
        Some(hit) => {
            let light = world.lights.light_of_hit(hit.instance, hit.prim)?;
            world
                .lights
                .triangle_point(light, Vec2::new(hit.u, hit.v))?
        }
    };
    let emission = world.lights.emission(&world.scene, &point);
    let c = domain.contribution_of(world, &point, emission.as_ref())?;
    Some((point, emission, c))
}
