//! Tests of the light set: emissive triangles of instanced meshes, punctual lights, sampling
//! densities and emission.

use super::*;
use crate::materials::{Material, Texture, TextureRef};
use crate::sampling::chi2::{chi2_test_labelled, SIGNIFICANCE};
use crate::sampling::Rng;
use crate::scene::{Instance, Mesh};
use glam::{Affine3A, Quat, Vec4};

/// A material emitting `emissive`, one- or two-sided.
fn emitter(emissive: Vec3, double_sided: bool) -> Material {
    Material {
        emissive,
        double_sided,
        ..Material::default()
    }
}

/// A mesh of the given triangles (three fresh vertices each) and per-triangle materials.
fn mesh(triangles: &[[Vec3; 3]], materials: &[u32]) -> Mesh {
    Mesh {
        name: "m".into(),
        positions: triangles.iter().flatten().copied().collect(),
        indices: (0..triangles.len() as u32)
            .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
            .collect(),
        material_of_triangle: materials.to_vec(),
        ..Mesh::default()
    }
}

fn instance(mesh: u32, world_from_object: Affine3A) -> Instance {
    Instance {
        mesh,
        world_from_object,
        name: "i".into(),
    }
}

/// One triangle `tri` emitting 1 (material 0), placed once by `world_from_object`.
fn single_triangle_scene(tri: [Vec3; 3], world_from_object: Affine3A, double: bool) -> Scene {
    Scene {
        meshes: vec![mesh(&[tri], &[0])],
        instances: vec![instance(0, world_from_object)],
        materials: vec![emitter(Vec3::ONE, double)],
        ..Scene::default()
    }
}

fn point_light(kind: PunctualKind, position: Vec3, direction: Vec3) -> PunctualLight {
    PunctualLight {
        name: "p".into(),
        kind,
        intensity: Vec3::new(1.0, 2.0, 3.0),
        position,
        direction,
        range: None,
    }
}

#[test]
fn luminance_weights() {
    assert!((luminance(Vec3::ONE) - 1.0).abs() < 1e-6);
    assert_eq!(luminance(Vec3::Y), 0.7152);
}

#[test]
fn instanced_mesh_gives_one_light_per_placed_triangle() {
    let tri = |x: f32| {
        [
            Vec3::new(x, 0.0, 0.0),
            Vec3::new(x + 1.0, 0.0, 0.0),
            Vec3::new(x, 1.0, 0.0),
        ]
    };
    // Mesh 0: emissive, diffuse, emissive; mesh 1: not emissive at all.
    let scene = Scene {
        meshes: vec![
            mesh(&[tri(0.0), tri(2.0), tri(4.0)], &[0, 1, 0]),
            mesh(&[tri(0.0)], &[1]),
        ],
        instances: vec![
            instance(0, Affine3A::from_translation(Vec3::Z)),
            instance(1, Affine3A::IDENTITY),
            instance(0, Affine3A::from_translation(2.0 * Vec3::Z)),
            instance(0, Affine3A::from_scale(Vec3::splat(2.0))),
        ],
        materials: vec![emitter(Vec3::ONE, false), Material::default()],
        lights: vec![point_light(PunctualKind::Point, Vec3::ZERO, Vec3::NEG_Z)],
        ..Scene::default()
    };
    let lights = LightSet::new(&scene);
    assert_eq!(
        lights.triangle_count(),
        3 * 2,
        "3 emissive instances × 2 emitters"
    );
    assert_eq!(lights.len(), 7);
    assert!(!lights.is_empty());
    for instance in 0..scene.instances.len() as u32 {
        for prim in 0..3 {
            let emits = instance != 1 && prim != 1;
            match lights.light_of_hit(instance, prim) {
                Some(light) => {
                    assert!(
                        emits,
                        "instance {instance} prim {prim} should not be a light"
                    );
                    let t = lights.triangle(light).unwrap();
                    assert_eq!((t.instance, t.prim), (instance, prim));
                    // The world triangle is the placed object triangle.
                    let inst = &scene.instances[instance as usize];
                    let m = &scene.meshes[inst.mesh as usize];
                    let expected = inst
                        .world_from_object
                        .transform_point3(m.positions[m.indices[prim as usize][1] as usize]);
                    assert!((t.p[1] - expected).length() < 1e-6);
                }
                None => assert!(!emits, "instance {instance} prim {prim} should be a light"),
            }
        }
    }
    assert_eq!(lights.light_of_hit(4, 0), None, "instance out of range");
    assert_eq!(lights.light_of_hit(0, 7), None, "prim out of range");
    // The scaled instance has 4× the area.
    let scaled = lights.light_of_hit(3, 0).unwrap();
    assert!((lights.triangle(scaled).unwrap().area - 2.0).abs() < 1e-6);
    // The punctual light follows the triangles.
    assert!(lights.is_delta(6) && !lights.is_delta(5) && !lights.is_delta(7));
    assert_eq!(lights.punctual(6).unwrap().name, "p");
}

