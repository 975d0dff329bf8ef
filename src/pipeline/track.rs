//! `track`: a frame source and a survey in, the measurement files out. The same function serves
//! real footage (`shaketrack track`) and the closed loop on rendered frames (`shaketrack run`).
//!
//! Files written into the output folder:
//!
//! | file | content |
//! | --- | --- |
//! | `displacements.csv` | `frame,time_s,target,x_m,y_m,status`: each moving target's displacement in world X and Y from the reference frame, by the chosen roof model (`--plane`); `NaN` when not measured; status `tracked`, `inferred` (rigid roof: from the roof's motion, the target's own track lost), `lost:<reason>`, `nopose` or `no_intersection` |
//! | `displacements_all.csv` | `frame,time_s,target,plane,x_m,y_m,z_m,status`: both roof models (`fixed` has z = 0 by assumption) |
//! | `camera.csv` | `frame,time_s,rx,ry,rz,tx_m,ty_m,tz_m,reprojection_rms_px,inliers,status`: `camera_from_world` as axis-angle and translation; status `ok` or `nopose` |
//! | `pixels.csv` | `frame,target,kind,u_px,v_px,status`: every centre (distorted pixels), `status` `tracked`, `reacquired` (found again after a loss) or `lost:<reason>` |
//! | `overlay_reference.png` | the reference frame's detections (Figure 7) |
//! | `warnings.txt` | every warning, each naming the frame and target |
//! | `summary.json` | tool and version, method, roof model, survey, frame range, counts, lost targets |
//! | `provenance.json` | what the track belongs to ([`Provenance`]): the survey's frame rate and target ids, the frames analysed, and the scene digest and seed when the survey has a `[simulation]` table |
//!
//! The CSV files go through the one quoting writer ([`CsvWriter`], RFC 4180). Frame numbers are
//! the source's: with an image folder, the number in each file name.
//!
//! Rows are written as frames are analysed (memory is flat in the video's length) and the folder
//! appears only when everything succeeded.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::analysis::{Analysis, AnalysisError, AnalysisOptions, FrameResult, lost_reason_text};
use super::output::StagedDir;
use super::overlay::write_overlay;
use super::source::{FrameSource, SourceError};
use crate::reconstruct::{FrameReconstruction, PlaneMode, TargetStatus};
use crate::survey::Survey;
use crate::track::{Method, TrackStatus};
use crate::validate::{CsvWriter, Provenance};

/// Why `track` failed.
#[derive(Debug, thiserror::Error)]
pub enum TrackError {
    /// A frame could not be read.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// The analysis could not start.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// The source has no frames at all.
    #[error("the frame source holds no frames")]
    NoFrames,
    /// The first frame is not the survey's reference frame.
    #[error(
        "the first frame read is {first} but the survey's ROIs are given in its reference frame {reference}: start the frame range at {reference}"
    )]
    NotReference {
        /// First frame read.
        first: usize,
        /// The survey's reference frame.
        reference: usize,
    },
    /// An output file could not be written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// The cause (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// The overlay could not be drawn.
    #[error("detection overlay: {0}")]
    Overlay(String),
}

/// What a finished `track` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackSummary {
    /// "shaketrack".
    pub tool: &'static str,
    /// The crate version.
    pub version: &'static str,
    /// The method.
    pub method: Method,
    /// The roof model of `displacements.csv`.
    pub plane: PlaneMode,
    /// The survey file.
    pub survey: String,
    /// First and one-past-last frame analysed.
    pub frames: [usize; 2],
    /// Frames analysed.
    pub frames_analysed: usize,
    /// Frames without a camera pose.
    pub no_pose_frames: usize,
    /// Stationary target ids.
    pub stationary: Vec<String>,
    /// Moving target ids.
    pub moving: Vec<String>,
    /// Targets lost during the video: id, first lost frame, reason.
    pub lost: Vec<LostTarget>,
    /// Median over frames of the pose's reprojection RMS, pixels.
    pub median_reprojection_rms_px: f64,
    /// Number of warnings (all in `warnings.txt`).
    pub warnings: usize,
}

/// A target lost during the video.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LostTarget {
    /// Target id.
    pub id: String,
    /// First frame it was lost in.
    pub frame: usize,
    /// Why.
    pub reason: String,
}

