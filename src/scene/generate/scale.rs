//! The scale scene: production-sized geometry and light counts, unique or instanced, for
//! measuring memory and time to first pixel (README, "Scale").

use std::f32::consts::{PI, TAU};

use glam::{Affine3A, Vec3};

use super::{
    add_mesh, diffuse, look_at, place, triangle_around, uniform_in, EmitterPalette, MeshBuilder,
};
use crate::sampling::Rng;
use crate::scene::{Mesh, Scene};

/// Side (m) of the square ground the scale scene covers, whatever its instance count.
pub const SCALE_SIDE: f32 = 100.0;

/// Emitted power per square metre of ground (luminance, W/m²): that of the many-light plaza
/// (its 3000 W over about 52 m × 52 m), so that images at every size are alike.
const POWER_PER_AREA: f32 = 1.1;

/// What [`scale`] builds: world triangle counts and how they are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScaleCounts {
    /// Triangles in the world, emitters included (at least 2 + `emissive` per tile).
    pub triangles: usize,
    /// Emissive triangles in the world.
    pub emissive: usize,
    /// 1: one mesh holding every triangle (all unique); k > 1: one tile mesh with 1/k of the
    /// triangles placed k times on a square grid.
    pub instances: usize,
}

/// Errors of [`scale`]: counts it cannot build.
#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum ScaleError {
    /// The counts do not fit the tiles.
    #[error("scale scene: {0}")]
    Counts(String),
}

/// The largest triangle count [`scale`] builds (one mesh's indices must fit `u32` vertices).
pub const SCALE_MAX_TRIANGLES: usize = 1_000_000_000;

/// A ground of [`SCALE_SIDE`] metres, strewn with small diffuse debris triangles lying near it
/// and lit by small one-sided emitters hanging 1–3 m above it facing down (the many-light
/// plaza's lanterns, 8 hues at 16 levels over two decades), with `counts.triangles` world
/// triangles of which `counts.emissive` emit. With `instances` k > 1 the ground is a ⌈√k⌉² grid
/// of tiles of which the first k are filled by instances of one tile mesh; every tile holds
/// `triangles / k` triangles of which `emissive / k` emit, so the world counts are k times
/// those (the remainders are dropped). Deterministic in `(counts, seed)`. The camera "overview"
/// looks down over the whole ground.
pub fn scale(counts: ScaleCounts, seed: u64) -> Result<Scene, ScaleError> {
    let k = counts.instances;
    if k == 0 {
        return Err(ScaleError::Counts("--instances must be at least 1".into()));
    }
    if counts.triangles > SCALE_MAX_TRIANGLES {
        return Err(ScaleError::Counts(format!(
            "{} triangles is more than {SCALE_MAX_TRIANGLES}",
            counts.triangles
        )));
    }
    let (tile_triangles, tile_emissive) = (counts.triangles / k, counts.emissive / k);
    if tile_triangles < tile_emissive + 2 {
        return Err(ScaleError::Counts(format!(
            "{} triangles in {k} tiles leave no room for the ground and {} emitters per tile",
            counts.triangles, tile_emissive
        )));
    }
    let grid = (k as f64).sqrt().ceil() as usize;
    let side = SCALE_SIDE / grid as f32;
    let mut scene = Scene::default();
    scene.materials.push(diffuse("ground", Vec3::splat(0.5)));
    scene
        .materials
        .push(diffuse("debris", Vec3::new(0.6, 0.55, 0.45)));
    let palette = EmitterPalette {
        first: 2,
        decades: 2.0,
    };
    let (mesh, weighted_area) = tile(side, tile_triangles, tile_emissive, &palette, seed);
    // Luminance per unit relative radiance that gives the ground its power per area.
    let power = POWER_PER_AREA * side * side;
    let radiance_scale = if weighted_area > 0.0 {
        (f64::from(power) / weighted_area) as f32
    } else {
        1.0
    };
    palette.push_materials(&mut scene.materials, "light", radiance_scale);
    let mesh = add_mesh(&mut scene, mesh);
    for i in 0..k {
        let (gx, gz) = ((i % grid) as f32, (i / grid) as f32);
        let offset = Vec3::new(
            -0.5 * SCALE_SIDE + (gx + 0.5) * side,
            0.0,
            -0.5 * SCALE_SIDE + (gz + 0.5) * side,
        );
        place(
            &mut scene,
            mesh,
            Affine3A::from_translation(offset),
            &format!("tile{i}"),
        );
    }
    scene.cameras.push(look_at(
        "overview",
        Vec3::new(0.0, 0.45 * SCALE_SIDE, 0.6 * SCALE_SIDE),
        Vec3::ZERO,
        50.0,
    ));
    Ok(scene)
}

