//! The ReSTIR DI target function at a shading domain ([`Domain`]): the unshadowed integrand of
//! a light point, its visibility and the BSDF-sampling density of reaching it.
//!
//! Measures: the integrand lives on the union of the emitters' surfaces (area measure dA) and
//! the punctual lights' single points (counting measure). For a triangle light point x,
//! `f_q(x) = f_s · L_e · |cos θ_q| |cos θ_x| / d²` per unit area; for a punctual light,
//! `f_q(x) = f_s · I·falloff/d² · |cos θ_q|` per point (the light set's `li` already carries
//! the 1/d²); for a direction ω of the environment (a point at infinity, in solid angle),
//! `f_q(ω) = f_s · L(ω) · |cos θ_q|` per steradian, with no 1/d² and no cos θ_x. A source density
//! on the same mixed measure is `pmf · pdf_area` for triangles, `pmf` (a mass) for punctual
//! lights and `pmf · pdf_solid_angle` for the environment, so every ratio p̂/p_src is taken in
//! the measure of its own point and RIS over candidates of every kind is unbiased.

use glam::{Vec2, Vec3};

use crate::integrators::domain::Domain;
use crate::lights::{
    li_triangle, LightContext, LightLi, LightPoint, LightSampler, TriangleEmission,
};
use crate::world::World;

/// The unshadowed integrand `f_s · L_e · G` of one light point at a domain.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Contribution {
    /// The RGB integrand (per unit area for triangle lights, per point for punctual ones, per
    /// steradian for the environment).
    pub f: Vec3,
    /// Unit direction from the shading point toward the light point.
    pub wi: Vec3,
    /// Distance to the light point (infinite for directional lights and the environment).
    pub dist: f32,
}

impl Domain {
    /// The unshadowed integrand of `y` at this domain, `None` where it is zero (light below the
    /// geometric horizon, as the path tracer's NEE; back of a one-sided emitter; outside a cone).
    pub(crate) fn contribution(&self, world: &World, y: &LightPoint) -> Option<Contribution> {
        let li = world.lights.li(&world.scene, y, self.p)?;
        self.contribution_from(y, &li, world.lights.is_delta(y.light))
    }

    /// [`Self::contribution`], through the point's emission when it is known.
    #[inline]
    pub(crate) fn contribution_of(
        &self,
        world: &World,
        y: &LightPoint,
        emission: Option<&TriangleEmission>,
    ) -> Option<Contribution> {
        match emission {
            Some(e) => self.contribution_triangle(y, e),
            None => self.contribution(world, y),
        }
    }

    /// [`Self::contribution`] of a triangle light point whose emission is known (a presampled
    /// light, see `light_tiles`): the same value without looking the light up.
    #[inline]
    pub(crate) fn contribution_triangle(
        &self,
        y: &LightPoint,
        emission: &TriangleEmission,
    ) -> Option<Contribution> {
        let li = li_triangle(y, emission, self.p)?;
        self.contribution_from(y, &li, false)
    }

    /// The integrand from the light arriving from `y` (`is_delta` for punctual lights).
    #[inline]
    fn contribution_from(
        &self,
        y: &LightPoint,
        li: &LightLi,
        is_delta: bool,
    ) -> Option<Contribution> {
        if li.wi.dot(self.ng) <= 0.0 || li.wi.is_nan() {
            return None;
        }
        let bsdf = &self.bsdf;
        let cos_q = li.wi.dot(self.ns).abs();
        let mut f = bsdf.eval_with_local_wo(self.wo_local, li.wi) * li.li * cos_q;
        if !is_delta && li.dist.is_finite() {
            // Area measure: the geometry term's cos θ_x / d² (a point at infinity, the
            // environment's, is measured in solid angle and has none).
            f *= y.n.dot(li.wi).abs() / (li.dist * li.dist);
        }
        (f.max_element() > 0.0 && f.is_finite()).then_some(Contribution {
            f,
            wi: li.wi,
            dist: li.dist,
        })
    }