/// Where each file goes, and the open writers (every CSV through the one quoting
/// [`CsvWriter`]).
struct Writers {
    displacements: Csv,
    all: Csv,
    camera: Csv,
    pixels: Csv,
    warnings: BufWriter<std::fs::File>,
    dir: PathBuf,
}

type Csv = CsvWriter<BufWriter<std::fs::File>>;

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> TrackError + '_ {
    move |source| TrackError::Io {
        path: path.display().to_string(),
        error: source,
    }
}

impl Writers {
    fn create(dir: &Path) -> Result<Writers, TrackError> {
        let open = |name: &str, header: &[&str]| -> Result<Csv, TrackError> {
            let p = dir.join(name);
            let mut w = CsvWriter::create(&p).map_err(io_err(&p))?;
            w.header(header).map_err(io_err(&p))?;
            Ok(w)
        };
        Ok(Writers {
            displacements: open(
                "displacements.csv",
                &["frame", "time_s", "target", "x_m", "y_m", "status"],
            )?,
            all: open(
                "displacements_all.csv",
                &[
                    "frame", "time_s", "target", "plane", "x_m", "y_m", "z_m", "status",
                ],
            )?,
            camera: open(
                "camera.csv",
                &[
                    "frame",
                    "time_s",
                    "rx",
                    "ry",
                    "rz",
                    "tx_m",
                    "ty_m",
                    "tz_m",
                    "reprojection_rms_px",
                    "inliers",
                    "status",
                ],
            )?,
            pixels: open(
                "pixels.csv",
                &["frame", "target", "kind", "u_px", "v_px", "status"],
            )?,
            warnings: {
                let p = dir.join("warnings.txt");
                BufWriter::new(std::fs::File::create(&p).map_err(io_err(&p))?)
            },
            dir: dir.to_path_buf(),
        })
    }

    fn write(
        &mut self,
        r: &FrameResult,
        stationary: &[String],
        moving: &[String],
        plane: PlaneMode,
    ) -> std::io::Result<()> {
        let k = r.frame;
        let t = r.time_s;
        let status = |rec: &FrameReconstruction, i: usize| -> String {
            match rec.targets[i].status {
                TargetStatus::Observed => "tracked".into(),
                TargetStatus::Inferred | TargetStatus::Outlier => "inferred".into(),
                TargetStatus::NoFrame => "nopose".into(),
                TargetStatus::NoIntersection => "no_intersection".into(),
                TargetStatus::Missing | TargetStatus::NoReference => match &r.moving[i].status {
                    TrackStatus::Lost { reason, .. } => {
                        format!("lost:{}", lost_reason_text(reason))
                    }
                    TrackStatus::Tracked | TrackStatus::Reacquired { .. } => "missing".into(),
                },
            }
        };
        let chosen = r.reconstruction(plane);
        for (i, id) in moving.iter().enumerate() {
            let d = chosen.targets[i].displacement;
            self.displacements.row(&[
                format_args!("{k}"),
                format_args!("{t:.6}"),
                format_args!("{id}"),
                format_args!("{:.9}", d.x),
                format_args!("{:.9}", d.y),
                format_args!("{}", status(chosen, i)),
            ])?;
            for (name, rec) in [("fixed", &r.fixed), ("rigid", &r.rigid)] {
                let d = rec.targets[i].displacement;
                self.all.row(&[
                    format_args!("{k}"),
                    format_args!("{t:.6}"),
                    format_args!("{id}"),
                    format_args!("{name}"),
                    format_args!("{:.9}", d.x),
                    format_args!("{:.9}", d.y),
                    format_args!("{:.9}", d.z),
                    format_args!("{}", status(rec, i)),
                ])?;
            }
        }
        let (rv, tv, st) = match &r.pose.camera_from_world {
            Some(p) => (p.axis_angle(), p.translation, "ok"),
            None => (
                crate::geometry::Vector3::repeat(f64::NAN),
                crate::geometry::Vector3::repeat(f64::NAN),
                "nopose",
            ),
        };
        self.camera.row(&[
            format_args!("{k}"),
            format_args!("{t:.6}"),
            format_args!("{:.12}", rv.x),
            format_args!("{:.12}", rv.y),
            format_args!("{:.12}", rv.z),
            format_args!("{:.6}", tv.x),
            format_args!("{:.6}", tv.y),
            format_args!("{:.6}", tv.z),
            format_args!("{:.4}", r.pose.reprojection_rms_px),
            format_args!("{}", r.pose.inliers.iter().filter(|&&b| b).count()),
            format_args!("{st}"),
        ])?;
        for (ids, obs, kind) in [
            (stationary, &r.stationary, "stationary"),
            (moving, &r.moving, "moving"),
        ] {
            for (id, o) in ids.iter().zip(obs.iter()) {
                let s = match &o.status {
                    TrackStatus::Tracked => "tracked".to_string(),
                    TrackStatus::Reacquired { .. } => "reacquired".to_string(),
                    TrackStatus::Lost { reason, .. } => {
                        format!("lost:{}", lost_reason_text(reason))
                    }
                };
                self.pixels.row(&[
                    format_args!("{k}"),
                    format_args!("{id}"),
                    format_args!("{kind}"),
                    format_args!("{:.4}", o.pixel.x),
                    format_args!("{:.4}", o.pixel.y),
                    format_args!("{s}"),
                ])?;
            }
        }
        for w in &r.warnings {
            writeln!(self.warnings, "{w}")?;
        }
        Ok(())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.displacements.flush()?;
        self.all.flush()?;
        self.camera.flush()?;
        self.pixels.flush()?;
        self.warnings.flush()
    }
}

