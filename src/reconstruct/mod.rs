//! World positions and displacements of the moving (roof) targets from their tracked pixels and
//! the frame's camera pose.
//!
//! Two models of the roof:
//!
//! - [`PlaneMode::Fixed`], the article's assumption (Eq. 8-9): each target's undistorted centre is
//!   back-projected and intersected with its plane `Z = Z0`. Vertical motion and tilt of the roof
//!   are invisible and leak into the horizontal result (a target seen at horizontal offset `d` from
//!   the camera, at height `H` below it, moving vertically by `δz` appears to move horizontally by
//!   `δz · d / H`).
//! - [`PlaneMode::Rigid`], beyond the article: the roof is a rigid diaphragm. Its targets' world
//!   positions in the reference frame come from the fixed-plane reconstruction of that frame; in
//!   every frame the roof's 6-DoF motion `world_from_roof_ref` is the Levenberg-Marquardt minimiser
//!   of the reprojection error of all tracked roof targets through the frame's camera pose,
//!   warm-started from the previous frame. This recovers vertical motion and tilt and reports
//!   displacements in X, Y and Z. A target whose residual exceeds
//!   [`ReconstructOptions::inlier_threshold_px`] is dropped from the fit (worst first, while at least
//!   [`RIGID_REQUIRED_TARGETS`] remain) and its displacement still follows from the roof's motion.
//!
//! Displacements are relative to the reference frame (frame 0). Anything missing (no pose, a lost
//! track, a target without a reference position) is NaN with a status saying why.

use crate::geometry::{Camera, Point2, Point3, Pose, Vector3, reconstruct_on_plane};
use crate::pose::{
    LmOptions, RigidProblem, Termination, k2_of, refine_rigid, undistort_to_normalized,
};

/// The fewest tracked targets that determine the roof's rigid motion.
pub const RIGID_REQUIRED_TARGETS: usize = 3;

/// Errors of the reconstruction (the caller's fault).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReconstructError {
    /// Inputs of different lengths.
    #[error("{what}: {found} entries, {expected} expected (one per moving target)")]
    LengthMismatch {
        /// Which input.
        what: &'static str,
        /// Its length.
        found: usize,
        /// The number of moving targets.
        expected: usize,
    },
    /// A target's plane height is not finite.
    #[error("moving target {index} has a non-finite plane height Z0 = {z0}")]
    BadPlane {
        /// Target index.
        index: usize,
        /// The value.
        z0: f64,
    },
}

/// How the roof is modelled (`--plane fixed|rigid`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlaneMode {
    /// Each target stays on its plane `Z = Z0` (the article, Eq. 8-9).
    #[default]
    Fixed,
    /// The roof moves as a rigid body in 6 DoF.
    Rigid,
}

/// Options of [`reconstruct_frame`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReconstructOptions {
    /// The roof model.
    pub mode: PlaneMode,
    /// Rigid mode: a target is dropped from the fit when its reprojection error exceeds this
    /// (ideal pixels). 2 px as for the camera pose.
    pub inlier_threshold_px: f64,
    /// Rigid mode: the LM solver.
    pub lm: LmOptions,
}

impl Default for ReconstructOptions {
    fn default() -> ReconstructOptions {
        ReconstructOptions {
            mode: PlaneMode::Fixed,
            inlier_threshold_px: 2.0,
            lm: LmOptions::default(),
        }
    }
}

/// The reference state: each moving target's plane and its world position in the reference frame.
#[derive(Debug, Clone, PartialEq)]
pub struct RoofReference {
    /// Plane height `Z0` of each target, metres.
    pub z0: Vec<f64>,
    /// World position of each target in the reference frame (NaN when it could not be had).
    pub reference_in_world: Vec<Point3>,
}

/// The state of one target in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum TargetStatus {
    /// Reconstructed from its own track.
    Observed,
    /// Rigid mode: not used in the fit (lost track or outlier), displacement from the roof's motion.
    Inferred,
    /// Rigid mode: tracked but rejected as an outlier; displacement from the roof's motion.
    Outlier,
    /// The track is missing (non-finite or not undistortable pixel).
    Missing,
    /// The target has no reference position.
    NoReference,
    /// The ray does not meet the plane in front of the camera.
    NoIntersection,
    /// The frame has no camera pose or no roof motion.
    NoFrame,
}

/// One target in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetReconstruction {
    /// World position (NaN when unknown).
    pub position_in_world: Point3,
    /// Displacement from the reference frame in world X, Y, Z (Z is 0 in fixed mode by
    /// assumption; NaN when unknown).
    pub displacement: Vector3,
    /// How it was obtained.
    pub status: TargetStatus,
    /// Reprojection error of the reconstructed position (ideal pixels): 0 in fixed mode (the
    /// intersection lies on the ray), the fit residual in rigid mode, NaN when not observed.
    pub residual_px: f64,
}

/// The verdict on one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum FrameStatus {
    /// Reconstructed.
    Ok,
    /// No camera pose for this frame: everything NaN.
    NoPose,
    /// Rigid mode: too few tracked targets with a reference position.
    TooFewTargets {
        /// Targets available.
        usable: usize,
        /// Targets required ([`RIGID_REQUIRED_TARGETS`]).
        required: usize,
    },
}

