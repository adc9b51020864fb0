//! Stage 2a, light presampling (Wyman & Panteleev 2021, "Rearchitecting Spatiotemporal
//! Resampling for Production", §4.1): once per iteration, tiles of [`TILE_SIZE`] light points
//! are drawn from the light sampler, and each pixel takes its initial light candidates from one
//! random tile instead of from the whole light set: a run of consecutive entries from a random
//! start.
//!
//! # Why
//! Drawing a candidate directly touches the alias table, the triangle and its material at
//! random places in memory; with a million lights every candidate is a handful of cache misses,
//! so the candidate pass grows with the light count. A tile is a small contiguous array holding
//! everything a candidate needs (the point, its normal, its source density and its emission),
//! so the per-candidate cost no longer depends on how many lights there are; only the
//! presampling itself (a few samples per pixel) does.
//!
//! # Unbiasedness
//! Every tile entry is an independent draw of the direct scheme (light by `pmf`, point by
//! `pdf_area`, a failed draw included as such), so a uniformly chosen entry of a uniformly chosen
//! tile has exactly the direct scheme's distribution, `p_src = pmf · pdf_area`, and so does every
//! entry of a run from a uniform start. RIS needs only that each candidate's marginal density
//! is the `p_src` in its weight (E[Σ w_i f/p̂] = Σ E[(1/M) f(x_i)/p_src(x_i)] by linearity,
//! whatever the dependence between candidates), so
//! the reservoirs stay unbiased; what the tiles add is correlation between the pixels sharing a
//! tile, which is why there are many tiles and a pixel picks one at random every iteration.

use rayon::prelude::*;

use crate::lights::{LightContext, LightPoint, LightSampler, SelectionU, TriangleEmission};
use crate::sampling::sampler::Sampler;
use crate::sampling::Rng;
use crate::world::World;

use super::STAGE_TILES;

/// Light points per tile (that of the paper).
pub(crate) const TILE_SIZE: usize = 1024;

/// Most tiles per iteration (that of the paper, for 1920 × 1080).
pub(crate) const MAX_TILES: usize = 128;

/// The context tiles are drawn for: none, since they are drawn before any receiver is known.
/// Only samplers whose masses do not depend on the context build tiles
/// ([`LightSamplerKind::uses_context`](crate::lights::LightSamplerKind::uses_context); the
/// settings' `validate` rejects tiles with the light tree), so its value is never read.
const NO_RECEIVER: LightContext = LightContext {
    p: glam::Vec3::ZERO,
    n: None,
};

/// Pixels per tile below [`MAX_TILES`]: about one presampled point per pixel, so that the
/// presampling stays a small share of the candidate pass.
const PIXELS_PER_TILE: usize = 1024;

/// One presampled light point: a draw of the direct candidate scheme.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PresampledLight {
    /// The point; `None` for a failed draw (no light, or a zero-area triangle), which is still
    /// a candidate, of weight 0.
    pub point: Option<LightPoint>,
    /// Source density in the point's own measure: `pmf · pdf_area` (`pmf`, a mass, for
    /// punctual lights).
    pub p_src: f32,
    /// The emission of a triangle light point; `None` for punctual lights, which are
    /// evaluated through the light set.
    pub emission: Option<TriangleEmission>,
}

impl PresampledLight {
    const FAILED: PresampledLight = PresampledLight {
        point: None,
        p_src: 0.0,
        emission: None,
    };
}

/// The tiles of one iteration.
#[derive(Clone, Debug, Default)]
pub(crate) struct LightTiles {
    samples: Vec<PresampledLight>,
}

impl LightTiles {
    /// How many tiles an image of `pixels` pixels uses.
    pub fn tile_count(pixels: usize) -> usize {
        pixels.div_ceil(PIXELS_PER_TILE).clamp(1, MAX_TILES)
    }

    /// Number of tiles built.
    pub fn len(&self) -> usize {
        self.samples.len() / TILE_SIZE
    }

