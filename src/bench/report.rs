//! The results file of the benchmark: the machine it ran on, and the Markdown tables and text
//! of a finished run.

use std::fmt::Write as _;
use std::time::{SystemTime, UNIX_EPOCH};

use restir::integrators::{BsdfStrategy, RestirDiSettings};

use super::measure::{LightCountResult, MethodResult, PassTimes, PASSES};
use super::{BenchSettings, Method};

/// Shortest time per iteration (at the smallest light count) a growth ratio of
/// [`BenchReport::pass_growth_table`] is computed from: 0.005 ms, the resolution of the table.
pub const PASS_RATIO_MIN_SECONDS: f64 = 5e-6;

/// What the results file says about the machine.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MachineInfo {
    /// CPU model name (from the kernel's CPU information, "unknown CPU" when unavailable).
    pub cpu_model: String,
    /// Logical cores available to this process.
    pub cores: usize,
    /// The `restir` version.
    pub restir_version: String,
    /// The Embree version traced with (filled once a world exists).
    pub embree_version: String,
    /// UTC date of the run, `YYYY-MM-DD`.
    pub date: String,
}

impl MachineInfo {
    /// Reads the CPU model and core count of this machine and today's date.
    pub fn detect() -> MachineInfo {
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| cpu_model_from_cpuinfo(&s))
            .unwrap_or_else(|| "unknown CPU".to_string());
        let cores = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1);
        let days = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_secs() / 86_400)
            .unwrap_or(0);
        MachineInfo {
            cpu_model,
            cores,
            restir_version: env!("CARGO_PKG_VERSION").to_string(),
            embree_version: String::new(),
            date: civil_date(days as i64),
        }
    }

    /// A file-name-safe name of the machine: the CPU model in lower case, words joined by `-`,
    /// and the core count (e.g. `intel-r-xeon-r-processor-2c`).
    pub fn slug(&self) -> String {
        let mut s = String::new();
        for word in self
            .cpu_model
            .split(|c: char| !c.is_ascii_alphanumeric())
            .filter(|w| !w.is_empty())
        {
            s.push_str(&word.to_ascii_lowercase());
            s.push('-');
        }
        format!("{s}{}c", self.cores)
    }
}

/// The first `model name` of a `/proc/cpuinfo` text.
pub fn cpu_model_from_cpuinfo(cpuinfo: &str) -> Option<String> {
    cpuinfo.lines().find_map(|line| {
        let (key, value) = line.split_once(':')?;
        (key.trim() == "model name" && !value.trim().is_empty()).then(|| value.trim().to_string())
    })
}

/// `YYYY-MM-DD` of the day `days` after 1970-01-01 (proleptic Gregorian; H. Hinnant's
/// `civil_from_days`).
pub fn civil_date(days: i64) -> String {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}")
}

/// A finished benchmark.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchReport {
    /// The settings it ran with.
    pub settings: BenchSettings,
    /// The machine.
    pub machine: MachineInfo,
    /// The command line that ran it, as it should be quoted in the results file.
    pub command_line: String,
    /// Total wall-clock seconds.
    pub seconds: f64,
    /// One entry per light count, in settings order.
    pub results: Vec<LightCountResult>,
}

