//! The many-light benchmark behind `restir bench`: equal-time error of ReSTIR DI against the
//! path tracer on [`many_lights`](restir::scene::generate::many_lights) scenes.
//!
//! For every light count the benchmark
//! 1. renders a converged reference with the path tracer at `max_depth = 1` (direct lighting,
//!    power light selection) as two independent halves of `reference_spp / 2` samples each; the
//!    reference is their mean, and its own relMSE is estimated from their difference
//!    ([`half_reference_rel_mse`]);
//! 2. renders each [`Method`] for `seconds` ([`Budget::Seconds`]) and measures its relMSE
//!    against the reference, `repeat` times with different seeds (the median is reported);
//! 3. reports iterations done, time per iteration, and the ratio of each method's error to that
//!    of the power-selection path tracer.
//!
//! # Reference noise
//! A test image `t` and the reference `r` are independent, so the expected relMSE measured
//! against `r` is the true one plus the reference's own (to first order in the noise). The
//! report therefore gives the measured relMSE and the relMSE with the reference's estimate
//! subtracted; ratios use the latter, and the report says how large the reference's share is.
//!
//! # Seeds
//! Every method of one repeat renders with the same seed, derived from the benchmark seed and the
//! repeat index; the two reference halves use seeds of their own, so reference noise is
//! independent of every test image. All images are deterministic; only the number of
//! iterations an equal-time run completes depends on the machine.
//!
//! # Files
//! The benchmark is part of the `restir` binary only (the library and its C ABI do not ship
//! it): this file holds the settings, the methods and the run; `measure` the results of the
//! renders and the error estimates; `report` the machine description and the Markdown results
//! file.

mod measure;
mod report;

pub use measure::{
    derive_seed, half_reference_rel_mse, rel_mse_masked, surface_mask, LightCountResult,
    MethodResult, ReferenceInfo, Run, PASSES, SURFACE_MASK_RAYS_PER_SIDE,
};
pub use report::{BenchReport, MachineInfo};

use std::fmt;
use std::time::Instant;

use restir::film::{self, FilmError};
use restir::integrators::{
    self, BiasCorrection, Budget, IntegratorSettings, PathSettings, RenderError, RenderOutput,
    RenderSettings, RestirDiError, RestirDiPassSeconds, RestirDiSettings,
};
use restir::lights::LightSamplerKind;
use restir::scene::{self, generate};
use restir::world::{World, WorldError};

/// Errors of the benchmark.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A setting out of range.
    #[error("invalid benchmark setting: {0}")]
    InvalidSetting(String),
    /// The base ReSTIR DI settings of the ReSTIR rows are out of range.
    #[error("invalid ReSTIR DI settings of the benchmark: {0}")]
    Restir(#[from] RestirDiError),
    /// Building a scene's ray-tracing structure failed.
    #[error("{lights} lights: {source}")]
    World {
        /// The light count of the scene.
        lights: usize,
        /// The cause.
        source: WorldError,
    },
    /// A render failed.
    #[error("{lights} lights, {what}: {source}")]
    Render {
        /// The light count of the scene.
        lights: usize,
        /// Which render.
        what: String,
        /// The cause.
        source: RenderError,
    },
    /// Comparing images failed (a NaN or infinite pixel).
    #[error("{lights} lights, {what}: {source}")]
    Compare {
        /// The light count of the scene.
        lights: usize,
        /// Which comparison.
        what: String,
        /// The cause.
        source: FilmError,
    },
}

/// The settings of one benchmark run. The defaults are those of `restir bench`.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchSettings {
    /// Emissive triangle counts of the scenes.
    pub lights: Vec<usize>,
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
    /// Seed of the scene generator.
    pub scene_seed: u64,
    /// Worker threads; 0 uses every core.
    pub threads: usize,
    /// Equal-time measurements per method and light count (median reported).
    pub repeat: u32,
    /// The ReSTIR DI settings of the RIS and ReSTIR rows (see [`Method::integrator`]); each
    /// ReSTIR row overrides `bias_correction`.
    pub restir: RestirDiSettings,
}

