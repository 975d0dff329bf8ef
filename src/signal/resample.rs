//! Resampling between time bases and time-offset estimation.
//!
//! Two interpolators:
//! - **cubic** (Catmull-Rom cubic Hermite, tangents by central differences): local, C¹, exact for
//!   quadratics, error `O(dt³)`. Right for strongly oversampled series such as displacements
//!   (content below ~5 Hz sampled at 256 Hz or 59.94 fps): the error is far below millimetres.
//! - **band-limited** (Blackman-windowed sinc with a cutoff): the choice when the target rate cannot
//!   carry the source's bandwidth, e.g. accelerations band-passed to 50 Hz taken from 256 Hz to
//!   59.94 fps, where the cutoff (below 29.97 Hz) removes what would otherwise alias.
//!
//! Outside the sampled span both hold the end values (the series is taken as constant beyond it).

use super::SignalError;
use std::f64::consts::PI;

fn at(x: &[f64], i: i64) -> f64 {
    x[i.clamp(0, x.len() as i64 - 1) as usize]
}

/// Catmull-Rom value of the series `x` (first sample at `t0_s`, step `dt_s`) at time `t_s`.
pub fn sample_cubic(x: &[f64], dt_s: f64, t0_s: f64, t_s: f64) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let u = (t_s - t0_s) / dt_s;
    if u <= 0.0 {
        return x[0];
    }
    if u >= (x.len() - 1) as f64 {
        return x[x.len() - 1];
    }
    let i = u.floor() as i64;
    let s = u - i as f64;
    let (p0, p1, p2, p3) = (at(x, i - 1), at(x, i), at(x, i + 1), at(x, i + 2));
    // Tangents by central differences; one-sided at the ends.
    let m1 = if i == 0 { p2 - p1 } else { 0.5 * (p2 - p0) };
    let m2 = if i + 2 > x.len() as i64 - 1 {
        p2 - p1
    } else {
        0.5 * (p3 - p1)
    };
    let s2 = s * s;
    let s3 = s2 * s;
    (2.0 * s3 - 3.0 * s2 + 1.0) * p1
        + (s3 - 2.0 * s2 + s) * m1
        + (-2.0 * s3 + 3.0 * s2) * p2
        + (s3 - s2) * m2
}

/// Resamples `x` (start `t0_in_s`, step `dt_in_s`) to `n_out` samples starting at `t0_out_s` with step
/// `dt_out_s`, by [`sample_cubic`].
pub fn resample_cubic(
    x: &[f64],
    dt_in_s: f64,
    t0_in_s: f64,
    dt_out_s: f64,
    t0_out_s: f64,
    n_out: usize,
) -> Vec<f64> {
    (0..n_out)
        .map(|k| sample_cubic(x, dt_in_s, t0_in_s, t0_out_s + k as f64 * dt_out_s))
        .collect()
}

/// Band-limited value of `x` at `t_s`: `Σ_k x_k h(u − k)`, `u = (t − t0)/dt`, with the kernel
/// `h(s) = c sinc(c s) w(s)`, `c = cutoff_hz · 2 dt` (the cutoff as a fraction of the input Nyquist,
/// at most 1), `w` a Blackman window of half-width `half_width / c` input samples; the weights are
/// normalised to sum to one so constants pass unchanged.
pub fn sample_sinc(
    x: &[f64],
    dt_s: f64,
    t0_s: f64,
    t_s: f64,
    cutoff_hz: f64,
    half_width: usize,
) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let c = (cutoff_hz * 2.0 * dt_s).clamp(1e-6, 1.0);
    let u = (t_s - t0_s) / dt_s;
    let hw = half_width.max(1) as f64 / c;
    let lo = (u - hw).ceil() as i64;
    let hi = (u + hw).floor() as i64;
    let (mut acc, mut wsum) = (0.0, 0.0);
    for k in lo..=hi {
        let s = u - k as f64;
        let sinc = if s.abs() < 1e-12 {
            1.0
        } else {
            (PI * c * s).sin() / (PI * c * s)
        };
        let r = s / hw; // in [-1, 1]
        let win = 0.42 + 0.5 * (PI * r).cos() + 0.08 * (2.0 * PI * r).cos();
        let h = c * sinc * win;
        acc += h * at(x, k);
        wsum += h;
    }
    if wsum.abs() < 1e-300 { 0.0 } else { acc / wsum }
}

