//! The measurements of the benchmarks: per-run results and their medians, the reference's own
//! relMSE from its two halves, relMSE over the surface pixels, and the seeds of the renders.

use restir::film::{self, FilmError, Image, REL_MSE_EPSILON};
use restir::integrators::{RestirDiPassSeconds, RestirDiStats, RestirGiPassSeconds, RestirGiStats};
use restir::scene;
use restir::world::World;

use super::Method;

/// The reference of one scene (of one light count in the many-light benchmark).
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceInfo {
    /// Samples per pixel of the whole reference.
    pub spp: u32,
    /// Seconds spent rendering it (both halves).
    pub seconds: f64,
    /// The reference's own relMSE over every pixel, estimated from its two halves.
    pub rel_mse: f64,
    /// The same over the surface pixels.
    pub rel_mse_surfaces: f64,
    /// Fraction of the pixels that are surface pixels.
    pub surface_fraction: f64,
}

/// One equal-time measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Run {
    /// relMSE against the reference over every pixel, as measured.
    pub rel_mse: f64,
    /// relMSE against the reference over the surface pixels only (see [`surface_mask`]).
    pub rel_mse_surfaces: f64,
    /// Iterations (samples per pixel) completed in the time budget.
    pub iterations: u32,
    /// Wall-clock seconds of the render.
    pub seconds: f64,
    /// ReSTIR DI's ray counters and pass times, for the ReSTIR methods.
    pub restir_di: Option<RestirDiStats>,
    /// ReSTIR GI's ray counters and pass times, for `restir` (DI and GI).
    pub restir_gi: Option<RestirGiStats>,
}

impl Run {
    /// Seconds per iteration.
    pub fn seconds_per_iteration(&self) -> f64 {
        self.seconds / f64::from(self.iterations.max(1))
    }
}

/// Reads one ReSTIR DI pass's accumulated seconds.
pub type PassSecondsOf = fn(&RestirDiPassSeconds) -> f64;

/// Reads one ReSTIR GI pass's accumulated seconds.
pub type GiPassSecondsOf = fn(&RestirGiPassSeconds) -> f64;

/// The ReSTIR DI passes of the per-pass timing table, in frame order: the column name and the
/// pass's accumulated seconds.
pub const PASSES: [(&str, PassSecondsOf); 6] = [
    ("G-buffer", |p| p.gbuffer),
    ("candidates", |p| p.initial_candidates),
    ("visibility", |p| p.visibility),
    ("temporal", |p| p.temporal),
    ("spatial", |p| p.spatial),
    ("shading", |p| p.shading),
];

/// The ReSTIR GI passes of `restir`'s per-pass timing table, in frame order (after the
/// [`PASSES`] of ReSTIR DI, whose G-buffer both share): the column name and the pass's
/// accumulated seconds.
pub const GI_PASSES: [(&str, GiPassSecondsOf); 4] = [
    ("GI initial", |p| p.initial_sample),
    ("GI temporal", |p| p.temporal),
    ("GI spatial", |p| p.spatial),
    ("GI shading", |p| p.shading),
];

/// Seconds per iteration of each ReSTIR DI and ReSTIR GI pass of `restir`, medians over the
/// repeats.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestirPassTimes {
    /// One entry per [`PASSES`] entry, in that order.
    pub di: [f64; PASSES.len()],
    /// One entry per [`GI_PASSES`] entry, in that order.
    pub gi: [f64; GI_PASSES.len()],
    /// The median over the repeats of the sum over every pass, DI's and GI's.
    pub total: f64,
}

/// Seconds per iteration of each ReSTIR DI pass, medians over the repeats.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassTimes {
    /// One entry per [`PASSES`] entry, in that order.
    pub passes: [f64; PASSES.len()],
    /// The median over the repeats of the sum over the passes (the sum of `passes` when there
    /// is one repeat).
    pub total: f64,
}

