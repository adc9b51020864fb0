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
    /// The part of the radiance estimate (linear RGB) that is emission seen by the camera plus
    /// direct lighting at the first hit ([`FilmSample::direct`](super::FilmSample::direct)).
    Direct,
    /// The rest of the radiance estimate (linear RGB): light that bounced at least once more
    /// before reaching the first hit ([`FilmSample::indirect`](super::FilmSample::indirect)).
    Indirect,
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
    /// ReSTIR GI: confidence M of the final GI (path) reservoir a pixel was shaded with,
    /// averaged over the pixel's samples like [`Aov::RestirM`]. Only integrators with GI
    /// reservoirs can record it.
    RestirGiM,
    /// ReSTIR GI: unbiased contribution weight W of the final GI reservoir, averaged over the
    /// pixel's samples like [`Aov::RestirW`].
    RestirGiW,
}

impl Aov {
    /// Every AOV, in the canonical order.
    pub const ALL: [Aov; 10] = [
        Aov::Albedo,
        Aov::Normal,
        Aov::Depth,
        Aov::Direct,
        Aov::Indirect,
        Aov::RestirM,
        Aov::RestirW,
        Aov::RestirLight,
        Aov::RestirGiM,
        Aov::RestirGiW,
    ];

    /// The name used on the command line (`albedo`, `normal`, `depth`, `direct`, `indirect`,
    /// `m`, `w`, `light`, `gi.m`, `gi.w`).
    pub fn name(self) -> &'static str {
        match self {
            Aov::Albedo => "albedo",
            Aov::Normal => "normal",
            Aov::Depth => "depth",
            Aov::Direct => "direct",
            Aov::Indirect => "indirect",
            Aov::RestirM => "m",
            Aov::RestirW => "w",
            Aov::RestirLight => "light",
            Aov::RestirGiM => "gi.m",
            Aov::RestirGiW => "gi.w",
        }
    }

    /// The layer-prefixed channel names this AOV produces in an [`Image`](super::Image) and an
    /// EXR file: `albedo.R/G/B`, `normal.X/Y/Z`, `depth.Z`, `direct.R/G/B`, `indirect.R/G/B`,
    /// `restir.M`, `restir.W`, `restir.light`, `restir.gi.M`, `restir.gi.W`.
    pub fn channel_names(self) -> &'static [&'static str] {
        match self {
            Aov::Albedo => &["albedo.R", "albedo.G", "albedo.B"],
            Aov::Normal => &["normal.X", "normal.Y", "normal.Z"],
            Aov::Depth => &["depth.Z"],
            Aov::Direct => &["direct.R", "direct.G", "direct.B"],
            Aov::Indirect => &["indirect.R", "indirect.G", "indirect.B"],
            Aov::RestirM => &["restir.M"],
            Aov::RestirW => &["restir.W"],
            Aov::RestirLight => &["restir.light"],
            Aov::RestirGiM => &["restir.gi.M"],
            Aov::RestirGiW => &["restir.gi.W"],
        }
    }

    /// Whether only a ReSTIR integrator (one with reservoirs) can record this AOV: the DI
    /// layers M, W, light and the GI layers gi.m, gi.w.
    pub fn needs_reservoirs(self) -> bool {
        matches!(
            self,
            Aov::RestirM | Aov::RestirW | Aov::RestirLight | Aov::RestirGiM | Aov::RestirGiW
        )
    }

    /// Whether only an integrator with ReSTIR GI reservoirs can record this AOV (gi.m, gi.w).
    pub fn needs_gi(self) -> bool {
        matches!(self, Aov::RestirGiM | Aov::RestirGiW)
    }

    /// The AOV's bit in an [`AovSet`]: its index in [`Aov::ALL`].
    const fn bit(self) -> u16 {
        1 << self as u16
    }
}

/// The canonical names as a comma list, for error messages.
pub(super) fn names_list() -> String {
    Aov::ALL.map(Aov::name).join(", ")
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
    bits: u16,
}

impl AovSet {
    /// No AOVs: the film records radiance only.
    pub const EMPTY: AovSet = AovSet { bits: 0 };
    /// Every AOV.
    pub const ALL: AovSet = AovSet {
        bits: (1 << Aov::ALL.len()) - 1,
    };
    /// The AOVs every integrator records (albedo, normal, depth).
    pub const SURFACE: AovSet = AovSet {
        bits: Aov::Albedo.bit() | Aov::Normal.bit() | Aov::Depth.bit(),
    };
    /// The ReSTIR reservoir AOVs (M, W, light, gi.m, gi.w), which need an integrator with
    /// reservoirs ([`Aov::needs_reservoirs`]).
    pub const RESTIR: AovSet = AovSet {
        bits: Aov::RestirM.bit()
            | Aov::RestirW.bit()
            | Aov::RestirLight.bit()
            | Aov::RestirGiM.bit()
            | Aov::RestirGiW.bit(),
    };
    /// The ReSTIR GI reservoir AOVs (gi.m, gi.w), which need an integrator with GI reservoirs
    /// ([`Aov::needs_gi`]); a subset of [`AovSet::RESTIR`].
    pub const GI: AovSet = AovSet {
        bits: Aov::RestirGiM.bit() | Aov::RestirGiW.bit(),
    };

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

