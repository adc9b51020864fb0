//! Where the integrators' uniform numbers come from (docs/restir.md §12): the [`Sampler`]
//! trait, implemented by the independent [`Rng`] and by the Owen-scrambled Sobol' sampler
//! ([`SobolSampler`]), and [`PixelSampler`], the one a render chooses by [`SamplerKind`].
//!
//! Dimensions: every draw takes the next dimension of the sample; a caller with a fixed layout
//! (a path's bounce) moves to its first dimension with [`Sampler::start_dimension`], so that the
//! same purpose always gets the same dimensions. The independent sampler ignores dimensions.

use std::fmt;
use std::str::FromStr;

use glam::Vec2;

use super::alias::SelectionU;
use super::sobol::SobolSampler;
use super::Rng;

/// A source of uniform numbers for one sample of one pixel.
pub trait Sampler {
    /// The next draw takes dimension `dimension` (and the draws after it the following ones).
    fn start_dimension(&mut self, dimension: u32);
    /// A uniform float in [0, 1).
    fn next_f32(&mut self) -> f32;
    /// A uniform point in [0, 1)².
    fn next_vec2(&mut self) -> Vec2;
    /// 64 uniform bits, for a uniform choice among any number of items (one dimension).
    fn next_u64(&mut self) -> u64;
    /// The uniforms of one discrete selection (one dimension).
    fn next_selection(&mut self) -> SelectionU;
}

impl Sampler for Rng {
    #[inline]
    fn start_dimension(&mut self, _dimension: u32) {}

    #[inline]
    fn next_f32(&mut self) -> f32 {
        Rng::next_f32(self)
    }

    #[inline]
    fn next_vec2(&mut self) -> Vec2 {
        Rng::next_vec2(self)
    }

    #[inline]
    fn next_u64(&mut self) -> u64 {
        Rng::next_u64(self)
    }

    #[inline]
    fn next_selection(&mut self) -> SelectionU {
        SelectionU::from_rng(self)
    }
}

impl Sampler for SobolSampler {
    #[inline]
    fn start_dimension(&mut self, dimension: u32) {
        SobolSampler::start_dimension(self, dimension);
    }

    #[inline]
    fn next_f32(&mut self) -> f32 {
        SobolSampler::next_f32(self)
    }

    #[inline]
    fn next_vec2(&mut self) -> Vec2 {
        SobolSampler::next_vec2(self)
    }

    #[inline]
    fn next_u64(&mut self) -> u64 {
        SobolSampler::next_u64(self)
    }

    #[inline]
    fn next_selection(&mut self) -> SelectionU {
        SobolSampler::next_selection(self)
    }
}

/// Which sampler a render draws its pixels' numbers from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum SamplerKind {
    /// Independent uniform numbers (PCG32 streams).
    Independent,
    /// Owen-scrambled Sobol' points. The default: per sample it lowered the error of every
    /// integrator on every scene measured (1.1x to 3.7x in relMSE), and at equal time the
    /// path tracer's by 1.5x (max depth 8) and 3.2x (max depth 1) on a GI scene with point,
    /// spot, sun and emissive lights, its extra cost per sample being 13-17% (README,
    /// "Samplers").
    #[default]
    Sobol,
}

impl SamplerKind {
    /// Every kind, in the order of the stable C ABI values.
    pub const ALL: [SamplerKind; 2] = [SamplerKind::Independent, SamplerKind::Sobol];

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            SamplerKind::Independent => "independent",
            SamplerKind::Sobol => "sobol",
        }
    }

    /// The sampler of sample `index` (the pixel's sample number or the iteration) of `pixel`,
    /// for the camera path (`purpose` `None`) or for a stage of its own (`Some(stage)`): each
    /// purpose gets its own scrambles, or its own independent stream.
    #[inline]
    pub fn sampler(self, seed: u64, pixel: u64, purpose: Option<u64>, index: u32) -> PixelSampler {
        let index_key = u64::from(index);
        match (self, purpose) {
            // The streams the independent renderer has always used: (pixel, index[, stage]).
            (SamplerKind::Independent, None) => {
                PixelSampler::Independent(Rng::for_key(seed, &[pixel, index_key]))
            }
            (SamplerKind::Independent, Some(stage)) => {
                PixelSampler::Independent(Rng::for_key(seed, &[pixel, index_key, stage]))
            }
            (SamplerKind::Sobol, None) => {
                PixelSampler::Sobol(SobolSampler::for_key(seed, &[pixel], index))
            }
            (SamplerKind::Sobol, Some(stage)) => {
                PixelSampler::Sobol(SobolSampler::for_key(seed, &[pixel, stage], index))
            }
        }
    }
}

impl fmt::Display for SamplerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A sampler name that is not one of [`SamplerKind::ALL`].
#[derive(Debug, thiserror::Error)]
#[error("unknown sampler {0:?} (expected independent or sobol)")]
pub struct UnknownSampler(String);

impl FromStr for SamplerKind {
    type Err = UnknownSampler;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SamplerKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownSampler(s.to_string()))
    }
}

/// The sampler of one pixel's sample, as the render's [`SamplerKind`] chose it.
#[derive(Clone, Debug)]
pub enum PixelSampler {
    /// Independent numbers.
    Independent(Rng),
    /// Owen-scrambled Sobol' points.
    Sobol(SobolSampler),
}

impl Sampler for PixelSampler {
    #[inline]
    fn start_dimension(&mut self, dimension: u32) {
        match self {
            PixelSampler::Independent(r) => r.start_dimension(dimension),
            PixelSampler::Sobol(s) => s.start_dimension(dimension),
        }
    }

    #[inline]
    fn next_f32(&mut self) -> f32 {
        match self {
            PixelSampler::Independent(r) => r.next_f32(),
            PixelSampler::Sobol(s) => s.next_f32(),
        }
    }

    #[inline]
    fn next_vec2(&mut self) -> Vec2 {
        match self {
            PixelSampler::Independent(r) => r.next_vec2(),
            PixelSampler::Sobol(s) => s.next_vec2(),
        }
    }

    #[inline]
    fn next_u64(&mut self) -> u64 {
        match self {
            PixelSampler::Independent(r) => r.next_u64(),
            PixelSampler::Sobol(s) => s.next_u64(),
        }
    }

    #[inline]
    fn next_selection(&mut self) -> SelectionU {
        match self {
            PixelSampler::Independent(r) => r.next_selection(),
            PixelSampler::Sobol(s) => s.next_selection(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The independent kind keeps the streams the renderer has always used: keys (pixel,
    /// index[, stage]), so images with `--sampler independent` are those of before.
    #[test]
    fn independent_kind_keeps_the_pixel_streams() {
        let mut a = SamplerKind::Independent.sampler(5, 12, Some(99), 3);
        let mut b = Rng::for_key(5, &[12, 3, 99]);
        assert_eq!(a.next_u64(), b.next_u64());
        let mut a = SamplerKind::Independent.sampler(5, 12, None, 3);
        let mut b = Rng::for_key(5, &[12, 3]);
        assert_eq!(a.next_vec2(), Rng::next_vec2(&mut b));
    }

    #[test]
    fn names_round_trip_and_bad_names_are_errors() {
        for k in SamplerKind::ALL {
            assert_eq!(k.name().parse::<SamplerKind>().unwrap(), k);
        }
        let e = "halton".parse::<SamplerKind>().unwrap_err().to_string();
        assert!(e.contains("halton") && e.contains("sobol"), "{e}");
    }
}
