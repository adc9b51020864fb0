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
    /// ReSTIR: confidence M (the "c" of GRIS) of the final reservoir a pixel was shaded with,
    /// averaged over the pixel's samples; 0 where the camera ray escaped. Integrators without
    /// reservoirs cannot record it.
    RestirM,
    /// ReSTIR: unbiased contribution weight W of the final reservoir, averaged over the
    /// pixel's samples; 0 without a sample (or for an occluded or discarded one).
    RestirW,
    /// ReSTIR: index (in the light set) of the light the final reservoir of the *last*
    /// iteration selected, or -1 when it had none (averaging ids would be meaningless). Stored
    /// as `f32`, exact for indices below 2²⁴.
    RestirLight,
}

impl Aov {
    /// Every AOV, in the canonical order.
    pub const ALL: [Aov; 6] = [
        Aov::Albedo,
        Aov::Normal,
        Aov::Depth,
        Aov::RestirM,
        Aov::RestirW,
        Aov::RestirLight,
    ];

    /// The name used on the command line (`albedo`, `normal`, `depth`, `m`, `w`, `light`).
    pub fn name(self) -> &'static str {
        match self {
            Aov::Albedo => "albedo",
            Aov::Normal => "normal",
            Aov::Depth => "depth",
            Aov::RestirM => "m",
            Aov::RestirW => "w",
            Aov::RestirLight => "light",
        }
    }

    /// The layer-prefixed channel names this AOV produces in an [`Image`](super::Image) and an
    /// EXR file: `albedo.R/G/B`, `normal.X/Y/Z`, `depth.Z`, `restir.M`, `restir.W`,
    /// `restir.light`.
    pub fn channel_names(self) -> &'static [&'static str] {
        match self {
            Aov::Albedo => &["albedo.R", "albedo.G", "albedo.B"],
            Aov::Normal => &["normal.X", "normal.Y", "normal.Z"],
            Aov::Depth => &["depth.Z"],
            Aov::RestirM => &["restir.M"],
            Aov::RestirW => &["restir.W"],
            Aov::RestirLight => &["restir.light"],
        }
    }

    /// Whether only a ReSTIR integrator (one with reservoirs) can record this AOV.
    pub fn needs_reservoirs(self) -> bool {
        matches!(self, Aov::RestirM | Aov::RestirW | Aov::RestirLight)
    }

    fn bit(self) -> u8 {
        match self {
            Aov::Albedo => 1,
            Aov::Normal => 2,
            Aov::Depth => 4,
            Aov::RestirM => 8,
            Aov::RestirW => 16,
            Aov::RestirLight => 32,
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
    pub const ALL: AovSet = AovSet { bits: 63 };
    /// The AOVs every integrator records (albedo, normal, depth).
    pub const SURFACE: AovSet = AovSet { bits: 7 };
    /// The ReSTIR reservoir AOVs (M, W, light), which need an integrator with reservoirs.
    pub const RESTIR: AovSet = AovSet { bits: 56 };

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

    /// The AOVs in both sets.
    pub fn intersection(self, other: AovSet) -> AovSet {
        AovSet {
            bits: self.bits & other.bits,
        }
    }

    /// The members that need an integrator with reservoirs ([`Aov::needs_reservoirs`]).
    pub fn needing_reservoirs(self) -> AovSet {
        self.intersection(AovSet::RESTIR)
    }

    /// The members in canonical order (albedo, normal, depth, m, w, light).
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
        assert_eq!(all, AovSet::SURFACE);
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
    fn restir_aovs_parse_and_are_told_apart() {
        let set: AovSet = "albedo, M,w,light".parse().unwrap();
        assert_eq!(set.to_string(), "albedo,m,w,light");
        assert_eq!(set.needing_reservoirs(), AovSet::RESTIR);
        let surface: AovSet = "albedo,normal,depth".parse().unwrap();
        assert_eq!(surface, AovSet::SURFACE);
        assert!(surface.needing_reservoirs().is_empty());
        let names: Vec<&str> = AovSet::RESTIR
            .iter()
            .flat_map(|a| a.channel_names().iter().copied())
            .collect();
        assert_eq!(names, ["restir.M", "restir.W", "restir.light"]);
        assert!(Aov::ALL
            .iter()
            .all(|a| a.needs_reservoirs() == AovSet::RESTIR.contains(*a)));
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
