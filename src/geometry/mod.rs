//! The geometry core shared by the simulator and the analysis: the camera model (intrinsics and
//! OpenCV lens distortion), rigid poses (`camera_from_world`, Eq. 7 of the article) and the
//! intersection of image rays with horizontal planes (Eq. 8-9), and exact planar polygon
//! operations (areas, clipping, a polygon inside a disc).
//!
//! Everything is `f64` and follows the conventions of the README: world Z up with Z = 0 on the
//! platen top, OpenCV camera axes (x right, y down, z forward), pixel (0, 0) at the centre of the
//! top-left pixel.

mod camera;
mod distortion;
mod plane;
mod polygon;
mod pose;

pub use camera::{Camera, CameraError, PhysicalCamera};
pub use distortion::{Distortion, UndistortError};
pub use plane::{Ray, intersect_plane_z, reconstruct_on_plane};
pub use polygon::{
    clip_half_plane, clip_rect, disc_polygon_area, disc_signed_area, polygon_area, signed_area,
};
pub use pose::Pose;

/// A 2-D point (pixels, or normalised image coordinates where the name says so).
pub type Point2 = nalgebra::Point2<f64>;
/// A 3-D point in the frame its name carries (`point_in_world`, `point_in_camera`).
pub type Point3 = nalgebra::Point3<f64>;
/// A 3-D direction or displacement.
pub type Vector3 = nalgebra::Vector3<f64>;
/// A 3 x 3 matrix (intrinsics, rotations).
pub type Matrix3 = nalgebra::Matrix3<f64>;

/// True for a finite or infinite number greater than zero; false for zero, negatives and NaN.
#[inline]
pub fn positive(x: f64) -> bool {
    x > 0.0
}