/// One square tile of side `side` around the origin: its ground (2 triangles), `emissive`
/// lanterns and `triangles − emissive − 2` debris triangles; and Σ π·A·(relative radiance) of its
/// lanterns.
fn tile(
    side: f32,
    triangles: usize,
    emissive: usize,
    palette: &EmitterPalette,
    seed: u64,
) -> (Mesh, f64) {
    let debris = triangles - emissive - 2;
    let mut mesh = MeshBuilder::with_capacity("tile", 4 + 3 * (triangles - 2), triangles);
    let h = 0.5 * side;
    let ground = [
        Vec3::new(-h, 0.0, -h),
        Vec3::new(-h, 0.0, h),
        Vec3::new(h, 0.0, h),
        Vec3::new(h, 0.0, -h),
    ]
    .map(|p| mesh.vertex_without_uv(p, Vec3::Y));
    mesh.triangle([ground[0], ground[1], ground[2]], 0);
    mesh.triangle([ground[0], ground[2], ground[3]], 0);

    // Sizes keep the emitters' and the debris' share of the ground at every count: a
    // circumradius of 0.15 m at one emitter per 2.7 m² (the plaza's 1000), 3 cm debris at one
    // per 0.01 m².
    let area = side * side;
    let light_radius = (0.15 * (area / (2.7 * emissive.max(1) as f32)).sqrt()).clamp(0.002, 1.0);
    let debris_radius = (0.03 * (area / (100.0 * debris.max(1) as f32)).sqrt()).clamp(0.001, 0.5);
    let mut rng = Rng::new(seed, 0x0073_6361_6c65);
    let mut weighted_area = 0f64;
    let margin = h - light_radius.max(debris_radius);
    for _ in 0..emissive {
        let center = uniform_in(
            &mut rng,
            Vec3::new(-margin, 1.0, -margin),
            Vec3::new(margin, 3.0, margin),
        );
        // Facing down within 10°, uniform in that cone.
        let max_tilt = 10f32.to_radians();
        let cos_theta = -(1.0 - (1.0 - max_tilt.cos()) * rng.next_f32());
        let normal = cone_direction(cos_theta, TAU * rng.next_f32());
        let corners = triangle_around(center, normal, light_radius, &mut rng);
        let (material, level) = palette.pick(&mut rng);
        let a = 0.5
            * (corners[1] - corners[0])
                .cross(corners[2] - corners[0])
                .length();
        weighted_area += f64::from(PI * a * level);
        let v = corners.map(|c| mesh.vertex_without_uv(c, normal));
        mesh.triangle(v, material);
    }
    for _ in 0..debris {
        let center = uniform_in(
            &mut rng,
            Vec3::new(-margin, 0.0, -margin),
            Vec3::new(margin, 0.2, margin),
        );
        // Any orientation with an upward normal.
        let normal = cone_direction(rng.next_f32(), TAU * rng.next_f32());
        let corners = triangle_around(center, normal, debris_radius, &mut rng);
        let v = corners.map(|c| mesh.vertex_without_uv(c, normal));
        mesh.triangle(v, 1);
    }
    (mesh.finish(), weighted_area)
}

/// The unit direction at polar cosine `cos_theta` from +Y and azimuth `phi`.
fn cone_direction(cos_theta: f32, phi: f32) -> Vec3 {
    let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    Vec3::new(sin_theta * phi.cos(), cos_theta, sin_theta * phi.sin())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::generate::tests::{check_well_formed, emissive_world_triangles};

    #[test]
    fn counts_are_exact_unique_and_instanced() {
        for (instances, triangles, emissive) in [(1usize, 5000usize, 600usize), (4, 5000, 600)] {
            let counts = ScaleCounts {
                triangles,
                emissive,
                instances,
            };
            let scene = scale(counts, 3).expect("scale scene");
            check_well_formed("scale", &scene);
            assert_eq!(scene.meshes.len(), 1);
            assert_eq!(scene.instances.len(), instances);
            assert_eq!(scene.world_triangle_count(), triangles);
            let lights = emissive_world_triangles(&scene);
            assert_eq!(lights.len(), emissive);
            // Every instance stays on the ground.
            for (p, _) in &lights {
                for v in p {
                    assert!(v.x.abs() <= 0.5 * SCALE_SIDE && v.z.abs() <= 0.5 * SCALE_SIDE);
                    assert!((0.9..=3.2).contains(&v.y), "{v}");
                }
            }
        }
    }

    #[test]
    fn power_per_area_is_the_same_unique_and_instanced() {
        let power = |instances| {
            let scene = scale(
                ScaleCounts {
                    triangles: 4000,
                    emissive: 1600,
                    instances,
                },
                5,
            )
            .expect("scale scene");
            emissive_world_triangles(&scene)
                .iter()
                .map(|(p, m)| {
                    let a = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
                    let l = crate::lights::luminance(scene.materials[*m as usize].emissive);
                    f64::from(PI * a * l)
                })
                .sum::<f64>()
        };
        let expected = f64::from(POWER_PER_AREA * SCALE_SIDE * SCALE_SIDE);
        for k in [1, 16] {
            let p = power(k);
            assert!((p / expected - 1.0).abs() < 1e-3, "{k} instances: {p} W");
        }
    }

    #[test]
    fn impossible_counts_are_errors() {
        let err = |triangles, emissive, instances| {
            scale(
                ScaleCounts {
                    triangles,
                    emissive,
                    instances,
                },
                1,
            )
            .expect_err("should fail")
            .to_string()
        };
        assert!(err(10, 1, 0).contains("at least 1"));
        assert!(err(10, 9, 1).contains("no room"));
        assert!(err(SCALE_MAX_TRIANGLES + 1, 1, 1).contains("more than"));
    }
}
