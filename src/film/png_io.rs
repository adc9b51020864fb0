//! 8-bit sRGB PNG previews of linear images.
//!
//! Tonemapping is deliberately simple and deterministic: multiply by the exposure, clamp to
//! [0, 1] (NaN becomes 0), apply the sRGB OETF (IEC 61966-2-1), and round to the nearest of the
//! 256 levels. There is no highlight compression: values above 1 after exposure saturate.

use std::path::Path;

use super::image::Image;
use super::FilmError;

/// The sRGB opto-electronic transfer function (linear → encoded) for `linear` in [0, 1]:
/// `12.92·v` below 0.0031308, else `1.055·v^(1/2.4) − 0.055`.
pub fn srgb_oetf(linear: f32) -> f32 {
    if linear <= 0.003_130_8 {
        12.92 * linear
    } else {
        1.055 * linear.powf(1.0 / 2.4) - 0.055
    }
}

/// One linear sample scaled by `exposure`, clamped to [0, 1] (NaN → 0), sRGB-encoded and
/// rounded to 8 bits: 0 → 0, 0.5 → 188, 1 → 255.
pub fn tonemap_to_srgb8(linear: f32, exposure: f32) -> u8 {
    let v = linear * exposure;
    let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    (srgb_oetf(v) * 255.0).round().clamp(0.0, 255.0) as u8
}

/// Writes the `R`, `G`, `B` channels of `image` as an 8-bit RGB PNG tagged sRGB, tonemapped by
/// [`tonemap_to_srgb8`]. `exposure` is a linear scale factor applied first (1 = unchanged);
/// it must be finite and non-negative. Errors name the file.
pub fn write_png(image: &Image, path: impl AsRef<Path>, exposure: f32) -> Result<(), FilmError> {
    let path = path.as_ref();
    if !exposure.is_finite() || exposure < 0.0 {
        return Err(FilmError::InvalidExposure(exposure));
    }
    let [r, g, b] = image.rgb_planes()?;
    let mut bytes = Vec::with_capacity(r.len() * 3);
    for ((&r, &g), &b) in r.iter().zip(g).zip(b) {
        bytes.extend([r, g, b].map(|v| tonemap_to_srgb8(v, exposure)));
    }

    let png_error = |source| FilmError::Png {
        path: path.to_owned(),
        source,
    };
    let mut encoded = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut encoded, image.width(), image.height());
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut writer = encoder.write_header().map_err(png_error)?;
        writer.write_image_data(&bytes).map_err(png_error)?;
        writer.finish().map_err(png_error)?;
    }
    std::fs::write(path, encoded).map_err(|source| FilmError::Io {
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_srgb_values() {
        assert_eq!(tonemap_to_srgb8(0.0, 1.0), 0);
        assert_eq!(tonemap_to_srgb8(1.0, 1.0), 255);
        assert_eq!(tonemap_to_srgb8(0.5, 1.0), 188);
        assert_eq!(tonemap_to_srgb8(0.25, 2.0), 188);
        assert_eq!(tonemap_to_srgb8(0.001, 1.0), 3); // linear segment: 12.92e-3 * 255 = 3.29
        assert_eq!(tonemap_to_srgb8(7.0, 1.0), 255);
        assert_eq!(tonemap_to_srgb8(-1.0, 1.0), 0);
        assert_eq!(tonemap_to_srgb8(f32::NAN, 1.0), 0);
        // the two branches of the OETF meet
        let knee = 0.003_130_8f32;
        let below = 12.92 * knee;
        let above = 1.055 * knee.powf(1.0 / 2.4) - 0.055;
        assert!(
            (below - above).abs() < 1e-5,
            "OETF branches: {below} vs {above}"
        );
    }

    #[test]
    fn writes_a_decodable_png_of_the_right_size() {
        let dir = std::env::temp_dir().join(format!("restir-film-png-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("preview.png");
        let rgb = [
            [0.0, 0.5, 1.0],
            [2.0, -1.0, 0.25],
            [0.001, 0.0, 0.0],
            [1.0, 1.0, 1.0],
            [0.5, 0.5, 0.5],
            [0.0, 0.0, 0.0],
        ];
        let image = Image::from_rgb(3, 2, &rgb).unwrap();
        write_png(&image, &path, 1.0).unwrap();

        let file = std::fs::File::open(&path).unwrap();
        let mut reader = png::Decoder::new(file).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (3, 2));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        let expected: Vec<u8> = vec![
            0, 188, 255, 255, 0, 137, 3, 0, 0, 255, 255, 255, 188, 188, 188, 0, 0, 0,
        ];
        assert_eq!(&buf[..info.buffer_size()], expected.as_slice());

        assert!(matches!(
            write_png(&image, &path, f32::NAN),
            Err(FilmError::InvalidExposure(_))
        ));
        let missing = dir.join("no-such-dir").join("x.png");
        let err = write_png(&image, &missing, 1.0).unwrap_err();
        assert!(
            err.to_string().contains("x.png"),
            "error should name the file: {err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
