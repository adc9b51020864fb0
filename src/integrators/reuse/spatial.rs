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
use rayon::prelude::*;

use crate::integrators::gbuffer::{similar, SimilarityKey};
use crate::sampling::warp::sample_uniform_disk_concentric;
use crate::sampling::Rng;

use super::frame::ReuseFrame;
use super::mis::{ReuseInput, MAX_INPUTS};
use super::{PixelReservoir, Resampling, ReuseParams, ShadingPicks, MAX_SPATIAL_SAMPLES};

/// Spatial pass `pass` over the image: `out[p]` is `input[p]` (the canonical input) combined
/// with the reservoirs of up to `spatial_samples` similar neighbours in `input` (ping-pong: only
/// the previous pass's output is read). Returns the MIS shadow rays traced.
pub fn pass<R: Resampling>(
    frame: &ReuseFrame<'_, R>,
    pass: u32,
    fixed: Option<&FixedNeighbours>,
    input: &[PixelReservoir<R::Sample>],
    out: &mut [PixelReservoir<R::Sample>],
    picks: &mut [ShadingPicks],
) -> u64 {
    let params = frame.params;
    let (w, h) = (frame.width, frame.height());
    let shading_samples = if picks.is_empty() {
        1
    } else {
        params.shading_samples
    };
    frame.map_pixels(input, out, picks, |pixel, x, y, domain| {
        let keys = [
            pixel as u64,
            frame.iteration as u64,
            R::SPATIAL_STREAM,
            pass as u64,
        ];
        let mut rng = Rng::for_key(frame.seed, &keys);
        let (chosen, count) = match fixed {
            Some(fixed) => fixed.similar(pass, pixel, frame.keys, params),
            None => choose_neighbours(
                x,
                y,
                w,
                h,
                frame.keys,
                params.spatial_samples,
                params.radius,
                params.normal_threshold,
                params.depth_threshold,
                &mut rng,
            ),
        };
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
        let mut sources = [pixel as u32; MAX_INPUTS];
        let mut n = 1;
        for &index in &chosen[..count] {
            if let Some(d) = &frame.domains[index as usize] {
                let r = &input[index as usize];
                inputs[n] = ReuseInput {
                    reservoir: r,
                    domain: d,
                    confidence: r.reservoir.m,
                };
                sources[n] = index;
                n += 1;
            }
        }
        let (r, rays, mut picks) = frame.combine(&inputs[..n], shading_samples, &mut rng);
        // Input indices to the pixels whose reservoirs hold the picks.
        for source in &mut picks.source[..picks.count as usize] {
            *source = sources[*source as usize];
        }
        Some((r, rays, picks))
    })
}

/// The neighbours every pixel tries in every iteration when temporal reuse is off (docs/restir.md
/// §8, "Which iterations draw them"): per pass and pixel, the distinct pixels inside the image
/// that its offsets land on, in the order drawn. The offsets come from a stream keyed by the
/// pixel, the variant and the pass but not the iteration, so they are drawn once per render and
/// kept; only the similarity test, which reads the iteration's G-buffer, is repeated. The pixels
/// chosen are exactly those [`choose_neighbours`] chooses from that stream.
#[derive(Default)]
pub struct FixedNeighbours {
    /// What the lists were drawn for: image size, seed, variant stream, samples, radius bits.
    drawn_for: Option<(u32, u32, u64, u64, u32, u32)>,
    /// Per pass, `samples` entries per pixel, [`NONE`] past the pixel's last.
    passes: Vec<Vec<u32>>,
    samples: usize,
}

/// An unused entry of [`FixedNeighbours`].
const NONE: u32 = u32::MAX;

impl FixedNeighbours {
    /// Draws the lists for `width × height`, `seed`, the variant's `stream` and `params`
    /// (nothing when they were drawn for the same ones).
    pub fn prepare(
        &mut self,
        width: u32,
        height: u32,
        seed: u64,
        stream: u64,
        params: &ReuseParams,
    ) {
        let samples = params.spatial_samples.min(MAX_SPATIAL_SAMPLES);
        let key = (
            width,
            height,
            seed,
            stream,
            samples,
            params.radius.to_bits(),
        );
        if self.drawn_for == Some(key) && self.passes.len() == params.spatial_passes as usize {
            return;
        }
        let k = samples as usize;
        let pixels = width as usize * height as usize;
        self.passes = (0..params.spatial_passes)
            .map(|pass| {
                let mut list = vec![NONE; pixels * k];
                list.par_chunks_mut(k.max(1))
                    .enumerate()
                    .for_each(|(pixel, entries)| {
                        let (x, y) = (
                            (pixel % width as usize) as u32,
                            (pixel / width as usize) as u32,
                        );
                        let mut rng = fixed_neighbour_rng(seed, pixel, stream, pass);
                        let mut count = 0;
                        for _ in 0..k {
                            if let Some(index) =
                                offset_pixel(x, y, width, height, params.radius, &mut rng)
                            {
                                if !entries[..count].contains(&index) {
                                    entries[count] = index;
                                    count += 1;
                                }
                            }
                        }
                    });
                list
            })
            .collect();
        self.samples = k;
        self.drawn_for = Some(key);
    }

