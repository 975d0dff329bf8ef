//! Scoring a `track` output against a truth folder: per target and direction against both
//! truths, per pattern type (Figures 13, 15), the test's average for Figure 14 (Eq. 11-12),
//! tile size against peak displacement (Figure 16), the time-base check, the effect of the
//! filter's phase, and the camera trajectory (Figure 10).
//!
//! [`validate`] computes a [`Validation`] (written as `metrics.json`, read back by the report)
//! and the [`ValidationSeries`] behind the figures (written as `series.csv`, `regions.csv` and
//! `camera.csv`). `validate` and `run` add `junit.xml` beside them: the CI gate's verdict on the
//! scores ([`super::gate`]).

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::Path;

use serde::{Deserialize, Deserializer, Serialize};

use super::folders::{TrackOutput, TruthFolder};
use super::metrics::{BoxStats, PeakError, Rmse, box_stats, peak_abs, peak_error, rmse};
use super::provenance::{self, ProvenanceCheck};
use super::table::CsvWriter;
use super::truths::{accelerometer_displacement, band_pass_like_truth, fill_gaps, sample_at};
use super::{ValidateError, bin_index};
use crate::signal::{FilterPhase, GroundTruthOptions, estimate_offset};

/// Reads a number that may have been written as `null` (serde_json writes NaN so) back as NaN.
pub fn nan_or_number<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn nan_pair<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    let v = <[Option<f64>; 2]>::deserialize(d)?;
    Ok(v.map(|x| x.unwrap_or(f64::NAN)))
}

fn nan_triple<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let v = <[Option<f64>; 3]>::deserialize(d)?;
    Ok(v.map(|x| x.unwrap_or(f64::NAN)))
}

/// Options of [`validate`].
#[derive(Debug, Clone)]
pub struct ValidateOptions {
    /// The §5.1.1 pipeline (and the band-pass given to the vision series); its `phase` is the
    /// zero-phase/causal choice. The other phase is always computed too, for the comparison in
    /// [`RegionCheck`].
    pub ground_truth: GroundTruthOptions,
    /// The reference frame of the vision data (`None`: `summary.json`'s, else the first frame).
    pub reference_frame: Option<usize>,
    /// Added to the vision time stamps before the accelerometer truth is sampled at them, s
    /// (0: the stamps as they are, the exposure start of each frame).
    pub time_offset_s: f64,
    /// Band-passes given to the vision series (and to the exact truth for the truth gap): 3
    /// (default) matches the truth, whose displacement has been through the band-pass three
    /// times (acceleration, velocity, displacement; filtering commutes with integration); 1 is
    /// the literal reading of §5.2. See [`super::truths`].
    pub vision_filter_passes: usize,
    /// Largest offset searched by the cross-correlation check, s.
    pub max_lag_s: f64,
    /// Bin width of Figure 16 (the article: 0.1, i.e. 10 %).
    pub bin_width: f64,
    /// The test's intensity, % of MCE_R (`None`: parsed from the truth's description).
    pub mce_r_percent: Option<f64>,
    /// The earthquake the test belongs to, for Eq. (11)-(12) (`None`: from the description).
    pub event: Option<String>,
    /// Score a track whose provenance says it was made from another scene, seed or frame rate
    /// than the truth (real footage against a truth made elsewhere); the mismatch is kept in
    /// [`Validation::provenance`]. See [`super::provenance`].
    pub allow_mismatch: bool,
}

impl Default for ValidateOptions {
    fn default() -> Self {
        ValidateOptions {
            ground_truth: GroundTruthOptions::default(),
            reference_frame: None,
            time_offset_s: 0.0,
            vision_filter_passes: 3,
            max_lag_s: 0.5,
            bin_width: 0.1,
            mce_r_percent: None,
            event: None,
            allow_mismatch: false,
        }
    }
}

/// The intensity in a description such as `"MID 15: 2010 Ferndale, station 89486, 100% MCE_R"`:
/// the number before the first `% MCE`.
pub fn parse_mce_percent(description: &str) -> Option<f64> {
    let i = description.find("% MCE")?;
    let head = &description[..i];
    let start = head
        .rfind(|c: char| !(c.is_ascii_digit() || c == '.'))
        .map(|j| j + 1)
        .unwrap_or(0);
    head[start..].parse().ok()
}

/// The event in a description `"MID NN: <event>, <station>, ..."`: the text between the first
/// `": "` and the next comma (the whole description when it has no such shape).
pub fn parse_event(description: &str) -> String {
    let rest = description
        .split_once(": ")
        .map(|(_, r)| r)
        .unwrap_or(description);
    rest.split(',').next().unwrap_or(rest).trim().to_string()
}

/// The scores of one target in one direction.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TargetScore {
    /// Target id.
    pub target: String,
    /// Pattern group (`Type 3_R`, ...).
    pub pattern: String,
    /// Roof region.
    pub region: u32,
    /// `X` or `Y`.
    pub direction: String,
    /// Checkerboard tile side D, m (`None` for rings).
    pub tile_m: Option<f64>,
    /// The pattern's feature size (tile side, narrowest ring band) in pixels of the nominal
    /// camera, from the truth folder (`None` where it does not give it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feature_px: Option<f64>,
    /// A black-and-white checkerboard (Figure 16's population).
    pub black_and_white: bool,
    /// The raw vision series against the exact truth.
    pub exact: Rmse,
    /// Eq. (10) against the exact truth.
    pub exact_peak: Option<PeakError>,
    /// The band-passed vision series against the accelerometer-derived truth (the article's
    /// comparison).
    pub accel: Rmse,
    /// Eq. (10) against the accelerometer-derived truth.
    pub accel_peak: Option<PeakError>,
    /// The band-passed exact truth against the accelerometer-derived truth at the same samples:
    /// the error of the accelerometer truth itself at this target (sensor position, sensor
    /// noise and bias, tilt, integration).
    pub truth_gap: Rmse,
    /// Δ_GT,max: the accelerometer truth's peak magnitude over the compared frames, m.
    #[serde(deserialize_with = "nan_or_number")]
    pub peak_truth_m: f64,
}

