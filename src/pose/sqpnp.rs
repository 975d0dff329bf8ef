//! SQPnP (Terzakis & Lourakis, "A Consistently Fast and Globally Optimal Solution to the
//! Perspective-n-Point Problem", ECCV 2020), written from the paper on the project's nalgebra.
//!
//! The camera pose minimises the depth-weighted algebraic error
//! `Σ wᵢ ‖[I₂ | −xᵢ] (R Mᵢ + t)‖²` over rotations R and translations t. For a fixed R the optimal
//! translation is linear in `r = vec(R)` (row-major), `t = P r`, so the error is the quadratic form
//! `rᵀ Ω r` with a 9 x 9 positive semi-definite Ω. Its minimum over SO(3) is searched from the
//! nearest rotation of every eigenvector of Ω whose eigenvalue could still hold the global minimum
//! (all null-space vectors, then more while the best error so far exceeds 3 λ), each refined by
//! sequential quadratic programming on the six orthonormality constraints `R Rᵀ = I`.
//!
//! Planar target sets need no special case: the columns of R that multiply the zero coordinate
//! vanish from Ω, which only enlarges its null space (to 4 without noise); the SQP restores them
//! from the orthonormality constraints. The world points are centred first, which keeps Ω well
//! conditioned for targets 50 m from the world origin.

use nalgebra::{Matrix3, SMatrix, SVector, SymmetricEigen, Vector3};

use super::PoseError;
use crate::geometry::{Point2, Point3, Pose};

type Matrix9 = SMatrix<f64, 9, 9>;
type Vector9 = SVector<f64, 9>;
type Matrix9x6 = SMatrix<f64, 9, 6>;
type Matrix3x9 = SMatrix<f64, 3, 9>;

/// Tuning of [`sqpnp`]. The defaults are those of the authors' reference implementation where
/// the quantity is scale free; the rank tolerance is relative to Ω's largest eigenvalue.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SqpnpOptions {
    /// An eigenvalue of Ω below `rank_tolerance · λ_max` counts as part of the null space.
    pub rank_tolerance: f64,
    /// Maximum SQP iterations per start.
    pub sqp_max_iterations: usize,
    /// SQP stops when the squared norm of its step falls below this.
    pub sqp_squared_tolerance: f64,
    /// Two solutions whose rotation vectors differ by less than this (squared) are the same.
    pub equal_vectors_squared_diff: f64,
}

impl Default for SqpnpOptions {
    fn default() -> SqpnpOptions {
        SqpnpOptions {
            rank_tolerance: 1e-7,
            sqp_max_iterations: 15,
            sqp_squared_tolerance: 1e-10,
            equal_vectors_squared_diff: 1e-10,
        }
    }
}

/// One local minimum found by [`sqpnp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SqpnpSolution {
    /// The pose (`x ~ R X + t`).
    pub camera_from_world: Pose,
    /// The algebraic error `rᵀ Ω r` at this pose (normalised units² · m², depth weighted).
    pub algebraic_cost: f64,
    /// SQP iterations spent reaching it.
    pub sqp_iterations: usize,
}

