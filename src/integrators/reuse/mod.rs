//! The reuse machinery of ReSTIR, generic over what is resampled (docs/restir.md §5–§8): the
//! per-pixel reservoir, the ping-pong frame buffers, temporal and spatial reuse and the MIS
//! combination of reservoirs from several domains (`none`, `talbot`, `pairwise`).
//!
//! A ReSTIR variant supplies a [`Resampling`]: its sample type, its shading domain, the shift
//! of a sample from one domain to another with the shift's Jacobian determinant, the target
//! function at the shifted sample and a visibility test. ReSTIR DI's shift is the identity
//! (`restir_di::shift`); a path-space variant (ReSTIR GI's reconnection shift) plugs in the same
//! way. Nothing here knows about lights or BSDFs.
//!
//! - [`frame`]: the current and previous iteration's G-buffer, domains and reservoirs (one
//!   ping-pong pair), and the view of them the reuse passes read.
//! - [`temporal`]: stage 4, the previous iteration's reservoir at the reprojected pixel.
//! - [`spatial`]: stage 5, neighbours in a disk, ping-pong passes.
//! - [`mis`]: combining inputs at the canonical domain under a [`BiasCorrection`].

pub mod frame;
pub mod mis;
pub mod spatial;
pub mod temporal;

use std::fmt;
use std::str::FromStr;

use crate::sampling::reservoir::Reservoir;

/// Most spatial neighbours one pass may take (per-pixel state is on the stack).
pub const MAX_SPATIAL_SAMPLES: u32 = 16;

/// How reservoirs from other domains are weighted (docs/restir.md §6).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum BiasCorrection {
    /// `m_i = c_i / Σ c_j` (the paper's 1/M): cheap, biased where domains differ.
    None,
    /// Generalised balance heuristic `m_i = c_i T_i / Σ_j c_j T_j`: unbiased, O(k²).
    Talbot,
    /// Pairwise MIS with the canonical sample (Bitterli 2022): unbiased, O(k). The default.
    #[default]
    Pairwise,
}

/// A bias-correction name that is not `none`, `talbot` or `pairwise`.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[error("unknown bias correction '{0}' (expected 'none', 'talbot' or 'pairwise')")]
pub struct UnknownBiasCorrection(pub String);

impl BiasCorrection {
    /// Every mode, in the order the CLI lists them.
    pub const ALL: [BiasCorrection; 3] = [
        BiasCorrection::None,
        BiasCorrection::Talbot,
        BiasCorrection::Pairwise,
    ];

    /// The name parsed by [`FromStr`].
    pub fn name(self) -> &'static str {
        match self {
            BiasCorrection::None => "none",
            BiasCorrection::Talbot => "talbot",
            BiasCorrection::Pairwise => "pairwise",
        }
    }
}

impl fmt::Display for BiasCorrection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for BiasCorrection {
    type Err = UnknownBiasCorrection;

    /// Parses `none`, `talbot` or `pairwise` (case-insensitive, surrounding spaces ignored).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        BiasCorrection::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(t))
            .ok_or_else(|| UnknownBiasCorrection(s.to_string()))
    }
}

/// The settings of the reuse passes, as a ReSTIR variant's settings give them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReuseParams {
    /// Reuse the previous iteration's reservoirs.
    pub temporal: bool,
    /// Cap of the history's confidence, in multiples of the current one.
    pub m_cap: f32,
    /// Spatial neighbours per pass (at most [`MAX_SPATIAL_SAMPLES`]).
    pub spatial_samples: u32,
    /// Spatial passes (ping-pong).
    pub spatial_passes: u32,
    /// Radius of the neighbour disk in pixels.
    pub radius: f32,
    /// Smallest cosine between a neighbour's shading normal and this pixel's.
    pub normal_threshold: f32,
    /// Largest relative depth difference of a neighbour.
    pub depth_threshold: f32,
    /// MIS weights of reuse.
    pub bias_correction: BiasCorrection,
    /// Samples the last spatial pass hands to shading per pixel ([`ShadingPicks`]); 1 shades
    /// the reservoir's sample alone.
    pub shading_samples: u32,
    /// A test-only corruption of the MIS weights (the negative control of the unbiasedness
    /// tests).
    #[cfg(test)]
    pub(crate) fault: mis::MisFault,
}

impl ReuseParams {
    /// Whether the last spatial pass hands more than its reservoir's sample to shading: spatial
    /// reuse runs and `shading_samples` > 1 (without spatial reuse there is nothing to pick).
    pub fn picks_for_shading(&self) -> bool {
        self.spatial_samples > 0 && self.spatial_passes > 0 && self.shading_samples > 1
    }

