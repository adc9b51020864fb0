//! A room lit by the sun through one window: indirect lighting dominates. Only a small patch
//! of the floor sees the sun; everything else the camera sees is lit by light that bounced off
//! that patch at least once, the case ReSTIR GI is for.

use glam::Vec3;

use super::{add_mesh, add_static, diffuse, look_at, place, unit_cube, with_luminance};
use super::{MeshBuilder, OrientedBox};
use crate::scene::{PunctualKind, PunctualLight, Scene};

/// The room's inner box: 6 m (x) × 3 m (y) × 5 m (z).
const ROOM_MIN: Vec3 = Vec3::new(-3.0, 0.0, -2.5);
const ROOM_MAX: Vec3 = Vec3::new(3.0, 3.0, 2.5);

/// The window, a hole in the left (−X) wall: z range and y range (1.5 m wide, 1.2 m tall, the
/// sill 0.9 m above the floor).
const WINDOW_Z: (f32, f32) = (-1.25, 0.25);
const WINDOW_Y: (f32, f32) = (0.9, 2.1);

/// Elevation of the sun above the horizon and its azimuth from +X toward +Z, in degrees.
const SUN_ELEVATION_DEGREES: f32 = 40.0;
const SUN_AZIMUTH_DEGREES: f32 = 15.0;

/// Luminance of the sun's irradiance (W/m² on a surface facing it).
const SUN_IRRADIANCE: f32 = 30.0;

/// The direction sunlight travels (unit): into the room through the window, downward.
fn sun_direction() -> Vec3 {
    let (elevation, azimuth) = (
        SUN_ELEVATION_DEGREES.to_radians(),
        SUN_AZIMUTH_DEGREES.to_radians(),
    );
    Vec3::new(
        elevation.cos() * azimuth.cos(),
        -elevation.sin(),
        elevation.cos() * azimuth.sin(),
    )
}

/// The −X wall at `x` with the window cut out: four rectangles around the opening, facing +X
/// (into the room) like the other walls of [`super::room`].
fn wall_with_window(mesh: &mut MeshBuilder, x: f32, material: u32) {
    let (z0, z1) = (ROOM_MIN.z, ROOM_MAX.z);
    let (y0, y1) = (ROOM_MIN.y, ROOM_MAX.y);
    let (wz0, wz1) = WINDOW_Z;
    let (wy0, wy1) = WINDOW_Y;
    // (z range, y range) of each piece: below and above the window over the full width, then
    // the two sides between sill and lintel.
    let pieces = [
        ((z0, z1), (y0, wy0)),
        ((z0, z1), (wy1, y1)),
        ((z0, wz0), (wy0, wy1)),
        ((wz1, z1), (wy0, wy1)),
    ];
    for ((za, zb), (ya, yb)) in pieces {
        let center = Vec3::new(x, 0.5 * (ya + yb), 0.5 * (za + zb));
        mesh.rect(
            center,
            Vec3::X,
            Vec3::NEG_Z,
            0.5 * (zb - za),
            0.5 * (yb - ya),
            material,
        );
    }
}

