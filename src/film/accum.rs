//! Sample accumulation: the [`Film`] and its parallel row views.
//!
//! Reconstruction is a box filter: a sample counts only for the pixel it was jittered in, and a
//! pixel's value is the mean of its accepted samples. Sums are kept in `f64` (one addition per
//! sample, so the relative rounding error after N samples is about N · 2⁻⁵³, negligible for any
//! sample count a `u32` can hold), which makes Kahan summation unnecessary.
//!
//! Determinism: a pixel's sums are only ever updated by one thread, in an order fixed by the
//! caller (the order in which that thread adds its samples). [`Film::rows_mut`] hands each row
//! to exactly one rayon task, so the image does not depend on the number of threads.

use glam::Vec3;
use rayon::prelude::*;

use super::aov::{Aov, AovSet};
use super::image::{pixel_count, Channel, Image};
use super::FilmError;

/// One camera sample's contribution to the film.
///
/// The AOV fields are read only when the film records that AOV; a renderer that records none
/// may leave them at their defaults ([`FilmSample::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilmSample {
    /// Linear RGB radiance estimate carried by the camera ray.
    pub radiance: Vec3,
    /// Albedo at the first hit (0 for an escaped ray).
    pub albedo: Vec3,
    /// World-space shading normal at the first hit (0 for an escaped ray).
    pub normal: Vec3,
    /// Camera-ray distance to the first hit; `None` when the ray escaped the scene.
    pub depth: Option<f32>,
    /// The part of `radiance` that is emission seen by the camera plus direct lighting at the
    /// first hit (linear RGB; the [`Aov::Direct`] layer).
    pub direct: Vec3,
    /// The rest of `radiance`: light that bounced at least once more (linear RGB; the
    /// [`Aov::Indirect`] layer). Integrators that fill both keep `direct + indirect ==
    /// radiance`; the film does not check it.
    pub indirect: Vec3,
}

impl FilmSample {
    /// A sample with radiance only: zero albedo, normal, direct and indirect parts, no hit.
    pub fn new(radiance: Vec3) -> FilmSample {
        FilmSample {
            radiance,
            albedo: Vec3::ZERO,
            normal: Vec3::ZERO,
            depth: None,
            direct: Vec3::ZERO,
            indirect: Vec3::ZERO,
        }
    }

    /// Whether every component the film records under `aovs` is finite.
    fn is_finite_for(&self, aovs: AovSet) -> bool {
        self.radiance.is_finite()
            && (!aovs.contains(Aov::Albedo) || self.albedo.is_finite())
            && (!aovs.contains(Aov::Normal) || self.normal.is_finite())
            && (!aovs.contains(Aov::Depth) || self.depth.map_or(true, f32::is_finite))
            && (!aovs.contains(Aov::Direct) || self.direct.is_finite())
            && (!aovs.contains(Aov::Indirect) || self.indirect.is_finite())
    }
}

/// A pixel's radiance accumulator: the sum of its accepted samples and how many samples were
/// accepted and rejected.
///
/// Negative radiance components are accepted and averaged unchanged (clamping would bias the
/// estimator); only NaN and ±infinity are rejected.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pixel {
    radiance_sum: [f64; 3],
    accepted: u32,
    rejected: u32,
}

impl Pixel {
    /// The number of samples added to this pixel.
    pub fn accepted(&self) -> u32 {
        self.accepted
    }

    /// The number of samples refused because a recorded component was NaN or infinite.
    pub fn rejected(&self) -> u32 {
        self.rejected
    }

    /// The sum of the accepted radiance samples.
    pub fn radiance_sum(&self) -> [f64; 3] {
        self.radiance_sum
    }

    /// The mean accepted radiance (0 when no sample was accepted).
    pub fn mean_radiance(&self) -> [f64; 3] {
        if self.accepted == 0 {
            return [0.0; 3];
        }
        let n = f64::from(self.accepted);
        self.radiance_sum.map(|s| s / n)
    }
}

/// Depth accumulator: sum over the samples whose camera ray hit something.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct DepthSum {
    sum: f64,
    hits: u32,
}

