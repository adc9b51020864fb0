//! The environment light (docs/restir.md §15): radiance arriving from infinitely far away in
//! every direction, given by an equirectangular (latitude–longitude) map of linear RGB radiance,
//! or a constant sky (a map of one column, by the same code).
//!
//! # Mapping
//! In the map's frame (the world frame turned by the rotation about +Y), a unit direction
//! `d = (x, y, z)` (glTF: right-handed, +Y up) has `θ = acos(y)` from +Y and `φ = atan2(z, x)`,
//! and reads the texel at `u = 0.5 + φ / 2π` (columns, left to right) and `v = θ / π` (rows, top
//! to bottom): the top row is the zenith, the image's centre looks along +X, `u = 0.75` along
//! +Z, and the left and right edges along −X. This is Blender/Cycles' equirectangular mapping
//! (whose centre looks along Blender's +X, with Blender's +Z up) after the glTF importer's
//! conversion from Y-up to Z-up, so a map lines up with the same scene in Cycles. Lookup is
//! nearest-texel: the radiance is constant on each texel, exactly what the sampler's density
//! assumes.
//!
//! # Sampling
//! A [`PiecewiseConstant2D`] over the texels with weights `luminance × sin θ` (θ at the texel
//! row's centre) gives a density `pdf_uv` in the unit square; with `dω = 2π² sin θ du dv` the
//! density in solid angle is `pdf_uv / (2π² sin θ)`. Texels of zero luminance (black: every
//! channel is ≥ 0) have weight 0, are never drawn, and have zero radiance.

mod rgbe;
#[cfg(test)]
mod tests;

use std::f32::consts::PI;
use std::path::{Path, PathBuf};

use glam::{Mat3, Vec2, Vec3};

use super::luminance;
use crate::sampling::distribution::PiecewiseConstant2D;

/// Most texels of a map (16384 × 8192): beyond it a file is refused before anything is
/// allocated.
pub const MAX_TEXELS: u64 = 1 << 27;

/// Rows of the map of a constant sky ([`Environment::constant`]).
pub const CONSTANT_ROWS: u32 = 64;

/// Longest side of a map, in texels.
pub const MAX_SIDE: u32 = 65_536;

/// How a map is placed and scaled; the defaults are those of the [`Default`] impl.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvironmentSettings {
    /// Multiplier of the map's radiance (finite, ≥ 0).
    pub strength: f32,
    /// Rotation of the map about +Y, in degrees (finite; right-handed: a positive angle turns
    /// the map's +X toward −Z).
    pub rotate_degrees: f32,
}

impl Default for EnvironmentSettings {
    fn default() -> Self {
        EnvironmentSettings {
            strength: 1.0,
            rotate_degrees: 0.0,
        }
    }
}

impl EnvironmentSettings {
    /// Checks the settings: a finite strength >= 0 and a finite rotation.
    pub fn validate(&self) -> Result<(), EnvironmentError> {
        if !(self.strength.is_finite() && self.strength >= 0.0) {
            return Err(EnvironmentError::Strength(self.strength));
        }
        if !self.rotate_degrees.is_finite() {
            return Err(EnvironmentError::Rotation(self.rotate_degrees));
        }
        Ok(())
    }
}

/// Errors building an environment light.
#[derive(Debug, thiserror::Error)]
pub enum EnvironmentError {
    /// A map file that cannot be opened or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system reported.
        #[source]
        source: std::io::Error,
    },
    /// A map file that is not a valid map.
    #[error("{}: {reason}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// An EXR map that cannot be read (the error names the file).
    #[error(transparent)]
    Exr(#[from] crate::film::FilmError),
    /// A strength that is not finite and >= 0 ([`EnvironmentSettings::strength`]).
    #[error("environment strength {0} must be finite and >= 0")]
    Strength(f32),
    /// A rotation that is not finite ([`EnvironmentSettings::rotate_degrees`]).
    #[error("environment rotation {0} degrees must be finite")]
    Rotation(f32),
    /// Invalid texels given directly (not from a file).
    #[error("environment: {0}")]
    Invalid(String),
}

/// A direction sampled from an [`Environment`], with its density in solid angle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvironmentSample {
    /// Unit world direction toward the sky.
    pub wi: Vec3,
    /// Radiance arriving from `wi` (> 0 in luminance).
    pub radiance: Vec3,
    /// Density of `wi` in solid angle (> 0).
    pub pdf_solid_angle: f32,
    /// The map coordinates of `wi`.
    pub uv: Vec2,
}

/// An equirectangular environment light (see the module docs).
#[derive(Clone, Debug)]
pub struct Environment {
    width: u32,
    height: u32,
    /// Radiance per texel (strength applied), row-major from the top row.
    radiance: Vec<Vec3>,
    /// The map's frame to the world's (the rotation about +Y).
    world_from_map: Mat3,
    /// Its inverse.
    map_from_world: Mat3,
    /// Over the texels, weights luminance × sin θ; `None` for a black map.
    distribution: Option<PiecewiseConstant2D>,
    /// `∫ luminance(L(ω)) dω` over the sphere.
    luminance_integral: f32,
}

