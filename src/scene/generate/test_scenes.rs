//! The small named test scenes, checked in as glTF files under `scenes/` (see
//! [`test_scenes`](fn@super::test_scenes)).

use std::f32::consts::{PI, TAU};

use glam::{Affine3A, Quat, Vec3, Vec4};

use super::{
    add_mesh, add_static, dielectric, diffuse, emitter, look_at, metal, place, room, uniform_in,
    unit_cube, with_luminance, EmitterPalette, MeshBuilder, OrientedBox, HUES,
};
use crate::materials::{Material, Texture, TextureRef, WrapMode};
use crate::sampling::Rng;
use crate::scene::{PunctualKind, PunctualLight, Scene};

/// The classic Cornell box, 2 m on a side: diffuse red left wall, green right wall, white
/// floor, ceiling and back wall (albedos of the measured box), an open front, one
/// 0.47 m × 0.38 m emitter just below the ceiling (radiance (17, 12, 4), the usual ratio of
/// light to box area) and two white boxes that are one unit-cube mesh instanced twice. Camera
/// "cornell" (39.3° vertical field of view, square framing).
pub fn cornell_box() -> Scene {
    let mut scene = Scene::default();
    let m = &mut scene.materials;
    m.push(diffuse("white", Vec3::new(0.725, 0.71, 0.68)));
    m.push(diffuse("red", Vec3::new(0.63, 0.065, 0.05)));
    m.push(diffuse("green", Vec3::new(0.14, 0.45, 0.091)));
    m.push(emitter("light", Vec3::new(17.0, 12.0, 4.0)));
    let (white, red, green, light) = (0, 1, 2, 3);

    let mut walls = MeshBuilder::new("walls");
    let c = Vec3::new(0.0, 1.0, 0.0);
    walls.rect(Vec3::new(0.0, 0.0, 0.0), Vec3::Y, Vec3::Z, 1.0, 1.0, white);
    walls.rect(
        Vec3::new(0.0, 2.0, 0.0),
        Vec3::NEG_Y,
        Vec3::X,
        1.0,
        1.0,
        white,
    );
    walls.rect(Vec3::new(0.0, 1.0, -1.0), Vec3::Z, Vec3::X, 1.0, 1.0, white);
    walls.rect(c - Vec3::X, Vec3::X, Vec3::NEG_Z, 1.0, 1.0, red);
    walls.rect(c + Vec3::X, Vec3::NEG_X, Vec3::Z, 1.0, 1.0, green);
    add_static(&mut scene, walls.finish());

    let mut lamp = MeshBuilder::new("light");
    lamp.rect(
        Vec3::new(0.0, 1.99, 0.0),
        Vec3::NEG_Y,
        Vec3::X,
        0.235,
        0.19,
        light,
    );
    add_static(&mut scene, lamp.finish());

    let cube = add_mesh(&mut scene, unit_cube("box", white));
    let tall = OrientedBox {
        center: Vec3::new(-0.33, 0.6, -0.28),
        half: Vec3::new(0.3, 0.6, 0.3),
        yaw: 0.29,
    };
    let short = OrientedBox {
        center: Vec3::new(0.34, 0.3, 0.3),
        half: Vec3::new(0.3, 0.3, 0.3),
        yaw: -0.3,
    };
    place(&mut scene, cube, tall.world_from_unit_cube(), "tall_box");
    place(&mut scene, cube, short.world_from_unit_cube(), "short_box");

    scene.cameras.push(look_at(
        "cornell",
        Vec3::new(0.0, 1.0, 3.9),
        Vec3::new(0.0, 1.0, 0.0),
        39.3,
    ));
    scene
}