/// One pattern group's statistics (Figures 13 and 15).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PatternScore {
    /// Pattern group.
    pub pattern: String,
    /// Targets of this pattern.
    pub targets: usize,
    /// Mean RMSE against the accelerometer truth, X and Y, m (Figure 13).
    #[serde(deserialize_with = "nan_pair")]
    pub mean_accel_m: [f64; 2],
    /// Mean RMSE against the exact truth, X and Y, m.
    #[serde(deserialize_with = "nan_pair")]
    pub mean_exact_m: [f64; 2],
    /// Box statistics of the RMSEs against the accelerometer truth, X and Y values together as
    /// in Figure 15, m.
    pub box_accel: Option<BoxStats>,
    /// The same against the exact truth, m.
    pub box_exact: Option<BoxStats>,
}

/// What Figure 14 needs of one test.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TestSummary {
    /// Test (scene) name.
    pub test: String,
    /// Earthquake event.
    pub event: String,
    /// Intensity, % of MCE_R.
    pub mce_r_percent: Option<f64>,
    /// Achieved peak input acceleration, X and Y, g.
    pub pia_g: [f64; 2],
    /// Average RMSE over the pattern groups (mean of the groups' means), X and Y, against the
    /// accelerometer truth, m.
    #[serde(deserialize_with = "nan_pair")]
    pub avg_rmse_accel_m: [f64; 2],
    /// The same against the exact truth, m.
    #[serde(deserialize_with = "nan_pair")]
    pub avg_rmse_exact_m: [f64; 2],
}

/// One point of Figure 16.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TilePoint {
    /// Test name.
    pub test: String,
    /// Target id.
    pub target: String,
    /// `X` or `Y`.
    pub direction: String,
    /// D / Δ_GT,max.
    pub ratio: f64,
    /// RMSE / Δ_GT,max (against the accelerometer truth).
    pub normalised_rmse: f64,
}

/// One box of Figure 16.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TileBin {
    /// `X` or `Y`.
    pub direction: String,
    /// Lower edge of the bin (ratio).
    pub lo: f64,
    /// Upper edge.
    pub hi: f64,
    /// Statistics of the normalised RMSEs in it.
    pub stats: BoxStats,
}

/// Figure 16's boxes: the points of each direction binned by ratio into bins of `width`.
pub fn tile_bins(points: &[TilePoint], width: f64) -> Vec<TileBin> {
    let mut groups: BTreeMap<(String, usize), Vec<f64>> = BTreeMap::new();
    for p in points {
        if let Some(b) = bin_index(p.ratio, width) {
            groups
                .entry((p.direction.clone(), b))
                .or_default()
                .push(p.normalised_rmse);
        }
    }
    groups
        .into_iter()
        .filter_map(|((direction, b), v)| {
            Some(TileBin {
                direction,
                lo: b as f64 * width,
                hi: (b + 1) as f64 * width,
                stats: box_stats(&v)?,
            })
        })
        .collect()
}

/// One point of Figure 14: a test's PIA and average RMSE in one direction, each divided by the
/// same quantity of the 100 % MCE_R test of the same event (Eq. 11-12).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MceNormalised {
    /// Test name.
    pub test: String,
    /// Event.
    pub event: String,
    /// `X` or `Y`.
    pub direction: String,
    /// Intensity, % MCE_R.
    pub mce_r_percent: f64,
    /// Eq. (11).
    pub normalised_pia: f64,
    /// Eq. (12), against the accelerometer truth.
    pub normalised_rmse: f64,
    /// Eq. (12) with the exact truth's RMSE.
    pub normalised_rmse_exact: f64,
}

/// Eq. (11)-(12) over several tests: each test with a known intensity is normalised by the test
/// of the same event at 100 % MCE_R (within 0.5 %); events without one are left out.
pub fn normalise_by_mce(tests: &[TestSummary]) -> Vec<MceNormalised> {
    let mut out = Vec::new();
    for t in tests {
        let Some(p) = t.mce_r_percent else { continue };
        let Some(base) = tests.iter().find(|b| {
            b.event == t.event && b.mce_r_percent.is_some_and(|m| (m - 100.0).abs() < 0.5)
        }) else {
            continue;
        };
        for (d, name) in ["X", "Y"].iter().enumerate() {
            out.push(MceNormalised {
                test: t.test.clone(),
                event: t.event.clone(),
                direction: name.to_string(),
                mce_r_percent: p,
                normalised_pia: super::normalised(t.pia_g[d], base.pia_g[d]),
                normalised_rmse: super::normalised(t.avg_rmse_accel_m[d], base.avg_rmse_accel_m[d]),
                normalised_rmse_exact: super::normalised(
                    t.avg_rmse_exact_m[d],
                    base.avg_rmse_exact_m[d],
                ),
            });
        }
    }
    out
}

/// [`normalise_by_mce`] over the tests of several seeds: each test against the 100 % MCE_R test
/// of its own seed. With more than one seed each point's test name carries its seed
/// (`"MID 7 (seed 2)"`).
pub fn normalise_by_mce_per_seed(tests: &[(u64, TestSummary)]) -> Vec<MceNormalised> {
    let mut seeds: Vec<u64> = tests.iter().map(|(s, _)| *s).collect();
    seeds.sort_unstable();
    seeds.dedup();
    let mut out = Vec::new();
    for &seed in &seeds {
        let same: Vec<TestSummary> = tests
            .iter()
            .filter(|(s, _)| *s == seed)
            .map(|(_, t)| t.clone())
            .collect();
        for mut n in normalise_by_mce(&same) {
            if seeds.len() > 1 {
                n.test = format!("{} (seed {seed})", n.test);
            }
            out.push(n);
        }
    }
    out
}