/// All distinct local minima found by the SQPnP search, best (lowest algebraic cost) first.
///
/// `normalized` are undistorted normalised image coordinates `(X/Z, Y/Z)`; `weights` (all 1 when
/// `None`) scale each correspondence, a zero weight removes it. Solutions that put most points
/// behind the camera are dropped. Needs at least 3 weighted correspondences (4 for a unique pose).
pub fn sqpnp(
    points_in_world: &[Point3],
    normalized: &[Point2],
    weights: Option<&[f64]>,
    options: &SqpnpOptions,
) -> Result<Vec<SqpnpSolution>, PoseError> {
    if points_in_world.len() != normalized.len()
        || weights.is_some_and(|w| w.len() != normalized.len())
    {
        return Err(PoseError::LengthMismatch {
            points: points_in_world.len(),
            pixels: normalized.len(),
        });
    }
    let w = |i: usize| weights.map_or(1.0, |w| w[i]);
    let used = (0..normalized.len()).filter(|&i| w(i) > 0.0).count();
    if used < 3 {
        return Err(PoseError::TooFewCorrespondences {
            required: 3,
            found: used,
        });
    }

    // Centre the world points (weighted).
    let mut centroid = Vector3::zeros();
    let mut wsum = 0.0;
    for (i, p) in points_in_world.iter().enumerate() {
        if w(i) > 0.0 {
            centroid += p.coords * w(i);
            wsum += w(i);
        }
    }
    centroid /= wsum;

    // Σ Qᵢ, Σ Qᵢ Aᵢ and Σ Aᵢᵀ Qᵢ Aᵢ with Qᵢ = wᵢ [1 0 −x; 0 1 −y; −x −y x²+y²] and
    // Aᵢ = blockdiag(Mᵢᵀ, Mᵢᵀ, Mᵢᵀ), so that Aᵢ r = R Mᵢ.
    let mut sum_q = Matrix3::zeros();
    let mut sum_qa = Matrix3x9::zeros();
    let mut omega = Matrix9::zeros();
    for (i, (p, n)) in points_in_world.iter().zip(normalized).enumerate() {
        let wi = w(i);
        if wi.is_nan() || wi <= 0.0 {
            continue;
        }
        let m = p.coords - centroid;
        let (x, y) = (n.x, n.y);
        let q = Matrix3::new(1.0, 0.0, -x, 0.0, 1.0, -y, -x, -y, x * x + y * y) * wi;
        sum_q += q;
        let mm = m * m.transpose();
        for a in 0..3 {
            for k in 0..3 {
                let qak = q[(a, k)];
                for j in 0..3 {
                    sum_qa[(a, 3 * k + j)] += qak * m[j];
                }
            }
        }
        for a in 0..3 {
            for b in 0..3 {
                let qab = q[(a, b)];
                if qab == 0.0 {
                    continue;
                }
                for j in 0..3 {
                    for k in 0..3 {
                        omega[(3 * a + j, 3 * b + k)] += qab * mm[(j, k)];
                    }
                }
            }
        }
    }
    let Some(sum_q_inv) = sum_q.try_inverse() else {
        return Err(PoseError::Degenerate {
            reason: "the image points do not span the image (Σ Q is singular)",
        });
    };
    let p_mat = -(sum_q_inv * sum_qa);
    omega += sum_qa.transpose() * p_mat;
    // Symmetrise against rounding.
    omega = (omega + omega.transpose()) * 0.5;

    let eigen = SymmetricEigen::new(omega);
    let mut order: [usize; 9] = [0, 1, 2, 3, 4, 5, 6, 7, 8];
    order.sort_by(|&a, &b| eigen.eigenvalues[a].total_cmp(&eigen.eigenvalues[b]));
    let lambda_max = eigen.eigenvalues[order[8]].max(0.0);
    let null_dim = order
        .iter()
        .filter(|&&i| eigen.eigenvalues[i] <= options.rank_tolerance * lambda_max)
        .count()
        .clamp(1, 6);

    let sqrt3 = 3f64.sqrt();
    let mut found: Vec<(Vector9, f64, usize)> = Vec::new();
    let mut min_cost = f64::INFINITY;
    let try_start = |e: Vector9, found: &mut Vec<(Vector9, f64, usize)>, min_cost: &mut f64| {
        for sign in [1.0, -1.0] {
            let r0 = nearest_rotation(&(e * (sign * sqrt3)));
            let (r, iterations) = run_sqp(r0, &omega, options);
            let cost = (r.transpose() * omega * r)[0];
            // Cheirality: most points in front of the camera.
            let t = p_mat * r;
            let rot = mat_from_vec(&r);
            let in_front = points_in_world
                .iter()
                .enumerate()
                .filter(|&(i, p)| w(i) > 0.0 && (rot * (p.coords - centroid) + t).z > 0.0)
                .count();
            if 2 * in_front <= used {
                continue;
            }
            if let Some(existing) = found
                .iter_mut()
                .find(|(v, _, _)| (v - r).norm_squared() < options.equal_vectors_squared_diff)
            {
                if cost < existing.1 {
                    *existing = (r, cost, iterations);
                }
            } else {
                found.push((r, cost, iterations));
            }
            *min_cost = min_cost.min(cost);
        }
    };
    for &idx in &order[..null_dim] {
        try_start(
            eigen.eigenvectors.column(idx).into_owned(),
            &mut found,
            &mut min_cost,
        );
    }
    // More eigenvectors while one of them could still hold a lower error (paper, §4.3).
    for &idx in &order[null_dim..] {
        if min_cost.is_nan() || min_cost <= 3.0 * eigen.eigenvalues[idx] {
            break;
        }
        try_start(
            eigen.eigenvectors.column(idx).into_owned(),
            &mut found,
            &mut min_cost,
        );
    }
    if found.is_empty() {
        return Err(PoseError::Degenerate {
            reason: "every SQPnP solution puts the points behind the camera",
        });
    }
    found.sort_by(|a, b| a.1.total_cmp(&b.1));
    Ok(found
        .into_iter()
        .map(|(r, cost, iterations)| {
            let rot = mat_from_vec(&r);
            let t_centred = p_mat * r;
            let rotation = nalgebra::Rotation3::from_matrix_unchecked(rot);
            SqpnpSolution {
                camera_from_world: Pose::new(rotation, t_centred - rot * centroid),
                algebraic_cost: cost.max(0.0),
                sqp_iterations: iterations,
            }
        })
        .collect())
}

