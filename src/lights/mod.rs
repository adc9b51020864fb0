//! Lights: emissive triangles, punctual lights and the environment, and light samplers.
//!
//! A [`LightSet`] gathers every light of a [`Scene`] in one index space: lights
//! `0..triangle_count()` are the emissive world triangles (an instanced emissive mesh gives one
//! light per placed triangle), then come the scene's punctual lights in scene order, then, when
//! one is set ([`LightSet::set_environment`]), the environment as one light, the last index.
//!
//! Densities follow RESTIR's notation: a light point is sampled in its light's own measure
//! ([`LightSet::sample_point`] / [`LightSet::pdf_area`]): area on triangles, solid angle for the
//! environment, whose points are directions; seen from a receiver it is converted to solid angle
//! ([`LightSet::sample_li`] / [`LightSet::pdf_li_solid_angle`]). Punctual lights are discrete:
//! their single point has probability mass 1 and is flagged `is_delta`. Points on a triangle are
//! uniform by area, except on a textured emitter, which is sampled by texel ([`texel`],
//! [`EmitterSampling`]): there the density depends on the point.

pub mod environment;
pub mod punctual;
pub mod sampler;
pub mod texel;
pub mod tree;
pub mod triangle;

pub use crate::sampling::alias::SelectionU;
pub use environment::{Environment, EnvironmentError, EnvironmentSample, EnvironmentSettings};
pub use punctual::{range_window, spot_attenuation, spot_solid_angle};
pub use sampler::{
    LightContext, LightSampler, LightSamplerKind, PowerLightSampler, SampledLight,
    UniformLightSampler,
};
pub use tree::TreeLightSampler;
pub use triangle::TriangleLight;

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::sampling::warp::{pdf_uniform_triangle, sample_uniform_triangle};
use crate::scene::{PunctualKind, PunctualLight, Scene};

/// How points are drawn on an emissive triangle whose material has an emissive texture.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum EmitterSampling {
    /// By texel (the default): cells of the triangle in proportion to the emission they hold,
    /// and the triangle's power from the texels it covers ([`texel`]).
    #[default]
    Texel,
    /// Uniformly by area, with the power of the texture's mean: how every emitter was sampled
    /// before texel sampling (for comparisons).
    Uniform,
}

impl EmitterSampling {
    /// Every kind, in the order the CLI lists them.
    pub const ALL: [EmitterSampling; 2] = [EmitterSampling::Texel, EmitterSampling::Uniform];

    /// The kind's name as parsed by [`FromStr`](std::str::FromStr).
    pub fn name(self) -> &'static str {
        match self {
            EmitterSampling::Texel => "texel",
            EmitterSampling::Uniform => "uniform",
        }
    }
}

impl std::fmt::Display for EmitterSampling {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for EmitterSampling {
    type Err = LightError;
    fn from_str(s: &str) -> Result<Self, LightError> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| LightError::UnknownEmitterSampling(s.to_string()))
    }
}

/// Errors of the lights module seen by users.
#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum LightError {
    /// A light sampler name that is not one of `uniform`, `power`, `tree`.
    #[error("unknown light sampler '{0}' (expected 'uniform', 'power' or 'tree')")]
    UnknownSampler(String),
    /// An emitter sampling name that is not one of `texel`, `uniform`.
    #[error("unknown emitter sampling '{0}' (expected 'texel' or 'uniform')")]
    UnknownEmitterSampling(String),
}

/// Luminance of a linear Rec. 709 / sRGB colour: `0.2126 R + 0.7152 G + 0.0722 B`.
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// A point on a light: what a reservoir stores to re-evaluate a light sample elsewhere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightPoint {
    /// The light's index in its [`LightSet`].
    pub light: u32,
    /// Barycentrics `(b1, b2)` on a triangle light (see [`TriangleLight`]); the map coordinates
    /// `(u, v)` of the direction for the environment; zero for punctual lights.
    pub bary: Vec2,
    /// World position; for a directional light and the environment, the unit direction toward
    /// the light (its point at infinity).
    pub p: Vec3,
    /// Unit front-face normal of a triangle light; for punctual lights, the direction the light
    /// shines along (its `direction`); for the environment, `−p`.
    pub n: Vec3,
}

