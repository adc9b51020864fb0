//! Materials: metallic-roughness factors, emission, KHR_materials_specular, and texture
//! references with KHR_texture_transform.

use glam::{Affine2, Vec2, Vec3};
use gltf::json;

use super::{Document, WriteError};
use crate::materials::{AlphaMode, Material, TextureRef};

impl Document {
    /// A texture reference, with KHR_texture_transform unless the transform is the identity.
    fn info(&mut self, r: &TextureRef, material: &str) -> Result<json::texture::Info, WriteError> {
        let extensions = if r.transform == Affine2::IDENTITY {
            None
        } else {
            let (offset, rotation, scale) =
                decompose_texture_transform(r.transform).ok_or_else(|| {
                    WriteError::InvalidScene(format!(
                        "material \"{material}\": texture transform {:?} has shear or no inverse; \
                     KHR_texture_transform holds only offset · rotation · scale",
                        r.transform
                    ))
                })?;
            self.extensions.insert("KHR_texture_transform");
            Some(json::extensions::texture::Info {
                texture_transform: Some(json::extensions::texture::TextureTransform {
                    offset: json::extensions::texture::TextureTransformOffset(offset.to_array()),
                    rotation: json::extensions::texture::TextureTransformRotation(rotation),
                    scale: json::extensions::texture::TextureTransformScale(scale.to_array()),
                    tex_coord: None,
                    extras: Default::default(),
                }),
            })
        };
        Ok(json::texture::Info {
            index: json::Index::new(r.texture),
            tex_coord: r.tex_coord,
            extensions,
            extras: Default::default(),
        })
    }

    fn opt_info(
        &mut self,
        r: &Option<TextureRef>,
        material: &str,
    ) -> Result<Option<json::texture::Info>, WriteError> {
        r.as_ref().map(|r| self.info(r, material)).transpose()
    }

    pub(super) fn material(&mut self, m: &Material) -> Result<json::Material, WriteError> {
        use json::material::{EmissiveFactor, PbrBaseColorFactor, StrengthFactor};
        let name = m.name.as_str();
        let peak = m.emissive.max_element();
        let (emissive_factor, strength) = if peak > 1.0 {
            self.extensions.insert("KHR_materials_emissive_strength");
            (m.emissive / peak, Some(peak))
        } else {
            (m.emissive, None)
        };
        let specular_is_default = m.specular == 1.0
            && m.specular_color == Vec3::ONE
            && m.specular_texture.is_none()
            && m.specular_color_texture.is_none();
        let specular = if specular_is_default {
            None
        } else {
            self.extensions.insert("KHR_materials_specular");
            Some(json::extensions::material::Specular {
                specular_factor: json::extensions::material::SpecularFactor(m.specular),
                specular_texture: self.opt_info(&m.specular_texture, name)?,
                specular_color_factor: json::extensions::material::SpecularColorFactor(
                    m.specular_color.to_array(),
                ),
                specular_color_texture: self.opt_info(&m.specular_color_texture, name)?,
                extras: Default::default(),
            })
        };
        // gltf-json has no typed KHR_texture_transform on normal textures: it is patched into
        // the JSON afterwards (see `to_json`).
        let normal_texture = match &m.normal_texture {
            Some(r) => {
                let info = self.info(r, name)?;
                if let Some(t) = info.extensions.and_then(|e| e.texture_transform) {
                    self.normal_transforms.push((
                        self.root.materials.len(),
                        t.offset.0,
                        t.rotation.0,
                        t.scale.0,
                    ));
                }
                Some(json::material::NormalTexture {
                    index: info.index,
                    scale: m.normal_scale,
                    tex_coord: info.tex_coord,
                    extensions: None,
                    extras: Default::default(),
                })
            }
            None => None,
        };
        let extensions = (specular.is_some() || strength.is_some()).then(|| {
            json::extensions::material::Material {
                specular,
                emissive_strength: strength.map(|s| json::extensions::material::EmissiveStrength {
                    emissive_strength: json::extensions::material::EmissiveStrengthFactor(s),
                }),
            }
        });
        let (alpha_mode, alpha_cutoff) = match m.alpha_mode {
            AlphaMode::Opaque => (json::material::AlphaMode::Opaque, None),
            AlphaMode::Mask { cutoff } if !(cutoff.is_finite() && cutoff >= 0.0) => {
                return Err(WriteError::InvalidScene(format!(
                    "material \"{name}\": alphaCutoff {cutoff} is not a finite number ≥ 0"
                )))
            }
            AlphaMode::Mask { cutoff } => (
                json::material::AlphaMode::Mask,
                Some(json::material::AlphaCutoff(cutoff)),
            ),
            AlphaMode::Blend => (json::material::AlphaMode::Blend, None),
        };
        Ok(json::Material {
            name: Some(m.name.clone()),
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: PbrBaseColorFactor(m.base_color.to_array()),
                base_color_texture: self.opt_info(&m.base_color_texture, name)?,
                metallic_factor: StrengthFactor(m.metallic),
                roughness_factor: StrengthFactor(m.roughness),
                metallic_roughness_texture: self.opt_info(&m.metallic_roughness_texture, name)?,
                extensions: None,
                extras: Default::default(),
            },
            normal_texture,
            emissive_texture: self.opt_info(&m.emissive_texture, name)?,
            emissive_factor: EmissiveFactor(emissive_factor.to_array()),
            double_sided: m.double_sided,
            alpha_mode: json::validation::Checked::Valid(alpha_mode),
            alpha_cutoff,
            extensions,
            ..Default::default()
        })
    }
}

