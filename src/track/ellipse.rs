//! Ellipses: robust fitting to edge points (algebraic, then geometric) and the projected centre of
//! concentric circles from their image ellipses.
//!
//! # Fitting
//! [`fit_ellipse`] starts from the direct least-squares ellipse fit of Fitzgibbon, Pilu and Fisher
//! (1999) in the numerically stable form of Halíř and Flusser (1998), on coordinates centred and
//! scaled for conditioning, then minimises the sum of squared *orthogonal* (geometric) distances by
//! damped Gauss-Newton over `(cx, cy, a, b, φ)`. The foot point of each sample on the ellipse is found
//! by Newton's method on the ellipse angle; by the envelope theorem the derivative of the distance
//! with respect to the parameters is `-n · ∂Q/∂p` at the fixed foot angle (n the unit normal, Q the
//! foot point), so no derivative of the foot point is needed. Outliers beyond `outlier_k` robust
//! standard deviations (1.4826 MAD) are dropped and the fit is repeated.
//!
//! # Projected centre of concentric circles (perspective correction)
//! Under perspective the image of a circle's centre is *not* the centre of the image ellipse (the
//! offset grows with the square of the radius). Write a circle of radius ρ in its plane as the conic
//! `C = diag(1, 1, -ρ²)` (centre at the origin); its polar line with respect to the centre
//! `o = (0, 0, 1)` is `C o = (0, 0, -ρ²)`, the line at infinity, for *every* ρ. Polarity is
//! preserved by a homography H (image conic `C' = H⁻ᵀ C H⁻¹`, point `o' = H o`, line
//! `l' = H⁻ᵀ l`), so in the image the projected centre `o'` is the pole of the vanishing line `l'∞`
//! with respect to each ellipse: `o' ∝ C'ᵢ⁻¹ l'∞`. For two concentric circles,
//! `C'₁⁻¹ C'₂ = H diag(1, 1, ρ₂²/ρ₁²) H⁻¹` (up to scale): its eigenvalues are a double one (whose
//! eigenvectors span the points of `l'∞`) and a simple one whose eigenvector is exactly `o'`.
//! So each pair of ellipses (i, j) gives `o'ᵢⱼ` and `l'ᵢⱼ = C'ᵢ o'ᵢⱼ`. Because `o'ᵢⱼ` extrapolates the
//! two ellipse centres (`o' ≈ (ρⱼ² eᵢ - ρᵢ² eⱼ)/(ρⱼ² - ρᵢ²)`) it amplifies their noise, so
//! [`concentric_centre`] only takes the vanishing line from the pairs (averaged with weights
//! `(ρᵢ² - ρⱼ²)² / (σᵢ² ρⱼ⁴ + σⱼ² ρᵢ⁴)`), and then averages the poles `C'ᵢ⁻¹ l'∞` of all ellipses with
//! weights `1/σᵢ²` (σᵢ the centre uncertainty of fit i): exact for exact ellipses, and its noise is
//! that of the weighted mean of the ellipse centres plus the (small, ∝ ρ²) effect of the noise
//! of the vanishing line on the correction.

use nalgebra::{Matrix3, Matrix5, Vector3, Vector5};

/// An ellipse: centre, semi-axes and the angle of the first semi-axis from the x axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipse {
    /// Centre `[x, y]` (pixels).
    pub centre: [f64; 2],
    /// Semi-axes `[a, b]` (pixels); `a` lies along `angle`.
    pub semi_axes: [f64; 2],
    /// Angle of the `a` axis from the x axis (radians).
    pub angle: f64,
}

impl Ellipse {
    /// The symmetric conic matrix Q with `[x y 1] Q [x y 1]ᵀ = 0` on the ellipse, negative inside.
    pub fn conic(&self) -> Matrix3<f64> {
        let (s, c) = self.angle.sin_cos();
        // u = Rᵀ (x - centre) in homogeneous form.
        let (cx, cy) = (self.centre[0], self.centre[1]);
        let t = Matrix3::new(
            c,
            s,
            -(c * cx + s * cy),
            -s,
            c,
            -(-s * cx + c * cy),
            0.0,
            0.0,
            1.0,
        );
        let d = Matrix3::from_diagonal(&Vector3::new(
            1.0 / (self.semi_axes[0] * self.semi_axes[0]),
            1.0 / (self.semi_axes[1] * self.semi_axes[1]),
            -1.0,
        ));
        t.transpose() * d * t
    }