/// The measurements of one method (a [`Method`] of the many-light benchmark, or a
/// [`GiMethod`](super::GiMethod)) on one scene.
#[derive(Clone, Debug, PartialEq)]
pub struct MethodResult<M = Method> {
    /// The method.
    pub method: M,
    /// One entry per repeat, in repeat order.
    pub runs: Vec<Run>,
}

impl<M> MethodResult<M> {
    /// Median of `f` over the repeats (NaN without runs or with a NaN value).
    fn median_over_runs(&self, f: impl Fn(&Run) -> f64) -> f64 {
        median(&self.runs.iter().map(f).collect::<Vec<_>>()).unwrap_or(f64::NAN)
    }

    /// Median measured relMSE over the repeats.
    pub fn rel_mse(&self) -> f64 {
        self.median_over_runs(|r| r.rel_mse)
    }

    /// Median measured relMSE over the surface pixels, over the repeats.
    pub fn rel_mse_surfaces(&self) -> f64 {
        self.median_over_runs(|r| r.rel_mse_surfaces)
    }

    /// Median iterations over the repeats.
    pub fn iterations(&self) -> f64 {
        self.median_over_runs(|r| f64::from(r.iterations))
    }

    /// Median seconds per iteration over the repeats.
    pub fn seconds_per_iteration(&self) -> f64 {
        self.median_over_runs(Run::seconds_per_iteration)
    }

    /// Seconds per iteration of each ReSTIR DI pass ([`RestirDiStats::pass_seconds`] divided by
    /// the run's iterations), medians over the repeats; `None` for the path tracer.
    pub fn pass_seconds_per_iteration(&self) -> Option<PassTimes> {
        let per_run: Vec<(RestirDiPassSeconds, f64)> = self
            .runs
            .iter()
            .map(|r| Some((r.restir_di?.pass_seconds, f64::from(r.iterations.max(1)))))
            .collect::<Option<_>>()?;
        let med = |f: &dyn Fn(&RestirDiPassSeconds) -> f64| {
            median(&per_run.iter().map(|(p, n)| f(p) / n).collect::<Vec<_>>()).unwrap_or(f64::NAN)
        };
        Some(PassTimes {
            passes: PASSES.map(|(_, pass)| med(&pass)),
            total: med(&RestirDiPassSeconds::total),
        })
    }

    /// Rays per pixel per iteration by ReSTIR DI stage (primary, visibility reuse, MIS shadow
    /// rays, shading), summed over the repeats; `None` for the path tracer.
    pub fn restir_rays_per_pixel(&self, pixels: u64) -> Option<[f64; 4]> {
        let mut total = [0u64; 4];
        let mut iterations = 0u64;
        for r in &self.runs {
            let s = r.restir_di?;
            total[0] += s.primary_rays;
            total[1] += s.visibility_rays;
            total[2] += s.mis_shadow_rays;
            total[3] += s.shading_rays;
            iterations += u64::from(r.iterations);
        }
        let d = (iterations * pixels).max(1) as f64;
        Some(total.map(|t| t as f64 / d))
    }

    /// Seconds per iteration of each ReSTIR DI and ReSTIR GI pass, medians over the repeats;
    /// `None` unless every run has both (the `restir` integrator).
    pub fn restir_pass_seconds_per_iteration(&self) -> Option<RestirPassTimes> {
        let per_run: Vec<(RestirDiPassSeconds, RestirGiPassSeconds, f64)> = self
            .runs
            .iter()
            .map(|r| {
                Some((
                    r.restir_di?.pass_seconds,
                    r.restir_gi?.pass_seconds,
                    f64::from(r.iterations.max(1)),
                ))
            })
            .collect::<Option<_>>()?;
        let med = |f: &dyn Fn(&RestirDiPassSeconds, &RestirGiPassSeconds) -> f64| {
            median(
                &per_run
                    .iter()
                    .map(|(di, gi, n)| f(di, gi) / n)
                    .collect::<Vec<_>>(),
            )
            .unwrap_or(f64::NAN)
        };
        Some(RestirPassTimes {
            di: PASSES.map(|(_, pass)| med(&|di, _| pass(di))),
            gi: GI_PASSES.map(|(_, pass)| med(&|_, gi| pass(gi))),
            total: med(&|di, gi| di.total() + gi.total()),
        })
    }