/// A point sampled on one light, with its density in area measure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightPointSample {
    /// The sampled point.
    pub point: LightPoint,
    /// Density of `point` given the light in the light's own measure ([`LightSet::pdf_area`]):
    /// area for triangles, solid angle for the environment; for a delta (punctual) light, the
    /// probability mass 1 of its only point.
    pub pdf_area: f32,
    /// True for punctual lights: `pdf_area` is a mass, not a density.
    pub is_delta: bool,
}

/// The emission of one triangle light point: its radiance and whether the back face emits too.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleEmission {
    /// Emitted radiance of the front face (the material's emission at the point's uvs).
    pub le: Vec3,
    /// True when the material is double-sided, so that the back face emits `le` as well.
    pub double_sided: bool,
    /// The probability that a ray reaching the point stops there ([`LightSet::coverage`]):
    /// 1 without alpha. `le` already carries it for light sampling ([`LightSet::emission`]).
    pub coverage: f32,
}

impl TriangleEmission {
    /// Radiance `L_e(x → toward)` of a point with front normal `n`: `le` from the front face,
    /// from the back only when double-sided.
    #[inline]
    pub fn toward(&self, n: Vec3, toward: Vec3) -> Vec3 {
        if self.double_sided || n.dot(toward) > 0.0 {
            self.le
        } else {
            Vec3::ZERO
        }
    }
}

/// [`LightSet::li`] for a triangle light point whose emission is already known (for example
/// stored beside a presampled point): the same value, without a look-up in the light set.
#[inline]
pub fn li_triangle(point: &LightPoint, emission: &TriangleEmission, q: Vec3) -> Option<LightLi> {
    let to_light = point.p - q;
    let dist2 = to_light.length_squared();
    if !(dist2 > 0.0 && dist2.is_finite()) {
        return None;
    }
    let dist = dist2.sqrt();
    let wi = to_light / dist;
    if point.n.dot(wi) == 0.0 {
        return None;
    }
    let li = emission.toward(point.n, -wi);
    (li.max_element() > 0.0).then_some(LightLi { wi, dist, li })
}

/// Light arriving at a receiver `q` from a [`LightPoint`] (no visibility).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightLi {
    /// Unit direction from `q` toward the light point.
    pub wi: Vec3,
    /// Distance from `q` to the point (`f32::INFINITY` for directional lights and the
    /// environment).
    pub dist: f32,
    /// For area lights and the environment, the emitted radiance `L_e(x → q)`; for point and
    /// spot lights,
    /// `intensity · spot attenuation · range window / d²` (irradiance at a surface facing the
    /// light); for directional lights, their irradiance.
    pub li: Vec3,
}

/// A light point sampled for a receiver `q`, with its density in solid angle at `q`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightLiSample {
    /// The sampled point.
    pub point: LightPoint,
    /// Unit direction from `q` toward the point.
    pub wi: Vec3,
    /// Distance to the point (`f32::INFINITY` for directional lights and the environment); a
    /// shadow ray tests visibility up to it.
    pub dist: f32,
    /// Incident light as in [`LightLi::li`]; never all zero.
    pub li: Vec3,
    /// Solid-angle density at `q` given the light, `pdf_area · d² / |cos θ_x|` (the
    /// environment's own density); for a delta light, the probability mass 1.
    pub pdf_solid_angle: f32,
    /// True for punctual lights (no density; cannot be hit by BSDF sampling).
    pub is_delta: bool,
}

/// Marks a triangle that is not an emitter in [`LightSet`]'s per-mesh tables.
const NO_LIGHT: u32 = u32::MAX;

/// Every light of a scene in one index space (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct LightSet {
    /// Emissive world triangles, instance by instance, in triangle order within each.
    triangles: Vec<TriangleLight>,
    /// The scene's punctual lights, lights `triangles.len()..`.
    punctual: Vec<PunctualLight>,
    /// Per instance: the first light index of its emitters (`NO_LIGHT` when it has none) and
    /// its mesh.
    instance_base: Vec<(u32, u32)>,
    /// Per mesh, per triangle: rank among the mesh's emitters, or `NO_LIGHT` (empty for meshes
    /// without emitters).
    mesh_rank: Vec<Vec<u32>>,
    /// Radius of the sphere bounding the scene (for the power of directional lights and the
    /// environment).
    scene_radius: f32,
    /// How points are drawn on textured emitters.
    emitter_sampling: EmitterSampling,
    /// The cells of textured emitters (empty with [`EmitterSampling::Uniform`]).
    texel: texel::TexelTables,
    /// The environment, light `triangles.len() + punctual.len()` when set.
    environment: Option<Environment>,
}

