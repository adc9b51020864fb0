//! `restir`: the command-line front end. Errors print one line and exit with code 2.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};

use restir::film::{self, AovSet, Image};
use restir::integrators::{
    self, Budget, IntegratorSettings, PathSettings, RenderSettings, RestirDiSettings,
    RestirGiSettings, RestirSettings,
};
use restir::lights::{
    EmitterSampling, Environment, EnvironmentError, EnvironmentSettings, LightSamplerKind,
};
use restir::sampling::sampler::SamplerKind;
use restir::scene::{self, Scene};
use restir::world::World;

mod bench;

#[derive(Parser)]
#[command(
    name = "restir",
    version,
    about = "An offline many-light renderer (Embree + ReSTIR)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a glTF scene (or the built-in default scene) to an OpenEXR file.
    Render(RenderArgs),
    /// Print what a glTF scene holds and every problem found in it.
    Info {
        /// The .gltf or .glb file.
        scene: PathBuf,
    },
    /// Write a generated scene (the default room, test scenes, or a many-light scene) as glTF.
    Generate(GenerateArgs),
    /// Equal-time benchmark of ReSTIR DI against the path tracer on many-light scenes, or with
    /// --gi of restir (ReSTIR DI and GI) against the path tracer on the default scene and a room
    /// lit through a window; writes a Markdown results file [default:
    /// bench/results-MACHINE.md, with --gi bench/results-gi-MACHINE.md].
    Bench(BenchArgs),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum IntegratorName {
    /// Unidirectional path tracer with NEE and MIS (the reference).
    Path,
    /// ReSTIR DI: direct lighting by spatiotemporal reservoir resampling.
    RestirDi,
    /// ReSTIR DI for the direct light and ReSTIR GI for the indirect light: the complete image.
    Restir,
}

#[derive(Args)]
struct RenderArgs {
    /// The .gltf or .glb scene; the built-in default scene when absent.
    scene: Option<PathBuf>,
    /// Output OpenEXR file.
    #[arg(short, long, default_value = "restir.exr")]
    output: PathBuf,
    /// Image width in pixels.
    #[arg(long, default_value_t = integrators::DEFAULT_WIDTH)]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = integrators::DEFAULT_HEIGHT)]
    height: u32,
    /// Samples (iterations) per pixel.
    #[arg(long, conflicts_with = "time")]
    spp: Option<u32>,
    /// Render for this many seconds instead of a fixed number of samples.
    #[arg(long)]
    time: Option<f64>,
    /// The integrator.
    #[arg(long, value_enum, default_value = "path")]
    integrator: IntegratorName,
    /// Longest path in bounces (1 = direct lighting only).
    #[arg(long)]
    max_depth: Option<u32>,
    /// How lights are chosen for next-event estimation and ReSTIR DI's light candidates:
    /// uniform, power, or tree (a light BVH choosing by importance at the shading point).
    #[arg(long)]
    light_sampler: Option<LightSamplerKind>,
    /// Where the pixels' uniform numbers come from: sobol (Owen-scrambled Sobol' points) or
    /// independent.
    #[arg(long)]
    sampler: Option<SamplerKind>,
    /// How points are drawn on emitters with an emissive texture: texel (cells of each
    /// triangle in proportion to the emission they hold) or uniform (uniformly by area, with
    /// the power of the texture's mean; for comparisons).
    #[arg(long)]
    emitter_sampling: Option<EmitterSampling>,
    #[command(flatten)]
    restir: RestirArgs,
    /// Environment light: an equirectangular (latitude-longitude) map of linear RGB radiance in
    /// W·sr⁻¹·m⁻², .exr (channels R, G, B) or .hdr (Radiance RGBE); the top row is +Y, the
    /// image's centre looks along +X and u = 0.75 along +Z (Blender/Cycles' mapping after the
    /// glTF import).
    #[arg(long, conflicts_with = "background")]
    env: Option<PathBuf>,
    /// Multiplier of the --env map's radiance (finite, >= 0).
    #[arg(long)]
    env_strength: Option<f32>,
    /// Rotation of the --env map about +Y, in degrees (right-handed: 90 turns the map's centre
    /// from +X to -Z).
    #[arg(long)]
    env_rotate: Option<f32>,
    /// A constant sky of linear RGB radiance R,G,B in W·sr⁻¹·m⁻² (each finite, >= 0).
    #[arg(long, value_parser = parse_rgb)]
    background: Option<glam::Vec3>,
    /// Seed of every random number; the same seed gives the same image for any --threads.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads (0 = every core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Camera by name or index (default: the scene's first camera, or a framing camera).
    #[arg(long)]
    camera: Option<String>,
    /// AOV layers to add to the EXR: a comma list of albedo, normal, depth, direct (emission
    /// seen by the camera plus direct lighting at the first hit), indirect (the rest of the
    /// radiance), and for --integrator restir-di the final reservoir's m (confidence), w
    /// (contribution weight) and light (selected light id of the last iteration, -1 for none);
    /// gi.m and gi.w are the m and w of the final ReSTIR GI reservoir (integrators with GI).
    #[arg(long)]
    aov: Option<AovSet>,
    /// Also write a tonemapped sRGB PNG preview next to the EXR.
    #[arg(long)]
    png: bool,
    /// Exposure multiplier for the PNG preview.
    #[arg(long, default_value_t = 1.0)]
    exposure: f32,
    /// Compare the result against this reference EXR and print RMSE and relMSE.
    #[arg(long = "ref")]
    reference: Option<PathBuf>,
}

