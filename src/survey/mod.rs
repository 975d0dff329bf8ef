//! What a real user brings besides the frames: the camera calibration, the surveyed world
//! coordinates of the stationary targets, the moving targets' planes and the initial regions of
//! interest. The simulator writes the same file for its frames.

pub mod file;
pub mod metashape;
pub mod simulated;

pub use file::{FORMAT, Simulation, Survey, SurveyError, SurveyTarget};
pub use simulated::survey_from_scene;
