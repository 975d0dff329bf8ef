//! OpenCV's lens distortion model, forward and inverse, on normalised image coordinates.

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use super::Point2;

/// Lens distortion coefficients in OpenCV's order and meaning: radial `k1, k2, k3` (and the
/// rational denominator `k4, k5, k6`), tangential `p1, p2`.
///
/// With `r² = x² + y²` on normalised coordinates `(x, y)`:
///
/// ```text
/// radial = (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)
/// x_d = x radial + 2 p1 x y + p2 (r² + 2 x²)
/// y_d = y radial + p1 (r² + 2 y²) + 2 p2 x y
/// ```
///
/// so a calibration from OpenCV or MATLAB (`k1 k2 p1 p2 k3 [k4 k5 k6]`) loads as it is.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Distortion {
    /// Radial coefficient of r².
    pub k1: f64,
    /// Radial coefficient of r⁴.
    pub k2: f64,
    /// Tangential coefficient p1.
    pub p1: f64,
    /// Tangential coefficient p2.
    pub p2: f64,
    /// Radial coefficient of r⁶.
    pub k3: f64,
    /// Rational denominator coefficient of r².
    pub k4: f64,
    /// Rational denominator coefficient of r⁴.
    pub k5: f64,
    /// Rational denominator coefficient of r⁶.
    pub k6: f64,
}

/// Why [`Distortion::undistort`] could not invert the model at a point.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum UndistortError {
    /// Newton's iteration did not reach the tolerance (the point lies where the model folds over).
    #[error(
        "undistortion did not converge at ({x}, {y}) after {iterations} iterations (residual {residual:e})"
    )]
    NotConverged {
        /// Normalised x of the distorted point.
        x: f64,
        /// Normalised y of the distorted point.
        y: f64,
        /// Iterations spent.
        iterations: usize,
        /// Final residual in normalised units.
        residual: f64,
    },
}

impl Distortion {
    /// No distortion at all.
    pub const NONE: Distortion = Distortion {
        k1: 0.0,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
        k4: 0.0,
        k5: 0.0,
        k6: 0.0,
    };

    /// Coefficients from OpenCV's `distCoeffs` vector: 4, 5 or 8 values (`k1 k2 p1 p2 [k3 [k4 k5 k6]]`).
    /// Returns `None` for any other length.
    pub fn from_opencv(coeffs: &[f64]) -> Option<Distortion> {
        let mut d = Distortion::NONE;
        match coeffs.len() {
            4 | 5 | 8 => {}
            _ => return None,
        }
        d.k1 = coeffs[0];
        d.k2 = coeffs[1];
        d.p1 = coeffs[2];
        d.p2 = coeffs[3];
        if coeffs.len() >= 5 {
            d.k3 = coeffs[4];
        }
        if coeffs.len() == 8 {
            d.k4 = coeffs[5];
            d.k5 = coeffs[6];
            d.k6 = coeffs[7];
        }
        Some(d)
    }

    /// The coefficients as OpenCV's 8-element `distCoeffs` vector.
    pub fn to_opencv(&self) -> [f64; 8] {
        [
            self.k1, self.k2, self.p1, self.p2, self.k3, self.k4, self.k5, self.k6,
        ]
    }

    /// True when every coefficient is zero.
    pub fn is_none(&self) -> bool {
        *self == Distortion::NONE
    }

    /// Distorts an ideal normalised point.
    pub fn distort(&self, p: Point2) -> Point2 {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = self.radial(r2);
        Point2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    fn radial(&self, r2: f64) -> f64 {
        let num = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let den = 1.0 + r2 * (self.k4 + r2 * (self.k5 + r2 * self.k6));
        num / den
    }

    /// The distorted point and the Jacobian d(distorted)/d(ideal).
    pub fn distort_with_jacobian(&self, p: Point2) -> (Point2, Matrix2<f64>) {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let num = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let den = 1.0 + r2 * (self.k4 + r2 * (self.k5 + r2 * self.k6));
        let dnum = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let dden = self.k4 + r2 * (2.0 * self.k5 + 3.0 * r2 * self.k6);
        let radial = num / den;
        // d radial / d r2
        let dradial = (dnum * den - num * dden) / (den * den);
        let xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        // d r2/dx = 2x, d r2/dy = 2y
        let dxd_dx = radial + x * dradial * 2.0 * x + 2.0 * self.p1 * y + self.p2 * 6.0 * x;
        let dxd_dy = x * dradial * 2.0 * y + 2.0 * self.p1 * x + self.p2 * 2.0 * y;
        let dyd_dx = y * dradial * 2.0 * x + self.p1 * 2.0 * x + 2.0 * self.p2 * y;
        let dyd_dy = radial + y * dradial * 2.0 * y + self.p1 * 6.0 * y + 2.0 * self.p2 * x;
        (
            Point2::new(xd, yd),
            Matrix2::new(dxd_dx, dxd_dy, dyd_dx, dyd_dy),
        )
    }

    /// Inverts [`Distortion::distort`]: the ideal normalised point whose distortion is `distorted`.
    ///
    /// A fixed-point start (as OpenCV's `undistortPoints`) followed by Newton's method on the exact
    /// Jacobian, iterated until the forward model reproduces `distorted` to `1e-15` in normalised
    /// units (about 4e-12 px for a 3744 px focal length), far inside the 1e-9 px goal.
    pub fn undistort(&self, distorted: Point2) -> Result<Point2, UndistortError> {
        if self.is_none() {
            return Ok(distorted);
        }
        let target = Vector2::new(distorted.x, distorted.y);
        // Fixed-point initial guess.
        let mut p = distorted;
        for _ in 0..5 {
            let r2 = p.x * p.x + p.y * p.y;
            let radial = self.radial(r2);
            if !radial.is_finite() || radial.abs() < 1e-12 {
                break;
            }
            let dx = 2.0 * self.p1 * p.x * p.y + self.p2 * (r2 + 2.0 * p.x * p.x);
            let dy = self.p1 * (r2 + 2.0 * p.y * p.y) + 2.0 * self.p2 * p.x * p.y;
            p = Point2::new((distorted.x - dx) / radial, (distorted.y - dy) / radial);
        }
        const TOL: f64 = 1e-15;
        const MAX_ITER: usize = 60;
        let mut residual = f64::INFINITY;
        for iteration in 0..MAX_ITER {
            let (d, j) = self.distort_with_jacobian(p);
            let r = Vector2::new(d.x, d.y) - target;
            let norm = r.norm();
            if norm <= TOL * (1.0 + target.norm()) {
                return Ok(p);
            }
            // Stop when the residual no longer improves (floating-point floor).
            if norm >= residual && iteration > 8 && norm < 1e-13 {
                return Ok(p);
            }
            residual = norm;
            let Some(inv) = j.try_inverse() else { break };
            let step = inv * r;
            p = Point2::new(p.x - step.x, p.y - step.y);
            if !p.x.is_finite() || !p.y.is_finite() {
                break;
            }
        }
        Err(UndistortError::NotConverged {
            x: distorted.x,
            y: distorted.y,
            iterations: MAX_ITER,
            residual,
        })
    }
}
