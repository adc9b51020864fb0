use super::*;
use crate::lights::{EmitterSampling, LightPoint, LightSet};
use crate::materials::{Material, Texture, TextureRef};
use crate::sampling::chi2::{chi2_test, chi2_test_labelled, SIGNIFICANCE};
use crate::sampling::Rng;
use crate::scene::Instance;
use crate::world::tests::{scene_of, uv_quad};
use glam::{Affine3A, Vec4};

/// Chi-square tests in this file (Šidák).
const TESTS: u32 = 3;

/// A `size`² texture, black except texel `(x, y)` of raw value `v` (white).
pub(crate) fn one_texel(size: u32, x: u32, y: u32, v: f32) -> Texture {
    let mut texels = vec![Vec4::new(0.0, 0.0, 0.0, 1.0); (size * size) as usize];
    texels[(y * size + x) as usize] = Vec4::new(v, v, v, 1.0);
    Texture::new("one texel", size, size, texels).expect("texture")
}

/// A one-sided emitter of radiance factor `le` with emissive texture 0.
fn emitter(le: f32) -> Material {
    Material {
        emissive: Vec3::splat(le),
        emissive_texture: Some(TextureRef::new(0)),
        ..Material::default()
    }
}

/// The unit square at z = 0 (uvs over [0, 1]², two triangles: light 0 has u > v), textured by
/// `texture`.
fn textured_square(texture: Texture) -> Scene {
    let mut mesh = Mesh::default();
    uv_quad(&mut mesh, Vec3::ZERO, Vec3::X, Vec3::Y, 0);
    scene_of(mesh, vec![emitter(2.0)], vec![texture])
}

#[test]
fn cells_tile_the_triangle() {
    let mut rng = Rng::new(12, 1);
    for n in [1u32, 2, 3, 5, 64] {
        for cell in 0..cell_count(n) {
            for _ in 0..8 {
                let b = cell_point(n, cell, rng.next_vec2());
                assert!(
                    b.x >= 0.0 && b.y >= 0.0 && b.x + b.y <= 1.0 + 1e-6,
                    "n {n} cell {cell}: {b} outside the triangle"
                );
                assert_eq!(cell_of(n, b), cell, "n {n}: {b}");
            }
        }
    }
    // Congruent cells: area-uniform points fall in every cell alike (chi-square).
    let n = 7;
    let mut observed = vec![0.0; cell_count(n)];
    let draws = 98_000;
    for _ in 0..draws {
        let b = sample_uniform_triangle(rng.next_vec2());
        observed[cell_of(n, Vec2::new(b.y, b.z))] += 1.0;
    }
    let expected = vec![draws as f64 / observed.len() as f64; observed.len()];
    if let Err(e) = chi2_test(&observed, &expected).check(SIGNIFICANCE, TESTS) {
        panic!("cells are not of equal area: {e}");
    }
}

/// Per bin of the grid of side `2n` (which refines the cells, so the density is constant on
/// each bin): the bin's barycentric centroid.
fn bin_centroids(n: u32) -> Vec<Vec2> {
    (0..cell_count(2 * n))
        .map(|b| cell_point(2 * n, b, Vec2::splat(2.0 / 3.0)))
        .collect()
}

