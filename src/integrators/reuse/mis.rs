//! Bias correction: combining reservoirs from several domains into one at the canonical domain
//! (GRIS, Lin et al. 2022; docs/restir.md §5–§6), shared by temporal and spatial reuse and by
//! every [`Resampling`].
//!
//! Input i (0 is the canonical input, this pixel's own reservoir) has sample y_i, unbiased
//! contribution weight W_i, confidence c_i and domain q_i. Its resampling weight at the
//! canonical domain q is `w_i = m_i · T_q(shift_{i→q}(y_i)) · W_i · |J_{i→q}|`, the output has
//! `W = Σ w_i / T_q(y)` and confidence `Σ c_i`. T_j is the target of domain j: `p̂_{q_j}`, or
//! `p̂_{q_j} · V(q_j, ·)` when domain j is visibility-filtered ([`Resampling::filtered`]);
//! each visibility evaluation is one shadow ray, counted in [`MisCounters`]. Below,
//! `T̃_j(y_i) = T_j(shift_{i→j}(y_i)) · |J_{i→j}|` (with `T̃_i(y_i) = T_i(y_i)`), the target of
//! domain j at input i's sample in input i's measure.

use crate::sampling::Rng;

use super::{
    BiasCorrection, PixelReservoir, Resampling, ReuseParams, ShadingPicks, Shifted,
    MAX_SHADING_SAMPLES, MAX_SPATIAL_SAMPLES,
};

/// Most inputs one combination takes (the canonical one and up to [`MAX_SPATIAL_SAMPLES`]
/// neighbours).
pub const MAX_INPUTS: usize = MAX_SPATIAL_SAMPLES as usize + 1;

/// One reservoir to combine, with the domain it was built for.
pub struct ReuseInput<'a, R: Resampling> {
    /// The reservoir.
    pub reservoir: &'a PixelReservoir<R::Sample>,
    /// Its domain.
    pub domain: &'a R::Domain,
    /// Its confidence, possibly capped (temporal reuse).
    pub confidence: f32,
}

impl<R: Resampling> Clone for ReuseInput<'_, R> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<R: Resampling> Copy for ReuseInput<'_, R> {}

/// Rays traced while combining.
#[derive(Clone, Copy, Debug, Default)]
pub struct MisCounters {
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
    /// Every sample picked for shading counted once, however many times it was picked.
    PickedOnce,
}

/// Lazily evaluated targets `T̃_j(y_i)` of the inputs' samples at the inputs' domains.
struct Targets<'t, 'a, R: Resampling> {
    technique: &'t R,
    inputs: &'a [ReuseInput<'a, R>],
    /// Whether input j's domain's target includes visibility.
    filtered: [bool; MAX_INPUTS],
    cache: [[f32; MAX_INPUTS]; MAX_INPUTS],
    /// `T_0(shift_{i→0}(y_i))`, the target at the canonical domain of the samples as it
    /// receives them (without the Jacobian), where the shift exists.
    at_canonical: [Option<f32>; MAX_INPUTS],
    /// The last sample shifted into the canonical domain, `(i, shift_{i→0}(y_i))`: `combine`
    /// merges input i's right after evaluating `T̃_0(y_i)`, so one slot (rather than a copy of
    /// every input's sample) is all it needs.
    last_at_canonical: Option<(usize, R::Sample)>,
    counters: MisCounters,
}

