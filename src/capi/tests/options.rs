//! The C ABI's ReSTIR options, AOV layers, render statistics, alpha materials and struct
//! versions: each field takes effect, defaults come from the library, and structs of older and
//! newer versions are handled as documented.

use super::*;
use crate::capi::restir_settings::{di_settings, gi_settings};
use crate::integrators::{BiasCorrection, BsdfStrategy, RestirDiSettings, RestirGiSettings};
use crate::lights::{EmitterSampling, EnvironmentSettings, LightSamplerKind};

/// A result handle, freed on drop.
struct ResultHandle(*mut restir_render_result);

impl Drop for ResultHandle {
    fn drop(&mut self) {
        // SAFETY: from restir_render, freed once.
        unsafe { restir_render_result_free(self.0) };
    }
}

/// `restir_render` of `scene` with `s`, or the code and message.
fn render(
    ctx: &Ctx,
    scene: &SceneHandle,
    s: &restir_render_settings,
) -> Result<ResultHandle, (restir_result, String)> {
    let mut out = ptr::null_mut();
    // SAFETY: live handles, valid settings, writable out.
    let r = unsafe { restir_render(ctx.0, scene.0, s, None, ptr::null_mut(), &mut out) };
    if r == restir_result::RESTIR_OK {
        assert!(!out.is_null());
        Ok(ResultHandle(out))
    } else {
        assert!(out.is_null(), "out_result written on failure ({r:?})");
        Err((r, ctx.error()))
    }
}

fn stats(ctx: &Ctx, result: &ResultHandle) -> restir_render_stats {
    let mut st = restir_render_stats {
        struct_size: std::mem::size_of::<restir_render_stats>() as u32,
        ..Default::default()
    };
    // SAFETY: live handles, a whole stats struct.
    let r = unsafe { restir_render_result_stats(ctx.0, result.0, &mut st) };
    assert_eq!(r, restir_result::RESTIR_OK, "{}", ctx.error());
    st
}

/// Layer `name` of `result`: its floats, `channels` per pixel.
fn layer(ctx: &Ctx, result: &ResultHandle, name: &CStr, channels: usize) -> Vec<f32> {
    let mut out = vec![-7.0f32; 9 * 7 * channels];
    // SAFETY: live handles, a valid name, `out.len()` writable floats.
    let r = unsafe {
        restir_render_result_copy_layer(ctx.0, result.0, name.as_ptr(), out.as_mut_ptr(), out.len())
    };
    assert_eq!(r, restir_result::RESTIR_OK, "{name:?}: {}", ctx.error());
    out
}

fn di_defaults() -> restir_di_settings {
    let mut d = std::mem::MaybeUninit::<restir_di_settings>::uninit();
    // SAFETY: writable storage for one struct.
    let r = unsafe { restir_di_settings_init(d.as_mut_ptr(), std::mem::size_of_val(&d)) };
    assert_eq!(r, restir_result::RESTIR_OK);
    // SAFETY: fully written.
    unsafe { d.assume_init() }
}

fn gi_defaults() -> restir_gi_settings {
    let mut g = std::mem::MaybeUninit::<restir_gi_settings>::uninit();
    // SAFETY: writable storage for one struct.
    let r = unsafe { restir_gi_settings_init(g.as_mut_ptr(), std::mem::size_of_val(&g)) };
    assert_eq!(r, restir_result::RESTIR_OK);
    // SAFETY: fully written.
    unsafe { g.assume_init() }
}

/// The comment above `field` in the header's definition of `strukt`.
fn header_doc(strukt: &str, field: &str) -> String {
    let header = include_str!("../../../include/restir.h");
    let start = header
        .find(&format!("typedef struct {strukt} {{"))
        .unwrap_or_else(|| panic!("the header lacks struct {strukt}"));
    let body = &header[start..];
    let body = &body[..body.find("} ").expect("the struct ends")];
    let lines: Vec<&str> = body.lines().collect();
    let at = lines
        .iter()
        .position(|l| {
            let l = l.trim();
            !l.starts_with("//") && l.ends_with(&format!(" {field};"))
        })
        .unwrap_or_else(|| panic!("struct {strukt} lacks {field}"));
    let mut doc: Vec<&str> = lines[..at]
        .iter()
        .rev()
        .take_while(|l| l.trim().starts_with("//"))
        .map(|l| l.trim().trim_start_matches("//").trim())
        .collect();
    doc.reverse();
    doc.join(" ")
}

