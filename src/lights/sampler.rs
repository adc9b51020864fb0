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
