#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod geometry;
pub mod imgproc;
pub mod pose;
pub mod random;
pub mod reconstruct;
pub mod track;