/// The 3 x 3 matrix of a row-major 9-vector.
fn mat_from_vec(r: &Vector9) -> Matrix3<f64> {
    Matrix3::new(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8])
}

/// The row-major 9-vector of a 3 x 3 matrix.
fn vec_from_mat(m: &Matrix3<f64>) -> Vector9 {
    Vector9::from_column_slice(&[
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 0)],
        m[(1, 1)],
        m[(1, 2)],
        m[(2, 0)],
        m[(2, 1)],
        m[(2, 2)],
    ])
}

/// The rotation nearest (Frobenius) to a row-major 3 x 3 matrix: `U diag(1, 1, det(U Vᵀ)) Vᵀ`.
pub(crate) fn nearest_rotation(r: &Vector9) -> Vector9 {
    vec_from_mat(&nearest_rotation_matrix(&mat_from_vec(r)))
}

/// The rotation nearest (Frobenius) to a 3 x 3 matrix.
pub(crate) fn nearest_rotation_matrix(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Matrix3::identity();
    };
    // Singular values come sorted in decreasing order: the last one takes the sign.
    let d = (u * v_t).determinant().signum();
    u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t
}

/// SQP iterations from a rotation `r`: each step minimises `(r+δ)ᵀ Ω (r+δ)` subject to the
/// linearised constraints `h(r) + Hᵀ δ = 0`. Returns the final rotation and iteration count.
fn run_sqp(r0: Vector9, omega: &Matrix9, options: &SqpnpOptions) -> (Vector9, usize) {
    let mut r = r0;
    let mut iterations = 0;
    for _ in 0..options.sqp_max_iterations {
        iterations += 1;
        let Some(delta) = sqp_step(&r, omega) else {
            break;
        };
        r += delta;
        if delta.norm_squared() < options.sqp_squared_tolerance {
            break;
        }
    }
    // The iterate satisfies the constraints only to first order: finish on SO(3).
    let m = mat_from_vec(&r);
    if (m * m.transpose() - Matrix3::identity()).norm_squared() > 1e-20 || m.determinant() < 0.0 {
        r = nearest_rotation(&r);
    }
    (r, iterations)
}

