//! Camera pose per frame from the stationary targets: SQPnP (a non-iterative, globally optimal
//! PnP), then Levenberg-Marquardt on the pixel reprojection error of Eq. (7), warm-started from
//! the previous frame, with leave-one-out outlier rejection.
//!
//! Tracked pixels are undistorted once with the camera's lens model
//! ([`Camera::undistort_pixel`]) and used as normalised coordinates from then on; the cost that
//! LM minimises is the reprojection error in *ideal* (undistorted) pixels,
//! `Σ ‖K₂ (π(R Xᵢ + t) − nᵢ)‖²`, the same cost OpenCV's `solvePnPRefineLM` minimises when given
//! the undistorted pixels and no distortion.
//!
//! # Robustness
//!
//! A frame's fit is accepted when every inlier reprojects within
//! [`PoseOptions::inlier_threshold_px`] (default 2 px: about 4σ for the 0.5 px worst tracking noise
//! studied, so a clean frame is not trimmed, while a mis-tracked target of a few pixels is caught).
//! Otherwise each remaining target in turn is left out, the pose is refitted from the others
//! (warm start, and SQPnP when the warm start does not fit), and the target whose removal lowers
//! the cost most is rejected; this repeats up to [`PoseOptions::max_outliers`] times. Rejected
//! targets that reproject within the threshold under the final pose are taken back. A frame with
//! fewer than 4 usable targets (non-finite pixel or world point, or a pixel the lens model cannot
//! undistort), or whose consensus leaves fewer than 4, is [`PoseStatus::NoPose`]: no pose is
//! returned, never a reused one.

mod refine;
mod sqpnp;

pub use refine::{LmOptions, LmOutcome, RigidProblem, Termination, refine_rigid};
pub use sqpnp::{SqpnpOptions, SqpnpSolution, sqpnp};

pub(crate) use refine::k2_of;

use crate::geometry::{Camera, Point2, Point3, Pose};

/// The fewest stationary targets that give a pose.
pub const REQUIRED_TARGETS: usize = 4;

/// Errors of the pose module (the caller's fault: inconsistent inputs).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// World points and pixels differ in number.
    #[error("{points} world points but {pixels} image points")]
    LengthMismatch {
        /// Number of world points.
        points: usize,
        /// Number of image points.
        pixels: usize,
    },
    /// Too few correspondences for the solver.
    #[error("{found} usable correspondences, {required} required")]
    TooFewCorrespondences {
        /// Required number.
        required: usize,
        /// Usable number.
        found: usize,
    },
    /// The configuration determines no pose.
    #[error("degenerate configuration: {reason}")]
    Degenerate {
        /// What is degenerate.
        reason: &'static str,
    },
}

/// Options of [`estimate_pose`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseOptions {
    /// A target is an inlier when its reprojection error (ideal pixels) is at most this.
    pub inlier_threshold_px: f64,
    /// At most this many targets are rejected per frame.
    pub max_outliers: usize,
    /// Run SQPnP even when the warm start fits (slower; for checking).
    pub always_run_pnp: bool,
    /// How many of SQPnP's local minima (best first) are refined by LM.
    pub pnp_candidates: usize,
    /// The LM refinement.
    pub lm: LmOptions,
    /// The SQPnP search.
    pub sqpnp: SqpnpOptions,
}

impl Default for PoseOptions {
    fn default() -> PoseOptions {
        PoseOptions {
            inlier_threshold_px: 2.0,
            max_outliers: 3,
            always_run_pnp: false,
            pnp_candidates: 4,
            lm: LmOptions::default(),
            sqpnp: SqpnpOptions::default(),
        }
    }
}

/// Why a frame has no pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum NoPoseReason {
    /// Fewer than [`REQUIRED_TARGETS`] targets had a finite, undistortable pixel and world point.
    TooFewUsable,
    /// Outlier rejection left fewer than [`REQUIRED_TARGETS`] consistent targets, or could not make
    /// every remaining target fit within the threshold.
    NoConsensus,
    /// The targets determine no pose (collinear, or every solution behind the camera).
    Degenerate,
}

/// The verdict on one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum PoseStatus {
    /// A pose was estimated and every inlier fits within the threshold.
    Ok,
    /// No pose for this frame.
    NoPose {
        /// Why.
        reason: NoPoseReason,
        /// Targets that were usable (or, for `NoConsensus`, consistent).
        usable: usize,
        /// Targets required ([`REQUIRED_TARGETS`]).
        required: usize,
    },
}

impl std::fmt::Display for PoseStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PoseStatus::Ok => write!(f, "a pose fits every inlier"),
            PoseStatus::NoPose {
                reason,
                usable,
                required,
            } => match reason {
                NoPoseReason::TooFewUsable => write!(
                    f,
                    "only {usable} stationary targets have a finite pixel and world point; a \
                     pose needs {required}"
                ),
                NoPoseReason::NoConsensus => write!(
                    f,
                    "only {usable} stationary targets agree on one pose after outlier \
                     rejection; a pose needs {required}"
                ),
                NoPoseReason::Degenerate => write!(
                    f,
                    "the {usable} stationary targets determine no pose: their world points are \
                     collinear (or nearly so), or every solution puts them behind the camera"
                ),
            },
        }
    }
}

