//! The scene as loaded: meshes (each one Embree geometry), instances of them, materials,
//! textures, cameras and punctual lights. Everything is in world units and linear RGB.
//!
//! A glTF mesh used by several nodes is one [`Mesh`] with several [`Instance`]s: it is built
//! into the acceleration structure once.

pub mod camera;
pub mod generate;
pub mod gltf;
pub mod gltf_write;
pub mod info;

pub use self::gltf::{load, load_from_slice, LoadError};
pub use camera::{select_camera, Camera, CameraError};

use glam::{Affine3A, Vec2, Vec3, Vec4};

use crate::materials::{Material, Texture};

/// A triangle mesh in its object space. All glTF primitives of a glTF mesh are merged into one,
/// with a material per triangle.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// The glTF mesh name, or `mesh<N>`.
    pub name: String,
    /// Vertex positions (object space).
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals (object space), when the file has them.
    pub normals: Option<Vec<Vec3>>,
    /// Per-vertex tangents (xyz, w = bitangent sign), when the file has them.
    pub tangents: Option<Vec<Vec4>>,
    /// Texture coordinate sets `TEXCOORD_0` and `TEXCOORD_1`.
    pub uvs: [Option<Vec<Vec2>>; 2],
    /// Triangles as vertex indices.
    pub indices: Vec<[u32; 3]>,
    /// Index into [`Scene::materials`] for every triangle.
    pub material_of_triangle: Vec<u32>,
}

/// A placement of a [`Mesh`] in the world.
#[derive(Clone, Debug)]
pub struct Instance {
    /// Index into [`Scene::meshes`].
    pub mesh: u32,
    /// Object-to-world transform (the node's global transform).
    pub world_from_object: Affine3A,
    /// The glTF node name, or `node<N>`.
    pub name: String,
}

/// What kind of punctual light (KHR_lights_punctual).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PunctualKind {
    /// Emits `intensity` W/sr in every direction.
    Point,
    /// A point light restricted to a cone around `direction`, with the KHR smooth falloff
    /// between the inner and outer cone angles (radians).
    Spot {
        /// Full intensity inside this angle.
        inner_cone_angle: f32,
        /// Zero outside this angle.
        outer_cone_angle: f32,
    },
    /// Parallel light travelling along `direction`, with irradiance `intensity` W/m² on a
    /// surface facing it.
    Directional,
}

/// A KHR_lights_punctual light placed in the world.
///
/// Units: glTF writes candela (point, spot) and lux (directional); `restir` renders in
/// radiometric units and reads those numbers as W/sr and W/m² with no photometric conversion,
/// so a point light of intensity I at distance d gives irradiance I/d² on a facing surface.
#[derive(Clone, Debug)]
pub struct PunctualLight {
    /// The light's name.
    pub name: String,
    /// Point, spot or directional.
    pub kind: PunctualKind,
    /// Linear RGB colour times intensity.
    pub intensity: Vec3,
    /// World position (unused for directional lights).
    pub position: Vec3,
    /// World direction the light shines along (the node's -Z), unit length.
    pub direction: Vec3,
    /// KHR `range`: beyond it the light contributes nothing, with the extension's recommended
    /// smooth window `clamp(1 - (d/range)^4, 0, 1)^2`. `None` is infinite.
    pub range: Option<f32>,
}

/// A loaded scene.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Meshes, each built once.
    pub meshes: Vec<Mesh>,
    /// Placements of meshes.
    pub instances: Vec<Instance>,
    /// Materials; index `materials.len() - 1` may be the default material.
    pub materials: Vec<Material>,
    /// Decoded textures.
    pub textures: Vec<Texture>,
    /// Cameras in file order.
    pub cameras: Vec<Camera>,
    /// Punctual lights.
    pub lights: Vec<PunctualLight>,
    /// Problems found while loading that did not stop it (skipped primitives, ...), one line each.
    pub warnings: Vec<String>,
}

/// World-space bounds of a scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Minimum corner.
    pub min: Vec3,
    /// Maximum corner.
    pub max: Vec3,
}

impl Bounds {
    /// The empty box.
    pub const EMPTY: Bounds = Bounds {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    /// Grows the box to hold `p`.
    pub fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    /// True when nothing was added.
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x
    }

    /// The box's centre.
    pub fn center(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    /// Length of the box's diagonal.
    pub fn diagonal(&self) -> f32 {
        (self.max - self.min).length()
    }
}

impl Scene {
    /// World bounds of every instanced triangle vertex.
    pub fn bounds(&self) -> Bounds {
        let mut b = Bounds::EMPTY;
        for inst in &self.instances {
            for &p in &self.meshes[inst.mesh as usize].positions {
                b.grow(inst.world_from_object.transform_point3(p));
            }
        }
        b
    }

    /// Number of triangles in the world (instances counted as often as they are placed).
    pub fn world_triangle_count(&self) -> usize {
        self.instances
            .iter()
            .map(|i| self.meshes[i.mesh as usize].indices.len())
            .sum()
    }
}