/// Declares a struct of flags from one list of a settings struct's fields (`flag => field:
/// type`): each flag is `Option<T>`, so that `apply` keeps the base settings' value when it is
/// not given, and its help's `[default: ...]` is written at start-up from the settings'
/// `Default` ([`with_library_defaults`]), never by hand.
macro_rules! settings_args {
    ($name:ident for $settings:ident {
        $($(#[doc = $doc:literal])* $flag:ident => $field:ident: $ty:ty,)*
    }) => {
        #[derive(Args, Debug, Default, PartialEq)]
        struct $name {
            $($(#[doc = $doc])* #[arg(long)] $flag: Option<$ty>,)*
        }

        impl $name {
            /// `base` with every given flag applied.
            fn apply(&self, base: $settings) -> $settings {
                $settings {
                    $($field: self.$flag.clone().unwrap_or(base.$field),)*
                    ..base
                }
            }

            /// Each flag's id and the library's default value, as its help shows it.
            fn library_defaults() -> Vec<(&'static str, String)> {
                let d = $settings::default();
                vec![$((stringify!($flag), d.$field.to_string()),)*]
            }
        }
    };
}

settings_args! { DiArgs for RestirDiSettings {
    /// ReSTIR DI: initial light candidates per pixel.
    candidates => candidates: u32,
    /// ReSTIR DI: initial BSDF candidates per pixel.
    bsdf_candidates => bsdf_candidates: u32,
    /// ReSTIR DI: initial BSDF candidates per pixel where the first hit is glossy (GGX α < 0.2).
    glossy_bsdf_candidates => glossy_bsdf_candidates: u32,
    /// ReSTIR DI: where the BSDF candidates meet the light candidates: shading (MIS-combined
    /// with the final light sample, not reused), resampled (RIS candidates, reused, with
    /// visibility in every target) or auto (resampled at glossy hits, shading elsewhere).
    bsdf_strategy => bsdf_strategy: integrators::BsdfStrategy,
    /// ReSTIR DI: shadow-test the initial sample (true/false; resampled BSDF candidates imply
    /// it).
    visibility_reuse => visibility_reuse: bool,
    /// ReSTIR DI: temporal reuse (true/false).
    temporal => temporal: bool,
    /// ReSTIR DI: cap of the history's confidence in multiples of the current.
    m_cap => m_cap: f32,
    /// ReSTIR DI: spatial neighbours per pass.
    spatial_samples => spatial_samples: u32,
    /// ReSTIR DI: spatial reuse radius in pixels.
    radius => radius: f32,
    /// ReSTIR DI: spatial reuse passes.
    spatial_passes => spatial_passes: u32,
    /// ReSTIR DI: samples the last spatial pass picks among its inputs for shading (1 to 4;
    /// 1 shades the reservoir's sample alone).
    shading_samples => shading_samples: u32,
    /// ReSTIR DI: MIS weights of reuse: none, talbot or pairwise.
    bias_correction => bias_correction: integrators::BiasCorrection,
    /// ReSTIR DI: reuse shadow-ray results of unchanged samples (biased; see the README).
    visibility_cache => visibility_cache: bool,
    /// ReSTIR DI: draw light candidates from tiles of light points presampled each iteration
    /// (true/false; with --light-sampler power or uniform: tiles cannot draw from the tree).
    light_tiles => light_tiles: bool,
}}

settings_args! { GiArgs for RestirGiSettings {
    /// ReSTIR GI: temporal reuse (true/false).
    gi_temporal => temporal: bool,
    /// ReSTIR GI: cap of the history's confidence in multiples of the current.
    gi_m_cap => m_cap: f32,
    /// ReSTIR GI: spatial neighbours per pass.
    gi_spatial_samples => spatial_samples: u32,
    /// ReSTIR GI: spatial reuse radius in pixels.
    gi_radius => radius: f32,
    /// ReSTIR GI: spatial reuse passes.
    gi_spatial_passes => spatial_passes: u32,
    /// ReSTIR GI: samples the last spatial pass picks among its inputs for shading (1 to 4;
    /// 1 shades the reservoir's sample alone).
    gi_shading_samples => shading_samples: u32,
    /// ReSTIR GI: paths continued from a sharply glossy sample point (GGX α below 0.016), whose
    /// mean is its light (1 to 16; such a sample is never shared with other pixels).
    gi_glossy_paths => glossy_paths: u32,
    /// ReSTIR GI: MIS weights of reuse: none, talbot or pairwise.
    gi_bias_correction => bias_correction: integrators::BiasCorrection,
}}

/// The ReSTIR flags shared by `render` and `bench`: DI's, `--no-temporal`, and GI's.
#[derive(Args, Debug, Default, PartialEq)]
struct RestirArgs {
    #[command(flatten)]
    di: DiArgs,
    /// ReSTIR DI: no temporal reuse (the same as --temporal false).
    #[arg(long, conflicts_with = "temporal")]
    no_temporal: bool,
    #[command(flatten)]
    gi: GiArgs,
}

impl RestirArgs {
    /// True when any ReSTIR DI flag was given.
    fn any(&self) -> bool {
        self.di != DiArgs::default() || self.no_temporal
    }

    /// True when any ReSTIR GI flag was given.
    fn any_gi(&self) -> bool {
        self.gi != GiArgs::default()
    }

    /// `base` with every given DI flag applied.
    fn overlay(&self, base: RestirDiSettings) -> RestirDiSettings {
        let mut s = self.di.apply(base);
        s.temporal &= !self.no_temporal;
        s
    }

    /// Each DI and GI flag's id and the library's default value, as its help shows it.
    fn library_defaults() -> Vec<(&'static str, String)> {
        let mut table = DiArgs::library_defaults();
        table.extend(GiArgs::library_defaults());
        table
    }
}

/// The path tracer's flags' ids and the library's defaults, as their help shows them.
fn path_defaults() -> Vec<(&'static str, String)> {
    let d = PathSettings::default();
    vec![
        ("max_depth", d.max_depth.to_string()),
        ("light_sampler", d.light_sampler.to_string()),
    ]
}

/// Appends `[default: value]` to the help of each `(id, value)` argument of `cmd`.
fn append_defaults(mut cmd: clap::Command, defaults: &[(&'static str, String)]) -> clap::Command {
    for (id, value) in defaults {
        cmd = cmd.mut_arg(*id, |a| {
            let help = a.get_help().map(|h| h.to_string()).unwrap_or_default();
            a.help(format!("{help} [default: {value}]"))
        });
    }
    cmd
}

/// The command line with the library's defaults written into the help of the flags whose
/// absence means "the library's default" (`render` and `bench`).
fn with_library_defaults(cmd: clap::Command) -> clap::Command {
    cmd.mut_subcommand("render", |c| append_defaults(c, &render_defaults()))
        .mut_subcommand("bench", |c| {
            let mut table = bench_defaults();
            table.extend(RestirArgs::library_defaults());
            append_defaults(c, &table)
        })
}

/// The benchmark settings' flags and their defaults, as `restir bench`'s help shows them: the
/// options of both modes, of the many-light mode only, and of `--gi` only.
fn bench_defaults() -> Vec<(&'static str, String)> {
    let c = bench::EqualTimeSettings::default();
    let lights = bench::BenchSettings::default();
    let gi = bench::GiBenchSettings::default();
    let counts: Vec<String> = lights.lights.iter().map(usize::to_string).collect();
    vec![
        ("lights", counts.join(",")),
        ("width", c.width.to_string()),
        ("height", c.height.to_string()),
        ("seconds", c.seconds.to_string()),
        ("reference_spp", c.reference_spp.to_string()),
        ("seed", c.seed.to_string()),
        ("scene_seed", lights.scene_seed.to_string()),
        ("threads", c.threads.to_string()),
        ("repeat", c.repeat.to_string()),
        ("max_depth", gi.max_depth.to_string()),
    ]
}

/// The library defaults `restir render` shows: the ReSTIR DI and path tracer settings' and the
/// samples per pixel.
fn render_defaults() -> Vec<(&'static str, String)> {
    let mut table = RestirArgs::library_defaults();
    table.extend(path_defaults());
    table.push(("spp", integrators::DEFAULT_SPP.to_string()));
    table.push(("sampler", SamplerKind::default().name().to_string()));
    table.push((
        "emitter_sampling",
        EmitterSampling::default().name().to_string(),
    ));
    let env = EnvironmentSettings::default();
    table.push(("env_strength", env.strength.to_string()));
    table.push(("env_rotate", env.rotate_degrees.to_string()));
    table
}

#[derive(Args)]
struct BenchArgs {
    /// The GI benchmark: restir (ReSTIR DI and GI) against the path tracer on the default scene
    /// and a room lit by the sun through a window, instead of the many-light benchmark of
    /// ReSTIR DI.
    #[arg(long)]
    gi: bool,
    /// Emissive triangle counts, a comma list (many-light benchmark only).
    #[arg(long, value_delimiter = ',')]
    lights: Option<Vec<usize>>,
    /// Image width in pixels.
    #[arg(long)]
    width: Option<u32>,
    /// Image height in pixels.
    #[arg(long)]
    height: Option<u32>,
    /// Seconds each method renders, per repeat.
    #[arg(long)]
    seconds: Option<f64>,
    /// Samples per pixel of the path-traced reference, even.
    #[arg(long)]
    reference_spp: Option<u32>,
    /// Seed of the renders.
    #[arg(long)]
    seed: Option<u64>,
    /// Seed of the scene generator (many-light benchmark only).
    #[arg(long)]
    scene_seed: Option<u64>,
    /// Worker threads (0 = every core).
    #[arg(long)]
    threads: Option<usize>,
    /// Equal-time measurements per method with different seeds; the median is reported.
    #[arg(long)]
    repeat: Option<u32>,
    /// Longest path in bounces of every render of --gi: the reference, the path tracer and
    /// restir (the many-light benchmark is direct light only).
    #[arg(long)]
    max_depth: Option<u32>,
    /// Markdown results file [default: bench/results-MACHINE.md, with --gi
    /// bench/results-gi-MACHINE.md].
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// The settings of the RIS and ReSTIR DI rows (each ReSTIR row chooses its own
    /// --bias-correction), or with --gi of the restir row (DI and GI options).
    #[command(flatten)]
    restir: RestirArgs,
}

/// What `restir bench` runs: the many-light benchmark or, with `--gi`, the GI benchmark.
#[derive(Debug, PartialEq)]
enum BenchMode {
    /// ReSTIR DI on many-light scenes.
    Lights(bench::BenchSettings),
    /// `restir` on scenes with strong indirect light.
    Gi(bench::GiBenchSettings),
}

/// The command line as typed, program name shortened to `restir`, arguments with spaces quoted.
fn quoted_command_line() -> String {
    let mut words = vec!["restir".to_string()];
    for a in std::env::args().skip(1) {
        if a.is_empty() || a.contains(|c: char| c.is_whitespace() || c == '\'' || c == '"') {
            words.push(format!("'{}'", a.replace('\'', "'\\''")));
        } else {
            words.push(a);
        }
    }
    words.join(" ")
}

/// The benchmark `restir bench` with `args` runs, and its settings. Options of the other mode
/// are errors, never ignored.
fn bench_settings(args: &BenchArgs) -> Result<BenchMode> {
    let d = bench::EqualTimeSettings::default();
    let common = bench::EqualTimeSettings {
        width: args.width.unwrap_or(d.width),
        height: args.height.unwrap_or(d.height),
        seconds: args.seconds.unwrap_or(d.seconds),
        reference_spp: args.reference_spp.unwrap_or(d.reference_spp),
        seed: args.seed.unwrap_or(d.seed),
        threads: args.threads.unwrap_or(d.threads),
        repeat: args.repeat.unwrap_or(d.repeat),
    };
    check_size(common.width, common.height)?;
    let mode = if args.gi {
        for (given, flag) in [
            (args.lights.is_some(), "--lights"),
            (args.scene_seed.is_some(), "--scene-seed"),
        ] {
            if given {
                bail!("{flag} does not apply to bench --gi: it sets the many-light scenes, and --gi renders the default scene and a window room");
            }
        }
        let d = bench::GiBenchSettings::default();
        let settings = bench::GiBenchSettings {
            common,
            max_depth: args.max_depth.unwrap_or(d.max_depth),
            restir: RestirSettings {
                di: args.restir.overlay(d.restir.di),
                gi: args.restir.gi.apply(d.restir.gi),
            },
        };
        settings.validate()?;
        BenchMode::Gi(settings)
    } else {
        if args.restir.di.bias_correction.is_some() {
            bail!("--bias-correction does not apply to bench without --gi: the ReSTIR rows are one per bias correction (none, talbot, pairwise)");
        }
        if args.restir.any_gi() {
            bail!("the ReSTIR GI options apply to bench --gi only (the many-light rows are direct light only)");
        }
        if args.max_depth.is_some() {
            bail!("--max-depth applies to bench --gi only (the many-light rows are direct light only, max depth 1)");
        }
        let d = bench::BenchSettings::default();
        let settings = bench::BenchSettings {
            lights: args.lights.clone().unwrap_or(d.lights),
            scene_seed: args.scene_seed.unwrap_or(d.scene_seed),
            common,
            restir: args.restir.overlay(d.restir),
        };
        settings.validate()?;
        BenchMode::Lights(settings)
    };
    Ok(mode)
}

fn bench(args: BenchArgs) -> Result<()> {
    let mode = bench_settings(&args)?;
    let default_name = match mode {
        BenchMode::Lights(_) => "results",
        BenchMode::Gi(_) => "results-gi",
    };
    let output = args.output.unwrap_or_else(|| {
        let slug = bench::MachineInfo::detect().slug();
        PathBuf::from("bench").join(format!("{default_name}-{slug}.md"))
    });
    let mut log = |line: &str| eprintln!("{line}");
    let (markdown, printed) = match mode {
        BenchMode::Lights(settings) => {
            let report = bench::run(&settings, &quoted_command_line(), &mut log)?;
            let mut printed = format!(
                "{}\n{}\n{}",
                report.table(),
                report.timing_table(),
                report.pass_table()
            );
            if let Some(g) = report.pass_growth_table() {
                printed += &format!("\n{g}");
            }
            (report.to_markdown(), printed)
        }
        BenchMode::Gi(settings) => {
            let report = bench::gi::run(&settings, &quoted_command_line(), &mut log)?;
            let printed = format!(
                "{}\n{}\n{}",
                report.table(),
                report.reference_table(),
                report.pass_table()
            );
            (report.to_markdown(), printed)
        }
    };
    if let Some(dir) = output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
    }
    std::fs::write(&output, markdown).with_context(|| output.display().to_string())?;
    println!("{printed}");
    println!("-> {}", output.display());
    Ok(())
}

#[derive(Args)]
struct GenerateArgs {
    /// Which scene: default, cornell-box, punctual-lights, textured-emitter, one-texel-emitter,
    /// many-light-room, glossy, window-room, many-lights (with --emissive), or scale (with
    /// --triangles, --emissive, --instances); or test-scenes: every scene checked in under
    /// scenes/, written into the folder --output.
    #[arg(long, default_value = "many-lights")]
    kind: String,
    /// Emissive triangles for --kind many-lights [default: 1000] and scale [default: 100000].
    #[arg(long)]
    emissive: Option<usize>,
    /// World triangles for --kind scale, emitters included [default: 1000000].
    #[arg(long)]
    triangles: Option<usize>,
    /// For --kind scale: 1 keeps every triangle unique (one mesh); k > 1 places one tile mesh
    /// with 1/k of them k times [default: 1].
    #[arg(long)]
    instances: Option<usize>,
    /// Seed for --kind many-lights and scale [default: 1].
    #[arg(long)]
    seed: Option<u64>,
    /// Output .gltf or .glb; a folder for --kind test-scenes.
    #[arg(short, long)]
    output: PathBuf,
}

fn load_scene(path: Option<&Path>) -> Result<Scene> {
    match path {
        None => Ok(scene::generate::default_scene()),
        Some(p) => Ok(scene::load(p)?),
    }
}

fn check_size(width: u32, height: u32) -> Result<()> {
    for (name, v) in [("--width", width), ("--height", height)] {
        if v == 0 || v > integrators::MAX_IMAGE_SIDE {
            bail!(
                "{name} {v} is out of range (1 to {})",
                integrators::MAX_IMAGE_SIDE
            );
        }
    }
    Ok(())
}

fn png_path(exr: &Path) -> PathBuf {
    exr.with_extension("png")
}

/// The integrator and its settings that `restir render`'s flags ask for: the library's
/// defaults, with each given flag applied.
fn integrator_settings(args: &RenderArgs) -> Result<IntegratorSettings> {
    let light_sampler = args.light_sampler;
    Ok(match args.integrator {
        IntegratorName::Path => {
            if args.restir.any() || args.restir.any_gi() {
                bail!("ReSTIR options need --integrator restir or restir-di");
            }
            let d = PathSettings::default();
            IntegratorSettings::Path(PathSettings {
                max_depth: args.max_depth.unwrap_or(d.max_depth),
                light_sampler: light_sampler.unwrap_or(d.light_sampler),
                ..d
            })
        }
        IntegratorName::RestirDi => {
            if args.max_depth.is_some() {
                bail!("--max-depth applies to the path tracer and restir; ReSTIR DI is direct lighting only");
            }
            if args.restir.any_gi() {
                bail!("ReSTIR GI options need --integrator restir");
            }
            IntegratorSettings::RestirDi(di_settings(args)?)
        }
        IntegratorName::Restir => {
            let d = RestirGiSettings::default();
            let gi = args.restir.gi.apply(RestirGiSettings {
                max_depth: args.max_depth.unwrap_or(d.max_depth),
                light_sampler: light_sampler.unwrap_or(d.light_sampler),
                ..d
            });
            gi.validate()?;
            IntegratorSettings::Restir(RestirSettings {
                di: di_settings(args)?,
                gi,
            })
        }
    })
}

/// The ReSTIR DI settings `restir render`'s flags ask for.
fn di_settings(args: &RenderArgs) -> Result<RestirDiSettings> {
    let d = RestirDiSettings::default();
    let light_sampler = args.light_sampler.unwrap_or(d.light_sampler);
    let r = args.restir.overlay(d.with_light_sampler(light_sampler));
    r.validate()?;
    Ok(r)
}

/// The budget `--spp` or `--time` asks for.
fn budget(args: &RenderArgs) -> Result<Budget> {
    Ok(match (args.spp, args.time) {
        (_, Some(t)) if !(t > 0.0 && t.is_finite()) => {
            bail!("--time {t} must be a positive number of seconds")
        }
        (_, Some(t)) => Budget::Seconds(t),
        (Some(0), _) => bail!("--spp must be at least 1"),
        (Some(n), None) => Budget::Samples(n),
        (None, None) => Budget::Samples(integrators::DEFAULT_SPP),
    })
}

/// Parses `R,G,B`: three finite numbers >= 0.
fn parse_rgb(s: &str) -> Result<glam::Vec3, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let values: Vec<f32> = parts
        .iter()
        .map(|p| p.parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("{s:?} is not R,G,B (three numbers)"))?;
    match *values.as_slice() {
        [r, g, b] if values.iter().all(|v| v.is_finite() && *v >= 0.0) => {
            Ok(glam::Vec3::new(r, g, b))
        }
        [_, _, _] => Err(format!("{s:?}: each of R,G,B must be finite and >= 0")),
        _ => Err(format!("{s:?} is not R,G,B (three numbers)")),
    }
}

/// The environment light `--env` or `--background` ask for, loaded and checked.
fn environment(args: &RenderArgs) -> Result<Option<Environment>> {
    let d = EnvironmentSettings::default();
    let settings = EnvironmentSettings {
        strength: args.env_strength.unwrap_or(d.strength),
        rotate_degrees: args.env_rotate.unwrap_or(d.rotate_degrees),
    };
    if args.env.is_none() && (args.env_strength.is_some() || args.env_rotate.is_some()) {
        bail!("--env-strength and --env-rotate apply to an --env map, and none is given");
    }
    settings.validate().map_err(|e| {
        let flag = match e {
            EnvironmentError::Strength(_) => "--env-strength",
            _ => "--env-rotate",
        };
        anyhow!("{flag}: {e}")
    })?;
    Ok(match (&args.env, args.background) {
        (Some(path), _) => Some(Environment::load(path, settings)?),
        (None, Some(rgb)) => Some(Environment::constant(rgb)?),
        (None, None) => None,
    })
}

fn render(args: RenderArgs) -> Result<()> {
    let started = std::time::Instant::now();
    check_size(args.width, args.height)?;
    let budget = budget(&args)?;
    if !(args.exposure >= 0.0 && args.exposure.is_finite()) {
        bail!("--exposure {} must be a finite number >= 0", args.exposure);
    }
    // Read the reference first so that a bad path fails before a long render.
    let reference = match &args.reference {
        Some(p) => {
            let (w, h, rgb) = film::read_exr_rgb(p)?;
            if (w, h) != (args.width, args.height) {
                bail!(
                    "{}: reference is {w}x{h}, the render is {}x{}",
                    p.display(),
                    args.width,
                    args.height
                );
            }
            Some(Image::from_rgb(w, h, &rgb)?)
        }
        None => None,
    };
    let label = args
        .scene
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| "built-in default scene".to_string());
    let scene = load_scene(args.scene.as_deref())?;
    let loaded = started.elapsed().as_secs_f64();
    for w in &scene.warnings {
        eprintln!("warning: {label}: {w}");
    }
    let camera = scene::select_camera(&scene.cameras, args.camera.as_deref(), &scene.bounds())
        .with_context(|| label.clone())?;
    let integrator = integrator_settings(&args)?;
    let environment = environment(&args)?;
    let mut world = World::new(scene).with_context(|| label.clone())?;
    world.set_emitter_sampling(args.emitter_sampling.unwrap_or_default());
    world.set_environment(environment);
    let built = started.elapsed().as_secs_f64();
    let settings = RenderSettings {
        width: args.width,
        height: args.height,
        budget,
        seed: args.seed,
        threads: args.threads,
        camera,
        aovs: args.aov.unwrap_or_default(),
        integrator,
        sampler: args.sampler.unwrap_or_default(),
    };

    let bar = if std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {percent:>3}% {msg} [{elapsed_precise}<{eta_precise}]",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Some(b)
    } else {
        None
    };
    let mut first_pixel = None;
    let out = integrators::render(&world, &settings, &mut |p| {
        first_pixel.get_or_insert_with(|| started.elapsed().as_secs_f64());
        if let Some(b) = &bar {
            b.set_position((p.fraction * 1000.0) as u64);
            b.set_message(format!("{} spp", p.iterations_done));
        }
        true
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    film::write_exr(&out.image, &args.output)?;
    if args.png {
        film::write_png(&out.image, png_path(&args.output), args.exposure)?;
    }
    let s = out.stats;
    let secs = s.seconds.max(1e-9);
    println!(
        "{}: {}x{} {} spp in {:.2} s ({:.3} s/spp, {:.2} Msamples/s, {:.2} Mrays/s), {} NaN/Inf samples dropped, Embree {} -> {}{}",
        label,
        args.width,
        args.height,
        s.iterations,
        s.seconds,
        s.seconds / s.iterations.max(1) as f64,
        s.camera_samples as f64 / secs / 1e6,
        s.rays as f64 / secs / 1e6,
        s.rejected_samples,
        world.embree_version(),
        args.output.display(),
        if args.png {
            format!(" (+ {})", png_path(&args.output).display())
        } else {
            String::new()
        }
    );
    if let Some(line) = pass_times(&out) {
        println!("{line}");
    }
    println!(
        "time to first pixel {:.2} s: scene loaded in {loaded:.2} s, world built (environment map, Embree and lights) in {:.2} s, first iteration done {:.2} s later",
        first_pixel.unwrap_or(built),
        built - loaded,
        first_pixel.unwrap_or(built) - built
    );
    if let Some(r) = reference {
        println!(
            "vs {}: RMSE {:.6e}, relMSE {:.6e}",
            args.reference
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
            film::rmse(&out.image, &r)?,
            film::rel_mse(&out.image, &r)?
        );
    }
    Ok(())
}

/// The ReSTIR passes' milliseconds per iteration, for a ReSTIR render.
fn pass_times(out: &integrators::RenderOutput) -> Option<String> {
    let n = f64::from(out.stats.iterations.max(1));
    let ms = |s: f64| format!("{:.1}", 1e3 * s / n);
    let di = out.restir_di?.pass_seconds;
    let mut line = format!(
        "ms per iteration: gbuffer {}, DI candidates {}, visibility {}, temporal {}, spatial {}, shading {}",
        ms(di.gbuffer),
        ms(di.initial_candidates),
        ms(di.visibility),
        ms(di.temporal),
        ms(di.spatial),
        ms(di.shading)
    );
    if let Some(gi) = out.restir_gi.map(|g| g.pass_seconds) {
        line += &format!(
            "; GI initial {}, temporal {}, spatial {}, shading {}",
            ms(gi.initial_sample),
            ms(gi.temporal),
            ms(gi.spatial),
            ms(gi.shading)
        );
    }
    Some(line)
}

fn generate(args: GenerateArgs) -> Result<()> {
    use scene::generate as g;
    let counted = ["many-lights", "scale"].contains(&args.kind.as_str());
    if !counted && (args.emissive.is_some() || args.seed.is_some()) {
        bail!("--emissive and --seed apply to --kind many-lights and scale only");
    }
    if args.kind != "scale" && (args.triangles.is_some() || args.instances.is_some()) {
        bail!("--triangles and --instances apply to --kind scale only");
    }
    if args.kind == "test-scenes" {
        for path in scene::gltf_write::write_test_scenes(&args.output)? {
            println!("{}", path.display());
        }
        return Ok(());
    }
    let scene = match args.kind.as_str() {
        "default" => g::default_scene(),
        "cornell-box" => g::cornell_box(),
        "punctual-lights" => g::punctual_lights(),
        "textured-emitter" => g::textured_emitter(),
        "one-texel-emitter" => g::one_texel_emitter(),
        "many-light-room" => g::many_light_room(),
        "glossy" => g::glossy(),
        "window-room" => g::window_room(),
        "many-lights" => {
            let emissive = args.emissive.unwrap_or(1000);
            if emissive == 0 || emissive > 50_000_000 {
                bail!("--emissive {emissive} is out of range (1 to 50000000)");
            }
            g::many_lights(emissive, args.seed.unwrap_or(1))
        }
        "scale" => g::scale(
            g::ScaleCounts {
                triangles: args.triangles.unwrap_or(1_000_000),
                emissive: args.emissive.unwrap_or(100_000),
                instances: args.instances.unwrap_or(1),
            },
            args.seed.unwrap_or(1),
        )?,
        other => bail!("unknown --kind `{other}`"),
    };
    scene::gltf_write::write_gltf(&scene, &args.output)?;
    println!(
        "{}: {} world triangles",
        args.output.display(),
        scene.world_triangle_count()
    );
    Ok(())
}

/// An error and its causes on one line, each cause once (a cause that the message before it
/// already ends with is not repeated).
fn one_line(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        // A cause that its parent's message already ends with (`"…: {source}"`) is not repeated.
        if !line.ends_with(&text) {
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
    }
    line.replace('\n', " ")
}

/// Parses the command line (with the library's defaults in the help).
fn parse_cli<I, T>(args: I) -> Result<Cli, clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let matches = with_library_defaults(Cli::command()).try_get_matches_from(args)?;
    Cli::from_arg_matches(&matches)
}

fn main() -> ExitCode {
    let cli = parse_cli(std::env::args_os()).unwrap_or_else(|e| e.exit());
    let result = match cli.command {
        Command::Render(a) => render(a),
        Command::Info { scene } => scene::load(&scene)
            .map(|s| print!("{}", scene::info::report(&s, &scene.display().to_string())))
            .map_err(Into::into),
        Command::Generate(a) => generate(a),
        Command::Bench(a) => bench(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", one_line(&e));
            ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    fn parse(args: &[&str]) -> Result<Command, clap::Error> {
        parse_cli(args).map(|c| c.command)
    }

    fn mode_of(args: &[&str]) -> Result<BenchMode> {
        match parse(args)? {
            Command::Bench(a) => bench_settings(&a),
            _ => bail!("not a bench command"),
        }
    }

    /// The settings of a many-light `restir bench` command line.
    fn bench_of(args: &[&str]) -> Result<bench::BenchSettings> {
        match mode_of(args)? {
            BenchMode::Lights(s) => Ok(s),
            BenchMode::Gi(_) => bail!("a --gi benchmark"),
        }
    }

    /// The settings of a `restir bench --gi` command line.
    fn gi_of(args: &[&str]) -> Result<bench::GiBenchSettings> {
        match mode_of(args)? {
            BenchMode::Gi(s) => Ok(s),
            BenchMode::Lights(_) => bail!("a many-light benchmark"),
        }
    }

    #[test]
    fn bench_takes_the_restir_flags() {
        let s = bench_of(&["restir", "bench", "--no-temporal", "--radius", "8"]).expect("parse");
        assert_eq!(
            s.restir,
            RestirDiSettings {
                temporal: false,
                radius: 8.0,
                ..RestirDiSettings::default()
            }
        );
        let d = bench_of(&["restir", "bench"]).expect("parse");
        assert_eq!(d, bench::BenchSettings::default());
        let same =
            bench_of(&["restir", "bench", "--temporal", "false", "--radius", "8"]).expect("parse");
        assert_eq!(
            same.restir, s.restir,
            "--temporal false and --no-temporal differ"
        );
        let many = bench_of(&[
            "restir",
            "bench",
            "--candidates",
            "8",
            "--bsdf-candidates",
            "1",
            "--visibility-reuse",
            "false",
            "--m-cap",
            "5",
            "--spatial-samples",
            "3",
            "--spatial-passes",
            "2",
            "--visibility-cache",
            "true",
            "--shading-samples",
            "1",
            "--temporal",
            "true",
        ])
        .expect("parse");
        assert_eq!(
            many.restir,
            RestirDiSettings {
                candidates: 8,
                bsdf_candidates: 1,
                visibility_reuse: false,
                m_cap: 5.0,
                spatial_samples: 3,
                spatial_passes: 2,
                visibility_cache: true,
                shading_samples: 1,
                temporal: true,
                ..RestirDiSettings::default()
            }
        );
    }

    #[test]
    fn bench_rejects_bias_correction_and_bad_settings() {
        let e = bench_of(&["restir", "bench", "--bias-correction", "talbot"])
            .expect_err("--bias-correction accepted");
        assert!(
            e.to_string().contains("--bias-correction"),
            "expected the error to name the flag, got: {e}"
        );
        let e = bench_of(&["restir", "bench", "--m-cap", "0"]).expect_err("--m-cap 0 accepted");
        assert!(e.to_string().contains("m_cap"), "got: {e}");
    }

    #[test]
    fn bench_gi_takes_the_common_restir_and_depth_flags() {
        assert_eq!(
            gi_of(&["restir", "bench", "--gi"]).expect("parse"),
            bench::GiBenchSettings::default()
        );
        let s = gi_of(&[
            "restir",
            "bench",
            "--gi",
            "--width",
            "32",
            "--height",
            "18",
            "--seconds",
            "0.5",
            "--reference-spp",
            "64",
            "--seed",
            "3",
            "--threads",
            "1",
            "--repeat",
            "2",
            "--max-depth",
            "4",
            "--no-temporal",
            "--bias-correction",
            "talbot",
            "--gi-temporal",
            "false",
            "--gi-m-cap",
            "5",
            "--gi-spatial-samples",
            "3",
            "--gi-radius",
            "10",
            "--gi-spatial-passes",
            "2",
            "--gi-bias-correction",
            "none",
        ])
        .expect("parse");
        assert_eq!(
            s,
            bench::GiBenchSettings {
                common: bench::EqualTimeSettings {
                    width: 32,
                    height: 18,
                    seconds: 0.5,
                    reference_spp: 64,
                    seed: 3,
                    threads: 1,
                    repeat: 2,
                },
                max_depth: 4,
                restir: RestirSettings {
                    di: RestirDiSettings {
                        temporal: false,
                        bias_correction: integrators::BiasCorrection::Talbot,
                        ..RestirDiSettings::default()
                    },
                    gi: RestirGiSettings {
                        temporal: false,
                        m_cap: 5.0,
                        spatial_samples: 3,
                        radius: 10.0,
                        spatial_passes: 2,
                        bias_correction: integrators::BiasCorrection::None,
                        ..RestirGiSettings::default()
                    },
                },
            }
        );
        assert_eq!(
            s.methods(),
            vec![
                bench::gi::GiMethod::Path,
                bench::gi::GiMethod::Restir,
                bench::gi::GiMethod::RestirDefaults
            ]
        );
    }

    #[test]
    fn bench_modes_reject_each_others_flags() {
        for (args, flag) in [
            (&["--lights", "100"][..], "--lights"),
            (&["--scene-seed", "2"], "--scene-seed"),
        ] {
            let mut line = vec!["restir", "bench", "--gi"];
            line.extend(args);
            let e = mode_of(&line).expect_err("accepted");
            assert!(
                e.to_string().contains(flag) && e.to_string().contains("--gi"),
                "{line:?}: expected an error naming {flag} and --gi, got: {e}"
            );
            let mut line = vec!["restir", "bench"];
            line.extend(args);
            assert!(bench_of(&line).is_ok(), "{line:?} rejected");
        }
        for (args, flag) in [
            (&["--max-depth", "4"][..], "--max-depth"),
            (&["--gi-radius", "4"], "GI"),
            (&["--gi-bias-correction", "talbot"], "GI"),
            (&["--bias-correction", "talbot"], "--bias-correction"),
        ] {
            let mut line = vec!["restir", "bench"];
            line.extend(args);
            let e = mode_of(&line).expect_err("accepted");
            assert!(
                e.to_string().contains(flag) && e.to_string().contains("--gi"),
                "{line:?}: expected an error naming {flag} and --gi, got: {e}"
            );
            let mut line = vec!["restir", "bench", "--gi"];
            line.extend(args);
            assert!(gi_of(&line).is_ok(), "{line:?} rejected");
        }
        for (args, what) in [
            (&["--gi-m-cap", "0"][..], "m_cap"),
            (&["--m-cap", "0"], "m_cap"),
            (&["--max-depth", "0"], "max depth"),
            (&["--reference-spp", "3"], "reference spp"),
            (&["--width", "0"], "--width"),
        ] {
            let mut line = vec!["restir", "bench", "--gi"];
            line.extend(args);
            let e = mode_of(&line).expect_err("accepted");
            assert!(e.to_string().contains(what), "{line:?}: got: {e}");
        }
    }

    #[test]
    fn temporal_and_no_temporal_conflict() {
        for sub in ["render", "bench"] {
            let e = parse(&["restir", sub, "--temporal", "true", "--no-temporal"])
                .err()
                .unwrap_or_else(|| panic!("{sub}: --temporal true --no-temporal accepted"));
            assert_eq!(
                e.kind(),
                clap::error::ErrorKind::ArgumentConflict,
                "{sub}: {e}"
            );
        }
    }

    #[test]
    fn render_restir_flags_need_restir_di() {
        let Command::Render(a) =
            parse(&["restir", "render", "--no-temporal", "-o", "unused.exr"]).expect("parse")
        else {
            panic!("expected render");
        };
        assert!(a.restir.any(), "--no-temporal not seen as a ReSTIR flag");
        let e = render(a).expect_err("--no-temporal with the path tracer accepted");
        assert!(
            e.to_string()
                .contains("need --integrator restir or restir-di"),
            "got: {e}"
        );
        let Command::Render(a) = parse(&["restir", "render"]).expect("parse") else {
            panic!("expected render");
        };
        assert!(!a.restir.any(), "no ReSTIR flag given, but any() is true");
        let Command::Render(a) = parse(&[
            "restir",
            "render",
            "--integrator",
            "restir-di",
            "--light-sampler",
            "uniform",
            "--no-temporal",
        ])
        .expect("parse") else {
            panic!("expected render");
        };
        let base = RestirDiSettings {
            light_sampler: LightSamplerKind::Uniform,
            ..RestirDiSettings::default()
        };
        assert_eq!(
            a.restir.overlay(base.clone()),
            RestirDiSettings {
                temporal: false,
                ..base
            }
        );
    }

    #[test]
    fn every_aov_parses_and_is_in_the_help_and_the_readme() {
        let all = AovSet::ALL.to_string();
        let Command::Render(a) = parse(&["restir", "render", "--aov", &all]).expect("parse") else {
            panic!("expected render");
        };
        assert_eq!(a.aov, Some(AovSet::ALL), "--aov {all}");
        assert!(parse(&["restir", "render", "--aov", "direct,gi"]).is_err());
        let cli = Cli::command();
        let render = cli.find_subcommand("render").expect("render subcommand");
        let help = render
            .get_arguments()
            .find(|a| a.get_id() == "aov")
            .and_then(|a| a.get_help())
            .map(|h| h.to_string())
            .expect("--aov has a help");
        let readme = include_str!("../README.md");
        for aov in film::Aov::ALL {
            let name = aov.name();
            assert!(
                help.split(|c: char| c.is_whitespace() || c == ',' || c == ';')
                    .any(|word| word == name),
                "--aov's help does not name `{name}`: {help}"
            );
            let row = format!("| `{name}` | `{}`", aov.channel_names()[0]);
            assert!(
                readme.lines().any(|l| l.starts_with(&row)),
                "README's AOV table has no row starting {row:?}"
            );
        }
    }

    #[test]
    fn help_defaults_are_the_library_defaults() {
        // Every flag whose absence means "the library's default" shows that default in its
        // help, and giving the shown value explicitly changes nothing, so the help cannot
        // drift from the `Default` impls.
        let cli = with_library_defaults(Cli::command());
        let render = cli.find_subcommand("render").expect("render subcommand");
        let settings_of = |args: &[&str]| match parse(args).expect("parses") {
            Command::Render(a) => (
                integrator_settings(&a).expect("valid settings"),
                budget(&a).expect("a valid budget"),
            ),
            _ => unreachable!("a render command"),
        };
        let table = render_defaults();
        for (id, value) in &table {
            let arg = render
                .get_arguments()
                .find(|a| a.get_id() == *id)
                .unwrap_or_else(|| panic!("render has no flag {id}"));
            let help = arg.get_help().map(|h| h.to_string()).unwrap_or_default();
            assert!(
                help.ends_with(&format!("[default: {value}]")),
                "render --{id}: expected [default: {value}] in the help {help:?}"
            );
            let long = format!("--{}", arg.get_long().expect("a long flag"));
            let integrator = if *id == "max_depth" {
                "path"
            } else if id.starts_with("gi_") {
                "restir"
            } else {
                "restir-di"
            };
            // The light sampler's help names one default per part: each is checked where it
            // applies.
            let explicit = if *id == "light_sampler" {
                vec![
                    ("path", PathSettings::default().light_sampler.to_string()),
                    (
                        "restir-di",
                        RestirDiSettings::default().light_sampler.to_string(),
                    ),
                ]
            } else {
                vec![(integrator, value.clone())]
            };
            for (integrator, value) in explicit {
                let plain = ["restir", "render", "--integrator", integrator];
                let mut given = plain.to_vec();
                given.extend([long.as_str(), value.as_str()]);
                assert_eq!(
                    settings_of(&given),
                    settings_of(&plain),
                    "render {long} {value} (the default its help shows) differs from leaving it \
                     out"
                );
            }
        }
        // The README's option tables state the same defaults.
        let readme = include_str!("../README.md");
        for (id, value) in &table {
            let long = render
                .get_arguments()
                .find(|a| a.get_id() == *id)
                .and_then(|a| a.get_long())
                .expect("a long flag");
            let row = readme
                .lines()
                .find(|l| {
                    l.starts_with("| `")
                        && l.split('|')
                            .nth(1)
                            .is_some_and(|c| c.contains(&format!("`--{long}")))
                })
                .unwrap_or_else(|| panic!("README has no option row for --{long}"));
            let last = row.trim_end_matches('|').rsplit('|').next().unwrap_or("");
            assert!(
                last.contains(value.as_str()),
                "README: --{long}'s default is {value}, its row says {last:?}"
            );
        }
        // No valued flag of `render` is left without a default in its help, except those that
        // have none by nature.
        let without_default = [
            "scene",
            "time",
            "camera",
            "aov",
            "reference",
            "env",
            "background",
        ];
        for arg in render.get_arguments() {
            let id = arg.get_id().as_str();
            let valued = arg.get_action().takes_values() && arg.get_long().is_some();
            let shown = table.iter().any(|(t, _)| *t == id) || !arg.get_default_values().is_empty();
            assert!(
                !valued || shown || without_default.contains(&id),
                "render --{id} has no default in its help"
            );
        }
    }

    #[test]
    fn bench_help_defaults_are_the_library_defaults() {
        // Every valued flag of `bench` shows its default in its help, taken from the `Default`
        // impls, and giving the shown value explicitly changes nothing in each mode the flag
        // applies to; in the other mode the flag is an error.
        let cli = with_library_defaults(Cli::command());
        let bench = cli.find_subcommand("bench").expect("bench subcommand");
        let mut table = bench_defaults();
        table.extend(RestirArgs::library_defaults());
        let lights_only = ["lights", "scene_seed"];
        let gi_only =
            |id: &str| id.starts_with("gi_") || ["max_depth", "bias_correction"].contains(&id);
        for (id, value) in &table {
            let arg = bench
                .get_arguments()
                .find(|a| a.get_id() == *id)
                .unwrap_or_else(|| panic!("bench has no flag {id}"));
            let help = arg.get_help().map(|h| h.to_string()).unwrap_or_default();
            assert!(
                help.ends_with(&format!("[default: {value}]")),
                "bench --{id}: expected [default: {value}] in the help {help:?}"
            );
            let long = format!("--{}", arg.get_long().expect("a long flag"));
            for gi in [false, true] {
                let plain: &[&str] = if gi {
                    &["restir", "bench", "--gi"]
                } else {
                    &["restir", "bench"]
                };
                let mut given = plain.to_vec();
                given.extend([long.as_str(), value.as_str()]);
                let applies = if gi {
                    !lights_only.contains(id)
                } else {
                    !gi_only(id)
                };
                if applies {
                    assert_eq!(
                        mode_of(&given).expect("valid"),
                        mode_of(plain).expect("valid"),
                        "{given:?}: the default its help shows differs from leaving it out"
                    );
                } else {
                    assert!(mode_of(&given).is_err(), "{given:?} accepted");
                }
            }
        }
        // No valued flag of `bench` is left without a default in its help (--output states its
        // own).
        for arg in bench.get_arguments() {
            let id = arg.get_id().as_str();
            let valued = arg.get_action().takes_values() && arg.get_long().is_some();
            let shown = table.iter().any(|(t, _)| *t == id);
            assert!(
                !valued || shown || id == "output",
                "bench --{id} has no default in its help"
            );
        }
    }
}
