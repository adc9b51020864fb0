//! The world: a loaded [`Scene`] made ready to render — its Embree acceleration structure, its
//! lights, and the per-instance data needed to turn a ray hit into a shading point.

use std::sync::Arc;

use glam::{Mat3, Vec2, Vec3, Vec4};

use crate::embree::{self, CandidateHit, Device, Hit, HitFilter, Ray, SceneBuilder, TraceScene};
use crate::lights::{EmitterSampling, Environment, LightPoint, LightSet};
use crate::scene::{Mesh, Scene};

/// Errors preparing a scene for rendering.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// Embree refused the geometry.
    #[error("building the ray-tracing structure: {0}")]
    Embree(#[from] embree::EmbreeError),
}

/// Per-instance transforms for shading.
#[derive(Clone, Debug)]
struct InstanceFrame {
    /// Inverse transpose of the linear part: object-space normals to world space.
    normal_from_object: Mat3,
    /// The linear part: object-space tangents to world space.
    linear: Mat3,
}

/// A shading point: where a ray hit a surface, in world space.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceInteraction {
    /// Hit position.
    pub p: Vec3,
    /// Unit geometric normal of the triangle's front face (glTF winding, transform determinant
    /// taken into account).
    pub ng: Vec3,
    /// Unit shading normal (interpolated, normal-mapped), on the same side as `ng`.
    pub ns: Vec3,
    /// Texture coordinates `TEXCOORD_0`, `TEXCOORD_1` (zero when absent).
    pub uvs: [Vec2; 2],
    /// Barycentrics (u, v) of vertices 1 and 2.
    pub bary: Vec2,
    /// Material index.
    pub material: u32,
    /// Instance index.
    pub instance: u32,
    /// Triangle index within the instanced mesh.
    pub prim: u32,
}

impl SurfaceInteraction {
    /// `ns` and `ng` flipped to the side of the unit direction `wo` (the side the viewer is on).
    pub fn facing(&self, wo: Vec3) -> (Vec3, Vec3) {
        if self.ng.dot(wo) < 0.0 {
            (-self.ns, -self.ng)
        } else {
            (self.ns, self.ng)
        }
    }

    /// True when `w` leaves the front face.
    pub fn is_front(&self, w: Vec3) -> bool {
        self.ng.dot(w) > 0.0
    }

    /// A ray origin nudged off the surface to the side `dir` points to, so that a ray leaving
    /// here does not hit its own triangle.
    pub fn spawn_origin(&self, dir: Vec3) -> Vec3 {
        offset_origin(self.p, self.ng, dir)
    }
}

/// Moves `p` off its surface (normal `n`) towards the side `dir` points to by a distance that
/// grows with the magnitude of the coordinates (float spacing), see pbrt's `OffsetRayOrigin`.
pub fn offset_origin(p: Vec3, n: Vec3, dir: Vec3) -> Vec3 {
    let eps = 1e-4 * (1.0 + p.abs().max_element());
    if n.dot(dir) >= 0.0 {
        p + n * eps
    } else {
        p - n * eps
    }
}

/// The alpha test of one mesh (docs/restir.md §14): a hit is kept when the hit's random number
/// falls below its material's coverage there, so MASK cut-outs are exact and BLEND surfaces
/// stop a ray with probability equal to their opacity. Holds the scene it reads from.
struct AlphaFilter {
    scene: Arc<Scene>,
    mesh: usize,
}

impl HitFilter for AlphaFilter {
    fn is_opaque(&self, hit: &CandidateHit) -> bool {
        let Some(mesh) = self.scene.meshes.get(self.mesh) else {
            return true;
        };
        let Some(material) = mesh
            .material_of_triangle
            .get(hit.prim as usize)
            .and_then(|&m| self.scene.materials.get(m as usize))
        else {
            return true;
        };
        if !material.alpha_mode.has_alpha() {
            return true;
        }
        let uvs = interpolate_uvs(mesh, hit.prim, Vec2::new(hit.u, hit.v));
        let coverage = material.coverage(&self.scene.textures, &uvs);
        if hit.covered_only {
            coverage >= 1.0
        } else {
            hit.u_random < coverage
        }
    }
}

