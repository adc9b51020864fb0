//! The film: per-pixel accumulation, AOVs, EXR and PNG output, image comparison.
//!
//! - [`Film`] accumulates linear RGB radiance samples with a box filter (a sample counts for the
//!   pixel it was jittered in; a pixel's value is the mean of its accepted samples), plus the
//!   optional [`Aov`] channels. Non-finite samples are rejected and counted.
//! - [`Image`] is the resolved result: named `f32` channels (`R`, `G`, `B`, `albedo.R`, ...).
//! - [`write_exr`] / [`read_exr_rgb`] store and load linear float images; [`write_png`] writes
//!   a tonemapped 8-bit sRGB preview.
//! - [`rmse`] and [`rel_mse`] compare an image against a reference.
//!
//! Determinism: the film is filled by rows ([`Film::rows_mut`]), one task per row, so every
//! pixel's sums are touched by one thread, in the order that thread adds its samples, and the
//! image does not depend on the number of threads.

mod accum;
mod aov;
mod compare;
mod exr_io;
mod image;
mod png_io;

pub use accum::{Film, FilmRow, FilmSample, Pixel, ReservoirAovs};
pub use aov::{Aov, AovSet};
pub use compare::{rel_mse, rmse, REL_MSE_EPSILON};
pub use exr_io::{read_exr_rgb, read_exr_rgb_from, write_exr};
pub use image::{Channel, Image};
pub use png_io::{srgb_oetf, tonemap_to_srgb8, write_png};

use std::path::PathBuf;

/// Everything that can go wrong in the film module.
#[derive(Debug, thiserror::Error)]
pub enum FilmError {
    /// An AOV name that is not one of [`Aov::name`]'s.
    #[error(
        "unknown AOV `{name}` (expected a comma-separated list of: {})",
        aov::names_list()
    )]
    UnknownAov {
        /// The name as given.
        name: String,
    },
    /// A film or image with a zero dimension, or one too large to address.
    #[error("invalid image size {width}x{height} (both must be at least 1 and the pixel count must fit in memory)")]
    InvalidSize {
        /// Requested width in pixels.
        width: u32,
        /// Requested height in pixels.
        height: u32,
    },
    /// A channel whose sample count differs from width × height.
    #[error("channel `{name}` has {found} samples, expected {expected} (width x height)")]
    ChannelLength {
        /// Channel name.
        name: String,
        /// width × height.
        expected: usize,
        /// Samples supplied.
        found: usize,
    },
    /// Two channels with the same name in one image.
    #[error("duplicate channel `{name}`")]
    DuplicateChannel {
        /// Channel name.
        name: String,
    },
    /// An image lacks a channel an operation needs.
    #[error("image has no channel `{name}`")]
    MissingChannel {
        /// Channel name.
        name: String,
    },
    /// Two images that must have the same size do not.
    #[error("image size mismatch: {test_width}x{test_height} vs. reference {reference_width}x{reference_height}")]
    SizeMismatch {
        /// Width of the image under test.
        test_width: u32,
        /// Height of the image under test.
        test_height: u32,
        /// Width of the reference.
        reference_width: u32,
        /// Height of the reference.
        reference_height: u32,
    },
    /// A NaN or infinite value where a comparison needs finite values.
    #[error(
        "non-finite value {value} in the {which} image at pixel ({x}, {y}), channel {channel}"
    )]
    NonFinite {
        /// `"test"` or `"reference"`.
        which: &'static str,
        /// Pixel column.
        x: u32,
        /// Pixel row.
        y: u32,
        /// RGB channel index (0 = R).
        channel: usize,
        /// The offending value.
        value: f32,
    },
    /// A PNG exposure that is negative, NaN or infinite.
    #[error("invalid exposure {0} (must be finite and >= 0)")]
    InvalidExposure(f32),
    /// Reading or writing an EXR file failed.
    #[error("EXR file {}: {source}", path.display())]
    Exr {
        /// The file.
        path: PathBuf,
        /// What the EXR library reported.
        #[source]
        source: ::exr::error::Error,
    },
    /// An EXR file without the channels an operation needs.
    #[error("EXR file {}: {reason}", path.display())]
    ExrContent {
        /// The file.
        path: PathBuf,
        /// What is missing or unsupported.
        reason: String,
    },
    /// Creating or writing a file failed.
    #[error("file {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// Encoding a PNG file failed.
    #[error("PNG file {}: {source}", path.display())]
    Png {
        /// The file.
        path: PathBuf,
        /// What the PNG encoder reported.
        #[source]
        source: ::png::EncodingError,
    },
}
