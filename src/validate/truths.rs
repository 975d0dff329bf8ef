//! The two truths a measurement is scored against, and the processing that makes the vision
//! series comparable with the second one.
//!
//! - **Exact**: the simulator's displacement of each target at the instant its centre was
//!   exposed (`targets.csv`), minus the same at the reference frame of the vision data.
//! - **Accelerometer-derived**, exactly as §5.1.1 of the article, by
//!   [`acceleration_to_displacement`]: per roof region, the X and Y channels of Table 5 are
//!   baseline corrected (first 100 samples), tapered (1 s), zero padded (20 s), band-passed
//!   (4th-order Butterworth 0.1-50 Hz), integrated by RK4, and the same again to displacement,
//!   then baseline corrected, filtered and truncated. The result lives on the 256 Hz time base and
//!   is sampled at the video's frame times by cubic interpolation ([`sample_at`]).
//!
//! **The same band-pass on the vision series (§5.2).** 50 Hz is above the 29.97 Hz Nyquist
//! frequency of a 59.94 fps video, so the article's filter cannot run at the frame rate. The
//! vision series is therefore interpolated (cubic) onto the accelerometers' 256 Hz grid, given
//! the last stage of §5.1.1 (baseline correction with the first 100 samples, 20 s of zero padding,
//! the same band-pass, truncation) and sampled back at the frame times: [`band_pass_like_truth`].
//! Lost samples are bridged linearly for the filter only and are `NaN` again afterwards.
//!
//! **Zero phase.** The article does not say whether its filter ran forward only or forward and
//! backward. The default is forward-backward ([`FilterPhase::ZeroPhase`]): a causal 0.1 Hz
//! high-pass, applied three times, advances the roof's 0.9-1.1 Hz response by tens of
//! milliseconds and changes its shape, which a sample-by-sample RMSE would count as error of the
//! truth. The validator measures this on every run (the causal truth's offset and RMSE against
//! the exact motion are in `metrics.json`, section `regions`).

use crate::signal::{
    Band, FilterPhase, GroundTruthOptions, SignalError, acceleration_to_displacement, butter,
    sample_cubic, subtract_initial_mean, zero_pad,
};

/// `x` with every non-finite run replaced by the straight line between its finite neighbours
/// (held constant before the first and after the last finite sample). `None` when no sample is
/// finite.
pub fn fill_gaps(x: &[f64]) -> Option<Vec<f64>> {
    let finite: Vec<usize> = (0..x.len()).filter(|&i| x[i].is_finite()).collect();
    let (&first, &last) = (finite.first()?, finite.last()?);
    let mut y = x.to_vec();
    for v in y.iter_mut().take(first) {
        *v = x[first];
    }
    for v in y.iter_mut().skip(last + 1) {
        *v = x[last];
    }
    for w in finite.windows(2) {
        let (a, b) = (w[0], w[1]);
        for (i, v) in y.iter_mut().enumerate().take(b).skip(a + 1) {
            let s = (i - a) as f64 / (b - a) as f64;
            *v = x[a] + s * (x[b] - x[a]);
        }
    }
    Some(y)
}

/// The accelerometer-derived displacement of one channel (m/s² in, m out) on its own time base:
/// [`acceleration_to_displacement`] with `options`.
pub fn accelerometer_displacement(
    acc_m_s2: &[f64],
    dt_s: f64,
    options: &GroundTruthOptions,
) -> Result<Vec<f64>, SignalError> {
    acceleration_to_displacement(acc_m_s2, dt_s, options)
}

/// Cubic samples of a uniformly sampled series (start `t0_s`, step `dt_s`) at `times` (ends held).
pub fn sample_at(series: &[f64], t0_s: f64, dt_s: f64, times: &[f64]) -> Vec<f64> {
    times
        .iter()
        .map(|&t| sample_cubic(series, dt_s, t0_s, t))
        .collect()
}

