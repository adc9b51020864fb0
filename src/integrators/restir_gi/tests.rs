//! ReSTIR GI: its Jacobian against finite differences, its MIS weights, its convergence to the
//! path tracer's indirect light (with the harness of [`crate::integrators::convergence`] on the
//! `indirect` layer, which both integrators fill with the light of paths of two or more
//! bounces), the furnace, and determinism.

use glam::{Affine3A, Vec3};
use rayon::prelude::*;

use super::shift::{same_domain, GiShift, JacobianFault};
use super::*;
use crate::film::{AovSet, Film};
use crate::integrators::convergence::{
    self, compare_runs, settings_for, Layer, Reference, REF_SPP, Z_LIMIT,
};
use crate::integrators::domain;
use crate::integrators::iteration::{Iterate, View};
use crate::integrators::render::{render, IntegratorSettings, RestirSettings};
use crate::integrators::restir::Restir;
use crate::integrators::reuse::mis::{
    holding_half_seen, random_picks, record_case, MisFault, UnitSumTally,
};
use crate::integrators::reuse::BiasCorrection;
use crate::integrators::{PathSettings, RestirDiSettings};
use crate::materials::SurfaceParams;
use crate::sampling::sampler::{Sampler, SamplerKind};
use crate::sampling::warp::power_heuristic;
use crate::sampling::Rng;
use crate::scene::{generate, Camera, Scene};

/// The maximum depth of most tests: a sample point's next-event estimate, the continued path's
/// emission and one more bounce's.
const DEPTH: u32 = 3;
/// Independent runs per configuration.
const RUNS: u64 = 3072;
/// Iterations of each run.
const ITERATIONS: u32 = 4;
/// The relative standard error the unbiased modes must reach on the indirect layer.
const MAX_REL_SE: f64 = 0.0022;

fn lambert_sample(p: Vec3, n: Vec3) -> GiSample {
    GiSample {
        p,
        ng: n,
        ns: n,
        surface: SurfaceParams {
            base_color: Vec3::splat(0.5),
            opacity: 1.0,
            metallic: 0.0,
            roughness: 1.0,
            specular: 0.0,
            specular_color: Vec3::ONE,
        },
        outgoing: Outgoing::Reconnectable {
            light: None,
            path: BsdfPath {
                wi: n,
                le: Vec3::ZERO,
                pdf_light: 0.0,
                rest: Vec3::ONE,
            },
        },
    }
}

/// The solid angle of the small spherical triangle of unit directions `a, b, c`.
fn solid_angle(a: glam::DVec3, b: glam::DVec3, c: glam::DVec3) -> f64 {
    // Van Oosterom & Strackee.
    let num = a.dot(b.cross(c)).abs();
    let den = 1.0 + a.dot(b) + b.dot(c) + c.dot(a);
    2.0 * num.atan2(den)
}

#[test]
fn jacobian_matches_finite_difference_solid_angles() {
    // A small cone of directions from `from` around x_s hits a patch of x_s's plane; the
    // directions from `to` toward that patch subtend a solid angle whose ratio to the first is
    // the Jacobian of the reconnection.
    let world = crate::world::World::new(generate::cornell_box()).expect("world");
    let shift = GiShift::new(&world);
    let mut wrong = GiShift::new(&world);
    wrong.fault = JacobianFault::SwappedDistances;
    let (mut checked, mut caught) = (0, 0);
    let mut rng = Rng::new(3, 9);
    for _ in 0..200 {
        let n = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5).normalize();
        let xs = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0;
        let y = lambert_sample(xs, n);
        let offset = |rng: &mut Rng| {
            let d = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5).normalize();
            xs + (if d.dot(n) < 0.0 { -d } else { d }) * (0.3 + 3.0 * rng.next_f32())
        };
        let (from, to) = (offset(&mut rng), offset(&mut rng));
        let j = shift.jacobian(&y, from, to) as f64;
        let (xs, n, from, to) = (xs.as_dvec3(), n.as_dvec3(), from.as_dvec3(), to.as_dvec3());
        let w = (xs - from).normalize();
        let t1 = w.any_orthonormal_vector();
        let t2 = w.cross(t1);
        // A small triangle of directions centred on w (second-order accurate).
        let eps = 1e-4;
        let dirs = [0.0f64, 1.0, 2.0].map(|k| {
            let a = k * std::f64::consts::TAU / 3.0;
            (w + eps * (a.cos() * t1 + a.sin() * t2)).normalize()
        });
        // Where each direction from `from` meets the plane of x_s.
        let hits = dirs.map(|d| from + d * ((xs - from).dot(n) / d.dot(n)));
        let from_to = hits.map(|h| (h - to).normalize());
        let ratio = solid_angle(from_to[0], from_to[1], from_to[2])
            / solid_angle(dirs[0], dirs[1], dirs[2]);
        let cos_min = w.dot(n).abs().min((xs - to).normalize().dot(n).abs());
        if cos_min < 0.05 {
            continue; // grazing: the finite difference is inaccurate
        }
        assert!(
            (ratio - j).abs() < 1e-4 * j,
            "Jacobian {j:.6} but the solid angles' ratio is {ratio:.6}"
        );
        // The negative control: the squared distances swapped are far off.
        let w = wrong.jacobian(&y, from.as_vec3(), to.as_vec3()) as f64;
        checked += 1;
        caught += usize::from((ratio - w).abs() > 1e-2 * ratio);
    }
    assert!(checked > 150, "only {checked} cases");
    assert!(
        caught > checked * 9 / 10,
        "swapped distances caught in {caught} of {checked}"
    );
}

