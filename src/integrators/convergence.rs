//! The statistical harness of the ReSTIR unbiasedness tests (DI's and GI's): a path-traced
//! reference, many independent short runs of the integrator under test, and two-sided z-tests
//! of the mean luminance over the frame and its four quadrants.
//!
//! Pixels that see an emitter directly are left out of the regions (identical in both renderers
//! and much brighter, they would dilute a bias in the reflected light). Variances come from
//! independent runs (different seeds), never from the correlated iterations of one run: spatial
//! reuse and temporal reuse correlate every pixel of one run, so many short runs on a small image
//! are far more precise per unit of work than a few long ones. Each comparison is a z-test at
//! |z| < [`Z_LIMIT`] (α ≈ 1e-4 per region under a normal, 5e-4 for the five regions of a
//! configuration), and an unbiased configuration must reach a relative standard error below
//! [`MAX_REL_SE`] on the frame, so that a 1% bias is at least 4.5 σ away and is caught.

use glam::Vec3;
use rayon::prelude::*;

use crate::film::{AovSet, Image};
use crate::integrators::iteration::View;
use crate::integrators::render::{render, Budget, IntegratorSettings, RenderSettings};
use crate::integrators::PathSettings;
use crate::lights::luminance;
use crate::sampling::sampler::SamplerKind;
use crate::scene::{Camera, Scene};
use crate::world::World;

/// Image side of every run, in pixels.
pub const SIZE: u32 = 16;
/// Largest accepted |z| of one region.
pub const Z_LIMIT: f64 = 3.9;
/// Largest accepted relative standard error of the frame's comparison.
pub const MAX_REL_SE: f64 = 0.0022;
/// Independent path-tracer runs of the reference.
pub const REF_RUNS: u64 = 16;
/// Samples per pixel of each reference run.
pub const REF_SPP: u32 = 1024;

/// What a comparison measures: the whole radiance, or the indirect layer only.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Layer {
    /// The colour channels.
    Radiance,
    /// The `indirect` AOV.
    Indirect,
}

impl Layer {
    /// The AOVs a film needs to record this layer.
    pub fn aovs(self) -> AovSet {
        match self {
            Layer::Radiance => AovSet::EMPTY,
            Layer::Indirect => AovSet::EMPTY.with(crate::film::Aov::Indirect),
        }
    }

    /// Per-pixel luminance of this layer of `image`.
    pub fn luminance(self, image: &Image) -> Vec<f64> {
        let names: [&str; 3] = match self {
            Layer::Radiance => ["R", "G", "B"],
            Layer::Indirect => ["indirect.R", "indirect.G", "indirect.B"],
        };
        let c = names.map(|n| &image.channel(n).expect("the layer's channels").data);
        (0..c[0].len())
            .map(|i| luminance(Vec3::new(c[0][i], c[1][i], c[2][i])) as f64)
            .collect()
    }
}

/// `camera` moved to its right by 1% of the scene's size and turned left by 1°.
pub fn moved(camera: &Camera, scene: &Scene) -> Camera {
    let b = scene.bounds();
    let offset = 0.01 * (b.max - b.min).length();
    let mut c = camera.clone();
    c.world_from_camera = c.world_from_camera
        * glam::Affine3A::from_translation(Vec3::new(offset, 0.0, 0.0))
        * glam::Affine3A::from_rotation_y(0.0175);
    c
}

/// Render settings of one run of the harness: SIZE², `spp` iterations, every thread, the
/// default sampler.
pub fn settings_for(
    scene: &Scene,
    integrator: IntegratorSettings,
    spp: u32,
    seed: u64,
) -> RenderSettings {
    RenderSettings {
        width: SIZE,
        height: SIZE,
        budget: Budget::Samples(spp),
        seed,
        threads: 0,
        camera: scene.cameras[0].clone(),
        aovs: AovSet::default(),
        integrator,
        sampler: SamplerKind::default(),
    }
}

/// The regions tested: the whole frame and its quadrants, as pixel masks.
pub fn regions(mask: &[bool]) -> Vec<(&'static str, Vec<bool>)> {
    let n = SIZE as usize;
    let half = n / 2;
    let quadrant = |qx: usize, qy: usize| -> Vec<bool> {
        (0..n * n)
            .map(|i| mask[i] && (i % n) / half == qx && (i / n) / half == qy)
            .collect()
    };
    vec![
        ("frame", mask.to_vec()),
        ("top left", quadrant(0, 0)),
        ("top right", quadrant(1, 0)),
        ("bottom left", quadrant(0, 1)),
        ("bottom right", quadrant(1, 1)),
    ]
}

