//! Convergence of ReSTIR DI to the path tracer's direct lighting, and its determinism.
//!
//! Unbiasedness is tested with the harness of [`crate::integrators::convergence`] (RUNS
//! independent runs of ITERATIONS at SIZE², z-tests over the frame and its quadrants, a relative
//! standard error below 0.22% so that a 1% bias is at least 4.5 σ away: caught with probability
//! ≈ 0.7 at the worst allowed noise, ≈ 1 at the measured ≈ 0.17–0.2%).
//! `wrong_mis_weights_are_caught` shows it: MIS weights summing to 0.98 (a ≈ 1% bias in the
//! image) fail the test.

use glam::Vec3;

use rayon::prelude::*;

use super::*;
use crate::film::{AovSet, Film};
use crate::integrators::convergence::{
    self, compare_runs, moved, region_stats, regions, settings_for, Layer, Reference, MAX_REL_SE,
    REF_SPP, SIZE, Z_LIMIT,
};
use crate::integrators::iteration::{Iterate, View};
use crate::integrators::render::{render, Budget, IntegratorSettings, RenderSettings};
use crate::integrators::restir::Restir;
use crate::integrators::reuse::mis::MisFault;
use crate::integrators::reuse::{BiasCorrection, MAX_SHADING_SAMPLES, MAX_SPATIAL_SAMPLES};
use crate::integrators::PathSettings;
use crate::scene::{generate, Camera, Scene};

/// Independent ReSTIR runs per configuration.
const RUNS: u64 = 160;
/// Iterations of each ReSTIR run (enough for temporal reuse to carry history).
const ITERATIONS: u32 = 4;

/// A corruption of the estimator, to show that the tests can fail.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Fault {
    /// The MIS weights of reuse.
    Mis(MisFault),
    /// The BSDF samples' MIS weights at shading, scaled by this factor.
    BsdfAtShading(f32),
}

impl From<MisFault> for Fault {
    fn from(f: MisFault) -> Self {
        Fault::Mis(f)
    }
}

/// Per-pixel luminance of the mean image of one run; iteration i sees `cameras[i % len]`.
fn restir_run(
    world: &World,
    s: &RenderSettings,
    cameras: &[Camera],
    rs: &RestirDiSettings,
    fault: Fault,
) -> Vec<f64> {
    let mut integrator = Restir::new(world, rs.clone(), None).expect("valid settings");
    match fault {
        Fault::Mis(f) => integrator.di_mut().set_fault(f),
        Fault::BsdfAtShading(scale) => integrator.di_mut().set_bsdf_fault(scale),
    }
    let mut film = Film::new(s.width, s.height, s.aovs).expect("film");
    let Budget::Samples(n) = s.budget else {
        unreachable!("tests use sample budgets")
    };
    for i in 0..n {
        let view = View {
            camera: &cameras[i as usize % cameras.len()],
            ..s.view()
        };
        integrator.iterate(&view, i, &mut film);
    }
    lum(&film.image())
}

fn lum(image: &crate::film::Image) -> Vec<f64> {
    Layer::Radiance.luminance(image)
}

/// The reference: the path tracer's direct lighting (max depth 1).
fn reference(scene: Scene, spp: u32) -> Reference {
    let camera = scene.cameras[0].clone();
    reference_along(scene, vec![camera], spp)
}

/// [`reference`] for a camera that moves along `cameras`, one per iteration in turn.
fn reference_along(scene: Scene, cameras: Vec<Camera>, spp: u32) -> Reference {
    let path = PathSettings {
        max_depth: 1,
        ..PathSettings::default()
    };
    convergence::reference_along(scene, cameras, spp, path, Layer::Radiance)
}

/// RUNS independent ReSTIR runs (seeds 0, 1, ...) of `iterations` along the reference's
/// camera path: the per-pixel luminance of each run's mean image.
fn restir_runs(
    r: &Reference,
    rs: &RestirDiSettings,
    iterations: u32,
    fault: impl Into<Fault>,
) -> Vec<Vec<f64>> {
    let fault = fault.into();
    (0..RUNS)
        .into_par_iter()
        .map(|seed| {
            let integrator = IntegratorSettings::RestirDi(rs.clone());
            let s = settings_for(&r.scene_for_camera, integrator, iterations, seed);
            restir_run(&r.world, &s, &r.cameras, rs, fault)
        })
        .collect()
}

/// Runs ReSTIR RUNS times and compares every region; returns the worst |z|, the frame's
/// relative error and a report line per failing region.
fn compare(
    r: &Reference,
    rs: &RestirDiSettings,
    iterations: u32,
    fault: MisFault,
) -> (f64, f64, Vec<String>) {
    compare_within(r, rs, iterations, fault, MAX_REL_SE)
}

/// [`compare`], requiring a relative standard error below `max_rel_se` of the unbiased modes.
fn compare_within(
    r: &Reference,
    rs: &RestirDiSettings,
    iterations: u32,
    fault: MisFault,
    max_rel_se: f64,
) -> (f64, f64, Vec<String>) {
    let runs = restir_runs(r, rs, iterations, fault);
    let checked = rs.bias_correction != BiasCorrection::None;
    compare_runs(r, &runs, checked, max_rel_se)
}

/// The paper's candidates: 32 power-proportional light candidates from presampled light tiles
/// (the base of most configurations below, whose subject is the reuse).
fn power_tiles() -> RestirDiSettings {
    RestirDiSettings {
        candidates: 32,
        light_tiles: true,
        ..RestirDiSettings::default().with_light_sampler(crate::lights::LightSamplerKind::Power)
    }
}

