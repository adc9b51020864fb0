//! Bias correction: combining reservoirs from several domains into one at the canonical domain
//! (GRIS, Lin et al. 2022; course notes §6–7), shared by temporal and spatial reuse.
//!
//! Input i (0 is the canonical input, this pixel's own reservoir) has sample y_i, contribution
//! weight W_i, confidence c_i and domain q_i. Its resampling weight at q is
//! `w_i = m_i(y_i) · T_q(y_i) · W_i` (the DI shift is the identity, |J| = 1), the output has
//! `W = Σ w_i / T_q(y)` and confidence `Σ c_i`. T_j is the target of domain j: `p̂_{q_j}`, or
//! `p̂_{q_j} · V(q_j, ·)` when the domains are visibility-filtered (see the module docs of
//! [`super`]); each visibility evaluation is one shadow ray, counted in [`MisCounters`].

use crate::lights::LightPoint;
use crate::sampling::Rng;
use crate::world::World;

use super::domain::Domain;
use super::{BiasCorrection, PixelReservoir};

/// Most inputs one combination takes (the canonical one and up to [`super::MAX_SPATIAL_SAMPLES`]
/// neighbours).
pub(crate) const MAX_INPUTS: usize = super::MAX_SPATIAL_SAMPLES as usize + 1;

/// One reservoir to combine, with the domain it was built for.
#[derive(Clone, Copy)]
pub(crate) struct ReuseInput<'a> {
    /// The reservoir.
    pub reservoir: &'a PixelReservoir,
    /// Its domain.
    pub domain: &'a Domain,
    /// Its confidence, possibly capped (temporal reuse).
    pub confidence: f32,
}

/// Rays traced while combining.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct MisCounters {
    /// Shadow rays traced to evaluate visibility inside MIS weights and targets.
    pub shadow_rays: u64,
}

/// A test-only corruption of the MIS weights, to show that the unbiasedness tests can fail.
#[cfg(test)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum MisFault {
    /// Correct weights.
    None,
    /// Every neighbour's weight scaled by this factor, so weights no longer sum to one.
    ScaleNeighbours(f32),
}

/// Lazily evaluated targets T_j(y_i) of the inputs' samples at the inputs' domains.
struct Targets<'w, 'a> {
    world: &'w World,
    inputs: &'a [ReuseInput<'a>],
    filtered: bool,
    cache: [[f32; MAX_INPUTS]; MAX_INPUTS],
    counters: MisCounters,
}

impl Targets<'_, '_> {
    /// T_j(y_i): the target of domain j at the sample of input i (0 without a sample).
    fn get(&mut self, j: usize, i: usize) -> f32 {
        let cached = self.cache[j][i];
        if cached >= 0.0 {
            return cached;
        }
        let value = match self.inputs[i].reservoir.sample() {
            None => 0.0,
            Some(y) => self.evaluate(j, i, &y),
        };
        self.cache[j][i] = value;
        value
    }

    fn evaluate(&mut self, j: usize, i: usize, y: &LightPoint) -> f32 {
        let domain = self.inputs[j].domain;
        let emission = self.inputs[i].reservoir.emission.as_ref();
        let Some(c) = domain.contribution_of(self.world, y, emission) else {
            return 0.0;
        };
        let p_hat = super::domain::target_of(c.f);
        if !self.filtered || p_hat <= 0.0 {
            return p_hat;
        }
        if i == j && self.inputs[i].reservoir.visible {
            return p_hat;
        }
        self.counters.shadow_rays += 1;
        if domain.visible(self.world, y, &c) {
            p_hat
        } else {
            0.0
        }
    }
}