/// Resamples by [`sample_sinc`] (see it for `cutoff_hz` and `half_width`). For 256 Hz to 59.94 fps a
/// cutoff of 0.45 × 59.94 Hz and a half-width of 16 samples suppress aliasing by more than 50 dB.
#[allow(clippy::too_many_arguments)]
pub fn resample_sinc(
    x: &[f64],
    dt_in_s: f64,
    t0_in_s: f64,
    dt_out_s: f64,
    t0_out_s: f64,
    n_out: usize,
    cutoff_hz: f64,
    half_width: usize,
) -> Vec<f64> {
    (0..n_out)
        .map(|k| {
            sample_sinc(
                x,
                dt_in_s,
                t0_in_s,
                t0_out_s + k as f64 * dt_out_s,
                cutoff_hz,
                half_width,
            )
        })
        .collect()
}

/// A time offset between two series on the same time base, from the peak of their normalised
/// cross-correlation.
#[derive(Clone, Debug, PartialEq)]
pub struct OffsetEstimate {
    /// Offset in seconds: `y(t) ≈ x(t − lag_s)` (positive when `y` lags `x`).
    pub lag_s: f64,
    /// The integer lag of the correlation peak, in samples.
    pub lag_samples: i64,
    /// The sub-sample correction from a parabola through the peak and its two neighbours, in
    /// samples (|·| ≤ 0.5 unless the peak is at the edge of the search, where it is 0).
    pub fraction: f64,
    /// The normalised correlation at the integer peak, in [-1, 1].
    pub peak_correlation: f64,
}

/// Estimates the offset of `y` relative to `x` (both step `dt_s`) over lags `|k| ≤ max_lag` samples,
/// correlating mean-removed overlaps normalised by their norms. Errors if either series is shorter
/// than `max_lag + 2` or constant.
pub fn estimate_offset(
    x: &[f64],
    y: &[f64],
    dt_s: f64,
    max_lag: usize,
) -> Result<OffsetEstimate, SignalError> {
    let need = max_lag + 2;
    if x.len() < need || y.len() < need {
        return Err(SignalError::TooShort {
            len: x.len().min(y.len()),
            required: need,
        });
    }
    let corr = |k: i64| -> f64 {
        // Pairs (x_i, y_{i+k}).
        let i0 = (-k).max(0) as usize;
        let i1 = (x.len() as i64).min(y.len() as i64 - k) as usize;
        if i1 <= i0 + 1 {
            return 0.0;
        }
        let n = (i1 - i0) as f64;
        let mx = x[i0..i1].iter().sum::<f64>() / n;
        let my = (i0..i1).map(|i| y[(i as i64 + k) as usize]).sum::<f64>() / n;
        let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
        for i in i0..i1 {
            let a = x[i] - mx;
            let b = y[(i as i64 + k) as usize] - my;
            sxy += a * b;
            sxx += a * a;
            syy += b * b;
        }
        if sxx <= 0.0 || syy <= 0.0 {
            0.0
        } else {
            sxy / (sxx * syy).sqrt()
        }
    };
    let m = max_lag as i64;
    let r: Vec<f64> = (-m..=m).map(corr).collect();
    let (best, &peak) = r
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .expect("non-empty");
    if peak == 0.0 {
        return Err(SignalError::InvalidParameter {
            name: "x, y",
            reason: "constant series have no correlation peak".into(),
        });
    }
    let fraction = if best > 0 && best + 1 < r.len() {
        let (a, b, c) = (r[best - 1], r[best], r[best + 1]);
        let den = a - 2.0 * b + c;
        if den.abs() > 1e-300 {
            (0.5 * (a - c) / den).clamp(-0.5, 0.5)
        } else {
            0.0
        }
    } else {
        0.0
    };
    let lag_samples = best as i64 - m;
    Ok(OffsetEstimate {
        lag_s: (lag_samples as f64 + fraction) * dt_s,
        lag_samples,
        fraction,
        peak_correlation: peak,
    })
}