/// Mean and standard error over runs of the regional mean.
pub fn region_stats(runs: &[Vec<f64>], region: &[bool]) -> (f64, f64) {
    let values: Vec<f64> = runs
        .iter()
        .map(|img| {
            let (mut s, mut k) = (0.0, 0usize);
            for (v, &m) in img.iter().zip(region) {
                if m {
                    s += v;
                    k += 1;
                }
            }
            s / k.max(1) as f64
        })
        .collect();
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// The reference: the path tracer, REF_RUNS independent runs of `spp` samples (each the mean
/// over the camera path of `spp` samples per camera), of one layer.
pub struct Reference {
    /// The scene's world.
    pub world: World,
    /// The scene (for its cameras).
    pub scene_for_camera: Scene,
    /// The camera path, one per iteration in turn.
    pub cameras: Vec<Camera>,
    /// Per-pixel luminance of each reference run.
    pub runs: Vec<Vec<f64>>,
    /// The pixels tested (those that never see an emitter directly).
    pub mask: Vec<bool>,
    /// The layer compared.
    pub layer: Layer,
}

/// The reference of `layer` by the path tracer with `path` settings and independent random
/// numbers, for a camera that moves along `cameras`, one per iteration in turn.
pub fn reference_along(
    scene: Scene,
    cameras: Vec<Camera>,
    spp: u32,
    path: PathSettings,
    layer: Layer,
) -> Reference {
    let world = World::new(scene.clone()).expect("world");
    reference_in(world, scene, cameras, spp, path, layer)
}

/// [`reference_along`] in a world already built from `scene` (for example with an environment
/// set on it).
pub fn reference_in(
    world: World,
    scene: Scene,
    cameras: Vec<Camera>,
    spp: u32,
    path: PathSettings,
    layer: Layer,
) -> Reference {
    let pt = IntegratorSettings::Path(path);
    let runs: Vec<Vec<f64>> = (0..REF_RUNS)
        .map(|seed| {
            let mut mean = vec![0.0; (SIZE * SIZE) as usize];
            for camera in &cameras {
                let mut s = settings_for(&scene, pt.clone(), spp, 1000 + seed);
                // The reference shares no code with the samplers under test: independent
                // numbers, whatever the default.
                s.sampler = SamplerKind::Independent;
                s.camera = camera.clone();
                s.aovs = layer.aovs();
                let image = render(&world, &s, &mut |_| true).expect("render").image;
                for (m, v) in mean.iter_mut().zip(layer.luminance(&image)) {
                    *m += v / cameras.len() as f64;
                }
            }
            mean
        })
        .collect();
    // Pixels that see an emitter directly (from any camera, at any of 64 jitters) are left out:
    // identical in both renderers and much brighter, they would dilute a bias in the reflected
    // light, and partly covered ones are the noisiest pixels of the image.
    let mut sees_emitter = vec![false; (SIZE * SIZE) as usize];
    let mut texels = vec![Default::default(); sees_emitter.len()];
    for camera in &cameras {
        let view = View {
            width: SIZE,
            height: SIZE,
            seed: 77,
            camera,
            sampler: SamplerKind::default(),
        };
        for iteration in 0..64 {
            crate::integrators::gbuffer::build(&world, &view, iteration, &mut texels);
            for (seen, t) in sees_emitter.iter_mut().zip(&texels) {
                *seen |= t.emission.max_element() > 0.0;
            }
        }
    }
    let mask = sees_emitter.iter().map(|&seen| !seen).collect();
    Reference {
        world,
        scene_for_camera: scene,
        cameras,
        runs,
        mask,
        layer,
    }
}

/// Compares `runs` (per-pixel luminance of independent runs) with the reference in every
/// region; returns the worst |z|, the frame's relative error and a report line per failing
/// region. When `checked` (an unbiased mode), the frame's relative standard error must be below
/// `max_rel_se`.
pub fn compare_runs(
    r: &Reference,
    runs: &[Vec<f64>],
    checked: bool,
    max_rel_se: f64,
) -> (f64, f64, Vec<String>) {
    let mut worst = 0.0f64;
    let mut frame_rel = 0.0;
    let mut failures = Vec::new();
    for (name, region) in regions(&r.mask) {
        let (m_ref, se_ref) = region_stats(&r.runs, &region);
        let (m, se) = region_stats(runs, &region);
        let z = (m - m_ref) / (se * se + se_ref * se_ref).sqrt();
        worst = worst.max(z.abs());
        if name == "frame" {
            frame_rel = (m - m_ref) / m_ref;
            let se_total = (se * se + se_ref * se_ref).sqrt();
            println!(
                "frame: path tracer {m_ref:.5} ± {se_ref:.2e}, ReSTIR {m:.5} ± {se:.2e} \
                 (relative standard error {:.3}%)",
                100.0 * se_total / m_ref
            );
            // The precision that makes a 1% bias visible is required of the unbiased modes.
            assert!(
                !checked || se_total < max_rel_se * m_ref,
                "the comparison is too noisy: relative standard error {:.3}%, expected below {}%",
                100.0 * se_total / m_ref,
                100.0 * max_rel_se
            );
        }
        if z.abs() >= Z_LIMIT {
            failures.push(format!(
                "{name}: expected {m_ref:.5} ± {se_ref:.1e} (path tracer), got {m:.5} ± {se:.1e} \
                 (z = {z:.2}, relative error {:+.3}%)",
                100.0 * (m - m_ref) / m_ref
            ));
        }
    }
    (worst, frame_rel, failures)
}

/// Mean and standard error over `runs` independent renders (seeds 0, 1, ...) of `iterations`
/// each of the frame's mean luminance.
pub fn frame_means(
    world: &World,
    scene: &Scene,
    integrator: IntegratorSettings,
    iterations: u32,
    runs: u64,
) -> (f64, f64) {
    let means: Vec<f64> = (0..runs)
        .into_par_iter()
        .map(|seed| {
            let s = settings_for(scene, integrator.clone(), iterations, seed);
            let image = render(world, &s, &mut |_| true).expect("render").image;
            let l = Layer::Radiance.luminance(&image);
            l.iter().sum::<f64>() / l.len() as f64
        })
        .collect();
    let n = means.len() as f64;
    let mean = means.iter().sum::<f64>() / n;
    let se = (means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    (mean, se)
}
