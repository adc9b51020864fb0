//! Warps from the unit square to shapes and directions, each `sample_*` beside its `pdf_*`
//! (pbrt-v4 `util/sampling.h` vocabulary), an orthonormal [`Frame`], and the power heuristic.
//!
//! Every warp here is total: any `u ∈ [0, 1)²` maps to a valid point, so they return the point
//! itself; the density of that point comes from the matching `pdf_*` function, in the measure
//! its name states. Directions are in a local frame whose +z axis is the pole (the normal).

use std::f32::consts::{FRAC_1_PI, FRAC_PI_2, FRAC_PI_4, PI};

use glam::{Vec2, Vec3};

/// An orthonormal basis `(x, y, z)` with `z` a given unit vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// First tangent.
    pub x: Vec3,
    /// Second tangent (`z × x`).
    pub y: Vec3,
    /// The normal.
    pub z: Vec3,
}

impl Frame {
    /// A right-handed frame around the unit vector `n` (Duff et al. 2017, "Building an
    /// Orthonormal Basis, Revisited": branchless and continuous except across `n.z = 0`'s sign).
    pub fn from_normal(n: Vec3) -> Frame {
        debug_assert!(
            (n.length_squared() - 1.0).abs() < 1e-3,
            "Frame::from_normal needs a unit vector, got {n}"
        );
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let x = Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let y = Vec3::new(b, sign + n.y * n.y * a, -n.y);
        Frame { x, y, z: n }
    }

    /// Coordinates of the world vector `v` in this frame.
    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.x), v.dot(self.y), v.dot(self.z))
    }

    /// The world vector with local coordinates `v`.
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.x * v.x + self.y * v.y + self.z * v.z
    }
}

/// Concentric map of the square onto the unit disk (Shirley and Chiu 1997): area-preserving up
/// to a constant and with low distortion. Density (area measure on the disk):
/// [`pdf_uniform_disk`].
pub fn sample_uniform_disk_concentric(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return Vec2::ZERO;
    }
    let (r, theta) = if o.x.abs() > o.y.abs() {
        (o.x, FRAC_PI_4 * (o.y / o.x))
    } else {
        (o.y, FRAC_PI_2 - FRAC_PI_4 * (o.x / o.y))
    };
    let (s, c) = theta.sin_cos();
    r * Vec2::new(c, s)
}

/// Density of a uniform point on the unit disk, area measure: 1/π.
#[inline]
pub fn pdf_uniform_disk() -> f32 {
    FRAC_1_PI
}

