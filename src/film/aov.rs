//! Arbitrary output variables: the auxiliary channels a film can record beside radiance.

use std::fmt;
use std::str::FromStr;

use super::FilmError;

/// One auxiliary channel group recorded beside radiance, averaged over a pixel's samples like
/// the colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Aov {
    /// Surface albedo (linear RGB) at the camera ray's first hit; 0 where the ray escapes.
    Albedo,
    /// World-space shading normal (XYZ) at the first hit; 0 where the ray escapes. The mean of
    /// unit normals is not renormalised.
    Normal,
    /// Camera-ray distance to the first hit (world units), averaged over the samples that hit;
    /// `+inf` for a pixel none of whose samples hit anything.
    Depth,
}

impl Aov {
    /// Every AOV, in the canonical order.
    pub const ALL: [Aov; 3] = [Aov::Albedo, Aov::Normal, Aov::Depth];

    /// The name used on the command line (`albedo`, `normal`, `depth`) and as the EXR layer.
    pub fn name(self) -> &'static str {
        match self {
            Aov::Albedo => "albedo",
            Aov::Normal => "normal",
            Aov::Depth => "depth",
        }
    }

    /// The layer-prefixed channel names this AOV produces in an [`Image`](super::Image) and an
    /// EXR file: `albedo.R/G/B`, `normal.X/Y/Z`, `depth.Z`.
    pub fn channel_names(self) -> &'static [&'static str] {
        match self {
            Aov::Albedo => &["albedo.R", "albedo.G", "albedo.B"],
            Aov::Normal => &["normal.X", "normal.Y", "normal.Z"],
            Aov::Depth => &["depth.Z"],
        }
    }

    fn bit(self) -> u8 {
        match self {
            Aov::Albedo => 1,
            Aov::Normal => 2,
            Aov::Depth => 4,
        }
    }
}

impl fmt::Display for Aov {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Aov {
    type Err = FilmError;

    /// Parses one AOV name, ignoring surrounding whitespace and ASCII case.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let name = s.trim();
        Aov::ALL
            .into_iter()
            .find(|aov| aov.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| FilmError::UnknownAov {
                name: name.to_owned(),
            })
    }
}

/// A set of [`Aov`]s, parsed from a comma-separated list such as `"albedo,normal,depth"`.
///
/// The empty (or all-whitespace) string is the empty set; an empty item inside a list
/// (`"albedo,,depth"`) or an unknown name is an error. Repeated names are allowed and count once.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct AovSet {
    bits: u8,
}

impl AovSet {
    /// No AOVs: the film records radiance only.
    pub const EMPTY: AovSet = AovSet { bits: 0 };
    /// Every AOV.
    pub const ALL: AovSet = AovSet { bits: 7 };

    /// Whether `aov` is in the set.
    pub fn contains(self, aov: Aov) -> bool {
        self.bits & aov.bit() != 0
    }

    /// The set with `aov` added.
    pub fn with(self, aov: Aov) -> AovSet {
        AovSet {
            bits: self.bits | aov.bit(),
        }
    }

    /// Adds `aov` to the set.
    pub fn insert(&mut self, aov: Aov) {
        *self = self.with(aov);
    }

    /// Whether the set has no AOVs.
    pub fn is_empty(self) -> bool {
        self.bits == 0
    }

    /// The members in canonical order (albedo, normal, depth).
    pub fn iter(self) -> impl Iterator<Item = Aov> {
        Aov::ALL.into_iter().filter(move |&aov| self.contains(aov))
    }
}

impl FromIterator<Aov> for AovSet {
    fn from_iter<I: IntoIterator<Item = Aov>>(iter: I) -> Self {
        iter.into_iter().fold(AovSet::EMPTY, AovSet::with)
    }
}

impl fmt::Display for AovSet {
    /// The canonical comma list, e.g. `albedo,depth` (empty for the empty set).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, aov) in self.iter().enumerate() {
            if i > 0 {
                f.write_str(",")?;
            }
            f.write_str(aov.name())?;
        }
        Ok(())
    }
}

impl FromStr for AovSet {
    type Err = FilmError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.trim().is_empty() {
            return Ok(AovSet::EMPTY);
        }
        s.split(',').map(Aov::from_str).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_comma_lists() {
        let all: AovSet = "albedo,normal,depth".parse().unwrap();
        assert_eq!(all, AovSet::ALL);
        let some: AovSet = " Depth , albedo,depth".parse().unwrap();
        assert!(some.contains(Aov::Albedo) && some.contains(Aov::Depth));
        assert!(!some.contains(Aov::Normal));
        assert_eq!(some.to_string(), "albedo,depth");
        assert_eq!("".parse::<AovSet>().unwrap(), AovSet::EMPTY);
        assert_eq!(
            AovSet::ALL.to_string().parse::<AovSet>().unwrap(),
            AovSet::ALL
        );
    }

    #[test]
    fn unknown_names_are_errors_that_name_them() {
        let err = "albedo,specular".parse::<AovSet>().unwrap_err();
        assert!(
            matches!(&err, FilmError::UnknownAov { name } if name == "specular"),
            "expected UnknownAov(specular), got {err:?}"
        );
        assert!(err.to_string().contains("specular"));
        assert!("albedo,,depth".parse::<AovSet>().is_err());
    }
}
