//! Target detectors and trackers. Every tracker reports, per target and frame, an image position
//! (distorted pixels, OpenCV convention) and a [`TrackStatus`] that explains itself.

pub mod checkerboard;
pub mod edges;
pub mod klt;

use serde::{Deserialize, Serialize};

/// Which family of algorithms produced a track: the article's exactly, or the project's refined
/// methods. Both always run on the same frames and both are reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// §3 of the article as written: Otsu/Sobel/Harris + quadratic sub-pixel + KLT for
    /// checkerboards, Canny + circular Hough for rings.
    Article,
    /// The project's improvements (saddle-point corners, reference-template tracking, ellipse fits).
    Refined,
}

/// Why a target stopped being tracked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "reason")]
pub enum LostReason {
    /// The target (or its search window) left the image.
    OutOfFrame,
    /// Too few features were found or tracked (corners, ring edges).
    TooFewFeatures {
        /// Features required.
        required: usize,
        /// Features found.
        found: usize,
    },
    /// The contrast in the window fell below what the detector needs.
    LowContrast {
        /// Measured contrast (intensity units of the image).
        contrast: f32,
    },
    /// The forward-backward check or the template residual failed.
    TrackingFailure {
        /// What failed, for the log.
        detail: String,
    },
    /// Not found at its ROI in the reference frame, so never tracked (the analysis reports this
    /// only when told to go on without the target).
    NotDetected {
        /// What the detector said.
        detail: String,
    },
}

/// The state of one target in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "status")]
pub enum TrackStatus {
    /// Position measured in this frame.
    Tracked,
    /// Lost in frame `frame` (the first frame of this loss) for `reason`; positions are NaN from
    /// then on until the target is re-acquired, never frozen or extrapolated.
    Lost {
        /// Why.
        reason: LostReason,
        /// First frame index in which the target was lost.
        frame: usize,
    },
    /// Position measured in this frame, the first after a loss: the lost target was searched for
    /// again (where its neighbours' motion, or its own last position, puts it) and found; the
    /// frames after it are `Tracked`.
    Reacquired {
        /// The first frame of the loss that ended here.
        lost_frame: usize,
    },
}

impl TrackStatus {
    /// True when the position is valid (tracked, or re-acquired in this frame).
    pub fn is_tracked(&self) -> bool {
        matches!(self, TrackStatus::Tracked | TrackStatus::Reacquired { .. })
    }
}

pub mod ellipse;
pub mod rings;
