//! Random numbers, warps from the unit square to shapes (each `sample_*` beside its `pdf_*`), and
//! discrete distributions.

pub mod alias;
pub mod rng;

pub use rng::Rng;
