//! The benchmarks behind `restir bench`: equal-time error of ReSTIR DI against the path tracer
//! on [`many_lights`](restir::scene::generate::many_lights) scenes (this file), and with `--gi`
//! of `restir` (ReSTIR DI and GI) against the path tracer on scenes with strong indirect light
//! ([`gi`]).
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
//! The benchmarks are part of the `restir` binary only (the library and its C ABI do not ship
//! them): this file holds the many-light benchmark's settings, methods and run; `equal_time`
//! what both benchmarks share (common settings, the reference, one equal-time measurement);
//! `measure` the results of the renders and the error estimates; `report` the machine
//! description and the many-light results file; [`gi`] the GI benchmark and its results file.

mod equal_time;
pub mod gi;
mod measure;
mod report;

pub use equal_time::{EqualTimeSettings, PreparedScene};
pub use gi::GiBenchSettings;
pub use measure::{LightCountResult, MethodResult};
pub use report::{BenchReport, MachineInfo};

use std::fmt;
use std::time::Instant;

use restir::film::FilmError;
use restir::integrators::{
    BiasCorrection, IntegratorSettings, PathSettings, RenderError, RestirDiError, RestirDiSettings,
    RestirGiError,
};
use restir::lights::LightSamplerKind;
use restir::scene::generate;
use restir::world::WorldError;

/// Errors of the benchmark.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A setting out of range.
    #[error("invalid benchmark setting: {0}")]
    InvalidSetting(String),
    /// The base ReSTIR DI settings of the ReSTIR rows are out of range.
    #[error("invalid ReSTIR DI settings of the benchmark: {0}")]
    Restir(#[from] RestirDiError),
    /// The ReSTIR GI settings of the `restir` rows are out of range.
    #[error("invalid ReSTIR GI settings of the benchmark: {0}")]
    RestirGi(#[from] RestirGiError),
    /// Building a scene's ray-tracing structure failed.
    #[error("{scene}: {source}")]
    World {
        /// The scene (`1000 lights`, `window room`).
        scene: String,
        /// The cause.
        source: WorldError,
    },
    /// A render failed.
    #[error("{scene}, {what}: {source}")]
    Render {
        /// The scene.
        scene: String,
        /// Which render.
        what: String,
        /// The cause.
        source: RenderError,
    },
    /// Comparing images failed (a NaN or infinite pixel).
    #[error("{scene}, {what}: {source}")]
    Compare {
        /// The scene.
        scene: String,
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
    /// Seed of the scene generator.
    pub scene_seed: u64,
    /// Image, time budget, reference, seeds, threads and repeats.
    pub common: EqualTimeSettings,
    /// The ReSTIR DI settings of the RIS and ReSTIR rows (see [`Method::integrator`]); each
    /// ReSTIR row overrides `bias_correction`.
    pub restir: RestirDiSettings,
}

impl Default for BenchSettings {
    fn default() -> Self {
        BenchSettings {
            lights: vec![1_000, 32_000, 1_000_000],
            scene_seed: 1,
            common: EqualTimeSettings::default(),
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
        self.common.validate()?;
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
    /// Path tracer, `max_depth = 1`, the light tree (the path tracer's default).
    PathTree,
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
    pub const ALL: [Method; 8] = [
        Method::PathUniform,
        Method::PathPower,
        Method::PathTree,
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
            Method::PathTree => "path, tree",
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
            Method::PathTree => path(LightSamplerKind::Tree),
            Method::Ris => IntegratorSettings::RestirDi(RestirDiSettings {
                temporal: false,
                spatial_passes: 0,
                visibility_reuse: false,
                visibility_cache: false,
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
    let common = &settings.common;
    let mut machine = MachineInfo::detect();
    let mut results = Vec::with_capacity(settings.lights.len());
    for &lights in &settings.lights {
        // 1. The reference, as two independent halves.
        let scene = PreparedScene::new(
            format!("{lights} lights"),
            generate::many_lights(lights, settings.scene_seed),
            &Method::PathPower.integrator(&settings.restir),
            common,
        )?;
        machine.embree_version = scene.world.embree_version().to_string();
        log(&scene.reference_line());
        // 2. Equal-time renders.
        let measured = settings.methods();
        let mut methods = Vec::with_capacity(measured.len());
        for method in measured {
            let integrator = method.integrator(&settings.restir);
            let mut runs = Vec::with_capacity(common.repeat as usize);
            for repeat in 0..common.repeat {
                let run = scene.measure(&integrator, repeat, method.name(), common)?;
                log(&scene.run_line(method.name(), repeat, &run));
                runs.push(run);
            }
            methods.push(MethodResult { method, runs });
        }
        results.push(LightCountResult {
            lights,
            reference: scene.info,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn methods_follow_the_base_restir_settings() {
        let d = BenchSettings::default();
        assert!(d.restir_is_default());
        assert_eq!(d.methods(), Method::ALL[..7].to_vec());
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

    /// Common settings each out of range in one way.
    pub(super) fn bad_common() -> Vec<EqualTimeSettings> {
        let d = EqualTimeSettings::default;
        vec![
            EqualTimeSettings {
                reference_spp: 3,
                ..d()
            },
            EqualTimeSettings {
                reference_spp: 0,
                ..d()
            },
            EqualTimeSettings {
                seconds: 0.0,
                ..d()
            },
            EqualTimeSettings {
                seconds: f64::INFINITY,
                ..d()
            },
            EqualTimeSettings { repeat: 0, ..d() },
            EqualTimeSettings { width: 0, ..d() },
            EqualTimeSettings { height: 0, ..d() },
        ]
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
        ]
        .into_iter()
        .chain(bad_common().into_iter().map(|common| BenchSettings {
            common,
            ..Default::default()
        })) {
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
            common: EqualTimeSettings {
                width: 16,
                height: 16,
                seconds: 0.2,
                reference_spp: 32,
                threads: 2,
                ..Default::default()
            },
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
                !matches!(
                    m.method,
                    Method::PathPower | Method::PathUniform | Method::PathTree
                )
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