    /// The AOVs of `self` that are not in `other`.
    pub fn difference(self, other: AovSet) -> AovSet {
        AovSet {
            bits: self.bits & !other.bits,
        }
    }

    /// The members that need an integrator with reservoirs ([`Aov::needs_reservoirs`]).
    pub fn needing_reservoirs(self) -> AovSet {
        self.intersection(AovSet::RESTIR)
    }

    /// The members that need an integrator with ReSTIR GI reservoirs ([`Aov::needs_gi`]).
    pub fn needing_gi(self) -> AovSet {
        self.intersection(AovSet::GI)
    }

    /// The members in canonical order (the order of [`Aov::ALL`]).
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
        assert_eq!(
            set.needing_reservoirs(),
            AovSet::RESTIR.difference(AovSet::GI)
        );
        let surface: AovSet = "albedo,normal,depth".parse().unwrap();
        assert_eq!(surface, AovSet::SURFACE);
        assert!(surface.needing_reservoirs().is_empty());
        let names: Vec<&str> = AovSet::RESTIR
            .iter()
            .flat_map(|a| a.channel_names().iter().copied())
            .collect();
        assert_eq!(
            names,
            [
                "restir.M",
                "restir.W",
                "restir.light",
                "restir.gi.M",
                "restir.gi.W"
            ]
        );
        assert!(Aov::ALL
            .iter()
            .all(|a| a.needs_reservoirs() == AovSet::RESTIR.contains(*a)));
    }

    #[test]
    fn gi_and_split_radiance_aovs_parse_and_are_told_apart() {
        let set: AovSet = "GI.W, indirect,gi.m , Direct".parse().unwrap();
        assert_eq!(set.to_string(), "direct,indirect,gi.m,gi.w");
        assert_eq!(set.needing_reservoirs(), AovSet::GI);
        assert_eq!(set.needing_gi(), AovSet::GI);
        assert_eq!(
            set.difference(AovSet::GI).to_string(),
            "direct,indirect",
            "direct and indirect need no reservoirs"
        );
        assert!(set.difference(AovSet::GI).needing_reservoirs().is_empty());
        // GI is the part of RESTIR that only a GI integrator records.
        assert_eq!(AovSet::RESTIR.intersection(AovSet::GI), AovSet::GI);
        assert_eq!(
            AovSet::RESTIR.difference(AovSet::GI).to_string(),
            "m,w,light"
        );
        assert!(Aov::ALL
            .iter()
            .all(|a| a.needs_gi() == AovSet::GI.contains(*a)));
        assert_eq!(
            [Aov::Direct, Aov::Indirect, Aov::RestirGiM, Aov::RestirGiW]
                .map(|a| a.channel_names().join(",")),
            [
                "direct.R,direct.G,direct.B",
                "indirect.R,indirect.G,indirect.B",
                "restir.gi.M",
                "restir.gi.W"
            ]
        );
        // "gi" alone or a DI name with the prefix is not a name.
        for bad in ["gi", "gi.light", "gi.", "restir.gi.M"] {
            assert!(bad.parse::<Aov>().is_err(), "{bad} parsed");
        }
    }

    #[test]
    fn every_name_round_trips_and_sets_match_the_list() {
        for aov in Aov::ALL {
            assert_eq!(aov.name().parse::<Aov>().unwrap(), aov);
            assert_eq!(aov.to_string().to_uppercase().parse::<Aov>().unwrap(), aov);
            assert_eq!(AovSet::EMPTY.with(aov).iter().collect::<Vec<_>>(), [aov]);
        }
        assert_eq!(Aov::ALL.into_iter().collect::<AovSet>(), AovSet::ALL);
        assert_eq!(AovSet::ALL.iter().collect::<Vec<_>>(), Aov::ALL);
        let channels: Vec<&str> = Aov::ALL
            .iter()
            .flat_map(|a| a.channel_names().iter().copied())
            .collect();
        let mut unique = channels.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(
            unique.len(),
            channels.len(),
            "channel names repeat: {channels:?}"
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
        for aov in Aov::ALL {
            assert!(
                err.to_string().contains(aov.name()),
                "the message should list `{aov}`: {err}"
            );
        }
        assert!("albedo,,depth".parse::<AovSet>().is_err());
    }
}
