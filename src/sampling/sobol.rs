//! Owen-scrambled Sobol' points in padded pairs (docs/restir.md §12): every dimension of a
//! pixel's sample (a pair for a 2D draw, one coordinate for a 1D draw) is the first two Sobol'
//! dimensions at a shuffled index, with its own nested uniform scramble (Owen 1995) done by a
//! hash in the manner of Laine and Karras (2011) and Burley (2020).
//!
//! Fixed point: a coordinate is a 32-bit word `v`, the number `v / 2^32` in [0, 1); its most
//! significant bit is the first binary digit.

use glam::Vec2;

use super::alias::SelectionU;
use super::rng::{fraction_to_f32, mix64};

/// Direction numbers of the second Sobol' dimension (primitive polynomial `x + 1`, all initial
/// numbers 1): `v_0 = 1/2` and `v_k = v_{k−1} ⊕ v_{k−1}/2`, so that the generator matrix is
/// Pascal's triangle mod 2. Built here, not copied from a table.
const fn second_dimension() -> [u32; 32] {
    let mut v = [0u32; 32];
    v[0] = 1 << 31;
    let mut k = 1;
    while k < 32 {
        v[k] = v[k - 1] ^ (v[k - 1] >> 1);
        k += 1;
    }
    v
}

/// The second dimension's generator matrix applied byte by byte, its output mirrored (as the
/// nested scramble takes it): entry `[k][b]` is the XOR of the mirrored direction numbers
/// `v_{8k+i}` of the bits `i` set in `b`, so a point is four lookups.
static SECOND_DIMENSION_BYTES: [[u32; 256]; 4] = second_dimension_bytes();

const fn second_dimension_bytes() -> [[u32; 256]; 4] {
    let v = second_dimension();
    let mut t = [[0u32; 256]; 4];
    let mut k = 0;
    while k < 4 {
        let mut b = 0;
        while b < 256 {
            let mut x = 0u32;
            let mut i = 0;
            while i < 8 {
                if b & (1 << i) != 0 {
                    x ^= v[8 * k + i].reverse_bits();
                }
                i += 1;
            }
            t[k][b] = x;
            b += 1;
        }
        k += 1;
    }
    t
}

/// Point `index` of the first two Sobol' dimensions, a (0, 2)-sequence in base 2: the first
/// is the van der Corput sequence (the bits of `index` mirrored), the second the XOR of the
/// direction numbers of the bits set in `index`.
#[inline]
pub fn sobol_2d(index: u32) -> (u32, u32) {
    (index.reverse_bits(), second_mirrored(index).reverse_bits())
}

/// The second coordinate of Sobol' point `index`, mirrored.
#[inline]
fn second_mirrored(index: u32) -> u32 {
    let t = &SECOND_DIMENSION_BYTES;
    let b = index.to_le_bytes();
    t[0][b[0] as usize] ^ t[1][b[1] as usize] ^ t[2][b[2] as usize] ^ t[3][b[3] as usize]
}

/// A seeded bijection of 32-bit words in which bit `k` of the result depends only on bits
/// `0..=k` of `x` and on the seed (each step adds, multiplies by an odd number, or XORs with a
/// multiple by an even number, none of which carries information toward lower bits). Applied
/// to mirrored fixed-point digits, it flips each digit as a function of the digits before it:
/// a nested uniform scramble. The constants are ours; the tests below check that the result is
/// uniform over seeds and that differently seeded scrambles are uncorrelated.
#[inline]
fn nested_hash(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x7A4E_9C36);
    x = x.wrapping_mul((seed >> 15) | 1);
    x ^= x.wrapping_mul(0x2C1B_3F58);
    x = x.wrapping_add(seed.rotate_left(11));
    x ^= x.wrapping_mul(0xD5E2_61A4);
    x ^= x.wrapping_mul(0x4B97_0C1A);
    x
}

/// The nested uniform scramble of the fixed-point coordinate `v` seeded by `seed`: digit `k`
/// is flipped or kept according to the seed and digits `1..k` only. Keeps every elementary
/// interval of a net an elementary interval of the same size.
#[inline]
pub fn owen_scramble(v: u32, seed: u32) -> u32 {
    nested_hash(v.reverse_bits(), seed).reverse_bits()
}

/// The Sobol' index of sample `index` (given mirrored) in a dimension shuffled by `seed`: the
/// nested scramble seen from the other end, so that the high bits of the result depend only on the high bits
/// of `index`. Aligned blocks of `2^k` consecutive samples (the first `2^k` among them) map to
/// aligned blocks of `2^k` Sobol' points, which are (0, k, 2)-nets.
#[inline]
fn shuffled_mirrored_index(index_mirrored: u32, seed: u32) -> u32 {
    nested_hash(index_mirrored, seed).reverse_bits()
}

