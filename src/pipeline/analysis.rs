//! The analysis of one video, frame by frame: the article's §3-4 chain on whatever the frames
//! are (decoded real footage or the renderer's lazy frames).
//!
//! 1. **Reference frame** ([`Analysis::start`]): every stationary checkerboard is detected in
//!    its survey ROI; the camera pose of the reference frame follows from them (PnP + LM); with
//!    that pose the expected ring radii in pixels of every ring target are known (the ROI's ray
//!    meets the target's plane), so the ring targets, then the moving checkerboards, are detected.
//!    A target that is not found there is an error naming it (its ROI in the survey is wrong),
//!    unless [`AnalysisOptions::allow_missing`] is set: then it is lost from the reference frame
//!    on (NaN in every frame, status `lost:not_detected`, a warning naming it), which is what a
//!    study of target sizes or altitudes wants to record of a target too small to detect. The
//!    pose still needs four stationary targets in the reference frame.
//! 2. **Every later frame** ([`Analysis::step`]): each target is tracked (independently, in
//!    parallel; the result does not depend on the thread count), the frame's pose is estimated
//!    from the stationary targets' centres warm-started from the previous frame, with outlier
//!    rejection; the moving targets' centres are back-projected onto their planes (`fixed`,
//!    Eq. 8-9) and, beside it, the roof's rigid 6-DoF motion is solved (`rigid`). A frame with
//!    fewer than four usable stationary targets has no pose: NaN downstream and a warning naming
//!    the frame, never the previous frame's pose.
//!
//! A lost target is NaN from the frame it was lost in (a warning names the target and the frame);
//! positions are never frozen or extrapolated. In every later frame, after the tracked targets,
//! each lost target is searched for again where its group's motion puts it: its reference pixel
//! moved by the median image displacement (from the reference frame) of the tracked targets of
//! its group (stationary targets move with the camera, moving ones with the rigid roof; the other
//! group's when none of its own is tracked, its own last position when no target is), and is
//! re-acquired when its tracker finds it there (status `Reacquired`, a warning naming the frame).
//! A target not found in the reference frame has no reference to search for and stays lost.

use rayon::prelude::*;

use crate::geometry::{Camera, Point2, Point3, Pose, Vector3};
use crate::imgproc::FrameView;
use crate::pose::{PoseEstimate, PoseOptions, PoseStatus, estimate_pose};
use crate::reconstruct::{
    FrameReconstruction, PlaneMode, ReconstructOptions, RoofReference, point_on_plane,
    reconstruct_frame,
};
use crate::scene::Pattern;
use crate::survey::{Survey, SurveyTarget};
use crate::track::checkerboard::{CheckerboardOptions, CheckerboardTracker};
use crate::track::rings::{RingOptions, RingTracker};
use crate::track::{LostReason, Method, TrackStatus};

/// Every option of the analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct AnalysisOptions {
    /// The article's algorithms or the refined ones (both checkerboards and rings).
    pub method: Method,
    /// The roof model of `displacements.csv` (the other is computed beside it).
    pub plane: PlaneMode,
    /// Checkerboard detector and tracker.
    pub checkerboard: CheckerboardOptions,
    /// Ring detector and tracker.
    pub rings: RingOptions,
    /// Camera pose.
    pub pose: PoseOptions,
    /// Reconstruction (its `mode` is set per computation).
    pub reconstruct: ReconstructOptions,
    /// A target not found at its ROI in the reference frame is lost from it on (`true`) instead
    /// of ending the analysis with [`AnalysisError::NotDetected`] (`false`, the default).
    pub allow_missing: bool,
}

impl AnalysisOptions {
    /// Defaults for a method and roof model.
    pub fn new(method: Method, plane: PlaneMode) -> AnalysisOptions {
        AnalysisOptions {
            method,
            plane,
            checkerboard: CheckerboardOptions {
                method,
                ..CheckerboardOptions::default()
            },
            rings: RingOptions {
                method,
                ..RingOptions::default()
            },
            pose: PoseOptions::default(),
            reconstruct: ReconstructOptions::default(),
            allow_missing: false,
        }
    }
}

/// How far below the camera centre a moving target's plane must lie, metres (a UAV survey's
/// camera is metres to hundreds of metres above the roof).
pub const MIN_PLANE_DEPTH_M: f64 = 0.5;

