//! Textured emitters sampled by texel end to end (docs/restir.md §16): the floor under an
//! emitter whose texture is black except one texel (nearest filtering, so that exactly that
//! texel's square emits) gets ρ·Le times the view factor of that square, path-traced here and by
//! ReSTIR DI's candidates in `restir_di/tests.rs`.

use glam::Vec3;

use crate::embree::Ray;
use crate::integrators::path::tests::{assert_agrees, estimate, lambert, view_factor_rect};
use crate::integrators::{PathSettings, PathTracer};
use crate::lights::LightSamplerKind;
use crate::materials::TextureRef;
use crate::sampling::Rng;
use crate::scene::{Mesh, Scene};
use crate::world::tests::{scene_of, uv_quad};
use crate::world::World;

/// Reflectance of the floor, the emitter's radiance factor, its height.
pub(crate) const RHO: f32 = 0.7;
const LE: f32 = 3.0;
const H: f32 = 0.8;
/// The texture's side and its bright texel `(x, y)`.
const SIZE: u32 = 8;
const TEXEL: (u32, u32) = (3, 4);

/// A floor (material 0) at z = 0 and, at z = H facing down, the unit square emitter (material
/// 1; u along +y, v along +x) whose 8 × 8 nearest-filtered texture is black but for one white
/// texel.
pub(crate) fn one_texel_scene() -> Scene {
    let mut mesh = Mesh::default();
    uv_quad(
        &mut mesh,
        Vec3::new(-5.0, -5.0, 0.0),
        Vec3::X * 10.0,
        Vec3::Y * 10.0,
        0,
    );
    uv_quad(&mut mesh, Vec3::new(-0.5, -0.5, H), Vec3::Y, Vec3::X, 1);
    let mut texture = crate::lights::texel::tests::one_texel(SIZE, TEXEL.0, TEXEL.1, 1.0);
    texture.nearest = true;
    let emitter = crate::materials::Material {
        emissive_texture: Some(TextureRef::new(0)),
        ..lambert(0.0, LE)
    };
    scene_of(mesh, vec![lambert(RHO, 0.0), emitter], vec![texture])
}

/// The reflected radiance at the floor point under the emitter's centre if texel `(x, y)` alone
/// emitted: ρ·Le·F of its square (u = x/8 along y, v along x from the corner (−½, −½)).
pub(crate) fn texel_expected((x, y): (u32, u32)) -> f64 {
    let s = f64::from(SIZE);
    let (tx, ty) = (f64::from(x), f64::from(y));
    let (y0, x0) = (-0.5 + tx / s, -0.5 + ty / s);
    let f = view_factor_rect(x0, x0 + 1.0 / s, y0, y0 + 1.0 / s, f64::from(H));
    f64::from(RHO) * f64::from(LE) * f
}

/// [`texel_expected`] of the scene's bright texel.
pub(crate) fn one_texel_expected() -> f64 {
    texel_expected(TEXEL)
}

/// [`texel_expected`] of the bright texel's neighbour in v, farther from the floor point (a negative control's value).
pub(crate) fn neighbour_expected() -> f64 {
    texel_expected((TEXEL.0, TEXEL.1 + 1))
}

/// The path tracer (NEE by texel, BSDF sampling, MIS) at max depth 1 with every light sampler
/// against the exact value. Negative control: the same texel-sampled light points weighted by
/// the uniform density (what a caller that kept `1/area` would compute) miss it by far.
#[test]
fn path_tracer_matches_the_bright_texel_view_factor() {
    let world = World::new(one_texel_scene()).expect("world");
    let expected = one_texel_expected();
    let ray = Ray::new(Vec3::new(0.0, 0.0, 0.5 * H), Vec3::NEG_Z, f32::INFINITY);
    for kind in LightSamplerKind::ALL {
        let tracer = PathTracer::new(
            &world,
            PathSettings {
                max_depth: 1,
                light_sampler: kind,
                ..PathSettings::default()
            },
        );
        let got = estimate(&tracer, ray, 500_000, 31);
        assert_agrees(&format!("{kind:?}, one bright texel"), got, expected);
    }

    // Negative control: NEE alone on the emitter's two triangles, by texel, divided by the
    // uniform density.
    let lights = &world.lights;
    let q = Vec3::ZERO;
    let (mut s, mut s2, n) = (0.0f64, 0.0f64, 50_000u32);
    let mut rng = Rng::new(8, 8);
    for _ in 0..n {
        let light = rng.next_below(2);
        let Some(ls) = lights.sample_li(&world.scene, light, q, rng.next_vec2()) else {
            continue;
        };
        let tri = lights.triangle(light).expect("triangle");
        let pdf_uniform = ls.pdf_solid_angle / (lights.pdf_area(&ls.point) * tri.area);
        let v = f64::from(RHO / std::f32::consts::PI * ls.li.y * ls.wi.z / (0.5 * pdf_uniform));
        s += v;
        s2 += v * v;
    }
    let mean = s / f64::from(n);
    let se = ((s2 / f64::from(n) - mean * mean).max(0.0) / f64::from(n)).sqrt();
    let z = (mean - expected) / se;
    assert!(
        z.abs() > 20.0,
        "negative control: the uniform density for texel-sampled points gave {mean} ± {se}, \
         expected far from {expected}"
    );
}