/// The time-base and filter-phase checks of one region and direction.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RegionCheck {
    /// Region.
    pub region: u32,
    /// `X` or `Y`.
    pub direction: String,
    /// The channel taken as the truth (Table 5).
    pub channel: String,
    /// Targets of the region in the vision data.
    pub targets: usize,
    /// Offset of the region's mean band-passed vision series behind the accelerometer truth by
    /// cross-correlation, s (positive: the vision lags).
    #[serde(deserialize_with = "nan_or_number")]
    pub vision_lag_s: f64,
    /// The normalised correlation at that offset.
    #[serde(deserialize_with = "nan_or_number")]
    pub vision_correlation: f64,
    /// The offset the truth folder predicts: minus the mean, over the region's targets and the
    /// frames, of (the instant the target's centre was exposed − the vision time stamp − the time
    /// offset), s. A rolling shutter and the exposure make it a few milliseconds negative (the
    /// stamps are exposure starts); with a matching `time_offset_s` it is 0.
    #[serde(deserialize_with = "nan_or_number")]
    pub expected_lag_s: f64,
    /// Offset of the zero-phase accelerometer truth behind the region's exact motion (the mean
    /// of its targets' exact displacement), s.
    #[serde(deserialize_with = "nan_or_number")]
    pub zero_phase_lag_s: f64,
    /// The same for the causal pipeline, s.
    #[serde(deserialize_with = "nan_or_number")]
    pub causal_lag_s: f64,
    /// RMSE of the zero-phase accelerometer truth against the region's exact motion, m.
    #[serde(deserialize_with = "nan_or_number")]
    pub zero_phase_truth_rmse_m: f64,
    /// The same for the causal pipeline, m.
    #[serde(deserialize_with = "nan_or_number")]
    pub causal_truth_rmse_m: f64,
    /// Mean over the region's targets of the vision RMSE against the zero-phase truth (vision
    /// band-passed zero-phase), m.
    #[serde(deserialize_with = "nan_or_number")]
    pub zero_phase_vision_rmse_m: f64,
    /// The same with both filters causal, m.
    #[serde(deserialize_with = "nan_or_number")]
    pub causal_vision_rmse_m: f64,
}

/// The estimated camera trajectory against the true one (Figure 10).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CameraScore {
    /// Frames with both a pose and a truth.
    pub frames: usize,
    /// RMSE of the estimated camera centre, world X, Y, Z, m.
    #[serde(deserialize_with = "nan_triple")]
    pub centre_rmse_m: [f64; 3],
    /// Largest excursion of the true centre from its first frame, X, Y, Z, m.
    #[serde(deserialize_with = "nan_triple")]
    pub truth_excursion_m: [f64; 3],
}

/// The filter settings, as written.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FilterInfo {
    /// `zero-phase` or `causal`.
    pub phase: String,
    /// Butterworth order per edge.
    pub order: usize,
    /// Band edges, Hz.
    pub band_hz: [f64; 2],
    /// Baseline samples.
    pub baseline_samples: usize,
    /// Taper, s.
    pub taper_s: f64,
    /// Zero padding, s.
    pub pad_s: f64,
    /// Band-passes given to the vision series.
    pub vision_passes: usize,
}

/// The file a scored folder keeps its [`Validation`] in.
pub const METRICS_FILE: &str = "metrics.json";

/// The whole score of one test: `metrics.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Validation {
    /// `shaketrack`.
    pub tool: String,
    /// Version of the tool that scored.
    pub version: String,
    /// The truth's seed.
    pub seed: u64,
    /// Test (scene) name.
    pub test: String,
    /// The scene file.
    pub scene: String,
    /// The track output folder.
    pub track_dir: String,
    /// The truth folder.
    pub truth_dir: String,
    /// `summary.json`'s method, if any.
    pub track_method: Option<String>,
    /// The reference frame.
    pub reference_frame: usize,
    /// First and last frame scored.
    pub frames: [usize; 2],
    /// Frame rate of the vision data, Hz.
    pub frame_rate_hz: f64,
    /// Offset added to the vision time stamps, s.
    pub time_offset_s: f64,
    /// The filter of §5.1.1.
    pub filter: FilterInfo,
    /// Per target and direction.
    pub targets: Vec<TargetScore>,
    /// Per pattern group.
    pub patterns: Vec<PatternScore>,
    /// The test's averages for Figure 14.
    pub summary: TestSummary,
    /// Figure 16's points.
    pub tile_points: Vec<TilePoint>,
    /// Figure 16's boxes.
    pub tile_bins: Vec<TileBin>,
    /// Time-base and filter-phase checks.
    pub regions: Vec<RegionCheck>,
    /// Camera trajectory.
    pub camera: Option<CameraScore>,
    /// How the track's and the truth's provenance compared (absent in scores written before it
    /// existed).
    #[serde(default)]
    pub provenance: ProvenanceCheck,
    /// The truth's moving targets that the track has no row for, in the truth's order: not in
    /// [`Validation::targets`], so not in any mean; the CI gate ([`super::gate`]) fails on them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unscored: Vec<UnscoredTarget>,
    /// What makes a comparison less meaningful than it looks (printed by `validate` and `run`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// A moving target of the truth that a track does not measure at all (no row in
/// `displacements.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnscoredTarget {
    /// Target id.
    pub target: String,
    /// Pattern group (`Type 3_R`, ...).
    pub pattern: String,
    /// Roof region (`None` where the truth gives none).
    pub region: Option<u32>,
}

/// The series behind the figures, all on the vision frames.
#[derive(Debug, Clone, Default)]
pub struct ValidationSeries<'a> {
    /// Frame numbers.
    pub frames: &'a [usize],
    /// Frame times (exposure start), s.
    pub time_s: &'a [f64],
    /// Per target.
    pub targets: Vec<TargetSeries<'a>>,
    /// Per region: number and [zero-phase truth x, y, causal truth x, y, exact mean x, y].
    pub regions: Vec<(u32, [Vec<f64>; 6])>,
    /// The phase of the accelerometer truth the targets are scored against (`regions`' first
    /// or second pair).
    pub phase: FilterPhase,
    /// Camera centre per frame: estimated (track) and true, X, Y, Z.
    pub camera: [Vec<f64>; 6],
}

