//! Decoded textures and their lookup (wrap modes, bilinear filtering, sRGB decoding,
//! KHR_texture_transform).

use glam::{Affine2, Vec2, Vec4};

/// glTF sampler wrap modes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WrapMode {
    /// Tile.
    #[default]
    Repeat,
    /// Tile with every other copy mirrored.
    MirroredRepeat,
    /// Hold the edge texel.
    ClampToEdge,
}

/// A decoded image: RGBA texels as stored in the file, scaled to [0, 1] (not yet sRGB-decoded).
#[derive(Clone, Debug)]
pub struct Texture {
    /// Name or URI, for messages.
    pub name: String,
    /// Width in texels (> 0).
    pub width: u32,
    /// Height in texels (> 0).
    pub height: u32,
    /// Row-major texels, top row first.
    pub texels: Vec<Vec4>,
    /// Horizontal wrap mode.
    pub wrap_s: WrapMode,
    /// Vertical wrap mode.
    pub wrap_t: WrapMode,
    /// Nearest-neighbour magnification instead of bilinear.
    pub nearest: bool,
}

/// A material's use of a texture.
#[derive(Clone, Debug)]
pub struct TextureRef {
    /// Index into `Scene::textures`.
    pub texture: u32,
    /// Which `TEXCOORD_n` set (0 or 1).
    pub tex_coord: u32,
    /// KHR_texture_transform as a 2D affine map applied to the coordinates (identity if absent).
    pub transform: Affine2,
}

impl TextureRef {
    /// A plain reference to `texture` through `TEXCOORD_0`.
    pub fn new(texture: u32) -> Self {
        TextureRef {
            texture,
            tex_coord: 0,
            transform: Affine2::IDENTITY,
        }
    }

    /// Applies the texture transform to `uv`.
    pub fn map(&self, uv: Vec2) -> Vec2 {
        self.transform.transform_point2(uv)
    }
}