/// Where the accepted pose started from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum PoseSource {
    /// LM from the warm start (the previous frame's pose).
    WarmStart,
    /// LM from an SQPnP solution.
    Pnp,
    /// No pose.
    None,
}

/// The camera pose of one frame and how it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseEstimate {
    /// `camera_from_world` (`x ~ K (R X + t)`); `None` exactly when the status is `NoPose`.
    pub camera_from_world: Option<Pose>,
    /// Ok, or why not.
    pub status: PoseStatus,
    /// RMS over the inliers of the reprojection error, ideal pixels (NaN without a pose).
    pub reprojection_rms_px: f64,
    /// Per input target: its reprojection error in ideal pixels (NaN when unusable or no pose).
    pub residuals_px: Vec<f64>,
    /// Per input target: used in the final fit.
    pub inliers: Vec<bool>,
    /// Per input target: usable (finite and undistortable).
    pub usable: Vec<bool>,
    /// LM iterations of the final fit.
    pub iterations: usize,
    /// Why the final LM stopped (`Degenerate` without a pose).
    pub termination: Termination,
    /// Final cost `Σ ‖rᵢ‖²` over the inliers, px².
    pub final_cost_px2: f64,
    /// Where the accepted pose started from.
    pub source: PoseSource,
}

/// The undistorted normalised coordinates of a (distorted) pixel, or `None` when the pixel is not
/// finite or the lens model cannot be inverted there.
pub fn undistort_to_normalized(camera: &Camera, pixel: Point2) -> Option<Point2> {
    if !(pixel.x.is_finite() && pixel.y.is_finite()) {
        return None;
    }
    let ideal = camera.undistort_pixel(pixel).ok()?;
    let n = camera.pixel_to_normalized(ideal);
    (n.x.is_finite() && n.y.is_finite()).then_some(n)
}

/// Undistorts tracked pixels: the ideal (pinhole) pixel of each, `None` where it cannot be had.
pub fn undistort_pixels(camera: &Camera, pixels: &[Point2]) -> Vec<Option<Point2>> {
    pixels
        .iter()
        .map(|&p| undistort_to_normalized(camera, p).map(|n| camera.normalized_to_pixel(n)))
        .collect()
}

struct Fit {
    pose: Pose,
    outcome: LmOutcome,
    source: PoseSource,
}

struct Frame<'a> {
    points: &'a [Point3],
    normalized: Vec<Point2>,
    k2: nalgebra::Matrix2<f64>,
    options: &'a PoseOptions,
}

impl Frame<'_> {
    fn problem<'b>(&'b self, weights: &'b [f64]) -> RigidProblem<'b> {
        RigidProblem {
            points: self.points,
            normalized: &self.normalized,
            weights,
            k2: self.k2,
            outer: Pose::identity(),
        }
    }

    fn residual_px(&self, pose: &Pose, i: usize) -> f64 {
        let w = [1.0];
        let p = RigidProblem {
            points: std::slice::from_ref(&self.points[i]),
            normalized: std::slice::from_ref(&self.normalized[i]),
            weights: &w,
            k2: self.k2,
            outer: Pose::identity(),
        };
        p.residual(pose, 0).map_or(f64::INFINITY, |r| r.norm())
    }

    fn fits_all(&self, pose: &Pose, weights: &[f64]) -> bool {
        (0..weights.len())
            .filter(|&i| weights[i] > 0.0)
            .all(|i| self.residual_px(pose, i) <= self.options.inlier_threshold_px)
    }

    /// LM from the warm start; SQPnP + LM when there is none, it does not fit, or always asked.
    fn fit(&self, weights: &[f64], warm: Option<&Pose>) -> Option<Fit> {
        let problem = self.problem(weights);
        let mut best: Option<Fit> = None;
        let consider = |fit: Fit, best: &mut Option<Fit>| {
            if fit.outcome.final_cost.is_finite()
                && best
                    .as_ref()
                    .is_none_or(|b| fit.outcome.final_cost < b.outcome.final_cost)
            {
                *best = Some(fit);
            }
        };
        if let Some(w) = warm {
            let outcome = refine_rigid(&problem, w, &self.options.lm);
            consider(
                Fit {
                    pose: outcome.transform,
                    outcome,
                    source: PoseSource::WarmStart,
                },
                &mut best,
            );
        }
        let warm_fits = best
            .as_ref()
            .is_some_and(|b| self.fits_all(&b.pose, weights));
        if !warm_fits || self.options.always_run_pnp {
            if let Ok(solutions) = sqpnp(
                self.points,
                &self.normalized,
                Some(weights),
                &self.options.sqpnp,
            ) {
                for s in solutions.iter().take(self.options.pnp_candidates.max(1)) {
                    let outcome = refine_rigid(&problem, &s.camera_from_world, &self.options.lm);
                    consider(
                        Fit {
                            pose: outcome.transform,
                            outcome,
                            source: PoseSource::Pnp,
                        },
                        &mut best,
                    );
                }
            }
        }
        best
    }
}

