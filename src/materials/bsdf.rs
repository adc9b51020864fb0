//! The glTF 2.0 metallic-roughness BRDF (glTF specification Appendix B) with
//! KHR_materials_specular, reflection only.
//!
//! | parameter        | meaning                                                              |
//! |------------------|----------------------------------------------------------------------|
//! | `base_color`     | Lambertian albedo of the dielectric; F0 of the metal                 |
//! | `metallic`       | `mix(dielectric_brdf, metal_brdf, metallic)`                         |
//! | `roughness`      | perceptual; GGX α = roughness², clamped to ≥ [`MIN_ALPHA`]             |
//! | `specular`       | KHR weight of the dielectric specular layer (0: exactly Lambertian)  |
//! | `specular_color` | KHR tint of the dielectric F0 = min(0.04 · specular_color, 1)        |
//!
//! With `h = normalize(ωo + ωi)`, `F(f0) = f0 + (1 − f0)(1 − |ωo·h|)⁵` (Schlick) and the
//! microfacet layer `S = D(h) · G2(ωo, ωi) / (4 |n·ωo| |n·ωi|)` (GGX D, height-correlated Smith
//! G2, Heitz 2014):
//!
//! ```text
//! dielectric = (1 − specular · max(F(f0_dielectric))) · base_color / π + specular · F(f0_dielectric) · S
//! metal      = F(base_color) · S
//! f          = (1 − metallic) · dielectric + metallic · metal
//! ```
//!
//! This is the specification's model, not an energy-conserving one: fresnel_mix attenuates the
//! diffuse base by the Fresnel term at the half vector of (ωo, ωi) rather than by the specular
//! layer's directional albedo, so a white dielectric reflects at most 1 near normal incidence
//! (≈ 0.97–1.0 up to θo ≈ 30°) but more at grazing angles (≈ 1.03 at 60°, up to ≈ 1.8 for a
//! smooth surface at 89°). Metals (single scattering) always reflect less than 1.
//!
//! Sampling picks between a cosine-weighted diffuse lobe and GGX visible-normal sampling (Heitz
//! 2018) with a probability estimated from the lobes' weights at ωo; the returned density is
//! the mixture's (one-sample MIS), identical to [`Bsdf::pdf_solid_angle`].

use std::f32::consts::PI;

use glam::{Vec2, Vec3};

use super::SurfaceParams;
use crate::sampling::warp::{pdf_cosine_hemisphere, sample_cosine_hemisphere, Frame};

/// Smallest GGX α used: smoother surfaces would make the specular lobe a near-delta whose
/// density overflows.
pub const MIN_ALPHA: f32 = 1e-3;

/// Dielectric F0 at normal incidence for ior 1.5 (KHR_materials_specular's fixed ior).
const F0_IOR_1_5: f32 = 0.04;

/// Smallest probability given to a lobe that can contribute, so that f / pdf stays bounded
/// when the lobe-weight estimate is poor.
const MIN_LOBE_PROBABILITY: f32 = 0.05;

/// A direction sampled from a [`Bsdf`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfSample {
    /// Incident direction (world space, unit, pointing away from the surface).
    pub wi: Vec3,
    /// The BSDF value f(ωo, ωi) (no cosine), equal to [`Bsdf::eval`].
    pub f: Vec3,
    /// Density of `wi` in solid angle, equal to [`Bsdf::pdf_solid_angle`].
    pub pdf_solid_angle: f32,
}

/// The parts of [`Bsdf::pdf_solid_angle`] that depend on ωo alone ([`Bsdf::wo_terms`]).
#[derive(Clone, Copy, Debug)]
pub struct WoTerms {
    /// ωo in the local frame.
    wo: Vec3,
    /// Probability of sampling the specular lobe.
    p_spec: f32,
    /// Smith G1(ωo).
    g1: f32,
}

/// The BRDF at one surface point, in the frame of its shading normal.
///
/// Directions are world-space unit vectors pointing away from the surface. Reflection only:
/// a direction on or below the shading hemisphere (n·ω ≤ 0) has f = 0 and density 0. For
/// double-sided materials the caller passes the shading normal on ωo's side.
#[derive(Clone, Copy, Debug)]
pub struct Bsdf {
    frame: Frame,
    /// base_color / π.
    diffuse: Vec3,
    /// F0 of the metal.
    base_color: Vec3,
    /// F0 of the dielectric layer, min(0.04 · specular_color, 1).
    f0_dielectric: Vec3,
    /// KHR specular weight of the dielectric layer.
    specular: f32,
    metallic: f32,
    /// GGX α.
    alpha: f32,
}