/// A view for the streams of a test's glossy paths: only its seed and sampler matter.
fn stream_view(camera: &Camera, seed: u64, sampler: SamplerKind) -> View<'_> {
    View {
        width: 1,
        height: 1,
        seed,
        camera,
        sampler,
    }
}

/// `(worst |Σ m_i − 1|, cases off by more than 1e-4, cases checked)` of GI's MIS weights on
/// random sets of real domains of `scene` holding real GI samples.
fn weight_sums(scene: Scene, mode: BiasCorrection) -> (f32, usize, usize) {
    let world = crate::world::World::new(scene).expect("world");
    let domains = domain::test_domains(&world);
    let settings = RestirGiSettings {
        max_depth: DEPTH,
        bias_correction: mode,
        ..RestirGiSettings::default()
    };
    let tracer = crate::integrators::PathTracer::new(&world, settings.path_settings());
    let technique = GiShift::new(&world);
    let params = settings.reuse_params();
    let mut rng = Rng::new(2021, 7);
    let mut tally = UnitSumTally::default();
    for case in 0..3_000 {
        let picked = random_picks(&domains, &mut rng);
        let glossy = initial::GlossyPaths {
            count: settings.glossy_paths,
            view: stream_view(&world.scene.cameras[0], 2021, SamplerKind::Independent),
            pixel: case,
            iteration: 0,
        };
        let (r0, _) = initial::initial_reservoir(&world, &tracer, picked[0], &mut rng, &glossy);
        let Some(sample) = r0.sample().filter(|_| r0.is_usable()) else {
            continue;
        };
        // A fixed sample point is only ever its own domain's: the inputs of other domains hold
        // nothing.
        let reservoirs: Vec<GiReservoir> = picked
            .iter()
            .enumerate()
            .map(|(i, d)| {
                if i > 0 && !sample.is_reconnectable() && !same_domain(picked[0], d) {
                    let mut r = GiReservoir::default();
                    r.reservoir.m = 1.0;
                    return r;
                }
                holding_half_seen(&technique, sample, picked[0], d, &mut rng)
            })
            .collect();
        record_case(
            &technique,
            &picked,
            &reservoirs,
            &params,
            &mut rng,
            &mut tally,
        );
    }
    (tally.worst, tally.off, tally.checked)
}

/// The glossy scene with its metal floor polished (roughness 0.12, GGX α 0.0144, below
/// [`FIXED_MAX_ALPHA`](super::sample::FIXED_MAX_ALPHA)): sample points on it are fixed.
fn polished_floor() -> Scene {
    let mut scene = generate::glossy();
    let floor = scene
        .materials
        .iter_mut()
        .find(|m| m.metallic == 1.0)
        .expect("the glossy scene's metal floor");
    floor.roughness = 0.12;
    scene
}

#[test]
fn gi_weights_sum_to_one_over_the_supporting_domains() {
    for (name, scene) in [
        ("cornell_box", generate::cornell_box as fn() -> Scene),
        ("glossy", generate::glossy),
        ("polished_floor", polished_floor),
    ] {
        for mode in [BiasCorrection::Talbot, BiasCorrection::Pairwise] {
            let (worst, off, checked) = weight_sums(scene(), mode);
            assert!(checked > 500, "{name}: only {checked} cases");
            assert!(
                off == 0,
                "{name}, {mode}: Σ m_i ≠ 1 in {off} of {checked} cases (worst {worst:.2e})"
            );
        }
        // The negative control: 1/M weighs domains that cannot produce the sample.
        let (worst, off, checked) = weight_sums(scene(), BiasCorrection::None);
        assert!(
            off > checked / 20,
            "{name}, 1/M: expected Σ m_i ≠ 1 in many cases, got {off} of {checked} \
             (worst {worst:.2e})"
        );
    }
}