/// The emitting triangles of `mesh` (materials in range and emissive, vertices in range,
/// non-zero object-space area).
fn emissive_triangles(scene: &Scene, mesh: &crate::scene::Mesh) -> Vec<u32> {
    let emits: Vec<bool> = scene.materials.iter().map(|m| m.is_emissive()).collect();
    if !emits.iter().any(|&e| e) {
        return Vec::new();
    }
    (0..mesh.indices.len() as u32)
        .into_par_iter()
        .filter(|&t| {
            let material = mesh.material_of_triangle.get(t as usize).copied();
            if !material.is_some_and(|m| emits.get(m as usize).copied().unwrap_or(false)) {
                return false;
            }
            object_vertices(mesh, t).is_some_and(|[a, b, c]| (b - a).cross(c - a) != Vec3::ZERO)
        })
        .collect()
}

/// Per mesh of `scene`: its emitting triangles ([`emissive_triangles`]), in rank order.
fn mesh_emitters(scene: &Scene) -> Vec<Vec<u32>> {
    scene
        .meshes
        .par_iter()
        .map(|mesh| emissive_triangles(scene, mesh))
        .collect()
}

/// The texel tables `sampling` needs for the emitters of `scene` (per mesh, in rank order).
fn texel_tables(
    scene: &Scene,
    mesh_emitters: &[Vec<u32>],
    sampling: EmitterSampling,
) -> texel::TexelTables {
    match sampling {
        EmitterSampling::Texel => texel::TexelTables::new(scene, mesh_emitters),
        EmitterSampling::Uniform => texel::TexelTables::default(),
    }
}

/// Object-space vertices of triangle `t` of `mesh`, when its indices are in range.
fn object_vertices(mesh: &crate::scene::Mesh, t: u32) -> Option<[Vec3; 3]> {
    let idx = mesh.indices.get(t as usize)?;
    Some([
        *mesh.positions.get(idx[0] as usize)?,
        *mesh.positions.get(idx[1] as usize)?,
        *mesh.positions.get(idx[2] as usize)?,
    ])
}

/// The per-vertex uvs of the set `material`'s emissive texture reads (zero when it has none or
/// the mesh lacks the set).
fn emission_uvs(scene: &Scene, mesh: &crate::scene::Mesh, t: u32) -> [Vec2; 3] {
    let material = mesh
        .material_of_triangle
        .get(t as usize)
        .and_then(|&m| scene.materials.get(m as usize));
    let Some(texture) = material.and_then(|m| m.emissive_texture.as_ref()) else {
        return [Vec2::ZERO; 3];
    };
    let set = if texture.tex_coord == 1 { 1 } else { 0 };
    match (&mesh.uvs[set], mesh.indices.get(t as usize)) {
        (Some(uvs), Some(idx)) => idx.map(|i| uvs.get(i as usize).copied().unwrap_or(Vec2::ZERO)),
        _ => [Vec2::ZERO; 3],
    }
}

impl LightSet {
    /// Gathers the lights of `scene`: every emissive triangle of every instance (placed in world
    /// space) and every punctual light.
    ///
    /// A triangle emits when its material's emissive factor is non-zero; triangles with zero
    /// object-space area, out-of-range indices or materials are skipped, as are instances whose
    /// mesh index is out of range or whose transform is singular or not finite. Textured
    /// emitters are sampled by texel ([`EmitterSampling::default`]).
    pub fn new(scene: &Scene) -> LightSet {
        Self::with_emitter_sampling(scene, EmitterSampling::default())
    }