/// Options of [`track`].
#[derive(Debug, Clone)]
pub struct TrackOptions {
    /// The analysis.
    pub analysis: AnalysisOptions,
    /// The survey file's path (recorded in the summary).
    pub survey_path: PathBuf,
    /// Side of the survey ROI drawn on the overlay, pixels.
    pub roi_size_px: usize,
}

/// One analysis of a [`track_many`] pass: its state, writers and tallies.
struct Job {
    staged: StagedDir,
    analysis: Analysis,
    writers: Writers,
    stationary: Vec<String>,
    moving: Vec<String>,
    plane: PlaneMode,
    method: Method,
    survey_path: String,
    /// The survey's simulation, frame rate (for `provenance.json`).
    simulation: Option<crate::survey::Simulation>,
    frame_rate_hz: f64,
    rms: Vec<f64>,
    no_pose: usize,
    warnings: usize,
    lost: Vec<LostTarget>,
}

impl Job {
    fn record(&mut self, r: &FrameResult) -> Result<(), TrackError> {
        self.writers
            .write(r, &self.stationary, &self.moving, self.plane)
            .map_err(io_err(&self.writers.dir.join("*.csv")))?;
        if r.pose.camera_from_world.is_none() {
            self.no_pose += 1;
        } else {
            self.rms.push(r.pose.reprojection_rms_px);
        }
        self.warnings += r.warnings.len();
        for (ids, obs) in [(&self.stationary, &r.stationary), (&self.moving, &r.moving)] {
            for (id, o) in ids.iter().zip(obs.iter()) {
                if let TrackStatus::Lost { reason, frame } = &o.status
                    && *frame == r.frame
                {
                    self.lost.push(LostTarget {
                        id: id.clone(),
                        frame: *frame,
                        reason: lost_reason_text(reason),
                    });
                }
            }
        }
        Ok(())
    }

    fn finish(mut self, frames: [usize; 2], analysed: usize) -> Result<TrackOutput, TrackError> {
        self.writers.flush().map_err(io_err(self.staged.path()))?;
        self.rms.sort_by(f64::total_cmp);
        let summary = TrackSummary {
            tool: "shaketrack",
            version: crate::VERSION,
            method: self.method,
            plane: self.plane,
            survey: self.survey_path,
            frames,
            frames_analysed: analysed,
            no_pose_frames: self.no_pose,
            stationary: self.stationary,
            moving: self.moving,
            lost: self.lost,
            median_reprojection_rms_px: if self.rms.is_empty() {
                f64::NAN
            } else {
                self.rms[self.rms.len() / 2]
            },
            warnings: self.warnings,
        };
        let p = self.staged.path().join("summary.json");
        std::fs::write(
            &p,
            serde_json::to_string_pretty(&summary).expect("serialisable") + "\n",
        )
        .map_err(io_err(&p))?;
        let provenance = Provenance {
            tool: "shaketrack".into(),
            version: crate::VERSION.into(),
            kind: "track".into(),
            scene_digest: self.simulation.as_ref().map(|s| s.scene_digest.clone()),
            seed: self.simulation.as_ref().map(|s| s.seed),
            frame_rate_hz: self.frame_rate_hz,
            frames,
            stationary: summary.stationary.clone(),
            moving: summary.moving.clone(),
        };
        provenance
            .write(self.staged.path())
            .map_err(io_err(self.staged.path()))?;
        let dir = self.staged.commit().map_err(io_err(&p))?;
        Ok(TrackOutput { dir, summary })
    }
}

