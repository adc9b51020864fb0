//! Integrators and the render loop: [`path`] is the reference path tracer; [`render`] runs
//! iterations of the chosen integrator over the film.

pub mod path;
pub mod render;
pub mod restir_di;

pub use path::{PathSettings, PathTracer};
pub use render::{
    render, Budget, IntegratorSettings, Progress, RenderError, RenderOutput, RenderSettings,
    RenderStats, DEFAULT_HEIGHT, DEFAULT_SPP, DEFAULT_WIDTH, MAX_IMAGE_SIDE,
};
pub use restir_di::{
    BiasCorrection, RestirDi, RestirDiError, RestirDiPassSeconds, RestirDiSettings, RestirDiStats,
};