/// The unbiased configurations of [`check_scene`], with the iterations each runs.
fn unbiased_configs() -> Vec<(String, RestirDiSettings, u32)> {
    let mut out = Vec::new();
    for mode in [BiasCorrection::Talbot, BiasCorrection::Pairwise] {
        for visibility_reuse in [false, true] {
            out.push((
                format!("{mode}, visibility reuse {visibility_reuse}"),
                RestirDiSettings {
                    bias_correction: mode,
                    visibility_reuse,
                    // Light candidates only, so that the unfiltered targets are tested too.
                    bsdf_candidates: 0,
                    glossy_bsdf_candidates: 0,
                    // The paper's temporal and spatial settings.
                    temporal: true,
                    radius: 30.0,
                    ..power_tiles()
                },
                ITERATIONS,
            ));
        }
    }
    // Light candidates drawn directly from the light set instead of the presampled tiles.
    out.push((
        "pairwise, visibility reuse true, no light tiles".to_string(),
        RestirDiSettings {
            light_tiles: false,
            visibility_reuse: true,
            temporal: true,
            ..power_tiles()
        },
        ITERATIONS,
    ));
    // Spatial reuse whose neighbours land: a 3-pixel disk on the 16-pixel image, 8 neighbours,
    // 3 passes, with visibility in the targets.
    for mode in [BiasCorrection::Talbot, BiasCorrection::Pairwise] {
        out.push((
            format!("{mode}, radius 3, 8 neighbours, 3 passes, visibility reuse, no temporal"),
            RestirDiSettings {
                bias_correction: mode,
                temporal: false,
                visibility_reuse: true,
                radius: 3.0,
                spatial_samples: 8,
                spatial_passes: 3,
                ..power_tiles()
            },
            2 * ITERATIONS,
        ));
    }
    // BSDF candidates in the reservoirs (visibility in every target), at shading, and resampled
    // at glossy hits only (visibility in their targets only). At shading
    // the glossy scene's floor is lit mostly by BSDF samples, which are not reused: without
    // temporal reuse, whose correlated iterations leave the runs too noisy there for the
    // required precision.
    for (mode, strategy, temporal) in [
        (BiasCorrection::Pairwise, BsdfStrategy::Resampled, true),
        (BiasCorrection::Pairwise, BsdfStrategy::Shading, false),
        (BiasCorrection::Talbot, BsdfStrategy::Auto, false),
    ] {
        out.push((
            format!("{mode}, 2 BSDF candidates {strategy}, radius 3"),
            RestirDiSettings {
                bias_correction: mode,
                bsdf_candidates: 2,
                bsdf_strategy: strategy,
                radius: 3.0,
                temporal,
                ..power_tiles()
            },
            2 * ITERATIONS,
        ));
    }
    // BSDF candidates at glossy hits only: filtered targets at domains without BSDF candidates.
    out.push((
        "pairwise, BSDF candidates resampled at glossy hits only, radius 3".to_string(),
        RestirDiSettings {
            bsdf_candidates: 0,
            glossy_bsdf_candidates: 3,
            bsdf_strategy: BsdfStrategy::Resampled,
            radius: 3.0,
            ..power_tiles()
        },
        2 * ITERATIONS,
    ));
    out.push((
        "pairwise, uniform light sampler, radius 3".to_string(),
        RestirDiSettings {
            light_sampler: crate::lights::LightSamplerKind::Uniform,
            radius: 3.0,
            // Without temporal reuse, whose correlated iterations leave uniform candidates too
            // noisy on the glossy scene for the required precision.
            temporal: false,
            ..power_tiles()
        },
        2 * ITERATIONS,
    ));
    // The defaults: light candidates from the light tree at the domain's point and normal (no
    // tiles), BSDF candidates, several samples picked for shading.
    out.push((
        "defaults (2 tree light candidates), radius 3".to_string(),
        RestirDiSettings {
            radius: 3.0,
            ..RestirDiSettings::default()
        },
        2 * ITERATIONS,
    ));
    // The reservoir's sample alone at shading, and the most picks after two passes (picks of
    // inputs whose visibility the targets include, with visibility reuse; the configurations
    // above with temporal reuse pick the default three).
    out.push((
        "defaults with one shading sample, radius 3".to_string(),
        RestirDiSettings {
            radius: 3.0,
            shading_samples: 1,
            ..RestirDiSettings::default()
        },
        2 * ITERATIONS,
    ));
    out.push((
        format!("pairwise, {MAX_SHADING_SAMPLES} shading samples, 2 passes, radius 3"),
        RestirDiSettings {
            radius: 3.0,
            shading_samples: MAX_SHADING_SAMPLES,
            spatial_passes: 2,
            ..RestirDiSettings::default()
        },
        2 * ITERATIONS,
    ));
    // The benchmark's configuration for stills: spatial reuse only.
    out.push((
        "pairwise, light candidates only, no temporal reuse, radius 3".to_string(),
        RestirDiSettings {
            temporal: false,
            visibility_reuse: false,
            bsdf_candidates: 0,
            glossy_bsdf_candidates: 0,
            radius: 3.0,
            ..power_tiles()
        },
        ITERATIONS,
    ));
    out
}

fn check_scene(name: &str, scene: Scene) {
    check_against(name, &reference(scene, REF_SPP));
}

/// Every configuration of [`unbiased_configs`] against `r` (and the biased 1/M mode, reported).
fn check_against(name: &str, r: &Reference) {
    let mut failures = Vec::new();
    for (label, rs, iterations) in unbiased_configs() {
        let (worst, rel, f) = compare(r, &rs, iterations, MisFault::None);
        println!(
            "{name} / {label}: relative error {:+.3}%, worst |z| {worst:.2}",
            100.0 * rel
        );
        failures.extend(f.into_iter().map(|f| format!("{name} / {label}: {f}")));
    }
    let none = RestirDiSettings {
        bias_correction: BiasCorrection::None,
        ..RestirDiSettings::default()
    };
    let (worst, rel, _) = compare(r, &none, ITERATIONS, MisFault::None);
    println!(
        "{name} / none (1/M, biased): relative error {:+.3}%, worst |z| {worst:.2}",
        100.0 * rel
    );
    assert!(
        failures.is_empty(),
        "ReSTIR DI is biased:\n{}",
        failures.join("\n")
    );
}

