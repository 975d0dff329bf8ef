//! The streaming analysis loop shared by real and simulated footage: a frame source (video,
//! image folder, or the renderer's lazy frames) → trackers → pose → reconstruction → sinks.

pub mod output;
pub mod source;

pub use output::StagedDir;
pub use source::{FrameSource, ImageFolder, SourceError, Video, load_gray};