/// Punctual lights only: a floor, a back wall and a rotated box, lit by a warm point light
/// (8 W/sr luminance, range 30 m), a cool spot light (40 W/sr, cone 15°–25°) and a directional
/// light (0.8 W/m²); no emissive geometry. Camera "front".
pub fn punctual_lights() -> Scene {
    let mut scene = Scene::default();
    scene.materials.push(diffuse("floor", Vec3::splat(0.7)));
    scene
        .materials
        .push(diffuse("wall", Vec3::new(0.7, 0.7, 0.65)));
    scene
        .materials
        .push(dielectric("box", Vec3::new(0.5, 0.6, 0.8), 0.5));
    let (floor, wall, boxm) = (0, 1, 2);

    let mut stage = MeshBuilder::new("stage");
    stage.rect(Vec3::ZERO, Vec3::Y, Vec3::Z, 5.0, 5.0, floor);
    stage.rect(Vec3::new(0.0, 2.5, -3.0), Vec3::Z, Vec3::X, 5.0, 2.5, wall);
    stage.cuboid(
        Vec3::new(0.0, 0.5, 0.0),
        Vec3::splat(0.5),
        Quat::from_rotation_y(0.52),
        boxm,
    );
    add_static(&mut scene, stage.finish());

    let spot_position = Vec3::new(2.5, 3.5, 1.0);
    scene.lights = vec![
        PunctualLight {
            name: "point".to_string(),
            kind: PunctualKind::Point,
            intensity: with_luminance(Vec3::new(1.0, 0.8, 0.6), 8.0),
            position: Vec3::new(-2.0, 2.5, 1.5),
            direction: Vec3::NEG_Z,
            range: Some(30.0),
        },
        PunctualLight {
            name: "spot".to_string(),
            kind: PunctualKind::Spot {
                inner_cone_angle: 15f32.to_radians(),
                outer_cone_angle: 25f32.to_radians(),
            },
            intensity: with_luminance(Vec3::new(0.6, 0.8, 1.0), 40.0),
            position: spot_position,
            direction: (Vec3::new(1.0, 0.0, -0.5) - spot_position).normalize(),
            range: None,
        },
        PunctualLight {
            name: "sun".to_string(),
            kind: PunctualKind::Directional,
            intensity: Vec3::splat(0.8),
            position: Vec3::ZERO,
            direction: Vec3::new(-0.4, -1.0, -0.6).normalize(),
            range: None,
        },
    ];

    scene.cameras.push(look_at(
        "front",
        Vec3::new(0.0, 2.2, 6.0),
        Vec3::new(0.0, 0.8, 0.0),
        45.0,
    ));
    scene
}

/// The 8 × 8 checker used by [`textured_emitter`]: white and light blue texels (8-bit exact
/// values), nearest filtering, clamped.
fn checker_texture() -> Texture {
    let (size, a, b) = (
        8u32,
        Vec4::ONE,
        Vec4::new(64.0, 128.0, 255.0, 255.0) / 255.0,
    );
    let texels = (0..size * size)
        .map(|i| if (i % size + i / size) % 2 == 0 { a } else { b })
        .collect();
    clamped_nearest("checker", size, texels)
}

/// A `size × size` texture of `texels` clamped at its edges, nearest-filtered (each texel a
/// sharp square).
fn clamped_nearest(name: &str, size: u32, texels: Vec<Vec4>) -> Texture {
    Texture {
        wrap_s: WrapMode::ClampToEdge,
        wrap_t: WrapMode::ClampToEdge,
        nearest: true,
        ..Texture::new(name, size, size, texels).expect("size × size texels")
    }
}

/// A 1.5 m square emitter 2 m above a diffuse floor, facing down, whose radiance is 4 × an
/// 8 × 8 white/blue checker texture (`scene.textures[0]`, sRGB-encoded, nearest filtering).
/// Camera "below" looks up at the emitter and the floor it lights.
pub fn textured_emitter() -> Scene {
    emitter_over_floor(checker_texture(), "checker_light", 4.0)
}

/// [`textured_emitter`] with a 16 × 16 texture that is black but for one white texel (10, 5)
/// (nearest filtering) and a radiance factor of 100: a sign whose light comes from 1/256 of it.
pub fn one_texel_emitter() -> Scene {
    let size = 16u32;
    let texels = (0..size * size)
        .map(|i| {
            if i == 5 * size + 10 {
                Vec4::ONE
            } else {
                Vec4::new(0.0, 0.0, 0.0, 1.0)
            }
        })
        .collect();
    emitter_over_floor(
        clamped_nearest("one_texel", size, texels),
        "one_texel_light",
        100.0,
    )
}