    /// [`Self::new`] with textured emitters sampled as `sampling` says.
    pub fn with_emitter_sampling(scene: &Scene, sampling: EmitterSampling) -> LightSet {
        // Per mesh: its emitters, and each triangle's rank among them.
        let mesh_emitters = mesh_emitters(scene);
        let mesh_rank: Vec<Vec<u32>> = scene
            .meshes
            .par_iter()
            .zip(&mesh_emitters)
            .map(|(mesh, emitters)| {
                if emitters.is_empty() {
                    return Vec::new();
                }
                let mut rank = vec![NO_LIGHT; mesh.indices.len()];
                for (r, &t) in emitters.iter().enumerate() {
                    rank[t as usize] = r as u32;
                }
                rank
            })
            .collect();

        // Per instance: the first light index of its emitters.
        let usable = |inst: &crate::scene::Instance| -> Option<usize> {
            let det = inst.world_from_object.matrix3.determinant();
            let finite = inst.world_from_object.is_finite();
            let m = inst.mesh as usize;
            (finite && det != 0.0 && m < scene.meshes.len()).then_some(m)
        };
        let mut instance_base = Vec::with_capacity(scene.instances.len());
        let mut total = 0usize;
        for inst in &scene.instances {
            match usable(inst).map(|m| mesh_emitters[m].len()) {
                Some(n) if n > 0 => {
                    instance_base.push((total as u32, inst.mesh));
                    total += n;
                }
                _ => instance_base.push((NO_LIGHT, inst.mesh)),
            }
        }
        debug_assert!(total + scene.lights.len() < NO_LIGHT as usize);

        // The world triangles, instance by instance.
        let mut triangles = Vec::with_capacity(total);
        for (i, inst) in scene.instances.iter().enumerate() {
            if instance_base[i].0 == NO_LIGHT {
                continue;
            }
            let m = inst.mesh as usize;
            let mesh = &scene.meshes[m];
            let mirror = inst.world_from_object.matrix3.determinant() < 0.0;
            triangles.par_extend(mesh_emitters[m].par_iter().map(|&t| {
                // Emitters were checked to have vertices and a material in range.
                let object = object_vertices(mesh, t).unwrap_or([Vec3::ZERO; 3]);
                TriangleLight::from_object(
                    object,
                    &inst.world_from_object,
                    mirror,
                    emission_uvs(scene, mesh, t),
                    mesh.material_of_triangle[t as usize],
                    i as u32,
                    t,
                )
            }));
        }
        debug_assert_eq!(triangles.len(), total);

        let scene_radius = if scene
            .lights
            .iter()
            .any(|l| l.kind == PunctualKind::Directional)
        {
            let b = scene.bounds();
            if b.is_empty() {
                0.0
            } else {
                0.5 * b.diagonal()
            }
        } else {
            0.0
        };

        LightSet {
            triangles,
            punctual: scene.lights.clone(),
            instance_base,
            mesh_rank,
            scene_radius,
            emitter_sampling: sampling,
            texel: texel_tables(scene, &mesh_emitters, sampling),
            environment: None,
        }
    }

    /// How points are drawn on textured emitters.
    pub fn emitter_sampling(&self) -> EmitterSampling {
        self.emitter_sampling
    }

    /// Switches how points are drawn on the textured emitters of `scene`'s light set: only the
    /// texel tables are built (or dropped), and nothing when `sampling` is already the set's.
    /// Light samplers built before no longer match the set.
    pub fn set_emitter_sampling(&mut self, scene: &Scene, sampling: EmitterSampling) {
        if sampling != self.emitter_sampling {
            self.texel = texel_tables(scene, &mesh_emitters(scene), sampling);
            self.emitter_sampling = sampling;
        }
    }

    /// Sets (or with `None` removes) the environment light of `scene`'s light set; the other
    /// lights keep their indices. Light samplers built before no longer match the set.
    pub fn set_environment(&mut self, scene: &Scene, environment: Option<Environment>) {
        if environment.is_some() && self.scene_radius == 0.0 {
            let b = scene.bounds();
            self.scene_radius = if b.is_empty() {
                0.0
            } else {
                0.5 * b.diagonal()
            };
        }
        self.environment = environment;
    }

    /// The environment light, when set.
    pub fn environment(&self) -> Option<&Environment> {
        self.environment.as_ref()
    }

    /// The environment's light index, when one is set (the last index).
    pub fn environment_light(&self) -> Option<u32> {
        self.environment
            .as_ref()
            .map(|_| (self.triangles.len() + self.punctual.len()) as u32)
    }

