//! The shading domain of a pixel: its primary hit q in one iteration (position, side-facing
//! normals, outgoing direction, resolved material), built once per pixel and iteration from the
//! G-buffer ([`crate::integrators::gbuffer`]) so that every stage of every ReSTIR variant
//! evaluates its target there without resolving the material again. Reuse evaluates targets at
//! another pixel's or the previous iteration's domain, so everything a target needs is here.

use glam::Vec3;
use rayon::prelude::*;

use crate::integrators::gbuffer::GBufferTexel;
use crate::lights::luminance;
use crate::materials::{Bsdf, WoTerms};
use crate::world::World;

/// Stage 1 (second half): the shading domain of every pixel, its material resolved once for
/// all later stages.
pub fn build(world: &World, gbuffer: &[GBufferTexel], domains: &mut [Option<Domain>]) {
    domains
        .par_iter_mut()
        .zip(gbuffer.par_iter())
        .with_min_len(256)
        .for_each(|(d, texel)| *d = Domain::from_texel(world, texel));
}

/// A shading point ready for target evaluations (built once per pixel and iteration, so that
/// the material is resolved once and reused by every stage).
#[derive(Clone, Copy, Debug)]
pub struct Domain {
    /// Position of the primary hit.
    pub p: Vec3,
    /// Geometric normal on the viewer's side.
    pub ng: Vec3,
    /// Shading normal on the viewer's side.
    pub ns: Vec3,
    /// Unit direction toward the viewer.
    pub wo: Vec3,
    /// `wo` in the BSDF's local frame (computed once; every target evaluation needs it).
    pub wo_local: Vec3,
    /// The BSDF of the resolved material at the hit, around `ns`.
    pub bsdf: Bsdf,
    /// What the BSDF's sampling density needs of `wo` (computed once).
    pub wo_terms: WoTerms,
    /// The material is glossy here ([`SurfaceParams::is_glossy`](crate::materials::SurfaceParams::is_glossy)).
    pub glossy: bool,
}

impl Domain {
    /// The domain of a G-buffer texel, or `None` when its camera ray escaped.
    pub fn from_texel(world: &World, t: &GBufferTexel) -> Option<Domain> {
        if !t.hit {
            return None;
        }
        let material = world.scene.materials.get(t.material as usize)?;
        let params = material.resolve(&world.scene.textures, &t.uvs);
        let bsdf = Bsdf::new(&params, t.ns);
        let wo_local = bsdf.to_local(t.wo);
        Some(Domain {
            p: t.p,
            ng: t.ng,
            ns: t.ns,
            wo: t.wo,
            wo_local,
            wo_terms: bsdf.wo_terms(wo_local),
            bsdf,
            glossy: params.is_glossy(),
        })
    }
}

/// The scalar target of an RGB integrand (its luminance, never negative).
#[inline]
pub fn target_of(f: Vec3) -> f32 {
    luminance(f).max(0.0)
}

/// The shading domains of the primary hits of a 24 × 24 view of the scene's first camera (the
/// real domains the MIS tests draw from).
#[cfg(test)]
pub(crate) fn test_domains(world: &World) -> Vec<Domain> {
    let camera = world.scene.cameras[0].clone();
    let view = crate::integrators::iteration::View {
        width: 24,
        height: 24,
        seed: 5,
        camera: &camera,
        sampler: Default::default(),
    };
    let mut texels = vec![GBufferTexel::default(); view.pixels()];
    crate::integrators::gbuffer::build(world, &view, 0, &mut texels);
    let mut domains = vec![None; view.pixels()];
    build(world, &texels, &mut domains);
    domains.into_iter().flatten().collect()
}