/// Why an analysis cannot start.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The survey does not have enough stationary targets for a pose.
    #[error("the survey has {found} stationary targets; a camera pose needs at least {required}")]
    TooFewStationaryInSurvey {
        /// Stationary targets in the survey.
        found: usize,
        /// Required.
        required: usize,
    },
    /// The frames are not the survey camera's size.
    #[error(
        "frame {frame} is {width}x{height} pixels but the survey's camera is {camera_width}x{camera_height}"
    )]
    SizeMismatch {
        /// Frame index.
        frame: usize,
        /// Frame width.
        width: usize,
        /// Frame height.
        height: usize,
        /// Camera width.
        camera_width: u32,
        /// Camera height.
        camera_height: u32,
    },
    /// A target was not found at its ROI in the reference frame.
    #[error(
        "target {id}: not found in the reference frame {frame} at its ROI ({x:.1}, {y:.1}): {reason}"
    )]
    NotDetected {
        /// Target id.
        id: String,
        /// Reference frame.
        frame: usize,
        /// ROI centre column.
        x: f64,
        /// ROI centre row.
        y: f64,
        /// What the detector said.
        reason: String,
    },
    /// A moving target's plane `Z = z0_m` is not below the camera of the reference frame.
    #[error(
        "target {id}: its plane z0_m = {z0_m} m is not at least {MIN_PLANE_DEPTH_M} m below the \
         camera, which the reference frame {frame} puts at Z = {camera_z_m:.3} m: every \
         displacement on it would be zero or meaningless (z0_m is the roof height above the datum)"
    )]
    PlaneNotBelowCamera {
        /// Target id.
        id: String,
        /// Its plane height.
        z0_m: f64,
        /// The reference frame camera centre's height.
        camera_z_m: f64,
        /// Reference frame.
        frame: usize,
    },
    /// The reference frame has no camera pose.
    #[error("reference frame {frame}: no camera pose from the stationary targets: {reason}")]
    NoReferencePose {
        /// Reference frame.
        frame: usize,
        /// Why.
        reason: String,
    },
}

/// One target's measurement in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// The target centre, distorted pixels (NaN when lost).
    pub pixel: Point2,
    /// Tracked or lost.
    pub status: TrackStatus,
}

/// Everything measured in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameResult {
    /// Frame index in the video.
    pub frame: usize,
    /// Exposure start of the frame, seconds (survey time base).
    pub time_s: f64,
    /// Per stationary target (survey order).
    pub stationary: Vec<Observation>,
    /// Per moving target (survey order).
    pub moving: Vec<Observation>,
    /// The camera pose.
    pub pose: PoseEstimate,
    /// Fixed-plane reconstruction (Eq. 8-9).
    pub fixed: FrameReconstruction,
    /// Rigid-roof reconstruction.
    pub rigid: FrameReconstruction,
    /// What went wrong in this frame, each naming the frame (and target).
    pub warnings: Vec<String>,
}

impl FrameResult {
    /// The reconstruction of the given roof model.
    pub fn reconstruction(&self, plane: PlaneMode) -> &FrameReconstruction {
        match plane {
            PlaneMode::Fixed => &self.fixed,
            PlaneMode::Rigid => &self.rigid,
        }
    }
}

enum Tracker {
    Checkerboard(Box<CheckerboardTracker>),
    Rings(Box<RingTracker>),
    /// Not found in reference frame `frame` (only with [`AnalysisOptions::allow_missing`]):
    /// lost in every frame.
    Missing {
        frame: usize,
        detail: String,
    },
}

struct TargetTrack {
    id: String,
    tracker: Tracker,
    reported_lost: bool,
}

/// What a target's detection in the reference frame found, for the detection overlay.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceMarks {
    /// Target id.
    pub id: String,
    /// True for stationary targets.
    pub stationary: bool,
    /// The survey's ROI centre.
    pub roi_centre: Point2,
    /// The detected centre.
    pub centre: Point2,
    /// Checkerboards: the detected corners.
    pub corners: Vec<Point2>,
    /// Rings: the expected ring radii, pixels.
    pub ring_radii_px: Vec<f64>,
}

