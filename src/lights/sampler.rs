//! Light samplers (pbrt-v4's `LightSampler`): choose a light with a known probability mass.
//!
//! Each sampler pairs `sample(u)` with `pmf(light)`, so that ReSTIR can re-evaluate the source
//! density of a light sample it did not draw. `u` is a [`SelectionU`], a 64-bit index and a
//! separate coin, so that the choice follows `pmf` exactly at any light count (one `f32` has
//! too few bits for a million lights). Both methods take the shading context ([`LightContext`]:
//! the receiver's point and normal); the uniform and power samplers ignore it, the light tree
//! ([`super::tree::TreeLightSampler`]) chooses by importance at it.

use std::fmt;
use std::str::FromStr;

use glam::Vec3;

use crate::sampling::alias::{AliasTable, SelectionU};
use crate::scene::Scene;

use super::tree::TreeLightSampler;
use super::{LightError, LightSet};

/// Where a light is chosen for (pbrt's `LightSampleContext`): the receiver's point and, for a
/// surface, its normal on the side light may arrive from (the side facing the viewer, the
/// geometric normal whose positive half-space the estimators accept). A context-aware sampler
/// must give the same mass for the same context in `sample` and `pmf`, so every caller passes
/// the context of the vertex the light sample is for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightContext {
    /// The receiving point, world space.
    pub p: Vec3,
    /// Unit normal of the receiving surface on the side that can receive light; `None` when
    /// any direction can (a point in a medium, or a test).
    pub n: Option<Vec3>,
}

impl LightContext {
    /// The context of a surface point `p` receiving light through the half-space of `n`.
    #[inline]
    pub fn surface(p: Vec3, n: Vec3) -> Self {
        LightContext { p, n: Some(n) }
    }

    /// The context of a point `p` that receives light from every direction.
    #[inline]
    pub fn point(p: Vec3) -> Self {
        LightContext { p, n: None }
    }
}

/// A light chosen by a [`LightSampler`], with the probability mass of choosing it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampledLight {
    /// The light's index in its [`LightSet`].
    pub light: u32,
    /// Probability mass of this choice (> 0).
    pub pmf: f32,
}

/// Chooses lights with known probabilities.
pub trait LightSampler: Send + Sync {
    /// Chooses a light for the receiver `ctx` from the uniforms `u` (draw them with
    /// [`SelectionU::from_rng`]); `None` when there are no lights, or (for a context-aware
    /// sampler) when no light can contribute at `ctx`.
    fn sample(&self, ctx: LightContext, u: SelectionU) -> Option<SampledLight>;

    /// Probability mass with which [`Self::sample`] chooses `light` for `ctx` (0 for a light it
    /// never chooses there or an index out of range).
    fn pmf(&self, ctx: LightContext, light: u32) -> f32;
}

/// A uniform choice among `n` from the 64 index bits of `u` (its coin is not used); `None` when
/// `n` is 0.
fn uniform_index(u: SelectionU, n: u32) -> Option<u32> {
    if n == 0 {
        return None;
    }
    Some(u.index_below(n as usize) as u32)
}

/// The former rule, `⌊u·n⌋` from one `f32` (clamped so that `u` near 1 stays in range), kept as
/// the negative control of the frequency tests.
#[cfg(test)]
fn uniform_index_single_float(u: f32, n: u32) -> Option<u32> {
    if n == 0 || u.is_nan() {
        return None;
    }
    Some(((u.clamp(0.0, 1.0) as f64 * n as f64) as u32).min(n - 1))
}

/// Every light equally likely: mass `1/n`.
#[derive(Clone, Debug)]
pub struct UniformLightSampler {
    count: u32,
}

impl UniformLightSampler {
    /// A uniform sampler over the lights of `lights`.
    pub fn new(lights: &LightSet) -> Self {
        UniformLightSampler {
            count: lights.len() as u32,
        }
    }
}

impl LightSampler for UniformLightSampler {
    fn sample(&self, _ctx: LightContext, u: SelectionU) -> Option<SampledLight> {
        let light = uniform_index(u, self.count)?;
        Some(SampledLight {
            light,
            pmf: 1.0 / self.count as f32,
        })
    }

    fn pmf(&self, _ctx: LightContext, light: u32) -> f32 {
        if light < self.count {
            1.0 / self.count as f32
        } else {
            0.0
        }
    }
}