    /// Rays per pixel per iteration by ReSTIR GI stage (initial samples, MIS shadow rays,
    /// shading), summed over the repeats; `None` without ReSTIR GI.
    pub fn restir_gi_rays_per_pixel(&self, pixels: u64) -> Option<[f64; 3]> {
        let mut total = [0u64; 3];
        let mut iterations = 0u64;
        for r in &self.runs {
            let s = r.restir_gi?;
            total[0] += s.sample_rays;
            total[1] += s.mis_shadow_rays;
            total[2] += s.shading_rays;
            iterations += u64::from(r.iterations);
        }
        let d = (iterations * pixels).max(1) as f64;
        Some(total.map(|t| t as f64 / d))
    }
}

/// Every measurement at one light count.
#[derive(Clone, Debug, PartialEq)]
pub struct LightCountResult {
    /// Emissive triangles in the scene.
    pub lights: usize,
    /// The reference.
    pub reference: ReferenceInfo,
    /// One entry per measured method, in
    /// [`BenchSettings::methods`](super::BenchSettings::methods) order.
    pub methods: Vec<MethodResult<Method>>,
}

impl LightCountResult {
    /// The measurements of `method`.
    pub fn method(&self, method: Method) -> Option<&MethodResult<Method>> {
        self.methods.iter().find(|m| m.method == method)
    }

    /// The median relMSE of `method` (over every pixel, or the surface pixels only) with the
    /// reference's own relMSE subtracted (floored at zero).
    pub fn corrected_rel_mse(&self, method: Method, surfaces: bool) -> Option<f64> {
        self.method(method).map(|m| {
            if surfaces {
                (m.rel_mse_surfaces() - self.reference.rel_mse_surfaces).max(0.0)
            } else {
                (m.rel_mse() - self.reference.rel_mse).max(0.0)
            }
        })
    }

    /// Reference-corrected relMSE of `method` over that of the power-selection path tracer
    /// (the "ratio" columns; below 1 is better than the path tracer).
    pub fn ratio_to_path_power(&self, method: Method, surfaces: bool) -> Option<f64> {
        let base = self.corrected_rel_mse(Method::PathPower, surfaces)?;
        let e = self.corrected_rel_mse(method, surfaces)?;
        (base > 0.0).then(|| e / base)
    }
}

/// The median of `values` (mean of the middle two for an even count); `None` when empty or when
/// a value is NaN.
pub fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// The relMSE of the mean of two independent half references `a` and `b`, estimated from their
/// difference: with per-pixel noise variance σ² in each half, E[(a − b)²] = 2σ² and the mean
/// has variance σ²/2, so the estimate is mean over pixels and RGB of (a − b)² / (4 (r² + ε)),
/// r = (a + b)/2, ε = [`REL_MSE_EPSILON`], over the pixels where `mask` is true (every pixel
/// when `None`; 0 when no pixel is). Returns the estimate and the reference image r.
pub fn half_reference_rel_mse(
    a: &Image,
    b: &Image,
    mask: Option<&[bool]>,
) -> Result<(f64, Image), FilmError> {
    // rel_mse checks sizes and finiteness.
    film::rel_mse(a, b)?;
    let (ra, rb) = (a.rgb()?, b.rgb()?);
    let (mut sum, mut count) = (0.0f64, 0usize);
    let mut mean = Vec::with_capacity(ra.len());
    for (i, (pa, pb)) in ra.iter().zip(&rb).enumerate() {
        let counted = mask.map_or(true, |m| m.get(i).copied().unwrap_or(false));
        let mut m = [0f32; 3];
        for c in 0..3 {
            let (x, y) = (f64::from(pa[c]), f64::from(pb[c]));
            let r = 0.5 * (x + y);
            if counted {
                sum += (x - y) * (x - y) / (4.0 * (r * r + REL_MSE_EPSILON));
            }
            m[c] = r as f32;
        }
        count += usize::from(counted);
        mean.push(m);
    }
    let estimate = if count > 0 {
        sum / (3 * count) as f64
    } else {
        0.0
    };
    Ok((estimate, Image::from_rgb(a.width(), a.height(), &mean)?))
}