/// DI settings that cost little (the tests compare the indirect layer only).
fn cheap_di() -> RestirDiSettings {
    RestirDiSettings {
        candidates: 4,
        bsdf_candidates: 0,
        glossy_bsdf_candidates: 0,
        temporal: false,
        spatial_samples: 0,
        ..RestirDiSettings::default()
    }
}

/// The path tracer's `layer` at `depth`, with `spp` samples per reference run.
fn reference(scene: Scene, depth: u32, layer: Layer, spp: u32) -> Reference {
    let camera = scene.cameras[0].clone();
    let path = PathSettings {
        max_depth: depth,
        ..PathSettings::default()
    };
    convergence::reference_along(scene, vec![camera], spp, path, layer)
}

/// Per-pixel luminance of the reference's layer of the mean image of `runs` runs of `gi`.
fn gi_runs(
    r: &Reference,
    gi: &RestirGiSettings,
    runs: u64,
    fault: MisFault,
    jacobian: JacobianFault,
) -> Vec<Vec<f64>> {
    (0..runs)
        .into_par_iter()
        .map(|seed| {
            let integrator = IntegratorSettings::Restir(RestirSettings {
                di: cheap_di(),
                gi: gi.clone(),
            });
            let mut s = settings_for(&r.scene_for_camera, integrator, ITERATIONS, seed);
            s.aovs = r.layer.aovs();
            let mut restir =
                Restir::new(&r.world, cheap_di(), Some(gi.clone())).expect("valid settings");
            let g = restir.gi_mut().expect("GI");
            g.set_fault(fault);
            g.set_jacobian_fault(jacobian);
            let mut film = Film::new(s.width, s.height, s.aovs).expect("film");
            for i in 0..ITERATIONS {
                let view = View {
                    camera: &r.cameras[i as usize % r.cameras.len()],
                    ..s.view()
                };
                restir.iterate(&view, i, &mut film);
            }
            r.layer.luminance(&film.image())
        })
        .collect()
}

/// Compares `runs` runs of `gi` with the reference; returns the worst |z|, the relative error
/// and failures.
fn compare(
    r: &Reference,
    gi: &RestirGiSettings,
    runs: u64,
    jacobian: JacobianFault,
) -> (f64, f64, Vec<String>) {
    let runs = gi_runs(r, gi, runs, MisFault::None, jacobian);
    let checked = gi.bias_correction != BiasCorrection::None && jacobian == JacobianFault::None;
    compare_runs(r, &runs, checked, MAX_REL_SE)
}

/// An unbiased configuration: `mode`, with temporal reuse or not, and with `spatial`
/// neighbours (0: none) over `passes` passes, in a 3-pixel disk so that they land on the small
/// image.
fn config(
    mode: BiasCorrection,
    temporal: bool,
    spatial: u32,
    passes: u32,
) -> (String, RestirGiSettings) {
    let reuse = match (temporal, spatial) {
        (true, 0) => "temporal only".to_string(),
        (false, k) => format!("spatial only, {k} neighbours, {passes} passes"),
        (true, k) => format!("temporal and spatial, {k} neighbours, {passes} passes"),
    };
    let gi = RestirGiSettings {
        max_depth: DEPTH,
        radius: 3.0,
        bias_correction: mode,
        temporal,
        spatial_samples: spatial,
        spatial_passes: passes,
        ..RestirGiSettings::default()
    };
    (format!("{mode}, {reuse}"), gi)
}

/// How much a scene's test samples: its maximum depth, the layer compared, and the multiples of
/// RUNS and REF_SPP that reach the required precision there.
#[derive(Clone, Copy)]
struct Budget {
    depth: u32,
    layer: Layer,
    runs: u64,
    ref_spp: u32,
}

impl Budget {
    /// Depth and layer at the base number of runs and reference samples.
    fn at(depth: u32, layer: Layer) -> Self {
        Budget {
            depth,
            layer,
            runs: RUNS,
            ref_spp: REF_SPP,
        }
    }
}

/// Checks each of `configs` on `scene` within `budget`; `measure_none` also measures the 1/M
/// mode's bias.
fn check_scene(
    name: &str,
    scene: Scene,
    budget: Budget,
    configs: Vec<(String, RestirGiSettings)>,
    measure_none: bool,
) {
    let depth = budget.depth;
    let r = reference(scene, depth, budget.layer, budget.ref_spp);
    let mut failures = Vec::new();
    for (label, mut gi) in configs {
        gi.max_depth = depth;
        let (worst, rel, f) = compare(&r, &gi, budget.runs, JacobianFault::None);
        println!(
            "{name} / {label}: relative error {:+.3}%, worst |z| {worst:.2}",
            100.0 * rel
        );
        failures.extend(f.into_iter().map(|f| format!("{name} / {label}: {f}")));
    }
    if measure_none {
        let (_, mut none) = config(BiasCorrection::None, true, 5, 1);
        none.max_depth = depth;
        let (worst, rel, _) = compare(&r, &none, budget.runs, JacobianFault::None);
        println!(
            "{name} / none (1/M, biased): relative error {:+.3}%, worst |z| {worst:.2}",
            100.0 * rel
        );
    }
    assert!(
        failures.is_empty(),
        "ReSTIR GI is biased:\n{}",
        failures.join("\n")
    );
}