    /// The ellipse of a conic matrix; `None` when the conic is not a real ellipse.
    pub fn from_conic(q: &Matrix3<f64>) -> Option<Ellipse> {
        let q = (q + q.transpose()) * 0.5;
        let (a, b, c) = (q[(0, 0)], q[(0, 1)], q[(1, 1)]);
        let det = a * c - b * b;
        if det <= 0.0 {
            return None;
        }
        let (d, e) = (q[(0, 2)], q[(1, 2)]);
        let cx = (-c * d + b * e) / det;
        let cy = (b * d - a * e) / det;
        let f = q[(2, 2)] + d * cx + e * cy;
        // Eigen-decomposition of the 2 x 2 quadratic part.
        let tr = a + c;
        let disc = ((a - c) * (a - c) + 4.0 * b * b).sqrt();
        let (l1, l2) = (0.5 * (tr - disc), 0.5 * (tr + disc));
        // Smaller eigenvalue -> longer axis.
        let angle = if b.abs() > 1e-300 || (a - c).abs() > 1e-300 {
            let v = if (l1 - a).abs() > (l1 - c).abs() {
                [b, l1 - a]
            } else {
                [l1 - c, b]
            };
            v[1].atan2(v[0])
        } else {
            0.0
        };
        let (sa, sb) = (-f / l1, -f / l2);
        if sa <= 0.0 || sb <= 0.0 || !sa.is_finite() || !sb.is_finite() {
            return None;
        }
        Some(Ellipse {
            centre: [cx, cy],
            semi_axes: [sa.sqrt(), sb.sqrt()],
            angle,
        })
    }

    /// The geometric mean radius `sqrt(a b)`.
    pub fn mean_radius(&self) -> f64 {
        (self.semi_axes[0] * self.semi_axes[1]).sqrt()
    }

    /// Foot point parameter `(cos t, sin t)` and signed orthogonal distance (positive outside)
    /// of point `p`, and the unit normal and foot point in the ellipse frame; `sc` is
    /// `(sin, cos)` of the ellipse's angle. Newton's method on `t`, carried as a unit vector
    /// rotated by each step (trigonometric functions only for steps over half a radian).
    fn foot(&self, p: [f64; 2], sc: (f64, f64)) -> ([f64; 2], f64, [f64; 2], [f64; 2]) {
        let (s, c) = sc;
        let (dx, dy) = (p[0] - self.centre[0], p[1] - self.centre[1]);
        let (u1, u2) = (c * dx + s * dy, -s * dx + c * dy);
        let (a, b) = (self.semi_axes[0], self.semi_axes[1]);
        let (mut ct, mut st) = (b * u1, a * u2);
        let r0 = (ct * ct + st * st).sqrt();
        if r0 > 0.0 {
            (ct, st) = (ct / r0, st / r0);
        } else {
            (ct, st) = (1.0, 0.0);
        }
        for _ in 0..8 {
            let h = (b * b - a * a) * st * ct + u1 * a * st - u2 * b * ct;
            let hp = (b * b - a * a) * (ct * ct - st * st) + u1 * a * ct + u2 * b * st;
            if hp.abs() < 1e-300 {
                break;
            }
            let step = h / hp;
            // t ← t − step.
            let (sd, cd) = if step.abs() > 0.5 {
                step.sin_cos()
            } else {
                let q = step * step;
                (
                    step * (1.0 - q / 6.0 * (1.0 - q / 20.0)),
                    1.0 - q / 2.0 * (1.0 - q / 12.0),
                )
            };
            let (nc, ns) = (ct * cd + st * sd, st * cd - ct * sd);
            let norm = (nc * nc + ns * ns).sqrt();
            (ct, st) = (nc / norm, ns / norm);
            if step.abs() < 1e-12 {
                break;
            }
        }
        let q = [a * ct, b * st];
        let nn = ((b * ct) * (b * ct) + (a * st) * (a * st)).sqrt();
        let n = [b * ct / nn, a * st / nn];
        let d = n[0] * (u1 - q[0]) + n[1] * (u2 - q[1]);
        ([ct, st], d, n, q)
    }