/// The band-pass of the truth applied to a measured series at uniformly spaced `times` (see the
/// module notes): up to `acc_dt_s`, baseline, padding, `passes` band-passes, truncation, back to
/// `times`. `NaN` samples stay `NaN`; an all-`NaN` series comes back all `NaN`.
pub fn band_pass_like_truth(
    x: &[f64],
    times: &[f64],
    acc_dt_s: f64,
    options: &GroundTruthOptions,
    passes: usize,
) -> Result<Vec<f64>, SignalError> {
    assert_eq!(
        x.len(),
        times.len(),
        "series and times of different lengths"
    );
    let Some(filled) = fill_gaps(x) else {
        return Ok(vec![f64::NAN; x.len()]);
    };
    if x.len() < 2 {
        return Err(SignalError::TooShort {
            len: x.len(),
            required: 2,
        });
    }
    let t0 = times[0];
    let dt_v = (times[times.len() - 1] - t0) / (times.len() - 1) as f64;
    let m = ((times[times.len() - 1] - t0) / acc_dt_s).floor() as usize + 1;
    let mut u: Vec<f64> = (0..m)
        .map(|i| sample_cubic(&filled, dt_v, t0, t0 + i as f64 * acc_dt_s))
        .collect();
    subtract_initial_mean(&mut u, options.baseline_samples);
    let pad = crate::signal::samples_in(options.pad_s, acc_dt_s);
    let padded = zero_pad(&u, pad, pad);
    let sos = butter(
        options.order,
        Band::BandPass(options.low_hz, options.high_hz),
        1.0 / acc_dt_s,
    )?;
    let mut y = padded;
    for _ in 0..passes {
        y = match options.phase {
            FilterPhase::ZeroPhase => sos.filtfilt(&y)?,
            FilterPhase::Causal => sos.filter(&y),
        };
    }
    let y = &y[pad..pad + m];
    Ok(times
        .iter()
        .zip(x)
        .map(|(&t, &v)| {
            if v.is_finite() {
                sample_cubic(y, acc_dt_s, t0, t)
            } else {
                f64::NAN
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn gaps_are_bridged_linearly_and_ends_held() {
        let n = f64::NAN;
        let y = fill_gaps(&[n, 1.0, n, n, 4.0, n]).unwrap();
        assert_eq!(y, vec![1.0, 1.0, 2.0, 3.0, 4.0, 4.0]);
        assert!(fill_gaps(&[n, n]).is_none());
    }

    #[test]
    fn band_pass_keeps_the_structural_band_and_removes_an_offset_step() {
        // 1 Hz, 5 cm sine over 30 s at 59.94 fps after 2 s at rest (the baseline samples): inside
        // 0.1-50 Hz, it passes almost unchanged (zero phase: |H|² at 1 Hz = 1 - 1e-8).
        let fps = 59.94;
        let times: Vec<f64> = (0..(30.0 * fps) as usize).map(|k| k as f64 / fps).collect();
        let x: Vec<f64> = times
            .iter()
            .map(|t| {
                0.05 * (2.0 * PI * t).sin()
                    * ((t - 2.0) / 3.0).clamp(0.0, 1.0).min((30.0 - t) / 3.0)
            })
            .collect();
        let y = band_pass_like_truth(&x, &times, 1.0 / 256.0, &GroundTruthOptions::default(), 1)
            .unwrap();
        let worst = x
            .iter()
            .zip(&y)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(worst < 1e-3, "worst {worst}");
        // A lost sample stays lost.
        let mut xl = x.clone();
        xl[500] = f64::NAN;
        let yl = band_pass_like_truth(&xl, &times, 1.0 / 256.0, &GroundTruthOptions::default(), 1)
            .unwrap();
        assert!(yl[500].is_nan() && (yl[501] - y[501]).abs() < 1e-4);
        // A constant 1 cm offset (a wrong reference) is removed by the baseline correction.
        let c: Vec<f64> = vec![0.01; times.len()];
        let yc = band_pass_like_truth(&c, &times, 1.0 / 256.0, &GroundTruthOptions::default(), 1)
            .unwrap();
        let n = yc.len();
        let rms = (yc[n / 3..2 * n / 3].iter().map(|v| v * v).sum::<f64>() / (n / 3) as f64).sqrt();
        assert!(rms < 0.002, "offset residue {rms}");
    }
}