    /// Checks the ranges of the settings (a message naming the bad one).
    pub fn validate(&self) -> Result<(), String> {
        if self.spatial_samples > MAX_SPATIAL_SAMPLES {
            return Err(format!(
                "spatial samples {} exceed the maximum {MAX_SPATIAL_SAMPLES}",
                self.spatial_samples
            ));
        }
        if !(self.m_cap > 0.0 && self.m_cap.is_finite()) {
            return Err(format!("m_cap {} must be positive", self.m_cap));
        }
        if !(self.radius >= 0.0 && self.radius.is_finite()) {
            return Err(format!("radius {} must be non-negative", self.radius));
        }
        if !(-1.0..=1.0).contains(&self.normal_threshold) {
            return Err(format!(
                "normal threshold {} outside [-1, 1]",
                self.normal_threshold
            ));
        }
        if self.depth_threshold < 0.0 || self.depth_threshold.is_nan() {
            return Err(format!(
                "depth threshold {} is negative",
                self.depth_threshold
            ));
        }
        if !(1..=MAX_SHADING_SAMPLES).contains(&self.shading_samples) {
            return Err(format!(
                "shading samples {} outside 1..={MAX_SHADING_SAMPLES}",
                self.shading_samples
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
impl ReuseParams {
    /// Settings for tests of the MIS weights alone (the pass settings are unused there).
    pub(crate) fn for_weights(bias_correction: BiasCorrection) -> Self {
        ReuseParams {
            temporal: true,
            m_cap: 20.0,
            spatial_samples: 5,
            spatial_passes: 1,
            radius: 1.0,
            normal_threshold: 0.9,
            depth_threshold: 0.1,
            bias_correction,
            shading_samples: 1,
            fault: mis::MisFault::None,
        }
    }
}

/// One pixel's reservoir and whether its sample is known to be visible from the pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelReservoir<S> {
    /// The reservoir.
    pub reservoir: Reservoir<S>,
    /// True when the sample has been found unoccluded from this pixel's shading point.
    pub visible: bool,
}

impl<S> Default for PixelReservoir<S> {
    fn default() -> Self {
        PixelReservoir {
            reservoir: Reservoir::new(),
            visible: false,
        }
    }
}

impl<S: Copy> PixelReservoir<S> {
    /// The selected sample.
    pub fn sample(&self) -> Option<S> {
        self.reservoir.y
    }

    /// True when the reservoir holds a sample of positive unbiased contribution weight W.
    pub fn is_usable(&self) -> bool {
        self.reservoir.y.is_some() && self.reservoir.big_w > 0.0
    }
}

/// Most samples one combination hands to shading ([`ReuseParams::shading_samples`]).
pub const MAX_SHADING_SAMPLES: u32 = 4;

/// The samples a pixel's last combination hands to shading besides its reservoir (docs/restir.md
/// §10): `count` picks among the combination's inputs by systematic resampling of their
/// resampling weights `w_i`, pick j with the weight `k_j · Σw / (n · T_q(y_j))` (input picked
/// `k_j` times of `n`), so that `Σ_j weight_j · f_q(y_j)` is an unbiased estimate of the
/// integral whatever the picks (§10 gives the argument). `count == 0`: shade the reservoir.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ShadingPicks {
    /// How many entries are used.
    pub count: u8,
    /// Where each picked sample is: the pixel whose reservoir in the last pass's input holds
    /// it. Both shifts keep the sample itself (DI's light point, GI's sample point), so shading
    /// evaluates that sample's integrand at this pixel's domain.
    pub source: [u32; MAX_SHADING_SAMPLES as usize],
    /// Its weight, `k_j · Σw / (n · T_q(y_j))`.
    pub weight: [f32; MAX_SHADING_SAMPLES as usize],
    /// Whether its visibility from this pixel is already known (the combination's target
    /// included it, or it is this pixel's own tested sample).
    pub visible: [bool; MAX_SHADING_SAMPLES as usize],
}

impl ShadingPicks {
    /// The picked samples with their weights and whether their visibility is known, read from
    /// `sources` (the last pass's input reservoirs; picks whose reservoir holds no sample are
    /// skipped).
    pub fn samples<'a, S: Copy>(
        &'a self,
        sources: &'a [PixelReservoir<S>],
    ) -> impl Iterator<Item = (S, f32, bool)> + 'a {
        (0..self.count as usize).filter_map(move |j| {
            let y = sources[self.source[j] as usize].sample()?;
            Some((y, self.weight[j], self.visible[j]))
        })
    }
}

/// A sample shifted into a domain: `shift_{i→j}(y_i)` with its target and Jacobian.
#[derive(Clone, Copy, Debug)]
pub struct Shifted<S, E> {
    /// The shifted sample, as the receiving domain would store it.
    pub sample: S,
    /// The target `p̂_j` at the shifted sample (unshadowed, ≥ 0).
    pub p_hat: f32,
    /// `|∂ shift / ∂ y|`, the Jacobian determinant of the shift in the sample's measure
    /// (1 for the identity shift).
    pub jacobian: f32,
    /// What the visibility test of the shifted sample needs (a direction and distance).
    pub eval: E,
}

/// What a ReSTIR variant supplies to the generic reuse passes (docs/restir.md §5).
pub trait Resampling: Sync {
    /// The reservoir's sample (for DI a light point).
    type Sample: Copy + Send + Sync;
    /// A pixel's shading domain (its primary hit, material resolved).
    type Domain: Send + Sync;
    /// What a target evaluation leaves for [`Self::visible`].
    type Eval: Copy;
    /// Random-stream tag of temporal reuse (distinct per variant and from every other stage).
    const TEMPORAL_STREAM: u64;
    /// Random-stream tag of spatial reuse.
    const SPATIAL_STREAM: u64;

    /// `shift_{from→to}(y)` with its target at `to`; `None` where the shift fails or the target
    /// is zero. Shifting into the sample's own domain must be the identity with Jacobian 1.
    fn shift(
        &self,
        y: &Self::Sample,
        from: &Self::Domain,
        to: &Self::Domain,
    ) -> Option<Shifted<Self::Sample, Self::Eval>>;

    /// Whether the shifted sample is unoccluded from `at` (one shadow ray).
    fn visible(&self, at: &Self::Domain, shifted: &Shifted<Self::Sample, Self::Eval>) -> bool;

    /// Whether `domain`'s support is visibility-filtered (its target is `p̂ · V`): the unbiased
    /// modes then include visibility in its target (docs/restir.md §6, "ray-traced" bias
    /// correction).
    fn filtered(&self, domain: &Self::Domain) -> bool;
}
