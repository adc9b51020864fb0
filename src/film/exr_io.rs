//! OpenEXR output of linear images and RGB input of references, through the `exr` crate.
//!
//! Files are written as one single-part scanline image: 32-bit float channels `R`, `G`, `B`
//! and the AOV layers as layer-prefixed channels (`albedo.R`, `normal.X`, `depth.Z`, ...),
//! ZIP-compressed (lossless) in increasing line order, so equal images give identical files.
//!
//! Compression and decompression run on the calling thread (`non_parallel`): the `exr` crate's
//! parallel mode starts a thread pool of its own for each file and drops it without waiting
//! for its threads, which would leave threads running after a render call has returned.

use std::path::Path;

use ::exr::prelude::{
    read, AnyChannel, AnyChannels, Blocks, Compression, Encoding, FlatSamples, Layer,
    LayerAttributes, LineOrder, ReadChannels, ReadLayers, SmallVec, Text, WritableImage,
};

use super::image::Image;
use super::FilmError;

/// Writes every channel of `image` to an EXR file as lossless 32-bit floats (see the module
/// docs for the layout). Errors name the file.
pub fn write_exr(image: &Image, path: impl AsRef<Path>) -> Result<(), FilmError> {
    let path = path.as_ref();
    let mut list = SmallVec::new();
    for channel in image.channels() {
        let name = Text::new_or_none(&channel.name).ok_or_else(|| FilmError::ExrContent {
            path: path.to_owned(),
            reason: format!(
                "channel name `{}` is not representable in EXR",
                channel.name
            ),
        })?;
        list.push(AnyChannel::new(
            name,
            FlatSamples::F32(channel.data.clone()),
        ));
    }
    let encoding = Encoding {
        compression: Compression::ZIP16,
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let layer = Layer::new(
        (image.width() as usize, image.height() as usize),
        LayerAttributes::default(),
        encoding,
        AnyChannels::sort(list),
    );
    ::exr::prelude::Image::from_layer(layer)
        .write()
        .non_parallel()
        .to_file(path)
        .map_err(|source| FilmError::Exr {
            path: path.to_owned(),
            source,
        })
}

/// Reads the `R`, `G`, `B` channels of an EXR file as (width, height, row-major triples).
///
/// Accepts f16, f32 or u32 samples, scanline or tiled files, every compression the `exr` crate
/// decodes, and multi-part files (the first part with all of `R`, `G`, `B` is used; other
/// channels are ignored). The data window is read as the image (its offset is ignored);
/// mip-mapped files give their full-resolution level. Deep data and
/// subsampled RGB channels are errors. Errors name the file.
pub fn read_exr_rgb(path: impl AsRef<Path>) -> Result<(u32, u32, Vec<[f32; 3]>), FilmError> {
    let path = path.as_ref();
    let file = std::fs::File::open(path).map_err(|e| FilmError::Exr {
        path: path.to_owned(),
        source: e.into(),
    })?;
    read_exr_rgb_from(file, path)
}

/// [`read_exr_rgb`] of an opened file; `path` names it in errors.
pub fn read_exr_rgb_from(
    file: std::fs::File,
    path: &Path,
) -> Result<(u32, u32, Vec<[f32; 3]>), FilmError> {
    let content_error = |reason: String| FilmError::ExrContent {
        path: path.to_owned(),
        reason,
    };
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .non_parallel()
        .from_unbuffered(file)
        .map_err(|source| FilmError::Exr {
            path: path.to_owned(),
            source,
        })?;

    let find = |layer: &Layer<AnyChannels<FlatSamples>>, name: &str| {
        layer.channel_data.list.iter().position(|c| c.name.eq(name))
    };
    let Some((layer, [r, g, b])) = image.layer_data.iter().find_map(|layer| {
        Some((
            layer,
            [find(layer, "R")?, find(layer, "G")?, find(layer, "B")?],
        ))
    }) else {
        return Err(content_error(
            "no part has all of the channels R, G, B".into(),
        ));
    };

    let (width, height) = (layer.size.width(), layer.size.height());
    let (Ok(w), Ok(h)) = (u32::try_from(width), u32::try_from(height)) else {
        return Err(content_error(format!("size {width}x{height} is too large")));
    };
    let count = width * height;
    let mut planes = Vec::with_capacity(3);
    for index in [r, g, b] {
        let channel = &layer.channel_data.list[index];
        if channel.sampling.x() != 1 || channel.sampling.y() != 1 {
            return Err(content_error(format!(
                "channel {} is subsampled, which is not supported",
                channel.name
            )));
        }
        let values: Vec<f32> = channel.sample_data.values_as_f32().collect();
        if values.len() != count {
            return Err(content_error(format!(
                "channel {} has {} samples, expected {count}",
                channel.name,
                values.len()
            )));
        }
        planes.push(values);
    }
    let rgb = (0..count)
        .map(|i| [planes[0][i], planes[1][i], planes[2][i]])
        .collect();
    Ok((w, h, rgb))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::film::{rel_mse, Aov, AovSet, Film, FilmSample, ReservoirAovs};
    use ::exr::prelude::f16;
    use glam::Vec3;

    fn temp_dir(tag: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("restir-film-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// A 5x3 film with every AOV, a few samples per pixel (from a reservoir integrator), and
    /// one pixel whose rays all escape.
    fn test_film() -> Film {
        let mut film = Film::new(5, 3, AovSet::ALL).unwrap();
        for y in 0..3 {
            for x in 0..5 {
                for s in 0..3 {
                    let v = (x * 7 + y * 3 + s) as f32 * 0.173;
                    let hit = (x, y) != (4, 2);
                    let radiance = Vec3::new(v, 0.5 * v, 1.0 / (1.0 + v));
                    let direct = radiance * Vec3::new(0.3, 0.6, 0.9);
                    let sample = FilmSample {
                        radiance,
                        albedo: Vec3::new(0.1, 0.2, 0.3) * s as f32,
                        normal: Vec3::new(0.0, 1.0, -(s as f32)).normalize(),
                        depth: hit.then_some(1.0 + v),
                        direct,
                        indirect: radiance - direct,
                    };
                    let reservoirs = ReservoirAovs {
                        m: (1 + s) as f32,
                        w: 0.5 * v,
                        light: Some(x + y),
                        gi_m: (2 + x) as f32,
                        gi_w: 1.0 / (1.0 + v),
                    };
                    film.add_reservoir_sample(x, y, &sample, &reservoirs);
                }
            }
        }
        film
    }

    #[test]
    fn round_trip_is_exact_and_keeps_aov_layers() {
        let dir = temp_dir("exr-roundtrip");
        let path = dir.join("render.exr");
        let image = test_film().image();
        write_exr(&image, &path).unwrap();

        let (w, h, rgb) = read_exr_rgb(&path).unwrap();
        assert_eq!((w, h), (5, 3));
        assert_eq!(rgb, image.rgb().unwrap(), "RGB must round-trip bit-exactly");

        let file = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_file(&path)
            .unwrap();
        let mut names: Vec<String> = file
            .layer_data
            .channel_data
            .list
            .iter()
            .map(|c| c.name.to_string())
            .collect();
        names.sort();
        let mut expected = vec!["R", "G", "B"];
        for aov in Aov::ALL {
            expected.extend(aov.channel_names());
        }
        expected.sort();
        assert_eq!(names, expected);
        for channel in &file.layer_data.channel_data.list {
            let name = channel.name.to_string();
            assert!(
                matches!(channel.sample_data, FlatSamples::F32(_)),
                "{name} should be stored as f32"
            );
            let stored: Vec<f32> = channel.sample_data.values_as_f32().collect();
            let original = &image.channel(&name).unwrap().data;
            // compare bits so the +inf depth of the escaped pixel counts too
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&stored), bits(original), "channel {name} changed");
        }
        let depth = &image.channel("depth.Z").unwrap().data;
        assert_eq!(depth[14], f32::INFINITY, "escaped pixel depth");
        // The split and GI layers hold values (so the bit comparison above is not of zeros).
        let plane = |name: &str| image.channel(name).unwrap().data.clone();
        for name in ["direct.B", "indirect.R", "restir.gi.M", "restir.gi.W"] {
            assert!(
                plane(name).iter().all(|&v| v > 0.0),
                "{name}: {:?}",
                plane(name)
            );
        }
        for c in ["R", "G", "B"] {
            for (i, ((d, ind), r)) in plane(&format!("direct.{c}"))
                .iter()
                .zip(plane(&format!("indirect.{c}")))
                .zip(plane(c))
                .enumerate()
            {
                assert!(
                    (d + ind - r).abs() <= 1e-5 * r,
                    "pixel {i} {c}: {d} + {ind} != {r}"
                );
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn reads_f16_tiled_piz_files_from_other_tools() {
        let dir = temp_dir("exr-f16");
        let path = dir.join("half.exr");
        let (w, h) = (7usize, 4usize);
        let plane =
            |k: f32| -> Vec<f16> { (0..w * h).map(|i| f16::from_f32(i as f32 * k)).collect() };
        let mut list = SmallVec::new();
        list.push(AnyChannel::new("R", FlatSamples::F16(plane(0.5))));
        list.push(AnyChannel::new("G", FlatSamples::F16(plane(0.25))));
        list.push(AnyChannel::new("B", FlatSamples::F16(plane(2.0))));
        list.push(AnyChannel::new("A", FlatSamples::F16(plane(0.0))));
        let encoding = Encoding {
            compression: Compression::PIZ,
            blocks: Blocks::Tiles((4, 4).into()),
            line_order: LineOrder::Unspecified,
        };
        let layer = Layer::new(
            (w, h),
            LayerAttributes::named("beauty"),
            encoding,
            AnyChannels::sort(list),
        );
        ::exr::prelude::Image::from_layer(layer)
            .write()
            .to_file(&path)
            .unwrap();

        let (rw, rh, rgb) = read_exr_rgb(&path).unwrap();
        assert_eq!((rw, rh), (w as u32, h as u32));
        for (i, p) in rgb.iter().enumerate() {
            let expected = [0.5, 0.25, 2.0].map(|k| f16::from_f32(i as f32 * k).to_f32());
            assert_eq!(*p, expected, "pixel {i}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn errors_name_the_file() {
        let dir = temp_dir("exr-errors");
        let missing = dir.join("missing.exr");
        let err = read_exr_rgb(&missing).unwrap_err();
        assert!(matches!(err, FilmError::Exr { .. }), "got {err:?}");
        assert!(err.to_string().contains("missing.exr"), "{err}");

        // a file with only a depth channel has no RGB
        let path = dir.join("depth-only.exr");
        let mut image = Image::new(2, 2).unwrap();
        image.push_channel("Z", vec![1.0; 4]).unwrap();
        write_exr(&image, &path).unwrap();
        let err = read_exr_rgb(&path).unwrap_err();
        assert!(matches!(err, FilmError::ExrContent { .. }), "got {err:?}");
        assert!(err.to_string().contains("depth-only.exr"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn reference_of_another_size_is_an_error() {
        let dir = temp_dir("exr-size");
        let path = dir.join("ref.exr");
        let reference = Image::from_rgb(3, 5, &[[0.5; 3]; 15]).unwrap();
        write_exr(&reference, &path).unwrap();
        let (w, h, rgb) = read_exr_rgb(&path).unwrap();
        let reference = Image::from_rgb(w, h, &rgb).unwrap();
        let render = test_film().image();
        let err = rel_mse(&render, &reference).unwrap_err();
        assert!(
            matches!(
                err,
                FilmError::SizeMismatch {
                    test_width: 5,
                    test_height: 3,
                    reference_width: 3,
                    reference_height: 5
                }
            ),
            "expected a 5x3 vs 3x5 size mismatch, got {err:?}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