/// One target's series (its accelerometer truth is its region's, in [`ValidationSeries::regions`]).
#[derive(Debug, Clone)]
pub struct TargetSeries<'a> {
    /// Target id.
    pub id: String,
    /// Its region.
    pub region: u32,
    /// The measured X and Y displacement (the track's).
    pub vision: [&'a [f64]; 2],
    /// The same band-passed like the accelerometer truth.
    pub vision_bp: [Vec<f64>; 2],
    /// The exact truth, X and Y.
    pub exact: [Vec<f64>; 2],
}

impl ValidationSeries<'_> {
    /// The accelerometer truth of `region` in the scored phase, X and Y.
    pub fn accel(&self, region: u32) -> Option<[&[f64]; 2]> {
        let (_, c) = self.regions.iter().find(|(r, _)| *r == region)?;
        let k = match self.phase {
            FilterPhase::ZeroPhase => 0,
            FilterPhase::Causal => 2,
        };
        Some([&c[k], &c[k + 1]])
    }
}

fn nanmean(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v.filter(|x| x.is_finite()) {
        s += x;
        n += 1;
    }
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn phase_name(p: FilterPhase) -> &'static str {
    match p {
        FilterPhase::ZeroPhase => "zero-phase",
        FilterPhase::Causal => "causal",
    }
}

