//! Error metrics of the article: RMSE, the peak error of Eq. (10), the normalisations of
//! Eq. (11)-(12), the tile-size bins of Figure 16, and box-plot statistics.
//!
//! Missing samples (NaN in either series: a lost target, a frame without a pose) are skipped and
//! counted, never replaced.

use serde::{Deserialize, Serialize};

/// The root-mean-square difference of two series over the samples where both are finite.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rmse {
    /// √(mean of (measured − truth)²), in the series' unit; NaN when no sample is valid
    /// (written as `null` in JSON).
    #[serde(deserialize_with = "super::validation::nan_or_number")]
    pub value: f64,
    /// Samples where both series are finite.
    pub valid: usize,
    /// Samples skipped because either value was NaN or infinite.
    pub missing: usize,
}

/// RMSE between `measured` and `truth` (equal lengths) over the samples where both are finite.
pub fn rmse(measured: &[f64], truth: &[f64]) -> Rmse {
    assert_eq!(measured.len(), truth.len(), "series of different lengths");
    let mut sum = 0.0;
    let mut valid = 0;
    for (m, t) in measured.iter().zip(truth) {
        if m.is_finite() && t.is_finite() {
            sum += (m - t) * (m - t);
            valid += 1;
        }
    }
    Rmse {
        value: if valid > 0 {
            (sum / valid as f64).sqrt()
        } else {
            f64::NAN
        },
        valid,
        missing: measured.len() - valid,
    }
}

/// The peak error of Eq. (10): at the sample where the truth has its largest magnitude
/// `Δ_GT,max`, `(Δ_UAV − Δ_GT,max) / Δ_GT,max × 100 %` (signed: negative when the measurement
/// under-reads the peak).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PeakError {
    /// Index of the truth's peak.
    pub index: usize,
    /// The truth at its peak (signed).
    pub truth_peak: f64,
    /// The measurement at the same sample.
    #[serde(deserialize_with = "super::validation::nan_or_number")]
    pub measured: f64,
    /// Eq. (10), percent; NaN when the measurement is missing there.
    #[serde(deserialize_with = "super::validation::nan_or_number")]
    pub percent: f64,
}

/// Eq. (10) of the article. `None` when the truth has no finite non-zero sample.
pub fn peak_error(measured: &[f64], truth: &[f64]) -> Option<PeakError> {
    assert_eq!(measured.len(), truth.len(), "series of different lengths");
    let (index, truth_peak) = truth
        .iter()
        .copied()
        .enumerate()
        .filter(|(_, t)| t.is_finite())
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))?;
    if truth_peak == 0.0 {
        return None;
    }
    let m = measured[index];
    Some(PeakError {
        index,
        truth_peak,
        measured: m,
        percent: (m - truth_peak) / truth_peak * 100.0,
    })
}

/// The largest magnitude of the finite samples of a series (0 for none).
pub fn peak_abs(series: &[f64]) -> f64 {
    series
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |a, v| a.max(v.abs()))
}

/// Eq. (11) and (12): a value normalised by the same quantity of the 100 % MCE_R test of the same
/// earthquake and direction.
pub fn normalised(value: f64, at_mce: f64) -> f64 {
    value / at_mce
}

/// Figure 16's binning: the index of the 10 %-wide bin (`width` = 0.1) that `ratio` =
/// D / Δ_GT,max falls in (bin i covers [i·width, (i+1)·width)).
pub fn bin_index(ratio: f64, width: f64) -> Option<usize> {
    (ratio.is_finite() && ratio >= 0.0 && width > 0.0).then(|| (ratio / width).floor() as usize)
}

/// Box-and-whisker statistics (Tukey: whiskers at the most extreme data within 1.5 IQR).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoxStats {
    /// Number of finite values.
    pub n: usize,
    /// Smallest value within 1.5 IQR below Q1.
    pub whisker_low: f64,
    /// First quartile.
    pub q1: f64,
    /// Median.
    pub median: f64,
    /// Third quartile.
    pub q3: f64,
    /// Largest value within 1.5 IQR above Q3.
    pub whisker_high: f64,
    /// Mean.
    pub mean: f64,
    /// Values outside the whiskers.
    pub outliers: usize,
}

