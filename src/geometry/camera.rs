//! The one camera model: pinhole intrinsics with skew, an image size and OpenCV lens distortion.

use nalgebra::Unit;
use serde::{Deserialize, Serialize};

use super::{Distortion, Matrix3, Point2, Point3, Pose, UndistortError, Vector3, positive};

/// Why a point could not be projected or a pixel unprojected.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// The point is on or behind the camera's image plane (z <= 0 in the camera frame).
    #[error("point is behind the camera (z = {z} m in the camera frame)")]
    BehindCamera {
        /// Depth of the point in the camera frame.
        z: f64,
    },
    /// The lens model could not be inverted at this pixel.
    #[error(transparent)]
    Undistort(#[from] UndistortError),
    /// A physical description that cannot make a camera.
    #[error("invalid physical camera: {reason}")]
    InvalidPhysical {
        /// What is wrong.
        reason: &'static str,
    },
}

/// A camera described the way a data sheet does: focal length and sensor width in millimetres
/// and the recorded resolution. Pixels are square and the principal point is the image centre.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicalCamera {
    /// Focal length in millimetres.
    pub focal_length_mm: f64,
    /// Width of the sensor area that the recorded frame covers, in millimetres.
    pub sensor_width_mm: f64,
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
}

impl PhysicalCamera {
    /// The DJI Zenmuse P1 of the article with its 35 mm lens, recording 3840 x 2160 video.
    pub const ZENMUSE_P1_35MM_4K: PhysicalCamera = PhysicalCamera {
        focal_length_mm: 35.0,
        sensor_width_mm: 35.9,
        width: 3840,
        height: 2160,
    };
}

/// Pinhole intrinsics `K = [fx s cx; 0 fy cy; 0 0 1]`, the image size and the lens distortion.
///
/// Pixel coordinates follow OpenCV: `(0, 0)` is the centre of the top-left pixel, x right, y down.
/// A point in the camera frame `(X, Y, Z)` maps to normalised `(X/Z, Y/Z)`, is distorted, then
/// mapped to pixels by `K`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Skew `s` (`K[0][1]`), pixels; zero for every modern sensor.
    #[serde(default)]
    pub skew: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Lens distortion (OpenCV model).
    #[serde(default)]
    pub distortion: Distortion,
}

impl Camera {
    /// A distortion-free camera with the given intrinsics.
    pub fn pinhole(fx: f64, fy: f64, cx: f64, cy: f64, width: u32, height: u32) -> Camera {
        Camera {
            fx,
            fy,
            cx,
            cy,
            skew: 0.0,
            width,
            height,
            distortion: Distortion::NONE,
        }
    }

    /// A distortion-free camera from a physical description: `fx = fy = f / (sensor width / W)`,
    /// principal point at the image centre `((W - 1) / 2, (H - 1) / 2)` in OpenCV pixel coordinates.
    pub fn from_physical(p: &PhysicalCamera) -> Result<Camera, CameraError> {
        if !positive(p.focal_length_mm) || !positive(p.sensor_width_mm) {
            return Err(CameraError::InvalidPhysical {
                reason: "focal length and sensor width must be positive",
            });
        }
        if p.width == 0 || p.height == 0 {
            return Err(CameraError::InvalidPhysical {
                reason: "resolution must be positive",
            });
        }
        let f = p.focal_length_mm * f64::from(p.width) / p.sensor_width_mm;
        Ok(Camera::pinhole(
            f,
            f,
            (f64::from(p.width) - 1.0) / 2.0,
            (f64::from(p.height) - 1.0) / 2.0,
            p.width,
            p.height,
        ))
    }

    /// The same camera with another lens distortion.
    pub fn with_distortion(mut self, distortion: Distortion) -> Camera {
        self.distortion = distortion;
        self
    }

    /// The intrinsic matrix K.
    pub fn k(&self) -> Matrix3 {
        Matrix3::new(
            self.fx, self.skew, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0,
        )
    }

    /// Normalised image coordinates to pixels through K (no distortion applied here).
    pub fn normalized_to_pixel(&self, n: Point2) -> Point2 {
        Point2::new(
            self.fx * n.x + self.skew * n.y + self.cx,
            self.fy * n.y + self.cy,
        )
    }

