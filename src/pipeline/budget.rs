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

impl FramePixels {
    /// The tracked centres of one frame's analysis.
    pub fn of(r: &super::analysis::FrameResult) -> FramePixels {
        FramePixels {
            frame: r.frame,
            stationary: r.stationary.iter().map(|o| o.pixel).collect(),
            moving: r.moving.iter().map(|o| o.pixel).collect(),
        }
    }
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
/// reference frame): [`ErrorBudget`] fed every frame in turn.
pub fn error_budget(
    truth: &Truth,
    survey: &Survey,
    frames: &[FramePixels],
    pose_options: &PoseOptions,
) -> Result<Vec<BudgetRow>, BudgetError> {
    let mut b = ErrorBudget::new(truth, survey, pose_options)?;
    for f in frames {
        b.add(f);
    }
    b.finish()
}

/// One variant's running state.
struct VariantState {
    variant: &'static str,
    choice: Choice,
    /// The last pose found (the next frame's starting guess).
    warm: Option<Pose>,
    /// Per moving target: its position in the reference (first) frame.
    reference: Vec<Point3>,
    /// Per moving target: sums of squared X and Y errors, and their count.
    sums: Vec<(f64, f64, usize)>,
}

/// The error budget, frame by frame: [`ErrorBudget::add`] each measured frame in order (the
/// first is the reference frame), then [`ErrorBudget::finish`]. It keeps no frame: its memory
/// does not grow with the test's duration. The variants run side by side on each frame, each
/// with its own pose warm start, so the sums are those of running them one after the other.
pub struct ErrorBudget<'a> {
    truth: &'a Truth,
    survey: &'a Survey,
    pose_options: &'a PoseOptions,
    s_idx: Vec<usize>,
    m_idx: Vec<usize>,
    true_world: Vec<Point3>,
    survey_world: Vec<Point3>,
    z0: Vec<f64>,
    variants: Vec<VariantState>,
    /// Each moving target's true displacement in the first frame.
    d0: Option<Vec<crate::geometry::Vector3>>,
    /// The first variant without a pose in the reference frame.
    failed: Option<BudgetError>,
}

impl<'a> ErrorBudget<'a> {
    /// A budget of `survey`'s targets against `truth`. Errors: a survey target that is not in
    /// the simulated scene.
    pub fn new(
        truth: &'a Truth,
        survey: &'a Survey,
        pose_options: &'a PoseOptions,
    ) -> Result<Self, BudgetError> {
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
        let true_world = s_idx
            .iter()
            .map(|&i| truth.scene.targets[i].centre_in_world)
            .collect();
        let survey_world = survey
            .stationary
            .iter()
            .map(|t| t.world_m.expect("stationary targets have coordinates"))
            .collect();
        let z0 = survey
            .moving
            .iter()
            .map(|t| t.z0_m.expect("moving targets have a plane"))
            .collect();
        let variants = VARIANTS
            .iter()
            .map(|&variant| VariantState {
                variant,
                choice: choice(variant),
                warm: None,
                reference: Vec::new(),
                sums: vec![(0.0, 0.0, 0); m_idx.len()],
            })
            .collect();
        Ok(ErrorBudget {
            truth,
            survey,
            pose_options,
            s_idx,
            m_idx,
            true_world,
            survey_world,
            z0,
            variants,
            d0: None,
            failed: None,
        })
    }

    /// Adds the next measured frame.
    pub fn add(&mut self, f: &FramePixels) {
        if self.failed.is_some() {
            return;
        }
        let truth = self.truth;
        // Truth of the frame: each moving target's instant, centre and pixel; stationary pixels.
        let moving: Vec<_> = self
            .m_idx
            .iter()
            .map(|&i| truth.target_in_frame(i, f.frame))
            .collect();
        let stationary_px: Vec<Point2> = self
            .s_idx
            .iter()
            .map(|&i| truth.target_in_frame(i, f.frame).pixel)
            .collect();
        let is_first = self.d0.is_none();
        let d0 = self
            .d0
            .get_or_insert_with(|| moving.iter().map(|t| t.displacement).collect());
        let nan3 = Point3::new(f64::NAN, f64::NAN, f64::NAN);
        // Per target: whether the measured chain (the first variant) has the sample. Every
        // variant is scored on those samples only, so that the rows compare like with like.
        let mut measured = vec![true; self.m_idx.len()];
        for (vi, v) in self.variants.iter_mut().enumerate() {
            let c = &v.choice;
            let camera: Camera = if c.exact_survey {
                truth.scene.camera.camera
            } else {
                self.survey.camera
            };
            let world = if c.exact_survey {
                &self.true_world
            } else {
                &self.survey_world
            };
            let stationary = if c.exact_pixels {
                &stationary_px
            } else {
                &f.stationary
            };
            let estimated = if c.exact_pose {
                None
            } else {
                let e = estimate_pose(
                    &camera,
                    world,
                    stationary,
                    v.warm.as_ref(),
                    self.pose_options,
                )
                .expect("one pixel per target");
                if e.camera_from_world.is_some() {
                    v.warm = e.camera_from_world;
                }
                Some(e.camera_from_world)
            };
            let positions: Vec<Point3> = moving
                .iter()
                .enumerate()
                .map(|(j, tt)| {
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
                        self.z0[j]
                    };
                    pose.and_then(|pose| point_on_plane(&camera, &pose, px, z).ok())
                        .unwrap_or(nan3)
                })
                .collect();
            if is_first {
                v.reference = positions.clone();
                if !v.reference.is_empty() && v.reference.iter().all(|p| !p.x.is_finite()) {
                    self.failed = Some(BudgetError::NoReference {
                        variant: v.variant,
                        frame: f.frame,
                    });
                    return;
                }
            }
            for (j, p) in positions.iter().enumerate() {
                let d = p - v.reference[j];
                let t = moving[j].displacement - d0[j];
                let (ex, ey) = (d.x - t.x, d.y - t.y);
                let has = ex.is_finite() && ey.is_finite();
                if vi == 0 {
                    measured[j] = has;
                }
                if has && measured[j] {
                    let s = &mut v.sums[j];
                    s.0 += ex * ex;
                    s.1 += ey * ey;
                    s.2 += 1;
                }
            }
        }
    }

    /// The rows, in [`VARIANTS`] order. Errors: a variant had no camera pose in the reference
    /// frame.
    pub fn finish(self) -> Result<Vec<BudgetRow>, BudgetError> {
        if let Some(e) = self.failed {
            return Err(e);
        }
        Ok(self
            .variants
            .into_iter()
            .map(|v| {
                let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
                let per_target = v
                    .sums
                    .iter()
                    .zip(&self.survey.moving)
                    .map(|(&(tx, ty, tn), t)| {
                        sx += tx;
                        sy += ty;
                        n += tn;
                        (t.id.clone(), rms(tx, tn), rms(ty, tn))
                    })
                    .collect();
                BudgetRow {
                    variant: v.variant,
                    rmse_x_m: rms(sx, n),
                    rmse_y_m: rms(sy, n),
                    per_target,
                    samples: n,
                }
            })
            .collect())
    }
}

/// √(sum / n); NaN when there is no sample (never 0: nothing was measured).
fn rms(sum: f64, n: usize) -> f64 {
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}