use BiasCorrection::{Pairwise, Talbot};

#[test]
fn gi_converges_to_the_path_tracer_with_hard_shadows() {
    let configs = vec![
        config(Talbot, true, 5, 1),
        config(Pairwise, true, 5, 1),
        config(Pairwise, false, 8, 2),
        config(Pairwise, true, 0, 0),
    ];
    let budget = Budget::at(DEPTH, Layer::Indirect);
    check_scene(
        "cornell_box",
        generate::cornell_box(),
        budget,
        configs,
        true,
    );
}

/// The z-test of a scene whose indirect light is mostly reflected by a metal floor: depth 2 (the
/// sample points' next-event estimates and the emission their paths find) and ten times the
/// runs, as such light is the noisiest indirect light of the test scenes, for the path tracer
/// too (relative variance ≈ 55 per path), under `configs`.
fn check_metal_floor(name: &str, scene: Scene, configs: Vec<(String, RestirGiSettings)>) {
    let budget = Budget {
        runs: 10 * RUNS,
        // 6x left the polished floor's comparison at a relative standard error of 0.224%, above
        // the 0.22% the harness requires.
        ref_spp: 9 * REF_SPP,
        ..Budget::at(2, Layer::Indirect)
    };
    check_scene(name, scene, budget, configs, false);
}

#[test]
fn gi_converges_to_the_path_tracer_on_glossy_surfaces() {
    // The floor (α 0.09) is reconnected: both unbiased modes, since their weights read the
    // continuations' densities differently (docs/restir.md §11).
    check_metal_floor(
        "glossy",
        generate::glossy(),
        vec![config(Pairwise, true, 5, 1), config(Talbot, true, 5, 1)],
    );
}

#[test]
fn gi_converges_to_the_path_tracer_with_fixed_sample_points() {
    // The glossy scene's floor polished below the fixed threshold: its sample points are
    // path-traced, split and never shifted, and the reuse around them must leave the mean
    // alone.
    check_metal_floor(
        "polished_floor",
        polished_floor(),
        vec![config(Pairwise, true, 5, 1)],
    );
}

#[test]
fn gi_converges_to_the_path_tracer_with_a_textured_emitter() {
    // Nothing there bounces light twice (its indirect layer is zero in both integrators), so
    // the whole image is compared: DI's light and GI's zero together.
    let configs = vec![config(Pairwise, true, 5, 1)];
    let budget = Budget::at(DEPTH, Layer::Radiance);
    check_scene(
        "textured_emitter",
        generate::textured_emitter(),
        budget,
        configs,
        false,
    );
}

#[test]
fn gi_converges_to_the_path_tracer_with_punctual_lights() {
    // Depth 2 and eight times the runs, as for the glossy scene: spot lights close to the walls
    // make sharp, bright patches that the sample points find rarely.
    let configs = vec![config(Talbot, true, 5, 1)];
    let budget = Budget {
        runs: 8 * RUNS,
        ref_spp: 4 * REF_SPP,
        ..Budget::at(2, Layer::Indirect)
    };
    check_scene(
        "punctual_lights",
        generate::punctual_lights(),
        budget,
        configs,
        false,
    );
}

#[test]
fn gi_converges_with_a_moving_camera_and_a_binding_m_cap() {
    // The camera alternates between two poses, so temporal reuse reprojects onto the previous
    // iteration's primary hits (reconnections with Jacobians ≠ 1 every iteration) and rejects
    // disoccluded pixels; an M cap of 1 binds from the second iteration on.
    let scene = generate::cornell_box();
    let base = scene.cameras[0].clone();
    let cameras = vec![base.clone(), convergence::moved(&base, &scene)];
    let path = PathSettings {
        max_depth: DEPTH,
        ..PathSettings::default()
    };
    let r = convergence::reference_along(scene, cameras, REF_SPP / 2, path, Layer::Indirect);
    let (label, mut gi) = config(Pairwise, true, 5, 1);
    gi.m_cap = 1.0;
    let (worst, rel, failures) = compare(&r, &gi, RUNS, JacobianFault::None);
    println!(
        "moving camera, {label}, M cap 1: relative error {:+.3}%, worst |z| {worst:.2}",
        100.0 * rel
    );
    assert!(
        failures.is_empty(),
        "ReSTIR GI is biased:\n{}",
        failures.join("\n")
    );
}