/// What a ReSTIR integrator reports about the final reservoirs a sample was shaded with: the
/// [`Aov::RestirM`], [`Aov::RestirW`], [`Aov::RestirLight`] layers of the light (DI)
/// reservoir and the [`Aov::RestirGiM`], [`Aov::RestirGiW`] layers of the GI reservoir. An
/// integrator without one of the two kinds passes 0 for its M and W (the default).
///
/// Each value is read only when the film records its layer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReservoirAovs {
    /// Confidence M of the final DI reservoir.
    pub m: f32,
    /// Unbiased contribution weight W of the final DI reservoir.
    pub w: f32,
    /// The light the final DI reservoir selected, if any (kept from the last sample, not
    /// averaged).
    pub light: Option<u32>,
    /// Confidence M of the final GI reservoir.
    pub gi_m: f32,
    /// Unbiased contribution weight W of the final GI reservoir.
    pub gi_w: f32,
}

impl ReservoirAovs {
    fn is_finite_for(&self, aovs: AovSet) -> bool {
        (!aovs.contains(Aov::RestirM) || self.m.is_finite())
            && (!aovs.contains(Aov::RestirW) || self.w.is_finite())
            && (!aovs.contains(Aov::RestirGiM) || self.gi_m.is_finite())
            && (!aovs.contains(Aov::RestirGiW) || self.gi_w.is_finite())
    }
}

/// The light-id value of a pixel whose last reservoir had no light (and of a fresh pixel).
const NO_LIGHT_ID: f32 = -1.0;

/// Owned accumulators for the film's pixels. AOV buffers not recorded are empty.
#[derive(Clone, Debug, PartialEq)]
struct Buffers {
    aovs: AovSet,
    pixels: Vec<Pixel>,
    albedo: Vec<[f64; 3]>,
    normal: Vec<[f64; 3]>,
    depth: Vec<DepthSum>,
    direct: Vec<[f64; 3]>,
    indirect: Vec<[f64; 3]>,
    restir_m: Vec<f64>,
    restir_w: Vec<f64>,
    restir_light: Vec<f32>,
    restir_gi_m: Vec<f64>,
    restir_gi_w: Vec<f64>,
}

impl Buffers {
    fn new(count: usize, aovs: AovSet) -> Buffers {
        let len = |aov| if aovs.contains(aov) { count } else { 0 };
        Buffers {
            aovs,
            pixels: vec![Pixel::default(); count],
            albedo: vec![[0.0; 3]; len(Aov::Albedo)],
            normal: vec![[0.0; 3]; len(Aov::Normal)],
            depth: vec![DepthSum::default(); len(Aov::Depth)],
            direct: vec![[0.0; 3]; len(Aov::Direct)],
            indirect: vec![[0.0; 3]; len(Aov::Indirect)],
            restir_m: vec![0.0; len(Aov::RestirM)],
            restir_w: vec![0.0; len(Aov::RestirW)],
            restir_light: vec![NO_LIGHT_ID; len(Aov::RestirLight)],
            restir_gi_m: vec![0.0; len(Aov::RestirGiM)],
            restir_gi_w: vec![0.0; len(Aov::RestirGiW)],
        }
    }

    fn view(&mut self) -> PixelsMut<'_> {
        PixelsMut {
            aovs: self.aovs,
            pixels: &mut self.pixels,
            albedo: &mut self.albedo,
            normal: &mut self.normal,
            depth: &mut self.depth,
            direct: &mut self.direct,
            indirect: &mut self.indirect,
            restir_m: &mut self.restir_m,
            restir_w: &mut self.restir_w,
            restir_light: &mut self.restir_light,
            restir_gi_m: &mut self.restir_gi_m,
            restir_gi_w: &mut self.restir_gi_w,
        }
    }
}

/// Mutable accumulators for a run of pixels; AOV slices not recorded are empty.
#[derive(Debug)]
struct PixelsMut<'a> {
    aovs: AovSet,
    pixels: &'a mut [Pixel],
    albedo: &'a mut [[f64; 3]],
    normal: &'a mut [[f64; 3]],
    depth: &'a mut [DepthSum],
    direct: &'a mut [[f64; 3]],
    indirect: &'a mut [[f64; 3]],
    restir_m: &'a mut [f64],
    restir_w: &'a mut [f64],
    restir_light: &'a mut [f32],
    restir_gi_m: &'a mut [f64],
    restir_gi_w: &'a mut [f64],
}

/// Splits the first `n` elements off `slice` (an empty slice stays empty: AOVs not recorded).
fn split_off_front<'a, T>(slice: &mut &'a mut [T], n: usize) -> &'a mut [T] {
    if slice.is_empty() {
        return &mut [];
    }
    let (front, rest) = std::mem::take(slice).split_at_mut(n);
    *slice = rest;
    front
}

