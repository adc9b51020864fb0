//! The GI benchmark behind `restir bench --gi`: equal-time error of `restir` (ReSTIR DI for the
//! direct light, ReSTIR GI for the indirect light) against the path tracer, on the built-in
//! default scene and on [`window_room`](generate::window_room), a closed room lit only by the sun
//! through a window, where almost everything the camera sees is lit indirectly.
//!
//! For every [`GiScene`] the benchmark
//! 1. renders a reference with the path tracer at the benchmark's `max_depth` as two independent
//!    halves of `reference_spp / 2` samples each, with seeds of their own, exactly as the
//!    many-light benchmark does ([`PreparedScene`]; its own relMSE is estimated from the
//!    halves' difference);
//! 2. renders each [`GiMethod`] for `seconds` ([`Budget::Seconds`](restir::integrators::Budget))
//!    and measures its relMSE against the reference, `repeat` times: within one repeat every
//!    method renders with the same seed, one after the other, so that each repeat compares
//!    the methods side by side;
//! 3. reports per method the median relMSE (every pixel, and the surface pixels only), the
//!    median over the repeats of its ratio to the path tracer's relMSE of the same repeat (both
//!    less the reference's own), iterations, time per iteration and its ratio to the path
//!    tracer's (what one `restir` iteration costs in path samples), and `restir`'s time per
//!    pass and rays per pixel.
//!
//! Every method traces the same light paths up to `max_depth` bounces (ReSTIR GI's
//! `max_depth` is replaced by the benchmark's), so all of them converge to the reference.

mod report;

pub use report::GiBenchReport;

use std::fmt;
use std::time::Instant;

use restir::integrators::{IntegratorSettings, PathSettings, RestirGiSettings, RestirSettings};
use restir::scene::{generate, Scene};

use super::measure::{median, MethodResult, ReferenceInfo, Run};
use super::{BenchError, EqualTimeSettings, MachineInfo, PreparedScene};

/// Largest accepted `max_depth` (longer paths only cost time: Russian roulette ends them).
pub const MAX_DEPTH: u32 = 64;

/// The settings of one GI benchmark run. The defaults are those of `restir bench --gi`.
#[derive(Clone, Debug, PartialEq)]
pub struct GiBenchSettings {
    /// Image, time budget, reference, seeds, threads and repeats (the same defaults as the
    /// many-light benchmark's).
    pub common: EqualTimeSettings,
    /// Longest path in bounces of every render: the reference, the path tracer, and ReSTIR GI
    /// of every `restir` row.
    pub max_depth: u32,
    /// The settings of the [`GiMethod::Restir`] row; its `gi.max_depth` is replaced by
    /// [`max_depth`](Self::max_depth).
    pub restir: RestirSettings,
}

impl Default for GiBenchSettings {
    fn default() -> Self {
        GiBenchSettings {
            common: EqualTimeSettings::default(),
            // The library's: the depth `restir render` traces by default.
            max_depth: PathSettings::default().max_depth,
            restir: RestirSettings::default(),
        }
    }
}

impl GiBenchSettings {
    /// Checks every setting's range, and the ReSTIR settings of every measured row.
    pub fn validate(&self) -> Result<(), BenchError> {
        self.common.validate()?;
        if self.max_depth == 0 || self.max_depth > MAX_DEPTH {
            return Err(BenchError::InvalidSetting(format!(
                "max depth {} outside 1 to {MAX_DEPTH}",
                self.max_depth
            )));
        }
        for method in self.methods() {
            if let IntegratorSettings::Restir(r) = method.integrator(self) {
                r.di.validate()?;
                r.gi.validate()?;
            }
        }
        Ok(())
    }

    /// True when [`restir`](Self::restir) equals [`RestirSettings::default`] in everything but
    /// `gi.max_depth` (which the benchmark sets itself).
    pub fn restir_is_default(&self) -> bool {
        let d = RestirSettings::default();
        RestirSettings {
            di: self.restir.di.clone(),
            gi: RestirGiSettings {
                max_depth: d.gi.max_depth,
                ..self.restir.gi.clone()
            },
        } == d
    }