#[test]
fn sample_point_is_area_uniform_chi2() {
    // A skewed world triangle (rotated, non-uniformly scaled instance). Uniform by area is
    // uniform in barycentrics: a K×K grid over (b1, b2), with cells cut in half by the
    // diagonal b1 + b2 = 1 and empty beyond it.
    let world_from_object = Affine3A::from_scale_rotation_translation(
        Vec3::new(3.0, 0.5, 1.0),
        Quat::from_rotation_y(0.7),
        Vec3::new(1.0, 2.0, 3.0),
    );
    let tri = [
        Vec3::ZERO,
        Vec3::new(1.0, 0.2, 0.0),
        Vec3::new(0.3, 1.0, 0.4),
    ];
    let scene = single_triangle_scene(tri, world_from_object, false);
    let lights = LightSet::new(&scene);
    let t = *lights.triangle(0).unwrap();
    let world = tri.map(|v| world_from_object.transform_point3(v));
    let area = 0.5 * (world[1] - world[0]).cross(world[2] - world[0]).length();

    const K: usize = 16;
    let n = 400_000;
    let mut rng = Rng::new(23, 0);
    let mut observed = vec![0.0f64; K * K];
    let mut inv_pdf_sum = 0.0f64;
    for _ in 0..n {
        let s = lights.sample_point(0, rng.next_vec2()).unwrap();
        assert!(!s.is_delta);
        assert_eq!(s.pdf_area, lights.pdf_area(&s.point));
        inv_pdf_sum += 1.0 / s.pdf_area as f64;
        let b = s.point.bary;
        assert!(
            b.x >= 0.0 && b.y >= 0.0 && b.x + b.y <= 1.0 + 1e-6,
            "bary {b}"
        );
        let p = (1.0 - b.x - b.y) * world[0] + b.x * world[1] + b.y * world[2];
        assert!(
            (s.point.p - p).length() < 1e-5,
            "point off its barycentrics"
        );
        assert_eq!(s.point.n, t.n);
        let i = ((b.x * K as f32) as usize).min(K - 1);
        let j = ((b.y * K as f32) as usize).min(K - 1);
        observed[i * K + j] += 1.0;
    }
    let expected: Vec<f64> = (0..K * K)
        .map(|c| {
            let (i, j) = (c / K, c % K);
            let fraction = match (i + j + 1).cmp(&K) {
                std::cmp::Ordering::Less => 1.0,
                std::cmp::Ordering::Equal => 0.5,
                std::cmp::Ordering::Greater => 0.0,
            };
            n as f64 * fraction / (K * K) as f64 * 2.0
        })
        .collect();
    let outcome = chi2_test_labelled(&observed, &expected, |c| {
        format!("b1 cell {}, b2 cell {} of {K}", c / K, c % K)
    });
    if let Err(message) = outcome.check(SIGNIFICANCE, 1) {
        panic!("sample_point barycentric histogram: {message}");
    }
    // E[1/pdf_area] = area, and the stored area is the world area.
    let mean = inv_pdf_sum / n as f64;
    assert!(
        (mean / area as f64 - 1.0).abs() < 1e-5 && (t.area / area - 1.0).abs() < 1e-5,
        "expected area {area}, saw E[1/pdf] = {mean} and stored {}",
        t.area
    );
}