#[test]
fn a_wrong_jacobian_is_caught() {
    // Squared distances swapped in the reconnection Jacobian: the unbiased modes become biased,
    // and the test sees it.
    let r = reference(generate::cornell_box(), DEPTH, Layer::Indirect, REF_SPP);
    for mode in [BiasCorrection::Talbot, BiasCorrection::Pairwise] {
        let gi = RestirGiSettings {
            max_depth: DEPTH,
            bias_correction: mode,
            temporal: false,
            radius: 3.0,
            spatial_samples: 8,
            ..RestirGiSettings::default()
        };
        let (worst, rel, _) = compare(&r, &gi, RUNS / 4, JacobianFault::SwappedDistances);
        println!(
            "{mode} with swapped distances: relative error {:+.3}%, worst |z| {worst:.2}",
            100.0 * rel
        );
        assert!(
            worst >= Z_LIMIT,
            "{mode}: a wrong Jacobian was not caught (worst |z| {worst:.2}, relative error \
             {:+.3}%)",
            100.0 * rel
        );
    }
}

/// A closed cube whose six walls all emit `le` and reflect `rho` (Lambertian), seen from inside.
fn furnace(rho: f32, le: f32) -> Scene {
    use crate::integrators::path::tests::{lambert, one_instance, quad};
    use crate::scene::Mesh;
    let mut mesh = Mesh::default();
    let (x, y, z) = (Vec3::X * 2.0, Vec3::Y * 2.0, Vec3::Z * 2.0);
    let o = Vec3::splat(-1.0);
    quad(&mut mesh, o, x, y, 0);
    quad(&mut mesh, o + z, y, x, 0);
    quad(&mut mesh, o, z, x, 0);
    quad(&mut mesh, o + y, x, z, 0);
    quad(&mut mesh, o, y, z, 0);
    quad(&mut mesh, o + x, z, y, 0);
    let mut scene = one_instance(mesh, vec![lambert(rho, le)]);
    scene.cameras.push(Camera {
        name: "inside".into(),
        world_from_camera: Affine3A::from_translation(Vec3::new(0.1, -0.2, 0.6)),
        yfov: 1.2,
    });
    scene
}

#[test]
fn furnace_matches_its_closed_form() {
    // Every wall emits Le and reflects ρ: the radiance along any ray is Le · Σ_{k=0..D} ρ^k.
    let (rho, le) = (0.6f32, 0.5f32);
    let scene = furnace(rho, le);
    let world = crate::world::World::new(scene.clone()).expect("world");
    for depth in [2u32, 6] {
        let expected: f64 = (0..=depth)
            .map(|k| le as f64 * (rho as f64).powi(k as i32))
            .sum();
        let gi = RestirGiSettings {
            max_depth: depth,
            radius: 3.0,
            ..RestirGiSettings::default()
        };
        let integrator = IntegratorSettings::Restir(RestirSettings {
            di: RestirDiSettings::default(),
            gi,
        });
        let (mean, se) = convergence::frame_means(&world, &scene, integrator, ITERATIONS, 64);
        assert!(se < 0.0025 * expected, "too noisy: se {se}");
        let z = (mean - expected) / se;
        assert!(
            z.abs() < Z_LIMIT,
            "max depth {depth}: expected {expected:.6}, got {mean:.6} ± {se:.6} (z = {z:.2})"
        );
    }
}

#[test]
fn restir_image_is_identical_for_one_and_two_threads() {
    let scene = generate::cornell_box();
    let world = crate::world::World::new(scene.clone()).expect("world");
    // Power (DI's default) and the light tree (GI's), whose masses depend on the shading points
    // (DI's candidates and the path tracer's NEE inside GI).
    for light_sampler in [
        crate::lights::LightSamplerKind::Power,
        crate::lights::LightSamplerKind::Tree,
    ] {
        let image = |threads: usize| {
            let defaults = RestirSettings::default();
            let integrator = IntegratorSettings::Restir(RestirSettings {
                di: defaults.di.with_light_sampler(light_sampler),
                gi: crate::integrators::RestirGiSettings {
                    light_sampler,
                    ..defaults.gi
                },
            });
            let mut s = settings_for(&scene, integrator, 3, 7);
            s.threads = threads;
            // Several bands of the reuse passes' tiles, and partial ones at the edges.
            (s.width, s.height) = (50, 40);
            s.aovs = AovSet::ALL;
            render(&world, &s, &mut |_| true).expect("render").image
        };
        let (one, two) = (image(1), image(2));
        for (a, b) in one.channels().iter().zip(two.channels()) {
            assert_eq!(a.name, b.name);
            assert!(
                a.data
                    .iter()
                    .zip(&b.data)
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "{light_sampler}: channel {} differs between 1 and 2 threads",
                a.name
            );
        }
    }
}

