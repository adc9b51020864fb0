//! Materials: the glTF 2.0 metallic-roughness model (with KHR_materials_specular and
//! KHR_materials_emissive_strength) and its textures.

pub mod texture;

pub use texture::{Texture, TextureRef, WrapMode};

use glam::{Vec3, Vec4};

/// A glTF metallic-roughness material. Factors are linear; each texture multiplies its factor.
#[derive(Clone, Debug)]
pub struct Material {
    /// Material name.
    pub name: String,
    /// `baseColorFactor` (linear RGBA).
    pub base_color: Vec4,
    /// `baseColorTexture` (sRGB-encoded).
    pub base_color_texture: Option<TextureRef>,
    /// `metallicFactor`.
    pub metallic: f32,
    /// `roughnessFactor` (perceptual roughness; GGX alpha = roughness²).
    pub roughness: f32,
    /// `metallicRoughnessTexture` (linear; roughness in G, metallic in B).
    pub metallic_roughness_texture: Option<TextureRef>,
    /// `emissiveFactor` × KHR_materials_emissive_strength (radiance, W/(m² sr) per channel).
    pub emissive: Vec3,
    /// `emissiveTexture` (sRGB-encoded).
    pub emissive_texture: Option<TextureRef>,
    /// `normalTexture` (tangent space, linear).
    pub normal_texture: Option<TextureRef>,
    /// `normalTexture.scale`.
    pub normal_scale: f32,
    /// KHR_materials_specular `specularFactor` (0 gives an exactly Lambertian dielectric).
    pub specular: f32,
    /// KHR_materials_specular `specularTexture` (A channel).
    pub specular_texture: Option<TextureRef>,
    /// KHR_materials_specular `specularColorFactor` (linear RGB).
    pub specular_color: Vec3,
    /// KHR_materials_specular `specularColorTexture` (sRGB-encoded).
    pub specular_color_texture: Option<TextureRef>,
    /// `doubleSided`: back faces shade (and emit) like front faces.
    pub double_sided: bool,
}

impl Default for Material {
    /// glTF's default material: white, fully metallic factor 1 and roughness 1 per the spec.
    fn default() -> Self {
        Material {
            name: "default".to_string(),
            base_color: Vec4::ONE,
            base_color_texture: None,
            metallic: 1.0,
            roughness: 1.0,
            metallic_roughness_texture: None,
            emissive: Vec3::ZERO,
            emissive_texture: None,
            normal_texture: None,
            normal_scale: 1.0,
            specular: 1.0,
            specular_texture: None,
            specular_color: Vec3::ONE,
            specular_color_texture: None,
            double_sided: false,
        }
    }
}

impl Material {
    /// True when the material emits anywhere (factor non-zero).
    pub fn is_emissive(&self) -> bool {
        self.emissive.max_element() > 0.0
    }
}