    /// Signed orthogonal distance from `p` to the ellipse (positive outside).
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        self.foot(p, self.angle.sin_cos()).1
    }
}

/// Options of [`fit_ellipse`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EllipseFitOptions {
    /// Gauss-Newton iterations of the geometric fit per round.
    pub iterations: usize,
    /// Outlier threshold in robust standard deviations (1.4826 x median absolute residual).
    pub outlier_k: f64,
    /// Residuals below this (pixels) are never outliers.
    pub min_outlier_px: f64,
    /// Outlier-rejection rounds after the first fit.
    pub rounds: usize,
    /// Fewest points to fit.
    pub min_points: usize,
}

impl Default for EllipseFitOptions {
    fn default() -> Self {
        EllipseFitOptions {
            iterations: 10,
            outlier_k: 3.0,
            min_outlier_px: 0.05,
            rounds: 2,
            min_points: 10,
        }
    }
}

/// A fitted ellipse with its residuals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EllipseFit {
    /// The ellipse.
    pub ellipse: Ellipse,
    /// RMS orthogonal distance of the inliers (pixels).
    pub rms: f64,
    /// Number of inliers used.
    pub inliers: usize,
    /// Number of points given.
    pub points: usize,
}

/// A null vector of the (nearly) singular 3 x 3 matrix `m`: the largest cross product of two rows.
fn null_vector(m: &Matrix3<f64>) -> Vector3<f64> {
    let r: [Vector3<f64>; 3] = [
        m.row(0).transpose(),
        m.row(1).transpose(),
        m.row(2).transpose(),
    ];
    let cands = [r[0].cross(&r[1]), r[0].cross(&r[2]), r[1].cross(&r[2])];
    let mut best = cands[0];
    for c in &cands[1..] {
        if c.norm_squared() > best.norm_squared() {
            best = *c;
        }
    }
    best
}

