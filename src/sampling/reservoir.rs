//! The weighted reservoir of resampled importance sampling (Talbot et al. 2005) as streamed by
//! ReSTIR (Bitterli et al. 2020, Alg. 2), in the generalized-RIS vocabulary of Lin et al. 2022.
//!
//! A reservoir holds the selected sample `y`, the running sum of resampling weights `w_sum`, the
//! confidence `m` (the paper's M, the "c" of GRIS: how many candidates the reservoir stands for)
//! and the unbiased contribution weight `W` of `y`. The resampling weights fed to
//! [`Reservoir::update`] carry their MIS weight already (for plain RIS with M candidates,
//! `w_i = (1/M) · p̂(x_i) / p_src(x_i)`, RIS eq. (1) of the course notes; for reuse,
//! `w_i = m_i(y_i) · p̂(y_i) · W_i · |J_i|`), so [`Reservoir::finalize`] is always
//! `W = w_sum / p̂(y)` (eq. (3) of Bitterli 2020 with the 1/M folded into the weights).

/// A weighted reservoir over samples of type `T` (for ReSTIR DI a light point).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reservoir<T> {
    /// The selected sample; `None` until a candidate of positive weight has been seen.
    pub y: Option<T>,
    /// Σ w_i over the candidates streamed through [`Self::update`] or [`Self::merge`].
    pub w_sum: f32,
    /// Confidence ("M" of Bitterli 2020, "c" of GRIS): the number of candidates represented.
    pub m: f32,
    /// The unbiased contribution weight W of `y` (Bitterli 2020 eq. (6); 0 when there is no
    /// sample, p̂(y) = 0 or the ratio is not finite). Not the resampling weights `w_i` that
    /// [`Self::update`] and [`Self::merge`] take.
    pub big_w: f32,
    /// The target function at `y` that [`Self::finalize`] divided by: p̂(y) at the domain the
    /// reservoir was built for (0 when W is 0). Reuse reads it instead of evaluating a sample's
    /// target at its own domain again (docs/restir.md §6).
    pub p_hat: f32,
}

impl<T> Default for Reservoir<T> {
    fn default() -> Self {
        Reservoir::new()
    }
}

impl<T> Reservoir<T> {
    /// An empty reservoir: no sample, zero weight and confidence.
    pub const fn new() -> Self {
        Reservoir {
            y: None,
            w_sum: 0.0,
            m: 0.0,
            big_w: 0.0,
            p_hat: 0.0,
        }
    }

    /// Streams one candidate `x` with resampling weight `w` (≥ 0) through the reservoir using
    /// the uniform number `u` ∈ [0, 1): `w_sum += w`, the confidence grows by one, and `x`
    /// replaces `y` with probability `w / w_sum` (Bitterli 2020, Alg. 2). Returns whether `x`
    /// was selected. Non-finite or non-positive weights count toward the confidence only.
    #[inline]
    pub fn update(&mut self, x: T, w: f32, u: f32) -> bool {
        self.merge(x, w, 1.0, u)
    }

    /// Streams the sample `x` of another reservoir with resampling weight `w` (the GRIS input
    /// weight `m_i · p̂(y_i) · W_i · |J_i|`) and confidence `m` (Bitterli 2020, Alg. 4): like
    /// [`Self::update`], but the confidence grows by `m`. Returns whether `x` was selected.
    #[inline]
    pub fn merge(&mut self, x: T, w: f32, m: f32, u: f32) -> bool {
        debug_assert!(m >= 0.0, "negative confidence {m}");
        self.m += m;
        if !(w > 0.0 && w.is_finite()) {
            return false;
        }
        self.w_sum += w;
        if u * self.w_sum < w {
            self.y = Some(x);
            true
        } else {
            false
        }
    }