impl TargetTrack {
    fn marks(&self, roi_centre: Point2, stationary: bool) -> ReferenceMarks {
        let (corners, ring_radii_px) = match &self.tracker {
            Tracker::Checkerboard(t) => (t.reference().corners.clone(), Vec::new()),
            Tracker::Rings(t) => (Vec::new(), t.radii().to_vec()),
            Tracker::Missing { .. } => (Vec::new(), Vec::new()),
        };
        ReferenceMarks {
            id: self.id.clone(),
            stationary,
            roi_centre,
            centre: self.reference().pixel,
            corners,
            ring_radii_px,
        }
    }

    fn reference(&self) -> Observation {
        match &self.tracker {
            Tracker::Checkerboard(t) => Observation {
                pixel: t.reference().centre,
                status: TrackStatus::Tracked,
            },
            Tracker::Rings(t) => {
                let c = t.reference().centre;
                Observation {
                    pixel: Point2::new(c[0], c[1]),
                    status: TrackStatus::Tracked,
                }
            }
            Tracker::Missing { .. } => self.missing(),
        }
    }

    /// The observation of a [`Tracker::Missing`] target, in any frame.
    fn missing(&self) -> Observation {
        let Tracker::Missing { frame, detail } = &self.tracker else {
            unreachable!("called for missing targets")
        };
        Observation {
            pixel: Point2::new(f64::NAN, f64::NAN),
            status: TrackStatus::Lost {
                reason: LostReason::NotDetected {
                    detail: detail.clone(),
                },
                frame: *frame,
            },
        }
    }

    /// True while the tracker is lost and searches for the target again (never for a target
    /// missing from the reference frame).
    fn searching(&self) -> bool {
        match &self.tracker {
            Tracker::Checkerboard(t) => t.is_lost(),
            Tracker::Rings(t) => t.is_lost(),
            Tracker::Missing { .. } => false,
        }
    }

    /// The next frame's observation; `predicted` is where a lost target is searched for.
    fn track(&mut self, frame: &dyn FrameView, predicted: Option<Point2>) -> Observation {
        match &mut self.tracker {
            Tracker::Checkerboard(t) => {
                let r = t.track_predicted(frame, predicted);
                Observation {
                    pixel: r.centre,
                    status: r.status,
                }
            }
            Tracker::Rings(t) => {
                let r = t.track_predicted(frame, predicted.map(|p| [p.x, p.y]));
                Observation {
                    pixel: Point2::new(r.centre[0], r.centre[1]),
                    status: r.status,
                }
            }
            Tracker::Missing { .. } => self.missing(),
        }
    }
}

/// The analysis state between frames.
pub struct Analysis {
    camera: Camera,
    frame_rate_hz: f64,
    start_time_s: f64,
    options: AnalysisOptions,
    stationary_world: Vec<Point3>,
    stationary: Vec<TargetTrack>,
    moving: Vec<TargetTrack>,
    roof: RoofReference,
    previous_pose: Option<Pose>,
    previous_roof: Option<Pose>,
    next_frame: usize,
}

/// A short description of why a target was lost, for statuses and warnings.
pub fn lost_reason_text(reason: &LostReason) -> String {
    match reason {
        LostReason::OutOfFrame => "out_of_frame".into(),
        LostReason::TooFewFeatures { required, found } => {
            format!("too_few_features({found}<{required})")
        }
        LostReason::LowContrast { contrast } => format!("low_contrast({contrast:.3})"),
        LostReason::TrackingFailure { .. } => "tracking_failure".into(),
        LostReason::NotDetected { .. } => "not_detected".into(),
    }
}

/// The median image displacement, from the reference frame, of the targets of a group measured
/// in this frame (`None` for a target not yet tracked or searched), per axis; `None` when none
/// is tracked.
fn group_displacement(
    tracks: &[TargetTrack],
    observations: &[Option<Observation>],
) -> Option<(f64, f64)> {
    let (mut dx, mut dy): (Vec<f64>, Vec<f64>) = tracks
        .iter()
        .zip(observations)
        .filter_map(|(t, o)| {
            let o = o.as_ref()?;
            let r = t.reference().pixel;
            let d = (o.pixel.x - r.x, o.pixel.y - r.y);
            (o.status.is_tracked() && d.0.is_finite() && d.1.is_finite()).then_some(d)
        })
        .unzip();
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        }
    };
    (!dx.is_empty()).then(|| (median(&mut dx), median(&mut dy)))
}

