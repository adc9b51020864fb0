//! Chi-square goodness-of-fit tests for samplers, after Mitsuba 3's `chi2.py`: histogram the
//! samples, integrate the claimed density over the same cells, pool cells with low expected
//! counts, and turn the statistic into a p-value through the regularised upper incomplete gamma
//! function. Several tests in one suite share a Šidák-corrected significance.
//!
//! Test-only utility (compiled under `cfg(test)`).

use std::f64::consts::PI;

use glam::Vec3;

/// Significance level of one test suite (before the Šidák correction): the probability that a
/// correct sampler fails.
pub(crate) const SIGNIFICANCE: f64 = 0.01;

/// Cells whose expected count is below this are pooled (the classical rule of thumb that keeps
/// the χ² approximation valid).
pub(crate) const MIN_EXPECTED: f64 = 5.0;

/// The per-test significance that keeps the probability of any false failure among
/// `test_count` independent tests at `significance` (Šidák): `1 − (1 − α)^(1/n)`.
pub(crate) fn sidak_significance(significance: f64, test_count: u32) -> f64 {
    1.0 - (1.0 - significance).powf(1.0 / f64::from(test_count.max(1)))
}

/// ln Γ(x) for x > 0 (Lanczos approximation, g = 7, 9 terms; relative error ~1e-15).
pub(crate) fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const COEF: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 − x) = π / sin(πx).
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = COEF[0];
    let t = x + G + 0.5;
    for (i, &c) in COEF.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularised upper incomplete gamma function Q(a, x) = Γ(a, x) / Γ(a) for a > 0, x ≥ 0:
/// the series for P = 1 − Q when x < a + 1, Lentz's continued fraction otherwise (Numerical
/// Recipes §6.2).
pub(crate) fn regularized_gamma_q(a: f64, x: f64) -> f64 {
    debug_assert!(a > 0.0 && x >= 0.0, "Q({a}, {x}) is outside its domain");
    if x <= 0.0 {
        return 1.0;
    }
    const EPS: f64 = 1e-15;
    const MAX_ITER: usize = 10_000;
    let log_prefactor = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        // P(a, x) = e^{-x} x^a / Γ(a + 1) · Σ x^n / ((a + 1)…(a + n)).
        let mut term = 1.0 / a;
        let mut sum = term;
        let mut ap = a;
        for _ in 0..MAX_ITER {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * EPS {
                break;
            }
        }
        (1.0 - sum * log_prefactor.exp()).max(0.0)
    } else {
        // Q(a, x) = e^{-x} x^a / Γ(a) · 1 / (x + 1 − a − 1·(1 − a) / (x + 3 − a − …)).
        const TINY: f64 = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..MAX_ITER {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < EPS {
                break;
            }
        }
        (log_prefactor.exp() * h).clamp(0.0, 1.0)
    }
}

/// One histogram cell in a failure report.
#[derive(Clone, Debug)]
pub(crate) struct CellReport {
    /// What the cell is (for example its θ and φ ranges).
    pub label: String,
    /// Samples counted in it.
    pub observed: f64,
    /// Samples the density predicts.
    pub expected: f64,
}

/// The result of one chi-square test.
#[derive(Clone, Debug)]
pub(crate) struct Chi2Outcome {
    /// The χ² statistic Σ (O − E)² / E over the (pooled) cells.
    pub statistic: f64,
    /// Degrees of freedom (cells after pooling − 1).
    pub dof: usize,
    /// P(χ²_dof ≥ statistic).
    pub p_value: f64,
    /// How many cells were pooled because their expected count was below [`MIN_EXPECTED`].
    pub pooled_cells: usize,
    /// Total samples counted.
    pub observed_total: f64,
    /// Total samples the density predicts.
    pub expected_total: f64,
    /// A structural failure that makes the statistic moot (samples where the density is zero,
    /// invalid samples, a non-finite or negative density).
    pub failure: Option<String>,
    /// The cells contributing most to the statistic, largest first.
    pub worst: Vec<CellReport>,
}