/// Monte Carlo estimate of E[1/pdf_solid_angle] over `n` draws of `sample_li` from `q`, with its
/// standard error; every sample's pdf must match `pdf_li_solid_angle`.
fn mean_inverse_pdf(lights: &LightSet, scene: &Scene, q: Vec3, seed: u64, n: usize) -> (f64, f64) {
    let mut rng = Rng::new(seed, 0);
    let (mut sum, mut sum2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let s = lights.sample_li(scene, 0, q, rng.next_vec2()).unwrap();
        let pdf = lights.pdf_li_solid_angle(0, q, &s.point);
        assert!(
            (pdf / s.pdf_solid_angle - 1.0).abs() < 1e-5,
            "pdf_li_solid_angle {pdf} vs sample_li's {}",
            s.pdf_solid_angle
        );
        assert!((s.wi - (s.point.p - q).normalize()).length() < 1e-5);
        assert!((s.dist - (s.point.p - q).length()).abs() < 1e-4);
        let x = 1.0 / s.pdf_solid_angle as f64;
        sum += x;
        sum2 += x * x;
    }
    let mean = sum / n as f64;
    (mean, ((sum2 / n as f64 - mean * mean) / n as f64).sqrt())
}

/// Both checks are z-tests at 4σ (two-sided false-failure probability 6e-5 each), and the
/// sample counts keep σ below 0.25% of Ω, so a 1% bias in the density fails them.
#[test]
fn sample_li_solid_angle_pdf_integrates_to_the_subtended_solid_angle() {
    // The octant triangle seen from the origin spans Ω = π/2 exactly; its winding X, Z, Y
    // faces the origin.
    let octant = [Vec3::X, Vec3::Z, Vec3::Y];
    let scene = single_triangle_scene(octant, Affine3A::IDENTITY, false);
    let lights = LightSet::new(&scene);
    let (mean, sigma) = mean_inverse_pdf(&lights, &scene, Vec3::ZERO, 31, 200_000);
    let expected = std::f64::consts::FRAC_PI_2;
    assert!(
        (mean - expected).abs() < 4.0 * sigma && sigma < 0.0025 * expected,
        "E[1/pdf] expected Ω = {expected}, saw {mean} ± {sigma}"
    );

    // A close, oblique view of a placed triangle, against Van Oosterom–Strackee.
    let tri = [
        Vec3::ZERO,
        Vec3::new(2.0, 0.0, 0.0),
        Vec3::new(0.5, 1.5, 0.0),
    ];
    let world = Affine3A::from_rotation_translation(Quat::from_rotation_x(0.4), Vec3::Y);
    let scene = single_triangle_scene(tri, world, false);
    let lights = LightSet::new(&scene);
    let t = lights.triangle(0).unwrap();
    let q = t.position(Vec2::new(0.3, 0.3)) + 0.25 * t.n + Vec3::new(0.4, 0.0, 0.0);
    let expected = t.solid_angle(q) as f64;
    let (mean, sigma) = mean_inverse_pdf(&lights, &scene, q, 37, 500_000);
    assert!(
        (mean - expected).abs() < 4.0 * sigma && sigma < 0.0025 * expected,
        "E[1/pdf] expected Ω = {expected}, saw {mean} ± {sigma}"
    );
}

