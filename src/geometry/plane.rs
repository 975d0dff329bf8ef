//! Rays and their intersection with horizontal planes `Z = Z0` (Eq. 8-9 of the article).

use nalgebra::Unit;

use super::{Camera, CameraError, Point2, Point3, Pose, Vector3};

/// A ray `origin + s · direction`, `s >= 0`, in the frame its owner names (usually the world).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Where the ray starts.
    pub origin: Point3,
    /// Unit direction.
    pub direction: Unit<Vector3>,
}

impl Ray {
    /// The world ray through a (distorted) pixel of a camera at `camera_from_world`.
    pub fn through_pixel(
        camera: &Camera,
        camera_from_world: &Pose,
        pixel: Point2,
    ) -> Result<Ray, CameraError> {
        let ray_in_camera = camera.unproject(pixel)?;
        let world_from_camera = camera_from_world.inverse();
        Ok(Ray {
            origin: camera_from_world.centre(),
            direction: Unit::new_normalize(world_from_camera.transform_vector(&ray_in_camera)),
        })
    }

    /// The point at parameter `s`.
    pub fn at(&self, s: f64) -> Point3 {
        self.origin + self.direction.into_inner() * s
    }
}

/// The intersection of a ray with the plane `Z = z0`, or `None` when the ray is parallel to it
/// or the plane is behind the ray's origin.
pub fn intersect_plane_z(ray: &Ray, z0: f64) -> Option<Point3> {
    let dz = ray.direction.z;
    if dz.abs() < 1e-15 {
        return None;
    }
    let s = (z0 - ray.origin.z) / dz;
    if !super::positive(s) {
        return None;
    }
    let mut p = ray.at(s);
    p.z = z0;
    Some(p)
}

/// Eq. (8)-(9) of the article: the world point `(X, Y, Z0)` seen at an *undistorted* pixel
/// `(u, v)` by a camera with intrinsics K and pose `[R | t]`.
///
/// `[X Y Z0]ᵀ = s R⁻¹ K⁻¹ [u v 1]ᵀ − R⁻¹ t`; the third row gives the scale `s`, which is then
/// substituted into the first two. Returns `None` when the ray is parallel to the plane or the
/// plane lies behind the camera.
pub fn reconstruct_on_plane(
    k_inverse: &nalgebra::Matrix3<f64>,
    camera_from_world: &Pose,
    undistorted_pixel: Point2,
    z0: f64,
) -> Option<Point3> {
    let r_inv = camera_from_world.rotation.inverse();
    let a = r_inv * (k_inverse * Vector3::new(undistorted_pixel.x, undistorted_pixel.y, 1.0));
    let b = r_inv * camera_from_world.translation;
    if a.z.abs() < 1e-15 {
        return None;
    }
    let s = (z0 + b.z) / a.z;
    if !super::positive(s) {
        return None;
    }
    Some(Point3::new(s * a.x - b.x, s * a.y - b.y, z0))
}
