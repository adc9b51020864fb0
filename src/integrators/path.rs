//! The reference integrator: a unidirectional path tracer with next-event estimation, MIS with
//! the power heuristic between light and BSDF sampling (Veach 1997, §9.2), and Russian roulette.
//! It is the ground truth every ReSTIR mode is judged against; `max_depth = 1` is direct
//! lighting only (the light seen by a camera ray's first hit, directly and by one bounce of
//! BSDF sampling that hits an emitter), as in pbrt.

use glam::Vec3;

use crate::embree::Ray;
use crate::film::FilmSample;
use crate::lights::{LightSampler, LightSamplerKind};
use crate::materials::Bsdf;
use crate::sampling::warp::power_heuristic;
use crate::sampling::Rng;
use crate::world::World;

/// Settings of the path tracer.
#[derive(Clone, Debug, PartialEq)]
pub struct PathSettings {
    /// Longest path in bounces (1 = direct lighting only). Default 8.
    pub max_depth: u32,
    /// How next-event estimation chooses a light. Default power-proportional.
    pub light_sampler: LightSamplerKind,
    /// Russian roulette starts after this many bounces. Default 3.
    pub rr_start: u32,
}

impl Default for PathSettings {
    fn default() -> Self {
        PathSettings {
            max_depth: 8,
            light_sampler: LightSamplerKind::Power,
            rr_start: 3,
        }
    }
}

/// A path tracer over one [`World`].
pub struct PathTracer<'w> {
    world: &'w World,
    settings: PathSettings,
    sampler: Box<dyn LightSampler>,
}

/// What one camera path returns: the film sample and the rays it traced.
#[derive(Clone, Copy, Debug)]
pub struct PathResult {
    /// Radiance and first-hit AOVs.
    pub sample: FilmSample,
    /// Rays traced (closest-hit and shadow).
    pub rays: u64,
}

impl<'w> PathTracer<'w> {
    /// Prepares the light sampler.
    pub fn new(world: &'w World, settings: PathSettings) -> Self {
        let sampler = settings.light_sampler.build(&world.scene, &world.lights);
        PathTracer {
            world,
            settings,
            sampler,
        }
    }

    /// The radiance arriving along `ray` (a camera ray), estimated with one path.
    pub fn li(&self, camera_ray: Ray, rng: &mut Rng) -> PathResult {
        let world = self.world;
        let scene = &world.scene;
        let mut sample = FilmSample::new(Vec3::ZERO);
        let mut rays = 0u64;
        let mut l = Vec3::ZERO;
        let mut beta = Vec3::ONE;
        let mut ray = camera_ray;
        // Solid-angle pdf of the BSDF sample that produced `ray` and where it left from.
        let mut prev_pdf_bsdf = 0.0f32;
        let mut prev_p = ray.origin;
        let mut depth = 0u32;
        loop {
            rays += 1;
            let Some(hit) = world.intersect(&ray) else {
                break;
            };
            let si = world.surface(&ray, &hit);
            let wo = -ray.dir.normalize();
            let material = &scene.materials[si.material as usize];
            if depth == 0 {
                sample.depth = Some(hit.t * ray.dir.length());
                sample.normal = si.ns;
                sample.albedo = material.resolve(&scene.textures, &si.uvs).base_color;
            }

            // Emission seen by this ray.
            if let Some(light) = world.lights.light_of_hit(si.instance, si.prim) {
                if let Some(point) = world.lights.triangle_point(light, si.bary) {
                    let le = world.lights.radiance(scene, &point, wo);
                    if le != Vec3::ZERO {
                        let weight = if depth == 0 {
                            1.0
                        } else {
                            let pdf_light = self.sampler.pmf(light)
                                * world.lights.pdf_li_solid_angle(light, prev_p, &point);
                            power_heuristic(1, prev_pdf_bsdf, 1, pdf_light)
                        };
                        l += beta * le * weight;
                    }
                }
            }
            if depth == self.settings.max_depth {
                break;
            }
            depth += 1;

            let params = material.resolve(&scene.textures, &si.uvs);
            let (ns, ng) = si.facing(wo);
            let bsdf = Bsdf::new(&params, ns);

            // Next-event estimation.
            if let Some(chosen) = self.sampler.sample(rng.next_f32()) {
                let u = rng.next_vec2();
                if let Some(ls) = world.lights.sample_li(scene, chosen.light, si.p, u) {
                    let wi = ls.wi;
                    let cos = wi.dot(ns).abs();
                    let f = if wi.dot(ng) > 0.0 {
                        bsdf.eval(wo, wi) * cos
                    } else {
                        Vec3::ZERO
                    };
                    if f != Vec3::ZERO {
                        rays += 1;
                        let unoccluded = world.light_visible(si.p, ng, &ls.point, ls.wi, ls.dist);
                        if unoccluded {
                            let pdf_light = chosen.pmf * ls.pdf_solid_angle;
                            let weight = if ls.is_delta {
                                1.0
                            } else {
                                power_heuristic(1, pdf_light, 1, bsdf.pdf_solid_angle(wo, wi))
                            };
                            l += beta * f * ls.li * (weight / pdf_light);
                        }
                    }
                }
            }

            // Continue the path by BSDF sampling.
            let u_lobe = rng.next_f32();
            let u = rng.next_vec2();
            let Some(bs) = bsdf.sample(wo, u_lobe, u) else {
                break;
            };
            if bs.wi.dot(ng) <= 0.0 || bs.pdf_solid_angle <= 0.0 {
                break;
            }
            beta *= bs.f * (bs.wi.dot(ns).abs() / bs.pdf_solid_angle);
            if !beta.is_finite() || beta == Vec3::ZERO {
                break;
            }
            prev_pdf_bsdf = bs.pdf_solid_angle;
            prev_p = si.p;
            ray = Ray::new(si.spawn_origin(bs.wi), bs.wi, f32::INFINITY);

            // Russian roulette on the throughput.
            if depth >= self.settings.rr_start {
                let q = (1.0 - beta.max_element()).max(0.05);
                if rng.next_f32() < q {
                    break;
                }
                beta /= 1.0 - q;
            }
        }
        sample.radiance = l;
        PathResult { sample, rays }
    }
}