#[test]
fn restir_option_defaults_are_the_library_defaults_and_the_header_says_them() {
    let di = di_defaults();
    assert_eq!(
        di.struct_size as usize,
        std::mem::size_of::<restir_di_settings>()
    );
    assert_eq!(
        di_settings(Some(&di), None).unwrap(),
        RestirDiSettings::default()
    );
    let gi = gi_defaults();
    let d = RestirGiSettings::default();
    assert_eq!(gi_settings(Some(&gi), d.max_depth, None).unwrap(), d);
    // NULL options are the defaults, light tiles off with the tree as on the command line.
    assert_eq!(
        di_settings(None, Some(LightSamplerKind::Tree)).unwrap(),
        RestirDiSettings::default().with_light_sampler(LightSamplerKind::Tree)
    );
    let dd = RestirDiSettings::default();
    let bias =
        |b: BiasCorrection| format!("RESTIR_BIAS_CORRECTION_{}", b.to_string().to_uppercase());
    let flag = |b: bool| u32::from(b).to_string();
    let env = EnvironmentSettings::default();
    for (strukt, field, value) in [
        (
            "restir_di_settings",
            "candidates",
            dd.candidates.to_string(),
        ),
        (
            "restir_di_settings",
            "bsdf_candidates",
            dd.bsdf_candidates.to_string(),
        ),
        (
            "restir_di_settings",
            "glossy_bsdf_candidates",
            dd.glossy_bsdf_candidates.to_string(),
        ),
        (
            "restir_di_settings",
            "visibility_reuse",
            flag(dd.visibility_reuse),
        ),
        ("restir_di_settings", "temporal", flag(dd.temporal)),
        ("restir_di_settings", "m_cap", dd.m_cap.to_string()),
        (
            "restir_di_settings",
            "spatial_samples",
            dd.spatial_samples.to_string(),
        ),
        ("restir_di_settings", "radius", dd.radius.to_string()),
        (
            "restir_di_settings",
            "spatial_passes",
            dd.spatial_passes.to_string(),
        ),
        (
            "restir_di_settings",
            "bias_correction",
            bias(dd.bias_correction),
        ),
        (
            "restir_di_settings",
            "visibility_cache",
            flag(dd.visibility_cache),
        ),
        ("restir_di_settings", "light_tiles", flag(dd.light_tiles)),
        (
            "restir_di_settings",
            "shading_samples",
            dd.shading_samples.to_string(),
        ),
        (
            "restir_di_settings",
            "bsdf_strategy",
            format!(
                "RESTIR_BSDF_STRATEGY_{}",
                dd.bsdf_strategy.name().to_uppercase()
            ),
        ),
        ("restir_gi_settings", "temporal", flag(d.temporal)),
        ("restir_gi_settings", "m_cap", d.m_cap.to_string()),
        (
            "restir_gi_settings",
            "spatial_samples",
            d.spatial_samples.to_string(),
        ),
        ("restir_gi_settings", "radius", d.radius.to_string()),
        (
            "restir_gi_settings",
            "spatial_passes",
            d.spatial_passes.to_string(),
        ),
        (
            "restir_gi_settings",
            "bias_correction",
            bias(d.bias_correction),
        ),
        (
            "restir_gi_settings",
            "shading_samples",
            d.shading_samples.to_string(),
        ),
        (
            "restir_gi_settings",
            "glossy_paths",
            d.glossy_paths.to_string(),
        ),
        (
            "restir_material",
            "alpha_cutoff",
            crate::materials::AlphaMode::DEFAULT_CUTOFF.to_string(),
        ),
        (
            "restir_render_settings",
            "env_strength",
            env.strength.to_string(),
        ),
        (
            "restir_render_settings",
            "env_rotate_degrees",
            env.rotate_degrees.to_string(),
        ),
        (
            "restir_render_settings",
            "emitter_sampling",
            format!("{:?}", emitter_sampling_code(EmitterSampling::default())),
        ),
    ] {
        let doc = header_doc(strukt, field);
        assert!(
            doc.ends_with(&format!("Default {value}."))
                || doc.contains(&format!("Default {value}. ("))
                || doc.contains(&format!("Default {value} (")),
            "include/restir.h documents {strukt}.{field} as `{doc}`, the default is {value}"
        );
    }
    let spatial_max = crate::integrators::reuse::MAX_SPATIAL_SAMPLES;
    for strukt in ["restir_di_settings", "restir_gi_settings"] {
        let doc = header_doc(strukt, "spatial_samples");
        assert!(doc.contains(&format!("at most {spatial_max}.")), "{doc}");
    }
    let doc = header_doc("restir_gi_settings", "glossy_paths");
    let glossy_max = crate::integrators::restir_gi::MAX_GLOSSY_PATHS;
    assert!(doc.contains(&format!("1 to {glossy_max}.")), "{doc}");
}

#[test]
fn a_first_version_di_struct_gets_the_bsdf_strategy_default() {
    let v1 = std::mem::offset_of!(restir_di_settings, bsdf_strategy);
    let mut o = di_defaults();
    o.struct_size = v1 as u32;
    o.bsdf_strategy = restir_bsdf_strategy::RESTIR_BSDF_STRATEGY_RESAMPLED as u32;
    // SAFETY: `o` is a whole struct, so its first `struct_size` bytes are readable.
    let read = unsafe { crate::capi::read_sized(&o) }.expect("version 1 is a version");
    let s = di_settings(Some(&read), None).expect("valid");
    assert_eq!(s.bsdf_strategy, BsdfStrategy::default());
    // The bytes the caller's version 1 ends before are never read: an init of that size
    // writes nothing past them.
    let mut bytes = vec![0xABu8; std::mem::size_of::<restir_di_settings>()];
    // SAFETY: `bytes` holds a whole struct's storage.
    let r = unsafe { restir_di_settings_init(bytes.as_mut_ptr().cast(), v1) };
    assert_eq!(r, restir_result::RESTIR_OK);
    assert!(
        bytes[v1..].iter().all(|&b| b == 0xAB),
        "written past version 1"
    );
}

/// A caller of the second version (its `struct_size` ends after `bsdf_strategy`) gets the
/// default shading samples, or one with the visibility cache, which it could turn on before
/// (so that its settings stay valid).
#[test]
fn a_second_version_di_struct_gets_the_shading_samples_it_can_use() {
    let v2 = std::mem::offset_of!(restir_di_settings, shading_samples);
    for cache in [0, 1] {
        let mut o = di_defaults();
        o.struct_size = v2 as u32;
        (o.visibility_cache, o.temporal) = (cache, cache);
        o.shading_samples = 4;
        // SAFETY: `o` is a whole struct, so its first `struct_size` bytes are readable.
        let read = unsafe { crate::capi::read_sized(&o) }.expect("version 2 is a version");
        let s = di_settings(Some(&read), None).expect("valid");
        let expected = if cache == 1 {
            1
        } else {
            RestirDiSettings::default().shading_samples
        };
        assert_eq!(s.shading_samples, expected, "visibility cache {cache}");
    }
}

/// A caller of the first GI version (its `struct_size` ends after `bias_correction`) gets the
/// default shading samples and glossy paths, one of the second (ending after
/// `shading_samples`) its own shading samples and the default glossy paths.
#[test]
fn older_gi_structs_get_the_defaults_of_the_fields_they_lack() {
    let d = RestirGiSettings::default();
    for (end, own_shading) in [
        (
            std::mem::offset_of!(restir_gi_settings, shading_samples),
            false,
        ),
        (std::mem::offset_of!(restir_gi_settings, glossy_paths), true),
    ] {
        let mut o = gi_defaults();
        o.struct_size = end as u32;
        o.shading_samples = 1;
        o.glossy_paths = 2;
        // SAFETY: `o` is a whole struct, so its first `struct_size` bytes are readable.
        let read = unsafe { crate::capi::read_sized(&o) }.expect("an older version is a version");
        let s = gi_settings(Some(&read), 8, None).expect("valid");
        let shading = if own_shading { 1 } else { d.shading_samples };
        assert_eq!(s.shading_samples, shading, "struct of {end} bytes");
        assert_eq!(s.glossy_paths, d.glossy_paths, "struct of {end} bytes");
    }
}

