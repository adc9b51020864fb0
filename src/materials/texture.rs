//! Decoded textures and their lookup (wrap modes, bilinear filtering, sRGB decoding,
//! KHR_texture_transform).
//!
//! Coordinates follow glTF: uv (0, 0) is the top-left corner of the image, u grows to the right
//! and v grows downward; texel (x, y) covers `[x, x + 1) / width × [y, y + 1) / height` and its
//! centre sits at `((x + ½) / width, (y + ½) / height)`. Texels are stored row-major, top row
//! first.

use glam::{Affine2, Vec2, Vec3, Vec4};

/// Why a texture could not be built.
#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum TextureError {
    /// Width or height is zero.
    #[error("texture `{name}` has an empty extent {width}×{height}")]
    EmptyExtent {
        /// Texture name.
        name: String,
        /// Width in texels.
        width: u32,
        /// Height in texels.
        height: u32,
    },
    /// The texel count does not match width × height.
    #[error("texture `{name}` is {width}×{height} but holds {texels} texels")]
    TexelCount {
        /// Texture name.
        name: String,
        /// Width in texels.
        width: u32,
        /// Height in texels.
        height: u32,
        /// Number of texels given.
        texels: usize,
    },
}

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

impl WrapMode {
    /// Maps an integer texel coordinate (any value) into `[0, size)`.
    #[inline]
    fn wrap(self, i: i64, size: u32) -> usize {
        let n = i64::from(size.max(1));
        let k = match self {
            WrapMode::Repeat => i.rem_euclid(n),
            WrapMode::MirroredRepeat => {
                let k = i.rem_euclid(2 * n);
                if k >= n {
                    2 * n - 1 - k
                } else {
                    k
                }
            }
            WrapMode::ClampToEdge => i.clamp(0, n - 1),
        };
        k as usize
    }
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

/// Decodes one sRGB-encoded channel value in [0, 1] to linear (IEC 61966-2-1 piecewise curve).
#[inline]
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// [`srgb_to_linear`] applied to each of the three channels.
#[inline]
pub fn srgb_to_linear_vec3(c: Vec3) -> Vec3 {
    Vec3::new(
        srgb_to_linear(c.x),
        srgb_to_linear(c.y),
        srgb_to_linear(c.z),
    )
}

impl Texture {
    /// A texture with repeat wrapping and bilinear filtering, after checking that `texels`
    /// holds exactly `width × height` values (row-major, top row first).
    pub fn new(
        name: impl Into<String>,
        width: u32,
        height: u32,
        texels: Vec<Vec4>,
    ) -> Result<Texture, TextureError> {
        let name = name.into();
        if width == 0 || height == 0 {
            return Err(TextureError::EmptyExtent {
                name,
                width,
                height,
            });
        }
        if texels.len() as u64 != u64::from(width) * u64::from(height) {
            return Err(TextureError::TexelCount {
                name,
                width,
                height,
                texels: texels.len(),
            });
        }
        Ok(Texture {
            name,
            width,
            height,
            texels,
            wrap_s: WrapMode::Repeat,
            wrap_t: WrapMode::Repeat,
            nearest: false,
        })
    }

    /// The stored texel at integer coordinates (wrapped by the sampler's modes). An
    /// inconsistent texture (fewer texels than its extent) reads as zero there.
    #[inline]
    fn texel(&self, x: i64, y: i64) -> Vec4 {
        let xi = self.wrap_s.wrap(x, self.width);
        let yi = self.wrap_t.wrap(y, self.height);
        debug_assert!(self.texels.len() as u64 == u64::from(self.width) * u64::from(self.height));
        self.texels
            .get(yi * self.width as usize + xi)
            .copied()
            .unwrap_or(Vec4::ZERO)
    }

    /// The raw stored value at `uv` (glTF convention, see the module docs): bilinear between the
    /// four nearest texel centres, or the covering texel when `nearest`; wrap modes apply per
    /// axis. Non-finite coordinates read as (0, 0).
    pub fn sample(&self, uv: Vec2) -> Vec4 {
        let uv = if uv.is_finite() { uv } else { Vec2::ZERO };
        // Reduce periodic modes first so that large coordinates keep their fractional precision.
        let u = reduce(uv.x, self.wrap_s);
        let v = reduce(uv.y, self.wrap_t);
        let x = u as f64 * f64::from(self.width);
        let y = v as f64 * f64::from(self.height);
        if self.nearest {
            return self.texel(x.floor() as i64, y.floor() as i64);
        }
        // Bilinear between texel centres.
        let (x, y) = (x - 0.5, y - 0.5);
        let (x0, y0) = (x.floor(), y.floor());
        let (tx, ty) = ((x - x0) as f32, (y - y0) as f32);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = self.texel(x0, y0).lerp(self.texel(x0 + 1, y0), tx);
        let bottom = self.texel(x0, y0 + 1).lerp(self.texel(x0 + 1, y0 + 1), tx);
        top.lerp(bottom, ty)
    }

