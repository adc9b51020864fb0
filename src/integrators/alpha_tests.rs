//! Alpha cut-outs end to end (docs/restir.md §14): shadows of MASK and BLEND occluders and the
//! light of MASK and BLEND emitters, path-traced against analytic view factors; the camera's
//! view of a MASK texture; images with BLEND that do not depend on the thread count.

use glam::{Affine3A, Vec3};

use crate::embree::Ray;
use crate::integrators::path::tests::{assert_agrees, estimate, lambert, view_factor_rect};
use crate::integrators::render::{render, Budget, IntegratorSettings, RenderSettings};
use crate::integrators::{PathSettings, PathTracer};
use crate::materials::{AlphaMode, Material, Texture, TextureRef};
use crate::scene::{Camera, Mesh};
use crate::world::tests::{alpha_texture, scene_of, uv_quad};
use crate::world::World;

/// Reflectance of the floor, radiance and side of the emitter, its height.
const RHO: f32 = 0.7;
const LE: f32 = 3.0;
const SIDE: f32 = 1.0;
const H: f32 = 0.8;

/// [`view_factor_rect`] at the emitter's height `H`.
fn view_factor_at_h(x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    view_factor_rect(x0, x1, y0, y1, f64::from(H))
}

/// A floor (material 0) at z = 0, the emitter square (material 1, u along +y, v along +x) at
/// z = H facing down, and optionally an occluder (material 2, u along +x) of half the side at
/// z = H/2, which from the origin covers the emitter exactly.
fn floor_emitter(occluder: bool) -> Mesh {
    let mut mesh = Mesh::default();
    uv_quad(
        &mut mesh,
        Vec3::new(-5.0, -5.0, 0.0),
        Vec3::X * 10.0,
        Vec3::Y * 10.0,
        0,
    );
    let c = Vec3::new(-0.5 * SIDE, -0.5 * SIDE, H);
    uv_quad(&mut mesh, c, Vec3::Y * SIDE, Vec3::X * SIDE, 1);
    if occluder {
        let c = Vec3::new(-0.25 * SIDE, -0.25 * SIDE, 0.5 * H);
        uv_quad(&mut mesh, c, Vec3::X * 0.5 * SIDE, Vec3::Y * 0.5 * SIDE, 2);
    }
    mesh
}

/// 4 × 1 texels, only the first opaque: a strip of a quarter of the width.
fn strip_texture() -> Texture {
    alpha_texture(4, 1, |x, _| if x == 0 { 1.0 } else { 0.0 })
}

/// `material` with the strip texture's alpha and `mode`.
fn with_alpha(material: Material, mode: AlphaMode, textured: bool) -> Material {
    Material {
        base_color_texture: textured.then(|| TextureRef::new(0)),
        alpha_mode: mode,
        ..material
    }
}

/// Reflected radiance at the floor point under the emitter's centre (max depth 1), one-path
/// estimates: mean and standard error.
fn floor_radiance(materials: Vec<Material>, occluder: bool, n: u32, seed: u64) -> (f64, f64) {
    let scene = scene_of(floor_emitter(occluder), materials, vec![strip_texture()]);
    let world = World::new(scene).expect("world");
    let tracer = PathTracer::new(
        &world,
        PathSettings {
            max_depth: 1,
            ..PathSettings::default()
        },
    );
    // From below the occluder, straight down at the origin.
    let ray = Ray::new(Vec3::new(0.0, 0.0, 0.25 * H), Vec3::NEG_Z, f32::INFINITY);
    estimate(&tracer, ray, n, seed)
}