#[test]
fn every_restir_option_reaches_the_settings() {
    let ls = LightSamplerKind::Power;
    type Change = fn(&mut restir_di_settings);
    type Expect = fn(&RestirDiSettings) -> bool;
    let di_cases: [(&str, Change, Expect); 14] = [
        ("candidates", |o| o.candidates = 3, |s| s.candidates == 3),
        (
            "bsdf_candidates",
            |o| o.bsdf_candidates = 2,
            |s| s.bsdf_candidates == 2,
        ),
        (
            "glossy_bsdf_candidates",
            |o| o.glossy_bsdf_candidates = 7,
            |s| s.glossy_bsdf_candidates == 7,
        ),
        (
            "visibility_reuse",
            |o| o.visibility_reuse = 1,
            |s| s.visibility_reuse,
        ),
        ("temporal", |o| o.temporal = 1, |s| s.temporal),
        ("m_cap", |o| o.m_cap = 3.5, |s| s.m_cap == 3.5),
        (
            "spatial_samples",
            |o| o.spatial_samples = 9,
            |s| s.spatial_samples == 9,
        ),
        ("radius", |o| o.radius = 2.5, |s| s.radius == 2.5),
        (
            "spatial_passes",
            |o| o.spatial_passes = 3,
            |s| s.spatial_passes == 3,
        ),
        (
            "bias_correction",
            |o| o.bias_correction = restir_bias_correction::RESTIR_BIAS_CORRECTION_TALBOT as u32,
            |s| s.bias_correction == BiasCorrection::Talbot,
        ),
        (
            "visibility_cache",
            |o| {
                o.visibility_cache = 1;
                o.temporal = 1;
                o.shading_samples = 1
            },
            |s| s.visibility_cache,
        ),
        (
            "shading_samples",
            |o| o.shading_samples = 2,
            |s| s.shading_samples == 2,
        ),
        ("light_tiles", |o| o.light_tiles = 1, |s| s.light_tiles),
        (
            "bsdf_strategy",
            |o| o.bsdf_strategy = restir_bsdf_strategy::RESTIR_BSDF_STRATEGY_RESAMPLED as u32,
            |s| s.bsdf_strategy == BsdfStrategy::Resampled,
        ),
    ];
    for (field, change, expect) in di_cases {
        let mut o = di_defaults();
        change(&mut o);
        let s = di_settings(Some(&o), Some(ls)).unwrap_or_else(|e| panic!("{field}: {e}"));
        assert!(
            expect(&s),
            "restir_di_settings.{field} did not reach the settings: {s:?}"
        );
        assert!(
            !expect(&RestirDiSettings::default()),
            "{field}: the change is the default"
        );
    }
    type GiChange = fn(&mut restir_gi_settings);
    type GiExpect = fn(&RestirGiSettings) -> bool;
    let gi_cases: [(&str, GiChange, GiExpect); 8] = [
        ("temporal", |o| o.temporal = 0, |s| !s.temporal),
        ("m_cap", |o| o.m_cap = 2.0, |s| s.m_cap == 2.0),
        (
            "spatial_samples",
            |o| o.spatial_samples = 2,
            |s| s.spatial_samples == 2,
        ),
        ("radius", |o| o.radius = 4.0, |s| s.radius == 4.0),
        (
            "spatial_passes",
            |o| o.spatial_passes = 3,
            |s| s.spatial_passes == 3,
        ),
        (
            "bias_correction",
            |o| o.bias_correction = restir_bias_correction::RESTIR_BIAS_CORRECTION_NONE as u32,
            |s| s.bias_correction == BiasCorrection::None,
        ),
        (
            "shading_samples",
            |o| o.shading_samples = 1,
            |s| s.shading_samples == 1,
        ),
        (
            "glossy_paths",
            |o| o.glossy_paths = 2,
            |s| s.glossy_paths == 2,
        ),
    ];
    for (field, change, expect) in gi_cases {
        let mut o = gi_defaults();
        change(&mut o);
        let s = gi_settings(Some(&o), 4, Some(ls)).unwrap_or_else(|e| panic!("{field}: {e}"));
        assert!(
            expect(&s),
            "restir_gi_settings.{field} did not reach the settings: {s:?}"
        );
        assert!(
            !expect(&RestirGiSettings::default()),
            "{field}: the change is the default"
        );
        assert_eq!((s.max_depth, s.light_sampler), (4, ls));
    }
}