impl<'t, 'a, R: Resampling> Targets<'t, 'a, R> {
    /// Nothing evaluated yet; visibility is included in the targets of the domains
    /// [`Resampling::filtered`] names (of none for the 1/M mode, whose weights read no target:
    /// `mode_filters` false).
    fn new(technique: &'t R, inputs: &'a [ReuseInput<'a, R>], mode_filters: bool) -> Self {
        let mut flags = [false; MAX_INPUTS];
        for (flag, input) in flags.iter_mut().zip(inputs) {
            *flag = mode_filters && technique.filtered(input.domain);
        }
        Targets {
            technique,
            inputs,
            filtered: flags,
            cache: [[-1.0; MAX_INPUTS]; MAX_INPUTS],
            at_canonical: [None; MAX_INPUTS],
            last_at_canonical: None,
            counters: MisCounters::default(),
        }
    }

    /// `T̃_j(y_i)`: the target of domain j at the sample of input i (0 without a sample).
    fn get(&mut self, j: usize, i: usize) -> f32 {
        let cached = self.cache[j][i];
        if cached >= 0.0 {
            return cached;
        }
        let inputs = self.inputs;
        let value = match &inputs[i].reservoir.reservoir.y {
            None => 0.0,
            Some(y) => self.evaluate(j, i, y),
        };
        self.cache[j][i] = value;
        value
    }

    fn evaluate(&mut self, j: usize, i: usize, y: &R::Sample) -> f32 {
        let input = &self.inputs[i];
        // T̃_i(y_i) = p̂_i(y_i) (the identity shift, Jacobian 1) is the target the reservoir
        // was finalized with; only an untested visibility still needs the shift's ray.
        if j == i && (!self.filtered[j] || input.reservoir.visible) {
            let p_hat = input.reservoir.reservoir.p_hat;
            if j == 0 {
                self.at_canonical[0] = Some(p_hat);
                self.last_at_canonical = Some((0, *y));
            }
            return p_hat;
        }
        let to = self.inputs[j].domain;
        let Some(shifted) = self.technique.shift(y, self.inputs[i].domain, to) else {
            return 0.0;
        };
        let target = self.visible_target(j, i, &shifted);
        if j == 0 {
            self.at_canonical[i] = Some(target);
            self.last_at_canonical = Some((i, shifted.sample));
        }
        let value = target * shifted.jacobian;
        if value.is_finite() {
            value
        } else {
            0.0
        }
    }

    /// `shift_{i→0}(y_i)`, once `T̃_0(y_i)` has been evaluated (from the slot its evaluation
    /// filled; shifted again should anything have been shifted into the canonical domain since).
    fn at_canonical_sample(&self, i: usize) -> Option<R::Sample> {
        match &self.last_at_canonical {
            Some((k, y)) if *k == i => Some(*y),
            _ => {
                let input = &self.inputs[i];
                let y = input.reservoir.reservoir.y.as_ref()?;
                if i == 0 {
                    return Some(*y);
                }
                let shifted = self
                    .technique
                    .shift(y, input.domain, self.inputs[0].domain)?;
                Some(shifted.sample)
            }
        }
    }

    /// T_j at the shifted sample: p̂_j, times visibility when domain j is filtered.
    fn visible_target(&mut self, j: usize, i: usize, shifted: &Shifted<R::Sample, R::Eval>) -> f32 {
        let p_hat = shifted.p_hat;
        if !self.filtered[j] || p_hat <= 0.0 {
            return p_hat;
        }
        if i == j && self.inputs[i].reservoir.visible {
            return p_hat;
        }
        self.counters.shadow_rays += 1;
        if self.technique.visible(self.inputs[j].domain, shifted) {
            p_hat
        } else {
            0.0
        }
    }
}

/// Combines `inputs` (index 0 canonical) at the canonical domain with the MIS weights of
/// `params.bias_correction`; the unbiased modes trace visibility inside the targets of the
/// domains [`Resampling::filtered`] names. Returns the combined reservoir, the rays traced and,
/// when `shading_samples` > 1, that many picks among the inputs for shading ([`ShadingPicks`],
/// `source` the input's index; none without).
pub fn combine<R: Resampling>(
    technique: &R,
    inputs: &[ReuseInput<'_, R>],
    params: &ReuseParams,
    shading_samples: u32,
    rng: &mut Rng,
) -> (PixelReservoir<R::Sample>, MisCounters, ShadingPicks) {
    debug_assert!(!inputs.is_empty() && inputs.len() <= MAX_INPUTS);
    let n = inputs.len().min(MAX_INPUTS);
    let inputs = &inputs[..n];
    let mode = params.bias_correction;
    let mut out = PixelReservoir::default();
    if !inputs.iter().any(|r| r.reservoir.is_usable()) {
        // Nothing to resample: the confidences add up, as below, and no sample is chosen.
        for input in inputs {
            out.reservoir.m += input.confidence;
        }
        return (out, MisCounters::default(), ShadingPicks::default());
    }
    // The 1/M mode never traces visibility: its target is the unshadowed p̂.
    let mut t = Targets::new(technique, inputs, mode != BiasCorrection::None);
    let c_total: f32 = inputs.iter().map(|r| r.confidence).sum();
    let mut selected = None;
    let mut weights = [0.0f32; MAX_INPUTS];
    for (i, input) in inputs.iter().enumerate() {
        let r = &input.reservoir.reservoir;
        let mut w = 0.0;
        if input.reservoir.is_usable() && c_total > 0.0 {
            let target_q = t.get(0, i);
            if target_q > 0.0 {
                let m = mis_weight(&mut t, i, mode, c_total);
                #[cfg(test)]
                let m = match params.fault {
                    MisFault::ScaleNeighbours(s) if i > 0 => m * s,
                    _ => m,
                };
                // w_i = m_i · T_q(shift(y_i)) · |J| · W_i (|J| is inside target_q).
                w = m * target_q * r.big_w;
            }
        }
        if w > 0.0 && w.is_finite() && t.at_canonical[i].is_some() {
            weights[i] = w;
        }
        let y = if w > 0.0 && t.at_canonical[i].is_some() {
            t.at_canonical_sample(i)
        } else {
            None
        };
        match y {
            Some(y) => {
                if out.reservoir.merge(y, w, input.confidence, rng.next_f32()) {
                    selected = Some(i);
                }
            }
            // Nothing to select: the input's confidence still counts, and the selection number
            // is drawn as for any input, so that every input consumes one.
            _ => {
                rng.next_f32();
                out.reservoir.m += input.confidence;
            }
        }
    }
    // The target at q of the selected sample shift_{i→q}(y_i) (W divides by T_q, not T̃_q).
    let target_y = selected.and_then(|i| t.at_canonical[i]).unwrap_or(0.0);
    out.reservoir.finalize(target_y);
    if out.reservoir.y.is_none() {
        out.reservoir.big_w = 0.0;
    }
    // Visibility from q of the selected sample is known when the target included it, or when
    // it is the canonical input's own (already tested) sample.
    out.visible = out.reservoir.big_w > 0.0
        && (t.filtered[0] || (selected == Some(0) && inputs[0].reservoir.visible));
    let mut picks = ShadingPicks::default();
    let mut overflow = false;
    if shading_samples > 1 {
        let w_sum = out.reservoir.w_sum;
        let n = shading_samples.min(MAX_SHADING_SAMPLES);
        systematic_picks(&weights[..inputs.len()], n, rng.next_f32(), |i, k| {
            #[cfg(test)]
            let k = if params.fault == MisFault::PickedOnce {
                1
            } else {
                k
            };
            let target = t.at_canonical[i].unwrap_or(0.0);
            let weight = k as f32 * w_sum / (n as f32 * target);
            if !(weight > 0.0 && weight.is_finite()) {
                // A weight that overflows: no picks, the reservoir's sample is shaded instead.
                overflow = true;
                return;
            }
            let j = picks.count as usize;
            picks.source[j] = i as u32;
            picks.weight[j] = weight;
            picks.visible[j] = t.filtered[0] || (i == 0 && inputs[0].reservoir.visible);
            picks.count += 1;
        });
    }
    if overflow {
        picks = ShadingPicks::default();
    }
    (out, t.counters, picks)
}

/// Systematic resampling (docs/restir.md §10): `n` picks among the entries of `weights` at the
/// positions `(u + j) / n` of their normalised running sum, so that entry i is picked
/// `n w_i / Σw` times on average (⌊·⌋ or ⌈·⌉ times). Calls `pick(i, k)` once for every entry
/// picked k > 0 times, in order; nothing when no weight is positive.
pub(crate) fn systematic_picks(weights: &[f32], n: u32, u: f32, mut pick: impl FnMut(usize, u32)) {
    let total: f64 = weights.iter().map(|&w| w.max(0.0) as f64).sum();
    if !(total > 0.0 && total.is_finite()) {
        return;
    }
    let u = (u as f64).clamp(0.0, 1.0 - f64::EPSILON);
    let last = weights.iter().rposition(|&w| w > 0.0).unwrap_or(0);
    let mut next = 0u32;
    let mut upper = 0.0f64;
    for (i, &w) in weights.iter().enumerate() {
        if w <= 0.0 {
            continue;
        }
        upper += w as f64 / total;
        let mut k = 0;
        // Entry i takes the positions below its upper end (the last positive one takes every
        // position left, which only rounding can leave).
        while next < n && (i == last || (u + next as f64) / (n as f64) < upper) {
            k += 1;
            next += 1;
        }
        if k > 0 {
            pick(i, k);
        }
    }
}

/// The MIS weight `m_i` of input `i` at its own sample, for `mode`.
fn mis_weight<R: Resampling>(
    t: &mut Targets<'_, '_, R>,
    i: usize,
    mode: BiasCorrection,
    c_total: f32,
) -> f32 {
    let inputs = t.inputs;
    match mode {
        BiasCorrection::None => inputs[i].confidence / c_total,
        BiasCorrection::Talbot => {
            // m_i = c_i T̃_i(y_i) / Σ_j c_j T̃_j(y_i)
            let own = inputs[i].confidence * t.get(i, i);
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
        BiasCorrection::Pairwise => pairwise_weight(t, i, inputs[0].confidence, c_total),
    }
}

/// Pairwise MIS (Bitterli 2022; docs/restir.md §6) with canonical input 0, `C = Σ c`:
/// `m_j = (c_j/C) · (C−c_c) T̃_j / ((C−c_c) T̃_j + c_c T̃_c)` for a neighbour j at y_j, and
/// `m_c = c_c/C + Σ_j (c_j/C) · c_c T̃_c / (c_c T̃_c + (C−c_c) T̃_j)` for the canonical at y_c.
fn pairwise_weight<R: Resampling>(
    t: &mut Targets<'_, '_, R>,
    i: usize,
    c_c: f32,
    c_total: f32,
) -> f32 {
    let n = t.inputs.len();
    let rest = c_total - c_c;
    if i == 0 {
        let tc = t.get(0, 0);
        let mut m = c_c / c_total;
        for j in 1..n {
            let c_j = t.inputs[j].confidence;
            let tj = t.get(j, 0);
            let d = c_c * tc + rest * tj;
            if d > 0.0 {
                m += (c_j / c_total) * c_c * tc / d;
            }
        }
        m
    } else {
        let c_i = t.inputs[i].confidence;
        let ti = t.get(i, i);
        let tc = t.get(0, i);
        let d = rest * ti + c_c * tc;
        if d > 0.0 {
            (c_i / c_total) * rest * ti / d
        } else {
            0.0
        }
    }
}

/// The MIS weight `m_i` each input gives its own sample, and whether that sample lies in the
/// input's support (`T̃_i(y_i) > 0`), for tests that check the weights of a sample that every
/// input holds (each input's `y_i` being the shift of one common sample into its domain).
#[cfg(test)]
pub(crate) fn weights_of_own_samples<R: Resampling>(
    technique: &R,
    inputs: &[ReuseInput<'_, R>],
    params: &ReuseParams,
) -> Vec<(f32, bool)> {
    let mut t = Targets::new(
        technique,
        inputs,
        params.bias_correction != BiasCorrection::None,
    );
    let c_total: f32 = inputs.iter().map(|r| r.confidence).sum();
    (0..inputs.len())
        .map(|i| {
            let in_support = t.get(i, i) > 0.0;
            (
                mis_weight(&mut t, i, params.bias_correction, c_total),
                in_support,
            )
        })
        .collect()
}

/// 1 to [`MAX_INPUTS`] domains drawn from `domains` with replacement, the first canonical (the
/// inputs of one unit-sum test case).
#[cfg(test)]
pub(crate) fn random_picks<'d, D>(domains: &'d [D], rng: &mut Rng) -> Vec<&'d D> {
    let k = 1 + rng.next_below(MAX_SPATIAL_SAMPLES + 1) as usize;
    (0..k)
        .map(|_| &domains[rng.next_below(domains.len() as u32) as usize])
        .collect()
}

/// A reservoir at `domain` holding `y` with contribution weight `big_w` and its own target as
/// [`Reservoir::finalize`](crate::sampling::reservoir::Reservoir::finalize) would have kept it
/// (for tests that build reservoirs by hand).
#[cfg(test)]
pub(crate) fn holding<R: Resampling>(
    technique: &R,
    y: R::Sample,
    domain: &R::Domain,
    big_w: f32,
) -> PixelReservoir<R::Sample> {
    let mut r = PixelReservoir::default();
    r.reservoir.y = Some(y);
    r.reservoir.big_w = big_w;
    r.reservoir.p_hat = technique.shift(&y, domain, domain).map_or(0.0, |s| s.p_hat);
    r
}

/// [`holding`] `y` at `at` with W = 1, its visibility from `at` known (as after visibility
/// reuse) in about half of the cases where the shift of `y` from `from` is visible there.
#[cfg(test)]
pub(crate) fn holding_half_seen<R: Resampling>(
    technique: &R,
    y: R::Sample,
    from: &R::Domain,
    at: &R::Domain,
    rng: &mut Rng,
) -> PixelReservoir<R::Sample> {
    let mut r = holding(technique, y, at, 1.0);
    let seen = technique
        .shift(&y, from, at)
        .is_some_and(|s| technique.visible(at, &s));
    r.visible = seen && rng.next_f32() < 0.5;
    r
}

/// Records in `tally` the weights of one test case: `reservoirs[i]` at `picked[i]`, each with a
/// random confidence (1, 3, 32 or 640).
#[cfg(test)]
pub(crate) fn record_case<R: Resampling>(
    technique: &R,
    picked: &[&R::Domain],
    reservoirs: &[PixelReservoir<R::Sample>],
    params: &ReuseParams,
    rng: &mut Rng,
    tally: &mut UnitSumTally,
) {
    let inputs: Vec<ReuseInput<'_, R>> = picked
        .iter()
        .zip(reservoirs)
        .map(|(&domain, reservoir)| ReuseInput {
            reservoir,
            domain,
            confidence: [1.0, 3.0, 32.0, 640.0][rng.next_below(4) as usize],
        })
        .collect();
    tally.record(&weights_of_own_samples(technique, &inputs, params));
}

/// How far from one the MIS weights of many test cases summed (see
/// [`weights_of_own_samples`]).
#[cfg(test)]
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct UnitSumTally {
    /// The largest |Σ m_i − 1| seen.
    pub worst: f32,
    /// Cases off by more than 1e-4.
    pub off: usize,
    /// Cases recorded.
    pub checked: usize,
}

#[cfg(test)]
impl UnitSumTally {
    /// Records one case: Σ m_i over the inputs whose support holds their sample.
    pub fn record(&mut self, weights: &[(f32, bool)]) {
        let sum: f32 = weights.iter().filter(|w| w.1).map(|w| w.0).sum();
        let error = (sum - 1.0).abs();
        self.worst = self.worst.max(error);
        self.off += usize::from(error > 1e-4);
        self.checked += 1;
    }
}

#[cfg(test)]
mod tests {
    //! The MIS weights of reuse sum to one over the inputs whose domain can produce a sample
    //! (GRIS's condition for unbiasedness, docs/restir.md §6), for random domains, confidences,
    //! supports, visibilities and shifts with non-trivial Jacobians; 1/M does not (the negative
    //! control that shows the check can fail). Consistent Jacobians cancel in those sums, so
    //! `shifted_reuse_with_jacobians_is_unbiased` checks the whole combination end to end, where
    //! leaving |J| out is caught.

    use super::*;
    use crate::integrators::reuse::Shifted;

    /// A 1D stand-in for a domain: samples are positions on a line, the shift between domains
    /// is affine (`z = a_j + s_j (y − a_i) / s_i`, Jacobian `s_j / s_i`, so shifts compose),
    /// the target is a bump of finite support, and a wall hides everything beyond `wall`.
    #[derive(Clone, Copy, Debug)]
    struct Line {
        a: f32,
        s: f32,
        centre: f32,
        width: f32,
        wall: f32,
    }

    impl Line {
        fn target(&self, z: f32) -> f32 {
            let u = (z - self.centre) / self.width;
            (1.0 - u * u).max(0.0)
        }
    }

    struct Affine {
        /// The negative control of the end-to-end test: report |J| = 1 for every shift.
        drop_jacobian: bool,
        /// Every domain's target includes visibility.
        filtered: bool,
    }

    const AFFINE: Affine = Affine {
        drop_jacobian: false,
        filtered: false,
    };

    impl Resampling for Affine {
        type Sample = f32;
        type Domain = Line;
        type Eval = ();
        const TEMPORAL_STREAM: u64 = 0;
        const SPATIAL_STREAM: u64 = 1;

        fn shift(&self, y: &f32, from: &Line, to: &Line) -> Option<Shifted<f32, ()>> {
            let z = to.a + to.s * (y - from.a) / from.s;
            let p_hat = to.target(z);
            (p_hat > 0.0).then_some(Shifted {
                sample: z,
                p_hat,
                jacobian: if self.drop_jacobian {
                    1.0
                } else {
                    (to.s / from.s).abs()
                },
                eval: (),
            })
        }

        fn visible(&self, at: &Line, shifted: &Shifted<f32, ()>) -> bool {
            shifted.sample < at.wall
        }

        fn filtered(&self, _: &Line) -> bool {
            self.filtered
        }
    }

    /// `(worst |Σ m_i − 1|, cases where the sum was off by more than 1e-4, cases checked)`.
    fn check(mode: BiasCorrection, filtered: bool) -> (f32, usize, usize) {
        let technique = Affine { filtered, ..AFFINE };
        let mut rng = Rng::new(2022, 6);
        let mut tally = UnitSumTally::default();
        for _ in 0..20_000 {
            let k = 1 + rng.next_below(MAX_INPUTS as u32) as usize;
            let domains: Vec<Line> = (0..k)
                .map(|_| Line {
                    a: rng.next_f32() * 4.0 - 2.0,
                    s: 0.25 + 3.0 * rng.next_f32(),
                    centre: rng.next_f32() * 2.0 - 1.0,
                    width: 0.2 + 2.0 * rng.next_f32(),
                    wall: rng.next_f32() * 4.0 - 1.0,
                })
                .collect();
            // A sample the canonical domain can produce, shifted into every domain.
            let d0 = domains[0];
            let y0 = d0.centre + d0.width * (2.0 * rng.next_f32() - 1.0) * 0.999;
            let visible0 = y0 < d0.wall;
            if filtered && !visible0 {
                continue;
            }
            let reservoirs: Vec<PixelReservoir<f32>> = domains
                .iter()
                .map(|d| {
                    let y = d.a + d.s * (y0 - d0.a) / d0.s;
                    let mut r = holding(&technique, y, d, 1.0);
                    // Some inputs know their sample's visibility, as after visibility reuse.
                    r.visible = y < d.wall && rng.next_f32() < 0.5;
                    r
                })
                .collect();
            let inputs: Vec<ReuseInput<'_, Affine>> = (0..k)
                .map(|i| ReuseInput {
                    reservoir: &reservoirs[i],
                    domain: &domains[i],
                    confidence: [1.0, 4.0, 32.0, 160.0][rng.next_below(4) as usize],
                })
                .collect();
            tally.record(&weights_of_own_samples(
                &technique,
                &inputs,
                &ReuseParams::for_weights(mode),
            ));
        }
        (tally.worst, tally.off, tally.checked)
    }

    #[test]
    fn unbiased_weights_sum_to_one_over_the_supporting_domains() {
        for mode in [BiasCorrection::Talbot, BiasCorrection::Pairwise] {
            for filtered in [false, true] {
                let (worst, off, checked) = check(mode, filtered);
                assert!(checked > 5_000, "{mode}: only {checked} cases");
                assert!(
                    off == 0,
                    "{mode}, visibility-filtered {filtered}: Σ m_i ≠ 1 in {off} of {checked} \
                     cases (worst |Σ m_i − 1| = {worst:.2e}), expected 1 within 1e-4"
                );
            }
        }
    }

    #[test]
    fn confidence_weights_do_not_sum_to_one_where_supports_differ() {
        // The negative control: 1/M gives weight to inputs that cannot produce the sample.
        let (worst, off, checked) = check(BiasCorrection::None, false);
        assert!(
            off > checked / 10 && worst > 0.1,
            "1/M: expected Σ m_i ≠ 1 in many cases, got {off} of {checked} (worst {worst:.2e})"
        );
    }

    /// The combined reservoir's estimate `T_0(Y) · W` of `∫ T_0` at the canonical domain, from
    /// five inputs each holding one sample drawn uniformly over its own domain's support
    /// (`W_i = 1 / p_i`), in the domains' different coordinates: `(relative error, z, relative
    /// standard error)` over 400 000 combinations.
    fn combined_estimate(technique: &Affine, mode: BiasCorrection) -> (f64, f64, f64) {
        let line = |a: f32, s: f32, centre: f32, width: f32| Line {
            a,
            s,
            centre,
            width,
            wall: f32::INFINITY,
        };
        let domains = [
            line(0.0, 1.0, 0.0, 1.0),
            line(0.3, 2.0, 0.9, 1.5),
            line(-0.5, 0.5, -0.7, 0.3),
            line(1.0, 1.5, 1.2, 1.0),
            line(0.0, 0.8, -0.4, 0.9),
        ];
        let confidences = [1.0, 2.0, 1.0, 3.0, 1.0];
        let exact = 4.0 / 3.0 * domains[0].width as f64;
        let mut rng = Rng::new(2005, 3);
        let (mut sum, mut sum_sq, n) = (0.0f64, 0.0f64, 400_000);
        for _ in 0..n {
            let reservoirs: Vec<PixelReservoir<f32>> = domains
                .iter()
                .map(|d| {
                    let y = d.centre + d.width * (2.0 * rng.next_f32() - 1.0);
                    holding(technique, y, d, 2.0 * d.width)
                })
                .collect();
            let inputs: Vec<ReuseInput<'_, Affine>> = (0..domains.len())
                .map(|i| ReuseInput {
                    reservoir: &reservoirs[i],
                    domain: &domains[i],
                    confidence: confidences[i],
                })
                .collect();
            let (out, _, _) = combine(
                technique,
                &inputs,
                &ReuseParams::for_weights(mode),
                1,
                &mut rng,
            );
            let f = out
                .reservoir
                .y
                .map_or(0.0, |z| (domains[0].target(z) * out.reservoir.big_w) as f64);
            sum += f;
            sum_sq += f * f;
        }
        let mean = sum / n as f64;
        let se = ((sum_sq / n as f64 - mean * mean) / (n - 1) as f64).sqrt();
        ((mean - exact) / exact, (mean - exact) / se, se / exact)
    }

    #[test]
    fn shifted_reuse_with_jacobians_is_unbiased() {
        // End to end through `combine`: resampling weights m_i · T_0(shift(y_i)) · |J| · W_i and
        // W = Σ w / T_0(Y) estimate ∫ T_0 without bias for shifts with |J| ≠ 1 (two-sided
        // z-test, |z| < 4.5, α ≈ 7e-6 per mode); leaving the Jacobian out is caught.
        for mode in [BiasCorrection::Talbot, BiasCorrection::Pairwise] {
            let (rel, z, rel_se) = combined_estimate(&AFFINE, mode);
            println!(
                "{mode}: {:+.3}% (z = {z:.2}, relative SE {rel_se:.2e})",
                100.0 * rel
            );
            assert!(
                rel_se < 0.0022,
                "{mode}: relative standard error {rel_se:.2e}, too noisy to see a 1% bias"
            );
            assert!(
                z.abs() < 4.5,
                "{mode}: E[T(Y) W] off by {:+.3}% (z = {z:.2}), expected the exact integral",
                100.0 * rel
            );
            let wrong = Affine {
                drop_jacobian: true,
                ..AFFINE
            };
            let (rel, z, _) = combined_estimate(&wrong, mode);
            println!("{mode}, |J| = 1: {:+.3}% (z = {z:.2})", 100.0 * rel);
            assert!(
                z.abs() > 4.5 && rel.abs() > 0.01,
                "{mode} without the Jacobian: off by only {:+.3}% (z = {z:.2}), not caught",
                100.0 * rel
            );
        }
    }

    /// Systematic resampling picks entry i `n w_i / Σw` times on average over the coin (the
    /// mean taken exactly over a fine grid of coins), ⌊·⌋ or ⌈·⌉ times for every coin, `n` picks
    /// in all; zero weights are never picked. Random weight vectors with zeros and dominant
    /// entries.
    #[test]
    fn systematic_picks_have_the_expected_multiplicities() {
        let mut rng = Rng::for_key(5, &[17]);
        const COINS: usize = 20_000;
        for case in 0..200 {
            let len = 1 + rng.next_below(MAX_INPUTS as u32) as usize;
            let weights: Vec<f32> = (0..len)
                .map(|_| match rng.next_below(4) {
                    0 => 0.0,
                    1 => 50.0 * rng.next_f32(),
                    _ => rng.next_f32(),
                })
                .collect();
            let total: f64 = weights.iter().map(|&w| w as f64).sum();
            let n = 1 + rng.next_below(MAX_SHADING_SAMPLES);
            let mut mean = vec![0.0f64; len];
            for c in 0..COINS {
                let u = (c as f32 + 0.5) / COINS as f32;
                let mut picked = 0;
                systematic_picks(&weights, n, u, |i, k| {
                    let expected = n as f64 * weights[i] as f64 / total;
                    assert!(
                        (k as f64) >= expected.floor() - 1e-6
                            && (k as f64) <= expected.ceil() + 1e-6,
                        "case {case}: entry {i} picked {k} times, expected {expected}"
                    );
                    mean[i] += k as f64 / COINS as f64;
                    picked += k;
                });
                if total > 0.0 {
                    assert_eq!(picked, n, "case {case}: {picked} picks of {n}");
                }
            }
            for (i, &m) in mean.iter().enumerate() {
                let expected = if total > 0.0 {
                    n as f64 * weights[i] as f64 / total
                } else {
                    0.0
                };
                assert!(
                    (m - expected).abs() < 2e-3,
                    "case {case}: entry {i} of {weights:?} picked {m} times on average, expected {expected}"
                );
            }
        }
    }
}