impl Chi2Outcome {
    /// `Ok` when the test passes at the Šidák-corrected level for one of `test_count` tests;
    /// otherwise a message with what was expected and what was seen.
    pub(crate) fn check(&self, significance: f64, test_count: u32) -> Result<(), String> {
        let alpha = sidak_significance(significance, test_count);
        let cells: Vec<String> = self
            .worst
            .iter()
            .map(|c| {
                format!(
                    "  {}: observed {}, expected {:.2}",
                    c.label, c.observed, c.expected
                )
            })
            .collect();
        let summary = format!(
            "samples: observed {}, expected {:.1}; χ² = {:.2} with {} dof ({} cells pooled); \
             p = {:.3e}, needed p ≥ {:.3e}\nlargest deviations:\n{}",
            self.observed_total,
            self.expected_total,
            self.statistic,
            self.dof,
            self.pooled_cells,
            self.p_value,
            alpha,
            cells.join("\n")
        );
        if let Some(f) = &self.failure {
            return Err(format!("{f}\n{summary}"));
        }
        if self.p_value < alpha || !self.p_value.is_finite() {
            return Err(format!(
                "the sampled histogram does not match the integrated density: {summary}"
            ));
        }
        Ok(())
    }
}

/// Chi-square test of `observed` counts against `expected` counts per cell (cells labelled by
/// index in reports).
pub(crate) fn chi2_test(observed: &[f64], expected: &[f64]) -> Chi2Outcome {
    chi2_test_labelled(observed, expected, |k| format!("cell {k}"))
}

/// [`chi2_test`] with a caller-supplied description of each cell for failure reports.
///
/// Cells with zero expected and zero observed count are skipped; a sample in a zero-expected
/// cell is a failure. Cells with expected count below [`MIN_EXPECTED`] are pooled in increasing
/// order of expected count into groups of at least that much (a short remainder joins the last
/// group), as Mitsuba does.
pub(crate) fn chi2_test_labelled(
    observed: &[f64],
    expected: &[f64],
    label: impl Fn(usize) -> String,
) -> Chi2Outcome {
    debug_assert_eq!(observed.len(), expected.len());
    let observed_total: f64 = observed.iter().sum();
    let expected_total: f64 = expected.iter().sum();
    let mut failure = None;
    if let Some(k) = expected.iter().position(|e| !e.is_finite() || *e < 0.0) {
        failure = Some(format!(
            "the density integrates to {} over {}, expected a finite non-negative value",
            expected[k],
            label(k)
        ));
    }
    let stray: f64 = observed
        .iter()
        .zip(expected)
        .filter(|(_, &e)| e == 0.0)
        .map(|(o, _)| o)
        .sum();
    if stray > 0.0 && failure.is_none() {
        let k = (0..observed.len())
            .find(|&k| expected[k] == 0.0 && observed[k] > 0.0)
            .unwrap_or(0);
        failure = Some(format!(
            "{stray} samples fell where the density is zero (first in {}), expected none",
            label(k)
        ));
    }

    // Worst cells by contribution, for the report.
    let mut contributions: Vec<(usize, f64)> = (0..observed.len())
        .map(|k| {
            let (o, e) = (observed[k], expected[k]);
            let c = if e > 0.0 {
                (o - e) * (o - e) / e
            } else if o > 0.0 {
                f64::INFINITY
            } else {
                0.0
            };
            (k, c)
        })
        .collect();
    contributions.sort_by(|a, b| b.1.total_cmp(&a.1));
    let worst = contributions
        .iter()
        .take(6)
        .filter(|(_, c)| *c > 0.0)
        .map(|&(k, _)| CellReport {
            label: label(k),
            observed: observed[k],
            expected: expected[k],
        })
        .collect();

    // Pool low-expectation cells in increasing order of expectation.
    let mut low: Vec<usize> = (0..observed.len())
        .filter(|&k| expected[k] > 0.0 && expected[k] < MIN_EXPECTED)
        .collect();
    low.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
    let mut groups: Vec<(f64, f64)> = Vec::new();
    let (mut go, mut ge) = (0.0, 0.0);
    for &k in &low {
        go += observed[k];
        ge += expected[k];
        if ge >= MIN_EXPECTED {
            groups.push((go, ge));
            go = 0.0;
            ge = 0.0;
        }
    }
    if ge > 0.0 {
        match groups.last_mut() {
            Some(last) => {
                last.0 += go;
                last.1 += ge;
            }
            None => groups.push((go, ge)),
        }
    }
    let mut statistic = 0.0;
    let mut cells = 0usize;
    for k in 0..observed.len() {
        if expected[k] >= MIN_EXPECTED && expected[k].is_finite() {
            let d = observed[k] - expected[k];
            statistic += d * d / expected[k];
            cells += 1;
        }
    }
    for &(o, e) in &groups {
        statistic += (o - e) * (o - e) / e;
        cells += 1;
    }
    let dof = cells.saturating_sub(1);
    let p_value = if dof == 0 {
        1.0
    } else {
        regularized_gamma_q(0.5 * dof as f64, 0.5 * statistic)
    };
    Chi2Outcome {
        statistic,
        dof,
        p_value,
        pooled_cells: low.len(),
        observed_total,
        expected_total,
        failure,
        worst,
    }
}