    /// The environment's light point in the world direction `w` (unit), for a ray that escapes
    /// along `w`; `None` without an environment.
    pub fn environment_point(&self, w: Vec3) -> Option<LightPoint> {
        let env = self.environment.as_ref()?;
        Some(LightPoint {
            light: self.environment_light()?,
            bary: env.uv_of(w),
            p: w,
            n: -w,
        })
    }

    /// True for lights at infinity: directional lights and the environment.
    pub fn is_distant(&self, light: u32) -> bool {
        Some(light) == self.environment_light()
            || self
                .punctual(light)
                .is_some_and(|p| p.kind == PunctualKind::Directional)
    }

    /// Number of lights.
    pub fn len(&self) -> usize {
        self.triangles.len() + self.punctual.len() + usize::from(self.environment.is_some())
    }

    /// True when the scene has no lights.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of triangle lights (they are lights `0..triangle_count()`).
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// All triangle lights, in light index order.
    pub fn triangles(&self) -> &[TriangleLight] {
        &self.triangles
    }

    /// The triangle light `light`, if it is one.
    pub fn triangle(&self, light: u32) -> Option<&TriangleLight> {
        self.triangles.get(light as usize)
    }

    /// The punctual light `light`, if it is one.
    pub fn punctual(&self, light: u32) -> Option<&PunctualLight> {
        (light as usize)
            .checked_sub(self.triangles.len())
            .and_then(|i| self.punctual.get(i))
    }

    /// True when `light` is a punctual (delta) light.
    pub fn is_delta(&self, light: u32) -> bool {
        self.punctual(light).is_some()
    }

    /// The light index of the emissive world triangle `prim` of instance `instance` (Embree's
    /// instance and primitive ids of a hit), or `None` when that triangle does not emit. O(1).
    pub fn light_of_hit(&self, instance: u32, prim: u32) -> Option<u32> {
        let &(base, mesh) = self.instance_base.get(instance as usize)?;
        if base == NO_LIGHT {
            return None;
        }
        let rank = *self.mesh_rank.get(mesh as usize)?.get(prim as usize)?;
        (rank != NO_LIGHT).then(|| base + rank)
    }

    /// The mesh and emitter rank of triangle light `light` when some emitter is textured (the
    /// key of its texel table).
    #[inline]
    fn texel_key(&self, light: u32) -> Option<(u32, u32)> {
        if self.texel.is_empty() {
            return None;
        }
        let tri = self.triangle(light)?;
        let &(base, mesh) = self.instance_base.get(tri.instance as usize)?;
        Some((mesh, light.checked_sub(base)?))
    }

    /// Samples a point on `light` from `u` in [0, 1)²: on a triangle uniformly by area, or by
    /// texel on a textured emitter with more than one cell ([`texel`]); for a punctual light,
    /// its only point (mass 1, `is_delta`); for the environment, a direction by its map's
    /// luminance (a solid-angle density). `None` for an index out of range, a triangle of zero
    /// area or a black environment.
    pub fn sample_point(&self, light: u32, u: Vec2) -> Option<LightPointSample> {
        if Some(light) == self.environment_light() {
            let s = self.environment.as_ref()?.sample_direction(u)?;
            return Some(LightPointSample {
                point: LightPoint {
                    light,
                    bary: s.uv,
                    p: s.wi,
                    n: -s.wi,
                },
                pdf_area: s.pdf_solid_angle,
                is_delta: false,
            });
        }
        if let Some(tri) = self.triangle(light) {
            if tri.area <= 0.0 {
                return None;
            }
            let by_texel = self
                .texel_key(light)
                .and_then(|(mesh, rank)| self.texel.sample_bary(mesh, rank, u));
            let bary = by_texel.unwrap_or_else(|| {
                let b = sample_uniform_triangle(u);
                Vec2::new(b.y, b.z)
            });
            let point = LightPoint {
                light,
                bary,
                p: tri.position(bary),
                n: tri.n,
            };
            return Some(LightPointSample {
                point,
                pdf_area: self.pdf_area(&point),
                is_delta: false,
            });
        }
        let punctual = self.punctual(light)?;
        Some(LightPointSample {
            point: punctual_point(light, punctual),
            pdf_area: 1.0,
            is_delta: true,
        })
    }