/// A cosine-weighted direction on the +z hemisphere (Malley's method over the concentric disk).
/// Density: [`pdf_cosine_hemisphere`].
pub fn sample_cosine_hemisphere(u: Vec2) -> Vec3 {
    let d = sample_uniform_disk_concentric(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3::new(d.x, d.y, z)
}

/// Solid-angle density of [`sample_cosine_hemisphere`] for a direction with local
/// `cos_theta = ω.z`: cos θ / π above the horizon, 0 below.
#[inline]
pub fn pdf_cosine_hemisphere(cos_theta: f32) -> f32 {
    cos_theta.max(0.0) * FRAC_1_PI
}

/// A uniform direction on the +z hemisphere. Density: [`pdf_uniform_hemisphere`].
pub fn sample_uniform_hemisphere(u: Vec2) -> Vec3 {
    let z = u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (2.0 * PI * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

/// Solid-angle density of [`sample_uniform_hemisphere`]: 1/(2π).
#[inline]
pub fn pdf_uniform_hemisphere() -> f32 {
    0.5 * FRAC_1_PI
}

/// A uniform direction on the unit sphere. Density: [`pdf_uniform_sphere`].
pub fn sample_uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (2.0 * PI * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

/// Solid-angle density of [`sample_uniform_sphere`]: 1/(4π).
#[inline]
pub fn pdf_uniform_sphere() -> f32 {
    0.25 * FRAC_1_PI
}

/// A uniform direction inside the cone of half-angle θ_max around +z, given `cos_theta_max`
/// (clamped to [-1, 1]). Density: [`pdf_uniform_cone`].
pub fn sample_uniform_cone(u: Vec2, cos_theta_max: f32) -> Vec3 {
    let cos_theta_max = cos_theta_max.clamp(-1.0, 1.0);
    let z = (1.0 - u.x) + u.x * cos_theta_max;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (2.0 * PI * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

/// Solid-angle density of [`sample_uniform_cone`] inside the cone: 1 / (2π (1 − cos θ_max)).
/// A degenerate cone (`cos_theta_max ≥ 1`) is a direction, not a density: this returns +∞
/// there, so callers with possibly tiny cones must treat that case as a delta.
#[inline]
pub fn pdf_uniform_cone(cos_theta_max: f32) -> f32 {
    let solid_angle = 2.0 * PI * (1.0 - cos_theta_max.clamp(-1.0, 1.0));
    1.0 / solid_angle
}

/// Area-uniform barycentrics `(b0, b1, b2)` on a triangle (Heitz 2019, "A Low-Distortion Map
/// Between Triangle and Square"); the point is `b0 p0 + b1 p1 + b2 p2`. Density:
/// [`pdf_uniform_triangle`].
pub fn sample_uniform_triangle(u: Vec2) -> Vec3 {
    let (b0, b1) = if u.x < u.y {
        let b0 = 0.5 * u.x;
        (b0, u.y - b0)
    } else {
        let b1 = 0.5 * u.y;
        (u.x - b1, b1)
    };
    Vec3::new(b0, b1, 1.0 - b0 - b1)
}

/// Area-measure density of [`sample_uniform_triangle`] on a triangle of the given `area`
/// (`1 / area`; +∞ for a degenerate triangle).
#[inline]
pub fn pdf_uniform_triangle(area: f32) -> f32 {
    1.0 / area
}

/// Veach's power heuristic (β = 2): the MIS weight of a sample drawn by strategy f, taken `nf`
/// times with density `f_pdf`, against strategy g taken `ng` times with density `g_pdf` (both
/// densities in the same measure). An infinite `f_pdf` weighs 1; two zero densities weigh 0.
#[inline]
pub fn power_heuristic(nf: u32, f_pdf: f32, ng: u32, g_pdf: f32) -> f32 {
    let f = nf as f32 * f_pdf;
    let g = ng as f32 * g_pdf;
    if f.is_infinite() {
        return 1.0;
    }
    let (f2, g2) = (f * f, g * g);
    if f2 + g2 == 0.0 {
        return 0.0;
    }
    if f2.is_infinite() || g2.is_infinite() {
        // Squares overflowed: compare the ratio instead.
        let r = g / f;
        return 1.0 / (1.0 + r * r);
    }
    f2 / (f2 + g2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::{SphereGrid, SIGNIFICANCE};
    use crate::sampling::Rng;

    #[test]
    fn frame_is_orthonormal_and_round_trips() {
        let mut rng = Rng::new(3, 0);
        let mut normals: Vec<Vec3> = (0..2000)
            .map(|_| sample_uniform_sphere(rng.next_vec2()))
            .collect();
        normals.extend([Vec3::Z, -Vec3::Z, Vec3::X, -Vec3::Y]);
        normals.push(Vec3::new(1e-4, 0.0, -1.0).normalize());
        for n in normals {
            let f = Frame::from_normal(n);
            for (name, d) in [
                ("x·y", f.x.dot(f.y)),
                ("x·z", f.x.dot(f.z)),
                ("y·z", f.y.dot(f.z)),
                ("|x|-1", f.x.length() - 1.0),
                ("|y|-1", f.y.length() - 1.0),
                ("handedness", f.x.cross(f.y).dot(f.z) - 1.0),
            ] {
                assert!(d.abs() < 1e-5, "frame of {n}: {name} = {d}, expected 0");
            }
            let v = Vec3::new(0.3, -0.5, 0.8);
            let back = f.to_local(f.to_world(v));
            assert!((back - v).abs().max_element() < 1e-5, "{v} -> {back}");
            assert!((f.to_world(Vec3::Z) - n).abs().max_element() < 1e-6);
        }
    }

    #[test]
    fn disk_and_triangle_stay_inside() {
        let mut rng = Rng::new(4, 0);
        for _ in 0..100_000 {
            let u = rng.next_vec2();
            let d = sample_uniform_disk_concentric(u);
            assert!(d.length_squared() <= 1.0 + 1e-6, "disk point {d} from {u}");
            let b = sample_uniform_triangle(u);
            assert!(
                b.min_element() >= -1e-7 && (b.element_sum() - 1.0).abs() < 1e-6,
                "{b}"
            );
        }
        assert_eq!(sample_uniform_disk_concentric(Vec2::splat(0.5)), Vec2::ZERO);
        assert_eq!(
            sample_uniform_triangle(Vec2::ZERO),
            Vec3::new(0.0, 0.0, 1.0)
        );
    }

    /// Monte Carlo ∫ pdf dω over the sphere with uniform sphere samples; must be 1 within 5σ.
    fn assert_pdf_integrates_to(expected: f64, pdf: impl Fn(Vec3) -> f32, what: &str) {
        let mut rng = Rng::new(11, 0);
        let n = 400_000;
        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let w = sample_uniform_sphere(rng.next_vec2());
            let x = pdf(w) as f64 / pdf_uniform_sphere() as f64;
            sum += x;
            sum2 += x * x;
        }
        let mean = sum / n as f64;
        let sigma = ((sum2 / n as f64 - mean * mean) / n as f64).max(0.0).sqrt();
        assert!(
            (mean - expected).abs() <= 5.0 * sigma + 1e-9,
            "{what}: ∫ pdf dω expected {expected}, Monte Carlo gave {mean} ± {sigma}"
        );
    }

    #[test]
    fn pdfs_integrate_to_one() {
        assert_pdf_integrates_to(1.0, |w| pdf_cosine_hemisphere(w.z), "cosine hemisphere");
        assert_pdf_integrates_to(
            1.0,
            |w| {
                if w.z > 0.0 {
                    pdf_uniform_hemisphere()
                } else {
                    0.0
                }
            },
            "uniform hemisphere",
        );
        assert_pdf_integrates_to(1.0, |_| pdf_uniform_sphere(), "uniform sphere");
        let c = 0.3f32;
        assert_pdf_integrates_to(
            1.0,
            |w| if w.z >= c { pdf_uniform_cone(c) } else { 0.0 },
            "uniform cone",
        );
        // Disk: MC over the square [-1, 1]².
        let mut rng = Rng::new(12, 0);
        let n = 400_000;
        let inside = (0..n)
            .filter(|_| (2.0 * rng.next_vec2() - Vec2::ONE).length_squared() <= 1.0)
            .count();
        let integral = 4.0 * inside as f64 / n as f64 * pdf_uniform_disk() as f64;
        let sigma = 4.0
            * (0.25 * PI as f64 * (1.0 - 0.25 * PI as f64) / n as f64).sqrt()
            * pdf_uniform_disk() as f64;
        assert!(
            (integral - 1.0).abs() < 5.0 * sigma,
            "disk: ∫ pdf dA = {integral}"
        );
    }

    fn run_sphere_chi2(
        name: &str,
        grid: &SphereGrid,
        sample: impl Fn(Vec2) -> Vec3,
        pdf: impl Fn(Vec3) -> f64,
    ) {
        let mut rng = Rng::new(0xC412, 1);
        let n = 500_000;
        let outcome = grid.test(n, |_| Some(sample(rng.next_vec2())), pdf);
        if let Err(msg) = outcome.check(SIGNIFICANCE, 5) {
            panic!("{name}: {msg}");
        }
    }

    #[test]
    fn chi2_direction_warps() {
        // 5 tests, Šidák-corrected significance.
        let grid = SphereGrid::new(16, 32);
        run_sphere_chi2("cosine hemisphere", &grid, sample_cosine_hemisphere, |w| {
            pdf_cosine_hemisphere(w.z) as f64
        });
        run_sphere_chi2(
            "uniform hemisphere",
            &grid,
            sample_uniform_hemisphere,
            |w| {
                if w.z > 0.0 {
                    pdf_uniform_hemisphere() as f64
                } else {
                    0.0
                }
            },
        );
        run_sphere_chi2("uniform sphere", &grid, sample_uniform_sphere, |_| {
            pdf_uniform_sphere() as f64
        });
        // θ_max = π/4 lies on a cell boundary of the 16-row grid, so the pdf's step is resolved.
        let c = FRAC_PI_4.cos();
        run_sphere_chi2(
            "uniform cone",
            &grid,
            |u| sample_uniform_cone(u, c),
            |w| {
                if w.z >= c {
                    pdf_uniform_cone(c) as f64
                } else {
                    0.0
                }
            },
        );
        // A sampler drawn from the wrong density must fail: a cone with a 1% larger solid angle
        // tested against the nominal pdf.
        let c_wrong = 1.0 - 1.01 * (1.0 - c);
        let mut rng = Rng::new(0xC413, 1);
        let outcome = grid.test(
            2_000_000,
            |_| Some(sample_uniform_cone(rng.next_vec2(), c_wrong)),
            |w| {
                if w.z >= c {
                    pdf_uniform_cone(c) as f64
                } else {
                    0.0
                }
            },
        );
        assert!(
            outcome.check(SIGNIFICANCE, 5).is_err(),
            "a 1% too wide cone passed the chi-square test: {outcome:?}"
        );
    }

    #[test]
    fn chi2_triangle_is_area_uniform() {
        use crate::sampling::chi2::chi2_test;
        // Histogram over an n×n grid of the (b1, b2) unit square: the triangle b1 + b2 ≤ 1
        // covers cells below the diagonal fully and diagonal cells exactly by half.
        let n = 24usize;
        let samples = 400_000usize;
        let mut rng = Rng::new(0x7121, 0);
        let mut observed = vec![0.0f64; n * n];
        for _ in 0..samples {
            let b = sample_uniform_triangle(rng.next_vec2());
            let i = ((b.y * n as f32) as usize).min(n - 1);
            let j = ((b.z * n as f32) as usize).min(n - 1);
            observed[i * n + j] += 1.0;
        }
        let cell_area = 1.0 / (n * n) as f64;
        let density = pdf_uniform_triangle(0.5) as f64;
        let expected: Vec<f64> = (0..n * n)
            .map(|k| {
                let (i, j) = (k / n, k % n);
                let frac = match (i + j).cmp(&(n - 1)) {
                    std::cmp::Ordering::Less => 1.0,
                    std::cmp::Ordering::Equal => 0.5,
                    std::cmp::Ordering::Greater => 0.0,
                };
                frac * cell_area * density * samples as f64
            })
            .collect();
        let outcome = chi2_test(&observed, &expected);
        if let Err(msg) = outcome.check(SIGNIFICANCE, 1) {
            panic!("uniform triangle: {msg}");
        }
    }

    #[test]
    fn power_heuristic_cases() {
        assert_eq!(power_heuristic(1, 1.0, 1, 1.0), 0.5);
        assert!((power_heuristic(1, 2.0, 1, 1.0) - 0.8).abs() < 1e-6);
        assert!((power_heuristic(1, 1.0, 3, 1.0) - 0.1).abs() < 1e-6);
        assert_eq!(power_heuristic(1, f32::INFINITY, 1, 5.0), 1.0);
        assert_eq!(power_heuristic(1, 0.0, 1, 0.0), 0.0);
        assert_eq!(power_heuristic(1, 0.0, 1, 2.0), 0.0);
        let big = power_heuristic(1, 1e30, 1, 1e30);
        assert!((big - 0.5).abs() < 1e-6, "overflowing squares: {big}");
        // Weights of the two strategies sum to one.
        let (a, b) = (0.37f32, 2.9f32);
        let s = power_heuristic(2, a, 3, b) + power_heuristic(3, b, 2, a);
        assert!((s - 1.0).abs() < 1e-6, "sum {s}");
    }
}