/// Schlick's Fresnel approximation.
#[inline]
fn fresnel_schlick(f0: Vec3, cos_theta: f32) -> Vec3 {
    let m = (1.0 - cos_theta).clamp(0.0, 1.0);
    let m2 = m * m;
    f0 + (Vec3::ONE - f0) * (m2 * m2 * m)
}

/// GGX normal distribution D(h) for a local half vector with `cos_theta_h = h.z`.
#[inline]
fn ggx_d(alpha: f32, cos_theta_h: f32) -> f32 {
    let a2 = alpha * alpha;
    let c2 = cos_theta_h * cos_theta_h;
    let t = c2 * (a2 - 1.0) + 1.0;
    a2 / (PI * t * t)
}

/// Smith Λ for GGX at a local direction with `cos_theta > 0`, written as
/// `sqrt(α² + (1 − α²) cos²θ) / cos θ` terms to stay finite near the horizon.
#[inline]
fn ggx_lambda_term(alpha: f32, cos_theta: f32) -> f32 {
    let a2 = alpha * alpha;
    (a2 + (1.0 - a2) * cos_theta * cos_theta).sqrt()
}

/// Smith masking G1 for GGX: `2 cos θ / (cos θ + sqrt(α² + (1 − α²) cos²θ))`.
#[inline]
fn ggx_g1(alpha: f32, cos_theta: f32) -> f32 {
    2.0 * cos_theta / (cos_theta + ggx_lambda_term(alpha, cos_theta))
}

/// The microfacet layer S = D · G2 / (4 cos θo cos θi) with the height-correlated Smith G2,
/// through the combined visibility term of Appendix B:
/// `V = 0.5 / (cos θi · sqrt(α² + (1 − α²) cos²θo) + cos θo · sqrt(α² + (1 − α²) cos²θi))`.
#[inline]
fn ggx_specular(alpha: f32, cos_o: f32, cos_i: f32, cos_h: f32) -> f32 {
    let denom = cos_i * ggx_lambda_term(alpha, cos_o) + cos_o * ggx_lambda_term(alpha, cos_i);
    let s = ggx_d(alpha, cos_h) * 0.5 / denom;
    // Both directions at the horizon: a measure-zero set; keep it finite.
    if s.is_finite() {
        s
    } else {
        0.0
    }
}