fn add3(sum: &mut [f64; 3], v: Vec3) {
    for (s, x) in sum.iter_mut().zip(v.to_array()) {
        *s += f64::from(x);
    }
}

impl<'a> PixelsMut<'a> {
    /// Splits the first `n` pixels (and their AOV accumulators) off the run.
    fn split_off_front(&mut self, n: usize) -> PixelsMut<'a> {
        PixelsMut {
            aovs: self.aovs,
            pixels: split_off_front(&mut self.pixels, n),
            albedo: split_off_front(&mut self.albedo, n),
            normal: split_off_front(&mut self.normal, n),
            depth: split_off_front(&mut self.depth, n),
            direct: split_off_front(&mut self.direct, n),
            indirect: split_off_front(&mut self.indirect, n),
            restir_m: split_off_front(&mut self.restir_m, n),
            restir_w: split_off_front(&mut self.restir_w, n),
            restir_light: split_off_front(&mut self.restir_light, n),
            restir_gi_m: split_off_front(&mut self.restir_gi_m, n),
            restir_gi_w: split_off_front(&mut self.restir_gi_w, n),
        }
    }

    /// Adds `sample` (and, from a ReSTIR integrator, its reservoirs' values) to pixel `i` of
    /// the run; `false` if it was rejected (and counted). Without `reservoir` the ReSTIR layers
    /// are left unchanged.
    fn add(&mut self, i: usize, sample: &FilmSample, reservoir: Option<&ReservoirAovs>) -> bool {
        let Some(pixel) = self.pixels.get_mut(i) else {
            debug_assert!(false, "pixel {i} outside a run of {}", self.pixels.len());
            return false;
        };
        if !sample.is_finite_for(self.aovs)
            || !reservoir.map_or(true, |r| r.is_finite_for(self.aovs))
        {
            pixel.rejected = pixel.rejected.saturating_add(1);
            return false;
        }
        add3(&mut pixel.radiance_sum, sample.radiance);
        pixel.accepted = pixel.accepted.saturating_add(1);
        if let Some(albedo) = self.albedo.get_mut(i) {
            add3(albedo, sample.albedo);
        }
        if let Some(normal) = self.normal.get_mut(i) {
            add3(normal, sample.normal);
        }
        if let (Some(depth), Some(d)) = (self.depth.get_mut(i), sample.depth) {
            depth.sum += f64::from(d);
            depth.hits = depth.hits.saturating_add(1);
        }
        if let Some(direct) = self.direct.get_mut(i) {
            add3(direct, sample.direct);
        }
        if let Some(indirect) = self.indirect.get_mut(i) {
            add3(indirect, sample.indirect);
        }
        if let Some(r) = reservoir {
            if let Some(m) = self.restir_m.get_mut(i) {
                *m += f64::from(r.m);
            }
            if let Some(w) = self.restir_w.get_mut(i) {
                *w += f64::from(r.w);
            }
            if let Some(light) = self.restir_light.get_mut(i) {
                *light = r.light.map_or(NO_LIGHT_ID, |l| l as f32);
            }
            if let Some(m) = self.restir_gi_m.get_mut(i) {
                *m += f64::from(r.gi_m);
            }
            if let Some(w) = self.restir_gi_w.get_mut(i) {
                *w += f64::from(r.gi_w);
            }
        }
        true
    }
}

/// The accumulation target of a render: `width × height` pixels of radiance plus the chosen
/// AOVs. Pixel (0, 0) is the top-left corner; rows run top to bottom, as the camera's film
/// coordinates do.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    width: u32,
    height: u32,
    buffers: Buffers,
}