    /// Draws `tiles` tiles for `iteration` (deterministic for a seed, whatever the threads)
    /// from `sampler`, a context-free sampler (see [`NO_RECEIVER`]).
    pub fn build(
        &mut self,
        world: &World,
        sampler: &dyn LightSampler,
        tiles: usize,
        seed: u64,
        iteration: u32,
    ) {
        self.samples
            .resize(tiles * TILE_SIZE, PresampledLight::FAILED);
        self.samples
            .par_chunks_mut(TILE_SIZE)
            .enumerate()
            .for_each(|(tile, out)| {
                let mut rng = Rng::for_key(seed, &[tile as u64, iteration as u64, STAGE_TILES]);
                for entry in out.iter_mut() {
                    let u_light = SelectionU::from_rng(&mut rng);
                    let u_point = rng.next_vec2();
                    *entry = presample(world, sampler, NO_RECEIVER, u_light, u_point);
                }
            });
    }

    /// Tile `index` (`index < self.len()`).
    pub fn tile(&self, index: usize) -> &[PresampledLight] {
        &self.samples[index * TILE_SIZE..(index + 1) * TILE_SIZE]
    }

    /// A uniformly chosen tile, from one random number.
    pub fn choose_tile(&self, rng: &mut impl Sampler) -> &[PresampledLight] {
        self.tile(uniform_below(rng.next_u64(), self.len()))
    }
}

/// The start of a pixel's run of consecutive entries in `tile`, uniform, from one random
/// number; candidate `i` is then [`run_entry`]`(tile, start, i)`. Consecutive entries are
/// independent draws, so a run of candidates is as good as independent picks (better: no
/// repeats until the run wraps around the tile) while reading memory sequentially.
#[inline]
pub(crate) fn choose_run_start(tile: &[PresampledLight], rng: &mut impl Sampler) -> usize {
    uniform_below(rng.next_u64(), tile.len())
}

/// Entry `i` of the run starting at `start` (wrapping around the tile).
#[inline]
pub(crate) fn run_entry(tile: &[PresampledLight], start: usize, i: usize) -> &PresampledLight {
    &tile[(start + i) % tile.len()]
}

/// `⌊u · n / 2⁶⁴⌋`: uniform in `0..n` for a uniform 64-bit `u` (n ≥ 1), each index with
/// probability within n/2⁶⁴ of 1/n.
#[inline]
fn uniform_below(u: u64, n: usize) -> usize {
    ((u as u128 * n as u128) >> 64) as usize
}

