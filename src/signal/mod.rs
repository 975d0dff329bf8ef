//! Signal processing for sampled time series: Butterworth filters (causal and zero-phase), tapers,
//! padding, baseline correction, integration by 4th-order Runge-Kutta, resampling between time bases,
//! time-offset estimation, and the article's §5.1.1 accelerometer-to-displacement pipeline.
//!
//! Every function takes plain slices and a sampling interval in seconds; nothing depends on a scene.

mod butterworth;
mod integrate;
mod pipeline;
mod resample;

pub use butterworth::{Band, Sos, butter};
pub use integrate::{differentiate_spectral, integrate_rk4, midpoints_cubic};
pub use pipeline::{FilterPhase, GroundTruthOptions, acceleration_to_displacement};
pub use resample::{
    OffsetEstimate, estimate_offset, resample_cubic, resample_sinc, sample_cubic, sample_sinc,
};

/// Errors of the signal module: all are the caller's parameters or too-short input.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SignalError {
    /// A filter edge outside (0, Nyquist).
    #[error(
        "cutoff {cutoff_hz} Hz must lie strictly between 0 and the Nyquist frequency {nyquist_hz} Hz"
    )]
    InvalidCutoff {
        /// The offending edge frequency.
        cutoff_hz: f64,
        /// Half the sampling rate.
        nyquist_hz: f64,
    },
    /// A parameter outside its domain.
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// Why it is invalid.
        reason: String,
    },
    /// The series is too short for the operation.
    #[error("series of {len} samples is too short: {required} needed")]
    TooShort {
        /// Samples given.
        len: usize,
        /// Samples needed.
        required: usize,
    },
}

/// Number of samples in `seconds` at step `dt_s`, rounded to the nearest integer.
pub fn samples_in(seconds: f64, dt_s: f64) -> usize {
    (seconds / dt_s).round().max(0.0) as usize
}

/// Multiplies the first and last `n` samples by a raised-cosine (Hann) ramp:
/// `w_i = ½(1 − cos(π i / n))` for `i = 0..n` at the start (so `w_0 = 0`) and its mirror image at the
/// end. With `n = samples_in(1.0, dt)` this is the article's "tapered for the first and last second".
/// If `2n` exceeds the length, the ramps are shortened to half the length each.
pub fn cosine_taper(x: &mut [f64], n: usize) {
    let len = x.len();
    let n = n.min(len / 2);
    for i in 0..n {
        let w = 0.5 * (1.0 - (std::f64::consts::PI * i as f64 / n as f64).cos());
        x[i] *= w;
        x[len - 1 - i] *= w;
    }
}

/// Returns `x` with `before` zeros in front and `after` zeros behind.
pub fn zero_pad(x: &[f64], before: usize, after: usize) -> Vec<f64> {
    let mut y = vec![0.0; before + x.len() + after];
    y[before..before + x.len()].copy_from_slice(x);
    y
}

/// Subtracts the mean of the first `n` samples (pre-event baseline) from every sample and returns
/// that mean. `n` larger than the series uses the whole series.
pub fn subtract_initial_mean(x: &mut [f64], n: usize) -> f64 {
    let n = n.min(x.len()).max(1);
    if x.is_empty() {
        return 0.0;
    }
    let m = x[..n].iter().sum::<f64>() / n as f64;
    for v in x.iter_mut() {
        *v -= m;
    }
    m
}

/// Removes the least-squares polynomial of `degree` in time (0: mean, 1: linear trend, ...) and
/// returns its coefficients in the normalised abscissa `u = 2 i / (len − 1) − 1` (lowest power
/// first). Solved by QR on the Vandermonde matrix in `u`, which stays well conditioned.
pub fn detrend_polynomial(x: &mut [f64], degree: usize) -> Result<Vec<f64>, SignalError> {
    let n = x.len();
    if n < degree + 1 {
        return Err(SignalError::TooShort {
            len: n,
            required: degree + 1,
        });
    }
    let u = |i: usize| {
        if n == 1 {
            0.0
        } else {
            2.0 * i as f64 / (n - 1) as f64 - 1.0
        }
    };
    let a = nalgebra::DMatrix::from_fn(n, degree + 1, |i, j| u(i).powi(j as i32));
    let b = nalgebra::DVector::from_column_slice(x);
    let qr = a.clone().qr();
    let qtb = qr.q().transpose() * &b;
    let c = qr
        .r()
        .solve_upper_triangular(&qtb)
        .ok_or(SignalError::InvalidParameter {
            name: "degree",
            reason: "singular fit".into(),
        })?;
    for (i, v) in x.iter_mut().enumerate() {
        let t = u(i);
        let mut p = 0.0;
        for j in (0..=degree).rev() {
            p = p * t + c[j];
        }
        *v -= p;
    }
    Ok(c.iter().copied().collect())
}

/// Central-difference derivative with second-order one-sided differences at both ends.
pub fn differentiate(x: &[f64], dt_s: f64) -> Vec<f64> {
    let n = x.len();
    if n < 3 {
        return if n == 2 {
            vec![(x[1] - x[0]) / dt_s; 2]
        } else {
            vec![0.0; n]
        };
    }
    let mut d = vec![0.0; n];
    d[0] = (-3.0 * x[0] + 4.0 * x[1] - x[2]) / (2.0 * dt_s);
    for i in 1..n - 1 {
        d[i] = (x[i + 1] - x[i - 1]) / (2.0 * dt_s);
    }
    d[n - 1] = (3.0 * x[n - 1] - 4.0 * x[n - 2] + x[n - 3]) / (2.0 * dt_s);
    d
}

/// Largest absolute value (0 for an empty series).
pub fn peak_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0_f64, |m, v| m.max(v.abs()))
}

#[cfg(test)]
mod tests;
