#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod geometry;
pub mod imgproc;
pub mod motion;
pub mod pipeline;
pub mod pose;
pub mod random;
pub mod reconstruct;
pub mod render;
pub mod report;
pub mod scene;
pub mod signal;
pub mod study;
pub mod survey;
pub mod track;
pub mod validate;