/// The direct ellipse fit (Fitzgibbon et al. 1999, Halíř-Flusser form) in normalised coordinates.
fn direct_fit(pts: &[[f64; 2]]) -> Option<Ellipse> {
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p[0] / n, b + p[1] / n));
    let s = (pts
        .iter()
        .map(|p| (p[0] - mx).powi(2) + (p[1] - my).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    if s <= 0.0 || !s.is_finite() {
        return None;
    }
    let mut s1 = Matrix3::zeros();
    let mut s2 = Matrix3::zeros();
    let mut s3 = Matrix3::zeros();
    for p in pts {
        let (x, y) = ((p[0] - mx) / s, (p[1] - my) / s);
        let d1 = Vector3::new(x * x, x * y, y * y);
        let d2 = Vector3::new(x, y, 1.0);
        s1 += d1 * d1.transpose();
        s2 += d1 * d2.transpose();
        s3 += d2 * d2.transpose();
    }
    let t = -s3.try_inverse()? * s2.transpose();
    let m = s1 + s2 * t;
    // C1⁻¹ M with C1 = [[0 0 2] [0 -1 0] [2 0 0]].
    let mm = Matrix3::from_rows(&[m.row(2) * 0.5, m.row(1) * -1.0, m.row(0) * 0.5]);
    let eig = mm.complex_eigenvalues();
    let mut best: Option<Vector3<f64>> = None;
    for l in eig.iter() {
        if l.im.abs() > 1e-9 * (1.0 + l.re.abs()) {
            continue;
        }
        let v = null_vector(&(mm - Matrix3::identity() * l.re));
        if 4.0 * v[0] * v[2] - v[1] * v[1] > 0.0 {
            best = Some(v);
        }
    }
    let a1 = best?;
    let a2 = t * a1;
    let q = Matrix3::new(
        a1[0],
        a1[1] / 2.0,
        a2[0] / 2.0,
        a1[1] / 2.0,
        a1[2],
        a2[1] / 2.0,
        a2[0] / 2.0,
        a2[1] / 2.0,
        a2[2],
    );
    let e = Ellipse::from_conic(&q).or_else(|| Ellipse::from_conic(&(-q)))?;
    Some(Ellipse {
        centre: [mx + s * e.centre[0], my + s * e.centre[1]],
        semi_axes: [s * e.semi_axes[0], s * e.semi_axes[1]],
        angle: e.angle,
    })
}

/// A foot point: [`Ellipse::foot`]'s `(cos t, sin t)`, signed distance, unit normal and foot point.
type Foot = ([f64; 2], f64, [f64; 2], [f64; 2]);

/// Damped Gauss-Newton on the orthogonal distances of `pts` to the ellipse; the ellipse and the
/// signed distances of `pts` to it. The foot points of the current ellipse are kept from the cost
/// evaluation that accepted it, so each candidate costs one pass over the points.
fn geometric_refine(mut e: Ellipse, pts: &[[f64; 2]], iterations: usize) -> (Ellipse, Vec<f64>) {
    let feet = |e: &Ellipse| -> Vec<Foot> {
        let sc = e.angle.sin_cos();
        pts.iter().map(|p| e.foot(*p, sc)).collect()
    };
    let cost = |f: &[Foot]| f.iter().map(|f| f.1.powi(2)).sum::<f64>();
    let mut cur = feet(&e);
    let mut c0 = cost(&cur);
    let mut lambda = 1e-6;
    for _ in 0..iterations {
        let (sphi, cphi) = e.angle.sin_cos();
        let mut jtj = Matrix5::<f64>::zeros();
        let mut jtr = Vector5::<f64>::zeros();
        for &([ct, st], d, n, q) in &cur {
            let nw = [cphi * n[0] - sphi * n[1], sphi * n[0] + cphi * n[1]];
            let j = Vector5::new(
                -nw[0],
                -nw[1],
                -n[0] * ct,
                -n[1] * st,
                n[0] * q[1] - n[1] * q[0],
            );
            jtj += j * j.transpose();
            jtr += j * d;
        }
        let mut improved = false;
        for _ in 0..8 {
            let mut a = jtj;
            for k in 0..5 {
                a[(k, k)] += lambda * (jtj[(k, k)] + 1e-12);
            }
            let Some(delta) = a.cholesky().map(|c| c.solve(&(-jtr))) else {
                lambda *= 10.0;
                continue;
            };
            // Converged: the step is below a millionth of a pixel.
            if delta.norm() < 1e-6 {
                break;
            }
            let cand = Ellipse {
                centre: [e.centre[0] + delta[0], e.centre[1] + delta[1]],
                semi_axes: [e.semi_axes[0] + delta[2], e.semi_axes[1] + delta[3]],
                angle: e.angle + delta[4],
            };
            if cand.semi_axes[0] <= 0.0 || cand.semi_axes[1] <= 0.0 {
                lambda *= 10.0;
                continue;
            }
            let cand_feet = feet(&cand);
            let c1 = cost(&cand_feet);
            if c1 <= c0 {
                // Keep iterating only while the cost still falls noticeably.
                improved = c0 - c1 > 1e-6 * c0;
                e = cand;
                cur = cand_feet;
                c0 = c1;
                lambda = (lambda * 0.1).max(1e-9);
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (e, cur.iter().map(|f| f.1).collect())
}

/// Robust ellipse fit to points: direct algebraic fit, geometric Gauss-Newton, outlier rejection.
/// `None` with fewer than `min_points` points or when no ellipse fits.
pub fn fit_ellipse(points: &[[f64; 2]], options: &EllipseFitOptions) -> Option<EllipseFit> {
    if points.len() < options.min_points.max(5) {
        return None;
    }
    let mut inl: Vec<[f64; 2]> = points.to_vec();
    // `dist`: the signed distances of `inl` to `e`.
    let (mut e, mut dist) = geometric_refine(direct_fit(&inl)?, &inl, options.iterations);
    for _ in 0..options.rounds {
        let mut r: Vec<f64> = if inl.len() == points.len() {
            dist.iter().map(|d| d.abs()).collect()
        } else {
            points.iter().map(|p| e.distance(*p).abs()).collect()
        };
        let mut sorted = r.clone();
        let half = sorted.len() / 2;
        let mad = 1.4826 * *sorted.select_nth_unstable_by(half, f64::total_cmp).1;
        let thr = (options.outlier_k * mad).max(options.min_outlier_px);
        let next: Vec<[f64; 2]> = points
            .iter()
            .zip(r.iter_mut())
            .filter(|(_, d)| **d <= thr)
            .map(|(p, _)| *p)
            .collect();
        if next.len() == inl.len() || next.len() < options.min_points.max(5) {
            break;
        }
        inl = next;
        (e, dist) = geometric_refine(e, &inl, options.iterations);
    }
    let rms = (dist.iter().map(|d| d.powi(2)).sum::<f64>() / inl.len() as f64).sqrt();
    Some(EllipseFit {
        ellipse: e,
        rms,
        inliers: inl.len(),
        points: points.len(),
    })
}

/// A dual-conic ellipse fit: the ellipse and its centre's standard deviation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DualConicFit {
    /// The ellipse.
    pub ellipse: Ellipse,
    /// Standard deviation of the centre from the least-squares covariance (pixels).
    pub centre_sd: f64,
    /// Pixels used.
    pub pixels: usize,
}

/// Ellipse from image gradients without edge points (J.-N. Ouellet and P. Hébert, "Precise ellipse
/// estimation without contour point extraction", Machine Vision and Applications 21, 2009): every
/// pixel `p` near the edge with gradient `g` defines the line through `p` normal to `g`,
/// `l = (gx, gy, -g·p) / |g|`, tangent to the edge's level curve; the dual conic `C*` (the
/// envelope of the tangent lines, `lᵀ C* l = 0`) is fitted by linear least squares with weights
/// `|g|²` and `C*₃₃ = -1`, in coordinates centred on `origin` and scaled by `scale`. The ellipse
/// centre is the pole of the line at infinity, `C*(:, 3)` dehomogenised. `samples` are
/// `(position, gradient)` pairs. `None` with fewer than 6 samples or a degenerate system.
pub fn fit_dual_conic(
    samples: &[([f64; 2], [f64; 2])],
    origin: [f64; 2],
    scale: f64,
) -> Option<DualConicFit> {
    if samples.len() < 6 {
        return None;
    }
    let mut ata = Matrix5::<f64>::zeros();
    let mut atb = Vector5::<f64>::zeros();
    let mut rows = Vec::with_capacity(samples.len());
    for (p, g) in samples {
        let gn = g[0].hypot(g[1]);
        if gn.is_nan() || gn <= 0.0 {
            continue;
        }
        let (x, y) = ((p[0] - origin[0]) / scale, (p[1] - origin[1]) / scale);
        let (a, b) = (g[0] / gn, g[1] / gn);
        let c = -(a * x + b * y);
        let m = Vector5::new(a * a, a * b, b * b, a * c, b * c);
        let w = gn * gn;
        // lᵀ C* l = m·θ + F c² with F = -1.
        ata += m * m.transpose() * w;
        atb += m * (c * c) * w;
        rows.push((m, c * c, w));
    }
    let inv = ata.try_inverse()?;
    let th = inv * atb;
    let dof = rows.len().saturating_sub(5).max(1) as f64;
    let sw: f64 = rows.iter().map(|r| r.2).sum();
    let rss: f64 = rows
        .iter()
        .map(|(m, cc, w)| w * (m.dot(&th) - cc).powi(2))
        .sum();
    // Weighted residual variance per unit weight; covariance sigma^2 (AᵀWA)⁻¹.
    let s2 = rss / dof;
    let _ = sw;
    let ds = Matrix3::new(
        th[0],
        th[1] / 2.0,
        th[3] / 2.0,
        th[1] / 2.0,
        th[2],
        th[4] / 2.0,
        th[3] / 2.0,
        th[4] / 2.0,
        -1.0,
    );
    // Centre (D/2, E/2) / F with F = -1.
    let (vd, ve) = (inv[(3, 3)] * s2 / 4.0, inv[(4, 4)] * s2 / 4.0);
    let c = ds.try_inverse()?;
    let e = Ellipse::from_conic(&c).or_else(|| Ellipse::from_conic(&(-c)))?;
    let cx = -th[3] / 2.0;
    let cy = -th[4] / 2.0;
    Some(DualConicFit {
        ellipse: Ellipse {
            centre: [origin[0] + scale * cx, origin[1] + scale * cy],
            semi_axes: [scale * e.semi_axes[0], scale * e.semi_axes[1]],
            angle: e.angle,
        },
        centre_sd: scale * (vd + ve).sqrt(),
        pixels: rows.len(),
    })
}

/// The projected centre of concentric circles from their image ellipses (see the module
/// documentation for the derivation), each with its centre standard deviation `sigma` (pixels).
/// `None` with fewer than two ellipses or a degenerate pencil.
pub fn concentric_centre(ellipses: &[(Ellipse, f64)]) -> Option<[f64; 2]> {
    if ellipses.len() < 2 {
        return None;
    }
    // Work in coordinates centred on the first ellipse and scaled by its radius.
    let o = ellipses[0].0.centre;
    let s = ellipses[0].0.mean_radius();
    let norm = |e: &Ellipse| Ellipse {
        centre: [(e.centre[0] - o[0]) / s, (e.centre[1] - o[1]) / s],
        semi_axes: [e.semi_axes[0] / s, e.semi_axes[1] / s],
        angle: e.angle,
    };
    let q: Vec<Matrix3<f64>> = ellipses.iter().map(|(e, _)| norm(e).conic()).collect();
    let qi: Vec<Matrix3<f64>> = q.iter().map(|m| m.try_inverse()).collect::<Option<_>>()?;
    let rho: Vec<f64> = ellipses.iter().map(|(e, _)| e.mean_radius() / s).collect();
    let var: Vec<f64> = ellipses
        .iter()
        .map(|(_, sd)| (sd / s).powi(2).max(1e-30))
        .collect();
    // Vanishing line (α, β, 1) from every pair.
    let (mut lw, mut la, mut lb) = (0.0, 0.0, 0.0);
    for i in 0..q.len() {
        for j in i + 1..q.len() {
            let m = qi[i] * q[j];
            let ev = m.complex_eigenvalues();
            // The simple eigenvalue: the one farthest from the other two.
            let mut best = (f64::NEG_INFINITY, 0.0);
            for k in 0..3 {
                let (a, b) = (ev[(k + 1) % 3], ev[(k + 2) % 3]);
                let sep = (ev[k] - a).norm().min((ev[k] - b).norm());
                if ev[k].im.abs() < 1e-9 * (1.0 + ev[k].re.abs()) && sep > best.0 {
                    best = (sep, ev[k].re);
                }
            }
            if !best.0.is_finite() {
                continue;
            }
            let v = null_vector(&(m - Matrix3::identity() * best.1));
            if v[2].abs() < 1e-300 {
                continue;
            }
            let l = q[i] * (v / v[2]);
            if l[2].abs() < 1e-300 {
                continue;
            }
            let (ri2, rj2) = (rho[i] * rho[i], rho[j] * rho[j]);
            let w = (ri2 - rj2).powi(2) / (var[i] * rj2 * rj2 + var[j] * ri2 * ri2);
            lw += w;
            la += w * l[0] / l[2];
            lb += w * l[1] / l[2];
        }
    }
    if lw.is_nan() || lw <= 0.0 {
        return None;
    }
    let l = Vector3::new(la / lw, lb / lw, 1.0);
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for i in 0..q.len() {
        let p = qi[i] * l;
        if p[2].abs() < 1e-300 {
            return None;
        }
        let w = 1.0 / var[i];
        sw += w;
        sx += w * p[0] / p[2];
        sy += w * p[1] / p[2];
    }
    Some([o[0] + s * sx / sw, o[1] + s * sy / sw])
}

/// The projected centre of concentric circles when the image `vanishing_line` of their plane is
/// known (e.g. `K⁻ᵀ R n` from the camera pose, n the plane normal in the world): the pole of the
/// line with respect to each ellipse, averaged with weights `1/σᵢ²` (σᵢ the centre standard
/// deviation of ellipse i, pixels). Exact for exact ellipses and adds no noise to the ellipse
/// centres' own: the correction is computed, not extrapolated. `None` when no ellipse is given or
/// the line passes through an ellipse's centre.
pub fn centre_from_vanishing_line(
    ellipses: &[(Ellipse, f64)],
    vanishing_line: [f64; 3],
) -> Option<[f64; 2]> {
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (e, sd) in ellipses {
        // Work about the ellipse centre, scaled by its radius, for conditioning.
        let (o, s) = (e.centre, e.mean_radius());
        let l = Vector3::new(
            vanishing_line[0] * s,
            vanishing_line[1] * s,
            vanishing_line[2] + vanishing_line[0] * o[0] + vanishing_line[1] * o[1],
        );
        let q = Ellipse {
            centre: [0.0, 0.0],
            semi_axes: [e.semi_axes[0] / s, e.semi_axes[1] / s],
            angle: e.angle,
        }
        .conic();
        let p = q.try_inverse()? * l;
        if p[2].abs() < 1e-300 {
            return None;
        }
        let w = 1.0 / sd.powi(2).max(1e-30);
        sw += w;
        sx += w * (o[0] + s * p[0] / p[2]);
        sy += w * (o[1] + s * p[1] / p[2]);
    }
    (sw > 0.0).then(|| [sx / sw, sy / sw])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::{key, normal};

    #[test]
    fn conic_round_trip() {
        let e = Ellipse {
            centre: [3.5, -2.25],
            semi_axes: [7.0, 4.0],
            angle: 0.6,
        };
        let q = e.conic();
        let f = Ellipse::from_conic(&(q * -3.0)).or_else(|| Ellipse::from_conic(&q));
        let f = Ellipse::from_conic(&q).or(f).unwrap();
        assert!((f.centre[0] - 3.5).abs() < 1e-12 && (f.centre[1] + 2.25).abs() < 1e-12);
        assert!((f.semi_axes[0] - 7.0).abs() < 1e-12 && (f.semi_axes[1] - 4.0).abs() < 1e-12);
        assert!(
            (f.angle - 0.6).abs() < 1e-12 || (f.angle - 0.6 + std::f64::consts::PI).abs() < 1e-12
        );
        // A point on the ellipse has zero distance; one outside, positive.
        let (s, c) = 0.6f64.sin_cos();
        let p = [
            3.5 + 7.0 * c * 0.3f64.cos() - 4.0 * s * 0.3f64.sin(),
            -2.25 + 7.0 * s * 0.3f64.cos() + 4.0 * c * 0.3f64.sin(),
        ];
        assert!(e.distance(p).abs() < 1e-10);
        assert!((e.distance([3.5 + 9.0 * c, -2.25 + 9.0 * s]) - 2.0).abs() < 1e-10);
    }

    #[test]
    fn fit_recovers_a_noisy_ellipse_with_outliers() {
        let truth = Ellipse {
            centre: [25.3, 24.7],
            semi_axes: [10.5, 9.2],
            angle: 0.4,
        };
        let k = key(7, "ellipse-test", &[]);
        let (s, c) = truth.angle.sin_cos();
        let mut pts: Vec<[f64; 2]> = (0..120)
            .map(|i| {
                let t = i as f64 * std::f64::consts::TAU / 120.0;
                let (u, v) = (10.5 * t.cos(), 9.2 * t.sin());
                let nx = normal(k, 2 * i as u64) * 0.02;
                let ny = normal(k, 2 * i as u64 + 1) * 0.02;
                [25.3 + c * u - s * v + nx, 24.7 + s * u + c * v + ny]
            })
            .collect();
        pts.extend([[25.3, 24.7], [40.0, 30.0], [30.0, 36.0]]);
        let f = fit_ellipse(&pts, &EllipseFitOptions::default()).unwrap();
        // The three outliers go; a 3σ cut may also drop a genuine point or two.
        assert!((116..=120).contains(&f.inliers), "{} inliers", f.inliers);
        let e = f.ellipse;
        assert!(
            (e.centre[0] - 25.3).abs() < 0.01 && (e.centre[1] - 24.7).abs() < 0.01,
            "{e:?}"
        );
        assert!((e.semi_axes[0] - 10.5).abs() < 0.01 && (e.semi_axes[1] - 9.2).abs() < 0.01);
        assert!(f.rms > 0.01 && f.rms < 0.03, "rms {}", f.rms);
    }

    #[test]
    fn concentric_circles_give_the_exact_projected_centre() {
        // Circles of radii 1, 2/3, 1/3 in a plane, seen by a strongly tilted perspective camera:
        // x ~ H (X, Y, 1) with H = K [r1 r2 t].
        let (ax, ay) = (0.7f64, -0.4f64);
        let rx = Matrix3::new(
            1.0,
            0.0,
            0.0,
            0.0,
            ax.cos(),
            -ax.sin(),
            0.0,
            ax.sin(),
            ax.cos(),
        );
        let ry = Matrix3::new(
            ay.cos(),
            0.0,
            ay.sin(),
            0.0,
            1.0,
            0.0,
            -ay.sin(),
            0.0,
            ay.cos(),
        );
        let r = ry * rx;
        let k = Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0);
        let mut h = Matrix3::zeros();
        h.set_column(0, &r.column(0));
        h.set_column(1, &r.column(1));
        h.set_column(2, &Vector3::new(0.3, -0.2, 6.0));
        let h = k * h;
        let hinv = h.try_inverse().unwrap();
        let c = h * Vector3::new(0.0, 0.0, 1.0);
        let truth = [c[0] / c[2], c[1] / c[2]];
        let ellipses: Vec<(Ellipse, f64)> = [1.0, 2.0 / 3.0, 1.0 / 3.0]
            .iter()
            .map(|&rho: &f64| {
                let cm = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -rho * rho));
                let q = hinv.transpose() * cm * hinv;
                let e = Ellipse::from_conic(&q)
                    .or_else(|| Ellipse::from_conic(&(-q)))
                    .unwrap();
                (e, 0.01 / rho)
            })
            .collect();
        // The ellipse centres are off by pixels ...
        let off = (ellipses[0].0.centre[0] - truth[0]).hypot(ellipses[0].0.centre[1] - truth[1]);
        assert!(off > 1.0, "outer ellipse centre offset {off}");
        // ... the pole construction is exact, from any two or from all three.
        for set in [&ellipses[..], &ellipses[..2], &ellipses[1..]] {
            let got = concentric_centre(set).unwrap();
            assert!(
                (got[0] - truth[0]).abs() < 1e-8 && (got[1] - truth[1]).abs() < 1e-8,
                "{got:?} {truth:?}"
            );
        }
        assert!(concentric_centre(&ellipses[..1]).is_none());
        // With the vanishing line known (the image of the line at infinity, H⁻ᵀ (0, 0, 1)), any
        // single ellipse gives the exact centre.
        let l = hinv.transpose() * Vector3::new(0.0, 0.0, 1.0);
        for k in 0..3 {
            let got = centre_from_vanishing_line(&ellipses[k..k + 1], [l[0], l[1], l[2]]).unwrap();
            assert!(
                (got[0] - truth[0]).abs() < 1e-8 && (got[1] - truth[1]).abs() < 1e-8,
                "{got:?} {truth:?}"
            );
        }
    }
}