/// Scores `track` against `truth`. `progress(done, total)` is called once per target scored.
pub fn validate<'a>(
    track: &'a TrackOutput,
    truth: &TruthFolder,
    options: &ValidateOptions,
    mut progress: impl FnMut(usize, usize),
) -> Result<(Validation, ValidationSeries<'a>), ValidateError> {
    let provenance = provenance::check(
        track.provenance.as_ref(),
        &track.dir,
        truth.provenance.as_ref(),
        &truth.dir,
        options.allow_mismatch,
    )?;
    let disp_path = track.dir.join("displacements.csv").display().to_string();
    let truth_targets_path = truth.dir.join("targets.csv").display().to_string();
    let n = track.frames.len();
    let reference = options
        .reference_frame
        .unwrap_or_else(|| track.reference_frame());
    let gt = &options.ground_truth;
    let other = GroundTruthOptions {
        phase: match gt.phase {
            FilterPhase::ZeroPhase => FilterPhase::Causal,
            FilterPhase::Causal => FilterPhase::ZeroPhase,
        },
        ..gt.clone()
    };
    let (zp_opts, causal_opts) = match gt.phase {
        FilterPhase::ZeroPhase => (gt, &other),
        FilterPhase::Causal => (&other, gt),
    };
    let times: &[f64] = &track.time_s;
    let sample_times: Vec<f64> = times.iter().map(|t| t + options.time_offset_s).collect();

    // Exact truth per measured target, relative to the reference frame.
    struct Scored<'a, 't> {
        m: &'a super::folders::MeasuredTarget,
        region: u32,
        info: &'t super::folders::TargetInfo,
        exact: [Vec<f64>; 2],
        /// Mean of (exposure instant − sampled vision time), s.
        delay_s: f64,
    }
    let mut scored = Vec::new();
    // The largest horizontal displacement from rest of a scored target at the reference frame.
    let mut moving_at_reference_m = 0.0f64;
    for m in &track.targets {
        let listed = truth.target_info(&m.id);
        if let Some(info) = listed
            && info.mount != "roof"
        {
            return Err(ValidateError::Invalid {
                path: disp_path.clone(),
                message: format!(
                    "target {} is a {} target: only moving (roof) targets are scored",
                    m.id, info.mount
                ),
            });
        }
        let Some(tt) = truth.targets.get(&m.id) else {
            return Err(ValidateError::UnknownTarget {
                path: disp_path.clone(),
                target: m.id.clone(),
                known: truth.target_order.join(" "),
            });
        };
        let info = listed.ok_or_else(|| ValidateError::Invalid {
            path: truth.dir.join("truth.json").display().to_string(),
            message: format!("target {} is not in the targets list", m.id),
        })?;
        let region = info.region.ok_or_else(|| ValidateError::Invalid {
            path: truth.dir.join("truth.json").display().to_string(),
            message: format!("roof target {} has no region", m.id),
        })?;
        let at = |k: usize| -> Result<usize, ValidateError> {
            tt.sample(k).ok_or(ValidateError::FrameNotInTruth {
                path: truth_targets_path.clone(),
                target: m.id.clone(),
                frame: k,
            })
        };
        let d_ref = tt.displacement[at(reference)?];
        moving_at_reference_m = moving_at_reference_m.max(d_ref[0].hypot(d_ref[1]));
        let mut ex = vec![0.0; n];
        let mut ey = vec![0.0; n];
        let mut delay = 0.0;
        for (i, &k) in track.frames.iter().enumerate() {
            let j = at(k)?;
            let d = tt.displacement[j];
            ex[i] = d[0] - d_ref[0];
            ey[i] = d[1] - d_ref[1];
            delay += tt.time_s[j] - sample_times[i];
        }
        scored.push(Scored {
            m,
            region,
            info,
            exact: [ex, ey],
            delay_s: delay / n as f64,
        });
    }

    // Accelerometer truth per region, both phases, at the vision sample times.
    let mut regions: Vec<u32> = scored.iter().map(|s| s.region).collect();
    regions.sort_unstable();
    regions.dedup();
    let mut region_truth: BTreeMap<u32, ([String; 2], [Vec<f64>; 4])> = BTreeMap::new();
    for &r in &regions {
        let (cx, cy) = truth
            .comparison_channels(r)
            .ok_or_else(|| ValidateError::Invalid {
                path: truth.dir.join("truth.json").display().to_string(),
                message: format!("region {r} has no X and Y accelerometer channel"),
            })?;
        let mut series: [Vec<f64>; 4] = Default::default();
        for (j, ch) in [&cx, &cy].into_iter().enumerate() {
            let acc = truth.acc.get(ch).ok_or_else(|| ValidateError::Invalid {
                path: truth.dir.join("accelerometers.csv").display().to_string(),
                message: format!("no column {ch}_m_s2 (region {r}'s channel)"),
            })?;
            for (k, opts) in [zp_opts, causal_opts].into_iter().enumerate() {
                let d = accelerometer_displacement(acc, truth.acc_dt_s, opts)?;
                series[2 * k + j] = sample_at(&d, truth.acc_start_s, truth.acc_dt_s, &sample_times);
            }
        }
        region_truth.insert(r, ([cx, cy], series));
    }
    let pick = |r: u32, dir: usize, phase: FilterPhase| -> &Vec<f64> {
        let s = &region_truth[&r].1;
        match phase {
            FilterPhase::ZeroPhase => &s[dir],
            FilterPhase::Causal => &s[2 + dir],
        }
    };

    // Per target and direction.
    let mut out = ValidationSeries {
        frames: &track.frames,
        time_s: times,
        targets: Vec::with_capacity(scored.len()),
        regions: Vec::new(),
        phase: gt.phase,
        camera: Default::default(),
    };
    let mut scores = Vec::new();
    // (region, dir) -> RMSE of each target in the causal and the zero phase.
    let mut region_other_rmse: BTreeMap<(u32, usize), Vec<f64>> = BTreeMap::new();
    let mut region_zp_rmse: BTreeMap<(u32, usize), Vec<f64>> = BTreeMap::new();
    let total = scored.len();
    for (ti, s) in scored.iter().enumerate() {
        let mut vision_bp: [Vec<f64>; 2] = Default::default();
        for dir in 0..2 {
            let v = if dir == 0 { &s.m.x } else { &s.m.y };
            let bp =
                band_pass_like_truth(v, times, truth.acc_dt_s, gt, options.vision_filter_passes)?;
            let bp_other = band_pass_like_truth(
                v,
                times,
                truth.acc_dt_s,
                &other,
                options.vision_filter_passes,
            )?;
            let acc_truth = pick(s.region, dir, gt.phase);
            let acc_other = pick(s.region, dir, other.phase);
            let exact = &s.exact[dir];
            let exact_bp = band_pass_like_truth(
                exact,
                times,
                truth.acc_dt_s,
                gt,
                options.vision_filter_passes,
            )?;
            // Δ_GT,max over the samples where the vision is finite (the compared span).
            let compared: Vec<f64> = acc_truth
                .iter()
                .zip(v)
                .map(|(t, m)| if m.is_finite() { *t } else { f64::NAN })
                .collect();
            let peak = peak_abs(&compared);
            let score = TargetScore {
                target: s.m.id.clone(),
                pattern: s.info.group(),
                region: s.region,
                direction: ["X", "Y"][dir].into(),
                tile_m: s.info.tile_m,
                feature_px: s.info.feature_px,
                black_and_white: s.info.black_and_white,
                exact: rmse(v, exact),
                exact_peak: peak_error(v, exact),
                accel: rmse(&bp, acc_truth),
                accel_peak: peak_error(&bp, &compared),
                truth_gap: rmse(&exact_bp, acc_truth),
                peak_truth_m: peak,
            };
            let other_rmse = rmse(&bp_other, acc_other).value;
            let (zp_r, causal_r) = match gt.phase {
                FilterPhase::ZeroPhase => (score.accel.value, other_rmse),
                FilterPhase::Causal => (other_rmse, score.accel.value),
            };
            region_zp_rmse
                .entry((s.region, dir))
                .or_default()
                .push(zp_r);
            region_other_rmse
                .entry((s.region, dir))
                .or_default()
                .push(causal_r);
            vision_bp[dir] = bp;
            scores.push(score);
        }
        out.targets.push(TargetSeries {
            id: s.m.id.clone(),
            region: s.region,
            vision: [&s.m.x, &s.m.y],
            vision_bp,
            exact: Default::default(), // moved in below
        });
        progress(ti + 1, total);
    }

    // Regions: the time-base check and the phase comparison.
    let max_lag = ((options.max_lag_s * track_rate(times)).round() as usize).max(1);
    let dt_v = 1.0 / track_rate(times);
    let mut checks = Vec::new();
    for &r in &regions {
        let members: Vec<&Scored> = scored.iter().filter(|s| s.region == r).collect();
        let mut rcols: [Vec<f64>; 6] = Default::default();
        for dir in 0..2 {
            let zp = pick(r, dir, FilterPhase::ZeroPhase);
            let causal = pick(r, dir, FilterPhase::Causal);
            let exact_mean: Vec<f64> = (0..n)
                .map(|i| nanmean(members.iter().map(|s| s.exact[dir][i])))
                .collect();
            let vis: Vec<&[f64]> = out
                .targets
                .iter()
                .filter(|t| t.region == r)
                .map(|t| t.vision_bp[dir].as_slice())
                .collect();
            let vis_mean: Vec<f64> = (0..n).map(|i| nanmean(vis.iter().map(|v| v[i]))).collect();
            let truth_chosen = pick(r, dir, gt.phase);
            let (vision_lag_s, vision_correlation) = match fill_gaps(&vis_mean)
                .and_then(|v| estimate_offset(truth_chosen, &v, dt_v, max_lag).ok())
            {
                Some(e) => (e.lag_s, e.peak_correlation),
                None => (f64::NAN, f64::NAN),
            };
            let lag = |y: &[f64]| {
                estimate_offset(&exact_mean, y, dt_v, max_lag)
                    .map(|e| e.lag_s)
                    .unwrap_or(f64::NAN)
            };
            checks.push(RegionCheck {
                region: r,
                direction: ["X", "Y"][dir].into(),
                channel: region_truth[&r].0[dir].clone(),
                targets: members.len(),
                vision_lag_s,
                vision_correlation,
                expected_lag_s: -nanmean(members.iter().map(|s| s.delay_s)),
                zero_phase_lag_s: lag(zp),
                causal_lag_s: lag(causal),
                zero_phase_truth_rmse_m: rmse(zp, &exact_mean).value,
                causal_truth_rmse_m: rmse(causal, &exact_mean).value,
                zero_phase_vision_rmse_m: nanmean(region_zp_rmse[&(r, dir)].iter().copied()),
                causal_vision_rmse_m: nanmean(region_other_rmse[&(r, dir)].iter().copied()),
            });
            rcols[dir] = zp.clone();
            rcols[2 + dir] = causal.clone();
            rcols[4 + dir] = exact_mean;
        }
        out.regions.push((r, rcols));
    }
    // The exact series move into the output once the regions' means have used them.
    for (t, s) in out.targets.iter_mut().zip(scored) {
        t.exact = s.exact;
    }

    // Pattern groups (in order of first appearance in the truth's list).
    let mut groups: Vec<String> = Vec::new();
    for t in &truth.info.targets {
        let g = t.group();
        if scores.iter().any(|s| s.pattern == g) && !groups.contains(&g) {
            groups.push(g);
        }
    }
    let patterns: Vec<PatternScore> = groups
        .iter()
        .map(|g| {
            let of = |d: Option<&str>, exact: bool| -> Vec<f64> {
                scores
                    .iter()
                    .filter(|s| &s.pattern == g && d.is_none_or(|d| s.direction == d))
                    .map(|s| if exact { s.exact.value } else { s.accel.value })
                    .collect()
            };
            let mean = |v: Vec<f64>| nanmean(v.into_iter());
            PatternScore {
                pattern: g.clone(),
                targets: scores.iter().filter(|s| &s.pattern == g).count() / 2,
                mean_accel_m: [mean(of(Some("X"), false)), mean(of(Some("Y"), false))],
                mean_exact_m: [mean(of(Some("X"), true)), mean(of(Some("Y"), true))],
                box_accel: box_stats(&of(None, false)),
                box_exact: box_stats(&of(None, true)),
            }
        })
        .collect();
    let description = &truth.info.description;
    let test = truth.info.name.clone();
    let summary = TestSummary {
        test: test.clone(),
        event: options
            .event
            .clone()
            .unwrap_or_else(|| parse_event(description)),
        mce_r_percent: options
            .mce_r_percent
            .or_else(|| parse_mce_percent(description)),
        pia_g: [
            truth.info.peak_input_acceleration_g[0],
            truth.info.peak_input_acceleration_g[1],
        ],
        avg_rmse_accel_m: [0, 1].map(|d| nanmean(patterns.iter().map(|p| p.mean_accel_m[d]))),
        avg_rmse_exact_m: [0, 1].map(|d| nanmean(patterns.iter().map(|p| p.mean_exact_m[d]))),
    };
    let tile_points: Vec<TilePoint> = scores
        .iter()
        .filter(|s| s.black_and_white && s.accel.value.is_finite() && s.peak_truth_m > 0.0)
        .filter_map(|s| {
            Some(TilePoint {
                test: test.clone(),
                target: s.target.clone(),
                direction: s.direction.clone(),
                ratio: s.tile_m? / s.peak_truth_m,
                normalised_rmse: s.accel.value / s.peak_truth_m,
            })
        })
        .collect();
    let tile_bins = tile_bins(&tile_points, options.bin_width);
    let unscored: Vec<UnscoredTarget> = truth
        .info
        .targets
        .iter()
        .filter(|t| t.mount == "roof" && !track.targets.iter().any(|m| m.id == t.id))
        .map(|t| UnscoredTarget {
            target: t.id.clone(),
            pattern: t.group(),
            region: t.region,
        })
        .collect();

    // Camera: estimated centre against the truth's, per frame.
    let mut cam: [Vec<f64>; 6] = std::array::from_fn(|_| vec![f64::NAN; n]);
    let first = track.frames[0];
    for (i, &k) in track.camera.frame.iter().enumerate() {
        if k >= first && k - first < n {
            for (a, c) in cam.iter_mut().take(3).enumerate() {
                c[k - first] = track.camera.centre[i][a];
            }
        }
    }
    for (i, &k) in truth.camera.frame.iter().enumerate() {
        if k >= first && k - first < n {
            for (a, c) in cam.iter_mut().skip(3).enumerate() {
                c[k - first] = truth.camera.centre[i][a];
            }
        }
    }
    let camera = {
        let valid = (0..n)
            .filter(|&i| cam[0][i].is_finite() && cam[3][i].is_finite())
            .count();
        (valid > 0).then(|| CameraScore {
            frames: valid,
            centre_rmse_m: [0, 1, 2].map(|a| rmse(&cam[a], &cam[3 + a]).value),
            truth_excursion_m: [0, 1, 2].map(|a| {
                let c0 = cam[3 + a].iter().copied().find(|v| v.is_finite());
                c0.map(|c0| peak_abs(&cam[3 + a].iter().map(|v| v - c0).collect::<Vec<_>>()))
                    .unwrap_or(f64::NAN)
            }),
        })
    };
    out.camera = cam;

    let validation = Validation {
        tool: "shaketrack".into(),
        version: crate::VERSION.into(),
        seed: truth.info.seed,
        test,
        scene: truth.info.scene.clone(),
        track_dir: track.dir.display().to_string(),
        truth_dir: truth.dir.display().to_string(),
        track_method: track
            .summary
            .get("method")
            .and_then(|m| m.as_str())
            .map(String::from),
        reference_frame: reference,
        frames: [track.frames[0], track.frames[n - 1]],
        frame_rate_hz: track_rate(times),
        time_offset_s: options.time_offset_s,
        filter: FilterInfo {
            phase: phase_name(gt.phase).into(),
            order: gt.order,
            band_hz: [gt.low_hz, gt.high_hz],
            baseline_samples: gt.baseline_samples,
            taper_s: gt.taper_s,
            pad_s: gt.pad_s,
            vision_passes: options.vision_filter_passes,
        },
        targets: scores,
        patterns,
        summary,
        tile_points,
        tile_bins,
        regions: checks,
        camera,
        provenance,
        unscored,
        warnings: at_rest_warning(moving_at_reference_m, reference),
    };
    Ok((validation, out))
}

