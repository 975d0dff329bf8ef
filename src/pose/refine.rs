//! Levenberg-Marquardt on the pixel reprojection error of a rigidly moving point set.
//!
//! One solver serves the camera pose (Eq. 7: `x ~ K (R X + t)`, the world points fixed) and the
//! roof's rigid motion in [`crate::reconstruct`] (the camera fixed, the roof points moved by
//! `world_from_roof_ref`): the points `p` are mapped by the unknown transform `F` and then by a
//! known one `G`, `X_c = G (F p)`, and the residual of point i is in ideal (undistorted) pixels,
//!
//! `rᵢ = K₂ (π(X_c) − nᵢ)`,  `π(X) = (X/Z, Y/Z)`, `K₂ = [fx s; 0 fy]`,
//!
//! with `nᵢ` the undistorted normalised observation. The update is a left perturbation about the
//! centroid `q̄` of the moved points, `F ← T(q̄) exp([ω]×) T(−q̄) F + δ`, which decouples rotation
//! from translation for target sets far from the origin; the Jacobian is analytic.

use nalgebra::{Matrix2, Rotation3, SMatrix, SVector, Vector3};

use crate::geometry::{Point2, Point3, Pose};

/// Tuning of [`refine_rigid`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmOptions {
    /// Maximum number of Jacobian evaluations.
    pub max_iterations: usize,
    /// Stop when an accepted step is shorter than `step_tolerance · (1 + ‖(q̄, t)‖)` (translation,
    /// metres) and `step_tolerance` (rotation, radians).
    pub step_tolerance: f64,
    /// Stop when an accepted step lowers the cost by less than `cost_tolerance · cost`.
    pub cost_tolerance: f64,
    /// Stop when the cost (px²) falls below this: the data are fitted exactly.
    pub zero_cost: f64,
    /// Initial damping λ (Marquardt: `JᵀJ + λ diag(JᵀJ)`, dimensionless).
    pub initial_damping: f64,
}

impl Default for LmOptions {
    fn default() -> LmOptions {
        LmOptions {
            max_iterations: 50,
            step_tolerance: 1e-13,
            cost_tolerance: 1e-13,
            zero_cost: 1e-22,
            initial_damping: 1e-4,
        }
    }
}

/// Why [`refine_rigid`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Termination {
    /// The cost fell below [`LmOptions::zero_cost`].
    ZeroCost,
    /// The step fell below [`LmOptions::step_tolerance`].
    StepTolerance,
    /// The relative cost decrease (achieved, or predicted by the Gauss-Newton model) fell below
    /// [`LmOptions::cost_tolerance`].
    CostTolerance,
    /// No step lowered the cost even with very strong damping (a minimum to machine precision).
    DampingExhausted,
    /// [`LmOptions::max_iterations`] reached before any tolerance.
    MaxIterations,
    /// Fewer residuals than parameters, or a point behind the camera at the start.
    Degenerate,
}

/// What [`refine_rigid`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmOutcome {
    /// The refined transform `F`.
    pub transform: Pose,
    /// Jacobian evaluations spent.
    pub iterations: usize,
    /// Why it stopped.
    pub termination: Termination,
    /// `Σ wᵢ ‖rᵢ‖²` at the start, px².
    pub initial_cost: f64,
    /// `Σ wᵢ ‖rᵢ‖²` at the end, px².
    pub final_cost: f64,
}

/// The data of one rigid reprojection problem.
#[derive(Debug, Clone, Copy)]
pub struct RigidProblem<'a> {
    /// The points `p` before the unknown transform.
    pub points: &'a [Point3],
    /// Undistorted normalised observations, one per point.
    pub normalized: &'a [Point2],
    /// Per-point weights (0 excludes a point).
    pub weights: &'a [f64],
    /// `[fx s; 0 fy]`: normalised to pixel scale.
    pub k2: Matrix2<f64>,
    /// The known transform after the unknown one (`camera_from_world` for the roof; identity for
    /// the camera pose).
    pub outer: Pose,
}

impl RigidProblem<'_> {
    /// Per-point residual in pixels under `transform`, `None` when behind the camera.
    pub fn residual(&self, transform: &Pose, i: usize) -> Option<nalgebra::Vector2<f64>> {
        let xc = self
            .outer
            .transform_point(&transform.transform_point(&self.points[i]));
        if xc.z.is_nan() || xc.z <= 0.0 {
            return None;
        }
        let n = self.normalized[i];
        Some(self.k2 * nalgebra::Vector2::new(xc.x / xc.z - n.x, xc.y / xc.z - n.y))
    }

    /// `Σ wᵢ ‖rᵢ‖²` (px²), infinite when a weighted point is behind the camera.
    pub fn cost(&self, transform: &Pose) -> f64 {
        let mut c = 0.0;
        for i in 0..self.points.len() {
            let w = self.weights[i];
            if w > 0.0 {
                match self.residual(transform, i) {
                    Some(r) => c += w * r.norm_squared(),
                    None => return f64::INFINITY,
                }
            }
        }
        c
    }
}

