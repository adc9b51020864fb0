//! Any-hit filters: a safe per-mesh answer to "is this candidate hit opaque?", asked by Embree's
//! intersection and occlusion filter callbacks, so that closest-hit and shadow queries see the
//! same surface (docs/restir.md §14).
//!
//! The module knows nothing of materials: the caller gives [`super::SceneBuilder::add_mesh`] a
//! [`HitFilter`] per mesh that needs one; this file owns the `extern "C"` trampoline that calls
//! it and the per-ray random number it is handed.

use std::ffi::c_void;
use std::panic::{catch_unwind, AssertUnwindSafe};

use super::sys;
use crate::sampling::rng::{fraction_to_f32, mix64};

/// A hit Embree found and asks about before accepting it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CandidateHit {
    /// Which instance (in `add_instance` order).
    pub instance: u32,
    /// Which triangle of the instanced mesh.
    pub prim: u32,
    /// Barycentric coordinate of vertex 1.
    pub u: f32,
    /// Barycentric coordinate of vertex 2.
    pub v: f32,
    /// A uniform number in [0, 1), a hash of the ray (origin, direction), the instance, the
    /// triangle and the barycentrics: the same query always gets the same number (Embree may
    /// ask about one hit more than once), and different rays get independent ones.
    pub u_random: f32,
    /// True when the ray asks for surfaces that stop every ray
    /// ([`super::TraceScene::intersect_covered`]): the filter keeps the hit only where the
    /// surface is fully covered, whatever `u_random` says.
    pub covered_only: bool,
}

/// Decides which hits on a mesh are kept. Called from Embree's traversal on any thread, so it
/// must be `Send + Sync`; it should be cheap. A panic inside counts as "opaque".
pub trait HitFilter: Send + Sync {
    /// True to keep the hit (the ray stops there); false to let the ray pass through.
    fn is_opaque(&self, hit: &CandidateHit) -> bool;
}

/// A filter kept at a stable heap address for Embree's geometry user pointer.
pub(super) struct FilterSlot(pub(super) Box<dyn HitFilter>);

impl FilterSlot {
    /// The user pointer Embree hands back to [`filter_hits`].
    pub(super) fn user_ptr(slot: &FilterSlot) -> *mut c_void {
        slot as *const FilterSlot as *mut c_void
    }
}

/// The random number of a candidate hit (see [`CandidateHit::u_random`]).
pub(super) fn hit_random(
    org: [f32; 3],
    dir: [f32; 3],
    instance: u32,
    prim: u32,
    u: f32,
    v: f32,
) -> f32 {
    let words = [
        u64::from(org[0].to_bits()) | (u64::from(org[1].to_bits()) << 32),
        u64::from(org[2].to_bits()) | (u64::from(dir[0].to_bits()) << 32),
        u64::from(dir[1].to_bits()) | (u64::from(dir[2].to_bits()) << 32),
        u64::from(instance) | (u64::from(prim) << 32),
        u64::from(u.to_bits()) | (u64::from(v.to_bits()) << 32),
    ];
    let h = words
        .iter()
        .fold(0x243f_6a88_85a3_08d3_u64, |h, &w| mix64(h ^ w));
    fraction_to_f32(h)
}

/// Reads lane `i` of a structure-of-arrays packet of `n` lanes: field `field` (in units of 4
/// bytes from the start of the packet, as rtcore_ray.h lays out `RTCRayN` and `RTCHitN`).
///
/// # Safety
/// `base` must point to a packet of at least `(field + 1) · n` 4-byte words and `i < n`.
#[inline]
unsafe fn lane(base: *const u32, n: usize, field: usize, i: usize) -> u32 {
    // SAFETY: the caller guarantees the word is inside the packet.
    unsafe { *base.add(field * n + i) }
}

