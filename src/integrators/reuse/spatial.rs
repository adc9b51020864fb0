//! Stage 5, spatial reuse (Bitterli 2020 §4, Alg. 5 lines 11–16; docs/restir.md §8): up to
//! `spatial_samples` neighbours drawn uniformly in a disk of `radius` pixels, rejected when
//! their normal or depth differ from this pixel's (the thresholds of [`ReuseParams`]), combined
//! with this pixel's reservoir (the canonical input) under the chosen bias correction. Passes
//! ping-pong: pass k reads only pass k − 1's output. Without temporal reuse a pixel's neighbours
//! are drawn once for the render rather than each iteration, which keeps the low-discrepancy
//! stratification of their samples over the iterations.
//!
//! [`ReuseParams`]: super::ReuseParams

use glam::Vec2;

use crate::integrators::gbuffer::{similar, SimilarityKey};
use crate::sampling::warp::sample_uniform_disk_concentric;
use crate::sampling::Rng;

use super::frame::ReuseFrame;
use super::mis::{ReuseInput, MAX_INPUTS};
use super::{PixelReservoir, Resampling, MAX_SPATIAL_SAMPLES};

/// Spatial pass `pass` over the image: `out[p]` is `input[p]` (the canonical input) combined
/// with the reservoirs of up to `spatial_samples` similar neighbours in `input` (ping-pong: only
/// the previous pass's output is read). Returns the MIS shadow rays traced.
pub fn pass<R: Resampling>(
    frame: &ReuseFrame<'_, R>,
    pass: u32,
    input: &[PixelReservoir<R::Sample>],
    out: &mut [PixelReservoir<R::Sample>],
) -> u64 {
    let params = frame.params;
    let (w, h) = (frame.width, frame.height());
    frame.map_pixels(input, out, |pixel, x, y, domain| {
        let keys = [
            pixel as u64,
            frame.iteration as u64,
            R::SPATIAL_STREAM,
            pass as u64,
        ];
        let mut rng = Rng::for_key(frame.seed, &keys);
        let mut fixed;
        let neighbour_rng = if params.temporal {
            &mut rng
        } else {
            fixed = fixed_neighbour_rng(frame.seed, pixel, R::SPATIAL_STREAM, pass);
            &mut fixed
        };
        let (chosen, count) = choose_neighbours(
            x,
            y,
            w,
            h,
            frame.keys,
            params.spatial_samples,
            params.radius,
            params.normal_threshold,
            params.depth_threshold,
            neighbour_rng,
        );
        if count == 0 {
            return None;
        }
        let canonical = &input[pixel];
        let first = ReuseInput::<R> {
            reservoir: canonical,
            domain,
            confidence: canonical.reservoir.m,
        };
        let mut inputs = [first; MAX_INPUTS];
        let mut n = 1;
        for &index in &chosen[..count] {
            if let Some(d) = &frame.domains[index as usize] {
                let r = &input[index as usize];
                inputs[n] = ReuseInput {
                    reservoir: r,
                    domain: d,
                    confidence: r.reservoir.m,
                };
                n += 1;
            }
        }
        Some(frame.combine(&inputs[..n], &mut rng))
    })
}

/// The stream of a pixel's neighbour offsets when temporal reuse is off: keyed by the pixel,
/// the variant and the pass but not the iteration, so the pixel reuses the same neighbours in
/// every iteration (docs/restir.md §8, "Which iterations draw them").
fn fixed_neighbour_rng(seed: u64, pixel: usize, stream: u64, pass: u32) -> Rng {
    Rng::for_key(seed, &[pixel as u64, stream, pass as u64])
}

/// Neighbour pixel indices chosen for pixel (x, y): distinct, not the pixel itself, inside the
/// image, with a similar domain. Returns the array and how many entries are used.
#[allow(clippy::too_many_arguments)]
pub fn choose_neighbours(
    x: u32,
    y: u32,
    width: u32,
    height: u32,
    keys: &[SimilarityKey],
    samples: u32,
    radius: f32,
    normal_threshold: f32,
    depth_threshold: f32,
    rng: &mut Rng,
) -> ([u32; MAX_SPATIAL_SAMPLES as usize], usize) {
    let mut out = [0u32; MAX_SPATIAL_SAMPLES as usize];
    let mut count = 0usize;
    let center_index = y * width + x;
    let center = &keys[center_index as usize];
    for _ in 0..samples.min(MAX_SPATIAL_SAMPLES) {
        let offset = sample_uniform_disk_concentric(rng.next_vec2()) * radius;
        let q = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) + offset;
        if !(q.x >= 0.0 && q.y >= 0.0 && q.x < width as f32 && q.y < height as f32) {
            continue;
        }
        let index = q.y as u32 * width + q.x as u32;
        if index == center_index || out[..count].contains(&index) {
            continue;
        }
        let n = &keys[index as usize];
        if similar(
            center,
            n,
            n.depth,
            center.depth,
            normal_threshold,
            depth_threshold,
        ) {
            out[count] = index;
            count += 1;
        }
    }
    (out, count)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrators::gbuffer::SimilarityKey;

    /// A flat image: every pixel similar to every other.
    fn flat_keys(width: u32, height: u32) -> Vec<SimilarityKey> {
        let key = SimilarityKey {
            hit: true,
            ns: glam::Vec3::Z,
            depth: 1.0,
        };
        vec![key; (width * height) as usize]
    }

    fn neighbours(rng: &mut Rng) -> Vec<u32> {
        let keys = flat_keys(32, 32);
        let (chosen, count) = choose_neighbours(16, 16, 32, 32, &keys, 5, 5.0, 0.9, 0.1, rng);
        chosen[..count].to_vec()
    }

    /// Without temporal reuse the stream of a pixel's neighbours does not depend on the
    /// iteration (one set per pixel and pass), but it does on the pixel, the pass, the seed and
    /// the variant's stream.
    #[test]
    fn fixed_neighbours_depend_on_pixel_pass_seed_and_variant_only() {
        let a = neighbours(&mut fixed_neighbour_rng(7, 100, 9, 0));
        assert_eq!(
            a.len(),
            5,
            "a flat image accepts every try inside it: {a:?}"
        );
        assert_eq!(a, neighbours(&mut fixed_neighbour_rng(7, 100, 9, 0)));
        assert_ne!(a, neighbours(&mut fixed_neighbour_rng(7, 101, 9, 0)));
        assert_ne!(a, neighbours(&mut fixed_neighbour_rng(7, 100, 9, 1)));
        assert_ne!(a, neighbours(&mut fixed_neighbour_rng(8, 100, 9, 0)));
        assert_ne!(a, neighbours(&mut fixed_neighbour_rng(7, 100, 10, 0)));
    }
}
