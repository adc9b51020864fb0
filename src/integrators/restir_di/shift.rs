//! ReSTIR DI's sample and its shift for the generic reuse passes ([`crate::integrators::reuse`]).
//!
//! A DI sample is a point on a light (with its emission when it is on a triangle, so that the
//! target at any domain needs no look-up in the light set). Every domain integrates over the
//! same light points, so the shift between domains is the identity with |J| = 1
//! (docs/restir.md §5); only the target changes, `p̂_q(y) = luminance(f_q(y))` with the
//! unshadowed integrand `f_q` of [`Domain::contribution_of`].

use crate::integrators::reuse::{PixelReservoir, Resampling, Shifted};
use crate::lights::{LightPoint, TriangleEmission};
use crate::world::World;

use super::target::Contribution;
use crate::integrators::domain::target_of;
use crate::integrators::domain::Domain;

/// A light point, and its emission when it lies on a triangle light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiSample {
    /// The point.
    pub point: LightPoint,
    /// Its emission (triangle lights), carried with the sample; `None` for punctual lights.
    pub emission: Option<TriangleEmission>,
}

/// One pixel's ReSTIR DI reservoir.
pub type DiReservoir = PixelReservoir<DiSample>;

impl DiReservoir {
    /// The selected light point.
    pub fn light_point(&self) -> Option<LightPoint> {
        self.reservoir.y.map(|s| s.point)
    }

    /// The unshadowed integrand of the sample at `domain` (`None` without a sample or where it
    /// is zero).
    pub(crate) fn contribution_at(
        &self,
        world: &World,
        domain: &Domain,
    ) -> Option<(LightPoint, Contribution)> {
        let y = self.reservoir.y?;
        let c = domain.contribution_of(world, &y.point, y.emission.as_ref())?;
        Some((y.point, c))
    }
}

/// The identity shift over light points, with DI's target.
pub(crate) struct DiShift<'w> {
    /// The world the shadow rays are traced in.
    pub world: &'w World,
    /// Whether a domain's target includes visibility, indexed by its glossiness
    /// ([`super::RestirDiSettings::filtered_at`] of `false`, `true`).
    pub filtered_at: [bool; 2],
}

impl Resampling for DiShift<'_> {
    type Sample = DiSample;
    type Domain = Domain;
    type Eval = Contribution;
    const TEMPORAL_STREAM: u64 = super::STAGE_TEMPORAL;
    const SPATIAL_STREAM: u64 = super::STAGE_SPATIAL;

    fn shift(
        &self,
        y: &DiSample,
        _from: &Domain,
        to: &Domain,
    ) -> Option<Shifted<DiSample, Contribution>> {
        let c = to.contribution_of(self.world, &y.point, y.emission.as_ref())?;
        Some(Shifted {
            sample: *y,
            p_hat: target_of(c.f),
            jacobian: 1.0,
            eval: c,
        })
    }

    fn visible(&self, at: &Domain, shifted: &Shifted<DiSample, Contribution>) -> bool {
        at.visible(self.world, &shifted.sample.point, &shifted.eval)
    }

    fn filtered(&self, domain: &Domain) -> bool {
        self.filtered_at[usize::from(domain.glossy)]
    }
}

#[cfg(test)]
mod tests {
    //! DI's MIS weights sum to one over the domains that can produce a sample: random sets of
    //! real shading domains (primary hits of scenes with diffuse, glossy and metal BSDFs, hard
    //! shadows and punctual lights), random light samples, random confidences, with and without
    //! visibility in the targets. Deterministic and far more sensitive than image statistics.

    use super::*;
    use crate::integrators::reuse::mis::{
        holding_half_seen, random_picks, record_case, UnitSumTally,
    };
    use crate::integrators::reuse::{BiasCorrection, ReuseParams};
    use crate::sampling::Rng;
    use crate::scene::{generate, Scene};
    use glam::Vec2;

    /// Which domains' targets include visibility.
    #[derive(Clone, Copy, Debug, PartialEq)]
    enum Filtering {
        None,
        All,
        /// The glossy ones only (`BsdfStrategy::Auto`).
        Glossy,
    }

    /// `(worst |Σ m_i − 1|, cases off by more than 1e-4, cases checked)` on `scene`.
    fn check(scene: Scene, mode: BiasCorrection, filtering: Filtering) -> (f32, usize, usize) {
        let world = World::new(scene).expect("world");
        let domains = crate::integrators::domain::test_domains(&world);
        let technique = DiShift {
            world: &world,
            filtered_at: match filtering {
                Filtering::None => [false, false],
                Filtering::All => [true, true],
                Filtering::Glossy => [false, true],
            },
        };
        let params = ReuseParams::for_weights(mode);
        let lights = &world.lights;
        let mut rng = Rng::new(2020, 7);
        let mut tally = UnitSumTally::default();
        for _ in 0..4_000 {
            let picked = random_picks(&domains, &mut rng);
            let light = rng.next_below(lights.len() as u32);
            let Some(ls) = lights.sample_point(light, Vec2::new(rng.next_f32(), rng.next_f32()))
            else {
                continue;
            };
            let sample = DiSample {
                point: ls.point,
                emission: lights.emission(&world.scene, &ls.point),
            };
            // The canonical domain must be able to produce the sample.
            let Some(s0) = technique.shift(&sample, picked[0], picked[0]) else {
                continue;
            };
            if technique.filtered(picked[0]) && !technique.visible(picked[0], &s0) {
                continue;
            }
            let reservoirs: Vec<DiReservoir> = picked
                .iter()
                .map(|d| holding_half_seen(&technique, sample, d, d, &mut rng))
                .collect();
            record_case(
                &technique,
                &picked,
                &reservoirs,
                &params,
                &mut rng,
                &mut tally,
            );
        }
        (tally.worst, tally.off, tally.checked)
    }

    #[test]
    fn di_weights_sum_to_one_over_the_supporting_domains() {
        for name in ["cornell_box", "glossy", "punctual_lights"] {
            let scene = || match name {
                "cornell_box" => generate::cornell_box(),
                "glossy" => generate::glossy(),
                _ => generate::punctual_lights(),
            };
            for mode in [BiasCorrection::Talbot, BiasCorrection::Pairwise] {
                for filtering in [Filtering::None, Filtering::All, Filtering::Glossy] {
                    let (worst, off, checked) = check(scene(), mode, filtering);
                    assert!(checked > 500, "{name}: only {checked} cases");
                    assert!(
                        off == 0,
                        "{name}, {mode}, visibility in the targets {filtering:?}: Σ m_i ≠ 1 in \
                         {off} of {checked} cases (worst {worst:.2e}), expected 1 within 1e-4"
                    );
                }
            }
            // The negative control: 1/M weighs domains that cannot produce the sample.
            let (worst, off, checked) = check(scene(), BiasCorrection::None, Filtering::None);
            assert!(
                off > checked / 20,
                "{name}, 1/M: expected Σ m_i ≠ 1 in many cases, got {off} of {checked} \
                 (worst {worst:.2e})"
            );
        }
    }
}