/// The intersection and occlusion filter of meshes with a [`HitFilter`]: for every valid lane,
/// asks the mesh's filter and clears the lane's `valid` flag (rejects the hit) when it says
/// "not opaque". Never unwinds into Embree: a panic in the filter keeps the hit.
///
/// # Safety
/// Called by Embree only, with `args` valid for this call and its `geometryUserPtr` set by
/// [`super::SceneBuilder::add_mesh`] or [`super::SceneBuilder::add_placed_mesh`] to a
/// [`FilterSlot`] that outlives the scene.
pub(super) unsafe extern "C" fn filter_hits(args: *const sys::RTCFilterFunctionNArguments) {
    if args.is_null() {
        return;
    }
    // SAFETY: Embree passes arguments valid for the duration of the call.
    let args = unsafe { &*args };
    if args.valid.is_null() || args.geometryUserPtr.is_null() || args.ray.is_null() {
        return;
    }
    if args.hit.is_null() {
        return;
    }
    // SAFETY: the user pointer is the FilterSlot registered with this geometry, alive as long
    // as the scene (TraceScene keeps it and drops it after releasing the Embree scenes).
    let slot = unsafe { &*(args.geometryUserPtr as *const FilterSlot) };
    let n = args.N as usize;
    let ray = args.ray as *const u32;
    let hit = args.hit as *const u32;
    for i in 0..n {
        // SAFETY: `valid` holds N ints.
        let valid = unsafe { *args.valid.add(i) };
        if valid == 0 {
            continue;
        }
        // SAFETY: RTCRayN holds 12 fields of N words (org xyz, tnear, dir xyz, time, tfar,
        // mask, id, flags), RTCHitN at least 8 (Ng xyz, u, v, primID, geomID, instID[0]); i < N.
        let (org, dir, id, u, v, prim, instance) = unsafe {
            let f = |k| f32::from_bits(lane(ray, n, k, i));
            (
                [f(0), f(1), f(2)],
                [f(4), f(5), f(6)],
                lane(ray, n, 10, i),
                f32::from_bits(lane(hit, n, 3, i)),
                f32::from_bits(lane(hit, n, 4, i)),
                lane(hit, n, 5, i),
                super::hit_instance(lane(hit, n, 7, i), lane(hit, n, 6, i)),
            )
        };
        let candidate = CandidateHit {
            instance,
            prim,
            u,
            v,
            u_random: hit_random(org, dir, instance, prim, u, v),
            covered_only: id == super::COVERED_ONLY_ID,
        };
        let keep = catch_unwind(AssertUnwindSafe(|| slot.0.is_opaque(&candidate))).unwrap_or(true);
        if !keep {
            // SAFETY: `valid` holds N ints and Embree reads the cleared flag as "rejected".
            unsafe { *args.valid.add(i) = 0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hit_random_is_uniform_and_keyed_by_every_input() {
        // Mean and a 10-bin histogram of numbers for nearby rays (neighbouring pixels' rays
        // differ in a few low bits): mean 1/2 ± 4σ, each bin within 5σ of n/10.
        let n = 100_000usize;
        let mut bins = [0usize; 10];
        let mut sum = 0.0f64;
        for k in 0..n {
            let dir = [0.3 + k as f32 * 1e-6, -1.0, 0.2];
            let x = hit_random([0.0, 1.0, 2.0], dir, 0, 7, 0.25, 0.5);
            assert!((0.0..1.0).contains(&x), "{x}");
            bins[(x * 10.0) as usize] += 1;
            sum += f64::from(x);
        }
        let mean = sum / n as f64;
        let se = (1.0 / 12.0 / n as f64).sqrt();
        assert!(
            (mean - 0.5).abs() < 4.0 * se,
            "mean {mean}, expected 0.5 ± {se}"
        );
        let sd_bin = (n as f64 * 0.1 * 0.9).sqrt();
        for (b, &c) in bins.iter().enumerate() {
            assert!(
                (c as f64 - n as f64 / 10.0).abs() < 5.0 * sd_bin,
                "bin {b}: {c} of {n}"
            );
        }
        let base = hit_random([0.0; 3], [0.0, 0.0, 1.0], 1, 2, 0.1, 0.2);
        assert_eq!(base, hit_random([0.0; 3], [0.0, 0.0, 1.0], 1, 2, 0.1, 0.2));
        for other in [
            hit_random([1e-7, 0.0, 0.0], [0.0, 0.0, 1.0], 1, 2, 0.1, 0.2),
            hit_random([0.0; 3], [0.0, 1e-7, 1.0], 1, 2, 0.1, 0.2),
            hit_random([0.0; 3], [0.0, 0.0, 1.0], 3, 2, 0.1, 0.2),
            hit_random([0.0; 3], [0.0, 0.0, 1.0], 1, 3, 0.1, 0.2),
            hit_random([0.0; 3], [0.0, 0.0, 1.0], 1, 2, 0.1, 0.3),
        ] {
            assert_ne!(base, other);
        }
    }
}