impl Environment {
    /// The map of `width × height` texels (row-major from the top row, linear RGB radiance,
    /// each channel finite and ≥ 0) placed by `settings`. Errors name the bad setting or the
    /// first bad texel.
    pub fn new(
        width: u32,
        height: u32,
        texels: Vec<Vec3>,
        settings: EnvironmentSettings,
    ) -> Result<Environment, EnvironmentError> {
        settings.validate()?;
        Self::build(width, height, texels, settings).map_err(EnvironmentError::Invalid)
    }

    /// A constant sky of `radiance`: a map one texel wide and [`CONSTANT_ROWS`] high, so that
    /// the rows' sin θ weights make its sampling nearly uniform over the sphere (a 1 × 1 map
    /// would be uniform in θ, whose density grows as 1/sin θ toward the poles).
    pub fn constant(radiance: Vec3) -> Result<Environment, EnvironmentError> {
        if !(radiance.is_finite() && radiance.min_element() >= 0.0) {
            return Err(EnvironmentError::Invalid(format!(
                "background {radiance} must be finite and >= 0"
            )));
        }
        let texels = vec![radiance; CONSTANT_ROWS as usize];
        Self::new(1, CONSTANT_ROWS, texels, EnvironmentSettings::default())
    }

    /// Loads an equirectangular map from a `.exr` (channels R, G, B) or `.hdr` (Radiance RGBE)
    /// file placed by `settings` (checked first). Every error about the file names it: `Io`
    /// when it cannot be opened or read, `File` or `Exr` when it is not a valid map.
    pub fn load(
        path: &Path,
        settings: EnvironmentSettings,
    ) -> Result<Environment, EnvironmentError> {
        settings.validate()?;
        let file_error = |reason: String| EnvironmentError::File {
            path: path.to_owned(),
            reason,
        };
        let io_error = |source: std::io::Error| EnvironmentError::Io {
            path: path.to_owned(),
            source,
        };
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let (width, height, texels) = match extension.as_deref() {
            Some("exr") => {
                let file = std::fs::File::open(path).map_err(io_error)?;
                let (w, h, rgb) = crate::film::read_exr_rgb_from(file, path)?;
                check_size(w, h).map_err(file_error)?;
                (w, h, rgb.into_iter().map(Vec3::from).collect())
            }
            Some("hdr") => {
                let bytes = std::fs::read(path).map_err(io_error)?;
                rgbe::decode(&bytes).map_err(file_error)?
            }
            _ => {
                return Err(file_error(
                    "unknown environment map type (expected a .exr or .hdr file)".into(),
                ))
            }
        };
        Self::build(width, height, texels, settings).map_err(file_error)
    }

    /// The map of the texels, with `settings` already checked.
    fn build(
        width: u32,
        height: u32,
        mut texels: Vec<Vec3>,
        settings: EnvironmentSettings,
    ) -> Result<Environment, String> {
        debug_assert!(settings.validate().is_ok());
        check_size(width, height)?;
        if texels.len() as u64 != width as u64 * height as u64 {
            return Err(format!(
                "{} texels for a {width}x{height} map",
                texels.len()
            ));
        }
        let EnvironmentSettings {
            strength,
            rotate_degrees,
        } = settings;
        if let Some(k) = texels
            .iter()
            .position(|t| !(t.is_finite() && t.min_element() >= 0.0))
        {
            let (x, y) = (k as u32 % width, k as u32 / width);
            return Err(format!(
                "texel ({x}, {y}) is {} (radiance must be finite and >= 0)",
                texels[k]
            ));
        }
        for t in &mut texels {
            *t *= strength;
        }
        let (w, h) = (width as usize, height as usize);
        let mut weights = Vec::with_capacity(texels.len());
        let mut integral = 0.0f64;
        for (j, row) in texels.chunks_exact(w).enumerate() {
            let theta = |k: usize| k as f64 * std::f64::consts::PI / h as f64;
            let sin_centre = (0.5 * (theta(j) + theta(j + 1))).sin() as f32;
            // The texel's solid angle: (2π / W) (cos θ_j − cos θ_{j+1}).
            let omega =
                2.0 * std::f64::consts::PI / w as f64 * (theta(j).cos() - theta(j + 1).cos());
            for t in row {
                let y = luminance(*t);
                weights.push(y * sin_centre);
                integral += y as f64 * omega;
            }
        }
        let distribution = PiecewiseConstant2D::new(&weights, w, h);
        let world_from_map = Mat3::from_rotation_y(rotate_degrees.to_radians());
        Ok(Environment {
            width,
            height,
            radiance: texels,
            world_from_map,
            map_from_world: world_from_map.transpose(),
            distribution,
            luminance_integral: integral as f32,
        })
    }

