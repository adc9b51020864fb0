//! The environment light end to end (docs/restir.md §15): a furnace whose closed form is exact
//! for the path tracer, ReSTIR DI and `restir`, and a scene lit only by a small bright patch of
//! a map, where ReSTIR DI and `restir` agree with the path tracer statistically.

use glam::{Affine3A, Vec2, Vec3};
use rayon::prelude::*;

use crate::embree::Ray;
use crate::integrators::convergence::{
    compare_runs, frame_means, reference_in, settings_for, Layer, Reference, MAX_REL_SE, REF_SPP,
    Z_LIMIT,
};
use crate::integrators::path::tests::{assert_agrees, estimate, lambert, one_instance, quad};
use crate::integrators::render::RestirSettings;
use crate::integrators::render::{render, IntegratorSettings};
use crate::integrators::restir_di::RestirDiSettings;
use crate::integrators::restir_gi::RestirGiSettings;
use crate::integrators::reuse::mis::MisFault;
use crate::integrators::{PathSettings, PathTracer};
use crate::lights::{Environment, EnvironmentSettings};
use crate::scene::{Camera, Mesh, Scene};
use crate::world::World;

/// Albedo of the furnace sphere.
const RHO: f32 = 0.8;

/// Independent ReSTIR runs per configuration, and iterations of each.
const RUNS: u64 = 160;
const ITERATIONS: u32 = 4;

/// A convex polyhedron inscribed in the unit sphere (12 stacks × 24 slices), flat-shaded (no
/// vertex normals, so that the shading normal is the geometric one and the closed form is
/// exact), faces outward, with a camera at z = 3 whose whole frame sees it.
fn furnace_sphere() -> Scene {
    let (stacks, slices) = (12u32, 24u32);
    let at = |i: u32, j: u32| {
        let theta = std::f32::consts::PI * i as f32 / stacks as f32;
        let phi = std::f32::consts::TAU * j as f32 / slices as f32;
        Vec3::new(
            theta.sin() * phi.cos(),
            theta.cos(),
            theta.sin() * phi.sin(),
        )
    };
    let mut mesh = Mesh::default();
    let triangle = |mesh: &mut Mesh, p: [Vec3; 3]| {
        let [a, mut b, mut c] = p;
        if (b - a).cross(c - a).dot(a + b + c) < 0.0 {
            std::mem::swap(&mut b, &mut c);
        }
        let base = mesh.positions.len() as u32;
        mesh.positions.extend([a, b, c]);
        mesh.indices.push([base, base + 1, base + 2]);
        mesh.material_of_triangle.push(0);
    };
    for i in 0..stacks {
        for j in 0..slices {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            if i + 1 < stacks {
                triangle(&mut mesh, [a, b, c]);
            }
            if i > 0 {
                triangle(&mut mesh, [a, c, d]);
            }
        }
    }
    let mut scene = one_instance(mesh, vec![lambert(RHO, 0.0)]);
    scene.cameras.push(Camera {
        name: "front".into(),
        world_from_camera: Affine3A::from_translation(Vec3::new(0.0, 0.0, 3.0)),
        yfov: 0.4,
    });
    scene
}

/// `scene`'s world under `env`.
fn world_with(scene: &Scene, env: Environment) -> World {
    let mut world = World::new(scene.clone()).expect("world");
    world.set_environment(Some(env));
    world
}

/// The furnace: a convex white sphere never sees itself, so under a constant sky of radiance 1
/// every point of it has radiance exactly ρ at any maximum depth ≥ 1, and a ray that misses it
/// sees 1. The path tracer (NEE of the sky, BSDF rays that escape, MIS), one path per estimate,
/// 400 000 of them: precise enough to catch 1% (checked: the same estimate rejects 1.01 ρ).
#[test]
fn furnace_path_tracer_sees_albedo_times_sky() {
    let scene = furnace_sphere();
    let world = world_with(&scene, Environment::constant(Vec3::ONE).expect("sky"));
    for max_depth in [1u32, 4] {
        let tracer = PathTracer::new(
            &world,
            PathSettings {
                max_depth,
                ..PathSettings::default()
            },
        );
        for (k, target) in [Vec3::ZERO, Vec3::new(0.5, 0.3, 0.6)]
            .into_iter()
            .enumerate()
        {
            let origin = Vec3::new(0.0, 0.0, 3.0);
            let ray = Ray::new(origin, (target - origin).normalize(), f32::INFINITY);
            let got = estimate(&tracer, ray, 400_000, 5 + k as u64);
            assert_agrees(&format!("max depth {max_depth}, ray {k}"), got, RHO as f64);
            let z_wrong = (got.0 - 1.01 * RHO as f64) / got.1;
            assert!(
                z_wrong.abs() > 4.0,
                "1.01 ρ was not rejected (z = {z_wrong:.2})"
            );
        }
        // A ray that misses sees the sky exactly.
        let away = Ray::new(Vec3::new(0.0, 0.0, 3.0), Vec3::Z, f32::INFINITY);
        assert_eq!(estimate(&tracer, away, 16, 1), (1.0, 0.0));
    }
}

