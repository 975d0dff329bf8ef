//! Homographies and affine maps from lattice indices to pixels (normalised DLT).

use nalgebra::{Matrix3, Vector2, Vector3};

use super::mean;
use crate::geometry::Point2;

/// Normalised DLT homography from `src` to `dst` (at least 4 pairs, not collinear).
pub fn fit_homography(src: &[Point2], dst: &[Point2]) -> Option<Matrix3<f64>> {
    let n = src.len();
    if n < 4 || dst.len() != n {
        return None;
    }
    let norm = |p: &[Point2]| {
        let m = mean(p);
        let d = p.iter().map(|q| (q - m).norm()).sum::<f64>() / n as f64;
        let s = if d > 0.0 {
            std::f64::consts::SQRT_2 / d
        } else {
            1.0
        };
        Matrix3::new(s, 0.0, -s * m.x, 0.0, s, -s * m.y, 0.0, 0.0, 1.0)
    };
    let (ts, td) = (norm(src), norm(dst));
    // AᵀA of the 2n x 9 DLT system, accumulated row by row (no heap matrix).
    let mut ata = nalgebra::SMatrix::<f64, 9, 9>::zeros();
    for i in 0..n {
        let p = ts * Vector3::new(src[i].x, src[i].y, 1.0);
        let q = td * Vector3::new(dst[i].x, dst[i].y, 1.0);
        let (x, y, u, v) = (p.x, p.y, q.x, q.y);
        let r1 = nalgebra::SVector::<f64, 9>::from([-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u]);
        let r2 = nalgebra::SVector::<f64, 9>::from([0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v]);
        ata += r1 * r1.transpose() + r2 * r2.transpose();
    }
    let h = smallest_eigenvector(&ata)?;
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let hm = td.try_inverse()? * hn * ts;
    (hm[(2, 2)].abs() > 0.0).then(|| hm / hm[(2, 2)])
}

/// The unit eigenvector of the symmetric positive semi-definite `m` with the smallest
/// eigenvalue (sign arbitrary). Inverse iteration on `m + δ I` (`δ` = 1e-12 of the mean
/// eigenvalue, so that an exactly singular `m` factorises): a DLT system's null vector is
/// separated from the rest of the spectrum by many orders of magnitude, so each step shrinks the
/// other components by that ratio and two or three reach rounding; the full symmetric
/// eigendecomposition when the factorisation fails or the iteration does not settle.
fn smallest_eigenvector(m: &nalgebra::SMatrix<f64, 9, 9>) -> Option<nalgebra::SVector<f64, 9>> {
    let full = || {
        let eig = nalgebra::SymmetricEigen::new(*m);
        let (imin, _) = eig
            .eigenvalues
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))?;
        Some(eig.eigenvectors.column(imin).into_owned())
    };
    let delta = 1e-12 * m.trace() / 9.0;
    if delta.is_nan() || delta <= 0.0 {
        return full();
    }
    let Some(ch) = (m + nalgebra::SMatrix::<f64, 9, 9>::identity() * delta).cholesky() else {
        return full();
    };
    // A start with a component along every eigenvector of a generic matrix.
    let mut x = nalgebra::SVector::<f64, 9>::from([1.0, 0.7, -0.4, 0.6, 0.9, 0.3, -0.5, 0.2, 0.8]);
    x.normalize_mut();
    for _ in 0..8 {
        let mut y = ch.solve(&x);
        let n = y.norm();
        if !n.is_finite() || n <= 0.0 {
            return full();
        }
        y /= n;
        if y.dot(&x) < 0.0 {
            y = -y;
        }
        let change = (y - x).norm();
        x = y;
        if change < 1e-14 {
            return Some(x);
        }
    }
    full()
}

/// The least-squares affine map from lattice indices `g` to pixels `q`, or `None` when the
/// indices lie (nearly) on one line.
pub(super) fn fit_affine(g: &[(f64, f64)], q: &[Point2]) -> Option<impl Fn(f64, f64) -> Point2> {
    let n = g.len() as f64;
    let (mu, mv) = g
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let mq = q.iter().fold(Vector2::zeros(), |a, p| a + p.coords / n);
    // Centred normal equations of the two slopes.
    let (mut suu, mut suv, mut svv) = (0.0, 0.0, 0.0);
    let (mut sux, mut svx, mut suy, mut svy) = (0.0, 0.0, 0.0, 0.0);
    for (&(u, v), p) in g.iter().zip(q) {
        let (du, dv) = (u - mu, v - mv);
        let d = p.coords - mq;
        suu += du * du;
        suv += du * dv;
        svv += dv * dv;
        sux += du * d.x;
        svx += dv * d.x;
        suy += du * d.y;
        svy += dv * d.y;
    }
    let det = suu * svv - suv * suv;
    if det <= 1e-6 * (suu + svv).powi(2) || det == 0.0 {
        return None;
    }
    let (ax, bx) = ((svv * sux - suv * svx) / det, (suu * svx - suv * sux) / det);
    let (ay, by) = ((svv * suy - suv * svy) / det, (suu * svy - suv * suy) / det);
    Some(move |u: f64, v: f64| {
        let (du, dv) = (u - mu, v - mv);
        Point2::new(mq.x + ax * du + bx * dv, mq.y + ay * du + by * dv)
    })
}

