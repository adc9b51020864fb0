//! Perspective cameras (glTF convention: looking down -Z, +Y up, vertical field of view).

use glam::{Affine3A, Vec2, Vec3};

use super::Bounds;

/// A pinhole perspective camera.
#[derive(Clone, Debug)]
pub struct Camera {
    /// The camera's name (glTF camera or node name), used by `--camera NAME`.
    pub name: String,
    /// Camera-to-world transform (rigid; scale is removed by the loader).
    pub world_from_camera: Affine3A,
    /// Vertical field of view in radians.
    pub yfov: f32,
}

impl Camera {
    /// A camera that frames `bounds`: looking at its centre from the +Z side, slightly above,
    /// with a 45° vertical field of view.
    pub fn framing(bounds: &Bounds) -> Camera {
        let yfov = 45f32.to_radians();
        let (center, radius) = if bounds.is_empty() {
            (Vec3::ZERO, 1.0)
        } else {
            (bounds.center(), (0.5 * bounds.diagonal()).max(1e-3))
        };
        let dist = radius / (0.5 * yfov).sin() * 1.05;
        let eye = center + Vec3::new(0.0, 0.35, 1.0).normalize() * dist;
        let view = glam::Mat4::look_at_rh(eye, center, Vec3::Y);
        Camera {
            name: "framing".to_string(),
            world_from_camera: Affine3A::from_mat4(view.inverse()),
            yfov,
        }
    }

    /// The world-space ray (origin, unit direction) through film position `film` in pixels
    /// (x right, y down) of an image `width` × `height`.
    pub fn generate_ray(&self, film: Vec2, width: u32, height: u32) -> (Vec3, Vec3) {
        let aspect = width as f32 / height as f32;
        let tan_half = (0.5 * self.yfov).tan();
        let ndc_x = (2.0 * film.x / width as f32 - 1.0) * aspect * tan_half;
        let ndc_y = (1.0 - 2.0 * film.y / height as f32) * tan_half;
        let dir_camera = Vec3::new(ndc_x, ndc_y, -1.0).normalize();
        let origin = self.world_from_camera.transform_point3(Vec3::ZERO);
        let dir = self
            .world_from_camera
            .transform_vector3(dir_camera)
            .normalize();
        (origin, dir)
    }
}

/// Errors choosing a camera.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// `--camera` named no camera of the scene.
    #[error("no camera `{wanted}` in the scene (cameras: {available})")]
    NotFound {
        /// The name or index asked for.
        wanted: String,
        /// The cameras the scene has, or "none".
        available: String,
    },
}

/// The camera named `wanted` (a name, or an index into `cameras`); with no name, the first
/// camera, or a framing camera of `bounds` when there is none.
pub fn select_camera(
    cameras: &[Camera],
    wanted: Option<&str>,
    bounds: &Bounds,
) -> Result<Camera, CameraError> {
    let Some(wanted) = wanted else {
        return Ok(cameras
            .first()
            .cloned()
            .unwrap_or_else(|| Camera::framing(bounds)));
    };
    if let Some(c) = cameras.iter().find(|c| c.name == wanted) {
        return Ok(c.clone());
    }
    if let Some(c) = wanted.parse::<usize>().ok().and_then(|i| cameras.get(i)) {
        return Ok(c.clone());
    }
    let available = if cameras.is_empty() {
        "none".to_string()
    } else {
        cameras
            .iter()
            .enumerate()
            .map(|(i, c)| format!("{i}: {}", c.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    Err(CameraError::NotFound {
        wanted: wanted.to_string(),
        available,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn select_by_name_index_or_default() {
        let mk = |n: &str| Camera {
            name: n.into(),
            world_from_camera: Affine3A::IDENTITY,
            yfov: 1.0,
        };
        let cams = vec![mk("a"), mk("b")];
        let b = Bounds::EMPTY;
        assert_eq!(select_camera(&cams, Some("b"), &b).unwrap().name, "b");
        assert_eq!(select_camera(&cams, Some("1"), &b).unwrap().name, "b");
        assert_eq!(select_camera(&cams, None, &b).unwrap().name, "a");
        assert_eq!(select_camera(&[], None, &b).unwrap().name, "framing");
        let e = select_camera(&cams, Some("c"), &b).unwrap_err().to_string();
        assert!(e.contains("`c`") && e.contains("0: a, 1: b"), "{e}");
    }

    #[test]
    fn centre_ray_looks_down_minus_z() {
        let cam = Camera {
            name: "c".into(),
            world_from_camera: Affine3A::IDENTITY,
            yfov: 1.0,
        };
        let (o, d) = cam.generate_ray(Vec2::new(50.0, 25.0), 100, 50);
        assert_eq!(o, Vec3::ZERO);
        assert!((d - Vec3::NEG_Z).length() < 1e-6, "{d}");
        // Top edge of the image is at +tan(yfov/2) in y.
        let (_, d) = cam.generate_ray(Vec2::new(50.0, 0.0), 100, 50);
        assert!((d.y / -d.z - (0.5f32).tan()).abs() < 1e-5);
    }
}
