//! Image primitives for the analysis: the `f32` grayscale image type and the operations the
//! trackers are built from.

mod image;

pub use image::ImageF32;
