//! What both benchmarks share: the settings of an equal-time measurement, a scene prepared for
//! it (world, camera, surface mask and the path-traced reference in two halves), and one
//! equal-time render of an integrator measured against that reference.

use restir::film::{self, FilmError, Image};
use restir::integrators::{self, Budget, IntegratorSettings, RenderOutput, RenderSettings};
use restir::scene::{self, Camera, Scene};
use restir::world::World;

use super::measure::{
    derive_seed, half_reference_rel_mse, rel_mse_masked, surface_mask, ReferenceInfo, Run,
    GI_PASSES, PASSES, SURFACE_MASK_RAYS_PER_SIDE,
};
use super::BenchError;

/// The settings both benchmarks share: image, time budget, reference, seeds, threads and
/// repeats. The defaults are those of `restir bench` (and of `restir bench --gi`).
#[derive(Clone, Debug, PartialEq)]
pub struct EqualTimeSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Seconds each method renders per repeat.
    pub seconds: f64,
    /// Samples per pixel of the reference (split in two halves; must be even).
    pub reference_spp: u32,
    /// Seed of the renders.
    pub seed: u64,
    /// Worker threads; 0 uses every core.
    pub threads: usize,
    /// Equal-time measurements per method and scene (median reported).
    pub repeat: u32,
}

impl Default for EqualTimeSettings {
    fn default() -> Self {
        EqualTimeSettings {
            width: 160,
            height: 90,
            seconds: 3.0,
            reference_spp: 2048,
            seed: 0,
            threads: 0,
            repeat: 1,
        }
    }
}

impl EqualTimeSettings {
    /// Checks every setting's range.
    pub fn validate(&self) -> Result<(), BenchError> {
        let bad = |m: String| Err(BenchError::InvalidSetting(m));
        if self.width == 0 || self.height == 0 {
            return bad(format!("image size {}x{}", self.width, self.height));
        }
        if !(self.seconds > 0.0 && self.seconds.is_finite()) {
            return bad(format!("{} seconds per method", self.seconds));
        }
        if self.reference_spp < 2 || self.reference_spp % 2 != 0 {
            return bad(format!(
                "reference spp {} must be even and at least 2 (two halves)",
                self.reference_spp
            ));
        }
        if self.repeat == 0 {
            return bad("repeat must be at least 1".into());
        }
        Ok(())
    }

    /// The seed of every equal-time render of repeat `repeat` (the same for every method).
    pub fn run_seed(&self, repeat: u32) -> u64 {
        derive_seed(self.seed, 0, u64::from(repeat))
    }
}

/// A scene ready to be measured: its world and camera, the surface pixels, and the reference.
pub struct PreparedScene {
    /// The scene's name in the log, the tables and errors (e.g. `1000 lights`).
    pub label: String,
    /// The scene's ray-tracing structure.
    pub world: World,
    /// The camera every render uses: the scene's first, or one framing its bounds.
    pub camera: Camera,
    /// The reference image: the mean of its two halves.
    pub reference: Image,
    /// What the reference took and its own error.
    pub info: ReferenceInfo,
    /// The surface pixels ([`surface_mask`]), row-major.
    pub mask: Vec<bool>,
}

impl PreparedScene {
    /// Builds the world of `scene` and renders its reference with `reference` (an integrator
    /// converging to the image every measured method converges to) as two independent halves of
    /// `settings.reference_spp / 2` samples each, with seeds of their own (roles 1 and 2 of
    /// [`derive_seed`]), so that the reference's noise is independent of every measured image.
    pub fn new(
        label: String,
        scene: Scene,
        reference: &IntegratorSettings,
        settings: &EqualTimeSettings,
    ) -> Result<PreparedScene, BenchError> {
        let camera = scene::select_camera(&scene.cameras, None, &scene.bounds())
            .unwrap_or_else(|_| Camera::framing(&scene.bounds()));
        let world = World::new(scene).map_err(|source| BenchError::World {
            scene: label.clone(),
            source,
        })?;
        let mask = surface_mask(
            &world,
            &camera,
            settings.width,
            settings.height,
            SURFACE_MASK_RAYS_PER_SIDE,
        );
        let half = Budget::Samples(settings.reference_spp / 2);
        let render_half = |role| {
            render(
                &world,
                &camera,
                &label,
                reference,
                half,
                derive_seed(settings.seed, role, 0),
                "reference",
                settings,
            )
        };
        let (a, b) = (render_half(1)?, render_half(2)?);
        let (rel_mse, image) = half_reference_rel_mse(&a.image, &b.image, None)
            .map_err(compare_error(&label, "reference halves"))?;
        let (rel_mse_surfaces, _) = half_reference_rel_mse(&a.image, &b.image, Some(&mask))
            .map_err(compare_error(&label, "reference halves"))?;
        let surfaces = mask.iter().filter(|&&m| m).count();
        let info = ReferenceInfo {
            spp: settings.reference_spp,
            seconds: a.stats.seconds + b.stats.seconds,
            rel_mse,
            rel_mse_surfaces,
            surface_fraction: surfaces as f64 / mask.len().max(1) as f64,
        };
        Ok(PreparedScene {
            label,
            world,
            camera,
            reference: image,
            info,
            mask,
        })
    }