/// Splits a texture transform into KHR_texture_transform's offset, rotation and scale
/// (`uv' = T · R · S · uv`, see [`crate::scene::gltf::texture_transform_affine`]); `None` when the
/// map has shear or is singular.
pub fn decompose_texture_transform(t: Affine2) -> Option<(Vec2, f32, Vec2)> {
    let c0 = t.matrix2.x_axis;
    let c1 = t.matrix2.y_axis;
    let sx = c0.length();
    if !(sx > 0.0 && sx.is_finite()) {
        return None;
    }
    // Column 0 is sx · (cos r, −sin r); column 1 is sy · (sin r, cos r).
    let rotation = (-c0.y).atan2(c0.x);
    let (sin, cos) = rotation.sin_cos();
    let sy = c1.dot(Vec2::new(sin, cos));
    let scale = Vec2::new(sx, sy);
    let rebuilt = crate::scene::gltf::texture_transform_affine(t.translation, rotation, scale);
    let tolerance = 1e-5 * (1.0 + sx.max(sy.abs()));
    let close = (rebuilt.matrix2.x_axis - c0).abs().max_element() <= tolerance
        && (rebuilt.matrix2.y_axis - c1).abs().max_element() <= tolerance
        && sy != 0.0;
    close.then_some((t.translation, rotation, scale))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decompose_inverts_the_loader_transform() {
        let mut rng = crate::sampling::Rng::new(3, 4);
        for _ in 0..1000 {
            let offset = 4.0 * (rng.next_vec2() - Vec2::splat(0.5));
            let rotation = 6.0 * (rng.next_f32() - 0.5);
            let mut scale = 0.1 + 3.0 * rng.next_vec2();
            if rng.next_f32() < 0.5 {
                scale.y = -scale.y;
            }
            let t = crate::scene::gltf::texture_transform_affine(offset, rotation, scale);
            let (o, r, s) = decompose_texture_transform(t).expect("no shear");
            let back = crate::scene::gltf::texture_transform_affine(o, r, s);
            assert!(
                back.abs_diff_eq(t, 1e-5),
                "offset {offset} rotation {rotation} scale {scale}: decomposed to {o} {r} {s}"
            );
        }
        let shear = Affine2::from_cols_array(&[1.0, 0.0, 0.5, 1.0, 0.0, 0.0]);
        assert!(
            decompose_texture_transform(shear).is_none(),
            "shear accepted"
        );
        assert!(decompose_texture_transform(Affine2::ZERO).is_none());
    }
}