#[test]
fn emission_is_one_sided_unless_double_sided() {
    let tri = [Vec3::ZERO, Vec3::X, Vec3::Y]; // front face +z
    for double in [false, true] {
        let scene = single_triangle_scene(tri, Affine3A::IDENTITY, double);
        let lights = LightSet::new(&scene);
        let point = lights.triangle_point(0, Vec2::new(0.25, 0.25)).unwrap();
        assert_eq!(lights.radiance(&scene, &point, Vec3::Z), Vec3::ONE);
        let back = lights.radiance(&scene, &point, Vec3::NEG_Z);
        assert_eq!(back, if double { Vec3::ONE } else { Vec3::ZERO });
        let below = Vec3::new(0.2, 0.2, -1.0);
        let behind = lights.sample_li(&scene, 0, below, Vec2::new(0.3, 0.6));
        assert_eq!(
            behind.is_some(),
            double,
            "receiver behind, double-sided {double}"
        );
        assert!(lights
            .sample_li(&scene, 0, -below, Vec2::new(0.3, 0.6))
            .is_some());
        // Power counts both sides of a double-sided emitter.
        let power = lights.power(&scene, 0);
        assert!(
            (power - if double { 1.0 } else { 0.5 }).abs() < 1e-6,
            "power {power}"
        );
    }
    // A mirroring instance keeps the glTF front face (negative determinant flips winding).
    let mirrored = Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0));
    let scene = single_triangle_scene(tri, mirrored, false);
    let lights = LightSet::new(&scene);
    let point = lights.triangle_point(0, Vec2::new(0.25, 0.25)).unwrap();
    assert_eq!(lights.radiance(&scene, &point, Vec3::Z), Vec3::ONE);
    assert_eq!(lights.radiance(&scene, &point, Vec3::NEG_Z), Vec3::ZERO);
}

#[test]
fn textured_emission_follows_interpolated_uvs() {
    // 2×1 texture, nearest: left texel sRGB 1 in red, right texel sRGB 0.5 in green.
    let mut texture = Texture::new(
        "e",
        2,
        1,
        vec![Vec4::new(1.0, 0.0, 0.0, 1.0), Vec4::new(0.0, 0.5, 0.0, 1.0)],
    )
    .unwrap();
    texture.nearest = true;
    let mut material = emitter(Vec3::splat(2.0), false);
    let mut texture_ref = TextureRef::new(0);
    texture_ref.tex_coord = 1;
    material.emissive_texture = Some(texture_ref);
    let mut m = mesh(&[[Vec3::ZERO, Vec3::X, Vec3::Y]], &[0]);
    // TEXCOORD_1 runs u from 0 at p0 to 1 at p1; TEXCOORD_0 is a decoy.
    m.uvs[0] = Some(vec![Vec2::splat(0.75); 3]);
    m.uvs[1] = Some(vec![
        Vec2::new(0.0, 0.5),
        Vec2::new(1.0, 0.5),
        Vec2::new(0.0, 0.5),
    ]);
    let scene = Scene {
        meshes: vec![m],
        instances: vec![instance(0, Affine3A::IDENTITY)],
        materials: vec![material],
        textures: vec![texture],
        ..Scene::default()
    };
    let lights = LightSet::new(&scene);
    let left = lights.triangle_point(0, Vec2::new(0.1, 0.3)).unwrap();
    let right = lights.triangle_point(0, Vec2::new(0.8, 0.1)).unwrap();
    assert_eq!(
        lights.radiance(&scene, &left, Vec3::Z),
        Vec3::new(2.0, 0.0, 0.0)
    );
    let g = 2.0 * crate::materials::texture::srgb_to_linear(0.5);
    let seen = lights.radiance(&scene, &right, Vec3::Z);
    assert!(
        (seen - Vec3::new(0.0, g, 0.0)).length() < 1e-6,
        "expected green {g}, saw {seen}"
    );
    // The power integrates the emission over the triangle: u = b1 < ½ (the red texel) on ¾
    // of its area, the green texel on ¼ (the quadrature's four points split the same way).
    let expected = 0.5 * (0.75 * luminance(Vec3::new(2.0, 0.0, 0.0)) + 0.25 * luminance(seen));
    let power = lights.power(&scene, 0);
    assert!(
        (power - expected).abs() < 1e-5,
        "power expected {expected}, saw {power}"
    );
    assert_eq!(lights.powers(&scene), vec![power]);
    // Uniform emitter sampling keeps the texture's mean: 0.5 × luminance(2 · mean texel).
    let uniform = LightSet::with_emitter_sampling(&scene, EmitterSampling::Uniform);
    let mean = Vec3::new(1.0, crate::materials::texture::srgb_to_linear(0.5), 0.0);
    let expected = 0.5 * luminance(mean);
    let power = uniform.power(&scene, 0);
    assert!(
        (power - expected).abs() < 1e-5,
        "uniform: power expected {expected}, saw {power}"
    );
}

