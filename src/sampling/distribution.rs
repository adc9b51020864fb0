//! Piecewise-constant distributions over [0, 1) and [0, 1)², sampled by inverting their
//! cumulative distribution (pbrt-v4's `PiecewiseConstant1D` / `PiecewiseConstant2D`): a sample
//! moves continuously with its uniform numbers, so stratified numbers stay stratified.
//!
//! Densities are computed from the stored cumulative table, not from the weights, so that
//! `pdf` is exactly the density `sample` draws from even where `f32` rounding merges a tiny
//! bin into its neighbour: such a bin then has density 0 and is never drawn. A bin of weight 0
//! is never drawn either (a sample needs `cdf[i] ≤ u < cdf[i + 1]`).

use glam::Vec2;

/// The largest `f32` below 1: uniform numbers are clamped to it.
const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

/// A density over [0, 1) constant on each of `n` equal bins, proportional to the bins' weights.
#[derive(Clone, Debug, PartialEq)]
pub struct PiecewiseConstant1D {
    /// `n + 1` entries, `cdf[0] = 0`, `cdf[n] = 1`, non-decreasing.
    cdf: Vec<f32>,
    /// The sum of the weights (their integral over [0, 1) is `total / n`).
    total: f64,
}

impl PiecewiseConstant1D {
    /// The distribution of `weights` (finite, ≥ 0); `None` when they are empty, not all finite
    /// and non-negative, or sum to 0.
    pub fn new(weights: &[f32]) -> Option<PiecewiseConstant1D> {
        if weights.is_empty() || weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
            return None;
        }
        let total: f64 = weights.iter().map(|&w| w as f64).sum();
        if !(total > 0.0 && total.is_finite()) {
            return None;
        }
        let mut cdf = Vec::with_capacity(weights.len() + 1);
        cdf.push(0.0);
        let mut running = 0.0f64;
        for &w in weights {
            running += w as f64;
            cdf.push((running / total) as f32);
        }
        *cdf.last_mut().expect("n + 1 entries") = 1.0;
        Some(PiecewiseConstant1D { cdf, total })
    }

    /// Number of bins.
    pub fn len(&self) -> usize {
        self.cdf.len() - 1
    }

    /// Always false: a distribution has at least one bin.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The sum of the weights it was built from.
    pub fn total(&self) -> f64 {
        self.total
    }

    /// Samples `x` ∈ [0, 1) from `u` ∈ [0, 1): returns `(x, bin, pdf)` with `pdf` the density at
    /// `x`, always > 0.
    pub fn sample(&self, u: f32) -> (f32, usize, f32) {
        let u = if u.is_nan() {
            0.0
        } else {
            u.clamp(0.0, ONE_MINUS_EPSILON)
        };
        // The first bin whose upper end exceeds u: cdf[i] ≤ u < cdf[i + 1].
        let i = self.cdf[1..].partition_point(|&c| c <= u);
        let (lo, hi) = (self.cdf[i], self.cdf[i + 1]);
        let n = self.len() as f32;
        let du = ((u - lo) / (hi - lo)).clamp(0.0, ONE_MINUS_EPSILON);
        let x = ((i as f32 + du) / n).min(ONE_MINUS_EPSILON);
        (x, i, (hi - lo) * n)
    }

    /// The density of [`Self::sample`] in bin `bin` (0 beyond the last bin).
    pub fn pdf_bin(&self, bin: usize) -> f32 {
        match (self.cdf.get(bin), self.cdf.get(bin + 1)) {
            (Some(lo), Some(hi)) => (hi - lo) * self.len() as f32,
            _ => 0.0,
        }
    }

    /// The density of [`Self::sample`] at `x` ∈ [0, 1) (0 outside).
    pub fn pdf(&self, x: f32) -> f32 {
        if !(0.0..1.0).contains(&x) {
            return 0.0;
        }
        self.pdf_bin(((x * self.len() as f32) as usize).min(self.len() - 1))
    }
}

/// A density over [0, 1)² constant on each cell of a `width × height` grid, proportional to the
/// cells' weights: a marginal distribution over rows (v), then a conditional one over the
/// columns (u) of the chosen row.
#[derive(Clone, Debug, PartialEq)]
pub struct PiecewiseConstant2D {
    /// One per row with positive weight (`None` for rows of weight 0, never drawn).
    conditional: Vec<Option<PiecewiseConstant1D>>,
    /// Over rows, weighted by each row's sum.
    marginal: PiecewiseConstant1D,
}

