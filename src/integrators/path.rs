//! The reference integrator: a unidirectional path tracer with next-event estimation, MIS with
//! the power heuristic between light and BSDF sampling (Veach 1997, §9.2), and Russian roulette.
//! It is the ground truth every ReSTIR mode is judged against; `max_depth = 1` is direct
//! lighting only (the light seen by a camera ray's first hit, directly and by one bounce of
//! BSDF sampling that hits an emitter), as in pbrt.

use glam::Vec3;

use rayon::prelude::*;

use super::iteration::{Iterate, View, CAMERA_DIMENSION};
use crate::embree::{Hit, Ray};
use crate::film::{Film, FilmSample};
use crate::lights::{LightContext, LightPoint, LightSampler, LightSamplerKind};
use crate::materials::Bsdf;
use crate::sampling::sampler::Sampler;
use crate::sampling::warp::power_heuristic;
use crate::world::World;

/// Settings of the path tracer; the defaults are those of the [`Default`] impl.
#[derive(Clone, Debug, PartialEq)]
pub struct PathSettings {
    /// Longest path in bounces (1 = direct lighting only).
    pub max_depth: u32,
    /// How next-event estimation chooses a light.
    pub light_sampler: LightSamplerKind,
    /// Russian roulette starts after this many bounces.
    pub rr_start: u32,
}

impl Default for PathSettings {
    fn default() -> Self {
        PathSettings {
            max_depth: 8,
            // The light tree: at equal time it beat power selection by 4-5x in relMSE on the
            // many-light plaza (1k and 32k lights), 1.5-2x on the default scene and the other
            // many-light scenes, and lost up to 6% with one or two lights, though each path
            // sample costs up to 2x (README, "Light sampling").
            light_sampler: LightSamplerKind::Tree,
            rr_start: 3,
        }
    }
}

/// Dimensions of the sample drawn at each path vertex (docs/restir.md §12), from the vertex's
/// first ([`vertex_dimension`]): the light choice, the point on the light, the BSDF lobe, the
/// BSDF direction and Russian roulette, one dimension each.
pub(crate) mod vertex_dims {
    /// The light choice of next-event estimation; the point on the light follows it.
    pub const LIGHT_CHOICE: u32 = 0;
    /// The BSDF lobe; the direction within it follows.
    pub const BSDF_LOBE: u32 = 2;
    /// Russian roulette.
    pub const ROULETTE: u32 = 4;
    /// Dimensions per vertex.
    pub const COUNT: u32 = 5;
}

