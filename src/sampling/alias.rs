//! Walker's alias method, built by Vose's algorithm: O(n) construction, O(1) sampling of a
//! discrete distribution from a single uniform number.
//!
//! Construction runs in `f64` so that a million entries whose weights span many orders of
//! magnitude still give thresholds accurate to `f32` precision.

/// One bin of the table: keep the bin's own index with probability `threshold`, else `alias`.
#[derive(Clone, Copy, Debug)]
struct Bin {
    /// Probability of keeping this bin's own index, in [0, 1].
    threshold: f32,
    /// Index returned otherwise.
    alias: u32,
    /// Probability mass of this bin's own index: `w_i / Σ w`.
    pmf: f32,
}

/// A discrete distribution over `0..len()` proportional to the given weights.
///
/// Weights that are negative, NaN or infinite are treated as 0 (such an entry is never sampled
/// and has pmf 0); the table exists when at least one weight is positive and finite.
#[derive(Clone, Debug)]
pub struct AliasTable {
    bins: Vec<Bin>,
}

/// Weight used for entry `w`: its value when positive and finite, else 0.
fn sanitize(w: f32) -> f64 {
    if w.is_finite() && w > 0.0 {
        w as f64
    } else {
        0.0
    }
}

impl AliasTable {
    /// Builds the table for `weights` (see the type's docs for invalid weights).
    ///
    /// Returns `None` when no weight is positive and finite, or when there are more than
    /// `u32::MAX` entries.
    pub fn new(weights: &[f32]) -> Option<AliasTable> {
        let n = weights.len();
        if n == 0 || n > u32::MAX as usize {
            return None;
        }
        let total: f64 = weights.iter().map(|&w| sanitize(w)).sum();
        if !(total > 0.0 && total.is_finite()) {
            return None;
        }

        // Scaled probabilities p_i · n: bins below 1 are "small" and get topped up by a "large".
        let mut scaled: Vec<f64> = weights
            .iter()
            .map(|&w| sanitize(w) / total * n as f64)
            .collect();
        let mut bins: Vec<Bin> = weights
            .iter()
            .enumerate()
            .map(|(i, &w)| Bin {
                threshold: 0.0,
                alias: i as u32,
                pmf: (sanitize(w) / total) as f32,
            })
            .collect();
        let mut small: Vec<u32> = Vec::new();
        let mut large: Vec<u32> = Vec::new();
        for (i, &s) in scaled.iter().enumerate() {
            if s < 1.0 {
                small.push(i as u32);
            } else {
                large.push(i as u32);
            }
        }

        while let (Some(&s), Some(&l)) = (small.last(), large.last()) {
            small.pop();
            let (si, li) = (s as usize, l as usize);
            bins[si].threshold = scaled[si] as f32;
            bins[si].alias = l;
            // The large entry gives away (1 - p_s) of its mass to fill bin s.
            scaled[li] -= 1.0 - scaled[si];
            if scaled[li] < 1.0 {
                large.pop();
                small.push(l);
            }
        }

        // What remains has scaled probability 1 up to rounding; a remaining entry of weight 0
        // (possible only through rounding) is redirected to the heaviest entry so that it can
        // never be returned.
        let heaviest = weights
            .iter()
            .enumerate()
            .max_by(|a, b| sanitize(*a.1).total_cmp(&sanitize(*b.1)))
            .map_or(0, |(i, _)| i as u32);
        for i in small.into_iter().chain(large) {
            let bin = &mut bins[i as usize];
            if bin.pmf > 0.0 {
                bin.threshold = 1.0;
                bin.alias = i;
            } else {
                bin.threshold = 0.0;
                bin.alias = heaviest;
            }
        }
        debug_assert!(bins
            .iter()
            .all(|b| (0.0..=1.0).contains(&b.threshold) && bins[b.alias as usize].pmf > 0.0));
        Some(AliasTable { bins })
    }

    /// Number of entries (including those of weight 0).
    pub fn len(&self) -> usize {
        self.bins.len()
    }

    /// True when the table has no entries (never the case for a table built by [`Self::new`]).
    pub fn is_empty(&self) -> bool {
        self.bins.is_empty()
    }

    /// Draws an index with one uniform number `u` in [0, 1); returns it with its probability
    /// mass. `u` picks the bin (`⌊u·n⌋`) and its fractional part `u·n − ⌊u·n⌋` decides between
    /// the bin and its alias, so no second random number is needed; the price is that the
    /// fractional part keeps only `24 − log2(n)` bits of `u`'s precision.
    ///
    /// Returns `None` only when `u` is NaN.
    pub fn sample(&self, u: f32) -> Option<(usize, f32)> {
        if u.is_nan() {
            return None;
        }
        let n = self.bins.len();
        let scaled = u.clamp(0.0, 1.0) as f64 * n as f64;
        let bin = (scaled as usize).min(n - 1);
        let up = (scaled - bin as f64) as f32;
        let b = &self.bins[bin];
        let index = if up < b.threshold {
            bin
        } else {
            b.alias as usize
        };
        Some((index, self.bins[index].pmf))
    }

