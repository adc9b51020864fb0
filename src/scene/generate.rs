//! Built-in and procedural scenes: the default scene `restir render` draws without a file, a
//! many-light benchmark scene of any size, and the small named test scenes that are also
//! checked in as glTF files.
//!
//! Every generator is deterministic: the same arguments (and seed) give an identical [`Scene`].
//!
//! Conventions (shared with the glTF loader):
//! - metres, +Y up; cameras look down their −Z;
//! - emissive surfaces emit radiance (W/(m² sr)) from their front face only, the face whose
//!   vertices run counter-clockwise seen from outside (normal = (b − a) × (c − a));
//! - punctual intensities are W/sr (point, spot) and W/m² (directional);
//! - emitter colours are normalised to Rec. 709 luminance 1 and then scaled, so "radiance 8"
//!   means luminance 8 whatever the hue.
//!
//! | generator | what it is for |
//! |---|---|
//! | [`default_scene`] | a closed room, 128 coloured panels, soft shadows, one glossy sphere |
//! | [`many_lights`] | benchmarks: `n` small emissive triangles over a field of boxes |
//! | [`cornell_box`] | the classic diffuse box with one ceiling emitter and two instanced boxes |
//! | [`punctual_lights`] | point, spot and directional lights, no emissive geometry |
//! | [`textured_emitter`] | an emitter whose radiance is a checker texture |
//! | [`many_light_room`] | a room with 320 small emitters over two decades of radiance |
//! | [`glossy`] | a rough metallic floor and a rough dielectric sphere |

use std::f32::consts::{PI, TAU};

use glam::{Affine3A, Mat4, Quat, Vec2, Vec3, Vec4};

use super::{Camera, Instance, Mesh, PunctualKind, PunctualLight, Scene};
use crate::materials::{Material, Texture, TextureRef, WrapMode};
use crate::sampling::Rng;

/// Rec. 709 luminance weights (linear RGB).
const LUMINANCE: Vec3 = Vec3::new(0.2126, 0.7152, 0.0722);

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

/// Number of radiance levels in an emitter palette (log-uniform over the palette's decades).
const PALETTE_LEVELS: usize = 16;

/// Saturated-to-pastel emitter hues (luminance-normalised when used).
const HUES: [Vec3; 8] = [
    Vec3::new(1.0, 0.85, 0.65), // warm white
    Vec3::new(0.75, 0.85, 1.0), // cool white
    Vec3::new(1.0, 0.55, 0.15), // amber
    Vec3::new(0.9, 0.25, 0.75), // magenta
    Vec3::new(0.15, 0.8, 0.75), // teal
    Vec3::new(0.25, 0.4, 1.0),  // blue
    Vec3::new(1.0, 0.2, 0.15),  // red
    Vec3::new(0.4, 1.0, 0.3),   // green
];

// ---------------------------------------------------------------------------------------------
// Materials

/// Rec. 709 luminance of a linear RGB colour.
fn luminance(c: Vec3) -> f32 {
    c.dot(LUMINANCE)
}

/// `c` scaled to luminance `y`.
fn with_luminance(c: Vec3, y: f32) -> Vec3 {
    debug_assert!(luminance(c) > 0.0);
    c * (y / luminance(c))
}

/// An exactly Lambertian material (dielectric with specularFactor 0).
fn diffuse(name: &str, albedo: Vec3) -> Material {
    Material {
        name: name.to_string(),
        base_color: albedo.extend(1.0),
        metallic: 0.0,
        roughness: 1.0,
        specular: 0.0,
        ..Material::default()
    }
}

/// A dielectric with the default specular layer (F0 = 0.04) and GGX `roughness`.
fn dielectric(name: &str, albedo: Vec3, roughness: f32) -> Material {
    Material {
        name: name.to_string(),
        base_color: albedo.extend(1.0),
        metallic: 0.0,
        roughness,
        ..Material::default()
    }
}

/// A metal with reflectance `f0` and GGX `roughness`.
fn metal(name: &str, f0: Vec3, roughness: f32) -> Material {
    Material {
        name: name.to_string(),
        base_color: f0.extend(1.0),
        metallic: 1.0,
        roughness,
        ..Material::default()
    }
}

/// A black, one-sided emitter of `radiance`.
fn emitter(name: &str, radiance: Vec3) -> Material {
    Material {
        emissive: radiance,
        ..diffuse(name, Vec3::ZERO)
    }
}