/// Samples a GGX visible normal for the local view direction `wo` (Heitz 2018, "Sampling the
/// GGX Distribution of Visible Normals", isotropic α).
fn sample_ggx_vndf(alpha: f32, wo: Vec3, u: Vec2) -> Vec3 {
    // Stretch the view direction to the hemisphere configuration.
    let vh = Vec3::new(alpha * wo.x, alpha * wo.y, wo.z).normalize();
    // Orthonormal basis around it.
    let len2 = vh.x * vh.x + vh.y * vh.y;
    let t1 = if len2 > 0.0 {
        Vec3::new(-vh.y, vh.x, 0.0) / len2.sqrt()
    } else {
        Vec3::X
    };
    let t2 = vh.cross(t1);
    // Uniform point on the projected, half-squashed disk.
    let r = u.x.sqrt();
    let (sin_phi, cos_phi) = (2.0 * PI * u.y).sin_cos();
    let p1 = r * cos_phi;
    let s = 0.5 * (1.0 + vh.z);
    let p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * (r * sin_phi);
    // Reproject onto the hemisphere and unstretch.
    let nh = t1 * p1 + t2 * p2 + vh * (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt();
    Vec3::new(alpha * nh.x, alpha * nh.y, nh.z.max(0.0)).normalize()
}

impl Bsdf {
    /// The BRDF of `params` around the unit shading normal `shading_normal`.
    pub fn new(params: &SurfaceParams, shading_normal: Vec3) -> Bsdf {
        let alpha = (params.roughness * params.roughness).max(MIN_ALPHA);
        Bsdf {
            frame: Frame::from_normal(shading_normal),
            diffuse: params.base_color / PI,
            base_color: params.base_color,
            f0_dielectric: (F0_IOR_1_5 * params.specular_color).min(Vec3::ONE),
            specular: params.specular,
            metallic: params.metallic,
            alpha,
        }
    }

    /// No specular layer and no metal: the BRDF is `base_color / π`.
    #[inline]
    fn is_lambertian(&self) -> bool {
        self.specular == 0.0 && self.metallic == 0.0
    }

    /// The shading normal.
    pub fn normal(&self) -> Vec3 {
        self.frame.z
    }

    /// The GGX α of the specular lobes (roughness², at least [`MIN_ALPHA`]).
    pub fn alpha(&self) -> f32 {
        self.alpha
    }

    /// f(ωo, ωi) in the local frame.
    fn eval_local(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        if self.is_lambertian() {
            // Lambertian: what the expression below gives, without computing its zero terms.
            return self.diffuse;
        }
        let h = (wo + wi).normalize();
        let v_dot_h = wo.dot(h).abs();
        let s = ggx_specular(self.alpha, wo.z, wi.z, h.z);
        let fr = fresnel_schlick(self.f0_dielectric, v_dot_h);
        // KHR_materials_specular fresnel_mix; with specular = 0 this is base_color / π exactly.
        let dielectric =
            self.diffuse * (1.0 - self.specular * fr.max_element()) + fr * (self.specular * s);
        if self.metallic == 0.0 {
            // The blend below with metallic = 0, exactly.
            return dielectric;
        }
        let metal = fresnel_schlick(self.base_color, v_dot_h) * s;
        dielectric * (1.0 - self.metallic) + metal * self.metallic
    }

    /// Probability of sampling the specular (GGX) lobe for the local `wo`: the lobes' weights
    /// estimated with the Fresnel term at cos θo, each lobe that can contribute kept at or above
    /// [`MIN_LOBE_PROBABILITY`].
    fn specular_probability(&self, wo: Vec3) -> f32 {
        let m = self.metallic;
        let diffuse_possible = m < 1.0
            && self.diffuse.max_element() > 0.0
            && self.specular * self.f0_dielectric.max_element() < 1.0;
        let specular_possible = m > 0.0 || self.specular > 0.0;
        match (diffuse_possible, specular_possible) {
            (false, false) | (true, false) => 0.0,
            (false, true) => 1.0,
            (true, true) => {
                let fr = fresnel_schlick(self.f0_dielectric, wo.z).max_element();
                let fm = fresnel_schlick(self.base_color, wo.z).element_sum() / 3.0;
                let w_spec = (1.0 - m) * self.specular * fr + m * fm;
                let w_diff =
                    (1.0 - m) * (1.0 - self.specular * fr) * self.base_color.element_sum() / 3.0;
                let p = w_spec / (w_spec + w_diff);
                if p.is_finite() {
                    p.clamp(MIN_LOBE_PROBABILITY, 1.0 - MIN_LOBE_PROBABILITY)
                } else {
                    0.5
                }
            }
        }
    }

    /// Solid-angle density of [`Bsdf::sample`] in the local frame.
    fn pdf_local(&self, wo: Vec3, wi: Vec3) -> f32 {
        self.pdf_with_local(&self.wo_terms(wo), wi)
    }

    /// What the density of [`Bsdf::sample`] needs of one local ωo: computed once per shading
    /// point, it makes [`Bsdf::pdf_with`] cheaper when one ωo meets many ωi.
    pub fn wo_terms(&self, wo_local: Vec3) -> WoTerms {
        WoTerms {
            wo: wo_local,
            p_spec: if wo_local.z > 0.0 {
                self.specular_probability(wo_local)
            } else {
                0.0
            },
            g1: ggx_g1(self.alpha, wo_local.z),
        }
    }

    /// [`Bsdf::pdf_solid_angle`] for the ωo of `terms` and a world-space `wi`: the same value.
    pub fn pdf_with(&self, terms: &WoTerms, wi: Vec3) -> f32 {
        self.pdf_with_local(terms, self.frame.to_local(wi))
    }

    fn pdf_with_local(&self, terms: &WoTerms, wi: Vec3) -> f32 {
        let wo = terms.wo;
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        let p_spec = terms.p_spec;
        let pdf_diffuse = pdf_cosine_hemisphere(wi.z);
        if p_spec <= 0.0 {
            return pdf_diffuse;
        }
        let pdf_specular = self.reflection_pdf(terms, (wo + wi).normalize());
        p_spec * pdf_specular + (1.0 - p_spec) * pdf_diffuse
    }

    /// The BSDF value f(ωo, ωi) (no cosine factor).
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        self.eval_local(self.frame.to_local(wo), self.frame.to_local(wi))
    }

    /// A world-space direction in the BSDF's local frame (z along the shading normal).
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        self.frame.to_local(v)
    }

    /// [`Bsdf::eval`] for an ωo given in the local frame (`wo_local = self.to_local(wo)`): the
    /// same value, cheaper when one ωo meets many ωi (resampling light candidates).
    #[inline(always)]
    pub fn eval_with_local_wo(&self, wo_local: Vec3, wi: Vec3) -> Vec3 {
        let wi_local = if self.is_lambertian() {
            // A Lambertian BRDF reads only the local z of ωi (`eval_local`): the frame's
            // other two rows are not computed.
            Vec3::new(0.0, 0.0, wi.dot(self.frame.z))
        } else {
            self.frame.to_local(wi)
        };
        self.eval_local(wo_local, wi_local)
    }

    /// Solid-angle density with which [`Bsdf::sample`] returns `wi` for `wo`.
    pub fn pdf_solid_angle(&self, wo: Vec3, wi: Vec3) -> f32 {
        self.pdf_local(self.frame.to_local(wo), self.frame.to_local(wi))
    }

    /// The local ωi the lobe `u_lobe` picks for the local `wo` (above the hemisphere), before
    /// any test of the hemisphere: a GGX reflection may fall below it.
    fn sample_local(&self, wo_local: Vec3, u_lobe: f32, u: Vec2) -> Vec3 {
        if u_lobe < self.specular_probability(wo_local) {
            let h = sample_ggx_vndf(self.alpha, wo_local, u);
            2.0 * wo_local.dot(h) * h - wo_local
        } else {
            sample_cosine_hemisphere(u)
        }
    }

    /// Samples ωi for `wo`: `u_lobe` picks the lobe, `u` the direction within it. `None` when
    /// `wo` is below the shading hemisphere or the sampled direction is not above it.
    pub fn sample(&self, wo: Vec3, u_lobe: f32, u: Vec2) -> Option<BsdfSample> {
        let wo_local = self.frame.to_local(wo);
        if wo_local.z <= 0.0 {
            return None;
        }
        let wi_local = self.sample_local(wo_local, u_lobe, u);
        if wi_local.z <= 0.0 {
            return None;
        }
        let wi = self.frame.to_world(wi_local).normalize();
        // Density and value through the public functions, so that both agree exactly.
        let pdf_solid_angle = self.pdf_solid_angle(wo, wi);
        self.sampled(wo, wi, pdf_solid_angle)
    }

    /// [`Bsdf::sample`] without its failures: where ωo is above the shading hemisphere, a GGX
    /// reflection that falls below it is mirrored back into it (local z → −z), so the density,
    /// [`Bsdf::pdf_folded_with`], integrates to one over the hemisphere. ReSTIR GI's
    /// reconnection needs a density every domain can evaluate in closed form, failures included
    /// (docs/restir.md §11). `None` only when `wo` is below the hemisphere (or for a direction
    /// exactly in its plane, of probability zero).
    pub fn sample_folded(&self, wo: Vec3, u_lobe: f32, u: Vec2) -> Option<BsdfSample> {
        let wo_local = self.frame.to_local(wo);
        if wo_local.z <= 0.0 {
            return None;
        }
        let mut wi_local = self.sample_local(wo_local, u_lobe, u);
        wi_local.z = wi_local.z.abs();
        let wi = self.frame.to_world(wi_local).normalize();
        let pdf = self.pdf_folded_with(&self.wo_terms(wo_local), wi);
        self.sampled(wo, wi, pdf)
    }

    /// The sample of `wi` with density `pdf_solid_angle` (`None` unless positive and finite).
    fn sampled(&self, wo: Vec3, wi: Vec3, pdf_solid_angle: f32) -> Option<BsdfSample> {
        if !(pdf_solid_angle > 0.0 && pdf_solid_angle.is_finite()) {
            return None;
        }
        Some(BsdfSample {
            wi,
            f: self.eval(wo, wi),
            pdf_solid_angle,
        })
    }

    /// Solid-angle density of [`Bsdf::sample_folded`] for the ωo of `terms` (local) and a
    /// world-space `wi`: [`Bsdf::pdf_with`]'s, plus the GGX reflection density of the mirror
    /// image of ωi below the hemisphere, which the sampler folds onto ωi.
    pub fn pdf_folded_with(&self, terms: &WoTerms, wi: Vec3) -> f32 {
        let wi = self.frame.to_local(wi);
        let pdf = self.pdf_with_local(terms, wi);
        let wo = terms.wo;
        if pdf <= 0.0 || terms.p_spec <= 0.0 {
            return pdf;
        }
        // The reflection about h of ωo reaches the mirror image for h = normalize(ωo + ω̄)
        // (a microfacet normal only when above the hemisphere and facing ωo).
        let h = (wo + Vec3::new(wi.x, wi.y, -wi.z)).normalize_or_zero();
        if h.z > 0.0 {
            pdf + terms.p_spec * self.reflection_pdf(terms, h)
        } else {
            pdf
        }
    }

    /// The density of the GGX reflection of the ωo of `terms` about the microfacet normal `h`:
    /// the visible-normal density `G1(wo) max(0, wo·h) D(h) / cos θo` times the reflection
    /// Jacobian `1 / (4 wo·h)`.
    fn reflection_pdf(&self, terms: &WoTerms, h: Vec3) -> f32 {
        let wo = terms.wo;
        if wo.dot(h) > 0.0 {
            terms.g1 * ggx_d(self.alpha, h.z) / (4.0 * wo.z)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::{SphereGrid, SIGNIFICANCE};
    use crate::sampling::warp::{pdf_uniform_hemisphere, sample_uniform_hemisphere};
    use crate::sampling::Rng;

    fn params(base: f32, metallic: f32, roughness: f32, specular: f32) -> SurfaceParams {
        SurfaceParams {
            base_color: Vec3::new(base, 0.8 * base, 0.6 * base),
            opacity: 1.0,
            metallic,
            roughness,
            specular,
            specular_color: Vec3::ONE,
        }
    }

    /// A tilted normal so that the world/local frame change is exercised.
    fn normal() -> Vec3 {
        Vec3::new(0.3, -0.2, 0.9).normalize()
    }

    /// A world direction at polar angle `theta` (radians) from `normal()`, azimuth `phi`.
    fn dir(theta: f32, phi: f32) -> Vec3 {
        let f = Frame::from_normal(normal());
        f.to_world(Vec3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        ))
    }

    /// (roughness, metallic, specular, θo in degrees).
    const CASES: [(f32, f32, f32, f32); 6] = [
        (1.0, 0.0, 1.0, 30.0),
        (0.5, 0.0, 1.0, 60.0),
        (0.2, 0.0, 1.0, 20.0),
        (0.5, 1.0, 1.0, 45.0),
        (0.2, 1.0, 1.0, 70.0),
        (0.35, 0.5, 0.5, 80.0),
    ];

    #[test]
    fn lambertian_is_exact() {
        let mut rng = Rng::new(1, 0);
        for base in [0.0, 0.18, 0.5, 1.0] {
            for roughness in [0.0, 0.3, 1.0] {
                let p = SurfaceParams {
                    base_color: Vec3::new(base, 0.5 * base, 0.3),
                    specular: 0.0,
                    metallic: 0.0,
                    roughness,
                    ..SurfaceParams::default()
                };
                let bsdf = Bsdf::new(&p, normal());
                let want = p.base_color / PI;
                for _ in 0..1000 {
                    let wo = dir(1.5 * rng.next_f32(), std::f32::consts::TAU * rng.next_f32());
                    let wi = dir(1.5 * rng.next_f32(), std::f32::consts::TAU * rng.next_f32());
                    let got = bsdf.eval(wo, wi);
                    assert_eq!(
                        got.to_array().map(f32::to_bits),
                        want.to_array().map(f32::to_bits),
                        "specular 0, metallic 0: expected exactly {want}, got {got}"
                    );
                }
            }
        }
    }

    #[test]
    fn eval_with_a_local_wo_is_eval_exactly() {
        let mut rng = Rng::new(9, 0);
        for &(r, m, s, _) in &CASES {
            let bsdf = Bsdf::new(&params(0.7, m, r, s), normal());
            for _ in 0..500 {
                let wo = dir(1.6 * rng.next_f32(), std::f32::consts::TAU * rng.next_f32());
                let wi = dir(1.6 * rng.next_f32(), std::f32::consts::TAU * rng.next_f32());
                let (a, b) = (
                    bsdf.eval(wo, wi),
                    bsdf.eval_with_local_wo(bsdf.to_local(wo), wi),
                );
                assert_eq!(
                    a.to_array().map(f32::to_bits),
                    b.to_array().map(f32::to_bits),
                    "eval {a} but eval_with_local_wo {b} (roughness {r}, metallic {m})"
                );
            }
        }
    }

    #[test]
    fn below_hemisphere_is_zero() {
        let bsdf = Bsdf::new(&params(0.8, 0.3, 0.5, 1.0), normal());
        let up = dir(0.5, 1.0);
        let down = -dir(0.4, 2.0);
        assert_eq!(bsdf.eval(up, down), Vec3::ZERO);
        assert_eq!(bsdf.eval(down, up), Vec3::ZERO);
        assert_eq!(bsdf.pdf_solid_angle(up, down), 0.0);
        assert_eq!(bsdf.pdf_solid_angle(down, up), 0.0);
        assert!(bsdf.sample(down, 0.5, Vec2::splat(0.5)).is_none());
    }

    #[test]
    fn reciprocity() {
        let mut rng = Rng::new(2, 0);
        for &(r, m, s, _) in &CASES {
            let bsdf = Bsdf::new(&params(0.7, m, r, s), normal());
            for _ in 0..2000 {
                let wo = dir(1.5 * rng.next_f32(), std::f32::consts::TAU * rng.next_f32());
                let wi = dir(1.5 * rng.next_f32(), std::f32::consts::TAU * rng.next_f32());
                let (a, b) = (bsdf.eval(wo, wi), bsdf.eval(wi, wo));
                assert!(
                    (a - b).abs().max_element() <= 1e-4 * a.max_element().max(1e-3),
                    "f(wo, wi) = {a} but f(wi, wo) = {b} (roughness {r}, metallic {m})"
                );
            }
        }
    }

    #[test]
    fn sample_agrees_with_eval_and_pdf() {
        let mut rng = Rng::new(3, 0);
        for &(r, m, s, theta) in &CASES {
            let bsdf = Bsdf::new(&params(0.7, m, r, s), normal());
            let wo = dir(theta.to_radians(), 0.7);
            let mut max_weight = 0.0f32;
            for _ in 0..20_000 {
                let Some(bs) = bsdf.sample(wo, rng.next_f32(), rng.next_vec2()) else {
                    continue;
                };
                assert_eq!(bs.f, bsdf.eval(wo, bs.wi));
                assert_eq!(bs.pdf_solid_angle, bsdf.pdf_solid_angle(wo, bs.wi));
                assert!((bs.wi.length() - 1.0).abs() < 1e-5);
                let weight = (bs.f * bs.wi.dot(normal()) / bs.pdf_solid_angle).max_element();
                max_weight = max_weight.max(weight);
            }
            // One-sample MIS with a lobe floor keeps f cos / pdf bounded: each lobe's part is at
            // most 1 / (its probability ≥ 0.05), so the sum is at most 40.
            assert!(
                max_weight.is_finite() && max_weight <= 2.0 / MIN_LOBE_PROBABILITY,
                "f cos / pdf reached {max_weight} (roughness {r}, metallic {m})"
            );
        }
    }

    /// Monte Carlo over the uniform hemisphere: mean and standard error of `g(wi) / (1/2π)`.
    fn hemisphere_integral(rng: &mut Rng, n: usize, g: impl Fn(Vec3) -> f64) -> (f64, f64) {
        let frame = Frame::from_normal(normal());
        let (mut s1, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let wi = frame.to_world(sample_uniform_hemisphere(rng.next_vec2()));
            let x = g(wi) / pdf_uniform_hemisphere() as f64;
            s1 += x;
            s2 += x * x;
        }
        let mean = s1 / n as f64;
        (
            mean,
            ((s2 / n as f64 - mean * mean) / n as f64).max(0.0).sqrt(),
        )
    }

    #[test]
    fn pdf_integrates_to_at_most_one() {
        // ∫ pdf dω over the hemisphere is 1 minus the probability that a reflected microfacet
        // direction falls below the horizon; for the rough/grazing cases that loss is real, so
        // compare with the sampler's own success rate.
        let mut rng = Rng::new(4, 0);
        for &(r, m, s, theta) in &CASES {
            let bsdf = Bsdf::new(&params(0.7, m, r, s), normal());
            let wo = dir(theta.to_radians(), 0.3);
            let (integral, sigma) =
                hemisphere_integral(&mut rng, 400_000, |wi| bsdf.pdf_solid_angle(wo, wi) as f64);
            let n = 400_000;
            let ok = (0..n)
                .filter(|_| bsdf.sample(wo, rng.next_f32(), rng.next_vec2()).is_some())
                .count() as f64
                / n as f64;
            let sigma_ok = (ok * (1.0 - ok) / n as f64).sqrt();
            let tol = 4.0 * (sigma * sigma + sigma_ok * sigma_ok).sqrt() + 1e-4;
            assert!(
                (integral - ok).abs() <= tol && integral <= 1.0 + tol,
                "roughness {r}, metallic {m}, θo {theta}°: ∫ pdf dω = {integral} ± {sigma}, \
                 expected the sampling success rate {ok} (≤ 1)"
            );
        }
        // Without a specular lobe nothing is lost: exactly 1.
        let lambert = SurfaceParams {
            specular: 0.0,
            ..params(0.7, 0.0, 0.5, 0.0)
        };
        let bsdf = Bsdf::new(&lambert, normal());
        let wo = dir(1.2, 0.0);
        let (integral, sigma) =
            hemisphere_integral(&mut rng, 400_000, |wi| bsdf.pdf_solid_angle(wo, wi) as f64);
        assert!(
            (integral - 1.0).abs() < 4.0 * sigma,
            "Lambertian: ∫ pdf dω = {integral} ± {sigma}, expected 1"
        );
    }

    #[test]
    fn chi2_sample_matches_pdf() {
        let grid = SphereGrid::new(24, 48).with_sub(4);
        let frame = Frame::from_normal(normal());
        for &(r, m, s, theta) in &CASES {
            let bsdf = Bsdf::new(&params(0.7, m, r, s), normal());
            let wo = dir(theta.to_radians(), 1.1);
            let mut rng = Rng::new(0xB5DF, (r * 100.0) as u64 + theta as u64);
            let outcome = grid.test(
                400_000,
                |_| {
                    bsdf.sample(wo, rng.next_f32(), rng.next_vec2())
                        .map(|bs| frame.to_local(bs.wi))
                },
                |w| bsdf.pdf_solid_angle(wo, frame.to_world(w)) as f64,
            );
            if let Err(msg) = outcome.check(SIGNIFICANCE, CASES.len() as u32) {
                panic!("roughness {r}, metallic {m}, specular {s}, θo {theta}°: {msg}");
            }
        }
    }

    #[test]
    fn chi2_catches_a_wrong_pdf() {
        // The same sampler tested against a pdf with a lobe probability off by 0.05 must fail.
        let grid = SphereGrid::new(24, 48).with_sub(4);
        let frame = Frame::from_normal(normal());
        let bsdf = Bsdf::new(&params(0.7, 0.0, 0.3, 1.0), normal());
        let wo = dir(0.5, 0.0);
        let wo_local = frame.to_local(wo);
        let p_spec = bsdf.specular_probability(wo_local);
        let mut rng = Rng::new(0xBAD, 0);
        let outcome = grid.test(
            600_000,
            |_| {
                bsdf.sample(wo, rng.next_f32(), rng.next_vec2())
                    .map(|bs| frame.to_local(bs.wi))
            },
            |w| {
                let pdf = bsdf.pdf_local(wo_local, w) as f64;
                let pdf_diffuse = pdf_cosine_hemisphere(w.z) as f64;
                let pdf_spec = (pdf - (1.0 - p_spec as f64) * pdf_diffuse) / p_spec as f64;
                let q = p_spec as f64 + 0.05;
                q * pdf_spec + (1.0 - q) * pdf_diffuse
            },
        );
        assert!(
            outcome.check(SIGNIFICANCE, 1).is_err(),
            "a wrong lobe probability passed: {outcome:?}"
        );
    }

    #[test]
    fn folded_sampling_never_fails_and_its_pdf_integrates_to_one() {
        // Every case of `CASES` (rough and grazing ones lose up to a third of their reflections
        // below the horizon with `sample`): the folded sampler returns a direction each time,
        // with the density `pdf_folded_with` gives it, and that density integrates to one.
        let mut rng = Rng::new(5, 0);
        for &(r, m, s, theta) in &CASES {
            let bsdf = Bsdf::new(&params(0.7, m, r, s), normal());
            let wo = dir(theta.to_radians(), 0.3);
            let terms = bsdf.wo_terms(bsdf.to_local(wo));
            for _ in 0..20_000 {
                let bs = bsdf
                    .sample_folded(wo, rng.next_f32(), rng.next_vec2())
                    .unwrap_or_else(|| {
                        panic!("r {r}, m {m}, θo {theta}°: the folded sampler failed")
                    });
                assert_eq!(bs.pdf_solid_angle, bsdf.pdf_folded_with(&terms, bs.wi));
                assert_eq!(bs.f, bsdf.eval(wo, bs.wi));
            }
            let (integral, sigma) = hemisphere_integral(&mut rng, 400_000, |wi| {
                bsdf.pdf_folded_with(&terms, wi) as f64
            });
            assert!(
                (integral - 1.0).abs() < 4.0 * sigma + 1e-4,
                "roughness {r}, metallic {m}, θo {theta}°: ∫ pdf dω = {integral} ± {sigma}, expected 1"
            );
        }
    }

    #[test]
    fn chi2_folded_sample_matches_its_pdf() {
        let grid = SphereGrid::new(24, 48).with_sub(4);
        let frame = Frame::from_normal(normal());
        for &(r, m, s, theta) in &CASES {
            let bsdf = Bsdf::new(&params(0.7, m, r, s), normal());
            let wo = dir(theta.to_radians(), 1.1);
            let terms = bsdf.wo_terms(bsdf.to_local(wo));
            let mut rng = Rng::new(0xF01D, (r * 100.0) as u64 + theta as u64);
            let outcome = grid.test(
                400_000,
                |_| {
                    bsdf.sample_folded(wo, rng.next_f32(), rng.next_vec2())
                        .map(|bs| frame.to_local(bs.wi))
                },
                |w| bsdf.pdf_folded_with(&terms, frame.to_world(w)) as f64,
            );
            if let Err(msg) = outcome.check(SIGNIFICANCE, CASES.len() as u32) {
                panic!("roughness {r}, metallic {m}, specular {s}, θo {theta}°: {msg}");
            }
        }
    }

    #[test]
    fn chi2_catches_an_unfolded_pdf() {
        // The folded sampler against the unfolded density, at a grazing ωo where a fifth of the
        // reflections fold: must fail.
        let grid = SphereGrid::new(24, 48).with_sub(4);
        let frame = Frame::from_normal(normal());
        let bsdf = Bsdf::new(&params(0.7, 1.0, 0.5, 1.0), normal());
        let wo = dir(80f32.to_radians(), 0.0);
        let mut rng = Rng::new(0xBAD, 1);
        let outcome = grid.test(
            400_000,
            |_| {
                bsdf.sample_folded(wo, rng.next_f32(), rng.next_vec2())
                    .map(|bs| frame.to_local(bs.wi))
            },
            |w| bsdf.pdf_solid_angle(wo, frame.to_world(w)) as f64,
        );
        assert!(
            outcome.check(SIGNIFICANCE, 1).is_err(),
            "the unfolded density passed: {outcome:?}"
        );
    }

    #[test]
    fn energy_is_conserved() {
        let mut rng = Rng::new(5, 0);
        let n = 200_000;
        // White Lambertian (specular 0): exactly 1.
        let white = SurfaceParams {
            specular: 0.0,
            ..SurfaceParams::default()
        };
        let bsdf = Bsdf::new(&white, normal());
        let wo = dir(0.6, 0.2);
        let (e, sigma) = hemisphere_integral(&mut rng, n, |wi| {
            (bsdf.eval(wo, wi).x * wi.dot(normal())) as f64
        });
        assert!(
            (e - 1.0).abs() < 4.0 * sigma,
            "white Lambertian: ∫ f cos dω = {e} ± {sigma}, expected 1"
        );
        // White metals (single scattering: strictly lossy) at every angle, and white
        // dielectrics up to θo = 30°: at most 1, the dielectric just below it. Beyond that the
        // KHR fresnel_mix approximation gains energy (see the module docs), so it is not tested.
        let mut cases = Vec::new();
        for r in [0.0f32, 0.2, 0.5, 1.0] {
            for theta in [0.0f32, 60.0, 85.0] {
                cases.push((r, 1.0f32, theta));
            }
            for theta in [0.0f32, 30.0] {
                cases.push((r, 0.0, theta));
            }
        }
        for (r, m, theta) in cases {
            let p = SurfaceParams {
                metallic: m,
                roughness: r,
                ..SurfaceParams::default()
            };
            let bsdf = Bsdf::new(&p, normal());
            let wo = dir(theta.to_radians(), 0.2);
            // Importance-sampled estimate: low variance even for the glossy lobes.
            let (mut s1, mut s2) = (0.0f64, 0.0f64);
            for _ in 0..n {
                if let Some(bs) = bsdf.sample(wo, rng.next_f32(), rng.next_vec2()) {
                    let x = (bs.f.max_element() * bs.wi.dot(normal()) / bs.pdf_solid_angle) as f64;
                    s1 += x;
                    s2 += x * x;
                }
            }
            let e = s1 / n as f64;
            let sigma = ((s2 / n as f64 - e * e) / n as f64).max(0.0).sqrt();
            assert!(
                e <= 1.0 + 4.0 * sigma + 1e-6,
                "white, roughness {r}, metallic {m}, θo {theta}°: ∫ f cos dω = {e} ± {sigma}, \
                 expected ≤ 1"
            );
            if m == 0.0 {
                assert!(
                    e > 0.95,
                    "white dielectric, roughness {r}, θo {theta}°: ∫ f cos dω = {e}, expected \
                     just below 1"
                );
            }
        }
    }

    #[test]
    fn furnace_sampling_matches_uniform_integration() {
        let n = 400_000;
        for &(r, m, s, theta) in &CASES {
            let bsdf = Bsdf::new(&params(0.9, m, r, s), normal());
            let wo = dir(theta.to_radians(), 2.0);
            let mut rng = Rng::new(6, theta as u64);
            let (uniform, sigma_u) = hemisphere_integral(&mut rng, n, |wi| {
                (bsdf.eval(wo, wi).y * wi.dot(normal())) as f64
            });
            let (mut s1, mut s2) = (0.0f64, 0.0f64);
            for _ in 0..n {
                if let Some(bs) = bsdf.sample(wo, rng.next_f32(), rng.next_vec2()) {
                    let x = (bs.f.y * bs.wi.dot(normal()) / bs.pdf_solid_angle) as f64;
                    s1 += x;
                    s2 += x * x;
                }
            }
            let sampled = s1 / n as f64;
            let sigma_s = ((s2 / n as f64 - sampled * sampled) / n as f64)
                .max(0.0)
                .sqrt();
            let sigma = (sigma_u * sigma_u + sigma_s * sigma_s).sqrt();
            assert!(
                (sampled - uniform).abs() <= 4.0 * sigma,
                "roughness {r}, metallic {m}, θo {theta}°: E[f cos / pdf] = {sampled} ± {sigma_s}, \
                 expected the uniform-hemisphere integral {uniform} ± {sigma_u} (4σ)"
            );
        }
    }
}
