//! Error metrics between a rendered image and a reference, over the `R`, `G`, `B` channels.

use super::image::Image;
use super::FilmError;

/// The ε in the relative MSE denominator `r² + ε` (the common choice, 10⁻²), which keeps
/// near-black reference pixels from dominating.
pub const REL_MSE_EPSILON: f64 = 1e-2;

/// Root-mean-square error √(mean over pixels and R, G, B of (t − r)²).
///
/// Fails if the images differ in size, lack an RGB channel, or hold a NaN or infinite RGB value.
pub fn rmse(test: &Image, reference: &Image) -> Result<f64, FilmError> {
    let mse = mean_over_rgb(test, reference, |t, r| (t - r) * (t - r))?;
    Ok(mse.sqrt())
}

/// Relative mean squared error: mean over pixels and R, G, B of (t − r)² / (r² + ε) with
/// ε = [`REL_MSE_EPSILON`], `test` against `reference`. Not symmetric in its arguments.
///
/// Fails if the images differ in size, lack an RGB channel, or hold a NaN or infinite RGB value.
pub fn rel_mse(test: &Image, reference: &Image) -> Result<f64, FilmError> {
    mean_over_rgb(test, reference, |t, r| {
        (t - r) * (t - r) / (r * r + REL_MSE_EPSILON)
    })
}

/// The mean of `term(t, r)` over every pixel and RGB channel, summed in `f64` in a fixed
/// (row-major) order so the result is deterministic.
fn mean_over_rgb(
    test: &Image,
    reference: &Image,
    term: impl Fn(f64, f64) -> f64,
) -> Result<f64, FilmError> {
    if test.width() != reference.width() || test.height() != reference.height() {
        return Err(FilmError::SizeMismatch {
            test_width: test.width(),
            test_height: test.height(),
            reference_width: reference.width(),
            reference_height: reference.height(),
        });
    }
    let test_planes = test.rgb_planes()?;
    let reference_planes = reference.rgb_planes()?;
    let width = test.width() as usize;
    let mut sum = 0.0f64;
    let mut count = 0usize;
    for i in 0..width * test.height() as usize {
        for c in 0..3 {
            let t = test_planes[c][i];
            let r = reference_planes[c][i];
            for (which, value) in [("test", t), ("reference", r)] {
                if !value.is_finite() {
                    return Err(FilmError::NonFinite {
                        which,
                        x: (i % width) as u32,
                        y: (i / width) as u32,
                        channel: c,
                        value,
                    });
                }
            }
            sum += term(f64::from(t), f64::from(r));
            count += 1;
        }
    }
    debug_assert!(count > 0, "images have at least one pixel");
    Ok(sum / count as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn rmse_of_known_images() {
        let a = Image::from_rgb(2, 1, &[[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]).unwrap();
        let b = Image::from_rgb(2, 1, &[[1.0, 0.0, 0.0], [1.0, 1.0, 3.0]]).unwrap();
        // squared errors 1, 0, 0, 0, 0, 4 -> mean 5/6
        let expected = (5.0f64 / 6.0).sqrt();
        let seen = rmse(&a, &b).unwrap();
        assert!(
            close(seen, expected),
            "rmse: expected {expected}, saw {seen}"
        );
        assert_eq!(rmse(&a, &a).unwrap(), 0.0);
    }

    #[test]
    fn rel_mse_of_known_images() {
        let test = Image::from_rgb(1, 2, &[[1.5, 0.1, 0.0], [2.0, 2.0, 2.0]]).unwrap();
        let reference = Image::from_rgb(1, 2, &[[1.0, 0.0, 0.0], [2.0, 2.0, 1.0]]).unwrap();
        // terms: 0.25/1.01, 0.01/0.01 (in f32 0.1 is not exact), 0, 0, 0, 1/1.01
        let t01 = f64::from(0.1f32);
        let expected = (0.25 / 1.01 + t01 * t01 / 0.01 + 1.0 / 1.01) / 6.0;
        let seen = rel_mse(&test, &reference).unwrap();
        assert!(
            close(seen, expected),
            "relMSE: expected {expected}, saw {seen}"
        );
    }

    #[test]
    fn size_mismatch_and_non_finite_are_errors() {
        let a = Image::from_rgb(2, 1, &[[0.0; 3]; 2]).unwrap();
        let b = Image::from_rgb(1, 2, &[[0.0; 3]; 2]).unwrap();
        assert!(matches!(
            rmse(&a, &b),
            Err(FilmError::SizeMismatch {
                test_width: 2,
                reference_width: 1,
                ..
            })
        ));
        let nan = Image::from_rgb(2, 1, &[[0.0; 3], [0.0, f32::NAN, 0.0]]).unwrap();
        assert!(matches!(
            rel_mse(&a, &nan),
            Err(FilmError::NonFinite {
                which: "reference",
                x: 1,
                y: 0,
                channel: 1,
                ..
            })
        ));
    }
}