/// The first dimension of the draws at path vertex `depth` (1 = the camera ray's hit), after
/// the camera's: bounce 2's BSDF sample always takes the same dimensions.
pub(crate) fn vertex_dimension(depth: u32) -> u32 {
    debug_assert!(depth >= 1);
    CAMERA_DIMENSION + 1 + (depth - 1) * vertex_dims::COUNT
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

    /// The settings in use.
    pub fn settings(&self) -> &PathSettings {
        &self.settings
    }

    /// The light sampler of next-event estimation.
    pub(crate) fn light_sampler(&self) -> &dyn LightSampler {
        &*self.sampler
    }

    /// The radiance arriving along `ray` (a camera ray), estimated with one path.
    pub fn li(&self, camera_ray: Ray, rng: &mut impl Sampler) -> PathResult {
        let mut sample = FilmSample::new(Vec3::ZERO);
        let traced = self.trace(PathState::camera(camera_ray), rng, Some(&mut sample));
        sample.radiance = traced.radiance;
        sample.direct = traced.direct;
        sample.indirect = traced.indirect;
        PathResult {
            sample,
            rays: traced.rays,
        }
    }

    /// Continues a path from `state` to the maximum depth. Depths count from the camera: light
    /// reaching the camera path's first vertex directly (emission found at depth 0 or 1,
    /// next-event estimation at depth 1) is `direct`, the rest `indirect`. `first_hit` receives
    /// the first-hit AOVs when the state is a camera ray's.
    pub(crate) fn trace(
        &self,
        state: PathState,
        rng: &mut impl Sampler,
        mut first_hit: Option<&mut FilmSample>,
    ) -> Traced {
        let world = self.world;
        let scene = &world.scene;
        let mut out = Traced::default();
        let PathState {
            mut ray,
            mut depth,
            mut beta,
            mut prev_pdf_bsdf,
            mut prev_p,
            mut prev_n,
            hit: mut known_hit,
            mut count_emission,
        } = state;
        if depth > self.settings.max_depth {
            return out;
        }
        loop {
            let hit = match known_hit.take() {
                Some(hit) => hit,
                None => {
                    out.rays += 1;
                    let Some(hit) = world.intersect(&ray) else {
                        // The ray escapes: the environment's light along it.
                        if let Some(point) = world.lights.environment_point(ray.dir.normalize()) {
                            let le = world.lights.radiance(scene, &point, -point.p);
                            if le != Vec3::ZERO && count_emission {
                                let weight = self.emission_weight(
                                    depth,
                                    prev_pdf_bsdf,
                                    prev_p,
                                    prev_n,
                                    &point,
                                );
                                out.add(depth <= 1, beta * le * weight);
                            }
                        }
                        break;
                    };
                    hit
                }
            };
            let si = world.surface(&ray, &hit);
            let wo = -ray.dir.normalize();
            let material = &scene.materials[si.material as usize];
            if let Some(sample) = first_hit.take() {
                sample.depth = Some(hit.t * ray.dir.length());
                sample.normal = si.ns;
                sample.albedo = material.resolve(&scene.textures, &si.uvs).base_color;
            }

            // Emission seen by this ray.
            let counted = std::mem::replace(&mut count_emission, true);
            if let Some(light) = world
                .lights
                .light_of_hit(si.instance, si.prim)
                .filter(|_| counted)
            {
                if let Some(point) = world.lights.triangle_point(light, si.bary) {
                    let le = world.lights.radiance(scene, &point, wo);
                    if le != Vec3::ZERO {
                        let weight =
                            self.emission_weight(depth, prev_pdf_bsdf, prev_p, prev_n, &point);
                        out.add(depth <= 1, beta * le * weight);
                    }
                }
            }
            if depth >= self.settings.max_depth {
                break;
            }
            depth += 1;

            let params = material.resolve(&scene.textures, &si.uvs);
            let (ns, ng) = si.facing(wo);
            let bsdf = Bsdf::new(&params, ns);

            // Next-event estimation.
            let first_dimension = vertex_dimension(depth);
            rng.start_dimension(first_dimension + vertex_dims::LIGHT_CHOICE);
            let ctx = LightContext::surface(si.p, ng);
            if let Some(chosen) = self.sampler.sample(ctx, rng.next_selection()) {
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
                        out.rays += 1;
                        let unoccluded = world.light_visible(si.p, ng, &ls.point, ls.wi, ls.dist);
                        if unoccluded {
                            let pdf_light = chosen.pmf * ls.pdf_solid_angle;
                            let weight = if ls.is_delta {
                                1.0
                            } else {
                                power_heuristic(1, pdf_light, 1, bsdf.pdf_solid_angle(wo, wi))
                            };
                            out.add(depth == 1, beta * f * ls.li * (weight / pdf_light));
                        }
                    }
                }
            }

            // Continue the path by BSDF sampling.
            rng.start_dimension(first_dimension + vertex_dims::BSDF_LOBE);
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
            prev_n = Some(ng);
            ray = Ray::new(si.spawn_origin(bs.wi), bs.wi, f32::INFINITY);

            // Russian roulette on the throughput.
            if depth >= self.settings.rr_start {
                let q = (1.0 - beta.max_element()).max(0.05);
                rng.start_dimension(first_dimension + vertex_dims::ROULETTE);
                if rng.next_f32() < q {
                    break;
                }
                beta /= 1.0 - q;
            }
        }
        out
    }
}