/// The reconstruction of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameReconstruction {
    /// Ok, or why not.
    pub status: FrameStatus,
    /// The roof model used.
    pub mode: PlaneMode,
    /// Per moving target.
    pub targets: Vec<TargetReconstruction>,
    /// Rigid mode: the roof's motion since the reference frame (`None` in fixed mode or on failure).
    pub world_from_roof_ref: Option<Pose>,
    /// RMS reprojection error over the targets used, ideal pixels (0 in fixed mode, NaN on failure).
    pub reprojection_rms_px: f64,
    /// Rigid mode: LM iterations (0 in fixed mode).
    pub iterations: usize,
    /// Rigid mode: why LM stopped (`None` in fixed mode or when it did not run).
    pub termination: Option<Termination>,
}

/// Eq. (8)-(9) for one pixel: the world point on `Z = z0` seen at a (distorted) pixel.
pub fn point_on_plane(
    camera: &Camera,
    camera_from_world: &Pose,
    pixel: Point2,
    z0: f64,
) -> Result<Point3, TargetStatus> {
    let n = undistort_to_normalized(camera, pixel).ok_or(TargetStatus::Missing)?;
    // With K⁻¹ of the identity the undistorted "pixel" is the normalised point itself.
    reconstruct_on_plane(&nalgebra::Matrix3::identity(), camera_from_world, n, z0)
        .ok_or(TargetStatus::NoIntersection)
}

fn check(what: &'static str, found: usize, expected: usize) -> Result<(), ReconstructError> {
    if found == expected {
        Ok(())
    } else {
        Err(ReconstructError::LengthMismatch {
            what,
            found,
            expected,
        })
    }
}

const NAN3: Point3 = Point3::new(f64::NAN, f64::NAN, f64::NAN);

impl RoofReference {
    /// The reference state from the reference frame's pose and pixels (fixed-plane intersection).
    /// Targets that cannot be reconstructed get a NaN position.
    pub fn from_frame(
        camera: &Camera,
        camera_from_world: &Pose,
        pixels: &[Point2],
        z0: &[f64],
    ) -> Result<RoofReference, ReconstructError> {
        check("pixels", pixels.len(), z0.len())?;
        for (index, &z) in z0.iter().enumerate() {
            if !z.is_finite() {
                return Err(ReconstructError::BadPlane { index, z0: z });
            }
        }
        let reference_in_world = pixels
            .iter()
            .zip(z0)
            .map(|(&px, &z)| point_on_plane(camera, camera_from_world, px, z).unwrap_or(NAN3))
            .collect();
        Ok(RoofReference {
            z0: z0.to_vec(),
            reference_in_world,
        })
    }

    /// Number of moving targets.
    pub fn len(&self) -> usize {
        self.z0.len()
    }

    /// True when there are no moving targets.
    pub fn is_empty(&self) -> bool {
        self.z0.is_empty()
    }
}

/// Reconstructs one frame's moving targets.
///
/// `camera_from_world` is the frame's pose (`None` for a `NoPose` frame: all NaN), `pixels` the
/// tracked (distorted) centres, one per target of `reference` (NaN when lost). `warm_start` is the
/// previous frame's `world_from_roof_ref` (rigid mode; identity when `None`).
pub fn reconstruct_frame(
    camera: &Camera,
    reference: &RoofReference,
    camera_from_world: Option<&Pose>,
    pixels: &[Point2],
    warm_start: Option<&Pose>,
    options: &ReconstructOptions,
) -> Result<FrameReconstruction, ReconstructError> {
    let n = reference.len();
    check("pixels", pixels.len(), n)?;
    let failed = |status: FrameStatus, target: TargetStatus| FrameReconstruction {
        status,
        mode: options.mode,
        targets: vec![
            TargetReconstruction {
                position_in_world: NAN3,
                displacement: Vector3::repeat(f64::NAN),
                status: target,
                residual_px: f64::NAN,
            };
            n
        ],
        world_from_roof_ref: None,
        reprojection_rms_px: f64::NAN,
        iterations: 0,
        termination: None,
    };
    let Some(pose) = camera_from_world else {
        return Ok(failed(FrameStatus::NoPose, TargetStatus::NoFrame));
    };
    match options.mode {
        PlaneMode::Fixed => Ok(fixed(camera, reference, pose, pixels)),
        PlaneMode::Rigid => Ok(rigid(camera, reference, pose, pixels, warm_start, options)
            .unwrap_or_else(|usable| {
                failed(
                    FrameStatus::TooFewTargets {
                        usable,
                        required: RIGID_REQUIRED_TARGETS,
                    },
                    TargetStatus::NoFrame,
                )
            })),
    }
}

