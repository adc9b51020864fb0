//! The render loop: iterations of the chosen integrator ([`Iterate`]) over the whole image until
//! the budget (samples per pixel or seconds) is spent, on a rayon pool of the requested size.
//!
//! Determinism: every pixel's random numbers are keyed by the seed, the pixel and the iteration
//! ([`View::pixel_sampler`]) and each pixel is accumulated by one task in iteration order, so an
//! image depends on the seed and the number of iterations, never on the thread count.

use std::time::Instant;

use super::iteration::{Iterate, View};
use super::path::{PathSettings, PathTracer};
use super::pool::RenderPool;
use super::restir::{Restir, RestirError};
use super::restir_di::{RestirDiSettings, RestirDiStats};
use super::restir_gi::{RestirGiSettings, RestirGiStats};
use crate::film::{AovSet, Film, FilmError, Image};
use crate::sampling::sampler::SamplerKind;
use crate::scene::Camera;
use crate::world::World;

/// Image width when none is given (the CLI's `--width`, the C API's default).
pub const DEFAULT_WIDTH: u32 = 640;
/// Image height when none is given.
pub const DEFAULT_HEIGHT: u32 = 360;
/// Samples per pixel when neither samples nor time are given.
pub const DEFAULT_SPP: u32 = 16;
/// Largest accepted image side, in pixels.
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// Which integrator renders, with its settings.
#[derive(Clone, Debug, PartialEq)]
pub enum IntegratorSettings {
    /// The reference path tracer.
    Path(PathSettings),
    /// ReSTIR DI (direct lighting by spatiotemporal reservoir resampling).
    RestirDi(RestirDiSettings),
    /// ReSTIR DI for the direct light and ReSTIR GI for the indirect light: the complete image.
    Restir(RestirSettings),
}

/// The settings of `--integrator restir`: ReSTIR DI's and ReSTIR GI's.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RestirSettings {
    /// Direct light at the primary hits.
    pub di: RestirDiSettings,
    /// Indirect light.
    pub gi: RestirGiSettings,
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        IntegratorSettings::Path(PathSettings::default())
    }
}

/// When to stop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Budget {
    /// This many iterations (samples per pixel for the path tracer).
    Samples(u32),
    /// Iterate until this many seconds have passed (at least one iteration).
    Seconds(f64),
}

/// Everything a render needs besides the world.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Samples or time.
    pub budget: Budget,
    /// Seed of every random number of the render.
    pub seed: u64,
    /// Worker threads; 0 uses every core.
    pub threads: usize,
    /// The camera.
    pub camera: Camera,
    /// AOV layers to record beside the colour.
    pub aovs: AovSet,
    /// The integrator.
    pub integrator: IntegratorSettings,
    /// Where the pixels' uniform numbers come from.
    pub sampler: SamplerKind,
}

impl RenderSettings {
    /// What each iteration renders: size, seed and camera.
    pub fn view(&self) -> View<'_> {
        View {
            width: self.width,
            height: self.height,
            seed: self.seed,
            camera: &self.camera,
            sampler: self.sampler,
        }
    }
}

/// Counters of a finished render.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenderStats {
    /// Iterations completed (samples per pixel).
    pub iterations: u32,
    /// Camera samples taken (iterations × pixels).
    pub camera_samples: u64,
    /// Rays traced, closest-hit and shadow.
    pub rays: u64,
    /// Samples dropped because they were NaN or infinite.
    pub rejected_samples: u64,
    /// Wall-clock seconds spent iterating.
    pub seconds: f64,
    /// True when the progress callback asked to stop early.
    pub cancelled: bool,
}

/// Where a render is, for progress reporting.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// Iterations done so far.
    pub iterations_done: u32,
    /// Fraction of the budget spent, in [0, 1].
    pub fraction: f64,
    /// Seconds since the render began.
    pub elapsed: f64,
}