impl PathTracer<'_> {
    /// The MIS weight of emission found by a ray at `depth` (an emitter hit, or the
    /// environment when it escapes), drawn by BSDF sampling with density `prev_pdf_bsdf` at
    /// `prev_p` (normal `prev_n`): 1 for a camera ray, else the power heuristic against
    /// next-event estimation's density of the same light point.
    fn emission_weight(
        &self,
        depth: u32,
        prev_pdf_bsdf: f32,
        prev_p: Vec3,
        prev_n: Option<Vec3>,
        point: &LightPoint,
    ) -> f32 {
        if depth == 0 {
            return 1.0;
        }
        let pdf_light = self.light_pdf(prev_p, prev_n, point);
        power_heuristic(1, prev_pdf_bsdf, 1, pdf_light)
    }

    /// The solid-angle density with which next-event estimation at `p` (normal `n`, the light
    /// sampler's context) draws the light point `point`.
    pub(crate) fn light_pdf(&self, p: Vec3, n: Option<Vec3>, point: &LightPoint) -> f32 {
        let lights = &self.world.lights;
        self.sampler.pmf(LightContext { p, n }, point.light)
            * lights.pdf_li_solid_angle(point.light, p, point)
    }
}

/// Where a path stands before it traces `ray`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PathState {
    /// The next ray.
    pub ray: Ray,
    /// Bounces before the vertex `ray` finds (0 for a camera ray).
    pub depth: u32,
    /// Path throughput up to the ray's origin.
    pub beta: Vec3,
    /// Solid-angle density of the direction sampling that produced `ray` (the MIS weight of the
    /// emission it hits); unused at depth 0.
    pub prev_pdf_bsdf: f32,
    /// Where `ray` left from.
    pub prev_p: Vec3,
    /// The normal of the surface `ray` left from, on the side it left through (with `prev_p`,
    /// the light sampler's context for the MIS weight of the emission it hits); `None` for a
    /// camera ray.
    pub prev_n: Option<Vec3>,
    /// The hit of `ray` when it has been traced already.
    pub hit: Option<Hit>,
    /// Whether emission found by `ray` counts (false where the caller weighs it itself; later
    /// vertices' always does).
    pub count_emission: bool,
}

impl PathState {
    /// A camera ray's path.
    pub fn camera(ray: Ray) -> Self {
        PathState {
            ray,
            depth: 0,
            beta: Vec3::ONE,
            prev_pdf_bsdf: 0.0,
            prev_p: ray.origin,
            prev_n: None,
            hit: None,
            count_emission: true,
        }
    }
}

/// What [`PathTracer::trace`] returns.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Traced {
    /// All the light the path carries (summed in path order).
    pub radiance: Vec3,
    /// The part of it that reached the camera path's first vertex directly.
    pub direct: Vec3,
    /// The rest: light that bounced at least once more.
    pub indirect: Vec3,
    /// Rays traced (closest-hit and shadow).
    pub rays: u64,
}

impl Traced {
    fn add(&mut self, direct: bool, l: Vec3) {
        self.radiance += l;
        if direct {
            self.direct += l;
        } else {
            self.indirect += l;
        }
    }
}