/// The top 24 bits of a fixed-point coordinate as an `f32` in [0, 1) (as
/// [`super::Rng::next_f32`]).
#[inline]
fn to_f32(v: u32) -> f32 {
    (v >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// The dimensions of a sample that are drawn from Owen-scrambled Sobol' points; the sampler
/// answers later dimensions with independent hashed numbers. Low-discrepancy dimensions help
/// where the integrand varies over them smoothly; deep bounces, whose throughput and
/// integrand are products of many dimensions, gain nothing measurable from them.
pub const LD_DIMENSIONS: u32 = 64;

/// A pixel's sample of Owen-scrambled Sobol' points: `index` is the pixel's sample number, and
/// dimension `d` takes its shuffle and scrambles from a hash of (key, d), the key itself a hash
/// of the seed, the pixel and the purpose. Every call draws the next dimension (a 2D draw is
/// one dimension, a pair); [`Self::start_dimension`] moves to a fixed dimension, so that a
/// purpose (bounce 2's BSDF sample) always gets the same ones.
#[derive(Clone, Debug)]
pub struct SobolSampler {
    key: u64,
    index: u32,
    /// `index` mirrored, as the index shuffle takes it.
    index_mirrored: u32,
    dimension: u32,
}

impl SobolSampler {
    /// The sampler of sample `index` for `(seed, keys)` (as [`super::Rng::for_key`]).
    pub fn for_key(seed: u64, keys: &[u64], index: u32) -> Self {
        let mut key = mix64(seed ^ 0x50B0_1D00);
        for &k in keys {
            key = mix64(key ^ k);
        }
        SobolSampler {
            key,
            index,
            index_mirrored: index.reverse_bits(),
            dimension: 0,
        }
    }

    /// The next draw happens in dimension `dimension`.
    #[inline]
    pub fn start_dimension(&mut self, dimension: u32) {
        self.dimension = dimension;
    }

    /// The hash of dimension `d` of this pixel and purpose.
    #[inline]
    fn dimension_hash(&self, d: u32) -> u64 {
        mix64(self.key ^ u64::from(d).wrapping_mul(0x9E37_79B9_7F4A_7C15))
    }

    /// The hash of this sample's current dimension, advancing it.
    #[inline]
    fn next_dimension_hash(&mut self) -> (u32, u64) {
        let d = self.dimension;
        self.dimension += 1;
        (d, self.dimension_hash(d))
    }

    /// Independent uniform bits for dimension hash `h`, `salt` telling apart the words of one
    /// dimension.
    #[inline]
    fn independent(&self, h: u64, salt: u64) -> u64 {
        mix64(h ^ (u64::from(self.index) << 8 | salt).wrapping_mul(0xD1B5_4A32_D192_ED03))
    }

    /// The scrambled point of the current dimension, as fixed-point words.
    #[inline]
    pub fn next_point(&mut self) -> (u32, u32) {
        let (d, h) = self.next_dimension_hash();
        if d >= LD_DIMENSIONS {
            let bits = self.independent(h, 1);
            return ((bits >> 32) as u32, bits as u32);
        }
        // Three seeds from one hash: the shuffle's and the first coordinate's are its halves,
        // the second coordinate's its product with an odd constant, high half.
        let y_seed = ((h ^ (h >> 29)).wrapping_mul(0xBF58_476D_1CE4_E5B9) >> 32) as u32;
        let j = shuffled_mirrored_index(self.index_mirrored, h as u32);
        // The scrambles work on mirrored coordinates: the first coordinate mirrored is j, the
        // second comes mirrored from its table.
        let x = nested_hash(j, (h >> 32) as u32).reverse_bits();
        let y = nested_hash(second_mirrored(j), y_seed).reverse_bits();
        (x, y)
    }

    /// The scrambled first coordinate of the current dimension (a stratified 1D sample).
    #[inline]
    pub fn next_word(&mut self) -> u32 {
        let (d, h) = self.next_dimension_hash();
        if d >= LD_DIMENSIONS {
            return (self.independent(h, 1) >> 32) as u32;
        }
        let j = shuffled_mirrored_index(self.index_mirrored, h as u32);
        nested_hash(j, (h >> 32) as u32).reverse_bits()
    }

    /// A uniform float in [0, 1) from the current dimension.
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        to_f32(self.next_word())
    }

    /// A uniform point in [0, 1)² from the current dimension.
    #[inline]
    pub fn next_vec2(&mut self) -> Vec2 {
        let (x, y) = self.next_point();
        Vec2::new(to_f32(x), to_f32(y))
    }

    /// 64 uniform bits from the current dimension: the leading 32 stratified, the rest
    /// independent (from a hash of the sample), so that an index chosen from them is exact at
    /// any count and uniform in distribution.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let h = self.dimension_hash(self.dimension);
        let low = self.independent(h, 2) as u32;
        (u64::from(self.next_word()) << 32) | u64::from(low)
    }

    /// A discrete selection from the current dimension: the index bits of
    /// [`Self::next_u64`] and an independent coin of full `f32` precision.
    #[inline]
    pub fn next_selection(&mut self) -> SelectionU {
        let h = self.dimension_hash(self.dimension);
        let coin = fraction_to_f32(self.independent(h, 3));
        SelectionU::new(self.next_u64(), coin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2;

    /// Every elementary interval of area 2^-k (all `2^a × 2^(k−a)` grids) holds exactly one of
    /// the points; the failure names the first grid and cell that does not.
    fn assert_net(points: &[(u32, u32)], k: u32, what: &str) {
        assert_eq!(points.len(), 1 << k);
        for a in 0..=k {
            let mut seen = vec![false; 1 << k];
            for &(x, y) in points {
                let (cx, cy) = (
                    if a == 0 { 0 } else { x >> (32 - a) },
                    if a == k { 0 } else { y >> (32 - (k - a)) },
                );
                let cell = ((cx << (k - a)) | cy) as usize;
                assert!(
                    !seen[cell],
                    "{what}: two of the first 2^{k} points in cell ({cx}, {cy}) of the \
                     2^{a} × 2^{} grid",
                    k - a
                );
                seen[cell] = true;
            }
        }
    }

    /// Sobol' points 0..2^k, and every aligned block of 2^k, form a (0, k, 2)-net, unscrambled
    /// and after scrambling both coordinates and shuffling the index.
    #[test]
    fn points_are_a_0_2_sequence_before_and_after_scrambling() {
        for k in 0..=10u32 {
            let n = 1u32 << k;
            let plain: Vec<_> = (0..n).map(sobol_2d).collect();
            assert_net(&plain, k, "unscrambled");
            let block: Vec<_> = (5 * n..6 * n).map(sobol_2d).collect();
            assert_net(&block, k, "unscrambled, block 5");
            for seed in 0..8u64 {
                let points: Vec<_> = (0..n)
                    .map(|i| {
                        let mut s = SobolSampler::for_key(seed, &[k as u64], i);
                        s.start_dimension(3);
                        s.next_point()
                    })
                    .collect();
                assert_net(&points, k, &format!("scrambled, seed {seed}"));
            }
        }
        // The 1D draws of the first 2^k samples are stratified: one in each 2^-k interval.
        let mut seen = [false; 256];
        for i in 0..256 {
            let mut s = SobolSampler::for_key(4, &[], i);
            s.start_dimension(7);
            let cell = (s.next_word() >> 24) as usize;
            assert!(!seen[cell], "1D: two samples in interval {cell} of 256");
            seen[cell] = true;
        }
    }

    /// One scrambled point per seed (fixed index and dimension) must be uniform over the unit
    /// square: chi-square over a 16 × 16 grid, for several indices and dimensions.
    fn scrambled_points_chi2(scramble: impl Fn(u32, u32) -> (u32, u32)) -> f64 {
        let seeds = 25_600u32;
        let mut worst = 1.0f64;
        for (index, dimension) in [(0u32, 0u32), (1, 0), (3, 5), (77, 20)] {
            let mut observed = vec![0.0f64; 256];
            for seed in 0..seeds {
                let (x, y) = scramble(seed, index + 1000 * dimension);
                observed[(((x >> 28) << 4) | (y >> 28)) as usize] += 1.0;
            }
            let expected = vec![f64::from(seeds) / 256.0; 256];
            let p = chi2::chi2_test(&observed, &expected).p_value;
            worst = worst.min(p);
        }
        worst
    }

    /// Scrambled points are uniform over seeds (significance 1% over the four cases, Šidák);
    /// negative control: a scramble that flips each digit by the seed alone (a random digital
    /// shift, which is not nested) keeps index 0's structure and fails.
    #[test]
    fn scrambled_points_are_uniform_over_seeds() {
        let alpha = chi2::sidak_significance(chi2::SIGNIFICANCE, 4);
        let p = scrambled_points_chi2(|seed, id| {
            let (index, dimension) = (id % 1000, id / 1000);
            let mut s = SobolSampler::for_key(u64::from(seed), &[9], index);
            s.start_dimension(dimension);
            s.next_point()
        });
        assert!(p > alpha, "scrambled points not uniform: p = {p:e}");
        // Negative control: the same seeds through an XOR with a seed that has only a few
        // distinct values (a badly seeded scramble) are visibly not uniform.
        let p_bad = scrambled_points_chi2(|seed, id| {
            let (index, dimension) = (id % 1000, id / 1000);
            let j = shuffled_mirrored_index(index.reverse_bits(), dimension);
            let (x, y) = sobol_2d(j);
            let weak = (seed & 7) * 0x1111_1111;
            (owen_scramble(x, weak), owen_scramble(y, weak ^ 1))
        });
        assert!(
            p_bad < alpha,
            "the badly seeded scramble passed: p = {p_bad:e}"
        );
        // And no scramble at all: every seed gives the same point.
        let p_none = scrambled_points_chi2(|_, id| sobol_2d(id % 1000));
        assert!(p_none < alpha, "unscrambled points passed: p = {p_none:e}");
    }

    /// p-value of the nested property over seeds: two coordinates that first differ in digit
    /// `m` keep their first `m − 1` digits equal and digit `m` different, and their digits
    /// after `m` are independent uniforms (chi-square on a 16 × 16 grid of the next four
    /// digits of each).
    fn nested_chi2(scramble: impl Fn(u32, u32) -> u32, m: u32) -> f64 {
        let (a, b) = (
            0x1357_9BDFu32 & !(1 << (32 - m)),
            0x1357_9BDFu32 | (1 << (32 - m)),
        );
        let seeds = 25_600u32;
        let mut observed = vec![0.0f64; 256];
        for seed in 0..seeds {
            let (x, y) = (scramble(a, seed), scramble(b, seed));
            if m > 1 {
                assert_eq!(x >> (33 - m), y >> (33 - m), "shared digits differ");
            }
            assert_ne!(
                (x >> (32 - m)) & 1,
                (y >> (32 - m)) & 1,
                "digit {m} is equal"
            );
            let next = |v: u32| ((v << m) >> 28) as usize;
            observed[(next(x) << 4) | next(y)] += 1.0;
        }
        let expected = vec![f64::from(seeds) / 256.0; 256];
        chi2::chi2_test(&observed, &expected).p_value
    }

    /// The scramble is nested: after the first differing digit, two coordinates' digits are
    /// independent (differing in digit 1, 2 and 9; Šidák 1% over the three). Negative
    /// control: a random digital shift (XOR with the seed, the same flips for every prefix)
    /// keeps the structure and fails.
    #[test]
    fn scramble_is_nested_uniform() {
        let alpha = chi2::sidak_significance(chi2::SIGNIFICANCE, 3);
        let owen = |v: u32, seed: u32| owen_scramble(v, (mix64(u64::from(seed)) >> 7) as u32);
        for m in [1, 2, 9] {
            let p = nested_chi2(owen, m);
            assert!(
                p > alpha,
                "digits after digit {m} are not independent: p = {p:e}"
            );
        }
        let shift = |v: u32, seed: u32| v ^ (mix64(u64::from(seed)) as u32);
        let p = nested_chi2(shift, 2);
        assert!(p < alpha, "a digital shift passed as nested: p = {p:e}");
    }

    /// Sample correlation of `n` pairs.
    fn correlation(pairs: &[(f64, f64)]) -> f64 {
        let n = pairs.len() as f64;
        let (mx, my) = pairs
            .iter()
            .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x / n, b + y / n));
        let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
        for &(x, y) in pairs {
            sxy += (x - mx) * (y - my);
            sxx += (x - mx) * (x - mx);
            syy += (y - my) * (y - my);
        }
        sxy / (sxx * syy).sqrt()
    }

    /// Different dimensions of one pixel, the same dimension of neighbouring pixels, and the
    /// two coordinates of one pair are uncorrelated over the first 4096 samples: |r| below 4.5
    /// standard errors (1/√n), each case. Negative control: two dimensions with the same index
    /// shuffle and scramble seeds, or without the shuffle, are correlated.
    #[test]
    fn dimensions_and_pixels_are_uncorrelated() {
        let n = 4096u32;
        let limit = 4.5 / f64::from(n).sqrt();
        let draw = |pixel: u64, dimension: u32, i: u32| {
            let mut s = SobolSampler::for_key(3, &[pixel], i);
            s.start_dimension(dimension);
            f64::from(s.next_f32())
        };
        type Pair<'a> = Box<dyn Fn(u32) -> (f64, f64) + 'a>;
        let cases: [(&str, Pair<'_>); 4] = [
            (
                "dimensions 2 and 3",
                Box::new(|i| (draw(0, 2, i), draw(0, 3, i))),
            ),
            (
                "dimensions 0 and 41",
                Box::new(|i| (draw(5, 0, i), draw(5, 41, i))),
            ),
            (
                "pixels 10 and 11",
                Box::new(|i| (draw(10, 4, i), draw(11, 4, i))),
            ),
            (
                "x and y of a pair",
                Box::new(|i| {
                    let mut s = SobolSampler::for_key(3, &[1], i);
                    s.start_dimension(6);
                    let v = s.next_vec2();
                    (f64::from(v.x), f64::from(v.y))
                }),
            ),
        ];
        for (name, pair) in cases {
            let pairs: Vec<_> = (0..n).map(&pair).collect();
            let r = correlation(&pairs);
            assert!(
                r.abs() < limit,
                "{name}: correlation {r:.4}, limit {limit:.4}"
            );
        }
        // Negative control: without the index shuffle, two dimensions scrambled with different
        // seeds still run through their strata in the same order (both are the scrambled van
        // der Corput sequence), and are correlated.
        let unshuffled =
            |seed: u32, i: u32| f64::from(to_f32(owen_scramble(i.reverse_bits(), seed)));
        let pairs: Vec<_> = (0..n)
            .map(|i| (unshuffled(0x1234_5678, i), unshuffled(0x9ABC_DEF0, i)))
            .collect();
        let r = correlation(&pairs);
        assert!(
            r.abs() > limit,
            "unshuffled dimensions: correlation {r:.4} passed"
        );
    }

    /// Beyond [`LD_DIMENSIONS`] the draws are independent uniform numbers, still keyed by the
    /// sample (the same call gives the same number) and uniform (chi-square, 1%).
    #[test]
    fn dimensions_beyond_the_low_discrepancy_ones_are_independent_uniforms() {
        let mut a = SobolSampler::for_key(1, &[2], 7);
        let mut b = SobolSampler::for_key(1, &[2], 7);
        a.start_dimension(LD_DIMENSIONS + 3);
        b.start_dimension(LD_DIMENSIONS + 3);
        assert_eq!(a.next_vec2(), b.next_vec2());
        let mut observed = vec![0.0f64; 64];
        let n = 64_000u32;
        for i in 0..n {
            let mut s = SobolSampler::for_key(1, &[2], i);
            s.start_dimension(LD_DIMENSIONS + 1);
            observed[(s.next_f32() * 64.0) as usize] += 1.0;
        }
        let expected = vec![f64::from(n) / 64.0; 64];
        let p = chi2::chi2_test(&observed, &expected).p_value;
        assert!(p > 0.01, "independent dimensions not uniform: p = {p:e}");
    }

    /// A selection's index is uniform in distribution at a light count that is not a power of
    /// two and above 2^32 (chi-square over the index's top and bottom 16 bins, 1%), and its
    /// leading bits are stratified over samples.
    #[test]
    fn selection_index_is_uniform_at_any_count() {
        let n_lights = (1usize << 33) + 12_345;
        let samples = 32_768u32;
        let (mut top, mut bottom) = (vec![0.0f64; 16], vec![0.0f64; 16]);
        let mut strata = vec![0u32; 16];
        for i in 0..samples {
            let mut s = SobolSampler::for_key(8, &[3], i);
            s.start_dimension(1);
            let u = s.next_selection();
            let index = u.index_below(n_lights);
            top[index * 16 / n_lights] += 1.0;
            bottom[index % 16] += 1.0;
            if i < 16 {
                strata[(u.index >> 60) as usize] += 1;
            }
            assert!((0.0..1.0).contains(&u.coin));
        }
        assert_eq!(
            strata,
            vec![1; 16],
            "the first 16 selections are not stratified"
        );
        let expected = vec![f64::from(samples) / 16.0; 16];
        for (name, observed) in [("top", top), ("bottom", bottom)] {
            let p = chi2::chi2_test(&observed, &expected).p_value;
            assert!(p > 0.005, "{name} bins of the index not uniform: p = {p:e}");
        }
    }
}