/// The floor under the emitter, shadowed by alpha occluders, and lit by alpha emitters: the
/// path tracer (NEE and BSDF sampling, MIS) against ρ·Le times the view factor of what shows.
/// - MASK occluder, strip texture: the strip blocks the emitter's band x ∈ [−½, −¼];
/// - BLEND occluder of opacity 0.3: 70% of the light passes;
/// - BLEND emitter of opacity 0.4: 40% of the light (NEE weights by opacity, BSDF rays hit the
///   emitter 40% of the time and take its full radiance);
/// - MASK emitter, strip texture: only its band y ∈ [−½, −¼] emits.
///
/// Negative control: the same occluder made opaque gives a shadow the MASK expectation rejects.
#[test]
fn alpha_shadows_and_emitters_match_view_factors() {
    let n = 400_000;
    let f_full = view_factor_at_h(-0.5, 0.5, -0.5, 0.5);
    let f_band = view_factor_at_h(-0.5, -0.25, -0.5, 0.5);
    let rl = f64::from(RHO) * f64::from(LE);
    let floor = lambert(RHO, 0.0);
    let emitter = lambert(0.0, LE);
    let black = lambert(0.0, 0.0);
    let mask = AlphaMode::Mask { cutoff: 0.5 };

    let masked_occluder = vec![
        floor.clone(),
        emitter.clone(),
        with_alpha(black.clone(), mask, true),
    ];
    let got = floor_radiance(masked_occluder, true, n, 21);
    let expected = rl * (f_full - f_band);
    assert_agrees("MASK occluder", got, expected);

    let opaque_occluder = vec![floor.clone(), emitter.clone(), black.clone()];
    let (mean, se) = floor_radiance(opaque_occluder, true, n / 8, 22);
    let z = (mean - expected) / se.max(1e-12);
    assert!(
        z.abs() > 20.0,
        "negative control: an opaque occluder ({mean} ± {se}) passed for the MASK one ({expected})"
    );

    let blend_occluder = vec![
        floor.clone(),
        emitter.clone(),
        with_alpha(
            Material {
                base_color: black.base_color.truncate().extend(0.3),
                ..black.clone()
            },
            AlphaMode::Blend,
            false,
        ),
    ];
    let got = floor_radiance(blend_occluder, true, n, 23);
    assert_agrees("BLEND occluder", got, rl * f_full * 0.7);

    let blend_emitter = with_alpha(
        Material {
            base_color: emitter.base_color.truncate().extend(0.4),
            ..emitter.clone()
        },
        AlphaMode::Blend,
        false,
    );
    let got = floor_radiance(vec![floor.clone(), blend_emitter], false, n, 24);
    assert_agrees("BLEND emitter", got, rl * f_full * 0.4);

    // Three quarters of the light samples land on the cut-out part: more paths for 1%.
    let masked_emitter = with_alpha(emitter.clone(), mask, true);
    let got = floor_radiance(vec![floor, masked_emitter], false, 3 * n / 2, 25);
    let f_emitting = view_factor_at_h(-0.5, 0.5, -0.5, -0.25);
    assert_agrees("MASK emitter", got, rl * f_emitting);
}