/// Lights chosen in proportion to their [`LightSet::power`], through an alias table.
///
/// Lights of zero power are never chosen. When every light has zero power (or none is
/// finite), the sampler falls back to choosing uniformly, so that a scene with lights is never
/// left without light samples.
#[derive(Clone, Debug)]
pub struct PowerLightSampler {
    /// `None`: the uniform fallback.
    table: Option<AliasTable>,
    uniform: UniformLightSampler,
}

impl PowerLightSampler {
    /// A power sampler over `lights`, the light set of `scene`.
    pub fn new(scene: &Scene, lights: &LightSet) -> Self {
        let powers = lights.powers(scene);
        debug_assert_eq!(powers.len(), lights.len());
        PowerLightSampler {
            table: AliasTable::new(&powers),
            uniform: UniformLightSampler::new(lights),
        }
    }

    /// True when no light has positive power and the sampler chooses uniformly.
    pub fn is_uniform_fallback(&self) -> bool {
        self.table.is_none()
    }
}

impl LightSampler for PowerLightSampler {
    fn sample(&self, ctx: LightContext, u: SelectionU) -> Option<SampledLight> {
        match &self.table {
            Some(table) => {
                let (light, pmf) = table.sample(u)?;
                Some(SampledLight {
                    light: light as u32,
                    pmf,
                })
            }
            None => self.uniform.sample(ctx, u),
        }
    }

    fn pmf(&self, ctx: LightContext, light: u32) -> f32 {
        match &self.table {
            Some(table) => table.pmf(light as usize),
            None => self.uniform.pmf(ctx, light),
        }
    }
}

/// Which light sampler to build (the CLI's `--light-sampler`). Each user states its own
/// default ([`PathSettings`](crate::integrators::PathSettings) for next-event estimation,
/// [`RestirDiSettings`](crate::integrators::RestirDiSettings) for ReSTIR DI's candidates).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LightSamplerKind {
    /// [`UniformLightSampler`].
    Uniform,
    /// [`PowerLightSampler`].
    Power,
    /// [`TreeLightSampler`]: a light BVH, importance at the receiver.
    Tree,
}

impl LightSamplerKind {
    /// Every kind, in the order the CLI lists them.
    pub const ALL: [LightSamplerKind; 3] = [
        LightSamplerKind::Uniform,
        LightSamplerKind::Power,
        LightSamplerKind::Tree,
    ];

    /// The kind's name as parsed by [`FromStr`].
    pub fn name(self) -> &'static str {
        match self {
            LightSamplerKind::Uniform => "uniform",
            LightSamplerKind::Power => "power",
            LightSamplerKind::Tree => "tree",
        }
    }

    /// True when the sampler's masses depend on the [`LightContext`], so that light samples
    /// cannot be drawn ahead of knowing the receiver (as ReSTIR DI's light tiles are).
    pub fn uses_context(self) -> bool {
        matches!(self, LightSamplerKind::Tree)
    }

    /// Builds this sampler over `lights`, the light set of `scene`.
    pub fn build(self, scene: &Scene, lights: &LightSet) -> Box<dyn LightSampler> {
        match self {
            LightSamplerKind::Uniform => Box::new(UniformLightSampler::new(lights)),
            LightSamplerKind::Power => Box::new(PowerLightSampler::new(scene, lights)),
            LightSamplerKind::Tree => Box::new(TreeLightSampler::new(scene, lights)),
        }
    }
}

impl fmt::Display for LightSamplerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for LightSamplerKind {
    type Err = LightError;

