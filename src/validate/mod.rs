//! Scoring a measurement against the truth: the two truths (exact, and accelerometer-derived as
//! §5.1.1 of the article), error metrics per target and direction, per pattern type, and the
//! statistics of §6 (Figures 13-16).
//!
//! - [`folders`]: reading a `track` output and a simulated truth folder;
//! - [`provenance`]: what a truth and a track belong to, and the check before scoring;
//! - [`truths`]: the accelerometer-derived truth and the band-pass given to the vision series;
//! - [`metrics`]: RMSE, Eq. (10)-(12), Figure 16's bins, box statistics;
//! - [`validation`]: [`validate`], which scores one test, and the cross-test normalisation;
//! - [`gate`]: the CI gate on a scored test (a threshold on the RMSE against the exact truth)
//!   and its JUnit XML.

pub mod folders;
pub mod gate;
pub mod metrics;
pub mod provenance;
pub mod table;
pub mod truths;
pub mod validation;

pub use folders::{TrackOutput, TruthFolder};
pub use gate::{
    CaseOutcome, GATE_FAILED_EXIT_CODE, Gate, GateCase, GateError, GateReport, JUNIT_FILE,
    ThresholdSpec, Thresholds, junit_xml, report_only, write_junit,
};
pub use metrics::{
    BoxStats, PeakError, Rmse, bin_index, box_stats, normalised, peak_abs, peak_error, rmse,
};
pub use provenance::{PROVENANCE_FILE, Provenance, ProvenanceCheck};
pub use table::{CsvReader, CsvWriter};
pub use validation::{
    METRICS_FILE, MceNormalised, PatternScore, RegionCheck, TargetScore, TargetSeries, TestSummary,
    TileBin, TilePoint, UnscoredTarget, ValidateOptions, Validation, ValidationSeries,
    normalise_by_mce, normalise_by_mce_per_seed, parse_event, parse_mce_percent, tile_bins,
    validate,
};

/// Why a measurement could not be scored. Input errors name the file and, where there is one,
/// the line, target or frame.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    /// A file is missing or unreadable.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// The cause (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// A CSV file lacks a column.
    #[error("{path}: no column {column}")]
    MissingColumn {
        /// The file.
        path: String,
        /// The column.
        column: String,
    },
    /// A CSV row has the wrong number of fields (a truncated or corrupt file).
    #[error("{path}:{line}: expected {expected} fields, found {found} (truncated file?)")]
    FieldCount {
        /// The file.
        path: String,
        /// Line, from 1.
        line: usize,
        /// Fields in the header.
        expected: usize,
        /// Fields in the line.
        found: usize,
    },
    /// A field that does not parse.
    #[error("{path}:{line}: column {column}: {value:?} is not valid")]
    BadValue {
        /// The file.
        path: String,
        /// Line, from 1.
        line: usize,
        /// The column.
        column: String,
        /// The text.
        value: String,
    },
    /// A JSON file that does not parse or lacks a field.
    #[error("{path}: {message}")]
    Json {
        /// The file.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// The measurement names a target the truth does not have.
    #[error("{path}: unknown target {target}: the truth has {known}")]
    UnknownTarget {
        /// The measurement file.
        path: String,
        /// The target.
        target: String,
        /// The truth's target ids.
        known: String,
    },
    /// The measurement has a frame the truth does not.
    #[error("{path}: target {target} has no truth at frame {frame}")]
    FrameNotInTruth {
        /// The truth file.
        path: String,
        /// The target.
        target: String,
        /// The frame.
        frame: usize,
    },
    /// Consistent files that cannot be scored together.
    #[error("{path}: {message}")]
    Invalid {
        /// The file at fault.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// The track and the truth were not made from the same test (or cannot be scored
    /// together at all).
    #[error(
        "the track {track} and the truth {truth} do not belong to the same test: {fields}; {hint}"
    )]
    Mismatch {
        /// The track folder.
        track: String,
        /// The truth folder.
        truth: String,
        /// Each field that differs, with both values.
        fields: String,
        /// What the user can do.
        hint: String,
    },
    /// The same target and frame twice in a measurement file.
    #[error(
        "{path}:{line}: target {target}, frame {frame} again (first at line {first_line}): each target and frame must have one row"
    )]
    DuplicateRow {
        /// The file.
        path: String,
        /// The second row's line.
        line: usize,
        /// The first row's line.
        first_line: usize,
        /// The target.
        target: String,
        /// The frame.
        frame: usize,
    },
    /// The signal processing rejected its input (its message is in this one's, so it is not
    /// also the error's source: a chain printed whole would say it twice).
    #[error("signal processing: {0}")]
    Signal(crate::signal::SignalError),
}

impl From<crate::signal::SignalError> for ValidateError {
    fn from(e: crate::signal::SignalError) -> Self {
        ValidateError::Signal(e)
    }
}