    /// Whether nothing blocks `y` from this domain (one shadow ray).
    pub(crate) fn visible(&self, world: &World, y: &LightPoint, c: &Contribution) -> bool {
        world.light_visible(self.p, self.ng, y, c.wi, c.dist)
    }

    /// Density in area measure at `y` of sampling a direction with the BSDF and hitting `y`
    /// (unshadowed): `pdf_solid_angle · |cos θ_x| / d²` where `y` is fully covered, 0 where its
    /// alpha coverage is below 1, since the BSDF candidate's ray passes such points
    /// (docs/restir.md §14); for the environment, in solid angle, the BSDF's density of the
    /// direction itself (§15). 0 for punctual lights. `emission` is the point's when known (it
    /// carries the coverage), else the light set is asked.
    pub(crate) fn pdf_bsdf_area(
        &self,
        world: &World,
        y: &LightPoint,
        emission: Option<&TriangleEmission>,
        c: &Contribution,
    ) -> f32 {
        if world.lights.is_delta(y.light) {
            return 0.0;
        }
        if !c.dist.is_finite() {
            return self.bsdf.pdf_with(&self.wo_terms, c.wi);
        }
        let coverage =
            emission.map_or_else(|| world.lights.coverage(&world.scene, y), |e| e.coverage);
        if coverage < 1.0 {
            return 0.0;
        }
        self.bsdf.pdf_with(&self.wo_terms, c.wi) * y.n.dot(c.wi).abs() / (c.dist * c.dist)
    }
}

/// The balance heuristic between a domain's `M_l` light candidates and `M_b` BSDF samples
/// (docs/restir.md §3, §10), for RIS weights and for the MIS at shading alike.
pub(crate) struct Balance<'a> {
    sampler: &'a dyn LightSampler,
    ctx: LightContext,
    m_l: f32,
    m_b: f32,
}

impl<'a> Balance<'a> {
    /// The balance at `domain` of `light_candidates` drawn by `sampler` and `bsdf_samples`.
    pub(crate) fn new(
        sampler: &'a dyn LightSampler,
        domain: &Domain,
        light_candidates: u32,
        bsdf_samples: u32,
    ) -> Self {
        Balance {
            sampler,
            ctx: LightContext::surface(domain.p, domain.ng),
            m_l: light_candidates as f32,
            m_b: bsdf_samples as f32,
        }
    }

    /// `M_b`.
    pub(crate) fn bsdf_samples(&self) -> u32 {
        self.m_b as u32
    }

    /// `(M_l p_light(y), M_b p_bsdf(y))` at the light point `y` (integrand `c` at `domain`),
    /// both in its measure.
    pub(crate) fn densities(
        &self,
        world: &World,
        domain: &Domain,
        y: &LightPoint,
        emission: Option<&TriangleEmission>,
        c: &Contribution,
    ) -> (f32, f32) {
        let p_bsdf = domain.pdf_bsdf_area(world, y, emission, c);
        (self.light_density(world, y), self.m_b * p_bsdf)
    }

    /// `M_l p_light(y)`, in the point's measure.
    fn light_density(&self, world: &World, y: &LightPoint) -> f32 {
        self.m_l * (self.sampler.pmf(self.ctx, y.light) * world.lights.pdf_area(y))
    }

    /// The light strategy's weight `m_l(y) = M_l p_light / (M_l p_light + M_b p_bsdf)` at the
    /// light point `y` (integrand `c` at `domain`): 1 where the BSDF cannot reach `y`, without
    /// asking the light sampler then.
    pub(crate) fn light_weight(
        &self,
        world: &World,
        domain: &Domain,
        y: &LightPoint,
        emission: Option<&TriangleEmission>,
        c: &Contribution,
    ) -> f32 {
        let bsdf = self.m_b * domain.pdf_bsdf_area(world, y, emission, c);
        if bsdf > 0.0 {
            let light = self.light_density(world, y);
            light / (light + bsdf)
        } else {
            1.0
        }
    }
}

/// Two light points are the same sample (same light, same barycentrics).
#[inline]
pub(crate) fn same_point(a: &LightPoint, b_light: u32, b_bary: Vec2) -> bool {
    a.light == b_light && a.bary == b_bary
}