    /// The methods this benchmark measures, in table order: every [`GiMethod::ALL`] entry, with
    /// [`GiMethod::RestirDefaults`] only when [`restir`](Self::restir) is not the default
    /// (otherwise it would repeat [`GiMethod::Restir`]).
    pub fn methods(&self) -> Vec<GiMethod> {
        let with_defaults = !self.restir_is_default();
        GiMethod::ALL
            .into_iter()
            .filter(|&m| with_defaults || m != GiMethod::RestirDefaults)
            .collect()
    }

    /// The path tracer of the reference and of the [`GiMethod::Path`] row.
    pub fn path_settings(&self) -> PathSettings {
        PathSettings {
            max_depth: self.max_depth,
            ..PathSettings::default()
        }
    }
}

/// The scenes of the GI benchmark, in table order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum GiScene {
    /// [`generate::default_scene`]: a closed room lit by 128 emissive panels, direct light
    /// dominating.
    Default,
    /// [`generate::window_room`]: a closed room lit only by the sun through a window; all but a
    /// patch of the floor is lit indirectly.
    WindowRoom,
}

impl GiScene {
    /// Every scene, in table order.
    pub const ALL: [GiScene; 2] = [GiScene::Default, GiScene::WindowRoom];

    /// The scene's name in the tables.
    pub fn name(self) -> &'static str {
        match self {
            GiScene::Default => "default scene",
            GiScene::WindowRoom => "window room",
        }
    }

    /// The scene's generator, as the results file names it.
    pub fn generator(self) -> &'static str {
        match self {
            GiScene::Default => "default_scene()",
            GiScene::WindowRoom => "window_room()",
        }
    }

    /// The scene's description in the results file.
    pub fn description(self) -> &'static str {
        match self {
            GiScene::Default => "the built-in default scene, a closed room lit by 128 small emissive panels (direct light dominates)",
            GiScene::WindowRoom => "a closed room lit only by the sun through a window onto a patch of the floor (indirect light dominates)",
        }
    }

    /// Generates the scene.
    pub fn scene(self) -> Scene {
        match self {
            GiScene::Default => generate::default_scene(),
            GiScene::WindowRoom => generate::window_room(),
        }
    }
}

impl fmt::Display for GiScene {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The methods compared, in table order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum GiMethod {
    /// The path tracer (NEE and MIS) at the benchmark's max depth: the baseline of the ratios.
    Path,
    /// `restir` with the benchmark's [`restir`](GiBenchSettings::restir) settings.
    Restir,
    /// `restir` at [`RestirSettings::default`] (but the benchmark's max depth), whatever the
    /// benchmark's settings; measured only when they differ from the defaults.
    RestirDefaults,
}

impl GiMethod {
    /// Every method, in table order.
    pub const ALL: [GiMethod; 3] = [GiMethod::Path, GiMethod::Restir, GiMethod::RestirDefaults];

    /// The method's name in the tables.
    pub fn name(self) -> &'static str {
        match self {
            GiMethod::Path => "path",
            GiMethod::Restir => "restir",
            GiMethod::RestirDefaults => "restir, defaults",
        }
    }

    /// The integrator settings of the method: [`GiBenchSettings::path_settings`] for the path
    /// tracer; for the `restir` rows the benchmark's settings or the defaults, with ReSTIR GI's
    /// `max_depth` the benchmark's.
    pub fn integrator(self, settings: &GiBenchSettings) -> IntegratorSettings {
        let restir = |r: &RestirSettings| {
            IntegratorSettings::Restir(RestirSettings {
                di: r.di.clone(),
                gi: RestirGiSettings {
                    max_depth: settings.max_depth,
                    ..r.gi.clone()
                },
            })
        };
        match self {
            GiMethod::Path => IntegratorSettings::Path(settings.path_settings()),
            GiMethod::Restir => restir(&settings.restir),
            GiMethod::RestirDefaults => restir(&RestirSettings::default()),
        }
    }
}