/// A camera looking straight at a MASK-textured emissive square that exactly fills its view:
/// each texel of the 8 × 8 leaf-shaped texture covers 4 × 4 pixels, and a pixel shows the
/// emission exactly where its texel's alpha reaches the cutoff (partial-alpha texels on both
/// sides of it). Negative control: the same material made opaque covers every pixel.
#[test]
fn mask_texture_renders_as_its_shape() {
    // A leaf: an ellipse of alpha 0.8 inside a ring of alpha 0.3, transparent outside.
    let leaf = |x: u32, y: u32| {
        let (dx, dy) = ((x as f32 + 0.5 - 4.0) / 3.6, (y as f32 + 0.5 - 4.0) / 2.2);
        let r2 = dx * dx + dy * dy;
        if r2 <= 1.0 {
            0.8
        } else if r2 <= 1.6 {
            0.3
        } else {
            0.0
        }
    };
    let texture = alpha_texture(8, 8, leaf);
    let texel_kept: Vec<bool> = (0..64).map(|i| leaf(i % 8, i / 8) >= 0.5).collect();
    let kept_texels = texel_kept.iter().filter(|&&k| k).count();
    assert!(kept_texels > 8 && kept_texels < 48, "{kept_texels}");
    for mode in [AlphaMode::Mask { cutoff: 0.5 }, AlphaMode::Opaque] {
        let mut mesh = Mesh::default();
        // Top-left corner first: u along +x (image right), v along −y (image down).
        uv_quad(
            &mut mesh,
            Vec3::new(-1.0, 1.0, 0.0),
            Vec3::X * 2.0,
            Vec3::NEG_Y * 2.0,
            0,
        );
        let material = Material {
            double_sided: true,
            base_color_texture: Some(TextureRef::new(0)),
            alpha_mode: mode,
            ..lambert(0.0, 1.0)
        };
        let world =
            World::new(scene_of(mesh, vec![material], vec![texture.clone()])).expect("world");
        let settings = RenderSettings {
            width: 32,
            height: 32,
            budget: Budget::Samples(4),
            seed: 3,
            threads: 1,
            camera: Camera {
                name: "front".into(),
                world_from_camera: Affine3A::from_translation(Vec3::new(0.0, 0.0, 2.0)),
                yfov: 2.0 * 0.5f32.atan(),
            },
            aovs: Default::default(),
            sampler: Default::default(),
            integrator: IntegratorSettings::Path(PathSettings {
                max_depth: 0,
                ..PathSettings::default()
            }),
        };
        let out = render(&world, &settings, &mut |_| true).expect("render");
        let r = &out.image.channel("R").expect("R").data;
        let mut covered = 0;
        for (i, &value) in r.iter().enumerate() {
            let (px, py) = (i as u32 % 32, i as u32 / 32);
            let want = mode == AlphaMode::Opaque || texel_kept[(py / 4 * 8 + px / 4) as usize];
            assert!(
                value == 0.0 || (value - 1.0).abs() < 1e-5,
                "{mode:?}: pixel ({px}, {py}) = {value}, neither covered nor clear"
            );
            assert_eq!(value > 0.5, want, "{mode:?}: pixel ({px}, {py}) = {value}");
            covered += usize::from(value > 0.5);
        }
        let want = if mode == AlphaMode::Opaque {
            32 * 32
        } else {
            16 * kept_texels
        };
        assert_eq!(covered, want, "{mode:?}: covered pixels");
    }
}

/// A lit floor under a BLEND quad renders the same image with 1 and 2 threads, for the path
/// tracer and ReSTIR DI (the pass-through decisions hash the ray, not a thread's state).
#[test]
fn blend_images_do_not_depend_on_the_thread_count() {
    let blend = Material {
        base_color: glam::Vec4::new(0.8, 0.8, 0.8, 0.5),
        alpha_mode: AlphaMode::Blend,
        ..lambert(0.8, 0.0)
    };
    let materials = vec![lambert(RHO, 0.0), lambert(0.0, LE), blend];
    let scene = scene_of(floor_emitter(true), materials, Vec::new());
    let camera = Camera {
        name: "above".into(),
        world_from_camera: Affine3A::look_at_rh(Vec3::new(1.5, -2.0, 1.2), Vec3::ZERO, Vec3::Z)
            .inverse(),
        yfov: 0.9,
    };
    let world = World::new(scene).expect("world");
    for integrator in [
        IntegratorSettings::Path(PathSettings::default()),
        IntegratorSettings::RestirDi(Default::default()),
    ] {
        let image = |threads: usize| {
            let settings = RenderSettings {
                width: 24,
                height: 16,
                budget: Budget::Samples(2),
                seed: 9,
                threads,
                camera: camera.clone(),
                aovs: Default::default(),
                sampler: Default::default(),
                integrator: integrator.clone(),
            };
            render(&world, &settings, &mut |_| true)
                .expect("render")
                .image
                .rgb()
                .expect("rgb")
        };
        let one = image(1);
        assert!(
            one.iter().any(|p| p[0] > 0.0) && one.iter().all(|p| p.iter().all(|c| c.is_finite())),
            "a lit, finite image"
        );
        assert_eq!(one, image(2), "{integrator:?}: 1 and 2 threads differ");
    }
}