/// What one analysis of a [`track_many`] pass produced.
#[derive(Debug, Clone)]
pub struct TrackOutput {
    /// The output folder.
    pub dir: PathBuf,
    /// Its summary.
    pub summary: TrackSummary,
}

/// Runs the analysis over every frame of `source` and writes the folder `out` atomically.
/// `progress(frame, warnings)` is called after each frame.
pub fn track<S: FrameSource>(
    source: S,
    survey: &Survey,
    options: &TrackOptions,
    out: &Path,
    mut progress: impl FnMut(usize, &[String]),
) -> Result<(PathBuf, TrackSummary), TrackError> {
    let mut outs = track_many(
        source,
        survey,
        &[(options.clone(), out.to_path_buf())],
        |_, _| {},
        |k, w| progress(k, w),
    )?;
    let o = outs.pop().expect("one job");
    Ok((o.dir, o.summary))
}

/// Several analyses of the same frames in one pass (each frame is read, or rendered, once):
/// `jobs` pairs the options of each with its output folder. `observe(job, result)` is given
/// every frame's result of each job, in frame order (the closed loop's error budget takes the
/// tracked centres from it). `progress(frame, warnings)` is called once per frame with the
/// warnings of every job.
pub fn track_many<S: FrameSource>(
    mut source: S,
    survey: &Survey,
    jobs: &[(TrackOptions, PathBuf)],
    mut observe: impl FnMut(usize, &FrameResult),
    mut progress: impl FnMut(usize, &[String]),
) -> Result<Vec<TrackOutput>, TrackError> {
    let (first, reference) = source.next_frame()?.ok_or(TrackError::NoFrames)?;
    if first != survey.reference_frame {
        return Err(TrackError::NotReference {
            first,
            reference: survey.reference_frame,
        });
    }
    let mut running = Vec::with_capacity(jobs.len());
    let mut warnings0 = Vec::new();
    for (options, out) in jobs {
        let staged = StagedDir::new_kind(out, "track").map_err(io_err(out))?;
        let (analysis, r0) = Analysis::start(survey, first, &reference, options.analysis.clone())?;
        let overlay = staged.path().join("overlay_reference.png");
        write_overlay(
            &overlay,
            &reference,
            first,
            &analysis.reference_marks(survey),
            options.roi_size_px,
        )
        .map_err(TrackError::Overlay)?;
        let writers = Writers::create(staged.path())?;
        let mut job = Job {
            stationary: analysis
                .stationary_ids()
                .iter()
                .map(|s| s.to_string())
                .collect(),
            moving: analysis
                .moving_ids()
                .iter()
                .map(|s| s.to_string())
                .collect(),
            staged,
            analysis,
            writers,
            plane: options.analysis.plane,
            method: options.analysis.method,
            survey_path: options.survey_path.display().to_string(),
            simulation: survey.simulation.clone(),
            frame_rate_hz: survey.frame_rate_hz,
            rms: Vec::new(),
            no_pose: 0,
            warnings: 0,
            lost: Vec::new(),
        };
        job.record(&r0)?;
        observe(running.len(), &r0);
        warnings0.extend(r0.warnings);
        running.push(job);
    }
    drop(reference);
    progress(first, &warnings0);
    let mut last = first;
    let mut analysed = 1;
    let gaps = source.gaps_allowed();
    while let Some((k, frame)) = source.next_frame()? {
        if k <= last || (k != last + 1 && !gaps) {
            return Err(TrackError::Source(SourceError::Io {
                path: format!("frame {k}"),
                error: std::io::Error::other(format!(
                    "frames out of order: expected frame {}",
                    last + 1
                )),
            }));
        }
        let mut warnings = Vec::new();
        for (j, job) in running.iter_mut().enumerate() {
            let r = job.analysis.step(k, &frame);
            job.record(&r)?;
            observe(j, &r);
            warnings.extend(r.warnings);
        }
        progress(k, &warnings);
        last = k;
        analysed += 1;
    }
    running
        .into_iter()
        .map(|j| j.finish([first, last + 1], analysed))
        .collect()
}