/// A θ/φ grid over the unit sphere (θ from +z, φ = atan2(y, x) in [0, 2π)) for testing
/// direction samplers against their `pdf_solid_angle`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SphereGrid {
    /// Rows in θ ∈ [0, π] (even, so that the horizon θ = π/2 is a cell boundary).
    pub n_theta: usize,
    /// Columns in φ ∈ [0, 2π).
    pub n_phi: usize,
    /// Sub-intervals per cell and axis for integrating the density (three Gauss–Legendre nodes
    /// each).
    pub sub: usize,
}

impl SphereGrid {
    /// A grid with `n_theta` × `n_phi` cells and a 4 × 4 sub-grid (12 × 12 nodes) per cell.
    pub(crate) fn new(n_theta: usize, n_phi: usize) -> SphereGrid {
        debug_assert!(n_theta >= 2 && n_theta % 2 == 0 && n_phi >= 1);
        SphereGrid {
            n_theta,
            n_phi,
            sub: 4,
        }
    }

    /// The same grid with `sub` integration sub-intervals per cell and axis (at least 1).
    pub(crate) fn with_sub(self, sub: usize) -> SphereGrid {
        SphereGrid {
            sub: sub.max(1),
            ..self
        }
    }

    fn cell_count(&self) -> usize {
        self.n_theta * self.n_phi
    }

    /// The cell holding the unit direction `w`.
    pub(crate) fn cell(&self, w: Vec3) -> usize {
        let w = w.as_dvec3();
        let theta = w.z.clamp(-1.0, 1.0).acos();
        let mut phi = w.y.atan2(w.x);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let i = ((theta / PI * self.n_theta as f64) as usize).min(self.n_theta - 1);
        let j = ((phi / (2.0 * PI) * self.n_phi as f64) as usize).min(self.n_phi - 1);
        i * self.n_phi + j
    }

    /// θ and φ ranges of cell `k`, in degrees, for reports.
    pub(crate) fn label(&self, k: usize) -> String {
        let (i, j) = (k / self.n_phi, k % self.n_phi);
        let dt = 180.0 / self.n_theta as f64;
        let dp = 360.0 / self.n_phi as f64;
        format!(
            "θ ∈ [{:.1}°, {:.1}°) φ ∈ [{:.1}°, {:.1}°)",
            i as f64 * dt,
            (i + 1) as f64 * dt,
            j as f64 * dp,
            (j + 1) as f64 * dp
        )
    }

    /// Expected sample counts per cell: `sample_count × ∫_cell pdf_solid_angle dω`, by composite
    /// three-point Gauss–Legendre integration over (cos θ, φ), where dω = d(cos θ) dφ exactly.
    /// The nodes are interior, so a density that steps on a cell boundary (the horizon, a cone
    /// edge placed on a grid line) is integrated without smearing across it.
    pub(crate) fn expected_counts(
        &self,
        sample_count: usize,
        pdf_solid_angle: impl Fn(Vec3) -> f64,
    ) -> Vec<f64> {
        // Gauss–Legendre nodes and weights on [0, 1].
        let r = (0.6f64).sqrt();
        let nodes = [0.5 * (1.0 - r), 0.5, 0.5 * (1.0 + r)];
        let weights = [5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0];
        let s = self.sub;
        let mut out = vec![0.0; self.cell_count()];
        for i in 0..self.n_theta {
            let z0 = (i as f64 * PI / self.n_theta as f64).cos();
            let z1 = ((i + 1) as f64 * PI / self.n_theta as f64).cos();
            let hz = (z1 - z0) / s as f64;
            for j in 0..self.n_phi {
                let p0 = j as f64 * 2.0 * PI / self.n_phi as f64;
                let hp = 2.0 * PI / self.n_phi as f64 / s as f64;
                let mut sum = 0.0;
                for a in 0..s * 3 {
                    let z = (z0 + ((a / 3) as f64 + nodes[a % 3]) * hz).clamp(-1.0, 1.0);
                    let rho = (1.0 - z * z).max(0.0).sqrt();
                    for b in 0..s * 3 {
                        let phi = p0 + ((b / 3) as f64 + nodes[b % 3]) * hp;
                        let w =
                            Vec3::new((rho * phi.cos()) as f32, (rho * phi.sin()) as f32, z as f32);
                        sum += weights[a % 3] * weights[b % 3] * pdf_solid_angle(w);
                    }
                }
                // z decreases with θ: the cell's measure is |hz| · hp per sub-cell.
                out[i * self.n_phi + j] = sum * hz.abs() * hp * sample_count as f64;
            }
        }
        out
    }