#[test]
fn restir_options_change_the_render_and_its_counters() {
    let ctx = Ctx::new();
    // A closed room: indirect light for GI's reconnections.
    let path = CString::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/cornell_box.gltf"
    ))
    .unwrap();
    let mut out = ptr::null_mut();
    // SAFETY: a live context, a valid path, writable out.
    let r = unsafe { restir_scene_load_file(ctx.0, path.as_ptr(), &mut out) };
    assert_eq!(r, restir_result::RESTIR_OK, "{}", ctx.error());
    let scene = SceneHandle(out);
    let mut s = small_settings();
    s.integrator = restir_integrator::RESTIR_INTEGRATOR_RESTIR as u32;
    s.max_depth = 3;
    let base = render(&ctx, &scene, &s).unwrap();
    let b = stats(&ctx, &base);
    // The defaults trace their BSDF samples at shading: no candidate rays, and no DI MIS
    // shadow rays (the targets are unshadowed).
    assert!(
        b.di_bsdf_candidate_rays == 0
            && b.di_mis_shadow_rays == 0
            && b.di_shading_rays > 0
            && b.gi_mis_shadow_rays > 0,
        "{b:?}"
    );
    // Resampled BSDF candidates trace their rays, and visibility in the MIS weights.
    let mut resampled = di_defaults();
    resampled.bsdf_strategy = restir_bsdf_strategy::RESTIR_BSDF_STRATEGY_RESAMPLED as u32;
    s.restir_di = &resampled;
    let r = stats(&ctx, &render(&ctx, &scene, &s).unwrap());
    assert!(
        r.di_bsdf_candidate_rays > 0 && r.di_mis_shadow_rays > 0 && r.di_visibility_rays > 0,
        "{r:?}"
    );

    // DI: no BSDF candidates and no bias correction trace none of their rays; visibility
    // reuse traces its own.
    let mut di = di_defaults();
    di.bsdf_candidates = 0;
    di.glossy_bsdf_candidates = 0;
    di.bias_correction = restir_bias_correction::RESTIR_BIAS_CORRECTION_NONE as u32;
    s.restir_di = &di;
    // GI: no bias correction traces no MIS shadow rays.
    let mut gi = gi_defaults();
    gi.bias_correction = restir_bias_correction::RESTIR_BIAS_CORRECTION_NONE as u32;
    s.restir_gi = &gi;
    let changed = render(&ctx, &scene, &s).unwrap();
    let c = stats(&ctx, &changed);
    assert_eq!((c.restir_di, c.restir_gi), (1, 1));
    assert_eq!(c.di_bsdf_candidate_rays, 0, "{c:?}");
    assert_eq!(c.di_mis_shadow_rays, 0, "{c:?}");
    assert_eq!(c.gi_mis_shadow_rays, 0, "{c:?}");
    assert_eq!(
        c.di_visibility_rays, 0,
        "no BSDF candidates, no visibility reuse: {c:?}"
    );
    // Visibility reuse traces its own shadow rays.
    di.visibility_reuse = 1;
    s.restir_di = &di;
    let v = stats(&ctx, &render(&ctx, &scene, &s).unwrap());
    assert!(v.di_visibility_rays > 0, "{v:?}");
    assert_ne!(
        layer(&ctx, &base, c"color", 3),
        layer(&ctx, &changed, c"color", 3),
        "other ReSTIR options, the same image"
    );
}

#[test]
fn invalid_restir_options_are_rejected_with_their_reason() {
    let ctx = Ctx::new();
    let scene = build(&ctx, &Arrays::floor().desc()).unwrap();
    type Change = fn(&mut restir_render_settings, &mut restir_di_settings, &mut restir_gi_settings);
    let invalid = restir_result::RESTIR_INVALID_ARGUMENT;
    // (case, change, whether GI options are passed, code, part of the message)
    let cases: [(&str, Change, bool, restir_result, &str); 14] = [
        (
            "no candidates",
            |_, d, _| d.candidates = 0,
            true,
            invalid,
            "light candidate",
        ),
        (
            "boolean 2",
            |_, d, _| d.temporal = 2,
            true,
            invalid,
            "restir_di_settings.temporal 2",
        ),
        (
            "NaN m_cap",
            |_, _, g| g.m_cap = f32::NAN,
            true,
            invalid,
            "m_cap",
        ),
        (
            "negative radius",
            |_, d, _| d.radius = -1.0,
            true,
            invalid,
            "radius",
        ),
        (
            "too many neighbours",
            |_, _, g| g.spatial_samples = 1000,
            true,
            invalid,
            "spatial samples",
        ),
        (
            "no glossy paths",
            |_, _, g| g.glossy_paths = 0,
            true,
            invalid,
            "glossy paths 0 (1 to 16)",
        ),
        (
            "too many glossy paths",
            |_, _, g| g.glossy_paths = 17,
            true,
            invalid,
            "glossy paths 17 (1 to 16)",
        ),
        (
            "unknown BSDF strategy",
            |_, d, _| d.bsdf_strategy = 3,
            true,
            invalid,
            "restir_di_settings.bsdf_strategy 3",
        ),
        (
            "unknown bias correction",
            |_, _, g| g.bias_correction = 7,
            true,
            invalid,
            "restir_gi_settings.bias_correction 7",
        ),
        (
            "light tiles with the tree",
            |s, d, _| {
                s.light_sampler = restir_light_sampler::RESTIR_LIGHT_SAMPLER_TREE as u32;
                d.light_tiles = 1
            },
            true,
            invalid,
            "set light_tiles to 0",
        ),
        (
            "cache without temporal",
            |_, d, _| d.visibility_cache = 1,
            true,
            invalid,
            "temporal",
        ),
        (
            "DI options of the path tracer",
            |s, _, _| s.integrator = restir_integrator::RESTIR_INTEGRATOR_PATH as u32,
            false,
            invalid,
            "settings.restir_di is set",
        ),
        (
            "GI options of ReSTIR DI",
            |s, _, _| s.integrator = restir_integrator::RESTIR_INTEGRATOR_RESTIR_DI as u32,
            true,
            invalid,
            "settings.restir_gi is set",
        ),
        (
            "GI options from a newer header",
            |_, _, g| g.struct_size += 4,
            true,
            restir_result::RESTIR_UNSUPPORTED,
            "newer",
        ),
    ];
    for (what, change, pass_gi, code, message) in cases {
        let mut s = small_settings();
        s.integrator = restir_integrator::RESTIR_INTEGRATOR_RESTIR as u32;
        let (mut di, mut gi) = (di_defaults(), gi_defaults());
        change(&mut s, &mut di, &mut gi);
        s.restir_di = &di;
        if pass_gi {
            s.restir_gi = &gi;
        }
        match render(&ctx, &scene, &s) {
            Ok(_) => panic!("{what}: expected {code:?}, the render succeeded"),
            Err((r, e)) => {
                assert_eq!(r, code, "{what}: expected {code:?}, got {r:?} ({e})");
                assert!(
                    e.contains(message),
                    "{what}: message `{e}` lacks `{message}`"
                );
            }
        }
    }
}