/// Minimises `Σ wᵢ ‖rᵢ‖²` over the 6-DoF transform `F` from `initial` (see the module doc).
pub fn refine_rigid(problem: &RigidProblem<'_>, initial: &Pose, options: &LmOptions) -> LmOutcome {
    let used = problem.weights.iter().filter(|&&w| w > 0.0).count();
    let mut f = *initial;
    let mut cost = problem.cost(&f);
    let initial_cost = cost;
    let outcome = |f: Pose, iterations, termination, cost| LmOutcome {
        transform: f,
        iterations,
        termination,
        initial_cost,
        final_cost: cost,
    };
    if 2 * used < 6 || !cost.is_finite() {
        return outcome(f, 0, Termination::Degenerate, cost);
    }
    if cost <= options.zero_cost {
        return outcome(f, 0, Termination::ZeroCost, cost);
    }
    let g_rot = *problem.outer.rotation.matrix();
    let mut lambda = options.initial_damping;
    for iteration in 1..=options.max_iterations {
        // Centroid of the moved points.
        let mut centroid = Vector3::zeros();
        let mut wsum = 0.0;
        for (i, p) in problem.points.iter().enumerate() {
            let w = problem.weights[i];
            if w > 0.0 {
                centroid += f.transform_point(p).coords * w;
                wsum += w;
            }
        }
        centroid /= wsum;
        // Normal equations.
        let mut jtj = SMatrix::<f64, 6, 6>::zeros();
        let mut jtr = SVector::<f64, 6>::zeros();
        for (i, p) in problem.points.iter().enumerate() {
            let w = problem.weights[i];
            if w.is_nan() || w <= 0.0 {
                continue;
            }
            let q = f.transform_point(p);
            let xc = problem.outer.transform_point(&q);
            let z = xc.z;
            let n = problem.normalized[i];
            let r = problem.k2 * nalgebra::Vector2::new(xc.x / z - n.x, xc.y / z - n.y);
            let dpi = nalgebra::Matrix2x3::new(
                1.0 / z,
                0.0,
                -xc.x / (z * z),
                0.0,
                1.0 / z,
                -xc.y / (z * z),
            );
            let a = problem.k2 * dpi * g_rot; // d r / d q
            let d = q.coords - centroid;
            // d q / d ω = −[d]×, d q / d δ = I.
            let mut j = SMatrix::<f64, 2, 6>::zeros();
            j.fixed_view_mut::<2, 3>(0, 0)
                .copy_from(&(-(a * d.cross_matrix())));
            j.fixed_view_mut::<2, 3>(0, 3).copy_from(&a);
            jtj += j.transpose() * j * w;
            jtr += j.transpose() * r * w;
        }
        // Inner loop: raise damping until a step lowers the cost.
        loop {
            let mut a = jtj;
            for k in 0..6 {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 10.0;
                if lambda > 1e30 {
                    return outcome(f, iteration, Termination::DampingExhausted, cost);
                }
                continue;
            };
            let step = -chol.solve(&jtr);
            // The Gauss-Newton model's predicted decrease, −(2 δ·Jᵀr + δᵀ JᵀJ δ): when even the
            // model gains nothing measurable the minimum is reached (saves the damping climb).
            let predicted = -(2.0 * step.dot(&jtr) + (step.transpose() * jtj * step)[0]);
            if predicted <= options.cost_tolerance * cost {
                return outcome(f, iteration, Termination::CostTolerance, cost);
            }
            let omega = Vector3::new(step[0], step[1], step[2]);
            let delta = Vector3::new(step[3], step[4], step[5]);
            let rot = Rotation3::new(omega);
            let candidate = Pose::new(
                rot * f.rotation,
                rot * (f.translation - centroid) + centroid + delta,
            );
            let new_cost = problem.cost(&candidate);
            if new_cost < cost {
                let decrease = cost - new_cost;
                let scale = 1.0 + centroid.norm().max(f.translation.norm());
                f = candidate;
                cost = new_cost;
                lambda = (lambda / 3.0).max(1e-15);
                if cost <= options.zero_cost {
                    return outcome(f, iteration, Termination::ZeroCost, cost);
                }
                if omega.norm() <= options.step_tolerance
                    && delta.norm() <= options.step_tolerance * scale
                {
                    return outcome(f, iteration, Termination::StepTolerance, cost);
                }
                if decrease <= options.cost_tolerance * (cost + decrease) {
                    return outcome(f, iteration, Termination::CostTolerance, cost);
                }
                break;
            }
            lambda *= 10.0;
            if lambda > 1e16 {
                return outcome(f, iteration, Termination::DampingExhausted, cost);
            }
        }
    }
    outcome(f, options.max_iterations, Termination::MaxIterations, cost)
}

/// `[fx s; 0 fy]` of a camera.
pub(crate) fn k2_of(camera: &crate::geometry::Camera) -> Matrix2<f64> {
    Matrix2::new(camera.fx, camera.skew, 0.0, camera.fy)
}