/// The texture coordinates `TEXCOORD_0`, `TEXCOORD_1` of triangle `prim` of `mesh` at
/// barycentrics `bary = (b1, b2)` (zero for a set the mesh lacks or an index out of range).
pub fn interpolate_uvs(mesh: &Mesh, prim: u32, bary: Vec2) -> [Vec2; 2] {
    let mut uvs = [Vec2::ZERO; 2];
    let Some(&[i0, i1, i2]) = mesh.indices.get(prim as usize) else {
        return uvs;
    };
    let b0 = 1.0 - bary.x - bary.y;
    for (set, uv) in mesh.uvs.iter().zip(uvs.iter_mut()) {
        if let Some(t) = set {
            let at = |i: u32| t.get(i as usize).copied().unwrap_or(Vec2::ZERO);
            *uv = at(i0) * b0 + at(i1) * bary.x + at(i2) * bary.y;
        }
    }
    uvs
}

/// The most triangles that placing every instance of one mesh in world space may copy: up to
/// this, a mesh is placed in the top-level acceleration structure once per instance instead of
/// being instanced (one structure over the world instead of one per instance, which rays cross
/// faster); beyond it, only a mesh used once is.
const PLACED_TRIANGLES: usize = 1 << 16;

/// Whether the instances of `mesh` (`uses` of them) are placed in world space rather than
/// instanced ([`PLACED_TRIANGLES`]).
fn placed_in_world(mesh: &Mesh, uses: usize) -> bool {
    uses == 1 || mesh.indices.len().saturating_mul(uses) <= PLACED_TRIANGLES
}

/// True when some triangle of `mesh` has a material whose entry in `alpha` (one per material:
/// has an alpha mode) is set: its hits need the alpha test.
fn mesh_has_alpha(alpha: &[bool], mesh: &Mesh) -> bool {
    mesh.material_of_triangle
        .iter()
        .any(|&m| alpha.get(m as usize).copied().unwrap_or(false))
}

/// A scene made ready to render.
pub struct World {
    /// The scene as loaded (shared with the alpha tests Embree calls).
    pub scene: Arc<Scene>,
    /// Emissive triangles, punctual lights and the environment.
    pub lights: LightSet,
    /// The acceleration structure.
    trace: TraceScene,
    frames: Vec<InstanceFrame>,
    embree_version: String,
}

impl World {
    /// Builds the acceleration structure (each mesh once, instanced, or placed in world space
    /// when [`placed_in_world`]; meshes with alpha materials get the alpha test) and the light
    /// set.
    pub fn new(scene: Scene) -> Result<World, WorldError> {
        let scene = Arc::new(scene);
        let device = Device::new()?;
        let embree_version = device.version();
        let mut builder = SceneBuilder::new(&device)?;
        let alpha: Vec<bool> = scene
            .materials
            .iter()
            .map(|m| m.alpha_mode.has_alpha())
            .collect();
        let any_alpha = alpha.iter().any(|&a| a);
        let mut uses = vec![0usize; scene.meshes.len()];
        for inst in &scene.instances {
            uses[inst.mesh as usize] += 1;
        }
        let filter_of = |index: usize| -> Option<Box<dyn HitFilter>> {
            (any_alpha && mesh_has_alpha(&alpha, &scene.meshes[index])).then(
                || -> Box<dyn HitFilter> {
                    Box::new(AlphaFilter {
                        scene: Arc::clone(&scene),
                        mesh: index,
                    })
                },
            )
        };
        let mut ids = Vec::with_capacity(scene.meshes.len());
        for (index, mesh) in scene.meshes.iter().enumerate() {
            ids.push(if placed_in_world(mesh, uses[index]) {
                None
            } else {
                Some(builder.add_mesh(&mesh.positions, &mesh.indices, filter_of(index))?)
            });
        }
        let mut frames = Vec::with_capacity(scene.instances.len());
        for inst in &scene.instances {
            let mesh = &scene.meshes[inst.mesh as usize];
            match ids[inst.mesh as usize] {
                Some(id) => builder.add_instance(id, &inst.world_from_object)?,
                None => {
                    let world: Vec<Vec3> = mesh
                        .positions
                        .iter()
                        .map(|&p| inst.world_from_object.transform_point3(p))
                        .collect();
                    builder.add_placed_mesh(&world, &mesh.indices, filter_of(inst.mesh as usize))?
                }
            };
            let linear = Mat3::from(inst.world_from_object.matrix3);
            frames.push(InstanceFrame {
                normal_from_object: linear.inverse().transpose(),
                linear,
            });
        }
        let trace = builder.commit()?;
        let lights = LightSet::new(&scene);
        Ok(World {
            scene,
            lights,
            trace,
            frames,
            embree_version,
        })
    }