/// Emitter materials for every (hue, level) pair: hue `h` at level `k` is material
/// `first + h * PALETTE_LEVELS + k` with luminance `scale · 10^(decades · k / (levels − 1))`.
struct EmitterPalette {
    first: u32,
    decades: f32,
}

impl EmitterPalette {
    /// Relative radiance of level `k` (1 at level 0).
    fn level(&self, k: u32) -> f32 {
        10f32.powf(self.decades * k as f32 / (PALETTE_LEVELS - 1) as f32)
    }

    /// A random (material index, relative radiance) pair: uniform hue, log-uniform level.
    fn pick(&self, rng: &mut Rng) -> (u32, f32) {
        let hue = rng.next_below(HUES.len() as u32);
        let k = rng.next_below(PALETTE_LEVELS as u32);
        (self.first + hue * PALETTE_LEVELS as u32 + k, self.level(k))
    }

    /// Appends the palette's materials to `materials`, scaled so that a relative radiance 1 has
    /// luminance `scale`.
    fn push_materials(&self, materials: &mut Vec<Material>, prefix: &str, scale: f32) {
        debug_assert_eq!(materials.len(), self.first as usize);
        for (h, &hue) in HUES.iter().enumerate() {
            for k in 0..PALETTE_LEVELS {
                let radiance = with_luminance(hue, scale * self.level(k as u32));
                materials.push(emitter(&format!("{prefix}_h{h}_l{k}"), radiance));
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Geometry

/// Accumulates one [`Mesh`] with positions, normals and `TEXCOORD_0`.
struct MeshBuilder {
    name: String,
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    uvs: Vec<Vec2>,
    indices: Vec<[u32; 3]>,
    material_of_triangle: Vec<u32>,
}

impl MeshBuilder {
    fn new(name: &str) -> Self {
        Self::with_capacity(name, 0, 0)
    }

    /// A builder with room for `vertices` positions and normals and `triangles` triangles (uvs
    /// grow on demand: meshes built with [`MeshBuilder::vertex_without_uv`] have none).
    fn with_capacity(name: &str, vertices: usize, triangles: usize) -> Self {
        MeshBuilder {
            name: name.to_string(),
            positions: Vec::with_capacity(vertices),
            normals: Vec::with_capacity(vertices),
            uvs: Vec::new(),
            indices: Vec::with_capacity(triangles),
            material_of_triangle: Vec::with_capacity(triangles),
        }
    }

    fn vertex(&mut self, p: Vec3, n: Vec3, uv: Vec2) -> u32 {
        let i = self.positions.len() as u32;
        self.positions.push(p);
        self.normals.push(n);
        self.uvs.push(uv);
        i
    }

    /// A vertex of a mesh without texture coordinates (the builder then holds no uvs).
    fn vertex_without_uv(&mut self, p: Vec3, n: Vec3) -> u32 {
        debug_assert!(self.uvs.is_empty());
        let i = self.positions.len() as u32;
        self.positions.push(p);
        self.normals.push(n);
        i
    }

    fn triangle(&mut self, v: [u32; 3], material: u32) {
        self.indices.push(v);
        self.material_of_triangle.push(material);
    }

    /// The parallelogram `origin`, `origin + u`, `origin + u + v`, `origin + v`, front face
    /// toward `u × v`; uv (0, 0) at `origin + v` so an image reads upright seen from the front.
    fn parallelogram(&mut self, origin: Vec3, u: Vec3, v: Vec3, material: u32) {
        let n = u.cross(v).normalize();
        let a = self.vertex(origin, n, Vec2::new(0.0, 1.0));
        let b = self.vertex(origin + u, n, Vec2::new(1.0, 1.0));
        let c = self.vertex(origin + u + v, n, Vec2::new(1.0, 0.0));
        let d = self.vertex(origin + v, n, Vec2::new(0.0, 0.0));
        self.triangle([a, b, c], material);
        self.triangle([a, c, d], material);
    }

    /// A rectangle centred at `center` facing `normal`, `2·half_u` long along `tangent` (unit,
    /// perpendicular to `normal`) and `2·half_v` along `normal × tangent`.
    fn rect(
        &mut self,
        center: Vec3,
        normal: Vec3,
        tangent: Vec3,
        half_u: f32,
        half_v: f32,
        material: u32,
    ) {
        debug_assert!(normal.dot(tangent).abs() < 1e-4);
        let u = tangent * (2.0 * half_u);
        let v = normal.cross(tangent) * (2.0 * half_v);
        self.parallelogram(center - 0.5 * (u + v), u, v, material);
    }

    /// A box with half extents `half` rotated by `rotation` about `center`, faces outward.
    fn cuboid(&mut self, center: Vec3, half: Vec3, rotation: Quat, material: u32) {
        for axis in 0..3 {
            for sign in [1.0f32, -1.0] {
                let n = Vec3::AXES[axis] * sign;
                let t = Vec3::AXES[(axis + 1) % 3];
                let half_v = half[(axis + 2) % 3];
                self.rect(
                    center + rotation * (n * half[axis]),
                    rotation * n,
                    rotation * t,
                    half[(axis + 1) % 3],
                    half_v,
                    material,
                );
            }
        }
    }

    /// A UV sphere with smooth normals, `stacks` × `slices` cells, pole triangles not doubled.
    fn uv_sphere(&mut self, center: Vec3, radius: f32, stacks: u32, slices: u32, material: u32) {
        let first = self.positions.len() as u32;
        for i in 0..=stacks {
            let theta = PI * i as f32 / stacks as f32;
            for j in 0..=slices {
                let phi = TAU * j as f32 / slices as f32;
                let n = Vec3::new(
                    theta.sin() * phi.cos(),
                    theta.cos(),
                    -theta.sin() * phi.sin(),
                );
                let uv = Vec2::new(j as f32 / slices as f32, i as f32 / stacks as f32);
                self.vertex(center + radius * n, n, uv);
            }
        }
        let row = slices + 1;
        for i in 0..stacks {
            for j in 0..slices {
                let a = first + i * row + j;
                let b = a + row;
                let c = b + 1;
                let d = a + 1;
                if i + 1 < stacks {
                    self.triangle([a, b, c], material);
                }
                if i > 0 {
                    self.triangle([a, c, d], material);
                }
            }
        }
    }

    fn finish(self) -> Mesh {
        let n = self.positions.len();
        debug_assert!(self.uvs.is_empty() || self.uvs.len() == n);
        Mesh {
            name: self.name,
            positions: self.positions,
            normals: Some(self.normals),
            tangents: None,
            uvs: [(self.uvs.len() == n).then_some(self.uvs), None],
            indices: self.indices,
            material_of_triangle: self.material_of_triangle,
        }
    }
}

/// An oriented box (rotation about +Y), used both to build occluders and to keep lights out of
/// them.
#[derive(Clone, Copy, Debug)]
struct OrientedBox {
    center: Vec3,
    half: Vec3,
    yaw: f32,
}

impl OrientedBox {
    /// Object-to-world transform of the unit cube `[-½, ½]³` onto this box.
    fn world_from_unit_cube(&self) -> Affine3A {
        Affine3A::from_scale_rotation_translation(
            2.0 * self.half,
            Quat::from_rotation_y(self.yaw),
            self.center,
        )
    }

    /// The box grown by `margin`, prepared for many point tests.
    fn grown(&self, margin: f32) -> GrownBox {
        let (sin, cos) = self.yaw.sin_cos();
        GrownBox {
            center: self.center,
            half: self.half + Vec3::splat(margin),
            cos,
            sin,
        }
    }
}

/// An [`OrientedBox`] grown by a margin, with its rotation precomputed.
#[derive(Clone, Copy, Debug)]
struct GrownBox {
    center: Vec3,
    half: Vec3,
    cos: f32,
    sin: f32,
}

impl GrownBox {
    /// True when `p` is inside.
    fn contains(&self, p: Vec3) -> bool {
        let d = p - self.center;
        if d.y.abs() > self.half.y {
            return false;
        }
        // Rotate by −yaw about +Y into the box frame.
        let x = self.cos * d.x - self.sin * d.z;
        let z = self.sin * d.x + self.cos * d.z;
        x.abs() <= self.half.x && z.abs() <= self.half.z
    }
}

/// The unit cube `[-½, ½]³` as a mesh of one material (instanced by transforms).
fn unit_cube(name: &str, material: u32) -> Mesh {
    let mut cube = MeshBuilder::new(name);
    cube.cuboid(Vec3::ZERO, Vec3::splat(0.5), Quat::IDENTITY, material);
    cube.finish()
}

/// The six inward-facing walls of the box `[min, max]`, with materials (floor, ceiling, walls).
/// Walls are listed back (−Z), front (+Z), left (−X), right (+X).
fn room(mesh: &mut MeshBuilder, min: Vec3, max: Vec3, floor: u32, ceiling: u32, walls: [u32; 4]) {
    let size = max - min;
    let c = 0.5 * (min + max);
    let h = 0.5 * size;
    mesh.rect(
        Vec3::new(c.x, min.y, c.z),
        Vec3::Y,
        Vec3::Z,
        h.z,
        h.x,
        floor,
    );
    mesh.rect(
        Vec3::new(c.x, max.y, c.z),
        Vec3::NEG_Y,
        Vec3::X,
        h.x,
        h.z,
        ceiling,
    );
    mesh.rect(
        Vec3::new(c.x, c.y, min.z),
        Vec3::Z,
        Vec3::X,
        h.x,
        h.y,
        walls[0],
    );
    mesh.rect(
        Vec3::new(c.x, c.y, max.z),
        Vec3::NEG_Z,
        Vec3::NEG_X,
        h.x,
        h.y,
        walls[1],
    );
    mesh.rect(
        Vec3::new(min.x, c.y, c.z),
        Vec3::X,
        Vec3::NEG_Z,
        h.z,
        h.y,
        walls[2],
    );
    mesh.rect(
        Vec3::new(max.x, c.y, c.z),
        Vec3::NEG_X,
        Vec3::Z,
        h.z,
        h.y,
        walls[3],
    );
}

/// A camera at `eye` looking at `target` with +Y up and vertical field of view `yfov_degrees`.
fn look_at(name: &str, eye: Vec3, target: Vec3, yfov_degrees: f32) -> Camera {
    let view = Mat4::look_at_rh(eye, target, Vec3::Y);
    Camera {
        name: name.to_string(),
        world_from_camera: Affine3A::from_mat4(view.inverse()),
        yfov: yfov_degrees.to_radians(),
    }
}

/// Adds `mesh` to `scene` and returns its index.
fn add_mesh(scene: &mut Scene, mesh: Mesh) -> u32 {
    scene.meshes.push(mesh);
    (scene.meshes.len() - 1) as u32
}

/// Places mesh `mesh` with `world_from_object`.
fn place(scene: &mut Scene, mesh: u32, world_from_object: Affine3A, name: &str) {
    scene.instances.push(Instance {
        mesh,
        world_from_object,
        name: name.to_string(),
    });
}

/// Adds `mesh` and one identity instance of it named like the mesh.
fn add_static(scene: &mut Scene, mesh: Mesh) {
    let name = mesh.name.clone();
    let index = add_mesh(scene, mesh);
    place(scene, index, Affine3A::IDENTITY, &name);
}

/// A uniform point of the rectangle `[lo, hi]` (componentwise, any axis may be degenerate).
fn uniform_in(rng: &mut Rng, lo: Vec3, hi: Vec3) -> Vec3 {
    let u = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
    lo + u * (hi - lo)
}

// ---------------------------------------------------------------------------------------------
// The default scene

/// The scene `restir render` draws when no scene file is given.
///
/// A closed 8 m × 3.5 m × 10 m room (light grey walls, warm grey floor) lit by 128 small
/// emissive panels, all facing into the room: an 8 × 10 grid of warm and cool white panels on
/// the ceiling (luminance 3.2) and 48 coloured strips high on the walls (luminance 8): magenta
/// and red on the left, teal and blue on the right, amber and green at the back, about 145 W
/// in all. Two boxes, a floor-to-ceiling pillar and a tilted slab cast soft shadows; a gold sphere
/// (metallic, roughness 0.12) shows glossy reflections of the panels. The camera "default"
/// stands inside near the front wall and looks into the room with a 55° vertical field of view,
/// framed for 16:9 (a 640 × 360 path-traced image has a mean pixel luminance near 0.35).
pub fn default_scene() -> Scene {
    let mut scene = Scene::default();
    let mut rng = Rng::new(0xDEFA_u64, 1);
    let m = &mut scene.materials;
    m.push(diffuse("floor", Vec3::new(0.5, 0.46, 0.41)));
    m.push(diffuse("ceiling", Vec3::splat(0.65)));
    m.push(diffuse("wall", Vec3::splat(0.6)));
    m.push(diffuse("occluder", Vec3::new(0.5, 0.55, 0.62)));
    m.push(metal("gold", Vec3::new(1.0, 0.78, 0.34), 0.12));
    let (floor, ceiling, wall, occluder, gold) = (0, 1, 2, 3, 4);
    // Hue h is material `ceiling_panel + h` at luminance 3.2 and `wall_panel + h` at 8.
    let ceiling_panel = m.len() as u32;
    for (h, &hue) in HUES.iter().enumerate() {
        m.push(emitter(
            &format!("panel_ceiling_{h}"),
            with_luminance(hue, 3.2),
        ));
    }
    let wall_panel = m.len() as u32;
    for (h, &hue) in HUES.iter().enumerate() {
        m.push(emitter(
            &format!("panel_wall_{h}"),
            with_luminance(hue, 8.0),
        ));
    }

    let (min, max) = (Vec3::new(-4.0, 0.0, -6.0), Vec3::new(4.0, 3.5, 4.0));
    let mut walls = MeshBuilder::new("room");
    room(&mut walls, min, max, floor, ceiling, [wall; 4]);
    add_static(&mut scene, walls.finish());

    // Emitters sit 1 cm in front of their surface, facing into the room.
    let mut panels = MeshBuilder::new("panels");
    let mut one_of = |hues: [u32; 2], base: u32| base + hues[rng.next_below(2) as usize];
    for ix in 0..8 {
        for iz in 0..10 {
            let c = Vec3::new(-3.5 + ix as f32, max.y - 0.01, -5.5 + iz as f32);
            let hue = one_of([0, 1], ceiling_panel);
            panels.rect(c, Vec3::NEG_Y, Vec3::X, 0.15, 0.15, hue);
        }
    }
    for i in 0..16 {
        let z = -5.6 + i as f32 * (9.2 / 15.0);
        let y = if i % 2 == 0 { 2.65 } else { 3.0 };
        let left = one_of([3, 6], wall_panel);
        let right = one_of([4, 5], wall_panel);
        let back = one_of([2, 7], wall_panel);
        let (half_u, half_v) = (0.15, 0.1);
        let c = Vec3::new(min.x + 0.01, y, z);
        panels.rect(c, Vec3::X, Vec3::NEG_Z, half_u, half_v, left);
        let c = Vec3::new(max.x - 0.01, y, z);
        panels.rect(c, Vec3::NEG_X, Vec3::Z, half_u, half_v, right);
        let c = Vec3::new(-3.6 + i as f32 * (7.2 / 15.0), 2.9, min.z + 0.01);
        panels.rect(c, Vec3::Z, Vec3::X, half_u, half_v, back);
    }
    add_static(&mut scene, panels.finish());

    // Occluders: one unit cube placed four times.
    let cube = add_mesh(&mut scene, unit_cube("cube", occluder));
    let boxes = [
        (
            "box_wide",
            Vec3::new(-1.8, 0.45, -2.5),
            Vec3::new(0.6, 0.45, 0.6),
            0.44,
        ),
        (
            "box_tall",
            Vec3::new(2.0, 0.8, -3.8),
            Vec3::new(0.4, 0.8, 0.4),
            -0.26,
        ),
        (
            "pillar",
            Vec3::new(1.3, 1.75, -0.9),
            Vec3::new(0.25, 1.75, 0.25),
            0.0,
        ),
    ];
    for (name, center, half, yaw) in boxes {
        let b = OrientedBox { center, half, yaw };
        place(&mut scene, cube, b.world_from_unit_cube(), name);
    }
    let slab = Affine3A::from_scale_rotation_translation(
        Vec3::new(1.6, 0.04, 1.0),
        Quat::from_rotation_z(0.6) * Quat::from_rotation_y(0.3),
        Vec3::new(-2.4, 2.1, -0.6),
    );
    place(&mut scene, cube, slab, "tilted_slab");

    let mut sphere = MeshBuilder::new("gold_sphere");
    sphere.uv_sphere(Vec3::new(0.1, 0.6, -3.0), 0.6, 32, 64, gold);
    add_static(&mut scene, sphere.finish());

    scene.cameras.push(look_at(
        "default",
        Vec3::new(0.0, 1.7, 3.5),
        Vec3::new(-0.2, 1.2, -6.0),
        55.0,
    ));
    scene
}

// ---------------------------------------------------------------------------------------------
// The many-light benchmark scene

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
        let (t, _) = normal.any_orthonormal_pair();
        let b = normal.cross(t);
        let alpha = TAU * rng.next_f32();
        let mut corners = [Vec3::ZERO; 3];
        for (k, corner) in corners.iter_mut().enumerate() {
            let angle = alpha + TAU * k as f32 / 3.0;
            let r = radius * (0.6 + 0.4 * rng.next_f32());
            *corner = center + r * (angle.cos() * t + angle.sin() * b);
        }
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

// ---------------------------------------------------------------------------------------------
// Small test scenes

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
    Texture {
        name: "checker".to_string(),
        width: size,
        height: size,
        texels,
        wrap_s: WrapMode::ClampToEdge,
        wrap_t: WrapMode::ClampToEdge,
        nearest: true,
    }
}

/// A 1.5 m square emitter 2 m above a diffuse floor, facing down, whose radiance is 4 × an
/// 8 × 8 white/blue checker texture (`scene.textures[0]`, sRGB-encoded, nearest filtering).
/// Camera "below" looks up at the emitter and the floor it lights.
pub fn textured_emitter() -> Scene {
    let mut scene = Scene::default();
    scene.textures.push(checker_texture());
    scene.materials.push(diffuse("floor", Vec3::splat(0.7)));
    scene.materials.push(Material {
        emissive_texture: Some(TextureRef::new(0)),
        ..emitter("checker_light", Vec3::splat(4.0))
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

/// Every named test scene with its file stem (as checked in under `scenes/`).
pub fn test_scenes() -> Vec<(&'static str, Scene)> {
    vec![
        ("cornell_box", cornell_box()),
        ("punctual_lights", punctual_lights()),
        ("textured_emitter", textured_emitter()),
        ("many_light_room", many_light_room()),
        ("glossy", glossy()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every emissive triangle in world space: (corners, material index).
    fn emissive_world_triangles(scene: &Scene) -> Vec<([Vec3; 3], u32)> {
        let mut out = Vec::new();
        for inst in &scene.instances {
            let mesh = &scene.meshes[inst.mesh as usize];
            for (tri, &m) in mesh.indices.iter().zip(&mesh.material_of_triangle) {
                if scene.materials[m as usize].is_emissive() {
                    let p = tri.map(|i| {
                        inst.world_from_object
                            .transform_point3(mesh.positions[i as usize])
                    });
                    out.push((p, m));
                }
            }
        }
        out
    }

    /// Structural checks every generated scene must pass.
    fn check_well_formed(name: &str, scene: &Scene) {
        assert!(!scene.cameras.is_empty(), "{name}: no camera");
        for mesh in &scene.meshes {
            let n = mesh.positions.len();
            assert_eq!(
                mesh.indices.len(),
                mesh.material_of_triangle.len(),
                "{name}"
            );
            if let Some(normals) = &mesh.normals {
                assert_eq!(normals.len(), n, "{name}/{}", mesh.name);
                for v in normals {
                    assert!((v.length() - 1.0).abs() < 1e-4, "{name}: normal {v}");
                }
            }
            if let Some(uvs) = &mesh.uvs[0] {
                assert_eq!(uvs.len(), n, "{name}/{}", mesh.name);
            }
            for (t, &m) in mesh.indices.iter().zip(&mesh.material_of_triangle) {
                assert!(
                    t.iter().all(|&i| (i as usize) < n),
                    "{name}: index out of range"
                );
                assert!((m as usize) < scene.materials.len(), "{name}: material {m}");
                let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
                assert!(a.is_finite() && b.is_finite() && c.is_finite(), "{name}");
                let area = 0.5 * (b - a).cross(c - a).length();
                assert!(
                    area > 1e-9,
                    "{name}/{}: degenerate triangle {t:?}",
                    mesh.name
                );
            }
        }
        for inst in &scene.instances {
            assert!((inst.mesh as usize) < scene.meshes.len(), "{name}");
            assert!(inst.world_from_object.is_finite(), "{name}");
        }
        for m in &scene.materials {
            for t in [&m.emissive_texture, &m.base_color_texture]
                .into_iter()
                .flatten()
            {
                assert!((t.texture as usize) < scene.textures.len(), "{name}");
            }
        }
    }

    /// Checks that the front face of every shading normal agrees with the winding normal.
    fn check_winding_matches_normals(name: &str, scene: &Scene) {
        for mesh in &scene.meshes {
            let Some(normals) = &mesh.normals else {
                continue;
            };
            for t in &mesh.indices {
                let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
                let geometric = (b - a).cross(c - a).normalize();
                let shading =
                    (normals[t[0] as usize] + normals[t[1] as usize] + normals[t[2] as usize])
                        .normalize();
                assert!(
                    geometric.dot(shading) > 0.5,
                    "{name}/{}: winding normal {geometric} disagrees with shading normal {shading}",
                    mesh.name
                );
            }
        }
    }

    fn all_scenes() -> Vec<(&'static str, Scene)> {
        let mut v = test_scenes();
        v.push(("default", default_scene()));
        v.push(("many_lights", many_lights(2000, 3)));
        v
    }

    /// A compact fingerprint of everything a scene holds (Debug output is exhaustive).
    fn fingerprint(scene: &Scene) -> String {
        format!("{scene:?}")
    }

    #[test]
    fn scenes_are_well_formed() {
        for (name, scene) in all_scenes() {
            check_well_formed(name, &scene);
            check_winding_matches_normals(name, &scene);
        }
    }

    #[test]
    fn generators_are_deterministic() {
        assert_eq!(fingerprint(&default_scene()), fingerprint(&default_scene()));
        assert_eq!(
            fingerprint(&many_lights(500, 11)),
            fingerprint(&many_lights(500, 11))
        );
        assert_ne!(
            fingerprint(&many_lights(500, 11)),
            fingerprint(&many_lights(500, 12)),
            "different seeds gave the same scene"
        );
        for ((name, a), (_, b)) in test_scenes().into_iter().zip(test_scenes()) {
            assert_eq!(
                fingerprint(&a),
                fingerprint(&b),
                "{name} is not deterministic"
            );
        }
    }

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

    #[test]
    fn default_scene_has_many_coloured_panels_facing_into_the_room() {
        let scene = default_scene();
        let emissive = emissive_world_triangles(&scene);
        let panels = emissive.len() / 2;
        assert!((64..=200).contains(&panels), "{panels} panels");
        let colours: std::collections::BTreeSet<u32> = emissive.iter().map(|e| e.1).collect();
        assert!(colours.len() >= 6, "only {} emitter colours", colours.len());
        // Every panel emits toward the room centre.
        let centre = Vec3::new(0.0, 1.75, -1.0);
        for (p, _) in &emissive {
            let n = (p[1] - p[0]).cross(p[2] - p[0]);
            assert!(
                n.dot(centre - p[0]) > 0.0,
                "panel {p:?} faces away from the room"
            );
        }
        assert_eq!(scene.cameras[0].name, "default");
        // The camera is inside the room.
        let eye = scene.cameras[0].world_from_camera.translation;
        let b = scene.bounds();
        assert!(Vec3::from(eye).cmpgt(b.min).all() && Vec3::from(eye).cmplt(b.max).all());
        assert!(scene
            .materials
            .iter()
            .any(|m| m.metallic > 0.5 && m.roughness < 0.3));
    }

    #[test]
    fn sphere_winding_faces_outward() {
        let mut b = MeshBuilder::new("s");
        b.uv_sphere(Vec3::new(1.0, 2.0, 3.0), 0.5, 8, 16, 0);
        let mesh = b.finish();
        assert_eq!(mesh.indices.len(), 2 * 8 * 16 - 2 * 16);
        for t in &mesh.indices {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            let n = (b - a).cross(c - a);
            assert!(n.length() > 0.0);
            assert!(n.dot((a + b + c) / 3.0 - Vec3::new(1.0, 2.0, 3.0)) > 0.0);
        }
    }

    #[test]
    fn cuboid_faces_outward_and_closed() {
        let mut b = MeshBuilder::new("c");
        b.cuboid(
            Vec3::ZERO,
            Vec3::new(1.0, 2.0, 3.0),
            Quat::from_rotation_y(0.3),
            0,
        );
        let mesh = b.finish();
        assert_eq!(mesh.indices.len(), 12);
        let mut area = 0.0;
        let mut flux = 0.0; // divergence theorem: ∮ x·n dA = 3·volume
        for t in &mesh.indices {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            let n = 0.5 * (b - a).cross(c - a);
            area += n.length();
            flux += ((a + b + c) / 3.0).dot(n);
        }
        let expected_area = 2.0 * (2.0 * 4.0 + 4.0 * 6.0 + 2.0 * 6.0);
        assert!((area - expected_area).abs() < 1e-3, "area {area}");
        assert!(
            (flux - 3.0 * 48.0).abs() < 1e-2,
            "expected 3·volume = 144, got {flux}"
        );
    }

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
