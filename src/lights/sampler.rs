//! Light samplers (pbrt-v4's `LightSampler`): choose a light with a known probability mass.
//!
//! Each sampler pairs `sample(u)` with `pmf(light)`, so that ReSTIR can re-evaluate the source
//! density of a light sample it did not draw. The samplers are context-free (the mass does not
//! depend on the shading point); a context-aware sampler (a light BVH) would add methods taking
//! the receiver, with these as its context-free fallback.

use std::fmt;
use std::str::FromStr;

use crate::sampling::alias::AliasTable;
use crate::scene::Scene;

use super::{LightError, LightSet};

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
    /// Chooses a light from one uniform number `u` in [0, 1); `None` when there are no lights.
    fn sample(&self, u: f32) -> Option<SampledLight>;

    /// Probability mass with which [`Self::sample`] chooses `light` (0 for a light it never
    /// chooses or an index out of range).
    fn pmf(&self, light: u32) -> f32;
}

/// Index `⌊u·n⌋` of a uniform choice among `n > 0` (clamped so that `u` near 1 stays in range).
fn uniform_index(u: f32, n: u32) -> Option<u32> {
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
    fn sample(&self, u: f32) -> Option<SampledLight> {
        let light = uniform_index(u, self.count)?;
        Some(SampledLight {
            light,
            pmf: 1.0 / self.count as f32,
        })
    }

    fn pmf(&self, light: u32) -> f32 {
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
    fn sample(&self, u: f32) -> Option<SampledLight> {
        match &self.table {
            Some(table) => {
                let (light, pmf) = table.sample(u)?;
                Some(SampledLight {
                    light: light as u32,
                    pmf,
                })
            }
            None => self.uniform.sample(u),
        }
    }

    fn pmf(&self, light: u32) -> f32 {
        match &self.table {
            Some(table) => table.pmf(light as usize),
            None => self.uniform.pmf(light),
        }
    }
}

/// Which light sampler to build (the CLI's `--light-sampler`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum LightSamplerKind {
    /// [`UniformLightSampler`].
    Uniform,
    /// [`PowerLightSampler`] (the default).
    #[default]
    Power,
}

impl LightSamplerKind {
    /// Every kind, in the order the CLI lists them.
    pub const ALL: [LightSamplerKind; 2] = [LightSamplerKind::Uniform, LightSamplerKind::Power];

    /// The kind's name as parsed by [`FromStr`].
    pub fn name(self) -> &'static str {
        match self {
            LightSamplerKind::Uniform => "uniform",
            LightSamplerKind::Power => "power",
        }
    }

    /// Builds this sampler over `lights`, the light set of `scene`.
    pub fn build(self, scene: &Scene, lights: &LightSet) -> Box<dyn LightSampler> {
        match self {
            LightSamplerKind::Uniform => Box::new(UniformLightSampler::new(lights)),
            LightSamplerKind::Power => Box::new(PowerLightSampler::new(scene, lights)),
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

    /// Parses `uniform` or `power` (case-insensitive, surrounding spaces ignored).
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
    use crate::sampling::Rng;
    use crate::scene::{Instance, Mesh, PunctualKind, PunctualLight};
    use glam::{Affine3A, Vec3};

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
            let s = sampler.sample(rng.next_f32()).unwrap();
            assert!(s.light < light_count, "light {} out of range", s.light);
            assert!(s.pmf > 0.0);
            assert_eq!(s.pmf, sampler.pmf(s.light), "sample's pmf vs pmf()");
            sums[s.light as usize] += 1.0 / (s.pmf as f64 * n as f64);
        }
        for (light, &sum) in sums.iter().enumerate() {
            let p = sampler.pmf(light as u32) as f64;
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
        let total: f64 = (0..light_count).map(|l| sampler.pmf(l) as f64).sum();
        assert!((total - 1.0).abs() < 1e-5, "Σ pmf expected 1, saw {total}");
        assert_eq!(sampler.pmf(light_count), 0.0);
    }

    #[test]
    fn uniform_sampler_is_unbiased() {
        let scene = scene();
        let lights = LightSet::new(&scene);
        assert_eq!(lights.len(), 7);
        let sampler = UniformLightSampler::new(&lights);
        for l in 0..7 {
            assert_eq!(sampler.pmf(l), 1.0 / 7.0);
        }
        check_unbiased(&sampler, 7, 41);
        assert!(sampler.sample(f32::NAN).is_none());
        let empty = UniformLightSampler::new(&LightSet::default());
        assert!(empty.sample(0.5).is_none());
        assert_eq!(empty.pmf(0), 0.0);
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
            let pmf = sampler.pmf(l);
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
            (sampler.pmf(0), sampler.pmf(1), sampler.pmf(2)),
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
        assert_eq!(LightSamplerKind::default(), LightSamplerKind::Power);
        let scene = scene();
        let lights = LightSet::new(&scene);
        let uniform = LightSamplerKind::Uniform.build(&scene, &lights);
        assert_eq!(uniform.pmf(6), 1.0 / 7.0);
        let power = LightSamplerKind::Power.build(&scene, &lights);
        assert_eq!(power.pmf(6), 0.0, "the black light has no power");
    }
}