/// [`film::rel_mse`] over the pixels where `mask` is true only (0 when no pixel is).
pub fn rel_mse_masked(test: &Image, reference: &Image, mask: &[bool]) -> Result<f64, FilmError> {
    // rel_mse checks sizes and finiteness.
    film::rel_mse(test, reference)?;
    let (t, r) = (test.rgb()?, reference.rgb()?);
    let (mut sum, mut count) = (0.0f64, 0usize);
    for ((pt, pr), _) in t.iter().zip(&r).zip(mask).filter(|(_, &m)| m) {
        for c in 0..3 {
            let (x, y) = (f64::from(pt[c]), f64::from(pr[c]));
            sum += (x - y) * (x - y) / (y * y + REL_MSE_EPSILON);
        }
        count += 1;
    }
    Ok(if count > 0 {
        sum / (3 * count) as f64
    } else {
        0.0
    })
}

/// Stratified primary rays per pixel side of [`surface_mask`].
pub const SURFACE_MASK_RAYS_PER_SIDE: u32 = 8;

/// The surface pixels of an image: those where none of `per_side`² stratified primary rays
/// hits an emitter. Emitters seen by the camera are noise of pixel antialiasing, the same for
/// every light-sampling method (each spends one primary ray per iteration); leaving their pixels
/// out measures the direct lighting of surfaces alone. Row-major, `width × height` entries.
pub fn surface_mask(
    world: &World,
    camera: &scene::Camera,
    width: u32,
    height: u32,
    per_side: u32,
) -> Vec<bool> {
    use rayon::prelude::*;
    let per_side = per_side.max(1);
    let inv = 1.0 / per_side as f32;
    (0..width as usize * height as usize)
        .into_par_iter()
        .map(|i| {
            let (x, y) = ((i % width as usize) as f32, (i / width as usize) as f32);
            (0..per_side * per_side).all(|k| {
                let film = glam::Vec2::new(
                    x + ((k % per_side) as f32 + 0.5) * inv,
                    y + ((k / per_side) as f32 + 0.5) * inv,
                );
                let (origin, dir) = camera.generate_ray(film, width, height);
                let ray = restir::embree::Ray::new(origin, dir, f32::INFINITY);
                world.intersect(&ray).map_or(true, |hit| {
                    let m = world.surface(&ray, &hit).material as usize;
                    !world
                        .scene
                        .materials
                        .get(m)
                        .is_some_and(|m| m.is_emissive())
                })
            })
        })
        .collect()
}