    /// Density of [`Self::sample_point`] at `point`, in its light's own measure: 1/area for
    /// triangles sampled uniformly (0 for a zero-area one), `P(cell) · n² / area` for one
    /// sampled by texel (its light and barycentrics), the mass 1 for punctual lights, the
    /// solid-angle density of the direction `point.p` for the environment, 0 for an index out of
    /// range.
    pub fn pdf_area(&self, point: &LightPoint) -> f32 {
        let light = point.light;
        if Some(light) == self.environment_light() {
            return self
                .environment
                .as_ref()
                .map_or(0.0, |e| e.pdf_direction(point.p));
        }
        match self.triangle(light) {
            Some(tri) if tri.area > 0.0 => {
                let uniform = pdf_uniform_triangle(tri.area);
                match self
                    .texel_key(light)
                    .and_then(|(mesh, rank)| self.texel.pdf_relative(mesh, rank, point.bary))
                {
                    Some(relative) => relative * uniform,
                    None => uniform,
                }
            }
            Some(_) => 0.0,
            None => {
                if self.is_delta(light) {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }

    /// The light point of triangle light `light` at barycentrics `bary` (for example a ray hit
    /// found by [`Self::light_of_hit`]), or `None` when `light` is not a triangle light.
    pub fn triangle_point(&self, light: u32, bary: Vec2) -> Option<LightPoint> {
        let tri = self.triangle(light)?;
        Some(LightPoint {
            light,
            bary,
            p: tri.position(bary),
            n: tri.n,
        })
    }

    /// Emitted radiance `L_e(x → toward)` seen by a ray that hit the triangle light point
    /// `point` (and so passed its alpha test), toward the direction `toward` (any length): the
    /// material's emission at the interpolated uvs, from the front face only unless the material
    /// is double-sided. For the environment, the radiance arriving from the direction
    /// `point.p`. Zero for punctual lights (a delta light has no radiance; see [`Self::li`]) and
    /// for indices out of range.
    pub fn radiance(&self, scene: &Scene, point: &LightPoint, toward: Vec3) -> Vec3 {
        if Some(point.light) == self.environment_light() {
            return self
                .environment
                .as_ref()
                .map_or(Vec3::ZERO, |e| e.radiance(point.p));
        }
        self.surface_emission(scene, point)
            .map_or(Vec3::ZERO, |e| e.toward(point.n, toward))
    }

    /// The emission of the triangle light point `point` for light sampling, before the choice
    /// of a side (see [`TriangleEmission::toward`]): [`Self::radiance`]'s emission times the
    /// point's [`Self::coverage`], so that a sampled point of an emitter with alpha counts with
    /// the probability that a ray would meet it (0 on a MASK cut-out, the opacity on BLEND;
    /// docs/restir.md §14). `None` for punctual lights and indices out of range.
    pub fn emission(&self, scene: &Scene, point: &LightPoint) -> Option<TriangleEmission> {
        let mut e = self.surface_emission(scene, point)?;
        e.coverage = self.coverage(scene, point);
        if e.le != Vec3::ZERO {
            e.le *= e.coverage;
        }
        Some(e)
    }

    /// The emission a ray that hits `point` sees (no alpha weighting: `coverage` 1).
    fn surface_emission(&self, scene: &Scene, point: &LightPoint) -> Option<TriangleEmission> {
        let tri = self.triangle(point.light)?;
        let material = scene.materials.get(tri.material as usize)?;
        let uv = tri.uv_at(point.bary);
        Some(TriangleEmission {
            le: material.emission(&scene.textures, &[uv, uv]),
            double_sided: material.double_sided,
            coverage: 1.0,
        })
    }

    /// The probability that a ray reaching the triangle light point `point` is stopped there
    /// (the material's [`crate::materials::Material::coverage`] at the point's uvs): 1 without
    /// alpha, and for punctual lights and indices out of range.
    pub fn coverage(&self, scene: &Scene, point: &LightPoint) -> f32 {
        let Some(tri) = self.triangle(point.light) else {
            return 1.0;
        };
        let Some(material) = scene.materials.get(tri.material as usize) else {
            return 1.0;
        };
        if !material.alpha_mode.has_alpha() {
            return 1.0;
        }
        let Some(mesh) = scene
            .instances
            .get(tri.instance as usize)
            .and_then(|i| scene.meshes.get(i.mesh as usize))
        else {
            return 1.0;
        };
        let uvs = crate::world::interpolate_uvs(mesh, tri.prim, point.bary);
        material.coverage(&scene.textures, &uvs)
    }

    /// Light arriving at the receiver `q` from `point` (unshadowed): for triangles the radiance
    /// `L_e(x → q)`, for punctual lights the falloff-weighted intensity over d² or the
    /// directional irradiance, for the environment its radiance from the direction `point.p`
    /// (the same at every `q`). `None` when `q` coincides with the point (or, for triangles,
    /// lies in its plane) or nothing arrives (back of a one-sided emitter, outside a spot cone,
    /// beyond a range, a black texel).
    pub fn li(&self, scene: &Scene, point: &LightPoint, q: Vec3) -> Option<LightLi> {
        if self.triangle(point.light).is_some() {
            return li_triangle(point, &self.emission(scene, point)?, q);
        }
        if Some(point.light) == self.environment_light() {
            let li = self.environment.as_ref()?.radiance(point.p);
            return (li.max_element() > 0.0).then_some(LightLi {
                wi: point.p,
                dist: f32::INFINITY,
                li,
            });
        }
        let (wi, dist, li) = punctual::incident(self.punctual(point.light)?, q)?;
        (li.max_element() > 0.0).then_some(LightLi { wi, dist, li })
    }

    /// Samples a point on `light` as seen from the receiver `q` (see [`LightLiSample`]): for
    /// triangles, by [`Self::sample_point`] and converted to solid angle at `q`; for punctual
    /// lights, their point with mass 1; for the environment, a direction with its solid-angle
    /// density.
    ///
    /// `None` when nothing arrives at `q` from the sampled point (see [`Self::li`]). A caller
    /// doing RIS counts such a draw as a candidate of weight 0.
    pub fn sample_li(&self, scene: &Scene, light: u32, q: Vec3, u: Vec2) -> Option<LightLiSample> {
        let sample = self.sample_point(light, u)?;
        let li = self.li(scene, &sample.point, q)?;
        let pdf_solid_angle = if sample.is_delta || Some(light) == self.environment_light() {
            sample.pdf_area
        } else {
            area_to_solid_angle(sample.pdf_area, &sample.point, q)
        };
        if !(pdf_solid_angle > 0.0 && pdf_solid_angle.is_finite()) {
            return None;
        }
        Some(LightLiSample {
            point: sample.point,
            wi: li.wi,
            dist: li.dist,
            li: li.li,
            pdf_solid_angle,
            is_delta: sample.is_delta,
        })
    }

    /// Solid-angle density at `q` with which [`Self::sample_li`] produces `point` of `light`
    /// (for MIS against BSDF sampling): `pdf_area · d² / |cos θ_x|`; the environment's density
    /// of the direction `point.p`. 0 for punctual lights (BSDF sampling cannot find them), and
    /// +∞ when `q` lies in the triangle's plane.
    pub fn pdf_li_solid_angle(&self, light: u32, q: Vec3, point: &LightPoint) -> f32 {
        if Some(light) == self.environment_light() {
            return self.pdf_area(point);
        }
        if self.triangle(light).is_none() {
            return 0.0;
        }
        area_to_solid_angle(self.pdf_area(point), point, q)
    }

    /// Power estimate of `light` (the quantity [`PowerLightSampler`] samples by):
    /// - triangles: area · luminance(average emission) · (2 if double-sided); without an
    ///   emissive texture the average emission is the factor; with one it is the mean over the
    ///   triangle of the emission (coverage included) by quadrature, at least
    ///   [`texel::POWER_FLOOR`] times the texture's mean ([`texel`]); with
    ///   [`EmitterSampling::Uniform`] it is the factor times the mean of the texture's decoded
    ///   texels;
    /// - point lights: luminance(I) · 4π; spot lights: luminance(I) times the falloff-weighted
    ///   solid angle of the cone ([`spot_solid_angle`]); the range window is ignored;
    /// - directional lights: luminance(E) · π r², r the radius of the sphere bounding the scene;
    /// - the environment: π r² ∫ luminance(L) dω ([`Environment::power`]).
    ///
    /// Averages the emissive texture on every call; use [`Self::powers`] for all lights.
    pub fn power(&self, scene: &Scene, light: u32) -> f32 {
        if Some(light) == self.environment_light() {
            return self.environment_power();
        }
        if let Some(tri) = self.triangle(light) {
            return scene.materials.get(tri.material as usize).map_or(0.0, |m| {
                let sides = if m.double_sided { 2.0 } else { 1.0 };
                match self.texel_mean(light) {
                    Some(mean) => tri.area * mean * sides,
                    None => tri.area * luminance(m.average_emission(&scene.textures)) * sides,
                }
            });
        }
        self.punctual(light)
            .map_or(0.0, |l| punctual::power(l, self.scene_radius))
    }

    /// [`Self::power`] of every light, in light index order (each material's average emission
    /// is computed once).
    pub fn powers(&self, scene: &Scene) -> Vec<f32> {
        let radiance_power: Vec<f32> = scene
            .materials
            .par_iter()
            .map(|m| {
                let sides = if m.double_sided { 2.0 } else { 1.0 };
                luminance(m.average_emission(&scene.textures)) * sides
            })
            .collect();
        let mut powers: Vec<f32> = self
            .triangles
            .par_iter()
            .enumerate()
            .map(|(l, t)| match self.texel_mean(l as u32) {
                Some(mean) => {
                    let double_sided = scene
                        .materials
                        .get(t.material as usize)
                        .is_some_and(|m| m.double_sided);
                    t.area * mean * if double_sided { 2.0 } else { 1.0 }
                }
                None => {
                    t.area
                        * radiance_power
                            .get(t.material as usize)
                            .copied()
                            .unwrap_or(0.0)
                }
            })
            .collect();
        powers.extend(
            self.punctual
                .iter()
                .map(|l| punctual::power(l, self.scene_radius)),
        );
        if self.environment.is_some() {
            powers.push(self.environment_power());
        }
        powers
    }

    /// [`Environment::power`] for this scene's radius (0 without an environment).
    fn environment_power(&self) -> f32 {
        self.environment
            .as_ref()
            .map_or(0.0, |e| e.power(self.scene_radius))
    }
}

impl LightSet {
    /// The mean emitted luminance of textured triangle light `light` from its texel table.
    fn texel_mean(&self, light: u32) -> Option<f32> {
        let (mesh, rank) = self.texel_key(light)?;
        self.texel.mean(mesh, rank)
    }

    /// What texel sampling holds: textured emitters with more than one cell (per mesh
    /// triangle: instances share them), their cells, and the bytes of all texel tables.
    pub fn texel_stats(&self) -> TexelStats {
        let (emitters, cells) = self.texel.tabled();
        TexelStats {
            emitters,
            cells,
            bytes: self.texel.bytes(),
        }
    }
}

/// See [`LightSet::texel_stats`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TexelStats {
    /// Mesh triangles with a cell table (more than one cell).
    pub emitters: usize,
    /// Cells of all tables.
    pub cells: usize,
    /// Bytes of the texel tables (CDFs, per-emitter records and the rank index).
    pub bytes: usize,
}

/// The only point of a punctual light (see [`LightPoint`] for what `p` and `n` hold).
fn punctual_point(light: u32, punctual: &PunctualLight) -> LightPoint {
    let p = match punctual.kind {
        PunctualKind::Directional => -punctual.direction,
        PunctualKind::Point | PunctualKind::Spot { .. } => punctual.position,
    };
    LightPoint {
        light,
        bary: Vec2::ZERO,
        p,
        n: punctual.direction,
    }
}

/// Converts an area density at the light point `point` to solid angle at `q`:
/// `pdf_area · d² / |cos θ_x|` (+∞ when `q` is in the point's tangent plane or on it; 0 for a zero density).
fn area_to_solid_angle(pdf_area: f32, point: &LightPoint, q: Vec3) -> f32 {
    if pdf_area == 0.0 {
        return 0.0;
    }
    let to_light = point.p - q;
    let dist2 = to_light.length_squared();
    let cos_x = point.n.dot(to_light).abs() / dist2.sqrt();
    let transversal = cos_x > 0.0;
    if !transversal {
        return f32::INFINITY;
    }
    pdf_area * dist2 / cos_x
}

#[cfg(test)]
mod tests;
