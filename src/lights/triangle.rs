//! Emissive triangles in world space: the area lights of a scene.

use glam::{Affine3A, Vec2, Vec3};

/// One emissive triangle of one instance, in world space.
///
/// Barycentric coordinates are `(b1, b2)`: the point is `(1 − b1 − b2)·p0 + b1·p1 + b2·p2`, the
/// same convention as Embree's hit `(u, v)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleLight {
    /// World-space vertices.
    pub p: [Vec3; 3],
    /// Unit world-space normal of the front face: the side the glTF winding makes the front
    /// (counter-clockwise, flipped when the instance's transform mirrors). Zero when `area` is 0.
    pub n: Vec3,
    /// World-space area; 0 only when the transform collapses an object-space triangle below
    /// `f32` precision (such a light is never sampled).
    pub area: f32,
    /// Per-vertex texture coordinates of the set the emissive texture reads (zero when the
    /// material has no emissive texture or the mesh lacks that set).
    pub uv: [Vec2; 3],
    /// Index into `Scene::materials`.
    pub material: u32,
    /// Index into `Scene::instances` (Embree's instance id).
    pub instance: u32,
    /// Triangle index within the instance's mesh (Embree's primitive id).
    pub prim: u32,
}

impl TriangleLight {
    /// The world-space triangle `object` placed by `world_from_object`; `mirror` tells whether
    /// the transform's determinant is negative (which swaps the front face's winding).
    pub(crate) fn from_object(
        object: [Vec3; 3],
        world_from_object: &Affine3A,
        mirror: bool,
        uv: [Vec2; 3],
        material: u32,
        instance: u32,
        prim: u32,
    ) -> TriangleLight {
        let p = object.map(|v| world_from_object.transform_point3(v));
        let cross = (p[1] - p[0]).cross(p[2] - p[0]);
        let len = cross.length();
        let (n, area) = if len > 0.0 && len.is_finite() {
            let n = cross / len;
            (if mirror { -n } else { n }, 0.5 * len)
        } else {
            (Vec3::ZERO, 0.0)
        };
        TriangleLight {
            p,
            n,
            area,
            uv,
            material,
            instance,
            prim,
        }
    }

    /// The world position at barycentrics `bary = (b1, b2)`.
    #[inline]
    pub fn position(&self, bary: Vec2) -> Vec3 {
        (1.0 - bary.x - bary.y) * self.p[0] + bary.x * self.p[1] + bary.y * self.p[2]
    }

    /// The interpolated emissive-texture coordinate at barycentrics `bary = (b1, b2)`.
    #[inline]
    pub fn uv_at(&self, bary: Vec2) -> Vec2 {
        (1.0 - bary.x - bary.y) * self.uv[0] + bary.x * self.uv[1] + bary.y * self.uv[2]
    }

    /// Solid angle subtended by the triangle at `q`, by Van Oosterom & Strackee (1983):
    /// `tan(Ω/2) = |a·(b×c)| / (|a||b||c| + (a·b)|c| + (a·c)|b| + (b·c)|a|)` with `a, b, c` the
    /// vectors from `q` to the vertices. 0 when `q` lies in the triangle's plane.
    pub fn solid_angle(&self, q: Vec3) -> f32 {
        let [a, b, c] = self.p.map(|v| (v - q).as_dvec3());
        let (la, lb, lc) = (a.length(), b.length(), c.length());
        let numerator = a.dot(b.cross(c)).abs();
        let denominator = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
        (2.0 * numerator.atan2(denominator)) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_right_triangle(world_from_object: Affine3A) -> TriangleLight {
        let mirror = world_from_object.matrix3.determinant() < 0.0;
        TriangleLight::from_object(
            [Vec3::ZERO, Vec3::X, Vec3::Y],
            &world_from_object,
            mirror,
            [Vec2::ZERO; 3],
            0,
            0,
            0,
        )
    }

    #[test]
    fn normal_follows_winding_and_mirroring() {
        let t = unit_right_triangle(Affine3A::IDENTITY);
        assert_eq!(t.n, Vec3::Z);
        assert!(
            (t.area - 0.5).abs() < 1e-7,
            "area expected 0.5, saw {}",
            t.area
        );

        // Mirroring x keeps the front face on +z (glTF: negative determinant flips winding).
        let m = unit_right_triangle(Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0)));
        assert_eq!(m.n, Vec3::Z, "mirrored front normal");

        // A scale of 2 in x and 3 in y scales the area by 6.
        let s = unit_right_triangle(Affine3A::from_scale(Vec3::new(2.0, 3.0, 1.0)));
        assert!(
            (s.area - 3.0).abs() < 1e-6,
            "scaled area expected 3, saw {}",
            s.area
        );
    }

    #[test]
    fn solid_angle_known_values() {
        // An octant: the triangle (1,0,0), (0,1,0), (0,0,1) seen from the origin spans π/2.
        let t = TriangleLight::from_object(
            [Vec3::X, Vec3::Y, Vec3::Z],
            &Affine3A::IDENTITY,
            false,
            [Vec2::ZERO; 3],
            0,
            0,
            0,
        );
        let omega = t.solid_angle(Vec3::ZERO);
        let expected = std::f32::consts::FRAC_PI_2;
        assert!(
            (omega - expected).abs() < 1e-6,
            "expected {expected}, saw {omega}"
        );
        // In the plane of the triangle: nothing.
        assert!(t.solid_angle(Vec3::new(2.0, -1.0, 0.0)).abs() < 1e-6);
        // Far away it tends to area·|cos|/d².
        let far = unit_right_triangle(Affine3A::IDENTITY);
        let q = Vec3::new(0.0, 0.0, 1000.0);
        let expected = 0.5 / 1.0e6;
        let seen = far.solid_angle(q);
        assert!(
            (seen / expected - 1.0).abs() < 1e-3,
            "expected {expected}, saw {seen}"
        );
    }
}