#[test]
fn aov_layers_are_requested_by_name_and_read_back_with_their_content() {
    let ctx = Ctx::new();
    let scene = build(&ctx, &Arrays::floor().desc()).unwrap();
    let mut s = small_settings();
    (s.width, s.height) = (9, 7);
    s.aovs = c"depth, albedo".as_ptr();
    let result = render(&ctx, &scene, &s).unwrap();
    // SAFETY: a live result.
    let count = unsafe { restir_render_result_layer_count(result.0) };
    let mut layers = Vec::new();
    for i in 0..count {
        let (mut name, mut channels) = (ptr::null(), 0u32);
        // SAFETY: live handles, writable out-params.
        let r = unsafe { restir_render_result_layer(ctx.0, result.0, i, &mut name, &mut channels) };
        assert_eq!(r, restir_result::RESTIR_OK, "{}", ctx.error());
        // SAFETY: a name of the live result.
        let name = unsafe { CStr::from_ptr(name) }
            .to_str()
            .unwrap()
            .to_string();
        layers.push((name, channels));
    }
    assert_eq!(
        layers,
        [
            ("color".to_string(), 3),
            ("albedo".to_string(), 3),
            ("depth".to_string(), 1)
        ],
        "layers in the canonical order, whatever the order asked"
    );
    // SAFETY: live handles.
    let r =
        unsafe { restir_render_result_layer(ctx.0, result.0, 3, ptr::null_mut(), ptr::null_mut()) };
    assert_eq!(r, restir_result::RESTIR_INVALID_ARGUMENT);
    assert!(ctx.error().contains("3 layers"), "{}", ctx.error());

    // The colour is restir_render_to_buffer's.
    let mut rgba = vec![0f32; 9 * 7 * 4];
    s.aovs = ptr::null();
    assert_eq!(
        render_buffer(&ctx, &scene, &s, &mut rgba),
        restir_result::RESTIR_OK
    );
    let color = layer(&ctx, &result, c"color", 3);
    for (c, p) in color.chunks_exact(3).zip(rgba.chunks_exact(4)) {
        assert_eq!(c, &p[..3]);
    }
    // Albedo is the floor's base colour 0.8 where every sample hit it, 0 where none did, and
    // depth is finite exactly where some sample hit; the centre pixel looks at the origin,
    // sqrt(8) from the eye.
    let albedo = layer(&ctx, &result, c"albedo", 3);
    let depth = layer(&ctx, &result, c"depth", 1);
    let mut full = 0;
    for (a, &d) in albedo.chunks_exact(3).zip(&depth) {
        assert!(
            a.iter().all(|&v| (0.0..=0.8 + 1e-6).contains(&v)),
            "albedo {a:?}"
        );
        assert_eq!(d.is_finite(), a[0] > 0.0, "albedo {a:?} with depth {d}");
        full += usize::from((a[0] - 0.8).abs() < 1e-6);
    }
    assert!(full >= 9 * 7 / 4, "only {full} pixels see the floor fully");
    // The centre pixel's samples hit the floor between the distances along its corner rays.
    let centre = depth[3 * 9 + 4];
    let (eye, cam) = (glam::Vec3::from(arrays_eye()), Arrays::floor().camera);
    let forward = (glam::Vec3::from(cam.target) - eye).normalize();
    let right = forward.cross(glam::Vec3::from(cam.up)).normalize();
    let up = right.cross(forward);
    let tan = (cam.yfov / 2.0).tan();
    let corner = |sx: f32, sy: f32| {
        let d =
            (forward + right * (sx / 9.0) * tan * 9.0 / 7.0 + up * (sy / 7.0) * tan).normalize();
        -eye.y / d.y
    };
    let distances = [
        corner(-1.0, -1.0),
        corner(1.0, -1.0),
        corner(-1.0, 1.0),
        corner(1.0, 1.0),
    ];
    let (near, far) = (
        distances.iter().copied().fold(f32::INFINITY, f32::min),
        distances.iter().copied().fold(0.0, f32::max),
    );
    assert!(
        (near..=far).contains(&centre),
        "centre depth {centre}, expected within [{near}, {far}] (axis {})",
        8f32.sqrt()
    );

    // Unknown names, small buffers, and AOVs of another integrator are errors.
    let mut small = vec![0f32; 9 * 7 * 3 - 1];
    // SAFETY: live handles, `small.len()` writable floats.
    let r = unsafe {
        restir_render_result_copy_layer(
            ctx.0,
            result.0,
            c"albedo".as_ptr(),
            small.as_mut_ptr(),
            small.len(),
        )
    };
    assert_eq!(r, restir_result::RESTIR_BUFFER_TOO_SMALL);
    assert!(
        ctx.error().contains("width x height x 3"),
        "{}",
        ctx.error()
    );
    // SAFETY: as above.
    let r = unsafe {
        restir_render_result_copy_layer(
            ctx.0,
            result.0,
            c"normal".as_ptr(),
            small.as_mut_ptr(),
            small.len(),
        )
    };
    assert_eq!(r, restir_result::RESTIR_INVALID_ARGUMENT);
    assert!(
        ctx.error().contains("color, albedo, depth"),
        "{}",
        ctx.error()
    );
    for (aovs, integrator, message) in [
        (
            c"specular",
            restir_integrator::RESTIR_INTEGRATOR_PATH,
            "specular",
        ),
        (
            c"m",
            restir_integrator::RESTIR_INTEGRATOR_PATH,
            "ReSTIR integrator",
        ),
        (
            c"gi.w",
            restir_integrator::RESTIR_INTEGRATOR_RESTIR_DI,
            "GI AOVs",
        ),
    ] {
        s.aovs = aovs.as_ptr();
        s.integrator = integrator as u32;
        let e = render(&ctx, &scene, &s).err().expect("an error");
        assert_eq!(
            e.0,
            restir_result::RESTIR_INVALID_ARGUMENT,
            "{aovs:?}: {}",
            e.1
        );
        assert!(e.1.contains(message), "{aovs:?}: {}", e.1);
    }
    // The colour-only buffer call refuses AOVs rather than drop them.
    s.aovs = c"albedo".as_ptr();
    s.integrator = restir_integrator::RESTIR_INTEGRATOR_PATH as u32;
    assert_eq!(
        render_buffer(&ctx, &scene, &s, &mut rgba),
        restir_result::RESTIR_INVALID_ARGUMENT
    );
    assert!(ctx.error().contains("restir_render"), "{}", ctx.error());
}