/// The furnace for ReSTIR DI (its direct light is all the light there is) and `restir` (DI and
/// GI at max depth 3: GI's sample points never see the sphere, so it adds exactly 0): the frame,
/// all on the sphere, averages ρ. 128 runs of 4 iterations; the standard error must be below
/// 0.25% of ρ so that a 1% bias is 4 σ away, and |z| < 3.9.
#[test]
fn furnace_restir_sees_albedo_times_sky() {
    let scene = furnace_sphere();
    let world = world_with(&scene, Environment::constant(Vec3::ONE).expect("sky"));
    let configs = [
        (
            "restir-di, defaults",
            IntegratorSettings::RestirDi(RestirDiSettings::default()),
        ),
        (
            "restir-di, light candidates only",
            IntegratorSettings::RestirDi(RestirDiSettings {
                bsdf_candidates: 0,
                glossy_bsdf_candidates: 0,
                ..RestirDiSettings::default()
            }),
        ),
        (
            "restir, max depth 3",
            IntegratorSettings::Restir(RestirSettings {
                di: RestirDiSettings::default(),
                gi: RestirGiSettings {
                    max_depth: 3,
                    ..RestirGiSettings::default()
                },
            }),
        ),
    ];
    let expected = RHO as f64;
    for (label, integrator) in configs {
        let (mean, se) = frame_means(&world, &scene, integrator, ITERATIONS, 128);
        println!("furnace / {label}: {mean:.5} ± {se:.2e} (expected {expected})");
        assert!(se < 0.0025 * expected, "{label}: too noisy: se {se}");
        let z = (mean - expected) / se;
        assert!(
            z.abs() < Z_LIMIT,
            "{label}: expected {expected}, got {mean:.6} ± {se:.6} (z = {z:.2})"
        );
    }
}

/// A 32 × 16 map, black but for a 2 × 2 texel patch of radiance 400 about 55° from the zenith.
fn patch_map() -> Environment {
    let (w, h) = (32u32, 16u32);
    let texels = (0..w * h)
        .map(|k| {
            let (x, y) = (k % w, k / w);
            if (20..22).contains(&x) && (4..6).contains(&y) {
                Vec3::new(400.0, 380.0, 300.0)
            } else {
                Vec3::ZERO
            }
        })
        .collect();
    Environment::new(w, h, texels, EnvironmentSettings::default()).expect("map")
}

/// A floor (y = 0, facing +y) with a box on it, lit only by [`patch_map`], seen from above.
fn patch_scene() -> Scene {
    let mut mesh = Mesh::default();
    quad(
        &mut mesh,
        Vec3::new(-5.0, 0.0, 5.0),
        Vec3::X * 10.0,
        Vec3::NEG_Z * 10.0,
        0,
    );
    // A unit cube on the floor, faces outward.
    let o = Vec3::new(-0.5, 0.0, -0.5);
    let (x, y, z) = (Vec3::X, Vec3::Y, Vec3::Z);
    quad(&mut mesh, o, y, x, 1);
    quad(&mut mesh, o + z, x, y, 1);
    quad(&mut mesh, o, z, y, 1);
    quad(&mut mesh, o + x, y, z, 1);
    quad(&mut mesh, o, x, z, 1);
    quad(&mut mesh, o + y, z, x, 1);
    let mut scene = one_instance(mesh, vec![lambert(0.7, 0.0), lambert(0.5, 0.0)]);
    scene.cameras.push(Camera {
        name: "above".into(),
        world_from_camera: Affine3A::from_translation(Vec3::new(0.3, 4.0, 0.2))
            * Affine3A::from_rotation_x(-std::f32::consts::FRAC_PI_2),
        yfov: 1.1,
    });
    scene
}

/// The path tracer's reference of [`patch_scene`] at `max_depth`.
fn patch_reference(max_depth: u32) -> Reference {
    let scene = patch_scene();
    let world = world_with(&scene, patch_map());
    let camera = scene.cameras[0].clone();
    let path = PathSettings {
        max_depth,
        ..PathSettings::default()
    };
    reference_in(world, scene, vec![camera], REF_SPP, path, Layer::Radiance)
}

/// RUNS runs of `integrator` against the reference (with a MIS fault for the negative control).
fn patch_compare(
    r: &Reference,
    integrator: IntegratorSettings,
    fault: MisFault,
) -> (f64, f64, Vec<String>) {
    let runs: Vec<Vec<f64>> = (0..RUNS)
        .into_par_iter()
        .map(|seed| {
            let s = settings_for(&r.scene_for_camera, integrator.clone(), ITERATIONS, seed);
            match (&integrator, fault) {
                (_, MisFault::None) => {
                    let image = render(&r.world, &s, &mut |_| true).expect("render").image;
                    Layer::Radiance.luminance(&image)
                }
                (IntegratorSettings::RestirDi(rs), fault) => faulty_di_run(&r.world, &s, rs, fault),
                _ => unreachable!("faults are injected into ReSTIR DI only"),
            }
        })
        .collect();
    compare_runs(r, &runs, fault == MisFault::None, MAX_REL_SE)
}