#[test]
fn restir_at_max_depth_1_is_restir_di() {
    // No indirect light at max depth 1: GI adds nothing and draws no random number that DI
    // uses, so the image is DI's, bit for bit.
    let scene = generate::cornell_box();
    let world = crate::world::World::new(scene.clone()).expect("world");
    let image = |integrator: IntegratorSettings| {
        let s = settings_for(&scene, integrator, 3, 4);
        render(&world, &s, &mut |_| true).expect("render").image
    };
    let di = image(IntegratorSettings::RestirDi(RestirDiSettings::default()));
    let restir = image(IntegratorSettings::Restir(RestirSettings {
        di: RestirDiSettings::default(),
        gi: RestirGiSettings {
            max_depth: 1,
            ..RestirGiSettings::default()
        },
    }));
    let bits = |i: &crate::film::Image| -> Vec<u32> {
        i.rgb()
            .expect("rgb")
            .iter()
            .flatten()
            .map(|v| v.to_bits())
            .collect()
    };
    assert_eq!(bits(&di), bits(&restir));
    let zero = RestirGiSettings {
        max_depth: 0,
        ..RestirGiSettings::default()
    };
    assert!(zero.validate().is_err());
}

/// Indirect light under a diffuse BLEND occluder (opacity 0.5, albedo 0.8) between a floor and
/// a down-facing emitter: GI sample points land on the occluder with probability 0.5 and the
/// visibility of every reconnection passes it with probability 0.5 (docs/restir.md §14).
#[test]
fn gi_converges_to_the_path_tracer_with_a_blend_occluder() {
    use crate::integrators::restir_di::tests::{blend_material, blend_scene};
    let occluder = crate::materials::Material {
        base_color: glam::Vec4::new(0.8, 0.8, 0.8, 0.5),
        ..blend_material(0.5, 0.0)
    };
    let scene = blend_scene(
        crate::integrators::path::tests::lambert(0.0, 1.0),
        Some(occluder),
        0.5,
    );
    let configs = vec![config(Pairwise, true, 5, 1)];
    // Twice the runs and reference samples: the occluder's transparency adds noise.
    let budget = Budget {
        runs: 2 * RUNS,
        ref_spp: 2 * REF_SPP,
        ..Budget::at(DEPTH, Layer::Indirect)
    };
    check_scene("blend occluder", scene, budget, configs, false);
}

/// Splitting at a sharply glossy sample point (docs/restir.md §11): for one sample point on the
/// polished floor (the same draw of ω from the same primary hit), the light stored by
/// `glossy_paths` 4 has the mean of the light of one path, and with independent numbers a
/// quarter of its variance, so the four paths are not copies of one (which would leave the
/// variance as it is); with the Sobol' sampler, whose four paths are consecutive points of one
/// sequence, at most a quarter. Depth 2 (the floor's next-event estimate and the lamp its
/// reflection finds), whose light is lit or not rather than heavy-tailed, so that 3,000 draws
/// of each count, from pixels of their own, estimate the variances well; the ratio is checked
/// to lie in [2.5, 6.5] (independent) or above 2.5 (Sobol').
#[test]
fn a_glossy_sample_point_averages_independent_paths() {
    let world = crate::world::World::new(polished_floor()).expect("world");
    let settings = RestirGiSettings {
        max_depth: 2,
        ..RestirGiSettings::default()
    };
    let tracer = crate::integrators::PathTracer::new(&world, settings.path_settings());
    let light_of = |domain: &domain::Domain,
                    omega_seed: u64,
                    count: u32,
                    iteration: u32,
                    sampler: SamplerKind| {
        let glossy = initial::GlossyPaths {
            count,
            view: stream_view(&world.scene.cameras[0], 17, sampler),
            pixel: count as usize,
            iteration,
        };
        let mut rng = Rng::new(omega_seed, 0);
        match initial::sample_point(&world, &tracer, domain, &mut rng, &glossy).0 {
            Some((
                GiSample {
                    outgoing: Outgoing::Fixed(l),
                    ..
                },
                _,
            )) => Some(crate::lights::luminance(l) as f64),
            _ => None,
        }
    };
    // A domain and a draw of ω whose sample point is on the floor (fixed) and often lit.
    let domains = domain::test_domains(&world);
    let independent = SamplerKind::Independent;
    let (domain, omega_seed) = domains
        .iter()
        .flat_map(|d| (0..8u64).map(move |s| (d, s)))
        .find(|&(d, s)| {
            (0..64)
                .filter(|&t| light_of(d, s, 1, t, independent).is_some_and(|l| l > 0.0))
                .count()
                > 32
        })
        .expect("a lit sample point on the polished floor");
    let stats = |count: u32, sampler: SamplerKind| {
        let values: Vec<f64> = (0..3_000)
            .map(|t| {
                light_of(domain, omega_seed, count, t, sampler).expect("the same sample point")
            })
            .collect();
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var, n)
    };
    for (sampler, ratios) in [
        (independent, 2.5..=6.5),
        (SamplerKind::Sobol, 2.5..=f64::MAX),
    ] {
        let (m1, v1, n1) = stats(1, sampler);
        let (m4, v4, n4) = stats(4, sampler);
        let se = (v1 / n1 + v4 / n4).sqrt();
        assert!(
            (m1 - m4).abs() < 4.0 * se,
            "{sampler}: means {m1:.5} and {m4:.5} differ by more than 4 standard errors ({se:.5})"
        );
        let ratio = v1 / v4;
        assert!(
            ratios.contains(&ratio),
            "{sampler}: variance of one path over that of the mean of four: {ratio:.2}"
        );
    }
}