impl Iterate for PathTracer<'_> {
    /// One sample per pixel: each row is one task, each pixel its own sampler.
    fn iterate(&mut self, view: &View<'_>, iteration: u32, film: &mut Film) -> u64 {
        let tracer: &PathTracer = self;
        film.rows_mut()
            .map(|mut row| {
                let y = row.y();
                let mut row_rays = 0;
                for x in 0..row.width() {
                    let mut rng = view.pixel_sampler(x, y, iteration);
                    let ray = view.camera_ray(x, y, &mut rng);
                    let r = tracer.li(ray, &mut rng);
                    row_rays += r.rays;
                    row.add_sample(x, &r.sample);
                }
                row_rays
            })
            .sum()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::materials::Material;
    use crate::sampling::Rng;
    use crate::scene::{Instance, Mesh, Scene};
    use glam::{Affine3A, Vec4};

    /// A Lambertian material (specular 0 is exactly base_color/π) with an emission.
    pub(crate) fn lambert(rho: f32, emission: f32) -> Material {
        Material {
            name: "lambert".into(),
            base_color: Vec4::new(rho, rho, rho, 1.0),
            metallic: 0.0,
            roughness: 1.0,
            specular: 0.0,
            emissive: Vec3::splat(emission),
            ..Material::default()
        }
    }

    /// Two triangles of the quad `corner, corner+a, corner+a+b, corner+b` (front face along a×b).
    pub(crate) fn quad(mesh: &mut Mesh, corner: Vec3, a: Vec3, b: Vec3, material: u32) {
        let base = mesh.positions.len() as u32;
        mesh.positions
            .extend([corner, corner + a, corner + a + b, corner + b]);
        mesh.indices
            .extend([[base, base + 1, base + 2], [base, base + 2, base + 3]]);
        mesh.material_of_triangle.extend([material, material]);
    }

    pub(crate) fn one_instance(mesh: Mesh, materials: Vec<Material>) -> Scene {
        Scene {
            meshes: vec![mesh],
            instances: vec![Instance {
                mesh: 0,
                world_from_object: Affine3A::IDENTITY,
                name: "i".into(),
            }],
            materials,
            ..Scene::default()
        }
    }

    /// Mean and standard error of `n` one-path estimates (luminance-free: the green channel).
    pub(crate) fn estimate(tracer: &PathTracer, ray: Ray, n: u32, seed: u64) -> (f64, f64) {
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for i in 0..n {
            let mut rng = Rng::for_key(seed, &[i as u64]);
            let v = tracer.li(ray, &mut rng).sample.radiance.y as f64;
            s += v;
            s2 += v * v;
        }
        let mean = s / n as f64;
        let var = (s2 / n as f64 - mean * mean).max(0.0);
        (mean, (var / n as f64).sqrt())
    }

    /// View factor from a differential area to a parallel rectangle `a × b` at height `h` whose
    /// corner lies on the area's normal (Howell's catalogue, configuration B-3).
    pub(crate) fn view_factor_corner(a: f64, b: f64, h: f64) -> f64 {
        let (x, y) = (a / h, b / h);
        let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
        (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * std::f64::consts::PI)
    }

    /// View factor from a differential area at the origin (normal +z) to the rectangle
    /// `[x0, x1] × [y0, y1]` at height `h` parallel to it, by superposing corner configurations.
    pub(crate) fn view_factor_rect(x0: f64, x1: f64, y0: f64, y1: f64, h: f64) -> f64 {
        let g = |x: f64, y: f64| x.signum() * y.signum() * view_factor_corner(x.abs(), y.abs(), h);
        g(x1, y1) - g(x0, y1) - g(x1, y0) + g(x0, y0)
    }

    /// Diffuse floor (albedo ρ) under a parallel emissive square (radiance Le) facing it: the
    /// reflected radiance at the floor point under the square's centre is exactly ρ·Le·F, F the
    /// point-to-square view factor. Max depth 1 (direct light only), both light samplers.
    #[test]
    fn floor_under_square_matches_view_factor() {
        let (rho, le, side, h) = (0.7f32, 3.0f32, 1.0f32, 0.8f32);
        let mut mesh = Mesh::default();
        // Floor: big quad at z = 0 facing +z (material 0).
        quad(
            &mut mesh,
            Vec3::new(-5.0, -5.0, 0.0),
            Vec3::X * 10.0,
            Vec3::Y * 10.0,
            0,
        );
        // Emitter: square at z = h facing -z (a×b = Y×X = -Z), material 1.
        let c = Vec3::new(-0.5 * side, -0.5 * side, h);
        quad(&mut mesh, c, Vec3::Y * side, Vec3::X * side, 1);
        let scene = one_instance(mesh, vec![lambert(rho, 0.0), lambert(0.0, le)]);
        let world = World::new(scene).expect("world");
        let f = 4.0 * view_factor_corner(0.5 * side as f64, 0.5 * side as f64, h as f64);
        let expected = rho as f64 * le as f64 * f;
        for kind in LightSamplerKind::ALL {
            let tracer = PathTracer::new(
                &world,
                PathSettings {
                    max_depth: 1,
                    light_sampler: kind,
                    ..PathSettings::default()
                },
            );
            let ray = Ray::new(Vec3::new(0.0, 0.0, 0.5 * h), Vec3::NEG_Z, f32::INFINITY);
            let got = estimate(&tracer, ray, 400_000, 11);
            assert_agrees(&format!("{kind:?}, ρ·Le·F"), got, expected);
        }
    }

    /// Asserts that an estimate `(mean, standard error)` precise enough to expose a 1% bias at
    /// 4 σ agrees with `expected` at |z| < 4.
    pub(crate) fn assert_agrees(what: &str, (mean, se): (f64, f64), expected: f64) {
        assert!(
            se < 0.0025 * expected,
            "{what}: too noisy to catch 1%: se {se}, expected {expected}"
        );
        let z = (mean - expected) / se;
        assert!(
            z.abs() < 4.0,
            "{what}: expected {expected:.6}, got {mean:.6} ± {se:.6} (z = {z:.2})"
        );
    }

    /// The path tracer with Owen-scrambled Sobol' points converges to the one with independent
    /// numbers (the harness's reference): GI at max depth 3 with Russian roulette from bounce
    /// 2, lit by point, spot and directional lights, and by an emissive quad, RUNS runs of different seeds (different
    /// scrambles, so independent runs), z-tests over the frame and its quadrants at |z| <
    /// Z_LIMIT with the precision that exposes a 1% bias. Negative control: the same runs with
    /// a 1% bias fail.
    #[test]
    fn sobol_path_tracer_converges_to_the_independent_one() {
        use crate::integrators::convergence::{
            compare_runs, reference_along, settings_for, Layer, MAX_REL_SE,
        };
        use crate::integrators::render::{render, IntegratorSettings};
        use crate::sampling::sampler::SamplerKind;
        use rayon::prelude::*;
        const RUNS: u64 = 96;
        let path = PathSettings {
            max_depth: 3,
            rr_start: 2,
            ..PathSettings::default()
        };
        let scenes = [
            ("punctual lights", crate::scene::generate::punctual_lights()),
            ("Cornell box", crate::scene::generate::cornell_box()),
        ];
        for (name, scene) in scenes {
            let camera = scene.cameras[0].clone();
            let r = reference_along(
                scene.clone(),
                vec![camera],
                512,
                path.clone(),
                Layer::Radiance,
            );
            let runs: Vec<Vec<f64>> = (0..RUNS)
                .into_par_iter()
                .map(|seed| {
                    let integrator = IntegratorSettings::Path(path.clone());
                    let mut s = settings_for(&scene, integrator, 64, seed);
                    s.sampler = SamplerKind::Sobol;
                    let image = render(&r.world, &s, &mut |_| true).expect("render").image;
                    Layer::Radiance.luminance(&image)
                })
                .collect();
            let (worst, rel, failures) = compare_runs(&r, &runs, true, MAX_REL_SE);
            assert!(
                failures.is_empty(),
                "{name}: the Sobol' path tracer differs from the independent one (worst |z| \
                 {worst:.2}, frame {:+.3}%):\n{}",
                100.0 * rel,
                failures.join("\n")
            );
            let biased: Vec<Vec<f64>> = runs
                .iter()
                .map(|run| run.iter().map(|v| v * 1.01).collect())
                .collect();
            let (_, _, failures) = compare_runs(&r, &biased, true, MAX_REL_SE);
            assert!(
                !failures.is_empty(),
                "{name}: a 1% bias passed the comparison"
            );
        }
    }

    /// Images with the same seed are bit-identical for one and two threads, with either
    /// sampler.
    #[test]
    fn image_is_identical_for_one_and_two_threads() {
        use crate::integrators::convergence::settings_for;
        use crate::integrators::render::{render, IntegratorSettings};
        use crate::sampling::sampler::SamplerKind;
        let scene = crate::scene::generate::cornell_box();
        let world = World::new(scene.clone()).expect("world");
        for kind in SamplerKind::ALL {
            let image = |threads: usize| {
                let integrator = IntegratorSettings::Path(PathSettings::default());
                let mut s = settings_for(&scene, integrator, 3, 9);
                s.threads = threads;
                s.sampler = kind;
                let image = render(&world, &s, &mut |_| true).expect("render").image;
                let rgb = image.rgb().expect("rgb");
                rgb.iter()
                    .flatten()
                    .map(|v| v.to_bits())
                    .collect::<Vec<u32>>()
            };
            assert_eq!(
                image(1),
                image(2),
                "{kind}: images differ between 1 and 2 threads"
            );
        }
    }

    /// The path tracer choosing lights with the light tree converges to the one choosing by
    /// power at `max_depth` (the tree's context at every vertex, and at the MIS weight of
    /// emission found by BSDF sampling): the convergence harness's reference
    /// by power, as many runs and samples with the tree (independent seeds), z-tests over the
    /// frame and its quadrants with a relative standard error below 0.22% (a 1% bias is at
    /// least 4.5 σ away). `spp` samples per pixel in each of the reference's and the tree's runs.
    fn check_tree_converges_to_power(name: &str, scene: Scene, max_depth: u32, spp: u32) {
        use crate::integrators::convergence::{
            compare_runs, reference_along, settings_for, Layer, MAX_REL_SE, REF_RUNS,
        };
        use crate::integrators::render::{render, IntegratorSettings};
        let power = PathSettings {
            max_depth,
            light_sampler: LightSamplerKind::Power,
            ..PathSettings::default()
        };
        let tree = IntegratorSettings::Path(PathSettings {
            light_sampler: LightSamplerKind::Tree,
            ..power.clone()
        });
        let camera = scene.cameras[0].clone();
        let r = reference_along(scene, vec![camera], spp, power, Layer::Radiance);
        let runs: Vec<Vec<f64>> = (0..REF_RUNS)
            .map(|seed| {
                let s = settings_for(&r.scene_for_camera, tree.clone(), spp, 5000 + seed);
                let image = render(&r.world, &s, &mut |_| true).expect("render").image;
                Layer::Radiance.luminance(&image)
            })
            .collect();
        let (worst, rel, failures) = compare_runs(&r, &runs, true, MAX_REL_SE);
        println!(
            "{name}: tree against power, relative error {:+.3}%, worst |z| {worst:.2}",
            100.0 * rel
        );
        assert!(
            failures.is_empty(),
            "{name}: the path tracer with the light tree is biased:\n{}",
            failures.join("\n")
        );
    }

    #[test]
    fn tree_converges_to_power_with_many_lights() {
        // The Cornell box with its light cut into 2048 emitters of two radiances.
        check_tree_converges_to_power(
            "2048 lights",
            crate::integrators::restir_di::tests::cornell_box_with_split_light(5),
            2,
            crate::integrators::convergence::REF_SPP / 4,
        );
    }

    #[test]
    fn tree_converges_to_power_with_punctual_lights() {
        check_tree_converges_to_power(
            "punctual_lights",
            crate::scene::generate::punctual_lights(),
            2,
            crate::integrators::convergence::REF_SPP / 2,
        );
    }

    /// Furnace: inside a closed box whose walls all emit Le and reflect ρ (Lambertian), the
    /// radiance along any ray with max depth D is Le · Σ_{k=0..D} ρ^k (Russian roulette on).
    #[test]
    fn furnace_box_sums_the_neumann_series() {
        let (rho, le) = (0.6f32, 0.5f32);
        let mut mesh = Mesh::default();
        let (x, y, z) = (Vec3::X * 2.0, Vec3::Y * 2.0, Vec3::Z * 2.0);
        let o = Vec3::splat(-1.0);
        // Six faces, each wound so its front face points into the box.
        quad(&mut mesh, o, x, y, 0); // z = -1, normal +z
        quad(&mut mesh, o + z, y, x, 0); // z = +1, normal -z
        quad(&mut mesh, o, z, x, 0); // y = -1, normal +y
        quad(&mut mesh, o + y, x, z, 0); // y = +1, normal -y
        quad(&mut mesh, o, y, z, 0); // x = -1, normal +x
        quad(&mut mesh, o + x, z, y, 0); // x = +1, normal -x
        let scene = one_instance(mesh, vec![lambert(rho, le)]);
        let world = World::new(scene).expect("world");
        for depth in [1u32, 5, 40] {
            let tracer = PathTracer::new(
                &world,
                PathSettings {
                    max_depth: depth,
                    ..PathSettings::default()
                },
            );
            let expected: f64 = (0..=depth)
                .map(|k| le as f64 * (rho as f64).powi(k as i32))
                .sum();
            let ray = Ray::new(
                Vec3::new(0.1, -0.2, 0.05),
                Vec3::new(0.3, 0.5, -0.8).normalize(),
                f32::INFINITY,
            );
            let (mean, se) = estimate(&tracer, ray, 200_000, 5 + depth as u64);
            assert!(se < 0.0025 * expected, "too noisy: se {se}");
            let z = (mean - expected) / se;
            assert!(
                z.abs() < 4.0,
                "max depth {depth}: expected {expected:.6}, got {mean:.6} ± {se:.6} (z = {z:.2})"
            );
        }
    }
}