/// The largest displacement from rest at the reference frame that the accelerometer-derived
/// comparison tolerates, m: §5.1.1 compares displacements from the reference frame, band-passed
/// over the clip, with the accelerometers' displacement from rest, which agree only when the
/// clip begins with the structure at rest (the article's videos start before the shaking).
pub const AT_REST_TOLERANCE_M: f64 = 1e-3;

/// The warning for a reference frame `reference` at which a target is `moving_m` from rest.
fn at_rest_warning(moving_m: f64, reference: usize) -> Vec<String> {
    if moving_m > AT_REST_TOLERANCE_M {
        vec![format!(
            "at the reference frame {reference} the roof is {:.1} mm from rest: the \
             accelerometer-derived truth (§5.1.1) assumes the clip begins at rest, so its \
             comparison is not meaningful here; use the exact truth",
            moving_m * 1e3
        )]
    } else {
        Vec::new()
    }
}

fn track_rate(times: &[f64]) -> f64 {
    if times.len() < 2 {
        return 59.94;
    }
    (times.len() - 1) as f64 / (times[times.len() - 1] - times[0])
}

fn fmt(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.9}")
    } else {
        "NaN".into()
    }
}

/// The CSV files [`Validation::write`] writes, and the report reads back.
pub const SERIES_FILES: [&str; 3] = ["series.csv", "regions.csv", "camera.csv"];