/// A texture black except one bright texel, bilinear: sampled points follow `pdf_area`
/// (chi-square over bins finer than the cells, expected counts from `pdf_area` at each bin's
/// centroid), `∫ pdf dA = 1`, the bright texel's cells hold most of the probability, and every
/// point keeps at least the defensive density. Negative control: the uniform density claimed
/// for the same points fails.
#[test]
fn one_bright_texel_pdf_is_consistent() {
    let scene = textured_square(one_texel(8, 5, 2, 1.0));
    let lights = LightSet::new(&scene);
    let stats = lights.texel_stats();
    // 32 texels per triangle: 6 cells per side; the other triangle (u < v) is dark even
    // through the bilinear filter, so it keeps uniform sampling.
    assert_eq!((stats.emitters, stats.cells), (1, 36), "{stats:?}");
    let tri = *lights.triangle(0).expect("light 0");
    let area = f64::from(tri.area);
    let n = 6;
    let centroids = bin_centroids(n);
    let bin_area = area / cell_count(2 * n) as f64;
    let pdf_at = |bary: Vec2| {
        let point = lights.triangle_point(0, bary).expect("triangle");
        f64::from(lights.pdf_area(&point))
    };
    // ∫ pdf dA over the bins (exact: the density is constant on each).
    let integral: f64 = centroids.iter().map(|&b| pdf_at(b) * bin_area).sum();
    assert!((integral - 1.0).abs() < 1e-5, "∫ pdf dA = {integral}");
    let floor = centroids
        .iter()
        .map(|&b| pdf_at(b) * area)
        .fold(f64::MAX, f64::min);
    assert!(
        floor >= 0.999 * DEFENSIVE,
        "density {floor}/area below the defensive floor"
    );
    let peak = centroids
        .iter()
        .map(|&b| pdf_at(b) * area)
        .fold(0.0, f64::max);
    assert!(
        peak > 5.0,
        "the bright texel's cells are not favoured: {peak}"
    );

    let draws = 200_000;
    let mut observed = vec![0.0; centroids.len()];
    let mut rng = Rng::new(40, 2);
    for _ in 0..draws {
        let s = lights.sample_point(0, rng.next_vec2()).expect("sample");
        assert_eq!(s.pdf_area, lights.pdf_area(&s.point));
        assert!((s.point.p - tri.position(s.point.bary)).length() < 1e-6);
        observed[cell_of(2 * n, s.point.bary)] += 1.0;
    }
    let label = |k: usize| format!("bin {k} at {}", centroids[k]);
    let expected: Vec<f64> = centroids
        .iter()
        .map(|&b| draws as f64 * pdf_at(b) * bin_area)
        .collect();
    if let Err(e) = chi2_test_labelled(&observed, &expected, label).check(SIGNIFICANCE, TESTS) {
        panic!("points do not follow pdf_area: {e}");
    }
    let uniform = vec![draws as f64 / centroids.len() as f64; centroids.len()];
    assert!(
        chi2_test(&observed, &uniform)
            .check(SIGNIFICANCE, TESTS)
            .is_err(),
        "negative control: the uniform density passed for texel-sampled points"
    );
}

/// Powers: a constant texture gives exactly area · luminance; one bright texel (nearest) gives
/// about the texel's area times its luminance to its triangle and the floor to the other;
/// uniform emitter sampling keeps the texture's mean and no tables.
#[test]
fn powers_follow_the_covered_texels() {
    let le = 2.0f32;
    let mut constant = Texture::new("c", 4, 4, vec![Vec4::splat(0.5); 16]).expect("texture");
    constant.nearest = true;
    let lights = LightSet::new(&textured_square(constant.clone()));
    let scene = textured_square(constant);
    let want = 0.5 * le * crate::materials::srgb_to_linear(0.5);
    for l in 0..2 {
        let got = lights.power(&scene, l);
        assert!((got / want - 1.0).abs() < 1e-5, "constant: {got} vs {want}");
    }

    let mut texture = one_texel(8, 5, 2, 1.0);
    texture.nearest = true;
    let scene = textured_square(texture);
    let lights = LightSet::new(&scene);
    let exact = le / 64.0;
    let bright = lights.power(&scene, 0);
    assert!(
        (bright / exact - 1.0).abs() < 0.3,
        "bright triangle: {bright} vs {exact}"
    );
    let floor = 0.5 * POWER_FLOOR * le / 64.0;
    let dark = lights.power(&scene, 1);
    assert!((dark / floor - 1.0).abs() < 1e-4, "dark: {dark} vs {floor}");
    assert_eq!(lights.powers(&scene), vec![bright, dark]);

    let uniform = LightSet::with_emitter_sampling(&scene, EmitterSampling::Uniform);
    assert_eq!(uniform.texel_stats(), Default::default());
    let mean = 0.5 * le / 64.0;
    for l in 0..2 {
        assert!((uniform.power(&scene, l) / mean - 1.0).abs() < 1e-5);
        let s = uniform
            .sample_point(l, Vec2::new(0.3, 0.6))
            .expect("sample");
        assert_eq!(s.pdf_area, 2.0);
    }
}