/// The glossy paths of a pixel never repeat a stream: over 64 iterations of 4 paths, the first
/// draw of every path's sampler differs from every other's and from the initial sample's
/// (which draws ω) of every iteration, for both samplers.
#[test]
fn glossy_paths_draw_from_streams_of_their_own() {
    let camera = generate::glossy().cameras[0].clone();
    for sampler in [SamplerKind::Sobol, SamplerKind::Independent] {
        let view = stream_view(&camera, 17, sampler);
        let mut seen = std::collections::HashSet::new();
        for t in 0..64u32 {
            let mut initial = view.stage_sampler(5, STAGE_INITIAL, t);
            assert!(
                seen.insert(initial.next_f32().to_bits()),
                "{sampler}: initial {t}"
            );
            for k in 0..4 {
                let glossy = initial::GlossyPaths {
                    count: 4,
                    view,
                    pixel: 5,
                    iteration: t,
                };
                let first = glossy.sampler(k).next_f32().to_bits();
                assert!(seen.insert(first), "{sampler}: path {k} of iteration {t}");
            }
        }
    }
}

/// One estimate of the light a sample point's continuations, drawn for another direction,
/// carry toward `wo_b`: `L̂(wo_b) / (p_l · q(ω_b))` (docs/restir.md §11, eq. (11.4)), or with
/// `unfolded` the same formula with the sampler's density before folding, which loses the
/// reflections below the horizon (the negative control).
fn carried(y: &GiSample, wo_b: Vec3, density: f32, unfolded: bool) -> Vec3 {
    if !unfolded {
        return y.outgoing_toward(wo_b) / density;
    }
    let Outgoing::Reconnectable { light, path } = y.outgoing else {
        unreachable!("a reconnectable sample point");
    };
    let bsdf = crate::materials::Bsdf::new(&y.surface, y.ns);
    let terms = bsdf.wo_terms(bsdf.to_local(wo_b));
    let q = |w: Vec3| bsdf.pdf_with(&terms, w);
    let mut l = Vec3::ZERO;
    if let Some(s) = light {
        let w = if s.is_delta {
            1.0
        } else {
            power_heuristic(1, s.pdf, 1, q(s.wi))
        };
        l += bsdf.eval(wo_b, s.wi) * s.li * (s.wi.dot(y.ns) * w * q(path.wi));
    }
    let w_b = if path.pdf_light > 0.0 {
        power_heuristic(1, q(path.wi), 1, path.pdf_light)
    } else {
        1.0
    };
    let carried = path.le * w_b + path.rest;
    (l + bsdf.eval(wo_b, path.wi) * carried * (path.wi.dot(y.ns) * y.light_pdf())) / density
}

/// (mean, standard error) of the luminance of `n` draws of `f`.
fn mean_se(n: usize, mut f: impl FnMut() -> Vec3) -> (f64, f64) {
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let v = crate::integrators::domain::target_of(f()) as f64;
        s1 += v;
        s2 += v * v;
    }
    let mean = s1 / n as f64;
    (mean, ((s2 / n as f64 - mean * mean) / n as f64).sqrt())
}