impl PiecewiseConstant2D {
    /// The distribution of `weights`, row-major with `width` per row (row `j` covers
    /// v ∈ [j/height, (j+1)/height)); `None` when the sizes disagree, a weight is negative or not
    /// finite, or all are 0.
    pub fn new(weights: &[f32], width: usize, height: usize) -> Option<PiecewiseConstant2D> {
        if width == 0 || height == 0 || weights.len() != width.checked_mul(height)? {
            return None;
        }
        let conditional: Vec<Option<PiecewiseConstant1D>> = weights
            .chunks_exact(width)
            .map(PiecewiseConstant1D::new)
            .collect();
        if weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
            return None;
        }
        let row_sums: Vec<f32> = conditional
            .iter()
            .map(|c| c.as_ref().map_or(0.0, |c| c.total() as f32))
            .collect();
        let marginal = PiecewiseConstant1D::new(&row_sums)?;
        Some(PiecewiseConstant2D {
            conditional,
            marginal,
        })
    }

    /// Columns and rows.
    pub fn size(&self) -> (usize, usize) {
        let width = self.conditional.iter().flatten().map(|c| c.len()).next();
        (width.unwrap_or(0), self.marginal.len())
    }

    /// Samples a point of [0, 1)² from `u`: returns `(point, pdf)` with `pdf` the density at the
    /// point (> 0). `None` only if the marginal chose a row of weight 0, which rounding of the
    /// tables cannot cause (such rows have an empty bin).
    pub fn sample(&self, u: Vec2) -> Option<(Vec2, f32)> {
        let (v, row, pdf_v) = self.marginal.sample(u.y);
        let (x, _, pdf_u) = self.conditional[row].as_ref()?.sample(u.x);
        Some((Vec2::new(x, v), pdf_u * pdf_v))
    }

    /// The density of [`Self::sample`] at `p` ∈ [0, 1)² (0 outside, and on cells never drawn).
    pub fn pdf(&self, p: Vec2) -> f32 {
        if !(0.0..1.0).contains(&p.y) {
            return 0.0;
        }
        let rows = self.marginal.len();
        let row = ((p.y * rows as f32) as usize).min(rows - 1);
        let pdf_v = self.marginal.pdf_bin(row);
        match &self.conditional[row] {
            Some(c) if pdf_v > 0.0 => pdf_v * c.pdf(p.x),
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::{chi2_test, SIGNIFICANCE};
    use crate::sampling::Rng;

    /// Zero bins are never drawn and the densities are the normalised weights.
    #[test]
    fn one_dimension_draws_bins_by_weight_and_never_empty_ones() {
        let weights = [0.0f32, 3.0, 0.0, 1.0, 0.0];
        let d = PiecewiseConstant1D::new(&weights).expect("distribution");
        let n = weights.len() as f32;
        for (i, &w) in weights.iter().enumerate() {
            let want = w / 4.0 * n;
            assert!(
                (d.pdf_bin(i) - want).abs() < 1e-6,
                "bin {i}: pdf {}",
                d.pdf_bin(i)
            );
        }
        // Every u, including the ends of the bins, lands in a bin of positive weight whose pdf
        // is the one returned.
        for k in 0..=10_000 {
            let u = k as f32 / 10_000.0;
            let (x, bin, pdf) = d.sample(u);
            assert!(weights[bin] > 0.0, "u {u} drew the empty bin {bin}");
            assert!((0.0..1.0).contains(&x));
            assert_eq!(d.pdf(x), pdf, "u {u}: pdf at x {x}");
        }
        assert!(PiecewiseConstant1D::new(&[0.0, 0.0]).is_none());
        assert!(PiecewiseConstant1D::new(&[1.0, f32::NAN]).is_none());
        assert!(PiecewiseConstant1D::new(&[1.0, -1.0]).is_none());
        assert!(PiecewiseConstant1D::new(&[]).is_none());
    }

    /// Chi-square of the 2D sampler's cell counts against the normalised weights, and the pdf
    /// integrating to 1; negative control: counts compared with uniform cells must fail.
    #[test]
    fn two_dimensions_chi_square_against_the_weights() {
        let (w, h) = (7usize, 5usize);
        let weights: Vec<f32> = (0..w * h)
            .map(|k| {
                if k % 4 == 1 {
                    0.0
                } else {
                    1.0 + (k % 9) as f32
                }
            })
            .collect();
        let d = PiecewiseConstant2D::new(&weights, w, h).expect("distribution");
        assert_eq!(d.size(), (w, h));
        let total: f64 = weights.iter().map(|&x| x as f64).sum();
        let mut rng = Rng::new(11, 2);
        let n = 200_000usize;
        let mut counts = vec![0.0f64; w * h];
        for _ in 0..n {
            let (p, pdf) = d.sample(rng.next_vec2()).expect("a sample");
            let cell = ((p.y * h as f32) as usize) * w + (p.x * w as f32) as usize;
            assert!(weights[cell] > 0.0, "drew an empty cell");
            assert!((pdf - d.pdf(p)).abs() <= 1e-5 * pdf, "pdf mismatch at {p}");
            counts[cell] += 1.0;
        }
        let expected: Vec<f64> = weights
            .iter()
            .map(|&x| n as f64 * x as f64 / total)
            .collect();
        chi2_test(&counts, &expected)
            .check(SIGNIFICANCE, 2)
            .expect("counts follow the weights");
        let uniform = vec![n as f64 / (w * h) as f64; w * h];
        assert!(
            chi2_test(&counts, &uniform).check(SIGNIFICANCE, 2).is_err(),
            "the negative control (uniform cells) was accepted"
        );
        // ∫ pdf = 1 by the midpoint rule (exact on a piecewise-constant density).
        let (sw, sh) = (w * 8, h * 8);
        let mut integral = 0.0f64;
        for j in 0..sh {
            for i in 0..sw {
                let p = Vec2::new((i as f32 + 0.5) / sw as f32, (j as f32 + 0.5) / sh as f32);
                integral += d.pdf(p) as f64 / (sw * sh) as f64;
            }
        }
        assert!((integral - 1.0).abs() < 1e-5, "∫ pdf = {integral}");
        assert!(PiecewiseConstant2D::new(&weights, w, h + 1).is_none());
        assert!(PiecewiseConstant2D::new(&[0.0; 4], 2, 2).is_none());
    }
}