/// Applies a homography to a point.
pub fn apply_homography(h: &Matrix3<f64>, p: Point2) -> Point2 {
    let q = h * Vector3::new(p.x, p.y, 1.0);
    Point2::new(q.x / q.z, q.y / q.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn affine_prediction_of_missing_cells() {
        // Three cells in a row and one off it (where a homography from four cells is
        // degenerate): the affine map is recovered exactly; cells on one line give none.
        let map = |u: f64, v: f64| Point2::new(100.0 + 9.0 * u - 2.0 * v, 50.0 + 1.5 * u + 8.5 * v);
        let g = [(0.0, 1.0), (1.0, 1.0), (2.0, 1.0), (1.0, 0.0)];
        let q: Vec<Point2> = g.iter().map(|&(u, v)| map(u, v)).collect();
        let a = fit_affine(&g, &q).expect("spans the plane");
        for (u, v) in [(0.0, 0.0), (2.0, 2.0), (0.0, 2.0)] {
            assert!((a(u, v) - map(u, v)).norm() < 1e-9);
        }
        assert!(fit_affine(&g[..3], &q[..3]).is_none());
    }

    #[test]
    fn homography_is_recovered_from_a_lattice() {
        let h = Matrix3::new(5.2, -0.7, 100.3, 0.9, 4.8, 50.1, 1e-3, -2e-3, 1.0);
        let grid: Vec<Point2> = (0..16)
            .map(|i| Point2::new((i % 4) as f64, (i / 4) as f64))
            .collect();
        let img: Vec<Point2> = grid.iter().map(|&g| apply_homography(&h, g)).collect();
        let fit = fit_homography(&grid, &img).unwrap();
        for (g, p) in grid.iter().zip(&img) {
            assert!((apply_homography(&fit, *g) - p).norm() < 1e-9);
        }
    }

    #[test]
    fn smallest_eigenvector_matches_the_full_decomposition() {
        // Noisy DLT systems (the lattice fits' case), an exact one (a singular matrix) and a
        // matrix whose two smallest eigenvalues are close (the fallback's case).
        let h = Matrix3::new(5.2, -0.7, 100.3, 0.9, 4.8, 50.1, 1e-3, -2e-3, 1.0);
        for noise in [0.0, 1e-3, 0.05] {
            let mut ata = nalgebra::SMatrix::<f64, 9, 9>::zeros();
            for i in 0..16 {
                let g = Point2::new((i % 4) as f64 / 3.0, (i / 4) as f64 / 3.0);
                let mut q = apply_homography(&h, g) / 50.0;
                q.x += noise * ((i * 7919 % 13) as f64 / 6.0 - 1.0);
                q.y += noise * ((i * 104729 % 11) as f64 / 5.0 - 1.0);
                let r1 = nalgebra::SVector::<f64, 9>::from([
                    -g.x,
                    -g.y,
                    -1.0,
                    0.0,
                    0.0,
                    0.0,
                    q.x * g.x,
                    q.x * g.y,
                    q.x,
                ]);
                let r2 = nalgebra::SVector::<f64, 9>::from([
                    0.0,
                    0.0,
                    0.0,
                    -g.x,
                    -g.y,
                    -1.0,
                    q.y * g.x,
                    q.y * g.y,
                    q.y,
                ]);
                ata += r1 * r1.transpose() + r2 * r2.transpose();
            }
            let eig = nalgebra::SymmetricEigen::new(ata);
            let imin = (0..9)
                .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
                .unwrap();
            let want = eig.eigenvectors.column(imin);
            let got = smallest_eigenvector(&ata).unwrap();
            let d = (got - want).norm().min((got + want).norm());
            assert!(d < 1e-9, "noise {noise}: {d}");
        }
        let m =
            nalgebra::SMatrix::<f64, 9, 9>::from_diagonal(&nalgebra::SVector::<f64, 9>::from([
                3.0,
                2.0,
                1.0,
                1.0 + 1e-9,
                5.0,
                6.0,
                7.0,
                8.0,
                9.0,
            ]));
        let got = smallest_eigenvector(&m).unwrap();
        assert!((got[2].abs() - 1.0).abs() < 1e-12, "{got}");
    }
}
