//! The error budget of a simulated run: which stage of the measurement contributes how much.
//!
//! The measured chain is `pixels (trackers) → camera pose (PnP + LM from the stationary targets,
//! with the survey's calibration and coordinates) → ray ∩ plane Z = Z0`. Each variant below
//! replaces one stage (or a group) with the simulator's exact answer and keeps the others as
//! measured; the displacement error of each variant, against the exact truth at each target's
//! own exposure instant, is then compared with the measured one:
//!
//! | variant | pixels | calibration | pose | plane height |
//! | --- | --- | --- | --- | --- |
//! | `measured` | tracked | survey | estimated | Z0 |
//! | `exact_pixels` | exact | survey | estimated | Z0 |
//! | `exact_pose` | tracked | survey | exact | Z0 |
//! | `exact_plane` | tracked | survey | estimated | exact Z of the target at that instant |
//! | `exact_survey` | tracked | exact (and exact stationary coordinates) | estimated | Z0 |
//! | `only_plane` | exact | exact | exact | Z0 |
//! | `only_rolling_shutter` | exact | exact | estimated | exact |
//! | `all_exact` | exact | exact | exact | exact |
//!
//! `only_plane` is the error of the constant-Z assumption alone (vertical motion and tilt of the
//! roof); `only_rolling_shutter` is the pose error that a rolling shutter causes even with exact
//! pixels (stationary targets on different rows are exposed at different instants of a drifting
//! camera); `all_exact` must be zero to rounding (a check of the bookkeeping). "Exact pose" is the
//! camera at the instant each target's centre was exposed. Every variant is scored on the
//! target-frames that the measured chain has: a target it lost (or never found) and a frame
//! without a pose count in no row, so that the rows compare the same samples.

use serde::Serialize;

use crate::geometry::{Camera, Point2, Point3, Pose};
use crate::motion::truth::Truth;
use crate::pose::{PoseOptions, estimate_pose};
use crate::reconstruct::point_on_plane;
use crate::survey::Survey;

/// What the run measured in one frame (the inputs of the budget).
#[derive(Debug, Clone, PartialEq)]
pub struct FramePixels {
    /// Frame index.
    pub frame: usize,
    /// Tracked centres of the stationary targets (survey order; NaN when lost).
    pub stationary: Vec<Point2>,
    /// Tracked centres of the moving targets (survey order; NaN when lost).
    pub moving: Vec<Point2>,
}

/// The variants of the budget, in table order.
pub const VARIANTS: [&str; 8] = [
    "measured",
    "exact_pixels",
    "exact_pose",
    "exact_plane",
    "exact_survey",
    "only_plane",
    "only_rolling_shutter",
    "all_exact",
];

/// One variant's error.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BudgetRow {
    /// Variant name (see the module docs).
    pub variant: &'static str,
    /// RMS displacement error over all moving targets and frames, world X, m.
    pub rmse_x_m: f64,
    /// The same in Y.
    pub rmse_y_m: f64,
    /// Per moving target: id, RMSE X, RMSE Y (m); NaN for a target never measured.
    pub per_target: Vec<(String, f64, f64)>,
    /// Target-frames evaluated: those the measured chain has (a lost target or a frame without
    /// a pose counts in no variant), where this variant has them too.
    pub samples: usize,
}

/// Why the budget cannot be computed.
#[derive(Debug, thiserror::Error)]
pub enum BudgetError {
    /// A survey target has no counterpart in the simulated scene.
    #[error("survey target {0} is not a target of the simulated scene")]
    UnknownTarget(String),
    /// The reference frame has no pose in a variant.
    #[error("variant {variant}: no camera pose in the reference frame {frame}")]
    NoReference {
        /// Variant.
        variant: &'static str,
        /// Frame.
        frame: usize,
    },
}

struct Choice {
    exact_pixels: bool,
    exact_survey: bool,
    exact_pose: bool,
    exact_plane: bool,
}

fn choice(variant: &str) -> Choice {
    let c = |p, s, o, z| Choice {
        exact_pixels: p,
        exact_survey: s,
        exact_pose: o,
        exact_plane: z,
    };
    match variant {
        "measured" => c(false, false, false, false),
        "exact_pixels" => c(true, false, false, false),
        "exact_pose" => c(false, false, true, false),
        "exact_plane" => c(false, false, false, true),
        "exact_survey" => c(false, true, false, false),
        "only_plane" => c(true, true, true, false),
        "only_rolling_shutter" => c(true, true, false, true),
        "all_exact" => c(true, true, true, true),
        _ => unreachable!("unknown variant {variant}"),
    }
}

