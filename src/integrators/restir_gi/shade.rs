//! GI shading: the final reservoir's contribution `f_q(y) · W` (the indirect light of the
//! pixel), with one reconnection shadow ray unless the sample's visibility from this pixel is
//! known (its own sample, or one whose MIS weights traced it); or, where the last spatial pass
//! picked several of its inputs for shading, `Σ_j weight_j · f_q(y_j)` over them (docs/restir.md
//! §10), the reconnection of each traced unless the MIS weights did.

use glam::Vec3;
use rayon::prelude::*;

use crate::integrators::domain::Domain;
use crate::world::World;

use super::shift::GiReservoir;
use crate::integrators::reuse::ShadingPicks;

/// GI shading over the image: every pixel's indirect light into `indirect`, row-major.
/// Returns the rays traced.
pub(crate) fn pass(
    world: &World,
    width: u32,
    domains: &[Option<Domain>],
    reservoirs: &[GiReservoir],
    picks: Option<(&[ShadingPicks], &[GiReservoir])>,
    indirect: &mut [Vec3],
) -> u64 {
    let width = width as usize;
    indirect
        .par_chunks_mut(width)
        .enumerate()
        .map(|(y, row)| {
            let mut rays = 0u64;
            for (x, out) in row.iter_mut().enumerate() {
                let pixel = y * width + x;
                let domain = domains[pixel].as_ref();
                let (l, n) = match picks {
                    Some((picks, sources)) if picks[pixel].count > 0 => {
                        shade_picks(world, domain, &picks[pixel], sources)
                    }
                    _ => shade(world, domain, &reservoirs[pixel]),
                };
                *out = l;
                rays += n;
            }
            rays
        })
        .sum()
}

/// The indirect light of one pixel and the rays traced for it.
pub(crate) fn shade(world: &World, domain: Option<&Domain>, r: &GiReservoir) -> (Vec3, u64) {
    let (Some(domain), Some(y)) = (domain, r.sample()) else {
        return (Vec3::ZERO, 0);
    };
    let big_w = r.reservoir.big_w;
    if !(big_w > 0.0 && big_w.is_finite()) {
        return (Vec3::ZERO, 0);
    }
    let Some(f) = y.contribution_at(domain) else {
        return (Vec3::ZERO, 0);
    };
    // A product that overflows drops the GI part alone, not the pixel's direct light.
    let l = f * big_w;
    let l = if l.is_finite() { l } else { Vec3::ZERO };
    if r.visible {
        return (l, 0);
    }
    let visible = world.visible(domain.p, domain.ng, y.p, y.ng);
    (if visible { l } else { Vec3::ZERO }, 1)
}

/// The indirect light of one pixel from the samples its last spatial pass picked (their
/// reservoirs in `sources`), and the rays traced for it.
fn shade_picks(
    world: &World,
    domain: Option<&Domain>,
    picks: &ShadingPicks,
    sources: &[GiReservoir],
) -> (Vec3, u64) {
    let Some(domain) = domain else {
        return (Vec3::ZERO, 0);
    };
    let (mut l, mut rays) = (Vec3::ZERO, 0);
    for (y, weight, visible) in picks.samples(sources) {
        let Some(f) = y.contribution_at(domain) else {
            continue;
        };
        if !visible {
            rays += 1;
            if !world.visible(domain.p, domain.ng, y.p, y.ng) {
                continue;
            }
        }
        let c = f * weight;
        if c.is_finite() {
            l += c;
        }
    }
    (l, rays)
}