    /// The mean of the stored (raw, not decoded) texels.
    pub fn average(&self) -> Vec4 {
        if self.texels.is_empty() {
            return Vec4::ZERO;
        }
        let sum = self
            .texels
            .iter()
            .fold(glam::DVec4::ZERO, |acc, t| acc + t.as_dvec4());
        (sum / self.texels.len() as f64).as_vec4()
    }

    /// The mean of the sRGB-decoded RGB of every texel (decode first, then average: the mean
    /// linear value, which is what a light's power needs).
    pub fn average_srgb_decoded(&self) -> Vec3 {
        if self.texels.is_empty() {
            return Vec3::ZERO;
        }
        let sum = self.texels.iter().fold(glam::DVec3::ZERO, |acc, t| {
            acc + srgb_to_linear_vec3(t.truncate()).as_dvec3()
        });
        (sum / self.texels.len() as f64).as_vec3()
    }
}

/// Reduces a coordinate of a periodic wrap mode into one period ([0, 1) for repeat, [0, 2) for
/// mirrored repeat); clamped coordinates are left as they are.
#[inline]
fn reduce(t: f32, mode: WrapMode) -> f32 {
    match mode {
        WrapMode::Repeat => t - t.floor(),
        WrapMode::MirroredRepeat => t - 2.0 * (0.5 * t).floor(),
        WrapMode::ClampToEdge => t.clamp(-1.0, 2.0),
    }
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

    /// The texture coordinate this reference reads at a hit: picks `TEXCOORD_<tex_coord>` from
    /// the hit's `uvs` (set 0 for an out-of-range set) and applies the transform.
    pub fn uv(&self, uvs: &[Vec2; 2]) -> Vec2 {
        let set = if self.tex_coord == 1 { uvs[1] } else { uvs[0] };
        self.map(set)
    }

    /// The raw stored value of the referenced texture at a hit with coordinates `uvs`, or `None`
    /// when the texture index is not in `textures`.
    pub fn evaluate(&self, textures: &[Texture], uvs: &[Vec2; 2]) -> Option<Vec4> {
        let texture = textures.get(self.texture as usize)?;
        Some(texture.sample(self.uv(uvs)))
    }

    /// The referenced texture, or `None` when the index is not in `textures`.
    pub fn resolve<'t>(&self, textures: &'t [Texture]) -> Option<&'t Texture> {
        textures.get(self.texture as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tex2x2() -> Texture {
        // Top row: red, green; bottom row: blue, white.
        Texture::new(
            "t",
            2,
            2,
            vec![
                Vec4::new(1.0, 0.0, 0.0, 1.0),
                Vec4::new(0.0, 1.0, 0.0, 1.0),
                Vec4::new(0.0, 0.0, 1.0, 1.0),
                Vec4::new(1.0, 1.0, 1.0, 0.0),
            ],
        )
        .unwrap()
    }

    fn close(a: Vec4, b: Vec4) -> bool {
        (a - b).abs().max_element() < 1e-6
    }

    #[test]
    fn texel_centres_return_stored_values_top_row_first() {
        let t = tex2x2();
        for (uv, want) in [
            (Vec2::new(0.25, 0.25), t.texels[0]),
            (Vec2::new(0.75, 0.25), t.texels[1]),
            (Vec2::new(0.25, 0.75), t.texels[2]),
            (Vec2::new(0.75, 0.75), t.texels[3]),
        ] {
            let got = t.sample(uv);
            assert!(close(got, want), "at {uv}: expected {want}, got {got}");
        }
    }

    #[test]
    fn bilinear_midpoint_and_repeat_wrap() {
        let t = tex2x2();
        // The image centre is the mean of all four texels.
        let got = t.sample(Vec2::new(0.5, 0.5));
        let want = t.average();
        assert!(close(got, want), "centre: expected {want}, got {got}");
        // u = 0 on the top row's centre line: halfway between the right and left texels (repeat).
        let got = t.sample(Vec2::new(0.0, 0.25));
        let want = 0.5 * (t.texels[0] + t.texels[1]);
        assert!(close(got, want), "seam: expected {want}, got {got}");
        // Periodicity, including large and negative coordinates.
        for uv in [Vec2::new(0.3, 0.6), Vec2::new(0.9, 0.1)] {
            let a = t.sample(uv);
            for shift in [
                Vec2::new(1.0, 0.0),
                Vec2::new(-3.0, 2.0),
                Vec2::new(100.0, -57.0),
            ] {
                let b = t.sample(uv + shift);
                assert!(
                    (a - b).abs().max_element() < 1e-4,
                    "{uv}+{shift}: {a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn clamp_and_mirror_wraps() {
        let mut t = tex2x2();
        t.wrap_s = WrapMode::ClampToEdge;
        t.wrap_t = WrapMode::ClampToEdge;
        let got = t.sample(Vec2::new(-5.0, 0.25));
        assert!(close(got, t.texels[0]), "clamp left: got {got}");
        let got = t.sample(Vec2::new(0.0, 0.25));
        assert!(close(got, t.texels[0]), "clamp at edge: got {got}");
        t.wrap_s = WrapMode::MirroredRepeat;
        // Mirrored: u in [1, 2) reads the image flipped, so u = 1.25 reads the texel at 0.75.
        let got = t.sample(Vec2::new(1.25, 0.25));
        assert!(
            close(got, t.texels[1]),
            "mirror: expected {}, got {got}",
            t.texels[1]
        );
        let got = t.sample(Vec2::new(2.25, 0.25));
        assert!(close(got, t.texels[0]), "mirror period 2: got {got}");
        // Mirrored at u = 1: both sides of the seam are the right column, no blending.
        let got = t.sample(Vec2::new(1.0, 0.25));
        assert!(close(got, t.texels[1]), "mirror seam: got {got}");
    }

    #[test]
    fn nearest_picks_covering_texel() {
        let mut t = tex2x2();
        t.nearest = true;
        assert!(close(t.sample(Vec2::new(0.49, 0.01)), t.texels[0]));
        assert!(close(t.sample(Vec2::new(0.51, 0.49)), t.texels[1]));
        assert!(close(t.sample(Vec2::new(0.01, 0.51)), t.texels[2]));
        assert!(close(t.sample(Vec2::new(0.99, 0.99)), t.texels[3]));
        assert!(close(t.sample(Vec2::new(1.01, 1.99)), t.texels[2]));
        assert!(close(t.sample(Vec2::new(f32::NAN, 0.0)), t.texels[0]));
    }

    #[test]
    fn srgb_curve_known_values() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        // 0.5 sRGB is 0.21404 linear; 0.04045 is the knee (0.0031308 linear).
        assert!((srgb_to_linear(0.5) - 0.214_041_14).abs() < 1e-6);
        assert!((srgb_to_linear(0.04045) - 0.003_130_8).abs() < 1e-6);
        // Continuous at the knee.
        assert!((srgb_to_linear(0.040_451) - srgb_to_linear(0.04045)).abs() < 1e-6);
        let v = srgb_to_linear_vec3(Vec3::new(0.0, 0.5, 1.0));
        assert!((v.y - 0.214_041_14).abs() < 1e-6);
    }

    #[test]
    fn averages() {
        let t = tex2x2();
        let avg = t.average();
        assert!(close(avg, Vec4::new(0.5, 0.5, 0.5, 0.75)), "got {avg}");
        let mut g = Texture::new("g", 2, 1, vec![Vec4::splat(0.5), Vec4::splat(1.0)]).unwrap();
        let lin = g.average_srgb_decoded();
        let want = 0.5 * (srgb_to_linear(0.5) + 1.0);
        assert!(
            (lin - Vec3::splat(want)).abs().max_element() < 1e-6,
            "got {lin}"
        );
        g.texels.clear();
        assert_eq!(g.average(), Vec4::ZERO);
    }

    #[test]
    fn construction_is_checked() {
        assert!(matches!(
            Texture::new("a", 0, 1, vec![]),
            Err(TextureError::EmptyExtent { .. })
        ));
        assert!(matches!(
            Texture::new("a", 2, 2, vec![Vec4::ONE; 3]),
            Err(TextureError::TexelCount { texels: 3, .. })
        ));
    }

    #[test]
    fn texture_ref_picks_set_and_transforms() {
        let textures = vec![tex2x2()];
        let uvs = [Vec2::new(0.25, 0.25), Vec2::new(0.75, 0.75)];
        let mut r = TextureRef::new(0);
        assert!(close(
            r.evaluate(&textures, &uvs).unwrap(),
            textures[0].texels[0]
        ));
        r.tex_coord = 1;
        assert!(close(
            r.evaluate(&textures, &uvs).unwrap(),
            textures[0].texels[3]
        ));
        r.transform = Affine2::from_translation(Vec2::new(-0.5, 0.0));
        assert_eq!(r.uv(&uvs), Vec2::new(0.25, 0.75));
        assert!(close(
            r.evaluate(&textures, &uvs).unwrap(),
            textures[0].texels[2]
        ));
        r.texture = 7;
        assert!(r.evaluate(&textures, &uvs).is_none());
    }
}