impl fmt::Display for GiMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Every measurement on one scene.
#[derive(Clone, Debug, PartialEq)]
pub struct GiSceneResult {
    /// The scene.
    pub scene: GiScene,
    /// The name of the camera every render used.
    pub camera: String,
    /// The reference.
    pub reference: ReferenceInfo,
    /// One entry per measured method, in [`GiBenchSettings::methods`] order; every entry has
    /// one run per repeat.
    pub methods: Vec<MethodResult<GiMethod>>,
}

impl GiSceneResult {
    /// The measurements of `method`.
    pub fn method(&self, method: GiMethod) -> Option<&MethodResult<GiMethod>> {
        self.methods.iter().find(|m| m.method == method)
    }

    /// The median over the repeats of `f(method's run) / f(path tracer's run)` of the same
    /// repeat, over the repeats where the path tracer's value is positive; `None` when there is
    /// no such repeat or either method is missing.
    fn median_ratio_to_path(&self, method: GiMethod, f: impl Fn(&Run) -> f64) -> Option<f64> {
        let base = self.method(GiMethod::Path)?;
        let m = self.method(method)?;
        let ratios: Vec<f64> = base
            .runs
            .iter()
            .zip(&m.runs)
            .filter_map(|(b, r)| {
                let b = f(b);
                (b > 0.0).then(|| f(r) / b)
            })
            .collect();
        median(&ratios)
    }

    /// relMSE of `method` over that of the path tracer in the same repeat, both less the
    /// reference's own relMSE (floored at zero), median over the repeats (below 1 is better).
    /// Over the surface pixels when `surfaces`, else over every pixel.
    pub fn ratio_to_path(&self, method: GiMethod, surfaces: bool) -> Option<f64> {
        let r = &self.reference;
        if surfaces {
            self.median_ratio_to_path(method, |run| {
                (run.rel_mse_surfaces - r.rel_mse_surfaces).max(0.0)
            })
        } else {
            self.median_ratio_to_path(method, |run| (run.rel_mse - r.rel_mse).max(0.0))
        }
    }

    /// Seconds per iteration of `method` over those of the path tracer in the same repeat (one
    /// path tracer iteration is one sample per pixel), median over the repeats.
    pub fn cost_to_path(&self, method: GiMethod) -> Option<f64> {
        self.median_ratio_to_path(method, Run::seconds_per_iteration)
    }
}