/// Eq. (11.4) of docs/restir.md §11, on which the reconnection's exactness rests: a sample
/// point's continuations, drawn for the direction toward the domain that found it, weighed by
/// `outgoing_toward` for another direction and divided by their density, average to the
/// radiance the sample point sends that way. The reference is the path tracer's own estimate of
/// that light (independent paths, BSDF-sampled for the other direction, without folding).
/// Sample points on the glossy scene's surfaces (its metal floor of α 0.09, its dielectric sphere
/// of α 0.25 and its Lambertian wall and lamps), seen
/// from two directions 5-15° apart (as neighbours see them), at depth 3, a million draws each;
/// z-tests at [`Z_LIMIT`] per case and pooled over the cases, which a 1% bias of one sign would
/// move by more than twice that (checked). Negative control: the same formula with the sampler's
/// density before folding (which misses the reflections below the horizon) must fail on the
/// floor. The MIS weights of reuse, whose exactness needs more than eq. (11.4) (§11), are the
/// scene z-tests' to check.
#[test]
fn continuations_carry_the_radiance_toward_other_domains() {
    use crate::integrators::path::{PathState, PathTracer};
    let world = crate::world::World::new(generate::glossy()).expect("world");
    let settings = PathSettings {
        max_depth: 3,
        ..PathSettings::default()
    };
    let tracer = PathTracer::new(&world, settings);
    let domains = domain::test_domains(&world);
    let n = 1_000_000;
    let (mut checked, mut glossy, mut caught) = (0, 0, 0);
    let mut rng = Rng::new(11, 3);
    let (mut z_sum, mut sensitivity) = (0.0, 0.0);
    let mut margins = Vec::new();
    for (k, d) in domains.iter().enumerate().step_by(74) {
        // The primary hit as a sample point seen from the camera (A) and from a direction
        // turned away from it (B).
        let wo_a = d.wo;
        let turn = Vec3::new(0.07, 0.04, -0.05) * (1.0 + (k % 3) as f32);
        let wo_b = (wo_a + turn).normalize();
        if wo_b.dot(d.ng) <= 0.0 || wo_a.dot(d.ns) <= 0.0 || wo_b.dot(d.ns) <= 0.0 {
            continue;
        }
        let find = |wo: Vec3| {
            let ray = crate::embree::Ray::new(d.p + wo * 0.05, -wo, 1.0);
            world.intersect(&ray).map(|hit| (ray, hit))
        };
        let (Some((ray_a, hit_a)), Some((ray_b, hit_b))) = (find(wo_a), find(wo_b)) else {
            continue;
        };
        let si = world.surface(&ray_a, &hit_a);
        let (ns, ng) = si.facing(wo_a);
        let material = &world.scene.materials[si.material as usize];
        let surface = material.resolve(&world.scene.textures, &si.uvs);
        if sample::is_fixed(&surface) {
            continue;
        }
        let draw = |rng: &mut Rng, unfolded: bool| {
            let (out, _) =
                initial::continuations(&world, &tracer, &si, ns, ng, &surface, wo_a, rng);
            let Some((y, density)) = out else {
                return Vec3::ZERO;
            };
            let v = carried(&y, wo_b, density, unfolded);
            if v.is_finite() {
                v
            } else {
                Vec3::ZERO
            }
        };
        let (got, se_got) = mean_se(n, || draw(&mut rng, false));
        let (want, se_want) = mean_se(n, || {
            let state = PathState {
                ray: ray_b,
                depth: 1,
                beta: Vec3::ONE,
                prev_pdf_bsdf: 1.0,
                prev_p: ray_b.origin,
                prev_n: None,
                hit: Some(hit_b),
                count_emission: true,
            };
            tracer.trace(state, &mut rng, None).indirect
        });
        let se = (se_got * se_got + se_want * se_want).sqrt();
        let z = (got - want) / se;
        assert!(
            z.abs() < Z_LIMIT,
            "domain {k} ({}): carried {got:.5} ± {se_got:.5}, path tracer {want:.5} ± {se_want:.5}, z {z:.2}",
            if surface.is_lambertian() { "Lambertian" } else { "glossy" }
        );
        checked += 1;
        z_sum += z;
        sensitivity += 0.01 * want / se;
        if !surface.is_lambertian() {
            glossy += 1;
            let (wrong, se_wrong) = mean_se(n, || draw(&mut rng, true));
            let z = (wrong - want) / (se_wrong * se_wrong + se_want * se_want).sqrt();
            caught += usize::from(z.abs() >= Z_LIMIT);
            margins.push(format!("{z:.1}"));
        }
    }
    assert!(
        checked >= 6 && glossy >= 3,
        "too few cases: {checked}, {glossy} glossy"
    );
    // Pooled over the cases, a bias of 1% of one sign would move the z-score by this much.
    let root = (checked as f64).sqrt();
    assert!(
        sensitivity / root > 2.0 * Z_LIMIT,
        "too imprecise to see a 1% bias: {:.1}",
        sensitivity / root
    );
    assert!(
        (z_sum / root).abs() < Z_LIMIT,
        "pooled z {:.2} over {checked} cases",
        z_sum / root
    );
    assert!(
        caught > 0,
        "the unfolded density was caught on none of {glossy} glossy cases (z: {})",
        margins.join(", ")
    );
}