/// The ring radii in pixels of a ring target centred at the world point `centre` (on a
/// horizontal plane), seen from `pose`: the mean distance from the centre's image to the images
/// of four points on each circle.
fn ring_radii_px(camera: &Camera, pose: &Pose, centre: &Point3, rings: &[f64]) -> Option<Vec<f64>> {
    let c = camera.project_world(pose, centre).ok()?;
    rings
        .iter()
        .map(|&r| {
            let mut sum = 0.0;
            for d in [
                Vector3::new(r, 0.0, 0.0),
                Vector3::new(-r, 0.0, 0.0),
                Vector3::new(0.0, r, 0.0),
                Vector3::new(0.0, -r, 0.0),
            ] {
                sum += (camera.project_world(pose, &(centre + d)).ok()? - c).norm();
            }
            Some(sum / 4.0)
        })
        .collect()
}

/// The image vanishing line `K⁻ᵀ R e_z` of horizontal planes seen from `pose` (lens distortion
/// neglected: it is a correction of the ellipse centres, not a measurement).
fn vanishing_line(camera: &Camera, pose: &Pose) -> Option<[f64; 3]> {
    let n = pose.rotation * Vector3::z();
    let l = camera.k().try_inverse()?.transpose() * n;
    Some([l.x, l.y, l.z])
}

