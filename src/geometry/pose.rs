//! Rigid transforms. A `Pose` named `b_from_a` maps points from frame `a` to frame `b`:
//! `p_b = R p_a + t`. The camera pose of Eq. (7) is `camera_from_world`.

use nalgebra::{Rotation3, Unit};
use serde::{Deserialize, Serialize};

use super::{Matrix3, Point3, Vector3};

/// A rigid transform `p_b = R p_a + t` (rotation then translation), named after the frames it
/// connects: `camera_from_world`, `world_from_roof`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// The rotation R.
    pub rotation: Rotation3<f64>,
    /// The translation t.
    pub translation: Vector3,
}

impl Default for Pose {
    fn default() -> Pose {
        Pose::identity()
    }
}

impl Pose {
    /// The identity transform.
    pub fn identity() -> Pose {
        Pose {
            rotation: Rotation3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// From a rotation and a translation.
    pub fn new(rotation: Rotation3<f64>, translation: Vector3) -> Pose {
        Pose {
            rotation,
            translation,
        }
    }

    /// From OpenCV's `rvec` (axis-angle: direction = axis, norm = angle in radians) and `tvec`.
    pub fn from_axis_angle(rvec: Vector3, tvec: Vector3) -> Pose {
        Pose::new(Rotation3::new(rvec), tvec)
    }

    /// The rotation as OpenCV's `rvec` (axis-angle, angle in [0, π]).
    pub fn axis_angle(&self) -> Vector3 {
        self.rotation.scaled_axis()
    }

    /// From a rotation matrix, re-orthonormalised to the nearest rotation.
    pub fn from_matrix(r: &Matrix3, t: Vector3) -> Pose {
        Pose::new(Rotation3::from_matrix(r), t)
    }

    /// A camera pose `camera_from_world` for a camera at `centre` (world) looking at `target`
    /// with image "up" (−y of the camera) as close as possible to `up`.
    pub fn look_at(centre: &Point3, target: &Point3, up: &Vector3) -> Pose {
        let z = (target - centre).normalize();
        let mut x = z.cross(up);
        if x.norm() < 1e-12 {
            x = z.cross(&Vector3::x()).cross(&z);
        }
        let x = -x.normalize();
        // Image y (down) completes a right-handed frame: y = z × x.
        let y = z.cross(&x);
        let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        let rotation = Rotation3::from_matrix_unchecked(r);
        Pose::new(rotation, -(rotation * centre.coords))
    }

    /// Applies the transform to a point.
    pub fn transform_point(&self, p: &Point3) -> Point3 {
        self.rotation * p + self.translation
    }

    /// Applies only the rotation to a vector.
    pub fn transform_vector(&self, v: &Vector3) -> Vector3 {
        self.rotation * v
    }

    /// The inverse transform (`a_from_b` for `b_from_a`).
    pub fn inverse(&self) -> Pose {
        let r_inv = self.rotation.inverse();
        Pose::new(r_inv, -(r_inv * self.translation))
    }

    /// Composition: `c_from_b.compose(&b_from_a)` is `c_from_a`.
    pub fn compose(&self, b_from_a: &Pose) -> Pose {
        Pose::new(
            self.rotation * b_from_a.rotation,
            self.rotation * b_from_a.translation + self.translation,
        )
    }

    /// For `camera_from_world`: the camera centre in the world frame, `-Rᵀ t`.
    pub fn centre(&self) -> Point3 {
        Point3::from(-(self.rotation.inverse() * self.translation))
    }

    /// The 3 x 4 matrix `[R | t]`.
    pub fn matrix3x4(&self) -> nalgebra::Matrix3x4<f64> {
        let mut m = nalgebra::Matrix3x4::zeros();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(self.rotation.matrix());
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }

    /// Rotation angle between two poses, radians.
    pub fn rotation_angle_to(&self, other: &Pose) -> f64 {
        (self.rotation.inverse() * other.rotation).angle()
    }

    /// A small rotation about a unit axis, as a pose without translation.
    pub fn from_rotation(axis: Unit<Vector3>, angle: f64) -> Pose {
        Pose::new(Rotation3::from_axis_angle(&axis, angle), Vector3::zeros())
    }
}
