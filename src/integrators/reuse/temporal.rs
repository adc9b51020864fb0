//! Stage 4, temporal reuse (Bitterli 2020 §4, Alg. 5 lines 7–10; docs/restir.md §7): the
//! previous iteration's final reservoir at the reprojected pixel is combined with this pixel's
//! reservoir (the canonical input) under the chosen bias correction, its confidence capped at
//! `m_cap` × the canonical confidence (the cap keeps correct MIS weights unbiased). The
//! previous domain is the previous iteration's G-buffer texel, so its target is exact.

use glam::{UVec2, Vec2, Vec3};

use crate::integrators::gbuffer::{self, SimilarityKey};
use crate::sampling::Rng;
use crate::scene::Camera;

use super::frame::ReuseFrame;
use super::mis::ReuseInput;
use super::{PixelReservoir, Resampling};

/// The previous iteration, as temporal reuse reads it.
pub struct History<'a, R: Resampling> {
    /// Its camera.
    pub camera: &'a Camera,
    /// Its G-buffer's similarity keys.
    pub keys: &'a [SimilarityKey],
    /// Its shading domains.
    pub domains: &'a [Option<R::Domain>],
    /// Its final reservoirs.
    pub reservoirs: &'a [PixelReservoir<R::Sample>],
}

/// Stage 4 over the image: `out[p]` is `current[p]` (the canonical input) combined with the
/// history's final reservoir at the reprojected pixel, when that pixel's domain is similar
/// (normal and depth tests); `current[p]` itself otherwise. Returns the MIS shadow rays traced.
pub fn pass<R: Resampling>(
    frame: &ReuseFrame<'_, R>,
    camera: &Camera,
    history: &History<'_, R>,
    current: &[PixelReservoir<R::Sample>],
    out: &mut [PixelReservoir<R::Sample>],
) -> u64 {
    let params = frame.params;
    let (w, h) = (frame.width, frame.height());
    let prev_origin = history
        .camera
        .world_from_camera
        .transform_point3(Vec3::ZERO);
    frame.map_pixels(current, out, &mut [] as &mut [()], |pixel, x, y, domain| {
        let texel = &frame.gbuffer[pixel];
        let pp = reproject(UVec2::new(x, y), history.camera, camera, texel.p, w, h)?;
        let prev_index = (pp.y * w + pp.x) as usize;
        let prev_key = &history.keys[prev_index];
        let expected_depth = texel.p.distance(prev_origin);
        if !gbuffer::similar(
            &frame.keys[pixel],
            prev_key,
            prev_key.depth,
            expected_depth,
            params.normal_threshold,
            params.depth_threshold,
        ) {
            return None;
        }
        let prev_domain = history.domains[prev_index].as_ref()?;
        let (canonical, prev_r) = (&current[pixel], &history.reservoirs[prev_index]);
        let c_c = canonical.reservoir.m;
        let inputs = [
            ReuseInput {
                reservoir: canonical,
                domain,
                confidence: c_c,
            },
            ReuseInput {
                reservoir: prev_r,
                domain: prev_domain,
                confidence: prev_r.reservoir.m.min(params.m_cap * c_c),
            },
        ];
        let keys = [pixel as u64, frame.iteration as u64, R::TEMPORAL_STREAM];
        let (r, rays, _) = frame.combine(&inputs, 1, &mut Rng::for_key(frame.seed, &keys));
        Some((r, rays, ()))
    })
}

/// The pixel of the previous camera's image that saw the world position `p`, for a pixel whose
/// current primary hit is `p` (`pixel` and `camera` are the current ones; the reprojection only
/// depends on `p` and the previous camera, but keeps the current pixel as the fallback-free
/// signature a motion-vector implementation would have). `None` when `p` is behind the previous
/// camera or outside its image.
pub fn reproject(
    pixel: UVec2,
    previous_camera: &Camera,
    camera: &Camera,
    p: Vec3,
    width: u32,
    height: u32,
) -> Option<UVec2> {
    if previous_camera.world_from_camera == camera.world_from_camera
        && previous_camera.yfov == camera.yfov
    {
        // A fixed camera: the same pixel (the primary hit is jittered inside it).
        return (pixel.x < width && pixel.y < height).then_some(pixel);
    }
    let film = project(previous_camera, p, width, height)?;
    if !(film.x >= 0.0 && film.y >= 0.0 && film.x < width as f32 && film.y < height as f32) {
        return None;
    }
    Some(UVec2::new(film.x as u32, film.y as u32))
}

/// Film position (pixels, x right, y down) where `camera` sees `p`: the inverse of
/// [`Camera::generate_ray`]. `None` behind the camera.
pub fn project(camera: &Camera, p: Vec3, width: u32, height: u32) -> Option<Vec2> {
    let local = camera.world_from_camera.inverse().transform_point3(p);
    if local.z >= 0.0 || local.z.is_nan() {
        return None;
    }
    let aspect = width as f32 / height as f32;
    let tan_half = (0.5 * camera.yfov).tan();
    let ndc_x = local.x / -local.z / (aspect * tan_half);
    let ndc_y = local.y / -local.z / tan_half;
    Some(Vec2::new(
        (ndc_x + 1.0) * 0.5 * width as f32,
        (1.0 - ndc_y) * 0.5 * height as f32,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Affine3A, Quat};

    fn camera(translation: Vec3, yaw: f32) -> Camera {
        Camera {
            name: "c".into(),
            world_from_camera: Affine3A::from_rotation_translation(
                Quat::from_rotation_y(yaw),
                translation,
            ),
            yfov: 0.8,
        }
    }

    #[test]
    fn projection_inverts_ray_generation() {
        let cam = camera(Vec3::new(0.3, 1.0, 4.0), 0.2);
        for film in [
            Vec2::new(3.5, 7.25),
            Vec2::new(30.1, 0.5),
            Vec2::new(16.0, 20.0),
        ] {
            let (o, d) = cam.generate_ray(film, 32, 24);
            let got = project(&cam, o + 2.7 * d, 32, 24).expect("in front of the camera");
            assert!(
                (got - film).abs().max_element() < 1e-3,
                "expected film position {film}, got {got}"
            );
        }
        assert!(project(&cam, Vec3::new(0.3, 1.0, 9.0), 32, 24).is_none());
    }

    #[test]
    fn reprojection_follows_a_moving_camera() {
        let prev = camera(Vec3::new(0.0, 0.0, 5.0), 0.0);
        let cur = camera(Vec3::new(0.5, 0.0, 5.0), 0.05);
        let (o, d) = prev.generate_ray(Vec2::new(10.5, 6.5), 32, 24);
        let p = o + 3.0 * d;
        let got = reproject(UVec2::new(0, 0), &prev, &cur, p, 32, 24);
        assert_eq!(got, Some(UVec2::new(10, 6)));
        let fixed = reproject(UVec2::new(4, 5), &cur, &cur, p, 32, 24);
        assert_eq!(fixed, Some(UVec2::new(4, 5)));
    }
}