impl Default for BenchSettings {
    fn default() -> Self {
        BenchSettings {
            lights: vec![1_000, 32_000, 1_000_000],
            width: 160,
            height: 90,
            seconds: 3.0,
            reference_spp: 2048,
            seed: 0,
            scene_seed: 1,
            threads: 0,
            repeat: 1,
            restir: RestirDiSettings::default(),
        }
    }
}

/// Largest accepted light count (memory bounds the generator).
pub const MAX_LIGHTS: usize = 50_000_000;

impl BenchSettings {
    /// Checks every setting's range.
    pub fn validate(&self) -> Result<(), BenchError> {
        let bad = |m: String| Err(BenchError::InvalidSetting(m));
        if self.lights.is_empty() {
            return bad("no light counts".into());
        }
        if let Some(n) = self.lights.iter().find(|&&n| n == 0 || n > MAX_LIGHTS) {
            return bad(format!("light count {n} outside 1 to {MAX_LIGHTS}"));
        }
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
        for method in self.methods() {
            if let IntegratorSettings::RestirDi(r) = method.integrator(&self.restir) {
                r.validate()?;
            }
        }
        Ok(())
    }

    /// True when [`restir`](Self::restir) equals [`RestirDiSettings::default`] in everything
    /// but `bias_correction` (which the ReSTIR rows choose themselves).
    pub fn restir_is_default(&self) -> bool {
        let d = RestirDiSettings::default();
        RestirDiSettings {
            bias_correction: d.bias_correction,
            ..self.restir.clone()
        } == d
    }

    /// The methods this benchmark measures, in table order: every [`Method::ALL`] entry, with
    /// [`Method::RestirPairwiseDefaults`] only when [`restir`](Self::restir) is not the default
    /// (otherwise it would repeat [`Method::RestirPairwise`]).
    pub fn methods(&self) -> Vec<Method> {
        let with_defaults = !self.restir_is_default();
        Method::ALL
            .into_iter()
            .filter(|&m| with_defaults || m != Method::RestirPairwiseDefaults)
            .collect()
    }
}

/// The methods compared, in table order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// Path tracer, `max_depth = 1`, uniform light selection.
    PathUniform,
    /// Path tracer, `max_depth = 1`, power light selection (the baseline of the ratios).
    PathPower,
    /// Plain RIS with M candidates: ReSTIR DI without temporal, spatial or visibility reuse.
    Ris,
    /// ReSTIR DI, bias correction `none` (1/M weights; biased).
    RestirNone,
    /// ReSTIR DI, bias correction `talbot`.
    RestirTalbot,
    /// ReSTIR DI, bias correction `pairwise`.
    RestirPairwise,
    /// ReSTIR DI at [`RestirDiSettings::default`] (pairwise), whatever the benchmark's base
    /// settings; measured only when they differ from the defaults.
    RestirPairwiseDefaults,
}

impl Method {
    /// Every method, in table order.
    pub const ALL: [Method; 7] = [
        Method::PathUniform,
        Method::PathPower,
        Method::Ris,
        Method::RestirNone,
        Method::RestirTalbot,
        Method::RestirPairwise,
        Method::RestirPairwiseDefaults,
    ];