/// One draw of the direct scheme for the receiver `ctx`: a light by the sampler's `pmf`, a
/// point on it by `pdf_area`.
pub(crate) fn presample(
    world: &World,
    sampler: &dyn LightSampler,
    ctx: LightContext,
    u_light: SelectionU,
    u_point: glam::Vec2,
) -> PresampledLight {
    let lights = &world.lights;
    let Some(chosen) = sampler.sample(ctx, u_light) else {
        return PresampledLight::FAILED;
    };
    let Some(s) = lights.sample_point(chosen.light, u_point) else {
        return PresampledLight::FAILED;
    };
    PresampledLight {
        point: Some(s.point),
        p_src: chosen.pmf * s.pdf_area,
        emission: lights.emission(&world.scene, &s.point),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lights::LightSamplerKind;
    use crate::sampling::chi2::{chi2_test, SIGNIFICANCE};
    use crate::scene::generate;

    #[test]
    fn tile_counts_follow_the_image_size() {
        assert_eq!(LightTiles::tile_count(0), 1);
        assert_eq!(LightTiles::tile_count(1), 1);
        assert_eq!(LightTiles::tile_count(PIXELS_PER_TILE + 1), 2);
        assert_eq!(LightTiles::tile_count(1920 * 1080), MAX_TILES);
    }

    #[test]
    fn uniform_below_covers_the_range() {
        assert_eq!(uniform_below(0, 7), 0);
        assert_eq!(uniform_below(u64::MAX, 7), 6);
        assert_eq!(uniform_below(u64::MAX, 1), 0);
        assert_eq!(uniform_below(1 << 63, 1 << 40), 1 << 39);
    }

    #[test]
    fn runs_wrap_around_the_tile() {
        let tile: Vec<PresampledLight> = (0..4)
            .map(|i| PresampledLight {
                p_src: i as f32,
                ..PresampledLight::FAILED
            })
            .collect();
        let got: Vec<f32> = (0..6).map(|i| run_entry(&tile, 2, i).p_src).collect();
        assert_eq!(got, [2.0, 3.0, 0.0, 1.0, 2.0, 3.0]);
    }

    /// Every tile entry is an independent draw with the sampler's pmf (chi-square over the
    /// lights of all entries of many builds) carrying the density and emission of the direct
    /// scheme.
    #[test]
    fn presampled_lights_follow_the_source_density() {
        let world = World::new(generate::many_lights(40, 3)).expect("world");
        let sampler = LightSamplerKind::Power.build(&world.scene, &world.lights);
        let mut tiles = LightTiles::default();
        let n = world.lights.len();
        let mut observed = vec![0.0f64; n];
        let mut draws = 0usize;
        for iteration in 0..20 {
            tiles.build(&world, &*sampler, 4, 17, iteration);
            assert_eq!(tiles.len(), 4);
            for entry in &tiles.samples {
                let point = entry.point.expect("every light has area");
                observed[point.light as usize] += 1.0;
                draws += 1;
                let expected_p =
                    sampler.pmf(NO_RECEIVER, point.light) * world.lights.pdf_area(&point);
                assert!(
                    (entry.p_src - expected_p).abs() <= 1e-6 * expected_p,
                    "p_src {} != pmf · pdf_area {expected_p}",
                    entry.p_src
                );
                assert_eq!(
                    entry.emission,
                    world.lights.emission(&world.scene, &point),
                    "stored emission"
                );
            }
        }
        let expected: Vec<f64> = (0..n as u32)
            .map(|l| draws as f64 * f64::from(sampler.pmf(NO_RECEIVER, l)))
            .collect();
        if let Err(e) = chi2_test(&observed, &expected).check(SIGNIFICANCE, 2) {
            panic!("presampled lights do not follow the pmf: {e}");
        }
    }

    /// Tiles and run starts are chosen uniformly (chi-square), so a run's entries have the
    /// entries' distribution.
    #[test]
    fn tiles_and_run_starts_are_uniform() {
        let tiles = LightTiles {
            samples: vec![PresampledLight::FAILED; 16 * TILE_SIZE],
        };
        let mut rng = Rng::new(3, 8);
        let (mut tile_counts, mut start_counts) = (vec![0.0f64; 16], vec![0.0f64; 64]);
        let draws = 64_000;
        for _ in 0..draws {
            let tile = tiles.choose_tile(&mut rng);
            let index = (tile.as_ptr() as usize - tiles.samples.as_ptr() as usize)
                / (TILE_SIZE * std::mem::size_of::<PresampledLight>());
            tile_counts[index] += 1.0;
            start_counts[choose_run_start(tile, &mut rng) * 64 / TILE_SIZE] += 1.0;
        }
        for (what, counts) in [("tiles", &tile_counts), ("run starts", &start_counts)] {
            let expected = vec![draws as f64 / counts.len() as f64; counts.len()];
            if let Err(e) = chi2_test(counts, &expected).check(SIGNIFICANCE, 2) {
                panic!("{what} are not chosen uniformly: {e}");
            }
        }
    }

    #[test]
    fn tiles_are_deterministic_and_differ_per_iteration() {
        let world = World::new(generate::many_lights(200, 1)).expect("world");
        let sampler = LightSamplerKind::Power.build(&world.scene, &world.lights);
        let (mut a, mut b) = (LightTiles::default(), LightTiles::default());
        a.build(&world, &*sampler, 2, 5, 9);
        b.build(&world, &*sampler, 2, 5, 9);
        assert_eq!(a.samples, b.samples);
        b.build(&world, &*sampler, 2, 5, 10);
        assert_ne!(a.samples, b.samples);
    }
}