/// A diffuse floor (10 × 10 at z = 0) under a 2 × 2 emitter at height 1 facing down, seen by a
/// camera at `camera_z` looking down; `emitter` is the emitter's material and `occluder`, when
/// given, the material of a 1 × 1 quad at height 0.6 between the two.
pub(crate) fn blend_scene(
    emitter: crate::materials::Material,
    occluder: Option<crate::materials::Material>,
    camera_z: f32,
) -> Scene {
    use crate::integrators::path::tests::{lambert, one_instance, quad};
    let mut mesh = crate::scene::Mesh::default();
    quad(
        &mut mesh,
        Vec3::new(-5.0, -5.0, 0.0),
        Vec3::X * 10.0,
        Vec3::Y * 10.0,
        0,
    );
    quad(
        &mut mesh,
        Vec3::new(-1.0, -1.0, 1.0),
        Vec3::Y * 2.0,
        Vec3::X * 2.0,
        1,
    );
    let mut materials = vec![lambert(0.7, 0.0), emitter];
    if let Some(occluder) = occluder {
        quad(&mut mesh, Vec3::new(-0.5, -0.5, 0.6), Vec3::Y, Vec3::X, 2);
        materials.push(occluder);
    }
    let mut scene = one_instance(mesh, materials);
    scene.cameras.push(Camera {
        name: "down".into(),
        world_from_camera: glam::Affine3A::from_translation(Vec3::new(0.0, 0.0, camera_z)),
        yfov: 1.0,
    });
    scene
}

/// A material of opacity `alpha` in BLEND mode with emission `emission`.
pub(crate) fn blend_material(alpha: f32, emission: f32) -> crate::materials::Material {
    crate::materials::Material {
        base_color: glam::Vec4::new(0.0, 0.0, 0.0, alpha),
        alpha_mode: crate::materials::AlphaMode::Blend,
        ..crate::integrators::path::tests::lambert(0.0, emission)
    }
}