/// A seed for `role` (0: test runs, 1 and 2: reference halves) and `index` (the repeat), mixed
/// from `seed` by SplitMix64 so that different roles never share random streams.
pub fn derive_seed(seed: u64, role: u64, index: u64) -> u64 {
    let mut z =
        seed ^ role.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03);
    for _ in 0..2 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
    }
    z
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_even_and_bad_inputs() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[7.0]), Some(7.0));
        assert_eq!(median(&[]), None);
        assert_eq!(median(&[1.0, f64::NAN]), None);
    }

    #[test]
    fn seeds_differ_by_role_and_index() {
        let seeds = [
            derive_seed(0, 0, 0),
            derive_seed(0, 0, 1),
            derive_seed(0, 1, 0),
            derive_seed(0, 2, 0),
            derive_seed(1, 0, 0),
        ];
        for i in 0..seeds.len() {
            for j in i + 1..seeds.len() {
                assert_ne!(seeds[i], seeds[j], "seeds {i} and {j} collide");
            }
        }
        assert_eq!(derive_seed(5, 1, 3), derive_seed(5, 1, 3));
    }

    #[test]
    fn half_reference_estimate_is_exact_on_known_images() {
        // Halves 1 ± d in every channel: r = 1, estimate (2d)² / (4 (1 + ε)) = d² / (1 + ε).
        let d = 0.1f32;
        let a = Image::from_rgb(2, 1, &[[1.0 + d; 3]; 2]).expect("image");
        let b = Image::from_rgb(2, 1, &[[1.0 - d; 3]; 2]).expect("image");
        let (e, r) = half_reference_rel_mse(&a, &b, None).expect("estimate");
        let expected = f64::from(d) * f64::from(d) / (1.0 + REL_MSE_EPSILON);
        assert!((e - expected).abs() < 1e-6, "expected {expected}, got {e}");
        assert_eq!(r.rgb().expect("rgb"), vec![[1.0f32; 3]; 2]);
        let (zero, _) = half_reference_rel_mse(&a, &a, None).expect("estimate");
        assert_eq!(zero, 0.0);
        let small = Image::from_rgb(1, 1, &[[1.0; 3]]).expect("image");
        assert!(half_reference_rel_mse(&a, &small, None).is_err());
        // A mask keeps the pixels it selects only.
        let c = Image::from_rgb(2, 1, &[[1.0 + d; 3], [1.0 - d; 3]]).expect("image");
        let (masked, _) = half_reference_rel_mse(&a, &c, Some(&[false, true])).expect("estimate");
        assert!(
            (masked - expected).abs() < 1e-6,
            "expected {expected}, got {masked}"
        );
        let full = film::rel_mse(&b, &a).expect("rel_mse");
        let kept = rel_mse_masked(&b, &a, &[true, false]).expect("rel_mse");
        assert!((kept - full).abs() < 1e-12, "expected {full}, got {kept}");
        assert_eq!(
            rel_mse_masked(&b, &c, &[false, true]).expect("rel_mse"),
            0.0
        );
    }

    #[test]
    fn half_reference_estimate_matches_true_error_statistically() {
        // Halves = truth + independent N(0, σ²)-like noise (sums of uniforms); the estimate
        // must match the mean's actual relMSE against the truth. 30 000 values: the relative
        // standard error of either is about 1%, the tolerance 6% is > 4 standard errors
        // (significance < 1e-4), and a factor-of-2 error (e.g. dividing by 2 instead of 4)
        // would be caught.
        let mut rng = restir::sampling::Rng::new(7, 11);
        let n = 10_000usize;
        let truth = 0.5f64;
        let mut noise = || {
            let s: f32 = (0..4).map(|_| rng.next_f32() - 0.5).sum();
            0.1 * s
        };
        let a: Vec<[f32; 3]> = (0..n)
            .map(|_| [0; 3].map(|_| truth as f32 + noise()))
            .collect();
        let b: Vec<[f32; 3]> = (0..n)
            .map(|_| [0; 3].map(|_| truth as f32 + noise()))
            .collect();
        let ia = Image::from_rgb(n as u32, 1, &a).expect("image");
        let ib = Image::from_rgb(n as u32, 1, &b).expect("image");
        let (estimate, reference) = half_reference_rel_mse(&ia, &ib, None).expect("estimate");
        let t = Image::from_rgb(n as u32, 1, &vec![[truth as f32; 3]; n]).expect("image");
        let actual = film::rel_mse(&reference, &t).expect("rel_mse");
        assert!(
            (estimate / actual - 1.0).abs() < 0.06,
            "expected the estimate {estimate:.4e} within 6% of the actual relMSE {actual:.4e}"
        );
    }
}