impl Validation {
    /// Writes `metrics.json`, `metrics.csv` and the series files into `dir` (which must exist).
    pub fn write(&self, series: &ValidationSeries, dir: &Path) -> Result<(), ValidateError> {
        let io = |path: &Path| {
            let p = path.display().to_string();
            move |source| ValidateError::Io {
                path: p,
                error: source,
            }
        };
        let path = dir.join(METRICS_FILE);
        std::fs::write(
            &path,
            serde_json::to_string_pretty(self).expect("serialisable") + "\n",
        )
        .map_err(io(&path))?;

        let path = dir.join("metrics.csv");
        let pct = |p: &Option<PeakError>| p.map(|p| p.percent).unwrap_or(f64::NAN);
        (|| -> std::io::Result<()> {
            let mut f = std::io::BufWriter::new(std::fs::File::create(&path)?);
            // A comment line (readers skip it): the test name is free text, kept on one line
            // and without double quotes.
            let test: String = self
                .test
                .chars()
                .map(|c| match c {
                    '"' => '\'',
                    c if c.is_control() => ' ',
                    c => c,
                })
                .collect();
            writeln!(
                f,
                "# shaketrack {} seed {} test {test}",
                self.version, self.seed
            )?;
            let mut f = CsvWriter::new(f);
            f.header(&[
                "target",
                "pattern",
                "region",
                "direction",
                "tile_m",
                "valid",
                "missing",
                "rmse_exact_m",
                "peak_error_exact_pct",
                "rmse_accel_m",
                "peak_error_accel_pct",
                "truth_gap_m",
                "peak_truth_m",
                "d_over_peak",
                "normalised_rmse",
            ])?;
            for s in &self.targets {
                let ratio = s.tile_m.map(|d| d / s.peak_truth_m).unwrap_or(f64::NAN);
                f.row(&[
                    format_args!("{}", s.target),
                    format_args!("{}", s.pattern),
                    format_args!("{}", s.region),
                    format_args!("{}", s.direction),
                    format_args!("{}", s.tile_m.map(fmt).unwrap_or_else(|| "NaN".into())),
                    format_args!("{}", s.accel.valid),
                    format_args!("{}", s.accel.missing),
                    format_args!("{}", fmt(s.exact.value)),
                    format_args!("{}", fmt(pct(&s.exact_peak))),
                    format_args!("{}", fmt(s.accel.value)),
                    format_args!("{}", fmt(pct(&s.accel_peak))),
                    format_args!("{}", fmt(s.truth_gap.value)),
                    format_args!("{}", fmt(s.peak_truth_m)),
                    format_args!("{}", fmt(ratio)),
                    format_args!("{}", fmt(s.accel.value / s.peak_truth_m)),
                ])?;
            }
            f.flush()
        })()
        .map_err(io(&path))?;

        let path = dir.join("series.csv");
        (|| -> std::io::Result<()> {
            let mut f = CsvWriter::create(&path)?;
            f.header(&[
                "frame",
                "time_s",
                "target",
                "region",
                "vision_x_m",
                "vision_y_m",
                "vision_bp_x_m",
                "vision_bp_y_m",
                "exact_x_m",
                "exact_y_m",
                "accel_x_m",
                "accel_y_m",
            ])?;
            for t in &series.targets {
                let accel = series.accel(t.region).ok_or_else(|| {
                    std::io::Error::other(format!("no series of region {}", t.region))
                })?;
                let cols = [
                    t.vision[0],
                    t.vision[1],
                    &t.vision_bp[0],
                    &t.vision_bp[1],
                    &t.exact[0],
                    &t.exact[1],
                    accel[0],
                    accel[1],
                ];
                for i in 0..series.frames.len() {
                    f.field(series.frames[i])?;
                    f.field(format_args!("{:.6}", series.time_s[i]))?;
                    f.field(&t.id)?;
                    f.field(t.region)?;
                    for c in cols {
                        f.field(fmt(c[i]))?;
                    }
                    f.end()?;
                }
            }
            f.flush()
        })()
        .map_err(io(&path))?;

        let path = dir.join("regions.csv");
        (|| -> std::io::Result<()> {
            let mut f = CsvWriter::create(&path)?;
            f.header(&[
                "frame",
                "time_s",
                "region",
                "accel_x_m",
                "accel_y_m",
                "accel_causal_x_m",
                "accel_causal_y_m",
                "exact_x_m",
                "exact_y_m",
            ])?;
            for (region, cols) in &series.regions {
                for i in 0..series.frames.len() {
                    f.field(series.frames[i])?;
                    f.field(format_args!("{:.6}", series.time_s[i]))?;
                    f.field(region)?;
                    for c in cols {
                        f.field(fmt(c[i]))?;
                    }
                    f.end()?;
                }
            }
            f.flush()
        })()
        .map_err(io(&path))?;

        let path = dir.join("camera.csv");
        (|| -> std::io::Result<()> {
            let mut f = CsvWriter::create(&path)?;
            f.header(&[
                "frame",
                "time_s",
                "est_x_m",
                "est_y_m",
                "est_z_m",
                "truth_x_m",
                "truth_y_m",
                "truth_z_m",
            ])?;
            for i in 0..series.frames.len() {
                f.field(series.frames[i])?;
                f.field(format_args!("{:.6}", series.time_s[i]))?;
                for c in &series.camera {
                    f.field(fmt(c[i]))?;
                }
                f.end()?;
            }
            f.flush()
        })()
        .map_err(io(&path))?;
        Ok(())
    }