    /// Parses `uniform`, `power` or `tree` (case-insensitive, surrounding spaces ignored).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        LightSamplerKind::ALL
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(t))
            .ok_or_else(|| LightError::UnknownSampler(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lights::luminance;
    use crate::materials::Material;
    use crate::sampling::chi2::{chi2_test, SIGNIFICANCE};
    use crate::sampling::Rng;
    use crate::scene::{Instance, Mesh, PunctualKind, PunctualLight};
    use glam::{Affine3A, Vec3};

    /// The context of the context-free samplers' tests (they ignore it).
    const CTX: LightContext = LightContext {
        p: Vec3::ZERO,
        n: None,
    };

    /// Triangles of areas 0.5·k² (k = 1..=4), one of them twice as bright and double-sided; a
    /// non-emissive triangle (not a light); three point lights, the last one black (power 0).
    fn scene() -> Scene {
        let mut positions = Vec::new();
        let mut indices = Vec::new();
        for k in 1..=5u32 {
            let s = k as f32;
            let base = positions.len() as u32;
            positions
                .extend([Vec3::ZERO, Vec3::X * s, Vec3::Y * s].map(|v| v + 10.0 * s * Vec3::Z));
            indices.push([base, base + 1, base + 2]);
        }
        let bright = Material {
            emissive: Vec3::splat(2.0),
            double_sided: true,
            ..Material::default()
        };
        let dim = Material {
            emissive: Vec3::new(0.5, 1.0, 0.25),
            ..Material::default()
        };
        let dark = Material {
            emissive: Vec3::new(0.0, 0.0, 0.0),
            ..Material::default()
        };
        let light = |intensity: Vec3| PunctualLight {
            name: "p".into(),
            kind: PunctualKind::Point,
            intensity,
            position: Vec3::ZERO,
            direction: Vec3::NEG_Z,
            range: None,
        };
        Scene {
            meshes: vec![Mesh {
                name: "m".into(),
                positions,
                indices,
                material_of_triangle: vec![1, 0, 1, 1, 2],
                ..Mesh::default()
            }],
            instances: vec![Instance {
                mesh: 0,
                world_from_object: Affine3A::IDENTITY,
                name: "i".into(),
            }],
            materials: vec![bright, dim, dark],
            lights: vec![
                light(Vec3::splat(0.1)),
                light(Vec3::new(0.0, 0.02, 0.0)),
                light(Vec3::ZERO),
            ],
            ..Scene::default()
        }
    }

    /// pbrt's lightsamplers_test: Σ over N draws of 1/(pmf·N) for each light tends to 1 (for
    /// lights with pmf > 0); the estimate for light i has relative standard deviation
    /// sqrt((1 − p_i)/(N p_i)), and 5σ bounds it (a false failure chance below 1e-5 per light).
    fn check_unbiased(sampler: &dyn LightSampler, light_count: u32, seed: u64) {
        let n = 1_000_000;
        let mut sums = vec![0.0f64; light_count as usize];
        let mut rng = Rng::new(seed, 0);
        for _ in 0..n {
            let s = sampler.sample(CTX, SelectionU::from_rng(&mut rng)).unwrap();
            assert!(s.light < light_count, "light {} out of range", s.light);
            assert!(s.pmf > 0.0);
            assert_eq!(s.pmf, sampler.pmf(CTX, s.light), "sample's pmf vs pmf()");
            sums[s.light as usize] += 1.0 / (s.pmf as f64 * n as f64);
        }
        for (light, &sum) in sums.iter().enumerate() {
            let p = sampler.pmf(CTX, light as u32) as f64;
            if p == 0.0 {
                assert_eq!(sum, 0.0, "light {light} has pmf 0 but was sampled");
                continue;
            }
            let sigma = ((1.0 - p) / (n as f64 * p)).sqrt();
            assert!(
                (sum - 1.0).abs() < 5.0 * sigma,
                "light {light}: Σ 1/(pmf·N) expected 1 ± {sigma}, saw {sum}"
            );
        }
        let total: f64 = (0..light_count).map(|l| sampler.pmf(CTX, l) as f64).sum();
        assert!((total - 1.0).abs() < 1e-5, "Σ pmf expected 1, saw {total}");
        assert_eq!(sampler.pmf(CTX, light_count), 0.0);
    }

    #[test]
    fn uniform_sampler_is_unbiased() {
        let scene = scene();
        let lights = LightSet::new(&scene);
        assert_eq!(lights.len(), 7);
        let sampler = UniformLightSampler::new(&lights);
        for l in 0..7 {
            assert_eq!(sampler.pmf(CTX, l), 1.0 / 7.0);
        }
        check_unbiased(&sampler, 7, 41);
        let light_of = |index| {
            sampler
                .sample(CTX, SelectionU::new(index, 0.5))
                .unwrap()
                .light
        };
        assert_eq!((light_of(0), light_of(u64::MAX)), (0, 6));
        let empty = UniformLightSampler::new(&LightSet::default());
        assert!(empty.sample(CTX, SelectionU::new(0, 0.5)).is_none());
        assert_eq!(empty.pmf(CTX, 0), 0.0);
    }

    #[test]
    fn power_sampler_is_proportional_to_power_and_unbiased() {
        let scene = scene();
        let lights = LightSet::new(&scene);
        let sampler = PowerLightSampler::new(&scene, &lights);
        assert!(!sampler.is_uniform_fallback());
        // Powers by hand: area 0.5 k² × luminance(emission) × sides.
        let y_dim = luminance(Vec3::new(0.5, 1.0, 0.25));
        let four_pi = 4.0 * std::f32::consts::PI;
        let expected = [
            0.5 * y_dim,
            0.5 * 4.0 * 2.0 * 2.0,
            0.5 * 9.0 * y_dim,
            0.5 * 16.0 * y_dim,
            four_pi * 0.1,
            four_pi * 0.7152 * 0.02,
            0.0,
        ];
        let total: f32 = expected.iter().sum();
        assert_eq!(lights.len(), expected.len());
        for (light, &power) in expected.iter().enumerate() {
            let l = light as u32;
            let seen = lights.power(&scene, l);
            assert!(
                (seen - power).abs() < 1e-5 * total,
                "light {light}: power {power}, saw {seen}"
            );
            let pmf = sampler.pmf(CTX, l);
            assert!(
                (pmf - power / total).abs() < 1e-6,
                "light {light}: pmf expected {}, saw {pmf}",
                power / total
            );
        }
        assert_eq!(lights.powers(&scene).len(), lights.len());
        check_unbiased(&sampler, lights.len() as u32, 43);
    }

    #[test]
    fn power_sampler_falls_back_to_uniform_without_power() {
        let mut scene = scene();
        scene.lights.clear();
        for m in &mut scene.materials {
            m.emissive = Vec3::ZERO;
        }
        scene.lights.push(PunctualLight {
            name: "black".into(),
            kind: PunctualKind::Directional,
            intensity: Vec3::ZERO,
            position: Vec3::ZERO,
            direction: Vec3::NEG_Z,
            range: None,
        });
        scene.lights.push(scene.lights[0].clone());
        let lights = LightSet::new(&scene);
        assert_eq!(lights.len(), 2);
        let sampler = PowerLightSampler::new(&scene, &lights);
        assert!(sampler.is_uniform_fallback());
        assert_eq!(
            (
                sampler.pmf(CTX, 0),
                sampler.pmf(CTX, 1),
                sampler.pmf(CTX, 2)
            ),
            (0.5, 0.5, 0.0)
        );
        check_unbiased(&sampler, 2, 47);
    }

    #[test]
    fn kind_parses_and_builds() {
        assert_eq!("uniform".parse(), Ok(LightSamplerKind::Uniform));
        assert_eq!(" Power ".parse(), Ok(LightSamplerKind::Power));
        assert_eq!(
            "bvh".parse::<LightSamplerKind>(),
            Err(LightError::UnknownSampler("bvh".into()))
        );
        for kind in LightSamplerKind::ALL {
            assert_eq!(kind.to_string().parse(), Ok(kind));
        }
        let scene = scene();
        let lights = LightSet::new(&scene);
        let uniform = LightSamplerKind::Uniform.build(&scene, &lights);
        assert_eq!(uniform.pmf(CTX, 6), 1.0 / 7.0);
        let power = LightSamplerKind::Power.build(&scene, &lights);
        assert_eq!(power.pmf(CTX, 6), 0.0, "the black light has no power");
    }

    /// Bound on |z| of one aggregate frequency: two-sided significance 6.8e-6 per set.
    const Z_MAX: f64 = 4.5;

    /// z-score of `count` hits in `draws` draws of an event of probability `p`.
    fn z_score(count: u64, draws: u64, p: f64) -> f64 {
        let n = draws as f64;
        (count as f64 - n * p) / (n * p * (1.0 - p)).sqrt()
    }

    /// Chi-square of the uniform choice among 1 000 003 lights (20 expected draws per light)
    /// at [`SIGNIFICANCE`]; the single-float rule, which gives each light 16 or 17 of the 2^24
    /// values of an `f32` (−4.6 % and +1.3 %), must fail the same test.
    #[test]
    fn uniform_sampler_chi2_at_a_million_lights() {
        let count = 1_000_003u32;
        let sampler = UniformLightSampler { count };
        let draws = 20_000_003u64;
        let mut rng = Rng::new(0x5E1EC7, 0);
        let (mut new, mut old) = (vec![0.0f64; count as usize], vec![0.0f64; count as usize]);
        for _ in 0..draws {
            let s = sampler.sample(CTX, SelectionU::from_rng(&mut rng)).unwrap();
            new[s.light as usize] += 1.0;
            old[uniform_index_single_float(rng.next_f32(), count).unwrap() as usize] += 1.0;
        }
        let expected = vec![draws as f64 / count as f64; count as usize];
        if let Err(e) = chi2_test(&new, &expected).check(SIGNIFICANCE, 1) {
            panic!("uniform light choice among {count} lights: {e}");
        }
        let old_outcome = chi2_test(&old, &expected);
        assert!(
            old_outcome.check(SIGNIFICANCE, 1).is_err(),
            "the chi-square test should reject the single-float rule: χ² = {} with {} dof",
            old_outcome.statistic,
            old_outcome.dof
        );
    }

    /// With 2^24 + 3 lights every light can be chosen (the map from the 64 index bits is
    /// exhaustively checked in the alias module's tests), while the 2^24 values of an `f32`
    /// leave 3 lights, the last one among them, unreachable under the single-float rule.
    #[test]
    fn uniform_sampler_reaches_every_light_beyond_2_pow_24() {
        let count = (1u32 << 24) + 3;
        let sampler = UniformLightSampler { count };
        let light_of = |index| {
            sampler
                .sample(CTX, SelectionU::new(index, 0.0))
                .unwrap()
                .light
        };
        assert_eq!((light_of(0), light_of(u64::MAX)), (0, count - 1));
        let mut reached = vec![false; count as usize];
        for k in 0..1u32 << 24 {
            let u = k as f32 / 16_777_216.0;
            reached[uniform_index_single_float(u, count).unwrap() as usize] = true;
        }
        let missed: Vec<usize> = (0..count as usize).filter(|&i| !reached[i]).collect();
        assert_eq!(
            missed.len(),
            3,
            "lights the single-float rule misses: {missed:?}"
        );
        assert_eq!(missed.last(), Some(&(count as usize - 1)));
    }

    /// The power sampler over 2^20 lights with long-tailed (Lomax, α = 1.5) powers, through
    /// the [`LightSampler`] interface: the aggregate frequencies of the dim lights (scaled mass
    /// `n · pmf` below 0.05, which the single-float rule picks at least 1/16 of their bin, so
    /// above 1.25× their share) and of the bright ones (`n · pmf ≥ 16`) match their summed pmf
    /// within [`Z_MAX`]; the single-float rule on the same table is rejected.
    #[test]
    fn power_sampler_matches_pmf_at_2_pow_20_long_tailed_lights() {
        let n = 1usize << 20;
        let mut rng = Rng::new(0x9A7E, 0);
        let powers: Vec<f32> = (0..n)
            .map(|_| ((1.0 - rng.next_f64()).powf(-1.0 / 1.5) - 1.0) as f32)
            .collect();
        let sampler = PowerLightSampler {
            table: AliasTable::new(&powers),
            uniform: UniformLightSampler { count: n as u32 },
        };
        let table = sampler.table.as_ref().unwrap();
        // Class of each light: 0 dim, 1 bright, 2 neither.
        let class: Vec<u8> = (0..n)
            .map(|i| match sampler.pmf(CTX, i as u32) as f64 * n as f64 {
                s if s > 0.0 && s < 0.05 => 0,
                s if s >= 16.0 => 1,
                _ => 2,
            })
            .collect();
        let mut pmf = [0.0f64; 3];
        for (i, &c) in class.iter().enumerate() {
            pmf[c as usize] += sampler.pmf(CTX, i as u32) as f64;
        }
        let draws = 16_000_000u64;
        let (mut new, mut old) = ([0u64; 3], [0u64; 3]);
        for _ in 0..draws {
            let s = sampler.sample(CTX, SelectionU::from_rng(&mut rng)).unwrap();
            new[class[s.light as usize] as usize] += 1;
            old[class[table.sample_single_float(rng.next_f32()).unwrap().0] as usize] += 1;
        }
        let mut lines = Vec::new();
        let (mut new_ok, mut old_rejected) = (true, false);
        for (c, name) in ["dim (n·pmf < 0.05)", "bright (n·pmf ≥ 16)"]
            .iter()
            .enumerate()
        {
            let (z_new, z_old) = (
                z_score(new[c], draws, pmf[c]),
                z_score(old[c], draws, pmf[c]),
            );
            new_ok &= z_new.abs() < Z_MAX;
            old_rejected |= z_old.abs() >= Z_MAX;
            let rel = |k: u64| k as f64 / draws as f64 / pmf[c] - 1.0;
            lines.push(format!(
                "  {name}: pmf {:.4e}; two uniforms rel. error {:+.2e} z {z_new:+.2}; \
                 single float rel. error {:+.2e} z {z_old:+.2}",
                pmf[c],
                rel(new[c]),
                rel(old[c])
            ));
        }
        let report = lines.join("\n");
        println!("power sampler, {n} lights, {draws} draws:\n{report}");
        assert!(
            new_ok,
            "expected |z| < {Z_MAX} for the power sampler, saw\n{report}"
        );
        assert!(
            old_rejected,
            "the test should reject the single-float rule (|z| ≥ {Z_MAX}), saw\n{report}"
        );
    }
}