    /// Sets (or with `None` removes) the environment light, without rebuilding the acceleration
    /// structure or the other lights: only the light set's environment changes (it is the last
    /// light index). Integrators and light samplers are built afresh for the new light set.
    pub fn set_environment(&mut self, environment: Option<Environment>) {
        self.lights.set_environment(&self.scene, environment);
    }

    /// Switches how points are drawn on textured emitters ([`LightSet::set_emitter_sampling`]:
    /// only their texel tables change, and nothing when `sampling` is already the world's).
    /// Integrators and light samplers are built afresh for the new light set.
    pub fn set_emitter_sampling(&mut self, sampling: EmitterSampling) {
        self.lights.set_emitter_sampling(&self.scene, sampling);
    }

    /// The Embree version traced with.
    pub fn embree_version(&self) -> &str {
        &self.embree_version
    }

    /// Closest hit along a ray.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.trace.intersect(ray)
    }

    /// Closest hit along a ray on a surface of full alpha coverage: partly transparent (BLEND)
    /// surfaces are passed, as are MASK cut-outs (docs/restir.md §14, ReSTIR DI's BSDF
    /// candidates).
    #[inline]
    pub fn intersect_covered(&self, ray: &Ray) -> Option<Hit> {
        self.trace.intersect_covered(ray)
    }

    /// True when something blocks the segment.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        self.trace.occluded(ray)
    }

    /// True when nothing blocks the straight segment between the surface points `a` (normal
    /// `na`) and `b` (normal `nb`); both ends are nudged off their surfaces.
    pub fn visible(&self, a: Vec3, na: Vec3, b: Vec3, nb: Vec3) -> bool {
        let oa = offset_origin(a, na, b - a);
        let ob = offset_origin(b, nb, a - b);
        let d = ob - oa;
        !self.trace.occluded(&Ray {
            origin: oa,
            dir: d,
            tnear: 0.0,
            tfar: 1.0,
        })
    }

    /// True when nothing blocks the light point `point` (direction `wi`, distance `dist` from
    /// the surface point `p` with geometric normal `ng`, as a light sample reports them):
    /// triangle points are nudged off both surfaces, punctual lights are reached exactly and
    /// directional lights at infinity.
    pub fn light_visible(
        &self,
        p: Vec3,
        ng: Vec3,
        point: &LightPoint,
        wi: Vec3,
        dist: f32,
    ) -> bool {
        if !dist.is_finite() {
            return !self
                .trace
                .occluded(&Ray::new(offset_origin(p, ng, wi), wi, f32::INFINITY));
        }
        if self.lights.is_delta(point.light) {
            let o = offset_origin(p, ng, wi);
            return !self.trace.occluded(&Ray {
                origin: o,
                dir: point.p - o,
                tnear: 0.0,
                tfar: 1.0 - 1e-4,
            });
        }
        self.visible(p, ng, point.p, point.n)
    }

    /// The shading point of `hit`.
    pub fn surface(&self, ray: &Ray, hit: &Hit) -> SurfaceInteraction {
        let inst = &self.scene.instances[hit.instance as usize];
        let frame = &self.frames[hit.instance as usize];
        let mesh = &self.scene.meshes[inst.mesh as usize];
        let [i0, i1, i2] = mesh.indices[hit.prim as usize].map(|i| i as usize);
        let (b1, b2) = (hit.u, hit.v);
        let b0 = 1.0 - b1 - b2;
        let (p0, p1, p2) = (mesh.positions[i0], mesh.positions[i1], mesh.positions[i2]);
        let p = ray.origin + ray.dir * hit.t;
        let ng_obj = (p1 - p0).cross(p2 - p0);
        let ng = (frame.normal_from_object * ng_obj).normalize_or(Vec3::Z);
        let uvs = interpolate_uvs(mesh, hit.prim, Vec2::new(b1, b2));
        let mut ns = match &mesh.normals {
            Some(n) => {
                (frame.normal_from_object * (n[i0] * b0 + n[i1] * b1 + n[i2] * b2)).normalize_or(ng)
            }
            None => ng,
        };
        let material = mesh.material_of_triangle[hit.prim as usize];
        let mat = &self.scene.materials[material as usize];
        if mat.normal_texture.is_some() {
            let tangent = match &mesh.tangents {
                Some(t) => {
                    let t4 = t[i0] * b0 + t[i1] * b1 + t[i2] * b2;
                    let w = if t[i0].w < 0.0 { -1.0 } else { 1.0 };
                    (frame.linear * t4.truncate()).extend(w)
                }
                None => uv_tangent(
                    [p0, p1, p2].map(|q| frame.linear * q),
                    mesh.uvs[0]
                        .as_ref()
                        .map(|t| [t[i0], t[i1], t[i2]])
                        .unwrap_or([Vec2::ZERO; 3]),
                    ns,
                ),
            };
            ns = mat.perturb_normal(&self.scene.textures, &uvs, ns, tangent);
        }
        if ns.dot(ng) < 0.0 {
            ns = -ns;
        }
        SurfaceInteraction {
            p,
            ng,
            ns,
            uvs,
            bary: Vec2::new(b1, b2),
            material,
            instance: hit.instance,
            prim: hit.prim,
        }
    }
}