    /// Reads `metrics.json` of a scored folder.
    pub fn read(dir: &Path) -> Result<Validation, ValidateError> {
        let path = dir.join(METRICS_FILE);
        let text = std::fs::read_to_string(&path).map_err(|source| ValidateError::Io {
            path: path.display().to_string(),
            error: source,
        })?;
        serde_json::from_str(&text).map_err(|e| ValidateError::Json {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptions_give_intensity_and_event() {
        let d = "MID 15: 2010 Ferndale, station 89486 (intraslab), 100% MCE_R";
        assert_eq!(parse_mce_percent(d), Some(100.0));
        assert_eq!(parse_event(d), "2010 Ferndale");
        assert_eq!(
            parse_mce_percent("MID 14: 2004 Niigata, NIGH11 (crustal), 68.9% MCE_R"),
            Some(68.9)
        );
        assert_eq!(parse_mce_percent("no level"), None);
    }

    fn summary(test: &str, event: &str, p: f64, pia: [f64; 2], r: [f64; 2]) -> TestSummary {
        TestSummary {
            test: test.into(),
            event: event.into(),
            mce_r_percent: Some(p),
            pia_g: pia,
            avg_rmse_accel_m: r,
            avg_rmse_exact_m: r,
        }
    }

    #[test]
    fn eq_11_12_by_hand() {
        // Ferndale MID 12 (67 %) against MID 15 (100 %): PIA X 0.38/0.59, RMSE 3 mm / 5 mm.
        let tests = [
            summary("MID 12", "Ferndale", 67.0, [0.38, 0.41], [0.003, 0.002]),
            summary("MID 15", "Ferndale", 100.0, [0.59, 0.63], [0.005, 0.004]),
            summary("MID 99", "Nowhere", 67.0, [0.1, 0.1], [0.001, 0.001]),
        ];
        let n = normalise_by_mce(&tests);
        assert_eq!(n.len(), 4, "the event without a 100 % test is left out");
        let x12 = &n[0];
        assert_eq!((x12.test.as_str(), x12.direction.as_str()), ("MID 12", "X"));
        assert!((x12.normalised_pia - 0.38 / 0.59).abs() < 1e-15);
        assert!((x12.normalised_rmse - 0.6).abs() < 1e-12);
        assert!((n[1].normalised_rmse - 0.5).abs() < 1e-12);
        assert_eq!((n[2].normalised_pia, n[2].normalised_rmse), (1.0, 1.0));
    }

    #[test]
    fn eq_11_12_pairs_each_seed_with_its_own_100_percent_test() {
        let tests = [
            (
                0,
                summary("MID 15", "Ferndale", 100.0, [0.6, 0.6], [0.004, 0.004]),
            ),
            (
                1,
                summary("MID 15", "Ferndale", 100.0, [0.6, 0.6], [0.008, 0.008]),
            ),
            (
                1,
                summary("MID 12", "Ferndale", 67.0, [0.4, 0.4], [0.004, 0.004]),
            ),
            (
                0,
                summary("MID 12", "Ferndale", 67.0, [0.4, 0.4], [0.003, 0.003]),
            ),
        ];
        let n = normalise_by_mce_per_seed(&tests);
        let find = |test: &str| {
            n.iter()
                .find(|p| p.test == test && p.direction == "X")
                .unwrap()
        };
        // Seed 0: 3 / 4 mm; seed 1: 4 / 8 mm (not 4 / 4 against seed 0's MID 15).
        assert!((find("MID 12 (seed 0)").normalised_rmse - 0.75).abs() < 1e-12);
        assert!((find("MID 12 (seed 1)").normalised_rmse - 0.5).abs() < 1e-12);
        assert_eq!(find("MID 15 (seed 1)").normalised_rmse, 1.0);
        // One seed: the names stay as they are.
        let one = normalise_by_mce_per_seed(&tests[2..3]);
        assert!(one.is_empty());
        let one = normalise_by_mce_per_seed(&[tests[0].clone(), tests[3].clone()]);
        assert_eq!(one[0].test, "MID 15");
    }

    #[test]
    fn tile_bins_by_hand() {
        let p = |d: &str, ratio: f64, v: f64| TilePoint {
            test: "t".into(),
            target: "a".into(),
            direction: d.into(),
            ratio,
            normalised_rmse: v,
        };
        let pts = [
            p("X", 0.21, 0.05),
            p("X", 0.29, 0.07),
            p("X", 0.55, 0.03),
            p("Y", 0.21, 0.02),
        ];
        let b = tile_bins(&pts, 0.1);
        assert_eq!(b.len(), 3);
        assert_eq!((b[0].direction.as_str(), b[0].stats.n), ("X", 2));
        assert!((b[0].lo - 0.2).abs() < 1e-12 && (b[0].stats.median - 0.06).abs() < 1e-12);
        assert!((b[1].lo - 0.5).abs() < 1e-12);
        assert_eq!(b[2].direction, "Y");
    }
}