    /// The entries of `pixel`'s list for `pass` whose domain is similar to the pixel's.
    fn similar(
        &self,
        pass: u32,
        pixel: usize,
        keys: &[SimilarityKey],
        params: &ReuseParams,
    ) -> ([u32; MAX_SPATIAL_SAMPLES as usize], usize) {
        let mut out = [0u32; MAX_SPATIAL_SAMPLES as usize];
        let mut count = 0;
        let center = &keys[pixel];
        let k = self.samples;
        for &index in &self.passes[pass as usize][pixel * k..pixel * k + k] {
            if index == NONE {
                break;
            }
            if similar_neighbour(
                center,
                &keys[index as usize],
                params.normal_threshold,
                params.depth_threshold,
            ) {
                out[count] = index;
                count += 1;
            }
        }
        (out, count)
    }
}

/// Whether the neighbour of key `n` is similar to the pixel of key `center` in the same
/// iteration (depths compared directly: the same camera sees both).
fn similar_neighbour(center: &SimilarityKey, n: &SimilarityKey, normal: f32, depth: f32) -> bool {
    similar(center, n, n.depth, center.depth, normal, depth)
}

/// The stream of a pixel's neighbour offsets when temporal reuse is off: keyed by the pixel,
/// the variant and the pass but not the iteration, so the pixel reuses the same neighbours in
/// every iteration (docs/restir.md §8, "Which iterations draw them"). The key leads with
/// [`FIXED_NEIGHBOURS_KEY`], which no pixel index equals, so that it never repeats the key of a
/// stage's independent stream `[pixel, iteration, stage]`.
fn fixed_neighbour_rng(seed: u64, pixel: usize, stream: u64, pass: u32) -> Rng {
    Rng::for_key(
        seed,
        &[FIXED_NEIGHBOURS_KEY, pixel as u64, stream, pass as u64],
    )
}

/// The first key of every fixed-neighbour stream.
const FIXED_NEIGHBOURS_KEY: u64 = 0xF1ED_0000_0000_0000;

/// The pixel one offset drawn uniformly in the disk of `radius` around pixel (x, y) lands on:
/// `None` outside the image or on the pixel itself.
fn offset_pixel(
    x: u32,
    y: u32,
    width: u32,
    height: u32,
    radius: f32,
    rng: &mut Rng,
) -> Option<u32> {
    let offset = sample_uniform_disk_concentric(rng.next_vec2()) * radius;
    let q = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) + offset;
    if !(q.x >= 0.0 && q.y >= 0.0 && q.x < width as f32 && q.y < height as f32) {
        return None;
    }
    let index = q.y as u32 * width + q.x as u32;
    (index != y * width + x).then_some(index)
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
    let center = &keys[(y * width + x) as usize];
    for _ in 0..samples.min(MAX_SPATIAL_SAMPLES) {
        let Some(index) = offset_pixel(x, y, width, height, radius, rng) else {
            continue;
        };
        if out[..count].contains(&index) {
            continue;
        }
        if similar_neighbour(
            center,
            &keys[index as usize],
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

    /// The kept lists choose exactly what [`choose_neighbours`] chooses from the fixed stream,
    /// on an image whose keys reject some neighbours (normals and depths vary, some pixels
    /// missed), at the image's borders too, and for every pass.
    #[test]
    fn kept_neighbours_are_those_the_fixed_stream_chooses() {
        let (w, h) = (24u32, 17u32);
        let mut rng = Rng::for_key(3, &[1]);
        let keys: Vec<SimilarityKey> = (0..w * h)
            .map(|_| SimilarityKey {
                hit: rng.next_f32() > 0.1,
                ns: if rng.next_f32() > 0.3 {
                    glam::Vec3::Z
                } else {
                    glam::Vec3::X
                },
                depth: 1.0 + 0.3 * rng.next_f32(),
            })
            .collect();
        let mut params = ReuseParams::for_weights(super::super::BiasCorrection::Pairwise);
        params.spatial_samples = 6;
        params.spatial_passes = 2;
        params.radius = 4.0;
        let mut fixed = FixedNeighbours::default();
        fixed.prepare(w, h, 11, 9, &params);
        let mut chosen_any = 0;
        for pass in 0..2 {
            for pixel in 0..(w * h) as usize {
                let (x, y) = (pixel as u32 % w, pixel as u32 / w);
                let (a, n) = fixed.similar(pass, pixel, &keys, &params);
                let mut stream = fixed_neighbour_rng(11, pixel, 9, pass);
                let (b, m) = choose_neighbours(
                    x,
                    y,
                    w,
                    h,
                    &keys,
                    params.spatial_samples,
                    params.radius,
                    params.normal_threshold,
                    params.depth_threshold,
                    &mut stream,
                );
                assert_eq!(a[..n], b[..m], "pixel {pixel}, pass {pass}");
                chosen_any += n;
            }
        }
        assert!(
            chosen_any > 1000,
            "too few neighbours chosen to test: {chosen_any}"
        );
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