    /// Pixels to normalised image coordinates through K⁻¹ (no distortion removed here).
    pub fn pixel_to_normalized(&self, px: Point2) -> Point2 {
        let y = (px.y - self.cy) / self.fy;
        let x = (px.x - self.cx - self.skew * y) / self.fx;
        Point2::new(x, y)
    }

    /// Projects a point in the camera frame to a (distorted) pixel.
    pub fn project(&self, point_in_camera: &Point3) -> Result<Point2, CameraError> {
        if !positive(point_in_camera.z) {
            return Err(CameraError::BehindCamera {
                z: point_in_camera.z,
            });
        }
        let n = Point2::new(
            point_in_camera.x / point_in_camera.z,
            point_in_camera.y / point_in_camera.z,
        );
        Ok(self.normalized_to_pixel(self.distortion.distort(n)))
    }

    /// Projects a world point seen from `camera_from_world` to a (distorted) pixel.
    pub fn project_world(
        &self,
        camera_from_world: &Pose,
        point_in_world: &Point3,
    ) -> Result<Point2, CameraError> {
        self.project(&camera_from_world.transform_point(point_in_world))
    }

    /// The unit ray in the camera frame through a (distorted) pixel.
    pub fn unproject(&self, pixel: Point2) -> Result<Unit<Vector3>, CameraError> {
        let n = self.distortion.undistort(self.pixel_to_normalized(pixel))?;
        Ok(Unit::new_normalize(Vector3::new(n.x, n.y, 1.0)))
    }

    /// Adds lens distortion to an ideal (pinhole) pixel position.
    pub fn distort_pixel(&self, ideal: Point2) -> Point2 {
        self.normalized_to_pixel(self.distortion.distort(self.pixel_to_normalized(ideal)))
    }

    /// Removes lens distortion from a pixel position: the ideal pinhole pixel with the same K.
    pub fn undistort_pixel(&self, distorted: Point2) -> Result<Point2, CameraError> {
        let n = self
            .distortion
            .undistort(self.pixel_to_normalized(distorted))?;
        Ok(self.normalized_to_pixel(n))
    }

    /// The same camera without lens distortion (the model undistorted pixels live in).
    pub fn undistorted(&self) -> Camera {
        self.with_distortion(Distortion::NONE)
    }

    /// True when the pixel lies inside the image (pixel centres 0..W-1, with the half-pixel border).
    pub fn contains(&self, pixel: Point2) -> bool {
        pixel.x >= -0.5
            && pixel.y >= -0.5
            && pixel.x <= f64::from(self.width) - 0.5
            && pixel.y <= f64::from(self.height) - 0.5
    }

    /// Ground sampling distance at depth `depth_m` along the optical axis, metres per pixel.
    pub fn gsd_at_depth(&self, depth_m: f64) -> f64 {
        depth_m / (0.5 * (self.fx + self.fy))
    }

    /// Jacobian of the (distorted) pixel with respect to the point in the camera frame.
    pub fn project_jacobian(
        &self,
        point_in_camera: &Point3,
    ) -> Result<(Point2, nalgebra::Matrix2x3<f64>), CameraError> {
        let z = point_in_camera.z;
        if !positive(z) {
            return Err(CameraError::BehindCamera { z });
        }
        let n = Point2::new(point_in_camera.x / z, point_in_camera.y / z);
        let (d, jd) = self.distortion.distort_with_jacobian(n);
        let jk = nalgebra::Matrix2::new(self.fx, self.skew, 0.0, self.fy);
        let jn = nalgebra::Matrix2x3::new(1.0 / z, 0.0, -n.x / z, 0.0, 1.0 / z, -n.y / z);
        let px = self.normalized_to_pixel(d);
        Ok((px, jk * jd * jn))
    }
}

impl Default for Camera {
    /// The article's camera: a DJI Zenmuse P1 with a 35 mm lens at 3840 x 2160, no distortion.
    fn default() -> Camera {
        Camera::from_physical(&PhysicalCamera::ZENMUSE_P1_35MM_4K)
            .expect("the P1 description is valid")
    }
}