    /// The method's name in the table.
    pub fn name(self) -> &'static str {
        match self {
            Method::PathUniform => "path, uniform",
            Method::PathPower => "path, power",
            Method::Ris => "RIS (no reuse)",
            Method::RestirNone => "ReSTIR DI, none",
            Method::RestirTalbot => "ReSTIR DI, talbot",
            Method::RestirPairwise => "ReSTIR DI, pairwise",
            Method::RestirPairwiseDefaults => "ReSTIR DI, pairwise, defaults",
        }
    }

    /// True for the ReSTIR DI rows (reuse as configured, a bias correction of their own); false
    /// for the path tracers and RIS.
    pub fn is_restir(self) -> bool {
        matches!(
            self,
            Method::RestirNone
                | Method::RestirTalbot
                | Method::RestirPairwise
                | Method::RestirPairwiseDefaults
        )
    }

    /// The integrator settings of the method. The path tracers use `max_depth = 1` and ignore
    /// `restir`; RIS is `restir` with temporal, spatial and visibility reuse off; the ReSTIR
    /// rows are `restir` with their own `bias_correction`, except
    /// [`RestirPairwiseDefaults`](Method::RestirPairwiseDefaults), which is
    /// [`RestirDiSettings::default`].
    pub fn integrator(self, restir: &RestirDiSettings) -> IntegratorSettings {
        let path = |light_sampler| {
            IntegratorSettings::Path(PathSettings {
                max_depth: 1,
                light_sampler,
                ..PathSettings::default()
            })
        };
        let with_bias_correction = |bias_correction| {
            IntegratorSettings::RestirDi(RestirDiSettings {
                bias_correction,
                ..restir.clone()
            })
        };
        match self {
            Method::PathUniform => path(LightSamplerKind::Uniform),
            Method::PathPower => path(LightSamplerKind::Power),
            Method::Ris => IntegratorSettings::RestirDi(RestirDiSettings {
                temporal: false,
                spatial_passes: 0,
                visibility_reuse: false,
                ..restir.clone()
            }),
            Method::RestirNone => with_bias_correction(BiasCorrection::None),
            Method::RestirTalbot => with_bias_correction(BiasCorrection::Talbot),
            Method::RestirPairwise => with_bias_correction(BiasCorrection::Pairwise),
            Method::RestirPairwiseDefaults => {
                IntegratorSettings::RestirDi(RestirDiSettings::default())
            }
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Runs the benchmark. `log` receives one line per finished render (for progress output).
pub fn run(
    settings: &BenchSettings,
    command_line: &str,
    log: &mut dyn FnMut(&str),
) -> Result<BenchReport, BenchError> {
    settings.validate()?;
    let start = Instant::now();
    let mut machine = MachineInfo::detect();
    let mut results = Vec::with_capacity(settings.lights.len());
    for &lights in &settings.lights {
        let scene = generate::many_lights(lights, settings.scene_seed);
        let camera = scene::select_camera(&scene.cameras, None, &scene.bounds())
            .unwrap_or_else(|_| scene::Camera::framing(&scene.bounds()));
        let world = World::new(scene).map_err(|source| BenchError::World { lights, source })?;
        machine.embree_version = world.embree_version().to_string();
        let render = |integrator: IntegratorSettings,
                      budget: Budget,
                      seed: u64,
                      what: &str|
         -> Result<RenderOutput, BenchError> {
            let s = RenderSettings {
                width: settings.width,
                height: settings.height,
                budget,
                seed,
                threads: settings.threads,
                camera: camera.clone(),
                aovs: Default::default(),
                integrator,
            };
            integrators::render(&world, &s, &mut |_| true).map_err(|source| BenchError::Render {
                lights,
                what: what.to_string(),
                source,
            })
        };
        // 1. The reference, as two independent halves.
        let half = Budget::Samples(settings.reference_spp / 2);
        let reference_method = Method::PathPower.integrator(&settings.restir);
        let a = render(
            reference_method.clone(),
            half,
            derive_seed(settings.seed, 1, 0),
            "reference",
        )?;
        let b = render(
            reference_method,
            half,
            derive_seed(settings.seed, 2, 0),
            "reference",
        )?;
        let compare_error = |what: &str| {
            let what = what.to_string();
            move |source| BenchError::Compare {
                lights,
                what,
                source,
            }
        };
        let mask = surface_mask(
            &world,
            &camera,
            settings.width,
            settings.height,
            SURFACE_MASK_RAYS_PER_SIDE,
        );
        let (ref_rel_mse, reference) = half_reference_rel_mse(&a.image, &b.image, None)
            .map_err(compare_error("reference halves"))?;
        let (ref_rel_mse_surfaces, _) = half_reference_rel_mse(&a.image, &b.image, Some(&mask))
            .map_err(compare_error("reference halves"))?;
        let reference_info = ReferenceInfo {
            spp: settings.reference_spp,
            seconds: a.stats.seconds + b.stats.seconds,
            rel_mse: ref_rel_mse,
            rel_mse_surfaces: ref_rel_mse_surfaces,
            surface_fraction: mask.iter().filter(|&&m| m).count() as f64 / mask.len().max(1) as f64,
        };
        log(&format!(
            "{lights} lights: reference {} spp in {:.1} s, own relMSE {:.3e} (surfaces {:.3e}, {:.0}% of the pixels)",
            reference_info.spp,
            reference_info.seconds,
            reference_info.rel_mse,
            reference_info.rel_mse_surfaces,
            100.0 * reference_info.surface_fraction
        ));
        // 2. Equal-time renders.
        let measured = settings.methods();
        let mut methods = Vec::with_capacity(measured.len());
        for method in measured {
            let mut runs = Vec::with_capacity(settings.repeat as usize);
            for repeat in 0..settings.repeat {
                let out = render(
                    method.integrator(&settings.restir),
                    Budget::Seconds(settings.seconds),
                    derive_seed(settings.seed, 0, u64::from(repeat)),
                    method.name(),
                )?;
                let rel_mse =
                    film::rel_mse(&out.image, &reference).map_err(compare_error(method.name()))?;
                let rel_mse_surfaces = rel_mse_masked(&out.image, &reference, &mask)
                    .map_err(compare_error(method.name()))?;
                let run = Run {
                    rel_mse,
                    rel_mse_surfaces,
                    iterations: out.stats.iterations,
                    seconds: out.stats.seconds,
                    restir_di: out.restir_di,
                };
                let passes = run
                    .restir_di
                    .map(|r| format_passes(&r.pass_seconds, run.iterations))
                    .unwrap_or_default();
                log(&format!(
                    "{lights} lights: {method} (repeat {}): relMSE {rel_mse:.3e} (surfaces {rel_mse_surfaces:.3e}), {} iterations, {:.1} ms/iteration{passes}",
                    repeat + 1,
                    run.iterations,
                    1e3 * run.seconds_per_iteration()
                ));
                runs.push(run);
            }
            methods.push(MethodResult { method, runs });
        }
        results.push(LightCountResult {
            lights,
            reference: reference_info,
            methods,
        });
    }
    Ok(BenchReport {
        settings: settings.clone(),
        machine,
        command_line: command_line.to_string(),
        seconds: start.elapsed().as_secs_f64(),
        results,
    })
}

/// ` (G-buffer 1.20, candidates 3.40, ... ms)`: the passes' milliseconds per iteration of one
/// run, for the log.
fn format_passes(p: &RestirDiPassSeconds, iterations: u32) -> String {
    let n = f64::from(iterations.max(1));
    let parts: Vec<String> = PASSES
        .iter()
        .map(|(name, pass)| format!("{name} {:.2}", 1e3 * pass(p) / n))
        .collect();
    format!(" ({} ms)", parts.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn methods_follow_the_base_restir_settings() {
        let d = BenchSettings::default();
        assert!(d.restir_is_default());
        assert_eq!(d.methods(), Method::ALL[..6].to_vec());
        // The rows choose their bias correction: a base differing only there is the default.
        let talbot = BenchSettings {
            restir: RestirDiSettings {
                bias_correction: BiasCorrection::Talbot,
                ..RestirDiSettings::default()
            },
            ..BenchSettings::default()
        };
        assert_eq!(talbot.methods(), d.methods());
        let base = RestirDiSettings {
            candidates: 8,
            temporal: false,
            radius: 8.0,
            ..RestirDiSettings::default()
        };
        let s = BenchSettings {
            restir: base.clone(),
            ..BenchSettings::default()
        };
        assert_eq!(s.methods(), Method::ALL.to_vec());
        let restir_of = |m: Method| match m.integrator(&base) {
            IntegratorSettings::RestirDi(r) => r,
            other => panic!("{m}: expected ReSTIR DI, got {other:?}"),
        };
        assert_eq!(
            restir_of(Method::Ris),
            RestirDiSettings {
                temporal: false,
                spatial_passes: 0,
                visibility_reuse: false,
                ..base.clone()
            }
        );
        for (m, b) in [
            (Method::RestirNone, BiasCorrection::None),
            (Method::RestirTalbot, BiasCorrection::Talbot),
            (Method::RestirPairwise, BiasCorrection::Pairwise),
        ] {
            assert_eq!(
                restir_of(m),
                RestirDiSettings {
                    bias_correction: b,
                    ..base.clone()
                }
            );
        }
        assert_eq!(
            restir_of(Method::RestirPairwiseDefaults),
            RestirDiSettings::default()
        );
        match Method::PathPower.integrator(&base) {
            IntegratorSettings::Path(p) => {
                assert_eq!((p.max_depth, p.light_sampler), (1, LightSamplerKind::Power))
            }
            other => panic!("expected the path tracer, got {other:?}"),
        }
    }

    #[test]
    fn settings_are_validated() {
        assert!(BenchSettings::default().validate().is_ok());
        for bad in [
            BenchSettings {
                lights: vec![],
                ..Default::default()
            },
            BenchSettings {
                lights: vec![0],
                ..Default::default()
            },
            BenchSettings {
                reference_spp: 3,
                ..Default::default()
            },
            BenchSettings {
                seconds: 0.0,
                ..Default::default()
            },
            BenchSettings {
                repeat: 0,
                ..Default::default()
            },
            BenchSettings {
                width: 0,
                ..Default::default()
            },
        ] {
            assert!(
                matches!(bad.validate(), Err(BenchError::InvalidSetting(_))),
                "{bad:?} passed validation"
            );
        }
        let bad_restir = BenchSettings {
            restir: RestirDiSettings {
                m_cap: 0.0,
                ..RestirDiSettings::default()
            },
            ..Default::default()
        };
        assert!(
            matches!(bad_restir.validate(), Err(BenchError::Restir(_))),
            "m_cap 0 passed validation"
        );
    }

    #[test]
    fn smoke_end_to_end() {
        let settings = BenchSettings {
            lights: vec![100],
            width: 16,
            height: 16,
            seconds: 0.2,
            reference_spp: 32,
            threads: 2,
            ..Default::default()
        };
        let mut lines = 0;
        let report = run(&settings, "restir bench --lights 100", &mut |_| lines += 1).expect("run");
        assert_eq!(lines, 1 + settings.methods().len());
        let lc = &report.results[0];
        assert!(lc.reference.rel_mse.is_finite() && lc.reference.rel_mse > 0.0);
        assert!(
            lc.reference.surface_fraction > 0.0 && lc.reference.surface_fraction < 1.0,
            "expected some but not all pixels to be surface pixels, got {}",
            lc.reference.surface_fraction
        );
        for m in &lc.methods {
            assert!(
                m.rel_mse().is_finite() && m.rel_mse() > 0.0,
                "{}: relMSE {}",
                m.method,
                m.rel_mse()
            );
            assert!(m.iterations() >= 1.0, "{}: no iteration", m.method);
            assert_eq!(
                m.runs[0].restir_di.is_some(),
                m.method != Method::PathPower && m.method != Method::PathUniform
            );
        }
        let passes = report.pass_table();
        assert_eq!(passes.lines().count(), 2 + 4, "table:\n{passes}");
        for m in lc.methods.iter().filter(|m| m.runs[0].restir_di.is_some()) {
            let p = m.pass_seconds_per_iteration().expect("pass times");
            let sum: f64 = p.passes.iter().sum();
            assert!(
                p.total > 0.0 && (sum - p.total).abs() <= 1e-9 * p.total,
                "{}: expected a positive total equal to the sum {sum} of the passes, got {}",
                m.method,
                p.total
            );
            // The passes are timed inside the render, so they cannot exceed its wall clock.
            assert!(
                p.total <= m.seconds_per_iteration() * (1.0 + 1e-6),
                "{}: passes {} s/iteration exceed the render's {} s/iteration",
                m.method,
                p.total,
                m.seconds_per_iteration()
            );
        }
        let table = report.table();
        for method in settings.methods() {
            let row = table
                .lines()
                .find(|l| l.starts_with(&format!("| 100 | {} |", method.name())))
                .unwrap_or_else(|| panic!("no row for {method} in:\n{table}"));
            assert!(
                !row.contains("NaN") && !row.contains("inf"),
                "non-finite numbers in {row}"
            );
        }
        assert!(report
            .to_markdown()
            .contains(&report.machine.embree_version));
    }
}