/// Runs the GI benchmark. `log` receives one line per finished render (for progress output).
pub fn run(
    settings: &GiBenchSettings,
    command_line: &str,
    log: &mut dyn FnMut(&str),
) -> Result<GiBenchReport, BenchError> {
    settings.validate()?;
    let start = Instant::now();
    let common = &settings.common;
    let mut machine = MachineInfo::detect();
    let measured = settings.methods();
    let integrators: Vec<IntegratorSettings> =
        measured.iter().map(|m| m.integrator(settings)).collect();
    let mut results = Vec::with_capacity(GiScene::ALL.len());
    for scene in GiScene::ALL {
        // 1. The reference, as two independent halves.
        let prepared = PreparedScene::new(
            scene.name().to_string(),
            scene.scene(),
            &IntegratorSettings::Path(settings.path_settings()),
            common,
        )?;
        machine.embree_version = prepared.world.embree_version().to_string();
        log(&prepared.reference_line());
        // 2. Equal-time renders, every method once per repeat.
        let mut methods: Vec<MethodResult<GiMethod>> = measured
            .iter()
            .map(|&method| MethodResult {
                method,
                runs: Vec::with_capacity(common.repeat as usize),
            })
            .collect();
        for repeat in 0..common.repeat {
            for (m, integrator) in methods.iter_mut().zip(&integrators) {
                let run = prepared.measure(integrator, repeat, m.method.name(), common)?;
                log(&prepared.run_line(m.method.name(), repeat, &run));
                m.runs.push(run);
            }
        }
        results.push(GiSceneResult {
            scene,
            camera: prepared.camera.name.clone(),
            reference: prepared.info,
            methods,
        });
    }
    Ok(GiBenchReport {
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
    use restir::integrators::{BiasCorrection, RestirDiSettings};

    #[test]
    fn methods_follow_the_restir_settings() {
        let d = GiBenchSettings::default();
        assert!(d.restir_is_default());
        assert_eq!(d.methods(), vec![GiMethod::Path, GiMethod::Restir]);
        assert_eq!(d.max_depth, 8);
        // The max depth is the benchmark's: a base differing only there is the default.
        let deep = GiBenchSettings {
            restir: RestirSettings {
                gi: RestirGiSettings {
                    max_depth: 3,
                    ..RestirGiSettings::default()
                },
                ..RestirSettings::default()
            },
            ..GiBenchSettings::default()
        };
        assert_eq!(deep.methods(), d.methods());
        for changed in [
            RestirSettings {
                gi: RestirGiSettings {
                    radius: 5.0,
                    ..RestirGiSettings::default()
                },
                ..RestirSettings::default()
            },
            RestirSettings {
                di: RestirDiSettings {
                    bias_correction: BiasCorrection::Talbot,
                    ..RestirDiSettings::default()
                },
                ..RestirSettings::default()
            },
        ] {
            let s = GiBenchSettings {
                max_depth: 4,
                restir: changed.clone(),
                ..GiBenchSettings::default()
            };
            assert_eq!(s.methods(), GiMethod::ALL.to_vec());
            let with_depth = |r: RestirSettings| RestirSettings {
                gi: RestirGiSettings {
                    max_depth: 4,
                    ..r.gi
                },
                ..r
            };
            assert_eq!(
                GiMethod::Restir.integrator(&s),
                IntegratorSettings::Restir(with_depth(changed))
            );
            assert_eq!(
                GiMethod::RestirDefaults.integrator(&s),
                IntegratorSettings::Restir(with_depth(RestirSettings::default()))
            );
            assert_eq!(
                GiMethod::Path.integrator(&s),
                IntegratorSettings::Path(PathSettings {
                    max_depth: 4,
                    ..PathSettings::default()
                })
            );
        }
    }

    #[test]
    fn settings_are_validated() {
        assert!(GiBenchSettings::default().validate().is_ok());
        for common in crate::bench::tests::bad_common() {
            let s = GiBenchSettings {
                common: common.clone(),
                ..GiBenchSettings::default()
            };
            assert!(
                matches!(s.validate(), Err(BenchError::InvalidSetting(_))),
                "{common:?} passed validation"
            );
        }
        for max_depth in [0, MAX_DEPTH + 1] {
            let s = GiBenchSettings {
                max_depth,
                ..GiBenchSettings::default()
            };
            assert!(
                matches!(s.validate(), Err(BenchError::InvalidSetting(ref m)) if m.contains("max depth")),
                "max depth {max_depth} passed validation"
            );
        }
        let bad_di = GiBenchSettings {
            restir: RestirSettings {
                di: RestirDiSettings {
                    m_cap: 0.0,
                    ..RestirDiSettings::default()
                },
                ..RestirSettings::default()
            },
            ..GiBenchSettings::default()
        };
        assert!(
            matches!(bad_di.validate(), Err(BenchError::Restir(_))),
            "DI m_cap 0 passed validation"
        );
        let bad_gi = GiBenchSettings {
            restir: RestirSettings {
                gi: RestirGiSettings {
                    m_cap: 0.0,
                    ..RestirGiSettings::default()
                },
                ..RestirSettings::default()
            },
            ..GiBenchSettings::default()
        };
        assert!(
            matches!(bad_gi.validate(), Err(BenchError::RestirGi(_))),
            "GI m_cap 0 passed validation"
        );
    }

    /// Settings of the tiny end-to-end runs: 16x9, 0.05 s per method, an 8-spp reference.
    fn tiny(restir: RestirSettings) -> GiBenchSettings {
        GiBenchSettings {
            common: EqualTimeSettings {
                width: 16,
                height: 9,
                seconds: 0.05,
                reference_spp: 8,
                threads: 2,
                repeat: 2,
                ..EqualTimeSettings::default()
            },
            restir,
            ..GiBenchSettings::default()
        }
    }

    #[test]
    fn smoke_end_to_end() {
        // Non-default GI settings, so that the defaults row is measured too.
        let settings = tiny(RestirSettings {
            gi: RestirGiSettings {
                radius: 4.0,
                ..RestirGiSettings::default()
            },
            ..RestirSettings::default()
        });
        let mut lines = Vec::new();
        let report = run(&settings, "restir bench --gi --gi-radius 4", &mut |l| {
            lines.push(l.to_string())
        })
        .expect("run");
        let methods = settings.methods();
        assert_eq!(methods.len(), 3);
        assert_eq!(
            lines.len(),
            GiScene::ALL.len() * (1 + 2 * methods.len()),
            "log:\n{}",
            lines.join("\n")
        );
        assert_eq!(
            report.results.iter().map(|r| r.scene).collect::<Vec<_>>(),
            GiScene::ALL.to_vec()
        );
        for sc in &report.results {
            assert!(
                sc.reference.rel_mse.is_finite() && sc.reference.rel_mse > 0.0,
                "{}: reference relMSE {}",
                sc.scene,
                sc.reference.rel_mse
            );
            assert_eq!(
                sc.methods.iter().map(|m| m.method).collect::<Vec<_>>(),
                methods
            );
            for m in &sc.methods {
                assert_eq!(m.runs.len(), 2, "{}, {}: runs", sc.scene, m.method);
                for r in &m.runs {
                    assert!(
                        r.iterations >= 1,
                        "{}, {}: no iteration",
                        sc.scene,
                        m.method
                    );
                    assert!(
                        r.rel_mse.is_finite() && r.rel_mse > 0.0,
                        "{}, {}: relMSE {}",
                        sc.scene,
                        m.method,
                        r.rel_mse
                    );
                    let restir = m.method != GiMethod::Path;
                    assert_eq!(r.restir_di.is_some(), restir);
                    assert_eq!(r.restir_gi.is_some(), restir);
                }
                if m.method != GiMethod::Path {
                    let p = m.restir_pass_seconds_per_iteration().expect("pass times");
                    let sum: f64 = p.di.iter().chain(&p.gi).sum();
                    // Two repeats: the total is the median (mean) of the runs' sums.
                    assert!(
                        p.total > 0.0 && (sum - p.total).abs() <= 1e-9 * p.total,
                        "{}, {}: expected a positive total equal to the sum {sum} of the passes, got {}",
                        sc.scene,
                        m.method,
                        p.total
                    );
                    assert!(
                        p.gi[0] > 0.0 && p.gi[3] > 0.0,
                        "{}, {}: GI initial or shading untimed: {p:?}",
                        sc.scene,
                        m.method
                    );
                    // The passes are timed inside each render, so they cannot exceed its wall
                    // clock, nor can their median (mean of two) exceed the renders'.
                    assert!(
                        p.total <= m.seconds_per_iteration() * (1.0 + 1e-6),
                        "{}, {}: passes {} s/iteration exceed the render's {} s/iteration",
                        sc.scene,
                        m.method,
                        p.total,
                        m.seconds_per_iteration()
                    );
                    let cost = sc.cost_to_path(m.method).expect("a cost");
                    assert!(cost.is_finite() && cost > 0.0, "cost {cost}");
                }
            }
            assert_eq!(sc.cost_to_path(GiMethod::Path), Some(1.0));
        }
        let table = report.table();
        for sc in &report.results {
            for method in &methods {
                let row = table
                    .lines()
                    .find(|l| l.starts_with(&format!("| {} | {} |", sc.scene, method)))
                    .unwrap_or_else(|| panic!("no row for {}, {method} in:\n{table}", sc.scene));
                assert!(
                    !row.contains("NaN") && !row.contains("inf"),
                    "non-finite numbers in {row}"
                );
            }
        }
        let md = report.to_markdown();
        for needle in [
            report.machine.embree_version.as_str(),
            "`restir bench --gi --gi-radius 4`",
            "## Time per iteration by pass",
            "| window room | restir, defaults |",
        ] {
            assert!(md.contains(needle), "expected {needle:?} in:\n{md}");
        }
    }
}
