//! Materials and textures: glTF metallic-roughness materials with their extensions
//! (KHR_materials_emissive_strength, KHR_materials_specular, KHR_texture_transform), texture
//! samplers, and image decoding (PNG, JPEG, and WebP for EXT_texture_webp). A texture left
//! without an image by `document` (KTX2 only) is not loaded; material slots that use it are
//! empty, so the material's factors apply alone.

use std::collections::HashMap;
use std::io::Cursor;

use glam::{Affine2, Mat2, Vec2, Vec3, Vec4};

use super::buffers::decode_data_uri;
use super::{check_range, data_err, io_text, problem, Kind, Loader, Res};
use super::{MAX_TEXTURE_SIDE, MAX_TEXTURE_TEXELS};
use crate::materials::{AlphaMode, Material, Texture, TextureRef, WrapMode};

/// KHR_texture_transform as an affine map: uv' = T · R · S · uv, with the extension's rotation
/// matrix R = [[cos r, sin r], [−sin r, cos r]] (rows), i.e. a positive rotation turns the
/// texture counter-clockwise in uv space with v pointing down.
pub fn texture_transform_affine(offset: Vec2, rotation: f32, scale: Vec2) -> Affine2 {
    let (sin, cos) = rotation.sin_cos();
    Affine2::from_mat2_translation(
        Mat2::from_cols(
            Vec2::new(cos, -sin) * scale.x,
            Vec2::new(sin, cos) * scale.y,
        ),
        offset,
    )
}

/// A KHR_texture_transform read from a texture info.
struct TexTransform {
    offset: [f32; 2],
    rotation: f32,
    scale: [f32; 2],
    tex_coord: Option<u32>,
}

fn wrap_mode(w: gltf::texture::WrappingMode) -> WrapMode {
    match w {
        gltf::texture::WrappingMode::Repeat => WrapMode::Repeat,
        gltf::texture::WrappingMode::MirroredRepeat => WrapMode::MirroredRepeat,
        gltf::texture::WrappingMode::ClampToEdge => WrapMode::ClampToEdge,
    }
}

/// Decodes a PNG, JPEG or WebP image to RGBA texels in [0, 1], refusing oversized images before
/// decoding.
fn decode_image(bytes: &[u8], what: &str) -> Res<(u32, u32, Vec<Vec4>)> {
    let img_err = |t: String| problem(Kind::Image, format!("{what}: {t}"));
    let reader = image::ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| img_err(io_text(&e)))?;
    let format = match reader.format() {
        Some(
            f @ (image::ImageFormat::Png | image::ImageFormat::Jpeg | image::ImageFormat::WebP),
        ) => f,
        Some(f) => {
            return Err(img_err(format!(
                "{f:?} images are not supported (PNG, JPEG and WebP are)"
            )))
        }
        None => {
            return Err(img_err(
                "unrecognized image format (PNG, JPEG and WebP are supported)".to_string(),
            ))
        }
    };
    let (width, height) = reader
        .into_dimensions()
        .map_err(|e| img_err(format!("cannot decode: {e}")))?;
    if width == 0 || height == 0 {
        return Err(img_err(format!("image is {width}×{height} texels")));
    }
    if width > MAX_TEXTURE_SIDE
        || height > MAX_TEXTURE_SIDE
        || width as u64 * height as u64 > MAX_TEXTURE_TEXELS
    {
        return Err(img_err(format!(
            "image is {width}×{height} texels, more than the limit of {MAX_TEXTURE_SIDE} per side \
             and {MAX_TEXTURE_TEXELS} in all"
        )));
    }
    let mut reader = image::ImageReader::with_format(Cursor::new(bytes), format);
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_TEXTURE_SIDE);
    limits.max_image_height = Some(MAX_TEXTURE_SIDE);
    limits.max_alloc = Some(MAX_TEXTURE_TEXELS * 8);
    reader.limits(limits);
    let decoded = reader
        .decode()
        .map_err(|e| img_err(format!("cannot decode: {e}")))?;
    let rgba = decoded.to_rgba32f();
    let texels = rgba.pixels().map(|p| Vec4::from_array(p.0)).collect();
    Ok((rgba.width(), rgba.height(), texels))
}

