//! ReSTIR GI's sample and its target function (docs/restir.md §11).
//!
//! A sample is a *sample point* x_s, the first hit of a BSDF-sampled ray from a pixel's primary
//! hit x_1, together with the paths that continue from it: one next-event estimate (light point
//! direction ω_l, density p_l) and one path continued in a direction ω_b drawn from the BSDF at
//! x_s for the direction toward x_1 by the folded sampler ([`Bsdf::sample_folded`], density
//! q_{x_1}). The sample keeps what each part found (the light arriving along ω_l; the emission
//! found along ω_b and the light of the path past it) apart from anything that depends on the
//! direction toward x_1, so that any domain q can weigh them again for its own direction toward
//! x_s ([`GiSample::outgoing_toward`]): its BSDF at x_s, its folded density q_q and the MIS
//! weights between the two strategies. In the measure of the pair (ω_l, ω_b) the light x_s sends
//! toward q is
//!
//! ```text
//! L̂_q = w_l f_s(ω_q, ω_l) L_l cos θ_l · q_q(ω_b) + f_s(ω_q, ω_b) cos θ_b (w_b L_e + L_rest) · p_l
//! ```
//!
//! whose integral over the pair is the radiance toward q for *every* q, with one sample space for
//! all domains: the reconnection shift keeps the pair, and the sample's density there is
//! `p_l · q_{x_1}(ω_b)` (docs/restir.md §11, "Continuations"). Only the domain that drew the
//! sample evaluates it with the density it was drawn with; elsewhere the next-event term is
//! carried by the ratio `q_q(ω_b) / q_{x_1}(ω_b)`, the price of exactness.
//!
//! Where the lobe at x_s is very sharp (GGX α below [`FIXED_MAX_ALPHA`]) that ratio is nearly
//! always zero or huge, so such a *fixed* sample point is path-traced as the path tracer would
//! and its light is stored as one radiance toward its own primary hit ([`Outgoing::Fixed`]). Such
//! a sample cannot be shifted: the shift fails for it between any two different domains, a rule
//! that belongs to the sample and so holds both ways, which keeps the MIS weights of reuse
//! consistent (it is used only where it was drawn).
//!
//! The target at a domain q (solid angle measure at q, direction ω toward x_s) is
//! `p̂_q(y) = luminance(f_q(ω) |cos θ_q| L̂(x_s → q))`, unshadowed; emission of x_s itself is
//! direct light and belongs to ReSTIR DI.

use glam::Vec3;

use crate::integrators::domain::Domain;
use crate::materials::{Bsdf, SurfaceParams};
use crate::sampling::warp::power_heuristic;

/// Sample points whose specular lobe has a GGX α below this are fixed ([`is_fixed`]). Measured
/// in docs/restir.md §11 ("Why 0.016"): reconnected, the glossy scene's floor gave 1.07x, 1.24x
/// and 1.38x less error at equal time than fixed at α 0.017, 0.04 and 0.0625; the default
/// scene's gold sphere (α 0.0144) 1.15x more, and equal error at α 0.0225 to 0.0625.
pub const FIXED_MAX_ALPHA: f32 = 0.016;

/// Whether a sample point of this material is fixed ([`Outgoing::Fixed`]): it has a specular
/// lobe of GGX α below [`FIXED_MAX_ALPHA`].
pub fn is_fixed(surface: &SurfaceParams) -> bool {
    surface.has_lobe_sharper_than(FIXED_MAX_ALPHA)
}

/// Next-event estimation at a reconnectable sample point: the light point's direction, the
/// radiance arriving from it and the density that drew it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightSample {
    /// Unit direction from x_s toward the light point.
    pub wi: Vec3,
    /// Radiance arriving from the light point (zero when occluded, or below either normal).
    pub li: Vec3,
    /// `p_l`, the density of the light point in solid angle at x_s (for a punctual light, its
    /// choice probability).
    pub pdf: f32,
    /// A punctual light, which BSDF sampling never reaches (MIS weight 1).
    pub is_delta: bool,
}

/// The BSDF-sampled continuation at a reconnectable sample point: its direction and the light
/// found along it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfPath {
    /// Unit direction from x_s, drawn by [`Bsdf::sample_folded`].
    pub wi: Vec3,
    /// The emission its ray found first (an emitter or the environment), not MIS-weighted.
    pub le: Vec3,
    /// The density with which next-event estimation at x_s draws that emission (0 for none).
    pub pdf_light: f32,
    /// The light of the path continued past that hit (its next-event estimates and emission,
    /// MIS-weighted as the path tracer's; throughput 1 at x_s).
    pub rest: Vec3,
}

/// The light leaving a sample point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outgoing {
    /// A next-event estimate (`None` when the light sampler drew no light point) and a
    /// BSDF-sampled continuation, from which the light toward any point on the sampled side
    /// follows (a reconnectable sample point; docs/restir.md §11).
    Reconnectable {
        /// Next-event estimation.
        light: Option<LightSample>,
        /// The continued path.
        path: BsdfPath,
    },
    /// The light a Lambertian sample point sends toward every direction above its shading
    /// normal: its continuations weighed once, since neither its BSDF value nor its density
    /// depends on the direction there, divided by their density `p_l · q(ω_b)`, a factor of
    /// the sample's targets at every domain (docs/restir.md §11).
    Diffuse(Vec3),
    /// The light reflected toward the sample's own primary hit (a sharply glossy sample point,
    /// never shifted).
    Fixed(Vec3),
}