    /// Probability mass of index `i` (0 for an index out of range).
    pub fn pmf(&self, i: usize) -> f32 {
        self.bins.get(i).map_or(0.0, |b| b.pmf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::{chi2_test, SIGNIFICANCE};
    use crate::sampling::Rng;

    #[test]
    fn chi2_sampled_frequencies_match_pmf() {
        // Skewed weights over several orders of magnitude, some zero; the low-count cells are
        // pooled by the chi-square helper.
        let mut rng = Rng::new(17, 0);
        let weights: Vec<f32> = (0..200)
            .map(|i| {
                if i % 11 == 3 {
                    0.0
                } else {
                    (rng.next_f32() * 6.0).exp()
                }
            })
            .collect();
        let t = AliasTable::new(&weights).unwrap();
        let n = 1_000_000;
        let mut observed = vec![0.0f64; weights.len()];
        for _ in 0..n {
            observed[t.sample(rng.next_f32()).unwrap().0] += 1.0;
        }
        let expected: Vec<f64> = (0..t.len()).map(|i| t.pmf(i) as f64 * n as f64).collect();
        if let Err(message) = chi2_test(&observed, &expected).check(SIGNIFICANCE, 1) {
            panic!("alias table frequencies vs pmf: {message}");
        }
    }

    #[test]
    fn rejects_empty_and_all_invalid() {
        assert!(AliasTable::new(&[]).is_none());
        assert!(AliasTable::new(&[0.0, 0.0]).is_none());
        assert!(AliasTable::new(&[-1.0, f32::NAN, f32::INFINITY]).is_none());
    }

    #[test]
    fn invalid_weights_count_as_zero() {
        let t = AliasTable::new(&[f32::NAN, 2.0, -3.0, f32::INFINITY, 2.0]).unwrap();
        assert_eq!(t.len(), 5);
        for (i, expected) in [0.0, 0.5, 0.0, 0.0, 0.5].into_iter().enumerate() {
            assert_eq!(t.pmf(i), expected, "pmf({i})");
        }
        assert_eq!(t.pmf(5), 0.0);
    }

    #[test]
    fn pmf_sums_to_one_and_is_proportional() {
        let mut rng = Rng::new(3, 0);
        let weights: Vec<f32> = (0..10_000)
            .map(|i| {
                let x = rng.next_f32();
                if i % 7 == 0 {
                    0.0
                } else {
                    (x * 20.0 - 10.0).exp()
                }
            })
            .collect();
        let t = AliasTable::new(&weights).unwrap();
        let total: f64 = weights.iter().map(|&w| w as f64).sum();
        let sum: f64 = (0..t.len()).map(|i| t.pmf(i) as f64).sum();
        assert!((sum - 1.0).abs() < 1e-5, "Σ pmf expected 1, saw {sum}");
        for (i, &w) in weights.iter().enumerate() {
            let expected = w as f64 / total;
            let seen = t.pmf(i) as f64;
            assert!(
                (seen - expected).abs() <= 1e-6 * expected,
                "pmf({i}) expected {expected}, saw {seen}"
            );
        }
    }

    #[test]
    fn zero_weights_never_sampled_and_pmf_matches_sample() {
        let weights = [0.0, 1.0, 0.0, 0.0, 5.0, 0.0, 2.5, 0.0];
        let t = AliasTable::new(&weights).unwrap();
        let mut rng = Rng::new(11, 0);
        for k in 0..100_000 {
            // Mix random numbers with the extremes of [0, 1).
            let u = match k {
                0 => 0.0,
                1 => 1.0 - f32::EPSILON / 2.0,
                _ => rng.next_f32(),
            };
            let (i, pmf) = t.sample(u).unwrap();
            assert!(weights[i] > 0.0, "sampled index {i} of weight 0 (u = {u})");
            assert_eq!(pmf, t.pmf(i));
        }
        assert!(t.sample(f32::NAN).is_none());
    }

    #[test]
    fn exact_frequencies_on_a_stratified_grid() {
        // With u on a fine regular grid the alias method reproduces each pmf up to the grid
        // resolution: every bin is hit equally often and the threshold splits it exactly.
        let weights = [1.0, 3.0, 0.0, 6.0, 0.5, 9.5];
        let t = AliasTable::new(&weights).unwrap();
        let n = 1 << 20;
        let mut counts = [0u64; 6];
        for k in 0..n {
            let u = (k as f32 + 0.5) / n as f32;
            counts[t.sample(u).unwrap().0] += 1;
        }
        for (i, &c) in counts.iter().enumerate() {
            let seen = c as f64 / n as f64;
            let expected = t.pmf(i) as f64;
            assert!(
                (seen - expected).abs() < 1e-5,
                "entry {i}: expected frequency {expected}, saw {seen}"
            );
        }
    }
}