impl Loader<'_> {
    /// `materials[i].normalTexture.extensions.KHR_texture_transform`, which the `gltf` crate
    /// does not expose.
    fn normal_texture_transform(&self, material: usize) -> Res<Option<TexTransform>> {
        let pointer =
            format!("/materials/{material}/normalTexture/extensions/KHR_texture_transform");
        let Some(value) = self.raw.pointer(&pointer) else {
            return Ok(None);
        };
        let bad = || {
            data_err(format!(
                "material {material}: normalTexture KHR_texture_transform is malformed"
            ))
        };
        let pair = |key: &str, default: [f32; 2]| -> Res<[f32; 2]> {
            match value.get(key) {
                None => Ok(default),
                Some(v) => {
                    let a = v.as_array().filter(|a| a.len() == 2).ok_or_else(bad)?;
                    let x = a[0].as_f64().ok_or_else(bad)? as f32;
                    let y = a[1].as_f64().ok_or_else(bad)? as f32;
                    Ok([x, y])
                }
            }
        };
        let rotation = match value.get("rotation") {
            None => 0.0,
            Some(v) => v.as_f64().ok_or_else(bad)? as f32,
        };
        let tex_coord = match value.get("texCoord") {
            None => None,
            Some(v) => Some(
                v.as_u64()
                    .and_then(|t| u32::try_from(t).ok())
                    .ok_or_else(bad)?,
            ),
        };
        Ok(Some(TexTransform {
            offset: pair("offset", [0.0, 0.0])?,
            rotation,
            scale: pair("scale", [1.0, 1.0])?,
            tex_coord,
        }))
    }

    /// A material's use of a texture, with its texture transform and coordinate set.
    fn texture_ref(
        &self,
        what: &str,
        slot: &str,
        texture: usize,
        tex_coord: u32,
        transform: Option<TexTransform>,
    ) -> Res<Option<TextureRef>> {
        let mut affine = Affine2::IDENTITY;
        let mut tex_coord = tex_coord;
        if let Some(t) = transform {
            let values = [t.offset[0], t.offset[1], t.rotation, t.scale[0], t.scale[1]];
            if values.iter().any(|v| !v.is_finite()) {
                return Err(data_err(format!(
                    "{what}: {slot} KHR_texture_transform has non-finite values"
                )));
            }
            affine = texture_transform_affine(
                Vec2::from_array(t.offset),
                t.rotation,
                Vec2::from_array(t.scale),
            );
            tex_coord = t.tex_coord.unwrap_or(tex_coord);
        }
        // A texture without an image (KTX2 only, or none): the material keeps its factors.
        let Some(texture) = self.texture_slots.get(texture).copied().flatten() else {
            return Ok(None);
        };
        if tex_coord > 1 {
            self.warn(format!(
                "{what}: {slot} uses TEXCOORD_{tex_coord}; only TEXCOORD_0 and TEXCOORD_1 are loaded, so the texture is not used"
            ));
            return Ok(None);
        }
        Ok(Some(TextureRef {
            texture,
            tex_coord,
            transform: affine,
        }))
    }

    fn info_ref(
        &self,
        what: &str,
        slot: &str,
        info: Option<gltf::texture::Info>,
    ) -> Res<Option<TextureRef>> {
        let Some(info) = info else { return Ok(None) };
        let transform = info.texture_transform().map(|t| TexTransform {
            offset: t.offset(),
            rotation: t.rotation(),
            scale: t.scale(),
            tex_coord: t.tex_coord(),
        });
        self.texture_ref(
            what,
            slot,
            info.texture().index(),
            info.tex_coord(),
            transform,
        )
    }

    /// `alphaMode` and `alphaCutoff` (glTF default 0.5). The cutoff must be finite and ≥ 0 (the
    /// schema's minimum); one above 1 is valid but cuts the whole surface away, which is
    /// reported as a warning. A cutoff given with another mode is ignored, as the spec says.
    fn alpha_mode(&self, what: &str, m: &gltf::Material) -> Res<AlphaMode> {
        Ok(match m.alpha_mode() {
            gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
            gltf::material::AlphaMode::Blend => AlphaMode::Blend,
            gltf::material::AlphaMode::Mask => {
                let cutoff = m.alpha_cutoff().unwrap_or(AlphaMode::DEFAULT_CUTOFF);
                check_range(what, "alphaCutoff", &[cutoff], 0.0, f32::INFINITY)?;
                if cutoff > 1.0 {
                    self.warn(format!(
                        "{what}: alphaCutoff {cutoff} is above 1, so the whole surface is cut away"
                    ));
                }
                AlphaMode::Mask { cutoff }
            }
        })
    }

    pub(super) fn convert_material(&self, m: &gltf::Material) -> Res<Material> {
        let index = m.index().unwrap_or(0);
        let name = m
            .name()
            .map(str::to_string)
            .unwrap_or_else(|| format!("material{index}"));
        let what = format!("material {index} \"{name}\"");
        let pbr = m.pbr_metallic_roughness();
        check_range(&what, "baseColorFactor", &pbr.base_color_factor(), 0.0, 1.0)?;
        check_range(&what, "metallicFactor", &[pbr.metallic_factor()], 0.0, 1.0)?;
        check_range(
            &what,
            "roughnessFactor",
            &[pbr.roughness_factor()],
            0.0,
            1.0,
        )?;
        check_range(&what, "emissiveFactor", &m.emissive_factor(), 0.0, 1.0)?;
        let strength = m.emissive_strength().unwrap_or(1.0);
        check_range(&what, "emissiveStrength", &[strength], 0.0, f32::INFINITY)?;
        let emissive = Vec3::from_array(m.emissive_factor()) * strength;
        if !emissive.is_finite() {
            return Err(data_err(format!("{what}: emissive radiance overflows")));
        }
        let alpha_mode = self.alpha_mode(&what, m)?;
        let (normal_texture, normal_scale) = match m.normal_texture() {
            Some(nt) => {
                check_range(
                    &what,
                    "normalTexture.scale",
                    &[nt.scale()],
                    f32::MIN,
                    f32::MAX,
                )?;
                let transform = self.normal_texture_transform(index)?;
                let r = self.texture_ref(
                    &what,
                    "normalTexture",
                    nt.texture().index(),
                    nt.tex_coord(),
                    transform,
                )?;
                (r, nt.scale())
            }
            None => (None, 1.0),
        };
        let mut material = Material {
            name: name.clone(),
            base_color: Vec4::from_array(pbr.base_color_factor()),
            base_color_texture: self.info_ref(
                &what,
                "baseColorTexture",
                pbr.base_color_texture(),
            )?,
            metallic: pbr.metallic_factor(),
            roughness: pbr.roughness_factor(),
            metallic_roughness_texture: self.info_ref(
                &what,
                "metallicRoughnessTexture",
                pbr.metallic_roughness_texture(),
            )?,
            emissive,
            emissive_texture: self.info_ref(&what, "emissiveTexture", m.emissive_texture())?,
            normal_texture,
            normal_scale,
            double_sided: m.double_sided(),
            alpha_mode,
            ..Material::default()
        };
        if let Some(spec) = m.specular() {
            check_range(&what, "specularFactor", &[spec.specular_factor()], 0.0, 1.0)?;
            check_range(
                &what,
                "specularColorFactor",
                &spec.specular_color_factor(),
                0.0,
                f32::INFINITY,
            )?;
            material.specular = spec.specular_factor();
            material.specular_color = Vec3::from_array(spec.specular_color_factor());
            material.specular_texture =
                self.info_ref(&what, "specularTexture", spec.specular_texture())?;
            material.specular_color_texture =
                self.info_ref(&what, "specularColorTexture", spec.specular_color_texture())?;
        }
        Ok(material)
    }

    /// The encoded bytes of an image and a label for messages.
    fn image_bytes(&self, image: &gltf::Image) -> Res<(Vec<u8>, String)> {
        let i = image.index();
        match image.source() {
            gltf::image::Source::View { view, .. } => {
                let label = match image.name() {
                    Some(n) => format!("image {i} \"{n}\""),
                    None => format!("image {i}"),
                };
                let bytes = self
                    .view_bytes(&view)
                    .map_err(|p| data_err(format!("{label}: {}", p.text)))?;
                Ok((bytes.to_vec(), label))
            }
            gltf::image::Source::Uri { uri, .. } => {
                if let Some(decoded) = decode_data_uri(uri) {
                    let label = format!("image {i}");
                    return decoded
                        .map(|bytes| (bytes, label.clone()))
                        .map_err(|e| problem(Kind::Image, format!("{label}: {e}")));
                }
                let what = format!("image {i}");
                let path = self.resolve(uri, &what)?;
                let bytes = std::fs::read(&path).map_err(|e| {
                    problem(
                        Kind::Image,
                        format!("{what}: cannot read \"{uri}\": {}", io_text(&e)),
                    )
                })?;
                Ok((bytes, format!("image {i} \"{uri}\"")))
            }
        }
    }

    /// Decodes every glTF texture that has an image (each image once), in glTF texture order.
    pub(super) fn load_textures(&self) -> Res<Vec<Texture>> {
        let mut decoded: HashMap<usize, (u32, u32, Vec<Vec4>, String)> = HashMap::new();
        let mut textures = Vec::new();
        for texture in self.doc.textures() {
            // Without an image (see `document`), `source()` would not name one.
            if self.texture_slots.get(texture.index()) == Some(&None) {
                continue;
            }
            let image = texture.source();
            if let std::collections::hash_map::Entry::Vacant(slot) = decoded.entry(image.index()) {
                let (bytes, label) = self.image_bytes(&image)?;
                let (w, h, texels) = decode_image(&bytes, &label)?;
                let name = image
                    .name()
                    .map(str::to_string)
                    .or_else(|| match image.source() {
                        gltf::image::Source::Uri { uri, .. } if !uri.starts_with("data:") => {
                            Some(uri.to_string())
                        }
                        _ => None,
                    })
                    .unwrap_or_else(|| format!("image{}", image.index()));
                slot.insert((w, h, texels, name));
            }
            let (width, height, texels, image_name) = &decoded[&image.index()];
            let sampler = texture.sampler();
            textures.push(Texture {
                name: texture
                    .name()
                    .map(str::to_string)
                    .unwrap_or_else(|| image_name.clone()),
                width: *width,
                height: *height,
                texels: texels.clone(),
                wrap_s: wrap_mode(sampler.wrap_s()),
                wrap_t: wrap_mode(sampler.wrap_t()),
                nearest: sampler.mag_filter() == Some(gltf::texture::MagFilter::Nearest),
            });
        }
        Ok(textures)
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::super::{load_from_slice, LoadError};
    use super::*;
    use base64::Engine as _;

    #[test]
    fn textures_left_out_empty_their_slots_and_the_others_move_up() {
        let mut png = Vec::new();
        image::RgbaImage::from_pixel(1, 1, image::Rgba([255, 128, 0, 255]))
            .write_to(&mut Cursor::new(&mut png), image::ImageFormat::Png)
            .expect("PNG encodes");
        let b64 = base64::engine::general_purpose::STANDARD.encode(&png);
        let extra = format!(
            r#","materials":[{{"emissiveTexture":{{"index":0}},"emissiveFactor":[1,1,1],
                "pbrMetallicRoughness":{{"baseColorTexture":{{"index":1}}}}}}],
            "textures":[{{"extensions":{{"KHR_texture_basisu":{{"source":0}}}}}},{{"source":1}}],
            "images":[{{"uri":"data:image/ktx2;base64,AAAA"}},{{"uri":"data:image/png;base64,{b64}"}}]"#
        );
        let s = load_from_slice(&triangle_doc(&[""], &extra), None, "slots.gltf").expect("loads");
        assert_eq!(s.textures.len(), 1, "only the PNG texture is loaded");
        assert_eq!(
            s.textures[0].texels,
            vec![Vec4::new(1.0, 128.0 / 255.0, 0.0, 1.0)]
        );
        let m = &s.materials[0];
        assert!(
            m.emissive_texture.is_none(),
            "the KTX2 texture's slot is empty"
        );
        assert_eq!(m.emissive, Vec3::ONE, "the factor stays");
        assert_eq!(m.base_color_texture.as_ref().map(|t| t.texture), Some(0));
        assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
    }

    /// One material with the given JSON members on the test triangle.
    fn with_material(members: &str) -> Result<crate::scene::Scene, LoadError> {
        let sep = if members.is_empty() { "" } else { "," };
        let extra = format!(r#","materials":[{{"name":"m"{sep}{members}}}]"#);
        load_from_slice(&triangle_doc(&[""], &extra), None, "alpha.gltf")
    }

    #[test]
    fn alpha_mode_and_cutoff_are_read() {
        for (members, want) in [
            ("", AlphaMode::Opaque),
            (
                r#""alphaMode":"OPAQUE","alphaCutoff":0.9"#,
                AlphaMode::Opaque,
            ),
            (r#""alphaMode":"MASK""#, AlphaMode::Mask { cutoff: 0.5 }),
            (
                r#""alphaMode":"MASK","alphaCutoff":0.25"#,
                AlphaMode::Mask { cutoff: 0.25 },
            ),
            (
                r#""alphaMode":"MASK","alphaCutoff":0"#,
                AlphaMode::Mask { cutoff: 0.0 },
            ),
            (r#""alphaMode":"BLEND""#, AlphaMode::Blend),
        ] {
            let s = with_material(members).unwrap_or_else(|e| panic!("{members}: {e}"));
            assert_eq!(s.materials[0].alpha_mode, want, "{members}");
            assert!(s.warnings.is_empty(), "{members}: {:?}", s.warnings);
        }
    }

    #[test]
    fn hostile_alpha_cutoffs_are_errors_or_warnings() {
        // Negative (below the schema's minimum) and overflowing to infinity: clear errors.
        for cutoff in ["-0.5", "1e39", "-1e39"] {
            let members = format!(r#""alphaMode":"MASK","alphaCutoff":{cutoff}"#);
            match with_material(&members) {
                Err(e) => {
                    let text = e.to_string();
                    assert!(
                        text.contains("alphaCutoff") && text.contains("material 0 \"m\""),
                        "{cutoff}: {text}"
                    );
                }
                Ok(s) => panic!("{cutoff}: accepted as {:?}", s.materials[0].alpha_mode),
            }
        }
        // Not a number at all: the glTF parser refuses the file (`null` reads as absent).
        for cutoff in ["\"half\"", "NaN", "[0.5]"] {
            let members = format!(r#""alphaMode":"MASK","alphaCutoff":{cutoff}"#);
            assert!(with_material(&members).is_err(), "{cutoff} accepted");
        }
        assert!(with_material(r#""alphaMode":"CUTOUT""#).is_err());
        // Above 1 is valid glTF but cuts everything away: loaded, with a warning.
        let s = with_material(r#""alphaMode":"MASK","alphaCutoff":2.5"#).expect("loads");
        assert_eq!(s.materials[0].alpha_mode, AlphaMode::Mask { cutoff: 2.5 });
        assert!(
            s.warnings.len() == 1 && s.warnings[0].contains("alphaCutoff 2.5 is above 1"),
            "{:?}",
            s.warnings
        );
    }

    #[test]
    fn negative_alpha_cutoff_fixture_is_refused() {
        expect_error(
            "negative_alpha_cutoff.gltf",
            &["material 0 \"Leaf\": alphaCutoff [-0.5] is outside [0, ∞)"],
        );
    }

    #[test]
    fn missing_texture_is_refused() {
        let e = expect_error(
            "missing_texture.gltf",
            &[
                "image 0: cannot read \"textures/missing_wood.png\"",
                "No such file",
            ],
        );
        assert!(matches!(e, LoadError::Image { .. }), "{e:?}");
    }

    #[test]
    fn texture_transform_follows_the_extension() {
        // Scale first, then rotation, then offset.
        let a = texture_transform_affine(Vec2::new(0.5, 0.25), 0.0, Vec2::new(2.0, 3.0));
        assert!((a.transform_point2(Vec2::ONE) - Vec2::new(2.5, 3.25)).length() < 1e-6);
        // Rotation matrix rows [[c, s], [-s, c]]: (1, 0) goes to (cos, -sin).
        let r = texture_transform_affine(Vec2::ZERO, std::f32::consts::FRAC_PI_2, Vec2::ONE);
        let p = r.transform_point2(Vec2::X);
        assert!((p - Vec2::new(0.0, -1.0)).length() < 1e-6, "saw {p}");
        let p = r.transform_point2(Vec2::Y);
        assert!((p - Vec2::new(1.0, 0.0)).length() < 1e-6, "saw {p}");
    }
}