/// Estimates the camera pose of one frame from stationary targets.
///
/// `points_in_world[i]` is seen at the (distorted) pixel `pixels[i]`; either may be NaN (a lost
/// track, an unsurveyed target): such a target is unusable. `warm_start` is the previous frame's
/// pose. Errors only on inconsistent input lengths; everything else is in the returned status.
pub fn estimate_pose(
    camera: &Camera,
    points_in_world: &[Point3],
    pixels: &[Point2],
    warm_start: Option<&Pose>,
    options: &PoseOptions,
) -> Result<PoseEstimate, PoseError> {
    let n = points_in_world.len();
    if pixels.len() != n {
        return Err(PoseError::LengthMismatch {
            points: n,
            pixels: pixels.len(),
        });
    }
    let mut usable = vec![false; n];
    let mut normalized = vec![Point2::origin(); n];
    for i in 0..n {
        let p = &points_in_world[i];
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            continue;
        }
        if let Some(q) = undistort_to_normalized(camera, pixels[i]) {
            normalized[i] = q;
            usable[i] = true;
        }
    }
    let usable_count = usable.iter().filter(|&&u| u).count();
    let no_pose = |reason, count, usable: Vec<bool>| PoseEstimate {
        camera_from_world: None,
        status: PoseStatus::NoPose {
            reason,
            usable: count,
            required: REQUIRED_TARGETS,
        },
        reprojection_rms_px: f64::NAN,
        residuals_px: vec![f64::NAN; n],
        inliers: vec![false; n],
        usable,
        iterations: 0,
        termination: Termination::Degenerate,
        final_cost_px2: f64::NAN,
        source: PoseSource::None,
    };
    if usable_count < REQUIRED_TARGETS {
        return Ok(no_pose(NoPoseReason::TooFewUsable, usable_count, usable));
    }
    let frame = Frame {
        points: points_in_world,
        normalized,
        k2: k2_of(camera),
        options,
    };
    let mut weights: Vec<f64> = usable.iter().map(|&u| if u { 1.0 } else { 0.0 }).collect();
    let Some(mut fit) = frame.fit(&weights, warm_start) else {
        return Ok(no_pose(NoPoseReason::Degenerate, usable_count, usable));
    };

    // Greedy leave-one-out rejection.
    let mut rejected = 0;
    while !frame.fits_all(&fit.pose, &weights) {
        let inliers = weights.iter().filter(|&&w| w > 0.0).count();
        if rejected >= options.max_outliers || inliers <= REQUIRED_TARGETS {
            return Ok(no_pose(NoPoseReason::NoConsensus, inliers, usable));
        }
        let mut best: Option<(usize, Fit)> = None;
        for j in 0..n {
            if weights[j] <= 0.0 {
                continue;
            }
            weights[j] = 0.0;
            if let Some(f) = frame.fit(&weights, Some(&fit.pose))
                && best
                    .as_ref()
                    .is_none_or(|(_, b)| f.outcome.final_cost < b.outcome.final_cost)
            {
                best = Some((j, f));
            }
            weights[j] = 1.0;
        }
        let Some((j, f)) = best else {
            return Ok(no_pose(NoPoseReason::NoConsensus, inliers, usable));
        };
        weights[j] = 0.0;
        fit = f;
        rejected += 1;
    }
    // Take back rejected targets that fit the final pose.
    if rejected > 0 {
        let before = weights.clone();
        for i in 0..n {
            if usable[i]
                && weights[i] == 0.0
                && frame.residual_px(&fit.pose, i) <= options.inlier_threshold_px
            {
                weights[i] = 1.0;
            }
        }
        if weights != before {
            match frame.fit(&weights, Some(&fit.pose)) {
                Some(f) if frame.fits_all(&f.pose, &weights) => fit = f,
                _ => weights = before,
            }
        }
    }

    let inliers: Vec<bool> = weights.iter().map(|&w| w > 0.0).collect();
    let residuals_px: Vec<f64> = (0..n)
        .map(|i| {
            if usable[i] {
                frame.residual_px(&fit.pose, i)
            } else {
                f64::NAN
            }
        })
        .collect();
    let inlier_count = inliers.iter().filter(|&&b| b).count();
    let cost: f64 = (0..n)
        .filter(|&i| inliers[i])
        .map(|i| residuals_px[i] * residuals_px[i])
        .sum();
    Ok(PoseEstimate {
        camera_from_world: Some(fit.pose),
        status: PoseStatus::Ok,
        reprojection_rms_px: (cost / inlier_count as f64).sqrt(),
        residuals_px,
        inliers,
        usable,
        iterations: fit.outcome.iterations,
        termination: fit.outcome.termination,
        final_cost_px2: cost,
        source: fit.source,
    })
}