impl Analysis {
    /// Starts the analysis on the reference frame (its index `frame`): detects every target at
    /// its survey ROI and returns the state and the reference frame's result.
    pub fn start<F: FrameView + Sync>(
        survey: &Survey,
        frame: usize,
        reference: &F,
        options: AnalysisOptions,
    ) -> Result<(Analysis, FrameResult), AnalysisError> {
        let camera = survey.camera;
        let required = crate::pose::REQUIRED_TARGETS;
        if survey.stationary.len() < required {
            return Err(AnalysisError::TooFewStationaryInSurvey {
                found: survey.stationary.len(),
                required,
            });
        }
        if reference.width() != camera.width as usize
            || reference.height() != camera.height as usize
        {
            return Err(AnalysisError::SizeMismatch {
                frame,
                width: reference.width(),
                height: reference.height(),
                camera_width: camera.width,
                camera_height: camera.height,
            });
        }
        let not_detected = |t: &SurveyTarget, reason: String| AnalysisError::NotDetected {
            id: t.id.clone(),
            frame,
            x: t.roi_px.x,
            y: t.roi_px.y,
            reason,
        };
        let checkerboard = |t: &SurveyTarget| -> Result<TargetTrack, AnalysisError> {
            let n = t
                .corners_to_keep(options.method)
                .expect("checkerboards have corners");
            let view: &dyn FrameView = reference;
            let tr = CheckerboardTracker::init(view, t.roi_px, n, options.checkerboard.clone())
                .map_err(|e| not_detected(t, e.to_string()))?;
            Ok(TargetTrack {
                id: t.id.clone(),
                tracker: Tracker::Checkerboard(Box::new(tr)),
                reported_lost: false,
            })
        };
        let rings = |t: &SurveyTarget, pose: &Pose, centre: &Point3| {
            let Pattern::Rings(r) = &t.pattern else {
                unreachable!("called for ring targets")
            };
            let radii_m: Vec<f64> = r.edges.iter().map(|e| e.radius_m).collect();
            let radii = ring_radii_px(&camera, pose, centre, &radii_m).ok_or_else(|| {
                not_detected(t, "the target's plane is not in front of the camera".into())
            })?;
            let mut tr =
                RingTracker::init(reference, [t.roi_px.x, t.roi_px.y], &radii, options.rings)
                    .map_err(|e| not_detected(t, e.to_string()))?;
            tr.set_vanishing_line(vanishing_line(&camera, pose));
            Ok(TargetTrack {
                id: t.id.clone(),
                tracker: Tracker::Rings(Box::new(tr)),
                reported_lost: false,
            })
        };
        let is_rings = |t: &SurveyTarget| matches!(t.pattern, Pattern::Rings(_));
        // With `allow_missing`, a target not found is kept as lost from this frame on.
        let allow_missing = options.allow_missing;
        let tolerate = |t: &SurveyTarget, r: Result<TargetTrack, AnalysisError>| match r {
            Err(AnalysisError::NotDetected { reason, .. }) if allow_missing => Ok(TargetTrack {
                id: t.id.clone(),
                tracker: Tracker::Missing {
                    frame,
                    detail: reason,
                },
                reported_lost: true,
            }),
            r => r,
        };
        let checkerboard = &checkerboard;
        let rings = &rings;
        let tolerate = &tolerate;

        // Stationary checkerboards first, in parallel; rings need the pose.
        let mut stationary: Vec<Option<TargetTrack>> = survey
            .stationary
            .par_iter()
            .map(|t| {
                (!is_rings(t))
                    .then(|| tolerate(t, checkerboard(t)))
                    .transpose()
            })
            .collect::<Result<_, _>>()?;
        let missing_ids = |tracks: &mut dyn Iterator<Item = &TargetTrack>| -> String {
            let ids: Vec<&str> = tracks
                .filter(|t| matches!(t.tracker, Tracker::Missing { .. }))
                .map(|t| t.id.as_str())
                .collect();
            if ids.is_empty() {
                String::new()
            } else {
                format!(" (not found: {})", ids.join(", "))
            }
        };
        let stationary_world: Vec<Point3> = survey
            .stationary
            .iter()
            .map(|t| {
                t.world_m
                    .expect("stationary targets have world coordinates")
            })
            .collect();
        let pixels = |tracks: &[Option<TargetTrack>]| -> Vec<Point2> {
            tracks
                .iter()
                .map(|t| {
                    t.as_ref()
                        .map(|t| t.reference().pixel)
                        .unwrap_or(Point2::new(f64::NAN, f64::NAN))
                })
                .collect()
        };
        let first = estimate_pose(
            &camera,
            &stationary_world,
            &pixels(&stationary),
            None,
            &options.pose,
        )
        .expect("one pixel per target");
        let Some(pose0) = first.camera_from_world else {
            return Err(AnalysisError::NoReferencePose {
                frame,
                reason: format!(
                    "{}{}",
                    first.status,
                    missing_ids(&mut stationary.iter().flatten())
                ),
            });
        };
        for (slot, t) in stationary.iter_mut().zip(&survey.stationary) {
            if slot.is_none() {
                *slot = Some(tolerate(
                    t,
                    rings(t, &pose0, &t.world_m.expect("stationary")),
                )?);
            }
        }
        let stationary: Vec<TargetTrack> =
            stationary.into_iter().map(|t| t.expect("set")).collect();

        let moving: Vec<TargetTrack> = survey
            .moving
            .par_iter()
            .map(|t| {
                let found = if is_rings(t) {
                    let z0 = t.z0_m.expect("moving targets have a plane");
                    point_on_plane(&camera, &pose0, t.roi_px, z0)
                        .map_err(|_| {
                            not_detected(t, "its ROI's ray does not meet its plane".into())
                        })
                        .and_then(|centre| rings(t, &pose0, &centre))
                } else {
                    checkerboard(t)
                };
                tolerate(t, found)
            })
            .collect::<Result<_, _>>()?;

        let mut analysis = Analysis {
            camera,
            frame_rate_hz: survey.frame_rate_hz,
            start_time_s: survey.start_time_s,
            options,
            stationary_world,
            roof: RoofReference {
                z0: vec![],
                reference_in_world: vec![],
            },
            stationary,
            moving,
            previous_pose: None,
            previous_roof: None,
            next_frame: frame + 1,
        };
        let stationary_obs: Vec<Observation> =
            analysis.stationary.iter().map(|t| t.reference()).collect();
        let moving_obs: Vec<Observation> = analysis.moving.iter().map(|t| t.reference()).collect();
        // The pose with every stationary target (rings included), then the roof reference.
        let pose = estimate_pose(
            &camera,
            &analysis.stationary_world,
            &stationary_obs.iter().map(|o| o.pixel).collect::<Vec<_>>(),
            Some(&pose0),
            &analysis.options.pose,
        )
        .expect("one pixel per target");
        let pose_ref = pose
            .camera_from_world
            .ok_or_else(|| AnalysisError::NoReferencePose {
                frame,
                reason: format!(
                    "{}{}",
                    pose.status,
                    missing_ids(&mut analysis.stationary.iter())
                ),
            })?;
        let z0: Vec<f64> = survey
            .moving
            .iter()
            .map(|t| t.z0_m.expect("moving targets have a plane"))
            .collect();
        // A plane through (or above) the camera centre meets every ray at the camera itself:
        // every displacement on it would be zero.
        let camera_z = pose_ref.inverse().translation.z;
        for (t, &z) in survey.moving.iter().zip(&z0) {
            if !camera_z.is_finite() || camera_z - z < MIN_PLANE_DEPTH_M {
                return Err(AnalysisError::PlaneNotBelowCamera {
                    id: t.id.clone(),
                    z0_m: z,
                    camera_z_m: camera_z,
                    frame,
                });
            }
        }
        let moving_px: Vec<Point2> = moving_obs.iter().map(|o| o.pixel).collect();
        analysis.roof =
            RoofReference::from_frame(&camera, &pose_ref, &moving_px, &z0).map_err(|e| {
                AnalysisError::NoReferencePose {
                    frame,
                    reason: e.to_string(),
                }
            })?;
        let warnings: Vec<String> = analysis
            .stationary
            .iter()
            .zip(&survey.stationary)
            .chain(analysis.moving.iter().zip(&survey.moving))
            .filter_map(|(t, s)| match &t.tracker {
                Tracker::Missing { detail, .. } => Some(format!(
                    "frame {frame}: target {} not found at its ROI ({:.1}, {:.1}) in the reference frame ({detail}); NaN in every frame",
                    t.id, s.roi_px.x, s.roi_px.y
                )),
                _ => None,
            })
            .collect();
        let result = analysis.finish_frame(frame, stationary_obs, moving_obs, pose, warnings);
        Ok((analysis, result))
    }