/// `n` with thousands grouped by a thin space-free comma (`1,000,000`).
pub(super) fn group_thousands(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// A ratio as `0.123x`, or `n/a`.
pub(super) fn format_ratio(r: Option<f64>) -> String {
    match r {
        Some(r) if r.is_finite() => format!("{r:.3}x"),
        _ => "n/a".to_string(),
    }
}

impl BenchReport {
    /// The main table, Markdown: one row per (light count, method) with the measured relMSE over
    /// the surface pixels and over every pixel, each with its ratio to the power-selection path
    /// tracer's (both relMSEs less the reference's own), iterations and time per iteration.
    pub fn table(&self) -> String {
        let mut t = String::new();
        t.push_str("| lights | method | relMSE surfaces | vs path, power | relMSE all | vs path, power | iterations | ms/iteration |\n");
        t.push_str("|---:|:---|---:|---:|---:|---:|---:|---:|\n");
        for lc in &self.results {
            for m in &lc.methods {
                let _ = writeln!(
                    t,
                    "| {} | {} | {:.4e} | {} | {:.4e} | {} | {} | {:.1} |",
                    group_thousands(lc.lights),
                    m.method,
                    m.rel_mse_surfaces(),
                    format_ratio(lc.ratio_to_path_power(m.method, true)),
                    m.rel_mse(),
                    format_ratio(lc.ratio_to_path_power(m.method, false)),
                    format_number(m.iterations()),
                    1e3 * m.seconds_per_iteration(),
                );
            }
        }
        t
    }

    /// The reference table: per light count, spp, seconds, own relMSE and its share of the
    /// power path tracer's measured relMSE.
    pub fn reference_table(&self) -> String {
        let mut t = String::new();
        t.push_str("| lights | reference spp | seconds | surface pixels | own relMSE surfaces | share of path-power | share of best unbiased ReSTIR | own relMSE all | share of path-power |\n");
        t.push_str("|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
        for lc in &self.results {
            let share = |own: f64, m: Option<f64>| match m {
                Some(m) if m > 0.0 => format!("{:.1}%", 100.0 * own / m),
                _ => "n/a".to_string(),
            };
            let power = lc.method(Method::PathPower);
            let best_restir = lc
                .methods
                .iter()
                .filter(|m| m.method.is_restir() && m.method != Method::RestirNone)
                .map(MethodResult::rel_mse_surfaces)
                .fold(None, |acc: Option<f64>, e| {
                    Some(acc.map_or(e, |a| a.min(e)))
                });
            let r = &lc.reference;
            let _ = writeln!(
                t,
                "| {} | {} | {:.1} | {:.1}% | {:.3e} | {} | {} | {:.3e} | {} |",
                group_thousands(lc.lights),
                r.spp,
                r.seconds,
                100.0 * r.surface_fraction,
                r.rel_mse_surfaces,
                share(
                    r.rel_mse_surfaces,
                    power.map(MethodResult::rel_mse_surfaces)
                ),
                share(r.rel_mse_surfaces, best_restir),
                r.rel_mse,
                share(r.rel_mse, power.map(MethodResult::rel_mse)),
            );
        }
        t
    }

    /// Time per iteration of each method at every light count, and its growth relative to the
    /// first (smallest) light count.
    pub fn timing_table(&self) -> String {
        let mut t = String::from("| method |");
        let mut sep = String::from("|:---|");
        for lc in &self.results {
            let _ = write!(t, " ms/iter @ {} |", group_thousands(lc.lights));
            sep.push_str("---:|");
        }
        if let (Some(first), true) = (self.results.first(), self.results.len() > 1) {
            for lc in &self.results[1..] {
                let _ = write!(
                    t,
                    " {} / {} |",
                    group_thousands(lc.lights),
                    group_thousands(first.lights)
                );
                sep.push_str("---:|");
            }
        }
        t.push('\n');
        t.push_str(&sep);
        t.push('\n');
        for method in self.methods() {
            let times: Vec<Option<f64>> = self
                .results
                .iter()
                .map(|lc| lc.method(method).map(MethodResult::seconds_per_iteration))
                .collect();
            let _ = write!(t, "| {method} |");
            for s in &times {
                match s {
                    Some(s) => {
                        let _ = write!(t, " {:.1} |", 1e3 * s);
                    }
                    None => t.push_str(" n/a |"),
                }
            }
            if times.len() > 1 {
                for s in &times[1..] {
                    let r = match (times[0], *s) {
                        (Some(a), Some(b)) if a > 0.0 => Some(b / a),
                        _ => None,
                    };
                    let _ = write!(t, " {} |", format_ratio(r));
                }
            }
            t.push('\n');
        }
        t
    }

    /// The methods in the results, in table order (those of the first light count, then any
    /// others).
    pub fn methods(&self) -> Vec<Method> {
        let mut methods: Vec<Method> = Vec::new();
        for m in self.results.iter().flat_map(|lc| &lc.methods) {
            if !methods.contains(&m.method) {
                methods.push(m.method);
            }
        }
        methods
    }

    /// Milliseconds per iteration of each ReSTIR DI pass and their total, one row per light
    /// count and ReSTIR DI method (RIS and the ReSTIR rows), medians over the repeats.
    pub fn pass_table(&self) -> String {
        let mut t = String::from("| lights | method |");
        let mut sep = String::from("|---:|:---|");
        for (name, _) in PASSES {
            let _ = write!(t, " {name} |");
            sep.push_str("---:|");
        }
        t.push_str(" total |\n");
        sep.push_str("---:|\n");
        t.push_str(&sep);
        for lc in &self.results {
            for m in &lc.methods {
                if let Some(p) = m.pass_seconds_per_iteration() {
                    let _ = write!(t, "| {} | {} |", group_thousands(lc.lights), m.method);
                    for s in p.passes {
                        let _ = write!(t, " {:.2} |", 1e3 * s);
                    }
                    let _ = writeln!(t, " {:.2} |", 1e3 * p.total);
                }
            }
        }
        t
    }

    /// Growth of each pass's time per iteration of [`Method::RestirPairwise`] from the smallest
    /// to the largest light count: ms per iteration at both and their ratio, one row per pass
    /// and one for the total. `None` when fewer than two different light counts have that
    /// method's pass times. A ratio is `n/a` where the smaller count's time is below
    /// [`PASS_RATIO_MIN_SECONDS`] (a pass that is off or takes no measurable time).
    pub fn pass_growth_table(&self) -> Option<String> {
        let method = Method::RestirPairwise;
        let timed: Vec<(usize, PassTimes)> = self
            .results
            .iter()
            .filter_map(|lc| Some((lc.lights, lc.method(method)?.pass_seconds_per_iteration()?)))
            .collect();
        let small = timed.iter().min_by_key(|(n, _)| *n)?;
        let large = timed.iter().max_by_key(|(n, _)| *n)?;
        if small.0 == large.0 {
            return None;
        }
        let (ns, nl) = (group_thousands(small.0), group_thousands(large.0));
        let mut t = String::new();
        let _ = writeln!(
            t,
            "| pass ({method}) | ms/iter @ {ns} | ms/iter @ {nl} | {nl} / {ns} |"
        );
        t.push_str("|:---|---:|---:|---:|\n");
        let rows = PASSES
            .iter()
            .enumerate()
            .map(|(i, (name, _))| (*name, small.1.passes[i], large.1.passes[i]))
            .chain(std::iter::once(("total", small.1.total, large.1.total)));
        for (name, a, b) in rows {
            let ratio = (a >= PASS_RATIO_MIN_SECONDS).then(|| b / a);
            let _ = writeln!(
                t,
                "| {name} | {:.2} | {:.2} | {} |",
                1e3 * a,
                1e3 * b,
                format_ratio(ratio)
            );
        }
        Some(t)
    }

    /// ReSTIR DI rays per pixel per iteration, by stage.
    pub fn rays_table(&self) -> String {
        let c = &self.settings.common;
        let pixels = u64::from(c.width) * u64::from(c.height);
        let mut t = String::new();
        t.push_str("| lights | method | primary | visibility reuse | MIS shadow | shading |\n");
        t.push_str("|---:|:---|---:|---:|---:|---:|\n");
        for lc in &self.results {
            for m in &lc.methods {
                if let Some(r) = m.restir_rays_per_pixel(pixels) {
                    let _ = writeln!(
                        t,
                        "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} |",
                        group_thousands(lc.lights),
                        m.method,
                        r[0],
                        r[1],
                        r[2],
                        r[3]
                    );
                }
            }
        }
        t
    }

    /// The whole results file, Markdown.
    pub fn to_markdown(&self) -> String {
        let s = &self.settings;
        let m = &self.machine;
        let mut out = String::new();
        let _ = writeln!(out, "# ReSTIR DI benchmark: {}\n", m.slug());
        let _ = writeln!(out, "- Machine: {}, {} logical cores", m.cpu_model, m.cores);
        let _ = writeln!(
            out,
            "- restir {}, Embree {}",
            m.restir_version, m.embree_version
        );
        let _ = writeln!(out, "- Date (UTC): {}", m.date);
        let _ = writeln!(out, "- Command: `{}`", self.command_line);
        let _ = writeln!(
            out,
            "- Scenes: `many_lights(n, {})` at {}x{}, camera \"overview\"; {} s per method, {} repeat(s) (median), seed {}, threads {}",
            s.scene_seed,
            s.common.width,
            s.common.height,
            s.common.seconds,
            s.common.repeat,
            s.common.seed,
            threads_in_words(s.common.threads)
        );
        let _ = writeln!(out, "- Total time: {:.0} s\n", self.seconds);
        out.push_str("## Equal-time error\n\n");
        out.push_str(
            "relMSE = mean of (t − r)² / (r² + 0.01) over pixels and RGB against the reference. \
             \"surfaces\" counts only the pixels where none of 8×8 stratified primary rays sees \
             an emitter (camera-visible emitters are antialiasing noise, the same per iteration \
             for every method); \"all\" counts every pixel. The ratios are of the relMSE less \
             the reference's own (below) to the power-selection path tracer's, same pixels \
             (below 1 is better). \
             All path tracers use `max_depth = 1`. ",
        );
        let rows = if s.restir_is_default() {
            "the ReSTIR rows use the default settings"
        } else {
            "the ReSTIR rows (except \"defaults\") use"
        };
        let _ = write!(
            out,
            "RIS is ReSTIR DI with temporal, spatial and visibility reuse off ({}); {rows}: {}.",
            describe_candidates(&s.restir),
            describe_restir(&s.restir)
        );
        if !s.restir_is_default() {
            let _ = write!(
                out,
                " \"{}\" uses the library defaults: {}.",
                Method::RestirPairwiseDefaults,
                describe_restir(&RestirDiSettings::default())
            );
        }
        out.push_str("\n\n");
        out.push_str(&self.table());
        out.push_str("\n## Reference\n\n");
        out.push_str(
            "Path tracer, `max_depth = 1`, power light selection, rendered as two independent \
             halves; its own relMSE is estimated from their difference and should be a small \
             share of the errors measured.\n\n",
        );
        out.push_str(&self.reference_table());
        out.push_str("\n## Time per iteration\n\n");
        out.push_str(
            "Wall-clock time of the equal-time renders divided by the iterations done (each \
             iteration of ReSTIR DI is a whole frame: G-buffer, candidates, visibility, temporal, \
             spatial, shading), and its growth with the light count.\n\n",
        );
        out.push_str(&self.timing_table());
        out.push_str("\n## Time per iteration by pass\n\n");
        out.push_str(
            "Milliseconds per iteration of each ReSTIR DI pass (the integrator's accumulated \
             wall-clock seconds per pass divided by the iterations done; median over the \
             repeats). The total is the sum over the passes; the rest of the time per iteration \
             above is the render loop's own (film, progress).\n\n",
        );
        out.push_str(&self.pass_table());
        match self.pass_growth_table() {
            Some(g) => {
                let _ = write!(
                    out,
                    "\nGrowth of each pass of {} with the light count:\n\n{g}",
                    Method::RestirPairwise
                );
            }
            None => out.push_str("\n(One light count: no growth per pass to show.)\n"),
        }
        out.push_str("\n## ReSTIR DI rays per pixel per iteration\n\n");
        out.push_str(&self.rays_table());
        out
    }
}

/// The initial candidates of `r` in words, e.g. `2 light candidates` or `2 light and 1 BSDF
/// candidates (4 BSDF at glossy hits), BSDF combined at shading` (the shading strategy).
pub fn describe_candidates(r: &RestirDiSettings) -> String {
    let base = match r.bsdf_candidates {
        0 => format!("{} light candidates", r.candidates),
        b => format!("{} light and {b} BSDF candidates", r.candidates),
    };
    let base = if r.glossy_bsdf_candidates == r.bsdf_candidates {
        base
    } else {
        format!("{base} ({} BSDF at glossy hits)", r.glossy_bsdf_candidates)
    };
    if r.bsdf_candidates == 0 && r.glossy_bsdf_candidates == 0 {
        return base;
    }
    match r.bsdf_strategy {
        BsdfStrategy::Auto => format!("{base}, BSDF resampled at glossy hits, else at shading"),
        BsdfStrategy::Shading => format!("{base}, BSDF combined at shading"),
        BsdfStrategy::Resampled => format!("{base}, BSDF resampled"),
    }
}

/// The ReSTIR DI settings of `r` that shape the benchmark rows, in words: candidates, visibility
/// reuse, temporal reuse and its M cap, spatial reuse, the visibility cache, and where light
/// candidates come from.
pub fn describe_restir(r: &RestirDiSettings) -> String {
    let on_off = |b: bool| if b { "on" } else { "off" };
    let mut parts = vec![
        describe_candidates(r),
        format!("visibility reuse {}", on_off(r.visibility_reuse)),
        if r.temporal {
            format!("temporal reuse on with M cap {}", r.m_cap)
        } else {
            "temporal reuse off".to_string()
        },
        describe_spatial(
            r.spatial_passes,
            r.spatial_samples,
            r.radius,
            r.shading_samples,
        ),
    ];
    if r.visibility_cache {
        parts.push("visibility cache on".to_string());
    }
    parts.push(if r.light_tiles {
        format!(
            "light candidates from presampled light tiles ({} selection)",
            r.light_sampler
        )
    } else {
        format!(
            "light candidates from the {} light sampler",
            r.light_sampler
        )
    });
    parts.join(", ")
}

/// Spatial reuse in words: its passes, neighbours and radius, and the samples it hands to
/// shading when more than one.
pub(crate) fn describe_spatial(passes: u32, samples: u32, radius: f32, shading: u32) -> String {
    if passes == 0 || samples == 0 {
        return "spatial reuse off".to_string();
    }
    let mut s = format!(
        "{passes} spatial pass{} of {samples} neighbours in {radius} px",
        if passes == 1 { "" } else { "es" },
    );
    if shading > 1 {
        s += &format!(", {shading} shading samples");
    }
    s
}

/// `all` for 0 threads (every core), else the count.
pub(super) fn threads_in_words(threads: usize) -> String {
    if threads == 0 {
        "all".to_string()
    } else {
        threads.to_string()
    }
}

/// An iteration count: integral when it is one, else with one decimal (medians of two).
pub(super) fn format_number(x: f64) -> String {
    if x.fract() == 0.0 {
        format!("{x:.0}")
    } else {
        format!("{x:.1}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::measure::{ReferenceInfo, Run};
    use restir::integrators::{
        BiasCorrection, IntegratorSettings, RestirDiPassSeconds, RestirDiStats,
    };
    use restir::lights::LightSamplerKind;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_date(0), "1970-01-01");
        assert_eq!(civil_date(59), "1970-03-01");
        assert_eq!(civil_date(11_016), "2000-02-29");
        assert_eq!(civil_date(19_723), "2024-01-01");
        assert_eq!(civil_date(-1), "1969-12-31");
    }

    #[test]
    fn cpu_model_and_slug() {
        let text = "processor\t: 0\nvendor_id\t: GenuineIntel\nmodel name\t: Intel(R) Xeon(R) Gold 6230\nflags\t: fpu\n";
        let model = cpu_model_from_cpuinfo(text);
        assert_eq!(model.as_deref(), Some("Intel(R) Xeon(R) Gold 6230"));
        assert_eq!(cpu_model_from_cpuinfo("processor : 0\n"), None);
        let m = MachineInfo {
            cpu_model: model.unwrap_or_default(),
            cores: 2,
            restir_version: "0.1.0".into(),
            embree_version: "3.13.5".into(),
            date: "2024-01-01".into(),
        };
        assert_eq!(m.slug(), "intel-r-xeon-r-gold-6230-2c");
    }

    /// The base ReSTIR settings of [`fake_report`]: temporal reuse off, radius 8.
    fn fake_restir() -> RestirDiSettings {
        RestirDiSettings {
            temporal: false,
            radius: 8.0,
            ..RestirDiSettings::default()
        }
    }

    /// Pass seconds of a run of `iterations` iterations: per iteration G-buffer 1 ms,
    /// candidates 2 ms × `candidates_factor`, visibility 0.5, temporal 0.25, spatial 1.5,
    /// shading 0.75 ms, all times `scale`.
    fn fake_passes(iterations: u32, candidates_factor: f64, scale: f64) -> RestirDiPassSeconds {
        let k = 1e-3 * scale * f64::from(iterations);
        RestirDiPassSeconds {
            gbuffer: k,
            initial_candidates: 2.0 * candidates_factor * k,
            visibility: 0.5 * k,
            temporal: 0.25 * k,
            spatial: 1.5 * k,
            shading: 0.75 * k,
        }
    }

    /// Every method at 1 000 and 1 000 000 lights, three repeats each. The ReSTIR DI methods'
    /// per-iteration pass times are [`fake_passes`] scaled by 1, 2 and 4 in the three repeats
    /// (median 2), with candidates 3 times slower at 1 000 000 lights.
    fn fake_report() -> BenchReport {
        let run = |rel_mse, iterations, stats: Option<RestirDiPassSeconds>| Run {
            rel_mse,
            rel_mse_surfaces: 0.5 * rel_mse,
            iterations,
            seconds: 1.0,
            restir_di: stats.map(|pass_seconds| RestirDiStats {
                pass_seconds,
                ..RestirDiStats::default()
            }),
            restir_gi: None,
        };
        let results = [1000usize, 1_000_000]
            .into_iter()
            .map(|lights| LightCountResult {
                lights,
                reference: ReferenceInfo {
                    spp: 64,
                    seconds: 2.0,
                    rel_mse: 0.001,
                    rel_mse_surfaces: 0.0005,
                    surface_fraction: 0.5,
                },
                methods: Method::ALL
                    .into_iter()
                    .enumerate()
                    .map(|(i, method)| {
                        let restir = matches!(
                            method.integrator(&fake_restir()),
                            IntegratorSettings::RestirDi(_)
                        );
                        let factor = if lights > 1000 { 3.0 } else { 1.0 };
                        let passes = |n, scale| restir.then(|| fake_passes(n, factor, scale));
                        MethodResult {
                            method,
                            runs: vec![
                                run(0.1 / (i + 1) as f64 + 0.001, 10, passes(10, 1.0)),
                                run(0.5, 20, passes(20, 2.0)),
                                run(0.0, 30, passes(30, 4.0)),
                            ],
                        }
                    })
                    .collect(),
            })
            .collect();
        BenchReport {
            settings: BenchSettings {
                restir: fake_restir(),
                ..BenchSettings::default()
            },
            machine: MachineInfo {
                cpu_model: "Test CPU".into(),
                cores: 2,
                restir_version: "0.1.0".into(),
                embree_version: "3.13.5".into(),
                date: "2024-01-01".into(),
            },
            command_line: "restir bench".into(),
            seconds: 10.0,
            results,
        }
    }

    #[test]
    fn table_formatting_medians_and_ratios() {
        let report = fake_report();
        let table = report.table();
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines.len(), 2 + 2 * Method::ALL.len(), "table:\n{table}");
        // Median of (0.1/(i+1) + 0.001, 0.5, 0) is the first run; path, power is i = 1:
        // corrected 0.05, RIS (i = 3) corrected 0.1/4, ratio 1/2.
        let ris = lines
            .iter()
            .find(|l| l.starts_with("| 1,000 | RIS (no reuse) |"))
            .expect("RIS row at 1,000 lights");
        // Surfaces: halved relMSEs and reference, the same ratio.
        assert_eq!(
            *ris,
            "| 1,000 | RIS (no reuse) | 1.3000e-2 | 0.500x | 2.6000e-2 | 0.500x | 20 | 50.0 |",
        );
        let power = lines
            .iter()
            .find(|l| l.starts_with("| 1,000,000 | path, power |"))
            .expect("power row at 1M lights");
        assert!(
            power.contains("| 1.000x | 5.1000e-2 | 1.000x |"),
            "row: {power}"
        );
        let md = report.to_markdown();
        for needle in [
            "Test CPU, 2 logical cores",
            "Embree 3.13.5",
            "2024-01-01",
            "`restir bench`",
            "| 1,000,000 / 1,000 |",
            "## Time per iteration by pass",
        ] {
            assert!(md.contains(needle), "expected {needle:?} in:\n{md}");
        }
    }

    #[test]
    fn header_states_the_restir_settings() {
        let md = fake_report().to_markdown();
        for needle in [
            "RIS is ReSTIR DI with temporal, spatial and visibility reuse off (2 light and 1 BSDF candidates (4 BSDF at glossy hits), BSDF resampled at glossy hits, else at shading)",
            "the ReSTIR rows (except \"defaults\") use: 2 light and 1 BSDF candidates (4 BSDF at glossy hits), BSDF resampled at glossy hits, else at shading, visibility reuse off, \
             temporal reuse off, 1 spatial pass of 5 neighbours in 8 px, 3 shading samples, light candidates from the tree light sampler.",
            "\"ReSTIR DI, pairwise, defaults\" uses the library defaults: 2 light and 1 BSDF candidates (4 BSDF at glossy hits), BSDF resampled at glossy hits, else at shading, \
             visibility reuse off, temporal reuse off, 1 spatial pass of 5 neighbours in 5 px, 3 shading samples, light candidates from the tree light sampler.",
        ] {
            assert!(md.contains(needle), "expected {needle:?} in:\n{md}");
        }
        let mut report = fake_report();
        report.settings.restir = RestirDiSettings {
            bias_correction: BiasCorrection::Talbot,
            ..RestirDiSettings::default()
        };
        let md = report.to_markdown();
        assert!(
            md.contains("the ReSTIR rows use the default settings: 2 light and 1 BSDF candidates (4 BSDF at glossy hits)")
                && !md.contains("uses the library defaults"),
            "expected the defaults stated once in:\n{md}"
        );
        let other = RestirDiSettings {
            candidates: 8,
            bsdf_candidates: 1,
            m_cap: 5.0,
            spatial_passes: 2,
            spatial_samples: 3,
            visibility_reuse: false,
            temporal: true,
            visibility_cache: true,
            shading_samples: 1,
            light_sampler: LightSamplerKind::Uniform,
            ..RestirDiSettings::default()
        };
        assert_eq!(
            describe_restir(&other),
            "8 light and 1 BSDF candidates (4 BSDF at glossy hits), BSDF resampled at glossy hits, else at shading, visibility reuse off, temporal reuse on with M cap 5, \
             2 spatial passes of 3 neighbours in 5 px, visibility cache on, light candidates from the uniform light sampler"
        );
        let tiles = RestirDiSettings::default().with_light_sampler(LightSamplerKind::Power);
        let tiles = RestirDiSettings {
            light_tiles: true,
            ..tiles
        };
        assert!(
            describe_restir(&tiles)
                .ends_with("light candidates from presampled light tiles (power selection)"),
            "{}",
            describe_restir(&tiles)
        );
        let none = RestirDiSettings {
            spatial_passes: 0,
            ..RestirDiSettings::default()
        };
        assert!(
            describe_restir(&none).contains("spatial reuse off, "),
            "{}",
            describe_restir(&none)
        );
    }

    #[test]
    fn pass_tables_report_medians_per_iteration() {
        let report = fake_report();
        let table = report.pass_table();
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(
            lines[0],
            "| lights | method | G-buffer | candidates | visibility | temporal | spatial | shading | total |"
        );
        // RIS and four ReSTIR rows at two light counts; the path tracers have no passes.
        assert_eq!(lines.len(), 2 + 2 * 5, "table:\n{table}");
        assert!(!table.contains("path, "), "path tracer rows in:\n{table}");
        // Per-iteration scales 1, 2, 4 over runs of 10, 20, 30 iterations: the median is 2.
        assert!(
            lines.contains(
                &"| 1,000 | RIS (no reuse) | 2.00 | 4.00 | 1.00 | 0.50 | 3.00 | 1.50 | 12.00 |"
            ),
            "table:\n{table}"
        );
        assert!(
            lines.contains(&"| 1,000,000 | ReSTIR DI, pairwise, defaults | 2.00 | 12.00 | 1.00 | 0.50 | 3.00 | 1.50 | 20.00 |"),
            "table:\n{table}"
        );
        let growth = report.pass_growth_table().expect("two light counts");
        let lines: Vec<&str> = growth.lines().collect();
        assert_eq!(
            lines[0],
            "| pass (ReSTIR DI, pairwise) | ms/iter @ 1,000 | ms/iter @ 1,000,000 | 1,000,000 / 1,000 |"
        );
        assert_eq!(lines.len(), 2 + PASSES.len() + 1, "table:\n{growth}");
        for expected in [
            "| G-buffer | 2.00 | 2.00 | 1.000x |",
            "| candidates | 4.00 | 12.00 | 3.000x |",
            "| shading | 1.50 | 1.50 | 1.000x |",
            "| total | 12.00 | 20.00 | 1.667x |",
        ] {
            assert!(
                lines.contains(&expected),
                "expected {expected:?} in:\n{growth}"
            );
        }
        // Light counts out of order: still smallest to largest.
        let mut reversed = report.clone();
        reversed.results.reverse();
        assert_eq!(
            reversed.pass_growth_table().as_deref(),
            Some(growth.as_str())
        );
        // A pass that takes no time (temporal reuse off) has no ratio.
        let mut untimed = report.clone();
        for m in untimed.results.iter_mut().flat_map(|lc| &mut lc.methods) {
            for r in &mut m.runs {
                if let Some(stats) = &mut r.restir_di {
                    stats.pass_seconds.temporal = 1e-9;
                }
            }
        }
        let growth = untimed.pass_growth_table().expect("two light counts");
        assert!(
            growth.contains("| temporal | 0.00 | 0.00 | n/a |"),
            "expected no ratio for an untimed pass in:\n{growth}"
        );
        // One light count: no growth.
        let mut one = report;
        one.results.truncate(1);
        assert_eq!(one.pass_growth_table(), None);
        assert!(one.to_markdown().contains("no growth per pass"));
    }
}
