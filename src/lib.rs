#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod geometry;
pub mod imgproc;
pub mod random;
pub mod render;
pub mod track;