    /// The index of the frame [`Analysis::step`] expects next.
    pub fn next_frame(&self) -> usize {
        self.next_frame
    }

    /// Ids of the stationary targets (survey order).
    pub fn stationary_ids(&self) -> Vec<&str> {
        self.stationary.iter().map(|t| t.id.as_str()).collect()
    }

    /// Ids of the moving targets (survey order).
    pub fn moving_ids(&self) -> Vec<&str> {
        self.moving.iter().map(|t| t.id.as_str()).collect()
    }

    /// What the reference frame's detections found, stationary targets first (for overlays).
    pub fn reference_marks(&self, survey: &Survey) -> Vec<ReferenceMarks> {
        let s = self
            .stationary
            .iter()
            .zip(&survey.stationary)
            .map(|(t, st)| t.marks(st.roi_px, true));
        let m = self
            .moving
            .iter()
            .zip(&survey.moving)
            .map(|(t, st)| t.marks(st.roi_px, false));
        s.chain(m).collect()
    }

    /// The options in use.
    pub fn options(&self) -> &AnalysisOptions {
        &self.options
    }

    /// Analyses the next frame (index `frame`, after the previous one: a source with gaps in
    /// its numbering skips indices, [`super::FrameSource::gaps_allowed`]).
    pub fn step<F: FrameView + Sync>(&mut self, frame: usize, image: &F) -> FrameResult {
        assert!(frame >= self.next_frame, "frames must be analysed in order");
        self.next_frame = frame + 1;
        // Rings correct their ellipse centres with the vanishing line of the latest pose.
        if let Some(p) = self.previous_pose {
            let line = vanishing_line(&self.camera, &p);
            for t in &mut self.stationary {
                if let Tracker::Rings(r) = &mut t.tracker {
                    r.set_vanishing_line(line);
                }
            }
            for t in &mut self.moving {
                if let Tracker::Rings(r) = &mut t.tracker {
                    r.set_vanishing_line(line);
                }
            }
        }
        // The targets being tracked first; the lost ones after them, searched for where the
        // tracked ones' motion puts them (`None`: not searched in this pass).
        let track_all = |tracks: &mut Vec<TargetTrack>,
                         predicted: Option<&[Option<Point2>]>|
         -> Vec<Option<Observation>> {
            tracks
                .par_iter_mut()
                .enumerate()
                .map(|(i, t)| {
                    let view: &dyn FrameView = image;
                    match predicted {
                        None => (!t.searching()).then(|| t.track(view, None)),
                        Some(p) => t.searching().then(|| t.track(view, p[i])),
                    }
                })
                .collect()
        };
        let mut stationary = track_all(&mut self.stationary, None);
        let mut moving = track_all(&mut self.moving, None);
        if self
            .stationary
            .iter()
            .chain(&self.moving)
            .any(TargetTrack::searching)
        {
            let ds = group_displacement(&self.stationary, &stationary);
            let dm = group_displacement(&self.moving, &moving);
            let predict = |tracks: &[TargetTrack], own: Option<(f64, f64)>| {
                let d = own.or(ds).or(dm);
                tracks
                    .iter()
                    .map(|t| {
                        let (d, r) = (d?, t.reference().pixel);
                        Some(Point2::new(r.x + d.0, r.y + d.1))
                    })
                    .collect::<Vec<_>>()
            };
            let (ps, pm) = (predict(&self.stationary, ds), predict(&self.moving, dm));
            for (obs, found) in [
                (&mut stationary, track_all(&mut self.stationary, Some(&ps))),
                (&mut moving, track_all(&mut self.moving, Some(&pm))),
            ] {
                for (o, f) in obs.iter_mut().zip(found) {
                    if f.is_some() {
                        *o = f;
                    }
                }
            }
        }
        let stationary: Vec<Observation> = stationary
            .into_iter()
            .map(|o| o.expect("every target tracked or searched"))
            .collect();
        let moving: Vec<Observation> = moving
            .into_iter()
            .map(|o| o.expect("every target tracked or searched"))
            .collect();
        let mut warnings = Vec::new();
        for (t, o) in self
            .stationary
            .iter_mut()
            .zip(&stationary)
            .chain(self.moving.iter_mut().zip(&moving))
        {
            match &o.status {
                TrackStatus::Lost { reason, frame: k } if !t.reported_lost => {
                    t.reported_lost = true;
                    warnings.push(format!(
                        "frame {frame}: target {} lost ({}); NaN from frame {k} until it is re-acquired",
                        t.id,
                        lost_reason_text(reason)
                    ));
                }
                TrackStatus::Reacquired { lost_frame } => {
                    t.reported_lost = false;
                    warnings.push(format!(
                        "frame {frame}: target {} re-acquired (lost since frame {lost_frame})",
                        t.id
                    ));
                }
                _ => {}
            }
        }
        let pixels: Vec<Point2> = stationary.iter().map(|o| o.pixel).collect();
        let pose = estimate_pose(
            &self.camera,
            &self.stationary_world,
            &pixels,
            self.previous_pose.as_ref(),
            &self.options.pose,
        )
        .expect("one pixel per target");
        if let PoseStatus::NoPose {
            reason,
            usable,
            required,
        } = pose.status
        {
            warnings.push(format!(
                "frame {frame}: no camera pose ({reason:?}: {usable} usable stationary targets, {required} required); displacements are NaN"
            ));
        }
        self.finish_frame(frame, stationary, moving, pose, warnings)
    }