/// The configurations the BLEND tests run: the defaults (on these Lambertian scenes, the BSDF
/// samples at shading), and two resampled BSDF candidates at every hit.
fn blend_configs() -> [(&'static str, RestirDiSettings, u32); 2] {
    [
        ("defaults", RestirDiSettings::default(), ITERATIONS),
        (
            "2 resampled BSDF candidates, radius 3",
            RestirDiSettings {
                bsdf_candidates: 2,
                bsdf_strategy: BsdfStrategy::Resampled,
                radius: 3.0,
                ..RestirDiSettings::default()
            },
            2 * ITERATIONS,
        ),
    ]
}

/// Runs [`blend_configs`] on `r`'s scene, with `scale` times their iterations, and compares
/// them with `r` and with each of `others` (references of other scenes): the failures against
/// each, labelled.
fn blend_failures(
    name: &str,
    r: &Reference,
    others: &[(&str, &Reference)],
    scale: u32,
) -> Vec<Vec<String>> {
    let mut failures = vec![Vec::new(); 1 + others.len()];
    for (label, rs, iterations) in blend_configs() {
        let runs = restir_runs(r, &rs, scale * iterations, MisFault::None);
        let against = std::iter::once((name, r)).chain(others.iter().copied());
        for ((reference_name, reference), out) in against.zip(failures.iter_mut()) {
            let (worst, rel, f) = compare_runs(reference, &runs, true, MAX_REL_SE);
            println!(
                "{reference_name} / {label}: relative error {:+.3}%, worst |z| {worst:.2}",
                100.0 * rel
            );
            out.extend(
                f.into_iter()
                    .map(|f| format!("{reference_name} / {label}: {f}")),
            );
        }
    }
    failures
}

/// A large BLEND emitter (opacity 0.5) just above a diffuse floor: light candidates carry
/// emission × opacity, and BSDF candidates, whose ray passes surfaces that are not fully
/// covered, never land on it, so their density there is 0 (docs/restir.md §14). With BSDF
/// candidates (the defaults, and two of them) ReSTIR DI agrees with the path tracer. Claiming
/// the BSDF density of an opaque emitter there fails this test (measured: frame −2.1% at
/// z = −33 with the defaults, −4.2% at z = −80 with two candidates).
#[test]
fn converges_to_the_path_tracer_with_a_blend_emitter() {
    let scene = blend_scene(blend_material(0.5, 1.0), None, 0.9);
    let r = reference(scene, REF_SPP);
    let failures = blend_failures("blend emitter", &r, &[], 1).concat();
    assert!(failures.is_empty(), "biased:\n{}", failures.join("\n"));
}

/// A BLEND occluder (opacity 0.5) between a floor and an opaque emitter: the camera below the
/// occluder sees the floor in its half shadow. A BSDF candidate found through the occluder
/// would have the transmittance in its density and again in its shadow ray; the candidates'
/// ray passes the occluder instead (docs/restir.md §14), and ReSTIR DI agrees with the path
/// tracer. The BSDF candidates of a ray that stops at the occluder with probability 0.5 (the
/// closest-hit query of camera and bounce rays) fail this test (measured: frame −0.81% at
/// z = −5.4 with the defaults, −1.45% at z = −12 with two candidates); so does a reference whose
/// occluder has opacity 0.51 (2% less transmittance, a 1.2–1.3% darker image: z = 8–11), the
/// negative control kept here.
#[test]
fn converges_to_the_path_tracer_behind_a_blend_occluder() {
    let scene = |alpha| {
        blend_scene(
            crate::integrators::path::tests::lambert(0.0, 1.0),
            Some(blend_material(alpha, 0.0)),
            0.5,
        )
    };
    // Twice the iterations: the occluder's stochastic transparency adds noise.
    let r = reference(scene(0.5), 2 * REF_SPP);
    let wrong = reference(scene(0.51), 2 * REF_SPP);
    let failures = blend_failures(
        "blend occluder",
        &r,
        &[("blend occluder against opacity 0.51", &wrong)],
        2,
    );
    assert!(
        failures[0].is_empty(),
        "biased:\n{}",
        failures[0].join("\n")
    );
    assert!(
        failures[1].len() >= 2,
        "a 2% error in the transmittance went unnoticed: {:?}",
        failures[1]
    );
}

#[test]
fn converges_to_the_path_tracer_with_hard_shadows() {
    check_scene("cornell_box", generate::cornell_box());
}

#[test]
fn converges_to_the_path_tracer_on_glossy_surfaces() {
    let r = reference(generate::glossy(), REF_SPP);
    check_against("glossy", &r);
    // The default strategy through temporal reuse, on the scene with glossy (filtered) and
    // other (unfiltered) domains, whose histories then meet. A small M cap keeps the
    // iterations of a run correlated little enough for the required precision.
    let rs = RestirDiSettings {
        radius: 3.0,
        temporal: true,
        m_cap: 2.0,
        ..RestirDiSettings::default()
    };
    let (worst, rel, f) = compare(&r, &rs, 2 * ITERATIONS, MisFault::None);
    println!(
        "glossy / pairwise, BSDF auto, temporal (M cap 2): relative error {:+.3}%, worst |z| {worst:.2}",
        100.0 * rel
    );
    assert!(f.is_empty(), "ReSTIR DI is biased:\n{}", f.join("\n"));
}

/// The reference of `scene` by a path tracer whose light points are drawn uniformly over each
/// emitter's area (`EmitterSampling::Uniform`): it shares no code with the texel sampling
/// (docs/restir.md §16) of the world the ReSTIR runs use, the default one.
fn reference_by_area(scene: Scene, spp: u32) -> Reference {
    use crate::lights::{EmitterSampling, LightSet};
    let mut world = World::new(scene.clone()).expect("world");
    world.lights = LightSet::with_emitter_sampling(&world.scene, EmitterSampling::Uniform);
    let camera = scene.cameras[0].clone();
    let path = PathSettings {
        max_depth: 1,
        ..PathSettings::default()
    };
    let mut r = convergence::reference_in(
        world,
        scene.clone(),
        vec![camera],
        spp,
        path,
        Layer::Radiance,
    );
    r.world = World::new(scene).expect("world");
    r
}

/// A checker-textured emitter (white and blue texels) over a floor: ReSTIR DI with its light
/// points drawn by texel, through every configuration of [`unbiased_configs`], agrees with a
/// path tracer that draws them by area (four times the usual samples: every configuration is
/// compared with this one reference). Negative control: the defaults' runs against the
/// reference of an emitter 1% dimmer fail.
#[test]
fn converges_to_the_path_tracer_with_a_textured_emitter() {
    let scene = generate::textured_emitter();
    let r = reference_by_area(scene.clone(), 4 * REF_SPP);
    check_against("textured_emitter", &r);

    let mut dimmer = scene;
    for m in &mut dimmer.materials {
        m.emissive *= 0.99;
    }
    let wrong = reference_by_area(dimmer, 4 * REF_SPP);
    let runs = restir_runs(
        &r,
        &RestirDiSettings::default(),
        2 * ITERATIONS,
        MisFault::None,
    );
    let (worst, rel, failures) = compare_runs(&wrong, &runs, true, MAX_REL_SE);
    println!(
        "defaults against an emitter 1% dimmer: relative error {:+.3}%, worst |z| {worst:.2}",
        100.0 * rel
    );
    assert!(
        !failures.is_empty(),
        "a 1% brighter emitter went unnoticed (worst |z| = {worst:.2}, expected ≥ {Z_LIMIT})"
    );
}

#[test]
fn converges_to_the_path_tracer_with_punctual_lights() {
    // Four times the usual reference: its standard error is about half of this comparison's
    // on this scene, and every configuration is measured against the same reference, so one
    // reference that is off moves them all. At 1024 spp it was 0.18% (3.0 of its standard
    // errors) below one of 16 times the samples, against which every configuration here sat
    // within 0.03%; all of them then read 0.13-0.37% high.
    check_against(
        "punctual_lights",
        &reference(generate::punctual_lights(), 4 * REF_SPP),
    );
}

#[test]
fn converges_with_a_moving_camera_and_a_binding_m_cap() {
    // The camera alternates between two poses, so temporal reuse reprojects and rejects
    // disoccluded pixels every iteration; an M cap of 1 binds from the second iteration on
    // (the history's confidence always exceeds the current one after spatial reuse).
    let scene = generate::cornell_box();
    let base = scene.cameras[0].clone();
    let cameras = vec![base.clone(), moved(&base, &scene)];
    let r = reference_along(scene, cameras, REF_SPP / 2);
    let mut failures = Vec::new();
    for mode in [BiasCorrection::Talbot, BiasCorrection::Pairwise] {
        for visibility_reuse in [false, true] {
            let rs = RestirDiSettings {
                bias_correction: mode,
                visibility_reuse,
                // Light candidates only, so that visibility reuse off leaves the targets
                // unfiltered.
                bsdf_candidates: 0,
                glossy_bsdf_candidates: 0,
                temporal: true,
                m_cap: 1.0,
                radius: 3.0,
                ..RestirDiSettings::default()
            };
            let (worst, rel, f) = compare(&r, &rs, 8, MisFault::None);
            let label = format!("moving camera, {mode}, visibility reuse {visibility_reuse}");
            println!(
                "{label}: relative error {:+.3}%, worst |z| {worst:.2}",
                100.0 * rel
            );
            failures.extend(f.into_iter().map(|f| format!("{label}: {f}")));
        }
    }
    assert!(
        failures.is_empty(),
        "ReSTIR DI is biased:\n{}",
        failures.join("\n")
    );
}

/// The Cornell box with its ceiling light cut into `4^levels` times as many triangles, the
/// pieces alternating between the light's radiance × 1.5 and × 0.5 (the same total power, a
/// light set of thousands of emitters of two powers).
pub(crate) fn cornell_box_with_split_light(levels: u32) -> Scene {
    let mut scene = generate::cornell_box();
    let light = scene
        .materials
        .iter()
        .position(|m| m.emissive.max_element() > 0.0)
        .expect("an emitter") as u32;
    let mut dim = scene.materials[light as usize].clone();
    dim.emissive *= 0.5;
    scene.materials[light as usize].emissive *= 1.5;
    scene.materials.push(dim);
    let dim = scene.materials.len() as u32 - 1;
    for mesh in &mut scene.meshes {
        if !mesh.material_of_triangle.contains(&light) {
            continue;
        }
        let mut triangles: Vec<[Vec3; 3]> = mesh
            .indices
            .iter()
            .map(|t| t.map(|i| mesh.positions[i as usize]))
            .collect();
        for _ in 0..levels {
            triangles = triangles
                .iter()
                .flat_map(|&[a, b, c]| {
                    let (ab, bc, ca) = ((a + b) * 0.5, (b + c) * 0.5, (c + a) * 0.5);
                    [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
                })
                .collect();
        }
        mesh.positions = triangles.iter().flatten().copied().collect();
        mesh.indices = (0..triangles.len() as u32)
            .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
            .collect();
        mesh.material_of_triangle = (0..triangles.len())
            .map(|t| if t % 2 == 0 { light } else { dim })
            .collect();
        mesh.normals = None;
        mesh.tangents = None;
        mesh.uvs = [None, None];
    }
    scene
}

#[test]
fn converges_with_thousands_of_lights() {
    let scene = cornell_box_with_split_light(5);
    let world = World::new(scene.clone()).expect("world");
    assert!(world.lights.len() >= 2048, "{} lights", world.lights.len());
    let r = reference(scene, REF_SPP);
    let mut failures = Vec::new();
    for (label, rs) in [
        ("defaults", RestirDiSettings::default()),
        (
            "temporal reuse, M cap 20, radius 30 (the paper's)",
            RestirDiSettings {
                temporal: true,
                m_cap: 20.0,
                radius: 30.0,
                ..RestirDiSettings::default()
            },
        ),
        (
            "tree light sampler, no temporal, radius 3",
            RestirDiSettings {
                temporal: false,
                radius: 3.0,
                ..RestirDiSettings::default()
                    .with_light_sampler(crate::lights::LightSamplerKind::Tree)
            },
        ),
    ] {
        let (worst, rel, f) = compare(&r, &rs, ITERATIONS, MisFault::None);
        println!(
            "2048 lights / {label}: relative error {:+.3}%, worst |z| {worst:.2}",
            100.0 * rel
        );
        failures.extend(f.into_iter().map(|f| format!("2048 lights / {label}: {f}")));
    }
    assert!(
        failures.is_empty(),
        "ReSTIR DI is biased:\n{}",
        failures.join("\n")
    );
}

#[test]
fn a_dim_softbox_among_bright_lamps_is_found() {
    // 20 000 lamps hold 99.99% of the power and light nothing the camera sees; the floor is lit
    // by one large dim softbox. Power-proportional light candidates almost never draw it, so
    // they alone leave most pixels black and a few very bright; one BSDF candidate per pixel
    // (MIS-combined) finds it, as the path tracer's BSDF sampling does, whatever the light
    // candidates' source.
    let r = reference(generate::softbox_among_lamps(20_000), REF_SPP);
    let rs = RestirDiSettings::default();
    assert!(
        rs.bsdf_candidates > 0,
        "the defaults draw no BSDF candidate"
    );
    // About robustness, not a 1% bias: a relative standard error below 0.6% puts an error of
    // 2.5% (the tolerance the report that found the failure allowed) 4σ away.
    let (worst, rel, f) = compare_within(&r, &rs, 4 * ITERATIONS, MisFault::None, 0.006);
    println!(
        "softbox / defaults: relative error {:+.3}%, worst |z| {worst:.2}",
        100.0 * rel
    );
    assert!(f.is_empty(), "softbox / defaults:\n{}", f.join("\n"));
    // The negative control: power-proportional light candidates without BSDF candidates are
    // far off (or too noisy). (The light tree, the default candidate source, weighs the
    // softbox by its importance at the floor and finds it without BSDF candidates too.)
    let light_only = RestirDiSettings {
        bsdf_candidates: 0,
        glossy_bsdf_candidates: 0,
        candidates: 32,
        light_tiles: true,
        ..RestirDiSettings::default().with_light_sampler(crate::lights::LightSamplerKind::Power)
    };
    let runs = restir_runs(&r, &light_only, 4 * ITERATIONS, MisFault::None);
    let frame = regions(&r.mask).swap_remove(0).1;
    let (m_ref, _) = region_stats(&r.runs, &frame);
    let (m, se) = region_stats(&runs, &frame);
    println!("softbox / light candidates only: {m:.5} ± {se:.1e} against {m_ref:.5}");
    assert!(
        (m - m_ref).abs() > 0.05 * m_ref || se > 0.05 * m_ref,
        "light candidates alone found the softbox: {m:.5} ± {se:.1e} against {m_ref:.5}"
    );
    // The negative control of the MIS at shading: the BSDF samples, which light the floor
    // here, weighted 3% low. The same comparison must catch it.
    assert!(rs.bsdf_at_shading());
    let runs = restir_runs(&r, &rs, 4 * ITERATIONS, Fault::BsdfAtShading(0.97));
    let (worst, rel, f) = compare_runs(&r, &runs, true, 0.006);
    println!(
        "softbox / BSDF samples' weights × 0.97: relative error {:+.3}%, worst |z| {worst:.2}",
        100.0 * rel
    );
    assert!(
        !f.is_empty(),
        "BSDF weights × 0.97 were not caught: relative error {:+.3}%, worst |z| {worst:.2}",
        100.0 * rel
    );
}

/// Reuse across domains that differ strongly: neighbours on walls of any orientation (no
/// normal or depth test), 8 of them in a 4-pixel disk, 3 passes, with visibility reuse, so
/// that samples cross shadow edges and the corners between walls.
fn across_edges(mode: BiasCorrection) -> RestirDiSettings {
    RestirDiSettings {
        bias_correction: mode,
        temporal: false,
        visibility_reuse: true,
        radius: 4.0,
        spatial_samples: 8,
        spatial_passes: 3,
        normal_threshold: -1.0,
        depth_threshold: 1e3,
        ..RestirDiSettings::default()
    }
}

#[test]
fn confidence_weights_are_caught_where_domains_differ() {
    // 1/M (bias correction none) weighs neighbours that cannot produce a sample: across shadow
    // edges and wall corners its bias is large, and the test sees it; the unbiased modes pass.
    let r = reference(generate::cornell_box(), REF_SPP);
    let mut failures = Vec::new();
    for mode in [BiasCorrection::Talbot, BiasCorrection::Pairwise] {
        let (worst, rel, f) = compare(&r, &across_edges(mode), ITERATIONS, MisFault::None);
        println!(
            "across edges, {mode}: relative error {:+.3}%, worst |z| {worst:.2}",
            100.0 * rel
        );
        failures.extend(f.into_iter().map(|f| format!("across edges, {mode}: {f}")));
    }
    assert!(
        failures.is_empty(),
        "ReSTIR DI is biased:\n{}",
        failures.join("\n")
    );
    let none = across_edges(BiasCorrection::None);
    let (worst, rel, f) = compare(&r, &none, ITERATIONS, MisFault::None);
    println!(
        "across edges, none (1/M): relative error {:+.3}%, worst |z| {worst:.2}",
        100.0 * rel
    );
    assert!(
        !f.is_empty(),
        "1/M across edges was not caught: relative error {:+.3}%, worst |z| {worst:.2} (expected ≥ {Z_LIMIT})",
        100.0 * rel
    );
}

#[test]
fn wrong_mis_weights_are_caught() {
    let r = reference(generate::cornell_box(), REF_SPP);
    for mode in [BiasCorrection::Talbot, BiasCorrection::Pairwise] {
        let rs = RestirDiSettings {
            bias_correction: mode,
            temporal: true,
            ..RestirDiSettings::default()
        };
        // Neighbour weights 2% too small: the weights no longer sum to one (a bias of about 1%
        // after the temporal chain of ITERATIONS iterations).
        let (worst, rel, failures) = compare(&r, &rs, ITERATIONS, MisFault::ScaleNeighbours(0.98));
        println!("{mode} with neighbour MIS weights × 0.98: relative error {:+.3}%, worst |z| {worst:.2}", 100.0 * rel);
        assert!(
            !failures.is_empty(),
            "{mode}: MIS weights that sum to 0.98 were not caught (worst |z| = {worst:.2}, \
             expected ≥ {Z_LIMIT})"
        );
    }
}

/// The negative control of the samples picked for shading: each counted once however often it
/// was picked, so that heavy inputs lose weight.
#[test]
fn wrong_pick_weights_are_caught() {
    let r = reference(generate::cornell_box(), REF_SPP);
    let rs = RestirDiSettings {
        radius: 3.0,
        ..RestirDiSettings::default()
    };
    assert!(rs.shading_samples > 1);
    let (worst, rel, failures) = compare(&r, &rs, 2 * ITERATIONS, MisFault::PickedOnce);
    println!(
        "picks counted once: relative error {:+.3}%, worst |z| {worst:.2}",
        100.0 * rel
    );
    assert!(
        !failures.is_empty(),
        "picks counted once were not caught (worst |z| = {worst:.2}, expected ≥ {Z_LIMIT})"
    );
}

#[test]
fn image_is_identical_for_one_and_two_threads() {
    let scene = generate::cornell_box();
    let world = World::new(scene.clone()).expect("world");
    for light_sampler in [
        crate::lights::LightSamplerKind::Power,
        crate::lights::LightSamplerKind::Tree,
    ] {
        let image = |threads: usize| {
            let mut s = settings_for(
                &scene,
                IntegratorSettings::RestirDi(
                    RestirDiSettings {
                        candidates: 8,
                        ..RestirDiSettings::default()
                    }
                    .with_light_sampler(light_sampler),
                ),
                4,
                9,
            );
            s.threads = threads;
            // Several bands of the reuse passes' tiles, and partial ones at the edges.
            (s.width, s.height) = (50, 40);
            render(&world, &s, &mut |_| true).expect("render").image
        };
        let (a, b) = (image(1), image(2));
        let (a, b) = (a.rgb().expect("rgb"), b.rgb().expect("rgb"));
        let same = a
            .iter()
            .zip(&b)
            .all(|(x, y)| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()));
        assert!(
            same,
            "{light_sampler}: expected bit-identical images for 1 and 2 threads, they differ"
        );
    }
}

#[test]
fn light_tiles_need_a_context_free_light_sampler() {
    use crate::lights::LightSamplerKind;
    let tree = RestirDiSettings::default().with_light_sampler(LightSamplerKind::Tree);
    assert!(
        !tree.light_tiles,
        "with_light_sampler(tree) keeps the tiles"
    );
    assert!(tree.validate().is_ok());
    let with_tiles = RestirDiSettings {
        light_tiles: true,
        ..tree
    };
    let err = with_tiles
        .validate()
        .expect_err("tiles with the tree")
        .to_string();
    assert!(err.contains("light tiles") && err.contains("tree"), "{err}");
    let power = RestirDiSettings::default().with_light_sampler(LightSamplerKind::Power);
    assert_eq!(power.light_tiles, RestirDiSettings::default().light_tiles);
    assert!(power.validate().is_ok());
    let power_tiles = RestirDiSettings {
        light_tiles: true,
        ..power
    };
    assert_eq!(
        power_tiles
            .clone()
            .with_light_sampler(LightSamplerKind::Power),
        power_tiles
    );
    assert!(
        !power_tiles
            .with_light_sampler(LightSamplerKind::Tree)
            .light_tiles
    );
}

#[test]
fn bias_correction_names_parse() {
    for m in BiasCorrection::ALL {
        assert_eq!(m.name().parse::<BiasCorrection>(), Ok(m));
    }
    assert_eq!(
        " Talbot ".parse::<BiasCorrection>(),
        Ok(BiasCorrection::Talbot)
    );
    assert!("balance".parse::<BiasCorrection>().is_err());
    assert!(RestirDiSettings::default().validate().is_ok());
    let too_many = RestirDiSettings {
        spatial_samples: MAX_SPATIAL_SAMPLES + 1,
        ..RestirDiSettings::default()
    };
    assert!(too_many.validate().is_err());
    let cache_without_history = RestirDiSettings {
        visibility_cache: true,
        temporal: false,
        ..RestirDiSettings::default()
    };
    let e = cache_without_history
        .validate()
        .expect_err("cache without temporal reuse");
    assert!(e.to_string().contains("needs temporal reuse"), "{e}");
    let cache = RestirDiSettings {
        temporal: true,
        shading_samples: 1,
        ..cache_without_history
    };
    assert!(cache.validate().is_ok());
    let e = RestirDiSettings {
        shading_samples: 3,
        ..cache
    }
    .validate()
    .expect_err("cache with three shading samples");
    assert!(e.to_string().contains("--shading-samples 1"), "{e}");
    for bad in [0, MAX_SHADING_SAMPLES + 1] {
        let e = RestirDiSettings {
            shading_samples: bad,
            ..RestirDiSettings::default()
        }
        .validate()
        .expect_err("shading samples out of range");
        assert!(e.to_string().contains("shading samples"), "{e}");
    }
}

/// The mean luminance of `run`'s image of `scene` at 640 × 360 (4 iterations, seed 3) with and
/// without the visibility cache, the relative RMS of their per-pixel difference, and the
/// shadow rays the cache saved.
fn cache_effect(scene: Scene, visibility_reuse: bool) -> (f64, f64, f64, u64) {
    let world = World::new(scene.clone()).expect("world");
    let run = |visibility_cache: bool| {
        let rs = RestirDiSettings {
            visibility_cache,
            visibility_reuse,
            // Light candidates only: the cache's effect as documented.
            bsdf_candidates: 0,
            glossy_bsdf_candidates: 0,
            radius: 30.0,
            // The cache serves samples that temporal reuse keeps, one per pixel.
            temporal: true,
            shading_samples: 1,
            ..RestirDiSettings::default()
        };
        let mut s = settings_for(&scene, IntegratorSettings::RestirDi(rs.clone()), 4, 3);
        (s.width, s.height) = (640, 360);
        let mut integrator = Restir::new(&world, rs, None).expect("valid settings");
        let mut film = Film::new(s.width, s.height, s.aovs).expect("film");
        for i in 0..4 {
            integrator.iterate(&s.view(), i, &mut film);
        }
        (lum(&film.image()), integrator.di().stats().cache_saved_rays)
    };
    let ((off, _), (on, saved)) = (run(false), run(true));
    let n = off.len() as f64;
    let mean_off = off.iter().sum::<f64>() / n;
    let mean_on = on.iter().sum::<f64>() / n;
    let rms = (off
        .iter()
        .zip(&on)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        / n)
        .sqrt();
    (
        mean_off,
        (mean_on - mean_off) / mean_off,
        rms / mean_off,
        saved,
    )
}

#[test]
fn visibility_cache_bias_is_measured() {
    // The cache answers a shadow ray from a point up to 1% of the camera distance away (the
    // jitter moves the primary hit), so it is biased near shadow edges: with the same seed, the
    // images with and without it differ only where a cached answer was wrong. At 640 × 360 the
    // measured change of the frame mean is below 0.004% and the per-pixel RMS change 0.4–1.1% of
    // the mean without visibility reuse, 0–0.4% with it (README, "ReSTIR DI options").
    for (name, scene, visibility_reuse) in [
        ("cornell_box", generate::cornell_box(), false),
        ("punctual_lights", generate::punctual_lights(), false),
        ("punctual_lights", generate::punctual_lights(), true),
    ] {
        let (mean, mean_change, rms_change, saved) = cache_effect(scene, visibility_reuse);
        println!(
            "visibility cache, {name}, visibility reuse {visibility_reuse}: mean {mean:.5}, \
             mean changed by {:+.4}%, per-pixel RMS change {:.3}% of the mean, {saved} rays saved",
            100.0 * mean_change,
            100.0 * rms_change
        );
        assert!(saved > 0, "{name}: the cache saved no ray");
        assert!(
            mean_change.abs() < 2e-4,
            "{name}: the cache moved the frame mean by {:+.4}%, documented below 0.02%",
            100.0 * mean_change
        );
        assert!(
            rms_change > 1e-4 && rms_change < 0.02,
            "{name}: per-pixel RMS change {:.3}% of the mean, documented 0.01–2%",
            100.0 * rms_change
        );
    }
}

#[test]
fn reservoir_aovs_record_the_final_reservoirs() {
    let scene = generate::cornell_box();
    let world = World::new(scene.clone()).expect("world");
    let rs = RestirDiSettings::default();
    let mut s = settings_for(&scene, IntegratorSettings::RestirDi(rs.clone()), 3, 4);
    s.aovs = AovSet::RESTIR.difference(AovSet::GI);
    let mut integrator = Restir::new(&world, rs.clone(), None).expect("valid settings");
    let mut film = Film::new(s.width, s.height, s.aovs).expect("film");
    let mut m_sum = vec![0.0f64; (SIZE * SIZE) as usize];
    let mut w_sum = vec![0.0f64; (SIZE * SIZE) as usize];
    for i in 0..3 {
        integrator.iterate(&s.view(), i, &mut film);
        for (k, r) in integrator.di().final_reservoirs().iter().enumerate() {
            m_sum[k] += r.reservoir.m as f64;
            w_sum[k] += r.reservoir.big_w as f64;
        }
    }
    let image = film.image();
    let channel = |name: &str| image.channel(name).expect(name).data.clone();
    let (m, w, light) = (
        channel("restir.M"),
        channel("restir.W"),
        channel("restir.light"),
    );
    let mut with_light = 0;
    for (k, r) in integrator.di().final_reservoirs().iter().enumerate() {
        let expected_light = r
            .light_point()
            .filter(|_| r.reservoir.big_w > 0.0)
            .map_or(-1.0, |y| y.light as f32);
        assert_eq!(
            light[k], expected_light,
            "pixel {k}: expected the last iteration's light {expected_light}, got {}",
            light[k]
        );
        with_light += usize::from(light[k] >= 0.0);
        let (em, ew) = ((m_sum[k] / 3.0) as f32, (w_sum[k] / 3.0) as f32);
        assert!(
            (m[k] - em).abs() <= 1e-4 * em && (w[k] - ew).abs() <= 1e-4 * ew.abs().max(1e-6),
            "pixel {k}: expected mean M {em} and W {ew}, got {} and {}",
            m[k],
            w[k]
        );
        // A reservoir of a pixel that sees the box holds at least its own candidates.
        assert!(
            r.reservoir.m == 0.0 || r.reservoir.m >= rs.candidates as f32,
            "pixel {k}: M {} below the {} initial candidates",
            r.reservoir.m,
            rs.candidates
        );
    }
    assert!(
        with_light > (SIZE * SIZE / 2) as usize,
        "expected most pixels to hold a light, {with_light} do"
    );
}

#[test]
fn pass_times_are_recorded() {
    let scene = generate::cornell_box();
    let world = World::new(scene.clone()).expect("world");
    let rs = RestirDiSettings::default();
    let s = settings_for(&scene, IntegratorSettings::RestirDi(rs.clone()), 2, 1);
    let mut integrator = Restir::new(&world, rs, None).expect("valid settings");
    let mut film = Film::new(s.width, s.height, s.aovs).expect("film");
    let start = std::time::Instant::now();
    for i in 0..2 {
        integrator.iterate(&s.view(), i, &mut film);
    }
    let wall = start.elapsed().as_secs_f64();
    let t = integrator.di().stats().pass_seconds;
    for (name, v) in [
        ("gbuffer", t.gbuffer),
        ("initial candidates", t.initial_candidates),
        ("visibility", t.visibility),
        ("temporal", t.temporal),
        ("spatial", t.spatial),
        ("shading", t.shading),
    ] {
        assert!(v > 0.0, "expected time in the {name} pass, got {v} s");
    }
    assert!(
        t.total() <= wall,
        "the passes took {} s, more than the {wall} s of the iterations",
        t.total()
    );
}

/// ReSTIR DI's initial candidates at the floor point under an emitter whose texture is black
/// but for one texel (nothing occludes, so `f · W` estimates the direct light): light
/// candidates by texel and BSDF candidates, combined by the RIS weights of `candidates.rs`
/// whose light density is `pmf · pdf_area(point)`, match the exact ρ·Le·F of that texel, for
/// every light sampler. Negative control: the same estimates reject the value of the
/// neighbouring texel farther out.
#[test]
fn candidates_match_the_bright_texel_view_factor() {
    use crate::integrators::gbuffer::GBufferTexel;
    use crate::integrators::path::tests::assert_agrees;
    use crate::integrators::texel_tests::{
        neighbour_expected, one_texel_expected, one_texel_scene,
    };
    use crate::lights::LightSamplerKind;
    use crate::sampling::Rng;
    let world = World::new(one_texel_scene()).expect("world");
    let texel = GBufferTexel {
        hit: true,
        p: Vec3::ZERO,
        ng: Vec3::Z,
        ns: Vec3::Z,
        wo: Vec3::Z,
        depth: 0.4,
        material: 0,
        ..GBufferTexel::default()
    };
    let domain = crate::integrators::domain::Domain::from_texel(&world, &texel).expect("domain");
    let expected = one_texel_expected();
    let n = 160_000u32;
    for kind in LightSamplerKind::ALL {
        let sampler = kind.build(&world.scene, &world.lights);
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for i in 0..n {
            let mut rng = Rng::for_key(77, &[kind as u64, i as u64]);
            let (r, _) = super::candidates::initial_reservoir(
                &world, &*sampler, None, &domain, 4, 1, &mut rng,
            );
            let v = r
                .contribution_at(&world, &domain)
                .map_or(0.0, |(_, c)| f64::from(c.f.y * r.reservoir.big_w));
            s += v;
            s2 += v * v;
        }
        let mean = s / f64::from(n);
        let se = ((s2 / f64::from(n) - mean * mean).max(0.0) / f64::from(n)).sqrt();
        assert_agrees(&format!("{kind:?}"), (mean, se), expected);
        let wrong = neighbour_expected();
        let z_off = (mean - wrong) / se;
        assert!(
            z_off.abs() > 10.0,
            "negative control: {mean} ± {se} passed for the neighbouring texel's {wrong}"
        );
    }
}