impl Film {
    /// An empty film recording radiance and `aovs`. Fails for a zero or unaddressable size.
    pub fn new(width: u32, height: u32, aovs: AovSet) -> Result<Film, FilmError> {
        let count = pixel_count(width, height)?;
        Ok(Film {
            width,
            height,
            buffers: Buffers::new(count, aovs),
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The AOVs recorded beside radiance.
    pub fn aovs(&self) -> AovSet {
        self.buffers.aovs
    }

    /// The accumulator of pixel (`x`, `y`), if inside the film.
    pub fn pixel(&self, x: u32, y: u32) -> Option<&Pixel> {
        if x >= self.width || y >= self.height {
            return None;
        }
        self.buffers
            .pixels
            .get(y as usize * self.width as usize + x as usize)
    }

    /// Adds a sample to pixel (`x`, `y`) from a single thread. Returns `false` if the sample was
    /// rejected (a recorded component is NaN or infinite; it is counted in
    /// [`rejected_samples`](Self::rejected_samples)) or, as a caller bug caught by a debug
    /// assertion, if the pixel is outside the film.
    pub fn add_sample(&mut self, x: u32, y: u32, sample: &FilmSample) -> bool {
        self.add_at(x, y, sample, None)
    }

    /// Adds a sample, with the reservoir layers when given, to pixel (`x`, `y`).
    fn add_at(
        &mut self,
        x: u32,
        y: u32,
        sample: &FilmSample,
        reservoir: Option<&ReservoirAovs>,
    ) -> bool {
        if x >= self.width || y >= self.height {
            debug_assert!(
                false,
                "pixel ({x}, {y}) outside a {}x{} film",
                self.width, self.height
            );
            return false;
        }
        let i = y as usize * self.width as usize + x as usize;
        self.buffers.view().add(i, sample, reservoir)
    }

    /// As [`add_sample`](Self::add_sample), from an integrator with reservoirs: also records
    /// the final reservoirs' confidences, contribution weights and selected light (the ReSTIR
    /// AOVs, when the film records them; see [`ReservoirAovs`]). A non-finite M or W in a
    /// recorded layer rejects the whole sample.
    pub fn add_reservoir_sample(
        &mut self,
        x: u32,
        y: u32,
        sample: &FilmSample,
        reservoirs: &ReservoirAovs,
    ) -> bool {
        self.add_at(x, y, sample, Some(reservoirs))
    }

    /// The film's rows as independent mutable views, for `rows_mut().for_each(|row| ...)` on
    /// the rayon pool. Each row is handed to exactly one task, so the result is independent of
    /// the thread count as long as each task adds its samples in a fixed order.
    pub fn rows_mut(&mut self) -> impl IndexedParallelIterator<Item = FilmRow<'_>> + '_ {
        let width = self.width as usize;
        let mut rest = self.buffers.view();
        let rows: Vec<FilmRow<'_>> = (0..self.height)
            .map(|y| FilmRow {
                y,
                view: rest.split_off_front(width),
            })
            .collect();
        rows.into_par_iter()
    }

    /// Total accepted samples over all pixels.
    pub fn accepted_samples(&self) -> u64 {
        self.buffers
            .pixels
            .iter()
            .map(|p| u64::from(p.accepted))
            .sum()
    }

    /// Total samples rejected for a NaN or infinite component, over all pixels.
    pub fn rejected_samples(&self) -> u64 {
        self.buffers
            .pixels
            .iter()
            .map(|p| u64::from(p.rejected))
            .sum()
    }

    /// The resolved image: per-pixel means of the accepted samples as channels `R`, `G`, `B`
    /// (0 for a pixel without samples), then each recorded AOV's layer-prefixed channels in
    /// the order of [`Aov::ALL`] (see [`Aov::channel_names`]). Depth is averaged over the
    /// samples that hit and is `+inf` where none did; direct and indirect are means over the
    /// accepted samples like radiance; the ReSTIR M and W layers (DI and GI) are means over
    /// the accepted samples (0 for samples added without reservoir values), the light layer is
    /// the id of the last accepted reservoir sample, -1 when it had none or there was none.
    pub fn image(&self) -> Image {
        let b = &self.buffers;
        let inv_counts: Vec<f64> = b
            .pixels
            .iter()
            .map(|p| {
                if p.accepted == 0 {
                    0.0
                } else {
                    1.0 / f64::from(p.accepted)
                }
            })
            .collect();
        let mean = |sum: f64, inv: f64| (sum * inv) as f32;
        let means1 = |sums: &[f64]| -> Vec<f32> {
            sums.iter()
                .zip(&inv_counts)
                .map(|(&s, &inv)| mean(s, inv))
                .collect()
        };
        // The three channels of a 3-vector layer.
        let means3 = |sums: &[[f64; 3]]| -> Vec<Vec<f32>> {
            (0..3)
                .map(|c| {
                    sums.iter()
                        .zip(&inv_counts)
                        .map(|(s, &inv)| mean(s[c], inv))
                        .collect()
                })
                .collect()
        };
        let radiance: Vec<[f64; 3]> = b.pixels.iter().map(|p| p.radiance_sum).collect();
        let mut channels: Vec<(&str, Vec<f32>)> =
            ["R", "G", "B"].into_iter().zip(means3(&radiance)).collect();
        for aov in b.aovs.iter() {
            let layer = match aov {
                Aov::Albedo => means3(&b.albedo),
                Aov::Normal => means3(&b.normal),
                Aov::Depth => vec![b
                    .depth
                    .iter()
                    .map(|d| {
                        if d.hits == 0 {
                            f32::INFINITY
                        } else {
                            (d.sum / f64::from(d.hits)) as f32
                        }
                    })
                    .collect()],
                Aov::Direct => means3(&b.direct),
                Aov::Indirect => means3(&b.indirect),
                Aov::RestirM => vec![means1(&b.restir_m)],
                Aov::RestirW => vec![means1(&b.restir_w)],
                Aov::RestirLight => vec![b.restir_light.clone()],
                Aov::RestirGiM => vec![means1(&b.restir_gi_m)],
                Aov::RestirGiW => vec![means1(&b.restir_gi_w)],
            };
            debug_assert_eq!(layer.len(), aov.channel_names().len());
            channels.extend(aov.channel_names().iter().copied().zip(layer));
        }
        let channels = channels
            .into_iter()
            .map(|(name, data)| Channel {
                name: name.to_owned(),
                data,
            })
            .collect();
        Image::from_valid_parts(self.width, self.height, channels)
    }
}

/// A mutable view of one film row, obtained from [`Film::rows_mut`].
#[derive(Debug)]
pub struct FilmRow<'a> {
    y: u32,
    view: PixelsMut<'a>,
}

impl FilmRow<'_> {
    /// The row's y coordinate in the film.
    pub fn y(&self) -> u32 {
        self.y
    }

    /// The row's width in pixels (the film's width).
    pub fn width(&self) -> u32 {
        self.view.pixels.len() as u32
    }

    /// The accumulator of pixel `x` of this row, if inside it.
    pub fn pixel(&self, x: u32) -> Option<&Pixel> {
        self.view.pixels.get(x as usize)
    }

    /// Adds a sample to pixel `x` of this row; as [`Film::add_sample`].
    pub fn add_sample(&mut self, x: u32, sample: &FilmSample) -> bool {
        self.view.add(x as usize, sample, None)
    }

    /// Adds a sample with its final reservoirs' values to pixel `x` of this row; as
    /// [`Film::add_reservoir_sample`].
    pub fn add_reservoir_sample(
        &mut self,
        x: u32,
        sample: &FilmSample,
        reservoirs: &ReservoirAovs,
    ) -> bool {
        self.view.add(x as usize, sample, Some(reservoirs))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::rng::Rng;

    /// The `s`-th sample of pixel (x, y). The red channel spans 2⁸⁰ of dynamic range, more than
    /// an `f64` holds exactly, so its sums depend on the order of addition.
    fn sample_for(x: u32, y: u32, s: u32) -> FilmSample {
        let mut rng = Rng::for_key(7, &[u64::from(x), u64::from(y), u64::from(s)]);
        let heavy = (0.5 + rng.next_f32()) * 2f32.powi(rng.next_below(80) as i32 - 40);
        FilmSample {
            radiance: Vec3::new(heavy, rng.next_f32() * 3.7, -0.1 + rng.next_f32()),
            albedo: Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()),
            normal: Vec3::new(rng.next_f32() - 0.5, 1.0, 0.3).normalize(),
            depth: (rng.next_f32() < 0.8).then(|| 10.0 * rng.next_f32()),
            direct: Vec3::new(heavy * 0.25, rng.next_f32(), rng.next_f32()),
            indirect: Vec3::new(heavy * 0.75, rng.next_f32(), -rng.next_f32()),
        }
    }

    /// The reservoir values of the `s`-th sample of pixel (x, y); every fifth has no light.
    fn reservoirs_for(x: u32, y: u32, s: u32) -> ReservoirAovs {
        let mut rng = Rng::for_key(8, &[u64::from(x), u64::from(y), u64::from(s)]);
        ReservoirAovs {
            m: rng.next_below(40) as f32,
            w: rng.next_f32() * 2f32.powi(rng.next_below(60) as i32 - 30),
            light: (s % 5 != 0).then(|| rng.next_below(1000)),
            gi_m: rng.next_below(30) as f32,
            gi_w: rng.next_f32() * 2f32.powi(rng.next_below(60) as i32 - 30),
        }
    }

    const W: u32 = 37;
    const H: u32 = 23;
    const SPP: u32 = 9;

    fn render_rows(threads: usize) -> Image {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut film = Film::new(W, H, AovSet::ALL).unwrap();
        pool.install(|| {
            film.rows_mut().for_each(|mut row| {
                for x in 0..row.width() {
                    for s in 0..SPP {
                        let y = row.y();
                        if (x + s) % 3 == 0 {
                            row.add_sample(x, &sample_for(x, y, s));
                        } else {
                            row.add_reservoir_sample(
                                x,
                                &sample_for(x, y, s),
                                &reservoirs_for(x, y, s),
                            );
                        }
                    }
                }
            })
        });
        film.image()
    }

    fn bits(image: &Image) -> Vec<(String, Vec<u32>)> {
        image
            .channels()
            .iter()
            .map(|c| (c.name.clone(), c.data.iter().map(|v| v.to_bits()).collect()))
            .collect()
    }

    #[test]
    fn reservoir_layers_average_m_and_w_and_keep_the_last_light() {
        let aovs = AovSet::RESTIR.with(Aov::Depth);
        let mut film = Film::new(3, 1, aovs).unwrap();
        let hit = FilmSample {
            depth: Some(2.0),
            ..FilmSample::new(Vec3::ONE)
        };
        let r = |m, w, light, gi_m, gi_w| ReservoirAovs {
            m,
            w,
            light,
            gi_m,
            gi_w,
        };
        // Pixel 0: two reservoir samples, the last without a light; pixel 1: a rejected one
        // (W = NaN) after an accepted one; pixel 2: only a plain sample (a path tracer's).
        let added = [
            (0, r(32.0, 0.5, Some(7), 4.0, 0.25)),
            (0, r(64.0, 1.5, None, 8.0, 0.75)),
            (1, r(10.0, 2.0, Some(3), 1.0, 3.0)),
        ];
        for (x, values) in &added {
            assert!(film.add_reservoir_sample(*x, 0, &hit, values));
        }
        assert!(!film.add_reservoir_sample(1, 0, &hit, &r(10.0, f32::NAN, Some(4), 1.0, 1.0)));
        assert!(film.add_sample(2, 0, &hit));
        let image = film.image();
        let channel = |name: &str| image.channel(name).expect(name).data.clone();
        assert_eq!(channel("restir.M"), [48.0, 10.0, 0.0]);
        assert_eq!(channel("restir.W"), [1.0, 2.0, 0.0]);
        assert_eq!(channel("restir.light"), [-1.0, 3.0, -1.0]);
        assert_eq!(channel("restir.gi.M"), [6.0, 1.0, 0.0]);
        assert_eq!(channel("restir.gi.W"), [0.5, 3.0, 0.0]);
        assert_eq!(film.rejected_samples(), 1);
        // Rows record the same values as the single-threaded path.
        let mut rows = Film::new(3, 1, aovs).unwrap();
        rows.rows_mut().for_each(|mut row| {
            for (x, values) in &added {
                row.add_reservoir_sample(*x, &hit, values);
            }
            row.add_sample(2, &hit);
        });
        assert!(
            bits(&rows.image()) == bits(&image),
            "rows and the film record different reservoir layers"
        );
    }

    #[test]
    fn gi_reservoir_layers_reject_non_finite_values_only_when_recorded() {
        let sample = FilmSample::new(Vec3::ONE);
        let good = ReservoirAovs {
            m: 1.0,
            w: 1.0,
            light: None,
            gi_m: 2.0,
            gi_w: 0.5,
        };
        let bad_values = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
        for aov in [Aov::RestirGiM, Aov::RestirGiW] {
            let mut film = Film::new(1, 1, AovSet::EMPTY.with(aov)).unwrap();
            let mut other = Film::new(1, 1, AovSet::RESTIR.difference(AovSet::GI)).unwrap();
            for v in bad_values {
                let bad = if aov == Aov::RestirGiM {
                    ReservoirAovs { gi_m: v, ..good }
                } else {
                    ReservoirAovs { gi_w: v, ..good }
                };
                assert!(
                    !film.add_reservoir_sample(0, 0, &sample, &bad),
                    "{aov} = {v}"
                );
                assert!(
                    other.add_reservoir_sample(0, 0, &sample, &bad),
                    "{aov} = {v} is not recorded and must not reject the sample"
                );
            }
            assert!(film.add_reservoir_sample(0, 0, &sample, &good));
            assert_eq!(film.rejected_samples(), 3);
            assert_eq!(film.accepted_samples(), 1);
            let image = film.image();
            let expected = if aov == Aov::RestirGiM { 2.0 } else { 0.5 };
            assert_eq!(
                image.channel(aov.channel_names()[0]).unwrap().data,
                [expected]
            );
            assert_eq!(
                image.rgb().unwrap(),
                [[1.0; 3]],
                "the rejected radiance is dropped too"
            );
        }
    }

    #[test]
    fn direct_and_indirect_are_means_and_a_non_finite_part_rejects_the_sample() {
        let aovs = AovSet::EMPTY.with(Aov::Direct).with(Aov::Indirect);
        let mut film = Film::new(2, 1, aovs).unwrap();
        let split = |direct: Vec3, indirect: Vec3| FilmSample {
            direct,
            indirect,
            ..FilmSample::new(direct + indirect)
        };
        assert!(film.add_sample(0, 0, &split(Vec3::new(1.0, 2.0, 3.0), Vec3::splat(0.5))));
        assert!(film.add_sample(
            0,
            0,
            &split(Vec3::new(3.0, 0.0, 1.0), Vec3::new(1.5, -0.5, 0.5))
        ));
        // From a reservoir integrator the parts are recorded the same way.
        let reservoirs = ReservoirAovs::default();
        assert!(film.add_reservoir_sample(1, 0, &split(Vec3::ONE, Vec3::ZERO), &reservoirs));
        // A NaN or infinity in either part rejects the whole sample, even with finite radiance.
        for (d, i) in [
            (Vec3::new(f32::NAN, 0.0, 0.0), Vec3::ZERO),
            (Vec3::ZERO, Vec3::new(0.0, f32::INFINITY, 0.0)),
            (Vec3::ZERO, Vec3::new(0.0, 0.0, f32::NEG_INFINITY)),
        ] {
            let bad = FilmSample {
                direct: d,
                indirect: i,
                ..FilmSample::new(Vec3::ONE)
            };
            assert!(!film.add_sample(1, 0, &bad), "direct {d}, indirect {i}");
        }
        assert_eq!(film.pixel(1, 0).unwrap().rejected(), 3);
        let image = film.image();
        let at = |name: &str, i: usize| image.channel(name).expect(name).data[i];
        assert_eq!(
            [at("direct.R", 0), at("direct.G", 0), at("direct.B", 0)],
            [2.0, 1.0, 2.0]
        );
        assert_eq!(
            [
                at("indirect.R", 0),
                at("indirect.G", 0),
                at("indirect.B", 0)
            ],
            [1.0, 0.0, 0.5]
        );
        assert_eq!([at("R", 0), at("G", 0), at("B", 0)], [3.0, 1.0, 2.5]);
        assert_eq!([at("direct.R", 1), at("indirect.R", 1)], [1.0, 0.0]);
        // Not recorded: a non-finite part is irrelevant, and there are no such layers.
        let mut plain = Film::new(1, 1, AovSet::SURFACE).unwrap();
        let unrecorded = FilmSample {
            direct: Vec3::NAN,
            indirect: Vec3::INFINITY,
            ..FilmSample::new(Vec3::ONE)
        };
        assert!(plain.add_sample(0, 0, &unrecorded));
        assert!(plain.image().channel("direct.R").is_none());
    }

    #[test]
    fn non_finite_samples_are_rejected_and_counted() {
        let mut film = Film::new(2, 1, AovSet::EMPTY.with(Aov::Albedo)).unwrap();
        let good = FilmSample::new(Vec3::splat(2.0));
        assert!(film.add_sample(0, 0, &good));
        let bad_radiance = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
        for (c, &v) in bad_radiance.iter().enumerate() {
            let mut radiance = Vec3::ONE;
            radiance[c] = v;
            assert!(
                !film.add_sample(0, 0, &FilmSample::new(radiance)),
                "{radiance}"
            );
        }
        let mut bad_albedo = good;
        bad_albedo.albedo.y = f32::NAN;
        assert!(!film.add_sample(1, 0, &bad_albedo));
        // a non-finite value in an AOV the film does not record is irrelevant
        let mut unrecorded = good;
        unrecorded.normal = Vec3::splat(f32::INFINITY);
        unrecorded.depth = Some(f32::NAN);
        assert!(film.add_sample(1, 0, &unrecorded));

        assert_eq!(film.rejected_samples(), 4);
        assert_eq!(film.accepted_samples(), 2);
        assert_eq!(film.pixel(0, 0).unwrap().rejected(), 3);
        assert_eq!(film.pixel(1, 0).unwrap().rejected(), 1);
        let image = film.image();
        assert_eq!(image.rgb().unwrap(), vec![[2.0; 3], [2.0; 3]]);
        assert!(image
            .channels()
            .iter()
            .all(|c| c.data.iter().all(|v| v.is_finite())));

        let mut depth_film = Film::new(1, 1, AovSet::EMPTY.with(Aov::Depth)).unwrap();
        let mut infinite_depth = good;
        infinite_depth.depth = Some(f32::INFINITY);
        assert!(!depth_film.add_sample(0, 0, &infinite_depth));
        assert_eq!(depth_film.rejected_samples(), 1);
    }

    #[test]
    fn pixels_are_means_of_their_accepted_samples() {
        let mut film = Film::new(3, 2, AovSet::SURFACE).unwrap();
        let samples = [
            (
                Vec3::new(1.0, -2.0, 4.0),
                Vec3::splat(0.2),
                Vec3::Y,
                Some(2.0),
            ),
            (Vec3::new(2.0, 0.0, 0.5), Vec3::splat(0.4), Vec3::X, None),
            (
                Vec3::new(6.0, 5.0, 0.0),
                Vec3::splat(0.9),
                Vec3::Z,
                Some(5.0),
            ),
        ];
        for (radiance, albedo, normal, depth) in samples {
            let sample = FilmSample {
                radiance,
                albedo,
                normal,
                depth,
                ..FilmSample::new(Vec3::ZERO)
            };
            assert!(film.add_sample(2, 1, &sample));
        }
        film.add_sample(0, 0, &FilmSample::new(Vec3::NAN));
        let image = film.image();
        let at = |name: &str| image.channel(name).unwrap().data[5];
        assert_eq!([at("R"), at("G"), at("B")], [3.0, 1.0, 1.5]);
        assert!(
            (at("albedo.G") - 0.5).abs() < 1e-7,
            "albedo mean {}",
            at("albedo.G")
        );
        let n = 1.0f32 / 3.0;
        assert_eq!([at("normal.X"), at("normal.Y"), at("normal.Z")], [n, n, n]);
        assert_eq!(at("depth.Z"), 3.5, "depth is the mean over the two hits");
        // untouched and all-rejected pixels resolve to zero radiance and infinite depth
        let zero = |name: &str, i: usize| image.channel(name).unwrap().data[i];
        for i in [0, 1] {
            assert_eq!([zero("R", i), zero("G", i), zero("B", i)], [0.0; 3]);
            assert_eq!(zero("depth.Z", i), f32::INFINITY);
        }
        assert_eq!(film.pixel(2, 1).unwrap().mean_radiance(), [3.0, 1.0, 1.5]);
        assert_eq!(
            image
                .channels()
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>(),
            [
                "R", "G", "B", "albedo.R", "albedo.G", "albedo.B", "normal.X", "normal.Y",
                "normal.Z", "depth.Z"
            ]
        );
        assert_eq!(
            Film::new(3, 2, AovSet::EMPTY)
                .unwrap()
                .image()
                .channels()
                .len(),
            3
        );
        assert!(Film::new(0, 2, AovSet::EMPTY).is_err());
    }

    #[test]
    fn image_does_not_depend_on_thread_count() {
        // the samples are order-sensitive: summing some pixel backwards changes its bits, so
        // the equalities below would catch a parallel split that reorders additions
        let order_sensitive = (0..W * H).any(|i| {
            let (x, y) = (i % W, i / W);
            let forward =
                (0..SPP).fold(0.0f64, |s, k| s + f64::from(sample_for(x, y, k).radiance.x));
            let backward = (0..SPP)
                .rev()
                .fold(0.0f64, |s, k| s + f64::from(sample_for(x, y, k).radiance.x));
            forward.to_bits() != backward.to_bits()
        });
        assert!(
            order_sensitive,
            "test samples should make summation order observable"
        );

        let one = render_rows(1);
        for threads in [2, 3] {
            assert!(
                bits(&render_rows(threads)) == bits(&one),
                "rows rendered on {threads} threads differ from 1 thread"
            );
        }

        // sequential reference
        let mut sequential = Film::new(W, H, AovSet::ALL).unwrap();
        for y in 0..H {
            for x in 0..W {
                for s in 0..SPP {
                    let sample = sample_for(x, y, s);
                    if (x + s) % 3 == 0 {
                        sequential.add_sample(x, y, &sample);
                    } else {
                        sequential.add_reservoir_sample(x, y, &sample, &reservoirs_for(x, y, s));
                    }
                }
            }
        }
        assert!(
            bits(&sequential.image()) == bits(&one),
            "rows differ from sequential"
        );
        assert_eq!(sequential.accepted_samples(), u64::from(W * H * SPP));
    }
}