/// One ReSTIR DI run with MIS weights corrupted by `fault`.
fn faulty_di_run(
    world: &World,
    s: &crate::integrators::render::RenderSettings,
    rs: &RestirDiSettings,
    fault: MisFault,
) -> Vec<f64> {
    use crate::integrators::iteration::Iterate;
    let mut restir =
        crate::integrators::restir::Restir::new(world, rs.clone(), None).expect("settings");
    restir.di_mut().set_fault(fault);
    let mut film = crate::film::Film::new(s.width, s.height, s.aovs).expect("film");
    for i in 0..ITERATIONS {
        restir.iterate(&s.view(), i, &mut film);
    }
    Layer::Radiance.luminance(&film.image())
}

/// ReSTIR DI against the path tracer's direct light (max depth 1) under a map whose light all
/// comes from a small patch: environment candidates from the light sampler (power, and the
/// tree, which chooses the environment beside its nodes as a distant light), BSDF candidates
/// that escape and become environment candidates, temporal and spatial reuse of directions.
/// Negative control: neighbour MIS weights scaled by 0.98 (≈ 1% bias) must be caught here.
#[test]
fn restir_di_agrees_with_the_path_tracer_under_a_bright_patch() {
    let r = patch_reference(1);
    let configs = [
        ("defaults", RestirDiSettings::default()),
        (
            "2 BSDF candidates, radius 3",
            RestirDiSettings {
                bsdf_candidates: 2,
                radius: 3.0,
                ..RestirDiSettings::default()
            },
        ),
        (
            "tree light sampler, radius 3",
            RestirDiSettings {
                radius: 3.0,
                ..RestirDiSettings::default()
                    .with_light_sampler(crate::lights::LightSamplerKind::Tree)
            },
        ),
    ];
    let mut failures = Vec::new();
    for (label, rs) in configs {
        let (worst, rel, f) = patch_compare(&r, IntegratorSettings::RestirDi(rs), MisFault::None);
        println!(
            "bright patch / {label}: relative error {:+.3}%, worst |z| {worst:.2}",
            100.0 * rel
        );
        failures.extend(
            f.into_iter()
                .map(|f| format!("bright patch / {label}: {f}")),
        );
    }
    assert!(failures.is_empty(), "biased:\n{}", failures.join("\n"));
    let rs = RestirDiSettings {
        temporal: true,
        ..RestirDiSettings::default()
    };
    let integrator = IntegratorSettings::RestirDi(rs);
    let (worst, rel, f) = patch_compare(&r, integrator, MisFault::ScaleNeighbours(0.98));
    println!(
        "bright patch / MIS × 0.98: relative error {:+.3}%, worst |z| {worst:.2}",
        100.0 * rel
    );
    assert!(
        !f.is_empty(),
        "MIS weights summing to 0.98 were not caught (worst |z| {worst:.2}, expected ≥ {Z_LIMIT})"
    );
}

/// `restir` (DI and GI) against the path tracer at max depth 2 under the bright patch: GI's
/// paths that escape see the map (its indirect part), NEE at GI's sample points draws it, and
/// the map's direct light at the primary hit is DI's alone.
#[test]
fn restir_agrees_with_the_path_tracer_under_a_bright_patch() {
    let r = patch_reference(2);
    let integrator = IntegratorSettings::Restir(RestirSettings {
        di: RestirDiSettings::default(),
        gi: RestirGiSettings {
            max_depth: 2,
            radius: 3.0,
            ..RestirGiSettings::default()
        },
    });
    let (worst, rel, f) = patch_compare(&r, integrator, MisFault::None);
    println!(
        "bright patch / restir: relative error {:+.3}%, worst |z| {worst:.2}",
        100.0 * rel
    );
    assert!(f.is_empty(), "biased:\n{}", f.join("\n"));
}

/// The environment can be set on a built world and removed again, and light samplers built
/// after see it as one more light, the last index.
#[test]
fn set_environment_appends_one_light() {
    let scene = patch_scene();
    let mut world = World::new(scene).expect("world");
    let before = world.lights.len();
    world.set_environment(Some(patch_map()));
    assert_eq!(world.lights.len(), before + 1);
    assert_eq!(world.lights.environment_light(), Some(before as u32));
    let light = before as u32;
    assert!(world.lights.is_distant(light) && !world.lights.is_delta(light));
    assert!(world.lights.power(&world.scene, light) > 0.0);
    let s = world
        .lights
        .sample_point(light, Vec2::new(0.3, 0.7))
        .expect("a direction");
    assert_eq!(s.pdf_area, world.lights.pdf_area(&s.point));
    world.set_environment(None);
    assert_eq!(world.lights.len(), before);
}
