//! Punctual lights (KHR_lights_punctual): falloff, range window, incident light and power.
//!
//! Units follow [`PunctualLight`]: point and spot intensities are W/sr, a directional light's
//! intensity is the irradiance (W/m²) on a surface facing it.

use std::f32::consts::PI;

use glam::Vec3;

use crate::scene::{PunctualKind, PunctualLight};

use super::luminance;

/// The KHR_lights_punctual spot attenuation for `cos_angle`, the cosine between the spot's
/// direction and the direction from the light to the lit point:
/// `scale = 1 / max(0.001, cos_inner − cos_outer)`, `offset = −cos_outer · scale`,
/// `att = clamp(cos_angle · scale + offset, 0, 1)²`.
pub fn spot_attenuation(cos_inner: f32, cos_outer: f32, cos_angle: f32) -> f32 {
    let scale = 1.0 / (cos_inner - cos_outer).max(0.001);
    let offset = -cos_outer * scale;
    let t = (cos_angle * scale + offset).clamp(0.0, 1.0);
    t * t
}

/// The falloff-weighted solid angle of a spot cone, `∫ att(cos θ) dω = 2π ∫ att(c) dc`, in closed
/// form: with `c_o = cos_outer`, `s` the attenuation's scale and `c_1 = min(1, c_o + 1/s)` where
/// the attenuation reaches 1, it is `2π (s² (c_1 − c_o)³ / 3 + (1 − c_1))`.
pub fn spot_solid_angle(cos_inner: f32, cos_outer: f32) -> f32 {
    let cos_outer = cos_outer.clamp(-1.0, 1.0) as f64;
    let scale = 1.0 / (cos_inner as f64 - cos_outer).max(0.001);
    let c1 = (cos_outer + 1.0 / scale).min(1.0);
    let ramp = scale * scale * (c1 - cos_outer).powi(3) / 3.0;
    (2.0 * std::f64::consts::PI * (ramp + (1.0 - c1))) as f32
}

/// The KHR `range` window at distance `dist`: `clamp(1 − (dist/range)⁴, 0, 1)²`. 1 when `range`
/// is `None` or not a positive number.
pub fn range_window(range: Option<f32>, dist: f32) -> f32 {
    match range {
        Some(r) if r > 0.0 => {
            let x = dist / r;
            let t = (1.0 - (x * x) * (x * x)).clamp(0.0, 1.0);
            t * t
        }
        _ => 1.0,
    }
}

/// Light arriving at `q` from `light`: `(wi, dist, li)` with `wi` the unit direction from `q` to
/// the light, `dist` the distance (infinite for directional lights) and `li` the incident
/// quantity (`intensity · spot attenuation · range window / d²` for point and spot lights, the
/// irradiance for directional ones). `None` when `q` is at the light's position.
pub(crate) fn incident(light: &PunctualLight, q: Vec3) -> Option<(Vec3, f32, Vec3)> {
    match light.kind {
        PunctualKind::Directional => Some((-light.direction, f32::INFINITY, light.intensity)),
        PunctualKind::Point | PunctualKind::Spot { .. } => {
            let to_light = light.position - q;
            let dist2 = to_light.length_squared();
            if !(dist2 > 0.0 && dist2.is_finite()) {
                return None;
            }
            let dist = dist2.sqrt();
            let wi = to_light / dist;
            let falloff = match light.kind {
                PunctualKind::Spot {
                    inner_cone_angle,
                    outer_cone_angle,
                } => spot_attenuation(
                    inner_cone_angle.cos(),
                    outer_cone_angle.cos(),
                    light.direction.dot(-wi),
                ),
                _ => 1.0,
            };
            let li = light.intensity * (falloff * range_window(light.range, dist) / dist2);
            Some((wi, dist, li))
        }
    }
}

