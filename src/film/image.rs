//! The resolved image: named planes of `f32` samples.

use super::FilmError;

/// One named plane of an [`Image`]: `width × height` samples, row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    /// The channel name, e.g. `R` or `albedo.G` (layer-prefixed for AOVs).
    pub name: String,
    /// The samples, `width × height` of them.
    pub data: Vec<f32>,
}

/// A width × height image made of named channels: `R`, `G`, `B` (linear radiance) and any AOV
/// layers (`albedo.R`, `normal.X`, `depth.Z`, ...).
///
/// Invariants (checked when channels are added): both dimensions are at least 1, every channel
/// has exactly `width × height` samples, and channel names are unique.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    width: u32,
    height: u32,
    channels: Vec<Channel>,
}

/// The number of pixels of a `width × height` image, if both are nonzero and the count fits.
pub(super) fn pixel_count(width: u32, height: u32) -> Result<usize, FilmError> {
    let count = (width as usize).checked_mul(height as usize);
    match count {
        Some(n) if n > 0 && n <= isize::MAX as usize / 64 => Ok(n),
        _ => Err(FilmError::InvalidSize { width, height }),
    }
}

impl Image {
    /// An image with no channels yet.
    pub fn new(width: u32, height: u32) -> Result<Image, FilmError> {
        pixel_count(width, height)?;
        Ok(Image {
            width,
            height,
            channels: Vec::new(),
        })
    }

    /// An image with channels `R`, `G`, `B` taken from row-major RGB triples.
    pub fn from_rgb(width: u32, height: u32, rgb: &[[f32; 3]]) -> Result<Image, FilmError> {
        let mut image = Image::new(width, height)?;
        for (c, name) in ["R", "G", "B"].into_iter().enumerate() {
            image.push_channel(name, rgb.iter().map(|p| p[c]).collect())?;
        }
        Ok(image)
    }

    /// An image from parts the caller guarantees satisfy the invariants (checked in debug
    /// builds).
    pub(super) fn from_valid_parts(width: u32, height: u32, channels: Vec<Channel>) -> Image {
        debug_assert!(pixel_count(width, height).is_ok());
        debug_assert!(channels
            .iter()
            .all(|c| c.data.len() == width as usize * height as usize));
        debug_assert!(channels
            .iter()
            .enumerate()
            .all(|(i, c)| channels[..i].iter().all(|d| d.name != c.name)));
        Image {
            width,
            height,
            channels,
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The channels, in the order they were added.
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// The channel called `name`, if present.
    pub fn channel(&self, name: &str) -> Option<&Channel> {
        self.channels.iter().find(|c| c.name == name)
    }

    /// Appends a channel; fails if its length is not `width × height` or the name is taken.
    pub fn push_channel(&mut self, name: &str, data: Vec<f32>) -> Result<(), FilmError> {
        let expected = self.width as usize * self.height as usize;
        if data.len() != expected {
            return Err(FilmError::ChannelLength {
                name: name.to_owned(),
                expected,
                found: data.len(),
            });
        }
        if self.channel(name).is_some() {
            return Err(FilmError::DuplicateChannel {
                name: name.to_owned(),
            });
        }
        self.channels.push(Channel {
            name: name.to_owned(),
            data,
        });
        Ok(())
    }

    /// The `R`, `G`, `B` channels as row-major triples.
    pub fn rgb(&self) -> Result<Vec<[f32; 3]>, FilmError> {
        let [r, g, b] = self.rgb_planes()?;
        Ok(r.iter()
            .zip(g)
            .zip(b)
            .map(|((&r, &g), &b)| [r, g, b])
            .collect())
    }

    /// The `R`, `G`, `B` sample planes.
    pub(super) fn rgb_planes(&self) -> Result<[&[f32]; 3], FilmError> {
        let plane = |name: &str| {
            self.channel(name)
                .map(|c| c.data.as_slice())
                .ok_or_else(|| FilmError::MissingChannel {
                    name: name.to_owned(),
                })
        };
        Ok([plane("R")?, plane("G")?, plane("B")?])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_invariants_are_enforced() {
        assert!(Image::new(0, 4).is_err());
        let mut image = Image::new(2, 1).unwrap();
        assert!(matches!(
            image.push_channel("R", vec![0.0; 3]),
            Err(FilmError::ChannelLength {
                expected: 2,
                found: 3,
                ..
            })
        ));
        image.push_channel("R", vec![0.0; 2]).unwrap();
        assert!(matches!(
            image.push_channel("R", vec![0.0; 2]),
            Err(FilmError::DuplicateChannel { .. })
        ));
        assert!(matches!(
            image.rgb(),
            Err(FilmError::MissingChannel { name }) if name == "G"
        ));
    }

    #[test]
    fn rgb_round_trips() {
        let rgb = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]];
        let image = Image::from_rgb(1, 2, &rgb).unwrap();
        assert_eq!(image.rgb().unwrap(), rgb);
        assert_eq!(image.channel("G").unwrap().data, vec![2.0, 5.0]);
    }
}