    /// Sets the unbiased contribution weight `W = w_sum / p̂(y)` (0 when there is no sample or
    /// `p̂(y)` is not positive), where `p_hat_y` is the target function at the selected sample,
    /// and keeps `p_hat_y` as [`Self::p_hat`]. A W that is not finite (a p̂ so small that the
    /// ratio overflows) is 0 as well, so that no infinite weight reaches reuse or shading.
    #[inline]
    pub fn finalize(&mut self, p_hat_y: f32) {
        let big_w = if self.y.is_some() && p_hat_y > 0.0 && p_hat_y.is_finite() {
            self.w_sum / p_hat_y
        } else {
            0.0
        };
        self.big_w = if big_w.is_finite() { big_w } else { 0.0 };
        self.p_hat = if self.big_w > 0.0 { p_hat_y } else { 0.0 };
    }

    /// Drops the sample (visibility reuse: an occluded sample gets `W = 0`); the confidence
    /// is kept, since the candidates were still drawn.
    #[inline]
    pub fn discard_sample(&mut self) {
        self.big_w = 0.0;
        self.p_hat = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::{chi2_test, SIGNIFICANCE};
    use crate::sampling::Rng;

    #[test]
    fn selection_frequencies_match_normalised_weights() {
        // 12 candidates with unequal weights (one zero): each is selected with probability
        // w_i / Σ w_j; chi-square at SIGNIFICANCE (one test).
        let weights: [f32; 12] = [1.0, 2.0, 0.5, 0.0, 3.0, 0.25, 1.5, 4.0, 0.75, 2.5, 1.0, 0.1];
        let total: f64 = weights.iter().map(|&w| w as f64).sum();
        let trials = 200_000usize;
        let mut rng = Rng::new(2020, 1);
        let mut observed = vec![0.0f64; weights.len()];
        for _ in 0..trials {
            let mut r = Reservoir::new();
            for (i, &w) in weights.iter().enumerate() {
                r.update(i, w, rng.next_f32());
            }
            assert_eq!(r.m, weights.len() as f32);
            if let Some(i) = r.y {
                observed[i] += 1.0;
            }
        }
        let expected: Vec<f64> = weights
            .iter()
            .map(|&w| trials as f64 * w as f64 / total)
            .collect();
        let outcome = chi2_test(&observed, &expected);
        if let Err(e) = outcome.check(SIGNIFICANCE, 1) {
            panic!("reservoir selection frequencies: {e}");
        }
    }

    #[test]
    fn merging_reservoirs_selects_proportionally_to_their_weights() {
        // Two reservoirs merged into a third with weights 1 : 3 (and confidences 4 and 7):
        // the second's sample wins 3/4 of the time; confidences add.
        let trials = 100_000usize;
        let mut rng = Rng::new(7, 3);
        let mut second = 0.0f64;
        for _ in 0..trials {
            let mut r = Reservoir::new();
            r.merge(0u8, 1.0, 4.0, rng.next_f32());
            r.merge(1u8, 3.0, 7.0, rng.next_f32());
            assert_eq!(r.m, 11.0);
            if r.y == Some(1) {
                second += 1.0;
            }
        }
        let expected = [0.25 * trials as f64, 0.75 * trials as f64];
        let outcome = chi2_test(&[trials as f64 - second, second], &expected);
        if let Err(e) = outcome.check(SIGNIFICANCE, 1) {
            panic!("merge selection: {e}");
        }
    }

    /// Mean and standard error of `f(y) · W` over `trials` RIS estimates with `m` candidates
    /// drawn from `sample_src` (returning the sample and its source density), target `p_hat`.
    fn ris_estimate<T: Copy>(
        trials: usize,
        m: usize,
        rng: &mut Rng,
        sample_src: impl Fn(&mut Rng) -> (T, f64),
        p_hat: impl Fn(T) -> f64,
        f: impl Fn(T) -> f64,
    ) -> (f64, f64) {
        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
        for _ in 0..trials {
            let mut r = Reservoir::new();
            for _ in 0..m {
                let (x, pdf) = sample_src(rng);
                let w = p_hat(x) / pdf / m as f64;
                r.update(x, w as f32, rng.next_f32());
            }
            r.finalize(r.y.map_or(0.0, |y| p_hat(y) as f32));
            let est = r.y.map_or(0.0, |y| f(y) * r.big_w as f64);
            sum += est;
            sum2 += est * est;
        }
        let mean = sum / trials as f64;
        let var = (sum2 / trials as f64 - mean * mean).max(0.0);
        (mean, (var / trials as f64).sqrt())
    }

    /// Two-sided z-test critical value at α = 1e-3 per test (|z| > 3.29).
    const Z_CRIT: f64 = 3.29;

    #[test]
    fn ris_is_unbiased_on_analytic_integrands() {
        // 1D: f(x) = x² + 0.1 on [0, 1] (∫ = 1/3 + 0.1), p_src uniform, p̂ = x + 0.05 (positive
        // wherever f is, as RIS requires). 2D: f(x, y) = x·y·e^x
        // on [0,1]² (∫ = 1/2), p_src(x, y) = 2x, p̂ = x·y + 0.01.
        // Each case at α = 1e-3 (two-sided z-test); the standard error is < 0.2% of the
        // integral, so a 1% bias is more than 5 standard errors and is caught.
        let mut rng = Rng::new(1, 2);
        let exact_1d = 1.0 / 3.0 + 0.1;
        // ∫∫ x y e^x dx dy = (∫ x e^x dx)(∫ y dy) = 1 · 1/2.
        let exact_2d = 0.5;
        for m in [1usize, 2, 4, 8, 32] {
            let (mean, se) = ris_estimate(
                120_000,
                m,
                &mut rng,
                |r| (r.next_f64(), 1.0),
                |x| x + 0.05,
                |x| x * x + 0.1,
            );
            let z = (mean - exact_1d) / se;
            assert!(
                z.abs() < Z_CRIT && se < 0.002 * exact_1d,
                "1D RIS with M = {m}: expected {exact_1d:.6}, got {mean:.6} ± {se:.2e} (z = {z:.2})"
            );
            let (mean, se) = ris_estimate(
                120_000,
                m,
                &mut rng,
                |r| {
                    let x = r.next_f64().sqrt();
                    ((x, r.next_f64()), 2.0 * x)
                },
                |(x, y)| x * y + 0.01,
                |(x, y)| x * y * x.exp(),
            );
            let z = (mean - exact_2d) / se;
            assert!(
                z.abs() < Z_CRIT && se < 0.003 * exact_2d,
                "2D RIS with M = {m}: expected {exact_2d:.6}, got {mean:.6} ± {se:.2e} (z = {z:.2})"
            );
        }
    }

    #[test]
    fn a_wrong_normalisation_is_detected() {
        // The same 1D estimator with W off by 1% (w_sum / (1.01 p̂)) must fail the z-test that
        // the correct one passes: the test can catch a 1% bias.
        let mut rng = Rng::new(5, 9);
        let exact = 1.0 / 3.0 + 0.1;
        let (mean, se) = ris_estimate(
            200_000,
            8,
            &mut rng,
            |r| (r.next_f64(), 1.0),
            |x| x + 0.05,
            |x| (x * x + 0.1) / 1.01,
        );
        let z = (mean - exact) / se;
        assert!(
            z.abs() > Z_CRIT,
            "a 1% bias went unnoticed: expected |z| > {Z_CRIT}, got z = {z:.2}"
        );
    }

    #[test]
    fn finalize_handles_empty_and_zero_target() {
        let mut r: Reservoir<u32> = Reservoir::new();
        r.update(3, 0.0, 0.5);
        r.finalize(1.0);
        assert_eq!((r.y, r.big_w, r.m), (None, 0.0, 1.0));
        r.update(4, 2.0, 0.9);
        assert_eq!(r.y, Some(4));
        r.finalize(0.5);
        assert_eq!(r.big_w, 4.0);
        r.finalize(0.0);
        assert_eq!(r.big_w, 0.0);
        r.update(5, f32::NAN, 0.0);
        assert_eq!((r.y, r.w_sum), (Some(4), 2.0));
        // A target so small that w_sum / p̂ overflows gives W = 0, never infinity.
        r.finalize(1e-39);
        assert_eq!(r.big_w, 0.0, "expected W = 0 for an overflowing ratio");
        r.w_sum = f32::MAX;
        r.finalize(0.5);
        assert_eq!(r.big_w, 0.0, "expected W = 0 for an infinite ratio");
    }
}
