//! GI shading: the final reservoir's contribution `f_q(y) · W` (the indirect light of the
//! pixel), with one reconnection shadow ray unless the sample's visibility from this pixel is
//! known (its own sample, or one whose MIS weights traced it).

use glam::Vec3;
use rayon::prelude::*;

use crate::integrators::domain::Domain;
use crate::world::World;

use super::shift::GiReservoir;

/// GI shading over the image: every pixel's indirect light into `indirect`, row-major.
/// Returns the rays traced.
pub(crate) fn pass(
    world: &World,
    width: u32,
    domains: &[Option<Domain>],
    reservoirs: &[GiReservoir],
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
                let (l, n) = shade(world, domains[pixel].as_ref(), &reservoirs[pixel]);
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
