//! Cumulative integration of sampled data by the classical 4th-order Runge-Kutta scheme.

use super::SignalError;

/// Values of the sampled function at the midpoints `t_i + dt/2`, `i = 0..len-1`, by cubic
/// (4-point Lagrange) interpolation: `(−f_{i−1} + 9 f_i + 9 f_{i+1} − f_{i+2}) / 16` inside, and the
/// one-sided cubics `(5 f_0 + 15 f_1 − 5 f_2 + f_3) / 16` and its mirror image at the ends. The
/// interpolation error is `O(dt⁴)`. Series of fewer than 4 samples use linear interpolation.
pub fn midpoints_cubic(f: &[f64]) -> Vec<f64> {
    let n = f.len();
    if n < 2 {
        return Vec::new();
    }
    if n < 4 {
        return f.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
    }
    let mut m = Vec::with_capacity(n - 1);
    m.push((5.0 * f[0] + 15.0 * f[1] - 5.0 * f[2] + f[3]) / 16.0);
    for i in 1..n - 2 {
        m.push((-f[i - 1] + 9.0 * f[i] + 9.0 * f[i + 1] - f[i + 2]) / 16.0);
    }
    m.push((5.0 * f[n - 1] + 15.0 * f[n - 2] - 5.0 * f[n - 3] + f[n - 4]) / 16.0);
    m
}

/// Integrates `dy/dt = f(t)` from `y(t_0) = y0` over the samples of `f` (step `dt_s`) by classical
/// RK4, returning `y` at every sample. Since the right-hand side does not depend on `y`, the two
/// midpoint stages coincide and one step is `y_{i+1} = y_i + dt/6 (f_i + 4 f_{i+½} + f_{i+1})`
/// (Simpson's rule per step); the midpoint values `f_{i+½}` come from [`midpoints_cubic`]. The global
/// error is `O(dt⁴)` for smooth `f` (tested: halving `dt` divides the error by about 16).
pub fn integrate_rk4(f: &[f64], dt_s: f64, y0: f64) -> Result<Vec<f64>, SignalError> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(SignalError::InvalidParameter {
            name: "dt_s",
            reason: format!("must be positive, got {dt_s}"),
        });
    }
    if f.is_empty() {
        return Ok(Vec::new());
    }
    let mid = midpoints_cubic(f);
    let mut y = Vec::with_capacity(f.len());
    let mut acc = y0;
    y.push(acc);
    for i in 0..f.len() - 1 {
        let k1 = f[i];
        let k2 = mid[i];
        let k3 = mid[i];
        let k4 = f[i + 1];
        acc += dt_s / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        y.push(acc);
    }
    Ok(y)
}

/// The `order`-th derivative of `x` (step `dt_s`) by FFT: the series is zero-padded to a power of
/// two of at least twice its length and multiplied by `(i 2π f)^order` in frequency (the Nyquist bin
/// dropped). Exact for the band-limited interpolant of a series that starts and ends at zero (as a
/// tapered or padded series does); otherwise the end discontinuities ring.
pub fn differentiate_spectral(x: &[f64], dt_s: f64, order: u32) -> Vec<f64> {
    use rustfft::{FftPlanner, num_complex::Complex};
    let n = x.len();
    if n == 0 || order == 0 {
        return x.to_vec();
    }
    let m = (2 * n).next_power_of_two();
    let mut buf: Vec<Complex<f64>> = x.iter().map(|&v| Complex::new(v, 0.0)).collect();
    buf.resize(m, Complex::new(0.0, 0.0));
    let mut planner = FftPlanner::new();
    planner.plan_fft_forward(m).process(&mut buf);
    let df = 1.0 / (m as f64 * dt_s);
    for (k, c) in buf.iter_mut().enumerate() {
        let kk = if k <= m / 2 {
            k as f64
        } else {
            k as f64 - m as f64
        };
        if k == m / 2 {
            *c = Complex::new(0.0, 0.0);
            continue;
        }
        let w = Complex::new(0.0, 2.0 * std::f64::consts::PI * kk * df);
        *c *= w.powu(order);
    }
    planner.plan_fft_inverse(m).process(&mut buf);
    buf[..n].iter().map(|c| c.re / m as f64).collect()
}
