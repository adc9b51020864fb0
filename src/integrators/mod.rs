//! Integrators and the render loop, from the bottom up:
//! - [`iteration`]: what every integrator shares: the [`Iterate`] trait, the [`View`] an
//!   iteration renders, camera rays and per-pixel random streams;
//! - [`path`]: the reference path tracer;
//! - [`gbuffer`]: primary hits, the first stage of the ReSTIR integrators;
//! - [`reuse`]: the ReSTIR reuse machinery (reservoirs, ping-pong buffers, temporal and spatial
//!   reuse, MIS bias correction), generic over the sample and its shift;
//! - [`domain`]: a pixel's shading domain (its primary hit, material resolved);
//! - [`restir_di`]: ReSTIR DI, one file per stage;
//! - [`restir_gi`]: ReSTIR GI, one file per stage, on the same reuse machinery;
//! - [`restir`]: the ReSTIR driver: surfaces once, DI and optionally GI, shading;
//! - [`pool`]: the render threads, joined when their pool is dropped;
//! - [`render`]: the render loop, which runs any of them; nothing below depends on it.

#[cfg(test)]
mod alpha_tests;
#[cfg(test)]
pub(crate) mod convergence;
pub(crate) mod domain;
#[cfg(test)]
mod environment_tests;
pub mod gbuffer;
pub mod iteration;
pub mod path;
pub mod pool;
pub mod render;
pub mod restir;
pub mod restir_di;
pub mod restir_gi;
pub mod reuse;
#[cfg(test)]
mod texel_tests;

pub use iteration::{Iterate, View};
pub use path::{PathSettings, PathTracer};
pub use pool::RenderPool;
pub use render::{
    render, render_on, Budget, IntegratorSettings, Progress, RenderError, RenderOutput,
    RenderSettings, RenderStats, RestirSettings, DEFAULT_HEIGHT, DEFAULT_SPP, DEFAULT_WIDTH,
    MAX_IMAGE_SIDE,
};
pub use restir::{Restir, RestirError};
pub use restir_di::{
    BsdfStrategy, DiReservoir, DiSample, RestirDi, RestirDiError, RestirDiPassSeconds,
    RestirDiSettings, RestirDiStats,
};
pub use restir_gi::{
    GiReservoir, GiSample, RestirGi, RestirGiError, RestirGiPassSeconds, RestirGiSettings,
    RestirGiStats,
};
pub use reuse::BiasCorrection;