/// The `p`-quantile (0..=1) of sorted data by linear interpolation (NumPy's default, "type 7").
pub fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Box-plot statistics of the finite values; `None` for no finite value.
pub fn box_stats(values: &[f64]) -> Option<BoxStats> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q1 = quantile_sorted(&v, 0.25);
    let median = quantile_sorted(&v, 0.5);
    let q3 = quantile_sorted(&v, 0.75);
    let iqr = q3 - q1;
    let (lo_fence, hi_fence) = (q1 - 1.5 * iqr, q3 + 1.5 * iqr);
    // With interpolated quartiles and few values, the most extreme datum inside a fence can lie
    // inside the box; the whisker then ends at the box (as matplotlib's `boxplot`).
    let whisker_low = v
        .iter()
        .copied()
        .find(|x| *x >= lo_fence)
        .unwrap_or(q1)
        .min(q1);
    let whisker_high = v
        .iter()
        .rev()
        .copied()
        .find(|x| *x <= hi_fence)
        .unwrap_or(q3)
        .max(q3);
    let outliers = v
        .iter()
        .filter(|x| **x < lo_fence || **x > hi_fence)
        .count();
    Some(BoxStats {
        n: v.len(),
        whisker_low,
        q1,
        median,
        q3,
        whisker_high,
        mean: v.iter().sum::<f64>() / v.len() as f64,
        outliers,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rmse_by_hand_and_with_missing_samples() {
        // Differences 1, -2, 2: mean square 3, RMSE √3.
        let r = rmse(&[1.0, 0.0, 5.0], &[0.0, 2.0, 3.0]);
        assert!((r.value - 3f64.sqrt()).abs() < 1e-15);
        assert_eq!((r.valid, r.missing), (3, 0));
        // A NaN measurement is skipped, not treated as zero.
        let r = rmse(&[1.0, f64::NAN, 5.0], &[0.0, 2.0, 3.0]);
        assert!((r.value - (5.0f64 / 2.0).sqrt()).abs() < 1e-15);
        assert_eq!((r.valid, r.missing), (2, 1));
        assert!(rmse(&[f64::NAN], &[1.0]).value.is_nan());
    }

    #[test]
    fn peak_error_is_eq_10() {
        // Truth peaks at index 2 with −0.30 m; the measurement reads −0.27 there: −10 %.
        let truth = [0.0, 0.1, -0.30, 0.2];
        let meas = [0.01, 0.12, -0.27, 0.5];
        let p = peak_error(&meas, &truth).unwrap();
        assert_eq!(p.index, 2);
        assert!((p.percent - (-10.0)).abs() < 1e-12, "{}", p.percent);
        assert!(peak_error(&meas, &[0.0; 4]).is_none());
        assert_eq!(peak_abs(&[0.1, f64::NAN, -0.4]), 0.4);
    }

    #[test]
    fn bins_and_normalisation() {
        assert_eq!(bin_index(0.0, 0.1), Some(0));
        assert_eq!(bin_index(0.55, 0.1), Some(5));
        assert_eq!(bin_index(1.0, 0.1), Some(10));
        assert_eq!(bin_index(-0.1, 0.1), None);
        assert_eq!(normalised(0.38, 0.59), 0.38 / 0.59);
    }

    #[test]
    fn box_stats_by_hand() {
        // 1..=9 and an outlier 100: Q1 = 3.25, median 5.5, Q3 = 7.75 (type 7), IQR 4.5.
        let mut v: Vec<f64> = (1..=9).map(f64::from).collect();
        v.push(100.0);
        let b = box_stats(&v).unwrap();
        assert!((b.q1 - 3.25).abs() < 1e-12 && (b.median - 5.5).abs() < 1e-12);
        assert!((b.q3 - 7.75).abs() < 1e-12);
        assert_eq!(b.whisker_low, 1.0);
        assert_eq!(b.whisker_high, 9.0);
        assert_eq!(b.outliers, 1);
        assert_eq!(b.n, 10);
        assert!(box_stats(&[f64::NAN]).is_none());
        // 2.637, 3.926, 4.045, 4.075: Q1 = 3.926 - 0.25 (3.926 - 2.637)... by type 7,
        // h = 0.75: Q1 = 2.637 + 0.75 (3.926 - 2.637) = 3.60375; Q3 = 4.045 + 0.25 (0.03) =
        // 4.0525; IQR 0.44875, low fence 2.930: 2.637 is an outlier and the lowest datum inside
        // (3.926) lies above Q1, so the whisker ends at Q1.
        let b = box_stats(&[4.045, 2.637, 4.075, 3.926]).unwrap();
        assert!((b.q1 - 3.60375).abs() < 1e-12 && (b.q3 - 4.0525).abs() < 1e-12);
        assert_eq!(b.outliers, 1);
        assert_eq!(b.whisker_low, b.q1);
        assert_eq!(b.whisker_high, 4.075);
    }
}