fn fixed(
    camera: &Camera,
    reference: &RoofReference,
    pose: &Pose,
    pixels: &[Point2],
) -> FrameReconstruction {
    let targets = (0..reference.len())
        .map(|i| {
            let r = reference.reference_in_world[i];
            match point_on_plane(camera, pose, pixels[i], reference.z0[i]) {
                Ok(p) if r.x.is_finite() => TargetReconstruction {
                    position_in_world: p,
                    displacement: Vector3::new(p.x - r.x, p.y - r.y, 0.0),
                    status: TargetStatus::Observed,
                    residual_px: 0.0,
                },
                Ok(p) => TargetReconstruction {
                    position_in_world: p,
                    displacement: Vector3::repeat(f64::NAN),
                    status: TargetStatus::NoReference,
                    residual_px: 0.0,
                },
                Err(status) => TargetReconstruction {
                    position_in_world: NAN3,
                    displacement: Vector3::repeat(f64::NAN),
                    status,
                    residual_px: f64::NAN,
                },
            }
        })
        .collect();
    FrameReconstruction {
        status: FrameStatus::Ok,
        mode: PlaneMode::Fixed,
        targets,
        world_from_roof_ref: None,
        reprojection_rms_px: 0.0,
        iterations: 0,
        termination: None,
    }
}

/// Rigid mode; `Err(usable)` when too few targets are available.
fn rigid(
    camera: &Camera,
    reference: &RoofReference,
    pose: &Pose,
    pixels: &[Point2],
    warm_start: Option<&Pose>,
    options: &ReconstructOptions,
) -> Result<FrameReconstruction, usize> {
    let n = reference.len();
    let mut normalized = vec![Point2::origin(); n];
    let mut status = vec![TargetStatus::Inferred; n];
    let mut weights = vec![0.0; n];
    for i in 0..n {
        let r = reference.reference_in_world[i];
        if !(r.x.is_finite() && r.y.is_finite() && r.z.is_finite()) {
            status[i] = TargetStatus::NoReference;
            continue;
        }
        match undistort_to_normalized(camera, pixels[i]) {
            Some(q) => {
                normalized[i] = q;
                weights[i] = 1.0;
                status[i] = TargetStatus::Observed;
            }
            None => status[i] = TargetStatus::Inferred,
        }
    }
    let usable = weights.iter().filter(|&&w| w > 0.0).count();
    if usable < RIGID_REQUIRED_TARGETS {
        return Err(usable);
    }
    let k2 = k2_of(camera);
    let points = &reference.reference_in_world[..];
    let start = warm_start.copied().unwrap_or_else(Pose::identity);
    let mut outcome = refine_rigid(
        &make_problem(points, &normalized, &weights, k2, *pose),
        &start,
        &options.lm,
    );
    // Trim the worst target while it exceeds the threshold.
    loop {
        let p = make_problem(points, &normalized, &weights, k2, *pose);
        let worst = (0..n)
            .filter(|&i| weights[i] > 0.0)
            .map(|i| {
                let e = p
                    .residual(&outcome.transform, i)
                    .map_or(f64::INFINITY, |r| r.norm());
                (i, e)
            })
            .max_by(|a, b| a.1.total_cmp(&b.1));
        match worst {
            Some((i, e))
                if e > options.inlier_threshold_px
                    && usable_count(&weights) > RIGID_REQUIRED_TARGETS =>
            {
                weights[i] = 0.0;
                status[i] = TargetStatus::Outlier;
                outcome = refine_rigid(
                    &make_problem(points, &normalized, &weights, k2, *pose),
                    &outcome.transform,
                    &options.lm,
                );
            }
            _ => break,
        }
    }
    let motion = outcome.transform;
    let p_all = make_problem(points, &normalized, &weights, k2, *pose);
    let mut sq = 0.0;
    let targets = (0..n)
        .map(|i| {
            let r = reference.reference_in_world[i];
            if status[i] == TargetStatus::NoReference {
                return TargetReconstruction {
                    position_in_world: NAN3,
                    displacement: Vector3::repeat(f64::NAN),
                    status: TargetStatus::NoReference,
                    residual_px: f64::NAN,
                };
            }
            let q = motion.transform_point(&r);
            let residual_px = if status[i] == TargetStatus::Inferred {
                f64::NAN
            } else {
                p_all
                    .residual(&motion, i)
                    .map_or(f64::INFINITY, |e| e.norm())
            };
            if weights[i] > 0.0 {
                sq += residual_px * residual_px;
            }
            TargetReconstruction {
                position_in_world: q,
                displacement: q - r,
                status: status[i],
                residual_px,
            }
        })
        .collect();
    let used = usable_count(&weights);
    Ok(FrameReconstruction {
        status: FrameStatus::Ok,
        mode: PlaneMode::Rigid,
        targets,
        world_from_roof_ref: Some(motion),
        reprojection_rms_px: (sq / used as f64).sqrt(),
        iterations: outcome.iterations,
        termination: Some(outcome.termination),
    })
}

fn usable_count(weights: &[f64]) -> usize {
    weights.iter().filter(|&&w| w > 0.0).count()
}

fn make_problem<'a>(
    points: &'a [Point3],
    normalized: &'a [Point2],
    weights: &'a [f64],
    k2: nalgebra::Matrix2<f64>,
    outer: Pose,
) -> RigidProblem<'a> {
    RigidProblem {
        points,
        normalized,
        weights,
        k2,
        outer,
    }
}