/// Errors of [`render`].
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The image size is not usable.
    #[error("{0}")]
    Film(#[from] FilmError),
    /// The thread pool could not be created.
    #[error("cannot start {threads} render threads: {message}")]
    Threads {
        /// Requested threads.
        threads: usize,
        /// The reason.
        message: String,
    },
    /// AOVs the chosen integrator cannot produce.
    #[error("{0}")]
    Aovs(String),
    /// ReSTIR settings out of range.
    #[error("{0}")]
    Restir(#[from] RestirError),
    /// A budget of zero samples or a non-positive time.
    #[error("invalid budget: {0}")]
    Budget(String),
}

/// A finished render: the image (colour and AOVs) and its counters.
pub struct RenderOutput {
    /// The image.
    pub image: Image,
    /// Counters.
    pub stats: RenderStats,
    /// ReSTIR DI's own counters (rays per stage) when a ReSTIR integrator rendered.
    pub restir_di: Option<RestirDiStats>,
    /// ReSTIR GI's own counters when `restir` rendered.
    pub restir_gi: Option<RestirGiStats>,
}

/// Renders `world` as `settings` say, on a pool of `settings.threads` threads started for this
/// call and joined before it returns. `progress` is called after every iteration and may
/// return `false` to stop early (the image then holds the iterations done so far).
pub fn render(
    world: &World,
    settings: &RenderSettings,
    progress: &mut dyn FnMut(&Progress) -> bool,
) -> Result<RenderOutput, RenderError> {
    check(settings)?;
    let pool = RenderPool::new(settings.threads)?;
    render_on(&pool, world, settings, progress)
}

/// [`render`] on an existing pool (a host that renders many frames keeps one); the pool's
/// thread count is used, whatever `settings.threads` says.
pub fn render_on(
    pool: &RenderPool,
    world: &World,
    settings: &RenderSettings,
    progress: &mut dyn FnMut(&Progress) -> bool,
) -> Result<RenderOutput, RenderError> {
    check(settings)?;
    let mut film = Film::new(settings.width, settings.height, settings.aovs)?;
    // Built on the pool: the light samplers use parallel iterators, which would otherwise start
    // rayon's global pool.
    let mut integrator = pool.install(|| -> Result<_, RenderError> {
        Ok(match &settings.integrator {
            IntegratorSettings::Path(p) => Built::Path(PathTracer::new(world, p.clone())),
            IntegratorSettings::RestirDi(r) => {
                Built::Restir(Box::new(Restir::new(world, r.clone(), None)?))
            }
            IntegratorSettings::Restir(r) => Built::Restir(Box::new(Restir::new(
                world,
                r.di.clone(),
                Some(r.gi.clone()),
            )?)),
        })
    })?;
    let view = settings.view();
    let start = Instant::now();
    let mut stats = RenderStats::default();
    loop {
        let iterate = integrator.as_iterate();
        let rays = pool.install(|| iterate.iterate(&view, stats.iterations, &mut film));
        stats.rays += rays;
        stats.iterations += 1;
        let elapsed = start.elapsed().as_secs_f64();
        let (fraction, done) = match settings.budget {
            Budget::Samples(n) => (stats.iterations as f64 / n as f64, stats.iterations >= n),
            Budget::Seconds(t) => ((elapsed / t).min(1.0), elapsed >= t),
        };
        let keep_going = progress(&Progress {
            iterations_done: stats.iterations,
            fraction,
            elapsed,
        });
        if done {
            break;
        }
        if !keep_going {
            stats.cancelled = true;
            break;
        }
    }
    stats.seconds = start.elapsed().as_secs_f64();
    stats.camera_samples = stats.iterations as u64 * settings.width as u64 * settings.height as u64;
    stats.rejected_samples = film.rejected_samples();
    Ok(RenderOutput {
        image: film.image(),
        stats,
        restir_di: match &integrator {
            Built::Restir(r) => Some(r.di().stats()),
            Built::Path(_) => None,
        },
        restir_gi: match &integrator {
            Built::Restir(r) => r.gi().map(|g| g.stats()),
            Built::Path(_) => None,
        },
    })
}

/// The integrator a render built, held concretely so that ReSTIR's counters can be read after
/// the loop.
enum Built<'w> {
    Path(PathTracer<'w>),
    Restir(Box<Restir<'w>>),
}

impl Built<'_> {
    fn as_iterate(&mut self) -> &mut (dyn Iterate + Send) {
        match self {
            Built::Path(p) => p,
            Built::Restir(r) => r.as_mut(),
        }
    }
}

/// The checks that need no world: the budget and the AOVs' integrator.
fn check(settings: &RenderSettings) -> Result<(), RenderError> {
    match settings.budget {
        Budget::Samples(0) => return Err(RenderError::Budget("0 samples per pixel".into())),
        Budget::Seconds(t) if !(t > 0.0 && t.is_finite()) => {
            return Err(RenderError::Budget(format!("{t} seconds")))
        }
        _ => {}
    }
    if matches!(settings.integrator, IntegratorSettings::Path(_))
        && !settings.aovs.needing_reservoirs().is_empty()
    {
        return Err(RenderError::Aovs(
            "the reservoir AOVs (M, W, light) need a ReSTIR integrator (restir-di or restir)"
                .into(),
        ));
    }
    if !matches!(settings.integrator, IntegratorSettings::Restir(_))
        && !settings.aovs.needing_gi().is_empty()
    {
        return Err(RenderError::Aovs(
            "the ReSTIR GI AOVs (gi.m, gi.w) need the restir integrator".into(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::generate;

    fn settings(world: &World, aovs: AovSet, integrator: IntegratorSettings) -> RenderSettings {
        RenderSettings {
            width: 4,
            height: 3,
            budget: Budget::Samples(1),
            seed: 0,
            threads: 1,
            camera: world.scene.cameras[0].clone(),
            aovs,
            integrator,
            sampler: SamplerKind::default(),
        }
    }

    #[test]
    fn reservoir_aovs_need_restir() {
        let world = World::new(generate::cornell_box()).expect("world");
        let path = IntegratorSettings::default();
        let s = settings(&world, AovSet::RESTIR, path.clone());
        let err = render(&world, &s, &mut |_| true).err().expect("an error");
        assert!(err.to_string().contains("ReSTIR integrator"), "{err}");
        let s = settings(&world, AovSet::SURFACE, path);
        assert!(render(&world, &s, &mut |_| true).is_ok());
        let di = IntegratorSettings::RestirDi(Default::default());
        let s = settings(&world, AovSet::RESTIR, di.clone());
        let err = render(&world, &s, &mut |_| true).err().expect("an error");
        assert!(err.to_string().contains("GI AOVs"), "{err}");
        let s = settings(&world, AovSet::RESTIR.difference(AovSet::GI), di);
        assert!(render(&world, &s, &mut |_| true).is_ok());
        let restir = IntegratorSettings::Restir(Default::default());
        let s = settings(&world, AovSet::ALL, restir);
        assert!(render(&world, &s, &mut |_| true).is_ok());
    }

    #[test]
    fn bad_budgets_are_errors() {
        let world = World::new(generate::cornell_box()).expect("world");
        let mut s = settings(&world, AovSet::EMPTY, IntegratorSettings::default());
        s.budget = Budget::Samples(0);
        assert!(matches!(
            render(&world, &s, &mut |_| true),
            Err(RenderError::Budget(_))
        ));
        s.budget = Budget::Seconds(f64::NAN);
        assert!(matches!(
            render(&world, &s, &mut |_| true),
            Err(RenderError::Budget(_))
        ));
    }

    #[test]
    fn cancelling_stops_after_the_current_iteration() {
        let world = World::new(generate::cornell_box()).expect("world");
        let mut s = settings(&world, AovSet::EMPTY, IntegratorSettings::default());
        s.budget = Budget::Samples(50);
        let out = render(&world, &s, &mut |p| p.iterations_done < 3).expect("render");
        assert!(out.stats.cancelled);
        assert_eq!(out.stats.iterations, 3);
    }
}
