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
//! | [`many_lights`](fn@many_lights) | benchmarks: `n` small emissive triangles over a field of boxes |
//! | [`cornell_box`] | the classic diffuse box with one ceiling emitter and two instanced boxes |
//! | [`punctual_lights`] | point, spot and directional lights, no emissive geometry |
//! | [`textured_emitter`] | an emitter whose radiance is a checker texture |
//! | [`one_texel_emitter`] | an emitter whose texture is black but for one texel |
//! | [`many_light_room`] | a room with 320 small emitters over two decades of radiance |
//! | [`glossy`] | a rough metallic floor and a rough dielectric sphere |
//! | [`softbox_among_lamps`] | a dim softbox among bright lamps that light nothing seen: robustness |
//! | [`window_room`] | a closed room lit only by the sun through one window: indirect lighting |
//!
//! The shared vocabulary (materials, the emitter palette, the mesh builder, rooms, cameras,
//! placing) lives here; each generator has its own file: [`default_scene`] in `default_room`,
//! [`many_lights()`] in `many_lights`, the small test scenes in `test_scenes`, [`window_room`]
//! (also a test scene) in `window_room`.

mod default_room;
mod many_lights;
mod scale;
mod softbox;
mod test_scenes;
mod window_room;

pub use default_room::default_scene;
pub use many_lights::{many_lights, MANY_LIGHTS_POWER};
pub use scale::{scale, ScaleCounts, ScaleError, SCALE_MAX_TRIANGLES, SCALE_SIDE};
pub use softbox::{softbox_among_lamps, LAMP_RADIANCE, SOFTBOX_RADIANCE};
pub use test_scenes::{
    cornell_box, glossy, many_light_room, one_texel_emitter, punctual_lights, textured_emitter,
};
pub use window_room::window_room;

use std::f32::consts::{PI, TAU};

use glam::{Affine3A, Mat4, Quat, Vec2, Vec3};

use super::{Camera, Instance, Mesh, Scene};
use crate::materials::Material;
use crate::sampling::Rng;

/// Rec. 709 luminance weights (linear RGB).
const LUMINANCE: Vec3 = Vec3::new(0.2126, 0.7152, 0.0722);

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
// The list of test scenes

/// Every named test scene with its file stem (as checked in under `scenes/`).
pub fn test_scenes() -> Vec<(&'static str, Scene)> {
    vec![
        ("cornell_box", cornell_box()),
        ("punctual_lights", punctual_lights()),
        ("textured_emitter", textured_emitter()),
        ("many_light_room", many_light_room()),
        ("glossy", glossy()),
        ("window_room", window_room()),
    ]
}

/// A triangle around `center` in the plane of `normal`, its corners at 0.6–1 × `radius`, wound
/// counter-clockwise seen from `normal`'s side.
fn triangle_around(center: Vec3, normal: Vec3, radius: f32, rng: &mut Rng) -> [Vec3; 3] {
    let (t, _) = normal.any_orthonormal_pair();
    let b = normal.cross(t);
    let alpha = TAU * rng.next_f32();
    let mut corners = [Vec3::ZERO; 3];
    for (k, corner) in corners.iter_mut().enumerate() {
        let angle = alpha + TAU * k as f32 / 3.0;
        let r = radius * (0.6 + 0.4 * rng.next_f32());
        *corner = center + r * (angle.cos() * t + angle.sin() * b);
    }
    corners
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every emissive triangle in world space: (corners, material index).
    pub(super) fn emissive_world_triangles(scene: &Scene) -> Vec<([Vec3; 3], u32)> {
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
    pub(super) fn check_well_formed(name: &str, scene: &Scene) {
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
}