/// Combines `inputs` (index 0 canonical) at the canonical domain with the `mode`'s MIS weights;
/// `filtered` says the domains' supports are visibility-filtered (the unbiased modes then trace
/// visibility inside their weights). Returns the combined reservoir and the rays traced.
pub(crate) fn combine(
    world: &World,
    inputs: &[ReuseInput<'_>],
    mode: BiasCorrection,
    filtered: bool,
    rng: &mut Rng,
    #[cfg(test)] fault: MisFault,
) -> (PixelReservoir, MisCounters) {
    debug_assert!(!inputs.is_empty() && inputs.len() <= MAX_INPUTS);
    let n = inputs.len().min(MAX_INPUTS);
    let inputs = &inputs[..n];
    // The 1/M mode never traces visibility: its target is the unshadowed p̂.
    let filtered = filtered && mode != BiasCorrection::None;
    let mut t = Targets {
        world,
        inputs,
        filtered,
        cache: [[-1.0; MAX_INPUTS]; MAX_INPUTS],
        counters: MisCounters::default(),
    };
    let total_c: f32 = inputs.iter().map(|r| r.confidence).sum();
    let c_c = inputs[0].confidence;
    let mut out = PixelReservoir::default();
    let mut selected = None;
    for i in 0..n {
        let input = &inputs[i];
        let r = &input.reservoir.reservoir;
        let usable = r.y.is_some() && r.w > 0.0;
        let mut w = 0.0;
        if usable && total_c > 0.0 {
            let target_q = t.get(0, i);
            if target_q > 0.0 {
                let m = match mode {
                    BiasCorrection::None => input.confidence / total_c,
                    BiasCorrection::Talbot => {
                        let own = input.confidence * t.get(i, i);
                        let mut denominator = 0.0;
                        for (j, other) in inputs.iter().enumerate() {
                            denominator += other.confidence * t.get(j, i);
                        }
                        if denominator > 0.0 {
                            own / denominator
                        } else {
                            0.0
                        }
                    }
                    BiasCorrection::Pairwise => pairwise_weight(&mut t, i, c_c, total_c),
                };
                #[cfg(test)]
                let m = match fault {
                    MisFault::ScaleNeighbours(s) if i > 0 => m * s,
                    _ => m,
                };
                w = m * target_q * r.w;
            }
        }
        if out
            .reservoir
            .merge(input_sample(input), w, input.confidence, rng.next_f32())
        {
            selected = Some(i);
        }
    }
    // The selected sample's target at q; the reservoir holds y_i of input `selected`.
    let target_y = selected.map_or(0.0, |i| t.get(0, i));
    out.reservoir.finalize(target_y);
    if out.reservoir.y.is_none() {
        out.reservoir.w = 0.0;
    }
    // Visibility from q of the selected sample is known when the target included it, or when
    // it is the canonical input's own (already tested) sample.
    out.visible =
        out.reservoir.w > 0.0 && (filtered || (selected == Some(0) && inputs[0].reservoir.visible));
    out.emission = selected.and_then(|i| inputs[i].reservoir.emission);
    (out, t.counters)
}

/// The sample an input offers (a placeholder point for an empty input, whose weight is 0 so it
/// is never selected).
fn input_sample(input: &ReuseInput<'_>) -> LightPoint {
    input.reservoir.reservoir.y.unwrap_or(LightPoint {
        light: u32::MAX,
        bary: glam::Vec2::ZERO,
        p: glam::Vec3::ZERO,
        n: glam::Vec3::ZERO,
    })
}

/// Pairwise MIS (Bitterli 2022; RESTIR.md) with canonical input 0, `C = Σ c`:
/// `m_j = (c_j/C) · (C−c_c) T_j / ((C−c_c) T_j + c_c T_c)` for a neighbour j at y_j, and
/// `m_c = c_c/C + Σ_j (c_j/C) · c_c T_c / (c_c T_c + (C−c_c) T_j)` for the canonical at y_c.
fn pairwise_weight(t: &mut Targets<'_, '_>, i: usize, c_c: f32, total_c: f32) -> f32 {
    let n = t.inputs.len();
    let rest = total_c - c_c;
    if i == 0 {
        let tc = t.get(0, 0);
        let mut m = c_c / total_c;
        for j in 1..n {
            let c_j = t.inputs[j].confidence;
            let tj = t.get(j, 0);
            let d = c_c * tc + rest * tj;
            if d > 0.0 {
                m += (c_j / total_c) * c_c * tc / d;
            }
        }
        m
    } else {
        let c_i = t.inputs[i].confidence;
        let ti = t.get(i, i);
        let tc = t.get(0, i);
        let d = rest * ti + c_c * tc;
        if d > 0.0 {
            (c_i / total_c) * rest * ti / d
        } else {
            0.0
        }
    }
}