    /// Draws `sample_count` samples (`sample(k)` for the k-th; `None` is a sampler's failure and
    /// counts nowhere), histograms them and tests against `pdf_solid_angle`. Directions that are
    /// not finite unit vectors make the test fail.
    pub(crate) fn test(
        &self,
        sample_count: usize,
        mut sample: impl FnMut(usize) -> Option<Vec3>,
        pdf_solid_angle: impl Fn(Vec3) -> f64,
    ) -> Chi2Outcome {
        let mut observed = vec![0.0; self.cell_count()];
        let mut invalid = 0usize;
        let mut first_invalid = None;
        for k in 0..sample_count {
            if let Some(w) = sample(k) {
                if !w.is_finite() || (w.length() - 1.0).abs() > 1e-3 {
                    invalid += 1;
                    first_invalid.get_or_insert(w);
                    continue;
                }
                observed[self.cell(w)] += 1.0;
            }
        }
        let expected = self.expected_counts(sample_count, pdf_solid_angle);
        let mut outcome = chi2_test_labelled(&observed, &expected, |k| self.label(k));
        if invalid > 0 && outcome.failure.is_none() {
            outcome.failure = Some(format!(
                "{invalid} sampled directions were not finite unit vectors (first {:?}), \
                 expected none",
                first_invalid
            ));
        }
        outcome
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;

    fn assert_close(got: f64, want: f64, rel: f64, what: &str) {
        assert!(
            (got - want).abs() <= rel * want.abs().max(1e-300),
            "{what}: expected {want:e}, got {got:e}"
        );
    }

    #[test]
    fn ln_gamma_known_values() {
        assert!(ln_gamma(1.0).abs() < 1e-14 && ln_gamma(2.0).abs() < 1e-14);
        assert_close(ln_gamma(5.0), 24.0f64.ln(), 1e-13, "lnΓ(5)");
        assert_close(ln_gamma(0.5), PI.sqrt().ln(), 1e-13, "lnΓ(1/2)");
        assert_close(ln_gamma(0.1), 2.252_712_651_734_206, 1e-12, "lnΓ(0.1)");
        assert_close(ln_gamma(100.0), 359.134_205_369_575_4, 1e-13, "lnΓ(100)");
    }

    #[test]
    fn incomplete_gamma_known_values() {
        // Q(1, x) = e^{-x}.
        for x in [0.1, 1.0, 2.5, 10.0, 40.0] {
            assert_close(regularized_gamma_q(1.0, x), (-x).exp(), 1e-12, "Q(1, x)");
        }
        // Q(1/2, x) = erfc(√x): erfc(1) = 0.157299207050285, erfc(2) = 0.004677734981047266.
        assert_close(
            regularized_gamma_q(0.5, 1.0),
            0.157_299_207_050_285_1,
            1e-11,
            "Q(½, 1)",
        );
        assert_close(
            regularized_gamma_q(0.5, 4.0),
            0.004_677_734_981_047_266,
            1e-10,
            "Q(½, 4)",
        );
        // Q(2, x) = (1 + x) e^{-x}, on both sides of the series/continued-fraction switch.
        for x in [0.5, 2.9, 3.1, 20.0] {
            assert_close(
                regularized_gamma_q(2.0, x),
                (1.0 + x) * (-x).exp(),
                1e-12,
                "Q(2, x)",
            );
        }
        assert_eq!(regularized_gamma_q(3.0, 0.0), 1.0);
    }

    #[test]
    fn chi_square_critical_values() {
        // Upper 5% points of χ²_k: k = 1: 3.841459, k = 10: 18.307038, k = 100: 124.342113;
        // upper 1% of k = 2: 9.210340 (= −2 ln 0.01).
        let p = |k: f64, x: f64| regularized_gamma_q(0.5 * k, 0.5 * x);
        assert_close(p(1.0, 3.841_459), 0.05, 1e-5, "χ²_1");
        assert_close(p(10.0, 18.307_038), 0.05, 1e-5, "χ²_10");
        assert_close(p(100.0, 124.342_113), 0.05, 1e-5, "χ²_100");
        assert_close(p(2.0, 9.210_340), 0.01, 1e-5, "χ²_2");
    }

    #[test]
    fn sidak_correction() {
        assert_close(sidak_significance(0.01, 1), 0.01, 1e-12, "one test");
        let a = sidak_significance(0.01, 10);
        assert_close(1.0 - (1.0 - a).powi(10), 0.01, 1e-12, "ten tests");
    }

    #[test]
    fn pooling_and_stray_samples() {
        // Low cells are pooled; the statistic is then exact arithmetic.
        let observed = [10.0, 12.0, 1.0, 2.0, 3.0, 0.0];
        let expected = [10.0, 10.0, 2.0, 2.0, 2.0, 0.0];
        let o = chi2_test(&observed, &expected);
        assert_eq!(o.pooled_cells, 3);
        // Cells: 10 vs 10, 12 vs 10, pooled (1+2+3) vs 6 (one group of ≥ 5).
        assert_close(o.statistic, 0.4, 1e-12, "statistic");
        assert_eq!(o.dof, 2);
        assert!(o.failure.is_none());
        let stray = chi2_test(&[10.0, 1.0], &[11.0, 0.0]);
        assert!(
            stray.check(SIGNIFICANCE, 1).is_err(),
            "a sample where pdf = 0 must fail"
        );
    }

    #[test]
    fn uniform_counts_pass_and_biased_counts_fail() {
        // 50 equal cells, uniform integers: passes; with a tilt that puts every cell 1% off its
        // expected count (the first half 1% too likely, the second 1% too unlikely) over 10⁶
        // samples, fails.
        let n = 1_000_000usize;
        let cells = 50usize;
        let mut rng = Rng::new(99, 0);
        let run = |tilt: f64, rng: &mut Rng| {
            let mut observed = vec![0.0; cells];
            for _ in 0..n {
                let u = rng.next_f64() * (1.0 + 0.5 * tilt);
                let k = if u < 1.0 {
                    (u * cells as f64) as usize
                } else {
                    ((u - 1.0) / (0.5 * tilt) * (cells / 2) as f64) as usize
                };
                observed[k.min(cells - 1)] += 1.0;
            }
            let expected = vec![n as f64 / cells as f64; cells];
            chi2_test(&observed, &expected)
        };
        let ok = run(0.0, &mut rng);
        assert!(
            ok.check(SIGNIFICANCE, 2).is_ok(),
            "{:?}",
            ok.check(SIGNIFICANCE, 2)
        );
        let bad = run(0.02, &mut rng);
        assert!(
            bad.check(SIGNIFICANCE, 2).is_err(),
            "a 1% bias passed: {bad:?}"
        );
    }

    #[test]
    fn sphere_grid_integrates_and_bins() {
        let g = SphereGrid::new(8, 16);
        let e = g.expected_counts(1000, |_| 1.0 / (4.0 * PI));
        let total: f64 = e.iter().sum();
        assert_close(total, 1000.0, 1e-9, "∫ 1/(4π) dω");
        // A cosine lobe integrates to 1 over the upper hemisphere (exact for a polynomial in z).
        let e = g.expected_counts(1, |w| (w.z as f64).max(0.0) / PI);
        assert_close(e.iter().sum::<f64>(), 1.0, 1e-6, "∫ cos/π dω");
        assert_eq!(g.cell(Vec3::Z), 0);
        assert_eq!(g.cell(-Vec3::Z) / g.n_phi, g.n_theta - 1);
        assert_eq!(g.cell(Vec3::new(0.0, -1.0, 1e-3).normalize()) % g.n_phi, 12);
    }
}