/// A ReSTIR GI sample: a sample point and the light leaving it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GiSample {
    /// The sample point x_s.
    pub p: Vec3,
    /// Geometric normal at x_s, on the side the continuations were sampled on.
    pub ng: Vec3,
    /// Shading normal at x_s, on the same side.
    pub ns: Vec3,
    /// The material at x_s, textures resolved.
    pub surface: SurfaceParams,
    /// The light leaving x_s.
    pub outgoing: Outgoing,
}

impl GiSample {
    /// Whether the reconnection shift may move this sample to another domain.
    pub fn is_reconnectable(&self) -> bool {
        !matches!(self.outgoing, Outgoing::Fixed(_))
    }

    /// The common density factor of a reconnectable sample's measure: `p_l`, or 1 when the
    /// light sampler drew no light point (docs/restir.md §11, eq. (11.3)).
    pub fn light_pdf(&self) -> f32 {
        match &self.outgoing {
            Outgoing::Reconnectable { light, .. } => light.map_or(1.0, |s| s.pdf),
            Outgoing::Diffuse(_) | Outgoing::Fixed(_) => 1.0,
        }
    }

    /// The light leaving x_s toward the unit direction `wo` (pointing away from x_s) in the
    /// measure of the sample's continuations (docs/restir.md §11, eq. (11.3)): for a
    /// reconnectable sample, with the BSDF f_s at x_s, its folded sampling density q_wo for
    /// `wo` and the power heuristic w,
    ///
    /// ```text
    /// L̂(wo) = w_l f_s(wo, ω_l) L_l cos θ_l · q_wo(ω_b) + f_s(wo, ω_b) cos θ_b (w_b L_e + L_rest) · p_l
    /// ```
    ///
    /// whose integral over the continuations is the radiance toward `wo`; zero when `wo` is on
    /// the other side of x_s than the continuations. For a fixed sample, its light toward its
    /// own primary hit.
    pub fn outgoing_toward(&self, wo: Vec3) -> Vec3 {
        if wo.dot(self.ng) <= 0.0 {
            return Vec3::ZERO;
        }
        let (light, path) = match &self.outgoing {
            Outgoing::Fixed(l) => return *l,
            Outgoing::Diffuse(l) => {
                return if wo.dot(self.ns) > 0.0 {
                    *l
                } else {
                    Vec3::ZERO
                }
            }
            Outgoing::Reconnectable { light, path } => (light, path),
        };
        let wl = light.map_or(Vec3::Z, |s| s.wi);
        let Some((f_l, q_l, f_b, q_b)) = self.lobe_values(wo, wl, path.wi) else {
            return Vec3::ZERO;
        };
        let mut l = Vec3::ZERO;
        if let Some(s) = light {
            if s.li != Vec3::ZERO && f_l != Vec3::ZERO {
                let w_l = if s.is_delta {
                    1.0
                } else {
                    power_heuristic(1, s.pdf, 1, q_l)
                };
                l += f_l * s.li * (s.wi.dot(self.ns) * w_l * q_b);
            }
        }
        if f_b != Vec3::ZERO {
            let mut carried = path.rest;
            if path.le != Vec3::ZERO {
                let w_b = if path.pdf_light > 0.0 {
                    power_heuristic(1, q_b, 1, path.pdf_light)
                } else {
                    1.0
                };
                carried += path.le * w_b;
            }
            l += f_b * carried * (path.wi.dot(self.ns) * self.light_pdf());
        }
        l
    }

    /// `(f_s(wo, wl), q_wo(wl), f_s(wo, wb), q_wo(wb))`: the BSDF at x_s and the density of
    /// its folded sampler for `wo`, at two directions; `None` when `wo` lies below the shading
    /// normal.
    fn lobe_values(&self, wo: Vec3, wl: Vec3, wb: Vec3) -> Option<(Vec3, f32, Vec3, f32)> {
        let bsdf = Bsdf::new(&self.surface, self.ns);
        let wo_local = bsdf.to_local(wo);
        if wo_local.z <= 0.0 {
            return None;
        }
        let terms = bsdf.wo_terms(wo_local);
        Some((
            bsdf.eval_with_local_wo(wo_local, wl),
            bsdf.pdf_folded_with(&terms, wl),
            bsdf.eval_with_local_wo(wo_local, wb),
            bsdf.pdf_folded_with(&terms, wb),
        ))
    }

    /// The unshadowed integrand `f_q(ω) |cos θ_q| L̂(x_s → q)` of this sample at `domain` (RGB,
    /// per unit solid angle at q), `None` where it is zero (x_s below the domain's geometric
    /// horizon, or the domain behind x_s's sampled side).
    pub fn contribution_at(&self, domain: &Domain) -> Option<Vec3> {
        let d = self.p - domain.p;
        let dist2 = d.length_squared();
        if !(dist2 > 0.0 && dist2.is_finite()) {
            return None;
        }
        let dist = dist2.sqrt();
        let wi = d / dist;
        if wi.dot(domain.ng) <= 0.0 {
            return None;
        }
        let cos_s = wi.dot(self.ng).abs();
        let lo = self.outgoing_toward(-wi);
        if lo == Vec3::ZERO {
            return None;
        }
        let cos_q = wi.dot(domain.ns).abs();
        let f = domain.bsdf.eval_with_local_wo(domain.wo_local, wi) * cos_q * lo;
        (f.max_element() > 0.0 && f.is_finite() && cos_s > 0.0).then_some(f)
    }
}