/// A tangent (w = bitangent sign) from the triangle's uv parameterisation, orthogonalised
/// against `n`; any tangent perpendicular to `n` when the uvs are degenerate.
fn uv_tangent(p: [Vec3; 3], uv: [Vec2; 3], n: Vec3) -> Vec4 {
    let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
    let (d1, d2) = (uv[1] - uv[0], uv[2] - uv[0]);
    let det = d1.x * d2.y - d2.x * d1.y;
    if det.abs() > 1e-12 {
        let r = 1.0 / det;
        let t = (e1 * d2.y - e2 * d1.y) * r;
        let b = (e2 * d1.x - e1 * d2.x) * r;
        let t_ortho = (t - n * n.dot(t)).normalize_or_zero();
        if t_ortho != Vec3::ZERO {
            let w = if n.cross(t_ortho).dot(b) < 0.0 {
                -1.0
            } else {
                1.0
            };
            return t_ortho.extend(w);
        }
    }
    n.any_orthonormal_vector().extend(1.0)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::materials::{AlphaMode, Material, Texture, TextureRef};
    use crate::sampling::Rng;
    use crate::scene::Instance;

    /// Appends the quad `corner, corner+a, corner+a+b, corner+b` (front face along a×b) with uvs
    /// (0,0), (1,0), (1,1), (0,1) at those corners: u runs along `a`, v along `b`.
    pub(crate) fn uv_quad(mesh: &mut Mesh, corner: Vec3, a: Vec3, b: Vec3, material: u32) {
        let base = mesh.positions.len() as u32;
        mesh.positions
            .extend([corner, corner + a, corner + a + b, corner + b]);
        mesh.uvs[0].get_or_insert_with(Vec::new).extend([
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ]);
        mesh.indices
            .extend([[base, base + 1, base + 2], [base, base + 2, base + 3]]);
        mesh.material_of_triangle.extend([material, material]);
    }

    /// A scene of one instance of `mesh` with `materials` and `textures`.
    pub(crate) fn scene_of(mesh: Mesh, materials: Vec<Material>, textures: Vec<Texture>) -> Scene {
        Scene {
            meshes: vec![mesh],
            instances: vec![Instance {
                mesh: 0,
                world_from_object: glam::Affine3A::IDENTITY,
                name: "i".into(),
            }],
            materials,
            textures,
            ..Scene::default()
        }
    }

    /// A material with opacity `alpha` (base colour factor) and the given mode.
    pub(crate) fn alpha_material(alpha: f32, alpha_mode: AlphaMode) -> Material {
        Material {
            base_color: Vec4::new(0.5, 0.5, 0.5, alpha),
            alpha_mode,
            ..Material::default()
        }
    }

    /// A `w × h` texture, nearest-filtered, whose texel (x, y) has alpha `alpha(x, y)`.
    pub(crate) fn alpha_texture(w: u32, h: u32, alpha: impl Fn(u32, u32) -> f32) -> Texture {
        let texels = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| Vec4::new(1.0, 1.0, 1.0, alpha(x, y)))
            .collect();
        let mut t = Texture::new("alpha", w, h, texels).expect("texture");
        t.nearest = true;
        t
    }

    /// Fraction of `n` segments from random points at z = 1 to random points at z = -1 (both
    /// over the unit square around the origin) that `passes` lets through, for a quad stack
    /// around z = 0.
    fn transmission(world: &World, n: u32, passes: impl Fn(&World, &Ray) -> bool) -> f64 {
        let mut rng = Rng::new(17, 3);
        let mut through = 0u32;
        for _ in 0..n {
            let a = (rng.next_vec2() - Vec2::splat(0.5)).extend(1.0);
            let b = (rng.next_vec2() - Vec2::splat(0.5)).extend(-1.0);
            let ray = Ray {
                origin: a,
                dir: b - a,
                tnear: 0.0,
                tfar: 1.0,
            };
            if passes(world, &ray) {
                through += 1;
            }
        }
        f64::from(through) / f64::from(n)
    }

    /// True when the measured fraction `p` of `n` trials is within 4 binomial standard errors
    /// of `expected` (two-sided, α ≈ 6e-5).
    fn within_4_se(p: f64, expected: f64, n: u32) -> bool {
        let se = (expected * (1.0 - expected) / f64::from(n)).sqrt();
        (p - expected).abs() < 4.0 * se
    }

    /// A stack of BLEND quads of the given opacities at z = 0, -0.1, -0.2, ... (each bigger
    /// than the rays' footprint).
    fn blend_stack(alphas: &[f32]) -> World {
        let mut mesh = Mesh::default();
        let mut materials = Vec::new();
        for (i, &a) in alphas.iter().enumerate() {
            let z = -0.1 * i as f32;
            uv_quad(
                &mut mesh,
                Vec3::new(-1.0, -1.0, z),
                Vec3::X * 2.0,
                Vec3::Y * 2.0,
                i as u32,
            );
            materials.push(alpha_material(a, AlphaMode::Blend));
        }
        World::new(scene_of(mesh, materials, Vec::new())).expect("world")
    }

    /// A mesh too large to place (two uses of 51,200 triangles, above [`PLACED_TRIANGLES`])
    /// stays instanced beside a placed one: rays aimed at known points of each of the three
    /// instances (translated, rotated and scaled, and the placed mesh) hit that instance, the
    /// triangle under the point, and report the world position, normal and material; an
    /// occlusion ray stops at the instanced mesh too.
    #[test]
    fn large_instanced_meshes_and_placed_ones_hit_where_they_are() {
        use glam::{Affine3A, Quat};
        // A unit square at z = 0 of n × n cells, two triangles each, material 0.
        let n = 160u32;
        let mut grid = Mesh::default();
        for j in 0..=n {
            for i in 0..=n {
                grid.positions
                    .push(Vec3::new(i as f32 / n as f32, j as f32 / n as f32, 0.0));
            }
        }
        for j in 0..n {
            for i in 0..n {
                let v = j * (n + 1) + i;
                grid.indices
                    .extend([[v, v + 1, v + n + 2], [v, v + n + 2, v + n + 1]]);
                grid.material_of_triangle.extend([0, 0]);
            }
        }
        let mut small = Mesh::default();
        uv_quad(&mut small, Vec3::ZERO, Vec3::X, Vec3::Y, 1);
        assert!(!placed_in_world(&grid, 2) && placed_in_world(&small, 1));
        let transforms = [
            Affine3A::from_translation(Vec3::new(-3.0, 0.0, 0.0)),
            Affine3A::from_scale_rotation_translation(
                Vec3::splat(2.0),
                Quat::from_rotation_x(0.3),
                Vec3::new(2.0, 0.5, -1.0),
            ),
            Affine3A::from_translation(Vec3::new(0.0, -4.0, 0.5)),
        ];
        let instance = |mesh: u32, k: usize| Instance {
            mesh,
            world_from_object: transforms[k],
            name: format!("i{k}"),
        };
        let scene = Scene {
            meshes: vec![grid.clone(), small],
            instances: vec![instance(0, 0), instance(0, 1), instance(1, 2)],
            materials: vec![Material::default(), Material::default()],
            ..Scene::default()
        };
        let world = World::new(scene).expect("world");
        let mut rng = Rng::new(3, 5);
        for (k, &t) in transforms.iter().enumerate() {
            for _ in 0..200 {
                // A point inside the square, kept off the cell edges.
                let cell = |r: &mut Rng| ((r.next_f32() * 0.98 + 0.01) * n as f32).floor();
                let (ci, cj) = (cell(&mut rng), cell(&mut rng));
                let local = Vec3::new(
                    (ci + 0.2 + 0.6 * rng.next_f32()) / n as f32,
                    (cj + 0.2 + 0.6 * rng.next_f32()) / n as f32,
                    0.0,
                );
                let target = t.transform_point3(local);
                let normal = t.transform_vector3(Vec3::Z).normalize();
                let origin = target + normal * 0.7;
                let ray = Ray::new(origin, (target - origin).normalize(), f32::INFINITY);
                let hit = world.intersect(&ray).expect("the ray hits its instance");
                let si = world.surface(&ray, &hit);
                assert_eq!(si.instance, k as u32, "instance of the hit at {target}");
                assert!(
                    si.p.distance(target) < 1e-4,
                    "instance {k}: hit at {}, expected {target}",
                    si.p
                );
                assert!(
                    si.ng.dot(normal).abs() > 0.9999,
                    "instance {k}: normal {}",
                    si.ng
                );
                assert_eq!(si.material, if k == 2 { 1 } else { 0 });
                if k < 2 {
                    // The grid's triangle under the point: cell (ci, cj), lower or upper half.
                    let upper = local.y * n as f32 - cj > local.x * n as f32 - ci;
                    let expected = 2 * (cj as u32 * n + ci as u32) + upper as u32;
                    assert_eq!(si.prim, expected, "triangle under {local}");
                }
                let shadow = Ray::new(origin, target - origin, 1.01);
                assert!(world.occluded(&shadow), "occlusion through instance {k}");
            }
        }
    }

    /// BLEND of constant opacity a lets a fraction 1 − a of rays through, for shadow rays
    /// (occlusion) and closest-hit rays alike; two layers are independent, (1 − a₁)(1 − a₂).
    /// 400 000 rays: 4 standard errors are below 1% of the transmission. Negative controls: the
    /// same check rejects a transmission 1% off, and the 0.5 that two layers sharing one random
    /// number would give. `intersect_covered` passes partly transparent layers and no others.
    #[test]
    fn blend_transmits_one_minus_alpha() {
        let n = 400_000;
        let shadow = |w: &World, r: &Ray| !w.occluded(r);
        let closest = |w: &World, r: &Ray| w.intersect(r).is_none();
        type Passes<'a> = &'a dyn Fn(&World, &Ray) -> bool;
        let queries: [(&str, Passes); 2] = [("occluded", &shadow), ("intersect", &closest)];
        for (alphas, expected, wrong) in [
            (vec![0.3f32], 0.7f64, 0.7 * 1.01),
            (vec![0.3, 0.5], 0.35, 0.5),
        ] {
            let world = blend_stack(&alphas);
            for (what, passes) in queries {
                let p = transmission(&world, n, passes);
                let se = (expected * (1.0 - expected) / f64::from(n)).sqrt();
                assert!(4.0 * se < 0.01 * expected, "too few rays to catch 1%");
                assert!(
                    within_4_se(p, expected, n),
                    "{what}, alphas {alphas:?}: expected transmission {expected} ± {se:.4}, saw {p}"
                );
                assert!(
                    !within_4_se(p, wrong, n),
                    "{what}, alphas {alphas:?}: the wrong transmission {wrong} was accepted ({p})"
                );
            }
        }
        // The query for fully covered surfaces passes every partly transparent layer and stops
        // at an opaque one (opacity 1 in BLEND mode).
        let rays = |w: &World| transmission(w, 1000, |w, r| w.intersect_covered(r).is_none());
        assert_eq!(rays(&blend_stack(&[0.3, 0.999])), 1.0);
        assert_eq!(rays(&blend_stack(&[0.3, 1.0])), 0.0);
        // The same query gives the same answer (deterministic hash).
        let world = blend_stack(&[0.5]);
        let ray = Ray::new(Vec3::new(0.1, 0.2, 1.0), Vec3::NEG_Z, f32::INFINITY);
        let first = world.intersect(&ray);
        for _ in 0..10 {
            assert_eq!(world.intersect(&ray), first);
        }
    }

    /// MASK: every ray through the quad stops exactly where the texel's alpha reaches the
    /// cutoff (the checker of known coverage seen per ray), in both queries; with the same
    /// material made opaque every ray stops (the negative control).
    #[test]
    fn mask_cuts_out_the_texture_exactly() {
        // 4 × 4 texels, alpha (x + y) / 6: texels with x + y ≥ 3 (10 of 16) reach cutoff 0.5.
        let texture = alpha_texture(4, 4, |x, y| (x + y) as f32 / 6.0);
        let kept = |uv: Vec2| {
            let (x, y) = ((uv.x * 4.0) as u32, (uv.y * 4.0) as u32);
            x + y >= 3
        };
        for (mode, opaque_everywhere) in [
            (AlphaMode::Mask { cutoff: 0.5 }, false),
            (AlphaMode::Opaque, true),
        ] {
            let mut mesh = Mesh::default();
            // u along +x, v along +y: uv = (x + 1, y + 1) / 2.
            uv_quad(
                &mut mesh,
                Vec3::new(-1.0, -1.0, 0.0),
                Vec3::X * 2.0,
                Vec3::Y * 2.0,
                0,
            );
            let material = Material {
                base_color_texture: Some(TextureRef::new(0)),
                ..alpha_material(1.0, mode)
            };
            let world =
                World::new(scene_of(mesh, vec![material], vec![texture.clone()])).expect("world");
            let mut stopped = 0;
            let (side, n) = (64u32, 64u32 * 64);
            for j in 0..side {
                for i in 0..side {
                    // Texel-interior sample positions (centres of a 64 × 64 grid).
                    let uv = (Vec2::new(i as f32, j as f32) + 0.5) / side as f32;
                    let p = 2.0 * uv - Vec2::ONE;
                    let ray = Ray::new(p.extend(1.0), Vec3::NEG_Z, f32::INFINITY);
                    let hit = world.intersect(&ray).is_some();
                    assert_eq!(hit, world.occluded(&ray), "queries disagree at uv {uv}");
                    assert_eq!(hit, world.intersect_covered(&ray).is_some(), "at uv {uv}");
                    assert_eq!(
                        hit,
                        opaque_everywhere || kept(uv),
                        "{mode:?} at uv {uv}: hit {hit}"
                    );
                    stopped += u32::from(hit);
                }
            }
            let want = if opaque_everywhere { n } else { n * 10 / 16 };
            assert_eq!(stopped, want, "{mode:?}: rays stopped");
        }
    }

    /// An emitter with alpha: light sampling sees its emission times the coverage (0 on a MASK
    /// cut-out, the opacity on BLEND), a ray that hits it the full emission.
    #[test]
    fn emitters_emit_where_covered() {
        let texture = alpha_texture(2, 1, |x, _| if x == 0 { 1.0 } else { 0.2 });
        for (mode, left, right) in [
            (AlphaMode::Mask { cutoff: 0.5 }, 1.0f32, 0.0f32),
            (AlphaMode::Blend, 1.0, 0.2),
            (AlphaMode::Opaque, 1.0, 1.0),
        ] {
            let mut mesh = Mesh::default();
            uv_quad(&mut mesh, Vec3::ZERO, Vec3::X, Vec3::Y, 0);
            let material = Material {
                emissive: Vec3::splat(2.0),
                base_color_texture: Some(TextureRef::new(0)),
                ..alpha_material(1.0, mode)
            };
            let world =
                World::new(scene_of(mesh, vec![material], vec![texture.clone()])).expect("world");
            let lights = &world.lights;
            for (x, want) in [(0.25f32, left), (0.75, right)] {
                // Triangle 0 is (0,0), (1,0), (1,1): the point (x, 0.1) has b1 = x − 0.1, b2 = 0.1.
                let light = lights.light_of_hit(0, 0).expect("emitter");
                let point = lights
                    .triangle_point(light, Vec2::new(x - 0.1, 0.1))
                    .expect("point");
                assert!((point.p - Vec3::new(x, 0.1, 0.0)).length() < 1e-6);
                let sampled = lights.emission(&world.scene, &point).expect("emission").le;
                let seen = lights.radiance(&world.scene, &point, Vec3::Z);
                assert_eq!(
                    lights.coverage(&world.scene, &point),
                    want,
                    "{mode:?} at x {x}"
                );
                assert!(
                    (sampled - Vec3::splat(2.0 * want)).abs().max_element() < 1e-6,
                    "{mode:?} at x {x}: light-sampled emission {sampled}, expected {}",
                    2.0 * want
                );
                assert_eq!(
                    seen,
                    Vec3::splat(2.0),
                    "{mode:?}: a hit sees the full emission"
                );
            }
        }
    }
}