/// The scene of [`textured_emitter`] with `texture` as the emissive texture and `radiance` as
/// the factor.
fn emitter_over_floor(texture: Texture, name: &str, radiance: f32) -> Scene {
    let mut scene = Scene::default();
    scene.textures.push(texture);
    scene.materials.push(diffuse("floor", Vec3::splat(0.7)));
    scene.materials.push(Material {
        emissive_texture: Some(TextureRef::new(0)),
        ..emitter(name, Vec3::splat(radiance))
    });

    let mut floor = MeshBuilder::new("floor");
    floor.rect(Vec3::ZERO, Vec3::Y, Vec3::Z, 3.0, 3.0, 0);
    add_static(&mut scene, floor.finish());
    let mut panel = MeshBuilder::new("emitter");
    panel.rect(
        Vec3::new(0.0, 2.0, 0.0),
        Vec3::NEG_Y,
        Vec3::X,
        0.75,
        0.75,
        1,
    );
    add_static(&mut scene, panel.finish());

    scene.cameras.push(look_at(
        "below",
        Vec3::new(0.0, 1.0, 4.0),
        Vec3::new(0.0, 1.1, 0.0),
        50.0,
    ));
    scene
}

/// A closed 6 m × 3 m × 8 m room lit by 320 small (10 cm) square emitters on the ceiling and
/// the upper band of every wall, in 8 hues and 16 radiance levels log-uniform over two
/// decades (90 W in all), with six boxes, a pillar and a tilted slab as occluders. Camera
/// "inside".
pub fn many_light_room() -> Scene {
    let mut scene = Scene::default();
    let mut rng = Rng::new(0x5EED_0320, 7);
    scene
        .materials
        .push(diffuse("floor", Vec3::new(0.6, 0.58, 0.55)));
    scene.materials.push(diffuse("wall", Vec3::splat(0.7)));
    scene
        .materials
        .push(diffuse("occluder", Vec3::new(0.65, 0.55, 0.5)));
    let (floor, wall, occluder) = (0, 1, 2);
    let palette = EmitterPalette {
        first: scene.materials.len() as u32,
        decades: 2.0,
    };

    let (min, max) = (Vec3::new(-3.0, 0.0, -4.0), Vec3::new(3.0, 3.0, 4.0));
    let mut walls = MeshBuilder::new("room");
    room(&mut walls, min, max, floor, wall, [wall; 4]);
    add_static(&mut scene, walls.finish());

    // Emitters: ceiling, or the band y ∈ [1.8, 2.85] of one of the four walls, chosen by area.
    let (half, inset) = (0.05, 0.01);
    let band = (1.8, 2.85);
    let surfaces: [(f32, Vec3, Vec3); 5] = [
        (48.0, Vec3::NEG_Y, Vec3::X),
        (6.0, Vec3::Z, Vec3::X),
        (6.0, Vec3::NEG_Z, Vec3::NEG_X),
        (8.0, Vec3::X, Vec3::NEG_Z),
        (8.0, Vec3::NEG_X, Vec3::Z),
    ];
    let total_area: f32 = surfaces.iter().map(|s| s.0).sum();
    let mut panels = MeshBuilder::new("emitters");
    let mut weighted_area = 0.0f32;
    for _ in 0..320 {
        let mut pick = rng.next_f32() * total_area;
        let mut surface = surfaces[surfaces.len() - 1];
        for s in surfaces {
            if pick < s.0 {
                surface = s;
                break;
            }
            pick -= s.0;
        }
        let (_, normal, tangent) = surface;
        let lo = min + Vec3::splat(half + 0.05);
        let hi = max - Vec3::splat(half + 0.05);
        let mut p = uniform_in(&mut rng, lo, hi);
        if normal.y != 0.0 {
            p.y = max.y;
        } else {
            p.y = band.0 + (band.1 - band.0) * rng.next_f32();
            if normal.x > 0.0 {
                p.x = min.x;
            } else if normal.x < 0.0 {
                p.x = max.x;
            } else if normal.z > 0.0 {
                p.z = min.z;
            } else {
                p.z = max.z;
            }
        }
        // A distinct depth per panel, so overlapping panels are never coplanar.
        let depth = inset * (1.0 + rng.next_f32());
        let (material, level) = palette.pick(&mut rng);
        panels.rect(p + depth * normal, normal, tangent, half, half, material);
        weighted_area += PI * (2.0 * half) * (2.0 * half) * level;
    }
    palette.push_materials(&mut scene.materials, "emitter", 90.0 / weighted_area);
    add_static(&mut scene, panels.finish());

    let cube = add_mesh(&mut scene, unit_cube("cube", occluder));
    for i in 0..6 {
        let h = 0.3 + 0.9 * rng.next_f32();
        let b = OrientedBox {
            center: Vec3::new(-2.2 + 4.4 * rng.next_f32(), h, -3.2 + 5.0 * rng.next_f32()),
            half: Vec3::new(0.2 + 0.3 * rng.next_f32(), h, 0.2 + 0.3 * rng.next_f32()),
            yaw: TAU * rng.next_f32(),
        };
        place(
            &mut scene,
            cube,
            b.world_from_unit_cube(),
            &format!("box{i}"),
        );
    }
    let pillar = OrientedBox {
        center: Vec3::new(-1.0, 1.5, -1.0),
        half: Vec3::new(0.2, 1.5, 0.2),
        yaw: 0.4,
    };
    place(&mut scene, cube, pillar.world_from_unit_cube(), "pillar");
    let slab = Affine3A::from_scale_rotation_translation(
        Vec3::new(1.2, 0.03, 0.8),
        Quat::from_rotation_x(0.7),
        Vec3::new(1.2, 2.0, -2.0),
    );
    place(&mut scene, cube, slab, "tilted_slab");

    scene.cameras.push(look_at(
        "inside",
        Vec3::new(0.0, 1.5, 3.6),
        Vec3::new(0.0, 1.1, -4.0),
        60.0,
    ));
    scene
}