/// Computes every variant of the budget over the frames the run measured (the first one is the
/// reference frame).
pub fn error_budget(
    truth: &Truth,
    survey: &Survey,
    frames: &[FramePixels],
    pose_options: &PoseOptions,
) -> Result<Vec<BudgetRow>, BudgetError> {
    let index = |id: &str| {
        truth
            .scene
            .targets
            .iter()
            .position(|t| t.id == id)
            .ok_or_else(|| BudgetError::UnknownTarget(id.to_string()))
    };
    let s_idx: Vec<usize> = survey
        .stationary
        .iter()
        .map(|t| index(&t.id))
        .collect::<Result<_, _>>()?;
    let m_idx: Vec<usize> = survey
        .moving
        .iter()
        .map(|t| index(&t.id))
        .collect::<Result<_, _>>()?;
    let true_camera = truth.scene.camera.camera;
    let true_world: Vec<Point3> = s_idx
        .iter()
        .map(|&i| truth.scene.targets[i].centre_in_world)
        .collect();
    let survey_world: Vec<Point3> = survey
        .stationary
        .iter()
        .map(|t| t.world_m.expect("stationary targets have coordinates"))
        .collect();
    let z0: Vec<f64> = survey
        .moving
        .iter()
        .map(|t| t.z0_m.expect("moving targets have a plane"))
        .collect();
    // Truth per frame: each moving target's instant, centre and pixel; stationary pixels.
    struct FrameTruth {
        moving: Vec<crate::motion::truth::TargetTruth>,
        stationary_px: Vec<Point2>,
    }
    let truths: Vec<FrameTruth> = frames
        .iter()
        .map(|f| FrameTruth {
            moving: m_idx
                .iter()
                .map(|&i| truth.target_in_frame(i, f.frame))
                .collect(),
            stationary_px: s_idx
                .iter()
                .map(|&i| truth.target_in_frame(i, f.frame).pixel)
                .collect(),
        })
        .collect();
    let nan3 = Point3::new(f64::NAN, f64::NAN, f64::NAN);
    let mut rows = Vec::new();
    // Per target and frame: whether the measured chain has the sample (the first variant sets
    // it). Every variant is scored on those samples only, so that the rows compare like with like.
    let mut measured: Option<Vec<Vec<bool>>> = None;
    for variant in VARIANTS {
        let c = choice(variant);
        let camera: Camera = if c.exact_survey {
            true_camera
        } else {
            survey.camera
        };
        let world = if c.exact_survey {
            &true_world
        } else {
            &survey_world
        };
        let mut warm: Option<Pose> = None;
        // Per target: world positions per frame.
        let mut positions: Vec<Vec<Point3>> = vec![Vec::with_capacity(frames.len()); m_idx.len()];
        for (f, ft) in frames.iter().zip(&truths) {
            let stationary_px = if c.exact_pixels {
                &ft.stationary_px
            } else {
                &f.stationary
            };
            let estimated = if c.exact_pose {
                None
            } else {
                let e = estimate_pose(&camera, world, stationary_px, warm.as_ref(), pose_options)
                    .expect("one pixel per target");
                if e.camera_from_world.is_some() {
                    warm = e.camera_from_world;
                }
                Some(e.camera_from_world)
            };
            for (j, tt) in ft.moving.iter().enumerate() {
                let px = if c.exact_pixels {
                    tt.pixel
                } else {
                    f.moving[j]
                };
                let pose = match &estimated {
                    None => Some(truth.camera_from_world(tt.time_s)),
                    Some(p) => *p,
                };
                let z = if c.exact_plane {
                    tt.centre_in_world.z
                } else {
                    z0[j]
                };
                let p = pose
                    .and_then(|pose| point_on_plane(&camera, &pose, px, z).ok())
                    .unwrap_or(nan3);
                positions[j].push(p);
            }
        }
        if !frames.is_empty()
            && !positions.is_empty()
            && positions.iter().all(|p| !p[0].x.is_finite())
        {
            return Err(BudgetError::NoReference {
                variant,
                frame: frames[0].frame,
            });
        }
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
        let mut per_target = Vec::new();
        let mask = measured.get_or_insert_with(|| vec![vec![true; frames.len()]; positions.len()]);
        for (j, pos) in positions.iter().enumerate() {
            let (mut tx, mut ty, mut tn) = (0.0, 0.0, 0usize);
            let d0 = truths[0].moving[j].displacement;
            for (k, p) in pos.iter().enumerate() {
                let d = p - pos[0];
                let t = truths[k].moving[j].displacement - d0;
                let (ex, ey) = (d.x - t.x, d.y - t.y);
                let has = ex.is_finite() && ey.is_finite();
                if variant == VARIANTS[0] {
                    mask[j][k] = has;
                }
                if has && mask[j][k] {
                    tx += ex * ex;
                    ty += ey * ey;
                    tn += 1;
                }
            }
            sx += tx;
            sy += ty;
            n += tn;
            per_target.push((survey.moving[j].id.clone(), rms(tx, tn), rms(ty, tn)));
        }
        rows.push(BudgetRow {
            variant,
            rmse_x_m: rms(sx, n),
            rmse_y_m: rms(sy, n),
            per_target,
            samples: n,
        });
    }
    Ok(rows)
}

/// √(sum / n); NaN when there is no sample (never 0: nothing was measured).
fn rms(sum: f64, n: usize) -> f64 {
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}
