//! Image primitives for the analysis: the `f32` grayscale image type and the operations the
//! trackers are built from.

mod canny;
mod filter;
mod image;

#[cfg(test)]
pub(crate) use canny::tests as canny_test_support;
pub use canny::{CannyEdges, CannyOptions, CannyThresholds, EdgePoint, SubpixelMode, canny};
pub use filter::{
    gaussian_blur, gaussian_kernel, gaussian_radius, reflect101, separable_filter, sobel,
};
pub use image::ImageF32;