    /// One equal-time measurement: `integrator` renders for `settings.seconds` with the seed of
    /// `repeat` ([`EqualTimeSettings::run_seed`]), and its image is compared with the reference
    /// over every pixel and over the surface pixels.
    pub fn measure(
        &self,
        integrator: &IntegratorSettings,
        repeat: u32,
        what: &str,
        settings: &EqualTimeSettings,
    ) -> Result<Run, BenchError> {
        let out = render(
            &self.world,
            &self.camera,
            &self.label,
            integrator,
            Budget::Seconds(settings.seconds),
            settings.run_seed(repeat),
            what,
            settings,
        )?;
        let rel_mse =
            film::rel_mse(&out.image, &self.reference).map_err(compare_error(&self.label, what))?;
        let rel_mse_surfaces = rel_mse_masked(&out.image, &self.reference, &self.mask)
            .map_err(compare_error(&self.label, what))?;
        Ok(Run {
            rel_mse,
            rel_mse_surfaces,
            iterations: out.stats.iterations,
            seconds: out.stats.seconds,
            restir_di: out.restir_di,
            restir_gi: out.restir_gi,
        })
    }

    /// The log line of the finished reference.
    pub fn reference_line(&self) -> String {
        let r = &self.info;
        format!(
            "{}: reference {} spp in {:.1} s, own relMSE {:.3e} (surfaces {:.3e}, {:.0}% of the pixels)",
            self.label,
            r.spp,
            r.seconds,
            r.rel_mse,
            r.rel_mse_surfaces,
            100.0 * r.surface_fraction
        )
    }

    /// The log line of one measurement: `run` of `what` in repeat `repeat` (0-based), with its
    /// passes' milliseconds per iteration when it is a ReSTIR render.
    pub fn run_line(&self, what: &str, repeat: u32, run: &Run) -> String {
        format!(
            "{}: {what} (repeat {}): relMSE {:.3e} (surfaces {:.3e}), {} iterations, {:.1} ms/iteration{}",
            self.label,
            repeat + 1,
            run.rel_mse,
            run.rel_mse_surfaces,
            run.iterations,
            1e3 * run.seconds_per_iteration(),
            format_passes(run)
        )
    }
}

/// Renders `world` through `camera` with `integrator` for `budget` with `seed`; `label` (the
/// scene) and `what` (the render) name it in errors.
#[allow(clippy::too_many_arguments)]
fn render(
    world: &World,
    camera: &Camera,
    label: &str,
    integrator: &IntegratorSettings,
    budget: Budget,
    seed: u64,
    what: &str,
    settings: &EqualTimeSettings,
) -> Result<RenderOutput, BenchError> {
    let s = RenderSettings {
        width: settings.width,
        height: settings.height,
        budget,
        seed,
        threads: settings.threads,
        camera: camera.clone(),
        aovs: Default::default(),
        integrator: integrator.clone(),
        sampler: Default::default(),
    };
    integrators::render(world, &s, &mut |_| true).map_err(|source| BenchError::Render {
        scene: label.to_string(),
        what: what.to_string(),
        source,
    })
}

/// Maps a comparison error of `what` on the scene `label` into a [`BenchError`].
fn compare_error(label: &str, what: &str) -> impl FnOnce(FilmError) -> BenchError {
    let (scene, what) = (label.to_string(), what.to_string());
    move |source| BenchError::Compare {
        scene,
        what,
        source,
    }
}

/// ` (G-buffer 1.20, candidates 3.40, ...; GI initial 5.10, ... ms)`: the passes' milliseconds
/// per iteration of one run, for the log; empty for the path tracer.
fn format_passes(run: &Run) -> String {
    let n = f64::from(run.iterations.max(1));
    let Some(di) = run.restir_di else {
        return String::new();
    };
    let ms = |s: f64| 1e3 * s / n;
    let mut parts: Vec<String> = PASSES
        .iter()
        .map(|(name, pass)| format!("{name} {:.2}", ms(pass(&di.pass_seconds))))
        .collect();
    if let Some(gi) = run.restir_gi {
        parts.extend(
            GI_PASSES
                .iter()
                .map(|(name, pass)| format!("{name} {:.2}", ms(pass(&gi.pass_seconds)))),
        );
    }
    format!(" ({} ms)", parts.join(", "))
}
