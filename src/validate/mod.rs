//! Scoring a measurement against the truth: error metrics per target and direction, per pattern
//! type, and the studies of §6 of the article.

pub mod metrics;

pub use metrics::{
    BoxStats, PeakError, Rmse, bin_index, box_stats, normalised, peak_abs, peak_error, rmse,
};