#[test]
fn punctual_lights_are_delta_points() {
    let spot = PunctualKind::Spot {
        inner_cone_angle: 0.2,
        outer_cone_angle: 0.5,
    };
    let scene = Scene {
        lights: vec![
            point_light(PunctualKind::Point, Vec3::new(0.0, 3.0, 0.0), Vec3::NEG_Y),
            point_light(spot, Vec3::new(0.0, 3.0, 0.0), Vec3::NEG_Y),
            point_light(PunctualKind::Directional, Vec3::ZERO, Vec3::NEG_Y),
        ],
        ..Scene::default()
    };
    let lights = LightSet::new(&scene);
    assert_eq!((lights.len(), lights.triangle_count()), (3, 0));
    let q = Vec3::new(0.0, 1.0, 0.0);
    for light in 0..3 {
        let s = lights
            .sample_li(&scene, light, q, Vec2::new(0.4, 0.9))
            .unwrap();
        assert!(s.is_delta && s.pdf_solid_angle == 1.0);
        assert_eq!(s.wi, Vec3::Y);
        assert_eq!(lights.pdf_li_solid_angle(light, q, &s.point), 0.0);
        assert_eq!(lights.pdf_area(&s.point), 1.0);
        let expected = if light == 2 {
            assert_eq!(s.dist, f32::INFINITY);
            Vec3::new(1.0, 2.0, 3.0)
        } else {
            assert!((s.dist - 2.0).abs() < 1e-6);
            Vec3::new(1.0, 2.0, 3.0) / 4.0
        };
        assert!(
            (s.li - expected).length() < 1e-6,
            "light {light}: li {}",
            s.li
        );
        // Re-evaluating the stored point elsewhere gives the same light.
        let again = lights.li(&scene, &s.point, q).unwrap();
        assert_eq!((again.wi, again.li), (s.wi, s.li));
        assert_eq!(lights.radiance(&scene, &s.point, -s.wi), Vec3::ZERO);
    }
    // Outside the spot's cone nothing arrives.
    let aside = Vec3::new(3.0, 1.0, 0.0);
    assert!(lights.sample_li(&scene, 1, aside, Vec2::ZERO).is_none());
    assert!(lights.sample_li(&scene, 0, aside, Vec2::ZERO).is_some());
    assert!(lights.sample_point(3, Vec2::ZERO).is_none());
    let beyond = LightPoint {
        light: 3,
        bary: Vec2::ZERO,
        p: Vec3::ZERO,
        n: Vec3::Z,
    };
    assert_eq!(lights.pdf_area(&beyond), 0.0);
    // No geometry: the directional light has no power.
    assert_eq!(lights.power(&scene, 2), 0.0);
    let point_power = 4.0 * std::f32::consts::PI * luminance(Vec3::new(1.0, 2.0, 3.0));
    assert!((lights.power(&scene, 0) - point_power).abs() < 1e-4);
}

#[test]
fn build_skips_invalid_input() {
    let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let mut scene = Scene {
        meshes: vec![mesh(
            &[tri, [Vec3::ZERO, Vec3::X, 2.0 * Vec3::X], tri],
            &[0, 0, 9],
        )],
        instances: vec![
            instance(0, Affine3A::IDENTITY),
            instance(5, Affine3A::IDENTITY),
            instance(0, Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0))),
            instance(0, Affine3A::from_translation(Vec3::splat(f32::NAN))),
        ],
        materials: vec![emitter(Vec3::ONE, false)],
        ..Scene::default()
    };
    scene.meshes[0].indices.push([0, 1, 99]);
    scene.meshes[0].material_of_triangle.push(0);
    let lights = LightSet::new(&scene);
    // Only triangle 0 of instance 0: the collinear one, the one with an unknown material,
    // the one with a vertex out of range, and the unusable instances are skipped.
    assert_eq!(lights.len(), 1);
    assert_eq!(lights.light_of_hit(0, 0), Some(0));
    assert_eq!(lights.light_of_hit(2, 0), None);
}