    /// Columns and rows of the map.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The map coordinates `(u, v)` ∈ [0, 1)² of the world direction `w` (any length > 0).
    pub fn uv_of(&self, w: Vec3) -> Vec2 {
        let d = (self.map_from_world * w).normalize_or_zero();
        let phi = d.z.atan2(d.x);
        let mut u = 0.5 + phi / (2.0 * PI);
        // φ = π (and a NaN from a zero vector) wraps to the left edge.
        if u >= 1.0 || u.is_nan() {
            u = 0.0;
        }
        // θ by atan2, accurate near the poles where acos(y) is not.
        let theta = Vec2::new(d.x, d.z).length().atan2(d.y);
        let v = (theta / PI).clamp(0.0, 1.0 - f32::EPSILON / 2.0);
        Vec2::new(u.max(0.0), v)
    }

    /// The unit world direction of the map coordinates `uv`.
    pub fn direction_of(&self, uv: Vec2) -> Vec3 {
        let phi = 2.0 * PI * (uv.x - 0.5);
        let theta = PI * uv.y;
        let (sin_t, cos_t) = theta.sin_cos();
        let (sin_p, cos_p) = phi.sin_cos();
        (self.world_from_map * Vec3::new(sin_t * cos_p, cos_t, sin_t * sin_p)).normalize()
    }

    /// The texel holding `uv`.
    fn texel(&self, uv: Vec2) -> usize {
        let x = ((uv.x * self.width as f32) as usize).min(self.width as usize - 1);
        let y = ((uv.y * self.height as f32) as usize).min(self.height as usize - 1);
        y * self.width as usize + x
    }

    /// Radiance arriving from the world direction `w` (any length; zero for a zero vector).
    pub fn radiance(&self, w: Vec3) -> Vec3 {
        if w.length_squared() <= 0.0 || w.is_nan() {
            return Vec3::ZERO;
        }
        self.radiance[self.texel(self.uv_of(w))]
    }

    /// Samples a direction in proportion to the map's luminance (see the module docs); `None`
    /// for a black map.
    pub fn sample_direction(&self, u: Vec2) -> Option<EnvironmentSample> {
        let (uv, _) = self.distribution.as_ref()?.sample(u)?;
        let wi = self.direction_of(uv);
        // Density and radiance by look-up, as for any other direction (the two agree with the
        // draw except on a band of rounding width at the texels' edges).
        let pdf_solid_angle = self.pdf_direction(wi);
        let radiance = self.radiance(wi);
        (pdf_solid_angle > 0.0 && pdf_solid_angle.is_finite() && luminance(radiance) > 0.0)
            .then_some(EnvironmentSample {
                wi,
                radiance,
                pdf_solid_angle,
                uv: self.uv_of(wi),
            })
    }

    /// The solid-angle density with which [`Self::sample_direction`] draws the world direction
    /// `w`: `pdf_uv / (2π² sin θ)`, 0 at the poles and for a black map.
    pub fn pdf_direction(&self, w: Vec3) -> f32 {
        let Some(distribution) = &self.distribution else {
            return 0.0;
        };
        let d = (self.map_from_world * w).normalize_or_zero();
        // From x and z, accurate near the poles where 1 − y² cancels.
        let sin_theta = Vec2::new(d.x, d.z).length();
        if sin_theta <= 0.0 || sin_theta.is_nan() {
            return 0.0;
        }
        distribution.pdf(self.uv_of(w)) / (2.0 * PI * PI * sin_theta)
    }

    /// `∫ luminance(L(ω)) dω` over the sphere (4π × the mean luminance).
    pub fn luminance_integral(&self) -> f32 {
        self.luminance_integral
    }

    /// The power by which light samplers weigh the environment against other lights
    /// (docs/restir.md §15.3): `π r² ∫ luminance(L) dω` with `r` the radius of the sphere
    /// bounding the scene: each direction is a directional light of irradiance `L dω` whose
    /// power crossing the scene is `π r² L dω`, as for [`crate::scene::PunctualKind::Directional`].
    pub fn power(&self, scene_radius: f32) -> f32 {
        PI * scene_radius * scene_radius * self.luminance_integral
    }
}

/// Sizes a map may have: at least 1 × 1, at most [`MAX_SIDE`] a side and [`MAX_TEXELS`] texels.
fn check_size(width: u32, height: u32) -> Result<(), String> {
    if width == 0 || height == 0 {
        return Err(format!("map size {width}x{height} is empty"));
    }
    if width > MAX_SIDE || height > MAX_SIDE || width as u64 * height as u64 > MAX_TEXELS {
        return Err(format!(
            "map size {width}x{height} is too large (at most {MAX_SIDE} a side and {MAX_TEXELS} texels)"
        ));
    }
    Ok(())
}