/// Switching a light set's emitter sampling gives the set built with it: the same powers,
/// texel tables, samples and densities, there and back; the set keeps its environment.
#[test]
fn set_emitter_sampling_is_the_set_built_with_it() {
    let mut texture = one_texel(8, 5, 2, 1.0);
    texture.nearest = true;
    let scene = textured_square(texture);
    let same = |a: &LightSet, b: &LightSet, what: &str| {
        assert_eq!(a.emitter_sampling(), b.emitter_sampling(), "{what}");
        assert_eq!(a.powers(&scene), b.powers(&scene), "{what}");
        assert_eq!(a.texel_stats(), b.texel_stats(), "{what}");
        let mut rng = Rng::new(7, 0);
        for _ in 0..64 {
            let (l, u) = (
                rng.next_u32() % 2,
                Vec2::new(rng.next_f32(), rng.next_f32()),
            );
            let (sa, sb) = (a.sample_point(l, u), b.sample_point(l, u));
            assert_eq!(sa, sb, "{what}: light {l}, u {u}");
            if let Some(s) = sa {
                assert_eq!(a.pdf_area(&s.point), b.pdf_area(&s.point), "{what}");
            }
        }
    };
    let texel = LightSet::new(&scene);
    let uniform = LightSet::with_emitter_sampling(&scene, EmitterSampling::Uniform);
    let mut switched = texel.clone();
    switched.set_emitter_sampling(&scene, EmitterSampling::Uniform);
    same(&switched, &uniform, "texel to uniform");
    switched.set_emitter_sampling(&scene, EmitterSampling::Texel);
    same(&switched, &texel, "and back");
    // Negative control: the two samplings differ on this emitter.
    assert_ne!(texel.powers(&scene), uniform.powers(&scene));

    let env = crate::lights::Environment::constant(Vec3::ONE).expect("sky");
    switched.set_environment(&scene, Some(env));
    switched.set_emitter_sampling(&scene, EmitterSampling::Uniform);
    assert_eq!(
        switched.environment_light(),
        Some(2),
        "the environment stays"
    );
}

/// Instances of one textured mesh share its tables (the density in barycentric space is the
/// instances'); a huge footprint is capped at MAX_CELLS_PER_SIDE; an untextured scene has no
/// table and its emitters keep the uniform density.
#[test]
fn tables_are_shared_capped_and_absent_without_textures() {
    let mut scene = textured_square(one_texel(8, 5, 2, 1.0));
    scene.instances.push(Instance {
        mesh: 0,
        world_from_object: Affine3A::from_scale(Vec3::splat(3.0)),
        name: "big".into(),
    });
    let lights = LightSet::new(&scene);
    assert_eq!(lights.triangle_count(), 4);
    // The bright triangle's table, once for both instances.
    assert_eq!(lights.texel_stats().emitters, 1);
    let bary = Vec2::new(0.7, 0.2);
    let small = lights.pdf_area(&lights.triangle_point(0, bary).expect("light 0"));
    let big = lights.pdf_area(&lights.triangle_point(2, bary).expect("light 2"));
    assert!(
        (small / (9.0 * big) - 1.0).abs() < 1e-5,
        "{small} vs 9 × {big}"
    );

    // uvs over 100 × 100 repeats of the texture: 64 cells per side.
    if let Some(uvs) = scene.meshes[0].uvs[0].as_mut() {
        uvs.iter_mut().for_each(|uv| *uv *= 100.0);
    }
    scene.instances.truncate(1);
    let stats = LightSet::new(&scene).texel_stats();
    assert_eq!((stats.emitters, stats.cells), (2, 2 * 4096), "{stats:?}");
    println!(
        "capped: {} bytes for {} emitters",
        stats.bytes, stats.emitters
    );
    assert!(stats.bytes < 2 * (4 * 4097 + 64), "{stats:?}");

    let mut plain = scene.clone();
    plain.materials[0].emissive_texture = None;
    let lights = LightSet::new(&plain);
    assert_eq!(lights.texel_stats(), Default::default());
    let point = LightPoint {
        light: 0,
        bary,
        p: Vec3::ZERO,
        n: Vec3::Z,
    };
    assert_eq!(lights.pdf_area(&point), 2.0);
}
