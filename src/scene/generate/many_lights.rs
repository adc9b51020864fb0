//! The many-light benchmark scene: a night-time plaza of small hanging lanterns.

use std::f32::consts::{PI, TAU};

use glam::{Vec2, Vec3};

use super::{
    add_mesh, add_static, diffuse, look_at, place, triangle_around, uniform_in, unit_cube,
    EmitterPalette, GrownBox, MeshBuilder, OrientedBox,
};
use crate::sampling::Rng;
use crate::scene::Scene;

/// Total emitted power (luminance, W) of [`many_lights`], whatever the triangle count.
pub const MANY_LIGHTS_POWER: f32 = 3000.0;

/// Circumradius (m) of a [`many_lights`] triangle when there are 1000 of them; it shrinks with
/// the square root of the count so that the emitters' total area stays the same.
const MANY_LIGHTS_RADIUS_AT_1K: f32 = 0.15;

/// Least distance (m) between a [`many_lights`] triangle and a box: lanterns hang in the open,
/// not against walls (a light a few millimetres from a wall makes a spot too small and bright
/// for any light sampler to matter against pixel antialiasing).
const MANY_LIGHTS_CLEARANCE: f32 = 0.75;

/// Largest angle (radians, 10°) between a [`many_lights`] triangle's emitting side and straight
/// down: the one-sided lanterns shine downward, so the "overview" camera above them sees only
/// their backs, never their emission (every pixel then measures reflected light).
const MANY_LIGHTS_MAX_TILT: f32 = 10.0 * PI / 180.0;
/// A procedural many-light scene for benchmarks, with exactly `emissive_triangles` emissive
/// triangles: a night-time plaza of many small hanging lanterns.
///
/// A 60 m × 60 m ground and up to 64 boxes (a jittered 8 × 8 grid over x, z ∈ [−21, 21] m,
/// some left out, heights 0.5–4.5 m) among small triangles scattered over x, z ∈ [−26, 26] m in
/// a layer y ∈ [1, 3] m, at least 0.75 m from every box. Each triangle emits from one side only,
/// facing downward within 10° (uniform in that cone), and takes one of 8 hues at one of 16
/// radiance levels log-uniform over two decades, so power-proportional light selection matters.
/// The lighting is local, as in production many-light scenes (streets, markets, sets strung
/// with practicals): a shading point is lit mostly by the few lanterns within a metre or two
/// and its visible neighbourhood, which is what light selection by power alone cannot find.
///
/// Triangle sizes shrink with the square root of the count, so the emitters cover the same
/// share of the view at every count, and radiances are scaled so that the total emitted power
/// is [`MANY_LIGHTS_POWER`]: images at different counts are comparable. Everything depends
/// only on `(emissive_triangles, seed)`.
///
/// The lights are one mesh built without per-triangle allocation (1M triangles build in a
/// fraction of a second in release builds). The camera is "overview", looking down over the
/// plaza so that most pixels see lit surfaces.
pub fn many_lights(emissive_triangles: usize, seed: u64) -> Scene {
    let mut scene = Scene::default();
    scene.materials.push(diffuse("ground", Vec3::splat(0.6)));
    scene
        .materials
        .push(diffuse("occluder", Vec3::new(0.7, 0.68, 0.65)));
    let (ground, occluder) = (0, 1);

    let mut plane = MeshBuilder::new("ground");
    plane.rect(Vec3::ZERO, Vec3::Y, Vec3::Z, 30.0, 30.0, ground);
    add_static(&mut scene, plane.finish());

    // Occluders: a jittered grid of boxes.
    let mut layout = Rng::new(seed, 0x6C61_796F_7574);
    let mut boxes = Vec::new();
    for gx in 0..8 {
        for gz in 0..8 {
            if layout.next_f32() < 0.3 {
                continue;
            }
            let height = 0.5 + 4.0 * layout.next_f32();
            let half = Vec3::new(
                0.5 + 0.75 * layout.next_f32(),
                0.5 * height,
                0.5 + 0.75 * layout.next_f32(),
            );
            let jitter = 1.5 * (layout.next_vec2() - Vec2::splat(0.5));
            let center = Vec3::new(
                -21.0 + 6.0 * gx as f32 + jitter.x,
                0.5 * height,
                -21.0 + 6.0 * gz as f32 + jitter.y,
            );
            let yaw = TAU * layout.next_f32();
            boxes.push(OrientedBox { center, half, yaw });
        }
    }
    let cube = add_mesh(&mut scene, unit_cube("cube", occluder));
    for (i, b) in boxes.iter().enumerate() {
        place(
            &mut scene,
            cube,
            b.world_from_unit_cube(),
            &format!("box{i}"),
        );
    }

    // Lights: equilateral-ish triangles around random centres, random orientation.
    let n = emissive_triangles;
    let radius = (MANY_LIGHTS_RADIUS_AT_1K * (1000.0 / n.max(1) as f32).sqrt()).clamp(0.002, 1.0);
    let palette = EmitterPalette {
        first: scene.materials.len() as u32,
        decades: 2.0,
    };
    let mut rng = Rng::new(seed, 0x6C69_6768_7473);
    let mut lights = MeshBuilder::with_capacity("lights", 3 * n, n);
    let (lo, hi) = (Vec3::new(-26.0, 1.0, -26.0), Vec3::new(26.0, 3.0, 26.0));
    // Σ π·A·(relative radiance): the power at relative radiance 1 per unit luminance.
    let mut weighted_area = 0f64;
    let keep_out: Vec<GrownBox> = boxes
        .iter()
        .map(|b| b.grown(MANY_LIGHTS_CLEARANCE + radius))
        .collect();
    for _ in 0..n {
        let mut center = uniform_in(&mut rng, lo, hi);
        for _ in 0..32 {
            if !keep_out.iter().any(|b| b.contains(center)) {
                break;
            }
            center = uniform_in(&mut rng, lo, hi);
        }
        // Uniform over the downward cone of half-angle MANY_LIGHTS_MAX_TILT.
        let cos_theta = -(1.0 - (1.0 - MANY_LIGHTS_MAX_TILT.cos()) * rng.next_f32());
        let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
        let phi = TAU * rng.next_f32();
        let normal = Vec3::new(sin_theta * phi.cos(), cos_theta, sin_theta * phi.sin());
        let corners = triangle_around(center, normal, radius, &mut rng);
        let (material, level) = palette.pick(&mut rng);
        let area = 0.5
            * (corners[1] - corners[0])
                .cross(corners[2] - corners[0])
                .length();
        weighted_area += f64::from(PI * area * level);
        let i0 = lights.vertex_without_uv(corners[0], normal);
        let i1 = lights.vertex_without_uv(corners[1], normal);
        let i2 = lights.vertex_without_uv(corners[2], normal);
        lights.triangle([i0, i1, i2], material);
    }
    let scale = if weighted_area > 0.0 {
        (f64::from(MANY_LIGHTS_POWER) / weighted_area) as f32
    } else {
        1.0
    };
    palette.push_materials(&mut scene.materials, "light", scale);
    if n > 0 {
        add_static(&mut scene, lights.finish());
    }

    scene.cameras.push(look_at(
        "overview",
        Vec3::new(0.0, 16.0, 28.0),
        Vec3::new(0.0, 0.0, 2.0),
        45.0,
    ));
    scene
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::generate::luminance;
    use crate::scene::generate::tests::{check_well_formed, emissive_world_triangles};
    use glam::Affine3A;

    #[test]
    fn many_lights_has_exactly_n_emissive_triangles() {
        for n in [0usize, 1, 7, 1000, 20_000] {
            let scene = many_lights(n, 5);
            let emissive = emissive_world_triangles(&scene);
            assert_eq!(emissive.len(), n, "many_lights({n}) emissive triangles");
            for (p, _) in &emissive {
                assert!(p.iter().all(|v| v.is_finite()));
                let area = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
                assert!(area > 1e-7, "degenerate light triangle {p:?}");
            }
            check_well_formed("many_lights", &scene);
        }
    }

    /// Luminance power Σ π·A·L over the emissive triangles (one-sided, untextured).
    fn emitted_power(scene: &Scene) -> f64 {
        emissive_world_triangles(scene)
            .iter()
            .map(|(p, m)| {
                let area = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
                let l = luminance(scene.materials[*m as usize].emissive);
                f64::from(PI * area * l)
            })
            .sum()
    }

    #[test]
    fn many_lights_power_is_independent_of_count() {
        for n in [100usize, 10_000, 100_000] {
            let power = emitted_power(&many_lights(n, 9));
            let expected = f64::from(MANY_LIGHTS_POWER);
            assert!(
                (power / expected - 1.0).abs() < 1e-3,
                "many_lights({n}): expected power {expected} W, got {power} W"
            );
        }
    }

    #[test]
    fn many_lights_intensities_span_two_decades() {
        let scene = many_lights(5000, 1);
        let lum: Vec<f32> = emissive_world_triangles(&scene)
            .iter()
            .map(|(_, m)| luminance(scene.materials[*m as usize].emissive))
            .collect();
        let max = lum.iter().cloned().fold(0.0, f32::max);
        let min = lum.iter().cloned().fold(f32::INFINITY, f32::min);
        assert!(
            (max / min - 100.0).abs() < 0.1,
            "expected radiances over two decades, got ratio {}",
            max / min
        );
        // Every light faces down within the tilt cone (its front normal is the vertex normal).
        let normals = scene.meshes[2].normals.as_ref().expect("light normals");
        let tilted = normals
            .iter()
            .filter(|v| -v.y < MANY_LIGHTS_MAX_TILT.cos() - 1e-5)
            .count();
        assert_eq!(tilted, 0, "lights tilted more than 10° from straight down");
        let min_cos = normals.iter().map(|v| -v.y).fold(1.0f32, f32::min);
        assert!(
            min_cos < 0.99,
            "tilts should fill the cone, the largest is only acos({min_cos})"
        );
    }

    #[test]
    fn lights_stay_out_of_boxes() {
        let scene = many_lights(5000, 2);
        let cube = &scene.meshes[1];
        assert_eq!(cube.name, "cube");
        let boxes: Vec<Affine3A> = scene
            .instances
            .iter()
            .filter(|i| i.mesh == 1)
            .map(|i| i.world_from_object.inverse())
            .collect();
        assert!(!boxes.is_empty());
        let mut inside = 0;
        for (p, _) in emissive_world_triangles(&scene) {
            let c = (p[0] + p[1] + p[2]) / 3.0;
            if boxes
                .iter()
                .any(|b| b.transform_point3(c).abs().max_element() < 0.5)
            {
                inside += 1;
            }
        }
        // Rejection gives up after 32 tries; with boxes covering < 20% of the region the
        // chance of any light inside is negligible.
        assert_eq!(inside, 0, "light centres inside occluders");
    }
}
