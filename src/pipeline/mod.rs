//! The streaming analysis loop shared by real and simulated footage: a frame source (video,
//! image folder, or the renderer's lazy frames) → trackers → pose → reconstruction → sinks.

pub mod analysis;
pub mod budget;
pub mod closed_loop;
pub mod output;
pub mod overlay;
pub mod source;
pub mod track;

pub use analysis::{Analysis, AnalysisError, AnalysisOptions, FrameResult, Observation};
pub use closed_loop::{RunError, RunOptions, RunOutput, run_scene};
pub use output::StagedDir;
pub use source::{FrameSource, ImageFolder, Rendered, SourceError, Video, load_gray};
pub use track::{TrackError, TrackOptions, TrackOutput, TrackSummary, track, track_many};