#[test]
fn the_result_and_restir_render_to_exr_write_the_same_file_with_the_aovs() {
    let ctx = Ctx::new();
    let scene = build(&ctx, &Arrays::floor().desc()).unwrap();
    let mut s = small_settings();
    s.integrator = restir_integrator::RESTIR_INTEGRATOR_RESTIR_DI as u32;
    s.aovs = c"normal,m,w,light".as_ptr();
    let dir = std::env::temp_dir().join(format!("restir-capi-aov-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (a, b) = (dir.join("result.exr"), dir.join("direct.exr"));
    let (a_c, b_c) = (
        CString::new(a.to_str().unwrap()).unwrap(),
        CString::new(b.to_str().unwrap()).unwrap(),
    );
    let result = render(&ctx, &scene, &s).unwrap();
    // SAFETY: live handles and valid paths.
    unsafe {
        assert_eq!(
            restir_render_result_write_exr(ctx.0, result.0, a_c.as_ptr()),
            restir_result::RESTIR_OK
        );
        assert_eq!(
            restir_render_to_exr(ctx.0, scene.0, &s, b_c.as_ptr(), None, ptr::null_mut()),
            restir_result::RESTIR_OK
        );
    }
    let (fa, fb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(fa, fb, "the two files differ");
    let text = String::from_utf8_lossy(&fa);
    for channel in ["normal.X", "restir.M", "restir.W", "restir.light"] {
        assert!(text.contains(channel), "the EXR lacks {channel}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

unsafe extern "C" fn stop_after_two(user: *mut c_void, _fraction: c_float) -> c_int {
    // SAFETY: `user` is the test's counter.
    let calls = unsafe { &mut *user.cast::<u32>() };
    *calls += 1;
    c_int::from(*calls >= 2)
}

#[test]
fn stats_count_the_iterations_samples_and_rays_of_the_render() {
    let ctx = Ctx::new();
    let scene = build(&ctx, &Arrays::floor().desc()).unwrap();
    let mut s = small_settings();
    s.spp = 3;
    let path = stats(&ctx, &render(&ctx, &scene, &s).unwrap());
    assert_eq!((path.iterations, path.camera_samples), (3, 3 * 8 * 6));
    assert_eq!((path.cancelled, path.restir_di, path.restir_gi), (0, 0, 0));
    assert!(
        path.rays >= path.camera_samples && path.seconds > 0.0,
        "{path:?}"
    );
    assert_eq!((path.di_primary_rays, path.gi_sample_rays), (0, 0));
    assert_eq!(path.rejected_samples, 0);

    s.integrator = restir_integrator::RESTIR_INTEGRATOR_RESTIR as u32;
    let r = stats(&ctx, &render(&ctx, &scene, &s).unwrap());
    assert_eq!(
        (r.iterations, r.camera_samples, r.restir_di, r.restir_gi),
        (3, 3 * 8 * 6, 1, 1)
    );
    assert_eq!(
        r.di_primary_rays, r.camera_samples,
        "one camera ray per pixel and iteration"
    );
    let di_rays = r.di_primary_rays
        + r.di_bsdf_candidate_rays
        + r.di_visibility_rays
        + r.di_mis_shadow_rays
        + r.di_shading_rays;
    let gi_rays = r.gi_sample_rays + r.gi_mis_shadow_rays + r.gi_shading_rays;
    assert_eq!(
        r.rays,
        di_rays + gi_rays,
        "the stages' rays add up to the total: {r:?}"
    );
    let passes = r.di_seconds_gbuffer
        + r.di_seconds_initial_candidates
        + r.di_seconds_visibility
        + r.di_seconds_temporal
        + r.di_seconds_spatial
        + r.di_seconds_shading
        + r.gi_seconds_initial_sample
        + r.gi_seconds_temporal
        + r.gi_seconds_spatial
        + r.gi_seconds_shading;
    assert!(
        passes > 0.0 && passes <= r.seconds * 1.01,
        "passes {passes} s of {} s",
        r.seconds
    );

    // A stopped render succeeds with the iterations done and says it was cancelled.
    s.spp = 50;
    let mut calls = 0u32;
    let mut out = ptr::null_mut();
    // SAFETY: live handles; `calls` outlives the call.
    let code = unsafe {
        restir_render(
            ctx.0,
            scene.0,
            &s,
            Some(stop_after_two),
            (&mut calls as *mut u32).cast(),
            &mut out,
        )
    };
    assert_eq!(code, restir_result::RESTIR_OK, "{}", ctx.error());
    let stopped = ResultHandle(out);
    let st = stats(&ctx, &stopped);
    assert_eq!(
        (st.iterations, st.cancelled, st.camera_samples),
        (2, 1, 2 * 8 * 6)
    );

    // The stats struct's size is checked; nothing is written for a wrong one.
    for (size, code) in [
        (8, restir_result::RESTIR_INVALID_ARGUMENT),
        (
            std::mem::size_of::<restir_render_stats>() + 8,
            restir_result::RESTIR_UNSUPPORTED,
        ),
    ] {
        let mut st = restir_render_stats {
            struct_size: size as u32,
            iterations: 77,
            ..Default::default()
        };
        // SAFETY: live handles; with a wrong size nothing is written (and only the first
        // `size_of` bytes would exist).
        let r = unsafe { restir_render_result_stats(ctx.0, stopped.0, &mut st) };
        assert_eq!(r, code, "size {size}: {}", ctx.error());
        assert_eq!(st.iterations, 77, "size {size}: written on failure");
    }
}

/// The eye of [`Arrays::floor`]'s camera.
fn arrays_eye() -> [f32; 3] {
    Arrays::floor().camera.eye
}

/// The floor's first triangle with `material` (the second stays opaque), built with the
/// current material version.
fn floor_with_first_triangle(first: restir_material) -> Arrays {
    let mut a = Arrays::floor();
    a.materials = vec![first, material(0.8, 0.0)];
    a.material_indices = vec![0, 1];
    a
}

/// The depth layer of a 9x7 render of `arrays`.
fn depth_of(ctx: &Ctx, arrays: &Arrays) -> Vec<f32> {
    let scene = build(ctx, &arrays.desc()).unwrap();
    let mut s = small_settings();
    (s.width, s.height) = (9, 7);
    s.aovs = c"depth".as_ptr();
    let result = render(ctx, &scene, &s).unwrap();
    layer(ctx, &result, c"depth", 1)
}

#[test]
fn a_mask_material_from_arrays_cuts_a_hole_pixel_by_pixel() {
    let ctx = Ctx::new();
    let mut cut = material(0.8, 0.0);
    cut.base_color[3] = 0.3;
    cut.alpha_mode = restir_alpha_mode::RESTIR_ALPHA_MASK as u32;
    cut.alpha_cutoff = 0.5;
    let holed = depth_of(&ctx, &floor_with_first_triangle(cut));
    // The reference: the second triangle alone.
    let mut alone = Arrays::floor();
    alone.indices = vec![0, 3, 2];
    alone.material_indices = vec![0];
    let reference = depth_of(&ctx, &alone);
    let hits = |d: &[f32]| d.iter().map(|v| v.is_finite()).collect::<Vec<_>>();
    assert_eq!(
        hits(&holed),
        hits(&reference),
        "the cut-out triangle is still seen"
    );
    let opaque = depth_of(&ctx, &Arrays::floor());
    let extra = hits(&opaque)
        .iter()
        .zip(hits(&reference))
        .filter(|(o, r)| **o && !r)
        .count();
    assert!(
        extra >= 5,
        "the first triangle covers only {extra} pixels: the test proves nothing"
    );
    // Negative control: alpha above the cutoff keeps the triangle.
    cut.base_color[3] = 0.6;
    assert_eq!(
        hits(&depth_of(&ctx, &floor_with_first_triangle(cut))),
        hits(&opaque)
    );
    // Blend at alpha 0 passes every ray; a cutoff above 1 is a warning, a bad mode an error.
    cut.base_color[3] = 0.0;
    cut.alpha_mode = restir_alpha_mode::RESTIR_ALPHA_BLEND as u32;
    assert_eq!(
        hits(&depth_of(&ctx, &floor_with_first_triangle(cut))),
        hits(&reference)
    );
    cut.alpha_mode = restir_alpha_mode::RESTIR_ALPHA_MASK as u32;
    cut.alpha_cutoff = 1.5;
    let a = floor_with_first_triangle(cut);
    let scene = build(&ctx, &a.desc()).unwrap();
    // SAFETY: a live scene.
    assert_eq!(unsafe { restir_scene_warning_count(scene.0) }, 1);
    for (mode, cutoff, message) in [(3, 0.5, "alpha_mode 3"), (1, f32::NAN, "alpha_cutoff")] {
        cut.alpha_mode = mode;
        cut.alpha_cutoff = cutoff;
        let a = floor_with_first_triangle(cut);
        let e = build(&ctx, &a.desc()).err().expect("an error");
        assert_eq!(e.0, restir_result::RESTIR_INVALID_ARGUMENT);
        assert!(e.1.contains(message), "{}", e.1);
    }
}

#[test]
fn a_scene_desc_of_the_first_version_reads_materials_without_alpha() {
    let ctx = Ctx::new();
    let current = Arrays::floor();
    // The same materials at the first version's stride, with alpha fields that would cut
    // everything away if they were read.
    let v1 = std::mem::offset_of!(restir_material, alpha_mode);
    let mut cut = current.materials[0];
    cut.alpha_mode = restir_alpha_mode::RESTIR_ALPHA_MASK as u32;
    cut.alpha_cutoff = 2.0;
    let mut storage = vec![0u32; v1 / 4 + 2];
    // SAFETY: `storage` has room for `v1` bytes and a trailing (unread) alpha field.
    unsafe {
        std::ptr::copy_nonoverlapping(
            (&cut as *const restir_material).cast::<u8>(),
            storage.as_mut_ptr().cast::<u8>(),
            std::mem::size_of::<restir_material>().min(storage.len() * 4),
        )
    };
    let mut d = current.desc();
    d.struct_size = std::mem::offset_of!(restir_scene_desc, material_struct_size) as u32;
    d.material_struct_size = 12345;
    d.materials = storage.as_ptr().cast();
    let old = build(&ctx, &d).expect("a desc of the first version");
    let new = build(&ctx, &current.desc()).unwrap();
    let s = small_settings();
    let (mut a, mut b) = (vec![0f32; 8 * 6 * 4], vec![1f32; 8 * 6 * 4]);
    assert_eq!(
        render_buffer(&ctx, &old, &s, &mut a),
        restir_result::RESTIR_OK
    );
    assert_eq!(
        render_buffer(&ctx, &new, &s, &mut b),
        restir_result::RESTIR_OK
    );
    assert_eq!(
        a, b,
        "the first version's materials render as the current opaque ones"
    );
    assert!(a.iter().any(|&v| v > 0.0 && v != 1.0));

    // The current version's material stride is checked.
    for (size, code, message) in [
        (
            0,
            restir_result::RESTIR_INVALID_ARGUMENT,
            "material_struct_size is 0",
        ),
        (
            44,
            restir_result::RESTIR_INVALID_ARGUMENT,
            "material_struct_size 44",
        ),
        (64, restir_result::RESTIR_UNSUPPORTED, "newer"),
    ] {
        let mut d = current.desc();
        d.material_struct_size = size;
        let e = build(&ctx, &d).err().expect("an error");
        assert_eq!(e.0, code, "{size}: {}", e.1);
        assert!(e.1.contains(message), "{size}: {}", e.1);
    }
    // A first-version stride with the current desc works as well.
    let mut d = current.desc();
    d.material_struct_size = v1 as u32;
    d.materials = storage.as_ptr().cast();
    assert!(build(&ctx, &d).is_ok());
}

#[test]
fn init_functions_write_their_version_and_settings_default_stays_at_version_2() {
    let size = std::mem::size_of::<restir_render_settings>();
    let v2 = std::mem::offset_of!(restir_render_settings, restir_di);
    let mut bytes = vec![0xABu8; size + 8];
    // SAFETY: `bytes` holds more than a version-2 struct.
    let r = unsafe { restir_render_settings_default(bytes.as_mut_ptr().cast()) };
    assert_eq!(r, restir_result::RESTIR_OK);
    assert_eq!(
        u32::from_ne_bytes(bytes[..4].try_into().unwrap()) as usize,
        v2
    );
    assert!(
        bytes[v2..].iter().all(|&b| b == 0xAB),
        "written past version 2"
    );

    // A struct filled by the old function renders with the appended fields' defaults, whatever
    // they hold.
    let ctx = Ctx::new();
    let scene = build(&ctx, &Arrays::floor().desc()).unwrap();
    let reference = {
        let s = small_settings();
        let mut buf = vec![0f32; 8 * 6 * 4];
        assert_eq!(
            render_buffer(&ctx, &scene, &s, &mut buf),
            restir_result::RESTIR_OK
        );
        buf
    };
    let mut s = small_settings();
    s.struct_size = v2 as u32;
    s.aovs = c"no such aov".as_ptr();
    s.restir_di = ptr::NonNull::dangling().as_ptr();
    let mut buf = vec![0f32; 8 * 6 * 4];
    assert_eq!(
        render_buffer(&ctx, &scene, &s, &mut buf),
        restir_result::RESTIR_OK,
        "{}",
        ctx.error()
    );
    assert_eq!(buf, reference);

    // The init functions: exact versions only, nothing written otherwise.
    type Init<'a> = &'a dyn Fn(*mut u8, usize) -> restir_result;
    // SAFETY (all four): the callers below pass storage of at least the size given.
    let inits: [(&str, usize, Init); 4] = [
        ("settings", size, &|p, n| unsafe {
            restir_render_settings_init(p.cast(), n)
        }),
        (
            "di",
            std::mem::size_of::<restir_di_settings>(),
            &|p, n| unsafe { restir_di_settings_init(p.cast(), n) },
        ),
        (
            "gi",
            std::mem::size_of::<restir_gi_settings>(),
            &|p, n| unsafe { restir_gi_settings_init(p.cast(), n) },
        ),
        (
            "material",
            std::mem::size_of::<restir_material>(),
            &|p, n| unsafe { restir_material_init(p.cast(), n) },
        ),
    ];
    for (name, ours, init) in inits {
        for (asked, code) in [
            (ours + 8, restir_result::RESTIR_UNSUPPORTED),
            (3, restir_result::RESTIR_INVALID_ARGUMENT),
        ] {
            let mut bytes = vec![0xABu8; ours + 16];
            assert_eq!(
                init(bytes.as_mut_ptr(), asked),
                code,
                "{name} init with {asked} bytes"
            );
            assert!(
                bytes.iter().all(|&b| b == 0xAB),
                "{name}: written on failure"
            );
        }
        let mut bytes = vec![0xABu8; ours + 16];
        assert_eq!(init(bytes.as_mut_ptr(), ours), restir_result::RESTIR_OK);
        assert!(
            bytes[ours..].iter().all(|&b| b == 0xAB),
            "{name}: written past the struct"
        );
    }
    let mut m = std::mem::MaybeUninit::<restir_material>::uninit();
    // SAFETY: writable storage for one material.
    assert_eq!(
        unsafe { restir_material_init(m.as_mut_ptr(), std::mem::size_of::<restir_material>()) },
        restir_result::RESTIR_OK
    );
    // SAFETY: fully written.
    let m = unsafe { m.assume_init() };
    let d = crate::materials::Material::default();
    assert_eq!(
        (m.base_color, m.metallic, m.roughness, m.alpha_mode),
        (d.base_color.into(), d.metallic, d.roughness, 0)
    );
}

#[test]
fn the_readme_states_the_c_settings_defaults() {
    use crate::integrators::PathSettings;
    use crate::sampling::sampler::SamplerKind;
    let readme = include_str!("../../../README.md");
    let section = &readme[readme.find("## C and C++").expect("the README's C section")..];
    let last_cell = |field: &str| -> String {
        let line = section
            .lines()
            .find(|l| l.starts_with(&format!("| {field} |")))
            .unwrap_or_else(|| panic!("the README's settings table has no row {field}"));
        let cells: Vec<&str> = line.trim_matches('|').split('|').collect();
        cells.last().unwrap().trim().to_string()
    };
    let d = default_settings();
    let path = PathSettings::default();
    let env = EnvironmentSettings::default();
    for (field, value) in [
        ("`width`, `height`", format!("{}, {}", d.width, d.height)),
        ("`spp`", d.spp.to_string()),
        ("`time_seconds`", d.time_seconds.to_string()),
        ("`seed`", d.seed.to_string()),
        ("`threads`", d.threads.to_string()),
        ("`max_depth`", path.max_depth.to_string()),
        ("`light_sampler`", {
            let di = crate::integrators::RestirDiSettings::default().light_sampler;
            assert_eq!(
                path.light_sampler, di,
                "the README states one default for all"
            );
            format!(
                "default: {di} for every part (next-event estimation on paths, ReSTIR DI's \
                     light candidates)"
            )
        }),
        ("`sampler`", SamplerKind::default().name().to_string()),
        ("`env`, `background`", "NULL, NULL".to_string()),
        ("`env_strength`", env.strength.to_string()),
        ("`env_rotate_degrees`", env.rotate_degrees.to_string()),
        (
            "`emitter_sampling`",
            EmitterSampling::default().name().to_string(),
        ),
    ] {
        assert_eq!(last_cell(field), value, "README: the default of {field}");
    }
    assert_eq!(d.max_depth, path.max_depth);
}