/// One SQP step at `r`, or `None` when the constraint Jacobian is rank deficient.
fn sqp_step(r: &Vector9, omega: &Matrix9) -> Option<Vector9> {
    let (r1, r2, r3) = (
        Vector3::new(r[0], r[1], r[2]),
        Vector3::new(r[3], r[4], r[5]),
        Vector3::new(r[6], r[7], r[8]),
    );
    // Constraints h = (‖r1‖²−1, ‖r2‖²−1, ‖r3‖²−1, r1·r2, r2·r3, r1·r3) and their gradients.
    let h = SVector::<f64, 6>::new(
        r1.norm_squared() - 1.0,
        r2.norm_squared() - 1.0,
        r3.norm_squared() - 1.0,
        r1.dot(&r2),
        r2.dot(&r3),
        r1.dot(&r3),
    );
    let mut hm = Matrix9x6::zeros();
    let put = |hm: &mut Matrix9x6, col: usize, block: usize, v: &Vector3<f64>| {
        for k in 0..3 {
            hm[(3 * block + k, col)] = v[k];
        }
    };
    put(&mut hm, 0, 0, &(r1 * 2.0));
    put(&mut hm, 1, 1, &(r2 * 2.0));
    put(&mut hm, 2, 2, &(r3 * 2.0));
    put(&mut hm, 3, 0, &r2);
    put(&mut hm, 3, 1, &r1);
    put(&mut hm, 4, 1, &r3);
    put(&mut hm, 4, 2, &r2);
    put(&mut hm, 5, 0, &r3);
    put(&mut hm, 5, 2, &r1);

    let qr = hm.qr();
    let q = qr.q();
    let rq = qr.r();
    // Qᵀ δ = y with Rqᵀ y = −h.
    let y = rq.transpose().solve_lower_triangular(&(-h))?;
    let delta_h = q * y;

    // A basis of the complement of range(H): the tangent directions vec([e_k]× R) made exactly
    // orthogonal to Q and to each other (twice-iterated Gram-Schmidt).
    let rm = mat_from_vec(r);
    let mut n = SMatrix::<f64, 9, 3>::zeros();
    for k in 0..3 {
        let mut v = vec_from_mat(&(Vector3::ith(k, 1.0).cross_matrix() * rm));
        for _ in 0..2 {
            for c in 0..6 {
                let qc = q.column(c);
                v -= qc * qc.dot(&v);
            }
            for c in 0..k {
                let nc = n.column(c).into_owned();
                v -= nc * nc.dot(&v);
            }
        }
        let norm = v.norm();
        if norm.is_nan() || norm <= 1e-12 {
            return None;
        }
        n.set_column(k, &(v / norm));
    }
    let nt_omega = n.transpose() * omega;
    let a = nt_omega * n;
    let b = -(nt_omega * (r + delta_h));
    let z = a
        .cholesky()
        .map(|c| c.solve(&b))
        .or_else(|| a.lu().solve(&b))?;
    Some(delta_h + n * z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rotation_of_a_rotation_is_itself_and_of_a_scaled_reflection_is_proper() {
        let rot = nalgebra::Rotation3::from_scaled_axis(Vector3::new(0.3, -0.2, 0.9));
        let m = *rot.matrix();
        let back = nearest_rotation_matrix(&(m * 2.5));
        assert!((back - m).norm() < 1e-14);
        let reflected = nearest_rotation_matrix(&(-m));
        assert!((reflected.determinant() - 1.0).abs() < 1e-12);
        assert!((reflected * reflected.transpose() - Matrix3::identity()).norm() < 1e-12);
    }

    #[test]
    fn sqp_from_a_perturbed_rotation_returns_to_the_exact_minimiser() {
        // Exact correspondences: Ω's minimum on SO(3) is the true rotation with cost 0.
        let truth = Pose::look_at(
            &Point3::new(1.0, -2.0, 55.0),
            &Point3::new(0.0, 0.0, 0.0),
            &Vector3::y(),
        );
        let pts: Vec<Point3> = (0..10)
            .map(|i| {
                let a = f64::from(i);
                Point3::new(
                    (a * 7.3).sin() * 20.0,
                    (a * 3.1).cos() * 12.0,
                    if i < 2 { 17.0 } else { 0.0 },
                )
            })
            .collect();
        let obs: Vec<Point2> = pts
            .iter()
            .map(|p| {
                let c = truth.transform_point(p);
                Point2::new(c.x / c.z, c.y / c.z)
            })
            .collect();
        let sols = sqpnp(&pts, &obs, None, &SqpnpOptions::default()).unwrap();
        let best = sols[0].camera_from_world;
        assert!(
            (best.rotation.matrix() - truth.rotation.matrix()).norm() < 1e-10,
            "{sols:?}"
        );
        assert!((best.centre() - truth.centre()).norm() < 1e-8);
    }
}