/// Power estimate of a punctual light (the range window is ignored, so this is an upper
/// bound for ranged lights): luminance(I) · 4π for point lights, luminance(I) times the
/// falloff-weighted cone solid angle ([`spot_solid_angle`]) for spot lights, and
/// luminance(E) · π r² for directional lights, with `scene_radius` r the radius of the sphere
/// around the scene bounds (the power crossing the scene's disk).
pub(crate) fn power(light: &PunctualLight, scene_radius: f32) -> f32 {
    let y = luminance(light.intensity);
    match light.kind {
        PunctualKind::Point => 4.0 * PI * y,
        PunctualKind::Spot {
            inner_cone_angle,
            outer_cone_angle,
        } => y * spot_solid_angle(inner_cone_angle.cos(), outer_cone_angle.cos()),
        PunctualKind::Directional => y * PI * scene_radius * scene_radius,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;

    #[test]
    fn spot_attenuation_at_inner_outer_and_between() {
        let (inner, outer) = (20f32.to_radians(), 40f32.to_radians());
        let (ci, co) = (inner.cos(), outer.cos());
        assert_eq!(spot_attenuation(ci, co, 1.0), 1.0, "on axis");
        assert!(
            (spot_attenuation(ci, co, ci) - 1.0).abs() < 1e-5,
            "at inner"
        );
        assert_eq!(spot_attenuation(ci, co, co), 0.0, "at outer");
        assert_eq!(spot_attenuation(ci, co, 0.0), 0.0, "outside");
        // Half-way in cosine: clamp(0.5)² = 0.25.
        let mid = spot_attenuation(ci, co, 0.5 * (ci + co));
        assert!((mid - 0.25).abs() < 1e-5, "mid expected 0.25, saw {mid}");
    }

    #[test]
    fn spot_solid_angle_matches_quadrature() {
        for (inner, outer) in [(0.0f32, 0.5f32), (0.3, 0.31), (0.2, 1.2), (0.5, 0.5)] {
            let (ci, co) = (inner.cos(), outer.cos());
            // Midpoint rule over c = cos θ in [-1, 1].
            let n = 200_000;
            let mut sum = 0.0f64;
            for k in 0..n {
                let c = -1.0 + 2.0 * (k as f64 + 0.5) / n as f64;
                sum += spot_attenuation(ci, co, c as f32) as f64;
            }
            let expected = 2.0 * std::f64::consts::PI * sum * 2.0 / n as f64;
            let seen = spot_solid_angle(ci, co) as f64;
            assert!(
                (seen - expected).abs() < 1e-4 * expected.max(1e-3),
                "cone ({inner}, {outer}): expected {expected}, saw {seen}"
            );
        }
    }

    #[test]
    fn range_window_values() {
        assert_eq!(range_window(None, 1e6), 1.0);
        assert_eq!(range_window(Some(2.0), 0.0), 1.0);
        assert_eq!(range_window(Some(2.0), 2.0), 0.0);
        assert_eq!(range_window(Some(2.0), 3.0), 0.0);
        // d = r/2: (1 − 1/16)² = 0.87890625.
        assert!((range_window(Some(2.0), 1.0) - 0.878_906_25).abs() < 1e-6);
    }

    fn light(kind: PunctualKind) -> PunctualLight {
        PunctualLight {
            name: "l".into(),
            kind,
            intensity: Vec3::new(2.0, 4.0, 8.0),
            position: Vec3::new(1.0, 2.0, 3.0),
            direction: Vec3::NEG_Y,
            range: None,
        }
    }

    #[test]
    fn point_and_spot_incident_light() {
        let point = light(PunctualKind::Point);
        let q = Vec3::new(1.0, 0.0, 3.0);
        let (wi, dist, li) = incident(&point, q).unwrap();
        assert!((wi - Vec3::Y).length() < 1e-6 && (dist - 2.0).abs() < 1e-6);
        assert!(
            (li - Vec3::new(0.5, 1.0, 2.0)).length() < 1e-6,
            "I/d²: saw {li}"
        );
        assert!(incident(&point, point.position).is_none());

        let spot = light(PunctualKind::Spot {
            inner_cone_angle: 0.2,
            outer_cone_angle: 0.4,
        });
        // Straight below: full intensity; off to the side beyond the cone: nothing.
        assert_eq!(
            incident(&spot, q).unwrap().2,
            incident(&point, q).unwrap().2
        );
        let side = Vec3::new(3.0, 1.0, 3.0);
        assert_eq!(incident(&spot, side).unwrap().2, Vec3::ZERO);

        let sun = light(PunctualKind::Directional);
        let (wi, dist, li) = incident(&sun, q).unwrap();
        assert_eq!((wi, dist, li), (Vec3::Y, f32::INFINITY, sun.intensity));
    }

    #[test]
    fn point_power_is_the_integral_of_intensity() {
        // Monte Carlo over the unit sphere: ∫ luminance(I·att) dω for a spot equals its power.
        let spot = light(PunctualKind::Spot {
            inner_cone_angle: 0.3,
            outer_cone_angle: 0.7,
        });
        let mut rng = Rng::new(5, 1);
        let n = 400_000;
        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let z = 1.0 - 2.0 * rng.next_f32();
            let phi = 2.0 * PI * rng.next_f32();
            let r = (1.0 - z * z).max(0.0).sqrt();
            let w = Vec3::new(r * phi.cos(), r * phi.sin(), z);
            let (ci, co) = (0.3f32.cos(), 0.7f32.cos());
            let f = (luminance(spot.intensity)
                * spot_attenuation(ci, co, spot.direction.dot(w))
                * 4.0
                * PI) as f64;
            sum += f;
            sum2 += f * f;
        }
        let mean = sum / n as f64;
        let sigma = ((sum2 / n as f64 - mean * mean) / n as f64).sqrt();
        let expected = power(&spot, 0.0) as f64;
        assert!(
            (mean - expected).abs() < 4.0 * sigma,
            "spot power expected {expected}, Monte Carlo saw {mean} ± {sigma}"
        );
        let point = light(PunctualKind::Point);
        assert!((power(&point, 0.0) - 4.0 * PI * luminance(point.intensity)).abs() < 1e-4);
        let sun = light(PunctualKind::Directional);
        assert!((power(&sun, 2.0) - 4.0 * PI * luminance(sun.intensity)).abs() < 1e-4);
    }
}
