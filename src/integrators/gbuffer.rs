//! The G-buffer of the ReSTIR integrators (stage 1): one jittered primary ray per pixel
//! ([`View::camera_ray`] with the pixel's [`View::pixel_sampler`], as the path tracer), its
//! first hit, the emission seen directly by the camera (an emitter's or the environment's,
//! added as the path tracer does at depth 0) and the first-hit AOVs; and the similarity test the reuse passes apply to two texels.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use super::iteration::View;
use crate::world::World;

/// What reuse needs to know about one pixel's primary hit (its shading domain).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GBufferTexel {
    /// Whether the camera ray hit anything (all other fields but `emission` are zero
    /// otherwise).
    pub hit: bool,
    /// World-space hit position.
    pub p: Vec3,
    /// Geometric normal, flipped to the viewer's side.
    pub ng: Vec3,
    /// Shading normal, flipped to the viewer's side.
    pub ns: Vec3,
    /// Unit direction toward the camera.
    pub wo: Vec3,
    /// Camera-ray distance to the hit.
    pub depth: f32,
    /// Material index of the hit.
    pub material: u32,
    /// Texture coordinates of the hit.
    pub uvs: [Vec2; 2],
    /// Emitted radiance toward the camera when the hit is on an emitter, or the environment's
    /// radiance along the camera ray when it escapes.
    pub emission: Vec3,
    /// Base colour at the hit (the albedo AOV).
    pub albedo: Vec3,
    /// Shading normal as the surface reports it (the normal AOV, not flipped).
    pub normal: Vec3,
}

/// Fills `texels` (row-major, `view.width` per row) with the primary hits of `iteration`;
/// returns the rays traced.
pub(crate) fn build(
    world: &World,
    view: &View<'_>,
    iteration: u32,
    texels: &mut [GBufferTexel],
) -> u64 {
    texels
        .par_chunks_mut(view.width as usize)
        .enumerate()
        .for_each(|(y, row)| {
            let y = y as u32;
            for (x, t) in row.iter_mut().enumerate() {
                let x = x as u32;
                let mut sampler = view.pixel_sampler(x, y, iteration);
                let ray = view.camera_ray(x, y, &mut sampler);
                *t = GBufferTexel::default();
                let Some(hit) = world.intersect(&ray) else {
                    // The environment seen by the camera.
                    t.emission = world
                        .lights
                        .environment()
                        .map_or(Vec3::ZERO, |e| e.radiance(ray.dir));
                    continue;
                };
                let si = world.surface(&ray, &hit);
                let wo = -ray.dir.normalize();
                let (ns, ng) = si.facing(wo);
                let scene = &world.scene;
                let emission = world
                    .lights
                    .light_of_hit(si.instance, si.prim)
                    .and_then(|light| world.lights.triangle_point(light, si.bary))
                    .map_or(Vec3::ZERO, |point| world.lights.radiance(scene, &point, wo));
                let albedo = scene
                    .materials
                    .get(si.material as usize)
                    .map_or(Vec3::ZERO, |m| {
                        m.resolve(&scene.textures, &si.uvs).base_color
                    });
                *t = GBufferTexel {
                    hit: true,
                    p: si.p,
                    ng,
                    ns,
                    wo,
                    depth: hit.t * ray.dir.length(),
                    material: si.material,
                    uvs: si.uvs,
                    emission,
                    albedo,
                    normal: si.ns,
                };
            }
        });
    texels.len() as u64
}

/// What [`similar`] reads of a texel, kept in a buffer of its own beside the texels: a search
/// for neighbours then touches 20 bytes per pixel instead of a whole texel, and the pixels of a
/// reuse disk stay in the cache.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SimilarityKey {
    /// [`GBufferTexel::hit`].
    pub hit: bool,
    /// [`GBufferTexel::ns`].
    pub ns: Vec3,
    /// [`GBufferTexel::depth`].
    pub depth: f32,
}

impl GBufferTexel {
    /// The texel's [`SimilarityKey`].
    pub fn similarity_key(&self) -> SimilarityKey {
        SimilarityKey {
            hit: self.hit,
            ns: self.ns,
            depth: self.depth,
        }
    }
}

/// Whether a neighbour's domain is similar enough to reuse from (Bitterli 2020 §6): shading
/// normals within `normal_threshold` (cosine) and depths within `depth_threshold` (relative to
/// `expected_depth`, the distance the current camera would see the neighbour at).
pub(crate) fn similar(
    center: &SimilarityKey,
    neighbour: &SimilarityKey,
    neighbour_depth: f32,
    expected_depth: f32,
    normal_threshold: f32,
    depth_threshold: f32,
) -> bool {
    neighbour.hit
        && center.ns.dot(neighbour.ns) >= normal_threshold
        && (neighbour_depth - expected_depth).abs() <= depth_threshold * expected_depth
}