    fn finish_frame(
        &mut self,
        frame: usize,
        stationary: Vec<Observation>,
        moving: Vec<Observation>,
        pose: PoseEstimate,
        mut warnings: Vec<String>,
    ) -> FrameResult {
        let pixels: Vec<Point2> = moving.iter().map(|o| o.pixel).collect();
        let cam = pose.camera_from_world.as_ref();
        let run = |mode: PlaneMode, warm: Option<&Pose>| {
            let o = ReconstructOptions {
                mode,
                ..self.options.reconstruct
            };
            reconstruct_frame(&self.camera, &self.roof, cam, &pixels, warm, &o)
                .expect("one pixel per moving target")
        };
        let fixed = run(PlaneMode::Fixed, None);
        let rigid = run(PlaneMode::Rigid, self.previous_roof.as_ref());
        if cam.is_some()
            && let crate::reconstruct::FrameStatus::TooFewTargets { usable, required } =
                rigid.status
            && self.options.plane == PlaneMode::Rigid
        {
            warnings.push(format!(
                "frame {frame}: rigid roof needs {required} tracked moving targets, {usable} usable"
            ));
        }
        if pose.camera_from_world.is_some() {
            self.previous_pose = pose.camera_from_world;
        }
        if rigid.world_from_roof_ref.is_some() {
            self.previous_roof = rigid.world_from_roof_ref;
        }
        FrameResult {
            frame,
            time_s: self.start_time_s + frame as f64 / self.frame_rate_hz,
            stationary,
            moving,
            pose,
            fixed,
            rigid,
            warnings,
        }
    }
}
