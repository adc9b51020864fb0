//! Random numbers, warps from the unit square to shapes (each `sample_*` beside its `pdf_*`), and
//! discrete and piecewise-constant distributions.

pub mod alias;
#[cfg(test)]
pub(crate) mod chi2;
pub mod distribution;
pub mod reservoir;
pub mod rng;
pub mod sampler;
pub mod sobol;
pub mod warp;

pub use rng::Rng;