/// Glossy transport: a silver metallic floor (roughness 0.3) and a blue rough dielectric
/// sphere (roughness 0.5, 32 × 64 cells) in front of a diffuse back wall, lit by three tilted
/// 1.2 m × 0.6 m emitters (warm and cool luminance 25, white 15) aimed at the sphere. Camera
/// "front".
pub fn glossy() -> Scene {
    let mut scene = Scene::default();
    scene
        .materials
        .push(metal("silver_floor", Vec3::splat(0.9), 0.3));
    scene
        .materials
        .push(dielectric("blue_sphere", Vec3::new(0.2, 0.4, 0.8), 0.5));
    scene.materials.push(diffuse("wall", Vec3::splat(0.6)));
    let (floor, sphere_material, wall) = (0, 1, 2);
    let first_emitter = scene.materials.len() as u32;
    let lamps = [
        (Vec3::new(-2.5, 3.0, 1.5), HUES[0], 25.0),
        (Vec3::new(2.5, 2.5, 1.0), HUES[1], 25.0),
        (Vec3::new(0.0, 4.0, -1.5), Vec3::ONE, 15.0),
    ];
    for (i, &(_, hue, radiance)) in lamps.iter().enumerate() {
        scene
            .materials
            .push(emitter(&format!("lamp{i}"), with_luminance(hue, radiance)));
    }

    let mut stage = MeshBuilder::new("stage");
    stage.rect(Vec3::ZERO, Vec3::Y, Vec3::Z, 4.0, 4.0, floor);
    stage.rect(Vec3::new(0.0, 2.5, -4.0), Vec3::Z, Vec3::X, 4.0, 2.5, wall);
    add_static(&mut scene, stage.finish());

    let center = Vec3::new(0.0, 1.0, 0.0);
    let mut ball = MeshBuilder::new("sphere");
    ball.uv_sphere(center, 1.0, 32, 64, sphere_material);
    add_static(&mut scene, ball.finish());

    let mut lights = MeshBuilder::new("lamps");
    for (i, &(position, _, _)) in lamps.iter().enumerate() {
        let normal = (center - position).normalize();
        let tangent = normal.cross(Vec3::Y).normalize();
        lights.rect(
            position,
            normal,
            tangent,
            0.6,
            0.3,
            first_emitter + i as u32,
        );
    }
    add_static(&mut scene, lights.finish());

    scene.cameras.push(look_at(
        "front",
        Vec3::new(0.0, 1.6, 5.0),
        Vec3::new(0.0, 0.8, 0.0),
        45.0,
    ));
    scene
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::generate::tests::emissive_world_triangles;

    #[test]
    fn punctual_scene_has_three_kinds_and_no_emitters() {
        let scene = punctual_lights();
        assert!(emissive_world_triangles(&scene).is_empty());
        let kinds: Vec<_> = scene.lights.iter().map(|l| l.kind).collect();
        assert!(matches!(kinds[0], PunctualKind::Point));
        assert!(matches!(kinds[1], PunctualKind::Spot { .. }));
        assert!(matches!(kinds[2], PunctualKind::Directional));
        for l in &scene.lights {
            assert!((l.direction.length() - 1.0).abs() < 1e-5);
        }
    }
}