/// A closed 6 m × 3 m × 5 m room whose only light is the sun (a directional light, 30 W/m²
/// luminance, warm white, 40° above the horizon) shining through a 1.5 m × 1.2 m window in the
/// left (−X) wall onto about 2 m² of the floor. Floor, walls and ceiling are diffuse with
/// albedos 0.7–0.8, so most of the room is lit only indirectly, by light that bounced off the
/// sunlit patch. Furniture: a table, a tall cabinet and a low crate at the edge of the sunlit
/// patch, all diffuse (two unit-cube meshes, wood and cabinet, placed seven times). No
/// emissive geometry. The camera "inside" (60° vertical field of view) stands in
/// the front-left corner and looks across the room at the shaded back-right part, with the
/// sunlit patch in the lower left of the frame.
pub fn window_room() -> Scene {
    let mut scene = Scene::default();
    let m = &mut scene.materials;
    m.push(diffuse("floor", Vec3::new(0.78, 0.72, 0.62)));
    m.push(diffuse("wall", Vec3::new(0.78, 0.77, 0.74)));
    m.push(diffuse("ceiling", Vec3::splat(0.8)));
    m.push(diffuse("wood", Vec3::new(0.6, 0.42, 0.28)));
    m.push(diffuse("cabinet", Vec3::new(0.45, 0.55, 0.7)));
    let (floor, wall, ceiling, wood, cabinet) = (0, 1, 2, 3, 4);

    // The room, every surface facing inward; the −X wall has the window.
    let (min, max) = (ROOM_MIN, ROOM_MAX);
    let c = 0.5 * (min + max);
    let h = 0.5 * (max - min);
    let mut shell = MeshBuilder::new("room");
    shell.rect(
        Vec3::new(c.x, min.y, c.z),
        Vec3::Y,
        Vec3::Z,
        h.z,
        h.x,
        floor,
    );
    shell.rect(
        Vec3::new(c.x, max.y, c.z),
        Vec3::NEG_Y,
        Vec3::X,
        h.x,
        h.z,
        ceiling,
    );
    shell.rect(Vec3::new(c.x, c.y, min.z), Vec3::Z, Vec3::X, h.x, h.y, wall);
    shell.rect(
        Vec3::new(c.x, c.y, max.z),
        Vec3::NEG_Z,
        Vec3::NEG_X,
        h.x,
        h.y,
        wall,
    );
    shell.rect(
        Vec3::new(max.x, c.y, c.z),
        Vec3::NEG_X,
        Vec3::Z,
        h.z,
        h.y,
        wall,
    );
    wall_with_window(&mut shell, min.x, wall);
    add_static(&mut scene, shell.finish());

    // Furniture: a table (top and four legs), a cabinet against the back wall, and a crate
    // that shades part of the sunlit patch.
    let wood_cube = add_mesh(&mut scene, unit_cube("wood_box", wood));
    let cabinet_cube = add_mesh(&mut scene, unit_cube("cabinet_box", cabinet));
    let table_center = Vec3::new(1.2, 0.0, 0.3);
    let table_half = Vec3::new(0.7, 0.0, 0.45);
    let top = OrientedBox {
        center: table_center + Vec3::new(0.0, 0.73, 0.0),
        half: Vec3::new(table_half.x, 0.03, table_half.z),
        yaw: 0.0,
    };
    place(
        &mut scene,
        wood_cube,
        top.world_from_unit_cube(),
        "table_top",
    );
    for (i, (sx, sz)) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)]
        .into_iter()
        .enumerate()
    {
        let leg = OrientedBox {
            center: table_center
                + Vec3::new(sx * (table_half.x - 0.06), 0.35, sz * (table_half.z - 0.06)),
            half: Vec3::new(0.04, 0.35, 0.04),
            yaw: 0.0,
        };
        place(
            &mut scene,
            wood_cube,
            leg.world_from_unit_cube(),
            &format!("table_leg{i}"),
        );
    }
    let tall = OrientedBox {
        center: Vec3::new(1.9, 0.95, -2.2),
        half: Vec3::new(0.5, 0.95, 0.28),
        yaw: 0.0,
    };
    place(
        &mut scene,
        cabinet_cube,
        tall.world_from_unit_cube(),
        "cabinet",
    );
    let crate_box = OrientedBox {
        center: Vec3::new(-0.6, 0.25, 0.4),
        half: Vec3::splat(0.25),
        yaw: 0.5,
    };
    place(
        &mut scene,
        wood_cube,
        crate_box.world_from_unit_cube(),
        "crate",
    );

    scene.lights.push(PunctualLight {
        name: "sun".to_string(),
        kind: PunctualKind::Directional,
        intensity: with_luminance(Vec3::new(1.0, 0.9, 0.75), SUN_IRRADIANCE),
        position: Vec3::ZERO,
        direction: sun_direction(),
        range: None,
    });

    scene.cameras.push(look_at(
        "inside",
        Vec3::new(-2.5, 1.6, 2.2),
        Vec3::new(1.5, 0.9, -1.8),
        60.0,
    ));
    scene
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::embree::Ray;
    use crate::scene::generate::tests::emissive_world_triangles;
    use crate::world::{offset_origin, World};

    /// Whether the sun reaches the surface point `p` (normal `n`, facing the room).
    fn sunlit(world: &World, p: Vec3, n: Vec3) -> bool {
        let to_sun = -sun_direction();
        n.dot(to_sun) > 0.0
            && !world.occluded(&Ray::new(
                offset_origin(p, n, to_sun),
                to_sun,
                f32::INFINITY,
            ))
    }

    /// Where the ray of sunlight through `window_point` (on the window's plane) lands on the
    /// floor.
    fn floor_point_under(window_point: Vec3) -> Vec3 {
        let d = sun_direction();
        window_point + d * (window_point.y / -d.y)
    }

    #[test]
    fn the_sun_is_the_only_light_and_stands_40_degrees_high() {
        let scene = window_room();
        assert!(emissive_world_triangles(&scene).is_empty());
        assert_eq!(scene.lights.len(), 1);
        let sun = &scene.lights[0];
        assert_eq!(sun.kind, PunctualKind::Directional);
        let elevation = (-sun.direction.y).asin().to_degrees();
        assert!((elevation - 40.0).abs() < 1e-3, "elevation {elevation}");
        assert!(
            sun.direction.x > 0.0,
            "the sun must shine through the −X wall into the room"
        );
    }

    #[test]
    fn the_sun_reaches_the_floor_only_through_the_window() {
        let world = World::new(window_room()).expect("world");
        // The middle of the window's light on the floor is sunlit; so are points under the
        // window's corners (nudged inward).
        let (wz0, wz1) = WINDOW_Z;
        let (wy0, wy1) = WINDOW_Y;
        let middle = Vec3::new(ROOM_MIN.x, 0.5 * (wy0 + wy1), 0.5 * (wz0 + wz1));
        let patch_center = floor_point_under(middle);
        assert!(patch_center.x > ROOM_MIN.x && patch_center.x < ROOM_MAX.x);
        assert!(
            sunlit(&world, patch_center, Vec3::Y),
            "{patch_center} under the window should see the sun"
        );
        for (z, y) in [(wz0, wy0), (wz0, wy1), (wz1, wy0), (wz1, wy1)] {
            let inward = Vec3::new(0.0, 0.5 * (wy0 + wy1) - y, 0.5 * (wz0 + wz1) - z) * 0.05;
            let p = floor_point_under(Vec3::new(ROOM_MIN.x, y, z) + inward);
            assert!(sunlit(&world, p, Vec3::Y), "{p} should see the sun");
        }
        // Just outside the window's light, and elsewhere in the room, the floor is in shade.
        let below_sill = floor_point_under(Vec3::new(ROOM_MIN.x, wy0 - 0.05, middle.z));
        let above_lintel = floor_point_under(Vec3::new(ROOM_MIN.x, wy1 + 0.05, middle.z));
        for p in [
            below_sill,
            above_lintel,
            Vec3::new(2.0, 0.0, 1.5),
            Vec3::new(-2.5, 0.0, 2.0),
            Vec3::new(2.5, 0.0, -1.0),
        ] {
            assert!(!sunlit(&world, p, Vec3::Y), "{p} should be in shade");
        }
    }

    #[test]
    fn most_of_the_room_is_lit_only_indirectly() {
        let world = World::new(window_room()).expect("world");
        // Sunlit fraction of the floor on a 10 cm grid: the window's footprint is
        // 1.5 m × 1.2 m × cos(incidence) / sin(elevation), about 2.1 m² of 30 m², less the
        // crate's shadow.
        let (mut lit, mut total) = (0, 0);
        for i in 0..60 {
            for k in 0..50 {
                let p = Vec3::new(-2.95 + 0.1 * i as f32, 0.0, -2.45 + 0.1 * k as f32);
                total += 1;
                lit += usize::from(sunlit(&world, p, Vec3::Y));
            }
        }
        let fraction = lit as f64 / total as f64;
        assert!(
            (0.055..0.075).contains(&fraction),
            "sunlit floor fraction {fraction:.4}, expected about 0.066"
        );
        // No wall or ceiling point sees the sun (the light lands on the floor and the
        // furniture only).
        let surfaces = [
            (Vec3::NEG_Y, ROOM_MAX.y, 1),
            (Vec3::X, ROOM_MIN.x, 0),
            (Vec3::NEG_X, ROOM_MAX.x, 0),
            (Vec3::Z, ROOM_MIN.z, 2),
            (Vec3::NEG_Z, ROOM_MAX.z, 2),
        ];
        for (n, offset, axis) in surfaces {
            for i in 1..20 {
                for k in 1..20 {
                    let (a, b) = (i as f32 / 20.0, k as f32 / 20.0);
                    let lerp = |lo: f32, hi: f32, t: f32| lo + (hi - lo) * t;
                    let p = match axis {
                        0 => Vec3::new(
                            offset,
                            lerp(ROOM_MIN.y, ROOM_MAX.y, a),
                            lerp(ROOM_MIN.z, ROOM_MAX.z, b),
                        ),
                        1 => Vec3::new(
                            lerp(ROOM_MIN.x, ROOM_MAX.x, a),
                            offset,
                            lerp(ROOM_MIN.z, ROOM_MAX.z, b),
                        ),
                        _ => Vec3::new(
                            lerp(ROOM_MIN.x, ROOM_MAX.x, a),
                            lerp(ROOM_MIN.y, ROOM_MAX.y, b),
                            offset,
                        ),
                    };
                    assert!(!sunlit(&world, p, n), "{p} (normal {n}) should be in shade");
                }
            }
        }
    }

    #[test]
    fn the_camera_sees_the_sunlit_patch_but_mostly_shade() {
        let scene = window_room();
        let world = World::new(scene.clone()).expect("world");
        let camera = &scene.cameras[0];
        // Camera rays on a grid over the frame (16:9): count hits that see the sun.
        let (w, h) = (64, 36);
        let aspect = w as f32 / h as f32;
        let tan_half = (0.5 * camera.yfov).tan();
        let eye = camera.world_from_camera.transform_point3(Vec3::ZERO);
        let (mut lit, mut hits) = (0, 0);
        for y in 0..h {
            for x in 0..w {
                let sx = (2.0 * (x as f32 + 0.5) / w as f32 - 1.0) * tan_half * aspect;
                let sy = (1.0 - 2.0 * (y as f32 + 0.5) / h as f32) * tan_half;
                let dir = camera
                    .world_from_camera
                    .transform_vector3(Vec3::new(sx, sy, -1.0));
                let ray = Ray::new(eye, dir, f32::INFINITY);
                let hit = world
                    .intersect(&ray)
                    .expect("the camera sees only the inside of the room, not out of the window");
                let surface = world.surface(&ray, &hit);
                hits += 1;
                let (_, ng) = surface.facing(-dir);
                lit += usize::from(sunlit(&world, surface.p, ng));
            }
        }
        let fraction = lit as f64 / hits as f64;
        assert!(
            (0.02..0.15).contains(&fraction),
            "{lit} of {hits} camera rays see a sunlit point: the patch should be in view but small"
        );
    }
}
